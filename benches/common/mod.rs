//! What more than one bench uses: the probe rays of the BVH's rate.

use ppm_drive::render::bvh::Ray;
use ppm_drive::render::sampling::{Rng, uniform_sphere};
use ppm_drive::render::world::World;

/// 2^20 rays from random points in the scene's bounding sphere in uniformly
/// random directions (what photon paths look like to the BVH), the same on
/// every run.
pub fn probe_rays(world: &World) -> Vec<Ray> {
    let (centre, radius) = world.bounds;
    let mut rng = Rng::new(7, 0, 0);
    (0..1 << 20)
        .map(|_| Ray {
            o: centre + uniform_sphere(rng.f32x2()) * (radius * rng.f32().cbrt()),
            d: uniform_sphere(rng.f32x2()),
        })
        .collect()
}
