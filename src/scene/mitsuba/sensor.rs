//! `<sensor type="perspective">`, `type="thinlens"` or
//! `type="orthographic"` and its `<sampler>` → [`Camera`].
//!
//! Sensor properties: `to_world` (no scale for the perspective ones, as
//! Mitsuba; an orthographic sensor's scale sets its view rectangle, local
//! [-1, 1] x [-1/aspect, 1/aspect]), `fov` with
//! `fov_axis` (x, y, smaller, larger, diagonal) or `focal_length` (35 mm
//! equivalent, default 50mm, over the diagonal; not for `orthographic`),
//! `near_clip`, `far_clip`;
//! for `thinlens` also `aperture_radius` (required, as in Mitsuba) and
//! `focus_distance` (default `far_clip`, as in Mitsuba); for `perspective`
//! `focus_distance` is accepted and ignored; `shutter_open`,
//! `shutter_close` are accepted and ignored; a non-zero `principal_point_offset_x`/`_y` is an error. Nested:
//! one `<film>` ([`super::film`]), one `<sampler>`, any type, of which
//! only `sample_count` is read (`seed` is ignored; anything else is a
//! warning), and one `<medium>` (or `<ref>` to one) under any name or none,
//! as Mitsuba's `Endpoint` takes it: the medium the camera is in
//! (`medium.rs`).

use roxmltree::Node;

use super::props::Element;
use super::{Loader, SceneError};
use crate::math::Transform;
use crate::scene::{Camera, FovAxis, Lens};

impl<'a> Loader<'a> {
    /// The camera and its medium (checked; the scene takes it for the
    /// first sensor).
    pub(super) fn sensor(
        &mut self,
        node: Node<'a, 'a>,
    ) -> Result<(Camera, Option<Node<'a, 'a>>), SceneError> {
        let kind = self.type_among(node, "sensor", &["perspective", "thinlens", "orthographic"])?;
        let el = self.element(node)?;
        let orthographic = kind == "orthographic";
        let (to_world, (fov, fov_axis)) = if orthographic {
            // Mitsuba's orthographic sensor reads no field of view.
            (orthographic_to_world(&el)?, (90.0, FovAxis::X))
        } else {
            (camera_to_world(&el)?, field_of_view(&el)?)
        };
        let near_clip = clip_planes(&el)?;
        let lens = if kind == "thinlens" {
            Some(thin_lens(&el, el.get_float("far_clip")?.unwrap_or(1e4))?)
        } else {
            if !orthographic {
                el.ignore(&["focus_distance"]);
            }
            None
        };
        el.ignore(&["shutter_open", "shutter_close"]);
        el.reject_unused(match kind.as_str() {
            "thinlens" => {
                "to_world, fov, fov_axis, focal_length, near_clip, far_clip, aperture_radius, focus_distance, shutter_open, shutter_close"
            }
            "orthographic" => "to_world, near_clip, far_clip, shutter_open, shutter_close",
            _ => {
                "to_world, fov, fov_axis, focal_length, near_clip, far_clip, focus_distance, shutter_open, shutter_close"
            }
        })?;

        let (mut width, mut height, mut spp) = (768usize, 576usize, 4u32);
        let (mut film_seen, mut sampler_seen, mut medium) = (false, false, None);
        for r in el.nested.iter().copied() {
            let c = self.resolve(r)?;
            match c.tag_name().name() {
                "film" if !film_seen => {
                    film_seen = true;
                    (width, height) = self.film(c)?;
                }
                "sampler" if !sampler_seen => {
                    sampler_seen = true;
                    spp = self.sampler(c)?;
                }
                "medium" if medium.is_none() => {
                    self.nested(c, Self::medium)?;
                    medium = Some(c);
                }
                "film" | "sampler" | "medium" => return self.fail(c, "the sensor already has one"),
                _ => {
                    let msg = "a <sensor> may only contain a <film>, a <sampler> and a <medium>";
                    return Err(self.misplaced(r, c, msg));
                }
            }
        }
        let camera = Camera {
            to_world,
            orthographic,
            fov,
            fov_axis,
            near_clip: near_clip as f32,
            width,
            height,
            samples_per_pixel: spp,
            lens,
        };
        Ok((camera, medium))
    }

    /// The sampler's `sample_count` (eye samples per pixel per iteration).
    fn sampler(&mut self, node: Node<'a, 'a>) -> Result<u32, SceneError> {
        let el = self.element(node)?;
        if let Some(c) = el.nested.first() {
            return self.fail(*c, "a <sampler> has no nested objects");
        }
        let spp = el.get_int("sample_count")?.unwrap_or(4);
        if spp <= 0 || spp > u32::MAX as i64 {
            return el.fail_at_property(
                "sample_count",
                format!("sample_count must be positive, not {spp}"),
            );
        }
        el.ignore(&["seed"]);
        self.warn_unused(&el);
        Ok(spp as u32)
    }
}

/// `near_clip` (default 1e-2, positive, below `far_clip`, default 1e4),
/// and no principal point offset.
fn clip_planes(el: &Element) -> Result<f64, SceneError> {
    let near_clip = el.get_float("near_clip")?.unwrap_or(1e-2);
    let far_clip = el.get_float("far_clip")?.unwrap_or(1e4);
    if near_clip <= 0.0 {
        return el.fail(el.node, "near_clip must be greater than zero");
    }
    if near_clip >= far_clip {
        return el.fail(el.node, "near_clip must be smaller than far_clip");
    }
    for key in ["principal_point_offset_x", "principal_point_offset_y"] {
        if let Some(v) = el.get_float(key)?
            && v != 0.0
        {
            return el.fail_at_property(key, "a principal point offset is not supported");
        }
    }
    Ok(near_clip)
}

/// An orthographic sensor's `to_world`: any affine map whose three axes
/// are non-zero (its x and y scale set the view rectangle).
fn orthographic_to_world(el: &Element) -> Result<Transform, SceneError> {
    let Some((t, tnode)) = el.get_transform("to_world")? else {
        return Ok(Transform::IDENTITY);
    };
    let degenerate = (0..3).any(|j| {
        let n2: f64 = (0..3).map(|i| t.m[i][j] * t.m[i][j]).sum();
        !(n2 > 1e-24 && n2.is_finite())
    });
    if degenerate {
        return el.fail(
            tnode,
            "the orthographic camera's to_world collapses an axis (a zero scale)",
        );
    }
    Ok(t)
}

/// A `thinlens` sensor's lens: `aperture_radius` (required, at least 0)
/// and `focus_distance` (default `far_clip`, positive).
fn thin_lens(el: &Element, far_clip: f64) -> Result<Lens, SceneError> {
    let Some(aperture) = el.get_float("aperture_radius")? else {
        return el.fail(
            el.node,
            "a thinlens sensor needs an 'aperture_radius' (Mitsuba requires it too)",
        );
    };
    if !(0.0..1e15).contains(&aperture) {
        return el.fail_at_property(
            "aperture_radius",
            format!("aperture_radius must be 0 or more, not {aperture}"),
        );
    }
    let focus = el.get_float("focus_distance")?.unwrap_or(far_clip);
    if !(focus > 0.0 && focus < 1e15) {
        return el.fail_at_property(
            "focus_distance",
            format!("focus_distance must be positive, not {focus}"),
        );
    }
    Ok(Lens {
        aperture_radius: aperture as f32,
        focus_distance: focus as f32,
    })
}

/// The sensor's `to_world`, which must not scale.
fn camera_to_world(el: &Element) -> Result<Transform, SceneError> {
    let Some((t, tnode)) = el.get_transform("to_world")? else {
        return Ok(Transform::IDENTITY);
    };
    // Mitsuba's perspective sensor: "Scale factors in the
    // camera-to-world transformation are not allowed!"
    let scaled = (0..3).any(|j| {
        let n2: f64 = (0..3).map(|i| t.m[i][j] * t.m[i][j]).sum();
        (n2 - 1.0).abs() > 1e-3
    });
    if scaled {
        return el.fail(
            tnode,
            "the camera's to_world must not scale (Mitsuba rejects it too)",
        );
    }
    Ok(t)
}

/// The field of view in degrees and its axis, from `fov` and `fov_axis` or
/// from `focal_length`.
fn field_of_view(el: &Element) -> Result<(f64, FovAxis), SceneError> {
    let fov_given = el.get_float("fov")?;
    let focal = el.get_string("focal_length")?;
    let axis_given = el.get_string("fov_axis")?;
    let (fov, fov_axis) = match (fov_given, focal) {
        (Some(_), Some(_)) => {
            return el.fail(el.node, "give either 'fov' or 'focal_length', not both");
        }
        (Some(fov), None) => (fov, fov_axis(el, axis_given.as_deref())?),
        (None, focal) => {
            if axis_given.is_some() {
                return el.fail_at_property(
                    "fov_axis",
                    "fov_axis needs 'fov' (with focal_length the axis is the diagonal)",
                );
            }
            (focal_length_fov(el, focal)?, FovAxis::Diagonal)
        }
    };
    if !(fov > 0.0 && fov < 180.0) {
        return el.fail(
            el.node,
            format!("the field of view must be between 0 and 180 degrees, not {fov}"),
        );
    }
    Ok((fov, fov_axis))
}

fn fov_axis(el: &Element, given: Option<&str>) -> Result<FovAxis, SceneError> {
    Ok(match given.map(|s| s.trim().to_lowercase()).as_deref() {
        None | Some("x") => FovAxis::X,
        Some("y") => FovAxis::Y,
        Some("smaller") => FovAxis::Smaller,
        Some("larger") => FovAxis::Larger,
        Some("diagonal") => FovAxis::Diagonal,
        Some(other) => {
            return el.fail_at_property(
                "fov_axis",
                format!("fov_axis '{other}' is not one of x, y, smaller, larger, diagonal"),
            );
        }
    })
}

/// The diagonal field of view of a `focal_length` such as "50mm".
fn focal_length_fov(el: &Element, focal: Option<String>) -> Result<f64, SceneError> {
    // Mitsuba (src/render/sensor.cpp parse_fov): a 35 mm film
    // equivalent focal length, default 50mm, over the diagonal.
    let f = focal.unwrap_or_else(|| "50mm".into());
    let mm = f.trim().strip_suffix("mm").unwrap_or(f.trim());
    let value: f64 = match mm.trim().parse::<f64>() {
        Ok(v) if v > 0.0 && v.is_finite() => v,
        _ => {
            return el.fail(
                el.node,
                format!("cannot read focal_length '{f}' (expected e.g. 50mm)"),
            );
        }
    };
    Ok(2.0
        * ((36.0f64 * 36.0 + 24.0 * 24.0).sqrt() / (2.0 * value))
            .atan()
            .to_degrees())
}

#[cfg(test)]
mod tests {
    use super::super::test_support::*;
    use crate::scene::Lens;

    #[test]
    fn sensor_film_sampler_and_filter() {
        let xml = r#"<scene version="3.0.0">
            <sensor type="perspective">
                <float name="fov" value="30"/>
                <string name="fov_axis" value="smaller"/>
                <float name="near_clip" value="0.5"/>
                <float name="far_clip" value="100"/>
                <transform name="to_world"><lookat origin="0, 0, 5" target="0, 0, 0" up="0, 1, 0"/></transform>
                <film type="hdrfilm">
                    <integer name="width" value="64"/><integer name="height" value="32"/>
                    <string name="pixel_format" value="rgb"/>
                    <rfilter type="gaussian"><float name="stddev" value="0.3"/></rfilter>
                </film>
                <sampler type="independent"><integer name="sample_count" value="16"/><integer name="seed" value="3"/></sampler>
            </sensor>
            <shape type="rectangle"><emitter type="area"/></shape>
        </scene>"#;
        let s = load(xml).unwrap();
        let c = &s.camera;
        assert_eq!(
            (c.fov, c.fov_axis, c.width, c.height, c.samples_per_pixel),
            (30.0, FovAxis::Smaller, 64, 32, 16)
        );
        assert_eq!(c.near_clip, 0.5);
        assert!(close(c.to_world.point(Vec3::ZERO), vec3(0.0, 0.0, 5.0)));
        assert!(close(
            c.to_world.vector(vec3(0.0, 0.0, 1.0)),
            vec3(0.0, 0.0, -1.0)
        ));
        assert_eq!(s.warnings.len(), 1);
        assert!(
            s.warnings[0].contains("box jitter") && s.warnings[0].contains("gaussian"),
            "{:?}",
            s.warnings
        );
        // the area emitter counts as the light; radiance defaults to 1
        assert_eq!(s.shapes[0].emission, Some(Vec3::ONE));
        assert!(s.lights.is_empty());
    }

    #[test]
    fn focal_length_and_fov_axes() {
        let scene =
            |sensor: &str| format!("<scene version=\"3.0.0\">{sensor}{LIGHT}{RECT}</scene>");
        // no fov: focal_length 50mm over the 36x24 mm diagonal
        let s = load(&scene(r#"<sensor type="perspective"/>"#)).unwrap();
        let want = 2.0 * (1872f64.sqrt() / 100.0).atan().to_degrees();
        assert!((s.camera.fov - want).abs() < 1e-9 && s.camera.fov_axis == FovAxis::Diagonal);
        assert!((s.camera.fov - 46.79).abs() < 0.01, "{}", s.camera.fov);
        let s = load(&scene(
            r#"<sensor type="perspective"><string name="focal_length" value="35mm"/></sensor>"#,
        ))
        .unwrap();
        assert!((s.camera.fov - 2.0 * (1872f64.sqrt() / 70.0).atan().to_degrees()).abs() < 1e-9);
        for (name, axis) in [
            ("x", FovAxis::X),
            ("y", FovAxis::Y),
            ("larger", FovAxis::Larger),
            ("diagonal", FovAxis::Diagonal),
        ] {
            let s = load(&scene(&format!(
                r#"<sensor type="perspective"><float name="fov" value="40"/><string name="fov_axis" value="{name}"/></sensor>"#
            )))
            .unwrap();
            assert_eq!(s.camera.fov_axis, axis);
        }
        let e = fails(&scene(
            r#"<sensor type="perspective"><float name="fov" value="40"/><string name="fov_axis" value="z"/></sensor>"#,
        ));
        assert!(e.message.contains("fov_axis 'z'"), "{e}");
        let e = fails(&scene(
            r#"<sensor type="perspective"><float name="fov" value="40"/><string name="focal_length" value="20mm"/></sensor>"#,
        ));
        assert!(e.message.contains("not both"), "{e}");
        let e = fails(&scene(
            r#"<sensor type="perspective"><float name="fov" value="180"/></sensor>"#,
        ));
        assert!(e.message.contains("between 0 and 180"), "{e}");
    }

    #[test]
    fn sensor_errors() {
        let scene =
            |sensor: &str| format!("<scene version=\"3.0.0\">\n{LIGHT}{RECT}\n{sensor}\n</scene>");
        let e = fails(&scene(
            r#"<sensor type="perspective"><transform name="to_world"><scale value="2"/></transform></sensor>"#,
        ));
        assert!(e.message.contains("must not scale"), "{e}");
        let e = fails(&scene(r#"<sensor type="thinlens"/>"#));
        assert!(e.message.contains("needs an 'aperture_radius'"), "{e}");
        let e = fails(&scene(r#"<sensor type="radiancemeter"/>"#));
        assert!(
            e.message
                .contains("unsupported sensor type 'radiancemeter'"),
            "{e}"
        );
        let lens = |props: &str| {
            load(&scene(&format!(
                r#"<sensor type="thinlens">{props}</sensor>"#
            )))
            .map(|s| s.camera.lens)
        };
        assert_eq!(
            lens(r#"<float name="aperture_radius" value="0.1"/><float name="focus_distance" value="3"/>"#).unwrap(),
            Some(Lens { aperture_radius: 0.1, focus_distance: 3.0 })
        );
        // Mitsuba's default focus distance is the far clip.
        assert_eq!(
            lens(r#"<float name="aperture_radius" value="0.1"/>"#)
                .unwrap()
                .unwrap()
                .focus_distance,
            1e4
        );
        for bad in [
            r#"<float name="aperture_radius" value="-1"/>"#,
            r#"<float name="aperture_radius" value="0.1"/><float name="focus_distance" value="0"/>"#,
        ] {
            assert!(lens(bad).is_err(), "{bad}");
        }
        let p = load(&scene(
            r#"<sensor type="perspective"><float name="focus_distance" value="3"/></sensor>"#,
        ))
        .unwrap();
        assert_eq!(p.camera.lens, None);
        let e = fails(&scene(
            r#"<sensor type="perspective"><sampler type="stratified"><integer name="sample_count" value="0"/></sampler></sensor>"#,
        ));
        assert!(e.message.contains("sample_count must be positive"), "{e}");
        let e = fails(&scene(
            r#"<sensor type="perspective"><float name="near_clip" value="0"/></sensor>"#,
        ));
        assert!(e.message.contains("near_clip"), "{e}");
        let e = fails(&scene(
            r#"<sensor type="perspective"><float name="fvo" value="30"/></sensor>"#,
        ));
        assert!(e.message.contains("has no property 'fvo'"), "{e}");
        let e = fails(&format!("<scene version=\"3.0.0\">{LIGHT}{RECT}</scene>"));
        assert!(e.message.contains("no <sensor>"), "{e}");
        // a box filter of another radius and unknown sampler properties are warnings
        let s = load(&scene(
            r#"<sensor type="perspective"><film type="hdrfilm"><rfilter type="box"><float name="radius" value="1"/></rfilter></film><sampler type="multijitter"><boolean name="jitter" value="true"/></sampler></sensor>"#,
        ))
        .unwrap();
        assert_eq!(s.warnings.len(), 2, "{:?}", s.warnings);
        assert!(s.warnings.iter().any(|w| w.contains("'jitter'")));
    }

    #[test]
    fn fov_out_of_range_from_a_parameter_is_an_error() {
        let xml = r#"<scene version="3.0.0"><default name="f" value="400"/>
            <sensor type="perspective"><float name="fov" value="$f"/></sensor>"#
            .to_string()
            + LIGHT
            + RECT
            + "</scene>";
        assert!(fails(&xml).message.contains("between 0 and 180"));
    }

    #[test]
    fn orthographic_sensor() {
        let scene =
            |sensor: &str| format!("<scene version=\"3.0.0\">{sensor}{LIGHT}{RECT}</scene>");
        let s = load(&scene(
            r#"<sensor type="orthographic"><float name="near_clip" value="0.5"/>
                <transform name="to_world"><scale x="2" y="3"/><translate z="1"/></transform>
                <film type="hdrfilm"><integer name="width" value="8"/><integer name="height" value="4"/></film>
            </sensor>"#,
        ))
        .unwrap();
        let c = &s.camera;
        assert!(c.orthographic && c.lens.is_none());
        assert_eq!((c.near_clip, c.width, c.height), (0.5, 8, 4));
        // the scale is kept (it is the view rectangle)
        assert!(close(
            c.to_world.vector(vec3(1.0, 1.0, 1.0)),
            vec3(2.0, 3.0, 1.0)
        ));
        for bad in [
            r#"<float name="fov" value="30"/>"#,
            r#"<float name="aperture_radius" value="0.1"/>"#,
        ] {
            let e = fails(&scene(&format!(
                r#"<sensor type="orthographic">{bad}</sensor>"#
            )));
            assert!(e.message.contains("has no property"), "{bad}: {e}");
        }
        let e = fails(&scene(
            r#"<sensor type="orthographic"><transform name="to_world"><scale x="0"/></transform></sensor>"#,
        ));
        assert!(e.message.contains("collapses an axis"), "{e}");
        let e = fails(&scene(
            r#"<sensor type="orthographic"><float name="near_clip" value="2"/><float name="far_clip" value="1"/></sensor>"#,
        ));
        assert!(e.message.contains("near_clip must be smaller"), "{e}");
    }
}
