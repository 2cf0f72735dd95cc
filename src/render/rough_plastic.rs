//! Mitsuba 3's `roughplastic` (see [`super::plastic`] for the model): the
//! rough coat's glossy reflection `F D G / (4 cos θ_i)` over the diffuse
//! base, and the coat's precomputed terms (`roughplastic.cpp`'s
//! `parameters_changed`, `microfacet.h`'s `eval_transmittance` /
//! `eval_reflectance`), reimplemented:
//!
//! * `external_transmittance[k]` = t(μ_k), μ_k = max(k/63, 1e-6): the
//!   expectation over visible normals m of wi (Smith's exact visible
//!   distribution) of `(1 − F(wi·m, η)) G1(wo, m)`, wo the refraction of wi
//!   about m (zero unless it crosses the surface);
//! * `internal_reflectance` = 2 · mean_k [r(μ_k) μ_k], r the same with the
//!   reflection about m and `1/η` (from inside), reflections below the
//!   surface counted zero. Note Mitsuba's own crude rule in μ (64 evenly
//!   spaced points, mean × 2), reproduced here as is.
//!
//! Mitsuba integrates each expectation by Gauss–Legendre in the sampler's
//! unit square; this does the same with this renderer's samplers (Heitz's
//! visible GGX normals; Beckmann's `D cos θ_m`, reweighted to the visible
//! distribution with the exact, erf-based Smith G1), with more nodes.

use crate::math::{Vec3, vec3};
use crate::scene::{MicrofacetDistribution, Rgb};
use std::f32::consts::FRAC_1_PI;

use super::bsdf::{BsdfSample, Transport, fresnel_dielectric, reflect, refract};
use super::microfacet::Microfacet;
use super::plastic::{base, coat_probability, specular_sampling_weight};
use super::sampling::cosine_hemisphere;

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
        let (external_transmittance, internal_reflectance) = tables(&microfacet, eta);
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

    fn specular_probability(&self, c: Colours, cos_i: f32) -> f32 {
        let w = specular_sampling_weight(c.diffuse, c.specular);
        coat_probability(1.0 - self.transmittance(cos_i), w)
    }

    /// This BSDF's own reflectances (a textured one has others per hit).
    pub fn colours(&self) -> Colours {
        Colours {
            diffuse: self.diffuse_reflectance,
            specular: self.specular_reflectance,
        }
    }

    /// `f(wi, wo) cos θ_o`: the coat's glossy reflection plus the base.
    pub fn eval(&self, wi: Vec3, wo: Vec3, mode: Transport) -> Rgb {
        self.eval_with(self.colours(), wi, wo, mode)
    }

    /// [`RoughPlastic::eval`] with the reflectances `c`.
    pub fn eval_with(&self, c: Colours, wi: Vec3, wo: Vec3, _mode: Transport) -> Rgb {
        if wi.z <= 0.0 || wo.z <= 0.0 {
            return Vec3::ZERO;
        }
        let h = (wi + wo).normalize();
        let mf = &self.microfacet;
        let (f, ..) = fresnel_dielectric(wi.dot(h), self.eta);
        let spec = c.specular * (f * mf.d(h) * mf.g(wi, wo, h) / (4.0 * wi.z));
        let t = self.transmittance(wi.z) * self.transmittance(wo.z);
        let diffuse = base(c.diffuse, self.internal_reflectance, self.nonlinear)
            * (FRAC_1_PI * wo.z * t / (self.eta * self.eta));
        spec + diffuse
    }

    /// The density of [`RoughPlastic::sample`]: the glossy lobe's with the
    /// probability `(1 − t_i) w / ((1 − t_i) w + t_i (1 − w))`, plus the
    /// cosine lobe's.
    pub fn pdf(&self, wi: Vec3, wo: Vec3) -> f32 {
        self.pdf_with(self.colours(), wi, wo)
    }

    fn pdf_with(&self, c: Colours, wi: Vec3, wo: Vec3) -> f32 {
        if wi.z <= 0.0 || wo.z <= 0.0 {
            return 0.0;
        }
        let ps = self.specular_probability(c, wi.z);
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
        self.sample_with(self.colours(), wi, u1, u2, mode)
    }

    /// [`RoughPlastic::sample`] with the reflectances `c`.
    pub fn sample_with(
        &self,
        c: Colours,
        wi: Vec3,
        u1: f32,
        u2: (f32, f32),
        mode: Transport,
    ) -> Option<BsdfSample> {
        if wi.z <= 0.0 {
            return None;
        }
        let wo = if u1 < self.specular_probability(c, wi.z) {
            reflect(wi, self.microfacet.sample_m(wi, u2))
        } else {
            cosine_hemisphere(vec3(0.0, 0.0, 1.0), u2)
        };
        if wo.z <= 0.0 {
            return None;
        }
        let pdf = self.pdf_with(c, wi, wo);
        if !(pdf > 0.0 && pdf.is_finite()) {
            return None;
        }
        Some(BsdfSample {
            wo,
            weight: self.eval_with(c, wi, wo, mode) / pdf,
            pdf,
            delta: false,
        })
    }
}

/// The reflectances of a rough plastic at a hit (its textures looked up).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Colours {
    pub diffuse: Rgb,
    pub specular: Rgb,
}

/// Gauss–Legendre nodes and weights on [0, 1] (Newton on P_n).
fn gauss_legendre(n: usize) -> Vec<(f64, f64)> {
    let mut out = Vec::with_capacity(n);
    for i in 0..n {
        let mut x = (std::f64::consts::PI * (i as f64 + 0.75) / (n as f64 + 0.5)).cos();
        let mut dp = 1.0;
        for _ in 0..100 {
            let (mut p0, mut p1) = (1.0, x);
            for k in 2..=n {
                let p2 = ((2 * k - 1) as f64 * x * p1 - (k - 1) as f64 * p0) / k as f64;
                p0 = p1;
                p1 = p2;
            }
            dp = n as f64 * (x * p1 - p0) / (x * x - 1.0);
            let dx = p1 / dp;
            x -= dx;
            if dx.abs() < 1e-15 {
                break;
            }
        }
        let w = 2.0 / ((1.0 - x * x) * dp * dp);
        out.push((0.5 + 0.5 * x, 0.5 * w));
    }
    out
}

/// erf(x) (Abramowitz and Stegun 7.1.26, |error| < 1.5e-7).
fn erf(x: f64) -> f64 {
    let t = 1.0 / (1.0 + 0.327_591_1 * x.abs());
    let y = 1.0
        - t * (0.254_829_592
            + t * (-0.284_496_736
                + t * (1.421_413_741 + t * (-1.453_152_027 + t * 1.061_405_429))))
            * (-x * x).exp();
    if x >= 0.0 { y } else { -y }
}

/// Smith's exact (uncorrelated) G1 of the macro-surface for Beckmann.
fn beckmann_g1_exact(alpha: f64, cos: f64) -> f64 {
    let tan = (1.0 - cos * cos).max(0.0).sqrt() / cos;
    if tan == 0.0 {
        return 1.0;
    }
    let a = 1.0 / (alpha * tan);
    let lambda = 0.5 * (erf(a) - 1.0) + (-a * a).exp() / (2.0 * a * std::f64::consts::PI.sqrt());
    1.0 / (1.0 + lambda)
}

/// E over visible normals of wi of `term(m)` by n×n Gauss–Legendre.
fn visible_mean(mf: &Microfacet, wi: Vec3, n: usize, term: impl Fn(Vec3) -> f64) -> f64 {
    let nodes = gauss_legendre(n);
    let g1 = beckmann_g1_exact(mf.alpha_u as f64, wi.z as f64);
    let mut s = 0.0;
    for &(x, wx) in &nodes {
        for &(y, wy) in &nodes {
            let m = mf.sample_m(wi, (x as f32, y as f32));
            let w = match mf.distribution {
                MicrofacetDistribution::Ggx => 1.0,
                MicrofacetDistribution::Beckmann => {
                    g1 * (wi.dot(m).max(0.0) as f64) / (wi.z as f64 * m.z as f64)
                }
            };
            if w > 0.0 {
                s += wx * wy * w * term(m);
            }
        }
    }
    s
}

/// `(external_transmittance, internal_reflectance)` for relative index `eta`.
fn tables(mf: &Microfacet, eta: f32) -> ([f32; TRANSMITTANCE_RES], f32) {
    let mut t = [0f32; TRANSMITTANCE_RES];
    let mut r_int = 0.0f64;
    for (k, tk) in t.iter_mut().enumerate() {
        let mu = (k as f32 / (TRANSMITTANCE_RES - 1) as f32).max(1e-6);
        let wi = vec3((1.0 - mu * mu).sqrt(), 0.0, mu);
        *tk = visible_mean(mf, wi, 64, |m| {
            let (f, cos_t, eta_ti) = fresnel_dielectric(wi.dot(m), eta);
            let wo = refract(wi, m, cos_t, eta_ti);
            if wo.z >= 0.0 || f >= 1.0 {
                0.0
            } else {
                ((1.0 - f) * mf.g1(wo, m)) as f64
            }
        }) as f32;
        let r = visible_mean(mf, wi, 128, |m| {
            let (f, ..) = fresnel_dielectric(wi.dot(m), 1.0 / eta);
            let wo = reflect(wi, m);
            if wo.z <= 0.0 {
                0.0
            } else {
                (f * mf.g1(wo, m)) as f64
            }
        });
        r_int += r * mu as f64;
    }
    (t, (2.0 * r_int / TRANSMITTANCE_RES as f64) as f32)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn quadrature_and_erf() {
        let gl = gauss_legendre(16);
        let s: f64 = gl.iter().map(|&(x, w)| w * x.powi(7)).sum();
        assert!((s - 1.0 / 8.0).abs() < 1e-14, "{s}");
        assert!((erf(0.5) - 0.520_499_877_8).abs() < 2e-7);
        assert!((erf(-1.5) + 0.966_105_146_5).abs() < 2e-7);
        // G1 → 1 for smooth surfaces and normal incidence.
        assert!((beckmann_g1_exact(0.01, 0.5) - 1.0).abs() < 1e-9);
        assert_eq!(beckmann_g1_exact(0.5, 1.0), 1.0);
    }
}
