"""Results of :func:`dynmass.random_test`: response ASDs, rms and 3-sigma, the notch table.

Examples
--------
>>> import numpy as np, dynmass as dm
>>> ex = dm.examples
>>> res = dm.random_test(ex.shaker_survey(), ex.spacecraft(), ex.TABLE_DOFS, ex.DRIVE, (13, 3),
...                      dm.RandomProfile.from_g2([20, 2000], 0.01), np.geomspace(20, 2000, 300),
...                      fixture=ex.survey_fixture())
>>> s = res.summary()
>>> round(s.get("interface accel", "13-Tz").rms / dm.G, 2)          # sqrt(0.01 * 1980) on 300 lines
4.45
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import asdict, dataclass
from typing import TYPE_CHECKING, Any

import numpy as np

from .._plotting import PlotResult
from ..dofs import DOF, as_dofs, format_dof
from ..errors import InputTypeError, LabelError
from ..io._results import ResultMixin
from ..psd import ResponsePSD, psd_response
from ..units import G
from .control import FORCE_CHANNELS
from .results import Notch
from .setup import UnitDrive, _component_order

if TYPE_CHECKING:  # pragma: no cover
    import xarray

__all__ = ["RandomTestResult", "RandomTestSummary", "RmsValue"]

_UNITS = {1: "m/s^2", 2: "m/s^2", 3: "m/s^2", 4: "rad/s^2", 5: "rad/s^2", 6: "rad/s^2", 0: "m/s^2"}


@dataclass(frozen=True)
class RmsValue:
    """Rms, 3-sigma and peak ASD of one channel of a random test."""

    quantity: str
    channel: str
    rms: float
    sigma3: float
    unit: str
    peak_psd: float
    peak_freq: float


@dataclass(frozen=True)
class RandomTestSummary:
    """Rms / 3-sigma of every channel, the notches and the control grms (reference and achieved)."""

    values: tuple[RmsValue, ...]
    notches: tuple[Notch, ...]
    reference_grms: float
    control_grms: float

    def get(self, quantity: str, channel: str) -> RmsValue:
        """The row of ``channel`` (e.g. ``"Fz"``, ``"201-Tx"``) of ``quantity``."""
        for v in self.values:
            if v.quantity == quantity and v.channel == channel:
                return v
        raise LabelError(f"summary: no row for quantity {quantity!r}, channel {channel!r}; quantities are "
                         f"{sorted({v.quantity for v in self.values})}")

    def table(self) -> str:
        """Plain-text table: rms, 3-sigma, peak ASD per channel; the notch table."""
        rows = [f"{'quantity':<18} {'channel':<10} {'rms':>11} {'3-sigma':>11} {'unit':<8} {'peak ASD':>11} "
                f"{'at [Hz]':>9}", "-" * 84]
        rows += [f"{v.quantity:<18} {v.channel:<10} {v.rms:>11.4g} {v.sigma3:>11.4g} {v.unit:<8} {v.peak_psd:>11.4g} "
                 f"{v.peak_freq:>9.2f}" for v in self.values]
        rows.append(f"control: reference {self.reference_grms:.4g} grms, achieved (notched) {self.control_grms:.4g} grms")
        rows.append(f"notches: {len(self.notches)}")
        rows.extend(f"  {n}" for n in self.notches)
        return "\n".join(rows)

    def to_dict(self) -> dict[str, Any]:
        return {"values": [asdict(v) for v in self.values], "notches": [asdict(n) for n in self.notches],
                "reference_grms": self.reference_grms, "control_grms": self.control_grms}

    def __str__(self) -> str:
        return self.table()


@dataclass(frozen=True)
class RandomTestResult(ResultMixin):
    """Outcome of :func:`dynmass.random_test`; every array is frequency-first, ASDs in SI units^2/Hz.

    Attributes
    ----------
    freq : (n_f,) Hz
    reference, level : (n_f,)
        Reference and achieved (notched) control ASD, (m/s^2)^2/Hz.
    notch_factor : (n_f,)
        ``level / reference`` (1 where no limit is reached).
    control_psd : (n_f, n_c)
        ASD of each control channel; ``control_value`` (n_f,) their combination (= ``level``).
    interface_accel_psd, interface_force_psd : (n_f, n_b)
        Interface accelerations and loads on the specimen (N^2/Hz, (N m)^2/Hz).
    drive_psd : (n_f,)
        Drive-force ASD, N^2/Hz.
    recovered_psd, shaker_psd : (n_f, n_out), (n_f, n_s)
        Specimen outputs and other shaker DOFs.
    limit_values : (n_f, n_l)
        The limit ASDs; ``limiting`` the index of the channel setting a notched line, -1 elsewhere.
    notches : tuple of Notch
        ``depth_db`` is ``-10 log10(notch_factor)`` at the deepest line.
    unit : UnitDrive
        The unit-drive solution (complex), for cross spectra (:meth:`response`).
    """

    freq: np.ndarray
    reference: np.ndarray
    level: np.ndarray
    notch_factor: np.ndarray
    control_psd: np.ndarray
    control_value: np.ndarray
    control_names: tuple[str, ...]
    strategy: str
    weights: np.ndarray | None
    interface: tuple[DOF, ...]
    interface_accel_psd: np.ndarray
    interface_force_psd: np.ndarray
    drive: DOF
    drive_psd: np.ndarray
    recovered_psd: np.ndarray
    recovered_labels: tuple[DOF, ...]
    shaker_psd: np.ndarray
    shaker_labels: tuple[DOF, ...]
    body: int | None
    armature_relative_psd: np.ndarray | None
    limit_names: tuple[str, ...]
    limit_kinds: tuple[str, ...]
    limit_values: np.ndarray
    limiting: np.ndarray
    notches: tuple[Notch, ...]
    unit: UnitDrive

    # ------------------------------------------------------------ accessors
    @property
    def force_names(self) -> tuple[str, ...]:
        """``("Fx", ..., "Mz")`` ordered like :attr:`interface` for a 6-DOF node interface."""
        if _component_order(self.interface) is None:
            return tuple(format_dof(d) for d in self.interface)
        return tuple(FORCE_CHANNELS[c - 1] for _, c in self.interface)

    def force_psd(self, name: str) -> np.ndarray:
        """Interface-load ASD on the specimen by name, ``result.force_psd("Fz")`` -> (n_f,)."""
        if name not in self.force_names:
            raise LabelError(f"name: unknown channel {name!r}; the interface loads are {list(self.force_names)}")
        return self.interface_force_psd[:, self.force_names.index(name)]

    def output_psd(self, label: Any) -> np.ndarray:
        """Acceleration ASD at a DOF (interface, recovered or shaker output) -> (n_f,)."""
        lab = as_dofs(label, "label")[0]
        for labels, arr in ((self.interface, self.interface_accel_psd), (self.recovered_labels, self.recovered_psd),
                            (self.shaker_labels, self.shaker_psd)):
            if lab in labels:
                return arr[:, labels.index(lab)]
        raise LabelError(f"label: {lab} is not an output of this test (interface {list(self.interface)[:6]}, "
                         f"recovered {list(self.recovered_labels)[:6]}, shaker {list(self.shaker_labels)[:6]})")

    def rms(self, psd: np.ndarray) -> np.ndarray:
        """Rms of the ASD columns ``psd`` (n_f, k) or (n_f,), trapezoid over the lines."""
        return np.sqrt(np.trapezoid(psd, self.freq, axis=0))

    @property
    def control_grms(self) -> float:
        """Achieved (notched) control level, grms."""
        return float(self.rms(self.level) / G)

    def response(self, of: str = "recovered", ltm: Any = None) -> ResponsePSD:
        """Responses as a :class:`~dynmass.psd.ResponsePSD` (cross spectra, LTM rows, von Mises).

        ``of`` is ``"recovered"``, ``"interface_accel"`` or ``"interface_force"``; ``ltm``
        (n_rec, n_out) rows over those outputs (e.g. stresses per acceleration).
        """
        arrays = {"recovered": self.unit.recovered, "interface_accel": self.unit.interface_accel,
                  "interface_force": self.unit.interface_force}
        if of not in arrays:
            raise InputTypeError(f"of: expected one of {sorted(arrays)}, got {of!r}")
        return psd_response(arrays[of][:, :, None], self.drive_psd, self.freq, ltm=ltm)

    # ------------------------------------------------------------ reports
    def summary(self) -> RandomTestSummary:
        """Rms, 3-sigma and peak ASD of every channel; the notch table."""
        comps = [c for _, c in self.interface]
        groups: list[tuple[str, Sequence[str], np.ndarray, Sequence[str]]] = [
            ("interface force", self.force_names, self.interface_force_psd, ["N" if c <= 3 else "N m" for c in comps]),
            ("drive force", [format_dof(self.drive)], self.drive_psd[:, None], ["N"]),
            ("control", self.control_names, self.control_psd, ["m/s^2"] * len(self.control_names)),
            ("interface accel", [format_dof(d) for d in self.interface], self.interface_accel_psd,
             [_UNITS[c] for c in comps]),
            ("recovered", [format_dof(d) for d in self.recovered_labels], self.recovered_psd,
             [_UNITS[c] for _, c in self.recovered_labels]),
            ("shaker accel", [format_dof(d) for d in self.shaker_labels], self.shaker_psd,
             [_UNITS[c] for _, c in self.shaker_labels]),
        ]
        rows: list[RmsValue] = []
        for quantity, names, arr, units in groups:
            if arr.size == 0:
                continue
            r = self.rms(arr)
            k = np.argmax(arr, axis=0)
            rows += [RmsValue(quantity, nm, float(r[j]), float(3 * r[j]), units[j], float(arr[k[j], j]),
                              float(self.freq[k[j]])) for j, nm in enumerate(names)]
        return RandomTestSummary(tuple(rows), self.notches, float(self.rms(self.reference) / G), self.control_grms)

    def __repr__(self) -> str:
        f = self.freq
        deep = max(self.notches, key=lambda n: n.depth_db) if self.notches else None
        notch_txt = (f"{len(self.notches)} notch(es), deepest {deep.depth_db:.1f} dB at {deep.freq:.3g} Hz "
                     f"({deep.channel})") if deep else "no notch"
        return (f"RandomTestResult({f.size} lines {f[0]:g}..{f[-1]:g} Hz, drive {format_dof(self.drive)}, "
                f"control {self.control_grms:.3g} grms of {float(self.rms(self.reference) / G):.3g}, {notch_txt})")

    def plot(self, which: Sequence[str] | None = None, *, ax: Any = None) -> PlotResult:
        """Figures of the test as a :class:`~dynmass.PlotResult` keyed by name: ``"level"``
        (reference with +-3 dB, notched control ASD), ``"interface_force"`` (load ASDs against
        their limits), ``"recovered"`` (specimen response ASDs), ``"drive"`` (drive-force ASD).

        ``ax``: one matplotlib Axes to draw one plot (``which`` of length 1) into.
        """
        from ._random_plots import plot_random

        return plot_random(self, which, ax)

    # ------------------------------------------------------------ export
    def to_xarray(self) -> xarray.Dataset:
        """As an :class:`xarray.Dataset`: the ASDs (real) and the unit-drive responses (complex),
        DOF labels as integer coordinates, notches as JSON in the attributes."""
        from ._random_plots import to_dataset

        return to_dataset(self)
