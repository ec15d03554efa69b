//! The external-plant bridge's wire format (docs/bridge.md): a robot driver or another
//! simulator sends the arm's [`State`] to vguide over UDP, vguide answers each one with a
//! [`Command`]. Fixed layouts, little-endian, versioned; no allocation to encode or decode.
//!
//! `State` (robot → vguide), `24 + 32·T + 16·n + 48·W` bytes:
//!
//! | offset | bytes | field |
//! |---|---|---|
//! | 0 | 4 | magic `b"VGBS"` |
//! | 4 | 2 | version, u16 = [`VERSION`] |
//! | 6 | 1 | n, joints (1..=[`MAX_JOINTS`]) |
//! | 7 | 1 | flags: bit 0 `W` measured wrench present, bit 1 `T` token present |
//! | 8 | 8 | seq, u64, increasing per client |
//! | 16 | 8 | time_ns, u64, the client's clock |
//! | 24 | 32 | token (only with `T`) |
//! | … | 8·n | q, f64 rad (chain order, `GET /api/v1/robots/{name}`) |
//! | … | 8·n | q̇, f64 rad/s |
//! | … | 48 | measured wrench at the tool, world frame `[f; τ]` N, N·m (only with `W`) |
//!
//! `Command` (vguide → robot), `24 + (8·n or 48) + 72` bytes:
//!
//! | offset | bytes | field |
//! |---|---|---|
//! | 0 | 4 | magic `b"VGBC"` |
//! | 4 | 2 | version |
//! | 6 | 1 | n |
//! | 7 | 1 | flags: bit 0 guided, bit 1 fault, bit 2 hold, bit 3 wrench command |
//! | 8 | 8 | seq_echo: the seq of the state this command was computed from |
//! | 16 | 8 | tick: the session's tick counter after this tick |
//! | 24 | 8·n or 48 | τ, f64 N·m per joint (joint-torque command, gravity included) or the guide's wrench at the tool, world `[f; τ]` (wrench command) |
//! | … | 48 | the virtual hand's wrench at the tool, world `[f; τ]` (a simulated plant applies it) |
//! | … | 24 | the tool point where both wrenches act, world, m |

use thiserror::Error;

/// Protocol version of this layout.
pub const VERSION: u16 = 1;
/// Most joints a state or command carries.
pub const MAX_JOINTS: usize = 7;
/// Bytes of a bridge token.
pub const TOKEN_BYTES: usize = 32;
/// `State` magic.
pub const STATE_MAGIC: [u8; 4] = *b"VGBS";
/// `Command` magic.
pub const COMMAND_MAGIC: [u8; 4] = *b"VGBC";
/// Largest state datagram.
pub const MAX_STATE_BYTES: usize = 24 + TOKEN_BYTES + 16 * MAX_JOINTS + 48;
/// Largest command datagram.
pub const MAX_COMMAND_BYTES: usize = 24 + 8 * MAX_JOINTS + 72;

const HEADER_BYTES: usize = 24;

/// State flag: a measured tool wrench follows q̇.
pub const STATE_HAS_WRENCH: u8 = 1;
/// State flag: the bridge token follows the header.
pub const STATE_HAS_TOKEN: u8 = 2;
/// Command flag: a guide is attached and in force.
pub const CMD_GUIDED: u8 = 1;
/// Command flag: the session recorded a fault (bridge timeout, non-finite state) and has not
/// recovered.
pub const CMD_FAULT: u8 = 2;
/// Command flag: hold — no state arrived for `bridge_timeout_ms`: zero guide force (gravity
/// only in a joint-torque command).
pub const CMD_HOLD: u8 = 4;
/// Command flag: the command is a wrench (else joint torques).
pub const CMD_WRENCH: u8 = 8;

/// Why a datagram was not a valid message.
#[derive(Clone, Debug, PartialEq, Error)]
pub enum BridgeError {
    #[error("datagram of {got} bytes is shorter than the {need}-byte header")]
    TooShort { got: usize, need: usize },
    #[error("bad magic {got:?}")]
    BadMagic { got: [u8; 4] },
    #[error("protocol version {got}, this side speaks {VERSION}")]
    UnsupportedVersion { got: u16 },
    #[error("{got} joints; 1..={MAX_JOINTS} are supported")]
    BadJointCount { got: usize },
    #[error("datagram of {got} bytes; its header says {want}")]
    WrongLength { got: usize, want: usize },
    #[error("`{field}` is not finite")]
    NonFinite { field: &'static str },
}

/// The arm's state, robot → vguide.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct State {
    pub seq: u64,
    pub time_ns: u64,
    pub n: usize,
    pub token: Option<[u8; TOKEN_BYTES]>,
    /// Joint angles, rad; entries past `n` are 0.
    pub q: [f64; MAX_JOINTS],
    /// Joint velocities, rad/s.
    pub dq: [f64; MAX_JOINTS],
    /// A force/torque sensor's wrench at the tool, world `[f; τ]`.
    pub wrench: Option<[f64; 6]>,
}

/// What vguide commands, vguide → robot.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Command {
    pub seq_echo: u64,
    pub tick: u64,
    pub n: usize,
    pub flags: u8,
    /// Joint torques, N·m (joint-torque command); zeros in a wrench command.
    pub tau: [f64; MAX_JOINTS],
    /// The guide's wrench at the tool, world (wrench command); zeros in a torque command.
    pub wrench: [f64; 6],
    /// The virtual hand's wrench at the tool, world.
    pub hand_wrench: [f64; 6],
    /// Where the wrenches act, world, m.
    pub tool_point_m: [f64; 3],
}

impl Command {
    pub fn is_wrench(&self) -> bool {
        self.flags & CMD_WRENCH != 0
    }
    pub fn hold(&self) -> bool {
        self.flags & CMD_HOLD != 0
    }
}

/// Bytes of a state with `n` joints.
pub fn state_len(n: usize, token: bool, wrench: bool) -> usize {
    HEADER_BYTES + TOKEN_BYTES * usize::from(token) + 16 * n + 48 * usize::from(wrench)
}

/// Bytes of a command with `n` joints.
pub fn command_len(n: usize, wrench: bool) -> usize {
    HEADER_BYTES + if wrench { 48 } else { 8 * n } + 72
}

struct Writer<'a> {
    buf: &'a mut [u8],
    at: usize,
}

impl Writer<'_> {
    fn bytes(&mut self, b: &[u8]) {
        self.buf[self.at..self.at + b.len()].copy_from_slice(b);
        self.at += b.len();
    }
    fn f64s(&mut self, v: &[f64]) {
        for x in v {
            self.bytes(&x.to_le_bytes());
        }
    }
}

struct Reader<'a> {
    buf: &'a [u8],
    at: usize,
}

impl Reader<'_> {
    fn take<const N: usize>(&mut self) -> [u8; N] {
        let mut out = [0; N];
        out.copy_from_slice(&self.buf[self.at..self.at + N]);
        self.at += N;
        out
    }
    fn u64(&mut self) -> u64 {
        u64::from_le_bytes(self.take())
    }
    fn f64s(&mut self, out: &mut [f64], field: &'static str) -> Result<(), BridgeError> {
        for x in out {
            *x = f64::from_le_bytes(self.take());
            if !x.is_finite() {
                return Err(BridgeError::NonFinite { field });
            }
        }
        Ok(())
    }
}

/// The header's checks, shared by both messages: magic, version, joint count, then the
/// length the flags imply. Returns (n, flags).
fn header(
    buf: &[u8],
    magic: [u8; 4],
    len: impl Fn(usize, u8) -> usize,
) -> Result<(usize, u8), BridgeError> {
    if buf.len() < HEADER_BYTES {
        return Err(BridgeError::TooShort {
            got: buf.len(),
            need: HEADER_BYTES,
        });
    }
    let got: [u8; 4] = buf[0..4].try_into().unwrap_or_default();
    if got != magic {
        return Err(BridgeError::BadMagic { got });
    }
    let version = u16::from_le_bytes([buf[4], buf[5]]);
    if version != VERSION {
        return Err(BridgeError::UnsupportedVersion { got: version });
    }
    let n = buf[6] as usize;
    if n == 0 || n > MAX_JOINTS {
        return Err(BridgeError::BadJointCount { got: n });
    }
    let want = len(n, buf[7]);
    if buf.len() != want {
        return Err(BridgeError::WrongLength {
            got: buf.len(),
            want,
        });
    }
    Ok((n, buf[7]))
}

impl State {
    /// A state of `n` joints from the first `n` entries of `q` and `dq`.
    pub fn new(seq: u64, time_ns: u64, q: &[f64], dq: &[f64]) -> Self {
        let n = q.len().min(dq.len()).min(MAX_JOINTS);
        let mut s = Self {
            seq,
            time_ns,
            n,
            token: None,
            q: [0.0; MAX_JOINTS],
            dq: [0.0; MAX_JOINTS],
            wrench: None,
        };
        s.q[..n].copy_from_slice(&q[..n]);
        s.dq[..n].copy_from_slice(&dq[..n]);
        s
    }

    /// Writes the datagram into `buf` (at least [`MAX_STATE_BYTES`]); returns its length.
    pub fn encode(&self, buf: &mut [u8]) -> usize {
        let n = self.n.min(MAX_JOINTS);
        let flags = if self.wrench.is_some() {
            STATE_HAS_WRENCH
        } else {
            0
        } | if self.token.is_some() {
            STATE_HAS_TOKEN
        } else {
            0
        };
        let mut w = Writer { buf, at: 0 };
        w.bytes(&STATE_MAGIC);
        w.bytes(&VERSION.to_le_bytes());
        w.bytes(&[n as u8, flags]);
        w.bytes(&self.seq.to_le_bytes());
        w.bytes(&self.time_ns.to_le_bytes());
        if let Some(t) = &self.token {
            w.bytes(t);
        }
        w.f64s(&self.q[..n]);
        w.f64s(&self.dq[..n]);
        if let Some(f) = &self.wrench {
            w.f64s(f);
        }
        w.at
    }

    /// Parses and checks a datagram: layout, then every number finite.
    pub fn decode(buf: &[u8]) -> Result<Self, BridgeError> {
        let (n, flags) = header(buf, STATE_MAGIC, |n, f| {
            state_len(n, f & STATE_HAS_TOKEN != 0, f & STATE_HAS_WRENCH != 0)
        })?;
        let mut r = Reader { buf, at: 8 };
        let seq = r.u64();
        let time_ns = r.u64();
        let token = (flags & STATE_HAS_TOKEN != 0).then(|| r.take::<TOKEN_BYTES>());
        let mut s = Self {
            seq,
            time_ns,
            n,
            token,
            q: [0.0; MAX_JOINTS],
            dq: [0.0; MAX_JOINTS],
            wrench: None,
        };
        r.f64s(&mut s.q[..n], "q")?;
        r.f64s(&mut s.dq[..n], "dq")?;
        if flags & STATE_HAS_WRENCH != 0 {
            let mut f = [0.0; 6];
            r.f64s(&mut f, "wrench")?;
            s.wrench = Some(f);
        }
        Ok(s)
    }
}

impl Command {
    /// Writes the datagram into `buf` (at least [`MAX_COMMAND_BYTES`]); returns its length.
    pub fn encode(&self, buf: &mut [u8]) -> usize {
        let n = self.n.min(MAX_JOINTS);
        let mut w = Writer { buf, at: 0 };
        w.bytes(&COMMAND_MAGIC);
        w.bytes(&VERSION.to_le_bytes());
        w.bytes(&[n as u8, self.flags]);
        w.bytes(&self.seq_echo.to_le_bytes());
        w.bytes(&self.tick.to_le_bytes());
        if self.is_wrench() {
            w.f64s(&self.wrench);
        } else {
            w.f64s(&self.tau[..n]);
        }
        w.f64s(&self.hand_wrench);
        w.f64s(&self.tool_point_m);
        w.at
    }

    /// Parses and checks a datagram.
    pub fn decode(buf: &[u8]) -> Result<Self, BridgeError> {
        let (n, flags) = header(buf, COMMAND_MAGIC, |n, f| {
            command_len(n, f & CMD_WRENCH != 0)
        })?;
        let mut r = Reader { buf, at: 8 };
        let mut c = Self {
            seq_echo: r.u64(),
            tick: r.u64(),
            n,
            flags,
            tau: [0.0; MAX_JOINTS],
            wrench: [0.0; 6],
            hand_wrench: [0.0; 6],
            tool_point_m: [0.0; 3],
        };
        if c.is_wrench() {
            r.f64s(&mut c.wrench, "wrench")?;
        } else {
            r.f64s(&mut c.tau[..n], "tau")?;
        }
        r.f64s(&mut c.hand_wrench, "hand_wrench")?;
        r.f64s(&mut c.tool_point_m, "tool_point_m")?;
        Ok(c)
    }
}

/// Parses a token from its 64 hex digits (the form `POST /api/v1/sessions` returns).
pub fn parse_token(hex: &str) -> Option<[u8; TOKEN_BYTES]> {
    let b = hex.as_bytes();
    if b.len() != 2 * TOKEN_BYTES {
        return None;
    }
    let digit = |c: u8| (c as char).to_digit(16).map(|d| d as u8);
    let mut out = [0; TOKEN_BYTES];
    for (i, o) in out.iter_mut().enumerate() {
        *o = digit(b[2 * i])? << 4 | digit(b[2 * i + 1])?;
    }
    Some(out)
}

/// Compares two tokens in time independent of where they differ.
pub fn tokens_equal(a: &[u8; TOKEN_BYTES], b: &[u8; TOKEN_BYTES]) -> bool {
    let diff = a.iter().zip(b).fold(0u8, |acc, (x, y)| acc | (x ^ y));
    std::hint::black_box(diff) == 0
}

#[cfg(not(target_arch = "wasm32"))]
pub mod client;

#[cfg(test)]
mod tests {
    use super::*;

    fn state() -> State {
        let mut s = State::new(7, 123, &[0.1, -0.2, 0.3, 0.4, 0.5, 0.6], &[1.0; 6]);
        s.token = Some([0xab; TOKEN_BYTES]);
        s.wrench = Some([1.0, 2.0, 3.0, 0.1, 0.2, 0.3]);
        s
    }

    #[test]
    fn a_state_round_trips_with_and_without_its_options() {
        let mut buf = [0; MAX_STATE_BYTES];
        let s = state();
        let len = s.encode(&mut buf);
        assert_eq!(len, state_len(6, true, true));
        assert_eq!(State::decode(&buf[..len]), Ok(s));
        let bare = State::new(8, 124, &[0.0; 7], &[0.5; 7]);
        let len = bare.encode(&mut buf);
        assert_eq!(len, 24 + 16 * 7);
        assert_eq!(State::decode(&buf[..len]), Ok(bare));
    }

    #[test]
    fn a_command_round_trips_both_kinds() {
        let mut buf = [0; MAX_COMMAND_BYTES];
        for flags in [CMD_GUIDED, CMD_WRENCH | CMD_HOLD] {
            let c = Command {
                seq_echo: 9,
                tick: 10,
                n: 7,
                flags,
                tau: if flags & CMD_WRENCH == 0 {
                    [1.5; MAX_JOINTS]
                } else {
                    [0.0; MAX_JOINTS]
                },
                wrench: if flags & CMD_WRENCH != 0 {
                    [2.0; 6]
                } else {
                    [0.0; 6]
                },
                hand_wrench: [-1.0; 6],
                tool_point_m: [0.4, 0.1, 0.3],
            };
            let len = c.encode(&mut buf);
            assert_eq!(len, command_len(7, c.is_wrench()));
            assert_eq!(Command::decode(&buf[..len]), Ok(c));
        }
    }

    #[test]
    fn malformed_states_are_named() {
        let mut buf = [0; MAX_STATE_BYTES];
        let len = state().encode(&mut buf);
        assert!(matches!(
            State::decode(&buf[..10]),
            Err(BridgeError::TooShort { got: 10, .. })
        ));
        assert!(matches!(
            State::decode(&buf[..len - 1]),
            Err(BridgeError::WrongLength { .. })
        ));
        let mut bad = buf;
        bad[0] = b'X';
        assert!(matches!(
            State::decode(&bad[..len]),
            Err(BridgeError::BadMagic { .. })
        ));
        let mut bad = buf;
        bad[4] = 2;
        assert_eq!(
            State::decode(&bad[..len]),
            Err(BridgeError::UnsupportedVersion { got: 2 })
        );
        let mut bad = buf;
        bad[6] = 8;
        assert_eq!(
            State::decode(&bad[..len]),
            Err(BridgeError::BadJointCount { got: 8 })
        );
        let mut bad = buf;
        bad[24 + 32..24 + 40].copy_from_slice(&f64::NAN.to_le_bytes());
        assert_eq!(
            State::decode(&bad[..len]),
            Err(BridgeError::NonFinite { field: "q" })
        );
        assert!(
            Command::decode(&buf[..len]).is_err(),
            "a state is no command"
        );
    }

    #[test]
    fn tokens_parse_from_hex_and_compare() {
        let hex = "00ff".repeat(16);
        let t = parse_token(&hex).unwrap();
        assert_eq!(t[0], 0x00);
        assert_eq!(t[1], 0xff);
        assert!(parse_token("00ff").is_none());
        assert!(parse_token(&"zz".repeat(32)).is_none());
        assert!(tokens_equal(&t, &t));
        let mut u = t;
        u[31] ^= 1;
        assert!(!tokens_equal(&t, &u));
    }
}
