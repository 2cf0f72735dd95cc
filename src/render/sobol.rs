//! The stratified eye sampler (`--sampler sobol`): iteration i of pixel p
//! draws its pixel jitter, lens sample and eye-path choices from point
//! n = (i − 1)·spp + s of a randomized low-discrepancy sequence of that
//! pixel, so the average of iterations 1..N is stratified while each
//! iteration stays a pure function of (master seed, i).
//!
//! The sequence is pbrt-v4's `PaddedSobolSampler` without a known sample
//! count: each draw (a 1-D or 2-D sample; the k-th of the path) is its own
//! "dimension" k, whose points are the first two dimensions of Sobol's
//! (0, 2)-sequence at a shuffled index, Owen-scrambled. Shuffle and scramble
//! are Burley's hash-based nested uniform scramble ("Practical Hash-based
//! Owen Scrambling", JCGT 2020), seeded from (master seed, pixel, k): it
//! permutes the index within every aligned power-of-two block, so any
//! 2^m consecutive iterations starting at a multiple of 2^m stay stratified
//! in each dimension, and distinct dimensions and pixels are decorrelated.
//! Beyond [`DIMENSIONS`] draws (deep paths) the independent generator
//! takes over.
//!
//! What it does to the paper's analysis: Eq. 13/18 assume the iterations'
//! errors independent (Sec. 4.3); here the eye samples of different
//! iterations are negatively correlated, so the variance of the average
//! falls at least as fast as the i.i.d. prediction (a bound, not an
//! equality). Each iteration alone is still an unbiased sample of the
//! same estimator: the scramble makes every draw uniform given the others.

use super::sampling::{Random, Rng};
use crate::seed::splitmix64;

/// Draws per eye sample taken from the sequence (pixel jitter, lens, and
/// the first bounces' choices); later ones are independent.
pub const DIMENSIONS: u32 = 16;

/// Burley's nested uniform scramble of the bits of `v` (an Owen scramble
/// with hashed flips: bit j's flip depends only on bits above it).
#[inline]
fn nested_uniform_scramble(v: u32, seed: u32) -> u32 {
    let mut x = v.reverse_bits();
    x = x.wrapping_add(seed);
    x ^= x.wrapping_mul(0x6c50_b47c);
    x ^= x.wrapping_mul(0xb82f_1e52);
    x ^= x.wrapping_mul(0xc7af_e638);
    x ^= x.wrapping_mul(0x8d22_f6e6);
    x.reverse_bits()
}

/// Sobol's second dimension (primitive polynomial x + 1, m = 1): the
/// generator matrix's columns are v_1 = 2^31, v_{k+1} = v_k ^ (v_k >> 1).
#[inline]
fn sobol_dim1(n: u32) -> u32 {
    let (mut v, mut x, mut n) = (1u32 << 31, 0u32, n);
    while n != 0 {
        if n & 1 != 0 {
            x ^= v;
        }
        n >>= 1;
        v ^= v >> 1;
    }
    x
}

/// A 32-bit fixed-point fraction as a float in [0, 1).
#[inline]
fn unit(x: u32) -> f32 {
    (x >> 8) as f32 * (1.0 / (1u32 << 24) as f32)
}

/// Scrambled point `n` of dimension `dim` of the sequence seeded `seed`:
/// two 32-bit coordinates.
fn point(seed: u64, dim: u32, n: u32) -> (u32, u32) {
    let h = splitmix64(seed ^ splitmix64(dim as u64 + 1));
    let index = nested_uniform_scramble(n, h as u32);
    let x = index.reverse_bits();
    let y = sobol_dim1(index);
    let h2 = splitmix64(h);
    (
        nested_uniform_scramble(x, h2 as u32),
        nested_uniform_scramble(y, (h2 >> 32) as u32),
    )
}

/// The draws of one eye sample: sequence point `n` of the pixel whose
/// sequence is seeded `seed`, then `fallback`.
pub struct Stratified {
    seed: u64,
    n: u32,
    dim: u32,
    fallback: Rng,
}

impl Stratified {
    /// Eye sample `n` (across iterations: (i − 1)·spp + s) of `pixel`, for
    /// a run with master seed `master`; `fallback` serves the draws past
    /// [`DIMENSIONS`].
    pub fn new(master: u64, pixel: u32, n: u64, fallback: Rng) -> Stratified {
        Self::of_sequence(master ^ 0x50B0_1C0D, pixel, n, fallback)
    }

    /// Point `n` of `pixel`'s sequence for the emission-only eye paths
    /// (`--emission-samples`): scrambled apart from [`Stratified::new`]'s,
    /// so each set is stratified on its own.
    pub fn emission(master: u64, pixel: u32, n: u64, fallback: Rng) -> Stratified {
        Self::of_sequence(master ^ 0xE_2155_1017, pixel, n, fallback)
    }

    fn of_sequence(sequence: u64, pixel: u32, n: u64, fallback: Rng) -> Stratified {
        Stratified {
            seed: splitmix64(splitmix64(sequence) ^ pixel as u64),
            // The sequence repeats after 2^32 samples per pixel.
            n: n as u32,
            dim: 0,
            fallback,
        }
    }
}

impl Random for Stratified {
    fn f32(&mut self) -> f32 {
        if self.dim >= DIMENSIONS {
            return self.fallback.f32();
        }
        self.dim += 1;
        unit(point(self.seed, self.dim - 1, self.n).0)
    }

    fn f32x2(&mut self) -> (f32, f32) {
        if self.dim >= DIMENSIONS {
            return self.fallback.f32x2();
        }
        self.dim += 1;
        let (x, y) = point(self.seed, self.dim - 1, self.n);
        (unit(x), unit(y))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Every aligned block of 2^m points, in every dimension, is a (0, m, 2)-net:
    /// each of the 2^m elementary intervals of each shape (2^a x 2^(m-a))
    /// holds exactly one point.
    #[test]
    fn aligned_blocks_are_nets_in_every_dimension() {
        for dim in [0, 1, 7, DIMENSIONS - 1] {
            for seed in [0u64, 1, 0xDEAD_BEEF] {
                for (m, start) in [(4u32, 0u32), (6, 64), (8, 256 * 3)] {
                    let pts: Vec<(u32, u32)> = (start..start + (1 << m))
                        .map(|n| point(seed, dim, n))
                        .collect();
                    for a in 0..=m {
                        let mut seen = vec![false; 1 << m];
                        for &(x, y) in &pts {
                            let cx = if a == 0 { 0 } else { x >> (32 - a) };
                            let cy = if a == m { 0 } else { y >> (32 - (m - a)) };
                            let cell = ((cx << (m - a)) | cy) as usize;
                            assert!(
                                !seen[cell],
                                "dim {dim} seed {seed} m {m} a {a}: two points in cell {cell}"
                            );
                            seen[cell] = true;
                        }
                    }
                }
            }
        }
    }

    /// Over many seeds each coordinate is uniform (the scramble randomizes
    /// the sequence): the mean of point 5 of dimension 3 is 1/2.
    #[test]
    fn scrambled_points_are_uniform_over_seeds() {
        let k = 20_000;
        let (mut sx, mut sy) = (0.0f64, 0.0f64);
        for s in 0..k {
            let (x, y) = point(splitmix64(s), 3, 5);
            sx += unit(x) as f64;
            sy += unit(y) as f64;
        }
        let se = (1.0f64 / 12.0 / k as f64).sqrt();
        for m in [sx / k as f64, sy / k as f64] {
            assert!((m - 0.5).abs() < 4.0 * se, "mean {m}");
        }
    }

    /// Pixels and dimensions get different points; past DIMENSIONS the
    /// fallback generator is used.
    #[test]
    fn dimensions_and_pixels_are_decorrelated_and_deep_draws_fall_back() {
        let mut a = Stratified::new(1, 0, 0, Rng::new(1, 1, 0));
        let mut b = Stratified::new(1, 1, 0, Rng::new(1, 1, 0));
        let da: Vec<f32> = (0..DIMENSIONS).map(|_| a.f32()).collect();
        let db: Vec<f32> = (0..DIMENSIONS).map(|_| b.f32()).collect();
        assert_ne!(da, db);
        let mut sorted = da.clone();
        sorted.dedup();
        assert_eq!(sorted.len(), da.len());
        let mut r = Rng::new(1, 1, 0);
        assert_eq!(a.f32(), r.f32());
        assert_eq!(a.f32x2(), r.f32x2());
    }

    /// A path-like integrand: a 2-D draw, a branch on a 1-D draw whose arms
    /// use different numbers of draws, and a rare large contribution.
    fn path(r: &mut impl Random) -> f64 {
        let (a, b) = r.f32x2();
        let mut v = (a as f64 * 6.0).sin().abs() + b as f64;
        if r.f32() < 0.3 {
            let (d, e) = r.f32x2();
            v += if d * d + e * e < 0.5 { 3.0 } else { 0.0 };
        } else {
            v += (r.f32() as f64).powi(3) * 2.0;
        }
        if r.f32x2().0 < 0.05 {
            v += 20.0;
        }
        v
    }

    /// Over 2000 seeds, the mean of n = 256 stratified samples of `path`
    /// agrees with the independent one (no bias from draws that serve
    /// different purposes in different samples) and its variance is far
    /// lower (measured: 4.5e-3 against 8.0e-2).
    #[test]
    fn stratified_means_are_unbiased_and_less_noisy() {
        let (k, n) = (2000u64, 256u64);
        let stats = |sample: &dyn Fn(u64, u64) -> f64| {
            let means: Vec<f64> = (0..k)
                .map(|seed| (0..n).map(|i| sample(seed, i)).sum::<f64>() / n as f64)
                .collect();
            let m = means.iter().sum::<f64>() / k as f64;
            let v = means.iter().map(|x| (x - m).powi(2)).sum::<f64>() / (k - 1) as f64;
            (m, v)
        };
        let (mi, vi) = stats(&|seed, i| path(&mut Rng::new(seed, 1, i)));
        let (ms, vs) =
            stats(&|seed, i| path(&mut Stratified::new(seed, 7, i, Rng::new(seed, 3, i))));
        let se = ((vi + vs) / k as f64).sqrt();
        assert!((mi - ms).abs() < 4.0 * se, "means {mi} and {ms} (se {se})");
        assert!(vs < vi / 4.0, "variance {vs} vs independent {vi}");
    }
}
