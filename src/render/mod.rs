//! The built-in renderer: a direct-visualization photon mapper (paper Fig. 3,
//! lines 4–13, one iteration per call) over the scene description of
//! [`crate::scene`]. It depends on the scene types, never the other way; the
//! driver reaches it only through `backend::builtin`.
//!
//! * [`world`]: the scene prepared for rendering (primitives, lights, camera).
//! * [`uv`]: texture coordinates at hits, for textured shapes.
//! * [`bvh`]: rays and the 4-wide bounding volume hierarchy.
//! * [`bsdf`]: Fresnel terms, reflection and refraction.
//! * [`microfacet`]: the rough conductor (Beckmann and GGX microfacets).
//! * [`sampling`]: random numbers and warps.
//! * [`integrator`]: one iteration: eye pass, then the photon pass.
//! * [`grid`]: the visible points in a hashed grid, and its SIMD query.
//! * [`splat`]: the kernel weight and the splatting of photon hits.
//!
//! `unsafe` code lives only in `bvh` and `grid`, each block with its SAFETY
//! comment.

pub mod bsdf;
pub mod bvh;
mod grid;
pub mod integrator;
pub mod microfacet;
pub mod sampling;
mod splat;
pub mod uv;
pub mod world;

pub use integrator::{Cancelled, IterationParams, Stats, render};
