"""Compiled SRS oscillators (private; the optional ``fast`` extra, numba).

:func:`srs_extremes` runs the pole-residue recursion of :func:`dynmass.signal.srs`,
``v_j = x_j + p v_(j-1)``, ``y_j = d x_j + Re(R v_j)``, for every oscillator and channel
in one pass over the record, keeping only the running maximum and minimum of ``y`` -- no
``(n_t, n_ch)`` complex work array per frequency.  The complex products are written out
in the order :func:`scipy.signal.lfilter` and numpy do them (``(p_r v_r - p_i v_i) + x``,
``d x + (R_r v_r - R_i v_i)``), so the peaks agree with the lfilter path to the last bits
(``tests/test_signal.py``).  A NaN response (an overflowed state) fails both comparisons, so it
is flagged per channel and gives NaN extremes; ``srs`` refuses non-finite extremes from
either path.  Without numba, :func:`kernel` returns None and ``srs`` runs
one ``lfilter`` per natural frequency.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from ._lazyjit import LazyJit

#: set False to use the lfilter path even with numba installed (tests compare the two)
ENABLED = True


def _srs_extremes(x: np.ndarray, d: np.ndarray, r_re: np.ndarray, r_im: np.ndarray, p_re: np.ndarray,
                  p_im: np.ndarray, y_max: np.ndarray, y_min: np.ndarray) -> None:
    """``y_max[k, c]``, ``y_min[k, c]``: extremes of oscillator ``k``'s response to channel ``c`` of ``x``."""
    n_t, n_c = x.shape
    vr = np.empty(n_c)
    vi = np.empty(n_c)
    hi = np.empty(n_c)
    lo = np.empty(n_c)
    bad = np.empty(n_c, np.bool_)
    for k in range(d.size):
        pr, pi, rr, ri, dk = p_re[k], p_im[k], r_re[k], r_im[k], d[k]
        vr[:] = 0.0
        vi[:] = 0.0
        hi[:] = -np.inf
        lo[:] = np.inf
        bad[:] = False
        for t in range(n_t):
            for c in range(n_c):  # the channels' recursions side by side (independent chains)
                xt = x[t, c]
                nr = (pr * vr[c] - pi * vi[c]) + xt
                ni = pr * vi[c] + pi * vr[c]
                vr[c] = nr
                vi[c] = ni
                y = dk * xt + (rr * nr - ri * ni)
                if y > hi[c]:
                    hi[c] = y
                if y < lo[c]:
                    lo[c] = y
                if y != y:  # NaN (an overflowed state): no comparison keeps it
                    bad[c] = True
        for c in range(n_c):
            if bad[c]:
                hi[c] = np.nan
                lo[c] = np.nan
        y_max[k] = hi
        y_min[k] = lo


#: the compiled :func:`_srs_extremes` (numba, on first use), or None
_JIT = LazyJit(globals(), "_srs_extremes")


def kernel() -> Any:
    """The compiled :func:`_srs_extremes`, or None without numba (or when :data:`ENABLED` is False)."""
    return _JIT() if ENABLED else None
