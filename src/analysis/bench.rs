//! `ppm-drive bench`: error against time. Each configuration (backend x
//! alpha x photons per iteration) is rendered `runs` times with its own
//! master seed; after every averaged iteration the error of the average
//! against the reference is measured from the accumulator's sums (no image
//! is made or kept per iteration), with the wall and CPU seconds so far.
//! Writes `bench.csv` (every measurement), `error-vs-time.png` (relative
//! MSE against CPU seconds, log-log, one curve per configuration, the spread
//! of the runs as a band) and `summary.md` (time to reach error levels,
//! error at given times, ratios against the fastest, and with several runs
//! the final error split into variance and bias, as in paper Fig. 4).
//!
//! CPU seconds are those of the whole process tree (`os::tree_cpu_seconds`),
//! so in-process, per-iteration-process and worker backends compare fairly
//! on a shared machine, where wall time depends on the load.

use super::compare::errors_of_sums;
use super::plot::{Plot, Series, write_png};
use crate::error::DriveError;
use crate::image::Image;
use crate::run::config::RenderConfig;
use crate::run::{self, Observation, RunEnv};
use std::cell::RefCell;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::sync::atomic::AtomicBool;

/// One configuration to measure.
pub struct Config {
    /// e.g. "builtin a=0.7 m=1000000".
    pub label: String,
    pub backend: String,
    pub alpha: f64,
    /// `None`: the backend's default.
    pub photons: Option<crate::run::config::PhotonCount>,
    /// The render, with its master seed for run 1 (run k adds k - 1).
    pub render: RenderConfig,
}

/// What `bench` does.
pub struct Bench {
    pub scene: PathBuf,
    pub reference_path: PathBuf,
    pub reference: Image,
    pub configs: Vec<Config>,
    pub runs: u64,
    pub out: PathBuf,
    /// Relative MSE levels for the time-to-error table (empty: chosen from
    /// the data).
    pub levels: Vec<f64>,
    /// Leave out the pixels where the reference has a channel above this.
    pub mask_above: Option<f64>,
}

/// One measurement: after `iterations` averaged iterations of a run.
#[derive(Clone, Debug, PartialEq)]
pub struct Row {
    pub config: usize,
    pub run: u64,
    pub seed: u64,
    pub iterations: u64,
    pub index: u64,
    pub wall: f64,
    pub cpu: f64,
    pub rmse: f64,
    pub rel_mse: f64,
}

/// The final averages of a configuration's runs, for variance and bias:
/// per pixel the sum and the sum of squares over runs.
struct Finals {
    runs: u64,
    sum: Vec<f64>,
    sq: Vec<f64>,
    /// `--photons auto`: each run's pilot, as it summarises itself.
    pilots: Vec<String>,
}

impl Finals {
    fn new(n: usize) -> Self {
        Finals {
            runs: 0,
            sum: vec![0.0; n],
            sq: vec![0.0; n],
            pilots: Vec::new(),
        }
    }

    fn add(&mut self, mean: &Image) {
        self.runs += 1;
        for ((s, q), &v) in self.sum.iter_mut().zip(&mut self.sq).zip(&mean.data) {
            *s += v as f64;
            *q += v as f64 * v as f64;
        }
    }

    /// (variance of one run's average, squared bias), relative as the
    /// relative MSE is (each pixel and channel weighted by 1 / (ref^2 +
    /// 0.01)) and averaged over the image: E[rel MSE] = var + bias^2, where
    /// the mean over R runs carries var / R of its own.
    fn split(&self, reference: &Image, mask_above: Option<f64>) -> Option<(f64, f64)> {
        if self.runs < 2 {
            return None;
        }
        let r = self.runs as f64;
        let (mut var, mut bias2, mut n) = (0.0, 0.0, 0usize);
        for (k, ((&s, &q), &t)) in self
            .sum
            .iter()
            .zip(&self.sq)
            .zip(&reference.data)
            .enumerate()
        {
            let px = &reference.data[k / 3 * 3..k / 3 * 3 + 3];
            if mask_above.is_some_and(|v| px.iter().any(|&c| c as f64 > v)) {
                continue;
            }
            n += 1;
            let w = 1.0 / ((t as f64).powi(2) + super::compare::REL_MSE_EPSILON);
            let m = s / r;
            let v = ((q / r - m * m) * r / (r - 1.0)).max(0.0);
            var += w * v;
            bias2 += w * ((m - t as f64).powi(2) - v / r);
        }
        let n = n.max(1) as f64;
        Some((var / n, (bias2 / n).max(0.0)))
    }
}

/// Runs every configuration `runs` times and writes the three files, also
/// when interrupted (then with the runs finished so far).
pub fn bench(b: &Bench, interrupt: &AtomicBool) -> Result<Vec<Row>, DriveError> {
    std::fs::create_dir_all(&b.out).map_err(|e| {
        DriveError::Input(format!("--out {}: cannot create it: {e}", b.out.display()))
    })?;
    let mut rows: Vec<Row> = Vec::new();
    let mut finals: Vec<Finals> = b
        .configs
        .iter()
        .map(|_| Finals::new(b.reference.data.len()))
        .collect();
    let mut result = Ok(());
    'all: for (ci, c) in b.configs.iter().enumerate() {
        for k in 0..b.runs {
            let mut cfg = c.render.clone();
            cfg.seed = c.render.seed.wrapping_add(k);
            eprintln!(
                "bench: {} run {} of {} (seed {})",
                c.label,
                k + 1,
                b.runs,
                cfg.seed
            );
            match run_one(b, ci, k, &cfg, interrupt) {
                Ok((mut got, mean, pilot)) => {
                    rows.append(&mut got);
                    finals[ci].add(&mean);
                    if let Some(p) = pilot.map(|p| p.summary()) {
                        eprintln!("bench: {}: {p}", c.label);
                        finals[ci].pilots.push(p);
                    }
                }
                Err(e) => {
                    result = Err(e);
                    break 'all;
                }
            }
            write_outputs(b, &rows, &finals)?;
        }
    }
    write_outputs(b, &rows, &finals)?;
    result.map(|()| rows)
}

/// One run of one configuration: its measurements and its final average.
fn run_one(
    b: &Bench,
    config: usize,
    run: u64,
    cfg: &RenderConfig,
    interrupt: &AtomicBool,
) -> Result<(Vec<Row>, Image, Option<crate::run::pilot::PhotonPilot>), DriveError> {
    let backend = cfg
        .backend
        .create(&cfg.scene, &cfg.defines, cfg.size)
        .map_err(DriveError::Input)?;
    let rows = RefCell::new(Vec::new());
    let cpu0 = crate::os::tree_cpu_seconds();
    let observe = |o: &Observation| {
        let cpu = crate::os::tree_cpu_seconds() - cpu0;
        let acc = o.accumulator;
        let (rmse, rel_mse) = errors_of_sums(acc.sums(), acc.count, &b.reference, b.mask_above);
        rows.borrow_mut().push(Row {
            config,
            run: run + 1,
            seed: cfg.seed,
            iterations: acc.count,
            index: o.index,
            wall: o.wall_seconds,
            cpu,
            rmse,
            rel_mse,
        });
    };
    let clock = crate::run::budget::SystemClock::start();
    let env = RunEnv {
        clock: &clock,
        interrupt,
        observe: Some(&observe),
    };
    let out = run::render(cfg, backend.as_ref(), &env)?;
    let mean = out.accumulator.mean();
    Ok((rows.into_inner(), mean, out.state.photon_pilot))
}

/// Writes bench.csv, error-vs-time.png and summary.md from what is done.
fn write_outputs(b: &Bench, rows: &[Row], finals: &[Finals]) -> Result<(), DriveError> {
    let fail =
        |p: &Path, e: String| DriveError::Runtime(format!("cannot write {}: {e}", p.display()));
    let csv_path = b.out.join("bench.csv");
    crate::fsutil::write_bytes_atomic(&csv_path, csv(b, rows).as_bytes())
        .map_err(|e| fail(&csv_path, e.to_string()))?;
    if rows.is_empty() {
        return Ok(());
    }
    let png = b.out.join("error-vs-time.png");
    write_png(&png, &plot(b, rows), 900, 560).map_err(|e| fail(&png, e))?;
    let md = b.out.join("summary.md");
    crate::fsutil::write_bytes_atomic(&md, summary(b, rows, finals).as_bytes())
        .map_err(|e| fail(&md, e.to_string()))
}

/// The CSV: a header line and one line per measurement.
pub fn csv(b: &Bench, rows: &[Row]) -> String {
    let mut out = String::from(
        "config,backend,alpha,photons,run,seed,iterations,index,wall_seconds,cpu_seconds,rmse,rel_mse\n",
    );
    for r in rows {
        let c = &b.configs[r.config];
        let photons = c.photons.map_or(String::from("default"), |p| p.to_string());
        let _ = writeln!(
            out,
            "{},{},{},{},{},{},{},{},{:.6},{:.6},{:.6e},{:.6e}",
            c.label,
            c.backend,
            c.alpha,
            photons,
            r.run,
            r.seed,
            r.iterations,
            r.index,
            r.wall,
            r.cpu,
            r.rmse,
            r.rel_mse
        );
    }
    out
}

/// The rows of one configuration and run, in order.
fn run_rows(rows: &[Row], config: usize, run: u64) -> Vec<&Row> {
    rows.iter()
        .filter(|r| r.config == config && r.run == run)
        .collect()
}

/// The runs a configuration has rows for.
fn runs_of(rows: &[Row], config: usize) -> Vec<u64> {
    let mut runs: Vec<u64> = rows
        .iter()
        .filter(|r| r.config == config)
        .map(|r| r.run)
        .collect();
    runs.dedup();
    runs
}

/// A run's error at CPU time `t`: that of the last measurement by then.
fn error_at(run: &[&Row], t: f64) -> Option<f64> {
    run.iter()
        .take_while(|r| r.cpu <= t)
        .last()
        .map(|r| r.rel_mse)
}

/// A run's CPU time when its error first reached `level`.
fn time_to(run: &[&Row], level: f64) -> Option<f64> {
    run.iter().find(|r| r.rel_mse <= level).map(|r| r.cpu)
}

/// The median of the values, when more than half of the runs have one.
fn median(values: &[Option<f64>]) -> Option<f64> {
    let mut v: Vec<f64> = values.iter().flatten().copied().collect();
    if v.len() * 2 <= values.len() {
        return None;
    }
    v.sort_by(f64::total_cmp);
    let m = v.len() / 2;
    Some(if v.len() % 2 == 1 {
        v[m]
    } else {
        (v[m - 1] + v[m]) / 2.0
    })
}

/// Relative MSE against CPU seconds: a curve per configuration (the median
/// over runs on a log grid of times) with the runs' range as a band.
fn plot(b: &Bench, rows: &[Row]) -> Plot {
    let mut series = Vec::new();
    for (ci, c) in b.configs.iter().enumerate() {
        let runs: Vec<Vec<&Row>> = runs_of(rows, ci)
            .into_iter()
            .map(|k| run_rows(rows, ci, k))
            .collect();
        if runs.is_empty() {
            continue;
        }
        if runs.len() == 1 {
            let points = runs[0].iter().map(|r| (r.cpu, r.rel_mse)).collect();
            series.push(Series {
                name: c.label.clone(),
                points,
                band: None,
                dashed: false,
            });
            continue;
        }
        let grid = time_grid(&runs);
        let (mut points, mut band) = (Vec::new(), Vec::new());
        for t in grid {
            let at: Vec<Option<f64>> = runs.iter().map(|r| error_at(r, t)).collect();
            if at.iter().any(Option::is_none) {
                continue;
            }
            let v: Vec<f64> = at.iter().flatten().copied().collect();
            points.push((t, median(&at).unwrap_or(f64::NAN)));
            band.push((
                t,
                v.iter().copied().fold(f64::MAX, f64::min),
                v.iter().copied().fold(0.0, f64::max),
            ));
        }
        let name = format!("{} (median of {} runs, range)", c.label, runs.len());
        series.push(Series {
            name,
            points,
            band: Some(band),
            dashed: false,
        });
    }
    Plot {
        title: format!("error against time: {}", b.scene.display()),
        x_label: "CPU seconds".into(),
        y_label: "relative MSE against the reference".into(),
        log_x: true,
        log_y: true,
        series,
    }
}

/// 48 times from the latest first measurement to the earliest last one
/// (where every run has a value), spaced evenly in log time.
fn time_grid(runs: &[Vec<&Row>]) -> Vec<f64> {
    let first = runs
        .iter()
        .filter_map(|r| r.first())
        .map(|r| r.cpu)
        .fold(0.0, f64::max);
    let last = runs
        .iter()
        .filter_map(|r| r.last())
        .map(|r| r.cpu)
        .fold(f64::MAX, f64::min);
    if !(first > 0.0 && last >= first) {
        return vec![last];
    }
    (0..48)
        .map(|k| first * (last / first).powf(k as f64 / 47.0))
        .collect()
}

/// Per configuration: (final iterations, CPU s, wall s, rel MSE, RMSE),
/// medians over the runs.
fn finals_of(rows: &[Row], config: usize) -> Option<[f64; 5]> {
    let lasts: Vec<&Row> = runs_of(rows, config)
        .into_iter()
        .filter_map(|k| run_rows(rows, config, k).last().copied())
        .collect();
    let med = |f: fn(&Row) -> f64| median(&lasts.iter().map(|r| Some(f(r))).collect::<Vec<_>>());
    Some([
        med(|r| r.iterations as f64)?,
        med(|r| r.cpu)?,
        med(|r| r.wall)?,
        med(|r| r.rel_mse)?,
        med(|r| r.rmse)?,
    ])
}

/// The error levels of the time-to-error table: given, or three between
/// the worst first error and the best final one, evenly in log.
fn levels(b: &Bench, rows: &[Row]) -> Vec<f64> {
    if !b.levels.is_empty() {
        return b.levels.clone();
    }
    // From half the worst first error to a little above the best final
    // one (which half of that configuration's runs reach).
    let first = rows
        .iter()
        .filter(|r| r.iterations == 1)
        .map(|r| r.rel_mse)
        .fold(0.0, f64::max)
        / 2.0;
    let best = 1.25
        * (0..b.configs.len())
            .filter_map(|c| finals_of(rows, c))
            .map(|f| f[3])
            .fold(f64::MAX, f64::min);
    if !(first > best && best > 0.0) {
        return vec![best];
    }
    (0..3)
        .map(|k| first * (best / first).powf(k as f64 / 2.0))
        .collect()
}

/// "12.3 (1.80x)" against the smallest value of the column.
fn with_ratio(v: Option<f64>, best: f64) -> String {
    match v {
        Some(v) if best > 0.0 => format!("{v:.3} ({:.2}x)", v / best),
        Some(v) => format!("{v:.3}"),
        None => "not reached".into(),
    }
}

/// The summary's opening: what was measured, and each configuration's
/// final figures (and its pilots' choices).
fn header(b: &Bench, rows: &[Row], finals: &[Finals]) -> String {
    let mut md = format!(
        "# ppm-drive bench: {}\n\nReference {} ({}x{}); {} run(s) per configuration, master seeds {} + run - 1; \
         {} cores. Errors are relative MSE (mean of (a - b)^2 / (b^2 + 0.01)) of the average after each \
         iteration; times are CPU seconds of the whole process tree (medians over the runs).\n\n",
        b.scene.display(),
        b.reference_path.display(),
        b.reference.width,
        b.reference.height,
        b.runs,
        b.configs.first().map_or(0, |c| c.render.seed),
        crate::run::config::cores(),
    );
    if let Some(v) = b.mask_above {
        let _ = writeln!(
            md,
            "Pixels where the reference has a channel above {v} are left out (--mask-above).\n"
        );
    }
    md += "| configuration | iterations | CPU s | wall s | rel MSE | RMSE |\n|---|---|---|---|---|---|\n";
    for (ci, c) in b.configs.iter().enumerate() {
        if let Some(f) = finals_of(rows, ci) {
            let _ = writeln!(
                md,
                "| {} | {} | {:.2} | {:.2} | {:.4e} | {:.4e} |",
                c.label, f[0], f[1], f[2], f[3], f[4]
            );
        }
    }
    for (c, f) in b.configs.iter().zip(finals) {
        for (k, p) in f.pilots.iter().enumerate() {
            let _ = writeln!(md, "\n{} run {}: {p}", c.label, k + 1);
        }
    }
    md
}

/// For each of the `n` configurations and each point, the median over its
/// runs of `f(run, point)` (a time to an error level, an error at a time).
fn medians(
    rows: &[Row],
    n: usize,
    points: &[f64],
    f: fn(&[&Row], f64) -> Option<f64>,
) -> Vec<Vec<Option<f64>>> {
    (0..n)
        .map(|ci| {
            let runs: Vec<Vec<&Row>> = runs_of(rows, ci)
                .into_iter()
                .map(|k| run_rows(rows, ci, k))
                .collect();
            points
                .iter()
                .map(|&x| median(&runs.iter().map(|r| f(r, x)).collect::<Vec<_>>()))
                .collect()
        })
        .collect()
}

/// summary.md: the configurations, time to error, error at times, and the
/// variance and bias of the final average.
fn summary(b: &Bench, rows: &[Row], finals: &[Finals]) -> String {
    let n = b.configs.len();
    let mut md = header(b, rows, finals);
    let levels = levels(b, rows);
    md += "\n## CPU seconds to reach an error (ratio to the fastest)\n\n| configuration |";
    for l in &levels {
        let _ = write!(md, " rel MSE <= {l:.3e} |");
    }
    md += &format!("\n|---|{}\n", "---|".repeat(levels.len()));
    table(&mut md, b, &medians(rows, n, &levels, time_to));
    // Four times from when every configuration has its first measurement
    // to when the quickest to finish finished, evenly in log time.
    let t_end = (0..n)
        .filter_map(|c| finals_of(rows, c))
        .map(|f| f[1])
        .fold(f64::MAX, f64::min);
    let t_first = rows
        .iter()
        .filter(|r| r.iterations == 1)
        .map(|r| r.cpu)
        .fold(0.0, f64::max);
    let at: Vec<f64> = if t_first > 0.0 && t_end > t_first {
        (0..4)
            .map(|k| t_first * (t_end / t_first).powf(k as f64 / 3.0))
            .collect()
    } else {
        vec![t_end]
    };
    md += "\n## Error at a CPU time (ratio to the smallest)\n\n| configuration |";
    for t in &at {
        let _ = write!(md, " at {t:.2} s |");
    }
    md += &format!("\n|---|{}\n", "---|".repeat(at.len()));
    table(&mut md, b, &medians(rows, n, &at, error_at));
    md += &variance_and_bias(b, finals);
    md
}

/// Rows of a table whose cells carry a ratio to the column's smallest.
fn table(md: &mut String, b: &Bench, cells: &[Vec<Option<f64>>]) {
    let cols = cells.first().map_or(0, Vec::len);
    let best: Vec<f64> = (0..cols)
        .map(|j| cells.iter().filter_map(|r| r[j]).fold(f64::MAX, f64::min))
        .collect();
    for (c, row) in b.configs.iter().zip(cells) {
        let _ = write!(md, "| {} |", c.label);
        for (j, v) in row.iter().enumerate() {
            let _ = write!(md, " {} |", with_ratio(*v, best[j]));
        }
        md.push('\n');
    }
}

/// The final average's MSE split into the variance of a run and the squared
/// bias (paper Fig. 4: variance falls as N^-alpha, bias as N^(alpha-1)).
fn variance_and_bias(b: &Bench, finals: &[Finals]) -> String {
    let mut md = String::new();
    for (c, f) in b.configs.iter().zip(finals) {
        let Some((var, bias2)) = f.split(&b.reference, b.mask_above) else {
            continue;
        };
        if md.is_empty() {
            md = "\n## The final error: variance and bias (over the runs)\n\n\
                  Relative (each pixel weighted by 1 / (reference^2 + 0.01), as the relative MSE): \
                  one run's expected relative MSE = variance + bias^2.\n\n\
                  | configuration | rel MSE of one run | variance | bias^2 | bias share |\n|---|---|---|---|---|\n"
                .into();
        }
        let mse = var + bias2;
        let _ = writeln!(
            md,
            "| {} | {mse:.4e} | {var:.4e} | {bias2:.4e} | {:.0} % |",
            c.label,
            100.0 * bias2 / mse.max(f64::MIN_POSITIVE)
        );
    }
    md
}
