#!/usr/bin/env python3
"""Writes cornell-caustic with its two spheres as triangle meshes (lat-long
spheres of about 80k and 500k triangles in all) into DIR, for run.sh."""
import math
import sys
from pathlib import Path

out = Path(sys.argv[1])
repo = Path(__file__).resolve().parents[2]


def sphere(path, nu, nv, c, r):
    with open(path, "w") as f:
        for j in range(nv + 1):
            th = math.pi * j / nv
            for i in range(nu):
                ph = 2 * math.pi * i / nu
                x, y, z = math.sin(th) * math.cos(ph), math.cos(th), math.sin(th) * math.sin(ph)
                f.write(f"v {c[0] + r * x:.6f} {c[1] + r * y:.6f} {c[2] + r * z:.6f}\n")
        for j in range(nv):
            for i in range(nu):
                a, b = j * nu + i + 1, j * nu + (i + 1) % nu + 1
                c_, d = a + nu, b + nu
                if j > 0:
                    f.write(f"f {a} {b} {d}\n")
                if j < nv - 1:
                    f.write(f"f {a} {d} {c_}\n")


xml = (repo / "examples/cornell-caustic/scene.xml").read_text()
cut = xml.index("    <!-- Glass sphere resting")
for name, (nu, nv) in {"cornell-80k": (200, 100), "cornell-500k": (500, 250)}.items():
    sphere(out / f"{name}-glass.obj", nu, nv, (0.42, -0.66, 0.28), 0.34)
    sphere(out / f"{name}-mirror.obj", nu, nv, (-0.42, -0.66, -0.38), 0.34)
    shapes = "".join(
        f'    <shape type="obj"><string name="filename" value="{out / f"{name}-{m}.obj"}"/>'
        f'<ref id="{m}"/></shape>\n'
        for m in ("glass", "mirror")
    )
    (out / f"{name}.xml").write_text(xml[:cut] + shapes + "</scene>\n")
