//! RGB float images and their file formats: OpenEXR in (f16 or f32 channels,
//! RGB or RGBA), 32-bit float OpenEXR out, and a tonemapped sRGB PNG preview.
//! All writers go through [`crate::fsutil::write_atomic`].

use crate::fsutil::write_atomic;
use exr::prelude::{self as xr, ReadChannels, ReadLayers, WritableImage};
use std::fs::File;
use std::io::{self, BufWriter};
use std::path::Path;

/// A linear RGB image, row-major from the top-left, 3 interleaved `f32`
/// channels per pixel (radiance units of the renderer).
#[derive(Clone, Debug, PartialEq)]
pub struct Image {
    pub width: usize,
    pub height: usize,
    pub data: Vec<f32>,
}

impl Image {
    /// FNV-1a over the values: equal for images equal bit for bit.
    pub fn content_hash(&self) -> u64 {
        let mut h: u64 = 0xcbf2_9ce4_8422_2325;
        for v in &self.data {
            h = (h ^ u64::from(v.to_bits())).wrapping_mul(0x0000_0100_0000_01b3);
        }
        h
    }

    pub fn new(width: usize, height: usize) -> Self {
        Image {
            width,
            height,
            data: vec![0.0; width * height * 3],
        }
    }

    pub fn from_fn(width: usize, height: usize, f: impl Fn(usize, usize) -> [f32; 3]) -> Self {
        let mut img = Image::new(width, height);
        for y in 0..height {
            for x in 0..width {
                img.set(x, y, f(x, y));
            }
        }
        img
    }

    pub fn pixel(&self, x: usize, y: usize) -> [f32; 3] {
        let i = 3 * (y * self.width + x);
        [self.data[i], self.data[i + 1], self.data[i + 2]]
    }

    pub fn set(&mut self, x: usize, y: usize, rgb: [f32; 3]) {
        let i = 3 * (y * self.width + x);
        self.data[i..i + 3].copy_from_slice(&rgb);
    }
}

/// The most pixels an image may have (the `--size` limit): 2^28, 3 GiB of
/// RGB `f32`.
pub const MAX_PIXELS: usize = 1 << 28;

/// Checks the sizes an OpenEXR file's headers claim, before any pixel is
/// allocated: each layer must fit `expected` (width and height) when it is
/// known, [`MAX_PIXELS`] always, and, when nothing is expected, the memory
/// the machine has available.
fn check_exr_header(path: &Path, expected: Option<(usize, usize)>) -> Result<(), String> {
    let meta = exr::meta::MetaData::read_from_file(path, false).map_err(|e| match e {
        xr::Error::Io(e) if e.kind() == io::ErrorKind::NotFound => {
            format!("{} was not written", path.display())
        }
        e => format!(
            "{} is not a readable RGB OpenEXR image: {e}",
            path.display()
        ),
    })?;
    for h in &meta.headers {
        let (w, hh) = (h.layer_size.width(), h.layer_size.height());
        let pixels = w.checked_mul(hh);
        let too_big = pixels.is_none_or(|p| p > MAX_PIXELS);
        let wrong = expected.is_some_and(|(ew, eh)| w > ew || hh > eh);
        let bytes = pixels.map_or(u64::MAX, |p| p as u64 * 12);
        if expected.is_none()
            && let Some(free) = crate::os::available_memory()
            && bytes > free / 2
        {
            return Err(format!(
                "{}: its header claims a {w}x{hh} image ({:.1} GB of pixels), more than half \
                 the memory available ({:.1} GB); not read",
                path.display(),
                bytes as f64 / 1e9,
                free as f64 / 1e9
            ));
        }
        if too_big || wrong {
            let want = expected.map_or(format!("at most {MAX_PIXELS} pixels"), |(ew, eh)| {
                format!("{ew}x{eh}")
            });
            return Err(format!(
                "{}: its header claims a {w}x{hh} image, expected {want}; not read",
                path.display()
            ));
        }
    }
    Ok(())
}

/// The channel names of an OpenEXR file's first layer, sorted, and its
/// size: what `compare` checks two images agree on. Reads the header only.
pub fn exr_shape(path: &Path) -> Result<(Vec<String>, (usize, usize)), String> {
    check_exr_header(path, None)?;
    let meta = exr::meta::MetaData::read_from_file(path, false)
        .map_err(|e| format!("{} is not a readable OpenEXR image: {e}", path.display()))?;
    let h = meta
        .headers
        .first()
        .ok_or_else(|| format!("{} has no layer", path.display()))?;
    let mut names: Vec<String> = h.channels.list.iter().map(|c| c.name.to_string()).collect();
    names.sort();
    Ok((names, (h.layer_size.width(), h.layer_size.height())))
}

/// Reads the first RGB(A) layer of an OpenEXR file; f16, f32 and u32
/// channels are converted to `f32`, alpha is ignored. The header is checked
/// first ([`check_exr_header`]), so a file that claims a huge image is
/// refused without allocating it.
pub fn read_exr(path: &Path, expected: Option<(usize, usize)>) -> Result<Image, String> {
    check_exr_header(path, expected)?;
    let result = xr::read()
        .no_deep_data()
        .largest_resolution_level()
        .rgba_channels(
            |size, _| Image::new(size.width(), size.height()),
            |img: &mut Image, pos, (r, g, b, _a): (f32, f32, f32, f32)| {
                img.set(pos.x(), pos.y(), [r, g, b])
            },
        )
        .first_valid_layer()
        .all_attributes()
        .from_file(path);
    match result {
        Ok(image) => Ok(image.layer_data.channel_data.pixels),
        Err(xr::Error::Io(e)) if e.kind() == io::ErrorKind::NotFound => {
            Err(format!("{} was not written", path.display()))
        }
        Err(e) => Err(format!(
            "{} is not a readable RGB OpenEXR image: {e}",
            path.display()
        )),
    }
}

/// Writes `img` as a 32-bit float RGB OpenEXR file (lossless ZIP
/// compression), atomically.
pub fn write_exr(path: &Path, img: &Image) -> io::Result<()> {
    write_exr_with(path, img, &[])
}

/// [`write_exr`] with text attributes in the header (how the image was
/// made); characters an EXR text cannot hold (beyond Latin-1) become `?`.
pub fn write_exr_with(path: &Path, img: &Image, attributes: &[(String, String)]) -> io::Result<()> {
    let text = |s: &str| {
        let latin1: String = s
            .chars()
            .map(|c| if (c as u32) < 256 { c } else { '?' })
            .collect();
        xr::Text::new_or_panic(latin1)
    };
    let mut header = xr::LayerAttributes::default();
    for (k, v) in attributes {
        header
            .other
            .insert(text(k), xr::AttributeValue::Text(text(v)));
    }
    let channels = xr::SpecificChannels::rgb(|xr::Vec2(x, y)| {
        let [r, g, b] = img.pixel(x, y);
        (r, g, b)
    });
    let layer = xr::Layer::new(
        (img.width, img.height),
        header,
        xr::Encoding::SMALL_LOSSLESS,
        channels,
    );
    write_atomic(path, |tmp| {
        xr::Image::from_layer(layer)
            .write()
            .to_file(tmp)
            .map_err(|e| match e {
                xr::Error::Io(e) => e,
                other => io::Error::other(other.to_string()),
            })
    })
}

/// sRGB transfer function of a linear value in [0, 1].
fn srgb_encode(v: f32) -> f32 {
    if v <= 0.003_130_8 {
        12.92 * v
    } else {
        1.055 * v.powf(1.0 / 2.4) - 0.055
    }
}

/// Tonemaps `img` for display: multiplies by `2^exposure` (stops), clamps
/// to [0, 1], applies the sRGB curve and quantises to 8 bits.
pub fn tonemap_srgb8(img: &Image, exposure: f32) -> Vec<u8> {
    let scale = exposure.exp2();
    img.data
        .iter()
        .map(|&v| {
            let v = if v.is_finite() {
                (v * scale).clamp(0.0, 1.0)
            } else {
                0.0
            };
            (srgb_encode(v) * 255.0 + 0.5) as u8
        })
        .collect()
}

/// Writes a tonemapped 8-bit sRGB PNG preview of `img`, atomically.
pub fn write_png(path: &Path, img: &Image, exposure: f32) -> io::Result<()> {
    let bytes = tonemap_srgb8(img, exposure);
    write_atomic(path, |tmp| {
        let file = BufWriter::new(File::create(tmp)?);
        let mut enc = png::Encoder::new(file, img.width as u32, img.height as u32);
        enc.set_color(png::ColorType::Rgb);
        enc.set_depth(png::BitDepth::Eight);
        enc.set_source_srgb(png::SrgbRenderingIntent::Perceptual);
        let mut w = enc.write_header().map_err(io::Error::other)?;
        w.write_image_data(&bytes).map_err(io::Error::other)?;
        w.finish().map_err(io::Error::other)
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn exr_round_trip_keeps_f32_exactly() {
        let d = tempfile::tempdir().unwrap();
        let p = d.path().join("x.exr");
        let img = Image::from_fn(7, 5, |x, y| [x as f32 * 0.1, -(y as f32), 1e30]);
        write_exr(&p, &img).unwrap();
        assert_eq!(read_exr(&p, None).unwrap(), img);
    }

    #[test]
    fn exr_attributes_are_written() {
        let d = tempfile::tempdir().unwrap();
        let p = d.path().join("x.exr");
        let img = Image::from_fn(2, 2, |x, y| [x as f32, y as f32, 0.5]);
        let attrs = [("ppm_drive.spp".to_string(), "64 \u{2713}".to_string())];
        write_exr_with(&p, &img, &attrs).unwrap();
        assert_eq!(read_exr(&p, None).unwrap(), img);
        let meta = exr::meta::MetaData::read_from_file(&p, false).unwrap();
        let v = &meta.headers[0].own_attributes.other[&xr::Text::new_or_panic("ppm_drive.spp")];
        assert_eq!(v, &xr::AttributeValue::Text(xr::Text::new_or_panic("64 ?")));
    }

    #[test]
    fn srgb_preview_levels() {
        let img = Image::from_fn(2, 1, |x, _| {
            if x == 0 {
                [0.0, 0.5, 1.0]
            } else {
                [0.25, 2.0, -1.0]
            }
        });
        let px = tonemap_srgb8(&img, 0.0);
        // 0.5 linear is 188 in sRGB; exposure +1 stop doubles the input.
        assert_eq!(px, vec![0, 188, 255, 137, 255, 0]);
        assert_eq!(tonemap_srgb8(&img, 1.0)[3], 188);
    }

    #[test]
    fn missing_and_garbage_files_are_named() {
        let d = tempfile::tempdir().unwrap();
        let p = d.path().join("none.exr");
        assert!(read_exr(&p, None).unwrap_err().contains("was not written"));
        std::fs::write(&p, b"not an exr").unwrap();
        assert!(read_exr(&p, None).unwrap_err().contains("not a readable"));
    }

    /// Rewrites the data and display windows of an EXR file to claim a
    /// `w`x`h` image, leaving the (small) pixel data as it was.
    fn claim_size(path: &Path, w: i32, h: i32) {
        let mut bytes = std::fs::read(path).unwrap();
        for name in [&b"dataWindow\0box2i\0"[..], &b"displayWindow\0box2i\0"[..]] {
            let at = bytes
                .windows(name.len())
                .position(|x| x == name)
                .expect("the attribute is in the header")
                + name.len()
                + 4;
            let window = [0i32, 0, w - 1, h - 1];
            for (k, v) in window.iter().enumerate() {
                bytes[at + 4 * k..at + 4 * k + 4].copy_from_slice(&v.to_le_bytes());
            }
        }
        std::fs::write(path, bytes).unwrap();
    }

    #[test]
    fn a_header_claiming_a_huge_image_is_refused_before_allocating() {
        let d = tempfile::tempdir().unwrap();
        let p = d.path().join("huge.exr");
        write_exr(&p, &Image::new(4, 4)).unwrap();
        claim_size(&p, 65535, 65535);
        let e = read_exr(&p, None).unwrap_err();
        assert!(e.contains("claims a 65535x65535 image"), "{e}");
        let e = read_exr(&p, Some((4, 4))).unwrap_err();
        assert!(e.contains("expected 4x4"), "{e}");
        // A smaller claim than expected passes the header check (the driver
        // then refuses the wrong size), a larger one does not.
        let q = d.path().join("eight.exr");
        write_exr(&q, &Image::new(8, 8)).unwrap();
        assert!(read_exr(&q, Some((8, 8))).is_ok());
        assert!(
            read_exr(&q, Some((4, 8)))
                .unwrap_err()
                .contains("expected 4x8")
        );
    }

    /// Found by `cargo fuzz run exr_image`: a 300-byte file that claims 2^28
    /// pixels. With the run's size known it is refused from its header.
    #[test]
    fn fuzz_regression_huge_claim() {
        let p = Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("tests/data/fuzz/exr-oom-claims-2p28-pixels.exr");
        let e = read_exr(&p, Some((512, 512))).unwrap_err();
        assert!(e.contains("its header claims"), "{e}");
    }
}
