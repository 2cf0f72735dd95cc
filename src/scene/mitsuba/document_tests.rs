//! The document pass through the loader: parameters, ids and refs, unknown
//! elements, malformed XML, reading a file, the old-version name upgrade.

use super::camel_to_snake;
use super::test_support::*;

#[test]
fn parameters_defaults_and_defines() {
    let xml = r#"<scene version="3.0.0">
        <default name="spp" value="8"/>
        <default name="r" value="0.25"/>
        <default name="res" value="100"/>
        <sensor type="perspective"><float name="fov" value="1$spp"/>
            <film type="hdrfilm"><integer name="width" value="$res"/><integer name="height" value="$resy"/></film>
            <sampler type="independent"><integer name="sample_count" value="$spp"/></sampler></sensor>
        <emitter type="point"><rgb name="intensity" value="$r, $r, 1"/></emitter>
        <shape type="rectangle"/>
    </scene>"#;
    // $resy has no default: an error naming it, unless defined
    let e = load_in(Path::new("."), xml, &[]).unwrap_err();
    assert!(
        e.message.contains("undefined parameter '$resy'")
            && e.message.starts_with("<integer name=\"height\">"),
        "{e}"
    );
    assert_eq!(e.line, line_of(xml, "$resy"));
    let s = load_in(Path::new("."), xml, &[("resy", "50"), ("spp", "2")]).unwrap();
    assert_eq!(
        (s.camera.width, s.camera.height, s.camera.samples_per_pixel),
        (100, 50, 2)
    );
    // "$spp" embedded in a longer value: "1" + "2"
    assert_eq!(s.camera.fov, 12.0);
    assert_eq!(
        s.lights[0],
        Light::Point {
            position: Vec3::ZERO,
            intensity: vec3(0.25, 0.25, 1.0)
        }
    );
    let s = load_in(Path::new("."), xml, &[("resy", "5"), ("r", "0.5")]).unwrap();
    assert_eq!(s.camera.fov, 18.0);
    assert_eq!(
        s.lights[0],
        Light::Point {
            position: Vec3::ZERO,
            intensity: vec3(0.5, 0.5, 1.0)
        }
    );
    // a define the scene never declares nor uses
    let e = load_in(Path::new("."), xml, &[("resy", "5"), ("spq", "3")]).unwrap_err();
    assert!(e.message.contains("unused parameter 'spq'"), "{e}");
    // a '$' with no name
    let e = fails(&with(
        r#"<shape type="rectangle"><string name="x" value="a$ b"/></shape>"#,
    ));
    assert!(e.message.contains("'$' not followed"), "{e}");
}

#[test]
fn ids_refs_and_aliases() {
    let xml = with(
        r#"<bsdf type="conductor" id="mirror"/>
           <bsdf type="twosided" id="paper"><ref id="white"/></bsdf>
           <bsdf type="diffuse" id="white"><rgb name="reflectance" value="0.8"/></bsdf>
           <alias id="mirror" as="chrome"/>
           <shape type="cube"><ref id="chrome"/></shape>
           <shape type="cube"><ref name="bsdf" id="paper"/></shape>"#,
    );
    let s = load(&xml).unwrap();
    assert_eq!(
        s.shapes[0].bsdf.kind,
        BsdfKind::Conductor {
            specular_reflectance: Vec3::ONE.into(),
            eta_k: None
        }
    );
    assert_eq!(
        s.shapes[1].bsdf,
        Bsdf {
            kind: BsdfKind::Diffuse {
                reflectance: Vec3::splat(0.8).into()
            },
            two_sided: true,
            perturb: None,
        }
    );
    let e = fails_with(
        r#"<shape type="cube"><ref id="nope"/></shape>"#,
        "unknown id 'nope'",
    );
    assert!(e.message.starts_with("<ref>"), "{e}");
    fails_with(
        r#"<bsdf type="diffuse" id="a"/><bsdf type="diffuse" id="a"/>"#,
        "duplicate id 'a'",
    );
    let e = fails_with(
        r#"<emitter type="point" id="l"/><shape type="cube"><ref id="l"/></shape>"#,
        "a shape's emitter must be an area emitter; <ref id=\"l\"> points to <emitter type=\"point\"> (scene.xml:4)",
    );
    assert!(e.message.starts_with("<ref>"), "{e}");
    fails_with(
        r#"<film type="hdrfilm" id="t"/><shape type="cube"><ref id="t"/></shape>"#,
        "a <shape> may only contain a <bsdf>, an area <emitter> and interior/exterior <medium>s (or <ref>s to them); <ref id=\"t\"> points to <film type=\"hdrfilm\">",
    );
    fails_with(
        r#"<shape type="cube"><bsdf type="diffuse"/><bsdf type="diffuse"/></shape>"#,
        "already has a BSDF",
    );
}

#[test]
fn volumes_and_unknown_elements() {
    // media themselves: medium_tests.rs
    fails_with(
        r#"<volume type="gridvolume" id="density"/>"#,
        "volumes (gridvolume, constvolume) are not supported",
    );
    fails_with(
        r#"<shape type="bsplinecurve"/>"#,
        "unsupported shape type 'bsplinecurve' (supported: rectangle, cube, disk, sphere, cylinder, obj, ply, serialized)",
    );
    fails_with(
        r#"<shapegroup id="g"/>"#,
        "<shapegroup>: unexpected element",
    );
    fails_with(
        r#"<include filename="other.xml"/>"#,
        "included file 'other.xml' not found (searched .)",
    );
    // Mitsuba 3.9.1 loads a scene with a top-level <sampler> that has no id
    // and ignores it (the sensor keeps its 4 samples): a warning here
    let s = ok(&format!(r#"<film type="hdrfilm"/>{RECT}"#));
    assert!(
        s.warnings[0].contains("<film> outside the <sensor> without an id is ignored"),
        "{:?}",
        s.warnings
    );
    fails_with(
        r#"<float name="x" value="1"/>"#,
        "cannot appear directly inside <scene>",
    );
    fails_with(r#"<shape type="cube">text</shape>"#, "unexpected text");
    let e = fails(&format!("<scene version=\"3.0.0\">{SENSOR}{LIGHT}</scene>"));
    assert!(e.message.contains("no <shape>"), "{e}");
    let e = fails(&format!("<scene>{SENSOR}{LIGHT}{RECT}</scene>"));
    assert!(
        e.message.contains("missing attribute 'version'") && (e.line, e.col) == (1, 1),
        "{e}"
    );
    let e = fails(&format!(
        "<scene version=\"3\">{SENSOR}{LIGHT}{RECT}</scene>"
    ));
    assert!(e.message.contains("major.minor.patch"), "{e}");
    let e = fails("<shape type=\"cube\"/>");
    assert!(e.message.contains("root element must be <scene>"), "{e}");
}

#[test]
fn malformed_xml_reports_the_parser_position() {
    let xml = "<scene version=\"3.0.0\">\n  <shape type=\"cube\">\n  </shap>\n</scene>\n";
    let e = fails(xml);
    assert_eq!(e.line, 3, "{e}");
    assert!(
        e.message.starts_with("malformed XML:")
            && !e.message.ends_with(&format!("{}:{}", e.line, e.col)),
        "{e}"
    );
    let e = fails("<scene version=\"3.0.0\"><shape type=\"cube\" type=\"x\"/></scene>");
    assert_eq!(e.line, 1);
}

#[test]
fn load_scene_reads_a_file_and_resolves_meshes_next_to_it() {
    let dir = tempfile::tempdir().unwrap();
    write(
        dir.path(),
        "tri.obj",
        b"v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n",
    );
    let path = dir.path().join("scene.xml");
    write(
        dir.path(),
        "scene.xml",
        with(r#"<shape type="obj"><string name="filename" value="tri.obj"/></shape>"#).as_bytes(),
    );
    let s = load_scene(&path, &[]).unwrap();
    assert_eq!(mesh(&s.shapes[0]).triangles.len(), 1);
    let e = load_scene(&dir.path().join("nope.xml"), &[]).unwrap_err();
    assert_eq!(e.line, 0);
    assert!(
        e.to_string().starts_with(&format!(
            "{}: cannot read",
            dir.path().join("nope.xml").display()
        )),
        "{e}"
    );
}

#[test]
fn old_scenes_get_mitsuba_name_upgrade() {
    let xml = r#"<scene version="0.6.0">
        <integrator type="path"><integer name="maxDepth" value="4"/></integrator>
        <sensor type="perspective"><float name="fov" value="35"/><string name="fovAxis" value="y"/>
            <transform name="toWorld"><lookAt origin="0,0,1" target="0,0,0" up="0,1,0"/></transform>
            <sampler type="ldsampler"><integer name="sampleCount" value="9"/></sampler></sensor>
        <shape type="cube"><bsdf type="diffuse"><rgb name="diffuseReflectance" value="0.3"/></bsdf></shape>
        <shape type="rectangle"><emitter type="area"><rgb name="radiance" value="5"/></emitter></shape>
        <shape type="cube"><bsdf type="dielectric"><string name="intIOR" value="water"/></bsdf></shape>
    </scene>"#;
    let s = load(xml).unwrap_or_else(|e| panic!("{e}"));
    assert_eq!(s.limits.max_depth, Some(4));
    assert_eq!(
        (s.camera.fov_axis, s.camera.samples_per_pixel),
        (FovAxis::Y, 9)
    );
    assert!(close(
        s.camera.to_world.point(Vec3::ZERO),
        vec3(0.0, 0.0, 1.0)
    ));
    assert_eq!(
        s.shapes[0].bsdf.kind,
        BsdfKind::Diffuse {
            reflectance: Vec3::splat(0.3).into()
        }
    );
    assert!(matches!(s.shapes[2].bsdf.kind, BsdfKind::Dielectric { .. }));
    assert_eq!(camel_to_snake("intIOR"), "int_ior");
    assert_eq!(camel_to_snake("toWorld"), "to_world");
    assert_eq!(camel_to_snake("max_depth"), "max_depth");
}

#[test]
fn top_level_declarations_used_by_ref() {
    // Mitsuba 3.9.1: a top-level sampler (sample_count 7) and film (width 33)
    // with ids, referenced from the sensor, are the sensor's; an area emitter
    // with an id referenced from a shape makes it an area light, one emitter
    let xml = r#"<scene version="3.0.0">
        <sampler type="independent" id="smp"><integer name="sample_count" value="7"/></sampler>
        <rfilter type="box" id="rf"/>
        <film type="hdrfilm" id="flm"><integer name="width" value="33"/><ref id="rf"/></film>
        <sensor type="perspective"><ref id="smp"/><ref id="flm"/></sensor>
        <emitter type="area" id="lamp"><rgb name="radiance" value="3"/></emitter>
        <bsdf type="diffuse" id="white"/>
        <shape type="rectangle"><ref id="lamp"/><ref id="white"/></shape>
    </scene>"#;
    let s = load(xml).unwrap_or_else(|e| panic!("{e}"));
    assert_eq!((s.camera.samples_per_pixel, s.camera.width), (7, 33));
    assert!(s.lights.is_empty() && s.shapes[0].emission.is_some());
    assert!(s.warnings.is_empty(), "{:?}", s.warnings);
    // a <ref> of the wrong kind says what it points to
    let wrong = xml.replace(r#"<ref id="smp"/><ref id="flm"/>"#, r#"<ref id="white"/>"#);
    let e = fails(&wrong);
    assert!(
        e.message.starts_with("<ref>: a <sensor> may only contain a <film>, a <sampler> and a <medium>; <ref id=\"white\"> points to <bsdf type=\"diffuse\"> (scene.xml:7)"),
        "{e}"
    );
    let wrong = xml.replace(r#"<ref id="rf"/>"#, r#"<ref id="smp"/>"#);
    let e = fails(&wrong);
    assert!(
        e.message
            .contains("one <rfilter>; <ref id=\"smp\"> points to <sampler type=\"independent\">"),
        "{e}"
    );
    let wrong = xml.replace(
        "<sensor ",
        r#"<integrator type="aov"><ref id="lamp"/></integrator><sensor "#,
    );
    let e = fails(&wrong);
    assert!(
        e.message
            .contains("other integrators; <ref id=\"lamp\"> points to <emitter type=\"area\">"),
        "{e}"
    );
}

#[test]
fn old_scenes_get_mitsuba_uv_upgrade_and_a_note() {
    // Mitsuba 3.9.1, this 0.6.0 checkerboard: to_uv [[4,0,0],[0,1,0.5]]
    // (scale · translate); the same file as 2.1.0 is not upgraded there
    // ("unreferenced property ... sampleCount")
    let xml = r#"<scene version="0.6.0">
        <sensor type="perspective"><sampler type="independent"><integer name="sampleCount" value="9"/></sampler></sensor>
        <emitter type="point"><point name="position" value="0,0,5"/></emitter>
        <shape type="rectangle"><bsdf type="diffuse"><texture type="checkerboard" name="reflectance">
            <float name="uscale" value="4"/><float name="voffset" value="0.5"/></texture></bsdf></shape>
    </scene>"#;
    let s = load(xml).unwrap_or_else(|e| panic!("{e}"));
    let BsdfKind::Diffuse { reflectance } = &s.shapes[0].bsdf.kind else {
        panic!()
    };
    let crate::scene::Texture::Checkerboard { to_uv, .. } = reflectance else {
        panic!("{reflectance:?}")
    };
    assert_eq!(to_uv.m, [[4.0, 0.0, 0.0], [0.0, 1.0, 0.5]]);
    assert_eq!(s.warnings.len(), 1, "{:?}", s.warnings);
    assert!(
        s.warnings[0].contains("older than version 2.0.0"),
        "{:?}",
        s.warnings
    );
    let e = fails(&xml.replace("0.6.0", "2.1.0"));
    assert!(e.message.contains("has no property 'uscale'"), "{e}");
}
