//! What becomes of each finished iteration, and when the run checkpoints.
//!
//! [`Run::absorb`] makes the verdict: an image is checked ([`check_image`]:
//! size, no NaN or infinity) before it may touch the average; the iteration
//! is recorded as averaged, failed (with the reason) or dropped (cancelled at
//! the deadline or by an interrupt); failures in a row are counted, and the
//! run stops at `--max-failures` or when the backend is unavailable.
//! [`Run::maybe_checkpoint`] applies the checkpoint rule: save after K newly
//! averaged iterations or T seconds since the last save, whichever first,
//! and only when something new was averaged.
//!
//! Both work on the [`Run`] alone (no threads, no backend), so that they are
//! tested here directly.

use super::Run;
use super::outputs::save_accumulator;
use super::pool::{CancelWhy, Finished};
use super::state::{IterationRecord, Status};
use crate::accum::Accumulator;
use crate::backend::BackendError;
use crate::error::{DriveError, input};
use crate::image::Image;
use std::time::Instant;

/// Checks an iteration's image before it may touch the average: size, and
/// no NaN or infinity. Returns the number of negative values.
pub fn check_image(img: &Image, expected: Option<(usize, usize)>) -> Result<u64, String> {
    if let Some((w, h)) = expected
        && (img.width, img.height) != (w, h)
    {
        return Err(format!(
            "image is {}x{}, expected {w}x{h}",
            img.width, img.height
        ));
    }
    if img.width == 0 || img.height == 0 {
        return Err("image is empty (0 pixels)".into());
    }
    // Branch-free counts first (vectorised); locate the first bad value only if there is one.
    let (mut bad, mut neg) = (0u64, 0u64);
    for chunk in img.data.chunks(1 << 16) {
        let (mut b, mut n) = (0u32, 0u32);
        for &v in chunk {
            let bits = v.to_bits();
            b += u32::from(bits & 0x7f80_0000 == 0x7f80_0000);
            n += u32::from(v < 0.0);
        }
        bad += u64::from(b);
        neg += u64::from(n);
    }
    if bad == 0 {
        return Ok(neg);
    }
    let nan = img.data.iter().filter(|v| v.is_nan()).count();
    let inf = img.data.iter().filter(|v| v.is_infinite()).count();
    let k = img
        .data
        .iter()
        .position(|v| !v.is_finite())
        .expect("a bad value exists");
    let p = k / 3;
    Err(format!(
        "image has {nan} NaN and {inf} infinite values (first at pixel ({}, {}) channel {}); not averaged",
        p % img.width,
        p / img.width,
        ["R", "G", "B"][k % 3]
    ))
}

/// What [`Run::absorb`] decided about an iteration.
#[derive(Debug, PartialEq)]
pub(super) struct Verdict {
    /// How the iteration is recorded.
    pub status: Status,
    /// The run must stop: start no more iterations, cancel the running ones.
    pub stop: bool,
}

/// Averaged iterations not yet in a checkpoint, and since when.
pub(super) struct Unsaved {
    pub averaged: u64,
    /// When the last checkpoint was written (or the session started).
    pub since: Instant,
}

impl Unsaved {
    /// Nothing unsaved, as of now.
    pub fn none() -> Self {
        Unsaved {
            averaged: 0,
            since: Instant::now(),
        }
    }
}

/// What [`Run::maybe_checkpoint`] did.
#[derive(Debug, PartialEq)]
pub(super) enum Checkpointed {
    /// No checkpoint is configured, or none is due.
    NotDue,
    Saved,
    /// The save failed; the run must stop (the error is the run's).
    Failed,
}

impl Run<'_> {
    /// Records `finished` as averaged, failed or dropped; `why` is why the
    /// driver cancelled it, if it did.
    pub(super) fn absorb(&mut self, finished: Finished, why: Option<CancelWhy>) -> Verdict {
        let spec = self.plan.spec(finished.index);
        let mut record = IterationRecord {
            index: finished.index,
            seed: spec.seed,
            radius: spec.radius,
            radius3: spec.radius3,
            seconds: finished.seconds,
            renderer_seconds: finished.renderer_seconds,
            status: Status::Failed,
            reason: None,
            negative_values: 0,
        };
        let mut stop = false;
        let averaged = match finished.result {
            Ok(img) => self.average(&img).map(|neg| record.negative_values = neg),
            Err(BackendError::Cancelled) if why == Some(CancelWhy::Timeout) => Err(format!(
                "timed out after {:.1} s (--iteration-timeout)",
                self.cfg.iteration_timeout.unwrap_or_default().as_secs_f64()
            )),
            Err(BackendError::Cancelled) => {
                record.status = Status::Dropped;
                record.reason = Some(if self.interrupted {
                    "interrupted".into()
                } else {
                    "time budget ended".into()
                });
                self.state.records.push(record);
                return Verdict {
                    status: Status::Dropped,
                    stop,
                };
            }
            Err(BackendError::Unavailable(reason)) => {
                self.fatal.get_or_insert(input(reason.clone()));
                stop = true;
                Err(reason)
            }
            Err(BackendError::Failed(reason)) => Err(reason),
        };
        match averaged {
            Ok(()) => {
                record.status = Status::Averaged;
                self.count_averaged(finished.index, spec.radius);
            }
            Err(reason) => {
                stop |= self.count_failed(finished.index, &reason);
                record.reason = Some(reason);
            }
        }
        let status = record.status;
        self.state.records.push(record);
        Verdict { status, stop }
    }

    /// Checks `img` and adds it to the average; returns its negative values.
    fn average(&mut self, img: &Image) -> Result<u64, String> {
        let expected = self
            .acc
            .as_ref()
            .map(|a| (a.width, a.height))
            .or(self.cfg.size);
        let negative_values = check_image(img, expected)?;
        self.acc
            .get_or_insert_with(|| Accumulator::new(img.width, img.height))
            .add(img);
        Ok(negative_values)
    }

    fn count_averaged(&mut self, index: u64, radius: f64) {
        self.state.done.insert(index);
        self.consecutive_failures = 0;
        self.averaged_this_session += 1;
        self.last_radius = radius;
        self.unsaved.averaged += 1;
    }

    /// Counts a failure; says whether it is one too many in a row.
    fn count_failed(&mut self, index: u64, reason: &str) -> bool {
        self.progress
            .println(&format!("warning: iteration {index} failed: {reason}"));
        self.state.failed.insert(index);
        self.consecutive_failures += 1;
        if self.consecutive_failures >= self.cfg.max_consecutive_failures && self.fatal.is_none() {
            self.fatal = Some(DriveError::Runtime(format!(
                "stopping: {} iterations failed in a row; the last said: {reason}",
                self.consecutive_failures
            )));
            return true;
        }
        false
    }

    /// Saves a checkpoint when one is configured and due: after
    /// `--checkpoint-every` newly averaged iterations, or when
    /// `--checkpoint-interval` has passed since the last save and something
    /// new was averaged.
    pub(super) fn maybe_checkpoint(&mut self) -> Checkpointed {
        let (Some(c), Some(acc)) = (&self.cfg.checkpoint, &self.acc) else {
            return Checkpointed::NotDue;
        };
        let due =
            self.unsaved.averaged >= c.every_iterations || self.unsaved.since.elapsed() >= c.every;
        if !due || self.unsaved.averaged == 0 {
            return Checkpointed::NotDue;
        }
        self.state.elapsed = self.elapsed_now();
        let saved = save_accumulator(&c.file(), acc, &self.state);
        self.unsaved = Unsaved::none();
        match saved {
            Ok(()) => Checkpointed::Saved,
            Err(e) => {
                self.fatal.get_or_insert(e);
                Checkpointed::Failed
            }
        }
    }
}
