"""Plots and the HTML report of a study (moved from ``studies.py``)."""

from __future__ import annotations

import json
import os
from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from .._plotting import PlotResult, new_axes
from .analysis import (
    _constant_value,
    _meta,
    _metric_names,
    _nan_counts,
    _numeric,
    _parameter_columns,
    sample_dims,
    sensitivity,
    summary,
)
from .parameters import StudyError

if TYPE_CHECKING:  # pragma: no cover
    import xarray

# ============================================================================ plots and report
def plot_envelope(ds: xarray.Dataset, metric: str, x: str | None = None, q: Sequence[float] = (50, 95, 99),
                  ax: Any = None, logy: bool = False, logx: bool | None = None) -> PlotResult:
    """Percentile envelope of a metric against ``x`` (a metric dim or a grid parameter).

    Draws P50/P95/P99 (or ``q``) lines and the min-max band over the other study
    dims (the largest over any remaining metric dims).  ``logx`` defaults to a log axis
    when ``x`` is positive and spans more than a decade.  Returns a :class:`~dynmass.PlotResult`
    (figure and axes ``"envelope"``).
    """

    name = _metric_names(ds, metric)[0]
    da = ds[name]
    sd = sample_dims(ds)
    own = [d for d in da.dims if d not in sd]
    if x is None:
        if own:
            x = str(own[0])
        elif _meta(ds)["grid"]:
            x = _meta(ds)["grid"][0]
        else:
            raise StudyError(f"x: metric {name!r} is a scalar of a Monte Carlo; use plot_histogram")
    if x not in da.dims:
        raise StudyError(f"x: {x!r} is not a dimension of {name!r} (it has {da.dims})")
    red = [d for d in sd if d != x]
    if not red:
        raise StudyError(f"x: nothing left to take percentiles over once {x!r} is the abscissa")
    others = [d for d in own if d != x]
    s = summary(ds, name, q, red)[name]
    if others:  # worst over the remaining metric dims (e.g. components)
        s = s.max(others)
    fig, (ax,) = new_axes(ax, figsize=(8, 4.5), layout="constrained")
    xv = s[x].values if x in s.coords else np.arange(s.sizes[x])
    ax.fill_between(xv, s.sel(stat="min").values, s.sel(stat="max").values, color="0.85", label="min-max")
    styles = ["-", "--", ":", "-."]
    for j, p in enumerate(q):
        ax.plot(xv, s.sel(stat=f"P{float(p):g}").values, styles[j % 4], label=f"P{float(p):g}")
    ax.set_xlabel(x + (" [Hz]" if x == "freq" else ""))
    ax.set_ylabel(name + (" (magnitude)" if np.iscomplexobj(da) else ""))
    xnum = np.asarray(xv, dtype=float) if np.asarray(xv).dtype.kind in "biuf" else None
    if logx is None:
        logx = xnum is not None and bool(np.all(xnum > 0)) and xnum.max() > 10 * xnum.min()
    if logx:
        ax.set_xscale("log")
    if logy:
        ax.set_yscale("log")
    ax.grid(True, alpha=0.3)
    ax.legend()
    ax.set_title(f"{name}: envelope over {', '.join(red)}")
    return PlotResult.of({"envelope": fig}, {"envelope": ax})


def _histogram_groups(ds: xarray.Dataset, y: xarray.DataArray, by: str | None,
                      most: int = 8) -> tuple[str | None, list[tuple[str, np.ndarray]]]:
    """(grid parameter, [(label, finite values)]) of a scalar metric, one group per level."""
    grid = list(_meta(ds)["grid"])
    if by is None:
        by = next((g for g in grid if ds.sizes[g] <= most), None) if grid else None
    elif by not in grid:
        raise StudyError(f"by: {by!r} is not a grid parameter of this study (they are {grid})")
    if by is None or ds.sizes[by] < 2:
        v = y.values.ravel()
        return None, [("", v[np.isfinite(v)])]
    out = []
    for level in ds[by].values:
        v = y.sel({by: level}).values.ravel()
        lab = f"{by} = {level:.4g}" if isinstance(level, (float, np.floating)) else f"{by} = {level}"
        out.append((lab, v[np.isfinite(v)]))
    return by, out


def plot_histogram(ds: xarray.Dataset, metric: str, bins: int = 30, q: Sequence[float] = (50, 95, 99),
                   ax: Any = None, by: str | None = None) -> PlotResult:
    """Histogram of a scalar metric over the finished cases, with percentile lines.

    A study with grid parameters pools different populations: the histogram is drawn
    per level of the grid parameter ``by`` (default the first one with at most 8
    levels), each with its own percentiles, so no percentile falls between two levels.
    A (numerically) constant metric is drawn as one bar and said to be constant.
    """

    name = _metric_names(ds, metric)[0]
    y = _numeric(ds[name], ds["status"])
    by, groups = _histogram_groups(ds, y, by)
    fig, (ax,) = new_axes(ax, figsize=(7, 4), layout="constrained")
    allv = np.concatenate([v for _, v in groups])
    const = _constant_value(allv)
    n_nan = _nan_counts(ds, name)[0]
    if const is not None:
        ax.bar([const], [allv.size], width=max(abs(const), 1.0) * 0.02, color="C0", alpha=0.7)
        ax.set_title(f"{name}: constant = {const:.6g} over {allv.size} cases")
    else:
        edges = np.histogram_bin_edges(allv, bins=bins) if allv.size else bins
        styles = ["--", ":", "-.", (0, (5, 1))]
        for g, (lab, v) in enumerate(groups):
            color = f"C{g}"
            ax.hist(v, bins=edges, color=color, alpha=0.45 if by else 0.7, label=lab or None)
            if v.size:
                for j, p in enumerate(q):
                    pv = np.percentile(v, p)
                    ax.axvline(pv, color=color if by else f"C{j + 1}", ls=styles[j % 4],
                               label=f"{lab + ': ' if lab else ''}P{float(p):g} = {pv:.4g}")
        grouped = f", per {by}" if by else ""
        ax.set_title(f"{name} ({allv.size} cases{grouped})")
    if n_nan:
        ax.set_title(ax.get_title() + f"; {n_nan} NaN cases not shown")
    ax.set_xlabel(name)
    ax.set_ylabel("cases")
    if ax.get_legend_handles_labels()[0]:
        ax.legend(fontsize="small")
    return PlotResult.of({"histogram": fig}, {"histogram": ax})


def plot_scatter(ds: xarray.Dataset, metric: str, parameter: str, ax: Any = None) -> PlotResult:
    """A scalar metric against one parameter, every finished case a dot."""

    name = _metric_names(ds, metric)[0]
    pn, cols = _parameter_columns(ds)
    if parameter not in pn:
        raise StudyError(f"parameter: {parameter!r} is not a parameter of this study (it has {pn})")
    xv = cols[pn.index(parameter)].values.ravel()
    y = _numeric(ds[name], ds["status"])
    if y.ndim != len(sample_dims(ds)):
        raise StudyError(f"metric: {name!r} is not a scalar per case")
    yv = y.transpose(*sample_dims(ds)).values.ravel()
    fig, (ax,) = new_axes(ax, figsize=(6, 4), layout="constrained")
    ax.plot(xv, yv, ".", alpha=0.6)
    ax.set_xlabel(parameter)
    ax.set_ylabel(name)
    ax.grid(True, alpha=0.3)
    return PlotResult.of({"scatter": fig}, {"scatter": ax})


def plot_sensitivity(ds: xarray.Dataset, metrics: Any = None, method: str | None = None, ax: Any = None) -> PlotResult:
    """Heat map of :func:`sensitivity` (scalar metrics x parameters), values annotated."""

    sens = sensitivity(ds, metrics, method)
    names = [m for m in sens.data_vars if sens[m].ndim == 1]
    if not names:
        raise StudyError("metrics: no scalar metric to show")
    mat = np.array([sens[m].values for m in names])
    params = [str(p) for p in sens["parameter"].values]
    fig, (ax,) = new_axes(ax, figsize=(3.0 + 1.1 * len(params), 1.0 + 0.5 * len(names)), layout="constrained")
    lim = 1.0
    im = ax.imshow(mat, cmap="RdBu_r" if sens.attrs["method"] != "variance" else "viridis",
                   vmin=-lim if sens.attrs["method"] != "variance" else 0, vmax=lim, aspect="auto")
    ax.set_xticks(range(len(params)), params, rotation=30, ha="right")
    ax.set_yticks(range(len(names)), names)
    for i in range(mat.shape[0]):
        for j in range(mat.shape[1]):
            ax.text(j, i, "-" if not np.isfinite(mat[i, j]) else f"{mat[i, j]:.2f}", ha="center", va="center", fontsize=8)
    fig.colorbar(im, ax=ax, label=sens.attrs["method"])
    ax.set_title(f"sensitivity ({sens.attrs['method']})")
    return PlotResult.of({"sensitivity": fig}, {"sensitivity": ax})


def _summary_rows(ds: xarray.Dataset) -> tuple[list[str], list[list[str]]]:
    """The summary table of the scalar metrics: finite cases, NaN cases, statistics, a note.

    A metric that returned NaN in some finished cases is summarised over the others,
    and the count says so; a constant metric is marked ``constant``.
    """
    meta = _meta(ds)
    scalars = [m for m in meta.get("metrics_meta", {}) if not meta["metrics_meta"][m]["dims"]]
    s = summary(ds, scalars) if scalars else None
    header = ["metric", "cases", "NaN"] + ([str(v) for v in s["stat"].values] if s is not None else []) + ["note"]
    rows = []
    for m in scalars:
        assert s is not None
        n_nan, n_used = s[m].attrs["n_nan"], s[m].attrs["n_used"]
        y = _numeric(ds[m], ds["status"]).values
        const = _constant_value(y)
        note = "" if const is None else f"constant = {const:.6g}"
        if n_used == 0:
            note = "no finite value"
        elif n_nan:
            note = (note + "; " if note else "") + f"statistics over the {n_used} finite cases"
        rows.append([m, str(n_used), str(n_nan)] + [f"{v:.4g}" for v in s[m].values] + [note])
    return header, rows


def write_report(ds: xarray.Dataset, path: str | os.PathLike[str], title: str | None = None) -> Path:
    """An HTML report: study description, summary table, histograms or envelopes, sensitivity."""
    import matplotlib.pyplot as plt

    from ..report import figure_to_html, table_html, write_html_report

    meta = _meta(ds)
    sections = []
    desc = [["function", meta["func"]], ["cases", f"{ds.attrs.get('n_done')} done / {meta['n_cases']} "
                                               f"({ds.attrs.get('n_failed', 0)} failed)"],
            ["dims", " x ".join(f"{d}={n}" for d, n in zip(meta["dims"], meta["shape"]))]]
    desc += [[k, json.dumps(v)] for k, v in meta["parameters"].items()]
    if meta["fixed"]:
        desc.append(["constants", json.dumps(meta["fixed"])])
    sections.append(("Study", table_html(["", ""], desc)))
    header, rows = _summary_rows(ds)
    if rows:
        sections.append(("Summary over the cases", table_html(header, rows)))
    nan_notes = [[m, str(n)] for m in meta.get("metrics_meta", {}) if (n := _nan_counts(ds, m)[0])]
    if nan_notes:
        sections.append(("Cases that returned NaN (left out of the statistics)", table_html(["metric", "NaN cases"], nan_notes)))
    for m, mm in meta.get("metrics_meta", {}).items():
        try:
            if mm["dims"]:
                fig = plot_envelope(ds, m).figure
            elif meta["random"]:
                fig = plot_histogram(ds, m).figure
            else:
                fig = plot_envelope(ds, m).figure
        except StudyError:
            continue
        sections.append((m, figure_to_html(fig, m)))
        plt.close(fig)
    try:
        fig = plot_sensitivity(ds).figure
        sections.append(("Sensitivity", figure_to_html(fig, "sensitivity")))
        plt.close(fig)
    except (StudyError, ValueError):
        pass
    return write_html_report(path, title or f"dynmass study: {meta['name']}", sections)


