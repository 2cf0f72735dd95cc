//! `ppm-drive convergence`: the measurement of paper Fig. 4. R independent
//! runs (master seeds seed, seed + 1, ...) of N iterations each; after every
//! iteration n of a run, the mean of its running average over a small
//! window around each chosen pixel. Over the runs that gives, per pixel and
//! n, the empirical variance of the average, Var[avg_n], and (against a
//! reference) its expected error, E[avg_n] - truth. They are set against
//! the predictions of Eq. 13 and Eq. 18 (`schedule::mean_variance_ratio`,
//! `mean_bias_ratio`), anchored at the measured n = 1 values, and their
//! log-log slopes are fitted over n = ceil(sqrt(N))..N next to the slopes
//! of the predictions over the same n and the asymptotes -alpha and
//! alpha - 1 (Eqs. 14 and 19).
//!
//! Each run averages its iterations in order (one iteration in flight), so
//! avg_n is the mean of iterations 1..n; runs go `parallel` at a time. Only
//! the window means are kept: memory is (pixels x N) per run in flight.

use super::plot::{Plot, Series, write_png};
use crate::error::DriveError;
use crate::image::Image;
use crate::run::config::RenderConfig;
use crate::run::{self, Observation, RunEnv};
use crate::schedule::{mean_bias_ratio, mean_variance_ratio};
use serde::Serialize;
use std::cell::RefCell;
use std::fmt::Write as _;
use std::path::PathBuf;
use std::sync::Mutex;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};

/// What `convergence` does.
pub struct Convergence {
    /// The render of run 1 (run k has master seed + k - 1); one iteration
    /// in flight, quiet, no outputs.
    pub render: RenderConfig,
    pub pixels: Vec<(usize, usize)>,
    /// Odd window width: the mean over window x window pixels (clipped at
    /// the border) around each pixel.
    pub window: usize,
    pub runs: u64,
    pub iterations: u64,
    pub reference: Option<Image>,
    pub parallel: usize,
    pub out: PathBuf,
}

/// The fitted and predicted slopes of one pixel.
#[derive(Clone, Debug, Serialize)]
pub struct Slopes {
    pub x: usize,
    pub y: usize,
    pub variance_fitted: f64,
    pub variance_predicted: f64,
    /// `None` without a reference, or when the expected error changes sign
    /// (or is 0) in the fitted range.
    pub error_fitted: Option<f64>,
    pub error_predicted: Option<f64>,
}

/// What `convergence` reports.
#[derive(Clone, Debug, Serialize)]
pub struct Report {
    pub alpha: f64,
    pub runs: u64,
    pub iterations: u64,
    pub window: usize,
    /// The first n of the fitted range (the last is `iterations`).
    pub fit_from: u64,
    pub variance_asymptote: f64,
    pub error_asymptote: f64,
    pub pixels: Vec<Slopes>,
}

/// Per pixel and n: the sum and the sum of squares of the window means over
/// the runs finished.
struct Sums {
    runs: u64,
    sum: Vec<f64>,
    sq: Vec<f64>,
}

/// Runs the runs, writes `convergence.csv` and `convergence.png` in `out`,
/// and returns the slopes.
pub fn convergence(c: &Convergence, interrupt: &AtomicBool) -> Result<Report, DriveError> {
    std::fs::create_dir_all(&c.out).map_err(|e| {
        DriveError::Input(format!("--out {}: cannot create it: {e}", c.out.display()))
    })?;
    let cells = c.pixels.len() * c.iterations as usize;
    let sums = Mutex::new(Sums {
        runs: 0,
        sum: vec![0.0; cells],
        sq: vec![0.0; cells],
    });
    let next = AtomicU64::new(0);
    let failure: Mutex<Option<DriveError>> = Mutex::new(None);
    std::thread::scope(|scope| {
        for _ in 0..c.parallel.max(1) {
            scope.spawn(|| {
                loop {
                    let k = next.fetch_add(1, Ordering::SeqCst);
                    if k >= c.runs || failure.lock().unwrap().is_some() {
                        break;
                    }
                    match run_one(c, k, interrupt) {
                        Ok(means) => {
                            let mut s = sums.lock().unwrap();
                            s.runs += 1;
                            for (i, v) in means.into_iter().enumerate() {
                                s.sum[i] += v;
                                s.sq[i] += v * v;
                            }
                        }
                        Err(e) => {
                            failure.lock().unwrap().get_or_insert(e);
                        }
                    }
                }
            });
        }
    });
    let sums = sums.into_inner().unwrap();
    if let Some(e) = failure.into_inner().unwrap() {
        if sums.runs >= 2 {
            let _ = write_outputs(c, &sums);
        }
        return Err(e);
    }
    write_outputs(c, &sums)
}

/// One run: the window means of its running average after each iteration,
/// pixel-major (`p * N + n - 1`).
fn run_one(c: &Convergence, k: u64, interrupt: &AtomicBool) -> Result<Vec<f64>, DriveError> {
    let mut cfg = c.render.clone();
    cfg.seed = c.render.seed.wrapping_add(k);
    let backend = cfg
        .backend
        .create(&cfg.scene, &cfg.defines, cfg.size)
        .map_err(DriveError::Input)?;
    let n = c.iterations as usize;
    let means = RefCell::new(vec![f64::NAN; c.pixels.len() * n]);
    let observe = |o: &Observation| {
        let acc = o.accumulator;
        let i = acc.count as usize;
        if i == 0 || i > n {
            return;
        }
        let mut m = means.borrow_mut();
        for (p, &(x, y)) in c.pixels.iter().enumerate() {
            m[p * n + i - 1] =
                window_mean(acc.sums(), acc.count, acc.width, acc.height, x, y, c.window);
        }
    };
    let clock = crate::run::budget::SystemClock::start();
    let env = RunEnv {
        clock: &clock,
        interrupt,
        observe: Some(&observe),
    };
    let out = run::render(&cfg, backend.as_ref(), &env)?;
    if out.accumulator.count < c.iterations {
        return Err(DriveError::Runtime(format!(
            "run {} averaged {} of {} iterations (some failed): the curves need every iteration",
            k + 1,
            out.accumulator.count,
            c.iterations
        )));
    }
    Ok(means.into_inner())
}

/// The mean over the window (clipped at the border) and the three
/// channels of `sums / count`, or of an image's values with `count` 1.
pub fn window_mean(
    sums: &[f64],
    count: u64,
    w: usize,
    h: usize,
    x: usize,
    y: usize,
    win: usize,
) -> f64 {
    let half = win / 2;
    let (x0, x1) = (x.saturating_sub(half), (x + half).min(w - 1));
    let (y0, y1) = (y.saturating_sub(half), (y + half).min(h - 1));
    let mut total = 0.0;
    for yy in y0..=y1 {
        for xx in x0..=x1 {
            let k = 3 * (yy * w + xx);
            total += sums[k] + sums[k + 1] + sums[k + 2];
        }
    }
    total / (3.0 * ((x1 - x0 + 1) * (y1 - y0 + 1)) as f64 * count.max(1) as f64)
}

/// Per pixel: the empirical variance and expected error for each n, and
/// their predictions.
struct Curves {
    variance: Vec<f64>,
    error: Option<Vec<f64>>,
    variance_predicted: Vec<f64>,
    error_predicted: Option<Vec<f64>>,
}

fn curves(c: &Convergence, s: &Sums, p: usize) -> Curves {
    let (n, r) = (c.iterations as usize, s.runs as f64);
    let alpha = c.render.alpha;
    let at = |i: usize| p * n + i;
    let mean: Vec<f64> = (0..n).map(|i| s.sum[at(i)] / r).collect();
    let variance: Vec<f64> = (0..n)
        .map(|i| ((s.sq[at(i)] / r - mean[i] * mean[i]) * r / (r - 1.0)).max(0.0))
        .collect();
    let truth = c.reference.as_ref().map(|img| {
        let sums: Vec<f64> = img.data.iter().map(|&v| v as f64).collect();
        window_mean(
            &sums,
            1,
            img.width,
            img.height,
            c.pixels[p].0,
            c.pixels[p].1,
            c.window,
        )
    });
    let error = truth.map(|t| mean.iter().map(|m| m - t).collect::<Vec<f64>>());
    let variance_predicted = (1..=n as u64)
        .map(|i| variance[0] * mean_variance_ratio(i, alpha))
        .collect();
    let error_predicted = error.as_ref().map(|e| {
        (1..=n as u64)
            .map(|i| e[0] * mean_bias_ratio(i, alpha))
            .collect()
    });
    Curves {
        variance,
        error,
        variance_predicted,
        error_predicted,
    }
}

/// The least-squares slope of log |v| against log n over n = from..N, or
/// `None` when v is 0 or changes sign there.
fn slope(v: &[f64], from: u64) -> Option<f64> {
    let pts: Vec<(f64, f64)> = (from as usize..=v.len())
        .map(|n| ((n as f64).ln(), v[n - 1]))
        .collect();
    let sign = pts.first()?.1.signum();
    if pts
        .iter()
        .any(|&(_, y)| y == 0.0 || !y.is_finite() || y.signum() != sign)
        || pts.len() < 2
    {
        return None;
    }
    let m = pts.len() as f64;
    let (sx, sy) = pts
        .iter()
        .fold((0.0, 0.0), |(a, b), &(x, y)| (a + x, b + y.abs().ln()));
    let (mx, my) = (sx / m, sy / m);
    let (mut num, mut den) = (0.0, 0.0);
    for &(x, y) in &pts {
        num += (x - mx) * (y.abs().ln() - my);
        den += (x - mx) * (x - mx);
    }
    Some(num / den)
}

/// Writes the CSV and the plot, and returns the slopes.
fn write_outputs(c: &Convergence, s: &Sums) -> Result<Report, DriveError> {
    if s.runs < 2 {
        return Err(DriveError::Runtime(
            "fewer than 2 runs finished: no variance to measure".into(),
        ));
    }
    let from = ((c.iterations as f64).sqrt().ceil() as u64)
        .clamp(1, c.iterations.saturating_sub(1).max(1));
    let mut csv =
        String::from("x,y,n,runs,variance,expected_error,predicted_variance,predicted_error\n");
    let mut series = Vec::new();
    let mut pixels = Vec::new();
    for (p, &(x, y)) in c.pixels.iter().enumerate() {
        let cv = curves(c, s, p);
        let opt = |v: &Option<Vec<f64>>, i: usize| {
            v.as_ref()
                .map_or(String::new(), |v| format!("{:.6e}", v[i]))
        };
        for i in 0..c.iterations as usize {
            let _ = writeln!(
                csv,
                "{x},{y},{},{},{:.6e},{},{:.6e},{}",
                i + 1,
                s.runs,
                cv.variance[i],
                opt(&cv.error, i),
                cv.variance_predicted[i],
                opt(&cv.error_predicted, i)
            );
        }
        pixels.push(Slopes {
            x,
            y,
            variance_fitted: slope(&cv.variance, from).unwrap_or(f64::NAN),
            variance_predicted: slope(&cv.variance_predicted, from).unwrap_or(f64::NAN),
            error_fitted: cv.error.as_deref().and_then(|e| slope(e, from)),
            error_predicted: cv.error_predicted.as_deref().and_then(|e| slope(e, from)),
        });
        series.extend(pixel_series(x, y, &cv));
    }
    let path = c.out.join("convergence.csv");
    crate::fsutil::write_bytes_atomic(&path, csv.as_bytes())
        .map_err(|e| DriveError::Runtime(format!("cannot write {}: {e}", path.display())))?;
    let alpha = c.render.alpha;
    let plot = Plot {
        title: format!(
            "variance and expected error of the average, alpha {alpha}, {} runs",
            s.runs
        ),
        x_label: "iterations N".into(),
        y_label: "Var[avg_N] and |E[avg_N] - truth|".into(),
        log_x: true,
        log_y: true,
        series,
    };
    let png = c.out.join("convergence.png");
    write_png(&png, &plot, 900, 560)
        .map_err(|e| DriveError::Runtime(format!("cannot write {}: {e}", png.display())))?;
    Ok(Report {
        alpha,
        runs: s.runs,
        iterations: c.iterations,
        window: c.window,
        fit_from: from,
        variance_asymptote: -alpha,
        error_asymptote: alpha - 1.0,
        pixels,
    })
}

/// The measured (solid) and predicted (dashed) curves of one pixel.
fn pixel_series(x: usize, y: usize, cv: &Curves) -> Vec<Series> {
    let pts = |v: &[f64]| {
        v.iter()
            .enumerate()
            .map(|(i, &y)| ((i + 1) as f64, y.abs()))
            .collect()
    };
    let mut out = vec![
        Series {
            name: format!("variance ({x}, {y})"),
            points: pts(&cv.variance),
            band: None,
            dashed: false,
        },
        Series {
            name: format!("Eq. 13 ({x}, {y})"),
            points: pts(&cv.variance_predicted),
            band: None,
            dashed: true,
        },
    ];
    if let (Some(e), Some(pe)) = (&cv.error, &cv.error_predicted) {
        out.push(Series {
            name: format!("|expected error| ({x}, {y})"),
            points: pts(e),
            band: None,
            dashed: false,
        });
        out.push(Series {
            name: format!("Eq. 18 ({x}, {y})"),
            points: pts(pe),
            band: None,
            dashed: true,
        });
    }
    out
}

impl Report {
    /// The slopes as `convergence` prints them.
    pub fn text(&self) -> String {
        let mut out = format!(
            "{} runs of {} iterations, alpha {}, {w}x{w} windows; log-log slopes over n = {}..{}:\n",
            self.runs,
            self.iterations,
            self.alpha,
            self.fit_from,
            self.iterations,
            w = self.window
        );
        let f = |v: Option<f64>| v.map_or("-".to_string(), |v| format!("{v:+.3}"));
        for p in &self.pixels {
            let _ = writeln!(
                out,
                "  pixel ({}, {}): variance {} (Eq. 13 predicts {}, asymptote {:+.3}); expected error {} (Eq. 18 predicts {}, asymptote {:+.3})",
                p.x,
                p.y,
                f(Some(p.variance_fitted)),
                f(Some(p.variance_predicted)),
                self.variance_asymptote,
                f(p.error_fitted),
                f(p.error_predicted),
                self.error_asymptote
            );
        }
        out
    }
}
