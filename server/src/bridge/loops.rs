//! The bridge thread's two clocks (docs/bridge.md "Clocking"). Per tick: no allocation, no
//! logging, no lock (the client address is locked only when a client is accepted); the only
//! I/O is the plant's own — non-blocking receives and one send.

use super::link::Link;
use crate::rt::{Clock, PERIOD_NS, RealClock, SessionCore};
use std::io::ErrorKind;
use std::time::{Duration, Instant};

/// Most datagrams one realtime tick reads (a flood waits in the socket's buffer, where the
/// kernel drops what does not fit, rather than delaying the tick).
const MAX_DRAIN: usize = 256;
/// How often a lockstep loop wakes without datagrams (stop requests, timeouts).
const LOCKSTEP_POLL: Duration = Duration::from_millis(5);

/// One tick, timed like a worker's (lateness is that of the deadline, 0 in lockstep).
fn timed_tick(core: &mut SessionCore, lateness_ns: u64) {
    let t0 = Instant::now();
    core.tick();
    core.record_timing(t0.elapsed().as_nanos() as u64, lateness_ns);
}

/// `"clock": "lockstep"`: each accepted state runs exactly one tick and is answered at once.
/// No state for the timeout: hold (a fault event and a hold command), until states resume.
pub(super) fn lockstep(mut core: Box<SessionCore>, mut link: Link) {
    if let Err(e) = link
        .socket
        .set_read_timeout(Some(LOCKSTEP_POLL.min(link.timeout())))
    {
        tracing::error!("bridge socket: {e}; the session's bridge stops");
        return;
    }
    while !core.shared().stop_requested() {
        match link.socket.recv_from(&mut link.buf) {
            Ok((len, from)) => {
                if let Some(st) = link.accept(len, from) {
                    link.deliver(&mut core, &st, Instant::now());
                    timed_tick(&mut core, 0);
                    link.send_command(&core);
                }
            }
            Err(e) if matches!(e.kind(), ErrorKind::WouldBlock | ErrorKind::TimedOut) => {}
            // An ICMP error of an earlier send (the client went away): not a datagram.
            Err(_) => {}
        }
        if link.timed_out(Instant::now()) && core.external().is_some_and(|e| !e.hold) {
            link.hold(&mut core);
            link.send_command(&core);
        }
    }
}

/// `"clock": "realtime"`: a tick at every 1 kHz deadline with the newest state received
/// since the last one (older ones count as late); a command after every tick once a client
/// is accepted. No state for the timeout: hold, ticking on.
pub(super) fn realtime(mut core: Box<SessionCore>, mut link: Link) {
    if let Err(e) = link.socket.set_nonblocking(true) {
        tracing::error!("bridge socket: {e}; the session's bridge stops");
        return;
    }
    let mut clock = RealClock::default();
    let mut deadline_ns = clock.now_ns();
    while !core.shared().stop_requested() {
        clock.sleep_until_ns(deadline_ns);
        let start_ns = clock.now_ns();
        let mut newest = None;
        for _ in 0..MAX_DRAIN {
            match link.socket.recv_from(&mut link.buf) {
                Ok((len, from)) => {
                    if let Some(st) = link.accept(len, from) {
                        if newest.is_some() {
                            super::bump(&link.counters.late);
                        }
                        newest = Some(st);
                    }
                }
                Err(e) if e.kind() == ErrorKind::WouldBlock => break,
                // An ICMP error of an earlier send (the client went away): not a datagram.
                Err(_) => {}
            }
        }
        let now = Instant::now();
        if let Some(st) = newest {
            link.deliver(&mut core, &st, now);
        } else if link.timed_out(now) {
            link.hold(&mut core);
        }
        timed_tick(&mut core, start_ns.saturating_sub(deadline_ns));
        link.send_command(&core);
        deadline_ns += PERIOD_NS;
        let now_ns = clock.now_ns();
        if now_ns > deadline_ns + 10 * PERIOD_NS {
            deadline_ns = now_ns;
        }
    }
}
