//! `ppm-drive slurm-status DIR`: each task's state (done when its part
//! covers its block; else what Slurm says of it: pending, running, failed,
//! cancelled), the iterations averaged so far by merging the parts that
//! exist, and, if asked, a preview of that average.
//!
//! Uses the plan, `squeue`, and the merge.

use super::{Plan, shell_quote};
use crate::error::DriveError;
use crate::run::config::Outputs;
use crate::run::state::format_ranges;
use std::collections::HashMap;
use std::path::{Path, PathBuf};
use std::process::Command;

/// What became of one task.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum TaskState {
    /// Its part covers its block.
    Done,
    /// Pending or running, as Slurm says (`PENDING`, `RUNNING`, ...).
    Queued(String),
    /// Ended without a complete part: Slurm's state (`FAILED`,
    /// `CANCELLED`, ...), or `no part` when Slurm no longer knows the task.
    Failed(String),
}

/// Slurm's state of each task of array `job` (by task id), and of the job
/// `merge`, from `squeue -t all` (which knows ended jobs for MinJobAge);
/// empty when squeue is missing or has forgotten them.
fn queue_states(
    job: Option<&str>,
    merge: Option<&str>,
) -> (HashMap<usize, String>, Option<String>) {
    let ids: Vec<&str> = [job, merge].into_iter().flatten().collect();
    let mut tasks = HashMap::new();
    let mut merge_state = None;
    if ids.is_empty() {
        return (tasks, merge_state);
    }
    let out = Command::new("squeue")
        .args(["-h", "-r", "-t", "all", "-o", "%A %F %K %T", "-j"])
        .arg(ids.join(","))
        .output();
    let Ok(out) = out else {
        return (tasks, merge_state);
    };
    for line in String::from_utf8_lossy(&out.stdout).lines() {
        let f: Vec<&str> = line.split_whitespace().collect();
        let [id, array_id, task, state] = f[..] else {
            continue;
        };
        if Some(array_id) == job {
            if let Ok(k) = task.parse::<usize>() {
                tasks.insert(k, state.to_string());
            }
        } else if Some(id) == merge {
            merge_state = Some(state.to_string());
        }
    }
    (tasks, merge_state)
}

/// Each task's state, from its part and from Slurm.
fn task_states(plan: &Plan, queue: &HashMap<usize, String>) -> Vec<TaskState> {
    (1..=plan.tasks.len())
        .map(|k| {
            let (a, b) = plan.tasks[k - 1];
            let covered = crate::run::load_accumulator(&plan.part(k)).is_ok_and(|(_, s)| {
                let mut seen = s.done.clone();
                seen.union(&s.failed);
                seen.missing(a, b).is_empty() && plan.identity.difference(&s.identity).is_none()
            });
            match queue.get(&k).map(String::as_str) {
                _ if covered => TaskState::Done,
                Some(
                    s @ ("PENDING" | "RUNNING" | "CONFIGURING" | "COMPLETING" | "REQUEUED"
                    | "RESIZING" | "SUSPENDED"),
                ) => TaskState::Queued(s.to_string()),
                Some("COMPLETED") => TaskState::Failed("ended without its part".into()),
                Some(s) => TaskState::Failed(s.to_string()),
                None => TaskState::Failed("no part".into()),
            }
        })
        .collect()
}

/// `slurm-status DIR [--preview P]`: prints the report; writes the preview
/// of the parts' average when asked and there is one.
pub fn status(dir: &Path, preview: Option<&Path>, exposure: f32) -> Result<String, DriveError> {
    let plan = Plan::load(dir)?;
    let (queue, merge_state) = queue_states(plan.array_job.as_deref(), plan.merge_job.as_deref());
    let states = task_states(&plan, &queue);
    let count = |f: &dyn Fn(&TaskState) -> bool| states.iter().filter(|s| f(s)).count();
    let done = count(&|s| *s == TaskState::Done);
    let running = count(&|s| matches!(s, TaskState::Queued(q) if q == "RUNNING"));
    let queued = count(&|s| matches!(s, TaskState::Queued(_))) - running;
    let failed = count(&|s| matches!(s, TaskState::Failed(_)));
    let jobs = match (&plan.array_job, &plan.merge_job) {
        (Some(a), Some(m)) => format!("job array {a}, merge job {m}"),
        _ => "not submitted".into(),
    };
    let mut out = format!(
        "Slurm run in {}: {} iterations in {} tasks ({jobs})\n\
         tasks: {done} done, {running} running, {queued} pending, {failed} failed or not run\n",
        plan.dir.display(),
        plan.iterations,
        plan.tasks.len()
    );
    let parts: Vec<PathBuf> = (1..=plan.tasks.len())
        .map(|k| plan.part(k))
        .filter(|p| p.is_file())
        .collect();
    match crate::merge::merge(&parts) {
        Ok(m) => {
            out.push_str(&format!(
                "averaged so far: {} of {} iterations ({})\n",
                m.acc.count,
                plan.iterations,
                format_ranges(m.state.done.ranges())
            ));
            if let Some(p) = preview {
                let outputs = Outputs {
                    preview: Some(p.to_path_buf()),
                    exposure,
                    ..Outputs::none()
                };
                outputs.check(&[])?;
                crate::run::write_images(&outputs, &m.acc).map_err(|(what, p, e)| {
                    DriveError::Runtime(format!("cannot write {what} {}: {e}", p.display()))
                })?;
                out.push_str(&format!("wrote the preview {}\n", p.display()));
            }
        }
        Err(_) if parts.is_empty() => out.push_str("averaged so far: none (no part yet)\n"),
        Err(e) => out.push_str(&format!("the parts cannot be merged: {e}\n")),
    }
    for (k, s) in states.iter().enumerate() {
        if let TaskState::Failed(why) = s {
            let (a, b) = plan.tasks[k];
            out.push_str(&format!(
                "task {} (iterations {a}..{b}): {why}; re-render it with `sbatch --array={} {}`\n",
                k + 1,
                k + 1,
                shell_quote(&plan.render_script().display().to_string())
            ));
        }
    }
    let complete = done == plan.tasks.len();
    let merged = complete && newer_than(&plan.output, &parts);
    if let (Some(m), Some(state)) = (&plan.merge_job, merge_state)
        && (state == "COMPLETED" || !merged)
    {
        out.push_str(&format!("merge job {m}: {state}\n"));
    }
    if merged {
        out.push_str(&format!("result: {}\n", plan.output.display()));
    } else if complete {
        out.push_str(&format!(
            "every task is done; merge with `sbatch {}`\n",
            shell_quote(&plan.merge_script().display().to_string())
        ));
    }
    Ok(out)
}

/// Whether `file` exists and was written after every one of `inputs`.
fn newer_than(file: &Path, inputs: &[PathBuf]) -> bool {
    let time = |p: &Path| std::fs::metadata(p).and_then(|m| m.modified()).ok();
    let Some(t) = time(file) else {
        return false;
    };
    inputs.iter().all(|p| time(p).is_some_and(|u| u <= t))
}
