//! Mitsuba 3's `roughconductor`: a microfacet BSDF (Walter et al. 2007)
//! with the Beckmann or GGX distribution, anisotropic roughness, Smith's
//! separable shadowing-masking and the conductor Fresnel term of
//! [`super::bsdf`]. Reimplemented from the formulas (Mitsuba's
//! `microfacet.h` conventions: the rational approximation of Beckmann's G1,
//! roughness `alpha_u` along the local x axis and `alpha_v` along y).
//!
//! Everything here works in the local shading frame (z = the normal);
//! directions point away from the surface. [`RoughConductor::eval`]
//! returns the BSDF times the outgoing cosine, as Mitsuba's `eval`:
//! `f(wi, wo) cos θ_o = F(wi·h) D(h) G(wi, wo, h) / (4 cos θ_i)`.
//!
//! Sampling: GGX samples the distribution of visible normals (Heitz 2018,
//! "Sampling the GGX Distribution of Visible Normals"); Beckmann samples
//! `D(h) cos θ_h` (Walter et al. 2007), which has the same BSDF but a
//! different (valid) pdf than Mitsuba's visible-normal Beckmann sampler.

use crate::math::{Vec3, vec3};
use crate::scene::{MicrofacetDistribution, Rgb};
use std::f32::consts::PI;

use super::bsdf::fresnel_conductor;

#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RoughConductor {
    pub distribution: MicrofacetDistribution,
    pub alpha_u: f32,
    pub alpha_v: f32,
    pub specular_reflectance: Rgb,
    /// Complex IOR per channel; `None` = Mitsuba's `material="none"` (F = 1).
    pub eta_k: Option<(Rgb, Rgb)>,
}

/// A sampled outgoing direction with `weight = f cos θ_o / pdf`.
#[derive(Clone, Copy, Debug)]
pub struct MicrofacetSample {
    pub wo: Vec3,
    pub weight: Rgb,
    pub pdf: f32,
}

impl RoughConductor {
    /// The microfacet distribution D(m) (per unit projected... solid angle
    /// of m, normalised so that ∫ D(m) cos θ_m dω_m = 1).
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
    /// of the surface. Beckmann uses the usual rational approximation
    /// (Walter et al. 2007, Eq. 27), as Mitsuba does.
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
        let d = self.d(h);
        if d == 0.0 {
            return Vec3::ZERO;
        }
        let g = self.g1(wi, h) * self.g1(wo, h);
        self.fresnel(wi.dot(h)) * (d * g / (4.0 * wi.z))
    }

    /// The BSDF value itself, `f(wi, wo)` (symmetric in its arguments).
    pub fn f(&self, wi: Vec3, wo: Vec3) -> Rgb {
        if wo.z <= 0.0 {
            return Vec3::ZERO;
        }
        self.eval(wi, wo) / wo.z
    }

    /// The solid-angle density of [`RoughConductor::sample`] at `wo`.
    pub fn pdf(&self, wi: Vec3, wo: Vec3) -> f32 {
        if wi.z <= 0.0 || wo.z <= 0.0 {
            return 0.0;
        }
        let h = (wi + wo).normalize();
        let d = self.d(h);
        match self.distribution {
            // D_wi(h) = G1(wi, h) (wi·h) D(h) / cos θ_i, and dω_o = 4 (wi·h) dω_h.
            MicrofacetDistribution::Ggx => d * self.g1(wi, h) / (4.0 * wi.z),
            MicrofacetDistribution::Beckmann => {
                let woh = wo.dot(h);
                if woh <= 0.0 {
                    0.0
                } else {
                    d * h.z / (4.0 * woh)
                }
            }
        }
    }

    /// Samples a microfacet normal and reflects `wi` about it; `None` if the
    /// reflection points below the surface (the sample is lost, as in Mitsuba).
    pub fn sample(&self, wi: Vec3, u: (f32, f32)) -> Option<MicrofacetSample> {
        if wi.z <= 0.0 {
            return None;
        }
        let m = match self.distribution {
            MicrofacetDistribution::Ggx => self.sample_ggx_visible(wi, u),
            MicrofacetDistribution::Beckmann => self.sample_beckmann(u),
        };
        let wo = m * (2.0 * wi.dot(m)) - wi;
        if wo.z <= 0.0 || wi.dot(m) <= 0.0 {
            return None;
        }
        let pdf = self.pdf(wi, wo);
        if !(pdf > 0.0 && pdf.is_finite()) {
            return None;
        }
        let weight = self.eval(wi, wo) / pdf;
        Some(MicrofacetSample { wo, weight, pdf })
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
        let phi = 2.0 * PI * u.1;
        let (s, c) = phi.sin_cos();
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
        let (s, c) = (2.0 * PI * u.1).sin_cos();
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

#[cfg(test)]
mod tests {
    use super::*;
    use MicrofacetDistribution::{Beckmann, Ggx};

    fn sph(theta: f32, phi: f32) -> Vec3 {
        vec3(
            theta.sin() * phi.cos(),
            theta.sin() * phi.sin(),
            theta.cos(),
        )
    }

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
    const MITSUBA_EVAL: &[(MicrofacetDistribution, f32, f32, [f32; 4], [f32; 3])] = &[
        (Beckmann, 0.1, 0.1, [0.3, 0.2, 0.35, 3.3], [7.537187576293945, 6.252997875213623, 2.5295255184173584]),
        (Beckmann, 0.1, 0.1, [1.0, 0.0, 0.9, 3.1], [10.2222318649292, 8.504644393920898, 3.743201732635498]),
        (Beckmann, 0.1, 0.1, [0.5, 1.0, 0.2, 4.0], [0.8848034143447876, 0.7340407967567444, 0.29703962802886963]),
        (Beckmann, 0.1, 0.1, [1.2, 2.0, 1.1, 5.3], [0.7717359662055969, 0.6513286828994751, 0.32109665870666504]),
        (Beckmann, 0.3, 0.3, [0.3, 0.2, 0.35, 3.3], [0.8891788721084595, 0.737680196762085, 0.29841378331184387]),
        (Beckmann, 0.3, 0.3, [1.0, 0.0, 0.9, 3.1], [1.5295919179916382, 1.272582769393921, 0.5601097345352173]),
        (Beckmann, 0.3, 0.3, [0.5, 1.0, 0.2, 4.0], [0.786531925201416, 0.6525139212608337, 0.26404866576194763]),
        (Beckmann, 0.3, 0.3, [1.2, 2.0, 1.1, 5.3], [1.714590072631836, 1.4470775127410889, 0.7133905291557312]),
        (Beckmann, 0.2, 0.5, [0.3, 0.2, 0.35, 3.3], [0.7929027080535889, 0.6578075885772705, 0.2661029100418091]),
        (Beckmann, 0.2, 0.5, [1.0, 0.0, 0.9, 3.1], [1.3359373807907104, 1.111466884613037, 0.4891968071460724]),
        (Beckmann, 0.2, 0.5, [0.5, 1.0, 0.2, 4.0], [0.7552797794342041, 0.6265868544578552, 0.2535569369792938]),
        (Beckmann, 0.2, 0.5, [1.2, 2.0, 1.1, 5.3], [1.303842306137085, 1.1004151105880737, 0.5424904227256775]),
        (Ggx, 0.1, 0.1, [0.3, 0.2, 0.35, 3.3], [7.072526931762695, 5.867506504058838, 2.373582601547241]),
        (Ggx, 0.1, 0.1, [1.0, 0.0, 0.9, 3.1], [7.939195156097412, 6.6052141189575195, 2.907193899154663]),
        (Ggx, 0.1, 0.1, [0.5, 1.0, 0.2, 4.0], [0.8224985599517822, 0.6823521256446838, 0.2761231064796448]),
        (Ggx, 0.1, 0.1, [1.2, 2.0, 1.1, 5.3], [1.148147702217102, 0.9690121412277222, 0.4777105152606964]),
        (Ggx, 0.3, 0.3, [0.3, 0.2, 0.35, 3.3], [0.878076434135437, 0.7284693717956543, 0.29468774795532227]),
        (Ggx, 0.3, 0.3, [1.0, 0.0, 0.9, 3.1], [1.356094479560852, 1.1282371282577515, 0.4965779781341553]),
        (Ggx, 0.3, 0.3, [0.5, 1.0, 0.2, 4.0], [0.6377049684524536, 0.5290457606315613, 0.21408557891845703]),
        (Ggx, 0.3, 0.3, [1.2, 2.0, 1.1, 5.3], [1.08375084400177, 0.9146625995635986, 0.4509168565273285]),
        (Ggx, 0.2, 0.5, [0.3, 0.2, 0.35, 3.3], [0.7778965830802917, 0.6453582048416138, 0.2610667645931244]),
        (Ggx, 0.2, 0.5, [1.0, 0.0, 0.9, 3.1], [1.2064399719238281, 1.0037282705307007, 0.44177713990211487]),
        (Ggx, 0.2, 0.5, [0.5, 1.0, 0.2, 4.0], [0.6328802108764648, 0.5250430703163147, 0.21246583759784698]),
        (Ggx, 0.2, 0.5, [1.2, 2.0, 1.1, 5.3], [0.6879211068153381, 0.5805907249450684, 0.28622373938560486]),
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

    /// ∫ f cos θ_o dω_o for material none, reflectance 1, by the
    /// sampler's own estimator on a stratified 2048² grid of u.
    fn albedo(b: &RoughConductor, wi: Vec3) -> f64 {
        let n = 2048;
        let mut s = 0.0f64;
        for i in 0..n {
            for j in 0..n {
                let u = ((i as f32 + 0.5) / n as f32, (j as f32 + 0.5) / n as f32);
                if let Some(smp) = b.sample(wi, u) {
                    s += smp.weight.x as f64;
                }
            }
        }
        s / (n * n) as f64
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
            let got = albedo(&b, sph(ti, 0.0));
            eprintln!("{dist:?} alpha {a} θi {ti}: albedo {got:.5}, Mitsuba {want:.5}");
            assert!(got <= 1.0 + 1e-4, "{got}");
            assert!(
                (got - want).abs() < 1e-3,
                "{dist:?} {a} {ti}: {got} vs Mitsuba {want}"
            );
        }
    }

    /// ln Γ(x) for x > 0: Stirling's series after shifting x to ≥ 15
    /// (truncation error below 1e-11).
    fn ln_gamma(mut x: f64) -> f64 {
        let mut shift = 0.0;
        while x < 15.0 {
            shift -= x.ln();
            x += 1.0;
        }
        let x3 = x * x * x;
        shift + (x - 0.5) * x.ln() - x + 0.5 * (2.0 * std::f64::consts::PI).ln() + 1.0 / (12.0 * x)
            - 1.0 / (360.0 * x3)
            + 1.0 / (1260.0 * x3 * x * x)
    }

    /// Regularised upper incomplete gamma Q(a, x) (Numerical Recipes'
    /// series / continued fraction), for the chi-square p-value.
    fn gamma_q(a: f64, x: f64) -> f64 {
        let ln_ga = ln_gamma(a);
        if x < a + 1.0 {
            let (mut sum, mut del, mut ap) = (1.0 / a, 1.0 / a, a);
            for _ in 0..10_000 {
                ap += 1.0;
                del *= x / ap;
                sum += del;
                if del.abs() < sum.abs() * 1e-15 {
                    break;
                }
            }
            1.0 - sum * (-x + a * x.ln() - ln_ga).exp()
        } else {
            let tiny = 1e-300;
            let mut b = x + 1.0 - a;
            let mut c = 1.0 / tiny;
            let mut d = 1.0 / b;
            let mut h = d;
            for i in 1..10_000 {
                let an = -(i as f64) * (i as f64 - a);
                b += 2.0;
                d = an * d + b;
                if d.abs() < tiny {
                    d = tiny;
                }
                c = b + an / c;
                if c.abs() < tiny {
                    c = tiny;
                }
                d = 1.0 / d;
                let del = d * c;
                h *= del;
                if (del - 1.0).abs() < 1e-15 {
                    break;
                }
            }
            (-x + a * x.ln() - ln_ga).exp() * h
        }
    }

    #[test]
    fn gamma_q_known_values() {
        // chi-square survival: dof 2 → exp(−x/2)
        assert!((gamma_q(1.0, 1.5) - (-1.5f64).exp()).abs() < 1e-9);
        assert!((ln_gamma(0.5) - 0.5 * std::f64::consts::PI.ln()).abs() < 1e-10);
        assert!((ln_gamma(7.0) - 720f64.ln()).abs() < 1e-10);
        // dof 100 at x = 124.342: p = 0.05
        assert!((gamma_q(50.0, 124.342 / 2.0) - 0.05).abs() < 1e-4);
        // dof 10 at x = 18.307: p = 0.05
        assert!((gamma_q(5.0, 18.307 / 2.0) - 0.05).abs() < 1e-4);
    }

    /// Chi-square test of the sampler against its pdf (as Mitsuba's and
    /// pbrt's suites): outgoing directions binned in (cos θ, φ), expected
    /// counts from the pdf integrated per bin (Gauss–Legendre), bins with
    /// fewer than 5 expected pooled, lost samples as one more bin.
    fn chi2_p(b: &RoughConductor, wi: Vec3) -> f64 {
        const NT: usize = 16;
        const NP: usize = 32;
        const N: usize = 400_000;
        let mut obs = vec![0f64; NT * NP + 1];
        let mut rng = crate::render::sampling::Rng::new(
            12345,
            99,
            (wi.x * 1e4) as u64 + (b.alpha_u * 1e3) as u64,
        );
        for _ in 0..N {
            match b.sample(wi, rng.f32x2()) {
                Some(s) => {
                    let ct = s.wo.z.clamp(0.0, 1.0 - 1e-7);
                    let mut phi = s.wo.y.atan2(s.wo.x);
                    if phi < 0.0 {
                        phi += 2.0 * PI;
                    }
                    let it = ((ct * NT as f32) as usize).min(NT - 1);
                    let ip = ((phi / (2.0 * PI) * NP as f32) as usize).min(NP - 1);
                    obs[it * NP + ip] += 1.0;
                }
                None => obs[NT * NP] += 1.0,
            }
        }
        // 8-point Gauss–Legendre per axis, on a 6×3 sub-grid per bin.
        let gl: [(f64, f64); 4] = [
            (0.183_434_642_495_649_8, 0.362_683_783_378_362),
            (0.525_532_409_916_329, 0.313_706_645_877_887_3),
            (0.796_666_477_413_626_7, 0.222_381_034_453_374_5),
            (0.960_289_856_497_536_3, 0.101_228_536_290_376_3),
        ];
        let nodes: Vec<(f64, f64)> = gl
            .iter()
            .flat_map(|&(x, w)| [(0.5 - 0.5 * x, 0.5 * w), (0.5 + 0.5 * x, 0.5 * w)])
            .collect();
        let (st, sp) = (6usize, 3usize);
        let mut exp = vec![0f64; NT * NP + 1];
        let (dct, dph) = (1.0 / NT as f64, 2.0 * std::f64::consts::PI / NP as f64);
        for it in 0..NT {
            for ip in 0..NP {
                let mut s = 0.0;
                for a in 0..st {
                    for c in 0..sp {
                        for &(xa, wa) in &nodes {
                            for &(xc, wc) in &nodes {
                                let ct = (it as f64 + (a as f64 + xa) / st as f64) * dct;
                                let ph = (ip as f64 + (c as f64 + xc) / sp as f64) * dph;
                                let stt = (1.0 - ct * ct).max(0.0).sqrt();
                                let wo = vec3(
                                    (stt * ph.cos()) as f32,
                                    (stt * ph.sin()) as f32,
                                    ct as f32,
                                );
                                s += wa * wc * b.pdf(wi, wo) as f64;
                            }
                        }
                    }
                }
                exp[it * NP + ip] = s * dct * dph / (st * sp) as f64 * N as f64;
            }
        }
        let total: f64 = exp[..NT * NP].iter().sum();
        exp[NT * NP] = (N as f64 - total).max(0.0);
        // Pool small bins (sorted by expected count) until each has ≥ 5.
        let mut order: Vec<usize> = (0..exp.len()).collect();
        order.sort_by(|&i, &j| exp[i].partial_cmp(&exp[j]).unwrap());
        let (mut chi2, mut dof) = (0.0, 0i64);
        let (mut pe, mut po) = (0.0, 0.0);
        for &i in &order {
            if exp[i] == 0.0 {
                assert!(
                    obs[i] == 0.0,
                    "samples where the pdf is zero (bin {i}, {} samples)",
                    obs[i]
                );
                continue;
            }
            pe += exp[i];
            po += obs[i];
            if pe >= 5.0 {
                chi2 += (po - pe) * (po - pe) / pe;
                dof += 1;
                pe = 0.0;
                po = 0.0;
            }
        }
        if pe > 0.0 {
            chi2 += (po - pe) * (po - pe) / pe;
            dof += 1;
        }
        let dof = (dof - 1).max(1) as f64;
        if std::env::var("CHI2_DEBUG").is_ok() {
            let mut worst: Vec<(f64, usize)> = (0..exp.len())
                .filter(|&i| exp[i] > 0.0)
                .map(|i| ((obs[i] - exp[i]).powi(2) / exp[i], i))
                .collect();
            worst.sort_by(|a, b| b.0.partial_cmp(&a.0).unwrap());
            eprintln!("chi2 {chi2} dof {dof} total expected {total}");
            for &(c, i) in &worst[..6] {
                eprintln!(
                    "  bin {i} (θ {} φ {}): obs {} exp {} contrib {c}",
                    i / NP,
                    i % NP,
                    obs[i],
                    exp[i]
                );
            }
        }
        gamma_q(dof / 2.0, chi2 / 2.0)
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
            let p = chi2_p(&b, sph(ti, 0.4));
            eprintln!("chi-square {d:?} alpha ({a_u}, {a_v}) θi {ti}: p = {p:.4}");
            assert!(p > level, "{d:?} ({a_u}, {a_v}) θi {ti}: p = {p}");
        }
    }
}
