//! The scene the built-in renderer draws, in world space, as the Mitsuba 3
//! XML loader ([`mitsuba`]) produces it. Every quantity has Mitsuba 3's meaning and
//! units: radiance in W/(m² sr) per RGB channel (also of the environment
//! emitters), point/spot intensity in
//! W/sr, directional irradiance in W/m², angles in degrees in the file and
//! radians here, distances in scene units.
//!
//! This file holds the description types; [`mitsuba`] reads a scene file
//! into them ([`load_scene`], [`load_scene_str`], [`SceneError`] are its),
//! [`mesh`] reads OBJ and PLY mesh files and [`shapes`] makes the built-in
//! shapes and puts meshes into world space.

pub mod mesh;
pub mod mitsuba;
pub mod shapes;
pub mod texture;

pub use mitsuba::{SceneError, load_scene, load_scene_str};

pub use texture::{Lookup, MeshAttribute, Texture};

use std::sync::Arc;

use crate::math::{Transform, Vec3, vec3};

/// An RGB triple (linear sRGB primaries, as Mitsuba's `rgb` variants).
pub type Rgb = Vec3;

/// The luminance of a linear sRGB colour (Mitsuba's `luminance`,
/// include/mitsuba/core/spectrum.h): how a float parameter (a blend
/// weight, an opacity) reads a colour or an RGB texture (`eval_1`).
#[inline]
pub fn luminance(c: Rgb) -> f32 {
    0.212_671 * c.x + 0.715_160 * c.y + 0.072_169 * c.z
}

/// How the horizontal/vertical field of view is specified (Mitsuba `fov_axis`).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum FovAxis {
    X,
    Y,
    Smaller,
    Larger,
    Diagonal,
}

/// The `perspective`, `thinlens` or `orthographic` sensor with its
/// `hdrfilm` and `sampler`.
#[derive(Clone, Debug, PartialEq)]
pub struct Camera {
    /// Camera-to-world (Mitsuba `to_world`): the camera looks along local +z,
    /// local +y is up, local +x is to the left of the image. An
    /// orthographic camera's may scale: it maps the local view rectangle
    /// [-1, 1] x [-1/aspect, 1/aspect] at z = `near_clip` into the world.
    pub to_world: Transform,
    /// Mitsuba's `orthographic` sensor: parallel rays along local +z (`fov`
    /// and `lens` unused).
    pub orthographic: bool,
    /// Field of view in degrees along `fov_axis`.
    pub fov: f64,
    pub fov_axis: FovAxis,
    /// Rays start this far along the view direction (Mitsuba `near_clip`, default 1e-2).
    pub near_clip: f32,
    pub width: usize,
    pub height: usize,
    /// Eye samples per pixel per iteration (the sampler's `sample_count`).
    pub samples_per_pixel: u32,
    /// Mitsuba's `thinlens` sensor: a lens instead of a pinhole.
    pub lens: Option<Lens>,
}

/// A thin lens (Mitsuba's `thinlens`): rays start on a disk of
/// `aperture_radius` at the camera's origin, perpendicular to the view
/// direction, and meet on the plane `focus_distance` ahead.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Lens {
    pub aperture_radius: f32,
    pub focus_distance: f32,
}

/// Surface scattering (the closed set this renderer supports). Every
/// reflectance-like parameter is a [`Texture`], evaluated at the hit's uv.
#[derive(Clone, Debug, PartialEq)]
pub enum BsdfKind {
    /// Lambertian, `reflectance` albedo.
    Diffuse { reflectance: Texture },
    /// Smooth mirror. `eta`/`k` are the complex IOR per channel; `None`
    /// means Mitsuba's `material="none"`: a perfect mirror (Fresnel = 1).
    Conductor {
        specular_reflectance: Texture,
        eta_k: Option<(Rgb, Rgb)>,
    },
    /// Smooth glass boundary with Fresnel reflection and refraction;
    /// `eta = int_ior / ext_ior`.
    Dielectric {
        eta: f32,
        specular_reflectance: Texture,
        specular_transmittance: Texture,
    },
    /// Mitsuba's `roughconductor`: a microfacet conductor with roughness
    /// `alpha_u` (along the shading frame's first tangent) and `alpha_v`,
    /// or, where `alpha_texture` is given, their textures' values at the
    /// hit (then `alpha_u`/`alpha_v` are unused).
    RoughConductor {
        distribution: MicrofacetDistribution,
        alpha_u: f32,
        alpha_v: f32,
        alpha_texture: Option<Arc<[Texture; 2]>>,
        specular_reflectance: Texture,
        eta_k: Option<(Rgb, Rgb)>,
    },
    /// Mitsuba's `roughdielectric`: a rough glass boundary, roughness as
    /// `RoughConductor`, `eta = int_ior / ext_ior`.
    RoughDielectric {
        distribution: MicrofacetDistribution,
        alpha_u: f32,
        alpha_v: f32,
        alpha_texture: Option<Arc<[Texture; 2]>>,
        eta: f32,
        specular_reflectance: Texture,
        specular_transmittance: Texture,
    },
    /// Mitsuba's `plastic`: a smooth dielectric coat (`eta = int_ior /
    /// ext_ior`) over a Lambertian base; `nonlinear` as Mitsuba's.
    Plastic {
        diffuse_reflectance: Texture,
        specular_reflectance: Texture,
        eta: f32,
        nonlinear: bool,
    },
    /// Mitsuba's `roughplastic`: a rough (isotropic `alpha`) coat over a
    /// Lambertian base.
    RoughPlastic {
        distribution: MicrofacetDistribution,
        alpha: f32,
        diffuse_reflectance: Texture,
        specular_reflectance: Texture,
        eta: f32,
        nonlinear: bool,
    },
    /// Thin glass sheet: Fresnel reflection with interreflection inside the
    /// sheet, transmission without bending.
    ThinDielectric {
        eta: f32,
        specular_reflectance: Texture,
        specular_transmittance: Texture,
    },
    /// Mitsuba's `blendbsdf`: `a` where the `weight` (its luminance,
    /// clamped to [0, 1]) is 0, `b` where it is 1, their linear mix between.
    Blend {
        weight: Texture,
        a: Box<Bsdf>,
        b: Box<Bsdf>,
    },
    /// Mitsuba's `mask`: `inner` where `opacity` (its luminance, clamped to
    /// [0, 1]) is 1; elsewhere light passes straight through with
    /// probability 1 − opacity (a null interaction, from either side).
    Mask { opacity: Texture, inner: Box<Bsdf> },
    /// Mitsuba's `null`: light passes straight through unchanged (the
    /// boundary of a medium that is not a surface); counts as a bounce.
    Null,
}

/// Microfacet normal distribution (Mitsuba's `distribution`).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum MicrofacetDistribution {
    Beckmann,
    Ggx,
}

/// A BSDF. Mitsuba's BSDFs (except dielectrics) are one-sided: seen from the
/// back (against the shading normal) they are black; `twosided` mirrors the
/// front onto the back.
#[derive(Clone, Debug, PartialEq)]
pub struct Bsdf {
    pub kind: BsdfKind,
    pub two_sided: bool,
    /// Mitsuba's `normalmap` or `bumpmap` around the BSDF: the shading
    /// normal at a hit is perturbed before the BSDF sees it.
    pub perturb: Option<Arc<NormalPerturb>>,
}

/// How a `normalmap` or `bumpmap` perturbs the shading normal
/// (Mitsuba 3.9.1, src/bsdfs/normalmap.cpp, bumpmap.cpp).
#[derive(Clone, Debug, PartialEq)]
pub enum NormalPerturb {
    /// Tangent-space normals `2 t − 1` of the texture `normals`, relative
    /// to the hit's shading frame (tangent along dp/du).
    NormalMap {
        normals: Texture,
        flip_invalid_normals: bool,
    },
    /// A height texture (its luminance) times `scale`, added along the
    /// shading normal to dp/du and dp/dv.
    BumpMap {
        height: Texture,
        scale: f32,
        flip_invalid_normals: bool,
    },
}

/// A triangle mesh in world space.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Mesh {
    pub positions: Vec<Vec3>,
    /// Per-vertex shading normals (same length as `positions`, unit), or
    /// `None` for flat shading (`face_normals="true"`, and the built-in
    /// rectangle, cube and disk). A mesh file without normals gets Mitsuba's
    /// computed (angle-weighted) vertex normals, as in Mitsuba.
    pub normals: Option<Vec<Vec3>>,
    /// Counter-clockwise triangles: the geometric normal is
    /// `(p1 − p0) × (p2 − p0)`, flipped if `flip_normals`.
    pub triangles: Vec<[u32; 3]>,
    /// Per-vertex texture coordinates (same length as `positions`), as
    /// Mitsuba has them (an OBJ's `vt` with v flipped, a PLY's as stored,
    /// the built-in shapes' parametrisation), or `None`: then a hit's uv is
    /// its barycentric (b1, b2), as in Mitsuba.
    pub uvs: Option<Vec<[f32; 2]>>,
    /// `uvs` are the object-space (x, y) of Mitsuba's disk, and a hit's uv
    /// is their interpolation in polar form (r, φ/2π), as Mitsuba's
    /// analytic disk.
    pub polar_uv: bool,
    /// A PLY's per-vertex colour (Mitsuba's `vertex_color` attribute: its
    /// `r`,`g`,`b` or `red`,`green`,`blue` properties, as stored: integers
    /// are not scaled to [0, 1], as in Mitsuba), same length as `positions`.
    pub vertex_colors: Option<Vec<Rgb>>,
    /// A PLY's per-face colour (`face_color`), one per triangle (a
    /// polygon's for each of its triangles).
    pub face_colors: Option<Vec<Rgb>>,
}

impl Bsdf {
    /// Whether hits need their uv: a parameter varies over the surface or
    /// the normal is perturbed.
    pub fn needs_uv(&self) -> bool {
        self.kind.is_textured() || self.perturb.is_some()
    }
}

/// `textures` and a rough BSDF's roughness textures, if it has them.
fn with_alpha<'a>(
    mut textures: Vec<&'a Texture>,
    alpha: &'a Option<Arc<[Texture; 2]>>,
) -> Vec<&'a Texture> {
    if let Some(a) = alpha {
        textures.extend(a.iter());
    }
    textures
}

impl BsdfKind {
    /// Its spatially varying parameters' textures (constants included).
    pub fn textures(&self) -> Vec<&Texture> {
        match self {
            BsdfKind::Null => vec![],
            BsdfKind::Diffuse { reflectance } => vec![reflectance],
            BsdfKind::Conductor {
                specular_reflectance,
                ..
            } => vec![specular_reflectance],
            BsdfKind::RoughConductor {
                specular_reflectance,
                alpha_texture,
                ..
            } => with_alpha(vec![specular_reflectance], alpha_texture),
            BsdfKind::Dielectric {
                specular_reflectance,
                specular_transmittance,
                ..
            }
            | BsdfKind::ThinDielectric {
                specular_reflectance,
                specular_transmittance,
                ..
            } => vec![specular_reflectance, specular_transmittance],
            BsdfKind::RoughDielectric {
                specular_reflectance,
                specular_transmittance,
                alpha_texture,
                ..
            } => with_alpha(
                vec![specular_reflectance, specular_transmittance],
                alpha_texture,
            ),
            BsdfKind::Plastic {
                diffuse_reflectance,
                specular_reflectance,
                ..
            }
            | BsdfKind::RoughPlastic {
                diffuse_reflectance,
                specular_reflectance,
                ..
            } => vec![diffuse_reflectance, specular_reflectance],
            BsdfKind::Blend { weight, a, b } => {
                let mut v = vec![weight];
                v.extend(a.kind.textures());
                v.extend(b.kind.textures());
                v
            }
            BsdfKind::Mask { opacity, inner } => {
                let mut v = vec![opacity];
                v.extend(inner.kind.textures());
                v
            }
        }
    }

    /// Whether this is a `blendbsdf` or `mask`, which choose per hit.
    pub fn is_composite(&self) -> bool {
        matches!(self, BsdfKind::Blend { .. } | BsdfKind::Mask { .. })
    }

    /// Every BSDF that is not a blend or mask inside this one (itself if
    /// it is neither), in file order.
    pub fn leaves(&self) -> Vec<&BsdfKind> {
        match self {
            BsdfKind::Blend { a, b, .. } => {
                let mut v = a.kind.leaves();
                v.extend(b.kind.leaves());
                v
            }
            BsdfKind::Mask { inner, .. } => inner.kind.leaves(),
            leaf => vec![leaf],
        }
    }

    /// Whether any part transmits (a dielectric or a mask's null
    /// interaction): Mitsuba's `BSDFFlags::Transmission`, which includes
    /// `Null` (include/mitsuba/render/bsdf.h), or the null BSDF itself.
    pub fn transmits(&self) -> bool {
        self.has_mask()
            || self.leaves().iter().any(|k| {
                matches!(
                    k,
                    BsdfKind::Dielectric { .. }
                        | BsdfKind::RoughDielectric { .. }
                        | BsdfKind::ThinDielectric { .. }
                        | BsdfKind::Null
                )
            })
    }

    fn has_mask(&self) -> bool {
        match self {
            BsdfKind::Blend { a, b, .. } => a.kind.has_mask() || b.kind.has_mask(),
            BsdfKind::Mask { .. } => true,
            _ => false,
        }
    }

    /// Whether a parameter varies over the surface (the hit's uv is needed).
    pub fn is_textured(&self) -> bool {
        self.textures().iter().any(|t| !t.is_const())
    }

    /// The mesh attributes its `mesh_attribute` textures read.
    pub fn attributes(&self) -> Vec<MeshAttribute> {
        let mut a: Vec<MeshAttribute> = self
            .textures()
            .iter()
            .filter_map(|t| t.attribute())
            .collect();
        a.dedup();
        a
    }
}

#[derive(Clone, Debug, PartialEq)]
pub enum Geometry {
    Mesh(Mesh),
    /// Analytic sphere; its normals point outwards (inwards if `flip_normals`).
    Sphere {
        center: Vec3,
        radius: f32,
        /// The world directions of its object-space x, y and z axes (unit
        /// and orthogonal; a left-handed set if its to_world mirrors): its
        /// uv and dp/du are Mitsuba's of the object-space point.
        axes: Axes,
    },
}

/// Three unit, orthogonal world directions: a sphere's object axes.
pub type Axes = [Vec3; 3];

/// The axes of a sphere that is not rotated.
pub const WORLD_AXES: Axes = [
    vec3(1.0, 0.0, 0.0),
    vec3(0.0, 1.0, 0.0),
    vec3(0.0, 0.0, 1.0),
];

/// One `<shape>`.
#[derive(Clone, Debug, PartialEq)]
pub struct Shape {
    pub geometry: Geometry,
    pub bsdf: Bsdf,
    /// `area` emitter radiance, emitted on the side the normal points to.
    pub emission: Option<Rgb>,
    pub flip_normals: bool,
    /// Mitsuba's `interior` and `exterior` media (indices into
    /// [`Scene::media`]): a ray that crosses the surface into the side the
    /// normal points away from enters `interior`, one that leaves (or is
    /// reflected) is in `exterior`; `None` is vacuum. A shape with neither
    /// does not change the medium of the rays that meet it (Mitsuba's
    /// `is_medium_transition`).
    pub interior: Option<usize>,
    pub exterior: Option<usize>,
    /// Where it was defined, for messages (`file:line`).
    pub origin: String,
}

/// Mitsuba's `phase` plugins this renderer supports.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Phase {
    /// `isotropic`: 1/(4π).
    Isotropic,
    /// `hg`: Henyey–Greenstein with mean cosine `g` in (−1, 1) (positive
    /// scatters forward).
    HenyeyGreenstein { g: f32 },
}

/// Mitsuba's `homogeneous` medium, with `scale` applied.
#[derive(Clone, Debug, PartialEq)]
pub struct Medium {
    /// Extinction coefficient per channel, per scene unit (>= 0).
    pub sigma_t: Rgb,
    /// Single-scattering albedo sigma_s / sigma_t per channel, in [0, 1].
    pub albedo: Rgb,
    pub phase: Phase,
    /// Where it was defined, for messages (`file:line`).
    pub origin: String,
}

/// Lights that are not shapes.
#[derive(Clone, Debug, PartialEq)]
pub enum Light {
    /// Isotropic point light of `intensity` W/sr.
    Point { position: Vec3, intensity: Rgb },
    /// Mitsuba `spot`: `to_world` maps local +z to the spot axis; full
    /// intensity within `beam_width`, falling linearly in angle to zero at
    /// `cutoff_angle` (radians).
    Spot {
        to_world: Transform,
        intensity: Rgb,
        cutoff_angle: f32,
        beam_width: f32,
        /// Mitsuba's projected `texture`: the intensity in local direction
        /// d is scaled by its value at uv = 0.5 + 0.5 (d.x, d.y) / (d.z
        /// tan(cutoff_angle)) (src/emitters/spot.cpp `direction_to_uv`).
        texture: Option<Texture>,
    },
    /// Parallel light travelling along `direction` (unit), `irradiance` W/m²
    /// on a surface facing it.
    Directional { direction: Vec3, irradiance: Rgb },
    /// Mitsuba `constant`: `radiance` arriving from every direction at
    /// infinity (an environment; a scene has at most one).
    Constant { radiance: Rgb },
    /// Mitsuba `envmap`: radiance at infinity from a latitude-longitude
    /// image (an environment; a scene has at most one).
    EnvMap(EnvMap),
}

impl Light {
    /// Whether it is an environment emitter (`constant`, `envmap`).
    pub fn is_environment(&self) -> bool {
        matches!(self, Light::Constant { .. } | Light::EnvMap(_))
    }
}

/// The image of Mitsuba's `envmap` (src/emitters/envmap.cpp), as Mitsuba
/// holds it: linear RGB texels, row-major from the first row of the file,
/// already padded to at least 2x3 (Mitsuba's `Bitmap::pad_to`: the last
/// column and row repeated). Row `y` lies at polar angle θ = π y/(h − 1)
/// from local +y; column `x` is centred on azimuth u = (x + ½)/w with
/// u = atan2(d.x, −d.z)/2π; radiance is bilinear between texels,
/// periodic in u and clamped in θ.
#[derive(Clone, Debug, PartialEq)]
pub struct EnvMap {
    pub width: usize,
    pub height: usize,
    pub texels: Arc<Vec<Rgb>>,
    /// Mitsuba's `scale`, multiplying every texel.
    pub scale: f32,
    /// Emitter-to-world (`to_world`): a rotation (its translation is
    /// irrelevant to directions).
    pub to_world: Transform,
}

/// `integrator` parameters that the renderer honours.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PathLimits {
    /// Longest path in segments, camera to light (Mitsuba `max_depth`;
    /// `None` = unbounded, Mitsuba's −1).
    pub max_depth: Option<u32>,
    /// Russian roulette starts at this depth (Mitsuba `rr_depth`, default 5).
    pub rr_depth: u32,
}

impl Default for PathLimits {
    fn default() -> Self {
        PathLimits {
            max_depth: None,
            rr_depth: 5,
        }
    }
}

/// A whole scene.
#[derive(Clone, Debug, PartialEq)]
pub struct Scene {
    pub camera: Camera,
    pub shapes: Vec<Shape>,
    pub lights: Vec<Light>,
    pub limits: PathLimits,
    /// The participating media that shapes and the sensor refer to.
    pub media: Vec<Medium>,
    /// The medium the sensor is in (Mitsuba's sensor `medium`); `None` is
    /// vacuum. Point, spot and directional lights are in it too.
    pub camera_medium: Option<usize>,
    /// Things accepted with a caveat (e.g. a non-box reconstruction filter,
    /// degenerate triangles skipped); printed before rendering.
    pub warnings: Vec<String>,
}
