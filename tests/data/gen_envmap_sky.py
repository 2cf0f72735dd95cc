#!/usr/bin/env python3
"""Writes tests/fixtures/envmap-spheres/sky.exr: a 64x32 latitude-longitude
environment map (Mitsuba 3's `envmap` layout: row 0 is straight up, +y;
column u = atan2(x, -z) / 2pi) for tests/builtin_mitsuba.rs. A blue-to-white
sky gradient over the upper half, a dim brown ground below, and a bright
sun-like Gaussian blob at theta = 40 deg, u = 0.3.

Needs numpy and Mitsuba 3 (for mi.Bitmap's OpenEXR writer), e.g. the venv
of `ppm-drive setup mitsuba`:
  DRJIT_LIBLLVM_PATH=/usr/lib/x86_64-linux-gnu/libLLVM.so.19.1 \
    ~/.local/share/ppm-drive/mitsuba-venv/bin/python tests/data/gen_envmap_sky.py
"""
import math
import os

import mitsuba as mi
import numpy as np

mi.set_variant("scalar_rgb")
W, H = 64, 32
img = np.zeros((H, W, 3), dtype=np.float32)
sun_u, sun_theta = 0.3, math.radians(40.0)
sun = np.array([math.sin(sun_theta) * math.sin(2 * math.pi * sun_u), math.cos(sun_theta),
                -math.sin(sun_theta) * math.cos(2 * math.pi * sun_u)])
for y in range(H):
    theta = y / (H - 1) * math.pi  # Mitsuba's envmap: rows at theta = y/(H-1) pi
    for x in range(W):
        u = (x + 0.5) / W  # columns texel-centred in u
        d = np.array([math.sin(theta) * math.sin(2 * math.pi * u), math.cos(theta),
                      -math.sin(theta) * math.cos(2 * math.pi * u)])
        if d[1] > 0:
            t = d[1]
            sky = (1 - t) * np.array([0.9, 0.9, 1.0]) + t * np.array([0.25, 0.45, 1.0])
        else:
            sky = np.array([0.12, 0.09, 0.06])
        cos_sun = float(np.dot(d, sun))
        blob = 40.0 * math.exp(-(1 - cos_sun) / 0.004)
        img[y, x] = sky + blob * np.array([1.0, 0.9, 0.7])
out = os.path.join(os.path.dirname(__file__), "..", "fixtures", "envmap-spheres", "sky.exr")
mi.Bitmap(img).write(out)
print("wrote", os.path.normpath(out), "mean", img.reshape(-1, 3).mean(axis=0))
