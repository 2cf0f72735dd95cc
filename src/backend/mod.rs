//! The one interface every renderer implements, and the registry that turns
//! a backend name into an implementation.
//!
//! A backend renders one photon-mapping iteration (paper Fig. 3, lines 4–13)
//! at the global radius and seed the driver gives it, and returns an RGB float
//! image. It knows nothing of the schedule, averaging or other iterations:
//! that is what makes the iterations independent (Sec. 4.3).

pub mod builtin;
pub mod command;
pub mod mitsuba;
pub mod povray;

use crate::image::Image;
use crate::kernel::Kernel;
pub(crate) use crate::os::kill_group;
use std::path::{Path, PathBuf};
use std::sync::Mutex;
use std::sync::atomic::{AtomicBool, Ordering};

/// Everything a backend needs to render iteration `index`.
#[derive(Clone, Debug)]
pub struct IterationSpec {
    /// 1-based iteration index.
    pub index: u64,
    /// Global surface gather radius r_i (Eq. 15/16), world units.
    pub radius: f64,
    /// Global volume gather radius (Eq. 20), world units.
    pub radius3: f64,
    /// The run's reference radii r1 (surface and volume) that `radius` and
    /// `radius3` shrink from: local-radius modes take the same factors.
    pub reference_radius: f64,
    pub reference_radius3: f64,
    /// Seed of this iteration's random streams (see `seed`).
    pub seed: u64,
    /// The run's master seed, for samplers whose points are shared across
    /// iterations (the built-in `--sampler sobol`).
    pub master_seed: u64,
    /// Photons emitted in this iteration.
    pub photons: u64,
    /// Eye samples per pixel, when the driver chose them (`--photons auto`
    /// with a backend whose [`Backend::eye_samples`] is `Some`); `None`:
    /// the backend's own.
    pub eye_samples: Option<u32>,
    /// Density-estimation kernel.
    pub kernel: Kernel,
    /// The scene file.
    pub scene: PathBuf,
    /// `-D name=value` scene parameters.
    pub defines: Vec<(String, String)>,
    /// Requested image size, if the user gave one.
    pub size: Option<(usize, usize)>,
    /// The image size the run expects, once it is known (from `--size`, a
    /// resumed checkpoint or the first averaged image): backends check an
    /// image file's header against it before reading its pixels.
    pub expect_size: Option<(usize, usize)>,
    /// A scratch directory private to the run; backends put temporary files here.
    pub work_dir: PathBuf,
    /// CPU threads this iteration may use: the machine's cores divided by
    /// the iterations in flight (`--jobs`), at least 1.
    pub threads: usize,
}

/// Why an iteration did not produce an image.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum BackendError {
    /// The backend cannot work at all (not installed, unusable
    /// configuration): the run stops.
    #[error("{0}")]
    Unavailable(String),
    /// This iteration failed; the run goes on without it.
    #[error("{0}")]
    Failed(String),
    /// The driver cancelled the iteration (deadline, interrupt, timeout).
    #[error("cancelled")]
    Cancelled,
}

/// A renderer that draws one iteration at a time. Implementations must be
/// deterministic in `spec` (same spec, same image) and may be called from
/// several threads at once.
pub trait Backend: Send + Sync {
    /// Short name used in reports and checkpoints (`command`, `builtin`, ...).
    fn name(&self) -> &'static str;
    /// What, besides the name, determines the images: part of the run's
    /// identity, so that a resume with another configuration is refused.
    fn identity(&self) -> String;
    /// Checks that the backend can run at all, before any rendering starts.
    fn preflight(&self) -> Result<(), BackendError>;
    /// Iterations in flight at once when the user does not say (`--jobs`).
    fn default_jobs(&self) -> usize;
    /// Photons per iteration when the user does not say (`--photons`).
    fn default_photons(&self) -> u64 {
        100_000
    }
    /// Eye samples per pixel per iteration, if the driver may choose them
    /// ([`IterationSpec::eye_samples`]; `--photons auto`'s pilot does):
    /// `None` for a backend that renders with a count of its own.
    fn eye_samples(&self) -> Option<u32> {
        None
    }
    /// Warnings about a configuration that renders, but less well than it
    /// could (printed once before the run).
    fn warnings(&self, _photons: u64) -> Vec<String> {
        Vec::new()
    }
    /// The size of the images it will render, if the backend knows it
    /// before rendering.
    fn image_size(&self) -> Option<(usize, usize)> {
        None
    }
    /// Bytes of memory one iteration in flight needs at `photons` and
    /// `eye_samples` ([`IterationSpec::eye_samples`]), if the backend can
    /// tell (the driver adds its own average and images).
    fn memory_needed(&self, _photons: u64, _eye_samples: Option<u32>) -> Option<u64> {
        None
    }
    /// Checks a gather radius against the scene's scale, if the backend
    /// knows it: `Err` when the renderer cannot resolve it (the image would
    /// be black or wrong), `Ok` with warnings when it is merely far from
    /// useful.
    fn check_radius(&self, _radius: f64) -> Result<Vec<String>, String> {
        Ok(Vec::new())
    }
    /// A reference radius r1 for `photons` photons per iteration when the
    /// user gives none (`--radius`), if the backend can choose one.
    fn default_radius(&self, _photons: u64) -> Option<f64> {
        None
    }
    /// The volume reference radius (Eq. 20) when the user gives no
    /// `--radius3`, from the surface one `r1`: `r1` itself unless the
    /// backend knows better.
    fn default_radius3(&self, r1: f64) -> f64 {
        r1
    }
    /// Renders one iteration. Long-running backends poll `ctl.is_cancelled()`
    /// or register their child process with `ctl` so that it can be stopped.
    fn render(&self, spec: &IterationSpec, ctl: &Control) -> Result<Image, BackendError>;
}

/// Cancellation handle of one running iteration, shared by the driver (which
/// cancels) and the backend (which renders).
#[derive(Debug, Default)]
pub struct Control {
    cancelled: AtomicBool,
    child: Mutex<Option<u32>>,
    renderer_seconds: Mutex<Option<f64>>,
    photons: Mutex<Option<PhotonCounts>>,
}

/// Photons an external renderer says it shot and stored in one iteration.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct PhotonCounts {
    pub shot: u64,
    pub stored: u64,
}

impl Control {
    pub fn is_cancelled(&self) -> bool {
        self.cancelled.load(Ordering::SeqCst)
    }

    /// Stops the iteration: sets the flag and kills the registered child
    /// process group, if any.
    pub fn cancel(&self) {
        self.cancelled.store(true, Ordering::SeqCst);
        if let Some(pid) = *self.child.lock().unwrap() {
            kill_group(pid);
        }
    }

    /// Registers a child process (the leader of its own process group) so a
    /// cancel kills it. If the iteration was already cancelled the child is
    /// killed at once.
    pub fn register_child(&self, pid: u32) {
        *self.child.lock().unwrap() = Some(pid);
        if self.is_cancelled() {
            kill_group(pid);
        }
    }

    pub fn clear_child(&self) {
        *self.child.lock().unwrap() = None;
    }

    /// Records the external renderer's own time for this iteration (its
    /// process's wall time), which the report shows apart from the time
    /// the backend spent around it (headers, reading the image).
    pub fn set_renderer_seconds(&self, seconds: f64) {
        *self.renderer_seconds.lock().unwrap() = Some(seconds);
    }

    /// What [`Control::set_renderer_seconds`] recorded, if anything.
    pub fn renderer_seconds(&self) -> Option<f64> {
        *self.renderer_seconds.lock().unwrap()
    }

    /// Records the photons the renderer shot and stored (its statistics),
    /// for the report and the summary.
    pub fn set_photons(&self, counts: PhotonCounts) {
        *self.photons.lock().unwrap() = Some(counts);
    }

    /// What [`Control::set_photons`] recorded, if anything.
    pub fn photons(&self) -> Option<PhotonCounts> {
        *self.photons.lock().unwrap()
    }
}

/// `backend.render(spec, ctl)`, with a panic inside the backend (a bug: the
/// built-in renderer or a backend's glue code) turned into the failure of
/// this iteration, named as such, instead of the end of the whole run: the
/// iterations already averaged, and the others, go on as after any failure.
pub fn render_caught(
    backend: &dyn Backend,
    spec: &IterationSpec,
    ctl: &Control,
) -> Result<Image, BackendError> {
    std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| backend.render(spec, ctl)))
        .unwrap_or_else(|payload| {
            let what = payload
                .downcast_ref::<&str>()
                .map(|s| s.to_string())
                .or_else(|| payload.downcast_ref::<String>().cloned())
                .unwrap_or_else(|| "no message".into());
            Err(BackendError::Failed(format!(
                "the {} backend panicked in iteration {}: {what} (a bug in ppm-drive: please \
                 report it with the scene and command; the run goes on without this iteration)",
                backend.name(),
                spec.index
            )))
        })
}

/// Photons per iteration at 256x256 pixels when the user does not say
/// (`--photons`), for the backends that know their image's size; other
/// sizes scale it by [`default_photon_count`].
pub const PHOTONS_AT_256: u64 = 1_000_000;

/// The most photons per iteration [`default_photon_count`] gives (the
/// count at 1024x1024): the local radius modes keep about 256 bytes per
/// photon, and an iteration is the unit of progress and of checkpoints.
pub const MAX_DEFAULT_PHOTONS: u64 = 16 * PHOTONS_AT_256;

/// The default photon count per iteration for a `width` x `height` image:
/// [`PHOTONS_AT_256`] per 256x256 pixels (about 15 per pixel; 250k at
/// 128x128, 4M at 512x512), between 1000 and [`MAX_DEFAULT_PHOTONS`]. The
/// eye pass costs in proportion to the pixels, so the two passes keep the
/// balance of the examples' own size, where `--photons auto`'s pilot finds
/// 1M about right. Measured at 128x128 (README, "Balance chosen for the
/// user"): 250k photons reached Mitsuba 3 path's 1024-spp error sooner than
/// 500k and 1M on both examples, and ended lowest.
pub fn default_photon_count(width: usize, height: usize) -> u64 {
    let pixels = width as f64 * height as f64;
    let m = PHOTONS_AT_256 as f64 * pixels / 65536.0;
    m.round().clamp(1000.0, MAX_DEFAULT_PHOTONS as f64) as u64
}

/// Photons expected inside one gather disc on a uniformly lit surface at the
/// default radius.
pub const PHOTONS_PER_GATHER: f64 = 40.0;

/// The default reference radius of the backends that can look at their
/// scene: `r1 = sqrt(K A / (π M))`, about K = [`PHOTONS_PER_GATHER`] photons
/// per gather disc if the M photons of an iteration spread evenly over the
/// area A of the surfaces that gather (a bandwidth rule in the spirit of
/// Eq. 4), kept between the footprint of the centre pixel (where its ray first
/// hits) and 5 % of the scene's bounding radius.
pub fn default_reference_radius(
    gather_area: f64,
    centre_footprint: f64,
    bounding_radius: f64,
    photons: u64,
) -> f64 {
    let r = (PHOTONS_PER_GATHER * gather_area.max(1e-12)
        / (std::f64::consts::PI * photons.max(1) as f64))
        .sqrt();
    let upper = 0.05 * bounding_radius;
    r.min(upper).max(centre_footprint.min(upper))
}

/// f32 units in the last place a gather radius must span at least: below
/// that, photon and eye-point positions (stored in f32) no longer resolve
/// the kernel.
pub const RADIUS_ULPS: f64 = 128.0;

/// [`Backend::check_radius`] for a scene whose coordinates reach
/// `max_coordinate` in magnitude and whose bounding sphere has radius
/// `bounding_radius`, both in scene units.
pub fn check_radius_scale(
    radius: f64,
    max_coordinate: f64,
    bounding_radius: f64,
) -> Result<Vec<String>, String> {
    let ulp = max_coordinate.abs().max(f64::MIN_POSITIVE) * f64::from(f32::EPSILON) / 2.0;
    if !(radius.is_finite() && radius >= RADIUS_ULPS * ulp) {
        return Err(format!(
            "the radius {radius:e} is below what the renderer's f32 coordinates resolve in this \
             scene (coordinates up to {max_coordinate:.3e}, so radii of at least {:.3e}); \
             the image would be black or wrong: use a larger --radius",
            RADIUS_ULPS * ulp
        ));
    }
    if radius > bounding_radius {
        return Ok(vec![format!(
            "the radius {radius:e} exceeds the scene's bounding radius {bounding_radius:.3e}: \
             every gather covers the whole scene, so the image is a blur of its light"
        )]);
    }
    Ok(Vec::new())
}

/// The backends this build knows, for `--backend`.
pub const NAMES: [&str; 5] = ["builtin", "command", "povray", "mitsuba", "mitsuba-path"];

/// How the user configured the backend (validated CLI input).
#[derive(Clone, Debug, PartialEq)]
pub enum BackendChoice {
    Command { template: String },
    Builtin(builtin::BuiltinOptions),
    Povray(povray::PovrayOptions),
    Mitsuba(mitsuba::MitsubaOptions),
}

impl BackendChoice {
    /// The name `--backend` takes for it.
    pub fn name(&self) -> &'static str {
        match self {
            BackendChoice::Command { .. } => "command",
            BackendChoice::Builtin(_) => "builtin",
            BackendChoice::Povray(_) => "povray",
            BackendChoice::Mitsuba(o) if o.path_tracer => "mitsuba-path",
            BackendChoice::Mitsuba(_) => "mitsuba",
        }
    }

    /// Resolves `--backend NAME` (and `--command` for the command backend).
    pub fn parse(name: &str, command: Option<&str>) -> Result<Self, String> {
        match (name, command) {
            ("command", Some(t)) => Ok(BackendChoice::Command {
                template: t.to_string(),
            }),
            ("command", None) => {
                Err("--backend command needs --command 'PROGRAM ARGS... {output}'".into())
            }
            (other, Some(_)) if NAMES.contains(&other) => Err(format!(
                "--command is only used with --backend command, not with --backend {other}"
            )),
            ("builtin", None) => Ok(BackendChoice::Builtin(Default::default())),
            ("povray", None) => Ok(BackendChoice::Povray(Default::default())),
            ("mitsuba", None) => Ok(BackendChoice::Mitsuba(Default::default())),
            ("mitsuba-path", None) => Ok(BackendChoice::Mitsuba(mitsuba::MitsubaOptions {
                path_tracer: true,
                ..Default::default()
            })),
            (other, _) => Err(format!(
                "unknown backend '{other}' (known: {})",
                NAMES.join(", ")
            )),
        }
    }

    /// Builds the backend for `scene` (with `-D` parameters and an optional
    /// forced image size), or says why it cannot be used.
    pub fn create(
        &self,
        scene: &Path,
        defines: &[(String, String)],
        size: Option<(usize, usize)>,
    ) -> Result<Box<dyn Backend>, String> {
        match self {
            BackendChoice::Command { template } => {
                let b = command::CommandBackend::new(template)?;
                b.check_size(size)?;
                Ok(Box::new(b))
            }
            BackendChoice::Builtin(options) => Ok(Box::new(
                builtin::BuiltinBackend::load(scene, defines, size)?.with_options(options)?,
            )),
            BackendChoice::Povray(options) => Ok(Box::new(
                povray::PovrayBackend::new(scene, defines, size)?.with_options(options)?,
            )),
            BackendChoice::Mitsuba(options) => Ok(Box::new(mitsuba::MitsubaBackend::new(
                scene, defines, size, options,
            )?)),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_default_photon_count_follows_the_pixels() {
        assert_eq!(default_photon_count(256, 256), PHOTONS_AT_256);
        assert_eq!(default_photon_count(128, 128), 250_000);
        assert_eq!(default_photon_count(512, 512), 4_000_000);
        assert_eq!(default_photon_count(1024, 256), 4_000_000);
        // 1M * 1920 * 1080 / 65536 = 31.64M, above the cap.
        assert_eq!(default_photon_count(1920, 1080), MAX_DEFAULT_PHOTONS);
        assert_eq!(default_photon_count(1024, 1024), MAX_DEFAULT_PHOTONS);
        assert_eq!(default_photon_count(100, 100), 152_588);
        // Never below a thousand, and no overflow for absurd films.
        assert_eq!(default_photon_count(1, 1), 1000);
        assert_eq!(default_photon_count(0, 0), 1000);
        assert_eq!(
            default_photon_count(usize::MAX, usize::MAX),
            MAX_DEFAULT_PHOTONS
        );
    }

    #[test]
    fn radii_are_checked_against_the_scene_scale() {
        // A unit scene: 1e-3 is fine, 1e-6 is below 128 f32 ulps of 1.7.
        assert!(check_radius_scale(1e-3, 1.7, 1.7).unwrap().is_empty());
        let e = check_radius_scale(1e-6, 1.7, 1.7).unwrap_err();
        assert!(
            e.contains("below what the renderer's f32 coordinates resolve"),
            "{e}"
        );
        assert!(check_radius_scale(f64::NAN, 1.7, 1.7).is_err());
        assert!(check_radius_scale(f64::INFINITY, 1.7, 1.7).is_err());
        // The same relative radius at scale 1e4 is fine; far out it is not.
        assert!(check_radius_scale(10.0, 1.7e4, 1.7e4).unwrap().is_empty());
        assert!(check_radius_scale(1e-3, 1e6, 1e3).is_err());
        let w = check_radius_scale(5.0, 1.7, 1.7).unwrap();
        assert!(
            w[0].contains("exceeds the scene's bounding radius"),
            "{w:?}"
        );
    }
}
