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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::math::vec3;
    use crate::render::bsdf_tests::{albedo, chi2_p, rel_diff, sph};
    use crate::scene::MicrofacetDistribution::{self, Beckmann, Ggx};
    use Transport::{Importance, Radiance};
    use std::f32::consts::PI;

    fn rd(distribution: MicrofacetDistribution, alpha_u: f32, alpha_v: f32) -> RoughDielectric {
        RoughDielectric {
            microfacet: Microfacet {
                distribution,
                alpha_u,
                alpha_v,
            },
            eta: 1.5,
            specular_reflectance: Vec3::ONE,
            specular_transmittance: Vec3::ONE,
        }
    }

    /// distribution, alpha_u, alpha_v, [θi, φi, θo, φo], mode, eval.
    type EvalRow = (MicrofacetDistribution, f32, f32, [f32; 4], Transport, f32);

    /// Mitsuba 3.9.1's `eval` (f · |cos θ_o|) of roughdielectric, int_ior
    /// 1.5, ext_ior 1, from (scalar_rgb; channel 0, all three are equal):
    /// ```python
    /// def sph(t,p): return mi.Vector3f(math.sin(t)*math.cos(p), math.sin(t)*math.sin(p), math.cos(t))
    /// b = mi.load_dict({'type':'roughdielectric','distribution':dist,'alpha_u':au,'alpha_v':av,
    ///                   'int_ior':1.5,'ext_ior':1.0})
    /// si = mi.SurfaceInteraction3f(); si.wi = sph(ti,pi); si.n = mi.Vector3f(0,0,1)
    /// si.sh_frame = mi.Frame3f(mi.Vector3f(0,0,1))
    /// b.eval(mi.BSDFContext(mode), si, sph(to,po))[0]   # mode: mi.TransportMode.Radiance / Importance
    /// ```
    /// Columns: distribution, alpha_u, alpha_v, [θi, φi, θo, φo], mode, eval
    /// (θ > π/2: inside the glass).
    #[rustfmt::skip]
    const MITSUBA_EVAL: &[EvalRow] = &[
        (Beckmann, 0.1, 0.1, [0.3, 0.2, 0.35, 3.3], Radiance, 0.31343034),
        (Beckmann, 0.1, 0.1, [0.3, 0.2, 0.35, 3.3], Importance, 0.31343034),
        (Beckmann, 0.1, 0.1, [1.0, 0.0, 0.9, 3.1], Radiance, 0.7212654),
        (Beckmann, 0.1, 0.1, [1.0, 0.0, 0.9, 3.1], Importance, 0.7212654),
        (Beckmann, 0.1, 0.1, [0.5, 1.0, PI - 0.3, 4.0], Radiance, 14.683743),
        (Beckmann, 0.1, 0.1, [0.5, 1.0, PI - 0.3, 4.0], Importance, 33.038418),
        (Beckmann, 0.1, 0.1, [1.2, 2.0, PI - 0.6, 5.3], Radiance, 0.51001406),
        (Beckmann, 0.1, 0.1, [1.2, 2.0, PI - 0.6, 5.3], Importance, 1.1475315),
        (Beckmann, 0.1, 0.1, [PI - 0.4, 0.5, 0.6, 3.0], Radiance, 5.952848e-17),
        (Beckmann, 0.1, 0.1, [PI - 0.4, 0.5, 0.6, 3.0], Importance, 2.64571e-17),
        (Beckmann, 0.1, 0.1, [PI - 0.3, 0.2, PI - 0.35, 3.3], Radiance, 0.32151842),
        (Beckmann, 0.1, 0.1, [PI - 0.3, 0.2, PI - 0.35, 3.3], Importance, 0.32151842),
        (Beckmann, 0.1, 0.1, [PI - 0.2, 1.0, 0.9, 4.5], Radiance, 7.288476e-16),
        (Beckmann, 0.1, 0.1, [PI - 0.2, 1.0, 0.9, 4.5], Importance, 3.2393224e-16),
        (Beckmann, 0.1, 0.1, [0.8, 0.3, PI - 0.2, 3.6], Radiance, 1.0704597e-12),
        (Beckmann, 0.1, 0.1, [0.8, 0.3, PI - 0.2, 3.6], Importance, 2.4085337e-12),
        (Beckmann, 0.3, 0.3, [0.3, 0.2, 0.35, 3.3], Radiance, 0.036976077),
        (Beckmann, 0.3, 0.3, [0.3, 0.2, 0.35, 3.3], Importance, 0.036976077),
        (Beckmann, 0.3, 0.3, [1.0, 0.0, 0.9, 3.1], Radiance, 0.10792572),
        (Beckmann, 0.3, 0.3, [1.0, 0.0, 0.9, 3.1], Importance, 0.10792572),
        (Beckmann, 0.3, 0.3, [0.5, 1.0, PI - 0.3, 4.0], Radiance, 8.097738),
        (Beckmann, 0.3, 0.3, [0.5, 1.0, PI - 0.3, 4.0], Importance, 18.219908),
        (Beckmann, 0.3, 0.3, [1.2, 2.0, PI - 0.6, 5.3], Radiance, 1.2918038),
        (Beckmann, 0.3, 0.3, [1.2, 2.0, PI - 0.6, 5.3], Importance, 2.906558),
        (Beckmann, 0.3, 0.3, [PI - 0.4, 0.5, 0.6, 3.0], Radiance, 0.17120118),
        (Beckmann, 0.3, 0.3, [PI - 0.4, 0.5, 0.6, 3.0], Importance, 0.07608941),
        (Beckmann, 0.3, 0.3, [PI - 0.3, 0.2, PI - 0.35, 3.3], Radiance, 0.03793025),
        (Beckmann, 0.3, 0.3, [PI - 0.3, 0.2, PI - 0.35, 3.3], Importance, 0.03793025),
        (Beckmann, 0.3, 0.3, [PI - 0.2, 1.0, 0.9, 4.5], Radiance, 0.013460291),
        (Beckmann, 0.3, 0.3, [PI - 0.2, 1.0, 0.9, 4.5], Importance, 0.005982352),
        (Beckmann, 0.3, 0.3, [0.8, 0.3, PI - 0.2, 3.6], Radiance, 0.058969818),
        (Beckmann, 0.3, 0.3, [0.8, 0.3, PI - 0.2, 3.6], Importance, 0.13268209),
        (Beckmann, 0.2, 0.5, [0.3, 0.2, 0.35, 3.3], Radiance, 0.032972477),
        (Beckmann, 0.2, 0.5, [0.3, 0.2, 0.35, 3.3], Importance, 0.032972477),
        (Beckmann, 0.2, 0.5, [1.0, 0.0, 0.9, 3.1], Radiance, 0.09426174),
        (Beckmann, 0.2, 0.5, [1.0, 0.0, 0.9, 3.1], Importance, 0.09426174),
        (Beckmann, 0.2, 0.5, [0.5, 1.0, PI - 0.3, 4.0], Radiance, 7.769293),
        (Beckmann, 0.2, 0.5, [0.5, 1.0, PI - 0.3, 4.0], Importance, 17.480907),
        (Beckmann, 0.2, 0.5, [1.2, 2.0, PI - 0.6, 5.3], Radiance, 1.1908834),
        (Beckmann, 0.2, 0.5, [1.2, 2.0, PI - 0.6, 5.3], Importance, 2.6794875),
        (Beckmann, 0.2, 0.5, [PI - 0.4, 0.5, 0.6, 3.0], Radiance, 2.737852),
        (Beckmann, 0.2, 0.5, [PI - 0.4, 0.5, 0.6, 3.0], Importance, 1.2168231),
        (Beckmann, 0.2, 0.5, [PI - 0.3, 0.2, PI - 0.35, 3.3], Radiance, 0.033823337),
        (Beckmann, 0.2, 0.5, [PI - 0.3, 0.2, PI - 0.35, 3.3], Importance, 0.033823337),
        (Beckmann, 0.2, 0.5, [PI - 0.2, 1.0, 0.9, 4.5], Radiance, 0.16623998),
        (Beckmann, 0.2, 0.5, [PI - 0.2, 1.0, 0.9, 4.5], Importance, 0.073884435),
        (Beckmann, 0.2, 0.5, [0.8, 0.3, PI - 0.2, 3.6], Radiance, 0.0009893737),
        (Beckmann, 0.2, 0.5, [0.8, 0.3, PI - 0.2, 3.6], Importance, 0.0022260905),
        (Ggx, 0.1, 0.1, [0.3, 0.2, 0.35, 3.3], Radiance, 0.29410768),
        (Ggx, 0.1, 0.1, [0.3, 0.2, 0.35, 3.3], Importance, 0.29410768),
        (Ggx, 0.1, 0.1, [1.0, 0.0, 0.9, 3.1], Radiance, 0.5601777),
        (Ggx, 0.1, 0.1, [1.0, 0.0, 0.9, 3.1], Importance, 0.5601777),
        (Ggx, 0.1, 0.1, [0.5, 1.0, PI - 0.3, 4.0], Radiance, 11.326935),
        (Ggx, 0.1, 0.1, [0.5, 1.0, PI - 0.3, 4.0], Importance, 25.4856),
        (Ggx, 0.1, 0.1, [1.2, 2.0, PI - 0.6, 5.3], Radiance, 0.8298102),
        (Ggx, 0.1, 0.1, [1.2, 2.0, PI - 0.6, 5.3], Importance, 1.8670729),
        (Ggx, 0.1, 0.1, [PI - 0.4, 0.5, 0.6, 3.0], Radiance, 0.09148914),
        (Ggx, 0.1, 0.1, [PI - 0.4, 0.5, 0.6, 3.0], Importance, 0.040661838),
        (Ggx, 0.1, 0.1, [PI - 0.3, 0.2, PI - 0.35, 3.3], Radiance, 0.30169713),
        (Ggx, 0.1, 0.1, [PI - 0.3, 0.2, PI - 0.35, 3.3], Importance, 0.30169713),
        (Ggx, 0.1, 0.1, [PI - 0.2, 1.0, 0.9, 4.5], Radiance, 0.0050498666),
        (Ggx, 0.1, 0.1, [PI - 0.2, 1.0, 0.9, 4.5], Importance, 0.0022443852),
        (Ggx, 0.1, 0.1, [0.8, 0.3, PI - 0.2, 3.6], Radiance, 0.015654072),
        (Ggx, 0.1, 0.1, [0.8, 0.3, PI - 0.2, 3.6], Importance, 0.03522165),
        (Ggx, 0.3, 0.3, [0.3, 0.2, 0.35, 3.3], Radiance, 0.036514387),
        (Ggx, 0.3, 0.3, [0.3, 0.2, 0.35, 3.3], Importance, 0.036514387),
        (Ggx, 0.3, 0.3, [1.0, 0.0, 0.9, 3.1], Radiance, 0.095684),
        (Ggx, 0.3, 0.3, [1.0, 0.0, 0.9, 3.1], Importance, 0.095684),
        (Ggx, 0.3, 0.3, [0.5, 1.0, PI - 0.3, 4.0], Radiance, 6.807161),
        (Ggx, 0.3, 0.3, [0.5, 1.0, PI - 0.3, 4.0], Importance, 15.316111),
        (Ggx, 0.3, 0.3, [1.2, 2.0, PI - 0.6, 5.3], Radiance, 0.866705),
        (Ggx, 0.3, 0.3, [1.2, 2.0, PI - 0.6, 5.3], Importance, 1.9500859),
        (Ggx, 0.3, 0.3, [PI - 0.4, 0.5, 0.6, 3.0], Radiance, 0.5800816),
        (Ggx, 0.3, 0.3, [PI - 0.4, 0.5, 0.6, 3.0], Importance, 0.257814),
        (Ggx, 0.3, 0.3, [PI - 0.3, 0.2, PI - 0.35, 3.3], Radiance, 0.037456647),
        (Ggx, 0.3, 0.3, [PI - 0.3, 0.2, PI - 0.35, 3.3], Importance, 0.037456647),
        (Ggx, 0.3, 0.3, [PI - 0.2, 1.0, 0.9, 4.5], Radiance, 0.030028692),
        (Ggx, 0.3, 0.3, [PI - 0.2, 1.0, 0.9, 4.5], Importance, 0.013346084),
        (Ggx, 0.3, 0.3, [0.8, 0.3, PI - 0.2, 3.6], Radiance, 0.087484546),
        (Ggx, 0.3, 0.3, [0.8, 0.3, PI - 0.2, 3.6], Importance, 0.19684024),
        (Ggx, 0.2, 0.5, [0.3, 0.2, 0.35, 3.3], Radiance, 0.032348458),
        (Ggx, 0.2, 0.5, [0.3, 0.2, 0.35, 3.3], Importance, 0.032348458),
        (Ggx, 0.2, 0.5, [1.0, 0.0, 0.9, 3.1], Radiance, 0.085124604),
        (Ggx, 0.2, 0.5, [1.0, 0.0, 0.9, 3.1], Importance, 0.085124604),
        (Ggx, 0.2, 0.5, [0.5, 1.0, PI - 0.3, 4.0], Radiance, 6.7755394),
        (Ggx, 0.2, 0.5, [0.5, 1.0, PI - 0.3, 4.0], Importance, 15.244961),
        (Ggx, 0.2, 0.5, [1.2, 2.0, PI - 0.6, 5.3], Radiance, 0.75583607),
        (Ggx, 0.2, 0.5, [1.2, 2.0, PI - 0.6, 5.3], Importance, 1.7006309),
        (Ggx, 0.2, 0.5, [PI - 0.4, 0.5, 0.6, 3.0], Radiance, 2.1222374),
        (Ggx, 0.2, 0.5, [PI - 0.4, 0.5, 0.6, 3.0], Importance, 0.9432166),
        (Ggx, 0.2, 0.5, [PI - 0.3, 0.2, PI - 0.35, 3.3], Radiance, 0.03318321),
        (Ggx, 0.2, 0.5, [PI - 0.3, 0.2, PI - 0.35, 3.3], Importance, 0.03318321),
        (Ggx, 0.2, 0.5, [PI - 0.2, 1.0, 0.9, 4.5], Radiance, 0.108813815),
        (Ggx, 0.2, 0.5, [PI - 0.2, 1.0, 0.9, 4.5], Importance, 0.048361696),
        (Ggx, 0.2, 0.5, [0.8, 0.3, PI - 0.2, 3.6], Radiance, 0.021708973),
        (Ggx, 0.2, 0.5, [0.8, 0.3, PI - 0.2, 3.6], Importance, 0.04884518),
    ];

    #[test]
    fn eval_matches_mitsuba() {
        let mut worst = 0.0f32;
        for &(dist, au, av, [ti, pi, to, po], mode, want) in MITSUBA_EVAL {
            let got = rd(dist, au, av).eval(sph(ti, pi), sph(to, po), mode);
            assert_eq!(got.x, got.z);
            // Values below 1e-10 (far in the tails) only need to be tiny.
            let rel = if want < 1e-10 {
                (got.x - want).abs() / 1e-10
            } else {
                rel_diff(got.x, want)
            };
            worst = worst.max(rel);
            assert!(
                rel < 1e-4,
                "{dist:?} {au} {av} {ti} {pi} {to} {po} {mode:?}: {} vs {want}",
                got.x
            );
        }
        eprintln!("roughdielectric eval vs Mitsuba: worst relative difference {worst:e}");
    }

    /// Reflection is symmetric; transmission is reciprocal in the adjoint
    /// sense, f_importance(wi, wo) = f_radiance(wo, wi), i.e. the radiance
    /// BSDF satisfies f(wi, wo) η_o² = f(wo, wi) η_i² (η_o, η_i: the indices
    /// on wo's and wi's sides).
    #[test]
    fn reciprocity() {
        let dirs = [
            (0.3, 0.2, 0.35, 3.3),
            (0.5, 1.0, PI - 0.3, 4.0),
            (1.2, 2.0, PI - 0.6, 5.3),
            (PI - 0.4, 0.5, 0.6, 3.0),
            (PI - 0.3, 0.2, PI - 0.35, 3.3),
            (0.8, 0.3, PI - 0.2, 3.6),
        ];
        for dist in [Beckmann, Ggx] {
            for (au, av) in [(0.1, 0.1), (0.3, 0.3), (0.2, 0.6)] {
                let b = rd(dist, au, av);
                for (ti, pi, to, po) in dirs {
                    let (wi, wo) = (sph(ti, pi), sph(to, po));
                    let f = |mode, a: Vec3, c: Vec3| b.eval(a, c, mode).x / c.z.abs();
                    let (x, y) = (f(Importance, wi, wo), f(Radiance, wo, wi));
                    assert!((x - y).abs() <= 1e-5 * x.max(1e-3), "{x} {y}");
                    let (ni, no) = (
                        if wi.z > 0.0 { 1.0 } else { 1.5 },
                        if wo.z > 0.0 { 1.0 } else { 1.5 },
                    );
                    let (x, y) = (f(Radiance, wi, wo) * no * no, f(Radiance, wo, wi) * ni * ni);
                    assert!((x - y).abs() <= 1e-5 * x.max(1e-3), "{x} {y}");
                }
            }
        }
    }

    /// Mitsuba 3.9.1's albedo of roughdielectric (int_ior 1.5, ext_ior 1,
    /// importance transport) from its own `sample()`, as the mean of
    /// `eval/pdf` at its sampled directions where its own weight is not zero
    /// (2^24 samples; GGX with `sample_visible`; Beckmann without, whose
    /// `pdf` then is the exact density of its sampler, while its weight
    /// ignores the Walter roughness scaling), from (llvm_ad_rgb). A midpoint
    /// quadrature of Mitsuba's `eval` over the sphere (8192 × 512 in θ, φ)
    /// agrees within 1e-4 but for two cases (3e-4 and 1.3e-5..1e-5 near
    /// normal incidence at alpha 0.1, where the lobe is narrow):
    /// ```python
    /// b = mi.load_dict({'type':'roughdielectric','distribution':dist,'alpha':a,'int_ior':1.5,
    ///                   'ext_ior':1.0,'sample_visible': dist == 'ggx'})
    /// ctx = mi.BSDFContext(mi.TransportMode.Importance)
    /// si = dr.zeros(mi.SurfaceInteraction3f, N); si.wi = mi.Vector3f(math.sin(ti), 0, math.cos(ti))
    /// si.n = mi.Vector3f(0,0,1); si.sh_frame = mi.Frame3f(mi.Vector3f(0,0,1))
    /// for r in range(8):  # N = 2^21 each, float64 mean with numpy
    ///     sampler = mi.load_dict({'type':'independent'}); sampler.seed(7+r, N)
    ///     bs, w = b.sample(ctx, si, sampler.next_1d(), sampler.next_2d())
    ///     e = b.eval(ctx, si, bs.wo); p = b.pdf(ctx, si, bs.wo)
    ///     w = dr.select((p > 0) & (w[0] > 0), e / p, 0.0)  # w = 0: sample lost on the wrong side
    /// ```
    /// Columns: distribution, alpha, θi (> π/2: from inside), albedo.
    const MITSUBA_ALBEDO: &[(MicrofacetDistribution, f32, f32, f64)] = &[
        (Beckmann, 0.1, 0.0, 0.9999999984299421),
        (Beckmann, 0.1, 0.8, 0.9999851747695825),
        (Beckmann, 0.1, 1.3, 0.9893270842558459),
        (Beckmann, 0.1, PI - 0.3, 0.9999903314490659),
        (Beckmann, 0.1, PI - 1.0, 0.99985818955098),
        (Beckmann, 0.5, 0.0, 0.997218761532307),
        (Beckmann, 0.5, 0.8, 0.9787639440387735),
        (Beckmann, 0.5, 1.3, 0.9517690040203344),
        (Beckmann, 0.5, PI - 0.3, 0.9369024548886017),
        (Beckmann, 0.5, PI - 1.0, 0.7860458714687577),
        (Ggx, 0.1, 0.0, 0.9988341762042822),
        (Ggx, 0.1, 0.8, 0.9966503505810915),
        (Ggx, 0.1, 1.3, 0.9689789574987557),
        (Ggx, 0.1, PI - 0.3, 0.9883936557998373),
        (Ggx, 0.1, PI - 1.0, 0.9663392995318262),
        (Ggx, 0.5, 0.0, 0.9681039271587615),
        (Ggx, 0.5, 0.8, 0.9273988039080375),
        (Ggx, 0.5, 1.3, 0.8005417098518317),
        (Ggx, 0.5, PI - 0.3, 0.7437331621247623),
        (Ggx, 0.5, PI - 1.0, 0.6498860129852365),
    ];

    #[test]
    fn white_furnace_matches_mitsuba() {
        for &(dist, a, ti, want) in MITSUBA_ALBEDO {
            // Reflected + transmitted, in importance transport (which conserves flux).
            let b = rd(dist, a, a);
            let got = albedo(1024, |u1, u2| b.sample(sph(ti, 0.0), u1, u2, Importance))[0];
            eprintln!("{dist:?} alpha {a} θi {ti}: albedo {got:.5}, Mitsuba {want:.5}");
            assert!(
                (got - want).abs() < 1e-3,
                "{dist:?} {a} {ti}: {got} vs Mitsuba {want}"
            );
        }
    }

    #[test]
    fn sampling_matches_pdf_chi_square() {
        let mut cases = Vec::new();
        for d in [Beckmann, Ggx] {
            for (au, av, ti) in [
                (0.2, 0.2, 0.0),
                (0.3, 0.3, 1.0),
                (0.5, 0.5, 0.6),
                (0.2, 0.6, 0.8),
                (0.3, 0.3, PI - 0.5),
                (0.5, 0.5, PI - 1.0),
            ] {
                cases.push((d, au, av, ti));
            }
        }
        // Šidák-corrected 1 % significance over all cases.
        let level = 1.0 - 0.99f64.powf(1.0 / cases.len() as f64);
        for (k, &(d, au, av, ti)) in cases.iter().enumerate() {
            let b = rd(d, au, av);
            let wi = sph(ti, 0.4);
            let p = chi2_p(
                |rng| b.sample(wi, rng.f32(), rng.f32x2(), Radiance).map(|s| s.wo),
                |wo| b.pdf(wi, wo),
                true,
                k as u64,
            );
            eprintln!("roughdielectric chi-square {d:?} alpha ({au}, {av}) θi {ti}: p = {p:.4}");
            assert!(p > level, "{d:?} ({au}, {av}) θi {ti}: p = {p}");
        }
        assert!(
            rd(Ggx, 0.3, 0.3)
                .sample(vec3(1.0, 0.0, 0.0), 0.5, (0.5, 0.5), Radiance)
                .is_none()
        );
    }
}
