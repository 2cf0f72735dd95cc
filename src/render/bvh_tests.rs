//! Tests of [`super`]: the BVH against brute force, its depth bound, the
//! 4-wide box test, spheres and offset rays.

use super::*;
use crate::render::sampling::{Rng, uniform_sphere};
use proptest::prelude::*;

fn random_scene(seed: u64, n: usize) -> Vec<Prim> {
    let mut r = Rng::new(seed, 0, 0);
    let mut v = || {
        vec3(
            r.f32() * 4.0 - 2.0,
            r.f32() * 4.0 - 2.0,
            r.f32() * 4.0 - 2.0,
        )
    };
    (0..n)
        .map(|k| {
            if k % 7 == 0 {
                let c = v();
                Prim::Sphere {
                    center: c,
                    radius: 0.05 + (c.x.abs() * 0.1),
                    shape: k as u32,
                }
            } else {
                let p0 = v();
                Prim::Triangle {
                    p0,
                    e1: (v() - p0) * 0.3,
                    e2: (v() - p0) * 0.3,
                    shape: k as u32,
                    index: 0,
                }
            }
        })
        .collect()
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(24))]
    #[test]
    fn bvh_agrees_with_brute_force(seed in 0u64..1000, n in 1usize..300) {
        let prims = random_scene(seed, n);
        let bvh = Bvh::build(prims.clone());
        let mut r = Rng::new(seed, 1, 0);
        for _ in 0..200 {
            let o = vec3(r.f32() * 6.0 - 3.0, r.f32() * 6.0 - 3.0, r.f32() * 6.0 - 3.0);
            let ray = Ray { o, d: uniform_sphere(r.f32x2()) };
            let brute = prims.iter().filter_map(|p| p.intersect(&ray, f32::INFINITY).map(|h| (h.0, p.shape()))).min_by(|a, b| a.0.total_cmp(&b.0));
            let got = bvh.intersect(&ray, f32::INFINITY).map(|h| (h.t, bvh.prims[h.prim as usize].shape()));
            match (brute, got) {
                (None, None) => {}
                (Some(a), Some(b)) => prop_assert!(a.1 == b.1 || (a.0 - b.0).abs() < 1e-5, "{:?} vs {:?}", a, b),
                other => prop_assert!(false, "mismatch {:?}", other),
            }
        }
    }

    /// `any_in_box` finds the primitives whose bounds overlap a box, and
    /// only those: with a predicate that picks one shape, it answers as a
    /// scan of every primitive does.
    #[test]
    fn boxes_find_what_a_scan_finds(seed in 0u64..1000, n in 1usize..300) {
        let prims = random_scene(seed, n);
        let bvh = Bvh::build(prims.clone());
        let mut r = Rng::new(seed, 2, 0);
        let overlaps = |p: &Prim, lo: Vec3, hi: Vec3| {
            let (a, b) = p.bounds();
            a.x <= hi.x && a.y <= hi.y && a.z <= hi.z && b.x >= lo.x && b.y >= lo.y && b.z >= lo.z
        };
        let mut found = 0;
        for _ in 0..200 {
            let c = vec3(r.f32() * 6.0 - 3.0, r.f32() * 6.0 - 3.0, r.f32() * 6.0 - 3.0);
            let (lo, hi) = (c - Vec3::splat(r.f32() * 0.5), c + Vec3::splat(r.f32() * 0.5));
            let shape = (r.f32() * n as f32) as u32;
            let pick = |p: &Prim| p.shape() % 2 == shape % 2;
            let brute = prims.iter().any(|p| overlaps(p, lo, hi) && pick(p));
            prop_assert_eq!(bvh.any_in_box(lo, hi, pick), brute);
            found += brute as u32;
        }
        prop_assert!(n < 40 || found > 0);
    }
}

/// Spheres at geometrically shrinking distances along an axis: each
/// binned split peels off only the few in the outer bins, so an
/// uncapped build goes far deeper than the traversal stack allows.
#[test]
fn a_chain_built_to_defeat_the_sah_stays_within_the_stack() {
    let mut prims = Vec::new();
    let mut x = 1.0f32;
    while x > 1e-40 {
        let shape = prims.len() as u32;
        prims.push(Prim::Sphere {
            center: vec3(x, 0.0, 0.0),
            radius: x * 0.01,
            shape,
        });
        x /= 1.02;
    }
    let bvh = Bvh::build(prims.clone());
    fn depth(w: &[Node4], n: u32) -> usize {
        let node = &w[n as usize];
        let inner = (0..4).filter(|&s| node.valid & (1 << s) != 0 && node.count[s] == 0);
        1 + inner.map(|s| depth(w, node.child[s])).max().unwrap_or(0)
    }
    let d = depth(&bvh.wide, 0);
    // Uncapped, this chain's wide tree is 44 levels deep.
    assert!(
        d <= 42,
        "wide depth {d}: beyond what the traversal stack holds"
    );
    // Rays across each sphere and along the chain from both ends.
    let mut rays: Vec<Ray> = prims
        .iter()
        .step_by(7)
        .map(|p| {
            let (lo, hi) = p.bounds();
            Ray {
                o: (lo + hi) * 0.5 + vec3(0.0, 2.0, 0.0),
                d: vec3(0.0, -1.0, 0.0),
            }
        })
        .collect();
    rays.push(Ray {
        o: vec3(-1.0, 0.0, 0.0),
        d: vec3(1.0, 0.0, 0.0),
    });
    rays.push(Ray {
        o: vec3(3.0, 0.0, 0.0),
        d: vec3(-1.0, 0.0, 0.0),
    });
    for ray in &rays {
        let brute = prims
            .iter()
            .filter_map(|p| p.intersect(ray, f32::INFINITY).map(|h| h.0))
            .min_by(f32::total_cmp);
        let got = bvh.intersect(ray, f32::INFINITY).map(|h| h.t);
        assert_eq!(brute, got, "{:?}", ray.o);
    }
}

#[test]
fn four_wide_box_test_matches_the_scalar_one() {
    let mut r = Rng::new(3, 0, 0);
    let v = |r: &mut Rng, s: f32| {
        vec3(
            r.f32() * s - s / 2.0,
            r.f32() * s - s / 2.0,
            r.f32() * s - s / 2.0,
        )
    };
    for _ in 0..20_000 {
        let mut w = Node4 {
            min: [[0.0; 4]; 3],
            max: [[0.0; 4]; 3],
            child: [0; 4],
            count: [0; 4],
            valid: 0b1011,
        };
        let mut boxes = Vec::new();
        for k in 0..4 {
            let (a, b) = (v(&mut r, 4.0), v(&mut r, 4.0));
            // Some boxes flat along an axis, as a wall's triangles are.
            let (mut lo, hi) = (a.min(b), a.max(b));
            if k == 2 {
                lo.y = hi.y;
            }
            for axis in 0..3 {
                w.min[axis][k] = lo[axis];
                w.max[axis][k] = hi[axis];
            }
            boxes.push(Node {
                min: lo,
                max: hi,
                first: 0,
                count: 0,
            });
        }
        let o = v(&mut r, 6.0);
        let mut d = v(&mut r, 2.0);
        if r.f32() < 0.2 {
            d.x = 0.0; // axis-parallel rays: infinite reciprocals
        }
        let inv = vec3(1.0 / d.x, 1.0 / d.y, 1.0 / d.z);
        let tmax = r.f32() * 8.0;
        let (mask, enter) = slab4(&w, o, inv, tmax);
        for (k, b) in boxes.iter().enumerate() {
            let e = slab(b, o, inv);
            let want = e < tmax && w.valid & (1 << k) != 0;
            assert_eq!(mask & (1 << k) != 0, want, "box {k} {b:?} o {o:?} d {d:?}");
            if want {
                assert_eq!(enter[k], e);
            }
        }
    }
}

#[test]
fn sphere_hits_from_outside_and_inside() {
    let s = Prim::Sphere {
        center: vec3(0.0, 0.0, 5.0),
        radius: 1.0,
        shape: 0,
    };
    let (t, ..) = s
        .intersect(
            &Ray {
                o: Vec3::ZERO,
                d: vec3(0.0, 0.0, 1.0),
            },
            f32::INFINITY,
        )
        .unwrap();
    assert!((t - 4.0).abs() < 1e-5);
    let (t, ..) = s
        .intersect(
            &Ray {
                o: vec3(0.0, 0.0, 5.0),
                d: vec3(1.0, 0.0, 0.0),
            },
            f32::INFINITY,
        )
        .unwrap();
    assert!((t - 1.0).abs() < 1e-5);
}

#[test]
fn offset_rays_do_not_rehit_their_surface() {
    // A large, far-away triangle hit at a point of magnitude ~1e3.
    let p0 = vec3(1000.0, -1000.0, -1000.0);
    let tri = Prim::Triangle {
        p0,
        e1: vec3(0.0, 2000.0, 0.0),
        e2: vec3(0.0, 0.0, 2000.0),
        shape: 0,
        index: 0,
    };
    let n = vec3(-1.0, 0.0, 0.0);
    let mut r = Rng::new(9, 0, 0);
    for _ in 0..10_000 {
        let p = vec3(1000.0, r.f32() * 1800.0 - 900.0, r.f32() * 1800.0 - 900.0);
        let mut d = uniform_sphere(r.f32x2());
        if d.dot(n) < 0.0 {
            d = -d;
        }
        let o = offset_origin(p, n, d);
        assert!(
            tri.intersect(&Ray { o, d }, f32::INFINITY).is_none(),
            "self-hit at {p:?} dir {d:?}"
        );
    }
}
