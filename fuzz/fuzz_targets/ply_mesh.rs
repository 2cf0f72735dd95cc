//! The PLY reader (ascii, binary little- and big-endian) on arbitrary bytes:
//! a mesh or a MeshError, never a panic or an allocation the file's size
//! does not justify.
#![no_main]
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let _ = ppm_drive::scene::mesh::parse_ply(data);
});
