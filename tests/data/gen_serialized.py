#!/usr/bin/env python3
"""Writes the `serialized` mesh test data from the format's description
(Mitsuba 3.9.1, src/shapes/serialized.cpp: little endian; per shape the
uint16 magic 0x041C and uint16 version, then one zlib stream holding the
uint32 flags, in version 4 the NUL-terminated name, uint64 vertex and face
counts, positions, normals, uvs, colours (each present per its flag;
float32, or float64 with flag 0x2000) and 3 uint32 indices per face; at the
end of the file the offset of each shape, uint64 in version 4 and uint32 in
version 3, then the uint32 shape count).

Writes, next to nothing else (run from the repository root):
  tests/data/serialized/shapes.serialized   version 4, three shapes:
      0 a quad with normals and uvs (single precision),
      1 a tetrahedron without normals or uvs,
      2 two triangles with uvs and colours in double precision;
  tests/data/serialized/shapes-v3.serialized  version 3, shapes 0 and 1;
  tests/data/serialized/shape{0,1,2}.obj      the same meshes as OBJ (one
      vertex per corner triple in first-use order, so the OBJ reader builds
      the identical Mesh; uvs written with v flipped, read back with
      flip_tex_coords=false);
  tests/fixtures/serialized-instances/meshes.serialized  version 4:
      0 an icosphere (80 faces) with radial normals,
      1 a square pyramid without normals.
Usage: python3 tests/data/gen_serialized.py
"""
import math
import struct
import zlib

MAGIC = 0x041C
HAS_NORMALS, HAS_UVS, HAS_COLORS, DOUBLE = 0x1, 0x2, 0x8, 0x2000
SINGLE = 0x1000


def shape_stream(version, name, pos, faces, normals=None, uvs=None, colors=None, double=False):
    flags = (DOUBLE if double else SINGLE)
    flags |= (HAS_NORMALS if normals else 0) | (HAS_UVS if uvs else 0) | (HAS_COLORS if colors else 0)
    fmt = "<d" if double else "<f"
    body = struct.pack("<I", flags)
    if version == 4:
        body += name.encode() + b"\0"
    body += struct.pack("<QQ", len(pos), len(faces))
    for arr in (pos, normals, uvs, colors):
        if arr:
            body += b"".join(struct.pack(fmt, c) for v in arr for c in v)
    body += b"".join(struct.pack("<I", i) for f in faces for i in f)
    return struct.pack("<HH", MAGIC, version) + zlib.compress(body, 9)


def write_file(path, version, shapes):
    data, offsets = b"", []
    for s in shapes:
        offsets.append(len(data))
        data += shape_stream(version, **s)
    off = "<Q" if version == 4 else "<I"
    data += b"".join(struct.pack(off, o) for o in offsets) + struct.pack("<I", len(shapes))
    with open(path, "wb") as f:
        f.write(data)


def f32(arr):
    """The values rounded to float32, so that the OBJ text holds them exactly."""
    return arr and [tuple(struct.unpack("<f", struct.pack("<f", c))[0] for c in v) for v in arr]


def write_obj(path, s):
    pos, normals, uvs = f32(s["pos"]), f32(s.get("normals")), f32(s.get("uvs"))
    lines = ["# written by tests/data/gen_serialized.py"]
    lines += ["v %.9g %.9g %.9g" % p for p in pos]
    if uvs:
        lines += ["vt %.9g %.9g" % (u, 1 - v) for u, v in uvs]
    if normals:
        lines += ["vn %.9g %.9g %.9g" % n for n in normals]
    for f in s["faces"]:
        corner = lambda i: str(i + 1) + ("/" + str(i + 1) if uvs else ("/" if normals else "")) + ("/" + str(i + 1) if normals else "")
        lines.append("f " + " ".join(corner(i) for i in f))
    with open(path, "w") as f:
        f.write("\n".join(lines) + "\n")


n = 1 / math.sqrt(3)
QUAD = dict(name="quad", pos=[(0, 0, 0), (1, 0, 0), (1, 1, 0.5), (0, 1, 0.25)],
            faces=[(0, 1, 2), (0, 2, 3)],
            normals=[(0, 0, 1), (n, n, n), (0, -0.6, 0.8), (0.6, 0, 0.8)],
            uvs=[(0, 0), (1, 0), (1, 0.75), (0.25, 1)])
TET = dict(name="tet", pos=[(0, 0, 0), (0, 1, 0), (1, 0, 0), (0, 0, 1)],
           faces=[(0, 1, 2), (0, 2, 3), (0, 3, 1), (2, 1, 3)])
# 0.1 is not a float32: the reader must round the double to the nearest float
PAIR = dict(name="pair", pos=[(0.1, 0, 0), (2, 0, 0), (2, 1, 0), (0.1, 1, 0)],
            faces=[(0, 1, 2), (0, 2, 3)],
            uvs=[(0, 0), (0.5, 0), (0.5, 0.5), (0, 0.5)],
            colors=[(1, 0, 0), (0, 1, 0), (0, 0, 1), (1, 1, 1)], double=True)


def icosphere():
    t = (1 + 5 ** 0.5) / 2
    verts = [(-1, t, 0), (1, t, 0), (-1, -t, 0), (1, -t, 0), (0, -1, t), (0, 1, t),
             (0, -1, -t), (0, 1, -t), (t, 0, -1), (t, 0, 1), (-t, 0, -1), (-t, 0, 1)]
    faces = [(0, 11, 5), (0, 5, 1), (0, 1, 7), (0, 7, 10), (0, 10, 11), (1, 5, 9),
             (5, 11, 4), (11, 10, 2), (10, 7, 6), (7, 1, 8), (3, 9, 4), (3, 4, 2),
             (3, 2, 6), (3, 6, 8), (3, 8, 9), (4, 9, 5), (2, 4, 11), (6, 2, 10),
             (8, 6, 7), (9, 8, 1)]
    unit = lambda v: tuple(c / math.sqrt(sum(x * x for x in v)) for c in v)
    verts = [unit(v) for v in verts]
    cache = {}

    def mid(a, b):
        key = (min(a, b), max(a, b))
        if key not in cache:
            verts.append(unit(tuple((verts[a][k] + verts[b][k]) / 2 for k in range(3))))
            cache[key] = len(verts) - 1
        return cache[key]
    out = []
    for a, b, c in faces:
        ab, bc, ca = mid(a, b), mid(b, c), mid(c, a)
        out += [(a, ab, ca), (b, bc, ab), (c, ca, bc), (ab, bc, ca)]
    return dict(name="icosphere", pos=verts, faces=out, normals=list(verts))


PYRAMID = dict(name="pyramid", pos=[(-1, 0, -1), (1, 0, -1), (1, 0, 1), (-1, 0, 1), (0, 1.5, 0)],
               faces=[(0, 1, 2), (0, 2, 3), (0, 4, 1), (1, 4, 2), (2, 4, 3), (3, 4, 0)])

write_file("tests/data/serialized/shapes.serialized", 4, [QUAD, TET, PAIR])
write_file("tests/data/serialized/shapes-v3.serialized", 3, [QUAD, TET])
for i, s in enumerate([QUAD, TET, PAIR]):
    write_obj("tests/data/serialized/shape%d.obj" % i, s)
write_file("tests/fixtures/serialized-instances/meshes.serialized", 4, [icosphere(), PYRAMID])
