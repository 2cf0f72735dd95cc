//! The driver of paper Fig. 3/Fig. 13: hands iterations to a backend, checks
//! and averages their images in constant memory, stops on a count or a time
//! budget, checkpoints, resumes, and reports.
//!
//! Iteration i is rendered at the global radius of Eq. 15/16 (Eq. 20 for
//! volumes) with seed `iteration_seed(master, i)`, so iterations are
//! independent and may run `--jobs` at a time in any order; the average does
//! not depend on the order beyond floating-point summation.

pub mod budget;
pub mod config;
pub mod progress;
pub mod report;
pub mod state;

use crate::accum::Accumulator;
use crate::backend::{Backend, BackendError, Control, IterationSpec};
use crate::error::{DriveError, input};
use crate::image::{Image, write_exr, write_png};
use crate::schedule::{self, Dim};
use crate::seed::iteration_seed;
use budget::{AtDeadline, Clock, Stop};
use config::RenderConfig;
use progress::Progress;
use state::{IterationRecord, RangeSet, RunIdentity, RunState, Status, content_hash};
use std::collections::HashMap;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::mpsc;
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

/// What the driver needs from its surroundings: a clock for the time budget
/// and a flag raised by SIGINT/SIGTERM.
pub struct RunEnv<'a> {
    pub clock: &'a dyn Clock,
    pub interrupt: &'a AtomicBool,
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

/// Hands out iteration indices: the smallest ones in range that were neither
/// attempted before nor are in flight, while the budget allows.
struct Dispatcher {
    attempted: RangeSet,
    cursor: u64,
    hi: u64,
    stopped: bool,
    deadline: Option<Duration>,
}

impl Dispatcher {
    fn next(&mut self, clock: &dyn Clock) -> Option<u64> {
        if self.stopped || self.deadline.is_some_and(|d| clock.elapsed() >= d) {
            return None;
        }
        let i = self.attempted.next_absent(self.cursor);
        if i > self.hi {
            return None;
        }
        self.cursor = i + 1;
        Some(i)
    }
}

/// Why the driver cancelled a running iteration.
#[derive(Clone, Copy, PartialEq)]
enum CancelWhy {
    Timeout,
    Stop,
}

struct Running {
    ctl: Arc<Control>,
    started: Instant,
    why: Option<CancelWhy>,
}

struct Finished {
    index: u64,
    result: Result<Image, BackendError>,
    seconds: f64,
    renderer_seconds: Option<f64>,
}

/// Checks an iteration's image before it may touch the average: size, and
/// no NaN or infinity. Returns the number of negative values.
pub fn check_image(img: &Image, expected: Option<(usize, usize)>) -> Result<u64, String> {
    if let Some((w, h)) = expected
        && (img.width, img.height) != (w, h)
    {
        return Err(format!(
            "image is {}x{}, expected {w}x{h}",
            img.width, img.height
        ));
    }
    if img.width == 0 || img.height == 0 {
        return Err("image is empty (0 pixels)".into());
    }
    // Branch-free counts first (vectorised); locate the first bad value only if there is one.
    let (mut bad, mut neg) = (0u64, 0u64);
    for chunk in img.data.chunks(1 << 16) {
        let (mut b, mut n) = (0u32, 0u32);
        for &v in chunk {
            let bits = v.to_bits();
            b += u32::from(bits & 0x7f80_0000 == 0x7f80_0000);
            n += u32::from(v < 0.0);
        }
        bad += u64::from(b);
        neg += u64::from(n);
    }
    if bad == 0 {
        return Ok(neg);
    }
    let nan = img.data.iter().filter(|v| v.is_nan()).count();
    let inf = img.data.iter().filter(|v| v.is_infinite()).count();
    let k = img
        .data
        .iter()
        .position(|v| !v.is_finite())
        .expect("a bad value exists");
    let p = k / 3;
    Err(format!(
        "image has {nan} NaN and {inf} infinite values (first at pixel ({}, {}) channel {}); not averaged",
        p % img.width,
        p / img.width,
        ["R", "G", "B"][k % 3]
    ))
}

/// The identity of the run `cfg` describes with `backend` and radius `r1`.
fn identity(
    cfg: &RenderConfig,
    backend: &dyn Backend,
    r1: f64,
    photons: u64,
) -> Result<RunIdentity, DriveError> {
    let bytes = std::fs::read(&cfg.scene)
        .map_err(|e| input(format!("cannot read scene {}: {e}", cfg.scene.display())))?;
    Ok(RunIdentity {
        scene: cfg.scene.display().to_string(),
        scene_hash: content_hash(&bytes),
        backend: backend.name().to_string(),
        backend_config: backend.identity(),
        alpha: cfg.alpha,
        radius: r1,
        radius3: cfg.radius3.unwrap_or(r1),
        seed: cfg.seed,
        photons,
        kernel: cfg.kernel,
        defines: cfg.defines.clone(),
    })
}

/// Saves `acc` with `state` as an accumulator file (checkpoint or partial).
pub fn save_accumulator(
    path: &Path,
    acc: &Accumulator,
    state: &RunState,
) -> Result<(), DriveError> {
    acc.save(path, &state.to_json()).map_err(|e| {
        DriveError::Runtime(format!(
            "cannot write {}: {e} (free some space and rerun with --resume)",
            path.display()
        ))
    })
}

/// Loads an accumulator file written by [`save_accumulator`].
pub fn load_accumulator(path: &Path) -> Result<(Accumulator, RunState), DriveError> {
    let (acc, header) = Accumulator::load(path).map_err(input)?;
    let state =
        RunState::from_json(&header).map_err(|e| input(format!("{}: {e}", path.display())))?;
    Ok((acc, state))
}

/// Runs a render to completion, interruption or failure.
pub fn render(
    cfg: &RenderConfig,
    backend: &dyn Backend,
    env: &RunEnv,
) -> Result<Outcome, DriveError> {
    cfg.validate()?;
    backend.preflight().map_err(|e| input(e.to_string()))?;
    let photons = cfg.photons.unwrap_or_else(|| backend.default_photons());
    let r1 = match cfg.radius {
        Some(r) => r,
        None => {
            let r = backend.default_radius(photons).ok_or_else(|| {
                input(format!(
                    "--radius is required with --backend {} (give the reference radius r1 in scene units)",
                    backend.name()
                ))
            })?;
            if !cfg.quiet {
                eprintln!(
                    "using the {} backend's default reference radius r1 = {r:.6} (set it with --radius)",
                    backend.name()
                );
            }
            r
        }
    };
    for w in backend.warnings(photons) {
        eprintln!("warning: {w}");
    }
    let id = identity(cfg, backend, r1, photons)?;
    let (lo, hi) = cfg.index_range();
    let run_length = match cfg.stop {
        Stop::Iterations(n) => Some(n),
        Stop::Time(_) => None,
    };

    // A fresh run, or the checkpoint of the one to continue.
    let (mut acc, mut state) = match (&cfg.checkpoint, cfg.resume) {
        (Some(c), true) => {
            let (acc, mut st) = load_accumulator(&c.file())?;
            if let Some((what, was, now)) = st.identity.difference(&id) {
                return Err(input(format!(
                    "cannot resume: {what} differs (checkpoint: {was}, command line: {now}); rerun with the original value or start a new --checkpoint directory"
                )));
            }
            if cfg.range.is_some() && st.range != (lo, hi) {
                return Err(input(format!(
                    "cannot resume: --range differs (checkpoint: {}..{}, command line: {lo}..{hi})",
                    st.range.0, st.range.1
                )));
            }
            st.range = (lo, hi);
            st.run_length = run_length.or(st.run_length);
            (Some(acc).filter(|a| a.count > 0), st)
        }
        _ => (
            None,
            RunState {
                identity: id.clone(),
                run_length,
                range: (lo, hi),
                done: RangeSet::default(),
                failed: RangeSet::default(),
                records: Vec::new(),
                elapsed: 0.0,
                driver_seconds: 0.0,
            },
        ),
    };
    if let (Some(a), Some(size)) = (&acc, cfg.size)
        && (a.width, a.height) != size
    {
        return Err(input(format!(
            "cannot resume: --size differs (checkpoint: {}x{})",
            a.width, a.height
        )));
    }
    if let Some(c) = &cfg.checkpoint {
        std::fs::create_dir_all(&c.dir).map_err(|e| {
            input(format!(
                "cannot create checkpoint directory {}: {e}",
                c.dir.display()
            ))
        })?;
    }
    let work = tempfile::Builder::new()
        .prefix("ppm-drive-")
        .tempdir()
        .map_err(|e| DriveError::Runtime(format!("cannot create a scratch directory: {e}")))?;
    let jobs = cfg.jobs.unwrap_or_else(|| backend.default_jobs()).max(1);
    let threads = (std::thread::available_parallelism().map_or(1, |n| n.get()) / jobs).max(1);

    let mut attempted = state.done.clone();
    attempted.union(&state.failed);
    let deadline = match cfg.stop {
        Stop::Time(t) => Some(t.saturating_sub(Duration::from_secs_f64(state.elapsed))),
        Stop::Iterations(_) => None,
    };
    let dispatcher = Mutex::new(Dispatcher {
        attempted,
        cursor: lo,
        hi,
        stopped: false,
        deadline,
    });
    let running: Mutex<HashMap<u64, Running>> = Mutex::new(HashMap::new());
    let progress = Progress::new(cfg.stop, hi - lo + 1, state.done.len(), cfg.quiet);
    let spec_for = |index: u64| IterationSpec {
        index,
        radius: schedule::radius(id.radius, index, id.alpha, Dim::Surface),
        radius3: schedule::radius(id.radius3, index, id.alpha, Dim::Volume),
        seed: iteration_seed(id.seed, index),
        photons: id.photons,
        kernel: id.kernel,
        scene: cfg.scene.clone(),
        defines: id.defines.clone(),
        size: cfg.size,
        work_dir: work.path().to_path_buf(),
        threads,
    };
    let session_start = env.clock.elapsed();
    let prior_elapsed = state.elapsed;
    let elapsed_now = |st: &mut RunState| {
        st.elapsed = prior_elapsed
            + env
                .clock
                .elapsed()
                .saturating_sub(session_start)
                .as_secs_f64();
    };
    let mut fatal: Option<DriveError> = None;
    let mut interrupted = false;
    let mut consecutive_failures = 0u64;
    let mut since_save = (0u64, Instant::now());
    let mut done_here = 0u64;
    let mut last_radius = schedule::radius(id.radius, lo, id.alpha, Dim::Surface);

    std::thread::scope(|scope| {
        let (tx, rx) = mpsc::channel::<Finished>();
        for _ in 0..jobs {
            let tx = tx.clone();
            let (dispatcher, running, spec_for) = (&dispatcher, &running, &spec_for);
            scope.spawn(move || {
                loop {
                    let Some(index) = dispatcher.lock().unwrap().next(env.clock) else {
                        break;
                    };
                    let ctl = Arc::new(Control::default());
                    running.lock().unwrap().insert(
                        index,
                        Running {
                            ctl: ctl.clone(),
                            started: Instant::now(),
                            why: None,
                        },
                    );
                    let spec = spec_for(index);
                    let t0 = Instant::now();
                    let result = backend.render(&spec, &ctl);
                    let seconds = t0.elapsed().as_secs_f64();
                    if tx
                        .send(Finished {
                            index,
                            result,
                            seconds,
                            renderer_seconds: ctl.renderer_seconds(),
                        })
                        .is_err()
                    {
                        break;
                    }
                }
            });
        }
        drop(tx);

        let stop_all = |why: CancelWhy| {
            dispatcher.lock().unwrap().stopped = true;
            for r in running.lock().unwrap().values_mut() {
                r.why.get_or_insert(why);
                r.ctl.cancel();
            }
        };

        loop {
            let msg = rx.recv_timeout(Duration::from_millis(20));
            // Interrupts, the deadline and per-iteration timeouts.
            if env.interrupt.load(Ordering::SeqCst) && !interrupted {
                interrupted = true;
                stop_all(CancelWhy::Stop);
            }
            if let Some(d) = deadline
                && cfg.at_deadline == AtDeadline::Drop
                && env.clock.elapsed() >= d
            {
                stop_all(CancelWhy::Stop);
            }
            if let Some(limit) = cfg.iteration_timeout {
                for r in running.lock().unwrap().values_mut() {
                    if r.why.is_none() && r.started.elapsed() > limit {
                        r.why = Some(CancelWhy::Timeout);
                        r.ctl.cancel();
                    }
                }
            }
            let f = match msg {
                Ok(f) => f,
                Err(mpsc::RecvTimeoutError::Timeout) => {
                    progress.update(
                        state.done.len(),
                        done_here,
                        last_radius,
                        env.clock.elapsed() - session_start,
                    );
                    continue;
                }
                Err(mpsc::RecvTimeoutError::Disconnected) => break,
            };
            let t_driver = Instant::now();
            let why = running.lock().unwrap().remove(&f.index).and_then(|r| r.why);
            let spec = spec_for(f.index);
            let mut record = IterationRecord {
                index: f.index,
                seed: spec.seed,
                radius: spec.radius,
                radius3: spec.radius3,
                seconds: f.seconds,
                renderer_seconds: f.renderer_seconds,
                status: Status::Failed,
                reason: None,
                negative_values: 0,
            };
            let expected = acc.as_ref().map(|a| (a.width, a.height)).or(cfg.size);
            let verdict = match f.result {
                Ok(img) => match check_image(&img, expected) {
                    Ok(neg) => {
                        acc.get_or_insert_with(|| Accumulator::new(img.width, img.height))
                            .add(&img);
                        record.negative_values = neg;
                        Ok(())
                    }
                    Err(reason) => Err(reason),
                },
                Err(BackendError::Cancelled) if why == Some(CancelWhy::Timeout) => Err(format!(
                    "timed out after {:.1} s (--iteration-timeout)",
                    cfg.iteration_timeout.unwrap_or_default().as_secs_f64()
                )),
                Err(BackendError::Cancelled) => {
                    record.status = Status::Dropped;
                    record.reason = Some(if interrupted {
                        "interrupted".into()
                    } else {
                        "time budget ended".into()
                    });
                    state.records.push(record);
                    continue;
                }
                Err(BackendError::Unavailable(reason)) => {
                    fatal.get_or_insert(input(reason.clone()));
                    stop_all(CancelWhy::Stop);
                    Err(reason)
                }
                Err(BackendError::Failed(reason)) => Err(reason),
            };
            match verdict {
                Ok(()) => {
                    record.status = Status::Averaged;
                    state.done.insert(f.index);
                    consecutive_failures = 0;
                    done_here += 1;
                    last_radius = spec.radius;
                    since_save.0 += 1;
                }
                Err(reason) => {
                    progress.println(&format!("warning: iteration {} failed: {reason}", f.index));
                    record.reason = Some(reason.clone());
                    state.failed.insert(f.index);
                    consecutive_failures += 1;
                    if consecutive_failures >= cfg.max_consecutive_failures && fatal.is_none() {
                        fatal = Some(DriveError::Runtime(format!(
                            "stopping: {consecutive_failures} iterations failed in a row; the last said: {reason}"
                        )));
                        stop_all(CancelWhy::Stop);
                    }
                }
            }
            state.records.push(record);
            if let (Some(c), Some(a)) = (&cfg.checkpoint, &acc)
                && (since_save.0 >= c.every_iterations || since_save.1.elapsed() >= c.every)
                && since_save.0 > 0
            {
                elapsed_now(&mut state);
                if let Err(e) = save_accumulator(&c.file(), a, &state) {
                    fatal.get_or_insert(e);
                    stop_all(CancelWhy::Stop);
                }
                since_save = (0, Instant::now());
            }
            state.driver_seconds += t_driver.elapsed().as_secs_f64();
            progress.update(
                state.done.len(),
                done_here,
                last_radius,
                env.clock.elapsed() - session_start,
            );
        }
    });
    progress.finish();
    elapsed_now(&mut state);

    let outcome_checkpoint =
        finish_outputs(cfg, acc.as_ref(), &state, interrupted, fatal.is_some())?;
    let rms = acc.as_ref().map_or(0.0, |a| a.rms_std_error());
    let totals = report::totals(&state, rms, acc.as_ref().map(|a| (a.width, a.height)));
    if let Some(p) = &cfg.outputs.report {
        let bytes = report::render(
            cfg,
            &state,
            &totals,
            jobs,
            if cfg.radius.is_some() {
                "--radius"
            } else {
                "backend default"
            },
            interrupted,
        );
        crate::fsutil::write_bytes_atomic(p, &bytes).map_err(|e| {
            DriveError::Runtime(format!("cannot write report {}: {e}", p.display()))
        })?;
    }
    if let Some(e) = fatal {
        return Err(e);
    }
    if interrupted {
        let saved = outcome_checkpoint.as_ref().map(|d| d.display().to_string());
        return Err(DriveError::Interrupted(match saved {
            Some(dir) => format!(
                "interrupted after {} averaged iterations; saved the average and a checkpoint in {dir}; continue with the same command plus --resume --checkpoint {dir}",
                state.done.len()
            ),
            None => "interrupted before any iteration finished; nothing was written".to_string(),
        }));
    }
    let Some(accumulator) = acc else {
        let last = state
            .records
            .iter()
            .rev()
            .find_map(|r| r.reason.clone())
            .unwrap_or_else(|| "no iteration ran".into());
        return Err(DriveError::Runtime(format!(
            "no iteration produced a usable image; the last failure: {last}"
        )));
    };
    Ok(Outcome {
        accumulator,
        state,
        totals,
        jobs,
        checkpoint: outcome_checkpoint,
    })
}

/// Writes the average and everything else asked for; returns the directory
/// of the final checkpoint, if one was written. The accumulator is saved
/// first, so that when a later write fails (a full disk) the finished
/// iterations are still on disk and the message says how to recover them.
fn finish_outputs(
    cfg: &RenderConfig,
    acc: Option<&Accumulator>,
    state: &RunState,
    interrupted: bool,
    failed: bool,
) -> Result<Option<PathBuf>, DriveError> {
    let Some(acc) = acc else { return Ok(None) };
    let fallback_dir = cfg
        .outputs
        .image
        .as_ref()
        .or(cfg.outputs.partial.as_ref())
        .map(|p| PathBuf::from(format!("{}.checkpoint", p.display())));
    let save_in = |dir: &Path| -> Result<(), DriveError> {
        std::fs::create_dir_all(dir).map_err(|e| {
            DriveError::Runtime(format!(
                "cannot create checkpoint directory {}: {e}",
                dir.display()
            ))
        })?;
        save_accumulator(&dir.join(config::CheckpointConfig::FILE), acc, state)
    };
    let mut checkpoint_dir = match &cfg.checkpoint {
        Some(c) => Some(c.dir.clone()),
        None if interrupted || failed => fallback_dir.clone(),
        None => None,
    };
    if let Some(dir) = &checkpoint_dir {
        save_in(dir)?;
    }
    if let Some(p) = &cfg.outputs.partial {
        save_accumulator(p, acc, state)?;
    }
    if failed {
        return Ok(checkpoint_dir);
    }
    let written = write_images(&cfg.outputs, acc);
    if let Err((what, path, e)) = written {
        if checkpoint_dir.is_none() {
            // Next to the output first, then places more likely to have room.
            let rescue = [
                fallback_dir.clone(),
                Some(PathBuf::from("ppm-drive-rescue.checkpoint")),
                Some(std::env::temp_dir().join(format!(
                    "ppm-drive-rescue-{}.checkpoint",
                    std::process::id()
                ))),
            ];
            for dir in rescue.into_iter().flatten() {
                let existed = dir.exists();
                if save_in(&dir).is_ok() {
                    checkpoint_dir = Some(dir);
                    break;
                }
                if !existed {
                    let _ = std::fs::remove_dir(&dir);
                }
            }
        }
        let recover = match &checkpoint_dir {
            Some(dir) => format!(
                "the {} averaged iterations are saved in {}: free some space, then `ppm-drive merge {} -o {}` writes the image",
                acc.count,
                dir.display(),
                dir.join(config::CheckpointConfig::FILE).display(),
                path.display()
            ),
            None => "free some space and render again".to_string(),
        };
        return Err(DriveError::Runtime(format!(
            "cannot write {what} {}: {e}; {recover}",
            path.display()
        )));
    }
    Ok(checkpoint_dir)
}

/// Writes the average (`outputs.image`), its preview and the standard-error
/// image, as asked; on failure says which file and why.
pub fn write_images(
    outputs: &config::Outputs,
    acc: &Accumulator,
) -> Result<(), (&'static str, PathBuf, std::io::Error)> {
    let mean = acc.mean();
    if let Some(p) = &outputs.image {
        write_exr(p, &mean).map_err(|e| ("image", p.clone(), e))?;
    }
    if let Some(p) = &outputs.preview {
        write_png(p, &mean, outputs.exposure).map_err(|e| ("preview", p.clone(), e))?;
    }
    if let Some(p) = &outputs.std_error {
        write_exr(p, &acc.std_error()).map_err(|e| ("standard-error image", p.clone(), e))?;
    }
    Ok(())
}
