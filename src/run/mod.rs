//! The driver of paper Fig. 3/Fig. 13: hands iterations to a backend, checks
//! and averages their images in constant memory, stops on a count or a time
//! budget, checkpoints, resumes, and reports.
//!
//! Iteration i is rendered at the global radius of Eq. 15/16 (Eq. 20 for
//! volumes) with seed `iteration_seed(master, i)`, so iterations are
//! independent and may run `--jobs` at a time in any order; the average does
//! not depend on the order beyond floating-point summation.
//!
//! This file holds the entry point [`render`], the `Run` object (the state
//! of one session: the average, the run state, the counters) and its event
//! loop. Starting a run is in `start`, the worker threads in `pool`, the
//! verdict on each finished iteration and the checkpoint rule in `verdict`,
//! the files a run writes in `outputs`, `--photons auto`'s pilot in `pilot`.

pub mod budget;
pub mod config;
mod outputs;
pub mod pilot;
mod pool;
pub mod progress;
pub mod report;
mod start;
pub mod state;
mod verdict;

pub use outputs::{load_accumulator, save_accumulator, write_images};
pub use start::run_identity;
pub use verdict::check_image;

use crate::accum::Accumulator;
use crate::backend::Backend;
use crate::error::DriveError;
use crate::schedule::{self, Dim};
use budget::Clock;
use config::RenderConfig;
use pool::{CancelWhy, Finished, Pool};
use progress::Progress;
use start::{IterationPlan, Start};
use state::{RunState, Status};
use std::path::PathBuf;
use std::sync::atomic::AtomicBool;
use std::sync::mpsc::{Receiver, RecvTimeoutError};
use std::time::{Duration, Instant};
use verdict::Unsaved;

/// What the driver needs from its surroundings: a clock for the time budget
/// and a flag raised by SIGINT/SIGTERM; and who watches the average grow
/// (`bench`, `convergence`), if anyone.
pub struct RunEnv<'a> {
    pub clock: &'a dyn Clock,
    pub interrupt: &'a AtomicBool,
    pub observe: Option<&'a dyn Fn(&Observation)>,
}

/// What an observer sees after each iteration is averaged, on the event
/// loop's thread (the workers go on meanwhile).
pub struct Observation<'a> {
    /// The iteration just averaged.
    pub index: u64,
    /// The run's elapsed seconds (over all sessions).
    pub wall_seconds: f64,
    /// The average so far (`accumulator.count` iterations).
    pub accumulator: &'a Accumulator,
}

/// The result of a finished (or interrupted) run.
pub struct Outcome {
    pub accumulator: Accumulator,
    pub state: RunState,
    pub totals: report::Totals,
    pub jobs: usize,
    /// Where the final checkpoint went, if one was written.
    pub checkpoint: Option<PathBuf>,
}

/// How long the event loop waits for a finished iteration before it looks
/// at the interrupt flag, the deadline and the timeouts again.
const TICK: Duration = Duration::from_millis(20);

/// Runs a render to completion, interruption or failure.
pub fn render(
    cfg: &RenderConfig,
    backend: &dyn Backend,
    env: &RunEnv,
) -> Result<Outcome, DriveError> {
    let Start {
        plan,
        acc,
        state,
        jobs,
    } = Start::prepare(cfg, backend, env.interrupt)?;
    let mut run = Run::new(cfg, &plan, acc, state, jobs, env.clock);
    run.observe = env.observe;
    if let Some(p) = &cfg.outputs.records {
        run.records_out = Some(RecordsOut::open(p, cfg.resume)?);
    }
    let pool = Pool::new(cfg, &run.state, env.clock, env.interrupt);
    std::thread::scope(|scope| {
        let results = pool.spawn(scope, jobs, backend, &plan);
        run.drive(&pool, &results);
    });
    run.finish()
}

/// One session of a run, as the event loop sees it: the average and the run
/// state so far, and what decides when to checkpoint and when to stop.
struct Run<'a> {
    cfg: &'a RenderConfig,
    plan: &'a IterationPlan,
    jobs: usize,
    clock: &'a dyn Clock,
    /// The clock's reading when this session started.
    session_start: Duration,
    /// Elapsed seconds of the run before this session (on a resume).
    prior_elapsed: f64,
    progress: Progress,
    /// The average; `None` until the first image is averaged.
    acc: Option<Accumulator>,
    state: RunState,
    /// The error the run ends with, once something made it stop.
    fatal: Option<DriveError>,
    interrupted: bool,
    consecutive_failures: u64,
    averaged_this_session: u64,
    /// The radius of the last iteration averaged (for the progress bar).
    last_radius: f64,
    unsaved: Unsaved,
    /// `--records`: every iteration's record as a line of JSON.
    records_out: Option<RecordsOut>,
    observe: Option<&'a dyn Fn(&Observation)>,
    /// Pixels `--clamp` scaled down in the image being averaged.
    clamped_now: u64,
}

/// The `--records` file: one JSON object per attempted iteration, written
/// as they come (appended on a resume). A write error is said once and the
/// run goes on: the records are a log, the average is what must not be lost.
struct RecordsOut {
    path: PathBuf,
    w: Option<std::io::BufWriter<std::fs::File>>,
}

impl RecordsOut {
    fn open(path: &std::path::Path, append: bool) -> Result<RecordsOut, DriveError> {
        let f = std::fs::OpenOptions::new()
            .create(true)
            .append(append)
            .write(true)
            .truncate(!append)
            .open(path)
            .map_err(|e| crate::error::input(format!("--records {}: {e}", path.display())))?;
        Ok(RecordsOut {
            path: path.to_path_buf(),
            w: Some(std::io::BufWriter::new(f)),
        })
    }

    fn write(&mut self, record: &state::IterationRecord) {
        use std::io::Write;
        let Some(w) = &mut self.w else { return };
        let line = serde_json::to_string(record).expect("records serialise");
        if let Err(e) = writeln!(w, "{line}") {
            eprintln!(
                "warning: cannot write --records {}: {e}; no more records go there",
                self.path.display()
            );
            self.w = None;
        }
    }

    fn flush(&mut self) {
        use std::io::Write;
        if let Some(w) = &mut self.w {
            let _ = w.flush();
        }
    }
}

impl<'a> Run<'a> {
    fn new(
        cfg: &'a RenderConfig,
        plan: &'a IterationPlan,
        acc: Option<Accumulator>,
        state: RunState,
        jobs: usize,
        clock: &'a dyn Clock,
    ) -> Self {
        let (lo, hi) = cfg.index_range();
        let id = &plan.identity;
        Run {
            progress: Progress::new(cfg.stop, hi - lo + 1, state.done.len(), cfg.quiet),
            cfg,
            plan,
            jobs,
            clock,
            session_start: clock.elapsed(),
            prior_elapsed: state.elapsed,
            acc,
            state,
            fatal: None,
            interrupted: false,
            consecutive_failures: 0,
            averaged_this_session: 0,
            last_radius: schedule::radius(id.radius, lo, id.alpha, Dim::Surface),
            unsaved: Unsaved::none(),
            records_out: None,
            observe: None,
            clamped_now: 0,
        }
    }

    /// The event loop: absorbs finished iterations as they come until every
    /// worker is done, and enforces the limits in between.
    fn drive(&mut self, pool: &Pool, results: &Receiver<Finished>) {
        loop {
            let message = results.recv_timeout(TICK);
            pool.watch(&mut self.interrupted);
            match message {
                Ok(finished) => self.on_finished(pool, finished),
                Err(RecvTimeoutError::Timeout) => self.show_progress(),
                Err(RecvTimeoutError::Disconnected) => break,
            }
        }
    }

    /// Absorbs one finished iteration, checkpoints when due, and stops the
    /// pool when the run must stop.
    fn on_finished(&mut self, pool: &Pool, finished: Finished) {
        let t_driver = Instant::now();
        let (why, index) = (pool.take(finished.index), finished.index);
        let verdict = self.absorb(finished, why);
        if verdict.stop {
            pool.stop_all(CancelWhy::Stop);
        }
        if verdict.status == Status::Dropped {
            return;
        }
        if verdict.status == Status::Averaged
            && let (Some(observe), Some(acc)) = (self.observe, &self.acc)
        {
            observe(&Observation {
                index,
                wall_seconds: self.elapsed_now(),
                accumulator: acc,
            });
        }
        if self.maybe_checkpoint() == verdict::Checkpointed::Failed {
            pool.stop_all(CancelWhy::Stop);
        }
        self.state.driver_seconds += t_driver.elapsed().as_secs_f64();
        self.show_progress();
    }

    fn show_progress(&self) {
        self.progress.update(
            self.state.done.len(),
            self.averaged_this_session,
            self.last_radius,
            self.clock.elapsed() - self.session_start,
        );
    }

    /// The run's elapsed seconds over all sessions, now.
    fn elapsed_now(&self) -> f64 {
        self.prior_elapsed
            + self
                .clock
                .elapsed()
                .saturating_sub(self.session_start)
                .as_secs_f64()
    }

    /// After the workers are done: writes the outputs and the report and
    /// says how the run ended.
    fn finish(mut self) -> Result<Outcome, DriveError> {
        self.progress.finish();
        if let Some(r) = &mut self.records_out {
            r.flush();
        }
        self.state.elapsed = self.elapsed_now();
        let (cfg, state, acc) = (self.cfg, &self.state, self.acc.as_ref());
        let checkpoint =
            outputs::finish_outputs(cfg, acc, state, self.interrupted, self.fatal.is_some())?;
        let rms = acc.map_or(0.0, |a| a.rms_std_error());
        let totals = report::totals(state, rms, acc.map(|a| (a.width, a.height)));
        if let Some(path) = &cfg.outputs.report {
            report::write(path, cfg, state, &totals, self.jobs, self.interrupted)?;
        }
        if let Some(e) = self.fatal {
            return Err(e);
        }
        if self.interrupted {
            return Err(interrupted(&self.state, checkpoint.as_deref()));
        }
        let Some(accumulator) = self.acc else {
            return Err(nothing_averaged(&self.state));
        };
        Ok(Outcome {
            accumulator,
            state: self.state,
            totals,
            jobs: self.jobs,
            checkpoint,
        })
    }
}

/// The error of an interrupted run: what was saved, and how to continue.
fn interrupted(state: &RunState, checkpoint: Option<&std::path::Path>) -> DriveError {
    DriveError::Interrupted(match checkpoint {
        Some(dir) => format!(
            "interrupted after {} averaged iterations; saved the average and a checkpoint in {dir}; continue with the same command plus --resume --checkpoint {dir}",
            state.done.len(),
            dir = dir.display()
        ),
        None => "interrupted before any iteration finished; nothing was written".to_string(),
    })
}

/// The error of a run in which no iteration produced a usable image.
fn nothing_averaged(state: &RunState) -> DriveError {
    let last = state
        .tally
        .last_failure
        .clone()
        .unwrap_or_else(|| "no iteration ran".into());
    DriveError::Runtime(format!(
        "no iteration produced a usable image; the last failure: {last}"
    ))
}
