"""Issue 18: test day -- measured runs, full-level prediction, linearity, sweep-rate effects, report."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy import signal

import dynmass as dm
from dynmass.vibtest import sweep


# ---------------------------------------------------------------------- sweep-rate effects
def _integrated_peak(fn: float, zeta: float, rate: float) -> tuple[float, float]:
    """Peak |absolute acceleration| of a base-driven SDOF under an upward log sweep, by direct
    integration (scipy lsim, first-order hold, 60 samples per cycle), started in the steady
    state well below resonance."""
    wn = 2 * np.pi * fn
    b = rate / 60.0 * math.log(2.0)
    eta = wn * b / (zeta * wn) ** 2
    f0, f1 = fn * max(0.6, 1 - 30 * zeta), fn * (1 + (16 + 6 * math.sqrt(eta)) * zeta)
    fs = 60.0 * f1
    t = np.arange(0.0, math.log(f1 / f0) / b, 1 / fs)
    u = np.cos(2 * np.pi * f0 * np.expm1(b * t) / b)
    a = np.array([[0.0, 1.0], [-(wn**2), -2 * zeta * wn]])
    c = np.array([[-(wn**2), -2 * zeta * wn]])
    w0 = 2 * np.pi * f0
    z = -1 / (wn**2 - w0**2 + 2j * zeta * wn * w0)  # steady relative displacement at f0
    _, y, _ = signal.lsim((a, np.array([[0.0], [-1.0]]), c, np.zeros((1, 1))), u, t, X0=[z.real, (1j * w0 * z).real])
    k = int(np.argmax(np.abs(y)))
    return float(abs(y[k])), float(f0 * math.exp(b * t[k]))  # the peak and the sweep frequency then


@pytest.mark.parametrize("q", [10.0, 30.0, 100.0])
@pytest.mark.parametrize("rate", [1.0, 2.0, 4.0, 8.0])
def test_swept_peak_factor_matches_direct_integration(q, rate):
    """Done-when: the swept-peak factor of one mode within 0.5 % over 1-8 oct/min and Q 10-100
    (the closed form vs a direct time integration of the mode; f_n = 20 Hz)."""
    zeta = 1 / (2 * q)
    pk = sweep.swept_peak(20.0, zeta, rate)
    peak, f_peak = _integrated_peak(20.0, zeta, rate)
    assert pk.factor == pytest.approx(peak / pk.steady_peak, rel=5e-3)
    assert pk.freq_shift > 0 and pk.factor < 1
    # the frequency of the swept peak: steady peak (~ f_n) + shift, within a cycle's sweep + 5 %
    f_steady = 20.0 * math.sqrt(math.sqrt(1 + 8 * zeta**2) - 1) / (2 * zeta)  # peak of |T| of base excitation
    tol = 0.05 * pk.freq_shift + 20.0 * rate * math.log(2) / 60 / 20.0
    assert f_steady + pk.freq_shift == pytest.approx(f_peak, abs=tol)


def test_swept_peak_tends_to_steady_state_and_depends_on_eta():
    slow = sweep.swept_peak(40.0, 0.01, 1e-4)
    assert slow.factor == pytest.approx(1.0, abs=1e-4)
    # eta = (2/pi) Q^2 fdot / f_n^2: Q x2 and f_n x4 at the same oct/min keep eta, and the factor
    # (up to the octave-sweep curvature, 0.3 % here)
    a, d = sweep.swept_peak(20.0, 0.01, 4.0), sweep.swept_peak(80.0, 0.005, 4.0)
    assert d.eta == pytest.approx(a.eta, rel=1e-12)
    assert d.factor == pytest.approx(a.factor, rel=5e-3)
    assert a.factor < sweep.swept_peak(20.0, 0.01, 1.0).factor < 1


def test_sweep_rate_is_checked():
    with pytest.raises(dm.errors.PhysicsError, match="sweep_rate"):
        sweep.swept_peak(20.0, 0.01, -2.0)


# ---------------------------------------------------------------------- predictive notching
G = dm.G
LIMITS = {"My": 8.0e3, (201, 3): 3.0 * G, "Fz": 2.0e4}


def _closed_loop(level_g, rate=2.0):
    from dynmass import timedomain as td
    from dynmass.examples.setups import example_setup

    lims = [td.Limit("My", LIMITS["My"]), td.Limit((201, 3), LIMITS[(201, 3)]), td.Limit("Fz", LIMITS["Fz"])]
    plant, sh, ctrl = example_setup(f_start=5.0, f_end=100.0, rate=rate, level_g=level_g)
    res = td.simulate(plant, sh, ctrl.replace(limits=lims), fs=2000.0, progress=False)
    assert res.status == "completed"
    return res


@pytest.fixture(scope="module")
def closed_loop_runs():
    """The built-in set-up swept 5-100 Hz at 2 oct/min (the example's band) in the time-domain
    closed loop at 0.25 g (1 % noise: the measured low-level run) and at 1 g (the full-level
    run), limits My 8 kN m, Fz 20 kN, oxidiser tank 3 g."""
    low = dm.SineRun.from_time_result(_closed_loop(0.25), noise=0.01, seed=18)
    return low, dm.SineRun.from_time_result(_closed_loop(1.0))


def _compare(pred, full):
    """Per-channel peak errors (relative) and the notch depth (dB) / edge (relative) errors."""
    measured = [n for n in full.notches() if n.depth_db > 1.0]
    predicted = [n for n in pred.notches if n.depth_db > 1.0]
    assert len(measured) == len(predicted) == 2
    notch = [(p.depth_db - m.depth_db, p.start / m.start - 1, p.end / m.end - 1) for p, m in zip(predicted, measured)]
    peaks = {c: pred.peak(c).value / np.abs(full.response(c)).max() - 1 for c in full.channels}
    return peaks, notch, predicted


def test_predicted_notches_and_peaks_match_the_full_level_closed_loop(closed_loop_runs):
    """Done-when: notch depths within 1 dB, band edges within 1 %, peaks per channel within 3 %, on 5-100 Hz.

    The prediction goes through the controller's loop (compression 0.03, one update of delay
    and the one-cycle tracking filter's half-period lag) and averages the noisy run over 5
    lines: a 21-line average takes 3 % off the Q ~ 100 peak of My at 5.6 Hz (its swept peak
    and the tracking filter's 2f ripple are a few lines wide there)."""
    low, full = closed_loop_runs
    pred = dm.predict_full_level(low, dm.SineProfile.from_g([5.0, 100.0], 1.0), LIMITS, compression=0.03, smooth=5)
    peaks, notch, predicted = _compare(pred, full)
    for depth, start, end in notch:
        assert abs(depth) < 1.0 and abs(start) < 0.01 and abs(end) < 0.01
    assert {n.kind for n in predicted} == {"primary", "secondary"}
    for c, err in peaks.items():
        assert abs(err) < 0.03, (c, err)
    # the 21-line average (the former setting) misses My at the 5.6 Hz mode by 3 %: the window, not the loop
    wide = dm.predict_full_level(low, dm.SineProfile.from_g([5.0, 100.0], 1.0), LIMITS, compression=0.03, smooth=21)
    assert _compare(wide, full)[0]["My"] < -0.025
    # the limits are respected by the notched reference (margins >= 0 up to the controller's lag)
    assert min(pred.unnotched_margins_db.values()) < -2.0
    ideal = dm.predict_full_level(low, dm.SineProfile.from_g([5.0, 100.0], 1.0), LIMITS, control_error=False)
    assert min(ideal.margins_db.values()) > -1e-9


def test_prediction_at_another_sweep_rate_matches_the_closed_loop(closed_loop_runs):
    """The 2 oct/min low-level run predicted for a 4 oct/min full-level run (re-swept peaks, control
    error through the controller's loop at the new rate) against the 4 oct/min closed loop.

    Tolerance 4 % on the peaks: the re-swept Q ~ 100 mode at 5.6 Hz, 3 s after the start of
    the sweep, keeps +3.4 % on My even from a noise-free run (the control error there is
    rebuilt by the dB-loop model of the controller, which ignores the tracking filter's own
    swept response); without re-sweeping My is +25 % off.  Notches: 1 dB and 1 % as above."""
    low, _ = closed_loop_runs
    fast = dm.SineRun.from_time_result(_closed_loop(1.0, rate=4.0))
    prof = dm.SineProfile.from_g([5.0, 100.0], 1.0)
    pred = dm.predict_full_level(low, prof, LIMITS, compression=0.03, smooth=5, sweep_rate=4.0)
    peaks, notch, _ = _compare(pred, fast)
    for depth, start, end in notch:
        assert abs(depth) < 1.0 and abs(start) < 0.01 and abs(end) < 0.01
    for c, err in peaks.items():
        assert abs(err) < 0.04, (c, err)
    same = dm.predict_full_level(low, prof, LIMITS, compression=0.03, smooth=5)
    assert _compare(same, fast)[0]["My"] > 0.2
    with pytest.raises(dm.errors.PhysicsError, match="compression"):
        dm.predict_full_level(low, prof, LIMITS, sweep_rate=4.0)


@pytest.mark.parametrize(("q", "rate_from", "rate_to"), [(10.0, 2.0, 8.0), (30.0, 4.0, 1.0), (100.0, 2.0, 4.0),
                                                         (100.0, 1.0, 8.0)])
def test_resweep_of_one_mode_matches_direct_integration(q, rate_from, rate_to):
    """A mode's swept transmissibility at one rate, re-swept to another: its peak against a direct
    time integration at that rate within 0.5 % (as the closed form itself); the fitted pole is
    the mode's own (frequency 1e-4, damping 1e-3), not its late, broadened swept peak."""
    zeta = 1 / (2 * q)
    f = 20.0 * np.exp(np.arange(math.log(0.7), math.log(1.5), rate_from * math.log(2) / 60 * 0.01))
    measured = sweep.swept_envelope(f, 20.0, zeta, rate_from)
    peak = np.abs(sweep.resweep(f, measured, rate_from, rate_to)).max()
    assert peak == pytest.approx(_integrated_peak(20.0, zeta, rate_to)[0], rel=5e-3)
    (mode,) = sweep.fit_swept_modes(f, measured, rate_from)
    assert mode.freq == pytest.approx(20.0, rel=1e-4) and mode.zeta == pytest.approx(zeta, rel=1e-3)
    steady = np.abs(sweep.resweep(f, measured, rate_from, None)).max()
    assert steady == pytest.approx(math.sqrt(1 + 4 * zeta**2) / (2 * zeta), rel=2e-3)  # ~ |T(f_n)|, Q sqrt(1 + 1/Q^2)


def test_linearity_check_of_the_two_runs(closed_loop_runs):
    low, full = closed_loop_runs
    chk = dm.check_linearity(low, full)
    assert chk.linear, chk.verdict
    assert any(abs(m["freq_a"] - 41.2) < 0.5 for m in chk.modes)
    # a softened copy (frequencies -3 %) is refused as nonlinear, naming the shift
    soft = dm.SineRun(full.freq * 0.97, full.control, full.channels, full.transmissibility, name="soft")
    bad = dm.check_linearity(low, soft)
    assert not bad.linear and "moved -3" in bad.verdict


# ---------------------------------------------------------------------- report, model-update hints
def _model_run(cb, f, noise=0.0, seed=None):
    ex = dm.examples
    acc = [((0.5 * np.cos(t), 0.5 * np.sin(t), 0.0), (0, 0, 1)) for t in np.arange(4) * np.pi / 2]
    st = dm.sine_test(ex.shaker_survey(), cb, ex.TABLE_DOFS, ex.DRIVE, None, dm.SineProfile.from_g([f[0], f[-1]], 1.0),
                      f, fixture=ex.survey_fixture(), accelerometers=acc)
    return dm.SineRun.from_sine_test(st, ["Fz", "My", (201, 3), (202, 3), (4, 3)], noise=noise, seed=seed)


def test_seeded_stiffness_change_is_found_by_the_report(tmp_path):
    """Done-when: +5 % modal stiffness on spacecraft mode 9 (53.7 Hz fixed-base) with 1 % noise on the
    'measured' run: the report's hint names that coupled mode, its measured frequency within 0.2 %
    of the modified model's (noise-free, dense grid) and nothing else is flagged."""
    import copy

    from dynmass.vibtest.sweep import fit_modes
    from dynmass.vibtest.testday_report import compare_runs

    cb = dm.examples.spacecraft()
    stiff = copy.deepcopy(cb)
    stiff.freq = cb.freq.copy()
    stiff.freq[8] *= math.sqrt(1.05)
    f = np.geomspace(30.0, 100.0, 2000)
    nominal, measured = _model_run(cb, f), _model_run(stiff, f, noise=0.01, seed=5)
    cmp = compare_runs(measured, nominal)
    assert len(cmp.hints) == 1
    h = cmp.hints[0]
    fd = np.linspace(52.0, 62.0, 2001)
    exact = _model_run(stiff, fd)
    ref = [m.freq for m in fit_modes(fd, exact.transmissibility[:, exact.index("202-Tz")], 0.2)]
    assert h["freq_measured"] == pytest.approx(min(ref, key=lambda x: abs(x - h["freq_measured"])), rel=2e-3)
    assert 0.01 < h["shift"] < 0.025  # sqrt(1.05) - 1 = 2.47 % on the fixed-base mode, less once coupled
    p = dm.write_testday_report(tmp_path / "r.html", measured, nominal)
    text = p.read_text()
    assert "model-update hints" in text.lower() and "<img" in text and f"{h['freq_measured']:.2f} Hz" in text


def test_frac_and_prediction_run():
    from dynmass.vibtest.testday import frac

    x = np.array([1.0, 2.0 + 1j, 3.0])
    assert frac(x, 3 * x) == pytest.approx(1.0, abs=1e-15)
    assert frac(x, x[::-1]) < 1


# ---------------------------------------------------------------------- swept sine_test vs the closed loop
def test_swept_sine_test_matches_the_closed_loop_peak():
    """Done-when: the coupled swept prediction within 1 % of the closed-loop peak on the built-in set-up.

    Shortened to 10-18 Hz at 4 oct/min across the 14 Hz mode seen in My (Q ~ 45, eta ~ 4: the
    steady-state peak is 30 % too high).  The controller's compression is 0.1 per update (the
    example's 0.03 leaves a 2.7 % control error at that peak, which is the controller's, not the
    sweep's)."""
    from dynmass import timedomain as td
    from dynmass.examples.setups import example_setup

    ex = dm.examples
    plant, sh, ctrl = example_setup(f_start=10.0, f_end=18.0, rate=4.0, level_g=1.0, limits=False)
    res = td.simulate(plant, sh, ctrl.replace(monitor=["My"], compression=0.1), fs=2000.0, progress=False)
    u = res.updates
    ok = u["valid"] & (u["time"] > res.grace)
    closed_loop = res.estimate("My")[ok].max()
    acc = [((0.5 * np.cos(t), 0.5 * np.sin(t), 0.0), (0, 0, 1)) for t in np.arange(4) * np.pi / 2]
    f = np.geomspace(10.0, 18.0, 3000)
    kw = dict(fixture=ex.survey_fixture(), accelerometers=acc)
    one_g = dm.SineProfile.from_g([10.0, 18.0], 1.0)
    swept = dm.sine_test(ex.shaker_survey(), ex.spacecraft(), ex.TABLE_DOFS, ex.DRIVE, None, one_g, f, sweep_rate=4.0, **kw)
    steady = dm.sine_test(ex.shaker_survey(), ex.spacecraft(), ex.TABLE_DOFS, ex.DRIVE, None, one_g, f, **kw)
    assert np.abs(swept.force("My")).max() == pytest.approx(closed_loop, rel=0.01)
    assert np.abs(steady.force("My")).max() > 1.2 * closed_loop
    # the control channels are untouched by the sweep option
    assert np.allclose(np.abs(swept.control_value), dm.G)


# ---------------------------------------------------------------------- files
@pytest.mark.parametrize("ext", ["csv", "nc", "uff"])
def test_sine_run_files_round_trip(tmp_path, ext):
    rng = np.random.default_rng(0)
    f = np.geomspace(5.0, 100.0, 50)
    t = rng.standard_normal((50, 3)) + 1j * rng.standard_normal((50, 3))
    run = dm.SineRun(f, np.full(50, 2.45), ["Fz", "My", (201, 3)], t, reference=np.full(50, 2.5),
                     notched=f > 50, sweep_rate=2.0, name="low")
    back = dm.SineRun.read(run.write(tmp_path / f"run.{ext}"))
    assert back.channels == ("Fz", "My", "201-Tz") and back.units == ("N", "N m", "m/s^2")
    assert np.allclose(back.transmissibility, t, rtol=1e-12) and np.allclose(back.freq, f, rtol=1e-12)
    assert np.array_equal(back.notched, f > 50) and back.sweep_rate == 2.0


def test_sine_run_csv_amplitude_phase(tmp_path):
    p = tmp_path / "m.csv"
    p.write_text("freq [Hz],control [m/s^2],A:Fz [N],P:Fz [deg]\n10,2,4,90\n20,2,6,0\n")
    run = dm.SineRun.read(p)
    assert np.allclose(run.transmissibility[:, 0], [2j, 3.0])


# ---------------------------------------------------------------------- command line
def test_cli_testday_writes_the_report(tmp_path):
    from typer.testing import CliRunner

    from dynmass.cli import app

    f = np.linspace(20.0, 60.0, 801)
    t = (1 / (1 - (f / 40.0) ** 2 + 0.04j * f / 40.0))[:, None] * np.array([[100.0, 1.0]])
    low = dm.SineRun(f, np.full(f.size, 0.25 * G), ["Fz", "201-Tz"], t, sweep_rate=2.0, name="low")
    path = low.write(tmp_path / "low.csv")
    res = CliRunner().invoke(app, ["testday", str(path), "--level", "1", "--limits", "Fz=10000",
                                   "--out", str(tmp_path / "r.html")])
    assert res.exit_code == 0, res.output
    text = (tmp_path / "r.html").read_text()
    assert "Notches" in text and "primary" in text
    # the notch depth: |T| peak 25 x 100 N per m/s^2 at 1 g against 10 kN
    expected = 20 * np.log10(np.abs(t[:, 0]).max() * G / 1e4)
    assert f"{expected:.2f}" in res.output
    bad = CliRunner().invoke(app, ["testday", str(path), "--level", "1", "--limits", "Fz:1e4"])
    assert bad.exit_code != 0 and "CHANNEL=VALUE" in bad.output


# ---------------------------------------------------------------------- against sine_test, model blending
def test_prediction_from_a_model_run_reproduces_sine_test_notching():
    """A noise-free 'run' made of the model's own 0.25 g sine test, predicted at 1 g with the
    limits, is sine_test at 1 g with those limits (same notch stage): notch factor and
    responses to round-off; a channel not 'instrumented' (My) comes from the model."""
    ex = dm.examples
    f = np.geomspace(5.0, 100.0, 800)
    kw = dict(fixture=ex.survey_fixture())
    args = (ex.shaker_survey(), ex.spacecraft(), ex.TABLE_DOFS, ex.DRIVE, (13, 3))
    lims = {"My": 8.0e3, (201, 3): 3.0 * G}
    low = dm.sine_test(*args, dm.SineProfile.from_g([5, 100], 0.25), f, **kw)
    full = dm.sine_test(*args, dm.SineProfile.from_g([5, 100], 1.0), f, limits=lims, **kw)
    run = dm.SineRun.from_sine_test(low, ["Fz", (201, 3)])
    pred = dm.predict_full_level(run, dm.SineProfile.from_g([5, 100], 1.0), lims, model=low, model_channels=["My"])
    assert pred.source == ("measured", "measured", "model")
    assert np.allclose(pred.notch_factor, full.notch_factor, rtol=1e-9, atol=0)
    assert np.allclose(pred.response[:, 2], full.force("My"), rtol=1e-9, atol=1e-9 * np.abs(full.force("My")).max())
    assert [(n.start, n.end) for n in pred.notches] == [(n.start, n.end) for n in full.notches]
    with pytest.raises(dm.errors.LabelError, match="neither measured nor modelled"):
        dm.predict_full_level(run, dm.SineProfile.from_g([5, 100], 1.0), lims)


# ---------------------------------------------------------------------- command line: level profiles
def _cli_run(tmp_path):
    f = np.linspace(20.0, 60.0, 801)
    t = (1 / (1 - (f / 40.0) ** 2 + 0.04j * f / 40.0))[:, None] * np.array([[100.0, 1.0]])
    low = dm.SineRun(f, np.full(f.size, 0.25 * G), ["Fz", "201-Tz"], t, sweep_rate=2.0, name="low")
    return low.write(tmp_path / "low.csv"), t


@pytest.mark.parametrize("kind", ["csv-g", "csv-ms2", "toml", "toml-table"])
def test_cli_testday_level_from_a_profile_file(tmp_path, kind):
    """--level as a profile file: a 0.5 -> 2 g ramp (log-log between 20 and 60 Hz) gives at the
    40 Hz peak the level 0.5 (40/20)^(log 4 / log 3) g, so the Fz notch depth is the closed form."""
    from typer.testing import CliRunner

    from dynmass.cli import app

    path, t = _cli_run(tmp_path)
    prof = {"csv-g": ("p.csv", "freq [Hz],level [g]\n20,0.5\n60,2.0\n"),
            "csv-ms2": ("p.csv", f"freq [Hz],level [m/s^2]\n20,{0.5 * G!r}\n60,{2.0 * G!r}\n"),
            "toml": ("p.toml", "level_g = [0.5, 2.0]\nlevel_freq_hz = [20.0, 60.0]\n"),
            "toml-table": ("p.toml", f"[level]\nlevel_ms2 = [{0.5 * G!r}, {2 * G!r}]\nlevel_freq_hz = [20.0, 60.0]\n")}
    name, text = prof[kind]
    (tmp_path / name).write_text(text)
    res = CliRunner().invoke(app, ["testday", str(path), "--level", str(tmp_path / name), "--limits", "Fz=10000",
                                   "--out", str(tmp_path / "r.html")])
    assert res.exit_code == 0, res.output
    f = np.linspace(20.0, 60.0, 801)
    lev = 0.5 * G * (f / 20.0) ** (math.log(4) / math.log(3))
    expected = 20 * np.log10((np.abs(t[:, 0]) * lev).max() / 1e4)
    assert f"{expected:.2f}" in res.output
    assert str(tmp_path / name) in (tmp_path / "r.html").read_text()
    assert "\u2501" not in res.output and "testday: " not in res.output  # no progress bar off a terminal


@pytest.mark.parametrize(("name", "text", "message"), [
    ("p.csv", "freq [Hz],level\n20,0.5\n60,2\n", "needs its unit"),
    ("p.csv", "freq,level [g]\n20,0.5\n60,2\n", "two columns, 'freq [Hz]'"),
    ("p.csv", "freq [Hz],level [g]\n20,0.5\n", "at least two breakpoints"),
    ("p.csv", "freq [Hz],level [g]\n30,0.5\n60,2\n", "20"),
    ("p.toml", "level = 1.0\n", "must hold level_g or level_ms2"),
    ("p.toml", "level_g = [1.0, 2.0]\n", "level_freq_hz"),
    ("p.toml", "level_g = 1.0\nlevel_ms2 = 9.8\n", "exactly one"),
    ("p.toml", "level_g = [1.0\n", "not valid TOML"),
    ("p.txt", "20 1\n", ".csv"),
    ("missing.csv", None, "neither a level in g"),
])
def test_cli_testday_bad_level_file(tmp_path, name, text, message):
    from typer.testing import CliRunner

    from dynmass.cli import app

    path, _ = _cli_run(tmp_path)
    if text is not None:
        (tmp_path / name).write_text(text)
    res = CliRunner().invoke(app, ["testday", str(path), "--level", str(tmp_path / name), "--limits", "Fz=10000",
                                   "--out", str(tmp_path / "r.html")])
    assert res.exit_code != 0 and message in res.output, res.output
    assert not (tmp_path / "r.html").exists()


def test_swept_envelope_rings_down_far_above_the_mode():
    """Far above a swept-through mode the envelope is the mode ringing down, exp(-sigma t) from its
    peak, on top of the quasi-static forced response (the third-order closed form alone diverged
    there: 42 at 1.4 f_n for Q 100 at 5.6 Hz, 4 oct/min, above the swept peak of 31.8)."""
    fn, zeta, rate = 5.6, 0.005, 4.0
    f = fn * np.exp(np.arange(math.log(0.8), math.log(1.5), rate * math.log(2) / 60 * 0.01))
    env = np.abs(sweep.swept_envelope(f, fn, zeta, rate))
    k = int(np.argmax(env))
    assert env[k] == pytest.approx(_integrated_peak(fn, zeta, rate)[0], rel=5e-3)
    t = 60 * np.log2(f / f[k]) / rate
    wn, w = 2 * np.pi * fn, 2 * np.pi * f
    steady = np.abs((2j * zeta * wn * w + wn**2) / (wn**2 - w**2 + 2j * zeta * wn * w))
    far = f > 1.2 * fn
    assert np.all(env[far] <= (env[k] + steady[k]) * np.exp(-zeta * wn * t[far]) + 1.01 * steady[far])
    assert env[far].max() > 1.5 * steady[far].max()  # and it does ring (not the steady state)
