"""Writes the textures and the mesh of tests/fixtures/cornell-normalmap/
(run from the repository root with the Mitsuba venv's Python, which has
numpy and Mitsuba's Bitmap writer):

    python tests/data/gen_cornell_normalmap.py

* normalmap.png: 32x32 8-bit RGB tangent-space normals (x, y, z) * 0.5 + 0.5
  of the height field h(x, y) = 0.04 sin(2 pi 2x) sin(2 pi 2y) on the unit
  square (the normal of z = h is (-dh/dx, -dh/dy, 1), normalised).
* height.png: 32x32 8-bit grey 0.5 + 0.5 sin(2 pi 3x) sin(2 pi 3y).
* pyramid.ply: ascii, a square pyramid (base [-1, 1]^2 at y = 0, apex at
  y = 1.2) with float vertex colours (`red`, `green`, `blue`) and float
  face colours (`r`, `g`, `b`), the base two triangles (Mitsuba's PLY
  reader takes triangles only).
"""
import os

import mitsuba as mi
import numpy as np

mi.set_variant("scalar_rgb")
OUT = os.path.join(os.path.dirname(__file__), "..", "fixtures", "cornell-normalmap")
N = 32


def grid():
    c = (np.arange(N) + 0.5) / N
    return np.meshgrid(c, c)  # x along columns, y along rows (v down)


def normal_map():
    x, y = grid()
    k = 2 * np.pi * 2
    dhdx = 0.04 * k * np.cos(k * x) * np.sin(k * y)
    dhdy = 0.04 * k * np.sin(k * x) * np.cos(k * y)
    n = np.stack([-dhdx, -dhdy, np.ones_like(x)], axis=-1)
    n /= np.linalg.norm(n, axis=-1, keepdims=True)
    return np.round((n * 0.5 + 0.5) * 255).astype(np.uint8)


def height_map():
    x, y = grid()
    k = 2 * np.pi * 3
    h = 0.5 + 0.5 * np.sin(k * x) * np.sin(k * y)
    return np.round(h * 255).astype(np.uint8)[..., None]


PYRAMID = """ply
format ascii 1.0
comment tests/data/gen_cornell_normalmap.py
element vertex 5
property float x
property float y
property float z
property float red
property float green
property float blue
element face 6
property list uchar int vertex_indices
property float r
property float g
property float b
end_header
-1 0 -1 0.8 0.1 0.1
1 0 -1 0.1 0.8 0.1
1 0 1 0.1 0.1 0.8
-1 0 1 0.8 0.8 0.1
0 1.2 0 0.9 0.9 0.9
3 0 1 2 0.5 0.5 0.5
3 0 2 3 0.4 0.4 0.4
3 0 4 1 0.7 0.2 0.2
3 1 4 2 0.2 0.7 0.2
3 2 4 3 0.2 0.2 0.7
3 3 4 0 0.7 0.7 0.2
"""


def main():
    with open(os.path.join(OUT, "pyramid.ply"), "w") as f:
        f.write(PYRAMID)
    mi.Bitmap(normal_map()).write(os.path.join(OUT, "normalmap.png"))
    mi.Bitmap(height_map()).write(os.path.join(OUT, "height.png"))


if __name__ == "__main__":
    main()
