//! The driver, tested through the library with a test-only backend: order
//! and job-count independence, resume, time budgets, numerical guards,
//! partial runs and merge.

mod common;

use common::{Behaviour, H, TestBackend, W, expected_image};
use ppm_drive::backend::BackendChoice;
use ppm_drive::error::DriveError;
use ppm_drive::kernel::Kernel;
use ppm_drive::run::budget::{AtDeadline, Clock, ManualClock, Stop, SystemClock};
use ppm_drive::run::config::{CheckpointConfig, RenderConfig};
use ppm_drive::run::state::Status;
use ppm_drive::run::{self, Outcome, RunEnv};
use ppm_drive::schedule::{Dim, radius};
use ppm_drive::seed::iteration_seed;
use proptest::prelude::*;
use std::path::Path;
use std::sync::Arc;
use std::sync::atomic::AtomicBool;
use std::time::Duration;

fn config(dir: &Path, n: u64) -> RenderConfig {
    let scene = dir.join("scene.txt");
    std::fs::write(&scene, b"a scene").unwrap();
    let mut cfg = RenderConfig::new(
        scene,
        BackendChoice::Command {
            template: "unused {output}".into(),
        },
    );
    cfg.radius = Some(0.5);
    cfg.photons = Some(1000);
    cfg.seed = 42;
    cfg.jobs = Some(1);
    cfg.stop = Stop::Iterations(n);
    cfg.outputs.image = Some(dir.join("out.exr"));
    cfg.quiet = true;
    cfg
}

fn go(cfg: &RenderConfig, backend: &TestBackend) -> Result<Outcome, DriveError> {
    go_on(cfg, backend, &SystemClock::start())
}

/// `go` on a given clock (a `ManualClock` drives time budgets by hand).
fn go_on(
    cfg: &RenderConfig,
    backend: &TestBackend,
    clock: &dyn Clock,
) -> Result<Outcome, DriveError> {
    run::render(
        cfg,
        backend,
        &RunEnv {
            clock,
            interrupt: &AtomicBool::new(false),
            observe: None,
        },
    )
}

/// The exact mean over `indices` of what the test backend renders.
fn expected_mean(cfg: &RenderConfig, indices: impl Iterator<Item = u64>) -> Vec<f64> {
    let mut sum = vec![0.0; W * H * 3];
    let mut n = 0.0;
    for i in indices {
        let img = expected_image(
            iteration_seed(cfg.seed, i),
            radius(cfg.radius.unwrap(), i, cfg.alpha, Dim::Surface),
        );
        sum.iter_mut()
            .zip(&img.data)
            .for_each(|(s, &v)| *s += v as f64);
        n += 1.0;
    }
    sum.iter().map(|s| s / n).collect()
}

fn mean_of(out: &Outcome) -> Vec<f64> {
    let n = out.accumulator.count as f64;
    out.accumulator.sums().iter().map(|s| s / n).collect()
}

fn assert_close(a: &[f64], b: &[f64], tol: f64) {
    assert_eq!(a.len(), b.len());
    for (k, (x, y)) in a.iter().zip(b).enumerate() {
        assert!(
            ((x - y) / y.abs().max(1e-300)).abs() <= tol,
            "value {k}: {x} vs {y}"
        );
    }
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(12))]
    #[test]
    fn any_job_count_and_completion_order_gives_the_same_mean(jobs in 1usize..5, n in 1u64..24, jitter in 0u64..6) {
        let d = tempfile::tempdir().unwrap();
        let mut cfg = config(d.path(), n);
        cfg.jobs = Some(jobs);
        let out = go(&cfg, &TestBackend { jitter_ms: jitter, ..Default::default() }).unwrap();
        prop_assert_eq!(out.accumulator.count, n);
        assert_close(&mean_of(&out), &expected_mean(&cfg, 1..=n), 1e-12);
    }
}

#[test]
fn records_seed_and_radius_of_every_iteration() {
    let d = tempfile::tempdir().unwrap();
    let mut cfg = config(d.path(), 7);
    cfg.outputs.report = Some(d.path().join("r.json"));
    let out = go(&cfg, &TestBackend::default()).unwrap();
    let report: serde_json::Value =
        serde_json::from_slice(&std::fs::read(d.path().join("r.json")).unwrap()).unwrap();
    let its = report["iterations"].as_array().unwrap();
    assert_eq!(its.len(), 7);
    for (k, it) in its.iter().enumerate() {
        let i = k as u64 + 1;
        assert_eq!(it["index"], i);
        assert_eq!(it["seed"].as_u64().unwrap(), iteration_seed(42, i));
        assert_eq!(
            it["radius"].as_f64().unwrap(),
            radius(0.5, i, 0.7, Dim::Surface)
        );
        assert_eq!(it["status"], "averaged");
    }
    assert_eq!(report["parameters"]["alpha"], 0.7);
    assert_eq!(report["parameters"]["seed"], 42);
    assert_eq!(report["totals"]["averaged"], 7);
    assert_eq!(out.totals.averaged, 7);
    // The EXR holds the f32 rounding of the mean.
    let img = ppm_drive::image::read_exr(&d.path().join("out.exr"), None).unwrap();
    assert_close(
        &img.data.iter().map(|&v| v as f64).collect::<Vec<_>>(),
        &mean_of(&out),
        1e-7,
    );
}

#[test]
fn nan_inf_and_wrong_size_images_fail_their_iteration_only() {
    let d = tempfile::tempdir().unwrap();
    let mut cfg = config(d.path(), 10);
    cfg.outputs.report = Some(d.path().join("r.json"));
    let backend = TestBackend {
        rules: [
            (3, Behaviour::Nan),
            (5, Behaviour::Inf),
            (6, Behaviour::WrongSize),
            (8, Behaviour::Fail),
        ]
        .into(),
        ..Default::default()
    };
    let out = go(&cfg, &backend).unwrap();
    assert_eq!(out.totals.averaged, 6);
    assert_eq!(out.totals.failed, 4);
    assert_close(
        &mean_of(&out),
        &expected_mean(&cfg, [1, 2, 4, 7, 9, 10].into_iter()),
        1e-12,
    );
    let reason = |i: u64| {
        out.state
            .records
            .iter()
            .find(|r| r.index == i)
            .unwrap()
            .reason
            .clone()
            .unwrap()
    };
    assert!(reason(3).contains("1 NaN"), "{}", reason(3));
    assert!(reason(5).contains("1 infinite"), "{}", reason(5));
    assert!(
        reason(6).contains("image is 9x6, expected 8x6"),
        "{}",
        reason(6)
    );
    assert!(reason(8).contains("simulated failure"));
    let report = std::fs::read_to_string(d.path().join("r.json")).unwrap();
    assert!(report.contains("1 NaN and 0 infinite values"));
}

/// A panic in the backend (a bug) fails its iteration, says so, and
/// leaves the rest of the run, on other worker threads too, untouched.
#[test]
fn a_panicking_backend_fails_its_iteration_only() {
    let d = tempfile::tempdir().unwrap();
    let mut cfg = config(d.path(), 8);
    cfg.jobs = Some(2);
    let backend = TestBackend {
        rules: [(2, Behaviour::Panic), (5, Behaviour::Panic)].into(),
        ..Default::default()
    };
    let out = go(&cfg, &backend).unwrap();
    assert_eq!((out.totals.averaged, out.totals.failed), (6, 2));
    assert_close(
        &mean_of(&out),
        &expected_mean(&cfg, [1, 3, 4, 6, 7, 8].into_iter()),
        1e-12,
    );
    let record = out.state.records.iter().find(|r| r.index == 5).unwrap();
    let reason = record.reason.clone().unwrap();
    assert!(
        reason.contains("the test backend panicked in iteration 5: simulated bug in iteration 5"),
        "{reason}"
    );
    assert!(d.path().join("out.exr").is_file());
}

#[test]
fn negative_and_huge_values_are_kept_and_counted() {
    let d = tempfile::tempdir().unwrap();
    let cfg = config(d.path(), 4);
    let backend = TestBackend {
        rules: [(2, Behaviour::Negative), (3, Behaviour::Huge)].into(),
        ..Default::default()
    };
    let out = go(&cfg, &backend).unwrap();
    assert_eq!(out.totals.averaged, 4);
    assert_eq!(out.totals.negative_values, 1);
    let mean = mean_of(&out);
    assert!(
        (mean[2] - 1e38 / 4.0).abs() / 1e38 < 1e-6,
        "huge value kept: {}",
        mean[2]
    );
}

/// --clamp V scales every pixel whose largest channel exceeds V down to V,
/// keeping its colour, counts them, and leaves the others exactly as they
/// are (the expected image of the test backend is known pixel by pixel).
#[test]
fn clamp_limits_each_iterations_pixels_and_counts_them() {
    let d = tempfile::tempdir().unwrap();
    let mut cfg = config(d.path(), 4);
    let plain = expected_mean(&cfg, 1..=4);
    let v = 0.6;
    cfg.clamp = Some(v);
    let out = go(&cfg, &TestBackend::default()).unwrap();
    let mut want = vec![0.0; W * H * 3];
    let mut clamped = 0;
    for i in 1..=4u64 {
        let img = expected_image(
            iteration_seed(cfg.seed, i),
            radius(0.5, i, cfg.alpha, Dim::Surface),
        );
        for (px, w) in img.data.chunks_exact(3).zip(want.chunks_exact_mut(3)) {
            let m = px[0].max(px[1]).max(px[2]);
            let s = if m > v as f32 {
                clamped += 1;
                v as f32 / m
            } else {
                1.0
            };
            for (c, w) in px.iter().zip(w.iter_mut()) {
                *w += (c * s) as f64 / 4.0;
            }
        }
    }
    assert!(
        clamped > 0 && clamped < 4 * W * H,
        "the test must clamp some pixels: {clamped}"
    );
    assert_close(&mean_of(&out), &want, 1e-6);
    assert_eq!(out.state.tally.clamped_pixels, clamped as u64);
    assert!(
        mean_of(&out).iter().sum::<f64>() < plain.iter().sum::<f64>(),
        "clamping darkens"
    );
    cfg.clamp = Some(-1.0);
    assert_eq!(
        go(&cfg, &TestBackend::default()).err().unwrap().exit_code(),
        2
    );
}

#[test]
fn consecutive_failures_stop_the_run_and_all_failed_writes_nothing() {
    let d = tempfile::tempdir().unwrap();
    let cfg = config(d.path(), 50);
    let backend = TestBackend {
        default: Some(Behaviour::Fail),
        ..Default::default()
    };
    let err = go(&cfg, &backend).err().unwrap();
    assert_eq!(err.exit_code(), 1);
    assert!(
        err.to_string().contains("5 iterations failed in a row"),
        "{err}"
    );
    assert!(!d.path().join("out.exr").exists());
}

#[test]
fn unavailable_backend_is_an_input_error() {
    let d = tempfile::tempdir().unwrap();
    let cfg = config(d.path(), 5);
    let err = go(
        &cfg,
        &TestBackend {
            default: Some(Behaviour::Unavailable),
            ..Default::default()
        },
    )
    .err()
    .unwrap();
    assert_eq!(err.exit_code(), 2);
    assert!(err.to_string().contains("renderer vanished"));
}

#[test]
fn time_budget_starts_iterations_while_time_is_not_up() {
    let d = tempfile::tempdir().unwrap();
    let mut cfg = config(d.path(), 1);
    cfg.stop = Stop::Time(Duration::from_millis(5500));
    let clock = Arc::new(ManualClock::default());
    let backend = TestBackend {
        clock: Some(clock.clone()),
        tick: Duration::from_secs(1),
        ..Default::default()
    };
    let out = go_on(&cfg, &backend, clock.as_ref()).unwrap();
    // Starts at t = 0, 1, ..., 5 (each takes 1 s); at t = 6 the budget is spent.
    assert_eq!(out.totals.averaged, 6);
    assert_close(&mean_of(&out), &expected_mean(&cfg, 1..=6), 1e-12);
}

#[test]
fn at_the_deadline_running_iterations_are_dropped_never_half_counted() {
    let d = tempfile::tempdir().unwrap();
    let mut cfg = config(d.path(), 1);
    cfg.stop = Stop::Time(Duration::from_secs(10));
    cfg.at_deadline = AtDeadline::Drop;
    cfg.outputs.report = Some(d.path().join("r.json"));
    let clock = Arc::new(ManualClock::default());
    // Iterations 1-3 take 3 s each; iteration 4 starts at t = 9 and hangs past the deadline.
    let backend = TestBackend {
        clock: Some(clock.clone()),
        tick: Duration::from_secs(3),
        rules: [(4, Behaviour::Hang)].into(),
        ..Default::default()
    };
    let out = go_on(&cfg, &backend, clock.as_ref()).unwrap();
    assert_eq!(out.totals.averaged, 3);
    assert_eq!(out.totals.dropped, 1);
    let rec = out.state.records.iter().find(|r| r.index == 4).unwrap();
    assert_eq!(rec.status, Status::Dropped);
    assert_close(&mean_of(&out), &expected_mean(&cfg, 1..=3), 1e-12);
}

#[test]
fn iteration_timeout_fails_the_iteration_and_the_run_goes_on() {
    let d = tempfile::tempdir().unwrap();
    let mut cfg = config(d.path(), 4);
    cfg.iteration_timeout = Some(Duration::from_millis(200));
    let out = go(
        &cfg,
        &TestBackend {
            rules: [(2, Behaviour::Hang)].into(),
            ..Default::default()
        },
    )
    .unwrap();
    assert_eq!(out.totals.averaged, 3);
    let rec = out.state.records.iter().find(|r| r.index == 2).unwrap();
    assert_eq!(rec.status, Status::Failed);
    assert!(rec.reason.as_ref().unwrap().contains("timed out"));
}

fn with_checkpoint(cfg: &mut RenderConfig, dir: &Path, every: u64) {
    cfg.checkpoint = Some(CheckpointConfig {
        dir: dir.join("ckpt"),
        every_iterations: every,
        every: Duration::from_secs(3600),
    });
}

#[test]
fn interrupt_then_resume_equals_an_uninterrupted_run() {
    let d = tempfile::tempdir().unwrap();
    let n = 20;
    let mut cfg = config(d.path(), n);
    cfg.jobs = Some(3);
    with_checkpoint(&mut cfg, d.path(), 4);
    let flag = Arc::new(AtomicBool::new(false));
    let backend = TestBackend {
        rules: [(9, Behaviour::Interrupt)].into(),
        interrupt: Some(flag.clone()),
        jitter_ms: 3,
        ..Default::default()
    };
    let clock = SystemClock::start();
    let err = run::render(
        &cfg,
        &backend,
        &RunEnv {
            clock: &clock,
            interrupt: &flag,
            observe: None,
        },
    )
    .err()
    .unwrap();
    assert_eq!(err.exit_code(), 130);
    assert!(err.to_string().contains("--resume"), "{err}");
    assert!(
        d.path().join("out.exr").exists(),
        "the current average is written on interrupt"
    );
    let (partial, st) = run::load_accumulator(&d.path().join("ckpt/checkpoint.ppmacc")).unwrap();
    assert!(partial.count >= 9 && partial.count < n, "{}", partial.count);
    assert_eq!(st.done.len(), partial.count);

    cfg.resume = true;
    let out = go(&cfg, &TestBackend::default()).unwrap();
    assert_eq!(out.accumulator.count, n);
    assert_close(&mean_of(&out), &expected_mean(&cfg, 1..=n), 1e-12);
    // Extending a finished run to more iterations is also a resume.
    cfg.stop = Stop::Iterations(25);
    let out = go(&cfg, &TestBackend::default()).unwrap();
    assert_close(&mean_of(&out), &expected_mean(&cfg, 1..=25), 1e-12);
}

#[test]
fn resume_with_a_different_parameter_is_refused_by_name() {
    let d = tempfile::tempdir().unwrap();
    let mut cfg = config(d.path(), 3);
    with_checkpoint(&mut cfg, d.path(), 1);
    go(&cfg, &TestBackend::default()).unwrap();
    cfg.resume = true;
    for (what, change) in [
        (
            "alpha",
            Box::new(|c: &mut RenderConfig| c.alpha = 0.5) as Box<dyn Fn(&mut RenderConfig)>,
        ),
        (
            "radius",
            Box::new(|c: &mut RenderConfig| c.radius = Some(0.25)),
        ),
        ("seed", Box::new(|c: &mut RenderConfig| c.seed = 1)),
        (
            "photons",
            Box::new(|c: &mut RenderConfig| c.photons = Some(7)),
        ),
        (
            "kernel",
            Box::new(|c: &mut RenderConfig| c.kernel = Kernel::Gaussian),
        ),
        (
            "--clamp",
            Box::new(|c: &mut RenderConfig| c.clamp = Some(2.0)),
        ),
    ] {
        let mut c = cfg.clone();
        change(&mut c);
        let err = go(&c, &TestBackend::default()).err().unwrap();
        assert_eq!(err.exit_code(), 2);
        assert!(
            err.to_string()
                .contains(&format!("cannot resume: {what} differs")),
            "{err}"
        );
    }
    std::fs::write(&cfg.scene, b"another scene").unwrap();
    let err = go(&cfg, &TestBackend::default()).err().unwrap();
    assert!(
        err.to_string().contains("scene (file contents) differs"),
        "{err}"
    );
}

#[test]
fn partial_ranges_merge_into_the_full_run() {
    let d = tempfile::tempdir().unwrap();
    let n = 12;
    let base = config(d.path(), n);
    let mut parts = vec![];
    for (k, (a, b)) in [(1, 5), (9, 12), (6, 8)].into_iter().enumerate() {
        let mut cfg = base.clone();
        cfg.range = Some((a, b));
        cfg.outputs.image = None;
        let p = d.path().join(format!("part{k}.ppmacc"));
        cfg.outputs.partial = Some(p.clone());
        go(
            &cfg,
            &TestBackend {
                jitter_ms: 2,
                ..Default::default()
            },
        )
        .unwrap();
        parts.push(p);
    }
    let m = ppm_drive::merge::merge(&parts).unwrap();
    assert!(m.missing.is_empty());
    let mean: Vec<f64> = m
        .acc
        .sums()
        .iter()
        .map(|s| s / m.acc.count as f64)
        .collect();
    assert_close(&mean, &expected_mean(&base, 1..=n), 1e-12);

    let m = ppm_drive::merge::merge(&parts[..2]).unwrap();
    assert_eq!(m.missing, vec![(6, 8)]);

    let err = ppm_drive::merge::merge(&[parts[0].clone(), parts[0].clone()])
        .err()
        .unwrap();
    assert!(
        err.to_string().contains("overlap in iterations 1..5"),
        "{err}"
    );

    let mut other = base.clone();
    other.seed = 9;
    other.range = Some((6, 8));
    other.outputs.partial = Some(d.path().join("other.ppmacc"));
    go(&other, &TestBackend::default()).unwrap();
    let err = ppm_drive::merge::merge(&[parts[0].clone(), d.path().join("other.ppmacc")])
        .err()
        .unwrap();
    assert!(
        err.to_string().contains("different run") && err.to_string().contains("seed differs"),
        "{err}"
    );
}

#[test]
fn range_outside_the_run_is_refused() {
    let d = tempfile::tempdir().unwrap();
    let mut cfg = config(d.path(), 100);
    cfg.range = Some((90, 120));
    cfg.outputs.partial = Some(d.path().join("p.ppmacc"));
    let err = go(&cfg, &TestBackend::default()).err().unwrap();
    assert_eq!(err.exit_code(), 2);
    assert!(
        err.to_string()
            .contains("outside the run's iterations 1..100")
    );
}
