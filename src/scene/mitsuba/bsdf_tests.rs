//! Tests of `bsdf.rs`: each BSDF type's properties, defaults and errors.
use super::super::test_support::*;
use super::{IOR_TABLE, lookup_ior};
use crate::scene::MicrofacetDistribution;

/// The BSDF of a cube whose `<shape>` holds `bsdf`.
fn bsdf_of(bsdf: &str) -> Bsdf {
    let s = ok(&format!("<shape type=\"cube\">{bsdf}</shape>"));
    s.shapes[0].bsdf.clone()
}

/// The kind of [`bsdf_of`].
fn kind_of(bsdf: &str) -> BsdfKind {
    bsdf_of(bsdf).kind
}

/// Mitsuba's IOR of air, the default `ext_ior`.
const AIR: f64 = 1.000277;

#[test]
fn bsdfs() {
    let b = bsdf_of(
        r#"<bsdf type="conductor"><rgb name="eta" value="0.2, 0.9, 1.1"/><rgb name="k" value="3.9, 2.4, 2.2"/><rgb name="specular_reflectance" value="0.9"/></bsdf>"#,
    );
    assert_eq!(
        b.kind,
        BsdfKind::Conductor {
            specular_reflectance: Vec3::splat(0.9).into(),
            eta_k: Some((vec3(0.2, 0.9, 1.1), vec3(3.9, 2.4, 2.2)))
        }
    );
    // only eta given: k takes Mitsuba's default 1
    let b = bsdf_of(
        r#"<bsdf type="conductor"><string name="material" value="none"/><float name="eta" value="2"/></bsdf>"#,
    );
    assert_eq!(
        b.kind,
        BsdfKind::Conductor {
            specular_reflectance: Vec3::ONE.into(),
            eta_k: Some((Vec3::splat(2.0), Vec3::ONE))
        }
    );
    let b = bsdf_of(r#"<bsdf type="dielectric"/>"#);
    let BsdfKind::Dielectric {
        eta,
        specular_reflectance,
        specular_transmittance,
    } = b.kind
    else {
        panic!()
    };
    assert!(
        (eta - (1.5046 / 1.000277) as f32).abs() < 1e-7
            && specular_reflectance == crate::scene::Texture::Const(Vec3::ONE)
            && specular_transmittance == crate::scene::Texture::Const(Vec3::ONE)
    );
    let b = bsdf_of(
        r#"<bsdf type="dielectric"><string name="int_ior" value="Water"/><string name="ext_ior" value="vacuum"/></bsdf>"#,
    );
    assert_eq!(
        b.kind,
        BsdfKind::Dielectric {
            eta: 1.333,
            specular_reflectance: Vec3::ONE.into(),
            specular_transmittance: Vec3::ONE.into()
        }
    );
    let b = bsdf_of(
        r#"<bsdf type="thindielectric"><float name="int_ior" value="1.5"/><float name="ext_ior" value="1.25"/><rgb name="specular_transmittance" value="0.5"/></bsdf>"#,
    );
    assert_eq!(
        b.kind,
        BsdfKind::ThinDielectric {
            eta: 1.2,
            specular_reflectance: Vec3::ONE.into(),
            specular_transmittance: Vec3::splat(0.5).into()
        }
    );
    assert_eq!(lookup_ior("diamond"), Some(2.419));
    assert_eq!(lookup_ior("BK7"), Some(1.5046));
    assert_eq!(IOR_TABLE.len(), 23);
    let b = bsdf_of(r#"<bsdf type="twosided"><bsdf type="diffuse"/></bsdf>"#);
    assert!(b.two_sided && matches!(b.kind, BsdfKind::Diffuse { .. }));
    let b = bsdf_of(r#"<bsdf type="twosided"><bsdf type="conductor"/></bsdf>"#);
    assert!(b.two_sided && matches!(b.kind, BsdfKind::Conductor { eta_k: None, .. }));
}

/// Types this renderer does not draw are named, as Mitsuba names them.
#[test]
fn unsupported_bsdfs_are_named() {
    let xml = with(
        r#"<shape type="cube">
<bsdf type="principled"/></shape>"#,
    );
    let e = fails(&xml);
    let line = line_of(&xml, "principled");
    assert!(
        e.to_string().starts_with(&format!(
            "scene.xml:{line}:1: <bsdf type=\"principled\">: unsupported BSDF type 'principled' (supported: diffuse, conductor, roughconductor, dielectric, thindielectric, roughdielectric, plastic, roughplastic, twosided, blendbsdf, mask, null, normalmap, bumpmap)"
        )),
        "{e}"
    );
    assert!(
        e.message
            .ends_with("; the principled BSDF is not supported yet")
    );
    for (ty, what) in [
        ("measured_polarized", "a measured polarized BSDF"),
        ("polarizer", "a polarizer"),
        ("hair", "a hair BSDF"),
    ] {
        let e = fails(&with(&format!(
            r#"<shape type="cube"><bsdf type="{ty}"/></shape>"#
        )));
        assert!(
            e.message
                .starts_with(&format!("<bsdf type=\"{ty}\">: unsupported BSDF type"))
                && e.message
                    .ends_with(&format!("; {what} is not supported yet")),
            "{e}"
        );
    }
    for ty in ["principledthin", "principled"] {
        let e = fails_with(
            &format!("<shape type=\"cube\"><bsdf type=\"{ty}\"/></shape>"),
            "not supported yet",
        );
        assert!(e.message.contains(&format!("'{ty}'")));
    }
    fails_with(
        r#"<shape type="cube"><bsdf type="lambert"/></shape>"#,
        "unknown BSDF type 'lambert'",
    );
}

#[test]
fn malformed_bsdfs_are_errors() {
    fails_with(
        r#"<shape type="cube"><bsdf type="twosided"><bsdf type="dielectric"/></bsdf></shape>"#,
        "cannot wrap a dielectric",
    );
    fails_with(
        r#"<shape type="cube"><bsdf type="twosided"/></shape>"#,
        "needs one nested BSDF",
    );
    fails_with(
        r#"<shape type="cube"><bsdf type="twosided"><bsdf type="diffuse"/><bsdf type="conductor"/></bsdf></shape>"#,
        "different front and back",
    );
    fails_with(
        r#"<shape type="cube"><bsdf type="conductor"><string name="material" value="Unobtainium"/></bsdf></shape>"#,
        "unknown conductor material 'Unobtainium' (named ones here: none, a-C, Ag, Al, AlAs, AlAs_palik, AlSb,",
    );
    fails_with(
        r#"<shape type="cube"><bsdf type="conductor"><string name="material" value="au"/></bsdf></shape>"#,
        ", VN, VN_palik, W); give eta and k as <rgb>",
    );
    let b = bsdf_of(r#"<bsdf type="conductor"><string name="material" value="Au"/></bsdf>"#);
    assert_eq!(
        b.kind,
        BsdfKind::Conductor {
            specular_reflectance: Vec3::ONE.into(),
            eta_k: Some((
                vec3(0.143_035_98, 0.375_307_08, 1.442_045_3),
                vec3(3.982_997, 2.385_556_5, 1.603_359_2)
            ))
        }
    );
    fails_with(
        r#"<shape type="cube"><bsdf type="conductor"><string name="material" value="Au"/><rgb name="eta" value="1"/></bsdf></shape>"#,
        "not both",
    );
    fails_with(
        r#"<shape type="cube"><bsdf type="dielectric"><string name="int_ior" value="unobtainium"/></bsdf></shape>"#,
        "unknown IOR 'unobtainium'",
    );
    fails_with(
        r#"<shape type="cube"><bsdf type="dielectric"><float name="int_ior" value="-1"/></bsdf></shape>"#,
        "must be positive",
    );
    fails_with(
        r#"<shape type="cube"><bsdf type="diffuse"><texture name="reflectance" type="bitmap"/></bsdf></shape>"#,
        "<texture type=\"bitmap\" name=\"reflectance\">: missing property 'filename'",
    );
    // an unused top-level texture is still checked
    fails_with(
        r#"<texture type="checkerboard" id="t"><float name="colour0" value="1"/></texture>"#,
        "has no property 'colour0'",
    );
    // an unused top-level BSDF is still checked
    fails_with(
        r#"<bsdf type="blendbsdf" id="unused"/>"#,
        "needs a 'weight'",
    );
}

#[test]
fn rough_conductor() {
    // Mitsuba's defaults: beckmann, alpha 0.1, material none.
    assert_eq!(
        kind_of(r#"<bsdf type="roughconductor"/>"#),
        BsdfKind::RoughConductor {
            distribution: MicrofacetDistribution::Beckmann,
            alpha_u: 0.1,
            alpha_v: 0.1,
            alpha_texture: None,
            specular_reflectance: Vec3::ONE.into(),
            eta_k: None
        }
    );
    assert_eq!(
        kind_of(
            r#"<bsdf type="roughconductor"><string name="distribution" value="ggx"/><float name="alpha_u" value="0.2"/><float name="alpha_v" value="0.4"/><boolean name="sample_visible" value="false"/><string name="material" value="Al"/><rgb name="specular_reflectance" value="0.5"/></bsdf>"#
        ),
        BsdfKind::RoughConductor {
            distribution: MicrofacetDistribution::Ggx,
            alpha_u: 0.2,
            alpha_v: 0.4,
            alpha_texture: None,
            specular_reflectance: Vec3::splat(0.5).into(),
            eta_k: Some((
                vec3(1.657_500_9, 0.880_404_7, 0.521_244_47),
                vec3(9.223_811, 6.269_502, 4.837_004)
            ))
        }
    );
    let BsdfKind::RoughConductor {
        alpha_u,
        alpha_v,
        eta_k,
        ..
    } = kind_of(
        r#"<bsdf type="roughconductor"><float name="alpha" value="0.3"/><rgb name="eta" value="0.2, 0.9, 1.1"/><rgb name="k" value="3.9, 2.4, 2.2"/></bsdf>"#,
    )
    else {
        panic!()
    };
    assert_eq!((alpha_u, alpha_v), (0.3, 0.3));
    assert_eq!(eta_k, Some((vec3(0.2, 0.9, 1.1), vec3(3.9, 2.4, 2.2))));
    // Textured roughness (Mitsuba's get_unbounded_texture, read as
    // eval_1): a checkerboard's float colours trade places, as Mitsuba's
    // checkerboard eval_1 has them; a number beside a texture is a
    // constant texture. Roughplastic takes numbers only, as Mitsuba.
    let checker = |name: &str| {
        format!(
            r#"<texture name="{name}" type="checkerboard"><float name="color0" value="0.05"/><float name="color1" value="0.3"/></texture>"#
        )
    };
    let BsdfKind::RoughConductor { alpha_texture, .. } = kind_of(&format!(
        r#"<bsdf type="roughconductor">{}<float name="alpha_v" value="0.2"/></bsdf>"#,
        checker("alpha_u")
    )) else {
        panic!()
    };
    let [u, v] = &*alpha_texture.expect("textured");
    let crate::scene::Texture::Checkerboard { color0, color1, .. } = u else {
        panic!("{u:?}")
    };
    assert_eq!((color0.x, color1.x), (0.3, 0.05));
    assert_eq!(v.as_const(), Some(Vec3::splat(0.2)));
    let BsdfKind::RoughDielectric { alpha_texture, .. } = kind_of(&format!(
        r#"<bsdf type="roughdielectric">{}</bsdf>"#,
        checker("alpha")
    )) else {
        panic!()
    };
    let [u, v] = &*alpha_texture.expect("textured");
    assert_eq!(u, v);
    fails_with(
        &format!(
            r#"<shape type="cube"><bsdf type="roughplastic">{}</bsdf></shape>"#,
            checker("alpha")
        ),
        "'alpha' must be a float, not a texture",
    );
    let b = ok(
        r#"<shape type="cube"><bsdf type="twosided"><bsdf type="roughconductor"/></bsdf></shape>"#,
    );
    assert!(b.shapes[0].bsdf.two_sided);
    for (body, needle) in [
        (
            r#"<string name="distribution" value="phong"/>"#,
            "unknown microfacet distribution 'phong' (beckmann or ggx)",
        ),
        (
            r#"<float name="alpha" value="0.2"/><float name="alpha_u" value="0.2"/>"#,
            "either 'alpha' or 'alpha_u'/'alpha_v'",
        ),
        (
            r#"<float name="alpha_u" value="0.2"/>"#,
            "give both 'alpha_u' and 'alpha_v'",
        ),
        (
            r#"<float name="alpha" value="0"/>"#,
            "'alpha' must be positive",
        ),
        (
            r#"<float name="alpha_u" value="0.2"/><float name="alpha_v" value="-1"/>"#,
            "'alpha_v' must be positive",
        ),
        (
            r#"<string name="material" value="Au"/><rgb name="k" value="1"/>"#,
            "not both",
        ),
        (
            r#"<float name="roughness" value="0.2"/>"#,
            "has no property 'roughness' (it takes: distribution, alpha, alpha_u, alpha_v, sample_visible",
        ),
        (
            r#"<string name="sample_visible" value="yes"/>"#,
            "a boolean",
        ),
    ] {
        let e = fails_with(
            &format!("<shape type=\"cube\"><bsdf type=\"roughconductor\">{body}</bsdf></shape>"),
            needle,
        );
        assert!(e.to_string().starts_with("scene.xml:"), "{e}");
    }
}

#[test]
fn rough_dielectric() {
    // Mitsuba's defaults: beckmann, alpha 0.1, bk7 / air.
    assert_eq!(
        kind_of(r#"<bsdf type="roughdielectric"/>"#),
        BsdfKind::RoughDielectric {
            distribution: MicrofacetDistribution::Beckmann,
            alpha_u: 0.1,
            alpha_v: 0.1,
            alpha_texture: None,
            eta: (1.5046 / AIR) as f32,
            specular_reflectance: Vec3::ONE.into(),
            specular_transmittance: Vec3::ONE.into()
        }
    );
    assert_eq!(
        kind_of(
            r#"<bsdf type="roughdielectric"><string name="distribution" value="ggx"/><float name="alpha_u" value="0.2"/><float name="alpha_v" value="0.3"/><string name="int_ior" value="water"/><float name="ext_ior" value="1"/><rgb name="specular_transmittance" value="0.5"/><boolean name="sample_visible" value="false"/></bsdf>"#
        ),
        BsdfKind::RoughDielectric {
            distribution: MicrofacetDistribution::Ggx,
            alpha_u: 0.2,
            alpha_v: 0.3,
            alpha_texture: None,
            eta: 1.333,
            specular_reflectance: Vec3::ONE.into(),
            specular_transmittance: Vec3::splat(0.5).into()
        }
    );
    fails_with(
        r#"<shape type="cube"><bsdf type="twosided"><bsdf type="roughdielectric"/></bsdf></shape>"#,
        "cannot wrap a dielectric",
    );
}

#[test]
fn plastics() {
    // Mitsuba's defaults: 0.5 / 1, polypropylene / air, linear.
    assert_eq!(
        kind_of(r#"<bsdf type="plastic"/>"#),
        BsdfKind::Plastic {
            diffuse_reflectance: Vec3::splat(0.5).into(),
            specular_reflectance: Vec3::ONE.into(),
            eta: (1.49 / AIR) as f32,
            nonlinear: false
        }
    );
    assert_eq!(
        kind_of(
            r#"<bsdf type="plastic"><rgb name="diffuse_reflectance" value="0.6, 0.2, 0.1"/><float name="int_ior" value="1.9"/><float name="ext_ior" value="1"/><boolean name="nonlinear" value="true"/></bsdf>"#
        ),
        BsdfKind::Plastic {
            diffuse_reflectance: vec3(0.6, 0.2, 0.1).into(),
            specular_reflectance: Vec3::ONE.into(),
            eta: 1.9,
            nonlinear: true
        }
    );
    assert_eq!(
        kind_of(r#"<bsdf type="roughplastic"/>"#),
        BsdfKind::RoughPlastic {
            distribution: MicrofacetDistribution::Beckmann,
            alpha: 0.1,
            diffuse_reflectance: Vec3::splat(0.5).into(),
            specular_reflectance: Vec3::ONE.into(),
            eta: (1.49 / AIR) as f32,
            nonlinear: false
        }
    );
    assert_eq!(
        kind_of(
            r#"<bsdf type="roughplastic"><string name="distribution" value="ggx"/><float name="alpha" value="0.3"/><rgb name="specular_reflectance" value="0.8"/><string name="int_ior" value="pet"/></bsdf>"#
        ),
        BsdfKind::RoughPlastic {
            distribution: MicrofacetDistribution::Ggx,
            alpha: 0.3,
            diffuse_reflectance: Vec3::splat(0.5).into(),
            specular_reflectance: Vec3::splat(0.8).into(),
            eta: (1.575 / AIR) as f32,
            nonlinear: false
        }
    );
    let b = ok(
        r#"<shape type="cube"><bsdf type="twosided"><bsdf type="roughplastic"/></bsdf></shape>"#,
    );
    assert!(b.shapes[0].bsdf.two_sided);
    for (ty, body, needle) in [
        (
            "roughdielectric",
            r#"<float name="int_ior" value="1.2"/><float name="ext_ior" value="1.2"/>"#,
            "must differ",
        ),
        (
            "roughdielectric",
            r#"<string name="distribution" value="phong"/>"#,
            "unknown microfacet distribution 'phong'",
        ),
        (
            "roughdielectric",
            r#"<rgb name="diffuse_reflectance" value="0.5"/>"#,
            "has no property 'diffuse_reflectance'",
        ),
        (
            "roughplastic",
            r#"<float name="alpha_u" value="0.1"/><float name="alpha_v" value="0.2"/>"#,
            "anisotropic",
        ),
        (
            "roughplastic",
            r#"<float name="int_ior" value="1"/><float name="ext_ior" value="1"/>"#,
            "must differ",
        ),
        (
            "plastic",
            r#"<float name="alpha" value="0.1"/>"#,
            "has no property 'alpha'",
        ),
        (
            "plastic",
            r#"<string name="nonlinear" value="yes"/>"#,
            "a boolean",
        ),
    ] {
        fails_with(
            &format!("<shape type=\"cube\"><bsdf type=\"{ty}\">{body}</bsdf></shape>"),
            needle,
        );
    }
}
