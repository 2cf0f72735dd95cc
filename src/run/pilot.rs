//! `--photons auto`: a short pilot picks the photon count per iteration
//! that makes the error fall fastest per second.
//!
//! At a fixed radius an iteration's per-pixel variance is `V(M) = A + B/M`
//! (A: the eye pass's noise, which photons do not reduce; B/M: the density
//! estimate's, paper Eq. 7's variance term at this radius) and its cost is
//! `c(M) = c0 + c1 M`. Averaging for a time T takes `T / c(M)` iterations,
//! so the variance of the average is `V(M) c(M) / T`, least at
//! `M* = sqrt(B c0 / (A c1))`. The pilot renders [`PILOT_ITERATIONS`]
//! iterations at each of two counts at the run's reference radius, with
//! seeds of their own (they are not averaged), measures `V` (the relative
//! variance over the lit pixels, [`Accumulator::relative_noise`]) and `c`
//! (wall seconds, the run's threads) at both, solves for A, B, c0, c1 and
//! rounds M* to a 1-1.5-2-3-5-7 step within [`MIN_FACTOR`]..[`MAX_FACTOR`]
//! of the default.
//!
//! The choice depends on measured time, so two runs may choose differently:
//! it is printed and recorded (report and checkpoint); a resume keeps the
//! checkpoint's count, and `--photons M` repeats a run exactly. With the
//! Sobol sampler the eye noise of the average falls faster than 1/N, so the
//! pilot's A overstates it and M* errs towards fewer photons.

use super::config::RenderConfig;
use super::start::IterationPlan;
use super::state::RunIdentity;
use crate::accum::{Accumulator, LIT_FRACTION};
use crate::backend::{Backend, Control};
use crate::error::DriveError;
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
    /// Predicted `V c` at the default over `V c` at the chosen count: how
    /// many times faster the error should fall.
    pub predicted_gain: f64,
    /// Wall seconds the pilot took.
    pub pilot_seconds: f64,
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
            let t = Instant::now();
            let img = render_one(backend, &spec, interrupt)?;
            seconds[c] += t.elapsed().as_secs_f64() / PILOT_ITERATIONS as f64;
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
    let mut p = fit(counts, seconds, variance, default);
    p.pilot_seconds = start.elapsed().as_secs_f64();
    Ok(p)
}

/// Renders one pilot iteration, cancelling it when `interrupt` is raised.
fn render_one(
    backend: &dyn Backend,
    spec: &crate::backend::IterationSpec,
    interrupt: &AtomicBool,
) -> Result<crate::image::Image, DriveError> {
    let ctl = Control::default();
    std::thread::scope(|s| {
        let job = s.spawn(|| backend.render(spec, &ctl));
        while !job.is_finished() {
            if interrupt.load(Ordering::SeqCst) {
                ctl.cancel();
            }
            std::thread::sleep(Duration::from_millis(10));
        }
        let result = job.join().expect("a pilot iteration panicked");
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

/// The model through the two measurements and its best count.
fn fit(counts: [u64; 2], seconds: [f64; 2], variance: [f64; 2], default: u64) -> PhotonPilot {
    let [m1, m2] = counts.map(|m| m as f64);
    let cost_per_photon = ((seconds[1] - seconds[0]) / (m2 - m1)).max(1e-15);
    // The fixed cost is at least a tenth of the smaller pilot's time.
    let cost_fixed = (seconds[0] - cost_per_photon * m1).max(0.1 * seconds[0]);
    let variance_photons = ((variance[0] - variance[1]) / (1.0 / m1 - 1.0 / m2)).max(0.0);
    let variance_eye = (variance[0] - variance_photons / m1).max(1e-6 * variance[0]);
    let (lo, hi) = (default as f64 * MIN_FACTOR, default as f64 * MAX_FACTOR);
    let best = (variance_photons * cost_fixed / (variance_eye * cost_per_photon)).sqrt();
    let chosen = round_count(best.clamp(lo.max(1000.0), hi.max(1000.0)));
    let work = |m: f64| (variance_eye + variance_photons / m) * (cost_fixed + cost_per_photon * m);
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
        predicted_gain: work(default as f64) / work(chosen as f64),
        pilot_seconds: 0.0,
    }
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
             {:.3e} + {:.3e} / (M / 1e6); chose {} photons per iteration \
             (predicted {:.2}x the error decrease per second of the default {})",
            self.iterations_each,
            self.counts[0],
            self.counts[1],
            self.pilot_seconds,
            self.cost_fixed,
            self.cost_per_photon * 1e6,
            self.variance_eye,
            self.variance_photons / 1e6,
            self.chosen,
            self.predicted_gain,
            self.default
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_fit_recovers_a_known_model_and_its_optimum() {
        // V = 0.01 + 2000 / M, c = 0.5 + 1e-6 M: M* = sqrt(2000 * 0.5 / (0.01 * 1e-6)) = 316228.
        let (a, b, c0, c1) = (0.01, 2000.0, 0.5, 1e-6);
        let counts = [62_500, 250_000];
        let v = counts.map(|m| a + b / m as f64);
        let s = counts.map(|m| c0 + c1 * m as f64);
        let p = fit(counts, s, v, 1_000_000);
        assert!((p.variance_eye - a).abs() < 1e-9, "{p:?}");
        assert!((p.variance_photons - b).abs() < 1e-6, "{p:?}");
        assert!((p.cost_fixed - c0).abs() < 1e-9 && (p.cost_per_photon - c1).abs() < 1e-15);
        assert_eq!(p.chosen, 300_000);
        assert!(p.predicted_gain > 1.0, "{p:?}");
    }

    #[test]
    fn the_choice_stays_within_its_bounds() {
        // No eye noise: as many photons as allowed; no photon noise: as few.
        let p = fit([62_500, 250_000], [0.1, 0.4], [0.02, 0.005], 1_000_000);
        assert_eq!(p.chosen, 15_000_000);
        let p = fit([62_500, 250_000], [0.1, 0.4], [0.01, 0.01], 1_000_000);
        assert_eq!(p.chosen, 30_000);
    }

    #[test]
    fn counts_round_to_a_coarse_step() {
        for (m, want) in [
            (316_228.0, 300_000),
            (1_240_000.0, 1_000_000),
            (6_400.0, 7_000),
        ] {
            assert_eq!(round_count(m), want, "{m}");
        }
    }
}
