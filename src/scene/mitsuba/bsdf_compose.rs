//! The BSDFs made of other BSDFs, `<bsdf type="blendbsdf">` and
//! `<bsdf type="mask">` → [`BsdfKind::Blend`] and [`BsdfKind::Mask`].
//!
//! * `blendbsdf` (Mitsuba: src/bsdfs/blendbsdf.cpp): `weight`, a float or
//!   a texture (required; its luminance, clamped to [0, 1], as Mitsuba's
//!   `eval_1`; a checkerboard's two colours trade places, as in Mitsuba's
//!   `eval_1`): 0 gives the first of the two nested BSDFs, 1 the second.
//! * `mask` (src/bsdfs/mask.cpp): `opacity`, a float or a texture (default
//!   0.5; a bitmap's luminance: its alpha channel is dropped, as Mitsuba's
//!   `bitmap` texture does), and one nested BSDF where the surface is
//!   opaque; elsewhere light passes through (a null interaction).
//!
//! The nested BSDFs may be any supported ones, blends and masks included,
//! up to [`MAX_COMPOSE_DEPTH`] levels.

use roxmltree::Node;

use super::props::Element;
use super::{Loader, SceneError};
use crate::scene::{Bsdf, BsdfKind, Texture, luminance};

/// How many blends and masks may be nested inside each other: each level
/// is one random choice per hit when rendering.
pub const MAX_COMPOSE_DEPTH: usize = 8;

impl<'a> Loader<'a> {
    /// `blendbsdf` (`el` already parsed).
    pub(super) fn blend_bsdf(&mut self, el: &Element<'a>) -> Result<BsdfKind, SceneError> {
        if !el.has("weight") {
            return self.fail(
                el.node,
                "a blendbsdf needs a 'weight' (a <float> or a <texture>: 0 gives the first nested BSDF, 1 the second)",
            );
        }
        let weight = fraction(el, "weight", 0.5)?;
        el.reject_unused("weight and two nested BSDFs")?;
        let [a, b] = match self.nested_bsdfs(el, "blendbsdf", 2)?.try_into() {
            Ok(two) => two,
            Err(_) => unreachable!("nested_bsdfs returns the count asked for"),
        };
        let kind = BsdfKind::Blend {
            weight,
            a: Box::new(a),
            b: Box::new(b),
        };
        self.check_depth(el.node, kind)
    }

    /// `mask` (`el` already parsed).
    pub(super) fn mask_bsdf(&mut self, el: &Element<'a>) -> Result<BsdfKind, SceneError> {
        // Mitsuba (src/bsdfs/mask.cpp): opacity defaults to 0.5.
        let opacity = fraction(el, "opacity", 0.5)?;
        el.reject_unused("opacity and one nested BSDF")?;
        let inner = self.nested_bsdfs(el, "mask", 1)?.remove(0);
        let kind = BsdfKind::Mask {
            opacity,
            inner: Box::new(inner),
        };
        self.check_depth(el.node, kind)
    }

    /// Exactly `count` nested BSDFs of `el` (a `ty`), read in file order.
    fn nested_bsdfs(
        &mut self,
        el: &Element<'a>,
        ty: &str,
        count: usize,
    ) -> Result<Vec<Bsdf>, SceneError> {
        let what = if count == 1 {
            "one nested BSDF".to_string()
        } else {
            format!("{count} nested BSDFs")
        };
        if let Some(extra) = el.nested.get(count) {
            return self.fail(*extra, format!("a {ty} takes {what}; remove this one"));
        }
        if el.nested.len() < count {
            return self.fail(
                el.node,
                format!(
                    "a {ty} needs {what}, found {}; add a <bsdf> inside it",
                    el.nested.len()
                ),
            );
        }
        let mut out = Vec::with_capacity(count);
        for &node in &el.nested {
            let target = self.resolve(node)?;
            if target.tag_name().name() != "bsdf" {
                return Err(self.misplaced(
                    node,
                    target,
                    &format!("a {ty} can only contain BSDFs"),
                ));
            }
            let bsdf = self.nested(target, Self::bsdf)?;
            if bsdf.perturb.is_some() {
                // The perturbed normal is a property of the hit, built once
                // per shape (render/perturb.rs), not of one nested choice.
                return self.fail(
                    node,
                    format!(
                        "a normalmap or bumpmap inside a {ty} is not supported; put it around the {ty} instead"
                    ),
                );
            }
            out.push(bsdf);
        }
        Ok(out)
    }

    /// Refuses blends and masks nested deeper than [`MAX_COMPOSE_DEPTH`].
    fn check_depth(&self, node: Node, kind: BsdfKind) -> Result<BsdfKind, SceneError> {
        if compose_depth(&kind) > MAX_COMPOSE_DEPTH {
            return self.fail(
                node,
                format!(
                    "blendbsdf and mask BSDFs nested more than {MAX_COMPOSE_DEPTH} deep; flatten the blend"
                ),
            );
        }
        Ok(kind)
    }
}

/// How many blends and masks are nested in `kind` (0 for a plain BSDF).
pub fn compose_depth(kind: &BsdfKind) -> usize {
    match kind {
        BsdfKind::Blend { a, b, .. } => 1 + compose_depth(&a.kind).max(compose_depth(&b.kind)),
        BsdfKind::Mask { inner, .. } => 1 + compose_depth(&inner.kind),
        _ => 0,
    }
}

/// A weight or opacity: a texture, or a number (or grey colour) in [0, 1].
/// Mitsuba clamps any value into [0, 1]; a constant outside it is surely
/// a mistake, so it is refused here.
fn fraction(el: &Element, name: &str, default: f64) -> Result<Texture, SceneError> {
    let t = match el.get_float_texture(name) {
        Some(t) => t,
        None => el.get_texture(name, default, false)?,
    };
    if let Some(c) = t.as_const() {
        let v = luminance(c);
        if !(0.0..=1.0).contains(&v) {
            return el.fail_at_property(name, format!("'{name}' must be between 0 and 1, not {v}"));
        }
    }
    Ok(t)
}

#[cfg(test)]
mod tests {
    use super::super::test_support::*;
    use super::MAX_COMPOSE_DEPTH;
    use crate::scene::Texture;

    fn kind(bsdf: &str) -> BsdfKind {
        let s = ok(&format!("<shape type=\"cube\">{bsdf}</shape>"));
        s.shapes[0].bsdf.kind.clone()
    }

    fn diffuse(a: f32, two_sided: bool) -> Bsdf {
        Bsdf {
            kind: BsdfKind::Diffuse {
                reflectance: Vec3::splat(a).into(),
            },
            two_sided,
            perturb: None,
        }
    }

    #[test]
    fn blends_and_masks_nest() {
        let k = kind(
            r#"<bsdf type="blendbsdf">
                 <float name="weight" value="0.3"/>
                 <bsdf type="twosided"><bsdf type="diffuse"><rgb name="reflectance" value="0.2"/></bsdf></bsdf>
                 <bsdf type="blendbsdf">
                   <texture type="checkerboard" name="weight"/>
                   <bsdf type="diffuse"><rgb name="reflectance" value="0.4"/></bsdf>
                   <bsdf type="mask"><bsdf type="diffuse"><rgb name="reflectance" value="0.6"/></bsdf></bsdf>
                 </bsdf>
               </bsdf>"#,
        );
        let BsdfKind::Blend { weight, a, b } = &k else {
            panic!("{k:?}")
        };
        assert_eq!(*weight, Texture::Const(Vec3::splat(0.3)));
        assert_eq!(**a, diffuse(0.2, true));
        let BsdfKind::Blend { weight, a, b } = &b.kind else {
            panic!("{b:?}")
        };
        // Mitsuba's checkerboard read as a float swaps its colours: with
        // Mitsuba 3.9.1 (scalar_rgb), checkerboard(color0 0.1, color1 0.9)
        // at uv (0.25, 0.25) gives eval 0.1 but eval_1 0.9 (t.eval(si),
        // t.eval_1(si) on a SurfaceInteraction3f with that uv). Defaults
        // color0 0.4, color1 0.2 (src/textures/checkerboard.cpp).
        assert_eq!(weight.eval((0.25, 0.25)), Vec3::splat(0.2));
        assert_eq!(weight.eval((0.75, 0.25)), Vec3::splat(0.4));
        assert_eq!(**a, diffuse(0.4, false));
        // Mitsuba's mask opacity defaults to 0.5 (src/bsdfs/mask.cpp).
        assert_eq!(
            b.kind,
            BsdfKind::Mask {
                opacity: Vec3::splat(0.5).into(),
                inner: Box::new(diffuse(0.6, false)),
            }
        );
        assert_eq!(super::compose_depth(&k), 3);
        assert!(k.is_textured() && k.transmits());
        // A <ref> to a BSDF defined elsewhere is a nested BSDF too.
        let s = ok(r#"<bsdf type="conductor" id="m"/>
            <shape type="cube"><bsdf type="mask"><float name="opacity" value="0.25"/><ref id="m"/></bsdf></shape>"#);
        let BsdfKind::Mask { opacity, inner } = &s.shapes[0].bsdf.kind else {
            panic!()
        };
        assert_eq!(*opacity, Texture::Const(Vec3::splat(0.25)));
        assert!(matches!(inner.kind, BsdfKind::Conductor { .. }));
    }

    #[test]
    fn malformed_blends_and_masks_name_the_fix() {
        let d = r#"<bsdf type="diffuse"/>"#;
        fails_with(
            &format!(r#"<shape type="cube"><bsdf type="blendbsdf">{d}{d}</bsdf></shape>"#),
            "a blendbsdf needs a 'weight'",
        );
        for bad in ["1.5", "-0.1"] {
            fails_with(
                &format!(
                    r#"<shape type="cube"><bsdf type="blendbsdf"><float name="weight" value="{bad}"/>{d}{d}</bsdf></shape>"#
                ),
                &format!("'weight' must be between 0 and 1, not {bad}"),
            );
            fails_with(
                &format!(
                    r#"<shape type="cube"><bsdf type="mask"><float name="opacity" value="{bad}"/>{d}</bsdf></shape>"#
                ),
                &format!("'opacity' must be between 0 and 1, not {bad}"),
            );
        }
        fails_with(
            &format!(
                r#"<shape type="cube"><bsdf type="blendbsdf"><float name="weight" value="0.5"/>{d}</bsdf></shape>"#
            ),
            "a blendbsdf needs 2 nested BSDFs, found 1; add a <bsdf> inside it",
        );
        fails_with(
            r#"<shape type="cube"><bsdf type="mask"/></shape>"#,
            "a mask needs one nested BSDF, found 0",
        );
        // The third BSDF is named by its own line.
        let xml = with(&format!(
            "<shape type=\"cube\"><bsdf type=\"blendbsdf\"><float name=\"weight\" value=\"0.5\"/>{d}{d}\n<bsdf type=\"conductor\"/></bsdf></shape>"
        ));
        let e = fails(&xml);
        let line = line_of(&xml, "type=\"conductor\"");
        assert!(
            e.to_string().starts_with(&format!("scene.xml:{line}:"))
                && e.message
                    .contains("a blendbsdf takes 2 nested BSDFs; remove this one"),
            "{e}"
        );
        fails_with(
            r#"<shape type="cube"><bsdf type="mask"><emitter type="area"/></bsdf></shape>"#,
            "a mask can only contain BSDFs",
        );
        fails_with(
            &format!(
                r#"<shape type="cube"><bsdf type="mask"><float name="alpha" value="0.5"/>{d}</bsdf></shape>"#
            ),
            "alpha",
        );
        // Mitsuba's twosided refuses a mask (a null interaction is a
        // transmission, include/mitsuba/render/bsdf.h); it goes inside.
        fails_with(
            &format!(
                r#"<shape type="cube"><bsdf type="twosided"><bsdf type="mask">{d}</bsdf></bsdf></shape>"#
            ),
            "twosided cannot wrap a dielectric or a mask",
        );
        fails_with(
            &format!(
                r#"<shape type="cube"><bsdf type="twosided"><bsdf type="blendbsdf"><float name="weight" value="0.5"/>{d}<bsdf type="dielectric"/></bsdf></bsdf></shape>"#
            ),
            "twosided cannot wrap",
        );
    }

    #[test]
    fn nesting_is_bounded() {
        let deep = |levels: usize| {
            let mut b = r#"<bsdf type="diffuse"/>"#.to_string();
            for _ in 0..levels {
                b = format!(r#"<bsdf type="mask">{b}</bsdf>"#);
            }
            format!(r#"<shape type="cube">{b}</shape>"#)
        };
        assert_eq!(
            super::compose_depth(&ok(&deep(MAX_COMPOSE_DEPTH)).shapes[0].bsdf.kind),
            MAX_COMPOSE_DEPTH
        );
        fails_with(
            &deep(MAX_COMPOSE_DEPTH + 1),
            "nested more than 8 deep; flatten the blend",
        );
    }
}
