//! `ppm-drive reference`: an independent reference image from Mitsuba 3's
//! own `path` integrator (`volpath` when the scene has participating
//! media), the ground truth the photon mappers are measured against.
//!
//! One worker (`adapters/mitsuba/reference.py`, with the protocol of
//! [`worker`]) loads the scene with its `<integrator>` replaced and renders N
//! samples per pixel in passes of P; pass k (from 0) uses Mitsuba's seed
//! S * 65536 + k, so passes are independent and the image is a function of
//! (scene, N, P, S, variant, Mitsuba version). The passes are averaged in
//! f64 by an [`Accumulator`], each weighted by its samples (only a short
//! last pass weighs less), so that with the box filter the average equals
//! one render of N spp. After every pass the accumulator is saved to
//! `OUT.ppmacc` and the average to OUT, both atomically: an interrupted
//! reference loses at most the pass in flight, and `--resume` goes on from
//! the saved state if it is the same reference ([`Identity`]). The spread
//! between the passes gives the noise estimate
//! ([`Accumulator::relative_noise`]).

use crate::accum::Accumulator;
use crate::backend::mitsuba::worker::{Launch, Worker, WorkerError};
use crate::backend::mitsuba::{self, REFERENCE_PY, WORKER_PY, read_raw_rgb, venv};
use crate::backend::{BackendError, Control};
use crate::error::{DriveError, input};
use crate::image::{Image, write_exr_with, write_png};
use crate::run::config::Outputs;
use crate::run::state::content_hash;
use serde::{Deserialize, Serialize};
use serde_json::{Value, json};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

/// Pass k renders with Mitsuba seed `seed * SEED_STRIDE + k`.
pub const SEED_STRIDE: u64 = 65536;
/// The largest `--seed` (the pass seeds are 32-bit).
pub const MAX_SEED: u64 = SEED_STRIDE - 1;
/// At most this many passes (so that the seeds of two `--seed`s never meet).
pub const MAX_PASSES: u64 = SEED_STRIDE;
/// `--pass-spp` unless given.
pub const DEFAULT_PASS_SPP: u64 = 1024;
/// The state file is the output's name with this appended.
pub const STATE_SUFFIX: &str = ".ppmacc";
pub use crate::accum::LIT_FRACTION;

/// A validated `reference` command.
#[derive(Clone, Debug)]
pub struct Reference {
    pub scene: PathBuf,
    /// Samples per pixel in all (N).
    pub spp: u64,
    /// Samples per pixel of each pass (P, at most N).
    pub pass_spp: u64,
    pub seed: u64,
    pub defines: Vec<(String, String)>,
    /// `--mitsuba-variant`; `None` = llvm_ad_rgb, else scalar_rgb.
    pub variant: Option<String>,
    pub venv: PathBuf,
    pub output: PathBuf,
    pub preview: Option<PathBuf>,
    pub resume: bool,
    /// The command line, for the resume hint and the EXR header.
    pub command: Vec<String>,
}

impl Reference {
    pub fn passes(&self) -> u64 {
        self.spp.div_ceil(self.pass_spp)
    }

    /// The samples of pass `k` (from 0): P, or what is left for the last.
    pub fn pass_samples(&self, k: u64) -> u64 {
        self.pass_spp.min(self.spp - k * self.pass_spp)
    }

    /// Mitsuba's seed for pass `k`.
    pub fn pass_seed(&self, k: u64) -> u64 {
        self.seed * SEED_STRIDE + k
    }

    /// `OUT.ppmacc`, next to the output.
    pub fn state_path(&self) -> PathBuf {
        let mut name = self.output.file_name().unwrap_or_default().to_os_string();
        name.push(STATE_SUFFIX);
        self.output.with_file_name(name)
    }

    /// The command that continues this reference.
    pub fn resume_command(&self) -> String {
        let mut words = self.command.clone();
        if !words.iter().any(|w| w == "--resume") {
            words.push("--resume".into());
        }
        shlex::try_join(words.iter().map(String::as_str)).unwrap_or_else(|_| words.join(" "))
    }

    /// Every check that needs neither Mitsuba nor the state file.
    pub fn validate(&self) -> Result<(), DriveError> {
        if self.spp == 0 {
            return Err(input("--spp must be at least 1"));
        }
        if self.pass_spp == 0 {
            return Err(input("--pass-spp must be at least 1"));
        }
        if self.passes() > MAX_PASSES {
            return Err(input(format!(
                "--spp {} in passes of {} makes {} passes, more than the {MAX_PASSES} one seed \
                 has: give a larger --pass-spp",
                self.spp,
                self.pass_spp,
                self.passes()
            )));
        }
        if self.seed > MAX_SEED {
            return Err(input(format!(
                "--seed {} is too large: pass k renders with Mitsuba seed S * 65536 + k, \
                 a 32-bit number, so S is at most {MAX_SEED}",
                self.seed
            )));
        }
        if !self.scene.is_file() {
            return Err(input(format!(
                "scene {} does not exist or is not a file",
                self.scene.display()
            )));
        }
        let outputs = Outputs {
            image: Some(self.output.clone()),
            preview: self.preview.clone(),
            ..Outputs::none()
        };
        outputs.check(&[("the scene", &self.scene)])?;
        let state = self.state_path();
        crate::fsutil::check_writable(&state)
            .map_err(|e| input(format!("the state file {}: {e}", state.display())))
    }
}

/// Everything that determines the reference: a saved state is continued
/// only when its identity is the command line's.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Identity {
    /// The scene path as given (informational; the hash is compared).
    pub scene: String,
    /// FNV-1a 64 of the scene file's bytes.
    pub scene_hash: String,
    pub spp: u64,
    pub pass_spp: u64,
    pub seed: u64,
    pub defines: Vec<(String, String)>,
    /// The variant that renders ("" before Mitsuba says, unless given).
    pub variant: String,
    /// Mitsuba's version ("" before Mitsuba says).
    pub mitsuba: String,
    /// Hash of the adapter files.
    pub adapter: String,
}

impl Identity {
    /// The first field that differs from `now`, as (what, saved, now);
    /// fields `now` does not know yet (empty) are not compared.
    pub fn difference(&self, now: &Identity) -> Option<(&'static str, String, String)> {
        let fields = [
            (
                "the scene (file contents)",
                format!("{} [{}]", self.scene, self.scene_hash),
                format!("{} [{}]", now.scene, now.scene_hash),
                self.scene_hash != now.scene_hash,
            ),
            (
                "--spp",
                self.spp.to_string(),
                now.spp.to_string(),
                self.spp != now.spp,
            ),
            (
                "--pass-spp",
                self.pass_spp.to_string(),
                now.pass_spp.to_string(),
                self.pass_spp != now.pass_spp,
            ),
            (
                "--seed",
                self.seed.to_string(),
                now.seed.to_string(),
                self.seed != now.seed,
            ),
            (
                "the scene parameters (-D)",
                format!("{:?}", self.defines),
                format!("{:?}", now.defines),
                self.defines != now.defines,
            ),
            (
                "the Mitsuba variant",
                self.variant.clone(),
                now.variant.clone(),
                !now.variant.is_empty() && self.variant != now.variant,
            ),
            (
                "the Mitsuba version",
                self.mitsuba.clone(),
                now.mitsuba.clone(),
                !now.mitsuba.is_empty() && self.mitsuba != now.mitsuba,
            ),
            (
                "the reference adapter (this build's adapters/mitsuba/reference.py)",
                self.adapter.clone(),
                now.adapter.clone(),
                self.adapter != now.adapter,
            ),
        ];
        fields
            .into_iter()
            .find(|f| f.3)
            .map(|(what, a, b, _)| (what, a, b))
    }
}

/// The JSON header of the state file.
#[derive(Clone, Debug, Serialize, Deserialize)]
struct Header {
    kind: String,
    identity: Identity,
    /// Wall and CPU seconds of the runs so far (all sessions).
    wall_seconds: f64,
    cpu_seconds: f64,
    sessions: u64,
}

const KIND: &str = "ppm-drive reference";

/// What the worker says after loading the scene.
#[derive(Clone, Debug, Deserialize)]
pub struct SceneInfo {
    pub variant: String,
    pub mitsuba: String,
    pub width: usize,
    pub height: usize,
    /// `path` or `volpath`.
    pub integrator: String,
    pub max_depth: i64,
    pub rr_depth: i64,
    pub warnings: Vec<String>,
}

/// The noise line of the summary.
pub fn noise_text(acc: &Accumulator) -> String {
    match acc.relative_noise(LIT_FRACTION) {
        Some(n) => format!(
            "noise: relative standard error {:.5} ({:.2} %) per pixel, estimated from the spread \
             between the {} passes: RMS of |standard error| / |value| (RGB) over the {} of {} \
             pixels whose luminance is at least 1/4 of the mean luminance",
            n.relative,
            100.0 * n.relative,
            acc.count,
            n.lit,
            n.pixels
        ),
        None if acc.count < 2 => "noise: not estimated: one pass has no spread to measure \
             (give a --pass-spp below --spp for an estimate)"
            .to_string(),
        None => "noise: not estimated: the image is black".to_string(),
    }
}

/// "1 pass", "2 passes".
fn passes(n: u64) -> String {
    if n == 1 {
        "1 pass".into()
    } else {
        format!("{n} passes")
    }
}

/// Renders the reference `r`, stopping at `interrupt`; returns the summary.
pub fn reference(r: &Reference, interrupt: &AtomicBool) -> Result<String, DriveError> {
    let clocks = (Instant::now(), crate::os::tree_cpu_seconds());
    r.validate()?;
    let bytes = std::fs::read(&r.scene)
        .map_err(|e| input(format!("cannot read scene {}: {e}", r.scene.display())))?;
    let mut id = Identity {
        scene: r.scene.display().to_string(),
        scene_hash: content_hash(&bytes),
        spp: r.spp,
        pass_spp: r.pass_spp,
        seed: r.seed,
        defines: r.defines.clone(),
        variant: r.variant.clone().unwrap_or_default(),
        mitsuba: String::new(),
        adapter: content_hash(format!("{REFERENCE_PY}{WORKER_PY}").as_bytes()),
    };
    let saved = open_state(r, &id)?;
    crate::fsutil::remove_stale_scratch();
    let scratch = tempfile::Builder::new()
        .prefix(&crate::fsutil::scratch_prefix("reference"))
        .tempdir()
        .map_err(|e| DriveError::Runtime(format!("cannot create a scratch directory: {e}")))?;
    for (name, text) in [("reference.py", REFERENCE_PY), ("ppm_worker.py", WORKER_PY)] {
        let p = scratch.path().join(name);
        std::fs::write(&p, text)
            .map_err(|e| DriveError::Runtime(format!("cannot write {}: {e}", p.display())))?;
    }
    let ctl = Control::default();
    let done = AtomicBool::new(false);
    std::thread::scope(|s| {
        s.spawn(|| watch(interrupt, &ctl, &done));
        let result = start(r, scratch.path(), &ctl).and_then(|(worker, info, warnings)| {
            id.variant = info.variant.clone();
            id.mitsuba = info.mitsuba.clone();
            let session = Session {
                r,
                id: &id,
                info: &info,
                scratch: scratch.path(),
                ctl: &ctl,
                clocks,
            };
            session.run(worker, &warnings, saved)
        });
        done.store(true, Ordering::SeqCst);
        result
    })
}

/// Cancels `ctl` (killing the worker's process group) when `interrupt`
/// rises; returns when it did, or when `done` is set.
fn watch(interrupt: &AtomicBool, ctl: &Control, done: &AtomicBool) {
    while !done.load(Ordering::SeqCst) {
        if interrupt.load(Ordering::SeqCst) {
            ctl.cancel();
            return;
        }
        std::thread::sleep(Duration::from_millis(20));
    }
}

/// The saved state to continue, after the checks that need no Mitsuba:
/// none without `--resume` (an existing one is an error then).
fn open_state(r: &Reference, id: &Identity) -> Result<Option<(Accumulator, Header)>, DriveError> {
    let path = r.state_path();
    let exists = path.exists();
    if !r.resume {
        if exists {
            return Err(input(format!(
                "{} holds the passes of an unfinished reference: continue it with `{}`, or delete \
                 it to start over",
                path.display(),
                r.resume_command()
            )));
        }
        return Ok(None);
    }
    if !exists {
        return Err(input(format!(
            "--resume: there is no state file {} to continue; run without --resume to start",
            path.display()
        )));
    }
    let (acc, bytes) = Accumulator::load(&path).map_err(input)?;
    let header: Header = serde_json::from_slice(&bytes)
        .ok()
        .filter(|h: &Header| h.kind == KIND)
        .ok_or_else(|| {
            input(format!(
                "{} is not the state of a `ppm-drive reference`: delete it, or write the \
                 reference elsewhere with -o",
                path.display()
            ))
        })?;
    check_same(&path, &header.identity, id)?;
    if acc.count > r.passes() {
        return Err(input(format!(
            "{} holds {} passes, more than the {} of this reference: it is damaged; delete it",
            path.display(),
            acc.count,
            r.passes()
        )));
    }
    Ok(Some((acc, header)))
}

/// Refuses to continue a state whose identity is not `now`'s.
fn check_same(path: &Path, saved: &Identity, now: &Identity) -> Result<(), DriveError> {
    match saved.difference(now) {
        None => Ok(()),
        Some((what, was, is)) => Err(input(format!(
            "cannot resume: {what} differs ({}: {was}, now: {is}); rerun with the original \
             value, or delete {} to start over",
            path.display(),
            path.display()
        ))),
    }
}

/// Starts the worker with the variant that runs here and loads the scene.
fn start(
    r: &Reference,
    scratch: &Path,
    ctl: &Control,
) -> Result<(Worker, SceneInfo, Vec<String>), DriveError> {
    let defines = mitsuba::defines_json(&r.defines);
    let scene = std::path::absolute(&r.scene)
        .map_err(|e| input(format!("cannot resolve {}: {e}", r.scene.display())))?;
    let launch = |variant: &str, llvm: &venv::Llvm| Launch {
        python: venv::python(&r.venv),
        script: scratch.join("reference.py"),
        env: mitsuba::llvm_env(llvm),
        load: json!({
            "cmd": "load",
            "scene": scene.display().to_string(),
            "defines": defines,
            "variant": variant,
        }),
    };
    let start = |l: &Launch| Worker::start_with(l, &scratch.join("worker.log"), Some(ctl));
    let first = mitsuba::start_first(&r.venv, r.variant.as_deref(), &launch, &start);
    if ctl.is_cancelled() {
        return Err(DriveError::Interrupted(
            "interrupted while Mitsuba loaded the scene; nothing new was rendered".into(),
        ));
    }
    let first = first.map_err(|e| match e {
        BackendError::Unavailable(m) | BackendError::Failed(m) => input(m),
        other => input(other.to_string()),
    })?;
    let info: SceneInfo = serde_json::from_value(first.reply).map_err(|e| {
        DriveError::Runtime(format!(
            "the Mitsuba reference worker's load reply is not understood: {e}"
        ))
    })?;
    Ok((first.worker, info, first.warnings))
}

/// A reference with its worker started.
struct Session<'a> {
    r: &'a Reference,
    id: &'a Identity,
    info: &'a SceneInfo,
    scratch: &'a Path,
    ctl: &'a Control,
    /// Wall clock and process-tree CPU seconds when the command started.
    clocks: (Instant, f64),
}

impl Session<'_> {
    /// Checks the saved state against what Mitsuba said, renders the
    /// missing passes, and returns the summary.
    fn run(
        &self,
        worker: Worker,
        warnings: &[String],
        saved: Option<(Accumulator, Header)>,
    ) -> Result<String, DriveError> {
        let (r, info) = (self.r, self.info);
        let (mut acc, mut header) = self.continued(saved)?;
        header.sessions += 1;
        for w in warnings.iter().chain(&info.warnings) {
            eprintln!("warning: {w}");
        }
        eprint!("{}", self.banner(acc.count));
        let (wall0, cpu0) = self.clocks;
        let (wall_before, cpu_before) = (header.wall_seconds, header.cpu_seconds);
        let mut worker = Some(worker);
        for k in acc.count..r.passes() {
            let (img, seconds) = self.pass(worker.as_mut().expect("the worker runs"), k, &acc)?;
            acc.add(&img);
            header.wall_seconds = wall_before + wall0.elapsed().as_secs_f64();
            header.cpu_seconds = cpu_before + crate::os::tree_cpu_seconds() - cpu0;
            self.save(&acc, &header)?;
            let spp: u64 = (0..=k).map(|j| r.pass_samples(j)).sum();
            let left = header.wall_seconds / spp as f64 * (r.spp - spp) as f64;
            eprintln!(
                "pass {}/{}: {} spp in {seconds:.1} s; {spp}/{} spp, {:.1} s so far, about \
                 {left:.0} s to go",
                k + 1,
                r.passes(),
                r.pass_samples(k),
                r.spp,
                header.wall_seconds
            );
        }
        // The worker is waited for, so that its CPU time is counted.
        drop(worker.take());
        header.wall_seconds = wall_before + wall0.elapsed().as_secs_f64();
        header.cpu_seconds = cpu_before + crate::os::tree_cpu_seconds() - cpu0;
        self.write_images(&acc, &header)?;
        let _ = std::fs::remove_file(r.state_path());
        Ok(self.summary(&acc, &header))
    }

    /// The saved state, checked against what Mitsuba said, or a new one.
    fn continued(
        &self,
        saved: Option<(Accumulator, Header)>,
    ) -> Result<(Accumulator, Header), DriveError> {
        let (info, state) = (self.info, self.r.state_path());
        match saved {
            Some((acc, header)) => {
                check_same(&state, &header.identity, self.id)?;
                if (acc.width, acc.height) != (info.width, info.height) {
                    return Err(input(format!(
                        "cannot resume: {} holds a {}x{} image, the scene renders {}x{}; delete it \
                         to start over",
                        state.display(),
                        acc.width,
                        acc.height,
                        info.width,
                        info.height
                    )));
                }
                Ok((acc, header))
            }
            None => Ok((
                Accumulator::new(info.width, info.height),
                Header {
                    kind: KIND.into(),
                    identity: self.id.clone(),
                    wall_seconds: 0.0,
                    cpu_seconds: 0.0,
                    sessions: 0,
                },
            )),
        }
    }

    /// What is rendered, before the first pass.
    fn banner(&self, done: u64) -> String {
        let (r, i) = (self.r, self.info);
        let depth = if i.max_depth < 0 {
            "unlimited".to_string()
        } else {
            i.max_depth.to_string()
        };
        let media = if i.integrator == "volpath" {
            " (the scene has participating media)"
        } else {
            ""
        };
        let resumed = if done > 0 {
            format!("; resuming after pass {done}")
        } else {
            String::new()
        };
        format!(
            "reference: {}, {}x{}, Mitsuba {} {}\nintegrator: {}{media}, max_depth {depth}, \
             rr_depth {}\npasses: {} of {} spp for {} spp, Mitsuba seeds {} * 65536 + pass{resumed}\n",
            r.scene.display(),
            i.width,
            i.height,
            i.mitsuba,
            i.variant,
            i.integrator,
            i.rr_depth,
            r.passes(),
            r.pass_spp,
            r.spp,
            r.seed
        )
    }

    /// Renders pass `k`, weighted by its samples; also Mitsuba's seconds.
    fn pass(
        &self,
        worker: &mut Worker,
        k: u64,
        acc: &Accumulator,
    ) -> Result<(Image, f64), DriveError> {
        let r = self.r;
        if self.ctl.is_cancelled() {
            return Err(self.interrupted(acc));
        }
        let n = r.pass_samples(k);
        let raw = self.scratch.join(format!("pass-{k}.rgb"));
        let request = json!({
            "cmd": "render",
            "spp": n,
            "seed": r.pass_seed(k),
            "output": raw.display().to_string(),
        });
        let reply = match worker.request(&request, Some(self.ctl)) {
            Ok(reply) => reply,
            Err(WorkerError::Died(_)) if self.ctl.is_cancelled() => {
                return Err(self.interrupted(acc));
            }
            Err(e) => return Err(self.failed(k, &e.to_string(), acc)),
        };
        let img = read_raw_rgb(&raw, &reply);
        let _ = std::fs::remove_file(&raw);
        let mut img = img.map_err(|e| self.failed(k, &e, acc))?;
        if img.data.iter().any(|v| !v.is_finite()) {
            return Err(self.failed(k, "Mitsuba's image has NaN or infinite values", acc));
        }
        // Pass k stands for n of the N samples: weight n * passes / N.
        let weight = (n * r.passes()) as f64 / r.spp as f64;
        if weight != 1.0 {
            img.data
                .iter_mut()
                .for_each(|v| *v = (*v as f64 * weight) as f32);
        }
        Ok((
            img,
            reply.get("seconds").and_then(Value::as_f64).unwrap_or(0.0),
        ))
    }

    /// Where the finished passes are, and how to continue.
    fn kept(&self, acc: &Accumulator) -> String {
        let (noun, verb) = if acc.count == 1 {
            ("pass", "is")
        } else {
            ("passes", "are")
        };
        format!(
            "the {} finished {noun} {verb} saved in {} and {}; continue with: {}",
            acc.count,
            self.r.state_path().display(),
            self.r.output.display(),
            self.r.resume_command()
        )
    }

    fn interrupted(&self, acc: &Accumulator) -> DriveError {
        DriveError::Interrupted(if acc.count == 0 {
            "interrupted before the first pass finished; nothing was written".into()
        } else {
            format!("interrupted; {}", self.kept(acc))
        })
    }

    fn failed(&self, k: u64, why: &str, acc: &Accumulator) -> DriveError {
        DriveError::Runtime(if acc.count == 0 {
            format!("pass 1 failed: {why}")
        } else {
            format!("pass {} failed: {why}; {}", k + 1, self.kept(acc))
        })
    }

    /// Saves the state and writes the images, each atomically.
    fn save(&self, acc: &Accumulator, header: &Header) -> Result<(), DriveError> {
        let state = self.r.state_path();
        let bytes = serde_json::to_vec(header).expect("the header serialises");
        acc.save(&state, &bytes).map_err(|e| {
            DriveError::Runtime(format!(
                "cannot write the state file {}: {e}",
                state.display()
            ))
        })?;
        self.write_images(acc, header)
    }

    fn write_images(&self, acc: &Accumulator, header: &Header) -> Result<(), DriveError> {
        let (r, i) = (self.r, self.info);
        let mean = acc.mean();
        let spp: u64 = (0..acc.count).map(|k| r.pass_samples(k)).sum();
        let attributes: Vec<(String, String)> = [
            (
                "command",
                shlex::try_join(r.command.iter().map(String::as_str)).unwrap_or_default(),
            ),
            ("integrator", i.integrator.clone()),
            ("variant", i.variant.clone()),
            ("mitsuba_version", i.mitsuba.clone()),
            ("spp", spp.to_string()),
            ("pass_spp", r.pass_spp.to_string()),
            ("seed", r.seed.to_string()),
            ("seconds", format!("{:.1}", header.wall_seconds)),
            ("cpu_seconds", format!("{:.1}", header.cpu_seconds)),
            (
                "params",
                r.defines
                    .iter()
                    .map(|(k, v)| format!("{k}={v}"))
                    .collect::<Vec<_>>()
                    .join(" "),
            ),
        ]
        .into_iter()
        .map(|(k, v)| (format!("ppm_drive.{k}"), v))
        .collect();
        write_exr_with(&r.output, &mean, &attributes).map_err(|e| {
            DriveError::Runtime(format!("cannot write {}: {e}", r.output.display()))
        })?;
        if let Some(p) = &r.preview {
            write_png(p, &mean, 0.0)
                .map_err(|e| DriveError::Runtime(format!("cannot write {}: {e}", p.display())))?;
        }
        Ok(())
    }

    /// What `reference` prints when it is done.
    fn summary(&self, acc: &Accumulator, header: &Header) -> String {
        let r = self.r;
        let sessions = if header.sessions > 1 {
            format!(" over {} runs", header.sessions)
        } else {
            String::new()
        };
        let preview = r
            .preview
            .as_ref()
            .map_or(String::new(), |p| format!(" and {}", p.display()));
        format!(
            "reference: wrote {}{preview}: {}x{}, {} spp in {} of {} spp, {:.1} s wall, {:.1} s \
             CPU (Mitsuba's included){sessions}\n{}\n",
            r.output.display(),
            acc.width,
            acc.height,
            r.spp,
            passes(acc.count),
            r.pass_spp,
            header.wall_seconds,
            header.cpu_seconds,
            noise_text(acc)
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn reference(spp: u64, pass_spp: u64) -> Reference {
        Reference {
            scene: "scene.xml".into(),
            spp,
            pass_spp,
            seed: 3,
            defines: vec![],
            variant: None,
            venv: "venv".into(),
            output: "dir/ref.exr".into(),
            preview: None,
            resume: false,
            command: vec![
                "ppm-drive".into(),
                "reference".into(),
                "my scene.xml".into(),
            ],
        }
    }

    #[test]
    fn passes_cover_the_samples_with_distinct_seeds() {
        let r = reference(1000, 300);
        assert_eq!(r.passes(), 4);
        let samples: Vec<u64> = (0..4).map(|k| r.pass_samples(k)).collect();
        assert_eq!(samples, [300, 300, 300, 100]);
        assert_eq!(r.pass_seed(2), 3 * 65536 + 2);
        assert_eq!(r.state_path(), PathBuf::from("dir/ref.exr.ppmacc"));
        assert_eq!(
            r.resume_command(),
            "ppm-drive reference 'my scene.xml' --resume"
        );
    }

    #[test]
    fn identities_name_what_differs_and_skip_what_is_not_known_yet() {
        let a = Identity {
            scene: "s.xml".into(),
            scene_hash: "1".into(),
            spp: 256,
            pass_spp: 64,
            seed: 1,
            defines: vec![],
            variant: "llvm_ad_rgb".into(),
            mitsuba: "3.9.1".into(),
            adapter: "x".into(),
        };
        let mut b = a.clone();
        b.variant.clear();
        b.mitsuba.clear();
        assert_eq!(a.difference(&b), None);
        b.spp = 512;
        assert_eq!(
            a.difference(&b),
            Some(("--spp", "256".into(), "512".into()))
        );
        let mut c = a.clone();
        c.variant = "scalar_rgb".into();
        assert_eq!(a.difference(&c).unwrap().0, "the Mitsuba variant");
    }
}
