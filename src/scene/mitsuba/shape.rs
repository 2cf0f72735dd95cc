//! `<shape>` → [`Shape`]: its geometry, its BSDF (nested or a `<ref>`;
//! default diffuse 0.5), its nested `area` emitter and its `interior` and
//! `exterior` media (`medium.rs`).
//!
//! Every shape takes `to_world` and `flip_normals`.
//! * `rectangle`, `cube`, `disk`: Mitsuba's, tessellated and flat
//!   ([`crate::scene::shapes`]).
//! * `sphere`: `center`, `radius` (default 1); `to_world` may only rotate,
//!   translate and scale uniformly. A mirrored sphere gets its normals
//!   flipped, as Mitsuba's does (src/shapes/sphere.cpp: a negative
//!   polar-decomposition scale toggles `flip_normals`). Its uv is that of
//!   the object-space point, so a rotated or mirrored texture turns with it
//!   ([`crate::scene::Geometry::Sphere`]'s `axes`).
//! * `obj`, `ply`: `filename` (relative to the scene file), `face_normals`,
//!   `flip_tex_coords` (v → 1 − v; Mitsuba's defaults: true for OBJ, false
//!   for PLY). Files without normals get Mitsuba's angle-weighted vertex
//!   normals unless `face_normals` is true.
//! * `serialized`: `filename`, `shape_index` (default 0), `face_normals`;
//!   uvs as stored (Mitsuba's serialized.cpp takes no `flip_tex_coords` or
//!   `max_smooth_angle`, so they are refused as unused properties).
//! * `shapegroup` and `instance`: `shape_group.rs`.
//!
//! * `cylinder`: `p0`, `p1`, `radius` (defaults 0, +z, 1) after
//!   `to_world`, as Mitsuba's; open ends; tessellated finely with radial
//!   vertex normals ([`crate::scene::shapes::cylinder`]). Elliptic,
//!   sheared, mirrored or textured cylinders are refused.
//!
//! A mesh `to_world` with a negative determinant (a mirror) reverses every
//! triangle so that the winding normal stays the transformed outward normal
//! (what Mitsuba's analytic rectangle and disk do).

use roxmltree::Node;

use super::medium::Boundary;
use super::props::Element;
use super::{Loader, SceneError};
use crate::math::{Transform, Vec3, vec3};
use crate::scene::{
    Bsdf, BsdfKind, Geometry, Mesh, MeshAttribute, Rgb, Shape, WORLD_AXES, mesh, shapes,
};

const SHAPE_TYPES: &[&str] = &[
    "rectangle",
    "cube",
    "disk",
    "sphere",
    "cylinder",
    "obj",
    "ply",
    "serialized",
];

impl<'a> Loader<'a> {
    /// A shape at the top level of the scene.
    pub(super) fn shape(&mut self, node: Node<'a, 'a>) -> Result<Shape, SceneError> {
        self.shape_in(node, &Transform::IDENTITY)
    }

    /// A shape placed by `outer` after its own `to_world` (an instance's
    /// transform, for a shape of a shapegroup; identity otherwise).
    pub(super) fn shape_in(
        &mut self,
        node: Node<'a, 'a>,
        outer: &Transform,
    ) -> Result<Shape, SceneError> {
        let ty = self.type_among(node, "shape", SHAPE_TYPES)?;
        let el = self.element(node)?;
        let to_world = outer.then_after(&el.to_world()?);
        let mut flip_normals = el.get_bool("flip_normals")?.unwrap_or(false);
        let (bsdf, emission, media) = self.shape_children(&el)?;
        let geometry = match ty.as_str() {
            "sphere" => {
                let (sphere, mirrored) = sphere(&el, &to_world)?;
                // mirror or negative radius: Mitsuba flips the normals
                flip_normals ^= mirrored;
                sphere
            }
            "obj" | "ply" | "serialized" => Geometry::Mesh(self.mesh_file(&el, &ty, &to_world)?),
            "cylinder" => {
                if bsdf.as_ref().is_some_and(Bsdf::needs_uv) {
                    return self.fail(node, "a textured cylinder is not supported (no uvs)");
                }
                let t = cylinder_to_world(&el, &to_world)?;
                Geometry::Mesh(self.world_mesh(node, shapes::cylinder(), &t, false)?)
            }
            builtin => {
                el.reject_unused("to_world, flip_normals")?;
                if builtin == "disk" && bsdf.as_ref().is_some_and(|b| b.perturb.is_some()) {
                    return self.fail(
                        node,
                        "a normalmap or bumpmap on a disk is not supported (its polar uv has no dp/du here); use a rectangle or a mesh",
                    );
                }
                let local = match builtin {
                    "rectangle" => shapes::rectangle(),
                    "cube" => shapes::cube(),
                    _ => shapes::disk(),
                };
                Geometry::Mesh(self.world_mesh(node, local, &to_world, true)?)
            }
        };
        if let Some(b) = &bsdf {
            self.check_attributes(node, &b.kind, &geometry)?;
        }
        if let Geometry::Sphere { center, radius, .. } = &geometry {
            let reach = center.abs().max_elem() as f64 + radius.abs() as f64;
            if !reach.is_finite() || reach > shapes::COORDINATE_LIMIT {
                return self.fail(node, shapes::out_of_range("the sphere", reach));
            }
        }
        Ok(Shape {
            geometry,
            bsdf: bsdf.unwrap_or(Bsdf {
                kind: BsdfKind::Diffuse {
                    reflectance: Vec3::splat(0.5).into(),
                },
                two_sided: false,
                perturb: None,
            }),
            emission,
            flip_normals,
            interior: media.interior,
            exterior: media.exterior,
            origin: self.origin(node),
        })
    }

    /// The mesh attributes the BSDF's `mesh_attribute` textures read must
    /// be the mesh's (Mitsuba fails at render time; here at load), and at
    /// most one per BSDF.
    fn check_attributes(
        &self,
        node: Node,
        kind: &BsdfKind,
        geometry: &Geometry,
    ) -> Result<(), SceneError> {
        let wanted = kind.attributes();
        let Some(&first) = wanted.first() else {
            return Ok(());
        };
        if wanted.len() > 1 {
            return self.fail(
                node,
                "a BSDF reading both vertex_color and face_color is not supported; use one",
            );
        }
        let name = match first {
            MeshAttribute::VertexColor => "vertex_color",
            MeshAttribute::FaceColor => "face_color",
        };
        let has = match geometry {
            Geometry::Mesh(m) => match first {
                MeshAttribute::VertexColor => m.vertex_colors.is_some(),
                MeshAttribute::FaceColor => m.face_colors.is_some(),
            },
            Geometry::Sphere { .. } => false,
        };
        if has {
            return Ok(());
        }
        self.fail(
            node,
            format!("the BSDF reads the mesh attribute '{name}', which this shape does not have (a PLY with r, g, b (or red, green, blue) {} properties has it)",
                if first == MeshAttribute::VertexColor { "vertex" } else { "face" }),
        )
    }

    /// The shape's BSDF, area emission and media, each at most once.
    fn shape_children(
        &mut self,
        el: &Element<'a>,
    ) -> Result<(Option<Bsdf>, Option<Rgb>, Boundary), SceneError> {
        let (mut bsdf, mut emission, mut media) = (None, None, Boundary::default());
        for c in el.nested.iter().copied() {
            let target = self.resolve(c)?;
            match target.tag_name().name() {
                "bsdf" => {
                    if bsdf.is_some() {
                        return self.fail(c, "the shape already has a BSDF");
                    }
                    bsdf = Some(self.nested(target, Self::bsdf)?);
                }
                "emitter" => {
                    if emission.is_some() {
                        return self.fail(c, "the shape already has an emitter");
                    }
                    if c != target && target.attribute("type") != Some("area") {
                        let msg = "a shape's emitter must be an area emitter";
                        return Err(self.misplaced(c, target, msg));
                    }
                    emission = Some(self.area_emitter(target)?);
                }
                "medium" => self.shape_medium(c, target, &mut media)?,
                _ => {
                    let msg = "a <shape> may only contain a <bsdf>, an area <emitter> and interior/exterior <medium>s (or <ref>s to them)";
                    return Err(self.misplaced(c, target, msg));
                }
            }
        }
        Ok((bsdf, emission, media))
    }

    /// An `obj`, `ply` or `serialized` mesh file, in world space.
    fn mesh_file(
        &mut self,
        el: &Element<'a>,
        ty: &str,
        to_world: &Transform,
    ) -> Result<Mesh, SceneError> {
        let node = el.node;
        let Some(filename) = el.get_string("filename")? else {
            return self.fail(node, "missing property 'filename'");
        };
        let face_normals = el.get_bool("face_normals")?.unwrap_or(false);
        let shape_index = if ty == "serialized" {
            self.shape_index(el)?
        } else {
            0
        };
        let flip_uv = if ty == "serialized" {
            el.reject_unused("filename, shape_index, face_normals, to_world, flip_normals")?;
            false
        } else {
            // The OBJ reader flips v, Mitsuba's default for OBJ; PLY's is not to.
            let flip = el.get_bool("flip_tex_coords")?.unwrap_or(ty == "obj") != (ty == "obj");
            el.reject_unused("filename, face_normals, flip_tex_coords, to_world, flip_normals")?;
            flip
        };
        let path = self.resolver.resolve(&filename);
        if path.exists() && !path.is_file() {
            return el.fail_at_property(
                "filename",
                format!(
                    "mesh file '{filename}' ({}) is not a regular file",
                    path.display()
                ),
            );
        }
        if !path.is_file() {
            return self.fail(
                node,
                format!(
                    "mesh file '{filename}' not found (looked for {})",
                    path.display()
                ),
            );
        }
        let raw = match ty {
            "obj" => mesh::load_obj(&path),
            "ply" => mesh::load_ply(&path),
            _ => mesh::load_serialized(&path, shape_index),
        }
        .map_err(|e| self.err(node, format!("{}: {e}", path.display())))?;
        let mut raw = raw;
        if flip_uv {
            raw.uvs
                .iter_mut()
                .flatten()
                .for_each(|uv| uv[1] = 1.0 - uv[1]);
        }
        self.world_mesh(node, raw, to_world, face_normals)
    }

    /// A serialized shape's `shape_index`: a non-negative integer (Mitsuba:
    /// "shape index must be nonnegative").
    fn shape_index(&self, el: &Element<'a>) -> Result<u32, SceneError> {
        match el.get_int("shape_index")? {
            None => Ok(0),
            Some(i) if (0..=u32::MAX as i64).contains(&i) => Ok(i as u32),
            Some(i) => el.fail_at_property(
                "shape_index",
                format!("shape_index must be a non-negative index into the file's shapes, not {i}"),
            ),
        }
    }

    /// [`shapes::world_mesh`], its errors at `node` and its dropped
    /// triangles a warning.
    fn world_mesh(
        &mut self,
        node: Node,
        local: Mesh,
        to_world: &Transform,
        face_normals: bool,
    ) -> Result<Mesh, SceneError> {
        let before = local.triangles.len();
        let (mesh, dropped) =
            shapes::world_mesh(local, to_world, face_normals).map_err(|msg| self.err(node, msg))?;
        if dropped > 0 {
            self.warn(
                node,
                format!("dropped {dropped} degenerate (zero-area) triangles of {before}"),
            );
        }
        Ok(mesh)
    }
}

/// A cylinder's object-to-world map, as Mitsuba's (src/shapes/cylinder.cpp):
/// to_world · translate(p0) · frame(p1 − p0) · scale(radius, radius,
/// |p1 − p0|), defaults p0 = 0, p1 = +z, radius 1. A mirror is refused.
fn cylinder_to_world(el: &Element, to_world: &Transform) -> Result<Transform, SceneError> {
    let p0 = el.get_xyz("p0")?.unwrap_or([0.0; 3]);
    let p1 = el.get_xyz("p1")?.unwrap_or([0.0, 0.0, 1.0]);
    let radius = el.get_float("radius")?.unwrap_or(1.0);
    el.reject_unused("p0, p1, radius, to_world, flip_normals")?;
    let d: [f64; 3] = std::array::from_fn(|i| p1[i] - p0[i]);
    let length = (d[0] * d[0] + d[1] * d[1] + d[2] * d[2]).sqrt();
    if !(length > 0.0 && length.is_finite()) {
        return el.fail(el.node, "the cylinder's p0 and p1 coincide");
    }
    if !(radius > 0.0 && radius.is_finite()) {
        return el.fail(
            el.node,
            format!("the cylinder's radius must be positive, not {radius}"),
        );
    }
    let w = vec3(
        (d[0] / length) as f32,
        (d[1] / length) as f32,
        (d[2] / length) as f32,
    );
    // Any right-handed frame around the axis: the tessellation's seam is
    // all that depends on it.
    let (u, v) = w.basis();
    let col = |a: Vec3, k: f64| [a.x as f64 * k, a.y as f64 * k, a.z as f64 * k];
    let (cu, cv) = (col(u, radius), col(v, radius));
    let cw = d;
    let frame = Transform::from_rows([
        cu[0], cv[0], cw[0], p0[0], //
        cu[1], cv[1], cw[1], p0[1], //
        cu[2], cv[2], cw[2], p0[2], //
        0.0, 0.0, 0.0, 1.0,
    ]);
    let t = to_world.then_after(&frame);
    // Mitsuba keeps the cylinder circular (radius = |to_world · x|) and
    // only warns about a shear or unequal radial scale; refuse them.
    let col = |j: usize| [t.m[0][j], t.m[1][j], t.m[2][j]];
    let dot = |a: [f64; 3], b: [f64; 3]| a[0] * b[0] + a[1] * b[1] + a[2] * b[2];
    let (c0, c1, c2) = (col(0), col(1), col(2));
    let (r0, r1) = (dot(c0, c0).sqrt(), dot(c1, c1).sqrt());
    let tol = 1e-4 * r0;
    let sheared = dot(c0, c1).abs() > tol * r0
        || dot(c0, c2).abs() > tol * dot(c2, c2).sqrt()
        || dot(c1, c2).abs() > tol * dot(c2, c2).sqrt();
    if (r0 - r1).abs() > tol || sheared {
        return el.fail(
            el.node,
            "to_world makes the cylinder elliptic or shears it (Mitsuba keeps it circular); scale both radial axes alike",
        );
    }
    if t.det3() < 0.0 {
        return el.fail(
            el.node,
            "a mirrored cylinder (to_world with a negative determinant) is not supported",
        );
    }
    Ok(t)
}

/// The sphere in world space, whether `to_world` mirrors it, and whether
/// it keeps the axes (only translates and scales: uv in world axes is
/// Mitsuba's).
fn sphere(el: &Element, to_world: &Transform) -> Result<(Geometry, bool), SceneError> {
    let center = el.get_xyz("center")?.unwrap_or([0.0; 3]);
    let radius = el.get_float("radius")?.unwrap_or(1.0);
    el.reject_unused("center, radius, to_world, flip_normals")?;
    // Mitsuba (src/shapes/sphere.cpp): to_world · translate(center) · scale(radius)
    let t = to_world
        .then_after(&Transform::translate(center))
        .then_after(&Transform::scale([radius; 3]));
    let col = |j: usize| [t.m[0][j], t.m[1][j], t.m[2][j]];
    let dot = |a: [f64; 3], b: [f64; 3]| a[0] * b[0] + a[1] * b[1] + a[2] * b[2];
    let (c0, c1, c2) = (col(0), col(1), col(2));
    let l = [dot(c0, c0).sqrt(), dot(c1, c1).sqrt(), dot(c2, c2).sqrt()];
    let tol = 1e-4 * l[0];
    let similar = l.iter().all(|&x| (x - l[0]).abs() <= tol)
        && [dot(c0, c1), dot(c0, c2), dot(c1, c2)]
            .iter()
            .all(|d| d.abs() <= tol * l[0]);
    if l[0] <= 0.0 || !l[0].is_finite() {
        return el.fail(el.node, "the sphere has zero radius");
    }
    if !similar {
        return el.fail(
            el.node,
            "to_world scales the sphere non-uniformly (or shears it); only uniform scale, rotation and translation are supported",
        );
    }
    let aligned = (0..3).all(|i| (0..3).all(|j| (i == j) || t.m[i][j].abs() <= tol))
        && (0..3).all(|i| t.m[i][i] > 0.0);
    let axes = if aligned {
        WORLD_AXES
    } else {
        [0, 1, 2].map(|j| {
            let c = col(j);
            vec3(c[0] as f32, c[1] as f32, c[2] as f32).normalize()
        })
    };
    let sphere = Geometry::Sphere {
        center: t.point(Vec3::ZERO),
        radius: l[0] as f32,
        axes,
    };
    Ok((sphere, t.det3() < 0.0))
}

#[cfg(test)]
mod tests {
    use super::super::test_support::*;
    use crate::scene::shapes::DISK_SEGMENTS;

    #[test]
    fn cube_is_closed_and_outward_even_when_mirrored() {
        for tf in [
            "",
            r#"<transform name="to_world"><scale x="-1" y="2"/><translate x="5"/></transform>"#,
        ] {
            let s = ok(&format!("<shape type=\"cube\">{tf}</shape>"));
            let m = mesh(&s.shapes[0]);
            // four vertices per face, for the faces' uvs
            assert_eq!((m.positions.len(), m.triangles.len()), (24, 12));
            assert!(m.normals.is_none() && m.uvs.as_ref().unwrap().len() == 24);
            let center = m.positions.iter().fold(Vec3::ZERO, |a, &p| a + p) / 24.0;
            let mut area_normal = Vec3::ZERO;
            for &t in &m.triangles {
                let p = t.map(|i| m.positions[i as usize]);
                let centroid = (p[0] + p[1] + p[2]) / 3.0;
                let n = winding_normal(m, t);
                assert!(
                    n.dot(centroid - center) > 0.0,
                    "inward triangle {t:?} with {tf}"
                );
                // a face normal is axis-aligned
                assert_eq!(n.abs().max_elem(), n.length());
                area_normal += n;
            }
            assert!(area_normal.length() < 1e-4, "not closed: {area_normal:?}");
        }
    }

    #[test]
    fn rectangle_and_disk() {
        let s = ok(
            r#"<shape type="disk"/><shape type="rectangle"><boolean name="flip_normals" value="true"/></shape>
                      <shape type="rectangle"><transform name="to_world"><scale z="-1"/></transform></shape>"#,
        );
        let d = mesh(&s.shapes[0]);
        assert_eq!(d.triangles.len(), DISK_SEGMENTS);
        let area: f32 = d
            .triangles
            .iter()
            .map(|&t| winding_normal(d, t).z * 0.5)
            .sum();
        assert!(
            (area as f64 - std::f64::consts::PI).abs() < 2e-4 * std::f64::consts::PI,
            "{area}"
        );
        assert!(
            d.positions
                .iter()
                .all(|p| p.z == 0.0 && p.length() <= 1.0 + 1e-6)
        );
        let r = mesh(&s.shapes[1]);
        assert!(s.shapes[1].flip_normals);
        let area: f32 = r
            .triangles
            .iter()
            .map(|&t| winding_normal(r, t).z * 0.5)
            .sum();
        assert!((area - 4.0).abs() < 1e-6);
        // mirrored in z: the normal follows the mirror, as Mitsuba's rectangle does
        let m = mesh(&s.shapes[2]);
        assert!(m.triangles.iter().all(|&t| winding_normal(m, t).z < 0.0));
    }

    /// Placement and errors; the surface itself is checked against
    /// Mitsuba's ray_intersect in render/shape_tests.rs.
    #[test]
    fn cylinders() {
        use crate::scene::shapes::CYLINDER_SEGMENTS;
        let s = ok(
            r#"<shape type="cylinder"><point name="p0" value="1, 0, 0"/><point name="p1" value="1, 0, 3"/>
            <float name="radius" value="0.5"/></shape>"#,
        );
        let Geometry::Mesh(m) = &s.shapes[0].geometry else {
            panic!("a mesh")
        };
        assert_eq!(m.triangles.len(), 2 * CYLINDER_SEGMENTS);
        for (p, n) in m.positions.iter().zip(m.normals.as_ref().unwrap()) {
            let radial = vec3(p.x - 1.0, p.y, 0.0);
            assert!((radial.length() - 0.5).abs() < 1e-6 && (p.z == 0.0 || p.z == 3.0));
            assert!((*n - radial * 2.0).length() < 1e-5, "{n:?}");
        }
        for (body, needle) in [
            (
                r#"<point name="p1" value="0, 0, 0"/>"#,
                "p0 and p1 coincide",
            ),
            (
                r#"<float name="radius" value="-1"/>"#,
                "radius must be positive",
            ),
            (
                r#"<transform name="to_world"><scale x="-1"/></transform>"#,
                "mirrored cylinder",
            ),
            (
                r#"<float name="height" value="1"/>"#,
                "has no property 'height'",
            ),
            (
                r#"<bsdf type="diffuse"><texture name="reflectance" type="checkerboard"/></bsdf>"#,
                "textured cylinder",
            ),
        ] {
            fails_with(&format!(r#"<shape type="cylinder">{body}</shape>"#), needle);
        }
    }

    #[test]
    fn spheres() {
        let s = ok(
            r#"<shape type="sphere"><point name="center" value="1, 0, 0"/><float name="radius" value="2"/></shape>
                      <shape type="sphere"><transform name="to_world"><scale value="3"/><rotate y="1" angle="30"/><translate value="0, 1, 2"/></transform><float name="radius" value="0.5"/></shape>
                      <shape type="sphere"><transform name="to_world"><scale value="2"/><translate x="1"/></transform><point name="center" x="1"/></shape>
                      <shape type="sphere"><transform name="to_world"><scale x="-1"/></transform></shape>"#,
        );
        assert_eq!(
            s.shapes[0].geometry,
            Geometry::Sphere {
                center: vec3(1.0, 0.0, 0.0),
                radius: 2.0,
                axes: crate::scene::WORLD_AXES,
            }
        );
        let Geometry::Sphere {
            center,
            radius,
            axes,
        } = s.shapes[1].geometry
        else {
            panic!()
        };
        assert!(close(center, vec3(0.0, 1.0, 2.0)) && (radius - 1.5).abs() < 1e-6);
        // rotated 30° about y: its object axes turn with it (its uv does)
        let (c, s30) = (30f32.to_radians().cos(), 30f32.to_radians().sin());
        let want = [vec3(c, 0.0, -s30), vec3(0.0, 1.0, 0.0), vec3(s30, 0.0, c)];
        assert!((0..3).all(|k| close(axes[k], want[k])), "{axes:?}");
        // the center is transformed too: (1,0,0) -> scale 2 -> (2,0,0) -> +x -> (3,0,0)
        let Geometry::Sphere { center, radius, .. } = s.shapes[2].geometry else {
            panic!()
        };
        assert!(close(center, vec3(3.0, 0.0, 0.0)) && radius == 2.0);
        // mirrored: Mitsuba flips the sphere's normals, and its uv is that
        // of the mirrored object-space point
        assert!(!s.shapes[0].flip_normals && s.shapes[3].flip_normals);
        let Geometry::Sphere { axes, .. } = s.shapes[3].geometry else {
            panic!()
        };
        assert_eq!(axes[0], vec3(-1.0, 0.0, 0.0));
        fails_with(
            r#"<shape type="sphere"><transform name="to_world"><scale x="2"/></transform></shape>"#,
            "non-uniformly",
        );
        fails_with(
            r#"<shape type="sphere"><float name="radius" value="0"/></shape>"#,
            "zero radius",
        );
    }

    #[test]
    fn obj_meshes_through_the_scene() {
        let dir = tempfile::tempdir().unwrap();
        std::fs::create_dir(dir.path().join("meshes")).unwrap();
        // a quad with normals (+z), written with negative indices
        write(
            dir.path(),
            "meshes/quad.obj",
            b"v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nvn 0 0 1\nf -4//1 -3//1 -2//1 -1//1\n",
        );
        // a tetrahedron without normals, plus a degenerate triangle
        write(
            dir.path(),
            "tet.obj",
            b"v 0 0 0\nv 1 0 0\nv 0 1 0\nv 0 0 1\nf 1 3 2\nf 1 2 4\nf 1 4 3\nf 2 3 4\nf 1 1 2\n",
        );
        let xml = with(
            r#"<shape type="obj"><string name="filename" value="meshes/quad.obj"/>
                 <transform name="to_world"><scale x="2"/><rotate x="1" angle="90"/></transform></shape>
               <shape type="obj"><string name="filename" value="meshes/quad.obj"/><boolean name="face_normals" value="true"/></shape>
               <shape type="obj"><string name="filename" value="tet.obj"/></shape>
               <shape type="obj"><string name="filename" value="tet.obj"/><transform name="to_world"><scale z="-1"/></transform></shape>"#,
        );
        let s = load_in(dir.path(), &xml, &[]).unwrap_or_else(|e| panic!("{e}"));
        let q = mesh(&s.shapes[0]);
        assert_eq!(q.triangles.len(), 2);
        // rotating +z by 90° about x gives -y; the normals are unit
        assert!(
            q.normals
                .as_ref()
                .unwrap()
                .iter()
                .all(|&n| close(n, vec3(0.0, -1.0, 0.0)))
        );
        assert!(
            q.positions.iter().any(|&p| close(p, vec3(2.0, 0.0, 1.0))),
            "{:?}",
            q.positions
        );
        assert!(
            q.triangles
                .iter()
                .all(|&t| winding_normal(q, t).normalize().dot(vec3(0.0, -1.0, 0.0)) > 0.999)
        );
        assert!(mesh(&s.shapes[1]).normals.is_none());
        // computed (angle-weighted) normals point away from the tetrahedron
        for sh in &s.shapes[2..] {
            let t = mesh(sh);
            assert_eq!(t.triangles.len(), 4);
            let center = t.positions.iter().fold(Vec3::ZERO, |a, &p| a + p) / 4.0;
            for (p, n) in t.positions.iter().zip(t.normals.as_ref().unwrap()) {
                assert!(
                    (n.length() - 1.0).abs() < 1e-5 && n.dot(*p - center) > 0.0,
                    "{p:?} {n:?}"
                );
            }
            for &tri in &t.triangles {
                let p = tri.map(|i| t.positions[i as usize]);
                assert!(winding_normal(t, tri).dot((p[0] + p[1] + p[2]) / 3.0 - center) > 0.0);
            }
        }
        let degenerate: Vec<&String> = s
            .warnings
            .iter()
            .filter(|w| w.contains("degenerate"))
            .collect();
        assert_eq!(degenerate.len(), 2, "{:?}", s.warnings);
        assert!(
            degenerate[0].contains("dropped 1 degenerate")
                && degenerate[0].starts_with("scene.xml:")
        );
        // the vertex normal of the origin corner is the angle-weighted mean of the three
        // axis-aligned faces meeting there (each with a 90° angle): -(1,1,1)/√3
        let t = mesh(&s.shapes[2]);
        let i = t.positions.iter().position(|p| *p == Vec3::ZERO).unwrap();
        assert!(close(
            t.normals.as_ref().unwrap()[i],
            vec3(-1.0, -1.0, -1.0).normalize()
        ));
    }

    #[test]
    fn mesh_file_errors_name_the_file_and_the_element() {
        let dir = tempfile::tempdir().unwrap();
        write(
            dir.path(),
            "nan.obj",
            b"v 0 0 0\nv nan 0 0\nv 0 1 0\nf 1 2 3\n",
        );
        write(dir.path(), "empty.obj", b"# nothing\nv 0 0 0\n");
        write(
            dir.path(),
            "flat.obj",
            b"v 0 0 0\nv 1 0 0\nv 2 0 0\nf 1 2 3\n",
        );
        write(dir.path(), "points.ply", b"ply\nformat ascii 1.0\nelement vertex 1\nproperty float x\nproperty float y\nproperty float z\nelement face 0\nproperty list uchar int vertex_indices\nend_header\n0 0 0\n");
        let case = |shape: &str, needles: &[&str]| {
            let xml = with(&format!("\n\n{shape}"));
            let e = load_in(dir.path(), &xml, &[]).expect_err(shape);
            assert_eq!(e.line, line_of(&xml, "<shape"), "{e}");
            for n in needles {
                assert!(e.to_string().contains(n), "expected '{n}' in: {e}");
            }
        };
        case(
            r#"<shape type="obj"><string name="filename" value="nan.obj"/></shape>"#,
            &["nan.obj", "line 2", "not finite"],
        );
        case(
            r#"<shape type="obj"><string name="filename" value="missing.obj"/></shape>"#,
            &["'missing.obj' not found", "missing.obj)"],
        );
        case(
            r#"<shape type="obj"><string name="filename" value="empty.obj"/></shape>"#,
            &["no faces"],
        );
        case(
            r#"<shape type="obj"><string name="filename" value="flat.obj"/></shape>"#,
            &["all 1 triangles", "degenerate"],
        );
        case(
            r#"<shape type="ply"><string name="filename" value="points.ply"/></shape>"#,
            &["no faces"],
        );
        case(
            r#"<shape type="ply"><string name="filename" value="nan.obj"/></shape>"#,
            &["not a PLY"],
        );
        case(r#"<shape type="obj"/>"#, &["missing property 'filename'"]);
    }

    #[test]
    fn ply_meshes_through_the_scene() {
        let dir = tempfile::tempdir().unwrap();
        let mut b = b"ply\nformat binary_big_endian 1.0\nelement vertex 4\nproperty double x\nproperty double y\nproperty double z\nproperty float nx\nproperty float ny\nproperty float nz\nelement face 1\nproperty list uchar uint vertex_indices\nend_header\n".to_vec();
        for p in [
            [0.0f64, 0.0, 0.0],
            [1.0, 0.0, 0.0],
            [1.0, 1.0, 0.0],
            [0.0, 1.0, 0.0],
        ] {
            p.iter().for_each(|c| b.extend(c.to_be_bytes()));
            [0.0f32, 0.0, 3.0]
                .iter()
                .for_each(|c| b.extend(c.to_be_bytes()));
        }
        b.push(4);
        [0u32, 1, 2, 3]
            .iter()
            .for_each(|i| b.extend(i.to_be_bytes()));
        write(dir.path(), "quad.ply", &b);
        let xml = with(
            r#"<shape type="ply"><string name="filename" value="quad.ply"/><transform name="to_world"><translate z="1"/></transform></shape>"#,
        );
        let s = load_in(dir.path(), &xml, &[]).unwrap_or_else(|e| panic!("{e}"));
        let m = mesh(&s.shapes[0]);
        assert_eq!(m.triangles, vec![[0, 1, 2], [0, 2, 3]]);
        assert_eq!(m.positions[2], vec3(1.0, 1.0, 1.0));
        assert_eq!(m.normals.as_ref().unwrap()[0], vec3(0.0, 0.0, 1.0));
    }

    /// `serialized` through the scene: shape_index, face_normals, the file
    /// resolver, and errors naming the element and the file. (The reader
    /// itself is checked against Mitsuba in mesh/serialized_tests.rs.)
    #[test]
    fn serialized_meshes_through_the_scene() {
        let data = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data/serialized");
        let shape = |body: &str| {
            format!(
                "<shape type=\"serialized\"><string name=\"filename\" value=\"shapes.serialized\"/>{body}</shape>"
            )
        };
        let s = load_in(
            &data,
            &with(&format!(
                "{}{}{}",
                shape(""),
                shape(r#"<integer name="shape_index" value="1"/>"#),
                shape(r#"<integer name="shape_index" value="0"/><boolean name="face_normals" value="true"/>"#)
            )),
            &[],
        )
        .unwrap_or_else(|e| panic!("{e}"));
        let (quad, tet, flat) = (mesh(&s.shapes[0]), mesh(&s.shapes[1]), mesh(&s.shapes[2]));
        assert_eq!((quad.triangles.len(), tet.triangles.len()), (2, 4));
        assert!(quad.uvs.is_some() && tet.uvs.is_none());
        assert!(flat.normals.is_none() && flat.positions == quad.positions);
        for (body, needle) in [
            (
                r#"<integer name="shape_index" value="-1"/>"#,
                "shape_index must be a non-negative",
            ),
            (
                r#"<integer name="shape_index" value="7"/>"#,
                "shape_index 7 is out of range",
            ),
            (
                r#"<float name="max_smooth_angle" value="30"/>"#,
                "has no property 'max_smooth_angle'",
            ),
            (
                r#"<boolean name="flip_tex_coords" value="true"/>"#,
                "has no property 'flip_tex_coords'",
            ),
        ] {
            let xml = with(&format!("\n{}", shape(body)));
            let e = load_in(&data, &xml, &[]).expect_err(body);
            assert!(
                e.to_string().contains(needle),
                "expected '{needle}' in: {e}"
            );
            assert!(e.to_string().starts_with("scene.xml:"), "{e}");
        }
        let xml = with(
            "\n<shape type=\"serialized\"><string name=\"filename\" value=\"shape0.obj\"/></shape>",
        );
        let e = load_in(&data, &xml, &[]).expect_err("an OBJ is not serialized");
        assert_eq!(e.line, line_of(&xml, "<shape"));
        assert!(
            e.to_string()
                .contains("shape0.obj: not a Mitsuba serialized mesh"),
            "{e}"
        );
    }
}
