"""Real-time hardware in the loop (issue 7): protocol, paced server, external controller.

* the loop closed through real sockets by two processes (``dynmass hil serve`` and
  ``dynmass hil control``) tracks the reference as the offline simulation of the same
  plant and controller does (and, without drive misses, reproduces it block by block);
* faults -- dropped, duplicated, reordered, late, out-of-window, malformed and foreign
  datagrams -- are counted and answered as documented, by a scripted client in the test
  process; a vanished controller is detected within the timeout; the server never
  raises or hangs (every loop below is bounded in count and time);
* the run log is complete: re-running a fresh ``Rig`` over the logged drive reproduces
  the logged responses.

Traffic is on 127.0.0.1 only.  Blocks are 5-10 ms so that a loaded 2-core machine keeps
up; the 1 ms / 10 kHz figures are measured by ``dynmass hil serve`` (docs/realtime.md).
"""

from __future__ import annotations

import dataclasses
import json
import math
import os
import random
import re
import select
import socket
import struct
import subprocess
import sys
import threading
import time
from pathlib import Path

import numpy as np
import pytest
import xarray as xr

from dynmass import timedomain as td
from dynmass.errors import InputTypeError, LabelError, PhysicsError, ShapeError
from dynmass.examples.setups import example_plant, example_setup, example_shaker
from dynmass.timedomain import protocol as P
from dynmass.timedomain import realtime as rt

ROOT = Path(__file__).resolve().parents[1]
PY = sys.executable
CHANNELS = ["C1", "C2", "C3", "C4", "My", "201-Tz", "Fz", "202-Tz"]


# ---------------------------------------------------------------------- helpers
@pytest.fixture(scope="module")
def plant12():
    return example_plant(n_modes=12)


@pytest.fixture(scope="module")
def shaker():
    return example_shaker()


def start_server(server: rt.HilServer) -> threading.Thread:
    th = threading.Thread(target=server.run, daemon=True)
    th.start()
    return th


def join(th: threading.Thread, server: rt.HilServer, timeout: float = 15.0) -> rt.HilResult:
    th.join(timeout)
    assert not th.is_alive(), "the server hangs"
    assert server.result is not None
    return server.result


class Scripted:
    """A hand-driven controller: raw datagrams, full control over seq / block / timing."""

    def __init__(self, address, lead: int, n: int, fs: float, spare: int = 0) -> None:
        self.addr, self.lead, self.n, self.fs, self.spare = address, lead, n, fs, spare
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.bind(("127.0.0.1", 0))
        self.seq = 0

    def close(self) -> None:
        self.sock.close()

    def raw(self, data: bytes) -> None:
        self.sock.sendto(data, self.addr)

    def next_seq(self) -> int:
        self.seq += 1
        return self.seq - 1

    def samples(self, block: int, amp: float = 0.05, f: float = 25.0) -> np.ndarray:
        k = block * self.n + np.arange(self.n * (1 + self.spare))
        return amp * np.sin(2 * np.pi * f * k / self.fs)

    def drive(self, block: int, amp: float = 0.05, t_echo: float = 0.0, seq: int | None = None) -> bytes:
        s = self.next_seq() if seq is None else seq
        return P.encode_samples(P.DRIVE, s, block, self.samples(block, amp), time.perf_counter(), t_echo)

    def recv(self, timeout: float):
        r, _, _ = select.select([self.sock], [], [], timeout)
        if not r:
            return None
        return P.decode(self.sock.recvfrom(70000)[0])

    def handshake(self, info: dict, expect: int = P.CONFIG) -> P.Packet:
        """Send a HELLO every 0.2 s until a packet of type ``expect`` comes (as the protocol asks)."""
        for _ in range(50):
            self.raw(P.encode_info(P.HELLO, self.next_seq(), info))
            p = self.recv(0.2)
            if p is not None and p.type == expect:
                return p
        raise AssertionError(f"no packet of type {expect} after 50 HELLOs")

    def hello(self, duration: float) -> dict:
        return self.handshake({"client": "scripted", "duration": duration}).info


def cli(*args: str) -> list[str]:
    return [PY, "-m", "dynmass.cli", "hil", *args]


def wait_file(path: Path, timeout: float = 30.0) -> None:
    t_end = time.monotonic() + timeout
    while not path.exists():
        assert time.monotonic() < t_end, f"{path} not written"
        time.sleep(0.05)


# -------------------------------------------------------------------- protocol
def test_protocol_layout_is_little_endian_and_documented():
    raw = P.encode_samples(P.RESPONSE, 0x01020304, 7, np.arange(6.0).reshape(2, 3), 1.25, 0.5)
    assert P.HEADER.size == 36 and len(raw) == 36 + 6 * 4
    assert raw[:4] == b"DMHL" and raw[4] == 1 and raw[5] == P.RESPONSE
    assert raw[8:12] == bytes([4, 3, 2, 1])  # seq little-endian
    assert struct.unpack_from("<I", raw, 12)[0] == 7
    assert struct.unpack_from("<HH", raw, 16) == (2, 3)
    assert struct.unpack_from("<dd", raw, 20) == (1.25, 0.5)
    assert struct.unpack_from("<6f", raw, 36) == (0.0, 1.0, 2.0, 3.0, 4.0, 5.0)  # channel-major
    p = P.decode(raw)
    assert (p.type, p.seq, p.block, p.n_channels, p.n_samples, p.t_send, p.t_echo) == (P.RESPONSE, 0x01020304, 7, 2, 3,
                                                                                       1.25, 0.5)
    np.testing.assert_array_equal(p.data, np.arange(6.0).reshape(2, 3))
    x = np.array([[1 / 3, 2 / 3]])
    p64 = P.decode(P.encode_samples(P.DRIVE, 1, 2, x, float64=True))
    assert p64.flags == P.FLAG_FLOAT64 and p64.data[0, 0] == 1 / 3  # exact in float64
    assert abs(P.decode(P.encode_samples(P.DRIVE, 1, 2, x)).data[0, 0] - 1 / 3) < 1e-7
    info = P.decode(P.encode_info(P.BYE, 3, {"status": "completed"}, 2.0))
    assert info.type == P.BYE and info.info == {"status": "completed"} and info.data is None
    # the example client uses the same header
    src = (ROOT / "examples" / "hil_client.py").read_text()
    assert 'struct.Struct("<4sBBHIIHHdd")' in src and P.HEADER.format == "<4sBBHIIHHdd"


def malformed_datagrams() -> list[bytes]:
    """One datagram per rule of the protocol, each breaking it."""
    rng = random.Random(7)
    good = P.encode_samples(P.DRIVE, 99, 5, np.zeros((1, 20)))
    head = bytearray(good)
    out = [bytes(rng.getrandbits(8) for _ in range(rng.randint(1, 200))) for _ in range(4)]  # random bytes
    out.append(b"")  # empty
    out.append(good[:20])  # shorter than the header
    out.append(good[:-4])  # payload one sample short (wrong size)
    out.append(good + b"\0\0\0\0")  # one sample too many
    bad = bytearray(head)
    bad[:4] = b"XXXX"
    out.append(bytes(bad))  # magic
    bad = bytearray(head)
    bad[4] = 9
    out.append(bytes(bad))  # version
    bad = bytearray(head)
    bad[5] = 42
    out.append(bytes(bad))  # type
    bad = bytearray(head)
    bad[6] = 0x80
    out.append(bytes(bad))  # unknown flag bit
    nan = bytearray(head)
    struct.pack_into("<f", nan, 40, float("nan"))
    out.append(bytes(nan))  # NaN payload
    out.append(P.HEADER.pack(P.MAGIC, 1, P.HELLO, 0, 1, 0, 0, 0, 0.0, 0.0) + b"{not json")  # JSON
    out.append(P.HEADER.pack(P.MAGIC, 1, P.HELLO, 0, 1, 0, 0, 0, 0.0, 0.0) + b"[1, 2]")  # not an object
    out.append(P.HEADER.pack(P.MAGIC, 1, P.DRIVE, 0, 1, 3, 0, 20, 0.0, 0.0))  # zero channels
    return out


def test_protocol_rejects_every_malformed_datagram():
    for raw in malformed_datagrams():
        with pytest.raises(P.ProtocolError):
            P.decode(raw)
    with pytest.raises(P.ProtocolError, match="NaN"):
        P.encode_samples(P.DRIVE, 0, 0, [[np.nan]])
    with pytest.raises(P.ProtocolError, match="kind"):
        P.encode_samples(P.HELLO, 0, 0, [[1.0]])
    with pytest.raises(P.ProtocolError, match="fit"):
        P.encode_samples(P.RESPONSE, 0, 0, np.zeros((2, 9000)))
    with pytest.raises(P.ProtocolError, match="seq"):
        P.encode_samples(P.DRIVE, -1, 0, [[1.0]])
    with pytest.raises(P.ProtocolError, match="kind"):
        P.encode_info(P.DRIVE, 0, {})
    with pytest.raises(P.ProtocolError, match="dict"):
        P.encode_info(P.BYE, 0, [1])  # type: ignore[arg-type]
    assert issubclass(P.ProtocolError, ValueError)


# ------------------------------------------------------------------ bad input
def test_bad_input_is_named(plant12, shaker):
    ctrl = example_setup(20.0, 22.0, n_modes=12, limits=False)[2]
    with pytest.raises(InputTypeError, match="on_miss"):
        rt.HilServer(plant12, shaker, 2000.0, 20, on_miss="repeat")
    with pytest.raises(InputTypeError, match="block"):
        rt.HilServer(plant12, shaker, 2000.0, 0)
    with pytest.raises(PhysicsError, match="latency"):
        rt.HilServer(plant12, shaker, 2000.0, 20, latency=-1.0)
    with pytest.raises(PhysicsError, match="timeout"):
        rt.HilServer(plant12, shaker, 2000.0, 20, timeout=0.0)
    with pytest.raises(LabelError, match="channels"):
        rt.HilServer(plant12, shaker, 2000.0, 20, ["C1", "nope"])
    with pytest.raises(ShapeError, match="datagram"):
        rt.HilServer(plant12, shaker, 2000.0, 4000)  # 32 channels x 4000 samples
    with pytest.raises(InputTypeError, match="gain"):
        rt.HilController(ctrl, ("127.0.0.1", 9))
    with pytest.raises(InputTypeError, match="lead"):
        rt.HilController(ctrl, ("127.0.0.1", 9), gain=1.0, lead=0)
    with pytest.raises(PhysicsError, match="spare"):
        rt.HilController(ctrl, ("127.0.0.1", 9), gain=1.0, spare=rt.MAX_SPARE + 1)
    with pytest.raises(InputTypeError, match="address"):
        rt.HilController(ctrl, "localhost", gain=1.0)
    with pytest.raises(InputTypeError, match="controller"):
        rt.pretest_gain(plant12, shaker, object())  # type: ignore[arg-type]
    with pytest.raises(InputTypeError, match="controller"):
        rt.HilController(object(), ("127.0.0.1", 9), gain=1.0)  # type: ignore[arg-type]


def test_latency_stats_and_pretest_gain(plant12, shaker):
    s = rt.latency_stats([3.0, 1.0, 2.0, np.inf, np.nan])
    assert (s["n"], s["p50"], s["max"], s["mean"]) == (3.0, 2.0, 3.0, 2.0)
    assert math.isnan(rt.latency_stats([])["p99"])
    _, _, ctrl = example_setup(20.0, 22.0, n_modes=12, limits=False)
    # the offline pre-test: |combined control FRF| per volt at f_start, from the Rig
    rig = td.Rig(plant12, shaker, 2000.0, 20)
    h = rig.frequency_response([20.0], list(ctrl.control))[0]
    assert rt.pretest_gain(plant12, shaker, ctrl) == pytest.approx(float(np.mean(np.abs(h))), rel=1e-12)


# ------------------------------------------------------------ faults (server)
def test_faults_are_counted_and_answered_as_documented(plant12, shaker):
    fs, n, lead = 2000.0, 20, 8  # 10 ms blocks, 80 ms round-trip budget
    nb = 150
    server = rt.HilServer(plant12, shaker, fs, n, ["C1", "Fz"], wait=10.0, timeout=0.5, window=32, spin=0.0)
    th = start_server(server)
    cl = Scripted(server.address, lead, n, fs)
    intruder = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    intruder.bind(("127.0.0.1", 0))
    try:
        bad = malformed_datagrams()
        for raw in bad[:6]:  # before the HELLO: still malformed (not foreign)
            cl.raw(raw)
        cfg = cl.hello(nb * n / fs)
        assert cfg["fs"] == fs and cfg["block"] == n and cfg["channels"] == ["C1", "Fz"] and cfg["n_blocks"] == nb
        assert cfg["units"] == ["m/s^2", "N"] and cfg["dtype"] == "float32"
        for raw in bad[6:]:
            cl.raw(raw)
        cl.raw(P.encode_samples(P.DRIVE, cl.next_seq(), 3, np.zeros((1, 7))))  # wrong block size: malformed
        cl.raw(P.encode_samples(P.RESPONSE, cl.next_seq(), 3, np.zeros((1, n))))  # a RESPONSE to the server
        intruder.sendto(P.encode_samples(P.DRIVE, 0, 1, np.zeros((1, n))), server.address)  # foreign
        intruder.sendto(P.encode_info(P.HELLO, 1, {}), server.address)  # foreign HELLO: BYE busy
        r, _, _ = select.select([intruder], [], [], 5.0)
        assert r and P.decode(intruder.recvfrom(70000)[0]).info["status"] == "busy"
        n_malformed = len(bad) + 1
        for b in range(lead + 1):  # pre-roll
            cl.raw(cl.drive(b))
        sent: dict[int, np.ndarray] = {b: cl.samples(b) for b in range(lead + 1)}
        dropped = {20, 21}
        got = set()
        for _ in range(10 * nb):  # bounded
            p = cl.recv(5.0)
            assert p is not None, "server silent"
            if p.type == P.BYE:
                break
            if p.type == P.CONFIG:  # the answer to a HELLO repeated while the server was slow (the protocol's rule)
                continue
            assert p.type == P.RESPONSE and p.data.shape == (2, n)
            got.add(p.block)
            b = p.block + 1 + lead  # the drive this response asks for
            if b >= nb:
                continue
            if b in dropped:
                continue
            if b == 30:  # duplicate: the second copy (other samples) is dropped, the first is played
                cl.raw(cl.drive(30, t_echo=p.t_send))
                cl.raw(cl.drive(30, amp=0.5, t_echo=p.t_send))
            elif b == 40:  # reordered by the network: 41 (later seq) arrives before 40
                d40, d41 = cl.drive(40, t_echo=p.t_send), cl.drive(41, t_echo=p.t_send)
                cl.raw(d41)
                cl.raw(d40)
                sent[41] = cl.samples(41)
            elif b == 41:
                continue
            else:
                raw = cl.drive(b, t_echo=p.t_send)
                cl.raw(raw)
                if b == 50:
                    cl.raw(raw)  # the very same datagram again (seq seen): duplicate
            sent[b] = cl.samples(b)
            if p.block == 60:
                cl.raw(cl.drive(55))  # block 55 already came (in time or, under load, late): duplicate
                cl.raw(cl.drive(20))  # the dropped block 20 arriving long after its tick: late
                cl.raw(cl.drive(p.block + 60))  # beyond the 32-block window: out of window
        cl.raw(P.encode_info(P.BYE, cl.next_seq(), {"status": "completed"}))
    finally:
        res = join(th, server)
        cl.close()
        intruder.close()
        server.close()
    c = res.counts
    assert res.status == "completed" and res.exit_code == 0 and res.n_blocks == nb
    assert got == set(range(nb))  # every response was sent
    assert c["malformed"] == n_malformed, res.last_error
    assert c["foreign"] == 2 and c["unexpected"] == 1
    assert c["duplicate"] == 3 and c["reordered"] == 1 and c["out_of_window"] == 1
    missed = set(np.flatnonzero(res.columns["drive_miss"]).tolist())
    assert dropped <= missed
    # every other miss is a drive that came too late (load): it is counted as late too
    assert c["late"] == 1 + len(missed - dropped) and c["drive_misses"] == len(missed)
    # played drive: as sent (float32) where received, the documented substitute where missed
    for b in range(nb):
        if b in missed:
            continue
        np.testing.assert_allclose(res.drive[b], sent[b], atol=1e-7)
    if 19 not in missed:
        last = res.drive[19, -1]
        np.testing.assert_allclose(res.drive[20], last * (1 - np.arange(1, n + 1) / n), atol=1e-12)
    np.testing.assert_array_equal(res.drive[21], 0.0)
    assert res.columns["substitute"][20] == 2 and res.columns["drive_seq"][21] == -1
    answered = (np.arange(nb) > lead) & (res.columns["drive_miss"] == 0)
    assert np.isnan(res.columns["rtt"][20]) and np.isfinite(res.columns["rtt"][answered]).all()
    assert np.isnan(res.columns["rtt"][: lead + 1]).all()  # the pre-roll answers no response
    # the log is the run: a fresh Rig over the logged drive gives the logged responses
    rig = td.Rig(plant12, shaker, fs, n)
    idx = rig.indices(["C1", "Fz"])
    y = np.array([rig.advance(u, idx) for u in res.drive])
    np.testing.assert_allclose(res.response, y, rtol=1e-12, atol=1e-12 * np.abs(y).max())


@pytest.mark.parametrize("on_miss", ["zero", "hold"])
def test_vanished_controller_is_detected_within_the_timeout(plant12, shaker, on_miss):
    fs, n = 2000.0, 20
    timeout = 0.1  # 10 blocks
    server = rt.HilServer(plant12, shaker, fs, n, ["C1"], wait=10.0, timeout=timeout, on_miss=on_miss, spin=0.0)
    th = start_server(server)
    cl = Scripted(server.address, 1, n, fs)
    try:
        cl.hello(10.0)
        for b in range(12):  # 12 blocks, then silence (no BYE)
            cl.raw(cl.drive(b))
        t_sent = time.perf_counter()
    finally:
        res = join(th, server, 10.0)
        t_end = time.perf_counter()
        cl.close()
        server.close()
    assert res.status == "controller_lost" and res.exit_code == 3
    k = server.timeout_blocks
    assert k == 10 and res.n_blocks == 12 + k and res.counts["drive_misses"] == k
    # detected after exactly `timeout` of missing blocks, in simulated and in wall time
    assert res.t_final == pytest.approx((12 + k) * n / fs, abs=0.05)
    assert t_end - t_sent < 12 * n / fs + timeout + 2.0
    # ramped down: the drive ends at zero
    assert abs(res.drive[-1, -1]) < 1e-15
    if on_miss == "zero":
        np.testing.assert_array_equal(res.drive[13:], 0.0)
    else:  # the last block repeated, faded linearly over the timeout
        env0 = 1 - np.arange(1, n + 1) / n / k
        np.testing.assert_allclose(res.drive[12], res.drive[11] * env0, atol=1e-12)
        peaks = np.abs(res.drive[11:]).max(axis=1)
        assert np.all(np.diff(peaks) < 0)


def test_continuation_bridges_missing_drives(plant12, shaker):
    fs, n, spare = 2000.0, 20, 3
    server = rt.HilServer(plant12, shaker, fs, n, ["C1"], wait=10.0, timeout=0.5, spin=0.0)
    th = start_server(server)
    cl = Scripted(server.address, 3, n, fs, spare=spare)
    nb = 30
    try:
        cl.hello(nb * n / fs)
        for b in range(4):
            cl.raw(cl.drive(b))
        for _ in range(10 * nb):
            p = cl.recv(5.0)
            assert p is not None
            if p.type == P.BYE:
                break
            b = p.block + 4
            if b < nb and b not in (10, 11):  # 10 and 11 bridged by the continuation of 9
                cl.raw(cl.drive(b, t_echo=p.t_send))
    finally:
        res = join(th, server)
        cl.close()
        server.close()
    assert res.status == "completed"
    missed = set(np.flatnonzero(res.columns["drive_miss"]).tolist())
    assert {10, 11} <= missed and res.counts["bridged"] >= 2
    assert res.columns["substitute"][10] == 1 and res.columns["substitute"][11] == 1
    ref = 0.05 * np.sin(2 * np.pi * 25.0 * np.arange(10 * n, 12 * n) / fs)  # the sine carried on seamlessly
    np.testing.assert_allclose(res.drive[10:12].ravel(), ref, atol=1e-7)


def test_no_controller_and_busy_server(plant12, shaker):
    server = rt.HilServer(plant12, shaker, 2000.0, 20, ["C1"], wait=0.3)
    t = time.perf_counter()
    res = server.run()
    server.close()
    assert res.status == "no_controller" and res.exit_code == 4 and res.n_blocks == 0
    assert time.perf_counter() - t < 3.0
    assert "HIL run: no_controller" in res.report()
    # ... and a controller with no server: refused handshake or silence
    ctrl = example_setup(20.0, 22.0, n_modes=12, limits=False)[2]
    silent = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    silent.bind(("127.0.0.1", 0))
    try:
        t = time.perf_counter()
        cres = rt.HilController(ctrl, silent.getsockname(), gain=1.0, connect_timeout=0.5).run()
        assert cres.status == "no_server" and cres.exit_code == 4 and time.perf_counter() - t < 3.0
        hellos = 0
        for _ in range(20):
            r, _, _ = select.select([silent], [], [], 0)
            if not r:
                break
            assert P.decode(silent.recvfrom(70000)[0]).type == P.HELLO
            hellos += 1
        assert 2 <= hellos <= 4  # HELLO repeated every 0.2 s
    finally:
        silent.close()
    # a busy server refuses a second controller
    server = rt.HilServer(plant12, shaker, 2000.0, 20, ["C1"], wait=5.0)
    th = start_server(server)
    first = Scripted(server.address, 1, 20, 2000.0)
    try:
        first.hello(0.1)
        cres = rt.HilController(ctrl, server.address, gain=1.0, connect_timeout=5.0).run()
        assert cres.status == "rejected" and "busy" in cres.reason and cres.exit_code == 4
        first.raw(P.encode_info(P.BYE, first.next_seq(), {"status": "aborted"}))
    finally:
        res = join(th, server)
        first.close()
        server.close()
    assert res.status == "controller_stopped" and res.counts["foreign"] >= 1


def test_open_ended_run_stops_at_max_duration(plant12, shaker):
    """A HELLO without a duration: the server runs until --max-duration (status duration, exit 6)."""
    fs, n = 2000.0, 20
    server = rt.HilServer(plant12, shaker, fs, n, ["C1"], wait=10.0, max_duration=0.2, spin=0.0)
    th = start_server(server)
    cl = Scripted(server.address, 1, n, fs)
    try:
        p = cl.handshake({"client": "open-ended"})
        assert p.info["n_blocks"] == 20
        for b in range(20):
            cl.raw(cl.drive(b))
        byes = []
        for _ in range(100):
            p = cl.recv(3.0)
            assert p is not None
            if p.type == P.BYE:
                byes.append(p.info)
                break
    finally:
        res = join(th, server)
        cl.close()
        server.close()
    assert res.status == "duration" and res.exit_code == 6 and res.n_blocks == 20
    assert byes and byes[0]["status"] == "duration" and byes[0]["blocks"] == 20
    assert res.counts["drive_misses"] == 0


# --------------------------------------------------------- faults (controller)
def test_controller_fills_lost_responses_and_detects_a_vanished_server(plant12, shaker):
    """The test is the server: RESPONSEs with a gap, a duplicate, a reordered pair and junk."""
    fs, n = 2000.0, 20
    ctrl = example_setup(20.0, 30.0, rate=20.0, n_modes=12, limits=False)[2].replace(delay=2)  # 175 blocks
    srv = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    srv.bind(("127.0.0.1", 0))
    client = rt.HilController(ctrl, srv.getsockname(), gain=rt.pretest_gain(plant12, shaker, ctrl), lead=2,
                              timeout=0.3, connect_timeout=5.0, spare=0)
    th = threading.Thread(target=client.run, daemon=True)
    th.start()
    rig = td.Rig(plant12, shaker, fs, n)
    idx = rig.indices(ctrl.channels)
    drives: dict[int, np.ndarray] = {}
    try:
        r, _, _ = select.select([srv], [], [], 5.0)
        assert r
        hello, addr = srv.recvfrom(70000)
        info = P.decode(hello).info
        assert info["client"] and info["duration"] == pytest.approx(ctrl.sweep.duration)
        cfg = {"fs": fs, "block": n, "channels": [td.channel_name(c) for c in ctrl.channels], "n_blocks": 400}
        srv.sendto(P.encode_info(P.CONFIG, 0, cfg), addr)
        seq = 1
        sent_blocks = 0
        for k in range(40):  # bounded: 40 blocks, as fast as the controller answers
            for _ in range(50):
                if k in drives:
                    break
                r, _, _ = select.select([srv], [], [], 2.0)
                assert r, f"no drive for block {k}"
                p = P.decode(srv.recvfrom(70000)[0])
                if p.type == P.DRIVE:
                    drives[p.block] = p.data[0]
            y = rig.advance(drives[k], idx)
            raw = P.encode_samples(P.RESPONSE, seq, k, y, time.perf_counter())
            seq += 1
            if k in (10, 11):  # lost
                continue
            if k == 20:  # reordered: 21 before 20 -> 20 is stale
                held = raw
                continue
            srv.sendto(raw, addr)
            if k == 21:
                srv.sendto(held, addr)
            if k == 25:
                srv.sendto(raw, addr)  # duplicate
                srv.sendto(b"\x00" * 50, addr)  # junk
                srv.sendto(P.encode_samples(P.RESPONSE, 0, 26, np.zeros((2, n))), addr)  # wrong channel count
            sent_blocks += 1
        t_silent = time.perf_counter()  # then the server vanishes
        th.join(5.0)
        t_done = time.perf_counter()
    finally:
        srv.close()
    assert not th.is_alive()
    res = client.result
    assert res.status == "server_lost" and res.exit_code == 3
    assert t_done - t_silent < 0.3 + 1.5
    assert res.counts["lost"] == 3  # 10, 11 and 20 (arrived after 21)
    assert res.counts["stale"] == 2  # late 20 and the duplicate of 25
    assert res.counts["malformed"] == 2
    assert res.filled[[10, 11, 20]].all() and res.filled.sum() == 3
    assert res.n_updates == 40
    # the controller kept driving through the gaps: response 39 was answered by drive 39 + 1 + lead
    assert np.isfinite(res.sent_amplitude[: 40 + 2 + 1]).all() and np.isnan(res.sent_amplitude[43:]).all()


# ------------------------------------------------------- end to end (processes)
def test_serve_and_control_processes_track_like_the_offline_simulation(tmp_path):
    """`dynmass hil serve` + `dynmass hil control` on loopback vs `td.simulate` of the same set-up."""
    fs, block, delay, lead, comp = 5000.0, 25, 3, 3, 0.1
    f1, f2, rate = 17.0, 27.0, 20.0  # 2 s, no resonance in the band (modes at 14.6 and 29.9 Hz)
    port_file, log, clog = tmp_path / "port", tmp_path / "hil.nc", tmp_path / "ctrl.nc"
    env = {**os.environ, "PYTHONUNBUFFERED": "1"}
    for _ in range(3):  # a run in which a drive had to be substituted (a loaded machine) is repeated
        port_file.unlink(missing_ok=True)
        serve = subprocess.Popen(cli("serve", "--fs", str(fs), "--block", str(block), "--port-file", str(port_file),
                                     "--log", str(log), "--wait", "60", "--timeout", "2", "--json"),
                                 stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env, cwd=tmp_path)
        try:
            control = subprocess.run(cli("control", "--port-file", str(port_file), "--fmin", str(f1), "--fmax",
                                         str(f2), "--rate", str(rate), "--compression", str(comp), "--delay",
                                         str(delay), "--lead", str(lead), "--spare", "40", "--timeout", "5", "--log",
                                         str(clog)),
                                     capture_output=True, text=True, timeout=90, env=env, cwd=tmp_path)
            out, err = serve.communicate(timeout=60)
        finally:
            if serve.poll() is None:
                serve.kill()
                serve.communicate()
        if serve.returncode or control.returncode or not log.exists():
            break
        with xr.open_dataset(log, engine="h5netcdf") as d:
            if not (d.substitute.values == 2).any():
                break
    assert control.returncode == 0, control.stdout + control.stderr + out + err
    assert serve.returncode == 0, out + err + control.stdout
    assert "listening on 127.0.0.1:" in out and "real-time factor" in out and "round-trip latency" in out
    assert "deadline misses" in out and "p99" in out
    # the offline simulation of the same plant and controller
    plant, shaker, ctrl = example_setup(f1, f2, rate)
    ctrl = ctrl.replace(update=block / fs, delay=delay, compression=comp)
    off = td.simulate(plant, shaker, ctrl, fs, progress=False)
    ds = xr.load_dataset(log, engine="h5netcdf")
    cds = xr.load_dataset(clog, engine="h5netcdf")
    nb = off.updates["control"].size
    # the log is complete: every block, every sample, the times and the counters
    assert dict(ds.sizes) == {"block": nb, "channel": len(CHANNELS), "sample": block}
    assert list(ds.channel.values) == CHANNELS and ds.attrs["status"] == "completed"
    assert np.isfinite(ds.drive.values).all() and np.isfinite(ds.response.values).all()
    for v in ("deadline", "tick_time", "done_time", "response_ready", "response_sent"):
        assert np.isfinite(ds[v].values).all(), v
    ok = ds.drive_miss.values == 0
    assert np.isfinite(ds.rtt.values[lead + 1 :][ok[lead + 1 :]]).all()
    assert not list(tmp_path.glob(".*.tmp"))  # written atomically
    assert cds.attrs["status"] == "completed" and cds.sizes["block"] == nb
    # tracking: the control channel holds the reference (after the start-up grace)
    valid = (cds.valid.values == 1) & (off.updates["time"] > ctrl.grace)
    hil = cds.control.values
    err_hil = 20 * np.log10(hil[valid] / cds.reference.values[valid])
    assert np.abs(err_hil).max() < 0.5, out
    # ... as in the offline simulation: block by block, exact but for float32 payloads when no drive was missed
    diff = np.abs(20 * np.log10(hil[valid] / off.updates["control"][valid]))
    assert diff.max() < 0.5, out
    if ds.attrs["drive_misses"] == 0:
        assert diff.max() < 1e-3, out
    assert ds.attrs["count_malformed"] == 0 and ds.attrs["count_late"] == ds.attrs["drive_misses"], out


def test_example_client_closes_the_loop(plant12, shaker, tmp_path):
    """examples/hil_client.py (plain sockets, no dynmass) against a server."""
    fs, n = 5000.0, 50
    plant16 = example_plant(n_modes=16)
    # lead 8 (80 ms of slack: this VM stalls up to ~70 ms); the example's loop (0.3 per 40 ms period)
    # is stable with two periods of delay (td.stability_limit(2) = 0.618). A run with drive misses
    # (a substituted block perturbs the loop) is repeated.
    for _ in range(3):
        server = rt.HilServer(plant16, shaker, fs, n, CHANNELS, wait=30.0, timeout=1.0)
        th = start_server(server)
        try:
            proc = subprocess.run([PY, str(ROOT / "examples" / "hil_client.py"), "--port", str(server.address[1]),
                                   "--freq", "25", "--level-g", "0.5", "--duration", "3", "--lead", "8"],
                                  capture_output=True, text=True, timeout=60)
        finally:
            res = join(th, server, 20.0)
            server.close()
        if res.counts["drive_misses"] == 0:
            break
    assert proc.returncode == 0, proc.stdout + proc.stderr + res.report()
    assert "connected" in proc.stdout and "done" in proc.stdout
    assert res.status == "completed" and res.n_blocks == 300
    # the loop holds 0.5 g on the control accelerometers: check it on the server's own log
    y = res.response[-12:, :4].mean(axis=1).ravel()  # average of C1..C4 over the last 3 periods
    t = (np.arange(288 * n, 300 * n)) / fs
    a = 2 * abs(np.mean(y * np.exp(-2j * np.pi * 25.0 * t)))
    assert a == pytest.approx(0.5 * 9.80665, rel=0.06)


def test_latency_injection_is_seen_in_the_round_trip(plant12, shaker):
    """Server-side latency shows in the RTT; with lead 1 it makes every drive late -- a larger
    lead absorbs it (and, by the controller's stability limit, is the delay to design for)."""
    fs = 2000.0
    ctrl = example_setup(20.0, 22.0, rate=20.0, n_modes=12, limits=False)[2].replace(update=0.01, delay=3)
    for _ in range(3):  # a run with many drive misses (a loaded machine: few round trips measured) is repeated
        srv, cres = rt.run_pair(plant12, shaker, ctrl, fs, lead=3,
                                server_options={"latency": 0.012, "spin": 0.0, "wait": 10.0},
                                controller_options={"latency": 0.004, "spare": 0})
        if srv.stats()["drive_miss_pct"] < 25:
            break
    assert srv.status == "completed" and cres.status == "completed"
    s = srv.stats()
    assert s["rtt"]["p50"] >= 0.016 and s["rtt"]["n"] > 0.5 * srv.n_blocks
    sent = srv.columns["response_sent"] - srv.columns["response_ready"]
    assert np.nanmin(sent) >= 0.012 - 1e-4
    srv1, cres1 = rt.run_pair(plant12, shaker, ctrl.replace(delay=1), fs, lead=1,
                              server_options={"latency": 0.012, "spin": 0.0, "wait": 10.0, "timeout": 5.0},
                              controller_options={"spare": 0})
    # 12 ms of latency > the 10 ms budget of lead 1: (nearly) every drive after the pre-roll is late
    assert srv1.counts["late"] >= srv1.n_blocks - 5 and srv1.stats()["drive_miss_pct"] > 90
    assert cres1.status in ("completed", "aborted", "server_stopped")


def test_delay_through_the_link_destabilises_the_sine_control_loop(plant12, shaker):
    """The known instability of block-based sine control with delay, through real sockets:
    compression 0.5 per 10 ms update is stable with one block of delay and oscillates when
    the link (25 ms of injected latency -> lead 4) makes it four -- as the offline simulation
    with delay 4 predicts (the integral loop's limit drops from 1.0 to 0.35)."""
    fs = 2000.0
    base = example_setup(20.0, 40.0, n_modes=12, limits=False)[2]
    ctrl = base.replace(sweep=td.SineSweep(22.0, 26.0, 20.0), update=0.01, compression=0.5, delay=1,
                        abort_db=None, alarm_db=None)

    def clean_run(lead: int, **controller_options):
        # the claim is about the loop's delay, not about transport faults: on a loaded machine a
        # drive that misses its tick (substituted by the documented ramp to zero) perturbs the
        # loop, so a run with misses is repeated (at most three times)
        for _ in range(3):
            srv, res = rt.run_pair(plant12, shaker, ctrl, fs, lead=lead, server_options={"spin": 0.0, "wait": 10.0},
                                   controller_options=controller_options)
            if srv.counts["drive_misses"] == 0 and res.counts["lost"] == 0:
                break
        return srv, res

    srv1, ok = clean_run(1)
    srv4, bad = clean_run(4, latency=0.025)
    assert ok.status == bad.status == srv1.status == srv4.status == "completed" and bad.delay == 4 and ok.delay == 1
    assert td.stability_limit(1) > 0.5 > td.stability_limit(4)
    e1, e4 = np.abs(ok.control_error_db()).max(), np.abs(bad.control_error_db()).max()
    assert e1 < 0.5, srv1.report()
    assert e4 > 3.0, srv4.report()
    assert srv4.stats()["rtt"]["p50"] >= 0.025
    off = td.simulate(plant12, shaker, ctrl.replace(delay=4), fs, progress=False)
    e_off = off.updates["error_db"][off.updates["valid"] & (off.updates["time"] > ctrl.grace)]
    assert np.abs(e_off).max() > 3.0  # the offline prediction: unstable too
    if srv4.counts["drive_misses"] == 0:  # (a miss perturbs the growing oscillation)
        assert abs(np.abs(e_off).max() - e4) < 0.05, srv4.report()


# ------------------------------------------------------- session rules and CLI input
def test_early_bye_protocol_version_and_port_range(plant12, shaker):
    """A BYE 'completed' before the announced end is an early stop (exit 2); a HELLO of
    another protocol version is refused; a port outside 0..65535 is a named error."""
    fs, n = 2000.0, 20
    server = rt.HilServer(plant12, shaker, fs, n, ["C1"], wait=10.0, timeout=0.5, spin=0.0)
    th = start_server(server)
    cl = Scripted(server.address, 1, n, fs)
    try:
        p = cl.handshake({"client": "v2", "protocol": 2, "duration": 1.0}, expect=P.BYE)
        assert p.info["status"] == "rejected" and "protocol" in p.info["reason"]
        cl.hello(1.0)  # 50 blocks announced
        for b in range(10):
            cl.raw(cl.drive(b))
        time.sleep(0.05)
        cl.raw(P.encode_info(P.BYE, cl.next_seq(), {"status": "completed"}))
    finally:
        res = join(th, server)
        cl.close()
        server.close()
    assert res.status == "controller_stopped" and res.exit_code == 2 and "early" in res.reason
    with pytest.raises(PhysicsError, match=r"port: a UDP port is 0\.\.65535, got 70000"):
        rt.HilServer(plant12, shaker, fs, n, ["C1"], port=70000)
    with pytest.raises(PhysicsError, match="address: a UDP port"):
        rt.HilController(example_setup(20.0, 21.0, n_modes=12, limits=False)[2], ("127.0.0.1", 70000), gain=1.0)


def test_cli_bad_input_is_one_line_and_log_can_be_off(tmp_path):
    bad = subprocess.run(cli("serve", "--block", "0"), capture_output=True, text=True, timeout=60)
    assert bad.returncode == 2 and "error:" in bad.stderr and "block" in bad.stderr and "Traceback" not in bad.stderr
    # --log '' writes no log (and does not try to write one over the working directory)
    port_file = tmp_path / "port"
    serve = subprocess.Popen(cli("serve", "--fs", "2000", "--block", "20", "--modes", "12", "--port-file", str(port_file),
                                 "--log", "", "--wait", "30", "--timeout", "0.5", "--channels", "C1"),
                             stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, cwd=tmp_path)
    try:
        wait_file(port_file)
        cl = Scripted(("127.0.0.1", int(port_file.read_text())), 1, 20, 2000.0)
        cl.hello(0.1)  # 10 blocks
        for b in range(10):
            cl.raw(cl.drive(b))
        out, err = serve.communicate(timeout=30)
        cl.close()
    finally:
        if serve.poll() is None:
            serve.kill()
            serve.communicate()
    assert serve.returncode == 0, out + err
    assert "log:" not in out and not list(tmp_path.glob("*.nc")) and not list(tmp_path.glob(".*.tmp"))


# ------------------------------------------------ issue 14: hostile and careless input on the link
def serve_session(cl: Scripted, nb: int, hook=None) -> set[int]:
    """Pre-roll, then answer every RESPONSE with the DRIVE ``lead`` ahead until the server's BYE;
    ``hook(p)`` is called on each RESPONSE first (bounded: at most 20 nb datagrams)."""
    for b in range(min(cl.lead + 1, nb)):
        cl.raw(cl.drive(b))
    got: set[int] = set()
    for _ in range(20 * nb):
        p = cl.recv(10.0)
        assert p is not None, "server silent"
        if p.type == P.BYE:
            return got
        if p.type != P.RESPONSE:
            continue
        got.add(p.block)
        if hook is not None:
            hook(p)
        b = p.block + 1 + cl.lead
        if b < nb:
            cl.raw(cl.drive(b, t_echo=p.t_send))
    raise AssertionError("no BYE")


def info_datagram(kind: int, body: bytes, seq: int = 0) -> bytes:
    """A HELLO / BYE with a raw (possibly hostile) JSON payload."""
    return P.HEADER.pack(P.MAGIC, P.VERSION, kind, 0, seq, 0, 0, 0, 0.0, 0.0) + body


def test_hostile_hello_neither_kills_nor_takes_the_server(plant12, shaker):
    """50 000 nested '[' (RecursionError in json) and duration = 1e306 (OverflowError in ceil)
    killed the server thread, before and during a session, from any local port."""
    fs, n, nb = 2000.0, 20, 60
    server = rt.HilServer(plant12, shaker, fs, n, ["C1"], wait=10.0, spin=0.0, max_duration=5.0)
    th = start_server(server)
    cl = Scripted(server.address, 2, n, fs, spare=4)
    intruder = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    intruder.bind(("127.0.0.1", 0))
    deep = info_datagram(P.HELLO, b"[" * 50000)
    deep_small = info_datagram(P.HELLO, b"[" * 5000 + b"]" * 5000)  # fits MAX_INFO, too deep
    huge = info_datagram(P.HELLO, b'{"duration": 1e306}')
    overflow = info_datagram(P.HELLO, b'{"duration": 1e400}')  # inf after parsing
    nan = info_datagram(P.HELLO, b'{"duration": NaN}')
    try:
        for raw in (deep, deep_small, overflow, nan):  # before the session: malformed, no session taken
            intruder.sendto(raw, server.address)
        time.sleep(0.2)
        assert th.is_alive() and server.peer is None
        cfg = cl.hello(nb * n / fs)
        assert cfg["n_blocks"] == nb

        def attack(p):
            if p.block == 10:  # during the session: from another port, never parsed
                for raw in (deep, huge, overflow, deep_small):
                    intruder.sendto(raw, server.address)
        got = serve_session(cl, nb, attack)
    finally:
        res = join(th, server)
        cl.close()
        intruder.close()
        server.close()
    assert res.status == "completed" and got == set(range(nb)), res.report()
    assert res.counts["malformed"] == 4 and res.counts["foreign"] == 4, res.counts
    # a legitimate client asking for 1e306 s is capped by max_duration, not crashed
    server = rt.HilServer(plant12, shaker, fs, n, ["C1"], wait=10.0, spin=0.0, max_duration=0.05)
    th = start_server(server)
    cl = Scripted(server.address, 1, n, fs)
    try:
        p = cl.handshake({"client": "greedy", "duration": 1e306})
        assert p.info["n_blocks"] == 5
        serve_session(cl, 5)
    finally:
        res = join(th, server)
        cl.close()
        server.close()
    assert res.status == "duration" and res.n_blocks == 5
    for body in (b"[" * 50000, b'{"duration": 1e306' + b"0" * 5000 + b"}", b'{"n_blocks": ' + b"9" * 5000 + b"}"):
        with pytest.raises(P.ProtocolError):
            P.decode(info_datagram(P.HELLO, body))
    assert P.json_depth(b'{"a": "[[[[", "b": [[1]]}') == 3


def test_unprintable_client_name_and_bye_reason_keep_the_log(plant12, shaker, tmp_path):
    """A client name with NUL and a lone surrogate made the completed run's log writer fail (exit 1, log lost)."""
    fs, n, nb = 2000.0, 20, 20
    server = rt.HilServer(plant12, shaker, fs, n, ["C1"], wait=10.0, spin=0.0)
    th = start_server(server)
    cl = Scripted(server.address, 1, n, fs)
    name = "rig\u0000ctl\ud800\x1b[31m"
    try:
        cl.handshake({"client": name, "duration": nb * n / fs})  # json.dumps escapes them: valid JSON

        def bye_early(p):
            if p.block == nb - 3:
                cl.raw(P.encode_info(P.BYE, cl.next_seq(), {"status": "aborted\u0000", "reason": "x\udfff"}))
        serve_session(cl, nb, bye_early)
    finally:
        res = join(th, server)
        cl.close()
        server.close()
    assert res.status == "controller_stopped" and res.settings["client"] == "rig\\u0000ctl\\ud800\\u001b[31m"
    res.report().encode("utf-8")  # printable (a lone surrogate cannot be encoded)
    path = res.to_netcdf(tmp_path / "hil.nc")
    ds = xr.load_dataset(path, engine="h5netcdf")
    assert ds.attrs["setting_client"] == "rig\\u0000ctl\\ud800\\u001b[31m"
    assert ds.attrs["peer_bye_status"] == "aborted\\u0000" and ds.attrs["peer_bye_reason"] == "x\\udfff"
    assert "\\u0000" in ds.attrs["reason"]


def test_session_token_and_accept_keep_a_stray_hello_out(plant12, shaker):
    """A stray HELLO from another local socket took the only session (the real controller got BYE busy)."""
    fs, n, nb = 2000.0, 20, 30
    token = rt.new_token()
    server = rt.HilServer(plant12, shaker, fs, n, ["C1"], wait=10.0, spin=0.0, token=token)
    th = start_server(server)
    cl = Scripted(server.address, 1, n, fs)
    cl_port = cl.sock.getsockname()[1]
    stray = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    stray.bind(("127.0.0.1", 0))
    try:
        stray.sendto(P.encode_info(P.HELLO, 0, {"client": "stray", "duration": 60.0}), server.address)
        stray.sendto(P.encode_info(P.HELLO, 1, {"client": "guess", "token": "0" * 32}), server.address)
        stray.sendto(P.encode_info(P.HELLO, 2, {"client": "num", "token": 12345678}), server.address)
        r, _, _ = select.select([stray], [], [], 0.3)
        assert not r, "a HELLO without the token is not answered"
        cfg = cl.handshake({"client": "real", "token": token, "duration": nb * n / fs})
        assert cfg.type == P.CONFIG

        def stray_hello(p):
            if p.block == 5:  # during the session: foreign, and (a token is set) not answered either
                stray.sendto(P.encode_info(P.HELLO, 3, {"client": "stray", "token": token}), server.address)
        serve_session(cl, nb, stray_hello)
        r, _, _ = select.select([stray], [], [], 0.2)
        assert not r
    finally:
        res = join(th, server)
        cl.close()
        stray.close()
        server.close()
    assert res.status == "completed" and res.counts["unauthorized"] == 3 and res.counts["foreign"] == 1
    assert res.peer == f"127.0.0.1:{cl_port}" and res.settings["token_required"] == 1
    # --accept: only the named address may open the session; others are foreign, unanswered
    cl = Scripted(("127.0.0.1", 9), 1, n, fs)
    server = rt.HilServer(plant12, shaker, fs, n, ["C1"], wait=10.0, spin=0.0,
                          accept=f"127.0.0.1:{cl.sock.getsockname()[1]}")
    cl.addr = server.address
    th = start_server(server)
    stray = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    stray.bind(("127.0.0.1", 0))
    try:
        stray.sendto(P.encode_info(P.HELLO, 0, {"client": "stray", "duration": 60.0}), server.address)
        r, _, _ = select.select([stray], [], [], 0.3)
        assert not r
        cl.hello(nb * n / fs)
        serve_session(cl, nb)
    finally:
        res = join(th, server)
        cl.close()
        stray.close()
        server.close()
    assert res.status == "completed" and res.counts["foreign"] == 1
    # the built-in controller carries the token
    ctrl = example_setup(20.0, 21.0, rate=60.0, n_modes=12, limits=False)[2].replace(delay=2)
    srv, cres = rt.run_pair(plant12, shaker, ctrl, fs, lead=2, server_options={"token": token, "spin": 0.0},
                            controller_options={"token": token})
    assert srv.status == cres.status == "completed" and srv.counts["unauthorized"] == 0
    srv, cres = rt.run_pair(plant12, shaker, ctrl, fs, lead=2, server_options={"token": token, "wait": 0.6},
                            controller_options={"token": "wrong-token", "connect_timeout": 0.5})
    assert cres.status == "no_server" and srv.status == "no_controller" and srv.counts["unauthorized"] >= 2


def test_bye_without_status_is_counted_and_the_run_goes_on(plant12, shaker):
    fs, n, nb = 2000.0, 20, 40
    server = rt.HilServer(plant12, shaker, fs, n, ["C1"], wait=10.0, spin=0.0)
    th = start_server(server)
    cl = Scripted(server.address, 1, n, fs)
    try:
        cl.hello(nb * n / fs)

        def odd_byes(p):
            if p.block == 10:
                cl.raw(P.encode_info(P.BYE, cl.next_seq(), {}))
                cl.raw(P.encode_info(P.BYE, cl.next_seq(), {"status": 3}))
        serve_session(cl, nb, odd_byes)
        cl.raw(P.encode_info(P.BYE, cl.next_seq(), {"status": "completed"}))
    finally:
        res = join(th, server)
        cl.close()
        server.close()
    assert res.status == "completed" and res.n_blocks == nb
    assert res.counts["bye_unknown"] == 2 and "without a status: 2" in res.report()
    assert res.to_xarray().attrs["count_bye_unknown"] == 2


def slow_every(server: rt.HilServer, every: int, seconds: float, once_at: int | None = None):
    """Make ``Rig.advance`` take ``seconds`` longer every ``every``-th block of the run (or once, at block ``once_at``)."""
    advance = server.rig.advance
    calls = [0]

    def slow(u, idx):
        k = calls[0]
        calls[0] += 1
        if (once_at is None and k % every == every - 1) or k == once_at:
            t_end = time.perf_counter() + seconds
            while time.perf_counter() < t_end:
                pass
        return advance(u, idx)
    server.rig.advance = slow  # type: ignore[method-assign]


def test_realtime_verdict_follows_the_miss_budget_and_strict(plant12, shaker):
    """30 % deadline misses said "completed": now the verdict is 'not met' and --strict exits 8."""
    fs, n, nb = 2000.0, 20, 60
    results = {}
    for strict in (False, True):
        server = rt.HilServer(plant12, shaker, fs, n, ["C1"], wait=10.0, spin=0.0, strict=strict)
        slow_every(server, 3, 1.3 * n / fs)  # every third block's work takes 1.3 periods: a deadline miss
        th = start_server(server)
        cl = Scripted(server.address, 4, n, fs, spare=8)
        try:
            cl.hello(nb * n / fs)
            serve_session(cl, nb)
        finally:
            results[strict] = join(th, server)
            cl.close()
            server.close()
    for strict, res in results.items():
        s = res.stats()
        assert res.status == "completed" and s["deadline_miss_pct"] >= 30.0, res.report()
        assert res.realtime_misses >= 0.3 * nb and res.realtime_met is False and s["realtime"] == "not met"
        assert "real time: NOT MET" in res.report() and "budget 1 %" in res.report()
        assert res.exit_code == (rt.EXIT_CODES["realtime_not_met"] if strict else 0) == (8 if strict else 0)
    res = dataclasses.replace(results[False], miss_budget=100.0)
    assert res.realtime_met is True and res.exit_code == 0
    assert rt.HilResult.realtime_met.fget is not None  # (a property)


def test_stalls_are_ridden_through_and_counted(plant12, shaker):
    """A 600 ms pause of the controller or of the server no longer ends the run (it aborted after
    the server's 0.5 s default timeout, or raced through blocks no drive covered)."""
    fs, n, nb = 2000.0, 20, 150  # 10 ms blocks
    # (a) the controller pauses 600 ms
    server = rt.HilServer(plant12, shaker, fs, n, ["C1"], wait=10.0, spin=0.0)
    assert server.timeout == rt.DEFAULT_TIMEOUT >= 1.0
    th = start_server(server)
    cl = Scripted(server.address, 3, n, fs, spare=10)
    try:
        cl.hello(nb * n / fs)

        def pause(p):
            if p.block == 30:
                time.sleep(0.6)
        serve_session(cl, nb, pause)
    finally:
        res = join(th, server, 30.0)
        cl.close()
        server.close()
    assert res.status == "completed" and res.n_blocks == nb, res.report()
    # bridged by the 100 ms continuation, then the server waited for the drive and resynchronised:
    # no block was played with a substitute, the pause is a counted stall
    assert res.counts["bridged"] >= 10 and res.counts["stalls"] >= 1, res.report()
    assert not (res.columns["substitute"] == 2).any() and res.counts["drive_misses"] == res.counts["bridged"]
    assert res.columns["stall"].max() >= 0.3 and res.realtime_met is False
    # (b) the server stalls 600 ms: it resynchronises (one counted stall), the drives stay in time
    for _ in range(3):  # a run with transport misses besides the stall is repeated (loaded machine)
        server = rt.HilServer(plant12, shaker, fs, n, ["C1"], wait=10.0, spin=0.0)
        slow_every(server, 0, 0.6, once_at=30)  # block 30's work takes 600 ms more: tick 31 comes late
        th = start_server(server)
        cl = Scripted(server.address, 3, n, fs, spare=10)
        try:
            cl.hello(nb * n / fs)
            serve_session(cl, nb)
        finally:
            res = join(th, server, 30.0)
            cl.close()
            server.close()
        if res.counts["drive_misses"] == 0:
            break
    assert res.status == "completed" and res.counts["stalls"] >= 1, res.report()
    stall = res.columns["stall"]
    assert stall[31] == pytest.approx(0.6, abs=0.15) and res.deadline_miss[31]
    assert res.stats()["stall_time"] >= 0.55 and res.realtime_misses >= 55 and res.realtime_met is False
    assert res.t_final >= nb * n / fs + 0.55 and res.real_time_factor < 0.9  # the stall is wall time lost
    if res.counts["drive_misses"] == 0:  # resynchronised: no block raced through without its drive
        assert res.counts["stalls"] == 1 and res.counts["late"] == 0


def test_default_compression_is_defined_once_and_quoted_by_the_docs():
    """`hil control` defaulted to 0.03 per block, ten times the docs' 0.003 per 1 ms block."""
    assert rt.DEFAULT_COMPRESSION == 0.003
    doc = (ROOT / "docs" / "realtime.md").read_text()
    quoted = {float(x) for x in re.findall(r"`rt\.DEFAULT_COMPRESSION` = ([0-9.e-]+)", doc)}
    assert quoted == {rt.DEFAULT_COMPRESSION}
    for name in ("DEFAULT_TIMEOUT", "DEFAULT_RESYNC", "DEFAULT_MISS_BUDGET"):
        vals = {float(x) for x in re.findall(rf"`rt\.{name}` = ([0-9.e-]+)", doc)}
        assert vals == {getattr(rt, name)}, name
    assert "--compression 0.03 " not in doc and "--compression 0.003" not in doc  # the 1 ms commands use the default
    from dynmass.cli import hil
    src = Path(hil.__file__).read_text()
    assert src.count('_D.format("DEFAULT_COMPRESSION", "0.003")') == 1 and "0.03," not in src
    assert '_D.format("DEFAULT_TIMEOUT", "2 s")' in src and '_D.format("DEFAULT_RESYNC", "0.1 s")' in src
    assert '_D.format("DEFAULT_MISS_BUDGET", "1 %")' in src
    assert (rt.DEFAULT_TIMEOUT, rt.DEFAULT_RESYNC, rt.DEFAULT_MISS_BUDGET) == (2.0, 0.1, 1.0)


def test_cli_token_verdict_and_hostile_text_end_to_end(tmp_path):
    """`serve --token auto --strict --miss-budget 0`: the token is printed, a stray HELLO is
    ignored, a client named with NUL + a lone surrogate and a `BYE {}` mid-run still give a
    completed run with its log, and the exit code follows the printed real-time verdict."""
    port_file, log = tmp_path / "port", tmp_path / "hil.nc"
    serve = subprocess.Popen(cli("serve", "--fs", "2000", "--block", "20", "--modes", "12", "--port-file", str(port_file),
                                 "--log", str(log), "--wait", "60", "--channels", "C1", "--token", "auto", "--strict",
                                 "--miss-budget", "0", "--json"),
                             stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, cwd=tmp_path,
                             env={**os.environ, "PYTHONUNBUFFERED": "1"})
    try:
        wait_file(port_file)
        addr = ("127.0.0.1", int(port_file.read_text()))
        token = ""
        for _ in range(100):  # the token line comes right after the listening line
            line = serve.stdout.readline()
            if "session token" in line:
                token = line.split("session token ")[1].split()[0]
                break
        assert len(token) == 32, line
        stray = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        stray.bind(("127.0.0.1", 0))
        stray.sendto(P.encode_info(P.HELLO, 0, {"client": "stray", "duration": 1.0}), addr)
        cl = Scripted(addr, 2, 20, 2000.0, spare=5)
        cl.handshake({"client": "ctl\u0000\ud800", "token": token, "duration": 0.3})

        def bye_nothing(p):
            if p.block == 5:
                cl.raw(P.encode_info(P.BYE, cl.next_seq(), {}))
        serve_session(cl, 30, bye_nothing)
        out, err = serve.communicate(timeout=60)
        cl.close()
        stray.close()
    finally:
        if serve.poll() is None:
            serve.kill()
            serve.communicate()
    summary = json.loads(out.strip().splitlines()[-1])
    assert summary["status"] == "completed", out + err
    assert summary["counts"]["unauthorized"] == 1 and summary["counts"]["bye_unknown"] == 1
    met = summary["realtime"] == "met"
    assert serve.returncode == summary["exit_code"] == (0 if met else 8), out + err
    assert ("real time: MET" if met else "real time: NOT MET") in out and "budget 0 %" in out
    ds = xr.load_dataset(log, engine="h5netcdf")
    assert ds.attrs["setting_client"] == "ctl\\u0000\\ud800" and ds.attrs["count_unauthorized"] == 1
    assert ds.attrs["realtime"] == summary["realtime"] and ds.attrs["exit_code"] == serve.returncode
    assert token not in out.split("session token")[0] and all(token not in str(v) for v in ds.attrs.values())


def test_docs_tables_are_well_formed():
    """docs/realtime.md had a performance-table row cut off from its table by a blank line."""
    lines = (ROOT / "docs" / "realtime.md").read_text().splitlines()
    blocks, cur = [], []
    for line in [*lines, ""]:
        if line.startswith("|"):
            cur.append(line)
        elif cur:
            blocks.append(cur)
            cur = []
    assert len(blocks) >= 5
    for b in blocks:
        assert len(b) >= 3 and set(b[1].replace("|", "").split()) == {"---"}, f"a table without its header: {b[0][:60]}"
        widths = {len(re.split(r"(?<!\\)\|", row.strip()[1:-1])) for row in b}
        assert len(widths) == 1, f"rows of different widths in the table starting {b[0][:60]}"


# ---- issue 15: LinkOptions and the on_miss registry
def test_link_options_replace_the_flat_keywords_with_a_deprecation_warning() -> None:
    plant = example_plant(n_modes=4)
    link = rt.LinkOptions(latency=1e-3, timeout=0.5, window=8, spin=0.0, float64=True)
    with rt.HilServer(plant, None, 2000.0, 20, ["C1"], link=link) as new:
        with pytest.warns(DeprecationWarning, match="link=LinkOptions"), \
                rt.HilServer(plant, None, 2000.0, 20, ["C1"], latency=1e-3, timeout=0.5, window=8, spin=0.0,
                             float64=True) as old:
            assert old.link == new.link == link
            assert (old.latency, old.timeout, old.window, old.spin, old.float64) == (1e-3, 0.5, 8, 0.0, True)
            assert old.timeout_blocks == new.timeout_blocks == 50
    with pytest.raises(InputTypeError, match="not both"):
        rt.HilServer(plant, None, 2000.0, 20, ["C1"], link=link, window=8)
    with pytest.raises(InputTypeError, match="unexpected keyword"):
        rt.HilServer(plant, None, 2000.0, 20, ["C1"], lead=2)  # a controller-only field
    ctrl = example_setup(20.0, 21.0, rate=60.0, n_modes=4, limits=False)[2]
    with pytest.warns(DeprecationWarning):
        c_old = rt.HilController(ctrl, ("127.0.0.1", 9), gain=1.0, lead=3, spare=5)
    c_new = rt.HilController(ctrl, ("127.0.0.1", 9), gain=1.0, link=rt.LinkOptions(lead=3, spare=5))
    assert (c_old.lead, c_old.spare_setting) == (c_new.lead, c_new.spare_setting) == (3, 5)
    with pytest.raises(PhysicsError, match="spare"):
        rt.LinkOptions(spare=rt.MAX_SPARE + 1)
    with pytest.raises(PhysicsError, match="timeout"):
        rt.LinkOptions(timeout=0.0)


def test_the_flat_keywords_of_both_option_kinds_warn_alike_at_the_callers_line() -> None:
    """SineController's option groups and the HIL link options go through one mechanism
    (``dynmass._legacy``): the same warning text, pointing at the user's call, the same refusals."""
    ctrl = example_setup(20.0, 21.0, rate=60.0, n_modes=4, limits=False)[2]
    with pytest.warns(DeprecationWarning) as got:
        td.SineController(ctrl.sweep, 9.81, ["C1"], compression=0.1)
        rt.HilController(ctrl, ("127.0.0.1", 9), gain=1.0, lead=3)
    assert [str(w.message) for w in got] == [
        "SineController: the flat keywords ['compression'] are deprecated; pass loop=LoopOptions(compression=...) "
        "instead",
        "HilController: the flat keywords ['lead'] are deprecated; pass link=LinkOptions(lead=...) instead"]
    assert {w.filename for w in got} == {__file__}
    with pytest.raises(InputTypeError, match=r"^link: expected a dm\.timedomain\.realtime\.LinkOptions, got dict$"):
        rt.HilController(ctrl, ("127.0.0.1", 9), gain=1.0, link={"lead": 3})
    with pytest.raises(InputTypeError, match=r"^loop: expected a dm\.timedomain\.LoopOptions, got dict$"):
        td.SineController(ctrl.sweep, 9.81, ["C1"], loop={"compression": 0.1})


def test_on_miss_policy_is_one_registry_entry(monkeypatch: pytest.MonkeyPatch) -> None:
    n, ramp = 8, np.arange(1, 9) / 8
    played, good = np.linspace(1.0, 2.0, n), np.full(n, 3.0)
    # the two built-in policies, against their closed forms
    np.testing.assert_array_equal(rt.ON_MISS_POLICIES["zero"](played, good, ramp, 1, 4), 2.0 * (1 - ramp))
    np.testing.assert_allclose(rt.ON_MISS_POLICIES["hold"](played, good, ramp, 2, 4), 3.0 * (1 - (1 + ramp) / 4),
                               rtol=1e-15)
    assert rt.ON_MISS == ("zero", "hold")
    plant = example_plant(n_modes=4)
    with pytest.raises(InputTypeError, match="on_miss"):
        rt.HilServer(plant, None, 2000.0, 20, ["C1"], on_miss="half")
    monkeypatch.setitem(rt.ON_MISS_POLICIES, "half", lambda p, g, r, m, t: 0.5 * g)
    with rt.HilServer(plant, None, 2000.0, 20, ["C1"], on_miss="half") as srv:
        assert srv.on_miss == "half"
