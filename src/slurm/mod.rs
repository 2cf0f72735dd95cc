//! `ppm-drive slurm`: a run as a Slurm job array. Task k renders a
//! contiguous block of the global iteration sequence with `render --range
//! A..B --partial`, so radii and seeds come from the global index and the
//! merged result equals one machine's run; a merge job that depends on the
//! array (`--dependency=afterok`) writes the image.
//!
//! [`Plan`] is what is written into the run's folder (`slurm-run.json`: the
//! run's identity, as for resume, the tasks' ranges, the job ids);
//! [`write_scripts`] writes the two job scripts, [`submit`] submits them
//! with `sbatch --parsable`, [`rerun_hint`] tells `merge` which tasks to
//! re-run for missing iterations, and [`status`] is `slurm-status`.
//!
//! Uses the run's identity and range sets, the merge, and fsutil.

mod status;

pub use status::status;

use crate::error::{DriveError, input};
use crate::fsutil::write_bytes_atomic;
use crate::run::state::{RangeSet, RunIdentity, format_ranges};
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};
use std::process::Command;

/// The file in the run's folder that records the plan.
pub const PLAN_FILE: &str = "slurm-run.json";
/// The job-array script and the merge script, in the run's folder.
pub const RENDER_SCRIPT: &str = "render.sbatch";
pub const MERGE_SCRIPT: &str = "merge.sbatch";
/// The merged run's JSON report the merge job writes, in the run's folder.
pub const MERGE_REPORT: &str = "report.json";

/// A Slurm run, as recorded in `DIR/slurm-run.json`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Plan {
    /// The run's identity (what a part must match to belong to it).
    pub identity: RunIdentity,
    /// Iterations of the whole run.
    pub iterations: u64,
    /// Task k (from 1) renders `tasks[k - 1]`, inclusive.
    pub tasks: Vec<(u64, u64)>,
    /// The run's folder (absolute).
    pub dir: PathBuf,
    /// The merged image the merge job writes.
    pub output: PathBuf,
    /// The job ids, once submitted.
    #[serde(default)]
    pub array_job: Option<String>,
    #[serde(default)]
    pub merge_job: Option<String>,
}

/// What the job scripts run and how they are submitted.
pub struct Jobs {
    /// The ppm-drive binary the jobs run (absolute).
    pub program: PathBuf,
    /// `render` and its options, without `--range`, `--partial`, `--report`.
    pub render_args: Vec<String>,
    /// `merge`'s output options (`-o`, `--preview`, ...).
    pub merge_args: Vec<String>,
    /// `#SBATCH` options for both scripts (partition, time limit, ...).
    pub sbatch: Vec<String>,
    /// `#SBATCH` options for the array only (`--cpus-per-task`).
    pub sbatch_render: Vec<String>,
    /// The jobs' working directory.
    pub workdir: PathBuf,
}

/// Task k's contiguous block of 1..=n when n iterations are split into t
/// tasks (sizes differ by at most one).
pub fn task_ranges(n: u64, t: u64) -> Vec<(u64, u64)> {
    let bound = |k: u64| (k as u128 * n as u128 / t as u128) as u64;
    (1..=t).map(|k| (bound(k - 1) + 1, bound(k))).collect()
}

impl Plan {
    pub fn render_script(&self) -> PathBuf {
        self.dir.join(RENDER_SCRIPT)
    }

    pub fn merge_script(&self) -> PathBuf {
        self.dir.join(MERGE_SCRIPT)
    }

    /// Where task k (from 1) writes its partial accumulator.
    pub fn part(&self, k: usize) -> PathBuf {
        part_path(&self.dir, k)
    }

    /// Reads the plan in `dir`.
    pub fn load(dir: &Path) -> Result<Plan, DriveError> {
        let path = dir.join(PLAN_FILE);
        let bytes = std::fs::read(&path).map_err(|e| {
            input(format!(
                "cannot read {}: {e}; is {} the --dir of a `ppm-drive slurm` run?",
                path.display(),
                dir.display()
            ))
        })?;
        serde_json::from_slice(&bytes)
            .map_err(|e| input(format!("{} is not a Slurm run plan: {e}", path.display())))
    }

    /// Writes the plan into its folder, atomically.
    pub fn save(&self) -> Result<(), DriveError> {
        let mut bytes = serde_json::to_vec_pretty(self).expect("a plan serialises");
        bytes.push(b'\n');
        let path = self.dir.join(PLAN_FILE);
        write_bytes_atomic(&path, &bytes)
            .map_err(|e| DriveError::Runtime(format!("cannot write {}: {e}", path.display())))
    }

    /// The tasks whose blocks meet `ranges`, from 1.
    pub fn tasks_meeting(&self, ranges: &[(u64, u64)]) -> Vec<usize> {
        let mut set = RangeSet::default();
        for &(a, b) in ranges {
            set.insert_range(a, b);
        }
        (self.tasks.iter().enumerate())
            .filter(|(_, (a, b))| {
                let mut t = RangeSet::default();
                t.insert_range(*a, *b);
                !set.intersection(&t).is_empty()
            })
            .map(|(k, _)| k + 1)
            .collect()
    }

    /// The command that re-renders tasks `ks` alone, and the one that merges
    /// again afterwards.
    pub fn rerun_commands(&self, ks: &[usize]) -> (String, String) {
        let list: Vec<String> = ks.iter().map(|k| k.to_string()).collect();
        let array = format!(
            "sbatch --array={} {}",
            list.join(","),
            shell_quote(&self.render_script().display().to_string())
        );
        let merge = format!(
            "sbatch {}",
            shell_quote(&self.merge_script().display().to_string())
        );
        (array, merge)
    }
}

/// `DIR/parts/task-K.ppmacc`.
pub fn part_path(dir: &Path, k: usize) -> PathBuf {
    dir.join("parts").join(format!("task-{k}.ppmacc"))
}

/// Quotes `s` for a POSIX shell (single quotes unless it is plain).
pub fn shell_quote(s: &str) -> String {
    let plain = !s.is_empty()
        && s.chars()
            .all(|c| c.is_ascii_alphanumeric() || "-_./=:,+@%".contains(c));
    if plain {
        s.to_string()
    } else {
        format!("'{}'", s.replace('\'', "'\\''"))
    }
}

/// Folders that are private to each machine: a compute node does not see
/// what the submitting machine wrote there.
const NODE_LOCAL: [&str; 5] = ["/tmp", "/var/tmp", "/dev/shm", "/run", "/scratch/local"];

/// The node-local folder `path` lies under, if any.
pub fn node_local(path: &Path) -> Option<&'static str> {
    NODE_LOCAL.into_iter().find(|d| path.starts_with(d))
}

/// The job-array script: task k renders its block into its part.
fn render_script(plan: &Plan, jobs: &Jobs) -> String {
    let name = job_name(plan);
    let ranges: Vec<String> = (plan.tasks.iter())
        .map(|&(a, b)| format!("{a}..{b}"))
        .collect();
    let q = |p: &Path| shell_quote(&p.display().to_string());
    let mut s = String::from("#!/bin/bash\n");
    s.push_str(&format!(
        "# Written by `ppm-drive slurm`: {} iterations in {} tasks of\n\
         # {}\n\
         # Task K renders the K-th block of the global iteration sequence (RANGES\n\
         # below) into parts/task-K.ppmacc. Re-run task K alone with:\n\
         #   sbatch --array=K {}\n",
        plan.iterations,
        plan.tasks.len(),
        plan.identity.scene,
        q(&plan.render_script())
    ));
    s.push_str(&format!("#SBATCH --job-name={name}\n"));
    s.push_str(&format!("#SBATCH --array=1-{}\n", plan.tasks.len()));
    s.push_str(&format!(
        "#SBATCH --output={}\n",
        plan.dir.join("logs/render-%A_%a.log").display()
    ));
    s.push_str(&format!("#SBATCH --chdir={}\n", jobs.workdir.display()));
    for a in jobs.sbatch.iter().chain(&jobs.sbatch_render) {
        s.push_str(&format!("#SBATCH {a}\n"));
    }
    s.push_str("set -euo pipefail\n");
    s.push_str(&format!("RANGES=({})\n", ranges.join(" ")));
    s.push_str("K=${SLURM_ARRAY_TASK_ID:?submit this script with sbatch (it is a job array)}\n");
    s.push_str("R=${RANGES[K-1]}\n");
    let args: Vec<String> = jobs.render_args.iter().map(|a| shell_quote(a)).collect();
    s.push_str(&format!(
        "exec {} {} --range \"$R\" --partial {}/task-\"$K\".ppmacc --report {}/task-\"$K\".json --quiet\n",
        q(&jobs.program),
        args.join(" "),
        q(&plan.dir.join("parts")),
        q(&plan.dir.join("reports")),
    ));
    s
}

/// The merge script: every part into the image, refusing a partial run.
fn merge_script(plan: &Plan, jobs: &Jobs) -> String {
    let q = |p: &Path| shell_quote(&p.display().to_string());
    let mut s = String::from("#!/bin/bash\n");
    s.push_str(&format!(
        "# Written by `ppm-drive slurm`: merges the parts of the run in {}\n\
         # into {} and report.json (fails, naming the missing tasks, if some\n\
         # are missing).\n",
        plan.dir.display(),
        plan.output.display()
    ));
    s.push_str(&format!("#SBATCH --job-name={}-merge\n", job_name(plan)));
    s.push_str(&format!(
        "#SBATCH --output={}\n",
        plan.dir.join("logs/merge-%j.log").display()
    ));
    s.push_str(&format!("#SBATCH --chdir={}\n", jobs.workdir.display()));
    for a in &jobs.sbatch {
        s.push_str(&format!("#SBATCH {a}\n"));
    }
    s.push_str("set -euo pipefail\n");
    let args: Vec<String> = jobs.merge_args.iter().map(|a| shell_quote(a)).collect();
    s.push_str(&format!(
        "exec {} merge {}/task-*.ppmacc {} --report {} --complete\n",
        q(&jobs.program),
        q(&plan.dir.join("parts")),
        args.join(" "),
        q(&plan.dir.join(MERGE_REPORT))
    ));
    s
}

/// `ppm-` and the scene's file stem.
fn job_name(plan: &Plan) -> String {
    let stem = Path::new(&plan.identity.scene)
        .file_stem()
        .map_or("run".into(), |s| s.to_string_lossy().to_string());
    let stem: String = stem
        .chars()
        .map(|c| if c.is_ascii_alphanumeric() { c } else { '-' })
        .collect();
    format!("ppm-{stem}")
}

/// Writes the plan and both scripts into the plan's folder, with its
/// `parts`, `reports` and `logs` folders; refuses a folder that holds parts
/// already (of another run, or of this one: re-run tasks with
/// `sbatch --array=K`, or start over in a new folder).
pub fn write_scripts(plan: &Plan, jobs: &Jobs) -> Result<(), DriveError> {
    check_no_parts(plan)?;
    for sub in ["parts", "reports", "logs"] {
        let d = plan.dir.join(sub);
        std::fs::create_dir_all(&d)
            .map_err(|e| input(format!("cannot create {}: {e}", d.display())))?;
    }
    for (path, text) in [
        (plan.render_script(), render_script(plan, jobs)),
        (plan.merge_script(), merge_script(plan, jobs)),
    ] {
        write_bytes_atomic(&path, text.as_bytes())
            .map_err(|e| DriveError::Runtime(format!("cannot write {}: {e}", path.display())))?;
    }
    plan.save()
}

/// Refuses a folder that already holds parts, naming whose they are.
fn check_no_parts(plan: &Plan) -> Result<(), DriveError> {
    let parts_dir = plan.dir.join("parts");
    let Ok(entries) = std::fs::read_dir(&parts_dir) else {
        return Ok(());
    };
    let mut parts: Vec<PathBuf> = entries
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.extension().is_some_and(|e| e == "ppmacc"))
        .collect();
    parts.sort();
    let Some(first) = parts.first() else {
        return Ok(());
    };
    let whose = match crate::run::load_accumulator(first) {
        Ok((_, s)) => match plan.identity.difference(&s.identity) {
            Some((what, was, now)) => {
                format!("parts of another run ({what} differs: this run {was}, the parts {now})")
            }
            None => "parts of this same run".to_string(),
        },
        Err(_) => "files that are not parts of this run".to_string(),
    };
    Err(input(format!(
        "--dir {} already holds {} {whose} in {}: choose a new --dir (or remove {}); \
         to re-render one task of that run, run `sbatch --array=K {}`",
        plan.dir.display(),
        parts.len(),
        parts_dir.display(),
        parts_dir.display(),
        plan.render_script().display()
    )))
}

/// Runs `sbatch --parsable ARGS SCRIPT` and returns the job id; Slurm's own
/// message when it refuses.
fn sbatch(args: &[String], script: &Path) -> Result<String, DriveError> {
    let out = Command::new("sbatch")
        .arg("--parsable")
        .args(args)
        .arg(script)
        .output()
        .map_err(|e| input(format!("cannot run sbatch: {e}")))?;
    let stdout = String::from_utf8_lossy(&out.stdout);
    if !out.status.success() {
        let stderr = String::from_utf8_lossy(&out.stderr);
        return Err(input(format!(
            "sbatch refused {}: {}",
            script.display(),
            stderr.trim()
        )));
    }
    let id = stdout.trim().split(';').next().unwrap_or("").to_string();
    if id.is_empty() || !id.chars().all(|c| c.is_ascii_digit()) {
        return Err(DriveError::Runtime(format!(
            "sbatch --parsable printed '{}', not a job id",
            stdout.trim()
        )));
    }
    Ok(id)
}

/// Says how to get `sbatch` when it is missing.
pub fn check_sbatch() -> Result<(), DriveError> {
    if crate::backend::command::find_program("sbatch").is_some() {
        return Ok(());
    }
    Err(input(
        "--submit needs sbatch, which is not installed here: run this on the cluster's login \
         node, or install Slurm's client (Debian/Ubuntu: apt-get install slurm-client); \
         without --submit the job scripts are only written",
    ))
}

/// Submits the array and the merge job that depends on it (cancelled by
/// Slurm if a task fails, `--kill-on-invalid-dep=yes`); records the job
/// ids in the plan. When the merge job cannot be submitted, the array is
/// cancelled, so that nothing stays submitted.
pub fn submit(plan: &mut Plan) -> Result<(), DriveError> {
    check_sbatch()?;
    let array = sbatch(&[], &plan.render_script())?;
    let merge = sbatch(
        &[
            format!("--dependency=afterok:{array}"),
            "--kill-on-invalid-dep=yes".into(),
        ],
        &plan.merge_script(),
    );
    let merge = match merge {
        Ok(id) => id,
        Err(e) => {
            let _ = Command::new("scancel").arg(&array).status();
            return Err(e);
        }
    };
    plan.array_job = Some(array);
    plan.merge_job = Some(merge);
    plan.save()
}

/// What `slurm` prints after writing (and perhaps submitting) the jobs.
pub fn submitted_text(plan: &Plan) -> String {
    let dir = shell_quote(&plan.dir.display().to_string());
    let mut s = format!(
        "{} iterations in {} tasks ({}); wrote {}, {}, {}\n",
        plan.iterations,
        plan.tasks.len(),
        format_ranges(&plan.tasks[..plan.tasks.len().min(4)])
            + if plan.tasks.len() > 4 { ", ..." } else { "" },
        plan.render_script().display(),
        plan.merge_script().display(),
        plan.dir.join(PLAN_FILE).display()
    );
    match (&plan.array_job, &plan.merge_job) {
        (Some(a), Some(m)) => s.push_str(&format!(
            "submitted job array {a} ({} tasks) and merge job {m} (runs when every task succeeded)\n\
             watch:  ppm-drive slurm-status {dir}    (or: squeue -j {a},{m})\n\
             cancel: scancel {a} {m}\n\
             result: {} when job {m} is done\n",
            plan.tasks.len(),
            plan.output.display()
        )),
        _ => s.push_str(&format!(
            "not submitted (no --submit); submit with:\n  \
             A=$(sbatch --parsable {})\n  \
             sbatch --dependency=afterok:$A --kill-on-invalid-dep=yes {}\n",
            shell_quote(&plan.render_script().display().to_string()),
            shell_quote(&plan.merge_script().display().to_string())
        )),
    }
    s
}

/// For `merge`: when the parts are those of a Slurm run (its plan two
/// folders up from the first part, with the same identity), the tasks that
/// would render the `missing` iterations and the commands that do.
pub fn rerun_hint(
    first_part: &Path,
    identity: &RunIdentity,
    missing: &[(u64, u64)],
) -> Option<String> {
    let dir = std::path::absolute(first_part)
        .ok()?
        .parent()?
        .parent()?
        .to_path_buf();
    let plan = Plan::load(&dir).ok()?;
    if plan.identity.difference(identity).is_some() {
        return None;
    }
    let ks = plan.tasks_meeting(missing);
    if ks.is_empty() {
        return None;
    }
    let (array, merge) = plan.rerun_commands(&ks);
    let list: Vec<String> = ks.iter().map(|k| k.to_string()).collect();
    Some(format!(
        "{} {} of the Slurm run in {}: re-render with `{array}`, then merge again with `{merge}`",
        if ks.len() == 1 { "task" } else { "tasks" },
        list.join(", "),
        plan.dir.display()
    ))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn task_ranges_cover_the_run_in_contiguous_blocks() {
        assert_eq!(task_ranges(8, 4), vec![(1, 2), (3, 4), (5, 6), (7, 8)]);
        assert_eq!(task_ranges(10, 3), vec![(1, 3), (4, 6), (7, 10)]);
        assert_eq!(
            task_ranges(5, 5),
            vec![(1, 1), (2, 2), (3, 3), (4, 4), (5, 5)]
        );
        let big = task_ranges(1 << 53, 1000);
        assert_eq!(big.len(), 1000);
        assert_eq!(big[0].0, 1);
        assert_eq!(big[999].1, 1 << 53);
        for w in big.windows(2) {
            assert_eq!(w[0].1 + 1, w[1].0);
        }
    }

    #[test]
    fn quoting_and_node_local_paths() {
        assert_eq!(shell_quote("a/b.xml"), "a/b.xml");
        assert_eq!(shell_quote("res=32"), "res=32");
        assert_eq!(shell_quote("it's x"), "'it'\\''s x'");
        assert_eq!(shell_quote(""), "''");
        assert_eq!(node_local(Path::new("/tmp/x")), Some("/tmp"));
        assert_eq!(node_local(Path::new("/tmpfoo")), None);
        assert_eq!(node_local(Path::new("/home/u/run")), None);
    }
}
