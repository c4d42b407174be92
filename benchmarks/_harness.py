"""Shared timing harness of the benchmarks (issue 22).

Every benchmark times three things in the same run: dynmass, its *floor* (the bare
numpy of the same arithmetic written plainly) and, where there is one, a peer.  The
candidates are timed **interleaved** (run 1 of each, then run 2 of each, ...) so that
a change of machine load hits all of them alike, and the best of ``repeat`` runs is
kept.  The peak traced memory of each is measured in a separate call under
:mod:`tracemalloc` (tracing slows the code down, so it never overlaps the timing).
The load average is printed before and after: on a shared machine the ratios are what
counts, not the absolute times.
"""

from __future__ import annotations

import contextlib
import multiprocessing as mp
import os
import time
import tracemalloc
from collections.abc import Callable, Iterator
from typing import Any


def load_average() -> str:
    """The 1-minute load average and the core count, as printed beside every figure."""
    try:
        la = os.getloadavg()[0]
    except (AttributeError, OSError):
        return "load average n/a"
    return f"load average {la:.1f} on {os.cpu_count()} cores"


def _spin(core: int) -> None:
    """The competing job: a busy loop pinned to ``core``."""
    os.sched_setaffinity(0, {core})
    while True:
        pass


@contextlib.contextmanager
def busy_core(on: bool = True, core: int = 0, settle: float = 0.5) -> Iterator[None]:
    """Keep one core busy (a spawned process spinning on ``core``) while the block runs.

    The "other core busy" condition of the issue-22 targets; ``on=False`` does nothing.
    ``settle`` seconds are given to the spawned interpreter to start spinning.
    """
    if not on:
        yield
        return
    hog = mp.get_context("spawn").Process(target=_spin, args=(core,), daemon=True)
    hog.start()
    time.sleep(settle)
    try:
        yield
    finally:
        hog.terminate()
        hog.join()


def peak_memory(fn: Callable[[], Any]) -> int:
    """Peak bytes traced by :mod:`tracemalloc` during one call of ``fn``."""
    tracemalloc.start()
    try:
        fn()
        return tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()


def interleaved(cands: dict[str, Callable[[], Any]], repeat: int = 5, memory: bool = True) -> dict[str, dict[str, Any]]:
    """Time the candidates interleaved, best of ``repeat``; also their traced peak memory.

    Returns ``{name: {"best": s, "times": [...], "out": last result, "peak": bytes}}``.
    """
    res: dict[str, dict[str, Any]] = {k: {"times": [], "out": None} for k in cands}
    for _ in range(repeat):
        for name, fn in cands.items():
            t0 = time.perf_counter()
            out = fn()
            res[name]["times"].append(time.perf_counter() - t0)
            res[name]["out"] = out
    for name, fn in cands.items():
        res[name]["best"] = min(res[name]["times"])
        res[name]["peak"] = peak_memory(fn) if memory else None
    return res


def report(title: str, res: dict[str, dict[str, Any]], ours: str = "dynmass", floor: str = "floor",
           peer: str | None = None, unit: float = 1e3, unit_name: str = "ms") -> dict[str, float]:
    """Print the best times, peaks and the ratios dynmass/floor and peer/dynmass; return them."""
    print(f"{title}  [{load_average()}]")
    for name, r in res.items():
        pk = "" if r["peak"] is None else f"   peak {r['peak'] / 2**20:8.1f} MiB"
        spread = max(r["times"]) / r["best"]
        print(f"  {name:<34} best {r['best'] * unit:9.1f} {unit_name}  (worst/best {spread:4.1f}){pk}")
    out = {"dynmass_over_floor": res[ours]["best"] / res[floor]["best"]}
    line = f"  dynmass/floor = {out['dynmass_over_floor']:.2f}"
    if peer is not None and peer in res:
        out["peer_over_dynmass"] = res[peer]["best"] / res[ours]["best"]
        line += f"   peer/dynmass = {out['peer_over_dynmass']:.1f}x ({peer})"
    print(line)
    return out
