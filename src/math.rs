//! Vectors and affine transforms for the built-in renderer. Geometry is
//! `f32` (world units); transforms are composed in `f64` so that long
//! `<transform>` chains in scene files do not lose precision.

use std::ops::{Add, AddAssign, Div, Index, Mul, MulAssign, Neg, Sub};

/// A 3-vector of `f32`: points, directions, normals and RGB triples.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Vec3 {
    pub x: f32,
    pub y: f32,
    pub z: f32,
}

pub const fn vec3(x: f32, y: f32, z: f32) -> Vec3 {
    Vec3 { x, y, z }
}

impl Vec3 {
    pub const ZERO: Vec3 = vec3(0.0, 0.0, 0.0);
    pub const ONE: Vec3 = vec3(1.0, 1.0, 1.0);

    pub fn splat(v: f32) -> Vec3 {
        vec3(v, v, v)
    }
    pub fn dot(self, o: Vec3) -> f32 {
        self.x * o.x + self.y * o.y + self.z * o.z
    }
    pub fn cross(self, o: Vec3) -> Vec3 {
        vec3(
            self.y * o.z - self.z * o.y,
            self.z * o.x - self.x * o.z,
            self.x * o.y - self.y * o.x,
        )
    }
    pub fn length_squared(self) -> f32 {
        self.dot(self)
    }
    pub fn length(self) -> f32 {
        self.length_squared().sqrt()
    }
    pub fn normalize(self) -> Vec3 {
        self * (1.0 / self.length())
    }
    pub fn min(self, o: Vec3) -> Vec3 {
        vec3(self.x.min(o.x), self.y.min(o.y), self.z.min(o.z))
    }
    pub fn max(self, o: Vec3) -> Vec3 {
        vec3(self.x.max(o.x), self.y.max(o.y), self.z.max(o.z))
    }
    pub fn abs(self) -> Vec3 {
        vec3(self.x.abs(), self.y.abs(), self.z.abs())
    }
    /// Component-wise product (colours).
    pub fn mul_elem(self, o: Vec3) -> Vec3 {
        vec3(self.x * o.x, self.y * o.y, self.z * o.z)
    }
    pub fn max_elem(self) -> f32 {
        self.x.max(self.y).max(self.z)
    }
    pub fn mean(self) -> f32 {
        (self.x + self.y + self.z) / 3.0
    }
    pub fn is_finite(self) -> bool {
        self.x.is_finite() && self.y.is_finite() && self.z.is_finite()
    }
    pub fn is_zero(self) -> bool {
        self.x == 0.0 && self.y == 0.0 && self.z == 0.0
    }
    /// Two unit vectors completing `self` (unit) to an orthonormal basis
    /// (Duff et al. 2017).
    pub fn basis(self) -> (Vec3, Vec3) {
        let sign = 1.0f32.copysign(self.z);
        let a = -1.0 / (sign + self.z);
        let b = self.x * self.y * a;
        (
            vec3(1.0 + sign * self.x * self.x * a, sign * b, -sign * self.x),
            vec3(b, sign + self.y * self.y * a, -self.y),
        )
    }
}

impl Add for Vec3 {
    type Output = Vec3;
    fn add(self, o: Vec3) -> Vec3 {
        vec3(self.x + o.x, self.y + o.y, self.z + o.z)
    }
}
impl AddAssign for Vec3 {
    fn add_assign(&mut self, o: Vec3) {
        *self = *self + o;
    }
}
impl Sub for Vec3 {
    type Output = Vec3;
    fn sub(self, o: Vec3) -> Vec3 {
        vec3(self.x - o.x, self.y - o.y, self.z - o.z)
    }
}
impl Neg for Vec3 {
    type Output = Vec3;
    fn neg(self) -> Vec3 {
        vec3(-self.x, -self.y, -self.z)
    }
}
impl Mul<f32> for Vec3 {
    type Output = Vec3;
    fn mul(self, s: f32) -> Vec3 {
        vec3(self.x * s, self.y * s, self.z * s)
    }
}
impl MulAssign<f32> for Vec3 {
    fn mul_assign(&mut self, s: f32) {
        *self = *self * s;
    }
}
impl Div<f32> for Vec3 {
    type Output = Vec3;
    fn div(self, s: f32) -> Vec3 {
        self * (1.0 / s)
    }
}
impl Index<usize> for Vec3 {
    type Output = f32;
    fn index(&self, i: usize) -> &f32 {
        match i {
            0 => &self.x,
            1 => &self.y,
            _ => &self.z,
        }
    }
}

/// An affine (or projective) 4x4 transform, row-major, acting on column
/// vectors: `p' = M p`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Transform {
    pub m: [[f64; 4]; 4],
}

impl Default for Transform {
    fn default() -> Self {
        Transform::IDENTITY
    }
}

impl Transform {
    pub const IDENTITY: Transform = Transform {
        m: [
            [1.0, 0.0, 0.0, 0.0],
            [0.0, 1.0, 0.0, 0.0],
            [0.0, 0.0, 1.0, 0.0],
            [0.0, 0.0, 0.0, 1.0],
        ],
    };

    /// From 16 values in row-major order (Mitsuba's `<matrix value="..."/>`).
    pub fn from_rows(v: [f64; 16]) -> Transform {
        let mut m = [[0.0; 4]; 4];
        for (k, x) in v.into_iter().enumerate() {
            m[k / 4][k % 4] = x;
        }
        Transform { m }
    }

    pub fn translate(t: [f64; 3]) -> Transform {
        let mut r = Transform::IDENTITY;
        (0..3).for_each(|i| r.m[i][3] = t[i]);
        r
    }

    pub fn scale(s: [f64; 3]) -> Transform {
        let mut r = Transform::IDENTITY;
        (0..3).for_each(|i| r.m[i][i] = s[i]);
        r
    }

    /// Rotation by `degrees` about `axis` (right-handed, Rodrigues).
    pub fn rotate(axis: [f64; 3], degrees: f64) -> Transform {
        let n = (axis[0] * axis[0] + axis[1] * axis[1] + axis[2] * axis[2]).sqrt();
        Transform::rotate_as_given(axis.map(|a| a / n), degrees)
    }

    /// Rodrigues' formula with `axis` as given, not normalized: Mitsuba 3's
    /// `<rotate>` (its parser passes the axis to `dr::rotate` as written,
    /// so a non-unit axis gives a matrix that is no rotation; Mitsuba
    /// 3.9.1 maps (0, 0, 1) by `<rotate x="1" y="1" angle="40"/>` to
    /// (0.643, -0.643, 0.766)).
    pub fn rotate_as_given([x, y, z]: [f64; 3], degrees: f64) -> Transform {
        let (s, c) = degrees.to_radians().sin_cos();
        let t = 1.0 - c;
        Transform {
            m: [
                [t * x * x + c, t * x * y - s * z, t * x * z + s * y, 0.0],
                [t * x * y + s * z, t * y * y + c, t * y * z - s * x, 0.0],
                [t * x * z - s * y, t * y * z + s * x, t * z * z + c, 0.0],
                [0.0, 0.0, 0.0, 1.0],
            ],
        }
    }

    /// Mitsuba's `lookat`: local +z points from `origin` to `target`, local
    /// +y is `up` made orthogonal, local +x = up × dir (to the left of the
    /// view), and the local origin sits at `origin`.
    pub fn look_at(origin: [f64; 3], target: [f64; 3], up: [f64; 3]) -> Result<Transform, String> {
        let sub = |a: [f64; 3], b: [f64; 3]| [a[0] - b[0], a[1] - b[1], a[2] - b[2]];
        let cross = |a: [f64; 3], b: [f64; 3]| {
            [
                a[1] * b[2] - a[2] * b[1],
                a[2] * b[0] - a[0] * b[2],
                a[0] * b[1] - a[1] * b[0],
            ]
        };
        let norm = |a: [f64; 3]| {
            let l = (a[0] * a[0] + a[1] * a[1] + a[2] * a[2]).sqrt();
            if l > 0.0 && l.is_finite() {
                Some(a.map(|v| v / l))
            } else {
                None
            }
        };
        let dir = norm(sub(target, origin)).ok_or("lookat: origin and target coincide")?;
        let left = norm(cross(norm(up).ok_or("lookat: up is zero")?, dir))
            .ok_or("lookat: up is parallel to the view direction")?;
        let new_up = cross(dir, left);
        let mut m = Transform::IDENTITY.m;
        for i in 0..3 {
            m[i][0] = left[i];
            m[i][1] = new_up[i];
            m[i][2] = dir[i];
            m[i][3] = origin[i];
        }
        Ok(Transform { m })
    }

    /// Matrix product `self · rhs`: apply `rhs` first, then `self`.
    pub fn then_after(&self, rhs: &Transform) -> Transform {
        let mut m = [[0.0; 4]; 4];
        for (i, row) in m.iter_mut().enumerate() {
            for (j, v) in row.iter_mut().enumerate() {
                *v = (0..4).map(|k| self.m[i][k] * rhs.m[k][j]).sum();
            }
        }
        Transform { m }
    }

    /// The inverse, or `None` for a singular matrix.
    pub fn inverse(&self) -> Option<Transform> {
        // Gauss–Jordan with partial pivoting.
        let mut a = self.m;
        let mut inv = Transform::IDENTITY.m;
        for col in 0..4 {
            let pivot = (col..4).max_by(|&i, &j| a[i][col].abs().total_cmp(&a[j][col].abs()))?;
            if a[pivot][col].abs() < 1e-300 {
                return None;
            }
            a.swap(col, pivot);
            inv.swap(col, pivot);
            let p = a[col][col];
            for j in 0..4 {
                a[col][j] /= p;
                inv[col][j] /= p;
            }
            for i in 0..4 {
                if i != col {
                    let f = a[i][col];
                    for j in 0..4 {
                        a[i][j] -= f * a[col][j];
                        inv[i][j] -= f * inv[col][j];
                    }
                }
            }
        }
        Some(Transform { m: inv })
    }

    pub fn point(&self, p: Vec3) -> Vec3 {
        let v = [p.x as f64, p.y as f64, p.z as f64, 1.0];
        let r: [f64; 4] = std::array::from_fn(|i| (0..4).map(|k| self.m[i][k] * v[k]).sum());
        let w = if r[3] != 0.0 { r[3] } else { 1.0 };
        vec3((r[0] / w) as f32, (r[1] / w) as f32, (r[2] / w) as f32)
    }

    pub fn vector(&self, d: Vec3) -> Vec3 {
        let v = [d.x as f64, d.y as f64, d.z as f64];
        let r: [f64; 3] = std::array::from_fn(|i| (0..3).map(|k| self.m[i][k] * v[k]).sum());
        vec3(r[0] as f32, r[1] as f32, r[2] as f32)
    }

    /// Transforms a normal (by the inverse transpose), not normalised.
    pub fn normal(&self, n: Vec3) -> Vec3 {
        let inv = self.inverse().unwrap_or(Transform::IDENTITY);
        let v = [n.x as f64, n.y as f64, n.z as f64];
        let r: [f64; 3] = std::array::from_fn(|i| (0..3).map(|k| inv.m[k][i] * v[k]).sum());
        vec3(r[0] as f32, r[1] as f32, r[2] as f32)
    }

    /// Determinant of the upper 3x3 block (negative: the transform mirrors).
    pub fn det3(&self) -> f64 {
        let m = &self.m;
        m[0][0] * (m[1][1] * m[2][2] - m[1][2] * m[2][1])
            - m[0][1] * (m[1][0] * m[2][2] - m[1][2] * m[2][0])
            + m[0][2] * (m[1][0] * m[2][1] - m[1][1] * m[2][0])
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn close(a: Vec3, b: Vec3) -> bool {
        (a - b).length() < 1e-5
    }

    #[test]
    fn transforms_compose_and_invert() {
        let t = Transform::translate([1.0, 2.0, 3.0])
            .then_after(&Transform::rotate([0.0, 0.0, 1.0], 90.0));
        // rotate first: x -> y, then translate
        assert!(close(t.point(vec3(1.0, 0.0, 0.0)), vec3(1.0, 3.0, 3.0)));
        let inv = t.inverse().unwrap();
        assert!(close(
            inv.point(t.point(vec3(0.3, -2.0, 5.0))),
            vec3(0.3, -2.0, 5.0)
        ));
        let s = Transform::scale([2.0, 1.0, 1.0]);
        assert!(close(
            s.normal(vec3(1.0, 1.0, 0.0)).normalize(),
            vec3(0.5, 1.0, 0.0).normalize()
        ));
    }

    #[test]
    fn look_at_points_local_z_at_the_target() {
        let t = Transform::look_at([0.0, 0.0, 5.0], [0.0, 0.0, 0.0], [0.0, 1.0, 0.0]).unwrap();
        assert!(close(t.vector(vec3(0.0, 0.0, 1.0)), vec3(0.0, 0.0, -1.0)));
        assert!(close(t.vector(vec3(0.0, 1.0, 0.0)), vec3(0.0, 1.0, 0.0)));
        // local +x = up × dir = (0,1,0) × (0,0,-1) = (-1,0,0)
        assert!(close(t.vector(vec3(1.0, 0.0, 0.0)), vec3(-1.0, 0.0, 0.0)));
        assert!(close(t.point(Vec3::ZERO), vec3(0.0, 0.0, 5.0)));
        assert!(Transform::look_at([0.0; 3], [0.0; 3], [0.0, 1.0, 0.0]).is_err());
    }

    #[test]
    fn basis_is_orthonormal() {
        for n in [
            vec3(0.0, 0.0, 1.0),
            vec3(0.0, 0.0, -1.0),
            vec3(1.0, 2.0, 3.0).normalize(),
            vec3(-0.3, 0.1, -0.9).normalize(),
        ] {
            let (a, b) = n.basis();
            assert!(a.dot(n).abs() < 1e-6 && b.dot(n).abs() < 1e-6 && a.dot(b).abs() < 1e-6);
            assert!((a.length() - 1.0).abs() < 1e-6 && (b.length() - 1.0).abs() < 1e-6);
        }
    }
}
