//! Speed of the built-in photon mapper (`cargo bench --bench builtin`):
//! photon paths traced per CPU-second, eye samples per second and time per
//! iteration for the examples (cornell-caustic, light-fixture, dof-glossy,
//! fog-caustic with its volume photons)
//! at 512x512 and 1M photons per iteration, and each `--radius-mode`'s
//! cost per iteration next to the global one's (the paper's Table II:
//! photon tracing, the radiance estimate, the eye pass; PPM_BENCH_MODES
//! picks the modes; the throughput figures are the global mode's, so it
//! must be among them for those). Each mode renders once, through the
//! backend's own parameters (`BuiltinBackend::iteration_params`).
//! Prints figures; never fails on time.

use ppm_drive::backend::IterationSpec;
use ppm_drive::backend::builtin::{BuiltinBackend, BuiltinOptions, RadiusMode, RadiusOptions};
use ppm_drive::kernel::Kernel;
use ppm_drive::os::process_cpu_seconds;
use ppm_drive::render::render;
use ppm_drive::render::world::World;
use ppm_drive::schedule::{Dim, radius};
use ppm_drive::seed::iteration_seed;
use std::path::Path;
use std::time::Instant;

mod common;

fn main() {
    // Freed buffers are reused, as in the executable.
    ppm_drive::os::keep_freed_memory();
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
    let n = env("PPM_BENCH_ITERATIONS", 4);
    let threads = rayon::current_num_threads();
    println!(
        "built-in renderer, {res}x{res}, 1 spp, {photons} photons per iteration, {threads} threads"
    );
    let scenes = std::env::var("PPM_BENCH_SCENES")
        .unwrap_or("cornell-caustic,light-fixture,dof-glossy,fog-caustic".into());
    let modes = std::env::var("PPM_BENCH_MODES").unwrap_or("global,knn,footprint".into());
    for name in scenes.split(',') {
        let path = Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("examples")
            .join(name)
            .join("scene.xml");
        let mut backend =
            BuiltinBackend::load(&path, &[("spp".into(), "1".into())], Some((res, res))).unwrap();
        let r1 = ppm_drive::backend::Backend::default_radius(&backend, photons).unwrap();
        let r3 = ppm_drive::backend::Backend::default_radius3(&backend, r1);
        println!("{name} (r1 = {r1:.4}):");
        let mut rows = Vec::new();
        for mode in modes.split(',') {
            let mode = <RadiusMode as clap::ValueEnum>::from_str(mode, true).unwrap();
            let options = BuiltinOptions {
                radii: RadiusOptions {
                    mode,
                    ..RadiusOptions::default()
                },
                ..BuiltinOptions::default()
            };
            backend = backend.with_options(&options).unwrap();
            let t = Totals::measure(&backend, (r1, r3), photons, n);
            if mode == RadiusMode::Global {
                t.print_throughput(photons, n);
                // PPM_BENCH_RAY_RATE=0 leaves out the ray-rate probe (under a profiler).
                if env("PPM_BENCH_RAY_RATE", 1) != 0 {
                    println!(
                        "  rays per second, one thread  {:8.0}   (nearest hit, random rays inside the scene)",
                        ray_rate(backend.world())
                    );
                }
            }
            rows.push((mode, t));
        }
        // The paper's Table II: seconds per iteration of each radius mode.
        println!("  radius mode   eye s   photons s   of which estimate s   total s   CPU s");
        let nf = n as f64;
        for (mode, t) in rows {
            println!(
                "  {:<12} {:6.3}   {:9.3}   {:19.3}   {:7.3}   {:5.3}",
                format!("{mode:?}").to_lowercase(),
                t.eye_wall / nf,
                t.photon_wall / nf,
                t.estimate_wall / nf,
                t.wall / nf,
                t.cpu / nf
            );
        }
    }
}

/// What `n` iterations of one configuration took and did: wall and CPU
/// seconds of the whole iteration and of its phases (the global mode's
/// splat runs inside its photon tracing; the local modes' k-d trees and
/// gather, the estimate, come after it), eye samples and deposits.
#[derive(Default)]
struct Totals {
    wall: f64,
    cpu: f64,
    eye_wall: f64,
    photon_wall: f64,
    photon_cpu: f64,
    estimate_wall: f64,
    eye_samples: u64,
    deposits: u64,
}

impl Totals {
    /// Renders iterations 1..=n of the schedule from `(r1, r3)` with
    /// `backend`'s options, as `Backend::render` would.
    fn measure(backend: &BuiltinBackend, (r1, r3): (f64, f64), photons: u64, n: u64) -> Totals {
        let mut t = Totals::default();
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
            let p = backend.iteration_params(&spec, &|| false);
            let (start, cpu) = (Instant::now(), process_cpu_seconds());
            let (_, s) = render(backend.world(), &p).unwrap();
            t.wall += start.elapsed().as_secs_f64();
            t.cpu += process_cpu_seconds() - cpu;
            t.eye_wall += s.eye_seconds;
            t.photon_wall += s.photon_seconds;
            t.photon_cpu += s.photon_cpu_seconds;
            t.estimate_wall += s.gather_seconds;
            t.eye_samples += s.eye_samples;
            t.deposits += s.photon_deposits;
        }
        t
    }

    /// The throughput lines (time per iteration, photon paths per
    /// CPU-second, eye samples per second).
    fn print_throughput(&self, photons: u64, n: u64) {
        let (nf, paths) = (n as f64, (n * photons) as f64);
        println!(
            "  time per iteration           {:8.3} s wall, {:.3} s CPU",
            self.wall / nf,
            self.cpu / nf
        );
        println!(
            "  photon paths per CPU-second  {:8.0}   ({:.0} per wall-second; incl. splatting, {:.1} deposits/photon)",
            paths / self.photon_cpu,
            paths / self.photon_wall,
            self.deposits as f64 / paths
        );
        println!(
            "  eye samples per second       {:8.0}   (wall)",
            self.eye_samples as f64 / self.eye_wall
        );
    }
}

/// Nearest-hit queries per second on one thread ([`common::probe_rays`]).
fn ray_rate(world: &World) -> f64 {
    let rays = common::probe_rays(world);
    let t = Instant::now();
    let hits = rays
        .iter()
        .filter(|r| world.bvh.intersect(r, f32::INFINITY).is_some())
        .count();
    std::hint::black_box(hits);
    rays.len() as f64 / t.elapsed().as_secs_f64()
}
