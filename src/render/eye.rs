//! Step 1 of an iteration, the eye pass: a jittered eye sample per pixel and
//! `sample_count` follows delta BSDFs (both branches at the first
//! `--split-glass` dielectric hits), adds emission seen directly or through
//! specular chains (the environment's where the path escapes), and stops at
//! the first non-delta surface, or at a sampled scattering point in a
//! medium, as a *visible point* (as in pbrt-v4's SPPM).
//!
//! With `--emission-samples K`, the pixels whose emission may vary
//! ([`super::emission_mask`]) trace K more paths per eye sample that take
//! the same choices but keep no visible point: the pixel's emission is the
//! average over all its paths, its density estimate over the gathering
//! ones.
//!
//! With `--radius-mode footprint` each path also carries its pixel's ray
//! differentials ([`super::footprint`]) and records the footprint radius
//! where it stops; in the other modes it carries none and draws the same
//! random numbers.

use super::bsdf::Transport;
use super::bvh::{Hit, Ray};
use super::footprint::{Differential, normal_change};
use super::glossy::GlossyPoint;
use super::grid::VisiblePoint;
use super::integrator::{Cancelled, EyeSampler, IterationParams, MAX_BOUNCES};
use super::medium::{Flight, Medium};
use super::sampling::{Random, Rng, stream};
use super::scatter::{Scatter, scatter, split_dielectric};
use super::sobol::Stratified;
use super::volume::VolumePoint;
use super::world::{SurfacePoint, World};
use crate::image::Image;
use crate::math::Vec3;
use crate::scene::Rgb;
use rayon::prelude::*;
use std::f32::consts::FRAC_1_PI;

/// The visible points an eye pass collects: on diffuse surfaces, and on
/// glossy ones with their BSDF ([`GlossyPoint`], same index).
#[derive(Default)]
pub(super) struct EyePoints<'w> {
    pub(super) diffuse: Vec<VisiblePoint>,
    pub(super) glossy: Vec<VisiblePoint>,
    pub(super) lobes: Vec<GlossyPoint<'w>>,
    /// In media ([`super::volume`]), with their phase functions (same index).
    pub(super) volume: Vec<VisiblePoint>,
    pub(super) phases: Vec<VolumePoint>,
    /// Each point's footprint radius (same index), with `--radius-mode
    /// footprint` only.
    pub(super) footprints: Footprints,
}

/// The footprint radii of the diffuse, glossy and volume points.
#[derive(Default)]
pub(super) struct Footprints {
    pub(super) diffuse: Vec<f32>,
    pub(super) glossy: Vec<f32>,
    pub(super) volume: Vec<f32>,
}

impl<'w> EyePoints<'w> {
    /// The boundary stream index of the first glossy and the first volume
    /// point: the diffuse points take indices from 0, then the glossy,
    /// then the volume ones ([`super::boundary::share`]), in every radius mode.
    pub(super) fn boundary_firsts(&self) -> (u64, u64) {
        let glossy = self.diffuse.len() as u64;
        (glossy, glossy + self.glossy.len() as u64)
    }

    /// The visible point where an eye path of `weight` stops at `p` (from
    /// direction `wi`): `s` is a diffuse or a gathered glossy interaction.
    fn stop(&mut self, s: Scatter<'w>, p: Vec3, wi: Vec3, weight: Rgb, at: &Stop) {
        let (pixel, depth) = (at.pixel, at.depth);
        match s {
            Scatter::Diffuse { albedo, n } => {
                self.diffuse.push(VisiblePoint {
                    p,
                    n,
                    weight: weight.mul_elem(albedo) * FRAC_1_PI,
                    pixel,
                    depth,
                });
                self.footprints.diffuse.extend(at.footprint);
            }
            Scatter::Glossy {
                lobe,
                frame,
                n,
                scale,
            } => {
                self.glossy.push(VisiblePoint {
                    p,
                    n,
                    weight: weight * scale,
                    pixel,
                    depth,
                });
                self.lobes.push(GlossyPoint {
                    frame,
                    wo: frame.to_local(wi),
                    lobe,
                });
                self.footprints.glossy.extend(at.footprint);
            }
            _ => unreachable!("only diffuse and glossy interactions hold visible points"),
        }
    }

    /// The visible point where an eye path of `weight` stops in medium `m`
    /// at `p`, `wo` towards the eye.
    fn stop_in(&mut self, m: &Medium, p: Vec3, wo: Vec3, weight: Rgb, at: &Stop) {
        self.volume.push(VisiblePoint {
            p,
            n: Vec3::ZERO,
            weight,
            pixel: at.pixel,
            depth: at.depth,
        });
        self.phases.push(VolumePoint { wo, phase: m.phase });
        self.footprints.volume.extend(at.footprint);
    }

    /// Appends `row`'s points after these.
    fn append(&mut self, row: EyePoints<'w>) {
        self.diffuse.extend(row.diffuse);
        self.glossy.extend(row.glossy);
        self.lobes.extend(row.lobes);
        self.volume.extend(row.volume);
        self.phases.extend(row.phases);
        self.footprints.diffuse.extend(row.footprints.diffuse);
        self.footprints.glossy.extend(row.footprints.glossy);
        self.footprints.volume.extend(row.footprints.volume);
    }
}

/// Where a visible point is recorded: its pixel, its path depth and its
/// footprint radius (with `--radius-mode footprint`).
struct Stop {
    pixel: u32,
    depth: u32,
    footprint: Option<f32>,
}

/// Traces one eye sample; pushes its visible points (one, or one per branch
/// split at glass) and returns the emission it saw directly or through
/// specular chains.
fn trace_eye<'w>(
    world: &'w World,
    start: Segment,
    path: &EyePath,
    rng: &mut impl Random,
    out: &mut EyePoints<'w>,
) -> Rgb {
    trace_eye_from(world, start, 1, world.split_glass, path, rng, out)
}

/// A path's state on one segment: the ray, the throughput so far, the
/// medium it travels in, and its ray differentials if it carries them.
#[derive(Clone, Copy)]
struct Segment {
    ray: Ray,
    weight: Rgb,
    medium: Option<u16>,
    diff: Option<Differential>,
}

impl Segment {
    /// The segment that leaves the hit `sp` (of `hit`) in direction `dir`
    /// with throughput `weight`, its differentials turned with it.
    fn turn(&self, world: &World, hit: &Hit, sp: &SurfacePoint, dir: Vec3, weight: Rgb) -> Segment {
        let (ray, medium) = world.leave(sp, dir, self.medium);
        let diff = self.diff.map(|mut d| {
            let dndx = normal_change(world, hit, sp, d.dpdx);
            let dndy = normal_change(world, hit, sp, d.dpdy);
            d.redirect(self.ray.d, dir, sp.ns, dndx, dndy);
            d
        });
        Segment {
            ray,
            weight,
            medium,
            diff,
        }
    }
}

/// What the branches of one eye sample share.
struct EyePath {
    pixel: u32,
    /// The first segment's weight, for Russian roulette.
    w0: f32,
    /// Footprint radii are `pixels` pixel widths (`--footprint-pixels`).
    pixels: f32,
    /// Whether the path records its visible points (not for the
    /// emission-only paths of `--emission-samples`).
    record: bool,
}

impl EyePath {
    /// Where a path at `depth` in state `seg` stops.
    fn stop(&self, seg: &Segment, depth: u32) -> Stop {
        Stop {
            pixel: self.pixel,
            depth,
            footprint: seg.diff.map(|d| d.radius(self.pixels)),
        }
    }
}

/// [`trace_eye`] from segment `first` on, `splits` splits at glass left.
fn trace_eye_from<'w>(
    world: &'w World,
    mut seg: Segment,
    first: u32,
    splits: u32,
    path: &EyePath,
    rng: &mut impl Random,
    out: &mut EyePoints<'w>,
) -> Rgb {
    let limits = world.limits;
    let max_depth = limits.max_depth.unwrap_or(u32::MAX);
    let mut emitted = Vec3::ZERO;
    let (mut depth, mut nulls) = (first, 0);
    while depth <= MAX_BOUNCES.min(max_depth) {
        let ray = seg.ray;
        let hit = world.bvh.intersect(&ray, f32::INFINITY);
        let t_hit = hit.map_or(f32::INFINITY, |h| h.t);
        if medium_stops(world, &mut seg, t_hit, (depth, max_depth), path, rng, out) {
            break;
        }
        let Some(hit) = hit else {
            // The escaped segment counts towards max_depth like one that
            // ends on an emitter (Mitsuba's src/integrators/path.cpp).
            if let Some(env) = &world.environment {
                emitted += seg.weight.mul_elem(env.eval(ray.d));
            }
            break;
        };
        let sp = world.surface(&ray, &hit);
        if let Some(d) = &mut seg.diff {
            d.transfer(ray.d, hit.t, sp.ng);
        }
        let wi = -ray.d;
        if let Some(l) = world.shapes[sp.shape as usize].emission
            && wi.dot(sp.ng) > 0.0
        {
            emitted += seg.weight.mul_elem(l);
        }
        if world.passes(&sp) {
            nulls += 1;
            if nulls > MAX_BOUNCES {
                break;
            }
            (seg.ray, seg.medium) = world.leave(&sp, ray.d, seg.medium);
            continue;
        }
        // --split-glass: both branches, each with its Fresnel weight.
        if splits > 0
            && let Some(branches) = split_dielectric(world, &sp, wi)
        {
            for b in branches {
                if let Scatter::Specular { dir, weight: w } = b
                    && !w.is_zero()
                {
                    let branch = seg.turn(world, &hit, &sp, dir, seg.weight.mul_elem(w));
                    emitted += trace_eye_from(world, branch, depth + 1, splits - 1, path, rng, out);
                }
            }
            break;
        }
        match scatter(world, &sp, wi, rng, Transport::Radiance) {
            s @ (Scatter::Diffuse { .. } | Scatter::Glossy { .. }) => {
                if depth < max_depth && path.record {
                    out.stop(s, sp.p, wi, seg.weight, &path.stop(&seg, depth));
                }
                break;
            }
            Scatter::Specular { dir, weight: w } => {
                let weight = seg.weight.mul_elem(w);
                let Some(weight) = roulette(weight, depth, limits.rr_depth, path.w0, rng) else {
                    break;
                };
                seg = seg.turn(world, &hit, &sp, dir, weight);
                depth += 1;
            }
            Scatter::Absorbed => break,
        }
    }
    emitted
}

/// The medium part of a segment whose surface hit is `t_hit` away: in a
/// medium, the first interaction ([`Medium::flight`]); a scattering point
/// ends the path (`true`) as a visible point there unless the path is at
/// `max_depth` already; passing through, the weight takes the
/// transmittance. In vacuum nothing happens and nothing is drawn.
fn medium_stops<'w>(
    world: &'w World,
    seg: &mut Segment,
    t_hit: f32,
    (depth, max_depth): (u32, u32),
    path: &EyePath,
    rng: &mut impl Random,
    out: &mut EyePoints<'w>,
) -> bool {
    let Some(m) = seg.medium else {
        return false;
    };
    let m = &world.media[m as usize];
    match m.flight(t_hit, rng.f32(), rng.f32()) {
        Flight::Scatter { t, weight } => {
            if depth < max_depth && path.record {
                let ray = seg.ray;
                if let Some(d) = &mut seg.diff {
                    d.advance(ray.d, t);
                }
                let w = seg.weight.mul_elem(weight);
                let at = path.stop(seg, depth);
                out.stop_in(m, ray.o + ray.d * t, -ray.d, w, &at);
            }
            true
        }
        Flight::Pass { weight } => {
            seg.weight = seg.weight.mul_elem(weight);
            false
        }
    }
}

/// Russian roulette on an eye path's throughput from `rr_depth` on,
/// relative to its first weight `w0`: the surviving weight, or `None`.
fn roulette(weight: Rgb, depth: u32, rr_depth: u32, w0: f32, rng: &mut impl Random) -> Option<Rgb> {
    let mut weight = weight;
    if depth >= rr_depth {
        let q = (weight.max_elem() / w0).min(1.0);
        if rng.f32() >= q {
            return None;
        }
        weight = weight / q;
    }
    (!weight.is_zero()).then_some(weight)
}

/// One eye sample of pixel (`x`, `y`) of weight `weight`: jitter, lens
/// sample, path; with footprints of `pixels` pixel widths, the ray
/// differentials towards the neighbouring pixels (same lens sample). Its
/// visible points go to `points` if `record`.
fn eye_sample<'w>(
    world: &'w World,
    (x, y): (usize, usize),
    weight: f32,
    (pixels, record): (Option<f32>, bool),
    rng: &mut impl Random,
    points: &mut EyePoints<'w>,
) -> Rgb {
    let cam = &world.camera;
    let (jx, jy) = rng.f32x2();
    // A new lens sample per eye sample and iteration (the stochastic PPM of
    // Sec. 4.3); a pinhole draws none, so its random sequence is unchanged.
    let lens = if cam.has_lens() {
        rng.f32x2()
    } else {
        (0.5, 0.5)
    };
    let (fx, fy) = (x as f32 + jx, y as f32 + jy);
    let ray = cam.ray(fx, fy, lens);
    let diff = pixels.map(|_| {
        let (right, down) = (cam.ray(fx + 1.0, fy, lens), cam.ray(fx, fy + 1.0, lens));
        Differential::of_camera(&ray, &right, &down)
    });
    let path = EyePath {
        pixel: (y * cam.width + x) as u32,
        w0: weight.max(1e-30),
        pixels: pixels.unwrap_or(0.0),
        record,
    };
    let start = Segment {
        ray,
        weight: Vec3::splat(weight),
        medium: world.camera_medium,
        diff,
    };
    trace_eye(world, start, &path, rng, points)
}

/// The eye samples of pixel (`x`, `y`): `spp` that record their visible
/// points (footprints of `pixels` pixel widths), then, if the pixel is
/// `chosen`, `spp` × `--emission-samples` that only see emission. Returns
/// the emission, the average over all of them: each path's emission along
/// its specular chain and the density estimate where it stops are
/// separate unbiased estimates of the pixel's two parts, so the emission
/// may take more samples than the gather (cheap ones: rays without
/// visible points).
fn pixel_samples<'w>(
    world: &'w World,
    it: &IterationParams,
    (at, chosen): ((usize, usize), bool),
    spp: u32,
    pixels: Option<f32>,
    points: &mut EyePoints<'w>,
) -> Rgb {
    let pixel = (at.1 * world.camera.width + at.0) as u32;
    let extra = if chosen {
        spp * world.emission_samples
    } else {
        0
    };
    let total = (spp + extra) as f32;
    let mut rng = Rng::new(it.seed, stream::EYE, pixel as u64);
    // Path `j` of the `count` of one kind, gathering (`record`) or
    // emission-only: the stratified sampler gives each kind its own
    // sequence and deep stream, so each set is stratified on its own.
    let mut path = |j: u32, count: u32, weight: f32, record: bool| {
        let footprint = if record { pixels } else { None };
        match it.eye {
            EyeSampler::Independent => {
                eye_sample(world, at, weight, (footprint, record), &mut rng, points)
            }
            EyeSampler::Stratified { master, index } => {
                let (count, j) = (count as u64, j as u64);
                let n = index.saturating_sub(1) * count + j;
                let (deep, sequence): (_, fn(_, _, _, _) -> _) = if record {
                    (stream::EYE_DEEP, Stratified::new)
                } else {
                    (stream::EMISSION_DEEP, Stratified::emission)
                };
                let deep = Rng::new(it.seed, deep, pixel as u64 * count + j);
                let mut st = sequence(master, pixel, n, deep);
                eye_sample(world, at, weight, (footprint, record), &mut st, points)
            }
        }
    };
    // The gathering samples' emission counts 1 / total each (exactly 1
    // without emission samples).
    let keep = spp as f32 / total;
    let mut d = Vec3::ZERO;
    for s in 0..spp {
        d += path(s, spp, 1.0 / spp as f32, true) * keep;
    }
    for j in 0..extra {
        d += path(j, extra, 1.0 / total, false);
    }
    d
}

/// The eye pass, row by row (rows are concatenated in order): the image of
/// the emission seen directly or through specular chains, and the visible
/// points in pixel order.
pub(super) fn eye_pass<'w>(
    world: &'w World,
    it: &IterationParams,
) -> Result<(Image, EyePoints<'w>), Cancelled> {
    let cam = &world.camera;
    let (w, h, spp) = (cam.width, cam.height, it.spp(world));
    let pixels = it.radii.footprint_pixels();
    let chosen = (world.emission_samples > 0).then(|| world.emission_pixels());
    let rows: Vec<(EyePoints, Vec<Rgb>)> = (0..h)
        .into_par_iter()
        .map(|y| {
            if (it.cancelled)() {
                return Err(Cancelled);
            }
            let mut points = EyePoints {
                diffuse: Vec::with_capacity(w * spp as usize),
                ..EyePoints::default()
            };
            let mut direct = vec![Vec3::ZERO; w];
            for (x, d) in direct.iter_mut().enumerate() {
                let pick = chosen.is_some_and(|c| c[y * w + x]);
                *d = pixel_samples(world, it, ((x, y), pick), spp, pixels, &mut points);
            }
            Ok((points, direct))
        })
        .collect::<Result<_, _>>()?;
    let mut image = Image::new(w, h);
    let mut points = EyePoints::default();
    for (y, (row, direct)) in rows.into_iter().enumerate() {
        for (x, d) in direct.iter().enumerate() {
            image.set(x, y, [d.x, d.y, d.z]);
        }
        points.append(row);
    }
    Ok((image, points))
}
