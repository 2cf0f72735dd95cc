//! Numerical stress: the built-in renderer at scene scales from 1e-3 to 1e4
//! and at small radii, where f32 coordinates run out, and the averaging
//! over a million iterations and over a dynamic range of 1e12 in one frame.
//! Where precision runs out the program must say so before rendering.

mod common;

use common::{camera, check, diffuse, image_mean, iterations, sphere_shape, stat};
use ppm_drive::accum::Accumulator;
use ppm_drive::backend::Backend;
use ppm_drive::backend::builtin::BuiltinBackend;
use ppm_drive::image::Image;
use ppm_drive::kernel::Kernel;
use ppm_drive::math::{Transform, Vec3};
use ppm_drive::scene::{Light, PathLimits, Scene};

const SCALES: [f64; 3] = [1e-3, 1.0, 1e4];

/// Inside a diffuse sphere (albedo 0.5) of radius `s` with a point light
/// of intensity π s² at its centre: radiance 1 at every scale.
fn sphere(s: f64) -> Scene {
    scaled_clip(
        Scene {
            camera: camera(
                Transform::look_at([0.0; 3], [0.3, 0.2, 1.0], [0.0, 1.0, 0.0]).unwrap(),
                90.0,
                24,
            ),
            shapes: vec![sphere_shape(s as f32, diffuse(0.5, false), None)],
            lights: vec![Light::Point {
                position: Vec3::ZERO,
                intensity: Vec3::splat((std::f64::consts::PI * s * s) as f32),
            }],
            limits: PathLimits::default(),
            media: vec![],
            camera_medium: None,
            warnings: vec![],
        },
        s,
    )
}

/// The camera's near clip at the scene's scale.
fn scaled_clip(mut scene: Scene, s: f64) -> Scene {
    scene.camera.near_clip = (1e-3 * s) as f32;
    scene
}

/// An emitting sphere (L_e = 1) of albedo 0.8 and radius 1.5 s, seen from
/// inside: radiance L_e / (1 - a) = 5 at every scale.
fn furnace(s: f64) -> Scene {
    let o = 0.1 * s;
    scaled_clip(
        Scene {
            camera: camera(
                Transform::look_at([o, 0.0, 0.0], [o, s, 0.3 * s], [0.0, 0.0, 1.0]).unwrap(),
                70.0,
                24,
            ),
            shapes: vec![sphere_shape(
                (1.5 * s) as f32,
                diffuse(0.8, false),
                Some(Vec3::ONE),
            )],
            lights: vec![],
            limits: PathLimits::default(),
            media: vec![],
            camera_medium: None,
            warnings: vec![],
        },
        s,
    )
}

#[test]
fn energy_is_conserved_at_every_scale_and_radius() {
    for s in SCALES {
        // Radii from 5 % of the scene down to 0.5 % of it.
        for r in [0.05, 0.005] {
            let imgs = iterations(&sphere(s), 6, r * s, 60_000, Kernel::Box);
            check(
                &format!("sphere, scale {s:e}, radius {r}"),
                stat(&imgs, |i| image_mean(i, 1)),
                1.0,
                0.004,
            );
            let imgs = iterations(&furnace(s), 6, r * s, 60_000, Kernel::Epanechnikov);
            check(
                &format!("furnace, scale {s:e}, radius {r}"),
                stat(&imgs, |i| image_mean(i, 0)),
                5.0,
                0.004,
            );
        }
    }
}

/// Below 128 f32 ulps of the scene's coordinates a radius is refused before
/// rendering, at every scale; above the scene's size it is warned about.
#[test]
fn radii_the_coordinates_cannot_resolve_are_refused_before_rendering() {
    for s in SCALES {
        let b = BuiltinBackend::from_scene(sphere(s), None).unwrap();
        assert!(b.check_radius(1e-3 * s).unwrap().is_empty(), "scale {s}");
        let e = b.check_radius(1e-7 * s).unwrap_err();
        assert!(
            e.contains("below what the renderer's f32 coordinates resolve"),
            "scale {s}: {e}"
        );
        let w = b.check_radius(10.0 * s).unwrap();
        assert!(
            w.len() == 1 && w[0].contains("bounding radius"),
            "scale {s}: {w:?}"
        );
    }
}

#[test]
fn a_million_iterations_of_a_constant_image_average_exactly() {
    let img = Image::from_fn(4, 4, |x, y| [0.1 + x as f32, 1.0 / 3.0, 7.0e-3 * y as f32]);
    let mut acc = Accumulator::new(4, 4);
    for _ in 0..1_000_000 {
        acc.add(&img);
    }
    assert_eq!(acc.count, 1_000_000);
    let mean = acc.mean();
    for (m, v) in mean.data.iter().zip(&img.data) {
        assert!((m - v).abs() as f64 <= 1e-12 * v.abs() as f64, "{m} vs {v}");
    }
    assert!(
        acc.std_error().data.iter().all(|&e| e.abs() < 1e-12),
        "no spread"
    );
}

#[test]
fn values_from_1e_minus_6_to_1e6_in_one_frame_average_without_loss() {
    // Pixel p holds 10^(k) for k from -6 to 6, times a per-iteration factor.
    let n = 1000u32;
    let frame = |i: u32| {
        Image::from_fn(13, 1, |x, _| {
            let v = 10f32.powi(x as i32 - 6) * (1.0 + 1e-3 * i as f32);
            [v, v, v]
        })
    };
    let mut acc = Accumulator::new(13, 1);
    let mut exact = [0f64; 13];
    for i in 0..n {
        let f = frame(i);
        acc.add(&f);
        for (x, e) in exact.iter_mut().enumerate() {
            *e += f.pixel(x, 0)[0] as f64;
        }
    }
    let mean = acc.mean();
    for (x, e) in exact.iter().enumerate() {
        let want = (e / n as f64) as f32;
        assert_eq!(
            mean.pixel(x, 0)[0],
            want,
            "pixel {x}: the f32 of the exact f64 mean"
        );
    }
}
