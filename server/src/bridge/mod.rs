//! The external-plant bridge (docs/bridge.md): one UDP socket and one OS thread per external
//! session. The thread owns the session's real-time core: it receives the robot's states,
//! runs the tick (`loops.rs`), and sends the command back. The datagram layout is
//! [`vguide_shared::bridge`].

mod link;
mod loops;

use crate::rt::SessionCore;
use link::Link;
use std::net::{IpAddr, SocketAddr, UdpSocket};
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::{Arc, Mutex};
use vguide_shared::bridge::TOKEN_BYTES;
use vguide_shared::protocol::{BridgeCommandKind, BridgeStatus};

/// Default `bridge_timeout_ms`.
pub const DEFAULT_TIMEOUT_MS: u32 = 20;
/// Largest `bridge_timeout_ms`.
pub const MAX_TIMEOUT_MS: u32 = 1000;

/// How the bridge's loop is clocked.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum BridgeClock {
    /// The server's 1 kHz deadline, with the newest state.
    Realtime,
    /// One tick per received state.
    Lockstep,
}

/// How to start a bridge.
#[derive(Clone, Copy, Debug)]
pub struct BridgeConfig {
    pub bind_ip: IpAddr,
    pub clock: BridgeClock,
    pub command: BridgeCommandKind,
    pub timeout_ms: u32,
    pub token: [u8; TOKEN_BYTES],
}

/// The bridge's counters: written by its thread only (relaxed atomics), read by the state.
#[derive(Debug, Default)]
pub struct BridgeCounters {
    pub received: AtomicU64,
    pub accepted: AtomicU64,
    pub commands: AtomicU64,
    pub send_errors: AtomicU64,
    pub lost: AtomicU64,
    pub late: AtomicU64,
    pub duplicated: AtomicU64,
    pub reordered: AtomicU64,
    pub malformed: AtomicU64,
    pub wrong_version: AtomicU64,
    pub rejected: AtomicU64,
    pub timeouts: AtomicU64,
    pub last_seq: AtomicU64,
    pub hold: AtomicBool,
    /// The accepted client (locked only when a client is accepted, never per tick).
    pub client: Mutex<Option<SocketAddr>>,
}

fn bump(c: &AtomicU64) {
    c.fetch_add(1, Ordering::Relaxed);
}

/// A running bridge: its endpoint and counters. The thread ends when the session's stop is
/// requested.
pub struct Bridge {
    pub endpoint: SocketAddr,
    pub command: BridgeCommandKind,
    pub timeout_ms: u32,
    pub counters: Arc<BridgeCounters>,
}

impl Bridge {
    /// Binds a UDP socket on `cfg.bind_ip` (an ephemeral port) and starts the thread that
    /// owns `core`.
    pub fn spawn(core: Box<SessionCore>, cfg: BridgeConfig) -> std::io::Result<Self> {
        let socket = UdpSocket::bind(SocketAddr::new(cfg.bind_ip, 0))?;
        let endpoint = socket.local_addr()?;
        let counters = Arc::new(BridgeCounters::default());
        let link = Link::new(socket, cfg, counters.clone(), core.dof());
        std::thread::Builder::new()
            .name(format!("vguide-bridge-{}", endpoint.port()))
            .spawn(move || {
                crate::rtprio::tune_current_thread();
                let shared = core.shared().clone();
                match cfg.clock {
                    BridgeClock::Lockstep => loops::lockstep(core, link),
                    BridgeClock::Realtime => loops::realtime(core, link),
                }
                shared.mark_stopped();
            })?;
        Ok(Self {
            endpoint,
            command: cfg.command,
            timeout_ms: cfg.timeout_ms,
            counters,
        })
    }

    /// `udp://HOST:PORT`.
    pub fn url(&self) -> String {
        format!("udp://{}", self.endpoint)
    }

    /// Counters and link state for the session state.
    pub fn status(&self) -> BridgeStatus {
        let c = &self.counters;
        let get = |a: &AtomicU64| a.load(Ordering::Relaxed);
        BridgeStatus {
            command: self.command,
            client: c
                .client
                .lock()
                .unwrap_or_else(|p| p.into_inner())
                .map(|a| a.to_string()),
            hold: c.hold.load(Ordering::Relaxed),
            received: get(&c.received),
            accepted: get(&c.accepted),
            commands: get(&c.commands),
            send_errors: get(&c.send_errors),
            lost: get(&c.lost),
            late: get(&c.late),
            duplicated: get(&c.duplicated),
            reordered: get(&c.reordered),
            malformed: get(&c.malformed),
            wrong_version: get(&c.wrong_version),
            rejected: get(&c.rejected),
            timeouts: get(&c.timeouts),
            last_seq: get(&c.last_seq),
        }
    }
}
