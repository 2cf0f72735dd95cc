//! The OBJ reader on arbitrary text: a mesh or a MeshError, never a panic.
#![no_main]
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let _ = ppm_drive::scene::mesh::parse_obj(&String::from_utf8_lossy(data));
});
