"""Flight forcing functions (paper Eq. 33-34): identification and reuse on a new spacecraft."""

from __future__ import annotations

import warnings

import matplotlib
import numpy as np
import pytest
import scipy.signal

import dynmass as dm
from dynmass import flight
from dynmass.errors import FrequencyGridError, InputTypeError, LabelError, PhysicsError, ShapeError

matplotlib.use("Agg")

lv = dm.examples
FD, MD = lv.FORCE_DOFS, lv.MEAS_DOFS


@pytest.fixture(scope="module")
def mm():
    """The identification model: modal, truncated at 150 Hz, diagonal modal damping."""
    return lv.composite_modes(fmax=150.0)


@pytest.fixture(scope="module")
def rec():
    """Hidden truth: FE with non-proportional damping and every mode, 2 % noise."""
    return lv.shutdown_record(noise=0.02)


@pytest.fixture(scope="module")
def est(rec, mm):
    return dm.identify_force(rec.accel, rec.dt, mm, FD, MD, band=100.0, pre_event=0.4, difference=True)


def _periodic_record(model, force, dt, meas=MD):
    """Periodic convolution of length n, Nyquist line real (the module's convention)."""
    n = force.shape[0]
    f = np.fft.rfftfreq(n, dt)
    a = model.accelerance(f, meas, FD).data
    if n % 2 == 0:
        a[-1] = a[-1].real
    return np.fft.irfft((a @ np.fft.rfft(force, axis=0)[..., None])[..., 0], n, axis=0)


def _sc_interface_transform(fe):
    """Rigid-body modes of a free spacecraft referred to its node 1: u = T u_1."""
    m = fe.modes(zeta=0.0)
    phr = m.shapes[:, m.rigid]
    b = [fe.dofs.index(d) for d in dm.dofs(1)]
    return phr @ np.linalg.inv(phr[b])


# ------------------------------------------------------------------ models
def test_fe_model_frf_by_complex_modes_equals_direct_solve():
    fe = lv.composite_fe()  # non-proportional damping (joint dampers, different b)
    ev = flight._Frf(fe)
    f = np.array([0.7, 5.0, 12.2, 47.0, 133.0])
    ref = fe.accelerance(f, MD, FD).data
    got = ev(f, MD, FD)
    assert np.abs(got - ref).max() / np.abs(ref).max() < 1e-8
    # 0 Hz: only the rigid-body term of Eq. 34 remains, 1 / total mass axially
    dc = ev(np.zeros(1), MD, FD)[0]
    mm_all = lv.composite_modes()
    assert np.allclose(dc, mm_all.accelerance([0.0], MD, FD).data[0], rtol=1e-9, atol=1e-14)
    assert abs(1 / dc[2, 2].real - 16367.2) < 1.0


def test_simulate_response_against_time_integration():
    # one rigid mode + two elastic modes; scipy's lsim of the modal state space (input
    # linear between samples) is the reference.  The FFT product takes the sampled force
    # as band-limited instead: the two differ by O(dt^2) at the kinks of the ramp.
    shapes = np.array([[1.0, 0.8, -0.5], [1.0, -0.6, 0.9]]) / np.sqrt([100.0, 1.0, 1.0])
    fn = np.array([0.0, 8.0, 21.0])
    zeta = np.array([0.0, 0.04, 0.03])
    model = dm.ModalModel(shapes, fn, zeta, dofs=[(1, 3), (2, 3)])
    w = 2 * np.pi * fn[1:]
    a_ss = np.block([[np.zeros((2, 2)), np.eye(2)], [-np.diag(w * w), -np.diag(2 * zeta[1:] * w)]])
    b_ss = np.r_[0, 0, shapes[0, 1:]][:, None]
    c_ss = shapes[1, 1:] @ a_ss[2:]  # elastic accelerations at DOF 2 ...
    d_ss = shapes[1, 1:] @ b_ss[2:] + shapes[1, 0] * shapes[0, 0]  # ... plus feed-through and rigid F/m
    errs = []
    for dt in (1e-3, 5e-4):
        t = dt * np.arange(round(6.0 / dt))
        u = np.clip((t - 0.5) / 0.15, 0, 1)
        force = (0.5 * (1 - np.cos(np.pi * u)))[:, None] * 50.0  # smooth ramp to 50 N that stays
        got = dm.flight.simulate_response(force, dt, model, [(1, 3)], [(2, 3)])
        _, ref, _ = scipy.signal.lsim((a_ss, b_ss, c_ss[None], d_ss[None]), force[:, 0], t)
        errs.append(np.abs(got[:, 0] - ref).max() / np.abs(ref).max())
        assert abs(got[-1, 0] / (50.0 * shapes[1, 0] * shapes[0, 0]) - 1) < 2e-4  # F / m once rung down
    assert errs[0] < 5e-4
    assert errs[0] / errs[1] > 3.5  # second order convergence of the two discretisations


# ----------------------------------------------------------- identification
def test_identify_exact_on_periodic_data_from_the_same_model(mm):
    _t, F = lv.engine_shutdown(duration=4.0)
    F = F - F[0]
    a = _periodic_record(mm, F, 1e-3)
    plain = dm.identify_force(a, 1e-3, mm, FD, MD, regularization=None, pad=False)
    assert np.abs(plain.force - F).max() < 1e-9 * np.abs(F).max()
    assert plain.residual_norm < 1e-12
    tik = dm.identify_force(a, 1e-3, mm, FD, MD, alpha=1e-7, pad=False)
    assert np.abs(tik.force - F).max() < 1e-6 * np.abs(F).max()
    tsvd = dm.identify_force(a, 1e-3, mm, FD, MD, regularization="tsvd", alpha=1e-8, pad=False)
    assert np.abs(tsvd.force - F).max() < 1e-9 * np.abs(F).max()


def test_identify_default_chain_exact_for_data_from_the_same_model(mm):
    # the realistic chain (pre-event removal, differenced formulation, padding, Tikhonov
    # with GCV) on a noise-free record simulated from the very model handed over
    r = lv.shutdown_record(noise=0.0, truth=mm, duration=20.0)
    e = dm.identify_force(r.accel, r.dt, mm, FD, MD, pre_event=0.4, difference=True)
    true = r.force - r.force[0]
    assert np.abs(e.force - true).max() <= 1e-6 * np.abs(true).max()
    assert np.allclose(e.total_force, r.force, rtol=0, atol=1e-6 * lv.THRUST)
    assert e.residual_norm < 1e-5
    assert 0 < e.alpha < 1e-3  # GCV on clean data: a small level
    # the Wiener denoising leaves exact data exact (the pre-event window holds only round-off)
    w = dm.identify_force(r.accel, r.dt, mm, FD, MD, pre_event=0.4, difference=True, denoise="wiener")
    assert np.abs(w.force - true).max() <= 1e-6 * np.abs(true).max()


def test_identify_hidden_truth_with_noise(rec, mm, est):
    true = rec.force - rec.force[0]
    err = np.abs(est.force - true).max(axis=0)
    # the thrust within a few percent
    assert err[2] < 0.03 * lv.THRUST
    # regularisation works: no component blows up (moments about the base in consistent
    # units: divided by the radius of gyration, about 5 m)
    assert 4.0 < est.length < 6.0
    scaled = err / np.r_[1, 1, 1, est.length, est.length, est.length]
    assert np.all(scaled < 0.02 * lv.THRUST)
    plain = dm.identify_force(rec.accel, rec.dt, mm, FD, MD, band=100.0, pre_event=0.4, difference=True,
                              regularization=None)
    err_plain = np.abs(plain.force - true).max(axis=0)
    assert err_plain.max() > 5 * err.max()  # the plain inverse amplifies the noise
    assert (err_plain / np.r_[1, 1, 1, est.length, est.length, est.length]).max() > 0.1 * lv.THRUST
    assert plain.residual_norm < 1e-12 < est.residual_norm < 0.05
    # the quasi-static pre-event force is the steady thrust
    assert abs(est.pre_event_force[2] / lv.THRUST - 1) < 2e-3
    # the GCV curve has an interior minimum at the chosen level
    grid, vals = est.gcv
    assert grid[0] < est.alpha < grid[-1]
    assert vals[np.argmin(np.abs(grid - est.alpha))] <= 1.05 * np.nanmin(vals)
    # truncated SVD with GCV is an alternative that also stays bounded
    ts = dm.identify_force(rec.accel, rec.dt, mm, FD, MD, band=100.0, pre_event=0.4, difference=True,
                           regularization="tsvd")
    assert np.abs(ts.force - true).max(axis=0)[2] < 0.03 * lv.THRUST


def test_estimate_fields_and_invariants(est, rec):
    n_t = rec.time.size
    assert est.force.shape == (n_t, 6) and est.measured.shape == (n_t, 6)
    assert est.freq.shape == (est.n_fft // 2 + 1,) and est.n_fft >= n_t
    assert np.allclose(np.diff(est.time), rec.dt)
    assert est.spectrum.shape == (est.freq.size, 6)
    assert np.allclose(np.fft.irfft(est.spectrum, est.n_fft, axis=0)[:n_t], est.force)
    assert np.isnan(est.cond[~est.in_band]).all() and (est.cond[est.in_band] >= 1).all()
    assert np.allclose(est.residual, est.measured - est.resimulated)
    assert est.band == (0.0, 100.0)
    # the force change is zero before the event (within the noise floor of 2 % noise)
    before = est.force[: int(0.4 / rec.dt), 2]
    assert abs(before.mean()) < 0.002 * lv.THRUST and before.std() < 0.01 * lv.THRUST
    assert "tikhonov" in repr(est) and "6 forces" in repr(est)
    ds = est.to_xarray()
    assert ds["force"].shape == (n_t, 6) and ds.attrs["regularization"] == "tikhonov"
    drawn = est.plot(component=2)
    fig = drawn.figure
    assert len(drawn.axes) == 4  # 2 x 2
    matplotlib.pyplot.close(fig)


def test_condition_number_matches_svd(mm):
    _t, F = lv.engine_shutdown(duration=2.0)
    a = _periodic_record(mm, F - F[0], 1e-3)
    k = None
    for scale in (None, "auto", 2.0):
        e = dm.identify_force(a, 1e-3, mm, FD, MD, band=80.0, alpha=1e-3, pad=False, scale=scale)
        k = np.flatnonzero(e.in_band)[::37]
        d = np.r_[1, 1, 1, e.length, e.length, e.length]
        s = np.linalg.svd(d[:, None] * mm.accelerance(e.freq[k], MD, FD).data * d, compute_uv=False)
        assert np.allclose(e.cond[k], s[:, 0] / s[:, -1], rtol=1e-6)
    assert e.length == 2.0
    # auto: the radius of gyration of the composite about the base node
    a0 = mm.accelerance([0.0], FD).data[0].real
    mrr = np.linalg.inv(a0)
    auto = dm.identify_force(a, 1e-3, mm, FD, MD, band=80.0, alpha=1e-3, pad=False)
    assert abs(auto.length - np.sqrt(np.diag(mrr)[3:].mean() / np.diag(mrr)[:3].mean())) < 1e-9
    assert 4.0 < auto.length < 6.0


def test_tikhonov_equals_svd_filter_form_on_ill_conditioned_lines():
    # F = V diag(s / (s^2 + lambda^2)) U^H a, lambda = alpha s_1, also where cond = 1e7
    rng = np.random.default_rng(0)
    n = 200
    u, _ = np.linalg.qr(rng.standard_normal((n, 6, 6)) + 1j * rng.standard_normal((n, 6, 6)))
    v, _ = np.linalg.qr(rng.standard_normal((n, 6, 6)) + 1j * rng.standard_normal((n, 6, 6)))
    sv = np.logspace(0, -7, 6) * np.linspace(1, 3, n)[:, None]
    a = u @ (sv[..., None] * v)
    x = rng.standard_normal((n, 6)) + 1j * rng.standard_normal((n, 6))
    lines = np.arange(n, dtype=float)
    for level in (1e-8, 1e-3, 0.3):
        got, cond, used, _ = flight._solve_lines(a.copy(), x, lines, "tikhonov", level, np.ones(n), np.ones(n))
        filt = sv / (sv * sv + (level * sv[:, :1]) ** 2)
        ref = np.einsum("kcr,kr->kc", np.conj(np.swapaxes(v, 1, 2)), filt * np.einsum("kmr,km->kr", u.conj(), x))
        assert np.abs(got - ref).max() < 1e-9 * np.abs(ref).max()
        assert np.allclose(cond, 1e7, rtol=1e-6) and used == level


def test_overdetermined_least_squares(mm):
    meas = MD + dm.dofs(1010, "123")  # interface plus a mid-vehicle station
    _, F = lv.engine_shutdown(duration=2.0)
    F = F - F[0]
    dt = 1e-3
    acc = _periodic_record(mm, F, dt, meas)
    e = dm.identify_force(acc, dt, mm, FD, meas, regularization=None, pad=False)
    assert np.abs(e.force - F).max() < 1e-8 * np.abs(F).max()
    assert e.residual_norm < 1e-10
    e2 = dm.identify_force(acc, dt, mm, FD, meas, alpha=1e-7, pad=False)
    assert np.abs(e2.force - F).max() < 1e-5 * np.abs(F).max()


def test_level_change_without_difference_and_a_force_not_at_rest_warn(rec, mm):
    """The two silent mistakes of a first try: identifying a thrust shutdown (the level does
    not return) without difference=True, and predicting from a force that includes the
    steady thrust (it acts as a step at t = 0)."""
    with pytest.warns(flight.LevelWarning, match=r"accel: channel 2 \(1020-Tz\).*difference=True"):
        dm.identify_force(rec.accel, rec.dt, mm, FD, MD, band=100.0)
    with warnings.catch_warnings():
        warnings.simplefilter("error", flight.LevelWarning)
        dm.identify_force(rec.accel, rec.dt, mm, FD, MD, band=100.0, pre_event=0.4, difference=True)
    with pytest.warns(flight.LevelWarning, match=r"force: the history starts at 1.33e\+05"):
        dm.predict_response(rec.force, mm, FD, lv.LV_INTERFACE, lv.spacecraft(), lv.new_spacecraft(), band=100.0,
                            dt=rec.dt)


def test_noise_weights_are_weighted_least_squares(mm):
    """Over-determined, one channel 30x noisier: weighting by the noise levels is the
    weighted least-squares (BLUE) solution -- it equals the solve of the whitened system
    and beats the unweighted one; square systems: the plain inverse does not change."""
    meas = MD + dm.dofs(1010, "123")
    t, F = lv.engine_shutdown(duration=2.0)
    F = F - F[0]
    dt = 1e-3
    acc = _periodic_record(mm, F, dt, meas)
    sigma = 1e-3 * acc.std(axis=0)
    sigma[2] *= 30.0  # the axial interface channel: a poor accelerometer
    rng = np.random.default_rng(7)
    noisy = acc + rng.standard_normal(acc.shape) * sigma
    plain = dm.identify_force(noisy, dt, mm, FD, meas, regularization=None, pad=False)
    wls = dm.identify_force(noisy, dt, mm, FD, meas, regularization=None, pad=False, noise=sigma)
    # the reference: the whitened system solved line by line by numpy's least squares
    f = np.fft.rfftfreq(t.size, dt)
    X = np.fft.rfft(noisy, axis=0) / sigma
    aw = mm.accelerance(f, meas, FD).data / sigma[None, :, None]
    aw[-1] = aw[-1].real  # (the Nyquist line, as in the record)
    ref = np.stack([np.linalg.lstsq(aw[k], X[k], rcond=None)[0] for k in range(f.size)])
    np.testing.assert_allclose(wls.spectrum, ref, rtol=0, atol=1e-8 * np.abs(ref).max())
    err_p, err_w = (np.abs(e.force - F).max() for e in (plain, wls))
    assert err_w < 0.5 * err_p, (err_w, err_p)
    assert plain.noise is None and np.array_equal(wls.noise, sigma)
    assert np.array_equal(wls.to_xarray()["noise"].values, sigma)
    # "pre_event": the levels are the standard deviations over the leading window
    pre = dm.identify_force(noisy, dt, mm, FD, meas, pad=False, pre_event=0.3, noise="pre_event")
    np.testing.assert_allclose(pre.noise, noisy[:300].std(axis=0, ddof=1), rtol=1e-12)
    same = dm.identify_force(noisy, dt, mm, FD, meas, pad=False, pre_event=0.3, noise=pre.noise)
    np.testing.assert_allclose(same.force, pre.force, rtol=0, atol=1e-9 * np.abs(pre.force).max())
    # square: the plain inverse does not depend on the weights
    sq = dm.identify_force(noisy[:, :6], dt, mm, FD, MD, regularization=None, pad=False)
    sqw = dm.identify_force(noisy[:, :6], dt, mm, FD, MD, regularization=None, pad=False, noise=sigma[:6])
    np.testing.assert_allclose(sqw.force, sq.force, rtol=0, atol=1e-9 * np.abs(sq.force).max())
    with pytest.raises(InputTypeError, match="noise: 'pre_event' needs the pre_event window"):
        dm.identify_force(noisy, dt, mm, FD, meas, pad=False, noise="pre_event")
    with pytest.raises(PhysicsError, match=r"noise: channel\(s\) \[0, 1"):
        dm.identify_force(acc * 0 + 1.0, dt, mm, FD, meas, pad=False, pre_event=0.4, noise="pre_event")
    with pytest.raises(PhysicsError, match="noise: standard deviations must be > 0"):
        dm.identify_force(noisy, dt, mm, FD, meas, pad=False, noise=np.zeros(9))
    with pytest.raises(ShapeError, match="noise"):
        dm.identify_force(noisy, dt, mm, FD, meas, pad=False, noise=np.ones(6))


@pytest.mark.filterwarnings("ignore::dynmass.flight.PaddingWarning")  # a short record, on purpose (speed)
@pytest.mark.filterwarnings("ignore::dynmass.flight.LevelWarning")  # records with a level change, on purpose
def test_measurement_filter_is_part_of_the_model(mm):
    t, F = lv.engine_shutdown(duration=2.0)
    F = F - F[0]
    dt, n = 1e-3, t.size
    h = dm.signal.butterworth(60.0, 4)
    f = np.fft.rfftfreq(n, dt)
    a = mm.accelerance(f, MD, FD).data * h(f)[:, None, None]
    a[-1] = a[-1].real
    acc = np.fft.irfft((a @ np.fft.rfft(F, axis=0)[..., None])[..., 0], n, axis=0)
    good = dm.identify_force(acc, dt, mm, FD, MD, regularization=None, pad=False, meas_filter=h)
    bad = dm.identify_force(acc, dt, mm, FD, MD, regularization=None, pad=False)
    assert np.abs(good.force - F).max() < 1e-8 * np.abs(F).max()
    assert np.abs(bad.force - F).max() > 1e-3 * np.abs(F).max()
    with pytest.raises(ShapeError, match="meas_filter"):
        dm.identify_force(acc, dt, mm, FD, MD, meas_filter=lambda fr: np.ones((fr.size, 2)))
    with pytest.raises(InputTypeError, match="meas_filter"):
        dm.identify_force(acc, dt, mm, FD, MD, meas_filter=np.ones(3))


@pytest.mark.filterwarnings("ignore::dynmass.flight.LevelWarning")  # records with a level change, on purpose
def test_band_limitation_and_padding(mm):
    t, F = lv.engine_shutdown(duration=2.0)
    a = _periodic_record(mm, F - F[0], 1e-3)
    e = dm.identify_force(a, 1e-3, mm, FD, MD, band=(5.0, 40.0), pad=False, alpha=1e-6)
    sel = e.freq[e.in_band]
    assert sel[0] >= 5.0 and sel[-1] <= 40.0 and sel.size == np.sum((e.freq >= 5) & (e.freq <= 40))
    # without padding the returned force is the band-limited signal itself: no content outside
    assert np.abs(e.spectrum[~e.in_band]).max() < 1e-9 * np.abs(e.spectrum).max()
    assert np.abs(e.resimulated - e.measured).max() < 1e-3 * np.abs(e.measured).max()
    # padding: True adds the decay time of the slowest mode (capped at four record lengths,
    # with a warning that says how much of the slowest mode's response wraps around)
    slowest = min(mm.zeta[~mm.rigid] * 2 * np.pi * mm.freq[~mm.rigid])
    n_dec = int(np.ceil(np.log(1e3) / slowest / 1e-3))
    assert n_dec > 4 * t.size  # this short record: the cap applies
    with pytest.warns(flight.PaddingWarning, match=rf"{np.exp(-slowest * 4 * t.size * 1e-3):.1e} of its response"):
        p = dm.identify_force(a, 1e-3, mm, FD, MD, band=40.0, alpha=1e-3)
    want = 4 * t.size
    assert t.size + want <= p.n_fft <= dm.signal.fft_length(t.size, want)
    # a record long enough for the cap not to bite: the ring-down itself, no warning
    long = np.concatenate([a, np.zeros((n_dec // 3, a.shape[1]))])
    with warnings.catch_warnings():
        warnings.simplefilter("error", flight.PaddingWarning)
        q = dm.identify_force(long, 1e-3, mm, FD, MD, band=40.0, alpha=1e-3)
    assert long.shape[0] + n_dec <= q.n_fft <= dm.signal.fft_length(long.shape[0], n_dec)
    assert dm.identify_force(a, 1e-3, mm, FD, MD, band=40.0, alpha=1e-3, pad=5000).n_fft == 5000


@pytest.mark.filterwarnings("ignore::dynmass.flight.LevelWarning")  # records with a level change, on purpose
def test_identify_errors(mm, rec):
    a = rec.accel
    with pytest.raises(ShapeError, match="cannot determine 6 forces"):
        dm.identify_force(a[:, :5], rec.dt, mm, FD, MD[:5])
    bad = a.copy()
    bad[123, 4] = np.nan
    with pytest.raises(PhysicsError, match="sample 123, channel 4"):
        dm.identify_force(bad, rec.dt, mm, FD, MD)
    with pytest.raises(ShapeError, match="lowest elastic mode"):
        dm.identify_force(a[:100], rec.dt, mm, FD, MD)
    with pytest.raises(FrequencyGridError, match="Nyquist"):
        dm.identify_force(a, rec.dt, mm, FD, MD, band=800.0)
    with pytest.raises(FrequencyGridError, match="difference"):
        dm.identify_force(a, rec.dt, mm, FD, MD, band=(2.0, 100.0), difference=True)
    with pytest.raises(FrequencyGridError):
        dm.identify_force(a, rec.dt, mm, FD, MD, band=(50.0, 20.0))
    with pytest.raises(ShapeError, match="one column per DOF"):
        dm.identify_force(a[:, :5], rec.dt, mm, FD, MD)
    with pytest.raises(LabelError, match="force_dofs"):
        dm.identify_force(a, rec.dt, mm, dm.dofs(77), MD)
    with pytest.raises(InputTypeError, match="model"):
        dm.identify_force(a, rec.dt, lv.spacecraft(), FD, MD)
    with pytest.raises(InputTypeError, match="regularization"):
        dm.identify_force(a, rec.dt, mm, FD, MD, regularization="lasso")
    with pytest.raises(PhysicsError, match="alpha"):
        dm.identify_force(a, rec.dt, mm, FD, MD, alpha=-1.0)
    with pytest.raises(InputTypeError, match="alpha"):
        dm.identify_force(a, rec.dt, mm, FD, MD, alpha="lcurve")
    with pytest.raises(ShapeError, match="pre_event"):
        dm.identify_force(a, rec.dt, mm, FD, MD, pre_event=100.0)
    with pytest.raises(PhysicsError, match="dt"):
        dm.identify_force(a, 0.0, mm, FD, MD)
    with pytest.raises(ShapeError, match="pad"):
        dm.identify_force(a, rec.dt, mm, FD, MD, pad=10)
    # a force DOF the measurements cannot see: singular lines named for the plain inverse
    blind = dm.ModalModel(np.eye(2), [0.0, 0.0], 0.0, gen_mass=[1.0, 2.0], dofs=[(1, 1), (2, 1)])
    with pytest.raises(dm.errors.SingularSystemError, match="singular"):
        dm.identify_force(np.ones((50, 1)), 1e-3, blind, [(1, 1)], [(2, 1)], regularization=None)


# ---------------------------------------------------------------- prediction
@pytest.fixture(scope="module")
def classical():
    """Classically damped composite (same b everywhere, no joint dampers): exact comparisons."""
    kw = dict(stiffness_damping=2.1e-4, joint_damping=0.0)
    return kw, lv.composite_modes(**kw)


def test_predict_same_spacecraft_reproduces_the_composite(classical):
    _kw, comp = classical
    _t, F = lv.engine_shutdown(duration=3.0)
    F = F - F[0]
    cb = lv.spacecraft()
    p = dm.predict_response(F, comp, FD, lv.LV_INTERFACE, cb, cb, dt=1e-3, pad=6000)
    ref = dm.flight.simulate_response(F, 1e-3, comp, FD, MD, pad=6000)
    assert np.abs(p.interface_accel - ref).max() < 1e-9 * np.abs(ref).max()


def test_predict_new_spacecraft_equals_monolithic_model(classical):
    kw, comp = classical
    _t, F = lv.engine_shutdown(duration=3.0)
    F = F - F[0]
    dt = 1e-3
    old, new = lv.spacecraft(), lv.new_spacecraft()
    p = dm.predict_response(F, comp, FD, lv.LV_INTERFACE, old, new, dt=dt, pad=8000)
    new_fe = lv.new_spacecraft_fe()
    mono = lv.composite_modes(spacecraft=new_fe, **kw)  # LV + new spacecraft, every mode
    sc = [(lv.LV_INTERFACE if n == 1 else n, c) for n, c in new_fe.dofs]
    acc = dm.flight.simulate_response(F, dt, mono, FD, sc, pad=8000)
    ib = [sc.index(d) for d in MD]
    scale = np.abs(acc[:, ib]).max()
    assert np.abs(p.interface_accel - acc[:, ib]).max() < 1e-6 * scale
    # interface force on the spacecraft = rate of its momentum (independent of Eq. 10)
    f_if = acc @ (new_fe.M @ _sc_interface_transform(new_fe))
    assert np.abs(p.interface_force - f_if).max() < 1e-6 * np.abs(f_if).max()
    # recovered tank and bus-top accelerations
    rec = [sc.index(d) for d in p.recovered_dofs]
    assert p.recovered_dofs == lv.SPACECRAFT_OUTPUTS
    assert np.abs(p.recovered - acc[:, rec]).max() < 1e-6 * np.abs(acc[:, rec]).max()
    # and the SRS are those of the histories
    assert np.allclose(p.srs, dm.srs(p.recovered, dt, p.srs_freq, Q=10))
    assert p.srs.shape == (p.srs_freq.size, 9) and p.interface_srs.shape == (p.srs_freq.size, 6)


def test_predict_from_identified_force_against_direct_simulation(est, rec, mm):
    new_fe = lv.new_spacecraft_fe()
    p = dm.predict_response(est, mm, interface=lv.LV_INTERFACE, old=lv.spacecraft(), new=lv.new_spacecraft())
    # direct: hidden-truth launch vehicle + new spacecraft (FE, non-proportional damping) driven by the true force
    truth_new = lv.composite_fe(spacecraft=new_fe)
    sc = [(lv.LV_INTERFACE if n == 1 else n, c) for n, c in new_fe.dofs]
    true = rec.force - rec.force[0]
    acc = dm.flight.simulate_response(true, rec.dt, truth_new, FD, sc, band=100.0)
    f_ref = acc @ (new_fe.M @ _sc_interface_transform(new_fe))
    peak_ref = np.abs(f_ref).max(axis=0)
    peak = p.peak_interface_force
    assert abs(peak[2] / peak_ref[2] - 1) < 0.10  # axial interface force
    res_ref = np.linalg.norm(f_ref[:, :3], axis=1).max()
    res = np.linalg.norm(p.interface_force[:, :3], axis=1).max()
    assert abs(res / res_ref - 1) < 0.10
    # per component the default chain passes the axial channel's measurement noise to the
    # lateral load Fx and the pitch moment My (documented); the Wiener denoising of the
    # measurements (noise level from the pre-event window) brings every component within 10 %
    assert abs(peak[0] / peak_ref[0] - 1) > 0.3
    den = dm.identify_force(rec.accel, rec.dt, mm, FD, MD, band=100.0, pre_event=0.4, difference=True, denoise="wiener")
    pd = dm.predict_response(den, mm, interface=lv.LV_INTERFACE, old=lv.spacecraft(), new=lv.new_spacecraft())
    assert np.all(np.abs(pd.peak_interface_force / peak_ref - 1) < 0.10), pd.peak_interface_force / peak_ref - 1
    with pytest.raises(InputTypeError, match="denoise: 'wiener' needs"):
        dm.identify_force(rec.accel, rec.dt, mm, FD, MD, band=100.0, difference=True, denoise="wiener")
    with pytest.raises(InputTypeError, match="denoise: expected"):
        dm.identify_force(rec.accel, rec.dt, mm, FD, MD, band=100.0, pre_event=0.4, difference=True, denoise="median")
    assert "PredictedResponse" in repr(p)
    ds = p.to_xarray()
    assert ds["interface_force"].shape == (rec.time.size, 6)
    fig = p.plot().figure
    matplotlib.pyplot.close(fig)


def test_predict_errors(est, mm):
    cb = lv.spacecraft()
    with pytest.raises(InputTypeError, match="dt"):
        dm.predict_response(est.force, mm, FD, lv.LV_INTERFACE, cb, cb)
    with pytest.raises(InputTypeError, match="force_dofs"):
        dm.predict_response(est.force, mm, None, lv.LV_INTERFACE, cb, cb, dt=est.dt)
    with pytest.raises(InputTypeError, match="interface"):
        dm.predict_response(est, mm, old=cb, new=cb)
    with pytest.raises(InputTypeError, match="old, new"):
        dm.predict_response(est, mm, interface=lv.LV_INTERFACE, old=cb)
    with pytest.raises(InputTypeError, match="new"):
        dm.predict_response(est, mm, interface=lv.LV_INTERFACE, old=cb, new=np.eye(6))
    with pytest.raises(LabelError, match="interface"):
        dm.predict_response(est, mm, interface=4242, old=cb, new=cb)
    body = dm.RigidBody(500.0, cg=(0, 0, 0.5), inertia=[50.0, 50.0, 40.0], node=1)
    p = dm.predict_response(est, mm, interface=lv.LV_INTERFACE, old=cb, new=body)  # a rigid dummy payload
    assert p.recovered.shape[1] == 0
    with pytest.raises(LabelError, match="recovery"):
        dm.predict_response(est, mm, interface=lv.LV_INTERFACE, old=cb, new=body, recovery=[(201, 1)])


def test_examples_launch_vehicle():
    fe = lv.launch_vehicle_fe()
    assert fe.n == 6 * len(lv.LV_NODES)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        m = fe.modes()
    assert int((m.freq == 0).sum()) == 6
    mass = 1 / lv.composite_modes(fmax=50.0).accelerance([0.0], FD).data[0, 2, 2].real
    assert 15000 < mass < 20000
    t, f = lv.engine_shutdown()
    assert f[0, 2] == lv.THRUST and f[-1, 2] == 0.0
    ramp = t[(f[:, 2] < 0.999 * lv.THRUST) & (f[:, 2] > 0.001 * lv.THRUST)]
    assert 0.1 < ramp[-1] - ramp[0] < 0.3
    assert np.abs(f[:, :2]).max() < 0.02 * lv.THRUST


@pytest.mark.slow
def test_cli_flight_writes_report(tmp_path):
    import xarray as xr
    from typer.testing import CliRunner

    from dynmass.cli import app

    out = tmp_path / "flight-out"
    res = CliRunner().invoke(app, ["flight", "--out", str(out), "--band", "60"])
    assert res.exit_code == 0, res.output
    html = (out / "report.html").read_text()
    assert "Figs. 5-6" in html and html.count("data:image/png;base64,") >= 3
    assert "1000-Tz" in res.output and "report written to" in res.output and "direct" in res.output
    with xr.open_dataset(out / "results.nc", engine="h5netcdf") as ds:
        assert ds["identified_force"].shape == (8000, 6)
        assert ds["interface_force"].shape == (8000, 6)
    bad = CliRunner().invoke(app, ["flight", "--out", str(out), "--regularization", "lasso"])
    assert bad.exit_code != 0
