//! `<texture>` → [`Texture`]: nested in a BSDF as a named property
//! (`<texture type="bitmap" name="reflectance">`), by `<ref name="..."
//! id="..."/>`, or declared at the top level with an `id`.
//!
//! * `bitmap`: `filename` (relative to the scene file; PNG, JPEG or
//!   OpenEXR), `filter_type` (`bilinear`, the default, or `nearest`),
//!   `wrap_mode` (`repeat`, the default, `mirror`, `clamp`), `raw` (default
//!   false: 8- and 16-bit images are sRGB-decoded), `to_uv`.
//! * `checkerboard`: `color0` (default 0.4), `color1` (default 0.2), each a
//!   colour (not a texture), and `to_uv`.
//!
//! `to_uv` is a `<transform>`; its 2-D affine part (rows and columns x, y
//! and the translation) maps uv, as Mitsuba's `ScalarAffineTransform3f`
//! from a 4x4. A texture is read once however often it is referenced.
//! * `mesh_attribute`: `name` (`vertex_color` or `face_color`, a PLY's
//!   colours; other attributes are errors) and `scale` (default 1); the
//!   shape loader checks that the mesh has it.
//!
//! Other texture types (`volume`, ...) are errors naming them.

use std::sync::Arc;

use roxmltree::Node;

use super::props::{Element, Value};
use super::{Loader, SceneError};
use crate::scene::texture::{Bitmap, Filter, UvTransform, Wrap, read_texels};
use crate::scene::{MeshAttribute, Texture};

const TEXTURE_TYPES: &[&str] = &["bitmap", "checkerboard", "mesh_attribute"];

impl<'a> Loader<'a> {
    /// If `c`, a child of `parent`, is a `<texture>` or a `<ref>` to one:
    /// the property it sets (its `name`) and the texture.
    pub(super) fn texture_property(
        &self,
        parent: Node<'a, 'a>,
        c: Node<'a, 'a>,
        tag: &str,
    ) -> Result<Option<(String, Value)>, SceneError> {
        let target = match tag {
            "texture" => c,
            "ref" => {
                let t = self.resolve(c)?;
                if t.tag_name().name() != "texture" {
                    return Ok(None);
                }
                t
            }
            _ => return Ok(None),
        };
        if parent.tag_name().name() == "texture" {
            return self.fail(
                c,
                "a texture inside a texture is not supported; give color0/color1 as <rgb>",
            );
        }
        if !c.has_attribute("name") {
            return self.fail(
                c,
                "a texture here needs a 'name': the parameter it sets (e.g. name=\"reflectance\")",
            );
        }
        let name = self.property_name(c)?;
        Ok(Some((name, Value::Texture(self.texture(target)?))))
    }

    /// Reads a `<texture>` element (once: later calls get the same one).
    pub(super) fn texture(&self, node: Node<'a, 'a>) -> Result<Texture, SceneError> {
        if let Some(t) = self.textures.borrow().get(&self.node_key(node)) {
            return Ok(t.clone());
        }
        let ty = self.type_among(node, "texture", TEXTURE_TYPES)?;
        let el = self.element(node)?;
        if let Some(c) = el.nested.first() {
            return self.fail(*c, "a texture has no nested objects here");
        }
        if ty == "mesh_attribute" {
            let t = mesh_attribute(&el)?;
            self.textures
                .borrow_mut()
                .insert(self.node_key(node), t.clone());
            return Ok(t);
        }
        let to_uv = to_uv(&el)?;
        let t = if ty == "checkerboard" {
            let color0 = el.get_rgb("color0", 0.4, true)?;
            let color1 = el.get_rgb("color1", 0.2, true)?;
            el.reject_unused("color0, color1, to_uv")?;
            Texture::Checkerboard {
                color0,
                color1,
                to_uv,
            }
        } else {
            Texture::Bitmap(Arc::new(self.bitmap(&el, to_uv)?))
        };
        self.textures
            .borrow_mut()
            .insert(self.node_key(node), t.clone());
        Ok(t)
    }

    /// A `bitmap` texture's file, filter and wrap mode.
    fn bitmap(&self, el: &Element<'a>, to_uv: UvTransform) -> Result<Bitmap, SceneError> {
        let filter = match el.get_string("filter_type")?.as_deref() {
            None | Some("bilinear") => Filter::Bilinear,
            Some("nearest") => Filter::Nearest,
            Some(f) => {
                return el.fail_at_property(
                    "filter_type",
                    format!("unknown filter_type '{f}' (bilinear or nearest)"),
                );
            }
        };
        let wrap = match el.get_string("wrap_mode")?.as_deref() {
            None | Some("repeat") => Wrap::Repeat,
            Some("mirror") => Wrap::Mirror,
            Some("clamp") => Wrap::Clamp,
            Some(w) => {
                return el.fail_at_property(
                    "wrap_mode",
                    format!("unknown wrap_mode '{w}' (repeat, mirror or clamp)"),
                );
            }
        };
        let raw = el.get_bool("raw")?.unwrap_or(false);
        let Some(filename) = el.get_string("filename")? else {
            return self.fail(el.node, "missing property 'filename'");
        };
        el.reject_unused("filename, filter_type, wrap_mode, raw, to_uv")?;
        let path = self.resolver.resolve(&filename);
        if !path.is_file() {
            return el.fail_at_property(
                "filename",
                format!(
                    "bitmap file '{filename}' not found or not a regular file (looked for {})",
                    path.display()
                ),
            );
        }
        let (width, height, texels) = read_texels(&path, raw).map_err(|e| self.err(el.node, e))?;
        Ok(Bitmap {
            width,
            height,
            texels,
            filter,
            wrap,
            to_uv,
        })
    }
}

/// A `mesh_attribute` texture (Mitsuba 3.9.1,
/// src/textures/mesh_attribute.cpp).
fn mesh_attribute(el: &Element) -> Result<Texture, SceneError> {
    let Some(name) = el.get_string("name")? else {
        return el.fail(
            el.node,
            "a mesh_attribute texture needs its attribute: <string name=\"name\" value=\"vertex_color\"/>",
        );
    };
    let attribute = match name.as_str() {
        "vertex_color" => MeshAttribute::VertexColor,
        "face_color" => MeshAttribute::FaceColor,
        n if n.starts_with("vertex_") || n.starts_with("face_") => {
            return el.fail_at_property(
                "name",
                format!("mesh attribute '{n}' is not supported (only vertex_color and face_color, a PLY's r, g, b)"),
            );
        }
        n => {
            return el.fail_at_property(
                "name",
                format!("invalid mesh attribute name '{n}': it must start with vertex_ or face_"),
            );
        }
    };
    let scale = el.get_float("scale")?.unwrap_or(1.0) as f32;
    if !scale.is_finite() {
        return el.fail_at_property("scale", "scale must be finite");
    }
    el.reject_unused("name, scale")?;
    Ok(Texture::Attribute { attribute, scale })
}

/// The `to_uv` property (identity if absent): the 2-D affine part of the
/// `<transform>`.
fn to_uv(el: &Element) -> Result<UvTransform, SceneError> {
    let Some((t, node)) = el.get_transform("to_uv")? else {
        return Ok(UvTransform::IDENTITY);
    };
    let m = t.m;
    let uv = UvTransform {
        m: [
            [m[0][0] as f32, m[0][1] as f32, m[0][3] as f32],
            [m[1][0] as f32, m[1][1] as f32, m[1][3] as f32],
        ],
    };
    if !uv.m.iter().flatten().all(|v| v.is_finite()) {
        return el.fail(node, "to_uv is not finite in single precision");
    }
    Ok(uv)
}

#[cfg(test)]
#[path = "texture_tests.rs"]
mod tests;
