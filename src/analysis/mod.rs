//! Measuring error against time: comparing images (`compare`), error
//! curves of configurations against a reference (`bench`), the variance and
//! expected error of the average over independent runs (`convergence`,
//! paper Fig. 4), the memoryless demonstration (`demo memoryless`,
//! Appendix G), the plots they draw, and the Mitsuba `path` reference images
//! they measure against (`reference`).

pub mod bench;
pub mod compare;
pub mod convergence;
pub mod demo;
pub mod plot;
pub mod reference;
