//! (tests only) Shapes as the renderer sees them, against Mitsuba's
//! `scene.ray_intersect`.

use super::bvh::Ray;
use super::world::World;
use crate::math::vec3;
use crate::scene::load_scene_str;
use crate::scene::shapes::CYLINDER_SEGMENTS;

type Xyz = [f32; 3];

/// Hits on Mitsuba's cylinder (scalar_rgb, 3.9.1): ray origin, direction,
/// `si.t` and `si.n`, from
///
/// ```python
/// sc = mi.load_string(CYLINDERS)   # the scene below, without sensor and light
/// for o, d in rays:
///     si = sc.ray_intersect(mi.Ray3f(o, mi.Vector3f(d)))
///     print(o, d, si.t, si.n)      # the last ray misses (si.is_valid() false)
/// ```
///
/// The first cylinder is given by p0, p1 and radius, the second by a
/// to_world scale and translation with flip_normals; rays 3 and 5 start
/// inside (the ends are open), ray 7 runs along the first cylinder's
/// missing end cap direction and misses both.
#[test]
fn cylinders_match_mitsuba_ray_intersect() {
    const CYLINDERS: &str = r#"
        <shape type="cylinder"><point name="p0" value="1, 0, 0"/><point name="p1" value="1, 2, 1"/>
            <float name="radius" value="0.5"/></shape>
        <shape type="cylinder"><boolean name="flip_normals" value="true"/>
            <transform name="to_world"><scale x="0.3" y="0.3" z="2"/><translate x="-3"/></transform></shape>"#;
    let xml = format!(
        r#"<scene version="3.0.0"><sensor type="perspective"/>
        <emitter type="point"><point name="position" value="0, 0, 10"/></emitter>{CYLINDERS}</scene>"#
    );
    let scene = load_scene_str(&xml, "cyl.xml", std::path::Path::new("."), &[]).unwrap();
    let world = World::new(&scene).unwrap();
    #[rustfmt::skip]
    let want: [(Xyz, Xyz, f32, Xyz); 6] = [
        ([1.0, 1.0, 3.0], [0.0, 0.0, -1.0], 1.940983, [0.0, -0.4472136, 0.8944272]),
        ([3.0, 1.0, 0.5], [-1.0, 0.0, 0.0], 1.5, [0.9999999, 5.331201e-08, -1.06624e-07]),
        ([1.0, 1.0, 0.5], [0.0, 0.6, 0.8], 1.118034, [0.0, -0.4472136, 0.8944272]),
        ([-3.0, -2.0, 1.0], [0.0, 1.0, 0.0], 1.7, [0.0, 1.0, 0.0]),
        ([-3.0, 0.0, 1.0], [0.0, 0.6, 0.8], 0.5000001, [0.0, -1.0, 0.0]),
        ([-2.0, 0.1, 1.5], [-1.0, 0.0, 0.0], 0.7171572, [-0.942809, -0.3333334, 0.0]),
    ];
    // The tessellation lies inside the circle by at most r (1 − cos(π/n))
    // (r ≤ 0.5 here; along a ray divided by the cosine of incidence, ≥ 0.44
    // for these rays), and a facet's normal is within π/n of the radial one.
    let n = CYLINDER_SEGMENTS as f32;
    let t_tol = 0.5 * (1.0 - (std::f32::consts::PI / n).cos()) / 0.44 + 1e-5;
    let n_tol = std::f32::consts::PI / n + 1e-4;
    for (o, d, t, normal) in want {
        let ray = Ray {
            o: vec3(o[0], o[1], o[2]),
            d: vec3(d[0], d[1], d[2]),
        };
        let hit = world.bvh.intersect(&ray, f32::INFINITY).expect("a hit");
        assert!((hit.t - t).abs() <= t_tol, "{o:?}: t {} vs {t}", hit.t);
        let sp = world.surface(&ray, &hit);
        let normal = vec3(normal[0], normal[1], normal[2]);
        assert!((sp.ng - normal).length() <= n_tol, "{o:?}: ng {:?}", sp.ng);
        assert!((sp.ns - normal).length() <= 1e-3, "{o:?}: ns {:?}", sp.ns);
    }
    let miss = Ray {
        o: vec3(0.0, 0.0, -5.0),
        d: vec3(0.0, 0.0, 1.0),
    };
    assert!(world.bvh.intersect(&miss, f32::INFINITY).is_none());
}
