//! The Mitsuba 3 XML loader on arbitrary text: it must return a scene or a
//! SceneError, never panic, overflow the stack or allocate without bound.
#![no_main]
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    if let Ok(text) = std::str::from_utf8(data) {
        let dir = std::env::temp_dir();
        let _ = ppm_drive::scene::load_scene_str(text, "fuzz.xml", &dir, &[]);
    }
});
