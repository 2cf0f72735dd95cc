//! Homogeneous participating media (Mitsuba's `homogeneous` with the
//! `isotropic` and `hg` phase functions): where a ray first interacts,
//! and the phase functions.
//!
//! Distances are sampled by the "spectral MIS" of Mitsuba's `volpath`: a
//! channel chosen uniformly draws an exponential distance with its own
//! extinction, and the density is the average over the channels, so a
//! chromatic `sigma_t` needs no special case and a grey one is plain
//! exponential sampling. [`Medium::flight`] returns the interaction and the
//! weight `transmittance / density`: a scattering point's weight is
//! `T(t) / p(t)` (1/σt for a grey medium), a pass to the next surface's is
//! `T(t_max) / P(t ≥ t_max)` (1 for a grey medium).
//!
//! Which medium a ray is in follows Mitsuba's rule: a shape with an
//! `interior` or `exterior` medium sets the medium of the rays that leave
//! it (by the side they leave on); other shapes leave it unchanged
//! ([`super::world::World::medium_after`]).

use super::lobe::Frame;
use crate::math::{Vec3, vec3};
use crate::scene::{self, Rgb};
use std::f32::consts::PI;

/// A phase function; directions point away from the scattering point
/// (`wi` towards where light comes from, `wo` towards where it goes), as
/// Mitsuba's `PhaseFunction::eval`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Phase {
    Isotropic,
    /// Henyey–Greenstein with mean cosine `g` (positive: forward).
    Hg {
        g: f32,
    },
}

impl Phase {
    /// The phase function's value (per steradian) for `wo` and `wi`.
    #[inline]
    pub fn eval(self, wo: Vec3, wi: Vec3) -> f32 {
        match self {
            Phase::Isotropic => 0.25 / PI,
            Phase::Hg { g } => {
                // Forward scattering is wi = −wo, so the cosine enters with a plus.
                let d = 1.0 + g * g + 2.0 * g * wo.dot(wi);
                (1.0 - g * g) / (4.0 * PI * d * d.sqrt())
            }
        }
    }

    /// A direction of travel after scattering light that arrived travelling
    /// along `travel` (unit). Its density is the phase function (with
    /// `wi = −travel`), so the sample's weight is 1.
    pub fn sample(self, travel: Vec3, u: (f32, f32)) -> Vec3 {
        // The cosine between `travel` and the new direction.
        let mu = match self {
            Phase::Hg { g } if g.abs() > 1e-3 => {
                let s = (1.0 - g * g) / (1.0 - g + 2.0 * g * u.0);
                ((1.0 + g * g - s * s) / (2.0 * g)).clamp(-1.0, 1.0)
            }
            _ => 1.0 - 2.0 * u.0,
        };
        let sin = (1.0 - mu * mu).max(0.0).sqrt();
        let phi = 2.0 * PI * u.1;
        Frame::new(travel).to_world(vec3(sin * phi.cos(), sin * phi.sin(), mu))
    }
}

/// A homogeneous medium ready for sampling.
#[derive(Clone, Copy, Debug)]
pub struct Medium {
    pub sigma_t: Rgb,
    /// `albedo · sigma_t`.
    pub sigma_s: Rgb,
    pub phase: Phase,
    /// All channels have the same extinction (no channel is chosen).
    grey: bool,
}

/// Where a ray segment first interacts.
#[derive(Clone, Copy, Debug)]
pub enum Flight {
    /// In the medium at distance `t`; `weight` = T(t) / p(t).
    Scatter { t: f32, weight: Rgb },
    /// At the segment's end; `weight` = T(t_max) / P(t ≥ t_max).
    Pass { weight: Rgb },
}

/// `exp(−σ t)`, 1 where σ = 0 (also for t = ∞).
#[inline]
fn transmittance(sigma: f32, t: f32) -> f32 {
    if sigma == 0.0 {
        1.0
    } else {
        (-sigma * t).exp()
    }
}

impl Medium {
    pub fn new(m: &scene::Medium) -> Medium {
        let phase = match m.phase {
            scene::Phase::Isotropic => Phase::Isotropic,
            scene::Phase::HenyeyGreenstein { g } => Phase::Hg { g },
        };
        let s = m.sigma_t;
        Medium {
            sigma_t: s,
            sigma_s: s.mul_elem(m.albedo),
            phase,
            grey: s.x == s.y && s.y == s.z,
        }
    }

    /// Samples the first interaction on a segment that ends at `t_max`
    /// (infinite if it escapes) from `u` (channel) and `v` (distance).
    pub fn flight(&self, t_max: f32, u: f32, v: f32) -> Flight {
        let s = self.sigma_t;
        let sigma = if self.grey {
            s.x
        } else {
            [s.x, s.y, s.z][((u * 3.0) as usize).min(2)]
        };
        let t = if sigma > 0.0 {
            -(1.0 - v).ln() / sigma
        } else {
            f32::INFINITY
        };
        let tr = |t: f32| {
            vec3(
                transmittance(s.x, t),
                transmittance(s.y, t),
                transmittance(s.z, t),
            )
        };
        if t < t_max {
            let tt = tr(t);
            let density = if self.grey {
                sigma * tt.x
            } else {
                (s.x * tt.x + s.y * tt.y + s.z * tt.z) / 3.0
            };
            return Flight::Scatter {
                t,
                weight: tt / density,
            };
        }
        let tt = tr(t_max);
        let survive = if self.grey {
            tt.x
        } else {
            (tt.x + tt.y + tt.z) / 3.0
        };
        Flight::Pass {
            weight: if survive > 0.0 {
                tt / survive
            } else {
                Vec3::ZERO
            },
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::render::sampling::{Rng, uniform_sphere};

    fn medium(sigma_t: Rgb, albedo: Rgb, phase: scene::Phase) -> Medium {
        Medium::new(&scene::Medium {
            sigma_t,
            albedo,
            phase,
            origin: String::new(),
        })
    }

    #[test]
    fn phase_functions_integrate_to_one_and_sample_their_density() {
        let mut rng = Rng::new(1, 0, 0);
        for g in [0.0f32, 0.5, -0.7, 0.9] {
            let p = Phase::Hg { g };
            let wo = vec3(0.0, 0.6, 0.8);
            // ∫ p dω by uniform sampling of the sphere.
            let n = 400_000;
            let total: f64 = (0..n)
                .map(|_| p.eval(wo, uniform_sphere(rng.f32x2())) as f64 * 4.0 * PI as f64)
                .sum::<f64>()
                / n as f64;
            assert!((total - 1.0).abs() < 0.02, "g {g}: {total}");
            // Sampled directions have mean cosine g with the direction of travel.
            let travel = -wo;
            let mean: f64 = (0..n)
                .map(|_| p.sample(travel, rng.f32x2()).dot(travel) as f64)
                .sum::<f64>()
                / n as f64;
            assert!((mean - g as f64).abs() < 0.01, "g {g}: mean cosine {mean}");
        }
    }

    #[test]
    fn flights_are_unbiased_for_transmittance_and_the_collision_density() {
        // Per channel, E[weight · 1(pass)] = T(t_max) and
        // E[weight · 1(scatter)] = ∫_0^t_max T(t) dt (the track length).
        let s = vec3(0.5, 1.0, 2.0);
        let m = medium(s, Vec3::splat(1.0), scene::Phase::Isotropic);
        let t_max = 1.3f32;
        let mut rng = Rng::new(2, 0, 0);
        let n = 400_000;
        let (mut pass, mut track) = (Vec3::ZERO, Vec3::ZERO);
        for _ in 0..n {
            match m.flight(t_max, rng.f32(), rng.f32()) {
                Flight::Pass { weight } => pass += weight,
                Flight::Scatter { weight, .. } => track += weight,
            }
        }
        let (pass, track) = (pass / n as f32, track / n as f32);
        for (c, sc) in [s.x, s.y, s.z].into_iter().enumerate() {
            let t = (-sc * t_max).exp();
            let integral = (1.0 - t) / sc;
            assert!(
                (pass[c] - t).abs() < 0.01 * t + 2e-3,
                "{c}: {} vs {t}",
                pass[c]
            );
            assert!(
                (track[c] - integral).abs() < 0.01 * integral,
                "{c}: {} vs {integral}",
                track[c]
            );
        }
        // A grey medium: weight 1/σ at scattering points, 1 at the surface.
        let g = medium(Vec3::splat(2.0), Vec3::splat(0.5), scene::Phase::Isotropic);
        match g.flight(10.0, 0.3, 0.5) {
            Flight::Scatter { weight, .. } => assert!((weight.x - 0.5).abs() < 1e-6),
            f => panic!("{f:?}"),
        }
        match g.flight(0.01, 0.3, 0.5) {
            Flight::Pass { weight } => assert_eq!(weight, Vec3::splat(1.0)),
            f => panic!("{f:?}"),
        }
    }
}
