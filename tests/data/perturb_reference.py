"""Mitsuba 3.9.1's perturbed shading normals at a few hits, the constants
of src/render/perturb_tests.rs (run from the repository root with the
Mitsuba venv's Python: python tests/data/perturb_reference.py).

The scene is SCENE below (the same XML as the Rust test); each hit's
normal is read back from the BSDF: a `normalmap`/`bumpmap` around a white
`diffuse` without the shadowing function evaluates to cos(wo, n')/pi, so
three directions wo give n' (in world space) by a 3x3 solve.
"""
import sys

import mitsuba as mi
import numpy as np

mi.set_variant("scalar_rgb")

SCENE = """<scene version="3.0.0">
  <bsdf type="normalmap" id="nm">
    <texture type="bitmap" name="normalmap">
      <string name="filename" value="tests/fixtures/cornell-normalmap/normalmap.png"/>
      <boolean name="raw" value="true"/>
    </texture>
    <boolean name="use_shadowing_function" value="false"/>
    <bsdf type="diffuse"><rgb name="reflectance" value="1"/></bsdf>
  </bsdf>
  <bsdf type="bumpmap" id="bm">
    <texture type="bitmap" name="h">
      <string name="filename" value="tests/fixtures/cornell-normalmap/height.png"/>
      <boolean name="raw" value="true"/>
    </texture>
    <float name="scale" value="0.05"/>
    <boolean name="use_shadowing_function" value="false"/>
    <bsdf type="diffuse"><rgb name="reflectance" value="1"/></bsdf>
  </bsdf>
  <shape type="sphere">
    <point name="center" x="0" y="0" z="0"/><float name="radius" value="0.5"/>
    <ref id="nm"/>
  </shape>
  <shape type="sphere">
    <point name="center" x="3" y="0" z="0"/><float name="radius" value="0.7"/>
    <ref id="bm"/>
  </shape>
  <shape type="cube">
    <transform name="to_world"><scale value="0.4"/><rotate y="1" angle="30"/><translate x="0" y="3" z="0"/></transform>
    <ref id="nm"/>
  </shape>
  <shape type="rectangle">
    <transform name="to_world"><scale x="0.8" y="0.5"/><rotate x="1" angle="-60"/><translate x="3" y="3" z="0"/></transform>
    <ref id="bm"/>
  </shape>
  <shape type="sphere">
    <transform name="to_world"><scale x="-0.6" y="0.6" z="0.6"/><rotate x="0.6" y="0.8" angle="70"/><translate x="0" y="-3" z="0"/></transform>
    <boolean name="flip_normals" value="true"/>
    <ref id="nm"/>
  </shape>
  <shape type="sphere">
    <transform name="to_world"><scale value="0.7"/><rotate z="1" angle="225"/><rotate x="1" angle="40"/><translate x="3" y="-3" z="0"/></transform>
    <ref id="bm"/>
  </shape>
</scene>"""

# (origin, direction): rays from z = 5 at each shape, a little off-centre.
RAYS = [
    ((0.1, 0.15, 5.0), (0.0, 0.0, -1.0)),
    ((-0.2, 0.1, 5.0), (0.02, -0.01, -1.0)),
    ((3.2, -0.1, 5.0), (0.0, 0.0, -1.0)),
    ((2.9, 0.3, 5.0), (-0.01, 0.0, -1.0)),
    ((0.05, 3.1, 5.0), (0.0, 0.0, -1.0)),
    ((-0.1, 2.95, 5.0), (0.01, 0.01, -1.0)),
    ((3.1, 3.05, 5.0), (0.0, 0.0, -1.0)),
    ((2.8, 2.9, 5.0), (0.0, 0.02, -1.0)),
    ((0.1, -2.9, 5.0), (0.0, 0.0, -1.0)),
    ((-0.25, -3.1, 5.0), (0.01, 0.0, -1.0)),
    ((3.15, -2.9, 5.0), (0.0, 0.0, -1.0)),
    ((2.8, -3.2, 5.0), (0.0, 0.01, -1.0)),
]


def perturbed_normal(scene, o, d):
    ray = mi.Ray3f(mi.Point3f(o), mi.Vector3f(mi.Vector3f(d) / np.linalg.norm(d)))
    si = scene.ray_intersect(ray)
    assert si.is_valid()
    ctx = mi.BSDFContext()
    bsdf = si.bsdf()
    wos = [mi.Vector3f(0, 0, 1), mi.Vector3f(0.4, 0, 1), mi.Vector3f(0, 0.4, 1)]
    a, b = [], []
    for wo in wos:
        wo = wo / np.linalg.norm(wo)
        f = bsdf.eval(ctx, si, wo)[0] * np.pi
        assert f > 0, "a direction below the perturbed normal"
        a.append(list(wo))
        b.append(f)
    n_local = np.linalg.solve(np.array(a), np.array(b))
    n = si.to_world(mi.Vector3f(*n_local))
    return [float(x) for x in n]


def main():
    path = "/tmp/perturb_reference.xml"
    with open(path, "w") as f:
        f.write(SCENE)
    scene = mi.load_file(path)
    for o, d in RAYS:
        n = perturbed_normal(scene, o, d)
        print("    ([%s], [%s], [%.6f, %.6f, %.6f])," % (
            ", ".join("%r" % float(x) for x in o), ", ".join("%r" % float(x) for x in d), *n))


if __name__ == "__main__":
    sys.exit(main())
