//! `<shape type="shapegroup">` and `<shape type="instance">`: geometry
//! instancing, as in Mitsuba 3 (src/shapes/shapegroup.cpp,
//! src/render/shapegroup.cpp, src/shapes/instance.cpp).
//!
//! A shapegroup (declared at the top level with an id) is not rendered
//! itself. It may contain shapes (nested or `<ref>`s) but no emitting shape,
//! no shapegroup and no instance, and nothing but shapes (Mitsuba's rules).
//! An instance takes `to_world` and exactly one `<ref>` to a shapegroup
//! (Mitsuba 3.9.1 fails on a shapegroup nested inline in an instance).
//!
//! Each instance is flattened at load time: its group's shapes are read
//! again with `to_world` = instance · shape and become ordinary world-space
//! meshes and spheres. Simple and correct (the renderer sees no instances),
//! but memory grows with the number of instances, so the scene's triangles
//! after flattening are capped ([`MAX_FLATTENED_TRIANGLES`]).

use roxmltree::Node;

use super::{Loader, SceneError};
use crate::scene::{Geometry, Shape};

/// The most triangles a scene may have once its instances are flattened
/// (a small cap in unit tests, to test it).
pub(super) const MAX_FLATTENED_TRIANGLES: usize = if cfg!(test) { 20_000 } else { 1 << 25 };

impl<'a> Loader<'a> {
    /// A `<shape>` at the top level of the scene: a shapegroup (checked,
    /// not rendered), an instance (its group's shapes placed into `shapes`)
    /// or one shape.
    pub(super) fn top_shape(
        &mut self,
        node: Node<'a, 'a>,
        shapes: &mut Vec<Shape>,
    ) -> Result<(), SceneError> {
        match self.attr(node, "type")?.as_deref() {
            Some("shapegroup") => self.group_members(node).map(|_| ()),
            Some("instance") => self.instance(node, shapes),
            _ => {
                shapes.push(self.shape(node)?);
                Ok(())
            }
        }
    }

    /// The shapes of a shapegroup, checked against Mitsuba's rules.
    fn group_members(&mut self, node: Node<'a, 'a>) -> Result<Vec<Node<'a, 'a>>, SceneError> {
        let el = self.element(node)?;
        el.reject_unused("no properties, only nested shapes")?;
        let mut members = Vec::new();
        for c in el.nested.iter().copied() {
            let target = self.resolve(c)?;
            if target.tag_name().name() != "shape" {
                let msg = "a shapegroup may only contain shapes (give the shapes their own BSDFs)";
                return Err(self.misplaced(c, target, msg));
            }
            let why = match self.attr(target, "type")?.as_deref() {
                Some("shapegroup") => Some(
                    "a shapegroup cannot contain a shapegroup (Mitsuba: nested ShapeGroup is not permitted)",
                ),
                Some("instance") => Some(
                    "a shapegroup cannot contain an instance (Mitsuba: nested instancing is not permitted)",
                ),
                _ => None,
            };
            if let Some(msg) = why {
                return Err(self.misplaced(c, target, msg));
            }
            for e in self.child_elements(target)? {
                if self.resolve(e)?.tag_name().name() == "emitter" {
                    return self.fail(
                        e,
                        "a shape in a shapegroup cannot emit light (Mitsuba: instancing of emitters is not supported); place the emitting shape outside the group",
                    );
                }
            }
            members.push(target);
        }
        Ok(members)
    }

    /// An instance: its shapegroup's shapes, placed by its `to_world`, added
    /// to `shapes`.
    fn instance(&mut self, node: Node<'a, 'a>, shapes: &mut Vec<Shape>) -> Result<(), SceneError> {
        let el = self.element(node)?;
        let to_world = el.to_world()?;
        el.reject_unused("to_world")?;
        let mut group = None;
        for c in el.nested.iter().copied() {
            let target = self.resolve(c)?;
            if target.tag_name().name() != "shape"
                || self.attr(target, "type")?.as_deref() != Some("shapegroup")
            {
                let msg = "an instance may only contain a <ref> to a shapegroup";
                return Err(self.misplaced(c, target, msg));
            }
            if c == target {
                return self.fail(
                    c,
                    "declare the shapegroup at the top level with an id and <ref> it here (Mitsuba 3.9.1 cannot load a shapegroup nested in an instance)",
                );
            }
            if group.is_some() {
                return self.fail(c, "an instance takes a single shapegroup");
            }
            group = Some(target);
        }
        let Some(target) = group else {
            return self.fail(
                node,
                "an instance needs a <ref id=\"...\"/> to a shapegroup",
            );
        };
        let mut total: usize = shapes.iter().map(triangles).sum();
        for member in self.group_members(target)? {
            let mut shape = self.shape_in(member, &to_world)?;
            total += triangles(&shape);
            if total > MAX_FLATTENED_TRIANGLES {
                return self.fail(
                    node,
                    format!(
                        "with this instance the scene has more than {MAX_FLATTENED_TRIANGLES} triangles (instances are flattened into copies); use fewer instances or simpler meshes"
                    ),
                );
            }
            shape.origin = format!("{} (instance at {})", shape.origin, self.origin(node));
            shapes.push(shape);
        }
        Ok(())
    }
}

/// The triangles of a shape's geometry (a sphere has none).
fn triangles(shape: &Shape) -> usize {
    match &shape.geometry {
        Geometry::Mesh(m) => m.triangles.len(),
        Geometry::Sphere { .. } => 0,
    }
}

#[cfg(test)]
mod tests {
    use super::super::test_support::*;
    use super::MAX_FLATTENED_TRIANGLES;

    const GROUP: &str = r#"<shape type="shapegroup" id="g">
        <shape type="rectangle"><transform name="to_world"><translate x="1"/></transform></shape>
        <shape type="sphere"><float name="radius" value="0.5"/><bsdf type="conductor"/></shape>
    </shape>"#;

    /// Each instance places its group's shapes by instance · shape; the
    /// group itself is not rendered.
    #[test]
    fn instances_place_the_group() {
        let s = ok(&format!(
            r#"{GROUP}
            <shape type="instance"><ref id="g"/></shape>
            <shape type="instance"><ref id="g"/>
                <transform name="to_world"><scale value="2"/><rotate z="1" angle="90"/><translate y="3"/></transform></shape>"#
        ));
        assert_eq!(s.shapes.len(), 4);
        // the first instance: the group as declared
        let r = mesh(&s.shapes[0]);
        let xs: Vec<f32> = r.positions.iter().map(|p| p.x).collect();
        assert!(xs.iter().all(|&x| x == 0.0 || x == 2.0), "{xs:?}");
        // the second: (x, y) -> scale 2 -> rotate 90° about z -> (-2y, 2x) -> +3 in y
        let r2 = mesh(&s.shapes[2]);
        for (a, b) in r.positions.iter().zip(&r2.positions) {
            assert!(
                close(*b, vec3(-2.0 * a.y, 2.0 * a.x + 3.0, 2.0 * a.z)),
                "{a:?} -> {b:?}"
            );
        }
        let Geometry::Sphere { center, radius, .. } = s.shapes[3].geometry else {
            panic!("a sphere")
        };
        assert!(close(center, vec3(0.0, 3.0, 0.0)) && (radius - 1.0).abs() < 1e-6);
        assert!(matches!(s.shapes[3].bsdf.kind, BsdfKind::Conductor { .. }));
        assert!(
            s.shapes[3].origin.contains("(instance at scene.xml:"),
            "{}",
            s.shapes[3].origin
        );
        // a group alone is not rendered; an empty group places nothing
        let alone = ok(&format!("{GROUP}{RECT}"));
        assert_eq!(alone.shapes.len(), 1);
        let empty = ok(&format!(
            r#"{RECT}<shape type="shapegroup" id="e"/><shape type="instance"><ref id="e"/></shape>"#
        ));
        assert_eq!(empty.shapes.len(), 1);
    }

    /// Mitsuba 3.9.1's rules (each case checked with mi.load_string in the
    /// venv, which fails on all of them).
    #[test]
    fn what_groups_and_instances_may_contain() {
        let sphere = r#"<shape type="sphere"/>"#;
        for (body, needle) in [
            (
                r#"<shape type="shapegroup" id="g"><shape type="sphere"><emitter type="area"/></shape></shape>"#.to_string(),
                "cannot emit light",
            ),
            (
                format!(
                    r#"<shape type="shapegroup" id="g"><shape type="shapegroup" id="h">{sphere}</shape></shape>"#
                ),
                "cannot contain a shapegroup",
            ),
            (
                format!(
                    r#"<shape type="shapegroup" id="h">{sphere}</shape><shape type="shapegroup" id="g"><shape type="instance"><ref id="h"/></shape></shape>"#
                ),
                "cannot contain an instance",
            ),
            (
                format!(
                    r#"<shape type="shapegroup" id="g"><bsdf type="diffuse"/>{sphere}</shape>"#
                ),
                "may only contain shapes",
            ),
            (
                r#"<shape type="shapegroup" id="g"><boolean name="flip_normals" value="true"/></shape>"#.to_string(),
                "has no property 'flip_normals'",
            ),
            (
                format!(
                    r#"{GROUP}<shape type="instance"><ref id="g"/><bsdf type="diffuse"/></shape>"#
                ),
                "may only contain a <ref> to a shapegroup",
            ),
            (
                format!(r#"{GROUP}<shape type="instance"><ref id="g"/><ref id="g"/></shape>"#),
                "a single shapegroup",
            ),
            (r#"<shape type="instance"/>"#.to_string(), "needs a <ref id"),
            (
                r#"<shape type="sphere" id="s"/><shape type="instance"><ref id="s"/></shape>"#.to_string(),
                "points to <shape type=\"sphere\">",
            ),
            (
                format!(
                    r#"<shape type="instance"><shape type="shapegroup">{sphere}</shape></shape>"#
                ),
                "declare the shapegroup at the top level",
            ),
            (
                format!(
                    r#"{GROUP}<shape type="instance"><ref id="g"/><boolean name="flip_normals" value="true"/></shape>"#
                ),
                "has no property 'flip_normals'",
            ),
        ] {
            fails_with(&body, needle);
        }
    }

    /// Flattened instances are capped: a cylinder is 1024 triangles, so
    /// the (test-sized) cap of 20 000 is passed by the 20th instance.
    #[test]
    fn flattened_triangles_are_capped() {
        let mut body =
            String::from(r#"<shape type="shapegroup" id="c"><shape type="cylinder"/></shape>"#);
        for _ in 0..19 {
            body += r#"<shape type="instance"><ref id="c"/></shape>"#;
        }
        assert_eq!(ok(&body).shapes.len(), 19);
        body += "\n<shape type=\"instance\"><ref id=\"c\"/></shape>";
        let e = fails_with(
            &body,
            &format!("more than {MAX_FLATTENED_TRIANGLES} triangles"),
        );
        // at the last instance, on the line before </scene>
        assert_eq!(e.line as usize, with(&body).lines().count() - 1);
    }
}
