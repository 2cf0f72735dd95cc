//! `ppm-drive merge`: combines the partial accumulators of one run, rendered
//! in pieces (`--range A..B --partial FILE`) on any number of machines. Since
//! iterations are independent (Sec. 4.3), the merged sums are exactly those
//! of a single run over the union of the pieces.

use crate::accum::Accumulator;
use crate::error::{DriveError, input};
use crate::run::load_accumulator;
use crate::run::state::{RunState, format_ranges};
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
