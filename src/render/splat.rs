//! Splatting photon hits into the visible points near them (paper Eq. 1:
//! `(1/M) Σ_j k_r(x_j − x) γ_j`, with the photon flux already divided by M):
//! the kernel weight at one radius, and a worker's buffer of hits that is
//! sorted by grid cell (a linear counting sort) and splatted in 64-bit
//! fixed point, so that the sums do not depend on the order or the thread
//! count. The box kernel's splat adds to a group of entries under its mask
//! without a branch per entry, and on CPUs with AVX2 runs in code compiled
//! for it (the grid's 8-wide tests, the sums four at a time); the images
//! are the same either way.

use super::grid::{Grid, Groups, LANES, VisiblePoint, has_avx2};
use crate::image::Image;
use crate::kernel::Kernel;
use crate::math::Vec3;
use crate::scene::Rgb;

/// `Kernel::eval2` specialised to one radius, in `f32`, pre-multiplied by a
/// scale (the fixed-point unit).
pub(super) struct KernelWeight {
    kernel: Kernel,
    inv_r2: f32,
    scale: f32,
}

impl KernelWeight {
    pub(super) fn new(kernel: Kernel, r: f64, scale: f64) -> KernelWeight {
        KernelWeight {
            kernel,
            inv_r2: (1.0 / (r * r)) as f32,
            scale: (kernel.peak2(r) * scale) as f32,
        }
    }

    /// The 3-D kernel (`Kernel::eval3`) at volume radius `r`, for photons in media.
    pub(super) fn volume(kernel: Kernel, r: f64, scale: f64) -> KernelWeight {
        KernelWeight {
            kernel,
            inv_r2: (1.0 / (r * r)) as f32,
            scale: (kernel.peak3(r) * scale) as f32,
        }
    }

    /// Weight at squared distance `d2`, which the caller keeps inside the support.
    #[inline]
    pub(super) fn at(&self, d2: f32) -> f32 {
        let u2 = d2 * self.inv_r2;
        self.scale
            * match self.kernel {
                Kernel::Box => 1.0,
                Kernel::Epanechnikov => 1.0 - u2,
                Kernel::Biweight => (1.0 - u2) * (1.0 - u2),
                Kernel::Gaussian => (-0.5 * u2).exp(),
            }
    }
}

/// Where a photon met a non-delta surface near the visible points.
#[derive(Clone, Copy, Default)]
pub(super) struct PhotonHit {
    pub(super) p: Vec3,
    /// Geometric normal on the side the photon came from.
    pub(super) n: Vec3,
    pub(super) phi: Rgb,
    /// Photon path segments from the light to `p`.
    pub(super) depth: u32,
    /// [`Grid::cell`] of `p`, to splat in cell order.
    pub(super) cell: u64,
}

/// `n` zeros, written now. `vec![0; n]` maps fresh pages to the shared
/// zero page, and the first add into each page then faults again and
/// flushes every CPU's TLB (about 2 % of a two-thread photon pass at 512²,
/// `perf`). The zero goes through `black_box` so that the fill is not
/// turned back into a zeroed allocation.
fn written_zeros<T: Copy + Default>(n: usize) -> Vec<T> {
    let mut v = Vec::with_capacity(n);
    v.resize(n, std::hint::black_box(T::default()));
    v
}

/// One worker's photon hits and splat sums.
pub(super) struct Splatter {
    /// Hits not yet splatted.
    pub(super) hits: Vec<PhotonHit>,
    /// Scratch for the counting sort: each hit's bucket, per-bucket
    /// offsets and the sorted hits.
    buckets: Vec<u32>,
    offsets: Vec<u32>,
    sorted: Vec<PhotonHit>,
    /// Fixed-point sums per grid entry.
    pub(super) acc: Vec<[u64; 3]>,
    pub(super) deposits: u64,
}

impl Splatter {
    pub(super) fn new(entries: usize, capacity: usize) -> Splatter {
        Splatter {
            hits: Vec::with_capacity(capacity),
            buckets: Vec::with_capacity(capacity),
            offsets: Vec::new(),
            sorted: Vec::with_capacity(capacity),
            // `LANES` pads, so that a group's masked add can run past the end.
            acc: written_zeros(entries + LANES),
            deposits: 0,
        }
    }

    /// Splats the pending hits in cell order (so that the grid table, the
    /// entries and the accumulators are visited with locality; a counting
    /// sort by bucket, in linear time); integer sums make the order
    /// irrelevant to the result.
    pub(super) fn flush(
        &mut self,
        grid: &Grid,
        weight: &KernelWeight,
        support: f32,
        max_depth: u32,
    ) {
        // Each hit's bucket, in a loop of independent table lookups (their
        // cache misses overlap, unlike lookups made while tracing).
        self.buckets.clear();
        self.buckets
            .extend(self.hits.iter().map(|h| grid.bucket(h.cell)));
        let buckets = grid.entry_vp.len() + 1;
        self.offsets.clear();
        self.offsets.resize(buckets + 1, 0);
        for &b in &self.buckets {
            self.offsets[b as usize + 1] += 1;
        }
        for b in 1..=buckets {
            self.offsets[b] += self.offsets[b - 1];
        }
        if self.sorted.len() < self.hits.len() {
            self.sorted.resize(self.hits.len(), PhotonHit::default());
        }
        for (h, &b) in self.hits.iter().zip(&self.buckets) {
            let at = &mut self.offsets[b as usize];
            self.sorted[*at as usize] = *h;
            *at += 1;
        }
        let fixed = |k: f32, phi: Rgb| {
            [
                (k * phi.x + 0.5) as i64 as u64,
                (k * phi.y + 0.5) as i64 as u64,
                (k * phi.z + 0.5) as i64 as u64,
            ]
        };
        let (acc, deposits) = (&mut self.acc, &mut self.deposits);
        let sorted = &self.sorted[..self.hits.len()];
        if matches!(weight.kernel, Kernel::Box) {
            // The box kernel's weight is the same everywhere in its support:
            // one fixed-point conversion per photon, and each group of
            // entries adds it under the group's mask (`FlatSplat`); with
            // AVX2, the grid tests a group in one step.
            let flat = |h: &PhotonHit| fixed(weight.at(0.0), h.phi);
            let args = (grid, sorted, support, max_depth);
            if has_avx2() {
                // SAFETY: the CPU has AVX2.
                unsafe { splat_flat_avx2(args, flat, acc, deposits) }
            } else {
                splat_flat::<false>(args, flat, acc, deposits)
            }
        } else {
            for h in sorted {
                grid.for_each_near(h.p, h.n, support, |slot, depth, d2| {
                    if depth as u32 + h.depth <= max_depth {
                        let add = fixed(weight.at(d2), h.phi);
                        let a = &mut acc[slot];
                        a[0] += add[0];
                        a[1] += add[1];
                        a[2] += add[2];
                        *deposits += 1;
                    }
                });
            }
        }
        self.hits.clear();
    }
}

/// The box kernel's splat of `hits` (sorted), with AVX's grid tests if
/// `AVX`: `flat(h)` is hit `h`'s fixed-point contribution.
#[inline(always)]
fn splat_flat<const AVX: bool>(
    (grid, hits, support, max_depth): (&Grid, &[PhotonHit], f32, u32),
    flat: impl Fn(&PhotonHit) -> [u64; 3],
    acc: &mut [[u64; 3]],
    deposits: &mut u64,
) {
    for h in hits {
        // Entries deeper than this exceed `max_depth` with the photon's path.
        let deepest = max_depth.saturating_sub(h.depth);
        let splat = FlatSplat::<AVX>::new(grid, &mut acc[..], &mut *deposits, flat(h), deepest);
        grid.for_each_group_near::<AVX>(h.p, h.n, support, splat);
    }
}

/// [`splat_flat`] compiled for AVX2, with the grid's 8-wide tests.
///
/// # Safety
/// The CPU must have AVX2 ([`has_avx2`]).
#[cfg_attr(target_arch = "x86_64", target_feature(enable = "avx2"))]
unsafe fn splat_flat_avx2(
    args: (&Grid, &[PhotonHit], f32, u32),
    flat: impl Fn(&PhotonHit) -> [u64; 3],
    acc: &mut [[u64; 3]],
    deposits: &mut u64,
) {
    splat_flat::<true>(args, flat, acc, deposits)
}

/// A box-kernel splat of one photon: the same fixed-point contribution to
/// every entry it reaches whose path is at most `deepest` long; with `AVX`
/// (in code compiled for AVX2), four sums at a time.
struct FlatSplat<'a, const AVX: bool> {
    grid: &'a Grid,
    /// The sums, flattened: entry `e`'s are `3e .. 3e + 3`.
    acc: &'a mut [u64],
    deposits: &'a mut u64,
    /// What the entries add ([`Adds`]).
    adds: Adds,
    deepest: u32,
}

/// What a photon adds to a group's sums. Without AVX, for each pair of
/// entries `2k, 2k + 1` and each of the pair's four masks (bit 0: the
/// first passes, bit 1: the second), the pair's six sums (`[u64; 6]` at
/// `6 · mask`). With AVX, the contribution repeated over four entries'
/// twelve sums (`r g b r | g b r g | b r g b`), the pattern of every
/// four entries' sums.
#[repr(C, align(32))]
struct Adds([u64; 24]);

impl<'a, const AVX: bool> FlatSplat<'a, AVX> {
    fn new(
        grid: &'a Grid,
        acc: &'a mut [[u64; 3]],
        deposits: &'a mut u64,
        add: [u64; 3],
        deepest: u32,
    ) -> Self {
        let adds = Adds(std::array::from_fn(|i| {
            if AVX {
                add[i % 3]
            } else {
                let (mask, k) = (i / 6, i % 6);
                let pass = (mask >> (k / 3)) & 1;
                add[k % 3] & (pass as u64).wrapping_neg()
            }
        }));
        FlatSplat {
            grid,
            acc: acc.as_flattened_mut(),
            deposits,
            adds,
            deepest,
        }
    }
}

/// The number of set bits of each byte (no `popcnt` on baseline x86_64).
const ONES: [u8; 256] = {
    let mut t = [0u8; 256];
    let mut i = 0;
    while i < 256 {
        t[i] = (i as u32).count_ones() as u8;
        i += 1;
    }
    t
};

impl<const AVX: bool> Groups for FlatSplat<'_, AVX> {
    /// Adds the contribution to the group's passing entries under their
    /// masks: no branch per entry (how many of a group pass is
    /// unpredictable). With AVX, four contiguous sums at a time
    /// ([`add_masked_avx2`]); else a pair of entries' six sums at a time
    /// ([`add_masked_pairs`]).
    #[inline(always)]
    fn group(&mut self, j: usize, bits: u32, _: &[f32; LANES]) {
        let bits = if self.deepest < u8::MAX as u32 {
            self.grid.depth_mask(j, bits, self.deepest)
        } else {
            bits
        };
        let group: &mut [u64; 3 * LANES] =
            (&mut self.acc[3 * j..3 * (j + LANES)]).try_into().unwrap();
        #[cfg(target_arch = "x86_64")]
        if AVX {
            // SAFETY: `FlatSplat::<true>` runs only in code compiled for
            // AVX2 (`splat_flat_avx2`), on a CPU that has it.
            unsafe { add_masked_avx2(group, &self.adds, bits) };
        } else {
            add_masked_pairs(group, &self.adds, bits);
        }
        #[cfg(not(target_arch = "x86_64"))]
        add_masked_pairs(group, &self.adds, bits);
        *self.deposits += ONES[bits as usize & 0xFF] as u64;
    }
}

/// Adds the pair form of `adds` ([`Adds`]) to the group's sums, a pair of
/// entries at a time under the pair's two bits of `bits` (with SSE2, two
/// sums at a time).
#[inline(always)]
fn add_masked_pairs(group: &mut [u64; 3 * LANES], adds: &Adds, bits: u32) {
    for (k, pair) in group.chunks_exact_mut(6).enumerate() {
        let m = (bits >> (2 * k)) as usize & 3;
        let add: &[u64; 6] = adds.0[6 * m..6 * m + 6].try_into().unwrap();
        #[cfg(target_arch = "x86_64")]
        // SAFETY: SSE2 is part of every x86_64 target; `pair` and `add`
        // hold six u64 each (three 16-byte halves), `add` 16-byte aligned
        // (`Adds`, rows of 48 bytes), `pair` loaded and stored unaligned.
        unsafe {
            use std::arch::x86_64::*;
            let (a, b) = (
                pair.as_mut_ptr() as *mut __m128i,
                add.as_ptr() as *const __m128i,
            );
            for h in 0..3 {
                let sum = _mm_add_epi64(_mm_loadu_si128(a.add(h)), _mm_load_si128(b.add(h)));
                _mm_storeu_si128(a.add(h), sum);
            }
        }
        #[cfg(not(target_arch = "x86_64"))]
        for (a, b) in pair.iter_mut().zip(add) {
            *a += b;
        }
    }
}

/// For each of a group's six runs of four sums, the bit of the entry
/// whose sum each is (sum `s` is entry `s / 3`'s).
#[cfg(target_arch = "x86_64")]
#[repr(C, align(32))]
struct Owners([[u64; 4]; 6]);

#[cfg(target_arch = "x86_64")]
const OWNERS: Owners = {
    let mut t = [[0u64; 4]; 6];
    let mut s = 0;
    while s < 24 {
        t[s / 4][s % 4] = 1 << (s / 3);
        s += 1;
    }
    Owners(t)
};

/// Adds the pattern `adds` (AVX's form of [`Adds`]) to the group's 24
/// sums where their entry's bit of `bits` is set, four sums at a time:
/// each run's mask compares the bits with the run's owners ([`OWNERS`]).
///
/// # Safety
/// The CPU must have AVX2.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
#[inline]
unsafe fn add_masked_avx2(group: &mut [u64; 3 * LANES], adds: &Adds, bits: u32) {
    use std::arch::x86_64::*;
    let bits = _mm256_set1_epi64x(bits as i64);
    let a = group.as_mut_ptr() as *mut __m256i;
    // SAFETY: `group` holds six runs of four u64 (loaded and stored
    // unaligned); `OWNERS` and `adds` are 32-byte aligned with 32-byte rows.
    unsafe {
        for r in 0..6 {
            let owner = _mm256_load_si256(OWNERS.0[r].as_ptr() as *const __m256i);
            let pattern = _mm256_load_si256(adds.0[4 * (r % 3)..].as_ptr() as *const __m256i);
            let pass = _mm256_cmpeq_epi64(_mm256_and_si256(bits, owner), owner);
            let sum = _mm256_add_epi64(
                _mm256_loadu_si256(a.add(r)),
                _mm256_and_si256(pass, pattern),
            );
            _mm256_storeu_si256(a.add(r), sum);
        }
    }
}

/// Visible points that need more than a [`VisiblePoint`] at each splat
/// (a glossy lobe, a phase function: `points`, same index), in a grid of
/// their own that is built only when there are any, so scenes without them
/// do no work. Their factors are unbounded (a sharp lobe at grazing
/// angles, a peaked phase function), so the fixed-point sums are 128-bit
/// ([`WideSums`]): with the diffuse splat's unit (the largest diffuse
/// contribution is 2^32) they hold contributions up to 2^96 times that
/// without overflow.
pub(super) struct PointSet<P> {
    pub(super) vps: Vec<VisiblePoint>,
    pub(super) points: Vec<P>,
    pub(super) grid: Grid,
}

impl<P> PointSet<P> {
    /// `None` when there are no points (no work at all).
    pub(super) fn build(vps: Vec<VisiblePoint>, points: Vec<P>, support: f32) -> Option<Self> {
        if vps.is_empty() {
            return None;
        }
        let grid = Grid::build(&vps, support);
        Some(PointSet { vps, points, grid })
    }

    /// The extra data of grid entry `slot`.
    #[inline]
    pub(super) fn point(&self, slot: usize) -> &P {
        &self.points[self.grid.entry_vp[slot] as usize]
    }

    /// Adds the workers' summed estimates to `image` (`unit` = the fixed-point unit).
    pub(super) fn resolve<'a>(
        &self,
        partials: impl Iterator<Item = &'a WideSums> + Clone,
        unit: f64,
        image: &mut Image,
    ) {
        add_estimates(image, &self.grid, &self.vps, unit, |slot| {
            let mut s = [0u128; 3];
            for w in partials.clone() {
                (0..3).for_each(|c| s[c] = s[c].saturating_add(w.acc[slot][c]));
            }
            s.map(|v| v as f64)
        });
    }
}

/// One worker's 128-bit fixed-point sums per entry of a [`PointSet`]'s grid.
pub(super) struct WideSums {
    acc: Vec<[u128; 3]>,
    pub(super) deposits: u64,
}

impl WideSums {
    pub(super) fn new<P>(set: Option<&PointSet<P>>) -> WideSums {
        WideSums {
            acc: written_zeros(set.map_or(0, |s| s.grid.entry_vp.len())),
            deposits: 0,
        }
    }

    /// Adds contribution `c` (in fixed-point units) to entry `slot`;
    /// non-finite ones are dropped.
    #[inline]
    pub(super) fn add(&mut self, slot: usize, c: Rgb) {
        if !c.is_finite() {
            return;
        }
        let a = &mut self.acc[slot];
        a[0] = a[0].saturating_add((c.x + 0.5) as u128);
        a[1] = a[1].saturating_add((c.y + 0.5) as u128);
        a[2] = a[2].saturating_add((c.z + 0.5) as u128);
        self.deposits += 1;
    }
}

/// Adds each grid entry's estimate to its pixel: the visible point's weight
/// times its fixed-point sum over the workers, `sum(slot)`, times `unit`.
pub(super) fn add_estimates(
    image: &mut Image,
    grid: &Grid,
    vps: &[VisiblePoint],
    unit: f64,
    sum: impl Fn(usize) -> [f64; 3],
) {
    for (slot, &vp) in grid.entry_vp.iter().enumerate() {
        let v = &vps[vp as usize];
        let s = sum(slot);
        let px = 3 * v.pixel as usize;
        for (c, sc) in s.into_iter().enumerate() {
            image.data[px + c] += v.weight[c] * (sc * unit) as f32;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::math::vec3;

    /// Every form of the box splat's masked add (pairs of entries, and
    /// AVX2's runs of four sums where the CPU has it) adds a photon's
    /// contribution to exactly the entries whose bits are set, for every
    /// mask of a group and at any offset, and counts them as deposits.
    #[test]
    fn masked_adds_reach_exactly_the_passing_entries() {
        let vp = VisiblePoint {
            p: vec3(0.0, 0.0, 0.0),
            n: vec3(0.0, 0.0, 1.0),
            weight: vec3(1.0, 1.0, 1.0),
            pixel: 0,
            depth: 1,
        };
        let grid = Grid::build(&[vp], 1.0);
        let add = [0x1234_5678_9abc, 7, u64::from(u32::MAX) << 3];
        let entries = 2 * LANES + 3;
        let start: Vec<[u64; 3]> = (0..entries + LANES)
            .map(|e| [e as u64, 1000 + e as u64, 1 << 40 | e as u64])
            .collect();
        for j in [0, 1, 5, LANES + 3] {
            for bits in 0..1u32 << LANES {
                let mut want = start.clone();
                for l in 0..LANES {
                    if bits >> l & 1 == 1 {
                        (0..3).for_each(|c| want[j + l][c] += add[c]);
                    }
                }
                let run = |avx: bool| {
                    let (mut acc, mut deposits) = (start.clone(), 0);
                    if avx {
                        FlatSplat::<true>::new(&grid, &mut acc, &mut deposits, add, u32::MAX)
                            .group(j, bits, &[0.0; LANES]);
                    } else {
                        FlatSplat::<false>::new(&grid, &mut acc, &mut deposits, add, u32::MAX)
                            .group(j, bits, &[0.0; LANES]);
                    }
                    assert_eq!(acc, want, "avx {avx}, entries from {j}, mask {bits:#b}");
                    assert_eq!(deposits, bits.count_ones() as u64);
                };
                run(false);
                if has_avx2() {
                    run(true);
                }
            }
        }
    }
}
