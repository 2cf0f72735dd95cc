//! The few calls into the operating system that the standard library does
//! not offer: killing a child's process group and reading the process's CPU
//! time. Each `unsafe` block is a plain libc call with no memory
//! preconditions beyond the one it states.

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
