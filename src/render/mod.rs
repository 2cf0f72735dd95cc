//! The built-in renderer: a direct-visualization photon mapper (paper Fig. 3,
//! lines 4–13, one iteration per call) over the scene description of
//! [`crate::scene`]. It depends on the scene types, never the other way; the
//! driver reaches it only through `backend::builtin`.
//!
//! * [`world`]: the scene prepared for rendering (primitives, lights, camera).
//! * [`emitter`]: the lights as photon sources, with their power.
//! * [`environment`]: Mitsuba's `constant` and `envmap` at infinity: lookup and photons.
//! * [`uv`]: texture coordinates at hits, for textured shapes.
//! * [`bvh`]: rays and the 4-wide bounding volume hierarchy.
//! * [`bsdf`]: Fresnel terms, reflection and refraction.
//! * [`microfacet`]: the shared microfacet model (Beckmann and GGX) and the rough conductor.
//! * [`rough_dielectric`]: Mitsuba's `roughdielectric`.
//! * [`plastic`], [`rough_plastic`]: Mitsuba's `plastic` and `roughplastic`.
//! * `lobe`: the glossy BSDFs at a hit, and where eye paths stop on them.
//! * `glossy`: visible points on glossy surfaces and their splat (Fig. 9).
//! * [`sampling`]: random numbers and warps.
//! * `scatter`: the interaction at a hit: the lobe taken, gathered or sampled.
//! * `compose`: blends and masks: the per-hit choice of a nested BSDF.
//! * [`integrator`]: one iteration: eye pass, then the photon pass.
//! * `eye`: the eye pass: visible points and the emission seen on the way.
//! * `footprint`: ray differentials carried along eye paths (`--radius-mode footprint`).
//! * `local`: local reference radii (`--radius-mode knn|footprint`): photons kept and gathered.
//! * `kdtree`: the k-d tree of kept photons: k-th nearest and range queries.
//! * [`boundary`]: visible points near walls: the share of the kernel they can gather from.
//! * [`grid`]: the visible points in a hashed grid, and its SIMD query.
//! * [`splat`]: the kernel weight and the splatting of photon hits.
//!
//! `unsafe` code lives only in `bvh` and `grid`, each block with its SAFETY
//! comment.

pub mod boundary;
pub mod bsdf;
#[cfg(test)]
mod bsdf_tests;
pub mod bvh;
mod compose;
mod emission_mask;
pub mod emitter;
pub mod environment;
mod eye;
mod footprint;
mod glossy;
mod grid;
pub mod integrator;
mod kdtree;
mod lobe;
mod local;
pub mod medium;
pub mod microfacet;
pub mod perturb;
pub mod plastic;
pub mod rough_dielectric;
pub mod rough_plastic;
pub mod sampling;
mod scatter;
#[cfg(test)]
mod shape_tests;
pub mod sobol;
mod splat;
mod tri4;
pub mod uv;
mod volume;
pub mod world;

pub use integrator::{Cancelled, EyeSampler, IterationParams, Stats, render};
pub use lobe::DEFAULT_GLOSSY_THRESHOLD;
pub use local::{LocalRadii, Radii, Reference};
