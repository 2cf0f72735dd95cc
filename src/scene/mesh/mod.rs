//! Triangle-mesh file readers for the `obj` and `ply` shapes: Wavefront OBJ
//! ([`parse_obj`]) and Stanford PLY ([`parse_ply`]: ascii, binary little-
//! and big-endian).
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

use std::path::Path;

pub use obj::parse_obj;
pub use ply::parse_ply;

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

/// Fan-triangulates a polygon from its first vertex.
fn fan(face: &[u32], out: &mut Vec<[u32; 3]>) {
    for k in 1..face.len() - 1 {
        out.push([face[0], face[k], face[k + 1]]);
    }
}
