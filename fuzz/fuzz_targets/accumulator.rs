//! A checkpoint or partial file: loading must refuse anything malformed
//! before allocating what it claims.
#![no_main]
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let path = std::env::temp_dir().join(format!("ppm-drive-fuzz-{}.ppmacc", std::process::id()));
    std::fs::write(&path, data).unwrap();
    let _ = ppm_drive::accum::Accumulator::load(&path);
});
