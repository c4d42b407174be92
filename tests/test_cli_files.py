"""``dynmass check``, ``dynmass run`` and ``dynmass examples export`` end to end.

The CI study (built-in models) and the file study (models exported to OP4/UFF/netCDF
first) run through the command line; their results agree to the UFF 55 precision;
bad input exits with 2 and a one-line message, a failed run with 1.
"""

from __future__ import annotations

import itertools
import shutil
import subprocess
import sys
from pathlib import Path

import matplotlib

matplotlib.use("Agg")

import numpy as np
import pytest
from typer.testing import CliRunner

import dynmass as dm
from dynmass.cli import app

STUDIES = Path(__file__).resolve().parents[1] / "examples" / "studies"
runner = CliRunner()


def invoke(*args):
    return runner.invoke(app, [str(a) for a in args], catch_exceptions=False)


@pytest.fixture(scope="module")
def builtin_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("builtin")
    r = invoke("run", STUDIES / "sine_test.toml", "--out", out)
    assert r.exit_code == 0, r.output
    return out, r


def test_ci_study_runs_and_writes_results_plots_report(builtin_run):
    out, r = builtin_run
    names = {p.name for p in out.iterdir()}
    assert {"sine_test.nc", "sine_test.csv", "report.html", "sine_level.png", "sine_interface_force.png"} <= names
    assert not [n for n in names if n.endswith(".tmp")]
    html = (out / "report.html").read_text()
    assert html.count("data:image/png;base64") >= 4 and "Model: specimen (builtin:spacecraft)" in html
    assert "notches" in html and "Study file" in html
    ds = dm.io.read_dataset(out / "sine_test.nc")
    assert ds["interface_force"].dtype == np.complex128
    # the study's limits hold and the control channel sits at the reference level where not notched
    my = np.abs(ds["interface_force"].values[:, 4])
    assert my.max() <= 8000.0 * (1 + 1e-9)
    free = ds["notch_factor"].values == 1.0
    assert np.allclose(np.abs(ds["interface_accel"].values[free, 2]), ds["reference"].values[free], rtol=1e-9)
    tab = dm.io.read_table(out / "sine_test.csv")
    assert np.array_equal(tab["force_My"], ds["interface_force"].values[:, 4])
    assert "files written" in r.output and "SineTestResult" in r.output


def test_file_study_from_exported_models_matches_builtin(tmp_path, builtin_run):
    r = invoke("examples", "export", tmp_path / "models", "--only", "sine_test")
    assert r.exit_code == 0, r.output
    for name in ("spacecraft.op4", "spacecraft_bset.csv", "shaker_survey.uff", "survey_fixture.nc"):
        assert (tmp_path / "models" / name).is_file()
    shutil.copy(STUDIES / "sine_test_files.toml", tmp_path / "study.toml")
    r = invoke("run", tmp_path / "study.toml", "--out", tmp_path / "out", "--quiet")
    assert r.exit_code == 0, r.output
    assert r.output.strip() == ""
    a = dm.io.read_dataset(builtin_run[0] / "sine_test.nc")
    b = dm.io.read_dataset(tmp_path / "out" / "sine_test.nc")
    for name in ("interface_force", "recovered", "drive_force", "level"):
        x, y = a[name].values, b[name].values
        # the survey's modes went through UFF 55 (6 significant digits)
        assert np.max(np.abs(x - y)) / np.max(np.abs(x)) < 1e-3, name


def test_export_ascii_op4_and_check_report(tmp_path):
    r = invoke("examples", "export", tmp_path, "--ascii")
    assert r.exit_code == 0
    r = invoke("check", tmp_path / "spacecraft.op4", tmp_path / "shaker_survey.uff", tmp_path / "survey_fixture.nc",
               "--max-modes", "8")
    assert r.exit_code == 0, r.output
    cb = dm.examples.spacecraft()
    out = r.output
    assert f"mass: {cb.mbb[0, 0]:.6g} kg" in out and "CG from interface node 1" in out and "inertia about the CG" in out
    assert "modal effective masses" in out and f"{cb.freq[0]:.3f}" in out
    assert "matrices in the file: MAA, KAA, BAA, BDOF, ATM, ATMDOF" in out
    assert "modal model: 18 modes" in out and "rigid body at node 13: mass 500 kg" in out
    r = invoke("check", tmp_path / "spacecraft.op4", "--boundary", "1:123456", "--zeta", "0.05")
    assert r.exit_code == 0 and "damping ratios: 0.05..0.05" in r.output


def test_check_builtin_and_notes(tmp_path):
    r = invoke("check", "builtin:spacecraft")
    assert r.exit_code == 0 and "statically determinate" in r.output
    mats = dm.io.read_op4(dm.io.write_craig_bampton(tmp_path / "a.op4", dm.examples.spacecraft(n_modes=4)))
    mats["MAA"][6:, 6:] *= 4.0
    dm.io.write_op4(tmp_path / "b.op4", mats)
    r = invoke("check", tmp_path / "b.op4")
    assert r.exit_code == 0 and "generalised masses are not unity" in r.output


@pytest.mark.parametrize(
    ("make", "args", "message"),
    [
        (lambda d: (d / "s.toml").write_text((STUDIES / "sine_test.toml").read_text().replace("level_g =", "level =")),
         ["run", "{d}/s.toml"], "sine_test.level: unknown key (units must be explicit: use level_g or level_ms2)"),
        (lambda d: None, ["run", "{d}/missing.toml"], "does not exist"),
        (lambda d: (d / "t.op4").write_bytes(b"\x18\x00\x00\x00" + b"\x00" * 40), ["check", "{d}/t.op4"], "truncated or corrupt"),
        (lambda d: (d / "x.uff").write_text("not a universal file\n"), ["check", "{d}/x.uff"], "UFF"),
        (lambda d: None, ["check", "builtin:nothing"], "unknown built-in 'nothing'"),
        (lambda d: None, ["check", "{d}/model.xyz"], "cannot tell the format"),
        (lambda d: None, ["check", "builtin:spacecraft", "--boundary", "1:9"], "--boundary"),
    ],
)
def test_bad_input_exits_2_with_one_line_message(tmp_path, make, args, message):
    make(tmp_path)
    r = invoke(*[a.format(d=tmp_path) for a in args])
    assert r.exit_code == 2, r.output
    err = r.stderr.strip()
    assert message in err and "Traceback" not in r.output + err
    assert len(err.splitlines()) == 1


def test_usage_errors_exit_2_and_failed_run_exits_1(tmp_path, monkeypatch):
    assert invoke("run").exit_code == 2
    assert invoke("check", "--nonsense", "x").exit_code == 2

    def boom(*a, **k):
        raise RuntimeError("solver exploded")

    monkeypatch.setattr(dm, "sine_test", boom)
    r = invoke("run", STUDIES / "sine_test.toml", "--out", tmp_path)
    assert r.exit_code == 1
    assert "run failed: RuntimeError: solver exploded" in r.stderr and "Traceback" not in r.stderr


def test_help_of_every_command_is_complete():
    top = invoke("--help")
    assert top.exit_code == 0
    for cmd in ("check", "run", "examples"):
        assert cmd in top.output
    for args, words in [
        (["run", "--help"], ["STUDY.toml", "--out", "--quiet", "Exit codes", "relative to the study file"]),
        (["check", "--help"], ["MODEL", "--boundary", "--dofmap", "--zeta", "--max-modes", "builtin:"]),
        (["examples", "--help"], ["export"]),
        (["examples", "export", "--help"], ["DIR", "--ascii", "spacecraft.op4", "shaker_survey.uff"]),
    ]:
        r = invoke(*args)
        assert r.exit_code == 0
        flat = " ".join(r.output.split())
        for w in words:
            assert w in flat, (args, w)


def test_installed_entry_point_exit_codes(tmp_path):
    """The real ``dynmass`` process: exit code 2 and no traceback on a bad study."""
    bad = tmp_path / "bad.toml"
    bad.write_text('kind = "sine_test"\n[models]\nshaker = "builtin:shaker_survey"\n')
    r = subprocess.run([sys.executable, "-c", "from dynmass.cli import main; main()", "run", str(bad)],
                       capture_output=True, text=True, timeout=120)
    assert r.returncode == 2
    assert "Traceback" not in r.stderr and "error:" in r.stderr


def test_closed_loop_study_equals_direct_simulation(tmp_path):
    from dynmass import timedomain as td
    from dynmass.examples.setups import example_setup

    text = (STUDIES / "closed_loop.toml").read_text().replace("stop_hz = 40.0", "stop_hz = 22.0")
    (tmp_path / "cl.toml").write_text(text)
    r = invoke("run", tmp_path / "cl.toml", "--out", tmp_path / "out")
    assert r.exit_code == 0, r.output
    ds = dm.io.read_dataset(tmp_path / "out" / "closed_loop.nc")
    plant, shaker, ctrl = example_setup(f_start=20.0, f_end=22.0, rate=4.0, n_modes=30)
    ref = td.simulate(plant, shaker, ctrl, fs=2000.0, progress=False)
    assert ds.attrs["status"] == "completed"
    assert np.allclose(ds["control"].values, ref.updates["control"], rtol=1e-9, atol=1e-9)
    assert np.allclose(ds["freq"].values, ref.updates["freq"], rtol=1e-12)
    tab = dm.io.read_table(tmp_path / "out" / "closed_loop_updates.csv")
    assert np.array_equal(tab["control"], ds["control"].values)


# ---- issue 13: dynmass check names the matrices
def test_check_names_the_matrices_and_recognises_nastran_names(tmp_path):
    cb = dm.examples.spacecraft(n_modes=5)
    mats = dm.io.read_op4(dm.io.write_craig_bampton(tmp_path / "cb.op4", cb))
    renamed = {"MCB": mats["MAA"], "KCB": mats["KAA"], "BCB": mats["BAA"], "BDOF": mats["BDOF"]}
    p = dm.io.write_op4(tmp_path / "odd.op4", renamed)
    r = runner.invoke(app, ["check", str(p)])
    assert r.exit_code == 2 and "pass names=" in r.output
    r = invoke("check", p, "--mass", "MCB", "--stiffness", "KCB", "--damping", "BCB")
    assert r.exit_code == 0, r.output
    assert "5 fixed-interface modes" in r.output and f"mass: {dm.io.mass_properties(cb.mbb)[0]:.6g} kg" in r.output
    # Nastran's EXTSEOUT names MXX/KXX/BXX are recognised without options, and said so
    q = dm.io.write_op4(tmp_path / "xx.op4", {"MXX": mats["MAA"], "KXX": mats["KAA"], "BXX": mats["BAA"], "BDOF": mats["BDOF"]})
    r = invoke("check", q)
    assert r.exit_code == 0, r.output
    assert "MXX as MAA" in r.output and "KXX as KAA" in r.output and "BXX as BAA" in r.output
    back = dm.io.read_craig_bampton(q, warn=False)
    assert np.allclose(back.freq, cb.freq, rtol=1e-12) and np.allclose(back.zeta, cb.zeta, rtol=1e-12)
    r = runner.invoke(app, ["check", "builtin:spacecraft", "--mass", "MXX"])
    assert r.exit_code == 2 and "apply to OP4 files" in r.output


def test_check_reads_a_nastran_extseout_model():
    pytest.importorskip("pyyeti")
    import pyyeti

    p = Path(pyyeti.__file__).parent / "tests" / "nas2cam_extseout" / "outboard.op4"
    r = invoke("check", p, "-b", "3:123456,11:123456,19:123456,27:123456", "--mass", "MXX", "--stiffness", "KXX")
    assert r.exit_code == 0, r.output
    assert "24 interface DOFs, 22 fixed-interface modes" in r.output
    # the same model through the recognised names; its first fixed-interface frequency from KXX/MXX directly
    mats = dm.io.read_op4(p, names=["MXX", "KXX"])
    w2 = np.diag(mats["KXX"])[24:] / np.diag(mats["MXX"])[24:]
    cbm = dm.io.read_craig_bampton(p, [(n, c) for n in (3, 11, 19, 27) for c in range(1, 7)], warn=False)
    assert np.allclose(cbm.freq, np.sqrt(w2) / (2 * np.pi), rtol=1e-12)


# ------------------------------------------------------------------ progress bars (issue 21)
BAR_GARBAGE = ("\r", "\x1b[", "━", "╸", "╺")  # carriage returns, cursor/colour escapes, bar glyphs


def _recording(real, calls):
    """A stand-in for a progress context manager that records what the command reports and then passes it on."""
    import contextlib

    @contextlib.contextmanager
    def wrapped(*args):
        with real(*args) as cb:
            def rec(*a):
                calls.append(a)
                return cb(*a)

            yield rec

    return wrapped


def test_run_reports_monotone_fractions_ending_at_one_and_draws_no_bar_when_piped(tmp_path, monkeypatch):
    import dynmass.cli.files as files

    calls: list = []
    monkeypatch.setattr(files, "fraction_progress", _recording(files.fraction_progress, calls))
    r = invoke("run", STUDIES / "random_test.toml", "--out", tmp_path / "o")
    assert r.exit_code == 0, r.output
    fracs = [f for _, f in calls]
    assert len(fracs) >= 4 and fracs[-1] == 1.0 and all(0.0 <= a <= b <= 1.0 for a, b in itertools.pairwise(fracs)), calls
    assert calls[-1][0] == "done" and not any(g in r.output for g in BAR_GARBAGE), r.output[:500]
    # --quiet: no progress at all
    calls.clear()
    assert invoke("run", STUDIES / "random_test.toml", "--out", tmp_path / "q", "--quiet").exit_code == 0
    assert calls == []


def test_run_and_random_piped_print_no_bar_garbage(tmp_path):
    """Real pipes (not a terminal): stdout and stderr hold text only."""
    for args in (["run", str(STUDIES / "random_test.toml"), "--out", str(tmp_path / "o")],
                 ["random", "--lines", "60", "--out", str(tmp_path / "r")]):
        run = subprocess.run([sys.executable, "-m", "dynmass", *args], capture_output=True, text=True, timeout=600)
        assert run.returncode == 0, run.stderr[-2000:]
        both = run.stdout + run.stderr
        assert not any(g in both for g in BAR_GARBAGE), both[:500]
        assert "written" in run.stdout


def test_random_reports_its_stages_in_order(tmp_path, monkeypatch):
    import dynmass.cli.random as rnd

    calls: list = []
    monkeypatch.setattr(rnd, "stage_progress", _recording(rnd.stage_progress, calls))
    r = invoke("random", "--lines", "60", "--out", tmp_path)
    assert r.exit_code == 0, r.output
    assert [c[0] for c in calls] == ["level", "random test", "report", "results file"]
    assert not any(g in r.output for g in BAR_GARBAGE)


def test_fraction_progress_draws_a_rich_bar_on_a_terminal(monkeypatch):
    """On a terminal the callback reaches a rich bar: its glyphs and the message are drawn, and it fills."""
    import io

    from rich.console import Console

    from dynmass.cli import _common

    real_enabled = _common._bar_enabled
    buf = io.StringIO()
    console = Console(file=buf, force_terminal=True, width=100)
    monkeypatch.setattr(_common, "_bar_console", lambda: console)
    monkeypatch.setattr(_common, "_bar_enabled", lambda c: True)
    with _common.fraction_progress("sine_test: demo") as progress:
        progress("reading the models", 0.25)
        progress("a late, smaller fraction", 0.1)  # the bar does not go back
        console.file.flush()
    out = buf.getvalue()
    assert "━" in out and "sine_test: demo" in out
    # off when not a terminal: nothing drawn at all
    buf2 = io.StringIO()
    monkeypatch.setattr(_common, "_bar_console", lambda: Console(file=buf2, force_terminal=False))
    monkeypatch.setattr(_common, "_bar_enabled", real_enabled)
    with _common.fraction_progress("x") as progress:
        progress("step", 0.5)
    assert buf2.getvalue() == ""
