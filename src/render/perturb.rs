//! Perturbed shading normals at hits: Mitsuba 3.9.1's `normalmap` and
//! `bumpmap` (src/bsdfs/normalmap.cpp, bumpmap.cpp) and the surface
//! derivatives dp/du, dp/dv they need, built only for shapes whose BSDF
//! has one ([`crate::scene::Bsdf::perturb`]).
//!
//! * dp/du, dp/dv of a mesh triangle as src/render/mesh.cpp: from its
//!   corners' uvs (`det = Δuv0.x Δuv1.y − Δuv0.y Δuv1.x`), the edges p1 − p0
//!   and p2 − p0 without uvs, Mitsuba's `coordinate_system(n)` where the uvs
//!   are degenerate; of the sphere as src/shapes/sphere.cpp
//!   (`2π r (−y, x, 0)` and `π r (z cos φ, z sin φ, −sin θ)` at the unit
//!   direction (x, y, z) from the centre).
//! * The shading frame (interaction.h `initialize_sh_frame`): `n` the
//!   (interpolated) shading normal, `s` dp/du made orthogonal to it,
//!   `t = n × s`.
//! * `normalmap`: the local normal `2 c − 1` of the texture at uv in that
//!   frame; `bumpmap`: `n = dp/du' × dp/dv'` with `dp/du' = dp/du + n (s_h
//!   ∂h/∂u − n·dp/du)` (`s_h` the scale, `h` the luminance), turned to the
//!   geometric normal's side.
//! * `flip_invalid_normals`: where the incident direction is below the
//!   perturbed normal (its local z and their dot product of opposite sign),
//!   the normal's tangential part is negated.
//!
//! The perturbed normal is the hit's shading normal
//! ([`super::world::SurfacePoint::ns`]); the renderer's shading-normal
//! handling does the rest. Mitsuba's shadowing term
//! (`use_shadowing_function`) is not applied.

use std::f32::consts::PI;
use std::sync::Arc;

use super::uv::object_offset;
use crate::math::{Vec3, vec3};
use crate::scene::{Axes, Mesh, NormalPerturb};

/// Where a shape's dp/du and dp/dv come from.
enum Tangents {
    /// Per triangle, (dp/du, dp/dv) in world space.
    Triangles(Vec<[Vec3; 2]>),
    /// A sphere with its object axes.
    Sphere {
        center: Vec3,
        radius: f32,
        axes: Axes,
    },
}

/// A shape's normal perturbation, ready to evaluate at hits.
pub struct Perturbation {
    perturb: Arc<NormalPerturb>,
    tangents: Tangents,
}

/// Mitsuba's dp/du and dp/dv of a triangle with corners `p` and uvs `uv`
/// (src/render/mesh.cpp `compute_surface_interaction`); `n` is the
/// geometric normal, for degenerate uvs.
pub fn triangle_tangents(p: [Vec3; 3], uv: Option<[[f32; 2]; 3]>, n: Vec3) -> [Vec3; 2] {
    let (dp0, dp1) = (p[1] - p[0], p[2] - p[0]);
    let Some([a, b, c]) = uv else {
        return [dp0, dp1];
    };
    let duv0 = [b[0] - a[0], b[1] - a[1]];
    let duv1 = [c[0] - a[0], c[1] - a[1]];
    let det = duv0[0] * duv1[1] - duv0[1] * duv1[0];
    if det == 0.0 {
        let (s, t) = n.basis();
        return [s, t];
    }
    let inv = 1.0 / det;
    [
        (dp0 * duv1[1] - dp1 * duv0[1]) * inv,
        (dp1 * duv0[0] - dp0 * duv1[0]) * inv,
    ]
}

impl Perturbation {
    /// For a world-space mesh (`flip`: its normals are flipped).
    pub fn of_mesh(m: &Mesh, flip: bool, perturb: Arc<NormalPerturb>) -> Perturbation {
        let tris = m
            .triangles
            .iter()
            .map(|t| {
                let p = t.map(|i| m.positions[i as usize]);
                let uv = m.uvs.as_ref().map(|uv| t.map(|i| uv[i as usize]));
                let mut n = (p[1] - p[0]).cross(p[2] - p[0]).normalize();
                if flip {
                    n = -n;
                }
                triangle_tangents(p, uv, n)
            })
            .collect();
        Perturbation {
            perturb,
            tangents: Tangents::Triangles(tris),
        }
    }

    pub fn of_sphere(
        center: Vec3,
        radius: f32,
        axes: Axes,
        perturb: Arc<NormalPerturb>,
    ) -> Perturbation {
        Perturbation {
            perturb,
            tangents: Tangents::Sphere {
                center,
                radius,
                axes,
            },
        }
    }

    /// dp/du and dp/dv at point `p` of triangle `index`.
    fn tangents(&self, index: u32, p: Vec3) -> [Vec3; 2] {
        match &self.tangents {
            Tangents::Triangles(t) => t[index as usize],
            Tangents::Sphere {
                center,
                radius,
                axes: axes @ [x, y, z],
            } => {
                let local = object_offset(p - *center, axes) / *radius;
                sphere_tangents(local, *radius).map(|t| *x * t.x + *y * t.y + *z * t.z)
            }
        }
    }

    /// The perturbed shading normal at a hit: point `p` of triangle
    /// `index` (0 on a sphere), geometric normal `ng`, shading normal `ns`
    /// (both as Mitsuba's `si.n`, `si.sh_frame.n`), `uv`, `wi` towards
    /// where the path came from. Out of line, as [`super::uv::UvMap::at`].
    #[inline(never)]
    #[allow(clippy::too_many_arguments)]
    pub fn normal(
        &self,
        index: u32,
        p: Vec3,
        ng: Vec3,
        ns: Vec3,
        uv: (f32, f32),
        wi: Vec3,
    ) -> Vec3 {
        let [dp_du, dp_dv] = self.tangents(index, p);
        let (n, flip) = match &*self.perturb {
            NormalPerturb::NormalMap {
                normals,
                flip_invalid_normals,
            } => {
                let (s, t) = shading_tangents(ns, dp_du);
                let l = normals.eval(uv) * 2.0 - Vec3::ONE;
                (s * l.x + t * l.y + ns * l.z, *flip_invalid_normals)
            }
            NormalPerturb::BumpMap {
                height,
                scale,
                flip_invalid_normals,
            } => {
                let (gu, gv) = height.grad1(uv);
                let du = dp_du + ns * (scale * gu - ns.dot(dp_du));
                let dv = dp_dv + ns * (scale * gv - ns.dot(dp_dv));
                let n = du.cross(dv);
                (if n.dot(ng) < 0.0 { -n } else { n }, *flip_invalid_normals)
            }
        };
        let mut n = n.normalize();
        if flip && wi.dot(ns) * wi.dot(n) <= 0.0 {
            // (−x, −y, z) in the shading frame: a half turn about `ns`.
            n = ns * (2.0 * n.dot(ns)) - n;
        }
        n
    }
}

/// The shading frame's tangents (interaction.h `initialize_sh_frame`):
/// dp/du made orthogonal to `n`, or Mitsuba's `coordinate_system(n)` if
/// dp/du is zero.
fn shading_tangents(n: Vec3, dp_du: Vec3) -> (Vec3, Vec3) {
    if dp_du == Vec3::ZERO {
        return n.basis();
    }
    let s = (dp_du - n * n.dot(dp_du)).normalize();
    (s, n.cross(s))
}

/// The sphere's dp/du, dp/dv at unit direction `d` from its centre.
fn sphere_tangents(d: Vec3, radius: f32) -> [Vec3; 2] {
    let dp_du = vec3(-d.y, d.x, 0.0) * (2.0 * PI * radius);
    let rd = (d.x * d.x + d.y * d.y).sqrt();
    let dp_dv = if rd == 0.0 {
        vec3(1.0, 0.0, 0.0)
    } else {
        vec3(d.z * d.x / rd, d.z * d.y / rd, -rd)
    } * (PI * radius);
    [dp_du, dp_dv]
}

#[cfg(test)]
#[path = "perturb_tests.rs"]
mod tests;
