"""Mitsuba 3.9.1's `mesh_attribute` texture at a few hits on
tests/fixtures/cornell-normalmap/pyramid.ply, the constants of
src/render/uv_tests.rs `mesh_attributes_match_mitsuba` (run from the
repository root with the Mitsuba venv's Python:
python tests/data/mesh_attribute_reference.py).

SHAPES below is the same XML as the Rust test: the pyramid read twice, its
vertex colours (scale 0.5) on the first, its face colours on the second;
each row is the ray and `bsdf.eval_diffuse_reflectance(si)`, the
reflectance texture's value at the hit.
"""
import mitsuba as mi

mi.set_variant("scalar_rgb")

SHAPES = """
<shape type="ply"><string name="filename" value="tests/fixtures/cornell-normalmap/pyramid.ply"/>
  <boolean name="face_normals" value="true"/>
  <transform name="to_world"><rotate y="1" angle="30"/></transform>
  <bsdf type="diffuse"><texture type="mesh_attribute" name="reflectance">
    <string name="name" value="vertex_color"/><float name="scale" value="0.5"/></texture></bsdf>
</shape>
<shape type="ply"><string name="filename" value="tests/fixtures/cornell-normalmap/pyramid.ply"/>
  <boolean name="face_normals" value="true"/>
  <transform name="to_world"><translate x="3"/></transform>
  <bsdf type="diffuse"><texture type="mesh_attribute" name="reflectance">
    <string name="name" value="face_color"/></texture></bsdf>
</shape>"""

RAYS = [
    ((0.1, 0.3, 5.0), (0.0, 0.0, -1.0)),
    ((-0.3, 0.2, 5.0), (0.0, 0.0, -1.0)),
    ((0.2, 5.0, 0.3), (0.0, -1.0, 0.0)),
    ((5.0, 0.2, -0.1), (-1.0, 0.0, 0.0)),
    ((3.1, 0.3, 5.0), (0.0, 0.0, -1.0)),
    ((3.2, 5.0, -0.4), (0.0, -1.0, 0.0)),
    ((3.3, -5.0, 0.2), (0.0, 1.0, 0.0)),
    ((2.8, -5.0, 0.4), (0.0, 1.0, 0.0)),
]


def main():
    path = "/tmp/mesh_attribute_reference.xml"
    with open(path, "w") as f:
        f.write('<scene version="3.0.0">%s</scene>' % SHAPES)
    scene = mi.load_file(path)
    for o, d in RAYS:
        si = scene.ray_intersect(mi.Ray3f(mi.Point3f(o), mi.Vector3f(d)))
        assert si.is_valid()
        c = si.bsdf().eval_diffuse_reflectance(si)
        print("    ([%s], [%s], [%.6f, %.6f, %.6f])," % (
            ", ".join("%r" % float(x) for x in o), ", ".join("%r" % float(x) for x in d), *c))


if __name__ == "__main__":
    main()
