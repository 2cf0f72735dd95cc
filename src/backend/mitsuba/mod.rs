//! `--backend mitsuba`: memoryless progressive photon mapping inside
//! Mitsuba 3, which has no photon mapper of its own.
//!
//! ```text
//! ppm-drive setup mitsuba                      # once: the virtual environment
//! ppm-drive render scene.xml --backend mitsuba -n 64
//! ```
//!
//! Each job slot has one long-lived Python worker
//! (`adapters/mitsuba/ppm_worker.py`, [`worker`]) in the environment that
//! `ppm-drive setup mitsuba` makes ([`venv`]). It loads the scene once with
//! Mitsuba's own loader (`mi.load_file(path, **defines)`, so every Mitsuba
//! BSDF, emitter, shape and texture works) and then renders one iteration per
//! request with the `ppm_direct` integrator (`adapters/mitsuba/ppm_direct.py`:
//! Dr.Jit photon tracing, a hash grid, and eye paths through delta BSDFs to a
//! fixed-radius gather at the driver's r_i, Eq. 15/16), or with a user's own
//! integrator (`--mitsuba-plugin FILE.py --mitsuba-integrator TYPE`), which
//! gets `radius`, `seed`, `photons` and `iteration` as properties.
//!
//! The adapter files are built into the binary and written to a scratch
//! directory, so the binary works anywhere. A worker that dies is started
//! again and its iteration retried once; a cancel kills its process group.
//! The variant is `llvm_ad_rgb` unless `--mitsuba-variant` says otherwise;
//! with no LLVM library it falls back to `scalar_rgb`, with a warning.

pub mod venv;
pub mod worker;

use super::{
    Backend, BackendError, Control, IterationSpec, PHOTONS_AT_256, default_photon_count,
    default_reference_radius,
};
use crate::image::Image;
use crate::kernel::Kernel;
use crate::run::state::content_hash;
use serde::Deserialize;
use serde_json::{Value, json};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::{Mutex, OnceLock};
use worker::{Launch, Worker, WorkerError};

/// The worker and the integrator; the copies in `adapters/mitsuba` are the source.
pub const WORKER_PY: &str = include_str!("../../../adapters/mitsuba/ppm_worker.py");
pub const DIRECT_PY: &str = include_str!("../../../adapters/mitsuba/ppm_direct.py");
/// The example plugin, Mitsuba's `path` seeded per iteration: what
/// `--backend mitsuba-path` runs (the unbiased method, for comparisons).
pub const PATH_PY: &str = include_str!("../../../adapters/mitsuba/example_plugin.py");
/// The worker of `ppm-drive reference` (it imports helpers of `ppm_worker.py`).
pub const REFERENCE_PY: &str = include_str!("../../../adapters/mitsuba/reference.py");

/// `-D` parameters as the worker's `defines` object (name to string).
pub fn defines_json(defines: &[(String, String)]) -> serde_json::Map<String, Value> {
    defines
        .iter()
        .map(|(k, v)| (k.clone(), Value::String(v.clone())))
        .collect()
}

/// The environment a worker needs for Dr.Jit's LLVM back end, if one was found.
pub fn llvm_env(llvm: &venv::Llvm) -> Vec<(String, String)> {
    llvm.path()
        .map(|p| ("DRJIT_LIBLLVM_PATH".to_string(), p.display().to_string()))
        .into_iter()
        .collect()
}

/// The variant used unless `--mitsuba-variant` names another.
pub const DEFAULT_VARIANT: &str = "llvm_ad_rgb";
/// The variant used when no LLVM library can be found.
pub const FALLBACK_VARIANT: &str = "scalar_rgb";

/// What the user chose for the mitsuba backend (validated CLI input).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct MitsubaOptions {
    /// `--mitsuba-variant`; `None` = [`DEFAULT_VARIANT`] with the fallback.
    pub variant: Option<String>,
    /// `--mitsuba-venv`; `None` = [`venv::default_venv`].
    pub venv: Option<PathBuf>,
    /// `--mitsuba-plugin FILE.py` with `--mitsuba-integrator TYPE`.
    pub plugin: Option<(PathBuf, String)>,
    /// `--backend mitsuba-path`: Mitsuba's own path tracer instead of a
    /// photon mapper, one pass of the scene's sample count per iteration.
    pub path_tracer: bool,
}

/// What a worker says after loading the scene.
#[derive(Clone, Debug, Deserialize)]
pub struct SceneInfo {
    pub variant: String,
    pub mitsuba: String,
    pub drjit: String,
    pub width: usize,
    pub height: usize,
    /// Eye samples per pixel per iteration (the sensor's `sample_count`).
    pub spp: u32,
    /// The scene integrator's `max_depth` (-1: unlimited) and `rr_depth`.
    pub max_depth: i64,
    pub rr_depth: i64,
    /// Area of the surfaces with a smooth BSDF lobe (where gathers happen).
    pub diffuse_area: f64,
    /// Footprint of the centre pixel where its ray first hits the scene.
    pub footprint: f64,
    pub bounding_radius: f64,
    pub warnings: Vec<String>,
}

struct Ready {
    launch: Launch,
    info: SceneInfo,
    warnings: Vec<String>,
}

pub struct MitsubaBackend {
    scene: PathBuf,
    defines: Vec<(String, String)>,
    size: Option<(usize, usize)>,
    options: MitsubaOptions,
    venv: PathBuf,
    /// The adapter files and the workers' logs.
    scratch: tempfile::TempDir,
    ready: OnceLock<Ready>,
    idle: Mutex<Vec<Worker>>,
    started: AtomicUsize,
}

impl MitsubaBackend {
    pub fn new(
        scene: &Path,
        defines: &[(String, String)],
        size: Option<(usize, usize)>,
        options: &MitsubaOptions,
    ) -> Result<Self, String> {
        let absolute = |p: &Path| {
            std::path::absolute(p).map_err(|e| format!("cannot resolve {}: {e}", p.display()))
        };
        let mut options = options.clone();
        if let Some((file, ty)) = &options.plugin {
            if !file.is_file() {
                return Err(format!("--mitsuba-plugin {}: no such file", file.display()));
            }
            if ty.is_empty() || !ty.chars().all(|c| c.is_ascii_alphanumeric() || c == '_') {
                return Err(format!(
                    "--mitsuba-integrator '{ty}' is not a plugin name (letters, digits and _)"
                ));
            }
            options.plugin = Some((absolute(file)?, ty.clone()));
        }
        let venv = match &options.venv {
            Some(v) => absolute(v)?,
            None => venv::default_venv(),
        };
        let scratch = tempfile::Builder::new()
            .prefix(&crate::fsutil::scratch_prefix("mitsuba"))
            .tempdir()
            .map_err(|e| format!("cannot create a scratch directory: {e}"))?;
        for (name, text) in [("ppm_worker.py", WORKER_PY), ("ppm_direct.py", DIRECT_PY)] {
            let p = scratch.path().join(name);
            std::fs::write(&p, text).map_err(|e| format!("cannot write {}: {e}", p.display()))?;
        }
        if options.path_tracer {
            if options.plugin.is_some() {
                return Err("--backend mitsuba-path runs Mitsuba's path tracer: it takes no --mitsuba-plugin".into());
            }
            let p = scratch.path().join("ppm_path.py");
            std::fs::write(&p, PATH_PY)
                .map_err(|e| format!("cannot write {}: {e}", p.display()))?;
            options.plugin = Some((p, "example_path".into()));
        }
        Ok(MitsubaBackend {
            scene: absolute(scene)?,
            defines: defines.to_vec(),
            size,
            options,
            venv,
            scratch,
            ready: OnceLock::new(),
            idle: Mutex::new(Vec::new()),
            started: AtomicUsize::new(0),
        })
    }

    /// The scene as the worker loaded it (after [`Backend::preflight`]).
    pub fn scene_info(&self) -> Option<&SceneInfo> {
        self.ready.get().map(|r| &r.info)
    }

    /// The environment this backend runs in.
    pub fn venv(&self) -> &Path {
        &self.venv
    }

    fn launch(&self, variant: &str, llvm: &venv::Llvm) -> Launch {
        let defines = defines_json(&self.defines);
        let (plugin, integrator) = match &self.options.plugin {
            Some((f, t)) => (json!(f.display().to_string()), json!(t)),
            None => (Value::Null, Value::Null),
        };
        Launch {
            python: venv::python(&self.venv),
            script: self.scratch.path().join("ppm_worker.py"),
            env: llvm_env(llvm),
            load: json!({
                "cmd": "load",
                "scene": self.scene.display().to_string(),
                "defines": defines,
                "variant": variant,
                "threads": 0,
                "size": self.size.map(|(w, h)| vec![w, h]),
                "plugin": plugin,
                "integrator": integrator,
            }),
        }
    }

    fn start(&self, launch: &Launch) -> Result<(Worker, Value), WorkerError> {
        let n = self.started.fetch_add(1, Ordering::SeqCst);
        let log = self.scratch.path().join(format!("worker-{n}.log"));
        Worker::start(launch, &log)
    }

    /// Starts the first worker: finds the variant that runs here, loads the
    /// scene, and learns what the driver needs from it.
    fn prepare(&self) -> Result<Ready, BackendError> {
        let first = start_first(
            &self.venv,
            self.options.variant.as_deref(),
            &|variant, llvm| self.launch(variant, llvm),
            &|launch| self.start(launch),
        )?;
        let info: SceneInfo = serde_json::from_value(first.reply).map_err(|e| {
            BackendError::Unavailable(format!(
                "the Mitsuba worker's load reply is not understood: {e}"
            ))
        })?;
        self.idle.lock().unwrap().push(first.worker);
        Ok(Ready {
            launch: first.launch,
            info,
            warnings: first.warnings,
        })
    }

    fn ready(&self) -> Result<&Ready, BackendError> {
        if let Some(r) = self.ready.get() {
            return Ok(r);
        }
        let r = self.prepare()?;
        Ok(self.ready.get_or_init(|| r))
    }

    /// An idle worker, or a new one.
    fn take(&self, ready: &Ready) -> Result<Worker, WorkerError> {
        if let Some(w) = self.idle.lock().unwrap().pop() {
            return Ok(w);
        }
        self.start(&ready.launch).map(|(w, _)| w)
    }
}

/// A started worker and its reply to the load request.
pub type Loaded = Result<(Worker, Value), WorkerError>;

/// The first worker of a run, started with the variant that runs here.
pub struct Started {
    /// What started it (to start more alike).
    pub launch: Launch,
    pub worker: Worker,
    /// Its reply to the load request.
    pub reply: Value,
    /// Why the variant is not the one asked for, if it is not.
    pub warnings: Vec<String>,
}

/// Starts the first worker in the environment `venv` with the variant
/// `explicit` (refused if it needs an LLVM library and there is none), or
/// with [`DEFAULT_VARIANT`], falling back to [`FALLBACK_VARIANT`] with a
/// warning when no LLVM library is found or the LLVM variant cannot start.
/// `launch` says how to start a worker of a variant, `start` starts one.
/// Every failure is [`BackendError::Unavailable`], saying what to do.
pub fn start_first(
    venv_dir: &Path,
    explicit: Option<&str>,
    launch: &dyn Fn(&str, &venv::Llvm) -> Launch,
    start: &dyn Fn(&Launch) -> Loaded,
) -> Result<Started, BackendError> {
    let unavailable = BackendError::Unavailable;
    if !venv::python(venv_dir).is_file() {
        let (m, _) = venv::pinned_versions();
        return Err(unavailable(format!(
            "no Mitsuba environment at {}: run `{}` first (it installs Mitsuba {m} from PyPI \
             into that virtual environment), or scripts/install-deps.sh",
            venv_dir.display(),
            venv::setup_command(venv_dir)
        )));
    }
    let llvm = venv::find_llvm();
    let mut warnings = Vec::new();
    let mut variant = explicit.unwrap_or(DEFAULT_VARIANT).to_string();
    if variant.starts_with("llvm") && llvm.path().is_none() {
        if explicit.is_some() {
            return Err(unavailable(format!(
                "--mitsuba-variant {variant} needs an LLVM library: {}",
                llvm.missing_reason()
            )));
        }
        warnings.push(fallback_warning(&llvm.missing_reason()));
        variant = FALLBACK_VARIANT.to_string();
    }
    let mut chosen = launch(&variant, &llvm);
    let first = match start(&chosen) {
        Err(e @ (WorkerError::Died(_) | WorkerError::Refused { .. }))
            if explicit.is_none() && variant.starts_with("llvm") && is_variant_failure(&e) =>
        {
            warnings.push(fallback_warning(&format!(
                "{variant} could not start ({e})"
            )));
            chosen = launch(FALLBACK_VARIANT, &llvm);
            start(&chosen)
        }
        other => other,
    };
    let (worker, reply) = first.map_err(|e| match e {
        WorkerError::Refused { message, .. } => unavailable(message),
        WorkerError::Died(m) => {
            unavailable(format!("the Mitsuba worker could not load the scene: {m}"))
        }
    })?;
    Ok(Started {
        launch: chosen,
        worker,
        reply,
        warnings,
    })
}

fn fallback_warning(why: &str) -> String {
    format!(
        "{why}; rendering with {FALLBACK_VARIANT}, which is about a hundred times slower than {DEFAULT_VARIANT}"
    )
}

/// Whether a failure to start says the variant itself cannot run (no or a
/// broken LLVM library), rather than that the scene is wrong.
fn is_variant_failure(e: &WorkerError) -> bool {
    match e {
        WorkerError::Died(_) => true,
        WorkerError::Refused { kind, .. } => kind == "variant",
    }
}

impl Backend for MitsubaBackend {
    fn name(&self) -> &'static str {
        "mitsuba"
    }

    /// The variant, the Mitsuba and Dr.Jit versions, the adapters, a user
    /// plugin and the image size determine the images.
    fn identity(&self) -> String {
        let (variant, versions, size) = match self.ready.get() {
            Some(r) => (
                r.info.variant.clone(),
                format!("mitsuba {} drjit {}", r.info.mitsuba, r.info.drjit),
                format!("{}x{}", r.info.width, r.info.height),
            ),
            None => {
                let (m, d) = venv::pinned_versions();
                (
                    self.options
                        .variant
                        .clone()
                        .unwrap_or(DEFAULT_VARIANT.into()),
                    format!("mitsuba {m} drjit {d}"),
                    self.size
                        .map_or("scene".into(), |(w, h)| format!("{w}x{h}")),
                )
            }
        };
        let adapters = content_hash(format!("{WORKER_PY}{DIRECT_PY}").as_bytes());
        let plugin = match &self.options.plugin {
            Some((f, t)) => format!(
                " plugin {t} {}",
                std::fs::read(f).map_or("unreadable".into(), |b| content_hash(&b))
            ),
            None => String::new(),
        };
        format!("mitsuba {variant} {versions} adapters {adapters}{plugin} {size}")
    }

    fn preflight(&self) -> Result<(), BackendError> {
        self.ready().map(|_| ())
    }

    /// One worker: Dr.Jit uses every core inside it.
    fn default_jobs(&self) -> usize {
        1
    }

    /// [`default_photon_count`] for the sensor's film (known after the
    /// preflight; [`PHOTONS_AT_256`] before it).
    fn default_photons(&self) -> u64 {
        self.image_size()
            .map_or(PHOTONS_AT_256, |(w, h)| default_photon_count(w, h))
    }

    fn warnings(&self, _photons: u64) -> Vec<String> {
        self.ready
            .get()
            .map(|r| r.warnings.iter().chain(&r.info.warnings).cloned().collect())
            .unwrap_or_default()
    }

    fn image_size(&self) -> Option<(usize, usize)> {
        self.ready.get().map(|r| (r.info.width, r.info.height))
    }

    /// The sensor's sample count, for the worker's own integrator (a
    /// `--mitsuba-plugin` or `mitsuba-path` samples as it likes).
    fn eye_samples(&self) -> Option<u32> {
        let ready = self.ready.get()?;
        self.options.plugin.is_none().then_some(ready.info.spp)
    }

    /// The worker's buffers: 64 bytes per eye sample, and per photon about
    /// four hits of 96 bytes (the record, sort keys and permutation).
    fn memory_needed(&self, photons: u64, eye_samples: Option<u32>) -> Option<u64> {
        let i = &self.ready.get()?.info;
        let spp = u64::from(eye_samples.unwrap_or(i.spp));
        let samples = i.width as u64 * i.height as u64 * spp;
        Some(
            samples
                .saturating_mul(64)
                .saturating_add(photons.saturating_mul(4 * 96)),
        )
    }

    /// The built-in backend's rule, from the scene as Mitsuba loaded it.
    fn default_radius(&self, photons: u64) -> Option<f64> {
        let i = &self.ready.get()?.info;
        Some(default_reference_radius(
            i.diffuse_area,
            i.footprint,
            i.bounding_radius,
            photons,
        ))
    }

    fn render(&self, spec: &IterationSpec, ctl: &Control) -> Result<Image, BackendError> {
        let ready = self.ready()?;
        if self.options.plugin.is_some() && spec.kernel != Kernel::Box {
            return Err(BackendError::Unavailable(format!(
                "--kernel {}: a --mitsuba-plugin integrator gets only radius, seed, photons and \
                 iteration, so it chooses its own kernel; leave --kernel at box",
                spec.kernel
            )));
        }
        let output = spec.work_dir.join(format!("mitsuba-{}.rgb", spec.index));
        let request = json!({
            "cmd": "render",
            "iteration": spec.index,
            // Mitsuba's integer properties are signed 64-bit.
            "seed": spec.seed & (i64::MAX as u64),
            "radius": spec.radius,
            "photons": spec.photons,
            // null: the sensor's sample count.
            "spp": spec.eye_samples,
            "kernel": spec.kernel.name(),
            "threads": spec.threads,
            "output": output.display().to_string(),
        });
        let mut died = String::new();
        for _attempt in 0..2 {
            if ctl.is_cancelled() {
                return Err(BackendError::Cancelled);
            }
            let mut w = match self.take(ready) {
                Ok(w) => w,
                Err(e) => {
                    died = e.to_string();
                    continue;
                }
            };
            match w.request(&request, Some(ctl)) {
                Ok(reply) => {
                    self.idle.lock().unwrap().push(w);
                    if let Some(s) = reply.get("seconds").and_then(Value::as_f64) {
                        ctl.set_renderer_seconds(s);
                    }
                    let image = read_raw_rgb(&output, &reply).map_err(|e| {
                        BackendError::Failed(format!("the Mitsuba worker's image: {e}"))
                    });
                    let _ = std::fs::remove_file(&output);
                    return image;
                }
                Err(WorkerError::Refused { message, .. }) => {
                    self.idle.lock().unwrap().push(w);
                    let _ = std::fs::remove_file(&output);
                    return Err(BackendError::Failed(message));
                }
                Err(WorkerError::Died(m)) => {
                    let _ = std::fs::remove_file(&output);
                    if ctl.is_cancelled() {
                        return Err(BackendError::Cancelled);
                    }
                    died = m;
                }
            }
        }
        Err(BackendError::Failed(format!(
            "{died} (a new worker was started and the iteration retried once)"
        )))
    }
}

/// Reads the raw image a worker wrote: `width * height * 3` little-endian
/// `f32`, with the size from its reply, checked against the file's length
/// before anything is allocated.
pub fn read_raw_rgb(path: &Path, reply: &Value) -> Result<Image, String> {
    let dim = |k: &str| reply.get(k).and_then(Value::as_u64).unwrap_or(0);
    let (w, h) = (dim("width"), dim("height"));
    let len = std::fs::metadata(path)
        .map_err(|e| format!("cannot read {}: {e}", path.display()))?
        .len();
    let want = w.checked_mul(h).and_then(|p| p.checked_mul(12));
    if w == 0 || h == 0 || want != Some(len) {
        return Err(format!(
            "{} holds {len} bytes, not the {w}x{h} RGB float image the worker announced",
            path.display()
        ));
    }
    let bytes = std::fs::read(path).map_err(|e| format!("cannot read {}: {e}", path.display()))?;
    let data = bytes
        .chunks_exact(4)
        .map(|b| f32::from_le_bytes([b[0], b[1], b[2], b[3]]))
        .collect();
    Ok(Image {
        width: w as usize,
        height: h as usize,
        data,
    })
}

/// `doctor`'s line: the environment, the versions and the variant a run
/// would use, or what is missing and the command that fixes it.
pub fn probe(venv_dir: &Path) -> Result<String, String> {
    let (m, d) = venv::installed_versions(venv_dir)?;
    let (pm, pd) = venv::pinned_versions();
    let stale = if (m.as_str(), d.as_str()) != (pm.as_str(), pd.as_str()) {
        format!(
            " (this build pins mitsuba {pm}, drjit {pd}: run `{}`)",
            venv::setup_command(venv_dir)
        )
    } else {
        String::new()
    };
    let llvm = venv::find_llvm();
    let variant = match llvm.path() {
        Some(p) => format!("{DEFAULT_VARIANT} with {}", p.display()),
        None => format!("{FALLBACK_VARIANT} ({})", llvm.missing_reason()),
    };
    Ok(format!(
        "Mitsuba {m}, Dr.Jit {d} in {}{stale}; variant {variant}",
        venv_dir.display()
    ))
}
