"""The runner of study files of kind ``closed_loop`` (moved from ``io/run.py``)."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from ..io.models import describe_model
from ._common import Progress, RunResult, _given, _need, _open, _save_figures
from .schema import ClosedLoopStudy, parse_dofs


# -------------------------------------------------------------- closed loop
def _run_closed_loop(study: ClosedLoopStudy, out: Path, prog: Progress) -> RunResult:
    from ..frf import DynamicMass
    from ..models.cantilever import CraigBampton
    from ..models.modal import ModalModel
    from ..models.rigid import RigidBody

    simulate = _need("timedomain.simulate")
    combine_modes = _need("combine_modes")
    import dynmass.timedomain as td

    from ..examples.setups import example_shaker

    base = study.base_dir
    m = study.models
    prog("reading the models", 0.02)
    shaker = _open(m.shaker, base, "shaker", (ModalModel,))
    specimen = _open(m.specimen, base, "specimen", (CraigBampton,))
    fixture = None if m.fixture is None else _open(m.fixture, base, "fixture", (RigidBody, DynamicMass))
    pl = study.plant
    iface = parse_dofs(pl.interface, "plant.interface")
    drive = parse_dofs(pl.drive, "plant.drive")[0]
    prog("modal combination of the shaker survey and the specimen", 0.08)
    system = combine_modes(shaker, specimen, iface, fixture=fixture)
    if pl.outputs is not None:
        outputs = list(parse_dofs(pl.outputs, "plant.outputs"))
    else:
        outputs = [*iface, drive, *(specimen.recovery.labels if specimen.recovery is not None else ())]
        outputs = [d for d in dict.fromkeys(outputs) if d in set(system.dofs)]
    channels = None
    if pl.accelerometers:
        assert pl.accelerometer_node is not None
        channels = {}
        for k, a in enumerate(pl.accelerometers):
            name = a.name or f"C{k + 1}"
            channels.update(td.table_accelerometers(pl.accelerometer_node, [a.position_m], a.direction, prefix="__"))
            channels[name] = channels.pop("__1")
    plant = td.Plant(system, drive, outputs, reaction=None if pl.reaction is None else parse_dofs(pl.reaction, "plant.reaction")[0],
                     channels=channels, band=None if pl.band_hz is None else (pl.band_hz[0], pl.band_hz[1]), n_modes=pl.n_modes)
    el = study.electrics
    if el is None:
        electrics = None
    elif el.builtin == "example_shaker":
        electrics = example_shaker(el.amplifier_mode)
    else:
        amp = td.Amplifier(el.amplifier_mode, gain=_given(el.amplifier_gain), voltage_limit=el.voltage_limit_v,
                           current_limit=el.current_limit_a)
        electrics = td.Shaker(_given(el.bl_n_per_a), _given(el.resistance_ohm), _given(el.inductance_h), amp)
    sw = study.sweep
    if sw.rate_oct_per_min is not None:
        sweep = td.SineSweep(sw.start_hz, sw.stop_hz, sw.rate_oct_per_min, "log")
    else:
        sweep = td.SineSweep(sw.start_hz, sw.stop_hz, _given(sw.rate_hz_per_s), "linear")
    c = study.controller
    limits = [td.Limit(lim.key(), lim.value()) for lim in c.limits]
    monitor = [x if (x in ("Fx", "Fy", "Fz", "Mx", "My", "Mz") or not any(ch.isdigit() for ch in x[:1])) else parse_dofs(x, "monitor")[0]
               for x in c.monitor]
    ctrl = td.SineController(
        sweep, c.level(sw.start_hz, sw.stop_hz), c.channels(), strategy=c.strategy, weights=c.weights, limits=limits,
        monitor=monitor, estimation=td.EstimatorOptions(estimator=c.estimator),
        loop=td.LoopOptions(compression=c.compression, max_rate=c.max_rate_db_per_s, update=c.update_s, delay=c.delay),
        alarms=td.AlarmOptions(alarm_db=c.alarm_db, abort_db=c.abort_db),
    )
    sim = study.simulation
    prog(f"closed-loop simulation, {sweep.duration if sim.duration_s is None else sim.duration_s:.3g} s at {sim.fs_hz:g} Hz", 0.2)
    res = simulate(plant, electrics, ctrl, sim.fs_hz, sim.duration_s, progress=False,
                   record=None if sim.record is None else _channels_of(sim.record), decimate=sim.decimate)
    run = RunResult(study, out, result=res)
    run.models = [(f"shaker ({m.shaker.label()})", describe_model(shaker, max_modes=20)),
                  (f"specimen ({m.specimen.label()})", describe_model(specimen, max_modes=20)),
                  ("plant", repr(plant)), ("electrics", repr(electrics)), ("controller", repr(ctrl))]
    prog("writing the results", 0.7)
    run.files.append(res.to_netcdf(study.output.paths(out)["results"]))
    run.summary = repr(res) + "\n\n" + "\n".join(f"{k}: {v:.6g}" for k, v in res.metrics.items())
    if study.output.csv:
        from ..io.csv import write_table

        u = res.updates
        cols = {k: np.asarray(u[k], float) for k in ("time", "freq", "reference", "control", "drive", "error_db", "notch_db")
                if k in u}
        units = {"time": "s", "freq": "Hz", "reference": "m/s^2", "control": "m/s^2", "drive": "V", "error_db": "dB", "notch_db": "dB"}
        run.files.append(write_table(study.output.paths(out)["csv"], cols, {k: v for k, v in units.items() if k in cols}))
    if study.output.uff:
        from ..io.uff import TimeHistory, write_time_histories

        dof_rows = [i for i, lab in enumerate(res.labels) if isinstance(lab, tuple)]
        if dof_rows:
            th = TimeHistory(res.time, res.data[dof_rows].T, tuple(res.labels[i] for i in dof_rows))
            run.files.append(write_time_histories(study.output.paths(out)["uff"], th, title="dynmass closed-loop simulation"))
    if study.output.plots or study.output.report:
        prog("plotting", 0.8)
        files, parts = _save_figures(res.plot(), out, "closed_loop", study.output.plots)
        run.files += files
        run.figures += parts
    return run


def _channels_of(names: list[str]) -> list[Any]:
    from .schema import _channels

    return _channels(names)
