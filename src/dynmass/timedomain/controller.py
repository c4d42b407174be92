"""Digital sine vibration controller: sweep oscillator, amplitude estimation, compression, limits.

A block-based controller like the "actual sweep oscillator and servocontrol system"
the paper connected to its analog simulation (closed-loop section):

* **Oscillator** (:class:`SineSweep`, :class:`SineDwell`): logarithmic sweep
  ``f(t) = f1 2^(R t / 60)`` (``R`` in oct/min, duration ``T = 60 log2(f2/f1) / R``) or
  linear ``f(t) = f1 + r t`` (``r`` in Hz/s); the phase is the exact integral
  ``theta(t) = 2 pi int_0^t f``, evaluated at absolute sample times, so the drive is
  phase-continuous across control blocks by construction.
* **Amplitude estimation** (:class:`AmplitudeEstimator`): tracking filter (demodulation
  ``z = y e^(-i theta)`` with the drive phase, then a low-pass proportional to the
  frequency -- a synchronous average over ``cycles`` periods, or an ``order``-pole
  low-pass of bandwidth ``bandwidth * f``; amplitude ``2 |z|``), or peak, RMS
  (``sqrt(2) rms``) and average (``pi/2 mean|y|``) over the last ``cycles`` periods.
* **Multi-channel strategy**: average, max, min or weighted average of the control
  amplitudes, or ``"vector"`` (amplitude of the complex mean, tracking only).
* **Compression**: the drive ``a`` (controller output, V) is corrected once per update
  in dB, ``a <- a 10^(c e / 20)`` with ``e = 20 log10(ref / control)`` and ``c`` the
  compression fraction, optionally limited to ``max_rate`` dB/s (and never more than
  :data:`MAX_STEP_DB` per update).  This is an integral
  update; with ``d`` updates of pure delay it is stable for ``0 < c < c_max(d)``
  (:func:`stability_limit`).
* **Limit channels with notching**: each :class:`Limit` whose amplitude would exceed
  its level bounds the correction, ``e = min(e_control, e_limit_k)`` -- the control
  channel is notched below the reference.
* **Alarm and abort**: control deviation beyond ``alarm_db`` / ``abort_db`` (or a
  limit channel above its level by its own margins) raises an alarm or aborts the run
  with a linear drive shut-down ramp of ``shutdown`` seconds.
* **Timing**: the control update interval ``update`` (s) is the block length; the drive
  of block ``k + 1 + delay`` is the first to use the estimate of block ``k``.

The controller is driven block by block -- :meth:`SineController.start` returns the
first :class:`DriveBlock`, :meth:`SineController.step` takes the measured block and
returns the next -- so the same object runs against the simulated plant
(:func:`dynmass.timedomain.simulate`) or a paced, real-time loop.
"""

from __future__ import annotations

import dataclasses
import math
from collections import deque
from collections.abc import Callable, Sequence
from dataclasses import dataclass, replace
from typing import Any

import numpy as np
from scipy.signal import lfilter

from .. import channels as _channels
from .._validate import check_allocation
from ..errors import InputTypeError, PhysicsError, ShapeError
from .control_options import GROUPS, AlarmOptions, DriveOptions, EstimatorOptions, LoopOptions, groups_from_legacy
from .plant import Label, _as_label, channel_name, label_list

__all__ = [
    "AmplitudeEstimator",
    "DriveBlock",
    "ESTIMATORS",
    "Limit",
    "STRATEGIES",
    "SineController",
    "SineDwell",
    "SineSweep",
    "stability_limit",
]

ESTIMATORS = ("tracking", "peak", "rms", "average")
#: hard cap on one drive correction (dB): keeps an unstable loop finite (what DAC / amplifier ranges do)
MAX_STEP_DB = 20.0
#: the multi-channel strategies: the names of the registry dm.channels.STRATEGIES (one home)
STRATEGIES = tuple(_channels.STRATEGIES)
_LN2 = math.log(2.0)


def _num(x: Any, name: str, *, positive: bool = True, allow_zero: bool = False) -> float:
    try:
        v = float(x)
    except (TypeError, ValueError):
        raise InputTypeError(f"{name}: expected a number, got {x!r}") from None
    if not math.isfinite(v):
        raise PhysicsError(f"{name}: must be finite, got {v!r}")
    if positive and (v < 0 or (v == 0 and not allow_zero)):
        raise PhysicsError(f"{name}: expected a value {'>= 0' if allow_zero else '> 0'}, got {v:g}")
    return v


# ------------------------------------------------------------------- oscillators
@dataclass(frozen=True)
class SineSweep:
    """Phase-continuous sine sweep.

    Parameters
    ----------
    f_start, f_end : float
        Start and end frequencies in Hz (> 0); ``f_end < f_start`` sweeps down.
    rate : float
        Sweep rate: octaves per minute (``spacing="log"``) or Hz per second
        (``"linear"``).
    spacing : {"log", "linear"}

    Notes
    -----
    Log: ``f(t) = f1 2^(s R t / 60)``, ``theta(t) = 2 pi f1 60 / (s R ln 2) (2^(s R t/60) - 1)``,
    ``T = 60 |log2(f2 / f1)| / R``.  Linear: ``f = f1 + s r t``,
    ``theta = 2 pi (f1 t + s r t^2 / 2)``, ``T = |f2 - f1| / r`` (``s = +-1``).

    Examples
    --------
    >>> sw = SineSweep(5.0, 100.0, 2.0)
    >>> round(sw.duration, 3), round(float(sw.freq(sw.duration)), 9)
    (129.658, 100.0)
    """

    f_start: float
    f_end: float
    rate: float
    spacing: str = "log"

    def __post_init__(self) -> None:
        _num(self.f_start, "f_start")
        _num(self.f_end, "f_end")
        _num(self.rate, "rate")
        if self.spacing not in ("log", "linear"):
            raise InputTypeError(f"spacing: expected 'log' (oct/min) or 'linear' (Hz/s), got {self.spacing!r}")
        if self.f_start == self.f_end:
            raise PhysicsError("f_end: equals f_start; use SineDwell for a fixed frequency")

    @property
    def _sign(self) -> float:
        return 1.0 if self.f_end > self.f_start else -1.0

    @property
    def duration(self) -> float:
        """Sweep time in s: ``60 |log2(f_end / f_start)| / rate`` or ``|f_end - f_start| / rate``."""
        if self.spacing == "log":
            return 60.0 * abs(math.log2(self.f_end / self.f_start)) / self.rate
        return abs(self.f_end - self.f_start) / self.rate

    @property
    def f_min(self) -> float:
        return min(self.f_start, self.f_end)

    @property
    def f_max(self) -> float:
        return max(self.f_start, self.f_end)

    def freq(self, t: Any) -> np.ndarray:
        """Instantaneous frequency (Hz) at times ``t`` (s)."""
        t = np.asarray(t, float)
        if self.spacing == "log":
            return self.f_start * np.exp2(self._sign * self.rate * t / 60.0)
        return self.f_start + self._sign * self.rate * t

    def phase(self, t: Any) -> np.ndarray:
        """Oscillator phase ``theta(t) = 2 pi int_0^t f`` in rad (exact, no accumulation)."""
        t = np.asarray(t, float)
        if self.spacing == "log":
            k = self._sign * self.rate * _LN2 / 60.0
            return 2 * np.pi * self.f_start * np.expm1(k * t) / k
        return 2 * np.pi * (self.f_start * t + 0.5 * self._sign * self.rate * t * t)

    def replace(self, **changes: Any) -> SineSweep:
        return replace(self, **changes)


@dataclass(frozen=True)
class SineDwell:
    """Sine at a fixed frequency for ``duration`` s (``theta = 2 pi f t``).

    Examples
    --------
    >>> SineDwell(40.0, 2.0).freq(1.0).item()
    40.0
    """

    frequency: float
    duration: float

    def __post_init__(self) -> None:
        _num(self.frequency, "frequency")
        _num(self.duration, "duration")

    @property
    def f_start(self) -> float:
        return self.frequency

    @property
    def f_end(self) -> float:
        return self.frequency

    @property
    def f_min(self) -> float:
        return self.frequency

    @property
    def f_max(self) -> float:
        return self.frequency

    def freq(self, t: Any) -> np.ndarray:
        return np.full(np.shape(t), float(self.frequency))

    def phase(self, t: Any) -> np.ndarray:
        return 2 * np.pi * self.frequency * np.asarray(t, float)

    def replace(self, **changes: Any) -> SineDwell:
        return replace(self, **changes)


Oscillator = SineSweep | SineDwell


def _level_function(level: Any, name: str) -> Callable[[np.ndarray], np.ndarray]:
    """A reference / limit level: number, callable of frequency (e.g. dm.SineProfile)."""
    if callable(level):
        return lambda f: np.broadcast_to(np.asarray(level(f), float), np.shape(f))
    v = _num(level, name)
    return lambda f: np.full(np.shape(f), v)


# ------------------------------------------------------------------------ limits
@dataclass(frozen=True)
class Limit:
    """A limit (notching) channel.

    Parameters
    ----------
    channel : DOF or str
        Output label (e.g. ``"My"``, ``(201, 3)``).
    level : float or callable
        Limit amplitude (or a function of frequency in Hz, e.g. :class:`dynmass.SineProfile`).
    notch : bool
        Bound the drive correction so that the channel stays at its level (notching).
        ``False``: monitor only (alarm / abort).
    alarm_db, abort_db : float, optional
        Margins above ``level`` for an alarm / an abort (default: the controller's).

    Examples
    --------
    >>> Limit("My", 8e3).channel
    'My'
    """

    channel: Any
    level: Any
    notch: bool = True
    alarm_db: float | None = None
    abort_db: float | None = None

    def __post_init__(self) -> None:
        object.__setattr__(self, "channel", _as_label(self.channel, "limits.channel"))
        _level_function(self.level, f"limits[{channel_name(self.channel)}].level")
        for nm in ("alarm_db", "abort_db"):
            v = getattr(self, nm)
            if v is not None:
                _num(v, nm)


# --------------------------------------------------------------------- estimator
class AmplitudeEstimator:
    """Per-channel sine amplitude from blocks of samples (peak-equivalent amplitudes).

    Parameters
    ----------
    kind : {"tracking", "peak", "rms", "average"}
    cycles : float
        Window in periods of the current frequency (tracking without ``bandwidth``,
        peak, rms, average).
    bandwidth : float, optional
        Tracking only: use an ``order``-pole low-pass with corner ``bandwidth * f``
        (a fraction of the frequency) instead of the synchronous average.
    order : int
        Poles of that low-pass.

    Notes
    -----
    Tracking: ``z = y e^(-i theta)``; for ``y = A sin(theta + phi)`` the low-passed
    ``z`` tends to ``A e^(i phi) / (2 i)``, so the amplitude is ``2 |z|`` and the phase
    ``angle(2 i z)``; harmonics ``m theta`` land at ``(m +- 1) f`` and are removed by the
    low-pass (exactly, for the average over whole periods of a steady sine), while a peak
    detector sees them.

    Examples
    --------
    >>> import numpy as np
    >>> fs, f = 1000.0, 20.0
    >>> th = 2 * np.pi * f * np.arange(200) / fs
    >>> y = np.sin(th + 0.3) - 0.3 * np.sin(3 * th)
    >>> est = AmplitudeEstimator("tracking"); est.reset(1, fs, f)
    >>> round(float(est.update(y[None], th, f)[0][0]), 6)
    1.0
    >>> est = AmplitudeEstimator("peak"); est.reset(1, fs, f)
    >>> float(est.update(y[None], th, f)[0][0]) > 1.2
    True
    """

    def __init__(self, kind: str = "tracking", cycles: float = 1.0, bandwidth: float | None = None, order: int = 2) -> None:
        if kind not in ESTIMATORS:
            raise InputTypeError(f"estimator: expected one of {ESTIMATORS}, got {kind!r}")
        self.kind = kind
        self.cycles = _num(cycles, "cycles")
        self.bandwidth = None if bandwidth is None else _num(bandwidth, "bandwidth")
        if self.bandwidth is not None and kind != "tracking":
            raise InputTypeError("bandwidth: only the tracking estimator has a low-pass bandwidth")
        if isinstance(order, bool) or not isinstance(order, (int, np.integer)) or not 1 <= order <= 8:
            raise InputTypeError(f"order: expected an integer 1..8, got {order!r}")
        self.order = int(order)
        self._fs = 0.0

    def reset(self, n_channels: int, fs: float, f_min: float, block: int = 1) -> None:
        """Clear the state for ``n_channels`` at sample rate ``fs``; windows up to ``f_min`` Hz.

        ``block`` is the largest block that will be fed at once.
        """
        self._fs = float(fs)
        self._nch = int(n_channels)
        self._wmax = max(1, math.ceil(self.cycles * fs / f_min))
        self._hmax = max(self._wmax + 2, int(block)) + 1
        dtype = complex if self.kind == "tracking" else float
        # peak: a plain buffer of the last samples; sums: a ring of running cumulative sums,
        # so that the sum over the last W samples is one subtraction (O(block) per update)
        self._buf = np.zeros((self._nch, self._hmax), float if self.kind == "peak" else dtype)
        self._ctot = np.zeros(self._nch, dtype)
        self._seen = 0
        self._lp = np.zeros((self.order, self._nch), complex)

    def window(self, f: float) -> int:
        """Samples in the averaging window at frequency ``f``."""
        return int(min(self._wmax, max(1, round(self.cycles * self._fs / f))))

    def update(self, y: np.ndarray, theta: np.ndarray, f: float, demod: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray, bool]:
        """Feed one block ``y`` (n_ch, n) with the drive phase ``theta`` (n,) at ``f`` Hz.

        ``demod`` may give ``exp(-i theta)`` precomputed.  Returns ``(amplitude (n_ch,),
        phase (n_ch,) rad or NaN, valid)``; ``valid`` is False until the window (or the
        low-pass settling time) has been filled.
        """
        n = y.shape[1]
        k0 = self._seen
        self._seen = k1 = k0 + n
        if self.kind == "tracking":
            x = y * (np.exp(-1j * theta) if demod is None else demod)
            if self.bandwidth is not None:
                p = math.exp(-2 * math.pi * self.bandwidth * f / self._fs)
                for s in range(self.order):  # cascade of first-order sections, exact across coefficient changes
                    x, _ = lfilter([1.0 - p], [1.0, -p], x, axis=1, zi=(p * self._lp[s])[:, None])
                    self._lp[s] = x[:, -1]
                settle = 4.0 * self.order * self._fs / (2 * math.pi * self.bandwidth * f)
                c = 2j * x[:, -1]
                return np.abs(c), np.angle(c), bool(k1 >= settle)
        elif self.kind == "peak":
            buf = self._buf
            h = self._hmax
            if n >= h:
                buf[:] = np.abs(y[:, -h:])
            else:
                buf[:, :-n] = buf[:, n:]
                buf[:, -n:] = np.abs(y)
            w = min(self.window(f), k1)
            return buf[:, -w:].max(axis=1), np.full(self._nch, np.nan), bool(k1 >= self.window(f))
        elif self.kind == "rms":
            x = y * y
        else:
            x = np.abs(y)
        h = self._hmax
        cs = np.cumsum(x, axis=1, out=x)  # in place: x is this block's own work array
        cs += self._ctot[:, None]
        self._ctot = cs[:, -1]
        if n > h:  # only the last h cumulative sums can be needed
            cs_w, first = cs[:, n - h :], k1 - h
        else:
            cs_w, first = cs, k0
        a = first % h
        ln = cs_w.shape[1]
        if a + ln <= h:
            self._buf[:, a : a + ln] = cs_w
        else:
            j = h - a
            self._buf[:, a:] = cs_w[:, :j]
            self._buf[:, : ln - j] = cs_w[:, j:]
        # average over exactly `cycles` periods: the cumulative sum is interpolated linearly at
        # the (fractional) start of the window, so the 2 theta term of the demodulation cancels
        wr = min(self.cycles * self._fs / f, float(self._wmax))
        valid = bool(k1 >= wr)
        wr = min(wr, float(k1))
        start = k1 - 1 - wr  # index of the cumulative sum just before the window (may be fractional)
        i0 = math.floor(start)
        fr = start - i0

        buf = self._buf
        c0 = buf[:, i0 % h] if i0 >= 0 else np.zeros(self._nch, buf.dtype)
        if fr == 0:
            c_old = c0
        else:
            c1 = buf[:, (i0 + 1) % h] if i0 + 1 >= 0 else np.zeros(self._nch, buf.dtype)
            c_old = (1 - fr) * c0 + fr * c1
        mean = (self._ctot - c_old) / wr
        if self.kind == "tracking":
            c = 2j * mean
            re, im = c.real, c.imag
            # libm's hypot (np.abs of a complex array takes a SIMD path that the compiled loop of
            # dynmass[fast] cannot reproduce bit for bit; the real ufunc np.hypot calls libm)
            return np.hypot(re, im), np.arctan2(im, re), valid  # = np.angle(c), without its wrapper
        nanph = np.full(self._nch, np.nan)
        if self.kind == "rms":
            return np.sqrt(2.0 * np.maximum(mean.real, 0.0)), nanph, valid
        return 0.5 * np.pi * mean.real, nanph, valid


# ---------------------------------------------------------------------- drive
@dataclass
class DriveBlock:
    """One block of controller output.

    Attributes
    ----------
    index : int
        Block number (0 first).
    start : int
        Index of the first sample (``t = start / fs``).
    samples : ndarray (n,)
        Drive signal ``u`` (V, the amplifier input).
    amplitude : float or None
        ``a`` when ``samples = a sin(theta)`` over the whole block (the usual case), None
        during a shut-down ramp.
    freq : float
        Oscillator frequency at the end of the block (Hz).
    """

    index: int
    start: int
    samples: np.ndarray
    amplitude: float | None
    freq: float

    @property
    def n(self) -> int:
        return int(self.samples.size)


def stability_limit(delay: int) -> float:
    """Largest stable compression fraction of an integral update with ``delay`` blocks of delay.

    The loop ``x[k+1] = x[k] + c (r - x[k - delay])`` (levels in dB, a flat plant, an
    estimator without lag) has the characteristic polynomial
    ``z^(d+1) - z^d + c = 0``; it is stable for ``0 < c < 2 sin(pi / (2 (2 d + 1)))``
    (``c < 2`` without delay, ``c < 1`` with one block, ``0.618`` with two ...).

    Examples
    --------
    >>> [round(stability_limit(d), 4) for d in (0, 1, 2)]
    [2.0, 1.0, 0.618]
    """
    if isinstance(delay, bool) or not isinstance(delay, (int, np.integer)) or delay < 0:
        raise InputTypeError(f"delay: expected an integer >= 0, got {delay!r}")
    return 2.0 * math.sin(math.pi / (2 * (2 * int(delay) + 1)))


# ----------------------------------------------------------------- controller
class SineController:
    """Closed-loop sine controller, block by block.

    Parameters
    ----------
    sweep : SineSweep or SineDwell
        Oscillator.
    reference : float or callable
        Reference control amplitude (m/s^2 for accelerometers), a number or a function
        of frequency (:class:`dynmass.SineProfile`; use ``SineProfile.from_g`` for g).
    control : label or sequence of labels
        Control channels (plant output labels: DOFs or names such as ``"C1"``).
    strategy : {"average", "max", "min", "weighted", "vector"}
        Multi-channel combination of the control amplitudes.
    weights : sequence of float, optional
        For ``"weighted"``.
    limits : sequence of Limit
        Limit channels (notching, alarm, abort).
    monitor : sequence of labels
        Further channels whose amplitudes are estimated and recorded.
    estimation : EstimatorOptions, optional
        The amplitude estimator (``estimator``, ``cycles``, ``bandwidth``, ``order``; see
        :class:`AmplitudeEstimator`).
    loop : LoopOptions, optional
        The control loop ``drive_{k+1} = drive_k 10^(c e_k / 20)``: ``compression`` c,
        ``max_rate`` (dB/s), ``update`` (s, the block length), ``delay`` (blocks).
    drive : DriveOptions, optional
        The drive: ``drive0`` (V; default from the pre-test ``gain`` given to
        :meth:`start`, ``reference / |control per unit drive|`` at the start frequency),
        ``start_db``, ``shutdown`` (s), ``max_drive`` (V, the DAC range).
    alarms : AlarmOptions, optional
        ``alarm_db``, ``abort_db`` (tolerances on the control deviation, and default
        margins of the limits; None disables) and ``grace`` (s without alarm or abort).
    **legacy
        The flat keywords of earlier releases (``compression=0.03``, ``drive0=1.0``, ...):
        accepted for one release with a :class:`DeprecationWarning`.

    Notes
    -----
    Every setting is also an attribute (``ctrl.compression``, ``ctrl.drive0``, ...).

    Examples
    --------
    >>> ctrl = SineController(SineDwell(40.0, 0.1), 9.81, (13, 3), drive=DriveOptions(drive0=1.0),
    ...                       loop=LoopOptions(update=0.01))
    >>> blk = ctrl.start(1000.0)
    >>> blk.samples.shape, blk.amplitude
    ((10,), 1.0)
    """

    def __init__(
        self,
        sweep: Oscillator,
        reference: Any,
        control: Any,
        *,
        strategy: str = "average",
        weights: Sequence[float] | None = None,
        limits: Sequence[Limit] = (),
        monitor: Any = (),
        estimation: EstimatorOptions | None = None,
        loop: LoopOptions | None = None,
        drive: DriveOptions | None = None,
        alarms: AlarmOptions | None = None,
        **legacy: Any,
    ) -> None:
        groups = groups_from_legacy("SineController", {"estimation": estimation, "loop": loop, "drive": drive,
                                                       "alarms": alarms}, legacy)
        #: the option groups (:mod:`dynmass.timedomain.control_options`)
        self.estimation: EstimatorOptions = groups["estimation"]
        self.loop: LoopOptions = groups["loop"]
        self.drive: DriveOptions = groups["drive"]
        self.alarms: AlarmOptions = groups["alarms"]
        est, lp, drv, alm = self.estimation, self.loop, self.drive, self.alarms
        estimator, cycles, bandwidth, order = est.estimator, est.cycles, est.bandwidth, est.order
        compression, max_rate, update, delay = lp.compression, lp.max_rate, lp.update, lp.delay
        drive0, start_db, shutdown, max_drive = drv.drive0, drv.start_db, drv.shutdown, drv.max_drive
        alarm_db, abort_db, grace = alm.alarm_db, alm.abort_db, alm.grace
        if not isinstance(sweep, SineSweep | SineDwell):
            raise InputTypeError(f"sweep: expected a SineSweep or SineDwell, got {type(sweep).__name__}")
        self.sweep = sweep
        self.reference = reference
        self._ref = _level_function(reference, "reference")
        self.control = tuple(label_list(control, "control"))
        if strategy not in _channels.STRATEGIES:  # the registry (a strategy added there is known here)
            raise InputTypeError(f"strategy: expected one of {tuple(_channels.STRATEGIES)}, got {strategy!r}")
        if strategy == "vector" and estimator != "tracking":
            raise InputTypeError("strategy: 'vector' needs the phases of the tracking estimator")
        self.strategy = strategy
        if strategy == "weighted":
            if weights is None:
                raise InputTypeError("weights: required for strategy='weighted'")
            w = np.asarray(weights, float)
            if w.shape != (len(self.control),) or np.any(w < 0) or not np.isfinite(w).all() or w.sum() <= 0:
                raise ShapeError(f"weights: expected {len(self.control)} non-negative weights (one per control channel), got {weights!r}")
            self.weights: np.ndarray | None = w / w.sum()
        else:
            self.weights = None
        self._weights_given = None if self.weights is None else w  # dm.channels.combine normalises them
        self.estimator = AmplitudeEstimator(estimator, cycles, bandwidth, order)  # validates
        self.estimator_kind, self.cycles, self.bandwidth, self.order = estimator, cycles, bandwidth, order
        self.compression = _num(compression, "compression")
        self.max_rate = None if max_rate is None else _num(max_rate, "max_rate")
        self.limits = tuple(limits)
        for lim in self.limits:
            if not isinstance(lim, Limit):
                raise InputTypeError(f"limits: expected dm.timedomain.Limit items, got {type(lim).__name__}")
        empty = isinstance(monitor, Sequence) and not isinstance(monitor, str) and not len(monitor)
        self.monitor = () if empty else tuple(label_list(monitor, "monitor"))
        self.alarm_db = None if alarm_db is None else _num(alarm_db, "alarm_db")
        self.abort_db = None if abort_db is None else _num(abort_db, "abort_db")
        self.update = _num(update, "update")
        if isinstance(delay, bool) or not isinstance(delay, (int, np.integer)) or delay < 0:
            raise InputTypeError(f"delay: expected an integer number of blocks >= 0, got {delay!r}")
        self.delay = int(delay)
        self.drive0 = None if drive0 is None else _num(drive0, "drive0")
        self.start_db = _num(start_db, "start_db", positive=False)
        self.shutdown = _num(shutdown, "shutdown")
        self.max_drive = None if max_drive is None else _num(max_drive, "max_drive")
        self.grace = _num(grace, "grace", allow_zero=True)
        chans: list[Label] = []
        for c in (*self.control, *(lim.channel for lim in self.limits), *self.monitor):
            if c not in chans:
                chans.append(c)
        #: measured channels, in the row order :meth:`step` expects
        self.channels: tuple[Label, ...] = tuple(chans)
        self._ctrl_idx = np.array([self.channels.index(c) for c in self.control])
        self._lim_idx = np.array([self.channels.index(lim.channel) for lim in self.limits], dtype=int)
        self._started = False

    # ----------------------------------------------------------------- copies
    def replace(self, **changes: Any) -> SineController:
        """A new controller with some settings changed.

        ``changes`` are ``sweep``, ``reference``, ``control``, ``strategy``, ``weights``,
        ``limits``, ``monitor``, a whole option group (``loop=LoopOptions(...)``) or single
        fields of a group (``compression=0.03``: the other fields of the group are kept).
        """
        kw: dict[str, Any] = {"sweep": self.sweep, "reference": self.reference, "control": self.control,
                              "strategy": self.strategy, "limits": self.limits, "monitor": self.monitor,
                              "weights": None if self._weights_given is None else self._weights_given.tolist()}
        groups = {g: getattr(self, g) for g in GROUPS}
        fields_of = {f.name: g for g, cls in GROUPS.items() for f in dataclasses.fields(cls)}
        unknown = set(changes) - set(kw) - set(groups) - set(fields_of)
        if unknown:
            raise InputTypeError(f"replace: unknown controller settings {sorted(unknown)}")
        for key, value in changes.items():
            if key in kw:
                kw[key] = value
            elif key in groups:
                groups[key] = value
        for key, value in changes.items():
            if key in fields_of:
                groups[fields_of[key]] = dataclasses.replace(groups[fields_of[key]], **{key: value})
        sweep, ref, ctrl = kw.pop("sweep"), kw.pop("reference"), kw.pop("control")
        return SineController(sweep, ref, ctrl, **kw, **groups)

    def __repr__(self) -> str:
        sw = self.sweep
        desc = (f"{sw.f_start:g}->{sw.f_end:g} Hz at {sw.rate:g} {'oct/min' if sw.spacing == 'log' else 'Hz/s'}"
                if isinstance(sw, SineSweep) else f"dwell {sw.frequency:g} Hz")
        rate = f", max {self.max_rate:g} dB/s" if self.max_rate else ""
        return (f"SineController({desc}, {len(self.control)} control ({self.strategy}, {self.estimator_kind}), "
                f"{len(self.limits)} limits, compression {self.compression:g}{rate}, update {self.update * 1e3:g} ms, "
                f"delay {self.delay})")

    # ---------------------------------------------------------------- timing
    def block_length(self, fs: float) -> int:
        """Samples per control block at ``fs``."""
        fs = _num(fs, "fs")
        n = round(self.update * fs)
        if n < 1:
            raise PhysicsError(f"update: {self.update:g} s is shorter than one sample at fs = {fs:g} Hz")
        return n

    def total_samples(self, fs: float, duration: float | None = None) -> int:
        """Samples of the run (the sweep time unless ``duration`` is given)."""
        T = self.sweep.duration if duration is None else _num(duration, "duration")
        return max(1, math.ceil(T * fs - 1e-9))

    def carrier(self) -> np.ndarray:
        """``sin(theta)`` of every full block, (n_full_blocks, n) -- known in advance (after :meth:`start`)."""
        self._need_started()
        nb = self._ns // self._n
        return self._sin[: nb * self._n].reshape(nb, self._n)

    def combine(self, amplitudes: np.ndarray, phases: np.ndarray | None = None) -> np.ndarray:
        """Combine control amplitudes (..., n_control) by the strategy."""
        a = np.asarray(amplitudes, float)
        if self.strategy == "vector":
            if phases is None:
                raise InputTypeError("phases: the 'vector' strategy needs the channel phases")
            a = a * np.exp(1j * np.asarray(phases))  # the phasors
        return _channels.combine(self.strategy, a, self._weights_given)

    # ------------------------------------------------------------------ run
    def start(self, fs: float, gain: float | None = None, duration: float | None = None) -> DriveBlock:
        """Reset and return the first drive block.

        Parameters
        ----------
        fs : float
            Sample rate in Hz.
        gain : float, optional
            Pre-test: combined control amplitude per unit drive (V) at the start
            frequency; sets the initial drive when ``drive0`` is not given.
        duration : float, optional
            Run length in s (default: the sweep time).
        """
        fs = _num(fs, "fs")
        n = self.block_length(fs)
        ns = self.total_samples(fs, duration)
        check_allocation(
            48.0 * ns + 8.0 * (-(-ns // n)) * (2 * len(self.channels) + len(self.limits) + 12),
            f"duration, fs: a run of {ns:,} samples ({ns / fs:g} s at {fs:g} Hz; oscillator phase, carrier and records)",
            "simulate a shorter duration, or lower fs",
        )
        f0 = float(self.sweep.f_start)
        if self.drive0 is not None:
            a0 = self.drive0
        elif gain is not None:
            g = _num(gain, "gain")
            a0 = float(self._ref(np.array([f0]))[0]) / g
        else:
            raise InputTypeError("drive0: give the initial drive amplitude, or the pre-test gain to start()")
        a0 *= 10 ** (self.start_db / 20)
        if self.max_drive is not None:
            a0 = min(a0, self.max_drive)
        self.fs, self._n, self._ns = fs, n, ns
        self._nb = -(-ns // n)
        t = np.arange(ns) / fs
        th = self.sweep.phase(t)
        self._theta = th
        self._emi: np.ndarray | None
        if self.estimator_kind == "tracking":
            emi = np.exp(-1j * th)
            self._emi = emi
            self._sin = -emi.imag
        else:
            self._emi = None
            self._sin = np.sin(th)
        ends = np.minimum((np.arange(self._nb) + 1) * n, ns)
        fb = np.clip(self.sweep.freq(ends / fs), self.sweep.f_min, self.sweep.f_max)
        self._fblock = fb
        self._tblock = ends / fs
        self._refb = np.asarray(self._ref(fb), float)
        if np.any(~(self._refb > 0)):
            raise PhysicsError("reference: the reference level must be > 0 over the sweep")
        self._limb = np.array([np.broadcast_to(np.asarray(_level_function(lim.level, "level")(fb), float), fb.shape)
                               for lim in self.limits]).reshape(len(self.limits), self._nb)
        self.estimator.reset(len(self.channels), fs, self.sweep.f_min, n)
        self._notch = np.array([lim.notch for lim in self.limits], dtype=bool)
        self._notch_any = bool(self._notch.any())
        # per limit: (k, limit, alarm dB, abort dB), resolved once for _check
        self._lim_db = [(k, lim, lim.alarm_db if lim.alarm_db is not None else self.alarm_db,
                         lim.abort_db if lim.abort_db is not None else self.abort_db)
                        for k, lim in enumerate(self.limits)]
        nb, nch = self._nb, len(self.channels)
        self.records: dict[str, np.ndarray] = {
            "time": self._tblock.copy(),
            "freq": fb.copy(),
            "reference": self._refb.copy(),
            "control": np.full(nb, np.nan),
            "amplitude": np.full((nb, nch), np.nan),
            "phase": np.full((nb, nch), np.nan),
            "drive": np.full(nb, np.nan),
            "command": np.full(nb, np.nan),
            "correction_db": np.zeros(nb),
            "error_db": np.full(nb, np.nan),
            "notch_db": np.zeros(nb),
            "limiting": np.full(nb, -1, dtype=int),
            "alarm": np.zeros(nb, dtype=bool),
            "valid": np.zeros(nb, dtype=bool),
            "limit_levels": self._limb.T.copy(),
        }
        self._a = a0  # integrator state (latest commanded amplitude)
        self._queue: deque[float] = deque([a0] * self.delay)
        self._b = 0
        self._applied = a0
        self.status = "running"
        self.abort_reason = ""
        self.abort_time = math.nan
        self.abort_freq = math.nan
        self._abort_t0: float | None = None
        self._abort_a = 0.0
        self.n_updates = 0
        self._started = True
        return self._block(0, a0)

    def _need_started(self) -> None:
        if not self._started:
            raise InputTypeError("controller: call start(fs, ...) first")

    @property
    def done(self) -> bool:
        return self._started and self.status in ("completed", "aborted")

    def _block(self, b: int, a: float | None) -> DriveBlock:
        s = b * self._n
        e = min(s + self._n, self._ns)
        if a is None:  # shut-down ramp
            t = np.arange(s, e) / self.fs
            assert self._abort_t0 is not None
            env = self._abort_a * np.clip(1.0 - (t - self._abort_t0) / self.shutdown, 0.0, 1.0)
            samples = env * self._sin[s:e]
        else:
            samples = a * self._sin[s:e]
        self._applied = a if a is not None else 0.0
        return DriveBlock(b, s, samples, a, float(self._fblock[b]))

    def step(self, measured: Any) -> DriveBlock | None:
        """Take the measured block (rows = :attr:`channels`) and return the next drive block.

        Returns None when the sweep is complete or the shut-down ramp has ended.
        """
        if not self._started or self.status in ("completed", "aborted"):
            self._need_started()
            raise InputTypeError("step: the run is over (status " + self.status + "); call start() again")
        b = self._b
        n = self._n
        s = b * n
        e = min(s + n, self._ns)
        y = measured if isinstance(measured, np.ndarray) and measured.dtype == float else np.asarray(measured, float)
        if y.shape != (len(self.channels), e - s):
            raise ShapeError(f"measured: expected shape ({len(self.channels)}, {e - s}) (channels x block samples), got {y.shape}")
        # one sum is finite iff every sample is (barring an overflow of the sum itself,
        # which the exact test below then clears): a 10x cheaper screen per block
        if not math.isfinite(float(y.sum())) and not np.isfinite(y).all():
            r, k = np.argwhere(~np.isfinite(y))[0]
            raise PhysicsError(
                f"measured: channel {channel_name(self.channels[r])!r} has a NaN or inf sample (index {k} of block {b}); "
                "a controller cannot act on it"
            )
        rec = self.records
        f = float(self._fblock[b])
        amp, ph, valid = self.estimator.update(y, self._theta[s:e], f, None if self._emi is None else self._emi[s:e])
        rec["amplitude"][b] = amp
        rec["phase"][b] = ph
        rec["valid"][b] = valid
        rec["drive"][b] = self._applied
        ci = self._ctrl_idx
        ctrl = float(amp[ci[0]]) if ci.size == 1 else float(self.combine(amp[ci], ph[ci]))
        rec["control"][b] = ctrl
        ref = float(self._refb[b])
        tiny = 1e-300
        e_c = 20 * math.log10(ref / max(ctrl, tiny))
        rec["error_db"][b] = -e_c
        err = e_c
        lim_dev = None
        if self.limits:
            lim_dev = self._limit_db(amp, b)
            if self._notch_any:
                e_l = np.where(self._notch, -lim_dev, np.inf)
                k = int(e_l.argmin())
                if e_l[k] < err:
                    rec["notch_db"][b] = e_l[k] - err
                    rec["limiting"][b] = k
                    err = float(e_l[k])
        if self.status == "running":
            delta = 0.0
            if valid:
                delta = self.compression * err
                if self.max_rate is not None:
                    lim = self.max_rate * self._n / self.fs  # per actual block (n samples at fs)
                    delta = min(max(delta, -lim), lim)
                delta = min(max(delta, -MAX_STEP_DB), MAX_STEP_DB)
                self._a *= 10 ** (delta / 20)
                if self.max_drive is not None and self._a > self.max_drive:
                    delta -= 20 * math.log10(self._a / self.max_drive)
                    self._a = self.max_drive
                t_end = float(self._tblock[b])
                if t_end > self.grace:
                    self._check(b, ctrl, ref, lim_dev, t_end, f)
            rec["correction_db"][b] = delta
            rec["command"][b] = self._a
        return self._next(b)

    def _limit_db(self, amp: np.ndarray, b: int) -> np.ndarray:
        """dB of each limit channel above its level at block ``b``: ``20 log10(max(A, 1e-300) / level)``
        (libm's log10, as the compiled loop: numpy's SIMD log10 may differ in the last bit).
        """
        return np.array([20 * math.log10(max(a, 1e-300) / lev)
                         for a, lev in zip(amp[self._lim_idx].tolist(), self._limb[:, b].tolist())])

    def _next(self, b: int) -> DriveBlock | None:
        """After the update of block ``b``: the next drive block (None when the run is over)."""
        n = self._n
        self.n_updates = b + 1
        nxt = b + 1
        self._b = nxt
        if self.status == "aborting":
            if (self._abort_t0 is not None and nxt * n / self.fs >= self._abort_t0 + self.shutdown) or nxt >= self._nb:
                self.status = "aborted"
                return None
            return self._block(nxt, None)
        if nxt >= self._nb:
            self.status = "completed"
            return None
        if self.delay:
            self._queue.append(self._a)
            return self._block(nxt, self._queue.popleft())
        return self._block(nxt, self._a)

    def _check(self, b: int, ctrl: float, ref: float, lim_dev: np.ndarray | None, t: float, f: float) -> None:
        dev = 20 * math.log10(max(ctrl, 1e-300) / ref)
        notched = self.records["notch_db"][b] < 0
        alarm = False
        reason = ""
        if self.alarm_db is not None and (dev > self.alarm_db or (dev < -self.alarm_db and not notched)):
            alarm = True
        if self.abort_db is not None:
            if dev > self.abort_db:
                reason = f"control {dev:+.1f} dB above the reference (abort at {self.abort_db:g} dB)"
            elif dev < -self.abort_db and not notched:
                reason = f"control {dev:+.1f} dB below the reference (abort at {self.abort_db:g} dB)"
        dev_l = [] if lim_dev is None else lim_dev.tolist()
        for k, lim, al, ab in self._lim_db:
            if al is not None and dev_l[k] > al:
                alarm = True
            if ab is not None and dev_l[k] > ab and not reason:
                reason = f"limit {channel_name(lim.channel)} {dev_l[k]:+.1f} dB above its level (abort at {ab:g} dB)"
        self.records["alarm"][b] = alarm
        if reason:
            self.status = "aborting"
            self.abort_reason = reason
            self.abort_time = t
            self.abort_freq = f
            self._abort_t0 = (b + 1) * self._n / self.fs
            self._abort_a = self._applied if self._applied else self._a
