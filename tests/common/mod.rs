//! A test-only backend for exercising the driver without any renderer: its
//! image is a pure function of the iteration spec, and it can be told to
//! fail, panic, produce NaNs, change size, take time, or raise the interrupt flag.
#![allow(dead_code)]

use ppm_drive::backend::{Backend, BackendError, Control, IterationSpec};
use ppm_drive::image::Image;
use ppm_drive::run::budget::ManualClock;
use ppm_drive::seed::splitmix64;
use std::collections::HashMap;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Duration;

pub const W: usize = 8;
pub const H: usize = 6;

#[derive(Clone, Debug)]
pub enum Behaviour {
    Fail,
    Nan,
    Inf,
    WrongSize,
    Negative,
    Huge,
    /// Sleep (real time) before answering.
    Sleep(Duration),
    /// Block until cancelled.
    Hang,
    /// Raise the interrupt flag, then render normally.
    Interrupt,
    Unavailable,
    /// Panic, as a bug in a backend would.
    Panic,
}

#[derive(Default)]
pub struct TestBackend {
    pub rules: HashMap<u64, Behaviour>,
    pub default: Option<Behaviour>,
    /// Every render advances this clock by `tick`.
    pub clock: Option<Arc<ManualClock>>,
    pub tick: Duration,
    pub interrupt: Option<Arc<AtomicBool>>,
    /// Sleep a pseudo-random 0..jitter ms per iteration, to shuffle completion order.
    pub jitter_ms: u64,
}

/// The image iteration `spec` renders: noise from the seed plus a radius term.
pub fn expected_image(spec_seed: u64, radius: f64) -> Image {
    Image::from_fn(W, H, |x, y| {
        let mut px = [0.0f32; 3];
        for (c, v) in px.iter_mut().enumerate() {
            let h = splitmix64(spec_seed ^ splitmix64((x + W * (y + H * c)) as u64));
            *v = ((h >> 11) as f64 / (1u64 << 53) as f64 + radius) as f32;
        }
        px
    })
}

impl Backend for TestBackend {
    fn name(&self) -> &'static str {
        "test"
    }
    fn identity(&self) -> String {
        "test backend".into()
    }
    fn preflight(&self) -> Result<(), BackendError> {
        Ok(())
    }
    fn default_jobs(&self) -> usize {
        2
    }
    fn render(&self, spec: &IterationSpec, ctl: &Control) -> Result<Image, BackendError> {
        if let Some(c) = &self.clock {
            c.advance(self.tick);
        }
        if self.jitter_ms > 0 {
            std::thread::sleep(Duration::from_millis(
                splitmix64(spec.seed) % self.jitter_ms,
            ));
        }
        let mut img = expected_image(spec.seed, spec.radius);
        match self.rules.get(&spec.index).or(self.default.as_ref()) {
            None => {}
            Some(Behaviour::Fail) => {
                return Err(BackendError::Failed(format!(
                    "simulated failure of iteration {}",
                    spec.index
                )));
            }
            Some(Behaviour::Unavailable) => {
                return Err(BackendError::Unavailable("renderer vanished".into()));
            }
            Some(Behaviour::Panic) => panic!("simulated bug in iteration {}", spec.index),
            Some(Behaviour::Nan) => img.data[4] = f32::NAN,
            Some(Behaviour::Inf) => img.data[0] = f32::INFINITY,
            Some(Behaviour::WrongSize) => img = Image::new(W + 1, H),
            Some(Behaviour::Negative) => img.data[1] = -0.25,
            Some(Behaviour::Huge) => img.data[2] = 1e38,
            Some(Behaviour::Sleep(d)) => std::thread::sleep(*d),
            Some(Behaviour::Hang) => {
                for _ in 0..5000 {
                    if ctl.is_cancelled() {
                        return Err(BackendError::Cancelled);
                    }
                    std::thread::sleep(Duration::from_millis(1));
                }
                panic!("Hang was never cancelled");
            }
            Some(Behaviour::Interrupt) => self
                .interrupt
                .as_ref()
                .unwrap()
                .store(true, Ordering::SeqCst),
        }
        Ok(img)
    }
}

// ---- Scenes with closed-form answers for the built-in renderer ---------------

use ppm_drive::backend::builtin::DEFAULT_BOUNDARY_RAYS;
use ppm_drive::kernel::Kernel;
use ppm_drive::math::{Transform, Vec3};
use ppm_drive::render::world::World;
use ppm_drive::render::{EyeSampler, IterationParams, Radii, render};
use ppm_drive::scene::{
    Bsdf, BsdfKind, Camera, FovAxis, Geometry, Light, PathLimits, Rgb, Scene, Shape, WORLD_AXES,
};
use ppm_drive::seed::iteration_seed;

pub fn camera(to_world: Transform, fov: f64, size: usize) -> Camera {
    Camera {
        to_world,
        orthographic: false,
        fov,
        fov_axis: FovAxis::X,
        near_clip: 1e-3,
        width: size,
        height: size,
        samples_per_pixel: 1,
        lens: None,
    }
}

pub fn diffuse(a: f32, two_sided: bool) -> Bsdf {
    Bsdf {
        kind: BsdfKind::Diffuse {
            reflectance: Vec3::splat(a).into(),
        },
        two_sided,
        perturb: None,
    }
}

pub fn sphere_shape(radius: f32, bsdf: Bsdf, emission: Option<Rgb>) -> Shape {
    Shape {
        geometry: Geometry::Sphere {
            center: Vec3::ZERO,
            radius,
            axes: WORLD_AXES,
        },
        bsdf,
        emission,
        flip_normals: true,
        interior: None,
        exterior: None,
        origin: "test".into(),
    }
}

/// Inside a sphere of radius 1 with walls of BSDF `bsdf` around a point
/// light of intensity π at its centre, seen from the centre at `size` x
/// `size`: with a diffuse wall of albedo 0.5, L = 1 everywhere (pbrt's
/// integrator test) and the photons are spread uniformly.
pub fn point_lit_sphere(bsdf: Bsdf, size: usize) -> Scene {
    Scene {
        camera: camera(
            Transform::look_at([0.0; 3], [0.0, 0.0, 1.0], [0.0, 1.0, 0.0]).unwrap(),
            90.0,
            size,
        ),
        shapes: vec![sphere_shape(1.0, bsdf, None)],
        lights: vec![Light::Point {
            position: Vec3::ZERO,
            intensity: Vec3::splat(std::f32::consts::PI),
        }],
        limits: PathLimits::default(),
        media: vec![],
        camera_medium: None,
        warnings: vec![],
    }
}

/// Renders iterations 1..=`k` of a run with master seed 11, the default
/// (stratified) eye sampler and the default `--boundary-rays`; returns the
/// per-iteration images.
/// (Their spread overstates the noise of their average, which the
/// stratification lowers: checks built on it stay conservative.)
pub fn iterations(scene: &Scene, k: u64, radius: f64, photons: u64, kernel: Kernel) -> Vec<Image> {
    iterations3(scene, k, (radius, radius), photons, kernel)
}

/// [`iterations`] with the surface and the volume radius (`--radius3`) apart.
pub fn iterations3(
    scene: &Scene,
    k: u64,
    radii: (f64, f64),
    photons: u64,
    kernel: Kernel,
) -> Vec<Image> {
    iterations_local(scene, k, radii, photons, kernel, |_| Radii::Global)
}

/// [`iterations3`] with iteration i's radius mode `mode(i)` (local
/// reference radii, `--radius-mode knn|footprint`).
pub fn iterations_local(
    scene: &Scene,
    k: u64,
    radii: (f64, f64),
    photons: u64,
    kernel: Kernel,
    mode: impl Fn(u64) -> Radii,
) -> Vec<Image> {
    let rays = DEFAULT_BOUNDARY_RAYS;
    let eye = |i| EyeSampler::Stratified {
        master: 11,
        index: i,
    };
    iterations_with(scene, k, radii, photons, (kernel, rays), eye, mode)
}

/// The same with independent eye samples and no boundary rays (the
/// paper's i.i.d. iterations of Eq. 1 as it stands).
pub fn iterations_iid(
    scene: &Scene,
    k: u64,
    radius: f64,
    photons: u64,
    kernel: Kernel,
) -> Vec<Image> {
    let eye = |_| EyeSampler::Independent;
    iterations_with(
        scene,
        k,
        (radius, radius),
        photons,
        (kernel, 0),
        eye,
        |_| Radii::Global,
    )
}

fn iterations_with(
    scene: &Scene,
    k: u64,
    (radius, radius3): (f64, f64),
    photons: u64,
    (kernel, boundary_rays): (Kernel, u32),
    eye: impl Fn(u64) -> EyeSampler,
    mode: impl Fn(u64) -> Radii,
) -> Vec<Image> {
    let mut world = World::new(scene).unwrap();
    world.boundary_rays = boundary_rays;
    (1..=k)
        .map(|i| {
            let p = IterationParams {
                radius,
                radius3,
                seed: iteration_seed(11, i),
                photons,
                kernel,
                cancelled: &|| false,
                radii: mode(i),
                eye: eye(i),
                eye_samples: None,
            };
            render(&world, &p).unwrap().0
        })
        .collect()
}

// ---- Checks of averages against analytic answers -------------------------

/// Mean and standard error (over iterations) of `f(image)`.
pub fn stat(images: &[Image], f: impl Fn(&Image) -> f64) -> (f64, f64) {
    let v: Vec<f64> = images.iter().map(f).collect();
    let n = v.len() as f64;
    let mean = v.iter().sum::<f64>() / n;
    let var = v.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / (n - 1.0);
    (mean, (var / n).sqrt())
}

pub fn image_mean(img: &Image, channel: usize) -> f64 {
    img.data
        .iter()
        .skip(channel)
        .step_by(3)
        .map(|&v| v as f64)
        .sum::<f64>()
        / (img.width * img.height) as f64
}

pub fn check(name: &str, (mean, se): (f64, f64), want: f64, bias: f64) {
    let tol = 4.0 * se + bias * want.abs();
    eprintln!("{name}: {mean:.5} ± {se:.5} (want {want:.5}, tolerance {tol:.5})");
    assert!(
        (mean - want).abs() <= tol,
        "{name}: {mean} vs {want} (tolerance {tol})"
    );
    assert!(
        se < 0.05 * want.abs(),
        "{name}: too noisy to be a test (se {se})"
    );
}

/// [`check`] of each channel's image mean against `want`.
pub fn check_rgb(name: &str, images: &[Image], want: [f64; 3], bias: f64) {
    for (c, w) in want.into_iter().enumerate() {
        check(
            &format!("{name}, channel {c}"),
            stat(images, |i| image_mean(i, c)),
            w,
            bias,
        );
    }
}

/// `demo memoryless`'s `DIR/memoryless.md` says that its four ways of
/// averaging agree to the last bit.
pub fn assert_memoryless_ways_identical(md: &str, what: &str) {
    for way in [
        "| in order |",
        "| shuffled |",
        "| 4 jobs |",
        "| two halves |",
    ] {
        let line = md
            .lines()
            .find(|l| l.starts_with(way))
            .unwrap_or_else(|| panic!("{what}: {way} in {md}"));
        assert!(
            line.ends_with("| 0.000e0 / 0.000e0 | yes |"),
            "{what}: {line}"
        );
    }
}

/// How an image compares with a reference.
pub struct Comparison {
    /// RMSE over pixels and channels of the values clamped to [0, 1] (the
    /// display range, so that the light's own pixels, ~18 in the reference,
    /// do not dominate), relative to the mean clamped reference.
    pub rel_rmse: f64,
    /// Ratio of the mean (unclamped) values.
    pub brightness_ratio: f64,
}

pub fn compare(got: &Image, reference: &Image) -> Comparison {
    assert_eq!((got.width, got.height), (reference.width, reference.height));
    let n = got.data.len() as f64;
    let clamp = |v: f32| (v as f64).clamp(0.0, 1.0);
    let mean_ref = reference.data.iter().map(|&v| v as f64).sum::<f64>() / n;
    let mean_got = got.data.iter().map(|&v| v as f64).sum::<f64>() / n;
    let mean_ref_clamped = reference.data.iter().map(|&v| clamp(v)).sum::<f64>() / n;
    let mse = got
        .data
        .iter()
        .zip(&reference.data)
        .map(|(&a, &b)| (clamp(a) - clamp(b)).powi(2))
        .sum::<f64>()
        / n;
    Comparison {
        rel_rmse: mse.sqrt() / mean_ref_clamped,
        brightness_ratio: mean_got / mean_ref,
    }
}

/// A stored Mitsuba 3 `path` reference (tests/data/references).
pub fn reference(scene: &str) -> Image {
    ppm_drive::image::read_exr(
        &std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("tests/data/references")
            .join(format!("{scene}.exr")),
        None,
    )
    .unwrap()
}

// ---- What tests need from the machine ------------------------------------

/// What a group of tests needs from the machine: an external program, or
/// Mitsuba's environment. Files with such tests run with `harness = false`
/// (libtest-mimic) so that a missing program shows in the test summary as
/// `ignored (SKIPPED: ...)` with the install command, and under
/// `PPM_DRIVE_NO_SKIP=1` (as `.ci/run` sets) fails instead.
pub struct Need {
    missing: Option<String>,
}

impl Need {
    /// Nothing beyond the build.
    pub fn nothing() -> Need {
        Need { missing: None }
    }

    /// `program` on PATH, installed with `install`.
    pub fn program(program: &str, install: &str) -> Need {
        Need {
            missing: ppm_drive::backend::command::find_program(program).is_none().then(|| {
                format!(
                    "'{program}' is not installed (install with: {install}, or run scripts/install-deps.sh)"
                )
            }),
        }
    }

    /// A file or directory that a package installs (`install`).
    pub fn path(path: &str, install: &str) -> Need {
        Need {
            missing: (!std::path::Path::new(path).exists()).then(|| {
                format!(
                    "{path} is missing (install with: {install}, or run scripts/install-deps.sh)"
                )
            }),
        }
    }

    /// Both needs.
    pub fn and(self, other: Need) -> Need {
        Need {
            missing: self.missing.or(other.missing),
        }
    }

    /// What scripts/slurm-test-cluster.sh needs to start a real one-node
    /// Slurm cluster: root, and Slurm's and munge's programs.
    pub fn slurm() -> Need {
        const INSTALL: &str = "apt-get install slurmctld slurmd slurm-client munge";
        let root = std::fs::read_to_string("/proc/self/status").is_ok_and(|s| {
            s.lines()
                .any(|l| l.starts_with("Uid:") && l.split_whitespace().nth(2) == Some("0"))
        });
        let root = Need {
            missing: (!root)
                .then(|| "the Slurm tests start slurmctld and slurmd and need root".into()),
        };
        ["sbatch", "slurmctld", "slurmd", "munged"]
            .into_iter()
            .fold(root, |need, p| need.and(Need::program(p, INSTALL)))
    }

    /// The Mitsuba environment that `ppm-drive setup mitsuba` makes.
    pub fn mitsuba() -> Need {
        let venv = ppm_drive::backend::mitsuba::venv::default_venv();
        Need {
            missing: ppm_drive::backend::mitsuba::venv::installed_versions(&venv).err(),
        }
    }
}

fn no_skip() -> bool {
    std::env::var("PPM_DRIVE_NO_SKIP").is_ok_and(|v| v == "1")
}

/// One test, run if `need` is met; otherwise skipped visibly (or failed
/// under `PPM_DRIVE_NO_SKIP=1`).
pub fn trial(name: &str, need: &Need, test: fn()) -> libtest_mimic::Trial {
    use libtest_mimic::{Completion, Trial};
    match &need.missing {
        None => Trial::test(name, move || {
            test();
            Ok(())
        }),
        Some(why) if no_skip() => {
            let msg = format!("PPM_DRIVE_NO_SKIP=1 but {why}");
            Trial::test(name, move || Err(msg.into()))
        }
        Some(why) => {
            let msg = format!("SKIPPED: {why}");
            Trial::ignorable_test(name, move || Ok(Completion::ignored_with(msg)))
        }
    }
}

/// `trials!(need; test_a, test_b)`: the [`trial`]s of the named test functions.
#[macro_export]
macro_rules! trials {
    ($need:expr; $($test:ident),* $(,)?) => {
        vec![$(common::trial(stringify!($test), $need, $test)),*]
    };
}

/// Runs a `harness = false` test file's trials with libtest's flags.
pub fn run(trials: Vec<libtest_mimic::Trial>) -> std::process::ExitCode {
    libtest_mimic::run(&libtest_mimic::Arguments::from_args(), trials).exit_code()
}

// ---- Child processes -----------------------------------------------------

/// Pids of the children of `parent` whose command line mentions `script`
/// (a Mitsuba worker: `ppm_worker.py`, `reference.py`).
pub fn workers_of(parent: u32, script: &str) -> Vec<i32> {
    let Ok(dir) = std::fs::read_dir("/proc") else {
        return vec![];
    };
    dir.filter_map(|e| {
        let pid: i32 = e.ok()?.file_name().to_str()?.parse().ok()?;
        let stat = std::fs::read_to_string(format!("/proc/{pid}/stat")).ok()?;
        let ppid: u32 = stat
            .rsplit_once(')')?
            .1
            .split_whitespace()
            .nth(1)?
            .parse()
            .ok()?;
        let cmd = std::fs::read(format!("/proc/{pid}/cmdline")).ok()?;
        (ppid == parent && String::from_utf8_lossy(&cmd).contains(script)).then_some(pid)
    })
    .collect()
}

/// Waits until none of `pids` runs any more (a zombie counts as gone).
pub fn assert_gone(pids: &[i32]) {
    let alive = |p: &i32| {
        std::fs::read_to_string(format!("/proc/{p}/stat")).is_ok_and(|s| {
            s.rsplit_once(')')
                .is_some_and(|(_, t)| !t.trim_start().starts_with('Z'))
        })
    };
    let start = std::time::Instant::now();
    while pids.iter().any(alive) {
        assert!(
            start.elapsed() < Duration::from_secs(5),
            "a worker outlived the run: {pids:?}"
        );
        std::thread::sleep(Duration::from_millis(20));
    }
}

/// A POV-Ray scene of `tests/fixtures/povray`.
pub fn povray_fixture(name: &str) -> std::path::PathBuf {
    std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("tests/fixtures/povray")
        .join(name)
}
