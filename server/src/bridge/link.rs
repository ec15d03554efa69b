//! One bridge's socket and its bookkeeping: which datagrams are valid states from the
//! accepted client (docs/bridge.md "Who may send"), and the command sent back.

use super::{BridgeConfig, BridgeCounters, bump};
use crate::rt::SessionCore;
use std::net::{SocketAddr, UdpSocket};
use std::sync::Arc;
use std::sync::atomic::Ordering;
use std::time::{Duration, Instant};
use vguide_shared::bridge::{
    BridgeError, CMD_FAULT, CMD_GUIDED, CMD_HOLD, CMD_WRENCH, Command, MAX_COMMAND_BYTES,
    MAX_JOINTS, MAX_STATE_BYTES, State, tokens_equal,
};
use vguide_shared::protocol::BridgeCommandKind;

/// A datagram buffer: one byte more than the largest state, so an oversized datagram shows
/// as a wrong length rather than being cut to a valid one.
pub(super) const RECV_BYTES: usize = MAX_STATE_BYTES + 1;

pub(super) struct Link {
    pub(super) socket: UdpSocket,
    pub(super) cfg: BridgeConfig,
    pub(super) counters: Arc<BridgeCounters>,
    dof: usize,
    client: Option<SocketAddr>,
    /// The last accepted seq of the current client (none right after it was accepted).
    last_seq: Option<u64>,
    /// When the last state was accepted.
    pub(super) last_state: Option<Instant>,
    pub(super) buf: [u8; RECV_BYTES],
    out: [u8; MAX_COMMAND_BYTES],
}

impl Link {
    pub(super) fn new(
        socket: UdpSocket,
        cfg: BridgeConfig,
        counters: Arc<BridgeCounters>,
        dof: usize,
    ) -> Self {
        Self {
            socket,
            cfg,
            counters,
            dof,
            client: None,
            last_seq: None,
            last_state: None,
            buf: [0; RECV_BYTES],
            out: [0; MAX_COMMAND_BYTES],
        }
    }

    pub(super) fn timeout(&self) -> Duration {
        Duration::from_millis(self.cfg.timeout_ms as u64)
    }

    /// Whether the accepted client's states stopped for longer than the timeout.
    pub(super) fn timed_out(&self, now: Instant) -> bool {
        self.last_state
            .is_some_and(|t| now.duration_since(t) > self.timeout())
    }

    /// The datagram in `buf[..len]` from `from` as a state to use, or `None` (counted).
    ///
    /// A state with the right token is accepted from any address and makes that address the
    /// client (a restarted driver reconnects with its token); a state without a token only
    /// from the accepted client. Within a client, seq must increase.
    pub(super) fn accept(&mut self, len: usize, from: SocketAddr) -> Option<State> {
        let c = &self.counters;
        bump(&c.received);
        let st = match State::decode(&self.buf[..len]) {
            Ok(st) if st.n == self.dof && st.n <= MAX_JOINTS => st,
            Err(BridgeError::UnsupportedVersion { .. }) => {
                bump(&c.wrong_version);
                return None;
            }
            Ok(_) | Err(_) => {
                bump(&c.malformed);
                return None;
            }
        };
        match st.token.map(|t| tokens_equal(&t, &self.cfg.token)) {
            Some(false) => {
                bump(&c.rejected);
                return None;
            }
            None if self.client != Some(from) => {
                bump(&c.rejected);
                return None;
            }
            Some(true) if self.client != Some(from) => {
                self.client = Some(from);
                self.last_seq = None;
                *c.client.lock().unwrap_or_else(|p| p.into_inner()) = Some(from);
            }
            _ => {}
        }
        if let Some(last) = self.last_seq {
            if st.seq == last {
                bump(&c.duplicated);
                return None;
            }
            if st.seq < last {
                bump(&c.reordered);
                return None;
            }
            c.lost.fetch_add(st.seq - last - 1, Ordering::Relaxed);
        }
        self.last_seq = Some(st.seq);
        c.last_seq.store(st.seq, Ordering::Relaxed);
        Some(st)
    }

    /// Hands an accepted state to the core for its next tick.
    pub(super) fn deliver(&mut self, core: &mut SessionCore, st: &State, now: Instant) {
        core.deliver_state(st.seq, &st.q[..st.n], &st.dq[..st.n], st.wrench);
        self.last_state = Some(now);
        bump(&self.counters.accepted);
        self.counters.hold.store(false, Ordering::Relaxed);
    }

    /// Puts the plant on hold after a timeout (once per outage).
    pub(super) fn hold(&mut self, core: &mut SessionCore) {
        if core.external().is_some_and(|e| !e.hold) {
            core.hold_external();
            bump(&self.counters.timeouts);
            self.counters.hold.store(true, Ordering::Relaxed);
        }
    }

    /// Sends the core's last command to the client, if there is one.
    pub(super) fn send_command(&mut self, core: &SessionCore) {
        let (Some(to), Some(e)) = (self.client, core.external()) else {
            return;
        };
        let o = &e.out;
        let wrench = self.cfg.command == BridgeCommandKind::Wrench;
        let mut flags = 0;
        if o.guided {
            flags |= CMD_GUIDED;
        }
        if o.hold {
            flags |= CMD_HOLD | CMD_FAULT;
        }
        if wrench {
            flags |= CMD_WRENCH;
        }
        let cmd = Command {
            seq_echo: o.seq_echo,
            tick: core.last().tick,
            n: self.dof,
            flags,
            tau: if wrench {
                [0.0; MAX_JOINTS]
            } else {
                std::array::from_fn(|k| if k < self.dof { o.tau[k] } else { 0.0 })
            },
            wrench: if wrench {
                o.guide_wrench.into()
            } else {
                [0.0; 6]
            },
            hand_wrench: o.hand_wrench.into(),
            tool_point_m: o.tool_point_m.into(),
        };
        let len = cmd.encode(&mut self.out);
        match self.socket.send_to(&self.out[..len], to) {
            Ok(_) => bump(&self.counters.commands),
            Err(_) => bump(&self.counters.send_errors),
        }
    }
}
