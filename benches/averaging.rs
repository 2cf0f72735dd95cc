//! Averaging throughput and driver overhead (`cargo bench`). Prints figures;
//! never fails on time. Quote ratios from one run: the machines are shared.
//!
//! 1. Raw EXR decode of 1920x1080 RGB f32 files vs decode + NaN/size check +
//!    f64 Welford accumulation (what the driver does per iteration).
//! 2. The driver's overhead per iteration against the backend's own time,
//!    with the `command` backend running `cp` of a ready EXR (a backend that
//!    costs only a process start and a file copy).

use ppm_drive::accum::Accumulator;
use ppm_drive::backend::{BackendChoice, command::CommandBackend};
use ppm_drive::image::{Image, read_exr, write_exr};
use ppm_drive::run::budget::{Stop, SystemClock};
use ppm_drive::run::config::RenderConfig;
use ppm_drive::run::{self, RunEnv, check_image};
use ppm_drive::seed::splitmix64;
use std::sync::atomic::AtomicBool;
use std::time::Instant;

const W: usize = 1920;
const H: usize = 1080;
const FILES: usize = 8;

fn noise(seed: u64) -> Image {
    let mut img = Image::new(W, H);
    let mut s = seed;
    for v in img.data.iter_mut() {
        s = splitmix64(s);
        *v = (s >> 40) as f32 / (1u64 << 24) as f32;
    }
    img
}

fn main() {
    let dir = tempfile::tempdir().unwrap();
    let paths: Vec<_> = (0..FILES)
        .map(|k| {
            let p = dir.path().join(format!("f{k}.exr"));
            write_exr(&p, &noise(k as u64)).unwrap();
            p
        })
        .collect();
    let mp = (W * H) as f64 / 1e6;
    let rounds = 3;

    // Warm the page cache.
    paths.iter().for_each(|p| drop(read_exr(p, None).unwrap()));
    let t = Instant::now();
    for _ in 0..rounds {
        for p in &paths {
            std::hint::black_box(read_exr(p, None).unwrap());
        }
    }
    let decode = (rounds * FILES) as f64 * mp / t.elapsed().as_secs_f64();

    let mut acc = Accumulator::new(W, H);
    let t = Instant::now();
    for _ in 0..rounds {
        for p in &paths {
            let img = read_exr(p, None).unwrap();
            check_image(&img, Some((W, H))).unwrap();
            acc.add(&img);
        }
    }
    let full = (rounds * FILES) as f64 * mp / t.elapsed().as_secs_f64();

    let images: Vec<Image> = (0..4).map(|k| noise(100 + k)).collect();
    let t = Instant::now();
    let mut acc2 = Accumulator::new(W, H);
    for _ in 0..6 {
        for img in &images {
            check_image(img, Some((W, H))).unwrap();
            acc2.add(img);
        }
    }
    let accumulate_only = 24.0 * mp / t.elapsed().as_secs_f64();
    let t = Instant::now();
    for _ in 0..6 {
        for img in &images {
            std::hint::black_box(check_image(img, Some((W, H))).unwrap());
        }
    }
    let check_only = 24.0 * mp / t.elapsed().as_secs_f64();

    println!(
        "averaging 1920x1080 RGB f32 EXR (ZIP), {} files x {rounds} rounds:",
        FILES
    );
    println!("  raw EXR decode                      {decode:8.1} Mpixel/s");
    println!(
        "  decode + check + f64 accumulate     {full:8.1} Mpixel/s  ({:.0}% of decode speed)",
        100.0 * full / decode
    );
    println!("  check + accumulate alone            {accumulate_only:8.1} Mpixel/s");
    println!("  NaN/size check alone                {check_only:8.1} Mpixel/s");

    // Driver overhead with the command backend copying a ready EXR.
    let scene = dir.path().join("scene.txt");
    std::fs::write(&scene, "x").unwrap();
    let src = &paths[0];
    let template = format!("cp {} {{output}}", src.display());
    let n = 12;
    let mut cfg = RenderConfig::new(
        scene,
        BackendChoice::Command {
            template: template.clone(),
        },
    );
    cfg.radius = Some(0.1);
    cfg.photons = Some(1);
    cfg.size = Some((W, H));
    cfg.jobs = Some(1);
    cfg.stop = Stop::Iterations(n);
    cfg.outputs.image = Some(dir.path().join("out.exr"));
    cfg.quiet = true;
    let backend = CommandBackend::new(&template).unwrap();
    let clock = SystemClock::start();
    let t = Instant::now();
    let out = run::render(
        &cfg,
        &backend,
        &RunEnv {
            clock: &clock,
            interrupt: &AtomicBool::new(false),
            observe: None,
        },
    )
    .unwrap();
    let wall = t.elapsed().as_secs_f64();
    let tot = &out.totals;
    println!("driver overhead, command backend `cp` of a 1920x1080 EXR, {n} iterations, 1 job:");
    println!(
        "  backend (spawn + cp + EXR decode) {:8.2} ms/iteration",
        1e3 * tot.backend_seconds / n as f64
    );
    println!(
        "  driver (check + accumulate + bookkeeping, main thread) {:8.2} ms/iteration",
        1e3 * tot.driver_seconds_per_iteration
    );
    println!(
        "  whole run incl. final EXR write  {:8.2} ms/iteration",
        1e3 * wall / n as f64
    );
}
