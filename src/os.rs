//! The few calls into the operating system that the standard library does
//! not offer: killing a child's process group, waiting for a child without
//! reaping it, making a child die with its parent, and reading the process's
//! CPU time. Each `unsafe` block is a plain libc call with no memory
//! preconditions beyond the one it states.

use std::io;
use std::process::{Child, Command};

/// Kills (SIGKILL) the process group that `pid` leads: a backend's child and
/// everything it started.
pub fn kill_group(pid: u32) {
    // SAFETY: kill(2) with a negative pid signals a process group; it has no
    // memory-safety preconditions.
    unsafe {
        libc::kill(-(pid as libc::pid_t), libc::SIGKILL);
    }
}

/// CPU time of the whole process so far (all threads), in seconds.
pub fn process_cpu_seconds() -> f64 {
    let mut ts = libc::timespec {
        tv_sec: 0,
        tv_nsec: 0,
    };
    // SAFETY: clock_gettime writes into the timespec we own.
    unsafe {
        libc::clock_gettime(libc::CLOCK_PROCESS_CPUTIME_ID, &mut ts);
    }
    ts.tv_sec as f64 + ts.tv_nsec as f64 * 1e-9
}

/// Waits until `child` has exited, without reaping it: while it is a
/// zombie its pid, and so its process-group id, cannot be reused, so the
/// group can still be killed safely.
pub fn wait_exited(child: &Child) -> io::Result<()> {
    loop {
        // SAFETY: waitid writes into the siginfo we own; P_PID names our child.
        let r = unsafe {
            let mut info: libc::siginfo_t = std::mem::zeroed();
            libc::waitid(
                libc::P_PID,
                child.id() as libc::id_t,
                &mut info,
                libc::WEXITED | libc::WNOWAIT,
            )
        };
        if r == 0 {
            return Ok(());
        }
        let e = io::Error::last_os_error();
        if e.kind() != io::ErrorKind::Interrupted {
            return Err(e);
        }
    }
}

/// Makes the child that `cmd` starts receive SIGKILL when the thread that
/// starts it ends (Linux `PR_SET_PDEATHSIG`), so a renderer does not outlive
/// a driver killed with `kill -9`.
pub fn die_with_parent(cmd: &mut Command) {
    use std::os::unix::process::CommandExt;
    // SAFETY: the closure runs in the child between fork and exec and only
    // calls prctl(2), which is async-signal-safe.
    unsafe {
        cmd.pre_exec(|| {
            if libc::prctl(libc::PR_SET_PDEATHSIG, libc::SIGKILL) != 0 {
                return Err(io::Error::last_os_error());
            }
            Ok(())
        });
    }
}

/// The memory the kernel says is available for new allocations
/// (`MemAvailable` in /proc/meminfo), in bytes, if it says.
pub fn available_memory() -> Option<u64> {
    let info = std::fs::read_to_string("/proc/meminfo").ok()?;
    let line = info.lines().find(|l| l.starts_with("MemAvailable:"))?;
    let kib: u64 = line.split_whitespace().nth(1)?.parse().ok()?;
    kib.checked_mul(1024)
}
