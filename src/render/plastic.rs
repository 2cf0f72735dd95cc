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
//! * `roughplastic` ([`super::rough_plastic`]): the rough coat's reflection
//!   `F D G / (4 cos θ_i)`, and `t(w)` / `r_int` precomputed as Mitsuba does.
//!
//! Transport mode does not matter (reflection only).

use crate::math::{Vec3, vec3};
use crate::scene::Rgb;
use std::f32::consts::FRAC_1_PI;

use super::bsdf::{BsdfSample, Transport, fresnel_dielectric, fresnel_diffuse_reflectance};
use super::sampling::cosine_hemisphere;

/// Mitsuba's `specular_sampling_weight`: the mean specular over the
/// mean specular plus mean diffuse reflectance (channel means).
pub(super) fn specular_sampling_weight(diffuse: Rgb, specular: Rgb) -> f32 {
    let mean = |c: Rgb| (c.x + c.y + c.z) / 3.0;
    let s = mean(specular);
    s / (mean(diffuse) + s)
}

/// Probability of the coat's lobe from its reflectance `r` at wi.
pub(super) fn coat_probability(r: f32, w: f32) -> f32 {
    let ps = r * w;
    let pd = (1.0 - r) * (1.0 - w);
    if ps + pd > 0.0 { ps / (ps + pd) } else { 0.0 }
}

/// The diffuse base seen through the coat: `ρ / (1 − r_int)` (or `ρ r_int`).
pub(super) fn base(diffuse: Rgb, r_int: f32, nonlinear: bool) -> Rgb {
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
        if pdf <= 0.0 || pdf.is_nan() {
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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::render::bsdf_tests::{albedo, chi2_p, rel_diff, sph};
    use crate::render::rough_plastic::RoughPlastic;
    use crate::scene::MicrofacetDistribution;
    use MicrofacetDistribution::{Beckmann, Ggx};
    use Transport::Radiance;

    /// Mitsuba's default ext_ior, "air".
    const AIR: f32 = 1.000_277;

    fn plastic(ior: f32, nonlinear: bool) -> Plastic {
        Plastic {
            diffuse_reflectance: vec3(0.6, 0.2, 0.1),
            specular_reflectance: Vec3::ONE,
            eta: ior / AIR,
            nonlinear,
        }
    }

    fn rough(d: MicrofacetDistribution, alpha: f32, nonlinear: bool) -> RoughPlastic {
        RoughPlastic::new(
            d,
            alpha,
            vec3(0.6, 0.2, 0.1),
            Vec3::ONE,
            1.49 / AIR,
            nonlinear,
        )
    }

    /// Mitsuba 3.9.1's `eval` of plastic (diffuse_reflectance 0.6, 0.2,
    /// 0.1; ext_ior air), from (scalar_rgb):
    /// ```python
    /// def sph(t,p): return mi.Vector3f(math.sin(t)*math.cos(p), math.sin(t)*math.sin(p), math.cos(t))
    /// b = mi.load_dict({'type':'plastic','diffuse_reflectance':{'type':'rgb','value':[0.6,0.2,0.1]},
    ///                   'int_ior':ior,'nonlinear':nl})
    /// si = mi.SurfaceInteraction3f(); si.wi = sph(ti,pi); si.n = mi.Vector3f(0,0,1)
    /// si.sh_frame = mi.Frame3f(mi.Vector3f(0,0,1))
    /// b.eval(mi.BSDFContext(), si, sph(to,po))
    /// ```
    /// Columns: nonlinear, int_ior, [θi, φi, θo, φo], eval RGB.
    #[rustfmt::skip]
    const MITSUBA_PLASTIC_EVAL: &[(bool, f32, [f32; 4], [f32; 3])] = &[
        (false, 1.49, [0.3, 0.2, 0.35, 3.3], [0.18238574, 0.060795248, 0.030397624]),
        (false, 1.49, [1.0, 0.0, 0.9, 3.1], [0.113581665, 0.037860554, 0.018930277]),
        (false, 1.49, [0.5, 1.0, 0.2, 4.0], [0.19011936, 0.06337312, 0.03168656]),
        (false, 1.49, [1.2, 2.0, 1.1, 5.3], [0.07221112, 0.024070371, 0.0120351855]),
        (false, 1.49, [1.45, 0.3, 0.1, 2.0], [0.098386705, 0.032795567, 0.016397784]),
        (false, 1.9, [0.3, 0.2, 0.35, 3.3], [0.17167427, 0.05722475, 0.028612375]),
        (false, 1.9, [1.0, 0.0, 0.9, 3.1], [0.105804816, 0.03526827, 0.017634135]),
        (false, 1.9, [0.5, 1.0, 0.2, 4.0], [0.17890362, 0.059634537, 0.029817268]),
        (false, 1.9, [1.2, 2.0, 1.1, 5.3], [0.066803195, 0.022267729, 0.0111338645]),
        (false, 1.9, [1.45, 0.3, 0.1, 2.0], [0.09313696, 0.03104565, 0.015522825]),
        (true, 1.49, [0.3, 0.2, 0.35, 3.3], [0.1156719, 0.028230883, 0.013229651]),
        (true, 1.49, [1.0, 0.0, 0.9, 3.1], [0.072035275, 0.017580928, 0.008238833]),
        (true, 1.49, [0.5, 1.0, 0.2, 4.0], [0.12057669, 0.029427944, 0.013790621]),
        (true, 1.49, [1.2, 2.0, 1.1, 5.3], [0.045797423, 0.011177318, 0.0052379523]),
        (true, 1.49, [1.45, 0.3, 0.1, 2.0], [0.062398393, 0.01522895, 0.007136642]),
        (true, 1.9, [0.3, 0.2, 0.35, 3.3], [0.074910186, 0.015969092, 0.0073244814]),
        (true, 1.9, [1.0, 0.0, 0.9, 3.1], [0.04616801, 0.009841935, 0.004514162]),
        (true, 1.9, [0.5, 1.0, 0.2, 4.0], [0.078064725, 0.016641565, 0.007632922]),
        (true, 1.9, [1.2, 2.0, 1.1, 5.3], [0.029149622, 0.0062140143, 0.0028501577]),
        (true, 1.9, [1.45, 0.3, 0.1, 2.0], [0.040640377, 0.008663573, 0.0039736875]),
    ];

    /// distribution, alpha, nonlinear, [θi, φi, θo, φo], eval RGB.
    type RoughEvalRow = (MicrofacetDistribution, f32, bool, [f32; 4], [f32; 3]);

    /// Mitsuba 3.9.1's `eval` of roughplastic (the same colours, int_ior
    /// polypropylene, ext_ior air), as above with
    /// `{'type':'roughplastic','distribution':dist,'alpha':a,'diffuse_reflectance':...,'nonlinear':nl}`.
    /// Columns: distribution, alpha, nonlinear, [θi, φi, θo, φo], eval RGB.
    #[rustfmt::skip]
    const MITSUBA_ROUGH_EVAL: &[RoughEvalRow] = &[
        (Beckmann, 0.1, false, [0.3, 0.2, 0.35, 3.3], [0.4786301, 0.3615816, 0.33231947]),
        (Beckmann, 0.1, false, [1.0, 0.0, 0.9, 3.1], [0.8132734, 0.74058455, 0.72241235]),
        (Beckmann, 0.1, false, [0.5, 1.0, 0.2, 4.0], [0.21863973, 0.0966396, 0.06613957]),
        (Beckmann, 0.1, false, [1.2, 2.0, 1.1, 5.3], [0.16781704, 0.12161455, 0.110063925]),
        (Beckmann, 0.1, false, [1.45, 0.3, 0.1, 2.0], [0.10815742, 0.036052473, 0.018026236]),
        (Beckmann, 0.1, true, [0.3, 0.2, 0.35, 3.3], [0.4170339, 0.33118242, 0.31626248]),
        (Beckmann, 0.1, true, [1.0, 0.0, 0.9, 3.1], [0.77502126, 0.7217062, 0.7124407]),
        (Beckmann, 0.1, true, [0.5, 1.0, 0.2, 4.0], [0.15443778, 0.064954415, 0.049403317]),
        (Beckmann, 0.1, true, [1.2, 2.0, 1.1, 5.3], [0.14350322, 0.109615095, 0.10372576]),
        (Beckmann, 0.1, true, [1.45, 0.3, 0.1, 2.0], [0.07021255, 0.01732578, 0.008134713]),
        (Beckmann, 0.3, false, [0.3, 0.2, 0.35, 3.3], [0.19216225, 0.08788898, 0.061820667]),
        (Beckmann, 0.3, false, [1.0, 0.0, 0.9, 3.1], [0.20093326, 0.13722986, 0.12130401]),
        (Beckmann, 0.3, false, [0.5, 1.0, 0.2, 4.0], [0.19458948, 0.08598396, 0.058832586]),
        (Beckmann, 0.3, false, [1.2, 2.0, 1.1, 5.3], [0.28122497, 0.23965508, 0.2292626]),
        (Beckmann, 0.3, false, [1.45, 0.3, 0.1, 2.0], [0.12866099, 0.042980753, 0.021560697]),
        (Beckmann, 0.3, true, [0.3, 0.2, 0.35, 3.3], [0.14442141, 0.063504584, 0.04886204]),
        (Beckmann, 0.3, true, [1.0, 0.0, 0.9, 3.1], [0.17176709, 0.12233277, 0.113387235]),
        (Beckmann, 0.3, true, [0.5, 1.0, 0.2, 4.0], [0.14486516, 0.060586464, 0.045335565]),
        (Beckmann, 0.3, true, [1.2, 2.0, 1.1, 5.3], [0.26219246, 0.22993392, 0.22409648]),
        (Beckmann, 0.3, true, [1.45, 0.3, 0.1, 2.0], [0.08943285, 0.022944354, 0.01091273]),
        (Ggx, 0.1, false, [0.3, 0.2, 0.35, 3.3], [0.4484191, 0.3390558, 0.311715]),
        (Ggx, 0.1, false, [1.0, 0.0, 0.9, 3.1], [0.6483153, 0.5807417, 0.5638483]),
        (Ggx, 0.1, false, [0.5, 1.0, 0.2, 4.0], [0.20406082, 0.09010689, 0.06161841]),
        (Ggx, 0.1, false, [1.2, 2.0, 1.1, 5.3], [0.21159016, 0.16823864, 0.15740076]),
        (Ggx, 0.1, false, [1.45, 0.3, 0.1, 2.0], [0.115759514, 0.039478682, 0.020408476]),
        (Ggx, 0.1, true, [0.3, 0.2, 0.35, 3.3], [0.3952054, 0.3122692, 0.2975169]),
        (Ggx, 0.1, true, [1.0, 0.0, 0.9, 3.1], [0.61543554, 0.56419075, 0.5550756]),
        (Ggx, 0.1, true, [0.5, 1.0, 0.2, 4.0], [0.14861344, 0.062195875, 0.046824347]),
        (Ggx, 0.1, true, [1.2, 2.0, 1.1, 5.3], [0.1904963, 0.15762044, 0.15177265]),
        (Ggx, 0.1, true, [1.45, 0.3, 0.1, 2.0], [0.078642994, 0.02079503, 0.010505322]),
        (Ggx, 0.3, false, [0.3, 0.2, 0.35, 3.3], [0.15928817, 0.07663335, 0.055969648]),
        (Ggx, 0.3, false, [1.0, 0.0, 0.9, 3.1], [0.16781023, 0.11822035, 0.10582288]),
        (Ggx, 0.3, false, [0.5, 1.0, 0.2, 4.0], [0.15463625, 0.06866976, 0.047178138]),
        (Ggx, 0.3, false, [1.2, 2.0, 1.1, 5.3], [0.1870885, 0.15459117, 0.14646684]),
        (Ggx, 0.3, false, [1.45, 0.3, 0.1, 2.0], [0.106840596, 0.039757986, 0.022987334]),
        (Ggx, 0.3, true, [0.3, 0.2, 0.35, 3.3], [0.13242926, 0.061915755, 0.04804382]),
        (Ggx, 0.3, true, [1.0, 0.0, 0.9, 3.1], [0.15169586, 0.10939033, 0.10106768]),
        (Ggx, 0.3, true, [0.5, 1.0, 0.2, 4.0], [0.1267012, 0.053362485, 0.038934752]),
        (Ggx, 0.3, true, [1.2, 2.0, 1.1, 5.3], [0.17652841, 0.14880466, 0.14335065]),
        (Ggx, 0.3, true, [1.45, 0.3, 0.1, 2.0], [0.08504192, 0.027813194, 0.016554737]),
    ];

    #[test]
    fn plastic_eval_matches_mitsuba() {
        let mut worst = 0.0f32;
        for &(nl, ior, [ti, pi, to, po], want) in MITSUBA_PLASTIC_EVAL {
            let got = plastic(ior, nl).eval(sph(ti, pi), sph(to, po), Radiance);
            for c in 0..3 {
                let rel = rel_diff(got[c], want[c]);
                worst = worst.max(rel);
                assert!(
                    rel < 1e-4,
                    "{nl} {ior} {ti} {pi} {to} {po}: {got:?} vs {want:?}"
                );
            }
        }
        eprintln!("plastic eval vs Mitsuba: worst relative difference {worst:e}");
    }

    /// The diffuse part depends on the integrated coat tables, which Mitsuba
    /// computes by its own quadrature: agreement to 1e-3 there.
    #[test]
    fn roughplastic_eval_matches_mitsuba() {
        let mut worst = 0.0f32;
        for &(d, a, nl, [ti, pi, to, po], want) in MITSUBA_ROUGH_EVAL {
            let got = rough(d, a, nl).eval(sph(ti, pi), sph(to, po), Radiance);
            for c in 0..3 {
                let rel = rel_diff(got[c], want[c]);
                worst = worst.max(rel);
                assert!(
                    rel < 1e-3,
                    "{d:?} {a} {nl} {ti} {pi} {to} {po}: {got:?} vs {want:?}"
                );
            }
        }
        eprintln!("roughplastic eval vs Mitsuba: worst relative difference {worst:e}");
    }

    #[test]
    fn reciprocity() {
        let dirs = [
            (0.3, 0.2, 0.35, 3.3),
            (1.2, 2.0, 1.1, 5.3),
            (0.5, 1.0, 0.2, 4.0),
            (1.4, 0.1, 0.2, 2.9),
        ];
        let p = plastic(1.49, true);
        let r = rough(Ggx, 0.3, false);
        let r2 = rough(Beckmann, 0.2, true);
        for (ti, pi, to, po) in dirs {
            let (wi, wo) = (sph(ti, pi), sph(to, po));
            let f = |e: &dyn Fn(Vec3, Vec3) -> Rgb, a: Vec3, b: Vec3| e(a, b) / b.z;
            let evals: [&dyn Fn(Vec3, Vec3) -> Rgb; 3] = [
                &|a, b| p.eval(a, b, Radiance),
                &|a, b| r.eval(a, b, Radiance),
                &|a, b| r2.eval(a, b, Radiance),
            ];
            for e in evals {
                let (x, y) = (f(e, wi, wo), f(e, wo, wi));
                assert!(
                    (x - y).max_elem().abs() <= 1e-5 * x.max_elem(),
                    "{x:?} {y:?}"
                );
            }
        }
        assert_eq!(
            p.eval(sph(0.3, 0.0), vec3(0.0, 0.6, -0.8), Radiance),
            Vec3::ZERO
        );
        assert_eq!(r.pdf(vec3(0.0, 0.6, -0.8), sph(0.3, 0.0)), 0.0);
    }

    /// Mitsuba 3.9.1's albedo of plastic (defaults but diffuse_reflectance
    /// 0.6, 0.2, 0.1): the mean of its `sample()` weights, 2^24 samples
    /// (llvm_ad_rgb):
    /// ```python
    /// b = mi.load_dict({'type':'plastic','diffuse_reflectance':{'type':'rgb','value':[0.6,0.2,0.1]},'nonlinear':nl})
    /// ctx = mi.BSDFContext()
    /// si = dr.zeros(mi.SurfaceInteraction3f, N); si.wi = mi.Vector3f(math.sin(ti), 0, math.cos(ti))
    /// si.n = mi.Vector3f(0,0,1); si.sh_frame = mi.Frame3f(mi.Vector3f(0,0,1))
    /// for r in range(8):  # N = 2^21 each, float64 means with numpy
    ///     sampler = mi.load_dict({'type':'independent'}); sampler.seed(7+r, N)
    ///     bs, w = b.sample(ctx, si, sampler.next_1d(), sampler.next_2d())
    /// ```
    /// Columns: nonlinear, θi, albedo RGB.
    const MITSUBA_PLASTIC_ALBEDO: &[(bool, f32, [f64; 3])] = &[
        (
            false,
            0.0,
            [0.6161613462075721, 0.2311587024351663, 0.1349080444190987],
        ),
        (
            false,
            0.8,
            [0.6206018352844627, 0.24003727996491947, 0.144896144046866],
        ),
        (
            false,
            1.3,
            [0.6968374089476801, 0.39267645268573287, 0.31663621595881997],
        ),
        (
            true,
            0.0,
            [0.40491947181663274, 0.12804730661299038, 0.0805475891462044],
        ),
        (
            true,
            0.8,
            [0.411795035409579, 0.13811449288128372, 0.09116232477228345],
        ),
        (
            true,
            1.3,
            [0.5299514626971795, 0.31121607509253246, 0.2736902042477399],
        ),
    ];

    /// Mitsuba 3.9.1's albedo of roughplastic (the same colours), as above
    /// but the mean of `eval/pdf` at its samples where its weight is not
    /// zero (`w = dr.select((p > 0) & (w[0] > 0), e / p, 0.0)` with
    /// `e, p = b.eval(ctx, si, bs.wo), b.pdf(ctx, si, bs.wo)`), with
    /// `{'type':'roughplastic','distribution':dist,'alpha':a,...,'sample_visible': dist == 'ggx'}`
    /// (Beckmann's visible-normal `pdf` is not the exact density of its
    /// sampler). A midpoint quadrature of Mitsuba's `eval` agrees within 1e-4.
    /// Columns: distribution, alpha, θi, albedo RGB.
    const MITSUBA_ROUGH_ALBEDO: &[(MicrofacetDistribution, f32, f32, [f64; 3])] = &[
        (
            Beckmann,
            0.1,
            0.0,
            [0.5963094317612576, 0.22453974029839552, 0.13159732331333562],
        ),
        (
            Beckmann,
            0.1,
            0.8,
            [0.6013103924517242, 0.23415419221490996, 0.14236514796371735],
        ),
        (
            Beckmann,
            0.1,
            1.3,
            [0.6685543115623949, 0.37307683174954653, 0.299207466477076],
        ),
        (
            Beckmann,
            0.4,
            0.0,
            [0.5014714008633946, 0.1930635146772642, 0.11596154611003728],
        ),
        (
            Beckmann,
            0.4,
            0.8,
            [0.5001588753470829, 0.19886438589963112, 0.12354076644890212],
        ),
        (
            Beckmann,
            0.4,
            1.3,
            [0.5176778531207451, 0.24738377137391254, 0.17981025353636482],
        ),
        (
            Ggx,
            0.1,
            0.0,
            [0.5614510338848184, 0.21269579075015127, 0.1255069858795879],
        ),
        (
            Ggx,
            0.1,
            0.8,
            [0.5656528001776966, 0.22206169646838342, 0.1361639263620039],
        ),
        (
            Ggx,
            0.1,
            1.3,
            [0.6133598279980583, 0.3298521172546001, 0.25897519437144884],
        ),
        (
            Ggx,
            0.4,
            0.0,
            [0.379201711070912, 0.1470859641895289, 0.08905703315607937],
        ),
        (
            Ggx,
            0.4,
            0.8,
            [0.372905310328008, 0.1494778136529073, 0.09362094495619128],
        ),
        (
            Ggx,
            0.4,
            1.3,
            [0.3610332563010862, 0.17020744743947067, 0.12250099989573],
        ),
    ];

    #[test]
    fn white_furnace_matches_mitsuba() {
        let check = |name: String, got: [f64; 3], want: [f64; 3]| {
            eprintln!("{name}: albedo {got:?}, Mitsuba {want:?}");
            for c in 0..3 {
                assert!(
                    (got[c] - want[c]).abs() < 1e-3,
                    "{name}: {got:?} vs {want:?}"
                );
            }
        };
        for &(nl, ti, want) in MITSUBA_PLASTIC_ALBEDO {
            let b = plastic(1.49, nl);
            let got = albedo(1024, |u1, u2| b.sample(sph(ti, 0.0), u1, u2, Radiance));
            check(format!("plastic nonlinear {nl} θi {ti}"), got, want);
        }
        for &(d, a, ti, want) in MITSUBA_ROUGH_ALBEDO {
            let b = rough(d, a, false);
            let got = albedo(1024, |u1, u2| b.sample(sph(ti, 0.0), u1, u2, Radiance));
            check(format!("roughplastic {d:?} alpha {a} θi {ti}"), got, want);
        }
    }

    #[test]
    fn sampling_matches_pdf_chi_square() {
        let level = 1.0 - 0.99f64.powf(1.0 / 10.0);
        for (k, ti) in [0.0, 0.7, 1.3].into_iter().enumerate() {
            let b = plastic(1.49, false);
            let wi = sph(ti, 0.4);
            // The delta lobe counts as "no direction": expected 1 − ∫ pdf.
            let p = chi2_p(
                |rng| {
                    b.sample(wi, rng.f32(), rng.f32x2(), Radiance)
                        .filter(|s| !s.delta)
                        .map(|s| s.wo)
                },
                |wo| b.pdf(wi, wo),
                false,
                k as u64,
            );
            eprintln!("plastic chi-square θi {ti}: p = {p:.4}");
            assert!(p > level, "plastic θi {ti}: p = {p}");
        }
        for (k, (d, a, ti)) in [
            (Beckmann, 0.2, 0.3),
            (Beckmann, 0.5, 1.2),
            (Ggx, 0.1, 0.0),
            (Ggx, 0.3, 0.9),
            (Ggx, 0.6, 1.3),
            (Beckmann, 0.05, 0.8),
            (Ggx, 0.05, 0.5),
        ]
        .into_iter()
        .enumerate()
        {
            let b = rough(d, a, false);
            let wi = sph(ti, 0.4);
            let p = chi2_p(
                |rng| b.sample(wi, rng.f32(), rng.f32x2(), Radiance).map(|s| s.wo),
                |wo| b.pdf(wi, wo),
                false,
                10 + k as u64,
            );
            eprintln!("roughplastic chi-square {d:?} alpha {a} θi {ti}: p = {p:.4}");
            assert!(p > level, "roughplastic {d:?} {a} θi {ti}: p = {p}");
        }
    }
}
