//! A blocking reference client for the bridge (std only, no async runtime): what a robot
//! driver's 1 kHz callback or a simulator's step loop calls (docs/bridge.md).
//!
//! ```no_run
//! use vguide_shared::bridge::client::BridgeClient;
//! # fn main() -> std::io::Result<()> {
//! let mut c = BridgeClient::connect("127.0.0.1:40000", "<64 hex digits>")?;
//! let (q, dq) = ([0.0; 6], [0.0; 6]);
//! let cmd = c.exchange(&q, &dq, None, std::time::Duration::from_millis(20))?;
//! // apply cmd.tau[..6] to the joints, cmd.hand_wrench at cmd.tool_point_m (a simulator) …
//! # Ok(()) }
//! ```

use super::{Command, MAX_COMMAND_BYTES, MAX_STATE_BYTES, State, TOKEN_BYTES, parse_token};
use std::io::{Error, ErrorKind};
use std::net::{ToSocketAddrs, UdpSocket};
use std::time::{Duration, Instant};

/// One client of one external-plant session.
pub struct BridgeClient {
    socket: UdpSocket,
    token: [u8; TOKEN_BYTES],
    seq: u64,
    epoch: Instant,
    /// Whether a command came back (until then every state carries the token).
    accepted: bool,
    out: [u8; MAX_STATE_BYTES],
    inp: [u8; MAX_COMMAND_BYTES + 1],
}

impl BridgeClient {
    /// A client on an ephemeral local port, sending to `server` (the `bridge.endpoint` of
    /// `POST /api/v1/sessions`, without `udp://`) with the session's bridge token (hex).
    pub fn connect(server: impl ToSocketAddrs, token_hex: &str) -> std::io::Result<Self> {
        let token = parse_token(token_hex).ok_or_else(|| {
            Error::new(ErrorKind::InvalidInput, "a bridge token is 64 hex digits")
        })?;
        let server = server
            .to_socket_addrs()?
            .next()
            .ok_or_else(|| Error::new(ErrorKind::InvalidInput, "no server address"))?;
        let local = if server.is_ipv4() {
            "0.0.0.0:0"
        } else {
            "[::]:0"
        };
        let socket = UdpSocket::bind(local)?;
        socket.connect(server)?;
        Ok(Self {
            socket,
            token,
            seq: 0,
            epoch: Instant::now(),
            accepted: false,
            out: [0; MAX_STATE_BYTES],
            inp: [0; MAX_COMMAND_BYTES + 1],
        })
    }

    /// The local socket (to read its address or set options).
    pub fn socket(&self) -> &UdpSocket {
        &self.socket
    }

    /// Sends one state (the next seq; the token until the server has answered); returns its seq.
    pub fn send_state(
        &mut self,
        q: &[f64],
        dq: &[f64],
        measured_wrench: Option<[f64; 6]>,
    ) -> std::io::Result<u64> {
        self.seq += 1;
        let mut s = State::new(self.seq, self.epoch.elapsed().as_nanos() as u64, q, dq);
        s.wrench = measured_wrench;
        s.token = (!self.accepted).then_some(self.token);
        let len = s.encode(&mut self.out);
        self.socket.send(&self.out[..len])?;
        Ok(self.seq)
    }

    /// Waits up to `timeout` for a valid command (malformed datagrams are skipped).
    pub fn recv_command(&mut self, timeout: Duration) -> std::io::Result<Command> {
        let until = Instant::now() + timeout;
        loop {
            let left = until.saturating_duration_since(Instant::now());
            if left.is_zero() {
                return Err(Error::new(ErrorKind::TimedOut, "no command"));
            }
            self.socket.set_read_timeout(Some(left))?;
            let n = match self.socket.recv(&mut self.inp) {
                Ok(n) => n,
                Err(e) if matches!(e.kind(), ErrorKind::WouldBlock | ErrorKind::TimedOut) => {
                    return Err(Error::new(ErrorKind::TimedOut, "no command"));
                }
                // An ICMP "port unreachable" for an earlier state (the server's socket is
                // not there yet or any more): no command, keep waiting until the timeout.
                Err(e) if e.kind() == ErrorKind::ConnectionRefused => continue,
                Err(e) => return Err(e),
            };
            if let Ok(c) = Command::decode(&self.inp[..n]) {
                self.accepted = true;
                return Ok(c);
            }
        }
    }

    /// Sends a state and waits for the command computed from it (older ones are skipped).
    pub fn exchange(
        &mut self,
        q: &[f64],
        dq: &[f64],
        measured_wrench: Option<[f64; 6]>,
        timeout: Duration,
    ) -> std::io::Result<Command> {
        let seq = self.send_state(q, dq, measured_wrench)?;
        let until = Instant::now() + timeout;
        loop {
            let c = self.recv_command(until.saturating_duration_since(Instant::now()))?;
            if c.seq_echo >= seq {
                return Ok(c);
            }
        }
    }
}
