//! `--photons auto`: a short pilot picks the photon count per iteration
//! that makes the error fall fastest per second.
//!
//! At the reference radius an iteration's per-pixel variance is
//! `V(M) = A + B/M` (A: the eye pass's noise, which photons do not reduce;
//! B/M: the density estimate's) and its cost is `c(M) = c0 + c1 M`. As the
//! radius shrinks (Eq. 16) the density estimate's share grows like
//! `1/R(i)` (Eq. 12), so the average of N iterations has the variance
//! `A/N + (B/M) (1/N²) Σ 1/R(i)` (Eq. 13, [`schedule::mean_variance_ratio`]).
//! The pilot renders [`PILOT_ITERATIONS`] iterations at each of two counts
//! at the reference radius, with seeds of their own (they are not
//! averaged), measures `V` (the relative variance over the lit pixels,
//! [`Accumulator::relative_noise`]) and `c` (wall seconds, the run's
//! threads) at both, solves for A, B, c0, c1, and picks, on a
//! 1-1.5-2-3-5-7 step within [`MIN_FACTOR`]..[`MAX_FACTOR`] of the default:
//! with `--time T`, the count whose average after `T / c(M)` iterations has
//! the least variance; with `--iterations N`, the count with the least
//! variance times time at N iterations (the most efficient). The bias
//! (Eq. 18), which falls with N, is not in the model: the choice errs
//! towards more photons.
//!
//! The choice depends on measured time, so two runs may choose differently:
//! it is printed and recorded (report and checkpoint); a resume keeps the
//! checkpoint's count, and `--photons M --radius R` with the recorded count
//! and radius (the default count's, unless `--radius` was given: the pilot
//! trades photons per iteration against iterations, never the radius)
//! repeats a run exactly. With the Sobol sampler the eye noise of the
//! average falls faster than 1/N, so the pilot's A overstates it, which
//! also errs towards more photons. (A bias estimate from the pilot, the
//! means at r1 and r1/√2 over 4 iterations each, was tried: it was below
//! its own noise and drove the choice to the fewest photons.)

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

/// Iterations the pilot renders at each of its two photon counts.
pub const PILOT_ITERATIONS: u64 = 4;
/// The pilot's counts: the default divided by this, and 4 times that.
const PILOT_DIVISOR: u64 = 16;
/// The chosen count stays within these multiples of the default.
const MIN_FACTOR: f64 = 1.0 / 32.0;
const MAX_FACTOR: f64 = 16.0;
/// Mixed into the master seed for the pilot's iterations.
const PILOT_SALT: u64 = 0x7069_6c6f_7421;

/// What the pilot measured and chose (recorded in the report and the
/// checkpoint).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct PhotonPilot {
    /// The two photon counts rendered.
    pub counts: [u64; 2],
    pub iterations_each: u64,
    /// Mean wall seconds per iteration at each count.
    pub seconds: [f64; 2],
    /// Relative variance of one iteration (lit pixels) at each count.
    pub variance: [f64; 2],
    /// The fitted model: `c(M) = cost_fixed + cost_per_photon M`,
    /// `V(M) = variance_eye + variance_photons / M`.
    pub cost_fixed: f64,
    pub cost_per_photon: f64,
    pub variance_eye: f64,
    pub variance_photons: f64,
    /// The count without `auto` (the backend's default).
    pub default: u64,
    pub chosen: u64,
    /// What the choice optimised for: `--iterations N` or `--time T`.
    pub horizon: Horizon,
    /// The model's objective at the default over that at the chosen count
    /// (variance at the deadline, or variance times time at N iterations).
    pub predicted_gain: f64,
    /// Wall seconds the pilot took.
    pub pilot_seconds: f64,
}

/// The length of run the pilot chooses for.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Horizon {
    Iterations(u64),
    Seconds(f64),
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
    let counts = [m1, 4 * m1];
    let mut pilot_id = id.clone();
    pilot_id.seed = splitmix64(id.seed ^ PILOT_SALT);
    let plan = IterationPlan::new(pilot_id, cfg, super::config::cores())?;
    let mut seconds = [0.0; 2];
    let mut variance = [0.0; 2];
    for (c, &m) in counts.iter().enumerate() {
        let mut acc: Option<Accumulator> = None;
        for k in 1..=PILOT_ITERATIONS {
            let mut spec = plan.spec(k + c as u64 * PILOT_ITERATIONS);
            // Both counts at the reference radius: only M differs.
            (spec.photons, spec.radius, spec.radius3) = (m, id.radius, id.radius3);
            let (img, took) = render_one(backend, &spec, interrupt)?;
            seconds[c] += took / PILOT_ITERATIONS as f64;
            super::check_image(&img, spec.expect_size).map_err(|e| {
                DriveError::Runtime(format!("--photons auto: a pilot iteration failed: {e}"))
            })?;
            plan.learn_size(img.width, img.height);
            acc.get_or_insert_with(|| Accumulator::new(img.width, img.height))
                .add(&img);
        }
        let noise = acc
            .and_then(|a| a.relative_noise(LIT_FRACTION))
            .ok_or_else(|| {
                DriveError::Runtime(
                    "--photons auto: the pilot's images are black (no lit pixel to measure \
                 noise on); give --photons M"
                        .into(),
                )
            })?;
        variance[c] = noise.relative.powi(2) * PILOT_ITERATIONS as f64;
    }
    let horizon = match cfg.stop {
        Stop::Iterations(n) => Horizon::Iterations(n),
        Stop::Time(t) => Horizon::Seconds(t.as_secs_f64()),
    };
    let mut p = fit(counts, seconds, variance, default, (horizon, id.alpha));
    p.pilot_seconds = start.elapsed().as_secs_f64();
    Ok(p)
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

/// The model through the two measurements and its best count for a run of
/// `horizon` at `alpha`.
fn fit(
    counts: [u64; 2],
    seconds: [f64; 2],
    variance: [f64; 2],
    default: u64,
    (horizon, alpha): (Horizon, f64),
) -> PhotonPilot {
    let [m1, m2] = counts.map(|m| m as f64);
    let cost_per_photon = ((seconds[1] - seconds[0]) / (m2 - m1)).max(1e-15);
    // The fixed cost is at least a tenth of the smaller pilot's time.
    let cost_fixed = (seconds[0] - cost_per_photon * m1).max(0.1 * seconds[0]);
    let variance_photons = ((variance[0] - variance[1]) / (1.0 / m1 - 1.0 / m2)).max(0.0);
    let variance_eye = (variance[0] - variance_photons / m1).max(1e-6 * variance[0]);
    let cost = |m: f64| cost_fixed + cost_per_photon * m;
    // The variance of the average of n iterations of m photons (Eq. 13).
    let average = |m: f64, n: u64| {
        variance_eye / n as f64 + variance_photons / m * schedule::mean_variance_ratio(n, alpha)
    };
    let objective = |m: f64| match horizon {
        Horizon::Iterations(n) => average(m, n) * n as f64 * cost(m),
        Horizon::Seconds(t) => {
            let n = ((t / cost(m)).floor() as u64).clamp(1, schedule::MAX_INDEX - 1);
            average(m, n)
        }
    };
    let lo = (default as f64 * MIN_FACTOR).max(1000.0);
    let hi = (default as f64 * MAX_FACTOR).max(1000.0);
    let chosen = candidates(lo, hi)
        .min_by(|&a, &b| objective(a as f64).total_cmp(&objective(b as f64)))
        .unwrap_or(default);
    PhotonPilot {
        counts,
        iterations_each: PILOT_ITERATIONS,
        seconds,
        variance,
        cost_fixed,
        cost_per_photon,
        variance_eye,
        variance_photons,
        default,
        chosen,
        horizon,
        predicted_gain: objective(default as f64) / objective(chosen as f64),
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
        format!(
            "--photons auto: pilot of {} iterations at {} and {} photons ({:.1} s): \
             {:.3} s + {:.3} s per million photons per iteration, relative variance \
             {:.3e} + {:.3e} / (M / 1e6); chose {} photons per iteration for {} \
             (predicted {:.2}x as efficient as the default {})",
            self.iterations_each,
            self.counts[0],
            self.counts[1],
            self.pilot_seconds,
            self.cost_fixed,
            self.cost_per_photon * 1e6,
            self.variance_eye,
            self.variance_photons / 1e6,
            self.chosen,
            match self.horizon {
                Horizon::Iterations(n) => format!("{n} iterations"),
                Horizon::Seconds(t) => format!("{t} s"),
            },
            self.predicted_gain,
            self.default
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;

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
        let p = fit(counts, s, v, 1_000_000, (Horizon::Iterations(1), 0.7));
        assert!((p.variance_eye - a).abs() < 1e-9, "{p:?}");
        assert!((p.variance_photons - b).abs() < 1e-6, "{p:?}");
        assert!((p.cost_fixed - c0).abs() < 1e-9 && (p.cost_per_photon - c1).abs() < 1e-15);
        assert_eq!(p.chosen, 300_000);
        assert!(p.predicted_gain > 1.0, "{p:?}");
        // Longer runs shrink the radius, so the photons' share grows: more photons.
        for n in [10, 100, 1000] {
            let p = fit(counts, s, v, 1_000_000, (Horizon::Iterations(n), 0.7));
            let best = best_by_brute_force(&p, 0.7, n);
            // Within the coarsest step (5/3) of the best of all counts.
            let ratio = p.chosen as f64 / best;
            assert!(
                (0.6..1.67).contains(&ratio),
                "n = {n}: {} vs {best}",
                p.chosen
            );
        }
        let long = fit(counts, s, v, 1_000_000, (Horizon::Iterations(1000), 0.7));
        assert!(long.chosen > p.chosen, "{long:?}");
        // A time budget: the best of the candidates for the variance at the deadline.
        let t = fit(counts, s, v, 1_000_000, (Horizon::Seconds(100.0), 0.7));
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
        let p = fit([62_500, 250_000], [0.1, 0.4], [0.02, 0.005], 1_000_000, one);
        assert_eq!(p.chosen, 15_000_000);
        let p = fit([62_500, 250_000], [0.1, 0.4], [0.01, 0.01], 1_000_000, one);
        assert_eq!(p.chosen, 30_000);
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
