//! What the tests against Mitsuba 3 references share: the test scenes
//! (examples and fixtures) and their variants, ppm-drive's average of N
//! iterations of the built-in backend, the comparison with the stored
//! reference (relative RMSE and mean brightness, optionally masked), and
//! the error over a disc of the image. Its imports are re-exported for the
//! test files (`use against_mitsuba::*`).
#![allow(dead_code, unused_imports)]

pub use super::common::{compare, reference};
pub use ppm_drive::accum::Accumulator;
pub use ppm_drive::backend::builtin::{
    BuiltinBackend, BuiltinOptions, RadiusMode, RadiusOptions, Sampler,
};
pub use ppm_drive::backend::{Backend, Control, IterationSpec};
pub use ppm_drive::image::Image;
pub use ppm_drive::kernel::Kernel;
pub use ppm_drive::render::{EyeSampler, IterationParams, Radii, render};
pub use ppm_drive::schedule::{Dim, radius};
pub use ppm_drive::seed::iteration_seed;
pub use std::path::Path;

/// The scene file of a test scene: an example's, or a fixture (a
/// directory `tests/fixtures/<scene>/scene.xml` or a file
/// `tests/fixtures/mitsuba/<scene>.xml`).
pub fn scene_path(scene: &str) -> std::path::PathBuf {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let example = root.join("examples").join(scene).join("scene.xml");
    let fixture = root.join("tests/fixtures").join(scene).join("scene.xml");
    if example.exists() {
        example
    } else if fixture.exists() {
        fixture
    } else {
        root.join("tests/fixtures/mitsuba")
            .join(format!("{scene}.xml"))
    }
}

/// A variant of test scene `scene` in a fresh directory: its text changed
/// by `edit` (which must change it), with the sibling `files` copied next to
/// it. Returns the directory, which the caller keeps alive, and the path.
pub fn scene_variant(
    scene: &str,
    edit: impl Fn(&str) -> String,
    files: &[&str],
) -> (tempfile::TempDir, std::path::PathBuf) {
    let path = scene_path(scene);
    let text = std::fs::read_to_string(&path).unwrap();
    let changed = edit(&text);
    assert_ne!(changed, text, "the edit must change {scene}");
    let d = tempfile::tempdir().unwrap();
    let copy = d.path().join("variant.xml");
    std::fs::write(&copy, changed).unwrap();
    for f in files {
        std::fs::copy(path.with_file_name(f), d.path().join(f)).unwrap();
    }
    (d, copy)
}

/// ppm-drive's average of `n` iterations of `scene` at the reference's size.
pub fn ppm(scene: &str, n: u64, photons: u64, alpha: f64, seed: u64) -> Image {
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
pub fn ppm_file(path: &Path, res: usize, n: u64, photons: u64, alpha: f64, seed: u64) -> Image {
    ppm_with(
        path,
        res,
        n,
        photons,
        alpha,
        seed,
        &BuiltinOptions::default(),
    )
}

/// The same with the built-in backend's options.
pub fn ppm_with(
    path: &Path,
    res: usize,
    n: u64,
    photons: u64,
    alpha: f64,
    seed: u64,
    options: &BuiltinOptions,
) -> Image {
    let backend = BuiltinBackend::load(path, &[("res".into(), res.to_string())], None)
        .unwrap()
        .with_options(options)
        .unwrap();
    let r1 = backend.default_radius(photons).unwrap();
    let r3 = backend.default_radius3(r1);
    let mut acc = Accumulator::new(res, res);
    // Through the backend, as a run calls it (its options decide the
    // sampler and the radius mode).
    for i in 1..=n {
        let spec = IterationSpec {
            index: i,
            radius: radius(r1, i, alpha, Dim::Surface),
            radius3: radius(r3, i, alpha, Dim::Volume),
            reference_radius: r1,
            reference_radius3: r3,
            seed: iteration_seed(seed, i),
            master_seed: seed,
            photons,
            eye_samples: None,
            kernel: Kernel::Box,
            scene: path.to_path_buf(),
            defines: Vec::new(),
            size: None,
            expect_size: None,
            work_dir: std::path::PathBuf::new(),
            threads: 1,
        };
        acc.add(&backend.render(&spec, &Control::default()).unwrap());
    }
    acc.mean()
}

/// Checks a scene: the error against Mitsuba must be explained by the
/// noise of the two renders (measured, not assumed) plus a small bias
/// allowance, must fall with the iteration count, and the mean brightness
/// must agree within 1 %.
pub fn agrees_with_mitsuba(scene: &str, max_bias: f64) {
    agrees_with_mitsuba_masked(scene, max_bias, f32::INFINITY);
}

/// The same with the built-in backend's `options`.
pub fn agrees_with_mitsuba_using(scene: &str, max_bias: f64, options: &BuiltinOptions) {
    agrees_with_mitsuba_with(scene, max_bias, f32::INFINITY, options);
}

/// A deliberately wrong variant of a scene (`what`) must be told apart
/// from the right one: its relative RMSE against Mitsuba at least 1.5
/// times the right one's.
pub fn told_apart(what: &str, wrong: f64, right: f64) {
    assert!(
        wrong > 1.5 * right,
        "{what} must be told apart ({wrong} vs {right})"
    );
}

/// The same, with the brightness taken over the pixels whose reference
/// stays at or below `mask_above` in every channel (to leave out a light
/// seen directly, whose blurred edge dominates the mean's noise).
pub fn agrees_with_mitsuba_masked(scene: &str, max_bias: f64, mask_above: f32) {
    agrees_with_mitsuba_with(scene, max_bias, mask_above, &BuiltinOptions::default());
}

pub fn agrees_with_mitsuba_with(
    scene: &str,
    max_bias: f64,
    mask_above: f32,
    options: &BuiltinOptions,
) {
    let reference = reference(scene);
    let path = scene_path(scene);
    let ppm = |n, seed, o| ppm_with(&path, reference.width, n, 250_000, 0.7, seed, o);
    // The early images are i.i.d. iterations whatever the sampler: a
    // stratified sampler's 4-iteration error is already low where the
    // eye samples dominate, and 32 iterations then mostly add heavy-tailed
    // caustic noise (measured with Sobol on cornell-roughglass: 0.152 at 4,
    // 0.162 at 32; independent 0.247 at 4), so "the error falls" is checked
    // against what 4 independent iterations give.
    let iid = BuiltinOptions {
        sampler: Sampler::Independent,
        ..options.clone()
    };
    let (early_a, early_b) = (ppm(4, 1, &iid), ppm(4, 2, &iid));
    let (a, b) = (ppm(32, 1, options), ppm(32, 2, options));
    // Noise of one 32-iteration ppm-drive image, from two independent seeds.
    let noise = compare(&a, &b).rel_rmse / std::f64::consts::SQRT_2;
    // Each error is the mean over the two seeds (caustic and glossy noise
    // is heavy-tailed: one seed's early image may miss a firefly that a
    // later one has).
    let err = |x: &Image, y: &Image| {
        (compare(x, &reference).rel_rmse + compare(y, &reference).rel_rmse) / 2.0
    };
    let (e4, e32) = (err(&early_a, &early_b), err(&a, &b));
    let explained = (noise * noise + max_bias * max_bias).sqrt();
    // The brightness of both seeds' images together.
    let both = Image {
        data: a
            .data
            .iter()
            .zip(&b.data)
            .map(|(x, y)| (x + y) / 2.0)
            .collect(),
        ..a.clone()
    };
    let brightness = masked_brightness(&both, &reference, mask_above);
    // Within 1 % plus twice the standard error of that mean of two
    // (|b_a - b_b| / 2), measured: dof-glossy's masked brightness varies
    // by 0.45 % between seeds.
    let spread = (masked_brightness(&a, &reference, mask_above)
        - masked_brightness(&b, &reference, mask_above))
    .abs();
    let tolerance = 0.01 + spread;
    eprintln!(
        "{scene}: rel. RMSE vs Mitsuba {e4:.4} (4 i.i.d. it.) -> {e32:.4} (32 it.), means of 2 seeds; ppm-drive noise {noise:.4}; bound {:.4}; brightness ratio {brightness:.4} (seeds differ by {spread:.4})",
        1.25 * explained,
    );
    assert!(
        (brightness - 1.0).abs() < tolerance,
        "mean brightness off by {:.2} % (tolerance {:.2} %)",
        100.0 * (brightness - 1.0),
        100.0 * tolerance
    );
    assert!(e32 < 0.8 * e4, "error must fall with iterations");
    assert!(
        e32 < 1.25 * explained,
        "error {e32:.4} not explained by noise {noise:.4} and bias {max_bias}"
    );
}

/// cornell-rough's rough sphere on the 64x64 image: centre and radius in
/// pixels from the camera (pixel (23.2, 45.8), 7 pixels), shrunk to 5 to
/// stay inside it.
pub const SPHERE_DISC: (f64, f64, f64) = (23.2, 45.8, 5.0);

/// The ratio of the mean values over the pixels where `reference` has no
/// channel above `mask_above`.
pub fn masked_brightness(img: &Image, reference: &Image, mask_above: f32) -> f64 {
    let (mut got, mut want) = (0.0, 0.0);
    for (a, b) in img.data.chunks(3).zip(reference.data.chunks(3)) {
        if b.iter().all(|&v| v <= mask_above) {
            got += a.iter().map(|&v| v as f64).sum::<f64>();
            want += b.iter().map(|&v| v as f64).sum::<f64>();
        }
    }
    got / want
}

/// The mean and relative RMSE against `reference` over the pixels within
/// `r` of (`cx`, `cy`).
pub fn disc_error(img: &Image, reference: &Image, (cx, cy, r): (f64, f64, f64)) -> (f64, f64) {
    let (mut got, mut want, mut se, mut n) = (0.0, 0.0, 0.0, 0.0f64);
    for y in 0..img.height {
        for x in 0..img.width {
            if (x as f64 - cx).hypot(y as f64 - cy) > r {
                continue;
            }
            let (a, b) = (img.pixel(x, y), reference.pixel(x, y));
            for c in 0..3 {
                let (a, b) = (a[c] as f64, b[c] as f64);
                got += a;
                want += b;
                se += (a - b) * (a - b) / (b * b + 1e-4);
                n += 1.0;
            }
        }
    }
    (got / want, (se / n).sqrt())
}
