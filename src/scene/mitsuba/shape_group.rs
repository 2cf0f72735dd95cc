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

/// The most triangles a scene may have once its instances are flattened.
pub(super) const MAX_FLATTENED_TRIANGLES: usize = 1 << 25;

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
        let group = match el.nested.as_slice() {
            [] => {
                return self.fail(
                    node,
                    "an instance needs a <ref id=\"...\"/> to a shapegroup",
                );
            }
            [one] => *one,
            [_, second, ..] => {
                return self.fail(*second, "an instance takes a single shapegroup");
            }
        };
        let target = self.resolve(group)?;
        if target.tag_name().name() != "shape"
            || self.attr(target, "type")?.as_deref() != Some("shapegroup")
        {
            let msg = "an instance may only contain a <ref> to a shapegroup";
            return Err(self.misplaced(group, target, msg));
        }
        if group == target {
            return self.fail(
                group,
                "declare the shapegroup at the top level with an id and <ref> it here (Mitsuba 3.9.1 cannot load a shapegroup nested in an instance)",
            );
        }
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
