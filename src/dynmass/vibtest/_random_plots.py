"""Plots and the xarray layout of :class:`~dynmass.vibtest.random_results.RandomTestResult` (private)."""

from __future__ import annotations

import json
from collections.abc import Sequence
from dataclasses import asdict
from typing import TYPE_CHECKING, Any

import numpy as np

from .._plotting import PlotResult, new_axes
from ..dofs import DOF, format_dof
from ..errors import InputTypeError, LabelError
from ..units import G

if TYPE_CHECKING:  # pragma: no cover
    import xarray

    from .random_results import RandomTestResult

PLOTS = ("level", "interface_force", "recovered", "drive")


def _shade(ax: Any, notches: Sequence[Any]) -> None:
    """The notch bands, shaded (one legend entry)."""
    for k, n in enumerate(notches):
        ax.axvspan(n.start, max(n.end, n.start * 1.001), color="tab:red", alpha=0.12,
                   label="notch band" if k == 0 else None)


def _curves(ax: Any, f: np.ndarray, items: list[tuple[str, np.ndarray]], ylabel: str, title: str,
            notches: Sequence[Any] = ()) -> None:
    """Log-log ASD curves; those below 1e-12 of the largest (round-off of a symmetric set-up) are left out."""
    top = max((float(np.max(y)) for _, y in items), default=0.0)
    shown = [(lab, y) for lab, y in items if top > 0 and np.max(y) > 1e-12 * top]
    for lab, y in shown:
        ax.loglog(f, np.maximum(y, 1e-300), label=lab, **({"color": "k", "ls": ":"} if "limit" in lab else {}))
    _shade(ax, notches)
    if shown:
        ax.set_ylim(top * 1e-8, top * 3)
        ax.legend(fontsize="small", ncol=2 if len(shown) > 6 else 1)
    ax.set(xlabel="frequency [Hz]", ylabel=ylabel, title=title)
    ax.grid(True, which="both", alpha=0.3)


def plot_random(res: RandomTestResult, which: Sequence[str] | None, ax: Any = None) -> PlotResult:
    names = list(PLOTS) if which is None else list(which)
    bad = [w for w in names if w not in PLOTS]
    if bad:
        raise LabelError(f"which: unknown plot(s) {bad}; choose from {list(PLOTS)}")
    if not res.recovered_psd.shape[1] and "recovered" in names:
        names.remove("recovered")
    if ax is not None and len(names) != 1:
        raise InputTypeError(f"ax: give one Axes for one plot (which of length 1), got which={names}")
    f = res.freq
    figs: dict[str, Any] = {}
    axes: dict[str, Any] = {}
    for name in names:
        fig, (a,) = new_axes(ax, figsize=(8, 4))
        figs[name], axes[name] = fig, a
        if name == "level":
            ref = res.reference / G**2
            a.loglog(f, ref, "k--", label=f"reference ({res.summary().reference_grms:.2f} grms)")
            a.fill_between(f, ref / 2, ref * 2, color="0.85", label="+-3 dB")
            a.loglog(f, np.maximum(res.level / G**2, 1e-300), label=f"notched control ({res.control_grms:.2f} grms)")
            _shade(a, res.notches)
            a.set(xlabel="frequency [Hz]", ylabel="control ASD [g^2/Hz]", title="Control ASD")
            a.grid(True, which="both", alpha=0.3)
            a.legend(fontsize="small")
        elif name == "interface_force":
            items = [(nm, res.interface_force_psd[:, j]) for j, nm in enumerate(res.force_names)]
            items += [(f"{nm} limit", res.limit_values[:, j]) for j, nm in enumerate(res.limit_names)
                      if nm in res.force_names]
            _curves(a, f, items, "ASD [N^2/Hz, (N m)^2/Hz]", "Interface load on the specimen vs limit", res.notches)
        elif name == "recovered":
            items = [(format_dof(d), res.recovered_psd[:, j] / G**2) for j, d in enumerate(res.recovered_labels[:12])]
            _curves(a, f, items, "ASD [g^2/Hz]", "Specimen responses", res.notches)
        else:
            _curves(a, f, [(f"drive {format_dof(res.drive)}", res.drive_psd)], "ASD [N^2/Hz]", "Drive force", res.notches)
    return PlotResult.of(figs, axes)


def _labels(name: str, labels: Sequence[DOF]) -> dict[str, Any]:
    return {f"{name}_node": (name, np.array([d[0] for d in labels], np.int64)),
            f"{name}_component": (name, np.array([d[1] for d in labels], np.int64))}


def to_dataset(res: RandomTestResult) -> xarray.Dataset:
    import xarray as xr

    coords: dict[str, Any] = {"freq": ("freq", res.freq, {"units": "Hz"})}
    coords.update(_labels("interface", res.interface))
    coords.update(_labels("output", res.recovered_labels))
    coords.update(_labels("shaker", res.shaker_labels))
    coords["control"] = ("control", np.array(res.control_names, dtype=str))
    coords["limit"] = ("limit", np.array(res.limit_names, dtype=str))
    coords["limit_kind"] = ("limit", np.array(res.limit_kinds, dtype=str))
    a2 = "(m/s^2)^2/Hz"
    u = res.unit
    data: dict[str, Any] = {
        "reference": (("freq",), res.reference, {"units": a2, "long_name": "reference control ASD"}),
        "level": (("freq",), res.level, {"units": a2, "long_name": "achieved (notched) control ASD"}),
        "notch_factor": (("freq",), res.notch_factor, {"long_name": "level / reference"}),
        "control_value": (("freq",), res.control_value, {"units": a2}),
        "control_psd": (("freq", "control"), res.control_psd, {"units": a2}),
        "interface_accel_psd": (("freq", "interface"), res.interface_accel_psd, {"units": f"{a2}, (rad/s^2)^2/Hz"}),
        "interface_force_psd": (("freq", "interface"), res.interface_force_psd, {"units": "N^2/Hz, (N m)^2/Hz"}),
        "drive_psd": (("freq",), res.drive_psd, {"units": "N^2/Hz"}),
        "recovered_psd": (("freq", "output"), res.recovered_psd, {"units": a2}),
        "shaker_psd": (("freq", "shaker"), res.shaker_psd, {"units": a2}),
        "limit_value": (("freq", "limit"), res.limit_values, {"long_name": "limit ASD"}),
        "limiting": (("freq",), res.limiting.astype(np.int64), {"long_name": "index of the limiting channel, -1 none"}),
        "h_interface_accel": (("freq", "interface"), u.interface_accel, {"long_name": "per unit drive force"}),
        "h_interface_force": (("freq", "interface"), u.interface_force, {"long_name": "per unit drive force"}),
        "h_recovered": (("freq", "output"), u.recovered, {"long_name": "per unit drive force"}),
    }
    attrs = {
        "kind": "dynmass.RandomTestResult", "strategy": res.strategy,
        "drive_node": int(res.drive[0]), "drive_component": int(res.drive[1]),
        "body": -1 if res.body is None else int(res.body),
        "weights": json.dumps(None if res.weights is None else np.asarray(res.weights).tolist()),
        "notches": json.dumps([asdict(n) for n in res.notches]),
    }
    return xr.Dataset(data, coords=coords, attrs=attrs)
