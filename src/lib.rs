//! ppm-drive: memoryless progressive photon mapping as a driver around any
//! photon mapper (Knaus & Zwicker, "Progressive Photon Mapping: A
//! Probabilistic Approach", ACM TOG 2011).
//!
//! Iteration i is an ordinary photon-mapping render at the global radius of
//! Eq. 15/16 with its own seed; the average of N such renders converges to the
//! exact image (Sec. 4). The crate is laid out by what each module owns:
//!
//! * [`schedule`] and [`special`]: radii and predicted convergence (Eqs. 12–20),
//!   and the table `ppm-drive schedule` prints.
//! * [`seed`]: seeds from (master seed, iteration, stream).
//! * [`backend`]: the one renderer interface and the backends (`command`,
//!   `builtin`, `povray`, `mitsuba`).
//! * [`scene`]: the scene description and its Mitsuba 3 XML loader.
//! * [`render`]: the built-in photon mapper, over [`scene`].
//! * [`math`]: vectors and transforms, shared by the two.
//! * [`os`]: process groups and CPU time (the libc calls).
//! * [`accum`]: the constant-memory average and accumulator files.
//! * [`image`]: EXR/PNG input and output.
//! * [`run`]: the driver (start and resume, worker pool, per-iteration
//!   verdicts, checkpoints, output files, budget, progress, report, summary).
//! * [`merge`]: combining partial accumulators of a distributed run, and the
//!   `merge` command.
//! * [`slurm`]: a run as a Slurm job array (`slurm`, `slurm-status`).
//! * [`doctor`]: which backends can run here.
//! * [`cli`]: the command line, turned into validated configurations.

pub mod accum;
pub mod analysis;
pub mod backend;
pub mod cli;
pub mod doctor;
pub mod error;
pub mod fsutil;
pub mod image;
pub mod kernel;
pub mod math;
pub mod merge;
pub mod os;
pub mod render;
pub mod run;
pub mod scene;
pub mod schedule;
pub mod seed;
pub mod slurm;
pub mod special;
