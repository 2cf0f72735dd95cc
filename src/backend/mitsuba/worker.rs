//! One long-lived Mitsuba worker process (`adapters/mitsuba/ppm_worker.py`)
//! and its line-based JSON protocol: a request per line on the worker's
//! stdin, a reply per line on its stdout; its stderr goes to a log that is
//! quoted when it fails. The worker leads its own process group, so a cancel
//! ([`Control::cancel`]) kills it and whatever it started.

use crate::backend::command::{describe_exit, log_tail};
use crate::backend::{Control, kill_group};
use serde_json::Value;
use std::fs::File;
use std::io::{BufRead, BufReader, Write};
use std::os::unix::process::CommandExt;
use std::path::{Path, PathBuf};
use std::process::{Child, ChildStdin, ChildStdout, Command, Stdio};

/// How to start a worker.
#[derive(Clone, Debug)]
pub struct Launch {
    /// The virtual environment's Python.
    pub python: PathBuf,
    /// `ppm_worker.py` (next to `ppm_direct.py`).
    pub script: PathBuf,
    /// Extra environment (`DRJIT_LIBLLVM_PATH`).
    pub env: Vec<(String, String)>,
    /// The `load` request.
    pub load: Value,
}

/// Why a request got no answer.
#[derive(Debug, Clone, PartialEq)]
pub enum WorkerError {
    /// The process ended (or could not start); how, and its last output.
    Died(String),
    /// The worker answered with an error: its kind (`scene`, `variant`,
    /// `plugin`, `render`) and message. It is still running.
    Refused { kind: String, message: String },
}

impl std::fmt::Display for WorkerError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            WorkerError::Died(s) => f.write_str(s),
            WorkerError::Refused { message, .. } => f.write_str(message),
        }
    }
}

pub struct Worker {
    child: Child,
    stdin: ChildStdin,
    stdout: BufReader<ChildStdout>,
    log: PathBuf,
}

impl Worker {
    /// Starts a worker that logs to `log` and sends it the load request;
    /// returns the worker and its reply.
    pub fn start(launch: &Launch, log: &Path) -> Result<(Worker, Value), WorkerError> {
        Worker::start_with(launch, log, None)
    }

    /// [`Worker::start`], registered with `ctl` while it loads the scene,
    /// so that a cancel kills it then too.
    pub fn start_with(
        launch: &Launch,
        log: &Path,
        ctl: Option<&Control>,
    ) -> Result<(Worker, Value), WorkerError> {
        let log_file = File::create(log)
            .map_err(|e| WorkerError::Died(format!("cannot create {}: {e}", log.display())))?;
        let mut cmd = Command::new(&launch.python);
        cmd.arg("-u")
            .arg(&launch.script)
            .envs(launch.env.iter().map(|(k, v)| (k, v)))
            .env("PYTHONDONTWRITEBYTECODE", "1")
            .stdin(Stdio::piped())
            .stdout(Stdio::piped())
            .stderr(log_file)
            .process_group(0);
        let mut child = cmd.spawn().map_err(|e| {
            WorkerError::Died(format!("cannot start {}: {e}", launch.python.display()))
        })?;
        let stdin = child.stdin.take().expect("piped stdin");
        let stdout = BufReader::new(child.stdout.take().expect("piped stdout"));
        let mut w = Worker {
            child,
            stdin,
            stdout,
            log: log.to_path_buf(),
        };
        let reply = w.request(&launch.load, ctl)?;
        Ok((w, reply))
    }

    pub fn pid(&self) -> u32 {
        self.child.id()
    }

    /// Sends one request and waits for its reply. With `ctl`, the worker is
    /// registered for the duration, so that a cancel kills it.
    pub fn request(&mut self, req: &Value, ctl: Option<&Control>) -> Result<Value, WorkerError> {
        if let Some(c) = ctl {
            c.register_child(self.pid());
        }
        let result = self.exchange(req);
        if let Some(c) = ctl {
            c.clear_child();
        }
        let reply = result?;
        if reply.get("ok").and_then(Value::as_bool) == Some(true) {
            return Ok(reply);
        }
        let text = |k: &str| {
            reply
                .get(k)
                .and_then(Value::as_str)
                .unwrap_or("")
                .to_string()
        };
        Err(WorkerError::Refused {
            kind: text("kind"),
            message: text("error"),
        })
    }

    fn exchange(&mut self, req: &Value) -> Result<Value, WorkerError> {
        let mut line = serde_json::to_string(req).expect("requests serialise");
        line.push('\n');
        if self
            .stdin
            .write_all(line.as_bytes())
            .and_then(|()| self.stdin.flush())
            .is_err()
        {
            return Err(self.death());
        }
        let mut answer = String::new();
        match self.stdout.read_line(&mut answer) {
            Ok(0) | Err(_) => Err(self.death()),
            Ok(_) => serde_json::from_str(&answer).map_err(|e| {
                WorkerError::Died(format!(
                    "the Mitsuba worker broke the protocol ({e}) with: {}",
                    answer.trim()
                ))
            }),
        }
    }

    /// What happened to a worker whose pipe closed.
    fn death(&mut self) -> WorkerError {
        let how = match self.child.wait() {
            Ok(status) => describe_exit(status),
            Err(e) => format!("could not be waited for ({e})"),
        };
        let tail = log_tail(&self.log);
        WorkerError::Died(if tail.is_empty() {
            format!("the Mitsuba worker {how}")
        } else {
            format!("the Mitsuba worker {how}: {tail}")
        })
    }
}

impl Drop for Worker {
    fn drop(&mut self) {
        kill_group(self.child.id());
        let _ = self.child.wait();
    }
}
