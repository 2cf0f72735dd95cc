//! A static k-d tree over one iteration's stored photons, for the local
//! reference radii of `--radius-mode knn|footprint` ([`super::local`]):
//! the distance to the k-th nearest photon (paper Sec. 4.3, the third way
//! to choose a reference radius) and the photons within a radius. Built
//! only in those modes; the global mode splats instead ([`super::splat`]).
//!
//! The tree splits its widest axis at the median, down to leaves of at most
//! [`LEAF`] photons; recursion is bounded by the depth of the balanced tree
//! (log2(n / LEAF), rounded up). Building is parallel and deterministic: the
//! same photons in the same order give the same tree on any thread count,
//! and a query visits its photons in the same order every time.

use crate::math::Vec3;
use rayon::prelude::*;
use std::collections::BinaryHeap;

/// Largest number of photons in a leaf.
const LEAF: usize = 8;

/// Subtrees with more items than this are built in parallel.
const PARALLEL: usize = 1 << 14;

/// Items with positions in a k-d tree. Its shape depends only on the item
/// count: every split halves its range (the left half gets `len / 2`
/// items), down to `depth` levels, where each leaf holds at most [`LEAF`];
/// the split nodes are stored in pre-order, so that the left child of node
/// `i` at level `l` is `i + 1` and the right one `i + 2^(depth − l − 1)`.
pub(super) struct KdTree<T> {
    items: Vec<T>,
    pos: Vec<Vec3>,
    /// Per split node: the axis and the coordinate that divides its halves
    /// (left ≤ split ≤ right).
    axis: Vec<u8>,
    split: Vec<f32>,
    depth: u32,
}

/// Levels of splits for `n` items: the fewest that leave at most `LEAF`
/// items in every leaf.
fn depth_for(n: usize) -> u32 {
    let mut d = 0;
    while n.div_ceil(1 << d) > LEAF {
        d += 1;
    }
    d
}

impl<T: Copy + Send + Sync> KdTree<T> {
    /// The tree over `items` at positions `pos(item)` (non-finite positions
    /// are dropped: they could never be near anything).
    pub(super) fn build(items: Vec<T>, pos: impl Fn(&T) -> Vec3 + Sync) -> KdTree<T> {
        let mut recs: Vec<(Vec3, u32)> = items
            .par_iter()
            .enumerate()
            .map(|(i, t)| (pos(t), i as u32))
            .filter(|(p, _)| p.is_finite())
            .collect();
        let depth = depth_for(recs.len());
        let nodes = (1usize << depth) - 1;
        let (mut axis, mut split) = (vec![3u8; nodes], vec![0.0f32; nodes]);
        build_level(&mut recs, depth, &mut axis, &mut split);
        KdTree {
            items: recs.par_iter().map(|&(_, i)| items[i as usize]).collect(),
            pos: recs.iter().map(|&(p, _)| p).collect(),
            axis,
            split,
            depth,
        }
    }

    #[cfg(test)]
    pub(super) fn len(&self) -> usize {
        self.items.len()
    }

    /// The squared distance to the k-th nearest item to `q` (`k` ≥ 1),
    /// or `None` if fewer than `k` items are closer than `sqrt(max_d2)`.
    pub(super) fn kth_nearest_d2(&self, q: Vec3, k: usize, max_d2: f32) -> Option<f32> {
        if self.items.is_empty() || k == 0 {
            return None;
        }
        // A max-heap of the k smallest squared distances so far (their
        // bits order as the non-negative floats they are).
        let mut heap = BinaryHeap::with_capacity(k.min(self.items.len()) + 1);
        let span = Span {
            node: 0,
            level: 0,
            lo: 0,
            hi: self.items.len(),
        };
        self.nearest(span, q, k, max_d2, &mut heap);
        (heap.len() == k).then(|| f32::from_bits(*heap.peek().unwrap()))
    }

    fn nearest(&self, s: Span, q: Vec3, k: usize, max_d2: f32, heap: &mut BinaryHeap<u32>) {
        let bound = |heap: &BinaryHeap<u32>| {
            if heap.len() == k {
                f32::from_bits(*heap.peek().unwrap())
            } else {
                max_d2
            }
        };
        if s.level == self.depth {
            for p in &self.pos[s.lo..s.hi] {
                let d2 = (*p - q).length_squared();
                if d2 < bound(heap) {
                    heap.push(d2.to_bits());
                    if heap.len() > k {
                        heap.pop();
                    }
                }
            }
            return;
        }
        let off = q[self.axis[s.node] as usize] - self.split[s.node];
        let (left, right) = s.children(self.depth);
        let (near, far) = if off < 0.0 {
            (left, right)
        } else {
            (right, left)
        };
        self.nearest(near, q, k, max_d2, heap);
        if off * off < bound(heap) {
            self.nearest(far, q, k, max_d2, heap);
        }
    }

    /// Calls `f(item, d²)` for every item closer than `sqrt(r2)` to `q`.
    pub(super) fn for_each_within(&self, q: Vec3, r2: f32, mut f: impl FnMut(&T, f32)) {
        let root = Span {
            node: 0,
            level: 0,
            lo: 0,
            hi: self.items.len(),
        };
        self.within(root, q, r2, &mut f);
    }

    fn within(&self, s: Span, q: Vec3, r2: f32, f: &mut impl FnMut(&T, f32)) {
        if s.level == self.depth {
            for (p, t) in self.pos[s.lo..s.hi].iter().zip(&self.items[s.lo..s.hi]) {
                let d2 = (*p - q).length_squared();
                if d2 < r2 {
                    f(t, d2);
                }
            }
            return;
        }
        let off = q[self.axis[s.node] as usize] - self.split[s.node];
        let (left, right) = s.children(self.depth);
        if off < 0.0 || off * off < r2 {
            self.within(left, q, r2, f);
        }
        if off >= 0.0 || off * off < r2 {
            self.within(right, q, r2, f);
        }
    }
}

/// A node in a query: its index among the split nodes, its level, and its
/// items `lo..hi`.
#[derive(Clone, Copy)]
struct Span {
    node: usize,
    level: u32,
    lo: usize,
    hi: usize,
}

impl Span {
    fn children(self, depth: u32) -> (Span, Span) {
        let mid = self.lo + (self.hi - self.lo) / 2;
        let level = self.level + 1;
        let left = Span {
            node: self.node + 1,
            level,
            lo: self.lo,
            hi: mid,
        };
        let right = Span {
            node: self.node + (1 << (depth - level)),
            level,
            lo: mid,
            hi: self.hi,
        };
        (left, right)
    }
}

/// Splits `recs` (positions and item indices) for a subtree of `levels`
/// levels whose split nodes are `axis`/`split` (pre-order): the widest axis
/// of the items' bounds, at the median, so that each half is contiguous.
fn build_level(recs: &mut [(Vec3, u32)], levels: u32, axis: &mut [u8], split: &mut [f32]) {
    if levels == 0 {
        return;
    }
    let (mut a, mut b) = (Vec3::splat(f32::INFINITY), Vec3::splat(f32::NEG_INFINITY));
    for (p, _) in recs.iter() {
        a = a.min(*p);
        b = b.max(*p);
    }
    let e = b - a;
    let k = if e.x >= e.y && e.x >= e.z {
        0
    } else if e.y >= e.z {
        1
    } else {
        2
    };
    let mid = recs.len() / 2;
    if !recs.is_empty() {
        recs.select_nth_unstable_by(mid.min(recs.len() - 1), |x, y| x.0[k].total_cmp(&y.0[k]));
    }
    axis[0] = k as u8;
    split[0] = recs.get(mid).map_or(0.0, |r| r.0[k]);
    let (left, right) = recs.split_at_mut(mid);
    let half = (1usize << (levels - 1)) - 1;
    let (la, ra) = axis[1..].split_at_mut(half);
    let (ls, rs) = split[1..].split_at_mut(half);
    if left.len() + right.len() > PARALLEL {
        rayon::join(
            || build_level(left, levels - 1, la, ls),
            || build_level(right, levels - 1, ra, rs),
        );
    } else {
        build_level(left, levels - 1, la, ls);
        build_level(right, levels - 1, ra, rs);
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::math::vec3;
    use crate::render::sampling::Rng;
    use proptest::prelude::{ProptestConfig, prop_assert_eq, proptest};

    /// Points on two axis-aligned planes (many equal coordinates), in a
    /// cluster, and scattered, as photons lie.
    fn points(seed: u64, n: usize) -> Vec<Vec3> {
        let mut r = Rng::new(seed, 0, 0);
        (0..n)
            .map(|i| {
                let (u, v) = r.f32x2();
                match i % 4 {
                    0 => vec3(u, 0.0, v),
                    1 => vec3(0.0, u, v),
                    2 => vec3(0.5, 0.5, 0.5) + vec3(u, v, r.f32()) * 0.01,
                    _ => vec3(u, v, r.f32()),
                }
            })
            .collect()
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(32))]
        /// The k-th nearest distance and the items within a radius are
        /// exactly what a brute-force scan finds.
        #[test]
        fn queries_agree_with_brute_force(seed in 0u64..10_000, n in 0usize..2000, k in 1usize..120) {
            let pts = points(seed, n);
            let tree = KdTree::build((0..n as u32).collect(), |&i| pts[i as usize]);
            prop_assert_eq!(tree.len(), n);
            let mut r = Rng::new(seed, 1, 0);
            for _ in 0..50 {
                let q = vec3(r.f32(), r.f32(), r.f32()) * 1.2 - Vec3::splat(0.1);
                let max_d2 = r.f32() * 0.5;
                let mut d2: Vec<f32> = pts.iter().map(|p| (*p - q).length_squared()).collect();
                d2.sort_by(f32::total_cmp);
                let want = (d2.len() >= k && d2[k - 1] < max_d2).then(|| d2[k - 1]);
                prop_assert_eq!(tree.kth_nearest_d2(q, k, max_d2), want);
                let r2 = r.f32() * 0.05;
                let mut got = Vec::new();
                tree.for_each_within(q, r2, |&i, d| got.push((i, d.to_bits())));
                got.sort_unstable();
                let want: Vec<_> = (0..n as u32)
                    .filter_map(|i| {
                        let d = (pts[i as usize] - q).length_squared();
                        (d < r2).then_some((i, d.to_bits()))
                    })
                    .collect();
                prop_assert_eq!(got, want);
            }
        }
    }

    #[test]
    fn coincident_and_non_finite_points() {
        let tree = KdTree::build(vec![(); 100], |_| Vec3::ONE);
        assert_eq!(tree.kth_nearest_d2(Vec3::ONE, 100, 1.0), Some(0.0));
        assert_eq!(tree.kth_nearest_d2(Vec3::ONE, 101, 1.0), None);
        let nan = KdTree::build(vec![0u8; 3], |_| Vec3::splat(f32::NAN));
        assert_eq!(nan.len(), 0);
        assert_eq!(nan.kth_nearest_d2(Vec3::ZERO, 1, 1.0), None);
    }
}
