//! One photon-mapping iteration (paper Fig. 3, lines 4–13) at a given
//! global radius and seed, in memory independent of the photon count:
//!
//! 1. **Eye pass** ([`super::eye`]): visible points where eye paths first
//!    meet a non-delta surface or scatter in a medium, and the emission
//!    they see on the way.
//! 2. **Grid.** Visible points go into a hashed uniform grid with cells of
//!    1.5 kernel supports ([`super::grid`]).
//! 3. **Photon pass.** Photons leave the lights (the environment too, from a
//!    disc facing the scene, [`super::environment`]) in proportion to power, are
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
//!
//! With local reference radii (`--radius-mode knn|footprint`) steps 2 and 3
//! are [`super::local`]'s instead: the photons are kept and gathered.

use super::boundary;
use super::bsdf::Transport;
use super::bvh::Ray;
use super::eye::{EyePoints, eye_pass};
use super::glossy::{GlossyHit, GlossyPoints, GlossySplatter};
use super::grid::{Grid, VisiblePoint};
use super::local::{self, Radii};
use super::medium::Flight;
use super::sampling::{Rng, cosine_hemisphere, stream};
use super::scatter::{Scatter, sample_lobe, scatter};
use super::splat::{KernelWeight, PhotonHit, Splatter, add_estimates};
use super::volume::{VolumeHit, VolumePoints, VolumeSplatter};
use super::world::{SurfacePoint, World};
use crate::image::Image;
use crate::kernel::Kernel;
use crate::math::Vec3;
use crate::os::process_cpu_seconds;
use crate::scene::Rgb;
use rayon::prelude::*;
use std::sync::atomic::{AtomicU64, Ordering};

/// Per-iteration parameters from the driver.
pub struct IterationParams<'a> {
    /// Global gather radius r_i (world units).
    pub radius: f64,
    /// Global volume gather radius (Eq. 20), for photons in media.
    pub radius3: f64,
    pub seed: u64,
    pub photons: u64,
    pub kernel: Kernel,
    /// Polled between rows and photon batches; `true` aborts the iteration.
    pub cancelled: &'a (dyn Fn() -> bool + Sync),
    /// Where the eye pass's draws come from.
    pub eye: EyeSampler,
    /// One radius for the image, or one per visible point (`--radius-mode`).
    pub radii: Radii,
    /// Eye samples per pixel, if not the camera's (`--photons auto`'s
    /// pilot and its choice, [`crate::run::pilot`]).
    pub eye_samples: Option<u32>,
}

impl IterationParams<'_> {
    /// Eye samples per pixel of this iteration in `world`.
    pub fn spp(&self, world: &World) -> u32 {
        self.eye_samples.unwrap_or(world.camera.spp).max(1)
    }
}

/// The eye pass's sampler (`--sampler`).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum EyeSampler {
    /// Independent draws from the iteration's seed: the paper's i.i.d.
    /// iterations.
    Independent,
    /// Iteration `index` (1-based) takes its points of each pixel's
    /// scrambled Sobol sequence seeded from the run's `master` seed
    /// ([`super::sobol`]).
    Stratified { master: u64, index: u64 },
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
    /// Wall seconds of the photon pass spent on the k-d trees and the
    /// gather, with local radii (0 in the global mode, whose splat runs
    /// inside the photon tracing).
    pub gather_seconds: f64,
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

/// Photons per random stream: a worker traces a whole batch.
pub(super) const BATCH: u64 = 4096;

/// Longest specular chain followed when the scene sets no `max_depth`.
pub(super) const MAX_BOUNCES: u32 = 256;

/// Where a traced photon's hits go: the splat's buffers ([`Deposits`]),
/// or the store of the local-radius modes ([`super::local`]).
pub(super) trait PhotonSink {
    /// A photon hit at `p` on a surface that gathers (normal `n` on the
    /// photon's side, `wi` towards where it came from).
    fn add(&mut self, p: Vec3, n: Vec3, wi: Vec3, phi: Rgb, depth: u32);
    /// A photon scattering in a medium at `p` (`wi` towards where it came from).
    fn add_in_medium(&mut self, p: Vec3, wi: Vec3, phi: Rgb, depth: u32);
}

/// Where photons are deposited: the visible points' grids and the hit buffers.
struct Deposits<'a> {
    grid: &'a Grid,
    glossy: Option<&'a Grid>,
    volume: Option<&'a Grid>,
    hits: &'a mut Vec<PhotonHit>,
    glossy_hits: &'a mut Vec<GlossyHit>,
    volume_hits: &'a mut Vec<VolumeHit>,
}

/// Records photon hits for the grids that have points near them.
impl PhotonSink for Deposits<'_> {
    #[inline]
    fn add(&mut self, p: Vec3, n: Vec3, wi: Vec3, phi: Rgb, depth: u32) {
        if let Some(cell) = self.grid.cell(p) {
            self.hits.push(PhotonHit {
                p,
                n,
                phi,
                depth,
                cell,
            });
        }
        if let Some(g) = self.glossy
            && g.cell(p).is_some()
        {
            self.glossy_hits.push(GlossyHit {
                p,
                n,
                wi,
                phi,
                depth,
            });
        }
    }

    #[inline]
    fn add_in_medium(&mut self, p: Vec3, wi: Vec3, phi: Rgb, depth: u32) {
        if let Some(g) = self.volume
            && g.cell(p).is_some()
        {
            self.volume_hits.push(VolumeHit { p, wi, phi, depth });
        }
    }
}

/// Traces one photon from a light chosen by power and records where it
/// meets non-delta surfaces, or scatters in media, near the visible points.
#[inline]
pub(super) fn trace_photon(
    world: &World,
    max_depth: u32,
    photons: f64,
    rng: &mut Rng,
    out: &mut impl PhotonSink,
) {
    let (li, pl) = world.light_dist.sample(rng.f32());
    let (mut ray, w0) = world.emitters[li].emit(rng);
    let mut phi = w0 * (1.0 / (pl * photons) as f32);
    let mut medium = world.emitter_media[li];
    let (mut depth, mut nulls) = (1, 0);
    while depth < MAX_BOUNCES.min(max_depth) {
        let hit = world.bvh.intersect(&ray, f32::INFINITY);
        if let Some(m) = medium {
            let m = &world.media[m as usize];
            let t_max = hit.map_or(f32::INFINITY, |h| h.t);
            match m.flight(t_max, rng.f32(), rng.f32()) {
                Flight::Scatter { t, weight } => {
                    // Stored with the flux it carries on (`super::volume`).
                    let p = ray.o + ray.d * t;
                    let carried = phi.mul_elem(weight.mul_elem(m.sigma_s));
                    out.add_in_medium(p, -ray.d, carried, depth);
                    // Russian roulette on the collision's weight.
                    let q = (carried.max_elem() / phi.max_elem()).min(1.0);
                    if q.is_nan() || q <= 0.0 || rng.f32() >= q {
                        break;
                    }
                    phi = carried / q;
                    ray = Ray {
                        o: p,
                        d: m.phase.sample(ray.d, rng.f32x2()),
                    };
                    depth += 1;
                    continue;
                }
                Flight::Pass { weight } => phi = phi.mul_elem(weight),
            }
        }
        let Some(hit) = hit else {
            break;
        };
        let sp = world.surface(&ray, &hit);
        if world.passes(&sp) {
            nulls += 1;
            if nulls > MAX_BOUNCES {
                break;
            }
            (ray, medium) = world.leave(&sp, ray.d, medium);
            continue;
        }
        let Some(dir) = photon_at_surface(world, &sp, -ray.d, depth, &mut phi, rng, out) else {
            break;
        };
        (ray, medium) = world.leave(&sp, dir, medium);
        depth += 1;
    }
}

/// A photon of flux `phi` arriving at `sp` from `wi`: deposits it where the
/// surface gathers and returns the direction it goes on in (with `phi`
/// updated), or `None` where it ends.
#[inline]
fn photon_at_surface(
    world: &World,
    sp: &SurfacePoint,
    wi: Vec3,
    depth: u32,
    phi: &mut Rgb,
    rng: &mut Rng,
    out: &mut impl PhotonSink,
) -> Option<Vec3> {
    // A blend or mask deposits before it chooses ([`super::compose`]):
    // the eye's choice there may gather what this photon's does not.
    let composite = world.shapes[sp.shape as usize].bsdf.kind.is_composite();
    if composite {
        let n = if wi.dot(sp.ng) > 0.0 { sp.ng } else { -sp.ng };
        out.add(sp.p, n, wi, *phi, depth);
    }
    match scatter(world, sp, wi, rng, Transport::Importance) {
        Scatter::Diffuse { albedo, n } => {
            if !composite {
                out.add(sp.p, n, wi, *phi, depth);
            }
            // Diffuse bounce with Russian roulette on the albedo.
            let q = albedo.max_elem().min(1.0);
            if q <= 0.0 || rng.f32() >= q {
                return None;
            }
            *phi = phi.mul_elem(albedo) / q;
            Some(cosine_hemisphere(n, rng.f32x2()))
        }
        Scatter::Glossy { lobe, frame, n, .. } => {
            if !composite {
                out.add(sp.p, n, wi, *phi, depth);
            }
            let (dir, weight) = sample_lobe(&lobe, &frame, n, wi, rng, Transport::Importance)?;
            // Russian roulette on the sampled weight.
            let q = weight.max_elem().min(1.0);
            if q <= 0.0 || rng.f32() >= q {
                return None;
            }
            *phi = phi.mul_elem(weight) / q;
            Some(dir)
        }
        Scatter::Specular { dir, weight } => {
            *phi = phi.mul_elem(weight);
            (!phi.is_zero()).then_some(dir)
        }
        Scatter::Absorbed => None,
    }
}

/// Renders one iteration.
pub fn render(world: &World, it: &IterationParams) -> Result<(Image, Stats), Cancelled> {
    let eye_timer = Timer::start();
    let (mut image, mut points) = eye_pass(world, it)?;
    if it.radii == Radii::Global {
        // With local radii each point's share is taken at its own radius.
        let (rays, (first, first3)) = (world.boundary_rays, points.boundary_firsts());
        let kernel = (it.kernel, (it.kernel.support() * it.radius) as f32);
        boundary::compensate(world, &mut points.diffuse, 0, kernel, rays, it.seed);
        boundary::compensate(world, &mut points.glossy, first, kernel, rays, it.seed);
        let kernel3 = (it.kernel, (it.kernel.support() * it.radius3) as f32);
        boundary::compensate(world, &mut points.volume, first3, kernel3, rays, it.seed);
    }
    let cam = &world.camera;
    let (eye_seconds, eye_cpu_seconds) = eye_timer.stop();
    let mut stats = Stats {
        eye_samples: (cam.width * cam.height) as u64 * it.spp(world) as u64,
        visible_points: (points.diffuse.len() + points.glossy.len() + points.volume.len()) as u64,
        eye_seconds,
        eye_cpu_seconds,
        ..Stats::default()
    };
    if stats.visible_points == 0 || it.photons == 0 {
        return Ok((image, stats));
    }
    let photon_timer = Timer::start();
    stats.photon_deposits = match &it.radii {
        Radii::Global => photon_pass(world, it, points, &mut image)?,
        Radii::Local(local) => {
            let (deposits, gather) = local::photon_pass(world, it, local, points, &mut image)?;
            stats.gather_seconds = gather;
            deposits
        }
    };
    stats.photon_paths = it.photons;
    (stats.photon_seconds, stats.photon_cpu_seconds) = photon_timer.stop();
    Ok((image, stats))
}

/// The grids an iteration's photons are splatted into, with their kernel
/// weights and supports.
struct Targets<'w> {
    grid: Grid,
    vps: Vec<VisiblePoint>,
    glossy: Option<GlossyPoints<'w>>,
    volume: Option<VolumePoints>,
    /// The surface kernel (fixed-point unit `1 / inv_unit`) and its support.
    weight: KernelWeight,
    support: f32,
    inv_unit: f64,
    /// The volume kernel at the volume radius (its own unit), and its support.
    weight3: KernelWeight,
    support3: f32,
    inv_unit3: f64,
    max_depth: u32,
}

/// One worker's splat sums.
struct Partial {
    diffuse: Splatter,
    glossy: GlossySplatter,
    volume: VolumeSplatter,
}

impl<'w> Targets<'w> {
    fn new(world: &World, it: &IterationParams, points: EyePoints<'w>) -> Targets<'w> {
        let support = (it.kernel.support() * it.radius) as f32;
        let support3 = (it.kernel.support() * it.radius3) as f32;
        let m = it.photons as f64;
        let phi_max = world
            .emitters
            .iter()
            .zip(0..)
            .map(|(e, k)| e.max_weight() as f64 / (world.light_dist.pdf(k) * m))
            .fold(0.0, f64::max);
        // Fixed-point units: the largest possible single diffuse splat maps
        // to 2^32, and so does a photon of the largest flux at the centre of
        // the volume kernel.
        let inv_unit = (1u64 << 32) as f64 / (it.kernel.peak2(it.radius) * phi_max);
        let inv_unit3 = (1u64 << 32) as f64 / (it.kernel.peak3(it.radius3) * phi_max);
        Targets {
            grid: Grid::build(&points.diffuse, support),
            vps: points.diffuse,
            glossy: GlossyPoints::build(points.glossy, points.lobes, support),
            volume: VolumePoints::build(points.volume, points.phases, support3),
            weight: KernelWeight::new(it.kernel, it.radius, inv_unit),
            support,
            inv_unit,
            weight3: KernelWeight::volume(it.kernel, it.radius3, inv_unit3),
            support3,
            inv_unit3,
            max_depth: world.limits.max_depth.unwrap_or(u32::MAX),
        }
    }

    fn partial(&self, window: usize) -> Partial {
        Partial {
            diffuse: Splatter::new(self.vps.len(), window + 4 * BATCH as usize),
            glossy: GlossySplatter::new(self.glossy.as_ref()),
            volume: VolumeSplatter::new(self.volume.as_ref()),
        }
    }

    /// Splats a worker's pending hits: the diffuse ones once there are
    /// `window` (or all, if `all`), the glossy and volume ones always.
    fn flush(&self, w: &mut Partial, window: usize, all: bool) {
        if all || w.diffuse.hits.len() >= window {
            (w.diffuse).flush(&self.grid, &self.weight, self.support, self.max_depth);
        }
        if let Some(gp) = &self.glossy {
            (w.glossy).flush(gp, &self.weight, self.support, self.max_depth);
        }
        if let Some(vp) = &self.volume {
            (w.volume).flush(vp, &self.weight3, self.support3, self.max_depth);
        }
    }

    /// Adds the workers' sums to `image`; returns the number of deposits.
    fn resolve(&self, partials: Vec<Partial>, image: &mut Image) -> u64 {
        add_estimates(image, &self.grid, &self.vps, 1.0 / self.inv_unit, |slot| {
            let mut s = [0u64; 3];
            for w in &partials {
                (0..3).for_each(|c| s[c] += w.diffuse.acc[slot][c]);
            }
            s.map(|v| v as f64)
        });
        if let Some(gp) = &self.glossy {
            gp.resolve(
                partials.iter().map(|w| &w.glossy.sums),
                1.0 / self.inv_unit,
                image,
            );
        }
        if let Some(vp) = &self.volume {
            vp.resolve(
                partials.iter().map(|w| &w.volume.sums),
                1.0 / self.inv_unit3,
                image,
            );
        }
        let deposits = partials
            .iter()
            .map(|w| w.diffuse.deposits + w.glossy.sums.deposits + w.volume.sums.deposits);
        deposits.sum()
    }
}

/// Steps 2 and 3: the grids over the visible points, the photons in fixed
/// batches (each with its own random stream), and the splatted sums added
/// to `image` (L = weight · Σ k Φ on diffuse points, weight · Σ k Φ f on
/// glossy ones, weight · Σ k³ Φ p in media). Returns the number of deposits.
fn photon_pass(
    world: &World,
    it: &IterationParams,
    points: EyePoints<'_>,
    image: &mut Image,
) -> Result<u64, Cancelled> {
    let targets = Targets::new(world, it, points);
    let m = it.photons as f64;
    let batches = it.photons.div_ceil(BATCH);
    let next_batch = AtomicU64::new(0);
    // Hits are splatted once a worker holds about as many as there are
    // visible points: then each grid cell has several hits per splat and
    // its entries and accumulators are loaded once for all of them (about
    // 10 % faster than splatting every 4096-photon batch). The buffer is
    // bounded by the image, not by the photon count.
    let window = targets.vps.len().max(BATCH as usize);
    // One integer accumulator per worker; integer sums do not depend on which
    // worker traced which batch, so the result is the same on any thread count.
    let workers = rayon::current_num_threads().max(1);
    let partials: Vec<Partial> = (0..workers)
        .into_par_iter()
        .map(|_| {
            let mut w = targets.partial(window);
            loop {
                let b = next_batch.fetch_add(1, Ordering::Relaxed);
                if b >= batches {
                    break;
                }
                if (it.cancelled)() {
                    return Err(Cancelled);
                }
                let mut rng = Rng::new(it.seed, stream::PHOTON, b);
                let mut out = Deposits {
                    grid: &targets.grid,
                    glossy: targets.glossy.as_ref().map(|g| &g.grid),
                    volume: targets.volume.as_ref().map(|v| &v.grid),
                    hits: &mut w.diffuse.hits,
                    glossy_hits: &mut w.glossy.hits,
                    volume_hits: &mut w.volume.hits,
                };
                for _ in b * BATCH..((b + 1) * BATCH).min(it.photons) {
                    trace_photon(world, targets.max_depth, m, &mut rng, &mut out);
                }
                targets.flush(&mut w, window, false);
            }
            targets.flush(&mut w, window, true);
            Ok(w)
        })
        .collect::<Result<_, _>>()?;
    Ok(targets.resolve(partials, image))
}
