//! The flags of `render` (and the parts that other commands share with it),
//! turned into a validated [`RenderConfig`].

use crate::backend::BackendChoice;
use crate::backend::builtin::{
    DEFAULT_BOUNDARY_RAYS, DEFAULT_EMISSION_SAMPLES, DEFAULT_KNN_K, DEFAULT_SPLIT_GLASS,
    RadiusMode, RadiusOptions, Sampler,
};
use crate::backend::mitsuba::MitsubaOptions;
use crate::error::{DriveError, input};
use crate::kernel::Kernel;
use crate::run::budget::{AtDeadline, Stop, parse_duration};
use crate::run::config::{self, CheckpointConfig, Outputs, PhotonCount, RenderConfig};
use clap::{Args, ValueEnum};
use std::path::PathBuf;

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
    /// Renderer: builtin, command, povray, mitsuba or mitsuba-path. povray
    /// renders a POV-Ray 3.7 scene that includes ppm.inc (adapters/povray)
    /// at --size (default 256x256); mitsuba renders a Mitsuba 3 XML scene
    /// with Mitsuba's own loader and a photon-mapping integrator (after
    /// `ppm-drive setup mitsuba`); mitsuba-path runs Mitsuba's own path
    /// tracer instead, a pass of the scene's sample count per iteration
    /// (the unbiased method, for comparisons); `ppm-drive doctor` says what
    /// is installed.
    /// [default: povray for a .pov scene, else builtin]
    #[arg(long, short = 'b', value_name = "NAME")]
    pub backend: Option<String>,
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
    /// Photons emitted per iteration [default: for the built-in renderer
    /// and mitsuba 1000000 per 256x256 pixels of the image (250000 at
    /// 128x128), at most 16000000; 100000 for the others]. With povray: the
    /// photons each light shoots at each PPM_Target. `auto`: a short pilot
    /// (2 iterations at each of two counts, the default /16 and 4 times
    /// that, and with the built-in and mitsuba backends at 1 and 4 eye
    /// samples per pixel, unless --spp is given; not averaged) measures the
    /// cost and noise of both passes and picks the count, then the eye
    /// samples per pixel per iteration at that count, with the fastest
    /// error decrease per second; the choice is printed and recorded in the
    /// report and checkpoint (a resume keeps it; not with --range or slurm).
    #[arg(long, short = 'm', value_parser = parse_photons, value_name = "M|auto")]
    pub photons: Option<PhotonCount>,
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
    pub renderer: RendererArgs,
    /// No progress bar and no summary.
    #[arg(long, short = 'q')]
    pub quiet: bool,
}

/// The options of a render that `render` shares with the commands that run
/// renders of their own (`bench`, `convergence`, `demo`).
#[derive(Args, Debug, Clone)]
pub struct RendererArgs {
    /// Command template for --backend command. Placeholders: {scene} {radius}
    /// {radius3} {seed} {seed32} {iteration} {photons} {kernel} {output}
    /// {width} {height}; the program must write an EXR to {output}.
    #[arg(long, value_name = "TEMPLATE")]
    pub command: Option<String>,
    /// Global reference radius r1 in scene units (the radius of iteration 1).
    #[arg(long, short = 'r', allow_negative_numbers = true)]
    pub radius: Option<f64>,
    /// Reference radius for volume photons (Eq. 20) [default: the surface
    /// r1; the built-in backend takes 2 r1 in scenes with media].
    #[arg(long, allow_negative_numbers = true)]
    pub radius3: Option<f64>,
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
    /// With --backend builtin: glossy lobes at least this rough (Mitsuba's
    /// `alpha`; the smaller one of an anisotropic lobe) are gathered: the
    /// eye path stops there and each photon is weighted by the full BSDF
    /// (paper Fig. 9). Sharper lobes are sampled through, one new direction
    /// per iteration. Both converge to the same image; the threshold only
    /// trades noise (0 gathers all, 10 samples all through).
    #[arg(long, value_name = "ALPHA")]
    pub glossy_threshold: Option<f32>,
    /// With --backend builtin: eye samples per pixel in each iteration,
    /// instead of the scene's sampler `sample_count` (a scene made for a
    /// path tracer often asks for hundreds; photon mapping needs few per
    /// iteration, as the iterations average them). With --photons auto the
    /// pilot chooses them unless this is given.
    #[arg(long, value_name = "N")]
    pub spp: Option<u32>,
    /// With --backend builtin: where the eye pass's pixel jitter, lens
    /// samples and path choices come from [default: sobol]. `sobol`:
    /// iteration i of each pixel takes point i of a scrambled Sobol
    /// sequence, so the average over iterations is stratified (its error
    /// falls at least as fast as the paper's Eq. 13/18 say, which become
    /// bounds). `independent`: fresh random numbers in every iteration
    /// (the paper's i.i.d. iterations). Any iteration still renders alone,
    /// the same for the same seed and index.
    #[arg(long, value_enum, value_name = "SAMPLER")]
    pub sampler: Option<Sampler>,
    /// With --backend builtin: at the first N smooth-glass (`dielectric`)
    /// hits of each eye path, follow both reflection and refraction with
    /// their Fresnel weights instead of choosing one at random (at most 8;
    /// each split doubles the path's branches; 0: one branch chosen at
    /// random) [default: 2].
    #[arg(long, value_name = "N")]
    pub split_glass: Option<u32>,
    /// With --backend builtin: from each visible point, N rays along the
    /// surface find walls closer than the gather radius, and the point's
    /// estimate is divided by the share of the kernel in front of them
    /// (removes the darkening of Eq. 1 along walls and in corners; the
    /// correction vanishes as the radius shrinks, so the image converges
    /// to the same answer). Points in a medium send N rays in all
    /// directions and divide by the share of the kernel's sphere they see.
    /// At most 64; 0: off [default: 8].
    #[arg(long, value_name = "N")]
    pub boundary_rays: Option<u32>,
    /// With --backend builtin: per eye sample, N more eye paths that add
    /// only the emission they see (directly or through glass, mirrors and
    /// sharp glossy surfaces) and gather nothing, at the pixels whose
    /// emission may vary over them (lamp edges, highlights, what is seen
    /// through glass; found once from the scene, never from an iteration's
    /// random numbers, so the image converges to the same answer). They
    /// cost rays but no visible points. At most 64; 0: off [default: 3].
    #[arg(long, value_name = "N")]
    pub emission_samples: Option<u32>,
    /// With --backend builtin: where each visible point's reference radius
    /// comes from (paper Sec. 4.3) [default: global]. `global`: one r1 for
    /// the whole image (--radius), the only mode a black-box backend can
    /// take. `knn`: the distance to the k-th nearest photon of the
    /// iteration (--knn-k). `footprint`: the pixel footprint, carried
    /// along the eye path with ray differentials through reflection and
    /// refraction (--footprint-pixels). Local radii shrink by the same
    /// Eq. 15/20 factor as the global one, are clamped to
    /// --radius-min/--radius-max, and keep each iteration's photons in
    /// memory (64 bytes per hit, 1 to 3 hits per photon on the examples) to
    /// gather at every point.
    #[arg(long, value_enum, value_name = "MODE")]
    pub radius_mode: Option<RadiusMode>,
    /// With --radius-mode knn: the k of the k-th nearest photon [default: 100].
    #[arg(long, value_name = "K")]
    pub knn_k: Option<u32>,
    /// With --radius-mode footprint: the reference radius in pixel widths
    /// of the footprint [default: r1 over the centre pixel's footprint,
    /// which gives the centre pixel the global reference radius r1].
    #[arg(long, value_name = "P")]
    pub footprint_pixels: Option<f32>,
    /// With a local --radius-mode: the smallest reference radius, in scene
    /// units [default: r1/10, with r1 the global reference radius].
    #[arg(long, value_name = "R", allow_negative_numbers = true)]
    pub radius_min: Option<f64>,
    /// With a local --radius-mode: the largest reference radius, in scene
    /// units, at most the scene's bounding radius [default: 10 r1, within that].
    #[arg(long, value_name = "R", allow_negative_numbers = true)]
    pub radius_max: Option<f64>,
    /// Limit each iteration's pixels so that no channel exceeds V (the
    /// colour is kept): removes fireflies, but BIASES the image, which then
    /// converges to a darker one than the exact image. Off by default.
    #[arg(long, value_name = "V")]
    pub clamp: Option<f64>,
    /// Kill and fail an iteration that runs longer than this.
    #[arg(long, value_name = "DURATION")]
    pub iteration_timeout: Option<String>,
    /// Stop the run after this many iterations fail in a row.
    #[arg(long, default_value_t = 5, value_name = "K")]
    pub max_failures: u64,
}

/// The options of `--backend mitsuba`.
#[derive(Args, Debug, Clone)]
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
            path_tracer: false,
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

/// `--photons`: a count as [`parse_count`] reads it, or `auto`.
pub(super) fn parse_photons(text: &str) -> Result<PhotonCount, String> {
    if text.trim().eq_ignore_ascii_case("auto") {
        return Ok(PhotonCount::Auto);
    }
    parse_count(text)
        .map(PhotonCount::Fixed)
        .map_err(|e| format!("{e}, or auto"))
}

/// A count: digits (with optional `_` separators) or scientific notation
/// that names a whole number, such as `1e6` or `2.5e3`.
pub(super) fn parse_count(text: &str) -> Result<u64, String> {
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
    pub(super) fn outputs(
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

impl RendererArgs {
    /// A configuration for `scene` with these options, backend `name`
    /// (`None`: povray for a .pov scene, else builtin), and no outputs.
    pub fn config(
        &self,
        scene: &std::path::Path,
        name: Option<&str>,
        alpha: f64,
        photons: Option<PhotonCount>,
        stop: Stop,
    ) -> Result<RenderConfig, DriveError> {
        let backend = self.backend(scene, name)?;
        let mut cfg = RenderConfig::new(scene.to_path_buf(), backend);
        cfg.alpha = alpha;
        cfg.radius = self.radius;
        cfg.radius3 = self.radius3;
        match photons {
            Some(PhotonCount::Fixed(m)) => cfg.photons = Some(m),
            Some(PhotonCount::Auto) => cfg.photons_auto = true,
            None => {}
        }
        cfg.seed = self.seed;
        cfg.kernel = self.kernel;
        cfg.clamp = self.clamp;
        cfg.defines = self
            .defines
            .iter()
            .map(|d| config::parse_define(d))
            .collect::<Result<_, _>>()?;
        cfg.size = self.size.as_deref().map(config::parse_size).transpose()?;
        cfg.jobs = self.jobs;
        cfg.stop = stop;
        cfg.iteration_timeout = self
            .iteration_timeout
            .as_deref()
            .map(|t| duration("--iteration-timeout", t))
            .transpose()?;
        cfg.max_consecutive_failures = self.max_failures.max(1);
        cfg.outputs = Outputs::none();
        Ok(cfg)
    }

    /// The backend `--backend` names (by default povray for a `.pov`
    /// scene, else builtin) with the options given for it.
    fn backend(
        &self,
        scene: &std::path::Path,
        name: Option<&str>,
    ) -> Result<BackendChoice, DriveError> {
        let name = name.map(str::to_string).unwrap_or_else(|| {
            let pov = scene
                .extension()
                .is_some_and(|e| e.eq_ignore_ascii_case("pov"));
            (if pov { "povray" } else { "builtin" }).to_string()
        });
        let mut backend = BackendChoice::parse(&name, self.command.as_deref()).map_err(input)?;
        self.check_backend_flags(&backend, &name)?;
        match &mut backend {
            BackendChoice::Povray(options) => {
                options.clock = self.povray_clock;
                options.args = self.povray_arg.clone();
            }
            BackendChoice::Builtin(options) if !self.mitsuba.given() => {
                if let Some(t) = self.glossy_threshold {
                    options.glossy_threshold = t;
                }
                options.spp = self.spp;
                options.sampler = self.sampler.unwrap_or_default();
                options.split_glass = self.split_glass.unwrap_or(DEFAULT_SPLIT_GLASS);
                options.boundary_rays = self.boundary_rays.unwrap_or(DEFAULT_BOUNDARY_RAYS);
                options.emission_samples =
                    self.emission_samples.unwrap_or(DEFAULT_EMISSION_SAMPLES);
                options.radii = self.radius_options();
            }
            BackendChoice::Mitsuba(options) => {
                *options = MitsubaOptions {
                    path_tracer: options.path_tracer,
                    ..self.mitsuba.options()
                }
            }
            _ if self.mitsuba.given() => {
                return Err(input(format!(
                    "the --mitsuba-* options are only used with --backend mitsuba, not with --backend {name}"
                )));
            }
            _ => {}
        }
        Ok(backend)
    }

    /// Options that belong to another backend than `backend` (named `name`)
    /// are refused.
    fn check_backend_flags(&self, backend: &BackendChoice, name: &str) -> Result<(), DriveError> {
        let povray_given = self.povray_clock.is_some() || !self.povray_arg.is_empty();
        if povray_given && !matches!(backend, BackendChoice::Povray(_)) {
            return Err(input(format!(
                "--povray-clock and --povray-arg are only used with --backend povray, not with --backend {name}"
            )));
        }
        let builtin_only = [
            ("--glossy-threshold", self.glossy_threshold.is_some()),
            ("--spp", self.spp.is_some()),
            ("--sampler", self.sampler.is_some()),
            ("--split-glass", self.split_glass.is_some()),
            ("--boundary-rays", self.boundary_rays.is_some()),
            ("--emission-samples", self.emission_samples.is_some()),
            ("--knn-k", self.knn_k.is_some()),
            ("--footprint-pixels", self.footprint_pixels.is_some()),
            ("--radius-min", self.radius_min.is_some()),
            ("--radius-max", self.radius_max.is_some()),
        ];
        if let Some(mode) = self.radius_mode.filter(|m| *m != RadiusMode::Global)
            && !matches!(backend, BackendChoice::Builtin(_))
        {
            return Err(input(format!(
                "--radius-mode {} needs --backend builtin: a black-box photon mapper (--backend \
                 {name}) takes one global radius per iteration, which is --radius-mode global \
                 (paper Sec. 4.3); local radii need the renderer's own photon map",
                mode.to_possible_value()
                    .map_or(String::new(), |v| v.get_name().to_string())
            )));
        }
        self.check_radius_flags()?;
        if let Some((flag, _)) = builtin_only.iter().find(|(_, given)| *given)
            && !matches!(backend, BackendChoice::Builtin(_))
        {
            return Err(input(format!(
                "{flag} is only used with --backend builtin, not with --backend {name}"
            )));
        }
        Ok(())
    }

    /// The local-radius flags belong to the modes that use them.
    fn check_radius_flags(&self) -> Result<(), DriveError> {
        let mode = self.radius_mode.unwrap_or_default();
        match RADIUS_FLAGS
            .iter()
            .find(|f| (f.given)(self) && !(f.uses)(mode))
        {
            Some(f) => Err(input(format!(
                "{} is only used with --radius-mode {}",
                f.name, f.modes
            ))),
            None => Ok(()),
        }
    }

    /// `--radius-mode mode`, with the radius flags that mode does not use
    /// dropped (a bench comparing modes gives each the flags it takes).
    pub(super) fn set_radius_mode(&mut self, mode: RadiusMode) {
        self.radius_mode = Some(mode);
        for f in RADIUS_FLAGS.iter().filter(|f| !(f.uses)(mode)) {
            (f.clear)(self);
        }
    }

    /// `--radius-mode` and its parameters, defaults filled in.
    fn radius_options(&self) -> RadiusOptions {
        RadiusOptions {
            mode: self.radius_mode.unwrap_or_default(),
            knn_k: self.knn_k.unwrap_or(DEFAULT_KNN_K),
            footprint_pixels: self.footprint_pixels,
            min: self.radius_min,
            max: self.radius_max,
        }
    }
}

/// A flag of the local radius modes: its name, the modes that use it (as a
/// refusal names them), whether a mode uses it, whether it is given, and
/// dropping it. The one table of which flag belongs to which mode.
struct RadiusFlag {
    name: &'static str,
    modes: &'static str,
    uses: fn(RadiusMode) -> bool,
    given: fn(&RendererArgs) -> bool,
    clear: fn(&mut RendererArgs),
}

const RADIUS_FLAGS: [RadiusFlag; 4] = [
    RadiusFlag {
        name: "--knn-k",
        modes: "knn",
        uses: |m| m == RadiusMode::Knn,
        given: |a| a.knn_k.is_some(),
        clear: |a| a.knn_k = None,
    },
    RadiusFlag {
        name: "--footprint-pixels",
        modes: "footprint",
        uses: |m| m == RadiusMode::Footprint,
        given: |a| a.footprint_pixels.is_some(),
        clear: |a| a.footprint_pixels = None,
    },
    RadiusFlag {
        name: "--radius-min",
        modes: "knn or footprint",
        uses: |m| m != RadiusMode::Global,
        given: |a| a.radius_min.is_some(),
        clear: |a| a.radius_min = None,
    },
    RadiusFlag {
        name: "--radius-max",
        modes: "knn or footprint",
        uses: |m| m != RadiusMode::Global,
        given: |a| a.radius_max.is_some(),
        clear: |a| a.radius_max = None,
    },
];

fn duration(flag: &str, t: &str) -> Result<std::time::Duration, DriveError> {
    parse_duration(t).map_err(|e| input(format!("{flag}: {e}")))
}

/// `--time T` or `-n N` (20 when neither is given).
pub(super) fn stop(time: Option<&str>, iterations: Option<u64>) -> Result<Stop, DriveError> {
    Ok(match (time, iterations) {
        (Some(t), _) => Stop::Time(duration("--time", t)?),
        (None, n) => Stop::Iterations(n.unwrap_or(20)),
    })
}

impl RenderArgs {
    /// Turns the flags into a validated configuration.
    pub fn to_config(&self) -> Result<RenderConfig, DriveError> {
        let stop = stop(self.time.as_deref(), self.iterations)?;
        let mut cfg = self.renderer.config(
            &self.scene,
            self.backend.as_deref(),
            self.alpha,
            self.photons,
            stop,
        )?;
        let image = match (&self.output, &self.partial) {
            (Some(o), _) => Some(o.clone()),
            (None, Some(_)) => None,
            (None, None) => Some(PathBuf::from("ppm-drive.exr")),
        };
        cfg.at_deadline = match self.at_deadline {
            DeadlineArg::Finish => AtDeadline::Finish,
            DeadlineArg::Drop => AtDeadline::Drop,
        };
        cfg.range = self.range.as_deref().map(config::parse_range).transpose()?;
        cfg.outputs = Outputs {
            records: self.records.clone(),
            ..self
                .extra
                .outputs(image, self.report.clone(), self.partial.clone())
        };
        cfg.checkpoint = match &self.checkpoint {
            Some(dir) => Some(CheckpointConfig {
                dir: dir.clone(),
                every_iterations: self.checkpoint_every.max(1),
                every: duration("--checkpoint-interval", &self.checkpoint_interval)?,
            }),
            None => None,
        };
        cfg.resume = self.resume;
        cfg.quiet = self.quiet;
        cfg.validate()?;
        Ok(cfg)
    }
}
