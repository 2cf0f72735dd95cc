//! The Python environment of `--backend mitsuba`: where the virtual
//! environment lives, how `ppm-drive setup mitsuba` creates it from
//! `adapters/mitsuba/requirements.txt`, and which LLVM library Dr.Jit's
//! `llvm_ad_rgb` variant gets (Debian's `libllvm19`; older LLVMs abort with
//! "Cannot select ... fminimum").
//!
//! The environment is `$PPM_DRIVE_MITSUBA_VENV` if set, else
//! `$XDG_DATA_HOME/ppm-drive/mitsuba-venv`, else
//! `~/.local/share/ppm-drive/mitsuba-venv`; `--mitsuba-venv` (render) and
//! `--venv` (setup) override it.

use crate::backend::command::find_program;
use std::io::Write;
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};

/// The pinned packages; the copy in `adapters/mitsuba` is the source.
pub const REQUIREMENTS: &str = include_str!("../../../adapters/mitsuba/requirements.txt");

/// The Debian package of the LLVM library Dr.Jit needs.
pub const LLVM_PACKAGE: &str = "libllvm19";

/// LLVM major versions known to work with Dr.Jit 1.5's LLVM backend.
const LLVM_VERSIONS: [u32; 3] = [19, 20, 21];

/// The pinned `(mitsuba, drjit)` versions from [`REQUIREMENTS`].
pub fn pinned_versions() -> (String, String) {
    let pin = |name: &str| {
        REQUIREMENTS
            .lines()
            .find_map(|l| l.trim().strip_prefix(name)?.strip_prefix("=="))
            .map(|v| v.trim().to_string())
            .unwrap_or_default()
    };
    (pin("mitsuba"), pin("drjit"))
}

/// The environment used when no option names one.
pub fn default_venv() -> PathBuf {
    let var = |k: &str| {
        std::env::var_os(k)
            .filter(|v| !v.is_empty())
            .map(PathBuf::from)
    };
    if let Some(p) = var("PPM_DRIVE_MITSUBA_VENV") {
        return p;
    }
    let data = var("XDG_DATA_HOME")
        .filter(|p| p.is_absolute())
        .or_else(|| var("HOME").map(|h| h.join(".local/share")))
        .unwrap_or_else(|| PathBuf::from(".local/share"));
    data.join("ppm-drive").join("mitsuba-venv")
}

/// The environment's Python interpreter.
pub fn python(venv: &Path) -> PathBuf {
    venv.join("bin").join("python")
}

/// The command that creates the environment, for error messages.
pub fn setup_command(venv: &Path) -> String {
    if venv == default_venv() {
        "ppm-drive setup mitsuba".to_string()
    } else {
        format!("ppm-drive setup mitsuba --venv {}", venv.display())
    }
}

/// Where Dr.Jit's LLVM library comes from.
#[derive(Clone, Debug, PartialEq)]
pub enum Llvm {
    /// `DRJIT_LIBLLVM_PATH` names an existing file.
    FromEnv(PathBuf),
    /// `DRJIT_LIBLLVM_PATH` names nothing.
    EnvMissing(PathBuf),
    /// Found in a standard place.
    Found(PathBuf),
    NotFound,
}

impl Llvm {
    /// The library to hand to Dr.Jit, if there is one.
    pub fn path(&self) -> Option<&Path> {
        match self {
            Llvm::FromEnv(p) | Llvm::Found(p) => Some(p),
            _ => None,
        }
    }

    /// Why there is no library, and how to get one.
    pub fn missing_reason(&self) -> String {
        let fix = format!(
            "install one with `apt-get install {LLVM_PACKAGE}` (or scripts/install-deps.sh), \
             or point DRJIT_LIBLLVM_PATH at libLLVM.so of LLVM 19 or newer"
        );
        match self {
            Llvm::EnvMissing(p) => {
                format!("DRJIT_LIBLLVM_PATH={} does not exist; {fix}", p.display())
            }
            _ => format!("no LLVM 19+ library found; {fix}"),
        }
    }
}

/// Finds the LLVM library: `DRJIT_LIBLLVM_PATH` if set, else the newest
/// known version in the usual Debian places.
pub fn find_llvm() -> Llvm {
    if let Some(p) = std::env::var_os("DRJIT_LIBLLVM_PATH").filter(|v| !v.is_empty()) {
        let p = PathBuf::from(p);
        return if p.is_file() {
            Llvm::FromEnv(p)
        } else {
            Llvm::EnvMissing(p)
        };
    }
    for v in LLVM_VERSIONS.iter().rev() {
        let mut candidates = vec![
            PathBuf::from(format!("/usr/lib/llvm-{v}/lib/libLLVM.so.1")),
            PathBuf::from(format!("/usr/lib/llvm-{v}/lib/libLLVM-{v}.so")),
            PathBuf::from(format!("/usr/lib/llvm-{v}/lib/libLLVM.so")),
        ];
        for arch in ["x86_64-linux-gnu", "aarch64-linux-gnu"] {
            candidates.push(PathBuf::from(format!("/usr/lib/{arch}/libLLVM.so.{v}.1")));
            candidates.push(PathBuf::from(format!("/usr/lib/{arch}/libLLVM-{v}.so")));
        }
        if let Some(p) = candidates.into_iter().find(|p| p.is_file()) {
            return Llvm::Found(p);
        }
    }
    Llvm::NotFound
}

/// The installed `(mitsuba, drjit)` versions, or why they cannot be read.
pub fn installed_versions(venv: &Path) -> Result<(String, String), String> {
    let py = python(venv);
    if !py.is_file() {
        return Err(format!(
            "no Mitsuba environment at {}; create it with `{}` (or scripts/install-deps.sh)",
            venv.display(),
            setup_command(venv)
        ));
    }
    let out = Command::new(&py)
        .args([
            "-c",
            "import importlib.metadata as m; print(m.version('mitsuba'), m.version('drjit'))",
        ])
        .stdin(Stdio::null())
        .output()
        .map_err(|e| format!("cannot run {}: {e}", py.display()))?;
    let text = String::from_utf8_lossy(&out.stdout);
    let mut words = text.split_whitespace();
    match (out.status.success(), words.next(), words.next()) {
        (true, Some(m), Some(d)) => Ok((m.to_string(), d.to_string())),
        _ => Err(format!(
            "{} has no working Mitsuba 3 ({}); repair it with `{}`",
            venv.display(),
            String::from_utf8_lossy(&out.stderr)
                .lines()
                .last()
                .unwrap_or("mitsuba is not installed"),
            setup_command(venv)
        )),
    }
}

/// Whether the environment holds exactly the pinned versions.
fn is_current(venv: &Path) -> bool {
    installed_versions(venv).is_ok_and(|v| v == pinned_versions())
}

/// `ppm-drive setup mitsuba`: creates or updates the environment at `venv`
/// with the pinned packages and reports the LLVM library; progress goes to
/// `log`. Quick when everything is already in place.
pub fn setup(venv: &Path, log: &mut dyn Write) -> Result<(), String> {
    let (mitsuba, drjit) = pinned_versions();
    if is_current(venv) {
        say(
            log,
            format!(
                "{} already has mitsuba {mitsuba} and drjit {drjit}",
                venv.display()
            ),
        );
    } else {
        if !python(venv).is_file() {
            create_venv(venv, log)?;
        }
        install_packages(venv, log)?;
    }
    say_llvm(log);
    Ok(())
}

/// One line of `setup mitsuba`'s log.
fn say(log: &mut dyn Write, s: String) {
    let _ = writeln!(log, "setup mitsuba: {s}");
}

/// `python3 -m venv venv` (removed again if that fails).
fn create_venv(venv: &Path, log: &mut dyn Write) -> Result<(), String> {
    let python3 = find_program("python3").ok_or(
        "python3 is not installed; install it with `apt-get install python3 python3-venv`",
    )?;
    if let Some(parent) = venv.parent() {
        std::fs::create_dir_all(parent)
            .map_err(|e| format!("cannot create {}: {e}", parent.display()))?;
    }
    say(
        log,
        format!("creating the virtual environment {}", venv.display()),
    );
    let out = Command::new(&python3)
        .args(["-m", "venv"])
        .arg(venv)
        .stdin(Stdio::null())
        .output()
        .map_err(|e| format!("cannot run {}: {e}", python3.display()))?;
    if !out.status.success() {
        let _ = std::fs::remove_dir_all(venv);
        return Err(format!(
            "`python3 -m venv {}` failed: {}; on Debian install the venv module with \
             `apt-get install python3-venv`",
            venv.display(),
            String::from_utf8_lossy(&out.stderr).trim()
        ));
    }
    Ok(())
}

/// Installs the pinned Mitsuba and Dr.Jit into `venv` with pip, and checks
/// that they import.
fn install_packages(venv: &Path, log: &mut dyn Write) -> Result<(), String> {
    let (mitsuba, drjit) = pinned_versions();
    let py = python(venv);
    let req = venv.join("ppm-drive-requirements.txt");
    std::fs::write(&req, REQUIREMENTS)
        .map_err(|e| format!("cannot write {}: {e}", req.display()))?;
    say(
        log,
        format!("installing mitsuba {mitsuba} and drjit {drjit} from PyPI"),
    );
    let status = Command::new(&py)
        .args([
            "-m",
            "pip",
            "install",
            "--disable-pip-version-check",
            "-q",
            "-r",
        ])
        .arg(&req)
        .stdin(Stdio::null())
        .status()
        .map_err(|e| format!("cannot run {}: {e}", py.display()))?;
    if !status.success() {
        return Err(format!(
            "pip could not install the Mitsuba packages into {} ({status}); \
             check the network access to PyPI and rerun `{}`",
            venv.display(),
            setup_command(venv)
        ));
    }
    if !is_current(venv) {
        return Err(format!(
            "after installing, {} still does not import mitsuba {mitsuba} and drjit {drjit}: {}",
            venv.display(),
            installed_versions(venv).err().unwrap_or_default()
        ));
    }
    say(
        log,
        format!("{} has mitsuba {mitsuba} and drjit {drjit}", venv.display()),
    );
    Ok(())
}

/// Says which LLVM library the `llvm_ad_rgb` variant will use, or warns
/// that there is none.
fn say_llvm(log: &mut dyn Write) {
    match find_llvm() {
        Llvm::FromEnv(p) => say(
            log,
            format!(
                "llvm_ad_rgb will use {} (from DRJIT_LIBLLVM_PATH)",
                p.display()
            ),
        ),
        Llvm::Found(p) => say(
            log,
            format!(
                "llvm_ad_rgb will use {} (found; ppm-drive hands it to Dr.Jit as DRJIT_LIBLLVM_PATH)",
                p.display()
            ),
        ),
        l => say(
            log,
            format!(
                "warning: {}; until then --backend mitsuba renders with the slow scalar_rgb variant",
                l.missing_reason()
            ),
        ),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn pins_are_read_from_the_requirements() {
        let (m, d) = pinned_versions();
        assert!(m.starts_with('3') && !d.is_empty(), "{m} {d}");
    }

    #[test]
    fn a_missing_environment_names_the_setup_command() {
        let e = installed_versions(Path::new("/nonexistent/venv")).unwrap_err();
        assert!(
            e.contains("ppm-drive setup mitsuba --venv /nonexistent/venv"),
            "{e}"
        );
    }
}
