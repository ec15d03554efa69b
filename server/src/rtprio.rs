//! Per-thread tuning of the real-time workers (Linux), and the process-wide placement of
//! threads on cores (`--rt-cpus`, `--async-cpus`, `--rt-fifo-priority`, `--mlockall`;
//! README, "Performance").

use std::sync::OnceLock;

/// Where and how the real-time workers run, set once at startup before they start.
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct RtPlacement {
    /// CPUs the real-time workers may run on (empty: any).
    pub rt_cpus: Vec<usize>,
    /// `SCHED_FIFO` priority of the real-time workers (none: the normal scheduler).
    pub fifo_priority: Option<i32>,
    /// How long before each deadline a worker stops sleeping and spins, ns (0: never spins).
    pub spin_ns: u64,
}

static PLACEMENT: OnceLock<RtPlacement> = OnceLock::new();

/// Sets the placement the real-time workers take when they start (the first call wins).
pub fn set_rt_placement(p: RtPlacement) {
    let _ = PLACEMENT.set(p);
}

/// The spin before each deadline the real-time workers take (0 before the placement is set).
pub fn rt_spin_ns() -> u64 {
    PLACEMENT.get().map_or(0, |p| p.spin_ns)
}

/// Applies the placement to the calling real-time worker; what fails is logged once, here,
/// at the worker's start (never per tick) and the worker runs unplaced.
pub fn place_current_rt_thread() {
    let Some(p) = PLACEMENT.get() else { return };
    if !p.rt_cpus.is_empty()
        && let Err(e) = set_current_thread_cpus(&p.rt_cpus)
    {
        tracing::warn!(cpus = ?p.rt_cpus, error = %e, "cannot pin the real-time worker");
    }
    if let Some(prio) = p.fifo_priority
        && let Err(e) = set_current_thread_fifo(prio)
    {
        tracing::warn!(priority = prio, error = %e, "cannot give the real-time worker SCHED_FIFO (needs CAP_SYS_NICE or an rtprio limit); it runs under the normal scheduler");
    }
}

/// Pins the calling thread (and the threads it starts later) to `cpus`.
#[cfg(target_os = "linux")]
#[allow(unsafe_code)]
pub fn set_current_thread_cpus(cpus: &[usize]) -> std::io::Result<()> {
    // SAFETY: the cpu_set_t is a plain bit set on our stack, zeroed, then filled with
    // CPU_SET within its size (indices are checked); sched_setaffinity(0, …) reads it for
    // the calling thread only.
    let rc = unsafe {
        let mut set: libc::cpu_set_t = std::mem::zeroed();
        for &c in cpus {
            if c >= libc::CPU_SETSIZE as usize {
                return Err(std::io::Error::other(format!("CPU {c} out of range")));
            }
            libc::CPU_SET(c, &mut set);
        }
        libc::sched_setaffinity(0, std::mem::size_of::<libc::cpu_set_t>(), &set)
    };
    if rc == 0 {
        Ok(())
    } else {
        Err(std::io::Error::last_os_error())
    }
}

/// Gives the calling thread `SCHED_FIFO` at `priority` (1 ‥ 99).
#[cfg(target_os = "linux")]
#[allow(unsafe_code)]
pub fn set_current_thread_fifo(priority: i32) -> std::io::Result<()> {
    let param = libc::sched_param {
        sched_priority: priority,
    };
    // SAFETY: `param` lives on our stack for the call; pthread_self is the calling thread.
    let rc = unsafe { libc::pthread_setschedparam(libc::pthread_self(), libc::SCHED_FIFO, &param) };
    if rc == 0 {
        Ok(())
    } else {
        Err(std::io::Error::from_raw_os_error(rc))
    }
}

/// Locks the process's pages in memory, now and future (`mlockall`), so the loop takes no
/// page fault on memory that was swapped or not yet touched.
#[cfg(target_os = "linux")]
#[allow(unsafe_code)]
pub fn lock_memory() -> std::io::Result<()> {
    // SAFETY: mlockall takes flags only.
    let rc = unsafe { libc::mlockall(libc::MCL_CURRENT | libc::MCL_FUTURE) };
    if rc == 0 {
        Ok(())
    } else {
        Err(std::io::Error::last_os_error())
    }
}

/// Off Linux, threads are not placed.
#[cfg(not(target_os = "linux"))]
pub fn set_current_thread_cpus(_cpus: &[usize]) -> std::io::Result<()> {
    Err(std::io::Error::other(
        "CPU pinning is implemented for Linux only",
    ))
}

/// Off Linux, threads keep their scheduler.
#[cfg(not(target_os = "linux"))]
pub fn set_current_thread_fifo(_priority: i32) -> std::io::Result<()> {
    Err(std::io::Error::other(
        "SCHED_FIFO is implemented for Linux only",
    ))
}

/// Off Linux, memory is not locked.
#[cfg(not(target_os = "linux"))]
pub fn lock_memory() -> std::io::Result<()> {
    Err(std::io::Error::other(
        "mlockall is implemented for Linux only",
    ))
}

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
