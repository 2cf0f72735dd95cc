//! `ppm-drive render` with the default (built-in) backend, end to end: the
//! main example at tiny settings, the default radius, and scene errors that
//! must name the file, line and element, exit 2 and write nothing.

mod common;

use std::path::Path;
use std::process::{Command, Output};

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

#[test]
fn renders_the_main_example_with_the_default_backend() {
    let d = tempfile::tempdir().unwrap();
    let scene = example("cornell-caustic");
    let o = run(
        d.path(),
        &[
            "render",
            &scene,
            "-D",
            "res=32",
            "-n",
            "3",
            "--photons",
            "20000",
            "--report",
            "r.json",
            "--preview",
            "p.png",
        ],
    );
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(o.status.success(), "{err}");
    assert!(err.contains("default reference radius r1 ="), "{err}");
    let img = ppm_drive::image::read_exr(&d.path().join("ppm-drive.exr"), None).unwrap();
    assert_eq!((img.width, img.height), (32, 32));
    let mean = img.data.iter().map(|&v| v as f64).sum::<f64>() / img.data.len() as f64;
    assert!(mean > 0.1 && mean < 2.0, "mean radiance {mean}");
    let report: serde_json::Value =
        serde_json::from_slice(&std::fs::read(d.path().join("r.json")).unwrap()).unwrap();
    assert_eq!(report["parameters"]["backend"], "builtin");
    assert_eq!(report["parameters"]["radius_source"], "backend default");
    assert_eq!(report["parameters"]["photons"], 20000);
    assert_eq!(report["parameters"]["jobs"], 1);
    // --size overrides the film.
    let o = run(
        d.path(),
        &[
            "render",
            &scene,
            "--size",
            "20x10",
            "-n",
            "1",
            "--photons",
            "5000",
            "-o",
            "s.exr",
            "-q",
        ],
    );
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert_eq!(
        ppm_drive::image::read_exr(&d.path().join("s.exr"), None)
            .unwrap()
            .width,
        20
    );
}

#[test]
fn scene_errors_name_file_line_and_element_and_write_nothing() {
    let d = tempfile::tempdir().unwrap();
    let write = |name: &str, text: &str| std::fs::write(d.path().join(name), text).unwrap();
    let light = r#"<emitter type="point"><point name="position" x="0" y="0" z="0"/></emitter>"#;
    let sensor = r#"<sensor type="perspective"><film type="hdrfilm"><integer name="width" value="8"/><integer name="height" value="8"/></film></sensor>"#;
    write(
        "malformed.xml",
        "<scene version=\"3.0.0\">\n<shape type=\"sphere\">\n</scene>\n",
    );
    write(
        "rough.xml",
        &format!(
            "<scene version=\"3.0.0\">\n{sensor}\n{light}\n<shape type=\"sphere\">\n  <bsdf type=\"principled\"/>\n</shape>\n</scene>\n"
        ),
    );
    write(
        "nomesh.xml",
        &format!(
            "<scene version=\"3.0.0\">\n{sensor}\n{light}\n<shape type=\"obj\">\n<string name=\"filename\" value=\"missing.obj\"/>\n</shape>\n</scene>\n"
        ),
    );
    write("nan.obj", "v 0 0 0\nv 1 0 0\nv nan 1 0\nf 1 2 3\n");
    write(
        "nan.xml",
        &format!(
            "<scene version=\"3.0.0\">\n{sensor}\n{light}\n<shape type=\"obj\">\n<string name=\"filename\" value=\"nan.obj\"/>\n</shape>\n</scene>\n"
        ),
    );
    write(
        "dark.xml",
        &format!("<scene version=\"3.0.0\">\n{sensor}\n<shape type=\"sphere\"/>\n</scene>\n"),
    );
    write(
        "texture.xml",
        &format!(
            "<scene version=\"3.0.0\">\n{sensor}\n{light}\n<shape type=\"sphere\"><bsdf type=\"diffuse\">\n<texture type=\"bitmap\" name=\"reflectance\"/></bsdf></shape>\n</scene>\n"
        ),
    );
    let cases = [
        ("malformed.xml", "malformed.xml:3:1"),
        ("rough.xml", "rough.xml:5:3: <bsdf type=\"principled\">"),
        ("nomesh.xml", "missing.obj"),
        ("nan.xml", "nan.obj"),
        ("dark.xml", "no light"),
        ("texture.xml", "texture"),
    ];
    for (file, want) in cases {
        let o = run(d.path(), &["render", file, "-n", "1", "--photons", "1000"]);
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(2), "{file}: {err}");
        assert!(err.contains(want), "{file}: expected '{want}' in {err}");
        assert_eq!(err.trim_end().lines().count(), 1, "{file}: one line: {err}");
        assert!(
            !d.path().join("ppm-drive.exr").exists(),
            "{file} wrote an image"
        );
    }
    let scene = example("cornell-caustic");
    for (define, want) in [
        ("res=0", "width must be positive"),
        ("nosuch=1", "unused parameter 'nosuch'"),
    ] {
        let o = run(d.path(), &["render", &scene, "-D", define, "-n", "1"]);
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(2), "{define}: {err}");
        assert!(
            err.contains(want) && err.contains("scene.xml:"),
            "{define}: {err}"
        );
    }
}

#[test]
fn degenerate_triangles_are_skipped_with_a_warning() {
    let d = tempfile::tempdir().unwrap();
    std::fs::write(
        d.path().join("m.obj"),
        "v -1 -1 0\nv 1 -1 0\nv 1 1 0\nv 2 2 0\nf 1 2 3\nf 1 1 2\nf 1 3 4\n",
    )
    .unwrap();
    std::fs::write(
        d.path().join("s.xml"),
        r#"<scene version="3.0.0">
<sensor type="perspective"><transform name="to_world"><lookat origin="0,0,3" target="0,0,0" up="0,1,0"/></transform>
<film type="hdrfilm"><integer name="width" value="8"/><integer name="height" value="8"/><rfilter type="box"/></film></sensor>
<emitter type="point"><point name="position" x="0" y="0" z="1"/></emitter>
<shape type="obj"><string name="filename" value="m.obj"/></shape>
</scene>"#,
    )
    .unwrap();
    let o = run(
        d.path(),
        &["render", "s.xml", "-n", "1", "--photons", "2000"],
    );
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(o.status.success(), "{err}");
    assert!(
        err.contains("warning:") && err.contains("degenerate"),
        "{err}"
    );
}

/// Peak resident memory (kB) of one run of the binary.
#[allow(clippy::zombie_processes)] // reaped by wait4 below, which also reports its memory
fn peak_rss_kb(dir: &Path, args: &[&str]) -> i64 {
    let child = Command::new(BIN)
        .current_dir(dir)
        .args(args)
        .spawn()
        .unwrap();
    let mut status = 0;
    // SAFETY: wait4 on our own child, writing into locals we own.
    let mut usage: libc::rusage = unsafe { std::mem::zeroed() };
    let pid = unsafe { libc::wait4(child.id() as i32, &mut status, 0, &mut usage) };
    assert_eq!(pid, child.id() as i32);
    assert_eq!(status, 0, "{args:?} failed");
    usage.ru_maxrss
}

#[test]
fn memory_does_not_grow_with_the_photon_count() {
    let d = tempfile::tempdir().unwrap();
    let scene = example("cornell-caustic");
    let base = [
        "render",
        scene.as_str(),
        "-D",
        "res=48",
        "-n",
        "1",
        "-q",
        "-o",
        "m.exr",
        "--photons",
    ];
    let few = peak_rss_kb(d.path(), &[&base[..], &["20000"]].concat());
    let many = peak_rss_kb(d.path(), &[&base[..], &["2000000"]].concat());
    eprintln!("peak RSS: {few} kB at 20k photons, {many} kB at 2M photons");
    assert!(
        (many as f64) < 1.25 * few as f64 + 2048.0,
        "memory grew with photons: {few} kB -> {many} kB"
    );
}

/// `--spp N` replaces the scene's sampler `sample_count` in each iteration
/// (recorded in the run's backend identity, so a resume with another value
/// is refused, as are --split-glass, --boundary-rays and
/// --emission-samples, whose defaults are recorded too); 0, values past
/// the limits and other backends are errors, exit 2.
#[test]
fn spp_replaces_the_scenes_sample_count() {
    let d = tempfile::tempdir().unwrap();
    let scene = example("cornell-caustic");
    let common = [
        "render",
        &scene,
        "-D",
        "res=16",
        "-n",
        "1",
        "--photons",
        "2000",
        "-q",
    ];
    let with = |extra: &[&str]| {
        let mut args = common.to_vec();
        args.extend_from_slice(extra);
        run(d.path(), &args)
    };
    let o = with(&["--spp", "3", "--report", "r.json", "-o", "a.exr"]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let report: serde_json::Value =
        serde_json::from_slice(&std::fs::read(d.path().join("r.json")).unwrap()).unwrap();
    let config = report["parameters"]["backend_config"].to_string();
    assert!(config.contains("spp 3"), "{config}");
    assert!(
        config.contains("split-glass 2 boundary-rays 8 emission-samples 3"),
        "{config}"
    );
    for (extra, message) in [
        (&["--spp", "0"][..], "--spp 0: give at least 1"),
        (&["--split-glass", "9"][..], "--split-glass 9: at most 8"),
        (
            &["--boundary-rays", "65"][..],
            "--boundary-rays 65: at most 64",
        ),
        (
            &["--emission-samples", "65"][..],
            "--emission-samples 65: at most 64",
        ),
        (
            &["--emission-samples", "1", "--backend", "povray"][..],
            "--emission-samples is only used with --backend builtin",
        ),
        (
            &["--boundary-rays", "4", "--backend", "povray"][..],
            "--boundary-rays is only used with --backend builtin",
        ),
        (
            &["--spp", "2", "--backend", "povray"][..],
            "--spp is only used with --backend builtin",
        ),
    ] {
        let o = with(extra);
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(2), "{extra:?}: {err}");
        assert!(err.contains(message), "{extra:?}: {err}");
    }
}

/// `demo memoryless` of `scene` with `flags` (16x16, 3000 photons, 6
/// iterations): its four ways of rendering agree to the last bit.
fn demo_ways_identical(dir: &Path, scene: &str, flags: &[&str]) {
    let out = format!("demo{}", flags.join(""));
    let mut args = vec![
        "demo",
        "memoryless",
        scene,
        "-D",
        "res=16",
        "--photons",
        "3000",
        "-n",
        "6",
        "--out",
    ];
    args.push(&out);
    args.extend(flags);
    let o = run(dir, &args);
    let what = flags.join(" ");
    assert!(
        o.status.success(),
        "{what}: {}",
        String::from_utf8_lossy(&o.stderr)
    );
    let md = std::fs::read_to_string(dir.join(&out).join("memoryless.md")).unwrap();
    common::assert_memoryless_ways_identical(&md, &what);
}

/// Every sampler keeps the memoryless property: `demo memoryless` averages
/// the same iterations in order, one at a time shuffled (each its own
/// `--range` run), with 4 jobs and as two merged `--range` halves, and all
/// four agree to the last bit. The Sobol sampler is recorded in the
/// identity, gives another image than the independent one, and is refused
/// with other backends.
#[test]
fn every_sampler_gives_the_same_image_in_any_order_split_or_job_count() {
    let d = tempfile::tempdir().unwrap();
    let scene = example("cornell-caustic");
    for sampler in ["independent", "sobol"] {
        demo_ways_identical(d.path(), &scene, &["--sampler", sampler]);
    }
    let render = |sampler: &str, out: &str| {
        run(
            d.path(),
            &[
                "render",
                &scene,
                "-D",
                "res=16",
                "-n",
                "2",
                "--photons",
                "2000",
                "-q",
                "--sampler",
                sampler,
                "-o",
                out,
                "--report",
                &format!("{out}.json"),
            ],
        )
    };
    for (s, out) in [("independent", "i.exr"), ("sobol", "s.exr")] {
        let o = render(s, out);
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    }
    assert_ne!(
        std::fs::read(d.path().join("i.exr")).unwrap(),
        std::fs::read(d.path().join("s.exr")).unwrap()
    );
    let report: serde_json::Value =
        serde_json::from_slice(&std::fs::read(d.path().join("s.exr.json")).unwrap()).unwrap();
    let config = report["parameters"]["backend_config"].to_string();
    assert!(config.contains("sampler sobol"), "{config}");
    let o = run(
        d.path(),
        &[
            "render",
            &scene,
            "--backend",
            "povray",
            "--sampler",
            "sobol",
            "-o",
            "p.exr",
        ],
    );
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert!(
        err.contains("--sampler is only used with --backend builtin"),
        "{err}"
    );
}

/// `--photons auto`: the pilot's choice of photons and eye samples is
/// printed, recorded in the report (and is what the run used: the same
/// count and `--spp` repeat its image), kept by a resume without a new
/// pilot, and refused for the parts of a distributed run; with `--spp`
/// the pilot chooses the photons alone.
#[test]
fn photons_auto_runs_a_pilot_records_its_choice_and_a_resume_keeps_it() {
    let d = tempfile::tempdir().unwrap();
    let scene = example("cornell-caustic");
    let args = |n: &str, extra: &[&str]| {
        let mut a = vec![
            "render",
            &scene,
            "-D",
            "res=32",
            "-m",
            "auto",
            "-n",
            n,
            "--checkpoint",
            "ck",
        ]
        .into_iter()
        .map(String::from)
        .collect::<Vec<_>>();
        a.extend(extra.iter().map(|s| s.to_string()));
        a
    };
    let report = |name: &str| -> serde_json::Value {
        serde_json::from_slice(&std::fs::read(d.path().join(name)).unwrap()).unwrap()
    };
    let a = args("2", &["--report", "r1.json", "-o", "a.exr"]);
    let o = run(d.path(), &a.iter().map(String::as_str).collect::<Vec<_>>());
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(o.status.success(), "{err}");
    assert!(
        err.contains(
            "--photons auto: pilot of 2 iterations at 1000 and 4000 photons and 1 and 4 \
             eye samples per pixel"
        ),
        "{err}"
    );
    let r1 = report("r1.json");
    let pilot = &r1["parameters"]["photon_pilot"];
    let chosen = pilot["chosen"].as_u64().unwrap();
    let spp = pilot["chosen_eye_samples"].as_u64().unwrap();
    assert_eq!(r1["parameters"]["eye_samples"].as_u64(), Some(spp));
    // The example asks for 4 eye samples per pixel per iteration; the
    // default count at 32x32 is 1M * 32 * 32 / 256^2.
    assert_eq!(pilot["default_eye_samples"].as_u64(), Some(4), "{pilot}");
    assert_eq!(pilot["default"].as_u64(), Some(15_625), "{pilot}");
    assert!((1..=16).contains(&spp), "{pilot}");
    assert_eq!(
        pilot["seconds"].as_array().map(Vec::len),
        Some(2),
        "{pilot}"
    );
    assert_eq!(
        r1["parameters"]["photons"].as_u64(),
        Some(chosen),
        "{pilot}"
    );
    assert!(
        err.contains(&format!(
            "chose {chosen} photons per iteration and {spp} eye samples per pixel"
        )),
        "{err}"
    );
    // `--photons M --spp S --radius R` with the recorded count, eye
    // samples and radius (the default radius for the default count)
    // repeats the run's image.
    let (m, r) = (chosen.to_string(), r1["parameters"]["radius"].to_string());
    let s = spp.to_string();
    let again = [
        "render", &scene, "-D", "res=32", "-m", &m, "--spp", &s, "--radius", &r, "-n", "2", "-o",
        "c.exr", "-q",
    ];
    let o = run(d.path(), &again);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let read = |f: &str| std::fs::read(d.path().join(f)).unwrap();
    assert!(
        read("a.exr") == read("c.exr"),
        "-m {m} --spp {s} --radius {r} did not repeat the auto run"
    );
    // Within 1/32 .. 16 times the default (and at least 1000), each end
    // rounded to the nearest 1-1.5-2-3-5-7 step: 16 x 15625 = 250k rounds
    // to 300k.
    assert!((1000..=300_000).contains(&chosen), "{pilot}");
    // The costs are timed (on a loaded machine a slope can be clamped to
    // 0); the variances come from the images, which the seeds fix.
    for k in [
        "cost_fixed",
        "cost_per_photon",
        "cost_per_eye_sample",
        "cost_per_photon_eye_sample",
    ] {
        let c = pilot[k].as_f64().unwrap();
        assert!(c.is_finite() && c >= 0.0, "{k}: {pilot}");
    }
    for k in ["variance_eye", "variance_photons"] {
        assert!(pilot[k].as_f64().unwrap() > 0.0, "{k}: {pilot}");
    }
    let b = args("3", &["--resume", "--report", "r2.json", "-o", "b.exr"]);
    let o = run(d.path(), &b.iter().map(String::as_str).collect::<Vec<_>>());
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(o.status.success(), "{err}");
    assert!(!err.contains("pilot of"), "a resume ran a new pilot: {err}");
    let r2 = report("r2.json");
    assert_eq!(r2["parameters"]["photons"].as_u64(), Some(chosen));
    assert_eq!(r2["parameters"]["eye_samples"].as_u64(), Some(spp));
    assert_eq!(r2["parameters"]["photon_pilot"], *pilot);
    assert_eq!(r2["totals"]["averaged"].as_u64(), Some(3));
    // `--spp` fixes the eye samples: two cells, the photons alone chosen.
    let fixed = [
        "render", &scene, "-D", "res=32", "-m", "auto", "--spp", "2", "-n", "2", "-o", "d.exr",
        "--report", "r3.json",
    ];
    let o = run(d.path(), &fixed);
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(o.status.success(), "{err}");
    assert!(err.contains("at 1000 and 4000 photons ("), "{err}");
    assert!(!err.contains("eye samples per pixel"), "{err}");
    let r3 = report("r3.json");
    let pilot = &r3["parameters"]["photon_pilot"];
    assert_eq!(r3["parameters"].get("eye_samples"), None, "{r3}");
    assert!(pilot["chosen_eye_samples"].is_null(), "{pilot}");
    assert_eq!(
        pilot["seconds"].as_array().map(Vec::len),
        Some(1),
        "{pilot}"
    );
    // With --time the pilot runs inside the budget and chooses for what it
    // leaves of it.
    let timed = [
        "render", &scene, "-D", "res=16", "-m", "auto", "-t", "3s", "-o", "t.exr", "--report",
        "r4.json", "-q",
    ];
    let o = run(d.path(), &timed);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let pilot = &report("r4.json")["parameters"]["photon_pilot"];
    let left = pilot["horizon"]["seconds"].as_f64().unwrap();
    let took = pilot["pilot_seconds"].as_f64().unwrap();
    assert!(left < 3.0 && left + took >= 3.0 - 1e-9, "{pilot}");
    for (extra, message) in [
        (
            &["-m", "auto", "--range", "1..2", "--partial", "p.ppmacc"][..],
            "--photons auto measures this machine",
        ),
        (
            &["-m", "autom"][..],
            "is not a number (write e.g. 1000 or 1e6), or auto",
        ),
        (
            &["-m", "auto", "--tasks", "2", "--node-local"][..],
            "the parts of a distributed run (--range, slurm) could choose different counts",
        ),
    ] {
        let command = if extra.contains(&"--tasks") {
            "slurm"
        } else {
            "render"
        };
        let mut c = vec![command, &scene, "-D", "res=16", "-n", "2"];
        c.extend_from_slice(extra);
        let o = run(d.path(), &c);
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(2), "{extra:?}: {err}");
        assert!(err.contains(message), "{extra:?}: {err}");
    }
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
        demo_ways_identical(d.path(), &scene, &["--radius-mode", mode]);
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
            vec!["--radius-mode", "knn", "--knn-k", "4000000000"],
            "--knn-k 4000000000: at most",
        ),
        (
            vec!["--radius-mode", "knn", "--radius-max", "1e30"],
            "exceeds the scene's bounding radius",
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
/// refuse it), times `--splits 0,2` and `--emissions 0,3`: every
/// combination, labelled by what varies in the lists' order.
#[test]
fn bench_compares_the_builtin_variants() {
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
            "--splits",
            "0,2",
            "--emissions",
            "0,3",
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
    for split in [0, 2] {
        for emission in [0, 3] {
            for mode in ["global", "knn"] {
                let label = format!("builtin split={split} emission={emission} radius={mode}");
                assert!(
                    summary.contains(&format!("| {label} a=0.7 m=3000 | 2 |")),
                    "{label}: {summary}"
                );
            }
        }
    }
}
