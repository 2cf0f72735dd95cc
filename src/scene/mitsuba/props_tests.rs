//! Tests of [`super`]: transforms in file order, property forms and
//! mistakes, and the positions errors carry.

use super::super::test_support::*;

#[test]
fn transforms_compose_in_file_order() {
    // scale x2, then rotate 90° about z, then translate z+3
    let s = ok(r#"<shape type="rectangle"><transform name="to_world">
        <scale x="2"/><rotate z="1" angle="90"/><translate value="0, 0, 3"/>
    </transform></shape>"#);
    let m = mesh(&s.shapes[0]);
    // (1,1,0) -> (2,1,0) -> (-1,2,0) -> (-1,2,3); (-1,-1,0) -> (-2,-1,0) -> (1,-2,0) -> (1,-2,3)
    assert!(
        m.positions.iter().any(|&p| close(p, vec3(-1.0, 2.0, 3.0))),
        "{:?}",
        m.positions
    );
    assert!(
        m.positions.iter().any(|&p| close(p, vec3(1.0, -2.0, 3.0))),
        "{:?}",
        m.positions
    );
    assert!(m.positions.iter().all(|p| (p.z - 3.0).abs() < 1e-6));
    for &t in &m.triangles {
        assert!(winding_normal(m, t).normalize().dot(vec3(0.0, 0.0, 1.0)) > 0.999);
    }
    // translate first, then rotate: the rotation moves the translation too
    let s = ok(&format!(
        r#"{RECT}<emitter type="point"><transform name="to_world"><translate x="1"/><rotate value="0 0 1" angle="90"/></transform></emitter>"#
    ));
    let Light::Point { position, .. } = s.lights[1] else {
        panic!()
    };
    assert!(close(position, vec3(0.0, 1.0, 0.0)), "{position:?}");
    // a non-unit axis is used as written, as Mitsuba 3.9.1 does:
    // (0, 0, 1) -> (0.642788, -0.642788, 0.766044) (mi.traverse of an
    // OBJ vertex under <rotate x="1" y="1" angle="40"/>)
    let s = ok(&format!(
        r#"{RECT}<emitter type="point"><transform name="to_world"><translate z="1"/><rotate x="1" y="1" angle="40"/></transform></emitter>"#
    ));
    let Light::Point { position, .. } = s.lights[1] else {
        panic!()
    };
    assert!(
        close(position, vec3(0.642788, -0.642788, 0.766044)),
        "{position:?}"
    );
    // matrix: 16 numbers row-major, or 9 for the linear part
    let s = ok(&format!(
        r#"{RECT}<emitter type="point"><transform name="to_world"><matrix value="1 0 0 4  0 1 0 5  0 0 1 6  0 0 0 1"/></transform></emitter>
                  <emitter type="point"><transform name="to_world"><matrix value="0 -1 0 1 0 0 0 0 1"/><translate x="1"/></transform></emitter>"#
    ));
    let Light::Point { position: p1, .. } = s.lights[1] else {
        panic!()
    };
    let Light::Point { position: p2, .. } = s.lights[2] else {
        panic!()
    };
    assert!(close(p1, vec3(4.0, 5.0, 6.0)) && close(p2, vec3(1.0, 0.0, 0.0)));
    // lookat without up: a perpendicular up is chosen
    let s = ok(&format!(
        r#"{RECT}<emitter type="spot"><transform name="to_world"><lookat origin="1, 2, 3" target="1, 2, 10"/></transform></emitter>"#
    ));
    let Light::Spot { to_world, .. } = s.lights[1] else {
        panic!()
    };
    assert!(close(
        to_world.vector(vec3(0.0, 0.0, 1.0)),
        vec3(0.0, 0.0, 1.0)
    ));
    assert!(close(to_world.point(Vec3::ZERO), vec3(1.0, 2.0, 3.0)));
    for (body, needle) in [
        (
            r#"<shape type="cube"><transform name="to_world"><matrix value="1 2 3"/></transform></shape>"#,
            "16 or 9",
        ),
        (
            r#"<shape type="cube"><transform name="to_world"><rotate angle="30"/></transform></shape>"#,
            "axis is zero",
        ),
        (
            r#"<shape type="cube"><transform name="to_world"><rotate x="1"/></transform></shape>"#,
            "missing attribute 'angle'",
        ),
        (
            r#"<shape type="cube"><transform name="to_world"><translate value="1 2"/></transform></shape>"#,
            "1 or 3 numbers",
        ),
        (
            r#"<shape type="cube"><transform name="to_world"><translate value="1" x="2"/></transform></shape>"#,
            "can't mix",
        ),
        (
            r#"<shape type="cube"><transform name="to_world"><lookat origin="0,0,0" target="0,0,0"/></transform></shape>"#,
            "coincide",
        ),
        (
            r#"<shape type="cube"><transform name="to_world"><float name="x" value="1"/></transform></shape>"#,
            "may only contain",
        ),
        (
            r#"<shape type="cube"><translate x="1"/></shape>"#,
            "only occur inside a <transform>",
        ),
        (
            r#"<shape type="cube"><transform name="to_world"><translate x="abc"/></transform></shape>"#,
            "'abc' is not a finite number",
        ),
    ] {
        fails_with(body, needle);
    }
}

#[test]
fn property_forms_and_mistakes() {
    let s = ok(
        r#"<shape type="cube"><bsdf type="diffuse"><rgb name="reflectance" value="0.1, 0.2, 0.3"/></bsdf></shape>
                  <shape type="cube"><bsdf type="diffuse"><rgb name="reflectance" value="0.1 0.2 0.3"/></bsdf></shape>
                  <shape type="cube"><bsdf type="diffuse"><rgb name="reflectance" value="0.4"/></bsdf></shape>
                  <shape type="cube"><bsdf type="diffuse"><spectrum name="reflectance" value="0.6"/></bsdf></shape>
                  <shape type="cube"><bsdf type="diffuse"><float name="reflectance" value="0.7"/></bsdf></shape>
                  <shape type="sphere"><point name="center" y="2"/></shape>"#,
    );
    let refl: Vec<Vec3> = s.shapes[..5]
        .iter()
        .map(|sh| match &sh.bsdf.kind {
            BsdfKind::Diffuse { reflectance } => reflectance.as_const().unwrap(),
            _ => panic!(),
        })
        .collect();
    assert_eq!(refl[0], vec3(0.1, 0.2, 0.3));
    assert_eq!(refl[1], vec3(0.1, 0.2, 0.3));
    assert_eq!(refl[2], Vec3::splat(0.4));
    assert_eq!(refl[3], Vec3::splat(0.6));
    assert_eq!(refl[4], Vec3::splat(0.7));
    assert_eq!(
        s.shapes[5].geometry,
        Geometry::Sphere {
            center: vec3(0.0, 2.0, 0.0),
            radius: 1.0,
            axes: crate::scene::WORLD_AXES,
        }
    );

    let e = fails_with(
        r#"<shape type="sphere"><float name="radus" value="2"/></shape>"#,
        "has no property 'radus'",
    );
    assert!(
        e.message
            .starts_with("<float name=\"radus\">: <shape type=\"sphere\">"),
        "{e}"
    );
    fails_with(
        r#"<shape type="sphere"><string name="radius" value="2"/></shape>"#,
        "'radius' must be a float, not a string",
    );
    fails_with(
        r#"<shape type="sphere"><boolean name="flip_normals" value="yes"/></shape>"#,
        "not a boolean",
    );
    fails_with(
        r#"<shape type="sphere"><integer name="x" value="1.5"/></shape>"#,
        "not an integer",
    );
    fails_with(
        r#"<shape type="sphere"><float name="radius" value="1"/><float name="radius" value="2"/></shape>"#,
        "already set",
    );
    fails_with(
        r#"<shape type="cube"><bsdf type="diffuse"><spectrum name="reflectance" value="400:0.5, 500"/></bsdf></shape>"#,
        "'500' is not a wavelength:value pair",
    );
    fails_with(
        r#"<shape type="cube"><bsdf type="diffuse"><rgb name="reflectance" value="1 2"/></bsdf></shape>"#,
        "1 or 3 numbers",
    );
    fails_with(
        r#"<shape type="cube"><bsdf type="diffuse"><rgb name="reflectance" value="-1"/></bsdf></shape>"#,
        "negative",
    );
    fails_with(
        r#"<shape type="cube"><float name="radius" value="1" unit="m"/></shape>"#,
        "unexpected attribute 'unit'",
    );
    fails_with(
        r#"<shape type="cube"><float value="1"/></shape>"#,
        "missing attribute 'name'",
    );
    fails_with(
        r#"<shape><float name="radius" value="1"/></shape>"#,
        "missing attribute 'type'",
    );
}

#[test]
fn errors_carry_the_position_of_the_element() {
    let xml = "<scene version=\"3.0.0\">\n  <sensor type=\"perspective\"/>\n  <shape type=\"cube\">\n      <bsdf type=\"diffuse\">\n        <float name=\"roughness\" value=\"1\"/>\n      </bsdf>\n  </shape>\n</scene>\n";
    let e = fails(xml);
    assert_eq!((e.line, e.col), (5, 9), "{e}");
    assert_eq!(
        e.to_string(),
        "scene.xml:5:9: <float name=\"roughness\">: <bsdf type=\"diffuse\"> has no property 'roughness' (it takes: reflectance)"
    );
}
