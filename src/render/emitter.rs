//! The lights as photon sources: [`Emitter`] (emitting shapes, Mitsuba's
//! point, spot and directional lights, the environment of
//! [`super::environment`]), their power (which chooses the light of each
//! photon) and the sampling of emitted rays; the power limit a photon's
//! f32 flux can carry.

use super::bvh::Ray;
use super::environment::Environment;
use super::sampling::{
    Distribution, Rng, cosine_hemisphere, uniform_cone, uniform_sphere, uniform_triangle,
};
use crate::math::{Vec3, vec3};
use crate::scene::{Light, Rgb, Texture};
use std::f32::consts::PI;
use std::sync::Arc;

/// A light that emits photons.
pub enum Emitter {
    /// Triangles of an emitting mesh, chosen by area; emission is cosine
    /// distributed on the normal side.
    Mesh {
        tris: Vec<(Vec3, Vec3, Vec3, Vec3)>,
        dist: Distribution,
        radiance: Rgb,
        area: f32,
    },
    Sphere {
        center: Vec3,
        radius: f32,
        inward: bool,
        radiance: Rgb,
    },
    Point {
        position: Vec3,
        intensity: Rgb,
    },
    Spot {
        origin: Vec3,
        axes: [Vec3; 3],
        intensity: Rgb,
        cos_cutoff: f32,
        cutoff: f32,
        beam: f32,
        /// The projected texture and tan(cutoff) (see [`Light::Spot`]).
        texture: Option<(Texture, f32)>,
    },
    Directional {
        direction: Vec3,
        irradiance: Rgb,
        center: Vec3,
        radius: f32,
    },
    /// Mitsuba's `constant` or `envmap` (shared with
    /// [`super::world::World::environment`], looked up by escaping eye rays).
    Environment(Arc<Environment>),
}

/// Mitsuba's spot falloff: 1 inside the beam width, then linear in angle to
/// 0 at the cutoff angle.
pub fn spot_falloff(cos_theta: f32, cutoff: f32, beam: f32) -> f32 {
    let theta = cos_theta.clamp(-1.0, 1.0).acos();
    if theta >= cutoff {
        0.0
    } else if theta <= beam {
        1.0
    } else {
        (cutoff - theta) / (cutoff - beam)
    }
}

impl Emitter {
    /// Emitted power (W per channel).
    pub fn power(&self) -> Rgb {
        match self {
            Emitter::Mesh { radiance, area, .. } => *radiance * (PI * area),
            Emitter::Sphere {
                radius, radiance, ..
            } => *radiance * (PI * 4.0 * PI * radius * radius),
            Emitter::Point { intensity, .. } => *intensity * (4.0 * PI),
            Emitter::Spot {
                intensity,
                cutoff,
                beam,
                texture,
                ..
            } => {
                // (A projected texture: about its mean; only the share of
                // photons this light emits depends on it, not the image.)
                let intensity = match texture {
                    Some((t, _)) => intensity.mul_elem(t.mean()),
                    None => *intensity,
                };
                // 2π ∫ falloff(θ) sin θ dθ by the midpoint rule.
                let n = 4096;
                let h = cutoff / n as f32;
                let solid: f32 = (0..n)
                    .map(|k| {
                        let th = (k as f32 + 0.5) * h;
                        spot_falloff(th.cos(), *cutoff, *beam) * th.sin() * h
                    })
                    .sum::<f32>()
                    * 2.0
                    * PI;
                intensity * solid
            }
            Emitter::Directional {
                irradiance, radius, ..
            } => *irradiance * (PI * radius * radius),
            Emitter::Environment(env) => env.power(),
        }
    }

    /// Samples an emitted ray: origin (already offset), direction, and a
    /// weight whose expectation is the emitter's power.
    pub fn emit(&self, rng: &mut Rng) -> (Ray, Rgb) {
        match self {
            Emitter::Mesh {
                tris,
                dist,
                radiance,
                area,
            } => {
                let (i, _) = dist.sample(rng.f32());
                let (p0, e1, e2, n) = tris[i];
                let (b1, b2) = uniform_triangle(rng.f32x2());
                let p = p0 + e1 * b1 + e2 * b2;
                let d = cosine_hemisphere(n, rng.f32x2());
                (Ray::leaving(p, n, d), *radiance * (PI * area))
            }
            Emitter::Sphere {
                center,
                radius,
                inward,
                radiance,
            } => {
                let s = uniform_sphere(rng.f32x2());
                let n = if *inward { -s } else { s };
                let p = *center + s * *radius;
                let d = cosine_hemisphere(n, rng.f32x2());
                (
                    Ray::leaving(p, n, d),
                    *radiance * (PI * 4.0 * PI * radius * radius),
                )
            }
            Emitter::Point {
                position,
                intensity,
            } => {
                let d = uniform_sphere(rng.f32x2());
                (Ray { o: *position, d }, *intensity * (4.0 * PI))
            }
            Emitter::Spot {
                origin,
                axes,
                intensity,
                cos_cutoff,
                cutoff,
                beam,
                texture,
            } => {
                let l = uniform_cone(*cos_cutoff, rng.f32x2());
                let d = (axes[0] * l.x + axes[1] * l.y + axes[2] * l.z).normalize();
                let pdf = 1.0 / (2.0 * PI * (1.0 - cos_cutoff));
                let mut weight = *intensity * (spot_falloff(l.z, *cutoff, *beam) / pdf);
                if let Some((t, uv_factor)) = texture {
                    // Mitsuba's `direction_to_uv` (src/emitters/spot.cpp).
                    let k = 0.5 / (l.z * uv_factor);
                    weight = weight.mul_elem(t.eval((0.5 + k * l.x, 0.5 + k * l.y)));
                }
                (Ray { o: *origin, d }, weight)
            }
            Emitter::Directional {
                direction,
                irradiance,
                center,
                radius,
            } => {
                let (s, t) = direction.basis();
                let (u, v) = rng.f32x2();
                let (r, phi) = (u.sqrt() * radius, 2.0 * PI * v);
                let o = *center - *direction * (2.0 * radius)
                    + s * (r * phi.cos())
                    + t * (r * phi.sin());
                (
                    Ray { o, d: *direction },
                    *irradiance * (PI * radius * radius),
                )
            }
            Emitter::Environment(env) => env.emit(rng),
        }
    }

    /// The largest weight `emit` can return (bounds the photon flux).
    pub fn max_weight(&self) -> f32 {
        match self {
            Emitter::Spot {
                intensity,
                cos_cutoff,
                texture,
                ..
            } => {
                let t = texture.as_ref().map_or(1.0, |(t, _)| t.max());
                intensity.max_elem() * t * 2.0 * PI * (1.0 - cos_cutoff)
            }
            Emitter::Environment(env) => env.max_weight(),
            e => e.power().max_elem(),
        }
    }
}

/// The most power one light may emit: a photon's flux times a kernel's peak
/// (up to about 1e8 at small radii) must stay finite in `f32`.
pub const EMITTED_POWER_LIMIT: f64 = 1e30;

/// The emitter of a light that is not a shape (Mitsuba's point, spot,
/// directional and environment emitters); a directional light and an
/// environment cover the scene's bounding sphere (`center`, `radius`).
pub(super) fn light_emitter(l: &Light, center: Vec3, radius: f32) -> Emitter {
    match l {
        Light::Point {
            position,
            intensity,
        } => Emitter::Point {
            position: *position,
            intensity: *intensity,
        },
        Light::Spot {
            to_world,
            intensity,
            cutoff_angle,
            beam_width,
            texture,
        } => {
            let axes = [
                vec3(1.0, 0.0, 0.0),
                vec3(0.0, 1.0, 0.0),
                vec3(0.0, 0.0, 1.0),
            ]
            .map(|a| to_world.vector(a).normalize());
            Emitter::Spot {
                origin: to_world.point(Vec3::ZERO),
                axes,
                intensity: *intensity,
                cos_cutoff: cutoff_angle.cos(),
                cutoff: *cutoff_angle,
                beam: beam_width.min(*cutoff_angle),
                texture: texture.clone().map(|t| (t, cutoff_angle.tan())),
            }
        }
        Light::Directional {
            direction,
            irradiance,
        } => Emitter::Directional {
            direction: direction.normalize(),
            irradiance: *irradiance,
            center,
            radius,
        },
        Light::Constant { .. } | Light::EnvMap(_) => Emitter::Environment(Arc::new(
            Environment::new(l, center, radius).expect("an environment light"),
        )),
    }
}

/// Refuses an emitter whose power a photon's f32 flux cannot carry;
/// `sources` says what each emitter comes from.
pub(super) fn check_power(emitters: &[Emitter], sources: &[String]) -> Result<(), String> {
    for (e, source) in emitters.iter().zip(sources) {
        let p = e.power().max_elem() as f64;
        if !p.is_finite() || p > EMITTED_POWER_LIMIT {
            return Err(format!(
                "{source} emits {p:.3e} W, beyond what a photon's flux can carry in single \
                 precision (at most {EMITTED_POWER_LIMIT:e}): scale down the scene's units or the light"
            ));
        }
    }
    Ok(())
}
