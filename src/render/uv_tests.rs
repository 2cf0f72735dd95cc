//! UVs of hits on every built-in shape and on an OBJ and a PLY with uvs,
//! against Mitsuba 3.9.1's `si.uv`.

// The tables are Mitsuba's output pasted as printed (%.7e).
#![allow(clippy::excessive_precision)]

use crate::math::vec3;
use crate::render::bvh::Ray;
use crate::render::world::World;
use crate::scene::load_scene_str;

/// Mitsuba 3.9.1 (`scalar_rgb`), `python shapes.py DIR`: for each shape
/// (as the XML of [`shape_xml`] describes it), rays (origin, direction)
/// and `scene.ray_intersect(ray).uv` (the sphere's ray onto its pole, where
/// u is arbitrary, left out):
///
/// ```python
/// # UVs of ray hits on Mitsuba's shapes (si.uv), for src/render/world.rs tests.
/// import mitsuba as mi, sys
/// mi.set_variant('scalar_rgb')
/// d = sys.argv[1]
/// open(f'{d}/q.obj', 'w').write('v -1 -1 0\nv 1 -1 0\nv 1 1 0\nv -1 1 0\nvt 0 0\nvt 1 0\nvt 1 1\nvt 0.25 0.75\nvn 0 0 1\nf 1/1/1 2/2/1 3/3/1\nf 1/1/1 3/3/1 4/4/1\n')
/// open(f'{d}/q.ply', 'w').write('ply\nformat ascii 1.0\nelement vertex 4\nproperty float x\nproperty float y\nproperty float z\nproperty float u\nproperty float v\nelement face 2\nproperty list uchar int vertex_indices\nend_header\n-1 -1 0 0 0\n1 -1 0 1 0\n1 1 0 1 1\n-1 1 0 0.25 0.75\n3 0 1 2\n3 0 2 3\n')
/// T = mi.ScalarTransform4f
/// shapes = {
///     'rectangle': {'type': 'rectangle', 'to_world': T().translate([0.5, 0, 0]).rotate([0, 0, 1], 30).scale([2, 1, 1])},
///     'disk': {'type': 'disk', 'to_world': T().rotate([0, 0, 1], 20).scale([1.5, 1.5, 1])},
///     'cube': {'type': 'cube'},
///     'sphere': {'type': 'sphere', 'center': [0.2, -0.1, 0.3], 'radius': 0.8},
///     'sphere_rotated': {'type': 'sphere', 'to_world': T().translate([0.2, -0.1, 0.3]).rotate([0.6, 0.8, 0], 40).scale(0.8)},
///     'sphere_mirrored': {'type': 'sphere', 'to_world': T().rotate([0, 0, 1], 25).scale([-0.8, 0.8, 0.8])},
///     'obj': {'type': 'obj', 'filename': f'{d}/q.obj'},
///     'ply': {'type': 'ply', 'filename': f'{d}/q.ply'},
/// }
/// rays = {
///     'rectangle': [((0.3, 0.2, 3), (0, 0, -1)), ((-0.9, -0.4, 3), (0, 0, -1)), ((1.7, 0.9, 3), (0, 0, -1)), ((0.5, -0.6, 3), (0, 0, -1))],
///     'disk': [((x, y, 3), (0, 0, -1)) for x, y in [(0.3, 0.2), (-0.9, 0.4), (0.1, -1.2), (1.0, -0.1)]],
///     'cube': [((0.3, 0.4, 5), (0, 0, -1)), ((0.3, 0.4, -5), (0, 0, 1)), ((5, 0.3, -0.6), (-1, 0, 0)),
///              ((-5, 0.3, -0.6), (1, 0, 0)), ((0.2, 5, -0.7), (0, -1, 0)), ((0.2, -5, -0.7), (0, 1, 0))],
///     'sphere': [((0.2, -0.1, 5), (0, 0, -1)), ((0.5, 0.1, -5), (0, 0, 1)), ((5, 0.3, 0.1), (-1, 0, 0)),
///                ((-5, -0.4, 0.5), (1, 0, 0)), ((0.1, 5, 0.2), (0, -1, 0))],
///     'sphere_mirrored': [((0.3, 0.1, 5), (0, 0, -1)), ((5, 0.3, 0.1), (-1, 0, 0)), ((-5, -0.4, 0.2), (1, 0, 0)),
///                         ((0.1, 5, 0.2), (0, -1, 0))],
///     'obj': [((x, y, 3), (0, 0, -1)) for x, y in [(0.3, 0.2), (-0.9, 0.4), (0.6, 0.9), (0.5, -0.6)]],
/// }
/// rays['ply'] = rays['obj']
/// rays['sphere_rotated'] = [((0.2, -0.1, 5), (0, 0, -1))] + rays['sphere']
/// for name, sh in shapes.items():
///     sc = mi.load_dict({'type': 'scene', 's': sh})
///     out = []
///     for o, dd in rays[name]:
///         si = sc.ray_intersect(mi.Ray3f(o, mi.Vector3f(dd)))
///         assert si.is_valid(), (name, o)
///         out.append('(%r, %r, (%.7e, %.7e))' % (o, dd, si.uv[0], si.uv[1]))
///     print(f'("{name}", &[' + ', '.join(out) + ']),')
/// ```
#[rustfmt::skip]
#[allow(clippy::type_complexity)]
const HITS: &[(&str, &[((f32, f32, f32), (f32, f32, f32), (f32, f32))])] = &[
    ("rectangle", &[((0.3, 0.2, 3.0), (0.0, 0.0, -1.0), (4.8169869e-01, 6.3660258e-01)), ((-0.9, -0.4, 3.0), (0.0, 0.0, -1.0), (1.4689106e-01, 6.7679495e-01)), ((1.7, 0.9, 3.0), (0.0, 0.0, -1.0), (8.7230766e-01, 5.8971137e-01)), ((0.5, -0.6, 3.0), (0.0, 0.0, -1.0), (4.2499998e-01, 2.4019237e-01))]),
    ("disk", &[((0.3, 0.2, 3.0), (0.0, 0.0, -1.0), (2.4037009e-01, 3.8027991e-02)), ((-0.9, 0.4, 3.0), (0.0, 0.0, -1.0), (6.5659052e-01, 3.7788203e-01)), ((0.1, -1.2, 3.0), (0.0, 0.0, -1.0), (8.0277294e-01, 7.0767677e-01)), ((1.0, -0.1, 3.0), (0.0, 0.0, -1.0), (6.6999173e-01, 9.2858171e-01))]),
    ("cube", &[((0.3, 0.4, 5.0), (0.0, 0.0, -1.0), (6.9999999e-01, 6.4999998e-01)), ((0.3, 0.4, -5.0), (0.0, 0.0, 1.0), (3.0000001e-01, 6.4999998e-01)), ((5.0, 0.3, -0.6), (-1.0, 0.0, 0.0), (6.4999998e-01, 8.0000001e-01)), ((-5.0, 0.3, -0.6), (1.0, 0.0, 0.0), (6.4999998e-01, 1.9999999e-01)), ((0.2, 5.0, -0.7), (0.0, -1.0, 0.0), (4.0000001e-01, 8.5000002e-01)), ((0.2, -5.0, -0.7), (0.0, 1.0, 0.0), (1.5000001e-01, 6.0000002e-01))]),
    ("sphere", &[((0.5, 0.1, -5.0), (0.0, 0.0, 1.0), (9.3583539e-02, 8.5117662e-01)), ((5.0, 0.3, 0.1), (-1.0, 0.0, 0.0), (8.6363725e-02, 5.8043057e-01)), ((-5.0, -0.4, 0.5), (1.0, 0.0, 0.0), (5.6329578e-01, 4.1956937e-01)), ((0.1, 5.0, 0.2), (0.0, -1.0, 0.0), (2.7010506e-01, 5.3989309e-01))]),
    ("sphere_rotated", &[((0.2, -0.1, 5.0), (0.0, 0.0, -1.0), (3.9758366e-01, 2.2222221e-01)), ((0.5, 0.1, -5.0), (0.0, 0.0, 1.0), (9.8557961e-01, 6.9985372e-01)), ((5.0, 0.3, 0.1), (-1.0, 0.0, 0.0), (7.5177677e-02, 4.8661754e-01)), ((-5.0, -0.4, 0.5), (1.0, 0.0, 0.0), (5.5689174e-01, 5.3922063e-01)), ((0.1, 5.0, 0.2), (0.0, -1.0, 0.0), (2.3703146e-01, 6.8143696e-01))]),
    ("sphere_mirrored", &[((0.3, 0.1, 5.0), (0.0, 0.0, -1.0), (5.1823628e-01, 1.2935403e-01)), ((5.0, 0.3, 0.1), (-1.0, 0.0, 0.0), (5.0775653e-01, 4.6010691e-01)), ((-5.0, -0.4, 0.2), (1.0, 0.0, 0.0), (9.8308069e-01, 4.1956937e-01)), ((0.1, 5.0, 0.2), (0.0, -1.0, 0.0), (3.4004882e-01, 4.1956937e-01))]),
    ("obj", &[((0.3, 0.2, 3.0), (0.0, 0.0, -1.0), (6.4999998e-01, 3.9999998e-01)), ((-0.9, 0.4, 3.0), (0.0, 0.0, -1.0), (2.1250001e-01, 4.6250001e-01)), ((0.6, 0.9, 3.0), (0.0, 0.0, -1.0), (8.3749998e-01, 8.7500006e-02)), ((0.5, -0.6, 3.0), (0.0, 0.0, -1.0), (7.5000000e-01, 8.0000001e-01))]),
    ("ply", &[((0.3, 0.2, 3.0), (0.0, 0.0, -1.0), (6.4999998e-01, 6.0000002e-01)), ((-0.9, 0.4, 3.0), (0.0, 0.0, -1.0), (2.1250001e-01, 5.3750002e-01)), ((0.6, 0.9, 3.0), (0.0, 0.0, -1.0), (8.3749998e-01, 9.1250002e-01)), ((0.5, -0.6, 3.0), (0.0, 0.0, -1.0), (7.5000000e-01, 1.9999999e-01))]),
];

const OBJ: &str = "v -1 -1 0\nv 1 -1 0\nv 1 1 0\nv -1 1 0\nvt 0 0\nvt 1 0\nvt 1 1\nvt 0.25 0.75\nvn 0 0 1\nf 1/1/1 2/2/1 3/3/1\nf 1/1/1 3/3/1 4/4/1\n";
const PLY: &str = "ply\nformat ascii 1.0\nelement vertex 4\nproperty float x\nproperty float y\nproperty float z\nproperty float u\nproperty float v\nelement face 2\nproperty list uchar int vertex_indices\nend_header\n-1 -1 0 0 0\n1 -1 0 1 0\n1 1 0 1 1\n-1 1 0 0.25 0.75\n3 0 1 2\n3 0 2 3\n";

/// The shapes of the probe, with a textured BSDF (so that uvs are computed).
fn shape_xml(name: &str) -> String {
    let ty = name
        .strip_suffix("_rotated")
        .or(name.strip_suffix("_mirrored"));
    let inner = match name {
        "rectangle" => r#"<transform name="to_world"><scale x="2"/><rotate z="1" angle="30"/><translate x="0.5"/></transform>"#.to_string(),
        "disk" => r#"<transform name="to_world"><scale x="1.5" y="1.5"/><rotate z="1" angle="20"/></transform>"#.to_string(),
        "sphere" => r#"<point name="center" x="0.2" y="-0.1" z="0.3"/><float name="radius" value="0.8"/>"#.to_string(),
        "sphere_rotated" => r#"<transform name="to_world"><scale value="0.8"/><rotate x="0.6" y="0.8" angle="40"/><translate x="0.2" y="-0.1" z="0.3"/></transform>"#.to_string(),
        "sphere_mirrored" => r#"<transform name="to_world"><scale x="-0.8" y="0.8" z="0.8"/><rotate z="1" angle="25"/></transform>"#.to_string(),
        "obj" => r#"<string name="filename" value="q.obj"/>"#.to_string(),
        "ply" => r#"<string name="filename" value="q.ply"/>"#.to_string(),
        _ => String::new(),
    };
    format!(
        r#"<scene version="3.0.0"><sensor type="perspective"/><emitter type="point"/>
        <shape type="{}">{inner}<bsdf type="diffuse"><texture type="checkerboard" name="reflectance"/></bsdf></shape></scene>"#,
        ty.unwrap_or(name)
    )
}

#[test]
fn uvs_of_hits_match_mitsuba() {
    let dir = tempfile::tempdir().unwrap();
    std::fs::write(dir.path().join("q.obj"), OBJ).unwrap();
    std::fs::write(dir.path().join("q.ply"), PLY).unwrap();
    for (name, rays) in HITS {
        let scene = load_scene_str(&shape_xml(name), "uv.xml", dir.path(), &[])
            .unwrap_or_else(|e| panic!("{name}: {e}"));
        let world = World::new(&scene).unwrap();
        assert!(world.shapes[0].uv.is_some(), "{name}: textured");
        // Mitsuba's tessellation-free disk vs the 256-segment fan.
        let tol = if *name == "disk" { 2e-4 } else { 2e-6 };
        for &(o, d, want) in rays.iter() {
            let ray = Ray {
                o: vec3(o.0, o.1, o.2),
                d: vec3(d.0, d.1, d.2),
            };
            let hit = world.bvh.intersect(&ray, f32::INFINITY).expect("a hit");
            let uv = world.surface(&ray, &hit).uv;
            assert!(
                (uv.0 - want.0).abs() <= tol && (uv.1 - want.1).abs() <= tol,
                "{name} from {o:?}: uv {uv:?}, Mitsuba {want:?}"
            );
        }
    }
}

/// Untextured shapes get no uv map, and their hits uv (0, 0).
#[test]
fn untextured_shapes_compute_no_uv() {
    let xml = r#"<scene version="3.0.0"><sensor type="perspective"/><emitter type="point"/>
        <shape type="rectangle"><bsdf type="diffuse"/></shape></scene>"#;
    let world = World::new(&load_scene_str(xml, "uv.xml", ".".as_ref(), &[]).unwrap()).unwrap();
    assert!(world.shapes[0].uv.is_none());
    let ray = Ray {
        o: vec3(0.3, 0.2, 3.0),
        d: vec3(0.0, 0.0, -1.0),
    };
    let hit = world.bvh.intersect(&ray, f32::INFINITY).unwrap();
    assert_eq!(world.surface(&ray, &hit).uv, (0.0, 0.0));
}

/// The PLY's vertex colours (scale 0.5) and face colours at hits, as
/// Mitsuba 3.9.1's `mesh_attribute` texture has them: the shapes of
/// tests/data/mesh_attribute_reference.py (the fixture's pyramid.ply, its
/// base two triangles of face colours 0.5 and 0.4) and the rows it prints
/// (ray origin, direction, `bsdf.eval_diffuse_reflectance(si)`).
#[test]
fn mesh_attributes_match_mitsuba() {
    const SHAPES: &str = r#"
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
</shape>"#;
    #[rustfmt::skip]
    const MITSUBA: [([f32; 3], [f32; 3], [f32; 3]); 8] = [
        ([0.1, 0.3, 5.0], [0.0, 0.0, -1.0], [0.336820, 0.336820, 0.225680]),
        ([-0.3, 0.2, 5.0], [0.0, 0.0, -1.0], [0.407319, 0.407319, 0.117681]),
        ([0.2, 5.0, 0.3], [0.0, -1.0, 0.0], [0.364982, 0.364982, 0.373104]),
        ([5.0, 0.2, -0.1], [-1.0, 0.0, 0.0], [0.200000, 0.700000, 0.200000]),
        ([3.1, 0.3, 5.0], [0.0, 0.0, -1.0], [0.200000, 0.200000, 0.700000]),
        ([3.2, 5.0, -0.4], [0.0, -1.0, 0.0], [0.700000, 0.200000, 0.200000]),
        ([3.3, -5.0, 0.2], [0.0, 1.0, 0.0], [0.500000, 0.500000, 0.500000]),
        ([2.8, -5.0, 0.4], [0.0, 1.0, 0.0], [0.400000, 0.400000, 0.400000]),
    ];
    let xml = format!(
        r#"<scene version="3.0.0"><sensor type="perspective"/>
        <emitter type="point"><point name="position" value="0, 0, 10"/></emitter>{SHAPES}</scene>"#
    );
    let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR"));
    let world = World::new(&load_scene_str(&xml, "attr.xml", root, &[]).unwrap()).unwrap();
    for (o, d, want) in MITSUBA {
        let ray = Ray {
            o: vec3(o[0], o[1], o[2]),
            d: vec3(d[0], d[1], d[2]),
        };
        let hit = world.bvh.intersect(&ray, f32::INFINITY).expect("a hit");
        let sp = world.surface(&ray, &hit);
        let crate::scene::BsdfKind::Diffuse { reflectance } =
            &world.shapes[sp.shape as usize].bsdf.kind
        else {
            panic!("diffuse");
        };
        let got = reflectance.eval(sp.lookup());
        let want = vec3(want[0], want[1], want[2]);
        assert!(
            (got - want).length() < 1e-5,
            "{o:?}: {got:?}, Mitsuba {want:?}"
        );
    }
}
