//! `--backend povray` through the binary, against the real POV-Ray 3.7
//! (Debian's `povray`): a good scene renders with its times, and every
//! failure mode (a parse error, a missing include, a scene without
//! ppm.inc, a timeout, a saturated image, the gather cap, an unknown
//! kernel, a crash, POV-Ray missing, the scene's own photons block, lights
//! without photon flags, a camera looking down, a stray photon target)
//! gives its message, a non-zero exit and no output; `--povray-clock`
//! moves an animated scene. Runs with `harness = false` like
//! `tests/povray.rs`: tests show as `ignored (SKIPPED: ...)` where POV-Ray
//! is missing (failures under `PPM_DRIVE_NO_SKIP=1`).

mod common;

use ppm_drive::image::read_exr;
use std::path::Path;
use std::process::{Command, Output, Stdio};

const BIN: &str = env!("CARGO_BIN_EXE_ppm-drive");
const INSTALL: &str = "apt-get install povray";

fn run(dir: &Path, args: &[&str], path_env: Option<&str>) -> Output {
    let mut c = Command::new(BIN);
    c.current_dir(dir).args(args).stdin(Stdio::null());
    if let Some(p) = path_env {
        c.env("PATH", p);
    }
    c.output().unwrap()
}

/// Renders `scene_text` through the CLI with small defaults (r 0.05, 2000
/// photons, 32x32, 2 iterations, out.exr, 2 failures at most), each
/// replaced by the same flag in `extra`.
fn render_scene(dir: &Path, scene_text: &str, extra: &[&str]) -> Output {
    std::fs::write(dir.join("scene.pov"), scene_text).unwrap();
    let defaults = [
        ("--radius", "0.05"),
        ("--photons", "2000"),
        ("--size", "32x32"),
        ("-n", "2"),
        ("-o", "out.exr"),
        ("--max-failures", "2"),
    ];
    let mut args = vec!["render", "scene.pov", "--backend", "povray"];
    for (flag, value) in defaults {
        if !extra.contains(&flag) {
            args.extend([flag, value]);
        }
    }
    args.extend_from_slice(extra);
    run(dir, &args, None)
}

fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

const GOOD: &str = "#version 3.7;\n#include \"ppm.inc\"\nPPM_Camera(<0, 1, -3>, <0, 0, 0>, 60)\n\
                    light_source { <0, 3, -2>, rgb 1 }\nplane { y, -1 pigment { rgb 0.5 } }\n";

fn a_good_scene_renders_through_the_cli_with_its_times() {
    // A space in the path: POV-Ray splits unquoted option values at spaces.
    let t = tempfile::tempdir().unwrap();
    let d = t.path().join("a scene dir");
    std::fs::create_dir(&d).unwrap();
    let o = render_scene(&d, GOOD, &["--report", "run.json"]);
    assert!(o.status.success(), "{}", stderr(&o));
    // 2000 photons per target: below what was measured unbiased.
    assert!(
        stderr(&o).contains("warning: --photons 2000 is below 64000"),
        "{}",
        stderr(&o)
    );
    let img = read_exr(&d.join("out.exr"), None).unwrap();
    assert_eq!((img.width, img.height), (32, 32));
    let report: serde_json::Value =
        serde_json::from_slice(&std::fs::read(d.join("run.json")).unwrap()).unwrap();
    let t = &report["totals"];
    let pov = t["renderer_seconds"].as_f64().unwrap();
    assert!(pov > 0.0 && pov <= t["backend_seconds"].as_f64().unwrap());
}

/// Renders `scene_text` through the CLI and checks that it fails with exit
/// `code`, that stderr holds every one of `says`, and that no image was
/// written.
fn fails_with(scene_text: &str, extra: &[&str], code: i32, says: &[&str]) {
    let d = tempfile::tempdir().unwrap();
    let o = render_scene(d.path(), scene_text, extra);
    let e = stderr(&o);
    assert_eq!(o.status.code(), Some(code), "{e}");
    for s in says {
        assert!(e.contains(s), "expected {s:?} in: {e}");
    }
    assert!(!d.path().join("out.exr").exists(), "an image was written");
}

fn a_parse_error_shows_povrays_file_and_line() {
    let bad = GOOD.replace("pigment { rgb 0.5 }", "pigmnt { rgb 0.5 }");
    fails_with(&bad, &[], 1, &["scene.pov' line 5: Parse Error", "pigmnt"]);
}

fn a_missing_include_is_named() {
    let scene = format!("{GOOD}#include \"no-such-file.inc\"\n");
    fails_with(
        &scene,
        &[],
        1,
        &["Cannot open include file no-such-file.inc"],
    );
}

fn a_scene_without_ppm_inc_is_refused_up_front() {
    let scene = GOOD.replace("#include \"ppm.inc\"\n", "");
    fails_with(
        &scene,
        &[],
        2,
        &["does not include ppm.inc", "#include \"ppm.inc\""],
    );
}

fn a_timeout_kills_povray_and_fails_the_iteration() {
    // POV-Ray's start-up alone takes longer than 50 ms.
    let t = ["--iteration-timeout", "50ms"];
    fails_with(GOOD, &t, 1, &["timed out after", "--iteration-timeout"]);
}

fn a_saturated_exr_is_not_averaged() {
    let bright = GOOD.replace("rgb 1 }", "rgb 1e6 }");
    fails_with(&bright, &[], 1, &["half-float maximum 65504"]);
}

fn too_many_stored_photons_for_the_gather_cap_fail_the_iteration() {
    let scene = std::fs::read_to_string(common::povray_fixture("caustic.pov")).unwrap();
    let d = ["-D", "PPM_GatherMax=10"];
    fails_with(&scene, &d, 1, &["gather cap PPM_GatherMax is 10"]);
}

fn a_kernel_povray_lacks_is_refused() {
    let k = ["--kernel", "gaussian"];
    fails_with(GOOD, &k, 2, &["box kernel", "--kernel gaussian"]);
}

/// The pid of a `povray` process whose parent is `parent`, if one runs.
fn povray_child(parent: u32) -> Option<i32> {
    std::fs::read_dir("/proc").ok()?.find_map(|e| {
        let pid: i32 = e.ok()?.file_name().to_str()?.parse().ok()?;
        let stat = std::fs::read_to_string(format!("/proc/{pid}/stat")).ok()?;
        // "pid (comm) state ppid ...": comm may hold spaces, so split at ')'.
        let (head, tail) = stat.rsplit_once(')')?;
        let ppid: u32 = tail.split_whitespace().nth(1)?.parse().ok()?;
        (head.ends_with("(povray") && ppid == parent).then_some(pid)
    })
}

fn a_povray_crash_fails_the_iteration_with_the_signal() {
    // A real POV-Ray, killed with SIGKILL while it renders (as a crash
    // would end it): the iteration fails and nothing is averaged.
    let d = tempfile::tempdir().unwrap();
    std::fs::write(d.path().join("scene.pov"), GOOD).unwrap();
    let child = Command::new(BIN)
        .current_dir(d.path())
        .args([
            "render",
            "scene.pov",
            "--backend",
            "povray",
            "--radius",
            "0.05",
            "--size",
            "32x32",
            "-n",
            "1",
            "-o",
            "out.exr",
        ])
        .stdin(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let start = std::time::Instant::now();
    let pid = loop {
        if let Some(p) = povray_child(child.id()) {
            break p;
        }
        assert!(start.elapsed().as_secs() < 30, "POV-Ray never started");
        std::thread::sleep(std::time::Duration::from_millis(5));
    };
    // SAFETY: kill(2) on the pid of the POV-Ray process this test started.
    unsafe { libc::kill(pid, libc::SIGKILL) };
    let o = child.wait_with_output().unwrap();
    let e = stderr(&o);
    assert_eq!(o.status.code(), Some(1), "{e}");
    assert!(e.contains("POV-Ray was killed by signal 9"), "{e}");
    assert!(!d.path().join("out.exr").exists());
}

fn missing_povray_is_reported_with_the_install_command() {
    // No `have`: this test needs no POV-Ray, it hides it.
    let d = tempfile::tempdir().unwrap();
    std::fs::write(d.path().join("scene.pov"), GOOD).unwrap();
    let empty = d.path().join("empty-path");
    std::fs::create_dir(&empty).unwrap();
    let path = empty.to_str().unwrap();
    let o = run(
        d.path(),
        &[
            "render",
            "scene.pov",
            "--backend",
            "povray",
            "--radius",
            "0.05",
            "-o",
            "out.exr",
        ],
        Some(path),
    );
    let e = stderr(&o);
    assert_eq!(o.status.code(), Some(2), "{e}");
    assert!(e.contains("install with: apt-get install povray"), "{e}");
    assert!(!d.path().join("out.exr").exists());
    let doc = run(d.path(), &["doctor"], Some(path));
    let text = String::from_utf8_lossy(&doc.stdout);
    assert!(doc.status.success());
    assert!(
        text.contains("povray   not available") && text.contains("apt-get install povray"),
        "{text}"
    );
    assert!(text.contains("builtin  available"), "{text}");
}

fn doctor_finds_povray() {
    let d = tempfile::tempdir().unwrap();
    let o = run(d.path(), &["doctor"], None);
    let text = String::from_utf8_lossy(&o.stdout);
    assert!(text.contains("povray   available: POV-Ray 3.7"), "{text}");
    assert!(text.contains("mitsuba  "), "{text}");
}

/// A glass sphere over a floor, lit by a light whose flags are given.
fn caustic_scene(light_flags: &str, extra: &str) -> String {
    format!(
        "#version 3.7;\n{extra}#include \"ppm.inc\"\nPPM_Camera(<0, 3, -0.6>, <0, 0, 0>, 40)\n\
         light_source {{ <0.3, 2.5, 0.3>, rgb 3 {light_flags} }}\nplane {{ y, 0 pigment {{ rgb 0.7 }} }}\n\
         PPM_Target(sphere {{ <0, 0.5, 0>, 0.4 pigment {{ rgbf 1 }} interior {{ ior 1.5 }} photons {{ refraction on }} }})\n"
    )
}

/// A photons block of the scene's own resets ppm.inc's: refused before
/// anything renders, with its line.
fn a_photons_block_of_the_scenes_own_is_refused() {
    let scene = format!("{GOOD}global_settings {{ photons {{ jitter 0 }} }}\n");
    fails_with(
        &scene,
        &[],
        2,
        &[
            "scene.pov:6: a photons block in global_settings resets",
            "PPM_Jitter",
        ],
    );
}

/// A light without a photons block shoots nothing at the targets: each
/// iteration fails and says how to fix it, nothing is averaged.
fn a_light_without_photon_flags_fails_its_iterations() {
    let scene = caustic_scene("", "");
    fails_with(
        &scene,
        &["--photons", "64000"],
        1,
        &["stored none", "photons { refraction on reflection on }"],
    );
}

/// A camera looking straight down has no up along y: an error that names
/// PPM_Sky, and with PPM_Sky it renders.
fn a_camera_looking_down_needs_a_sky() {
    let down = GOOD.replace(
        "PPM_Camera(<0, 1, -3>, <0, 0, 0>, 60)",
        "PPM_Camera(<0, 3, 0>, <0, 0, 0>, 60)",
    );
    fails_with(
        &down,
        &[],
        1,
        &["PPM_Camera looks along its sky", "#declare PPM_Sky = z;"],
    );
    let d = tempfile::tempdir().unwrap();
    let with_sky = down.replace(
        "#include \"ppm.inc\"",
        "#declare PPM_Sky = z;\n#include \"ppm.inc\"",
    );
    let o = render_scene(d.path(), &with_sky, &[]);
    assert!(o.status.success(), "{}", stderr(&o));
}

/// A target of the scene's own (outside PPM_Target) gets the same photons
/// in every iteration: refused before anything renders, with its line.
fn a_photon_target_outside_ppm_target_is_refused() {
    let scene = caustic_scene("photons { refraction on }", "").replace(
        "PPM_Target(sphere { <0, 0.5, 0>, 0.4 pigment { rgbf 1 } interior { ior 1.5 } photons { refraction on } })",
        "sphere { <0, 0.5, 0>, 0.4 pigment { rgbf 1 } interior { ior 1.5 }\n  photons { target refraction on } }",
    );
    fails_with(
        &scene,
        &[],
        2,
        &[
            "scene.pov:7: a photon target of the scene's own",
            "PPM_Target(...)",
        ],
    );
}

/// --povray-clock sets POV-Ray's clock: a sphere that moves with it moves.
fn the_clock_moves_an_animated_scene() {
    let scene = GOOD.replace(
        "plane { y, -1 pigment { rgb 0.5 } }",
        "plane { y, -1 pigment { rgb 0.5 } }\nsphere { <clock, 0, 0>, 0.4 pigment { rgb 1 } }",
    );
    let d = tempfile::tempdir().unwrap();
    let render = |clock: &str, out: &str| {
        let o = render_scene(
            d.path(),
            &scene,
            &[
                "-n",
                "1",
                "--povray-clock",
                clock,
                "--povray-arg",
                "+Q9",
                "-o",
                out,
            ],
        );
        assert!(o.status.success(), "{}", stderr(&o));
        read_exr(&d.path().join(out), None).unwrap().data
    };
    assert_ne!(render("-1", "a.exr"), render("1", "b.exr"));
    let o = render_scene(d.path(), &scene, &["-n", "1", "--povray-arg", "+Ox.png"]);
    assert_eq!(o.status.code(), Some(2));
    assert!(
        stderr(&o).contains("ppm-drive sets the output itself"),
        "{}",
        stderr(&o)
    );
}

fn main() -> std::process::ExitCode {
    let povray = common::Need::program("povray", INSTALL);
    let mut all = trials!(&povray;
        a_good_scene_renders_through_the_cli_with_its_times,
        a_parse_error_shows_povrays_file_and_line,
        a_missing_include_is_named,
        a_scene_without_ppm_inc_is_refused_up_front,
        a_timeout_kills_povray_and_fails_the_iteration,
        a_saturated_exr_is_not_averaged,
        too_many_stored_photons_for_the_gather_cap_fail_the_iteration,
        a_kernel_povray_lacks_is_refused,
        a_povray_crash_fails_the_iteration_with_the_signal,
        doctor_finds_povray,
        a_photons_block_of_the_scenes_own_is_refused,
        a_light_without_photon_flags_fails_its_iterations,
        a_camera_looking_down_needs_a_sky,
        a_photon_target_outside_ppm_target_is_refused,
        the_clock_moves_an_animated_scene,
    );
    // This one needs no POV-Ray: it hides it.
    all.extend(
        trials!(&common::Need::nothing(); missing_povray_is_reported_with_the_install_command),
    );
    common::run(all)
}
