//! Mitsuba's own `serialized` mesh files, format versions 3 and 4 (what
//! Mitsuba 3.9.1 reads: src/shapes/serialized.cpp at v3.9.1).
//!
//! Little endian. Each shape is the uint16 magic `0x041C` and the uint16
//! version, then one zlib stream: uint32 flags (`0x1` normals, `0x2` uvs,
//! `0x8` vertex colours, `0x2000` double precision), in version 4 the
//! NUL-terminated shape name, uint64 vertex and face counts, the vertex
//! positions, normals, uvs and colours (each array present per its flag) and
//! three uint32 indices per face. The file ends with the byte offset of each
//! shape's header (uint64 in version 4, uint32 in version 3) and the uint32
//! shape count. Version 5 (Mitsuba after 3.9.1) is refused with a message.
//!
//! Every count and offset is checked against the file size before anything
//! is allocated: a shape's arrays cannot be larger than deflate can expand
//! its compressed bytes to ([`MAX_DEFLATE_RATIO`]), and never more than
//! [`MAX_ELEMENTS`] vertices or faces; the decompressed bytes are read as
//! they arrive, so a truncated stream is an error, not a large allocation.

use std::io::Read;

use flate2::read::ZlibDecoder;

use super::{Mesh, MeshError, fail};
use crate::math::vec3;

/// The file format identifier (Mitsuba: `MI_FILEFORMAT_HEADER`).
const MAGIC: u16 = 0x041C;
const HAS_NORMALS: u32 = 0x1;
const HAS_UVS: u32 = 0x2;
const HAS_COLORS: u32 = 0x8;
const DOUBLE_PRECISION: u32 = 0x2000;
/// The most bytes deflate can make of one compressed byte (its longest
/// match, 258 bytes, coded in as little as 2 bits: 1032:1).
const MAX_DEFLATE_RATIO: u64 = 1032;
/// The most vertices, and the most faces, one shape may have.
pub const MAX_ELEMENTS: u64 = 1 << 28;
/// The longest shape name read (version 4).
const MAX_NAME: usize = 4096;

/// Reads shape `shape_index` of a serialized file: positions, the file's
/// normals and uvs when it has them (vertex colours are read past: the
/// meshes here carry no colour attribute), counter-clockwise triangles.
pub fn parse_serialized(bytes: &[u8], shape_index: u32) -> Result<Mesh, MeshError> {
    let version = header(bytes, 0)?;
    let start = shape_offset(bytes, version, shape_index)?;
    if header(bytes, start)? != version {
        return fail(format!(
            "shape {shape_index} (at byte {start}) has a different format version than the file"
        ));
    }
    let compressed = &bytes[start + 4..];
    let mut z = ZlibDecoder::new(compressed);
    let at = |what: &str| format!("shape {shape_index}: {what}");
    let flags = u32::from_le_bytes(read_n(&mut z, &at("the flags"))?);
    if version == 4 {
        read_name(&mut z).map_err(|e| MeshError(at(&e.0)))?;
    }
    let counts: [u8; 16] = read_n(&mut z, &at("the vertex and face counts"))?;
    let vertices = u64::from_le_bytes(counts[..8].try_into().unwrap());
    let faces = u64::from_le_bytes(counts[8..].try_into().unwrap());
    let layout = Layout::new(flags, vertices, faces);
    layout
        .check(compressed.len())
        .map_err(|e| MeshError(at(&e)))?;
    let mut data = Vec::new();
    z.by_ref()
        .take(layout.bytes())
        .read_to_end(&mut data)
        .map_err(|e| MeshError(at(&format!("corrupt or truncated compressed data: {e}"))))?;
    if (data.len() as u64) < layout.bytes() {
        return fail(at(&format!(
            "the compressed data ends after {} of the {} bytes that {vertices} vertices and {faces} faces need (truncated file?)",
            data.len(),
            layout.bytes()
        )));
    }
    // The stream must end here: reading on checks its end and checksum.
    match z.read(&mut [0u8; 1]) {
        Ok(0) => {}
        Ok(_) => {
            return fail(at(
                "the compressed data goes on after the mesh (a flag or count is wrong)",
            ));
        }
        Err(e) => return fail(at(&format!("corrupt or truncated compressed data: {e}"))),
    }
    layout.mesh(&data).map_err(|e| MeshError(at(&e)))
}

/// The version in the header at `at`, which must be 3 or 4.
fn header(bytes: &[u8], at: usize) -> Result<u16, MeshError> {
    let Some(h) = bytes.get(at..at + 4) else {
        return fail(format!(
            "the file ends within the shape header at byte {at} (it has {} bytes)",
            bytes.len()
        ));
    };
    let magic = u16::from_le_bytes([h[0], h[1]]);
    let version = u16::from_le_bytes([h[2], h[3]]);
    if magic != MAGIC {
        return fail(format!(
            "not a Mitsuba serialized mesh (bytes {at}..{}: magic {magic:#06x}, expected {MAGIC:#06x})",
            at + 2
        ));
    }
    match version {
        3 | 4 => Ok(version),
        5 => fail(
            "format version 5 (written by a Mitsuba newer than 3.9.1) is not supported; write it as version 4, PLY or OBJ",
        ),
        v => fail(format!(
            "unsupported format version {v} (Mitsuba 3.9.1 reads versions 3 and 4)"
        )),
    }
}

/// The byte offset of shape `index`'s header, from the dictionary at the end
/// of the file (shape 0 is at 0, as in Mitsuba, which reads no dictionary
/// for it).
fn shape_offset(bytes: &[u8], version: u16, index: u32) -> Result<usize, MeshError> {
    if index == 0 {
        return Ok(0);
    }
    let len = bytes.len();
    let count = u32::from_le_bytes(bytes[len - 4..].try_into().unwrap());
    if index >= count {
        return fail(format!(
            "shape_index {index} is out of range: the file's dictionary lists {count} shapes (0..{})",
            count.saturating_sub(1)
        ));
    }
    let width = if version == 4 { 8 } else { 4 };
    let dictionary = count as u64 * width as u64 + 4;
    if dictionary > len as u64 {
        return fail(format!(
            "the dictionary of {count} shapes at the end needs {dictionary} bytes, but the file has {len} (corrupt or truncated file)"
        ));
    }
    let slot = len - 4 - (count - index) as usize * width;
    let raw = &bytes[slot..slot + width];
    let offset = if width == 8 {
        u64::from_le_bytes(raw.try_into().unwrap())
    } else {
        u32::from_le_bytes(raw.try_into().unwrap()) as u64
    };
    if offset > (len as u64 - dictionary).saturating_sub(4) {
        return fail(format!(
            "the dictionary puts shape {index} at byte {offset}, past the shapes' {} bytes (corrupt file)",
            len as u64 - dictionary
        ));
    }
    Ok(offset as usize)
}

/// Exactly `N` bytes of the stream, or an error naming `what`.
fn read_n<const N: usize>(z: &mut impl Read, what: &str) -> Result<[u8; N], MeshError> {
    let mut b = [0u8; N];
    z.read_exact(&mut b).map_err(|e| {
        MeshError(format!(
            "cannot read {what} from the compressed data: {e} (truncated or corrupt file)"
        ))
    })?;
    Ok(b)
}

/// Reads past the NUL-terminated shape name (at most [`MAX_NAME`] bytes).
fn read_name(z: &mut impl Read) -> Result<(), MeshError> {
    for _ in 0..=MAX_NAME {
        if read_n::<1>(z, "the shape name")?[0] == 0 {
            return Ok(());
        }
    }
    fail(format!(
        "the shape name is not terminated within {MAX_NAME} bytes (corrupt file)"
    ))
}

/// What one shape's arrays hold, from its flags and counts.
struct Layout {
    vertices: u64,
    faces: u64,
    normals: bool,
    uvs: bool,
    colors: bool,
    /// Bytes per stored coordinate: 4 or 8.
    real: u64,
}

impl Layout {
    fn new(flags: u32, vertices: u64, faces: u64) -> Layout {
        Layout {
            vertices,
            faces,
            normals: flags & HAS_NORMALS != 0,
            uvs: flags & HAS_UVS != 0,
            colors: flags & HAS_COLORS != 0,
            real: if flags & DOUBLE_PRECISION != 0 { 8 } else { 4 },
        }
    }

    /// Coordinates per vertex over all of its arrays.
    fn per_vertex(&self) -> u64 {
        3 + 3 * self.normals as u64 + 2 * self.uvs as u64 + 3 * self.colors as u64
    }

    /// The bytes of the arrays (the counts are at most [`MAX_ELEMENTS`], so
    /// this does not overflow).
    fn bytes(&self) -> u64 {
        self.vertices * self.per_vertex() * self.real + self.faces * 12
    }

    /// Refuses counts above the cap or beyond what `compressed` bytes can
    /// hold.
    fn check(&self, compressed: usize) -> Result<(), String> {
        for (n, what) in [(self.vertices, "vertices"), (self.faces, "faces")] {
            if n > MAX_ELEMENTS {
                return Err(format!(
                    "{n} {what} is more than the {MAX_ELEMENTS} supported (corrupt file?)"
                ));
            }
        }
        if self.faces == 0 {
            return Err("the mesh has no faces".into());
        }
        let most = compressed as u64 * MAX_DEFLATE_RATIO;
        if self.bytes() > most {
            return Err(format!(
                "{} vertices and {} faces need {} bytes, more than the {compressed} compressed bytes after the header can hold (corrupt file)",
                self.vertices,
                self.faces,
                self.bytes()
            ));
        }
        Ok(())
    }

    /// The mesh from the decompressed arrays (`data` is [`Self::bytes`] long).
    fn mesh(&self, data: &[u8]) -> Result<Mesh, String> {
        let n = self.vertices as usize;
        let real = self.real as usize;
        let value = |i: usize| -> f32 {
            let b = &data[i * real..(i + 1) * real];
            if real == 8 {
                f64::from_le_bytes(b.try_into().unwrap()) as f32
            } else {
                f32::from_le_bytes(b.try_into().unwrap())
            }
        };
        let mut next = 0usize;
        let mut array = |dim: usize| -> Vec<f32> {
            let v = (next..next + n * dim).map(value).collect();
            next += n * dim;
            v
        };
        let positions: Vec<_> = array(3)
            .chunks_exact(3)
            .map(|c| vec3(c[0], c[1], c[2]))
            .collect();
        if let Some(i) = positions.iter().position(|p| !p.is_finite()) {
            return Err(format!("vertex {i} is not finite"));
        }
        let normals = self.normals.then(|| {
            array(3)
                .chunks_exact(3)
                .map(|c| vec3(c[0], c[1], c[2]))
                .collect()
        });
        let uvs = self
            .uvs
            .then(|| array(2).chunks_exact(2).map(|c| [c[0], c[1]]).collect());
        // Colours are skipped, as Mitsuba 3.9.1 does (a "TODO" there).
        if self.colors {
            next += n * 3;
        }
        let indices = &data[next * real..];
        let mut triangles = Vec::with_capacity(self.faces as usize);
        for (f, c) in indices.chunks_exact(12).enumerate() {
            let t: [u32; 3] = std::array::from_fn(|k| {
                u32::from_le_bytes(c[4 * k..4 * k + 4].try_into().unwrap())
            });
            if let Some(&bad) = t.iter().find(|&&i| i as u64 >= self.vertices) {
                return Err(format!(
                    "face {f} uses vertex {bad}, but the mesh has {} vertices",
                    self.vertices
                ));
            }
            triangles.push(t);
        }
        Ok(Mesh {
            positions,
            normals,
            triangles,
            uvs,
            polar_uv: false,
            // The file's vertex colours are skipped (read past above).
            vertex_colors: None,
            face_colors: None,
        })
    }
}
