//! `--backend builtin`: the built-in photon mapper (`crate::builtin`) behind
//! the backend interface. The scene is loaded and prepared once; each call
//! renders one iteration in-process, parallel inside (so one job at a time).

use super::{
    Backend, BackendError, Control, IterationSpec, check_radius_scale, default_reference_radius,
};
use crate::image::Image;
use crate::render::boundary::MAX_BOUNDARY_RAYS;
use crate::render::world::World;
use crate::render::{DEFAULT_GLOSSY_THRESHOLD, EyeSampler, IterationParams, render};
use crate::scene::Scene;
use crate::scene::load_scene;
use std::path::Path;

pub struct BuiltinBackend {
    world: World,
    /// `--spp` replaced the scene's sample count (part of the identity).
    spp_given: bool,
    sampler: Sampler,
}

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
}

impl Default for BuiltinOptions {
    fn default() -> Self {
        BuiltinOptions {
            glossy_threshold: DEFAULT_GLOSSY_THRESHOLD,
            spp: None,
            sampler: Sampler::default(),
            split_glass: DEFAULT_SPLIT_GLASS,
            boundary_rays: DEFAULT_BOUNDARY_RAYS,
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
        Ok(BuiltinBackend {
            world,
            spp_given: false,
            sampler: Sampler::default(),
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
        Ok(self)
    }

    pub fn world(&self) -> &World {
        &self.world
    }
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
            " split-glass {} boundary-rays {}",
            self.world.split_glass, self.world.boundary_rays
        );
        format!(
            "ppm-drive builtin {} glossy-threshold {}{spp}{sampler}{split}",
            env!("CARGO_PKG_VERSION"),
            self.world.glossy_threshold
        )
    }

    fn preflight(&self) -> Result<(), BackendError> {
        Ok(())
    }

    fn default_jobs(&self) -> usize {
        1
    }

    fn default_photons(&self) -> u64 {
        1_000_000
    }

    fn image_size(&self) -> Option<(usize, usize)> {
        let c = &self.world.camera;
        Some((c.width, c.height))
    }

    /// About 155 bytes per visible point (the point, its grid entry and
    /// table slot, the splat sums of two workers, the sort) and 24 per
    /// pixel; memory does not grow with the photon count.
    fn memory_needed(&self, _photons: u64) -> Option<u64> {
        let c = &self.world.camera;
        let pixels = c.width as u64 * c.height as u64;
        Some(pixels.saturating_mul(u64::from(c.spp).saturating_mul(155).saturating_add(24)))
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
        let cam = &w.camera;
        let centre = cam.ray(cam.width as f32 / 2.0, cam.height as f32 / 2.0, (0.5, 0.5));
        let footprint = w
            .bvh
            .intersect(&centre, f32::INFINITY)
            .map_or(0.0, |h| cam.pixel_footprint(h.t) as f64);
        Some(default_reference_radius(
            w.diffuse_area,
            footprint,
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
        let params = IterationParams {
            radius: spec.radius,
            radius3: spec.radius3,
            seed: spec.seed,
            photons: spec.photons,
            kernel: spec.kernel,
            cancelled: &cancelled,
            eye: match self.sampler {
                Sampler::Independent => EyeSampler::Independent,
                Sampler::Sobol => EyeSampler::Stratified {
                    master: spec.master_seed,
                    index: spec.index,
                },
            },
        };
        render(&self.world, &params)
            .map(|(img, _)| img)
            .map_err(|_| BackendError::Cancelled)
    }
}
