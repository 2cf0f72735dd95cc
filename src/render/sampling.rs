//! Random numbers and the warps the renderer samples with. Every generator
//! is seeded from (iteration seed, stream, index), so images depend only on
//! the seed, never on the thread count or scheduling.

use crate::math::{Vec3, vec3};
use crate::seed::{splitmix64, stream_seed};
use std::f32::consts::PI;

/// A small, fast generator (SplitMix64 sequence): one multiply-xorshift mix
/// per 64 bits.
#[derive(Clone, Debug)]
pub struct Rng(u64);

impl Rng {
    /// The generator for item `index` of `stream` in the iteration with seed
    /// `iteration_seed`.
    pub fn new(iteration_seed: u64, stream: u64, index: u64) -> Rng {
        Rng(splitmix64(
            stream_seed(iteration_seed, stream) ^ splitmix64(index),
        ))
    }

    pub fn next_u64(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }

    /// Uniform in [0, 1).
    pub fn f32(&mut self) -> f32 {
        (self.next_u64() >> 40) as f32 * (1.0 / (1u64 << 24) as f32)
    }

    pub fn f32x2(&mut self) -> (f32, f32) {
        let v = self.next_u64();
        (
            (v >> 40) as f32 * (1.0 / (1u64 << 24) as f32),
            ((v >> 16) & 0xFF_FFFF) as f32 * (1.0 / (1u64 << 24) as f32),
        )
    }
}

/// Where a path's uniform numbers come from: [`Rng`] (independent), or the
/// eye pass's stratified sampler ([`super::sobol::Stratified`]).
pub trait Random {
    /// Uniform in [0, 1).
    fn f32(&mut self) -> f32;
    /// Two uniforms in [0, 1), one 2-D sample.
    fn f32x2(&mut self) -> (f32, f32);
}

impl Random for Rng {
    #[inline(always)]
    fn f32(&mut self) -> f32 {
        Rng::f32(self)
    }
    #[inline(always)]
    fn f32x2(&mut self) -> (f32, f32) {
        Rng::f32x2(self)
    }
}

/// Streams of an iteration's random numbers.
pub mod stream {
    pub const EYE: u64 = 1;
    pub const PHOTON: u64 = 2;
    /// The stratified eye sampler's draws past its sequence's dimensions.
    pub const EYE_DEEP: u64 = 3;
    /// The rotation of each visible point's boundary rays (`render::boundary`).
    pub const BOUNDARY: u64 = 4;
    /// The stratified sampler's draws past its dimensions, for the
    /// emission-only eye paths (`render::eye`).
    pub const EMISSION_DEEP: u64 = 5;
}

/// A point of the unit disk from `u` in [0, 1)², uniformly, by Shirley and
/// Chiu's concentric mapping (Mitsuba's `square_to_uniform_disk_concentric`).
pub fn concentric_disk(u: (f32, f32)) -> (f32, f32) {
    let (x, y) = (2.0 * u.0 - 1.0, 2.0 * u.1 - 1.0);
    if x == 0.0 && y == 0.0 {
        return (0.0, 0.0);
    }
    let quarter = std::f32::consts::FRAC_PI_4;
    let (r, phi) = if x.abs() > y.abs() {
        (x, quarter * (y / x))
    } else {
        (y, 2.0 * quarter - quarter * (x / y))
    };
    (r * phi.cos(), r * phi.sin())
}

/// `(sin 2πu, cos 2πu)`, the point at `u` turns around the unit circle,
/// without a branch: reduced to the nearest quarter turn `k` (exactly, in
/// `f32`: `4u − k` loses no bits), the sine and cosine of the remaining
/// angle `a`, |a| ≤ π/4, from their Taylor series (through a⁹ and a⁸:
/// truncation below 3e-8), then rotated by `k` quarter turns. Within 2e-7
/// of the exact values for any `u` a sampler draws, and several times
/// cheaper than `f32::sin_cos` with its branchy argument reduction (a
/// photon path samples a direction at every diffuse bounce).
#[inline]
pub fn sin_cos_turn(u: f32) -> (f32, f32) {
    // Round to nearest by the 1.5 · 2^23 trick (exact for |4u| < 2^22;
    // `f32::round` is a library call on baseline x86_64).
    const SHIFT: f32 = 12_582_912.0;
    let k = (4.0 * u + SHIFT) - SHIFT;
    let a = (4.0 * u - k) * (PI / 2.0);
    let a2 = a * a;
    let sin = a
        * (1.0
            + a2 * (-1.0 / 6.0
                + a2 * (1.0 / 120.0 + a2 * (-1.0 / 5040.0 + a2 * (1.0 / 362_880.0)))));
    let cos = 1.0 + a2 * (-0.5 + a2 * (1.0 / 24.0 + a2 * (-1.0 / 720.0 + a2 * (1.0 / 40_320.0))));
    // Quarter turns: (s, c) → (c, −s) → (−s, −c) → (−c, s).
    let q = k as i32;
    let (s, c) = if q & 1 == 0 { (sin, cos) } else { (cos, sin) };
    let s = if q & 2 == 0 { s } else { -s };
    let c = if (q + 1) & 2 == 0 { c } else { -c };
    (s, c)
}

/// Cosine-weighted direction about `n` (pdf cos θ / π).
pub fn cosine_hemisphere(n: Vec3, u: (f32, f32)) -> Vec3 {
    let (s, t) = n.basis();
    let r = u.0.sqrt();
    let (sp, cp) = sin_cos_turn(u.1);
    let z = (1.0 - u.0).max(0.0).sqrt();
    s * (r * cp) + t * (r * sp) + n * z
}

/// Uniform direction on the unit sphere (pdf 1/(4π)).
pub fn uniform_sphere(u: (f32, f32)) -> Vec3 {
    let z = 1.0 - 2.0 * u.0;
    let r = (1.0 - z * z).max(0.0).sqrt();
    let (sp, cp) = sin_cos_turn(u.1);
    vec3(r * cp, r * sp, z)
}

/// Uniform direction in the cone of half-angle `acos(cos_max)` about +z
/// (pdf 1/(2π(1 − cos_max))).
pub fn uniform_cone(cos_max: f32, u: (f32, f32)) -> Vec3 {
    let z = 1.0 - u.0 * (1.0 - cos_max);
    let r = (1.0 - z * z).max(0.0).sqrt();
    let (sp, cp) = sin_cos_turn(u.1);
    vec3(r * cp, r * sp, z)
}

/// Uniform point on a triangle, as barycentrics (b1, b2).
pub fn uniform_triangle(u: (f32, f32)) -> (f32, f32) {
    // Heitz 2019: a low-distortion square-to-triangle map.
    let (mut b0, mut b1) = (u.0 / 2.0, u.1 / 2.0);
    let offset = b1 - b0;
    if offset > 0.0 {
        b1 += offset;
    } else {
        b0 -= offset;
    }
    (b0, b1)
}

/// A discrete distribution over weights, sampled by binary search in its CDF.
#[derive(Clone, Debug, Default)]
pub struct Distribution {
    cdf: Vec<f64>,
    total: f64,
}

impl Distribution {
    pub fn new(weights: impl IntoIterator<Item = f64>) -> Distribution {
        let mut cdf = Vec::new();
        let mut total = 0.0;
        for w in weights {
            total += w.max(0.0);
            cdf.push(total);
        }
        Distribution { cdf, total }
    }

    pub fn total(&self) -> f64 {
        self.total
    }

    pub fn len(&self) -> usize {
        self.cdf.len()
    }

    pub fn is_empty(&self) -> bool {
        self.cdf.is_empty()
    }

    /// Index and its probability.
    pub fn sample(&self, u: f32) -> (usize, f64) {
        let target = u as f64 * self.total;
        let i = self
            .cdf
            .partition_point(|&c| c <= target)
            .min(self.cdf.len() - 1);
        (i, self.pdf(i))
    }

    pub fn pdf(&self, i: usize) -> f64 {
        let lo = if i == 0 { 0.0 } else { self.cdf[i - 1] };
        (self.cdf[i] - lo) / self.total
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The branch-free sine and cosine of a turn agree with `f64`'s to 2e-7
    /// over the sampler's whole range (and a little beyond it), including
    /// the quarter-turn boundaries where the rotation switches.
    #[test]
    fn sin_cos_of_a_turn_matches_the_library() {
        let mut worst = 0.0f64;
        let quarters = (0..=8).map(|q| q as f32 / 4.0 - 0.5);
        let near_quarters = quarters.flat_map(|q| [q.next_down(), q, q.next_up()]);
        let grid = (0..=1 << 20).map(|i| i as f32 / (1 << 20) as f32);
        for u in grid.chain(near_quarters) {
            let (s, c) = sin_cos_turn(u);
            let (es, ec) = (std::f64::consts::TAU * u as f64).sin_cos();
            worst = worst.max((s as f64 - es).abs()).max((c as f64 - ec).abs());
        }
        assert!(worst < 2e-7, "largest error {worst:e}");
    }

    /// The concentric mapping covers the unit disk uniformly: inside it,
    /// E[r^2] = 1/2, and each quadrant holds a quarter of the points.
    #[test]
    fn concentric_disk_is_uniform() {
        let n = 256usize;
        let (mut r2, mut quadrants) = (0.0f64, [0usize; 4]);
        for i in 0..n {
            for j in 0..n {
                let (x, y) =
                    concentric_disk(((i as f32 + 0.5) / n as f32, (j as f32 + 0.5) / n as f32));
                assert!(x * x + y * y <= 1.0 + 1e-6);
                r2 += (x * x + y * y) as f64;
                quadrants[usize::from(x < 0.0) + 2 * usize::from(y < 0.0)] += 1;
            }
        }
        assert!((r2 / (n * n) as f64 - 0.5).abs() < 1e-3);
        assert!(quadrants.iter().all(|&q| q == n * n / 4), "{quadrants:?}");
    }

    #[test]
    fn generators_are_uniform_and_seeded() {
        let mut r = Rng::new(1, stream::EYE, 7);
        let mut r2 = Rng::new(1, stream::EYE, 7);
        let n = 100_000;
        let mean: f64 = (0..n).map(|_| r.f32() as f64).sum::<f64>() / n as f64;
        assert!((mean - 0.5).abs() < 0.005);
        assert_eq!(Rng::new(1, stream::EYE, 7).next_u64(), r2.next_u64());
        assert_ne!(
            Rng::new(1, stream::EYE, 8).next_u64(),
            Rng::new(1, stream::EYE, 7).next_u64()
        );
    }

    #[test]
    fn cosine_hemisphere_has_mean_cosine_two_thirds() {
        let n = vec3(0.3, -0.4, 0.866).normalize();
        let mut r = Rng::new(2, 0, 0);
        let k = 200_000;
        let mean: f64 = (0..k)
            .map(|_| cosine_hemisphere(n, r.f32x2()).dot(n) as f64)
            .sum::<f64>()
            / k as f64;
        assert!((mean - 2.0 / 3.0).abs() < 0.003, "{mean}");
    }

    #[test]
    fn triangle_samples_are_inside_and_uniform() {
        let mut r = Rng::new(4, 0, 0);
        let (mut m1, mut m2, mut below) = (0.0, 0.0, 0);
        let n = 200_000;
        for _ in 0..n {
            let (b1, b2) = uniform_triangle(r.f32x2());
            assert!(b1 >= 0.0 && b2 >= 0.0 && b1 + b2 <= 1.0, "{b1} {b2}");
            m1 += b1 as f64;
            m2 += b2 as f64;
            // Uniform: the sub-triangle b1 + b2 < 1/2 holds a quarter of the area.
            below += usize::from(b1 + b2 < 0.5);
        }
        assert!(
            (m1 / n as f64 - 1.0 / 3.0).abs() < 0.003 && (m2 / n as f64 - 1.0 / 3.0).abs() < 0.003
        );
        assert!((below as f64 / n as f64 - 0.25).abs() < 0.005);
    }

    #[test]
    fn distribution_samples_in_proportion() {
        let d = Distribution::new([1.0, 0.0, 3.0]);
        let mut r = Rng::new(3, 0, 0);
        let mut counts = [0; 3];
        for _ in 0..40_000 {
            counts[d.sample(r.f32()).0] += 1;
        }
        assert_eq!(counts[1], 0);
        assert!((counts[2] as f64 / counts[0] as f64 - 3.0).abs() < 0.15);
        assert_eq!(d.pdf(2), 0.75);
    }
}
