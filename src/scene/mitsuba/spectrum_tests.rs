//! Tests of `<spectrum>` reading and its RGB conversion against Mitsuba
//! 3.9.1's own numbers. Every constant below is printed by
//! `tests/data/gen_spectrum_reference.py` (run with the venv's Python,
//! command in its header): `mi.traverse` of the same XML loaded with
//! `mi.load_string` in scalar_rgb, and the blackbody plugin evaluated in
//! scalar_spectral.

use super::super::test_support::*;
use super::{Role, Spectrum, blackbody, blackbody_rgb, list_to_srgb, parse_value};
use crate::scene::Rgb;

/// Relative agreement within 1e-5 (absolute below 1e-6).
fn agrees(got: [f64; 3], want: [f64; 3]) -> bool {
    got.iter()
        .zip(want)
        .all(|(g, w)| (g - w).abs() <= 1e-5 * w.abs().max(0.1))
}

fn rgb64(c: Rgb) -> [f64; 3] {
    [c.x as f64, c.y as f64, c.z as f64]
}

fn reflectance(s: &Scene, k: usize) -> [f64; 3] {
    match &s.shapes[k].bsdf.kind {
        BsdfKind::Diffuse { reflectance } => rgb64(reflectance.as_const().unwrap()),
        k => panic!("{k:?}"),
    }
}

fn diffuse(spectrum: &str) -> String {
    format!(
        r#"<shape type="cube"><bsdf type="diffuse"><spectrum name="reflectance" {spectrum}/></bsdf></shape>"#
    )
}

#[test]
fn reflectance_pairs_as_mitsuba() {
    for (value, mitsuba) in [
        (
            "400:0.78, 500:0.78, 600:0.78, 700:0.78",
            [0.7763667702674866, 0.7798100113868713, 0.776029109954834],
        ),
        // out of gamut: clamped to [0, 1] (Mitsuba: [0.945917, -0.0271449, -0.0157125])
        ("400:0, 590:0, 600:1, 700:1", [0.9459171891212463, 0.0, 0.0]),
        // irregular spacing, beyond 360..830 nm, commas and spaces mixed
        (
            "380:0.1 455.5:0.8, 470:0.3,800:0.05",
            [0.18919457495212555, 0.21973556280136108, 0.5832200050354004],
        ),
        ("0.6", [0.6000000238418579; 3]),
    ] {
        let s = ok(&diffuse(&format!("value=\"{value}\"")));
        let got = reflectance(&s, 0);
        assert!(
            agrees(got, mitsuba),
            "{value}: {got:?} vs Mitsuba {mitsuba:?}"
        );
    }
}

#[test]
fn emitter_spectra_as_mitsuba() {
    let s = ok(
        r#"<shape type="disk"><emitter type="area"><spectrum name="radiance" value="400:0, 500:8, 600:15.6, 700:18.4"/></emitter></shape>
           <emitter type="point"><spectrum name="intensity" value="7"/></emitter>"#,
    );
    let radiance = rgb64(s.shapes[0].emission.unwrap());
    let want = [20.71083641052246, 10.854634284973145, 2.7711520195007324];
    assert!(agrees(radiance, want), "{radiance:?}");
    // A uniform spectrum on an emitter is 7 * xyz_to_srgb(1, 1, 1).
    let Light::Point { intensity, .. } = s.lights[1] else {
        panic!()
    };
    let want = [8.433557510375977, 6.638037204742432, 6.362412452697754];
    assert!(agrees(rgb64(intensity), want), "{intensity:?}");
    // the same spectrum as a reflectance-like and as an unbounded value
    let flat = Spectrum::Uniform(7.0);
    assert_eq!(flat.to_rgb(Role::Reflectance), [7.0; 3]);
    assert_eq!(flat.to_rgb(Role::Unbounded), [7.0; 3]);
}

#[test]
fn conductor_spectra_and_named_materials_as_mitsuba() {
    let eta_k = |bsdf: &str| -> (Rgb, Rgb) {
        let s = ok(&format!("<shape type=\"cube\">{bsdf}</shape>"));
        match &s.shapes[0].bsdf.kind {
            BsdfKind::Conductor { eta_k, .. } | BsdfKind::RoughConductor { eta_k, .. } => {
                eta_k.unwrap()
            }
            k => panic!("{k:?}"),
        }
    };
    let (eta, k) = eta_k(
        r#"<bsdf type="conductor"><spectrum name="eta" value="400:0.2, 500:0.9, 700:1.1"/><spectrum name="k" value="400:3, 550:2.5, 700:4"/></bsdf>"#,
    );
    assert!(agrees(
        rgb64(eta),
        [1.0204578638076782, 0.9658664464950562, 0.5275461077690125]
    ));
    assert!(agrees(
        rgb64(k),
        [3.2766475677490234, 2.5715157985687256, 2.820629835128784]
    ));
    for (m, want_eta, want_k) in [
        (
            "a-C",
            [2.9440457820892334, 2.2271363735198975, 1.968161702156067],
            [0.8874648809432983, 0.7992985248565674, 0.8152899742126465],
        ),
        (
            "Cu2O",
            [3.5517725944519043, 2.9498696327209473, 2.751875400543213],
            [0.11420702189207077, 0.19389685988426208, 0.6061338782310486],
        ),
        (
            "TiN",
            [1.6484496593475342, 1.1505160331726074, 1.3798234462738037],
            [3.368328094482422, 1.943498134613037, 1.1020677089691162],
        ),
        (
            "Hg_palik",
            [2.3989386558532715, 1.4400279521942139, 0.9095703959465027],
            [6.327587127685547, 4.371924877166748, 3.4217636585235596],
        ),
        (
            "W",
            [4.370816707611084, 3.300246477127075, 2.9984073638916016],
            [3.500640630722046, 2.6048738956451416, 2.27323317527771],
        ),
    ] {
        let (eta, k) = eta_k(&format!(
            r#"<bsdf type="roughconductor"><string name="material" value="{m}"/></bsdf>"#
        ));
        assert!(
            agrees(rgb64(eta), want_eta) && agrees(rgb64(k), want_k),
            "{m}"
        );
    }
    // Mitsuba 3.9.1 ships 71 materials (data/ior/*.{eta,k}.spd)
    assert_eq!(super::super::conductor_table::CONDUCTOR_TABLE.len(), 71);
}

#[test]
fn spd_files_as_mitsuba() {
    // the fixture's file, also read by Mitsuba in gen_spectrum_reference.py
    let fixture = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/fixtures/cornell-spectral");
    let s = load_in(&fixture, &with(&diffuse(r#"filename="sphere.spd""#)), &[]).unwrap();
    let want = [0.14284268021583557, 0.22782360017299652, 0.6072911024093628];
    assert!(agrees(reflectance(&s, 0), want), "{:?}", reflectance(&s, 0));

    let dir = tempfile::tempdir().unwrap();
    let load_spd = |text: &str| {
        write(dir.path(), "x.spd", text.as_bytes());
        load_in(dir.path(), &with(&diffuse(r#"filename="x.spd""#)), &[])
    };
    // comments, blank lines, tabs, CRLF and '+' signs are read as Mitsuba does
    let s = load_spd("# a comment\n\n400\t0.78 # trailing\r\n500 +0.78\n600 0.78\n  700 0.78\n")
        .unwrap();
    assert!(agrees(
        reflectance(&s, 0),
        [0.7763667702674866, 0.7798100113868713, 0.776029109954834]
    ));
    for (text, needle) in [
        ("400 0.5\n500 x\n", "line 2: \"500 x\" is not two numbers"),
        ("400 0.5\n500\n", "line 2: \"500\" must hold two numbers"),
        (
            "400 0.5 0.7\n",
            "line 1: \"400 0.5 0.7\" must hold two numbers",
        ),
        (
            "500 0.5\n400 0.5\n",
            "wavelengths must increase: 400 nm follows 500 nm",
        ),
        ("500 0.5\n500 0.6\n", "wavelengths must increase"),
        (
            "# nothing\n",
            "at least two wavelength:value pairs, not 0 in the file",
        ),
        ("400 0.5\n", "at least two"),
        ("400 nan\n500 1\n", "is not two numbers"),
    ] {
        let e = load_spd(text).expect_err(text);
        let msg = e.to_string();
        assert!(
            msg.starts_with("scene.xml:")
                && msg.contains("spectrum file 'x.spd': ")
                && msg.contains(needle),
            "{text:?}: {msg}"
        );
    }
    write(dir.path(), "bin.spd", &[0xff, 0xfe, 0x00]);
    let e = load_in(dir.path(), &with(&diffuse(r#"filename="bin.spd""#)), &[]).unwrap_err();
    assert!(e.to_string().contains("UTF-8"), "{e}");
    let e = load_in(
        dir.path(),
        &with(&diffuse(r#"filename="missing.spd""#)),
        &[],
    )
    .unwrap_err();
    assert!(
        e.to_string()
            .contains("spectrum file 'missing.spd' not found"),
        "{e}"
    );
    // a file beyond the size cap is refused before it is read
    let big = std::fs::File::create(dir.path().join("big.spd")).unwrap();
    big.set_len(super::MAX_SPD_BYTES + 1).unwrap();
    let e = load_in(dir.path(), &with(&diffuse(r#"filename="big.spd""#)), &[]).unwrap_err();
    assert!(
        e.to_string()
            .contains("more than the 4194304 a spectrum file"),
        "{e}"
    );
}

#[test]
fn malformed_values_are_errors() {
    for (spectrum, needle) in [
        (
            r#"value="400:0.5""#,
            "at least two wavelength:value pairs, not 1",
        ),
        (
            r#"value="400:0.5, 500""#,
            "'500' is not a wavelength:value pair",
        ),
        (
            r#"value="400:0.5, 500:x""#,
            "'500:x' is not a wavelength:value pair",
        ),
        (
            r#"value="400:0.5:1, 500:1""#,
            "'400:0.5:1' is not a wavelength:value pair",
        ),
        (
            r#"value="500:0.5, 400:0.6""#,
            "wavelengths must increase: 400 nm follows 500 nm (pair 2)",
        ),
        (r#"value="abc""#, "'abc' is not a finite number"),
        (
            r#"value="0.5" filename="x.spd""#,
            "either 'value' or 'filename' (not both)",
        ),
        (r#"unit="nm" value="1""#, "unexpected attribute 'unit'"),
        (r#"value="-0.5""#, "'reflectance' must not be negative"),
    ] {
        fails_with(&diffuse(spectrum), needle);
    }
    assert!(parse_value("").is_err());
    fails_with(
        r#"<shape type="cube"><bsdf type="diffuse"><spectrum name="reflectance" type="srgb"><rgb name="color" value="0.5"/></spectrum></bsdf></shape>"#,
        "spectrum plugin 'srgb' is not supported",
    );
}

#[test]
fn blackbody_as_mitsuba() {
    // Planck's law against the plugin in scalar_spectral
    for (t, l, want) in [
        (5000.0, 400.0, 8743.5654296875),
        (5000.0, 555.0, 12740.2890625),
        (5000.0, 700.0, 11811.9638671875),
        (2700.0, 400.0, 19.052501678466797),
        (2700.0, 555.0, 152.9801788330078),
        (2700.0, 700.0, 350.38958740234375),
    ] {
        let got = blackbody(t, l, [360.0, 830.0]);
        assert!(
            (got - want).abs() <= 1e-5 * want,
            "{t} K {l} nm: {got} vs {want}"
        );
    }
    assert_eq!(blackbody(5000.0, 359.0, [360.0, 830.0]), 0.0);
    // its RGB by Mitsuba's spectrum_list_to_srgb(unbounded, no D65)
    let want = [15262.986328125, 12082.5546875, 9592.56640625];
    assert!(agrees(blackbody_rgb(5000.0, [360.0, 830.0]), want));
    let want = [314.19091796875, 130.49839782714844, 31.168333053588867];
    assert!(agrees(blackbody_rgb(2700.0, [360.0, 830.0]), want));
    // Mitsuba's RGB variants cannot render it: refused, with the <rgb> to give
    let e = fails_with(
        r#"<shape type="disk"><emitter type="area"><spectrum type="blackbody" name="radiance"><float name="temperature" value="2700"/></spectrum></emitter></shape>"#,
        "Mitsuba 3's RGB variants cannot render a blackbody spectrum",
    );
    assert!(
        e.message
            .contains(r#"<rgb name="radiance" value="3.1419e2, 1.3050e2, 3.1168e1"/>"#),
        "{e}"
    );
    for (body, needle) in [
        ("", "missing property 'temperature'"),
        (
            r#"<float name="temperature" value="-1"/>"#,
            "must be positive",
        ),
        (
            r#"<float name="temperature" value="3000"/><float name="wavelength_min" value="600"/><float name="wavelength_max" value="500"/>"#,
            "wavelength_min (600) must be below wavelength_max (500)",
        ),
        (
            r#"<float name="temperature" value="3000"/><float name="scale" value="2"/>"#,
            "has no property 'scale'",
        ),
    ] {
        fails_with(
            &format!(
                r#"<shape type="disk"><emitter type="area"><spectrum type="blackbody" name="radiance">{body}</spectrum></emitter></shape>"#
            ),
            needle,
        );
    }
}

#[test]
fn list_to_srgb_closed_forms() {
    // zero everywhere is black; a spectrum wholly outside 360..830 nm too
    assert_eq!(
        list_to_srgb(&[400.0, 700.0], &[0.0, 0.0], true, true),
        [0.0; 3]
    );
    assert_eq!(
        list_to_srgb(&[900.0, 1000.0], &[5.0, 5.0], false, false),
        [0.0; 3]
    );
    // linear in the values when unbounded
    let a = list_to_srgb(&[380.0, 520.0, 780.0], &[1.0, 3.0, 2.0], false, true);
    let b = list_to_srgb(&[380.0, 520.0, 780.0], &[2.0, 6.0, 4.0], false, true);
    assert!(a.iter().zip(b).all(|(x, y)| (2.0 * x - y).abs() < 1e-12));
}
