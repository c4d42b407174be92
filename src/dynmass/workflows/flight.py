"""The runner of study files of kind ``flight`` (moved from ``io/run.py``)."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from ..errors import FileFormatError
from ..io.models import describe_model
from ._common import Progress, RunResult, _need, _open, _save_figures
from .schema import CLAStudy, FlightStudy, parse_dofs


# ------------------------------------------------------------------ flight
def _measurement(study: FlightStudy | CLAStudy) -> Any:
    """The measured accelerations as a :class:`~dynmass.io.uff.TimeHistory`."""
    from ..io.csv import read_time_csv
    from ..io.uff import TimeHistory, read_time_histories

    ms = study.measurement
    chans = None if ms.channels is None else parse_dofs(ms.channels, "measurement.channels")
    if ms.builtin is not None:
        from .. import examples as ex

        kw: dict[str, Any] = {k: v for k, v in (("noise", ms.noise), ("seed", ms.seed), ("duration", ms.duration_s), ("dt", ms.dt_s)) if v is not None}
        rec = ex.shutdown_record(**kw)
        th = TimeHistory(rec.time, rec.accel, rec.meas_dofs)
        return th if chans is None else th.sel(chans)
    assert ms.file is not None
    p = Path(ms.file)
    if not p.is_absolute():
        p = study.base_dir / p
    fmt = ms.format or ("csv" if p.suffix.lower() == ".csv" else "uff")
    # a flight record is accelerations: a record in m, N, ... is refused, never identified as one
    if fmt == "csv":
        return read_time_csv(p, chans, quantity="acceleration")
    return read_time_histories(p, chans, quantity="acceleration")


def _run_flight(study: FlightStudy, out: Path, prog: Progress) -> RunResult:
    from ..frf import FRF
    from ..models.fe import FEModel
    from ..models.modal import ModalModel

    identify_force = _need("identify_force")
    base = study.base_dir
    fl = study.flight
    prog("reading the measurement", 0.05)
    th = _measurement(study)
    prog("reading the composite model", 0.1)
    composite = _open(study.models.composite, base, "composite", (ModalModel, FEModel))
    force_dofs = parse_dofs(fl.force_dofs, "flight.force_dofs")
    meas = th.dofs if fl.meas_dofs is None else parse_dofs(fl.meas_dofs, "flight.meas_dofs")
    th = th.sel(meas)
    band = fl.band()
    prog(f"identifying {len(force_dofs)} forcing functions from {len(meas)} channels ({th.time.size} samples)", 0.2)
    ident = identify_force(
        th.data, th.dt, composite, force_dofs, meas, band=band,
        regularization=None if fl.regularization == "none" else fl.regularization, alpha=fl.alpha,
        pre_event=fl.pre_event_s, difference=fl.difference, noise=fl.noise, denoise=fl.denoise, t0=float(th.time[0]),
    )
    run = RunResult(study, out, result=ident)
    run.models = [
        (f"measurement ({study.measurement.label()})", f"{th!r}, dt = {th.dt:g} s, channels {list(th.dofs)}"),
        (f"composite ({study.models.composite.label()})", describe_model(composite, max_modes=20)),
    ]
    prog("writing the identified forces", 0.5)
    run.files.append(ident.to_netcdf(study.output.paths(out)["results"]))
    summary = [repr(ident)]
    pred = None
    if study.models.old is not None and study.models.new is not None:
        from ..models.cantilever import CraigBampton

        predict_response = _need("predict_response")
        old = _open(study.models.old, base, "old", (CraigBampton, FRF))
        new = _open(study.models.new, base, "new", (CraigBampton, FRF))
        if fl.interface is None:
            raise FileFormatError("flight.interface: the interface DOFs are needed for a prediction (e.g. '1020:123456')")
        iface = parse_dofs(fl.interface, "flight.interface")
        prog("predicting the response of the new spacecraft", 0.6)
        pred = predict_response(ident, composite, force_dofs, iface, old, new, band=band, Q=fl.srs_q)
        stem = Path(study.output.results)
        run.files.append(pred.to_netcdf(study.output.paths(out)["results"].with_name(f"{stem.stem}_prediction{stem.suffix or '.nc'}")))
        summary.append(repr(pred))
        run.models += [(f"old ({study.models.old.label()})", describe_model(old, max_modes=10)),
                       (f"new ({study.models.new.label()})", describe_model(new, max_modes=10))]
        run.result = (ident, pred)
    if study.output.csv:
        run.files += _flight_csv(ident, pred, study.output.paths(out)["csv"])
    if study.output.uff:
        from ..io.uff import TimeHistory, write_time_histories

        run.files.append(write_time_histories(study.output.paths(out)["uff"], TimeHistory(ident.time, ident.force, ident.force_dofs, "N"),
                                              quantity="force", title="dynmass identified forcing function"))
    if study.output.plots or study.output.report:
        prog("plotting", 0.8)
        for name, r in (("identified", ident), ("prediction", pred)):
            if r is not None and hasattr(r, "plot"):
                files, parts = _save_figures(r.plot(), out, f"flight_{name}", study.output.plots)
                run.files += files
                run.figures += parts
    run.summary = "\n\n".join(summary)
    return run


def _flight_csv(ident: Any, pred: Any, path: Path) -> list[Path]:
    from ..dofs import format_dof
    from ..io.csv import write_table

    cols: dict[str, Any] = {"time": np.asarray(ident.time)}
    units = {"time": "s"}
    for j, d in enumerate(ident.force_dofs):
        cols[f"force_{format_dof(d)}"] = ident.force[:, j]
        units[f"force_{format_dof(d)}"] = "N" if d[1] <= 3 else "N m"
    if pred is not None and np.asarray(pred.time).shape == np.asarray(ident.time).shape:
        for j, d in enumerate(pred.interface):
            cols[f"new_interface_force_{format_dof(d)}"] = pred.interface_force[:, j]
            units[f"new_interface_force_{format_dof(d)}"] = "N" if d[1] <= 3 else "N m"
        for j, d in enumerate(pred.recovered_dofs):
            cols[f"new_accel_{format_dof(d)}"] = pred.recovered[:, j]
            units[f"new_accel_{format_dof(d)}"] = "m/s^2"
    return [write_table(path, cols, units)]


