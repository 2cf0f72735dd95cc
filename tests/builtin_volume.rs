//! The built-in photon mapper in participating media against closed forms
//! (paper Sec. 4.2): an albedo-1 medium in a furnace, single scattering
//! from a point light, and transmittance through an absorbing slab. The
//! scenes are Mitsuba 3 XML, so the loader's reading of media is checked
//! with them. Checks as in `builtin_analytic.rs`: the average of K
//! iterations within 4 standard errors plus a stated bias allowance.

mod common;

use common::{check, image_mean, iterations_local, iterations3, stat};
use ppm_drive::image::Image;
use ppm_drive::kernel::Kernel;
use ppm_drive::math::vec3;
use ppm_drive::render::world::World;
use ppm_drive::render::{LocalRadii, Radii, Reference};
use ppm_drive::scene::{Scene, load_scene_str};
use std::f64::consts::PI;
use std::path::Path;

fn scene(body: &str) -> Scene {
    let xml = format!(r#"<scene version="3.0.0">{body}</scene>"#);
    load_scene_str(&xml, "test.xml", Path::new("."), &[]).unwrap()
}

/// A 32x32 perspective sensor at `origin` looking at `target`, with
/// `extra` inside it (a medium reference).
fn sensor(origin: &str, target: &str, fov: f64, extra: &str) -> String {
    format!(
        r#"<sensor type="perspective"><float name="fov" value="{fov}"/>
             <transform name="to_world"><lookat origin="{origin}" target="{target}" up="0, 1, 0"/></transform>
             <film type="hdrfilm"><integer name="width" value="32"/><integer name="height" value="32"/></film>
             {extra}</sensor>"#
    )
}

/// Walls of albedo 0.5 emitting 0.5 around a non-absorbing medium of
/// phase function `phase`: every path ends on a wall, so L = 0.5 / (1 −
/// 0.5) = 1 everywhere, in the medium as on the walls. The sphere's normals
/// point inwards, so its "exterior" (the side the normals point to) is the
/// inside.
fn furnace(phase: &str) -> Scene {
    let s = scene(&format!(
        r#"<medium type="homogeneous" id="m"><float name="sigma_t" value="1.2"/>
             <float name="albedo" value="1"/>{phase}</medium>
           {}
           <shape type="sphere"><float name="radius" value="1.5"/><boolean name="flip_normals" value="true"/>
             <bsdf type="diffuse"><float name="reflectance" value="0.5"/></bsdf>
             <emitter type="area"><float name="radiance" value="0.5"/></emitter>
             <ref name="exterior" id="m"/></shape>"#,
        sensor("0.1, 0, 0", "0, 0.3, 1", 70.0, r#"<ref id="m"/>"#)
    ));
    assert_eq!(s.camera_medium, Some(0));
    s
}

#[test]
fn an_albedo_one_medium_in_a_furnace_conserves_energy() {
    for (phase, kernel) in [
        (r#"<phase type="isotropic"/>"#, Kernel::Box),
        (
            r#"<phase type="hg"><float name="g" value="0.6"/></phase>"#,
            Kernel::Epanechnikov,
        ),
    ] {
        let s = furnace(phase);
        let imgs = iterations3(&s, 8, (0.05, 0.1), 300_000, kernel);
        // Points within 0.1 of the wall lose the part of the kernel beyond
        // it (about 1 % of the image without the boundary rays, which
        // restore it: measured 1.001 and 0.999 with them).
        check(
            &format!("furnace {kernel}"),
            stat(&imgs, |i| image_mean(i, 1)),
            1.0,
            0.01,
        );
    }
}

/// Local reference radii (Sec. 4.3) in the furnace: the distance to the
/// 8th nearest volume photon (the 8th nearest surface photon on the
/// walls), and the pixel footprint (here about 2.5 pixel widths, as the
/// radius is clamped to [0.02, 0.5] and shrunk by 0.8), keep L = 1. With
/// k = 8, counting the k-th photon on the kernel's edge would make the
/// volume estimate k / (k − 1) = 14 % too bright; the 3-D boundary rays
/// restore the walls' share (see the test above).
#[test]
fn local_radii_in_a_furnace_conserve_energy() {
    let s = furnace(r#"<phase type="isotropic"/>"#);
    for reference in [
        Reference::Knn { k: 8 },
        Reference::Footprint { pixels: 2.5 },
    ] {
        let local = Radii::Local(LocalRadii {
            reference,
            min: 0.02,
            max: 0.5,
            shrink: 0.8,
            shrink3: 0.8,
        });
        let imgs = iterations_local(&s, 8, (0.05, 0.1), 300_000, Kernel::Box, |_| local);
        check(
            &format!("furnace {reference:?}"),
            stat(&imgs, |i| image_mean(i, 1)),
            1.0,
            0.01,
        );
    }
}

/// `∫_0^∞ f` for a decaying `f`, by the midpoint rule on a graded grid.
fn integral(f: impl Fn(f64) -> f64, t_max: f64) -> f64 {
    let n = 20_000;
    let h = t_max / n as f64;
    (0..n).map(|i| f((i as f64 + 0.5) * h) * h).sum()
}

#[test]
fn single_scattering_from_a_point_light_matches_the_line_integral() {
    // max_depth 2 keeps exactly one scattering (eye → medium → light) and
    // the walls are black: along an eye ray, L = ∫ T(t) σs p(θ) I T(d)/d² dt
    // with d the distance from the scattering point to the light. HG with
    // g = 0.5 checks the phase function's orientation (forward scattering
    // toward the camera, which looks towards the light).
    let (sigma_t, albedo, g, intensity) = (0.4f64, 0.8f64, 0.5f64, 3.0f64);
    let light = vec3(1.0, 0.0, 2.0);
    let s = scene(&format!(
        r#"<integrator type="volpath"><integer name="max_depth" value="2"/></integrator>
           <medium type="homogeneous" id="m"><float name="sigma_t" value="{sigma_t}"/>
             <float name="albedo" value="{albedo}"/><phase type="hg"><float name="g" value="{g}"/></phase></medium>
           {}
           <shape type="sphere"><float name="radius" value="30"/><bsdf type="diffuse"><float name="reflectance" value="0"/></bsdf>
             <ref name="interior" id="m"/></shape>
           <emitter type="point"><point name="position" x="{}" y="{}" z="{}"/><float name="intensity" value="{intensity}"/></emitter>"#,
        sensor("0, 0, 0", "0, 0, 1", 30.0, r#"<ref id="m"/>"#),
        light.x,
        light.y,
        light.z
    ));
    let imgs = iterations3(&s, 16, (0.05, 0.08), 400_000, Kernel::Box);
    let world = World::new(&s).unwrap();
    let cam = &world.camera;
    // The analytic radiance of the ray through film position (x, y).
    let radiance = |x: f32, y: f32| {
        let ray = cam.ray(x, y, (0.5, 0.5));
        let (o, d) = (ray.o, ray.d);
        integral(
            |t| {
                let p = o + d * t as f32;
                let to_light = light - p;
                let dist = to_light.length() as f64;
                // Mitsuba's convention: wi towards the light, wo towards the eye.
                let cos = (-d).dot(to_light / dist as f32) as f64;
                let phase = (1.0 - g * g) / (4.0 * PI * (1.0 + g * g + 2.0 * g * cos).powf(1.5));
                (-sigma_t * t).exp()
                    * sigma_t
                    * albedo
                    * phase
                    * intensity
                    * (-sigma_t * dist).exp()
                    / (dist * dist)
            },
            29.0,
        )
    };
    // Whole 8x8 blocks of pixels, each against the mean of 4x4 samples of
    // its pixels (the rays pass the light no closer than ~0.45, where the
    // 0.08 kernel's blur of the 1/d² peak, r²/(5 d²), is under 1 %).
    for (bx, by) in [(0, 0), (8, 12), (16, 16), (24, 8), (24, 24)] {
        let block = |img: &Image| {
            let mut sum = 0.0;
            for y in by..by + 8 {
                for x in bx..bx + 8 {
                    sum += img.data[3 * (y * 32 + x) + 1] as f64;
                }
            }
            sum / 64.0
        };
        let mut want = 0.0;
        for y in by..by + 8 {
            for x in bx..bx + 8 {
                for (sx, sy) in (0..16).map(|k| (k % 4, k / 4)) {
                    let fx = x as f32 + (sx as f32 + 0.5) / 4.0;
                    let fy = y as f32 + (sy as f32 + 0.5) / 4.0;
                    want += radiance(fx, fy) / (64.0 * 16.0);
                }
            }
        }
        check(
            &format!("single scattering block ({bx}, {by})"),
            stat(&imgs, block),
            want,
            0.015,
        );
    }
}

#[test]
fn an_absorbing_slab_transmits_exp_of_minus_its_optical_depth() {
    // An emitting plane (radiance 1) seen through a slab 1.5 thick of a
    // purely absorbing, chromatic medium bounded by a null cube: each
    // channel is exp(−σ_c · 1.5), whatever channel the distance sampling
    // picks (spectral MIS).
    let s = scene(&format!(
        r#"<medium type="homogeneous" id="m"><rgb name="sigma_t" value="0.2, 0.5, 1"/>
             <float name="scale" value="2"/><float name="albedo" value="0"/></medium>
           {}
           <shape type="cube"><transform name="to_world"><scale x="10" y="10" z="0.75"/></transform>
             <bsdf type="null"/><ref name="interior" id="m"/></shape>
           <shape type="rectangle"><transform name="to_world"><scale x="20" y="20"/><translate z="-3"/></transform>
             <bsdf type="diffuse"><float name="reflectance" value="0"/></bsdf>
             <emitter type="area"><float name="radiance" value="1"/></emitter></shape>"#,
        sensor("0, 0, 4", "0, 0, 0", 20.0, "")
    ));
    // Eye rays cross the slab obliquely: the optical depth is 1.5 / cos θ;
    // the expected image mean is the average over the pixels' rays.
    let world = World::new(&s).unwrap();
    let cam = &world.camera;
    let mut want = [0.0f64; 3];
    for y in 0..32 {
        for x in 0..32 {
            let d = cam.ray(x as f32 + 0.5, y as f32 + 0.5, (0.5, 0.5)).d;
            let path = 1.5 / (-d.z) as f64;
            for (c, sigma) in [0.4, 1.0, 2.0].into_iter().enumerate() {
                want[c] += (-sigma * path).exp() / 1024.0;
            }
        }
    }
    let imgs = iterations3(&s, 8, (0.05, 0.05), 10_000, Kernel::Box);
    for (c, w) in want.into_iter().enumerate() {
        check(
            &format!("slab channel {c}"),
            stat(&imgs, |i| image_mean(i, c)),
            w,
            0.005,
        );
    }
    // Not a degenerate test: the channels differ by a factor of e^-0.9 and more.
    assert!(want[0] > 1.5 * want[1] && want[1] > 2.0 * want[2]);
}

#[test]
fn bad_media_are_exit_2_with_a_message_and_no_output() {
    let d = tempfile::tempdir().unwrap();
    let base = |medium: &str| {
        format!(
            r#"<scene version="3.0.0">{}
               <shape type="sphere"><bsdf type="null"/>{medium}</shape>
               <emitter type="point"><point name="position" x="0" y="0" z="3"/></emitter></scene>"#,
            sensor("0, 0, 5", "0, 0, 0", 40.0, "")
        )
    };
    let hom = |inner: &str| {
        base(&format!(
            r#"<medium type="homogeneous" name="interior">{inner}</medium>"#
        ))
    };
    let cases = [
        (
            base(r#"<medium type="heterogeneous" name="interior"/>"#),
            "unsupported medium type 'heterogeneous'",
        ),
        (hom(r#"<phase type="rayleigh"/>"#), "rayleigh"),
        (hom(r#"<float name="sigma_t" value="-1"/>"#), "sigma_t"),
        (hom(r#"<float name="albedo" value="1.5"/>"#), "albedo"),
        (
            hom(r#"<phase type="hg"><float name="g" value="1"/></phase>"#),
            "g",
        ),
    ];
    for (xml, says) in cases {
        let scene = d.path().join("bad.xml");
        std::fs::write(&scene, &xml).unwrap();
        let out = d.path().join("out.exr");
        let o = std::process::Command::new(env!("CARGO_BIN_EXE_ppm-drive"))
            .args([
                "render",
                scene.to_str().unwrap(),
                "-n",
                "1",
                "-m",
                "1000",
                "-o",
            ])
            .arg(&out)
            .output()
            .unwrap();
        let e = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(2), "{says}: {e}");
        assert!(e.contains("bad.xml:") && e.contains(says), "{says}: {e}");
        assert!(!out.exists());
    }
}

#[test]
fn a_null_boundary_is_not_a_bounce() {
    // As in Mitsuba's volpath (which counts only non-null BSDF events): at
    // max_depth 1 an emitter seen through a null cube (with a clear medium
    // inside) is still seen, radiance 1 in every pixel.
    let s = scene(&format!(
        r#"<integrator type="volpath"><integer name="max_depth" value="1"/></integrator>
           <medium type="homogeneous" id="m"><float name="sigma_t" value="0"/></medium>
           {}
           <shape type="cube"><bsdf type="null"/><ref name="interior" id="m"/></shape>
           <shape type="rectangle"><transform name="to_world"><scale x="20" y="20"/><translate z="-3"/></transform>
             <bsdf type="diffuse"><float name="reflectance" value="0"/></bsdf>
             <emitter type="area"><float name="radiance" value="1"/></emitter></shape>"#,
        sensor("0, 0, 4", "0, 0, 0", 20.0, "")
    ));
    let imgs = iterations3(&s, 1, (0.05, 0.05), 1000, Kernel::Box);
    assert!(
        imgs[0].data.iter().all(|&v| v == 1.0),
        "{:?}",
        &imgs[0].data[..6]
    );
}
