"""Writes the textures and the mesh of tests/fixtures/cornell-normalmap/
(run from the repository root with the Mitsuba venv's Python, which has
numpy and Mitsuba's Bitmap writer):

    python tests/data/gen_cornell_normalmap.py

* normalmap.png: 32x32 8-bit RGB tangent-space normals (x, y, z) * 0.5 + 0.5
  of the height field h(x, y) = 0.15 sin(2 pi 2x) sin(2 pi 2y) on the unit
  square (the normal of z = h is (-dh/dx, -dh/dy, 1), normalised).
* height.png: 32x32 8-bit grey 0.5 + 0.5 sin(2 pi 3x) sin(2 pi 3y).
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
    dhdx = 0.15 * k * np.cos(k * x) * np.sin(k * y)
    dhdy = 0.15 * k * np.sin(k * x) * np.cos(k * y)
    n = np.stack([-dhdx, -dhdy, np.ones_like(x)], axis=-1)
    n /= np.linalg.norm(n, axis=-1, keepdims=True)
    return np.round((n * 0.5 + 0.5) * 255).astype(np.uint8)


def height_map():
    x, y = grid()
    k = 2 * np.pi * 3
    h = 0.5 + 0.5 * np.sin(k * x) * np.sin(k * y)
    return np.round(h * 255).astype(np.uint8)[..., None]


def main():
    mi.Bitmap(normal_map()).write(os.path.join(OUT, "normalmap.png"))
    mi.Bitmap(height_map()).write(os.path.join(OUT, "height.png"))


if __name__ == "__main__":
    main()
