//! The glossy BSDFs at a hit, resolved for rendering, and the rule that
//! decides where an eye path stops for the density estimate (paper
//! Sec. 4.3 and Fig. 9).
//!
//! Stochastic PPM lets anything sampled per pixel converge as long as each
//! iteration draws a new sample. A glossy lobe can therefore be handled two
//! ways: *sampled through* (the eye path picks one direction per iteration
//! and goes on, like on a mirror; photons do the same) or *gathered* (the
//! eye path stops, and every photon near the point is weighted by the full
//! BSDF for its own incoming direction, Fig. 9). Both converge to the same
//! image. Sharp lobes are better sampled through (few photons fall inside a
//! narrow lobe, so gathering there is noisy); wide lobes are better gathered
//! (one direction per iteration is a poor estimate of a wide integral). The
//! roughness threshold (`--glossy-threshold`, Mitsuba's `alpha`) chooses:
//! lobes at least that rough are gathered.

use super::bsdf::{BsdfSample, Transport};
use super::microfacet::RoughConductor;
use super::plastic::Plastic;
use super::rough_plastic::{Colours, RoughPlastic};
use super::sampling::{Random, cosine_hemisphere};
use crate::math::{Vec3, vec3};
use crate::scene::Rgb;
use std::f32::consts::FRAC_1_PI;

/// The default `--glossy-threshold`: lobes with `alpha` of at least this
/// are gathered, sharper ones are sampled through.
pub const DEFAULT_GLOSSY_THRESHOLD: f32 = 0.05;

/// An orthonormal shading frame: `n` is the shading normal.
#[derive(Clone, Copy, Debug)]
pub(super) struct Frame {
    s: Vec3,
    t: Vec3,
    pub(super) n: Vec3,
}

impl Frame {
    /// The frame of `n` with the tangents of [`Vec3::basis`] (Mitsuba orients
    /// `alpha_u` along dp/du instead: an anisotropic lobe may be rotated
    /// against Mitsuba's; isotropic ones are the same).
    pub(super) fn new(n: Vec3) -> Frame {
        let (s, t) = n.basis();
        Frame { s, t, n }
    }
    pub(super) fn to_local(self, v: Vec3) -> Vec3 {
        vec3(v.dot(self.s), v.dot(self.t), v.dot(self.n))
    }
    pub(super) fn to_world(self, v: Vec3) -> Vec3 {
        self.s * v.x + self.t * v.y + self.n * v.z
    }
}

/// A BSDF with a non-delta part, its parameters looked up at the hit (the
/// rough plastic's coat tables are the shape's, built once per scene).
#[derive(Clone, Copy, Debug)]
pub(super) enum Lobe<'w> {
    /// Lambertian reflection in the shading frame: a diffuse surface whose
    /// shading normals differ from its geometric ones (smooth meshes), so
    /// that the estimate can apply the adjoint factor. Always gathered.
    Diffuse(Rgb),
    RoughConductor(RoughConductor),
    /// Smooth coat over a diffuse base: eye paths choose the coat's mirror
    /// or the base (`Plastic::delta_probability`) and gather the base; the
    /// gathered `eval` is the base alone. Always gathered.
    Plastic(Plastic),
    RoughPlastic(&'w RoughPlastic, Colours),
}

impl Lobe<'_> {
    /// The roughness that [`gathers`](Lobe::gathers) compares: the smaller
    /// of the two `alpha`s (the sharper direction decides the noise);
    /// infinite for lobes with a diffuse part that must be gathered.
    pub(super) fn roughness(&self) -> f32 {
        match self {
            Lobe::Diffuse(_) | Lobe::Plastic(_) => f32::INFINITY,
            Lobe::RoughConductor(b) => b.alpha_u.min(b.alpha_v),
            Lobe::RoughPlastic(b, _) => b.microfacet.alpha_u,
        }
    }

    /// Whether eye paths stop here for the estimate (see the module notes).
    pub(super) fn gathers(&self, threshold: f32) -> bool {
        self.roughness() >= threshold
    }

    /// The non-delta `f(wi, wo) |cos θo|` in the local frame (Mitsuba's
    /// `eval`), radiance transport: `wi` towards the eye, `wo` towards the
    /// light.
    pub(super) fn eval(&self, wi: Vec3, wo: Vec3) -> Rgb {
        match self {
            Lobe::Diffuse(albedo) if wi.z > 0.0 && wo.z > 0.0 => *albedo * (wo.z * FRAC_1_PI),
            Lobe::Diffuse(_) => Vec3::ZERO,
            Lobe::RoughConductor(b) => b.eval(wi, wo),
            Lobe::Plastic(b) => b.eval(wi, wo, Transport::Radiance),
            Lobe::RoughPlastic(b, c) => b.eval_with(*c, wi, wo, Transport::Radiance),
        }
    }

    /// A sampled direction of the whole BSDF (delta lobes included),
    /// `weight = f |cos θo| / pdf`.
    pub(super) fn sample(
        &self,
        wi: Vec3,
        rng: &mut impl Random,
        mode: Transport,
    ) -> Option<BsdfSample> {
        match self {
            Lobe::Diffuse(albedo) => {
                let wo = cosine_hemisphere(vec3(0.0, 0.0, 1.0), rng.f32x2());
                (wi.z > 0.0 && wo.z > 0.0).then_some(BsdfSample {
                    wo,
                    weight: *albedo,
                    pdf: wo.z * FRAC_1_PI,
                    delta: false,
                })
            }
            Lobe::RoughConductor(b) => b.sample(wi, rng.f32x2()),
            Lobe::Plastic(b) => b.sample(wi, rng.f32(), rng.f32x2(), mode),
            Lobe::RoughPlastic(b, c) => b.sample_with(*c, wi, rng.f32(), rng.f32x2(), mode),
        }
    }
}
