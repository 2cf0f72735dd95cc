//! An iteration image as a backend might write it: reading it must return
//! an image (then checked as the driver checks it) or an error, whatever its
//! header claims. The expected size is known, as it is to the driver once
//! the run's image size is (from --size or the first image).
#![no_main]
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let path = std::env::temp_dir().join(format!("ppm-drive-fuzz-{}.exr", std::process::id()));
    std::fs::write(&path, data).unwrap();
    if let Ok(img) = ppm_drive::image::read_exr(&path, Some((512, 512))) {
        let _ = ppm_drive::run::check_image(&img, Some((512, 512)));
    }
});
