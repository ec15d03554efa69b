//! Per-thread tuning of the real-time workers (Linux).

/// Lowers the thread's timer slack from the default 50 µs to 1 µs, so `thread::sleep` wakes
/// the 1 kHz loop close to its deadline. Best effort: on failure (or off Linux) nothing changes.
#[cfg(target_os = "linux")]
#[allow(unsafe_code)]
pub fn tune_current_thread() {
    // SAFETY: PR_SET_TIMERSLACK takes an unsigned long by value and touches only the calling
    // thread's scheduling attributes; no memory is passed to the kernel.
    unsafe {
        libc::prctl(libc::PR_SET_TIMERSLACK, 1_000 as libc::c_ulong, 0, 0, 0);
    }
}

/// No tuning off Linux.
#[cfg(not(target_os = "linux"))]
pub fn tune_current_thread() {}

/// Sets the calling thread's nice value (Linux applies `PRIO_PROCESS` to a thread id, so this
/// changes one thread, not the process). Raising one's own nice value needs no privilege.
#[cfg(target_os = "linux")]
#[allow(unsafe_code)]
pub fn set_current_thread_nice(nice: i32) -> std::io::Result<()> {
    // SAFETY: gettid and setpriority take plain integers and touch no memory of ours.
    let rc = unsafe {
        let tid = libc::syscall(libc::SYS_gettid) as libc::id_t;
        libc::setpriority(libc::PRIO_PROCESS, tid, nice)
    };
    if rc == 0 {
        Ok(())
    } else {
        Err(std::io::Error::last_os_error())
    }
}

/// The calling thread's nice value (the compute pool's test).
#[cfg(all(test, target_os = "linux"))]
#[allow(unsafe_code)]
pub fn current_thread_nice() -> i32 {
    // SAFETY: as above; getpriority only reads the thread's scheduling attributes.
    unsafe {
        let tid = libc::syscall(libc::SYS_gettid) as libc::id_t;
        libc::getpriority(libc::PRIO_PROCESS, tid)
    }
}

/// Thread priorities are left alone off Linux.
#[cfg(not(target_os = "linux"))]
pub fn set_current_thread_nice(_nice: i32) -> std::io::Result<()> {
    Ok(())
}
