//! Visible points on glossy surfaces (paper Fig. 9): where an eye path
//! stops on a lobe rough enough to gather ([`super::lobe`]), every photon
//! within the kernel support is weighted by the full BSDF for its own
//! incoming direction:
//!
//! `L(x, ωe) ≈ Σ_j k_r(x_j − x) Φ_j f(ωe, ωj) |ωj·ns| / |ωj·ng_j|`
//!
//! (Eq. 1 with `γ_j = f Φ_j`; the cosine ratio is the adjoint correction for
//! shading normals: photons arrive with a density per geometric area of the
//! surface they hit, normal `ng_j`, while the BSDF integrates against the
//! shading cosine; Veach 1997, Sec. 5.3). It is 1 where the shading and
//! geometric normals agree.
//!
//! These points live in their own grid, built only when an iteration has
//! any, with 128-bit sums ([`super::splat::PointSet`]).

use super::lobe::{Frame, Lobe};
use super::splat::{KernelWeight, PointSet, WideSums};
use crate::math::Vec3;
use crate::scene::Rgb;

/// What a glossy visible point needs beyond its [`VisiblePoint`] (whose
/// `weight` is the eye-path throughput, without the BSDF).
#[derive(Clone, Copy, Debug)]
pub(super) struct GlossyPoint<'w> {
    pub(super) frame: Frame,
    /// Towards the eye, in `frame`.
    pub(super) wo: Vec3,
    pub(super) lobe: Lobe<'w>,
}

impl GlossyPoint<'_> {
    /// `f(ωe, ωj) / |ωj·ng_j|` for photon `h` (the BSDF and the adjoint
    /// cosine ratio of the module header; the shading cosine is in the
    /// lobe), or `None` for a photon arriving edge-on to its own surface.
    #[inline]
    pub(super) fn photon_factor(&self, h: &GlossyHit) -> Option<Rgb> {
        // The photon's own surface: its density is per area there.
        let cos_g = h.wi.dot(h.n).abs();
        if cos_g <= 0.0 {
            return None;
        }
        Some(self.lobe.eval(self.wo, self.frame.to_local(h.wi)) / cos_g)
    }
}

/// A photon hit near a glossy visible point.
#[derive(Clone, Copy)]
pub(super) struct GlossyHit {
    pub(super) p: Vec3,
    /// Geometric normal on the side the photon came from.
    pub(super) n: Vec3,
    /// Towards where the photon came from (unit).
    pub(super) wi: Vec3,
    pub(super) phi: Rgb,
    pub(super) depth: u32,
}

/// The glossy visible points of an iteration and their grid.
pub(super) type GlossyPoints<'w> = PointSet<GlossyPoint<'w>>;

/// One worker's pending glossy hits and its sums.
pub(super) struct GlossySplatter {
    pub(super) hits: Vec<GlossyHit>,
    pub(super) sums: WideSums,
}

impl GlossySplatter {
    pub(super) fn new(g: Option<&GlossyPoints<'_>>) -> GlossySplatter {
        GlossySplatter {
            hits: Vec::new(),
            sums: WideSums::new(g),
        }
    }

    /// Splats the pending hits (no sorting: there are few, and the sums are
    /// integers, so the order does not matter).
    pub(super) fn flush(
        &mut self,
        g: &GlossyPoints<'_>,
        weight: &KernelWeight,
        support: f32,
        max_depth: u32,
    ) {
        let sums = &mut self.sums;
        for h in &self.hits {
            g.grid.for_each_near(h.p, h.n, support, |slot, depth, d2| {
                if depth as u32 + h.depth > max_depth {
                    return;
                }
                if let Some(f) = g.point(slot).photon_factor(h) {
                    sums.add(slot, h.phi.mul_elem(f) * weight.at(d2));
                }
            });
        }
        self.hits.clear();
    }
}
