"""Plots of the survey tools: stabilisation diagram and correlation matrices."""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

import numpy as np

from .._plotting import PlotResult, new_axes

if TYPE_CHECKING:  # pragma: no cover
    from .modefit import ModeFit

_UNITS = {"accelerance": "(m/s$^2$)/N", "mobility": "(m/s)/N", "receptance": "m/N"}
_MARKS = (  # status code -> (marker, colour, label)
    ("o", "0.75", "new"),
    ("_", "tab:blue", "stable frequency"),
    ("x", "tab:green", "stable frequency + damping"),
    ("^", "tab:orange", "stable frequency + vector"),
    ("s", "tab:red", "stable (f, d, v)"),
)


def stabilization_plot(fit: ModeFit, ax: Any = None) -> PlotResult:
    """Poles of every model order (marks by stability) over the FRF sum ``sum |H|``.

    A :class:`~dynmass.PlotResult`: figure and axes ``"stabilization"`` (its twin, the FRF
    sum, ``"stabilization/frf_sum"``); ``ax``: draw into this axes.
    """
    fig, (ax,) = new_axes(ax, figsize=(9, 5))
    for code, (marker, colour, label) in enumerate(_MARKS):
        x = [p.freq[s == code] for p, s in zip(fit.poles, fit.status)]
        y = [np.full(xi.size, p.order) for xi, p in zip(x, fit.poles)]
        if sum(xi.size for xi in x):
            style = {"facecolors": "none", "edgecolors": colour} if marker in "os^" else {"c": colour}
            ax.scatter(np.concatenate(x), np.concatenate(y), marker=marker, s=14, label=label, **style)
    for f in fit.freq:
        ax.axvline(f, color="k", lw=0.6, ls=":")
    ax.set_xlabel("frequency (Hz)")
    ax.set_ylabel("model order")
    ax.set_xlim(fit.frf.freq[0], fit.frf.freq[-1])
    ax2 = ax.twinx()
    ax2.semilogy(fit.frf.freq, np.abs(fit.frf.data).sum(axis=(1, 2)), color="k", lw=0.8)
    ax2.set_ylabel(f"FRF sum $\\Sigma|H|$ {_UNITS[fit.quantity]}")
    ax.set_title(f"stabilisation diagram: {fit.n_modes} poles selected")
    ax.legend(loc="upper center", bbox_to_anchor=(0.5, -0.11), ncol=5, fontsize=7, frameon=False)
    return PlotResult.of({"stabilization": fig}, {"stabilization": ax, "stabilization/frf_sum": ax2})


def matrix_plot(matrix: Any, ax: Any = None, *, labels: tuple[Any, Any] = (None, None), title: str = "MAC",
                thresholds: tuple[float, float] | None = (0.9, 0.1)) -> PlotResult:
    """Colour map of a correlation matrix (MAC, cross-orthogonality) with its values.

    ``thresholds = (diag, off)``: diagonal terms below ``diag`` and off-diagonal terms
    above ``off`` are outlined in red (Akers & Sills: 0.95 / 0.05 strict, 0.90 / 0.10).
    Returns a :class:`~dynmass.PlotResult` (figure and axes ``"matrix"``); ``ax``: draw
    into this axes.

    Examples
    --------
    >>> import numpy as np, dynmass as dm
    >>> ax = dm.matrix_plot(np.array([[0.99, 0.2], [0.01, 0.97]])).ax
    >>> len(ax.patches)   # the 0.2 off-diagonal term is outlined
    1
    """
    import matplotlib.pyplot as plt

    m = np.abs(np.asarray(matrix, float))
    fig, (ax,) = new_axes(ax, figsize=(1.0 + 0.45 * m.shape[1], 1.0 + 0.45 * m.shape[0]))
    im = ax.imshow(m, vmin=0.0, vmax=1.0, cmap="viridis")
    plt.colorbar(im, ax=ax, fraction=0.046)
    for (i, j), v in np.ndenumerate(m):
        ax.text(j, i, f"{v:.2f}", ha="center", va="center", fontsize=7, color="w" if v < 0.5 else "k")
        if thresholds is not None:
            bad = v < thresholds[0] if i == j else v > thresholds[1]
            if bad:
                ax.add_patch(plt.Rectangle((j - 0.5, i - 0.5), 1, 1, fill=False, ec="r", lw=1.5))
    rows, cols = labels
    ax.set_yticks(range(m.shape[0]), rows if rows is not None else [str(i + 1) for i in range(m.shape[0])], fontsize=7)
    ax.set_xticks(range(m.shape[1]), cols if cols is not None else [str(j + 1) for j in range(m.shape[1])], fontsize=7)
    ax.set_xlabel("analysis mode")
    ax.set_ylabel("test mode")
    lim = "" if thresholds is None else f" (red: diag < {thresholds[0]:g}, off-diag > {thresholds[1]:g})"
    ax.set_title(title + lim, fontsize=9)
    return PlotResult.of({"matrix": fig}, {"matrix": ax})
