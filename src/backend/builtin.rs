//! `--backend builtin`: the built-in photon mapper (`crate::builtin`) behind
//! the backend interface. The scene is loaded and prepared once; each call
//! renders one iteration in-process, parallel inside (so one job at a time).

use super::{
    Backend, BackendError, Control, IterationSpec, check_radius_scale, default_photon_count,
    default_reference_radius,
};
use crate::image::Image;
use crate::render::boundary::MAX_BOUNDARY_RAYS;
use crate::render::world::World;
use crate::render::{
    DEFAULT_GLOSSY_THRESHOLD, EyeSampler, IterationParams, LocalRadii, Radii, Reference, render,
};
use crate::scene::Scene;
use crate::scene::load_scene;
use std::path::Path;

pub struct BuiltinBackend {
    world: World,
    /// `--spp` replaced the scene's sample count (part of the identity).
    spp_given: bool,
    /// The footprint of the centre pixel where its ray first meets the
    /// scene (0 if it meets nothing): traced once, at load.
    centre_footprint: f64,
    sampler: Sampler,
    radii: RadiusOptions,
}

/// Hits kept per photon path that `memory_needed` counts with in the
/// local-radius modes, an upper estimate (measured: cornell-caustic keeps
/// 1.7, light-fixture 2.7, dof-glossy 1.4, fog-caustic 1.0 on surfaces and
/// 0.15 in the fog).
pub const KEPT_HITS_PER_PHOTON: u64 = 4;

/// The largest `--split-glass`: up to 2^8 branches per eye sample.
pub const MAX_SPLIT_GLASS: u32 = 8;
/// `--split-glass`'s default: both branches at the first two glass hits
/// (the README's measurements: the glass in cornell-caustic is half as
/// noisy at equal time; light-fixture, with little glass, 2-10 % slower).
pub const DEFAULT_SPLIT_GLASS: u32 = 2;
/// `--boundary-rays`'s default ([`crate::render::boundary`]; the README's
/// measurements: relative MSE 35 % lower on cornell-caustic and 50 % on
/// light-fixture at 32 iterations, for at most a few per cent of the time).
pub const DEFAULT_BOUNDARY_RAYS: u32 = 8;
/// `--emission-samples`' default ([`crate::render`]'s eye pass: per eye
/// sample, 3 more emission-only paths at the pixels whose emission may
/// vary; the README's measurements: every seed of cornell-caustic reaches
/// Mitsuba's level in 3 iterations, not 3 to 5, for about the same time
/// per iteration).
pub const DEFAULT_EMISSION_SAMPLES: u32 = 3;
/// The largest `--emission-samples`.
pub const MAX_EMISSION_SAMPLES: u32 = 64;

/// `--sampler`: where the eye pass's draws come from.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, clap::ValueEnum)]
pub enum Sampler {
    /// Independent draws per iteration (the paper's i.i.d. iterations).
    Independent,
    /// Each pixel's iterations take consecutive points of a scrambled Sobol
    /// sequence (stratified across iterations; `crate::render::sobol`).
    /// The default: measured better at equal time on both examples and no
    /// worse on the other reference scenes (README, "Stratified eye
    /// samples").
    #[default]
    Sobol,
}

/// `--radius-mode`: where each visible point's reference radius comes
/// from (paper Sec. 4.3).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, clap::ValueEnum)]
pub enum RadiusMode {
    /// One reference radius r1 for the whole image (the only mode a
    /// black-box backend can take).
    #[default]
    Global,
    /// The distance to the k-th nearest photon of the iteration.
    Knn,
    /// The pixel footprint, carried along the eye path with ray
    /// differentials.
    Footprint,
}

/// `--knn-k`'s default (the issue's; the paper's Table II used 200).
pub const DEFAULT_KNN_K: u32 = 100;
/// The largest `--knn-k`: each visible point's query holds k candidates.
pub const MAX_KNN_K: u32 = 10_000;
/// `--footprint-pixels` when the centre pixel's ray meets nothing (else
/// the default makes the centre's reference radius the global r1).
pub const FALLBACK_FOOTPRINT_PIXELS: f32 = 4.0;
/// Without `--radius-min`/`--radius-max`, local reference radii are kept
/// within this factor of the global r1 either way.
pub const LOCAL_RADIUS_RANGE: f64 = 10.0;

/// The local-radius options of `--backend builtin`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RadiusOptions {
    pub mode: RadiusMode,
    /// `--knn-k`.
    pub knn_k: u32,
    /// `--footprint-pixels` (`None`: r1 over the centre pixel's footprint).
    pub footprint_pixels: Option<f32>,
    /// `--radius-min`, `--radius-max` (world units).
    pub min: Option<f64>,
    pub max: Option<f64>,
}

impl Default for RadiusOptions {
    fn default() -> Self {
        RadiusOptions {
            mode: RadiusMode::Global,
            knn_k: DEFAULT_KNN_K,
            footprint_pixels: None,
            min: None,
            max: None,
        }
    }
}

impl RadiusOptions {
    /// Refuses what cannot render: k = 0 or above [`MAX_KNN_K`], a
    /// footprint of no pixels, bounds that are not positive numbers, in the
    /// wrong order, or (the largest) beyond the scene's `bounding_radius`,
    /// where a point in the dark would gather the whole photon map.
    fn check(&self, bounding_radius: f64) -> Result<(), String> {
        if self.knn_k == 0 {
            return Err(
                "--knn-k 0: the reference radius is the distance to the k-th nearest \
                        photon; give at least 1 (the default is 100)"
                    .into(),
            );
        }
        if self.knn_k > MAX_KNN_K {
            return Err(format!(
                "--knn-k {}: at most {MAX_KNN_K} (each visible point's query holds k photons; \
                 the paper used 200)",
                self.knn_k
            ));
        }
        if let Some(p) = self.footprint_pixels
            && !(p > 0.0 && p.is_finite())
        {
            return Err(format!(
                "--footprint-pixels {p}: give a positive number of pixel widths (or leave it \
                 out: then the centre pixel's reference radius is the global r1)"
            ));
        }
        for (flag, v) in [("--radius-min", self.min), ("--radius-max", self.max)] {
            if let Some(v) = v
                && !(v > 0.0 && v.is_finite())
            {
                return Err(format!("{flag} {v}: give a positive radius in scene units"));
            }
        }
        if let Some(hi) = self.max
            && hi > bounding_radius
        {
            return Err(format!(
                "--radius-max {hi} exceeds the scene's bounding radius {bounding_radius:.4e}: a \
                 point in the dark would gather every photon; give at most that (the default is \
                 10 r1)"
            ));
        }
        if let (Some(lo), Some(hi)) = (self.min, self.max)
            && lo > hi
        {
            return Err(format!(
                "--radius-min {lo} is above --radius-max {hi}: the reference radii are clamped \
                 to [min, max], so min must not exceed max"
            ));
        }
        Ok(())
    }

    /// The renderer's radii for iteration `spec` (its global radii shrunk
    /// from the reference radii), where the centre pixel's footprint at
    /// its first hit is `centre` (0 if its ray meets nothing); the default
    /// largest radius stays within the scene's `bounding_radius`.
    fn radii(&self, spec: &IterationSpec, centre: f64, bounding_radius: f64) -> Radii {
        let r1 = spec.reference_radius;
        let reference = match self.mode {
            RadiusMode::Global => return Radii::Global,
            RadiusMode::Knn => Reference::Knn { k: self.knn_k },
            RadiusMode::Footprint => Reference::Footprint {
                pixels: self.footprint_pixels.unwrap_or(if centre > 0.0 {
                    (r1 / centre) as f32
                } else {
                    FALLBACK_FOOTPRINT_PIXELS
                }),
            },
        };
        // A bound given alone moves the other's default out of its way.
        let max = self.max.unwrap_or(
            (LOCAL_RADIUS_RANGE * r1)
                .min(bounding_radius)
                .max(self.min.unwrap_or(0.0)),
        );
        let min = self.min.unwrap_or((r1 / LOCAL_RADIUS_RANGE).min(max));
        Radii::Local(LocalRadii {
            reference,
            min,
            max,
            shrink: spec.radius / r1,
            shrink3: spec.radius3 / spec.reference_radius3,
        })
    }

    /// The part of the run's identity these options decide ("" in the
    /// global mode, so that its identity is what it always was).
    fn identity(&self) -> String {
        let bound = |b: Option<f64>| b.map_or("auto".to_string(), |v| format!("{v:e}"));
        let reference = match self.mode {
            RadiusMode::Global => return String::new(),
            RadiusMode::Knn => format!("knn k {}", self.knn_k),
            RadiusMode::Footprint => match self.footprint_pixels {
                Some(p) => format!("footprint pixels {p}"),
                None => "footprint pixels auto".to_string(),
            },
        };
        format!(
            " radius-mode {reference} min {} max {}",
            bound(self.min),
            bound(self.max)
        )
    }
}

/// The options of `--backend builtin`.
#[derive(Clone, Debug, PartialEq)]
pub struct BuiltinOptions {
    /// Glossy lobes at least this rough (Mitsuba's `alpha`) are gathered,
    /// sharper ones sampled through (`crate::render`'s lobe notes).
    pub glossy_threshold: f32,
    /// Eye samples per pixel per iteration instead of the scene's sampler
    /// `sample_count` (`--spp`).
    pub spp: Option<u32>,
    /// `--sampler`.
    pub sampler: Sampler,
    /// `--split-glass`: eye paths follow both branches at their first this
    /// many smooth dielectric hits.
    pub split_glass: u32,
    /// `--boundary-rays`: tangent rays per visible point that find nearby
    /// walls and the share of the kernel in front of them.
    pub boundary_rays: u32,
    /// `--emission-samples`: per eye sample, emission-only eye paths at
    /// the pixels whose emission may vary.
    pub emission_samples: u32,
    /// `--radius-mode` and its parameters.
    pub radii: RadiusOptions,
}

impl Default for BuiltinOptions {
    fn default() -> Self {
        BuiltinOptions {
            glossy_threshold: DEFAULT_GLOSSY_THRESHOLD,
            spp: None,
            sampler: Sampler::default(),
            split_glass: DEFAULT_SPLIT_GLASS,
            boundary_rays: DEFAULT_BOUNDARY_RAYS,
            emission_samples: DEFAULT_EMISSION_SAMPLES,
            radii: RadiusOptions::default(),
        }
    }
}

impl BuiltinBackend {
    /// Loads a Mitsuba 3 XML scene with `-D` parameters; `size` overrides
    /// the film's width and height.
    pub fn load(
        path: &Path,
        defines: &[(String, String)],
        size: Option<(usize, usize)>,
    ) -> Result<Self, String> {
        let scene = load_scene(path, defines).map_err(|e| e.to_string())?;
        for w in &scene.warnings {
            eprintln!("warning: {w}");
        }
        Self::from_scene(scene, size)
    }

    pub fn from_scene(mut scene: Scene, size: Option<(usize, usize)>) -> Result<Self, String> {
        if let Some((w, h)) = size {
            scene.camera.width = w;
            scene.camera.height = h;
        }
        let mut world = World::new(&scene)?;
        world.split_glass = DEFAULT_SPLIT_GLASS;
        world.boundary_rays = DEFAULT_BOUNDARY_RAYS;
        world.emission_samples = DEFAULT_EMISSION_SAMPLES;
        let centre_footprint = centre_footprint(&world);
        Ok(BuiltinBackend {
            world,
            spp_given: false,
            centre_footprint,
            sampler: Sampler::default(),
            radii: RadiusOptions::default(),
        })
    }

    /// Applies `--glossy-threshold` (checked: a number of at least 0) and
    /// `--spp` (at least 1).
    pub fn with_options(mut self, options: &BuiltinOptions) -> Result<Self, String> {
        let t = options.glossy_threshold;
        if !(t >= 0.0 && t.is_finite()) {
            return Err(format!(
                "--glossy-threshold {t} is not a roughness: give a number of at least 0 \
                 (0 gathers every glossy lobe; a large value such as 10 samples them all through)"
            ));
        }
        self.world.glossy_threshold = t;
        match options.spp {
            Some(0) => {
                return Err("--spp 0: give at least 1 eye sample per pixel per iteration".into());
            }
            Some(spp) => {
                self.world.camera.spp = spp;
                self.spp_given = true;
            }
            None => {}
        }
        self.sampler = options.sampler;
        if options.split_glass > MAX_SPLIT_GLASS {
            return Err(format!(
                "--split-glass {}: at most {MAX_SPLIT_GLASS} (each split doubles an eye path's branches)",
                options.split_glass
            ));
        }
        self.world.split_glass = options.split_glass;
        if options.boundary_rays > MAX_BOUNDARY_RAYS {
            return Err(format!(
                "--boundary-rays {}: at most {MAX_BOUNDARY_RAYS} (8 already measure a wall's \
                 share of the kernel to a few per cent; 0 turns the correction off)",
                options.boundary_rays
            ));
        }
        self.world.boundary_rays = options.boundary_rays;
        if options.emission_samples > MAX_EMISSION_SAMPLES {
            return Err(format!(
                "--emission-samples {}: at most {MAX_EMISSION_SAMPLES} emission-only paths per \
                 eye sample (3 already take most of the noise of lamp edges and highlights; \
                 0 turns them off)",
                options.emission_samples
            ));
        }
        self.world.emission_samples = options.emission_samples;
        options.radii.check(self.world.bounds.1 as f64)?;
        self.radii = options.radii;
        Ok(self)
    }

    pub fn world(&self) -> &World {
        &self.world
    }

    /// The renderer's parameters for iteration `spec` with these options
    /// (what [`Backend::render`] renders; benchmarks call the renderer
    /// with them for its phase timings).
    pub fn iteration_params<'a>(
        &self,
        spec: &IterationSpec,
        cancelled: &'a (dyn Fn() -> bool + Sync),
    ) -> IterationParams<'a> {
        IterationParams {
            radius: spec.radius,
            radius3: spec.radius3,
            seed: spec.seed,
            photons: spec.photons,
            kernel: spec.kernel,
            cancelled,
            radii: (self.radii).radii(spec, self.centre_footprint, self.world.bounds.1 as f64),
            eye: match self.sampler {
                Sampler::Independent => EyeSampler::Independent,
                Sampler::Sobol => EyeSampler::Stratified {
                    master: spec.master_seed,
                    index: spec.index,
                },
            },
            eye_samples: spec.eye_samples,
        }
    }
}

/// The footprint of `world`'s centre pixel where its ray first meets the
/// scene (0 if it meets nothing).
fn centre_footprint(world: &World) -> f64 {
    let cam = &world.camera;
    let centre = cam.ray(cam.width as f32 / 2.0, cam.height as f32 / 2.0, (0.5, 0.5));
    world
        .bvh
        .intersect(&centre, f32::INFINITY)
        .map_or(0.0, |h| cam.pixel_footprint(h.t) as f64)
}

impl Backend for BuiltinBackend {
    fn name(&self) -> &'static str {
        "builtin"
    }

    fn identity(&self) -> String {
        let spp = if self.spp_given {
            format!(" spp {}", self.world.camera.spp)
        } else {
            String::new()
        };
        let sampler = match self.sampler {
            Sampler::Independent => " sampler independent",
            Sampler::Sobol => " sampler sobol",
        };
        let split = format!(
            " split-glass {} boundary-rays {} emission-samples {}",
            self.world.split_glass, self.world.boundary_rays, self.world.emission_samples
        );
        format!(
            "ppm-drive builtin {} glossy-threshold {}{spp}{sampler}{split}{}",
            env!("CARGO_PKG_VERSION"),
            self.world.glossy_threshold,
            self.radii.identity()
        )
    }

    fn preflight(&self) -> Result<(), BackendError> {
        Ok(())
    }

    fn default_jobs(&self) -> usize {
        1
    }

    /// [`default_photon_count`] for the camera's image.
    fn default_photons(&self) -> u64 {
        let c = &self.world.camera;
        default_photon_count(c.width, c.height)
    }

    /// The camera's count, unless `--spp` gave it.
    fn eye_samples(&self) -> Option<u32> {
        (!self.spp_given).then_some(self.world.camera.spp)
    }

    fn image_size(&self) -> Option<(usize, usize)> {
        let c = &self.world.camera;
        Some((c.width, c.height))
    }

    /// About 155 bytes per visible point (the point, its grid entry and
    /// table slot, the splat sums of two workers, the sort) and 24 per
    /// pixel; in the global mode memory does not grow with the photon
    /// count. The local modes keep the photons: 64 bytes for each hit (a
    /// stored hit and its position in the tree), taken as
    /// [`KEPT_HITS_PER_PHOTON`] per photon.
    fn memory_needed(&self, photons: u64, eye_samples: Option<u32>) -> Option<u64> {
        let c = &self.world.camera;
        let pixels = c.width as u64 * c.height as u64;
        let spp = u64::from(eye_samples.unwrap_or(c.spp));
        let points = pixels.saturating_mul(spp.saturating_mul(155).saturating_add(24));
        let kept = match self.radii.mode {
            RadiusMode::Global => 0,
            _ => photons.saturating_mul(64 * KEPT_HITS_PER_PHOTON),
        };
        Some(points.saturating_add(kept))
    }

    /// The kernel support against the scene's f32 resolution and size.
    fn check_radius(&self, radius: f64) -> Result<Vec<String>, String> {
        let (centre, r) = self.world.bounds;
        let reach = centre.abs().max_elem() as f64 + r as f64;
        check_radius_scale(radius, reach, r as f64)
    }

    /// [`default_reference_radius`] with the scene's diffuse area.
    fn default_radius(&self, photons: u64) -> Option<f64> {
        let w = &self.world;
        Some(default_reference_radius(
            w.diffuse_area,
            self.centre_footprint,
            w.bounds.1 as f64,
            photons,
        ))
    }

    /// Twice the surface radius in scenes with media (as many photons
    /// spread through a volume are sparser in a sphere than on a surface in
    /// a disc of the same radius: on `examples/fog-caustic`, 128x128, 32
    /// iterations of 250k photons, 2 r1 had 0.38 of r1's relative MSE
    /// against Mitsuba, 3.6 r1 0.39 but 2.8 % dark, 7 r1 0.70); `r1`
    /// where there is no medium (unused).
    fn default_radius3(&self, r1: f64) -> f64 {
        if self.world.media.is_empty() {
            r1
        } else {
            2.0 * r1
        }
    }

    fn render(&self, spec: &IterationSpec, ctl: &Control) -> Result<Image, BackendError> {
        let cancelled = || ctl.is_cancelled();
        let params = self.iteration_params(spec, &cancelled);
        render(&self.world, &params)
            .map(|(img, _)| img)
            .map_err(|_| BackendError::Cancelled)
    }
}
