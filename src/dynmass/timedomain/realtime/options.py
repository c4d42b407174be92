"""The link options shared by :class:`HilServer` and :class:`HilController`, and the
``on_miss`` policies of the server.

:class:`LinkOptions` groups the knobs of the UDP link (one frozen dataclass instead of
flat keywords on both ends); each end reads the fields that concern it (the server:
``latency``, ``timeout``, ``window``, ``spin``, ``float64``; the controller:
``latency``, ``timeout``, ``float64``, ``lead``, ``spare``).  The flat keywords are kept
for one release under a :class:`DeprecationWarning` (:func:`link_from_legacy`).

An ``on_miss`` policy makes the substitute of a missing drive block: it is called with
the last played block ``last_played``, the last received block ``last_good``, the
linear ramp ``ramp = (1..n) / n`` over the block, the length ``miss_run`` of the run of
missing blocks and ``timeout_blocks``, and returns the ``n`` samples to play.  A new
policy is one entry of :data:`ON_MISS_POLICIES`.

Examples
--------
>>> link = LinkOptions(latency=1e-3, lead=2)
>>> link.latency, link.lead, link.timeout
(0.001, 2, 2.0)
>>> import numpy as np
>>> ramp = np.arange(1, 5) / 4
>>> ON_MISS_POLICIES["zero"](np.ones(4), np.ones(4), ramp, 1, 10)
array([0.75, 0.5 , 0.25, 0.  ])
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, fields, replace
from typing import Any

import numpy as np

from ..._legacy import options_from_flat
from ...errors import PhysicsError
from ._common import DEFAULT_TIMEOUT, MAX_SPARE, _int, _num

__all__ = ["LINK_FIELDS", "ON_MISS", "ON_MISS_POLICIES", "LinkOptions", "link_from_legacy"]


@dataclass(frozen=True)
class LinkOptions:
    """Options of the UDP link between a :class:`HilServer` and its controller.

    Parameters
    ----------
    latency : float
        Extra delay (s) before each datagram leaves (latency injection), on the end that
        is given these options.
    timeout : float
        Server: the controller is lost after ``timeout`` s of missing drives and no DRIVE
        datagram; controller: no RESPONSE for that long -> ``server_lost``.
    window : int
        Server: drive blocks accepted ahead of the next latched one.
    spin : float
        Server: busy-wait before each deadline (s) after the ``select`` sleep.
    float64 : bool
        Send float64 payloads (default float32).
    lead : int
        Controller: blocks ahead the drive is sent (the round-trip budget in blocks).
    spare : int, optional
        Controller: continuation blocks appended to every DRIVE (None: 200 ms worth, at
        most ``MAX_SPARE``; 0 disables).

    Examples
    --------
    >>> LinkOptions(window=64).replace(float64=True).float64
    True
    """

    latency: float = 0.0
    timeout: float = DEFAULT_TIMEOUT
    window: int = 256
    spin: float = 2e-4
    float64: bool = False
    lead: int = 1
    spare: int | None = None

    def __post_init__(self) -> None:
        set_ = object.__setattr__
        set_(self, "latency", _num(self.latency, "latency", allow_zero=True))
        set_(self, "timeout", _num(self.timeout, "timeout"))
        set_(self, "window", _int(self.window, "window"))
        set_(self, "spin", _num(self.spin, "spin", allow_zero=True))
        set_(self, "float64", bool(self.float64))
        set_(self, "lead", _int(self.lead, "lead"))
        if self.spare is not None:
            set_(self, "spare", _int(self.spare, "spare", 0))
            if self.spare > MAX_SPARE:
                raise PhysicsError(f"spare: at most {MAX_SPARE} continuation blocks, got {self.spare}")

    def replace(self, **changes: Any) -> LinkOptions:
        """A copy with ``changes`` (validated again)."""
        return replace(self, **changes)


LINK_FIELDS = tuple(f.name for f in fields(LinkOptions))


def link_from_legacy(owner: str, link: LinkOptions | None, legacy: dict[str, Any],
                     allowed: tuple[str, ...]) -> LinkOptions:
    """The :class:`LinkOptions` of ``owner`` from ``link`` or the deprecated flat keywords.

    ``legacy`` holds the extra keywords given to ``owner``; the names in ``allowed`` are
    moved into the options with a :class:`DeprecationWarning`; any other name, or flat
    keywords together with ``link``, is refused (:func:`dynmass._legacy.options_from_flat`,
    shared with the option groups of :class:`~dynmass.timedomain.SineController`).

    Examples
    --------
    >>> import warnings
    >>> with warnings.catch_warnings():
    ...     warnings.simplefilter("ignore")
    ...     link_from_legacy("HilServer", None, {"window": 8}, ("window",)).window
    8
    """
    return options_from_flat(owner, {"link": LinkOptions}, {"link": link}, legacy, dict.fromkeys(allowed, "link"),
                             "dm.timedomain.realtime")["link"]


# ----------------------------------------------------------------- on_miss policies
MissPolicy = Callable[[np.ndarray, np.ndarray, np.ndarray, int, int], np.ndarray]


def _miss_zero(last_played: np.ndarray, last_good: np.ndarray, ramp: np.ndarray, miss_run: int,
               timeout_blocks: int) -> np.ndarray:
    """The last played sample ramped linearly to zero over the block."""
    return last_played[-1] * (1.0 - ramp)


def _miss_hold(last_played: np.ndarray, last_good: np.ndarray, ramp: np.ndarray, miss_run: int,
               timeout_blocks: int) -> np.ndarray:
    """The last received block repeated, faded linearly to zero over ``timeout``."""
    env = np.clip(1.0 - (miss_run - 1 + ramp) / timeout_blocks, 0.0, 1.0)
    return last_good * env


#: name -> substitute of a missing drive block (see the module notes)
ON_MISS_POLICIES: dict[str, MissPolicy] = {"zero": _miss_zero, "hold": _miss_hold}

#: what replaces a missing drive block (the names of :data:`ON_MISS_POLICIES`)
ON_MISS = tuple(ON_MISS_POLICIES)
