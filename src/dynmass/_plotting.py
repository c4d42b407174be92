"""The one return type of every ``plot*`` of dynmass: :class:`PlotResult` (private module).

Every public ``plot`` method and ``*_plot``/``plot_*`` function returns a
:class:`PlotResult`; those that draw one axes (or one fixed set of axes) take ``ax=``
to draw into existing axes.  It lives in the lowest layer so that the FRF and the
applications above it share it (re-exported as ``dm.PlotResult`` and
``dynmass.vibtest.results.PlotResult``).

Examples
--------
>>> import matplotlib
>>> matplotlib.use("Agg")
>>> import matplotlib.pyplot as plt
>>> fig, ax = plt.subplots()
>>> _ = ax.plot([0, 1], [0, 1], label="ramp")
>>> p = PlotResult.of({"demo": fig}, {"demo": ax})
>>> list(p), p.ax is ax, list(p.lines)
(['demo'], True, ['demo/ramp'])
>>> p.close()
"""

from __future__ import annotations

from collections.abc import Iterator, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

from .errors import InputTypeError, LabelError

__all__ = ["PlotResult", "new_axes"]


@dataclass(frozen=True)
class PlotResult(Mapping[str, Any]):
    """What ``plot()`` draws: the figures by plot name, the axes and the lines by name.

    It reads as a mapping of plot name to figure (``figs["armature"]``,
    ``dict(figs)``, ``figs.values()``); :attr:`figure` and :attr:`ax` give the figure
    and the axes of a one-plot result.

    Attributes
    ----------
    figures : dict
        Plot name -> matplotlib Figure.
    axes : dict
        Axes by name: the plot name for a one-axes plot, ``"plot/panel"`` otherwise
        (``"interface_force/moment"``, ``"drive/stroke"``, ``"frf/phase"``).
    lines : dict
        ``"axes name/line label"`` -> Line2D (``"armature/Ry notched"``).

    Examples
    --------
    >>> import matplotlib
    >>> matplotlib.use("Agg")
    >>> import dynmass as dm
    >>> figs = dm.SineProfile.from_g([5, 100], 1.0).plot()
    >>> list(figs), figs.ax.get_xscale(), figs["profile"] is figs.figure
    (['profile'], 'log', True)
    >>> figs.close()
    """

    figures: dict[str, Any]
    axes: dict[str, Any] = field(default_factory=dict)
    lines: dict[str, Any] = field(default_factory=dict)

    @classmethod
    def of(cls, figures: Mapping[str, Any], axes: Mapping[str, Any]) -> PlotResult:
        """A result whose :attr:`lines` are the labelled lines found on ``axes`` (``"name/label"``)."""
        lines: dict[str, Any] = {}
        for name, a in axes.items():
            for ln in a.get_lines():
                lab = str(ln.get_label())
                if not lab.startswith("_"):
                    lines[f"{name}/{lab}"] = ln
        return cls(dict(figures), dict(axes), lines)

    @property
    def figure(self) -> Any:
        """The figure when one plot was drawn (else the first)."""
        return next(iter(self.figures.values()))

    @property
    def ax(self) -> Any:
        """The axes when one axes was drawn (else the first)."""
        return next(iter(self.axes.values()))

    def __getitem__(self, name: str) -> Any:
        if name not in self.figures:
            raise LabelError(f"plot: no figure {name!r}; drawn are {list(self.figures)}")
        return self.figures[name]

    def __iter__(self) -> Iterator[str]:
        return iter(self.figures)

    def __len__(self) -> int:
        return len(self.figures)

    def savefig(self, path: Any, **kwargs: Any) -> None:
        """Save the figure (one plot drawn) -- what code that got a bare Figure from ``plot()`` called.

        With several figures, save each by name: ``res["armature"].savefig(...)``.
        """
        if len(self.figures) != 1:
            raise LabelError(f"savefig: {len(self.figures)} figures were drawn ({list(self.figures)}); "
                             f"save each by name, e.g. plots[{next(iter(self.figures), '')!r}].savefig(path)")
        self.figure.savefig(path, **kwargs)

    def close(self) -> None:
        """Close every figure (matplotlib keeps them open otherwise)."""
        import matplotlib.pyplot as plt

        for fig in self.figures.values():
            plt.close(fig)


def new_axes(ax: Any, n: int = 1, *, nrows: int = 1, ncols: int = 1, figsize: tuple[float, float] = (8, 4),
             **kw: Any) -> tuple[Any, list[Any]]:
    """``(figure, [axes...])``: the ``n`` axes given as ``ax`` (one Axes or a sequence), or a new figure.

    A new figure has ``nrows x ncols`` axes (``plt.subplots(..., squeeze=False)``, ``kw``
    passed on); given axes must number ``n`` (:class:`~dynmass.errors.InputTypeError`
    otherwise).
    """
    if ax is None:
        import matplotlib.pyplot as plt

        fig, arr = plt.subplots(nrows, ncols, figsize=figsize, squeeze=False, **kw)
        return fig, list(arr.ravel())
    if hasattr(ax, "ravel"):  # an array of axes (plt.subplots)
        given = list(ax.ravel())
    elif isinstance(ax, Sequence):
        given = list(ax)
    else:
        given = [ax]
    if len(given) != n or not all(hasattr(a, "figure") for a in given):
        raise InputTypeError(f"ax: expected {'one matplotlib Axes' if n == 1 else f'{n} matplotlib Axes'}, got {ax!r}")
    return given[0].figure, given
