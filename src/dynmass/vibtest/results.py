"""Results of a virtual sine test: :class:`SineTestResult`, its summary, maxima and notches.

Every array of a result is frequency-first (``n_f`` lines first); complex amplitudes
follow the convention of SPEC section 1 (harmonic signal ``Re(X exp(i w t))``).

Examples
--------
>>> from dynmass.vibtest.results import Notch
>>> print(Notch(40.0, 44.0, 4.0, 6.0, 42.0, "My", "primary", ("My",)))
40.00-44.00 Hz (4.00 Hz wide), 6.0 dB deep at 42.00 Hz, primary on My
"""

from __future__ import annotations

import json
import os
from collections.abc import Sequence
from dataclasses import asdict, dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np

from .._plotting import PlotResult
from ..dofs import DOF, as_dofs, format_dof
from ..errors import InputTypeError, LabelError, PhysicsError
from ..io._results import ResultMixin, read_result
from ..units import G
from .capability import capability_values, ratings_text
from .control import FORCE_CHANNELS
from .levels import level_text
from .setup import _component_order

if TYPE_CHECKING:  # pragma: no cover
    import xarray

__all__ = ["Maximum", "Notch", "PlotResult", "SineTestResult", "SineTestSummary"]

def _g_to_ms2(y: Any) -> Any:
    return np.asarray(y) * G


def _ms2_to_g(y: Any) -> Any:
    return np.asarray(y) / G


_COMP_UNITS = {1: "m/s^2", 2: "m/s^2", 3: "m/s^2", 4: "rad/s^2", 5: "rad/s^2", 6: "rad/s^2", 0: "m/s^2"}


@dataclass(frozen=True)
class Notch:
    """A contiguous band where the reference level was reduced to respect a limit.

    Attributes
    ----------
    start, end : float
        First and last notched line, Hz.
    bandwidth : float
        ``end - start``, Hz.
    depth_db : float
        Maximum depth, ``-20 log10(achieved / reference)`` at the deepest line, dB.
    freq : float
        Frequency of the deepest line, Hz.
    channel : str
        The limited channel that drives the notch at its deepest line.
    kind : str
        ``"primary"`` when that channel is an interface load (force limiting),
        ``"secondary"`` for a response limit.
    channels : tuple of str
        Every channel limiting somewhere in the band.
    """

    start: float
    end: float
    bandwidth: float
    depth_db: float
    freq: float
    channel: str
    kind: str
    channels: tuple[str, ...]

    def __str__(self) -> str:
        return (
            f"{self.start:.2f}-{self.end:.2f} Hz ({self.bandwidth:.2f} Hz wide), {self.depth_db:.1f} dB deep at "
            f"{self.freq:.2f} Hz, {self.kind} on {self.channel}"
        )


@dataclass(frozen=True)
class Maximum:
    """Largest amplitude of one channel over the frequency range."""

    quantity: str
    channel: str
    value: float
    freq: float
    unit: str


@dataclass
class SineTestSummary:
    """Maxima (value, frequency) of every channel, the notches and the capability warnings."""

    maxima: list[Maximum]
    notches: list[Notch]
    warnings: list[str]
    level_min: float
    level_max: float
    reference_min: float = float("nan")
    reference_max: float = float("nan")
    ratings: dict[str, float] = field(default_factory=dict)

    def get(self, quantity: str, channel: str) -> Maximum:
        """The maximum of ``channel`` (e.g. ``"My"``, ``"201-Tx"``) of ``quantity``."""
        for m in self.maxima:
            if m.quantity == quantity and m.channel == channel:
                return m
        raise LabelError(
            f"summary: no maximum for quantity {quantity!r}, channel {channel!r}; quantities are "
            f"{sorted({m.quantity for m in self.maxima})}"
        )

    def table(self) -> str:
        """Plain-text table of maxima, notches and warnings."""
        rows = [f"{'quantity':<20} {'channel':<10} {'max':>12} {'unit':<8} {'at [Hz]':>9}", "-" * 63]
        for m in self.maxima:
            rows.append(f"{m.quantity:<20} {m.channel:<10} {m.value:>12.4g} {m.unit:<8} {m.freq:>9.3f}")
        if self.reference_min == self.reference_min:  # not NaN
            rows.append(f"reference control level {level_text(self.reference_min, self.reference_max)}")
        rows.append(f"achieved control level {level_text(self.level_min, self.level_max)}")
        rows.append(f"notches: {len(self.notches)}")
        rows.extend(f"  {n}" for n in self.notches)
        if self.ratings:
            verdict = "EXCEEDED (see warnings)" if any("rating" in w for w in self.warnings) else "respected"
            rows.append(f"shaker ratings {verdict}: {ratings_text(self.ratings)}")
        else:
            rows.append("shaker ratings: none given (capability not checked)")
        if self.warnings:
            rows.append("warnings:")
            rows.extend(f"  {w}" for w in self.warnings)
        return "\n".join(rows)

    def to_dict(self) -> dict[str, Any]:
        return {
            "maxima": [asdict(m) for m in self.maxima],
            "notches": [asdict(n) for n in self.notches],
            "warnings": list(self.warnings),
            "level_min": self.level_min,
            "level_max": self.level_max,
            "level_min_g": self.level_min / G,
            "level_max_g": self.level_max / G,
            "reference_min": self.reference_min,
            "reference_max": self.reference_max,
            "ratings": dict(self.ratings),
        }

    def __str__(self) -> str:
        return self.table()


@dataclass(frozen=True, eq=False, repr=False, kw_only=True)
class SineTestResult(ResultMixin):
    """Outcome of :func:`sine_test`; every array is frequency-first (a frozen dataclass).

    Attributes
    ----------
    freq : (n_f,) Hz
    reference : (n_f,)
        Requested control level (m/s^2) before notching.
    level : (n_f,)
        Achieved control level after notching (m/s^2) = ``reference * notch_factor``.
    notch_factor : (n_f,)
        ``level / reference`` (1 where no limit is reached).
    control_accel : (n_f, n_c) complex
        Accelerations of the control channels (:attr:`control_names`).
    control_value : (n_f,)
        The control channels combined by :attr:`strategy` (equals :attr:`level`).
    interface_accel : (n_f, n_b) complex
        Interface (table) accelerations, labels :attr:`interface`.
    interface_force : (n_f, n_b) complex
        Interface load *on the specimen*, ``S2 a`` (Eq. 12) -- Fx, Fy, Fz in N, Mx,
        My, Mz in N m for a 6-DOF interface.
    drive_force : (n_f,) complex
        Drive force at :attr:`drive`; its phase is referred to the control signal
        (the complex mean of the control channels is real and positive).
    recovered : (n_f, n_out) complex
        Specimen outputs from its recovery matrix, labels :attr:`recovered_labels`.
    shaker_accel : (n_f, n_s) complex
        Other shaker DOFs computed (drive DOF, body, control/limit DOFs on the
        shaker), labels :attr:`shaker_labels`.
    armature_relative : (n_f, n_b) complex or None
        Table motion relative to the shaker body (when ``body`` was given).
    limiting : (n_f,) int
        Index into :attr:`limit_names` of the channel that sets the level on a
        notched line, -1 elsewhere.
    notches : list of Notch
    warnings : list of str
        Capability warnings (force, stroke, velocity, acceleration, overturning moment).
    ratings : dict
        The shaker ratings the test was checked against (key -> SI value,
        :data:`~dynmass.vibtest.capability.RATINGS`).
    """

    freq: np.ndarray
    reference: np.ndarray
    level: np.ndarray
    notch_factor: np.ndarray
    control_accel: np.ndarray
    control_value: np.ndarray
    control_names: tuple[str, ...]
    strategy: str
    interface: tuple[DOF, ...]
    interface_accel: np.ndarray
    interface_force: np.ndarray
    drive: DOF
    drive_force: np.ndarray
    recovered: np.ndarray
    recovered_labels: tuple[DOF, ...]
    shaker_accel: np.ndarray
    shaker_labels: tuple[DOF, ...]
    limiting: np.ndarray
    weights: np.ndarray | None = None
    body: int | None = None
    armature_relative: np.ndarray | None = None
    limit_names: tuple[str, ...] = ()
    limit_kinds: tuple[str, ...] = ()
    limit_values: np.ndarray = None  # type: ignore[assignment]  # default: no limit, (n_f, 0)
    notches: list[Notch] = field(default_factory=list)
    warnings: list[str] = field(default_factory=list)
    ratings: dict[str, float] = field(default_factory=dict)

    def __post_init__(self) -> None:
        put = object.__setattr__  # frozen: the labels normalised once, here
        for name in ("control_names", "interface", "drive", "recovered_labels", "shaker_labels", "limit_names",
                     "limit_kinds"):
            put(self, name, tuple(getattr(self, name)))
        if self.limit_values is None:
            put(self, "limit_values", np.zeros((np.size(self.freq), 0)))
        put(self, "notches", list(self.notches))
        put(self, "warnings", list(self.warnings))
        put(self, "ratings", dict(self.ratings))

    # ------------------------------------------------------------ accessors
    @property
    def force_names(self) -> tuple[str, ...]:
        """``("Fx", ..., "Mz")`` ordered like :attr:`interface` for a 6-DOF node interface."""
        order = _component_order(self.interface)
        if order is None:
            return tuple(format_dof(d) for d in self.interface)
        return tuple(FORCE_CHANNELS[c - 1] for _, c in self.interface)

    def force(self, name: str) -> np.ndarray:
        """Interface load on the specimen by name, ``result.force("My")`` -> (n_f,) complex."""
        names = self.force_names
        if name not in names:
            raise LabelError(f"force: unknown channel {name!r}; the interface loads are {list(names)}")
        return self.interface_force[:, names.index(name)]

    def output(self, label: Any) -> np.ndarray:
        """Acceleration at a DOF label: interface, recovered or shaker output -> (n_f,) complex."""
        lab = as_dofs(label, "label")[0]
        for labels, arr in ((self.interface, self.interface_accel), (self.recovered_labels, self.recovered),
                            (self.shaker_labels, self.shaker_accel)):
            if lab in labels:
                return arr[:, labels.index(lab)]
        raise LabelError(
            f"label: {lab} is not an output of this test (interface {list(self.interface)[:6]}, recovered "
            f"{list(self.recovered_labels)[:6]}, shaker {list(self.shaker_labels)[:6]})"
        )

    @property
    def stroke(self) -> np.ndarray:
        """Peak-to-peak armature displacement ``2 |a| / w^2`` along the drive direction (m).

        Relative to the shaker body when ``body`` was given, else absolute table motion.
        """
        return 2 * np.abs(self._stroke_accel()) / (2 * np.pi * self.freq) ** 2

    @property
    def velocity(self) -> np.ndarray:
        """Armature velocity amplitude ``|a| / w`` along the drive direction (m/s)."""
        return np.abs(self._stroke_accel()) / (2 * np.pi * self.freq)

    @property
    def table_accel(self) -> np.ndarray:
        """Absolute table acceleration along the drive direction, (n_f,) complex (m/s^2)."""
        comp = self.drive[1]
        idx = [i for i, (_, c) in enumerate(self.interface) if c == comp]
        return self.interface_accel[:, idx[0]] if idx else self.output(self.drive)

    @property
    def overturning_moment(self) -> np.ndarray | None:
        """Interface moment about the two axes normal to the drive, ``sqrt(|M_a|^2 + |M_b|^2)`` (N m).

        ``None`` unless the interface is the 6 DOFs of one node and the drive a translation.
        """
        order = _component_order(self.interface)
        comp = self.drive[1]
        if order is None or comp not in (1, 2, 3):
            return None
        m = [self.interface_force[:, order[3 + a - 1]] for a in (1, 2, 3) if a != comp]
        return np.sqrt(np.abs(m[0]) ** 2 + np.abs(m[1]) ** 2)

    def _stroke_accel(self) -> np.ndarray:
        comp = self.drive[1]
        idx = [i for i, (_, c) in enumerate(self.interface) if c == comp]
        if not idx:  # drive component absent at the interface: use the drive DOF itself
            return self.output(self.drive)
        src = self.armature_relative if self.armature_relative is not None else self.interface_accel
        return src[:, idx[0]]

    # ------------------------------------------------------------ reports
    def summary(self) -> SineTestSummary:
        """Maxima (value, frequency) of every channel, notches and warnings."""
        f = self.freq
        rows: list[Maximum] = []

        def add(quantity: str, names: Sequence[str], arr: np.ndarray, units: Sequence[str]) -> None:
            if arr.size == 0:
                return
            mag = np.abs(arr)
            k = np.argmax(mag, axis=0)
            for j, nm in enumerate(names):
                rows.append(Maximum(quantity, nm, float(mag[k[j], j]), float(f[k[j]]), units[j]))

        comps = [c for _, c in self.interface]
        fnames = self.force_names
        add("interface force", fnames, self.interface_force, ["N" if c <= 3 else "N m" for c in comps])
        add("drive force", [format_dof(self.drive)], self.drive_force[:, None], ["N"])
        add("interface accel", [format_dof(d) for d in self.interface], self.interface_accel, [_COMP_UNITS[c] for c in comps])
        if self.armature_relative is not None:
            add("armature relative", [format_dof(d) for d in self.interface], self.armature_relative,
                [_COMP_UNITS[c] for c in comps])
        add("recovered", [format_dof(d) for d in self.recovered_labels], self.recovered,
            [_COMP_UNITS[c] for _, c in self.recovered_labels])
        add("shaker accel", [format_dof(d) for d in self.shaker_labels], self.shaker_accel,
            [_COMP_UNITS[c] for _, c in self.shaker_labels])
        return SineTestSummary(rows, list(self.notches), list(self.warnings), float(self.level.min()), float(self.level.max()),
                               float(self.reference.min()), float(self.reference.max()), dict(self.ratings))

    def __repr__(self) -> str:
        f = self.freq
        s = self.summary()
        ctrl = self.control_names[0] if len(self.control_names) == 1 else f"{len(self.control_names)} channels ({self.strategy})"
        txt = (
            f"SineTestResult({f.size} lines {f[0]:g}..{f[-1]:g} Hz, drive {format_dof(self.drive)}, control {ctrl}, "
            f"level {level_text(s.level_min, s.level_max)}"
        )
        fm = [m for m in s.maxima if m.quantity == "interface force"]
        if fm:
            big = max(fm[:3], key=lambda m: m.value)
            txt += f", max |{big.channel}| {big.value:.3g} {big.unit} at {big.freq:.3g} Hz"
            if len(fm) > 3:
                bigm = max(fm[3:], key=lambda m: m.value)
                txt += f", max |{bigm.channel}| {bigm.value:.3g} {bigm.unit} at {bigm.freq:.3g} Hz"
        if self.notches:
            deep = max(self.notches, key=lambda n: n.depth_db)
            txt += f", {len(self.notches)} notch(es), deepest {deep.depth_db:.1f} dB at {deep.freq:.3g} Hz ({deep.channel})"
        else:
            txt += ", no notch"
        if self.warnings:
            txt += f", {len(self.warnings)} capability warning(s)"
        return txt + ")"

    @property
    def armature_unnotched(self) -> np.ndarray | None:
        """Table motion relative to the shaker body at the full reference level (before notching).

        The set-up is linear and the drive is scaled line by line, so the unnotched
        response is ``armature_relative / notch_factor`` (``None`` without a body).
        """
        if self.armature_relative is None:
            return None
        return self.armature_relative / self.notch_factor[:, None]

    def plot(self, which: Sequence[str] | None = None, *, ax: Any = None,
             allowable: float | None = None) -> PlotResult:
        """Figures of the test, as a :class:`PlotResult` (``figs["armature"]`` is a figure).

        ``"level"`` (reference and achieved control level in g, m/s^2 on the right axis),
        ``"interface_force"`` (forces [N] and moments [N m] on the specimen, their
        limits and the rated overturning moment), ``"armature"`` (the paper's Fig. 3:
        rotational acceleration of the table relative to the shaker body on a linear
        axis, unnotched dashed and notched solid, ``allowable`` in rad/s^2 as a line),
        ``"recovered"`` (specimen outputs, g), ``"drive"`` (drive force, stroke, velocity,
        table acceleration, each with its rating as a line).  Notch bands are shaded on
        every plot.

        Parameters
        ----------
        which : sequence of str, optional
            The plots to draw (default all).
        ax : matplotlib Axes or sequence of Axes, optional
            Draw one plot (``which`` of length 1) into existing axes: one Axes for
            ``level``, ``armature``, ``recovered``; two for ``interface_force``; four for
            ``drive``.
        allowable : float, optional
            Allowable armature rotational acceleration, rad/s^2 (a line on ``armature``).
        """
        import matplotlib.pyplot as plt

        avail = ["level", "interface_force", "armature", "recovered", "drive"]
        which = avail if which is None else list(which)
        bad = [w for w in which if w not in avail]
        if bad:
            raise LabelError(f"which: unknown plot(s) {bad}; choose from {avail}")
        if "recovered" in which and not self.recovered.shape[1]:
            which.remove("recovered")
        n_axes = {"level": 1, "armature": 1, "recovered": 1, "interface_force": 2, "drive": 4}
        if ax is not None:
            given = list(np.ravel(np.asarray(ax, dtype=object)))
            if len(which) != 1 or len(given) != n_axes[which[0]]:
                raise InputTypeError(
                    f"ax: give the axes of one plot (which of length 1; {n_axes}), got which={which} and {len(given)} "
                    "axes")
        if allowable is not None and not (np.isfinite(allowable) and allowable > 0):
            raise PhysicsError(f"allowable: expected an allowable rotational acceleration > 0 in rad/s^2, got {allowable}")
        shapes = {"level": (1, 1, (8, 4)), "armature": (1, 1, (8, 4)), "recovered": (1, 1, (8, 4)),
                  "interface_force": (2, 1, (8, 6)), "drive": (2, 2, (10, 6))}
        figures: dict[str, Any] = {}
        axes: dict[str, Any] = {}
        lines: dict[str, Any] = {}
        for name in which:
            if ax is None:
                nr, nc, size = shapes[name]
                fig, arr = plt.subplots(nr, nc, sharex=nr > 1, figsize=size, squeeze=False)
                panel = list(arr.ravel())
            else:
                panel = given
                fig = panel[0].figure
            figures[name] = fig
            drawn = getattr(self, f"_plot_{name}")(panel, allowable) if name == "armature" else \
                getattr(self, f"_plot_{name}")(panel)
            for key, (a, lns) in drawn.items():
                axes[key] = a
                lines.update({f"{key}/{ln.get_label()}": ln for ln in lns})
                self._shade_notches(a)
        return PlotResult(figures, axes, lines)

    def _shade_notches(self, ax: Any) -> None:
        for k, n in enumerate(self.notches):
            ax.axvspan(n.start, max(n.end, n.start * 1.001), color="tab:red", alpha=0.12,
                       label="notch band" if k == 0 else None)
        if self.notches and ax.get_legend() is not None:
            n_entries = len(ax.get_legend_handles_labels()[0])
            ax.legend(fontsize="small", ncol=2 if n_entries > 6 else 1)

    def _curves(self, ax: Any, items: list[tuple[str, np.ndarray]], ylabel: str, title: str | None = None) -> list[Any]:
        """Log-log curves; those below 1e-6 of the largest (round-off of a symmetric set-up) are left out."""
        f = self.freq
        top = max((float(np.max(y)) for _, y in items), default=0.0)
        shown = [(lab, y) for lab, y in items if top > 0 and np.max(y) > 1e-6 * top]
        out = []
        for lab, y in shown:
            style = {"color": "tab:red", "ls": "--"} if lab.startswith("rated") else (
                {"color": "k", "ls": ":"} if "limit" in lab else {})
            out += ax.loglog(f, np.maximum(y, 1e-300), label=lab, **style)
        if shown:
            lo = min(float(np.min(y[y > 0])) if np.any(y > 0) else top for _, y in shown)
            ax.set_ylim(max(lo * 0.5, top * 1e-4), top * 2)
            ax.legend(fontsize="small", ncol=2 if len(shown) > 6 else 1)
        ax.set_ylabel(ylabel)
        ax.set_xlabel("frequency [Hz]")
        ax.grid(True, which="both", alpha=0.3)
        if title:
            ax.set_title(title)
        return out

    def _plot_level(self, panel: list[Any]) -> dict[str, Any]:
        ax, f, pos = panel[0], self.freq, self.reference > 0
        lns = ax.loglog(f[pos], self.reference[pos] / G, "k--", label="reference")
        lns += ax.loglog(f[pos], self.level[pos] / G, label="achieved (notched)")
        ax.set(xlabel="frequency [Hz]", ylabel="control level [g]", title="Control level")
        ax.secondary_yaxis("right", functions=(_g_to_ms2, _ms2_to_g)).set_ylabel("control level [m/s^2]")
        ax.grid(True, which="both", alpha=0.3)
        ax.legend(fontsize="small")
        return {"level": (ax, lns)}

    def _plot_interface_force(self, panel: list[Any]) -> dict[str, Any]:
        a1, a2 = panel
        f, comps = self.freq, [c for _, c in self.interface]
        groups: dict[int, list[tuple[str, np.ndarray]]] = {0: [], 1: []}
        for j, nm in enumerate(self.force_names):
            groups[int(comps[j] > 3)].append((nm, np.abs(self.interface_force[:, j])))
        for j, nm in enumerate(self.limit_names):
            if nm in self.force_names:
                groups[int(comps[self.force_names.index(nm)] > 3)].append((f"{nm} limit", self.limit_values[:, j]))
        l1 = self._curves(a1, groups[0], "force [N]", "Interface load on the specimen")
        if "moment" in self.ratings and self.overturning_moment is not None:
            groups[1].append(("rated overturning moment limit", np.full(f.size, self.ratings["moment"])))
        l2 = self._curves(a2, groups[1], "moment [N m]")
        a1.set_xlabel("")
        return {"interface_force/force": (a1, l1), "interface_force/moment": (a2, l2)}

    def _plot_armature(self, panel: list[Any], allowable: float | None) -> dict[str, Any]:
        """The paper's Fig. 3: linear axis, unnotched (dashed) and notched (solid), allowable line."""
        ax, f = panel[0], self.freq
        rel = self.armature_relative is not None
        notched: np.ndarray = self.armature_relative if self.armature_relative is not None else self.interface_accel
        full = notched / self.notch_factor[:, None]
        rot = [(j, c) for j, (_, c) in enumerate(self.interface) if c in (4, 5, 6)]
        top = max((float(np.abs(full[:, j]).max()) for j, _ in rot), default=0.0)
        lns: list[Any] = []
        for k, (j, c) in enumerate(rot):
            if top == 0 or np.abs(full[:, j]).max() <= 1e-6 * top:
                continue
            name = f"R{'xyz'[c - 4]}"
            lns += ax.semilogx(f, np.abs(full[:, j]), ls="--", color=f"C{k}", label=f"{name} unnotched")
            lns += ax.semilogx(f, np.abs(notched[:, j]), color=f"C{k}", label=f"{name} notched")
        if allowable is not None:
            lns.append(ax.axhline(allowable, color="tab:red", ls="-.", label=f"allowable {allowable:g} rad/s^2"))
        ax.set_ylim(bottom=0)
        where = "relative to the shaker body" if rel else "(absolute)"
        ax.set(xlabel="frequency [Hz]", ylabel="rotational acceleration [rad/s^2]", title=f"Armature rotation {where}")
        ax.grid(True, which="both", alpha=0.3)
        if lns:
            ax.legend(fontsize="small")
        return {"armature": (ax, lns)}

    def _plot_recovered(self, panel: list[Any]) -> dict[str, Any]:
        items = [(format_dof(d), np.abs(self.recovered[:, j]) / G) for j, d in enumerate(self.recovered_labels[:12])]
        lns = self._curves(panel[0], items, "acceleration [g]", "Specimen responses")
        panel[0].secondary_yaxis("right", functions=(_g_to_ms2, _ms2_to_g)).set_ylabel("acceleration [m/s^2]")
        return {"recovered": (panel[0], lns)}

    def _plot_drive(self, panel: list[Any]) -> dict[str, Any]:
        """Drive force, stroke, velocity and table acceleration, each with its rating as a line."""
        specs = [("force", f"drive force {format_dof(self.drive)}", "force [N]", "Drive force"),
                 ("stroke", "stroke (p-p)", "stroke [m]", "Stroke"),
                 ("velocity", "armature velocity", "velocity [m/s]", "Velocity"),
                 ("acceleration", "table acceleration", "acceleration [m/s^2]", "Table acceleration")]
        out = {}
        for ax, (key, label, ylabel, title) in zip(panel, specs):
            val = capability_values(self, key)
            assert val is not None
            items = [(label, val)]
            if key in self.ratings:
                items.append((f"rated {key} limit", np.full(self.freq.size, self.ratings[key])))
            out[f"drive/{key}"] = (ax, self._curves(ax, items, ylabel, title))
        for ax in panel[:2]:  # the top row shares the frequency axis of the bottom one
            ax.set_xlabel("")
        return out

    # ------------------------------------------------------------ export
    def to_xarray(self) -> xarray.Dataset:
        """As an :class:`xarray.Dataset` (complex kept), DOF labels as integer coordinates.

        Dimensions ``freq``, ``interface``, ``output`` (recovered), ``shaker``,
        ``control``, ``limit``; coordinates ``<dim>_node`` and ``<dim>_component`` for
        the labelled ones.  Notches and warnings are JSON strings in the attributes.
        """
        import xarray as xr

        def lab(name: str, labels: Sequence[DOF]) -> dict[str, Any]:
            return {
                f"{name}_node": (name, np.array([d[0] for d in labels], np.int64)),
                f"{name}_component": (name, np.array([d[1] for d in labels], np.int64)),
            }

        coords: dict[str, Any] = {"freq": ("freq", self.freq, {"units": "Hz"})}
        coords.update(lab("interface", self.interface))
        coords.update(lab("output", self.recovered_labels))
        coords.update(lab("shaker", self.shaker_labels))
        coords["control"] = ("control", np.array(self.control_names, dtype=object).astype(str))
        coords["limit"] = ("limit", np.array(self.limit_names, dtype=str))
        coords["limit_kind"] = ("limit", np.array(self.limit_kinds, dtype=str))
        fu = "N (Fx..Fz), N m (Mx..Mz)" if _component_order(self.interface) is not None else "N or N m"
        data = {
            "reference": (("freq",), self.reference, {"units": "m/s^2", "long_name": "requested control level"}),
            "level": (("freq",), self.level, {"units": "m/s^2", "long_name": "achieved control level"}),
            "notch_factor": (("freq",), self.notch_factor, {"long_name": "level / reference"}),
            "control_value": (("freq",), self.control_value, {"units": "m/s^2"}),
            "control_accel": (("freq", "control"), self.control_accel, {"units": "m/s^2"}),
            "interface_accel": (("freq", "interface"), self.interface_accel, {"units": "m/s^2, rad/s^2"}),
            "interface_force": (("freq", "interface"), self.interface_force,
                                {"units": fu, "long_name": "interface load on the specimen"}),
            "drive_force": (("freq",), self.drive_force, {"units": "N"}),
            "recovered": (("freq", "output"), self.recovered, {"units": "m/s^2"}),
            "shaker_accel": (("freq", "shaker"), self.shaker_accel, {"units": "m/s^2, rad/s^2"}),
            "limit_value": (("freq", "limit"), self.limit_values),
            "limiting": (("freq",), self.limiting.astype(np.int64), {"long_name": "index of the limiting channel, -1 none"}),
        }
        if self.armature_relative is not None:
            data["armature_relative"] = (("freq", "interface"), self.armature_relative,
                                         {"units": "m/s^2, rad/s^2", "long_name": "table relative to shaker body"})
        attrs = {
            "kind": "dynmass.SineTestResult",
            "convention": "exp(-i w t) Fourier, harmonic signal Re(X exp(i w t)); amplitudes",
            "strategy": self.strategy,
            "drive_node": int(self.drive[0]),
            "drive_component": int(self.drive[1]),
            "body": -1 if self.body is None else int(self.body),
            "weights": json.dumps(None if self.weights is None else np.asarray(self.weights).tolist()),
            "notches": json.dumps([asdict(n) for n in self.notches]),
            "warnings": json.dumps(list(self.warnings)),
            "ratings": json.dumps(dict(self.ratings)),
        }
        return xr.Dataset(data, coords=coords, attrs=attrs)

    @staticmethod
    def open_dataset(path: str | os.PathLike[str]) -> xarray.Dataset:
        """The file written by :meth:`to_netcdf` as an xarray Dataset, complex variables kept
        (:func:`dynmass.io.read_dataset`, which also joins the ``__re``/``__im`` pairs of older files)."""
        return read_result(path, "SineTestResult", legacy="dynmass.SineTestResult")

    @classmethod
    def from_netcdf(cls, path: str | os.PathLike[str]) -> SineTestResult:
        """Inverse of :meth:`to_netcdf` (also reads the older files that split complex arrays into ``__re``/``__im``)."""
        ds = cls.open_dataset(path)

        def labels(name: str) -> tuple[DOF, ...]:
            return tuple(zip(ds[f"{name}_node"].values.tolist(), ds[f"{name}_component"].values.tolist()))

        a = ds.attrs
        rel = ds["armature_relative"].values if "armature_relative" in ds else None
        w = json.loads(a["weights"])
        return cls(
            freq=ds["freq"].values, reference=ds["reference"].values, level=ds["level"].values,
            notch_factor=ds["notch_factor"].values, control_accel=ds["control_accel"].values,
            control_value=ds["control_value"].values, control_names=tuple(str(c) for c in ds["control"].values),
            strategy=a["strategy"], weights=None if w is None else np.array(w), interface=labels("interface"),
            interface_accel=ds["interface_accel"].values, interface_force=ds["interface_force"].values,
            drive=(int(a["drive_node"]), int(a["drive_component"])), drive_force=ds["drive_force"].values,
            recovered=ds["recovered"].values, recovered_labels=labels("output"),
            shaker_accel=ds["shaker_accel"].values, shaker_labels=labels("shaker"),
            body=None if int(a["body"]) < 0 else int(a["body"]), armature_relative=rel,
            limit_names=tuple(str(c) for c in ds["limit"].values), limit_kinds=tuple(str(c) for c in ds["limit_kind"].values),
            limit_values=ds["limit_value"].values, limiting=ds["limiting"].values,
            notches=[Notch(**{**n, "channels": tuple(n["channels"])}) for n in json.loads(a["notches"])],
            warnings=json.loads(a["warnings"]), ratings=json.loads(a.get("ratings", "{}")),
        )

