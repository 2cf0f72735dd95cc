//! Triangle-mesh file readers for the `obj` and `ply` shapes: Wavefront OBJ
//! and Stanford PLY (ascii, binary little- and big-endian).
//!
//! Both return the mesh in object space as a [`Mesh`]: positions, the
//! file's per-vertex normals when it has them (not renormalised or
//! transformed; the scene loader does that) and counter-clockwise triangles,
//! polygons fan-triangulated from their first vertex. Texture coordinates,
//! colours and every other attribute are read past and dropped.

use std::collections::HashMap;
use std::path::Path;

use super::Mesh;
use crate::math::{Vec3, vec3};

/// Why a mesh file could not be read. The message is one line and says
/// where in the file (OBJ: `line N`; PLY: header line or element index).
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("{0}")]
pub struct MeshError(pub String);

fn err<T>(msg: impl Into<String>) -> Result<T, MeshError> {
    Err(MeshError(msg.into()))
}

/// Reads a mesh file, choosing the format by extension (`.obj` or `.ply`,
/// any case).
pub fn load(path: &Path) -> Result<Mesh, MeshError> {
    let ext = path
        .extension()
        .and_then(|e| e.to_str())
        .map(str::to_ascii_lowercase);
    match ext.as_deref() {
        Some("obj") => load_obj(path),
        Some("ply") => load_ply(path),
        _ => err("unknown mesh format (expected a .obj or .ply file)"),
    }
}

fn read(path: &Path) -> Result<Vec<u8>, MeshError> {
    std::fs::read(path).map_err(|e| MeshError(format!("cannot read the file: {e}")))
}

/// Reads a Wavefront OBJ file (see [`parse_obj`]).
pub fn load_obj(path: &Path) -> Result<Mesh, MeshError> {
    let bytes = read(path)?;
    let text = String::from_utf8_lossy(&bytes);
    parse_obj(&text)
}

/// Reads a PLY file (see [`parse_ply`]).
pub fn load_ply(path: &Path) -> Result<Mesh, MeshError> {
    parse_ply(&read(path)?)
}

// ---------------------------------------------------------------------------
// OBJ
// ---------------------------------------------------------------------------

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
    let mut v: Vec<Vec3> = Vec::new();
    let mut vn: Vec<Vec3> = Vec::new();
    let mut vt_count = 0usize;
    let mut mesh = Mesh::default();
    let mut normals: Vec<Vec3> = Vec::new();
    // corner key (v, vt, vn), 0-based with usize::MAX for "absent"
    let mut map: HashMap<(usize, usize, usize), u32> = HashMap::new();
    let mut corners_with_normal = 0usize;
    let mut corners_without_normal = 0usize;
    let mut first_mixed_line = 0usize;

    for (i, raw) in text.lines().enumerate() {
        let line_no = i + 1;
        let line = raw.split('#').next().unwrap_or("");
        let mut tokens = line.split_ascii_whitespace();
        let Some(keyword) = tokens.next() else {
            continue;
        };
        match keyword {
            "v" | "vn" => {
                let mut c = [0f32; 3];
                for (k, slot) in c.iter_mut().enumerate() {
                    let tok = tokens.next().ok_or_else(|| {
                        MeshError(format!(
                            "line {line_no}: '{keyword}' needs 3 coordinates, found {k}"
                        ))
                    })?;
                    *slot = tok.parse::<f32>().map_err(|_| {
                        MeshError(format!("line {line_no}: '{tok}' is not a number"))
                    })?;
                }
                let p = vec3(c[0], c[1], c[2]);
                if !p.is_finite() {
                    let what = if keyword == "v" { "vertex" } else { "normal" };
                    return err(format!(
                        "line {line_no}: {what} ({}, {}, {}) is not finite",
                        c[0], c[1], c[2]
                    ));
                }
                if keyword == "v" {
                    v.push(p)
                } else {
                    vn.push(p)
                }
            }
            "vt" => vt_count += 1,
            "f" => {
                let mut face: Vec<u32> = Vec::new();
                for tok in tokens {
                    let mut parts = tok.split('/');
                    let resolve = |s: Option<&str>,
                                   count: usize,
                                   what: &str|
                     -> Result<usize, MeshError> {
                        let s = s.unwrap_or("");
                        if s.is_empty() {
                            return Ok(usize::MAX);
                        }
                        let idx: i64 = s.parse().map_err(|_| {
                            MeshError(format!("line {line_no}: bad face corner '{tok}'"))
                        })?;
                        let resolved = if idx > 0 { idx - 1 } else { count as i64 + idx };
                        if idx == 0 || resolved < 0 || resolved >= count as i64 {
                            return err(format!(
                                "line {line_no}: face corner '{tok}' refers to {what} {idx}, but only {count} are defined so far"
                            ));
                        }
                        Ok(resolved as usize)
                    };
                    let pi = resolve(parts.next(), v.len(), "vertex")?;
                    if pi == usize::MAX {
                        return err(format!(
                            "line {line_no}: face corner '{tok}' has no vertex index"
                        ));
                    }
                    let ti = resolve(parts.next(), vt_count, "texture coordinate")?;
                    let ni = resolve(parts.next(), vn.len(), "normal")?;
                    if parts.next().is_some() {
                        return err(format!("line {line_no}: bad face corner '{tok}'"));
                    }
                    if ni == usize::MAX {
                        corners_without_normal += 1;
                    } else {
                        corners_with_normal += 1;
                    }
                    if corners_with_normal > 0
                        && corners_without_normal > 0
                        && first_mixed_line == 0
                    {
                        first_mixed_line = line_no;
                    }
                    let next = mesh.positions.len() as u32;
                    let id = *map.entry((pi, ti, ni)).or_insert_with(|| {
                        mesh.positions.push(v[pi]);
                        normals.push(if ni == usize::MAX { Vec3::ZERO } else { vn[ni] });
                        next
                    });
                    face.push(id);
                }
                if face.len() < 3 {
                    return err(format!(
                        "line {line_no}: a face needs at least 3 vertices, found {}",
                        face.len()
                    ));
                }
                fan(&face, &mut mesh.triangles);
            }
            _ => {}
        }
    }
    if first_mixed_line != 0 {
        return err(format!(
            "line {first_mixed_line}: some face corners have normals (v//vn) and others do not; give all or none"
        ));
    }
    if corners_with_normal > 0 {
        mesh.normals = Some(normals);
    }
    Ok(mesh)
}

/// Fan-triangulates a polygon from its first vertex.
fn fan(face: &[u32], out: &mut Vec<[u32; 3]>) {
    for k in 1..face.len() - 1 {
        out.push([face[0], face[k], face[k + 1]]);
    }
}

// ---------------------------------------------------------------------------
// PLY
// ---------------------------------------------------------------------------

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Format {
    Ascii,
    BinaryLe,
    BinaryBe,
}

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Scalar {
    I8,
    U8,
    I16,
    U16,
    I32,
    U32,
    F32,
    F64,
}

impl Scalar {
    fn parse(s: &str) -> Option<Scalar> {
        Some(match s {
            "char" | "int8" => Scalar::I8,
            "uchar" | "uint8" => Scalar::U8,
            "short" | "int16" => Scalar::I16,
            "ushort" | "uint16" => Scalar::U16,
            "int" | "int32" => Scalar::I32,
            "uint" | "uint32" => Scalar::U32,
            "float" | "float32" => Scalar::F32,
            "double" | "float64" => Scalar::F64,
            _ => return None,
        })
    }
    fn size(self) -> usize {
        match self {
            Scalar::I8 | Scalar::U8 => 1,
            Scalar::I16 | Scalar::U16 => 2,
            Scalar::I32 | Scalar::U32 | Scalar::F32 => 4,
            Scalar::F64 => 8,
        }
    }
    fn is_integer(self) -> bool {
        !matches!(self, Scalar::F32 | Scalar::F64)
    }
}

#[derive(Clone, Debug)]
enum PropKind {
    Scalar(Scalar),
    List { count: Scalar, item: Scalar },
}

#[derive(Clone, Debug)]
struct Property {
    name: String,
    kind: PropKind,
}

#[derive(Clone, Debug)]
struct Element {
    name: String,
    count: usize,
    props: Vec<Property>,
}

/// Reads values from the body of a PLY file.
struct Body<'a> {
    format: Format,
    data: &'a [u8],
    pos: usize,
    /// ascii: the body split into whitespace-separated tokens
    tokens: Vec<&'a str>,
}

impl<'a> Body<'a> {
    fn new(format: Format, data: &'a [u8]) -> Result<Body<'a>, MeshError> {
        let tokens = if format == Format::Ascii {
            std::str::from_utf8(data)
                .map_err(|_| MeshError("ascii body is not valid text".into()))?
                .split_ascii_whitespace()
                .collect()
        } else {
            Vec::new()
        };
        Ok(Body {
            format,
            data,
            pos: 0,
            tokens,
        })
    }

    /// Reads one value as f64 (exact for every PLY integer type).
    fn read(&mut self, ty: Scalar) -> Result<f64, BodyError> {
        if self.format == Format::Ascii {
            let tok = *self.tokens.get(self.pos).ok_or(BodyError::End)?;
            self.pos += 1;
            return match tok.parse::<f64>() {
                Ok(v) if !ty.is_integer() || v.fract() == 0.0 => Ok(v),
                _ => Err(BodyError::Bad(tok.to_string())),
            };
        }
        let n = ty.size();
        let bytes = self
            .data
            .get(self.pos..self.pos + n)
            .ok_or(BodyError::End)?;
        self.pos += n;
        let mut b = [0u8; 8];
        b[..n].copy_from_slice(bytes);
        if self.format == Format::BinaryBe {
            b[..n].reverse();
        }
        Ok(match ty {
            Scalar::I8 => b[0] as i8 as f64,
            Scalar::U8 => b[0] as f64,
            Scalar::I16 => i16::from_le_bytes([b[0], b[1]]) as f64,
            Scalar::U16 => u16::from_le_bytes([b[0], b[1]]) as f64,
            Scalar::I32 => i32::from_le_bytes([b[0], b[1], b[2], b[3]]) as f64,
            Scalar::U32 => u32::from_le_bytes([b[0], b[1], b[2], b[3]]) as f64,
            Scalar::F32 => f32::from_le_bytes([b[0], b[1], b[2], b[3]]) as f64,
            Scalar::F64 => f64::from_le_bytes(b),
        })
    }

    /// Skips `n` values of `ty` without interpreting them.
    fn skip(&mut self, ty: Scalar, n: usize) -> Result<(), BodyError> {
        let len = if self.format == Format::Ascii {
            n
        } else {
            ty.size().checked_mul(n).ok_or(BodyError::End)?
        };
        let avail = if self.format == Format::Ascii {
            self.tokens.len()
        } else {
            self.data.len()
        };
        if self.pos.checked_add(len).is_none_or(|end| end > avail) {
            return Err(BodyError::End);
        }
        self.pos += len;
        Ok(())
    }

    /// Reads a list length.
    fn read_len(&mut self, ty: Scalar) -> Result<usize, BodyError> {
        let n = self.read(ty)?;
        if n < 0.0 {
            return Err(BodyError::Bad(format!("{n} (a negative list length)")));
        }
        Ok(n as usize)
    }
}

enum BodyError {
    End,
    Bad(String),
}

/// Splits off the header: returns its lines and the byte offset of the body.
fn split_header(bytes: &[u8]) -> Result<(Vec<String>, usize), MeshError> {
    let mut lines = Vec::new();
    let mut start = 0;
    while start < bytes.len() {
        let end = bytes[start..]
            .iter()
            .position(|&b| b == b'\n')
            .map(|p| start + p);
        let Some(end) = end else { break };
        let line = String::from_utf8_lossy(&bytes[start..end])
            .trim_end_matches('\r')
            .to_string();
        start = end + 1;
        let done = line.trim() == "end_header";
        lines.push(line);
        if done {
            return Ok((lines, start));
        }
        if lines.len() == 1 && lines[0].trim() != "ply" {
            return err("not a PLY file (it does not start with 'ply')");
        }
    }
    if lines.is_empty() || lines[0].trim() != "ply" {
        return err("not a PLY file (it does not start with 'ply')");
    }
    err("the header has no 'end_header' line")
}

/// Parses a PLY file. The `vertex` element must have `x`, `y`, `z` (float or
/// double; any other type is accepted too) and may have `nx`, `ny`, `nz`;
/// the `face` element's `vertex_indices` (or `vertex_index`) list gives the
/// polygons. Every other property and element is skipped.
pub fn parse_ply(bytes: &[u8]) -> Result<Mesh, MeshError> {
    let (lines, body_start) = split_header(bytes)?;
    let mut format = None;
    let mut elements: Vec<Element> = Vec::new();
    for (i, line) in lines.iter().enumerate().skip(1) {
        let hline = i + 1;
        let t: Vec<&str> = line.split_ascii_whitespace().collect();
        match t.first().copied() {
            None | Some("comment") | Some("obj_info") | Some("end_header") => {}
            Some("format") => {
                format = Some(match t.get(1).copied() {
                    Some("ascii") => Format::Ascii,
                    Some("binary_little_endian") => Format::BinaryLe,
                    Some("binary_big_endian") => Format::BinaryBe,
                    other => {
                        return err(format!(
                            "header line {hline}: unknown format '{}'",
                            other.unwrap_or("")
                        ));
                    }
                });
            }
            Some("element") => {
                let (Some(name), Some(count)) =
                    (t.get(1), t.get(2).and_then(|c| c.parse::<usize>().ok()))
                else {
                    return err(format!(
                        "header line {hline}: expected 'element <name> <count>'"
                    ));
                };
                elements.push(Element {
                    name: name.to_string(),
                    count,
                    props: Vec::new(),
                });
            }
            Some("property") => {
                let Some(el) = elements.last_mut() else {
                    return err(format!(
                        "header line {hline}: 'property' before any 'element'"
                    ));
                };
                let bad = || {
                    MeshError(format!(
                        "header line {hline}: cannot read property '{line}'"
                    ))
                };
                let prop = if t.get(1) == Some(&"list") {
                    let count = t.get(2).and_then(|s| Scalar::parse(s)).ok_or_else(bad)?;
                    let item = t.get(3).and_then(|s| Scalar::parse(s)).ok_or_else(bad)?;
                    let name = t.get(4).ok_or_else(bad)?;
                    if !count.is_integer() {
                        return err(format!(
                            "header line {hline}: list count type must be an integer type"
                        ));
                    }
                    Property {
                        name: name.to_string(),
                        kind: PropKind::List { count, item },
                    }
                } else {
                    let ty = t.get(1).and_then(|s| Scalar::parse(s)).ok_or_else(bad)?;
                    let name = t.get(2).ok_or_else(bad)?;
                    Property {
                        name: name.to_string(),
                        kind: PropKind::Scalar(ty),
                    }
                };
                el.props.push(prop);
            }
            Some(other) => return err(format!("header line {hline}: unknown keyword '{other}'")),
        }
    }
    let format = format.ok_or_else(|| MeshError("the header has no 'format' line".into()))?;
    let mut body = Body::new(format, &bytes[body_start..])?;

    let mut mesh = Mesh::default();
    let mut normals: Vec<Vec3> = Vec::new();
    let mut has_normals = false;
    let mut vertex_count: Option<usize> = None;
    let mut faces_seen = false;

    for el in &elements {
        let name = el.name.as_str();
        let fail = |k: usize, e: BodyError| match e {
            BodyError::End => MeshError(format!(
                "the file ends inside element '{name}' #{k} (of {})",
                el.count
            )),
            BodyError::Bad(tok) => MeshError(format!("element '{name}' #{k}: cannot read '{tok}'")),
        };
        // Reads past one property of an element instance.
        let skip_prop = |body: &mut Body, prop: &Property| -> Result<(), BodyError> {
            match prop.kind {
                PropKind::Scalar(ty) => body.skip(ty, 1),
                PropKind::List { count, item } => {
                    let n = body.read_len(count)?;
                    body.skip(item, n)
                }
            }
        };
        match name {
            "vertex" => {
                let find = |n: &str| el.props.iter().position(|p| p.name == n);
                let (Some(ix), Some(iy), Some(iz)) = (find("x"), find("y"), find("z")) else {
                    return err("element 'vertex' lacks one of the properties x, y, z");
                };
                let normal_idx = match (find("nx"), find("ny"), find("nz")) {
                    (Some(a), Some(b), Some(c)) => Some([a, b, c]),
                    (None, None, None) => None,
                    _ => return err("element 'vertex' has only some of the properties nx, ny, nz"),
                };
                for p in [ix, iy, iz]
                    .into_iter()
                    .chain(normal_idx.into_iter().flatten())
                {
                    if matches!(el.props[p].kind, PropKind::List { .. }) {
                        return err(format!(
                            "vertex property '{}' must not be a list",
                            el.props[p].name
                        ));
                    }
                }
                has_normals = normal_idx.is_some();
                // the header count is not trusted for allocation: a vertex takes at least a byte
                mesh.positions.reserve(el.count.min(bytes.len()));
                let mut vals = vec![0f64; el.props.len()];
                for k in 0..el.count {
                    for (j, prop) in el.props.iter().enumerate() {
                        match prop.kind {
                            PropKind::Scalar(ty) => {
                                vals[j] = body.read(ty).map_err(|e| fail(k, e))?
                            }
                            PropKind::List { .. } => {
                                skip_prop(&mut body, prop).map_err(|e| fail(k, e))?
                            }
                        }
                    }
                    let p = vec3(vals[ix] as f32, vals[iy] as f32, vals[iz] as f32);
                    if !p.is_finite() {
                        return err(format!(
                            "vertex {k} ({}, {}, {}) is not finite",
                            vals[ix], vals[iy], vals[iz]
                        ));
                    }
                    mesh.positions.push(p);
                    if let Some([a, b, c]) = normal_idx {
                        let n = vec3(vals[a] as f32, vals[b] as f32, vals[c] as f32);
                        if !n.is_finite() {
                            return err(format!("the normal of vertex {k} is not finite"));
                        }
                        normals.push(n);
                    }
                }
                vertex_count = Some(el.count);
            }
            "face" => {
                let Some(li) = el
                    .props
                    .iter()
                    .position(|p| p.name == "vertex_indices" || p.name == "vertex_index")
                else {
                    return err("element 'face' has no 'vertex_indices' list");
                };
                let PropKind::List { count, item } = el.props[li].kind else {
                    return err("face property 'vertex_indices' must be a list");
                };
                if !item.is_integer() {
                    return err("face property 'vertex_indices' must have an integer item type");
                }
                faces_seen = true;
                let mut poly: Vec<u32> = Vec::new();
                for k in 0..el.count {
                    for (j, prop) in el.props.iter().enumerate() {
                        if j != li {
                            skip_prop(&mut body, prop).map_err(|e| fail(k, e))?;
                            continue;
                        }
                        let n = body.read_len(count).map_err(|e| fail(k, e))?;
                        if n < 3 {
                            return err(format!(
                                "face {k} has {n} vertices; a face needs at least 3"
                            ));
                        }
                        poly.clear();
                        for _ in 0..n {
                            let idx = body.read(item).map_err(|e| fail(k, e))?;
                            if idx < 0.0 || idx > u32::MAX as f64 {
                                return err(format!("face {k} has the invalid vertex index {idx}"));
                            }
                            poly.push(idx as u32);
                        }
                        fan(&poly, &mut mesh.triangles);
                    }
                }
            }
            _ => {
                for k in 0..el.count {
                    for prop in &el.props {
                        skip_prop(&mut body, prop).map_err(|e| fail(k, e))?;
                    }
                }
            }
        }
    }
    let Some(nv) = vertex_count else {
        return err("the file has no 'vertex' element");
    };
    if !faces_seen {
        return err("the file has no 'face' element");
    }
    if let Some(bad) = mesh.triangles.iter().flatten().find(|&&i| i as usize >= nv) {
        return err(format!(
            "a face refers to vertex {bad}, but the file has only {nv} vertices"
        ));
    }
    if has_normals {
        mesh.normals = Some(normals);
    }
    Ok(mesh)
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

    /// A PLY with an extra vertex property (`u`, float), an extra face list
    /// (`texcoord`), an extra scalar, an unknown element before and after,
    /// normals, and a quad plus a triangle.
    fn ply_bytes(format: &str, big: bool) -> Vec<u8> {
        let header = format!(
            "ply\r\nformat {format} 1.0\r\ncomment made by a test\r\n\
             element material 1\r\nproperty uchar red\r\nproperty list uchar float weights\r\n\
             element vertex 4\r\nproperty float x\r\nproperty double y\r\nproperty float z\r\n\
             property float u\r\nproperty float nx\r\nproperty float ny\r\nproperty float nz\r\n\
             element face 2\r\nproperty uchar flags\r\nproperty list uchar int vertex_indices\r\n\
             property list uint float texcoord\r\n\
             element edge 1\r\nproperty int vertex1\r\nproperty int vertex2\r\n\
             end_header\r\n"
        );
        let verts = [
            [0.0, 0.0, 0.0],
            [1.0, 0.0, 0.0],
            [1.0, 1.0, 0.5],
            [0.0, 1.0, 0.0],
        ];
        let mut out = header.into_bytes();
        if format == "ascii" {
            out.extend_from_slice(b"7 2 0.5 0.25\n");
            for v in verts {
                out.extend_from_slice(format!("{} {} {} 9.5 0 0 2\n", v[0], v[1], v[2]).as_bytes());
            }
            out.extend_from_slice(b"1 4 0 1 2 3 2 0.1 0.2\n0 3 0 2 3 0\n0 1\n");
            return out;
        }
        let f32b = |x: f32| {
            if big {
                x.to_be_bytes()
            } else {
                x.to_le_bytes()
            }
        };
        let f64b = |x: f64| {
            if big {
                x.to_be_bytes()
            } else {
                x.to_le_bytes()
            }
        };
        let i32b = |x: i32| {
            if big {
                x.to_be_bytes()
            } else {
                x.to_le_bytes()
            }
        };
        let u32b = |x: u32| {
            if big {
                x.to_be_bytes()
            } else {
                x.to_le_bytes()
            }
        };
        out.push(7);
        out.push(2);
        out.extend(f32b(0.5));
        out.extend(f32b(0.25));
        for v in verts {
            out.extend(f32b(v[0] as f32));
            out.extend(f64b(v[1]));
            out.extend(f32b(v[2] as f32));
            out.extend(f32b(9.5));
            out.extend(f32b(0.0));
            out.extend(f32b(0.0));
            out.extend(f32b(2.0));
        }
        out.push(1);
        out.push(4);
        for i in [0, 1, 2, 3] {
            out.extend(i32b(i));
        }
        out.extend(u32b(2));
        out.extend(f32b(0.1));
        out.extend(f32b(0.2));
        out.push(0);
        out.push(3);
        for i in [0, 2, 3] {
            out.extend(i32b(i));
        }
        out.extend(u32b(0));
        out.extend(i32b(0));
        out.extend(i32b(1));
        out
    }

    #[test]
    fn ply_ascii_and_binary_agree() {
        for (format, big) in [
            ("ascii", false),
            ("binary_little_endian", false),
            ("binary_big_endian", true),
        ] {
            let m = parse_ply(&ply_bytes(format, big)).unwrap_or_else(|e| panic!("{format}: {e}"));
            assert_eq!(m.positions.len(), 4, "{format}");
            assert_eq!(m.positions[2], vec3(1.0, 1.0, 0.5), "{format}");
            assert_eq!(
                m.triangles,
                vec![[0, 1, 2], [0, 2, 3], [0, 2, 3]],
                "{format}"
            );
            let n = m.normals.unwrap();
            assert!(n.iter().all(|&n| n == vec3(0.0, 0.0, 2.0)), "{format}");
        }
    }

    #[test]
    fn ply_variants_and_errors() {
        let h = |body: &str| {
            format!(
                "ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\nproperty float y\nproperty float z\nelement face 1\nproperty list int uint vertex_index\nend_header\n{body}"
            )
        };
        let m = parse_ply(h("0 0 0 1 0 0 0 1 0\n3 0 1 2\n").as_bytes()).unwrap();
        assert_eq!(m.triangles, vec![[0, 1, 2]]);
        assert!(m.normals.is_none());
        let e = parse_ply(h("0 0 0 1 0 0 0 1 0\n3 0 1 3\n").as_bytes()).unwrap_err();
        assert!(e.0.contains("vertex 3") && e.0.contains("only 3"), "{e}");
        let e = parse_ply(h("0 0 0 1 nan 0 0 1 0\n3 0 1 2\n").as_bytes()).unwrap_err();
        assert!(
            e.0.contains("vertex 1") && e.0.contains("not finite"),
            "{e}"
        );
        let e = parse_ply(h("0 0 0 1 0 0 0 1 0\n3 0 1\n").as_bytes()).unwrap_err();
        assert!(e.0.contains("ends inside element 'face' #0"), "{e}");
        assert!(
            parse_ply(b"plx\nformat ascii 1.0\nend_header\n")
                .unwrap_err()
                .0
                .contains("not a PLY")
        );
        assert!(
            parse_ply(b"ply\nformat ascii 1.0\n")
                .unwrap_err()
                .0
                .contains("end_header")
        );
        let e = parse_ply(
            b"ply\nformat ascii 1.0\nelement vertex 1\nproperty float x\nend_header\n0\n",
        )
        .unwrap_err();
        assert!(e.0.contains("x, y, z"), "{e}");
        // binary truncated
        // a header promising more than the file holds fails cleanly
        let e = parse_ply(b"ply\nformat binary_little_endian 1.0\nelement vertex 1000000000000\nproperty float x\nproperty float y\nproperty float z\nelement face 0\nproperty list uchar int vertex_indices\nend_header\n").unwrap_err();
        assert!(e.0.contains("ends inside element 'vertex' #0"), "{e}");
        let mut b = ply_bytes("binary_little_endian", false);
        b.truncate(b.len() - 10);
        assert!(parse_ply(&b).unwrap_err().0.contains("ends inside"));
    }
}
