//! One photon-mapping iteration (paper Fig. 3, lines 4–13) at a given
//! global radius and seed, in memory independent of the photon count:
//!
//! 1. **Eye pass.** A jittered eye sample per pixel and `sample_count`
//!    (so antialiasing converges too) follows delta BSDFs, adds emission seen
//!    directly or through specular chains, and stops at the first non-delta
//!    surface as a *visible point* (as in pbrt-v4's SPPM).
//! 2. **Grid.** Visible points go into a hashed uniform grid with cells of
//!    1.5 kernel supports ([`super::grid`]).
//! 3. **Photon pass.** Photons leave the lights in proportion to power, are
//!    traced through specular chains with Russian roulette, and at each
//!    non-delta hit are splatted into the visible points within the kernel
//!    support: Eq. 1, `L ≈ Σ_j k_r(x_j − x) γ_j`, with `γ_j = f_r Φ_j` and the
//!    photon flux `Φ_j` already divided by the photon count M. Photons are
//!    traced in batches of 4096 (one random stream each); a hit in a cell
//!    with no visible point within one cell is dropped at once (it could
//!    not deposit), the others are collected until a worker holds about
//!    one per visible point, sorted by grid cell and splatted
//!    ([`super::splat`]). The buffer is bounded by the image size, so memory
//!    does not depend on the photon count.
//!
//! Splats are summed in 64-bit fixed point, one accumulator per worker:
//! integer sums do not depend on the order, so the image depends only on the
//! seed, never on the thread count.

use super::bsdf::{fresnel_conductor, fresnel_dielectric, reflect, refract, thin_reflectance};
use super::bvh::Ray;
use super::grid::{Grid, VisiblePoint};
use super::microfacet::RoughConductor;
use super::sampling::{Rng, cosine_hemisphere, stream};
use super::splat::{KernelWeight, PhotonHit, Splatter};
use super::world::{SurfacePoint, World};
use crate::image::Image;
use crate::kernel::Kernel;
use crate::math::{Vec3, vec3};
use crate::os::process_cpu_seconds;
use crate::scene::{BsdfKind, Rgb};
use rayon::prelude::*;
use std::f32::consts::FRAC_1_PI;
use std::sync::atomic::{AtomicU64, Ordering};

/// Per-iteration parameters from the driver.
pub struct IterationParams<'a> {
    /// Global gather radius r_i (world units).
    pub radius: f64,
    pub seed: u64,
    pub photons: u64,
    pub kernel: Kernel,
    /// Polled between rows and photon batches; `true` aborts the iteration.
    pub cancelled: &'a (dyn Fn() -> bool + Sync),
}

/// What an iteration did, and the wall and CPU time of its phases (for
/// benchmarks).
#[derive(Clone, Copy, Debug, Default)]
pub struct Stats {
    pub eye_samples: u64,
    pub visible_points: u64,
    pub photon_paths: u64,
    pub photon_deposits: u64,
    pub eye_seconds: f64,
    pub eye_cpu_seconds: f64,
    pub photon_seconds: f64,
    pub photon_cpu_seconds: f64,
}

/// Wall and CPU seconds since a starting point.
struct Timer {
    wall: std::time::Instant,
    cpu: f64,
}

impl Timer {
    fn start() -> Timer {
        Timer {
            wall: std::time::Instant::now(),
            cpu: process_cpu_seconds(),
        }
    }
    fn stop(&self) -> (f64, f64) {
        (
            self.wall.elapsed().as_secs_f64(),
            process_cpu_seconds() - self.cpu,
        )
    }
}

/// The iteration was cancelled.
#[derive(Debug)]
pub struct Cancelled;

/// Light transport direction: eye paths carry radiance (and pick up the
/// η² factor on refraction), photons carry flux (importance transport).
#[derive(Clone, Copy, PartialEq)]
enum Mode {
    Radiance,
    Importance,
}

enum Scatter {
    /// A non-delta (diffuse) surface, with its albedo and the geometric
    /// normal on the side of the incoming direction.
    Diffuse {
        albedo: Rgb,
        n: Vec3,
    },
    /// A sampled delta lobe, or a sampled direction of a glossy lobe
    /// (`weight` = f cos θ / pdf).
    Specular {
        dir: Vec3,
        weight: Rgb,
    },
    Absorbed,
}

/// The interaction at `sp` for a path arriving from direction `wi`
/// (pointing away from the surface).
fn scatter(world: &World, sp: &SurfacePoint, wi: Vec3, rng: &mut Rng, mode: Mode) -> Scatter {
    let bsdf = &world.shapes[sp.shape as usize].bsdf;
    let cos_g = wi.dot(sp.ng);
    let front = cos_g > 0.0;
    let ng = if front { sp.ng } else { -sp.ng };
    let ns = if sp.ns.dot(ng) >= 0.0 { sp.ns } else { -sp.ns };
    let specular = |dir: Vec3, weight: Rgb, crosses: bool| {
        // Shading normals must not send a path through the wrong side.
        if (dir.dot(ng) < 0.0) != crosses {
            Scatter::Absorbed
        } else {
            Scatter::Specular { dir, weight }
        }
    };
    match &bsdf.kind {
        BsdfKind::Diffuse { reflectance } => {
            if front || bsdf.two_sided {
                Scatter::Diffuse {
                    albedo: reflectance.eval(sp.uv),
                    n: ng,
                }
            } else {
                Scatter::Absorbed
            }
        }
        BsdfKind::Conductor {
            specular_reflectance,
            eta_k,
        } => {
            if !(front || bsdf.two_sided) {
                return Scatter::Absorbed;
            }
            let f = match eta_k {
                Some((eta, k)) => fresnel_conductor(wi.dot(ns).clamp(1e-6, 1.0), *eta, *k),
                None => Vec3::ONE,
            };
            specular(
                reflect(wi, ns),
                specular_reflectance.eval(sp.uv).mul_elem(f),
                false,
            )
        }
        BsdfKind::RoughConductor {
            distribution,
            alpha_u,
            alpha_v,
            specular_reflectance,
            eta_k,
        } => {
            if !(front || bsdf.two_sided) {
                return Scatter::Absorbed;
            }
            // Glossy reflection is followed by sampling the BSDF, one new
            // direction per path and iteration (stochastic PPM, Sec. 4.3):
            // eye paths and photons continue like on a delta surface, with
            // weight f cos θ_o / pdf. The local frame is `ns` with the
            // tangents of `Vec3::basis` (Mitsuba orients alpha_u along
            // dp/du instead: anisotropic lobes may be rotated against it;
            // isotropic ones are the same).
            let rough = RoughConductor {
                distribution: *distribution,
                alpha_u: *alpha_u,
                alpha_v: *alpha_v,
                specular_reflectance: specular_reflectance.eval(sp.uv),
                eta_k: *eta_k,
            };
            let (s, t) = ns.basis();
            let local = vec3(wi.dot(s), wi.dot(t), wi.dot(ns));
            match rough.sample(local, rng.f32x2()) {
                Some(smp) => {
                    let dir = s * smp.wo.x + t * smp.wo.y + ns * smp.wo.z;
                    specular(dir, smp.weight, false)
                }
                None => Scatter::Absorbed,
            }
        }
        BsdfKind::Dielectric {
            eta,
            specular_reflectance,
            specular_transmittance,
        } => {
            // Orient by the true (unflipped-by-side) normal: outside is where sp.ns points.
            let n = if sp.ns.dot(sp.ng) >= 0.0 {
                sp.ns
            } else {
                -sp.ns
            };
            let cos_i = wi.dot(n);
            let (r, cos_t, eta_ti) = fresnel_dielectric(cos_i, *eta);
            if rng.f32() < r {
                specular(reflect(wi, n), specular_reflectance.eval(sp.uv), false)
            } else {
                let factor = if mode == Mode::Radiance {
                    eta_ti * eta_ti
                } else {
                    1.0
                };
                specular(
                    refract(wi, n, cos_t, eta_ti),
                    specular_transmittance.eval(sp.uv) * factor,
                    true,
                )
            }
        }
        BsdfKind::ThinDielectric {
            eta,
            specular_reflectance,
            specular_transmittance,
        } => {
            if rng.f32() < thin_reflectance(wi.dot(ns), *eta) {
                specular(reflect(wi, ns), specular_reflectance.eval(sp.uv), false)
            } else {
                specular(-wi, specular_transmittance.eval(sp.uv), true)
            }
        }
    }
}

/// Photons per random stream: a worker traces a whole batch.
const BATCH: u64 = 4096;

/// Longest specular chain followed when the scene sets no `max_depth`.
const MAX_BOUNCES: u32 = 256;

/// Traces one eye sample; pushes its visible point (if any) and returns the
/// emission it saw directly or through specular chains.
fn trace_eye(
    world: &World,
    mut ray: Ray,
    mut weight: Rgb,
    pixel: u32,
    rng: &mut Rng,
    vps: &mut Vec<VisiblePoint>,
) -> Rgb {
    let limits = world.limits;
    let max_depth = limits.max_depth.unwrap_or(u32::MAX);
    let mut emitted = Vec3::ZERO;
    let w0 = weight.max_elem().max(1e-30);
    for depth in 1..=MAX_BOUNCES.min(max_depth) {
        let Some(hit) = world.bvh.intersect(&ray, f32::INFINITY) else {
            break;
        };
        let sp = world.surface(&ray, &hit);
        let wi = -ray.d;
        if let Some(l) = world.shapes[sp.shape as usize].emission
            && wi.dot(sp.ng) > 0.0
        {
            emitted += weight.mul_elem(l);
        }
        match scatter(world, &sp, wi, rng, Mode::Radiance) {
            Scatter::Diffuse { albedo, n } => {
                if depth < max_depth {
                    vps.push(VisiblePoint {
                        p: sp.p,
                        n,
                        weight: weight.mul_elem(albedo) * FRAC_1_PI,
                        pixel,
                        depth,
                    });
                }
                break;
            }
            Scatter::Specular { dir, weight: w } => {
                weight = weight.mul_elem(w);
                if depth >= limits.rr_depth {
                    let q = (weight.max_elem() / w0).min(1.0);
                    if rng.f32() >= q {
                        break;
                    }
                    weight = weight / q;
                }
                if weight.is_zero() {
                    break;
                }
                ray = Ray::leaving(sp.p, sp.ng, dir);
            }
            Scatter::Absorbed => break,
        }
    }
    emitted
}

/// Traces one photon from a light chosen by power and records where it
/// meets non-delta surfaces near the visible points.
#[inline]
fn trace_photon(
    world: &World,
    grid: &Grid,
    max_depth: u32,
    photons: f64,
    rng: &mut Rng,
    hits: &mut Vec<PhotonHit>,
) {
    let (li, pl) = world.light_dist.sample(rng.f32());
    let (mut ray, w0) = world.emitters[li].emit(rng);
    let mut phi = w0 * (1.0 / (pl * photons) as f32);
    for depth in 1..MAX_BOUNCES.min(max_depth) {
        let Some(hit) = world.bvh.intersect(&ray, f32::INFINITY) else {
            break;
        };
        let sp = world.surface(&ray, &hit);
        match scatter(world, &sp, -ray.d, rng, Mode::Importance) {
            Scatter::Diffuse { albedo, n } => {
                if let Some(bucket) = grid.bucket(sp.p) {
                    hits.push(PhotonHit {
                        p: sp.p,
                        n,
                        phi,
                        depth,
                        bucket,
                    });
                }
                // Diffuse bounce with Russian roulette on the albedo.
                let q = albedo.max_elem().min(1.0);
                if q <= 0.0 || rng.f32() >= q {
                    break;
                }
                phi = phi.mul_elem(albedo) / q;
                let dir = cosine_hemisphere(n, rng.f32x2());
                ray = Ray::leaving(sp.p, n, dir);
            }
            Scatter::Specular { dir, weight } => {
                phi = phi.mul_elem(weight);
                if phi.is_zero() {
                    break;
                }
                ray = Ray::leaving(sp.p, sp.ng, dir);
            }
            Scatter::Absorbed => break,
        }
    }
}

/// Renders one iteration.
pub fn render(world: &World, it: &IterationParams) -> Result<(Image, Stats), Cancelled> {
    let eye_timer = Timer::start();
    let (mut image, vps) = eye_pass(world, it)?;
    let cam = &world.camera;
    let (eye_seconds, eye_cpu_seconds) = eye_timer.stop();
    let mut stats = Stats {
        eye_samples: (cam.width * cam.height) as u64 * cam.spp as u64,
        visible_points: vps.len() as u64,
        eye_seconds,
        eye_cpu_seconds,
        ..Stats::default()
    };
    if vps.is_empty() || it.photons == 0 {
        return Ok((image, stats));
    }
    let photon_timer = Timer::start();
    stats.photon_deposits = photon_pass(world, it, &vps, &mut image)?;
    stats.photon_paths = it.photons;
    (stats.photon_seconds, stats.photon_cpu_seconds) = photon_timer.stop();
    Ok((image, stats))
}

/// Step 1, the eye pass, row by row (rows are concatenated in order): the
/// image of the emission seen directly or through specular chains, and the
/// visible points in pixel order.
fn eye_pass(world: &World, it: &IterationParams) -> Result<(Image, Vec<VisiblePoint>), Cancelled> {
    let cam = &world.camera;
    let (w, h, spp) = (cam.width, cam.height, cam.spp);
    let inv_spp = 1.0 / spp as f32;
    let rows: Vec<(Vec<VisiblePoint>, Vec<Rgb>)> = (0..h)
        .into_par_iter()
        .map(|y| {
            if (it.cancelled)() {
                return Err(Cancelled);
            }
            let mut vps = Vec::with_capacity(w * spp as usize);
            let mut direct = vec![Vec3::ZERO; w];
            for (x, d) in direct.iter_mut().enumerate() {
                let pixel = (y * w + x) as u32;
                let mut rng = Rng::new(it.seed, stream::EYE, pixel as u64);
                for _ in 0..spp {
                    let (jx, jy) = rng.f32x2();
                    // A new lens sample per eye sample and iteration (the
                    // stochastic PPM of Sec. 4.3); a pinhole draws none,
                    // so its random sequence is unchanged.
                    let lens = if cam.has_lens() {
                        rng.f32x2()
                    } else {
                        (0.5, 0.5)
                    };
                    let ray = cam.ray(x as f32 + jx, y as f32 + jy, lens);
                    *d += trace_eye(world, ray, Vec3::splat(inv_spp), pixel, &mut rng, &mut vps);
                }
            }
            Ok((vps, direct))
        })
        .collect::<Result<_, _>>()?;
    let mut image = Image::new(w, h);
    let mut vps = Vec::new();
    for (y, (row_vps, direct)) in rows.into_iter().enumerate() {
        for (x, d) in direct.iter().enumerate() {
            image.set(x, y, [d.x, d.y, d.z]);
        }
        vps.extend(row_vps);
    }
    Ok((image, vps))
}

/// Steps 2 and 3: the grid over the visible points, the photons in fixed
/// batches (each with its own random stream), and the splatted sums added
/// to `image` (L = weight · Σ k Φ). Returns the number of deposits.
fn photon_pass(
    world: &World,
    it: &IterationParams,
    vps: &[VisiblePoint],
    image: &mut Image,
) -> Result<u64, Cancelled> {
    let support = (it.kernel.support() * it.radius) as f32;
    let grid = Grid::build(vps, support);
    let m = it.photons as f64;
    let phi_max = world
        .emitters
        .iter()
        .zip(0..)
        .map(|(e, k)| e.max_weight() as f64 / (world.light_dist.pdf(k) * m))
        .fold(0.0, f64::max);
    // Fixed-point unit: the largest possible single splat maps to 2^32.
    let c_max = it.kernel.peak2(it.radius) * phi_max;
    let inv_unit = (1u64 << 32) as f64 / c_max;
    let weight = KernelWeight::new(it.kernel, it.radius, inv_unit);
    let batches = it.photons.div_ceil(BATCH);
    let max_depth = world.limits.max_depth.unwrap_or(u32::MAX);
    let next_batch = AtomicU64::new(0);
    // Hits are splatted once a worker holds about as many as there are
    // visible points: then each grid cell has several hits per splat and
    // its entries and accumulators are loaded once for all of them (about
    // 10 % faster than splatting every 4096-photon batch). The buffer is
    // bounded by the image, not by the photon count.
    let window = vps.len().max(BATCH as usize);
    // One integer accumulator per worker; integer sums do not depend on which
    // worker traced which batch, so the result is the same on any thread count.
    let workers = rayon::current_num_threads().max(1);
    let partials: Vec<Splatter> = (0..workers)
        .into_par_iter()
        .map(|_| {
            let mut w = Splatter::new(vps.len(), window + 4 * BATCH as usize);
            loop {
                let b = next_batch.fetch_add(1, Ordering::Relaxed);
                if b >= batches {
                    break;
                }
                if (it.cancelled)() {
                    return Err(Cancelled);
                }
                let mut rng = Rng::new(it.seed, stream::PHOTON, b);
                for _ in b * BATCH..((b + 1) * BATCH).min(it.photons) {
                    trace_photon(world, &grid, max_depth, m, &mut rng, &mut w.hits);
                }
                if w.hits.len() >= window {
                    w.flush(&grid, &weight, support, max_depth);
                }
            }
            w.flush(&grid, &weight, support, max_depth);
            Ok(w)
        })
        .collect::<Result<_, _>>()?;
    let unit = 1.0 / inv_unit;
    for (slot, &vp) in grid.entry_vp.iter().enumerate() {
        let v = &vps[vp as usize];
        let mut s = [0u64; 3];
        for w in &partials {
            (0..3).for_each(|c| s[c] += w.acc[slot][c]);
        }
        let px = 3 * v.pixel as usize;
        image.data[px] += v.weight.x * (s[0] as f64 * unit) as f32;
        image.data[px + 1] += v.weight.y * (s[1] as f64 * unit) as f32;
        image.data[px + 2] += v.weight.z * (s[2] as f64 * unit) as f32;
    }
    Ok(partials.iter().map(|w| w.deposits).sum())
}
