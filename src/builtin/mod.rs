//! The built-in renderer: a direct-visualization photon mapper for a subset
//! of Mitsuba 3's scene format (paper Fig. 3, lines 4–13, one iteration per
//! call).

pub mod bsdf;
pub mod geometry;
pub mod math;
pub mod mesh;
pub mod render;
pub mod sampling;
pub mod scene;
pub mod world;
pub mod xml;
