//! Starting a run: the backend's preflight, the reference radius (the
//! backend's default or `--radius`), the run's identity, and either a fresh
//! run state or the one of the checkpoint to resume (refused when the run
//! differs); then the checkpoint and scratch directories and the job count.
//! [`IterationPlan`] turns the identity into each iteration's
//! [`IterationSpec`] (Eq. 15/16 and Eq. 20 radii, per-iteration seeds).
//!
//! Uses the backend interface, the configuration, the schedule, the seeds and
//! [`super::outputs::load_accumulator`].

use super::budget::Stop;
use super::config::RenderConfig;
use super::outputs::load_accumulator;
use super::pilot::PhotonPilot;
use super::state::{RunIdentity, RunState, content_hash};
use crate::accum::Accumulator;
use crate::backend::{Backend, IterationSpec};
use crate::error::{DriveError, input};
use crate::schedule::{self, Dim};
use crate::seed::iteration_seed;
use std::path::PathBuf;
use std::sync::OnceLock;
use std::sync::atomic::AtomicBool;
use tempfile::TempDir;

/// What every iteration of a run shares; [`IterationPlan::spec`] adds what
/// is its own. Holds the scratch directory the backends write into, which
/// is removed when the plan is dropped.
pub(super) struct IterationPlan {
    pub identity: RunIdentity,
    scene: PathBuf,
    size: Option<(usize, usize)>,
    /// The image size, once known: `--size`, the resumed average's, or the
    /// first averaged image's ([`IterationPlan::learn_size`]).
    expect_size: OnceLock<(usize, usize)>,
    work: TempDir,
    /// The lock on the checkpoint directory, held for the whole run.
    lock: Option<std::fs::File>,
    /// Threads each backend process may use.
    threads: usize,
}

impl IterationPlan {
    /// A plan for `identity` with a fresh scratch directory.
    pub fn new(
        identity: RunIdentity,
        cfg: &RenderConfig,
        threads: usize,
    ) -> Result<Self, DriveError> {
        crate::fsutil::remove_stale_scratch();
        let work = tempfile::Builder::new()
            .prefix(&crate::fsutil::scratch_prefix("run"))
            .tempdir()
            .map_err(|e| DriveError::Runtime(format!("cannot create a scratch directory: {e}")))?;
        let expect_size = OnceLock::new();
        if let Some(s) = cfg.size {
            let _ = expect_size.set(s);
        }
        Ok(IterationPlan {
            identity,
            scene: cfg.scene.clone(),
            size: cfg.size,
            expect_size,
            work,
            lock: None,
            threads,
        })
    }

    /// Records the run's image size (the first one known wins).
    pub fn learn_size(&self, width: usize, height: usize) {
        let _ = self.expect_size.set((width, height));
    }

    /// What the backend gets for iteration `index`.
    pub fn spec(&self, index: u64) -> IterationSpec {
        let id = &self.identity;
        IterationSpec {
            index,
            radius: schedule::radius(id.radius, index, id.alpha, Dim::Surface),
            radius3: schedule::radius(id.radius3, index, id.alpha, Dim::Volume),
            reference_radius: id.radius,
            reference_radius3: id.radius3,
            seed: iteration_seed(id.seed, index),
            master_seed: id.seed,
            photons: id.photons,
            eye_samples: id.eye_samples,
            kernel: id.kernel,
            scene: self.scene.clone(),
            defines: id.defines.clone(),
            size: self.size,
            expect_size: self.expect_size.get().copied(),
            work_dir: self.work.path().to_path_buf(),
            threads: self.threads,
        }
    }
}

/// A run ready to go: its plan, what is already averaged (on a resume) and
/// the number of iterations in flight at once.
pub(super) struct Start {
    pub plan: IterationPlan,
    pub acc: Option<Accumulator>,
    pub state: RunState,
    pub jobs: usize,
}

impl Start {
    /// Checks `cfg` and the backend and sets up the run, fresh or resumed
    /// (with `--photons auto`, after the pilot, which `interrupt` stops).
    pub fn prepare(
        cfg: &RenderConfig,
        backend: &dyn Backend,
        interrupt: &AtomicBool,
    ) -> Result<Self, DriveError> {
        cfg.validate()?;
        backend.preflight().map_err(|e| input(e.to_string()))?;
        let photons = cfg.photons.unwrap_or_else(|| backend.default_photons());
        let r1 = reference_radius(cfg, backend, photons)?;
        let mut warnings = backend.warnings(photons);
        warnings.extend(check_radii(cfg, backend, r1)?);
        for w in warnings {
            eprintln!("warning: {w}");
        }
        let mut id = identity(cfg, backend, r1, photons)?;
        let saved = match (&cfg.checkpoint, cfg.resume) {
            (Some(c), true) => Some(load_accumulator(&c.file())?),
            _ => None,
        };
        let lock = match &cfg.checkpoint {
            Some(c) => Some(lock_checkpoint(&c.dir)?),
            None => None,
        };
        let saved_state = saved.as_ref().map(|(_, state)| state);
        let pilot = auto_photons(cfg, backend, &mut id, saved_state, interrupt)?;
        let (acc, mut state) = match saved {
            Some(saved) => resume(cfg, &id, saved)?,
            None => (None, fresh_state(cfg, &id)),
        };
        if pilot.is_some() {
            state.photon_pilot = pilot;
        }
        let (photons, eye_samples) = (id.photons, id.eye_samples);
        let jobs = cfg.jobs.unwrap_or_else(|| backend.default_jobs()).max(1);
        let cores = super::config::cores();
        if jobs > 4 * cores && !cfg.quiet {
            eprintln!(
                "warning: --jobs {jobs} runs {} times as many iterations at once as this machine has cores ({cores}); \
                 beyond a few per core they only compete for them",
                jobs / cores
            );
        }
        let size = (acc.as_ref().map(|a| (a.width, a.height)))
            .or(cfg.size)
            .or_else(|| backend.image_size());
        check_memory(backend, (photons, eye_samples), jobs, size)?;
        let threads = (cores / jobs).max(1);
        let mut plan = IterationPlan::new(id, cfg, threads)?;
        plan.lock = lock;
        if let Some((w, h)) = size {
            plan.learn_size(w, h);
        }
        Ok(Start {
            plan,
            acc,
            state,
            jobs,
        })
    }
}

/// The identity of the run `cfg` describes with `backend`, as a render of
/// it computes it (preflight, photons, the reference radius and its
/// checks), without rendering anything: what `slurm` records for the tasks
/// it submits, so that their parts can be recognised.
pub fn run_identity(cfg: &RenderConfig, backend: &dyn Backend) -> Result<RunIdentity, DriveError> {
    if cfg.photons_auto {
        return Err(super::config::auto_in_a_distributed_run());
    }
    backend.preflight().map_err(|e| input(e.to_string()))?;
    let photons = cfg.photons.unwrap_or_else(|| backend.default_photons());
    let r1 = reference_radius(cfg, backend, photons)?;
    for w in check_radii(cfg, backend, r1)? {
        eprintln!("warning: {w}");
    }
    identity(cfg, backend, r1, photons)
}

/// The reference radius r1: `--radius`, or the backend's default (said
/// unless `--quiet`); an input error for backends that have none.
fn reference_radius(
    cfg: &RenderConfig,
    backend: &dyn Backend,
    photons: u64,
) -> Result<f64, DriveError> {
    if let Some(r) = cfg.radius {
        return Ok(r);
    }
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
        let r3 = backend.default_radius3(r);
        if cfg.radius3.is_none() && r3 != r {
            eprintln!(
                "using the {} backend's default volume radius {r3:.6} (set it with --radius3)",
                backend.name()
            );
        }
    }
    Ok(r)
}

/// `--photons auto`: the pilot's choice for a fresh run (said unless
/// `--quiet`), the checkpoint's choice and pilot for a resume; sets
/// `id.photons` and `id.eye_samples`. `None` without `auto`.
fn auto_photons(
    cfg: &RenderConfig,
    backend: &dyn Backend,
    id: &mut RunIdentity,
    saved: Option<&RunState>,
    interrupt: &AtomicBool,
) -> Result<Option<PhotonPilot>, DriveError> {
    if !cfg.photons_auto {
        return Ok(None);
    }
    if let Some(state) = saved {
        (id.photons, id.eye_samples) = (state.identity.photons, state.identity.eye_samples);
        return Ok(state.photon_pilot.clone());
    }
    let p = super::pilot::choose(cfg, backend, id, interrupt)?;
    if !cfg.quiet {
        eprintln!("{}", p.summary());
    }
    (id.photons, id.eye_samples) = (p.chosen, p.chosen_eye_samples);
    Ok(Some(p))
}

/// Creates a checkpoint directory and takes its lock, so that two runs
/// never write one checkpoint (the last writer would win).
fn lock_checkpoint(dir: &std::path::Path) -> Result<std::fs::File, DriveError> {
    std::fs::create_dir_all(dir).map_err(|e| {
        input(format!(
            "cannot create checkpoint directory {}: {e}",
            dir.display()
        ))
    })?;
    let path = dir.join("lock");
    crate::os::lock_exclusive(&path).map_err(|e| {
        input(format!(
            "--checkpoint {}: {e}; another ppm-drive run is using it: wait for it, or choose another directory",
            dir.display()
        ))
    })
}

/// Checks the reference radius (a backend's default as strictly as a
/// user's) and, for a run of N iterations, the last radius r_N against the
/// scene's scale; returns the warnings.
fn check_radii(
    cfg: &RenderConfig,
    backend: &dyn Backend,
    r1: f64,
) -> Result<Vec<String>, DriveError> {
    let flag = if cfg.radius.is_some() {
        "--radius"
    } else {
        "the backend's default radius"
    };
    super::config::check_radius(flag, r1)?;
    let mut warnings = backend.check_radius(r1).map_err(input)?;
    if let Stop::Iterations(n) = cfg.stop
        && n > 1
    {
        let last = schedule::radius(r1, n, cfg.alpha, Dim::Surface);
        backend.check_radius(last).map_err(|e| {
            input(format!(
                "by iteration {n} the radius shrinks to {last:e}: {e}; use fewer iterations or a larger alpha"
            ))
        })?;
    }
    if let Some(r3) = cfg.radius3 {
        warnings.extend(backend.check_radius(r3).map_err(input)?);
    }
    Ok(warnings)
}

/// The memory the driver holds per pixel: the f64 sums and squared
/// deviations (48 bytes) and the mean written at the end (12).
const DRIVER_BYTES_PER_PIXEL: u64 = 60;
/// An iteration image in flight, per pixel (RGB f32).
const IMAGE_BYTES_PER_PIXEL: u64 = 12;

/// Refuses a run that would need more memory than the machine has: the
/// backend's estimate for each job (at `photons` and eye samples per
/// pixel), plus the driver's average and images.
fn check_memory(
    backend: &dyn Backend,
    (photons, eye_samples): (u64, Option<u32>),
    jobs: usize,
    size: Option<(usize, usize)>,
) -> Result<(), DriveError> {
    let Some(free) = crate::os::available_memory() else {
        return Ok(());
    };
    let pixels = size.map_or(0, |(w, h)| w as u64 * h as u64);
    let per_job = backend
        .memory_needed(photons, eye_samples)
        .unwrap_or(0)
        .saturating_add(pixels.saturating_mul(IMAGE_BYTES_PER_PIXEL));
    let need = per_job
        .saturating_mul(jobs as u64)
        .saturating_add(pixels.saturating_mul(DRIVER_BYTES_PER_PIXEL));
    if need > free {
        return Err(input(format!(
            "this run needs about {:.1} GB of memory ({jobs} job(s) of {:.1} GB and the average), \
             but {:.1} GB are available; use a smaller image (--size or the scene's film), fewer \
             samples per pixel, fewer --photons or fewer --jobs",
            need as f64 / 1e9,
            per_job as f64 / 1e9,
            free as f64 / 1e9
        )));
    }
    Ok(())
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
        radius3: cfg.radius3.unwrap_or_else(|| backend.default_radius3(r1)),
        seed: cfg.seed,
        photons,
        eye_samples: None,
        kernel: cfg.kernel,
        defines: cfg.defines.clone(),
        clamp: cfg.clamp,
    })
}

/// `--iterations`, if the run is a count rather than a time budget.
fn run_length(cfg: &RenderConfig) -> Option<u64> {
    match cfg.stop {
        Stop::Iterations(n) => Some(n),
        Stop::Time(_) => None,
    }
}

/// The state of a run that has not rendered anything yet.
pub(super) fn fresh_state(cfg: &RenderConfig, id: &RunIdentity) -> RunState {
    RunState::new(id.clone(), run_length(cfg), cfg.index_range())
}

/// Continues the checkpointed run `saved` if it is the run `cfg` describes:
/// same identity, same `--range` (when given) and same `--size` (when given).
fn resume(
    cfg: &RenderConfig,
    id: &RunIdentity,
    saved: (Accumulator, RunState),
) -> Result<(Option<Accumulator>, RunState), DriveError> {
    let (acc, mut state) = saved;
    let (lo, hi) = cfg.index_range();
    if let Some((what, was, now)) = state.identity.difference(id) {
        return Err(input(format!(
            "cannot resume: {what} differs (checkpoint: {was}, command line: {now}); rerun with the original value or start a new --checkpoint directory"
        )));
    }
    if cfg.range.is_some() && state.range != (lo, hi) {
        return Err(input(format!(
            "cannot resume: --range differs (checkpoint: {}..{}, command line: {lo}..{hi})",
            state.range.0, state.range.1
        )));
    }
    if let (Some(n), Some(&(_, last))) = (run_length(cfg), state.done.ranges().last())
        && n < last
    {
        return Err(input(format!(
            "cannot resume with --iterations {n}: the checkpoint already averaged {} iterations, up to \
             iteration {last}; give --iterations {last} or more to go on, or write its image with \
             `ppm-drive merge {} -o out.exr`",
            state.done.len(),
            cfg.checkpoint
                .as_ref()
                .map_or(String::new(), |c| c.file().display().to_string())
        )));
    }
    state.range = (lo, hi);
    state.run_length = run_length(cfg).or(state.run_length);
    let acc = Some(acc).filter(|a| a.count > 0);
    if let (Some(a), Some(size)) = (&acc, cfg.size)
        && (a.width, a.height) != size
    {
        return Err(input(format!(
            "cannot resume: --size differs (checkpoint: {}x{})",
            a.width, a.height
        )));
    }
    Ok((acc, state))
}

/// The identity of a run of `cfg` with the command backend, radius 0.5 and
/// 1000 photons, for unit tests that need no backend.
#[cfg(test)]
pub(super) fn test_identity(cfg: &RenderConfig) -> RunIdentity {
    RunIdentity {
        scene: cfg.scene.display().to_string(),
        scene_hash: content_hash(b"a scene"),
        backend: "command".into(),
        backend_config: "unused {output}".into(),
        alpha: cfg.alpha,
        radius: 0.5,
        radius3: 0.5,
        seed: cfg.seed,
        photons: 1000,
        eye_samples: None,
        kernel: cfg.kernel,
        defines: vec![],
        clamp: None,
    }
}
