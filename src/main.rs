//! The `ppm-drive` executable: a thin wrapper around [`ppm_drive::cli`].

fn main() {
    std::process::exit(ppm_drive::cli::main());
}
