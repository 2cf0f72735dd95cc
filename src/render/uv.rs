//! Texture coordinates at hits, as Mitsuba 3 has them: interpolated
//! per-vertex uvs of meshes (barycentric (b1, b2) for a mesh without them),
//! the disk's polar (r, φ/2π) of the interpolated object-space point, and
//! the sphere's (φ/2π, θ/π) of the direction from its centre (φ from +x
//! towards +y, θ from +z). Built only for shapes whose BSDF is textured
//! or perturbed ([`crate::scene::Bsdf::needs_uv`]), so other scenes never
//! compute one.
//!
//! The same for mesh attributes (Mitsuba's `shape.eval_attribute`, read by
//! `mesh_attribute` textures): a PLY's vertex colours interpolated with the
//! hit's barycentrics, or its face colour; built only for shapes whose BSDF
//! reads one.

use crate::math::{Vec3, vec3};
use crate::scene::{Axes, Mesh, MeshAttribute, Rgb};
use std::f32::consts::{FRAC_1_PI, PI};

/// How a shape's hits get their uv.
pub enum UvMap {
    /// Per triangle, its corners' uvs; `polar`: they are the disk's
    /// object-space (x, y), turned into (r, φ/2π) at the hit.
    Corners {
        uvs: Vec<[[f32; 2]; 3]>,
        polar: bool,
    },
    /// A mesh without uvs: the hit's barycentric (b1, b2).
    Barycentric,
    /// A sphere: Mitsuba's uv of the object-space direction, whose world
    /// axes are `axes`.
    Sphere { center: Vec3, axes: Axes },
}

impl UvMap {
    /// The map of a mesh's triangles.
    pub fn of_mesh(m: &Mesh) -> UvMap {
        match &m.uvs {
            Some(uv) => UvMap::Corners {
                uvs: m
                    .triangles
                    .iter()
                    .map(|t| t.map(|i| uv[i as usize]))
                    .collect(),
                polar: m.polar_uv,
            },
            None => UvMap::Barycentric,
        }
    }

    /// The uv at barycentric (`b1`, `b2`) of triangle `index`, or (for a
    /// sphere) at point `p`. Out of line: [`super::world::World::surface`]
    /// stays as small as it was for untextured shapes.
    #[inline(never)]
    pub fn at(&self, index: u32, b1: f32, b2: f32, p: Vec3) -> (f32, f32) {
        match self {
            UvMap::Barycentric => (b1, b2),
            UvMap::Corners { uvs, polar } => {
                let [a, b, c] = uvs[index as usize];
                let b0 = 1.0 - b1 - b2;
                let u = a[0] * b0 + b[0] * b1 + c[0] * b2;
                let v = a[1] * b0 + b[1] * b1 + c[1] * b2;
                if *polar { polar_uv(u, v) } else { (u, v) }
            }
            UvMap::Sphere { center, axes } => {
                let d = object_offset(p - *center, axes).normalize();
                let theta = d.z.clamp(-1.0, 1.0).acos();
                let mut phi = d.y.atan2(d.x);
                if phi < 0.0 {
                    phi += 2.0 * PI;
                }
                (phi * (0.5 * FRAC_1_PI), theta * FRAC_1_PI)
            }
        }
    }
}

/// World offset `d` from a sphere's centre in its object axes (`d` itself,
/// to the bit, for [`crate::scene::WORLD_AXES`]).
pub fn object_offset(d: Vec3, [x, y, z]: &Axes) -> Vec3 {
    vec3(d.dot(*x), d.dot(*y), d.dot(*z))
}

/// A shape's mesh attribute at hits.
pub enum AttrMap {
    /// Per triangle, its corners' vertex colours.
    Vertex(Vec<[Rgb; 3]>),
    /// Per triangle, its face colour.
    Face(Vec<Rgb>),
}

impl AttrMap {
    /// The map of attribute `a` of a mesh, if the mesh has it (the loader
    /// checks that it does).
    pub fn of_mesh(m: &Mesh, a: MeshAttribute) -> Option<AttrMap> {
        Some(match a {
            MeshAttribute::VertexColor => {
                let c = m.vertex_colors.as_ref()?;
                AttrMap::Vertex(
                    m.triangles
                        .iter()
                        .map(|t| t.map(|i| c[i as usize]))
                        .collect(),
                )
            }
            MeshAttribute::FaceColor => AttrMap::Face(m.face_colors.clone()?),
        })
    }

    /// The attribute at barycentric (`b1`, `b2`) of triangle `index`.
    #[inline(never)]
    pub fn at(&self, index: u32, b1: f32, b2: f32) -> Rgb {
        match self {
            AttrMap::Vertex(c) => {
                let [a, b, c] = c[index as usize];
                a * (1.0 - b1 - b2) + b * b1 + c * b2
            }
            AttrMap::Face(c) => c[index as usize],
        }
    }
}

/// Mitsuba's disk uv of object-space (x, y): (r, φ/2π) with φ in [0, 2π).
fn polar_uv(x: f32, y: f32) -> (f32, f32) {
    let r = (x * x + y * y).sqrt();
    let mut v = y.atan2(x) * (0.5 * FRAC_1_PI);
    if v < 0.0 {
        v += 1.0;
    }
    (r, v)
}

#[cfg(test)]
#[path = "uv_tests.rs"]
mod tests;
