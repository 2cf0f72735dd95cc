//! The `ppm-drive` binary's refusals, through the `command` backend
//! driving tests/fixtures/fake_renderer.py: bad input gets one line, exit 2
//! and no output; `merge` checks its parts; `schedule` prints the predicted
//! convergence; `--help` explains the flags. The runs themselves (outputs,
//! failures, signals, resume, time budgets, a full disk) are in
//! `tests/cli.rs`.

mod common;
mod fake;

use fake::{BIN, Dir, assert_image_close, expected_mean, stderr, template};
use ppm_drive::schedule::{self, Dim};
use std::process::Command;

fn bad_input_gets_one_line_exit_2_and_no_output() {
    let good = template("");
    // `render SCENE --backend command --command T --radius 0.1 EXTRA` (the
    // radius unless EXTRA gives one).
    let command = |scene: &str, extra: &[&str]| -> Vec<String> {
        let mut v: Vec<String> = ["render", scene, "--backend", "command", "--command", &good]
            .iter()
            .map(|s| s.to_string())
            .collect();
        if !extra.contains(&"--radius") {
            v.extend(["--radius".to_string(), "0.1".to_string()]);
        }
        v.extend(extra.iter().map(|s| s.to_string()));
        v
    };
    // The same with scene.txt and 2 iterations.
    let base = |extra: &[&str]| command("scene.txt", &[&["-n", "2"], extra].concat());
    let cases: Vec<(Vec<String>, &str)> = vec![
        (
            base(&["--alpha", "1.5"]),
            "--alpha must be strictly between 0 and 1",
        ),
        (
            base(&["--alpha", "0"]),
            "--alpha must be strictly between 0 and 1",
        ),
        (
            base(&["--radius", "-1"]),
            "--radius must be a positive finite radius",
        ),
        (
            base(&["--radius", "inf"]),
            "--radius must be a positive finite radius",
        ),
        (
            base(&["--radius", "NaN"]),
            "--radius must be a positive finite radius",
        ),
        (
            command("scene.txt", &["-n", "0"]),
            "--iterations must be at least 1",
        ),
        (
            command("scene.txt", &["--time", "0s"]),
            "--time is an empty budget",
        ),
        (
            command("scene.txt", &["--time", "soon"]),
            "--time: 'soon' is not a duration",
        ),
        (
            command("missing.xml", &[]),
            "scene file missing.xml does not exist",
        ),
        (
            vec![
                "render".into(),
                "scene.txt".into(),
                "--backend".into(),
                "nope".into(),
            ],
            "unknown backend 'nope'",
        ),
        (
            vec![
                "render".into(),
                "scene.txt".into(),
                "--backend".into(),
                "command".into(),
            ],
            "--backend command needs --command",
        ),
        (
            vec![
                "render".into(),
                "scene.txt".into(),
                "--backend".into(),
                "command".into(),
                "--command".into(),
                "no-such-renderer-xyz {output}".into(),
                "--radius".into(),
                "0.1".into(),
            ],
            "program 'no-such-renderer-xyz' from --command is not installed",
        ),
        (
            vec![
                "render".into(),
                "scene.txt".into(),
                "--backend".into(),
                "command".into(),
                "--command".into(),
                "/usr/bin/povray-missing/povray {output}".into(),
                "--radius".into(),
                "0.1".into(),
            ],
            "apt-get install povray",
        ),
        (
            vec![
                "render".into(),
                "scene.txt".into(),
                "--backend".into(),
                "command".into(),
                "--command".into(),
                good.clone(),
            ],
            "--radius is required with --backend command",
        ),
        (
            base(&["-o", "no/such/dir/out.exr"]),
            "--output no/such/dir/out.exr: directory no/such/dir does not exist",
        ),
        (base(&["--report", "."]), "--report .: . is a directory"),
        (
            base(&["--range", "1..5", "--partial", "p.ppmacc"]),
            "--range 1..5 lies outside the run's iterations 1..2",
        ),
        (base(&["--range", "1..2"]), "give --partial FILE"),
        (
            base(&["--resume", "--checkpoint", "ck"]),
            "--resume: no checkpoint in ck",
        ),
        (base(&["--kernel", "triangle"]), "unknown kernel 'triangle'"),
        (base(&["--size", "0x4"]), "--size 0x4 must be between"),
        (
            base(&["-D", "novalue"]),
            "-D 'novalue' must have the form name=value",
        ),
        (base(&["--jobs", "0"]), "--jobs must be at least 1"),
    ];
    for (args, want) in cases {
        let d = Dir::new();
        let o = d.run(&args.iter().map(|s| s.as_str()).collect::<Vec<_>>());
        let err = stderr(&o);
        assert_eq!(o.status.code(), Some(2), "{args:?}: {err}");
        assert!(err.contains(want), "{args:?}: expected '{want}' in: {err}");
        if !err.contains("For more information") {
            assert_eq!(err.trim_end().lines().count(), 1, "one line: {err}");
        }
        assert_eq!(d.files(), ["scene.txt"], "{args:?} left files behind");
    }
}

fn merge_checks_its_parts() {
    let d = Dir::new();
    for (range, part) in [
        ("1..4", "a.ppmacc"),
        ("5..6", "b.ppmacc"),
        ("9..10", "c.ppmacc"),
    ] {
        let o = d.render("", &["-n", "10", "--range", range, "--partial", part, "-q"]);
        assert!(o.status.success(), "{}", stderr(&o));
        assert!(
            !d.p("ppm-drive.exr").exists(),
            "a partial run writes no image unless asked"
        );
    }
    let o = d.run(&[
        "merge",
        "a.ppmacc",
        "b.ppmacc",
        "c.ppmacc",
        "-o",
        "m.exr",
        "--partial",
        "m.ppmacc",
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(
        stderr(&o).contains("warning: iterations 7..8 of the run are missing"),
        "{}",
        stderr(&o)
    );
    let o = d.run(&[
        "merge",
        "a.ppmacc",
        "b.ppmacc",
        "c.ppmacc",
        "-o",
        "m2.exr",
        "--complete",
    ]);
    assert_eq!(o.status.code(), Some(2));
    assert!(stderr(&o).contains("iterations 7..8 are missing"));
    assert!(!d.p("m2.exr").exists());
    // Finish the run and check the merge against the average of all ten.
    let o = d.render(
        "",
        &["-n", "10", "--range", "7..8", "--partial", "d.ppmacc", "-q"],
    );
    assert!(o.status.success());
    let o = d.run(&[
        "merge",
        "m.ppmacc",
        "d.ppmacc",
        "-o",
        "all.exr",
        "--complete",
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert_image_close(
        &d.p("all.exr"),
        &expected_mean(10, 0, 0.1, 0.7, false),
        1e-6,
    );

    let o = d.run(&["merge", "a.ppmacc", "m.ppmacc", "-o", "x.exr"]);
    assert_eq!(o.status.code(), Some(2));
    assert!(
        stderr(&o).contains("overlap in iterations 1..4"),
        "{}",
        stderr(&o)
    );
    let o = d.render(
        "",
        &[
            "-n",
            "10",
            "--seed",
            "3",
            "--range",
            "7..8",
            "--partial",
            "other.ppmacc",
            "-q",
        ],
    );
    assert!(o.status.success());
    let o = d.run(&["merge", "a.ppmacc", "other.ppmacc", "-o", "x.exr"]);
    assert_eq!(o.status.code(), Some(2));
    assert!(stderr(&o).contains("seed differs"), "{}", stderr(&o));
    std::fs::write(d.p("junk.ppmacc"), b"garbage").unwrap();
    let o = d.run(&["merge", "junk.ppmacc", "-o", "x.exr"]);
    assert_eq!(o.status.code(), Some(2));
    assert!(
        stderr(&o).contains("not a valid ppm-drive accumulator"),
        "{}",
        stderr(&o)
    );
    assert!(!d.p("x.exr").exists());
}

fn schedule_prints_the_predicted_convergence() {
    let d = Dir::new();
    let o = d.run(&[
        "schedule",
        "--alpha",
        "0.5",
        "--radius",
        "2",
        "-n",
        "1000000000000",
        "--format",
        "csv",
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let text = String::from_utf8(o.stdout).unwrap();
    let lines: Vec<&str> = text.lines().collect();
    assert!(lines[0].starts_with("iteration,radius,var_ratio,mean_var_ratio"));
    let last: Vec<f64> = lines
        .last()
        .unwrap()
        .split(',')
        .map(|v| v.parse().unwrap())
        .collect();
    assert_eq!(last[0], 1e12);
    assert_eq!(
        last[1],
        schedule::radius(2.0, 1_000_000_000_000, 0.5, Dim::Surface)
    );
    assert_eq!(
        last[3],
        schedule::mean_variance_ratio(1_000_000_000_000, 0.5)
    );
    assert!(lines.len() < 60, "large N prints a 1-2-5 selection");
    for l in &lines[1..] {
        assert!(
            l.split(',')
                .all(|v| v.parse::<f64>().is_ok_and(f64::is_finite)),
            "{l}"
        );
    }
    let o = d.run(&["schedule", "-n", "5", "--dim", "3", "--format", "json"]);
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(v["rows"].as_array().unwrap().len(), 5);
    assert_eq!(
        v["rows"][1]["radius"].as_f64().unwrap(),
        schedule::radius(1.0, 2, 0.7, Dim::Volume)
    );
    let o = d.run(&["schedule", "-n", "3"]);
    assert!(String::from_utf8(o.stdout).unwrap().contains("Var_avg"));
    let o = d.run(&["schedule", "-n", "3", "--alpha", "1"]);
    assert_eq!(o.status.code(), Some(2));
}

fn help_explains_the_flags() {
    let o = Command::new(BIN)
        .args(["render", "--help"])
        .output()
        .unwrap();
    let h = String::from_utf8(o.stdout)
        .unwrap()
        .split_whitespace()
        .collect::<Vec<_>>()
        .join(" ");
    for want in [
        "--alpha",
        "2/3 is MSE-optimal",
        "{radius}",
        "--checkpoint",
        "--range",
        "--partial",
        "--time",
        "Examples:",
    ] {
        assert!(h.contains(want), "render --help lacks {want}");
    }
}

fn main() -> std::process::ExitCode {
    let python = common::Need::program("python3", "apt-get install python3");
    let mut all = trials!(&python;
        bad_input_gets_one_line_exit_2_and_no_output,
        merge_checks_its_parts,
    );
    all.extend(trials!(&common::Need::nothing();
        schedule_prints_the_predicted_convergence,
        help_explains_the_flags,
    ));
    common::run(all)
}
