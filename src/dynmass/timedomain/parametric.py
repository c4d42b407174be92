"""Parametric study of the closed-loop test (the paper's analog-simulation study).

"A parametric study of the influence of the modal damping on the structural response was
conducted by arbitrarily decreasing or increasing the damping of each mode ... In
addition, a limited number of runs were made with some degree of nonlinearities for both
damping and natural frequencies of some critical modes" -- and several sweep rates and
compressor speeds.  :func:`run_cases` is that loop: each :class:`Case` modifies the base
plant (damping scale, nonlinear modes) and controller (sweep rate, compression fraction,
maximum correction speed, any other setting), runs :func:`~dynmass.timedomain.simulate`
and keeps the metrics and the per-update records.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np

from .._plotting import PlotResult, new_axes
from ..errors import InputTypeError
from ..io._results import ResultMixin
from .controller import SineController, SineSweep
from .plant import NonlinearMode, Plant
from .shaker import Shaker
from .simulate import TimeResult, simulate

if TYPE_CHECKING:  # pragma: no cover
    import xarray

__all__ = ["Case", "StudyResult", "grid", "run_cases"]


@dataclass(frozen=True)
class Case:
    """One run of a parametric study (``None`` = keep the base setting).

    Parameters
    ----------
    name : str
        Label (default: built from the changes).
    damping : float
        Scale factor on every modal damping of the plant.
    rate : float, optional
        Sweep rate (oct/min or Hz/s, as the base sweep).
    compression : float, optional
        Compression fraction per update.
    max_rate : float, optional
        Maximum correction speed in dB/s (``math.inf`` removes the base limit).
    nonlinear : sequence of NonlinearMode, optional
        Amplitude-dependent modes (``()`` makes the plant linear).
    settings : mapping
        Any other controller setting (``delay=``, ``update=``, ``estimator=`` ...).

    Examples
    --------
    >>> Case(damping=0.5, max_rate=20.0).label
    'damping x0.5, max 20 dB/s'
    """

    name: str = ""
    damping: float = 1.0
    rate: float | None = None
    compression: float | None = None
    max_rate: float | None = None
    nonlinear: Sequence[NonlinearMode] | None = None
    settings: Mapping[str, Any] = field(default_factory=dict)

    @property
    def label(self) -> str:
        if self.name:
            return self.name
        parts = []
        if self.damping != 1.0:
            parts.append(f"damping x{self.damping:g}")
        if self.rate is not None:
            parts.append(f"rate {self.rate:g}")
        if self.compression is not None:
            parts.append(f"compression {self.compression:g}")
        if self.max_rate is not None:
            parts.append("no rate limit" if math.isinf(self.max_rate) else f"max {self.max_rate:g} dB/s")
        if self.nonlinear:
            parts.append(f"{len(self.nonlinear)} nonlinear mode(s)")
        parts += [f"{k}={v}" for k, v in self.settings.items()]
        return ", ".join(parts) or "baseline"

    def apply(self, plant: Plant, controller: SineController) -> tuple[Plant, SineController]:
        """The modified plant and controller of this case."""
        p = plant if self.damping == 1.0 else plant.scaled_damping(self.damping)
        if self.nonlinear is not None:
            p = p.with_nonlinear(tuple(self.nonlinear))
        changes: dict[str, Any] = dict(self.settings)
        if self.rate is not None:
            if not isinstance(controller.sweep, SineSweep):
                raise InputTypeError("rate: the base controller dwells; a sweep rate needs a SineSweep")
            changes["sweep"] = controller.sweep.replace(rate=self.rate)
        if self.compression is not None:
            changes["compression"] = self.compression
        if self.max_rate is not None:
            changes["max_rate"] = None if math.isinf(self.max_rate) else self.max_rate
        c = controller.replace(**changes) if changes else controller.replace()
        return p, c


def grid(
    damping: Sequence[float] = (1.0,),
    rate: Sequence[float | None] = (None,),
    compression: Sequence[float | None] = (None,),
    max_rate: Sequence[float | None] = (None,),
    nonlinear: Sequence[Sequence[NonlinearMode] | None] = (None,),
) -> list[Case]:
    """All combinations of the given settings as cases (Cartesian product).

    Examples
    --------
    >>> len(grid(damping=(0.5, 1, 2), max_rate=(10.0, 40.0)))
    6
    """
    return [Case("", d, r, c, m, nl) for d, r, c, m, nl in itertools.product(damping, rate, compression, max_rate, nonlinear)]


@dataclass(frozen=True, eq=False, repr=False)
class StudyResult(ResultMixin):
    """Results of :func:`run_cases`: one :class:`TimeResult` and one metrics dict per case (a frozen dataclass)."""

    cases: list[Case]
    results: list[TimeResult]

    def __post_init__(self) -> None:
        object.__setattr__(self, "cases", list(self.cases))
        object.__setattr__(self, "results", list(self.results))

    @property
    def labels(self) -> list[str]:
        return [c.label for c in self.cases]

    @property
    def metrics(self) -> list[dict[str, float]]:
        return [r.metrics for r in self.results]

    def metric(self, name: str) -> np.ndarray:
        """One metric across the cases (n_cases,)."""
        if self.results and name not in self.results[0].metrics:
            raise InputTypeError(f"name: unknown metric {name!r}; have {sorted(self.results[0].metrics)}")
        return np.array([r.metrics[name] for r in self.results])

    _COLUMNS = ("max_overshoot_db", "max_undershoot_db", "rms_error_db", "max_rate_db_s", "max_limit_db", "aborted")

    def table(self) -> str:
        """Text table of the main metrics per case."""
        head = f"{'case':<34}" + "".join(f"{c:>18}" for c in self._COLUMNS)
        rows = [head, "-" * len(head)]
        for lab, m in zip(self.labels, self.metrics):
            rows.append(f"{lab[:34]:<34}" + "".join(f"{m[c]:>18.3f}" for c in self._COLUMNS))
        return "\n".join(rows)

    def __str__(self) -> str:
        return self.table()

    def __repr__(self) -> str:
        return f"StudyResult({len(self.cases)} cases)"

    def to_xarray(self) -> xarray.Dataset:
        """Metrics as an :class:`xarray.Dataset` over the dimension ``case``."""
        import xarray as xr

        names = sorted(self.results[0].metrics) if self.results else []
        return xr.Dataset({k: (("case",), self.metric(k)) for k in names}, coords={"case": self.labels})

    def plot(self, *, ax: Any = None) -> PlotResult:
        """Control error and rate of change of the correction against frequency, one curve per case.

        A :class:`~dynmass.PlotResult` with the figure ``"cases"`` and the axes ``"cases/error"``
        and ``"cases/rate"``; ``ax``: two existing axes to draw into instead.
        """
        new = ax is None
        fig, (a1, a2) = new_axes(ax, 2, nrows=2, sharex=True, figsize=(10, 7))
        for lab, r in zip(self.labels, self.results):
            u = r.updates
            ok = u["valid"]
            a1.semilogx(u["freq"][ok], u["error_db"][ok], lw=0.9, label=lab)
            a2.semilogx(u["freq"], u["rate_db_s"], lw=0.7, label=lab)
        a1.axhline(0, color="k", lw=0.5)
        a1.set_ylabel("control - reference [dB]")
        a1.set_title("control error")
        a2.set_ylabel("drive correction rate [dB/s]")
        a2.set_xlabel("frequency [Hz]")
        a2.set_title("rate of change of the correction (compressor speed)")
        for a in (a1, a2):
            a.grid(True, which="both", alpha=0.3)
        a1.legend(fontsize="small")
        if new:
            fig.tight_layout()
        return PlotResult.of({"cases": fig}, {"cases/error": a1, "cases/rate": a2})


def run_cases(
    plant: Plant,
    shaker: Shaker | None,
    controller: SineController,
    fs: float,
    cases: Sequence[Case],
    *,
    progress: bool = False,
    record: Any = (),
    decimate: int = 1,
    duration: float | None = None,
    client: Any = None,
    scheduler: str | None = None,
    workers: int | None = None,
) -> StudyResult:
    """Run every case and return the metrics and records per case.

    In this process (a plain loop) by default; with ``client`` or ``scheduler`` the
    cases run in parallel on a dask.distributed cluster, obtained as
    :meth:`dynmass.studies.Study.run` does (:func:`dynmass.studies.dask_client`:
    ``scheduler="local"`` starts a :func:`~dynmass.studies.local_cluster` of
    ``workers``, an address connects to a running one) -- the same results, case by
    case.  For thousands of cases reduced to metrics, resumable from a store, use
    :class:`dynmass.studies.Study` with the built-in ``"closed_loop"`` case.

    Parameters
    ----------
    plant, shaker, controller, fs
        The base set-up (see :func:`~dynmass.timedomain.simulate`).
    cases : sequence of Case
        E.g. :func:`grid` or a hand-made list.
    progress : bool
        A progress bar per run.
    record : labels
        Time histories to keep per run (default none: only the per-update records,
        which is what the metrics and plots need).
    decimate, duration
        Passed to :func:`simulate`.
    client, scheduler, workers
        Where to run (see above); ``progress`` is then ignored.

    Examples
    --------
    >>> from dynmass import timedomain as td
    >>> from dynmass.examples.setups import example_setup
    >>> plant, shaker, ctrl = example_setup(20.0, 20.5, 4.0, n_modes=12, limits=False)
    >>> st = td.run_cases(plant, shaker, ctrl, 2000.0, [td.Case(damping=0.5), td.Case(damping=2.0)])
    >>> st.metric("aborted").tolist()
    [0.0, 0.0]
    """
    if not cases:
        raise InputTypeError("cases: expected at least one Case")
    for case in cases:
        if not isinstance(case, Case):
            raise InputTypeError(f"cases: expected dm.timedomain.Case items, got {type(case).__name__}")
    if client is None and scheduler is None:
        results = [_run_case(plant, shaker, controller, fs, case, duration, progress, record, decimate) for case in cases]
        return StudyResult(list(cases), results)
    from ..studies.engine import dask_client

    with dask_client(client, None if scheduler == "local" else scheduler, workers) as cl:
        futures = cl.map(_run_case, [plant] * len(cases), [shaker] * len(cases), [controller] * len(cases),
                         [fs] * len(cases), list(cases), [duration] * len(cases), [False] * len(cases),
                         [record] * len(cases), [decimate] * len(cases), pure=False)
        results = cl.gather(futures)
    return StudyResult(list(cases), list(results))


def _run_case(plant: Plant, shaker: Shaker | None, controller: SineController, fs: float, case: Case,
              duration: float | None, progress: bool, record: Any, decimate: int) -> TimeResult:
    p, c = case.apply(plant, controller)
    return simulate(p, shaker, c, fs, duration, progress, record=record, decimate=decimate)
