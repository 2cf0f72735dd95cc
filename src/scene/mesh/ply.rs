//! Stanford PLY reader: the header's `format`, `element` and `property`
//! declarations, then the body (ascii tokens, or binary little- or
//! big-endian values) element by element. Only `vertex` (`x`, `y`, `z`,
//! optionally `nx`, `ny`, `nz`) and `face` (`vertex_indices` or
//! `vertex_index`) are interpreted; every other property and element is
//! skipped. Errors name the header line or the element and its index.

use super::{Mesh, MeshError, fail, fan};
use crate::math::{Vec3, vec3};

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
enum PropertyType {
    Scalar(Scalar),
    List { count: Scalar, item: Scalar },
}

/// A `property` line of the header.
#[derive(Clone, Debug)]
struct PropertyDecl {
    name: String,
    ty: PropertyType,
}

/// An `element` line of the header with its properties.
#[derive(Clone, Debug)]
struct ElementDecl {
    name: String,
    count: usize,
    properties: Vec<PropertyDecl>,
}

impl ElementDecl {
    fn find(&self, name: &str) -> Option<usize> {
        self.properties.iter().position(|p| p.name == name)
    }

    /// The message for a failure to read instance `k` of this element.
    fn body_error(&self, k: usize, e: BodyError) -> MeshError {
        let name = &self.name;
        match e {
            BodyError::End => MeshError(format!(
                "the file ends inside element '{name}' #{k} (of {})",
                self.count
            )),
            BodyError::Unreadable(tok) => {
                MeshError(format!("element '{name}' #{k}: cannot read '{tok}'"))
            }
        }
    }
}

struct Header {
    format: Format,
    elements: Vec<ElementDecl>,
    /// Byte offset of the body.
    body_start: usize,
}

/// Reads values from the body of a PLY file.
struct Body<'a> {
    format: Format,
    data: &'a [u8],
    pos: usize,
    /// ascii: the body split into whitespace-separated tokens
    tokens: Vec<&'a str>,
}

enum BodyError {
    End,
    Unreadable(String),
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
                _ => Err(BodyError::Unreadable(tok.to_string())),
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
            return Err(BodyError::Unreadable(format!(
                "{n} (a negative list length)"
            )));
        }
        Ok(n as usize)
    }

    /// Reads past one property of an element instance.
    fn skip_property(&mut self, prop: &PropertyDecl) -> Result<(), BodyError> {
        match prop.ty {
            PropertyType::Scalar(ty) => self.skip(ty, 1),
            PropertyType::List { count, item } => {
                let n = self.read_len(count)?;
                self.skip(item, n)
            }
        }
    }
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
            return fail("not a PLY file (it does not start with 'ply')");
        }
    }
    if lines.is_empty() || lines[0].trim() != "ply" {
        return fail("not a PLY file (it does not start with 'ply')");
    }
    fail("the header has no 'end_header' line")
}

/// Reads the header's declarations.
fn parse_header(bytes: &[u8]) -> Result<Header, MeshError> {
    let (lines, body_start) = split_header(bytes)?;
    let mut format = None;
    let mut elements: Vec<ElementDecl> = Vec::new();
    for (i, line) in lines.iter().enumerate().skip(1) {
        let header_line = i + 1;
        let t: Vec<&str> = line.split_ascii_whitespace().collect();
        match t.first().copied() {
            None | Some("comment") | Some("obj_info") | Some("end_header") => {}
            Some("format") => {
                format = Some(match t.get(1).copied() {
                    Some("ascii") => Format::Ascii,
                    Some("binary_little_endian") => Format::BinaryLe,
                    Some("binary_big_endian") => Format::BinaryBe,
                    other => {
                        return fail(format!(
                            "header line {header_line}: unknown format '{}'",
                            other.unwrap_or("")
                        ));
                    }
                });
            }
            Some("element") => {
                let (Some(name), Some(count)) =
                    (t.get(1), t.get(2).and_then(|c| c.parse::<usize>().ok()))
                else {
                    return fail(format!(
                        "header line {header_line}: expected 'element <name> <count>'"
                    ));
                };
                elements.push(ElementDecl {
                    name: name.to_string(),
                    count,
                    properties: Vec::new(),
                });
            }
            Some("property") => {
                let Some(el) = elements.last_mut() else {
                    return fail(format!(
                        "header line {header_line}: 'property' before any 'element'"
                    ));
                };
                el.properties.push(parse_property(&t, line, header_line)?);
            }
            Some(other) => {
                return fail(format!(
                    "header line {header_line}: unknown keyword '{other}'"
                ));
            }
        }
    }
    let format = format.ok_or_else(|| MeshError("the header has no 'format' line".into()))?;
    Ok(Header {
        format,
        elements,
        body_start,
    })
}

/// A `property <type> <name>` or `property list <count> <item> <name>`
/// line, split into tokens `t`.
fn parse_property(t: &[&str], line: &str, header_line: usize) -> Result<PropertyDecl, MeshError> {
    let bad = || {
        MeshError(format!(
            "header line {header_line}: cannot read property '{line}'"
        ))
    };
    if t.get(1) == Some(&"list") {
        let count = t.get(2).and_then(|s| Scalar::parse(s)).ok_or_else(bad)?;
        let item = t.get(3).and_then(|s| Scalar::parse(s)).ok_or_else(bad)?;
        let name = t.get(4).ok_or_else(bad)?;
        if !count.is_integer() {
            return fail(format!(
                "header line {header_line}: list count type must be an integer type"
            ));
        }
        Ok(PropertyDecl {
            name: name.to_string(),
            ty: PropertyType::List { count, item },
        })
    } else {
        let ty = t.get(1).and_then(|s| Scalar::parse(s)).ok_or_else(bad)?;
        let name = t.get(2).ok_or_else(bad)?;
        Ok(PropertyDecl {
            name: name.to_string(),
            ty: PropertyType::Scalar(ty),
        })
    }
}

/// Parses a PLY file. The `vertex` element must have `x`, `y`, `z` (float or
/// double; any other type is accepted too) and may have `nx`, `ny`, `nz`;
/// the `face` element's `vertex_indices` (or `vertex_index`) list gives the
/// polygons. Every other property and element is skipped.
pub fn parse_ply(bytes: &[u8]) -> Result<Mesh, MeshError> {
    let header = parse_header(bytes)?;
    let mut body = Body::new(header.format, &bytes[header.body_start..])?;

    let mut mesh = Mesh::default();
    let mut normals: Vec<Vec3> = Vec::new();
    let mut has_normals = false;
    let mut vertex_count: Option<usize> = None;
    let mut faces_seen = false;

    for el in &header.elements {
        match el.name.as_str() {
            "vertex" => {
                has_normals = read_vertices(el, &mut body, &mut mesh, &mut normals)?;
                vertex_count = Some(el.count);
            }
            "face" => {
                read_faces(el, &mut body, &mut mesh)?;
                faces_seen = true;
            }
            // An element without properties takes no bytes, whatever its
            // count: do not loop over a count the file cannot back.
            _ if el.properties.is_empty() => {}
            _ => {
                for k in 0..el.count {
                    for prop in &el.properties {
                        body.skip_property(prop).map_err(|e| el.body_error(k, e))?;
                    }
                }
            }
        }
    }
    let Some(nv) = vertex_count else {
        return fail("the file has no 'vertex' element");
    };
    if !faces_seen {
        return fail("the file has no 'face' element");
    }
    if let Some(bad) = mesh.triangles.iter().flatten().find(|&&i| i as usize >= nv) {
        return fail(format!(
            "a face refers to vertex {bad}, but the file has only {nv} vertices"
        ));
    }
    if has_normals {
        mesh.normals = Some(normals);
    }
    Ok(mesh)
}

/// The vertex properties that hold texture coordinates, as Mitsuba's PLY
/// loader takes them: `u`,`v`, `texture_u`,`texture_v` or `s`,`t` (v as
/// stored: Mitsuba's `flip_tex_coords` defaults to false for PLY).
fn uv_properties(el: &ElementDecl) -> Option<[usize; 2]> {
    [("u", "v"), ("texture_u", "texture_v"), ("s", "t")]
        .iter()
        .find_map(|(u, v)| Some([el.find(u)?, el.find(v)?]))
}

/// The properties that hold a colour, as Mitsuba's PLY loader groups them
/// into the `vertex_color`/`face_color` attribute (src/shapes/ply.h
/// `find_other_fields`): `r`,`g`,`b` or `red`,`green`,`blue` (an alpha is
/// left out), or the attribute of prefix `color` with the postfixes
/// `0,1,2`, `1,2,3` or `x,y,z`; scalars only.
fn color_properties(el: &ElementDecl) -> Result<Option<[usize; 3]>, MeshError> {
    let Some(idx) = [
        ("r", "g", "b"),
        ("red", "green", "blue"),
        ("color_0", "color_1", "color_2"),
        ("color_1", "color_2", "color_3"),
        ("color_x", "color_y", "color_z"),
    ]
    .iter()
    .find_map(|(r, g, b)| Some([el.find(r)?, el.find(g)?, el.find(b)?])) else {
        return Ok(None);
    };
    if let Some(&i) = idx
        .iter()
        .find(|&&i| matches!(el.properties[i].ty, PropertyType::List { .. }))
    {
        return fail(format!(
            "{} property '{}' must not be a list",
            el.name, el.properties[i].name
        ));
    }
    Ok(Some(idx))
}

/// The colour at `idx` of one element's values, which must be finite.
fn color(vals: &[f64], [r, g, b]: [usize; 3], what: &str, k: usize) -> Result<Vec3, MeshError> {
    let c = vec3(vals[r] as f32, vals[g] as f32, vals[b] as f32);
    if !c.is_finite() {
        return fail(format!("the colour of {what} {k} is not finite"));
    }
    Ok(c)
}

/// Reads the `vertex` element's positions into `mesh` (and its uvs, if it
/// has them; and normals, if it has `nx`, `ny`, `nz`: then it returns true).
fn read_vertices(
    el: &ElementDecl,
    body: &mut Body,
    mesh: &mut Mesh,
    normals: &mut Vec<Vec3>,
) -> Result<bool, MeshError> {
    let positions = &mut mesh.positions;
    let uv_idx = uv_properties(el);
    let color_idx = color_properties(el)?;
    let mut uvs = Vec::new();
    let mut colors = Vec::new();
    let (Some(ix), Some(iy), Some(iz)) = (el.find("x"), el.find("y"), el.find("z")) else {
        return fail("element 'vertex' lacks one of the properties x, y, z");
    };
    let normal_idx = match (el.find("nx"), el.find("ny"), el.find("nz")) {
        (Some(a), Some(b), Some(c)) => Some([a, b, c]),
        (None, None, None) => None,
        _ => return fail("element 'vertex' has only some of the properties nx, ny, nz"),
    };
    for p in [ix, iy, iz]
        .into_iter()
        .chain(normal_idx.into_iter().flatten())
        .chain(uv_idx.into_iter().flatten())
    {
        if matches!(el.properties[p].ty, PropertyType::List { .. }) {
            return fail(format!(
                "vertex property '{}' must not be a list",
                el.properties[p].name
            ));
        }
    }
    // the header count is not trusted for allocation: a vertex takes at least a byte
    positions.reserve(el.count.min(body.data.len()));
    let mut vals = vec![0f64; el.properties.len()];
    for k in 0..el.count {
        for (j, prop) in el.properties.iter().enumerate() {
            let read = match prop.ty {
                PropertyType::Scalar(ty) => body.read(ty).map(|v| vals[j] = v),
                PropertyType::List { .. } => body.skip_property(prop),
            };
            read.map_err(|e| el.body_error(k, e))?;
        }
        let p = vec3(vals[ix] as f32, vals[iy] as f32, vals[iz] as f32);
        if !p.is_finite() {
            return fail(format!(
                "vertex {k} ({}, {}, {}) is not finite",
                vals[ix], vals[iy], vals[iz]
            ));
        }
        positions.push(p);
        if let Some([a, b, c]) = normal_idx {
            let n = vec3(vals[a] as f32, vals[b] as f32, vals[c] as f32);
            if !n.is_finite() {
                return fail(format!("the normal of vertex {k} is not finite"));
            }
            normals.push(n);
        }
        if let Some([a, b]) = uv_idx {
            let uv = [vals[a] as f32, vals[b] as f32];
            if !uv.iter().all(|c| c.is_finite()) {
                return fail(format!(
                    "the texture coordinates of vertex {k} are not finite"
                ));
            }
            uvs.push(uv);
        }
        if let Some(idx) = color_idx {
            colors.push(color(&vals, idx, "vertex", k)?);
        }
    }
    if uv_idx.is_some() {
        mesh.uvs = Some(uvs);
    }
    if color_idx.is_some() {
        mesh.vertex_colors = Some(colors);
    }
    Ok(normal_idx.is_some())
}

/// Reads the `face` element's polygons, fan-triangulated, into `mesh`
/// (and their colours, one per triangle, if the faces have them).
fn read_faces(el: &ElementDecl, body: &mut Body, mesh: &mut Mesh) -> Result<(), MeshError> {
    let color_idx = color_properties(el)?;
    let mut vals = vec![0f64; el.properties.len()];
    let triangles = &mut mesh.triangles;
    let mut colors = Vec::new();
    let Some(li) = el
        .properties
        .iter()
        .position(|p| p.name == "vertex_indices" || p.name == "vertex_index")
    else {
        return fail("element 'face' has no 'vertex_indices' list");
    };
    let PropertyType::List { count, item } = el.properties[li].ty else {
        return fail("face property 'vertex_indices' must be a list");
    };
    if !item.is_integer() {
        return fail("face property 'vertex_indices' must have an integer item type");
    }
    let mut poly: Vec<u32> = Vec::new();
    for k in 0..el.count {
        let before = triangles.len();
        for (j, prop) in el.properties.iter().enumerate() {
            if j != li {
                let read = match prop.ty {
                    PropertyType::Scalar(ty) if color_idx.is_some() => {
                        body.read(ty).map(|v| vals[j] = v)
                    }
                    _ => body.skip_property(prop),
                };
                read.map_err(|e| el.body_error(k, e))?;
                continue;
            }
            let n = body.read_len(count).map_err(|e| el.body_error(k, e))?;
            if n < 3 {
                return fail(format!(
                    "face {k} has {n} vertices; a face needs at least 3"
                ));
            }
            poly.clear();
            for _ in 0..n {
                let idx = body.read(item).map_err(|e| el.body_error(k, e))?;
                if idx < 0.0 || idx > u32::MAX as f64 {
                    return fail(format!("face {k} has the invalid vertex index {idx}"));
                }
                poly.push(idx as u32);
            }
            fan(&poly, triangles);
        }
        if let Some(idx) = color_idx {
            let c = color(&vals, idx, "face", k)?;
            colors.extend(std::iter::repeat_n(c, triangles.len() - before));
        }
    }
    if color_idx.is_some() {
        mesh.face_colors = Some(colors);
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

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
        // a header promising more than the file holds fails cleanly
        let e = parse_ply(b"ply\nformat binary_little_endian 1.0\nelement vertex 1000000000000\nproperty float x\nproperty float y\nproperty float z\nelement face 0\nproperty list uchar int vertex_indices\nend_header\n").unwrap_err();
        assert!(e.0.contains("ends inside element 'vertex' #0"), "{e}");
        // binary truncated
        let mut b = ply_bytes("binary_little_endian", false);
        b.truncate(b.len() - 10);
        assert!(parse_ply(&b).unwrap_err().0.contains("ends inside"));
    }

    /// Found by `cargo fuzz run ply_mesh`: an element with no properties
    /// and a count of 2^64 - 1 looped over nothing for hours.
    #[test]
    fn a_huge_element_without_properties_is_read_past_at_once() {
        let ply = b"ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\nproperty float y\n\
property float z\nelement junk 18446744073709551615\nelement face 1\n\
property list uchar int vertex_indices\nend_header\n0 0 0\n1 0 0\n0 1 0\n3 0 1 2\n";
        let t = std::time::Instant::now();
        let m = parse_ply(ply).unwrap();
        assert_eq!(m.triangles.len(), 1);
        assert!(t.elapsed().as_secs() < 5);
    }

    /// Texture coordinates under each of the names Mitsuba takes, as stored.
    #[test]
    fn uvs_under_mitsubas_names() {
        for (u, v) in [("u", "v"), ("s", "t"), ("texture_u", "texture_v")] {
            let text = format!(
                "ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\nproperty float y\nproperty float z\nproperty float {u}\nproperty float {v}\nelement face 1\nproperty list uchar int vertex_indices\nend_header\n0 0 0 0 0.25\n1 0 0 1 0\n0 1 0 0 1\n3 0 1 2\n"
            );
            let m = parse_ply(text.as_bytes()).unwrap();
            assert_eq!(
                m.uvs,
                Some(vec![[0.0, 0.25], [1.0, 0.0], [0.0, 1.0]]),
                "{u},{v}"
            );
        }
    }

    /// Colours as Mitsuba groups them (`red`,`green`,`blue` per vertex,
    /// `r`,`g`,`b` per face), kept as stored (integers not scaled, as
    /// Mitsuba 3.9.1's `eval_attribute` gives 255 for a uchar 255); a quad's
    /// colour goes to both its triangles; a list colour is refused.
    #[test]
    fn colours_under_mitsubas_names() {
        let ply = "ply\nformat ascii 1.0\nelement vertex 4\nproperty float x\nproperty float y\nproperty float z\n\
                   property uchar red\nproperty uchar green\nproperty uchar blue\nproperty uchar alpha\n\
                   element face 2\nproperty float r\nproperty list uchar int vertex_indices\nproperty float g\nproperty float b\nend_header\n\
                   0 0 0 255 0 0 9\n1 0 0 0 255 0 9\n1 1 0 0 0 128 9\n0 1 0 1 2 3 9\n\
                   0.25 4 0 1 2 3 0.5 0.75\n0.1 3 0 1 2 0.2 0.3\n";
        let m = parse_ply(ply.as_bytes()).unwrap();
        let vc = m.vertex_colors.unwrap();
        assert_eq!(vc[0], vec3(255.0, 0.0, 0.0));
        assert_eq!(vc[2], vec3(0.0, 0.0, 128.0));
        assert_eq!(vc[3], vec3(1.0, 2.0, 3.0));
        let fc = m.face_colors.unwrap();
        assert_eq!(fc.len(), m.triangles.len());
        assert_eq!(
            fc,
            vec![
                vec3(0.25, 0.5, 0.75),
                vec3(0.25, 0.5, 0.75),
                vec3(0.1, 0.2, 0.3)
            ]
        );
        let plain = parse_ply(ply_bytes("ascii", false).as_slice()).unwrap();
        assert!(plain.vertex_colors.is_none() && plain.face_colors.is_none());
        let list = ply.replace("property uchar red\n", "property list uchar uchar red\n");
        let e = parse_ply(list.as_bytes()).unwrap_err();
        assert!(e.0.contains("'red' must not be a list"), "{e}");
    }
}
