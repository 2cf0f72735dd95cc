//! The interaction at a surface hit: which lobe of the BSDF a path takes,
//! whether an eye path stops there for the estimate (diffuse and gathered
//! glossy lobes, [`super::lobe`]) and the sampled continuation otherwise.
//! Eye paths carry radiance (refraction scales them by η²), photons carry
//! flux ([`Transport`]).

use super::bsdf::{
    Transport, fresnel_conductor, fresnel_dielectric, reflect, refract, thin_reflectance,
};
use super::compose::{Choice, choose};
use super::lobe::{Frame, Lobe};
use super::microfacet::{Microfacet, RoughConductor};
use super::plastic::Plastic;
use super::rough_dielectric::RoughDielectric;
use super::rough_plastic::Colours;
use super::sampling::Random;
use super::world::{SurfacePoint, World};
use crate::math::Vec3;
use crate::scene::{BsdfKind, Lookup, Rgb, Texture, luminance};
use std::sync::Arc;

/// What a path does at a hit.
pub(super) enum Scatter<'w> {
    /// A non-delta (diffuse) surface, with its albedo and the geometric
    /// normal on the side of the incoming direction.
    Diffuse {
        albedo: Rgb,
        n: Vec3,
    },
    /// A glossy lobe rough enough to gather ([`super::lobe`]): eye paths
    /// stop here with their weight times `scale`, photons deposit and go on
    /// by sampling it. `n` as for `Diffuse`.
    Glossy {
        lobe: Lobe<'w>,
        frame: Frame,
        n: Vec3,
        scale: f32,
    },
    /// A sampled delta lobe, or a sampled direction of a glossy lobe
    /// (`weight` = f cos θ / pdf).
    Specular {
        dir: Vec3,
        weight: Rgb,
    },
    Absorbed,
}

/// The geometry of a hit as a path arriving from `wi` sees it.
struct Side {
    wi: Vec3,
    /// The geometric normal on `wi`'s side.
    ng: Vec3,
    /// The shading normal on the same side.
    ns: Vec3,
}

impl Side {
    /// A sampled delta direction, refused if shading normals would send it
    /// through the wrong side of the surface.
    fn specular(&self, dir: Vec3, weight: Rgb, crosses: bool) -> Scatter<'static> {
        if (dir.dot(self.ng) < 0.0) != crosses {
            Scatter::Absorbed
        } else {
            Scatter::Specular { dir, weight }
        }
    }

    /// A smooth `conductor`: the mirror direction, weighted by the
    /// conductor's Fresnel term (`eta_k`, none = a perfect mirror).
    #[inline]
    fn mirror(&self, reflectance: Rgb, eta_k: Option<(Rgb, Rgb)>) -> Scatter<'static> {
        let f = match eta_k {
            Some((eta, k)) => fresnel_conductor(self.wi.dot(self.ns).clamp(1e-6, 1.0), eta, k),
            None => Vec3::ONE,
        };
        self.specular(reflect(self.wi, self.ns), reflectance.mul_elem(f), false)
    }

    /// A `thindielectric` (`textures` = its reflectance and transmittance):
    /// reflection with the slab's total reflectance, else straight through.
    #[inline]
    fn thin_dielectric(
        &self,
        eta: f32,
        [reflectance, transmittance]: [&Texture; 2],
        uv: Lookup,
        rng: &mut impl Random,
    ) -> Scatter<'static> {
        if rng.f32() < thin_reflectance(self.wi.dot(self.ns), eta) {
            self.specular(reflect(self.wi, self.ns), reflectance.eval(uv), false)
        } else {
            self.specular(-self.wi, transmittance.eval(uv), true)
        }
    }
}

/// The interaction at `sp` for a path arriving from direction `wi`
/// (pointing away from the surface). BSDFs other than dielectrics are
/// black from the back unless two-sided, as in Mitsuba. A blend or mask
/// first chooses one of its BSDFs ([`super::compose`]).
pub(super) fn scatter<'w>(
    world: &'w World,
    sp: &SurfacePoint,
    wi: Vec3,
    rng: &mut impl Random,
    mode: Transport,
) -> Scatter<'w> {
    let mut bsdf = &world.shapes[sp.shape as usize].bsdf;
    let mut two_sided = bsdf.two_sided;
    if bsdf.kind.is_composite() {
        match choose(bsdf, sp.uv, rng) {
            Choice::Leaf {
                bsdf: b,
                two_sided: t,
            } => (bsdf, two_sided) = (b, t),
            Choice::PassThrough => {
                return Scatter::Specular {
                    dir: -wi,
                    weight: Vec3::ONE,
                };
            }
        }
    }
    // The null BSDF, alone or chosen in a blend, passes light on unchanged,
    // as a mask's pass-through does.
    if matches!(bsdf.kind, BsdfKind::Null) {
        return Scatter::Specular {
            dir: -wi,
            weight: Vec3::ONE,
        };
    }
    let front = wi.dot(sp.ng) > 0.0;
    let ng = if front { sp.ng } else { -sp.ng };
    let ns = if sp.ns.dot(ng) >= 0.0 { sp.ns } else { -sp.ns };
    let side = Side { wi, ng, ns };
    let one_sided = !matches!(
        bsdf.kind,
        BsdfKind::Dielectric { .. }
            | BsdfKind::RoughDielectric { .. }
            | BsdfKind::ThinDielectric { .. }
    );
    if one_sided && !(front || two_sided) {
        return Scatter::Absorbed;
    }
    leaf(world, &bsdf.kind, sp, &side, rng, mode)
}

/// The interaction with a plain (not composite, not null) BSDF `kind`,
/// the hit seen from `side`.
#[inline]
fn leaf<'w>(
    world: &'w World,
    kind: &BsdfKind,
    sp: &SurfacePoint,
    side: &Side,
    rng: &mut impl Random,
    mode: Transport,
) -> Scatter<'w> {
    let (uv, wi, ns, ng) = (sp.lookup(), side.wi, side.ns, side.ng);
    let threshold = world.glossy_threshold;
    match kind {
        BsdfKind::Diffuse { reflectance } if sp.ns != sp.ng => {
            // Interpolated shading normals: Lambert in the shading frame,
            // with the adjoint factor (see `Lobe::Diffuse`).
            let lobe = Lobe::Diffuse(reflectance.eval(uv));
            gather(lobe, Frame::new(ns), side, 1.0)
        }
        BsdfKind::Diffuse { reflectance } => Scatter::Diffuse {
            albedo: reflectance.eval(uv),
            n: ng,
        },
        BsdfKind::Conductor {
            specular_reflectance,
            eta_k,
        } => side.mirror(specular_reflectance.eval(uv), *eta_k),
        BsdfKind::RoughConductor { .. } => rough_conductor(kind, uv)
            .map_or(Scatter::Absorbed, |lobe| {
                glossy(lobe, side, threshold, rng, mode)
            }),
        BsdfKind::Dielectric { .. } => dielectric(kind, sp, side, rng, mode),
        BsdfKind::RoughDielectric { .. } => match rough_dielectric(kind, sp, wi, rng, mode) {
            Some((dir, weight, crosses)) => side.specular(dir, weight, crosses),
            None => Scatter::Absorbed,
        },
        BsdfKind::Plastic {
            diffuse_reflectance,
            specular_reflectance,
            eta,
            nonlinear,
        } => {
            let lobe = Plastic {
                diffuse_reflectance: diffuse_reflectance.eval(uv),
                specular_reflectance: specular_reflectance.eval(uv),
                eta: *eta,
                nonlinear: *nonlinear,
            };
            plastic(lobe, side, rng, mode)
        }
        BsdfKind::RoughPlastic {
            diffuse_reflectance,
            specular_reflectance,
            ..
        } => match &world.shapes[sp.shape as usize].rough_plastic {
            Some(b) => {
                let colours = Colours {
                    diffuse: diffuse_reflectance.eval(uv),
                    specular: specular_reflectance.eval(uv),
                };
                glossy(Lobe::RoughPlastic(b, colours), side, threshold, rng, mode)
            }
            None => Scatter::Absorbed,
        },
        BsdfKind::ThinDielectric {
            eta,
            specular_reflectance,
            specular_transmittance,
        } => {
            let textures = [specular_reflectance, specular_transmittance];
            side.thin_dielectric(*eta, textures, uv, rng)
        }
        // `choose` returned a plain BSDF; a null one returned above.
        BsdfKind::Blend { .. } | BsdfKind::Mask { .. } | BsdfKind::Null => Scatter::Absorbed,
    }
}

/// The lobe of a `roughconductor` `kind` at `uv` (its roughness and
/// reflectance textures looked up); `None` for other kinds.
#[inline]
fn rough_conductor(kind: &BsdfKind, uv: Lookup) -> Option<Lobe<'static>> {
    let BsdfKind::RoughConductor {
        distribution,
        alpha_u,
        alpha_v,
        alpha_texture,
        specular_reflectance,
        eta_k,
    } = kind
    else {
        return None;
    };
    let (alpha_u, alpha_v) = roughness(*alpha_u, *alpha_v, alpha_texture, uv);
    Some(Lobe::RoughConductor(RoughConductor {
        distribution: *distribution,
        alpha_u,
        alpha_v,
        specular_reflectance: specular_reflectance.eval(uv),
        eta_k: *eta_k,
    }))
}

/// A smooth `dielectric`: Fresnel-weighted choice of reflection or
/// refraction, oriented by the true (not side-flipped) normal: outside is
/// where `sp.ns` points.
fn dielectric(
    kind: &BsdfKind,
    sp: &SurfacePoint,
    side: &Side,
    rng: &mut impl Random,
    mode: Transport,
) -> Scatter<'static> {
    let Some((r, reflected, refracted)) = dielectric_branches(kind, sp, side, mode) else {
        return Scatter::Absorbed;
    };
    if rng.f32() < r { reflected } else { refracted }
}

/// A smooth dielectric's Fresnel reflectance r and its two branches, each
/// weighted as when it is chosen with probability r or 1 − r.
fn dielectric_branches(
    kind: &BsdfKind,
    sp: &SurfacePoint,
    side: &Side,
    mode: Transport,
) -> Option<(f32, Scatter<'static>, Scatter<'static>)> {
    let BsdfKind::Dielectric {
        eta,
        specular_reflectance,
        specular_transmittance,
    } = kind
    else {
        return None;
    };
    let wi = side.wi;
    let n = if sp.ns.dot(sp.ng) >= 0.0 {
        sp.ns
    } else {
        -sp.ns
    };
    let (r, cos_t, eta_ti) = fresnel_dielectric(wi.dot(n), *eta);
    let reflected = side.specular(
        reflect(wi, n),
        specular_reflectance.eval(sp.lookup()),
        false,
    );
    let factor = if mode == Transport::Radiance {
        eta_ti * eta_ti
    } else {
        1.0
    };
    let refracted = side.specular(
        refract(wi, n, cos_t, eta_ti),
        specular_transmittance.eval(sp.lookup()) * factor,
        true,
    );
    Some((r, reflected, refracted))
}

/// At a smooth `dielectric` (not inside a blend or mask): both branches of
/// an eye path, with their Fresnel weights (`--split-glass`); `None`
/// elsewhere.
pub(super) fn split_dielectric(
    world: &World,
    sp: &SurfacePoint,
    wi: Vec3,
) -> Option<[Scatter<'static>; 2]> {
    let kind = &world.shapes[sp.shape as usize].bsdf.kind;
    if !matches!(kind, BsdfKind::Dielectric { .. }) {
        return None;
    }
    let ng = if wi.dot(sp.ng) > 0.0 { sp.ng } else { -sp.ng };
    let ns = if sp.ns.dot(ng) >= 0.0 { sp.ns } else { -sp.ns };
    let side = Side { wi, ng, ns };
    let (r, reflected, refracted) = dielectric_branches(kind, sp, &side, Transport::Radiance)?;
    let scaled = |s: Scatter<'static>, p: f32| match s {
        Scatter::Specular { dir, weight } => Scatter::Specular {
            dir,
            weight: weight * p,
        },
        other => other,
    };
    Some([scaled(reflected, r), scaled(refracted, 1.0 - r)])
}

/// An eye path stops here with its weight times `scale`, photons deposit
/// (`frame`: the shading frame of `side.ns`).
fn gather<'w>(lobe: Lobe<'w>, frame: Frame, side: &Side, scale: f32) -> Scatter<'w> {
    Scatter::Glossy {
        lobe,
        frame,
        n: side.ng,
        scale,
    }
}

/// A glossy lobe: gathered if rough enough ([`Lobe::gathers`]), else
/// sampled through, one new direction per path and iteration (stochastic
/// PPM, Sec. 4.3), with weight f cos θ_o / pdf.
fn glossy<'w>(
    lobe: Lobe<'w>,
    side: &Side,
    threshold: f32,
    rng: &mut impl Random,
    mode: Transport,
) -> Scatter<'w> {
    let frame = Frame::new(side.ns);
    if lobe.gathers(threshold) {
        return gather(lobe, frame, side, 1.0);
    }
    match sample_lobe(&lobe, &frame, side.ng, side.wi, rng, mode) {
        Some((dir, weight)) => Scatter::Specular { dir, weight },
        None => Scatter::Absorbed,
    }
}

/// Samples `lobe` for a path arriving from `wi`; `None` if the sample is
/// lost or would cross the geometric surface. Photons get the adjoint
/// correction for shading normals, `|ωi·ns| |ωo·ng| / (|ωi·ng| |ωo·ns|)`
/// (Veach 1997, Eq. 5.19), skipped where the two normals are equal.
pub(super) fn sample_lobe(
    lobe: &Lobe,
    frame: &Frame,
    ng: Vec3,
    wi: Vec3,
    rng: &mut impl Random,
    mode: Transport,
) -> Option<(Vec3, Rgb)> {
    let s = lobe.sample(frame.to_local(wi), rng, mode)?;
    let dir = frame.to_world(s.wo);
    if dir.dot(ng) < 0.0 {
        return None;
    }
    let mut weight = s.weight;
    if mode == Transport::Importance && frame.n != ng {
        let den = wi.dot(ng).abs() * s.wo.z.abs();
        if den <= 0.0 {
            return None;
        }
        weight *= wi.dot(frame.n).abs() * dir.dot(ng).abs() / den;
    }
    Some((dir, weight))
}

/// A smooth `plastic`: photons deposit (the base is gathered) and go on
/// by sampling the whole BSDF; an eye path takes the coat's mirror with its
/// probability `p` (weight F/p) or stops to gather the base (weight
/// 1/(1 − p)), so both lobes are kept.
fn plastic<'w>(lobe: Plastic, side: &Side, rng: &mut impl Random, mode: Transport) -> Scatter<'w> {
    let frame = Frame::new(side.ns);
    let local = frame.to_local(side.wi);
    if mode == Transport::Importance || local.z <= 0.0 {
        return gather(Lobe::Plastic(lobe), frame, side, 1.0);
    }
    let p = lobe.delta_probability(local.z);
    let u = rng.f32();
    if u >= p {
        return gather(Lobe::Plastic(lobe), frame, side, 1.0 / (1.0 - p));
    }
    match lobe.sample(local, u, (0.5, 0.5), mode) {
        Some(s) if s.delta => {
            let dir = frame.to_world(s.wo);
            side.specular(dir, s.weight, false)
        }
        _ => Scatter::Absorbed,
    }
}

/// Samples a `roughdielectric` like the rough conductor, in the frame of the
/// outward normal (as the smooth dielectric: local wi.z < 0 = inside):
/// `(direction, weight, whether it crosses the surface)`.
fn rough_dielectric(
    kind: &BsdfKind,
    sp: &SurfacePoint,
    wi: Vec3,
    rng: &mut impl Random,
    mode: Transport,
) -> Option<(Vec3, Rgb, bool)> {
    let BsdfKind::RoughDielectric {
        distribution,
        alpha_u,
        alpha_v,
        alpha_texture,
        eta,
        specular_reflectance,
        specular_transmittance,
    } = kind
    else {
        return None;
    };
    let (alpha_u, alpha_v) = roughness(*alpha_u, *alpha_v, alpha_texture, sp.lookup());
    let rough = RoughDielectric {
        microfacet: Microfacet {
            distribution: *distribution,
            alpha_u,
            alpha_v,
        },
        eta: *eta,
        specular_reflectance: specular_reflectance.eval(sp.lookup()),
        specular_transmittance: specular_transmittance.eval(sp.lookup()),
    };
    let n = if sp.ns.dot(sp.ng) >= 0.0 {
        sp.ns
    } else {
        -sp.ns
    };
    let frame = Frame::new(n);
    let local = frame.to_local(wi);
    let smp = rough.sample(local, rng.f32(), rng.f32x2(), mode)?;
    let dir = frame.to_world(smp.wo);
    Some((dir, smp.weight, smp.wo.z * local.z < 0.0))
}

/// A rough BSDF's roughness at a hit: its numbers, or its textures' values
/// read as Mitsuba's `eval_1` (the luminance), at least 1e-4 as Mitsuba's
/// MicrofacetDistribution clamps them (include/mitsuba/render/microfacet.h).
fn roughness(
    alpha_u: f32,
    alpha_v: f32,
    textures: &Option<Arc<[Texture; 2]>>,
    at: Lookup,
) -> (f32, f32) {
    match textures {
        None => (alpha_u, alpha_v),
        Some(t) => (
            luminance(t[0].eval(at)).max(1e-4),
            luminance(t[1].eval(at)).max(1e-4),
        ),
    }
}
