//! `<emitter>` → [`Light`] (top level) or a shape's emission (nested `area`).
//!
//! * `point`: `intensity` (W/sr, default 1), `position` or `to_world`.
//! * `spot`: `intensity`, `to_world` (local +z is the axis),
//!   `cutoff_angle` (default 20°), `beam_width` (default ¾ of the cutoff).
//! * `directional`: `irradiance` (W/m², default 1), `direction` or
//!   `to_world` (local +z).
//! * `area`, only inside a `<shape>`: `radiance` (default 1); no `to_world`.
//!
//! Environment emitters (`constant`, `envmap`, `sunsky`, ...) are errors.

use roxmltree::Node;

use super::props::Element;
use super::{Loader, SceneError};
use crate::math::{Transform, Vec3, vec3};
use crate::scene::{Light, Rgb};

const ENV_EMITTERS: &[&str] = &["constant", "envmap", "sunsky", "skysun", "sky", "sun"];

impl<'a> Loader<'a> {
    /// A top-level emitter.
    pub(super) fn emitter(&mut self, node: Node<'a, 'a>) -> Result<Light, SceneError> {
        let ty = self.required_attr(node, "type")?;
        if ENV_EMITTERS.contains(&ty.as_str()) {
            return self.fail(node, "environment emitters are not supported");
        }
        if ty == "area" {
            return self.fail(node, "an area emitter must be nested inside a <shape>");
        }
        // area is named as supported: it is, nested in a shape
        self.type_among(node, "emitter", &["area", "point", "spot", "directional"])?;
        let el = self.element(node)?;
        if let Some(c) = el.nested.first() {
            return self.fail(*c, "an emitter has no nested objects here");
        }
        let to_world = el.get_transform("to_world")?.map(|(t, _)| t);
        match ty.as_str() {
            "point" => point(&el, to_world),
            "spot" => spot(&el, to_world),
            _ => directional(&el, to_world),
        }
    }

    /// The radiance of an `area` emitter nested in a shape.
    pub(super) fn area_emitter(&mut self, node: Node<'a, 'a>) -> Result<Rgb, SceneError> {
        let ty = self.required_attr(node, "type")?;
        if ty != "area" {
            return self.fail(
                node,
                format!("only 'area' emitters can be nested in a shape, not '{ty}'"),
            );
        }
        let el = self.element(node)?;
        if let Some(c) = el.nested.first() {
            return self.fail(*c, "an area emitter has no nested objects");
        }
        if let Some(p) = el.query("to_world") {
            // Mitsuba (src/emitters/area.cpp) rejects it the same way.
            return self.fail(
                p.node,
                "an area emitter takes the shape's transform; it has no to_world",
            );
        }
        // Mitsuba (src/emitters/area.cpp): radiance defaults to 1.
        let radiance = el.get_emission("radiance", 1.0)?;
        el.reject_unused("radiance")?;
        Ok(radiance)
    }
}

/// Point or vector property `key` if given, else `from_to_world` of
/// `to_world` (identity if absent); both given is an error.
fn xyz_or(
    el: &Element,
    key: &str,
    to_world: Option<Transform>,
    from_to_world: impl Fn(Transform) -> Vec3,
) -> Result<Vec3, SceneError> {
    match (el.get_xyz(key)?, to_world) {
        (Some(_), Some(_)) => el.fail(
            el.node,
            format!("give either '{key}' or 'to_world', not both"),
        ),
        (Some(p), None) => Ok(vec3(p[0] as f32, p[1] as f32, p[2] as f32)),
        (None, t) => Ok(from_to_world(t.unwrap_or(Transform::IDENTITY))),
    }
}

fn point(el: &Element, to_world: Option<Transform>) -> Result<Light, SceneError> {
    let intensity = el.get_emission("intensity", 1.0)?;
    let position = xyz_or(el, "position", to_world, |t| t.point(Vec3::ZERO))?;
    el.reject_unused("position, to_world, intensity")?;
    Ok(Light::Point {
        position,
        intensity,
    })
}

fn spot(el: &Element, to_world: Option<Transform>) -> Result<Light, SceneError> {
    let intensity = el.get_emission("intensity", 1.0)?;
    // Mitsuba (src/emitters/spot.cpp): cutoff 20°, beam = cutoff·3/4.
    let cutoff = el.get_float("cutoff_angle")?.unwrap_or(20.0);
    let beam = el.get_float("beam_width")?.unwrap_or(cutoff * 3.0 / 4.0);
    el.reject_unused("to_world, intensity, cutoff_angle, beam_width")?;
    if !(cutoff > 0.0 && cutoff <= 180.0) {
        return el.fail(
            el.node,
            format!("cutoff_angle must be in (0, 180] degrees, not {cutoff}"),
        );
    }
    if !(beam >= 0.0 && beam <= cutoff) {
        return el.fail(
            el.node,
            format!("beam_width ({beam}) must be between 0 and cutoff_angle ({cutoff})"),
        );
    }
    Ok(Light::Spot {
        to_world: to_world.unwrap_or(Transform::IDENTITY),
        intensity,
        cutoff_angle: cutoff.to_radians() as f32,
        beam_width: beam.to_radians() as f32,
    })
}

fn directional(el: &Element, to_world: Option<Transform>) -> Result<Light, SceneError> {
    let irradiance = el.get_emission("irradiance", 1.0)?;
    // Mitsuba (src/emitters/directional.cpp): local +z
    let d = xyz_or(el, "direction", to_world, |t| t.vector(vec3(0.0, 0.0, 1.0)))?;
    el.reject_unused("direction, to_world, irradiance")?;
    if d.length() <= 0.0 || !d.is_finite() {
        return el.fail(el.node, "the direction is zero");
    }
    Ok(Light::Directional {
        direction: d.normalize(),
        irradiance,
    })
}

#[cfg(test)]
mod tests {
    use super::super::test_support::*;

    #[test]
    fn emitters() {
        let s = ok(&format!(
            r#"{RECT}<emitter type="spot"><rgb name="intensity" value="2"/></emitter>
                      <emitter type="spot"><float name="cutoff_angle" value="40"/><float name="beam_width" value="10"/></emitter>
                      <emitter type="directional"><vector name="direction" value="0, -3, 4"/><rgb name="irradiance" value="3"/></emitter>
                      <emitter type="directional"><transform name="to_world"><rotate x="1" angle="90"/></transform></emitter>
                      <emitter type="point"><spectrum name="intensity" value="7"/><transform name="to_world"><translate y="2"/></transform></emitter>"#
        ));
        let Light::Spot {
            to_world,
            intensity,
            cutoff_angle,
            beam_width,
        } = s.lights[1]
        else {
            panic!()
        };
        assert_eq!(
            (to_world, intensity),
            (Transform::IDENTITY, Vec3::splat(2.0))
        );
        assert!(
            (cutoff_angle - 20f32.to_radians()).abs() < 1e-7
                && (beam_width - 15f32.to_radians()).abs() < 1e-7
        );
        let Light::Spot {
            cutoff_angle,
            beam_width,
            ..
        } = s.lights[2]
        else {
            panic!()
        };
        assert!(
            (cutoff_angle - 40f32.to_radians()).abs() < 1e-7
                && (beam_width - 10f32.to_radians()).abs() < 1e-7
        );
        assert_eq!(
            s.lights[3],
            Light::Directional {
                direction: vec3(0.0, -0.6, 0.8),
                irradiance: Vec3::splat(3.0)
            }
        );
        let Light::Directional {
            direction,
            irradiance,
        } = s.lights[4]
        else {
            panic!()
        };
        assert!(close(direction, vec3(0.0, -1.0, 0.0)) && irradiance == Vec3::ONE);
        assert_eq!(
            s.lights[5],
            Light::Point {
                position: vec3(0.0, 2.0, 0.0),
                // Mitsuba 3.9.1 (scalar_rgb, mi.traverse): a uniform
                // spectrum on an emitter is 7 * xyz_to_srgb(1, 1, 1)
                intensity: vec3(8.433_557_5, 6.638_037, 6.362_412_5)
            }
        );

        let s = ok(
            r#"<shape type="disk"><emitter type="area"><rgb name="radiance" value="1, 2, 3"/></emitter></shape>"#,
        );
        assert_eq!(s.shapes[0].emission, Some(vec3(1.0, 2.0, 3.0)));

        fails_with(
            r#"<emitter type="constant"/>"#,
            "environment emitters are not supported",
        );
        fails_with(
            r#"<emitter type="envmap"><string name="filename" value="a.exr"/></emitter>"#,
            "environment emitters are not supported",
        );
        fails_with(
            r#"<emitter type="area"/>"#,
            "must be nested inside a <shape>",
        );
        fails_with(
            r#"<emitter type="projector"/>"#,
            "unsupported emitter type 'projector'",
        );
        fails_with(
            r#"<shape type="cube"><emitter type="point"/></shape>"#,
            "only 'area' emitters",
        );
        fails_with(
            r#"<shape type="cube"><emitter type="area"><transform name="to_world"/></emitter></shape>"#,
            "no to_world",
        );
        fails_with(
            r#"<emitter type="spot"><float name="cutoff_angle" value="10"/><float name="beam_width" value="20"/></emitter>"#,
            "beam_width",
        );
        fails_with(
            r#"<emitter type="point"><point name="position" value="1"/><transform name="to_world"/></emitter>"#,
            "either 'position' or 'to_world'",
        );
        fails_with(
            r#"<emitter type="directional"><vector name="direction" value="0"/></emitter>"#,
            "direction is zero",
        );
        fails_with(
            r#"<emitter type="point"><rgb name="radiance" value="1"/></emitter>"#,
            "has no property 'radiance'",
        );
        let e = fails(&format!("<scene version=\"3.0.0\">{SENSOR}{RECT}</scene>"));
        assert!(e.message.contains("the scene has no light"), "{e}");
    }
}
