//! The validated configuration of a render: what the CLI turns its flags
//! into, and the only thing the driver reads. Every check that can be made
//! before rendering is made in [`RenderConfig::validate`].

use super::budget::{AtDeadline, Stop};
use crate::backend::BackendChoice;
use crate::error::{DriveError, input};
use crate::fsutil::{check_dir_writable, check_writable};
use crate::kernel::Kernel;
use crate::schedule::MAX_INDEX;
use std::path::{Path, PathBuf};
use std::time::Duration;

/// Where the results go.
#[derive(Clone, Debug, PartialEq)]
pub struct Outputs {
    /// Averaged image, 32-bit float EXR (`None` only for `--partial` runs
    /// without an explicit `--output`).
    pub image: Option<PathBuf>,
    /// Tonemapped sRGB PNG preview and its exposure in stops.
    pub preview: Option<PathBuf>,
    pub exposure: f32,
    /// Per-pixel standard error of the mean, EXR.
    pub std_error: Option<PathBuf>,
    /// JSON report.
    pub report: Option<PathBuf>,
    /// Accumulator file for `merge` (`--partial`).
    pub partial: Option<PathBuf>,
    /// Every iteration's record, one JSON object per line (`--records`).
    pub records: Option<PathBuf>,
}

impl Outputs {
    /// No files at all (a run measured in memory, as `bench` does).
    pub fn none() -> Outputs {
        Outputs {
            image: None,
            preview: None,
            exposure: 0.0,
            std_error: None,
            report: None,
            partial: None,
            records: None,
        }
    }

    /// The outputs asked for, with the flag that names each.
    fn named(&self) -> Vec<(&'static str, &PathBuf)> {
        [
            ("--output", &self.image),
            ("--preview", &self.preview),
            ("--std-error", &self.std_error),
            ("--report", &self.report),
            ("--partial", &self.partial),
            ("--records", &self.records),
        ]
        .into_iter()
        .filter_map(|(flag, p)| p.as_ref().map(|p| (flag, p)))
        .collect()
    }

    /// Checks, before any work, that every requested output has the right
    /// kind of name and can be written, and that no two of them, and none of
    /// them and an input (`inputs`: what names it, and the path), are the
    /// same file.
    pub fn check(&self, inputs: &[(&str, &Path)]) -> Result<(), DriveError> {
        for (flag, ext, what) in [
            ("--output", "exr", "the average is written as OpenEXR"),
            (
                "--std-error",
                "exr",
                "the standard error is written as OpenEXR",
            ),
            ("--preview", "png", "the preview is written as PNG"),
        ] {
            if let Some((_, p)) = self.named().into_iter().find(|(f, _)| *f == flag)
                && !p.extension().is_some_and(|e| e.eq_ignore_ascii_case(ext))
            {
                return Err(input(format!(
                    "{flag} {}: {what}; give the file a .{ext} name",
                    p.display()
                )));
            }
        }
        let outputs = self.named();
        for (flag, p) in &outputs {
            check_writable(p).map_err(|e| input(format!("{flag} {}: {e}", p.display())))?;
        }
        let key = |p: &Path| crate::fsutil::file_key(p);
        for (i, (flag, p)) in outputs.iter().enumerate() {
            let k = key(p);
            if let Some((other, _)) = outputs[..i].iter().find(|(_, q)| key(q) == k) {
                return Err(input(format!(
                    "{other} and {flag} are the same file ({}): one would overwrite the other",
                    p.display()
                )));
            }
            if let Some((what, _)) = inputs.iter().find(|(_, q)| key(q) == k) {
                return Err(input(format!(
                    "{flag} {} is {what}: writing it would destroy an input",
                    p.display()
                )));
            }
        }
        Ok(())
    }
}

/// Periodic, atomic saving of the accumulator and run state.
#[derive(Clone, Debug, PartialEq)]
pub struct CheckpointConfig {
    pub dir: PathBuf,
    /// Save after this many newly averaged iterations...
    pub every_iterations: u64,
    /// ...or when this much time has passed since the last save.
    pub every: Duration,
}

impl CheckpointConfig {
    pub const FILE: &'static str = "checkpoint.ppmacc";

    pub fn file(&self) -> PathBuf {
        self.dir.join(Self::FILE)
    }
}

/// `--photons`: a count per iteration, or `auto` (chosen by a pilot,
/// [`super::pilot`]).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum PhotonCount {
    Fixed(u64),
    Auto,
}

impl std::fmt::Display for PhotonCount {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            PhotonCount::Fixed(m) => write!(f, "{m}"),
            PhotonCount::Auto => f.write_str("auto"),
        }
    }
}

/// A fully specified render.
#[derive(Clone, Debug, PartialEq)]
pub struct RenderConfig {
    pub scene: PathBuf,
    pub backend: BackendChoice,
    /// 0 < α < 1; 2/3 is MSE-optimal on surfaces.
    pub alpha: f64,
    /// Reference radius r1 on surfaces; `None` lets the backend choose.
    pub radius: Option<f64>,
    /// Reference radius r1 in volumes; defaults to `radius`.
    pub radius3: Option<f64>,
    /// Photons per iteration; `None` = the backend's default.
    pub photons: Option<u64>,
    /// `--photons auto`: a pilot picks the count ([`super::pilot`]).
    pub photons_auto: bool,
    pub seed: u64,
    pub kernel: Kernel,
    /// `--clamp V`: limit each iteration's pixels so no channel exceeds V.
    pub clamp: Option<f64>,
    pub defines: Vec<(String, String)>,
    /// Required image size, if known in advance.
    pub size: Option<(usize, usize)>,
    /// Iterations in flight at once; `None` = the backend's default.
    pub jobs: Option<usize>,
    pub stop: Stop,
    pub at_deadline: AtDeadline,
    /// Render only these iterations (inclusive), for a distributed run.
    pub range: Option<(u64, u64)>,
    /// Kill an iteration that runs longer than this.
    pub iteration_timeout: Option<Duration>,
    /// Stop the run after this many failures in a row.
    pub max_consecutive_failures: u64,
    pub outputs: Outputs,
    pub checkpoint: Option<CheckpointConfig>,
    pub resume: bool,
    pub quiet: bool,
}

impl RenderConfig {
    /// A configuration with the CLI's defaults: 20 iterations, α = 0.7,
    /// seed 0, the backend's photon count, box kernel, output `ppm-drive.exr`, no
    /// checkpoint. The reference radius is left to the backend.
    pub fn new(scene: PathBuf, backend: BackendChoice) -> Self {
        RenderConfig {
            scene,
            backend,
            alpha: 0.7,
            radius: None,
            radius3: None,
            photons: None,
            photons_auto: false,
            seed: 0,
            kernel: Kernel::Box,
            clamp: None,
            defines: vec![],
            size: None,
            jobs: None,
            stop: Stop::Iterations(20),
            at_deadline: AtDeadline::Finish,
            range: None,
            iteration_timeout: None,
            max_consecutive_failures: 5,
            outputs: Outputs {
                image: Some(PathBuf::from("ppm-drive.exr")),
                ..Outputs::none()
            },
            checkpoint: None,
            resume: false,
            quiet: false,
        }
    }
}

/// The most iterations in flight at once (`--jobs`).
pub const MAX_JOBS: usize = 1024;

/// The machine's cores, as the thread pool sees them.
pub fn cores() -> usize {
    std::thread::available_parallelism().map_or(1, |n| n.get())
}

/// The refusal of `--photons auto` in a part of a distributed run
/// (`--range`, the tasks `slurm` submits): each part would measure its own
/// machine and could choose a different count.
pub fn auto_in_a_distributed_run() -> DriveError {
    input(
        "--photons auto measures this machine, so the parts of a distributed run \
         (--range, slurm) could choose different counts: give every part the same \
         --photons M (for instance the count a short local `ppm-drive render --photons auto` \
         run prints)",
    )
}

/// Checks α ∈ (0, 1) (Eq. 11 requires it).
pub fn check_alpha(alpha: f64) -> Result<(), DriveError> {
    if alpha.is_finite() && alpha > 0.0 && alpha < 1.0 {
        Ok(())
    } else {
        Err(input(format!(
            "--alpha must be strictly between 0 and 1 (got {alpha}); 2/3 is MSE-optimal, 0.7 the default"
        )))
    }
}

/// Checks a reference radius is a positive finite number.
pub fn check_radius(flag: &str, r: f64) -> Result<(), DriveError> {
    if r.is_finite() && r > 0.0 {
        Ok(())
    } else {
        Err(input(format!(
            "{flag} must be a positive finite radius in scene units (got {r})"
        )))
    }
}

/// Parses `A..B` (inclusive, 1-based).
pub fn parse_range(text: &str) -> Result<(u64, u64), DriveError> {
    let bad = || {
        input(format!(
            "--range '{text}' is not a range of iterations like 101..200"
        ))
    };
    let (a, b) = text.split_once("..").ok_or_else(bad)?;
    let b = b.strip_prefix('=').unwrap_or(b);
    let (a, b): (u64, u64) = (
        a.trim().parse().map_err(|_| bad())?,
        b.trim().parse().map_err(|_| bad())?,
    );
    if a == 0 || b < a {
        return Err(input(format!(
            "--range {text} is empty or starts below 1 (iterations count from 1)"
        )));
    }
    Ok((a, b))
}

/// Parses `WxH`.
pub fn parse_size(text: &str) -> Result<(usize, usize), DriveError> {
    let bad = || input(format!("--size '{text}' is not an image size like 640x480"));
    let (w, h) = text.split_once(['x', 'X']).ok_or_else(bad)?;
    let (w, h): (usize, usize) = (w.parse().map_err(|_| bad())?, h.parse().map_err(|_| bad())?);
    if w == 0 || h == 0 || w.checked_mul(h).is_none_or(|p| p > 1 << 28) {
        return Err(input(format!(
            "--size {text} must be between 1x1 and 2^28 pixels"
        )));
    }
    Ok((w, h))
}

/// Parses `name=value`.
pub fn parse_define(text: &str) -> Result<(String, String), DriveError> {
    match text.split_once('=') {
        Some((n, v)) if !n.is_empty() => Ok((n.to_string(), v.to_string())),
        _ => Err(input(format!("-D '{text}' must have the form name=value"))),
    }
}

impl RenderConfig {
    /// Every check that does not need the backend: parameters, the scene
    /// file, and that each output can be written. Creates nothing.
    pub fn validate(&self) -> Result<(), DriveError> {
        check_alpha(self.alpha)?;
        if let Some(r) = self.radius {
            check_radius("--radius", r)?;
        }
        if let Some(r) = self.radius3 {
            check_radius("--radius3", r)?;
        }
        if self.photons == Some(0) {
            return Err(input("--photons must be at least 1"));
        }
        if self.photons_auto && self.range.is_some() {
            return Err(auto_in_a_distributed_run());
        }
        if let Some(v) = self.clamp
            && !(v > 0.0 && v.is_finite())
        {
            return Err(input(format!("--clamp {v} must be a positive number")));
        }
        if self.jobs == Some(0) {
            return Err(input("--jobs must be at least 1"));
        }
        if let Some(j) = self.jobs
            && j > MAX_JOBS
        {
            return Err(input(format!(
                "--jobs {j}: at most {MAX_JOBS} iterations can run at once (this machine has {} cores)",
                cores()
            )));
        }
        self.check_stop_and_range()?;
        if self.iteration_timeout.is_some_and(|t| t.is_zero()) {
            return Err(input("--iteration-timeout must be positive"));
        }
        self.check_files()
    }

    /// The stopping rule, and `--range` within it.
    fn check_stop_and_range(&self) -> Result<(), DriveError> {
        match self.stop {
            Stop::Iterations(0) => return Err(input("--iterations must be at least 1")),
            Stop::Iterations(n) if n >= MAX_INDEX => {
                return Err(input(format!("--iterations must be below 2^53 (got {n})")));
            }
            Stop::Time(t) if t.is_zero() => {
                return Err(input(
                    "--time is an empty budget; give a positive duration such as 90s or 10m",
                ));
            }
            _ => {}
        }
        if let (Some((a, b)), Stop::Iterations(n)) = (self.range, self.stop)
            && b > n
        {
            return Err(input(format!(
                "--range {a}..{b} lies outside the run's iterations 1..{n}"
            )));
        }
        if let Some((_, b)) = self.range
            && b >= MAX_INDEX
        {
            return Err(input("--range must end below 2^53"));
        }
        if self.range.is_some() && self.outputs.partial.is_none() {
            return Err(input(
                "--range renders part of a run: give --partial FILE to save it for `ppm-drive merge`",
            ));
        }
        Ok(())
    }

    /// The scene is readable, the outputs writable and distinct from the
    /// inputs, and the checkpoint directory fits `--resume`.
    fn check_files(&self) -> Result<(), DriveError> {
        check_scene(&self.scene)?;
        if self.resume && self.checkpoint.is_none() {
            return Err(input(
                "--resume needs --checkpoint DIR (the directory of the run to continue)",
            ));
        }
        let checkpoint = self.checkpoint.as_ref().map(|c| c.file());
        let mut inputs: Vec<(&str, &Path)> = vec![("the scene file", &self.scene)];
        if let Some(c) = &checkpoint {
            inputs.push(("the --checkpoint file", c));
        }
        self.outputs.check(&inputs)?;
        if let Some(c) = &self.checkpoint {
            check_dir_writable(&c.dir)
                .map_err(|e| input(format!("--checkpoint {}: {e}", c.dir.display())))?;
            if self.resume && !c.file().is_file() {
                return Err(input(format!(
                    "--resume: no checkpoint in {} (expected {})",
                    c.dir.display(),
                    c.file().display()
                )));
            }
            if !self.resume && c.file().is_file() {
                return Err(input(format!(
                    "{} already holds a checkpoint: add --resume to continue that run, or choose another --checkpoint directory",
                    c.dir.display()
                )));
            }
        }
        Ok(())
    }

    /// The range of indices this invocation may render.
    pub fn index_range(&self) -> (u64, u64) {
        match (self.range, self.stop) {
            (Some(r), _) => r,
            (None, Stop::Iterations(n)) => (1, n),
            (None, Stop::Time(_)) => (1, MAX_INDEX - 1),
        }
    }
}

fn check_scene(scene: &Path) -> Result<(), DriveError> {
    if !scene.exists() {
        return Err(input(format!(
            "scene file {} does not exist",
            scene.display()
        )));
    }
    if !scene.is_file() {
        return Err(input(format!("scene {} is not a file", scene.display())));
    }
    std::fs::File::open(scene)
        .map_err(|e| input(format!("cannot read scene {}: {e}", scene.display())))?;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn parsers() {
        assert_eq!(parse_range("101..200").unwrap(), (101, 200));
        assert_eq!(parse_range("1..=5").unwrap(), (1, 5));
        assert!(
            parse_range("0..5").is_err()
                && parse_range("5..4").is_err()
                && parse_range("x").is_err()
        );
        assert_eq!(parse_size("64x48").unwrap(), (64, 48));
        assert!(parse_size("0x5").is_err() && parse_size("64").is_err());
        assert_eq!(parse_define("a=b=c").unwrap(), ("a".into(), "b=c".into()));
        assert!(parse_define("=x").is_err());
        assert!(
            check_alpha(0.0).is_err()
                && check_alpha(1.0).is_err()
                && check_alpha(f64::NAN).is_err()
        );
        assert!(check_alpha(1e-6).is_ok());
        assert!(
            check_radius("--radius", 0.0).is_err()
                && check_radius("--radius", f64::INFINITY).is_err()
        );
    }
}
