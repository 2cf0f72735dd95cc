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
//! any, so scenes without glossy surfaces do no work here. The BSDF factor
//! is unbounded (a sharp lobe seen at grazing angles), so the fixed-point
//! sums are 128-bit: with the diffuse splat's unit (the largest diffuse
//! contribution is 2^32) they hold contributions up to 2^96 times that
//! without overflow, and integer sums keep the image independent of the
//! order and the thread count.

use super::grid::{Grid, VisiblePoint};
use super::lobe::{Frame, Lobe};
use super::splat::{KernelWeight, add_estimates};
use crate::image::Image;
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
pub(super) struct GlossyPoints<'w> {
    pub(super) vps: Vec<VisiblePoint>,
    pub(super) points: Vec<GlossyPoint<'w>>,
    pub(super) grid: Grid,
}

impl<'w> GlossyPoints<'w> {
    /// `None` when there are no glossy visible points (no work at all).
    pub(super) fn build(
        vps: Vec<VisiblePoint>,
        points: Vec<GlossyPoint<'w>>,
        support: f32,
    ) -> Option<GlossyPoints<'w>> {
        if vps.is_empty() {
            return None;
        }
        let grid = Grid::build(&vps, support);
        Some(GlossyPoints { vps, points, grid })
    }

    /// Adds the summed estimates to `image` (`unit` = the fixed-point unit).
    pub(super) fn resolve(&self, partials: &[GlossySplatter], unit: f64, image: &mut Image) {
        add_estimates(image, &self.grid, &self.vps, unit, |slot| {
            let mut s = [0u128; 3];
            for w in partials {
                (0..3).for_each(|c| s[c] = s[c].saturating_add(w.acc[slot][c]));
            }
            s.map(|v| v as f64)
        });
    }
}

/// One worker's pending glossy hits and its 128-bit sums per grid entry.
pub(super) struct GlossySplatter {
    pub(super) hits: Vec<GlossyHit>,
    acc: Vec<[u128; 3]>,
    pub(super) deposits: u64,
}

impl GlossySplatter {
    pub(super) fn new(g: Option<&GlossyPoints<'_>>) -> GlossySplatter {
        GlossySplatter {
            hits: Vec::new(),
            acc: vec![[0; 3]; g.map_or(0, |g| g.grid.entry_vp.len())],
            deposits: 0,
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
        let (acc, deposits) = (&mut self.acc, &mut self.deposits);
        for h in &self.hits {
            g.grid.for_each_near(h.p, h.n, support, |slot, depth, d2| {
                if depth as u32 + h.depth > max_depth {
                    return;
                }
                let gp = &g.points[g.grid.entry_vp[slot] as usize];
                // The photon's own surface: its density is per area there.
                let cos_g = h.wi.dot(h.n).abs();
                if cos_g <= 0.0 {
                    return;
                }
                let f = gp.lobe.eval(gp.wo, gp.frame.to_local(h.wi)) / cos_g;
                let c = h.phi.mul_elem(f) * weight.at(d2);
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
