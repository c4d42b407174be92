"""Fuzz test of the HIL server's receive path (issue 14).

10 000 bad datagrams -- random bytes, truncated messages, JSON nested up to 50 000 deep,
datagrams larger than the protocol allows, corrupted header fields, non-finite and
out-of-range numbers, non-UTF-8 and non-object JSON, DRIVEs of the wrong shape -- go
through :meth:`HilServer._handle` directly (9 400 of them: before a session and during
one, from the peer and from strangers), then a few hundred through a real socket around
a live session on 127.0.0.1.  The server must never raise, count every one exactly
(``malformed`` from a sender it listens to, ``foreign`` from another one), and the
session must still complete.  Each generator breaks a rule of the protocol by
construction (the expected count does not come from the decoder).
"""

from __future__ import annotations

import random
import socket
import struct
import threading
import time

import numpy as np
import pytest

from dynmass.examples.setups import example_plant, example_shaker
from dynmass.timedomain import protocol as P
from dynmass.timedomain import realtime as rt

FS, N = 2000.0, 20
HEAD = P.HEADER.size


def info_raw(kind: int, body: bytes, seq: int = 0) -> bytes:
    return P.HEADER.pack(P.MAGIC, P.VERSION, kind, 0, seq, 0, 0, 0, 0.0, 0.0) + body


def drive_raw(rng: random.Random, nch: int = 1, ns: int = N) -> bytes:
    data = np.asarray([rng.uniform(-1, 1) for _ in range(nch * ns)]).reshape(nch, ns)
    return P.encode_samples(P.DRIVE, rng.randrange(1 << 32), rng.randrange(1 << 16), data)


# -------------------------------------------------- generators: each returns a bad datagram
def random_bytes(rng: random.Random) -> bytes:
    raw = bytes(rng.getrandbits(8) for _ in range(rng.randint(0, 300)))
    return raw if raw[:1] != b"D" else b"X" + raw[1:]  # never the magic


def truncated(rng: random.Random) -> bytes:
    good = rng.choice([drive_raw(rng), P.encode_samples(P.RESPONSE, 1, 2, np.ones((3, N))),
                       P.encode_info(P.HELLO, 3, {"client": "x" * rng.randint(0, 50), "duration": 1.0}),
                       P.encode_info(P.BYE, 4, {"status": "completed"})])
    return good[: rng.randrange(len(good))]  # a JSON object cut before its "}" or samples cut short


def deep_json(rng: random.Random) -> bytes:
    depth = rng.choice([P.MAX_JSON_DEPTH + 1, rng.randint(P.MAX_JSON_DEPTH + 1, 8000), 50_000])
    opener, closer = rng.choice([(b"[", b"]"), (b'{"a":', b"}")])
    body = opener * depth + b"1" + closer * depth if rng.random() < 0.5 else opener * depth
    return info_raw(rng.choice([P.HELLO, P.BYE, P.CONFIG]), body)


def huge(rng: random.Random) -> bytes:
    kind = rng.choice([P.HELLO, P.DRIVE])
    if kind == P.DRIVE:  # a header announcing a payload that makes the datagram too long
        ns = (P.MAX_DATAGRAM - HEAD) // 4 + 1
        return P.HEADER.pack(P.MAGIC, 1, P.DRIVE, 0, 0, 0, 1, ns, 0.0, 0.0) + b"\0" * (4 * ns)
    return info_raw(P.HELLO, b'{"client": "' + b"x" * rng.randint(P.MAX_DATAGRAM, P.MAX_DATAGRAM + 5000) + b'"}')


def big_json(rng: random.Random) -> bytes:  # fits a datagram, more than MAX_INFO
    top = rng.choice([P.MAX_INFO + 100, P.MAX_DATAGRAM - HEAD - 20])
    return info_raw(P.HELLO, b'{"client": "' + b"y" * rng.randint(P.MAX_INFO, top) + b'"}')


def bad_header(rng: random.Random) -> bytes:
    raw = bytearray(drive_raw(rng))
    what = rng.randrange(7)
    if what == 0:
        raw[rng.randrange(4)] ^= 0xFF  # magic
    elif what == 1:
        raw[4] = rng.choice([0, 2, 255])  # version
    elif what == 2:
        raw[5] = rng.choice([0, 6, 99, 255])  # type
    elif what == 3:
        struct.pack_into("<H", raw, 6, rng.choice([2, 0x80, 0xFFFE]))  # unknown flag bits
    elif what == 4:
        struct.pack_into("<d", raw, rng.choice([20, 28]), rng.choice([np.nan, np.inf, -np.inf]))  # clocks
    elif what == 5:
        struct.pack_into("<f", raw, HEAD + 4 * rng.randrange(N), rng.choice([np.nan, np.inf]))  # samples
    else:
        struct.pack_into("<HH", raw, 16, 0, N)  # zero channels
    return bytes(raw)


def bad_json(rng: random.Random) -> bytes:
    body = rng.choice([b"{not json", b"\xff\xfe\x00{}", b"[1, 2]", b'"text"', b"42", b"", b"null",
                       b'{"duration": NaN}', b'{"duration": Infinity}', b'{"duration": -Infinity}',
                       b'{"duration": 1e400}', b'{"n_blocks": ' + b"9" * 5000 + b"}", b'{"a": 1} trailing'])
    return info_raw(rng.choice([P.HELLO, P.BYE]), body)


def bad_hello_fields(rng: random.Random) -> bytes:  # valid JSON, refused values (malformed before a session)
    info = rng.choice([{"duration": -1.0}, {"duration": 0.0}, {"duration": "1e306"}, {"duration": [1]},
                       {"n_blocks": 0}, {"n_blocks": -5}, {"n_blocks": 2.5}, {"n_blocks": True},
                       {"n_blocks": "10"}, {"protocol": 2}, {"protocol": None}, {"client": 3},
                       {"client": ["x"]}, {"duration": True}])
    return P.encode_info(P.HELLO, 0, info)


def wrong_drive_shape(rng: random.Random) -> bytes:  # a valid DRIVE the server cannot play
    return drive_raw(rng, *rng.choice([(2, N), (1, N + 1), (1, N - 7), (3, 2 * N)]))


COMMON = [random_bytes, truncated, deep_json, huge, big_json, bad_header, bad_json]
BEFORE = [*COMMON, bad_hello_fields]  # no session yet
DURING = [*COMMON, wrong_drive_shape]  # from the peer, in a session
SOCKET_OK = [random_bytes, truncated, deep_json, big_json, bad_header, bad_json]


def small(gen, rng: random.Random, limit: int = 20000) -> bytes:
    """A datagram of ``gen`` of at most ``limit`` bytes (a real socket: below the socket buffer)."""
    for _ in range(1000):
        raw = gen(rng)
        if len(raw) <= limit:
            return raw
    raise AssertionError(f"{gen.__name__} makes no datagram <= {limit} bytes")


@pytest.fixture(scope="module")
def server():
    srv = rt.HilServer(example_plant(n_modes=12), example_shaker(), FS, N, ["C1"], wait=20.0, spin=0.0,
                       timeout=2.0)
    yield srv
    srv.close()


def test_fuzz_direct_calls_count_every_bad_datagram(server):
    rng = random.Random(20261221)
    sink = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)  # receives the BYE 'rejected' answers
    sink.bind(("127.0.0.1", 0))
    sink.setblocking(False)
    stranger = ("127.0.0.1", 9)
    t_start = time.perf_counter()
    try:
        server._reset()
        for _ in range(4000):  # before a session: every accepted sender is parsed
            server._handle(rng.choice(BEFORE)(rng), sink.getsockname(), time.perf_counter())
            assert server.peer is None, "a bad HELLO opened a session"
        assert server.counts["malformed"] == 4000, server.counts
        # during a session (the peer is set by hand): the peer's bad datagrams and strangers' anything
        server._reset()
        peer = ("127.0.0.1", 7)
        server.peer, server.n_blocks = peer, 100
        server.received = bytearray(100)
        n_bad = n_foreign = 0
        for _ in range(5400):
            gen = rng.choice(DURING)
            if rng.random() < 0.25:
                server._handle(rng.choice([gen(rng), drive_raw(rng), P.encode_info(P.HELLO, 0, {})]), stranger,
                               time.perf_counter())
                n_foreign += 1
            else:
                server._handle(gen(rng), peer, time.perf_counter())
                n_bad += 1
        c = server.counts
        assert c["malformed"] == n_bad and c["foreign"] == n_foreign, c
        assert server.peer == peer and not server.buf and not server.peer_bye
        others = {k: v for k, v in c.items() if k not in ("malformed", "foreign")}
        assert not any(others.values()), others
    finally:
        sink.close()
    assert time.perf_counter() - t_start < 20.0


def test_fuzz_through_a_socket_around_a_live_session(server):
    """600 bad datagrams on loopback before and during a session; the session completes."""
    import test_realtime as T  # the scripted controller of the HIL tests

    rng = random.Random(14)
    nb = 100
    th = threading.Thread(target=server.run, daemon=True)
    cl = T.Scripted(server.address, 3, N, FS, spare=10)
    stray = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    stray.bind(("127.0.0.1", 0))
    t_start = time.perf_counter()
    th.start()
    try:
        before = [small(rng.choice([*SOCKET_OK, bad_hello_fields]), rng) for _ in range(200)]
        for k, raw in enumerate(before):  # no session yet: parsed, malformed (answers go to the stray)
            stray.sendto(raw, server.address)
            if k % 20 == 19:
                time.sleep(0.01)  # (paced: the socket buffer never overflows)
        time.sleep(0.2)
        assert th.is_alive() and server.peer is None
        cl.hello(nb * N / FS)
        sent = {"bad": 0, "foreign": 0}

        def hook(p):
            for _ in range(3):
                cl.raw(small(rng.choice([*SOCKET_OK, wrong_drive_shape]), rng))
                sent["bad"] += 1
            stray.sendto(small(rng.choice(SOCKET_OK), rng), server.address)
            sent["foreign"] += 1
        got = T.serve_session(cl, nb, hook)
    finally:
        th.join(30.0)
        cl.close()
        stray.close()
    assert not th.is_alive()
    res = server.result
    c = res.counts
    assert res.status == "completed" and got == set(range(nb)), res.report()
    assert sent["bad"] + sent["foreign"] >= 3 * (nb - 5)
    assert c["malformed"] == len(before) + sent["bad"], (c, sent)
    assert c["foreign"] == sent["foreign"] and c["recv_errors"] == 0 and c["unexpected"] == 0
    assert time.perf_counter() - t_start < 30.0
