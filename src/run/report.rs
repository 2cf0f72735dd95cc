//! What a run says about itself: the totals, the JSON report (`--report`:
//! every parameter, one record per iteration, the totals), and the summary
//! `render` prints on stderr when it is done.
//!
//! Uses the configuration, the run state and the schedule (for the radii in
//! the summary).

use super::Outcome;
use super::config::RenderConfig;
use super::state::RunState;
use crate::error::DriveError;
use crate::schedule::{self, Dim};
use serde::Serialize;
use std::path::Path;

#[derive(Serialize)]
pub struct Totals {
    pub averaged: u64,
    pub failed: u64,
    pub dropped: u64,
    pub negative_values: u64,
    /// Wall-clock seconds over all sessions of the run.
    pub wall_seconds: f64,
    /// Sum of the backend's own time over attempted iterations.
    pub backend_seconds: f64,
    /// Of `backend_seconds`, the external renderer's own process time
    /// (POV-Ray), if the backend runs one; the rest is the backend's
    /// overhead around it (header, EXR decode, clean-up).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub renderer_seconds: Option<f64>,
    /// Time the driver spent reading, checking, averaging and saving.
    pub driver_seconds: f64,
    pub driver_seconds_per_iteration: f64,
    pub iterations_per_second: f64,
    /// RMS over pixels of the standard error of the mean.
    pub rms_std_error: f64,
    /// Mean photons shot and stored per iteration, where the renderer
    /// reports them (POV-Ray's statistics).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub photons_shot_per_iteration: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub photons_stored_per_iteration: Option<f64>,
    pub image_size: Option<(usize, usize)>,
}

#[derive(Serialize)]
struct Parameters<'a> {
    scene: String,
    backend: &'a str,
    backend_config: &'a str,
    alpha: f64,
    radius: f64,
    radius3: f64,
    radius_source: &'a str,
    photons: u64,
    /// Eye samples per pixel per iteration, when `--photons auto` chose them.
    #[serde(skip_serializing_if = "Option::is_none")]
    eye_samples: Option<u32>,
    seed: u64,
    kernel: String,
    defines: &'a [(String, String)],
    iterations: Option<u64>,
    time_budget_seconds: Option<f64>,
    at_deadline: crate::run::budget::AtDeadline,
    range: (u64, u64),
    jobs: usize,
    iteration_timeout_seconds: Option<f64>,
    /// `--photons auto`: what the pilot measured and chose.
    #[serde(skip_serializing_if = "Option::is_none")]
    photon_pilot: Option<&'a crate::run::pilot::PhotonPilot>,
}

#[derive(Serialize)]
struct Report<'a> {
    ppm_drive_version: &'static str,
    parameters: Parameters<'a>,
    /// The last iterations ([`crate::run::state::RECORD_TAIL`] at most; all
    /// of them go to `--records`).
    iterations: Vec<&'a crate::run::state::IterationRecord>,
    totals: &'a Totals,
    interrupted: bool,
}

pub fn totals(state: &RunState, rms_std_error: f64, size: Option<(usize, usize)>) -> Totals {
    let t = &state.tally;
    let averaged = t.averaged;
    Totals {
        averaged,
        failed: t.failed,
        dropped: t.dropped,
        negative_values: t.negative_values,
        wall_seconds: state.elapsed,
        backend_seconds: t.backend_seconds,
        renderer_seconds: t.renderer_seconds,
        driver_seconds: state.driver_seconds,
        driver_seconds_per_iteration: state.driver_seconds / averaged.max(1) as f64,
        iterations_per_second: averaged as f64 / state.elapsed.max(1e-9),
        rms_std_error,
        photons_shot_per_iteration: (t.photon_reports > 0)
            .then(|| t.photons_shot as f64 / t.photon_reports as f64),
        photons_stored_per_iteration: (t.photon_reports > 0)
            .then(|| t.photons_stored as f64 / t.photon_reports as f64),
        image_size: size,
    }
}

/// The report as pretty JSON.
pub fn render(
    cfg: &RenderConfig,
    state: &RunState,
    totals: &Totals,
    jobs: usize,
    radius_source: &str,
    interrupted: bool,
) -> Vec<u8> {
    let id = &state.identity;
    let mut iterations: Vec<_> = state.records.iter().collect();
    iterations.sort_by_key(|r| r.index);
    let report = Report {
        ppm_drive_version: env!("CARGO_PKG_VERSION"),
        parameters: Parameters {
            scene: cfg.scene.display().to_string(),
            backend: &id.backend,
            backend_config: &id.backend_config,
            alpha: id.alpha,
            radius: id.radius,
            radius3: id.radius3,
            radius_source,
            photons: id.photons,
            eye_samples: id.eye_samples,
            seed: id.seed,
            kernel: id.kernel.to_string(),
            defines: &id.defines,
            iterations: match cfg.stop {
                crate::run::budget::Stop::Iterations(n) => Some(n),
                _ => None,
            },
            time_budget_seconds: match cfg.stop {
                crate::run::budget::Stop::Time(t) => Some(t.as_secs_f64()),
                _ => None,
            },
            at_deadline: cfg.at_deadline,
            range: state.range,
            jobs,
            iteration_timeout_seconds: cfg.iteration_timeout.map(|t| t.as_secs_f64()),
            photon_pilot: state.photon_pilot.as_ref(),
        },
        iterations,
        totals,
        interrupted,
    };
    let mut out = serde_json::to_vec_pretty(&report).expect("report serialises");
    out.push(b'\n');
    out
}

/// Writes the report of the run to `path`, atomically.
pub fn write(
    path: &Path,
    cfg: &RenderConfig,
    state: &RunState,
    totals: &Totals,
    jobs: usize,
    interrupted: bool,
) -> Result<(), DriveError> {
    let radius_source = if cfg.radius.is_some() {
        "--radius"
    } else {
        "backend default"
    };
    let bytes = render(cfg, state, totals, jobs, radius_source, interrupted);
    crate::fsutil::write_bytes_atomic(path, &bytes)
        .map_err(|e| DriveError::Runtime(format!("cannot write report {}: {e}", path.display())))
}

/// The lines `render` prints when it is done (unless `--quiet`): what was
/// averaged, at which radii and how fast, where the time went, and the
/// files written.
pub fn summary(cfg: &RenderConfig, out: &Outcome) -> String {
    let (t, state) = (&out.totals, &out.state);
    let done = state.done.ranges();
    let (first, last) = (done.first().map(|r| r.0), done.last().map(|r| r.1));
    let radius = |i: Option<u64>| {
        i.map_or(0.0, |i| {
            schedule::radius(state.identity.radius, i, state.identity.alpha, Dim::Surface)
        })
    };
    let mut lines = vec![format!(
        "averaged {} ({} failed, {} dropped) in {:.2} s with {}, {:.3} it/s; radius {:.6} (iteration {}) .. {:.6} (iteration {})",
        crate::merge::plural(t.averaged, "iteration"),
        t.failed,
        t.dropped,
        t.wall_seconds,
        crate::merge::plural(out.jobs as u64, "job"),
        t.iterations_per_second,
        radius(first),
        first.unwrap_or(0),
        radius(last),
        last.unwrap_or(0)
    )];
    if let Some(renderer) = t.renderer_seconds {
        let n = state.tally.attempts().max(1) as f64;
        lines.push(format!(
            "per iteration: {} {:.3} s, backend overhead {:.3} s, driver {:.4} s",
            state.identity.backend,
            renderer / n,
            (t.backend_seconds - renderer) / n,
            t.driver_seconds / n
        ));
    }
    if let (Some(shot), Some(stored)) =
        (t.photons_shot_per_iteration, t.photons_stored_per_iteration)
    {
        lines.push(format!(
            "photons per iteration ({}'s statistics): {shot:.0} shot, {stored:.0} stored (--photons {})",
            state.identity.backend, state.identity.photons
        ));
    }
    if t.negative_values > 0 {
        lines.push(format!(
            "note: kept {} negative pixel values in the average",
            t.negative_values
        ));
    }
    if let Some(v) = cfg.clamp {
        lines.push(format!(
            "note: --clamp {v} scaled down {} pixels over the iterations: the image is biased (darker than the exact one where they were)",
            state.tally.clamped_pixels
        ));
    }
    let o = &cfg.outputs;
    let written: Vec<String> = [
        &o.image,
        &o.preview,
        &o.std_error,
        &o.partial,
        &o.report,
        &o.records,
    ]
    .into_iter()
    .flatten()
    .map(|p| p.display().to_string())
    .collect();
    lines.push(format!("wrote {}", written.join(", ")));
    lines.iter().map(|l| format!("{l}\n")).collect()
}
