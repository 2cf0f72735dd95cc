//! The flags of the measuring commands: `compare`, `bench`, `convergence`,
//! `demo` and `reference`.

use super::render::{RendererArgs, parse_count, parse_photons, stop};
use crate::analysis::bench::{self, Bench};
use crate::analysis::compare::{self, Selection};
use crate::analysis::convergence::Convergence;
use crate::analysis::demo::Demo;
use crate::analysis::reference::{self, DEFAULT_PASS_SPP, Reference};
use crate::backend::builtin::{RadiusMode, Sampler};
use crate::backend::mitsuba::venv;
use crate::error::{DriveError, input};
use crate::image::{exr_shape, read_exr};
use crate::run::config::PhotonCount;
use clap::{Args, ValueEnum};
use std::path::PathBuf;

#[derive(Clone, Copy, Debug, ValueEnum)]
pub enum TextOrJson {
    Text,
    Json,
}

#[derive(Args, Debug)]
#[command(
    after_help = "Measures (over the selected pixels, per channel and over R, G and B):
  rmse           sqrt(mean((a - b)^2))
  rel_mse        mean((a - b)^2 / (b^2 + 0.01)): relative MSE, the epsilon 1e-2
                 keeping black reference pixels from dominating
  mean_ratio     mean(a) / mean(b)
  max_abs_error  max |a - b|, and the pixel (x, y) where it is

Example:
  ppm-drive compare out.exr tests/data/references/cornell-caustic.exr --mask-above 10"
)]
pub struct CompareArgs {
    /// The image to measure.
    pub a: PathBuf,
    /// The reference it is measured against.
    pub b: PathBuf,
    /// Only the rectangle x,y,width,height (pixels from the top left).
    #[arg(long, value_name = "x,y,w,h")]
    pub region: Option<String>,
    /// Leave out pixels where B has a channel above V (lights seen directly).
    #[arg(long, value_name = "V")]
    pub mask_above: Option<f64>,
    #[arg(long, value_enum, default_value = "text")]
    pub format: TextOrJson,
}

/// Four whole numbers `x,y,w,h`.
fn parse_region(text: &str) -> Result<(usize, usize, usize, usize), DriveError> {
    let v: Vec<usize> = text
        .split(',')
        .map(|p| p.trim().parse::<usize>())
        .collect::<Result<_, _>>()
        .map_err(|_| input(format!("--region {text}: write four whole numbers x,y,w,h")))?;
    match v[..] {
        [x, y, w, h] => Ok((x, y, w, h)),
        _ => Err(input(format!(
            "--region {text}: write four whole numbers x,y,w,h"
        ))),
    }
}

/// `compare`: checks that the two images have one shape, then measures.
pub fn run_compare(args: &CompareArgs) -> Result<(), DriveError> {
    let (ca, sa) = exr_shape(&args.a).map_err(input)?;
    let (cb, sb) = exr_shape(&args.b).map_err(input)?;
    if (&ca, sa) != (&cb, sb) {
        return Err(input(format!(
            "{} is {}x{} with channels {}, {} is {}x{} with channels {}: compare needs one size and one channel set",
            args.a.display(),
            sa.0,
            sa.1,
            ca.join(","),
            args.b.display(),
            sb.0,
            sb.1,
            cb.join(",")
        )));
    }
    if let Some(v) = args.mask_above
        && !v.is_finite()
    {
        return Err(input(format!("--mask-above {v} is not a finite number")));
    }
    let sel = Selection {
        region: args.region.as_deref().map(parse_region).transpose()?,
        mask_above: args.mask_above,
    };
    let a = read_exr(&args.a, None).map_err(input)?;
    let b = read_exr(&args.b, None).map_err(input)?;
    let c = compare::compare(&a, &b, &sel).map_err(input)?;
    print!(
        "{}",
        match args.format {
            TextOrJson::Text => c.text(),
            TextOrJson::Json => c.json(),
        }
    );
    Ok(())
}

#[derive(Args, Debug)]
#[command(
    after_help = "Each configuration (every backend x alpha x photons given) is rendered
--runs times, run k with master seed --seed + k - 1. After every averaged
iteration the error of the average against --reference is measured from the
accumulator (no image kept), with the wall and CPU seconds so far (CPU of
the whole process tree: fair across in-process and subprocess backends on a
loaded machine). Writes DIR/bench.csv, DIR/error-vs-time.png (relative MSE
against CPU seconds, log-log) and DIR/summary.md (CPU time to reach error
levels, error at given times, ratios against the fastest; with --runs > 1
the final error split into variance and bias, paper Fig. 4). The files are
rewritten after every run, so an interrupted bench keeps its finished runs.

Example:
  ppm-drive bench examples/cornell-caustic/scene.xml -D res=128 \\
      --reference tests/data/references/cornell-caustic.exr \\
      --alpha 0.5,0.7 --photons 1e5,1e6 --time 20s --runs 3 --out bench-cornell"
)]
pub struct BenchArgs {
    /// Scene file, passed to each backend.
    pub scene: PathBuf,
    /// The reference image (e.g. from `ppm-drive reference`), of the size
    /// the scene renders.
    #[arg(long, value_name = "EXR")]
    pub reference: PathBuf,
    /// Backends to compare, comma-separated [default: povray for a .pov
    /// scene, else builtin]. NAME:D=V:D=V adds scene parameters for that
    /// backend alone, e.g. mitsuba-path:spp=16 (16 samples per pass).
    #[arg(long, short = 'b', value_delimiter = ',', value_name = "LIST")]
    pub backend: Vec<String>,
    /// Values of alpha to compare, comma-separated.
    #[arg(
        long,
        short = 'a',
        value_delimiter = ',',
        default_value = "0.7",
        value_name = "LIST"
    )]
    pub alpha: Vec<f64>,
    /// Photons per iteration to compare, comma-separated: counts, or auto
    /// (render's --photons auto: a pilot chooses) [default: each backend's].
    #[arg(long, short = 'm', value_delimiter = ',', value_parser = parse_photons, value_name = "LIST")]
    pub photons: Vec<PhotonCount>,
    /// Eye samplers of the built-in backend to compare, comma-separated
    /// (independent, sobol) [default: --sampler's].
    #[arg(
        long,
        value_delimiter = ',',
        value_enum,
        value_name = "LIST",
        conflicts_with = "sampler"
    )]
    pub samplers: Vec<Sampler>,
    /// --split-glass values of the built-in backend to compare,
    /// comma-separated [default: --split-glass's].
    #[arg(
        long,
        value_delimiter = ',',
        value_name = "LIST",
        conflicts_with = "split_glass"
    )]
    pub splits: Vec<u32>,
    /// --boundary-rays values of the built-in backend to compare,
    /// comma-separated [default: --boundary-rays's].
    #[arg(
        long,
        value_delimiter = ',',
        value_name = "LIST",
        conflicts_with = "boundary_rays"
    )]
    pub boundaries: Vec<u32>,
    /// --emission-samples values of the built-in backend to compare,
    /// comma-separated [default: --emission-samples'].
    #[arg(
        long,
        value_delimiter = ',',
        value_name = "LIST",
        conflicts_with = "emission_samples"
    )]
    pub emissions: Vec<u32>,
    /// --radius-mode values of the built-in backend to compare,
    /// comma-separated [default: --radius-mode's].
    #[arg(
        long,
        value_delimiter = ',',
        value_enum,
        value_name = "LIST",
        conflicts_with = "radius_mode"
    )]
    pub radius_modes: Vec<RadiusMode>,
    /// Iterations per run [default: 20 when --time is not given].
    #[arg(long, short = 'n', conflicts_with = "time", value_parser = parse_count)]
    pub iterations: Option<u64>,
    /// Time budget per run, e.g. 30s or 5m.
    #[arg(long, short = 't', value_name = "DURATION")]
    pub time: Option<String>,
    /// Independent runs per configuration.
    #[arg(long, default_value_t = 1, value_parser = clap::value_parser!(u64).range(1..=1000))]
    pub runs: u64,
    /// Relative MSE levels for the time-to-error table, comma-separated
    /// [default: three between the worst first and the best final error].
    #[arg(long, value_delimiter = ',', value_name = "LIST")]
    pub levels: Vec<f64>,
    /// Leave out pixels where the reference has a channel above V (lights
    /// seen directly), as compare --mask-above does.
    #[arg(long, value_name = "V")]
    pub mask_above: Option<f64>,
    /// Where the CSV, the plot and the summary go.
    #[arg(long, default_value = "bench", value_name = "DIR")]
    pub out: PathBuf,
    #[command(flatten)]
    pub renderer: RendererArgs,
}

/// One configuration of a bench, before it is checked.
struct Entry<'a> {
    /// The backend's name (`None`: the scene's default).
    backend: Option<&'a str>,
    /// Its own `D=V` scene parameters.
    extra: &'a [String],
    alpha: f64,
    variant: &'a Variant,
    photons: Option<PhotonCount>,
}

/// One combination of the built-in backend's `--samplers`, `--splits`,
/// `--boundaries`, `--emissions` and `--radius-modes` in a bench (`None`:
/// the renderer options'), with its label suffix.
#[derive(Clone, Default)]
struct Variant {
    sampler: Option<Sampler>,
    split_glass: Option<u32>,
    boundary_rays: Option<u32>,
    emission_samples: Option<u32>,
    radius_mode: Option<RadiusMode>,
    label: String,
}

/// Every variant of `variants` times each of `values` (`None`: the
/// renderer option's, unchanged), `set` applying a value and giving its
/// label, which is added only where the list has several values.
fn expand<T: Copy>(
    variants: &mut Vec<Variant>,
    values: &[Option<T>],
    set: impl Fn(&mut Variant, T) -> String,
) {
    let mut out = Vec::with_capacity(variants.len() * values.len());
    for v in variants.iter() {
        for &value in values {
            let mut v = v.clone();
            if let Some(x) = value {
                let label = set(&mut v, x);
                if values.len() > 1 {
                    v.label += &label;
                }
            }
            out.push(v);
        }
    }
    *variants = out;
}

/// A bench list's values, or the renderer option's value if it is empty.
fn listed<T: Copy>(list: &[T], option: Option<T>) -> Vec<Option<T>> {
    if list.is_empty() {
        vec![option]
    } else {
        list.iter().map(|&v| Some(v)).collect()
    }
}

impl BenchArgs {
    /// The built-in backend's variants to compare: `--samplers` x
    /// `--splits` x `--boundaries` x `--emissions` x `--radius-modes`, labelled by what varies.
    fn builtin_variants(&self) -> Vec<Variant> {
        let r = &self.renderer;
        let mut out = vec![Variant::default()];
        expand(&mut out, &listed(&self.samplers, r.sampler), |v, s| {
            v.sampler = Some(s);
            format!(" {}", s.to_possible_value().unwrap().get_name())
        });
        expand(&mut out, &listed(&self.splits, r.split_glass), |v, n| {
            v.split_glass = Some(n);
            format!(" split={n}")
        });
        expand(
            &mut out,
            &listed(&self.boundaries, r.boundary_rays),
            |v, n| {
                v.boundary_rays = Some(n);
                format!(" boundary={n}")
            },
        );
        expand(
            &mut out,
            &listed(&self.emissions, r.emission_samples),
            |v, n| {
                v.emission_samples = Some(n);
                format!(" emission={n}")
            },
        );
        expand(
            &mut out,
            &listed(&self.radius_modes, r.radius_mode),
            |v, m| {
                v.radius_mode = Some(m);
                format!(" radius={}", m.to_possible_value().unwrap().get_name())
            },
        );
        out
    }

    /// The render configuration of `e`, checked, at the reference's `size`
    /// unless the options give one.
    fn config(
        &self,
        e: &Entry,
        stop: crate::run::budget::Stop,
        size: (usize, usize),
    ) -> Result<bench::Config, DriveError> {
        // --command belongs to the command backend among several.
        let mut renderer = self.renderer.clone();
        if e.backend.is_some_and(|b| b != "command") && self.backend.len() > 1 {
            renderer.command = None;
        }
        renderer.defines.extend(e.extra.iter().cloned());
        let v = e.variant;
        (renderer.sampler, renderer.split_glass) = (v.sampler, v.split_glass);
        renderer.boundary_rays = v.boundary_rays;
        renderer.emission_samples = v.emission_samples;
        if let Some(mode) = v.radius_mode {
            renderer.set_radius_mode(mode);
        }
        let mut render = renderer.config(&self.scene, e.backend, e.alpha, e.photons, stop)?;
        render.size = render.size.or(Some(size));
        render.quiet = true;
        render.validate()?;
        let backend = render.backend.name().to_string();
        let m_label = e.photons.map_or("default".to_string(), |m| m.to_string());
        let d: String = e.extra.iter().map(|x| format!(" {x}")).collect();
        Ok(bench::Config {
            label: format!("{backend}{d}{} a={} m={m_label}", e.variant.label, e.alpha),
            backend,
            alpha: e.alpha,
            photons: e.photons,
            render,
        })
    }

    /// The configurations and checks of a bench, before anything renders.
    pub fn to_bench(&self) -> Result<Bench, DriveError> {
        let reference = read_exr(&self.reference, None).map_err(input)?;
        if reference.data.iter().any(|v| !v.is_finite()) {
            return Err(input(format!(
                "--reference {} has values that are not finite numbers",
                self.reference.display()
            )));
        }
        if self.out.exists() && !self.out.is_dir() {
            return Err(input(format!(
                "--out {} exists and is not a directory",
                self.out.display()
            )));
        }
        if let Some(v) = self.mask_above.filter(|v| !v.is_finite()) {
            return Err(input(format!("--mask-above {v} is not a finite number")));
        }
        if let Some(l) = self.levels.iter().find(|l| !(l.is_finite() && **l > 0.0)) {
            return Err(input(format!(
                "--levels: {l} is not a positive error level"
            )));
        }
        let stop = stop(self.time.as_deref(), self.iterations)?;
        let backends: Vec<Option<&str>> = if self.backend.is_empty() {
            vec![None]
        } else {
            self.backend.iter().map(|b| Some(b.as_str())).collect()
        };
        let photons = listed(&self.photons, None);
        let variants = self.builtin_variants();
        let mut configs = Vec::new();
        for &entry in &backends {
            // NAME or NAME:D=V:D=V (defines of this backend's configurations).
            let mut parts = entry.map(|e| e.split(':'));
            let b = parts.as_mut().and_then(Iterator::next);
            let extra: Vec<String> = parts.map_or(vec![], |p| p.map(str::to_string).collect());
            let pov = self
                .scene
                .extension()
                .is_some_and(|e| e.eq_ignore_ascii_case("pov"));
            let builtin = b.map_or(!pov, |b| b == "builtin");
            // Samplers and splitting are the built-in backend's; others
            // render once.
            let none = [Variant::default()];
            let variants = if builtin { &variants[..] } else { &none[..] };
            for &alpha in &self.alpha {
                for v in variants {
                    for &m in &photons {
                        let entry = Entry {
                            backend: b,
                            extra: &extra,
                            alpha,
                            variant: v,
                            photons: m,
                        };
                        configs.push(self.config(
                            &entry,
                            stop,
                            (reference.width, reference.height),
                        )?);
                    }
                }
            }
        }
        Ok(Bench {
            scene: self.scene.clone(),
            reference_path: self.reference.clone(),
            reference,
            configs,
            runs: self.runs,
            out: self.out.clone(),
            levels: self.levels.clone(),
            mask_above: self.mask_above,
        })
    }
}

/// One configuration (backend, alpha, photons) of the commands that
/// measure a single one: `convergence` and `demo`.
#[derive(Args, Debug)]
pub struct OneConfig {
    /// Renderer [default: povray for a .pov scene, else builtin].
    #[arg(long, short = 'b', value_name = "NAME")]
    pub backend: Option<String>,
    /// Radius reduction parameter (Eq. 15).
    #[arg(
        long,
        short = 'a',
        default_value_t = 0.7,
        allow_negative_numbers = true
    )]
    pub alpha: f64,
    /// Photons per iteration [default: the backend's].
    #[arg(long, short = 'm', value_parser = parse_count)]
    pub photons: Option<u64>,
}

impl OneConfig {
    fn config(
        &self,
        renderer: &RendererArgs,
        scene: &std::path::Path,
        stop: crate::run::budget::Stop,
    ) -> Result<crate::run::config::RenderConfig, DriveError> {
        renderer.config(
            scene,
            self.backend.as_deref(),
            self.alpha,
            self.photons.map(PhotonCount::Fixed),
            stop,
        )
    }
}

#[derive(Args, Debug)]
#[command(
    after_help = "Paper Fig. 4: --runs independent runs (master seeds --seed, --seed + 1, ...)
of --iterations each, one iteration in flight per run (so the average after n
is the mean of iterations 1..n), --parallel runs at a time. After every
iteration, the mean of the running average over a WxW window around each
--pixel (clipped at the border; over R, G and B). Over the runs: the variance
of the average and, with --reference, its expected error, against Eq. 13 and
Eq. 18 anchored at n = 1. Prints the log-log slopes fitted over
n = ceil(sqrt(N))..N next to the predicted ones over the same n and the
asymptotes -alpha and alpha - 1; writes DIR/convergence.csv and
DIR/convergence.png.

Example:
  ppm-drive convergence examples/cornell-caustic/scene.xml -D res=64 \\
      --pixel 20,50 --pixel 40,30 --runs 32 -n 64 --photons 1e5 \\
      --reference ref64.exr"
)]
pub struct ConvergenceArgs {
    pub scene: PathBuf,
    /// A pixel x,y to follow (repeatable).
    #[arg(long, required = true, value_name = "x,y")]
    pub pixel: Vec<String>,
    /// Independent runs.
    #[arg(long, default_value_t = 32, value_parser = clap::value_parser!(u64).range(2..=100000))]
    pub runs: u64,
    /// Iterations per run.
    #[arg(long, short = 'n', default_value = "64", value_parser = parse_count)]
    pub iterations: u64,
    /// Window width around each pixel (odd).
    #[arg(long, default_value_t = 3)]
    pub window: usize,
    /// The exact image (or a reference far better than the runs), for the
    /// expected error; without it only the variance is measured.
    #[arg(long, value_name = "EXR")]
    pub reference: Option<PathBuf>,
    #[command(flatten)]
    pub one: OneConfig,
    /// Runs at a time [default: the cores].
    #[arg(long)]
    pub parallel: Option<usize>,
    #[arg(long, default_value = "convergence", value_name = "DIR")]
    pub out: PathBuf,
    #[arg(long, value_enum, default_value = "text")]
    pub format: TextOrJson,
    #[command(flatten)]
    pub renderer: RendererArgs,
}

/// `x,y` as two whole numbers.
fn parse_pixel(text: &str) -> Result<(usize, usize), DriveError> {
    let bad = || input(format!("--pixel {text}: write two whole numbers x,y"));
    let (x, y) = text.split_once(',').ok_or_else(bad)?;
    Ok((
        x.trim().parse().map_err(|_| bad())?,
        y.trim().parse().map_err(|_| bad())?,
    ))
}

impl ConvergenceArgs {
    pub fn to_convergence(&self) -> Result<Convergence, DriveError> {
        if self.window.is_multiple_of(2) || self.window > 63 {
            return Err(input(format!(
                "--window {} must be odd and at most 63",
                self.window
            )));
        }
        if self.iterations < 4 {
            return Err(input("--iterations must be at least 4 to fit a slope"));
        }
        let stop = crate::run::budget::Stop::Iterations(self.iterations);
        let mut render = self.one.config(&self.renderer, &self.scene, stop)?;
        render.jobs = Some(1);
        render.quiet = true;
        let reference = self
            .reference
            .as_ref()
            .map(|p| read_exr(p, None))
            .transpose()
            .map_err(input)?;
        if let Some(r) = &reference {
            render.size = render.size.or(Some((r.width, r.height)));
        }
        render.validate()?;
        let pixels: Vec<(usize, usize)> = self
            .pixel
            .iter()
            .map(|p| parse_pixel(p))
            .collect::<Result<_, _>>()?;
        if let (Some(r), Some(&(x, y))) = (
            &reference,
            pixels.iter().find(|&&(x, y)| {
                reference
                    .as_ref()
                    .is_some_and(|r| x >= r.width || y >= r.height)
            }),
        ) {
            return Err(input(format!(
                "--pixel {x},{y} is outside the {}x{} reference",
                r.width, r.height
            )));
        }
        Ok(Convergence {
            render,
            pixels,
            window: self.window,
            runs: self.runs,
            iterations: self.iterations,
            reference,
            parallel: self
                .parallel
                .unwrap_or_else(crate::run::config::cores)
                .max(1),
            out: self.out.clone(),
        })
    }
}

#[derive(Clone, Copy, Debug, ValueEnum)]
pub enum DemoKind {
    /// The iterations are independent: four schedules, one average.
    Memoryless,
}

#[derive(Args, Debug)]
#[command(
    after_help = "demo memoryless averages the same N iterations four ways: in order; one
at a time in a shuffled order (one-iteration --range runs, merged in that
order); with --jobs in flight (default 4); and as two --range halves merged.
It compares the four averages value by value, and plots the radius sequence
of Eq. 15 next to the original PPM's per-pixel update for a region of
constant photon density (Appendix G: the same sequence, no statistics kept).
Writes DIR/memoryless.md, DIR/radius.png and DIR/average.png.

Example:
  ppm-drive demo memoryless examples/cornell-caustic/scene.xml -D res=64 \\
      --photons 1e5 -n 16 --out demo"
)]
pub struct DemoArgs {
    #[arg(value_enum)]
    pub what: DemoKind,
    pub scene: PathBuf,
    /// Iterations.
    #[arg(long, short = 'n', default_value = "16", value_parser = parse_count)]
    pub iterations: u64,
    #[command(flatten)]
    pub one: OneConfig,
    #[arg(long, default_value = "demo-memoryless", value_name = "DIR")]
    pub out: PathBuf,
    #[command(flatten)]
    pub renderer: RendererArgs,
}

impl DemoArgs {
    pub fn to_demo(&self) -> Result<Demo, DriveError> {
        if !(2..=10_000).contains(&self.iterations) {
            return Err(input("demo memoryless needs from 2 to 10000 iterations"));
        }
        let stop = crate::run::budget::Stop::Iterations(self.iterations);
        let mut render = self.one.config(&self.renderer, &self.scene, stop)?;
        render.quiet = true;
        render.validate()?;
        Ok(Demo {
            jobs: self.renderer.jobs.unwrap_or(4),
            render,
            iterations: self.iterations,
            out: self.out.clone(),
        })
    }
}

#[derive(Args, Debug)]
#[command(
    after_help = "Renders SCENE with Mitsuba 3's own `path` integrator (`volpath` when a shape
bounds a medium or the sensor sits in one), in the environment that
`ppm-drive setup mitsuba` makes: a ground truth that owes nothing to photon
mapping. The scene's <integrator> is replaced (its max_depth and rr_depth are
kept), so a scene made for ppm-drive works as it is; -D fills the scene's
<default> parameters as `mitsuba -D` does.

The samples are rendered in passes of --pass-spp, pass k (from 0) with
Mitsuba seed S * 65536 + k, and averaged in f64: with the box filter that is
one render of --spp samples, and the same arguments give the same image
(another --seed gives an independent one). After every pass the average is
written to OUTPUT and the passes so far to OUTPUT.ppmacc, both atomically;
Ctrl-C (exit 130) or a crash (exit 1) keeps the finished passes, and the
same command with --resume goes on from there (the state file is removed
when the reference is complete). At the end it prints the time and the
noise: the per-pixel relative standard error estimated from the spread
between the passes.

Example:
  ppm-drive reference examples/cornell-caustic/scene.xml -D res=128 \\
      --spp 65536 --seed 1 -o tests/data/references/cornell-caustic.exr"
)]
pub struct ReferenceArgs {
    /// The Mitsuba 3 scene.
    pub scene: PathBuf,
    /// Samples per pixel in all, e.g. 65536 or 6.4e4.
    #[arg(long, value_parser = parse_count)]
    pub spp: u64,
    /// The reference, RGB 32-bit float OpenEXR.
    #[arg(long, short = 'o', value_name = "EXR")]
    pub output: PathBuf,
    /// Samples per pixel of each pass [default: 1024, or --spp if smaller].
    #[arg(long, value_parser = parse_count, value_name = "P")]
    pub pass_spp: Option<u64>,
    /// Seed S, 0 to 65535: pass k renders with Mitsuba seed S * 65536 + k.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// A scene parameter, the value of its <default name=...> (repeatable).
    #[arg(short = 'D', long = "define", value_name = "NAME=VALUE")]
    pub defines: Vec<String>,
    /// Mitsuba variant [default: llvm_ad_rgb, or scalar_rgb with a warning
    /// when no LLVM library is found].
    #[arg(long, value_name = "VARIANT")]
    pub mitsuba_variant: Option<String>,
    /// The virtual environment made by `ppm-drive setup mitsuba` [default:
    /// $PPM_DRIVE_MITSUBA_VENV, else $XDG_DATA_HOME/ppm-drive/mitsuba-venv,
    /// else ~/.local/share/ppm-drive/mitsuba-venv].
    #[arg(long, value_name = "DIR")]
    pub mitsuba_venv: Option<PathBuf>,
    /// Continue the reference saved in OUTPUT.ppmacc (the same scene, --spp,
    /// --pass-spp, --seed, -D, variant and Mitsuba).
    #[arg(long)]
    pub resume: bool,
    /// Also write an sRGB PNG preview of the average.
    #[arg(long, visible_alias = "png", value_name = "PNG")]
    pub preview: Option<PathBuf>,
}

impl ReferenceArgs {
    pub fn to_reference(&self) -> Result<Reference, DriveError> {
        let venv = match &self.mitsuba_venv {
            Some(v) => std::path::absolute(v)
                .map_err(|e| input(format!("--mitsuba-venv {}: {e}", v.display())))?,
            None => venv::default_venv(),
        };
        Ok(Reference {
            scene: self.scene.clone(),
            spp: self.spp,
            // --pass-spp above --spp is clamped (0 is left for validate).
            pass_spp: self.pass_spp.unwrap_or(DEFAULT_PASS_SPP).min(self.spp),
            seed: self.seed,
            defines: self
                .defines
                .iter()
                .map(|d| crate::run::config::parse_define(d))
                .collect::<Result<_, _>>()?,
            variant: self.mitsuba_variant.clone(),
            venv,
            output: self.output.clone(),
            preview: self.preview.clone(),
            resume: self.resume,
            command: std::env::args().collect(),
        })
    }
}

/// `reference`: the signal handlers, the render, its summary.
pub fn run_reference(args: &ReferenceArgs) -> Result<(), DriveError> {
    let r = args.to_reference()?;
    let interrupt = super::interrupt_flag()?;
    eprint!("{}", reference::reference(&r, &interrupt)?);
    Ok(())
}
