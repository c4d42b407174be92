"""What the runners of every study kind share (moved from ``io/run.py``)."""

from __future__ import annotations

import io as _io
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from .._plotting import PlotResult
from ..errors import FileFormatError
from ..report import atomic_write_bytes, figure_to_html

#: progress callback: (message, fraction done in [0, 1])
Progress = Callable[[str, float], None]


@dataclass
class RunResult:
    """What :func:`run_study` did.

    Attributes
    ----------
    study : the validated study
    out_dir : Path
    files : list of Path
        Files written (results, CSV, plots, report).
    result : the application's result object (e.g. a ``SineTestResult``)
    summary : str
        Plain-text summary (also in the report).
    warnings : list of str
        Model-check and application warnings met on the way.
    seconds : float
        Wall time of the run.
    models : list of (role, text)
        Model-check reports of the models used.
    figures : list of (name, html)
        The plots as embedded images (for the report).
    report_summary, report_inputs
        The report's summary block (label, value, status) and what produced it
        (``random_test`` studies).
    sections : list of (heading, html)
        Further report sections (``cla`` studies: the peak tables).
    """

    study: Any
    out_dir: Path
    files: list[Path] = field(default_factory=list)
    result: Any = None
    summary: str = ""
    warnings: list[str] = field(default_factory=list)
    seconds: float = 0.0
    models: list[tuple[str, str]] = field(default_factory=list)
    figures: list[tuple[str, str]] = field(default_factory=list)
    #: the report's summary block (label, value, status) and inputs, for the kinds that give them
    report_summary: list[tuple[str, str, str]] = field(default_factory=list)
    report_inputs: dict[str, str] = field(default_factory=dict)
    #: extra report sections (heading, trusted html), after the plots (``cla`` studies: the peak tables)
    sections: list[tuple[str, str]] = field(default_factory=list)



def _given(value: float | None) -> float:
    """A value the study schema guarantees (its validator checked it is set)."""
    assert value is not None
    return value

def _noop(_msg: str, _frac: float) -> None:
    return None


# ------------------------------------------------------------------ helpers
def _need(name: str) -> Any:
    """A public dynmass function by its SPEC name (looked up at run time)."""
    import importlib

    import dynmass as dm

    obj: Any = dm
    path = "dynmass"
    for part in name.split("."):
        path += f".{part}"
        nxt = getattr(obj, part, None)
        if nxt is None and isinstance(obj, type(dm)):
            try:  # a sub-package not imported by dynmass/__init__ (e.g. dm.timedomain)
                nxt = importlib.import_module(path)
            except ImportError:
                nxt = None
        if nxt is None:
            raise RuntimeError(f"this dynmass has no dm.{name}: the study kind needs it")
        obj = nxt
    return obj


def _open(ref: Any, base: Path, role: str, types: tuple[type, ...]) -> Any:
    obj = ref.open(base)
    if not isinstance(obj, types):
        want = " or ".join(t.__name__ for t in types)
        raise FileFormatError(f"models.{role}: {ref.label()} is a {type(obj).__name__}; the {role} must be a {want}")
    return obj


def _save_figures(figs: PlotResult, out: Path, prefix: str, write_png: bool) -> tuple[list[Path], list[tuple[str, str]]]:
    import matplotlib.pyplot as plt

    single = figs.figure if len(figs) == 1 else None  # a PlotResult; one figure is saved as <prefix>.png
    named = {prefix: single} if single is not None else dict(figs)
    files, html_parts = [], []
    for name, fig in named.items():
        if write_png:
            buf = _io.BytesIO()
            fig.savefig(buf, format="png", dpi=110, bbox_inches="tight")
            stem = prefix if single is not None else f"{prefix}_{name}"
            files.append(atomic_write_bytes(out / f"{stem}.png", buf.getvalue()))
        html_parts.append((name, figure_to_html(fig, name)))
        plt.close(fig)
    return files, html_parts


