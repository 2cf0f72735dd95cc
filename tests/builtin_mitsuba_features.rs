//! The built-in renderer against Mitsuba 3 on scene features: shading
//! normals, textures, spectra, serialized meshes and instances, an
//! environment map, blends and masks, normal maps and mesh attributes, and
//! the mitsuba-materials example; references rendered by Mitsuba's `path`
//! integrator at 65536 spp (`ppm-drive reference`; settings in
//! tests/data/references/README.md). The examples, samplers, radius modes,
//! cameras and lobes are in `tests/builtin_mitsuba.rs`.

mod against_mitsuba;
mod common;

use against_mitsuba::*;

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
