#!/usr/bin/env python3
"""Writes tests/fixtures/mitsuba/lowpoly-sphere.obj: a unit icosphere (one
subdivision, 80 faces) with exact radial vertex normals, for the
shading-normal test of tests/builtin_mitsuba.rs (cornell-smooth.xml).
Usage: python3 tests/data/gen_lowpoly_sphere.py > tests/fixtures/mitsuba/lowpoly-sphere.obj
"""
import math

t = (1 + 5 ** 0.5) / 2
verts = [(-1, t, 0), (1, t, 0), (-1, -t, 0), (1, -t, 0), (0, -1, t), (0, 1, t),
         (0, -1, -t), (0, 1, -t), (t, 0, -1), (t, 0, 1), (-t, 0, -1), (-t, 0, 1)]
faces = [(0, 11, 5), (0, 5, 1), (0, 1, 7), (0, 7, 10), (0, 10, 11), (1, 5, 9),
         (5, 11, 4), (11, 10, 2), (10, 7, 6), (7, 1, 8), (3, 9, 4), (3, 4, 2),
         (3, 2, 6), (3, 6, 8), (3, 8, 9), (4, 9, 5), (2, 4, 11), (6, 2, 10),
         (8, 6, 7), (9, 8, 1)]


def unit(v):
    n = math.sqrt(sum(c * c for c in v))
    return tuple(c / n for c in v)


verts = [unit(v) for v in verts]
cache = {}


def mid(a, b):
    key = (min(a, b), max(a, b))
    if key not in cache:
        verts.append(unit(tuple((verts[a][k] + verts[b][k]) / 2 for k in range(3))))
        cache[key] = len(verts) - 1
    return cache[key]


sub = []
for a, b, c in faces:
    ab, bc, ca = mid(a, b), mid(b, c), mid(c, a)
    sub += [(a, ab, ca), (b, bc, ab), (c, ca, bc), (ab, bc, ca)]
print("# unit icosphere, 1 subdivision, radial vertex normals (gen_lowpoly_sphere.py)")
for v in verts:
    print("v %.9f %.9f %.9f" % v)
for v in verts:
    print("vn %.9f %.9f %.9f" % v)
for f in sub:
    print("f " + " ".join("%d//%d" % (i + 1, i + 1) for i in f))
