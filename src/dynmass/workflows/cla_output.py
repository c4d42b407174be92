"""Files, plot, summary and report sections of a ``cla`` study (see :mod:`dynmass.workflows.cla`)."""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from .._plotting import PlotResult
from ..report import table_html
from ..units import G
from ._common import Progress, RunResult, _save_figures

if TYPE_CHECKING:  # pragma: no cover
    import xarray

    from .cla import CLAChain
    from .schema import CLAStudy

_AXES = ("x", "y", "z")


def limit_ratios(chain: CLAChain) -> dict[str, float]:
    """Per notched channel: the test's largest ``|load| / limit`` over the lines (<= 1 when notched)."""
    return {ch: float(np.abs(chain.sine_test.force(ch)).max() / lim) for ch, lim in chain.limits.items()}


def eqsine_dataset(chain: CLAChain) -> xarray.Dataset:
    """The equivalent sine as an xarray Dataset: SRS / Q per case, envelope, test-level breakpoints."""
    import xarray as xr

    es = chain.equivalent_sine
    cases = list(es.per_event)
    ds = xr.Dataset(
        {"eqsine": (("eqsine_case", "srs_freq", "axis"), np.stack([es.per_event[c] for c in cases])),
         "eqsine_envelope": (("srs_freq", "axis"), es.envelope),
         "test_level": (("breakpoint", "axis"), np.column_stack([p.level for p in es.profiles])),
         "test_level_freq": (("breakpoint",), es.profiles[0].freq)},
        coords={"eqsine_case": cases, "srs_freq": es.freq, "axis": list(_AXES)},
        attrs={"Q": es.Q, "test_factor": es.test_factor, "smoothing_oct": es.smoothing, "units": "m/s^2, Hz"})
    return ds


def _plot(chain: CLAChain) -> PlotResult:
    """One figure: equivalent sine per event (the chosen axis), the test level, the notched level;
    below, the test's interface loads over their CLA limits."""
    import matplotlib.pyplot as plt

    es, st, ax_i = chain.equivalent_sine, chain.sine_test, chain.axis
    fig, (top, bot) = plt.subplots(2, 1, figsize=(8.0, 7.0), sharex=True)
    events = sorted({k.rsplit(" ", 1)[0] for k in es.per_event})
    for ev in events:
        curves = np.stack([v[:, ax_i] for k, v in es.per_event.items() if k.rsplit(" ", 1)[0] == ev])
        top.loglog(es.freq, curves.max(axis=0) / G, lw=1.0, label=f"SRS/Q {ev} (max over {curves.shape[0]} cases)")
    top.loglog(es.freq, es.envelope[:, ax_i] / G, "k:", lw=1.0, label="envelope")
    prof = es.profiles[ax_i]
    top.loglog(prof.freq, prof.level / G, "k-", lw=1.8, label=f"test level (x{es.test_factor:g})")
    top.loglog(st.freq, st.level / G, "r-", lw=1.2, label="notched test level")
    top.set_ylabel(f"{_AXES[ax_i]} acceleration amplitude [g]")
    top.set_title(f"Equivalent sine (Q = {es.Q:g}) and the notched sine test")
    top.legend(fontsize=7)
    top.grid(True, which="both", alpha=0.3)
    for ch, lim in chain.limits.items():
        bot.semilogx(st.freq, np.abs(st.force(ch)) / lim, lw=1.0, label=f"{ch} (limit {lim:.4g})")
    bot.axhline(1.0, color="k", lw=1.0)
    bot.set_ylabel("|interface load| / CLA limit")
    bot.set_xlabel("frequency [Hz]")
    bot.legend(fontsize=7, ncol=3)
    bot.grid(True, which="both", alpha=0.3)
    fig.tight_layout()
    return PlotResult.of({"cla_summary": fig}, {"cla_summary/sine": top, "cla_summary/loads": bot})


def _summary(chain: CLAChain) -> str:
    res, es = chain.cla, chain.equivalent_sine
    lines = [repr(chain.identified), ""]
    for ev, sets in res.events.items():
        ex = next(iter(sets.values()))
        lines.append(f"event {ev}: {len(ex.cases)} cases, {res.time[ev].size} steps of {chain.dt:g} s")
    rows = res.envelope_table("ifl")[1]
    lines += ["", "net interface load on the spacecraft, envelope over events and cases:"]
    lines += [f"  {r[0]:3s} max {r[1]:12.5g} ({r[3]}, t = {r[4]:.4g} s)   min {r[5]:12.5g} ({r[7]}, t = {r[8]:.4g} s)"
              for r in rows]
    if chain.statistics is not None:
        p, conf = chain.statistics
        for ev, sets in res.events.items():
            smx, smn = sets["ifl"].statistical(p, conf)
            lines += ["", f"P{100 * p:g}/{100 * conf:g} of the interface load over the {len(sets['ifl'].cases)} cases of {ev} "
                      "(mean +- k std, k-factor):"]
            lines += [f"  {lab:3s} max {a:12.5g}   min {b:12.5g}" for lab, a, b in zip(sets["ifl"].labels, smx, smn)]
    prof = es.profiles[chain.axis]
    lines += ["", f"equivalent sine ({_AXES[chain.axis]}, Q = {es.Q:g}, x{es.test_factor:g}): "
              f"{prof.level.min() / G:.4g} .. {prof.level.max() / G:.4g} g over {prof.freq[0]:g}..{prof.freq[-1]:g} Hz"]
    ratios = limit_ratios(chain)
    lines += ["", "notch limits from the CLA and the test's largest load / limit:"]
    lines += [f"  {ch}: {lim:.5g}  ->  {ratios[ch]:.4f}" for ch, lim in chain.limits.items()]
    lines += ["", chain.sine_test.summary().table()]
    return "\n".join(lines)


def _sections(chain: CLAChain) -> list[tuple[str, str]]:
    head, body = chain.cla.report_section()
    es = chain.equivalent_sine
    prof = es.profiles[chain.axis]
    rows = [[f"{f:.4g}", f"{v / G:.4g}", f"{v:.4g}"] for f, v in zip(prof.freq, prof.level)]
    eq = (f"<p>SRS / Q of the interface acceleration ({_AXES[chain.axis]}), Q = {es.Q:g}, enveloped over "
          f"{len(es.per_event)} cases, breakpoints {es.smoothing:.3g} octave apart, times {es.test_factor:g}.</p>"
          + table_html(["frequency [Hz]", "level [g]", "level [m/s^2]"], rows))
    ratios = limit_ratios(chain)
    lim = table_html(["channel", "CLA limit", "test max |load| / limit"],
                     [[ch, f"{v:.5g}", f"{ratios[ch]:.4f}"] for ch, v in chain.limits.items()])
    return [(head, body), ("Equivalent sine: the test level", eq), ("Notch limits from the CLA", lim)]


def write_outputs(study: CLAStudy, out: Path, run: RunResult, chain: CLAChain, prog: Progress) -> None:
    """netCDF (extremes + equivalent sine; the sine test beside it), CSV and Excel tables, the plot, the summary."""
    from ..io.netcdf import write_dataset

    paths = study.output.paths(out)
    prog("writing the tables", 0.85)
    res_path = paths["results"]
    ds = chain.cla.to_xarray().merge(eqsine_dataset(chain))
    if chain.statistics is not None:  # P/confidence over the cases, per event and set
        p, conf = chain.statistics
        for ev, sets in chain.cla.events.items():
            for name, ex in sets.items():
                smx, smn = ex.statistical(p, conf)
                for key, val in (("stat_max", smx), ("stat_min", smn)):
                    ds[f"{ev}.{name}.{key}"] = ((f"{name}_row",), val)
                    ds[f"{ev}.{name}.{key}"].attrs.update(p=p, confidence=conf, units=ex.units)
    run.files.append(write_dataset(ds, res_path))
    run.files.append(Path(chain.sine_test.to_netcdf(res_path.with_name(f"{res_path.stem}_sine_test{res_path.suffix or '.nc'}"))))
    if study.output.csv:
        csv_path = paths["csv"]
        run.files += chain.cla.to_csv(csv_path.parent, prefix=f"{csv_path.stem}_")
    if "excel" in paths:
        run.files.append(chain.cla.to_excel(paths["excel"]))
    run.summary = _summary(chain)
    run.sections = _sections(chain)
    ratios = limit_ratios(chain)
    worst = max(ratios, key=lambda k: ratios[k])
    run.report_summary = [
        ("events x cases", f"{len(chain.cla.events)} x {sum(len(next(iter(s.values())).cases) for s in chain.cla.events.values())}", ""),
        ("test level (equivalent sine)", f"{chain.equivalent_sine.profiles[chain.axis].level.max() / G:.4g} g max", ""),
        ("interface loads within the CLA limits", f"{worst}: {ratios[worst]:.4f} of its limit",
         "ok" if ratios[worst] <= 1 + 1e-6 else "fail"),
    ]
    if study.output.plots or study.output.report:
        prog("plotting", 0.9)
        files, parts = _save_figures(_plot(chain), out, "cla_summary", study.output.plots)
        run.files += files
        run.figures += parts
