//! Whole scenes through the loader: Mitsuba's defaults for a minimal
//! scene, and a typical Mitsuba 3 export using every element kind.

use super::test_support::*;

#[test]
fn minimal_scene_takes_mitsuba_defaults() {
    let xml = with(RECT);
    let s = load(&xml).unwrap();
    let c = &s.camera;
    assert_eq!(
        (c.fov, c.fov_axis, c.width, c.height, c.samples_per_pixel),
        (45.0, FovAxis::X, 768, 576, 4)
    );
    assert_eq!(c.near_clip, 1e-2);
    assert_eq!(c.to_world, Transform::IDENTITY);
    assert_eq!(
        s.limits,
        PathLimits {
            max_depth: None,
            rr_depth: 5
        }
    );
    assert_eq!(s.shapes.len(), 1);
    let sh = &s.shapes[0];
    assert_eq!(
        sh.bsdf,
        Bsdf {
            kind: BsdfKind::Diffuse {
                reflectance: Vec3::splat(0.5).into()
            },
            two_sided: false,
            perturb: None,
        }
    );
    assert_eq!((sh.emission, sh.flip_normals), (None, false));
    assert_eq!(
        sh.origin,
        format!("scene.xml:{}", line_of(&xml, "rectangle"))
    );
    assert_eq!(
        s.lights,
        vec![Light::Point {
            position: vec3(0.0, 0.0, 5.0),
            intensity: Vec3::ONE
        }]
    );
    assert!(s.warnings.is_empty(), "{:?}", s.warnings);
}

#[test]
fn a_typical_mitsuba_3_scene_loads() {
    let xml = r#"<?xml version="1.0" encoding="utf-8"?>
<!-- a Cornell-box-like scene in the style Mitsuba 3 exports -->
<scene version="3.0.0">
<default name="spp" value="64"/>
<default name="res" value="256"/>
<default name="max_depth" value="6"/>
<integrator type="path" id="integrator">
    <integer name="max_depth" value="$max_depth"/>
</integrator>
<sensor type="perspective" id="sensor">
    <string name="fov_axis" value="smaller"/>
    <float name="near_clip" value="0.001"/>
    <float name="far_clip" value="100.0"/>
    <float name="focus_distance" value="1000"/>
    <float name="fov" value="39.3077"/>
    <transform name="to_world">
        <lookat origin="0, 0, 4" target="0, 0, 0" up="0, 1, 0"/>
    </transform>
    <sampler type="independent"><integer name="sample_count" value="$spp"/></sampler>
    <film type="hdrfilm" id="film">
        <integer name="width" value="$res"/>
        <integer name="height" value="$res"/>
        <string name="file_format" value="openexr"/>
        <string name="pixel_format" value="rgb"/>
        <rfilter type="tent"/>
    </film>
</sensor>
<bsdf type="twosided" id="white">
    <bsdf type="diffuse"><rgb name="reflectance" value="0.885809, 0.698859, 0.666422"/></bsdf>
</bsdf>
<bsdf type="twosided" id="red">
    <bsdf type="diffuse"><rgb name="reflectance" value="0.570068 0.0430135 0.0443706"/></bsdf>
</bsdf>
<bsdf type="dielectric" id="glass"/>
<shape type="rectangle" id="light">
    <transform name="to_world">
        <scale x="0.25" y="0.25"/>
        <rotate x="1" angle="90"/>
        <translate y="0.99"/>
    </transform>
    <ref id="white"/>
    <emitter type="area"><rgb name="radiance" value="18.387, 13.9873, 6.75357"/></emitter>
</shape>
<shape type="rectangle" id="floor">
    <transform name="to_world"><rotate x="1" angle="-90"/><translate y="-1"/></transform>
    <ref id="white"/>
</shape>
<shape type="rectangle" id="left_wall">
    <transform name="to_world"><rotate y="1" angle="90"/><translate x="-1"/></transform>
    <ref id="red"/>
</shape>
<shape type="cube" id="box">
    <transform name="to_world"><scale value="0.3"/><rotate y="1" angle="20"/><translate value="0.3, -0.7, 0.2"/></transform>
    <ref id="white"/>
</shape>
<shape type="sphere" id="ball">
    <point name="center" x="-0.4" y="-0.6" z="-0.2"/>
    <float name="radius" value="0.4"/>
    <ref id="glass"/>
</shape>
</scene>
"#;
    let s = load_in(Path::new("."), xml, &[("spp", "8")]).unwrap_or_else(|e| panic!("{e}"));
    assert_eq!(
        (s.camera.width, s.camera.height, s.camera.samples_per_pixel),
        (256, 256, 8)
    );
    assert_eq!(s.camera.fov_axis, FovAxis::Smaller);
    assert_eq!(s.limits.max_depth, Some(6));
    assert_eq!(s.shapes.len(), 5);
    assert!(s.lights.is_empty());
    assert_eq!(s.warnings.len(), 1, "{:?}", s.warnings);
    // the light faces down (+z rotated 90° about x is -y)
    let light = &s.shapes[0];
    assert_eq!(light.emission, Some(vec3(18.387, 13.9873, 6.75357)));
    let m = mesh(light);
    assert!(
        m.triangles
            .iter()
            .all(|&t| winding_normal(m, t).normalize().dot(vec3(0.0, -1.0, 0.0)) > 0.999)
    );
    assert!(
        m.positions
            .iter()
            .all(|p| (p.y - 0.99).abs() < 1e-6 && p.x.abs() <= 0.25 + 1e-6)
    );
    // the floor faces up, the left wall faces +x
    let f = mesh(&s.shapes[1]);
    assert!(
        f.triangles
            .iter()
            .all(|&t| winding_normal(f, t).normalize().dot(vec3(0.0, 1.0, 0.0)) > 0.999)
    );
    let w = mesh(&s.shapes[2]);
    assert!(
        w.triangles
            .iter()
            .all(|&t| winding_normal(w, t).normalize().dot(vec3(1.0, 0.0, 0.0)) > 0.999)
    );
    assert!(s.shapes[2].bsdf.two_sided);
    assert_eq!(
        s.shapes[4].geometry,
        Geometry::Sphere {
            center: vec3(-0.4, -0.6, -0.2),
            radius: 0.4,
            axes: crate::scene::WORLD_AXES,
        }
    );
    assert!(matches!(s.shapes[4].bsdf.kind, BsdfKind::Dielectric { .. }));
}

/// `<ref>` cycles of one and two elements, an integrator inside itself,
/// and 30,000 nested BSDFs: each a one-line error, never a stack
/// overflow.
#[test]
fn ref_cycles_and_deep_nesting_are_errors() {
    let e = fails_with(
        r#"<bsdf type="twosided" id="a"><ref id="a"/></bsdf>"#,
        "a <ref> cycle",
    );
    assert!(e.to_string().contains("<bsdf type=\"twosided\">"), "{e}");
    fails_with(
        r#"<bsdf type="twosided" id="a"><ref id="b"/></bsdf>
           <bsdf type="twosided" id="b"><ref id="a"/></bsdf>"#,
        "a <ref> cycle",
    );
    fails_with(
        r#"<integrator type="aov" id="i"><ref id="i"/></integrator>"#,
        "a <ref> cycle",
    );
    let deep = format!(
        r#"<shape type="sphere">{}<bsdf type="diffuse"/>{}</shape>"#,
        r#"<bsdf type="twosided">"#.repeat(30_000),
        "</bsdf>".repeat(30_000)
    );
    fails_with(&deep, "nested more than 32 deep");
}

/// Positions come from a line index: 20,000 shapes load in linear time
/// (the error on the last one still names its line).
#[test]
fn many_shapes_load_and_report_their_lines() {
    let n = 20_000;
    let mut body = String::new();
    for _ in 0..n {
        body.push_str("<shape type=\"sphere\"/>\n");
    }
    body.push_str("<shape type=\"nosuch\"/>\n");
    let xml = with(&body);
    let t = std::time::Instant::now();
    let e = fails(&xml);
    assert_eq!(e.line, line_of(&xml, "nosuch"));
    eprintln!("{n} shapes: {:.3} s", t.elapsed().as_secs_f64());
}

/// Values the renderer's single precision cannot hold are refused at load
/// time, naming the element and its line, not rendered black.
#[test]
fn values_beyond_single_precision_are_refused_at_load() {
    fails_with(
        r#"<emitter type="point"><rgb name="intensity" value="1e39"/></emitter>"#,
        "'1e39' is beyond single precision",
    );
    fails_with(
        r#"<shape type="sphere"><float name="radius" value="1e30"/></shape>"#,
        "the sphere lies 1.000e30 from the origin",
    );
    fails_with(
        r#"<shape type="rectangle"><transform name="to_world"><scale value="1e20"/></transform></shape>"#,
        "lies 1.000e20 from the origin",
    );
    let d = tempfile::tempdir().unwrap();
    write(
        d.path(),
        "far.obj",
        b"v 0 0 0\nv 1e30 0 0\nv 0 1 0\nf 1 2 3\n",
    );
    let e = load_in(
        d.path(),
        &with(r#"<shape type="obj"><string name="filename" value="far.obj"/></shape>"#),
        &[],
    )
    .unwrap_err();
    assert!(e.to_string().contains("vertex 1 lies 1.000e30"), "{e}");
    fails_with(
        r#"<shape type="obj"><string name="filename" value="/dev/zero"/></shape>"#,
        "is not a regular file",
    );
}
