"""The result containers of a HIL run: :class:`HilResult` (server) and :class:`ControllerResult` (client)."""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np

from ...io._results import ResultMixin
from .. import protocol as P

if TYPE_CHECKING:  # pragma: no cover
    import xarray

from ._common import DEFAULT_MISS_BUDGET, EXIT_CODES, _clean_attrs, latency_stats


# ------------------------------------------------------------------------ result
@dataclass(frozen=True)
class HilResult(ResultMixin):
    """Log and report of one :class:`HilServer` run (one row per block played).

    Times are seconds from ``t0`` (the deadline of tick 0) on the server's monotonic clock,
    except ``drive_t_send`` (the controller's clock, as received).

    Attributes
    ----------
    status, reason : str
        ``completed``, ``controller_stopped``, ``controller_lost``, ``no_controller``,
        ``duration`` or ``interrupted`` (see :data:`EXIT_CODES`) and a sentence.
    columns : dict of ndarray (n_blocks,)
        ``deadline``, ``tick_time``, ``done_time``, ``drive_arrival``, ``drive_t_send``,
        ``rtt``, ``drive_seq`` (-1: missed), ``drive_miss`` (0/1), ``substitute`` (0: the
        block's own DRIVE, 1: bridged by the continuation of an earlier DRIVE, 2: the
        ``on_miss`` substitute), ``response_ready``, ``response_sent``, ``stall`` (lateness absorbed by a
        resynchronisation, 0: none).
    drive : ndarray (n_blocks, n)
        Drive samples played (V), substitutes included.
    response : ndarray (n_blocks, n_channels, n)
        Responses of the served channels.
    counts : dict
        Datagram counters (:data:`COUNTERS`): ``accepted``, ``drive_misses`` (of which ``bridged``), ``late``,
        ``duplicate``, ``reordered``, ``out_of_window``, ``malformed``, ``foreign``, ``unauthorized`` (HELLO
        without the token), ``unexpected``, ``hello`` (repeated), ``bye``, ``bye_unknown`` (BYE without a
        status), ``stalls`` (resynchronisations), ``send_errors``, ``recv_errors``.
    miss_budget, strict : float, bool
        The real-time verdict (:attr:`realtime_met`) and whether :attr:`exit_code` follows it.
    """

    status: str
    reason: str
    fs: float
    block: int
    channels: tuple[str, ...]
    units: tuple[str, ...]
    peer: str
    columns: dict[str, np.ndarray]
    drive: np.ndarray
    response: np.ndarray
    counts: dict[str, int]
    settings: dict[str, Any]
    t_final: float
    peer_bye: dict[str, Any] = field(default_factory=dict)
    last_error: str = ""
    miss_budget: float = DEFAULT_MISS_BUDGET
    strict: bool = False

    @property
    def n_blocks(self) -> int:
        return int(self.drive.shape[0])

    @property
    def period(self) -> float:
        return self.block / self.fs

    @property
    def duration(self) -> float:
        """Simulated time (s)."""
        return self.n_blocks * self.period

    @property
    def real_time_factor(self) -> float:
        """Simulated time / wall time from ``t0`` to the end of the last block (1.0: kept pace)."""
        return self.duration / self.t_final if self.t_final > 0 else math.nan

    @property
    def deadline_miss(self) -> np.ndarray:
        """Ticks whose work ended after the next deadline, or that came after a stall (bool per block)."""
        c = self.columns
        late = c["done_time"] > c["deadline"] + self.period
        return late | (c["stall"] > 0) if "stall" in c else late

    def _stalled_periods(self) -> tuple[np.ndarray, int]:
        stall = self.columns.get("stall", np.zeros(self.n_blocks))
        stalled = stall > 0
        return stalled, int(np.ceil(stall[stalled] / self.period - 1e-9).sum()) if stalled.any() else 0

    @property
    def realtime_misses(self) -> int:
        """Periods that missed real time: deadline misses, a stall of ``S`` s counting ``ceil(S / T)``."""
        stalled, lost = self._stalled_periods()
        return int(np.count_nonzero(self.deadline_miss & ~stalled)) + lost

    @property
    def realtime_miss_pct(self) -> float:
        """``realtime_misses`` in percent of the periods of the run (its blocks and the stalled periods)."""
        periods = self.n_blocks + self._stalled_periods()[1]
        return 100.0 * self.realtime_misses / periods if periods else math.nan

    @property
    def realtime_met(self) -> bool | None:
        """Real-time verdict: ``realtime_miss_pct <= miss_budget`` (None: no block run)."""
        if not self.n_blocks:
            return None
        return self.realtime_miss_pct <= self.miss_budget

    @property
    def exit_code(self) -> int:
        if self.strict and self.status == "completed" and self.realtime_met is False:
            return EXIT_CODES["realtime_not_met"]
        return EXIT_CODES.get(self.status, 1)

    def stats(self) -> dict[str, Any]:
        """Real-time figures: real-time factor, deadline and drive misses, latency distributions (s)."""
        c = self.columns
        nb = max(self.n_blocks, 1)
        dm = int(np.count_nonzero(self.deadline_miss))
        mi = int(np.count_nonzero(c["drive_miss"] > 0))
        return {
            "blocks": self.n_blocks,
            "real_time_factor": self.real_time_factor,
            "deadline_misses": dm,
            "deadline_miss_pct": 100.0 * dm / nb,
            "drive_misses": mi,
            "drive_miss_pct": 100.0 * mi / nb,
            "realtime_misses": self.realtime_misses,
            "realtime_miss_pct": self.realtime_miss_pct,
            "miss_budget_pct": self.miss_budget,
            "realtime": {True: "met", False: "not met", None: "-"}[self.realtime_met],
            "stall_time": float(np.sum(c["stall"])) if "stall" in c else 0.0,
            "rtt": latency_stats(c["rtt"]),
            "lateness": latency_stats(c["tick_time"] - c["deadline"]),
            "compute": latency_stats(c["done_time"] - c["tick_time"]),
        }

    def report(self) -> str:
        """The end-of-run text of ``dynmass hil serve``."""
        s = self.stats()
        T = self.period

        def ms(d: dict[str, float], *keys: str) -> str:
            return " ".join(f"{k} {d[k] * 1e3:.3f}" for k in keys)

        c = self.counts
        lines = [
            f"HIL run: {self.status}{' -- ' + self.reason if self.reason else ''}",
            f"  {self.n_blocks} blocks of {self.block} samples at {self.fs:g} Hz ({T * 1e3:g} ms period, "
            f"{self.duration:.3f} s simulated), {len(self.channels)} channels, controller {self.peer or '-'}",
            f"  real time: {s['realtime'].upper()} ({s['realtime_misses']} periods = {s['realtime_miss_pct']:.3f} % "
            f"missed their deadline or were stalled; budget {self.miss_budget:g} %)",
            f"  real-time factor {s['real_time_factor']:.5f} (simulated / wall time)",
            f"  deadline misses {s['deadline_misses']} ({s['deadline_miss_pct']:.3f} %); stalls {c['stalls']} "
            f"({s['stall_time'] * 1e3:.1f} ms, each resynchronised); tick lateness [ms] "
            + ms(s["lateness"], "p50", "p99", "max"),
            f"  per-block work [ms] {ms(s['compute'], 'p50', 'p99', 'max')} "
            f"({100 * s['compute']['p50'] / T:.1f} % of the period at p50)" if s["compute"]["n"] else "  per-block work: -",
            f"  drive misses {s['drive_misses']} ({s['drive_miss_pct']:.3f} %; {c['bridged']} bridged by a "
            f"continuation), late {c['late']}, duplicate "
            f"{c['duplicate']}, reordered {c['reordered']}, out of window {c['out_of_window']}, malformed "
            f"{c['malformed']}, foreign {c['foreign']}, unauthorized {c['unauthorized']}, unexpected "
            f"{c['unexpected']}, BYE {c['bye']} (without a status: {c['bye_unknown']})",
            f"  round-trip latency [ms] (n = {int(s['rtt']['n'])}) " + ms(s["rtt"], "p50", "p95", "p99", "max"),
        ]
        return "\n".join(lines)

    def __repr__(self) -> str:
        s = self.stats()
        return (f"HilResult({self.status}, {self.n_blocks} blocks x {self.block} at {self.fs:g} Hz, RTF "
                f"{s['real_time_factor']:.4f}, deadline misses {s['deadline_misses']}, drive misses "
                f"{s['drive_misses']}, RTT p99 {s['rtt']['p99'] * 1e3:.3g} ms)")

    def to_xarray(self) -> xarray.Dataset:
        """The run log as an :class:`xarray.Dataset` (dims ``block``, ``channel``, ``sample``)."""
        import xarray as xr

        T = self.period
        cols = self.columns
        data: dict[str, Any] = {
            "drive": (("block", "sample"), self.drive, {"units": "V", "long_name": "drive played (substitutes included)"}),
            "response": (("block", "channel", "sample"), self.response),
        }
        desc = {
            "deadline": "tick deadline", "tick_time": "tick start", "done_time": "end of the tick's work",
            "drive_arrival": "arrival of the drive played (NaN: missed)",
            "drive_t_send": "t_send of the drive played (controller clock)",
            "rtt": "arrival of the drive - ready time of the response it answers",
            "response_ready": "response of the block ready (its t_send)", "response_sent": "response datagram sent",
            "stall": "lateness of the tick absorbed by a resynchronisation of the clock (0: none)",
        }
        for k, v in cols.items():
            if k in ("drive_seq", "drive_miss", "substitute"):
                data[k] = (("block",), v.astype(np.int64))
            else:
                data[k] = (("block",), v, {"units": "s", "long_name": desc[k]})
        data["deadline_miss"] = (("block",), self.deadline_miss.astype(np.int8))
        st = self.stats()
        attrs: dict[str, Any] = {
            "title": "dynmass real-time HIL run log", "protocol_version": P.VERSION, "fs": self.fs,
            "block_samples": self.block, "status": self.status, "reason": self.reason, "peer": self.peer,
            "real_time_factor": st["real_time_factor"], "deadline_misses": st["deadline_misses"],
            "drive_misses": st["drive_misses"], "t_final": self.t_final, "last_error": self.last_error,
            "realtime": st["realtime"], "realtime_misses": st["realtime_misses"], "miss_budget_pct": self.miss_budget,
            "strict": int(self.strict), "exit_code": self.exit_code,
            **{f"count_{k}": int(v) for k, v in self.counts.items()},
            **{f"rtt_{k}": float(v) for k, v in st["rtt"].items()},
            **{f"compute_{k}": float(v) for k, v in st["compute"].items()},
            **{f"setting_{k}": v for k, v in self.settings.items() if isinstance(v, int | float | str)},
            **{f"peer_bye_{k}": v for k, v in self.peer_bye.items() if isinstance(v, int | float | str)},
        }
        attrs = _clean_attrs(attrs)
        return xr.Dataset(
            data,
            coords={"block": np.arange(self.n_blocks), "channel": list(self.channels),
                    "units": ("channel", list(self.units)), "sample": np.arange(self.block),
                    "block_time": ("block", np.arange(self.n_blocks) * T, {"units": "s"})},
            attrs=attrs,
        )


@dataclass(frozen=True)
class ControllerResult(ResultMixin):
    """What :class:`HilController` saw and did, per block.

    Attributes
    ----------
    status, reason : str
        ``completed``, ``aborted`` (the test aborted and ramped down), ``server_lost``,
        ``server_stopped``, ``no_server``, ``rejected`` or ``interrupted``.
    records : dict of ndarray
        The :class:`~dynmass.timedomain.SineController` records of the blocks measured
        (``freq``, ``reference``, ``control``, ``error_db``, ``amplitude`` ...).
    sent_amplitude : ndarray (n_blocks,)
        Drive amplitude sent for each block (NaN: not sent; a ramp: its start value).
    arrival, filled : ndarray (n_blocks,)
        Arrival time of each RESPONSE (s from the first one; NaN if lost) and whether
        the block was filled in by prediction because its RESPONSE was lost.
    counts : dict
        ``responses``, ``lost`` (filled), ``stale`` (late / duplicate / reordered older
        blocks dropped), ``malformed``, ``foreign``, ``unexpected``, ``drives_sent``.
    """

    status: str
    reason: str
    fs: float
    block: int
    lead: int
    delay: int
    n_blocks: int
    records: dict[str, np.ndarray]
    sent_amplitude: np.ndarray
    arrival: np.ndarray
    work: np.ndarray
    filled: np.ndarray
    counts: dict[str, int]
    settings: dict[str, Any]
    server_bye: dict[str, Any] = field(default_factory=dict)

    @property
    def exit_code(self) -> int:
        return EXIT_CODES.get(self.status, 1)

    @property
    def n_updates(self) -> int:
        return int(self.records["control"].size) if self.records else 0

    def control_error_db(self, grace: float | None = None) -> np.ndarray:
        """``20 log10(control / reference)`` of the valid updates after ``grace`` s."""
        r = self.records
        if not r:
            return np.zeros(0)
        g = self.settings.get("grace", 0.0) if grace is None else grace
        ok = r["valid"] & (r["time"] > g) & np.isfinite(r["error_db"])
        return r["error_db"][ok]

    def __repr__(self) -> str:
        e = self.control_error_db()
        err = f"{np.abs(e).max():.3f} dB" if e.size else "-"
        return (f"ControllerResult({self.status}, {self.n_updates}/{self.n_blocks} blocks, lead {self.lead}, "
                f"delay {self.delay}, max |control error| {err}, lost {self.counts.get('lost', 0)}, "
                f"stale {self.counts.get('stale', 0)})")

    def to_xarray(self) -> xarray.Dataset:
        import xarray as xr

        r = self.records
        nu = self.n_updates
        data: dict[str, Any] = {
            "sent_amplitude": (("block",), self.sent_amplitude, {"units": "V"}),
            "response_arrival": (("block",), self.arrival, {"units": "s"}),
            "work_time": (("block",), self.work, {"units": "s"}),
            "filled": (("block",), self.filled.astype(np.int8)),
        }
        for k in ("freq", "reference", "control", "error_db", "drive", "command", "correction_db", "notch_db"):
            if k in r:
                v = np.full(self.n_blocks, np.nan)
                v[:nu] = r[k]
                data[k] = (("block",), v)
        for k in ("valid", "alarm"):
            if k in r:
                v = np.zeros(self.n_blocks, np.int8)
                v[:nu] = r[k]
                data[k] = (("block",), v)
        attrs: dict[str, Any] = {"title": "dynmass HIL controller log", "status": self.status, "reason": self.reason,
                                 "fs": self.fs, "block_samples": self.block, "lead": self.lead, "delay": self.delay,
                                 **{f"count_{k}": int(v) for k, v in self.counts.items()},
                                 **{f"setting_{k}": v for k, v in self.settings.items() if isinstance(v, int | float | str)},
                                 **{f"server_bye_{k}": v for k, v in self.server_bye.items()
                                    if isinstance(v, int | float | str)}}
        return xr.Dataset(data, coords={"block": np.arange(self.n_blocks)}, attrs=_clean_attrs(attrs))
