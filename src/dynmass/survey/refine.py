"""Nonlinear refinement of the selected poles (output error, variable projection).

The pLSCF poles come from a linearised (equation-error) problem; with noisy FRFs the
poles of heavily damped modes are biased.  Each selected pole (one per cluster of
repeated roots) is refined by minimising the output error of the modal model on the
lines around it,

``min_lambda_r || h_r - G_r(lambda_r) G_r(lambda_r)^+ h_r ||^2``,

where ``G_r`` holds ``s^q / (s - lambda_r)`` and its conjugate (a free residue per FRF,
the same two columns for every output and reference: the residues are eliminated by
the least-squares solve -- variable projection, Golub & Pereyra), and ``h_r`` is the
FRF minus the other modes and the residual terms of a global free-residue fit with
the current poles.  A few Jacobi sweeps (refine every pole, refit globally).

The objective is evaluated as ``1 - tr((G^T G)^-1 (G^T h_r)(G^T h_r)^T) / ||h_r||^2``
(the energy the one-pole model leaves uncaptured: one (2, k) product per evaluation,
no residual vector) and minimised over ``lambda_r / w_n`` by a damped Newton method
with finite-difference derivatives (about 30 evaluations per pole); a candidate is
kept only if it lowers the objective.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

__all__ = ["refine_poles"]


def _columns(s: np.ndarray, q: int, lam: np.ndarray, residuals: bool = True) -> np.ndarray:
    """Real-stacked design (2 n_f, 2 N [+ 2]) of free-residue modes [plus lower/upper residuals]."""
    sq = s**q
    p = sq[:, None] / (s[:, None] - lam[None, :])
    c = sq[:, None] / (s[:, None] - lam[None, :].conj())
    cols = [p + c, 1j * (p - c)]
    if residuals:
        cols += [(sq / (s * s))[:, None], sq[:, None]]
    g = np.concatenate(cols, axis=1)
    return np.concatenate([g.real, g.imag])


def _solve(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    scale = np.linalg.norm(a, axis=0)
    scale[scale == 0] = 1.0
    q, r = np.linalg.qr(a / scale)
    return np.linalg.solve(r, q.T @ b) / scale[:, None]


def _uncaptured(s: np.ndarray, sq: np.ndarray, lam: np.ndarray, b: np.ndarray, bb: float) -> np.ndarray:
    """``||b - G G^+ b||^2 / ||b||^2`` of the one-pole design ``G`` (2 columns) of each candidate pole ``lam`` (n,).

    ``1 - tr((G^T G)^-1 K) / ||b||^2`` with ``K = (G^T b)(G^T b)^T`` (2 x 2): the
    designs of all candidates side by side, one GEMM ``(2 n, 2 n_f) x (2 n_f, k)``.

    Examples
    --------
    >>> import numpy as np
    >>> s = 2j * np.pi * np.linspace(9.0, 11.0, 50)
    >>> h = s**2 / (s - (-0.6 + 62.8j)) + s**2 / (s - (-0.6 - 62.8j))
    >>> b = np.concatenate([h.real, h.imag])[:, None]
    >>> float(_uncaptured(s, s**2, np.array([-0.6 + 62.8j]), b, float(np.sum(b * b)))[0]) < 1e-12
    True
    """
    p = sq[:, None] / (s[:, None] - lam[None, :])  # (n_f, n)
    c = sq[:, None] / (s[:, None] - lam[None, :].conj())
    g = np.stack([p + c, 1j * (p - c)], axis=2).reshape(s.size, -1)  # columns (candidate, 2)
    a = np.concatenate([g.real, g.imag])  # (2 n_f, 2 n)
    t = (a.T @ b).reshape(lam.size, 2, -1)  # one GEMM for every candidate
    a3 = a.reshape(a.shape[0], lam.size, 2)
    g11, g12, g22 = (np.einsum("kn,kn->n", a3[..., i], a3[..., j]) for i, j in ((0, 0), (0, 1), (1, 1)))
    k11, k12, k22 = (np.einsum("nm,nm->n", t[:, i], t[:, j]) for i, j in ((0, 0), (0, 1), (1, 1)))
    det = g11 * g22 - g12 * g12
    ok = det > 0
    val = 1.0 - (g22 * k11 - 2.0 * g12 * k12 + g11 * k22) / (np.where(ok, det, 1.0) * bb)  # tr(G^-1 K), G and K 2 x 2
    return np.where(ok, val, 1.0)


def _newton_2d(cost: Callable[[np.ndarray], np.ndarray], x0: np.ndarray, scale: float,
               iters: int = 20) -> tuple[np.ndarray, float, float]:
    """Damped Newton minimisation of a smooth ``cost`` of 2 variables (finite-difference gradient and Hessian).

    ``cost`` maps candidate points (n, 2) to their costs (n,).  Steps of ``h = 1e-3
    scale``; the Hessian is made positive definite (|eigenvalues|), a step is halved
    until the cost decreases and capped at ``scale``.  Per iteration one call for the 5
    difference points and one for the full step (one more for all the halvings if it
    fails); quadratic convergence near the minimum.  Returns ``x``, ``cost(x)`` and
    ``cost(x0)``.

    Examples
    --------
    >>> import numpy as np
    >>> x, f, f0 = _newton_2d(lambda x: np.sum((x - [1.0, 2.0]) ** 2, axis=1), np.zeros(2), 1.0)
    >>> np.round(x, 6).tolist(), f < 1e-12 < f0
    ([1.0, 2.0], True)
    """
    x = x0.astype(float)
    f = f0 = float(cost(x[None])[0])
    h = 1e-3 * scale
    fd = np.array([[h, 0.0], [-h, 0.0], [0.0, h], [0.0, -h], [h, h]])
    halvings = 0.5 ** np.arange(1, 10)  # t = 1/2 .. 1/512 (> 1e-3)
    for _ in range(iters):
        f1p, f1m, f2p, f2m, f12 = cost(x + fd)
        g = np.array([f1p - f1m, f2p - f2m]) / (2 * h)
        hess = np.array([[f1p - 2 * f + f1m, f12 - f1p - f2p + f], [f12 - f1p - f2p + f, f2p - 2 * f + f2m]]) / h**2
        w, v = np.linalg.eigh(hess)
        w = np.maximum(np.abs(w), 1e-8 * max(float(np.abs(w).max()), 1e-300))
        step = -(v @ ((v.T @ g) / w))
        norm = float(np.linalg.norm(step))
        if norm > scale:
            step *= scale / norm
        t, f_new = 1.0, float(cost((x + step)[None])[0])
        if not f_new < f:
            f_half = cost(x + halvings[:, None] * step)
            better = np.flatnonzero(f_half < f)
            if better.size == 0:
                break
            t, f_new = float(halvings[better[0]]), float(f_half[better[0]])
        x, f = x + t * step, f_new
        if t * norm < 1e-10 * scale:
            break
    return x, f, f0


def refine_poles(freq: np.ndarray, h: np.ndarray, lam: np.ndarray, q: int, sweeps: int = 2) -> np.ndarray:
    """Refined poles (same order as ``lam``) of the FRFs ``h`` (n_f, n_out, n_in)."""
    lam = lam.astype(complex).copy()
    s_all = 2j * np.pi * freq
    flat = h.reshape(freq.size, -1)
    rms = np.sqrt(np.mean(flat.real**2 + flat.imag**2, axis=0))
    # each FRF weighted by its RMS; structurally zero ones (symmetry) are not blown up
    flat = flat * (1.0 / np.maximum(rms, 1e-3 * rms.max()))
    b_all = np.concatenate([flat.real, flat.imag])
    n = lam.size
    for _ in range(sweeps):
        a_all = _columns(s_all, q, lam)
        coef = _solve(a_all, b_all)
        new_lam = lam.copy()
        for r in range(n):
            wn, zeta = abs(lam[r]), -lam[r].real / abs(lam[r])
            near = np.abs(freq - wn / (2 * np.pi)) <= max(3.0 * zeta * wn, 0.02 * wn) / (2 * np.pi)
            if near.sum() < 8:
                continue
            rows = np.concatenate([near, near])
            mine = np.zeros(a_all.shape[1], bool)
            mine[[r, n + r]] = True
            b = b_all[rows] - a_all[rows][:, ~mine] @ coef[~mine]  # the other modes and residuals removed
            s = s_all[near]
            bb = float(np.sum(b * b))

            def cost(x: np.ndarray, s: np.ndarray = s, sq: np.ndarray = s**q, b: np.ndarray = b, wn: float = wn,
                     bb: float = bb) -> np.ndarray:
                return _uncaptured(s, sq, (x[:, 0] + 1j * x[:, 1]) * wn, b, bb)

            x0 = np.array([lam[r].real, lam[r].imag]) / wn
            x, f, f0 = _newton_2d(cost, x0, zeta)
            cand = complex(x[0], x[1]) * wn
            if cand.real < 0 < cand.imag and abs(abs(cand) - wn) < 0.05 * wn and f <= f0:
                new_lam[r] = cand
        lam = new_lam
    return lam
