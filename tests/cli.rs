//! The `ppm-drive` binary end to end, through the `command` backend driving
//! tests/fixtures/fake_renderer.py (a tiny Python program that writes
//! OpenEXR files): outputs, reports, failure modes, bad input, signals,
//! resume, merge and the schedule table.

mod common;
mod fake;

use fake::{Dir, assert_image_close, expected_mean, stderr, template};

use ppm_drive::accum::Accumulator;
use ppm_drive::image::read_exr;
use ppm_drive::schedule::{self, Dim};
use ppm_drive::seed::iteration_seed;
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

fn renders_the_average_of_the_black_box_iterations() {
    let d = Dir::new();
    let o = d.render(
        "",
        &[
            "-n",
            "6",
            "--seed",
            "5",
            "--alpha",
            "0.6",
            "--preview",
            "p.png",
            "--std-error",
            "se.exr",
            "--report",
            "r.json",
        ],
    );
    assert!(o.status.success(), "{}", stderr(&o));
    assert_image_close(
        &d.p("ppm-drive.exr"),
        &expected_mean(6, 5, 0.1, 0.6, false),
        1e-6,
    );
    let se = read_exr(&d.p("se.exr"), None).unwrap();
    // Uniform noise of width 1: the standard error of 6 samples is about 1/sqrt(12*6) = 0.118.
    let mean_se: f64 = se.data.iter().map(|&v| v as f64).sum::<f64>() / se.data.len() as f64;
    assert!(
        (0.08..0.16).contains(&mean_se),
        "mean standard error {mean_se}"
    );
    let png = std::fs::read(d.p("p.png")).unwrap();
    assert_eq!(&png[1..4], b"PNG");
    let report: serde_json::Value =
        serde_json::from_slice(&std::fs::read(d.p("r.json")).unwrap()).unwrap();
    assert_eq!(report["totals"]["averaged"], 6);
    for it in report["iterations"].as_array().unwrap() {
        let i = it["index"].as_u64().unwrap();
        assert_eq!(it["seed"].as_u64().unwrap(), iteration_seed(5, i));
        assert_eq!(
            it["radius"].as_f64().unwrap(),
            schedule::radius(0.1, i, 0.6, Dim::Surface)
        );
        assert!(it["seconds"].as_f64().unwrap() > 0.0);
    }
    // Not a terminal: no progress bar, just the summary.
    let err = stderr(&o);
    assert!(err.starts_with("averaged 6 iterations"), "{err}");
    assert!(!err.contains('\r'));
    assert_eq!(
        d.files(),
        ["p.png", "ppm-drive.exr", "r.json", "scene.txt", "se.exr"]
    );
}

fn reads_half_float_and_rgba_exr() {
    let d = Dir::new();
    let o = d.render("--half --rgba", &["-n", "3", "-o", "h.exr", "--quiet"]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(
        o.stderr.is_empty(),
        "--quiet prints nothing: {}",
        stderr(&o)
    );
    assert_image_close(&d.p("h.exr"), &expected_mean(3, 0, 0.1, 0.7, true), 1e-6);
}

fn job_count_does_not_change_the_sums() {
    let d = Dir::new();
    for j in ["1", "3"] {
        let o = d.render(
            "",
            &[
                "-n",
                "7",
                "-j",
                j,
                "--partial",
                &format!("j{j}.ppmacc"),
                "-q",
            ],
        );
        assert!(o.status.success(), "{}", stderr(&o));
    }
    let (a, _) = Accumulator::load(&d.p("j1.ppmacc")).unwrap();
    let (b, _) = Accumulator::load(&d.p("j3.ppmacc")).unwrap();
    for (x, y) in a.sums().iter().zip(b.sums()) {
        assert!(((x - y) / y).abs() <= 1e-12);
    }
}

fn failed_iterations_are_reported_and_the_run_goes_on() {
    let d = Dir::new();
    let o = d.render("--mode fail-on:2", &["-n", "4", "--report", "r.json"]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(
        stderr(&o).contains("warning: iteration 2 failed"),
        "{}",
        stderr(&o)
    );
    let report: serde_json::Value =
        serde_json::from_slice(&std::fs::read(d.p("r.json")).unwrap()).unwrap();
    let it2 = report["iterations"]
        .as_array()
        .unwrap()
        .iter()
        .find(|r| r["index"] == 2)
        .unwrap()
        .clone();
    assert_eq!(it2["status"], "failed");
    let reason = it2["reason"].as_str().unwrap();
    assert!(
        reason.contains("exited with status 3") && reason.contains("simulated crash"),
        "{reason}"
    );
    assert_eq!(report["totals"]["averaged"], 3);

    let o = d.render(
        "--mode nan-on:1",
        &["-n", "2", "--report", "r2.json", "-o", "n.exr"],
    );
    assert!(o.status.success());
    let r = std::fs::read_to_string(d.p("r2.json")).unwrap();
    assert!(r.contains("1 NaN and 0 infinite values"), "{r}");
}

fn every_iteration_failing_exits_1_and_writes_nothing() {
    for mode in ["noout", "crash", "wrong-size-always"] {
        let d = Dir::new();
        let extra = if mode == "wrong-size-always" {
            "--mode nan".to_string()
        } else {
            format!("--mode {mode}")
        };
        let o = d.render(&extra, &["-n", "10", "--report", "r.json"]);
        assert_eq!(o.status.code(), Some(1), "{mode}: {}", stderr(&o));
        let last = stderr(&o).lines().last().unwrap().to_string();
        assert!(
            last.starts_with("error: stopping: 5 iterations failed in a row"),
            "{last}"
        );
        assert!(!d.p("ppm-drive.exr").exists());
    }
}

fn wait_for(path: &Path, limit: Duration) {
    let t = Instant::now();
    while !path.exists() {
        assert!(t.elapsed() < limit, "{} never appeared", path.display());
        std::thread::sleep(Duration::from_millis(20));
    }
}

fn signal(child: &std::process::Child, sig: i32) {
    // SAFETY: kill(2) on our own child process.
    unsafe {
        libc::kill(child.id() as i32, sig);
    }
}

fn sigint_and_sigkill_lose_nothing_and_resume_gives_the_same_image() {
    let d = Dir::new();
    let t = template("--mode sleep:0.15");
    let args = |ck: &str| -> Vec<String> {
        [
            "render",
            "scene.txt",
            "--backend",
            "command",
            "--command",
            &t,
            "--radius",
            "0.1",
            "-n",
            "24",
            "-j",
            "2",
            "--checkpoint",
            ck,
            "--checkpoint-every",
            "2",
            "-o",
            &format!("{ck}.exr"),
        ]
        .iter()
        .map(|s| s.to_string())
        .collect()
    };
    // Reference: uninterrupted.
    let o = d.run(&args("ref").iter().map(|s| s.as_str()).collect::<Vec<_>>());
    assert!(o.status.success(), "{}", stderr(&o));

    // SIGINT: exits 130 after writing the average and a checkpoint.
    let a = args("int");
    let child = d
        .cmd(&a.iter().map(|s| s.as_str()).collect::<Vec<_>>())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    wait_for(&d.p("int/checkpoint.ppmacc"), Duration::from_secs(30));
    signal(&child, libc::SIGINT);
    let o = child.wait_with_output().unwrap();
    assert_eq!(o.status.code(), Some(130), "{}", stderr(&o));
    assert!(
        stderr(&o).contains("--resume --checkpoint int"),
        "{}",
        stderr(&o)
    );
    assert!(d.p("int.exr").exists());
    let (partial, _) = Accumulator::load(&d.p("int/checkpoint.ppmacc")).unwrap();
    assert!(partial.count < 24, "interrupted early: {}", partial.count);

    // SIGKILL: no chance to clean up; the last periodic checkpoint survives.
    let k = args("kill");
    let mut child = d
        .cmd(&k.iter().map(|s| s.as_str()).collect::<Vec<_>>())
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    wait_for(&d.p("kill/checkpoint.ppmacc"), Duration::from_secs(30));
    signal(&child, libc::SIGKILL);
    child.wait().unwrap();
    let (partial, _) =
        Accumulator::load(&d.p("kill/checkpoint.ppmacc")).expect("checkpoint is never corrupt");
    assert!(partial.count >= 2 && partial.count < 24);

    let (want, _) = Accumulator::load(&d.p("ref/checkpoint.ppmacc")).unwrap();
    for ck in ["int", "kill"] {
        let mut a = args(ck);
        a.push("--resume".into());
        let o = d.run(&a.iter().map(|s| s.as_str()).collect::<Vec<_>>());
        assert!(o.status.success(), "{ck}: {}", stderr(&o));
        let (got, _) = Accumulator::load(&d.p(&format!("{ck}/checkpoint.ppmacc"))).unwrap();
        assert_eq!(got.count, 24);
        for (x, y) in got.sums().iter().zip(want.sums()) {
            assert!(((x - y) / y).abs() <= 1e-12, "{ck}: {x} vs {y}");
        }
    }
    // A fresh run into a used checkpoint directory is refused.
    let o = d.run(&args("ref").iter().map(|s| s.as_str()).collect::<Vec<_>>());
    assert_eq!(o.status.code(), Some(2));
    assert!(stderr(&o).contains("already holds a checkpoint"));
}

/// Time limits with margins a loaded machine cannot break: the iterations
/// that must finish take a fraction of a second, the one that must be cut
/// hangs for a minute, and the limits lie between (10 s, 5 s).
fn time_budget_and_iteration_timeout() {
    let d = Dir::new();
    let t0 = Instant::now();
    let o = d.render(
        "--mode sleep-on:2:60",
        &[
            "--time",
            "10s",
            "-j",
            "1",
            "--at-deadline",
            "drop",
            "--report",
            "r.json",
        ],
    );
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(
        t0.elapsed() < Duration::from_secs(40),
        "the deadline cut the hung iteration"
    );
    let report: serde_json::Value =
        serde_json::from_slice(&std::fs::read(d.p("r.json")).unwrap()).unwrap();
    assert_eq!(report["totals"]["averaged"], 1, "{report}");
    assert_eq!(report["totals"]["dropped"], 1, "{report}");
    assert_eq!(report["parameters"]["time_budget_seconds"], 10.0);

    let t0 = Instant::now();
    let o = d.render(
        "--mode sleep-on:2:60",
        &[
            "-n",
            "3",
            "-j",
            "1",
            "--iteration-timeout",
            "5s",
            "--report",
            "t.json",
            "-o",
            "t.exr",
        ],
    );
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(
        t0.elapsed() < Duration::from_secs(40),
        "the hung renderer was killed"
    );
    let r = std::fs::read_to_string(d.p("t.json")).unwrap();
    assert!(r.contains("timed out after 5.0 s"), "{r}");
}

fn a_full_disk_is_reported_and_the_iterations_are_kept() {
    let d = Dir::new();
    let full = d.p("full");
    std::fs::create_dir(&full).unwrap();
    let mounted = Command::new("mount")
        .args(["-t", "tmpfs", "-o", "size=64k", "tmpfs"])
        .arg(&full)
        .status()
        .is_ok_and(|s| s.success());
    if !mounted {
        let msg = "cannot mount a small tmpfs (needs root) to simulate a full disk";
        assert!(
            std::env::var("PPM_DRIVE_NO_SKIP").map_or(true, |v| v != "1"),
            "PPM_DRIVE_NO_SKIP=1 but {msg}"
        );
        eprintln!("SKIPPED: {msg}");
        return;
    }
    struct Unmount(PathBuf);
    impl Drop for Unmount {
        fn drop(&mut self) {
            let _ = Command::new("umount").arg(&self.0).status();
        }
    }
    let _guard = Unmount(full.clone());
    // A 128x128 float image (~200 kB) cannot fit in 64 kB.
    let o = d.render(
        "--width 128 --height 128",
        &["-n", "3", "-o", "full/out.exr"],
    );
    assert_eq!(o.status.code(), Some(1), "{}", stderr(&o));
    let err = stderr(&o);
    assert!(err.contains("No space left on device"), "{err}");
    assert!(err.contains("ppm-drive merge"), "{err}");
    assert_eq!(
        std::fs::read_dir(&full).unwrap().count(),
        0,
        "no partial output or temporary file is left"
    );
    // The finished iterations are recoverable.
    let ck = d.p("full/out.exr.checkpoint/checkpoint.ppmacc");
    assert!(!ck.exists());
    let line = err.lines().last().unwrap();
    let saved = line
        .split("saved in ")
        .nth(1)
        .unwrap()
        .split(':')
        .next()
        .unwrap();
    let o = d.run(&[
        "merge",
        &format!("{saved}/checkpoint.ppmacc"),
        "-o",
        "recovered.exr",
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert_eq!(read_exr(&d.p("recovered.exr"), None).unwrap().width, 128);
}

fn main() -> std::process::ExitCode {
    let python = common::Need::program("python3", "apt-get install python3");
    let all = trials!(&python;
        renders_the_average_of_the_black_box_iterations,
        reads_half_float_and_rgba_exr,
        job_count_does_not_change_the_sums,
        failed_iterations_are_reported_and_the_run_goes_on,
        every_iteration_failing_exits_1_and_writes_nothing,
        sigint_and_sigkill_lose_nothing_and_resume_gives_the_same_image,
        time_budget_and_iteration_timeout,
        a_full_disk_is_reported_and_the_iterations_are_kept,
    );
    common::run(all)
}
