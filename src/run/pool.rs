//! The worker threads of a run. `--jobs` workers take iteration indices from
//! a dispatcher (the smallest in range neither attempted before nor in
//! flight, while the time budget allows), render them with the backend and
//! send each result to the event loop. The pool keeps the cancel handle of
//! every running iteration, so that the loop can cancel it on
//! `--iteration-timeout`, at the deadline (`--at-deadline drop`), on an
//! interrupt, or when the run stops.
//!
//! Uses the backend interface, the clock and the interrupt flag; knows
//! nothing of images, the average or the run state beyond what was attempted.

use super::budget::{AtDeadline, Clock, Stop};
use super::config::RenderConfig;
use super::start::IterationPlan;
use super::state::{RangeSet, RunState};
use crate::backend::{Backend, BackendError, Control};
use crate::image::Image;
use std::collections::HashMap;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::mpsc::{self, Receiver, SyncSender};
use std::sync::{Arc, Mutex};
use std::thread::Scope;
use std::time::{Duration, Instant};

/// Hands out iteration indices: the smallest ones in range that were neither
/// attempted before nor are in flight, while the budget allows.
struct Dispatcher {
    attempted: RangeSet,
    cursor: u64,
    hi: u64,
    stopped: bool,
    deadline: Option<Duration>,
}

impl Dispatcher {
    fn next(&mut self, clock: &dyn Clock) -> Option<u64> {
        if self.stopped || self.deadline.is_some_and(|d| clock.elapsed() >= d) {
            return None;
        }
        let i = self.attempted.next_absent(self.cursor);
        if i > self.hi {
            return None;
        }
        self.cursor = i + 1;
        Some(i)
    }
}

/// Why the driver cancelled a running iteration.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(super) enum CancelWhy {
    Timeout,
    Stop,
}

/// An iteration a worker is rendering.
struct Running {
    control: Arc<Control>,
    started: Instant,
    why: Option<CancelWhy>,
}

/// An iteration the backend is done with: rendered, failed or cancelled.
pub(super) struct Finished {
    pub index: u64,
    pub result: Result<Image, BackendError>,
    /// Seconds the backend took.
    pub seconds: f64,
    /// Of those, the seconds of the external renderer's process, if any.
    pub renderer_seconds: Option<f64>,
    /// The photons the renderer reported, if it did.
    pub photons: Option<crate::backend::PhotonCounts>,
}

/// The workers' shared state: the dispatcher and the running iterations.
pub(super) struct Pool<'a> {
    dispatcher: Mutex<Dispatcher>,
    running: Mutex<HashMap<u64, Running>>,
    clock: &'a dyn Clock,
    interrupt: &'a AtomicBool,
    /// Of this session, on the clock: when the time budget ends.
    deadline: Option<Duration>,
    drop_at_deadline: bool,
    iteration_timeout: Option<Duration>,
}

impl<'a> Pool<'a> {
    /// A pool for the iterations of `cfg` that `state` has not attempted.
    pub fn new(
        cfg: &RenderConfig,
        state: &RunState,
        clock: &'a dyn Clock,
        interrupt: &'a AtomicBool,
    ) -> Self {
        let (lo, hi) = cfg.index_range();
        let mut attempted = state.done.clone();
        attempted.union(&state.failed);
        let deadline = match cfg.stop {
            Stop::Time(t) => Some(t.saturating_sub(Duration::from_secs_f64(state.elapsed))),
            Stop::Iterations(_) => None,
        };
        Pool {
            dispatcher: Mutex::new(Dispatcher {
                attempted,
                cursor: lo,
                hi,
                stopped: false,
                deadline,
            }),
            running: Mutex::new(HashMap::new()),
            clock,
            interrupt,
            deadline,
            drop_at_deadline: cfg.at_deadline == AtDeadline::Drop,
            iteration_timeout: cfg.iteration_timeout,
        }
    }

    /// Starts `jobs` workers in `scope`; returns the channel on which their
    /// finished iterations arrive. It disconnects when all workers are done.
    /// It holds at most two results per worker: a worker whose result the
    /// event loop has not taken yet waits, so finished images never pile up
    /// in memory however fast the iterations are.
    pub fn spawn<'s>(
        &'s self,
        scope: &'s Scope<'s, '_>,
        jobs: usize,
        backend: &'s dyn Backend,
        plan: &'s IterationPlan,
    ) -> Receiver<Finished> {
        let (tx, rx) = mpsc::sync_channel::<Finished>(2 * jobs);
        for _ in 0..jobs {
            let tx = tx.clone();
            scope.spawn(move || self.work(backend, plan, tx));
        }
        rx
    }

    /// One worker: renders iterations until the dispatcher has none left or
    /// the event loop is gone.
    fn work(&self, backend: &dyn Backend, plan: &IterationPlan, tx: SyncSender<Finished>) {
        loop {
            let Some(index) = self.dispatcher.lock().unwrap().next(self.clock) else {
                break;
            };
            let control = Arc::new(Control::default());
            self.running.lock().unwrap().insert(
                index,
                Running {
                    control: control.clone(),
                    started: Instant::now(),
                    why: None,
                },
            );
            let spec = plan.spec(index);
            let t0 = Instant::now();
            let result = crate::backend::render_caught(backend, &spec, &control);
            let seconds = t0.elapsed().as_secs_f64();
            let finished = Finished {
                index,
                result,
                seconds,
                renderer_seconds: control.renderer_seconds(),
                photons: control.photons(),
            };
            if tx.send(finished).is_err() {
                break;
            }
        }
    }

    /// Starts no more iterations and cancels the running ones.
    pub fn stop_all(&self, why: CancelWhy) {
        self.dispatcher.lock().unwrap().stopped = true;
        for r in self.running.lock().unwrap().values_mut() {
            r.why.get_or_insert(why);
            r.control.cancel();
        }
    }

    /// Enforces the limits on running iterations: stops everything on the
    /// first interrupt (raising `interrupted`) and, with `--at-deadline
    /// drop`, at the deadline; cancels iterations over `--iteration-timeout`.
    pub fn watch(&self, interrupted: &mut bool) {
        if self.interrupt.load(Ordering::SeqCst) && !*interrupted {
            *interrupted = true;
            self.stop_all(CancelWhy::Stop);
        }
        if let Some(d) = self.deadline
            && self.drop_at_deadline
            && self.clock.elapsed() >= d
        {
            self.stop_all(CancelWhy::Stop);
        }
        if let Some(limit) = self.iteration_timeout {
            for r in self.running.lock().unwrap().values_mut() {
                if r.why.is_none() && r.started.elapsed() > limit {
                    r.why = Some(CancelWhy::Timeout);
                    r.control.cancel();
                }
            }
        }
    }

    /// Forgets the finished iteration `index`; says why the driver
    /// cancelled it, if it did.
    pub fn take(&self, index: u64) -> Option<CancelWhy> {
        self.running
            .lock()
            .unwrap()
            .remove(&index)
            .and_then(|r| r.why)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::backend::BackendChoice;
    use crate::run::budget::ManualClock;
    use crate::run::start::{fresh_state, test_identity};

    fn config(stop: Stop) -> RenderConfig {
        let mut cfg = RenderConfig::new(
            "scene.txt".into(),
            BackendChoice::Command {
                template: "unused {output}".into(),
            },
        );
        cfg.stop = stop;
        cfg
    }

    fn state_with(cfg: &RenderConfig, done: &[u64], failed: &[u64], elapsed: f64) -> RunState {
        let mut state = fresh_state(cfg, &test_identity(cfg));
        done.iter().for_each(|&i| state.done.insert(i));
        failed.iter().for_each(|&i| state.failed.insert(i));
        state.elapsed = elapsed;
        state
    }

    fn start(pool: &Pool, index: u64, started: Instant) -> Arc<Control> {
        let control = Arc::new(Control::default());
        let running = Running {
            control: control.clone(),
            started,
            why: None,
        };
        pool.running.lock().unwrap().insert(index, running);
        control
    }

    #[test]
    fn the_dispatcher_skips_attempted_iterations_and_stops_when_told() {
        let cfg = config(Stop::Iterations(6));
        let state = state_with(&cfg, &[1, 3], &[4], 0.0);
        let (clock, interrupt) = (ManualClock::default(), AtomicBool::new(false));
        let pool = Pool::new(&cfg, &state, &clock, &interrupt);
        let next = || pool.dispatcher.lock().unwrap().next(&clock);
        assert_eq!((next(), next(), next()), (Some(2), Some(5), Some(6)));
        assert_eq!(next(), None);
        let pool = Pool::new(&cfg, &state, &clock, &interrupt);
        pool.stop_all(CancelWhy::Stop);
        assert_eq!(pool.dispatcher.lock().unwrap().next(&clock), None);
    }

    #[test]
    fn the_deadline_counts_the_time_of_earlier_sessions() {
        let mut cfg = config(Stop::Time(Duration::from_secs(10)));
        cfg.at_deadline = AtDeadline::Drop;
        let state = state_with(&cfg, &[], &[], 4.0);
        let (clock, interrupt) = (ManualClock::default(), AtomicBool::new(false));
        let pool = Pool::new(&cfg, &state, &clock, &interrupt);
        let control = start(&pool, 1, Instant::now());
        clock.advance(Duration::from_secs(5));
        pool.watch(&mut false);
        assert!(!control.is_cancelled());
        assert_eq!(pool.dispatcher.lock().unwrap().next(&clock), Some(1));
        clock.advance(Duration::from_secs(1));
        pool.watch(&mut false);
        assert!(control.is_cancelled(), "dropped at the deadline");
        assert_eq!(pool.dispatcher.lock().unwrap().next(&clock), None);
        assert_eq!(pool.take(1), Some(CancelWhy::Stop));
    }

    #[test]
    fn timeouts_and_interrupts_cancel_running_iterations_and_say_why() {
        let mut cfg = config(Stop::Iterations(5));
        cfg.iteration_timeout = Some(Duration::from_secs(30));
        let state = state_with(&cfg, &[], &[], 0.0);
        let (clock, interrupt) = (ManualClock::default(), AtomicBool::new(false));
        let pool = Pool::new(&cfg, &state, &clock, &interrupt);
        let long_ago = Instant::now().checked_sub(Duration::from_secs(31)).unwrap();
        let (slow, fresh) = (start(&pool, 1, long_ago), start(&pool, 2, Instant::now()));
        let mut interrupted = false;
        pool.watch(&mut interrupted);
        assert!(slow.is_cancelled() && !fresh.is_cancelled() && !interrupted);
        interrupt.store(true, Ordering::SeqCst);
        pool.watch(&mut interrupted);
        assert!(fresh.is_cancelled() && interrupted);
        assert_eq!(
            pool.take(1),
            Some(CancelWhy::Timeout),
            "the first reason stays"
        );
        assert_eq!(pool.take(2), Some(CancelWhy::Stop));
        assert_eq!(pool.take(2), None);
    }
}
