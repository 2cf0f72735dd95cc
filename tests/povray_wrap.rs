//! `ppm-drive povray-wrap` with the real POV-Ray 3.7: a camera of the
//! scene's own shifted by `PPM_Shift` moves by exactly the pixels asked
//! (also one looking along its sky, where POV-Ray falls back on `right`);
//! the six photon scenes of Debian's `povray-examples` that the issue was
//! tried on wrap with nothing left to edit, render, and frame and light as
//! POV-Ray's own render of the original does; and a plain scene with media
//! photons, wrapped, agrees with POV-Ray's own many-photon render of it.
//! `harness = false`: where POV-Ray or the examples are missing the tests
//! show as `ignored (SKIPPED: ...)`, and fail under `PPM_DRIVE_NO_SKIP=1`.

mod common;

use ppm_drive::image::{Image, read_exr};
use std::path::{Path, PathBuf};
use std::process::{Command, Output, Stdio};

const BIN: &str = env!("CARGO_BIN_EXE_ppm-drive");
const EXAMPLES: &str = "/usr/share/doc/povray/examples";

fn ppm_drive(dir: &Path, args: &[&str]) -> Output {
    Command::new(BIN)
        .current_dir(dir)
        .args(args)
        .stdin(Stdio::null())
        .output()
        .unwrap()
}

fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

/// Wraps `scene` into `dir/out`, which must leave nothing to edit.
fn wrap(dir: &Path, scene: &Path, out: &str) -> String {
    let o = ppm_drive(dir, &["povray-wrap", scene.to_str().unwrap(), "-o", out]);
    let e = stderr(&o);
    assert!(o.status.success(), "povray-wrap {}: {e}", scene.display());
    assert!(!e.contains("not wrapped"), "{e}");
    e
}

/// POV-Ray's own render of `scene` (in its directory) as an EXR.
fn povray(scene: &Path, out: &Path, w: usize, h: usize) -> Image {
    let o = Command::new("povray")
        .current_dir(scene.parent().unwrap())
        .env("HOME", "")
        .args([
            format!("+I{}", scene.file_name().unwrap().to_str().unwrap()),
            format!("+O{}", out.display()),
            "+FE".into(),
            format!("+W{w}"),
            format!("+H{h}"),
            "-D".into(),
            "-V".into(),
            "-GA".into(),
            "+WT2".into(),
        ])
        .stdin(Stdio::null())
        .output()
        .unwrap();
    assert!(
        o.status.success(),
        "povray {}: {}",
        scene.display(),
        stderr(&o)
    );
    read_exr(out, None).unwrap()
}

fn mean(img: &Image) -> f64 {
    img.data.iter().map(|&v| v as f64).sum::<f64>() / img.data.len() as f64
}

/// The correlation of two images' 4x4-pixel block means (so that the
/// sub-pixel shift's antialiasing and caustic noise weigh little): near 1
/// when they frame the same view.
fn correlation(a: &Image, b: &Image) -> f64 {
    let blocks = |img: &Image| -> Vec<f64> {
        let mut out = Vec::new();
        for by in 0..img.height / 4 {
            for bx in 0..img.width / 4 {
                let mut sum = 0.0;
                for y in 4 * by..4 * by + 4 {
                    for x in 4 * bx..4 * bx + 4 {
                        let k = 3 * (y * img.width + x);
                        sum += img.data[k..k + 3].iter().map(|&v| v as f64).sum::<f64>();
                    }
                }
                out.push(sum);
            }
        }
        out
    };
    let (a, b) = (blocks(a), blocks(b));
    let m = |v: &[f64]| v.iter().sum::<f64>() / v.len() as f64;
    let (ma, mb) = (m(&a), m(&b));
    let (mut ab, mut aa, mut bb) = (0.0, 0.0, 0.0);
    for (&x, &y) in a.iter().zip(&b) {
        let (dx, dy) = (x - ma, y - mb);
        ab += dx * dy;
        aa += dx * dx;
        bb += dy * dy;
    }
    ab / (aa * bb).sqrt()
}

/// A checkered floor under a red ball, seen by a camera block of its own.
fn checker_scene(camera: &str) -> String {
    format!(
        "#version 3.7;\nglobal_settings {{ assumed_gamma 1 photons {{ spacing 0.1 }} }}\n{camera}\n\
         light_source {{ <0, 10, 0> rgb 1 }}\n\
         plane {{ y, 0 pigment {{ checker rgb 0.1 rgb 0.9 scale 0.7 }} finish {{ ambient 1 diffuse 0 }} }}\n\
         sphere {{ <0.3, 1, 0.2>, 1 pigment {{ rgb <1, 0, 0> }} finish {{ ambient 1 diffuse 0 }} }}\n"
    )
}

/// Renders the wrapped `scene.pov` in `dir` once with a fixed pixel shift.
fn shifted(dir: &Path, shift: &str, out: &str) -> Image {
    let define = format!("PPM_PixelShift={shift}");
    let o = ppm_drive(
        dir,
        &[
            "render",
            "wrapped.pov",
            "--radius",
            "0.1",
            "--photons",
            "1000",
            "--size",
            "40x30",
            "-n",
            "1",
            "-D",
            &define,
            "-o",
            out,
        ],
    );
    assert!(o.status.success(), "{}", stderr(&o));
    read_exr(&dir.join(out), None).unwrap()
}

/// The shift is exact: with PPM_PixelShift = <1, 1> the image is the
/// unshifted one moved by one pixel (the view moves right and up), to the
/// rounding of the ray directions. Checked for a camera with right and
/// angle, and for one looking straight down its sky, where POV-Ray takes
/// the axes from `right`.
fn a_shifted_camera_of_the_scenes_own_moves_by_whole_pixels() {
    for camera in [
        "camera { location <20, 5, 10> right 2*x look_at <0, -1, 0> angle 34 }",
        "camera { location <0, 18, 0> right x*image_width/image_height look_at <0, 0, 0> angle 20 }",
    ] {
        let d = tempfile::tempdir().unwrap();
        std::fs::write(d.path().join("scene.pov"), checker_scene(camera)).unwrap();
        wrap(d.path(), &d.path().join("scene.pov"), "wrapped.pov");
        let a = shifted(d.path(), "<0, 0>", "a.exr");
        let b = shifted(d.path(), "<1, 1>", "b.exr");
        let (w, h) = (a.width, a.height);
        fn px(img: &Image, x: usize, y: usize) -> &[f32] {
            let k = 3 * (y * img.width + x);
            &img.data[k..k + 3]
        }
        let (mut worst, mut moved) = (0.0f32, 0.0f32);
        for y in 0..h - 1 {
            for x in 0..w - 1 {
                // b at (x, y + 1) sees what a sees at (x + 1, y).
                for (p, q) in px(&b, x, y + 1).iter().zip(px(&a, x + 1, y)) {
                    worst = worst.max((p - q).abs());
                }
                for (p, q) in px(&b, x, y).iter().zip(px(&a, x, y)) {
                    moved = moved.max((p - q).abs());
                }
            }
        }
        assert!(worst < 1e-3, "{camera}: shifted image differs by {worst}");
        assert!(moved > 0.5, "{camera}: the shift changed nothing ({moved})");
    }
}

/// PPM_Camera with PPM_Right and PPM_Up declared frames as POV-Ray's own
/// camera with that right and up (non-square pixels): with no shift the
/// two images agree to the rounding of the ray directions.
fn ppm_camera_takes_the_right_and_up_of_a_camera() {
    let d = tempfile::tempdir().unwrap();
    let body = "light_source { <0, 10, 0> rgb 1 }\n\
                plane { y, 0 pigment { checker rgb 0.1 rgb 0.9 scale 0.7 } finish { ambient 1 diffuse 0 } }\n\
                sphere { <0.3, 1, 0.2>, 1 pigment { rgb <1, 0, 0> } finish { ambient 1 diffuse 0 } }\n";
    let own = format!(
        "#version 3.7;\nglobal_settings {{ assumed_gamma 1 }}\n\
         camera {{ location <6, 3, -5> right 2*x up y look_at <0, 0.5, 0> angle 40 }}\n{body}"
    );
    std::fs::write(d.path().join("own.pov"), own).unwrap();
    let want = povray(&d.path().join("own.pov"), &d.path().join("own.exr"), 40, 40);
    let ours = format!(
        "#version 3.7;\n#declare PPM_Right = 2*x;\n#declare PPM_Up = y;\n#declare PPM_PixelShift = <0, 0>;\n\
         #include \"ppm.inc\"\nPPM_Camera(<6, 3, -5>, <0, 0.5, 0>, 40)\n{body}"
    );
    std::fs::write(d.path().join("ours.pov"), ours).unwrap();
    let o = ppm_drive(
        d.path(),
        &[
            "render", "ours.pov", "--radius", "0.1", "--size", "40x40", "-n", "1", "-o", "ours.exr",
        ],
    );
    assert!(o.status.success(), "{}", stderr(&o));
    let got = read_exr(&d.path().join("ours.exr"), None).unwrap();
    let worst = got
        .data
        .iter()
        .zip(&want.data)
        .map(|(a, b)| (a - b).abs())
        .fold(0.0f32, f32::max);
    assert!(
        worst < 1e-3,
        "PPM_Camera with PPM_Right differs from POV-Ray's camera by {worst}"
    );
}

/// The six photon scenes of povray-examples (lights/glassthing,
/// lights/phot_met_glass, grenadine, optics, and the Radiosity_Photons
/// templates 80 and 85) wrap with nothing to edit and render two iterations
/// with photons stored; the average frames the view of POV-Ray's render of
/// the original (correlation of 4x4 block means > 0.95) and is as bright
/// within 10 %
/// (measured 0.94 to 1.01 at 128x96: the rest is the caustics' noise and the
/// media radius; the test is for a lost camera, light or target).
fn the_povray_examples_wrap_and_render_like_the_originals() {
    let scenes = [
        ("lights/glassthing.pov", "0.1"),
        ("lights/phot_met_glass.pov", "0.1"),
        ("advanced/grenadine/grenadine.pov", "0.03"),
        ("advanced/optics.pov", "0.1"),
        ("templates/Radiosity_Photons/80_Photons_scene.txt", "0.05"),
        ("templates/Radiosity_Photons/85_Photons_scene1.txt", "0.03"),
    ];
    let d = tempfile::tempdir().unwrap();
    for (scene, radius) in scenes {
        let original = PathBuf::from(EXAMPLES).join(scene);
        let name = original.file_stem().unwrap().to_str().unwrap().to_string();
        let wrapped = format!("{name}.pov");
        wrap(d.path(), &original, &wrapped);
        let (out, report) = (format!("{name}.exr"), format!("{name}.json"));
        let o = ppm_drive(
            d.path(),
            &[
                "render",
                &wrapped,
                "--radius",
                radius,
                "--photons",
                "64000",
                "--size",
                "64x48",
                "-n",
                "2",
                "-o",
                &out,
                "--report",
                &report,
            ],
        );
        let e = stderr(&o);
        assert!(o.status.success(), "{scene}: {e}");
        assert!(
            e.contains("averaged 2 iterations (0 failed"),
            "{scene}: {e}"
        );
        let r: serde_json::Value =
            serde_json::from_slice(&std::fs::read(d.path().join(&report)).unwrap()).unwrap();
        for it in r["iterations"].as_array().unwrap() {
            assert!(
                it["photons_stored"].as_u64().unwrap() > 1000,
                "{scene}: {it}"
            );
        }
        let got = read_exr(&d.path().join(&out), None).unwrap();
        let want = povray(
            &original,
            &d.path().join(format!("{name}-orig.exr")),
            64,
            48,
        );
        let (c, ratio) = (correlation(&got, &want), mean(&got) / mean(&want));
        eprintln!("{scene}: correlation {c:.3}, brightness ratio {ratio:.3}");
        assert!(c > 0.95, "{scene}: correlation {c}");
        assert!(
            (ratio - 1.0).abs() < 0.1,
            "{scene}: brightness ratio {ratio}"
        );
    }
}

/// The media fixture's fog layer: 0.4 deep over the floor (y 0 to 0.4).
const FOG_DEPTH: f64 = 0.4;

/// Sum over all pixels and channels of `img` minus that of `base`: the
/// light `img` has beyond `base`.
fn excess(img: &Image, base: &Image) -> f64 {
    assert_eq!((img.width, img.height), (base.width, base.height));
    img.data
        .iter()
        .zip(&base.data)
        .map(|(&a, &b)| a as f64 - b as f64)
        .sum()
}

/// A plain POV-Ray scene with media photons, wrapped by `ppm-drive
/// povray-wrap`, agrees with POV-Ray's own many-photon render of the
/// original. The scene (tests/fixtures/povray/lens-media.pov, written
/// without ppm.inc: its own `photons { count 20000 media 20, 1 jitter 1 }`,
/// camera, light, lens target and a `pass_through` box of fog) puts a lens
/// beam into a layer of ground fog, 0.4 deep, where only media photons are
/// photon-lit (nothing collects surface photons).
///
/// Measured: the media-photon light, the image sum minus a render without
/// media photons. That baseline is clean because no surface photon is
/// stored anywhere: POV-Ray blackens the direct light behind a photon
/// target only once some are, so the direct part (the fog lit straight
/// through the lens, the floor) is the same with and without media photons
/// and cancels exactly, for POV-Ray's render and for ours, whose camera
/// shift is fixed at zero (`PPM_PixelShift`) so that it sees the same
/// pixels. The test checks that exactness on the outer 8 pixels (the beam
/// covers rows 15-37 and columns 12-35 of 48).
///
/// Ours: K = 6 one-iteration runs of the wrapped scene (seeds 1..6) at
/// --radius3 0.05 and --photons 20000 (the scene's own count: one light,
/// one target), so every iteration has the same fixed radius; the mean of
/// their sums, and its standard error SE from their spread. POV-Ray's: the
/// original with `count 300000`, POV-Ray's adaptive gather (k-nearest, at
/// most 100 photons, automatic start radius).
///
/// Expected ratio (ours / POV-Ray's) = (1 - l) / (1 + b):
/// - l, the fixed radius' boundary loss: a photon within r of the fog's
///   top or of the floor (below which no eye ray samples the fog) has the
///   fraction (1-t)^2 (2+t) / 4, t = h/r, of its sphere outside; over a
///   uniformly lit layer of depth L that is 2 * (3/16) r / L = 3r / (8L)
///   = 4.69 % at r = 0.05. Measured with POV-Ray's fixed radius at 0.025,
///   0.05, 0.1: each doubling loses 2.4 % and 4.8 % (predicted 2.3 and
///   4.7), and 4x the photons at 0.025 changes it by 0.2 %. Allowed
///   +-0.5 % (a tenth of l) for the non-uniform beam.
/// - b, the adaptive estimate's excess: +1.0 % from k/(k-1) at k = 100,
///   0 to +1.5 % from the k-nearest radius growing into the dark around the
///   beam (both measured in the lens scene this one is based on), less
///   about 0.6 % of its own boundary loss (3R/(8L) at its k-nearest radius
///   R ~ 0.006: 5.8M media photons in the beam's 0.055 volume), +-0.5 %
///   unexplained: b in [-0.1 %, +2.4 %]. Measured here b = +1.7 % (against
///   the fixed-radius sums extrapolated to r = 0), drifting -0.4 % per 3x
///   the count (30k to 1M photons).
///
/// Bound: (1 - l - 0.005) / 1.024 - 4 SE <= ratio <= (1 - l + 0.005) /
/// 0.999 + 4 SE, i.e. 0.926 .. 0.959 (SE measured 0.03 %, so 4 SE is
/// 0.1 %). Measured 0.937. With the media radius doubled (ppm.inc before
/// it passed PPM_Radius3 with a multiplier of 0.5) the ratio is 0.892 and
/// the test fails; without media photons the driver fails the iteration
/// (no photons stored), and a loss of a few percent moves the ratio out
/// too. 10-14 s on 2 cores (27 s with the doubled radius).
fn a_wrapped_media_scene_agrees_with_povrays_many_photon_render() {
    const R3: f64 = 0.05;
    const K: u64 = 6;
    let started = std::time::Instant::now();
    let d = tempfile::tempdir().unwrap();
    let original =
        Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/fixtures/povray/lens-media.pov");
    let text = std::fs::read_to_string(&original).unwrap();
    let block = "photons { count 20000 media 20, 1 jitter 1 }";
    assert!(text.contains(block), "the fixture's photons block changed");
    let variant = |name: &str, photons: &str| -> PathBuf {
        let p = d.path().join(name);
        std::fs::write(&p, text.replace(block, photons)).unwrap();
        p
    };
    let many = variant("many.pov", "photons { count 300000 media 20, 1 jitter 1 }");
    let no_media = variant("no-media.pov", "photons { count 20000 jitter 1 }");
    wrap(d.path(), &original, "wrapped.pov");

    // Ours, two runs at a time (2 POV-Ray threads each).
    let r3 = R3.to_string();
    let run = |seed: u64| -> Image {
        let (out, report) = (format!("it{seed}.exr"), format!("it{seed}.json"));
        let seed = seed.to_string();
        let o = ppm_drive(
            d.path(),
            &[
                "render",
                "wrapped.pov",
                "--radius",
                &r3,
                "--radius3",
                &r3,
                "--photons",
                "20000",
                "-n",
                "1",
                "--seed",
                &seed,
                "--jobs",
                "1",
                "--size",
                "48x48",
                "-D",
                "PPM_PixelShift=<0, 0>",
                // The driver fails an iteration that stores more photons
                // than the per-gather cap (default 8 x --photons): ~190k
                // media photons are stored, ~1800 in a gather sphere.
                "-D",
                "PPM_GatherMax=1e6",
                "-o",
                &out,
                "--report",
                &report,
            ],
        );
        let e = stderr(&o);
        assert!(
            o.status.success() && e.contains("averaged 1 iteration (0 failed"),
            "{e}"
        );
        let r: serde_json::Value =
            serde_json::from_slice(&std::fs::read(d.path().join(&report)).unwrap()).unwrap();
        let stored = r["iterations"][0]["photons_stored"].as_u64().unwrap();
        assert!(stored > 100_000, "media photons stored: {stored}");
        read_exr(&d.path().join(&out), None).unwrap()
    };
    let mut ours: Vec<Image> = Vec::new();
    for pair in (1..=K).collect::<Vec<_>>().chunks(2) {
        let imgs: Vec<Image> = std::thread::scope(|s| {
            let hs: Vec<_> = pair.iter().map(|&k| s.spawn(move || run(k))).collect();
            hs.into_iter().map(|h| h.join().unwrap()).collect()
        });
        ours.extend(imgs);
    }
    let base = povray(&no_media, &d.path().join("no-media.exr"), 48, 48);
    let reference = povray(&many, &d.path().join("many.exr"), 48, 48);

    // The part without media photons is POV-Ray's, pixel for pixel.
    for (name, img) in ours
        .iter()
        .map(|i| ("ours", i))
        .chain([("POV-Ray's", &reference)])
    {
        for y in 0..48 {
            for x in 0..48 {
                if (8..40).contains(&x) && (8..40).contains(&y) {
                    continue;
                }
                let k = 3 * (y * 48 + x);
                for c in 0..3 {
                    let (a, b) = (img.data[k + c], base.data[k + c]);
                    assert!(
                        (a - b).abs() < 1e-6,
                        "{name} render differs from POV-Ray's at ({x}, {y}): {a} vs {b}"
                    );
                }
            }
        }
    }

    let want = excess(&reference, &base);
    let sums: Vec<f64> = ours.iter().map(|i| excess(i, &base)).collect();
    let k = K as f64;
    let m = sums.iter().sum::<f64>() / k;
    let se = (sums.iter().map(|s| (s - m).powi(2)).sum::<f64>() / (k - 1.0) / k).sqrt();
    let (ratio, se) = (m / want, se / want);
    let loss = 3.0 * R3 / (8.0 * FOG_DEPTH);
    let lo = (1.0 - loss - 0.005) / 1.024 - 4.0 * se;
    let hi = (1.0 - loss + 0.005) / 0.999 + 4.0 * se;
    eprintln!(
        "media light: ours {m:.3} (SE {:.3}), POV-Ray's {want:.3}: ratio {ratio:.4} +- {se:.4}, \
         allowed {lo:.4} .. {hi:.4} (boundary loss {:.2} %); {:.1} s",
        se * want,
        100.0 * loss,
        started.elapsed().as_secs_f64()
    );
    assert!(want > 50.0, "POV-Ray's render has no media light: {want}");
    assert!(
        (lo..=hi).contains(&ratio),
        "ratio {ratio} outside {lo} .. {hi}"
    );
}

/// What povray-wrap refuses (exit 2, nothing written, the scene
/// unchanged) and what it writes with a list of what is left (exit 3).
fn povray_wrap_refuses_bad_outputs_and_lists_what_it_left() {
    let d = tempfile::tempdir().unwrap();
    let scene = d.path().join("s.pov");
    let text = "camera { location <0, 1, -3> look_at 0 }\n\
                #declare G = sphere { 0, 1 photons { target } }\nobject { G }\n";
    std::fs::write(&scene, text).unwrap();
    std::os::unix::fs::symlink(&scene, d.path().join("link.pov")).unwrap();
    for (out, says) in [
        ("s.pov", "is the scene itself"),
        ("link.pov", "is the scene itself"),
        ("/dev/null", "a character device"),
        ("nowhere/w.pov", "does not exist"),
    ] {
        let o = ppm_drive(d.path(), &["povray-wrap", "s.pov", "-o", out]);
        assert_eq!(o.status.code(), Some(2), "{out}: {}", stderr(&o));
        assert!(stderr(&o).contains(says), "{out}: {}", stderr(&o));
    }
    assert_eq!(std::fs::read_to_string(&scene).unwrap(), text);
    let o = ppm_drive(d.path(), &["povray-wrap", "s.pov", "-o", "w.pov"]);
    let e = stderr(&o);
    assert_eq!(o.status.code(), Some(3), "{e}");
    assert!(e.contains("line 1: camera: PPM_Shift added"), "{e}");
    assert!(e.contains("not wrapped (1), edit by hand:"), "{e}");
    assert!(
        e.contains("line 2: photon target not wrapped (the sphere is a #declare'd value)"),
        "{e}"
    );
    let wrapped = std::fs::read_to_string(d.path().join("w.pov")).unwrap();
    assert!(wrapped.contains("#include \"ppm.inc\""), "{wrapped}");
    let o = ppm_drive(d.path(), &["povray-wrap", "w.pov", "-o", "w2.pov"]);
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(stderr(&o).contains("wrapped already"), "{}", stderr(&o));
    assert!(!d.path().join("w2.pov").exists());
}

fn main() -> std::process::ExitCode {
    let povray = || common::Need::program("povray", "apt-get install povray");
    let examples = povray().and(common::Need::path(
        EXAMPLES,
        "apt-get install povray-examples",
    ));
    let mut all = trials!(&povray();
        a_shifted_camera_of_the_scenes_own_moves_by_whole_pixels,
        ppm_camera_takes_the_right_and_up_of_a_camera,
        a_wrapped_media_scene_agrees_with_povrays_many_photon_render,
    );
    all.extend(trials!(&examples; the_povray_examples_wrap_and_render_like_the_originals));
    all.extend(
        trials!(&common::Need::nothing(); povray_wrap_refuses_bad_outputs_and_lists_what_it_left),
    );
    common::run(all)
}
