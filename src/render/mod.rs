//! The built-in renderer: a direct-visualization photon mapper (paper Fig. 3,
//! lines 4–13, one iteration per call) over the scene description of
//! [`crate::scene`]. It depends on the scene types, never the other way; the
//! driver reaches it only through `backend::builtin`.
//!
//! * [`world`]: the scene prepared for rendering (primitives, lights, camera).
//! * [`bvh`]: rays and the 4-wide bounding volume hierarchy.
//! * [`bsdf`]: Fresnel terms, reflection and refraction.
//! * [`sampling`]: random numbers and warps.
//! * [`integrator`]: one iteration: eye pass, visible-point grid, photon pass.

pub mod bsdf;
pub mod bvh;
pub mod integrator;
pub mod sampling;
pub mod world;

pub use integrator::{Cancelled, IterationParams, Stats, process_cpu_seconds, render};
