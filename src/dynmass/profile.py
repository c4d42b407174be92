"""Sine test levels against frequency: log-log breakpoints with acceleration, velocity and displacement ceilings.

A sine vibration specification is a list of breakpoints ``(f_k, a_k)`` joined by
straight lines on log-log axes (constant dB/octave slopes), optionally capped at low
frequency by the shaker's velocity and displacement (stroke) capability and overall by
its acceleration capability:

``a(f) = min(spec(f), a_max, 2 pi f v_max, (2 pi f)^2 d_max)``

with ``a_max`` the acceleration amplitude, ``v_max`` the velocity amplitude and ``d_max`` the displacement amplitude
(zero-to-peak; the peak-to-peak stroke is ``2 d_max``).  Levels are in m/s^2; the
:meth:`SineProfile.from_g` constructor converts from g (``g = 9.80665``) explicitly,
never implicitly (SPEC section 1).

The same class carries force and moment limit profiles (``units="N"``, ``"N m"``) of
the notching logic of :func:`dynmass.sine_test` and of :mod:`dynmass.forcelimit`.

Examples
--------
>>> import dynmass as dm
>>> p = dm.SineProfile.from_g([5.0, 100.0], 1.0)            # 1 g from 5 to 100 Hz
>>> round(float(p(20.0)), 6)
9.80665
>>> q = dm.SineProfile.from_g([5.0, 20.0, 100.0], [0.5, 1.0, 1.0], d_max=0.004)
>>> round(float(q(5.0)), 4)                                  # stroke-limited: (2 pi 5)^2 * 4 mm
3.9478
"""

from __future__ import annotations

from typing import Any

import numpy as np

from ._plotting import PlotResult, new_axes
from ._validate import as_array, check_increasing
from .errors import FrequencyGridError, PhysicsError, ShapeError
from .units import G

__all__ = ["SineProfile", "G"]



def _positive_scalar(x: Any, name: str) -> float | None:
    if x is None:
        return None
    v = float(as_array(x, name, ndim=0))
    if not v > 0:
        raise PhysicsError(f"{name}: must be > 0, got {v:g}")
    return v


#: the units a profile may carry: SI accelerations (levels) and loads (limits)
PROFILE_UNITS = ("m/s^2", "rad/s^2", "N", "N m", "m", "m/s")

def check_breakpoints(freq: Any, values: Any, name: str, what: str) -> tuple[np.ndarray, np.ndarray]:
    """Breakpoints ``(f, v)`` of a log-log profile: >= 2 frequencies > 0 Hz, strictly increasing, values > 0.

    ``values`` is a scalar (the same at every breakpoint) or one per breakpoint; ``name``
    is its parameter name and ``what`` its noun in the messages ("levels", "densities").
    """
    f = np.atleast_1d(as_array(freq, "freq", ndim=(0, 1)))
    if f.size < 2:
        raise ShapeError(f"freq: a profile needs at least two breakpoints, got {f.size}")
    if np.any(f <= 0):
        raise FrequencyGridError(f"freq: breakpoint frequencies must be > 0 Hz (log-log), got min {f.min():g}")
    check_increasing(f, "freq: breakpoints")
    v = as_array(values, name, ndim=(0, 1))
    if v.ndim == 0:
        v = np.full(f.size, float(v))
    if v.shape != f.shape:
        raise ShapeError(f"{name}: expected a scalar or {f.size} values (one per breakpoint), got shape {v.shape}")
    if np.any(v <= 0):
        i = int(np.argmax(v <= 0))
        raise PhysicsError(f"{name}: breakpoint {what} must be > 0 (log-log), got {v[i]:g} at {f[i]:g} Hz")
    return f, v


def check_band(f: np.ndarray, fmin: float, fmax: float, name: str, label: str | None = None) -> None:
    """Refuse frequencies outside a profile's band ``fmin..fmax`` (Hz, relative slack 1e-9)."""
    lo, hi = fmin * (1 - 1e-9), fmax * (1 + 1e-9)
    if f.size and (f.min() < lo or f.max() > hi):
        raise FrequencyGridError(
            f"{name}: the profile{f' {label!r}' if label else ''} is defined from {fmin:g} to "
            f"{fmax:g} Hz, got frequencies {f.min():g}..{f.max():g} Hz"
        )


def loglog(freq_bp: np.ndarray, value_bp: np.ndarray, f: np.ndarray) -> np.ndarray:
    """Log-log interpolation between breakpoints: ``v = v_k (f / f_k)^s_k`` on segment k.

    Exact on flat segments and at the breakpoints; ``f`` is clipped to the band.

    Examples
    --------
    >>> import numpy as np
    >>> loglog(np.array([10.0, 100.0]), np.array([1.0, 100.0]), np.array([10.0, 20.0, 100.0]))  # slope 2
    array([  1.,   4., 100.])
    """
    fc = np.clip(f, freq_bp[0], freq_bp[-1])
    k = np.clip(np.searchsorted(freq_bp, fc, side="right") - 1, 0, freq_bp.size - 2)
    slope = np.log(value_bp[1:] / value_bp[:-1]) / np.log(freq_bp[1:] / freq_bp[:-1])
    return value_bp[k] * (fc / freq_bp[k]) ** slope[k]


class SineProfile:
    """Piecewise log-log sine level with optional acceleration, velocity and displacement ceilings.

    Parameters
    ----------
    freq : array_like (n,)
        Breakpoint frequencies in Hz, strictly increasing, > 0, at least two.
    level : float or array_like (n,)
        Amplitude at each breakpoint (> 0), in ``units`` (m/s^2 for an acceleration
        specification).  A scalar gives a flat profile.
    a_max : float, optional
        Acceleration-amplitude ceiling, in ``units`` (m/s^2): ``a <= a_max``.
    v_max : float, optional
        Velocity-amplitude ceiling in m/s: ``a <= 2 pi f v_max``.
    d_max : float, optional
        Displacement-amplitude (zero-to-peak) ceiling in m: ``a <= (2 pi f)^2 d_max``.
    units : str
        SI units of the level: ``"m/s^2"`` (default), or ``"N"``, ``"N m"`` for limit
        profiles (one of :data:`PROFILE_UNITS`; ``"g"`` is refused -- use :meth:`from_g`).
    name : str, optional
        Label used in plots and reports.

    Notes
    -----
    Between breakpoints ``log a`` is linear in ``log f``; the slope in dB/octave is
    ``20 log10(a_{k+1}/a_k) / log2(f_{k+1}/f_k)`` (:attr:`slopes_db_per_octave`).
    Evaluating outside ``[freq[0], freq[-1]]`` raises: a test level is not defined
    there.

    Examples
    --------
    >>> import dynmass as dm
    >>> p = dm.SineProfile([10.0, 40.0], [1.0, 4.0])             # +6 dB/octave
    >>> [round(float(x), 6) for x in p([10.0, 20.0, 40.0])]
    [1.0, 2.0, 4.0]
    >>> p.slopes_db_per_octave.round(3).tolist()
    [6.021]
    """

    def __init__(
        self,
        freq: Any,
        level: Any,
        *,
        a_max: float | None = None,
        v_max: float | None = None,
        d_max: float | None = None,
        units: str = "m/s^2",
        name: str | None = None,
    ) -> None:
        f, a = check_breakpoints(freq, level, "level", "levels")
        self.freq = f
        self.level = a
        self.a_max = _positive_scalar(a_max, "a_max")
        self.v_max = _positive_scalar(v_max, "v_max")
        self.d_max = _positive_scalar(d_max, "d_max")
        units = str(units).strip()
        if units.lower() == "g":
            raise PhysicsError("units: a profile holds SI values (m/s^2), never g: build it with SineProfile.from_g(...)")
        if units not in PROFILE_UNITS:
            raise PhysicsError(f"units: expected one of {PROFILE_UNITS} (SI), got {units!r}")
        self.units = units
        self.name = name

    # ------------------------------------------------------------ constructors
    @classmethod
    def from_g(
        cls, freqs: Any, levels_g: Any, *, v_max: float | None = None, d_max: float | None = None,
        name: str | None = None, a_max_g: float | None = None,
    ) -> SineProfile:
        """Acceleration profile from levels in g (``1 g = 9.80665 m/s^2``); ``a_max_g``, the
        acceleration ceiling, in g as well (``v_max`` m/s and ``d_max`` m stay SI).

        Examples
        --------
        >>> import dynmass as dm
        >>> dm.SineProfile.from_g([5, 100], 2.0).level.tolist()
        [19.6133, 19.6133]
        """
        lev = as_array(levels_g, "levels_g", ndim=(0, 1)) * G
        amax = _positive_scalar(a_max_g, "a_max_g")
        return cls(freqs, lev, a_max=None if amax is None else amax * G, v_max=v_max, d_max=d_max, units="m/s^2",
                   name=name)

    @classmethod
    def from_ms2(
        cls, freqs: Any, levels: Any, *, v_max: float | None = None, d_max: float | None = None,
        name: str | None = None, a_max: float | None = None,
    ) -> SineProfile:
        """Acceleration profile from levels in m/s^2 (same as the constructor)."""
        return cls(freqs, levels, a_max=a_max, v_max=v_max, d_max=d_max, units="m/s^2", name=name)

    # ------------------------------------------------------------- properties
    @property
    def fmin(self) -> float:
        return float(self.freq[0])

    @property
    def fmax(self) -> float:
        return float(self.freq[-1])

    @property
    def slopes_db_per_octave(self) -> np.ndarray:
        """Slope of each segment of the specification (before ceilings), dB/octave."""
        return 20 * np.log10(self.level[1:] / self.level[:-1]) / np.log2(self.freq[1:] / self.freq[:-1])

    def __repr__(self) -> str:
        acc = self.units == "m/s^2"
        pts = ", ".join(f"{f:g} Hz: {a:.4g}" + (f" m/s^2 = {a / G:.4g} g" if acc else "")
                        for f, a in zip(self.freq[:4], self.level[:4]))
        more = f", ... ({self.freq.size} breakpoints)" if self.freq.size > 4 else ""
        ceil = ""
        if self.a_max is not None:
            ceil += f", a_max={self.a_max:g} {self.units}" + (f" ({self.a_max / G:.4g} g)" if acc else "")
        if self.v_max is not None:
            ceil += f", v_max={self.v_max:g} m/s"
        if self.d_max is not None:
            ceil += f", d_max={self.d_max:g} m"
        nm = f"{self.name!r}, " if self.name else ""
        unit = "" if acc else f" {self.units}"
        return f"SineProfile({nm}[{pts}{more}]{unit}{ceil})"

    # ------------------------------------------------------------- evaluation
    def _check_range(self, f: np.ndarray, name: str) -> None:
        check_band(f, self.fmin, self.fmax, name, self.name)

    def spec(self, freq: Any) -> np.ndarray:
        """The breakpoint interpolation alone (no ceilings), log-log."""
        f = np.asarray(as_array(freq, "freq", ndim=(0, 1)))
        self._check_range(np.atleast_1d(f), "freq")
        return loglog(self.freq, self.level, f)

    def __call__(self, freq: Any) -> np.ndarray:
        """Level at ``freq`` (Hz): ``min(spec, a_max, 2 pi f v_max, (2 pi f)^2 d_max)``."""
        f = np.asarray(as_array(freq, "freq", ndim=(0, 1)))
        a = self.spec(f)
        if self.a_max is not None:
            a = np.minimum(a, self.a_max)
        w = 2 * np.pi * f
        if self.v_max is not None:
            a = np.minimum(a, w * self.v_max)
        if self.d_max is not None:
            a = np.minimum(a, w * w * self.d_max)
        return a

    def in_g(self, freq: Any) -> np.ndarray:
        """Level at ``freq`` in g (acceleration profiles)."""
        return self(freq) / G

    def velocity(self, freq: Any) -> np.ndarray:
        """Velocity amplitude ``a / (2 pi f)`` in m/s of an acceleration profile."""
        f = np.asarray(as_array(freq, "freq", ndim=(0, 1)))
        return self(f) / (2 * np.pi * f)

    def displacement(self, freq: Any) -> np.ndarray:
        """Displacement amplitude (zero-to-peak) ``a / (2 pi f)^2`` in m of an acceleration profile."""
        f = np.asarray(as_array(freq, "freq", ndim=(0, 1)))
        return self(f) / (2 * np.pi * f) ** 2

    # ------------------------------------------------------------ derived profiles
    def flatten(self) -> SineProfile:
        """The same curve with the ceilings folded into breakpoints (exact).

        On log-log axes the specification and the ceilings are straight lines (slopes
        ``s_k``, and 0, 1, 2 for acceleration, velocity, displacement), so their minimum
        is piecewise linear with corners at the pairwise intersections; those become
        breakpoints.
        """
        if self.a_max is None and self.v_max is None and self.d_max is None:
            return SineProfile(self.freq, self.level, units=self.units, name=self.name)
        x = np.log(self.freq)
        y = np.log(self.level)
        lines: list[tuple[float, float]] = []  # (intercept, slope) of the ceilings in log-log
        if self.a_max is not None:
            lines.append((np.log(self.a_max), 0.0))
        if self.v_max is not None:
            lines.append((np.log(2 * np.pi * self.v_max), 1.0))
        if self.d_max is not None:
            lines.append((np.log((2 * np.pi) ** 2 * self.d_max), 2.0))
        cand = list(x)
        for k in range(x.size - 1):
            s = (y[k + 1] - y[k]) / (x[k + 1] - x[k])
            segs = [(y[k] - s * x[k], s), *lines]
            for i in range(len(segs)):
                for j in range(i + 1, len(segs)):
                    (c1, s1), (c2, s2) = segs[i], segs[j]
                    if s1 != s2:
                        xi = (c2 - c1) / (s1 - s2)
                        if x[k] < xi < x[k + 1]:
                            cand.append(xi)
        xs = np.unique(np.array(cand))
        fs = np.exp(xs)
        fs[0], fs[-1] = self.fmin, self.fmax
        keep = np.r_[True, np.diff(fs) > 1e-12 * fs[1:]]
        fs = fs[keep]
        return SineProfile(fs, self(fs), units=self.units, name=self.name)

    def scaled(self, factor: float, units: str | None = None, name: str | None = None) -> SineProfile:
        """Profile times a positive constant (ceilings scale with it), e.g. mass x acceleration."""
        k = _positive_scalar(factor, "factor")
        assert k is not None
        return SineProfile(
            self.freq, self.level * k,
            a_max=None if self.a_max is None else self.a_max * k,
            v_max=None if self.v_max is None else self.v_max * k,
            d_max=None if self.d_max is None else self.d_max * k,
            units=self.units if units is None else units, name=self.name if name is None else name,
        )

    def rolled_off(self, f0: float, n: float, units: str | None = None, name: str | None = None) -> SineProfile:
        """Profile times ``min(1, (f0/f)^n)``: flat below ``f0``, rolling off above (exact breakpoints)."""
        f0v = _positive_scalar(f0, "f0")
        assert f0v is not None
        nv = float(as_array(n, "n", ndim=0))
        if nv < 0:
            raise PhysicsError(f"n: the roll-off exponent must be >= 0, got {nv:g}")
        flat = self.flatten()
        fs = flat.freq
        if fs[0] < f0v < fs[-1] and not np.any(np.isclose(fs, f0v, rtol=1e-12)):
            fs = np.sort(np.r_[fs, f0v])
        lev = flat(fs) * np.minimum(1.0, f0v / fs) ** nv
        return SineProfile(fs, lev, units=self.units if units is None else units, name=self.name if name is None else name)

    def sweep_time(self, rate: float) -> float:
        """Duration in s of a logarithmic sweep over the profile at ``rate`` octaves/minute."""
        r = _positive_scalar(rate, "rate")
        assert r is not None
        return float(60.0 * np.log2(self.fmax / self.fmin) / r)

    def plot(self, ax: Any = None, n: int = 400, in_g: bool | None = None, **kwargs: Any) -> PlotResult:
        """Log-log plot of the profile, a :class:`~dynmass.PlotResult` (figure and axes ``"profile"``); ``ax``: draw into it."""
        fig, (ax,) = new_axes(ax, figsize=(7, 4))
        f = np.geomspace(self.fmin, self.fmax, n)
        g_units = (self.units == "m/s^2") if in_g is None else in_g
        y = self(f) / G if g_units else self(f)
        ax.loglog(f, y, label=kwargs.pop("label", self.name or "profile"), **kwargs)
        ax.set_xlabel("frequency [Hz]")
        ax.set_ylabel("level [g]" if g_units else f"level [{self.units}]")
        ax.grid(True, which="both", alpha=0.3)
        return PlotResult.of({"profile": fig}, {"profile": ax})
