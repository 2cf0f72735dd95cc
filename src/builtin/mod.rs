//! The built-in renderer: a direct-visualization photon mapper for a subset
//! of Mitsuba 3's scene format (paper Fig. 3, lines 4–13, one iteration per
//! call).

pub mod math;
pub mod scene;
pub mod mesh;
pub mod xml;
