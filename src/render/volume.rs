//! Visible points in participating media and their splat (paper Sec. 4.2).
//!
//! An eye path in a medium samples the distance to its first interaction
//! ([`super::medium`]); where that is a scattering point, the path stops
//! there as a *volume visible point* with the weight `T(t)/p(t)` (one point
//! per eye ray: the "points along the ray" form of the volume estimate,
//! chosen by free-flight sampling, rather than a beam estimate, because it
//! needs no new query and its cost does not grow with the ray's length).
//! Photons are stored where they scatter in a medium, with the flux they
//! carry on (already times `T/p · σs`), so that the in-scattered radiance
//! at a visible point is (Eq. 1 with a 3-D kernel):
//!
//! `σs ∫ p(ωe, ω) L(x, ω) dω ≈ Σ_j k³_r(x_j − x) p(ωe, ωj) Φ_j`
//!
//! with the volume radius r of Eq. 20 (`--radius3`). Over the iterations
//! the estimate converges as the surface one does (Sec. 4.2, Fig. 12).
//!
//! The points live in their own grid (queried without normals), built only
//! when an iteration has any: scenes without media do no work here. The
//! phase factor is unbounded for `hg` near |g| = 1, so the fixed-point sums
//! are 128-bit, as the glossy ones.

use super::grid::{Grid, VisiblePoint};
use super::medium::Phase;
use super::splat::{KernelWeight, add_estimates};
use crate::image::Image;
use crate::math::Vec3;
use crate::scene::Rgb;

/// What a volume visible point needs beyond its [`VisiblePoint`] (whose
/// `weight` is the eye-path throughput and whose normal is zero).
#[derive(Clone, Copy, Debug)]
pub(super) struct VolumePoint {
    /// Towards the eye.
    pub(super) wo: Vec3,
    pub(super) phase: Phase,
}

/// A photon scattering in a medium near the volume visible points.
#[derive(Clone, Copy)]
pub(super) struct VolumeHit {
    pub(super) p: Vec3,
    /// Towards where the photon came from (unit).
    pub(super) wi: Vec3,
    pub(super) phi: Rgb,
    pub(super) depth: u32,
}

/// The volume visible points of an iteration and their grid.
pub(super) struct VolumePoints {
    pub(super) vps: Vec<VisiblePoint>,
    pub(super) points: Vec<VolumePoint>,
    pub(super) grid: Grid,
}

impl VolumePoints {
    /// `None` when there are no volume visible points (no work at all).
    pub(super) fn build(
        vps: Vec<VisiblePoint>,
        points: Vec<VolumePoint>,
        support: f32,
    ) -> Option<VolumePoints> {
        if vps.is_empty() {
            return None;
        }
        let grid = Grid::build(&vps, support);
        Some(VolumePoints { vps, points, grid })
    }

    /// Adds the summed estimates to `image` (`unit` = the fixed-point unit).
    pub(super) fn resolve(&self, partials: &[VolumeSplatter], unit: f64, image: &mut Image) {
        add_estimates(image, &self.grid, &self.vps, unit, |slot| {
            let mut s = [0u128; 3];
            for w in partials {
                (0..3).for_each(|c| s[c] = s[c].saturating_add(w.acc[slot][c]));
            }
            s.map(|v| v as f64)
        });
    }
}

/// One worker's pending volume photons and its 128-bit sums per grid entry.
pub(super) struct VolumeSplatter {
    pub(super) hits: Vec<VolumeHit>,
    acc: Vec<[u128; 3]>,
    pub(super) deposits: u64,
}

impl VolumeSplatter {
    pub(super) fn new(v: Option<&VolumePoints>) -> VolumeSplatter {
        VolumeSplatter {
            hits: Vec::new(),
            acc: vec![[0; 3]; v.map_or(0, |v| v.grid.entry_vp.len())],
            deposits: 0,
        }
    }

    /// Splats the pending photons (in any order: the sums are integers).
    /// `weight` is the 3-D kernel at the volume radius, `support` its reach.
    pub(super) fn flush(
        &mut self,
        v: &VolumePoints,
        weight: &KernelWeight,
        support: f32,
        max_depth: u32,
    ) {
        let (acc, deposits) = (&mut self.acc, &mut self.deposits);
        for h in &self.hits {
            v.grid.for_each_within(h.p, support, |slot, depth, d2| {
                if depth as u32 + h.depth > max_depth {
                    return;
                }
                let vp = &v.points[v.grid.entry_vp[slot] as usize];
                let c = h.phi * (vp.phase.eval(vp.wo, h.wi) * weight.at(d2));
                if !c.is_finite() {
                    return;
                }
                let a = &mut acc[slot];
                a[0] = a[0].saturating_add((c.x + 0.5) as u128);
                a[1] = a[1].saturating_add((c.y + 0.5) as u128);
                a[2] = a[2].saturating_add((c.z + 0.5) as u128);
                *deposits += 1;
            });
        }
        self.hits.clear();
    }
}
