//! Pixel footprints carried along eye paths with ray differentials
//! (Igehy 1999), for `--radius-mode footprint` (paper Sec. 4.3: "a local
//! reference radius r1(x) can be computed per eye ray by back-projecting
//! the pixel footprint. Ray differentials can be used to include
//! reflections and refractions").
//!
//! A [`Differential`] holds how the ray's origin and direction change
//! from one pixel to the next along x and y. It starts from the camera's
//! rays through the neighbouring pixels (any camera model, same lens
//! sample), moves to each hit on the plane tangent there
//! ([`Differential::transfer`]), and turns with the ray at delta
//! reflections and refractions, including the change of the surface normal
//! across the footprint on curved surfaces ([`Differential::redirect`]).
//! For refraction, with `c_i = −d·n` and `c_t = −t·n` (n facing the
//! incoming ray), the refracted direction is `t = η d + μ n` with
//! `μ = η c_i − c_t`, so
//!
//! `dt = η dd + μ dn + (η − η² c_i / c_t) dc_i n`,  `dc_i = −(dd·n + d·dn)`,
//!
//! and for reflection `r = d + 2 c_i n`, `dr = dd + 2 (dc_i n + c_i dn)`.
//! The relative index η is read off the two directions (the ratio of their
//! tangential parts), so every delta lobe (glass, thin glass, a sampled
//! sharp lobe) is handled alike; at exactly normal incidence, where that
//! ratio is undefined, η = 1 is taken.
//!
//! The footprint radius at a visible point is `pixels · sqrt(|dp/dx × dp/dy|)`:
//! `pixels` pixel widths of the parallelogram the pixel covers there.

use super::bvh::{Hit, Prim, Ray};
use super::world::{SurfacePoint, World};
use crate::math::Vec3;

/// How a ray changes across one pixel: origin and direction derivatives
/// along the image's x and y.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(super) struct Differential {
    pub(super) dpdx: Vec3,
    pub(super) dpdy: Vec3,
    pub(super) dddx: Vec3,
    pub(super) dddy: Vec3,
}

impl Differential {
    /// From a primary ray and the rays one pixel to the right and one
    /// down (the same lens sample), all with unit directions.
    pub(super) fn of_camera(ray: &Ray, right: &Ray, down: &Ray) -> Differential {
        Differential {
            dpdx: right.o - ray.o,
            dpdy: down.o - ray.o,
            dddx: right.d - ray.d,
            dddy: down.d - ray.d,
        }
    }

    /// Moves the footprint along the unit direction `d` by `t`, onto the
    /// plane through the hit with normal `n` (Igehy's transfer: each
    /// neighbouring ray meets that plane at its own distance).
    pub(super) fn transfer(&mut self, d: Vec3, t: f32, n: Vec3) {
        let dn = d.dot(n);
        for (dp, dd) in [(&mut self.dpdx, self.dddx), (&mut self.dpdy, self.dddy)] {
            let moved = *dp + dd * t;
            let dt = if dn.abs() > 1e-6 {
                -moved.dot(n) / dn
            } else {
                0.0
            };
            *dp = moved + d * dt;
        }
    }

    /// Moves the footprint along the unit direction `d` by `t` in a medium:
    /// its cross-section perpendicular to the ray there.
    pub(super) fn advance(&mut self, d: Vec3, t: f32) {
        for (dp, dd) in [(&mut self.dpdx, self.dddx), (&mut self.dpdy, self.dddy)] {
            let moved = *dp + dd * t;
            *dp = moved - d * moved.dot(d);
        }
    }

    /// Turns the direction differentials where a ray of unit direction `d`
    /// leaves along `out` after a delta interaction at a surface with unit
    /// shading normal `n` (either side), which changes by `dndx`, `dndy`
    /// across the footprint (zero on flat surfaces).
    pub(super) fn redirect(&mut self, d: Vec3, out: Vec3, n: Vec3, dndx: Vec3, dndy: Vec3) {
        let (n, dndx, dndy) = if d.dot(n) > 0.0 {
            (-n, -dndx, -dndy)
        } else {
            (n, dndx, dndy)
        };
        let ci = -d.dot(n);
        let reflected = out.dot(n) > 0.0;
        let ct = -out.dot(n);
        let eta = {
            let (dt, ot) = ((d + n * ci).length(), (out + n * ct).length());
            if dt > 1e-5 { ot / dt } else { 1.0 }
        };
        for (dd, dn) in [(&mut self.dddx, dndx), (&mut self.dddy, dndy)] {
            let dci = -(dd.dot(n) + d.dot(dn));
            *dd = if reflected {
                *dd + (n * dci + dn * ci) * 2.0
            } else if ct > 1e-6 {
                let mu = eta * ci - ct;
                *dd * eta + dn * mu + n * ((eta - eta * eta * ci / ct) * dci)
            } else {
                *dd
            };
        }
    }

    /// The footprint radius: `pixels` widths of the pixel's parallelogram
    /// (`sqrt` of its area); 0 where it is degenerate or not finite.
    pub(super) fn radius(&self, pixels: f32) -> f32 {
        let r = pixels * self.dpdx.cross(self.dpdy).length().sqrt();
        if r.is_finite() { r } else { 0.0 }
    }
}

/// How the shading normal at `sp` (where `hit` met the surface) changes
/// across a small displacement `dp` in the surface: exact on spheres, from
/// the interpolated vertex normals on smooth meshes, zero on flat triangles
/// (a bump or normal map's own change is left out).
pub(super) fn normal_change(world: &World, hit: &Hit, sp: &SurfacePoint, dp: Vec3) -> Vec3 {
    match world.bvh.prims[hit.prim as usize] {
        Prim::Sphere { center, radius, .. } => {
            let sign = sp.ns.dot(sp.p - center).signum();
            dp * (sign / radius)
        }
        Prim::Triangle {
            e1,
            e2,
            index,
            shape,
            ..
        } => {
            let Some(normals) = &world.shapes[shape as usize].normals else {
                return Vec3::ZERO;
            };
            let [a, b, c] = normals[index as usize];
            // dp = e1 db1 + e2 db2, solved in the triangle's plane.
            let (g11, g12, g22) = (e1.dot(e1), e1.dot(e2), e2.dot(e2));
            let det = g11 * g22 - g12 * g12;
            if det.abs() <= f32::MIN_POSITIVE {
                return Vec3::ZERO;
            }
            let (r1, r2) = (e1.dot(dp), e2.dot(dp));
            let db1 = (g22 * r1 - g12 * r2) / det;
            let db2 = (g11 * r2 - g12 * r1) / det;
            let s = a * (1.0 - hit.b1 - hit.b2) + b * hit.b1 + c * hit.b2;
            let len = s.length();
            if len <= 0.0 {
                return Vec3::ZERO;
            }
            let unit = s * (1.0 / len);
            let ds = (b - a) * db1 + (c - a) * db2;
            let change = (ds - unit * unit.dot(ds)) * (1.0 / len);
            change * sp.ns.dot(unit).signum()
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::math::vec3;

    /// Reflection or refraction (`eta` = n_outside / n_inside for a ray
    /// entering) of unit `d` at unit normal `n` facing the ray.
    fn bend(d: Vec3, n: Vec3, eta: Option<f32>) -> Vec3 {
        let ci = -d.dot(n);
        match eta {
            None => d + n * (2.0 * ci),
            Some(e) => {
                let ct = (1.0 - e * e * (1.0 - ci * ci)).sqrt();
                d * e + n * (e * ci - ct)
            }
        }
    }

    /// A ray from `o` along `d` to a sphere (centre 0, radius 1), bent
    /// there, and on to the plane z = -3: where it lands.
    fn through_sphere(o: Vec3, d: Vec3, eta: Option<f32>) -> (Vec3, f32, Vec3, Vec3) {
        let b = o.dot(d);
        let t = -b - (b * b - (o.length_squared() - 1.0)).sqrt();
        let p = o + d * t;
        let n = p.normalize();
        let out = bend(d, n, eta);
        let s = (-3.0 - p.z) / out.z;
        (p + out * s, t, n, out)
    }

    /// The differential of a ray bent by a curved surface matches finite
    /// differences of exactly traced neighbouring rays, for reflection
    /// off the sphere and refraction into it.
    #[test]
    fn differentials_match_traced_neighbours() {
        for eta in [None, Some(1.0 / 1.5)] {
            let o = vec3(0.05, 0.02, 5.0);
            let d = vec3(0.02, 0.03, -1.0).normalize();
            let eps = 1e-3;
            let dx = vec3(eps, 0.0, 0.0);
            let right = (d + dx).normalize();
            let mut diff =
                Differential::of_camera(&Ray { o, d }, &Ray { o, d: right }, &Ray { o, d });
            let (land, t, n, out) = through_sphere(o, d, eta);
            let (land_x, ..) = through_sphere(o, right, eta);
            diff.transfer(d, t, n);
            // On the unit sphere the normal changes as the position does.
            diff.redirect(d, out, n, diff.dpdx, diff.dpdy);
            let s = (-3.0 - (o + d * t).z) / out.z;
            diff.transfer(out, s, vec3(0.0, 0.0, 1.0));
            let fd = land_x - land;
            let err = (diff.dpdx - fd).length() / fd.length();
            assert!(
                err < 0.02,
                "{eta:?}: differential {:?} vs traced {fd:?}",
                diff.dpdx
            );
        }
    }

    /// A flat mirror does not change how fast the footprint grows: after
    /// it, the footprint is the one of the same path length unfolded.
    #[test]
    fn flat_mirror_keeps_the_spread() {
        let (o, d) = (Vec3::ZERO, vec3(0.0, 0.0, -1.0));
        let ray = |dx: f32, dy: f32| Ray {
            o,
            d: vec3(dx, dy, -1.0).normalize(),
        };
        let start = Differential::of_camera(&ray(0.0, 0.0), &ray(1e-3, 0.0), &ray(0.0, 1e-3));
        let mut direct = start;
        direct.transfer(d, 5.0, vec3(0.0, 0.0, 1.0));
        let mut mirrored = start;
        let up = vec3(0.0, 0.0, 1.0);
        mirrored.transfer(d, 2.0, up);
        mirrored.redirect(d, -d, up, Vec3::ZERO, Vec3::ZERO);
        mirrored.transfer(-d, 3.0, -up);
        let (a, b) = (direct.radius(1.0), mirrored.radius(1.0));
        assert!((a - b).abs() < 1e-4 * a, "{a} vs {b}");
        assert!((a - 5e-3).abs() < 1e-5, "{a}");
        let mut fog = start;
        fog.advance(d, 5.0);
        assert!((fog.radius(2.0) - 2.0 * a).abs() < 1e-4 * a);
    }
}
