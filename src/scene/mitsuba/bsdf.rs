//! `<bsdf>` → [`Bsdf`], and Mitsuba's table of named indices of refraction.
//!
//! * `diffuse`: `reflectance` (default 0.5).
//! * `conductor`: `specular_reflectance`; `eta` and `k` as colours (`k`
//!   defaults to 1, `eta` to 0), or `material`: `none` (the default: a
//!   perfect mirror) or a name from [`CONDUCTOR_TABLE`] (Mitsuba's RGB
//!   values).
//! * `roughconductor`: as `conductor`, plus `distribution` (`beckmann`,
//!   the default, or `ggx`), `alpha` (default 0.1) or both `alpha_u` and
//!   `alpha_v`, and `sample_visible` (accepted; it only changes sampling).
//! * `dielectric`, `thindielectric`: `int_ior` (default "bk7"), `ext_ior`
//!   (default "air"), each a number or a name from [`lookup_ior`]'s table;
//!   `specular_reflectance`, `specular_transmittance`.
//! * `roughdielectric`: `distribution`, `alpha` / `alpha_u`, `alpha_v` as
//!   `roughconductor`, `int_ior` / `ext_ior` as `dielectric` (they must
//!   differ), `specular_reflectance`, `specular_transmittance`,
//!   `sample_visible` (accepted).
//! * `plastic`: `diffuse_reflectance` (0.5), `specular_reflectance` (1),
//!   `int_ior` (default "polypropylene"), `ext_ior` ("air"), `nonlinear`
//!   (false). `roughplastic`: the same plus `distribution` and one
//!   isotropic `alpha` (default 0.1), `sample_visible` (accepted).
//! * `twosided`: one nested BSDF (not a dielectric), used on both sides.
//! * `blendbsdf`, `mask`: see `bsdf_compose.rs`.
//!
//! `reflectance`, `diffuse_reflectance`, `specular_reflectance` and
//! `specular_transmittance` may be textures (`texture.rs`), and so may
//! roughconductor's and roughdielectric's roughness (Mitsuba's
//! `get_unbounded_texture`, read as `eval_1`).
//! * `normalmap`, `bumpmap`: see `bsdf_normal.rs`.
//!
//! The other BSDFs (principled, measured, polarizing ones) are errors
//! naming them.

use roxmltree::Node;

use super::conductor_table::CONDUCTOR_TABLE;
use super::props::{Element, Value};
use super::{Loader, SceneError};
use crate::math::Vec3;
use crate::scene::{Bsdf, BsdfKind, MicrofacetDistribution, Rgb, Texture};
use std::sync::Arc;

const SUPPORTED_BSDFS: &str = "diffuse, conductor, roughconductor, dielectric, thindielectric, roughdielectric, plastic, roughplastic, twosided, blendbsdf, mask, null, normalmap, bumpmap";
/// Mitsuba 3 BSDFs this renderer does not draw yet, with what they are.
const UNSUPPORTED_BSDFS: &[(&str, &str)] = &[
    ("principled", "the principled BSDF"),
    ("principledthin", "the thin principled BSDF"),
    ("hair", "a hair BSDF"),
    ("measured", "a measured BSDF"),
    ("measured_polarized", "a measured polarized BSDF"),
    ("pplastic", "a polarized plastic"),
    ("polarizer", "a polarizer"),
    ("retarder", "a retarder"),
    ("circular", "a circular polarizer"),
];

/// Named indices of refraction, from Mitsuba 3's include/mitsuba/render/ior.h
/// (Hecht, Optics; 0–20 °C at ~589 nm).
const IOR_TABLE: &[(&str, f64)] = &[
    ("vacuum", 1.0),
    ("helium", 1.000036),
    ("hydrogen", 1.000132),
    ("air", 1.000277),
    ("carbon dioxide", 1.00045),
    ("water", 1.3330),
    ("acetone", 1.36),
    ("ethanol", 1.361),
    ("carbon tetrachloride", 1.461),
    ("glycerol", 1.4729),
    ("benzene", 1.501),
    ("silicone oil", 1.52045),
    ("bromine", 1.661),
    ("water ice", 1.31),
    ("fused quartz", 1.458),
    ("pyrex", 1.470),
    ("acrylic glass", 1.49),
    ("polypropylene", 1.49),
    ("bk7", 1.5046),
    ("sodium chloride", 1.544),
    ("amber", 1.55),
    ("pet", 1.5750),
    ("diamond", 2.419),
];

/// Looks up a named IOR (case-insensitive), as Mitsuba's `lookup_ior`.
pub fn lookup_ior(name: &str) -> Option<f64> {
    let lower = name.trim().to_lowercase();
    IOR_TABLE.iter().find(|(n, _)| *n == lower).map(|&(_, v)| v)
}

impl<'a> Loader<'a> {
    pub(super) fn bsdf(&mut self, node: Node<'a, 'a>) -> Result<Bsdf, SceneError> {
        let ty = self.required_attr(node, "type")?;
        if let Some((_, what)) = UNSUPPORTED_BSDFS.iter().find(|(t, _)| *t == ty) {
            return self.fail(
                node,
                format!("unsupported BSDF type '{ty}' (supported: {SUPPORTED_BSDFS}); {what} is not supported yet"),
            );
        }
        if ![
            "diffuse",
            "conductor",
            "roughconductor",
            "dielectric",
            "thindielectric",
            "roughdielectric",
            "plastic",
            "roughplastic",
            "twosided",
            "blendbsdf",
            "mask",
            "null",
            "normalmap",
            "bumpmap",
        ]
        .contains(&ty.as_str())
        {
            return self.fail(
                node,
                format!("unknown BSDF type '{ty}' (supported: {SUPPORTED_BSDFS})"),
            );
        }
        let el = self.element(node)?;
        if ty == "normalmap" || ty == "bumpmap" {
            return self.normal_perturbed(&el, &ty);
        }
        if !["twosided", "blendbsdf", "mask"].contains(&ty.as_str())
            && let Some(c) = el.nested.first()
        {
            return self.fail(*c, format!("a '{ty}' BSDF has no nested objects"));
        }
        let kind = match ty.as_str() {
            "diffuse" => {
                let reflectance = el.get_texture("reflectance", 0.5, true)?;
                el.reject_unused("reflectance")?;
                BsdfKind::Diffuse { reflectance }
            }
            "conductor" => conductor(&el)?,
            "roughconductor" => rough_conductor(&el)?,
            "dielectric" | "thindielectric" => dielectric(&el, &ty)?,
            "roughdielectric" => rough_dielectric(&el)?,
            "plastic" | "roughplastic" => plastic(&el, &ty)?,
            "blendbsdf" => self.blend_bsdf(&el)?,
            "mask" => self.mask_bsdf(&el)?,
            // A medium's boundary: light passes unchanged (src/bsdfs/null.cpp).
            "null" => {
                el.reject_unused("no properties")?;
                BsdfKind::Null
            }
            _ => return self.twosided(&el),
        };
        Ok(Bsdf {
            kind,
            two_sided: false,
            perturb: None,
        })
    }

    fn twosided(&mut self, el: &Element<'a>) -> Result<Bsdf, SceneError> {
        el.reject_unused("one nested BSDF")?;
        let inner = match el.nested.as_slice() {
            [] => return self.fail(el.node, "a twosided BSDF needs one nested BSDF"),
            [one] => *one,
            [_, second, ..] => {
                return self.fail(*second, "different front and back BSDFs are not supported");
            }
        };
        let inner = self.resolve(inner)?;
        if inner.tag_name().name() != "bsdf" {
            return self.fail(inner, "a twosided BSDF can only contain a BSDF");
        }
        let b = self.nested(inner, Self::bsdf)?;
        if b.kind.transmits() {
            // Mitsuba (src/bsdfs/twosided.cpp): "Only materials without
            // a transmission component can be nested!" (a mask's null
            // interaction counts as one); put twosided inside the mask.
            return self.fail(
                el.node,
                "twosided cannot wrap a dielectric or a mask, or a blend of one (it transmits; Mitsuba rejects it too)",
            );
        }
        Ok(Bsdf {
            two_sided: true,
            ..b
        })
    }
}

/// `material`, `eta`, `k` (shared by `conductor` and `roughconductor`):
/// `None` for Mitsuba's `material="none"` without eta/k (a perfect mirror).
fn conductor_ior(el: &Element) -> Result<Option<(Rgb, Rgb)>, SceneError> {
    let material = el.get_string("material")?;
    let has_eta_k = el.has("eta") || el.has("k");
    // Mitsuba (src/bsdfs/conductor.cpp): material defaults to
    // "none"; then eta defaults to 0 and k to 1, a perfect mirror.
    match material.as_deref() {
        None | Some("none") => {}
        Some(m) if has_eta_k => {
            return el.fail_at_property(
                "material",
                format!("give either material '{m}' or eta/k, not both"),
            );
        }
        Some(m) => {
            return match CONDUCTOR_TABLE.iter().find(|(n, ..)| *n == m) {
                Some(&(_, eta, k)) => Ok(Some((
                    crate::math::vec3(eta[0], eta[1], eta[2]),
                    crate::math::vec3(k[0], k[1], k[2]),
                ))),
                None => {
                    let names: Vec<&str> = CONDUCTOR_TABLE.iter().map(|(n, ..)| *n).collect();
                    el.fail_at_property(
                        "material",
                        format!(
                            "unknown conductor material '{m}' (named ones here: none, {}); give eta and k as <rgb>",
                            names.join(", ")
                        ),
                    )
                }
            };
        }
    }
    Ok(if has_eta_k {
        Some((
            el.get_unbounded_rgb("eta", 0.0)?,
            el.get_unbounded_rgb("k", 1.0)?,
        ))
    } else {
        None
    })
}

fn conductor(el: &Element) -> Result<BsdfKind, SceneError> {
    let specular_reflectance = el.get_texture("specular_reflectance", 1.0, true)?;
    let eta_k = conductor_ior(el)?;
    el.reject_unused("material, eta, k, specular_reflectance")?;
    Ok(BsdfKind::Conductor {
        specular_reflectance,
        eta_k,
    })
}

fn rough_conductor(el: &Element) -> Result<BsdfKind, SceneError> {
    let specular_reflectance = el.get_texture("specular_reflectance", 1.0, true)?;
    let eta_k = conductor_ior(el)?;
    let (distribution, (alpha_u, alpha_v, alpha_texture)) = microfacet_params(el, true)?;
    // Only how directions are sampled; the image's expectation is the same.
    el.get_bool("sample_visible")?;
    el.reject_unused(
        "distribution, alpha, alpha_u, alpha_v, sample_visible, material, eta, k, specular_reflectance",
    )?;
    Ok(BsdfKind::RoughConductor {
        distribution,
        alpha_u,
        alpha_v,
        alpha_texture,
        specular_reflectance,
        eta_k,
    })
}

/// A rough BSDF's roughness: `alpha_u`, `alpha_v`, and their textures
/// when either is given as one (then the numbers are unused).
type Roughness = (f32, f32, Option<Arc<[Texture; 2]>>);

/// `distribution`, `alpha` or `alpha_u`/`alpha_v` (Mitsuba's defaults:
/// beckmann, 0.1), shared by the rough BSDFs; `textured`: the roughness
/// may be a texture (roughconductor and roughdielectric take
/// `get_unbounded_texture`, roughplastic a plain number).
fn microfacet_params(
    el: &Element,
    textured: bool,
) -> Result<(MicrofacetDistribution, Roughness), SceneError> {
    // Mitsuba (include/mitsuba/render/microfacet.h, MicrofacetDistribution
    // from properties): "beckmann" by default; alpha, or alpha_u and alpha_v.
    let distribution = match el.get_string("distribution")?.as_deref() {
        None | Some("beckmann") => MicrofacetDistribution::Beckmann,
        Some("ggx") => MicrofacetDistribution::Ggx,
        Some(d) => {
            return el.fail_at_property(
                "distribution",
                format!("unknown microfacet distribution '{d}' (beckmann or ggx)"),
            );
        }
    };
    let texture = |name: &str| {
        if textured {
            el.get_float_texture(name)
        } else {
            None
        }
    };
    let (ta, tu, tv) = (texture("alpha"), texture("alpha_u"), texture("alpha_v"));
    let number = |name: &str, t: &Option<Texture>| match t {
        Some(_) => Ok(Some(f64::NAN)),
        None => el.get_float(name),
    };
    let alpha = number("alpha", &ta)?;
    let (au, av) = (number("alpha_u", &tu)?, number("alpha_v", &tv)?);
    let (alpha_u, alpha_v) = match (alpha, au, av) {
        (Some(_), Some(_), _) | (Some(_), _, Some(_)) => {
            return el.fail_at_property(
                "alpha",
                "give either 'alpha' or 'alpha_u'/'alpha_v', not both",
            );
        }
        (Some(a), None, None) => (a, a),
        (None, Some(u), Some(v)) => (u, v),
        (None, Some(_), None) | (None, None, Some(_)) => {
            let given = if au.is_some() { "alpha_u" } else { "alpha_v" };
            return el
                .fail_at_property(given, "give both 'alpha_u' and 'alpha_v' (or one 'alpha')");
        }
        (None, None, None) => (0.1, 0.1),
    };
    let names = if alpha.is_some() {
        ["alpha", "alpha"]
    } else {
        ["alpha_u", "alpha_v"]
    };
    for (name, a) in names.into_iter().zip([alpha_u, alpha_v]) {
        // (NaN stands for a texture here, checked when it is evaluated.)
        if !(a.is_nan() || a > 0.0 && a.is_finite()) {
            return el.fail_at_property(name, format!("'{name}' must be positive, not {a}"));
        }
    }
    let textures = match (ta, tu, tv) {
        (Some(a), _, _) => Some([a.clone(), a]),
        (None, None, None) => None,
        (None, u, v) => {
            let or_const = |t: Option<Texture>, a: f64| t.unwrap_or(Vec3::splat(a as f32).into());
            Some([or_const(u, alpha_u), or_const(v, alpha_v)])
        }
    };
    let (alpha_u, alpha_v) = if textures.is_some() {
        (0.0, 0.0)
    } else {
        (alpha_u as f32, alpha_v as f32)
    };
    Ok((distribution, (alpha_u, alpha_v, textures.map(Arc::new))))
}

/// `roughdielectric`: Mitsuba's defaults int_ior "bk7", ext_ior "air";
/// the indices must differ (Mitsuba refuses equal ones).
fn rough_dielectric(el: &Element) -> Result<BsdfKind, SceneError> {
    let (distribution, (alpha_u, alpha_v, alpha_texture)) = microfacet_params(el, true)?;
    let eta = ior_ratio(el, "bk7", true)?;
    let specular_reflectance = el.get_texture("specular_reflectance", 1.0, true)?;
    let specular_transmittance = el.get_texture("specular_transmittance", 1.0, true)?;
    // Only how directions are sampled (GGX here always samples visible normals).
    el.get_bool("sample_visible")?;
    el.reject_unused(
        "distribution, alpha, alpha_u, alpha_v, sample_visible, int_ior, ext_ior, specular_reflectance, specular_transmittance",
    )?;
    Ok(BsdfKind::RoughDielectric {
        distribution,
        alpha_u,
        alpha_v,
        alpha_texture,
        eta,
        specular_reflectance,
        specular_transmittance,
    })
}

/// `int_ior / ext_ior` (ext_ior defaults to "air"); `differ`: refuse equal
/// indices, as Mitsuba's rough dielectric and rough plastic do.
fn ior_ratio(el: &Element, int_default: &str, differ: bool) -> Result<f32, SceneError> {
    let int_ior = ior(el, "int_ior", int_default)?;
    let ext_ior = ior(el, "ext_ior", "air")?;
    if differ && int_ior == ext_ior {
        return el.fail(
            el.node,
            format!("int_ior and ext_ior must differ (both are {int_ior})"),
        );
    }
    Ok((int_ior / ext_ior) as f32)
}

/// `plastic`, or (`ty` "roughplastic") `roughplastic`: Mitsuba's defaults
/// diffuse_reflectance 0.5, specular_reflectance 1, int_ior
/// "polypropylene", ext_ior "air", nonlinear false; roughplastic also
/// distribution (beckmann) and an isotropic alpha (0.1).
fn plastic(el: &Element, ty: &str) -> Result<BsdfKind, SceneError> {
    let rough = ty == "roughplastic";
    let eta = ior_ratio(el, "polypropylene", rough)?;
    let diffuse_reflectance = el.get_texture("diffuse_reflectance", 0.5, true)?;
    let specular_reflectance = el.get_texture("specular_reflectance", 1.0, true)?;
    let nonlinear = el.get_bool("nonlinear")?.unwrap_or(false);
    if !rough {
        el.reject_unused("diffuse_reflectance, specular_reflectance, int_ior, ext_ior, nonlinear")?;
        return Ok(BsdfKind::Plastic {
            diffuse_reflectance,
            specular_reflectance,
            eta,
            nonlinear,
        });
    }
    let (distribution, (alpha_u, alpha_v, _)) = microfacet_params(el, false)?;
    if alpha_u != alpha_v {
        // Mitsuba (src/bsdfs/roughplastic.cpp) throws the same.
        return el.fail_at_property(
            "alpha_u",
            "roughplastic does not support anisotropic roughness (give one 'alpha')",
        );
    }
    el.get_bool("sample_visible")?;
    el.reject_unused(
        "distribution, alpha, sample_visible, diffuse_reflectance, specular_reflectance, int_ior, ext_ior, nonlinear",
    )?;
    Ok(BsdfKind::RoughPlastic {
        distribution,
        alpha: alpha_u,
        diffuse_reflectance,
        specular_reflectance,
        eta,
        nonlinear,
    })
}

/// `dielectric` or (`ty` "thindielectric") `thindielectric`.
fn dielectric(el: &Element, ty: &str) -> Result<BsdfKind, SceneError> {
    // Mitsuba (src/bsdfs/dielectric.cpp): int_ior "bk7", ext_ior "air".
    let int_ior = ior(el, "int_ior", "bk7")?;
    let ext_ior = ior(el, "ext_ior", "air")?;
    let specular_reflectance = el.get_texture("specular_reflectance", 1.0, true)?;
    let specular_transmittance = el.get_texture("specular_transmittance", 1.0, true)?;
    el.reject_unused("int_ior, ext_ior, specular_reflectance, specular_transmittance")?;
    let eta = (int_ior / ext_ior) as f32;
    Ok(if ty == "dielectric" {
        BsdfKind::Dielectric {
            eta,
            specular_reflectance,
            specular_transmittance,
        }
    } else {
        BsdfKind::ThinDielectric {
            eta,
            specular_reflectance,
            specular_transmittance,
        }
    })
}

/// An index of refraction: a number or a name from Mitsuba's table.
fn ior(el: &Element, name: &str, default: &str) -> Result<f64, SceneError> {
    let (v, node) = match el.query(name) {
        None => (
            lookup_ior(default).expect("default IOR is in the table"),
            el.node,
        ),
        Some(p) => {
            let v = match &p.value {
                Value::Float(v) => *v,
                Value::Int(v) => *v as f64,
                Value::Str(s) => match lookup_ior(s).or_else(|| s.trim().parse::<f64>().ok()) {
                    Some(v) => v,
                    None => {
                        let names: Vec<&str> = IOR_TABLE.iter().map(|(n, _)| *n).collect();
                        return el.fail(
                            p.node,
                            format!("unknown IOR '{s}' (named ones: {})", names.join(", ")),
                        );
                    }
                },
                _ => return Err(el.type_mismatch(p, "a number or an IOR name")),
            };
            (v, p.node)
        }
    };
    if !(v > 0.0 && v.is_finite()) {
        return el.fail(node, format!("'{name}' must be positive, not {v}"));
    }
    Ok(v)
}

#[cfg(test)]
#[path = "bsdf_tests.rs"]
mod tests;
