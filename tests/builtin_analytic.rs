//! The built-in photon mapper against scenes with closed-form answers. Each
//! check averages K independent iterations and accepts the analytic value
//! within 4 standard errors of that average (the standard error measured from
//! the spread of the K iteration means), plus a stated bias allowance.

mod common;

use common::{
    camera, check, check_rgb, diffuse, image_mean, iterations, iterations_iid, point_lit_sphere,
    sphere_shape, stat,
};
use ppm_drive::image::Image;
use ppm_drive::kernel::Kernel;
use ppm_drive::math::{Transform, Vec3, vec3};
use ppm_drive::render::world::World;
use ppm_drive::render::{EyeSampler, IterationParams, Radii, render};
use ppm_drive::scene::*;

#[test]
fn inside_a_diffuse_sphere_with_a_point_light_radiance_is_one() {
    // Albedo 0.5, intensity π, radius 1: L = (a/π) (I/R²) / (1 − a) = 1 (pbrt's integrator test).
    for kernel in Kernel::ALL {
        let scene = point_lit_sphere(diffuse(0.5, false), 32);
        // Both eye samplers (the default stratified one, and independent).
        let both = [
            ("sobol", iterations(&scene, 6, 0.05, 100_000, kernel)),
            (
                "independent",
                iterations_iid(&scene, 6, 0.05, 100_000, kernel),
            ),
        ];
        for (sampler, imgs) in both {
            for c in 0..3 {
                check(
                    &format!("sphere {kernel} {sampler} ch{c}"),
                    stat(&imgs, |i| image_mean(i, c)),
                    1.0,
                    0.003,
                );
            }
        }
    }
}

#[test]
fn max_depth_two_keeps_only_direct_light() {
    // With max_depth 2 (camera → wall → light) the interreflections vanish: L = (a/π) I/R² = 0.5.
    let scene = Scene {
        camera: camera(
            Transform::look_at([0.0; 3], [0.3, 0.2, 1.0], [0.0, 1.0, 0.0]).unwrap(),
            60.0,
            32,
        ),
        shapes: vec![sphere_shape(2.0, diffuse(0.5, false), None)],
        lights: vec![Light::Point {
            position: Vec3::ZERO,
            intensity: Vec3::splat(4.0 * std::f32::consts::PI),
        }],
        limits: PathLimits {
            max_depth: Some(2),
            rr_depth: 5,
        },
        media: vec![],
        camera_medium: None,
        warnings: vec![],
    };
    let imgs = iterations(&scene, 6, 0.1, 50_000, Kernel::Box);
    check("direct only", stat(&imgs, |i| image_mean(i, 1)), 0.5, 0.003);
}

#[test]
fn white_furnace_with_emitting_walls() {
    // An emitting sphere (L_e = 1 inward) of albedo 0.8: L = L_e / (1 − a) = 5, seen from inside.
    let scene = Scene {
        camera: camera(
            Transform::look_at([0.1, 0.0, 0.0], [0.0, 1.0, 0.3], [0.0, 0.0, 1.0]).unwrap(),
            70.0,
            32,
        ),
        shapes: vec![sphere_shape(1.5, diffuse(0.8, false), Some(Vec3::ONE))],
        lights: vec![],
        limits: PathLimits::default(),
        media: vec![],
        camera_medium: None,
        warnings: vec![],
    };
    let imgs = iterations(&scene, 6, 0.08, 100_000, Kernel::Epanechnikov);
    check("furnace", stat(&imgs, |i| image_mean(i, 0)), 5.0, 0.003);
}

/// A 40 x 40 square in the plane z = 0, its winding normal +z.
fn ground_plane() -> Mesh {
    Mesh {
        positions: vec![
            vec3(-20.0, -20.0, 0.0),
            vec3(20.0, -20.0, 0.0),
            vec3(20.0, 20.0, 0.0),
            vec3(-20.0, 20.0, 0.0),
        ],
        triangles: vec![[0, 1, 2], [0, 2, 3]],
        ..Mesh::default()
    }
}

#[test]
fn diffuse_plane_under_a_point_light_follows_inverse_square_and_cosine() {
    // L(x) = (a/π) I h / (h² + ρ²)^{3/2} on a plane at distance h below the light.
    let (h, intensity, albedo) = (1.0f32, 2.0f32, 0.7f32);
    let plane = ground_plane();
    let to_world = Transform::look_at([0.0, 0.0, 3.0], [0.0, 0.0, 0.0], [0.0, 1.0, 0.0]).unwrap();
    let scene = Scene {
        camera: camera(to_world, 60.0, 32),
        shapes: vec![Shape {
            geometry: Geometry::Mesh(plane),
            bsdf: diffuse(albedo, false),
            emission: None,
            flip_normals: false,
            interior: None,
            exterior: None,
            origin: "t".into(),
        }],
        lights: vec![Light::Point {
            position: vec3(0.0, 0.0, h),
            intensity: Vec3::splat(intensity),
        }],
        limits: PathLimits::default(),
        media: vec![],
        camera_medium: None,
        warnings: vec![],
    };
    let world = World::new(&scene).unwrap();
    let imgs = iterations(&scene, 8, 0.02, 400_000, Kernel::Box);
    // Compare rings of pixels at increasing distance from the centre with the formula.
    let analytic = |x: usize, y: usize| {
        let ray = world.camera.ray(x as f32 + 0.5, y as f32 + 0.5, (0.5, 0.5));
        let t = -ray.o.z / ray.d.z;
        let p = ray.o + ray.d * t;
        let rho2 = p.x * p.x + p.y * p.y;
        (albedo / std::f32::consts::PI * intensity * h / (h * h + rho2).powf(1.5)) as f64
    };
    for (r0, r1) in [(0.0, 3.0), (6.0, 9.0), (12.0, 15.0)] {
        let ring = |img: &Image| {
            let (mut got, mut want, mut n) = (0.0, 0.0, 0.0);
            for y in 0..32 {
                for x in 0..32 {
                    let d = ((x as f64 - 15.5).powi(2) + (y as f64 - 15.5).powi(2)).sqrt();
                    if d >= r0 && d < r1 {
                        got += img.pixel(x, y)[0] as f64;
                        want += analytic(x, y);
                        n += 1.0;
                    }
                }
            }
            (got / n, want / n)
        };
        let want = ring(&imgs[0]).1;
        check(
            &format!("plane ring {r0}..{r1}"),
            stat(&imgs, |i| ring(i).0),
            want,
            0.004,
        );
    }
}

#[test]
fn image_depends_on_the_seed_only_not_the_thread_count() {
    let scene = Scene {
        camera: camera(
            Transform::look_at([0.0; 3], [0.0, 0.0, 1.0], [0.0, 1.0, 0.0]).unwrap(),
            90.0,
            24,
        ),
        shapes: vec![sphere_shape(1.0, diffuse(0.5, false), None)],
        lights: vec![Light::Point {
            position: Vec3::ZERO,
            intensity: Vec3::ONE,
        }],
        limits: PathLimits::default(),
        media: vec![],
        camera_medium: None,
        warnings: vec![],
    };
    let mut world = World::new(&scene).unwrap();
    // Boundary rays run too (a sphere's inside has no walls to find).
    world.boundary_rays = 8;
    let p = IterationParams {
        radius: 0.05,
        radius3: 0.05,
        seed: 5,
        photons: 30_000,
        kernel: Kernel::Gaussian,
        cancelled: &|| false,
        radii: Radii::Global,
        eye: EyeSampler::Independent,
        eye_samples: None,
    };
    let one = rayon::ThreadPoolBuilder::new()
        .num_threads(1)
        .build()
        .unwrap()
        .install(|| render(&world, &p).unwrap().0);
    let three = rayon::ThreadPoolBuilder::new()
        .num_threads(3)
        .build()
        .unwrap()
        .install(|| render(&world, &p).unwrap().0);
    assert_eq!(one, three);
    let other = render(&world, &IterationParams { seed: 6, ..p }).unwrap().0;
    assert_ne!(one, other);
    // The stratified sampler too.
    let sobol = IterationParams {
        eye: EyeSampler::Stratified {
            master: 3,
            index: 2,
        },
        ..p
    };
    let on = |threads| {
        rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap()
            .install(|| render(&world, &sobol).unwrap().0)
    };
    assert_eq!(on(1), on(3));
    assert_ne!(on(1), one);
}

#[test]
fn orthographic_view_of_a_plane_under_a_directional_light() {
    // L = (a/π) E cos θ everywhere on a diffuse plane under a directional
    // light of irradiance E at angle θ from its normal; the orthographic
    // camera (scaled, tilted 30° off the normal) sees only the plane.
    let (albedo, e, cos) = (0.6f64, 3.0f64, 2.0 / 5f64.sqrt());
    let xml = r#"<scene version="3.0.0">
        <sensor type="orthographic">
            <transform name="to_world"><scale x="1.5" y="1.5"/>
                <lookat origin="0, -2, 3.4641" target="0, 0, 0" up="0, 1, 0"/></transform>
            <film type="hdrfilm"><integer name="width" value="24"/><integer name="height" value="16"/>
                <rfilter type="box"/></film>
            <sampler type="independent"><integer name="sample_count" value="1"/></sampler>
        </sensor>
        <emitter type="directional"><vector name="direction" value="1, 0, -2"/>
            <rgb name="irradiance" value="3"/></emitter>
        <shape type="rectangle"><transform name="to_world"><scale value="10"/></transform>
            <bsdf type="diffuse"><rgb name="reflectance" value="0.6"/></bsdf></shape>
    </scene>"#;
    let scene = load_scene_str(xml, "ortho.xml", std::path::Path::new("."), &[]).unwrap();
    assert!(scene.camera.orthographic);
    let imgs = iterations(&scene, 8, 0.05, 300_000, Kernel::Box);
    let want = albedo / std::f64::consts::PI * e * cos;
    check(
        "orthographic plane",
        stat(&imgs, |i| image_mean(i, 1)),
        want,
        0.004,
    );
}

/// A unit sphere (normals outwards) of BSDF `bsdf` alone under a constant
/// environment `sky`, seen from (0, 0, -3) looking at `look` with a
/// half-angle of 10° (inside the sphere's 19.5° when looking at it).
fn sphere_under_sky(
    bsdf: Bsdf,
    sky: Vec3,
    look: [f64; 3],
    res: usize,
    limits: PathLimits,
) -> Scene {
    Scene {
        camera: camera(
            Transform::look_at([0.0, 0.0, -3.0], look, [0.0, 1.0, 0.0]).unwrap(),
            20.0,
            res,
        ),
        shapes: vec![Shape {
            flip_normals: false,
            interior: None,
            exterior: None,
            ..sphere_shape(1.0, bsdf, None)
        }],
        lights: vec![Light::Constant { radiance: sky }],
        limits,
        media: vec![],
        camera_medium: None,
        warnings: vec![],
    }
}

/// A perfect mirror (Fresnel 1).
fn mirror() -> Bsdf {
    Bsdf {
        kind: BsdfKind::Conductor {
            specular_reflectance: Vec3::ONE.into(),
            eta_k: None,
        },
        two_sided: false,
        perturb: None,
    }
}

#[test]
fn diffuse_sphere_under_a_constant_environment_has_albedo_times_its_radiance() {
    // A convex diffuse sphere alone under a constant environment L receives
    // irradiance πL everywhere, so L_o = (a/π)·πL = aL on all of it; rays
    // that miss it see L itself.
    let (albedo, l) = (0.6f32, vec3(1.0, 0.5, 0.25));
    let scene = |look| sphere_under_sky(diffuse(albedo, false), l, look, 24, PathLimits::default());
    let imgs = iterations(&scene([0.0; 3]), 16, 0.03, 1_000_000, Kernel::Box);
    let want = [l.x, l.y, l.z].map(|v| (albedo * v) as f64);
    check_rgb("sphere under a constant sky", &imgs, want, 0.004);
    // Looking away from the sphere: the environment alone, exactly.
    let away = iterations(&scene([0.0, 0.0, -6.0]), 1, 0.03, 1000, Kernel::Box);
    for y in 0..24 {
        for x in 0..24 {
            assert_eq!(away[0].pixel(x, y), [l.x, l.y, l.z], "pixel ({x}, {y})");
        }
    }
}

#[test]
fn a_blend_of_two_diffuse_walls_renders_as_their_mix() {
    // blendbsdf(weight w, a, b) is (1 − w) f_a + w f_b: albedos 0.2 and 0.8
    // at w = 0.5 are one wall of albedo 0.5, L = (a/π) (I/R²) / (1 − a) = 1
    // (interreflections included: each bounce chooses anew). At w = 0.25,
    // a = 0.35 and L = 0.35 / 0.65.
    for (w, want) in [(0.5f32, 1.0), (0.25, 0.35 / 0.65)] {
        let bsdf = Bsdf {
            kind: BsdfKind::Blend {
                weight: Vec3::splat(w).into(),
                a: Box::new(diffuse(0.2, false)),
                b: Box::new(diffuse(0.8, false)),
            },
            two_sided: false,
            perturb: None,
        };
        let imgs = iterations(&point_lit_sphere(bsdf, 32), 6, 0.05, 100_000, Kernel::Box);
        check(
            &format!("blend w = {w}"),
            stat(&imgs, |i| image_mean(i, 1)),
            want,
            0.003,
        );
    }
}

#[test]
fn a_blend_of_a_mirror_and_a_diffuse_is_linear_in_its_weight() {
    // blendbsdf(w, diffuse a, mirror) on the sphere under a constant sky L:
    // the diffuse part returns a L (as above) and the mirror part L itself,
    // so L_o = (1 − w) a L + w L. Mitsuba 3.9.1's blendbsdf is not linear
    // in w when one lobe is a delta (its sample divides a mirror sample by
    // w + (1 − w) pdf_diffuse, a probability plus a density): README,
    // "Real Mitsuba 3 scenes".
    let (albedo, l) = (0.6f32, vec3(1.0, 0.5, 0.25));
    for w in [0.3f32, 0.7] {
        let bsdf = Bsdf {
            kind: BsdfKind::Blend {
                weight: Vec3::splat(w).into(),
                a: Box::new(diffuse(albedo, false)),
                b: Box::new(mirror()),
            },
            two_sided: false,
            perturb: None,
        };
        let scene = sphere_under_sky(bsdf, l, [0.0; 3], 24, PathLimits::default());
        let imgs = iterations(&scene, 8, 0.03, 500_000, Kernel::Box);
        let mix = ((1.0 - w) * albedo + w) as f64;
        let want = [l.x, l.y, l.z].map(|v| mix * v as f64);
        check_rgb(
            &format!("blend w = {w} under a constant sky"),
            &imgs,
            want,
            0.004,
        );
    }
}

#[test]
fn a_half_transparent_mask_lets_half_the_light_out() {
    // mask(opacity 0.5, diffuse 1): from inside, half the hits pass through
    // the wall and leave the sphere, the others reflect with albedo 1, so
    // the wall has albedo 0.5 and L = 1 as above (eye paths and photons
    // alike; photons deposit whether they pass or not).
    let bsdf = Bsdf {
        kind: BsdfKind::Mask {
            opacity: Vec3::splat(0.5).into(),
            inner: Box::new(diffuse(1.0, false)),
        },
        two_sided: false,
        perturb: None,
    };
    let imgs = iterations(&point_lit_sphere(bsdf, 32), 6, 0.05, 100_000, Kernel::Box);
    check("mask 0.5", stat(&imgs, |i| image_mean(i, 1)), 1.0, 0.003);
}

/// A half transparent wall lets a sky outside in: inside the sphere of
/// `point_lit_sphere` with a white diffuse wall that passes half the light,
/// under a constant sky of 1, the wall's radiance is
/// `L = 0.5 L_sky + 0.5 (1 + L)`, so L = 2. The wall as a mask (opacity
/// 0.5) and as a blend of `null` and the diffuse (weight 0.5) alike: a
/// chosen `null` passes the path on. (It was absorbed while the null check
/// came before the blend's choice, which reads L = 1: the sky unseen.)
#[test]
fn a_mask_and_a_blend_with_null_let_the_sky_in() {
    let null = Bsdf {
        kind: BsdfKind::Null,
        two_sided: false,
        perturb: None,
    };
    let walls = [
        BsdfKind::Mask {
            opacity: Vec3::splat(0.5).into(),
            inner: Box::new(diffuse(1.0, false)),
        },
        BsdfKind::Blend {
            weight: Vec3::splat(0.5).into(),
            a: Box::new(null),
            b: Box::new(diffuse(1.0, false)),
        },
    ];
    for kind in walls {
        let name = format!("{kind:?}").chars().take(5).collect::<String>();
        let bsdf = Bsdf {
            kind,
            two_sided: false,
            perturb: None,
        };
        let mut scene = point_lit_sphere(bsdf, 32);
        scene.lights.push(Light::Constant {
            radiance: Vec3::ONE,
        });
        let imgs = iterations(&scene, 6, 0.05, 200_000, Kernel::Box);
        check(
            &format!("{name} under a sky"),
            stat(&imgs, |i| image_mean(i, 1)),
            2.0,
            0.01,
        );
    }
}

#[test]
fn a_mirror_shows_the_environment_from_max_depth_two() {
    // A perfect mirror sphere (Fresnel 1) filling the view under a constant
    // environment L: each eye ray reflects once and escapes, so the image
    // is L exactly when max_depth allows the escaped second segment
    // (Mitsuba's path counts it like one ending on an emitter), and black
    // at max_depth 1, where only emitters seen directly count.
    let l = vec3(0.3, 0.6, 0.9);
    let scene = |max_depth| {
        let limits = PathLimits {
            max_depth: Some(max_depth),
            rr_depth: 5,
        };
        sphere_under_sky(mirror(), l, [0.0; 3], 16, limits)
    };
    for (depth, want) in [(1, [0.0; 3]), (2, [l.x, l.y, l.z]), (5, [l.x, l.y, l.z])] {
        let img = &iterations(&scene(depth), 1, 0.03, 1000, Kernel::Box)[0];
        for y in 0..16 {
            for x in 0..16 {
                let got = img.pixel(x, y);
                assert!(
                    (0..3).all(|c| (got[c] - want[c]).abs() <= 1e-6),
                    "max_depth {depth}, pixel ({x}, {y}): {got:?} vs {want:?}"
                );
            }
        }
    }
}

#[test]
fn a_spot_projects_its_texture() {
    // Mitsuba's spot with a projected `texture` (src/emitters/spot.cpp):
    // in the spot's local direction d the intensity is I t(uv), uv = 0.5 +
    // 0.5 (d.x, d.y) / (d.z tan(cutoff)), so a plane at distance h has
    // L(x) = (a/π) I t(uv) cos θ / r². Here a checkerboard (0.2 and 1 in
    // 2x2 squares of the uv square) from a spot at h = 1 looking down,
    // its beam width equal to its 60° cutoff (no falloff inside).
    let (h, intensity, albedo) = (1.0f32, 2.0f32, 0.7f32);
    let cutoff = 60f32.to_radians();
    let plane = ground_plane();
    let texture = Texture::Checkerboard {
        color0: Vec3::splat(0.2),
        color1: Vec3::ONE,
        to_uv: ppm_drive::scene::texture::UvTransform::IDENTITY,
    };
    let spot_to_world =
        Transform::look_at([0.0, 0.0, h as f64], [0.0; 3], [0.0, 1.0, 0.0]).unwrap();
    let scene = Scene {
        camera: camera(
            Transform::look_at([0.0, 0.0, 3.0], [0.0; 3], [0.0, 1.0, 0.0]).unwrap(),
            60.0,
            32,
        ),
        shapes: vec![Shape {
            geometry: Geometry::Mesh(plane),
            bsdf: diffuse(albedo, false),
            emission: None,
            flip_normals: false,
            interior: None,
            exterior: None,
            origin: "t".into(),
        }],
        lights: vec![Light::Spot {
            to_world: spot_to_world,
            intensity: Vec3::splat(intensity),
            cutoff_angle: cutoff,
            beam_width: cutoff,
            texture: Some(texture.clone()),
        }],
        limits: PathLimits::default(),
        media: vec![],
        camera_medium: None,
        warnings: vec![],
    };
    let world = World::new(&scene).unwrap();
    // The spot's local frame: Mitsuba's lookat (local z towards the target).
    let axes = [
        vec3(1.0, 0.0, 0.0),
        vec3(0.0, 1.0, 0.0),
        vec3(0.0, 0.0, 1.0),
    ]
    .map(|a| spot_to_world.vector(a).normalize());
    let analytic = |x: usize, y: usize| {
        let ray = world.camera.ray(x as f32 + 0.5, y as f32 + 0.5, (0.5, 0.5));
        let p = ray.o + ray.d * (-ray.o.z / ray.d.z);
        let d = p - vec3(0.0, 0.0, h);
        let r2 = d.dot(d);
        let l = vec3(d.dot(axes[0]), d.dot(axes[1]), d.dot(axes[2])) / r2.sqrt();
        if l.z <= cutoff.cos() {
            return 0.0;
        }
        let k = 0.5 / (l.z * cutoff.tan());
        let t = texture.eval((0.5 + k * l.x, 0.5 + k * l.y)).x;
        (albedo / std::f32::consts::PI * intensity * t * l.z / r2) as f64
    };
    let mut want = 0.0;
    for y in 0..32 {
        for x in 0..32 {
            want += analytic(x, y) / 1024.0;
        }
    }
    let imgs = iterations(&scene, 8, 0.02, 400_000, Kernel::Box);
    check(
        "textured spot",
        stat(&imgs, |i| image_mean(i, 0)),
        want,
        0.01,
    );
    // The squares are there: the texture is not averaged away.
    let (bright, dark) = (analytic(12, 12), analytic(19, 12));
    assert!(
        (bright - dark).abs() > 0.5 * bright.max(dark),
        "{bright} {dark}"
    );
    let pixel = |x, y| imgs.iter().map(|i| i.pixel(x, y)[0] as f64).sum::<f64>() / 8.0;
    for (x, y) in [(12, 12), (19, 12), (12, 19), (19, 19)] {
        let (got, want) = (pixel(x, y), analytic(x, y));
        assert!(
            (got - want).abs() < 0.15 * want.max(0.05),
            "pixel ({x}, {y}): {got} vs {want}"
        );
    }
}

/// Inside a closed cube whose walls (albedo 0.5) all emit L_e = 1, L = 2
/// everywhere, up to the walls and into the corners (a furnace with
/// edges). Eq. 1 at a fixed radius darkens every point within the radius of
/// a wall (by up to 1/2 at a wall, 3/4 in a corner); `--boundary-rays`
/// removes that. Pixel averages over 8 iterations, in 4x4 blocks.
#[test]
fn boundary_rays_remove_the_darkening_of_corners_in_a_furnace_cube() {
    let xml = r#"<scene version="3.0.0">
      <sensor type="perspective"><float name="fov" value="60"/>
        <transform name="to_world"><lookat origin="-0.2,-0.2,-0.2" target="1,1,1" up="0,1,0"/></transform>
        <film type="hdrfilm"><integer name="width" value="48"/><integer name="height" value="48"/></film></sensor>
      <shape type="cube"><boolean name="flip_normals" value="true"/>
        <bsdf type="diffuse"><rgb name="reflectance" value="0.5"/></bsdf>
        <emitter type="area"><rgb name="radiance" value="1"/></emitter></shape></scene>"#;
    let scene = load_scene_str(xml, "corner.xml", std::path::Path::new("."), &[]).unwrap();
    let blocks = |rays: u32, kernel: Kernel| {
        let mut world = World::new(&scene).unwrap();
        world.boundary_rays = rays;
        let images: Vec<Image> = (1..=8)
            .map(|i| {
                let p = IterationParams {
                    radius: 0.15,
                    radius3: 0.15,
                    seed: ppm_drive::seed::iteration_seed(3, i),
                    photons: 100_000,
                    kernel,
                    cancelled: &|| false,
                    radii: Radii::Global,
                    eye: EyeSampler::Stratified {
                        master: 3,
                        index: i,
                    },
                    eye_samples: None,
                };
                render(&world, &p).unwrap().0
            })
            .collect();
        let (mean, se) = stat(&images, |i| image_mean(i, 1));
        let mut block = vec![0.0f64; 144];
        for img in &images {
            for (k, px) in img.data.chunks(3).enumerate() {
                let (x, y) = (k % 48, k / 48);
                block[(y / 4) * 12 + x / 4] += px[1] as f64 / (16.0 * 8.0);
            }
        }
        let lowest = block.iter().cloned().fold(f64::INFINITY, f64::min);
        (mean, se, lowest)
    };
    for kernel in [Kernel::Box, Kernel::Epanechnikov] {
        let (mean, se, lowest) = blocks(0, kernel);
        // The bias the correction is for: measured 1.958 mean, 1.70 lowest block.
        assert!(
            mean < 2.0 - 4.0 * se - 0.02,
            "{kernel} uncorrected mean {mean}"
        );
        assert!(lowest < 1.8, "{kernel} uncorrected lowest block {lowest}");
        for rays in [4, 8] {
            let (mean, se, lowest) = blocks(rays, kernel);
            check(
                &format!("corners {kernel} rays {rays}"),
                (mean, se),
                2.0,
                0.005,
            );
            // Measured 1.973 (box) and 1.967 (epanechnikov) with 4 to 16 rays.
            assert!(lowest > 1.94, "{kernel} rays {rays}: lowest block {lowest}");
        }
    }
}

/// `--emission-samples`: a lamp (L_e = 1) whose edges cut through pixels,
/// on black, seen head-on through a 90° pinhole (centred, so the image's
/// orientation does not matter), so a pixel's value is the share of it the
/// lamp covers and the image's mean is the lamp's share of the image
/// plane, (0.8346 · 0.68) / 4. The pixels the lamp's edges cross
/// are chosen for emission-only paths, those well inside and outside are
/// not; with 7 of them per eye sample the average still converges to the
/// analytic mean (with either eye sampler), and an iteration's noise at
/// the edges falls by about the 8 times more samples (asserted: 4).
#[test]
fn emission_samples_converge_to_the_lamps_coverage_with_less_noise() {
    let xml = r#"<scene version="3.0.0">
      <sensor type="perspective"><float name="fov" value="90"/>
        <transform name="to_world"><lookat origin="0,0,0" target="0,0,1" up="0,1,0"/></transform>
        <sampler type="independent"><integer name="sample_count" value="2"/></sampler>
        <film type="hdrfilm"><integer name="width" value="32"/><integer name="height" value="32"/></film></sensor>
      <shape type="rectangle"><boolean name="flip_normals" value="true"/>
        <transform name="to_world"><scale x="0.4173" y="0.34"/><translate z="1"/></transform>
        <bsdf type="diffuse"><rgb name="reflectance" value="0"/></bsdf>
        <emitter type="area"><rgb name="radiance" value="1"/></emitter></shape></scene>"#;
    let scene = load_scene_str(xml, "lamp.xml", std::path::Path::new("."), &[]).unwrap();
    let want = (2.0 * 0.4173) * (2.0 * 0.34) / 4.0;
    let render_k = |k: u32, eye: &dyn Fn(u64) -> EyeSampler| {
        let mut world = World::new(&scene).unwrap();
        world.emission_samples = k;
        let images: Vec<Image> = (1..=64)
            .map(|i| {
                let p = IterationParams {
                    radius: 0.05,
                    radius3: 0.05,
                    seed: ppm_drive::seed::iteration_seed(5, i),
                    photons: 1000,
                    kernel: Kernel::Box,
                    cancelled: &|| false,
                    radii: Radii::Global,
                    eye: eye(i),
                    eye_samples: None,
                };
                render(&world, &p).unwrap().0
            })
            .collect();
        (world, images)
    };
    // The pixels the lamp's edges cross: x = 16 (1 ± 0.4173), y = 16 (1 ± 0.34).
    let (xs, ys) = ([9, 22], [10, 21]);
    let crossed = |x: usize, y: usize| {
        let (x_in, y_in) = ((xs[0]..=xs[1]).contains(&x), (ys[0]..=ys[1]).contains(&y));
        (xs.contains(&x) && y_in) || (ys.contains(&y) && x_in)
    };
    let sobol = |i| EyeSampler::Stratified {
        master: 5,
        index: i,
    };
    let iid = |_| EyeSampler::Independent;
    let (world, images) = render_k(7, &sobol);
    let chosen = world.emission_pixels();
    for (x, y) in [(16, 16), (14, 18), (1, 1), (30, 3), (30, 30)] {
        assert!(!chosen[y * 32 + x], "({x}, {y})");
    }
    for y in 0..32 {
        for x in 0..32 {
            if crossed(x, y) {
                assert!(chosen[y * 32 + x], "({x}, {y})");
            }
        }
    }
    let count = chosen.iter().filter(|&&c| c).count();
    assert!(count < 400, "{count} of 1024 pixels chosen");
    check(
        "lamp sobol k 7",
        stat(&images, |i| image_mean(i, 1)),
        want,
        0.0,
    );
    // Each iteration's variance at the pixels the vertical edges cross.
    let edge_variance = |images: &[Image]| {
        let n = images.len() as f64;
        let mut total = 0.0;
        for y in ys[0] + 1..ys[1] {
            for x in xs {
                let v: Vec<f64> = images
                    .iter()
                    .map(|i| i.data[(y * 32 + x) * 3 + 1] as f64)
                    .collect();
                let m = v.iter().sum::<f64>() / n;
                total += v.iter().map(|a| (a - m).powi(2)).sum::<f64>() / (n - 1.0);
            }
        }
        total
    };
    let (_, plain) = render_k(0, &iid);
    let (_, more) = render_k(7, &iid);
    check(
        "lamp independent k 0",
        stat(&plain, |i| image_mean(i, 1)),
        want,
        0.0,
    );
    check(
        "lamp independent k 7",
        stat(&more, |i| image_mean(i, 1)),
        want,
        0.0,
    );
    let (a, b) = (edge_variance(&plain), edge_variance(&more));
    eprintln!("edge variance {b} with 7 emission samples, {a} without; chosen {count}");
    assert!(
        b < a / 4.0,
        "edge variance {b} with 7 emission samples, {a} without"
    );
}
