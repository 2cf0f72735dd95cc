//! The command line. Flags are parsed with clap here and nowhere else, and
//! turned once into the validated configurations the library consumes
//! ([`RenderConfig`], [`schedule::Table`], the merge's [`Outputs`]); nothing
//! downstream re-reads flags. What the commands print is made next to what
//! it describes (`run::report::summary`, `schedule::Table`,
//! `merge::summary`, `doctor`); here it is only passed to stdout or stderr.

use crate::backend::BackendChoice;
use crate::backend::mitsuba::{self, MitsubaOptions};
use crate::error::{DriveError, input};
use crate::kernel::Kernel;
use crate::run::budget::{AtDeadline, Stop, SystemClock, parse_duration};
use crate::run::config::{self, CheckpointConfig, Outputs, RenderConfig};
use crate::run::{self, RunEnv};
use crate::schedule::{self, Dim, TableFormat};
use crate::{doctor, merge};
use clap::{Args, Parser, Subcommand, ValueEnum};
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
    /// Say which backends can run here, and how to install the missing ones.
    Doctor,
    /// Install what a backend needs: `setup mitsuba` creates (or updates) the
    /// Python virtual environment with the pinned Mitsuba 3 and Dr.Jit.
    Setup(SetupArgs),
    /// Make a POV-Ray photon scene of your own render with --backend povray:
    /// adds the include, moves its photons settings, shifts its camera,
    /// wraps its targets; lists what it could not.
    PovrayWrap(PovrayWrapArgs),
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

#[derive(Args, Debug)]
#[command(after_help = "Examples:
  ppm-drive render scene.xml --radius 0.05 -n 100 --preview out.png
  ppm-drive render examples/cornell-caustic/scene.pov \\
      --radius 0.05 --photons 1e5 -n 50
  ppm-drive setup mitsuba
  ppm-drive render examples/mitsuba-materials/scene.xml \\
      --backend mitsuba -n 64
  ppm-drive render scene.pov --backend command --radius 0.1 --time 10m \\
      --command 'myrenderer {scene} -r {radius} -s {seed} -o {output}'
  ppm-drive render scene.xml --radius 0.05 -n 1000 \\
      --range 101..200 --partial part-2.ppmacc")]
pub struct RenderArgs {
    /// Scene file, passed to the backend.
    pub scene: PathBuf,
    /// Renderer: builtin, command, povray or mitsuba. povray renders a
    /// POV-Ray 3.7 scene that includes ppm.inc (adapters/povray) at
    /// --size (default 256x256); mitsuba renders a Mitsuba 3 XML scene with
    /// Mitsuba's own loader and a photon-mapping integrator (after
    /// `ppm-drive setup mitsuba`); `ppm-drive doctor` says what is installed.
    /// [default: povray for a .pov scene, else builtin]
    #[arg(long, short = 'b', value_name = "NAME")]
    pub backend: Option<String>,
    /// Command template for --backend command. Placeholders: {scene} {radius}
    /// {radius3} {seed} {seed32} {iteration} {photons} {kernel} {output}
    /// {width} {height}; the program must write an EXR to {output}.
    #[arg(long, value_name = "TEMPLATE")]
    pub command: Option<String>,
    /// Number of iterations N, e.g. 100 or 1e4 [default: 20 when --time is
    /// not given].
    #[arg(long, short = 'n', conflicts_with = "time", value_parser = parse_count)]
    pub iterations: Option<u64>,
    /// Time budget instead of a count, e.g. 90s, 10m, 1h30m: iterations start
    /// while time is not up (Fig. 3).
    #[arg(long, short = 't', value_name = "DURATION")]
    pub time: Option<String>,
    /// With --time: let iterations running at the deadline finish (and count),
    /// or drop them.
    #[arg(long, value_enum, default_value = "finish")]
    pub at_deadline: DeadlineArg,
    /// Radius reduction parameter, 0 < alpha < 1 (Eq. 15). Smaller shrinks
    /// the radius faster (less bias, more noise); 2/3 is MSE-optimal on
    /// surfaces.
    #[arg(
        long,
        short = 'a',
        default_value_t = 0.7,
        allow_negative_numbers = true
    )]
    pub alpha: f64,
    /// Global reference radius r1 in scene units (the radius of iteration 1).
    #[arg(long, short = 'r', allow_negative_numbers = true)]
    pub radius: Option<f64>,
    /// Reference radius for volume photons (Eq. 20) [default: --radius].
    #[arg(long, allow_negative_numbers = true)]
    pub radius3: Option<f64>,
    /// Photons emitted per iteration [default: 1000000 for the built-in
    /// renderer and mitsuba, 100000 for the others]. With povray: the
    /// photons each light shoots at each PPM_Target.
    #[arg(long, short = 'm', value_parser = parse_count)]
    pub photons: Option<u64>,
    /// Master seed; iteration i uses SplitMix64(seed, i).
    #[arg(long, short = 's', default_value_t = 0)]
    pub seed: u64,
    /// Density-estimation kernel: box, gaussian, epanechnikov, biweight.
    #[arg(long, default_value = "box")]
    pub kernel: Kernel,
    /// Iterations in flight at once [default: one per core for --backend
    /// command, two per core for povray (single-threaded processes whose
    /// start-up mostly waits), 1 for the built-in renderer and for mitsuba
    /// (one worker), which are parallel inside]. Each process gets
    /// cores / jobs threads.
    #[arg(long, short = 'j')]
    pub jobs: Option<usize>,
    /// Scene parameter for backends that take them (repeatable): a Mitsuba
    /// scene's <default name=...>, or a POV-Ray #declare.
    #[arg(short = 'D', long = "define", value_name = "NAME=VALUE")]
    pub defines: Vec<String>,
    /// Required image size WxH; other sizes fail the iteration.
    #[arg(long, value_name = "WxH")]
    pub size: Option<String>,
    /// The averaged image, 32-bit float EXR [default: ppm-drive.exr].
    #[arg(long, short = 'o')]
    pub output: Option<PathBuf>,
    #[command(flatten)]
    pub extra: ExtraImages,
    /// Write a JSON report: parameters, every iteration, totals.
    #[arg(long, value_name = "JSON")]
    pub report: Option<PathBuf>,
    /// Save the accumulator and run state in DIR, atomically, as the run goes.
    #[arg(long, value_name = "DIR")]
    pub checkpoint: Option<PathBuf>,
    /// Checkpoint after this many newly averaged iterations.
    #[arg(long, default_value_t = 10, value_name = "K")]
    pub checkpoint_every: u64,
    /// ...or after this much time since the last checkpoint.
    #[arg(long, default_value = "60s", value_name = "DURATION")]
    pub checkpoint_interval: String,
    /// Continue the run saved in --checkpoint DIR.
    #[arg(long, requires = "checkpoint")]
    pub resume: bool,
    /// Render only iterations A..B (inclusive) of the run, for distributed
    /// rendering; needs --partial.
    #[arg(long, value_name = "A..B")]
    pub range: Option<String>,
    /// Write the exact f64 accumulator of this (partial) run, for merge.
    #[arg(long, value_name = "FILE")]
    pub partial: Option<PathBuf>,
    /// Stream every iteration's record (index, seed, radius, seconds,
    /// status, reason) to FILE, one JSON object per line, appended on a
    /// resume (the report keeps only the last 256).
    #[arg(long, value_name = "FILE.jsonl")]
    pub records: Option<PathBuf>,
    #[command(flatten)]
    pub mitsuba: MitsubaArgs,
    /// With --backend povray: POV-Ray's `clock` for this render (+K), to
    /// render one frame of an animated scene.
    #[arg(long, value_name = "CLOCK", allow_negative_numbers = true)]
    pub povray_clock: Option<f64>,
    /// With --backend povray: a POV-Ray option passed on as it is, e.g.
    /// --povray-arg +Q9 (repeatable; not the ones ppm-drive sets).
    #[arg(long, value_name = "OPTION", allow_hyphen_values = true)]
    pub povray_arg: Vec<String>,
    /// Kill and fail an iteration that runs longer than this.
    #[arg(long, value_name = "DURATION")]
    pub iteration_timeout: Option<String>,
    /// Stop the run after this many iterations fail in a row.
    #[arg(long, default_value_t = 5, value_name = "K")]
    pub max_failures: u64,
    /// No progress bar and no summary.
    #[arg(long, short = 'q')]
    pub quiet: bool,
}

/// The options of `--backend mitsuba`.
#[derive(Args, Debug)]
pub struct MitsubaArgs {
    /// Mitsuba variant [default: llvm_ad_rgb, or scalar_rgb with a warning
    /// when no LLVM library is found]; cuda_ad_rgb on an NVIDIA GPU.
    #[arg(long, value_name = "VARIANT")]
    pub mitsuba_variant: Option<String>,
    /// The virtual environment made by `ppm-drive setup mitsuba` [default:
    /// $PPM_DRIVE_MITSUBA_VENV, else $XDG_DATA_HOME/ppm-drive/mitsuba-venv,
    /// else ~/.local/share/ppm-drive/mitsuba-venv].
    #[arg(long, value_name = "DIR")]
    pub mitsuba_venv: Option<PathBuf>,
    /// Your own Mitsuba integrator module: imported by the worker, it must
    /// call mi.register_integrator(TYPE, ...), and TYPE gets the properties
    /// radius, seed, photons and iteration (see adapters/mitsuba/example_plugin.py).
    #[arg(long, value_name = "FILE.py", requires = "mitsuba_integrator")]
    pub mitsuba_plugin: Option<PathBuf>,
    /// The integrator type that --mitsuba-plugin registers.
    #[arg(long, value_name = "TYPE", requires = "mitsuba_plugin")]
    pub mitsuba_integrator: Option<String>,
}

impl MitsubaArgs {
    fn options(&self) -> MitsubaOptions {
        MitsubaOptions {
            variant: self.mitsuba_variant.clone(),
            venv: self.mitsuba_venv.clone(),
            plugin: self
                .mitsuba_plugin
                .clone()
                .zip(self.mitsuba_integrator.clone()),
        }
    }

    fn given(&self) -> bool {
        self.mitsuba_variant.is_some()
            || self.mitsuba_venv.is_some()
            || self.mitsuba_plugin.is_some()
    }
}

/// Images written next to the averaged EXR, by `render` and `merge` alike.
#[derive(Args, Debug)]
pub struct ExtraImages {
    /// Also write a tonemapped sRGB PNG preview.
    #[arg(long, value_name = "PNG")]
    pub preview: Option<PathBuf>,
    /// Exposure of the preview in stops.
    #[arg(long, default_value_t = 0.0, allow_negative_numbers = true)]
    pub exposure: f32,
    /// Also write the per-pixel standard error of the mean as an EXR.
    #[arg(long, value_name = "EXR")]
    pub std_error: Option<PathBuf>,
}

#[derive(Clone, Copy, Debug, ValueEnum)]
pub enum DeadlineArg {
    Finish,
    Drop,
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
}

/// A count: digits (with optional `_` separators) or scientific notation
/// that names a whole number, such as `1e6` or `2.5e3`.
fn parse_count(text: &str) -> Result<u64, String> {
    let t = text.trim().replace('_', "");
    if let Ok(n) = t.parse::<u64>() {
        return Ok(n);
    }
    match t.parse::<f64>() {
        Ok(v) if v >= 0.0 && v.fract() == 0.0 && v <= 2f64.powi(53) => Ok(v as u64),
        Ok(_) => Err(format!("'{text}' is not a whole number from 0 to 2^53")),
        Err(_) => Err(format!("'{text}' is not a number (write e.g. 1000 or 1e6)")),
    }
}

impl ExtraImages {
    /// The outputs of a command that writes `image` and these companions.
    fn outputs(
        &self,
        image: Option<PathBuf>,
        report: Option<PathBuf>,
        partial: Option<PathBuf>,
    ) -> Outputs {
        Outputs {
            image,
            preview: self.preview.clone(),
            exposure: self.exposure,
            std_error: self.std_error.clone(),
            report,
            partial,
            records: None,
        }
    }
}

impl RenderArgs {
    /// Turns the flags into a validated configuration.
    pub fn to_config(&self) -> Result<RenderConfig, DriveError> {
        let name = self.backend.clone().unwrap_or_else(|| {
            let pov = self
                .scene
                .extension()
                .is_some_and(|e| e.eq_ignore_ascii_case("pov"));
            (if pov { "povray" } else { "builtin" }).to_string()
        });
        let mut backend = BackendChoice::parse(&name, self.command.as_deref()).map_err(input)?;
        let povray_given = self.povray_clock.is_some() || !self.povray_arg.is_empty();
        if povray_given && !matches!(backend, BackendChoice::Povray(_)) {
            return Err(input(format!(
                "--povray-clock and --povray-arg are only used with --backend povray, not with --backend {name}"
            )));
        }
        match &mut backend {
            BackendChoice::Povray(options) => {
                options.clock = self.povray_clock;
                options.args = self.povray_arg.clone();
            }
            BackendChoice::Mitsuba(options) => *options = self.mitsuba.options(),
            _ if self.mitsuba.given() => {
                return Err(input(format!(
                    "the --mitsuba-* options are only used with --backend mitsuba, not with --backend {name}"
                )));
            }
            _ => {}
        }
        let duration =
            |flag: &str, t: &str| parse_duration(t).map_err(|e| input(format!("{flag}: {e}")));
        let stop = match (&self.time, self.iterations) {
            (Some(t), _) => Stop::Time(duration("--time", t)?),
            (None, n) => Stop::Iterations(n.unwrap_or(20)),
        };
        let range = self.range.as_deref().map(config::parse_range).transpose()?;
        let image = match (&self.output, &self.partial) {
            (Some(o), _) => Some(o.clone()),
            (None, Some(_)) => None,
            (None, None) => Some(PathBuf::from("ppm-drive.exr")),
        };
        let cfg = RenderConfig {
            scene: self.scene.clone(),
            backend,
            alpha: self.alpha,
            radius: self.radius,
            radius3: self.radius3,
            photons: self.photons,
            seed: self.seed,
            kernel: self.kernel,
            defines: self
                .defines
                .iter()
                .map(|d| config::parse_define(d))
                .collect::<Result<_, _>>()?,
            size: self.size.as_deref().map(config::parse_size).transpose()?,
            jobs: self.jobs,
            stop,
            at_deadline: match self.at_deadline {
                DeadlineArg::Finish => AtDeadline::Finish,
                DeadlineArg::Drop => AtDeadline::Drop,
            },
            range,
            iteration_timeout: self
                .iteration_timeout
                .as_deref()
                .map(|t| duration("--iteration-timeout", t))
                .transpose()?,
            max_consecutive_failures: self.max_failures.max(1),
            outputs: Outputs {
                records: self.records.clone(),
                ..self
                    .extra
                    .outputs(image, self.report.clone(), self.partial.clone())
            },
            checkpoint: match &self.checkpoint {
                Some(dir) => Some(CheckpointConfig {
                    dir: dir.clone(),
                    every_iterations: self.checkpoint_every.max(1),
                    every: duration("--checkpoint-interval", &self.checkpoint_interval)?,
                }),
                None => None,
            },
            resume: self.resume,
            quiet: self.quiet,
        };
        cfg.validate()?;
        Ok(cfg)
    }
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
    let cli = Cli::parse();
    match dispatch(cli) {
        Ok(()) => 0,
        Err(e) => {
            eprintln!("error: {e}");
            e.exit_code()
        }
    }
}

fn dispatch(cli: Cli) -> Result<(), DriveError> {
    match cli.command {
        Command::Render(args) => render(&args),
        Command::Schedule(args) => {
            print!("{}", args.to_table()?.text());
            Ok(())
        }
        Command::Merge(args) => {
            let outputs = args
                .extra
                .outputs(Some(args.output.clone()), None, args.partial.clone());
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
    let w = wrap::wrap(&text, Some(wrap::Dirs { from: &from, to: &to }))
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

/// `render`: the backend, the signal handlers, the run, and its summary.
fn render(args: &RenderArgs) -> Result<(), DriveError> {
    let cfg = args.to_config()?;
    let backend = cfg
        .backend
        .create(&cfg.scene, &cfg.defines, cfg.size)
        .map_err(input)?;
    let interrupt = Arc::new(AtomicBool::new(false));
    for sig in [signal_hook::consts::SIGINT, signal_hook::consts::SIGTERM] {
        // A second signal while the first is being handled exits at once.
        signal_hook::flag::register_conditional_shutdown(sig, 130, interrupt.clone())
            .and_then(|_| signal_hook::flag::register(sig, interrupt.clone()))
            .map_err(|e| DriveError::Runtime(format!("cannot install the signal handler: {e}")))?;
    }
    let clock = SystemClock::start();
    let out = run::render(
        &cfg,
        backend.as_ref(),
        &RunEnv {
            clock: &clock,
            interrupt: &interrupt,
        },
    )?;
    if !cfg.quiet {
        eprint!("{}", run::report::summary(&cfg, &out));
    }
    Ok(())
}
