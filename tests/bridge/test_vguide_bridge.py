"""Tests of vguide_bridge.py against the layout of shared/src/bridge.rs (standard library
only): `python3 -m unittest discover -s tests/bridge -p 'test_*.py'` from the repo root."""

import json
import math
import os
import socket
import struct
import subprocess
import sys
import threading
import unittest

import vguide_bridge as vb

HERE = os.path.dirname(os.path.abspath(__file__))
TOKEN = bytes([0xAB] * vb.TOKEN_BYTES)
TOKEN_HEX = TOKEN.hex()


def golden_state() -> bytes:
    """The state the Rust unit tests encode (shared/src/bridge.rs, `state()`)."""
    return vb.encode_state(
        7, 123, [0.1, -0.2, 0.3, 0.4, 0.5, 0.6], [1.0] * 6, token=TOKEN,
        wrench=[1.0, 2.0, 3.0, 0.1, 0.2, 0.3],
    )


class StateTest(unittest.TestCase):
    def test_round_trips_for_6_and_7_joints_with_and_without_options(self):
        for n in (6, 7):
            q = [0.1 * i - 0.3 for i in range(n)]
            dq = [0.5 - 0.2 * i for i in range(n)]
            for token in (None, TOKEN):
                for wrench in (None, [1.0, -2.0, 3.0, 0.1, -0.2, 0.3]):
                    with self.subTest(n=n, token=token is not None, wrench=wrench is not None):
                        buf = vb.encode_state(42, 10**12, q, dq, token=token, wrench=wrench)
                        self.assertEqual(len(buf), vb.state_len(n, token is not None, wrench is not None))
                        s = vb.decode_state(buf)
                        self.assertEqual(
                            (s.seq, s.time_ns, s.n, s.q, s.dq, s.token, s.wrench),
                            (42, 10**12, n, q, dq, token, wrench),
                        )

    def test_golden_bytes(self):
        buf = golden_state()
        self.assertEqual(len(buf), 24 + 32 + 96 + 48)
        self.assertEqual(len(buf), 200)
        self.assertTrue(buf.startswith(b"VGBS\x01\x00\x06\x03" + struct.pack("<Q", 7)))
        self.assertEqual(buf[16:24], struct.pack("<Q", 123))
        self.assertEqual(buf[24:56], TOKEN)
        self.assertEqual(buf[56:64], struct.pack("<d", 0.1))
        self.assertEqual(buf[152:200], struct.pack("<6d", 1.0, 2.0, 3.0, 0.1, 0.2, 0.3))
        bare = vb.encode_state(8, 124, [0.0] * 7, [0.5] * 7)
        self.assertEqual(len(bare), 24 + 16 * 7)
        self.assertEqual(bare[:8], b"VGBS\x01\x00\x07\x00")

    def test_malformed_states_are_named(self):
        buf = golden_state()

        def patched(at: int, new: bytes) -> bytes:
            return buf[:at] + new + buf[at + len(new):]

        cases = [
            (buf[:10], "too_short", "datagram of 10 bytes is shorter than the 24-byte header"),
            (buf[:-1], "wrong_length", "datagram of 199 bytes; its header says 200"),
            (buf + b"\0", "wrong_length", "datagram of 201 bytes; its header says 200"),
            (patched(0, b"X"), "bad_magic", "bad magic [88, 71, 66, 83]"),
            (patched(4, b"\x02"), "unsupported_version", "protocol version 2, this side speaks 1"),
            (patched(6, b"\x08"), "bad_joint_count", "8 joints; 1..=7 are supported"),
            (patched(6, b"\x00"), "bad_joint_count", "0 joints; 1..=7 are supported"),
            (patched(7, b"\x01"), "wrong_length", "datagram of 200 bytes; its header says 168"),
            (patched(56, struct.pack("<d", math.nan)), "non_finite", "`q` is not finite"),
            (patched(104, struct.pack("<d", math.inf)), "non_finite", "`dq` is not finite"),
            (patched(192, struct.pack("<d", -math.inf)), "non_finite", "`wrench` is not finite"),
        ]
        for datagram, kind, message in cases:
            with self.subTest(message=message):
                with self.assertRaises(vb.BridgeError) as caught:
                    vb.decode_state(datagram)
                self.assertEqual((caught.exception.kind, str(caught.exception)), (kind, message))
                self.assertIsInstance(caught.exception, ValueError)
        with self.assertRaises(vb.BridgeError) as caught:
            vb.decode_command(buf)
        self.assertEqual(caught.exception.kind, "bad_magic", "a state is no command")

    def test_encoding_refuses_what_the_layout_cannot_carry(self):
        with self.assertRaises(ValueError):
            vb.encode_state(1, 0, [0.0] * 8, [0.0] * 8)
        with self.assertRaises(ValueError):
            vb.encode_state(1, 0, [0.0] * 6, [0.0] * 5)
        with self.assertRaises(ValueError):
            vb.encode_state(1, 0, [0.0] * 6, [0.0] * 6, token=b"short")


class CommandTest(unittest.TestCase):
    def test_round_trips_both_kinds_for_6_and_7_joints(self):
        for n in (6, 7):
            for flags in (vb.CMD_GUIDED, vb.CMD_WRENCH | vb.CMD_HOLD, vb.CMD_FAULT, 0):
                with self.subTest(n=n, flags=flags):
                    wrench_cmd = bool(flags & vb.CMD_WRENCH)
                    tau = [0.0] * n if wrench_cmd else [1.5 - 0.25 * i for i in range(n)]
                    wrench = [2.0, -1.0, 0.5, 0.1, 0.0, -0.3] if wrench_cmd else [0.0] * 6
                    buf = vb.encode_command(
                        9, 10, n, flags, tau=tau, wrench=wrench, hand_wrench=[-1.0] * 6,
                        tool_point_m=[0.4, 0.1, 0.3],
                    )
                    self.assertEqual(len(buf), vb.command_len(n, wrench_cmd))
                    c = vb.decode_command(buf)
                    self.assertEqual(c, vb.Command(9, 10, n, flags, tau, wrench, [-1.0] * 6, [0.4, 0.1, 0.3]))
                    self.assertEqual(
                        (c.guided, c.hold, c.fault, c.is_wrench),
                        (bool(flags & 1), bool(flags & 4), bool(flags & 2), wrench_cmd),
                    )

    def test_lengths_and_header(self):
        buf = vb.encode_command(3, 4, 6, 0, tau=[0.0] * 6)
        self.assertEqual(len(buf), 24 + 48 + 72)
        self.assertEqual(buf[:8], b"VGBC\x01\x00\x06\x00")
        self.assertEqual(buf[8:24], struct.pack("<QQ", 3, 4))
        self.assertEqual(len(vb.encode_command(3, 4, 7, vb.CMD_WRENCH, wrench=[0.0] * 6)), 24 + 48 + 72)
        self.assertEqual(len(vb.encode_command(3, 4, 7, 0, tau=[0.0] * 7)), 24 + 56 + 72)
        self.assertEqual(vb.MAX_COMMAND_BYTES, 24 + 56 + 72)
        self.assertEqual(vb.MAX_STATE_BYTES, 24 + 32 + 112 + 48)

    def test_malformed_commands_are_named(self):
        buf = vb.encode_command(9, 10, 7, vb.CMD_GUIDED, tau=[1.0] * 7)  # 152 bytes

        def patched(at: int, new: bytes) -> bytes:
            return buf[:at] + new + buf[at + len(new):]

        cases = [
            (b"", "too_short", "datagram of 0 bytes is shorter than the 24-byte header"),
            (patched(3, b"S"), "bad_magic", "bad magic [86, 71, 66, 83]"),
            (patched(4, b"\x00\x01"), "unsupported_version", "protocol version 256, this side speaks 1"),
            (patched(6, b"\x09"), "bad_joint_count", "9 joints; 1..=7 are supported"),
            (patched(6, b"\x06"), "wrong_length", "datagram of 152 bytes; its header says 144"),
            (patched(7, bytes([vb.CMD_WRENCH])), "wrong_length", "datagram of 152 bytes; its header says 144"),
            (patched(24, struct.pack("<d", math.nan)), "non_finite", "`tau` is not finite"),
            (patched(80, struct.pack("<d", math.nan)), "non_finite", "`hand_wrench` is not finite"),
            (patched(128, struct.pack("<d", math.inf)), "non_finite", "`tool_point_m` is not finite"),
        ]
        wrench_cmd = vb.encode_command(1, 1, 6, vb.CMD_WRENCH, wrench=[0.0] * 6)
        cases.append((wrench_cmd[:24] + struct.pack("<d", math.nan) + wrench_cmd[32:], "non_finite",
                      "`wrench` is not finite"))
        for datagram, kind, message in cases:
            with self.subTest(message=message):
                with self.assertRaises(vb.BridgeError) as caught:
                    vb.decode_command(datagram)
                self.assertEqual((caught.exception.kind, str(caught.exception)), (kind, message))


class TokenAndEndpointTest(unittest.TestCase):
    def test_tokens_parse_from_64_hex_digits(self):
        t = vb.parse_token("00ff" * 16)
        self.assertEqual((t[0], t[1], len(t)), (0x00, 0xFF, 32))
        for bad in ("00ff", "zz" * 32, " " + "0" * 63):
            with self.assertRaises(ValueError):
                vb.parse_token(bad)

    def test_endpoints_with_and_without_scheme(self):
        self.assertEqual(vb.parse_endpoint("udp://127.0.0.1:40000"), ("127.0.0.1", 40000))
        self.assertEqual(vb.parse_endpoint("127.0.0.1:40001"), ("127.0.0.1", 40001))
        self.assertEqual(vb.parse_endpoint("udp://[::1]:40002"), ("::1", 40002))
        with self.assertRaises(ValueError):
            vb.parse_endpoint("udp://127.0.0.1")


class FakeServer:
    """A loopback stand-in for vguide's bridge socket: answers each state with a
    joint-torque command echoing its seq (after a garbage datagram and a stale command,
    which the client must skip), and records the states it got."""

    def __init__(self):
        self.socket = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.socket.bind(("127.0.0.1", 0))
        self.states = []
        self.answer = True
        self.thread = threading.Thread(target=self.serve, daemon=True)
        self.thread.start()

    @property
    def endpoint(self) -> str:
        return "udp://127.0.0.1:%d" % self.socket.getsockname()[1]

    def serve(self):
        tick = 0
        while True:
            datagram, client = self.socket.recvfrom(vb.MAX_STATE_BYTES)
            if datagram == b"stop":
                return
            state = vb.decode_state(datagram)
            self.states.append(state)
            if not self.answer:
                continue
            tick += 1
            self.socket.sendto(b"garbage", client)
            self.socket.sendto(vb.encode_command(state.seq - 1, tick, state.n, 0, tau=[9.0] * state.n), client)
            self.socket.sendto(
                vb.encode_command(state.seq, tick, state.n, vb.CMD_GUIDED, tau=[-q for q in state.q]), client
            )

    def close(self):
        with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as stopper:
            stopper.sendto(b"stop", self.socket.getsockname())
        self.thread.join()
        self.socket.close()


class ClientTest(unittest.TestCase):
    def setUp(self):
        self.server = FakeServer()
        self.addCleanup(self.server.close)

    def test_exchange_sends_the_token_until_answered_and_skips_what_is_not_its_command(self):
        with vb.BridgeClient(self.server.endpoint, TOKEN_HEX) as client:
            for i in range(3):
                c = client.exchange([0.1 * i] * 6, [0.0] * 6, wrench=[0.0] * 6, timeout_s=1.0)
                self.assertEqual((c.seq_echo, c.guided, c.tau), (i + 1, True, [-0.1 * i] * 6))
        self.assertEqual([s.seq for s in self.server.states], [1, 2, 3])
        self.assertEqual([s.token for s in self.server.states], [TOKEN, None, None])
        self.assertEqual(self.server.states[0].wrench, [0.0] * 6)

    def test_no_answer_is_a_timeout_and_the_token_goes_on(self):
        self.server.answer = False
        with vb.BridgeClient(self.server.endpoint.removeprefix("udp://"), TOKEN_HEX) as client:
            for _ in range(2):
                with self.assertRaises(TimeoutError):
                    client.exchange([0.0] * 7, [0.0] * 7, timeout_s=0.05)
            with self.assertRaises(TimeoutError):
                client.recv_command(0.0)
        self.assertEqual([s.token for s in self.server.states], [TOKEN, TOKEN])

    def test_recv_command_drains_without_waiting(self):
        with vb.BridgeClient(self.server.endpoint, TOKEN_HEX) as client:
            seq = client.send_state([0.2] * 6, [0.0] * 6)
            first = client.recv_command(1.0)  # the stale one: recv_command does not filter
            self.assertEqual(first.seq_echo, seq - 1)
            newest = client.recv_command(1.0)
            self.assertEqual(newest.seq_echo, seq)
            with self.assertRaises(TimeoutError):
                client.recv_command(0.0)


class ExampleLoopTest(unittest.TestCase):
    def test_the_example_loop_follows_the_commands_and_prints_one_json_line(self):
        server = FakeServer()  # commands tau = -q: a spring pulling every joint to 0
        self.addCleanup(server.close)
        out = subprocess.run(
            [sys.executable, os.path.join(HERE, "example_loop.py"), "--endpoint", server.endpoint,
             "--token", TOKEN_HEX, "--joints", "7", "--steps", "50", "--q0", *["0.5"] * 7],
            capture_output=True, text=True, timeout=30, check=True,
        ).stdout
        report = json.loads(out)
        self.assertEqual(out.count("\n"), 1)
        self.assertEqual(
            (report["steps"], report["commands"], report["timeouts"], report["last_tick"], report["hold"]),
            (50, 50, 0, 50, False),
        )
        self.assertTrue(all(0.0 < q < 0.5 for q in report["q"]), report["q"])
        self.assertEqual(len(server.states), 50)


if __name__ == "__main__":
    unittest.main()
