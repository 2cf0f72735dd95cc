//! Delta (specular) scattering and Fresnel terms with Mitsuba 3's
//! conventions. Directions point away from the surface; `cos_i = wi·n`.

use crate::math::{Vec3, vec3};
use crate::scene::Rgb;

/// Which quantity a path carries: eye paths radiance, photons importance (flux).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Transport {
    Radiance,
    Importance,
}

/// A sampled direction: weight = f·|cos θo| / pdf (pdf in solid angle; for a delta lobe the probability of choosing it), `delta` if a delta lobe was chosen.
#[derive(Clone, Copy, Debug)]
pub struct BsdfSample {
    pub wo: Vec3,
    pub weight: Rgb,
    pub pdf: f32,
    pub delta: bool,
}

/// Mitsuba's `fresnel_diffuse_reflectance(eta)`: the hemispherically
/// averaged Fresnel reflectance of a boundary with relative index `eta`
/// (Egan and Hilgeman's fit for `eta < 1`, d'Eon and Irving's otherwise).
pub fn fresnel_diffuse_reflectance(eta: f32) -> f32 {
    let inv = 1.0 / eta;
    if eta < 1.0 {
        0.0636 * inv + eta * (eta * -1.4399 + 0.7099) + 0.6681
    } else {
        // Horner in 1/eta: 0.919317 − 3.4793 x + 6.75335 x² − 7.80989 x³ + 4.98554 x⁴ − 1.36881 x⁵
        let c = [0.919317, -3.4793, 6.75335, -7.80989, 4.98554, -1.36881f32];
        c.iter().rev().fold(0.0, |acc, &k| acc * inv + k)
    }
}

/// Fresnel reflectance of a smooth dielectric boundary with relative index
/// `eta` = inside/outside, for the cosine `cos_i` of the incident direction
/// with the normal (positive: arriving from outside). Returns
/// `(R, cos_t, eta_ti)` where `cos_t` is the signed cosine of the refracted
/// direction and `eta_ti` = (index on the incident side)/(index on the
/// transmitted side).
pub fn fresnel_dielectric(cos_i: f32, eta: f32) -> (f32, f32, f32) {
    let outside = cos_i >= 0.0;
    let eta_it = if outside { eta } else { 1.0 / eta };
    let eta_ti = 1.0 / eta_it;
    let ci = cos_i.abs();
    let sin2_t = eta_ti * eta_ti * (1.0 - ci * ci).max(0.0);
    if sin2_t >= 1.0 {
        return (1.0, 0.0, eta_ti);
    }
    let ct = (1.0 - sin2_t).sqrt();
    let rs = (ci - eta_it * ct) / (ci + eta_it * ct);
    let rp = (eta_it * ci - ct) / (eta_it * ci + ct);
    let r = 0.5 * (rs * rs + rp * rp);
    (r, if outside { -ct } else { ct }, eta_ti)
}

/// Fresnel reflectance of a conductor with complex index `eta + i k`
/// (per channel), unpolarised, for `cos_i` in (0, 1].
pub fn fresnel_conductor(cos_i: f32, eta: Rgb, k: Rgb) -> Rgb {
    let one = |eta: f32, k: f32| -> f32 {
        let c2 = cos_i * cos_i;
        let s2 = 1.0 - c2;
        let (e2, k2) = (eta * eta, k * k);
        let t0 = e2 - k2 - s2;
        let a2b2 = (t0 * t0 + 4.0 * e2 * k2).sqrt();
        let a = (0.5 * (a2b2 + t0)).max(0.0).sqrt();
        let t1 = a2b2 + c2;
        let t2 = 2.0 * cos_i * a;
        let rs = (t1 - t2) / (t1 + t2);
        let t3 = c2 * a2b2 + s2 * s2;
        let t4 = t2 * s2;
        let rp = rs * (t3 - t4) / (t3 + t4);
        0.5 * (rp + rs)
    };
    vec3(one(eta.x, k.x), one(eta.y, k.y), one(eta.z, k.z))
}

pub fn reflect(wi: Vec3, n: Vec3) -> Vec3 {
    n * (2.0 * wi.dot(n)) - wi
}

/// Refracted direction for `wi` with signed `cos_t` and `eta_ti` from
/// [`fresnel_dielectric`].
pub fn refract(wi: Vec3, n: Vec3, cos_t: f32, eta_ti: f32) -> Vec3 {
    n * (eta_ti * wi.dot(n) + cos_t) - wi * eta_ti
}

/// Reflectance of a thin sheet, including the light bouncing inside it
/// (Mitsuba `thindielectric`): R' = R + T²R/(1 − R²).
pub fn thin_reflectance(cos_i: f32, eta: f32) -> f32 {
    let (r, ..) = fresnel_dielectric(cos_i.abs(), eta);
    if r < 1.0 {
        r + (1.0 - r) * (1.0 - r) * r / (1.0 - r * r)
    } else {
        1.0
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn dielectric_fresnel_matches_known_values() {
        // Normal incidence: ((n−1)/(n+1))² = 0.04 for n = 1.5, from either side.
        assert!((fresnel_dielectric(1.0, 1.5).0 - 0.04).abs() < 1e-6);
        assert!((fresnel_dielectric(-1.0, 1.5).0 - 0.04).abs() < 1e-6);
        // Total internal reflection beyond the critical angle inside glass.
        let crit = (1.0f32 / 1.5).asin();
        assert_eq!(fresnel_dielectric(-(crit + 0.01).cos(), 1.5).0, 1.0);
        // Brewster angle: p-polarised reflectance vanishes, R = rs²/2.
        let b = 1.5f32.atan();
        let (r, ..) = fresnel_dielectric(b.cos(), 1.5);
        assert!((r - 0.0739).abs() < 1e-3, "{r}");
    }

    #[test]
    fn refraction_obeys_snell() {
        let n = vec3(0.0, 0.0, 1.0);
        let th = 0.6f32;
        let wi = vec3(th.sin(), 0.0, th.cos());
        let (_, ct, eta_ti) = fresnel_dielectric(wi.dot(n), 1.5);
        let wt = refract(wi, n, ct, eta_ti);
        assert!((wt.length() - 1.0).abs() < 1e-5);
        assert!((th.sin() - 1.5 * wt.x.abs()).abs() < 1e-5);
        assert!(wt.z < 0.0);
        assert!((reflect(wi, n) - vec3(-th.sin(), 0.0, th.cos())).length() < 1e-6);
    }

    #[test]
    fn conductor_fresnel_limits() {
        // k = 0 reduces to the dielectric formula.
        let r = fresnel_conductor(0.7, Vec3::splat(1.5), Vec3::ZERO);
        assert!((r.x - fresnel_dielectric(0.7, 1.5).0).abs() < 1e-5);
        // Huge k is a perfect mirror.
        assert!(fresnel_conductor(0.3, Vec3::splat(1.0), Vec3::splat(1e4)).x > 0.999);
    }
}
