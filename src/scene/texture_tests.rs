//! Tests of [`super`]: bitmap lookups, sRGB decoding and checkerboards
//! against Mitsuba 3.9.1's `eval`, and the refusal of hostile files.

// The tables are Mitsuba's output pasted as printed (%.7e).
#![allow(clippy::excessive_precision)]

use super::*;
use std::path::PathBuf;

/// The uvs of the tables below.
const UVS: [(f32, f32); 12] = [
    (0.1, 0.2),
    (0.5, 0.5),
    (0.9, 0.95),
    (0.0, 0.0),
    (1.0, 1.0),
    (-0.3, 0.4),
    (1.3, -0.2),
    (2.7, 1.6),
    (0.125, 0.8333),
    (0.37, 0.61),
    (-1.1, -2.05),
    (0.999, 0.001),
];

/// Mitsuba 3.9.1 (`scalar_rgb`), `python probe.py DIR`: the bitmap texture
/// of the 4x3 PNG [`write_test_png`] makes, for each filter_type,
/// wrap_mode and raw, evaluated at [`UVS`]; then a 2x2 grey PNG, `to_uv`
/// and checkerboards:
///
/// ```python
/// # Reference values for src/scene/texture.rs and src/render/world.rs tests.
/// import numpy as np, mitsuba as mi, sys
/// mi.set_variant('scalar_rgb')
/// d = sys.argv[1]
/// a = np.zeros((3, 4, 3), dtype=np.uint8)
/// for y in range(3):
///     for x in range(4):
///         a[y, x] = (20 + 60 * x, 30 + 70 * y, (x * 37 + y * 91) % 256)
/// mi.Bitmap(a, mi.Bitmap.PixelFormat.RGB).write(f'{d}/t.png')
/// g = np.array([[10, 200], [90, 255]], dtype=np.uint8).reshape(2, 2, 1)
/// mi.Bitmap(g, mi.Bitmap.PixelFormat.Y).write(f'{d}/g.png')
/// uvs = [(0.1, 0.2), (0.5, 0.5), (0.9, 0.95), (0.0, 0.0), (1.0, 1.0), (-0.3, 0.4),
///        (1.3, -0.2), (2.7, 1.6), (0.125, 0.8333), (0.37, 0.61), (-1.1, -2.05), (0.999, 0.001)]
/// def ev(t, uv):
///     si = mi.SurfaceInteraction3f(); si.uv = mi.Point2f(*uv)
///     c = t.eval(si); return (c[0], c[1], c[2])
/// print('bitmap')
/// for f in ['bilinear', 'nearest']:
///     for w in ['repeat', 'mirror', 'clamp']:
///         for raw in [False, True]:
///             t = mi.load_dict({'type': 'bitmap', 'filename': f'{d}/t.png', 'filter_type': f,
///                               'wrap_mode': w, 'raw': raw})
///             print(f'("{f}", "{w}", {str(raw).lower()}, [' + ', '.join(
///                 '[%.7e, %.7e, %.7e]' % ev(t, uv) for uv in uvs) + ']),')
/// t = mi.load_dict({'type': 'bitmap', 'filename': f'{d}/g.png'})
/// print('grey', [ev(t, uv) for uv in [(0.1, 0.1), (0.5, 0.5), (0.8, 0.3)]])
/// t = mi.load_dict({'type': 'bitmap', 'filename': f'{d}/t.png',
///                   'to_uv': mi.ScalarTransform4f().translate([0.25, 0.1, 0]).scale([2, 3, 1])})
/// print('to_uv', ['[%.7e, %.7e, %.7e]' % ev(t, uv) for uv in uvs[:4]])
/// print('checker')
/// t = mi.load_dict({'type': 'checkerboard'})
/// print([ev(t, uv)[0] for uv in uvs])
/// t = mi.load_dict({'type': 'checkerboard', 'color0': {'type': 'rgb', 'value': [0.9, 0.1, 0.2]},
///                   'color1': {'type': 'rgb', 'value': [0.1, 0.8, 0.3]},
///                   'to_uv': mi.ScalarTransform4f().scale([3, 2, 1])})
/// print(['[%.7e, %.7e, %.7e]' % ev(t, uv) for uv in uvs])
/// ```
#[rustfmt::skip]
const BITMAP: &[(&str, &str, bool, [[f32; 3]; 12])] = &[
    ("bilinear", "repeat", false, [[6.4053953e-02, 2.4428532e-02, 2.9628167e-02], [1.7123522e-01, 1.2743777e-01, 2.9606128e-01], [5.2052230e-01, 2.6582968e-01, 9.1301240e-02], [2.9228806e-01, 2.0748046e-01, 1.6131127e-01], [2.9228806e-01, 2.0748046e-01, 1.6131127e-01], [3.5684961e-01, 9.3101360e-02, 3.3708537e-01], [5.8252517e-02, 3.7452382e-01, 5.9082711e-01], [3.5684970e-01, 2.0979986e-01, 3.1006345e-01], [6.9953990e-03, 4.0195039e-01, 4.6774760e-01], [7.8755386e-02, 2.1803601e-01, 3.7531197e-01], [5.2052230e-01, 2.6582953e-01, 9.1301285e-02], [2.9457036e-01, 2.0631346e-01, 1.6024694e-01]]),
    ("bilinear", "repeat", true, [[1.4901963e-01, 1.4509805e-01, 7.9215705e-02], [4.3137258e-01, 3.9215690e-01, 5.7450986e-01], [7.1372563e-01, 4.7450987e-01, 2.6839212e-01], [4.3137258e-01, 3.9215687e-01, 3.2352942e-01], [4.3137258e-01, 3.9215687e-01, 3.2352942e-01], [6.1960787e-01, 3.0980396e-01, 5.8352947e-01], [2.4313723e-01, 6.3921571e-01, 7.7960789e-01], [6.1960799e-01, 4.7450989e-01, 4.9647051e-01], [7.8431375e-02, 6.6663921e-01, 7.1368980e-01], [3.0901963e-01, 4.8274514e-01, 6.1682361e-01], [7.1372569e-01, 4.7450960e-01, 2.6839224e-01], [4.3419608e-01, 3.9050978e-01, 3.2263950e-01]]),
    ("bilinear", "mirror", false, [[6.9953990e-03, 2.4428532e-02, 1.0461656e-02], [1.7123522e-01, 1.2743777e-01, 2.9606128e-01], [5.7758075e-01, 4.0197784e-01, 1.8500237e-02], [6.9953990e-03, 1.2983060e-02, 0.0000000e+00], [5.7758075e-01, 4.0197784e-01, 1.8500237e-02], [5.8252532e-02, 9.3101360e-02, 1.3162614e-01], [3.5684967e-01, 2.4428533e-02, 1.3011765e-01], [3.5684970e-01, 9.3101338e-02, 3.3708534e-01], [6.9953990e-03, 4.0195039e-01, 4.6774760e-01], [7.8755386e-02, 2.1803601e-01, 3.7531197e-01], [5.7758075e-01, 1.2983060e-02, 1.5896089e-01], [5.7758075e-01, 1.2983060e-02, 1.5896088e-01]]),
    ("bilinear", "mirror", true, [[7.8431375e-02, 1.4509805e-01, 3.5686277e-02], [4.3137258e-01, 3.9215690e-01, 5.7450986e-01], [7.8431374e-01, 6.6666669e-01, 1.4509803e-01], [7.8431375e-02, 1.1764707e-01, 0.0000000e+00], [7.8431380e-01, 6.6666669e-01, 1.4509805e-01], [2.4313727e-01, 3.0980396e-01, 3.5137257e-01], [6.1960793e-01, 1.4509805e-01, 3.6941183e-01], [6.1960799e-01, 3.0980390e-01, 5.8352941e-01], [7.8431375e-02, 6.6663921e-01, 7.1368980e-01], [3.0901963e-01, 4.8274514e-01, 6.1682361e-01], [7.8431386e-01, 1.1764707e-01, 4.3529418e-01], [7.8431380e-01, 1.1764707e-01, 4.3529415e-01]]),
    ("bilinear", "clamp", false, [[6.9953990e-03, 2.4428532e-02, 1.0461656e-02], [1.7123522e-01, 1.2743777e-01, 2.9606128e-01], [5.7758075e-01, 4.0197784e-01, 1.8500237e-02], [6.9953990e-03, 1.2983060e-02, 0.0000000e+00], [5.7758075e-01, 4.0197784e-01, 1.8500237e-02], [6.9953990e-03, 9.3101360e-02, 7.3231600e-02], [5.7758075e-01, 1.2983060e-02, 1.5896088e-01], [5.7758075e-01, 4.0197784e-01, 1.8500239e-02], [6.9953990e-03, 4.0195039e-01, 4.6774760e-01], [7.8755386e-02, 2.1803601e-01, 3.7531197e-01], [6.9953995e-03, 1.2983060e-02, 0.0000000e+00], [5.7758075e-01, 1.2983060e-02, 1.5896088e-01]]),
    ("bilinear", "clamp", true, [[7.8431375e-02, 1.4509805e-01, 3.5686277e-02], [4.3137258e-01, 3.9215690e-01, 5.7450986e-01], [7.8431374e-01, 6.6666669e-01, 1.4509803e-01], [7.8431375e-02, 1.1764707e-01, 0.0000000e+00], [7.8431380e-01, 6.6666669e-01, 1.4509805e-01], [7.8431375e-02, 3.0980396e-01, 2.4980395e-01], [7.8431380e-01, 1.1764707e-01, 4.3529415e-01], [7.8431386e-01, 6.6666669e-01, 1.4509805e-01], [7.8431375e-02, 6.6663921e-01, 7.1368980e-01], [3.0901963e-01, 4.8274514e-01, 6.1682361e-01], [7.8431375e-02, 1.1764707e-01, 0.0000000e+00], [7.8431380e-01, 1.1764707e-01, 4.3529415e-01]]),
    ("nearest", "repeat", false, [[6.9953990e-03, 1.2983060e-02, 0.0000000e+00], [2.6225057e-01, 1.2743777e-01, 3.7626213e-01], [5.7758075e-01, 4.0197784e-01, 1.8500237e-02], [6.9953990e-03, 1.2983060e-02, 0.0000000e+00], [6.9953990e-03, 1.2983060e-02, 0.0000000e+00], [2.6225057e-01, 1.2743777e-01, 3.7626213e-01], [8.0219872e-02, 4.0197784e-01, 7.0837587e-01], [2.6225057e-01, 1.2743777e-01, 3.7626213e-01], [6.9953990e-03, 4.0197784e-01, 4.6778393e-01], [8.0219872e-02, 1.2743777e-01, 2.1586041e-01], [5.7758075e-01, 4.0197784e-01, 1.8500237e-02], [5.7758075e-01, 1.2983060e-02, 1.5896088e-01]]),
    ("nearest", "repeat", true, [[7.8431375e-02, 1.1764707e-01, 0.0000000e+00], [5.4901963e-01, 3.9215690e-01, 6.4705884e-01], [7.8431380e-01, 6.6666669e-01, 1.4509805e-01], [7.8431375e-02, 1.1764707e-01, 0.0000000e+00], [7.8431375e-02, 1.1764707e-01, 0.0000000e+00], [5.4901963e-01, 3.9215690e-01, 6.4705884e-01], [3.1372550e-01, 6.6666669e-01, 8.5882360e-01], [5.4901963e-01, 3.9215690e-01, 6.4705884e-01], [7.8431375e-02, 6.6666669e-01, 7.1372551e-01], [3.1372550e-01, 3.9215690e-01, 5.0196081e-01], [7.8431380e-01, 6.6666669e-01, 1.4509805e-01], [7.8431380e-01, 1.1764707e-01, 4.3529415e-01]]),
    ("nearest", "mirror", false, [[6.9953990e-03, 1.2983060e-02, 0.0000000e+00], [2.6225057e-01, 1.2743777e-01, 3.7626213e-01], [5.7758075e-01, 4.0197784e-01, 1.8500237e-02], [6.9953990e-03, 1.2983060e-02, 0.0000000e+00], [5.7758075e-01, 4.0197784e-01, 1.8500237e-02], [8.0219872e-02, 1.2743777e-01, 2.1586041e-01], [2.6225057e-01, 1.2983060e-02, 6.8478197e-02], [2.6225057e-01, 1.2743777e-01, 3.7626213e-01], [6.9953990e-03, 4.0197784e-01, 4.6778393e-01], [8.0219872e-02, 1.2743777e-01, 2.1586041e-01], [5.7758075e-01, 1.2983060e-02, 1.5896088e-01], [5.7758075e-01, 1.2983060e-02, 1.5896088e-01]]),
    ("nearest", "mirror", true, [[7.8431375e-02, 1.1764707e-01, 0.0000000e+00], [5.4901963e-01, 3.9215690e-01, 6.4705884e-01], [7.8431380e-01, 6.6666669e-01, 1.4509805e-01], [7.8431375e-02, 1.1764707e-01, 0.0000000e+00], [7.8431380e-01, 6.6666669e-01, 1.4509805e-01], [3.1372550e-01, 3.9215690e-01, 5.0196081e-01], [5.4901963e-01, 1.1764707e-01, 2.9019609e-01], [5.4901963e-01, 3.9215690e-01, 6.4705884e-01], [7.8431375e-02, 6.6666669e-01, 7.1372551e-01], [3.1372550e-01, 3.9215690e-01, 5.0196081e-01], [7.8431380e-01, 1.1764707e-01, 4.3529415e-01], [7.8431380e-01, 1.1764707e-01, 4.3529415e-01]]),
    ("nearest", "clamp", false, [[6.9953990e-03, 1.2983060e-02, 0.0000000e+00], [2.6225057e-01, 1.2743777e-01, 3.7626213e-01], [5.7758075e-01, 4.0197784e-01, 1.8500237e-02], [6.9953990e-03, 1.2983060e-02, 0.0000000e+00], [5.7758075e-01, 4.0197784e-01, 1.8500237e-02], [6.9953990e-03, 1.2743777e-01, 1.0461656e-01], [5.7758075e-01, 1.2983060e-02, 1.5896088e-01], [5.7758075e-01, 4.0197784e-01, 1.8500237e-02], [6.9953990e-03, 4.0197784e-01, 4.6778393e-01], [8.0219872e-02, 1.2743777e-01, 2.1586041e-01], [6.9953990e-03, 1.2983060e-02, 0.0000000e+00], [5.7758075e-01, 1.2983060e-02, 1.5896088e-01]]),
    ("nearest", "clamp", true, [[7.8431375e-02, 1.1764707e-01, 0.0000000e+00], [5.4901963e-01, 3.9215690e-01, 6.4705884e-01], [7.8431380e-01, 6.6666669e-01, 1.4509805e-01], [7.8431375e-02, 1.1764707e-01, 0.0000000e+00], [7.8431380e-01, 6.6666669e-01, 1.4509805e-01], [7.8431375e-02, 3.9215690e-01, 3.5686275e-01], [7.8431380e-01, 1.1764707e-01, 4.3529415e-01], [7.8431380e-01, 6.6666669e-01, 1.4509805e-01], [7.8431375e-02, 6.6666669e-01, 7.1372551e-01], [3.1372550e-01, 3.9215690e-01, 5.0196081e-01], [7.8431375e-02, 1.1764707e-01, 0.0000000e+00], [7.8431380e-01, 1.1764707e-01, 4.3529415e-01]]),
];
/// The grey 2x2 PNG at (0.1, 0.1), (0.5, 0.5), (0.8, 0.3).
const GREY: [f32; 3] = [2.3425004e-01, 4.2071444e-01, 5.5913597e-01];
/// Bilinear, repeat, to_uv = translate(0.25, 0.1) · scale(2, 3), at the first four [`UVS`].
#[rustfmt::skip]
const TO_UV: [[f32; 3]; 4] = [[1.3482907e-01, 2.9216179e-01, 4.0311024e-01], [4.3607637e-02, 2.0979984e-01, 2.8859100e-01], [1.7817111e-01, 2.6582950e-01, 2.3313996e-01], [4.3607637e-02, 9.0782017e-02, 1.2501606e-01]];
/// The default checkerboard (grey: one channel) at [`UVS`].
#[rustfmt::skip]
const CHECKER_DEFAULT: [f32; 12] = [4.0000001e-01, 4.0000001e-01, 4.0000001e-01, 4.0000001e-01, 4.0000001e-01, 2.0000000e-01, 2.0000000e-01, 4.0000001e-01, 2.0000000e-01, 2.0000000e-01, 4.0000001e-01, 2.0000000e-01];
/// color0 (0.9, 0.1, 0.2), color1 (0.1, 0.8, 0.3), to_uv scale(3, 2), at [`UVS`].
#[rustfmt::skip]
const CHECKER: [[f32; 3]; 12] = [[8.9999998e-01, 1.0000000e-01, 2.0000000e-01], [8.9999998e-01, 1.0000000e-01, 2.0000000e-01], [8.9999998e-01, 1.0000000e-01, 2.0000000e-01], [8.9999998e-01, 1.0000000e-01, 2.0000000e-01], [8.9999998e-01, 1.0000000e-01, 2.0000000e-01], [1.0000000e-01, 8.0000001e-01, 3.0000001e-01], [8.9999998e-01, 1.0000000e-01, 2.0000000e-01], [8.9999998e-01, 1.0000000e-01, 2.0000000e-01], [1.0000000e-01, 8.0000001e-01, 3.0000001e-01], [8.9999998e-01, 1.0000000e-01, 2.0000000e-01], [8.9999998e-01, 1.0000000e-01, 2.0000000e-01], [1.0000000e-01, 8.0000001e-01, 3.0000001e-01]];

/// The 4x3 PNG of the probe: texel (x, y) = (20 + 60x, 30 + 70y, (37x + 91y) mod 256).
fn write_test_png(dir: &Path) -> PathBuf {
    let img = image::RgbImage::from_fn(4, 3, |x, y| {
        image::Rgb([
            (20 + 60 * x) as u8,
            (30 + 70 * y) as u8,
            ((x * 37 + y * 91) % 256) as u8,
        ])
    });
    let path = dir.join("t.png");
    img.save(&path).unwrap();
    path
}

fn bitmap(path: &Path, filter: Filter, wrap: Wrap, raw: bool, to_uv: UvTransform) -> Texture {
    let (width, height, texels) = read_texels(path, raw).unwrap();
    Texture::Bitmap(Arc::new(Bitmap {
        width,
        height,
        texels,
        filter,
        wrap,
        to_uv,
    }))
}

fn assert_close(got: Rgb, want: [f32; 3], what: &str) {
    let w = vec3(want[0], want[1], want[2]);
    assert!(
        (got - w).abs().max_elem() <= 2e-6 + 2e-6 * w.abs().max_elem(),
        "{what}: {got:?}, Mitsuba {want:?}"
    );
}

#[test]
fn bitmap_lookups_match_mitsuba() {
    let dir = tempfile::tempdir().unwrap();
    let path = write_test_png(dir.path());
    assert_eq!(BITMAP.len(), 12);
    for &(f, w, raw, want) in BITMAP {
        let filter = if f == "nearest" {
            Filter::Nearest
        } else {
            Filter::Bilinear
        };
        let wrap = match w {
            "repeat" => Wrap::Repeat,
            "mirror" => Wrap::Mirror,
            _ => Wrap::Clamp,
        };
        let t = bitmap(&path, filter, wrap, raw, UvTransform::IDENTITY);
        assert!(!t.is_const());
        for (uv, want) in UVS.iter().zip(want) {
            assert_close(t.eval(*uv), want, &format!("{f} {w} raw={raw} at {uv:?}"));
        }
    }
    let to_uv = UvTransform {
        m: [[2.0, 0.0, 0.25], [0.0, 3.0, 0.1]],
    };
    let t = bitmap(&path, Filter::Bilinear, Wrap::Repeat, false, to_uv);
    for (uv, want) in UVS.iter().zip(TO_UV) {
        assert_close(t.eval(*uv), want, &format!("to_uv at {uv:?}"));
    }
}

#[test]
fn srgb_decoding_and_grey_images_match_mitsuba() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("g.png");
    image::GrayImage::from_raw(2, 2, vec![10, 200, 90, 255])
        .unwrap()
        .save(&path)
        .unwrap();
    let t = bitmap(
        &path,
        Filter::Bilinear,
        Wrap::Repeat,
        false,
        UvTransform::IDENTITY,
    );
    for (uv, want) in [(0.1, 0.1), (0.5, 0.5), (0.8, 0.3)].into_iter().zip(GREY) {
        assert_close(t.eval(uv), [want; 3], &format!("grey at {uv:?}"));
    }
    // The decoded texels themselves: sRGB 200/255 is 0.5775804 linear.
    let (_, _, texels) = read_texels(&path, false).unwrap();
    assert!((texels[1].x - 0.577_580_4).abs() < 1e-6, "{:?}", texels[1]);
    let (_, _, raw) = read_texels(&path, true).unwrap();
    assert_eq!(raw[1], Vec3::splat(200.0 / 255.0));
    // A JPEG is read too (lossy: only roughly the grey written).
    let jpg = dir.path().join("g.jpg");
    image::GrayImage::from_pixel(8, 8, image::Luma([128]))
        .save(&jpg)
        .unwrap();
    let (w, h, texels) = read_texels(&jpg, true).unwrap();
    assert_eq!((w, h), (8, 8));
    assert!(
        (texels[0].y - 128.0 / 255.0).abs() < 0.02,
        "{:?}",
        texels[0]
    );
}

#[test]
fn checkerboards_match_mitsuba() {
    let default = Texture::Checkerboard {
        color0: Vec3::splat(0.4),
        color1: Vec3::splat(0.2),
        to_uv: UvTransform::IDENTITY,
    };
    let t = Texture::Checkerboard {
        color0: vec3(0.9, 0.1, 0.2),
        color1: vec3(0.1, 0.8, 0.3),
        to_uv: UvTransform {
            m: [[3.0, 0.0, 0.0], [0.0, 2.0, 0.0]],
        },
    };
    for (k, uv) in UVS.iter().enumerate() {
        assert_close(default.eval(*uv), [CHECKER_DEFAULT[k]; 3], "default");
        assert_close(t.eval(*uv), CHECKER[k], &format!("coloured at {uv:?}"));
    }
    assert_eq!(default.mean(), Vec3::splat(0.3));
    assert_eq!(t.max(), 0.9);
    let c = Texture::from(vec3(0.1, 0.2, 0.3));
    assert!(c.is_const() && c.eval((7.0, -3.0)) == vec3(0.1, 0.2, 0.3));
    assert_eq!(c.as_const(), Some(vec3(0.1, 0.2, 0.3)));
}

/// CRC-32 (ISO-HDLC) of a PNG chunk's type and data.
fn crc32(bytes: &[u8]) -> u32 {
    let mut c = !0u32;
    for &b in bytes {
        c ^= b as u32;
        for _ in 0..8 {
            c = if c & 1 != 0 {
                0xEDB8_8320 ^ (c >> 1)
            } else {
                c >> 1
            };
        }
    }
    !c
}

/// A PNG chunk: length, type and data, CRC.
fn chunk(out: &mut Vec<u8>, ty: &[u8; 4], data: &[u8]) {
    let mut c = ty.to_vec();
    c.extend(data);
    out.extend((data.len() as u32).to_be_bytes());
    out.extend(&c);
    out.extend(crc32(&c).to_be_bytes());
}

/// A small PNG whose IHDR claims `w`×`h` RGB texels, with a tiny IDAT (a
/// few bytes of a zlib stream) and IEND.
fn png_header(w: u32, h: u32) -> Vec<u8> {
    let mut ihdr = Vec::new();
    ihdr.extend(w.to_be_bytes());
    ihdr.extend(h.to_be_bytes());
    ihdr.extend([8, 2, 0, 0, 0]);
    let mut out = b"\x89PNG\r\n\x1a\n".to_vec();
    chunk(&mut out, b"IHDR", &ihdr);
    chunk(&mut out, b"IDAT", &[0x78, 0x9c, 0x63, 0x00, 0x00]);
    chunk(&mut out, b"IEND", &[]);
    out
}

#[test]
fn hostile_and_missing_files_are_refused_naming_them() {
    let dir = tempfile::tempdir().unwrap();
    let huge = dir.path().join("huge.png");
    std::fs::write(&huge, png_header(100_000, 100_000)).unwrap();
    let e = read_texels(&huge, false).unwrap_err();
    assert!(
        e.contains("huge.png") && e.contains("100000x100000") && e.contains("2^26"),
        "{e}"
    );
    // Just below the cap in texels but with nothing after the header: a
    // decoding error, not an allocation of 2^26 texels.
    let short = dir.path().join("short.png");
    std::fs::write(&short, png_header(8192, 8192)).unwrap();
    let e = read_texels(&short, false).unwrap_err();
    assert!(e.contains("short.png"), "{e}");
    let e = read_texels(&dir.path().join("nope.png"), false).unwrap_err();
    assert!(e.contains("nope.png"), "{e}");
    let junk = dir.path().join("junk.png");
    std::fs::write(&junk, b"not an image").unwrap();
    let e = read_texels(&junk, false).unwrap_err();
    assert!(e.contains("junk.png"), "{e}");
}

#[test]
fn exr_texels_are_linear_and_sizes_checked() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("t.exr");
    let img = crate::image::Image::from_fn(3, 2, |x, y| [x as f32 * 0.5, y as f32 * 2.0, 0.25]);
    crate::image::write_exr(&path, &img).unwrap();
    let (w, h, texels) = read_texels(&path, false).unwrap();
    assert_eq!((w, h), (3, 2));
    // no sRGB decoding, raw or not
    assert_eq!(texels[3 + 2], vec3(1.0, 2.0, 0.25));
    assert_eq!(read_texels(&path, true).unwrap().2, texels);
}
