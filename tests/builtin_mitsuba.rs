//! The built-in renderer against Mitsuba 3: the examples (with each eye
//! sampler, unsplit glass and the local radius modes, and fog-caustic
//! against `volpath`) and the fixtures cornell-thinlens (a thin lens),
//! cornell-rough (a rough conductor floor), rough dielectrics, plastics
//! and glossy points, rendered by Mitsuba's `path` integrator at 65536 spp
//! (`ppm-drive reference`; settings in tests/data/references/README.md) and
//! by ppm-drive for a fixed number of iterations with the shrinking radius
//! of Eq. 15; and a fixed radius's bias vanishing as it shrinks. Checks the
//! relative RMSE and the mean brightness. Scene features (textures,
//! spectra, blends, ...) are in `tests/builtin_mitsuba_features.rs`.

mod against_mitsuba;
mod common;

use against_mitsuba::*;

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
/// The bias allowance is 0.065, not 0.05: the part of the error that
/// ppm-drive's noise does not explain is larger in the fog (measured at 32
/// iterations: 0.075 without emission samples, error 0.150 and noise
/// 0.130; 0.082 with the default 3, error 0.108 and noise 0.070), most of
/// it in the beam's centre and along the floor, and it falls with
/// iterations (relative MSE 5.2e-4 at 32, 3.6e-4 at 96).
#[test]
fn fog_caustic_agrees_with_mitsuba_volpath() {
    agrees_with_mitsuba("fog-caustic", 0.065);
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
                eye_samples: None,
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
