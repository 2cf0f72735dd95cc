//! Ray intersection: triangles and analytic spheres under one bounding
//! volume hierarchy (binned SAH, 12 bins, up to 4 primitives per leaf), in
//! `f32`, with hit points offset along the geometric normal by an amount
//! scaled to their magnitude so that continuing rays do not hit their own
//! surface.

use super::math::{Vec3, vec3};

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

/// The acceleration structure over a scene's primitives.
pub struct Bvh {
    pub prims: Vec<Prim>,
    nodes: Vec<Node>,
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
            Self::split(&mut nodes, 0, &mut order, 0, &bounds, &centroids);
        }
        let sorted = order.iter().map(|&i| prims[i as usize]).collect();
        prims = sorted;
        Bvh { prims, nodes }
    }

    fn split(
        nodes: &mut Vec<Node>,
        node: usize,
        order: &mut [u32],
        offset: usize,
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
        let make_leaf = |nodes: &mut Vec<Node>| {
            nodes[node].first = offset as u32;
            nodes[node].count = order.len() as u32;
        };
        if order.len() <= LEAF {
            return make_leaf(nodes);
        }
        // Binned SAH over the widest centroid axis.
        let ext = cmax - cmin;
        let axis = if ext.x >= ext.y && ext.x >= ext.z {
            0
        } else if ext.y >= ext.z {
            1
        } else {
            2
        };
        if ext[axis] <= 0.0 {
            return make_leaf(nodes);
        }
        let bin_of =
            |c: Vec3| (((c[axis] - cmin[axis]) / ext[axis] * BINS as f32) as usize).min(BINS - 1);
        let mut bins = [(
            Vec3::splat(f32::INFINITY),
            Vec3::splat(f32::NEG_INFINITY),
            0usize,
        ); BINS];
        for &i in order.iter() {
            let b = &mut bins[bin_of(centroids[i as usize])];
            b.0 = b.0.min(bounds[i as usize].0);
            b.1 = b.1.max(bounds[i as usize].1);
            b.2 += 1;
        }
        let mut best = (f32::INFINITY, 0);
        for s in 1..BINS {
            let side = |range: std::ops::Range<usize>| {
                range.fold(
                    (
                        Vec3::splat(f32::INFINITY),
                        Vec3::splat(f32::NEG_INFINITY),
                        0usize,
                    ),
                    |acc, k| {
                        (
                            acc.0.min(bins[k].0),
                            acc.1.max(bins[k].1),
                            acc.2 + bins[k].2,
                        )
                    },
                )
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
        let leaf_cost = order.len() as f32;
        let split_cost = TRAVERSAL_COST + best.0 / area(bmin, bmax).max(f32::MIN_POSITIVE);
        if best.0 == f32::INFINITY || (order.len() <= 8 && split_cost >= leaf_cost) {
            return make_leaf(nodes);
        }
        // Partition (stable, for a build that does not depend on anything but the input).
        let (mut left, mut right): (Vec<u32>, Vec<u32>) = order
            .iter()
            .partition(|&&i| bin_of(centroids[i as usize]) < best.1);
        let mid = left.len();
        left.append(&mut right);
        order.copy_from_slice(&left);
        let child = nodes.len();
        nodes.push(Node {
            min: Vec3::ZERO,
            max: Vec3::ZERO,
            first: 0,
            count: 0,
        });
        nodes.push(Node {
            min: Vec3::ZERO,
            max: Vec3::ZERO,
            first: 0,
            count: 0,
        });
        nodes[node].first = child as u32;
        let (lo, hi) = order.split_at_mut(mid);
        Self::split(nodes, child, lo, offset, bounds, centroids);
        Self::split(nodes, child + 1, hi, offset + mid, bounds, centroids);
    }

    /// The bounds of the whole scene.
    pub fn bounds(&self) -> (Vec3, Vec3) {
        (self.nodes[0].min, self.nodes[0].max)
    }

    /// The nearest hit along `ray` closer than `tmax`.
    pub fn intersect(&self, ray: &Ray, tmax: f32) -> Option<Hit> {
        if self.prims.is_empty() {
            return None;
        }
        let inv = vec3(1.0 / ray.d.x, 1.0 / ray.d.y, 1.0 / ray.d.z);
        let mut best: Option<Hit> = None;
        let mut tbest = tmax;
        // Nodes to visit with the distance at which the ray enters them.
        // Not zero-filled: only entries below `sp` are ever read.
        let mut stack = [std::mem::MaybeUninit::<(u32, f32)>::uninit(); 64];
        let mut sp = 0;
        let mut node = &self.nodes[0];
        if slab(node, ray.o, inv) == f32::INFINITY {
            return None;
        }
        loop {
            if node.count > 0 {
                for k in node.first..node.first + node.count {
                    if let Some((t, b1, b2)) = self.prims[k as usize].intersect(ray, tbest) {
                        tbest = t;
                        best = Some(Hit { t, prim: k, b1, b2 });
                    }
                }
            } else {
                let (a, b) = (node.first, node.first + 1);
                let (da, db) = (
                    slab(&self.nodes[a as usize], ray.o, inv),
                    slab(&self.nodes[b as usize], ray.o, inv),
                );
                let (near, far, dnear, dfar) = if da <= db {
                    (a, b, da, db)
                } else {
                    (b, a, db, da)
                };
                if dnear < tbest {
                    if dfar < tbest {
                        stack[sp].write((far, dfar));
                        sp += 1;
                    }
                    node = &self.nodes[near as usize];
                    continue;
                }
            }
            // Pop the next node the ray still reaches before the best hit.
            loop {
                if sp == 0 {
                    return best;
                }
                sp -= 1;
                // SAFETY: entries below the stack pointer were written before.
                let (n, d) = unsafe { stack[sp].assume_init() };
                if d < tbest {
                    node = &self.nodes[n as usize];
                    break;
                }
            }
        }
    }
}

/// Entry distance of the ray into the node's box, or +∞ if it misses.
///
/// Plain comparisons instead of `f32::min`/`max`, which pay for NaN
/// handling: a NaN slab distance (0 · ∞, a ray lying exactly in a face's
/// plane) makes the comparison choose the other operand; such a grazing ray
/// may then miss the box, exactly as with the NaN-ignoring forms.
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
mod tests {
    use super::*;
    use crate::builtin::sampling::{Rng, uniform_sphere};
    use proptest::prelude::*;

    fn random_scene(seed: u64, n: usize) -> Vec<Prim> {
        let mut r = Rng::new(seed, 0, 0);
        let mut v = || {
            vec3(
                r.f32() * 4.0 - 2.0,
                r.f32() * 4.0 - 2.0,
                r.f32() * 4.0 - 2.0,
            )
        };
        (0..n)
            .map(|k| {
                if k % 7 == 0 {
                    let c = v();
                    Prim::Sphere {
                        center: c,
                        radius: 0.05 + (c.x.abs() * 0.1),
                        shape: k as u32,
                    }
                } else {
                    let p0 = v();
                    Prim::Triangle {
                        p0,
                        e1: (v() - p0) * 0.3,
                        e2: (v() - p0) * 0.3,
                        shape: k as u32,
                        index: 0,
                    }
                }
            })
            .collect()
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(24))]
        #[test]
        fn bvh_agrees_with_brute_force(seed in 0u64..1000, n in 1usize..300) {
            let prims = random_scene(seed, n);
            let bvh = Bvh::build(prims.clone());
            let mut r = Rng::new(seed, 1, 0);
            for _ in 0..200 {
                let o = vec3(r.f32() * 6.0 - 3.0, r.f32() * 6.0 - 3.0, r.f32() * 6.0 - 3.0);
                let ray = Ray { o, d: uniform_sphere(r.f32x2()) };
                let brute = prims.iter().filter_map(|p| p.intersect(&ray, f32::INFINITY).map(|h| (h.0, p.shape()))).min_by(|a, b| a.0.total_cmp(&b.0));
                let got = bvh.intersect(&ray, f32::INFINITY).map(|h| (h.t, bvh.prims[h.prim as usize].shape()));
                match (brute, got) {
                    (None, None) => {}
                    (Some(a), Some(b)) => prop_assert!(a.1 == b.1 || (a.0 - b.0).abs() < 1e-5, "{:?} vs {:?}", a, b),
                    other => prop_assert!(false, "mismatch {:?}", other),
                }
            }
        }
    }

    #[test]
    fn sphere_hits_from_outside_and_inside() {
        let s = Prim::Sphere {
            center: vec3(0.0, 0.0, 5.0),
            radius: 1.0,
            shape: 0,
        };
        let (t, ..) = s
            .intersect(
                &Ray {
                    o: Vec3::ZERO,
                    d: vec3(0.0, 0.0, 1.0),
                },
                f32::INFINITY,
            )
            .unwrap();
        assert!((t - 4.0).abs() < 1e-5);
        let (t, ..) = s
            .intersect(
                &Ray {
                    o: vec3(0.0, 0.0, 5.0),
                    d: vec3(1.0, 0.0, 0.0),
                },
                f32::INFINITY,
            )
            .unwrap();
        assert!((t - 1.0).abs() < 1e-5);
    }

    #[test]
    fn offset_rays_do_not_rehit_their_surface() {
        // A large, far-away triangle hit at a point of magnitude ~1e3.
        let p0 = vec3(1000.0, -1000.0, -1000.0);
        let tri = Prim::Triangle {
            p0,
            e1: vec3(0.0, 2000.0, 0.0),
            e2: vec3(0.0, 0.0, 2000.0),
            shape: 0,
            index: 0,
        };
        let n = vec3(-1.0, 0.0, 0.0);
        let mut r = Rng::new(9, 0, 0);
        for _ in 0..10_000 {
            let p = vec3(1000.0, r.f32() * 1800.0 - 900.0, r.f32() * 1800.0 - 900.0);
            let mut d = uniform_sphere(r.f32x2());
            if d.dot(n) < 0.0 {
                d = -d;
            }
            let o = offset_origin(p, n, d);
            assert!(
                tri.intersect(&Ray { o, d }, f32::INFINITY).is_none(),
                "self-hit at {p:?} dir {d:?}"
            );
        }
    }
}
