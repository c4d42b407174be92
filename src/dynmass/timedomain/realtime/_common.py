"""Shared pieces of the HIL server and client: constants, text and address checks, the log buffer."""

from __future__ import annotations

import math
import os
import re
import secrets
import socket
import time
from typing import Any

import numpy as np

from ...errors import InputTypeError, PhysicsError
from .. import protocol as P
from ..controller import SineController
from ..plant import Label, Plant
from ..shaker import Shaker, coupled_state_space

clock = time.perf_counter

#: process exit status of ``dynmass hil serve`` / ``control`` per run status
EXIT_CODES = {
    "completed": 0,
    "aborted": 2,  # controller: the test aborted (control / limit abort), ramped down
    "controller_stopped": 2,  # server: the controller said BYE before the end (e.g. aborted)
    "controller_lost": 3,  # server: no drive for `timeout` -> ramped down and stopped
    "server_lost": 3,  # controller: no response for `timeout`
    "no_controller": 4,  # server: no HELLO + DRIVE 0 within `wait`
    "no_server": 4,  # controller: no CONFIG within `connect_timeout`
    "rejected": 4,  # controller: the server refused the session (busy, bad HELLO, channels)
    "server_stopped": 5,  # controller: the server said BYE before the end of the sweep
    "interrupted": 5,  # SIGINT / SIGTERM
    "duration": 6,  # server: max_duration reached before the controller finished
    "diverged": 7,  # server: the simulated responses overflowed (non-finite)
    "realtime_not_met": 8,  # server with strict=True: completed, but the deadline misses exceed the budget
}

#: compression (fraction of the dB error corrected per block) of ``dynmass hil control``:
#: the example's 0.03 per 10 ms update, scaled to the default 1 ms block
DEFAULT_COMPRESSION = 0.003
#: seconds without a drive (server) / a response (controller) before the peer is declared lost
DEFAULT_TIMEOUT = 2.0
#: deadline misses (percent of the blocks) within which a run "met" real time
DEFAULT_MISS_BUDGET = 1.0
#: a tick later than this (s) re-anchors the clock instead of catching up back to back
DEFAULT_RESYNC = 0.1
#: the server's datagram counters (``HilResult.counts``), in report order
COUNTERS = ("accepted", "drive_misses", "bridged", "late", "duplicate", "reordered", "out_of_window", "malformed",
            "foreign", "unauthorized", "unexpected", "hello", "bye", "bye_unknown", "stalls", "send_errors",
            "recv_errors")
_HELLO_BYTE = bytes([P.HELLO])
_UNPRINTABLE = re.compile("[\x00-\x1f\x7f-\x9f\ud800-\udfff]")


def clean_text(x: Any, limit: int = 200) -> str:
    r"""``str(x)`` safe for a terminal, a log and a netCDF attribute: control characters
    and lone surrogates escaped as ``\uXXXX``, at most ``limit`` characters (then ``...``).

    Examples
    --------
    >>> clean_text("ctrl\x00\ud800 A")
    'ctrl\\u0000\\ud800 A'
    """
    t = str(x)
    if len(t) > limit:
        t = t[:limit] + "..."
    return _UNPRINTABLE.sub(lambda m: f"\\u{ord(m.group()):04x}", t)


def new_token() -> str:
    """A random session token (128 bits, hex) for :class:`HilServer` ``token=``."""
    return secrets.token_hex(16)


def parse_accept(text: str) -> tuple[str, int]:
    """``"HOST:PORT"`` or ``"HOST"`` (any port) -> ``(host, port)`` (port 0: any).

    Examples
    --------
    >>> parse_accept("127.0.0.1:5005"), parse_accept("127.0.0.1")
    (('127.0.0.1', 5005), ('127.0.0.1', 0))
    """
    host, sep, port = str(text).strip().rpartition(":")
    if not sep:
        host, port = port, "0"
    try:
        p = int(port)
        host = socket.gethostbyname(host)
    except (ValueError, OSError):
        raise InputTypeError(f"accept: expected HOST:PORT or HOST (an address of the controller), got {text!r}") from None
    return host, _port(p, "accept")

#: most spare (continuation) blocks a DRIVE may carry
MAX_SPARE = 4096
#: continuation a HilController sends by default (s of signal)
AUTO_SPARE_TIME = 0.2
_SEQ_MEMORY = 4096
_DRAIN_MAX = 4096
_RCVBUF = 4 << 20


def _num(x: Any, name: str, *, allow_zero: bool = False) -> float:
    try:
        v = float(x)
    except (TypeError, ValueError):
        raise InputTypeError(f"{name}: expected a number, got {x!r}") from None
    if not math.isfinite(v) or v < 0 or (v == 0 and not allow_zero):
        raise PhysicsError(f"{name}: expected a finite value {'>= 0' if allow_zero else '> 0'}, got {v!r}")
    return v


def _int(x: Any, name: str, lo: int = 1) -> int:
    if isinstance(x, bool) or not isinstance(x, (int, np.integer)) or x < lo:
        raise InputTypeError(f"{name}: expected an integer >= {lo}, got {x!r}")
    return int(x)


def _loopback_address(address: Any) -> tuple[str, int]:
    try:
        host, port = address
        host, port = str(host), int(port)
    except (TypeError, ValueError):
        raise InputTypeError(f"address: expected (host, port), got {address!r}") from None
    return host, _port(port, "address")


def _port(port: Any, name: str = "port") -> int:
    p = _int(port, name, lo=0)
    if p > 65535:
        raise PhysicsError(f"{name}: a UDP port is 0..65535, got {p}")
    return p


def _accept_list(accept: Any) -> tuple[tuple[str, int], ...] | None:
    """None, ``"HOST[:PORT]"``, ``(host, port)`` or a list of them -> ((host, port), ...)."""
    if accept is None:
        return None
    items = [accept] if isinstance(accept, str) or (isinstance(accept, tuple) and len(accept) == 2
                                                     and isinstance(accept[1], int | np.integer)) else list(accept)
    out = []
    for a in items:
        if isinstance(a, str):
            out.append(parse_accept(a))
        else:
            host, port = _loopback_address(a)
            out.append((parse_accept(host)[0], port))
    if not out:
        raise InputTypeError("accept: an empty list accepts no controller; give None to accept any")
    return tuple(out)


def _unit(label: Label) -> str:
    if isinstance(label, tuple):
        return "m/s^2" if label[1] <= 3 else "rad/s^2"
    return {"current": "A", "voltage": "V", "force": "N", "coil_velocity": "m/s", "stroke": "m",
            "Fx": "N", "Fy": "N", "Fz": "N", "Mx": "N m", "My": "N m", "Mz": "N m"}.get(label, "m/s^2")


def latency_stats(x: Any) -> dict[str, float]:
    """``n, p50, p95, p99, max, mean`` of the finite values of ``x`` (NaN when empty).

    Examples
    --------
    >>> s = latency_stats([1.0, 2.0, 3.0, float("nan")])
    >>> s["n"], s["p50"], s["max"]
    (3.0, 2.0, 3.0)
    """
    v = np.asarray(x, float)
    v = v[np.isfinite(v)]
    if not v.size:
        nan = math.nan
        return {"n": 0.0, "p50": nan, "p95": nan, "p99": nan, "max": nan, "mean": nan}
    p = np.percentile(v, [50, 95, 99])
    return {"n": float(v.size), "p50": float(p[0]), "p95": float(p[1]), "p99": float(p[2]),
            "max": float(v.max()), "mean": float(v.mean())}


def set_realtime_priority(priority: int) -> str:
    """Run this process under ``SCHED_FIFO`` at ``priority`` (1..99; Linux, needs the
    privilege); returns what was done.  The kernel's RT throttling
    (``/proc/sys/kernel/sched_rt_runtime_us``) still leaves the other processes 5 %.
    """
    prio = _int(priority, "priority")
    if not hasattr(os, "sched_setscheduler"):  # pragma: no cover - not Linux
        return "real-time priority: not available on this platform"
    try:
        os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(min(prio, 99)))
    except (PermissionError, OSError) as err:
        return f"real-time priority: not set ({err})"
    return f"real-time priority: SCHED_FIFO {min(prio, 99)}"


def pretest_gain(plant: Plant, shaker: Shaker | None, controller: SineController) -> float:
    """The controller's pre-test: combined control amplitude per unit drive at the start
    frequency (``|C (i w I - A)^-1 B G|`` of the coupled system, combined by the strategy)
    -- what :func:`~dynmass.timedomain.simulate` uses when the controller has no ``drive0``.

    Examples
    --------
    >>> from dynmass import timedomain as td
    >>> from dynmass.examples.setups import example_setup
    >>> plant, shaker, ctrl = example_setup(20.0, 30.0, n_modes=12, limits=False)
    >>> pretest_gain(plant, shaker, ctrl) > 0
    True
    """
    if not isinstance(controller, SineController):
        raise InputTypeError(f"controller: expected a dm.timedomain.SineController, got {type(controller).__name__}")
    h = coupled_state_space(plant, shaker).frequency_response([controller.sweep.f_start], list(controller.control))[0]
    g = float(controller.combine(np.abs(h), np.angle(h)))
    if not g > 0:
        raise PhysicsError("controller: the control channels do not respond to the drive at the start frequency")
    return g


def _clean_attrs(attrs: dict[str, Any]) -> dict[str, Any]:
    """netCDF attributes from untrusted text: names and strings through :func:`clean_text`
    (a NUL or a lone surrogate would make the writer fail and lose the log), bools as int."""
    out: dict[str, Any] = {}
    for k, v in attrs.items():
        key = re.sub(r"[^A-Za-z0-9_]", "_", clean_text(k, 64))
        if isinstance(v, bool | np.bool_):
            v = int(v)
        elif isinstance(v, str):
            v = clean_text(v, 1000)
        elif not isinstance(v, int | float | np.integer | np.floating):
            continue
        out[key] = v
    return out


class _Chunked:
    """Per-block rows in preallocated chunks (no copy of earlier rows while the clock runs)."""

    def __init__(self, tail: tuple[int, ...], fill: float | None, chunk: int = 4096) -> None:
        self.tail, self.fill, self.chunk = tail, fill, chunk
        self.parts: list[np.ndarray] = []

    def reserve(self, n_rows: int) -> None:
        while len(self.parts) * self.chunk < n_rows:
            shape = (self.chunk, *self.tail)
            self.parts.append(np.empty(shape) if self.fill is None else np.full(shape, self.fill))

    def row(self, j: int) -> np.ndarray:
        c, r = divmod(j, self.chunk)
        if c >= len(self.parts):
            self.reserve((c + 1) * self.chunk)
        return self.parts[c][r]

    def array(self, n_rows: int) -> np.ndarray:
        if n_rows <= 0:
            return np.zeros((0, *self.tail))
        self.reserve(n_rows)
        return np.concatenate(self.parts)[:n_rows].copy()


# per-block scalar columns of the server log
_COLS = ("deadline", "tick_time", "done_time", "drive_arrival", "drive_t_send", "rtt", "drive_seq", "drive_miss",
         "substitute", "response_ready", "response_sent", "stall")
_C = {c: i for i, c in enumerate(_COLS)}

