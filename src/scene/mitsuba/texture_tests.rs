//! Tests of `<texture>` reading: nested and by `<ref>`, its properties,
//! files next to the scene, and the refusals.

use super::super::test_support::*;
use crate::scene::Texture;
use crate::scene::texture::{Filter, UvTransform, Wrap};

/// A 2x1 PNG next to the scene: texel 0 black, texel 1 white.
fn dir_with_png() -> tempfile::TempDir {
    let dir = tempfile::tempdir().unwrap();
    image::RgbImage::from_raw(2, 1, vec![0, 0, 0, 255, 255, 255])
        .unwrap()
        .save(dir.path().join("t.png"))
        .unwrap();
    dir
}

fn reflectance(s: &Scene, k: usize) -> &Texture {
    match &s.shapes[k].bsdf.kind {
        BsdfKind::Diffuse { reflectance } => reflectance,
        k => panic!("{k:?}"),
    }
}

#[test]
fn bitmaps_nested_and_by_ref() {
    let dir = dir_with_png();
    let xml = with(
        r#"<texture type="bitmap" id="pic"><string name="filename" value="t.png"/>
              <string name="filter_type" value="nearest"/><string name="wrap_mode" value="clamp"/>
              <boolean name="raw" value="true"/>
              <transform name="to_uv"><scale x="2" y="3"/><translate x="0.5" y="0.25"/></transform></texture>
           <shape type="cube"><bsdf type="diffuse"><ref name="reflectance" id="pic"/></bsdf></shape>
           <shape type="cube"><bsdf type="diffuse"><ref name="reflectance" id="pic"/></bsdf></shape>
           <shape type="cube"><bsdf type="diffuse"><texture type="bitmap" name="reflectance">
              <string name="filename" value="t.png"/></texture></bsdf></shape>
           <shape type="cube"><bsdf type="dielectric"><texture type="checkerboard" name="specular_transmittance">
              <rgb name="color0" value="0.9, 0.8, 0.7"/></texture></bsdf></shape>"#,
    );
    let s = load_in(dir.path(), &xml, &[]).unwrap_or_else(|e| panic!("{e}"));
    let (Texture::Bitmap(a), Texture::Bitmap(b), Texture::Bitmap(c)) =
        (reflectance(&s, 0), reflectance(&s, 1), reflectance(&s, 2))
    else {
        panic!("not bitmaps")
    };
    // read once, shared by both references
    assert!(std::sync::Arc::ptr_eq(a, b));
    assert_eq!(
        (a.width, a.height, a.filter, a.wrap),
        (2, 1, Filter::Nearest, Wrap::Clamp)
    );
    assert_eq!(
        a.to_uv,
        UvTransform {
            m: [[2.0, 0.0, 0.5], [0.0, 3.0, 0.25]]
        }
    );
    assert_eq!(a.texels[1], Vec3::ONE, "raw");
    assert_eq!(
        (c.filter, c.wrap, c.to_uv),
        (Filter::Bilinear, Wrap::Repeat, UvTransform::IDENTITY)
    );
    // sRGB decoded: 255 is 1, 0 is 0; halfway between texel centres, 0.5
    assert!((c.eval((0.5, 0.5)) - Vec3::splat(0.5)).abs().max_elem() < 1e-6);
    let BsdfKind::Dielectric {
        specular_transmittance,
        specular_reflectance,
        ..
    } = &s.shapes[3].bsdf.kind
    else {
        panic!()
    };
    assert_eq!(
        *specular_transmittance,
        Texture::Checkerboard {
            color0: vec3(0.9, 0.8, 0.7),
            color1: Vec3::splat(0.2),
            to_uv: UvTransform::IDENTITY
        }
    );
    assert!(specular_reflectance.is_const() && s.shapes[3].bsdf.kind.is_textured());
}

#[test]
fn texture_mistakes_are_refused_with_their_reason() {
    let dir = dir_with_png();
    let fails_in = |body: &str, needle: &str| {
        let e = load_in(dir.path(), &with(body), &[]).unwrap_err();
        assert!(e.message.contains(needle), "expected '{needle}' in: {e}");
        e
    };
    let e = fails_in(
        r#"<shape type="cube"><bsdf type="diffuse"><texture type="bitmap" name="reflectance"><string name="filename" value="nope.png"/></texture></bsdf></shape>"#,
        "bitmap file 'nope.png' not found",
    );
    assert!(
        e.message
            .contains(&dir.path().join("nope.png").display().to_string()),
        "{e}"
    );
    fails_in(
        r#"<shape type="cube"><bsdf type="diffuse"><texture type="volume" name="reflectance"/></bsdf></shape>"#,
        "unsupported texture type 'volume' (supported: bitmap, checkerboard, mesh_attribute)",
    );
    fails_in(
        r#"<texture type="checkerboard" id="c"/><shape type="cube"><bsdf type="diffuse"><ref id="c"/></bsdf></shape>"#,
        "needs a 'name'",
    );
    fails_in(
        r#"<shape type="cube"><emitter type="area"><texture type="checkerboard" name="radiance"/></emitter></shape>"#,
        "'radiance' must be a colour",
    );
    fails_in(
        r#"<texture type="checkerboard" id="c"><texture type="checkerboard" name="color0"/></texture>"#,
        "a texture inside a texture",
    );
    fails_in(
        r#"<texture type="bitmap" id="c"><string name="filename" value="t.png"/><string name="wrap_mode" value="wrap"/></texture>"#,
        "unknown wrap_mode 'wrap'",
    );
    fails_in(
        r#"<texture type="bitmap" id="c"><string name="filename" value="t.png"/><string name="filter_type" value="trilinear"/></texture>"#,
        "unknown filter_type 'trilinear'",
    );
    // translated, scaled and rotated is fine
    load_in(
        dir.path(),
        &with(r#"<shape type="sphere"><transform name="to_world"><scale value="2"/><rotate x="1" angle="30"/><translate x="1"/></transform><bsdf type="diffuse"><texture type="checkerboard" name="reflectance"/></bsdf></shape>"#),
        &[],
    )
    .unwrap();
}

#[test]
fn mesh_uvs_and_flip_tex_coords() {
    let dir = tempfile::tempdir().unwrap();
    write(
        dir.path(),
        "t.obj",
        b"v 0 0 0\nv 1 0 0\nv 0 1 0\nvt 0 0.25\nvt 1 0\nvt 0 1\nf 1/1 2/2 3/3\n",
    );
    let uvs = |flip: &str| {
        let xml = with(&format!(
            r#"<shape type="obj"><string name="filename" value="t.obj"/>{flip}</shape>"#
        ));
        let s = load_in(dir.path(), &xml, &[]).unwrap_or_else(|e| panic!("{e}"));
        mesh(&s.shapes[0]).uvs.clone().unwrap()
    };
    // Mitsuba flips an OBJ's v by default
    assert_eq!(uvs(""), vec![[0.0, 0.75], [1.0, 1.0], [0.0, 0.0]]);
    assert_eq!(
        uvs(r#"<boolean name="flip_tex_coords" value="false"/>"#),
        vec![[0.0, 0.25], [1.0, 0.0], [0.0, 1.0]]
    );
}
