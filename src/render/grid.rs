//! The visible points of an iteration in a uniform grid, and the
//! photon queries against it (paper Eq. 1's range search, reversed: each
//! photon hit finds the visible points within the kernel support).
//!
//! Cells are at least [`CELL_SIZE`] kernel supports wide, a whole number per
//! axis across the points' bounds; entries are stored in cell order as
//! per-axis columns, found through a dense cell array (a hash table when
//! the grid is sparse), and a query tests [`LANES`] entries at once: in one
//! AVX step where the caller was compiled for AVX2 (the box-kernel splat,
//! [`super::splat`], dispatches on [`has_avx2`]), else in two SSE steps, or
//! a portable loop off x86_64; all three agree bit for bit. The grid also
//! knows which cells are near an occupied one, so that a photon hit far from
//! every visible point is dropped as it is traced.
//!
//! The only `unsafe` code is the SIMD blocks of [`Grid::near`], whose
//! bounds are asserted before they run (the columns' equal length once,
//! when the grid is built).

use crate::math::Vec3;
use crate::scene::Rgb;
use rayon::prelude::*;

/// A visible point: where an eye sample first meets a non-delta surface.
#[derive(Clone, Copy)]
pub(super) struct VisiblePoint {
    pub(super) p: Vec3,
    /// Geometric normal on the viewer's side.
    pub(super) n: Vec3,
    /// Eye-path throughput times the BRDF value (albedo/π) and 1/spp.
    pub(super) weight: Rgb,
    pub(super) pixel: u32,
    /// Path segments from the camera to `p`.
    pub(super) depth: u32,
}

/// Entries tested at once (two SSE registers); the
/// per-entry arrays carry this many padding entries past the end so that a
/// run's last group can be loaded whole. Runs average about 7 entries, so
/// 8 lanes test most runs in one step.
pub(super) const LANES: usize = 8;

/// Smallest grid cell, in kernel supports. With the dense cell index,
/// cells of 1.25 supports cost 5-7 % fewer instructions in the splat than
/// cells of 1.5 on cornell-caustic (callgrind, 256x256 and 512x512, 300k
/// photons), 2 cost 8 % more, and 1 costs far more (a plane at the bounds
/// then spans two layers of cells). Above 1.2 a plane lying mid-cell is one
/// layer of cells for a photon on it (the query reaches 0.6 supports off
/// the plane).
const CELL_SIZE: f32 = 1.25;

/// Visible points in a uniform grid with cells of at least `CELL_SIZE`
/// kernel supports (a whole number per axis across the points' bounds),
/// sorted by cell; a [`CellIndex`] maps each cell to its run of entries
/// (an array over all cells, or for sparse grids a table of the occupied
/// ones by their full coordinates, so distinct cells never share an entry).
#[derive(Clone)]
pub(super) struct Grid {
    origin: Vec3,
    /// Reciprocal cell size per axis.
    inv_cell: Vec3,
    /// Which entries each cell holds.
    index: CellIndex,
    /// Entry positions, in cell order, plus `LANES` infinitely far pads.
    xs: Vec<f32>,
    ys: Vec<f32>,
    zs: Vec<f32>,
    /// Entry normals (on the viewer's side), plus zero pads.
    nx: Vec<f32>,
    ny: Vec<f32>,
    nz: Vec<f32>,
    /// Path segments from the camera to each entry (saturated at 255, which
    /// exceeds `MAX_BOUNCES` anyway).
    depth: Vec<u8>,
    /// The visible point of each entry.
    pub(super) entry_vp: Vec<u32>,
    /// The cells within one cell of an occupied one, unless the grid has
    /// more than `NEAR_CELLS_MAX` cells (then no hit is dropped early).
    near: Option<CellSet>,
    lo: Vec3,
    hi: Vec3,
}

/// Largest grid (in cells) for which [`Grid::near`] is kept: 16 MiB of bits.
const NEAR_CELLS_MAX: usize = 1 << 27;

/// A grid of at most this many cells per entry (plus [`DENSE_CELLS_MIN`])
/// indexes its cells directly; a sparser one hashes them.
const DENSE_CELLS_PER_ENTRY: usize = 8;
const DENSE_CELLS_MIN: usize = 1 << 16;

/// Where each cell's entries are. Entries are sorted by cell, x-major and
/// z-minor, in both forms.
#[derive(Clone)]
enum CellIndex {
    /// `start[c]` is the first entry of the cell with linear index `c`
    /// (`(x · dims[1] + y) · dims[2] + z`), and `start[c + 1]` its end; one
    /// array lookup per cell, and the cells along z in one column of the
    /// query are one run of entries (one scan, no lookup per cell).
    Dense { dims: [usize; 3], start: Vec<u32> },
    /// An open-addressing table of the occupied cells: key (see
    /// `cell_key`), first entry, end of entries; `u64::MAX` = empty. For
    /// sparse grids, whose dense array would be mostly empty.
    Hashed {
        table: Vec<(u64, u32, u32)>,
        mask: usize,
    },
}

/// A set of cells of a `dims` grid, one bit each.
#[derive(Clone)]
struct CellSet {
    dims: [usize; 3],
    bits: Vec<u64>,
}

impl CellSet {
    fn new(dims: [usize; 3]) -> CellSet {
        CellSet {
            dims,
            bits: vec![0; dims.iter().product::<usize>().div_ceil(64)],
        }
    }

    fn index(&self, c: [usize; 3]) -> usize {
        linear(c, self.dims)
    }

    /// Adds cell `c` and its 26 neighbours (those inside the grid).
    fn insert_around(&mut self, c: [usize; 3]) {
        let span = |k: usize| c[k].saturating_sub(1)..=(c[k] + 1).min(self.dims[k] - 1);
        for x in span(0) {
            for y in span(1) {
                for z in span(2) {
                    let i = self.index([x, y, z]);
                    self.bits[i / 64] |= 1 << (i % 64);
                }
            }
        }
    }

    /// Whether cell `c` is in the set (cells outside the grid are not).
    #[inline]
    fn contains(&self, c: [usize; 3]) -> bool {
        if (0..3).any(|k| c[k] >= self.dims[k]) {
            return false;
        }
        let i = self.index(c);
        self.bits[i / 64] >> (i % 64) & 1 != 0
    }
}

/// The cell size per axis for points within `lo..hi`: at least
/// [`CELL_SIZE`] supports, enlarged if the scene would need more than 2^20
/// cells per axis (keys hold 21 bits per axis, with room for the neighbours
/// outside the bounds). Each axis gets a whole number of cells across the
/// bounds, offset by half a cell, so that planes at the bounds (floors,
/// walls) lie mid-cell: a photon on such a plane then looks up one layer of
/// cells, not two.
fn fit_cells(lo: Vec3, hi: Vec3, support: f32) -> Vec3 {
    let min_cell = (CELL_SIZE * support).max((hi - lo).max_elem() / (1 << 20) as f32);
    let fit = |extent: f32| {
        let n = (extent / min_cell).floor().max(1.0);
        (extent / n).max(min_cell)
    };
    Vec3 {
        x: fit(hi.x - lo.x),
        y: fit(hi.y - lo.y),
        z: fit(hi.z - lo.z),
    }
}

/// Marks the neighbourhood of each occupied cell of `keyed` (entries
/// sorted by cell key) in `near`.
fn mark_near(keyed: &[(u64, u32)], near: &mut CellSet) {
    for run in keyed.chunk_by(|a, b| a.0 == b.0) {
        near.insert_around(key_cell(run[0].0));
    }
}

/// The index of the cells of a `dims` grid holding `keyed` (entries sorted
/// by cell key): dense if the grid has few cells per entry, else hashed.
fn cell_index(keyed: &[(u64, u32)], dims: [usize; 3]) -> CellIndex {
    let cells = dims.iter().product::<usize>();
    // Every entry's cell inside `dims` (so it is for finite points; a
    // hashed grid takes whatever else a scene produces).
    let inside = |&(key, _): &(u64, u32)| (0..3).all(|k| key_cell(key)[k] < dims[k]);
    if cells <= (DENSE_CELLS_PER_ENTRY * keyed.len() + DENSE_CELLS_MIN).min(DENSE_CELLS_MAX)
        && keyed.iter().all(inside)
    {
        // Counting the entries per cell, then a prefix sum: keys sort in
        // the same order as linear indices (x-major, z-minor).
        let mut start = vec![0u32; cells + 1];
        for &(key, _) in keyed {
            start[linear(key_cell(key), dims) + 1] += 1;
        }
        for c in 1..=cells {
            start[c] += start[c - 1];
        }
        return CellIndex::Dense { dims, start };
    }
    let occupied = keyed.chunk_by(|a, b| a.0 == b.0).count();
    let size = (2 * occupied).next_power_of_two().max(2);
    let mask = size - 1;
    let mut table = vec![(u64::MAX, 0u32, 0u32); size];
    let mut first = 0usize;
    for run in keyed.chunk_by(|a, b| a.0 == b.0) {
        let key = run[0].0;
        let mut slot = slot_of(key, mask);
        while table[slot].0 != u64::MAX {
            slot = (slot + 1) & mask;
        }
        table[slot] = (key, first as u32, (first + run.len()) as u32);
        first += run.len();
    }
    CellIndex::Hashed { table, mask }
}

/// Largest dense cell index: 256 MiB of `u32`.
const DENSE_CELLS_MAX: usize = 1 << 26;

/// The linear index of cell `c` of a `dims` grid.
#[inline]
fn linear(c: [usize; 3], dims: [usize; 3]) -> usize {
    (c[0] * dims[1] + c[1]) * dims[2] + c[2]
}

/// The coordinates of the cell with key `key`.
#[inline]
fn key_cell(key: u64) -> [usize; 3] {
    let c = |shift: u32| (key >> shift & 0x1F_FFFF) as usize;
    [c(42), c(21), c(0)]
}

/// Packs cell coordinates (each below 2^21 after offsetting) into a key.
#[inline]
fn cell_key(x: i32, y: i32, z: i32) -> u64 {
    ((x as u64 & 0x1F_FFFF) << 42) | ((y as u64 & 0x1F_FFFF) << 21) | (z as u64 & 0x1F_FFFF)
}

/// The range of entries of the cell with key `key` in a hashed index's
/// `table` (`mask`: its size minus one); empty if the cell holds none.
#[inline]
fn hashed_run(table: &[(u64, u32, u32)], mask: usize, key: u64) -> std::ops::Range<usize> {
    let mut slot = slot_of(key, mask);
    loop {
        let (k, s, e) = table[slot];
        if k == key {
            return s as usize..e as usize;
        }
        if k == u64::MAX {
            return 0..0;
        }
        slot = (slot + 1) & mask;
    }
}

#[inline]
fn slot_of(key: u64, mask: usize) -> usize {
    (key.wrapping_mul(0x9E37_79B9_7F4A_7C15) >> 32) as usize & mask
}

/// Whether this CPU has AVX2, for the splat's 8-wide grid tests (detected
/// once; always false off x86_64).
pub(super) fn has_avx2() -> bool {
    #[cfg(target_arch = "x86_64")]
    return std::is_x86_feature_detected!("avx2");
    #[cfg(not(target_arch = "x86_64"))]
    false
}

/// Cosine between a visible point's normal and a photon's surface normal
/// above which the photon counts: it must hit the same side of a surface of
/// nearly the same orientation (no light through thin walls or around
/// corners).
pub(super) const NORMAL_AGREEMENT: f32 = 0.8;

/// A visible point counts only within this fraction of the support from the
/// plane tangent to the photon's surface (a curved surface of curvature
/// radius ρ stays inside while the support is below 1.2 ρ; parallel surfaces
/// closer than the support, such as the two faces of a thin panel, do not
/// share photons).
pub(super) const PLANE_TOLERANCE: f32 = 0.6;

/// The per-entry arrays of a grid whose entries are `keyed` (sorted by
/// cell; the second of each pair is the visible point): positions and
/// normals, each followed by `LANES` pads (infinitely far, normal-less),
/// depths and visible points. In parallel, a column per task.
fn entry_columns(keyed: &[(u64, u32)], vps: &[VisiblePoint]) -> ([Vec<f32>; 6], Vec<u8>, Vec<u32>) {
    let part = |k: usize, v: &VisiblePoint| [v.p.x, v.p.y, v.p.z, v.n.x, v.n.y, v.n.z][k];
    let columns: Vec<Vec<f32>> = (0..6)
        .into_par_iter()
        .map(|k| {
            let pad = if k < 3 { f32::INFINITY } else { 0.0 };
            let mut col: Vec<f32> = keyed
                .par_iter()
                .map(|&(_, i)| part(k, &vps[i as usize]))
                .collect();
            col.extend(std::iter::repeat_n(pad, LANES));
            col
        })
        .collect();
    let (depth, entry_vp) = rayon::join(
        || {
            (keyed.par_iter())
                .map(|&(_, i)| vps[i as usize].depth.min(255) as u8)
                .collect()
        },
        || keyed.par_iter().map(|&(_, i)| i).collect(),
    );
    let columns = columns.try_into().expect("six columns");
    (columns, depth, entry_vp)
}

impl Grid {
    /// The grid over `vps`, built on the current rayon pool (the same grid
    /// on any thread count: the sort's keys are distinct).
    pub(super) fn build(vps: &[VisiblePoint], support: f32) -> Grid {
        let (lo, hi) = vps
            .par_iter()
            .fold(
                || (Vec3::splat(f32::INFINITY), Vec3::splat(f32::NEG_INFINITY)),
                |(lo, hi), v| (lo.min(v.p), hi.max(v.p)),
            )
            .reduce(
                || (Vec3::splat(f32::INFINITY), Vec3::splat(f32::NEG_INFINITY)),
                |a, b| (a.0.min(b.0), a.1.max(b.1)),
            );
        let cell = fit_cells(lo, hi, support);
        let inv_cell = Vec3 {
            x: 1.0 / cell.x,
            y: 1.0 / cell.y,
            z: 1.0 / cell.z,
        };
        let origin = lo - cell * 1.5;
        let key_of = |p: Vec3| {
            let c = (p - origin).mul_elem(inv_cell);
            cell_key(c.x as i32, c.y as i32, c.z as i32)
        };
        let mut keyed: Vec<(u64, u32)> = vps
            .par_iter()
            .enumerate()
            .map(|(i, v)| (key_of(v.p), i as u32))
            .collect();
        keyed.par_sort_unstable();
        let ([xs, ys, zs, nx, ny, nz], depth, entry_vp) = entry_columns(&keyed, vps);
        assert!(
            [&ys, &zs, &nx, &ny, &nz]
                .iter()
                .all(|c| c.len() == xs.len()),
            "grid columns of unequal length"
        );
        // Cells a photon may deposit from: the occupied ones and their
        // neighbours (a query reaches one support, under a cell, so at most
        // one cell further). Hits in any other cell are dropped as traced.
        let top = (hi + Vec3::splat(support) - origin).mul_elem(inv_cell);
        let dims = [top.x as usize + 2, top.y as usize + 2, top.z as usize + 2];
        let mut near =
            (dims.iter().product::<usize>() <= NEAR_CELLS_MAX).then(|| CellSet::new(dims));
        if let Some(set) = near.as_mut() {
            mark_near(&keyed, set);
        }
        Grid {
            near,
            origin,
            inv_cell,
            index: cell_index(&keyed, dims),
            xs,
            ys,
            zs,
            nx,
            ny,
            nz,
            depth,
            entry_vp,
            lo: lo - Vec3::splat(support),
            hi: hi + Vec3::splat(support),
        }
    }

    /// Whether a visible point can be within the support of `p` as far as
    /// the points' bounds tell.
    #[inline]
    fn reaches(&self, p: Vec3) -> bool {
        p.x >= self.lo.x
            && p.y >= self.lo.y
            && p.z >= self.lo.z
            && p.x <= self.hi.x
            && p.y <= self.hi.y
            && p.z <= self.hi.z
    }

    /// The cell of a photon hit at `p` (its linear index in a dense grid,
    /// its key in a hashed one), or `None` if no visible point
    /// can be within the support of it (outside the points' bounds, or in a
    /// cell not next to an occupied one). Touches only the small cell set,
    /// not the table: photon tracing stays free of the table's cache misses,
    /// and [`Grid::bucket`] resolves the keys later in one tight loop.
    #[inline]
    pub(super) fn cell(&self, p: Vec3) -> Option<u64> {
        if !self.reaches(p) {
            return None;
        }
        let c = (p - self.origin).mul_elem(self.inv_cell);
        let (x, y, z) = (c.x as i32, c.y as i32, c.z as i32);
        let c = [x as usize, y as usize, z as usize];
        match (&self.near, &self.index) {
            (Some(set), _) if !set.contains(c) => None,
            (_, CellIndex::Dense { dims, .. }) => Some(linear(c, *dims) as u64),
            _ => Some(cell_key(x, y, z)),
        }
    }

    /// The splatting bucket of a cell from [`Grid::cell`]: the first
    /// entry of the cell (or, in a hashed grid, the entry count if it holds
    /// none; neighbouring cells may). Hits sorted by bucket visit the
    /// entries in order.
    #[inline]
    pub(super) fn bucket(&self, cell: u64) -> u32 {
        match &self.index {
            CellIndex::Dense { start, .. } => start[cell as usize],
            CellIndex::Hashed { table, mask } => {
                let run = hashed_run(table, *mask, cell);
                if run.is_empty() {
                    self.entry_vp.len() as u32
                } else {
                    run.start as u32
                }
            }
        }
    }

    /// Calls `f(entry, depth, d²)` for every visible point within `support`
    /// of `p` that lies on a surface like the photon's: normal within
    /// `NORMAL_AGREEMENT` of `n` (same side) and within
    /// `PLANE_TOLERANCE · support` of the plane through `p` normal to `n`.
    #[inline]
    pub(super) fn for_each_near(
        &self,
        p: Vec3,
        n: Vec3,
        support: f32,
        f: impl FnMut(usize, u8, f32),
    ) {
        self.for_each_group_near::<false>(p, n, support, self.per_entry(f));
    }

    /// [`Grid::for_each_near`] a group of [`LANES`] entries at a time:
    /// calls `f.group(j, bits, d²)` for groups `j .. j + LANES` with bit `l`
    /// set for each entry `j + l` that passes (never for entries past the
    /// table's end: their bits are clear), `d²` their squared distances.
    /// With AVX's 8-wide tests if `AVX`: only from code compiled for AVX2
    /// ([`crate::render::splat`]'s dispatch, after [`has_avx2`]), where
    /// they inline.
    #[inline(always)]
    pub(super) fn for_each_group_near<const AVX: bool>(
        &self,
        p: Vec3,
        n: Vec3,
        support: f32,
        mut f: impl Groups,
    ) {
        let slab = PLANE_TOLERANCE * support;
        let query = Query {
            p,
            n,
            r2: support * support,
            slab,
            agree: NORMAL_AGREEMENT,
        };
        // A point d with |d| < support and |n·d| <= slab has, along axis i,
        // |d_i| <= slab |n_i| + support sqrt(1 − n_i²): only those cells are visited.
        let reach =
            |ni: f32| (slab * ni.abs() + support * (1.0 - ni * ni).max(0.0).sqrt()).min(support);
        let ext = Vec3 {
            x: reach(n.x),
            y: reach(n.y),
            z: reach(n.z),
        };
        self.visit::<AVX>(&query, ext, &mut f);
    }

    /// Calls `f(entry, depth, d²)` for every visible point within `support`
    /// of `p`, whatever its normal: the query of points in a medium (whose
    /// normals are zero, so the plane and normal tests always pass).
    #[inline]
    pub(super) fn for_each_within(&self, p: Vec3, support: f32, f: impl FnMut(usize, u8, f32)) {
        let query = Query {
            p,
            n: Vec3::ZERO,
            r2: support * support,
            slab: 0.0,
            agree: -1.0,
        };
        self.visit::<false>(&query, Vec3::splat(support), &mut self.per_entry(f));
    }

    /// The group callback that calls `f(entry, depth, d²)` for each
    /// passing entry of a group, in lane order.
    #[inline(always)]
    fn per_entry(
        &self,
        mut f: impl FnMut(usize, u8, f32),
    ) -> impl FnMut(usize, u32, &[f32; LANES]) {
        move |j, mut bits, d2| {
            while bits != 0 {
                let l = bits.trailing_zeros() as usize;
                bits &= bits - 1;
                f(j + l, self.depth[j + l], d2[l]);
            }
        }
    }

    /// The entries of the cells that the box `p ± ext` overlaps that pass `q`.
    #[inline]
    fn visit<const AVX: bool>(&self, q: &Query, ext: Vec3, f: &mut impl Groups) {
        if !self.reaches(q.p) {
            return;
        }
        let a = (q.p - ext - self.origin).mul_elem(self.inv_cell);
        let b = (q.p + ext - self.origin).mul_elem(self.inv_cell);
        match &self.index {
            CellIndex::Dense { dims, start } => {
                // Inside the points' bounds the box stays inside the grid;
                // the clamps only guard against rounding.
                let span = |a: f32, b: f32, k: usize| a as usize..=(b as usize).min(dims[k] - 1);
                let zs = span(a.z, b.z, 2);
                for x in span(a.x, b.x, 0) {
                    for y in span(a.y, b.y, 1) {
                        let c = linear([x, y, 0], *dims);
                        let run = start[c + zs.start()] as usize..start[c + zs.end() + 1] as usize;
                        self.scan::<AVX>(run, q, f);
                    }
                }
            }
            CellIndex::Hashed { table, mask } => {
                for x in a.x as i32..=b.x as i32 {
                    for y in a.y as i32..=b.y as i32 {
                        for z in a.z as i32..=b.z as i32 {
                            let run = hashed_run(table, *mask, cell_key(x, y, z));
                            self.scan::<AVX>(run, q, f);
                        }
                    }
                }
            }
        }
    }

    /// The groups of entries of `run` with entries that pass `q`. Always
    /// inlined: called from two places in `visit`, it was sometimes left out
    /// of line, which cost the splat 5-10 %.
    #[inline(always)]
    fn scan<const AVX: bool>(&self, run: std::ops::Range<usize>, q: &Query, f: &mut impl Groups) {
        let mut j = run.start;
        while j < run.end {
            let (bits, d2) = self.near::<AVX>(j, q);
            // Lanes past the run's end are masked off.
            let bits = bits & ((1u32 << (run.end - j).min(LANES)) - 1);
            if bits != 0 {
                f.group(j, bits, &d2);
            }
            j += LANES;
        }
    }

    /// The bits of `bits` whose entries `j + l` are at most `deepest`
    /// path segments from the camera.
    #[inline]
    pub(super) fn depth_mask(&self, j: usize, mut bits: u32, deepest: u32) -> u32 {
        let mut keep = 0;
        while bits != 0 {
            let l = bits.trailing_zeros();
            bits &= bits - 1;
            if self.depth[j + l as usize] as u32 <= deepest {
                keep |= 1 << l;
            }
        }
        keep
    }

    /// Tests entries `j .. j + LANES` against a query: bit `l` is set if
    /// entry `j + l` is within `r2` of `p`, within `slab` of the plane
    /// through `p` normal to `n` and has a normal within `q.agree` of `n`
    /// (cosine); also returns the squared distances.
    /// Entries past the end are the infinitely far, normal-less pads.
    /// All forms compute the same operations in the same order (no fused
    /// multiply-add), so they agree bit for bit.
    #[inline(always)]
    fn near<const AVX: bool>(&self, j: usize, q: &Query) -> (u32, [f32; LANES]) {
        // The six columns have the same length (asserted in `Grid::build`,
        // never changed after): one bound covers them all.
        let end = j + LANES;
        assert!(
            end <= self.xs.len(),
            "grid columns shorter than entry {end}"
        );
        #[cfg(target_arch = "x86_64")]
        {
            if AVX {
                // SAFETY: only reached where AVX2 was detected; entries
                // j..j+8 exist in every column (asserted above).
                return unsafe { self.near_avx(j, q) };
            }
            // SAFETY: SSE2 is part of every x86_64 target; entries j..j+8
            // exist in every column (asserted above).
            let (lo, d_lo) = unsafe { self.near_sse(j, q) };
            let (hi, d_hi) = unsafe { self.near_sse(j + 4, q) };
            let mut d2 = [0.0f32; LANES];
            d2[..4].copy_from_slice(&d_lo);
            d2[4..].copy_from_slice(&d_hi);
            (lo | hi << 4, d2)
        }
        #[cfg(not(target_arch = "x86_64"))]
        self.near_scalar(j, q)
    }

    /// [`Grid::near`] for entries `j .. j + 4` with SSE.
    ///
    /// # Safety
    /// `j + 4` must not exceed the arrays' length.
    #[cfg(target_arch = "x86_64")]
    unsafe fn near_sse(&self, j: usize, q: &Query) -> (u32, [f32; 4]) {
        use std::arch::x86_64::*;
        // SAFETY: SSE2 is part of every x86_64 target; the caller
        // guarantees that 4 entries at j exist.
        unsafe {
            let load = |v: &[f32]| _mm_loadu_ps(v.as_ptr().add(j));
            let dx = _mm_sub_ps(load(&self.xs), _mm_set1_ps(q.p.x));
            let dy = _mm_sub_ps(load(&self.ys), _mm_set1_ps(q.p.y));
            let dz = _mm_sub_ps(load(&self.zs), _mm_set1_ps(q.p.z));
            let (nx, ny, nz) = (_mm_set1_ps(q.n.x), _mm_set1_ps(q.n.y), _mm_set1_ps(q.n.z));
            let d2 = _mm_add_ps(
                _mm_add_ps(_mm_mul_ps(dx, dx), _mm_mul_ps(dy, dy)),
                _mm_mul_ps(dz, dz),
            );
            let h = _mm_add_ps(
                _mm_add_ps(_mm_mul_ps(dx, nx), _mm_mul_ps(dy, ny)),
                _mm_mul_ps(dz, nz),
            );
            let h = _mm_andnot_ps(_mm_set1_ps(-0.0), h);
            let agree = _mm_add_ps(
                _mm_add_ps(
                    _mm_mul_ps(load(&self.nx), nx),
                    _mm_mul_ps(load(&self.ny), ny),
                ),
                _mm_mul_ps(load(&self.nz), nz),
            );
            let ok = _mm_and_ps(
                _mm_and_ps(
                    _mm_cmplt_ps(d2, _mm_set1_ps(q.r2)),
                    _mm_cmple_ps(h, _mm_set1_ps(q.slab)),
                ),
                _mm_cmpgt_ps(agree, _mm_set1_ps(q.agree)),
            );
            let mut out = [0.0f32; 4];
            _mm_storeu_ps(out.as_mut_ptr(), d2);
            (_mm_movemask_ps(ok) as u32, out)
        }
    }

    /// [`Grid::near`] for entries `j .. j + 8` with AVX, in the same
    /// operations as [`Grid::near_sse`] (ordered comparisons, as SSE's).
    ///
    /// # Safety
    /// The CPU must have AVX; `j + 8` must not exceed the arrays' length.
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx")]
    #[inline]
    unsafe fn near_avx(&self, j: usize, q: &Query) -> (u32, [f32; LANES]) {
        use std::arch::x86_64::*;
        // SAFETY: the caller guarantees AVX and that 8 entries at j exist.
        unsafe {
            let load = |v: &[f32]| _mm256_loadu_ps(v.as_ptr().add(j));
            let dx = _mm256_sub_ps(load(&self.xs), _mm256_set1_ps(q.p.x));
            let dy = _mm256_sub_ps(load(&self.ys), _mm256_set1_ps(q.p.y));
            let dz = _mm256_sub_ps(load(&self.zs), _mm256_set1_ps(q.p.z));
            let (nx, ny, nz) = (
                _mm256_set1_ps(q.n.x),
                _mm256_set1_ps(q.n.y),
                _mm256_set1_ps(q.n.z),
            );
            let d2 = _mm256_add_ps(
                _mm256_add_ps(_mm256_mul_ps(dx, dx), _mm256_mul_ps(dy, dy)),
                _mm256_mul_ps(dz, dz),
            );
            let h = _mm256_add_ps(
                _mm256_add_ps(_mm256_mul_ps(dx, nx), _mm256_mul_ps(dy, ny)),
                _mm256_mul_ps(dz, nz),
            );
            let h = _mm256_andnot_ps(_mm256_set1_ps(-0.0), h);
            let agree = _mm256_add_ps(
                _mm256_add_ps(
                    _mm256_mul_ps(load(&self.nx), nx),
                    _mm256_mul_ps(load(&self.ny), ny),
                ),
                _mm256_mul_ps(load(&self.nz), nz),
            );
            let ok = _mm256_and_ps(
                _mm256_and_ps(
                    _mm256_cmp_ps::<_CMP_LT_OQ>(d2, _mm256_set1_ps(q.r2)),
                    _mm256_cmp_ps::<_CMP_LE_OQ>(h, _mm256_set1_ps(q.slab)),
                ),
                _mm256_cmp_ps::<_CMP_GT_OQ>(agree, _mm256_set1_ps(q.agree)),
            );
            let mut out = [0.0f32; LANES];
            _mm256_storeu_ps(out.as_mut_ptr(), d2);
            (_mm256_movemask_ps(ok) as u32, out)
        }
    }

    /// The portable form of [`Grid::near`] (and its reference in tests).
    #[cfg(any(test, not(target_arch = "x86_64")))]
    fn near_scalar(&self, j: usize, q: &Query) -> (u32, [f32; LANES]) {
        let mut bits = 0;
        let mut out = [0.0f32; LANES];
        for (l, d2) in out.iter_mut().enumerate() {
            let e = j + l;
            let d = Vec3 {
                x: self.xs[e] - q.p.x,
                y: self.ys[e] - q.p.y,
                z: self.zs[e] - q.p.z,
            };
            let m = Vec3 {
                x: self.nx[e],
                y: self.ny[e],
                z: self.nz[e],
            };
            *d2 = d.length_squared();
            if *d2 < q.r2 && same_surface(q.n, d, m, q.slab, q.agree) {
                bits |= 1 << l;
            }
        }
        (bits, out)
    }
}

/// Whether a visible point at offset `d` from a photon, with normal `m`,
/// is on the photon's surface: within `slab` of the plane through the
/// photon normal to its normal `n`, and `m` within `agree` (cosine) of `n`.
/// The test of every photon query, here and in the gather of the local
/// radius modes (`super::local`).
#[inline]
pub(super) fn same_surface(n: Vec3, d: Vec3, m: Vec3, slab: f32, agree: f32) -> bool {
    n.dot(d).abs() <= slab && m.dot(n) > agree
}

/// What a query does with each group of entries that has some passing
/// ([`Grid::for_each_group_near`]): a closure, or a type whose `group` is
/// forced inline where a closure would not be.
pub(super) trait Groups {
    /// Entries `j + l` for the bits `l` set in `bits` pass; `d2` holds the
    /// squared distances of the group's entries.
    fn group(&mut self, j: usize, bits: u32, d2: &[f32; LANES]);
}

impl<F: FnMut(usize, u32, &[f32; LANES])> Groups for F {
    #[inline(always)]
    fn group(&mut self, j: usize, bits: u32, d2: &[f32; LANES]) {
        self(j, bits, d2)
    }
}

/// A photon's query of the grid.
struct Query {
    p: Vec3,
    /// The photon's surface normal (unit).
    n: Vec3,
    r2: f32,
    slab: f32,
    /// Smallest accepted cosine between the entry's normal and `n`.
    agree: f32,
}

#[cfg(test)]
#[path = "grid_tests.rs"]
mod tests;
