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
//! when an iteration has any, so scenes without media do no work here; the
//! phase factor is unbounded for `hg` near |g| = 1, so the sums are 128-bit
//! ([`super::splat::PointSet`]).

use super::medium::Phase;
use super::splat::{KernelWeight, PointSet, WideSums};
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
pub(super) type VolumePoints = PointSet<VolumePoint>;

/// One worker's pending volume photons and its sums.
pub(super) struct VolumeSplatter {
    pub(super) hits: Vec<VolumeHit>,
    pub(super) sums: WideSums,
}

impl VolumeSplatter {
    pub(super) fn new(v: Option<&VolumePoints>) -> VolumeSplatter {
        VolumeSplatter {
            hits: Vec::new(),
            sums: WideSums::new(v),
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
        let sums = &mut self.sums;
        for h in &self.hits {
            v.grid.for_each_within(h.p, support, |slot, depth, d2| {
                if depth as u32 + h.depth <= max_depth {
                    let vp = v.point(slot);
                    sums.add(slot, h.phi * (vp.phase.eval(vp.wo, h.wi) * weight.at(d2)));
                }
            });
        }
        self.hits.clear();
    }
}
