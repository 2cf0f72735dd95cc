//! Less bias where a surface ends at a wall (the paper's Sec. 7 names
//! "corners and boundaries" as future work). Eq. 1 divides the photons
//! found within the kernel's support by the kernel's whole mass; a visible
//! point closer than the support to a wall gathers only from the part of
//! the disc in front of the wall, so the estimate there is too dark (by up
//! to 1/2 at a wall, 3/4 in a corner, at any radius).
//!
//! The remedy measures that part: from each visible point, `rays` rays in
//! the tangent plane (evenly spaced, rotated by a random angle per point)
//! find how far the surface reaches in each direction before another
//! surface blocks it, up to the support s. In polar coordinates the
//! kernel's mass on the reachable region is
//! `(1/2π) ∫ F(min(t(θ), s)/s) dθ`, with `F` the kernel's cumulative mass
//! ([`Kernel::mass_within`]); the rays estimate it, and the point's weight
//! is divided by it. Away from walls every ray runs the whole support and
//! the weight is unchanged, so as the radius shrinks (Eq. 16's schedule)
//! the correction vanishes everywhere but on the walls themselves: the
//! estimator stays consistent.
//!
//! Only blocking surfaces count: a hit whose normal is within
//! [`NORMAL_AGREEMENT`] of the point's (a curved continuation of the same
//! surface, where the gather still finds photons) does not shorten a ray.
//! A surface that ends without a wall (a table's edge) is not corrected.
//!
//! A point with no possible blocker in the cube its rays stay in
//! ([`blocker_near`], a walk of the BVH's boxes) casts none: its share is
//! exactly 1, as its rays would find.
//!
//! Points in a medium get the 3-D form ([`share`]): the
//! share of the kernel's sphere that the point sees before a surface.

use super::bvh::{Prim, Ray};
use super::grid::{NORMAL_AGREEMENT, VisiblePoint};
use super::sampling::{Rng, sin_cos_turn, stream, uniform_sphere};
use super::world::World;
use crate::kernel::Kernel;
use crate::math::Vec3;
use rayon::prelude::*;

/// Most boundary rays per visible point (`--boundary-rays`).
pub const MAX_BOUNDARY_RAYS: u32 = 64;

/// The smallest share of the kernel a point's weight is divided by: a
/// point deep in a wedge sharper than about 35° keeps some darkening rather
/// than a large, noisy weight.
const MIN_SHARE: f32 = 0.1;

/// Divides each point's weight by its [`share`] at `support` (see the
/// module header): the share of the kernel's mass on its own side of any
/// wall, or for a point in a medium (zero normal) the share of the 3-D
/// kernel's sphere it sees. Point `k` draws from stream `BOUNDARY`, index
/// `first + k`, of the iteration's `seed`: the result does not depend on
/// threads.
pub(super) fn compensate(
    world: &World,
    points: &mut [VisiblePoint],
    first: u64,
    kernel: (Kernel, f32),
    rays: u32,
    seed: u64,
) {
    if rays == 0 {
        return;
    }
    points.par_iter_mut().enumerate().for_each(|(k, v)| {
        v.weight = v.weight / share(world, v, kernel, rays, seed, first + k as u64);
    });
}

/// What point `v`'s weight is divided by for a kernel of `support`: the
/// share of the kernel's mass in front of walls ([`reachable_share`]), or
/// in a medium (zero normal) the share of the 3-D kernel the point sees
/// ([`visible_share`]: the kernel loses the part beyond the medium's
/// boundary, or any surface, as no photon of the medium is behind it; `rays`
/// rays in opposite pairs of random directions), at least `MIN_SHARE`; 1
/// with no rays. Its draws are stream `BOUNDARY`, index `index`, of `seed`.
pub(super) fn share(
    world: &World,
    v: &VisiblePoint,
    (kernel, support): (Kernel, f32),
    rays: u32,
    seed: u64,
    index: u64,
) -> f32 {
    if rays == 0 || !blocker_near(world, v, support) {
        return 1.0;
    }
    let mut rng = Rng::new(seed, stream::BOUNDARY, index);
    let s = if v.n.is_zero() {
        visible_share(world, v.p, kernel, support, rays, &mut rng)
    } else {
        reachable_share(world, v.p, v.n, kernel, support, rays, rng.f32())
    };
    s.max(MIN_SHARE)
}

/// Whether a surface could shorten one of `v`'s rays of length `support`:
/// a primitive within the cube those rays stay in (their origins are
/// offset from the point, [`Ray::leaving`]) that, for a point on a surface,
/// is not a triangle whose normal agrees with the point's (a hit on one
/// leaves the ray its whole support, [`reachable_share`]). Where none is,
/// every ray would run the whole support: the share is exactly 1 and no ray
/// is cast (most points, away from walls). Errs towards casting: a normal
/// within 1e-4 of the threshold counts as a blocker.
fn blocker_near(world: &World, v: &VisiblePoint, support: f32) -> bool {
    let reach = support * (1.0 + 1e-5) + 4e-5 * v.p.abs().max_elem().max(1.0);
    let (lo, hi) = (v.p - Vec3::splat(reach), v.p + Vec3::splat(reach));
    let on_surface = !v.n.is_zero();
    world.bvh.any_in_box(lo, hi, |prim| match *prim {
        Prim::Triangle { e1, e2, .. } if on_surface => {
            e1.cross(e2).normalize().dot(v.n).abs() < NORMAL_AGREEMENT + 1e-4
        }
        _ => true,
    })
}

/// The estimated share of the 3-D kernel's mass around `p` that `p` sees:
/// the mean of `F₃(t / s)` over `rays` (rounded up to even) directions in
/// opposite pairs.
fn visible_share(
    world: &World,
    p: Vec3,
    kernel: Kernel,
    support: f32,
    rays: u32,
    rng: &mut Rng,
) -> f32 {
    let pairs = rays.div_ceil(2);
    let mut sum = 0.0f64;
    for _ in 0..pairs {
        let d = uniform_sphere(rng.f32x2());
        for d in [d, -d] {
            let t = world
                .bvh
                .intersect(&Ray { o: p, d }, support)
                .map_or(support, |h| h.t);
            sum += kernel.mass_within3((t / support) as f64);
        }
    }
    (sum / (2 * pairs) as f64) as f32
}

/// The estimated share of the kernel's mass around `p` (unit normal `n` on
/// the viewer's side) not cut off by a blocking surface: the mean of
/// `F(t_k / s)` over `rays` tangent directions at angles `2π (k + turn) / rays`.
fn reachable_share(
    world: &World,
    p: Vec3,
    n: Vec3,
    kernel: Kernel,
    support: f32,
    rays: u32,
    turn: f32,
) -> f32 {
    let (t1, t2) = n.basis();
    let mut sum = 0.0f64;
    for k in 0..rays {
        let (sin, cos) = sin_cos_turn((k as f32 + turn) / rays as f32);
        let ray = Ray::leaving(p, n, t1 * cos + t2 * sin);
        let t = match world.bvh.intersect(&ray, support) {
            Some(hit) if world.surface(&ray, &hit).ng.dot(n).abs() < NORMAL_AGREEMENT => hit.t,
            _ => support,
        };
        sum += kernel.mass_within((t / support) as f64);
    }
    (sum / rays as f64) as f32
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::math::vec3;
    use crate::scene::load_scene_str;
    use std::path::Path;

    /// A floor (y = 0, facing up) meeting two walls (x = 0 facing +x, z = 0
    /// facing +z) in a corner at the origin.
    fn wall_and_floor() -> World {
        let xml = r#"<scene version="3.0.0">
            <sensor type="perspective"><float name="fov" value="40"/>
                <transform name="to_world"><lookat origin="3,3,3" target="0,0,0" up="0,1,0"/></transform>
                <film type="hdrfilm"><integer name="width" value="8"/><integer name="height" value="8"/></film>
            </sensor>
            <shape type="rectangle">
                <transform name="to_world"><rotate x="1" angle="-90"/><scale value="4"/></transform>
            </shape>
            <shape type="rectangle">
                <transform name="to_world"><rotate y="1" angle="90"/><scale value="4"/></transform>
            </shape>
            <shape type="rectangle">
                <transform name="to_world"><scale value="4"/></transform>
            </shape>
            <emitter type="constant"/>
        </scene>"#;
        World::new(&load_scene_str(xml, "corner.xml", Path::new("."), &[]).unwrap()).unwrap()
    }

    /// The box kernel's share of a disc of radius 1 on one side of a chord
    /// at distance `d` from the centre.
    fn disc_share(d: f64) -> f64 {
        1.0 - (d.acos() - d * (1.0 - d * d).sqrt()) / std::f64::consts::PI
    }

    #[test]
    fn share_of_a_disc_cut_by_a_wall_matches_the_circular_segment() {
        let world = wall_and_floor();
        let up = vec3(0.0, 1.0, 0.0);
        let s = 0.2f32;
        for d in [0.0f32, 0.05, 0.1, 0.15, 0.19, 0.3] {
            let p = vec3(d, 0.0, 0.5);
            // Mean over rotations: the estimate is unbiased for the share.
            let n = 256;
            let mean: f64 = (0..n)
                .map(|i| {
                    let turn = (i as f32 + 0.5) / n as f32;
                    reachable_share(&world, p, up, Kernel::Box, s, 16, turn) as f64
                })
                .sum::<f64>()
                / n as f64;
            let want = if d >= s {
                1.0
            } else {
                disc_share((d / s) as f64)
            };
            assert!((mean - want).abs() < 2e-3, "d = {d}: {mean} vs {want}");
        }
    }

    #[test]
    fn share_of_a_ball_cut_by_a_plane_matches_the_spherical_cap() {
        let world = wall_and_floor();
        let s = 0.2f32;
        for d in [0.0f32, 0.05, 0.1, 0.19, 0.3] {
            // Above the floor, far from the walls; the mean over points.
            let p = vec3(1.5, d + 1e-4, 1.5);
            let n = 2000;
            let mean: f64 = (0..n)
                .map(|i| {
                    let mut rng = Rng::new(1, 0, i);
                    visible_share(&world, p, Kernel::Box, s, 8, &mut rng) as f64
                })
                .sum::<f64>()
                / n as f64;
            // The box kernel's share is 1 minus the cap's: (1 − h)²(2 + h)/4.
            let h = ((d + 1e-4) / s).min(1.0) as f64;
            let want = 1.0 - (1.0 - h).powi(2) * (2.0 + h) / 4.0;
            assert!((mean - want).abs() < 5e-3, "d = {d}: {mean} vs {want}");
        }
    }

    #[test]
    fn far_from_walls_nothing_changes() {
        let world = wall_and_floor();
        let up = vec3(0.0, 1.0, 0.0);
        for k in Kernel::ALL {
            let s = 0.2 * k.support() as f32;
            let p = vec3(s * 1.01, 0.0, 2.0);
            assert_eq!(reachable_share(&world, p, up, k, s, 8, 0.3), 1.0, "{k}");
        }
    }

    /// The cube test that spares rays: where it finds no blocker, the
    /// rays find the whole support (on the floor and in the air above it,
    /// at every distance from the walls); next to a wall it finds one.
    #[test]
    fn points_without_a_blocker_near_have_the_whole_share() {
        let world = wall_and_floor();
        let s = 0.2f32;
        let point = |p: Vec3, n: Vec3| VisiblePoint {
            p,
            n,
            weight: crate::scene::Rgb::splat(1.0),
            pixel: 0,
            depth: 1,
        };
        let (mut skipped, mut cast) = (0, 0);
        for i in 0..400 {
            let mut rng = Rng::new(3, 0, i);
            let (x, z) = (rng.f32() * 0.6, rng.f32() * 0.6);
            for v in [
                point(vec3(x, 0.0, z), vec3(0.0, 1.0, 0.0)),
                point(vec3(x, 0.05 + rng.f32() * 0.4, z), Vec3::ZERO),
            ] {
                let t = rng.f32();
                let rays = if v.n.is_zero() {
                    visible_share(&world, v.p, Kernel::Box, s, 8, &mut Rng::new(4, 0, i))
                } else {
                    reachable_share(&world, v.p, v.n, Kernel::Box, s, 8, t)
                };
                if blocker_near(&world, &v, s) {
                    cast += 1;
                } else {
                    skipped += 1;
                    assert_eq!(rays, 1.0, "{:?} {:?}", v.p, v.n);
                }
            }
        }
        assert!(
            skipped > 100 && cast > 100,
            "{skipped} skipped, {cast} cast"
        );
        let up = vec3(0.0, 1.0, 0.0);
        assert!(blocker_near(&world, &point(vec3(0.1, 0.0, 1.0), up), s));
        assert!(!blocker_near(&world, &point(vec3(0.3, 0.0, 1.0), up), s));
        assert!(blocker_near(
            &world,
            &point(vec3(0.3, 0.1, 1.0), Vec3::ZERO),
            s
        ));
        assert!(!blocker_near(
            &world,
            &point(vec3(0.3, 0.3, 1.0), Vec3::ZERO),
            s
        ));
    }

    #[test]
    fn a_wall_keeps_half_the_disc_and_a_corner_a_quarter() {
        let world = wall_and_floor();
        let up = vec3(0.0, 1.0, 0.0);
        let on_wall = vec3(1e-4, 0.0, 0.5);
        let share = reachable_share(&world, on_wall, up, Kernel::Box, 0.2, 64, 0.5);
        assert!((share - 0.5).abs() < 0.02, "wall: {share}");
        let corner = vec3(1e-4, 0.0, 1e-4);
        let share = reachable_share(&world, corner, up, Kernel::Box, 0.2, 64, 0.5);
        assert!((share - 0.25).abs() < 0.02, "corner: {share}");
    }
}
