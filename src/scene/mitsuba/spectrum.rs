//! `<spectrum>` properties as Mitsuba 3's RGB variants read them, and
//! their conversion to RGB.
//!
//! Mitsuba 3.9.1 (`src/core/parser.cpp`, `Properties::Spectrum` in
//! `src/core/properties.cpp`, `get_texture_impl` there, and
//! `spectrum_list_to_srgb` in `src/core/spectrum.cpp`):
//! * `<spectrum value="v"/>` (one number, no colon) is a uniform spectrum;
//!   `value="400:0.1, 500:0.3"` is wavelength:value pairs (nm; at least two,
//!   wavelengths strictly increasing); `filename="x.spd"` reads such pairs
//!   from a file, one "wavelength value" per line, lines starting with `#`
//!   (or empty) skipped. The file name goes through the scene's file
//!   resolver like every other.
//! * In RGB variants pairs are integrated against the CIE 1931 curves at
//!   1000 wavelengths from 360 to 830 nm (linear interpolation between the
//!   pairs, zero outside them), XYZ is taken to linear sRGB, and then:
//!   a reflectance (`get_texture`) is weighted by D65 and clamped to [0, 1];
//!   an unbounded parameter (`get_unbounded_texture`: a conductor's `eta`
//!   and `k`) is weighted by D65 and clamped below at 0; an emitter's
//!   (`get_emissive_texture`) has no D65 weight and is clamped below at 0.
//!   See [`Role`].
//! * A uniform spectrum is its value, gray, except for an emitter, which
//!   gets `value * xyz_to_srgb(1, 1, 1)`: what a flat spectrum looks like
//!   under sRGB's D65 white point, slightly purple.
//! * `<spectrum type="blackbody">` (`temperature`, `wavelength_min`,
//!   `wavelength_max`; `src/spectra/blackbody.cpp`) loads in RGB variants
//!   but throws "Not implemented for non-spectral modes" when rendered; it
//!   is refused here, with the `<rgb>` that the same integration (emitter
//!   role) gives for it in the message. Other spectrum plugins are refused.
//!
//! Mitsuba warns when it clamps an out-of-gamut colour; this loader clamps
//! the same way without a warning.

use std::io::Read;
use std::path::Path;

use roxmltree::Node;

use super::cie_tables::{
    CIE_D65_NORMALIZATION, CIE_MAX, CIE_MIN, CIE_SAMPLES, CIE_X, CIE_Y, CIE_Y_NORMALIZATION, CIE_Z,
    D65, XYZ_TO_SRGB,
};
use super::props::Value;
use super::{Loader, SceneError};

/// A `.spd` file larger than this is refused before it is read.
pub(super) const MAX_SPD_BYTES: u64 = 4 << 20;
/// Pairs a spectrum may have (in a file or a `value`).
pub(super) const MAX_SPECTRUM_PAIRS: usize = 100_000;

/// A `<spectrum>` property's value.
#[derive(Clone, Debug, PartialEq)]
pub(super) enum Spectrum {
    /// One value, flat over all wavelengths.
    Uniform(f64),
    /// Wavelength:value pairs, wavelengths (nm) strictly increasing.
    Sampled {
        wavelengths: Vec<f64>,
        values: Vec<f64>,
    },
}

/// How a parameter turns a spectrum into RGB (Mitsuba's `get_texture`,
/// `get_unbounded_texture`, `get_emissive_texture`).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(super) enum Role {
    /// Albedos: D65-weighted, clamped to [0, 1].
    Reflectance,
    /// A conductor's `eta` and `k`: D65-weighted, clamped below at 0.
    Unbounded,
    /// Emitters' radiance, intensity, irradiance: no D65, clamped below at 0.
    Emission,
}

impl Spectrum {
    /// The RGB colour Mitsuba's RGB variants use for this spectrum in `role`.
    pub(super) fn to_rgb(&self, role: Role) -> [f64; 3] {
        match self {
            Spectrum::Uniform(v) if role == Role::Emission => {
                // properties.cpp: const_value * xyz_to_srgb(Color3f(1.0)),
                // the product in single precision.
                XYZ_TO_SRGB.map(|r| (r[0] + r[1] + r[2]) as f64 * v)
            }
            Spectrum::Uniform(v) => [*v; 3],
            Spectrum::Sampled {
                wavelengths,
                values,
            } => {
                let d65 = role != Role::Emission;
                list_to_srgb(wavelengths, values, role == Role::Reflectance, d65)
            }
        }
    }
}

/// Linear interpolation of a 95-sample table at wavelength `w` (nm), zero
/// outside [360, 830]: Mitsuba's `cie1931_xyz`, `cie_d65` in double.
fn table_at(table: &[f32; CIE_SAMPLES], w: f64) -> f64 {
    if !(CIE_MIN..=CIE_MAX).contains(&w) {
        return 0.0;
    }
    let t = (w - CIE_MIN) * ((CIE_SAMPLES - 1) as f64 / (CIE_MAX - CIE_MIN));
    let i0 = (t as usize).min(CIE_SAMPLES - 2);
    let w1 = t - i0 as f64;
    let w0 = 1.0 - w1;
    w0.mul_add(table[i0] as f64, w1 * table[i0 + 1] as f64)
}

/// `xyz_to_srgb` with the matrix's single-precision entries in double.
fn xyz_to_srgb(xyz: [f64; 3]) -> [f64; 3] {
    XYZ_TO_SRGB.map(|r| r[0] as f64 * xyz[0] + r[1] as f64 * xyz[1] + r[2] as f64 * xyz[2])
}

/// Mitsuba's `spectrum_list_to_srgb<double>` (src/core/spectrum.cpp): the
/// pairs integrated against CIE 1931 (times D65 if `d65`) at 1000 points,
/// to linear sRGB, clamped to [0, 1] if `bounded`, else below at 0.
pub(super) fn list_to_srgb(
    wavelengths: &[f64],
    values: &[f64],
    bounded: bool,
    d65: bool,
) -> [f64; 3] {
    const STEPS: usize = 1000;
    let (first, last) = (wavelengths[0], wavelengths[wavelengths.len() - 1]);
    let mut xyz = [0.0f64; 3];
    for i in 0..STEPS {
        let w = CIE_MIN + (i as f64 / (STEPS - 1) as f64) * (CIE_MAX - CIE_MIN);
        if w < first || w > last {
            continue;
        }
        // math::find_interval: the last index with wavelengths[idx] <= w,
        // within [0, n - 2].
        let idx = wavelengths
            .partition_point(|&x| x <= w)
            .saturating_sub(1)
            .min(wavelengths.len() - 2);
        let (w0, w1) = (wavelengths[idx], wavelengths[idx + 1]);
        let (v0, v1) = (values[idx], values[idx + 1]);
        let v = ((w - w1) * v0 + (w0 - w) * v1) / (w0 - w1);
        let weight = if d65 {
            table_at(&D65, w) * CIE_D65_NORMALIZATION
        } else {
            1.0
        };
        for (c, table) in [&CIE_X, &CIE_Y, &CIE_Z].into_iter().enumerate() {
            xyz[c] += table_at(table, w) * v * weight;
        }
    }
    let scale = (CIE_MAX - CIE_MIN) * CIE_Y_NORMALIZATION / STEPS as f64;
    let rgb = xyz_to_srgb(xyz.map(|c| c * scale));
    if bounded {
        rgb.map(|c| c.clamp(0.0, 1.0))
    } else {
        rgb.map(|c| c.max(0.0))
    }
}

/// Checks pairs as `Properties::Spectrum` does: at least two, the same
/// number of each, wavelengths strictly increasing.
fn sampled(wavelengths: Vec<f64>, values: Vec<f64>) -> Result<Spectrum, String> {
    if wavelengths.len() < 2 {
        return Err(format!(
            "a spectrum needs at least two wavelength:value pairs, not {}",
            wavelengths.len()
        ));
    }
    if let Some(k) = (1..wavelengths.len()).find(|&k| wavelengths[k] <= wavelengths[k - 1]) {
        return Err(format!(
            "wavelengths must increase: {} nm follows {} nm (pair {})",
            wavelengths[k],
            wavelengths[k - 1],
            k + 1
        ));
    }
    Ok(Spectrum::Sampled {
        wavelengths,
        values,
    })
}

/// A finite number in single-precision range.
fn number(s: &str) -> Option<f64> {
    let s = s.strip_prefix('+').unwrap_or(s);
    s.parse::<f64>()
        .ok()
        .filter(|v| v.is_finite() && v.abs() <= f32::MAX as f64)
}

/// A `value` attribute: one number (uniform) or wavelength:value pairs
/// separated by commas or spaces.
pub(super) fn parse_value(s: &str) -> Result<Spectrum, String> {
    let tokens: Vec<&str> = s
        .split(|c: char| c == ',' || c.is_whitespace())
        .filter(|t| !t.is_empty())
        .collect();
    if let [one] = tokens.as_slice()
        && !one.contains(':')
    {
        return number(one)
            .map(Spectrum::Uniform)
            .ok_or_else(|| format!("'{one}' is not a finite number"));
    }
    if tokens.len() > MAX_SPECTRUM_PAIRS {
        return Err(format!(
            "a spectrum may have at most {MAX_SPECTRUM_PAIRS} pairs, not {}",
            tokens.len()
        ));
    }
    let (mut wl, mut vals) = (Vec::new(), Vec::new());
    for t in tokens {
        let pair = t
            .split_once(':')
            .and_then(|(a, b)| Some((number(a)?, number(b)?)));
        let Some((w, v)) = pair else {
            return Err(format!(
                "'{t}' is not a wavelength:value pair (write e.g. value=\"400:0.1, 500:0.3\")"
            ));
        };
        wl.push(w);
        vals.push(v);
    }
    sampled(wl, vals)
}

/// Reads a `.spd` file of "wavelength value" lines (`#` comments), as
/// `Properties::Spectrum(const fs::path &)` does; messages give the line.
/// A third field that is not a comment is an error (Mitsuba ignores it).
pub(super) fn read_spd(path: &Path) -> Result<Spectrum, String> {
    let file = std::fs::File::open(path).map_err(|e| format!("cannot open: {e}"))?;
    let len = file
        .metadata()
        .map_err(|e| format!("cannot read: {e}"))?
        .len();
    if len > MAX_SPD_BYTES {
        return Err(format!(
            "the file has {len} bytes, more than the {MAX_SPD_BYTES} a spectrum file may have"
        ));
    }
    let mut text = String::new();
    file.take(MAX_SPD_BYTES + 1)
        .read_to_string(&mut text)
        .map_err(|e| format!("cannot read as UTF-8 text: {e}"))?;
    let (mut wl, mut vals) = (Vec::new(), Vec::new());
    for (k, line) in text.lines().enumerate() {
        let line_no = k + 1;
        let data = line.split('#').next().unwrap_or("");
        let fields: Vec<&str> = data.split_whitespace().collect();
        match fields.as_slice() {
            [] => continue,
            [w, v] => match (number(w), number(v)) {
                (Some(w), Some(v)) => {
                    wl.push(w);
                    vals.push(v);
                }
                _ => {
                    return Err(format!(
                        "line {line_no}: \"{}\" is not two numbers (wavelength in nm, value)",
                        line.trim()
                    ));
                }
            },
            _ => {
                return Err(format!(
                    "line {line_no}: \"{}\" must hold two numbers, wavelength (nm) and value",
                    line.trim()
                ));
            }
        }
        if wl.len() > MAX_SPECTRUM_PAIRS {
            return Err(format!(
                "more than {MAX_SPECTRUM_PAIRS} wavelength/value lines"
            ));
        }
    }
    sampled(wl, vals).map_err(|e| format!("{e} in the file"))
}

/// Planck's law as Mitsuba's `blackbody` evaluates it (W m^-2 sr^-1 nm^-1
/// at `lambda_nm`, src/spectra/blackbody.cpp), zero outside [min, max].
pub(super) fn blackbody(temperature: f64, lambda_nm: f64, range: [f64; 2]) -> f64 {
    // The plugin's constants, in single precision as it keeps them.
    let c = 2.997_924_58e8_f64 as f32 as f64;
    let h = 6.626_070_04e-34_f64 as f32 as f64;
    let k = 1.380_648_52e-23_f64 as f32 as f64;
    let (c0, c1) = (2.0 * h * c * c, h * c / k);
    if lambda_nm < range[0] || lambda_nm > range[1] {
        return 0.0;
    }
    let l = lambda_nm * 1e-9;
    1e-9 * c0 / (l.powi(5) * ((c1 / (l * temperature)).exp() - 1.0))
}

/// The RGB a blackbody integrates to with the emitter role of
/// [`list_to_srgb`]: Planck's law at each of its 1000 wavelengths.
pub(super) fn blackbody_rgb(temperature: f64, range: [f64; 2]) -> [f64; 3] {
    let n = 1000;
    let wl: Vec<f64> = (0..n)
        .map(|i| CIE_MIN + (i as f64 / (n - 1) as f64) * (CIE_MAX - CIE_MIN))
        .collect();
    let vals: Vec<f64> = wl
        .iter()
        .map(|&w| blackbody(temperature, w, range))
        .collect();
    list_to_srgb(&wl, &vals, false, false)
}

impl<'a> Loader<'a> {
    /// A `<spectrum>` property element's value (name and attributes
    /// already checked): `value` or `filename`, not both.
    pub(super) fn spectrum_value(&self, node: Node<'a, 'a>) -> Result<Value, SceneError> {
        let value = self.attr(node, "value")?;
        let filename = self.attr(node, "filename")?;
        let spectrum = match (value, filename) {
            (Some(v), None) => parse_value(&v).map_err(|e| self.err(node, e))?,
            (None, Some(f)) => {
                let path = self.resolver.resolve(&f);
                if !path.is_file() {
                    return self.fail(
                        node,
                        format!(
                            "spectrum file '{f}' not found or not a regular file (looked for {})",
                            path.display()
                        ),
                    );
                }
                read_spd(&path).map_err(|e| self.err(node, format!("spectrum file '{f}': {e}")))?
            }
            _ => {
                return self.fail(
                    node,
                    "a <spectrum> needs either 'value' or 'filename' (not both)",
                );
            }
        };
        Ok(Value::Spectrum(spectrum))
    }

    /// `<spectrum type="...">`: refused, a blackbody with the `<rgb>` to
    /// give instead.
    pub(super) fn spectrum_plugin(&self, node: Node<'a, 'a>) -> Result<Value, SceneError> {
        let ty = self.required_attr(node, "type")?;
        if ty != "blackbody" {
            return self.fail(
                node,
                format!(
                    "spectrum plugin '{ty}' is not supported; give the colour as <rgb>, or as <spectrum value=\"...\"/> (a number or wavelength:value pairs) or <spectrum filename=\"x.spd\"/>"
                ),
            );
        }
        let el = self.element(node)?;
        let Some(temperature) = el.get_float("temperature")? else {
            return self.fail(node, "missing property 'temperature' (in kelvin)");
        };
        let min = el.get_float("wavelength_min")?.unwrap_or(CIE_MIN);
        let max = el.get_float("wavelength_max")?.unwrap_or(CIE_MAX);
        el.reject_unused("temperature, wavelength_min, wavelength_max")?;
        if temperature <= 0.0 {
            return el.fail_at_property(
                "temperature",
                format!("'temperature' must be positive (kelvin), not {temperature}"),
            );
        }
        if min >= max {
            return self.fail(
                node,
                format!("wavelength_min ({min}) must be below wavelength_max ({max})"),
            );
        }
        let [r, g, b] = blackbody_rgb(temperature, [min, max]);
        let name = node.attribute("name").unwrap_or("radiance");
        self.fail(
            node,
            format!(
                "Mitsuba 3's RGB variants cannot render a blackbody spectrum (src/spectra/blackbody.cpp: \"Not implemented for non-spectral modes\"); give the colour as <rgb name=\"{name}\" value=\"{r:.4e}, {g:.4e}, {b:.4e}\"/>, the blackbody's {temperature} K spectrum integrated as Mitsuba integrates an emitter's wavelength:value pairs"
            ),
        )
    }
}

#[cfg(test)]
#[path = "spectrum_tests.rs"]
mod tests;
