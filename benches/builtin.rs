//! Speed of the built-in photon mapper (`cargo bench --bench builtin`):
//! photon paths traced per CPU-second, eye samples per second and time per
//! iteration for the examples (cornell-caustic, light-fixture, dof-glossy,
//! fog-caustic with its volume photons)
//! at 512x512 and 1M photons per iteration, and each `--radius-mode`'s
//! cost per iteration next to the global one's (the paper's Table II:
//! photon tracing, the radiance estimate, the eye pass; PPM_BENCH_MODES
//! picks the modes).
//! Prints figures; never fails on time.

use ppm_drive::backend::IterationSpec;
use ppm_drive::backend::builtin::{BuiltinBackend, BuiltinOptions, RadiusMode, RadiusOptions};
use ppm_drive::kernel::Kernel;
use ppm_drive::os::process_cpu_seconds;
use ppm_drive::render::bvh::Ray;
use ppm_drive::render::sampling::{Rng, uniform_sphere};
use ppm_drive::render::world::World;
use ppm_drive::render::{EyeSampler, IterationParams, Radii, render};
use ppm_drive::schedule::{Dim, radius};
use ppm_drive::seed::iteration_seed;
use std::path::Path;
use std::time::Instant;

fn main() {
    // PPM_BENCH_PHOTONS / PPM_BENCH_RES / PPM_BENCH_ITERATIONS shrink the run (e.g. under a
    // profiler); PPM_BENCH_SCENES=cornell-caustic picks the examples.
    let env = |k: &str, d: u64| {
        std::env::var(k)
            .ok()
            .and_then(|v| v.parse().ok())
            .unwrap_or(d)
    };
    let photons = env("PPM_BENCH_PHOTONS", 1_000_000);
    let res = env("PPM_BENCH_RES", 512) as usize;
    let threads = rayon::current_num_threads();
    println!(
        "built-in renderer, {res}x{res}, 1 spp, {photons} photons per iteration, {threads} threads"
    );
    let scenes = std::env::var("PPM_BENCH_SCENES")
        .unwrap_or("cornell-caustic,light-fixture,dof-glossy,fog-caustic".into());
    for name in scenes.split(',') {
        let path = Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("examples")
            .join(name)
            .join("scene.xml");
        let backend =
            BuiltinBackend::load(&path, &[("spp".into(), "1".into())], Some((res, res))).unwrap();
        let r1 = ppm_drive::backend::Backend::default_radius(&backend, photons).unwrap();
        let r3 = ppm_drive::backend::Backend::default_radius3(&backend, r1);
        let (mut wall, mut cpu, mut ph_cpu, mut ph_wall, mut eye_wall, mut eye, mut deposits) =
            (0.0, 0.0, 0.0, 0.0, 0.0, 0u64, 0u64);
        let n = env("PPM_BENCH_ITERATIONS", 4);
        for i in 1..=n {
            let p = IterationParams {
                radius: radius(r1, i, 0.7, Dim::Surface),
                radius3: radius(r3, i, 0.7, Dim::Volume),
                seed: iteration_seed(0, i),
                photons,
                kernel: Kernel::Box,
                cancelled: &|| false,
                radii: Radii::Global,
                eye: EyeSampler::Independent,
                eye_samples: None,
            };
            let (t, c) = (Instant::now(), process_cpu_seconds());
            let (_, s) = render(backend.world(), &p).unwrap();
            wall += t.elapsed().as_secs_f64();
            cpu += process_cpu_seconds() - c;
            ph_cpu += s.photon_cpu_seconds;
            ph_wall += s.photon_seconds;
            eye_wall += s.eye_seconds;
            eye += s.eye_samples;
            deposits += s.photon_deposits;
        }
        let nf = n as f64;
        println!("{name} (r1 = {r1:.4}):");
        println!(
            "  time per iteration           {:8.3} s wall, {:.3} s CPU",
            wall / nf,
            cpu / nf
        );
        println!(
            "  photon paths per CPU-second  {:8.0}   ({:.0} per wall-second; incl. splatting, {:.1} deposits/photon)",
            nf * photons as f64 / ph_cpu,
            nf * photons as f64 / ph_wall,
            deposits as f64 / (nf * photons as f64)
        );
        println!(
            "  eye samples per second       {:8.0}   (wall)",
            eye as f64 / eye_wall
        );
        println!(
            "  rays per second, one thread  {:8.0}   (nearest hit, random rays inside the scene)",
            ray_rate(backend.world())
        );
        let modes = std::env::var("PPM_BENCH_MODES").unwrap_or("global,knn,footprint".into());
        table_ii(backend, &modes, (r1, r3), photons, n);
    }
}

/// Seconds per iteration of each radius mode in `modes` (comma-separated
/// `--radius-mode` names) on one scene, over `n` iterations: the eye pass,
/// the photon pass (tracing, and with local radii keeping the photons) and
/// the radiance estimate (the global mode's splat runs inside its photon
/// tracing; the local modes' k-d trees and gather come after it), wall
/// time, and the CPU time of the whole iteration.
fn table_ii(backend: BuiltinBackend, modes: &str, (r1, r3): (f64, f64), photons: u64, n: u64) {
    println!("  radius mode   eye s   photons s   of which estimate s   total s   CPU s");
    let mut backend = Some(backend);
    for mode in modes.split(',') {
        let mode = <RadiusMode as clap::ValueEnum>::from_str(mode, true).unwrap();
        let options = BuiltinOptions {
            radii: RadiusOptions {
                mode,
                ..RadiusOptions::default()
            },
            ..BuiltinOptions::default()
        };
        let b = backend.take().unwrap().with_options(&options).unwrap();
        let (mut eye, mut ph, mut est, mut wall, mut cpu) = (0.0, 0.0, 0.0, 0.0, 0.0);
        for i in 1..=n {
            let spec = IterationSpec {
                index: i,
                radius: radius(r1, i, 0.7, Dim::Surface),
                radius3: radius(r3, i, 0.7, Dim::Volume),
                reference_radius: r1,
                reference_radius3: r3,
                seed: iteration_seed(0, i),
                master_seed: 0,
                photons,
                eye_samples: None,
                kernel: Kernel::Box,
                scene: Default::default(),
                defines: Vec::new(),
                size: None,
                expect_size: None,
                work_dir: Default::default(),
                threads: rayon::current_num_threads(),
            };
            let p = b.iteration_params(&spec, &|| false);
            let (t, c) = (Instant::now(), process_cpu_seconds());
            let (_, s) = render(b.world(), &p).unwrap();
            wall += t.elapsed().as_secs_f64();
            cpu += process_cpu_seconds() - c;
            (eye, ph, est) = (
                eye + s.eye_seconds,
                ph + s.photon_seconds,
                est + s.gather_seconds,
            );
        }
        let nf = n as f64;
        println!(
            "  {:<12} {:6.3}   {:9.3}   {:19.3}   {:7.3}   {:5.3}",
            format!("{mode:?}").to_lowercase(),
            eye / nf,
            ph / nf,
            est / nf,
            wall / nf,
            cpu / nf
        );
        backend = Some(b);
    }
}

/// Nearest-hit queries per second on one thread: rays from random points in
/// the scene's bounding sphere in uniformly random directions (what photon
/// paths look like to the BVH).
fn ray_rate(world: &World) -> f64 {
    let (centre, radius) = world.bounds;
    let mut rng = Rng::new(7, 0, 0);
    let rays: Vec<Ray> = (0..1 << 20)
        .map(|_| Ray {
            o: centre + uniform_sphere(rng.f32x2()) * (radius * rng.f32().cbrt()),
            d: uniform_sphere(rng.f32x2()),
        })
        .collect();
    let t = Instant::now();
    let hits = rays
        .iter()
        .filter(|r| world.bvh.intersect(r, f32::INFINITY).is_some())
        .count();
    std::hint::black_box(hits);
    rays.len() as f64 / t.elapsed().as_secs_f64()
}
