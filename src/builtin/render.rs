//! One photon-mapping iteration (paper Fig. 3, lines 4–13) at a given
//! global radius and seed, in memory independent of the photon count:
//!
//! 1. **Eye pass.** A jittered eye sample per pixel and `sample_count`
//!    (so antialiasing converges too) follows delta BSDFs, adds emission seen
//!    directly or through specular chains, and stops at the first non-delta
//!    surface as a *visible point* (as in pbrt-v4's SPPM).
//! 2. **Grid.** Visible points go into a hashed uniform grid with cells of
//!    twice the kernel support.
//! 3. **Photon pass.** Photons leave the lights in proportion to power, are
//!    traced through specular chains with Russian roulette, and at each
//!    non-delta hit are splatted into the visible points within the kernel
//!    support: Eq. 1, `L ≈ Σ_j k_r(x_j − x) γ_j`, with `γ_j = f_r Φ_j` and the
//!    photon flux `Φ_j` already divided by the photon count M. No photon is
//!    stored.
//!
//! Splats are summed in 64-bit fixed point with atomic adds: integer sums do
//! not depend on the order, so the image depends only on the seed, never on
//! the thread count.

use super::bsdf::{fresnel_conductor, fresnel_dielectric, reflect, refract, thin_reflectance};
use super::geometry::{Ray, offset_origin};
use super::math::{Vec3, vec3};
use super::sampling::{Rng, cosine_hemisphere, stream};
use super::scene::{BsdfKind, Rgb};
use super::world::{SurfacePoint, World};
use crate::image::Image;
use crate::kernel::Kernel;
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

/// CPU time of the whole process so far, in seconds.
pub fn process_cpu_seconds() -> f64 {
    let mut ts = libc::timespec { tv_sec: 0, tv_nsec: 0 };
    // SAFETY: clock_gettime writes into the timespec we own.
    unsafe {
        libc::clock_gettime(libc::CLOCK_PROCESS_CPUTIME_ID, &mut ts);
    }
    ts.tv_sec as f64 + ts.tv_nsec as f64 * 1e-9
}

/// Wall and CPU seconds since a starting point.
struct Timer(std::time::Instant, f64);

impl Timer {
    fn start() -> Timer {
        Timer(std::time::Instant::now(), process_cpu_seconds())
    }
    fn stop(&self) -> (f64, f64) {
        (self.0.elapsed().as_secs_f64(), process_cpu_seconds() - self.1)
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
    Diffuse { albedo: Rgb, n: Vec3 },
    /// A sampled delta lobe.
    Specular { dir: Vec3, weight: Rgb },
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
        if (dir.dot(ng) < 0.0) != crosses { Scatter::Absorbed } else { Scatter::Specular { dir, weight } }
    };
    match &bsdf.kind {
        BsdfKind::Diffuse { reflectance } => {
            if front || bsdf.two_sided {
                Scatter::Diffuse { albedo: *reflectance, n: ng }
            } else {
                Scatter::Absorbed
            }
        }
        BsdfKind::Conductor { specular_reflectance, eta_k } => {
            if !(front || bsdf.two_sided) {
                return Scatter::Absorbed;
            }
            let f = match eta_k {
                Some((eta, k)) => fresnel_conductor(wi.dot(ns).clamp(1e-6, 1.0), *eta, *k),
                None => Vec3::ONE,
            };
            specular(reflect(wi, ns), specular_reflectance.mul_elem(f), false)
        }
        BsdfKind::Dielectric { eta, specular_reflectance, specular_transmittance } => {
            // Orient by the true (unflipped-by-side) normal: outside is where sp.ns points.
            let n = if sp.ns.dot(sp.ng) >= 0.0 { sp.ns } else { -sp.ns };
            let cos_i = wi.dot(n);
            let (r, cos_t, eta_ti) = fresnel_dielectric(cos_i, *eta);
            if rng.f32() < r {
                specular(reflect(wi, n), *specular_reflectance, false)
            } else {
                let factor = if mode == Mode::Radiance { eta_ti * eta_ti } else { 1.0 };
                specular(refract(wi, n, cos_t, eta_ti), *specular_transmittance * factor, true)
            }
        }
        BsdfKind::ThinDielectric { eta, specular_reflectance, specular_transmittance } => {
            if rng.f32() < thin_reflectance(wi.dot(ns), *eta) {
                specular(reflect(wi, ns), *specular_reflectance, false)
            } else {
                specular(-wi, *specular_transmittance, true)
            }
        }
    }
}

/// Longest specular chain followed when the scene sets no `max_depth`.
const MAX_BOUNCES: u32 = 256;

/// A visible point: where an eye sample first meets a non-delta surface.
#[derive(Clone, Copy)]
struct VisiblePoint {
    p: Vec3,
    /// Geometric normal on the viewer's side.
    n: Vec3,
    /// Eye-path throughput times the BRDF value (albedo/π) and 1/spp.
    weight: Rgb,
    pixel: u32,
    /// Path segments from the camera to `p`.
    depth: u32,
}

/// Traces one eye sample; pushes its visible point (if any) and returns the
/// emission it saw directly or through specular chains.
fn trace_eye(world: &World, mut ray: Ray, mut weight: Rgb, pixel: u32, rng: &mut Rng, vps: &mut Vec<VisiblePoint>) -> Rgb {
    let limits = world.limits;
    let max_depth = limits.max_depth.unwrap_or(u32::MAX);
    let mut emitted = Vec3::ZERO;
    let w0 = weight.max_elem().max(1e-30);
    for depth in 1..=MAX_BOUNCES.min(max_depth) {
        let Some(hit) = world.bvh.intersect(&ray, f32::INFINITY) else { break };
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
                    vps.push(VisiblePoint { p: sp.p, n, weight: weight.mul_elem(albedo) * FRAC_1_PI, pixel, depth });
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
                ray = Ray { o: offset_origin(sp.p, sp.ng, dir), d: dir };
            }
            Scatter::Absorbed => break,
        }
    }
    emitted
}

/// Visible points in a hashed uniform grid, stored in bucket order.
struct Grid {
    origin: Vec3,
    inv_cell: f32,
    mask: u32,
    /// `starts[b]..starts[b+1]` are the entries of bucket `b`.
    starts: Vec<u32>,
    pos: Vec<Vec3>,
    normal: Vec<Vec3>,
    depth: Vec<u32>,
    /// Index of the visible point of each entry.
    vp: Vec<u32>,
    lo: Vec3,
    hi: Vec3,
}

#[inline]
fn hash_cell(x: i32, y: i32, z: i32) -> u32 {
    (x as u32).wrapping_mul(73_856_093) ^ (y as u32).wrapping_mul(19_349_663) ^ (z as u32).wrapping_mul(83_492_791)
}

impl Grid {
    fn build(vps: &[VisiblePoint], support: f32) -> Grid {
        let cell = 2.0 * support;
        let (mut lo, mut hi) = (Vec3::splat(f32::INFINITY), Vec3::splat(f32::NEG_INFINITY));
        for v in vps {
            lo = lo.min(v.p);
            hi = hi.max(v.p);
        }
        let buckets = (2 * vps.len()).next_power_of_two().max(2);
        let mask = buckets as u32 - 1;
        let inv_cell = 1.0 / cell;
        let key = |p: Vec3| {
            let c = (p - lo) * inv_cell;
            hash_cell(c.x.floor() as i32, c.y.floor() as i32, c.z.floor() as i32) & mask
        };
        let keys: Vec<u32> = vps.iter().map(|v| key(v.p)).collect();
        let mut starts = vec![0u32; buckets + 1];
        for &k in &keys {
            starts[k as usize + 1] += 1;
        }
        for b in 0..buckets {
            starts[b + 1] += starts[b];
        }
        let mut fill = starts.clone();
        let mut order = vec![0u32; vps.len()];
        for (i, &k) in keys.iter().enumerate() {
            order[fill[k as usize] as usize] = i as u32;
            fill[k as usize] += 1;
        }
        Grid {
            origin: lo,
            inv_cell,
            mask,
            starts,
            pos: order.iter().map(|&i| vps[i as usize].p).collect(),
            normal: order.iter().map(|&i| vps[i as usize].n).collect(),
            depth: order.iter().map(|&i| vps[i as usize].depth).collect(),
            vp: order,
            lo: lo - Vec3::splat(support),
            hi: hi + Vec3::splat(support),
        }
    }

    /// Calls `f(entry, d²)` for every visible point within `support` of `p`.
    #[inline]
    fn for_each_near(&self, p: Vec3, support: f32, mut f: impl FnMut(usize, f32)) {
        if p.x < self.lo.x || p.y < self.lo.y || p.z < self.lo.z || p.x > self.hi.x || p.y > self.hi.y || p.z > self.hi.z {
            return;
        }
        let a = (p - Vec3::splat(support) - self.origin) * self.inv_cell;
        let b = (p + Vec3::splat(support) - self.origin) * self.inv_cell;
        let (x0, y0, z0) = (a.x.floor() as i32, a.y.floor() as i32, a.z.floor() as i32);
        let (x1, y1, z1) = (b.x.floor() as i32, b.y.floor() as i32, b.z.floor() as i32);
        let mut seen = [u32::MAX; 27];
        let mut n = 0;
        let r2 = support * support;
        for x in x0..=x1 {
            for y in y0..=y1 {
                for z in z0..=z1 {
                    let bucket = hash_cell(x, y, z) & self.mask;
                    // Two cells may share a bucket: visit each bucket once.
                    if seen[..n].contains(&bucket) {
                        continue;
                    }
                    seen[n] = bucket;
                    n += 1;
                    let (s, e) = (self.starts[bucket as usize] as usize, self.starts[bucket as usize + 1] as usize);
                    for k in s..e {
                        let d2 = (self.pos[k] - p).length_squared();
                        if d2 < r2 {
                            f(k, d2);
                        }
                    }
                }
            }
        }
    }
}

/// Cosine between a visible point's normal and a photon's surface normal
/// above which the photon counts: it must hit the same side of a surface of
/// nearly the same orientation (no light through thin walls or around
/// corners).
const NORMAL_AGREEMENT: f32 = 0.8;

/// Renders one iteration.
pub fn render(world: &World, it: &IterationParams) -> Result<(Image, Stats), Cancelled> {
    let cam = &world.camera;
    let (w, h, spp) = (cam.width, cam.height, cam.spp);
    let inv_spp = 1.0 / spp as f32;

    // 1. Eye pass, row by row; rows are concatenated in order.
    let eye_timer = Timer::start();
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
                    let ray = cam.ray(x as f32 + jx, y as f32 + jy);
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
    let (eye_seconds, eye_cpu_seconds) = eye_timer.stop();
    let mut stats = Stats {
        eye_samples: (w * h) as u64 * spp as u64,
        visible_points: vps.len() as u64,
        eye_seconds,
        eye_cpu_seconds,
        ..Stats::default()
    };
    if vps.is_empty() || it.photons == 0 {
        return Ok((image, stats));
    }

    // 2. Grid over the visible points.
    let photon_timer = Timer::start();
    let radius = it.radius as f32;
    let support = (it.kernel.support() * it.radius) as f32;
    let grid = Grid::build(&vps, support);

    // 3. Photons, in fixed batches (each with its own random stream).
    let m = it.photons as f64;
    let phi_max = world.emitters.iter().zip(0..).map(|(e, k)| e.max_weight() as f64 / (world.light_dist.pdf(k) * m)).fold(0.0, f64::max);
    // Fixed-point unit: the largest possible single splat maps to 2^32.
    let c_max = it.kernel.peak2(it.radius) * phi_max;
    let inv_unit = (1u64 << 32) as f64 / c_max;
    let acc: Vec<[AtomicU64; 3]> = (0..vps.len()).map(|_| Default::default()).collect();
    const BATCH: u64 = 4096;
    let batches = it.photons.div_ceil(BATCH);
    let max_depth = world.limits.max_depth.unwrap_or(u32::MAX);
    let deposits = AtomicU64::new(0);
    (0..batches).into_par_iter().try_for_each(|b| {
        if (it.cancelled)() {
            return Err(Cancelled);
        }
        let mut rng = Rng::new(it.seed, stream::PHOTON, b);
        let mut local_deposits = 0u64;
        for _ in b * BATCH..((b + 1) * BATCH).min(it.photons) {
            let (li, pl) = world.light_dist.sample(rng.f32());
            let (mut ray, w0, _) = world.emitters[li].emit(&mut rng);
            let mut phi = w0 * (1.0 / (pl * m) as f32);
            for depth in 1..MAX_BOUNCES.min(max_depth) {
                let Some(hit) = world.bvh.intersect(&ray, f32::INFINITY) else { break };
                let sp = world.surface(&ray, &hit);
                let wi = -ray.d;
                match scatter(world, &sp, wi, &mut rng, Mode::Importance) {
                    Scatter::Diffuse { albedo, n } => {
                        grid.for_each_near(sp.p, support, |k, d2| {
                            if grid.normal[k].dot(n) > NORMAL_AGREEMENT && grid.depth[k] + depth <= max_depth {
                                let kr = it.kernel.eval2(d2 as f64, radius as f64) * inv_unit;
                                let a = &acc[grid.vp[k] as usize];
                                a[0].fetch_add((kr * phi.x as f64 + 0.5) as u64, Ordering::Relaxed);
                                a[1].fetch_add((kr * phi.y as f64 + 0.5) as u64, Ordering::Relaxed);
                                a[2].fetch_add((kr * phi.z as f64 + 0.5) as u64, Ordering::Relaxed);
                                local_deposits += 1;
                            }
                        });
                        // Diffuse bounce with Russian roulette on the albedo.
                        let q = albedo.max_elem().min(1.0);
                        if q <= 0.0 || rng.f32() >= q {
                            break;
                        }
                        phi = phi.mul_elem(albedo) / q;
                        let dir = cosine_hemisphere(n, rng.f32x2());
                        ray = Ray { o: offset_origin(sp.p, n, dir), d: dir };
                    }
                    Scatter::Specular { dir, weight } => {
                        phi = phi.mul_elem(weight);
                        if phi.is_zero() {
                            break;
                        }
                        ray = Ray { o: offset_origin(sp.p, sp.ng, dir), d: dir };
                    }
                    Scatter::Absorbed => break,
                }
            }
        }
        deposits.fetch_add(local_deposits, Ordering::Relaxed);
        Ok(())
    })?;
    stats.photon_paths = it.photons;
    stats.photon_deposits = deposits.into_inner();
    (stats.photon_seconds, stats.photon_cpu_seconds) = photon_timer.stop();

    // 4. Resolve: L = weight · Σ k Φ.
    let unit = 1.0 / inv_unit;
    for (v, a) in vps.iter().zip(&acc) {
        let s = vec3(
            (a[0].load(Ordering::Relaxed) as f64 * unit) as f32,
            (a[1].load(Ordering::Relaxed) as f64 * unit) as f32,
            (a[2].load(Ordering::Relaxed) as f64 * unit) as f32,
        );
        let i = 3 * v.pixel as usize;
        image.data[i] += v.weight.x * s.x;
        image.data[i + 1] += v.weight.y * s.y;
        image.data[i + 2] += v.weight.z * s.z;
    }
    Ok((image, stats))
}
