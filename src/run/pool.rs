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
use std::sync::mpsc::{self, Receiver, Sender};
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
    pub fn spawn<'s>(
        &'s self,
        scope: &'s Scope<'s, '_>,
        jobs: usize,
        backend: &'s dyn Backend,
        plan: &'s IterationPlan,
    ) -> Receiver<Finished> {
        let (tx, rx) = mpsc::channel::<Finished>();
        for _ in 0..jobs {
            let tx = tx.clone();
            scope.spawn(move || self.work(backend, plan, tx));
        }
        rx
    }

    /// One worker: renders iterations until the dispatcher has none left or
    /// the event loop is gone.
    fn work(&self, backend: &dyn Backend, plan: &IterationPlan, tx: Sender<Finished>) {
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
            let result = backend.render(&spec, &control);
            let seconds = t0.elapsed().as_secs_f64();
            let finished = Finished {
                index,
                result,
                seconds,
                renderer_seconds: control.renderer_seconds(),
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
