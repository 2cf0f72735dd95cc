//! Spatially varying reflectances: Mitsuba 3's `bitmap` and `checkerboard`
//! textures, and the constant colour every other BSDF parameter is.
//!
//! Conventions (Mitsuba 3.9.1, src/textures/bitmap.cpp, checkerboard.cpp,
//! checked against its `eval` in the tests below):
//! * `to_uv` (a 2-D affine map) is applied to the surface's uv first.
//! * uv (0, 0) is the top-left corner of the image as stored in the file
//!   (its first row), u grows to the right and v downwards; texel (x, y)
//!   has its centre at ((x + ½)/w, (y + ½)/h).
//! * `bilinear` interpolates the four texels around `uv·res − ½`;
//!   `nearest` takes the texel `floor(uv·res)`. Texel indices outside the
//!   image wrap: `repeat` modulo the size, `mirror` reflected at the edges
//!   (period 2·size), `clamp` to the edge.
//! * 8- and 16-bit images (PNG, JPEG) are sRGB-decoded per texel, before
//!   interpolation, unless `raw`; OpenEXR is linear. Grey images give all
//!   three channels; alpha is dropped.
//! * `checkerboard`: `color0` where the fractional parts of u and v are
//!   both above ½ or both not, `color1` elsewhere (defaults 0.4, 0.2).
//!
//! A file's size is checked before its texels are allocated (at most
//! [`MAX_TEXELS`]).

use std::path::Path;
use std::sync::Arc;

use super::Rgb;
use crate::math::{Vec3, vec3};

/// The most texels a bitmap texture may have: 2^26 (768 MiB of RGB `f32`).
pub const MAX_TEXELS: u64 = 1 << 26;

/// A 2-D affine map of uv (Mitsuba's `to_uv`):
/// `u' = m[0][0] u + m[0][1] v + m[0][2]`, `v' = m[1][0] u + m[1][1] v + m[1][2]`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct UvTransform {
    pub m: [[f32; 3]; 2],
}

impl UvTransform {
    pub const IDENTITY: UvTransform = UvTransform {
        m: [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0]],
    };

    #[inline]
    pub fn apply(&self, (u, v): (f32, f32)) -> (f32, f32) {
        let m = &self.m;
        (
            m[0][0] * u + m[0][1] * v + m[0][2],
            m[1][0] * u + m[1][1] * v + m[1][2],
        )
    }
}

/// How a bitmap is looked up between texel centres (`filter_type`).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Filter {
    Bilinear,
    Nearest,
}

/// What a bitmap is outside [0, 1]² (`wrap_mode`).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Wrap {
    Repeat,
    Mirror,
    Clamp,
}

/// An RGB image as a texture: linear texels, row-major from the top-left.
#[derive(Clone, Debug, PartialEq)]
pub struct Bitmap {
    pub width: usize,
    pub height: usize,
    /// `width * height` linear RGB texels.
    pub texels: Vec<Rgb>,
    pub filter: Filter,
    pub wrap: Wrap,
    pub to_uv: UvTransform,
}

/// What a texture is looked up with at a hit: its uv and, for a shape
/// whose BSDF reads one, its mesh attribute (Mitsuba's
/// `shape.eval_attribute`), else zero.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Lookup {
    pub uv: (f32, f32),
    pub attr: Rgb,
}

impl From<(f32, f32)> for Lookup {
    fn from(uv: (f32, f32)) -> Lookup {
        Lookup {
            uv,
            attr: Rgb::ZERO,
        }
    }
}

/// A mesh attribute a `mesh_attribute` texture reads.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum MeshAttribute {
    /// `vertex_color`: interpolated with the hit's barycentrics.
    VertexColor,
    /// `face_color`: the hit triangle's.
    FaceColor,
}

/// A reflectance-like BSDF parameter.
#[derive(Clone, Debug, PartialEq)]
pub enum Texture {
    Const(Rgb),
    /// Mitsuba's `mesh_attribute` (src/textures/mesh_attribute.cpp): the
    /// attribute at the hit times `scale`.
    Attribute {
        attribute: MeshAttribute,
        scale: f32,
    },
    Bitmap(Arc<Bitmap>),
    Checkerboard {
        color0: Rgb,
        color1: Rgb,
        to_uv: UvTransform,
    },
}

impl From<Rgb> for Texture {
    fn from(c: Rgb) -> Texture {
        Texture::Const(c)
    }
}

impl Texture {
    /// The value at surface coordinates `at` (a uv, or a [`Lookup`]): a
    /// constant at once, the others out of line.
    #[inline]
    pub fn eval(&self, at: impl Into<Lookup>) -> Rgb {
        match self {
            Texture::Const(c) => *c,
            _ => self.eval_varying(at.into()),
        }
    }

    #[inline(never)]
    fn eval_varying(&self, at: Lookup) -> Rgb {
        let uv = at.uv;
        match self {
            Texture::Const(c) => *c,
            Texture::Attribute { scale, .. } => at.attr * *scale,
            Texture::Bitmap(b) => b.eval(uv),
            Texture::Checkerboard {
                color0,
                color1,
                to_uv,
            } => {
                let (u, v) = to_uv.apply(uv);
                if (u - u.floor() > 0.5) == (v - v.floor() > 0.5) {
                    *color0
                } else {
                    *color1
                }
            }
        }
    }

    /// The gradient of the luminance at `uv` ([`Bitmap::grad1`]); zero for
    /// the others (the loader gives a bump map only bitmaps).
    pub fn grad1(&self, uv: (f32, f32)) -> (f32, f32) {
        match self {
            Texture::Bitmap(b) => b.grad1(uv),
            _ => (0.0, 0.0),
        }
    }

    /// The mesh attribute the texture reads, if it is a `mesh_attribute`.
    pub fn attribute(&self) -> Option<MeshAttribute> {
        match self {
            Texture::Attribute { attribute, .. } => Some(*attribute),
            _ => None,
        }
    }

    /// Whether the value is the same everywhere (no uv needed).
    pub fn is_const(&self) -> bool {
        matches!(self, Texture::Const(_))
    }

    /// The constant value, if it is one.
    pub fn as_const(&self) -> Option<Rgb> {
        match self {
            Texture::Const(c) => Some(*c),
            _ => None,
        }
    }

    /// The average over the texture's unit square (a bitmap's texel mean,
    /// a checkerboard's two colours' mean); the constant for a constant.
    pub fn mean(&self) -> Rgb {
        match self {
            Texture::Const(c) => *c,
            Texture::Bitmap(b) => {
                let sum = b.texels.iter().fold([0f64; 3], |s, t| {
                    [s[0] + t.x as f64, s[1] + t.y as f64, s[2] + t.z as f64]
                });
                let n = b.texels.len().max(1) as f64;
                vec3(
                    (sum[0] / n) as f32,
                    (sum[1] / n) as f32,
                    (sum[2] / n) as f32,
                )
            }
            Texture::Checkerboard { color0, color1, .. } => (*color0 + *color1) * 0.5,
            // Not known before a hit (only roughplastic's coat tables ask).
            Texture::Attribute { scale, .. } => Rgb::splat(0.5 * *scale),
        }
    }

    /// The largest channel value anywhere.
    pub fn max(&self) -> f32 {
        match self {
            Texture::Const(c) => c.max_elem(),
            Texture::Bitmap(b) => b.texels.iter().fold(0.0f32, |m, t| m.max(t.max_elem())),
            Texture::Checkerboard { color0, color1, .. } => {
                color0.max_elem().max(color1.max_elem())
            }
            Texture::Attribute { scale, .. } => *scale,
        }
    }
}

/// Texel index `i` wrapped into `0..n`.
#[inline]
fn wrap_index(i: i64, n: usize, wrap: Wrap) -> usize {
    let n = n as i64;
    (match wrap {
        Wrap::Repeat => i.rem_euclid(n),
        Wrap::Clamp => i.clamp(0, n - 1),
        Wrap::Mirror => {
            let k = i.rem_euclid(2 * n);
            if k >= n { 2 * n - 1 - k } else { k }
        }
    }) as usize
}

impl Bitmap {
    #[inline]
    fn texel(&self, x: i64, y: i64) -> Rgb {
        let x = wrap_index(x, self.width, self.wrap);
        let y = wrap_index(y, self.height, self.wrap);
        self.texels[y * self.width + x]
    }

    /// The value at surface coordinates `uv` (before `to_uv`).
    pub fn eval(&self, uv: (f32, f32)) -> Rgb {
        let (u, v) = self.to_uv.apply(uv);
        let (w, h) = (self.width as f32, self.height as f32);
        match self.filter {
            Filter::Nearest => {
                let (x, y) = ((u * w).floor(), (v * h).floor());
                self.texel(x as i64, y as i64)
            }
            Filter::Bilinear => {
                let (px, py) = (u * w - 0.5, v * h - 0.5);
                let (x0, y0) = (px.floor(), py.floor());
                let (fx, fy) = (px - x0, py - y0);
                let (x, y) = (x0 as i64, y0 as i64);
                let top = self.texel(x, y) * (1.0 - fx) + self.texel(x + 1, y) * fx;
                let bottom = self.texel(x, y + 1) * (1.0 - fx) + self.texel(x + 1, y + 1) * fx;
                top * (1.0 - fy) + bottom * fy
            }
        }
    }
}

impl Bitmap {
    /// The gradient (d/du, d/dv) of the bilinear luminance at `uv` (before
    /// `to_uv`), as Mitsuba's `eval_1_grad` (src/textures/bitmap.cpp): zero
    /// for `nearest`; the texel-space partials times the transpose of
    /// `to_uv`'s linear part, then times the resolution per axis.
    pub fn grad1(&self, uv: (f32, f32)) -> (f32, f32) {
        if self.filter == Filter::Nearest {
            return (0.0, 0.0);
        }
        let (u, v) = self.to_uv.apply(uv);
        let (w, h) = (self.width as f32, self.height as f32);
        let (px, py) = (u * w - 0.5, v * h - 0.5);
        let (x0, y0) = (px.floor(), py.floor());
        let (fx, fy) = (px - x0, py - y0);
        let (x, y) = (x0 as i64, y0 as i64);
        let lum = |t: Rgb| 0.212671 * t.x + 0.715160 * t.y + 0.072169 * t.z;
        let f00 = lum(self.texel(x, y));
        let f10 = lum(self.texel(x + 1, y));
        let f01 = lum(self.texel(x, y + 1));
        let f11 = lum(self.texel(x + 1, y + 1));
        let dx = (1.0 - fy) * (f10 - f00) + fy * (f11 - f01);
        let dy = (1.0 - fx) * (f01 - f00) + fx * (f11 - f10);
        let m = &self.to_uv.m;
        (
            w * (m[0][0] * dx + m[1][0] * dy),
            h * (m[0][1] * dx + m[1][1] * dy),
        )
    }
}

/// The sRGB transfer curve, decoded (IEC 61966-2-1).
pub fn srgb_to_linear(v: f64) -> f64 {
    if v <= 0.04045 {
        v / 12.92
    } else {
        ((v + 0.055) / 1.055).powf(2.4)
    }
}

/// The refusal of a file that claims `w`×`h` texels, beyond [`MAX_TEXELS`].
fn too_big(path: &Path, w: u64, h: u64) -> String {
    format!(
        "{}: the image claims {w}x{h} texels, more than the {MAX_TEXELS} (2^26) a texture may have",
        path.display()
    )
}

/// Reads an image file's texels as linear RGB: PNG and JPEG (by content)
/// with the `image` crate, sRGB-decoded unless `raw`; OpenEXR (`.exr`)
/// linear. Returns (width, height, texels). The size in the header is
/// checked against [`MAX_TEXELS`] before any texel is decoded.
pub fn read_texels(path: &Path, raw: bool) -> Result<(usize, usize, Vec<Rgb>), String> {
    let is_exr = path
        .extension()
        .is_some_and(|e| e.eq_ignore_ascii_case("exr"));
    if is_exr {
        let (_, (w, h)) = crate::image::exr_shape(path)?;
        if (w as u64) * (h as u64) > MAX_TEXELS {
            return Err(too_big(path, w as u64, h as u64));
        }
        let img = crate::image::read_exr(path, Some((w, h)))?;
        let texels = img
            .data
            .chunks_exact(3)
            .map(|c| vec3(c[0], c[1], c[2]))
            .collect();
        return Ok((w, h, texels));
    }
    let open = || {
        image::ImageReader::open(path)
            .and_then(|r| r.with_guessed_format())
            .map_err(|e| format!("{}: cannot read the image: {e}", path.display()))
    };
    let (w, h) = open()?.into_dimensions().map_err(|e| {
        format!(
            "{}: not a readable PNG, JPEG or RGBE (.hdr) image: {e}",
            path.display()
        )
    })?;
    if w == 0 || h == 0 {
        return Err(format!("{}: the image is empty ({w}x{h})", path.display()));
    }
    if w as u64 * h as u64 > MAX_TEXELS {
        return Err(too_big(path, w as u64, h as u64));
    }
    let mut reader = open()?;
    let mut limits = image::Limits::default();
    limits.max_image_width = Some(w);
    limits.max_image_height = Some(h);
    limits.max_alloc = Some(MAX_TEXELS * 8 + (1 << 20));
    reader.limits(limits);
    let img = reader
        .decode()
        .map_err(|e| format!("{}: cannot decode the image: {e}", path.display()))?;
    Ok((w as usize, h as usize, decode_texels(img, raw)))
}

/// An 8- or 16-bit image's texels, linear (sRGB-decoded unless `raw`); a
/// float image's (RGBE `.hdr`) as stored, linear, as Mitsuba reads them.
fn decode_texels(img: image::DynamicImage, raw: bool) -> Vec<Rgb> {
    if let image::DynamicImage::ImageRgb32F(c) = &img {
        return c.pixels().map(|p| vec3(p.0[0], p.0[1], p.0[2])).collect();
    }
    let grey = !img.color().has_color();
    let decode = |v: f64| if raw { v } else { srgb_to_linear(v) } as f32;
    if img.color().bytes_per_pixel() / img.color().channel_count() == 1 {
        let lut: Vec<f32> = (0..256).map(|i| decode(i as f64 / 255.0)).collect();
        if grey {
            let l = img.into_luma8();
            l.pixels()
                .map(|p| Vec3::splat(lut[p.0[0] as usize]))
                .collect()
        } else {
            let c = img.into_rgb8();
            c.pixels()
                .map(|p| {
                    vec3(
                        lut[p.0[0] as usize],
                        lut[p.0[1] as usize],
                        lut[p.0[2] as usize],
                    )
                })
                .collect()
        }
    } else {
        let f = |v: u16| decode(v as f64 / 65535.0);
        if grey {
            let l = img.into_luma16();
            l.pixels().map(|p| Vec3::splat(f(p.0[0]))).collect()
        } else {
            let c = img.into_rgb16();
            c.pixels()
                .map(|p| vec3(f(p.0[0]), f(p.0[1]), f(p.0[2])))
                .collect()
        }
    }
}

#[cfg(test)]
#[path = "texture_tests.rs"]
mod tests;
