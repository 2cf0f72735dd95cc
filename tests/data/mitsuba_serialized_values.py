#!/usr/bin/env python3
"""Prints what Mitsuba 3.9.1 loads from tests/data/serialized/*.serialized
(written by gen_serialized.py): per shape the vertex positions, normals and
uvs from mi.traverse, and the triangles. The constants in
src/scene/mesh/serialized_tests.rs are this output.
Usage (from the repository root):
  DRJIT_LIBLLVM_PATH=/usr/lib/x86_64-linux-gnu/libLLVM.so.19.1 \\
    ~/.local/share/ppm-drive/mitsuba-venv/bin/python tests/data/mitsuba_serialized_values.py
"""
import mitsuba as mi

mi.set_variant("scalar_rgb")
TO_WORLD = mi.ScalarTransform4f().translate([0, 0, 1]).rotate([1, 0, 0], 90).scale([2, 1, 1])
for fname, count in [("shapes.serialized", 3), ("shapes-v3.serialized", 2)]:
    for i in range(count):
        for tw in [None, TO_WORLD]:
            d = {"type": "serialized", "filename": "tests/data/serialized/" + fname, "shape_index": i}
            if tw is not None:
                d["to_world"] = tw
            shape = mi.load_dict(d)
            p = mi.traverse(shape)
            print(fname, i, "to_world" if tw is not None else "identity")
            for key in ["vertex_positions", "vertex_normals", "vertex_texcoords", "faces"]:
                if key in p:
                    vals = list(p[key])
                    print("  %s: [%s]" % (key, ", ".join(repr(float(v)) if key != "faces" else str(int(v)) for v in vals)))
