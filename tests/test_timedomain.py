"""Closed-loop time-domain simulation (issue 6): plant, shaker electrics, controller, simulation.

Every formula is checked against an independent reference: the monolithic FE solve
(``FEModel.accelerance``), ``dm.sine_test`` (or the frequency-domain solution), the
Craig-Bampton interface force, a closed-form coil/structure coupling, an ODE solver for
the exact discretisation, closed forms for sweeps and the integral-loop stability limit.
Runs are short (narrow bands, low sample rates) to keep the suite fast.
"""

from __future__ import annotations

import math
import warnings

import numpy as np
import pytest
from scipy.integrate import solve_ivp
from scipy.signal import cont2discrete, dlsim

import dynmass as dm
from dynmass import timedomain as td
from dynmass.errors import InputTypeError, LabelError, PhysicsError, ShapeError
from dynmass.examples.setups import example_plant, example_setup, example_shaker
from dynmass.testing import assert_frf_close

EX = dm.examples
CTRL = ["C1", "C2", "C3", "C4"]
TANKS = [(EX.TANK_OX, 3), (EX.TANK_FUEL, 3)]


@pytest.fixture(scope="module")
def fe():
    return EX.shaker_fe().join(EX.spacecraft_fe(), {1: 13})


@pytest.fixture(scope="module")
def plant_fe():
    """All 60 modes of the monolithic FE model (interface loads rebuilt from the CB model)."""
    return example_plant(n_modes=None, method="fe")


@pytest.fixture(scope="module")
def plant_cm():
    """All system modes from dm.combine_modes."""
    return example_plant(n_modes=None, method="combine")


@pytest.fixture(scope="module")
def plant20():
    """Modes up to ~70 Hz: fine at fs = 1 kHz for bands below 50 Hz."""
    return example_plant(n_modes=20)


def small_plant(n_modes: int = 4):
    """A few modes of the monolithic model: cheap, classically damped."""
    mm = td.fe_system_modes(EX.shaker_fe().join(EX.spacecraft_fe(), {1: 13}), n_modes)
    return td.Plant(mm, EX.DRIVE, [(13, 3), (201, 3)])


def rigid_plant(mass: float = 1000.0):
    """One rigid mode: acceleration = F / m at every frequency (a frequency-flat plant)."""
    mm = dm.ModalModel([[1.0]], [0.0], 0.0, gen_mass=mass, dofs=[(1, 3)])
    return td.Plant(mm, (1, 3), [(1, 3)])


# =============================================================================== plant
@pytest.mark.parametrize("which", ["plant_fe", "plant_cm"])
def test_plant_frf_equals_monolithic_fe(which, fe, request):
    p = request.getfixturevalue(which)
    f = np.geomspace(1.0, 300.0, 40)
    out = [lab for lab in p.labels if isinstance(lab, tuple)]
    ref = fe.accelerance(f, out, [EX.DRIVE]).data[:, :, 0]
    h = p.frequency_response(f, out)
    assert_frf_close(h, ref, rtol=1e-6, per_line=False, equal_nan=False)
    # the state-space path (what the time domain uses) equals the modal path
    ss = td.coupled_state_space(p)
    assert_frf_close(ss.frequency_response(f, out), h, rtol=1e-9, per_line=False, equal_nan=False)


@pytest.mark.parametrize("which", ["plant_fe", "plant_cm"])
def test_interface_loads_equal_craig_bampton_interface_force(which, fe, request):
    p = request.getfixturevalue(which)
    f = np.geomspace(2.0, 200.0, 80)
    a_int = fe.accelerance(f, EX.TABLE_DOFS, [EX.DRIVE]).data[:, :, 0]
    ref = EX.spacecraft().interface_force(f, a_int)  # S2(w) a_interface (Eq. 12)
    h = p.frequency_response(f, list(td.FORCE_CHANNELS))
    for j in (0, 2, 4):  # Fx, Fz, My (the others vanish by symmetry)
        assert_frf_close(h[:, j], ref[:, j], rtol=1e-6, per_line=False, equal_nan=False)


def test_plant_equals_sine_test_unit_drive(plant_cm):
    sine_test = getattr(dm, "sine_test", None)
    if sine_test is None:
        from dynmass.sinetest import sine_test
    f = np.geomspace(5.0, 100.0, 60)
    res = sine_test(EX.shaker_survey(), EX.spacecraft(), EX.TABLE_DOFS, EX.DRIVE, (13, 3), dm.SineProfile.from_ms2([f[0], f[-1]], 9.81), f,
                    fixture=EX.survey_fixture())
    labs = [(13, 1), (13, 3), (13, 5), "Fx", "Fz", "My", (201, 1), (201, 3), (202, 3), (4, 3)]
    ref = np.hstack([res.interface_accel[:, [0, 2, 4]], res.interface_force[:, [0, 2, 4]],
                     res.recovered[:, [0, 2, 5, 8]]]) / res.drive_force[:, None]
    h = plant_cm.frequency_response(f, labs)
    for j in range(len(labs)):
        assert_frf_close(h[:, j], ref[:, j], rtol=1e-6, per_line=False, equal_nan=False)


def test_interface_load_rows_from_combined_modes_match_reconstruction(plant_fe, plant_cm):
    f = np.geomspace(3.0, 150.0, 40)
    assert_frf_close(plant_fe.frequency_response(f, ["Fz", "My"]), plant_cm.frequency_response(f, ["Fz", "My"]), rtol=1e-6, per_line=False, equal_nan=False)


def test_truncation_keeps_band_and_damping_scale():
    p = example_plant(n_modes=None, band=(10.0, 50.0))
    assert np.all((p.freq >= 10) & (p.freq <= 50)) and p.n_modes == int(np.sum((p.freq >= 10) & (p.freq <= 50)))
    full = example_plant(n_modes=None)
    assert p.n_modes == int(np.count_nonzero((full.freq >= 10) & (full.freq <= 50)))
    s = full.scaled_damping(0.5)
    assert np.allclose(s.damping, 0.5 * full.damping) and np.allclose(s.zeta, 0.5 * full.zeta)
    t = full.truncate(n_modes=7)
    assert t.n_modes == 7 and np.array_equal(t.freq, full.freq[:7])


def test_coil_velocity_and_stroke_outputs(plant_fe, fe):
    f = np.geomspace(5.0, 80.0, 30)
    a = fe.accelerance(f, [EX.DRIVE], [EX.DRIVE]).data[:, 0, 0]
    w = 2 * np.pi * f
    h = plant_fe.frequency_response(f, ["coil_velocity", "stroke"])
    assert_frf_close(h[:, 0], a / (1j * w), rtol=1e-6, per_line=False, equal_nan=False)
    assert_frf_close(h[:, 1], -a / w**2, rtol=1e-6, per_line=False, equal_nan=False)


def test_virtual_accelerometer_rigid_kinematics(plant_fe):
    f = np.array([12.0, 31.0])
    h = plant_fe.frequency_response(f, ["C1", "C2", (13, 3), (13, 4), (13, 5)])
    # C1 at (0.5, 0, 0), C2 at (0, 0.5, 0): a_z + alpha_x y - alpha_y x
    assert_frf_close(h[:, 0], h[:, 2] - 0.5 * h[:, 4], rtol=1e-12, per_line=False, equal_nan=False)
    assert_frf_close(h[:, 1], h[:, 2] + 0.5 * h[:, 3], rtol=1e-12, per_line=False, equal_nan=False)


# ============================================================================= electrics
@pytest.mark.parametrize("inductance", [8e-5, 0.0])
def test_voltage_mode_electrics_closed_form(plant_fe, fe, inductance):
    """i = e / (R + i w L + Bl^2 A_dd / (i w)), a = A_od Bl i: from the FE accelerance only."""
    sh = td.Shaker(100.0, 0.03, inductance, td.Amplifier("voltage", gain=25.0))
    f = np.geomspace(2.0, 200.0, 30)
    w = 2 * np.pi * f
    acc = fe.accelerance(f, [(13, 3), (201, 3), EX.DRIVE], [EX.DRIVE]).data[:, :, 0]
    z = sh.resistance + 1j * w * sh.inductance + sh.bl**2 * acc[:, 2] / (1j * w)
    cur = sh.amplifier.gain / z
    ss = td.coupled_state_space(plant_fe, sh)
    h = ss.frequency_response(f, [(13, 3), (201, 3), "current", "force", "voltage"])
    assert_frf_close(h[:, 2], cur, rtol=1e-6, per_line=False, equal_nan=False)
    assert_frf_close(h[:, 3], sh.bl * cur, rtol=1e-6, per_line=False, equal_nan=False)
    assert_frf_close(h[:, 0], acc[:, 0] * sh.bl * cur, rtol=1e-6, per_line=False, equal_nan=False)
    assert_frf_close(h[:, 1], acc[:, 1] * sh.bl * cur, rtol=1e-6, per_line=False, equal_nan=False)
    assert np.allclose(h[:, 4], sh.amplifier.gain)


def test_current_mode_electrics_closed_form(plant_fe, fe):
    sh = example_shaker("current")
    f = np.geomspace(2.0, 200.0, 30)
    w = 2 * np.pi * f
    acc = fe.accelerance(f, [(13, 3), EX.DRIVE], [EX.DRIVE]).data[:, :, 0]
    g = sh.amplifier.gain
    ss = td.coupled_state_space(plant_fe, sh)
    h = ss.frequency_response(f, [(13, 3), "current", "voltage"])
    assert_frf_close(h[:, 0], g * sh.bl * acc[:, 0], rtol=1e-6, per_line=False, equal_nan=False)
    assert np.allclose(h[:, 1], g)
    volt = g * (sh.resistance + 1j * w * sh.inductance + sh.bl**2 * acc[:, 1] / (1j * w))
    assert_frf_close(h[:, 2], volt, rtol=1e-6, per_line=False, equal_nan=False)


def test_reaction_dof_makes_force_pair(fe):
    mm = td.fe_system_modes(fe)
    p = td.Plant(mm, EX.DRIVE, [(13, 3)], reaction=(EX.SHAKER_BODY, 3))
    f = np.geomspace(3.0, 100.0, 20)
    a = fe.accelerance(f, [(13, 3), EX.DRIVE, (11, 3)], [EX.DRIVE, (11, 3)]).data
    ref = a[:, 0, 0] - a[:, 0, 1]
    assert_frf_close(p.frequency_response(f, [(13, 3)])[:, 0], ref, rtol=1e-6, per_line=False, equal_nan=False)
    w = 2 * np.pi * f
    vrel = (a[:, 1, 0] - a[:, 1, 1] - a[:, 2, 0] + a[:, 2, 1]) / (1j * w)
    assert_frf_close(p.frequency_response(f, ["coil_velocity"])[:, 0], vrel, rtol=1e-6, per_line=False, equal_nan=False)


# ======================================================================= discretisation
def test_block_stepping_is_exact_against_an_ode_solver():
    """Exact ZOH discretisation: the rig over several blocks vs solve_ivp of x' = A x + B w."""
    p = small_plant(3)
    sh = example_shaker()
    fs, n = 2000.0, 12
    rig = td.Rig(p, sh, fs, n)
    rng = np.random.default_rng(1)
    u = rng.normal(size=3 * n)
    ys = [rig.advance(u[k * n : (k + 1) * n], [(13, 3), "current"]) for k in range(3)]
    y = np.hstack(ys)
    ss = rig.ss
    w = sh.amplifier.gain * u
    dt = 1 / fs

    def rhs(t, x):
        k = min(int(t / dt + 1e-9), w.size - 1)
        return ss.A @ x + ss.B * w[k]

    x = np.zeros(ss.n_states)
    xs = [x]
    for k in range(w.size - 1):  # integrate sample by sample (the input is constant on each)
        sol = solve_ivp(rhs, (k * dt, (k + 1) * dt), x, method="DOP853", rtol=1e-12, atol=1e-14)
        x = sol.y[:, -1]
        xs.append(x)
    xs = np.array(xs)
    idx = rig.indices([(13, 3), "current"])
    yref = xs @ ss.C[idx].T + w[:, None] * ss.D[idx][None, :]
    assert_frf_close(y.T, yref, rtol=1e-7, per_line=False, equal_nan=False)


def test_block_stepping_equals_scipy_dlsim_and_fast_path():
    p = small_plant(6)
    sh = example_shaker("current")
    fs, n = 1000.0, 20
    rig = td.Rig(p, sh, fs, n)
    ss = rig.ss
    ad, bd, cd, dd, _ = cont2discrete((ss.A, ss.B[:, None], ss.C, ss.D[:, None]), 1 / fs, method="zoh")
    th = 2 * np.pi * 37.0 * np.arange(8 * n) / fs
    car = np.sin(th).reshape(8, n)
    amps = np.linspace(0.5, 1.5, 8)
    w = (sh.amplifier.gain * amps[:, None] * car).ravel()
    _, yref, _ = dlsim((ad, bd, cd, dd, 1 / fs), w)
    chans = [(13, 3), (201, 3), "current"]
    y_gen = np.hstack([rig.advance(amps[k] * car[k], chans) for k in range(8)])
    idx = rig.indices(chans)
    assert_frf_close(y_gen.T, yref[:, idx], rtol=1e-10, per_line=False, equal_nan=False)
    rig.reset()
    rig.prepare_carrier(car, chans)
    y_fast = np.hstack([rig.advance(amps[k] * car[k], chans, amplitude=amps[k], block=k) for k in range(8)])
    assert_frf_close(y_fast, y_gen, rtol=1e-12, per_line=False, equal_nan=False)


def test_discrete_frequency_response_is_the_steady_state(plant20):
    """Started on the discrete steady state, the rig's response to a sampled sine is exactly
    ``Re(H_zoh e^{i w t})`` from the first sample; H_zoh ~ H continuous for fs >> f."""
    sh = example_shaker()
    fs, n, f0 = 1000.0, 50, 23.0
    rig = td.Rig(plant20, sh, fs, n)
    d = rig._disc
    zz = np.exp(2j * np.pi * f0 / fs)
    x_ph = np.linalg.solve(zz * np.eye(rig.n_states) - d.phi, d.gam) * sh.amplifier.gain * (-1j)  # u = Re(-i e^{iwk})
    rig.reset(state=x_ph.real)
    k = np.arange(6 * n)
    u = np.sin(2 * np.pi * f0 * k / fs)
    y = np.hstack([rig.advance(u[i * n : (i + 1) * n], ["C1", "Fz", "current"]) for i in range(6)])
    h = rig.discrete_frequency_response([f0], ["C1", "Fz", "current"])[0]
    model = np.real(-1j * h[:, None] * np.exp(2j * np.pi * f0 * k / fs)[None, :])
    assert_frf_close(y, model, rtol=1e-10, per_line=False, equal_nan=False)
    hc = rig.frequency_response([f0], ["C1", "Fz", "current"])[0]
    # the hold: half a sample of delay and sinc droop, plus the images at fs +- f aliased
    assert np.allclose(np.abs(h), np.abs(hc), rtol=2e-2)
    assert np.allclose(np.angle(h / hc), -np.pi * f0 / fs, atol=1e-2)


# ============================================================================= oscillator
def test_sweep_time_and_phase_continuity():
    sw = td.SineSweep(5.0, 100.0, 2.0)
    assert sw.duration == pytest.approx(60 * math.log2(100 / 5) / 2, rel=1e-15)
    assert float(sw.freq(sw.duration)) == pytest.approx(100.0, rel=1e-13)
    lin = td.SineSweep(10.0, 30.0, 0.5, spacing="linear")
    assert lin.duration == pytest.approx(40.0, rel=1e-15)
    down = td.SineSweep(40.0, 10.0, 1.0)
    assert down.duration == pytest.approx(120.0) and float(down.freq(down.duration)) == pytest.approx(10.0)
    for s in (sw, lin, down):
        t = np.linspace(0, s.duration, 20001)
        th = s.phase(t)
        fnum = np.gradient(th, t, edge_order=2) / (2 * np.pi)
        assert_frf_close(fnum[1:-1], s.freq(t)[1:-1], rtol=1e-6, per_line=False, equal_nan=False)
        assert th[0] == 0.0
    # the controller's blocks are phase-continuous: concatenated drive == a sin(theta(t_k))
    ctrl = td.SineController(td.SineSweep(20.0, 22.0, 30.0), 1.0, (1, 3), loop=td.LoopOptions(compression=0.0001, update=0.013), drive=td.DriveOptions(drive0=0.7), alarms=td.AlarmOptions(alarm_db=None, abort_db=None))
    fs = 997.0
    blocks = [ctrl.start(fs)]
    while True:
        nxt = ctrl.step(np.full((1, blocks[-1].n), 1.0))
        if nxt is None:
            break
        blocks.append(nxt)
    drive = np.concatenate([b.samples for b in blocks])
    assert drive.size == math.ceil(ctrl.sweep.duration * fs)
    k = np.arange(drive.size)
    amps = np.repeat([b.amplitude for b in blocks], [b.n for b in blocks])
    assert np.allclose(drive, amps * np.sin(ctrl.sweep.phase(k / fs)), rtol=0, atol=1e-12)
    assert blocks[-1].freq == pytest.approx(22.0, rel=1e-3)


# ============================================================================= estimation
def test_tracking_filter_rejects_third_harmonic_peak_does_not():
    fs, f = 2000.0, 25.0
    k = np.arange(2000)
    th = 2 * np.pi * f * k / fs
    y = 2.0 * np.sin(th + 0.4) - 0.6 * np.sin(3 * th + 1.2)  # 30 % third harmonic
    got = {}
    for kind, bw in (("tracking", None), ("tracking", 0.1), ("peak", None), ("rms", None), ("average", None)):
        est = td.AmplitudeEstimator(kind, cycles=2.0, bandwidth=bw)
        est.reset(1, fs, f, block=100)
        for i in range(20):
            a, ph, valid = est.update(y[None, i * 100 : (i + 1) * 100], th[i * 100 : (i + 1) * 100], f)
        got[(kind, bw)] = float(a[0])
        if kind == "tracking":
            assert valid and ph[0] == pytest.approx(0.4, abs=2e-3)
    assert got[("tracking", None)] == pytest.approx(2.0, rel=1e-9)  # whole periods: exact
    assert got[("tracking", 0.1)] == pytest.approx(2.0, rel=5e-3)
    assert abs(got[("peak", None)] / 2.0 - 1) > 0.1  # the peak detector sees the harmonic
    assert got[("rms", None)] == pytest.approx(2.0 * math.sqrt(1 + 0.09), rel=1e-6)


def test_estimators_on_pure_sine_and_strategies():
    fs, f = 1000.0, 40.0
    k = np.arange(500)
    th = 2 * np.pi * f * k / fs
    y = np.vstack([1.5 * np.sin(th), 0.5 * np.sin(th + 1.0)])
    for kind in td.ESTIMATORS:
        for block in (500, 1):  # a block longer than the estimator's ring works too
            est = td.AmplitudeEstimator(kind, cycles=3.0)
            est.reset(2, fs, f, block=block)
            a, _, valid = est.update(y, th, f)
            assert valid and np.allclose(a, [1.5, 0.5], rtol=2e-3), kind
    c = td.SineController(td.SineDwell(f, 1.0), 1.0, [(1, 3), (2, 3)], drive=td.DriveOptions(drive0=1.0))
    a, ph = np.array([1.5, 0.5]), np.array([0.0, 1.0])
    assert c.combine(a) == pytest.approx(1.0)
    assert c.replace(strategy="max").combine(a) == 1.5 and c.replace(strategy="min").combine(a) == 0.5
    assert c.replace(strategy="weighted", weights=[3, 1]).combine(a) == pytest.approx(1.25)
    assert c.replace(strategy="vector").combine(a, ph) == pytest.approx(abs(1.5 + 0.5 * np.exp(1j)) / 2)


# ========================================================================== compression
def test_stability_limit_closed_form_matches_polynomial_roots():
    for d in range(5):
        c = td.stability_limit(d)
        for cc, stable in ((0.98 * c, True), (1.02 * c, False)):
            poly = np.zeros(d + 2)
            poly[0], poly[1], poly[-1] = 1.0, -1.0, cc
            if d == 0:
                poly = np.array([1.0, cc - 1.0])
            r = np.abs(np.roots(poly)).max()
            assert (r < 1) == stable, (d, cc, r)


@pytest.mark.parametrize("delay", [0, 1, 2])
def test_integral_update_with_delay_stability_limit_in_closed_loop(delay):
    """On a frequency-flat plant (a rigid mass) the loop is exactly x+ = x + c (r - x[k-d])."""
    plant = rigid_plant()
    sh = td.Shaker(100.0, 0.03, 8e-5, td.Amplifier("current", gain=200.0))
    cmax = td.stability_limit(delay)
    out = {}
    for frac in (0.85, 1.15):
        ctrl = td.SineController(td.SineDwell(200.0, 1.5), 10.0, (1, 3), estimation=td.EstimatorOptions(estimator="peak", cycles=1.0), loop=td.LoopOptions(compression=frac * cmax, delay=delay, update=0.01), drive=td.DriveOptions(drive0=0.3, max_drive=10.0), alarms=td.AlarmOptions(alarm_db=None, abort_db=None, grace=0.0))
        res = td.simulate(plant, sh, ctrl, fs=4000.0, progress=False, record=[(1, 3)])
        out[frac] = np.abs(res.updates["error_db"][-20:]).max()
    assert out[0.85] < 0.05  # converged
    assert out[1.15] > 1.0  # growing oscillation


def test_aggressive_compression_with_delay_oscillates_gentle_does_not(plant20):
    sh = example_shaker()
    res = {}
    for name, c in (("gentle", 0.03), ("aggressive", 0.6)):
        ctrl = td.SineController(td.SineDwell(22.0, 4.0), 9.81, CTRL, loop=td.LoopOptions(compression=c, delay=2), drive=td.DriveOptions(start_db=-3.0), alarms=td.AlarmOptions(abort_db=None, alarm_db=None, grace=0.0))
        res[name] = td.simulate(plant20, sh, ctrl, fs=1000.0, progress=False)
    g, a = (res[k].updates for k in ("gentle", "aggressive"))
    tail = slice(-100, None)
    assert np.abs(g["error_db"][tail]).max() < 0.1  # settled
    assert np.std(a["error_db"][tail]) > 1.0  # limit cycle / growing oscillation
    # the correction keeps changing sign in the aggressive case
    sgn = np.sign(a["correction_db"][tail])
    assert np.count_nonzero(np.diff(sgn[sgn != 0])) >= 6


# ======================================================================== closed loop
def test_slow_sweep_consistency_with_frequency_domain(plant_cm):
    """0.5 oct/min across the tank modes: control within 0.5 dB outside resonances and the
    responses (interface force, tank accelerations) within 5 % of the frequency-domain
    solution and of dm.sine_test at the achieved control level.  All system modes are kept
    (truncation changes these ratios by tens of per cent in this band) and fs = 4 kHz
    (modes far above Nyquist respond to the images of the held drive and alias back).
    """
    plant20 = plant_cm
    fs = 4000.0
    sh = example_shaker()
    ctrl = td.SineController(td.SineSweep(36.0, 44.0, 0.5), 9.81, CTRL, monitor=["Fz", "My", *TANKS], loop=td.LoopOptions(compression=0.03), alarms=td.AlarmOptions(abort_db=None))
    res = td.simulate(plant20, sh, ctrl, fs=fs, progress=False)
    assert res.status == "completed"
    u = res.updates
    ok = u["valid"] & (u["time"] > 5.0)  # steady state: the 2-14 Hz start transients have decayed
    ok &= np.arange(ok.size) % 4 == 0  # every 4th update is plenty for the comparison
    f = u["freq"][ok]
    # where is the control channel's FRF steep?  (resonances / antiresonances)
    rig = td.Rig(plant20, sh, fs, 40)
    fg = np.geomspace(35.0, 45.0, 400)
    hc = np.abs(rig.frequency_response(fg, CTRL)).mean(axis=1)
    slope = np.abs(np.gradient(np.log(hc), np.log(fg)))
    calm = np.interp(f, fg, slope) < 5.0  # |d ln H / d ln f| < 5: away from the resonances
    assert calm.mean() > 0.2
    assert np.abs(u["error_db"][ok][calm]).max() < 0.5
    assert np.abs(u["error_db"][ok]).max() < 1.0  # and not far off across the resonances either
    # frequency-domain steady state: channel / control ratio at the frequency of the estimate
    # (a one-cycle synchronous average is centred half a period back)
    t_mid = u["time"][ok] - 0.5 / f
    fm = ctrl.sweep.freq(t_mid)
    labs = ["Fz", "My", *TANKS]
    h = rig.frequency_response(fm, CTRL + labs)
    ratio_ref = np.abs(h[:, 4:]) / np.abs(h[:, :4]).mean(axis=1)[:, None]
    ratio = np.array([res.estimate(lab)[ok] for lab in labs]).T / u["control"][ok][:, None]
    err = np.abs(ratio / ratio_ref - 1)
    assert err.max() < 0.05
    # and against dm.sine_test at the same frequencies (it holds the control at the reference)
    sine_test = getattr(dm, "sine_test", None)
    if sine_test is None:
        from dynmass.sinetest import sine_test
    acc = [((0.5 * np.cos(t), 0.5 * np.sin(t), 0.0), (0, 0, 1)) for t in np.arange(4) * np.pi / 2]
    grid = np.linspace(fm.min(), fm.max(), 161)
    st = sine_test(EX.shaker_survey(), EX.spacecraft(), EX.TABLE_DOFS, EX.DRIVE, None, dm.SineProfile.from_ms2([grid[0], grid[-1]], 9.81), grid,
                   fixture=EX.survey_fixture(), accelerometers=acc)
    st_fz = np.interp(fm, grid, np.abs(st.force("Fz")))
    st_tank = np.interp(fm, grid, np.abs(st.output((EX.TANK_OX, 3))))
    scale = u["control"][ok] / 9.81
    assert np.max(np.abs(res.estimate("Fz")[ok] / (st_fz * scale) - 1)) < 0.05
    assert np.max(np.abs(res.estimate((EX.TANK_OX, 3))[ok] / (st_tank * scale) - 1)) < 0.05


def test_notching_holds_limit_channel(plant20):
    sh = example_shaker()
    lim = td.Limit((EX.TANK_OX, 3), 14.0)
    ctrl = td.SineController(td.SineSweep(37.0, 44.0, 1.0), 9.81, CTRL, limits=[lim], loop=td.LoopOptions(compression=0.05), alarms=td.AlarmOptions(abort_db=None))
    res = td.simulate(plant20, sh, ctrl, fs=1000.0, progress=False)
    m = res.metrics
    assert m["max_limit_db"] < 0.5  # the tank stays at its limit (small overshoot)
    assert m["max_notch_db"] > 2.0  # the control channel is notched
    u = res.updates
    ok = u["valid"] & (u["time"] > 2.0)
    rig = td.Rig(plant20, sh, 1000.0, 10)
    h = rig.frequency_response(u["freq"][ok], [*CTRL, (EX.TANK_OX, 3)])
    free_tank = 9.81 * np.abs(h[:, 4]) / np.abs(h[:, :4]).mean(axis=1)
    expected = 9.81 * np.minimum(1.0, 14.0 / free_tank)  # the frequency-domain notch
    deep = expected < 0.7 * 9.81
    assert deep.any()
    assert np.max(np.abs(20 * np.log10(u["control"][ok][deep] / expected[deep]))) < 1.0


def test_abort_ramps_the_drive_down(plant20):
    sh = example_shaker()
    lim = td.Limit((EX.TANK_OX, 3), 8.0, notch=False, abort_db=1.0)
    ctrl = td.SineController(td.SineSweep(26.0, 34.0, 2.0), 9.81, CTRL, limits=[lim], drive=td.DriveOptions(shutdown=0.3))
    res = td.simulate(plant20, sh, ctrl, fs=1000.0, progress=False, record="all")
    assert res.aborted and "201-Tz" in res.abort_reason
    m = res.metrics
    assert 26.0 < m["abort_freq"] < 34.0
    # the run ends once the ramp is over, with the drive at zero, and the ramp is linear
    t_end = res.time[-1]
    assert t_end == pytest.approx(m["abort_time"] + 0.3, abs=0.03)
    last = res.drive[res.time > m["abort_time"] + 0.3 - 1e-9]
    assert np.allclose(last, 0.0)
    ramp = (res.time >= m["abort_time"]) & (res.time < m["abort_time"] + 0.3)
    a_abort = res.updates["drive"][np.argmin(np.abs(res.updates["time"] - m["abort_time"]))]
    env = np.abs(res.drive[ramp]) / np.maximum(np.abs(np.sin(ctrl.sweep.phase(res.time[ramp]))), 1e-300)
    lin = a_abort * (1 - (res.time[ramp] - m["abort_time"]) / 0.3)
    big = np.abs(np.sin(ctrl.sweep.phase(res.time[ramp]))) > 0.2
    assert np.allclose(env[big], lin[big], rtol=0, atol=0.02 * a_abort)


def test_amplifier_voltage_clipping_is_exact_and_current_limiter_per_block(plant20):
    ctrl = td.SineController(td.SineDwell(22.0, 1.0), 9.81, CTRL, loop=td.LoopOptions(compression=0.02), drive=td.DriveOptions(drive0=2.0), alarms=td.AlarmOptions(abort_db=None, alarm_db=None))
    sh = td.Shaker(100.0, 0.03, 8e-5, td.Amplifier("voltage", gain=25.0, voltage_limit=30.0))
    res = td.simulate(plant20, sh, ctrl, fs=1000.0, progress=False)
    assert np.allclose(res.amplifier_output, np.clip(25.0 * res.drive, -30, 30), rtol=0, atol=1e-12)
    assert res["voltage"].max() == pytest.approx(30.0)
    sh2 = td.Shaker(100.0, 0.03, 8e-5, td.Amplifier("voltage", gain=25.0, current_limit=40.0))
    res2 = td.simulate(plant20, sh2, ctrl, fs=1000.0, progress=False)
    g = res2.updates["limiter_gain"]
    assert g.min() < 0.9
    # exact per-block gain reduction: every block the limiter could bring within the limit is
    # within it (with zero drive the back-EMF alone may exceed it: g = 0 there)
    cur = res2["current"].reshape(-1, 10)
    ok = g > 0
    assert ok.mean() > 0.5
    assert np.abs(cur[ok]).max() <= 40.0 * (1 + 1e-9)


def test_current_mode_voltage_limiter_holds_the_limit():
    """A current amplifier with a voltage limit: the limiter gain ramps over the start of
    a block (a step of the current would put L di/dt spikes into the limited voltage), so
    the voltage stays within the limit and the control falls short only where it must."""
    plant, sh, ctrl = example_setup(20.0, 60.0, rate=8.0, n_modes=30, limits=False)
    ctrl = ctrl.replace(abort_db=None, alarm_db=None)
    free = td.simulate(plant, sh.replace(amplifier=td.Amplifier("current", 200.0)), ctrl, 5000.0, progress=False,
                       record=["voltage"])
    v_free = np.abs(free["voltage"]).max()
    lim = 8.0
    assert v_free > 1.5 * lim  # the limit matters on this sweep
    res = td.simulate(plant, sh.replace(amplifier=td.Amplifier("current", 200.0, voltage_limit=lim)), ctrl, 5000.0,
                      progress=False, record=["voltage", "current"])
    v, i = res["voltage"], res["current"]
    assert np.abs(v).max() <= lim * 1.005
    g = res.updates["limiter_gain"]
    assert 0.02 < np.mean(g < 1) < 0.5 and g.min() > 0.1  # acts, and never shuts the drive off
    late = res.updates["time"][1:] > 0.5  # after the start-up transient
    assert np.sum(np.abs(np.diff(g))[late] > 0.3) == 0  # no chatter between blocks
    # the current is continuous: no sample-to-sample jump larger than the sine's own slope allows
    di = np.abs(np.diff(i))
    assert di.max() < 2 * np.pi * 60.0 / 5000.0 * np.abs(i).max() * 1.5
    # the control holds where the voltage allows and falls short by about what the limit takes
    err = res.updates["error_db"][res.updates["valid"]]
    err_free = free.updates["error_db"][free.updates["valid"]]
    assert err.min() > 20 * np.log10(lim / v_free) - 2.0 and err.max() < err_free.max() + 2.0


def test_current_mode_voltage_channel_includes_l_di_dt(plant20):
    sh = example_shaker("current")
    ctrl = td.SineController(td.SineDwell(35.0, 0.6), 9.81, CTRL, loop=td.LoopOptions(compression=0.02), drive=td.DriveOptions(drive0=0.05))
    res = td.simulate(plant20, sh, ctrl, fs=2000.0, progress=False, record="all")
    i, v, vel = res["current"], res["voltage"], res["coil_velocity"]
    ext = np.r_[0.0, 0.0, i]
    didt = (3 * ext[2:] - 4 * ext[1:-1] + ext[:-2]) * 2000.0 / 2
    assert_frf_close(v, sh.resistance * i + sh.bl * vel + sh.inductance * didt, rtol=1e-9, per_line=False, equal_nan=False)


def test_history_equals_loop_outputs_and_decimation(plant20):
    sh = example_shaker()
    ctrl = td.SineController(td.SineSweep(20.0, 21.0, 6.0), 9.81, CTRL, monitor=["Fz"])
    a = td.simulate(plant20, sh, ctrl, fs=1000.0, progress=False, record="all")
    b = td.simulate(plant20, sh, ctrl, fs=1000.0, progress=False, record=["C1", "Fz", (13, 3)], decimate=5)
    for lab in ("C1", "Fz", (13, 3)):
        assert np.allclose(b[lab], a[lab][::5], rtol=1e-12, atol=1e-12 * np.abs(a[lab]).max())
    assert b.time[1] == pytest.approx(5e-3)
    # the loop the realtime server would run (Rig.advance + controller.step) gives the same
    rig = td.Rig(plant20, sh, 1000.0, ctrl.block_length(1000.0))
    blk = ctrl.start(1000.0, gain=float(np.abs(rig.frequency_response([20.0], CTRL)).mean()))
    out = []
    while blk is not None:
        y = rig.advance(blk.samples, list(ctrl.channels))
        out.append(y[0])
        blk = ctrl.step(y)
    assert_frf_close(np.concatenate(out), a["C1"], rtol=1e-12, per_line=False, equal_nan=False)


def test_nonlinear_softening_mode_shifts_the_resonance(plant20):
    sh = example_shaker()
    k = plant20.mode_near(42.4)  # the mode that carries the oxidiser tank in this band
    f0 = plant20.freq[k]
    ctrl = td.SineController(td.SineSweep(38.0, 43.0, 2.0), 9.81, CTRL, monitor=[(EX.TANK_OX, 3)], alarms=td.AlarmOptions(abort_db=None))
    lin = td.simulate(plant20, sh, ctrl, fs=1000.0, progress=False)
    nl = td.NonlinearMode(k, ref=20.0, freq_shift=-0.03, damping_factor=0.5, channel=(EX.TANK_OX, 3))
    soft = td.simulate(plant20.with_nonlinear(nl), sh, ctrl, fs=1000.0, progress=False)
    fpk = [r.updates["freq"][np.nanargmax(r.estimate((EX.TANK_OX, 3)))] for r in (lin, soft)]
    assert fpk[1] < fpk[0] - 0.2  # softening
    assert np.nanmax(soft.estimate((EX.TANK_OX, 3))) < np.nanmax(lin.estimate((EX.TANK_OX, 3)))  # more damping
    assert soft.settings["rediscretisations"] > 5
    fr = soft.nonlinear[:, 0, 0]
    assert fr.min() < f0 * 0.99 and fr.max() <= f0 * (1 + 1e-12)
    # a "nonlinear" mode that never moves reproduces the linear run
    same = td.simulate(plant20.with_nonlinear(td.NonlinearMode(k, ref=1e12, freq_shift=-0.1)), sh, ctrl,
                       fs=1000.0, progress=False)
    assert_frf_close(same["C1"], lin["C1"], rtol=1e-12, per_line=False, equal_nan=False)


def test_parametric_study_damping_and_compressor_speed(plant20):
    sh = example_shaker()
    ctrl = td.SineController(td.SineSweep(38.0, 43.0, 3.0), 9.81, CTRL, monitor=[(EX.TANK_OX, 3)], alarms=td.AlarmOptions(abort_db=None))
    cases = [*td.grid(damping=(0.5, 2.0)), td.Case("fast compressor", max_rate=30.0, compression=0.3),
             td.Case("slow compressor", max_rate=2.0)]
    st = td.run_cases(plant20, sh, ctrl, 1000.0, cases)
    assert st.labels[:2] == ["damping x0.5", "damping x2"]
    peaks = [np.nanmax(r.estimate((EX.TANK_OX, 3))) for r in st.results]
    assert peaks[0] > 1.5 * peaks[1]  # less damping, higher tank response
    rates = st.metric("max_rate_db_s")
    assert rates[3] <= 2.0 + 1e-9 and rates[2] > rates[3]
    assert "damping x0.5" in st.table()
    assert st.to_xarray()["max_rate_db_s"].shape == (4,)
    assert st.results[0].data.shape[0] == 0  # no time histories kept by default
    # the same cases on a dask cluster (through dm.studies.dask_client): the same results, case by case
    from distributed import Client, LocalCluster

    with LocalCluster(n_workers=2, threads_per_worker=1, processes=False, dashboard_address=None) as lc, Client(lc) as cl:
        par = td.run_cases(plant20, sh, ctrl, 1000.0, cases, client=cl)
    assert par.labels == st.labels
    for a, b in zip(par.results, st.results):
        timing = {"realtime_ratio", "wall_seconds"}  # (wall-clock, not physics)
        assert {k: v for k, v in a.metrics.items() if k not in timing} == {k: v for k, v in b.metrics.items() if k not in timing}
        assert np.array_equal(a.updates["control"], b.updates["control"])


def test_result_export_plot_and_repr(plant20, tmp_path):
    import matplotlib

    matplotlib.use("Agg")
    import xarray as xr

    sh = example_shaker()
    ctrl = td.SineController(td.SineSweep(20.0, 21.0, 6.0), 9.81, CTRL, limits=[td.Limit("My", 5e3)], monitor=["Fz"])
    res = td.simulate(plant20, sh, ctrl, fs=1000.0, progress=False)
    path = res.to_netcdf(tmp_path / "run.nc")
    with xr.open_dataset(path, engine="h5netcdf") as ds:
        assert np.allclose(ds["response"].sel(output="C1").values, res["C1"])
        assert np.allclose(ds["estimate"].sel(channel="Fz").values, res.estimate("Fz"), equal_nan=True)
        assert ds.attrs["status"] == "completed"
    assert not list(tmp_path.glob(".*tmp"))
    fig = res.plot(channels=["Fz"]).figure
    assert len(fig.axes) >= 4
    assert "TimeResult(" in repr(res) and "real time" in repr(res)
    assert res.metrics["realtime_ratio"] > 1.0


def test_progress_bar_runs(plant20, capsys):
    ctrl = td.SineController(td.SineDwell(20.0, 0.2), 9.81, CTRL)
    res = td.simulate(plant20, example_shaker(), ctrl, fs=1000.0, progress=True)
    assert res.status == "completed"


def test_cli_simulate(tmp_path):
    from typer.testing import CliRunner

    from dynmass.cli import app

    r = CliRunner().invoke(app, ["simulate", "--fmin", "20", "--fmax", "21", "--rate", "6", "--fs", "1000",
                                 "--modes", "12", "--out", str(tmp_path / "sim")])
    assert r.exit_code == 0, r.output
    assert (tmp_path / "sim" / "closed_loop.nc").exists() and (tmp_path / "sim" / "closed_loop.png").exists()


# =========================================================================== bad input
def test_bad_inputs_raise_named_errors(plant20):
    mm = dm.ModalModel([[1.0]], [0.0], 0.0, gen_mass=10.0, dofs=[(1, 3)])
    with pytest.raises(LabelError, match="drive"):
        td.Plant(mm, "coil")
    with pytest.raises(LabelError, match="drive"):
        td.Plant(mm, (9, 3))
    with pytest.raises(LabelError, match="outputs"):
        td.Plant(mm, (1, 3), [(2, 3)])
    with pytest.raises(InputTypeError, match="model"):
        td.Plant("x", (1, 3))
    with pytest.raises(ShapeError, match="band"):
        td.Plant(mm, (1, 3), band=(5.0, 10.0))
    with pytest.raises(PhysicsError, match="band"):
        td.Plant(mm, (1, 3), band=(10.0, 5.0))
    with pytest.raises(InputTypeError, match="specimen"):
        td.interface_load_rows(mm)
    with pytest.raises(PhysicsError, match="resistance"):
        td.Shaker(resistance=-1.0)
    with pytest.raises(InputTypeError, match="mode"):
        td.Amplifier("power")
    with pytest.raises(PhysicsError, match="f_end"):
        td.SineSweep(10.0, 10.0, 1.0)
    with pytest.raises(PhysicsError, match="rate"):
        td.SineSweep(10.0, 20.0, 0.0)
    with pytest.raises(InputTypeError, match="spacing"):
        td.SineSweep(10.0, 20.0, 1.0, spacing="octave")
    sw = td.SineDwell(20.0, 1.0)
    with pytest.raises(InputTypeError, match="strategy"):
        td.SineController(sw, 1.0, CTRL, strategy="median")
    with pytest.raises(ShapeError, match="weights"):
        td.SineController(sw, 1.0, CTRL, strategy="weighted", weights=[1, 2])
    with pytest.raises(InputTypeError, match="estimator"):
        td.SineController(sw, 1.0, CTRL, estimation=td.EstimatorOptions(estimator="fft"))
    with pytest.raises(InputTypeError, match="vector"):
        td.SineController(sw, 1.0, CTRL, strategy="vector", estimation=td.EstimatorOptions(estimator="peak"))
    with pytest.raises(InputTypeError, match="delay"):
        td.SineController(sw, 1.0, CTRL, loop=td.LoopOptions(delay=-1))
    with pytest.raises(PhysicsError, match="compression"):
        td.SineController(sw, 1.0, CTRL, loop=td.LoopOptions(compression=-0.1))
    with pytest.raises(PhysicsError, match="reference"):
        td.SineController(sw, -1.0, CTRL)
    c = td.SineController(sw, 1.0, CTRL)
    with pytest.raises(InputTypeError, match="drive0"):
        c.start(1000.0)
    c.start(1000.0, gain=1.0)
    with pytest.raises(ShapeError, match="measured"):
        c.step(np.zeros((3, 10)))
    with pytest.raises(InputTypeError, match="replace"):
        c.replace(speed=3)
    with pytest.raises(LabelError, match=r"controller\.channels"):
        td.simulate(plant20, None, td.SineController(sw, 1.0, ["C9"]), 1000.0, progress=False)
    with pytest.raises(PhysicsError, match="fs"):
        td.Rig(plant20, None, -5.0, 10)
    with pytest.warns(UserWarning, match="alias"):
        td.Rig(plant20, None, 100.0, 10)
    rig = td.Rig(plant20, None, 1000.0, 10)
    with pytest.raises(ShapeError, match="drive"):
        rig.advance(np.zeros(11))
    with pytest.raises(PhysicsError, match="drive"):
        rig.advance(np.full(10, np.nan))
    with pytest.raises(PhysicsError, match="ref"):
        td.NonlinearMode(0, ref=0.0)
    with pytest.raises(ShapeError, match="nonlinear"):
        plant20.with_nonlinear(td.NonlinearMode(99, ref=1.0))
    with pytest.raises(PhysicsError, match="level"):
        td.Limit("My", -3.0)
    with pytest.raises(InputTypeError, match="cases"):
        td.run_cases(plant20, None, c, 1000.0, [])
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        td.fe_system_modes(EX.shaker_fe().join(EX.spacecraft_fe(), {1: 13}), 3)  # no non-classical warning


# ===================================================== compiled loop (issue 22, branch loop22)
from dynmass.timedomain import _kernel  # noqa: E402

needs_numba = pytest.mark.skipif(not _kernel.available(), reason="numba (the fast extra) is not installed")


def _same_run(a, b, tol=1e-12):
    """Every time history and controller record of two runs equal to ``tol`` of its largest value."""
    assert a.status == b.status and a.abort_reason == b.abort_reason and a.labels == b.labels
    assert_frf_close(a.data, b.data, rtol=tol, per_line=False, equal_nan=False)
    assert_frf_close(a.drive, b.drive, rtol=tol, per_line=False, equal_nan=False)
    assert_frf_close(a.amplifier_output, b.amplifier_output, rtol=tol, per_line=False, equal_nan=False)
    for k, v in b.updates.items():
        x, y = np.asarray(a.updates[k], float), np.asarray(v, float)
        assert x.shape == y.shape and np.array_equal(np.isnan(x), np.isnan(y)), k
        ok = ~np.isnan(y)
        scale = np.max(np.abs(y[ok])) if ok.any() else 0.0
        assert np.max(np.abs(x[ok] - y[ok]), initial=0.0) <= tol * max(scale, 1e-300), k


def _cases(plant20):
    sh = example_shaker()
    sw = td.SineSweep(30.0, 42.0, 4.0)
    notch = [td.Limit((EX.TANK_OX, 3), 14.0), td.Limit("My", 3e3, notch=False, alarm_db=0.5, abort_db=None)]
    base = td.SineController(sw, 9.81, CTRL, limits=notch, monitor=["Fz", "voltage"], loop=td.LoopOptions(compression=0.05), alarms=td.AlarmOptions(abort_db=None))
    return {
        "notching": (sh, base),
        "max, no delay, rate limit": (sh, base.replace(strategy="max", delay=0, max_rate=3.0)),
        "min, two blocks delay, drive ceiling": (sh, base.replace(strategy="min", delay=2, max_drive=0.02)),
        "weighted": (sh, base.replace(strategy="weighted", weights=[1.0, 2.0, 3.0, 4.0])),
        "one channel": (sh, base.replace(control=["C2"])),
        "abort": (sh, td.SineController(td.SineSweep(26.0, 34.0, 2.0), 9.81, CTRL, limits=[td.Limit((EX.TANK_OX, 3), 8.0, notch=False, abort_db=1.0)], drive=td.DriveOptions(shutdown=0.3))),
        "voltage clip and current limiter": (
            td.Shaker(100.0, 0.03, 8e-5, td.Amplifier("voltage", 25.0, voltage_limit=30.0, current_limit=40.0)),
            td.SineController(td.SineDwell(22.0, 1.0), 9.81, CTRL, loop=td.LoopOptions(compression=0.02), drive=td.DriveOptions(drive0=0.5), alarms=td.AlarmOptions(abort_db=None, alarm_db=None))),
        "current mode, voltage limiter, L di/dt": (
            td.Shaker(100.0, 0.03, 8e-5, td.Amplifier("current", 200.0, voltage_limit=3.0)),
            base.replace(monitor=["voltage"], limits=())),
    }


@needs_numba
@pytest.mark.parametrize("case", ["notching", "max, no delay, rate limit", "min, two blocks delay, drive ceiling",
                                  "weighted", "one channel", "abort", "voltage clip and current limiter",
                                  "current mode, voltage limiter, L di/dt"])
def test_compiled_loop_equals_numpy_path(plant20, case, monkeypatch):
    """The numba block loop gives the numpy path's results to 1e-12 (the same arithmetic in the
    same order), through every exit back to the Python path: clipping, the amplifier limiter,
    the current-mode gain ramp, chunk ends, the last block and an abort."""
    sh, ctrl = _cases(plant20)[case]
    calls = []
    run = _kernel.run_blocks
    monkeypatch.setattr(_kernel, "run_blocks", lambda *a: calls.append(a[2].index) or run(*a))
    fast = td.simulate(plant20, sh, ctrl, 1000.0, progress=False, record="all", engine="numba")
    assert calls  # the compiled loop ran
    calls.clear()
    ref = td.simulate(plant20, sh, ctrl, 1000.0, progress=False, record="all", engine="numpy")
    assert not calls
    _same_run(fast, ref)
    if case == "abort":
        assert fast.aborted
    if case.startswith("voltage clip"):
        assert fast.updates["limiter_gain"].min() < 0.9  # the limiter acted (the loop left to the Python path)
    if case.startswith("current mode"):
        assert fast.updates["limiter_gain"].min() < 1.0


@pytest.mark.parametrize("engine", ["numpy", pytest.param("numba", marks=needs_numba)])
def test_dwell_steady_state_equals_discrete_frequency_response(plant20, engine):
    """Both engines: after the loop settles on a dwell, the control equals the reference and each
    monitor's estimate equals control x |H_monitor| / mean |H_control| of the exact ZOH FRF.
    A period of 32 samples (whole-sample windows); what remains after 5 s is the decay of
    the start transients of the lightly damped 2.2 Hz modes (~1e-4)."""
    f, fs = 31.25, 1000.0
    mon = ["Fz", (EX.TANK_OX, 3), "current"]
    ctrl = td.SineController(td.SineDwell(f, 6.0), 9.81, CTRL, monitor=mon, loop=td.LoopOptions(compression=0.2), alarms=td.AlarmOptions(abort_db=None))
    res = td.simulate(plant20, example_shaker(), ctrl, fs, progress=False, engine=engine)
    u = res.updates
    late = u["time"] > 5.0
    assert np.abs(u["error_db"][late]).max() < 5e-4
    rig = td.Rig(plant20, example_shaker(), fs, 10)
    h = np.abs(rig.discrete_frequency_response([f], CTRL + mon))[0]
    want = u["control"][late][:, None] * h[4:] / h[:4].mean()
    got = np.array([res.estimate(m)[late] for m in mon]).T
    assert np.max(np.abs(got / want - 1)) < 5e-4


def test_engine_choice_is_checked(plant20, monkeypatch):
    ctrl = td.SineController(td.SineDwell(30.0, 0.2), 9.81, CTRL, drive=td.DriveOptions(drive0=0.01))
    with pytest.raises(InputTypeError, match="engine"):
        td.simulate(plant20, None, ctrl, 1000.0, progress=False, engine="fortran")
    if _kernel.available():
        with pytest.raises(InputTypeError, match="engine: 'numba' runs"):
            td.simulate(plant20, None, ctrl.replace(estimator="peak"), 1000.0, progress=False, engine="numba")
    monkeypatch.setattr(_kernel._JIT, "tried", True)
    monkeypatch.setattr(_kernel._JIT, "compiled", None)  # as without numba
    with pytest.raises(InputTypeError, match=r"dynmass\[fast\]"):
        td.simulate(plant20, None, ctrl, 1000.0, progress=False, engine="numba")
    assert td.simulate(plant20, None, ctrl, 1000.0, progress=False).status == "completed"  # auto: numpy


@pytest.mark.parametrize("strategy", ["average", "max", "min", "weighted", "vector"])
def test_controller_combines_through_the_channels_registry(strategy):
    """One home for the strategies: the controller's combination is dm.channels.combine."""
    from dynmass import channels

    rng = np.random.default_rng(3)
    amp, ph = rng.uniform(0.5, 2.0, (7, 4)), rng.uniform(-np.pi, np.pi, (7, 4))
    w = [1.0, 2.0, 3.0, 4.0] if strategy == "weighted" else None
    ctrl = td.SineController(td.SineDwell(30.0, 1.0), 9.81, CTRL, strategy=strategy, weights=w)
    got = ctrl.combine(amp, ph)
    chans = amp * np.exp(1j * ph) if strategy == "vector" else amp  # the amplitudes or, for "vector", the phasors
    want = channels.combine(strategy, chans, None if w is None else np.array(w))
    assert np.array_equal(got, want)
    mean_abs = amp.mean(axis=1)  # independent forms
    ref = {"average": mean_abs, "max": amp.max(axis=1), "min": amp.min(axis=1),
           "weighted": amp @ np.array([1.0, 2.0, 3.0, 4.0]) / 10.0,
           "vector": np.abs((amp * np.exp(1j * ph)).mean(axis=1))}[strategy]
    assert np.allclose(got, ref, rtol=1e-14, atol=0)
    assert strategy in td.STRATEGIES


def test_controller_option_groups_and_the_deprecated_flat_keywords():
    """The four option groups set what the flat keywords set; the flat ones warn for one release."""
    sw = td.SineDwell(30.0, 0.2)
    grouped = td.SineController(sw, 9.81, CTRL, loop=td.LoopOptions(compression=0.2, delay=2),
                                drive=td.DriveOptions(drive0=0.01), alarms=td.AlarmOptions(abort_db=None),
                                estimation=td.EstimatorOptions(cycles=2.0))
    with pytest.warns(DeprecationWarning, match=r"loop=LoopOptions\(compression=\.\.\., delay=\.\.\.\)"):
        flat = td.SineController(sw, 9.81, CTRL, compression=0.2, delay=2, drive0=0.01, abort_db=None, cycles=2.0)
    for name in ("compression", "delay", "drive0", "abort_db", "cycles", "update", "grace", "estimator_kind"):
        assert getattr(flat, name) == getattr(grouped, name)
    assert (flat.loop, flat.drive, flat.alarms, flat.estimation) == (grouped.loop, grouped.drive, grouped.alarms,
                                                                     grouped.estimation)
    with pytest.raises(dm.errors.InputTypeError, match="either loop=LoopOptions"):
        td.SineController(sw, 9.81, CTRL, loop=td.LoopOptions(), compression=0.2)
    with pytest.raises(dm.errors.InputTypeError, match="unexpected keyword"):
        td.SineController(sw, 9.81, CTRL, compresion=0.2)
    with pytest.raises(dm.errors.InputTypeError, match=r"loop: expected a dm\.timedomain\.LoopOptions"):
        td.SineController(sw, 9.81, CTRL, loop={"compression": 0.2})
    # replace: one field of a group keeps the group's other fields; no warning
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        c2 = grouped.replace(compression=0.1)
    assert (c2.compression, c2.delay, c2.drive0, c2.abort_db) == (0.1, 2, 0.01, None)
    assert grouped.replace().loop == grouped.loop
