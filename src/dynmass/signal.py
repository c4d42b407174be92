"""Signals: FFT convention, zero padding, measurement filters and the shock response spectrum.

FFT convention (SPEC section 1)
-------------------------------
The Fourier transform is ``X(w) = int x(t) exp(-i w t) dt`` and a harmonic signal is
``Re(X exp(i w t))``.  Sampled records are transformed with :func:`numpy.fft.rfft` and
**its scaling is kept**: :func:`spectrum` returns ``X_k = sum_n x_n exp(-2 pi i k n / N)``
(no ``1/N``, no ``dt``), and :func:`inverse_spectrum` is :func:`numpy.fft.irfft`
(which divides by ``N``).  Multiply by ``dt`` to approximate the continuous transform
(``X(w_k) ~ dt X_k``).  Because the relation ``F = M(w) a`` is linear, the scaling
cancels in the flight-load identification; it matters only when a spectrum is
compared with a continuous-transform value.  A record filtered by a frequency
response ``H(w)`` (an accelerance, a dynamic mass, a measurement filter) on the FFT
lines is the *periodic* convolution of length ``N``; zero padding (:func:`fft_length`)
makes it the ordinary convolution as long as the response has decayed within the
padded length.

Shock response spectrum
-----------------------
:func:`srs` filters the base acceleration through single-degree-of-freedom
oscillators discretised by the ramp-invariant transform (Smallwood 1981): the input
is taken piecewise linear between samples and every oscillator is simulated exactly
for that input, as a second-order recursive filter.

Examples
--------
>>> import numpy as np, dynmass as dm
>>> dt = 1e-4
>>> step = np.ones(20000)                       # unit step, 2 s
>>> peak = dm.srs(step, dt, [10.0], Q=10)        # peak absolute acceleration
>>> round(float(peak[0]), 3)
1.859
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np
import scipy.fft
import scipy.signal

from . import _signal_jit
from ._validate import as_array, as_freq, check_allocation
from .errors import FrequencyGridError, InputTypeError, PhysicsError, ShapeError

__all__ = [
    "spectrum",
    "inverse_spectrum",
    "fft_length",
    "butterworth",
    "srs",
    "srs_filters",
    "SRS_KINDS",
]

#: the responses :func:`srs` can report
SRS_KINDS = ("absacc", "relacc", "relvel", "reldisp", "pvelo", "pacc")
_PEAKS = ("abs", "pos", "neg")


def _dt(dt: Any, name: str = "dt") -> float:
    val = float(as_array(dt, name, ndim=0))
    if not val > 0:
        raise PhysicsError(f"{name}: the sample interval must be > 0 s, got {val:g}")
    return val


def fft_length(n: int, pad: int = 0) -> int:
    """A fast FFT length ``>= n + pad`` (:func:`scipy.fft.next_fast_len`, real transforms).

    Examples
    --------
    >>> fft_length(1000, 1000)
    2000
    """
    n, pad = int(n), int(pad)
    if n < 1 or pad < 0:
        raise ShapeError(f"fft_length: need n >= 1 and pad >= 0, got n={n}, pad={pad}")
    return int(scipy.fft.next_fast_len(n + pad, real=True))


def spectrum(x: Any, dt: float, n: int | None = None, axis: int = 0) -> tuple[np.ndarray, np.ndarray]:
    """One-sided spectrum of a real record, numpy scaling (see the module notes).

    Parameters
    ----------
    x : array_like
        Real samples, time along ``axis``.
    dt : float
        Sample interval in s.
    n : int, optional
        FFT length (``x`` is zero padded or truncated to it); default its length.
    axis : int
        Time axis.

    Returns
    -------
    freq : ndarray (n // 2 + 1,)
        Lines in Hz, ``k / (n dt)``.
    X : ndarray
        ``numpy.fft.rfft(x, n, axis)`` -- ``dt * X`` approximates ``int x exp(-i w t) dt``.

    Examples
    --------
    >>> f, X = spectrum(np.ones(4), 0.5)
    >>> f.tolist(), X.real.tolist()
    ([0.0, 0.5, 1.0], [4.0, 0.0, 0.0])
    """
    arr = as_array(x, "x")
    step = _dt(dt)
    if not -arr.ndim <= axis < arr.ndim:
        raise ShapeError(f"axis: {axis} is out of range for an array of shape {arr.shape}")
    n_fft = arr.shape[axis] if n is None else _fft_n(n, "n")
    channels = arr.size // max(arr.shape[axis], 1)
    check_allocation(
        (8.0 * n_fft + 16.0 * (n_fft // 2 + 1)) * channels,
        f"n: the FFT of length {n_fft:,} ({channels} channel(s): padded record and spectrum)",
        "use a shorter n (default: the record's length) or fewer channels",
    )
    return np.fft.rfftfreq(n_fft, step), np.fft.rfft(arr, n_fft, axis=axis)


def _fft_n(n: Any, name: str) -> int:
    """An FFT length: an integer >= 1 (an integer-valued float such as 1e3 is accepted)."""
    if isinstance(n, (float, np.floating)) and float(n).is_integer():
        n = int(n)
    if isinstance(n, bool) or not isinstance(n, (int, np.integer)):
        raise InputTypeError(f"{name}: the FFT length must be an integer >= 1, got {n!r}")
    if n < 1:
        raise ShapeError(f"{name}: the FFT length must be >= 1, got {int(n)}")
    return int(n)


def inverse_spectrum(X: Any, n: int, axis: int = 0) -> np.ndarray:
    """Real record of length ``n`` from its one-sided spectrum: :func:`numpy.fft.irfft`.

    Inverse of :func:`spectrum` (same scaling): ``inverse_spectrum(spectrum(x, dt)[1], len(x)) == x``.

    Examples
    --------
    >>> x = np.sin(np.linspace(0.0, 6.0, 101))
    >>> bool(np.allclose(inverse_spectrum(spectrum(x, 0.01)[1], x.size), x))
    True
    """
    arr = as_array(X, "X", complex_ok=True)
    if not -arr.ndim <= axis < arr.ndim:
        raise ShapeError(f"axis: {axis} is out of range for an array of shape {arr.shape}")
    n = _fft_n(n, "n")
    check_allocation(
        (8.0 * n + 16.0 * arr.shape[axis]) * (arr.size // max(arr.shape[axis], 1)),
        f"n: the record of length {n:,} (per channel)", "n must be the length of the original record",
    )
    if arr.shape[axis] != n // 2 + 1:
        raise ShapeError(f"X: expected {n // 2 + 1} lines along axis {axis} for n = {n}, got {arr.shape[axis]}")
    return np.fft.irfft(arr, n, axis=axis)


def butterworth(fc: float, order: int = 4) -> Callable[[np.ndarray], np.ndarray]:
    """Analog Butterworth low-pass ``H(i w)`` as a function of frequency (Hz).

    The frequency response of a measurement chain (anti-aliasing filter) to pass as
    ``meas_filter`` to :func:`dynmass.identify_force`; evaluated under the SPEC
    convention (a harmonic input ``Re(X exp(i w t))`` comes out as ``Re(H X exp(i w t))``).

    Examples
    --------
    >>> h = butterworth(100.0, 2)
    >>> round(abs(complex(h(np.array([100.0]))[0])), 6)     # -3 dB at fc
    0.707107
    """
    fc = float(fc)
    if not fc > 0:
        raise PhysicsError(f"fc: the cut-off frequency must be > 0 Hz, got {fc:g}")
    if int(order) < 1:
        raise ShapeError(f"order: must be >= 1, got {order}")
    b, a = scipy.signal.butter(int(order), 2 * np.pi * fc, btype="low", analog=True)

    def response(freq: np.ndarray) -> np.ndarray:
        f = np.asarray(freq, float)
        return scipy.signal.freqs(b, a, worN=2 * np.pi * f)[1]

    return response


# ----------------------------------------------------------------------- SRS
def _ramp_response(kind: str, t: np.ndarray, w: np.ndarray, zeta: float) -> np.ndarray:
    """Response of each oscillator to the base-acceleration ramp ``u = t`` (t >= 0).

    Relative displacement ``z = x - x_base`` obeys ``z'' + 2 zeta w z' + w^2 z = -u``:
    ``z = -t / w^2 + 2 zeta / w^3 + exp(-zeta w t) (A cos(w_d t) + B sin(w_d t))`` with
    ``A = -2 zeta / w^3``, ``B = (1 - 2 zeta^2) / (w^2 w_d)`` (zero initial state).
    ``t`` is (k,), ``w`` (n,) -> (n, k).
    """
    wd = w * np.sqrt(1.0 - zeta * zeta)
    sig = -zeta * w
    ww, tt, wdd, ss = w[:, None], t[None, :], wd[:, None], sig[:, None]
    a0 = -2.0 * zeta / ww**3
    b0 = (1.0 - 2.0 * zeta * zeta) / (ww * ww * wdd)

    def deriv(a: np.ndarray, b: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        # d/dt of exp(s t) (a cos + b sin)
        return ss * a + wdd * b, ss * b - wdd * a

    a1, b1 = deriv(a0, b0)
    a2, b2 = deriv(a1, b1)
    e = np.exp(ss * tt)
    c, s = np.cos(wdd * tt), np.sin(wdd * tt)
    z = -tt / ww**2 + 2.0 * zeta / ww**3 + e * (a0 * c + b0 * s)
    zd = -1.0 / ww**2 + e * (a1 * c + b1 * s)
    zdd = e * (a2 * c + b2 * s)
    if kind == "reldisp":
        return z
    if kind == "relvel":
        return zd
    if kind == "relacc":
        return zdd
    if kind == "pvelo":
        return ww * z
    if kind == "pacc":
        return ww * ww * z
    # absacc: x'' = z'' + u = -(2 zeta w z' + w^2 z); the second form has no cancellation
    return -(2.0 * zeta * ww * zd + ww * ww * z)


#: below this omega * dt the first ramp-invariant coefficient comes from its Taylor series
#: (the closed form cancels: its terms are 1 / (w dt)^2 times larger than their sum)
_SERIES_WDT = 0.1
_SERIES_TERMS = 30


def _kind_factor(kind: str, s: np.ndarray, w: np.ndarray, zeta: float) -> np.ndarray:
    """Factor turning the relative-displacement exponential amplitude into ``kind``'s."""
    factors = {
        "reldisp": np.ones_like(s),
        "relvel": s,
        "relacc": s * s,
        "pvelo": w + 0j,
        "pacc": w * w + 0j,
        "absacc": -(2.0 * zeta * w * s + w * w),
    }
    return factors[kind]


def _ramp_at_one_step_series(kind: str, w: np.ndarray, zeta: float, dt: float) -> np.ndarray:
    """Ramp response ``g(dt)`` by its Taylor series (no cancellation for small ``w dt``).

    ``z'' + 2 zeta w z' + w^2 z = -t`` from rest gives ``z(0) = z'(0) = z''(0) = 0``,
    ``z^(3)(0) = -1`` and ``z^(n) = -2 zeta w z^(n-1) - w^2 z^(n-2)``; the terms
    ``t_n = z^(n)(0) dt^n / n!`` obey ``t_n = -(2 zeta w dt t_(n-1) + (w dt)^2 t_(n-2) / (n-1)) / n``.
    """
    x = w * dt
    t_prev, t_cur = np.zeros_like(w), np.full_like(w, -(dt**3) / 6.0)  # t_2, t_3
    z, zd, zdd = t_cur.copy(), 3.0 * t_cur / dt, 6.0 * t_cur / dt**2
    for n in range(4, 4 + _SERIES_TERMS):
        t_prev, t_cur = t_cur, -(2.0 * zeta * x * t_cur + x * x * t_prev / (n - 1)) / n
        z += t_cur
        zd += n * t_cur / dt
        zdd += n * (n - 1) * t_cur / dt**2
    out = {
        "reldisp": z, "relvel": zd, "relacc": zdd, "pvelo": w * z, "pacc": w * w * z,
        "absacc": -(2.0 * zeta * w * zd + w * w * z),
    }
    return out[kind]


def _modal_filter(freq: np.ndarray, dt: float, zeta: float, kind: str) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The ramp-invariant filter in pole-residue form: ``y_k = d x_k + Re(R v_k)``,
    ``v_k = x_k + p v_(k-1)``, for each oscillator (``d`` real, ``R`` and ``p`` complex).

    The impulse response of the ramp-invariant filter is ``h_0 = g(dt) / dt`` and, for
    ``j >= 1``, the second difference of the ramp response ``g`` over ``dt``, where
    its polynomial part drops out: ``h_j = Re(R p^j)`` with ``p = exp(s dt)``,
    ``s = -zeta w + i w_d``, ``R = C (p - 1)^2 / (p dt)`` and ``C`` the complex
    amplitude of the exponential part of ``g``.  ``p - 1`` is formed without
    cancellation (an ``expm1`` of ``s dt``) and ``h_0`` from a Taylor series when
    ``w dt < 0.1``: the filter keeps full precision down to ``w dt = 1e-7`` and below,
    where the direct form ``[b, a]`` loses ``eps / (w dt)^2`` (its poles crowd at ``z = 1``).
    """
    w = 2 * np.pi * freq
    wd = w * np.sqrt(1.0 - zeta * zeta)
    s = -zeta * w + 1j * wd
    c_z = -2.0 * zeta / w**3 - 1j * (1.0 - 2.0 * zeta * zeta) / (w * w * wd)  # A - i B of _ramp_response
    c = c_z * _kind_factor(kind, s, w, zeta)
    a_, b_ = -zeta * w * dt, wd * dt
    pm1 = np.expm1(a_) * np.cos(b_) - 2.0 * np.sin(0.5 * b_) ** 2 + 1j * np.exp(a_) * np.sin(b_)
    p = 1.0 + pm1
    r = c * pm1 * pm1 / (p * dt)
    small = w * dt < _SERIES_WDT
    g1 = np.empty_like(w)
    if small.any():
        g1[small] = _ramp_at_one_step_series(kind, w[small], zeta, dt)
    if (~small).any():
        g1[~small] = _ramp_response(kind, np.array([dt]), w[~small], zeta)[:, 0]
    return g1 / dt - r.real, r, p


def _oscillators(freq: Any) -> np.ndarray:
    f = as_freq(freq, "freq")
    if np.any(f == 0):
        raise FrequencyGridError("freq: the SRS oscillators' natural frequencies must be > 0 Hz, got 0 Hz")
    return f


def srs_filters(freq: Any, dt: float, Q: float = 10.0, kind: str = "absacc") -> tuple[np.ndarray, np.ndarray]:
    """Ramp-invariant recursive filters of the SRS oscillators.

    For the ramp response ``g(t)`` of an oscillator (its response to ``u = t``), the
    response to a piecewise-linear input sampled at ``dt`` is the discrete convolution
    with ``h_j = (g((j+1) dt) - 2 g(j dt) + g((j-1) dt)) / dt`` (the second difference
    of the ramp response: a "hat" between samples is three ramps).  The poles give
    ``a = [1, -2 E cos(w_d dt), E^2]`` with ``E = exp(-zeta w dt)``, and the numerator
    is the start of ``a * h``: ``b = [h0, h1 + a1 h0, h2 + a1 h1 + a2 h0]``
    (Smallwood's ramp-invariant simulation, derived for every response kind).

    Returns
    -------
    b, a : ndarray (n_freq, 3)
        Numerator and denominator coefficients per natural frequency, for
        :func:`scipy.signal.lfilter`.
    """
    f = _oscillators(freq)
    step = _dt(dt)
    zeta = _zeta(Q)
    if kind not in SRS_KINDS:
        raise InputTypeError(f"kind: expected one of {SRS_KINDS}, got {kind!r}")
    w = 2 * np.pi * f
    g = _ramp_response(kind, step * np.arange(1.0, 4.0), w, zeta)  # g(T), g(2T), g(3T); g(0) = 0
    h0 = g[:, 0] / step
    h1 = (g[:, 1] - 2 * g[:, 0]) / step
    h2 = (g[:, 2] - 2 * g[:, 1] + g[:, 0]) / step
    e = np.exp(-zeta * w * step)
    a1 = -2 * e * np.cos(w * np.sqrt(1 - zeta * zeta) * step)
    a2 = e * e
    b = np.column_stack([h0, h1 + a1 * h0, h2 + a1 * h1 + a2 * h0])
    a = np.column_stack([np.ones_like(a1), a1, a2])
    return b, a


def _zeta(Q: Any) -> float:
    q = float(as_array(Q, "Q", ndim=0))
    if not q > 0.5:
        raise PhysicsError(f"Q: the amplification factor must be > 0.5 (under-damped oscillators), got {q:g}")
    return 1.0 / (2.0 * q)


def _upsample_linear(x: np.ndarray, factor: int) -> np.ndarray:
    """Linear interpolation of (n, ch) samples onto a grid ``factor`` times finer."""
    n = x.shape[0]
    if n < 2:
        return x
    k = np.arange((n - 1) * factor + 1)
    i0 = np.minimum(k // factor, n - 2)
    frac = (k - i0 * factor)[:, None] / factor
    return x[i0] * (1.0 - frac) + x[i0 + 1] * frac


def srs(
    signal: Any,
    dt: float,
    freq: Any,
    Q: float = 10.0,
    kind: str = "absacc",
    *,
    peak: str = "abs",
    ppc: float | None = 10.0,
    resample: str = "linear",
    convention: str = "dynmass",
) -> np.ndarray:
    """Shock response spectrum by the ramp-invariant (Smallwood) recursive filter.

    Parameters
    ----------
    signal : array_like (n_t,) or (n_t, n_ch)
        Base acceleration, time first (zero initial state before the first sample).
    dt : float
        Sample interval in s.
    freq : array_like (n_freq,)
        Natural frequencies of the oscillators in Hz (> 0, increasing, below Nyquist).
    Q : float
        Amplification factor ``1 / (2 zeta)`` (> 0.5).
    kind : {"absacc", "relacc", "relvel", "reldisp", "pvelo", "pacc"}
        Absolute acceleration, relative acceleration / velocity / displacement
        (``z = x - x_base``), pseudo velocity ``w z``, pseudo acceleration ``w^2 z``.
    peak : {"abs", "pos", "neg"}
        Maximax ``max |y|``, ``max(y)`` or ``-min(y)``, over the record (see
        ``convention``).
    convention : {"dynmass", "pyyeti"}
        How ``"pos"`` and ``"neg"`` are reported.  ``"dynmass"`` (default): signed,
        ``max(y)`` and ``-min(y)`` -- a response that never goes positive has a negative
        ``"pos"`` peak.  ``"pyyeti"``: absolute, ``|max(y)|`` and ``|min(y)|``, as
        ``pyyeti.srs.srs(..., peak="pos" / "neg")``.  The two agree whenever the
        response crosses zero (``max(y) >= 0 >= min(y)``, e.g. a zero-mean record), not
        on a record with a large mean.  ``"abs"`` is the same in both.
    ppc : float or None
        Minimum points per cycle at the highest natural frequency: below it the
        signal is up-sampled by an integer factor so that the response peak between
        the original samples is resolved; ``None`` never resamples.
    resample : {"linear", "polyphase"}
        How to up-sample.  ``"linear"`` (default) interpolates linearly: exactly the
        piecewise-linear input that the ramp-invariant filter simulates, so the
        response at the original samples is unchanged and a step gains no overshoot.
        ``"polyphase"`` (:func:`scipy.signal.resample_poly`) is band-limited
        interpolation, right for steady sines close to Nyquist, but it rings (Gibbs,
        about 13 % on a step) on shock-like records.

    Returns
    -------
    ndarray (n_freq,) or (n_freq, n_ch)
        Peak responses, frequency first.

    Notes
    -----
    Each oscillator is the ramp-invariant filter of :func:`srs_filters` written in
    pole-residue form -- compiled, all oscillators and channels in one pass keeping only
    the running extremes, with the ``fast`` extra (numba); else one complex first-order
    :func:`scipy.signal.lfilter` call per natural frequency for all channels at once (a
    loop over frequencies, none over samples) -- and keeps full precision for ``omega dt`` down to 1e-7 and below,
    where the direct form ``[b, a]`` loses ``eps / (omega dt)^2``.  Residual (free) response
    after the record is not included: append zeros to the record for it.

    Examples
    --------
    >>> import numpy as np, dynmass as dm
    >>> x = np.zeros(4000); x[0] = 1.0 / 1e-4           # unit velocity change
    >>> float(dm.srs(x, 1e-4, [5.0], Q=50, kind="pvelo")[0]) > 0.9
    True
    """
    sig = as_array(signal, "signal", ndim=(1, 2))
    step = _dt(dt)
    f = _oscillators(freq)
    if kind not in SRS_KINDS:
        raise InputTypeError(f"kind: expected one of {SRS_KINDS}, got {kind!r}")
    if peak not in _PEAKS:
        raise InputTypeError(f"peak: expected one of {_PEAKS}, got {peak!r}")
    if convention not in ("dynmass", "pyyeti"):
        raise InputTypeError(f"convention: expected 'dynmass' or 'pyyeti', got {convention!r}")
    nyq = 0.5 / step
    if f[-1] >= nyq:
        raise FrequencyGridError(
            f"freq: the highest natural frequency {f[-1]:g} Hz is at or above the Nyquist frequency "
            f"{nyq:g} Hz of dt = {step:g} s"
        )
    one_d = sig.ndim == 1
    x = sig[:, None] if one_d else sig
    if ppc is not None:
        if not float(ppc) > 2:
            raise PhysicsError(f"ppc: points per cycle must be > 2, got {ppc}")
        factor_f = float(np.ceil(float(ppc) * f[-1] * step))
        check_allocation(8.0 * factor_f * x.shape[0] * x.shape[1], f"ppc: the signal resampled {factor_f:g} times")
        factor = int(factor_f)
        if resample not in ("linear", "polyphase"):
            raise InputTypeError(f"resample: expected 'linear' or 'polyphase', got {resample!r}")
        if factor > 1:
            x = _upsample_linear(x, factor) if resample == "linear" else scipy.signal.resample_poly(x, factor, 1, axis=0)
            step /= factor
    hi, lo = _srs_extremes(x, *_modal_filter(f, step, _zeta(Q), kind))
    finite = (np.isfinite(hi) & np.isfinite(lo)).all(axis=1)
    if not finite.all():
        k = int(np.flatnonzero(~finite)[0])
        raise PhysicsError(
            f"signal: the response of the {f[k]:g} Hz oscillator overflows the floating-point range "
            f"(|signal| up to {float(np.max(np.abs(x))):.3g}); scale the record (e.g. to g or km/s^2) and the result back"
        )
    if peak == "abs":
        out = np.maximum(hi, -lo)
    elif convention == "pyyeti":
        out = np.abs(hi if peak == "pos" else lo)
    else:
        out = hi if peak == "pos" else -lo
    return out[:, 0] if one_d else out


def _srs_extremes(x: np.ndarray, d: np.ndarray, r: np.ndarray, p: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Maximum and minimum over the record of each oscillator's response, (n_freq, n_ch) each.

    Compiled (:mod:`dynmass._signal_jit`, one pass, no work arrays) with the ``fast``
    extra; else one complex first-order :func:`scipy.signal.lfilter` per natural
    frequency, all channels and samples at once.
    """
    hi = np.empty((d.size, x.shape[1]))
    lo = np.empty_like(hi)
    fused = _signal_jit.kernel()
    if fused is not None:
        fused(np.ascontiguousarray(x, dtype=float), d, r.real.copy(), r.imag.copy(), p.real.copy(), p.imag.copy(), hi, lo)
        return hi, lo
    for k in range(d.size):
        v = scipy.signal.lfilter([1.0], [1.0, -p[k]], x, axis=0)
        y = d[k] * x + (r[k] * v).real
        hi[k], lo[k] = y.max(axis=0), y.min(axis=0)
    return hi, lo
