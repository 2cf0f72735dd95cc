//! The grid's queries against a brute-force scan, in every SIMD form.

use super::*;
use crate::math::vec3;
use crate::render::sampling::{Rng, uniform_sphere};
use proptest::prelude::{ProptestConfig, prop_assert, prop_assert_eq, proptest};

/// Visible points on three planes (two axis-aligned, at the bounds, and
/// one tilted) and scattered on a sphere, as a scene's would lie.
fn visible_points(seed: u64, n: usize) -> Vec<VisiblePoint> {
    let mut r = Rng::new(seed, 0, 0);
    (0..n)
        .map(|i| {
            let (u, v) = r.f32x2();
            let (p, normal) = match i % 4 {
                0 => (
                    vec3(u * 2.0 - 1.0, -1.0, v * 2.0 - 1.0),
                    vec3(0.0, 1.0, 0.0),
                ),
                1 => (
                    vec3(-1.0, u * 2.0 - 1.0, v * 2.0 - 1.0),
                    vec3(1.0, 0.0, 0.0),
                ),
                2 => {
                    let t = vec3(0.6, 0.8, 0.0);
                    (vec3(u, v, u * 0.5) - t * vec3(u, v, 0.0).dot(t), t)
                }
                _ => {
                    let d = uniform_sphere((u, v));
                    (d * 0.5, d)
                }
            };
            VisiblePoint {
                p,
                n: normal,
                weight: Vec3::ONE,
                pixel: i as u32,
                depth: 1 + i as u32 % 3,
            }
        })
        .collect()
}

/// The brute-force comparison below covers both cell indexes: the
/// small supports of its range make sparse (hashed) grids, the large
/// ones dense grids.
#[test]
fn the_support_range_makes_both_kinds_of_cell_index() {
    let vps = visible_points(1, 3000);
    let dense = |support| matches!(Grid::build(&vps, support).index, CellIndex::Dense { .. });
    assert!(!dense(0.005));
    assert!(dense(0.4));
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(32))]
    /// The grid finds exactly the visible points a brute-force scan
    /// with the same criteria finds, with the same squared distances.
    #[test]
    fn grid_queries_agree_with_brute_force(seed in 0u64..10_000, n in 1usize..3000, support in 0.005f32..0.4) {
        let vps = visible_points(seed, n);
        let grid = Grid::build(&vps, support);
        let mut r = Rng::new(seed, 1, 0);
        for q in 0..300 {
            // Photons near the visible points (on their surfaces) and anywhere.
            let (p, normal) = if q % 3 == 0 {
                (vec3(r.f32() * 3.0 - 1.5, r.f32() * 3.0 - 1.5, r.f32() * 3.0 - 1.5), uniform_sphere(r.f32x2()))
            } else {
                let v = &vps[(r.f32() * n as f32) as usize % n];
                (v.p + uniform_sphere(r.f32x2()) * (support * r.f32()), v.n)
            };
            let mut got = Vec::new();
            grid.for_each_near(p, normal, support, |slot, depth, d2| {
                got.push((grid.entry_vp[slot], depth, d2.to_bits()));
            });
            let query = Query { p, n: normal, r2: support * support, slab: PLANE_TOLERANCE * support, agree: NORMAL_AGREEMENT };
            for j in (0..n).step_by(LANES) {
                let slow = grid.near_scalar(j, &query);
                let fast = grid.near::<false>(j, &query);
                prop_assert_eq!(fast.0, slow.0);
                prop_assert_eq!(fast.1.map(f32::to_bits), slow.1.map(f32::to_bits));
                if has_avx2() {
                    let wide = grid.near::<true>(j, &query);
                    prop_assert_eq!(wide.0, slow.0);
                    prop_assert_eq!(wide.1.map(f32::to_bits), slow.1.map(f32::to_bits));
                }
            }
            got.sort_unstable();
            let slab = PLANE_TOLERANCE * support;
            let mut want: Vec<_> = (0..n)
                .filter_map(|i| {
                    let v = &vps[i];
                    let d = v.p - p;
                    (d.length_squared() < support * support
                        && v.n.dot(normal) > NORMAL_AGREEMENT
                        && normal.dot(d).abs() <= slab)
                        .then_some((i as u32, v.depth as u8, d.length_squared().to_bits()))
                })
                .collect();
            want.sort_unstable();
            // A photon dropped as traced (no bucket) has nothing near it.
            if grid.cell(p).is_none() {
                prop_assert!(want.is_empty(), "dropped a photon with {} points near", want.len());
            }
            prop_assert_eq!(got, want);
            // The volume query: every point within the support, any normal.
            let mut within = Vec::new();
            grid.for_each_within(p, support, |slot, _, _| within.push(grid.entry_vp[slot]));
            within.sort_unstable();
            let all: Vec<u32> = (0..n as u32)
                .filter(|&i| (vps[i as usize].p - p).length_squared() < support * support)
                .collect();
            prop_assert_eq!(within, all);
        }
    }
}
