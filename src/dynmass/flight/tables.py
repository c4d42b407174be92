"""Result tables of a coupled loads analysis: extremes per event, envelope, comparisons.

:class:`SetExtremes` holds, for one event and one recovery set, the signed maximum and
minimum of every row in every case with the time of each peak; :class:`CLAResults`
collects them over events and gives the envelope over events (with the event, case
and time of each peak), statistical extremes over the cases (``mean + k s``, the
k-factor of :func:`~dynmass.flight.recovery.k_factor`), a percent comparison with a
reference table (``100 (ours / reference - 1)`` on the larger of ``|max|, |min|``
per row, as the loads engineer compares with the launch vehicle contractor's
results), and CSV / Excel / netCDF / HTML output.

Examples
--------
>>> import numpy as np
>>> ex = SetExtremes("acc", "liftoff", ("x",), "m/s^2", np.array([[1.0, 3.0]]), np.array([[-2.0, -1.0]]),
...                  np.array([[0.1, 0.2]]), np.array([[0.3, 0.4]]), ("case 1", "case 2"))
>>> ex.max_envelope.tolist(), ex.max_case
([3.0], ('case 2',))
"""

from __future__ import annotations

import csv
import html
import os
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from ..errors import LabelError, ShapeError
from ..io._results import ResultMixin
from .recovery import k_factor

if TYPE_CHECKING:  # pragma: no cover
    import xarray

__all__ = ["SetExtremes", "CLAResults", "percent_difference"]


@dataclass(frozen=True)
class SetExtremes:
    """Extremes of one recovery set in one event.

    Attributes
    ----------
    name, event : str
    labels : tuple of str
    units : str
    max, min : ndarray (n_rows, n_cases)
        Signed maximum and minimum over time (or frequency) of every row, per case.
    time_of_max, time_of_min : ndarray (n_rows, n_cases)
        When (s, or Hz for frequency events) each occurred.
    cases : tuple of str
    """

    name: str
    event: str
    labels: tuple[str, ...]
    units: str
    max: np.ndarray
    min: np.ndarray
    time_of_max: np.ndarray
    time_of_min: np.ndarray
    cases: tuple[str, ...]

    @property
    def max_envelope(self) -> np.ndarray:
        """Largest maximum over the cases (n_rows,)."""
        return self.max.max(axis=1)

    @property
    def min_envelope(self) -> np.ndarray:
        return self.min.min(axis=1)

    @property
    def max_case(self) -> tuple[str, ...]:
        return tuple(self.cases[i] for i in self.max.argmax(axis=1))

    @property
    def min_case(self) -> tuple[str, ...]:
        return tuple(self.cases[i] for i in self.min.argmin(axis=1))

    @property
    def max_time(self) -> np.ndarray:
        return np.take_along_axis(self.time_of_max, self.max.argmax(axis=1)[:, None], 1)[:, 0]

    @property
    def min_time(self) -> np.ndarray:
        return np.take_along_axis(self.time_of_min, self.min.argmin(axis=1)[:, None], 1)[:, 0]

    @property
    def abs_max(self) -> np.ndarray:
        """``max(|max|, |min|)`` over cases (n_rows,)."""
        return np.maximum(np.abs(self.max_envelope), np.abs(self.min_envelope))

    def statistical(self, p: float = 0.99, confidence: float = 0.90) -> tuple[np.ndarray, np.ndarray]:
        """``(mean(max) + k std(max), mean(min) - k std(min))`` over the cases (P99/90 by default).

        Examples
        --------
        >>> import numpy as np
        >>> mx = np.array([[1.0, 2.0, 3.0]]); z = np.zeros_like(mx)
        >>> ex = SetExtremes("a", "e", ("x",), "", mx, -mx, z, z, ("1", "2", "3"))
        >>> [round(float(v[0]), 4) for v in ex.statistical(0.99, 0.90)]
        [9.3404, -9.3404]
        """
        k = k_factor(p, confidence, self.max.shape[1])
        return (self.max.mean(axis=1) + k * self.max.std(axis=1, ddof=1),
                self.min.mean(axis=1) - k * self.min.std(axis=1, ddof=1))


def _sheet(name: str, used: set[str]) -> str:
    """A new Excel sheet title: at most 31 characters, none of ``[]:*?/\\``, not in ``used`` (added)."""
    clean = "".join("_" if ch in "[]:*?/\\" else ch for ch in name)[:31]
    title, k = clean, 1
    while title.lower() in used:  # Excel compares titles case-insensitively
        k += 1
        title = f"{clean[: 31 - len(str(k)) - 1]}~{k}"
    used.add(title.lower())
    return title


def percent_difference(ours: Any, reference: Any) -> np.ndarray:
    """``100 (ours / reference - 1)`` row by row (NaN where the reference is 0).

    Examples
    --------
    >>> percent_difference([1.01, 2.0], [1.0, 0.0]).round(6).tolist()
    [1.0, nan]
    """
    a = np.asarray(ours, float)
    b = np.asarray(reference, float)
    if a.shape != b.shape:
        raise ShapeError(f"reference: expected shape {a.shape} (one value per row), got {b.shape}")
    with np.errstate(divide="ignore", invalid="ignore"):
        return np.where(b != 0, 100.0 * (a / np.where(b != 0, b, 1.0) - 1.0), np.nan)


@dataclass(frozen=True)
class CLAResults(ResultMixin):
    """Extremes of every recovery set in every event: ``results[event][set]`` -> :class:`SetExtremes`.

    Attributes
    ----------
    events : dict of str -> dict of str -> SetExtremes
    histories : dict of (event, set) -> ndarray (n_cases, n_rows, n_t), optional
        Kept time histories (``keep=`` of :func:`coupled_loads`).
    time : dict of event -> ndarray (n_t,)
    """

    events: dict[str, dict[str, SetExtremes]]
    histories: dict[tuple[str, str], np.ndarray]
    time: dict[str, np.ndarray]

    def __getitem__(self, event: str) -> dict[str, SetExtremes]:
        if event not in self.events:
            raise LabelError(f"event: {event!r} is not in the results; events: {list(self.events)}")
        return self.events[event]

    @property
    def set_names(self) -> list[str]:
        names: list[str] = []
        for sets in self.events.values():
            names += [n for n in sets if n not in names]
        return names

    def envelope(self, name: str) -> dict[str, Any]:
        """Envelope of a set over the events: max/min with the event, case and time of each."""
        parts = [(ev, sets[name]) for ev, sets in self.events.items() if name in sets]
        if not parts:
            raise LabelError(f"name: no event recovered the set {name!r}; sets: {self.set_names}")
        mx = np.column_stack([p.max_envelope for _, p in parts])
        mn = np.column_stack([p.min_envelope for _, p in parts])
        imx, imn = mx.argmax(axis=1), mn.argmin(axis=1)
        rows = np.arange(mx.shape[0])
        return {
            "labels": parts[0][1].labels,
            "units": parts[0][1].units,
            "max": mx[rows, imx],
            "min": mn[rows, imn],
            "max_event": tuple(parts[i][0] for i in imx),
            "min_event": tuple(parts[i][0] for i in imn),
            "max_case": tuple(parts[i][1].max_case[r] for r, i in enumerate(imx)),
            "min_case": tuple(parts[i][1].min_case[r] for r, i in enumerate(imn)),
            "max_time": np.array([parts[i][1].max_time[r] for r, i in enumerate(imx)]),
            "min_time": np.array([parts[i][1].min_time[r] for r, i in enumerate(imn)]),
        }

    def srs(self, name: str, freq: Any, Q: float = 10.0, kind: str = "absacc") -> dict[str, Any]:
        """Shock response spectra of a kept set's recovered histories, per event and case, and their envelope.

        ``SRS_i(f_n) = max_t |x_n(t)|`` of a base-driven oscillator of frequency ``f_n``
        and ``Q = 1 / (2 zeta)`` for every row ``i`` (:func:`dynmass.signal.srs`,
        ramp-invariant filters, the record's own time step).

        Parameters
        ----------
        name : str
            A recovery set kept by ``coupled_loads(..., keep=[name])`` (time events only).
        freq : array_like
            Oscillator frequencies (Hz).
        Q : float
            Dynamic amplification factor of the oscillators.
        kind : str
            Response kind of :func:`dynmass.signal.srs` (``"absacc"``: absolute acceleration).

        Returns
        -------
        dict
            ``freq``, ``labels``, ``per_event`` (event -> (n_cases, n_freq, n_rows)),
            ``envelope`` (n_freq, n_rows) over events and cases, ``event`` and ``case`` of
            each envelope value.

        Examples
        --------
        >>> from dynmass.flight import ModalSystem, RecoverySet, TimeEvent, coupled_loads
        >>> t = 1e-3 * np.arange(2000)
        >>> res = coupled_loads(ModalSystem([20.0], 0.05), [TimeEvent("e", np.sin(40 * np.pi * t)[None, None],
        ...                     1e-3, [[1.0]])], [RecoverySet("a", atm=[[1.0]])], keep=["a"])
        >>> res.srs("a", [10.0, 20.0, 40.0])["envelope"].shape
        (3, 1)
        """
        from ..signal import srs as _srs

        kept = [(ev, h) for (ev, n), h in self.histories.items() if n == name]
        if not kept:
            raise LabelError(f"name: the histories of {name!r} were not kept; pass keep=[{name!r}] to coupled_loads "
                             f"(kept: {sorted({n for _, n in self.histories})})")
        per = {}
        for ev, h in kept:
            dt = float(self.time[ev][1] - self.time[ev][0])
            per[ev] = np.stack([_srs(case.T, dt, freq, Q, kind) for case in h])  # (n_cases, n_freq, n_rows)
        stacked = np.concatenate(list(per.values()))
        owner = [(ev, c) for ev, a in per.items() for c in range(a.shape[0])]
        best = stacked.argmax(axis=0)
        labels = next(sets[name].labels for sets in self.events.values() if name in sets)
        return {"freq": np.asarray(freq, float), "labels": labels, "per_event": per,
                "envelope": stacked.max(axis=0), "event": np.array([[owner[b][0] for b in row] for row in best]),
                "case": np.array([[owner[b][1] for b in row] for row in best])}

    def compare(self, reference: Mapping[str, Any], name: str) -> dict[str, np.ndarray]:
        """Percent difference of the envelope of ``name`` from a reference ``{name: (max, min)}``."""
        env = self.envelope(name)
        ref = reference[name]
        rmx, rmn = (np.asarray(ref[0], float), np.asarray(ref[1], float))
        ours_abs = np.maximum(np.abs(env["max"]), np.abs(env["min"]))
        ref_abs = np.maximum(np.abs(rmx), np.abs(rmn))
        return {"max": percent_difference(env["max"], rmx), "min": percent_difference(env["min"], rmn),
                "abs_max": percent_difference(ours_abs, ref_abs)}

    # ------------------------------------------------------------------ output
    def envelope_table(self, name: str) -> tuple[list[str], list[list[Any]]]:
        """``(header, rows)`` of the envelope of set ``name``: per row max and min with event, case, time.

        Numbers stay floats (the CSV and Excel writers format them).

        Examples
        --------
        >>> import numpy as np
        >>> z = np.zeros((1, 1))
        >>> ex = SetExtremes("ifl", "ev", ("Fx",), "N", np.array([[10.0]]), np.array([[-12.0]]), z, z, ("c1",))
        >>> CLAResults({"ev": {"ifl": ex}}, {}, {}).envelope_table("ifl")[1]
        [['Fx', 10.0, 'ev', 'c1', 0.0, -12.0, 'ev', 'c1', 0.0]]
        """
        env = self.envelope(name)
        header = ["row", f"max [{env['units']}]", "max event", "max case", "max time",
                  f"min [{env['units']}]", "min event", "min case", "min time"]
        rows = [[lab, float(env["max"][r]), env["max_event"][r], env["max_case"][r], float(env["max_time"][r]),
                 float(env["min"][r]), env["min_event"][r], env["min_case"][r], float(env["min_time"][r])]
                for r, lab in enumerate(env["labels"])]
        return header, rows

    def to_csv(self, folder: str | os.PathLike[str], prefix: str = "") -> list[Path]:
        """One CSV per set, ``<prefix><set>.csv``: the envelope rows with event, case and time of each peak.

        Values are written with 9 significant digits, times with 6.
        """
        out = Path(folder)
        out.mkdir(parents=True, exist_ok=True)
        files = []
        for name in self.set_names:
            header, rows = self.envelope_table(name)
            path = out / f"{prefix}{name}.csv"
            with open(path, "w", newline="") as fh:
                w = csv.writer(fh)
                w.writerow(header)
                for r in rows:
                    w.writerow([r[0], f"{r[1]:.9g}", r[2], r[3], f"{r[4]:.6g}", f"{r[5]:.9g}", r[6], r[7], f"{r[8]:.6g}"])
            files.append(path)
        return files

    def to_excel(self, path: str | os.PathLike[str]) -> Path:
        """An Excel workbook: one sheet per set (the envelope table, numbers as numbers, full precision),
        then one sheet per event and set with the max and min of every row in every case.

        Needs ``openpyxl`` (the ``excel`` extra: ``pip install dynmass[excel]``).
        """
        try:
            from openpyxl import Workbook
        except ImportError:  # pragma: no cover - the extra is missing
            raise ImportError("CLAResults.to_excel needs openpyxl: pip install 'dynmass[excel]'") from None
        wb = Workbook()
        wb.remove(wb.active)
        used: set[str] = set()
        for name in self.set_names:
            header, rows = self.envelope_table(name)
            ws = wb.create_sheet(_sheet(name, used))
            ws.append(header)
            for r in rows:
                ws.append(r)
        for ev, sets in self.events.items():
            for name, ex in sets.items():
                ws = wb.create_sheet(_sheet(f"{ev}.{name}", used))
                ws.append(["row", *(f"max {c}" for c in ex.cases), *(f"min {c}" for c in ex.cases)])
                for k, lab in enumerate(ex.labels):
                    ws.append([lab, *map(float, ex.max[k]), *map(float, ex.min[k])])
        p = Path(path)
        wb.save(p)
        return p

    def to_xarray(self) -> xarray.Dataset:
        """Per (event, set): max/min/time of peak (row, case) as variables ``{event}.{set}.max`` ..."""
        import xarray as xr

        data: dict[str, Any] = {}
        for ev, sets in self.events.items():
            for name, ex in sets.items():
                dims = (f"{name}_row", f"{ev}_case")
                for key in ("max", "min", "time_of_max", "time_of_min"):
                    data[f"{ev}.{name}.{key}"] = xr.DataArray(getattr(ex, key), dims=dims,
                                                              coords={dims[0]: list(ex.labels), dims[1]: list(ex.cases)},
                                                              attrs={"units": ex.units})
        return xr.Dataset(data, attrs={"content": "coupled loads analysis extremes (dynmass.flight.cla)"})

    def report_section(self, max_rows: int = 30) -> tuple[str, str]:
        """``(heading, html)`` for :func:`dynmass.report.write_html_report`: one envelope table per set."""
        from ..report import table_html

        parts = []
        for name in self.set_names:
            env = self.envelope(name)
            rows = [[lab, f"{env['max'][r]:.4g}", env["max_event"][r], env["max_case"][r], f"{env['max_time'][r]:.4g}",
                     f"{env['min'][r]:.4g}", env["min_event"][r], env["min_case"][r], f"{env['min_time'][r]:.4g}"]
                    for r, lab in enumerate(env["labels"][:max_rows])]
            parts.append(f"<h3>{html.escape(name)} [{html.escape(env['units'])}]</h3>" + table_html(
                ["row", "max", "event", "case", "time", "min", "event", "case", "time"], rows))
        return "Coupled loads analysis: envelope over events", "\n".join(parts)
