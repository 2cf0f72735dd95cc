//! The reader of Mitsuba's `serialized` meshes (zlib streams, the offset
//! table at the end of the file) on arbitrary bytes, with the first byte
//! choosing the `shape_index`: a mesh or a MeshError, never a panic or an
//! allocation the file's size does not justify.
#![no_main]
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    if let Some((&index, bytes)) = data.split_first() {
        let _ = ppm_drive::scene::mesh::parse_serialized(bytes, u32::from(index % 4));
    }
});
