"""vguide's external-plant bridge in Python (standard library only): the wire format of
`shared/src/bridge.rs` and a blocking client like `shared/src/bridge/client.rs`.

A robot driver or a simulator sends the arm's state to vguide over UDP; vguide answers each
one with a command. Fixed layouts, little-endian, protocol version 1.

State (robot -> vguide), 24 + 32*T + 16*n + 48*W bytes:

    offset  bytes  field
    0       4      magic b"VGBS"
    4       2      version, u16 = 1
    6       1      n, joints (1..=7)
    7       1      flags: bit 0 W measured wrench present, bit 1 T token present
    8       8      seq, u64, increasing per client
    16      8      time_ns, u64, the client's clock
    24      32     token (only with T)
    ...     8*n    q, f64 rad (chain order, GET /api/v1/robots/{name})
    ...     8*n    dq, f64 rad/s
    ...     48     measured wrench at the tool, world frame [f; tau] N, N*m (only with W)

Command (vguide -> robot), 24 + (8*n or 48) + 72 bytes:

    offset  bytes       field
    0       4           magic b"VGBC"
    4       2           version
    6       1           n
    7       1           flags: bit 0 guided, bit 1 fault, bit 2 hold, bit 3 wrench command
    8       8           seq_echo: the seq of the state this command was computed from
    16      8           tick: the session's tick counter after this tick
    24      8*n or 48   tau, f64 N*m per joint (joint-torque command, gravity included), or
                        the guide's wrench at the tool, world [f; tau] (wrench command)
    ...     48          the virtual hand's wrench at the tool, world [f; tau]
    ...     24          the tool point where both wrenches act, world, m

Usage (the endpoint and token are the `bridge` object of `POST /api/v1/sessions`):

    from vguide_bridge import BridgeClient
    client = BridgeClient("udp://127.0.0.1:40000", token_hex)
    q, dq = read_joints()                     # rad, rad/s, chain order
    while True:
        try:
            cmd = client.exchange(q, dq, timeout_s=0.02)
        except TimeoutError:
            continue                          # no answer this tick: send the next state
        apply(cmd.wrench if cmd.is_wrench else cmd.tau)  # plus cmd.hand_wrench in a simulator
        q, dq = read_joints()
"""

from __future__ import annotations

import math
import socket
import struct
import time
from dataclasses import dataclass, field

VERSION = 1
MAX_JOINTS = 7
TOKEN_BYTES = 32
STATE_MAGIC = b"VGBS"
COMMAND_MAGIC = b"VGBC"
HEADER_BYTES = 24
MAX_STATE_BYTES = HEADER_BYTES + TOKEN_BYTES + 16 * MAX_JOINTS + 48
MAX_COMMAND_BYTES = HEADER_BYTES + 8 * MAX_JOINTS + 72

STATE_HAS_WRENCH = 1
STATE_HAS_TOKEN = 2
CMD_GUIDED = 1
CMD_FAULT = 2
CMD_HOLD = 4
CMD_WRENCH = 8

# magic, version, n, flags, seq (or seq_echo), time_ns (or tick)
_HEADER = struct.Struct("<4sHBBQQ")


class BridgeError(ValueError):
    """Why a datagram is not a valid message; `kind` names the case as the Rust
    `BridgeError` variant does, and the message is the Rust one word for word."""

    def __init__(self, kind: str, message: str):
        super().__init__(message)
        self.kind = kind


@dataclass
class State:
    """The arm's state, robot -> vguide."""

    seq: int
    time_ns: int
    q: list  # rad, n entries
    dq: list  # rad/s, n entries
    token: bytes | None = None  # 32 bytes
    wrench: list | None = None  # a force/torque sensor's [f; tau] at the tool, world

    @property
    def n(self) -> int:
        return len(self.q)


@dataclass
class Command:
    """What vguide commands, vguide -> robot."""

    seq_echo: int
    tick: int
    n: int
    flags: int
    tau: list = field(default_factory=list)  # N*m, n entries; zeros in a wrench command
    wrench: list = field(default_factory=lambda: [0.0] * 6)  # zeros in a torque command
    hand_wrench: list = field(default_factory=lambda: [0.0] * 6)  # the virtual hand's, world
    tool_point_m: list = field(default_factory=lambda: [0.0] * 3)  # where both act, world

    @property
    def guided(self) -> bool:
        return bool(self.flags & CMD_GUIDED)

    @property
    def fault(self) -> bool:
        return bool(self.flags & CMD_FAULT)

    @property
    def hold(self) -> bool:
        return bool(self.flags & CMD_HOLD)

    @property
    def is_wrench(self) -> bool:
        return bool(self.flags & CMD_WRENCH)


def state_len(n: int, token: bool, wrench: bool) -> int:
    """Bytes of a state with `n` joints."""
    return HEADER_BYTES + TOKEN_BYTES * token + 16 * n + 48 * wrench


def command_len(n: int, wrench: bool) -> int:
    """Bytes of a command with `n` joints."""
    return HEADER_BYTES + (48 if wrench else 8 * n) + 72


def _f64s(values, count: int, what: str) -> bytes:
    values = [float(v) for v in values]
    if len(values) != count:
        raise ValueError(f"`{what}` needs {count} values, got {len(values)}")
    return struct.pack(f"<{count}d", *values)


def _joint_count(n: int) -> int:
    if not 1 <= n <= MAX_JOINTS:
        raise ValueError(f"{n} joints; 1..={MAX_JOINTS} are supported")
    return n


def encode_state(seq: int, time_ns: int, q, dq, token: bytes | None = None, wrench=None) -> bytes:
    """The datagram of a state; `q` and `dq` must have the same 1..=7 entries, `token` 32
    bytes, `wrench` 6 values. Numbers are written as given (the decoder checks them)."""
    n = _joint_count(len(q))
    flags = (STATE_HAS_WRENCH if wrench is not None else 0) | (
        STATE_HAS_TOKEN if token is not None else 0
    )
    parts = [_HEADER.pack(STATE_MAGIC, VERSION, n, flags, seq, time_ns)]
    if token is not None:
        if len(token) != TOKEN_BYTES:
            raise ValueError(f"a bridge token is {TOKEN_BYTES} bytes, got {len(token)}")
        parts.append(bytes(token))
    parts += [_f64s(q, n, "q"), _f64s(dq, n, "dq")]
    if wrench is not None:
        parts.append(_f64s(wrench, 6, "wrench"))
    return b"".join(parts)


def encode_command(
    seq_echo: int, tick: int, n: int, flags: int, tau=None, wrench=None, hand_wrench=None,
    tool_point_m=None,
) -> bytes:
    """The datagram of a command: with `CMD_WRENCH` in `flags` it carries `wrench` (6
    values), else `tau` (n values); `hand_wrench` and `tool_point_m` default to zeros."""
    _joint_count(n)
    parts = [_HEADER.pack(COMMAND_MAGIC, VERSION, n, flags, seq_echo, tick)]
    if flags & CMD_WRENCH:
        parts.append(_f64s(wrench, 6, "wrench"))
    else:
        parts.append(_f64s(tau, n, "tau"))
    parts.append(_f64s(hand_wrench if hand_wrench is not None else [0.0] * 6, 6, "hand_wrench"))
    parts.append(_f64s(tool_point_m if tool_point_m is not None else [0.0] * 3, 3, "tool_point_m"))
    return b"".join(parts)


def _header(buf: bytes, magic: bytes, length) -> tuple:
    """The checks both messages share, in the Rust order: length of the header, magic,
    version, joint count, then the length the flags imply. Returns the unpacked header."""
    if len(buf) < HEADER_BYTES:
        raise BridgeError(
            "too_short",
            f"datagram of {len(buf)} bytes is shorter than the {HEADER_BYTES}-byte header",
        )
    header = _HEADER.unpack_from(buf)
    got_magic, version, n, flags = header[:4]
    if got_magic != magic:
        raise BridgeError("bad_magic", f"bad magic [{', '.join(str(b) for b in got_magic)}]")
    if version != VERSION:
        raise BridgeError(
            "unsupported_version", f"protocol version {version}, this side speaks {VERSION}"
        )
    if not 1 <= n <= MAX_JOINTS:
        raise BridgeError("bad_joint_count", f"{n} joints; 1..={MAX_JOINTS} are supported")
    want = length(n, flags)
    if len(buf) != want:
        raise BridgeError(
            "wrong_length", f"datagram of {len(buf)} bytes; its header says {want}"
        )
    return header


class _Reader:
    """Reads the f64 fields after the header, each checked finite."""

    def __init__(self, buf: bytes, at: int):
        self.buf = buf
        self.at = at

    def take(self, count: int) -> bytes:
        out = self.buf[self.at : self.at + count]
        self.at += count
        return out

    def f64s(self, count: int, what: str) -> list:
        values = list(struct.unpack_from(f"<{count}d", self.buf, self.at))
        self.at += 8 * count
        if not all(math.isfinite(v) for v in values):
            raise BridgeError("non_finite", f"`{what}` is not finite")
        return values


def decode_state(buf: bytes) -> State:
    """Parses and checks a state datagram: layout, then every number finite."""
    _, _, n, flags, seq, time_ns = _header(
        buf,
        STATE_MAGIC,
        lambda n, f: state_len(n, bool(f & STATE_HAS_TOKEN), bool(f & STATE_HAS_WRENCH)),
    )
    r = _Reader(buf, HEADER_BYTES)
    token = r.take(TOKEN_BYTES) if flags & STATE_HAS_TOKEN else None
    q = r.f64s(n, "q")
    dq = r.f64s(n, "dq")
    wrench = r.f64s(6, "wrench") if flags & STATE_HAS_WRENCH else None
    return State(seq=seq, time_ns=time_ns, q=q, dq=dq, token=token, wrench=wrench)


def decode_command(buf: bytes) -> Command:
    """Parses and checks a command datagram."""
    _, _, n, flags, seq_echo, tick = _header(
        buf, COMMAND_MAGIC, lambda n, f: command_len(n, bool(f & CMD_WRENCH))
    )
    r = _Reader(buf, HEADER_BYTES)
    c = Command(seq_echo=seq_echo, tick=tick, n=n, flags=flags, tau=[0.0] * n)
    if c.is_wrench:
        c.wrench = r.f64s(6, "wrench")
    else:
        c.tau = r.f64s(n, "tau")
    c.hand_wrench = r.f64s(6, "hand_wrench")
    c.tool_point_m = r.f64s(3, "tool_point_m")
    return c


def parse_token(token_hex: str) -> bytes:
    """The 32 bytes of a token given as its 64 hex digits (as `POST /api/v1/sessions`
    returns it)."""
    try:
        token = bytes.fromhex(token_hex)
    except ValueError:
        token = b""
    if len(token_hex) != 2 * TOKEN_BYTES or len(token) != TOKEN_BYTES:
        raise ValueError(f"a bridge token is {2 * TOKEN_BYTES} hex digits")
    return token


def parse_endpoint(endpoint: str) -> tuple:
    """(host, port) of `udp://HOST:PORT` or `HOST:PORT` (an IPv6 host in brackets)."""
    address = endpoint.removeprefix("udp://")
    host, sep, port = address.rpartition(":")
    if not sep or not port.isdigit():
        raise ValueError(f"endpoint `{endpoint}` is not udp://HOST:PORT")
    return host.strip("[]"), int(port)


class BridgeClient:
    """One client of one external-plant session, on an ephemeral local UDP port.

    As the Rust client: every state carries the token until the first command comes back.
    Unlike it, the socket is not connected: datagrams from other addresses than the server's
    are skipped, and an ICMP "port unreachable" (nothing listens there yet) shows as no
    command rather than an error."""

    def __init__(self, endpoint: str, token_hex: str):
        self.token = parse_token(token_hex)
        host, port = parse_endpoint(endpoint)
        family, _, _, _, address = socket.getaddrinfo(host, port, type=socket.SOCK_DGRAM)[0]
        self.server = address
        self.socket = socket.socket(family, socket.SOCK_DGRAM)
        self.socket.bind(("0.0.0.0", 0) if family == socket.AF_INET else ("::", 0))
        self.seq = 0
        self.epoch_ns = time.monotonic_ns()
        self.accepted = False  # a command came back: states no longer carry the token

    def close(self) -> None:
        self.socket.close()

    def __enter__(self) -> BridgeClient:
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def send_state(self, q, dq, wrench=None) -> int:
        """Sends one state (the next seq; the token until the server has answered) and
        returns its seq."""
        self.seq += 1
        datagram = encode_state(
            self.seq,
            time.monotonic_ns() - self.epoch_ns,
            q,
            dq,
            token=None if self.accepted else self.token,
            wrench=wrench,
        )
        self.socket.sendto(datagram, self.server)
        return self.seq

    def recv_command(self, timeout_s: float) -> Command:
        """The next valid command from the server within `timeout_s` (malformed datagrams
        are skipped); `timeout_s` = 0 only takes what has already arrived. Raises
        `TimeoutError` when none came."""
        deadline = time.monotonic() + timeout_s
        while True:
            left_s = deadline - time.monotonic()
            self.socket.settimeout(max(left_s, 0.0))
            try:
                datagram, sender = self.socket.recvfrom(MAX_COMMAND_BYTES + 1)
            except (BlockingIOError, TimeoutError):
                raise TimeoutError("no command") from None
            if sender[:2] != self.server[:2]:
                continue
            try:
                command = decode_command(datagram)
            except BridgeError:
                continue
            self.accepted = True
            return command

    def exchange(self, q, dq, wrench=None, timeout_s: float = 0.02) -> Command:
        """Sends a state and waits up to `timeout_s` for the command computed from it (older
        ones are skipped)."""
        seq = self.send_state(q, dq, wrench)
        deadline = time.monotonic() + timeout_s
        while True:
            command = self.recv_command(max(deadline - time.monotonic(), 0.0))
            if command.seq_echo >= seq:
                return command
