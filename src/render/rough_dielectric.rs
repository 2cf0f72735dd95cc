//! Mitsuba 3's `roughdielectric`: a rough glass boundary (Walter et al.
//! 2007) with the microfacet model of [`super::microfacet`], reflecting
//! and refracting, reimplemented from the formulas of Mitsuba's
//! `roughdielectric.cpp`.
//!
//! Local shading frame: z is the normal on the *outside* (`ext_ior`) side,
//! directions point away from the surface, `wi` is where the path came
//! from; `wi.z < 0` means arriving from inside. [`RoughDielectric::eval`]
//! returns `f(wi, wo) |cos θ_o|` as Mitsuba's `eval`:
//!
//! * reflection (wi, wo on one side): `F D G / (4 |cos θ_i|)` with the half
//!   vector `m = normalize(wi + wo)`;
//! * transmission: `(1 − F) D G η² |wi·m| |wo·m| / (|cos θ_i| (wi·m + η wo·m)²)`
//!   with `η` = (index on wo's side)/(index on wi's side) and
//!   `m = normalize(wi + η wo)`, times `1/η²` when carrying radiance (the
//!   solid-angle compression), as Mitsuba, and as the smooth `dielectric`
//!   arm of the integrator.
//!
//! `m` is always taken in the upper hemisphere. Sampling picks a
//! microfacet normal ([`Microfacet::sample_m`] for `wi` mirrored to the
//! upper side: GGX always samples visible normals, whatever the scene's
//! `sample_visible`; Beckmann samples `D cos θ_m`, without Mitsuba's
//! Walter-style roughness scaling), then reflection with probability F,
//! else refraction. The weight is `eval / pdf` for the chosen direction.

use crate::math::Vec3;
use crate::scene::Rgb;

use super::bsdf::{BsdfSample, Transport, fresnel_dielectric, reflect, refract};
use super::microfacet::Microfacet;

#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RoughDielectric {
    pub microfacet: Microfacet,
    /// `int_ior / ext_ior`.
    pub eta: f32,
    pub specular_reflectance: Rgb,
    pub specular_transmittance: Rgb,
}

/// The generalized half vector of `wi → wo` (upper hemisphere), whether it
/// is a reflection, and `η` = index on wo's side / index on wi's side.
fn half_vector(wi: Vec3, wo: Vec3, eta: f32) -> (Vec3, bool, f32) {
    let reflect = wi.z * wo.z > 0.0;
    let eta_ti = if wi.z > 0.0 { eta } else { 1.0 / eta };
    let m = (wi + wo * if reflect { 1.0 } else { eta_ti }).normalize();
    let m = if m.z < 0.0 { -m } else { m };
    (m, reflect, eta_ti)
}

impl RoughDielectric {
    /// The non-delta `f(wi, wo) |cos θ_o|` for `mode`, in both hemispheres.
    pub fn eval(&self, wi: Vec3, wo: Vec3, mode: Transport) -> Rgb {
        if wi.z == 0.0 || wo.z == 0.0 {
            return Vec3::ZERO;
        }
        let (m, reflect, eta) = half_vector(wi, wo, self.eta);
        let mf = &self.microfacet;
        let d = mf.d(m);
        let g = mf.g(wi, wo, m);
        if !(d > 0.0 && g > 0.0) {
            return Vec3::ZERO;
        }
        let (wim, wom) = (wi.dot(m), wo.dot(m));
        let (f, ..) = fresnel_dielectric(wim, self.eta);
        if reflect {
            return self.specular_reflectance * (f * d * g / (4.0 * wi.z.abs()));
        }
        let scale = match mode {
            Transport::Radiance => 1.0 / (eta * eta),
            Transport::Importance => 1.0,
        };
        let denom = wim + eta * wom;
        let v = scale * (1.0 - f) * d * g * eta * eta * wim * wom / (wi.z * denom * denom);
        if v.is_finite() {
            self.specular_transmittance * v.abs()
        } else {
            Vec3::ZERO
        }
    }

    /// The solid-angle density of [`RoughDielectric::sample`] at `wo`.
    pub fn pdf(&self, wi: Vec3, wo: Vec3) -> f32 {
        if wi.z == 0.0 || wo.z == 0.0 {
            return 0.0;
        }
        let (m, reflect, eta) = half_vector(wi, wo, self.eta);
        let (wim, wom) = (wi.dot(m), wo.dot(m));
        // Micro- and macro-surface must agree on the sides (as G1 does).
        if wim * wi.z <= 0.0 || wom * wo.z <= 0.0 {
            return 0.0;
        }
        let dwh_dwo = if reflect {
            1.0 / (4.0 * wom)
        } else {
            let denom = wim + eta * wom;
            eta * eta * wom / (denom * denom)
        };
        let wi_up = if wi.z < 0.0 { -wi } else { wi };
        let (f, ..) = fresnel_dielectric(wim, self.eta);
        let p = self.microfacet.pdf_m(wi_up, m) * if reflect { f } else { 1.0 - f } * dwh_dwo.abs();
        if p.is_finite() { p } else { 0.0 }
    }

    /// Samples reflection (probability F) or refraction about a sampled
    /// microfacet normal; `None` if the direction lands on the wrong side
    /// (the sample is lost, as in Mitsuba).
    pub fn sample(&self, wi: Vec3, u1: f32, u2: (f32, f32), mode: Transport) -> Option<BsdfSample> {
        if wi.z == 0.0 {
            return None;
        }
        let wi_up = if wi.z < 0.0 { -wi } else { wi };
        let m = self.microfacet.sample_m(wi_up, u2);
        let (f, cos_t, eta_ti) = fresnel_dielectric(wi.dot(m), self.eta);
        let wo = if u1 <= f {
            let wo = reflect(wi, m);
            if wo.z * wi.z <= 0.0 {
                return None;
            }
            wo
        } else {
            let wo = refract(wi, m, cos_t, eta_ti).normalize();
            if wo.z * wi.z >= 0.0 {
                return None;
            }
            wo
        };
        let pdf = self.pdf(wi, wo);
        if !(pdf > 0.0 && pdf.is_finite()) {
            return None;
        }
        let weight = self.eval(wi, wo, mode) / pdf;
        Some(BsdfSample {
            wo,
            weight,
            pdf,
            delta: false,
        })
    }
}
