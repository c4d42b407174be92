"""Real-time hardware in the loop: the simulated shaker + spacecraft paced to the wall clock.

The paper's last section closed the loop of "the actual sweep oscillator and
servocontrol system" through a *real-time* analog computer simulating the structure, the
exciter and the amplifier.  :class:`HilServer` is that analog computer: the coupled plant
and shaker electrics (:class:`~dynmass.timedomain.simulate.Rig`, exact ZOH stepping) are
advanced one block per tick of the wall clock, and exchange drive and response samples
with an *external* controller over UDP (:mod:`~dynmass.timedomain.protocol`).
:class:`HilController` runs the built-in :class:`~dynmass.timedomain.SineController` as
such an external controller, in another process, so that the loop closes through real
sockets.

Timing model (block period ``T = n / fs``, tick ``k`` at ``t0 + k T``):

* at tick ``k`` the server (1) sends the RESPONSE of block ``k - 1`` (its samples span
  ``[t_{k-1}, t_k)``, so they are complete), (2) reads the datagrams that arrived,
  (3) *latches* the DRIVE of block ``k`` (to be played over ``[t_k, t_{k+1})``) --
  missing: a *drive miss*, replaced as set by ``on_miss`` -- and (4) advances the plant
  over block ``k``;
* a controller that receives RESPONSE ``k - 1`` answers with the DRIVE of block
  ``k + L`` (``L >= 1``: the *lead*), which the server needs at tick ``k + L``: the
  round-trip budget is ``L T`` minus the server's own work;
* a DRIVE may carry the continuation of the signal (``spare`` blocks): played when the
  following DRIVEs are missing, it bridges a stall of the controller without a step in
  the drive (the built-in controller sends 200 ms of it by default); when it runs out
  and no newer DRIVE has come, the server waits for the drive (up to ``timeout``) and
  resynchronises its clock (a counted stall) rather than play a substitute;
* the built-in controller with ``delay = d`` blocks (the estimate of block ``k`` first
  used in block ``k + 1 + d``) is reproduced exactly when ``L <= d``: it runs with
  ``d - L`` internal blocks of delay and the link supplies the other ``L``.  The
  effective delay is ``max(d, L)`` -- the loop's stability limit is
  :func:`~dynmass.timedomain.stability_limit` of it.

Pacing: absolute deadlines on :func:`time.perf_counter` (no drift), the server sleeps in
``select`` (waking for datagrams, time-stamping them on arrival) until ``spin`` before
the deadline, then spins; one block per deadline, late ticks run back to back (never
skipped) unless a tick is later than ``resync`` (a stall: the schedule is re-anchored,
counted); a tick whose work ends after the next deadline is a *deadline miss*.  The
garbage collector is off during the run.  ``Rig.advance`` for 10 samples of the 61-state
example takes ~40 us, well below the 1 ms period of 10-sample blocks at 10 kHz.

Examples
--------
>>> import threading
>>> from dynmass import timedomain as td
>>> from dynmass.examples.setups import example_setup
>>> plant, shaker, ctrl = example_setup(20.0, 22.0, rate=60.0, n_modes=12, limits=False)
>>> server = HilServer(plant, shaker, fs=2000.0, block=20, channels=ctrl.channels, wait=10.0)
>>> th = threading.Thread(target=server.run); th.start()
>>> client = HilController(ctrl.replace(delay=2), server.address, link=LinkOptions(lead=2),
...                        gain=pretest_gain(plant, shaker, ctrl))
>>> res = client.run(); th.join(10.0)
>>> res.status, server.result.status
('completed', 'completed')
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

from ..controller import SineController
from ..plant import Plant
from ..shaker import Shaker
from ._common import (
    AUTO_SPARE_TIME,
    COUNTERS,
    DEFAULT_COMPRESSION,
    DEFAULT_MISS_BUDGET,
    DEFAULT_RESYNC,
    DEFAULT_TIMEOUT,
    EXIT_CODES,
    MAX_SPARE,
    clean_text,
    latency_stats,
    new_token,
    parse_accept,
    pretest_gain,
    set_realtime_priority,
)
from .client import HilController
from .options import LINK_FIELDS, ON_MISS, ON_MISS_POLICIES, LinkOptions
from .results import ControllerResult, HilResult
from .server import HilServer

__all__ = [
    "COUNTERS",
    "ControllerResult",
    "DEFAULT_COMPRESSION",
    "DEFAULT_MISS_BUDGET",
    "DEFAULT_RESYNC",
    "DEFAULT_TIMEOUT",
    "EXIT_CODES",
    "HilController",
    "HilResult",
    "HilServer",
    "AUTO_SPARE_TIME",
    "MAX_SPARE",
    "LinkOptions",
    "ON_MISS",
    "ON_MISS_POLICIES",
    "latency_stats",
    "pretest_gain",
    "run_pair",
    "clean_text",
    "new_token",
    "parse_accept",
    "set_realtime_priority",
]


def run_pair(plant: Plant, shaker: Shaker | None, controller: SineController, fs: float, *, lead: int = 1,
             channels: Sequence[Any] | None = None, server_options: dict[str, Any] | None = None,
             controller_options: dict[str, Any] | None = None) -> tuple[HilResult, ControllerResult]:
    """Server in a thread and controller in this thread, on loopback (a convenience for
    scripts and tests; the two ends share the GIL, so use 5-10 ms blocks).

    The block is the controller's update interval times ``fs``; the pre-test gain comes
    from :func:`pretest_gain` unless the controller has ``drive0``.  ``server_options`` /
    ``controller_options`` go to :class:`HilServer` / :class:`HilController` (the
    :class:`LinkOptions` fields among ``controller_options`` go into its ``link``).

    Returns
    -------
    (HilResult, ControllerResult)

    Examples
    --------
    >>> from dynmass import timedomain as td
    >>> from dynmass.examples.setups import example_setup
    >>> plant, shaker, ctrl = example_setup(20.0, 21.0, rate=60.0, n_modes=12, limits=False)
    >>> srv, res = run_pair(plant, shaker, ctrl.replace(delay=2), 2000.0, lead=2)
    >>> srv.status, res.status, srv.n_blocks
    ('completed', 'completed', 8)
    """
    import threading

    n = controller.block_length(float(fs))
    server = HilServer(plant, shaker, fs, n, controller.channels if channels is None else channels,
                       **(server_options or {}))
    try:
        th = threading.Thread(target=server.run, name="dynmass-hil-server", daemon=True)
        th.start()
        gain = None if controller.drive0 is not None else pretest_gain(plant, shaker, controller)
        copts = dict(controller_options or {})
        link = copts.pop("link", None) or LinkOptions()
        link = link.replace(lead=lead, **{k: copts.pop(k) for k in list(copts) if k in LINK_FIELDS})
        client = HilController(controller, server.address, gain=gain, link=link, **copts)
        cres = client.run()
        th.join(server.wait + server.max_duration + 10.0)
    finally:
        server.close()
    if server.result is None:  # pragma: no cover - the thread is still running (it never should)
        raise RuntimeError("run_pair: the server did not finish")
    return server.result, cres
