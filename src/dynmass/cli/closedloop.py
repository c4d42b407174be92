"""``dynmass simulate``: the built-in closed-loop sine test, written to a folder."""

from __future__ import annotations

from pathlib import Path

import typer

from ._common import guarded


def register(app: typer.Typer) -> None:
    @app.command()
    @guarded
    def simulate(
        out: Path = typer.Option(Path("dynmass-closed-loop"), "--out", help="Folder for the results and plots."),
        fmin: float = typer.Option(5.0, "--fmin", help="Sweep start frequency (Hz)."),
        fmax: float = typer.Option(100.0, "--fmax", help="Sweep end frequency (Hz)."),
        rate: float = typer.Option(2.0, "--rate", help="Sweep rate (oct/min)."),
        level: float = typer.Option(1.0, "--level-g", help="Control level in g (converted with g = 9.80665)."),
        fs: float = typer.Option(10000.0, "--fs", help="Simulation sample rate (Hz)."),
        modes: int = typer.Option(30, "--modes", help="System modes kept in the plant."),
        amplifier: str = typer.Option("voltage", "--amplifier", help="Amplifier mode: voltage or current."),
        decimate: int = typer.Option(10, "--decimate", help="Keep every n-th sample of the stored time histories."),
        progress: bool = typer.Option(True, "--progress/--no-progress", help="Show a progress bar."),
    ) -> None:
        """Simulate the example shaker + spacecraft sine test in closed loop (faster than real time)."""
        import matplotlib

        matplotlib.use("Agg")
        from rich.console import Console

        from dynmass import timedomain as td
        from dynmass.examples.setups import example_setup
        from dynmass.report import figure_to_html, write_html_report

        console = Console(markup=False, highlight=False)  # messages and reprs printed literally
        plant, shaker, ctrl = example_setup(fmin, fmax, rate, level, n_modes=modes, mode=amplifier)
        console.print(f"{plant}\n{shaker}\n{ctrl}")
        res = td.simulate(plant, shaker, ctrl, fs, progress=progress, decimate=decimate)
        out.mkdir(parents=True, exist_ok=True)
        nc = res.to_netcdf(out / "closed_loop.nc")
        fig = res.plot(channels=["Fz", "My"]).figure
        fig.savefig(out / "closed_loop.png", dpi=110)
        rows = "".join(f"<tr><td>{k}</td><td>{v:.4g}</td></tr>" for k, v in res.metrics.items())
        write_html_report(
            out / "report.html",
            "dynmass: closed-loop sine test simulation",
            [
                ("Set-up", f"<pre>{plant!r}\n{shaker!r}\n{ctrl!r}</pre>"),
                ("Result", f"<pre>{res!r}</pre><table>{rows}</table>"),
                ("Control, limits and drive", figure_to_html(fig, "closed loop")),
            ],
        )
        console.print(repr(res))
        console.print(f"results written to {nc} and {out / 'closed_loop.png'}")
