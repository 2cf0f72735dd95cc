//! Mitsuba 3's `plastic` and `roughplastic`: a dielectric coat (smooth, or
//! rough with the microfacet model of [`super::microfacet`]) over a
//! Lambertian base, with the light bouncing inside the coat folded into
//! the diffuse term. Reimplemented from the formulas of Mitsuba's
//! `plastic.cpp` and `roughplastic.cpp`; local shading frame, z = normal,
//! directions away from the surface, one-sided (black from below).
//!
//! Diffuse part of `f cos θ_o` (both models):
//! `ρ / (1 − r_int) · cos θ_o/π · η⁻² · t(wi) t(wo)`, with `r_int` replaced by
//! `ρ r_int` if `nonlinear`; `ρ` the diffuse reflectance and `η = int_ior/ext_ior`.
//! * `plastic`: `t(w) = 1 − F(cos θ)` and `r_int` = Mitsuba's fitted
//!   `fresnel_diffuse_reflectance(1/η)`; the coat's mirror reflection is a
//!   delta lobe of weight `F(cos θ_i) · specular_reflectance`.
//! * `roughplastic`: the rough coat's reflection `F D G / (4 cos θ_i)`, and
//!   `t(w)` / `r_int` precomputed as Mitsuba does ([`RoughPlastic::new`]).
//!
//! Transport mode does not matter (reflection only).

use crate::math::{Vec3, vec3};
use crate::scene::{MicrofacetDistribution, Rgb};
use std::f32::consts::FRAC_1_PI;

use super::bsdf::{
    BsdfSample, Transport, fresnel_dielectric, fresnel_diffuse_reflectance, reflect,
};
use super::microfacet::Microfacet;
use super::sampling::cosine_hemisphere;

/// Mitsuba's `specular_sampling_weight`: the mean specular over the
/// mean specular plus mean diffuse reflectance (channel means).
fn specular_sampling_weight(diffuse: Rgb, specular: Rgb) -> f32 {
    let mean = |c: Rgb| (c.x + c.y + c.z) / 3.0;
    let s = mean(specular);
    s / (mean(diffuse) + s)
}

/// Probability of the coat's lobe from its reflectance `r` at wi.
fn coat_probability(r: f32, w: f32) -> f32 {
    let ps = r * w;
    let pd = (1.0 - r) * (1.0 - w);
    if ps + pd > 0.0 { ps / (ps + pd) } else { 0.0 }
}

/// The diffuse base seen through the coat: `ρ / (1 − r_int)` (or `ρ r_int`).
fn base(diffuse: Rgb, r_int: f32, nonlinear: bool) -> Rgb {
    let d = if nonlinear {
        Vec3::ONE - diffuse * r_int
    } else {
        Vec3::splat(1.0 - r_int)
    };
    vec3(diffuse.x / d.x, diffuse.y / d.y, diffuse.z / d.z)
}

/// Mitsuba's smooth `plastic`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Plastic {
    pub diffuse_reflectance: Rgb,
    pub specular_reflectance: Rgb,
    /// `int_ior / ext_ior`.
    pub eta: f32,
    pub nonlinear: bool,
}

impl Plastic {
    fn fresnel(&self, cos: f32) -> f32 {
        fresnel_dielectric(cos, self.eta).0
    }

    /// The probability that [`Plastic::sample`] picks the coat's mirror
    /// reflection, for `cos_i` = cos θ_i > 0.
    pub fn delta_probability(&self, cos_i: f32) -> f32 {
        let w = specular_sampling_weight(self.diffuse_reflectance, self.specular_reflectance);
        coat_probability(self.fresnel(cos_i), w)
    }

    /// The non-delta (diffuse) `f(wi, wo) cos θ_o`.
    pub fn eval(&self, wi: Vec3, wo: Vec3, _mode: Transport) -> Rgb {
        if wi.z <= 0.0 || wo.z <= 0.0 {
            return Vec3::ZERO;
        }
        let r_int = fresnel_diffuse_reflectance(1.0 / self.eta);
        let t = (1.0 - self.fresnel(wi.z)) * (1.0 - self.fresnel(wo.z));
        base(self.diffuse_reflectance, r_int, self.nonlinear)
            * (wo.z * FRAC_1_PI * t / (self.eta * self.eta))
    }

    /// `(1 − delta probability) · cos θ_o / π`.
    pub fn pdf(&self, wi: Vec3, wo: Vec3) -> f32 {
        if wi.z <= 0.0 || wo.z <= 0.0 {
            return 0.0;
        }
        (1.0 - self.delta_probability(wi.z)) * wo.z * FRAC_1_PI
    }

    /// The mirror reflection with probability [`Plastic::delta_probability`]
    /// (weight F · specular_reflectance / that probability), else a
    /// cosine-weighted diffuse direction.
    pub fn sample(&self, wi: Vec3, u1: f32, u2: (f32, f32), mode: Transport) -> Option<BsdfSample> {
        if wi.z <= 0.0 {
            return None;
        }
        let p = self.delta_probability(wi.z);
        if u1 < p {
            return Some(BsdfSample {
                wo: vec3(-wi.x, -wi.y, wi.z),
                weight: self.specular_reflectance * (self.fresnel(wi.z) / p),
                pdf: p,
                delta: true,
            });
        }
        let wo = cosine_hemisphere(vec3(0.0, 0.0, 1.0), u2);
        let pdf = self.pdf(wi, wo);
        if !(pdf > 0.0) {
            return None;
        }
        Some(BsdfSample {
            wo,
            weight: self.eval(wi, wo, mode) / pdf,
            pdf,
            delta: false,
        })
    }
}

/// Entries of Mitsuba's `external_transmittance` table over cos θ ∈ [0, 1].
pub const TRANSMITTANCE_RES: usize = 64;

/// Mitsuba's `roughplastic` (isotropic). Build it with [`RoughPlastic::new`],
/// which integrates the coat's tables (a few ms: do it once per material).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RoughPlastic {
    pub microfacet: Microfacet,
    pub diffuse_reflectance: Rgb,
    pub specular_reflectance: Rgb,
    /// `int_ior / ext_ior`.
    pub eta: f32,
    pub nonlinear: bool,
    /// The rough coat's transmittance `t(cos θ)` from outside, at
    /// `cos θ = max(k/63, 1e-6)`, `k = 0..64`.
    pub external_transmittance: [f32; TRANSMITTANCE_RES],
    /// The coat's hemispherical reflectance from inside, `r_int`.
    pub internal_reflectance: f32,
}

impl RoughPlastic {
    pub fn new(
        distribution: MicrofacetDistribution,
        alpha: f32,
        diffuse_reflectance: Rgb,
        specular_reflectance: Rgb,
        eta: f32,
        nonlinear: bool,
    ) -> RoughPlastic {
        let microfacet = Microfacet {
            distribution,
            alpha_u: alpha,
            alpha_v: alpha,
        };
        let (external_transmittance, internal_reflectance) =
            super::plastic_tables::tables(&microfacet, eta);
        RoughPlastic {
            microfacet,
            diffuse_reflectance,
            specular_reflectance,
            eta,
            nonlinear,
            external_transmittance,
            internal_reflectance,
        }
    }

    /// `t(cos θ)` linearly interpolated in the table, as Mitsuba's `lerp_gather`.
    fn transmittance(&self, cos: f32) -> f32 {
        let x = cos * (TRANSMITTANCE_RES - 1) as f32;
        let i = (x as usize).min(TRANSMITTANCE_RES - 2);
        let (a, b) = (
            self.external_transmittance[i],
            self.external_transmittance[i + 1],
        );
        a + (b - a) * (x - i as f32)
    }

    fn specular_probability(&self, cos_i: f32) -> f32 {
        let w = specular_sampling_weight(self.diffuse_reflectance, self.specular_reflectance);
        coat_probability(1.0 - self.transmittance(cos_i), w)
    }

    /// `f(wi, wo) cos θ_o`: the coat's glossy reflection plus the base.
    pub fn eval(&self, wi: Vec3, wo: Vec3, _mode: Transport) -> Rgb {
        if wi.z <= 0.0 || wo.z <= 0.0 {
            return Vec3::ZERO;
        }
        let h = (wi + wo).normalize();
        let mf = &self.microfacet;
        let (f, ..) = fresnel_dielectric(wi.dot(h), self.eta);
        let spec = self.specular_reflectance * (f * mf.d(h) * mf.g(wi, wo, h) / (4.0 * wi.z));
        let t = self.transmittance(wi.z) * self.transmittance(wo.z);
        let diffuse = base(
            self.diffuse_reflectance,
            self.internal_reflectance,
            self.nonlinear,
        ) * (FRAC_1_PI * wo.z * t / (self.eta * self.eta));
        spec + diffuse
    }

    /// The density of [`RoughPlastic::sample`]: the glossy lobe's with the
    /// probability `(1 − t_i) w / ((1 − t_i) w + t_i (1 − w))`, plus the
    /// cosine lobe's.
    pub fn pdf(&self, wi: Vec3, wo: Vec3) -> f32 {
        if wi.z <= 0.0 || wo.z <= 0.0 {
            return 0.0;
        }
        let ps = self.specular_probability(wi.z);
        let h = (wi + wo).normalize();
        let woh = wo.dot(h);
        let spec = if woh > 0.0 {
            self.microfacet.pdf_m(wi, h) / (4.0 * woh)
        } else {
            0.0
        };
        ps * spec + (1.0 - ps) * wo.z * FRAC_1_PI
    }

    /// The glossy lobe (a sampled microfacet normal) or the cosine lobe;
    /// weight `eval / pdf`. `None` if the reflection points below the surface.
    pub fn sample(&self, wi: Vec3, u1: f32, u2: (f32, f32), mode: Transport) -> Option<BsdfSample> {
        if wi.z <= 0.0 {
            return None;
        }
        let wo = if u1 < self.specular_probability(wi.z) {
            reflect(wi, self.microfacet.sample_m(wi, u2))
        } else {
            cosine_hemisphere(vec3(0.0, 0.0, 1.0), u2)
        };
        if wo.z <= 0.0 {
            return None;
        }
        let pdf = self.pdf(wi, wo);
        if !(pdf > 0.0 && pdf.is_finite()) {
            return None;
        }
        Some(BsdfSample {
            wo,
            weight: self.eval(wi, wo, mode) / pdf,
            pdf,
            delta: false,
        })
    }
}
