//! What a run leaves on disk: the average (`--output`), its preview, the
//! standard-error image, the partial accumulator (`--partial`) and the
//! checkpoint, all written atomically; and, when an image cannot be written
//! (a full disk), the rescue of the finished iterations into a checkpoint
//! elsewhere, with the message that says how to recover them.
//!
//! Uses the accumulator, the image writers and the run state; `merge` uses
//! [`write_images`], [`save_accumulator`] and [`load_accumulator`] too.

use super::config::{CheckpointConfig, Outputs, RenderConfig};
use super::state::RunState;
use crate::accum::Accumulator;
use crate::error::{DriveError, input};
use crate::image::{write_exr, write_png};
use std::path::{Path, PathBuf};

/// Saves `acc` with `state` as an accumulator file (checkpoint or partial).
pub fn save_accumulator(
    path: &Path,
    acc: &Accumulator,
    state: &RunState,
) -> Result<(), DriveError> {
    acc.save(path, &state.to_json()).map_err(|e| {
        DriveError::Runtime(format!(
            "cannot write {}: {e} (free some space and rerun with --resume)",
            path.display()
        ))
    })
}

/// Loads an accumulator file written by [`save_accumulator`].
pub fn load_accumulator(path: &Path) -> Result<(Accumulator, RunState), DriveError> {
    let (acc, header) = Accumulator::load(path).map_err(input)?;
    let state =
        RunState::from_json(&header).map_err(|e| input(format!("{}: {e}", path.display())))?;
    check_consistent(&acc, &state).map_err(|why| {
        input(format!(
            "{} is not a consistent ppm-drive accumulator file: {why}",
            path.display()
        ))
    })?;
    Ok((acc, state))
}

/// What the checksum cannot vouch for: the state must describe the sums
/// (as many averaged iterations as images summed, all within its range)
/// and the sums must be numbers.
fn check_consistent(acc: &Accumulator, state: &RunState) -> Result<(), String> {
    let (lo, hi) = state.range;
    if lo == 0 || hi < lo {
        return Err(format!("its range {lo}..{hi} is empty or starts below 1"));
    }
    for (what, set) in [("averaged", &state.done), ("failed", &state.failed)] {
        if let (Some(first), Some(last)) = (set.ranges().first(), set.ranges().last())
            && (first.0 < lo || last.1 > hi)
        {
            return Err(format!(
                "its {what} iterations reach outside its range {lo}..{hi}"
            ));
        }
    }
    if acc.count != state.done.len() {
        return Err(format!(
            "it sums {} images but records {} averaged iterations",
            acc.count,
            state.done.len()
        ));
    }
    if !acc.is_finite() {
        return Err("its sums hold NaN or infinite values".into());
    }
    Ok(())
}

/// Writes the average (`outputs.image`), its preview and the standard-error
/// image, as asked; on failure says which file and why.
pub fn write_images(
    outputs: &Outputs,
    acc: &Accumulator,
) -> Result<(), (&'static str, PathBuf, std::io::Error)> {
    let mean = acc.mean();
    if let Some(p) = &outputs.image {
        write_exr(p, &mean).map_err(|e| ("image", p.clone(), e))?;
    }
    if let Some(p) = &outputs.preview {
        write_png(p, &mean, outputs.exposure).map_err(|e| ("preview", p.clone(), e))?;
    }
    if let Some(p) = &outputs.std_error {
        write_exr(p, &acc.std_error()).map_err(|e| ("standard-error image", p.clone(), e))?;
    }
    Ok(())
}

/// Writes the average and everything else asked for at the end of a run;
/// returns the directory of the final checkpoint, if one was written. The
/// accumulator is saved first, so that when a later write fails (a full
/// disk) the finished iterations are still on disk and the message says how
/// to recover them. An interrupted or failed run without `--checkpoint`
/// saves one next to the output; a failed run writes no image.
pub(super) fn finish_outputs(
    cfg: &RenderConfig,
    acc: Option<&Accumulator>,
    state: &RunState,
    interrupted: bool,
    failed: bool,
) -> Result<Option<PathBuf>, DriveError> {
    let Some(acc) = acc else { return Ok(None) };
    let fallback_dir = fallback_checkpoint_dir(&cfg.outputs);
    let mut checkpoint_dir = match &cfg.checkpoint {
        Some(c) => Some(c.dir.clone()),
        None if interrupted || failed => fallback_dir.clone(),
        None => None,
    };
    if let Some(dir) = &checkpoint_dir {
        save_checkpoint_in(dir, acc, state)?;
    }
    if let Some(p) = &cfg.outputs.partial {
        save_accumulator(p, acc, state)?;
    }
    if failed {
        return Ok(checkpoint_dir);
    }
    if let Err((what, path, e)) = write_images(&cfg.outputs, acc) {
        if checkpoint_dir.is_none() {
            checkpoint_dir = rescue(fallback_dir, acc, state);
        }
        let recover = match &checkpoint_dir {
            Some(dir) => format!(
                "the {} averaged iterations are saved in {}: free some space, then `ppm-drive merge {} -o {}` writes the image",
                acc.count,
                dir.display(),
                dir.join(CheckpointConfig::FILE).display(),
                path.display()
            ),
            None => "free some space and render again".to_string(),
        };
        return Err(DriveError::Runtime(format!(
            "cannot write {what} {}: {e}; {recover}",
            path.display()
        )));
    }
    Ok(checkpoint_dir)
}

/// `OUTPUT.checkpoint` next to the image (or the partial file), for runs
/// without `--checkpoint` that must save one.
fn fallback_checkpoint_dir(outputs: &Outputs) -> Option<PathBuf> {
    outputs
        .image
        .as_ref()
        .or(outputs.partial.as_ref())
        .map(|p| PathBuf::from(format!("{}.checkpoint", p.display())))
}

/// Saves a checkpoint in `dir`, creating it.
fn save_checkpoint_in(dir: &Path, acc: &Accumulator, state: &RunState) -> Result<(), DriveError> {
    std::fs::create_dir_all(dir).map_err(|e| {
        DriveError::Runtime(format!(
            "cannot create checkpoint directory {}: {e}",
            dir.display()
        ))
    })?;
    save_accumulator(&dir.join(CheckpointConfig::FILE), acc, state)
}

/// After the image could not be written: saves a checkpoint next to the
/// output first, then in places more likely to have room; returns where it
/// went. A directory made for a save that failed is removed again.
fn rescue(fallback_dir: Option<PathBuf>, acc: &Accumulator, state: &RunState) -> Option<PathBuf> {
    let places = [
        fallback_dir,
        Some(PathBuf::from("ppm-drive-rescue.checkpoint")),
        Some(std::env::temp_dir().join(format!(
            "ppm-drive-rescue-{}.checkpoint",
            std::process::id()
        ))),
    ];
    for dir in places.into_iter().flatten() {
        let existed = dir.exists();
        if save_checkpoint_in(&dir, acc, state).is_ok() {
            return Some(dir);
        }
        if !existed {
            let _ = std::fs::remove_dir(&dir);
        }
    }
    None
}
