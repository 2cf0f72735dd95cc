//! The flags of `slurm` and `slurm-status`. `slurm` takes the render
//! options (the same [`RenderArgs`], parsed and validated by the same code)
//! and passes on to each task exactly the ones given on its command line,
//! with the scene and other paths made absolute; the outputs go to the
//! merge job.

use super::render::{RenderArgs, parse_count};
use crate::error::{DriveError, input};
use crate::slurm::{self, Jobs, Plan};
use clap::parser::ValueSource;
use clap::{ArgMatches, Args};
use std::path::{Path, PathBuf};

#[derive(Args, Debug)]
#[command(after_help = "Example:
  ppm-drive slurm examples/cornell-caustic/scene.xml -D res=256 -m 1e6 \\
      --iterations 1000 --tasks 100 --time-limit 00:30:00 \\
      --dir /shared/runs/caustic -o /shared/runs/caustic/final.exr --submit
  ppm-drive slurm-status /shared/runs/caustic --preview now.png

Writes DIR/render.sbatch (a job array: task K renders the K-th contiguous
block of iterations 1..N with render --range A..B --partial, so the merged
image equals one machine's run of N iterations), DIR/merge.sbatch (merges
DIR/parts/ into --output, --preview, --std-error) and DIR/slurm-run.json (the
run's identity and the tasks' ranges). With --submit, submits both with
`sbatch --parsable`, the merge with --dependency=afterok on the array. A
failed task is re-rendered alone with `sbatch --array=K DIR/render.sbatch`;
`ppm-drive merge` names the missing tasks and prints that command.")]
pub struct SlurmArgs {
    #[command(flatten)]
    pub render: RenderArgs,
    /// Array tasks; each renders a contiguous block of the iterations.
    #[arg(long, value_parser = parse_count)]
    pub tasks: u64,
    /// Slurm partition (sbatch --partition) [default: the cluster's].
    #[arg(long, value_name = "P")]
    pub partition: Option<String>,
    /// Time limit of each task and of the merge (sbatch --time).
    #[arg(long, value_name = "HH:MM:SS")]
    pub time_limit: Option<String>,
    /// CPUs of each task (sbatch --cpus-per-task).
    #[arg(long, value_name = "C")]
    pub cpus_per_task: Option<u32>,
    /// Another sbatch option for both scripts, e.g. --sbatch-arg=--account=me
    /// (repeatable).
    #[arg(long, value_name = "ARG", allow_hyphen_values = true)]
    pub sbatch_arg: Vec<String>,
    /// The run's folder (scripts, parts, logs, reports), on storage that
    /// every compute node sees; the merged image goes to DIR/ppm-drive.exr
    /// unless --output says otherwise.
    #[arg(long, value_name = "DIR", default_value = "ppm-slurm")]
    pub dir: PathBuf,
    /// Submit the jobs (else only write the scripts).
    #[arg(long)]
    pub submit: bool,
    /// Allow --dir or --output under a node-local folder such as /tmp (only
    /// right when every task runs on this machine).
    #[arg(long)]
    pub node_local: bool,
}

#[derive(Args, Debug)]
#[command(after_help = "Example:
  ppm-drive slurm-status /shared/runs/caustic --preview now.png")]
pub struct SlurmStatusArgs {
    /// The --dir of a `ppm-drive slurm` run.
    pub dir: PathBuf,
    /// Write a PNG preview of the average of the parts done so far.
    #[arg(long, value_name = "PNG")]
    pub preview: Option<PathBuf>,
    /// Exposure of the preview in stops.
    #[arg(long, default_value_t = 0.0, allow_negative_numbers = true)]
    pub exposure: f32,
}

/// Render options `slurm` chooses itself or cannot split, and why.
const REFUSED: [(&str, &str); 7] = [
    ("range", "slurm gives each task its --range"),
    (
        "partial",
        "slurm gives each task its --partial file in DIR/parts",
    ),
    (
        "report",
        "each task writes its report to DIR/reports/task-K.json",
    ),
    ("records", "tasks would write one file at once"),
    (
        "checkpoint",
        "each task is one job; re-run a failed task instead",
    ),
    (
        "resume",
        "each task is one job; re-run a failed task instead",
    ),
    (
        "time",
        "a time budget cannot be split into ranges: give --iterations N",
    ),
];

/// Options not passed on to the tasks: `slurm`'s own, the merge's outputs,
/// and what the job script sets itself.
const NOT_PASSED: [&str; 17] = [
    "tasks",
    "partition",
    "time_limit",
    "cpus_per_task",
    "sbatch_arg",
    "dir",
    "submit",
    "node_local",
    "output",
    "preview",
    "exposure",
    "std_error",
    "scene",
    "iterations",
    "quiet",
    "checkpoint_every",
    "checkpoint_interval",
];

/// Render options whose values are paths, made absolute.
const PATHS: [&str; 2] = ["mitsuba_venv", "mitsuba_plugin"];

fn absolute(p: &Path) -> Result<PathBuf, DriveError> {
    std::path::absolute(p).map_err(|e| input(format!("{}: {e}", p.display())))
}

/// The render options given on the command line (`m`), as the tasks get
/// them: `--name=value`, paths absolute.
fn passed_on(m: &ArgMatches) -> Result<Vec<String>, DriveError> {
    let cmd = <SlurmArgs as Args>::augment_args(clap::Command::new("slurm"));
    let mut out = Vec::new();
    for arg in cmd.get_arguments() {
        let id = arg.get_id().as_str();
        if m.value_source(id) != Some(ValueSource::CommandLine) {
            continue;
        }
        if let Some((_, why)) = REFUSED.iter().find(|(r, _)| *r == id) {
            let flag = arg.get_long().unwrap_or(id);
            return Err(input(format!("--{flag} cannot be used with slurm: {why}")));
        }
        if NOT_PASSED.contains(&id) {
            continue;
        }
        let Some(long) = arg.get_long() else {
            continue;
        };
        if !arg.get_action().takes_values() {
            out.push(format!("--{long}"));
            continue;
        }
        for v in m.get_raw(id).into_iter().flatten() {
            let v = v.to_string_lossy().to_string();
            let v = if PATHS.contains(&id) {
                absolute(Path::new(&v))?.display().to_string()
            } else {
                v
            };
            out.push(format!("--{long}={v}"));
        }
    }
    Ok(out)
}

/// Refuses a folder or output under a node-local path, unless allowed.
fn check_shared(flag: &str, p: &Path, allowed: bool) -> Result<(), DriveError> {
    match slurm::node_local(p) {
        Some(d) if !allowed => Err(input(format!(
            "{flag} {} is under {d}, which is private to each machine: compute nodes will not \
             see it; choose a folder on shared storage (your home or project folder), or pass \
             --node-local if every task runs on this machine",
            p.display()
        ))),
        _ => Ok(()),
    }
}

/// `slurm`: checks everything, writes the scripts and the plan, submits.
pub fn run(args: &SlurmArgs, m: &ArgMatches) -> Result<(), DriveError> {
    let passed = passed_on(m)?;
    let n = args.render.iterations.ok_or_else(|| {
        input("slurm needs --iterations N: the run is split into --tasks blocks of it")
    })?;
    if args.tasks == 0 || args.tasks > n {
        return Err(input(format!(
            "--tasks {} must be between 1 and --iterations {n}: each task renders at least one iteration",
            args.tasks
        )));
    }
    if args.submit {
        slurm::check_sbatch()?;
    }
    let scene = &args.render.scene;
    if !scene.is_file() {
        return Err(input(format!(
            "scene {} does not exist (or is not a file); give the path of the scene file",
            scene.display()
        )));
    }
    let dir = absolute(&args.dir)?;
    let output = absolute(
        &args
            .render
            .output
            .clone()
            .unwrap_or(dir.join("ppm-drive.exr")),
    )?;
    check_shared("--dir", &dir, args.node_local)?;
    check_shared("--output", &output, args.node_local)?;
    std::fs::create_dir_all(&dir)
        .map_err(|e| input(format!("cannot create --dir {}: {e}", dir.display())))?;
    let mut cfg = args.render.to_config()?;
    cfg.scene = absolute(scene)?;
    let extra = &args.render.extra;
    let abs = |p: &Option<PathBuf>| p.as_deref().map(absolute).transpose();
    let outputs = crate::run::config::Outputs {
        image: Some(output.clone()),
        preview: abs(&extra.preview)?,
        std_error: abs(&extra.std_error)?,
        exposure: extra.exposure,
        ..crate::run::config::Outputs::none()
    };
    for (flag, p) in [
        ("--preview", &outputs.preview),
        ("--std-error", &outputs.std_error),
    ] {
        if let Some(p) = p {
            check_shared(flag, p, args.node_local)?;
        }
    }
    outputs.check(&[("the scene", cfg.scene.as_path())])?;
    let backend = cfg
        .backend
        .create(&cfg.scene, &cfg.defines, cfg.size)
        .map_err(input)?;
    let identity = crate::run::run_identity(&cfg, backend.as_ref())?;
    let mut plan = Plan {
        identity,
        iterations: n,
        tasks: slurm::task_ranges(n, args.tasks),
        dir,
        output,
        array_job: None,
        merge_job: None,
    };
    let jobs = jobs(args, &cfg.scene, passed, &outputs)?;
    slurm::write_scripts(&plan, &jobs)?;
    if args.submit {
        slurm::submit(&mut plan)?;
    }
    print!("{}", slurm::submitted_text(&plan));
    Ok(())
}

/// What the scripts run, and their sbatch options.
fn jobs(
    args: &SlurmArgs,
    scene: &Path,
    passed: Vec<String>,
    outputs: &crate::run::config::Outputs,
) -> Result<Jobs, DriveError> {
    let program = std::env::current_exe()
        .map_err(|e| DriveError::Runtime(format!("cannot find the ppm-drive binary: {e}")))?;
    let mut render_args = vec!["render".to_string(), scene.display().to_string()];
    render_args.extend(passed);
    render_args.push(format!(
        "--iterations={}",
        args.render.iterations.unwrap_or(0)
    ));
    let mut merge_args = vec![format!(
        "--output={}",
        outputs.image.as_ref().unwrap().display()
    )];
    if let Some(p) = &outputs.preview {
        merge_args.push(format!("--preview={}", p.display()));
        merge_args.push(format!("--exposure={}", outputs.exposure));
    }
    if let Some(p) = &outputs.std_error {
        merge_args.push(format!("--std-error={}", p.display()));
    }
    let mut sbatch = Vec::new();
    if let Some(p) = &args.partition {
        sbatch.push(format!("--partition={p}"));
    }
    if let Some(t) = &args.time_limit {
        sbatch.push(format!("--time={t}"));
    }
    sbatch.extend(args.sbatch_arg.iter().cloned());
    let sbatch_render = args
        .cpus_per_task
        .map(|c| vec![format!("--cpus-per-task={c}")])
        .unwrap_or_default();
    Ok(Jobs {
        program,
        render_args,
        merge_args,
        sbatch,
        sbatch_render,
        workdir: absolute(Path::new("."))?,
    })
}

/// `slurm-status DIR`.
pub fn status(args: &SlurmStatusArgs) -> Result<(), DriveError> {
    let text = slurm::status(&args.dir, args.preview.as_deref(), args.exposure)?;
    print!("{text}");
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use clap::CommandFactory;

    fn passed(args: &[&str]) -> Result<Vec<String>, DriveError> {
        let argv = ["ppm-drive", "slurm", "s.xml", "-n", "8", "--tasks", "2"];
        let m = crate::cli::Cli::command()
            .try_get_matches_from(argv.iter().chain(args))
            .unwrap();
        passed_on(m.subcommand_matches("slurm").unwrap())
    }

    /// Exactly the render options given reach the tasks, in `--name=value`
    /// form, paths absolute; slurm's own options, the outputs (the merge
    /// job's) and the defaults do not.
    #[test]
    fn only_the_given_render_options_are_passed_on() {
        let got = passed(&[
            "-b",
            "mitsuba",
            "-m",
            "1e3",
            "-D",
            "res=32",
            "--define",
            "spp=2",
            "-o",
            "x.exr",
            "--seed",
            "7",
            "--kernel",
            "gaussian",
            "--mitsuba-venv",
            "venv",
            "--partition",
            "p",
            "--preview",
            "x.png",
            "--iteration-timeout",
            "10m",
        ])
        .unwrap();
        let venv = std::path::absolute("venv").unwrap();
        assert_eq!(
            got,
            [
                "--backend=mitsuba".to_string(),
                "--photons=1e3".into(),
                "--seed=7".into(),
                "--kernel=gaussian".into(),
                "--define=res=32".into(),
                "--define=spp=2".into(),
                format!("--mitsuba-venv={}", venv.display()),
                "--iteration-timeout=10m".into(),
            ]
        );
        assert_eq!(passed(&[]).unwrap(), Vec::<String>::new());
        assert_eq!(
            passed(&["--povray-arg", "+Q9", "-r", "-0.5"]).unwrap(),
            ["--radius=-0.5", "--povray-arg=+Q9"]
        );
    }

    #[test]
    fn options_slurm_sets_itself_are_refused_with_the_reason() {
        for (args, want) in [
            (
                &["--range", "1..2"][..],
                "--range cannot be used with slurm",
            ),
            (&["--partial", "p.ppmacc"], "its --partial file"),
            (&["--checkpoint", "c", "--resume"], "re-run a failed task"),
            (&["--report", "r.json"], "DIR/reports/task-K.json"),
        ] {
            let e = passed(args).unwrap_err().to_string();
            assert!(e.contains(want), "{args:?}: {e}");
        }
    }
}
