#!/usr/bin/env python3
"""Prints the Mitsuba 3.9.1 values that src/scene/mitsuba/spectrum_tests.rs
asserts against (stored there as constants):

    cd /work/wt-spectrum   # the repository root
    DRJIT_LIBLLVM_PATH=/usr/lib/x86_64-linux-gnu/libLLVM.so.19.1 \
        ~/.local/share/ppm-drive/mitsuba-venv/bin/python tests/data/gen_spectrum_reference.py

Each RGB value is `mi.traverse` of an XML snippet loaded with
`mi.load_string` in scalar_rgb (so Mitsuba's own XML parser reads the
<spectrum>); the blackbody values come from scalar_spectral, where the
plugin can be evaluated, and `mi.spectrum_list_to_srgb`.
"""
import os

import mitsuba as mi

ROOT = os.path.join(os.path.dirname(__file__), "..", "..")


def rgb(xml, key):
    v = mi.traverse(mi.load_string(xml))[key]
    # a `uniform` texture holds one float
    return [float(v)] * 3 if isinstance(v, float) else [float(c) for c in v]


def show(label, v):
    print(f"{label}: [{', '.join(repr(float(x)) for x in v)}]")


mi.set_variant("scalar_rgb")
V = 'version="3.0.0"'
show("reflectance 400:0.78..700:0.78",
     rgb(f'<bsdf {V} type="diffuse"><spectrum name="reflectance" value="400:0.78, 500:0.78, 600:0.78, 700:0.78"/></bsdf>',
         "reflectance.value"))
show("reflectance clamped 400:0, 590:0, 600:1, 700:1",
     rgb(f'<bsdf {V} type="diffuse"><spectrum name="reflectance" value="400:0, 590:0, 600:1, 700:1"/></bsdf>',
         "reflectance.value"))
show("reflectance irregular 380:0.1 455.5:0.8 470:0.3 800:0.05",
     rgb(f'<bsdf {V} type="diffuse"><spectrum name="reflectance" value="380:0.1 455.5:0.8, 470:0.3,800:0.05"/></bsdf>',
         "reflectance.value"))
show("area radiance 400:0, 500:8, 600:15.6, 700:18.4",
     rgb(f'<emitter {V} type="area"><spectrum name="radiance" value="400:0, 500:8, 600:15.6, 700:18.4"/></emitter>',
         "radiance.value"))
show("point intensity uniform 7",
     rgb(f'<emitter {V} type="point"><spectrum name="intensity" value="7"/></emitter>', "intensity.value"))
show("diffuse reflectance uniform 0.6",
     rgb(f'<bsdf {V} type="diffuse"><spectrum name="reflectance" value="0.6"/></bsdf>', "reflectance.value"))
show("conductor eta 400:0.2, 500:0.9, 700:1.1",
     rgb(f'<bsdf {V} type="conductor"><spectrum name="eta" value="400:0.2, 500:0.9, 700:1.1"/><spectrum name="k" value="400:3, 550:2.5, 700:4"/></bsdf>',
         "eta.value"))
show("conductor k 400:3, 550:2.5, 700:4",
     rgb(f'<bsdf {V} type="conductor"><spectrum name="eta" value="400:0.2, 500:0.9, 700:1.1"/><spectrum name="k" value="400:3, 550:2.5, 700:4"/></bsdf>',
         "k.value"))
spd = os.path.abspath(os.path.join(ROOT, "tests", "fixtures", "cornell-spectral", "sphere.spd"))
show("reflectance from tests/fixtures/cornell-spectral/sphere.spd",
     rgb(f'<bsdf {V} type="diffuse"><spectrum name="reflectance" filename="{spd}"/></bsdf>', "reflectance.value"))
for m in ["a-C", "Cu2O", "TiN", "Hg_palik", "W"]:
    x = f'<bsdf {V} type="roughconductor"><string name="material" value="{m}"/></bsdf>'
    show(f"{m} eta", rgb(x, "eta.value"))
    show(f"{m} k", rgb(x, "k.value"))

mi.set_variant("scalar_spectral")
for t in [5000.0, 2700.0]:
    bb = mi.load_dict({"type": "blackbody", "temperature": t})
    si = mi.SurfaceInteraction3f()
    for wl in [400.0, 555.0, 700.0]:
        si.wavelengths = mi.Spectrum([wl] * 4)
        print(f"blackbody {t} K at {wl} nm: {float(bb.eval(si)[0])!r}")
    ws = [360.0 + (i / 999.0) * 470.0 for i in range(1000)]
    vals = []
    for w in ws:
        si.wavelengths = mi.Spectrum([w] * 4)
        vals.append(float(bb.eval(si)[0]))
    show(f"blackbody {t} K spectrum_list_to_srgb(unbounded, no d65)",
         mi.spectrum_list_to_srgb(ws, vals, bounded=False, d65=False))
