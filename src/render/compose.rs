//! Blends and masks at a hit ([`BsdfKind::Blend`], [`BsdfKind::Mask`]):
//! each hit chooses one of the nested BSDFs at random, from the path's own
//! random stream, and that BSDF's rules then apply (gathered if diffuse or
//! glossy, sampled if specular, [`super::scatter`]).
//!
//! * A blend takes its second BSDF with probability `weight` and its first
//!   otherwise, as Mitsuba's `blendbsdf` samples (src/bsdfs/blendbsdf.cpp):
//!   the expected BSDF is `(1 − w) f_a + w f_b`.
//! * A mask lets the path through unchanged (direction and weight) with
//!   probability `1 − opacity`, as Mitsuba's null interaction
//!   (src/bsdfs/mask.cpp), and otherwise uses its nested BSDF. The pass
//!   counts as a bounce against `max_depth` and Russian roulette, as in
//!   Mitsuba's `path` integrator (measured with Mitsuba 3.9.1: an emitter
//!   behind a fully transparent mask is black at `max_depth` 1 and seen at 2).
//!
//! Eye paths and photons choose alike, so every iteration's image is an
//! unbiased sample of the blended BSDF and the average converges to it.
//! Photons deposit at a blend or mask before they choose (the incident
//! flux does not depend on the choice; see `trace_photon`).

use super::sampling::Random;
use crate::scene::{Bsdf, BsdfKind, Texture, luminance};

/// What the hit's choice came to.
pub(super) enum Choice<'b> {
    /// The nested BSDF to use; `two_sided` if it or a blend around it is
    /// two-sided (Mitsuba's `twosided` turns the hit to the front side for
    /// everything inside it).
    Leaf { bsdf: &'b Bsdf, two_sided: bool },
    /// A mask's null interaction: the path goes on straight through.
    PassThrough,
}

/// Walks down from `bsdf` (a blend or mask) to one plain BSDF, drawing one
/// random number per level, with the parameters at `uv`. Out of line, so
/// that `scatter` stays as small for scenes without blends or masks.
#[inline(never)]
pub(super) fn choose<'b>(bsdf: &'b Bsdf, uv: (f32, f32), rng: &mut impl Random) -> Choice<'b> {
    let mut node = bsdf;
    let mut two_sided = bsdf.two_sided;
    loop {
        node = match &node.kind {
            BsdfKind::Blend { weight, a, b } => {
                if rng.f32() < fraction(weight, uv) {
                    b
                } else {
                    a
                }
            }
            BsdfKind::Mask { opacity, inner } => {
                if rng.f32() >= fraction(opacity, uv) {
                    return Choice::PassThrough;
                }
                inner
            }
            _ => {
                return Choice::Leaf {
                    bsdf: node,
                    two_sided,
                };
            }
        };
        two_sided |= node.two_sided;
    }
}

/// A float parameter at `uv`: the texture's luminance clamped to [0, 1],
/// as Mitsuba's `eval_1` and `dr::clip` in both plugins.
#[inline]
fn fraction(t: &Texture, uv: (f32, f32)) -> f32 {
    luminance(t.eval(uv)).clamp(0.0, 1.0)
}
