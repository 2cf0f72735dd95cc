//! (tests only) Perturbed shading normals against Mitsuba 3.9.1.

use super::*;
use crate::render::bvh::Ray;
use crate::render::world::World;
use crate::scene::load_scene_str;

type Xyz = [f32; 3];

/// The scene of tests/data/perturb_reference.py: a normal-mapped sphere
/// and cube (rotated), a bump-mapped sphere and rectangle (rotated), a
/// mirrored and rotated normal-mapped sphere, a rotated bump-mapped one, the
/// textures of tests/fixtures/cornell-normalmap.
const SHAPES: &str = r#"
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
"#;

/// Mitsuba's perturbed normal (world space) at the first hit of each ray
/// (origin, direction before normalising), printed by
/// tests/data/perturb_reference.py: read back from `bsdf.eval` of the
/// normal-/bump-mapped white diffuse at three directions.
#[rustfmt::skip]
const MITSUBA: [(Xyz, Xyz, Xyz); 12] = [
        ([0.1, 0.15, 5.0], [0.0, 0.0, -1.0], [0.066487, 0.428534, 0.901076]),
        ([-0.2, 0.1, 5.0], [0.02, -0.01, -1.0], [0.079355, 0.226510, 0.970771]),
        ([3.2, -0.1, 5.0], [0.0, 0.0, -1.0], [0.197932, -0.225680, 0.953882]),
        ([2.9, 0.3, 5.0], [-0.01, 0.0, -1.0], [-0.156408, 0.407621, 0.899657]),
        ([0.05, 3.1, 5.0], [0.0, 0.0, -1.0], [0.106279, 0.000000, 0.994336]),
        ([-0.1, 2.95, 5.0], [0.01, 0.01, -1.0], [0.452951, -0.436174, 0.777552]),
        ([3.1, 3.05, 5.0], [0.0, 0.0, -1.0], [-0.100692, 0.900537, 0.422960]),
        ([2.8, 2.9, 5.0], [0.0, 0.02, -1.0], [0.000000, 0.975985, 0.217837]),
        ([0.1, -2.9, 5.0], [0.0, 0.0, -1.0], [0.124415, 0.059405, 0.990451]),
        ([-0.25, -3.1, 5.0], [0.01, 0.0, -1.0], [-0.040622, -0.088114, 0.995282]),
        ([3.15, -2.9, 5.0], [0.0, 0.0, -1.0], [0.211681, 0.258421, 0.942555]),
        ([2.8, -3.2, 5.0], [0.0, 0.01, -1.0], [-0.365337, -0.089722, 0.926541]),
];

#[test]
fn perturbed_normals_match_mitsuba() {
    let xml = format!(
        r#"<scene version="3.0.0"><sensor type="perspective"/>
        <emitter type="point"><point name="position" value="0, 0, 10"/></emitter>{SHAPES}</scene>"#
    );
    let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR"));
    let scene = load_scene_str(&xml, "perturb.xml", root, &[]).unwrap();
    let world = World::new(&scene).unwrap();
    for (o, d, want) in MITSUBA {
        let ray = Ray {
            o: vec3(o[0], o[1], o[2]),
            d: vec3(d[0], d[1], d[2]).normalize(),
        };
        let hit = world.bvh.intersect(&ray, f32::INFINITY).expect("a hit");
        let sp = world.surface(&ray, &hit);
        let want = vec3(want[0], want[1], want[2]);
        assert!(
            (sp.ns - want).length() < 1e-3,
            "{o:?}: ns {:?}, Mitsuba {want:?}",
            sp.ns
        );
        // Perturbed: not the geometric normal.
        assert!((sp.ns - sp.ng).length() > 0.05, "{o:?}");
    }
}

/// dp/du, dp/dv of a triangle are the derivatives of the linear map from
/// uv to the plane (closed form: a right triangle with uvs scaled by 2 and
/// swapped), and the sphere's are orthogonal to its normal with lengths
/// 2π r sin θ and π r.
#[test]
fn tangents_are_the_derivatives_of_the_parametrisation() {
    let p = [
        vec3(0.0, 0.0, 0.0),
        vec3(1.0, 0.0, 0.0),
        vec3(0.0, 3.0, 0.0),
    ];
    let uv = [[0.0, 0.0], [0.0, 2.0], [2.0, 0.0]];
    let [du, dv] = triangle_tangents(p, Some(uv), vec3(0.0, 0.0, 1.0));
    assert!((du - vec3(0.0, 1.5, 0.0)).length() < 1e-6, "{du:?}");
    assert!((dv - vec3(0.5, 0.0, 0.0)).length() < 1e-6, "{dv:?}");
    let [du, dv] = triangle_tangents(p, None, vec3(0.0, 0.0, 1.0));
    assert_eq!((du, dv), (p[1], p[2]));
    let d = vec3(0.48, 0.6, 0.64);
    let [du, dv] = sphere_tangents(d, 2.0);
    let sin_theta = (1.0f32 - 0.64 * 0.64).sqrt();
    assert!(du.dot(d).abs() < 1e-5 && dv.dot(d).abs() < 1e-5);
    assert!((du.length() - 4.0 * PI * sin_theta).abs() < 1e-4);
    assert!((dv.length() - 2.0 * PI).abs() < 1e-4);
}
