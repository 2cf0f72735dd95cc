//! Wavefront OBJ reader: `v`, `vn`, `vt` and `f` statements, one output
//! vertex per distinct corner triple; every error names its line.

use std::collections::HashMap;
use std::str::SplitAsciiWhitespace;

use super::{Mesh, MeshError, fail, fan};
use crate::math::{Vec3, vec3};

/// Parses OBJ text: `v x y z [w]`, `vn x y z`, `vt ...` and `f` with corners
/// `v`, `v/vt`, `v//vn` or `v/vt/vn` (1-based; negative indices count back
/// from the last element defined so far). Other statements (`o`, `g`, `s`,
/// `usemtl`, `mtllib`, `l`, `p`, ...) are ignored.
///
/// As in Mitsuba 3 (src/shapes/obj.cpp) one output vertex is made per
/// distinct `(v, vt, vn)` corner triple, so texture seams split vertices just
/// as they do there. Normals are returned only when every face corner names
/// one; a file where some corners have normals and others do not is
/// rejected.
pub fn parse_obj(text: &str) -> Result<Mesh, MeshError> {
    let mut reader = ObjReader::default();
    for (i, raw) in text.lines().enumerate() {
        let line_no = i + 1;
        let line = raw.split('#').next().unwrap_or("");
        let mut tokens = line.split_ascii_whitespace();
        let Some(keyword) = tokens.next() else {
            continue;
        };
        match keyword {
            "v" | "vn" => reader.vector(line_no, keyword, tokens)?,
            "vt" => reader.texcoord(line_no, tokens)?,
            "f" => reader.face(line_no, tokens)?,
            _ => {}
        }
    }
    reader.finish()
}

/// A face corner: 0-based indices of its position, texture coordinate and
/// normal (the last two optional).
type Corner = (usize, Option<usize>, Option<usize>);

#[derive(Default)]
struct ObjReader {
    /// `v` and `vn` statements so far.
    v: Vec<Vec3>,
    vn: Vec<Vec3>,
    /// `vt` statements so far, v flipped (Mitsuba's `flip_tex_coords`
    /// default for OBJ).
    vt: Vec<[f32; 2]>,
    mesh: Mesh,
    /// Per output vertex: its corner's normal (zero if it has none).
    normals: Vec<Vec3>,
    /// Per output vertex: its corner's uv (zero if it has none).
    uvs: Vec<[f32; 2]>,
    corners_with_uv: usize,
    corners: HashMap<Corner, u32>,
    corners_with_normal: usize,
    corners_without_normal: usize,
    /// The first line where corners with and without normals have both been seen.
    first_mixed_line: usize,
}

impl ObjReader {
    /// A `v` or `vn` statement: three finite coordinates.
    fn vector(
        &mut self,
        line_no: usize,
        keyword: &str,
        mut tokens: SplitAsciiWhitespace,
    ) -> Result<(), MeshError> {
        let mut c = [0f32; 3];
        for (k, slot) in c.iter_mut().enumerate() {
            let tok = tokens.next().ok_or_else(|| {
                MeshError(format!(
                    "line {line_no}: '{keyword}' needs 3 coordinates, found {k}"
                ))
            })?;
            *slot = tok
                .parse::<f32>()
                .map_err(|_| MeshError(format!("line {line_no}: '{tok}' is not a number")))?;
        }
        let p = vec3(c[0], c[1], c[2]);
        if !p.is_finite() {
            let what = if keyword == "v" { "vertex" } else { "normal" };
            return fail(format!(
                "line {line_no}: {what} ({}, {}, {}) is not finite",
                c[0], c[1], c[2]
            ));
        }
        if keyword == "v" {
            self.v.push(p)
        } else {
            self.vn.push(p)
        }
        Ok(())
    }

    /// A `vt u [v [w]]` statement (v defaults to 0; w is ignored), stored
    /// as (u, 1 − v) as Mitsuba's OBJ loader does by default.
    fn texcoord(
        &mut self,
        line_no: usize,
        mut tokens: SplitAsciiWhitespace,
    ) -> Result<(), MeshError> {
        let mut uv = [0f32; 2];
        for (k, slot) in uv.iter_mut().enumerate() {
            match tokens.next() {
                Some(tok) => {
                    *slot = tok
                        .parse::<f32>()
                        .ok()
                        .filter(|v| v.is_finite())
                        .ok_or_else(|| {
                            MeshError(format!("line {line_no}: '{tok}' is not a finite number"))
                        })?
                }
                None if k == 0 => return fail(format!("line {line_no}: 'vt' needs a coordinate")),
                None => {}
            }
        }
        self.vt.push([uv[0], 1.0 - uv[1]]);
        Ok(())
    }

    /// An `f` statement: at least three corners, fan-triangulated.
    fn face(&mut self, line_no: usize, tokens: SplitAsciiWhitespace) -> Result<(), MeshError> {
        let mut face: Vec<u32> = Vec::new();
        for tok in tokens {
            let corner = self.corner(line_no, tok)?;
            if corner.2.is_none() {
                self.corners_without_normal += 1;
            } else {
                self.corners_with_normal += 1;
            }
            if self.corners_with_normal > 0
                && self.corners_without_normal > 0
                && self.first_mixed_line == 0
            {
                self.first_mixed_line = line_no;
            }
            face.push(self.vertex(corner));
        }
        if face.len() < 3 {
            return fail(format!(
                "line {line_no}: a face needs at least 3 vertices, found {}",
                face.len()
            ));
        }
        fan(&face, &mut self.mesh.triangles);
        Ok(())
    }

    /// Reads one face corner `v`, `v/vt`, `v//vn` or `v/vt/vn`.
    fn corner(&self, line_no: usize, tok: &str) -> Result<Corner, MeshError> {
        let mut parts = tok.split('/');
        let resolve = |s: Option<&str>, count: usize, what: &str| {
            resolve_index(s.unwrap_or(""), count, what, line_no, tok)
        };
        let Some(pi) = resolve(parts.next(), self.v.len(), "vertex")? else {
            return fail(format!(
                "line {line_no}: face corner '{tok}' has no vertex index"
            ));
        };
        let ti = resolve(parts.next(), self.vt.len(), "texture coordinate")?;
        let ni = resolve(parts.next(), self.vn.len(), "normal")?;
        if parts.next().is_some() {
            return fail(format!("line {line_no}: bad face corner '{tok}'"));
        }
        Ok((pi, ti, ni))
    }

    /// The output vertex of a corner, made on its first use.
    fn vertex(&mut self, corner: Corner) -> u32 {
        let next = self.mesh.positions.len() as u32;
        *self.corners.entry(corner).or_insert_with(|| {
            let (pi, ti, ni) = corner;
            self.mesh.positions.push(self.v[pi]);
            self.normals.push(ni.map_or(Vec3::ZERO, |ni| self.vn[ni]));
            self.uvs.push(ti.map_or([0.0; 2], |ti| self.vt[ti]));
            self.corners_with_uv += ti.is_some() as usize;
            next
        })
    }

    fn finish(mut self) -> Result<Mesh, MeshError> {
        if self.first_mixed_line != 0 {
            return fail(format!(
                "line {}: some face corners have normals (v//vn) and others do not; give all or none",
                self.first_mixed_line
            ));
        }
        if self.corners_with_normal > 0 {
            self.mesh.normals = Some(self.normals);
        }
        if self.corners_with_uv > 0 {
            self.mesh.uvs = Some(self.uvs);
        }
        Ok(self.mesh)
    }
}

/// One index of a face corner (1-based, or negative counting back from the
/// `count` defined so far) as a 0-based index; `None` if `s` is empty.
fn resolve_index(
    s: &str,
    count: usize,
    what: &str,
    line_no: usize,
    tok: &str,
) -> Result<Option<usize>, MeshError> {
    if s.is_empty() {
        return Ok(None);
    }
    let idx: i64 = s
        .parse()
        .map_err(|_| MeshError(format!("line {line_no}: bad face corner '{tok}'")))?;
    let resolved = if idx > 0 { idx - 1 } else { count as i64 + idx };
    if idx == 0 || resolved < 0 || resolved >= count as i64 {
        return fail(format!(
            "line {line_no}: face corner '{tok}' refers to {what} {idx}, but only {count} are defined so far"
        ));
    }
    Ok(Some(resolved as usize))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn obj_corner_forms_negative_indices_and_quads() {
        let text = "# a unit quad and a triangle\n\
                    v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\n\
                    vt 0 0\nvt 1 0\n\
                    vn 0 0 1\n\
                    f 1//1 2//1 3//1 4//1\n\
                    f -4//-1 -3//1 -1//1\n";
        let m = parse_obj(text).unwrap();
        // quad -> 2 triangles, plus 1; corners (v, vn) dedup to 4 vertices
        assert_eq!(m.triangles, vec![[0, 1, 2], [0, 2, 3], [0, 1, 3]]);
        assert_eq!(m.positions.len(), 4);
        assert_eq!(m.normals.as_ref().unwrap().len(), 4);
        assert_eq!(m.positions[3], vec3(0.0, 1.0, 0.0));

        let m = parse_obj("v 0 0 0\nv 1 0 0\nv 0 1 0\nvt 0 0\nf 1/1 2/1 3/1\nf 1 2 3\n").unwrap();
        // (v, vt) and (v) are different corners, as in Mitsuba
        assert_eq!(m.positions.len(), 6);
        assert!(m.normals.is_none());
        let m = parse_obj("v 0 0 0\nv 1 0 0\nv 0 1 0\nvt 0 0\nvn 0 0 1\nf 1/1/1 2/1/1 3/1/1\n")
            .unwrap();
        assert_eq!(m.triangles.len(), 1);
        assert!(m.normals.is_some());
        // a pentagon fans into three triangles
        let m = parse_obj("v 0 0 0\nv 1 0 0\nv 2 1 0\nv 1 2 0\nv 0 1 0\nf 1 2 3 4 5\n").unwrap();
        assert_eq!(m.triangles, vec![[0, 1, 2], [0, 2, 3], [0, 3, 4]]);
    }

    #[test]
    fn obj_errors_say_which_line() {
        let e = parse_obj("v 0 0 0\nv 1 0 0\nf 1 2 3\n").unwrap_err();
        assert!(
            e.0.starts_with("line 3:") && e.0.contains("vertex 3"),
            "{e}"
        );
        let e = parse_obj("v 0 0 0\nv 1 nan 0\nv 0 1 0\nf 1 2 3\n").unwrap_err();
        assert!(
            e.0.starts_with("line 2:") && e.0.contains("not finite"),
            "{e}"
        );
        let e = parse_obj("v 0 0 0\nv 1 x 0\n").unwrap_err();
        assert!(e.0.starts_with("line 2:"), "{e}");
        let e = parse_obj("v 0 0 0\nv 1 0 0\nv 0 1 0\nvn 0 0 1\nf 1//1 2//1 3\n").unwrap_err();
        assert!(e.0.contains("some face corners have normals"), "{e}");
        let e = parse_obj("v 0 0 0\nv 1 0 0\nf 1 2\n").unwrap_err();
        assert!(e.0.contains("at least 3"), "{e}");
        let e = parse_obj("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 0 1 2\n").unwrap_err();
        assert!(e.0.contains("refers to vertex 0"), "{e}");
    }
}
