//! `ppm-drive reference` against the real Mitsuba 3 (the environment that
//! `ppm-drive setup mitsuba` makes), at small sizes. The file runs with
//! `harness = false`: the tests that need Mitsuba show as `ignored
//! (SKIPPED: ...)` where the environment is missing (and fail instead under
//! `PPM_DRIVE_NO_SKIP=1`).
//!
//! What is checked: two references of one scene with other seeds and spp
//! agree within the noise the command prints, and that noise is the one
//! their difference shows; an interrupted reference (Ctrl-C, and a killed
//! Mitsuba process) resumes to the image of an uninterrupted one, bit for
//! bit, and a state of another reference is refused; bad input is exit 2
//! with its message; a scene with a medium is rendered with `volpath`.

mod common;

use common::{Need, assert_gone, workers_of};
use ppm_drive::accum::Accumulator;
use ppm_drive::image::{Image, read_exr};
use std::path::Path;
use std::process::{Child, Command, Output, Stdio};
use std::time::{Duration, Instant};

const BIN: &str = env!("CARGO_BIN_EXE_ppm-drive");

fn root() -> &'static Path {
    Path::new(env!("CARGO_MANIFEST_DIR"))
}

fn cornell() -> String {
    root()
        .join("examples/cornell-caustic/scene.xml")
        .display()
        .to_string()
}

fn fixture(name: &str) -> String {
    root()
        .join("tests/fixtures/mitsuba")
        .join(name)
        .display()
        .to_string()
}

fn command(dir: &Path, args: &[&str]) -> Command {
    let mut c = Command::new(BIN);
    c.current_dir(dir)
        .arg("reference")
        .args(args)
        .stdin(Stdio::null());
    c
}

fn run(dir: &Path, args: &[&str]) -> Output {
    command(dir, args).output().unwrap()
}

fn spawn(dir: &Path, args: &[&str]) -> Child {
    command(dir, args)
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap()
}

fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

/// Runs and expects exit 0; returns stderr.
fn ok(dir: &Path, args: &[&str]) -> String {
    let o = run(dir, args);
    let e = stderr(&o);
    assert_eq!(o.status.code(), Some(0), "{args:?}: {e}");
    e
}

/// The relative noise the command printed.
fn printed_noise(e: &str) -> f64 {
    let at = e
        .find("relative standard error ")
        .unwrap_or_else(|| panic!("no noise estimate in: {e}"));
    e[at..].split_whitespace().nth(3).unwrap().parse().unwrap()
}

fn refs(v: &[String]) -> Vec<&str> {
    v.iter().map(String::as_str).collect()
}

fn image(dir: &Path, name: &str) -> Image {
    read_exr(&dir.join(name), None).unwrap()
}

fn lum(p: &[f32]) -> f64 {
    0.2126 * p[0] as f64 + 0.7152 * p[1] as f64 + 0.0722 * p[2] as f64
}

fn norm2(p: &[f32]) -> f64 {
    p.iter().map(|&v| (v as f64).powi(2)).sum()
}

// ---- two references agree within the noise they print ------------------

/// 1024 spp against 256 spp with another seed (32x32): over the lit pixels,
/// the RMS of |A - B| / |A| is what the printed noises predict,
/// sqrt(nA² + nB²), within a factor of 2; four times the samples halve the
/// printed noise; the mean brightness agrees within 4 standard errors of
/// the mean derived from the printed noise.
fn two_references_agree_within_the_noise_they_print() {
    let d = tempfile::tempdir().unwrap();
    let scene = cornell();
    let t = Instant::now();
    let ea = ok(
        d.path(),
        &[
            &scene,
            "-D",
            "res=32",
            "--spp",
            "1024",
            "--pass-spp",
            "64",
            "-o",
            "a.exr",
        ],
    );
    let eb = ok(
        d.path(),
        &[
            &scene,
            "-D",
            "res=32",
            "--spp",
            "256",
            "--pass-spp",
            "64",
            "--seed",
            "2",
            "-o",
            "b.exr",
        ],
    );
    eprintln!("two references in {:.1} s", t.elapsed().as_secs_f64());
    assert!(ea.contains("integrator: path,"), "{ea}");
    assert!(
        ea.contains("16 passes of 64 spp") && eb.contains("4 passes"),
        "{ea}\n{eb}"
    );
    let (na, nb) = (printed_noise(&ea), printed_noise(&eb));
    let (a, b) = (image(d.path(), "a.exr"), image(d.path(), "b.exr"));
    assert!(
        !d.path().join("a.exr.ppmacc").exists(),
        "the state goes when done"
    );
    let mean_lum = a.data.chunks(3).map(lum).sum::<f64>() / (a.width * a.height) as f64;
    let lit: Vec<usize> = (0..a.width * a.height)
        .filter(|&p| lum(&a.data[3 * p..3 * p + 3]) >= 0.25 * mean_lum)
        .collect();
    let px = |img: &Image, p: usize| img.data[3 * p..3 * p + 3].to_vec();
    let measured = (lit
        .iter()
        .map(|&p| {
            let diff: Vec<f32> = px(&a, p)
                .iter()
                .zip(px(&b, p))
                .map(|(x, y)| x - y)
                .collect();
            norm2(&diff) / norm2(&px(&a, p))
        })
        .sum::<f64>()
        / lit.len() as f64)
        .sqrt();
    let predicted = (na * na + nb * nb).sqrt();
    eprintln!(
        "noise printed: {na:.4} (1024 spp), {nb:.4} (256 spp); |A - B| / |A| measured {measured:.4}, \
         predicted {predicted:.4} ({} lit pixels)",
        lit.len()
    );
    assert!(
        (0.5..2.0).contains(&(measured / predicted)),
        "measured {measured} vs predicted {predicted}"
    );
    assert!(
        (1.4..2.8).contains(&(nb / na)),
        "4x the samples: {nb} / {na}"
    );
    let sum = |img: &Image| {
        lit.iter()
            .map(|&p| px(img, p).iter().map(|&v| v as f64).sum::<f64>())
            .sum::<f64>()
    };
    let ratio = sum(&a) / sum(&b);
    let se = predicted * lit.iter().map(|&p| norm2(&px(&a, p))).sum::<f64>().sqrt() / sum(&a);
    eprintln!("mean ratio over the lit pixels {ratio:.4}, standard error {se:.4}");
    assert!(
        (ratio - 1.0).abs() < 4.0 * se,
        "mean ratio {ratio}, standard error {se}"
    );
}

// ---- interrupted and resumed --------------------------------------------

/// Waits until `path` (a state file) holds more than `passes` passes.
fn wait_for_passes(path: &Path, passes: u64) {
    let start = Instant::now();
    while Accumulator::load(path).map_or(0, |(a, _)| a.count) <= passes {
        assert!(
            start.elapsed() < Duration::from_secs(60),
            "no pass finished"
        );
        std::thread::sleep(Duration::from_millis(5));
    }
}

/// Ctrl-C after the first pass (exit 130, Mitsuba's process gone, the
/// resume command printed); a state of another reference (--spp) or without
/// --resume is refused; resumed, a killed Mitsuba process is exit 1 with
/// the passes kept; resumed again, the image is the uninterrupted one, bit
/// for bit.
fn an_interrupted_reference_resumes_to_the_same_image_bit_for_bit() {
    let d = tempfile::tempdir().unwrap();
    let scene = cornell();
    let args = |out: &'static str| -> Vec<String> {
        [
            &scene,
            "-D",
            "res=16",
            "--spp",
            "1024",
            "--pass-spp",
            "32",
            "-o",
            out,
        ]
        .map(String::from)
        .to_vec()
    };
    let whole = args("whole.exr");
    ok(d.path(), &refs(&whole));
    let part = args("part.exr");
    let state = d.path().join("part.exr.ppmacc");

    let child = spawn(d.path(), &refs(&part));
    wait_for_passes(&state, 0);
    let workers = workers_of(child.id(), "reference.py");
    assert_eq!(workers.len(), 1, "{workers:?}");
    // SAFETY: kill(2) on the ppm-drive this test started.
    unsafe { libc::kill(child.id() as i32, libc::SIGINT) };
    let o = child.wait_with_output().unwrap();
    let e = stderr(&o);
    assert_eq!(o.status.code(), Some(130), "{e}");
    assert!(
        e.contains("saved in part.exr.ppmacc and part.exr; continue with: "),
        "{e}"
    );
    assert!(e.contains("-o part.exr --resume"), "{e}");
    assert_gone(&workers);
    let kept = Accumulator::load(&state).unwrap().0.count;
    assert!((1..32).contains(&kept), "{kept} passes kept");
    assert!(
        d.path().join("part.exr").exists(),
        "the average so far is written"
    );

    let o = run(d.path(), &refs(&part));
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(
        stderr(&o).contains("holds the passes of an unfinished reference"),
        "{}",
        stderr(&o)
    );
    let mut other = part.clone();
    other[4] = "2048".into();
    other.push("--resume".into());
    let o = run(d.path(), &refs(&other));
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(
        stderr(&o).contains("cannot resume: --spp differs (part.exr.ppmacc: 1024, now: 2048)"),
        "{}",
        stderr(&o)
    );

    let mut resume = part.clone();
    resume.push("--resume".into());
    let child = spawn(d.path(), &refs(&resume));
    wait_for_passes(&state, kept);
    let workers = workers_of(child.id(), "reference.py");
    assert_eq!(workers.len(), 1, "{workers:?}");
    // SAFETY: kill(2) on the Mitsuba process of the ppm-drive this test started.
    unsafe { libc::kill(workers[0], libc::SIGKILL) };
    let o = child.wait_with_output().unwrap();
    let e = stderr(&o);
    assert_eq!(o.status.code(), Some(1), "{e}");
    assert!(
        e.contains("failed: the Mitsuba worker was killed by signal 9"),
        "{e}"
    );
    assert!(
        e.contains("finished passes are saved in part.exr.ppmacc"),
        "{e}"
    );
    let kept2 = Accumulator::load(&state).unwrap().0.count;
    assert!(
        kept2 > kept && kept2 < 32,
        "{kept} then {kept2} passes kept"
    );

    let e = ok(d.path(), &refs(&resume));
    assert!(e.contains(&format!("resuming after pass {kept2}")), "{e}");
    assert!(e.contains("over 3 runs"), "{e}");
    assert!(!state.exists(), "the state goes when done");
    let (w, p) = (image(d.path(), "whole.exr"), image(d.path(), "part.exr"));
    assert!(
        w.data
            .iter()
            .zip(&p.data)
            .all(|(a, b)| a.to_bits() == b.to_bits())
    );
}

// ---- bad input ------------------------------------------------------------

fn exit_2(dir: &Path, args: &[&str], message: &str) {
    let o = run(dir, args);
    let e = stderr(&o);
    assert_eq!(o.status.code(), Some(2), "{args:?}: {e}");
    assert!(
        e.contains(message),
        "{args:?}: expected '{message}' in: {e}"
    );
    assert_eq!(e.trim().lines().count(), 1, "one line: {e}");
}

/// Refused before Mitsuba starts, each exit 2 with one line.
fn bad_input_is_exit_2_with_its_message() {
    let d = tempfile::tempdir().unwrap();
    let scene = cornell();
    let s = scene.as_str();
    exit_2(
        d.path(),
        &[s, "--spp", "0", "-o", "r.exr"],
        "--spp must be at least 1",
    );
    exit_2(
        d.path(),
        &[s, "--spp", "8", "--pass-spp", "0", "-o", "r.exr"],
        "--pass-spp must be at least 1",
    );
    exit_2(
        d.path(),
        &[s, "--spp", "8", "-o", s],
        "the average is written as OpenEXR; give the file a .exr name",
    );
    // An output that is the scene under another name.
    std::os::unix::fs::symlink(&scene, d.path().join("scene.exr")).unwrap();
    exit_2(
        d.path(),
        &[s, "--spp", "8", "-o", "scene.exr"],
        "--output scene.exr is the scene: writing it would destroy an input",
    );
    std::os::unix::fs::symlink("/dev/null", d.path().join("null.exr")).unwrap();
    exit_2(
        d.path(),
        &[s, "--spp", "8", "-o", "null.exr"],
        "is a character device",
    );
    exit_2(
        d.path(),
        &["none.xml", "--spp", "8", "-o", "r.exr"],
        "scene none.xml does not exist",
    );
    exit_2(
        d.path(),
        &[s, "--spp", "8", "--seed", "65536", "-o", "r.exr"],
        "--seed 65536 is too large",
    );
    exit_2(
        d.path(),
        &[s, "--spp", "1e6", "--pass-spp", "1", "-o", "r.exr"],
        "makes 1000000 passes",
    );
    exit_2(
        d.path(),
        &[
            s,
            "--spp",
            "8",
            "--mitsuba-venv",
            "/nonexistent/venv",
            "-o",
            "r.exr",
        ],
        "run `ppm-drive setup mitsuba --venv /nonexistent/venv` first",
    );
    exit_2(
        d.path(),
        &[s, "--spp", "8", "-o", "r.exr", "--resume"],
        "there is no state file r.exr.ppmacc",
    );
    std::fs::write(d.path().join("r.exr.ppmacc"), b"x").unwrap();
    exit_2(
        d.path(),
        &[s, "--spp", "8", "-o", "r.exr"],
        "r.exr.ppmacc holds the passes of an unfinished",
    );
    exit_2(
        d.path(),
        &[s, "--spp", "8", "-o", "r.exr", "--resume"],
        "not a valid ppm-drive accumulator",
    );
    assert!(!d.path().join("r.exr").exists());
}

/// What Mitsuba refuses is exit 2 with its message.
fn a_scene_mitsuba_refuses_is_exit_2_with_mitsubas_message() {
    let d = tempfile::tempdir().unwrap();
    let broken = fixture("broken.xml");
    exit_2(
        d.path(),
        &[&broken, "--spp", "8", "-o", "r.exr"],
        "Plugin \"nosuchbsdf\" not found",
    );
    exit_2(
        d.path(),
        &[&cornell(), "-D", "nosuch=1", "--spp", "8", "-o", "r.exr"],
        "-D nosuch: the scene declares no <default name=\"nosuch\"",
    );
    assert!(!d.path().join("r.exr").exists() && !d.path().join("r.exr.ppmacc").exists());
}

// ---- media ------------------------------------------------------------------

/// A ball of fog (albedo 0.8) under a white sky, its scene declaring a
/// photon-mapping integrator Mitsuba does not know: rendered with volpath
/// and the scene's max_depth, the fog is darker than the sky (`path` would
/// see through it); one pass has no noise estimate.
fn a_scene_with_a_medium_is_rendered_with_volpath() {
    let d = tempfile::tempdir().unwrap();
    let e = ok(
        d.path(),
        &[
            &fixture("medium.xml"),
            "--spp",
            "64",
            "-o",
            "m.exr",
            "--png",
            "m.png",
        ],
    );
    assert!(
        e.contains("integrator: volpath (the scene has participating media), max_depth 8"),
        "{e}"
    );
    assert!(e.contains("noise: not estimated: one pass"), "{e}");
    let m = image(d.path(), "m.exr");
    let centre = m.pixel(8, 8);
    let corner = m.pixel(0, 0);
    eprintln!("fog centre {centre:?}, sky {corner:?}");
    assert!(centre.iter().all(|&v| v > 0.2 && v < 0.8), "{centre:?}");
    assert_eq!(corner, [1.0, 1.0, 1.0]);
    assert!(d.path().join("m.png").exists());
}

/// A scene whose integrator is Mitsuba's `direct` is rendered as `path` with
/// max_depth 2, its meaning (as the built-in loader reads it), also when a
/// wrapping integrator (`aov`) holds it: inside the diffuse sphere of
/// sphere-point.xml the radiance is then (0.5/pi) I / R^2 = 0.5 (full global
/// illumination would give 1).
fn a_direct_integrator_is_rendered_as_two_segments() {
    let d = tempfile::tempdir().unwrap();
    let text = std::fs::read_to_string(fixture("sphere-point.xml")).unwrap();
    let start = text.find("<integrator").unwrap();
    let end = text.find("</integrator>").unwrap() + "</integrator>".len();
    let wrapped = r#"<integrator type="aov"><string name="aovs" value="dd.y:depth"/>
        <integer name="max_depth" value="9"/><integrator type="direct" name="image"/></integrator>"#;
    for (name, integrator) in [
        ("direct", r#"<integrator type="direct"/>"#),
        ("aov", wrapped),
    ] {
        let scene = d.path().join(format!("{name}.xml"));
        let edited = format!("{}{integrator}{}", &text[..start], &text[end..]);
        std::fs::write(&scene, edited.replace("\"$max_depth\"", "\"-1\"")).unwrap();
        let out = format!("{name}.exr");
        let e = ok(
            d.path(),
            &[
                scene.to_str().unwrap(),
                "--spp",
                "4",
                "-D",
                "res=8",
                "-o",
                &out,
            ],
        );
        assert!(e.contains("integrator: path, max_depth 2"), "{name}: {e}");
        let img = image(d.path(), &out);
        let mean = img.data.iter().map(|&v| v as f64).sum::<f64>() / img.data.len() as f64;
        assert!(
            (mean - 0.5).abs() < 0.01,
            "{name}: mean {mean}, expected 0.5"
        );
    }
}

fn main() -> std::process::ExitCode {
    let mitsuba = Need::mitsuba();
    let mut all = trials!(&mitsuba;
        two_references_agree_within_the_noise_they_print,
        an_interrupted_reference_resumes_to_the_same_image_bit_for_bit,
        a_scene_mitsuba_refuses_is_exit_2_with_mitsubas_message,
        a_scene_with_a_medium_is_rendered_with_volpath,
        a_direct_integrator_is_rendered_as_two_segments,
    );
    all.extend(trials!(&Need::nothing(); bad_input_is_exit_2_with_its_message));
    common::run(all)
}
