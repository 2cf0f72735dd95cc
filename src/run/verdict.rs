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

/// `--clamp V`: a copy of `img` in which every pixel whose largest channel
/// exceeds `v` is scaled down to `v` (its colour kept), and how many were.
/// It removes fireflies at the price of a bias: the average then converges
/// to a darker image than the exact one.
pub fn clamp_image(img: &Image, v: f32) -> (Image, u64) {
    let mut out = img.clone();
    let mut n = 0;
    for px in out.data.chunks_exact_mut(3) {
        let m = px[0].max(px[1]).max(px[2]);
        if m > v {
            let s = v / m;
            px.iter_mut().for_each(|c| *c *= s);
            n += 1;
        }
    }
    (out, n)
}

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
            clamped_pixels: 0,
            photons_shot: finished.photons.map(|p| p.shot),
            photons_stored: finished.photons.map(|p| p.stored),
        };
        let mut stop = false;
        let averaged = match finished.result {
            Ok(img) => self.average(&img).map(|neg| {
                record.negative_values = neg;
                record.clamped_pixels = std::mem::take(&mut self.clamped_now);
            }),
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
                self.keep(record);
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
        self.keep(record);
        Verdict { status, stop }
    }

    /// Counts the record in the run state and streams it to `--records`.
    fn keep(&mut self, record: IterationRecord) {
        if let Some(out) = &mut self.records_out {
            out.write(&record);
        }
        self.state.record(record);
    }

    /// Checks `img` and adds it to the average; returns its negative values.
    fn average(&mut self, img: &Image) -> Result<u64, String> {
        let expected = self
            .acc
            .as_ref()
            .map(|a| (a.width, a.height))
            .or(self.cfg.size);
        let negative_values = check_image(img, expected)?;
        let clamped;
        let img = match self.cfg.clamp {
            Some(v) => {
                let (c, n) = clamp_image(img, v as f32);
                self.clamped_now = n;
                clamped = c;
                &clamped
            }
            None => img,
        };
        self.acc
            .get_or_insert_with(|| {
                self.plan.learn_size(img.width, img.height);
                Accumulator::new(img.width, img.height)
            })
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
        if let Some(r) = &mut self.records_out {
            r.flush();
        }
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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::backend::BackendChoice;
    use crate::run::budget::ManualClock;
    use crate::run::config::{CheckpointConfig, RenderConfig};
    use crate::run::outputs::load_accumulator;
    use crate::run::start::{IterationPlan, fresh_state, test_identity};
    use std::path::Path;
    use std::time::Duration;

    const W: usize = 4;
    const H: usize = 2;

    /// What a [`Run`] borrows: a quiet configuration (at most 3 failures in
    /// a row, a 2 s timeout, no checkpoint unless `tweak` adds one), its
    /// plan, a clock, and a directory for files.
    struct Fixture {
        dir: tempfile::TempDir,
        cfg: RenderConfig,
        plan: IterationPlan,
        clock: ManualClock,
    }

    impl Fixture {
        fn new(tweak: impl FnOnce(&mut RenderConfig, &Path)) -> Self {
            let dir = tempfile::tempdir().unwrap();
            let mut cfg = RenderConfig::new(
                dir.path().join("scene.txt"),
                BackendChoice::Command {
                    template: "unused {output}".into(),
                },
            );
            cfg.radius = Some(0.5);
            cfg.max_consecutive_failures = 3;
            cfg.iteration_timeout = Some(Duration::from_secs(2));
            cfg.quiet = true;
            tweak(&mut cfg, dir.path());
            let plan = IterationPlan::new(test_identity(&cfg), &cfg, 1).unwrap();
            Fixture {
                dir,
                cfg,
                plan,
                clock: ManualClock::default(),
            }
        }

        fn plain() -> Self {
            Fixture::new(|_, _| {})
        }

        /// Checkpoints in the fixture's directory after `every_iterations`
        /// averaged iterations or `every` seconds.
        fn checkpointing(every_iterations: u64, every: u64) -> Self {
            Fixture::new(|cfg, dir| {
                cfg.checkpoint = Some(CheckpointConfig {
                    dir: dir.to_path_buf(),
                    every_iterations,
                    every: Duration::from_secs(every),
                })
            })
        }

        fn run(&self) -> Run<'_> {
            let state = fresh_state(&self.cfg, &self.plan.identity);
            Run::new(&self.cfg, &self.plan, None, state, 1, &self.clock)
        }
    }

    fn image(value: f32) -> Result<Image, BackendError> {
        Ok(Image {
            width: W,
            height: H,
            data: vec![value; W * H * 3],
        })
    }

    fn finished(index: u64, result: Result<Image, BackendError>) -> Finished {
        Finished {
            index,
            result,
            seconds: 0.5,
            renderer_seconds: None,
            photons: None,
        }
    }

    fn failed(reason: &str) -> Result<Image, BackendError> {
        Err(BackendError::Failed(reason.into()))
    }

    const AVERAGED: Verdict = Verdict {
        status: Status::Averaged,
        stop: false,
    };

    #[test]
    fn an_averaged_image_is_added_and_recorded_with_its_seed_and_radius() {
        let f = Fixture::plain();
        let mut run = f.run();
        let mut img = image(1.0).unwrap();
        img.data[0] = -2.0;
        assert_eq!(run.absorb(finished(3, Ok(img)), None), AVERAGED);
        let acc = run.acc.as_ref().unwrap();
        assert_eq!((acc.count, acc.width, acc.height), (1, W, H));
        assert!(run.state.done.contains(3) && run.state.failed.is_empty());
        let r = &run.state.records[0];
        let spec = f.plan.spec(3);
        assert_eq!((r.index, r.seed, r.radius), (3, spec.seed, spec.radius));
        assert_eq!(
            (r.status, r.negative_values, r.seconds),
            (Status::Averaged, 1, 0.5)
        );
        assert_eq!(
            (run.averaged_this_session, run.last_radius),
            (1, spec.radius)
        );
        assert_eq!(run.unsaved.averaged, 1);
    }

    #[test]
    fn failures_in_a_row_are_counted_and_stop_the_run_at_max_failures() {
        let f = Fixture::plain();
        let mut run = f.run();
        let fail = Verdict {
            status: Status::Failed,
            stop: false,
        };
        assert_eq!(run.absorb(finished(1, failed("boom")), None), fail);
        assert_eq!(run.consecutive_failures, 1);
        assert_eq!(run.absorb(finished(2, image(1.0)), None), AVERAGED);
        assert_eq!(
            run.consecutive_failures, 0,
            "an averaged image resets the count"
        );
        assert_eq!(run.absorb(finished(3, failed("boom")), None), fail);
        assert_eq!(run.absorb(finished(4, failed("boom")), None), fail);
        assert!(run.fatal.is_none());
        let last = run.absorb(finished(5, failed("bang")), None);
        assert_eq!(last, Verdict { stop: true, ..fail });
        assert_eq!(run.consecutive_failures, 3);
        let fatal = run.fatal.as_ref().unwrap();
        assert_eq!(fatal.exit_code(), 1);
        assert_eq!(
            fatal.to_string(),
            "stopping: 3 iterations failed in a row; the last said: bang"
        );
        assert_eq!(run.state.failed.ranges(), &[(1, 1), (3, 5)]);
        assert_eq!(run.state.records[4].reason.as_deref(), Some("bang"));
        assert_eq!(run.unsaved.averaged, 1, "failures are not unsaved work");
    }

    #[test]
    fn nan_infinite_and_wrong_size_images_are_not_averaged() {
        let f = Fixture::plain();
        let mut run = f.run();
        let mut nan = image(1.0).unwrap();
        nan.data[7] = f32::NAN;
        assert_eq!(
            run.absorb(finished(1, Ok(nan)), None).status,
            Status::Failed
        );
        assert!(
            run.acc.is_none(),
            "a NaN image does not even start the average"
        );
        let reason = run.state.records[0].reason.clone().unwrap();
        assert!(reason.contains("1 NaN and 0 infinite") && reason.contains("(2, 0) channel G"));
        assert_eq!(run.absorb(finished(2, image(1.0)), None), AVERAGED);
        assert_eq!(
            run.absorb(finished(3, image(f32::INFINITY)), None).status,
            Status::Failed
        );
        let small = Image {
            width: 2,
            height: 2,
            data: vec![1.0; 12],
        };
        assert_eq!(
            run.absorb(finished(4, Ok(small)), None).status,
            Status::Failed
        );
        assert_eq!(
            run.state.records[3].reason.as_deref(),
            Some("image is 2x2, expected 4x2")
        );
        assert_eq!(run.acc.as_ref().unwrap().count, 1);
        assert_eq!(run.acc.as_ref().unwrap().sums()[0], 1.0);
        assert_eq!(run.state.failed.ranges(), &[(1, 1), (3, 4)]);
    }

    #[test]
    fn a_cancelled_iteration_is_dropped_with_its_reason() {
        let f = Fixture::plain();
        let mut run = f.run();
        run.consecutive_failures = 2;
        let dropped = Verdict {
            status: Status::Dropped,
            stop: false,
        };
        let cancelled = || Err(BackendError::Cancelled);
        assert_eq!(
            run.absorb(finished(1, cancelled()), Some(CancelWhy::Stop)),
            dropped
        );
        run.interrupted = true;
        assert_eq!(
            run.absorb(finished(2, cancelled()), Some(CancelWhy::Stop)),
            dropped
        );
        let reasons: Vec<_> = run
            .state
            .records
            .iter()
            .map(|r| r.reason.as_deref())
            .collect();
        assert_eq!(reasons, [Some("time budget ended"), Some("interrupted")]);
        assert!(run.state.done.is_empty() && run.state.failed.is_empty());
        assert_eq!(run.consecutive_failures, 2, "a drop is not a failure");
        assert!(run.fatal.is_none());
    }

    #[test]
    fn a_timed_out_iteration_fails_and_an_unavailable_backend_stops_the_run() {
        let f = Fixture::plain();
        let mut run = f.run();
        let timed_out = run.absorb(
            finished(1, Err(BackendError::Cancelled)),
            Some(CancelWhy::Timeout),
        );
        assert_eq!((timed_out.status, timed_out.stop), (Status::Failed, false));
        assert_eq!(
            run.state.records[0].reason.as_deref(),
            Some("timed out after 2.0 s (--iteration-timeout)")
        );
        let gone = Err(BackendError::Unavailable("renderer vanished".into()));
        let verdict = run.absorb(finished(2, gone), None);
        assert_eq!(
            verdict,
            Verdict {
                status: Status::Failed,
                stop: true
            }
        );
        let fatal = run.fatal.as_ref().unwrap();
        assert_eq!(
            (fatal.exit_code(), fatal.to_string()),
            (2, "renderer vanished".into())
        );
    }

    #[test]
    fn the_checkpoint_fires_after_k_averaged_iterations_not_after_failures() {
        let f = Fixture::checkpointing(2, 3600);
        let mut run = f.run();
        let file = f.cfg.checkpoint.as_ref().unwrap().file();
        run.absorb(finished(1, image(1.0)), None);
        assert_eq!(run.maybe_checkpoint(), Checkpointed::NotDue);
        for i in 2..=4 {
            run.absorb(finished(i, failed("boom")), None);
            assert_eq!(run.maybe_checkpoint(), Checkpointed::NotDue);
        }
        assert!(!file.exists());
        run.absorb(finished(5, image(3.0)), None);
        f.clock.advance(Duration::from_secs(7));
        assert_eq!(run.maybe_checkpoint(), Checkpointed::Saved);
        assert_eq!(run.unsaved.averaged, 0);
        let (acc, state) = load_accumulator(&file).unwrap();
        assert_eq!((acc.count, acc.sums()[0]), (2, 4.0));
        assert_eq!(state.done.ranges(), &[(1, 1), (5, 5)]);
        assert_eq!(state.failed.ranges(), &[(2, 4)]);
        assert_eq!(state.elapsed, 7.0, "the checkpoint holds the time so far");
        assert_eq!(run.maybe_checkpoint(), Checkpointed::NotDue);
    }

    #[test]
    fn the_checkpoint_fires_after_the_interval_if_something_new_was_averaged() {
        let f = Fixture::checkpointing(100, 60);
        let mut run = f.run();
        let long_ago = |run: &mut Run| {
            run.unsaved.since = Instant::now().checked_sub(Duration::from_secs(61)).unwrap()
        };
        run.absorb(finished(1, image(1.0)), None);
        assert_eq!(run.maybe_checkpoint(), Checkpointed::NotDue);
        long_ago(&mut run);
        assert_eq!(run.maybe_checkpoint(), Checkpointed::Saved);
        long_ago(&mut run);
        run.absorb(finished(2, failed("boom")), None);
        assert_eq!(
            run.maybe_checkpoint(),
            Checkpointed::NotDue,
            "nothing new to save"
        );
    }

    #[test]
    fn no_checkpoint_without_one_configured_and_a_failed_save_stops_the_run() {
        let f = Fixture::plain();
        let mut run = f.run();
        for i in 1..=3 {
            run.absorb(finished(i, image(1.0)), None);
        }
        assert_eq!(run.maybe_checkpoint(), Checkpointed::NotDue);
        assert_eq!(std::fs::read_dir(f.dir.path()).unwrap().count(), 0);
        // A checkpoint directory that was never created: the save fails.
        let f = Fixture::new(|cfg, dir| {
            cfg.checkpoint = Some(CheckpointConfig {
                dir: dir.join("missing"),
                every_iterations: 1,
                every: Duration::from_secs(3600),
            })
        });
        let mut run = f.run();
        run.absorb(finished(1, image(1.0)), None);
        assert_eq!(run.maybe_checkpoint(), Checkpointed::Failed);
        let fatal = run.fatal.as_ref().unwrap();
        assert!(fatal.to_string().starts_with("cannot write "), "{fatal}");
    }
}
