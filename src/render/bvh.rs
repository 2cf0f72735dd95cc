//! Ray intersection: triangles and analytic spheres under one bounding
//! volume hierarchy (binned SAH, 12 bins, built binary and collapsed into
//! 4-wide nodes whose four child boxes a ray tests at once), in
//! `f32`, with hit points offset along the geometric normal by an amount
//! scaled to their magnitude so that continuing rays do not hit their own
//! surface.

use super::tri4::Tri4;
use crate::math::{Vec3, vec3};

#[derive(Clone, Copy, Debug)]
pub struct Ray {
    pub o: Vec3,
    pub d: Vec3,
}

impl Ray {
    /// The ray leaving surface point `p` (geometric normal `n`) in
    /// direction `d`, its origin moved off the surface by [`offset_origin`].
    #[inline]
    pub fn leaving(p: Vec3, n: Vec3, d: Vec3) -> Ray {
        Ray {
            o: offset_origin(p, n, d),
            d,
        }
    }
}

/// A primitive: a triangle (`p0`, edges) or a sphere, tagged with its shape
/// and, for triangles, its index inside the shape's mesh.
#[derive(Clone, Copy, Debug)]
pub enum Prim {
    Triangle {
        p0: Vec3,
        e1: Vec3,
        e2: Vec3,
        shape: u32,
        index: u32,
    },
    Sphere {
        center: Vec3,
        radius: f32,
        shape: u32,
    },
}

impl Prim {
    pub fn bounds(&self) -> (Vec3, Vec3) {
        match *self {
            Prim::Triangle { p0, e1, e2, .. } => {
                let (p1, p2) = (p0 + e1, p0 + e2);
                (p0.min(p1).min(p2), p0.max(p1).max(p2))
            }
            Prim::Sphere { center, radius, .. } => {
                (center - Vec3::splat(radius), center + Vec3::splat(radius))
            }
        }
    }

    pub fn shape(&self) -> u32 {
        match *self {
            Prim::Triangle { shape, .. } | Prim::Sphere { shape, .. } => shape,
        }
    }

    /// Distance along the ray to the nearest hit in (0, tmax), with the
    /// triangle's barycentrics (b1, b2).
    #[inline]
    pub fn intersect(&self, ray: &Ray, tmax: f32) -> Option<(f32, f32, f32)> {
        match *self {
            Prim::Triangle { p0, e1, e2, .. } => {
                // Möller–Trumbore.
                let pv = ray.d.cross(e2);
                let det = e1.dot(pv);
                if det.abs() < 1e-20 {
                    return None;
                }
                let inv = 1.0 / det;
                let tv = ray.o - p0;
                let b1 = tv.dot(pv) * inv;
                if !(0.0..=1.0).contains(&b1) {
                    return None;
                }
                let qv = tv.cross(e1);
                let b2 = ray.d.dot(qv) * inv;
                if b2 < 0.0 || b1 + b2 > 1.0 {
                    return None;
                }
                let t = e2.dot(qv) * inv;
                (t > 0.0 && t < tmax).then_some((t, b1, b2))
            }
            Prim::Sphere { center, radius, .. } => {
                // Solve |o + t d − c|² = r² with the numerically stable form.
                let oc = ray.o - center;
                let b = oc.dot(ray.d);
                let c = oc.length_squared() - radius * radius;
                // Discriminant via the closest-approach vector (less cancellation).
                let f = oc - ray.d * b;
                let disc = radius * radius - f.length_squared();
                if disc < 0.0 {
                    return None;
                }
                let q = -b - disc.sqrt().copysign(b);
                let (t0, t1) = if q != 0.0 { (c / q, q) } else { (0.0, 0.0) };
                let (t0, t1) = if t0 < t1 { (t0, t1) } else { (t1, t0) };
                let t = if t0 > 0.0 { t0 } else { t1 };
                (t > 0.0 && t < tmax).then_some((t, 0.0, 0.0))
            }
        }
    }
}

#[derive(Clone, Copy, Debug)]
struct Node {
    min: Vec3,
    max: Vec3,
    /// Leaf: first primitive; interior: index of the left child (right = +1).
    first: u32,
    /// Number of primitives; 0 for interior nodes.
    count: u32,
}

/// A hit: distance, primitive index and triangle barycentrics.
#[derive(Clone, Copy, Debug)]
pub struct Hit {
    pub t: f32,
    pub prim: u32,
    pub b1: f32,
    pub b2: f32,
}

/// A node of the 4-wide tree that rays traverse: the boxes of up to four
/// children, one array per axis and side, tested against a ray at once.
#[derive(Clone, Copy, Debug)]
#[repr(C, align(16))]
struct Node4 {
    /// `min[axis][child]`, `max[axis][child]`.
    min: [[f32; 4]; 3],
    max: [[f32; 4]; 3],
    /// Interior child: its node index; leaf child: its [`Leaf`].
    child: [u32; 4],
    /// Primitives of a leaf child; 0 for an interior child.
    count: [u32; 4],
    /// Bit k set if child k exists.
    valid: u32,
}

/// A leaf's primitives, `first .. first + count` of the tree's order, its
/// triangles first: those are `tris`, packed four at a time from
/// `packet` on, and the rest (spheres) are tested one by one.
#[derive(Clone, Copy, Debug)]
struct Leaf {
    first: u32,
    count: u32,
    tris: u32,
    packet: u32,
}

/// The acceleration structure over a scene's primitives: built as a binary
/// SAH tree, then collapsed into 4-wide nodes for traversal, with each
/// leaf's triangles in packets of four ([`Tri4`]).
pub struct Bvh {
    pub prims: Vec<Prim>,
    /// The box around every primitive.
    bounds: (Vec3, Vec3),
    wide: Vec<Node4>,
    leaves: Vec<Leaf>,
    packets: Vec<Tri4>,
}

const BINS: usize = 12;
/// Nodes with this many primitives or fewer always become leaves.
const LEAF: usize = 2;
/// Cost of visiting a node relative to one primitive test (SAH).
const TRAVERSAL_COST: f32 = 0.3;

fn area(min: Vec3, max: Vec3) -> f32 {
    let d = (max - min).max(Vec3::ZERO);
    2.0 * (d.x * d.y + d.y * d.z + d.z * d.x)
}

/// Deepest level of the binary tree (the root is 1): deeper nodes become
/// leaves, however many primitives they hold. The 4-wide tree is at most
/// as deep, so [`Bvh::intersect`]'s stack of 128 (3 per level, plus 4)
/// cannot overflow, even for input built to defeat the SAH (primitives at
/// geometrically shrinking distances make a wide tree 44 levels deep).
const MAX_DEPTH: usize = 42;

/// Centroid bins along one axis of a node's centroid bounds.
struct Binning {
    axis: usize,
    lo: f32,
    ext: f32,
}

impl Binning {
    fn of(&self, c: Vec3) -> usize {
        (((c[self.axis] - self.lo) / self.ext * BINS as f32) as usize).min(BINS - 1)
    }
}

/// The binned SAH's best cut of `order` over the widest centroid axis
/// (`cbounds`; `bounds` is the node's box): the bins and the first bin of
/// the right side, or `None` where a leaf is cheaper or nothing separates.
fn sah_cut(
    order: &[u32],
    bounds: &[(Vec3, Vec3)],
    centroids: &[Vec3],
    (cmin, cmax): (Vec3, Vec3),
    (bmin, bmax): (Vec3, Vec3),
) -> Option<(Binning, usize)> {
    let ext = cmax - cmin;
    let axis = if ext.x >= ext.y && ext.x >= ext.z {
        0
    } else if ext.y >= ext.z {
        1
    } else {
        2
    };
    if ext[axis] <= 0.0 {
        return None;
    }
    let bins_of = Binning {
        axis,
        lo: cmin[axis],
        ext: ext[axis],
    };
    let none = (
        Vec3::splat(f32::INFINITY),
        Vec3::splat(f32::NEG_INFINITY),
        0usize,
    );
    let mut bins = [none; BINS];
    for &i in order.iter() {
        let b = &mut bins[bins_of.of(centroids[i as usize])];
        b.0 = b.0.min(bounds[i as usize].0);
        b.1 = b.1.max(bounds[i as usize].1);
        b.2 += 1;
    }
    let mut best = (f32::INFINITY, 0);
    for s in 1..BINS {
        let side = |range: std::ops::Range<usize>| {
            range.fold(none, |acc, k| {
                (
                    acc.0.min(bins[k].0),
                    acc.1.max(bins[k].1),
                    acc.2 + bins[k].2,
                )
            })
        };
        let (l, r) = (side(0..s), side(s..BINS));
        if l.2 == 0 || r.2 == 0 {
            continue;
        }
        let cost = area(l.0, l.1) * l.2 as f32 + area(r.0, r.1) * r.2 as f32;
        if cost < best.0 {
            best = (cost, s);
        }
    }
    // SAH: split if traversal plus the expected tests beat testing all here.
    let split_cost = TRAVERSAL_COST + best.0 / area(bmin, bmax).max(f32::MIN_POSITIVE);
    if best.0 == f32::INFINITY || (order.len() <= 8 && split_cost >= order.len() as f32) {
        return None;
    }
    Some((bins_of, best.1))
}

impl Bvh {
    pub fn build(mut prims: Vec<Prim>) -> Bvh {
        let bounds: Vec<(Vec3, Vec3)> = prims.iter().map(Prim::bounds).collect();
        let centroids: Vec<Vec3> = bounds.iter().map(|(a, b)| (*a + *b) * 0.5).collect();
        let mut order: Vec<u32> = (0..prims.len() as u32).collect();
        let mut nodes = Vec::with_capacity(2 * prims.len().max(1));
        nodes.push(Node {
            min: Vec3::ZERO,
            max: Vec3::ZERO,
            first: 0,
            count: 0,
        });
        if !prims.is_empty() {
            Self::split(&mut nodes, 0, &mut order, (0, 1), &bounds, &centroids);
        }
        let sorted = order.iter().map(|&i| prims[i as usize]).collect();
        prims = sorted;
        let (leaf_of, leaves, packets) = Self::pack_leaves(&nodes, &mut prims);
        let mut wide = Vec::new();
        if !prims.is_empty() {
            Self::collapse(&nodes, &leaf_of, 0, &mut wide);
        }
        let bounds = (nodes[0].min, nodes[0].max);
        Bvh {
            prims,
            bounds,
            wide,
            leaves,
            packets,
        }
    }

    /// Puts each leaf's triangles first among its primitives (in their
    /// order) and packs them four at a time; returns each binary node's
    /// leaf index (`u32::MAX` for interior nodes), the leaves and the
    /// packets.
    fn pack_leaves(nodes: &[Node], prims: &mut [Prim]) -> (Vec<u32>, Vec<Leaf>, Vec<Tri4>) {
        let (mut leaf_of, mut leaves, mut packets) = (vec![u32::MAX; nodes.len()], vec![], vec![]);
        for (k, n) in nodes.iter().enumerate().filter(|(_, n)| n.count > 0) {
            let range = &mut prims[n.first as usize..(n.first + n.count) as usize];
            range.sort_by_key(|p| !matches!(p, Prim::Triangle { .. }));
            let tris: Vec<(u32, Prim)> = (n.first..)
                .zip(range.iter().copied())
                .take_while(|(_, p)| matches!(p, Prim::Triangle { .. }))
                .collect();
            leaf_of[k] = leaves.len() as u32;
            leaves.push(Leaf {
                first: n.first,
                count: n.count,
                tris: tris.len() as u32,
                packet: packets.len() as u32,
            });
            packets.extend(tris.chunks(4).map(Tri4::pack));
        }
        (leaf_of, leaves, packets)
    }

    /// Turns the binary subtree at `node` into 4-wide nodes: children are
    /// opened, largest surface area first, until four remain. Returns the
    /// index of the wide node.
    fn collapse(nodes: &[Node], leaf_of: &[u32], node: usize, wide: &mut Vec<Node4>) -> u32 {
        let mut kids: Vec<usize> = if nodes[node].count > 0 {
            vec![node]
        } else {
            vec![nodes[node].first as usize, nodes[node].first as usize + 1]
        };
        while kids.len() < 4 {
            let open = kids
                .iter()
                .enumerate()
                .filter(|(_, k)| nodes[**k].count == 0)
                .max_by(|a, b| {
                    let area_of = |k: usize| area(nodes[k].min, nodes[k].max);
                    area_of(*a.1).total_cmp(&area_of(*b.1))
                })
                .map(|(i, _)| i);
            let Some(i) = open else { break };
            let k = kids.swap_remove(i);
            kids.push(nodes[k].first as usize);
            kids.push(nodes[k].first as usize + 1);
        }
        let index = wide.len();
        wide.push(Node4 {
            min: [[f32::INFINITY; 4]; 3],
            max: [[f32::NEG_INFINITY; 4]; 3],
            child: [0; 4],
            count: [0; 4],
            valid: 0,
        });
        for (slot, &k) in kids.iter().enumerate() {
            let n = nodes[k];
            let (child, count) = if n.count > 0 {
                (leaf_of[k], n.count)
            } else {
                (Self::collapse(nodes, leaf_of, k, wide), 0)
            };
            let w = &mut wide[index];
            for axis in 0..3 {
                w.min[axis][slot] = n.min[axis];
                w.max[axis][slot] = n.max[axis];
            }
            w.child[slot] = child;
            w.count[slot] = count;
            w.valid |= 1 << slot;
        }
        index as u32
    }

    /// Builds the binary subtree at `node` over the primitives `order`
    /// (which it reorders; they are `offset..` of the final order), at
    /// `depth` (the root is 1): a leaf when small, when the SAH finds no
    /// better split, or at [`MAX_DEPTH`].
    fn split(
        nodes: &mut Vec<Node>,
        node: usize,
        order: &mut [u32],
        (offset, depth): (usize, usize),
        bounds: &[(Vec3, Vec3)],
        centroids: &[Vec3],
    ) {
        let (mut bmin, mut bmax) = (Vec3::splat(f32::INFINITY), Vec3::splat(f32::NEG_INFINITY));
        let (mut cmin, mut cmax) = (bmin, bmax);
        for &i in order.iter() {
            let (a, b) = bounds[i as usize];
            bmin = bmin.min(a);
            bmax = bmax.max(b);
            cmin = cmin.min(centroids[i as usize]);
            cmax = cmax.max(centroids[i as usize]);
        }
        nodes[node].min = bmin;
        nodes[node].max = bmax;
        let cut = if order.len() <= LEAF || depth >= MAX_DEPTH {
            None
        } else {
            sah_cut(order, bounds, centroids, (cmin, cmax), (bmin, bmax))
        };
        let Some((bins, cut)) = cut else {
            nodes[node].first = offset as u32;
            nodes[node].count = order.len() as u32;
            return;
        };
        // Partition (stable, for a build that does not depend on anything but the input).
        let (mut left, mut right): (Vec<u32>, Vec<u32>) = order
            .iter()
            .partition(|&&i| bins.of(centroids[i as usize]) < cut);
        let mid = left.len();
        left.append(&mut right);
        order.copy_from_slice(&left);
        let child = nodes.len();
        let empty = Node {
            min: Vec3::ZERO,
            max: Vec3::ZERO,
            first: 0,
            count: 0,
        };
        nodes.extend([empty, empty]);
        nodes[node].first = child as u32;
        let (lo, hi) = order.split_at_mut(mid);
        Self::split(nodes, child, lo, (offset, depth + 1), bounds, centroids);
        let right = (offset + mid, depth + 1);
        Self::split(nodes, child + 1, hi, right, bounds, centroids);
    }

    /// The bounds of the whole scene.
    pub fn bounds(&self) -> (Vec3, Vec3) {
        self.bounds
    }

    /// The nearest hit along `ray` closer than `tmax`.
    pub fn intersect(&self, ray: &Ray, tmax: f32) -> Option<Hit> {
        if self.prims.is_empty() {
            return None;
        }
        let inv = vec3(1.0 / ray.d.x, 1.0 / ray.d.y, 1.0 / ray.d.z);
        let mut best: Option<Hit> = None;
        let mut tbest = tmax;
        // Children still to visit: (node or first primitive, primitive count
        // (0 = interior), distance at which the ray enters its box). Not
        // zero-filled: only entries below `sp` are ever read. A wide node
        // pushes at most 4 (and pops 1), so 128 entries cover trees 42 wide
        // levels deep, which the build never exceeds ([`MAX_DEPTH`]).
        let mut stack = [std::mem::MaybeUninit::<(u32, u32, f32)>::uninit(); 128];
        let mut sp = 0;
        let mut node = 0u32;
        loop {
            let w = &self.wide[node as usize];
            let (mask, enter) = slab4(w, ray.o, inv, tbest);
            // Push the children hit so that this node's part of the stack
            // runs from farthest to nearest (insertion in place: at most
            // four), and the nearest is popped first.
            let base = sp;
            let mut bits = mask;
            while bits != 0 {
                let k = bits.trailing_zeros() as usize;
                bits &= bits - 1;
                let item = (w.child[k], w.count[k], enter[k]);
                let mut j = sp;
                // SAFETY: entries base..sp were written by this loop.
                while j > base && unsafe { stack[j - 1].assume_init() }.2 < item.2 {
                    stack[j] = stack[j - 1];
                    j -= 1;
                }
                stack[j].write(item);
                sp += 1;
            }
            // Pop until an interior node the ray still reaches before the
            // best hit; leaves are intersected on the way.
            loop {
                if sp == 0 {
                    return best;
                }
                sp -= 1;
                // SAFETY: entries below the stack pointer were written before.
                let (c, count, d) = unsafe { stack[sp].assume_init() };
                if d >= tbest {
                    continue;
                }
                if count == 0 {
                    node = c;
                    break;
                }
                // A leaf: its packets of triangles, then one by one the rest.
                // Hits are taken in primitive order, closer only, as one by
                // one they would be.
                let leaf = self.leaves[c as usize];
                let packets = leaf.packet as usize..(leaf.packet + leaf.tris.div_ceil(4)) as usize;
                for p in &self.packets[packets] {
                    let h = p.intersect(ray, tbest);
                    let mut bits = h.mask;
                    while bits != 0 {
                        let l = bits.trailing_zeros() as usize;
                        bits &= bits - 1;
                        if h.t[l] < tbest {
                            tbest = h.t[l];
                            let (t, prim, b1, b2) = (h.t[l], p.prim[l], h.b1[l], h.b2[l]);
                            best = Some(Hit { t, prim, b1, b2 });
                        }
                    }
                }
                for k in leaf.first + leaf.tris..leaf.first + leaf.count {
                    if let Some((t, b1, b2)) = self.prims[k as usize].intersect(ray, tbest) {
                        tbest = t;
                        best = Some(Hit { t, prim: k, b1, b2 });
                    }
                }
            }
        }
    }

    /// Whether some primitive whose bounds overlap the box `lo..=hi`
    /// satisfies `pred`: a walk of the nodes whose boxes overlap it.
    pub fn any_in_box(&self, lo: Vec3, hi: Vec3, mut pred: impl FnMut(&Prim) -> bool) -> bool {
        if self.prims.is_empty() {
            return false;
        }
        let overlaps = |(a, b): (Vec3, Vec3)| {
            a.x <= hi.x && a.y <= hi.y && a.z <= hi.z && b.x >= lo.x && b.y >= lo.y && b.z >= lo.z
        };
        // Nodes still to visit; each pushes at most 4 and pops 1, and the
        // tree is at most MAX_DEPTH wide levels deep.
        let mut stack = [0u32; 4 * MAX_DEPTH];
        let mut sp = 1;
        while sp > 0 {
            sp -= 1;
            let w = &self.wide[stack[sp] as usize];
            for k in (0..4).filter(|k| w.valid >> k & 1 != 0) {
                let min = vec3(w.min[0][k], w.min[1][k], w.min[2][k]);
                let max = vec3(w.max[0][k], w.max[1][k], w.max[2][k]);
                if !overlaps((min, max)) {
                    continue;
                }
                if w.count[k] == 0 {
                    stack[sp] = w.child[k];
                    sp += 1;
                    continue;
                }
                let leaf = self.leaves[w.child[k] as usize];
                let prims = &self.prims[leaf.first as usize..(leaf.first + leaf.count) as usize];
                if prims.iter().any(|p| overlaps(p.bounds()) && pred(p)) {
                    return true;
                }
            }
        }
        false
    }
}

/// Which of a wide node's children the ray enters before `tmax` (bit k for
/// child k), and where it enters each.
///
/// A NaN slab distance (0 · ∞, a ray lying exactly in a face's plane) makes
/// min/max choose the other operand; such a grazing ray may miss the box,
/// as a NaN-ignoring test would too.
#[inline]
fn slab4(w: &Node4, o: Vec3, inv: Vec3, tmax: f32) -> (u32, [f32; 4]) {
    #[cfg(target_arch = "x86_64")]
    {
        use std::arch::x86_64::*;
        // SAFETY: SSE is part of every x86_64 target; Node4 is 16-byte
        // aligned with 16-byte rows, so the aligned loads are in bounds.
        unsafe {
            let axis = |k: usize, o: f32, inv: f32| {
                let (o, inv) = (_mm_set1_ps(o), _mm_set1_ps(inv));
                let t0 = _mm_mul_ps(_mm_sub_ps(_mm_load_ps(w.min[k].as_ptr()), o), inv);
                let t1 = _mm_mul_ps(_mm_sub_ps(_mm_load_ps(w.max[k].as_ptr()), o), inv);
                (_mm_min_ps(t0, t1), _mm_max_ps(t0, t1))
            };
            let (nx, fx) = axis(0, o.x, inv.x);
            let (ny, fy) = axis(1, o.y, inv.y);
            let (nz, fz) = axis(2, o.z, inv.z);
            let enter = _mm_max_ps(_mm_max_ps(nx, ny), _mm_max_ps(nz, _mm_setzero_ps()));
            // Slightly widened exit so rays grazing a face are not lost to rounding.
            let exit = _mm_mul_ps(
                _mm_min_ps(_mm_min_ps(fx, fy), fz),
                _mm_set1_ps(1.0 + 4.0 * f32::EPSILON),
            );
            let hit = _mm_and_ps(
                _mm_cmple_ps(enter, exit),
                _mm_cmplt_ps(enter, _mm_set1_ps(tmax)),
            );
            let mut e = [0.0f32; 4];
            _mm_storeu_ps(e.as_mut_ptr(), enter);
            (_mm_movemask_ps(hit) as u32 & w.valid, e)
        }
    }
    #[cfg(not(target_arch = "x86_64"))]
    {
        let mut e = [0.0f32; 4];
        let mut mask = 0;
        for k in 0..4 {
            let node = Node {
                min: vec3(w.min[0][k], w.min[1][k], w.min[2][k]),
                max: vec3(w.max[0][k], w.max[1][k], w.max[2][k]),
                first: 0,
                count: 0,
            };
            e[k] = slab(&node, o, inv);
            if e[k] < tmax {
                mask |= 1 << k;
            }
        }
        (mask & w.valid, e)
    }
}

/// Entry distance of the ray into the node's box, or +∞ if it misses.
///
/// The portable form of [`slab4`]'s test (and its reference in tests).
/// Plain comparisons instead of `f32::min`/`max`, which pay for NaN
/// handling: a NaN slab distance (0 · ∞, a ray lying exactly in a face's
/// plane) makes the comparison choose the other operand; such a grazing ray
/// may then miss the box, exactly as with the NaN-ignoring forms.
#[cfg(any(test, not(target_arch = "x86_64")))]
#[inline]
fn slab(node: &Node, o: Vec3, inv: Vec3) -> f32 {
    #[inline(always)]
    fn lt_min(a: f32, b: f32) -> f32 {
        if a < b { a } else { b }
    }
    #[inline(always)]
    fn gt_max(a: f32, b: f32) -> f32 {
        if a > b { a } else { b }
    }
    let t0 = (node.min - o).mul_elem(inv);
    let t1 = (node.max - o).mul_elem(inv);
    let enter = gt_max(
        gt_max(lt_min(t0.x, t1.x), lt_min(t0.y, t1.y)),
        gt_max(lt_min(t0.z, t1.z), 0.0),
    );
    // Slightly widened exit so rays grazing a face are not lost to rounding.
    let exit = lt_min(
        lt_min(gt_max(t0.x, t1.x), gt_max(t0.y, t1.y)),
        gt_max(t0.z, t1.z),
    ) * (1.0 + 4.0 * f32::EPSILON);
    if enter <= exit { enter } else { f32::INFINITY }
}

/// Moves a hit point off its surface, along the geometric normal `n` to the
/// side of `dir`, by an offset proportional to the point's magnitude (the
/// size of its floating-point error), so a ray leaving in `dir` does not
/// re-hit the surface it starts on.
#[inline]
pub fn offset_origin(p: Vec3, n: Vec3, dir: Vec3) -> Vec3 {
    let mag = p.abs().max_elem().max(1.0);
    let eps = mag * 2e-5;
    if dir.dot(n) >= 0.0 {
        p + n * eps
    } else {
        p - n * eps
    }
}

#[cfg(test)]
#[path = "bvh_tests.rs"]
mod tests;
