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
//!    photon flux `Φ_j` already divided by the photon count M. Photons are
//!    traced in batches of 4096 (one random stream each); a hit in a cell
//!    with no visible point within one cell is dropped at once (it could
//!    not deposit), the others are collected until a worker holds about
//!    one per visible point, sorted by grid cell and splatted. The buffer is bounded by the image size, so
//!    memory does not depend on the photon count.
//!
//! Splats are summed in 64-bit fixed point, one accumulator per worker:
//! integer sums do not depend on the order, so the image depends only on the
//! seed, never on the thread count.

use super::bsdf::{fresnel_conductor, fresnel_dielectric, reflect, refract, thin_reflectance};
use super::bvh::Ray;
use super::sampling::{Rng, cosine_hemisphere, stream};
use super::world::{SurfacePoint, World};
use crate::image::Image;
use crate::kernel::Kernel;
use crate::math::Vec3;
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

/// CPU time of the whole process so far, in seconds.
pub fn process_cpu_seconds() -> f64 {
    let mut ts = libc::timespec {
        tv_sec: 0,
        tv_nsec: 0,
    };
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
        (
            self.0.elapsed().as_secs_f64(),
            process_cpu_seconds() - self.1,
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
    /// A sampled delta lobe.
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
                    albedo: *reflectance,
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
            specular(reflect(wi, ns), specular_reflectance.mul_elem(f), false)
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
                specular(reflect(wi, n), *specular_reflectance, false)
            } else {
                let factor = if mode == Mode::Radiance {
                    eta_ti * eta_ti
                } else {
                    1.0
                };
                specular(
                    refract(wi, n, cos_t, eta_ti),
                    *specular_transmittance * factor,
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
                specular(reflect(wi, ns), *specular_reflectance, false)
            } else {
                specular(-wi, *specular_transmittance, true)
            }
        }
    }
}

/// Photons per random stream: a worker traces a whole batch.
const BATCH: u64 = 4096;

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

/// Entries tested at once (one AVX register, or two SSE ones); the
/// per-entry arrays carry this many padding entries past the end so that a
/// run's last group can be loaded whole. Runs average about 7 entries, so
/// 8 lanes test most runs in one step.
const LANES: usize = 8;

/// Smallest grid cell, in kernel supports. Per photon, cells of 1.5
/// supports cost 12 % fewer instructions in the splat than cells of 2 (more
/// lookups, fewer entries tested), and cells of 1 cost 15 % more. Above 1.2
/// a plane lying mid-cell is one layer of cells for a photon on it (the
/// query reaches 0.6 supports off the plane).
const CELL_SIZE: f32 = 1.5;

/// Visible points in a uniform grid with cells of at least `CELL_SIZE`
/// kernel supports (a whole number per axis across the points' bounds),
/// sorted by cell; an open-addressing table maps each occupied cell (by its
/// full coordinates, so distinct cells never share an entry) to its run of
/// entries.
#[derive(Clone)]
struct Grid {
    origin: Vec3,
    /// Reciprocal cell size per axis.
    inv_cell: Vec3,
    /// Occupied cells: key, first entry, end of entries. `u64::MAX` = empty.
    table: Vec<(u64, u32, u32)>,
    mask: usize,
    /// Entry positions, in cell order, plus `LANES` infinitely far pads.
    xs: Vec<f32>,
    ys: Vec<f32>,
    zs: Vec<f32>,
    /// Entry normals (on the viewer's side), plus zero pads.
    nx: Vec<f32>,
    ny: Vec<f32>,
    nz: Vec<f32>,
    /// Path segments from the camera to each entry (saturated at 255, which
    /// exceeds `MAX_BOUNCES` anyway).
    depth: Vec<u8>,
    /// The visible point of each entry.
    entry_vp: Vec<u32>,
    /// The cells within one cell of an occupied one, unless the grid has
    /// more than `NEAR_CELLS_MAX` cells (then no hit is dropped early).
    near: Option<CellSet>,
    /// Whether the CPU has AVX (8-lane entry tests).
    #[cfg(target_arch = "x86_64")]
    avx: bool,
    lo: Vec3,
    hi: Vec3,
}

/// Largest grid (in cells) for which [`Grid::near`] is kept: 16 MiB of bits.
const NEAR_CELLS_MAX: usize = 1 << 27;

/// A set of cells of a `dims` grid, one bit each.
#[derive(Clone)]
struct CellSet {
    dims: [usize; 3],
    bits: Vec<u64>,
}

impl CellSet {
    fn new(dims: [usize; 3]) -> CellSet {
        CellSet {
            dims,
            bits: vec![0; dims.iter().product::<usize>().div_ceil(64)],
        }
    }

    fn index(&self, c: [usize; 3]) -> usize {
        (c[0] * self.dims[1] + c[1]) * self.dims[2] + c[2]
    }

    /// Adds cell `c` and its 26 neighbours (those inside the grid).
    fn insert_around(&mut self, c: [usize; 3]) {
        let span = |k: usize| c[k].saturating_sub(1)..=(c[k] + 1).min(self.dims[k] - 1);
        for x in span(0) {
            for y in span(1) {
                for z in span(2) {
                    let i = self.index([x, y, z]);
                    self.bits[i / 64] |= 1 << (i % 64);
                }
            }
        }
    }

    /// Whether cell `c` is in the set (cells outside the grid are not).
    #[inline]
    fn contains(&self, c: [usize; 3]) -> bool {
        if (0..3).any(|k| c[k] >= self.dims[k]) {
            return false;
        }
        let i = self.index(c);
        self.bits[i / 64] >> (i % 64) & 1 != 0
    }
}

/// Packs cell coordinates (each below 2^21 after offsetting) into a key.
#[inline]
fn cell_key(x: i32, y: i32, z: i32) -> u64 {
    ((x as u64 & 0x1F_FFFF) << 42) | ((y as u64 & 0x1F_FFFF) << 21) | (z as u64 & 0x1F_FFFF)
}

#[inline]
fn slot_of(key: u64, mask: usize) -> usize {
    (key.wrapping_mul(0x9E37_79B9_7F4A_7C15) >> 32) as usize & mask
}

/// Cosine between a visible point's normal and a photon's surface normal
/// above which the photon counts: it must hit the same side of a surface of
/// nearly the same orientation (no light through thin walls or around
/// corners).
const NORMAL_AGREEMENT: f32 = 0.8;

/// A visible point counts only within this fraction of the support from the
/// plane tangent to the photon's surface (a curved surface of curvature
/// radius ρ stays inside while the support is below 1.2 ρ; parallel surfaces
/// closer than the support, such as the two faces of a thin panel, do not
/// share photons).
const PLANE_TOLERANCE: f32 = 0.6;

impl Grid {
    fn build(vps: &[VisiblePoint], support: f32) -> Grid {
        let (mut lo, mut hi) = (Vec3::splat(f32::INFINITY), Vec3::splat(f32::NEG_INFINITY));
        for v in vps {
            lo = lo.min(v.p);
            hi = hi.max(v.p);
        }
        // Cells of at least CELL_SIZE supports, enlarged if the scene would
        // need more than 2^20 per axis (keys hold 21 bits per axis, with room
        // for the neighbours outside the bounds). Each axis gets a whole
        // number of cells across the bounds, offset by half a cell, so that
        // planes at the bounds (floors, walls) lie mid-cell: a photon on such
        // a plane then looks up one layer of cells, not two.
        let min_cell = (CELL_SIZE * support).max((hi - lo).max_elem() / (1 << 20) as f32);
        let fit = |extent: f32| {
            let n = (extent / min_cell).floor().max(1.0);
            (extent / n).max(min_cell)
        };
        let cell = Vec3 {
            x: fit(hi.x - lo.x),
            y: fit(hi.y - lo.y),
            z: fit(hi.z - lo.z),
        };
        let inv_cell = Vec3 {
            x: 1.0 / cell.x,
            y: 1.0 / cell.y,
            z: 1.0 / cell.z,
        };
        let origin = lo - cell * 1.5;
        let key_of = |p: Vec3| {
            let c = (p - origin).mul_elem(inv_cell);
            cell_key(c.x as i32, c.y as i32, c.z as i32)
        };
        let mut keyed: Vec<(u64, u32)> = vps
            .iter()
            .enumerate()
            .map(|(i, v)| (key_of(v.p), i as u32))
            .collect();
        keyed.sort_unstable();
        // One array per component, in entry order, then `LANES` pads.
        let column = |c: &dyn Fn(&VisiblePoint) -> f32, pad: f32| -> Vec<f32> {
            keyed
                .iter()
                .map(|&(_, i)| c(&vps[i as usize]))
                .chain(std::iter::repeat_n(pad, LANES))
                .collect()
        };
        let far = f32::INFINITY;
        let (xs, ys, zs) = (
            column(&|v| v.p.x, far),
            column(&|v| v.p.y, far),
            column(&|v| v.p.z, far),
        );
        let (nx, ny, nz) = (
            column(&|v| v.n.x, 0.0),
            column(&|v| v.n.y, 0.0),
            column(&|v| v.n.z, 0.0),
        );
        let depth = keyed
            .iter()
            .map(|&(_, i)| vps[i as usize].depth.min(255) as u8)
            .collect();
        let entry_vp = keyed.iter().map(|&(_, i)| i).collect();
        // Cells a photon may deposit from: the occupied ones and their
        // neighbours (a query reaches one support, under a cell, so at most
        // one cell further). Hits in any other cell are dropped as traced.
        let top = (hi + Vec3::splat(support) - origin).mul_elem(inv_cell);
        let dims = [top.x as usize + 2, top.y as usize + 2, top.z as usize + 2];
        let mut near =
            (dims.iter().product::<usize>() <= NEAR_CELLS_MAX).then(|| CellSet::new(dims));
        let cells = keyed.chunk_by(|a, b| a.0 == b.0).count();
        let size = (2 * cells).next_power_of_two().max(2);
        let mask = size - 1;
        let mut table = vec![(u64::MAX, 0u32, 0u32); size];
        let mut start = 0usize;
        for run in keyed.chunk_by(|a, b| a.0 == b.0) {
            let key = run[0].0;
            let mut slot = slot_of(key, mask);
            while table[slot].0 != u64::MAX {
                slot = (slot + 1) & mask;
            }
            table[slot] = (key, start as u32, (start + run.len()) as u32);
            start += run.len();
            if let Some(set) = &mut near {
                let c = |shift: u32| (key >> shift & 0x1F_FFFF) as usize;
                set.insert_around([c(42), c(21), c(0)]);
            }
        }
        Grid {
            near,
            origin,
            inv_cell,
            table,
            mask,
            xs,
            ys,
            zs,
            nx,
            ny,
            nz,
            depth,
            entry_vp,
            #[cfg(target_arch = "x86_64")]
            avx: std::arch::is_x86_feature_detected!("avx"),
            lo: lo - Vec3::splat(support),
            hi: hi + Vec3::splat(support),
        }
    }

    /// Whether a visible point can be within the support of `p` as far as
    /// the points' bounds tell.
    #[inline]
    fn reaches(&self, p: Vec3) -> bool {
        p.x >= self.lo.x
            && p.y >= self.lo.y
            && p.z >= self.lo.z
            && p.x <= self.hi.x
            && p.y <= self.hi.y
            && p.z <= self.hi.z
    }

    /// The splatting bucket of a photon at `p`: the first entry of its
    /// cell, or the entry count if its cell holds none (neighbouring cells
    /// may). `None` if no visible point can be within the support of it.
    #[inline]
    fn bucket(&self, p: Vec3) -> Option<u32> {
        if !self.reaches(p) {
            return None;
        }
        let c = (p - self.origin).mul_elem(self.inv_cell);
        let (x, y, z) = (c.x as i32, c.y as i32, c.z as i32);
        let run = self.cell_entries(x, y, z);
        if !run.is_empty() {
            return Some(run.start as u32);
        }
        match &self.near {
            Some(set) if !set.contains([x as usize, y as usize, z as usize]) => None,
            _ => Some(self.entry_vp.len() as u32),
        }
    }

    /// The range of entries of one cell.
    #[inline]
    fn cell_entries(&self, x: i32, y: i32, z: i32) -> std::ops::Range<usize> {
        let key = cell_key(x, y, z);
        let mut slot = slot_of(key, self.mask);
        loop {
            let (k, s, e) = self.table[slot];
            if k == key {
                return s as usize..e as usize;
            }
            if k == u64::MAX {
                return 0..0;
            }
            slot = (slot + 1) & self.mask;
        }
    }

    /// Calls `f(entry, depth, d²)` for every visible point within `support`
    /// of `p` that lies on a surface like the photon's: normal within
    /// `NORMAL_AGREEMENT` of `n` (same side) and within
    /// `PLANE_TOLERANCE · support` of the plane through `p` normal to `n`.
    #[inline]
    fn for_each_near(&self, p: Vec3, n: Vec3, support: f32, mut f: impl FnMut(usize, u8, f32)) {
        if !self.reaches(p) {
            return;
        }
        let r2 = support * support;
        let slab = PLANE_TOLERANCE * support;
        // A point d with |d| < support and |n·d| <= slab has, along axis i,
        // |d_i| <= slab |n_i| + support sqrt(1 − n_i²): only those cells are visited.
        let reach =
            |ni: f32| (slab * ni.abs() + support * (1.0 - ni * ni).max(0.0).sqrt()).min(support);
        let ext = Vec3 {
            x: reach(n.x),
            y: reach(n.y),
            z: reach(n.z),
        };
        let a = (p - ext - self.origin).mul_elem(self.inv_cell);
        let b = (p + ext - self.origin).mul_elem(self.inv_cell);
        let query = Query { p, n, r2, slab };
        for x in a.x as i32..=b.x as i32 {
            for y in a.y as i32..=b.y as i32 {
                for z in a.z as i32..=b.z as i32 {
                    let run = self.cell_entries(x, y, z);
                    let mut j = run.start;
                    while j < run.end {
                        let (bits, d2) = self.near(j, &query);
                        // Lanes past the run's end are masked off.
                        let mut bits = bits & ((1u32 << (run.end - j).min(LANES)) - 1);
                        while bits != 0 {
                            let l = bits.trailing_zeros() as usize;
                            bits &= bits - 1;
                            f(j + l, self.depth[j + l], d2[l]);
                        }
                        j += LANES;
                    }
                }
            }
        }
    }

    /// Tests entries `j .. j + LANES` against a query: bit `l` is set if
    /// entry `j + l` is within `r2` of `p`, within `slab` of the plane
    /// through `p` normal to `n` and has a normal within
    /// `NORMAL_AGREEMENT` of `n`; also returns the squared distances.
    /// Entries past the end are the infinitely far, normal-less pads.
    /// All forms compute the same operations in the same order (no fused
    /// multiply-add), so they agree bit for bit.
    #[inline]
    fn near(&self, j: usize, q: &Query) -> (u32, [f32; LANES]) {
        assert!(j + LANES <= self.xs.len());
        #[cfg(target_arch = "x86_64")]
        {
            if self.avx {
                // SAFETY: AVX was detected at run time; the entries read
                // are in bounds (asserted above).
                unsafe { self.near_avx(j, q) }
            } else {
                // SAFETY: SSE2 is part of every x86_64 target; in bounds.
                let (lo, d_lo) = unsafe { self.near_sse(j, q) };
                let (hi, d_hi) = unsafe { self.near_sse(j + 4, q) };
                let mut d2 = [0.0f32; LANES];
                d2[..4].copy_from_slice(&d_lo);
                d2[4..].copy_from_slice(&d_hi);
                (lo | hi << 4, d2)
            }
        }
        #[cfg(not(target_arch = "x86_64"))]
        self.near_scalar(j, q)
    }

    /// [`Grid::near`] for entries `j .. j + 8` with AVX.
    ///
    /// # Safety
    /// The CPU must support AVX and `j + 8` must not exceed the arrays' length.
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx")]
    unsafe fn near_avx(&self, j: usize, q: &Query) -> (u32, [f32; LANES]) {
        use std::arch::x86_64::*;
        // SAFETY: the caller guarantees AVX and that 8 entries at j exist.
        unsafe {
            let load = |v: &[f32]| _mm256_loadu_ps(v.as_ptr().add(j));
            let dx = _mm256_sub_ps(load(&self.xs), _mm256_set1_ps(q.p.x));
            let dy = _mm256_sub_ps(load(&self.ys), _mm256_set1_ps(q.p.y));
            let dz = _mm256_sub_ps(load(&self.zs), _mm256_set1_ps(q.p.z));
            let (nx, ny, nz) = (
                _mm256_set1_ps(q.n.x),
                _mm256_set1_ps(q.n.y),
                _mm256_set1_ps(q.n.z),
            );
            let d2 = _mm256_add_ps(
                _mm256_add_ps(_mm256_mul_ps(dx, dx), _mm256_mul_ps(dy, dy)),
                _mm256_mul_ps(dz, dz),
            );
            let h = _mm256_add_ps(
                _mm256_add_ps(_mm256_mul_ps(dx, nx), _mm256_mul_ps(dy, ny)),
                _mm256_mul_ps(dz, nz),
            );
            let h = _mm256_andnot_ps(_mm256_set1_ps(-0.0), h);
            let agree = _mm256_add_ps(
                _mm256_add_ps(
                    _mm256_mul_ps(load(&self.nx), nx),
                    _mm256_mul_ps(load(&self.ny), ny),
                ),
                _mm256_mul_ps(load(&self.nz), nz),
            );
            let ok = _mm256_and_ps(
                _mm256_and_ps(
                    _mm256_cmp_ps::<_CMP_LT_OQ>(d2, _mm256_set1_ps(q.r2)),
                    _mm256_cmp_ps::<_CMP_LE_OQ>(h, _mm256_set1_ps(q.slab)),
                ),
                _mm256_cmp_ps::<_CMP_GT_OQ>(agree, _mm256_set1_ps(NORMAL_AGREEMENT)),
            );
            let mut out = [0.0f32; LANES];
            _mm256_storeu_ps(out.as_mut_ptr(), d2);
            (_mm256_movemask_ps(ok) as u32, out)
        }
    }

    /// [`Grid::near`] for entries `j .. j + 4` with SSE.
    ///
    /// # Safety
    /// `j + 4` must not exceed the arrays' length.
    #[cfg(target_arch = "x86_64")]
    unsafe fn near_sse(&self, j: usize, q: &Query) -> (u32, [f32; 4]) {
        use std::arch::x86_64::*;
        // SAFETY: SSE2 is part of every x86_64 target; the caller
        // guarantees that 4 entries at j exist.
        unsafe {
            let load = |v: &[f32]| _mm_loadu_ps(v.as_ptr().add(j));
            let dx = _mm_sub_ps(load(&self.xs), _mm_set1_ps(q.p.x));
            let dy = _mm_sub_ps(load(&self.ys), _mm_set1_ps(q.p.y));
            let dz = _mm_sub_ps(load(&self.zs), _mm_set1_ps(q.p.z));
            let (nx, ny, nz) = (_mm_set1_ps(q.n.x), _mm_set1_ps(q.n.y), _mm_set1_ps(q.n.z));
            let d2 = _mm_add_ps(
                _mm_add_ps(_mm_mul_ps(dx, dx), _mm_mul_ps(dy, dy)),
                _mm_mul_ps(dz, dz),
            );
            let h = _mm_add_ps(
                _mm_add_ps(_mm_mul_ps(dx, nx), _mm_mul_ps(dy, ny)),
                _mm_mul_ps(dz, nz),
            );
            let h = _mm_andnot_ps(_mm_set1_ps(-0.0), h);
            let agree = _mm_add_ps(
                _mm_add_ps(
                    _mm_mul_ps(load(&self.nx), nx),
                    _mm_mul_ps(load(&self.ny), ny),
                ),
                _mm_mul_ps(load(&self.nz), nz),
            );
            let ok = _mm_and_ps(
                _mm_and_ps(
                    _mm_cmplt_ps(d2, _mm_set1_ps(q.r2)),
                    _mm_cmple_ps(h, _mm_set1_ps(q.slab)),
                ),
                _mm_cmpgt_ps(agree, _mm_set1_ps(NORMAL_AGREEMENT)),
            );
            let mut out = [0.0f32; 4];
            _mm_storeu_ps(out.as_mut_ptr(), d2);
            (_mm_movemask_ps(ok) as u32, out)
        }
    }

    /// The portable form of [`Grid::near`] (and its reference in tests).
    #[cfg(any(test, not(target_arch = "x86_64")))]
    fn near_scalar(&self, j: usize, q: &Query) -> (u32, [f32; LANES]) {
        let mut bits = 0;
        let mut out = [0.0f32; LANES];
        for (l, d2) in out.iter_mut().enumerate() {
            let e = j + l;
            let d = Vec3 {
                x: self.xs[e] - q.p.x,
                y: self.ys[e] - q.p.y,
                z: self.zs[e] - q.p.z,
            };
            let m = Vec3 {
                x: self.nx[e],
                y: self.ny[e],
                z: self.nz[e],
            };
            *d2 = d.length_squared();
            if *d2 < q.r2 && q.n.dot(d).abs() <= q.slab && m.dot(q.n) > NORMAL_AGREEMENT {
                bits |= 1 << l;
            }
        }
        (bits, out)
    }
}

/// A photon's query of the grid.
struct Query {
    p: Vec3,
    /// The photon's surface normal (unit).
    n: Vec3,
    r2: f32,
    slab: f32,
}

/// `Kernel::eval2` specialised to one radius, in `f32`, pre-multiplied by a
/// scale (the fixed-point unit).
struct KernelWeight {
    kernel: Kernel,
    inv_r2: f32,
    scale: f32,
}

impl KernelWeight {
    fn new(kernel: Kernel, r: f64, scale: f64) -> KernelWeight {
        KernelWeight {
            kernel,
            inv_r2: (1.0 / (r * r)) as f32,
            scale: (kernel.peak2(r) * scale) as f32,
        }
    }

    /// Weight at squared distance `d2`, which the caller keeps inside the support.
    #[inline]
    fn at(&self, d2: f32) -> f32 {
        let u2 = d2 * self.inv_r2;
        self.scale
            * match self.kernel {
                Kernel::Box => 1.0,
                Kernel::Epanechnikov => 1.0 - u2,
                Kernel::Biweight => (1.0 - u2) * (1.0 - u2),
                Kernel::Gaussian => (-0.5 * u2).exp(),
            }
    }
}

/// Where a photon met a non-delta surface near the visible points.
#[derive(Clone, Copy, Default)]
struct PhotonHit {
    p: Vec3,
    /// Geometric normal on the side the photon came from.
    n: Vec3,
    phi: Rgb,
    /// Photon path segments from the light to `p`.
    depth: u32,
    /// [`Grid::bucket`] of `p`, to splat in cell order.
    bucket: u32,
}

/// One worker's photon hits and splat sums.
struct Splatter {
    /// Hits not yet splatted.
    hits: Vec<PhotonHit>,
    /// Scratch for the counting sort: per-bucket offsets and sorted hits.
    offsets: Vec<u32>,
    sorted: Vec<PhotonHit>,
    /// Fixed-point sums per grid entry.
    acc: Vec<[u64; 3]>,
    deposits: u64,
}

impl Splatter {
    fn new(entries: usize, window: usize) -> Splatter {
        Splatter {
            hits: Vec::with_capacity(window + 4 * BATCH as usize),
            offsets: Vec::new(),
            sorted: Vec::new(),
            acc: vec![[0u64; 3]; entries],
            deposits: 0,
        }
    }

    /// Splats the pending hits in cell order (so that the grid table, the
    /// entries and the accumulators are visited with locality; a counting
    /// sort by bucket, in linear time); integer sums make the order
    /// irrelevant to the result.
    fn flush(&mut self, grid: &Grid, weight: &KernelWeight, support: f32, max_depth: u32) {
        let buckets = grid.entry_vp.len() + 1;
        self.offsets.clear();
        self.offsets.resize(buckets + 1, 0);
        for h in &self.hits {
            self.offsets[h.bucket as usize + 1] += 1;
        }
        for b in 1..=buckets {
            self.offsets[b] += self.offsets[b - 1];
        }
        if self.sorted.len() < self.hits.len() {
            self.sorted.resize(self.hits.len(), PhotonHit::default());
        }
        for h in &self.hits {
            let at = &mut self.offsets[h.bucket as usize];
            self.sorted[*at as usize] = *h;
            *at += 1;
        }
        let fixed = |k: f32, phi: Rgb| {
            [
                (k * phi.x + 0.5) as i64 as u64,
                (k * phi.y + 0.5) as i64 as u64,
                (k * phi.z + 0.5) as i64 as u64,
            ]
        };
        let box_kernel = matches!(weight.kernel, Kernel::Box);
        let (acc, deposits) = (&mut self.acc, &mut self.deposits);
        for h in &self.sorted[..self.hits.len()] {
            // The box kernel's weight is the same everywhere in its support:
            // one fixed-point conversion per photon, not per deposit.
            let flat = fixed(weight.at(0.0), h.phi);
            grid.for_each_near(h.p, h.n, support, |slot, depth, d2| {
                if depth as u32 + h.depth <= max_depth {
                    let add = if box_kernel {
                        flat
                    } else {
                        fixed(weight.at(d2), h.phi)
                    };
                    let a = &mut acc[slot];
                    a[0] += add[0];
                    a[1] += add[1];
                    a[2] += add[2];
                    *deposits += 1;
                }
            });
        }
        self.hits.clear();
    }
}

/// Traces one photon from a light chosen by power and records where it
/// meets non-delta surfaces near the visible points.
#[allow(clippy::too_many_arguments)]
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
    let support = (it.kernel.support() * it.radius) as f32;
    let grid = Grid::build(&vps, support);

    // 3. Photons, in fixed batches (each with its own random stream).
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
            let mut w = Splatter::new(vps.len(), window);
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
    stats.photon_paths = it.photons;

    // 4. Resolve: L = weight · Σ k Φ.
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
    stats.photon_deposits = partials.iter().map(|w| w.deposits).sum();
    (stats.photon_seconds, stats.photon_cpu_seconds) = photon_timer.stop();
    Ok((image, stats))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::math::vec3;
    use crate::render::sampling::uniform_sphere;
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

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(32))]
        /// The grid finds exactly the visible points a brute-force scan
        /// with the same criteria finds, with the same squared distances.
        #[test]
        fn grid_queries_agree_with_brute_force(seed in 0u64..10_000, n in 1usize..3000, support in 0.005f32..0.4) {
            let vps = visible_points(seed, n);
            let grid = Grid::build(&vps, support);
            // Every SIMD form this CPU can run (SSE always, AVX if present).
            #[cfg(target_arch = "x86_64")]
            let forms: Vec<Grid> = [false, std::arch::is_x86_feature_detected!("avx")]
                .iter()
                .map(|&avx| Grid { avx, ..grid.clone() })
                .collect();
            #[cfg(not(target_arch = "x86_64"))]
            let forms = [grid.clone()];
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
                let query = Query { p, n: normal, r2: support * support, slab: PLANE_TOLERANCE * support };
                for j in (0..n).step_by(LANES) {
                    let slow = grid.near_scalar(j, &query);
                    for g in &forms {
                        let fast = g.near(j, &query);
                        prop_assert_eq!(fast.0, slow.0);
                        prop_assert_eq!(fast.1.map(f32::to_bits), slow.1.map(f32::to_bits));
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
                if grid.bucket(p).is_none() {
                    prop_assert!(want.is_empty(), "dropped a photon with {} points near", want.len());
                }
                prop_assert_eq!(got, want);
            }
        }
    }
}
