//! `--photons auto`: a short pilot picks the photons, and with the built-in
//! and mitsuba backends the eye samples per pixel, of each iteration so
//! that the error falls fastest per second.
//!
//! At the reference radius an iteration's per-pixel variance with M
//! photons and S eye samples per pixel is
//! `V(M, S) = e S^-γ + (p0 + p1/S) / M`: the eye pass's noise, which
//! photons do not reduce and eye samples do (faster than 1/S, as a pixel's
//! samples are stratified), and the density estimate's, whose part p1
//! more eye samples average away (they gather at other points of the
//! pixel) and whose part p0 they share (one photon map, points within a
//! radius of each other). Its cost is `c(M, S) = c0 + ce S + (cp + cps S) M`
//! (a photon hit deposits on every visible point within the radius, and
//! there are S times as many). As the radius shrinks (Eq. 16) the density
//! estimate's share grows like `1/R(i)` (Eq. 12), so the average of N
//! iterations has the variance `e S^-γ / N + ((p0 + p1/S) / M) (1/N²)
//! Σ 1/R(i)` (Eq. 13, [`schedule::mean_variance_ratio`]).
//!
//! The pilot renders [`PILOT_ITERATIONS`] iterations at each of two photon
//! counts and, when the backend lets the driver choose them
//! ([`Backend::eye_samples`]), at each of [`PILOT_EYE_SAMPLES`] eye
//! samples: two or four cells, all at the reference radius, with seeds of
//! their own (they are not averaged). It measures `V` and `c` (wall
//! seconds, the run's threads) in each cell and fits the model through
//! them ([`Model::fit`]). `V` is a cell's per-pixel sample variance
//! relative to the squared mean of all the cells' images, over the lit
//! pixels ([`Accumulator::relative_variance`]): every cell has the same
//! expectation (one radius), and with two iterations a cell's own mean is
//! too noisy a denominator (it made the variances high, the more so the
//! noisier the cell; the choice on light-fixture moved from 500k photons
//! and 6 eye samples to 700k and 8-12). With the pooled mean, 2 iterations
//! a cell chose what 4 with each cell's own mean had chosen (5 seeds per
//! example, 128x128), in half the time. With `--time T` the objective is the
//! variance of the average after `T' / c` iterations, T' being what the
//! pilot left of T (it runs inside the budget); with `--iterations
//! N`, the variance times time at N iterations (the inverse efficiency).
//! The pilot first picks the photon count at the backend's own eye
//! samples, on a 1-1.5-2-3-5-7 step within [`MIN_FACTOR`]..[`MAX_FACTOR`]
//! of the default, then the eye samples at that count from
//! [`EYE_SAMPLE_CHOICES`] (those whose visible points fit in half the free
//! memory). The bias (Eq. 18), which falls with N, is not in the model: the
//! choice errs towards more photons, and choosing both at once would make
//! iterations ever longer.
//!
//! The choice depends on measured time, so two runs may choose differently:
//! it is printed and recorded (report and checkpoint, where the eye samples
//! are part of the run's identity); a resume keeps the checkpoint's choice,
//! and `--photons M --spp S --radius R` with the recorded count, eye
//! samples and radius (the default count's, unless `--radius` was given:
//! the pilot trades photons per iteration against iterations, never the
//! radius) renders the same image. `--spp` fixes the eye samples: the
//! pilot then chooses the photons alone. With the Sobol sampler the eye
//! noise of the average falls faster than 1/N, so the model overstates it,
//! which errs towards fewer photons and more eye samples. (A bias
//! estimate from the pilot, the means at r1 and r1/√2 over 4 iterations
//! each, was tried: it was below its own noise and drove the choice to the
//! fewest photons.)

use super::config::RenderConfig;
use super::start::IterationPlan;
use super::state::RunIdentity;
use crate::accum::{Accumulator, LIT_FRACTION};
use crate::backend::{Backend, Control};
use crate::error::DriveError;
use crate::run::budget::Stop;
use crate::schedule;
use crate::seed::splitmix64;
use serde::{Deserialize, Serialize};
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

/// Iterations the pilot renders in each cell.
pub const PILOT_ITERATIONS: u64 = 2;
/// The pilot's counts: the default divided by this, and 4 times that.
const PILOT_DIVISOR: u64 = 16;
/// The chosen count stays within these multiples of the default.
const MIN_FACTOR: f64 = 1.0 / 32.0;
const MAX_FACTOR: f64 = 16.0;
/// The eye samples per pixel the pilot renders with, when it may choose.
pub const PILOT_EYE_SAMPLES: [u32; 2] = [1, 4];
/// The eye samples per pixel it may choose.
pub const EYE_SAMPLE_CHOICES: [u32; 8] = [1, 2, 3, 4, 6, 8, 12, 16];
/// Mixed into the master seed for the pilot's iterations.
const PILOT_SALT: u64 = 0x7069_6c6f_7421;

/// What the pilot measured and chose (recorded in the report and the
/// checkpoint).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct PhotonPilot {
    /// The two photon counts rendered.
    pub counts: [u64; 2],
    /// The eye samples per pixel rendered with each count, when the pilot
    /// chose them too (empty: the backend's own count).
    #[serde(default)]
    pub eye_samples: Vec<u32>,
    pub iterations_each: u64,
    /// Mean wall seconds per iteration: a row per eye-sample count (one
    /// row without), a column per photon count.
    #[serde(deserialize_with = "rows")]
    pub seconds: Vec<[f64; 2]>,
    /// Relative variance of one iteration (lit pixels), the same cells.
    #[serde(deserialize_with = "rows")]
    pub variance: Vec<[f64; 2]>,
    /// The fitted model: `c(M, S) = cost_fixed + cost_per_eye_sample S +
    /// (cost_per_photon + cost_per_photon_eye_sample S) M` and
    /// `V(M, S) = variance_eye S^-variance_eye_exponent + (shared +
    /// (variance_photons - shared) / S) / M` (shared:
    /// `variance_photons_shared`), with S = 1 for the backend's own count
    /// when the pilot does not choose it.
    pub cost_fixed: f64,
    pub cost_per_photon: f64,
    #[serde(default)]
    pub cost_per_eye_sample: f64,
    #[serde(default)]
    pub cost_per_photon_eye_sample: f64,
    pub variance_eye: f64,
    #[serde(default)]
    pub variance_eye_exponent: f64,
    pub variance_photons: f64,
    #[serde(default)]
    pub variance_photons_shared: f64,
    /// The count without `auto` (the backend's default).
    pub default: u64,
    pub chosen: u64,
    /// The backend's own eye samples per pixel and the pilot's choice, when
    /// it chose them.
    #[serde(default)]
    pub default_eye_samples: Option<u32>,
    #[serde(default)]
    pub chosen_eye_samples: Option<u32>,
    /// What the choice optimised for: `--iterations N`, or the seconds of
    /// `--time T` that the pilot left (it runs inside the budget).
    pub horizon: Horizon,
    /// The model's objective at the default over that at the choice
    /// (variance at the deadline, or variance times time at N iterations).
    pub predicted_gain: f64,
    /// Wall seconds the pilot took.
    pub pilot_seconds: f64,
}

/// Reads the cells' rows, or the single row that checkpoints written
/// before the pilot chose eye samples hold, so that they still resume.
fn rows<'de, D: serde::Deserializer<'de>>(d: D) -> Result<Vec<[f64; 2]>, D::Error> {
    #[derive(Deserialize)]
    #[serde(untagged)]
    enum Rows {
        Many(Vec<[f64; 2]>),
        One([f64; 2]),
    }
    Ok(match Rows::deserialize(d)? {
        Rows::Many(rows) => rows,
        Rows::One(row) => vec![row],
    })
}

/// The length of run the pilot chooses for.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Horizon {
    Iterations(u64),
    Seconds(f64),
}

/// What the pilot rendered: the counts, the eye samples (none: the
/// backend's own), and each cell's mean seconds and variance per iteration.
#[derive(Clone, Debug, PartialEq)]
struct Cells {
    counts: [u64; 2],
    eye_samples: Vec<u32>,
    seconds: Vec<[f64; 2]>,
    variance: Vec<[f64; 2]>,
}

/// What the choice is made for and among: the run's horizon and alpha,
/// the default photons and eye samples, and the most eye samples allowed.
#[derive(Clone, Copy, Debug)]
struct Goal {
    horizon: Horizon,
    alpha: f64,
    default: u64,
    default_eye_samples: Option<u32>,
    max_eye_samples: u32,
}

/// Runs the pilot for the run `id` (whose photons are the default count)
/// and returns its choice; an interrupt stops it with nothing averaged.
pub(super) fn choose(
    cfg: &RenderConfig,
    backend: &dyn Backend,
    id: &RunIdentity,
    interrupt: &AtomicBool,
) -> Result<PhotonPilot, DriveError> {
    let start = Instant::now();
    let default = id.photons;
    let m1 = (default / PILOT_DIVISOR).max(1000);
    let default_eye_samples = backend.eye_samples();
    let max_eye_samples = max_eye_samples(backend, default);
    // The cells' eye samples too must fit in memory.
    let eye_samples: Vec<u32> = match default_eye_samples {
        None => vec![],
        Some(_) => PILOT_EYE_SAMPLES
            .into_iter()
            .filter(|&s| s <= max_eye_samples)
            .collect(),
    };
    let mut pilot_id = id.clone();
    pilot_id.seed = splitmix64(id.seed ^ PILOT_SALT);
    let plan = IterationPlan::new(pilot_id, cfg, super::config::cores())?;
    let rows: Vec<Option<u32>> = match eye_samples.as_slice() {
        [] => vec![None],
        s => s.iter().map(|&s| Some(s)).collect(),
    };
    let mut cells = Cells {
        counts: [m1, 4 * m1],
        eye_samples,
        seconds: vec![],
        variance: vec![],
    };
    // Each cell's iterations, then the spread of each cell about the mean of
    // them all: every cell has the same expectation (one radius), so the
    // pooled mean is a steadier denominator than a cell's own few images.
    let mut accs = Vec::new();
    for (row, &eye_samples) in rows.iter().enumerate() {
        let mut seconds = [0.0; 2];
        for (c, &m) in cells.counts.iter().enumerate() {
            let first = 1 + (2 * row + c) as u64 * PILOT_ITERATIONS;
            let acc;
            (seconds[c], acc) = measure_cell(backend, &plan, first, (m, eye_samples), interrupt)?;
            accs.push(acc);
        }
        cells.seconds.push(seconds);
    }
    let mut pooled = accs[0].clone();
    accs[1..].iter().for_each(|a| pooled.merge(a));
    let mean = pooled.mean();
    let spread = |a: &Accumulator| {
        a.relative_variance(&mean, LIT_FRACTION)
            .map(|(v, _)| v)
            .ok_or_else(|| {
                DriveError::Runtime(
                    "--photons auto: the pilot's images are black (no lit pixel to measure \
                     noise on); give --photons M"
                        .into(),
                )
            })
    };
    for row in accs.chunks_exact(2) {
        cells.variance.push([spread(&row[0])?, spread(&row[1])?]);
    }
    // The run's clock started before the pilot: what is left of `--time`.
    let horizon = match cfg.stop {
        Stop::Iterations(n) => Horizon::Iterations(n),
        Stop::Time(t) => Horizon::Seconds(t.saturating_sub(start.elapsed()).as_secs_f64()),
    };
    let goal = Goal {
        horizon,
        alpha: id.alpha,
        default,
        default_eye_samples,
        max_eye_samples,
    };
    let mut p = fit(cells, goal);
    p.pilot_seconds = start.elapsed().as_secs_f64();
    Ok(p)
}

/// Renders the [`PILOT_ITERATIONS`] iterations of one cell from index
/// `first` of the pilot's plan, at the reference radius with `photons` and
/// `eye_samples`; returns their mean wall seconds and their images'
/// statistics.
fn measure_cell(
    backend: &dyn Backend,
    plan: &IterationPlan,
    first: u64,
    (photons, eye_samples): (u64, Option<u32>),
    interrupt: &AtomicBool,
) -> Result<(f64, Accumulator), DriveError> {
    let (mut seconds, mut acc) = (0.0, None::<Accumulator>);
    for index in first..first + PILOT_ITERATIONS {
        let mut spec = plan.spec(index);
        // Every cell at the reference radius: only M and S differ.
        let id = &plan.identity;
        (spec.photons, spec.radius, spec.radius3) = (photons, id.radius, id.radius3);
        spec.eye_samples = eye_samples;
        let (img, took) = render_one(backend, &spec, interrupt)?;
        seconds += took / PILOT_ITERATIONS as f64;
        super::check_image(&img, spec.expect_size).map_err(|e| {
            DriveError::Runtime(format!("--photons auto: a pilot iteration failed: {e}"))
        })?;
        plan.learn_size(img.width, img.height);
        acc.get_or_insert_with(|| Accumulator::new(img.width, img.height))
            .add(&img);
    }
    Ok((
        seconds,
        acc.expect("a cell renders PILOT_ITERATIONS > 0 iterations"),
    ))
}

/// The most eye samples per pixel of [`EYE_SAMPLE_CHOICES`] whose
/// iteration fits in half the free memory (at least 1).
fn max_eye_samples(backend: &dyn Backend, photons: u64) -> u32 {
    let free = crate::os::available_memory().unwrap_or(u64::MAX);
    EYE_SAMPLE_CHOICES
        .into_iter()
        .filter(|&s| backend.memory_needed(photons, Some(s)).unwrap_or(0) <= free / 2)
        .max()
        .unwrap_or(1)
}

/// Renders one pilot iteration, cancelling it when `interrupt` is raised;
/// returns the image and the wall seconds of the render itself (timed on
/// the rendering thread, free of the interrupt watch's polling interval).
fn render_one(
    backend: &dyn Backend,
    spec: &crate::backend::IterationSpec,
    interrupt: &AtomicBool,
) -> Result<(crate::image::Image, f64), DriveError> {
    let ctl = Control::default();
    std::thread::scope(|s| {
        let job = s.spawn(|| {
            let t = Instant::now();
            let img = crate::backend::render_caught(backend, spec, &ctl);
            img.map(|img| (img, t.elapsed().as_secs_f64()))
        });
        while !job.is_finished() {
            if interrupt.load(Ordering::SeqCst) {
                ctl.cancel();
            }
            std::thread::sleep(Duration::from_millis(10));
        }
        let result = job
            .join()
            .expect("render_caught returns the panics of a backend");
        if interrupt.load(Ordering::SeqCst) {
            return Err(DriveError::Interrupted(
                "interrupted during the --photons auto pilot; nothing was averaged".into(),
            ));
        }
        result.map_err(|e| {
            DriveError::Runtime(format!(
                "--photons auto: a pilot iteration failed: {e}; give --photons M to skip the pilot"
            ))
        })
    })
}

/// The fitted cost and variance model (see the module header).
#[derive(Clone, Copy, Debug, PartialEq)]
struct Model {
    /// `c(M, S) = c0 + ce S + (cp + cps S) M`.
    c0: f64,
    ce: f64,
    cp: f64,
    cps: f64,
    /// `V(M, S) = e S^-gamma + (p0 + p1 / S) / M`.
    e: f64,
    gamma: f64,
    p0: f64,
    p1: f64,
}

impl Model {
    /// Fits the model through the cells: per row, a line in M for the cost
    /// (at least a tenth of the smaller count's time fixed) and a line in
    /// 1/M for the variance (the eye part at least a millionth of the
    /// cell's); across the rows, the cost's slopes in S not negative, the
    /// eye part's exponent within 0..2 and the photons' parts not negative.
    /// One row (S = 1, the backend's own count) gives the line alone.
    fn fit(cells: &Cells) -> Model {
        let [m1, m2] = cells.counts.map(|m| m as f64);
        let rows: Vec<[f64; 4]> = (cells.seconds.iter().zip(&cells.variance))
            .map(|(t, v)| {
                let k = ((t[1] - t[0]) / (m2 - m1)).max(1e-15);
                let p = ((v[0] - v[1]) / (1.0 / m1 - 1.0 / m2)).max(0.0);
                [
                    (t[0] - k * m1).max(0.1 * t[0]),
                    k,
                    (v[0] - p / m1).max(1e-6 * v[0]),
                    p,
                ]
            })
            .collect();
        let [b1, k1, e1, q1] = rows[0];
        let Some((&[b2, k2, e2, q2], &[s1, s2])) =
            rows.get(1).zip(cells.eye_samples.first_chunk::<2>())
        else {
            return Model {
                c0: b1,
                ce: 0.0,
                cp: k1,
                cps: 0.0,
                e: e1,
                gamma: 0.0,
                p0: q1,
                p1: 0.0,
            };
        };
        let (s1, s2) = (s1 as f64, s2 as f64);
        let (ce, cps) = (
            ((b2 - b1) / (s2 - s1)).max(0.0),
            ((k2 - k1) / (s2 - s1)).max(0.0),
        );
        let gamma = ((e1 / e2).ln() / (s2 / s1).ln()).clamp(0.0, 2.0);
        let p1 = ((q1 - q2) / (1.0 / s1 - 1.0 / s2)).max(0.0);
        Model {
            c0: (b1 - ce * s1).max(0.0),
            ce,
            cp: (k1 - cps * s1).max(0.0),
            cps,
            e: e1 * s1.powf(gamma),
            gamma,
            p0: (q1 - p1 / s1).max(0.0),
            p1,
        }
    }

    fn cost(&self, m: f64, s: f64) -> f64 {
        self.c0 + self.ce * s + (self.cp + self.cps * s) * m
    }

    /// The variance of the average of n iterations (Eq. 13).
    fn average(&self, m: f64, s: f64, n: u64, alpha: f64) -> f64 {
        let photons = (self.p0 + self.p1 / s) / m;
        self.e * s.powf(-self.gamma) / n as f64 + photons * schedule::mean_variance_ratio(n, alpha)
    }
}

/// The model through the cells and its choice for `goal`: first the count
/// at the backend's own eye samples; then, if the pilot may choose them,
/// the eye samples at that count. Both steps take the best by the
/// horizon's objective. Choosing both at once would take ever longer
/// iterations, as the model has no bias term (Eq. 18) to stop it; at the
/// photon-only count, eye samples are added while they pay for themselves
/// (they reduce the density estimate's noise too, for the cost of the eye
/// pass alone).
fn fit(cells: Cells, goal: Goal) -> PhotonPilot {
    let model = Model::fit(&cells);
    let objective = |m: f64, s: f64| match goal.horizon {
        Horizon::Iterations(n) => model.average(m, s, n, goal.alpha) * n as f64 * model.cost(m, s),
        Horizon::Seconds(t) => {
            let n = ((t / model.cost(m, s)).floor() as u64).clamp(1, schedule::MAX_INDEX - 1);
            model.average(m, s, n, goal.alpha)
        }
    };
    let of = |(m, s): (u64, Option<u32>)| objective(m as f64, s.map_or(1.0, f64::from));
    let best = |pairs: &mut dyn Iterator<Item = (u64, Option<u32>)>, or| {
        pairs.min_by(|&a, &b| of(a).total_cmp(&of(b))).unwrap_or(or)
    };
    let lo = (goal.default as f64 * MIN_FACTOR).max(1000.0);
    let hi = (goal.default as f64 * MAX_FACTOR).max(1000.0);
    let own = (goal.default, goal.default_eye_samples);
    let (chosen, own_eye) = best(&mut candidates(lo, hi).map(|m| (m, own.1)), own);
    let eye = EYE_SAMPLE_CHOICES
        .into_iter()
        .filter(|&s| s <= goal.max_eye_samples);
    let (chosen, chosen_eye_samples) = match own_eye {
        None => (chosen, None),
        Some(_) => best(&mut eye.map(|s| (chosen, Some(s))), (chosen, own_eye)),
    };
    PhotonPilot {
        counts: cells.counts,
        eye_samples: cells.eye_samples,
        iterations_each: PILOT_ITERATIONS,
        seconds: cells.seconds,
        variance: cells.variance,
        cost_fixed: model.c0,
        cost_per_photon: model.cp,
        cost_per_eye_sample: model.ce,
        cost_per_photon_eye_sample: model.cps,
        variance_eye: model.e,
        variance_eye_exponent: model.gamma,
        variance_photons: model.p0 + model.p1,
        variance_photons_shared: model.p0,
        default: goal.default,
        chosen,
        default_eye_samples: goal.default_eye_samples,
        chosen_eye_samples,
        horizon: goal.horizon,
        predicted_gain: of(own) / of((chosen, chosen_eye_samples)),
        pilot_seconds: 0.0,
    }
}

/// The counts of the 1-1.5-2-3-5-7 steps from about `lo` to about `hi`.
fn candidates(lo: f64, hi: f64) -> impl Iterator<Item = u64> {
    let (first, last) = (round_count(lo), round_count(hi));
    let steps = [1.0, 1.5, 2.0, 3.0, 5.0, 7.0];
    (0..20)
        .flat_map(move |e| steps.map(|s| (s * 10f64.powi(e)).round() as u64))
        .filter(move |&m| m >= first && m <= last)
}

/// `m` rounded to the nearest (in ratio) of 1, 1.5, 2, 3, 5, 7 times a
/// power of ten: a coarse step, so that repeated pilots usually agree.
fn round_count(m: f64) -> u64 {
    let decade = 10f64.powf(m.log10().floor());
    let steps = [1.0, 1.5, 2.0, 3.0, 5.0, 7.0, 10.0];
    let best = steps
        .iter()
        .map(|s| s * decade)
        .min_by(|a, b| (a / m).ln().abs().total_cmp(&(b / m).ln().abs()))
        .unwrap();
    best.round() as u64
}

impl PhotonPilot {
    /// One line for stderr.
    pub fn summary(&self) -> String {
        let horizon = match self.horizon {
            Horizon::Iterations(n) => format!("{n} iterations"),
            Horizon::Seconds(t) => format!("{t:.1} s"),
        };
        let (n, [m1, m2]) = (self.iterations_each, self.counts);
        let (e, b) = (self.variance_eye, self.variance_photons / 1e6);
        let (chosen, default) = (self.chosen, self.default);
        match (
            self.chosen_eye_samples,
            self.default_eye_samples,
            &self.eye_samples[..],
        ) {
            (Some(s), Some(s0), &[s1, s2]) => format!(
                "--photons auto: pilot of {n} iterations at {m1} and {m2} photons and {s1} and \
                 {s2} eye samples per pixel ({:.1} s): {:.3} s + {:.3} s per eye sample + \
                 ({:.3} s + {:.3} s per eye sample) per million photons per iteration, relative \
                 variance {e:.3e} S^-{:.2} + ({:.3e} + {:.3e} / S) / (M / 1e6); chose {chosen} \
                 photons per iteration and {s} eye samples per pixel for {horizon} (predicted \
                 {:.2}x as efficient as the default {default} photons and {s0} eye samples)",
                self.pilot_seconds,
                self.cost_fixed,
                self.cost_per_eye_sample,
                self.cost_per_photon * 1e6,
                self.cost_per_photon_eye_sample * 1e6,
                self.variance_eye_exponent,
                self.variance_photons_shared / 1e6,
                b - self.variance_photons_shared / 1e6,
                self.predicted_gain,
            ),
            _ => format!(
                "--photons auto: pilot of {n} iterations at {m1} and {m2} photons ({:.1} s): \
                 {:.3} s + {:.3} s per million photons per iteration, relative variance \
                 {e:.3e} + {b:.3e} / (M / 1e6); chose {chosen} photons per iteration for \
                 {horizon} (predicted {:.2}x as efficient as the default {default})",
                self.pilot_seconds,
                self.cost_fixed,
                self.cost_per_photon * 1e6,
                self.predicted_gain,
            ),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The pilot's choice from the cells of one row (the backend's own eye
    /// samples).
    fn one_row(
        counts: [u64; 2],
        seconds: [f64; 2],
        variance: [f64; 2],
        default: u64,
        (horizon, alpha): (Horizon, f64),
    ) -> PhotonPilot {
        let cells = Cells {
            counts,
            eye_samples: vec![],
            seconds: vec![seconds],
            variance: vec![variance],
        };
        let goal = Goal {
            horizon,
            alpha,
            default,
            default_eye_samples: None,
            max_eye_samples: 16,
        };
        fit(cells, goal)
    }

    /// Brute force over every count from 1000 to 16M in steps of 1000.
    fn best_by_brute_force(p: &PhotonPilot, alpha: f64, n: u64) -> f64 {
        let f = |m: f64| {
            let avg = p.variance_eye / n as f64
                + p.variance_photons / m * schedule::mean_variance_ratio(n, alpha);
            avg * n as f64 * (p.cost_fixed + p.cost_per_photon * m)
        };
        (1..=16_000)
            .map(|k| k as f64 * 1000.0)
            .min_by(|a, b| f(*a).total_cmp(&f(*b)))
            .unwrap()
    }

    #[test]
    fn the_fit_recovers_a_known_model_and_its_optimum() {
        let (a, b, c0, c1) = (0.01, 2000.0, 0.5, 1e-6);
        let counts = [62_500, 250_000];
        let v = counts.map(|m| a + b / m as f64);
        let s = counts.map(|m| c0 + c1 * m as f64);
        // One iteration: the closed form sqrt(B c0 / (A c1)) = 316228.
        let p = one_row(counts, s, v, 1_000_000, (Horizon::Iterations(1), 0.7));
        assert!((p.variance_eye - a).abs() < 1e-9, "{p:?}");
        assert!((p.variance_photons - b).abs() < 1e-6, "{p:?}");
        assert!((p.cost_fixed - c0).abs() < 1e-9 && (p.cost_per_photon - c1).abs() < 1e-15);
        assert_eq!(p.chosen, 300_000);
        assert!(p.predicted_gain > 1.0, "{p:?}");
        // Longer runs shrink the radius, so the photons' share grows: more photons.
        for n in [10, 100, 1000] {
            let p = one_row(counts, s, v, 1_000_000, (Horizon::Iterations(n), 0.7));
            let best = best_by_brute_force(&p, 0.7, n);
            // Within the coarsest step (5/3) of the best of all counts.
            let ratio = p.chosen as f64 / best;
            assert!(
                (0.6..1.67).contains(&ratio),
                "n = {n}: {} vs {best}",
                p.chosen
            );
        }
        let long = one_row(counts, s, v, 1_000_000, (Horizon::Iterations(1000), 0.7));
        assert!(long.chosen > p.chosen, "{long:?}");
        // A time budget: the best of the candidates for the variance at the deadline.
        let t = one_row(counts, s, v, 1_000_000, (Horizon::Seconds(100.0), 0.7));
        let at = |m: f64| {
            let n = (100.0 / (c0 + c1 * m)).floor() as u64;
            a / n as f64 + b / m * schedule::mean_variance_ratio(n, 0.7)
        };
        for m in candidates(31_250.0, 16e6) {
            assert!(
                at(t.chosen as f64) <= at(m as f64),
                "{} worse than {m}",
                t.chosen
            );
        }
    }

    #[test]
    fn the_choice_stays_within_its_bounds() {
        // No eye noise: as many photons as allowed; no photon noise: as few.
        let one = (Horizon::Iterations(1), 0.7);
        let p = one_row([62_500, 250_000], [0.1, 0.4], [0.02, 0.005], 1_000_000, one);
        assert_eq!(p.chosen, 15_000_000);
        let p = one_row([62_500, 250_000], [0.1, 0.4], [0.01, 0.01], 1_000_000, one);
        assert_eq!(p.chosen, 30_000);
    }

    /// Four cells of a known model (photons and eye samples): the fit
    /// recovers it, the count is the one-row choice at one eye sample, and
    /// the eye samples are the best at that count within the memory bound.
    #[test]
    fn the_fit_recovers_eye_samples_and_chooses_them_at_the_photon_count() {
        let (c0, ce, cp, cps) = (0.01, 0.008, 4e-7, 2e-9);
        let (e, gamma, p0, p1) = (0.03, 1.5, 3000.0, 3000.0);
        let counts = [62_500u64, 250_000];
        let cell = |s: f64| {
            let t = counts.map(|m| c0 + ce * s + (cp + cps * s) * m as f64);
            let v = counts.map(|m| e * s.powf(-gamma) + (p0 + p1 / s) / m as f64);
            (t, v)
        };
        let ((t1, v1), (t4, v4)) = (cell(1.0), cell(4.0));
        let cells = Cells {
            counts,
            eye_samples: PILOT_EYE_SAMPLES.to_vec(),
            seconds: vec![t1, t4],
            variance: vec![v1, v4],
        };
        let horizon = Horizon::Seconds(20.0);
        let goal = |max_eye_samples| Goal {
            horizon,
            alpha: 0.7,
            default: 1_000_000,
            default_eye_samples: Some(1),
            max_eye_samples,
        };
        let p = fit(cells.clone(), goal(16));
        let close = |a: f64, b: f64| (a - b).abs() <= 1e-9 * b.abs().max(1e-12);
        let fitted = [
            (p.cost_fixed, c0),
            (p.cost_per_eye_sample, ce),
            (p.cost_per_photon, cp),
            (p.cost_per_photon_eye_sample, cps),
            (p.variance_eye, e),
            (p.variance_eye_exponent, gamma),
            (p.variance_photons, p0 + p1),
            (p.variance_photons_shared, p0),
        ];
        for (k, (got, want)) in fitted.into_iter().enumerate() {
            assert!(close(got, want), "parameter {k}: {got} vs {want}: {p:?}");
        }
        // The count: the one-row choice from the cells at one eye sample.
        let alone = one_row(counts, t1, v1, 1_000_000, (horizon, 0.7));
        assert_eq!(p.chosen, alone.chosen, "{p:?}");
        // The eye samples: the best at that count, worked out here.
        let m = p.chosen as f64;
        let at = |s: f64| {
            let c = c0 + ce * s + (cp + cps * s) * m;
            let n = (20.0 / c).floor() as u64;
            e * s.powf(-gamma) / n as f64
                + (p0 + p1 / s) / m * schedule::mean_variance_ratio(n, 0.7)
        };
        let best = EYE_SAMPLE_CHOICES
            .into_iter()
            .min_by(|&a, &b| at(a as f64).total_cmp(&at(b as f64)))
            .unwrap();
        assert!(
            best > 1 && best < 16,
            "not at an end of the choices: {best}"
        );
        assert_eq!(p.chosen_eye_samples, Some(best), "{p:?}");
        assert_eq!(p.default_eye_samples, Some(1));
        assert!(
            p.predicted_gain > alone.predicted_gain,
            "{p:?} vs {alone:?}"
        );
        // Memory allows at most 2.
        let p = fit(cells, goal(2));
        assert_eq!(p.chosen_eye_samples, Some(2), "{p:?}");
    }

    /// A pilot recorded before eye samples were chosen (one row of cells,
    /// no eye-sample fields) still reads, so its checkpoint resumes.
    #[test]
    fn a_pilot_of_photons_alone_from_an_older_checkpoint_reads() {
        let old = r#"{"counts":[62500,250000],"iterations_each":4,"seconds":[0.05,0.12],
            "variance":[0.12,0.05],"cost_fixed":0.01,"cost_per_photon":4e-7,
            "variance_eye":0.02,"variance_photons":6000.0,"default":1000000,
            "chosen":300000,"horizon":{"seconds":20.0},"predicted_gain":1.3,
            "pilot_seconds":0.7}"#;
        let p: PhotonPilot = serde_json::from_str(old).unwrap();
        assert_eq!(
            (&p.seconds, &p.variance),
            (&vec![[0.05, 0.12]], &vec![[0.12, 0.05]])
        );
        assert_eq!((p.chosen, p.chosen_eye_samples), (300_000, None));
        let again: PhotonPilot = serde_json::from_str(&serde_json::to_string(&p).unwrap()).unwrap();
        assert_eq!(again, p);
    }

    #[test]
    fn counts_round_to_a_coarse_step() {
        for (m, want) in [
            (316_228.0, 300_000),
            (1_150_000.0, 1_000_000),
            (1_300_000.0, 1_500_000),
            (6_400.0, 7_000),
        ] {
            assert_eq!(round_count(m), want, "{m}");
        }
    }
}
