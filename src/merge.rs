//! `ppm-drive merge`: combines the partial accumulators of one run, rendered
//! in pieces (`--range A..B --partial FILE`) on any number of machines. Since
//! iterations are independent (Sec. 4.3), the merged sums are exactly those
//! of a single run over the union of the pieces.
//!
//! [`merge`] combines the parts; [`merge_and_write`] is the whole command:
//! it also writes the outputs and prints what it did.
//!
//! When the parts are those of a `ppm-drive slurm` run, a report of missing
//! iterations names the tasks and the `sbatch --array=K` command that
//! re-renders them ([`crate::slurm::rerun_hint`]).
//!
//! Uses the accumulator files, the run state, the run's output writers and
//! the Slurm plan.

use crate::accum::Accumulator;
use crate::error::{DriveError, input};
use crate::run::config::Outputs;
use crate::run::state::{RunState, format_ranges};
use crate::run::{load_accumulator, save_accumulator, write_images};
use std::path::PathBuf;

/// The combination of several partial accumulators.
pub struct Merged {
    pub acc: Accumulator,
    pub state: RunState,
    /// Iterations of the run that no part rendered (neither averaged nor failed).
    pub missing: Vec<(u64, u64)>,
}

/// Loads and combines `parts`, refusing parts of different runs, of
/// different image sizes, or with overlapping iterations.
pub fn merge(parts: &[PathBuf]) -> Result<Merged, DriveError> {
    let (first, rest) = parts
        .split_first()
        .ok_or_else(|| input("merge needs at least one partial file"))?;
    let (mut acc, mut state) = load_accumulator(first)?;
    let mut owner: Vec<(PathBuf, RunState)> = vec![(first.clone(), state.clone())];
    for path in rest {
        let (a, s) = load_accumulator(path)?;
        if let Some((what, was, now)) = state.identity.difference(&s.identity) {
            return Err(input(format!(
                "{} belongs to a different run than {}: {what} differs ({was} vs {now})",
                path.display(),
                first.display()
            )));
        }
        if (a.width, a.height) != (acc.width, acc.height) && a.count > 0 && acc.count > 0 {
            return Err(input(format!(
                "{} is {}x{} but {} is {}x{}",
                path.display(),
                a.width,
                a.height,
                first.display(),
                acc.width,
                acc.height
            )));
        }
        for (other_path, other) in &owner {
            let mut mine = s.done.clone();
            mine.union(&s.failed);
            let mut theirs = other.done.clone();
            theirs.union(&other.failed);
            let shared = mine.intersection(&theirs);
            if !shared.is_empty() {
                return Err(input(format!(
                    "{} and {} overlap in iterations {}: each iteration may be merged once",
                    other_path.display(),
                    path.display(),
                    format_ranges(&shared)
                )));
            }
        }
        if acc.count == 0 {
            acc = a;
        } else {
            acc.merge(&a);
        }
        state.done.union(&s.done);
        state.failed.union(&s.failed);
        state.records.extend(s.records.iter().cloned());
        state.records.sort_by_key(|r| r.index);
        state.trim_records();
        state.tally.merge(&s.tally);
        state.range = (state.range.0.min(s.range.0), state.range.1.max(s.range.1));
        state.run_length = state.run_length.max(s.run_length);
        state.elapsed += s.elapsed;
        state.driver_seconds += s.driver_seconds;
        owner.push((path.clone(), s));
    }
    let hi = state.run_length.unwrap_or(state.range.1);
    let mut attempted = state.done.clone();
    attempted.union(&state.failed);
    let missing = attempted.missing(1, hi);
    if acc.count == 0 {
        return Err(input("none of the parts holds an averaged iteration"));
    }
    Ok(Merged {
        acc,
        state,
        missing,
    })
}

/// `ppm-drive merge`: merges `parts` and writes `outputs` (the image, its
/// companions and, if asked, the merged accumulator); with `complete`, fails
/// when some iterations of the run are missing. Prints a summary on stderr.
pub fn merge_and_write(
    parts: &[PathBuf],
    outputs: &Outputs,
    complete: bool,
) -> Result<(), DriveError> {
    let inputs: Vec<(&str, &std::path::Path)> = parts
        .iter()
        .map(|p| ("a part to merge", p.as_path()))
        .collect();
    outputs.check(&inputs)?;
    let m = merge(parts)?;
    let hint = (!m.missing.is_empty())
        .then(|| crate::slurm::rerun_hint(&parts[0], &m.state.identity, &m.missing))
        .flatten();
    if complete && !m.missing.is_empty() {
        return Err(input(format!(
            "the parts do not cover the run: iterations {} are missing{}",
            format_ranges(&m.missing),
            hint.map_or(String::new(), |h| format!(": {h}"))
        )));
    }
    write_images(outputs, &m.acc).map_err(|(what, p, e)| {
        DriveError::Runtime(format!("cannot write {what} {}: {e}", p.display()))
    })?;
    if let Some(p) = &outputs.partial {
        save_accumulator(p, &m.acc, &m.state)?;
    }
    if let Some(p) = &outputs.report {
        write_report(p, parts, &m, outputs)?;
    }
    eprint!("{}", summary(parts.len(), &m, outputs));
    if let Some(h) = hint {
        eprintln!("{h}");
    }
    Ok(())
}

/// `merge --report`: the merged run as JSON, written atomically: the
/// parts, the run's identity and state (iterations averaged and failed,
/// the last records, the totals), the missing ranges and the files written.
fn write_report(
    path: &std::path::Path,
    parts: &[PathBuf],
    m: &Merged,
    outputs: &Outputs,
) -> Result<(), DriveError> {
    let report = serde_json::json!({
        "ppm_drive_version": env!("CARGO_PKG_VERSION"),
        "parts": parts.iter().map(|p| p.display().to_string()).collect::<Vec<_>>(),
        "averaged_iterations": m.acc.count,
        "averaged": format_ranges(m.state.done.ranges()),
        "missing": format_ranges(&m.missing),
        "image": outputs.image.as_ref().map(|p| p.display().to_string()),
        "run": &m.state,
    });
    let mut bytes = serde_json::to_vec_pretty(&report).expect("report serialises");
    bytes.push(b'\n');
    crate::fsutil::write_atomic(path, |tmp| std::fs::write(tmp, &bytes)).map_err(|e| {
        DriveError::Runtime(format!("cannot write the report {}: {e}", path.display()))
    })
}

/// "1 part", "2 parts".
pub fn plural(n: u64, noun: &str) -> String {
    if n == 1 {
        format!("1 {noun}")
    } else {
        format!("{n} {noun}s")
    }
}

/// What `merge` prints when it is done: the parts, the iterations, every
/// file written, and a warning when some iterations are missing.
pub fn summary(parts: usize, m: &Merged, outputs: &Outputs) -> String {
    let written: Vec<String> = [
        &outputs.image,
        &outputs.preview,
        &outputs.std_error,
        &outputs.partial,
    ]
    .into_iter()
    .flatten()
    .chain(&outputs.report)
    .map(|p| p.display().to_string())
    .collect();
    let mut out = format!(
        "merged {}: {} ({}), {} failed; wrote {}\n",
        plural(parts as u64, "part"),
        plural(m.acc.count, "averaged iteration"),
        format_ranges(m.state.done.ranges()),
        m.state.failed.len(),
        written.join(", ")
    );
    if !m.missing.is_empty() {
        out.push_str(&format!(
            "warning: iterations {} of the run are missing from the parts\n",
            format_ranges(&m.missing)
        ));
    }
    out
}
