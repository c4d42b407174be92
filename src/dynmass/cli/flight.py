"""``dynmass flight``: flight forcing functions on the built-in launch vehicle, end to end.

A synthetic Centaur engine shutdown (:func:`dynmass.examples.shutdown_record`: the
known force pushed through the hidden-truth FE model of launch vehicle + spacecraft,
plus noise) is measured at the six interface DOFs; the forcing function at the base
is identified with the truncated modal model (paper Eq. 33-34), then drives the new
spacecraft after uncoupling the old one (Eq. 22).  Writes ``report.html`` (plots
embedded: the paper's Figs. 5-6, the prediction and its SRS) and ``results.nc``.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import typer

from ._common import guarded, stage_progress


def error_tables(rec: Any, est: Any, pred: Any, band: float) -> tuple[list[Any], list[Any]]:
    """Rows of the two error tables, each component's error relative to its own peak.

    Identification: the estimate against the known force change.  Prediction: the peak
    interface loads on the new spacecraft against the direct simulation of the hidden
    truth (:func:`dynmass.examples.direct_interface_loads`) driven by the true force.
    """
    import numpy as np

    import dynmass as dm
    from dynmass.dofs import format_dof

    true = rec.force - rec.force[0]
    err = np.abs(est.force - true).max(axis=0)
    peak_true = np.abs(true).max(axis=0)
    units = ["N"] * 3 + ["N m"] * 3
    id_rows = [(format_dof(d), f"{peak_true[j]:.4g}", f"{err[j]:.4g}", units[j], f"{100 * err[j] / peak_true[j]:.2f}",
                f"{100 * err[j] / dm.examples.THRUST:.3f}") for j, d in enumerate(rec.force_dofs)]
    ref = np.abs(dm.examples.direct_interface_loads(true, rec.dt, dm.examples.new_spacecraft_fe(), band=band)).max(axis=0)
    pk = pred.peak_interface_force
    pk_rows = [(format_dof(d), f"{pk[j]:.4g}", f"{ref[j]:.4g}", units[j], f"{100 * (pk[j] / ref[j] - 1):+.1f}")
               for j, d in enumerate(pred.interface)]
    return id_rows, pk_rows


def run_flight(
    out: Path,
    noise: float = 0.02,
    band: float = 100.0,
    fmax: float = 150.0,
    regularization: str | None = "tikhonov",
    seed: int = 0,
    denoise: bool = True,
    step: Any = None,
) -> tuple[Any, Any, Any, Path, Path, Any]:
    """Run the chain and write the report; returns (record, estimate, prediction, report, netCDF, error tables).

    ``step(name)``, when given, is called as each stage starts (a progress bar).
    """
    step = step or (lambda name: None)
    step("flight record")
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import xarray as xr

    import dynmass as dm
    from dynmass.io._common import provenance
    from dynmass.io.netcdf import write_dataset
    from dynmass.report import figure_to_html, table_html, write_html_report

    lv = dm.examples
    rec = lv.shutdown_record(noise=noise, seed=seed)
    model = lv.composite_modes(fmax=fmax)
    step("identification")
    est = dm.identify_force(rec.accel, rec.dt, model, rec.force_dofs, rec.meas_dofs, band=band,
                            regularization=regularization, pre_event=0.4, difference=True,
                            denoise="wiener" if denoise else None)
    step("prediction")
    pred = dm.predict_response(est, model, interface=lv.LV_INTERFACE, old=lv.spacecraft(), new=lv.new_spacecraft())
    step("direct simulation of the truth")
    id_rows, pk_rows = error_tables(rec, est, pred, band)
    step("report")
    fig56 = est.plot(component=2).figure
    fig_pred = pred.plot().figure
    fig_gcv, ax = plt.subplots(figsize=(6, 3.5))
    if est.gcv is not None:
        ax.loglog(*est.gcv)
        ax.axvline(est.alpha, color="C3", ls="--", label=f"chosen {est.alpha:.3g}")
        ax.legend()
    ax.set(xlabel="relative level alpha", ylabel="GCV", title="generalised cross-validation")
    ax.grid(True, which="both", alpha=0.3)
    setup = (
        f"<pre>truth   : {lv.composite_fe()!r} (non-proportional damping, every mode)\n"
        f"model   : {model!r}\nrecord  : {rec.time.size} samples at dt = {rec.dt:g} s, noise {100 * noise:g} % of RMS\n"
        f"estimate: {est!r}\nnew s/c : {lv.new_spacecraft()!r}\nresult  : {pred!r}</pre>"
    )
    report = write_html_report(
        out / "report.html",
        "dynmass flight: forcing function of a Centaur-like engine shutdown and a new spacecraft",
        [
            ("Set-up (paper Eq. 33-34)", setup),
            ("Response and identified forcing function (paper Figs. 5-6)", figure_to_html(fig56, "Figs. 5-6")),
            ("Identification error against the known force",
             table_html(["component", "peak change", "max error", "unit", "error [% of peak]", "error [% of thrust]"],
                        id_rows)),
            ("Regularisation level", figure_to_html(fig_gcv, "GCV")),
            ("Prediction for the new spacecraft", figure_to_html(fig_pred, "prediction")
             + table_html(["interface component", "predicted peak", "direct (truth) peak", "unit", "error [%]"],
                          pk_rows)),
        ],
    )
    for fig in (fig56, fig_pred, fig_gcv):
        plt.close(fig)
    ds = xr.merge([est.to_xarray().rename({"force": "identified_force"}),
                   pred.to_xarray().rename({"srs": "recovered_srs"})], compat="override", combine_attrs="drop")
    ds.attrs.update(provenance(dynmass_kind="FlightDemo"))
    nc = write_dataset(ds, out / "results.nc")
    return rec, est, pred, report, nc, (id_rows, pk_rows)


def register(app: typer.Typer) -> None:
    @app.command()
    @guarded
    def flight(
        out: Path = typer.Option(Path("dynmass-flight"), "--out", help="Folder for the report and results."),
        noise: float = typer.Option(0.02, "--noise", min=0.0, help="Measurement noise, fraction of each channel's RMS."),
        band: float = typer.Option(100.0, "--band", min=1.0, help="Upper edge of the identification band, Hz."),
        fmax: float = typer.Option(150.0, "--fmax", min=1.0, help="Truncation of the identification model, Hz."),
        regularization: str = typer.Option("tikhonov", "--regularization", help="'tikhonov', 'tsvd' or 'none'."),
        seed: int = typer.Option(0, "--seed", help="Seed of the noise."),
        denoise: bool = typer.Option(True, "--denoise/--no-denoise", help="Wiener-denoise the measurements first "
                                     "(noise levels from the 0.4 s pre-event window; the default): every predicted "
                                     "interface load within a few % instead of tens of % on the lateral components."),
    ) -> None:
        """Identify the engine-shutdown forcing function of the built-in launch vehicle and predict a new spacecraft."""
        from rich.console import Console
        from rich.table import Table

        if regularization not in ("tikhonov", "tsvd", "none"):
            raise typer.BadParameter(f"regularization: expected 'tikhonov', 'tsvd' or 'none', got {regularization!r}")
        console = Console(markup=False, highlight=False)  # messages and reprs printed literally
        stages = ("flight record", "identification", "prediction", "direct simulation of the truth", "report")
        with stage_progress("flight", stages) as step:
            _rec, est, pred, report, nc, (id_rows, pk_rows) = run_flight(
                out, noise, band, fmax, None if regularization == "none" else regularization, seed, denoise, step)
        console.print(repr(est))
        table = Table(title="Identified forcing function at the base (change at shutdown)")
        for col in ("component", "true peak", "max error", "unit", "% of peak", "% of thrust"):
            table.add_column(col, justify="right")
        for row in id_rows:
            table.add_row(*row)
        console.print(table)
        ptab = Table(title="Peak interface loads on the new spacecraft: prediction vs direct simulation of the truth")
        for col in ("component", "predicted", "direct", "unit", "error %"):
            ptab.add_column(col, justify="right")
        for row in pk_rows:
            ptab.add_row(*row)
        console.print(ptab)
        console.print(repr(pred))
        console.print(f"report written to {report}")
        console.print(f"results written to {nc}")
