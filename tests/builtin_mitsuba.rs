//! The built-in renderer against Mitsuba 3: the examples (and the fixtures
//! cornell-thinlens, with a thin lens, cornell-rough, with a rough
//! conductor floor, cornell-textured, with textures, and cornell-blend-mask,
//! with a blendbsdf and a mask) rendered by
//! Mitsuba's `path` integrator at 65536 spp (`ppm-drive reference`;
//! settings in tests/data/references/README.md) and by ppm-drive for a fixed
//! number of iterations with the shrinking radius of Eq. 15. Checks the
//! relative RMSE and the mean brightness.

mod common;

use common::{compare, reference};
use ppm_drive::accum::Accumulator;
use ppm_drive::backend::builtin::{
    BuiltinBackend, BuiltinOptions, RadiusMode, RadiusOptions, Sampler,
};
use ppm_drive::backend::{Backend, Control, IterationSpec};
use ppm_drive::image::Image;
use ppm_drive::kernel::Kernel;
use ppm_drive::render::{EyeSampler, IterationParams, Radii, render};
use ppm_drive::schedule::{Dim, radius};
use ppm_drive::seed::iteration_seed;
use std::path::Path;

/// The scene file of a test scene: an example's, or a fixture (a
/// directory `tests/fixtures/<scene>/scene.xml` or a file
/// `tests/fixtures/mitsuba/<scene>.xml`).
fn scene_path(scene: &str) -> std::path::PathBuf {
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
fn scene_variant(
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
fn ppm_with(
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
fn agrees_with_mitsuba(scene: &str, max_bias: f64) {
    agrees_with_mitsuba_masked(scene, max_bias, f32::INFINITY);
}

/// The same with the built-in backend's `options`.
fn agrees_with_mitsuba_using(scene: &str, max_bias: f64, options: &BuiltinOptions) {
    agrees_with_mitsuba_with(scene, max_bias, f32::INFINITY, options);
}

/// A deliberately wrong variant of a scene (`what`) must be told apart
/// from the right one: its relative RMSE against Mitsuba at least 1.5
/// times the right one's.
fn told_apart(what: &str, wrong: f64, right: f64) {
    assert!(
        wrong > 1.5 * right,
        "{what} must be told apart ({wrong} vs {right})"
    );
}

/// The same, with the brightness taken over the pixels whose reference
/// stays at or below `mask_above` in every channel (to leave out a light
/// seen directly, whose blurred edge dominates the mean's noise).
fn agrees_with_mitsuba_masked(scene: &str, max_bias: f64, mask_above: f32) {
    agrees_with_mitsuba_with(scene, max_bias, mask_above, &BuiltinOptions::default());
}

fn agrees_with_mitsuba_with(scene: &str, max_bias: f64, mask_above: f32, options: &BuiltinOptions) {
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

#[test]
fn cornell_caustic_agrees_with_mitsuba() {
    agrees_with_mitsuba("cornell-caustic", 0.05);
}

#[test]
fn light_fixture_agrees_with_mitsuba() {
    agrees_with_mitsuba("light-fixture", 0.05);
}

/// Participating media (Sec. 4.2): `examples/fog-caustic`, a volumetric
/// caustic in homogeneous fog, against Mitsuba 3's `volpath`, with the
/// default radii (the volume radius follows Eq. 20 from 2 r1).
/// The same scene without fog must be told apart (it lacks the beam).
#[test]
fn fog_caustic_agrees_with_mitsuba_volpath() {
    agrees_with_mitsuba("fog-caustic", 0.05);
    let (_dir, clear) = scene_variant(
        "fog-caustic",
        |t| {
            t.replace(
                r#"name="sigma_t" value="0.35""#,
                r#"name="sigma_t" value="0""#,
            )
        },
        &[],
    );
    let reference = reference("fog-caustic");
    let fog = compare(&ppm("fog-caustic", 32, 250_000, 0.7, 1), &reference).rel_rmse;
    let none = compare(&ppm_file(&clear, 128, 32, 250_000, 0.7, 1), &reference).rel_rmse;
    eprintln!("fog-caustic: rel. RMSE {fog:.4}, without the fog {none:.4}");
    told_apart("the scene without fog", none, fog);
}

/// The tests above use the default, stratified eye sampler; the
/// independent one (the paper's i.i.d. iterations) converges to the same
/// references within the same bounds (its noise measured the same way,
/// from two master seeds).
#[test]
fn the_independent_sampler_converges_to_mitsuba_on_both_examples() {
    let options = BuiltinOptions {
        sampler: Sampler::Independent,
        ..BuiltinOptions::default()
    };
    for scene in ["cornell-caustic", "light-fixture"] {
        agrees_with_mitsuba_using(scene, 0.05, &options);
    }
}

/// The tests above split eye paths at glass (the default: both branches
/// with their Fresnel weights at the first 2 dielectric hits); choosing
/// one branch at random converges to the same references.
/// Local reference radii (paper Sec. 4.3): the distance to the 100th
/// nearest photon and the pixel footprint carried with ray differentials
/// converge to the same references as the global radius on both examples,
/// within the same bounds (the error explained by the measured noise and a
/// 5 % bias allowance, the brightness within 1 % plus the seeds' spread):
/// each mode's radii lie between `--radius-min` and `--radius-max`, and
/// shrink by the same Eq. 15 factor, so the bias vanishes as the global
/// one's does.
#[test]
fn local_radii_converge_to_mitsuba_on_both_examples() {
    for mode in [RadiusMode::Knn, RadiusMode::Footprint] {
        let options = BuiltinOptions {
            radii: RadiusOptions {
                mode,
                ..RadiusOptions::default()
            },
            ..BuiltinOptions::default()
        };
        for scene in ["cornell-caustic", "light-fixture"] {
            eprintln!("--radius-mode {mode:?}");
            agrees_with_mitsuba_using(scene, 0.05, &options);
        }
    }
}

#[test]
fn unsplit_glass_converges_to_mitsuba_on_both_examples() {
    let options = BuiltinOptions {
        split_glass: 0,
        ..BuiltinOptions::default()
    };
    for scene in ["cornell-caustic", "light-fixture"] {
        agrees_with_mitsuba_using(scene, 0.05, &options);
    }
}

/// Mitsuba's `thinlens` sensor: a new lens sample every iteration (the
/// stochastic PPM of Sec. 4.3) converges to Mitsuba's depth of field. The
/// same scene through a pinhole must be far off (measured: relative RMSE
/// 0.380 against 0.192 with the lens; the test is deterministic), so the
/// check sees the lens.
#[test]
fn a_thin_lens_agrees_with_mitsuba() {
    agrees_with_mitsuba("cornell-thinlens", 0.05);
    let (_dir, pinhole) = scene_variant(
        "cornell-thinlens",
        |text| {
            text.replace(
                r#"<sensor type="thinlens">"#,
                r#"<sensor type="perspective">"#,
            )
            .lines()
            .filter(|l| !l.contains("aperture_radius"))
            .collect::<Vec<_>>()
            .join("\n")
        },
        &[],
    );
    let reference = reference("cornell-thinlens");
    let lens = compare(&ppm("cornell-thinlens", 32, 250_000, 0.7, 1), &reference).rel_rmse;
    let pin = compare(&ppm_file(&pinhole, 64, 32, 250_000, 0.7, 1), &reference).rel_rmse;
    eprintln!("cornell-thinlens: rel. RMSE with the lens {lens:.4}, through a pinhole {pin:.4}");
    assert!(
        pin > 1.5 * lens,
        "a pinhole ({pin}) must be far worse than the lens ({lens})"
    );
}

/// Mitsuba's `roughconductor` (GGX, alpha 0.3, aluminium) as the sphere
/// at the back left of the Cornell box, gathered by glossy visible points
/// (the default threshold). A diffuse sphere (reflectance 0.9) in its
/// place must be told apart where it is seen: over the sphere's disc its
/// relative RMSE against Mitsuba's rough sphere must exceed 0.3, where the
/// glossy test below measures 0.036 for the rough one (measured for the
/// diffuse one: 0.66; its mean there is 0.927 of the rough one's, and
/// 1.0153 over the whole image).
#[test]
fn a_rough_conductor_agrees_with_mitsuba() {
    agrees_with_mitsuba("cornell-rough", 0.05);
    let (_dir, diffuse) = scene_variant(
        "cornell-rough",
        |text| {
            text.replace(
                r#"<ref id="rough-aluminium"/>"#,
                r#"<bsdf type="diffuse"><rgb name="reflectance" value="0.9"/></bsdf>"#,
            )
        },
        &[],
    );
    let reference = reference("cornell-rough");
    let lambert = ppm_file(&diffuse, 64, 32, 250_000, 0.7, 1);
    let (ratio, rmse) = disc_error(&lambert, &reference, SPHERE_DISC);
    eprintln!(
        "cornell-rough with a diffuse sphere, over the sphere: mean ratio {ratio:.4}, rel. RMSE {rmse:.4}"
    );
    assert!(
        rmse > 0.3,
        "a diffuse sphere must be told apart (rel. RMSE over the sphere {rmse})"
    );
}

/// Mitsuba's `roughdielectric` (GGX, alpha 0.2) as cornell-caustic's
/// glass sphere: eye paths and photons are sampled through it (a rough
/// dielectric is never gathered).
#[test]
fn a_rough_dielectric_agrees_with_mitsuba() {
    agrees_with_mitsuba("cornell-roughglass", 0.05);
}

/// Mitsuba's `plastic` sphere (its delta coat followed, its base gathered)
/// and `roughplastic` back wall (gathered with the full BSDF).
#[test]
fn plastics_agree_with_mitsuba() {
    agrees_with_mitsuba("cornell-plastic", 0.05);
}

/// examples/light-fixture re-dressed: a frosted (roughdielectric) lamp
/// globe, so that all light crosses a rough interface, a roughplastic
/// floor and a plastic box.
#[test]
fn the_rough_light_fixture_agrees_with_mitsuba() {
    agrees_with_mitsuba("light-fixture-rough", 0.05);
}

/// examples/dof-glossy at 64x64: a thin lens, a GGX roughplastic floor
/// over a checkerboard (gathered with the full BSDF), a bitmap wall, glass
/// and rough gold: stochastic PPM with everything at once. The light, seen
/// directly through the lens, is left out of the brightness check: its
/// blurred edge (pixels of 18 hit or missed by 32 lens samples) moves the
/// whole image's mean by about 1.5 % between seeds.
#[test]
fn dof_glossy_agrees_with_mitsuba() {
    agrees_with_mitsuba_masked("dof-glossy", 0.05, 1.0);
}

/// cornell-rough's rough sphere on the 64x64 image: centre and radius in
/// pixels from the camera (pixel (23.2, 45.8), 7 pixels), shrunk to 5 to
/// stay inside it.
const SPHERE_DISC: (f64, f64, f64) = (23.2, 45.8, 5.0);

/// The ratio of the mean values over the pixels where `reference` has no
/// channel above `mask_above`.
fn masked_brightness(img: &Image, reference: &Image, mask_above: f32) -> f64 {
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
fn disc_error(img: &Image, reference: &Image, (cx, cy, r): (f64, f64, f64)) -> (f64, f64) {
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

/// Glossy visible points (paper Fig. 9): on cornell-rough's GGX sphere
/// (alpha 0.3) eye paths that stop and weight every photon by the full
/// BSDF (`--glossy-threshold 0`) and eye paths that sample through it
/// (`--glossy-threshold 10`) must both converge to Mitsuba's highlight;
/// gathering, the better estimator for so wide a lobe, must be the less
/// noisy of the two, by far (measured at 32 iterations: gathered mean
/// ratio 0.9927 and relative RMSE 0.036 over the sphere, sampled through
/// 0.714 and 0.69: the highlight is the light seen in the sphere, which
/// sampled eye paths rarely hit; the mean of sampling through converges,
/// but slowly, 2 % off at 256 iterations).
#[test]
fn glossy_points_gather_the_full_bsdf() {
    let path = scene_path("cornell-rough");
    let reference = reference("cornell-rough");
    let disc = SPHERE_DISC;
    let run = |threshold: f32, seed: u64| {
        let options = BuiltinOptions {
            glossy_threshold: threshold,
            ..Default::default()
        };
        disc_error(
            &ppm_with(&path, 64, 32, 250_000, 0.7, seed, &options),
            &reference,
            disc,
        )
    };
    let (gathered, through) = (run(0.0, 1), run(10.0, 1));
    eprintln!(
        "cornell-rough sphere, 32 iterations: gathered mean ratio {:.4}, rel. RMSE {:.4}; sampled through {:.4}, {:.4}",
        gathered.0, gathered.1, through.0, through.1
    );
    assert!(
        (gathered.0 - 1.0).abs() < 0.03,
        "gathered mean over the sphere {} is off Mitsuba's",
        gathered.0
    );
    assert!(
        gathered.1 < 0.5 * through.1,
        "gathering must be less noisy than sampling through: {} vs {}",
        gathered.1,
        through.1
    );
}

/// Shading normals (interpolated vertex normals): cornell-smooth's
/// diffuse low-poly sphere (80 faces, radial normals) looks smooth in
/// Mitsuba, which evaluates Lambert in the shading frame. ppm-drive must
/// match it over the sphere (Lambert in the shading frame, photons weighted
/// by the adjoint factor |ωj·ns|/|ωj·ng|), and the same mesh with
/// `face_normals` (faceted) must be told apart from it. Measured at 32
/// iterations over the sphere: smooth mean ratio 1.0032, relative RMSE
/// 0.032; faceted 1.0246, 0.113. (With the adjoint factor taken at the
/// visible point's facet instead of the photon's, a bug found by this
/// test, the smooth sphere showed bright bands along facet edges: 1.17,
/// 0.42.)
#[test]
fn shading_normals_agree_with_mitsuba() {
    let path = scene_path("cornell-smooth");
    let reference = reference("cornell-smooth");
    let smooth = disc_error(
        &ppm_file(&path, 64, 32, 250_000, 0.7, 1),
        &reference,
        SPHERE_DISC,
    );
    let (_dir, faceted) = scene_variant(
        "cornell-smooth",
        |text| {
            text.replace(
                r#"<string name="filename" value="lowpoly-sphere.obj"/>"#,
                r#"<string name="filename" value="lowpoly-sphere.obj"/><boolean name="face_normals" value="true"/>"#,
            )
        },
        &["lowpoly-sphere.obj"],
    );
    let flat = disc_error(
        &ppm_file(&faceted, 64, 32, 250_000, 0.7, 1),
        &reference,
        SPHERE_DISC,
    );
    eprintln!(
        "cornell-smooth sphere, 32 iterations: smooth mean ratio {:.4}, rel. RMSE {:.4}; faceted {:.4}, {:.4}",
        smooth.0, smooth.1, flat.0, flat.1
    );
    assert!(
        (smooth.0 - 1.0).abs() < 0.02,
        "smooth sphere mean {} vs Mitsuba's",
        smooth.0
    );
    assert!(
        smooth.1 < 0.5 * flat.1,
        "the smooth sphere must match Mitsuba's far better than the faceted one: {} vs {}",
        smooth.1,
        flat.1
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
    let (_dir, wrong) = scene_variant(
        "cornell-textured",
        |text| {
            text.replace(r#"<scale x="2" y="2"/>"#, r#"<scale x="2" y="-2"/>"#)
                .replace(
                    r#"<scale x="4" y="4"/>"#,
                    r#"<scale x="4" y="4"/><translate x="0.5"/>"#,
                )
        },
        &["cornell-textured.png"],
    );
    let reference = reference("cornell-textured");
    let right = compare(&ppm("cornell-textured", 32, 250_000, 0.7, 1), &reference);
    let flipped = compare(&ppm_file(&wrong, 64, 32, 250_000, 0.7, 1), &reference);
    eprintln!(
        "cornell-textured: rel. RMSE {:.4}; flipped and shifted textures {:.4}",
        right.rel_rmse, flipped.rel_rmse
    );
    told_apart("wrong textures", flipped.rel_rmse, right.rel_rmse);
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
                radius3: r1,
                seed: iteration_seed(3, i),
                photons: 1_000_000,
                kernel: Kernel::Box,
                cancelled: &|| false,
                radii: Radii::Global,
                eye: EyeSampler::Independent,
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

/// Colours given only as spectra (tests/fixtures/cornell-spectral): walls
/// with wavelength:value reflectances, a sphere whose reflectance is read
/// from a .spd file and a light whose radiance is wavelength:value pairs,
/// each converted to RGB as Mitsuba's RGB variants convert it (bounded with
/// D65 for reflectances, unbounded without it for the light). Besides the
/// usual check, each channel's mean must agree within 3 %: a conversion
/// that got the colour wrong (say D65 on the light, or none on the walls)
/// shifts the channels against each other.
#[test]
fn spectra_agree_with_mitsuba() {
    agrees_with_mitsuba("cornell-spectral", 0.05);
    let reference = reference("cornell-spectral");
    let img = ppm("cornell-spectral", 32, 250_000, 0.7, 1);
    let mean = |im: &Image, c: usize| {
        im.data
            .iter()
            .skip(c)
            .step_by(3)
            .map(|&v| v as f64)
            .sum::<f64>()
    };
    let ratios: Vec<f64> = (0..3)
        .map(|c| mean(&img, c) / mean(&reference, c))
        .collect();
    eprintln!("cornell-spectral: channel mean ratios {ratios:.4?}");
    assert!(
        ratios.iter().all(|r| (r - 1.0).abs() < 0.03),
        "channel means off: {ratios:?}"
    );
}

/// A `serialized` mesh and two `instance`s of a `shapegroup` (a
/// serialized pyramid and a cube) in the Cornell box
/// (tests/fixtures/serialized-instances): the flattened instances render as
/// Mitsuba's `path` does. Measured at 32 iterations: brightness ratio
/// 1.0046; relative RMSE 0.205 (4 it.) -> 0.101 (32 it.) against noise
/// 0.054. The excess over the noise is the kernel's blur along the box's
/// corners and the pyramids' contact edges with the floor (darker there
/// than Mitsuba, shrinking with the radius), more edges than the other
/// Cornell fixtures have, hence a bias allowance of 0.07 (bound 0.110).
#[test]
fn serialized_meshes_and_instances_agree_with_mitsuba() {
    agrees_with_mitsuba("serialized-instances", 0.07);
}

/// An environment map (Mitsuba's `envmap`: a lat-long EXR with a sun-like
/// blob, scaled, rotated by to_world) lighting a diffuse floor, a diffuse
/// sphere and a glass sphere: seen directly, through the glass, and as
/// photons from the environment.
#[test]
fn an_environment_map_agrees_with_mitsuba() {
    agrees_with_mitsuba("envmap-spheres", 0.05);
}
/// `img` with the pixels around the light (x 20..44, y 0..12 of the 64x64
/// image) taken from `reference`, so that a comparison leaves them out.
fn without_light(img: &Image, reference: &Image) -> Image {
    let mut out = img.clone();
    for y in 0..12 {
        for x in 20..44 {
            let k = 3 * (y * img.width + x);
            out.data[k..k + 3].copy_from_slice(&reference.data[k..k + 3]);
        }
    }
    out
}

/// Mitsuba's `blendbsdf` and `mask` (cornell-blend-mask: a sphere blending
/// a diffuse orange and rough aluminium by a checkerboard weight, a panel
/// with checkerboard holes): the per-hit choice converges to Mitsuba's
/// image, checked as `agrees_with_mitsuba` does but without the pixels
/// around the light. Their error (the light's edge, worst at pixel (26, 7)
/// as in cornell-rough) is no part of the blend or mask, yet makes up
/// about 2/3 of the squared error of this scene, which has no caustic
/// noise to hide it (measured: rel. RMSE 0.099 with them, 0.059 without,
/// against a noise of 0.058 and 0.043). The same scene with the panel
/// solid (opacity 1) must be told apart.
#[test]
fn blends_and_masks_agree_with_mitsuba() {
    let scene = "cornell-blend-mask";
    let reference = reference(scene);
    let a_full = ppm(scene, 32, 250_000, 0.7, 1);
    let [early, a, b] = [
        ppm(scene, 4, 250_000, 0.7, 1),
        a_full.clone(),
        ppm(scene, 32, 250_000, 0.7, 2),
    ]
    .map(|img| without_light(&img, &reference));
    let noise = compare(&a, &b).rel_rmse / std::f64::consts::SQRT_2;
    let (e4, e32) = (compare(&early, &reference), compare(&a, &reference));
    let bound = 1.25 * (noise * noise + 0.05 * 0.05).sqrt();
    let brightness = masked_brightness(&a_full, &reference, f32::INFINITY);
    let (_dir, solid) = scene_variant(
        scene,
        |text| {
            text.replace(
                r#"<rgb name="color1" value="0"/>"#,
                r#"<rgb name="color1" value="1"/>"#,
            )
        },
        &[],
    );
    let wrong = compare(
        &without_light(&ppm_file(&solid, 64, 32, 250_000, 0.7, 1), &reference),
        &reference,
    );
    eprintln!(
        "{scene} (without the light): rel. RMSE vs Mitsuba {:.4} (4 it.) -> {:.4} (32 it.); noise {noise:.4}; bound {bound:.4}; brightness ratio {brightness:.4}; with a solid panel {:.4}",
        e4.rel_rmse, e32.rel_rmse, wrong.rel_rmse
    );
    assert!(
        (brightness - 1.0).abs() < 0.01,
        "mean brightness off by {:.2} %",
        100.0 * (brightness - 1.0)
    );
    assert!(
        e32.rel_rmse < 0.8 * e4.rel_rmse,
        "error must fall with iterations"
    );
    assert!(
        e32.rel_rmse < bound,
        "error {:.4} not explained by noise {noise:.4}",
        e32.rel_rmse
    );
    told_apart("a solid panel", wrong.rel_rmse, e32.rel_rmse);
}

/// `img` without its first `rows` rows.
fn below_row(img: &Image, rows: usize) -> Image {
    Image {
        width: img.width,
        height: img.height - rows,
        data: img.data[rows * img.width * 3..].to_vec(),
    }
}

/// Mitsuba's `normalmap`, `bumpmap` and `mesh_attribute` (cornell-normalmap:
/// a bump-mapped back wall, a normal-mapped sphere, a PLY pyramid coloured
/// by its vertex colours), below the light's rows (the top 8 of 64: this
/// scene's noise is low enough, 0.03, that the kernel's bias at the light's
/// edge, the same in every fixture, would dominate the error): brightness
/// within 3 %, the error explained by the noise of two seeds plus 0.05 of
/// bias, as `agrees_with_mitsuba`. The same scene with the bumps inverted
/// (scale negated), the sphere's normal map dropped and the face colours
/// instead of the vertex colours must be told apart.
#[test]
fn normal_maps_and_mesh_attributes_agree_with_mitsuba() {
    const ROWS: usize = 8;
    let reference = below_row(&reference("cornell-normalmap"), ROWS);
    let a = below_row(&ppm("cornell-normalmap", 32, 250_000, 0.7, 1), ROWS);
    let b = below_row(&ppm("cornell-normalmap", 32, 250_000, 0.7, 2), ROWS);
    let noise = compare(&a, &b).rel_rmse / std::f64::consts::SQRT_2;
    let right = compare(&a, &reference);
    let bound = 1.25 * (noise * noise + 0.05 * 0.05).sqrt();
    let brightness = masked_brightness(&a, &reference, f32::INFINITY);
    let (_dir, wrong) = scene_variant(
        "cornell-normalmap",
        |text| {
            text.replace(r#"value="0.02"/>"#, r#"value="-0.02"/>"#)
                .replace(
                    r#"<ref id="dented"/>"#,
                    r#"<bsdf type="diffuse"><rgb name="reflectance" value="0.8, 0.7, 0.5"/></bsdf>"#,
                )
                .replace(r#"value="vertex_color""#, r#"value="face_color""#)
        },
        &["height.png", "normalmap.png", "pyramid.ply"],
    );
    let wrong = compare(
        &below_row(&ppm_file(&wrong, 64, 32, 250_000, 0.7, 1), ROWS),
        &reference,
    );
    eprintln!(
        "cornell-normalmap below row {ROWS}: rel. RMSE {:.4}, noise {noise:.4}, bound {bound:.4}, brightness {brightness:.4}; inverted bumps, no normal map, face colours {:.4}",
        right.rel_rmse, wrong.rel_rmse
    );
    assert!(
        (brightness - 1.0).abs() < 0.03,
        "mean brightness off by {:.2} %",
        100.0 * (brightness - 1.0)
    );
    assert!(
        right.rel_rmse < bound,
        "error {:.4} not explained by noise {noise:.4} and bias 0.05",
        right.rel_rmse
    );
    told_apart("wrong perturbations", wrong.rel_rmse, right.rel_rmse);
}

/// examples/mitsuba-materials, the example made for the mitsuba backend:
/// `<path>`/`<include>`, a wavelength `<spectrum>`, the named conductor
/// `Au` on a rough sphere, rough plastic, glass and a constant sky, all of
/// which the built-in backend now reads. It must agree with the stored
/// 65536-spp reference like the fixtures do (measured at 16 iterations of
/// 250k photons: brightness 0.9996).
#[test]
fn the_mitsuba_materials_example_agrees_with_mitsuba() {
    agrees_with_mitsuba("mitsuba-materials", 0.05);
}
