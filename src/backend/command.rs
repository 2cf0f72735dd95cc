//! The `command` backend: any external photon mapper that writes an EXR, run
//! once per iteration as a subprocess — the paper's "black box" (Sec. 5,
//! Fig. 13).
//!
//! ```text
//! ppm-drive render scene.xml --backend command \
//!     --command 'myrenderer {scene} --radius {radius} --seed {seed} -o {output}'
//! ```
//!
//! The template is split like a shell command line (quotes group words) but
//! no shell runs it; wrap it in `sh -c '...'` for pipes or redirection.
//! Placeholders, replaced inside every word: `{scene}`, `{radius}` (surface
//! radius r_i), `{radius3}` (volume radius), `{seed}` (64-bit), `{seed32}`
//! (its low 32 bits), `{iteration}`, `{photons}`, `{kernel}`, `{output}` (the
//! EXR file the program must write), `{width}`/`{height}` (when `--size` is
//! given) and `{{`/`}}` for literal braces. Radii are printed in the shortest
//! form that reads back to the same `f64` (full precision).
//!
//! Each child runs in its own process group, so a cancel (deadline, Ctrl-C,
//! `--iteration-timeout`) kills it with everything it started; its stdout and
//! stderr go to a log whose last lines are quoted when it fails.

use super::{Backend, BackendError, Control, IterationSpec};
use crate::image::{Image, read_exr};
use std::fs::{self, File};
use std::os::unix::process::{CommandExt, ExitStatusExt};
use std::path::{Path, PathBuf};
use std::process::{Command, ExitStatus, Stdio};
use std::time::Instant;

/// Names a template may use.
const PLACEHOLDERS: [&str; 11] = [
    "scene",
    "radius",
    "radius3",
    "seed",
    "seed32",
    "iteration",
    "photons",
    "kernel",
    "output",
    "width",
    "height",
];

#[derive(Debug)]
pub struct CommandBackend {
    template: String,
    words: Vec<String>,
}

impl CommandBackend {
    /// Parses and checks a template: balanced quotes, known placeholders, a
    /// program name without placeholders, and an `{output}`.
    pub fn new(template: &str) -> Result<Self, String> {
        let words = shlex::split(template)
            .ok_or_else(|| format!("--command has unbalanced quotes: {template}"))?;
        if words.is_empty() {
            return Err("--command is empty".into());
        }
        for w in &words {
            for name in placeholder_names(w)? {
                if !PLACEHOLDERS.contains(&name.as_str()) {
                    return Err(format!(
                        "--command uses unknown placeholder {{{name}}} (known: {})",
                        PLACEHOLDERS.map(|p| format!("{{{p}}}")).join(" ")
                    ));
                }
            }
        }
        if !placeholder_names(&words[0])?.is_empty() {
            return Err("--command: the program name itself cannot contain a placeholder".into());
        }
        if !words.iter().any(|w| w.contains("{output}")) {
            return Err("--command must contain {output}: the EXR file the program writes".into());
        }
        Ok(CommandBackend {
            template: template.to_string(),
            words,
        })
    }

    /// Refuses `{width}`/`{height}` without a size to fill them with.
    pub fn check_size(&self, size: Option<(usize, usize)>) -> Result<(), String> {
        let uses = |name: &str| {
            self.words
                .iter()
                .any(|w| placeholder_names(w).is_ok_and(|n| n.iter().any(|n| n == name)))
        };
        match ["width", "height"].into_iter().find(|n| uses(n)) {
            Some(name) if size.is_none() => Err(format!(
                "--command uses {{{name}}}, which is filled from --size: give --size WxH"
            )),
            _ => Ok(()),
        }
    }

    /// The argument vector for one iteration.
    pub fn argv(&self, spec: &IterationSpec, output: &Path) -> Vec<String> {
        let value = |name: &str| -> String {
            match name {
                "scene" => spec.scene.display().to_string(),
                "radius" => format!("{:?}", spec.radius),
                "radius3" => format!("{:?}", spec.radius3),
                "seed" => spec.seed.to_string(),
                "seed32" => (spec.seed & 0xFFFF_FFFF).to_string(),
                "iteration" => spec.index.to_string(),
                "photons" => spec.photons.to_string(),
                "kernel" => spec.kernel.to_string(),
                "output" => output.display().to_string(),
                "width" => spec.size.map(|s| s.0.to_string()).unwrap_or_default(),
                "height" => spec.size.map(|s| s.1.to_string()).unwrap_or_default(),
                _ => unreachable!("checked in new()"),
            }
        };
        self.words.iter().map(|w| substitute(w, &value)).collect()
    }
}

/// A piece of a template word: literal text or a `{name}` reference.
enum Piece {
    Text(String),
    Name(String),
}

/// Splits a word into text and `{name}` references; `{{` and `}}` are
/// literal braces.
fn pieces(word: &str) -> Result<Vec<Piece>, String> {
    let mut out = Vec::new();
    let mut text = String::new();
    let mut chars = word.chars().peekable();
    while let Some(c) = chars.next() {
        match c {
            '{' | '}' if chars.peek() == Some(&c) => {
                chars.next();
                text.push(c);
            }
            '{' => {
                let name: String = chars.by_ref().take_while(|&c| c != '}').collect();
                out.push(Piece::Text(std::mem::take(&mut text)));
                out.push(Piece::Name(name));
            }
            '}' => {
                return Err(format!(
                    "--command has an unmatched '}}' in '{word}' (write }}}} for a literal brace)"
                ));
            }
            c => text.push(c),
        }
    }
    out.push(Piece::Text(text));
    Ok(out)
}

fn placeholder_names(word: &str) -> Result<Vec<String>, String> {
    Ok(pieces(word)?
        .into_iter()
        .filter_map(|p| {
            if let Piece::Name(n) = p {
                Some(n)
            } else {
                None
            }
        })
        .collect())
}

fn substitute(word: &str, value: &dyn Fn(&str) -> String) -> String {
    let pieces = pieces(word).expect("checked in new()");
    pieces
        .iter()
        .map(|p| match p {
            Piece::Text(t) => t.clone(),
            Piece::Name(n) => value(n),
        })
        .collect()
}

/// Finds `program` the way `execvp` would.
pub fn find_program(program: &str) -> Option<PathBuf> {
    let is_exe = |p: &Path| {
        p.is_file()
            && fs::metadata(p).is_ok_and(|m| {
                std::os::unix::fs::PermissionsExt::mode(&m.permissions()) & 0o111 != 0
            })
    };
    if program.contains('/') {
        let p = PathBuf::from(program);
        return is_exe(&p).then_some(p);
    }
    std::env::var_os("PATH")
        .into_iter()
        .flat_map(|paths| std::env::split_paths(&paths).collect::<Vec<_>>())
        .map(|dir| dir.join(program))
        .find(|p| is_exe(p))
}

/// The Debian package that provides a well-known renderer, for error hints.
pub fn install_hint(program: &str) -> Option<&'static str> {
    match Path::new(program).file_name()?.to_str()? {
        "povray" => Some("apt-get install povray"),
        "python3" | "python" => Some("apt-get install python3"),
        "mitsuba" => Some("pip install mitsuba (in a virtual environment)"),
        _ => None,
    }
}

/// The end of a child's log, at most this many bytes of it: a child may
/// write gigabytes.
pub const LOG_TAIL_BYTES: u64 = 1 << 16;

/// The last few lines of a child's log, for an error message.
pub fn log_tail(log: &Path) -> String {
    let text = crate::fsutil::read_tail(log, LOG_TAIL_BYTES);
    let lines: Vec<&str> = text.lines().filter(|l| !l.trim().is_empty()).collect();
    let tail = lines[lines.len().saturating_sub(4)..].join(" | ");
    if tail.len() > 600 {
        format!("...{}", &tail[tail.len() - 600..])
    } else {
        tail
    }
}

impl Backend for CommandBackend {
    fn name(&self) -> &'static str {
        "command"
    }

    fn identity(&self) -> String {
        self.template.clone()
    }

    fn preflight(&self) -> Result<(), BackendError> {
        let program = &self.words[0];
        if find_program(program).is_some() {
            return Ok(());
        }
        let hint = install_hint(program)
            .map(|h| format!("; install it with `{h}`"))
            .unwrap_or_default();
        Err(BackendError::Unavailable(format!(
            "program '{program}' from --command is not installed or not on PATH{hint}"
        )))
    }

    fn default_jobs(&self) -> usize {
        std::thread::available_parallelism().map_or(1, |n| n.get())
    }

    fn render(&self, spec: &IterationSpec, ctl: &Control) -> Result<Image, BackendError> {
        let output = spec.work_dir.join(format!("iteration-{}.exr", spec.index));
        let log = spec.work_dir.join(format!("iteration-{}.log", spec.index));
        let _ = fs::remove_file(&output);
        let argv = self.argv(spec, &output);
        let mut cmd = Command::new(&argv[0]);
        cmd.args(&argv[1..]);
        let cleanup = || {
            let _ = fs::remove_file(&output);
            let _ = fs::remove_file(&log);
        };
        let status = run_logged(cmd, &argv[0], &log, ctl);
        let status = match status {
            Ok(s) => s,
            Err(e) => {
                cleanup();
                return Err(e);
            }
        };
        if !status.success() {
            let tail = log_tail(&log);
            cleanup();
            let tail = if tail.is_empty() {
                String::new()
            } else {
                format!(": {tail}")
            };
            return Err(BackendError::Failed(format!(
                "'{}' {}{tail}",
                argv[0],
                describe_exit(status)
            )));
        }
        let image = read_exr(&output, spec.expect_size).map_err(|e| {
            let tail = log_tail(&log);
            BackendError::Failed(if tail.is_empty() {
                e
            } else {
                format!("{e} (program output: {tail})")
            })
        });
        cleanup();
        image
    }
}

/// Runs `cmd` (named `program` in messages) as the leader of its own
/// process group, with stdin closed and stdout and stderr both going to
/// `log`; registers it with `ctl` so that a cancel kills the group. Returns
/// how it exited, [`BackendError::Cancelled`] if it was cancelled, or
/// [`BackendError::Unavailable`] if it could not start. Also records the
/// child's wall time with [`Control::set_renderer_seconds`].
pub fn run_logged(
    mut cmd: Command,
    program: &str,
    log: &Path,
    ctl: &Control,
) -> Result<ExitStatus, BackendError> {
    let log_file = File::create(log)
        .map_err(|e| BackendError::Failed(format!("cannot create {}: {e}", log.display())))?;
    let log_err = log_file
        .try_clone()
        .map_err(|e| BackendError::Failed(e.to_string()))?;
    let t0 = Instant::now();
    crate::os::die_with_parent(&mut cmd);
    let mut child = cmd
        .stdin(Stdio::null())
        .stdout(log_file)
        .stderr(log_err)
        .process_group(0)
        .spawn()
        .map_err(|e| BackendError::Unavailable(format!("cannot start '{program}': {e}")))?;
    ctl.register_child(child.id());
    let exited = crate::os::wait_exited(&child);
    ctl.clear_child();
    // The leader is a zombie until reaped, so its group id is still ours:
    // end whatever it left running, then reap it.
    crate::os::kill_group(child.id());
    let status = exited.and_then(|()| child.wait());
    ctl.set_renderer_seconds(t0.elapsed().as_secs_f64());
    if ctl.is_cancelled() {
        return Err(BackendError::Cancelled);
    }
    status.map_err(|e| BackendError::Failed(format!("waiting for '{program}': {e}")))
}

/// "exited with status 3", "was killed by signal 11".
pub fn describe_exit(status: ExitStatus) -> String {
    match (status.code(), status.signal()) {
        (Some(c), _) => format!("exited with status {c}"),
        (None, Some(s)) => format!("was killed by signal {s}"),
        _ => "failed".to_string(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn spec() -> IterationSpec {
        IterationSpec {
            index: 7,
            radius: 0.1 + 0.2,
            radius3: 1e-20,
            reference_radius: 1e-20,
            reference_radius3: 1e-20,
            seed: u64::MAX,
            master_seed: 0,
            photons: 1000,
            eye_samples: None,
            kernel: crate::kernel::Kernel::Box,
            scene: "my scene.xml".into(),
            defines: vec![],
            size: None,
            expect_size: None,
            work_dir: "/tmp".into(),
            threads: 1,
        }
    }

    #[test]
    fn placeholders_print_full_precision() {
        let b = CommandBackend::new("r --s '{scene}' -r {radius} -v={radius3} {seed} {seed32} i{iteration} {{x}} -o {output}").unwrap();
        let argv = b.argv(&spec(), Path::new("/w/o.exr"));
        assert_eq!(
            argv,
            [
                "r",
                "--s",
                "my scene.xml",
                "-r",
                "0.30000000000000004",
                "-v=1e-20",
                "18446744073709551615",
                "4294967295",
                "i7",
                "{x}",
                "-o",
                "/w/o.exr"
            ]
        );
        assert_eq!("0.30000000000000004".parse::<f64>().unwrap(), 0.1 + 0.2);
    }

    #[test]
    fn bad_templates_are_refused_with_a_reason() {
        assert!(
            CommandBackend::new("r {radius}")
                .unwrap_err()
                .contains("{output}")
        );
        assert!(
            CommandBackend::new("r {radus} {output}")
                .unwrap_err()
                .contains("unknown placeholder {radus}")
        );
        assert!(
            CommandBackend::new("r 'x {output}")
                .unwrap_err()
                .contains("unbalanced")
        );
        assert!(
            CommandBackend::new("{scene} {output}")
                .unwrap_err()
                .contains("program name")
        );
        assert!(CommandBackend::new("").is_err());
        let sized = CommandBackend::new("r -w {width} {output}").unwrap();
        assert!(sized.check_size(None).unwrap_err().contains("give --size"));
        assert!(sized.check_size(Some((4, 4))).is_ok());
        assert!(
            CommandBackend::new("r {output}")
                .unwrap()
                .check_size(None)
                .is_ok()
        );
    }

    #[test]
    fn missing_program_names_the_package() {
        let b = CommandBackend::new("/nonexistent/povray {output}").unwrap();
        let e = b.preflight().unwrap_err().to_string();
        assert!(e.contains("apt-get install povray"), "{e}");
        assert!(
            CommandBackend::new("sh -c 'true' {output}")
                .unwrap()
                .preflight()
                .is_ok()
        );
    }
}
