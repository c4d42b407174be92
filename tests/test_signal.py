"""dynmass.signal: FFT convention, Butterworth filter, shock response spectrum."""

from __future__ import annotations

import numpy as np
import pytest

import dynmass as dm
from dynmass import signal as sg
from dynmass.errors import FrequencyGridError, InputTypeError, PhysicsError, ShapeError


# ----------------------------------------------------------------- FFT helpers
def test_spectrum_scaling_and_sign_against_continuous_transform():
    # Gaussian pulse centred at t0: X(w) = s sqrt(2 pi) exp(-w^2 s^2 / 2) exp(-i w t0)
    dt, n, s, t0 = 1e-3, 4096, 0.02, 1.0
    t = dt * np.arange(n)
    x = np.exp(-0.5 * ((t - t0) / s) ** 2)
    f, X = dm.spectrum(x, dt)
    w = 2 * np.pi * f
    exact = s * np.sqrt(2 * np.pi) * np.exp(-0.5 * (w * s) ** 2) * np.exp(-1j * w * t0)
    keep = f < 40
    assert np.allclose(dt * X[keep], exact[keep], atol=1e-10 * abs(exact[0]))
    assert np.allclose(dm.inverse_spectrum(X, n), x, atol=1e-13)


def test_spectrum_padding_axis_and_errors():
    x = np.ones((4, 2))
    f, X = dm.spectrum(x, 0.25, n=8)
    assert f.tolist() == [0.0, 0.5, 1.0, 1.5, 2.0]
    assert np.allclose(X[0], 4.0)
    _f2, X2 = dm.spectrum(x.T, 0.25, n=8, axis=1)
    assert np.allclose(X2.T, X)
    with pytest.raises(PhysicsError, match="dt"):
        dm.spectrum(x, 0.0)
    with pytest.raises(ShapeError, match="X: expected 6 lines"):
        dm.inverse_spectrum(X, 10)
    with pytest.raises(PhysicsError, match="NaN"):
        dm.spectrum([1.0, np.nan], 1.0)
    assert sg.fft_length(1000, 1000) == 2000
    assert sg.fft_length(997) >= 997
    with pytest.raises(ShapeError):
        sg.fft_length(0)


def test_spectrum_length_beyond_memory_is_refused_before_allocating():
    # issue 14: n = 1e12 raised a bare numpy MemoryError from inside rfft
    from dynmass.errors import AllocationError

    with pytest.raises(AllocationError, match=r"^n: the FFT of length 1,000,000,000,000"):
        dm.spectrum(np.zeros(16), 1e-3, n=10**12)
    with pytest.raises(AllocationError, match=r"^n: "):
        dm.inverse_spectrum(np.zeros(9, complex), 10**12)
    with pytest.raises(InputTypeError, match=r"^n: "):
        dm.spectrum(np.zeros(16), 1e-3, n=2.5)
    _, X = dm.spectrum(np.ones(4), 0.5, n=8.0)  # an integer-valued float is a length
    assert X.shape == (5,) and X[0] == 4.0


def test_butterworth_response_and_convention():
    h1 = sg.butterworth(50.0, 1)
    f = np.array([0.0, 50.0, 5000.0])
    h = h1(f)
    # first order under exp(+i w t): H = 1 / (1 + i w / wc); -45 deg at fc
    assert np.allclose(h, 1 / (1 + 1j * f / 50.0), rtol=1e-12)
    h4 = sg.butterworth(50.0, 4)(np.array([50.0, 500.0]))
    assert abs(abs(h4[0]) - 2**-0.5) < 1e-12
    assert abs(abs(h4[1]) - 1 / np.sqrt(1 + 10.0**8)) < 1e-12  # |H|^2 = 1 / (1 + (f/fc)^(2n))
    with pytest.raises(PhysicsError):
        sg.butterworth(-1.0)
    with pytest.raises(ShapeError):
        sg.butterworth(10.0, 0)


# ------------------------------------------------------------------------ SRS
def _step_absacc_peak(q: float) -> float:
    """Peak of the closed-form absolute-acceleration step response, fine grid."""
    z = 1 / (2 * q)
    w = 2 * np.pi
    wd = w * np.sqrt(1 - z * z)
    t = np.linspace(0, 3.0, 3_000_001)
    e = np.exp(-z * w * t)
    # x'' = 1 - e (cos wd t - z w / wd sin wd t) for a unit step of base acceleration
    y = 1 - e * (np.cos(wd * t) - z * w / wd * np.sin(wd * t))
    return float(y.max())


def test_srs_unit_step_closed_form():
    dt = 1e-4
    step = np.ones(30000)
    freq = [2.0, 10.0, 50.0]
    peaks = dm.srs(step, dt, freq, Q=10)
    assert peaks.shape == (3,)
    exact = _step_absacc_peak(10.0)
    assert abs(exact - 1.8588) < 1e-4  # the classic value: 1 + exp(-pi zeta / sqrt(1 - zeta^2)) + damping term
    assert np.allclose(peaks, exact, rtol=2e-4)
    # Q = 50 is closer to the undamped 2.0
    assert abs(dm.srs(step, dt, [10.0], Q=50)[0] - _step_absacc_peak(50.0)) < 5e-4


def test_srs_resonant_dwell_reaches_steady_amplitude():
    # a long sine at the oscillator's frequency: absacc amplitude |H| = sqrt(1 + 4 z^2) / (2 z)
    q, fn, dt = 10.0, 20.0, 1e-3
    t = dt * np.arange(int(20 / dt))
    x = np.sin(2 * np.pi * fn * t)
    peak = dm.srs(x, dt, [fn], Q=q)[0]
    z = 1 / (2 * q)
    assert abs(peak / (np.sqrt(1 + 4 * z * z) / (2 * z)) - 1) < 2e-3
    # relative displacement: 1 / (2 z w^2)
    rd = dm.srs(x, dt, [fn], Q=q, kind="reldisp")[0]
    assert abs(rd * 2 * z * (2 * np.pi * fn) ** 2 - 1) < 2e-3


def test_srs_channels_and_peaks():
    rng = np.random.default_rng(3)
    x = rng.standard_normal((3000, 3))
    f = np.geomspace(2, 100, 12)
    full = dm.srs(x, 1e-3, f)
    assert full.shape == (12, 3)
    for j in range(3):
        assert np.allclose(full[:, j], dm.srs(x[:, j], 1e-3, f))
    pos = dm.srs(x, 1e-3, f, peak="pos")
    neg = dm.srs(x, 1e-3, f, peak="neg")
    assert np.allclose(full, np.maximum(pos, neg))
    # linearity: the negated signal swaps pos and neg
    assert np.allclose(dm.srs(-x, 1e-3, f, peak="pos"), neg)


def test_srs_filters_match_pyyeti():
    opts = np.get_printoptions()
    pytest.importorskip("pyyeti")
    from pyyeti import srs as pyyeti_srs

    np.set_printoptions(**opts)  # importing pyyeti changes numpy's print options
    rng = np.random.default_rng(0)
    x = rng.standard_normal((4000, 2))
    sr = 1000.0
    freq = np.geomspace(1, 80, 25)  # >= 12 points per cycle: no resampling in either
    kinds = {"absacc": "absacce", "relacc": "relacce", "relvel": "relvelo", "reldisp": "reldisp",
             "pvelo": "pvelo", "pacc": "pacce"}
    for ours, theirs in kinds.items():
        for peak in ("abs", "pos", "neg"):
            mine = dm.srs(x, 1 / sr, freq, Q=10, kind=ours, peak=peak)
            ref = pyyeti_srs.srs(x, sr, freq, 10, stype=theirs, peak=peak, rolloff=None)
            assert np.allclose(mine, ref, rtol=1e-8, atol=1e-10 * np.abs(ref).max()), (ours, peak)


def test_srs_ppc_resampling_near_nyquist():
    # a resonant dwell at 0.3 fs: 3.3 points per cycle is too coarse for the linear
    # interpolation of the ramp-invariant filter; up-sampling restores the steady amplitude
    q, dt = 10.0, 1e-3
    fn = 300.0
    t = dt * np.arange(4000)
    x = np.sin(2 * np.pi * fn * t)
    exact = np.sqrt(1 + 1 / q**2) * q
    coarse = dm.srs(x, dt, [fn], Q=q, ppc=None)[0]
    fine = dm.srs(x, dt, [fn], Q=q, ppc=20, resample="polyphase")[0]
    assert abs(fine / exact - 1) < 0.01
    assert abs(coarse / exact - 1) > 5 * abs(fine / exact - 1)


def test_srs_step_at_high_frequency_has_no_resampling_overshoot():
    """A sampled step (a piecewise-linear ramp over one dt) at an oscillator of 0.4 fs: the
    default up-sampling must give the exact response of that input, below the ideal-step
    bound 1.8588 at Q = 10 -- band-limited (polyphase) up-sampling rings above it."""
    from scipy.signal import lsim

    q, dt, fn = 10.0, 1e-3, 400.0
    x = np.ones(2000)
    x[:501] = 0.0  # the step half a second into the record
    default = float(dm.srs(x, dt, [fn], Q=q)[0])
    # independent: the oscillator's absolute acceleration for the same piecewise-linear input
    w, z = 2 * np.pi * fn, 1 / (2 * q)
    sub = 200
    t = np.arange((x.size - 1) * sub + 1) * dt / sub
    xf = np.interp(t, dt * np.arange(x.size), x)
    sys = ([2 * z * w, w * w], [1, 2 * z * w, w * w])
    _, y, _ = lsim(sys, xf, t)
    exact = float(np.abs(y).max())
    assert default <= 1.8588
    assert abs(default / exact - 1) < 5e-3
    ringing = float(dm.srs(x, dt, [fn], Q=q, resample="polyphase")[0])
    assert ringing > 1.8588 > default  # Gibbs overshoot of the band-limited interpolation


def test_srs_filter_coefficients_are_the_exact_poles():
    b, a = sg.srs_filters([10.0, 100.0], 1e-3, Q=25)
    z = 1 / 50
    for k, fn in enumerate((10.0, 100.0)):
        w = 2 * np.pi * fn
        p = np.exp((-z * w + 1j * w * np.sqrt(1 - z * z)) * 1e-3)
        assert np.allclose(np.roots(a[k]), [p, p.conj()]) or np.allclose(np.roots(a[k]), [p.conj(), p])
        # DC gain of absacc is 1
        assert abs(b[k].sum() / a[k].sum() - 1) < 1e-9


def test_srs_errors():
    x = np.ones(100)
    with pytest.raises(FrequencyGridError, match="Nyquist"):
        dm.srs(x, 1e-3, [600.0])
    with pytest.raises(PhysicsError, match="Q"):
        dm.srs(x, 1e-3, [10.0], Q=0.4)
    with pytest.raises(InputTypeError, match="kind"):
        dm.srs(x, 1e-3, [10.0], kind="velocity")
    with pytest.raises(InputTypeError, match="peak"):
        dm.srs(x, 1e-3, [10.0], peak="max")
    with pytest.raises(PhysicsError, match="NaN"):
        dm.srs(np.r_[x, np.nan], 1e-3, [10.0])
    with pytest.raises(FrequencyGridError):
        dm.srs(x, 1e-3, [0.0, 10.0])
    with pytest.raises(PhysicsError, match="dt"):
        dm.srs(x, -1.0, [10.0])
    with pytest.raises(ShapeError):
        dm.srs(np.ones((2, 2, 2)), 1e-3, [10.0])


# --------------------------------------------- issue 13: SRS numerics at small omega dt
def _ramp_taylor(kind, t, w, zeta, terms=40):
    """Ramp response g(t) of the SRS oscillator by its Taylor series (reference, small w t).

    z'' + 2 zeta w z' + w^2 z = -t from rest: z(0) = z'(0) = z''(0) = 0, z'''(0) = -1,
    z^(n) = -2 zeta w z^(n-1) - w^2 z^(n-2); every output is a combination of z and its
    derivatives (absacc = -(2 zeta w z' + w^2 z)).
    """
    c = np.zeros(terms + 3)
    c[3] = -1.0
    for n in range(4, terms + 3):
        c[n] = -2 * zeta * w * c[n - 1] - w * w * c[n - 2]
    fact = np.cumprod(np.r_[1.0, np.arange(1.0, terms + 3)])

    def deriv(m):  # m-th derivative of z at t
        return sum(c[n] * t ** (n - m) / fact[n - m] for n in range(max(m, 3), terms + 3))

    z, zd, zdd = deriv(0), deriv(1), deriv(2)
    return {"reldisp": z, "relvel": zd, "relacc": zdd, "pvelo": w * z, "pacc": w * w * z,
            "absacc": -(2 * zeta * w * zd + w * w * z)}[kind]


def _srs_reference(x, dt, f, zeta, kind, peak):
    """SRS by direct convolution with the ramp-invariant impulse response from the Taylor
    series: h_0 = g(dt)/dt, h_j = (g((j+1) dt) - 2 g(j dt) + g((j-1) dt)) / dt."""
    n = x.size
    out = []
    for fk in f:
        t = dt * np.arange(n + 1)
        g = _ramp_taylor(kind, t, 2 * np.pi * fk, zeta)
        h = np.empty(n)
        h[0] = g[1] / dt
        h[1:] = (g[2:] - 2 * g[1:-1] + g[:-2]) / dt
        y = np.convolve(x, h)[:n]
        out.append({"abs": np.abs(y).max(), "pos": y.max(), "neg": -y.min()}[peak])
    return np.array(out)


def _pyyeti_signal():
    # pyyeti's tests/test_srs.py get_params(): filtered noise + a sine + a 1.15 mean, 200 samples/s
    rng = np.random.default_rng(7)
    sr = 200
    t = np.arange(0, 0.2, 1 / sr)
    x = rng.standard_normal(t.size) + np.sin(2 * np.pi * 9.4 * t) + 1.15
    b, a = __import__("scipy.signal", fromlist=["butter"]).butter(3, 30 / (sr / 2))
    return __import__("scipy.signal", fromlist=["filtfilt"]).filtfilt(b, a, x), 1.0 / sr


def test_srs_keeps_full_precision_down_to_omega_dt_1e7():
    # issue 13: the direct-form coefficients cancel: absacc was 1.8e-3 off at omega dt = 3e-5 and
    # 35 % at 3e-6; reldisp / pvelo / pacc by factors of 100
    x, dt = _pyyeti_signal()
    wdt = np.geomspace(1e-7, 1e-3, 9)
    f = wdt / (2 * np.pi * dt)
    for kind in sg.SRS_KINDS:
        ref = _srs_reference(x, dt, f, 0.05, kind, "abs")
        got = dm.srs(x, dt, f, Q=10, kind=kind, ppc=None)
        assert np.max(np.abs(got - ref) / np.abs(ref)) < 1e-9, kind


def test_srs_agrees_with_pyyeti_for_every_kind_and_peak_convention():
    # pyyeti's direct form is accurate to eps / (omega dt)^2 (1e-10 from omega dt = 1e-3 up):
    # there the two agree to 1e-8 for every kind; peaks by name, on a record with a 1.15 mean
    pyyeti_srs = pytest.importorskip("pyyeti.srs")
    x, dt = _pyyeti_signal()
    f = np.geomspace(1e-3, 1.0, 12) / (2 * np.pi * dt)
    names = {"absacc": "absacce", "relacc": "relacce", "relvel": "relvelo", "reldisp": "reldisp",
             "pvelo": "pvelo", "pacc": "pacce"}
    import warnings

    for kind, theirs in names.items():
        for peak in ("abs", "pos", "neg"):
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                ref = pyyeti_srs.srs(x, 1 / dt, f, 10, stype=theirs, peak=peak, rolloff=None, parallel="no")
            got = dm.srs(x, dt, f, Q=10, kind=kind, peak=peak, ppc=None, convention="pyyeti")
            assert np.max(np.abs(got - ref) / np.abs(ref).max()) < 1e-8, (kind, peak)
    # the default convention is signed: on this record the absolute acceleration never goes
    # negative at the lowest oscillator, so "neg" = -min(y) < 0 where pyyeti reports |min(y)|
    y_neg = dm.srs(x, dt, f[:1], Q=10, peak="neg", ppc=None)
    y_neg_py = dm.srs(x, dt, f[:1], Q=10, peak="neg", ppc=None, convention="pyyeti")
    assert y_neg[0] < 0 and y_neg_py[0] == pytest.approx(-y_neg[0], rel=1e-15)
    with pytest.raises(InputTypeError, match="convention"):
        dm.srs(x, dt, f, convention="scipy")


@pytest.mark.parametrize("kind", ["absacc", "relacc", "relvel", "reldisp", "pvelo", "pacc"])
def test_srs_compiled_oscillators_equal_the_lfilter_path(kind, monkeypatch):
    """The one-pass compiled recursion (fast extra) and one lfilter per frequency: the same peaks
    (the same IEEE operations; lfilter may order one addition differently: a few ulp)."""
    from dynmass import _signal_jit

    if _signal_jit.kernel() is None:
        pytest.skip("numba not installed")
    rng = np.random.default_rng(3)
    x = rng.standard_normal((6000, 3)) + np.linspace(0, 2, 6000)[:, None]  # a drift: pos and neg peaks differ
    f = np.geomspace(0.5, 300.0, 25)
    for peak, conv in [("abs", "dynmass"), ("pos", "dynmass"), ("neg", "dynmass"), ("pos", "pyyeti"), ("neg", "pyyeti")]:
        fast = dm.srs(x, 1e-3, f, Q=10, kind=kind, peak=peak, convention=conv)
        monkeypatch.setattr(_signal_jit, "ENABLED", False)
        ref = dm.srs(x, 1e-3, f, Q=10, kind=kind, peak=peak, convention=conv)
        monkeypatch.setattr(_signal_jit, "ENABLED", True)
        assert np.max(np.abs(fast - ref) / np.max(np.abs(ref))) < 1e-13


@pytest.mark.parametrize("compiled", [True, False])
def test_srs_refuses_an_overflowing_response(compiled, monkeypatch):
    """A record near the float maximum overflows the oscillators: refused on both paths (the lfilter
    path gave NaN peaks, the compiled one would have kept the finite samples before the overflow)."""
    from dynmass import _signal_jit

    monkeypatch.setattr(_signal_jit, "ENABLED", compiled)
    x = np.random.default_rng(0).standard_normal((4000, 2)) * 1e307
    with pytest.raises(PhysicsError, match=r"oscillator overflows.*scale the record"), np.errstate(all="ignore"):
        dm.srs(x, 1e-3, [5.0, 50.0, 200.0], Q=50, ppc=None, peak="pos")
