//! Local reference radii (`--radius-mode knn|footprint`, paper Sec. 4.3):
//! the k-nearest-neighbour estimate against a closed form, the image's
//! independence of the thread count, iteration order, jobs and `--range`
//! splits, and the command line's refusals (exit 2). Their convergence to
//! Mitsuba's images on both examples is in `builtin_mitsuba.rs`, their
//! volume form in `builtin_volume.rs`.

mod common;

use common::{camera, check, diffuse, image_mean, iterations_local, sphere_shape, stat};
use ppm_drive::kernel::Kernel;
use ppm_drive::math::{Transform, Vec3};
use ppm_drive::render::world::World;
use ppm_drive::render::{EyeSampler, IterationParams, LocalRadii, Radii, Reference, render};
use ppm_drive::scene::*;
use std::path::Path;
use std::process::{Command, Output};

/// Inside a diffuse sphere (albedo 0.5, radius 1) around a point light of
/// intensity π, L = 1 everywhere and the photons are spread uniformly.
fn point_lit_sphere(size: usize) -> Scene {
    Scene {
        camera: camera(
            Transform::look_at([0.0; 3], [0.0, 0.0, 1.0], [0.0, 1.0, 0.0]).unwrap(),
            90.0,
            size,
        ),
        shapes: vec![sphere_shape(1.0, diffuse(0.5, false), None)],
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

fn local(reference: Reference, shrink: f64) -> Radii {
    Radii::Local(LocalRadii {
        reference,
        min: 1e-4,
        max: 0.5,
        shrink,
        shrink3: shrink,
    })
}

/// With the radius at the 4th nearest photon, the box kernel counts the 3
/// photons strictly inside it, and `3 / (π d_4²)` is an unbiased density
/// estimate (`π d_4² λ` is Gamma(4)-distributed): L = 1 at iteration 1
/// (factor 1), and at a shrunk radius (factor 0.6, about one photon in the
/// disc). Counting the 4th photon as well would read 4/3. The footprint
/// gives L = 1 too.
#[test]
fn the_knn_estimate_is_unbiased_in_uniform_light() {
    let scene = point_lit_sphere(32);
    for (reference, shrink) in [
        (Reference::Knn { k: 4 }, 1.0),
        (Reference::Knn { k: 4 }, 0.6),
        (Reference::Footprint { pixels: 2.0 }, 0.7),
    ] {
        let imgs = iterations_local(&scene, 32, (0.05, 0.05), 100_000, Kernel::Box, |_| {
            local(reference, shrink)
        });
        for c in 0..3 {
            check(
                &format!("{reference:?} factor {shrink} ch{c}"),
                stat(&imgs, |i| image_mean(i, c)),
                1.0,
                0.01,
            );
        }
    }
}

/// The same iteration renders to the same bits on one thread and on three
/// (the kept photons in batch order, the k-d tree built the same, sums in
/// the tree's order), and differently for another seed or mode.
#[test]
fn local_radii_depend_on_the_seed_only_not_the_thread_count() {
    let mut world = World::new(&point_lit_sphere(24)).unwrap();
    world.boundary_rays = 8;
    let on = |threads: usize, radii: Radii, seed: u64| {
        let p = IterationParams {
            radius: 0.05,
            radius3: 0.05,
            seed,
            photons: 30_000,
            kernel: Kernel::Epanechnikov,
            cancelled: &|| false,
            radii,
            eye: EyeSampler::Independent,
        };
        rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap()
            .install(|| render(&world, &p).unwrap().0)
    };
    let knn = local(Reference::Knn { k: 20 }, 0.8);
    let footprint = local(Reference::Footprint { pixels: 3.0 }, 0.8);
    for radii in [knn, footprint] {
        let one = on(1, radii, 5);
        assert_eq!(one, on(3, radii, 5), "{radii:?}");
        assert_ne!(one, on(1, radii, 6), "{radii:?}");
        assert_ne!(one, on(1, Radii::Global, 5), "{radii:?}");
    }
    assert_ne!(on(1, knn, 5), on(1, footprint, 5));
}

const BIN: &str = env!("CARGO_BIN_EXE_ppm-drive");

fn run(dir: &Path, args: &[&str]) -> Output {
    Command::new(BIN)
        .current_dir(dir)
        .args(args)
        .output()
        .unwrap()
}

fn example(name: &str) -> String {
    format!("{}/examples/{name}/scene.xml", env!("CARGO_MANIFEST_DIR"))
}

/// `demo memoryless` in both local modes: the iterations in order, one at
/// a time shuffled (each its own `--range` run), with 4 jobs and as two
/// merged `--range` halves all agree to the last bit; the mode is part of
/// the run's identity.
#[test]
fn local_radii_give_the_same_image_in_any_order_split_or_job_count() {
    let d = tempfile::tempdir().unwrap();
    let scene = example("cornell-caustic");
    for mode in ["knn", "footprint"] {
        let out = format!("demo-{mode}");
        let o = run(
            d.path(),
            &[
                "demo",
                "memoryless",
                &scene,
                "-D",
                "res=16",
                "--photons",
                "3000",
                "-n",
                "6",
                "--radius-mode",
                mode,
                "--out",
                &out,
            ],
        );
        assert!(
            o.status.success(),
            "{mode}: {}",
            String::from_utf8_lossy(&o.stderr)
        );
        let md = std::fs::read_to_string(d.path().join(&out).join("memoryless.md")).unwrap();
        common::assert_memoryless_ways_identical(&md, mode);
        let report = format!("{mode}.json");
        let o = run(
            d.path(),
            &[
                "render",
                &scene,
                "-D",
                "res=16",
                "-n",
                "1",
                "--photons",
                "2000",
                "-q",
                "--radius-mode",
                mode,
                "-o",
                &format!("{mode}.exr"),
                "--report",
                &report,
            ],
        );
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        let report: serde_json::Value =
            serde_json::from_slice(&std::fs::read(d.path().join(&report)).unwrap()).unwrap();
        let config = report["parameters"]["backend_config"].to_string();
        assert!(config.contains(&format!("radius-mode {mode}")), "{config}");
    }
}

/// Impossible parameters, flags without the mode that uses them, and a
/// local mode with a black-box backend: a message naming the problem,
/// exit 2, no image.
#[test]
fn bad_radius_options_are_refused_with_exit_2() {
    let d = tempfile::tempdir().unwrap();
    let scene = example("cornell-caustic");
    let pov = format!(
        "{}/tests/fixtures/povray/caustic.pov",
        env!("CARGO_MANIFEST_DIR")
    );
    let cases: Vec<(Vec<&str>, &str)> = vec![
        (vec!["--radius-mode", "knn", "--knn-k", "0"], "--knn-k 0"),
        (
            vec![
                "--radius-mode",
                "knn",
                "--radius-min",
                "0.5",
                "--radius-max",
                "0.1",
            ],
            "is above --radius-max",
        ),
        (
            vec!["--radius-mode", "footprint", "--radius-min", "-1"],
            "--radius-min -1: give a positive radius",
        ),
        (
            vec!["--radius-mode", "footprint", "--footprint-pixels", "0"],
            "--footprint-pixels 0",
        ),
        (
            vec!["--knn-k", "5"],
            "--knn-k is only used with --radius-mode knn",
        ),
        (
            vec!["--radius-mode", "knn", "--footprint-pixels", "3"],
            "--footprint-pixels is only used with --radius-mode footprint",
        ),
        (
            vec!["--radius-max", "1"],
            "--radius-max is only used with --radius-mode knn or footprint",
        ),
        (
            vec!["--radius-mode", "knn", "--backend", "mitsuba"],
            "--radius-mode knn needs --backend builtin",
        ),
        (
            vec![
                "--radius-mode",
                "footprint",
                "--backend",
                "command",
                "--command",
                "true {output}",
            ],
            "--radius-mode footprint needs --backend builtin",
        ),
        (vec!["--radius-mode", "nearest"], "invalid value 'nearest'"),
    ];
    for (extra, want) in cases {
        let mut args = vec!["render", &scene, "-n", "1", "-o", "x.exr"];
        args.extend(&extra);
        let o = run(d.path(), &args);
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(2), "{extra:?}: {err}");
        assert!(err.contains(want), "{extra:?}: {err}");
    }
    let o = run(
        d.path(),
        &[
            "render",
            &pov,
            "--radius-mode",
            "knn",
            "-n",
            "1",
            "-o",
            "x.exr",
        ],
    );
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert!(err.contains("needs --backend builtin"), "{err}");
    assert!(err.contains("--backend povray"), "{err}");
    assert!(!d.path().join("x.exr").exists());
}

/// `bench --radius-modes global,knn` measures both modes, each with the
/// flags it takes (`--knn-k` goes to knn only, where the global mode would
/// refuse it).
#[test]
fn bench_compares_radius_modes() {
    let d = tempfile::tempdir().unwrap();
    let reference = format!(
        "{}/tests/data/references/cornell-caustic.exr",
        env!("CARGO_MANIFEST_DIR")
    );
    let o = run(
        d.path(),
        &[
            "bench",
            &example("cornell-caustic"),
            "--reference",
            &reference,
            "--radius-modes",
            "global,knn",
            "--knn-k",
            "20",
            "-n",
            "2",
            "--photons",
            "3000",
            "--out",
            "b",
        ],
    );
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let summary = std::fs::read_to_string(d.path().join("b/summary.md")).unwrap();
    for mode in ["radius=global", "radius=knn"] {
        assert!(
            summary.contains(&format!("| builtin {mode} a=0.7 m=3000 | 2 |")),
            "{summary}"
        );
    }
}
