//! The microfacet model shared by the rough BSDFs ([`Microfacet`]: Beckmann
//! or GGX `D`, Smith's `G1` and `G`, sampling of the microfacet normal and
//! its density), and Mitsuba 3's `roughconductor` on top of it: a
//! microfacet BSDF (Walter et al. 2007) with anisotropic roughness and the
//! conductor Fresnel term of [`super::bsdf`]. Reimplemented from the
//! formulas (Mitsuba's `microfacet.h` conventions: the rational
//! approximation of Beckmann's G1, roughness `alpha_u` along the local x
//! axis and `alpha_v` along y).
//!
//! Everything here works in the local shading frame (z = the normal);
//! directions point away from the surface. [`RoughConductor::eval`]
//! returns the BSDF times the outgoing cosine, as Mitsuba's `eval`:
//! `f(wi, wo) cos θ_o = F(wi·h) D(h) G(wi, wo, h) / (4 cos θ_i)`.
//!
//! Sampling ([`Microfacet::sample_m`]): GGX samples the distribution of
//! visible normals (Heitz 2018, "Sampling the GGX Distribution of Visible
//! Normals"), as Mitsuba's default `sample_visible`; Beckmann samples
//! `D(h) cos θ_h` (Walter et al. 2007), which has the same BSDF but a
//! different (valid) pdf than Mitsuba's visible-normal Beckmann sampler.

use crate::math::{Vec3, vec3};
use crate::scene::{MicrofacetDistribution, Rgb};
use std::f32::consts::PI;

use super::bsdf::{BsdfSample, fresnel_conductor};
use super::sampling::sin_cos_turn;

/// A microfacet normal distribution with its roughness (`alpha_u` along the
/// local x axis, `alpha_v` along y).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Microfacet {
    pub distribution: MicrofacetDistribution,
    pub alpha_u: f32,
    pub alpha_v: f32,
}

impl Microfacet {
    /// The microfacet distribution D(m) (per unit solid angle of m,
    /// normalised so that ∫ D(m) cos θ_m dω_m = 1); zero below the surface.
    pub fn d(&self, m: Vec3) -> f32 {
        let (au, av) = (self.alpha_u, self.alpha_v);
        let cos2 = m.z * m.z;
        let e = (m.x / au) * (m.x / au) + (m.y / av) * (m.y / av);
        let r = match self.distribution {
            MicrofacetDistribution::Beckmann => (-e / cos2).exp() / (PI * au * av * cos2 * cos2),
            MicrofacetDistribution::Ggx => {
                let t = e + cos2;
                1.0 / (PI * au * av * t * t)
            }
        };
        if r * m.z > 1e-20 && r.is_finite() {
            r
        } else {
            0.0
        }
    }

    /// Smith's masking term G1(v, m), zero when v sees the back of m or
    /// of the surface (`v·m` and `v.z` of different signs). Beckmann uses
    /// the usual rational approximation (Walter et al. 2007, Eq. 27), as
    /// Mitsuba does.
    pub fn g1(&self, v: Vec3, m: Vec3) -> f32 {
        if v.dot(m) * v.z <= 0.0 {
            return 0.0;
        }
        let xy = (self.alpha_u * v.x) * (self.alpha_u * v.x)
            + (self.alpha_v * v.y) * (self.alpha_v * v.y);
        if xy == 0.0 {
            return 1.0;
        }
        let tan2 = xy / (v.z * v.z);
        match self.distribution {
            MicrofacetDistribution::Beckmann => {
                let a = 1.0 / tan2.sqrt();
                if a >= 1.6 {
                    1.0
                } else {
                    (3.535 * a + 2.181 * a * a) / (1.0 + 2.276 * a + 2.577 * a * a)
                }
            }
            MicrofacetDistribution::Ggx => 2.0 / (1.0 + (1.0 + tan2).sqrt()),
        }
    }

    /// Smith's separable shadowing-masking G1(wi, m) G1(wo, m).
    pub fn g(&self, wi: Vec3, wo: Vec3, m: Vec3) -> f32 {
        self.g1(wi, m) * self.g1(wo, m)
    }

    /// Samples a microfacet normal (m.z > 0) for `wi` in the upper
    /// hemisphere: visible normals for GGX, `D cos θ_m` for Beckmann.
    pub fn sample_m(&self, wi: Vec3, u: (f32, f32)) -> Vec3 {
        match self.distribution {
            MicrofacetDistribution::Ggx => self.sample_ggx_visible(wi, u),
            MicrofacetDistribution::Beckmann => self.sample_beckmann(u),
        }
    }

    /// The solid-angle density of [`Microfacet::sample_m`] at `m`, for `wi`
    /// in the upper hemisphere: `D_wi(m) = G1(wi, m) |wi·m| D(m) / cos θ_i`
    /// (GGX) or `D(m) cos θ_m` (Beckmann).
    pub fn pdf_m(&self, wi: Vec3, m: Vec3) -> f32 {
        let d = self.d(m);
        match self.distribution {
            MicrofacetDistribution::Ggx => d * self.g1(wi, m) * wi.dot(m).abs() / wi.z,
            MicrofacetDistribution::Beckmann => d * m.z,
        }
    }

    /// Heitz (2018): stretch `wi` to the unit-roughness configuration,
    /// sample the projected hemisphere seen from it, unstretch.
    fn sample_ggx_visible(&self, wi: Vec3, u: (f32, f32)) -> Vec3 {
        let v = vec3(self.alpha_u * wi.x, self.alpha_v * wi.y, wi.z).normalize();
        let len2 = v.x * v.x + v.y * v.y;
        let t1 = if len2 > 0.0 {
            vec3(-v.y, v.x, 0.0) * (1.0 / len2.sqrt())
        } else {
            vec3(1.0, 0.0, 0.0)
        };
        let t2 = v.cross(t1);
        let r = u.0.sqrt();
        let (s, c) = sin_cos_turn(u.1);
        let p1 = r * c;
        let mut p2 = r * s;
        let blend = 0.5 * (1.0 + v.z);
        p2 = (1.0 - blend) * (1.0 - p1 * p1).max(0.0).sqrt() + blend * p2;
        let p3 = (1.0 - p1 * p1 - p2 * p2).max(0.0).sqrt();
        let n = t1 * p1 + t2 * p2 + v * p3;
        vec3(self.alpha_u * n.x, self.alpha_v * n.y, n.z.max(1e-7)).normalize()
    }

    /// Beckmann normals with density `D(m) cos θ_m`.
    fn sample_beckmann(&self, u: (f32, f32)) -> Vec3 {
        let (au, av) = (self.alpha_u, self.alpha_v);
        let (s, c) = sin_cos_turn(u.1);
        // tan φ = (α_v/α_u) tan(2π u₁), in the quadrant of 2π u₁.
        let phi = (av * s).atan2(au * c);
        let (sp, cp) = phi.sin_cos();
        let alpha2 = 1.0 / (cp * cp / (au * au) + sp * sp / (av * av));
        let tan2 = -alpha2 * (1.0 - u.0).ln();
        let cos = 1.0 / (1.0 + tan2).sqrt();
        let sin = (1.0 - cos * cos).max(0.0).sqrt();
        vec3(sin * cp, sin * sp, cos)
    }
}

#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RoughConductor {
    pub distribution: MicrofacetDistribution,
    pub alpha_u: f32,
    pub alpha_v: f32,
    pub specular_reflectance: Rgb,
    /// Complex IOR per channel; `None` = Mitsuba's `material="none"` (F = 1).
    pub eta_k: Option<(Rgb, Rgb)>,
}

impl RoughConductor {
    pub fn microfacet(&self) -> Microfacet {
        Microfacet {
            distribution: self.distribution,
            alpha_u: self.alpha_u,
            alpha_v: self.alpha_v,
        }
    }

    fn fresnel(&self, cos: f32) -> Rgb {
        let f = match self.eta_k {
            Some((eta, k)) => fresnel_conductor(cos.clamp(1e-6, 1.0), eta, k),
            None => Vec3::ONE,
        };
        self.specular_reflectance.mul_elem(f)
    }

    /// `f(wi, wo) cos θ_o` (Mitsuba's `eval`); zero unless both directions
    /// are above the surface.
    pub fn eval(&self, wi: Vec3, wo: Vec3) -> Rgb {
        if wi.z <= 0.0 || wo.z <= 0.0 {
            return Vec3::ZERO;
        }
        let h = (wi + wo).normalize();
        let mf = self.microfacet();
        let d = mf.d(h);
        if d == 0.0 {
            return Vec3::ZERO;
        }
        self.fresnel(wi.dot(h)) * (d * mf.g(wi, wo, h) / (4.0 * wi.z))
    }

    /// The BSDF value itself, `f(wi, wo)` (symmetric in its arguments).
    pub fn f(&self, wi: Vec3, wo: Vec3) -> Rgb {
        if wo.z <= 0.0 {
            return Vec3::ZERO;
        }
        self.eval(wi, wo) / wo.z
    }

    /// The solid-angle density of [`RoughConductor::sample`] at `wo`:
    /// the density of the half vector times `dω_h/dω_o = 1/(4 wo·h)`.
    pub fn pdf(&self, wi: Vec3, wo: Vec3) -> f32 {
        if wi.z <= 0.0 || wo.z <= 0.0 {
            return 0.0;
        }
        let h = (wi + wo).normalize();
        let woh = wo.dot(h);
        if woh <= 0.0 {
            return 0.0;
        }
        self.microfacet().pdf_m(wi, h) / (4.0 * woh)
    }

    /// Samples a microfacet normal and reflects `wi` about it; `None` if the
    /// reflection points below the surface (the sample is lost, as in Mitsuba).
    pub fn sample(&self, wi: Vec3, u: (f32, f32)) -> Option<BsdfSample> {
        if wi.z <= 0.0 {
            return None;
        }
        let m = self.microfacet().sample_m(wi, u);
        let wo = m * (2.0 * wi.dot(m)) - wi;
        if wo.z <= 0.0 || wi.dot(m) <= 0.0 {
            return None;
        }
        let pdf = self.pdf(wi, wo);
        if !(pdf > 0.0 && pdf.is_finite()) {
            return None;
        }
        let weight = self.eval(wi, wo) / pdf;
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
    use crate::render::bsdf_tests::{albedo, chi2_p, sph};
    use MicrofacetDistribution::{Beckmann, Ggx};

    fn rc(
        distribution: MicrofacetDistribution,
        au: f32,
        av: f32,
        eta_k: Option<(Rgb, Rgb)>,
    ) -> RoughConductor {
        RoughConductor {
            distribution,
            alpha_u: au,
            alpha_v: av,
            specular_reflectance: Vec3::ONE,
            eta_k,
        }
    }

    /// Mitsuba's `Au` (the rgb variant's eta/k, see scene::mitsuba::bsdf).
    fn au() -> Option<(Rgb, Rgb)> {
        Some((
            vec3(0.143_035_98, 0.375_307_08, 1.442_045_3),
            vec3(3.982_997, 2.385_556_5, 1.603_359_2),
        ))
    }

    /// distribution, alpha_u, alpha_v, [θi, φi, θo, φo], eval RGB.
    type EvalRow = (MicrofacetDistribution, f32, f32, [f32; 4], [f32; 3]);

    /// Mitsuba 3.9.1's `eval` (f · cos θ_o) of roughconductor with
    /// material "Au", from (scalar_rgb):
    /// ```python
    /// def sph(t,p): return mi.Vector3f(math.sin(t)*math.cos(p), math.sin(t)*math.sin(p), math.cos(t))
    /// b = mi.load_dict({'type':'roughconductor','distribution':dist,'alpha_u':au,'alpha_v':av,'material':'Au'})
    /// si = mi.SurfaceInteraction3f(); si.wi = sph(ti,pi); si.n = mi.Vector3f(0,0,1)
    /// si.sh_frame = mi.Frame3f(mi.Vector3f(0,0,1))
    /// b.eval(mi.BSDFContext(), si, sph(to,po))
    /// ```
    /// Columns: distribution, alpha_u, alpha_v, θi, φi, θo, φo, eval RGB.
    #[rustfmt::skip]
    const MITSUBA_EVAL: &[EvalRow] = &[
        (Beckmann, 0.1, 0.1, [0.3, 0.2, 0.35, 3.3], [7.5371876, 6.252998, 2.5295255]),
        (Beckmann, 0.1, 0.1, [1.0, 0.0, 0.9, 3.1], [10.222232, 8.504644, 3.7432017]),
        (Beckmann, 0.1, 0.1, [0.5, 1.0, 0.2, 4.0], [0.8848034, 0.7340408, 0.29703963]),
        (Beckmann, 0.1, 0.1, [1.2, 2.0, 1.1, 5.3], [0.77173597, 0.6513287, 0.32109666]),
        (Beckmann, 0.3, 0.3, [0.3, 0.2, 0.35, 3.3], [0.8891789, 0.7376802, 0.29841378]),
        (Beckmann, 0.3, 0.3, [1.0, 0.0, 0.9, 3.1], [1.5295919, 1.2725828, 0.56010973]),
        (Beckmann, 0.3, 0.3, [0.5, 1.0, 0.2, 4.0], [0.7865319, 0.6525139, 0.26404867]),
        (Beckmann, 0.3, 0.3, [1.2, 2.0, 1.1, 5.3], [1.7145901, 1.4470775, 0.7133905]),
        (Beckmann, 0.2, 0.5, [0.3, 0.2, 0.35, 3.3], [0.7929027, 0.6578076, 0.2661029]),
        (Beckmann, 0.2, 0.5, [1.0, 0.0, 0.9, 3.1], [1.3359374, 1.1114669, 0.4891968]),
        (Beckmann, 0.2, 0.5, [0.5, 1.0, 0.2, 4.0], [0.7552798, 0.62658685, 0.25355694]),
        (Beckmann, 0.2, 0.5, [1.2, 2.0, 1.1, 5.3], [1.3038423, 1.1004151, 0.5424904]),
        (Ggx, 0.1, 0.1, [0.3, 0.2, 0.35, 3.3], [7.072527, 5.8675065, 2.3735826]),
        (Ggx, 0.1, 0.1, [1.0, 0.0, 0.9, 3.1], [7.939195, 6.605214, 2.907194]),
        (Ggx, 0.1, 0.1, [0.5, 1.0, 0.2, 4.0], [0.82249856, 0.6823521, 0.2761231]),
        (Ggx, 0.1, 0.1, [1.2, 2.0, 1.1, 5.3], [1.1481477, 0.96901214, 0.47771052]),
        (Ggx, 0.3, 0.3, [0.3, 0.2, 0.35, 3.3], [0.87807643, 0.7284694, 0.29468775]),
        (Ggx, 0.3, 0.3, [1.0, 0.0, 0.9, 3.1], [1.3560945, 1.1282371, 0.49657798]),
        (Ggx, 0.3, 0.3, [0.5, 1.0, 0.2, 4.0], [0.63770497, 0.52904576, 0.21408558]),
        (Ggx, 0.3, 0.3, [1.2, 2.0, 1.1, 5.3], [1.0837508, 0.9146626, 0.45091686]),
        (Ggx, 0.2, 0.5, [0.3, 0.2, 0.35, 3.3], [0.7778966, 0.6453582, 0.26106676]),
        (Ggx, 0.2, 0.5, [1.0, 0.0, 0.9, 3.1], [1.20644, 1.0037283, 0.44177714]),
        (Ggx, 0.2, 0.5, [0.5, 1.0, 0.2, 4.0], [0.6328802, 0.5250431, 0.21246584]),
        (Ggx, 0.2, 0.5, [1.2, 2.0, 1.1, 5.3], [0.6879211, 0.5805907, 0.28622374]),
    ];

    #[test]
    fn eval_matches_mitsuba() {
        let mut worst = 0.0f32;
        for &(dist, a_u, a_v, [ti, pi, to, po], want) in MITSUBA_EVAL {
            let b = rc(dist, a_u, a_v, au());
            let got = b.eval(sph(ti, pi), sph(to, po));
            for c in 0..3 {
                let rel = (got[c] - want[c]).abs() / want[c];
                worst = worst.max(rel);
                assert!(
                    rel < 1e-4,
                    "{dist:?} {a_u} {a_v} {ti} {pi} {to} {po}: {got:?} vs {want:?}"
                );
            }
        }
        eprintln!("eval vs Mitsuba: worst relative difference {worst:e}");
    }

    #[test]
    fn reciprocity() {
        for dist in [Beckmann, Ggx] {
            for (a_u, a_v) in [(0.1, 0.1), (0.3, 0.3), (0.2, 0.6)] {
                let b = rc(dist, a_u, a_v, au());
                for (ti, pi, to, po) in [
                    (0.3, 0.2, 0.35, 3.3),
                    (1.2, 2.0, 1.1, 5.3),
                    (0.5, 1.0, 0.2, 4.0),
                    (1.4, 0.1, 0.2, 2.9),
                ] {
                    let (wi, wo) = (sph(ti, pi), sph(to, po));
                    let (a, c) = (b.f(wi, wo), b.f(wo, wi));
                    assert!(
                        (a - c).max_elem().abs() <= 1e-5 * a.max_elem().max(1e-3),
                        "{a:?} {c:?}"
                    );
                    assert!(a.min(c).x >= 0.0);
                }
                assert_eq!(b.eval(sph(0.3, 0.0), vec3(0.0, 0.6, -0.8)), Vec3::ZERO);
            }
        }
    }

    /// Mitsuba 3.9.1's single-scattering albedo of roughconductor with
    /// material "none": the mean sample weight of 2^24 samples (standard
    /// error at most 2.3e-4) from (llvm_ad_rgb). Beckmann with
    /// `sample_visible` false: Mitsuba's visible-normal Beckmann sampler
    /// draws the exact visible-normal distribution but weights by the
    /// rational approximation of G1, so its mean weight differs from
    /// ∫ eval by up to 0.3 % at grazing incidence; D·cos sampling is exact.
    /// ```python
    /// b = mi.load_dict({'type':'roughconductor','distribution':dist,'alpha':a,'material':'none',
    ///                   'sample_visible': dist == 'ggx'})
    /// si = dr.zeros(mi.SurfaceInteraction3f, N); si.wi = mi.Vector3f(math.sin(ti), 0, math.cos(ti))
    /// si.n = mi.Vector3f(0,0,1); si.sh_frame = mi.Frame3f(mi.Vector3f(0,0,1))
    /// for r in range(16):  # N = 2^20 each, float64 mean with numpy
    ///     sampler = mi.load_dict({'type':'independent'}); sampler.seed(7+r, N)
    ///     bs, w = b.sample(mi.BSDFContext(), si, sampler.next_1d(), sampler.next_2d())
    /// ```
    /// Columns: distribution, alpha, θi, albedo.
    const MITSUBA_ALBEDO: &[(MicrofacetDistribution, f32, f32, f64)] = &[
        (Beckmann, 0.1, 0.0, 1.0),
        (Beckmann, 0.1, 0.8, 1.000_011_2),
        (Beckmann, 0.1, 1.3, 0.978_100_34),
        (Beckmann, 0.5, 0.0, 0.943_311_20),
        (Beckmann, 0.5, 0.8, 0.874_195_55),
        (Beckmann, 0.5, 1.3, 0.896_094_34),
        (Ggx, 0.1, 0.0, 0.988_289_28),
        (Ggx, 0.1, 0.8, 0.981_260_04),
        (Ggx, 0.1, 1.3, 0.926_004_99),
        (Ggx, 0.5, 0.0, 0.687_733_18),
        (Ggx, 0.5, 0.8, 0.678_365_01),
        (Ggx, 0.5, 1.3, 0.721_252_67),
    ];

    #[test]
    fn white_furnace_matches_mitsuba() {
        for &(dist, a, ti, want) in MITSUBA_ALBEDO {
            let b = rc(dist, a, a, None);
            let got = albedo(2048, |_, u2| b.sample(sph(ti, 0.0), u2))[0];
            eprintln!("{dist:?} alpha {a} θi {ti}: albedo {got:.5}, Mitsuba {want:.5}");
            assert!(got <= 1.0 + 1e-4, "{got}");
            assert!(
                (got - want).abs() < 1e-3,
                "{dist:?} {a} {ti}: {got} vs Mitsuba {want}"
            );
        }
    }

    #[test]
    fn sampling_matches_pdf_chi_square() {
        let cases: Vec<(MicrofacetDistribution, f32, f32, f32)> = [Beckmann, Ggx]
            .into_iter()
            .flat_map(|d| {
                [
                    (0.2, 0.2, 0.0),
                    (0.2, 0.2, 1.0),
                    (0.5, 0.5, 0.6),
                    (0.8, 0.8, 1.3),
                    (0.2, 0.6, 0.8),
                ]
                .map(|(u, v, t)| (d, u, v, t))
            })
            .collect();
        // Šidák-corrected 1 % significance over all cases.
        let level = 1.0 - 0.99f64.powf(1.0 / cases.len() as f64);
        for (d, a_u, a_v, ti) in cases {
            let b = rc(d, a_u, a_v, None);
            let wi = sph(ti, 0.4);
            let seed = (wi.x * 1e4) as u64 + (b.alpha_u * 1e3) as u64;
            let p = chi2_p(
                |rng| b.sample(wi, rng.f32x2()).map(|s| s.wo),
                |wo| b.pdf(wi, wo),
                false,
                seed,
            );
            eprintln!("chi-square {d:?} alpha ({a_u}, {a_v}) θi {ti}: p = {p:.4}");
            assert!(p > level, "{d:?} ({a_u}, {a_v}) θi {ti}: p = {p}");
        }
    }
}
