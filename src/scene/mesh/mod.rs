//! Triangle-mesh file readers for the `obj`, `ply` and `serialized`
//! shapes: Wavefront OBJ ([`parse_obj`]), Stanford PLY ([`parse_ply`]:
//! ascii, binary little- and big-endian) and Mitsuba's serialized meshes
//! ([`parse_serialized`]: versions 3 and 4, one shape of a file).
//!
//! Both return the mesh in object space as a [`Mesh`]: positions, the
//! file's per-vertex normals when it has them (not renormalised or
//! transformed; the scene loader does that), texture coordinates as
//! Mitsuba reads them, and counter-clockwise triangles, polygons
//! fan-triangulated from their first vertex. A PLY's vertex and face
//! colours are kept (Mitsuba's `vertex_color`, `face_color`); every other
//! attribute is read past and dropped.

mod obj;
mod ply;
mod serialized;
#[cfg(test)]
mod serialized_tests;

use std::path::Path;

pub use obj::parse_obj;
pub use ply::parse_ply;
pub use serialized::parse_serialized;

use super::Mesh;

/// Why a mesh file could not be read. The message is one line and says
/// where in the file (OBJ: `line N`; PLY: header line or element index).
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("{0}")]
pub struct MeshError(pub String);

fn fail<T>(msg: impl Into<String>) -> Result<T, MeshError> {
    Err(MeshError(msg.into()))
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

/// Reads shape `shape_index` of a Mitsuba serialized file (see
/// [`parse_serialized`]).
pub fn load_serialized(path: &Path, shape_index: u32) -> Result<Mesh, MeshError> {
    parse_serialized(&read(path)?, shape_index)
}

/// Fan-triangulates a polygon from its first vertex.
fn fan(face: &[u32], out: &mut Vec<[u32; 3]>) {
    for k in 1..face.len() - 1 {
        out.push([face[0], face[k], face[k + 1]]);
    }
}
