//! `<medium>` and `<phase>` → [`Medium`] and [`Phase`]: Mitsuba 3's
//! homogeneous participating media (src/media/homogeneous.cpp,
//! src/render/medium.cpp, src/phase/{isotropic,hg}.cpp), and where they
//! may appear (src/render/shape.cpp, src/render/endpoint.cpp).
//!
//! * `homogeneous`: `sigma_t` (default 1) and `albedo` (default 0.75), each a
//!   number, `<rgb>` or `<spectrum>` (read as Mitsuba's `get_volume` reads a
//!   colour: a bounded reflectance), `scale` (default 1, multiplies
//!   `sigma_t`; stored applied), `sample_emitters` and
//!   `has_spectral_extinction` (booleans, accepted and ignored: they change
//!   how Mitsuba samples, not what it converges to), and at most one nested
//!   `<phase>` (or `<ref>` to one; default `isotropic`), under any name, as
//!   Mitsuba's `Medium` takes it.
//!   Mitsuba refuses an `<rgb>` with a channel above 1 there ("Invalid RGB
//!   reflectance value"), so does this loader for `sigma_t`: its magnitude
//!   goes in `scale`. `sigma_t`, `scale` must not be negative and `albedo`
//!   must lie in [0, 1] (Mitsuba does not check them).
//!   Not Mitsuba 3: `sigma_a` and `sigma_s` (each default 0, any magnitude)
//!   may be given instead of `sigma_t` and `albedo`: sigma_t = sigma_a +
//!   sigma_s, albedo = sigma_s / sigma_t (0 where sigma_t is 0). Such a
//!   scene does not load in Mitsuba 3 (unreferenced properties).
//! * `isotropic` takes no properties; `hg` takes `g` (default 0.8, as
//!   Mitsuba's), strictly between -1 and 1 in single precision (Mitsuba's
//!   check, on its `float`).
//!
//! Where: inside a `<shape>` (nested, or a `<ref>` to one declared at the
//! top level with an id), named `interior` or `exterior`, at most one each
//! (Mitsuba silently ignores a shape's medium under any other name or none:
//! an error here); inside the `<sensor>`, under any name or none, at most
//! one (Mitsuba's `Endpoint`) → [`crate::scene::Scene::camera_medium`]. A
//! medium used several times is one entry of
//! [`crate::scene::Scene::media`], which holds the media in use (in the
//! order first met), a shapegroup's shape's medium once for all instances.
//! A medium in an emitter is refused (see [`LIGHT_MEDIUM`]); `<volume>`s
//! (grid or constant volumes) are refused where they appear.

use std::collections::HashMap;

use roxmltree::Node;

use super::props::{Element, Value};
use super::{Loader, NodeKey, SceneError};
use crate::scene::{Medium, Phase, Rgb};

/// The refusal of a medium nested in an emitter.
pub(super) const LIGHT_MEDIUM: &str = "an emitter cannot take a medium here: point, spot, directional and environment lights are in the sensor's medium, and an area light emits into its shape's exterior medium; nest the medium in the <sensor> or <ref> it from the shape (name=\"exterior\")";

/// The refusal of a `<volume>`, wherever it appears.
pub(super) const VOLUME: &str = "volumes (gridvolume, constvolume) are not supported: media here are homogeneous, with a constant sigma_t and albedo; give them as a <float>, <rgb> or <spectrum> (a heterogeneous medium's density grid or a spatially varying albedo cannot be rendered here)";

const MEDIUM_TAKES: &str = "sigma_t, albedo (or sigma_a, sigma_s), scale, sample_emitters, has_spectral_extinction, and a nested <phase>";

/// The media read so far, each once: the scene's [`Medium`]s.
#[derive(Default)]
pub(super) struct Media {
    pub list: Vec<Medium>,
    /// The index in `list` of each `<medium>` element read.
    index: HashMap<NodeKey, usize>,
}

/// A shape's `interior` and `exterior` media (indices into the scene's).
#[derive(Default)]
pub(super) struct Boundary {
    pub interior: Option<usize>,
    pub exterior: Option<usize>,
}

impl<'a> Loader<'a> {
    /// The index in the scene's media of `node` (a `<medium>`), read the
    /// first time it is used.
    pub(super) fn medium_index(&mut self, node: Node<'a, 'a>) -> Result<usize, SceneError> {
        let key = self.node_key(node);
        if let Some(&i) = self.media.index.get(&key) {
            return Ok(i);
        }
        let medium = self.nested(node, Self::medium)?;
        self.media.list.push(medium);
        let i = self.media.list.len() - 1;
        self.media.index.insert(key, i);
        Ok(i)
    }

    /// A top-level `<medium>` or `<phase>`: checked (so that errors show
    /// even if unused), kept only where it is referenced; without an id
    /// nothing can use it (as in Mitsuba), which is a warning.
    pub(super) fn declared_medium(&mut self, node: Node<'a, 'a>) -> Result<(), SceneError> {
        if node.tag_name().name() == "phase" {
            self.phase(node)?;
        } else {
            self.nested(node, Self::medium)?;
        }
        if node.attribute("id").is_none() {
            self.warn(
                node,
                "declared at the top level without an id, it is used by nothing (as in Mitsuba; a medium does not fill the scene): give it an id and <ref> it from the <sensor> (the medium around the camera) or from a shape (name=\"interior\" or \"exterior\")",
            );
        }
        Ok(())
    }

    /// A shape's medium `c` (nested, or a `<ref>` to `target`), set as
    /// the side its name says.
    pub(super) fn shape_medium(
        &mut self,
        c: Node<'a, 'a>,
        target: Node<'a, 'a>,
        boundary: &mut Boundary,
    ) -> Result<(), SceneError> {
        let name = self.attr(c, "name")?;
        let slot = match name.as_deref() {
            Some("interior") => &mut boundary.interior,
            Some("exterior") => &mut boundary.exterior,
            other => {
                let given = other.map_or("none".to_string(), |n| format!("'{n}'"));
                let msg = format!(
                    "a shape's medium needs name=\"interior\" or name=\"exterior\" (the side of the surface it fills), not {given} (Mitsuba would ignore it silently)"
                );
                return Err(self.misplaced(c, target, &msg));
            }
        };
        if slot.is_some() {
            let side = name.unwrap_or_default();
            return self.fail(c, format!("the shape already has an {side} medium"));
        }
        *slot = Some(self.medium_index(target)?);
        Ok(())
    }

    /// The error for `c`, nested in an emitter (where nothing may be):
    /// `msg`, or for a medium, [`LIGHT_MEDIUM`].
    pub(super) fn emitter_child(&self, c: Node<'a, 'a>, msg: &str) -> SceneError {
        match self.resolve(c) {
            Ok(t) if t.tag_name().name() == "medium" => self.misplaced(c, t, LIGHT_MEDIUM),
            Ok(_) => self.err(c, msg),
            Err(e) => e,
        }
    }

    /// A `<medium>` element.
    pub(super) fn medium(&mut self, node: Node<'a, 'a>) -> Result<Medium, SceneError> {
        self.type_among(node, "medium", &["homogeneous"])?;
        let el = self.element(node)?;
        let mut phase = None;
        for c in el.nested.iter().copied() {
            let target = self.resolve(c)?;
            if target.tag_name().name() != "phase" {
                let msg = "a <medium> may only contain a <phase> (or a <ref> to one)";
                return Err(self.misplaced(c, target, msg));
            }
            if phase.is_some() {
                // Mitsuba: "Only a single phase function can be specified per medium"
                return self.fail(c, "the medium already has a phase function");
            }
            phase = Some(self.phase(target)?);
        }
        let (sigma_t, albedo) = coefficients(&el)?;
        el.get_bool("sample_emitters")?;
        el.get_bool("has_spectral_extinction")?;
        el.reject_unused(MEDIUM_TAKES)?;
        Ok(Medium {
            sigma_t,
            albedo,
            phase: phase.unwrap_or(Phase::Isotropic),
            origin: self.origin(node),
        })
    }

    /// A `<phase>` element.
    fn phase(&self, node: Node<'a, 'a>) -> Result<Phase, SceneError> {
        let ty = self.type_among(node, "phase", &["isotropic", "hg"])?;
        let el = self.element(node)?;
        if let Some(c) = el.nested.first() {
            return self.fail(*c, "a phase function has no nested objects here");
        }
        if ty == "isotropic" {
            el.reject_unused("no properties")?;
            return Ok(Phase::Isotropic);
        }
        let g = el.get_float("g")?.unwrap_or(0.8);
        el.reject_unused("g")?;
        // Mitsuba (src/phase/hg.cpp) checks the single-precision value.
        let g32 = g as f32;
        if !(g32 > -1.0 && g32 < 1.0) {
            return el.fail_at_property(
                "g",
                format!("g must lie strictly between -1 and 1, not {g} (Mitsuba: \"The asymmetry parameter must lie in the interval (-1, 1)!\")"),
            );
        }
        Ok(Phase::HenyeyGreenstein { g: g32 })
    }
}

/// `sigma_t` (with `scale` applied) and `albedo`, from `sigma_t` and
/// `albedo` or from `sigma_a` and `sigma_s`.
fn coefficients(el: &Element) -> Result<(Rgb, Rgb), SceneError> {
    let scale = el.get_float("scale")?.unwrap_or(1.0);
    if scale < 0.0 {
        return el.fail_at_property("scale", format!("scale must not be negative, not {scale}"));
    }
    let (sigma_t, albedo) = if el.has("sigma_a") || el.has("sigma_s") {
        if let Some(mixed) = ["sigma_t", "albedo"].into_iter().find(|n| el.has(n)) {
            return el.fail_at_property(
                mixed,
                "give either sigma_t and albedo (Mitsuba 3's) or sigma_a and sigma_s, not both",
            );
        }
        let sigma_a = el.get_unbounded_rgb("sigma_a", 0.0)?;
        let sigma_s = el.get_unbounded_rgb("sigma_s", 0.0)?;
        let sigma_t = sigma_a + sigma_s;
        let ratio = |s: f32, t: f32| if t > 0.0 { (s / t).min(1.0) } else { 0.0 };
        let albedo = Rgb {
            x: ratio(sigma_s.x, sigma_t.x),
            y: ratio(sigma_s.y, sigma_t.y),
            z: ratio(sigma_s.z, sigma_t.z),
        };
        (sigma_t, albedo)
    } else {
        (extinction(el)?, albedo(el)?)
    };
    let sigma_t = sigma_t * scale as f32;
    if !sigma_t.is_finite() {
        let at = ["sigma_t", "sigma_a", "sigma_s"]
            .into_iter()
            .find(|n| el.has(n));
        let msg = "sigma_t times scale is beyond single precision (about 3.4e38)";
        return el.fail_at_property(at.unwrap_or("scale"), msg);
    }
    Ok((sigma_t, albedo))
}

/// Mitsuba 3's `sigma_t`: not negative, and an `<rgb>` within [0, 1].
fn extinction(el: &Element) -> Result<Rgb, SceneError> {
    let sigma_t = el.get_rgb("sigma_t", 1.0, true)?;
    if let Some(p) = el.query("sigma_t")
        && matches!(p.value, Value::Rgb(_))
        && sigma_t.max_elem() > 1.0
    {
        return el.fail(
            p.node,
            "an <rgb> sigma_t must lie in [0, 1]: Mitsuba reads it as a reflectance-like colour (\"Invalid RGB reflectance value\"); give its hue in [0, 1] and its magnitude in 'scale', or a <float> or <spectrum value=\"...\"/>",
        );
    }
    Ok(sigma_t)
}

/// `albedo`: a constant colour in [0, 1].
fn albedo(el: &Element) -> Result<Rgb, SceneError> {
    if let Some(p) = el.query("albedo")
        && matches!(p.value, Value::Texture(_))
    {
        return el.fail(
            p.node,
            "a textured albedo is not supported: a homogeneous medium's albedo is constant here; give a <float>, <rgb> or <spectrum>",
        );
    }
    let albedo = el.get_rgb("albedo", 0.75, false)?;
    let lowest = albedo.x.min(albedo.y).min(albedo.z);
    if lowest < 0.0 || albedo.max_elem() > 1.0 {
        return el.fail_at_property(
            "albedo",
            format!(
                "albedo must lie in [0, 1] (it is sigma_s / sigma_t), not ({}, {}, {})",
                albedo.x, albedo.y, albedo.z
            ),
        );
    }
    Ok(albedo)
}
