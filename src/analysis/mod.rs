//! Measuring error against time: comparing images (`compare`), error
//! curves of configurations against a reference (`bench`), the variance and
//! expected error of the average over independent runs (`convergence`,
//! paper Fig. 4), the memoryless demonstration (`demo memoryless`,
//! Appendix G), and the plots they draw.

pub mod bench;
pub mod compare;
pub mod convergence;
pub mod demo;
pub mod plot;
