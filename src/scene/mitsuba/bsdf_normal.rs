//! `<bsdf type="normalmap">` and `<bsdf type="bumpmap">` → a nested
//! [`Bsdf`] with its [`NormalPerturb`] (Mitsuba 3.9.1,
//! src/bsdfs/normalmap.cpp, bumpmap.cpp).
//!
//! * `normalmap`: the texture `normalmap` (tangent-space normals, read as
//!   the `bitmap` says: give it `raw="true"` as Mitsuba's examples do) and
//!   one nested BSDF.
//! * `bumpmap`: one nested texture of any name (the height; a `bitmap`,
//!   whose luminance gradient Mitsuba's `eval_1_grad` takes), `scale`
//!   (default 1) and one nested BSDF.
//! * Both: `flip_invalid_normals` (default true) and
//!   `use_shadowing_function` (default true; Estevez et al.'s shadowing
//!   term, which this renderer leaves out: a warning says so).
//!
//! A perturbed BSDF cannot be perturbed again or wrap a dielectric
//! (its transmission would need the perturbed frame on both sides).

use std::sync::Arc;

use roxmltree::Node;

use super::props::Element;
use super::{Loader, SceneError};
use crate::scene::{Bsdf, BsdfKind, NormalPerturb, Texture};

impl<'a> Loader<'a> {
    /// A `normalmap` or `bumpmap` (`ty`) element.
    pub(super) fn normal_perturbed(
        &mut self,
        el: &Element<'a>,
        ty: &str,
    ) -> Result<Bsdf, SceneError> {
        let flip_invalid_normals = el.get_bool("flip_invalid_normals")?.unwrap_or(true);
        if el.get_bool("use_shadowing_function")?.unwrap_or(true) {
            self.warn(
                el.node,
                "the shadowing function (use_shadowing_function) is left out here: \
                 grazing light on the perturbed surface is brighter than in Mitsuba; \
                 set it to false to compare",
            );
        }
        let perturb = if ty == "normalmap" {
            if !el.has("normalmap") {
                return self.fail(
                    el.node,
                    "a normalmap needs its texture: <texture type=\"bitmap\" name=\"normalmap\">",
                );
            }
            let normals = el.get_texture("normalmap", 0.5, false)?;
            el.reject_unused("normalmap, flip_invalid_normals, use_shadowing_function")?;
            NormalPerturb::NormalMap {
                normals,
                flip_invalid_normals,
            }
        } else {
            let scale = el.get_float("scale")?.unwrap_or(1.0) as f32;
            let height = self.height_texture(el)?;
            el.reject_unused("one texture, scale, flip_invalid_normals, use_shadowing_function")?;
            NormalPerturb::BumpMap {
                height,
                scale,
                flip_invalid_normals,
            }
        };
        let inner = self.nested_bsdf(el, ty)?;
        Ok(Bsdf {
            perturb: Some(Arc::new(perturb)),
            ..inner
        })
    }

    /// A bump map's one texture, whatever its name (Mitsuba takes the one
    /// nested texture object).
    fn height_texture(&self, el: &Element<'a>) -> Result<Texture, SceneError> {
        let mut names = Vec::new();
        for c in self.child_elements(el.node)? {
            let is_texture = match c.tag_name().name() {
                "texture" => true,
                "ref" => self.resolve(c)?.tag_name().name() == "texture",
                _ => false,
            };
            if is_texture {
                names.push((c, self.property_name(c)?));
            }
        }
        let (node, name) = match names.as_slice() {
            [] => {
                return self.fail(
                    el.node,
                    "a bumpmap needs one height texture: <texture type=\"bitmap\" name=\"height\">",
                );
            }
            [one] => one.clone(),
            [_, (second, _), ..] => {
                return self.fail(*second, "a bumpmap takes only one texture");
            }
        };
        let t = el.get_texture(&name, 0.0, false)?;
        if !matches!(t, Texture::Bitmap(_)) {
            return self.fail(
                node,
                "a bumpmap's height must be a bitmap texture (Mitsuba has its gradient only for bitmaps)",
            );
        }
        Ok(t)
    }

    /// The one nested BSDF of a `normalmap`/`bumpmap`.
    fn nested_bsdf(&mut self, el: &Element<'a>, ty: &str) -> Result<Bsdf, SceneError> {
        let bsdfs: Vec<Node<'a, 'a>> = el
            .nested
            .iter()
            .map(|c| self.resolve(*c))
            .collect::<Result<_, _>>()?;
        let inner = match bsdfs.as_slice() {
            [] => return self.fail(el.node, format!("a {ty} needs one nested BSDF")),
            [one] => *one,
            [_, second, ..] => {
                return self.fail(*second, format!("a {ty} takes only one nested BSDF"));
            }
        };
        if inner.tag_name().name() != "bsdf" {
            return self.fail(
                inner,
                format!("a {ty} can only contain a BSDF and a texture"),
            );
        }
        let b = self.nested(inner, Self::bsdf)?;
        if b.perturb.is_some() {
            return self.fail(
                inner,
                format!("a {ty} around a normalmap or bumpmap is not supported; use one"),
            );
        }
        if matches!(
            b.kind,
            BsdfKind::Dielectric { .. }
                | BsdfKind::ThinDielectric { .. }
                | BsdfKind::RoughDielectric { .. }
        ) {
            return self.fail(
                inner,
                format!("a {ty} around a dielectric is not supported (only reflecting BSDFs)"),
            );
        }
        Ok(b)
    }
}

#[cfg(test)]
mod tests {
    use super::super::test_support::*;
    use crate::scene::{BsdfKind, NormalPerturb, Texture};

    const NM: &str = r#"<texture type="bitmap" name="normalmap"><string name="filename" value="tests/fixtures/cornell-normalmap/normalmap.png"/><boolean name="raw" value="true"/></texture>"#;
    const H: &str = r#"<texture type="bitmap" name="bumps"><string name="filename" value="tests/fixtures/cornell-normalmap/height.png"/></texture>"#;

    #[test]
    fn normal_and_bump_maps_wrap_their_bsdf() {
        let s = ok(&format!(
            r#"<shape type="cube"><bsdf type="twosided"><bsdf type="normalmap">{NM}<bsdf type="roughplastic"/></bsdf></bsdf></shape>
               <shape type="sphere"><bsdf type="bumpmap"><float name="scale" value="0.02"/><boolean name="flip_invalid_normals" value="false"/>{H}<bsdf type="diffuse"/></bsdf></shape>"#
        ));
        let a = &s.shapes[0].bsdf;
        assert!(a.two_sided && matches!(a.kind, BsdfKind::RoughPlastic { .. }));
        assert!(matches!(
            a.perturb.as_deref(),
            Some(NormalPerturb::NormalMap {
                normals: Texture::Bitmap(_),
                flip_invalid_normals: true
            })
        ));
        let b = &s.shapes[1].bsdf;
        assert!(!b.two_sided && matches!(b.kind, BsdfKind::Diffuse { .. }));
        assert!(matches!(
            b.perturb.as_deref(),
            Some(NormalPerturb::BumpMap {
                scale: 0.02,
                flip_invalid_normals: false,
                ..
            })
        ));
        // the default shadowing function is left out, with a warning
        assert!(
            s.warnings
                .iter()
                .any(|w| w.contains("use_shadowing_function")),
            "{:?}",
            s.warnings
        );
    }

    #[test]
    fn malformed_perturbations_are_errors() {
        for (body, needle) in [
            (
                r#"<bsdf type="normalmap"><bsdf type="diffuse"/></bsdf>"#.to_string(),
                "needs its texture",
            ),
            (format!(r#"<bsdf type="normalmap">{NM}</bsdf>"#), "needs one nested BSDF"),
            (
                format!(r#"<bsdf type="normalmap">{NM}<bsdf type="diffuse"/><bsdf type="diffuse"/></bsdf>"#),
                "only one nested BSDF",
            ),
            (
                format!(r#"<bsdf type="normalmap">{NM}<bsdf type="dielectric"/></bsdf>"#),
                "around a dielectric",
            ),
            (
                format!(r#"<bsdf type="bumpmap">{H}<bsdf type="bumpmap">{H}<bsdf type="diffuse"/></bsdf></bsdf>"#),
                "around a normalmap or bumpmap",
            ),
            (r#"<bsdf type="bumpmap"><bsdf type="diffuse"/></bsdf>"#.to_string(), "one height texture"),
            (
                r#"<bsdf type="bumpmap"><texture type="checkerboard" name="h"/><bsdf type="diffuse"/></bsdf>"#.to_string(),
                "must be a bitmap",
            ),
            (
                format!(r#"<bsdf type="bumpmap">{H}<texture type="checkerboard" name="h2"/><bsdf type="diffuse"/></bsdf>"#),
                "only one texture",
            ),
            (
                format!(r#"<bsdf type="bumpmap">{H}<float name="strength" value="1"/><bsdf type="diffuse"/></bsdf>"#),
                "strength",
            ),
        ] {
            fails_with(&format!(r#"<shape type="cube">{body}</shape>"#), needle);
        }
        fails_with(
            &format!(
                r#"<shape type="disk"><bsdf type="normalmap">{NM}<bsdf type="diffuse"/></bsdf></shape>"#
            ),
            "on a disk is not supported",
        );
        fails_with(
            &format!(
                r#"<shape type="cylinder"><bsdf type="normalmap">{NM}<bsdf type="diffuse"/></bsdf></shape>"#
            ),
            "textured cylinder",
        );
    }

    #[test]
    fn mesh_attributes_must_be_the_meshs() {
        let attr = |name: &str| {
            format!(
                r#"<bsdf type="diffuse"><texture type="mesh_attribute" name="reflectance"><string name="name" value="{name}"/></texture></bsdf>"#
            )
        };
        let ply =
            r#"<string name="filename" value="tests/fixtures/cornell-normalmap/pyramid.ply"/>"#;
        let s = ok(&format!(
            r#"<shape type="ply">{ply}{}</shape>"#,
            attr("face_color")
        ));
        assert_eq!(
            mesh(&s.shapes[0]).face_colors.as_ref().map(Vec::len),
            Some(6)
        );
        fails_with(
            &format!(r#"<shape type="cube">{}</shape>"#, attr("vertex_color")),
            "does not have",
        );
        fails_with(
            &format!(r#"<shape type="sphere">{}</shape>"#, attr("face_color")),
            "does not have",
        );
        fails_with(
            &format!(r#"<shape type="ply">{ply}{}</shape>"#, attr("vertex_uv")),
            "'vertex_uv' is not supported",
        );
        fails_with(
            &format!(r#"<shape type="ply">{ply}{}</shape>"#, attr("color")),
            "must start with vertex_ or face_",
        );
        fails_with(
            r#"<shape type="cube"><bsdf type="diffuse"><texture type="mesh_attribute" name="reflectance"/></bsdf></shape>"#,
            "needs its attribute",
        );
    }
}
