//! The few calls into the operating system that the standard library does
//! not offer: killing a child's process group, waiting for a child without
//! reaping it, making a child die with its parent, reading the process's
//! CPU time, and telling malloc to keep freed memory. Each `unsafe` block
//! is a plain libc call with no memory preconditions beyond the one it
//! states.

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

/// Makes glibc's malloc keep freed memory for the next allocation instead
/// of handing it back to the kernel. Every built-in iteration allocates and
/// frees the same buffers (tens of MB at 512²); returned, each page faults
/// again on first use, and with two threads each return also flushes the
/// other CPU's TLB: about 5 % of a two-thread render's CPU time at 512²
/// (`perf`, cornell-caustic). Resident memory stays at one iteration's
/// peak. Allocations past 32 MB are still mapped and unmapped on their own.
/// Elsewhere than glibc this does nothing.
pub fn keep_freed_memory() {
    #[cfg(all(target_os = "linux", target_env = "gnu"))]
    // SAFETY: mallopt(3) only sets malloc's tuning parameters.
    unsafe {
        libc::mallopt(libc::M_TRIM_THRESHOLD, i32::MAX);
        libc::mallopt(libc::M_MMAP_THRESHOLD, 32 << 20);
    }
}

/// CPU seconds of this process, of its children that have been waited for,
/// and of its live children and their waited-for children (from
/// `/proc/<pid>/stat`, found through `/proc/self/task/*/children`): the
/// CPU a run costs whether its renderer is in-process (builtin), a process
/// per iteration (povray, command) or a long-lived worker (mitsuba). A
/// child that exits between two readings moves from the live sum to the
/// waited-for one, so the total never counts it twice at one reading.
pub fn tree_cpu_seconds() -> f64 {
    // SAFETY: getrusage writes into the rusage we own; sysconf has no
    // preconditions.
    let (children, tick) = unsafe {
        let mut ru: libc::rusage = std::mem::zeroed();
        libc::getrusage(libc::RUSAGE_CHILDREN, &mut ru);
        let tv = |t: libc::timeval| t.tv_sec as f64 + t.tv_usec as f64 * 1e-6;
        (
            tv(ru.ru_utime) + tv(ru.ru_stime),
            libc::sysconf(libc::_SC_CLK_TCK).max(1) as f64,
        )
    };
    let live: f64 = live_children()
        .iter()
        .map(|&pid| stat_cpu_ticks(pid) / tick)
        .sum();
    process_cpu_seconds() + children + live
}

/// The pids of this process's live children.
fn live_children() -> Vec<u32> {
    let Ok(tasks) = std::fs::read_dir("/proc/self/task") else {
        return Vec::new();
    };
    let mut pids: Vec<u32> = tasks
        .flatten()
        .filter_map(|t| std::fs::read_to_string(t.path().join("children")).ok())
        .flat_map(|s| {
            s.split_whitespace()
                .filter_map(|p| p.parse().ok())
                .collect::<Vec<u32>>()
        })
        .collect();
    pids.sort_unstable();
    pids.dedup();
    pids
}

/// utime + stime + cutime + cstime of a process, in clock ticks (0 if it
/// is gone).
fn stat_cpu_ticks(pid: u32) -> f64 {
    let Ok(stat) = std::fs::read_to_string(format!("/proc/{pid}/stat")) else {
        return 0.0;
    };
    // The command name (field 2) may hold spaces: count from after its ')'.
    let Some(rest) = stat.rfind(')').map(|i| &stat[i + 1..]) else {
        return 0.0;
    };
    // rest starts at field 3; utime..cstime are fields 14..17.
    rest.split_whitespace()
        .skip(11)
        .take(4)
        .filter_map(|v| v.parse::<f64>().ok())
        .sum()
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

/// The memory this process may still allocate, in bytes: the least of
/// what the kernel says is available (`MemAvailable`), what is left under
/// the address-space limit (`ulimit -v`) and what is left under the cgroup's
/// `memory.max` (containers), as far as each is known.
pub fn available_memory() -> Option<u64> {
    let kib = |text: &str, key: &str| -> Option<u64> {
        let line = text.lines().find(|l| l.starts_with(key))?;
        line.split_whitespace()
            .nth(1)?
            .parse::<u64>()
            .ok()?
            .checked_mul(1024)
    };
    let meminfo = std::fs::read_to_string("/proc/meminfo").ok();
    let mut limits: Vec<u64> = meminfo
        .as_deref()
        .and_then(|m| kib(m, "MemAvailable:"))
        .into_iter()
        .collect();
    let mut rl = libc::rlimit {
        rlim_cur: 0,
        rlim_max: 0,
    };
    // SAFETY: getrlimit writes into the struct we own.
    if unsafe { libc::getrlimit(libc::RLIMIT_AS, &mut rl) } == 0
        && rl.rlim_cur != libc::RLIM_INFINITY
    {
        let status = std::fs::read_to_string("/proc/self/status").unwrap_or_default();
        let used = kib(&status, "VmSize:").unwrap_or(0);
        limits.push(rl.rlim_cur.saturating_sub(used));
    }
    let cgroup = |f: &str| {
        std::fs::read_to_string(format!("/sys/fs/cgroup/{f}"))
            .ok()
            .and_then(|t| t.trim().parse::<u64>().ok())
    };
    if let (Some(max), Some(current)) = (cgroup("memory.max"), cgroup("memory.current")) {
        limits.push(max.saturating_sub(current));
    }
    limits.into_iter().min()
}

/// Opens (creating) `path` and takes an exclusive advisory lock on it
/// (flock), without waiting; the lock lasts as long as the returned file.
pub fn lock_exclusive(path: &std::path::Path) -> io::Result<std::fs::File> {
    use std::os::unix::io::AsRawFd;
    let f = std::fs::OpenOptions::new()
        .create(true)
        .truncate(false)
        .write(true)
        .open(path)?;
    // SAFETY: flock on a descriptor we own; no memory involved.
    if unsafe { libc::flock(f.as_raw_fd(), libc::LOCK_EX | libc::LOCK_NB) } != 0 {
        let e = io::Error::last_os_error();
        return Err(if e.kind() == io::ErrorKind::WouldBlock {
            io::Error::other(format!("{} is locked", path.display()))
        } else {
            e
        });
    }
    Ok(f)
}

/// Whether a process with this pid exists (it may belong to another user).
pub fn process_alive(pid: u32) -> bool {
    // SAFETY: kill(2) with signal 0 only checks; no memory involved.
    let r = unsafe { libc::kill(pid as libc::pid_t, 0) };
    r == 0 || io::Error::last_os_error().raw_os_error() == Some(libc::EPERM)
}
