"""Compiled modal recurrence: the exact hold discretisation stepped sample by sample (numba).

The optional ``fast`` extra.  Per mode, with the constants of
:func:`dynmass.flight.modal_time._discretise` (``Phi``, ``G0``, ``G1``: the same
discretisation as the block method, so both agree to round-off)::

    [q; v]_{k+1} = Phi [q; v]_k + G0 p_k + G1 p_{k+1}        a_k = p_k - b v_k - k q_k

about 16 flops per mode and sample, against ``~6 (block + 3)`` in the block GEMMs.  The
arrays are time-major, ``(n_cases, n_t, n_modes)`` C-contiguous: the inner loop runs
over the modes (contiguous, vectorised), the state of all modes stays in two short
vectors, and the outputs are already in the layout the recovery GEMM reads
(``y = (ATM a^T)^T``, no transpose copy).  One core, no threads.
"""

from __future__ import annotations

from typing import Any

import numpy as np

# compiled with error_model="numpy" (see _lazyjit: a change of the jit flags must touch this file,
# numba's on-disk cache is keyed on it)
from .._lazyjit import LazyJit

__all__ = ["available", "recurrence"]

#: the compiled :func:`_recur` (numba, on first use), or None
_JIT = LazyJit(globals(), "_recur")


def available() -> bool:
    """True when numba is installed (the ``fast`` extra); compiles the loop on first use."""
    return _JIT.available()


def _kernel() -> Any:
    return _JIT()


def _recur(p, x0, coef, d, v, a):  # type: ignore[no-untyped-def]
    """``d, v, a`` (c, n_t, m) of forces ``p`` (c, n_t, m) from states ``x0`` (c, m, 2).

    ``coef`` (10, m): ``Phi_00, Phi_01, Phi_10, Phi_11, G0_0, G0_1, G1_0, G1_1, b, k``.
    """
    n_c, n_t, n_m = p.shape
    f00, f01, f10, f11 = coef[0], coef[1], coef[2], coef[3]
    g00, g01, g10, g11 = coef[4], coef[5], coef[6], coef[7]
    bb, kk = coef[8], coef[9]
    q = np.empty(n_m)
    w = np.empty(n_m)
    for c in range(n_c):
        for j in range(n_m):
            q[j] = x0[c, j, 0]
            w[j] = x0[c, j, 1]
        for t in range(n_t):
            pt = p[c, t]
            pn = p[c, min(t + 1, n_t - 1)]  # the last step's update is not used
            dt_, vt, at = d[c, t], v[c, t], a[c, t]
            for j in range(n_m):  # one pass: the outputs of sample t and the state of t + 1
                qj, wj, pj, pk = q[j], w[j], pt[j], pn[j]
                dt_[j] = qj
                vt[j] = wj
                at[j] = pj - bb[j] * wj - kk[j] * qj
                q[j] = f00[j] * qj + f01[j] * wj + g00[j] * pj + g10[j] * pk
                w[j] = f10[j] * qj + f11[j] * wj + g01[j] * pj + g11[j] * pk


def recurrence(p: np.ndarray, x0: np.ndarray, coef: np.ndarray,
               out: tuple[np.ndarray, ...] | None = None) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The compiled recurrence: ``d, v, a`` (c, n_t, m) C-contiguous for ``p`` (c, n_t, m).

    ``x_{k+1} = Phi x_k + G0 p_k + G1 p_{k+1}``, ``a_k = p_k - b v_k - k q_k`` per mode;
    ``coef`` as :func:`coefficients`.  Needs numba (:func:`available`).  ``out``: three
    arrays to write into, used when they are C-contiguous float arrays of ``p``'s shape.

    Examples
    --------
    >>> import numpy as np
    >>> from dynmass.flight.modal_time import _discretise
    >>> if available():
    ...     phi, g0, g1 = _discretise(np.zeros(1), np.zeros(1), 0.1, 1)
    ...     d, v, a = recurrence(np.ones((1, 11, 1)), np.zeros((1, 1, 2)), coefficients(phi, g0, g1, [0.0], [0.0]))
    ...     print(round(float(d[0, -1, 0]), 12))        # rigid mode, unit force: t^2 / 2 at t = 1 s
    ... else:
    ...     print(0.5)
    0.5
    """
    kern = _kernel()
    if kern is None:  # pragma: no cover - guarded by the callers
        raise RuntimeError("numba is not installed")
    p = np.ascontiguousarray(p, dtype=float)
    if out is not None and all(x.shape == p.shape and x.dtype == p.dtype and x.flags.c_contiguous
                               and x.flags.writeable for x in out):
        d, v, a = out
    else:
        d, v, a = np.empty_like(p), np.empty_like(p), np.empty_like(p)
    kern(p, np.ascontiguousarray(x0, dtype=float), np.ascontiguousarray(coef, dtype=float), d, v, a)
    return d, v, a


def coefficients(phi: np.ndarray, g0: np.ndarray, g1: np.ndarray, b: Any, k: Any) -> np.ndarray:
    """The recurrence's constants ``(10, m)`` from ``Phi`` (m, 2, 2), ``G0, G1`` (m, 2), ``b, k`` (m,).

    Examples
    --------
    >>> import numpy as np
    >>> coefficients(np.eye(2)[None], np.zeros((1, 2)), np.zeros((1, 2)), [0.0], [4.0])[:, 0].tolist()
    [1.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 4.0]
    """
    return np.ascontiguousarray(np.stack([phi[:, 0, 0], phi[:, 0, 1], phi[:, 1, 0], phi[:, 1, 1],
                                          g0[:, 0], g0[:, 1], g1[:, 0], g1[:, 1],
                                          np.asarray(b, float), np.asarray(k, float)]))
