//! `--backend mitsuba` against the real Mitsuba 3 (the pinned wheels from
//! PyPI in the environment `ppm-drive setup mitsuba` makes), at small sizes.
//! The file runs with `harness = false`: `main` lists the tests, which show as
//! `ignored (SKIPPED: ...)` where the environment is missing (and fail
//! instead under `PPM_DRIVE_NO_SKIP=1`, as in `.ci/run`).
//!
//! What is checked: the image depends only on the seed (bit for bit, on any
//! thread count, and whatever the photon buffer's starting size); the
//! closed-form scenes of `tests/builtin_analytic.rs` come out right for every
//! kernel; both examples converge to Mitsuba's own `path` image and to the
//! built-in backend's; a scene the built-in backend refuses (rough and
//! layered BSDFs, `<path>`/`<include>`, a wavelength spectrum, a constant
//! environment) matches its stored `path` reference; and the worker's
//! failure modes (killed, no LLVM, no environment, a bad scene, a bad
//! plugin, a timeout) end the way the README says.

mod common;

use common::{Need, assert_gone, check, compare, image_mean, reference, stat, workers_of};
use ppm_drive::accum::Accumulator;
use ppm_drive::backend::builtin::{BuiltinBackend, BuiltinOptions};
use ppm_drive::backend::mitsuba::worker::{Launch, Worker};
use ppm_drive::backend::mitsuba::{self, MitsubaBackend, MitsubaOptions};
use ppm_drive::backend::{Backend, Control, IterationSpec};
use ppm_drive::image::{Image, read_exr};
use ppm_drive::kernel::Kernel;
use ppm_drive::schedule::{Dim, radius};
use ppm_drive::seed::iteration_seed;
use std::path::{Path, PathBuf};
use std::process::{Command, Output, Stdio};
use std::time::{Duration, Instant};

const BIN: &str = env!("CARGO_BIN_EXE_ppm-drive");

fn root() -> &'static Path {
    Path::new(env!("CARGO_MANIFEST_DIR"))
}

fn fixture(name: &str) -> PathBuf {
    root().join("tests/fixtures/mitsuba").join(name)
}

fn example(name: &str) -> PathBuf {
    root().join("examples").join(name).join("scene.xml")
}

fn defines(d: &[(&str, &str)]) -> Vec<(String, String)> {
    d.iter()
        .map(|(k, v)| (k.to_string(), v.to_string()))
        .collect()
}

/// A ready backend (its first worker started) for `scene`.
fn backend(scene: &Path, d: &[(&str, &str)]) -> MitsubaBackend {
    let b = MitsubaBackend::new(scene, &defines(d), None, &MitsubaOptions::default()).unwrap();
    b.preflight().unwrap();
    b
}

fn spec(work: &Path, index: u64, seed: u64, r: f64, photons: u64, kernel: Kernel) -> IterationSpec {
    IterationSpec {
        index,
        radius: r,
        radius3: r,
        reference_radius: r,
        reference_radius3: r,
        seed,
        master_seed: 0,
        photons,
        eye_samples: None,
        kernel,
        scene: PathBuf::new(),
        defines: vec![],
        size: None,
        expect_size: None,
        work_dir: work.to_path_buf(),
        threads: 2,
    }
}

fn render(b: &dyn Backend, s: &IterationSpec) -> Image {
    b.render(s, &Control::default())
        .expect("the iteration renders")
}

/// Iterations `1..=n` of a run with master seed `seed`: the shrinking radius
/// of Eq. 15 from `r1` with alpha 0.7 (or a fixed radius with `alpha = 1`).
fn iterations(
    b: &dyn Backend,
    n: u64,
    r1: f64,
    alpha: f64,
    photons: u64,
    kernel: Kernel,
    seed: u64,
) -> Vec<Image> {
    let work = tempfile::tempdir().unwrap();
    (1..=n)
        .map(|i| {
            let r = if alpha >= 1.0 {
                r1
            } else {
                radius(r1, i, alpha, Dim::Surface)
            };
            let mut s = spec(work.path(), i, iteration_seed(seed, i), r, photons, kernel);
            // The built-in backend's stratified sampler scrambles by it.
            s.master_seed = seed;
            render(b, &s)
        })
        .collect()
}

fn mean_of(images: &[Image]) -> Image {
    let mut acc = Accumulator::new(images[0].width, images[0].height);
    for i in images {
        acc.add(i);
    }
    acc.mean()
}

fn run(dir: &Path, args: &[&str], env: &[(&str, &str)]) -> Output {
    Command::new(BIN)
        .current_dir(dir)
        .args(args)
        .envs(env.iter().copied())
        .stdin(Stdio::null())
        .output()
        .unwrap()
}

fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

// ---- the image depends only on the seed ---------------------------------

fn same_seed_same_image_on_any_thread_count_and_a_new_seed_a_new_one() {
    let b = backend(&example("cornell-caustic"), &[("res", "48")]);
    let work = tempfile::tempdir().unwrap();
    let mut s = spec(work.path(), 1, 42, 0.05, 60_000, Kernel::Gaussian);
    s.threads = 1;
    let one = render(&b, &s);
    s.threads = 2;
    let two = render(&b, &s);
    assert_eq!(
        one, two,
        "1 and 2 threads must give the same image, bit for bit"
    );
    s.seed = 43;
    let other = render(&b, &s);
    let changed = one
        .data
        .iter()
        .zip(&other.data)
        .filter(|(a, b)| a != b)
        .count();
    assert!(
        changed > one.data.len() / 4,
        "a new seed must give new photons: only {changed} of {} values changed",
        one.data.len()
    );
}

/// Eye samples per pixel given by the driver (`--photons auto`'s choice)
/// render what the scene's own sample count renders, bit for bit.
fn the_drivers_eye_samples_render_as_the_scenes_sample_count() {
    let work = tempfile::tempdir().unwrap();
    let own = backend(&example("cornell-caustic"), &[("res", "32"), ("spp", "3")]);
    let s = spec(work.path(), 2, 7, 0.05, 30_000, Kernel::Box);
    let want = render(&own, &s);
    let one = backend(&example("cornell-caustic"), &[("res", "32"), ("spp", "1")]);
    assert_eq!(Backend::eye_samples(&one), Some(1));
    let given = IterationSpec {
        eye_samples: Some(3),
        ..s.clone()
    };
    assert_eq!(
        render(&one, &given),
        want,
        "3 eye samples given by the driver"
    );
    assert_ne!(render(&one, &s), want, "1 eye sample renders another image");
}

/// `--photons auto` with the mitsuba backend chooses the eye samples too,
/// and records them.
fn photons_auto_chooses_eye_samples_for_the_worker() {
    let d = tempfile::tempdir().unwrap();
    let scene = example("cornell-caustic");
    let args = [
        "render",
        scene.to_str().unwrap(),
        "--backend",
        "mitsuba",
        "-D",
        "res=32",
        "-m",
        "auto",
        "-n",
        "2",
        "-o",
        "out.exr",
        "--report",
        "r.json",
    ];
    let o = run(d.path(), &args, &[]);
    let e = stderr(&o);
    assert!(o.status.success(), "{e}");
    assert!(
        e.contains("at 1000 and 4000 photons and 1 and 4 eye samples per pixel"),
        "{e}"
    );
    let r: serde_json::Value =
        serde_json::from_slice(&std::fs::read(d.path().join("r.json")).unwrap()).unwrap();
    let pilot = &r["parameters"]["photon_pilot"];
    let spp = pilot["chosen_eye_samples"].as_u64().unwrap();
    assert_eq!(r["parameters"]["eye_samples"].as_u64(), Some(spp), "{r}");
    // The default count follows the film: 1M * 32 * 32 / 256^2.
    assert_eq!(pilot["default"].as_u64(), Some(15_625), "{pilot}");
    assert!(
        e.contains(&format!("and {spp} eye samples per pixel for 2 iterations")),
        "{e}"
    );
}

/// The photon-hit buffer starts small, overflows, is grown and the photon
/// pass redone: the image is the one a big buffer gives, bit for bit.
fn a_full_photon_buffer_is_grown_and_nothing_is_dropped() {
    let venv = mitsuba::venv::default_venv();
    let scratch = tempfile::tempdir().unwrap();
    for (name, text) in [
        ("ppm_worker.py", mitsuba::WORKER_PY),
        ("ppm_direct.py", mitsuba::DIRECT_PY),
    ] {
        std::fs::write(scratch.path().join(name), text).unwrap();
    }
    let llvm = mitsuba::venv::find_llvm();
    let launch = Launch {
        python: mitsuba::venv::python(&venv),
        script: scratch.path().join("ppm_worker.py"),
        env: llvm
            .path()
            .map(|p| ("DRJIT_LIBLLVM_PATH".to_string(), p.display().to_string()))
            .into_iter()
            .collect(),
        load: serde_json::json!({
            "cmd": "load", "scene": example("light-fixture").display().to_string(),
            "defines": {"res": "32"}, "variant": if llvm.path().is_some() { "llvm_ad_rgb" } else { "scalar_rgb" },
        }),
    };
    let (mut w, _) = Worker::start(&launch, &scratch.path().join("w.log")).unwrap();
    let mut images = vec![];
    for (k, capacity) in [64u64, 10_000_000].into_iter().enumerate() {
        let out = scratch.path().join(format!("{k}.rgb"));
        let reply = w
            .request(
                &serde_json::json!({"cmd": "render", "iteration": 1, "radius": 0.05, "seed": 9,
                    "photons": 20000, "kernel": "box", "output": out.display().to_string(), "capacity": capacity}),
                None,
            )
            .unwrap();
        let grown = reply["stats"]["buffer_grown"].as_u64().unwrap();
        let hits = reply["stats"]["photon_hits"].as_u64().unwrap();
        eprintln!("capacity {capacity}: {hits} photon hits, buffer grown {grown} time(s)");
        assert_eq!(
            grown > 0,
            capacity == 64,
            "capacity {capacity}: grown {grown}"
        );
        assert!(
            hits > 20_000,
            "light-fixture leaves several hits per photon"
        );
        images.push(std::fs::read(&out).unwrap());
    }
    assert_eq!(images[0], images[1]);
}

// ---- closed forms ----------------------------------------------------------

fn inside_a_diffuse_sphere_with_a_point_light_radiance_is_one_for_every_kernel() {
    let b = backend(&fixture("sphere-point.xml"), &[]);
    for kernel in Kernel::ALL {
        let imgs = iterations(&b, 6, 0.05, 1.0, 100_000, kernel, 11);
        for c in 0..3 {
            check(
                &format!("sphere {kernel} ch{c}"),
                stat(&imgs, |i| image_mean(i, c)),
                1.0,
                0.003,
            );
        }
    }
}

fn max_depth_two_keeps_only_direct_light() {
    // (a/π) I / R² = 0.5 with R = 2, I = 4π.
    let b = backend(
        &fixture("sphere-point.xml"),
        &[("max_depth", "2"), ("R", "2"), ("I", "12.566370614359172")],
    );
    let imgs = iterations(&b, 6, 0.1, 1.0, 50_000, Kernel::Box, 12);
    check("direct only", stat(&imgs, |i| image_mean(i, 1)), 0.5, 0.003);
}

fn white_furnace_with_emitting_walls() {
    let b = backend(&fixture("furnace.xml"), &[]);
    let imgs = iterations(&b, 6, 0.08, 1.0, 100_000, Kernel::Epanechnikov, 13);
    check("furnace", stat(&imgs, |i| image_mean(i, 0)), 5.0, 0.003);
}

// ---- convergence against Mitsuba's own path tracer ----------------------

const PHOTONS: u64 = 250_000;

/// The mitsuba backend at 128x128: the average of `n` iterations from the
/// backend's default radius.
fn mitsuba_average(b: &MitsubaBackend, n: u64, seed: u64) -> Image {
    let r1 = b.default_radius(PHOTONS).unwrap();
    mean_of(&iterations(b, n, r1, 0.7, PHOTONS, Kernel::Box, seed))
}

/// Checks that the average of 32 iterations agrees with the stored `path`
/// reference: the error must be explained by the measured noise of the
/// average plus `max_bias`, must fall from 4 to 32 iterations, and the mean
/// brightness must agree within `brightness`. Returns the 32-iteration
/// average and its measured noise.
fn agrees_with_the_reference(scene: &str, max_bias: f64, brightness: f64) -> (Image, f64) {
    let b = backend(&example(scene), &[("res", "128")]);
    let reference = reference(scene);
    let early = mitsuba_average(&b, 4, 1);
    let a = mitsuba_average(&b, 32, 1);
    let other = mitsuba_average(&b, 32, 2);
    let noise = compare(&a, &other).rel_rmse / std::f64::consts::SQRT_2;
    let (e4, e32) = (compare(&early, &reference), compare(&a, &reference));
    let bound = 1.25 * (noise * noise + max_bias * max_bias).sqrt();
    eprintln!(
        "{scene}: mitsuba backend vs Mitsuba path: rel. RMSE {:.4} (4 it.) -> {:.4} (32 it.); noise {noise:.4}; bound {bound:.4}; brightness {:.4}",
        e4.rel_rmse, e32.rel_rmse, e32.brightness_ratio
    );
    assert!(
        (e32.brightness_ratio - 1.0).abs() < brightness,
        "{scene}: mean brightness off by {:.2} %",
        100.0 * (e32.brightness_ratio - 1.0)
    );
    assert!(
        e32.rel_rmse < 0.8 * e4.rel_rmse,
        "{scene}: the error must fall with iterations"
    );
    assert!(
        e32.rel_rmse < bound,
        "{scene}: error {:.4} not explained by noise {noise:.4} and bias {max_bias}",
        e32.rel_rmse
    );
    (a, noise)
}

/// The built-in backend's 32-iteration average of the same scene, its
/// noise, and the mitsuba backend's agreement with it; both backends'
/// default radii must agree within 1 %.
fn agrees_with_the_builtin(scene: &str, mitsuba: &Image, mitsuba_noise: f64) {
    let path = example(scene);
    // Eq. 1 as both estimate it: without the built-in backend's boundary
    // rays, which the mitsuba integrator does not have.
    let plain = BuiltinOptions {
        boundary_rays: 0,
        ..BuiltinOptions::default()
    };
    let builtin = BuiltinBackend::load(&path, &defines(&[("res", "128")]), None)
        .and_then(|b| b.with_options(&plain))
        .unwrap();
    let r1 = builtin.default_radius(PHOTONS).unwrap();
    let a = mean_of(&iterations(&builtin, 32, r1, 0.7, PHOTONS, Kernel::Box, 1));
    let b = mean_of(&iterations(&builtin, 32, r1, 0.7, PHOTONS, Kernel::Box, 2));
    let noise = compare(&a, &b).rel_rmse / std::f64::consts::SQRT_2;
    let between = compare(mitsuba, &a);
    // Both carry their own noise; the two photon mappers also differ in
    // their kernel bias near edges (the same radius, different estimators).
    let bound = 1.25 * (noise * noise + mitsuba_noise * mitsuba_noise + 0.05 * 0.05).sqrt();
    eprintln!(
        "{scene}: mitsuba vs builtin backend: rel. RMSE {:.4} (bound {bound:.4}; noise {mitsuba_noise:.4} and {noise:.4}); brightness {:.4}",
        between.rel_rmse, between.brightness_ratio
    );
    assert!(
        (between.brightness_ratio - 1.0).abs() < 0.01,
        "{scene}: brightness ratio {}",
        between.brightness_ratio
    );
    assert!(
        between.rel_rmse < bound,
        "{scene}: the two backends differ by {:.4}",
        between.rel_rmse
    );
    // The default radius is the same rule on the same scene.
    let rm = backend(&path, &[("res", "128")])
        .default_radius(PHOTONS)
        .unwrap();
    assert!(
        (rm / r1 - 1.0).abs() < 0.01,
        "default radius {rm} vs the builtin's {r1}"
    );
}

fn cornell_caustic_agrees_with_mitsuba_path_and_the_builtin_backend() {
    let (img, noise) = agrees_with_the_reference("cornell-caustic", 0.05, 0.01);
    agrees_with_the_builtin("cornell-caustic", &img, noise);
}

fn light_fixture_agrees_with_mitsuba_path_and_the_builtin_backend() {
    let (img, noise) = agrees_with_the_reference("light-fixture", 0.05, 0.01);
    agrees_with_the_builtin("light-fixture", &img, noise);
}

/// Rough and layered BSDFs, `<path>` and `<include>`, a wavelength spectrum
/// and a constant environment: all Mitsuba's own, through the worker; the
/// built-in backend, which now reads all of it, must agree too, with the
/// same default radius (both count the surfaces with a diffuse lobe; the
/// worker used to count Mitsuba's `Smooth` flag, glossy lobes too, and
/// its radius was 4 % larger here).
fn mitsuba_materials_agrees_with_mitsuba_path_and_the_builtin_backend() {
    let (img, noise) = agrees_with_the_reference("mitsuba-materials", 0.05, 0.02);
    agrees_with_the_builtin("mitsuba-materials", &img, noise);
}

// ---- the CLI and the worker's failure modes ----------------------------

fn a_worker_killed_mid_run_is_restarted_and_the_run_completes() {
    let d = tempfile::tempdir().unwrap();
    let scene = example("cornell-caustic");
    let child = Command::new(BIN)
        .current_dir(d.path())
        .args([
            "render",
            scene.to_str().unwrap(),
            "--backend",
            "mitsuba",
            "-D",
            "res=64",
            "--photons",
            "400000",
            "-n",
            "8",
            "-o",
            "out.exr",
            "--report",
            "run.json",
            "--checkpoint",
            "ck",
            "--checkpoint-every",
            "1",
        ])
        .stdin(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    // Once the first iteration is saved, kill the worker: seven remain.
    let start = Instant::now();
    while !d.path().join("ck/checkpoint.ppmacc").exists() {
        assert!(
            start.elapsed() < Duration::from_secs(120),
            "no iteration finished"
        );
        std::thread::sleep(Duration::from_millis(10));
    }
    let workers = workers_of(child.id(), "ppm_worker.py");
    assert_eq!(workers.len(), 1, "one worker per job slot: {workers:?}");
    // SAFETY: kill(2) on the worker this test's ppm-drive started.
    assert_eq!(
        unsafe { libc::kill(workers[0], libc::SIGKILL) },
        0,
        "the worker was running"
    );
    let o = child.wait_with_output().unwrap();
    let e = stderr(&o);
    assert!(o.status.success(), "{e}");
    let report: serde_json::Value =
        serde_json::from_slice(&std::fs::read(d.path().join("run.json")).unwrap()).unwrap();
    assert_eq!(report["totals"]["averaged"], 8, "{report}");
    assert_eq!(
        report["totals"]["failed"], 0,
        "the killed iteration is retried: {report}"
    );
    assert!(d.path().join("out.exr").exists());
}

fn without_llvm_the_scalar_variant_renders_with_a_warning() {
    let d = tempfile::tempdir().unwrap();
    let scene = fixture("sphere-point.xml");
    let o = run(
        d.path(),
        &[
            "render",
            scene.to_str().unwrap(),
            "--backend",
            "mitsuba",
            "-D",
            "res=8",
            "--photons",
            "20000",
            "--radius",
            "0.1",
            "-n",
            "2",
            "-o",
            "out.exr",
            "--report",
            "run.json",
        ],
        &[("DRJIT_LIBLLVM_PATH", "/nonexistent/libLLVM.so")],
    );
    let e = stderr(&o);
    assert!(o.status.success(), "{e}");
    assert!(
        e.contains("DRJIT_LIBLLVM_PATH=/nonexistent/libLLVM.so does not exist")
            && e.contains("scalar_rgb"),
        "{e}"
    );
    let report = std::fs::read_to_string(d.path().join("run.json")).unwrap();
    assert!(
        report.contains("mitsuba scalar_rgb"),
        "the identity names the variant: {report}"
    );
    // The closed form holds in the scalar variant too (radiance 1).
    let img = read_exr(&d.path().join("out.exr"), None).unwrap();
    let m = image_mean(&img, 1);
    assert!((m - 1.0).abs() < 0.1, "scalar_rgb sphere radiance {m}");
}

fn a_missing_environment_is_exit_2_with_the_setup_command() {
    let d = tempfile::tempdir().unwrap();
    let scene = example("cornell-caustic");
    let o = run(
        d.path(),
        &[
            "render",
            scene.to_str().unwrap(),
            "--backend",
            "mitsuba",
            "--mitsuba-venv",
            "/nonexistent/venv",
            "-o",
            "out.exr",
        ],
        &[],
    );
    let e = stderr(&o);
    assert_eq!(o.status.code(), Some(2), "{e}");
    assert!(
        e.contains("no Mitsuba environment at /nonexistent/venv")
            && e.contains("ppm-drive setup mitsuba --venv /nonexistent/venv"),
        "{e}"
    );
    assert!(!d.path().join("out.exr").exists());
}

/// Mitsuba's own messages, and scenes its photon mapper cannot draw
/// (media), stop the run before any iteration.
fn mitsuba_errors_stop_the_run_before_it_starts() {
    let d = tempfile::tempdir().unwrap();
    let bad_xml = d.path().join("bad.xml");
    std::fs::write(
        &bad_xml,
        "<scene version=\"3.0.0\"><shape type=\"sphere\"></scene>",
    )
    .unwrap();
    let (cornell, broken) = (example("cornell-caustic"), fixture("broken.xml"));
    let fog = example("fog-caustic");
    let cases: Vec<(Vec<&str>, Vec<&str>)> = vec![
        (
            vec![bad_xml.to_str().unwrap()],
            vec!["Mitsuba cannot load", "bad.xml"],
        ),
        (vec![broken.to_str().unwrap()], vec!["nosuchbsdf"]),
        (
            vec![cornell.to_str().unwrap(), "-D", "foo=3"],
            vec![
                "-D foo",
                "declares no <default name=\"foo\"",
                "res, spp, max_depth, rr_depth",
            ],
        ),
        (
            vec![
                cornell.to_str().unwrap(),
                "--mitsuba-variant",
                "llvm_ad_spectral",
            ],
            vec!["photons carry RGB"],
        ),
        (
            vec![cornell.to_str().unwrap(), "--mitsuba-variant", "nosuch_rgb"],
            vec!["variant nosuch_rgb is not in this Mitsuba build"],
        ),
        (
            vec![cornell.to_str().unwrap(), "--size", "40x30"],
            vec!["another aspect ratio"],
        ),
        (
            vec![fog.to_str().unwrap(), "-D", "res=16"],
            vec!["participating media", "--backend builtin"],
        ),
    ];
    for (args, says) in cases {
        let mut all = vec!["render"];
        all.extend(&args);
        all.extend(["--backend", "mitsuba", "-o", "out.exr"]);
        let o = run(d.path(), &all, &[]);
        let e = stderr(&o);
        assert_eq!(o.status.code(), Some(2), "{args:?}: {e}");
        assert_eq!(
            e.trim().lines().filter(|l| l.starts_with("error:")).count(),
            1,
            "{e}"
        );
        for s in says {
            assert!(e.contains(s), "{args:?}: expected {s:?} in: {e}");
        }
        assert!(!d.path().join("out.exr").exists());
    }
}

fn the_example_plugin_wraps_mitsubas_path_tracer() {
    let d = tempfile::tempdir().unwrap();
    let scene = example("cornell-caustic");
    let plugin = root().join("adapters/mitsuba/example_plugin.py");
    let base = [
        "render",
        scene.to_str().unwrap(),
        "--backend",
        "mitsuba",
        "-D",
        "res=64",
        "--radius",
        "0.05",
        "--mitsuba-plugin",
        plugin.to_str().unwrap(),
        "--mitsuba-integrator",
        "example_path",
    ];
    let mut args = base.to_vec();
    args.extend([
        "-n",
        "16",
        "-o",
        "out.exr",
        "--std-error",
        "se.exr",
        "--report",
        "run.json",
    ]);
    let o = run(d.path(), &args, &[]);
    assert!(o.status.success(), "{}", stderr(&o));
    // The 64x64 average against the 128x128 reference, 2x2-averaged.
    let got = read_exr(&d.path().join("out.exr"), None).unwrap();
    let r = reference("cornell-caustic");
    let down = Image::from_fn(64, 64, |x, y| {
        let mut p = [0.0f32; 3];
        for (dx, dy) in [(0, 0), (1, 0), (0, 1), (1, 1)] {
            let q = r.pixel(2 * x + dx, 2 * y + dy);
            for c in 0..3 {
                p[c] += q[c] / 4.0;
            }
        }
        p
    });
    let cmp = compare(&got, &down);
    eprintln!(
        "example plugin, 16 iterations: brightness {:.4}, rel. RMSE {:.4}",
        cmp.brightness_ratio, cmp.rel_rmse
    );
    assert!(
        (cmp.brightness_ratio - 1.0).abs() < 0.02,
        "{}",
        cmp.brightness_ratio
    );
    // Each iteration had its own seed: the iterations differ.
    let se = read_exr(&d.path().join("se.exr"), None).unwrap();
    assert!(image_mean(&se, 1) > 0.0);
    let report = std::fs::read_to_string(d.path().join("run.json")).unwrap();
    assert!(report.contains("plugin example_path"), "{report}");
    // The plugin chooses its own kernel; one that registers nothing is refused.
    let mut k = base.to_vec();
    k.extend(["--kernel", "gaussian", "-n", "1", "-o", "k.exr"]);
    let o = run(d.path(), &k, &[]);
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(
        stderr(&o).contains("leave --kernel at box"),
        "{}",
        stderr(&o)
    );
    let none = fixture("no_register.py");
    let mut n = base.to_vec();
    n[9] = none.to_str().unwrap();
    n.extend(["-n", "1", "-o", "n.exr"]);
    let o = run(d.path(), &n, &[]);
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(
        stderr(&o).contains("does not provide a usable integrator 'example_path'"),
        "{}",
        stderr(&o)
    );
}

fn a_timeout_kills_the_worker_and_leaves_none_behind() {
    let d = tempfile::tempdir().unwrap();
    let scene = example("cornell-caustic");
    let child = Command::new(BIN)
        .current_dir(d.path())
        .args([
            "render",
            scene.to_str().unwrap(),
            "--backend",
            "mitsuba",
            "-D",
            "res=64",
            "--iteration-timeout",
            "1ms",
            "--max-failures",
            "2",
            "-n",
            "4",
            "-o",
            "out.exr",
        ])
        .stdin(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let mut child = child;
    let mut seen = vec![];
    while child.try_wait().unwrap().is_none() {
        seen.extend(workers_of(child.id(), "ppm_worker.py"));
        std::thread::sleep(Duration::from_millis(2));
    }
    let o = child.wait_with_output().unwrap();
    let e = stderr(&o);
    assert_eq!(o.status.code(), Some(1), "{e}");
    assert!(e.contains("timed out"), "{e}");
    assert!(!seen.is_empty(), "no worker was seen");
    assert_gone(&seen);
    assert!(!d.path().join("out.exr").exists());
}

fn ctrl_c_kills_the_worker_and_keeps_the_finished_iterations() {
    let d = tempfile::tempdir().unwrap();
    let scene = example("cornell-caustic");
    let child = Command::new(BIN)
        .current_dir(d.path())
        .args([
            "render",
            scene.to_str().unwrap(),
            "--backend",
            "mitsuba",
            "-D",
            "res=64",
            "--photons",
            "400000",
            "-n",
            "100",
            "-o",
            "out.exr",
            "--checkpoint",
            "ck",
            "--checkpoint-every",
            "1",
        ])
        .stdin(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let start = Instant::now();
    while !d.path().join("ck/checkpoint.ppmacc").exists() {
        assert!(
            start.elapsed() < Duration::from_secs(120),
            "no iteration finished"
        );
        std::thread::sleep(Duration::from_millis(10));
    }
    let pid = child.id();
    let workers = workers_of(pid, "ppm_worker.py");
    assert_eq!(workers.len(), 1, "{workers:?}");
    // SAFETY: kill(2) on the ppm-drive this test started.
    unsafe { libc::kill(pid as i32, libc::SIGINT) };
    let o = child.wait_with_output().unwrap();
    let e = stderr(&o);
    assert_eq!(o.status.code(), Some(130), "{e}");
    assert!(e.contains("--resume --checkpoint ck"), "{e}");
    assert_gone(&workers);
    assert!(
        d.path().join("out.exr").exists(),
        "the average so far is written"
    );
}

fn the_cli_renders_at_another_size_and_doctor_reports_the_environment() {
    let d = tempfile::tempdir().unwrap();
    let scene = example("cornell-caustic");
    let o = run(
        d.path(),
        &[
            "render",
            scene.to_str().unwrap(),
            "--backend",
            "mitsuba",
            "--size",
            "40x40",
            "--photons",
            "50000",
            "-n",
            "2",
            "-o",
            "out.exr",
            "--preview",
            "out.png",
        ],
        &[],
    );
    let e = stderr(&o);
    assert!(o.status.success(), "{e}");
    assert!(
        e.contains("default reference radius") && e.contains("per iteration: mitsuba"),
        "{e}"
    );
    let img = read_exr(&d.path().join("out.exr"), None).unwrap();
    assert_eq!((img.width, img.height), (40, 40));
    let doc = run(d.path(), &["doctor"], &[]);
    let text = String::from_utf8_lossy(&doc.stdout);
    let (m, dj) = mitsuba::venv::pinned_versions();
    assert!(
        text.contains(&format!("mitsuba  available: Mitsuba {m}, Dr.Jit {dj}")),
        "{text}"
    );
}

fn main() -> std::process::ExitCode {
    let mitsuba = Need::mitsuba();
    let mut all = trials!(&mitsuba;
        same_seed_same_image_on_any_thread_count_and_a_new_seed_a_new_one,
        the_drivers_eye_samples_render_as_the_scenes_sample_count,
        photons_auto_chooses_eye_samples_for_the_worker,
        a_full_photon_buffer_is_grown_and_nothing_is_dropped,
        inside_a_diffuse_sphere_with_a_point_light_radiance_is_one_for_every_kernel,
        max_depth_two_keeps_only_direct_light,
        white_furnace_with_emitting_walls,
        cornell_caustic_agrees_with_mitsuba_path_and_the_builtin_backend,
        light_fixture_agrees_with_mitsuba_path_and_the_builtin_backend,
        mitsuba_materials_agrees_with_mitsuba_path_and_the_builtin_backend,
        a_worker_killed_mid_run_is_restarted_and_the_run_completes,
        without_llvm_the_scalar_variant_renders_with_a_warning,
        mitsuba_errors_stop_the_run_before_it_starts,
        the_example_plugin_wraps_mitsubas_path_tracer,
        a_timeout_kills_the_worker_and_leaves_none_behind,
        ctrl_c_kills_the_worker_and_keeps_the_finished_iterations,
        the_cli_renders_at_another_size_and_doctor_reports_the_environment,
    );
    all.extend(trials!(&Need::nothing(); a_missing_environment_is_exit_2_with_the_setup_command));
    common::run(all)
}
