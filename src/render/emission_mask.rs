//! Which pixels take `--emission-samples`' emission-only eye paths: those
//! whose emission can vary over the pixel. A fixed grid of probe rays
//! (2 × 2 per pixel, at fixed lens points) marks a probe where it meets
//! anything but a diffuse surface in vacuum (glass, mirrors, glossy and
//! composite BSDFs, media, the environment: emission may come through
//! them), and a pixel is chosen if a probe in its 3 × 3 neighbourhood is
//! marked or two of them see different emission (an emitter's edge).
//!
//! The choice is a function of the scene and the camera alone, never of
//! an iteration's random numbers, so the estimator stays unbiased whatever
//! it picks: a pixel it misses keeps its gathering samples' emission, a
//! pixel it picks averages more samples of the same integral.

use super::bvh::Ray;
use super::integrator::MAX_BOUNCES;
use super::world::World;
use crate::scene::BsdfKind;
use rayon::prelude::*;

/// Probe rays per pixel along each axis.
const PROBES: usize = 2;

/// What one probe ray sees first: `None` where emission may come through
/// what it meets, else the emission it sees (0 on a diffuse surface).
fn probe(world: &World, mut ray: Ray) -> Option<[u32; 3]> {
    let mut medium = world.camera_medium;
    for _ in 0..=MAX_BOUNCES {
        if medium.is_some() {
            return None;
        }
        let Some(hit) = world.bvh.intersect(&ray, f32::INFINITY) else {
            return world.environment.is_none().then_some([0; 3]);
        };
        let sp = world.surface(&ray, &hit);
        if world.passes(&sp) {
            (ray, medium) = world.leave(&sp, ray.d, medium);
            continue;
        }
        let shape = &world.shapes[sp.shape as usize];
        if !matches!(shape.bsdf.kind, BsdfKind::Diffuse { .. }) {
            return None;
        }
        let l = match shape.emission {
            Some(l) if ray.d.dot(sp.ng) < 0.0 => l,
            _ => Default::default(),
        };
        return Some([l.x.to_bits(), l.y.to_bits(), l.z.to_bits()]);
    }
    None
}

/// One flag per pixel (row-major): whether its emission may vary.
pub(super) fn varying_emission(world: &World) -> Vec<bool> {
    let cam = &world.camera;
    let (w, h) = (cam.width, cam.height);
    let (pw, ph) = (w * PROBES, h * PROBES);
    let step = 1.0 / PROBES as f32;
    let probes: Vec<Option<[u32; 3]>> = (0..ph * pw)
        .into_par_iter()
        .map(|k| {
            let (px, py) = (k % pw, k / pw);
            let (fx, fy) = ((px as f32 + 0.5) * step, (py as f32 + 0.5) * step);
            // Lens points spread like the pixel points (a pinhole ignores them).
            let lens = (
                ((px % PROBES) as f32 + 0.5) * step,
                ((py % PROBES) as f32 + 0.5) * step,
            );
            probe(world, cam.ray(fx, fy, lens))
        })
        .collect();
    (0..w * h)
        .map(|p| {
            let (x, y) = (p % w, p / w);
            let xs = (x.saturating_sub(1) * PROBES)..((x + 2).min(w) * PROBES);
            let ys = (y.saturating_sub(1) * PROBES)..((y + 2).min(h) * PROBES);
            let mut seen = None;
            for py in ys {
                for px in xs.clone() {
                    let Some(e) = probes[py * pw + px] else {
                        return true;
                    };
                    if *seen.get_or_insert(e) != e {
                        return true;
                    }
                }
            }
            false
        })
        .collect()
}
