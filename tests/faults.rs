//! Hostile input and faults, end to end: whatever a backend writes or a
//! file claims, the driver survives with a clear message, allocates nothing
//! huge and leaves no process behind. The backend here is the `command`
//! backend running `sh` and `cp` (always installed), so no renderer is
//! needed.

use ppm_drive::image::{Image, write_exr};
use std::path::{Path, PathBuf};
use std::process::{Command, Output, Stdio};
use std::time::{Duration, Instant};

const BIN: &str = env!("CARGO_BIN_EXE_ppm-drive");

/// A template that writes a valid 4x3 image.
const GOOD: &str = "cp good.exr {output}";

struct Dir(tempfile::TempDir);

impl Dir {
    fn new() -> Dir {
        let d = tempfile::tempdir().unwrap();
        std::fs::write(d.path().join("scene.txt"), "scene").unwrap();
        write_exr(
            &d.path().join("good.exr"),
            &Image::from_fn(4, 3, |x, y| [x as f32, y as f32, 1.0]),
        )
        .unwrap();
        Dir(d)
    }
    fn p(&self, name: &str) -> PathBuf {
        self.0.path().join(name)
    }
    fn cmd(&self, template: &str, args: &[&str]) -> Command {
        let mut c = Command::new(BIN);
        c.current_dir(self.0.path())
            .args([
                "render",
                "scene.txt",
                "--backend",
                "command",
                "--radius",
                "0.1",
                "--command",
                template,
            ])
            .args(args)
            .stdin(Stdio::null());
        c
    }
    fn render(&self, template: &str, args: &[&str]) -> Output {
        self.cmd(template, args).output().unwrap()
    }
}

fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

/// Rewrites an EXR file's data and display windows to claim `w`x`h`.
fn claim_size(path: &Path, w: i32, h: i32) {
    let mut bytes = std::fs::read(path).unwrap();
    for name in [&b"dataWindow\0box2i\0"[..], &b"displayWindow\0box2i\0"[..]] {
        let at = bytes.windows(name.len()).position(|x| x == name).unwrap() + name.len() + 4;
        for (k, v) in [0i32, 0, w - 1, h - 1].iter().enumerate() {
            bytes[at + 4 * k..at + 4 * k + 4].copy_from_slice(&v.to_le_bytes());
        }
    }
    std::fs::write(path, bytes).unwrap();
}

/// Whether a process runs (a zombie does not count).
fn alive(pid: i32) -> bool {
    std::fs::read_to_string(format!("/proc/{pid}/stat")).is_ok_and(|s| {
        s.rsplit_once(')')
            .is_some_and(|(_, t)| !t.trim_start().starts_with('Z'))
    })
}

fn wait_gone(pid: i32) -> bool {
    let start = Instant::now();
    while alive(pid) {
        if start.elapsed() > Duration::from_secs(5) {
            return false;
        }
        std::thread::sleep(Duration::from_millis(20));
    }
    true
}

fn wait_for_file(p: &Path) -> String {
    let start = Instant::now();
    loop {
        if let Ok(s) = std::fs::read_to_string(p)
            && s.ends_with('\n')
        {
            return s;
        }
        assert!(
            start.elapsed() < Duration::from_secs(30),
            "{} never appeared",
            p.display()
        );
        std::thread::sleep(Duration::from_millis(10));
    }
}

#[test]
fn an_iteration_image_claiming_65535x65535_fails_its_iteration_only() {
    let d = Dir::new();
    write_exr(&d.p("huge.exr"), &Image::new(4, 3)).unwrap();
    claim_size(&d.p("huge.exr"), 65535, 65535);
    let t =
        "sh -c 'if [ {iteration} = 2 ]; then cp huge.exr {output}; else cp good.exr {output}; fi'";
    let o = d.render(t, &["-n", "4", "-o", "out.exr", "--report", "run.json"]);
    let e = stderr(&o);
    assert!(o.status.success(), "{e}");
    assert!(
        e.contains("iteration 2 failed") && e.contains("claims a 65535x65535 image"),
        "{e}"
    );
    let report: serde_json::Value =
        serde_json::from_slice(&std::fs::read(d.p("run.json")).unwrap()).unwrap();
    assert_eq!(report["totals"]["averaged"], 3);
    // The size is known from --size: a larger claim fails before reading.
    let o = d.render(
        "cp huge.exr {output}",
        &["-n", "1", "--size", "4x3", "-o", "x.exr"],
    );
    assert_eq!(o.status.code(), Some(1), "{}", stderr(&o));
    assert!(stderr(&o).contains("expected 4x3"), "{}", stderr(&o));
    assert!(!d.p("x.exr").exists());
}

#[test]
fn a_crafted_checkpoint_or_part_is_refused_without_allocating() {
    let d = Dir::new();
    let o = d.render(
        GOOD,
        &["-n", "2", "--range", "1..2", "--partial", "part.ppmacc"],
    );
    assert!(o.status.success(), "{}", stderr(&o));
    let mut bytes = std::fs::read(d.p("part.ppmacc")).unwrap();
    let hlen = u64::from_le_bytes(bytes[8..16].try_into().unwrap()) as usize;
    let at = 16 + hlen;
    bytes[at..at + 8].copy_from_slice(&(1u64 << 40).to_le_bytes());
    std::fs::write(d.p("crafted.ppmacc"), &bytes).unwrap();
    let m = Command::new(BIN)
        .current_dir(d.0.path())
        .args(["merge", "crafted.ppmacc", "-o", "m.exr"])
        .output()
        .unwrap();
    let e = stderr(&m);
    assert_eq!(m.status.code(), Some(2), "{e}");
    assert!(
        e.contains("claims a 1099511627776x3 image") && e.contains("does not match its length"),
        "{e}"
    );
    std::fs::create_dir(d.p("ck")).unwrap();
    std::fs::copy(d.p("crafted.ppmacc"), d.p("ck/checkpoint.ppmacc")).unwrap();
    let r = d.render(
        GOOD,
        &["-n", "2", "--checkpoint", "ck", "--resume", "-o", "r.exr"],
    );
    assert_eq!(r.status.code(), Some(2), "{}", stderr(&r));
    assert!(
        stderr(&r).contains("does not match its length"),
        "{}",
        stderr(&r)
    );
    assert!(!d.p("m.exr").exists() && !d.p("r.exr").exists());
}

#[test]
fn what_a_successful_iteration_leaves_running_is_killed() {
    let d = Dir::new();
    let t = "sh -c 'sleep 60 & echo $! > bg.pid; cp good.exr {output}'";
    let o = d.render(t, &["-n", "1", "-o", "out.exr"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let pid: i32 = std::fs::read_to_string(d.p("bg.pid"))
        .unwrap()
        .trim()
        .parse()
        .unwrap();
    assert!(
        wait_gone(pid),
        "the iteration's background process {pid} survived it"
    );
}

#[test]
fn a_renderer_dies_with_a_driver_killed_with_sigkill() {
    let d = Dir::new();
    let t = "sh -c 'echo $$ > leader.pid; exec sleep 60' {output}";
    let mut child = d
        .cmd(t, &["-n", "1", "-o", "out.exr"])
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    let pid: i32 = wait_for_file(&d.p("leader.pid")).trim().parse().unwrap();
    child.kill().unwrap();
    child.wait().unwrap();
    assert!(wait_gone(pid), "the renderer {pid} outlived the driver");
}

#[test]
fn a_huge_failing_log_is_quoted_from_its_tail_only() {
    let d = Dir::new();
    // 256 MiB of output, then a last line and a failure.
    let t = "sh -c 'head -c 268435456 /dev/zero | tr \"\\0\" x; echo; echo the last words; exit 3' {output}";
    let o = d.render(t, &["-n", "1", "-o", "out.exr"]);
    let e = stderr(&o);
    assert_eq!(o.status.code(), Some(1));
    assert!(
        e.contains("exited with status 3") && e.contains("the last words"),
        "{}",
        &e[e.len().saturating_sub(300)..]
    );
    assert!(e.len() < 20_000, "the message quotes {} bytes", e.len());
    // The driver's peak memory stayed far below the log's size.
    // SAFETY: getrusage writes into the struct we own.
    let peak_kib = unsafe {
        let mut u: libc::rusage = std::mem::zeroed();
        libc::getrusage(libc::RUSAGE_CHILDREN, &mut u);
        u.ru_maxrss
    };
    assert!(
        peak_kib < 128 * 1024,
        "a child's peak RSS was {peak_kib} KiB"
    );
}

/// Runs the built-in backend on the main example with `args`.
fn builtin(args: &[&str]) -> Output {
    let scene = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/examples/cornell-caustic/scene.xml"
    );
    let d = tempfile::tempdir().unwrap();
    let o = Command::new(BIN)
        .current_dir(d.path())
        .args(["render", scene, "-n", "1", "-o", "out.exr"])
        .args(args)
        .stdin(Stdio::null())
        .output()
        .unwrap();
    assert!(o.status.code() != Some(0) || d.path().join("out.exr").exists());
    if o.status.code() == Some(2) {
        assert!(!d.path().join("out.exr").exists(), "exit 2 wrote an image");
    }
    o
}

/// Sizes that pass the parsers but not the machine: refused up front, with
/// the memory figure, instead of an abort on allocation. Each runs under an
/// address-space limit of 4 GB (`ulimit -v`), so the outcome does not depend
/// on the machine's memory.
#[test]
fn runs_too_big_for_the_memory_are_refused_before_rendering() {
    let scene = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/examples/cornell-caustic/scene.xml"
    );
    for args in [
        "--size 16384x16384",
        "-D spp=4294967295",
        "-D res=100000",
        "-D res=5000",
    ] {
        let d = tempfile::tempdir().unwrap();
        let o = Command::new("sh")
            .current_dir(d.path())
            .arg("-c")
            .arg(format!(
                "ulimit -v 4000000 && exec {BIN} render {scene} {args} -n 1 -o out.exr"
            ))
            .output()
            .unwrap();
        let e = stderr(&o);
        assert_eq!(o.status.code(), Some(2), "{args}: {e}");
        assert!(
            e.contains("this run needs about") && e.contains("GB are available"),
            "{args}: {e}"
        );
        assert!(!d.path().join("out.exr").exists());
    }
}

#[test]
fn jobs_and_radii_outside_what_the_machine_resolves() {
    let o = builtin(&["--jobs", "100000"]);
    assert_eq!(o.status.code(), Some(2));
    assert!(
        stderr(&o).contains("at most 1024 iterations can run at once"),
        "{}",
        stderr(&o)
    );
    for r in ["1e-300", "1e-9"] {
        let o = builtin(&["--radius", r]);
        assert_eq!(o.status.code(), Some(2), "{r}");
        assert!(
            stderr(&o).contains("below what the renderer's f32 coordinates resolve"),
            "{}",
            stderr(&o)
        );
    }
    let o = builtin(&["--radius", "1e30", "--photons", "1000", "-D", "res=8"]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(
        stderr(&o).contains("exceeds the scene's bounding radius"),
        "{}",
        stderr(&o)
    );
}

/// Outputs that would destroy an input or each other, or be written in
/// another format than their name says, are refused before anything runs.
#[test]
fn outputs_never_clobber_inputs_or_each_other() {
    let d = Dir::new();
    std::fs::copy(d.p("scene.txt"), d.p("scene.exr")).unwrap();
    let t = GOOD;
    let cases: [(&[&str], &str); 6] = [
        (
            &["-o", "x.exr", "--partial", "x.exr"],
            "--output and --partial are the same file",
        ),
        (
            &["-o", "x.exr", "--report", "./x.exr"],
            "--output and --report are the same file",
        ),
        (
            &["-o", "x.exr", "--std-error", "x.exr"],
            "--output and --std-error are the same file",
        ),
        (&["-o", "out.png"], "give the file a .exr name"),
        (&["--preview", "p.exr"], "give the file a .png name"),
        (
            &["-o", "se.exr", "--std-error", "se.png"],
            "give the file a .exr name",
        ),
    ];
    for (args, says) in cases {
        let o = d.render(t, args);
        assert_eq!(o.status.code(), Some(2), "{args:?}: {}", stderr(&o));
        assert!(stderr(&o).contains(says), "{args:?}: {}", stderr(&o));
    }
    // The scene itself, under another name through a link.
    std::os::unix::fs::symlink("scene.exr", d.p("alias.exr")).unwrap();
    let o = Command::new(BIN)
        .current_dir(d.0.path())
        .args([
            "render",
            "scene.exr",
            "--backend",
            "command",
            "--radius",
            "0.1",
            "--command",
            t,
            "-o",
            "alias.exr",
        ])
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(stderr(&o).contains("is the scene file"), "{}", stderr(&o));
    assert_eq!(std::fs::read(d.p("scene.exr")).unwrap(), b"scene");
}

/// A `.pov` scene goes to the POV-Ray backend without --backend.
#[test]
fn a_pov_scene_picks_the_povray_backend() {
    let d = Dir::new();
    std::fs::write(d.p("s.pov"), "sphere { 0, 1 }\n").unwrap();
    let o = Command::new(BIN)
        .current_dir(d.0.path())
        .args(["render", "s.pov", "--radius", "0.1", "-o", "x.exr"])
        .output()
        .unwrap();
    let e = stderr(&o);
    assert_eq!(o.status.code(), Some(2), "{e}");
    assert!(
        e.contains("does not include ppm.inc") || e.contains("apt-get install povray"),
        "{e}"
    );
}

/// Re-serialises an accumulator file with `edit` applied to its JSON header
/// and to its f64 data, and a valid checksum (FNV-1a over all before it).
fn recraft(
    bytes: &[u8],
    edit: impl Fn(&mut serde_json::Value),
    data: impl Fn(&mut [u8]),
) -> Vec<u8> {
    let hlen = u64::from_le_bytes(bytes[8..16].try_into().unwrap()) as usize;
    let mut header: serde_json::Value = serde_json::from_slice(&bytes[16..16 + hlen]).unwrap();
    edit(&mut header);
    let h = serde_json::to_vec(&header).unwrap();
    let mut out = bytes[..8].to_vec();
    out.extend((h.len() as u64).to_le_bytes());
    out.extend(&h);
    let mut rest = bytes[16 + hlen..bytes.len() - 8].to_vec();
    data(&mut rest[24..]);
    out.extend(rest);
    let mut sum: u64 = 0xcbf2_9ce4_8422_2325;
    for &b in &out {
        sum = (sum ^ b as u64).wrapping_mul(0x0000_0100_0000_01b3);
    }
    out.extend(sum.to_le_bytes());
    out
}

/// Parts and checkpoints with a valid checksum but a state that does not
/// describe their sums, NaN sums, a resume that would silently keep more
/// iterations than asked, and two runs on one checkpoint directory.
#[test]
fn inconsistent_parts_short_resumes_and_shared_checkpoints_are_refused() {
    let d = Dir::new();
    let t = GOOD;
    let o = d.render(
        t,
        &["-n", "8", "--range", "1..8", "--partial", "part.ppmacc"],
    );
    assert!(o.status.success(), "{}", stderr(&o));
    let good = std::fs::read(d.p("part.ppmacc")).unwrap();
    let merge = |name: &str| {
        Command::new(BIN)
            .current_dir(d.0.path())
            .args(["merge", name, "-o", "m.exr"])
            .output()
            .unwrap()
    };
    let cases: [(&str, Vec<u8>, &str); 3] = [
        (
            "reversed.ppmacc",
            recraft(&good, |h| h["range"] = serde_json::json!([8, 1]), |_| {}),
            "is empty or starts below 1",
        ),
        (
            "nan.ppmacc",
            recraft(
                &good,
                |_| {},
                |d| d[..8].copy_from_slice(&f64::NAN.to_le_bytes()),
            ),
            "NaN or infinite",
        ),
        (
            "count.ppmacc",
            recraft(&good, |h| h["done"] = serde_json::json!([[1, 3]]), |_| {}),
            "sums 8 images but records 3",
        ),
    ];
    for (name, bytes, says) in cases {
        std::fs::write(d.p(name), bytes).unwrap();
        let o = merge(name);
        assert_eq!(o.status.code(), Some(2), "{name}: {}", stderr(&o));
        assert!(stderr(&o).contains(says), "{name}: {}", stderr(&o));
    }
    assert!(
        merge("part.ppmacc").status.success(),
        "the untouched part merges"
    );
    // A resume asking for fewer iterations than are done.
    let o = d.render(t, &["-n", "8", "--checkpoint", "ck", "-o", "a.exr"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let o = d.render(
        t,
        &["-n", "3", "--checkpoint", "ck", "--resume", "-o", "a.exr"],
    );
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(
        stderr(&o).contains("cannot resume with --iterations 3")
            && stderr(&o).contains("up to iteration 8"),
        "{}",
        stderr(&o)
    );
    // Two runs, one checkpoint directory.
    let slow = "sh -c 'sleep 0.2; cp good.exr {output}'";
    let mut first = d
        .cmd(
            slow,
            &[
                "-n",
                "50",
                "--checkpoint",
                "shared",
                "--checkpoint-every",
                "1",
                "-o",
                "s1.exr",
            ],
        )
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    // Once it has saved a checkpoint it surely holds the lock.
    wait_for_file_exists(&d.p("shared/checkpoint.ppmacc"));
    // A second run resuming the same directory while the first still runs.
    let o = d.render(
        slow,
        &[
            "-n",
            "50",
            "--checkpoint",
            "shared",
            "--resume",
            "-o",
            "s2.exr",
        ],
    );
    first.kill().unwrap();
    first.wait().unwrap();
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(
        stderr(&o).contains("another ppm-drive run is using it"),
        "{}",
        stderr(&o)
    );
}

fn wait_for_file_exists(p: &Path) {
    let start = Instant::now();
    while !p.exists() {
        assert!(
            start.elapsed() < Duration::from_secs(30),
            "{} never appeared",
            p.display()
        );
        std::thread::sleep(Duration::from_millis(10));
    }
}

/// A light whose power overflows a photon's single-precision flux is refused
/// before rendering, naming it; it used to give a black image and exit 0.
#[test]
fn a_light_too_strong_for_single_precision_is_refused() {
    let d = Dir::new();
    std::fs::write(
        d.p("s.xml"),
        r#"<scene version="3.0.0">
  <sensor type="perspective"><film type="hdrfilm"><integer name="width" value="8"/><integer name="height" value="8"/></film></sensor>
  <emitter type="point"><rgb name="intensity" value="1e37"/></emitter>
  <shape type="sphere"><float name="radius" value="2"/><boolean name="flip_normals" value="true"/></shape>
</scene>"#,
    )
    .unwrap();
    let o = Command::new(BIN)
        .current_dir(d.0.path())
        .args(["render", "s.xml", "-n", "1", "-o", "x.exr"])
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(
        stderr(&o).contains("light 1 of the scene emits 1.257e38 W"),
        "{}",
        stderr(&o)
    );
    assert!(!d.p("x.exr").exists());
}

/// The scratch directory of a run killed with SIGKILL is removed by the
/// next run.
#[test]
fn a_killed_runs_scratch_is_removed_by_the_next_run() {
    let mut child = Command::new("true").spawn().unwrap();
    let dead = child.id();
    child.wait().unwrap();
    let stale = std::env::temp_dir().join(format!("ppm-drive-run-{dead}-leftover"));
    std::fs::create_dir_all(stale.join("inner")).unwrap();
    let d = Dir::new();
    let o = d.render(GOOD, &["-n", "1", "-o", "x.exr"]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(!stale.exists(), "{} is still there", stale.display());
}

/// Thousands of iterations per second with checkpoints: the time budget
/// ends the run on time (a wide margin: no test may depend on the
/// machine's speed), memory and the report stay small, and every record
/// reaches --records.
#[test]
fn a_fast_run_with_checkpoints_keeps_its_deadline_and_stays_small() {
    let scene = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/examples/cornell-caustic/scene.xml"
    );
    let d = tempfile::tempdir().unwrap();
    let t0 = Instant::now();
    let o = Command::new(BIN)
        .current_dir(d.path())
        .args([
            "render",
            scene,
            "--size",
            "1x1",
            "--photons",
            "1",
            "--radius",
            "0.05",
            "--time",
            "2s",
            "--checkpoint",
            "ck",
            "--checkpoint-every",
            "1",
            "--report",
            "r.json",
            "--records",
            "all.jsonl",
            "-o",
            "out.exr",
        ])
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(
        t0.elapsed() < Duration::from_secs(30),
        "a 2 s budget took {:?}",
        t0.elapsed()
    );
    let report: serde_json::Value =
        serde_json::from_slice(&std::fs::read(d.path().join("r.json")).unwrap()).unwrap();
    let averaged = report["totals"]["averaged"].as_u64().unwrap();
    assert!(averaged > 20, "only {averaged} iterations");
    assert!(report["iterations"].as_array().unwrap().len() <= 256);
    let lines = std::fs::read_to_string(d.path().join("all.jsonl"))
        .unwrap()
        .lines()
        .count() as u64;
    assert_eq!(lines, averaged, "every record is in --records");
    assert!(
        std::fs::metadata(d.path().join("ck/checkpoint.ppmacc"))
            .unwrap()
            .len()
            < 200_000
    );
}
