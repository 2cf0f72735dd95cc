//! The render-ready form of a [`Scene`]: primitives under a BVH, per-shape
//! materials and shading normals, the camera model, and the emitters with
//! their power (for choosing which light emits each photon).

use super::bvh::{Bvh, Hit, Prim, Ray};
use super::emitter::{Emitter, check_power, light_emitter};
use super::environment::Environment;
use super::medium::Medium;
use super::perturb::Perturbation;
use super::rough_plastic::RoughPlastic;
use super::sampling::Distribution;
use super::uv::{AttrMap, UvMap};
use crate::math::{Transform, Vec3, vec3};
use crate::scene::{
    Bsdf, BsdfKind, Camera, FovAxis, Geometry, Lookup, Mesh, PathLimits, Rgb, Scene, Shape,
};
use std::sync::Arc;

/// Per-shape data the integrator needs at a hit.
pub struct ShapeInfo {
    pub bsdf: Bsdf,
    pub emission: Option<Rgb>,
    pub flip: bool,
    /// Vertex normals per triangle (smooth meshes only).
    pub normals: Option<Vec<[Vec3; 3]>>,
    /// A `roughplastic` BSDF with its coat tables (built once per material).
    pub rough_plastic: Option<RoughPlastic>,
    /// How hits get their uv: only for shapes whose BSDF is textured (the
    /// others' [`SurfacePoint::uv`] is (0, 0), never computed).
    pub uv: Option<UvMap>,
    /// A `normalmap` or `bumpmap`'s perturbation (only for shapes with one).
    pub perturb: Option<Perturbation>,
    /// The mesh attribute the BSDF's `mesh_attribute` texture reads (only
    /// for shapes with one; the others' [`SurfacePoint::attr`] is zero).
    pub attr: Option<AttrMap>,
    /// The shape's media, `[interior, exterior]` (indices into
    /// [`World::media`], `None` = vacuum), if it has either: then rays
    /// leaving it are in one of them ([`World::medium_after`]).
    pub interface: Option<[Option<u16>; 2]>,
}

/// A point on a surface.
#[derive(Clone, Copy, Debug)]
pub struct SurfacePoint {
    pub p: Vec3,
    /// Unit geometric normal (flipped by `flip_normals`).
    pub ng: Vec3,
    /// Unit shading normal, on the same side as `ng`.
    pub ns: Vec3,
    pub shape: u32,
    /// Texture coordinates (Mitsuba's `si.uv`) if the shape is textured,
    /// else (0, 0).
    pub uv: (f32, f32),
    /// The mesh attribute at the hit if the BSDF reads one, else zero.
    pub attr: Rgb,
}

impl SurfacePoint {
    /// What the BSDF's textures are looked up with here.
    #[inline]
    pub fn lookup(&self) -> Lookup {
        Lookup {
            uv: self.uv,
            attr: self.attr,
        }
    }
}

/// The pinhole camera of Mitsuba's `perspective` sensor, the thin lens
/// of its `thinlens`, or the parallel rays of its `orthographic`.
pub struct CameraModel {
    /// The pinhole; for an orthographic camera the centre of the view
    /// rectangle on the near plane.
    origin: Vec3,
    /// to_world's images of local x, y and z; an orthographic camera's x
    /// and y keep to_world's scale and its z is the unit ray direction.
    axes: [Vec3; 3],
    tan_x: f32,
    tan_y: f32,
    near: f32,
    lens: Option<crate::scene::Lens>,
    orthographic: bool,
    pub width: usize,
    pub height: usize,
    pub spp: u32,
}

impl CameraModel {
    pub fn new(c: &Camera) -> CameraModel {
        let aspect = c.width as f64 / c.height as f64;
        let t = (c.fov.to_radians() / 2.0).tan();
        let axis = match c.fov_axis {
            FovAxis::Smaller if aspect > 1.0 => FovAxis::Y,
            FovAxis::Smaller => FovAxis::X,
            FovAxis::Larger if aspect > 1.0 => FovAxis::X,
            FovAxis::Larger => FovAxis::Y,
            a => a,
        };
        let (tan_x, tan_y) = match axis {
            FovAxis::X => (t, t / aspect),
            FovAxis::Y => (t * aspect, t),
            _ => {
                let tx = t * aspect / (1.0 + aspect * aspect).sqrt();
                (tx, tx / aspect)
            }
        };
        let m: &Transform = &c.to_world;
        if c.orthographic {
            return CameraModel::orthographic(c);
        }
        CameraModel {
            origin: m.point(Vec3::ZERO),
            axes: [
                m.vector(vec3(1.0, 0.0, 0.0)),
                m.vector(vec3(0.0, 1.0, 0.0)),
                m.vector(vec3(0.0, 0.0, 1.0)),
            ],
            tan_x: tan_x as f32,
            tan_y: tan_y as f32,
            near: c.near_clip,
            lens: c.lens.filter(|l| l.aperture_radius > 0.0),
            orthographic: false,
            width: c.width,
            height: c.height,
            spp: c.samples_per_pixel.max(1),
        }
    }

    /// Mitsuba's `orthographic` (src/sensors/orthographic.cpp and
    /// `orthographic_projection`): film position (u, v) in [0, 1]² is the
    /// local point ((1 − 2u), (1 − 2v)/aspect, near_clip), mapped by the
    /// full to_world (scale included); every ray has the direction
    /// normalize(to_world · (0, 0, 1)).
    fn orthographic(c: &Camera) -> CameraModel {
        let m: &Transform = &c.to_world;
        CameraModel {
            origin: m.point(vec3(0.0, 0.0, c.near_clip)),
            axes: [
                m.vector(vec3(1.0, 0.0, 0.0)),
                m.vector(vec3(0.0, 1.0, 0.0)),
                m.vector(vec3(0.0, 0.0, 1.0)).normalize(),
            ],
            tan_x: 1.0,
            tan_y: (c.height as f64 / c.width as f64) as f32,
            near: c.near_clip,
            lens: None,
            orthographic: true,
            width: c.width,
            height: c.height,
            spp: c.samples_per_pixel.max(1),
        }
    }

    /// Whether rays need a lens sample (a thin lens of non-zero aperture).
    pub fn has_lens(&self) -> bool {
        self.lens.is_some()
    }

    /// The primary ray through film position (`fx`, `fy`) in pixels from the
    /// top-left corner, through the lens at `lens_u` in [0, 1)² (ignored by
    /// a pinhole). Image left is local +x and image top local +y. As in
    /// Mitsuba's thinlens: the ray leaves a point of the aperture disk
    /// (concentric mapping) towards where the pinhole ray meets the plane
    /// at `focus_distance`, and starts at local z = near_clip.
    pub fn ray(&self, fx: f32, fy: f32, lens_u: (f32, f32)) -> Ray {
        let lx = self.tan_x * (1.0 - 2.0 * fx / self.width as f32);
        let ly = self.tan_y * (1.0 - 2.0 * fy / self.height as f32);
        if self.orthographic {
            return Ray {
                o: self.origin + self.axes[0] * lx + self.axes[1] * ly,
                d: self.axes[2],
            };
        }
        let Some(lens) = self.lens else {
            let d = self.axes[0] * lx + self.axes[1] * ly + self.axes[2];
            let len = d.length();
            // The ray starts on the near plane (local z = near_clip).
            return Ray {
                o: self.origin + d * self.near,
                d: d / len,
            };
        };
        let (ax, ay) = crate::render::sampling::concentric_disk(lens_u);
        let (ax, ay) = (ax * lens.aperture_radius, ay * lens.aperture_radius);
        let f = lens.focus_distance;
        // Local direction from the aperture point to the focus point.
        let (dx, dy, dz) = (lx * f - ax, ly * f - ay, f);
        let d = self.axes[0] * dx + self.axes[1] * dy + self.axes[2] * dz;
        let len = d.length();
        let o = self.origin + self.axes[0] * ax + self.axes[1] * ay;
        let d = d / len;
        // local z = near_clip: t = near_clip / (dz / len).
        Ray {
            o: o + d * (self.near * len / dz),
            d,
        }
    }

    /// Width of one pixel at unit distance along the optical axis (0 for
    /// an orthographic camera, whose pixels do not widen with distance).
    pub fn pixel_angle(&self) -> f32 {
        if self.orthographic {
            return 0.0;
        }
        2.0 * self.tan_x / self.width as f32
    }

    /// The width in scene units that one pixel covers at distance `t`
    /// along a primary ray: `t` times [`Self::pixel_angle`] for the
    /// perspective cameras; for an orthographic camera the same at every
    /// distance, the view rectangle's width (to_world's x scale times 2)
    /// over the film width.
    pub fn pixel_footprint(&self, t: f32) -> f32 {
        if self.orthographic {
            return 2.0 * self.axes[0].length() / self.width as f32;
        }
        t * self.pixel_angle()
    }
}

/// Everything the integrator needs, ready to trace.
pub struct World {
    pub bvh: Bvh,
    pub shapes: Vec<ShapeInfo>,
    pub camera: CameraModel,
    pub emitters: Vec<Emitter>,
    /// The environment (Mitsuba's `constant` or `envmap`), if any: what
    /// escaping eye rays see; it is also one of `emitters`.
    pub environment: Option<Arc<Environment>>,
    /// Chooses the emitting light in proportion to its mean power.
    pub light_dist: Distribution,
    pub limits: PathLimits,
    /// Centre and radius of the scene's bounding sphere.
    pub bounds: (Vec3, f32),
    /// Total area of surfaces that can hold visible points (non-delta).
    pub diffuse_area: f64,
    /// Glossy lobes with at least this roughness are gathered, sharper ones
    /// sampled through (`--glossy-threshold`, [`super::lobe`]).
    pub glossy_threshold: f32,
    /// Eye paths follow both branches at their first this many smooth
    /// dielectric hits (`--split-glass`; 0: one branch chosen by Fresnel).
    pub split_glass: u32,
    /// Tangent rays per visible point that measure the share of the kernel
    /// in front of nearby walls (`--boundary-rays`, [`super::boundary`]; 0: none).
    pub boundary_rays: u32,
    /// Per eye sample, this many more eye paths that add only the emission
    /// they see directly or through specular chains and hold no visible
    /// point (`--emission-samples`, [`super::eye`]; 0: none).
    pub emission_samples: u32,
    /// The pixels that take them ([`World::emission_pixels`]).
    emission_pixels: std::sync::OnceLock<Vec<bool>>,
    /// The participating media ([`super::medium`]); empty for most scenes,
    /// which then do no volume work at all.
    pub media: Vec<Medium>,
    /// The medium the camera is in (also that of point, spot and
    /// directional lights).
    pub camera_medium: Option<u16>,
    /// The medium each of `emitters` emits into: an area light's shape's
    /// exterior if it has media, else the camera's.
    pub emitter_media: Vec<Option<u16>>,
}

fn tri_area(e1: Vec3, e2: Vec3) -> f32 {
    0.5 * e1.cross(e2).length()
}

/// What [`World::new`] gathers shape by shape: the primitives, the
/// emitting shapes (with what each comes from, for messages) and the area
/// that can hold visible points.
#[derive(Default)]
struct Gathered {
    prims: Vec<Prim>,
    emitters: Vec<Emitter>,
    sources: Vec<String>,
    /// The medium each emitter emits into.
    emitter_media: Vec<Option<u16>>,
    camera_medium: Option<u16>,
    diffuse_area: f64,
}

/// A shape's `[interior, exterior]` media, if it has either.
fn interface(s: &Shape) -> Option<[Option<u16>; 2]> {
    (s.interior.is_some() || s.exterior.is_some())
        .then(|| [s.interior, s.exterior].map(|m| m.map(|i| i as u16)))
}

/// A shape's per-hit lookups ([`ShapeInfo`]'s optional maps).
#[derive(Default)]
struct Lookups {
    normals: Option<Vec<[Vec3; 3]>>,
    uv: Option<UvMap>,
    perturb: Option<Perturbation>,
    attr: Option<AttrMap>,
}

impl Gathered {
    /// The primitives, emitters and diffuse area of every shape of `scene`,
    /// and each shape's rendering information, in shape order.
    fn shapes(&mut self, scene: &Scene) -> Result<Vec<ShapeInfo>, String> {
        let mut shapes = Vec::new();
        let mut coats = Vec::new();
        for (si, s) in scene.shapes.iter().enumerate() {
            // Surfaces that always hold visible points (a diffuse base).
            // (For a blend or mask: any of its BSDFs has one.)
            let holds_points = s.bsdf.kind.leaves().iter().any(|k| {
                matches!(
                    k,
                    BsdfKind::Diffuse { .. }
                        | BsdfKind::Plastic { .. }
                        | BsdfKind::RoughPlastic { .. }
                )
            });
            let l = match &s.geometry {
                Geometry::Mesh(m) => self.mesh(s, si as u32, m, holds_points),
                Geometry::Sphere { .. } => self.sphere(s, si as u32, holds_points),
            };
            shapes.push(ShapeInfo {
                rough_plastic: shape_rough_plastic(s, &mut coats)?,
                bsdf: s.bsdf.clone(),
                emission: s.emission,
                flip: s.flip_normals,
                normals: l.normals,
                uv: l.uv,
                perturb: l.perturb,
                attr: l.attr,
                interface: interface(s),
            });
        }
        Ok(shapes)
    }

    /// The medium an emitting shape's light starts in: its exterior (the
    /// side its normal points to, where it emits) if it has media, else the camera's.
    fn emits_into(&self, s: &Shape) -> Option<u16> {
        match interface(s) {
            Some([_, exterior]) => exterior,
            None => self.camera_medium,
        }
    }

    /// Mesh `m` of shape `s` (index `shape`): its triangles, its emitter,
    /// its lookups.
    fn mesh(&mut self, s: &Shape, shape: u32, m: &Mesh, holds_points: bool) -> Lookups {
        let mut tris = Vec::new();
        for (k, t) in m.triangles.iter().enumerate() {
            let [a, b, c] = t.map(|i| m.positions[i as usize]);
            let (e1, e2) = (b - a, c - a);
            self.prims.push(Prim::Triangle {
                p0: a,
                e1,
                e2,
                shape,
                index: k as u32,
            });
            if holds_points {
                self.diffuse_area += tri_area(e1, e2) as f64;
            }
            let n = e1.cross(e2).normalize();
            tris.push((a, e1, e2, if s.flip_normals { -n } else { n }));
        }
        if let Some(l) = s.emission {
            let dist = Distribution::new(tris.iter().map(|t| tri_area(t.1, t.2) as f64));
            let area = dist.total() as f32;
            self.sources
                .push(format!("the emitting shape at {}", s.origin));
            self.emitter_media.push(self.emits_into(s));
            self.emitters.push(Emitter::Mesh {
                tris,
                dist,
                radiance: l,
                area,
            });
        }
        let normals = m.normals.as_ref().map(|ns| {
            m.triangles
                .iter()
                .map(|t| t.map(|i| ns[i as usize].normalize()))
                .collect()
        });
        Lookups {
            normals,
            uv: s.bsdf.needs_uv().then(|| UvMap::of_mesh(m)),
            perturb: (s.bsdf.perturb.as_ref())
                .map(|p| Perturbation::of_mesh(m, s.flip_normals, p.clone())),
            attr: (s.bsdf.kind.attributes().first()).and_then(|&a| AttrMap::of_mesh(m, a)),
        }
    }

    /// The sphere of shape `s` (index `shape`).
    fn sphere(&mut self, s: &Shape, shape: u32, holds_points: bool) -> Lookups {
        let Geometry::Sphere {
            center,
            radius,
            axes,
        } = s.geometry
        else {
            unreachable!("Gathered::sphere is given spheres");
        };
        self.prims.push(Prim::Sphere {
            center,
            radius,
            shape,
        });
        if holds_points {
            self.diffuse_area += 4.0 * std::f64::consts::PI * (radius as f64).powi(2);
        }
        if let Some(l) = s.emission {
            self.sources
                .push(format!("the emitting sphere at {}", s.origin));
            self.emitter_media.push(self.emits_into(s));
            self.emitters.push(Emitter::Sphere {
                center,
                radius,
                inward: s.flip_normals,
                radiance: l,
            });
        }
        Lookups {
            normals: None,
            uv: s.bsdf.needs_uv().then_some(UvMap::Sphere { center, axes }),
            perturb: (s.bsdf.perturb.as_ref())
                .map(|p| Perturbation::of_sphere(center, radius, axes, p.clone())),
            attr: None,
        }
    }
}

impl World {
    pub fn new(scene: &Scene) -> Result<World, String> {
        if scene.media.len() > u16::MAX as usize {
            return Err(format!(
                "the scene has {} media; at most {}",
                scene.media.len(),
                u16::MAX
            ));
        }
        let camera_medium = scene.camera_medium.map(|m| m as u16);
        let mut g = Gathered {
            camera_medium,
            ..Gathered::default()
        };
        let shapes = g.shapes(scene)?;
        let Gathered {
            prims,
            mut emitters,
            mut sources,
            mut emitter_media,
            diffuse_area,
            ..
        } = g;
        let bvh = Bvh::build(prims);
        let (lo, hi) = bvh.bounds();
        let center = (lo + hi) * 0.5;
        let radius = ((hi - lo).length() * 0.5).max(1e-6);
        for l in &scene.lights {
            sources.push(format!("light {} of the scene", sources.len() + 1));
            emitters.push(light_emitter(l, center, radius));
            emitter_media.push(camera_medium);
        }
        check_power(&emitters, &sources)?;
        let environment = emitters.iter().find_map(|e| match e {
            Emitter::Environment(env) => Some(env.clone()),
            _ => None,
        });
        if environment.is_some() && camera_medium.is_some() {
            return Err(
                "the sensor is in a medium and the scene has an environment light \
                 (constant or envmap): its light would cross an unbounded medium. Put the \
                 medium inside a shape instead (a cube with a null-like boundary and \
                 <ref name=\"interior\" .../>) and leave the sensor in vacuum"
                    .into(),
            );
        }
        let light_dist = Distribution::new(emitters.iter().map(|e| e.power().mean() as f64));
        if emitters.is_empty() || light_dist.total() <= 0.0 {
            return Err("the scene has no light that emits any power".into());
        }
        Ok(World {
            bvh,
            shapes,
            camera: CameraModel::new(&scene.camera),
            emitters,
            environment,
            light_dist,
            limits: scene.limits,
            bounds: (center, radius),
            diffuse_area,
            glossy_threshold: super::lobe::DEFAULT_GLOSSY_THRESHOLD,
            split_glass: 0,
            boundary_rays: 0,
            emission_samples: 0,
            emission_pixels: Default::default(),
            media: scene.media.iter().map(Medium::new).collect(),
            camera_medium,
            emitter_media,
        })
    }

    /// One flag per pixel (row-major): whether its emission may vary over
    /// it, so that it takes `--emission-samples` ([`super::emission_mask`]);
    /// found from the scene and the camera the first time it is asked for.
    pub fn emission_pixels(&self) -> &[bool] {
        self.emission_pixels
            .get_or_init(|| super::emission_mask::varying_emission(self))
    }

    /// Whether `sp` is on a `null` BSDF (a medium's boundary): paths go
    /// straight on, and, as in Mitsuba's `volpath` (which counts only
    /// `non_null_bsdf` events), it is not a bounce against `max_depth`.
    #[inline]
    pub fn passes(&self, sp: &SurfacePoint) -> bool {
        matches!(self.shapes[sp.shape as usize].bsdf.kind, BsdfKind::Null)
    }

    /// The ray leaving `sp` in direction `dir` and its medium
    /// ([`World::medium_after`]), for a path that was in `medium`.
    #[inline]
    pub fn leave(&self, sp: &SurfacePoint, dir: Vec3, medium: Option<u16>) -> (Ray, Option<u16>) {
        (
            Ray::leaving(sp.p, sp.ng, dir),
            self.medium_after(sp, dir, medium),
        )
    }

    /// The medium of a ray leaving `sp` in direction `dir`, from a path
    /// that was in `current`: Mitsuba's rule (`is_medium_transition`,
    /// `target_medium`): a shape with media sends it into its exterior if
    /// `dir` leaves on the normal's side, else into its interior; other
    /// shapes leave the medium unchanged.
    #[inline]
    pub fn medium_after(&self, sp: &SurfacePoint, dir: Vec3, current: Option<u16>) -> Option<u16> {
        match self.shapes[sp.shape as usize].interface {
            None => current,
            Some([interior, exterior]) => {
                if dir.dot(sp.ng) > 0.0 {
                    exterior
                } else {
                    interior
                }
            }
        }
    }

    /// The surface point of `hit` on `ray`.
    #[inline]
    pub fn surface(&self, ray: &Ray, hit: &Hit) -> SurfacePoint {
        let prim = &self.bvh.prims[hit.prim as usize];
        let shape = prim.shape();
        let info = &self.shapes[shape as usize];
        let (p, mut ng, mut ns) = match *prim {
            Prim::Triangle {
                p0, e1, e2, index, ..
            } => {
                let p = p0 + e1 * hit.b1 + e2 * hit.b2;
                let ng = e1.cross(e2).normalize();
                let ns = match &info.normals {
                    Some(n) => {
                        let [a, b, c] = n[index as usize];
                        let s = (a * (1.0 - hit.b1 - hit.b2) + b * hit.b1 + c * hit.b2).normalize();
                        if s.dot(ng) < 0.0 { -s } else { s }
                    }
                    None => ng,
                };
                (p, ng, ns)
            }
            Prim::Sphere { center, radius, .. } => {
                let q = ray.o + ray.d * hit.t;
                let n = (q - center).normalize();
                // Re-project onto the sphere to remove the quadratic's rounding error.
                (center + n * radius, n, n)
            }
        };
        if info.flip {
            ng = -ng;
            ns = -ns;
        }
        let index = || match *prim {
            Prim::Triangle { index, .. } => index,
            Prim::Sphere { .. } => 0,
        };
        let uv = match &info.uv {
            None => (0.0, 0.0),
            Some(map) => map.at(index(), hit.b1, hit.b2, p),
        };
        if let Some(pm) = &info.perturb {
            ns = pm.normal(index(), p, ng, ns, uv, -ray.d);
        }
        let attr = match &info.attr {
            None => Rgb::ZERO,
            Some(map) => map.at(index(), hit.b1, hit.b2),
        };
        SurfacePoint {
            p,
            ng,
            ns,
            shape,
            uv,
            attr,
        }
    }
}

/// The render-ready `roughplastic` of a shape's BSDF, or of the one inside
/// its blend or mask. A blend of two different rough plastics is refused:
/// a shape holds one set of coat tables.
fn shape_rough_plastic(
    s: &Shape,
    coats: &mut Vec<RoughPlastic>,
) -> Result<Option<RoughPlastic>, String> {
    let mut found: Vec<&BsdfKind> = Vec::new();
    for k in s.bsdf.kind.leaves() {
        if matches!(k, BsdfKind::RoughPlastic { .. }) && !found.contains(&k) {
            found.push(k);
        }
    }
    match found.as_slice() {
        [] => Ok(None),
        [one] => Ok(rough_plastic(one, coats)),
        _ => Err(format!(
            "the shape at {} blends two different roughplastic BSDFs, which the built-in backend does not support; make them one",
            s.origin
        )),
    }
}

/// The render-ready `roughplastic` of a BSDF, if it is one; `coats` keeps
/// the ones built so far, as their tables take about 0.1 s to integrate.
fn rough_plastic(kind: &BsdfKind, coats: &mut Vec<RoughPlastic>) -> Option<RoughPlastic> {
    let BsdfKind::RoughPlastic {
        distribution,
        alpha,
        diffuse_reflectance,
        specular_reflectance,
        eta,
        nonlinear,
    } = kind
    else {
        return None;
    };
    let same_coat = |c: &&RoughPlastic| {
        c.microfacet.distribution == *distribution
            && c.microfacet.alpha_u == *alpha
            && c.eta == *eta
    };
    let mut b = match coats.iter().find(same_coat) {
        Some(c) => *c,
        None => {
            let c = RoughPlastic::new(
                *distribution,
                *alpha,
                diffuse_reflectance.mean(),
                specular_reflectance.mean(),
                *eta,
                *nonlinear,
            );
            coats.push(c);
            c
        }
    };
    // The tables depend on the coat alone; the reflectances are looked up
    // per hit (they may be textures).
    b.diffuse_reflectance = diffuse_reflectance.mean();
    b.specular_reflectance = specular_reflectance.mean();
    b.nonlinear = *nonlinear;
    Some(b)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::scene::Lens;

    fn camera(lens: Option<Lens>) -> CameraModel {
        CameraModel::new(&Camera {
            to_world: Transform::IDENTITY,
            orthographic: false,
            fov: 40.0,
            fov_axis: FovAxis::X,
            near_clip: 0.01,
            width: 32,
            height: 24,
            samples_per_pixel: 1,
            lens,
        })
    }

    /// Every lens sample of a pixel passes through the pinhole ray's point
    /// on the focus plane; the origins lie on the aperture disk; a zero
    /// aperture is the pinhole exactly.
    #[test]
    fn thin_lens_rays_meet_on_the_focus_plane() {
        let pin = camera(None);
        let lens = camera(Some(Lens {
            aperture_radius: 0.2,
            focus_distance: 3.0,
        }));
        assert!(!pin.has_lens() && lens.has_lens());
        for (fx, fy) in [(3.5, 7.25), (16.0, 12.0), (31.9, 0.1)] {
            let p = pin.ray(fx, fy, (0.5, 0.5));
            let t = 3.0 / p.d.z;
            let focus = p.o + p.d * (t - 0.01 / p.d.z);
            for u in [(0.1, 0.2), (0.9, 0.5), (0.5, 0.99), (0.0, 0.0)] {
                let r = lens.ray(fx, fy, u);
                let at = r.o + r.d * ((3.0 - r.o.z) / r.d.z);
                assert!((at - focus).length() < 1e-4, "{u:?}: {at:?} vs {focus:?}");
                // Back along the ray to local z = 0: on the aperture disk.
                let start = r.o - r.d * (r.o.z / r.d.z);
                assert!((start.x * start.x + start.y * start.y).sqrt() <= 0.2 + 1e-5);
                assert!((r.o.z - 0.01).abs() < 1e-6, "starts on the near plane");
            }
        }
        let zero = camera(Some(Lens {
            aperture_radius: 0.0,
            focus_distance: 3.0,
        }));
        let (a, b) = (
            zero.ray(5.0, 6.0, (0.3, 0.8)),
            pin.ray(5.0, 6.0, (0.5, 0.5)),
        );
        assert_eq!((a.o, a.d), (b.o, b.d));
    }

    /// Mitsuba's orthographic `sample_ray` (scalar_rgb, 3.9.1), from:
    ///
    /// ```python
    /// s = mi.load_string("""<scene version="3.0.0"><sensor type="orthographic">
    ///   <float name="near_clip" value="0.25"/>
    ///   <transform name="to_world"><scale x="0.5" y="0.5" z="2"/>
    ///     <rotate y="1" angle="30"/><translate x="1"/></transform>
    ///   <film type="hdrfilm"><integer name="width" value="6"/>
    ///     <integer name="height" value="9"/></film></sensor></scene>""").sensors()[0]
    /// for (fx, fy) in [(0, 0), (6, 9), (1.5, 4.5), (5.25, 8.75)]:
    ///     r, _ = s.sample_ray(0, 0, mi.Point2f(fx / 6, fy / 9), mi.Point2f(0.5, 0.5))
    ///     print(fx, fy, r.o, r.d)
    /// ```
    #[test]
    fn orthographic_rays_match_mitsuba() {
        // XML order: scale first, then rotate, then translate.
        let to_world = Transform::translate([1.0, 0.0, 0.0]).then_after(
            &Transform::rotate([0.0, 1.0, 0.0], 30.0)
                .then_after(&Transform::scale([0.5, 0.5, 2.0])),
        );
        let cam = CameraModel::new(&Camera {
            to_world,
            orthographic: true,
            fov: 90.0,
            fov_axis: FovAxis::X,
            near_clip: 0.25,
            width: 6,
            height: 9,
            samples_per_pixel: 1,
            lens: None,
        });
        #[rustfmt::skip]
        let want: [(f32, f32, [f32; 3]); 4] = [
            (0.0, 0.0, [1.683013, 0.7499999, 0.1830127]),
            (6.0, 9.0, [0.8169875, -0.7499998, 0.6830126]),
            (1.5, 4.5, [1.466506, 5.960464e-08, 0.3080127]),
            (5.25, 8.75, [0.9252406, -0.7083331, 0.6205126]),
        ];
        let d = vec3(0.5, 0.0, 0.8660254);
        for (fx, fy, o) in want {
            let r = cam.ray(fx, fy, (0.5, 0.5));
            let o = vec3(o[0], o[1], o[2]);
            assert!(
                (r.o - o).length() < 1e-5,
                "({fx}, {fy}): {:?} vs {o:?}",
                r.o
            );
            assert!((r.d - d).length() < 1e-6, "{:?}", r.d);
        }
        // A pixel is 1/6 of the view width 2 x 0.5, at any distance.
        assert!((cam.pixel_footprint(1.0) - 1.0 / 6.0).abs() < 1e-6);
        assert_eq!(cam.pixel_footprint(7.0), cam.pixel_footprint(1.0));
    }
}
