//! The measuring commands through the binary: `compare` against
//! hand-computed values and its bad inputs; `bench`, `convergence` and
//! `demo memoryless` on the command backend driving
//! `tests/fixtures/model_renderer.pl`, a stand-in photon mapper whose error
//! model is known (each sample 1 + B r^2 + noise of variance S^2 / r^2: the
//! expected error and the variance of paper Eqs. 4-5). Perl is part of
//! every Debian system (perl-base is essential), and starts in milliseconds,
//! so thousands of iterations take seconds. `harness = false`: without perl
//! the tests that need it show as `ignored (SKIPPED: ...)`.

mod common;

use ppm_drive::image::{Image, write_exr};
use std::path::{Path, PathBuf};
use std::process::{Command, Output, Stdio};

const BIN: &str = env!("CARGO_BIN_EXE_ppm-drive");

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

fn model() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/fixtures/model_renderer.pl")
}

/// The command template of the model renderer: a W x H image with bias
/// B r^2 and noise S / r.
fn model_command(w: usize, h: usize, b: f64, s: f64) -> String {
    format!(
        "perl {} {{seed32}} {{radius}} {w} {h} {b} {s} {{output}}",
        model().display()
    )
}

/// The exact image of the model (1 everywhere), and the empty scene file
/// the command backend is given.
fn truth(dir: &Path, w: usize, h: usize) -> PathBuf {
    let p = dir.join("truth.exr");
    write_exr(&p, &Image::from_fn(w, h, |_, _| [1.0; 3])).unwrap();
    std::fs::write(dir.join("scene.txt"), "").unwrap();
    p
}

fn png_size(path: &Path) -> (u32, u32) {
    let d = png::Decoder::new(std::io::BufReader::new(std::fs::File::open(path).unwrap()));
    let r = d.read_info().unwrap();
    (r.info().width, r.info().height)
}

fn compare_gives_the_hand_computed_measures_and_refuses_other_shapes() {
    let d = tempfile::tempdir().unwrap();
    let px = [[1.0, 2.0, 0.0], [0.5, 0.5, 4.0]];
    let b = Image::from_fn(2, 1, |x, _| px[x]);
    let a = Image::from_fn(2, 1, |x, _| {
        if x == 0 {
            [2.0, 2.0, 0.0]
        } else {
            [0.5, 0.5, 2.0]
        }
    });
    write_exr(&d.path().join("a.exr"), &a).unwrap();
    write_exr(&d.path().join("b.exr"), &b).unwrap();
    let o = ppm_drive(d.path(), &["compare", "a.exr", "b.exr", "--format", "json"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let j: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    // Errors (1, 0, 0) at (0, 0) and (0, 0, -2) at (1, 0).
    let close = |v: &serde_json::Value, want: f64| (v.as_f64().unwrap() - want).abs() < 1e-9;
    assert!(close(&j["rmse"], (5.0f64 / 6.0).sqrt()), "{j}");
    assert!(
        close(&j["rel_mse"], (1.0 / 1.01 + 4.0 / 16.01) / 6.0),
        "{j}"
    );
    assert!(close(&j["mean_ratio"], 7.0 / 8.0), "{j}");
    assert!(close(&j["max_abs_error"], 2.0), "{j}");
    assert_eq!(j["max_abs_error_at"], serde_json::json!([1, 0]));
    assert!(close(&j["channels"]["R"]["rmse"], 0.5f64.sqrt()), "{j}");
    assert!(close(&j["channels"]["B"]["max_abs_error"], 2.0), "{j}");
    let text = ppm_drive(
        d.path(),
        &["compare", "a.exr", "b.exr", "--region", "1,0,1,1"],
    );
    let t = String::from_utf8_lossy(&text.stdout);
    assert!(
        t.contains("1 pixels compared") && t.contains("(1, 0)"),
        "{t}"
    );
    // Another size, another channel set, a region outside: exit 2, both shapes named.
    write_exr(&d.path().join("c.exr"), &Image::new(3, 1)).unwrap();
    let o = ppm_drive(d.path(), &["compare", "a.exr", "c.exr"]);
    assert_eq!(o.status.code(), Some(2));
    assert!(
        stderr(&o).contains("2x1 with channels B,G,R") && stderr(&o).contains("3x1"),
        "{}",
        stderr(&o)
    );
    exr::prelude::write_rgba_file(d.path().join("rgba.exr"), 2, 1, |_, _| {
        (1.0f32, 1.0f32, 1.0f32, 1.0f32)
    })
    .unwrap();
    let o = ppm_drive(d.path(), &["compare", "a.exr", "rgba.exr"]);
    assert_eq!(o.status.code(), Some(2));
    assert!(stderr(&o).contains("channels A,B,G,R"), "{}", stderr(&o));
    for bad in [
        &["--region", "1,0,2,1"][..],
        &["--region", "1,0"],
        &["--mask-above", "-1"],
    ] {
        let mut args = vec!["compare", "a.exr", "b.exr"];
        args.extend_from_slice(bad);
        let o = ppm_drive(d.path(), &args);
        assert_eq!(o.status.code(), Some(2), "{bad:?}: {}", stderr(&o));
        assert!(stderr(&o).starts_with("error: "), "{bad:?}: {}", stderr(&o));
    }
    let o = ppm_drive(d.path(), &["compare", "a.exr", "missing.exr"]);
    assert_eq!(o.status.code(), Some(2));
    assert!(stderr(&o).contains("missing.exr"), "{}", stderr(&o));
}

fn bench_writes_its_csv_plot_and_summary_and_separates_bias_from_variance() {
    let d = tempfile::tempdir().unwrap();
    let reference = truth(d.path(), 4, 4);
    let cmd = model_command(4, 4, 1.0, 0.02);
    let o = ppm_drive(
        d.path(),
        &[
            "bench",
            "scene.txt",
            "--reference",
            reference.to_str().unwrap(),
            "--backend",
            "command",
            "--command",
            &cmd,
            "--radius",
            "1",
            "--alpha",
            "0.3,0.9",
            "-n",
            "6",
            "--runs",
            "4",
            "--jobs",
            "1",
            "--out",
            "b",
        ],
    );
    assert!(o.status.success(), "{}", stderr(&o));
    let csv = std::fs::read_to_string(d.path().join("b/bench.csv")).unwrap();
    let mut lines = csv.lines();
    assert_eq!(
        lines.next().unwrap(),
        "config,backend,alpha,photons,run,seed,iterations,index,wall_seconds,cpu_seconds,rmse,rel_mse"
    );
    let rows: Vec<Vec<&str>> = lines.map(|l| l.split(',').collect()).collect();
    assert_eq!(rows.len(), 2 * 4 * 6, "{csv}");
    assert!(rows.iter().all(|r| r.len() == 12 && r[1] == "command"));
    // Each run's measurements count 1..6; the error is that of the model:
    // after one iteration at r = 1, the bias B r^2 = 1 (rel MSE about 1).
    let first: f64 = rows[0][11].parse().unwrap();
    assert!((first - 1.0 / 1.01).abs() < 0.05, "first rel MSE {first}");
    assert_eq!(rows[5][6], "6");
    assert_eq!(png_size(&d.path().join("b/error-vs-time.png")), (900, 560));
    let md = std::fs::read_to_string(d.path().join("b/summary.md")).unwrap();
    for want in [
        "| command a=0.3 m=default | 6 |",
        "| command a=0.9 m=default | 6 |",
        "CPU seconds to reach",
        "variance and bias",
    ] {
        assert!(md.contains(want), "{want} in {md}");
    }
    // A smaller alpha shrinks the radius faster: less bias, more variance.
    let split = |label: &str| -> (f64, f64) {
        let line = md
            .lines()
            .rfind(|l| l.starts_with(&format!("| {label} |")))
            .unwrap();
        let cells: Vec<&str> = line.split('|').map(str::trim).collect();
        (cells[3].parse().unwrap(), cells[4].parse().unwrap())
    };
    let ((var3, bias3), (var9, bias9)) = (
        split("command a=0.3 m=default"),
        split("command a=0.9 m=default"),
    );
    assert!(
        bias3 < bias9 && var3 > var9,
        "a=0.3: {var3} {bias3}; a=0.9: {var9} {bias9}"
    );
    // Bad input: exit 2 before anything renders.
    for (args, says) in [
        (vec!["--reference", "none.exr"], "none.exr"),
        (
            vec!["--reference", reference.to_str().unwrap(), "--levels", "0"],
            "--levels",
        ),
        (
            vec![
                "--reference",
                reference.to_str().unwrap(),
                "--out",
                "scene.txt",
            ],
            "not a directory",
        ),
    ] {
        let mut all = vec![
            "bench",
            "scene.txt",
            "--backend",
            "command",
            "--command",
            &cmd,
            "--radius",
            "1",
            "-n",
            "2",
        ];
        all.extend(args);
        let o = ppm_drive(d.path(), &all);
        assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
        assert!(stderr(&o).contains(says), "{says}: {}", stderr(&o));
    }
}

/// Paper Fig. 4 on the model: 32 runs of 64 iterations at 64 pixels. The
/// fitted slopes, averaged over the pixels, must match the slopes Eq. 13
/// and Eq. 18 predict over the same n = 8..64 (-0.730 and -0.253 at alpha
/// 0.7). Tolerances: 200 simulated repetitions of this very measurement
/// (same model, runs, iterations and pixels) gave a standard deviation of
/// 0.024 for the mean variance slope and 0.001 for the mean error slope; 4
/// and 5 of those. A driver that did not shrink the radius would give -1
/// and 0.
fn convergence_recovers_the_predicted_slopes_on_a_known_error_model() {
    let d = tempfile::tempdir().unwrap();
    let reference = truth(d.path(), 8, 8);
    let cmd = model_command(8, 8, 1.0, 0.1);
    let mut args = vec![
        "convergence".to_string(),
        "scene.txt".into(),
        "--backend".into(),
        "command".into(),
        "--command".into(),
        cmd,
        "--radius".into(),
        "1".into(),
        "--runs".into(),
        "32".into(),
        "-n".into(),
        "64".into(),
        "--window".into(),
        "1".into(),
        "--reference".into(),
        reference.to_str().unwrap().into(),
        "--format".into(),
        "json".into(),
        "--out".into(),
        "c".into(),
    ];
    for y in 0..8 {
        for x in 0..8 {
            args.push("--pixel".into());
            args.push(format!("{x},{y}"));
        }
    }
    let args: Vec<&str> = args.iter().map(String::as_str).collect();
    let o = ppm_drive(d.path(), &args);
    assert!(o.status.success(), "{}", stderr(&o));
    let j: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(j["fit_from"], 8);
    let px = j["pixels"].as_array().unwrap();
    assert_eq!(px.len(), 64);
    let mean = |k: &str| px.iter().map(|p| p[k].as_f64().unwrap()).sum::<f64>() / 64.0;
    let (var, var_pred) = (mean("variance_fitted"), mean("variance_predicted"));
    let (err, err_pred) = (mean("error_fitted"), mean("error_predicted"));
    eprintln!(
        "variance slope {var:.4} (predicted {var_pred:.4}); error slope {err:.4} (predicted {err_pred:.4})"
    );
    assert!(
        (var_pred + 0.730).abs() < 0.002 && (err_pred + 0.253).abs() < 0.002,
        "{var_pred} {err_pred}"
    );
    assert!(
        (var - var_pred).abs() < 4.0 * 0.024,
        "variance slope {var} vs {var_pred}"
    );
    assert!(
        (err - err_pred).abs() < 5.0 * 0.001,
        "error slope {err} vs {err_pred}"
    );
    let csv = std::fs::read_to_string(d.path().join("c/convergence.csv")).unwrap();
    assert_eq!(csv.lines().count(), 1 + 64 * 64);
    assert!(
        csv.starts_with("x,y,n,runs,variance,expected_error,predicted_variance,predicted_error\n")
    );
    assert_eq!(png_size(&d.path().join("c/convergence.png")), (900, 560));
}

fn demo_memoryless_agrees_with_itself_to_the_last_bit() {
    let d = tempfile::tempdir().unwrap();
    truth(d.path(), 6, 4);
    let cmd = model_command(6, 4, 1.0, 0.1);
    let o = ppm_drive(
        d.path(),
        &[
            "demo",
            "memoryless",
            "scene.txt",
            "--backend",
            "command",
            "--command",
            &cmd,
            "--radius",
            "1",
            "-n",
            "8",
            "--out",
            "demo",
        ],
    );
    assert!(o.status.success(), "{}", stderr(&o));
    let md = std::fs::read_to_string(d.path().join("demo/memoryless.md")).unwrap();
    common::assert_memoryless_ways_identical(&md, "command backend");
    assert!(md.contains("identical to the last bit"), "{md}");
    assert!(md.contains("agree to") && md.contains("Appendix G"), "{md}");
    assert_eq!(png_size(&d.path().join("demo/radius.png")), (900, 560));
    assert_eq!(png_size(&d.path().join("demo/average.png")), (6, 4));
}

fn main() -> std::process::ExitCode {
    let perl = common::Need::program("perl", "apt-get install perl-base");
    let mut all = trials!(&perl;
        bench_writes_its_csv_plot_and_summary_and_separates_bias_from_variance,
        convergence_recovers_the_predicted_slopes_on_a_known_error_model,
        demo_memoryless_agrees_with_itself_to_the_last_bit,
    );
    all.extend(trials!(&common::Need::nothing(); compare_gives_the_hand_computed_measures_and_refuses_other_shapes));
    common::run(all)
}
