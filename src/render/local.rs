//! Local reference radii (paper Sec. 4.3, `--radius-mode knn|footprint`):
//! each visible point x gets its own reference radius r1(x), reduced by
//! the iteration's factor (Eq. 15 on surfaces, Eq. 20 in media) exactly as
//! the global r1 is:
//!
//! * `knn`: r1(x) is the distance from x to the k-th nearest photon of
//!   this iteration (surface photons for surface points, volume photons
//!   for points in a medium);
//! * `footprint`: r1(x) is the pixel footprint the eye path carried to x
//!   with ray differentials ([`super::footprint`]).
//!
//! Either is clamped to `[min, max]` (the paper's footnote 1: a zero-area
//! footprint, or a k-th neighbour far away in a dark region). Any radius
//! between the two bounds keeps the average converging (the paper's
//! argument in Sec. 4.3: the variance is below that of always
//! taking the minimum, the bias below that of always taking the maximum).
//!
//! A radius that depends on the point needs every photon before any
//! estimate, so these modes keep the iteration's photons (the same paths as
//! the global mode's, from the same streams) in k-d trees
//! ([`super::kdtree`]) and *gather* at each point, instead of splatting
//! into a grid of one support. Memory then grows with the photon count.
//! The photons counted are those the splat would count (the same normal,
//! plane and depth tests), strictly inside the support: at iteration 1 of
//! `knn` with the box kernel, the k-th photon itself lies on the circle and
//! is left out, and `(k − 1) / (π d_k²)` is the unbiased estimate of a
//! uniform density (`π d_k² λ` is Gamma(k)-distributed), where `k / (π d_k²)`
//! would be `k / (k − 1)` too bright.
//!
//! Sums are in f64 in the tree's fixed order, so the image depends only on
//! the seed, never on the thread count.

use super::boundary;
use super::eye::EyePoints;
use super::glossy::{GlossyHit, GlossyPoint};
use super::grid::{NORMAL_AGREEMENT, PLANE_TOLERANCE, VisiblePoint, same_surface};
use super::integrator::{BATCH, Cancelled, IterationParams, PhotonSink, trace_photon};
use super::kdtree::KdTree;
use super::sampling::{Rng, stream};
use super::volume::{VolumeHit, VolumePoint};
use super::world::World;
use crate::image::Image;
use crate::kernel::Kernel;
use crate::math::Vec3;
use crate::scene::Rgb;
use rayon::prelude::*;

/// How each visible point's gather radius is chosen (`--radius-mode`).
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Radii {
    /// One radius per iteration for the whole image (`radius`,
    /// `radius3`): the black-box mode.
    Global,
    /// A reference radius per visible point.
    Local(LocalRadii),
}

/// The local modes' parameters for one iteration.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LocalRadii {
    pub reference: Reference,
    /// Every reference radius is clamped to `[min, max]` (world units).
    pub min: f64,
    pub max: f64,
    /// This iteration's `r_i / r_1`: the square root of Eq. 15's product
    /// on surfaces, its cube root in media (Eq. 20).
    pub shrink: f64,
    pub shrink3: f64,
}

/// Where a visible point's reference radius comes from.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Reference {
    /// The distance to the `k`-th nearest photon of the iteration.
    Knn { k: u32 },
    /// The pixel footprint, `pixels` pixel widths.
    Footprint { pixels: f32 },
}

impl Radii {
    /// The footprint's width in pixels, in the footprint mode.
    pub(super) fn footprint_pixels(&self) -> Option<f32> {
        match self {
            Radii::Local(LocalRadii {
                reference: Reference::Footprint { pixels },
                ..
            }) => Some(*pixels),
            _ => None,
        }
    }
}

/// One iteration's photons, all kept: where they met surfaces that gather
/// (with the direction they came from, for glossy points) and where they
/// scattered in media.
#[derive(Default)]
struct Store {
    surface: Vec<GlossyHit>,
    volume: Vec<VolumeHit>,
    keep_surface: bool,
    keep_volume: bool,
}

impl PhotonSink for Store {
    #[inline]
    fn add(&mut self, p: Vec3, n: Vec3, wi: Vec3, phi: Rgb, depth: u32) {
        if self.keep_surface {
            self.surface.push(GlossyHit {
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
        if self.keep_volume {
            self.volume.push(VolumeHit { p, wi, phi, depth });
        }
    }
}

/// Traces the iteration's photons (the same batches and streams as the
/// splat's) and keeps them, in batch order.
fn store_photons(
    world: &World,
    it: &IterationParams,
    keep_surface: bool,
    keep_volume: bool,
) -> Result<Store, Cancelled> {
    let max_depth = world.limits.max_depth.unwrap_or(u32::MAX);
    let m = it.photons as f64;
    let parts: Vec<Store> = (0..it.photons.div_ceil(BATCH))
        .into_par_iter()
        .map(|b| {
            if (it.cancelled)() {
                return Err(Cancelled);
            }
            let mut rng = Rng::new(it.seed, stream::PHOTON, b);
            let mut store = Store {
                keep_surface,
                keep_volume,
                ..Store::default()
            };
            for _ in b * BATCH..((b + 1) * BATCH).min(it.photons) {
                trace_photon(world, max_depth, m, &mut rng, &mut store);
            }
            Ok(store)
        })
        .collect::<Result<_, _>>()?;
    let mut all = Store::default();
    for p in parts {
        all.surface.extend(p.surface);
        all.volume.extend(p.volume);
    }
    Ok(all)
}

/// What every point's gather needs.
struct Gather<'a> {
    world: &'a World,
    local: &'a LocalRadii,
    kernel: Kernel,
    seed: u64,
    max_depth: u32,
}

/// One point's estimate (before its pixel is known) and its deposits.
type Estimate = (Rgb, u64);

impl Gather<'_> {
    /// The gather radius at `p` after the iteration's factor `shrink`,
    /// and the squared kernel support: from the clamped reference radius,
    /// the k-th nearest of `tree`'s photons or the footprint `footprint`.
    /// The square is taken from the k-th photon's own squared distance
    /// (exact at factor 1), so that the strict test `d² < support²` leaves
    /// that photon out: the estimate counts the k − 1 inside.
    fn radius<T: Copy + Send + Sync>(
        &self,
        tree: &KdTree<T>,
        p: Vec3,
        footprint: Option<&f32>,
        shrink: f64,
    ) -> (f64, f32) {
        let (lo, hi) = (self.local.min, self.local.max);
        let r2 = match self.local.reference {
            Reference::Knn { k } => tree
                .kth_nearest_d2(p, k as usize, (hi * hi) as f32)
                .map_or(hi * hi, |d2| d2 as f64),
            Reference::Footprint { .. } => (footprint.copied().unwrap_or(0.0) as f64).powi(2),
        };
        let r2 = r2.clamp(lo * lo, hi * hi);
        let reach = shrink * self.kernel.support();
        (r2.sqrt() * shrink, (r2 * reach * reach) as f32)
    }

    /// Eq. 1 at surface point `v` (boundary stream index `index`): the
    /// photons of `tree` within its radius that the splat would count,
    /// each weighted by `factor(photon)` (the BSDF term beyond the point's
    /// weight), divided by the kernel's share in front of walls.
    fn surface(
        &self,
        tree: &KdTree<GlossyHit>,
        v: &VisiblePoint,
        index: u64,
        footprint: Option<&f32>,
        factor: impl Fn(&GlossyHit) -> Option<Rgb>,
    ) -> Estimate {
        let (r, support2) = self.radius(tree, v.p, footprint, self.local.shrink);
        let support = support2.sqrt();
        let slab = PLANE_TOLERANCE * support;
        let (mut sum, mut n) = ([0.0f64; 3], 0);
        tree.for_each_within(v.p, support2, |h, d2| {
            if v.depth + h.depth > self.max_depth
                || !same_surface(h.n, v.p - h.p, v.n, slab, NORMAL_AGREEMENT)
            {
                return;
            }
            if let Some(f) = factor(h) {
                let c = h.phi.mul_elem(f);
                let k = self.kernel.eval2(d2 as f64, r);
                add(&mut sum, c, k);
                n += 1;
            }
        });
        self.finish(v, index, support, sum, n)
    }

    /// The 3-D form at volume point `v` with its phase function `vp`.
    fn volume(
        &self,
        tree: &KdTree<VolumeHit>,
        (v, vp): (&VisiblePoint, &VolumePoint),
        index: u64,
        footprint: Option<&f32>,
    ) -> Estimate {
        let (r, support2) = self.radius(tree, v.p, footprint, self.local.shrink3);
        let support = support2.sqrt();
        let (mut sum, mut n) = ([0.0f64; 3], 0);
        tree.for_each_within(v.p, support2, |h, d2| {
            if v.depth + h.depth <= self.max_depth {
                let k = self.kernel.eval3(d2 as f64, r);
                add(&mut sum, h.phi * vp.phase.eval(vp.wo, h.wi), k);
                n += 1;
            }
        });
        self.finish(v, index, support, sum, n)
    }

    /// The point's weight times the sum, divided by its kernel's visible
    /// share at `support` ([`boundary::share`]).
    fn finish(
        &self,
        v: &VisiblePoint,
        index: u64,
        support: f32,
        sum: [f64; 3],
        n: u64,
    ) -> Estimate {
        let rays = self.world.boundary_rays;
        let share = boundary::share(
            self.world,
            v,
            (self.kernel, support),
            rays,
            self.seed,
            index,
        );
        let s = Vec3 {
            x: sum[0] as f32,
            y: sum[1] as f32,
            z: sum[2] as f32,
        };
        (v.weight.mul_elem(s) / share, n)
    }
}

/// `sum += c k`, in f64.
#[inline]
fn add(sum: &mut [f64; 3], c: Rgb, k: f64) {
    sum[0] += c.x as f64 * k;
    sum[1] += c.y as f64 * k;
    sum[2] += c.z as f64 * k;
}

/// Steps 2 and 3 with local radii: the photons traced and kept, a k-d
/// tree over them, and each visible point's estimate gathered at its own
/// radius and added to `image`. Returns the number of photons counted and
/// the wall seconds spent on the trees and the gather.
pub(super) fn photon_pass(
    world: &World,
    it: &IterationParams,
    local: &LocalRadii,
    points: EyePoints<'_>,
    image: &mut Image,
) -> Result<(u64, f64), Cancelled> {
    let on_surfaces = !(points.diffuse.is_empty() && points.glossy.is_empty());
    let store = store_photons(world, it, on_surfaces, !points.volume.is_empty())?;
    let gather_timer = std::time::Instant::now();
    let surface = KdTree::build(store.surface, |h| h.p);
    let volume = KdTree::build(store.volume, |h| h.p);
    let g = Gather {
        world,
        local,
        kernel: it.kernel,
        seed: it.seed,
        max_depth: world.limits.max_depth.unwrap_or(u32::MAX),
    };
    let fp = &points.footprints;
    let (first_glossy, first_volume) = points.boundary_firsts();
    let each = |n: usize, f: &(dyn Fn(usize) -> Estimate + Sync)| {
        (0..n)
            .into_par_iter()
            .map(|k| {
                if (it.cancelled)() {
                    Err(Cancelled)
                } else {
                    Ok(f(k))
                }
            })
            .collect::<Result<Vec<Estimate>, Cancelled>>()
    };
    let diffuse = each(points.diffuse.len(), &|k| {
        g.surface(
            &surface,
            &points.diffuse[k],
            k as u64,
            fp.diffuse.get(k),
            |_| Some(Vec3::ONE),
        )
    })?;
    let glossy = each(points.glossy.len(), &|k| {
        let gp: &GlossyPoint = &points.lobes[k];
        let index = first_glossy + k as u64;
        g.surface(&surface, &points.glossy[k], index, fp.glossy.get(k), |h| {
            gp.photon_factor(h)
        })
    })?;
    let volume = each(points.volume.len(), &|k| {
        let v = (&points.volume[k], &points.phases[k]);
        g.volume(&volume, v, first_volume + k as u64, fp.volume.get(k))
    })?;
    let mut deposits = 0;
    let all = [
        (&points.diffuse, diffuse),
        (&points.glossy, glossy),
        (&points.volume, volume),
    ];
    for (vps, estimates) in all {
        for (v, (e, n)) in vps.iter().zip(estimates) {
            let px = 3 * v.pixel as usize;
            image.data[px] += e.x;
            image.data[px + 1] += e.y;
            image.data[px + 2] += e.z;
            deposits += n;
        }
    }
    Ok((deposits, gather_timer.elapsed().as_secs_f64()))
}
