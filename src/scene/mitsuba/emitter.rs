//! `<emitter>` → [`Light`] (top level) or a shape's emission (nested `area`).
//!
//! * `point`: `intensity` (W/sr, default 1), `position` or `to_world`.
//! * `spot`: `intensity`, `to_world` (local +z is the axis),
//!   `cutoff_angle` (default 20°), `beam_width` (default ¾ of the cutoff).
//! * `directional`: `irradiance` (W/m², default 1), `direction` or
//!   `to_world` (local +z).
//! * `area`, only inside a `<shape>`: `radiance` (default 1); no `to_world`.
//! * `constant` (an environment): `radiance` (default 1), a colour.
//! * `envmap` (an environment): `filename` (a latitude-longitude image:
//!   OpenEXR, or PNG/JPEG sRGB-decoded, as Mitsuba's `Bitmap::convert` to
//!   linear RGB, as is RGBE `.hdr`), `scale` (default 1), `to_world`
//!   (a rotation; others are refused), `mis_compensation` (accepted and
//!   ignored: it only changes how Mitsuba's own light sampling is
//!   weighted, not the image it converges to). Negative texel channels
//!   are taken as 0, with a warning (a photon's flux is never negative). Mitsuba's
//!   (src/emitters/envmap.cpp) padding of images smaller than 2x3 is done
//!   here, in [`EnvMap`]'s layout.
//!
//! A scene has at most one environment emitter (as Mitsuba's
//! src/render/scene.cpp). The sky models (`sunsky`, `skysun`, `sky`, `sun`)
//! are errors. A `<medium>` in an emitter is an error (Mitsuba's emitters
//! take one): lights are in the sensor's medium, and an area light emits
//! into its shape's exterior (`medium.rs`).

use std::sync::Arc;

use roxmltree::Node;

use super::props::Element;
use super::{Loader, SceneError};
use crate::math::{Transform, Vec3, vec3};
use crate::scene::texture::read_texels;
use crate::scene::{EnvMap, Light, Rgb, Texture};

const SKY_EMITTERS: &[&str] = &["sunsky", "skysun", "sky", "sun"];

impl<'a> Loader<'a> {
    /// A top-level emitter.
    pub(super) fn emitter(&mut self, node: Node<'a, 'a>) -> Result<Light, SceneError> {
        let ty = self.required_attr(node, "type")?;
        if SKY_EMITTERS.contains(&ty.as_str()) {
            return self.fail(
                node,
                format!(
                    "the '{ty}' sky model is not supported; use an 'envmap' (an image of the sky) or 'constant'"
                ),
            );
        }
        if ty == "area" {
            return self.fail(node, "an area emitter must be nested inside a <shape>");
        }
        // area is named as supported: it is, nested in a shape
        self.type_among(
            node,
            "emitter",
            &["area", "point", "spot", "directional", "constant", "envmap"],
        )?;
        let el = self.element(node)?;
        if let Some(c) = el.nested.first() {
            return Err(self.emitter_child(*c, "an emitter has no nested objects here"));
        }
        let to_world = el.get_transform("to_world")?.map(|(t, _)| t);
        match ty.as_str() {
            "point" => point(&el, to_world),
            "spot" => spot(&el, to_world),
            "constant" => {
                // Mitsuba (src/emitters/constant.cpp): radiance defaults to 1.
                let radiance = el.get_rgb("radiance", 1.0, true)?;
                el.reject_unused("radiance")?;
                Ok(Light::Constant { radiance })
            }
            "envmap" => self.envmap(&el, to_world),
            _ => directional(&el, to_world),
        }
    }

    /// An `envmap`: its image through the file resolver, padded as
    /// Mitsuba pads it, its scale and rotation.
    fn envmap(
        &mut self,
        el: &Element<'a>,
        to_world: Option<Transform>,
    ) -> Result<Light, SceneError> {
        let scale = el.get_float("scale")?.unwrap_or(1.0);
        el.ignore(&["mis_compensation"]);
        let Some(filename) = el.get_string("filename")? else {
            return self.fail(
                el.node,
                "missing property 'filename' (the environment image)",
            );
        };
        el.reject_unused("filename, scale, to_world, mis_compensation")?;
        if !(scale.is_finite() && scale >= 0.0 && scale <= f32::MAX as f64) {
            return el.fail_at_property(
                "scale",
                format!("scale must be a finite number >= 0, not {scale}"),
            );
        }
        let to_world = to_world.unwrap_or(Transform::IDENTITY);
        if !is_rotation(&to_world) {
            return el.fail_at_property(
                "to_world",
                "an envmap's to_world must be a rotation (no scale, shear or mirroring) in the built-in backend",
            );
        }
        let path = self.resolver.resolve(&filename);
        let ext = path.extension().map(|e| e.to_string_lossy().to_lowercase());
        if matches!(ext.as_deref(), Some("pfm" | "tga" | "bmp")) {
            return el.fail_at_property(
                "filename",
                format!(
                    "'{filename}': this image format is not supported by the built-in backend; convert it to OpenEXR (.exr) or RGBE (.hdr)"
                ),
            );
        }
        if !path.is_file() {
            return el.fail_at_property(
                "filename",
                format!(
                    "environment map '{filename}' not found or not a regular file (looked for {})",
                    path.display()
                ),
            );
        }
        let (w, h, texels) = read_texels(&path, false).map_err(|e| self.err(el.node, e))?;
        if let Some(i) = texels.iter().position(|t| !t.is_finite()) {
            return el.fail_at_property(
                "filename",
                format!(
                    "'{filename}': texel ({}, {}) is not finite; fix the image",
                    i % w,
                    i / w
                ),
            );
        }
        let negative = texels
            .iter()
            .filter(|t| t.min(Vec3::ZERO) != Vec3::ZERO)
            .count();
        if negative > 0 {
            self.warn(
                el.node,
                format!("'{filename}': {negative} texels have negative channels, taken as 0"),
            );
        }
        let texels = texels.into_iter().map(|t| t.max(Vec3::ZERO)).collect();
        let (width, height, texels) = pad_to_2x3(w, h, texels);
        Ok(Light::EnvMap(EnvMap {
            width,
            height,
            texels: Arc::new(texels),
            scale: scale as f32,
            to_world,
        }))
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
            return Err(self.emitter_child(*c, "an area emitter has no nested objects"));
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

/// Whether the linear part of `t` is a rotation: orthonormal columns, to
/// 1e-3 (the corpus writes rotation matrices with 6 digits), determinant +1.
fn is_rotation(t: &Transform) -> bool {
    let col = |j: usize| [t.m[0][j], t.m[1][j], t.m[2][j]];
    let dot = |a: [f64; 3], b: [f64; 3]| a[0] * b[0] + a[1] * b[1] + a[2] * b[2];
    let orthonormal = (0..3)
        .all(|i| (0..3).all(|j| (dot(col(i), col(j)) - f64::from(u8::from(i == j))).abs() < 1e-3));
    orthonormal && t.det3() > 0.0
}

/// Mitsuba's `Bitmap::pad_to(2, 3)` (src/core/bitmap.cpp), as envmap.cpp
/// applies it: columns extended by repeating the last one, then rows by
/// repeating the last row.
fn pad_to_2x3(w: usize, h: usize, texels: Vec<Rgb>) -> (usize, usize, Vec<Rgb>) {
    let (nw, nh) = (w.max(2), h.max(3));
    if (nw, nh) == (w, h) {
        return (w, h, texels);
    }
    let mut out = Vec::with_capacity(nw * nh);
    for y in 0..nh {
        let row = &texels[y.min(h - 1) * w..][..w];
        out.extend((0..nw).map(|x| row[x.min(w - 1)]));
    }
    (nw, nh, out)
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
    // Mitsuba refuses a texture that does not vary ("must be spatially
    // varying (e.g. bitmap type)").
    let texture = match el.query("texture") {
        None => None,
        Some(_) => match el.get_texture("texture", 1.0, true)? {
            Texture::Const(_) => {
                return el.fail_at_property(
                    "texture",
                    "a spot's 'texture' must vary over the beam (e.g. a bitmap), as Mitsuba requires; for a constant colour scale 'intensity' instead",
                );
            }
            t => Some(t),
        },
    };
    el.reject_unused("to_world, intensity, cutoff_angle, beam_width, texture")?;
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
        texture,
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
    fn a_spot_takes_a_varying_texture() {
        let s = ok(&format!(
            r#"{RECT}<emitter type="spot"><texture name="texture" type="checkerboard"/></emitter>"#
        ));
        let Light::Spot { ref texture, .. } = s.lights[1] else {
            panic!()
        };
        assert!(matches!(
            texture,
            Some(crate::scene::Texture::Checkerboard { .. })
        ));
        fails_with(
            &format!(r#"{RECT}<emitter type="spot"><rgb name="texture" value="0.5"/></emitter>"#),
            "a spot's 'texture' must vary over the beam",
        );
    }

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
            ref texture,
        } = s.lights[1]
        else {
            panic!()
        };
        assert_eq!(*texture, None);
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

        fails_with(r#"<emitter type="sunsky"/>"#, "sky model is not supported");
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

    /// `constant` and `envmap` load; a second environment, a non-rotation
    /// to_world, a PFM file and a missing file are refused, RGBE is read; images
    /// smaller than 2x3 are padded as Mitsuba's `Bitmap::pad_to`.
    #[test]
    fn environment_emitters() {
        use crate::image::{Image, write_exr};
        use crate::scene::EnvMap;
        let s = ok(&format!(
            r#"{RECT}<emitter type="constant"><rgb name="radiance" value="0.5, 1, 2"/></emitter>"#
        ));
        assert_eq!(
            s.lights[1],
            Light::Constant {
                radiance: vec3(0.5, 1.0, 2.0)
            }
        );
        let s = ok(&format!(r#"{RECT}<emitter type="constant"/>"#));
        assert_eq!(
            s.lights[1],
            Light::Constant {
                radiance: Vec3::ONE
            }
        );

        let dir = tempfile::tempdir().unwrap();
        // 1x2: padded to 2x3 by repeating the last column, then the last row.
        let img = Image::from_fn(1, 2, |_, y| [1.0 + y as f32, -0.5, 3.0]);
        write_exr(&dir.path().join("env.exr"), &img).unwrap();
        let xml = |body: &str| format!("<scene version=\"3.0.0\">{SENSOR}{RECT}{body}</scene>");
        let envmap = r#"<emitter type="envmap"><string name="filename" value="env.exr"/>
            <float name="scale" value="2"/><boolean name="mis_compensation" value="true"/>
            <transform name="to_world"><rotate y="1" angle="90"/></transform></emitter>"#;
        let s = load_in(dir.path(), &xml(envmap), &[]).unwrap_or_else(|e| panic!("{e}"));
        let Light::EnvMap(EnvMap {
            width,
            height,
            texels,
            scale,
            to_world,
        }) = &s.lights[0]
        else {
            panic!("{:?}", s.lights[0])
        };
        assert_eq!((*width, *height, *scale), (2, 3, 2.0));
        let (a, b) = (vec3(1.0, 0.0, 3.0), vec3(2.0, 0.0, 3.0));
        assert_eq!(texels.as_slice(), &[a, a, b, b, b, b]);
        assert!(close(
            to_world.vector(vec3(1.0, 0.0, 0.0)),
            vec3(0.0, 0.0, -1.0)
        ));
        assert!(
            s.warnings.iter().any(|w| w.contains("negative channels")),
            "{:?}",
            s.warnings
        );

        let refused = |body: &str, needle: &str| {
            let e = load_in(dir.path(), &xml(body), &[]).expect_err("should not load");
            assert!(
                e.to_string().starts_with("scene.xml:") && e.to_string().contains(needle),
                "{e}"
            );
        };
        refused(
            &format!("{envmap}<emitter type=\"constant\"/>"),
            "only one environment emitter",
        );
        refused(
            r#"<emitter type="envmap"><string name="filename" value="env.exr"/>
               <transform name="to_world"><scale value="2"/></transform></emitter>"#,
            "must be a rotation",
        );
        refused(
            r#"<emitter type="envmap"><string name="filename" value="sky.pfm"/></emitter>"#,
            "convert it to OpenEXR",
        );
        // RGBE: linear as stored (these values are exact in RGBE)
        let rgbe = [
            image::Rgb([0.5f32, 1.0, 2.0]),
            image::Rgb([0.25, 0.0, 4.0]),
            image::Rgb([1.5, 3.0, 0.75]),
            image::Rgb([8.0, 0.125, 1.0]),
            image::Rgb([0.0, 0.0, 0.0]),
            image::Rgb([1.0, 1.0, 1.0]),
        ];
        let f = std::fs::File::create(dir.path().join("sky.hdr")).unwrap();
        image::codecs::hdr::HdrEncoder::new(f)
            .encode(&rgbe, 2, 3)
            .unwrap();
        let hdr = r#"<emitter type="envmap"><string name="filename" value="sky.hdr"/></emitter>"#;
        let s = load_in(dir.path(), &xml(hdr), &[]).unwrap_or_else(|e| panic!("{e}"));
        let Light::EnvMap(EnvMap { texels, .. }) = &s.lights[0] else {
            panic!("{:?}", s.lights[0])
        };
        let want: Vec<Vec3> = rgbe.iter().map(|p| vec3(p.0[0], p.0[1], p.0[2])).collect();
        assert_eq!(texels.as_slice(), want.as_slice());
        refused(
            r#"<emitter type="envmap"><string name="filename" value="none.exr"/></emitter>"#,
            "not found",
        );
        refused(r#"<emitter type="envmap"/>"#, "missing property 'filename'");
        refused(
            r#"<emitter type="envmap"><string name="filename" value="env.exr"/><float name="gamma" value="2"/></emitter>"#,
            "has no property 'gamma'",
        );
    }
}
