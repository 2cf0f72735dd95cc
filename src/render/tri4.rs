//! Four triangles tested against one ray at once: the BVH's leaves
//! ([`super::bvh`]) keep their triangles in such packets, so a leaf of up to
//! four costs one test without a branch per triangle (on x86_64 with SSE,
//! elsewhere lane by lane). The test is Möller–Trumbore in exactly the
//! operations and order of the scalar one ([`Prim::intersect`]; no fused
//! multiply-add, the same NaN outcomes), so each lane's hit, distance and
//! barycentrics equal the scalar test's bit for bit.

use super::bvh::{Prim, Ray};

/// Up to four triangles, one array per coordinate of `p0`, `e1` and `e2`.
/// Lanes past the triangles given are degenerate (all zero) and never hit.
#[derive(Clone, Copy, Debug)]
#[repr(C, align(16))]
pub(super) struct Tri4 {
    /// `p0[axis][lane]`, and likewise the edges.
    p0: [[f32; 4]; 3],
    e1: [[f32; 4]; 3],
    e2: [[f32; 4]; 3],
    /// The primitive index (in the BVH's order) of each lane.
    pub(super) prim: [u32; 4],
}

/// A packet's lanes that hit: bit `l` set if lane `l` hits closer than the
/// limit, with each lane's distance and barycentrics.
pub(super) struct Hits4 {
    pub(super) mask: u32,
    pub(super) t: [f32; 4],
    pub(super) b1: [f32; 4],
    pub(super) b2: [f32; 4],
}

impl Tri4 {
    /// The packet of `tris`, at most four `(primitive index, triangle)`;
    /// anything but a triangle is a bug of the caller.
    pub(super) fn pack(tris: &[(u32, Prim)]) -> Tri4 {
        assert!(tris.len() <= 4, "a packet holds four triangles");
        let mut p = Tri4 {
            p0: [[0.0; 4]; 3],
            e1: [[0.0; 4]; 3],
            e2: [[0.0; 4]; 3],
            prim: [u32::MAX; 4],
        };
        for (lane, &(index, prim)) in tris.iter().enumerate() {
            let Prim::Triangle { p0, e1, e2, .. } = prim else {
                panic!("only triangles go into a packet");
            };
            for axis in 0..3 {
                p.p0[axis][lane] = p0[axis];
                p.e1[axis][lane] = e1[axis];
                p.e2[axis][lane] = e2[axis];
            }
            p.prim[lane] = index;
        }
        p
    }

    /// Lane `l` as a triangle (zero edges past the packed ones).
    #[cfg(any(test, not(target_arch = "x86_64")))]
    fn lane(&self, l: usize) -> Prim {
        let v = |a: &[[f32; 4]; 3]| crate::math::Vec3 {
            x: a[0][l],
            y: a[1][l],
            z: a[2][l],
        };
        Prim::Triangle {
            p0: v(&self.p0),
            e1: v(&self.e1),
            e2: v(&self.e2),
            shape: 0,
            index: 0,
        }
    }

    /// The lanes that `ray` hits in (0, `tmax`).
    #[inline]
    pub(super) fn intersect(&self, ray: &Ray, tmax: f32) -> Hits4 {
        #[cfg(target_arch = "x86_64")]
        {
            // SAFETY: SSE is part of every x86_64 target; the packet is
            // 16-byte aligned with 16-byte rows, so the aligned loads are in
            // bounds.
            unsafe { self.intersect_sse(ray, tmax) }
        }
        #[cfg(not(target_arch = "x86_64"))]
        self.intersect_lanes(ray, tmax)
    }

    /// [`Tri4::intersect`] lane by lane with the scalar test (the portable
    /// form, and the reference in tests).
    #[cfg(any(test, not(target_arch = "x86_64")))]
    fn intersect_lanes(&self, ray: &Ray, tmax: f32) -> Hits4 {
        let mut h = Hits4 {
            mask: 0,
            t: [0.0; 4],
            b1: [0.0; 4],
            b2: [0.0; 4],
        };
        for l in 0..4 {
            if let Some((t, b1, b2)) = self.lane(l).intersect(ray, tmax) {
                h.mask |= 1 << l;
                (h.t[l], h.b1[l], h.b2[l]) = (t, b1, b2);
            }
        }
        h
    }

    /// # Safety
    /// Needs SSE (every x86_64 target has it).
    #[cfg(target_arch = "x86_64")]
    #[inline]
    unsafe fn intersect_sse(&self, ray: &Ray, tmax: f32) -> Hits4 {
        use std::arch::x86_64::*;
        // SAFETY: aligned loads of the packet's 16-byte rows.
        unsafe {
            let row = |a: &[[f32; 4]; 3], k: usize| _mm_load_ps(a[k].as_ptr());
            let (ex, ey, ez) = (row(&self.e1, 0), row(&self.e1, 1), row(&self.e1, 2));
            let (fx, fy, fz) = (row(&self.e2, 0), row(&self.e2, 1), row(&self.e2, 2));
            let (dx, dy, dz) = (
                _mm_set1_ps(ray.d.x),
                _mm_set1_ps(ray.d.y),
                _mm_set1_ps(ray.d.z),
            );
            let (mul, sub, add) = (
                |a, b| _mm_mul_ps(a, b),
                |a, b| _mm_sub_ps(a, b),
                |a, b| _mm_add_ps(a, b),
            );
            // a × b and a · b in `Vec3::cross` and `Vec3::dot`'s order.
            let cross = |(ax, ay, az), (bx, by, bz)| {
                (
                    sub(mul(ay, bz), mul(az, by)),
                    sub(mul(az, bx), mul(ax, bz)),
                    sub(mul(ax, by), mul(ay, bx)),
                )
            };
            let dot = |(ax, ay, az), (bx, by, bz)| add(add(mul(ax, bx), mul(ay, by)), mul(az, bz));
            let pv = cross((dx, dy, dz), (fx, fy, fz));
            let det = dot((ex, ey, ez), pv);
            let inv = _mm_div_ps(_mm_set1_ps(1.0), det);
            let tv = (
                sub(_mm_set1_ps(ray.o.x), row(&self.p0, 0)),
                sub(_mm_set1_ps(ray.o.y), row(&self.p0, 1)),
                sub(_mm_set1_ps(ray.o.z), row(&self.p0, 2)),
            );
            let b1 = mul(dot(tv, pv), inv);
            let qv = cross(tv, (ex, ey, ez));
            let b2 = mul(dot((dx, dy, dz), qv), inv);
            let t = mul(dot((fx, fy, fz), qv), inv);
            let (zero, one) = (_mm_setzero_ps(), _mm_set1_ps(1.0));
            // The scalar test's rejections, with their NaN outcomes:
            // `|det| < 1e-20` and `b2 < 0 || b1 + b2 > 1` reject (NaN
            // passes), `b1` in [0, 1] and `0 < t < tmax` accept (NaN fails).
            let abs_det = _mm_andnot_ps(_mm_set1_ps(-0.0), det);
            let ok = _mm_and_ps(
                _mm_and_ps(
                    _mm_cmpnlt_ps(abs_det, _mm_set1_ps(1e-20)),
                    _mm_and_ps(_mm_cmpge_ps(b1, zero), _mm_cmple_ps(b1, one)),
                ),
                _mm_and_ps(
                    _mm_and_ps(_mm_cmpnlt_ps(b2, zero), _mm_cmpngt_ps(add(b1, b2), one)),
                    _mm_and_ps(_mm_cmpgt_ps(t, zero), _mm_cmplt_ps(t, _mm_set1_ps(tmax))),
                ),
            );
            let mut h = Hits4 {
                mask: _mm_movemask_ps(ok) as u32,
                t: [0.0; 4],
                b1: [0.0; 4],
                b2: [0.0; 4],
            };
            if h.mask != 0 {
                _mm_storeu_ps(h.t.as_mut_ptr(), t);
                _mm_storeu_ps(h.b1.as_mut_ptr(), b1);
                _mm_storeu_ps(h.b2.as_mut_ptr(), b2);
            }
            h
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::math::vec3;
    use crate::render::sampling::{Rng, uniform_sphere};

    /// The packed test equals the scalar one lane by lane, bit for bit, on
    /// random triangles (some degenerate, some huge, some tiny) and rays,
    /// including rays through vertices and along edges, and in partial
    /// packets.
    #[test]
    fn the_packet_test_matches_the_scalar_one() {
        let mut r = Rng::new(11, 0, 0);
        let mut v = |s: f32| vec3(r.f32() - 0.5, r.f32() - 0.5, r.f32() - 0.5) * s;
        let mut hits = 0;
        for case in 0..20_000 {
            let n = 1 + case % 4;
            let tris: Vec<(u32, Prim)> = (0..n)
                .map(|k| {
                    let scale = [1.0, 1e-4, 1e4, 0.0][(case / 4 + k) % 4];
                    let p0 = v(2.0);
                    let e1 = v(2.0) * scale;
                    let e2 = if case % 13 == 0 {
                        e1 * 2.0
                    } else {
                        v(2.0) * scale
                    };
                    (
                        k as u32,
                        Prim::Triangle {
                            p0,
                            e1,
                            e2,
                            shape: 0,
                            index: 0,
                        },
                    )
                })
                .collect();
            let packet = Tri4::pack(&tris);
            let o = v(4.0);
            let Prim::Triangle { p0, e1, .. } = tris[0].1 else {
                unreachable!()
            };
            let aim = [
                p0,
                p0 + e1 * 0.5,
                o + uniform_sphere((v(1.0).x + 0.5, v(1.0).y + 0.5)),
            ];
            let ray = Ray {
                o,
                d: (aim[case % 3] - o).normalize(),
            };
            let tmax = if case % 5 == 0 { 1.0 } else { f32::INFINITY };
            let (fast, slow) = (
                packet.intersect(&ray, tmax),
                packet.intersect_lanes(&ray, tmax),
            );
            assert_eq!(fast.mask, slow.mask, "case {case}");
            for l in (0..4).filter(|l| slow.mask >> l & 1 != 0) {
                let bits = |h: &Hits4| [h.t[l], h.b1[l], h.b2[l]].map(f32::to_bits);
                assert_eq!(bits(&fast), bits(&slow), "case {case} lane {l}");
                hits += 1;
            }
            assert_eq!(slow.mask >> n, 0, "an empty lane hit");
        }
        assert!(hits > 2000, "only {hits} lane hits: the cases test little");
    }
}
