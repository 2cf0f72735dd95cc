//! Speed of `--backend mitsuba` (`cargo bench --bench mitsuba`), beside the
//! built-in backend on the same scene and settings. Prints figures; never
//! fails on time. Needs the environment of `ppm-drive setup mitsuba`
//! (prints a notice and exits without it).
//!
//! 1. Seconds per iteration in the long-lived worker (as the driver sees it,
//!    and inside Mitsuba), against a fresh worker process per iteration.
//! 2. Photon paths per CPU-second of each backend (the worker's CPU time,
//!    from /proc, for the mitsuba backend).
//! 3. The error against the stored Mitsuba `path` reference after the same
//!    CPU time (`PPM_BENCH_CPU` CPU-seconds, default 20), each backend with
//!    its default radius and 250k photons per iteration, alpha 0.7.
//!
//! `PPM_BENCH_PHOTONS`, `PPM_BENCH_RES`, `PPM_BENCH_ITERATIONS` set part 1
//! and 2 (default 1M photons, 256x256, 6 iterations); `PPM_BENCH_SCENES`
//! picks the examples.

use ppm_drive::accum::Accumulator;
use ppm_drive::backend::Backend;
use ppm_drive::backend::builtin::BuiltinBackend;
use ppm_drive::backend::mitsuba::worker::{Launch, Worker};
use ppm_drive::backend::mitsuba::{self, read_raw_rgb, venv};
use ppm_drive::image::{Image, read_exr};
use ppm_drive::kernel::Kernel;
use ppm_drive::os::process_cpu_seconds;
use ppm_drive::render::{EyeSampler, IterationParams, Radii, render};
use ppm_drive::schedule::{Dim, radius};
use ppm_drive::seed::iteration_seed;
use serde_json::{Value, json};
use std::path::{Path, PathBuf};
use std::time::Instant;

fn env(k: &str, d: u64) -> u64 {
    std::env::var(k)
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(d)
}

fn scene(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("examples")
        .join(name)
        .join("scene.xml")
}

/// CPU seconds (user + system) a process has used so far.
fn cpu_of(pid: u32) -> f64 {
    let stat = std::fs::read_to_string(format!("/proc/{pid}/stat")).unwrap_or_default();
    let fields: Vec<f64> = stat
        .rsplit_once(')')
        .map(|(_, t)| {
            t.split_whitespace()
                .filter_map(|f| f.parse().ok())
                .collect()
        })
        .unwrap_or_default();
    // After the command name: state ppid ... utime (index 11), stime (12).
    // SAFETY: sysconf has no preconditions.
    let tick = unsafe { libc::sysconf(libc::_SC_CLK_TCK) } as f64;
    (fields.get(10).unwrap_or(&0.0) + fields.get(11).unwrap_or(&0.0)) / tick
}

struct MitsubaRun {
    launch: Launch,
    _scratch: tempfile::TempDir,
}

impl MitsubaRun {
    fn new(name: &str, res: u64) -> MitsubaRun {
        let scratch = tempfile::tempdir().unwrap();
        for (f, text) in [
            ("ppm_worker.py", mitsuba::WORKER_PY),
            ("ppm_direct.py", mitsuba::DIRECT_PY),
        ] {
            std::fs::write(scratch.path().join(f), text).unwrap();
        }
        let llvm = venv::find_llvm();
        let launch = Launch {
            python: venv::python(&venv::default_venv()),
            script: scratch.path().join("ppm_worker.py"),
            env: llvm
                .path()
                .map(|p| ("DRJIT_LIBLLVM_PATH".into(), p.display().to_string()))
                .into_iter()
                .collect(),
            load: json!({"cmd": "load", "scene": scene(name).display().to_string(),
                "defines": {"res": res.to_string(), "spp": "1"},
                "variant": if llvm.path().is_some() { "llvm_ad_rgb" } else { "scalar_rgb" }}),
        };
        MitsubaRun {
            launch,
            _scratch: scratch,
        }
    }

    fn start(&self) -> (Worker, Value) {
        let log = self._scratch.path().join("worker.log");
        Worker::start(&self.launch, &log).expect("the worker starts")
    }

    /// One iteration: the image, the reply and the driver-side wall time.
    fn iteration(&self, w: &mut Worker, i: u64, r: f64, photons: u64) -> (Image, Value, f64) {
        let out = self._scratch.path().join("it.rgb");
        let t = Instant::now();
        let reply = w
            .request(
                &json!({"cmd": "render", "iteration": i, "radius": r,
                    "seed": iteration_seed(0, i) & (i64::MAX as u64), "photons": photons,
                    "kernel": "box", "output": out.display().to_string()}),
                None,
            )
            .expect("the iteration renders");
        let img = read_raw_rgb(&out, &reply).unwrap();
        (img, reply, t.elapsed().as_secs_f64())
    }
}

fn default_radius(info: &Value, photons: u64) -> f64 {
    let f = |k: &str| info[k].as_f64().unwrap();
    ppm_drive::backend::default_reference_radius(
        f("diffuse_area"),
        f("footprint"),
        f("bounding_radius"),
        photons,
    )
}

fn speed(name: &str, photons: u64, res: u64, n: u64) {
    let run = MitsubaRun::new(name, res);
    let t0 = Instant::now();
    let (mut w, info) = run.start();
    let startup = t0.elapsed().as_secs_f64();
    let r1 = default_radius(&info, photons);
    // The first iteration compiles (or loads) the kernels: report it apart.
    let (_, _, first) = run.iteration(&mut w, 1, r1, photons);
    let (mut wall, mut inside, mut cpu) = (0.0, 0.0, 0.0);
    let (mut ph, mut grid, mut eye) = (0.0, 0.0, 0.0);
    for i in 2..=n + 1 {
        let c0 = cpu_of(w.pid());
        let (_, reply, t) = run.iteration(&mut w, i, radius(r1, i, 0.7, Dim::Surface), photons);
        cpu += cpu_of(w.pid()) - c0;
        wall += t;
        inside += reply["seconds"].as_f64().unwrap();
        let s = &reply["stats"];
        ph += s["photon_seconds"].as_f64().unwrap();
        grid += s["grid_seconds"].as_f64().unwrap();
        eye += s["eye_seconds"].as_f64().unwrap();
    }
    drop(w);
    // A fresh worker per iteration: start-up, load, kernels, one render.
    let fresh_n = 3;
    let t = Instant::now();
    for i in 1..=fresh_n {
        let (mut w, _) = run.start();
        run.iteration(&mut w, i, radius(r1, i, 0.7, Dim::Surface), photons);
    }
    let fresh = t.elapsed().as_secs_f64() / fresh_n as f64;

    let b = BuiltinBackend::load(
        &scene(name),
        &[("spp".into(), "1".into())],
        Some((res as usize, res as usize)),
    )
    .unwrap();
    let rb = b.default_radius(photons).unwrap();
    let (mut bwall, mut bcpu, mut bph) = (0.0, 0.0, 0.0);
    for i in 1..=n {
        let p = IterationParams {
            radius: radius(rb, i, 0.7, Dim::Surface),
            radius3: radius(rb, i, 0.7, Dim::Volume),
            seed: iteration_seed(0, i),
            photons,
            kernel: Kernel::Box,
            cancelled: &|| false,
            radii: Radii::Global,
            eye: EyeSampler::Independent,
            eye_samples: None,
        };
        let (t, c) = (Instant::now(), process_cpu_seconds());
        let (_, s) = render(b.world(), &p).unwrap();
        bwall += t.elapsed().as_secs_f64();
        bcpu += process_cpu_seconds() - c;
        bph += s.photon_seconds;
    }
    let nf = n as f64;
    let m = photons as f64;
    println!(
        "{name}, {res}x{res}, 1 spp, {photons} photons per iteration ({}):",
        info["variant"].as_str().unwrap_or("?")
    );
    println!(
        "  mitsuba worker start + scene load       {startup:8.3} s; first iteration {first:.3} s (kernels)"
    );
    println!(
        "  mitsuba, long-lived worker, per iteration  {:8.3} s wall as the driver sees it, {:.3} s inside Mitsuba ({:.3}x); {:.3} s CPU",
        wall / nf,
        inside / nf,
        wall / inside,
        cpu / nf
    );
    println!(
        "    photons {:.3} s, grid {:.3} s, eye paths and gather {:.3} s (wall)",
        ph / nf,
        grid / nf,
        eye / nf
    );
    println!(
        "  mitsuba, a fresh process per iteration     {fresh:8.3} s wall ({:.2}x the long-lived worker)",
        fresh / (wall / nf)
    );
    println!(
        "  builtin, per iteration                     {:8.3} s wall, {:.3} s CPU",
        bwall / nf,
        bcpu / nf
    );
    println!(
        "  photon paths per CPU-second (whole iteration): mitsuba {:.0}, builtin {:.0} ({:.2}x)",
        m * nf / cpu,
        m * nf / bcpu,
        (m * nf / bcpu) / (m * nf / cpu)
    );
    println!(
        "  photon paths per wall-second (photon pass):   mitsuba {:.0}, builtin {:.0}",
        m * nf / ph,
        m * nf / bph
    );
}

fn reference(name: &str) -> Image {
    read_exr(
        &Path::new(env!("CARGO_MANIFEST_DIR")).join(format!("tests/data/references/{name}.exr")),
        None,
    )
    .unwrap()
}

/// Relative RMSE of display values (clamped to [0, 1]), as the tests measure it.
fn rel_rmse(a: &Image, b: &Image) -> f64 {
    let c = |v: f32| (v as f64).clamp(0.0, 1.0);
    let n = a.data.len() as f64;
    let mse = a
        .data
        .iter()
        .zip(&b.data)
        .map(|(x, y)| (c(*x) - c(*y)).powi(2))
        .sum::<f64>()
        / n;
    mse.sqrt() / (b.data.iter().map(|v| c(*v)).sum::<f64>() / n)
}

fn error_after_cpu(name: &str, budget: f64) {
    const PHOTONS: u64 = 250_000;
    let reference = reference(name);
    let run = MitsubaRun::new(name, 128);
    let (mut w, info) = run.start();
    let r1 = default_radius(&info, PHOTONS);
    let mut acc = Accumulator::new(128, 128);
    let c0 = cpu_of(w.pid());
    let mut i = 0;
    while cpu_of(w.pid()) - c0 < budget {
        i += 1;
        acc.add(
            &run.iteration(&mut w, i, radius(r1, i, 0.7, Dim::Surface), PHOTONS)
                .0,
        );
    }
    let (m_err, m_n, m_cpu) = (rel_rmse(&acc.mean(), &reference), i, cpu_of(w.pid()) - c0);
    drop(w);
    let b = BuiltinBackend::load(&scene(name), &[("res".into(), "128".into())], None).unwrap();
    let rb = b.default_radius(PHOTONS).unwrap();
    let mut acc = Accumulator::new(128, 128);
    let c0 = process_cpu_seconds();
    let mut i = 0;
    while process_cpu_seconds() - c0 < budget {
        i += 1;
        let p = IterationParams {
            radius: radius(rb, i, 0.7, Dim::Surface),
            radius3: radius(rb, i, 0.7, Dim::Volume),
            seed: iteration_seed(0, i),
            photons: PHOTONS,
            kernel: Kernel::Box,
            cancelled: &|| false,
            radii: Radii::Global,
            eye: EyeSampler::Independent,
            eye_samples: None,
        };
        acc.add(&render(b.world(), &p).unwrap().0);
    }
    let b_err = rel_rmse(&acc.mean(), &reference);
    println!(
        "{name}, 128x128, {PHOTONS} photons per iteration, {budget:.0} CPU-seconds each: rel. RMSE vs Mitsuba path: mitsuba {m_err:.4} ({m_n} iterations, {m_cpu:.1} CPU-s), builtin {b_err:.4} ({i} iterations, {:.1} CPU-s)",
        process_cpu_seconds() - c0
    );
}

fn main() {
    // Freed buffers are reused, as in the executable.
    ppm_drive::os::keep_freed_memory();
    if let Err(e) = venv::installed_versions(&venv::default_venv()) {
        println!("mitsuba benchmark skipped: {e}");
        return;
    }
    let photons = env("PPM_BENCH_PHOTONS", 1_000_000);
    let res = env("PPM_BENCH_RES", 256);
    let n = env("PPM_BENCH_ITERATIONS", 6);
    let scenes =
        std::env::var("PPM_BENCH_SCENES").unwrap_or("cornell-caustic,light-fixture".into());
    for name in scenes.split(',') {
        speed(name, photons, res, n);
    }
    let budget = env("PPM_BENCH_CPU", 20) as f64;
    for name in scenes.split(',') {
        error_after_cpu(name, budget);
    }
}
