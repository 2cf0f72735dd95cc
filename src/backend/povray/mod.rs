//! `--backend povray`: POV-Ray 3.7's photon mapping as a black-box
//! iteration renderer, as the paper did with PBRT (Sec. 5, Fig. 13).
//!
//! ```text
//! ppm-drive render scene.pov --backend povray --radius 0.05 --photons 20000 -n 50
//! ```
//!
//! The scene includes `ppm.inc` (`adapters/povray/ppm.inc`, built into the
//! binary and put on POV-Ray's library path with `+L`), which sets a fixed
//! gather radius and provides `PPM_Target(...)` and `PPM_Camera(...)`:
//!
//! ```text
//! #version 3.7;
//! #include "ppm.inc"
//! PPM_Camera(<0, 0, 3.9>, <0, 0, 0>, 39.3)
//! light_source { <0, 0.9, 0> rgb 4 photons { refraction on } }
//! PPM_Target(sphere { 0, 0.3 pigment { rgbf 1 } interior { ior 1.5 }
//!                     photons { refraction on reflection on } })
//! ```
//!
//! For iteration i the backend writes a header of full-precision
//! `#declare`s ([`header`]: `PPM_Radius` = r_i of Eq. 16, `PPM_Seed`,
//! `PPM_Iteration`, `PPM_Photons`, `PPM_PhotonSpacing`, `PPM_GatherMax`,
//! then every `-D NAME=VALUE`), passes it with `+HI`, and runs
//! `HOME= povray +I"..." +HI"..." +O"..." +FE +W +H -D -V -GR -GD +WT<threads>`
//! ([`PovrayBackend::argv`]) in the scratch directory, in its own process
//! group (so `--iteration-timeout` and Ctrl-C kill it). POV-Ray's statistics
//! stream stays on: it carries the number of photons stored, which must not
//! exceed the per-point gather cap, or the cap could silently shrink a
//! gather disc.
//!
//! `--photons M` is the number of photons shot at each `PPM_Target` from
//! each light: ppm.inc sets POV-Ray's `spacing` to the target's bounding
//! radius times `sqrt(pi / M)`, and POV-Ray shoots a spiral of that angular
//! spacing over the target's bounding disc (π R² / spacing² = M photons).
//!
//! An iteration fails, and is never averaged, when POV-Ray exits non-zero
//! (the message quotes its `File '...' line N: Parse Error` lines), writes
//! no image, stores more photons than `PPM_GatherMax`, or writes a pixel at
//! the half-float maximum 65504 (a saturated EXR). A scene that does not
//! include `ppm.inc` is refused before anything runs.

pub mod log;
pub mod scan;
pub mod wrap;

use super::command::{describe_exit, find_program, install_hint, log_tail, run_logged};
use super::{Backend, BackendError, Control, IterationSpec};
use crate::image::{Image, read_exr};
use crate::kernel::Kernel;
use crate::run::state::content_hash;
use log::{error_lines, photon_counts, photons_stored};
use std::fs;
use std::path::{Path, PathBuf};
use std::process::Command;

/// The include a scene uses; the copy in `adapters/povray` is the source.
pub const PPM_INC: &str = include_str!("../../../adapters/povray/ppm.inc");

/// Image size when `--size` is not given (POV-Ray scenes cannot set one).
pub const DEFAULT_SIZE: (usize, usize) = (256, 256);

/// Per-point gather cap, in units of `--photons`, unless `-D PPM_GatherMax`.
/// POV-Ray allocates 16 bytes per unit per shading point, so it is not free.
pub const GATHER_MAX_PER_PHOTON: u64 = 8;

/// Photons per target from which the mean caustic was measured unbiased
/// (within 0.5 %); fewer get a warning.
pub const FEW_PHOTONS: u64 = 64_000;

/// Largest finite half float: POV-Ray's EXR writer saturates here.
pub const HALF_MAX: f32 = 65504.0;

/// Names the driver declares itself, with the option that sets each.
const DRIVER_NAMES: [(&str, &str); 5] = [
    ("PPM_Radius", "--radius"),
    ("PPM_Seed", "--seed"),
    ("PPM_Iteration", "the iteration index"),
    ("PPM_Photons", "--photons"),
    ("PPM_PhotonSpacing", "--photons"),
];

#[derive(Debug)]
pub struct PovrayBackend {
    options: PovrayOptions,
    /// Whether the scene names photon targets (from the scan in preflight).
    has_targets: std::sync::atomic::AtomicBool,
    scene: PathBuf,
    defines: Vec<(String, String)>,
    size: (usize, usize),
    /// POV-Ray's warnings already passed on (each is said once per run).
    said: std::sync::Mutex<std::collections::HashSet<String>>,
    /// The hash, iteration and seed of the last image: POV-Ray renders the
    /// same image for another seed when the scene ignores the seed.
    last_image: std::sync::Mutex<Option<(u64, u64, u64)>>,
}

impl PovrayBackend {
    /// Checks the `-D` names (POV-Ray identifiers, not one the driver sets).
    pub fn new(
        scene: &Path,
        defines: &[(String, String)],
        size: Option<(usize, usize)>,
    ) -> Result<Self, String> {
        for (name, value) in defines {
            let ident = name
                .chars()
                .next()
                .is_some_and(|c| c.is_ascii_alphabetic() || c == '_')
                && name.chars().all(|c| c.is_ascii_alphanumeric() || c == '_');
            if !ident {
                return Err(format!(
                    "-D {name}=...: POV-Ray identifiers are letters, digits and _, starting with a letter"
                ));
            }
            if let Some((_, flag)) = DRIVER_NAMES.iter().find(|(n, _)| n == name) {
                return Err(format!(
                    "-D {name} is declared by ppm-drive for each iteration; set it with {flag}"
                ));
            }
            if value.trim().is_empty() {
                return Err(format!("-D {name}= needs a value"));
            }
        }
        let scene = std::path::absolute(scene)
            .map_err(|e| format!("cannot resolve {}: {e}", scene.display()))?;
        if scene.to_string_lossy().contains('"') {
            return Err(format!(
                "{}: POV-Ray cannot take a path with a double quote in it; rename or move the scene",
                scene.display()
            ));
        }
        Ok(PovrayBackend {
            options: PovrayOptions::default(),
            has_targets: Default::default(),
            scene,
            defines: defines.to_vec(),
            size: size.unwrap_or(DEFAULT_SIZE),
            said: Default::default(),
            last_image: Default::default(),
        })
    }

    /// The gather cap the header declares: `-D PPM_GatherMax`, or
    /// [`GATHER_MAX_PER_PHOTON`] times the photon count.
    pub fn gather_max(&self, photons: u64) -> f64 {
        self.defines
            .iter()
            .find(|(n, _)| n == "PPM_GatherMax")
            .and_then(|(_, v)| v.trim().parse().ok())
            .unwrap_or((GATHER_MAX_PER_PHOTON * photons.max(1)) as f64)
    }

    /// The POV-Ray command line for one iteration (run in `spec.work_dir`,
    /// with `HOME` empty so no user configuration is read).
    pub fn argv(&self, spec: &IterationSpec, header: &Path, output: &Path) -> Vec<String> {
        let mut argv = vec![
            "povray".to_string(),
            format!("+I{}", quoted(&self.scene)),
            format!("+HI{}", quoted(header)),
            format!("+O{}", quoted(output)),
            "+FE".into(),
            format!("+W{}", self.size.0),
            format!("+H{}", self.size.1),
            // No display; no banner; keep the statistics (photons stored)
            // and the warning and fatal streams; no render or debug stream.
            "-D".into(),
            "-V".into(),
            "-GR".into(),
            "-GD".into(),
            format!("+WT{}", spec.threads.max(1)),
            // The built-in ppm.inc first, then the scene's own directory.
            format!("+L{}", quoted(&spec.work_dir)),
        ];
        if let Some(dir) = self.scene.parent() {
            argv.push(format!("+L{}", quoted(dir)));
        }
        if let Some(clock) = self.options.clock {
            argv.push(format!("+K{clock:?}"));
        }
        argv.extend(self.options.args.iter().cloned());
        argv
    }

    /// The backend with `--povray-clock` and `--povray-arg`s, checked: the
    /// extra options may not set what the driver sets for each iteration.
    pub fn with_options(mut self, options: &PovrayOptions) -> Result<Self, String> {
        for a in &options.args {
            let body = a
                .strip_prefix(['+', '-'])
                .ok_or_else(|| format!("--povray-arg {a}: POV-Ray options start with + or -"))?;
            let upper = body.to_ascii_uppercase();
            let driver = [
                ("HI", "the per-iteration header"),
                ("I", "the scene (give it as SCENE)"),
                ("O", "the output"),
                ("W", "the width or threads (--size, --jobs)"),
                ("H", "the height (--size)"),
                ("F", "the output format"),
                ("D", "the display"),
                ("K", "the clock (--povray-clock)"),
            ];
            if let Some((_, what)) = driver.iter().find(|(p, _)| upper.starts_with(p)) {
                return Err(format!(
                    "--povray-arg {a}: ppm-drive sets {what} itself for every iteration"
                ));
            }
        }
        if options.clock.is_some_and(|c| !c.is_finite()) {
            return Err("--povray-clock must be a finite number".into());
        }
        self.options = options.clone();
        Ok(self)
    }
}

/// What the user chose for the POV-Ray backend (validated CLI input).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct PovrayOptions {
    /// `--povray-clock`: POV-Ray's `clock` (`+K`), for one frame of an
    /// animation.
    pub clock: Option<f64>,
    /// `--povray-arg`: POV-Ray options passed on as they are.
    pub args: Vec<String>,
}

/// A path as a POV-Ray option value: in double quotes, because POV-Ray
/// splits an option at spaces even when it is one argument.
fn quoted(path: &Path) -> String {
    format!("\"{}\"", path.display())
}

/// The per-iteration header: full-precision `#declare`s (Rust's shortest
/// round-trip form of each `f64`, which POV-Ray reads back as the same
/// double), then the `-D` parameters verbatim.
pub fn header(spec: &IterationSpec, gather_max: f64, defines: &[(String, String)]) -> String {
    let photons = spec.photons.max(1);
    let mut h = format!(
        "#version 3.7;\n\
         // ppm-drive iteration {i}: the global radius r_i of Eq. 16 and this iteration's seed.\n\
         #declare PPM_Radius = {r:?};\n\
         #declare PPM_Radius3 = {r3:?};\n\
         #declare PPM_Seed = {s};\n\
         #declare PPM_Iteration = {i};\n\
         #declare PPM_Photons = {photons};\n\
         #declare PPM_PhotonSpacing = {sp:?};\n\
         #declare PPM_GatherMax = {g:?};\n",
        i = spec.index,
        r = spec.radius,
        r3 = spec.radius3,
        s = povray_seed(spec.seed),
        sp = (std::f64::consts::PI / photons as f64).sqrt(),
        g = gather_max,
    );
    for (name, value) in defines {
        h.push_str(&format!("#declare {name} = {value};\n"));
    }
    h
}

/// The 31 high bits of a 64-bit iteration seed: an integer that a POV-Ray
/// float holds exactly and that `seed()` takes whole.
pub fn povray_seed(seed: u64) -> u64 {
    seed >> 33
}

/// Fails an image with a value at the half-float maximum (or infinite): a
/// saturated pixel whose true value is unknown.
pub fn check_saturation(img: &Image) -> Result<(), String> {
    let saturated = |v: &f32| v.abs() >= HALF_MAX;
    let Some(k) = img.data.iter().position(saturated) else {
        return Ok(());
    };
    let count = img.data.iter().filter(|v| saturated(v)).count();
    let p = k / 3;
    Err(format!(
        "{count} EXR values reached the half-float maximum 65504 (first at pixel ({}, {})): \
         POV-Ray's output saturated (a very sharp caustic?); not averaged. \
         Use a larger --radius or a dimmer light",
        p % img.width,
        p / img.width
    ))
}

/// How to install POV-Ray (the one hint the command backend also gives).
fn install() -> &'static str {
    install_hint("povray").expect("povray has an install hint")
}

/// The message for a missing `povray`.
fn not_installed() -> String {
    format!(
        "povray is not installed or not on PATH; install with: {}",
        install()
    )
}

/// `Ok("POV-Ray 3.7.0.10 at /usr/bin/povray")` if POV-Ray is installed and
/// writes OpenEXR, else what is wrong and how to fix it (for `doctor`).
pub fn probe() -> Result<String, String> {
    let hint = install();
    let Some(path) = find_program("povray") else {
        return Err(not_installed());
    };
    let out = Command::new(&path)
        .arg("--version")
        .env("HOME", "")
        .output()
        .map_err(|e| format!("cannot run {}: {e}", path.display()))?;
    let text =
        String::from_utf8_lossy(&out.stderr).into_owned() + &String::from_utf8_lossy(&out.stdout);
    let version = text
        .lines()
        .find(|l| l.starts_with("POV-Ray "))
        .unwrap_or("POV-Ray (unknown version)")
        .trim();
    let exr = text
        .lines()
        .any(|l| l.contains("Supported image formats") && l.contains("openexr"));
    if !exr {
        return Err(format!(
            "{version} at {} was built without OpenEXR output; install Debian's build with: {hint}",
            path.display()
        ));
    }
    Ok(format!("{version} at {}", path.display()))
}

impl PovrayBackend {
    /// Fails an image bit-identical to the previous iteration's: the scene
    /// does not use the seed (a photon target outside PPM_Target, no
    /// PPM_Camera, or photon settings of its own), so averaging would
    /// remove no noise and the radii the report records were not used.
    fn check_new(&self, img: &Image, index: u64, seed: u64) -> Result<(), String> {
        let hash = img.content_hash();
        let mut last = self.last_image.lock().unwrap();
        if let Some((h, j, s)) = *last
            && h == hash
            && s != seed
        {
            return Err(format!(
                "POV-Ray rendered the same image as for iteration {j}, bit for bit: the scene \
                 ignores the iteration's seed and radius, so averaging removes no noise; wrap each \
                 photon target in PPM_Target, use PPM_Camera, and leave the photons block to ppm.inc"
            ));
        }
        *last = Some((hash, index, seed));
        Ok(())
    }

    /// Says each of POV-Ray's warnings in `log` once per run (a degenerate
    /// camera, a gamma mismatch...), and once that POV-Ray shot far fewer
    /// photons than asked (a target's bounding box much larger than it).
    fn pass_on_warnings(&self, log: &str, photons: u64) {
        let mut said = self.said.lock().unwrap();
        for w in log::warnings(log) {
            if said.insert(w.clone()) {
                eprintln!("warning: POV-Ray: {w}");
            }
        }
        if let Some(c) = photon_counts(log)
            && c.shot > 0
            && c.shot < photons / 2
            && said.insert("few photons shot".into())
        {
            eprintln!(
                "warning: POV-Ray shot {} photons, fewer than half of --photons {photons}: a target's \
                 bounding box is much larger than what it refracts or reflects (or autostop cut a \
                 light's spiral short); tighten the target or raise --photons",
                c.shot
            );
        }
    }
}

impl Backend for PovrayBackend {
    fn name(&self) -> &'static str {
        "povray"
    }

    /// The include's contents and the image size determine the images (the
    /// thread count does not: POV-Ray's photon shooting is deterministic).
    fn identity(&self) -> String {
        let mut id = format!(
            "povray ppm.inc {} {}x{}",
            content_hash(PPM_INC.as_bytes()),
            self.size.0,
            self.size.1
        );
        if let Some(c) = self.options.clock {
            id.push_str(&format!(" clock {c:?}"));
        }
        for a in &self.options.args {
            id.push_str(&format!(" {a}"));
        }
        id
    }

    /// Below [`FEW_PHOTONS`] photons per target the mean caustic was
    /// measured too dark (see the caveat in ppm.inc), so say so.
    fn warnings(&self, photons: u64) -> Vec<String> {
        if photons < FEW_PHOTONS {
            vec![format!(
                "--photons {photons} is below {FEW_PHOTONS}: with POV-Ray, few photons per target \
                 were measured to darken the mean caustic (about 4 % at 4000, up to 2.5 % at 16000), and \
                 averaging does not remove that; use --photons {FEW_PHOTONS} or more"
            )]
        } else {
            Vec::new()
        }
    }

    fn image_size(&self) -> Option<(usize, usize)> {
        Some(self.size)
    }

    fn preflight(&self) -> Result<(), BackendError> {
        if find_program("povray").is_none() {
            return Err(BackendError::Unavailable(format!(
                "{} (or run scripts/install-deps.sh); `ppm-drive doctor` checks the backends",
                not_installed()
            )));
        }
        let found = scan::scan(&self.scene).map_err(BackendError::Unavailable)?;
        self.has_targets
            .store(found.has_targets, std::sync::atomic::Ordering::Relaxed);
        if !found.includes_ppm_inc {
            return Err(BackendError::Unavailable(format!(
                "{} does not include ppm.inc, so POV-Ray would ignore the driver's radius and seed: \
                 add `#include \"ppm.inc\"` after `#version 3.7;` and wrap each photon target in \
                 PPM_Target(...) (see adapters/povray/ppm.inc)",
                self.scene.display()
            )));
        }
        if let Some((file, line)) = found.raw_target {
            return Err(BackendError::Unavailable(format!(
                "{}:{line}: a photon target of the scene's own: POV-Ray shoots the same photons at it \
                 in every iteration, so averaging removes none of their noise; drop its `target` and \
                 wrap the object in PPM_Target(...) (PPM_TargetAround for glass around a light)",
                file.display()
            )));
        }
        if let Some((file, line)) = found.photons_block {
            return Err(BackendError::Unavailable(format!(
                "{}:{line}: a photons block in global_settings resets all of ppm.inc's photon \
                 settings (the driver's radius, the spacing, the gather cap), so the iterations \
                 would not be what the driver asks for: remove it and declare what it sets before \
                 #include \"ppm.inc\" (PPM_Jitter, PPM_MaxTraceLevel, PPM_AdcBailout, PPM_Autostop, \
                 PPM_Media; see adapters/povray/ppm.inc)",
                file.display()
            )));
        }
        Ok(())
    }

    /// Two single-threaded POV-Ray processes per core. An empty scene takes
    /// 0.69 s of wall time at no CPU time (POV-Ray's front end waits), so
    /// more processes than cores pay: on 2 cores, 256x256 cornell-caustic at
    /// 20k photons ran 0.75 it/s with 1 job (+WT2), 1.43 with 2 and 1.8-1.9
    /// with 4 (+WT1).
    fn default_jobs(&self) -> usize {
        2 * std::thread::available_parallelism().map_or(1, |n| n.get())
    }

    fn render(&self, spec: &IterationSpec, ctl: &Control) -> Result<Image, BackendError> {
        if spec.kernel != Kernel::Box {
            return Err(BackendError::Unavailable(format!(
                "POV-Ray's photon estimate is a box kernel (a uniform disc); \
                 --kernel {} is not possible with --backend povray",
                spec.kernel
            )));
        }
        let dir = &spec.work_dir;
        let fail = |what: String| BackendError::Failed(what);
        let inc = dir.join("ppm.inc");
        if !inc.exists() {
            // A temporary name per iteration: jobs may get here at once.
            let tmp = dir.join(format!("ppm.inc.{}.tmp", spec.index));
            fs::write(&tmp, PPM_INC)
                .and_then(|()| fs::rename(&tmp, &inc))
                .map_err(|e| fail(format!("cannot write {}: {e}", inc.display())))?;
        }
        let stem = format!("povray-{}", spec.index);
        let hdr = dir.join(format!("{stem}.inc"));
        let output = dir.join(format!("{stem}.exr"));
        let log = dir.join(format!("{stem}.log"));
        let cleanup = || {
            for p in [&hdr, &output, &log] {
                let _ = fs::remove_file(p);
            }
        };
        let _ = fs::remove_file(&output);
        let gather_max = self.gather_max(spec.photons);
        fs::write(&hdr, header(spec, gather_max, &self.defines))
            .map_err(|e| fail(format!("cannot write {}: {e}", hdr.display())))?;
        let argv = self.argv(spec, &hdr, &output);
        let mut cmd = Command::new(&argv[0]);
        cmd.args(&argv[1..]).env("HOME", "").current_dir(dir);
        let result = (|| {
            let status = run_logged(cmd, "povray", &log, ctl)?;
            // POV-Ray's error and its statistics come at the end of its log.
            let text = crate::fsutil::read_tail(&log, 1 << 20);
            if !status.success() {
                let why = error_lines(&text).unwrap_or_else(|| log_tail(&log));
                return Err(fail(format!("POV-Ray {}: {why}", describe_exit(status))));
            }
            self.pass_on_warnings(&text, spec.photons);
            if let Some(counts) = photon_counts(&text) {
                ctl.set_photons(counts);
                let expected = self.has_targets.load(std::sync::atomic::Ordering::Relaxed);
                if counts.stored == 0 && expected {
                    return Err(fail(format!(
                        "POV-Ray shot {} photons but stored none, so the image has no caustic: give \
                         each light_source a `photons {{ refraction on reflection on }}` block (a \
                         light without one shoots nothing at PPM_Target), and check that the targets \
                         refract or reflect (`photons {{ refraction on }}` on glass)",
                        counts.shot
                    )));
                }
            }
            if let Some(n) = photons_stored(&text)
                && n as f64 > gather_max
            {
                return Err(fail(format!(
                    "POV-Ray stored {n} photons but the per-point gather cap PPM_GatherMax is {gather_max}: \
                     a gather disc holding more would be shrunk (bias); raise it with -D PPM_GatherMax={}",
                    2 * n
                )));
            }
            let img = read_exr(&output, Some(self.size)).map_err(|e| {
                let why = error_lines(&text).unwrap_or_else(|| log_tail(&log));
                fail(format!("{e} (POV-Ray said: {why})"))
            })?;
            check_saturation(&img).map_err(fail)?;
            self.check_new(&img, spec.index, spec.seed).map_err(fail)?;
            Ok(img)
        })();
        cleanup();
        result
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn spec() -> IterationSpec {
        IterationSpec {
            index: 3,
            radius: 0.1 + 0.2,
            radius3: 1e-20,
            reference_radius: 1e-20,
            reference_radius3: 1e-20,
            seed: u64::MAX,
            master_seed: 0,
            photons: 20_000,
            eye_samples: None,
            kernel: crate::kernel::Kernel::Box,
            scene: "scene.pov".into(),
            defines: vec![],
            size: None,
            expect_size: None,
            work_dir: "/w".into(),
            threads: 2,
        }
    }

    #[test]
    fn header_snapshot() {
        let d = vec![("res".to_string(), "<1, 2, 3>".to_string())];
        assert_eq!(
            header(&spec(), 160000.0, &d),
            "#version 3.7;\n\
             // ppm-drive iteration 3: the global radius r_i of Eq. 16 and this iteration's seed.\n\
             #declare PPM_Radius = 0.30000000000000004;\n\
             #declare PPM_Radius3 = 1e-20;\n\
             #declare PPM_Seed = 2147483647;\n\
             #declare PPM_Iteration = 3;\n\
             #declare PPM_Photons = 20000;\n\
             #declare PPM_PhotonSpacing = 0.012533141373155003;\n\
             #declare PPM_GatherMax = 160000.0;\n\
             #declare res = <1, 2, 3>;\n"
        );
        assert!(povray_seed(u64::MAX) < 1 << 31);
    }

    #[test]
    fn argv_snapshot() {
        let b = PovrayBackend::new(Path::new("/s/scene.pov"), &[], Some((64, 48))).unwrap();
        let a = b.argv(&spec(), Path::new("/w/h.inc"), Path::new("/w/o.exr"));
        assert_eq!(
            a.join(" "),
            "povray +I\"/s/scene.pov\" +HI\"/w/h.inc\" +O\"/w/o.exr\" +FE +W64 +H48 -D -V -GR -GD +WT2 +L\"/w\" +L\"/s\""
        );
    }

    #[test]
    fn defines_are_checked() {
        let d = |n: &str, v: &str| vec![(n.to_string(), v.to_string())];
        let s = Path::new("s.pov");
        assert!(
            PovrayBackend::new(s, &d("PPM_Radius", "1"), None)
                .unwrap_err()
                .contains("--radius")
        );
        assert!(
            PovrayBackend::new(s, &d("1x", "1"), None)
                .unwrap_err()
                .contains("identifiers")
        );
        assert!(PovrayBackend::new(s, &d("x", " "), None).is_err());
        let b = PovrayBackend::new(s, &d("PPM_GatherMax", "5e6"), None).unwrap();
        assert_eq!(b.gather_max(10), 5e6);
        assert_eq!(
            PovrayBackend::new(s, &[], None).unwrap().gather_max(10),
            80.0
        );
    }

    #[test]
    fn few_photons_are_warned_about() {
        let b = PovrayBackend::new(Path::new("s.pov"), &[], None).unwrap();
        assert!(b.warnings(FEW_PHOTONS).is_empty());
        let w = b.warnings(4000);
        assert!(
            w.len() == 1 && w[0].contains("--photons 64000 or more"),
            "{w:?}"
        );
    }

    #[test]
    fn saturated_pixels_fail() {
        let mut img = Image::new(4, 2);
        assert!(check_saturation(&img).is_ok());
        img.data[3 * 5 + 1] = HALF_MAX;
        let e = check_saturation(&img).unwrap_err();
        assert!(e.contains("65504") && e.contains("(1, 1)"), "{e}");
    }
}
