//! `<medium>` and `<phase>` through the loader: Mitsuba 3's homogeneous
//! medium and its defaults, the sigma_a/sigma_s form, where media may
//! appear (shapes, the sensor, shapegroups) and each refusal.

use super::test_support::*;
use crate::scene::{Medium, Phase};

const FOG: &str = r#"<medium type="homogeneous" id="fog"><float name="sigma_t" value="2"/><rgb name="albedo" value="0.8"/></medium>"#;

/// A scene whose sensor contains `medium`, with a light and `body`.
fn with_sensor_medium(medium: &str, body: &str) -> String {
    format!(
        "<scene version=\"3.0.0\">\n<sensor type=\"perspective\">{medium}</sensor>\n{LIGHT}\n{RECT}\n{body}\n</scene>\n"
    )
}

/// A sphere whose interior is a homogeneous medium with `body` inside.
fn sphere_of(body: &str) -> String {
    format!(
        r#"<shape type="sphere"><medium type="homogeneous" name="interior">{body}</medium></shape>"#
    )
}

/// The one medium of a scene with a sphere whose interior is `medium`.
fn interior(medium: &str) -> Medium {
    let s = ok(&sphere_of(medium));
    assert_eq!(s.media.len(), 1);
    s.media[0].clone()
}

#[test]
fn a_declared_medium_used_by_two_shapes_is_one_entry() {
    let xml = with(&format!(
        r#"{FOG}<medium type="homogeneous" id="unused"/>
        <shape type="sphere"><ref id="fog" name="interior"/></shape>
        <shape type="cube"><ref name="exterior" id="fog"/><bsdf type="diffuse"/></shape>
        {RECT}"#
    ));
    let s = load(&xml).unwrap_or_else(|e| panic!("{e}"));
    assert_eq!(
        s.media,
        vec![Medium {
            sigma_t: Vec3::splat(2.0),
            albedo: Vec3::splat(0.8),
            phase: Phase::Isotropic,
            origin: format!("scene.xml:{}", line_of(&xml, "id=\"fog\"")),
        }]
    );
    let sides: Vec<_> = s
        .shapes
        .iter()
        .map(|sh| (sh.interior, sh.exterior))
        .collect();
    assert_eq!(sides, [(Some(0), None), (None, Some(0)), (None, None)]);
    assert_eq!(s.camera_medium, None);
    assert!(s.warnings.is_empty(), "{:?}", s.warnings);
}

#[test]
fn inline_interior_and_exterior_media() {
    let s = ok(r#"<shape type="sphere">
        <medium type="homogeneous" name="exterior"><float name="sigma_t" value="0.5"/></medium>
        <medium type="homogeneous" name="interior"><float name="albedo" value="0.25"/></medium>
    </shape>"#);
    assert_eq!(
        (s.shapes[0].interior, s.shapes[0].exterior),
        (Some(1), Some(0))
    );
    assert_eq!(s.media[0].sigma_t, Vec3::splat(0.5));
    assert_eq!(s.media[1].albedo, Vec3::splat(0.25));
}

#[test]
fn mitsubas_defaults() {
    let m = interior("");
    assert_eq!(
        (m.sigma_t, m.albedo, m.phase),
        (Vec3::splat(1.0), Vec3::splat(0.75), Phase::Isotropic)
    );
    // hg's g defaults to 0.8 (src/phase/hg.cpp)
    let m = interior(r#"<phase type="hg"/>"#);
    assert_eq!(m.phase, Phase::HenyeyGreenstein { g: 0.8 });
    // sample_emitters and has_spectral_extinction are accepted and ignored
    let m = interior(
        r#"<boolean name="sample_emitters" value="false"/><boolean name="has_spectral_extinction" value="false"/>"#,
    );
    assert_eq!(m.sigma_t, Vec3::splat(1.0));
}

#[test]
fn the_sensors_medium() {
    // no name, as Mitsuba's Endpoint takes any
    let s = load(&with_sensor_medium(
        r#"<medium type="homogeneous"><float name="sigma_t" value="0.1"/></medium>"#,
        "",
    ))
    .unwrap_or_else(|e| panic!("{e}"));
    assert_eq!(s.camera_medium, Some(0));
    assert_eq!(s.media[0].sigma_t, Vec3::splat(0.1));
    // a <ref> named "medium", shared with a shape: one entry
    let s = load(&with_sensor_medium(
        r#"<ref id="fog" name="medium"/>"#,
        &format!(r#"{FOG}<shape type="sphere"><ref id="fog" name="exterior"/></shape>"#),
    ))
    .unwrap_or_else(|e| panic!("{e}"));
    assert_eq!(s.camera_medium, Some(0));
    assert_eq!(s.media.len(), 1);
    assert_eq!(s.shapes[1].exterior, Some(0));
    // a second sensor is ignored, and so is its medium
    let s = load(&with_sensor_medium(
        "",
        &format!(r#"{FOG}<sensor type="perspective"><ref id="fog"/></sensor>"#),
    ))
    .unwrap_or_else(|e| panic!("{e}"));
    assert_eq!((s.camera_medium, s.media.len()), (None, 0));
}

#[test]
fn sigma_a_and_sigma_s() {
    let m =
        interior(r#"<rgb name="sigma_a" value="1, 1, 0"/><rgb name="sigma_s" value="1, 3, 0"/>"#);
    assert_eq!(m.sigma_t, vec3(2.0, 4.0, 0.0));
    // albedo sigma_s / sigma_t, 0 where sigma_t is 0
    assert_eq!(m.albedo, vec3(0.5, 0.75, 0.0));
    // either may be left out (0)
    let m = interior(r#"<float name="sigma_s" value="3"/>"#);
    assert_eq!((m.sigma_t, m.albedo), (Vec3::splat(3.0), Vec3::splat(1.0)));
    let m = interior(r#"<float name="sigma_a" value="3"/>"#);
    assert_eq!((m.sigma_t, m.albedo), (Vec3::splat(3.0), Vec3::ZERO));
}

#[test]
fn scale_multiplies_sigma_t() {
    let m = interior(
        r#"<rgb name="sigma_t" value="0.5, 0.25, 1"/><float name="scale" value="4"/><rgb name="albedo" value="0.1, 0.2, 0.3"/>"#,
    );
    assert_eq!(m.sigma_t, vec3(2.0, 1.0, 4.0));
    assert_eq!(m.albedo, vec3(0.1, 0.2, 0.3));
    let m = interior(
        r#"<float name="sigma_a" value="1"/><float name="sigma_s" value="3"/><float name="scale" value="10"/>"#,
    );
    assert_eq!(
        (m.sigma_t, m.albedo),
        (Vec3::splat(40.0), Vec3::splat(0.75))
    );
    // a float or a uniform spectrum sigma_t is not bounded (Mitsuba's "uniform")
    let m = interior(r#"<spectrum name="sigma_t" value="7"/>"#);
    assert_eq!(m.sigma_t, Vec3::splat(7.0));
}

#[test]
fn henyey_greenstein_and_phase_references() {
    let m = interior(r#"<phase type="hg"><float name="g" value="-0.3"/></phase>"#);
    assert_eq!(m.phase, Phase::HenyeyGreenstein { g: -0.3 });
    let m = interior(r#"<phase type="isotropic" name="phase_function"/>"#);
    assert_eq!(m.phase, Phase::Isotropic);
    let s = ok(
        r#"<phase type="hg" id="forward"><float name="g" value="0.9"/></phase>
        <shape type="sphere"><medium type="homogeneous" name="interior"><ref id="forward"/></medium></shape>"#,
    );
    assert_eq!(s.media[0].phase, Phase::HenyeyGreenstein { g: 0.9 });
}

/// A shapegroup's shape keeps its media in every instance, one entry
/// for all of them.
#[test]
fn media_in_instanced_shapes() {
    let s = ok(&format!(
        r#"{FOG}<shape type="shapegroup" id="g"><shape type="sphere"><ref id="fog" name="interior"/>
            <medium type="homogeneous" name="exterior"/></shape></shape>
        <shape type="instance"><ref id="g"/></shape>
        <shape type="instance"><ref id="g"/><transform name="to_world"><translate x="3"/></transform></shape>"#
    ));
    assert_eq!(s.media.len(), 2);
    for sh in &s.shapes {
        assert_eq!((sh.interior, sh.exterior), (Some(0), Some(1)));
    }
}

#[test]
fn unused_declarations_are_warned_about() {
    let s = ok(&format!(
        r#"<medium type="homogeneous"/><phase type="isotropic"/>{RECT}"#
    ));
    assert!(s.media.is_empty());
    assert_eq!(s.warnings.len(), 2, "{:?}", s.warnings);
    assert!(
        s.warnings
            .iter()
            .all(|w| w.contains("without an id, it is used by nothing")),
        "{:?}",
        s.warnings
    );
}

#[test]
fn values_mitsuba_would_not_take_or_that_are_not_physical() {
    for (body, needle) in [
        (
            r#"<float name="sigma_t" value="-1"/>"#,
            "'sigma_t' must not be negative",
        ),
        (
            r#"<rgb name="sigma_t" value="0.5, -0.1, 1"/>"#,
            "'sigma_t' must not be negative",
        ),
        (
            r#"<float name="sigma_a" value="-1"/>"#,
            "'sigma_a' must not be negative",
        ),
        (
            r#"<float name="sigma_s" value="-1"/>"#,
            "'sigma_s' must not be negative",
        ),
        (
            r#"<float name="scale" value="-2"/>"#,
            "scale must not be negative, not -2",
        ),
        (
            r#"<float name="sigma_t" value="1e38"/><float name="scale" value="1e10"/>"#,
            "sigma_t times scale is beyond single precision",
        ),
        (
            r#"<float name="sigma_t" value="inf"/>"#,
            "'inf' is not a finite number",
        ),
        (
            r#"<float name="albedo" value="1.5"/>"#,
            "albedo must lie in [0, 1] (it is sigma_s / sigma_t), not (1.5, 1.5, 1.5)",
        ),
        (
            r#"<rgb name="albedo" value="0.5, -0.25, 0.5"/>"#,
            "albedo must lie in [0, 1]",
        ),
        (
            r#"<rgb name="sigma_t" value="5, 2, 1"/>"#,
            "an <rgb> sigma_t must lie in [0, 1]",
        ),
        (
            r#"<texture type="checkerboard" name="albedo"/>"#,
            "a textured albedo is not supported",
        ),
        (
            r#"<string name="sigma_t" value="1"/>"#,
            "'sigma_t' must be a colour",
        ),
        (
            r#"<string name="sample_emitters" value="yes"/>"#,
            "'sample_emitters' must be a boolean",
        ),
        (
            r#"<float name="sigma_a" value="1"/><float name="albedo" value="0.5"/>"#,
            "give either sigma_t and albedo (Mitsuba 3's) or sigma_a and sigma_s, not both",
        ),
        (
            r#"<float name="sigma_s" value="1"/><float name="sigma_t" value="0.5"/>"#,
            "not both",
        ),
        (
            r#"<float name="density" value="1"/>"#,
            "<medium type=\"homogeneous\" name=\"interior\"> has no property 'density' (it takes: sigma_t, albedo (or sigma_a, sigma_s), scale",
        ),
    ] {
        fails_with(&sphere_of(body), needle);
    }
}

#[test]
fn phase_functions_mitsuba_would_not_take() {
    for (body, needle) in [
        (
            r#"<phase type="hg"><float name="g" value="1"/></phase>"#,
            "g must lie strictly between -1 and 1, not 1",
        ),
        (
            r#"<phase type="hg"><float name="g" value="-1.5"/></phase>"#,
            "g must lie strictly between -1 and 1, not -1.5",
        ),
        // rounds to 1 in single precision, as Mitsuba checks it
        (
            r#"<phase type="hg"><float name="g" value="0.99999999"/></phase>"#,
            "strictly between -1 and 1",
        ),
        (
            r#"<phase type="rayleigh"/>"#,
            "unsupported phase type 'rayleigh' (supported: isotropic, hg)",
        ),
        (
            r#"<phase type="sggx"/>"#,
            "unsupported phase type 'sggx' (supported: isotropic, hg)",
        ),
        (
            r#"<phase type="blendphase"><phase type="hg"/><phase type="isotropic"/></phase>"#,
            "unsupported phase type 'blendphase'",
        ),
        (
            r#"<phase type="tabphase"/>"#,
            "unsupported phase type 'tabphase'",
        ),
        (
            r#"<phase type="isotropic"><float name="g" value="0.5"/></phase>"#,
            "<phase type=\"isotropic\"> has no property 'g' (it takes: no properties)",
        ),
        (
            r#"<phase type="hg"><float name="g" value="0.5"/><float name="h" value="0.5"/></phase>"#,
            "has no property 'h' (it takes: g)",
        ),
        (
            r#"<phase type="hg"/><phase type="isotropic"/>"#,
            "the medium already has a phase function",
        ),
        (
            r#"<bsdf type="diffuse"/>"#,
            "a <medium> may only contain a <phase> (or a <ref> to one)",
        ),
    ] {
        fails_with(&sphere_of(body), needle);
    }
}

#[test]
fn media_types_and_volumes_that_are_refused() {
    for (body, needle) in [
        (
            r#"<medium type="heterogeneous" id="smoke"/>"#,
            "<medium type=\"heterogeneous\">: unsupported medium type 'heterogeneous' (supported: homogeneous)",
        ),
        (
            r#"<shape type="sphere"><medium type="fancy" name="interior"/></shape>"#,
            "unsupported medium type 'fancy' (supported: homogeneous)",
        ),
        (
            r#"<medium type="homogeneous" id="m"><volume type="gridvolume" name="albedo"/></medium>"#,
            "<volume type=\"gridvolume\" name=\"albedo\">: volumes (gridvolume, constvolume) are not supported",
        ),
        (
            r#"<volume type="gridvolume" id="density"/>"#,
            "volumes (gridvolume, constvolume) are not supported",
        ),
        (r#"<medium id="m"/>"#, "missing attribute 'type'"),
        (
            r#"<phase type="hg" id="p"><float name="g" value="2"/></phase>"#,
            "strictly between -1 and 1",
        ),
    ] {
        fails_with(body, needle);
    }
}

#[test]
fn where_a_medium_may_not_be() {
    for (body, needle) in [
        (
            r#"<shape type="sphere"><medium type="homogeneous" name="inside"/></shape>"#,
            "a shape's medium needs name=\"interior\" or name=\"exterior\" (the side of the surface it fills), not 'inside' (Mitsuba would ignore it silently)",
        ),
        (
            r#"<shape type="sphere"><medium type="homogeneous"/></shape>"#,
            "name=\"exterior\" (the side of the surface it fills), not none",
        ),
        (
            &format!(r#"{FOG}<shape type="sphere"><ref id="fog"/></shape>"#),
            "not none (Mitsuba would ignore it silently); <ref id=\"fog\"> points to <medium type=\"homogeneous\">",
        ),
        (
            &format!(
                r#"{FOG}<shape type="sphere"><ref id="fog" name="interior"/><medium type="homogeneous" name="interior"/></shape>"#
            ),
            "the shape already has an interior medium",
        ),
        (
            r#"<emitter type="point"><medium type="homogeneous"/></emitter>"#,
            "an emitter cannot take a medium here: point, spot, directional and environment lights are in the sensor's medium, and an area light emits into its shape's exterior medium",
        ),
        (
            &format!(r#"{FOG}<emitter type="spot"><ref id="fog"/></emitter>"#),
            "<ref id=\"fog\"> points to <medium type=\"homogeneous\">",
        ),
        (
            r#"<shape type="sphere"><emitter type="area"><medium type="homogeneous" name="medium"/></emitter></shape>"#,
            "an area light emits into its shape's exterior medium",
        ),
        (
            r#"<emitter type="point"><bsdf type="diffuse"/></emitter>"#,
            "an emitter has no nested objects here",
        ),
        (
            r#"<shape type="sphere"><bsdf type="diffuse"><medium type="homogeneous"/></bsdf></shape>"#,
            "a 'diffuse' BSDF has no nested objects",
        ),
        (
            r#"<shape type="sphere"><phase type="hg"/></shape>"#,
            "a <shape> may only contain a <bsdf>, an area <emitter> and interior/exterior <medium>s",
        ),
    ] {
        fails_with(body, needle);
    }
    let twice = with_sensor_medium(
        r#"<medium type="homogeneous"/><medium type="homogeneous"/>"#,
        "",
    );
    assert!(
        fails(&twice)
            .to_string()
            .contains("the sensor already has one")
    );
}

/// Errors point at the element at fault.
#[test]
fn errors_carry_the_position_of_the_element() {
    let xml = with(
        "<shape type=\"sphere\">\n  <medium type=\"homogeneous\" name=\"interior\">\n    <phase type=\"hg\">\n      <float name=\"g\" value=\"1\"/>\n    </phase>\n  </medium>\n</shape>",
    );
    let e = fails(&xml);
    assert_eq!((e.line, e.col), (line_of(&xml, "name=\"g\""), 7), "{e}");
    let xml = with(&format!(
        "{FOG}\n<shape type=\"sphere\">\n  <ref id=\"fog\" name=\"inside\"/>\n</shape>"
    ));
    let e = fails(&xml);
    assert_eq!((e.line, e.col), (line_of(&xml, "inside"), 3), "{e}");
    assert!(e.message.starts_with("<ref name=\"inside\">: "), "{e}");
}

/// A file older than 2.0.0 gets its camelCase names upgraded, as Mitsuba's
/// parser does: `sigmaA`, `sigmaS`.
#[test]
fn old_files_upgrade_property_names() {
    let xml = format!(
        r#"<scene version="0.6.0">{SENSOR}{LIGHT}<shape type="sphere"><medium type="homogeneous" name="interior"><float name="sigmaA" value="1"/><float name="sigmaS" value="1"/></medium></shape></scene>"#
    );
    let s = load(&xml).unwrap_or_else(|e| panic!("{e}"));
    assert_eq!(
        (s.media[0].sigma_t, s.media[0].albedo),
        (Vec3::splat(2.0), Vec3::splat(0.5))
    );
}
