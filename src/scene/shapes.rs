//! Mitsuba's built-in shapes as object-space meshes ([`rectangle`],
//! [`cube`], [`disk`]; flat, `normals: None`, as Mitsuba's are;
//! [`cylinder`] with radial vertex normals), and any
//! mesh put into world space ([`world_mesh`]): transformed, mirrored
//! windings reversed, degenerate triangles dropped, and Mitsuba's
//! angle-weighted vertex normals for mesh files without normals
//! ([`vertex_normals`], as `Mesh::recompute_vertex_normals` in
//! src/render/mesh.cpp).
//!
//! Knows nothing of XML: errors are plain messages for the loader to place.

use super::Mesh;
use crate::math::{Transform, Vec3, vec3};

/// The disk is tessellated into this many triangles. The fan's area is
/// `n/2 · sin(2π/n)` = π·(1 − 1.0e-4): 1e-4 below Mitsuba's analytic disk.
pub const DISK_SEGMENTS: usize = 256;

/// Mitsuba's rectangle: [-1, 1]² in the z = 0 plane, normal +z; uv is
/// ((x + 1)/2, (y + 1)/2) (src/shapes/rectangle.cpp).
pub fn rectangle() -> Mesh {
    Mesh {
        positions: vec![
            vec3(-1.0, -1.0, 0.0),
            vec3(1.0, -1.0, 0.0),
            vec3(1.0, 1.0, 0.0),
            vec3(-1.0, 1.0, 0.0),
        ],
        normals: None,
        triangles: vec![[0, 1, 2], [0, 2, 3]],
        uvs: Some(vec![[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0]]),
        polar_uv: false,
        ..Mesh::default()
    }
}

/// Mitsuba's cube: [-1, 1]³, outward-facing, 12 triangles, flat; four
/// vertices per face carry its uvs, each face mapped onto [0, 1]² as
/// Mitsuba 3.9.1's cube does (read from its ray hits, see the tests of
/// src/render/uv.rs).
pub fn cube() -> Mesh {
    // corner k has x = +1 if k & 1, y = +1 if k & 2, z = +1 if k & 4
    let corner = |k: u32| {
        let s = |bit: u32| if k & bit != 0 { 1.0 } else { -1.0 };
        vec3(s(1), s(2), s(4))
    };
    // each face counter-clockwise seen from outside, with its uv of a
    // point p (a(c) = (c + 1)/2)
    fn a(c: f32) -> f32 {
        (c + 1.0) / 2.0
    }
    type FaceUv = fn(Vec3) -> [f32; 2];
    let faces: [([u32; 4], FaceUv); 6] = [
        ([1, 3, 7, 5], |p| [a(p.y), 1.0 - a(p.z)]),
        ([0, 4, 6, 2], |p| [a(p.y), a(p.z)]),
        ([2, 6, 7, 3], |p| [1.0 - a(p.x), 1.0 - a(p.z)]),
        ([0, 1, 5, 4], |p| [a(p.z), a(p.x)]),
        ([4, 5, 7, 6], |p| [a(p.y), a(p.x)]),
        ([0, 2, 3, 1], |p| [1.0 - a(p.y), a(p.x)]),
    ];
    let mut m = Mesh::default();
    let uvs = m.uvs.insert(Vec::new());
    for (f, (corners, uv)) in faces.iter().enumerate() {
        for &k in corners {
            m.positions.push(corner(k));
            uvs.push(uv(corner(k)));
        }
        let v = 4 * f as u32;
        m.triangles.push([v, v + 1, v + 2]);
        m.triangles.push([v, v + 2, v + 3]);
    }
    m
}

/// Mitsuba's disk: unit radius in the z = 0 plane, normal +z, as a fan of
/// [`DISK_SEGMENTS`] triangles (Mitsuba's is analytic; the fan's area is
/// π·(1 − 1.0e-4)). Its `uvs` are the vertices' (x, y), turned into
/// Mitsuba's (r, φ/2π) at each hit (`polar_uv`).
pub fn disk() -> Mesh {
    let n = DISK_SEGMENTS;
    let mut positions = vec![Vec3::ZERO];
    positions.extend((0..n).map(|i| {
        let (s, c) = (std::f64::consts::TAU * i as f64 / n as f64).sin_cos();
        vec3(c as f32, s as f32, 0.0)
    }));
    let triangles = (0..n as u32)
        .map(|i| [0, i + 1, (i + 1) % n as u32 + 1])
        .collect();
    let uvs = Some(positions.iter().map(|p| [p.x, p.y]).collect());
    Mesh {
        positions,
        normals: None,
        triangles,
        uvs,
        polar_uv: true,
        ..Mesh::default()
    }
}

/// The cylinder's mantle is tessellated into this many quads around its
/// axis. The polygon lies inside the circle, at most r·(1 − cos(π/n)) =
/// 1.9e-5·r from it, and a facet's normal is at most π/n = 0.35° from the
/// radial one (the vertex normals are exactly radial).
pub const CYLINDER_SEGMENTS: usize = 512;

/// Mitsuba's cylinder (src/shapes/cylinder.cpp) in object space: radius 1
/// around the z axis from z = 0 to z = 1, open at both ends, normals
/// pointing outward: [`CYLINDER_SEGMENTS`] quads, each two triangles, with
/// radial vertex normals. No uvs.
pub fn cylinder() -> Mesh {
    let n = CYLINDER_SEGMENTS;
    let mut positions = Vec::with_capacity(2 * n);
    let mut normals = Vec::with_capacity(2 * n);
    for i in 0..n {
        let (s, c) = (std::f64::consts::TAU * i as f64 / n as f64).sin_cos();
        let (s, c) = (s as f32, c as f32);
        for z in [0.0, 1.0] {
            positions.push(vec3(c, s, z));
            normals.push(vec3(c, s, 0.0));
        }
    }
    let mut triangles = Vec::with_capacity(2 * n);
    for i in 0..n as u32 {
        let j = (i + 1) % n as u32;
        let (a0, a1, b0, b1) = (2 * i, 2 * i + 1, 2 * j, 2 * j + 1);
        // counter-clockwise seen from outside: the winding normal is outward
        triangles.push([a0, b0, b1]);
        triangles.push([a0, b1, a1]);
    }
    Mesh {
        positions,
        normals: Some(normals),
        triangles,
        uvs: None,
        polar_uv: false,
        ..Mesh::default()
    }
}

/// The largest coordinate the renderer takes: its squares (distances and
/// areas) stay well inside single precision.
pub const COORDINATE_LIMIT: f64 = 1e15;

/// The message for geometry at `reach` from the origin, beyond the limit.
pub fn out_of_range(what: &str, reach: f64) -> String {
    format!(
        "{what} lies {reach:.3e} from the origin; the renderer computes in single precision and \
         squares distances, so keep coordinates within {COORDINATE_LIMIT:e} (scale the scene's units)"
    )
}

/// Object space to world space: positions by `point`, the mesh's normals by
/// `normal` (renormalised; dropped if `face_normals`), winding reversed for
/// mirrors, degenerate triangles dropped, and — for a mesh without normals
/// unless `face_normals` — Mitsuba's angle-weighted vertex normals. Returns
/// the mesh and how many degenerate triangles were dropped.
pub fn world_mesh(mut m: Mesh, t: &Transform, face_normals: bool) -> Result<(Mesh, usize), String> {
    if m.triangles.is_empty() {
        return Err("the mesh has no faces".into());
    }
    for (i, p) in m.positions.iter_mut().enumerate() {
        *p = t.point(*p);
        if !p.is_finite() {
            return Err(format!("vertex {i} is not finite after to_world"));
        }
        if p.abs().max_elem() as f64 > COORDINATE_LIMIT {
            return Err(out_of_range(
                &format!("vertex {i}"),
                p.abs().max_elem() as f64,
            ));
        }
    }
    m.normals = match m.normals.take() {
        Some(_) if face_normals => None,
        Some(ns) => Some(world_normals(ns, t)?),
        None => None,
    };
    if t.det3() < 0.0 {
        for tri in &mut m.triangles {
            tri.swap(1, 2);
        }
    }
    let before = m.triangles.len();
    let pos = &m.positions;
    let keep: Vec<bool> = m
        .triangles
        .iter()
        .map(|&[a, b, c]| {
            let (p0, p1, p2) = (pos[a as usize], pos[b as usize], pos[c as usize]);
            let n = (p1 - p0).cross(p2 - p0);
            n.length_squared() > 0.0 && n.is_finite()
        })
        .collect();
    let mut k = keep.iter();
    m.triangles.retain(|_| *k.next().unwrap_or(&false));
    if let Some(fc) = &mut m.face_colors {
        let mut k = keep.iter();
        fc.retain(|_| *k.next().unwrap_or(&false));
    }
    if m.triangles.is_empty() {
        return Err(format!(
            "all {before} triangles of the mesh are degenerate (zero area)"
        ));
    }
    if !face_normals && m.normals.is_none() {
        m.normals = Some(vertex_normals(&m));
    }
    let dropped = before - m.triangles.len();
    Ok((m, dropped))
}

/// Normals by the inverse transpose of `t` (as [`Transform::normal`], with
/// the inverse computed once), renormalised.
fn world_normals(ns: Vec<Vec3>, t: &Transform) -> Result<Vec<Vec3>, String> {
    let Some(inv) = t.inverse() else {
        return Err("to_world is singular, so the mesh normals cannot be transformed".into());
    };
    let m = inv.m;
    let mut out = Vec::with_capacity(ns.len());
    for (i, n) in ns.into_iter().enumerate() {
        let v = [n.x as f64, n.y as f64, n.z as f64];
        let r: [f64; 3] = std::array::from_fn(|j| (0..3).map(|k| m[k][j] * v[k]).sum());
        let w = vec3(r[0] as f32, r[1] as f32, r[2] as f32).normalize();
        if !w.is_finite() {
            return Err(format!("the normal of vertex {i} is zero or not finite"));
        }
        out.push(w);
    }
    Ok(out)
}

/// Angle-weighted vertex normals (Thürmer & Wüthrich 1998), as Mitsuba's
/// `Mesh::recompute_vertex_normals`. A vertex whose weighted sum vanishes
/// takes the normal of one of its triangles; an unused vertex gets +z.
pub fn vertex_normals(m: &Mesh) -> Vec<Vec3> {
    let mut sum = vec![Vec3::ZERO; m.positions.len()];
    let mut any = vec![None; m.positions.len()];
    for tri in &m.triangles {
        let p = tri.map(|i| m.positions[i as usize]);
        let n = (p[1] - p[0]).cross(p[2] - p[0]).normalize();
        for k in 0..3 {
            let a = (p[(k + 1) % 3] - p[k]).normalize();
            let b = (p[(k + 2) % 3] - p[k]).normalize();
            let angle = a.dot(b).clamp(-1.0, 1.0).acos();
            let v = tri[k] as usize;
            if angle.is_finite() {
                sum[v] += n * angle;
            }
            any[v].get_or_insert(n);
        }
    }
    sum.iter()
        .zip(any)
        .map(|(&s, fallback)| {
            let n = s.normalize();
            if n.is_finite() {
                n
            } else {
                fallback.unwrap_or(vec3(0.0, 0.0, 1.0))
            }
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn world_mesh_drops_degenerate_triangles_and_computes_normals() {
        let m = Mesh {
            positions: vec![
                vec3(0.0, 0.0, 0.0),
                vec3(1.0, 0.0, 0.0),
                vec3(0.0, 1.0, 0.0),
                vec3(2.0, 0.0, 0.0),
            ],
            normals: None,
            triangles: vec![[0, 1, 2], [0, 1, 3]],
            ..Mesh::default()
        };
        let (w, dropped) = world_mesh(m.clone(), &Transform::IDENTITY, false).unwrap();
        assert_eq!((w.triangles.len(), dropped), (1, 1));
        let n = w.normals.unwrap();
        assert_eq!(n[2], vec3(0.0, 0.0, 1.0));
        // vertex 3 lies only on the dropped triangle: it gets the +z fallback
        assert_eq!(n[3], vec3(0.0, 0.0, 1.0));
        let (flat, _) = world_mesh(m, &Transform::scale([1.0, 1.0, -1.0]), true).unwrap();
        assert!(flat.normals.is_none());
        assert_eq!(flat.triangles, vec![[0, 2, 1]]);
        let e = world_mesh(Mesh::default(), &Transform::IDENTITY, true).unwrap_err();
        assert_eq!(e, "the mesh has no faces");
        let normals = Mesh {
            normals: Some(vec![Vec3::ZERO; 3]),
            ..rectangle()
        };
        let e = world_mesh(normals, &Transform::scale([0.0, 1.0, 1.0]), false).unwrap_err();
        assert!(e.contains("singular"), "{e}");
    }
}
