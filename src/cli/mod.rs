//! The command line. Flags are parsed with clap here and nowhere else, and
//! turned once into the validated configurations the library consumes
//! ([`RenderConfig`], [`schedule::Table`], the merge's [`Outputs`]); nothing
//! downstream re-reads flags. What the commands print is made next to what
//! it describes (`run::report::summary`, `schedule::Table`,
//! `merge::summary`, `doctor`); here it is only passed to stdout or stderr.

mod analysis;
mod render;
mod slurm;

pub use render::{ExtraImages, MitsubaArgs, RenderArgs};

use crate::backend::mitsuba;
use crate::error::{DriveError, input};
use crate::run::budget::SystemClock;
use crate::run::config;
use crate::run::{self, RunEnv};
use crate::schedule::{self, Dim, TableFormat};
use crate::{doctor, merge};
use clap::{ArgMatches, Args, CommandFactory, FromArgMatches, Parser, Subcommand, ValueEnum};
use render::parse_count;
use std::path::PathBuf;
use std::sync::Arc;
use std::sync::atomic::AtomicBool;

const ABOUT: &str =
    "Memoryless progressive photon mapping (Knaus & Zwicker 2011) around any photon mapper.

Iteration i is an ordinary photon-mapping render with the global radius
r_i^2 = r_1^2 * prod_{k<i} (k+alpha)/k / i (Eq. 16) and its own seed; the
average of N iterations converges to the exact image. ppm-drive computes the
radii and seeds, runs a backend for each iteration (in parallel, in any order,
on many machines), and averages the images in constant memory.";

#[derive(Parser, Debug)]
#[command(name = "ppm-drive", version, about = "Memoryless progressive photon mapping driver", long_about = ABOUT)]
pub struct Cli {
    #[command(subcommand)]
    pub command: Command,
}

#[derive(Subcommand, Debug)]
pub enum Command {
    /// Render a scene: run the backend once per iteration and average.
    Render(Box<RenderArgs>),
    /// Print the radius schedule and the convergence it predicts (paper Fig. 2).
    Schedule(ScheduleArgs),
    /// Combine partial accumulators (--partial) of one distributed run.
    Merge(MergeArgs),
    /// Render as a Slurm job array: write (and with --submit, submit) the
    /// array of --range blocks and the merge job that depends on it.
    Slurm(Box<slurm::SlurmArgs>),
    /// The tasks of a `slurm` run (done, running, failed) and the
    /// iterations averaged so far, with a preview of the current average.
    SlurmStatus(slurm::SlurmStatusArgs),
    /// Say which backends can run here, and how to install the missing ones.
    Doctor,
    /// Install what a backend needs: `setup mitsuba` creates (or updates) the
    /// Python virtual environment with the pinned Mitsuba 3 and Dr.Jit.
    Setup(SetupArgs),
    /// Make a POV-Ray photon scene of your own render with --backend povray:
    /// adds the include, moves its photons settings, shifts its camera,
    /// wraps its targets; lists what it could not.
    PovrayWrap(PovrayWrapArgs),
    /// Measure image A against a reference B: RMSE, relative MSE, mean
    /// ratio, largest error and where it is.
    Compare(analysis::CompareArgs),
    /// Error against time: render configurations (backends x alpha x
    /// photons) against a reference; CSV, log-log plot and summary.
    Bench(Box<analysis::BenchArgs>),
    /// Paper Fig. 4: the variance and expected error of the average at
    /// chosen pixels over independent runs, against Eqs. 13 and 18.
    Convergence(Box<analysis::ConvergenceArgs>),
    /// Demonstrations for teaching: `demo memoryless SCENE`.
    Demo(Box<analysis::DemoArgs>),
    /// A reference image from Mitsuba 3's own path tracer, in resumable
    /// passes, with its noise estimate.
    Reference(Box<analysis::ReferenceArgs>),
}

#[derive(Args, Debug)]
#[command(after_help = "Example:
  ppm-drive povray-wrap glassthing.pov -o glassthing-ppm.pov
  ppm-drive render glassthing-ppm.pov --radius 0.05 --photons 1e5 -n 16

It adds #include \"ppm.inc\" (with PPM_Jitter, PPM_MaxTraceLevel, PPM_AdcBailout,
PPM_Autostop, PPM_Media for what the scene's global photons block set, which
it removes), PPM_Shift(...) in a perspective camera, photon flags to the
lights when none has any, and PPM_Target(...) around each top-level object
whose photons block says target. Strings naming files next to SCENE become
absolute when OUTPUT is elsewhere. Exit 0 when all was wrapped, 3 when the
output was written but something is listed as not wrapped.")]
pub struct PovrayWrapArgs {
    /// The POV-Ray scene to wrap (it is not changed).
    pub scene: PathBuf,
    /// Where to write the wrapped scene (not the scene itself).
    #[arg(long, short = 'o', value_name = "FILE")]
    pub output: PathBuf,
}

#[derive(Args, Debug)]
pub struct SetupArgs {
    /// What to set up (only `mitsuba` needs it).
    #[arg(value_enum)]
    pub what: SetupTarget,
    /// The virtual environment to create or update [default:
    /// $PPM_DRIVE_MITSUBA_VENV, else $XDG_DATA_HOME/ppm-drive/mitsuba-venv,
    /// else ~/.local/share/ppm-drive/mitsuba-venv]. It needs python3 with
    /// its venv module and access to PyPI; Debian's libllvm19 makes the
    /// fast llvm_ad_rgb variant work.
    #[arg(long, value_name = "DIR")]
    pub venv: Option<PathBuf>,
}

#[derive(Clone, Copy, Debug, ValueEnum)]
pub enum SetupTarget {
    Mitsuba,
}

#[derive(Clone, Copy, Debug, ValueEnum)]
pub enum Format {
    Table,
    Csv,
    Json,
}

#[derive(Args, Debug)]
pub struct ScheduleArgs {
    /// Radius reduction parameter, 0 < alpha < 1 (2/3 is MSE-optimal).
    #[arg(
        long,
        short = 'a',
        default_value_t = 0.7,
        allow_negative_numbers = true
    )]
    pub alpha: f64,
    /// Reference radius r1.
    #[arg(
        long,
        short = 'r',
        default_value_t = 1.0,
        allow_negative_numbers = true
    )]
    pub radius: f64,
    /// Number of iterations N, e.g. 1000 or 1e15 (up to 2^53).
    #[arg(long, short = 'n', value_parser = parse_count)]
    pub iterations: u64,
    /// 2 for surface photon maps (r^2 schedule), 3 for volumes (r^3, Eq. 20).
    #[arg(long, default_value_t = 2, value_parser = clap::value_parser!(u8).range(2..=3))]
    pub dim: u8,
    /// Output format.
    #[arg(long, value_enum, default_value = "table")]
    pub format: Format,
    /// Print every iteration (default: all up to 100, then 1-2-5 steps).
    #[arg(long)]
    pub all: bool,
}

#[derive(Args, Debug)]
pub struct MergeArgs {
    /// Partial accumulator files written by `render --range A..B --partial FILE`.
    #[arg(required = true)]
    pub parts: Vec<PathBuf>,
    /// The merged average, 32-bit float EXR.
    #[arg(long, short = 'o')]
    pub output: PathBuf,
    #[command(flatten)]
    pub extra: ExtraImages,
    /// Also write the merged accumulator (for merging again later).
    #[arg(long, value_name = "FILE")]
    pub partial: Option<PathBuf>,
    /// Fail (exit 2) if some iterations of the run are missing.
    #[arg(long)]
    pub complete: bool,
    /// Also write a JSON report of the merged run: the parts, the run's
    /// identity, the iterations averaged, failed and missing.
    #[arg(long, value_name = "FILE")]
    pub report: Option<PathBuf>,
}

impl ScheduleArgs {
    /// Turns the flags into the table to print, refusing what it cannot show.
    pub fn to_table(&self) -> Result<schedule::Table, DriveError> {
        config::check_alpha(self.alpha)?;
        config::check_radius("--radius", self.radius)?;
        if self.iterations == 0 || self.iterations >= schedule::MAX_INDEX {
            return Err(input(format!(
                "--iterations must be between 1 and 2^53 (got {})",
                self.iterations
            )));
        }
        if self.all && self.iterations > 1_000_000 {
            return Err(input(
                "--all prints one line per iteration; use it with at most 1000000 iterations",
            ));
        }
        Ok(schedule::Table {
            alpha: self.alpha,
            radius: self.radius,
            dim: if self.dim == 3 {
                Dim::Volume
            } else {
                Dim::Surface
            },
            iterations: self.iterations,
            all: self.all,
            format: match self.format {
                Format::Table => TableFormat::Table,
                Format::Csv => TableFormat::Csv,
                Format::Json => TableFormat::Json,
            },
        })
    }
}

/// Runs the CLI and returns the process exit code.
pub fn main() -> i32 {
    crate::os::keep_freed_memory();
    let matches = Cli::command().get_matches();
    let cli = Cli::from_arg_matches(&matches).unwrap_or_else(|e| e.exit());
    match dispatch(cli, &matches) {
        Ok(()) => 0,
        Err(e) => {
            eprintln!("error: {e}");
            e.exit_code()
        }
    }
}

fn dispatch(cli: Cli, matches: &ArgMatches) -> Result<(), DriveError> {
    match cli.command {
        Command::Slurm(args) => {
            let m = matches
                .subcommand_matches("slurm")
                .expect("the slurm command has its matches");
            slurm::run(&args, m)
        }
        Command::SlurmStatus(args) => slurm::status(&args),
        Command::Render(args) => render(&args),
        Command::Schedule(args) => {
            print!("{}", args.to_table()?.text());
            Ok(())
        }
        Command::Merge(args) => {
            let outputs = args.extra.outputs(
                Some(args.output.clone()),
                args.report.clone(),
                args.partial.clone(),
            );
            merge::merge_and_write(&args.parts, &outputs, args.complete)
        }
        Command::Doctor => {
            print!("{}", doctor::doctor());
            Ok(())
        }
        Command::Setup(args) => {
            let venv = args
                .venv
                .clone()
                .unwrap_or_else(mitsuba::venv::default_venv);
            mitsuba::venv::setup(&venv, &mut std::io::stderr()).map_err(DriveError::Runtime)
        }
        Command::PovrayWrap(args) => povray_wrap(&args),
        Command::Compare(args) => analysis::run_compare(&args),
        Command::Demo(args) => {
            let d = args.to_demo()?;
            let interrupt = interrupt_flag()?;
            let ways = crate::analysis::demo::demo(&d, &interrupt)?;
            eprintln!(
                "demo memoryless: {} ways of averaging {} iterations; wrote {}",
                ways.len(),
                d.iterations,
                ["memoryless.md", "radius.png", "average.png"]
                    .map(|f| d.out.join(f).display().to_string())
                    .join(", ")
            );
            Ok(())
        }
        Command::Convergence(args) => {
            let c = args.to_convergence()?;
            let interrupt = interrupt_flag()?;
            let report = crate::analysis::convergence::convergence(&c, &interrupt)?;
            match args.format {
                analysis::TextOrJson::Text => print!("{}", report.text()),
                analysis::TextOrJson::Json => println!(
                    "{}",
                    serde_json::to_string_pretty(&report).expect("a report serialises")
                ),
            }
            eprintln!(
                "convergence: wrote {}, {}",
                c.out.join("convergence.csv").display(),
                c.out.join("convergence.png").display()
            );
            Ok(())
        }
        Command::Reference(args) => analysis::run_reference(&args),
        Command::Bench(args) => {
            let b = args.to_bench()?;
            let interrupt = interrupt_flag()?;
            let rows = crate::analysis::bench::bench(&b, &interrupt)?;
            eprintln!(
                "bench: {} measurements of {} configurations; wrote {}",
                rows.len(),
                b.configs.len(),
                ["bench.csv", "error-vs-time.png", "summary.md"]
                    .map(|f| b.out.join(f).display().to_string())
                    .join(", ")
            );
            Ok(())
        }
    }
}

/// `povray-wrap`: wraps the scene, writes it atomically, says what it did.
fn povray_wrap(args: &PovrayWrapArgs) -> Result<(), DriveError> {
    use crate::backend::povray::wrap;
    use crate::fsutil::{check_writable, file_key, write_bytes_atomic};
    let (scene, out) = (&args.scene, &args.output);
    if file_key(scene) == file_key(out) {
        return Err(input(format!(
            "-o {} is the scene itself: name another file (the scene is not changed)",
            out.display()
        )));
    }
    check_writable(out).map_err(|e| input(format!("-o {}: {e}", out.display())))?;
    let text = std::fs::read_to_string(scene)
        .map_err(|e| input(format!("cannot read scene {}: {e}", scene.display())))?;
    let dir = |p: &std::path::Path| match p.parent() {
        Some(d) if !d.as_os_str().is_empty() => d.to_path_buf(),
        _ => PathBuf::from("."),
    };
    let (from, to) = (dir(scene), dir(out));
    let w = wrap::wrap(
        &text,
        Some(wrap::Dirs {
            from: &from,
            to: &to,
        }),
    )
    .map_err(|e| input(format!("{}: {e}", scene.display())))?;
    write_bytes_atomic(out, w.text.as_bytes())
        .map_err(|e| DriveError::Runtime(format!("cannot write {}: {e}", out.display())))?;
    eprintln!("{} -> {}:", scene.display(), out.display());
    for n in &w.done {
        eprintln!("  {n}");
    }
    if w.left.is_empty() {
        return Ok(());
    }
    eprintln!("not wrapped ({}), edit by hand:", w.left.len());
    for n in &w.left {
        eprintln!("  {n}");
    }
    Err(DriveError::Incomplete(format!(
        "{} written, but {} not wrapped (listed above)",
        out.display(),
        merge::plural(w.left.len() as u64, "part")
    )))
}

/// A flag that SIGINT and SIGTERM raise; a second signal while the first
/// is being handled exits at once.
fn interrupt_flag() -> Result<Arc<AtomicBool>, DriveError> {
    let interrupt = Arc::new(AtomicBool::new(false));
    for sig in [signal_hook::consts::SIGINT, signal_hook::consts::SIGTERM] {
        signal_hook::flag::register_conditional_shutdown(sig, 130, interrupt.clone())
            .and_then(|_| signal_hook::flag::register(sig, interrupt.clone()))
            .map_err(|e| DriveError::Runtime(format!("cannot install the signal handler: {e}")))?;
    }
    Ok(interrupt)
}

/// `render`: the backend, the signal handlers, the run, and its summary.
fn render(args: &RenderArgs) -> Result<(), DriveError> {
    let cfg = args.to_config()?;
    let backend = cfg
        .backend
        .create(&cfg.scene, &cfg.defines, cfg.size)
        .map_err(input)?;
    let interrupt = interrupt_flag()?;
    let clock = SystemClock::start();
    let out = run::render(
        &cfg,
        backend.as_ref(),
        &RunEnv {
            clock: &clock,
            interrupt: &interrupt,
            observe: None,
        },
    )?;
    if !cfg.quiet {
        eprint!("{}", run::report::summary(&cfg, &out));
    }
    Ok(())
}
