//! The built-in renderer against Mitsuba 3: the examples (and the fixtures
//! cornell-thinlens, with a thin lens, cornell-rough, with a rough
//! conductor floor, and cornell-textured, with textures) rendered by
//! Mitsuba's `path` integrator at 65536 spp (`ppm-drive reference`;
//! settings in tests/data/references/README.md) and by ppm-drive for a fixed
//! number of iterations with the shrinking radius of Eq. 15. Checks the
//! relative RMSE and the mean brightness.

mod common;

use common::{compare, reference};
use ppm_drive::accum::Accumulator;
use ppm_drive::backend::builtin::BuiltinBackend;
use ppm_drive::image::Image;
use ppm_drive::kernel::Kernel;
use ppm_drive::render::{IterationParams, render};
use ppm_drive::schedule::{Dim, radius};
use ppm_drive::seed::iteration_seed;
use std::path::Path;

/// The scene file of a test scene: an example's, or a fixture.
fn scene_path(scene: &str) -> std::path::PathBuf {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let example = root.join("examples").join(scene).join("scene.xml");
    if example.exists() {
        example
    } else {
        root.join("tests/fixtures/mitsuba")
            .join(format!("{scene}.xml"))
    }
}

/// ppm-drive's average of `n` iterations of `scene` at the reference's size.
fn ppm(scene: &str, n: u64, photons: u64, alpha: f64, seed: u64) -> Image {
    ppm_file(
        &scene_path(scene),
        reference(scene).width,
        n,
        photons,
        alpha,
        seed,
    )
}

/// The same for a scene file at `res` x `res`.
fn ppm_file(path: &Path, res: usize, n: u64, photons: u64, alpha: f64, seed: u64) -> Image {
    let backend = BuiltinBackend::load(path, &[("res".into(), res.to_string())], None).unwrap();
    let r1 = ppm_drive::backend::Backend::default_radius(&backend, photons).unwrap();
    let mut acc = Accumulator::new(res, res);
    for i in 1..=n {
        let p = IterationParams {
            radius: radius(r1, i, alpha, Dim::Surface),
            seed: iteration_seed(seed, i),
            photons,
            kernel: Kernel::Box,
            cancelled: &|| false,
        };
        acc.add(&render(backend.world(), &p).unwrap().0);
    }
    acc.mean()
}

/// Checks a scene: the error against Mitsuba must be explained by the
/// noise of the two renders (measured, not assumed) plus a small bias
/// allowance, must fall with the iteration count, and the mean brightness
/// must agree within 1 %.
fn agrees_with_mitsuba(scene: &str, max_bias: f64) {
    let reference = reference(scene);
    let early = ppm(scene, 4, 250_000, 0.7, 1);
    let a = ppm(scene, 32, 250_000, 0.7, 1);
    let b = ppm(scene, 32, 250_000, 0.7, 2);
    // Noise of one 32-iteration ppm-drive image, from two independent seeds.
    let noise = compare(&a, &b).rel_rmse / std::f64::consts::SQRT_2;
    let (e4, e32) = (compare(&early, &reference), compare(&a, &reference));
    let explained = (noise * noise + max_bias * max_bias).sqrt();
    eprintln!(
        "{scene}: rel. RMSE vs Mitsuba {:.4} (4 it.) -> {:.4} (32 it.); ppm-drive noise {noise:.4}; bound {:.4}; brightness ratio {:.4}",
        e4.rel_rmse,
        e32.rel_rmse,
        1.25 * explained,
        e32.brightness_ratio
    );
    assert!(
        (e32.brightness_ratio - 1.0).abs() < 0.01,
        "mean brightness off by {:.2} %",
        100.0 * (e32.brightness_ratio - 1.0)
    );
    assert!(
        e32.rel_rmse < 0.8 * e4.rel_rmse,
        "error must fall with iterations"
    );
    assert!(
        e32.rel_rmse < 1.25 * explained,
        "error {:.4} not explained by noise {noise:.4} and bias {max_bias}",
        e32.rel_rmse
    );
}

#[test]
fn cornell_caustic_agrees_with_mitsuba() {
    agrees_with_mitsuba("cornell-caustic", 0.05);
}

#[test]
fn light_fixture_agrees_with_mitsuba() {
    agrees_with_mitsuba("light-fixture", 0.05);
}

/// Mitsuba's `thinlens` sensor: a new lens sample every iteration (the
/// stochastic PPM of Sec. 4.3) converges to Mitsuba's depth of field. The
/// same scene through a pinhole must be far off (measured: relative RMSE
/// 0.380 against 0.192 with the lens; the test is deterministic), so the
/// check sees the lens.
#[test]
fn a_thin_lens_agrees_with_mitsuba() {
    agrees_with_mitsuba("cornell-thinlens", 0.05);
    let d = tempfile::tempdir().unwrap();
    let text = std::fs::read_to_string(scene_path("cornell-thinlens")).unwrap();
    let pinhole: String = text
        .replace(
            r#"<sensor type="thinlens">"#,
            r#"<sensor type="perspective">"#,
        )
        .lines()
        .filter(|l| !l.contains("aperture_radius"))
        .collect::<Vec<_>>()
        .join("\n");
    std::fs::write(d.path().join("pinhole.xml"), pinhole).unwrap();
    let reference = reference("cornell-thinlens");
    let lens = compare(&ppm("cornell-thinlens", 32, 250_000, 0.7, 1), &reference).rel_rmse;
    let pin = compare(
        &ppm_file(&d.path().join("pinhole.xml"), 64, 32, 250_000, 0.7, 1),
        &reference,
    )
    .rel_rmse;
    eprintln!("cornell-thinlens: rel. RMSE with the lens {lens:.4}, through a pinhole {pin:.4}");
    assert!(
        pin > 1.5 * lens,
        "a pinhole ({pin}) must be far worse than the lens ({lens})"
    );
}

/// Mitsuba's `roughconductor` (GGX, alpha 0.3, aluminium) as the sphere
/// at the back left of the Cornell box: eye paths and photons continue
/// through it by sampling the BSDF, a new direction every iteration (no
/// glossy visible points yet, so the sphere's highlight is noisy). A
/// diffuse sphere (reflectance 0.9) in its place must fail the 1 %
/// brightness check that the rough one passes (measured: ratio 1.0153
/// against 0.9997; deterministic). This check is weak: per-pixel measures
/// cannot tell the two apart at 32 iterations, the sphere's highlight
/// being too noisy (its 9x10-pixel block mean is 31 % off at 32
/// iterations, 2 % at 256).
#[test]
fn a_rough_conductor_agrees_with_mitsuba() {
    agrees_with_mitsuba("cornell-rough", 0.05);
    let d = tempfile::tempdir().unwrap();
    let text = std::fs::read_to_string(scene_path("cornell-rough")).unwrap();
    let diffuse = text.replace(
        r#"<ref id="rough-aluminium"/>"#,
        r#"<bsdf type="diffuse"><rgb name="reflectance" value="0.9"/></bsdf>"#,
    );
    assert_ne!(diffuse, text);
    std::fs::write(d.path().join("diffuse.xml"), diffuse).unwrap();
    let reference = reference("cornell-rough");
    let lambert = compare(
        &ppm_file(&d.path().join("diffuse.xml"), 64, 32, 250_000, 0.7, 1),
        &reference,
    );
    eprintln!(
        "cornell-rough with a diffuse sphere: rel. RMSE {:.4}, brightness ratio {:.4}",
        lambert.rel_rmse, lambert.brightness_ratio
    );
    assert!(
        (lambert.brightness_ratio - 1.0).abs() > 0.01,
        "a diffuse sphere must be told apart (brightness ratio {})",
        lambert.brightness_ratio
    );
}

/// Mitsuba's `bitmap` and `checkerboard` textures (cornell-textured: a
/// checkerboard back wall and glass transmittance, a 16x16 sRGB PNG on the
/// left wall, repeated by `to_uv`). The same scene with the picture
/// upside down (v flipped) and the checkerboard shifted by one square must
/// be told apart: its error is well beyond the textured scene's.
#[test]
fn textures_agree_with_mitsuba() {
    agrees_with_mitsuba("cornell-textured", 0.05);
    let d = tempfile::tempdir().unwrap();
    let text = std::fs::read_to_string(scene_path("cornell-textured")).unwrap();
    let wrong = text
        .replace(r#"<scale x="2" y="2"/>"#, r#"<scale x="2" y="-2"/>"#)
        .replace(
            r#"<scale x="4" y="4"/>"#,
            r#"<scale x="4" y="4"/><translate x="0.5"/>"#,
        );
    assert_ne!(wrong, text);
    std::fs::write(d.path().join("wrong.xml"), wrong).unwrap();
    std::fs::copy(
        scene_path("cornell-textured").with_extension("png"),
        d.path().join("cornell-textured.png"),
    )
    .unwrap();
    let reference = reference("cornell-textured");
    let right = compare(&ppm("cornell-textured", 32, 250_000, 0.7, 1), &reference);
    let flipped = compare(
        &ppm_file(&d.path().join("wrong.xml"), 64, 32, 250_000, 0.7, 1),
        &reference,
    );
    eprintln!(
        "cornell-textured: rel. RMSE {:.4}; flipped and shifted textures {:.4}",
        right.rel_rmse, flipped.rel_rmse
    );
    assert!(
        flipped.rel_rmse > 1.5 * right.rel_rmse,
        "wrong textures must be told apart ({} vs {})",
        flipped.rel_rmse,
        right.rel_rmse
    );
}

/// With a fixed radius the expected error is the kernel bias, which the
/// paper's analysis (Eq. 5) says vanishes as the radius shrinks: the mean
/// brightness (without the light's own pixels) must approach Mitsuba's.
#[test]
fn fixed_radius_bias_vanishes_as_the_radius_shrinks() {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("examples/cornell-caustic/scene.xml");
    let backend = BuiltinBackend::load(&path, &[("res".into(), "128".into())], None).unwrap();
    let r = reference("cornell-caustic");
    let mut ratios = vec![];
    for r1 in [0.06, 0.02, 0.007] {
        let mut acc = Accumulator::new(128, 128);
        for i in 1..=8u64 {
            let p = IterationParams {
                radius: r1,
                seed: iteration_seed(3, i),
                photons: 1_000_000,
                kernel: Kernel::Box,
                cancelled: &|| false,
            };
            acc.add(&render(backend.world(), &p).unwrap().0);
        }
        let g = acc.mean();
        let (mut sg, mut sr) = (0.0, 0.0);
        for (a, b) in g.data.iter().zip(&r.data) {
            if *b < 2.0 {
                sg += *a as f64;
                sr += *b as f64;
            }
        }
        ratios.push(sg / sr);
        eprintln!(
            "fixed r = {r1}: brightness ratio without emitter pixels {:.4}",
            sg / sr
        );
    }
    assert!(
        (1.0 - ratios[0]).abs() > (1.0 - ratios[2]).abs(),
        "bias must shrink with the radius: {ratios:?}"
    );
    assert!(
        (1.0 - ratios[2]).abs() < 0.005,
        "bias at the smallest radius: {ratios:?}"
    );
}
