"""Random vibration levels: acceleration (or force) spectral densities with log-log breakpoints.

A random vibration specification is a list of breakpoints ``(f_k, S_k)`` joined by
straight lines on log-log axes, i.e. power laws ``S(f) = S_k (f / f_k)^{n_k}`` with the
slope ``n_k = ln(S_{k+1}/S_k) / ln(f_{k+1}/f_k)``; in dB/octave that is
``10 log10(2) n_k`` (a factor 2 of ASD is 3.01 dB).  The mean square over a segment
is the closed-form integral of the power law,

``int_{f_k}^{f_{k+1}} S df = S_k f_k L e(x)``,  ``L = ln(f_{k+1}/f_k)``, ``x = (n_k + 1) L``,
``e(x) = (exp(x) - 1) / x`` (``e(0) = 1``: the ``n = -1`` segment, ``S_k f_k L``),

so :attr:`RandomProfile.grms` is exact, not a quadrature.  Values are SI -- an
acceleration spectral density in (m/s^2)^2/Hz -- and :meth:`RandomProfile.from_g2`
converts from g^2/Hz explicitly (``g = 9.80665``), as test specifications print them.

:func:`standard_level` holds a small catalogue of published levels, each with its source
and its published overall grms (checked in the tests).

Examples
--------
>>> import dynmass as dm
>>> w = dm.standard_level("gevs-workmanship")
>>> round(w.grms, 2)
6.79
>>> q = w.scaled_db(3.0)                                    # a test factor: + 3 dB
>>> round(q.grms / w.grms, 4)                               # = sqrt(2) in grms
1.4125
"""

from __future__ import annotations

import re
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from ._plotting import PlotResult, new_axes
from ._validate import as_array
from .errors import FrequencyGridError, InputTypeError, LabelError, PhysicsError
from .profile import check_band, check_breakpoints, loglog
from .units import G

__all__ = ["RandomProfile", "StandardLevel", "CATALOGUE", "standard_level", "miles", "power_law_integral"]

#: the units an ASD profile may carry (SI): accelerations (levels) and loads (limits)
ASD_UNITS = ("(m/s^2)^2/Hz", "(rad/s^2)^2/Hz", "N^2/Hz", "(N m)^2/Hz")
#: 10 log10(2): dB per octave of a unit log-log slope of an ASD
_DB_OCT = 10.0 * np.log10(2.0)
_SLOPE = re.compile(r"^\s*([+-]?\s*\d+(?:\.\d*)?|[+-]?\s*\.\d+)\s*db\s*/\s*oct(?:ave)?\s*$", re.IGNORECASE)


def _exprel(x: np.ndarray) -> np.ndarray:
    """``(exp(x) - 1) / x``, 1 at 0 (accurate near the ``n = -1`` segment)."""
    small = np.abs(x) < 1e-8
    safe = np.where(small, 1.0, x)
    return np.where(small, 1.0 + x / 2, np.expm1(safe) / safe)


def power_law_integral(f1: Any, f2: Any, s1: Any, s2: Any) -> np.ndarray:
    """Exact ``int_{f1}^{f2} S df`` of the log-log straight lines through ``(f1, s1)``, ``(f2, s2)``.

    Elementwise; ``s1 = s2 = 0`` gives 0, and a segment with one end 0 is integrated
    as a straight line in linear axes (its log-log slope is infinite).

    Examples
    --------
    >>> from dynmass.asd import power_law_integral
    >>> float(power_law_integral(1.0, 2.0, 1.0, 4.0))       # int f^2 from 1 to 2 = 7/3
    2.333333333333333
    """
    f1, f2, s1, s2 = (np.asarray(v, float) for v in (f1, f2, s1, s2))
    pos = (s1 > 0) & (s2 > 0)
    a = np.where(pos, s1, 1.0)
    b = np.where(pos, s2, 1.0)
    lf = np.log(f2 / f1)
    n = np.log(b / a) / np.where(lf > 0, lf, 1.0)
    exact = a * f1 * lf * _exprel((n + 1.0) * lf)
    return np.where(pos, exact, 0.5 * (s1 + s2) * (f2 - f1))


def _parse_slope(v: str, where: str) -> float:
    m = _SLOPE.match(v)
    if not m:
        raise InputTypeError(f"{where}: expected an ASD (number) or a slope like '+3 dB/oct', got {v!r}")
    return float(m.group(1).replace(" ", ""))


class RandomProfile:
    """Piecewise log-log spectral density (ASD) of a random vibration specification.

    Parameters
    ----------
    freq : array_like (n,)
        Breakpoint frequencies in Hz, strictly increasing, > 0, at least two.
    asd : float or array_like (n,)
        Spectral density at each breakpoint (> 0), SI: (m/s^2)^2/Hz for an acceleration
        specification (use :meth:`from_g2` for g^2/Hz), N^2/Hz for a force limit.
    units : str
        One of :data:`ASD_UNITS`; ``"g^2/Hz"`` is refused (build it with :meth:`from_g2`).
    name : str, optional
        Label for plots and reports.

    Notes
    -----
    ``S(f) = S_k (f/f_k)^{n_k}`` on segment ``k``; the mean square is the exact sum of the
    segment integrals (module docstring), the rms its square root.  Outside
    ``[freq[0], freq[-1]]`` the level is not defined and evaluating there raises.

    Examples
    --------
    >>> import dynmass as dm
    >>> p = dm.RandomProfile.from_g2([20, 2000], 0.01)       # flat 0.01 g^2/Hz
    >>> round(p.grms, 4)                                       # sqrt(0.01 * 1980)
    4.4497
    >>> p.slopes_db_per_octave.tolist()
    [0.0]
    """

    def __init__(self, freq: Any, asd: Any, *, units: str = "(m/s^2)^2/Hz", name: str | None = None) -> None:
        f, s = check_breakpoints(freq, asd, "asd", "densities")
        units = str(units).strip()
        if units.lower().startswith("g"):
            raise PhysicsError("units: a profile holds SI values ((m/s^2)^2/Hz), never g^2/Hz: use RandomProfile.from_g2")
        if units not in ASD_UNITS:
            raise PhysicsError(f"units: expected one of {ASD_UNITS} (SI), got {units!r}")
        self.freq = f
        self.asd = s
        self.units = units
        self.name = name

    # ------------------------------------------------------------ constructors
    @classmethod
    def from_g2(cls, freq: Any, asd_g2: Any, *, name: str | None = None) -> RandomProfile:
        """Acceleration profile from densities in g^2/Hz (``1 g = 9.80665 m/s^2``).

        Examples
        --------
        >>> import dynmass as dm
        >>> round(float(dm.RandomProfile.from_g2([20, 2000], 1.0).asd[0]), 4)     # g^2
        96.1704
        """
        return cls(freq, as_array(asd_g2, "asd_g2", ndim=(0, 1)) * G**2, name=name)

    @classmethod
    def from_ms2(cls, freq: Any, asd: Any, *, name: str | None = None) -> RandomProfile:
        """Acceleration profile from densities in (m/s^2)^2/Hz (same as the constructor).

        Examples
        --------
        >>> import dynmass as dm
        >>> dm.RandomProfile.from_ms2([20, 2000], 1.0).asd.tolist()
        [1.0, 1.0]
        """
        return cls(freq, asd, units="(m/s^2)^2/Hz", name=name)

    @classmethod
    def from_table(cls, rows: Sequence[Any], *, units: str = "g^2/Hz", name: str | None = None,
                   tol_db: float = 0.5) -> RandomProfile:
        """Profile from a table written as test specifications print it.

        Each row is ``(f, asd)`` (a level at one frequency), ``((f1, f2), asd)`` (a flat
        level over a band) or ``((f1, f2), "+3 dB/oct")`` (a slope over a band).  A slope
        band takes its level from the neighbouring row that fixes one (a flat band first,
        then a point); a point level the slope also reaches is the table's rounding of
        it and must agree within ``tol_db`` (else the table is inconsistent and refused).

        Parameters
        ----------
        rows : sequence
            The table, in increasing frequency.
        units : {"g^2/Hz", "(m/s^2)^2/Hz", "N^2/Hz", ...}
            Units of the levels in the table (g^2/Hz converted to SI).
        tol_db : float
            Largest disagreement, in dB, between a printed level and the one its slope gives.

        Examples
        --------
        >>> import dynmass as dm
        >>> p = dm.RandomProfile.from_table([(20, 0.01), ((20, 80), "+3 dB/oct"), ((80, 500), 0.04),
        ...                                  ((500, 2000), "-3 dB/oct"), (2000, 0.01)])
        >>> p.freq.tolist(), round(p.grms, 2)
        ([20.0, 80.0, 500.0, 2000.0], 6.79)
        """
        pts, bands = _parse_table(rows)
        fs, levels = _resolve_table(pts, bands, float(tol_db))
        if units.strip().lower().startswith("g"):
            return cls.from_g2(fs, levels, name=name)
        return cls(fs, levels, units=units, name=name)

    # ------------------------------------------------------------- properties
    @property
    def fmin(self) -> float:
        return float(self.freq[0])

    @property
    def fmax(self) -> float:
        return float(self.freq[-1])

    @property
    def slopes_db_per_octave(self) -> np.ndarray:
        """Slope of each segment in dB/octave, ``10 log10(S_{k+1}/S_k) / log2(f_{k+1}/f_k)``."""
        return 10 * np.log10(self.asd[1:] / self.asd[:-1]) / np.log2(self.freq[1:] / self.freq[:-1])

    def mean_square(self, fmin: float | None = None, fmax: float | None = None) -> float:
        """Exact mean square ``int S df`` over ``[fmin, fmax]`` (default the whole profile), SI."""
        lo = self.fmin if fmin is None else float(fmin)
        hi = self.fmax if fmax is None else float(fmax)
        if not self.fmin * (1 - 1e-12) <= lo <= hi <= self.fmax * (1 + 1e-12):
            raise FrequencyGridError(
                f"fmin, fmax: expected {self.fmin:g} <= fmin <= fmax <= {self.fmax:g} Hz, got {lo:g}, {hi:g}"
            )
        inner = self.freq[(self.freq > lo) & (self.freq < hi)]
        f = np.r_[lo, inner, hi]
        s = self(np.clip(f, self.fmin, self.fmax))
        return float(power_law_integral(f[:-1], f[1:], s[:-1], s[1:]).sum())

    @property
    def rms(self) -> float:
        """Overall rms (SI units: m/s^2 for an acceleration profile), exact."""
        return float(np.sqrt(self.mean_square()))

    @property
    def grms(self) -> float:
        """Overall rms acceleration in g (acceleration profiles), exact."""
        if self.units != "(m/s^2)^2/Hz":
            raise PhysicsError(f"grms: defined for acceleration profiles ((m/s^2)^2/Hz), this one is in {self.units}")
        return self.rms / G

    def __repr__(self) -> str:
        pts = ", ".join(f"{f:g} Hz: {a:.4g}" for f, a in zip(self.freq[:4], self.asd[:4]))
        more = f", ... ({self.freq.size} breakpoints)" if self.freq.size > 4 else ""
        nm = f"{self.name!r}, " if self.name else ""
        return f"RandomProfile({nm}[{pts}{more}] {self.units}, rms {self.rms:.4g})"

    # ------------------------------------------------------------- evaluation
    def _check_range(self, f: np.ndarray, name: str) -> None:
        check_band(f, self.fmin, self.fmax, name, self.name)

    def __call__(self, freq: Any) -> np.ndarray:
        """Spectral density at ``freq`` (Hz), log-log interpolation, SI."""
        f = np.asarray(as_array(freq, "freq", ndim=(0, 1)))
        self._check_range(np.atleast_1d(f), "freq")
        return loglog(self.freq, self.asd, f)

    def in_g2(self, freq: Any) -> np.ndarray:
        """Density at ``freq`` in g^2/Hz (acceleration profiles)."""
        return self(freq) / G**2

    # ------------------------------------------------------------ derived profiles
    def scaled(self, factor: float, units: str | None = None, name: str | None = None) -> RandomProfile:
        """Profile times a positive factor on the *density* (``mass^2`` for a force spectrum)."""
        k = float(as_array(factor, "factor", ndim=0))
        if not k > 0:
            raise PhysicsError(f"factor: must be > 0, got {k:g}")
        return RandomProfile(self.freq, self.asd * k, units=self.units if units is None else units,
                             name=self.name if name is None else name)

    def scaled_db(self, db: float, name: str | None = None) -> RandomProfile:
        """Profile raised by ``db`` dB (``S 10^{db/10}``): a test factor, e.g. qualification =
        acceptance + 3 dB (NASA-STD-7001, GEVS), or -6 dB for a low-level run."""
        d = float(as_array(db, "db", ndim=0))
        return self.scaled(10.0 ** (d / 10.0), name=name)

    def tolerance(self, db: float | tuple[float, float] = 3.0) -> tuple[RandomProfile, RandomProfile]:
        """Lower and upper tolerance bands, ``S 10^{-lo/10}`` and ``S 10^{hi/10}`` (``+-3 dB`` default).

        Examples
        --------
        >>> import dynmass as dm
        >>> lo, hi = dm.RandomProfile.from_g2([20, 2000], 0.04).tolerance(3.0)
        >>> round(float(hi.in_g2(100.0)[()] / lo.in_g2(100.0)[()]), 3)      # 6 dB apart
        3.981
        """
        lo, hi = (db, db) if np.ndim(db) == 0 else tuple(db)  # type: ignore[misc, arg-type]
        lo_v, hi_v = float(as_array(lo, "db", ndim=0)), float(as_array(hi, "db", ndim=0))
        if lo_v < 0 or hi_v < 0:
            raise PhysicsError(f"db: tolerance widths must be >= 0 dB, got {lo_v:g}, {hi_v:g}")
        return self.scaled_db(-lo_v), self.scaled_db(hi_v)

    def rolled_off(self, f0: float, n: float, units: str | None = None, name: str | None = None) -> RandomProfile:
        """Profile times ``min(1, (f0/f)^{2n})`` (a force-limit roll-off of the amplitude ``(f0/f)^n``),
        exact: ``f0`` becomes a breakpoint."""
        f0v = float(as_array(f0, "f0", ndim=0))
        nv = float(as_array(n, "n", ndim=0))
        if not f0v > 0 or nv < 0:
            raise PhysicsError(f"f0, n: expected f0 > 0 Hz and n >= 0, got {f0v:g}, {nv:g}")
        fs = self.breakpoints_with(f0v)
        return RandomProfile(fs, self(fs) * np.minimum(1.0, f0v / fs) ** (2 * nv),
                             units=self.units if units is None else units, name=self.name if name is None else name)

    def breakpoints_with(self, *extra: float) -> np.ndarray:
        """The breakpoint frequencies with ``extra`` ones inside the range added (sorted, unique)."""
        fs = self.freq
        for x in extra:
            if fs[0] < x < fs[-1] and not np.any(np.isclose(fs, x, rtol=1e-12)):
                fs = np.sort(np.r_[fs, x])
        return fs

    def plot(self, ax: Any = None, n: int = 400, in_g2: bool | None = None, **kwargs: Any) -> PlotResult:
        """Log-log plot of the profile, a :class:`~dynmass.PlotResult` (figure and axes ``"asd"``); ``ax``: draw into it."""
        fig, (ax,) = new_axes(ax, figsize=(7, 4))
        f = np.geomspace(self.fmin, self.fmax, n)
        g_units = (self.units == "(m/s^2)^2/Hz") if in_g2 is None else in_g2
        y = self(f) / G**2 if g_units else self(f)
        ax.loglog(f, y, label=kwargs.pop("label", self.name or "ASD"), **kwargs)
        ax.set_xlabel("frequency [Hz]")
        ax.set_ylabel("ASD [g^2/Hz]" if g_units else f"ASD [{self.units}]")
        ax.grid(True, which="both", alpha=0.3)
        return PlotResult.of({"asd": fig}, {"asd": ax})


# ------------------------------------------------------------------ tables
def _parse_table(rows: Sequence[Any]) -> tuple[list[tuple[float, float]], list[tuple[float, float, str, float]]]:
    """Point rows ``(f, level)`` and band rows ``(f1, f2, 'flat'|'slope', value)``."""
    if isinstance(rows, (str, bytes)) or not isinstance(rows, Sequence) or len(rows) == 0:
        raise InputTypeError(f"rows: expected a sequence of (f, asd) or ((f1, f2), asd | 'N dB/oct') rows, got {rows!r}")
    pts: list[tuple[float, float]] = []
    bands: list[tuple[float, float, str, float]] = []
    for k, row in enumerate(rows):
        where = f"rows[{k}]"
        if not isinstance(row, Sequence) or isinstance(row, str) or len(row) != 2:
            raise InputTypeError(f"{where}: expected (f, asd) or ((f1, f2), asd | 'N dB/oct'), got {row!r}")
        key, val = row
        if np.ndim(key) == 0:
            if isinstance(val, str):
                raise InputTypeError(f"{where}: a slope needs a band ((f1, f2), {val!r}), got the single frequency {key!r}")
            pts.append((float(as_array(key, f"{where}[0]", ndim=0)), float(as_array(val, f"{where}[1]", ndim=0))))
            continue
        f12 = as_array(key, f"{where}[0]", shape=(2,))
        if not 0 < f12[0] < f12[1]:
            raise FrequencyGridError(f"{where}: a band needs 0 < f1 < f2 Hz, got {f12.tolist()}")
        if isinstance(val, str):
            bands.append((float(f12[0]), float(f12[1]), "slope", _parse_slope(val, f"{where}[1]")))
        else:
            bands.append((float(f12[0]), float(f12[1]), "flat", float(as_array(val, f"{where}[1]", ndim=0))))
    for f, v in pts:
        if not v > 0:
            raise PhysicsError(f"rows: levels must be > 0, got {v:g} at {f:g} Hz")
    for f1, _, kind, v in bands:
        if kind == "flat" and not v > 0:
            raise PhysicsError(f"rows: levels must be > 0, got {v:g} from {f1:g} Hz")
    return pts, bands


def _resolve_table(pts: list[tuple[float, float]], bands: list[tuple[float, float, str, float]],
                   tol_db: float) -> tuple[np.ndarray, np.ndarray]:
    """Breakpoints and levels of a table (flat bands anchor, slopes propagate, points are checked)."""
    fixed: dict[float, float] = {}
    for f1, f2, kind, v in bands:
        if kind == "flat":
            for f in (f1, f2):
                if f in fixed and not np.isclose(fixed[f], v, rtol=1e-12):
                    raise PhysicsError(f"rows: two flat bands meet at {f:g} Hz with different levels")
                fixed[f] = v
    printed = dict(pts)
    slopes = [b for b in bands if b[2] == "slope"]
    for _ in range(len(slopes) + 1):  # propagate levels along chains of slopes
        for f1, f2, _, db in slopes:
            n = db / _DB_OCT
            if f1 in fixed and f2 not in fixed:
                fixed[f2] = fixed[f1] * (f2 / f1) ** n
            elif f2 in fixed and f1 not in fixed:
                fixed[f1] = fixed[f2] * (f1 / f2) ** n
        for f1, f2, _, _db in slopes:  # a slope with no flat neighbour: from a printed point
            if f1 not in fixed and f2 not in fixed:
                if f1 in printed:
                    fixed[f1] = printed[f1]
                elif f2 in printed:
                    fixed[f2] = printed[f2]
    for f, v in printed.items():
        if f not in fixed:
            fixed[f] = v
        elif abs(10 * np.log10(v / fixed[f])) > tol_db:
            raise PhysicsError(
                f"rows: the table prints {v:.4g} at {f:g} Hz but its slopes and flat bands give {fixed[f]:.4g} "
                f"({10 * np.log10(v / fixed[f]):+.2f} dB, more than tol_db={tol_db:g}): the table is inconsistent"
            )
    for f1, f2, _kind, db in slopes:
        got = 10 * np.log10(fixed[f2] / fixed[f1]) / np.log2(f2 / f1)
        if abs(got - db) > tol_db:
            raise PhysicsError(
                f"rows: the band {f1:g}-{f2:g} Hz is printed {db:+g} dB/oct but its end levels give {got:+.2f} dB/oct"
            )
    fs = np.array(sorted(fixed))
    return fs, np.array([fixed[f] for f in fs])


# ------------------------------------------------------------------ catalogue
@dataclass(frozen=True)
class StandardLevel:
    """A published random vibration level: its table, the document it comes from and the
    overall grms the document prints (rounded as printed)."""

    key: str
    title: str
    source: str
    table: tuple[Any, ...]
    grms_published: float

    def profile(self) -> RandomProfile:
        return RandomProfile.from_table(self.table, name=self.title)


def _gevs_component(plateau: float, edge: float) -> tuple[Any, ...]:
    return ((20.0, edge), ((20.0, 50.0), "+6 dB/oct"), ((50.0, 800.0), plateau), ((800.0, 2000.0), "-6 dB/oct"),
            (2000.0, edge))


_WORKMANSHIP = ((20.0, 0.01), ((20.0, 80.0), "+3 dB/oct"), ((80.0, 500.0), 0.04), ((500.0, 2000.0), "-3 dB/oct"),
                (2000.0, 0.01))

#: the catalogue of :func:`standard_level`
CATALOGUE: dict[str, StandardLevel] = {
    lvl.key: lvl
    for lvl in (
        StandardLevel(
            "gevs-qualification", "GEVS component qualification",
            "GSFC-STD-7000 (GEVS-SE), sec. 2.4.2.5, generalized random vibration test levels for components "
            "(ELV) of 22.7 kg (50 lb) or less: qualification (protoflight) level",
            _gevs_component(0.16, 0.026), 14.1),
        StandardLevel(
            "gevs-acceptance", "GEVS component acceptance",
            "GSFC-STD-7000 (GEVS-SE), sec. 2.4.2.5, generalized random vibration test levels for components "
            "(ELV) of 22.7 kg (50 lb) or less: acceptance level (qualification - 3 dB)",
            _gevs_component(0.08, 0.013), 10.0),
        StandardLevel(
            "gevs-workmanship", "GEVS component minimum workmanship",
            "GSFC-STD-7000 (GEVS-SE), sec. 2.4.2.5, component minimum workmanship random vibration test levels, "
            "45.4 kg (100 lb) or less (also quoted by GSFC's FEMCI book)",
            _WORKMANSHIP, 6.8),
        StandardLevel(
            "nasa-std-7001-workmanship", "NASA-STD-7001 minimum workmanship",
            "NASA-STD-7001A (2011-01-20) and NASA-STD-7001B (2017-11-07), Payload Vibroacoustic Test Criteria, "
            "sec. 4.3.2 random vibration tests, Table 1 minimum workmanship random vibration test levels "
            "(6.8 grms overall), for hardware of 45.4 kg (100 lb) or less",
            _WORKMANSHIP, 6.8),
    )
}


def standard_level(key: str) -> RandomProfile:
    """A published random vibration level from the catalogue, as a :class:`RandomProfile`.

    Keys (:data:`CATALOGUE`, each with ``source`` and ``grms_published``):

    ``"gevs-qualification"``
        GSFC-STD-7000 (GEVS-SE) component qualification, 20-2000 Hz: 0.026 g^2/Hz at
        20 Hz, +6 dB/oct to 0.16 g^2/Hz over 50-800 Hz, -6 dB/oct to 0.026 at 2000 Hz;
        14.1 grms.
    ``"gevs-acceptance"``
        The same shape 3 dB lower (0.013, 0.08, 0.013 g^2/Hz); 10.0 grms.
    ``"gevs-workmanship"``
        GEVS component minimum workmanship: 0.01 g^2/Hz at 20 Hz, +3 dB/oct to
        0.04 g^2/Hz over 80-500 Hz, -3 dB/oct to 0.01 at 2000 Hz; 6.8 grms.
    ``"nasa-std-7001-workmanship"``
        NASA-STD-7001A/B sec. 4.3.2, Table 1 minimum workmanship random vibration test
        levels: 0.01 g^2/Hz at 20 Hz, +3 dB/oct to 0.04 g^2/Hz over 80-500 Hz, -3 dB/oct
        to 0.01 at 2000 Hz (the GEVS workmanship spectrum); 6.8 grms overall.  Exactly:
        ``int S df = 1.502 + 16.8 + 27.79 = 46.09 g^2``, 6.789 grms.

    The flat bands fix the levels; the slopes as printed give the band-edge levels, of
    which the printed edge values are the rounding (checked within 0.5 dB).

    Examples
    --------
    >>> import dynmass as dm
    >>> [round(dm.standard_level(k).grms, 1) for k in ("gevs-qualification", "gevs-acceptance")]
    [14.1, 10.0]
    """
    if not isinstance(key, str) or key not in CATALOGUE:
        raise LabelError(f"key: unknown standard level {key!r}; the catalogue has {sorted(CATALOGUE)}")
    return CATALOGUE[key].profile()


def miles(fn: Any, Q: Any, asd: Any) -> Any:
    """Miles' equation: rms response of a base-driven single mode, ``sqrt(pi/2 fn Q S)``.

    ``S`` is the input density at ``fn`` (any units: g^2/Hz gives grms); exact for a flat
    input of infinite band and light damping (the exact mean square is
    ``pi/2 fn Q S (1 + 1/Q^2)`` for the absolute acceleration of a viscous oscillator).

    Examples
    --------
    >>> from dynmass.asd import miles
    >>> round(float(miles(100.0, 10.0, 0.04)), 3)
    7.927
    """
    f = as_array(fn, "fn", ndim=(0, 1))
    q = as_array(Q, "Q", ndim=(0, 1))
    s = as_array(asd, "asd", ndim=(0, 1))
    if np.any(f <= 0) or np.any(q <= 0) or np.any(s < 0):
        raise PhysicsError("fn, Q, asd: expected fn > 0 Hz, Q > 0 and asd >= 0")
    return np.sqrt(np.pi / 2 * f * q * s)
