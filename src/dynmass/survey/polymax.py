"""Poly-reference least-squares complex frequency-domain (pLSCF, "PolyMAX") poles.

Right matrix-fraction model of the FRF rows of every output ``o`` (Peeters, Van der
Auweraer, Guillaume, Leuridan, Shock Vib. 11, 2004):

``H_o(w) = B_o(z) A(z)^-1``,  ``A(z) = sum_j alpha_j z^j``,  ``B_o(z) = sum_j beta_oj z^j``,
``z = exp(i w dt)``,  ``dt = 1 / (2 f_max)``.

The linearised equation error ``B_o - H_o A`` gives, per output, the normal-equation
blocks ``R = Re(X^H X)``, ``S_o = Re(X^H Y_o)``, ``T_o = Re(Y_o^H Y_o)``.  Eliminating the
numerator coefficients leaves the reduced normal equations
``M = sum_o (T_o - S_o^T R^-1 S_o)``, solved for ``alpha`` with ``alpha_p = I``; the poles
are the eigenvalues ``z_r`` of the block companion matrix, ``lambda_r = ln(z_r) / dt``,
and the participation factors its eigenvectors.

All blocks are Toeplitz in the polynomial index (``conj(z^j) z^l`` depends on ``l - j``
only), so they are built from ``2 p + 1`` lag sums computed by two real matrix products
over the lines (``Re`` only; the negative lags from the same products); the sum over outputs of ``T_o`` is formed before that.  No loop over lines or
outputs; the reduced matrices of all orders come from one triangular solve, one
batched product and a cumulative sum (nested Cholesky factors); one small dense
solve and one eigenvalue problem (eigenvalues only) per order; the participation
factors of the in-band poles are the null vectors of ``A(z_r)^T`` (one batched SVD).

The orders are independent once their reduced matrices exist: their eigenvalue
problems (most of the cost) run on a small thread pool (LAPACK releases the GIL), the
largest first, each with one BLAS thread -- the same LAPACK calls on the same
matrices as a serial loop, so the poles do not depend on the number of workers.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
import scipy.linalg

from .._validate import check_allocation
from ..errors import PhysicsError, SingularSystemError
from ._tasks import Runner, matmul_task, serial, tasks

__all__ = ["PoleSet", "plscf"]

@dataclass
class PoleSet:
    """The physical poles of one model order.

    ``lam`` (n,) continuous-time poles (``Im > 0``, ``Re < 0``), ``freq`` (Hz, undamped
    natural frequency ``|lam| / 2 pi``), ``zeta`` (``-Re lam / |lam|``) and ``L`` (n, n_in)
    participation factors (unit norm).
    """

    order: int
    lam: np.ndarray
    freq: np.ndarray
    zeta: np.ndarray
    L: np.ndarray


def _toeplitz_blocks(lag: np.ndarray, p: int) -> np.ndarray:
    """Block Toeplitz ``B[j, l] = lag[l - j + p]``: lag (2p + 1, ...) -> (p + 1, p + 1, ...)."""
    j = np.arange(p + 1)
    return lag[j[None, :] - j[:, None] + p]


def _real_lag_products(c: np.ndarray, s: np.ndarray, x: np.ndarray, run: Runner = serial) -> np.ndarray:
    """``Re(exp(i w dt d) x)`` summed over the lines for ``d = -p..p`` from the ``d >= 0`` halves.

    ``c, s`` (p + 1, n_f): cos and sin of ``w dt d``; ``x`` complex (n_f, k).  With
    ``Re(e^{+-i phi} x) = cos phi Re x -+ sin phi Im x`` two real GEMMs give all lags
    (two tasks of ``run``).
    """
    re, im = run(matmul_task, [(c, x.real), (s, x.imag)])
    return _lags(re, im)


def _lags(re: np.ndarray, im: np.ndarray) -> np.ndarray:
    """Lags ``-p..-1`` then ``0..p`` from ``re = c @ Re x`` and ``im = s @ Im x``."""
    return np.concatenate([(re + im)[:0:-1], re - im])


def _call(fn: Callable[[], np.ndarray]) -> np.ndarray:
    return fn()


def _normal_equations(omega_dt: np.ndarray, h: np.ndarray, p: int,
                      run: Runner = serial) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Lag sums of R, S_o and sum_o T_o up to order p (weighted FRFs ``h`` (n_f, n_out, n_in))."""
    n_f, n_out, n_in = h.shape
    phase = np.arange(p + 1)[:, None] * omega_dt[None, :]
    c, sn = run(_call, [lambda: np.cos(phase), lambda: np.sin(phase)])
    r = np.concatenate([c.sum(axis=1)[:0:-1], c.sum(axis=1)])  # (2p+1,)
    x = h.reshape(n_f, n_out * n_in)
    # the two lag GEMMs of S and the batched (n_f, n_in, n_in) GEMM of sum_o h^H h: three tasks
    re, im, hh = run(_call, [lambda: c @ x.real, lambda: sn @ x.imag, lambda: np.matmul(h.transpose(0, 2, 1).conj(), h)])
    s = -_lags(re, im).reshape(2 * p + 1, n_out, n_in)
    t = _real_lag_products(c, sn, hh.reshape(n_f, n_in * n_in)).reshape(2 * p + 1, n_in, n_in)
    return r, s, t


def _reduced_matrices(r: np.ndarray, s: np.ndarray, t: np.ndarray, pmax: int,
                      run: Runner = serial) -> tuple[np.ndarray, np.ndarray]:
    """``T`` and the cumulative ``G`` giving ``M_p = sum_o T_o - S_o^T R^-1 S_o`` of every order (:func:`_reduced`).

    The order-``p`` blocks are the leading blocks of the order-``pmax`` ones, and the
    Cholesky factor of ``R`` is nested too, so ``U = chol(R)^-1 [S_1 ... S_n_out]`` is
    computed once: ``sum_o S_o^T R_p^-1 S_o`` is the leading block of
    ``sum_{j <= p} G_j``, ``G_j = sum_o U[j, o]^T U[j, o]`` (one batched BLAS product and
    a cumulative sum for all orders).  The triangular solve (two halves of the outputs)
    and the batched product (two halves of ``j``) are two tasks each of ``run``: a fixed
    split, the same arithmetic for any number of workers.
    """
    n_out, n_in = s.shape[1:]
    n = (pmax + 1) * n_in
    check_allocation(8.0 * (pmax + 1) * n * (n + 2 * n_out), f"orders: the pLSCF normal equations up to order {pmax}",
                     "use lower orders or fewer references")
    rr = _toeplitz_blocks(r, pmax)  # (P+1, P+1)
    ss = _toeplitz_blocks(s, pmax)  # (P+1, P+1, n_out, n_in): S_o[j, (l, m)]
    tt = _toeplitz_blocks(t, pmax)  # (P+1, P+1, n_in, n_in): T[(j, m), (l, n)]
    s_rows = ss.transpose(0, 2, 1, 3).reshape(pmax + 1, n_out * n)  # rows j, columns (o, l, m)
    t_mat = tt.transpose(0, 2, 1, 3).reshape(n, n)
    chol, half = np.linalg.cholesky(rr), (n_out // 2) * n

    def solve(cols: slice) -> np.ndarray:
        return scipy.linalg.solve_triangular(chol, s_rows[:, cols], lower=True, check_finite=False)

    u = np.concatenate(run(solve, [slice(0, half), slice(half, None)]), axis=1).reshape(pmax + 1, n_out, n)
    mid = (pmax + 2) // 2
    g = np.concatenate(run(matmul_task, [(u[j].transpose(0, 2, 1), u[j]) for j in (slice(0, mid), slice(mid, None))]))
    # g (P+1, n, n): G_j = U_j^T U_j, batched GEMMs over the outputs
    for j in range(1, pmax + 1):  # cumulative sum in place (np.cumsum along axis 0 is slow here)
        g[j] += g[j - 1]
    return t_mat, g


def _reduced(t_mat: np.ndarray, g: np.ndarray, p: int, n_in: int) -> np.ndarray:
    """``M_p``: the leading ``(p + 1) n_in`` block of ``T - G_p`` (symmetrised)."""
    k = (p + 1) * n_in
    m = t_mat[:k, :k] - g[p, :k, :k]
    return 0.5 * (m + m.T)


def _order_poles(t_mat: np.ndarray, g: np.ndarray, p: int, n_in: int, dt: float, fmin: float, fmax: float) -> PoleSet:
    """The poles of order ``p`` (one task of the pool)."""
    return _poles(_reduced(t_mat, g, p, n_in), p, n_in, dt, fmin, fmax)


def _poles(m: np.ndarray, p: int, n_in: int, dt: float, fmin: float, fmax: float) -> PoleSet:
    """Denominator with ``alpha_p = I``, companion eigenvalues, physical poles in the band."""
    k = p * n_in
    try:
        alpha = -np.linalg.solve(m[:k, :k], m[:k, k:])  # (p n_in, n_in): alpha_0 .. alpha_{p-1} stacked
    except np.linalg.LinAlgError:
        raise SingularSystemError(f"orders: the pLSCF normal equations of order {p} are singular (too few lines or outputs for this order)") from None
    # A(z)^T L = 0 (L: participation factors, left null vectors of A): with the state
    # [L; z L; ...; z^(p-1) L] the last block row of the companion C is
    # z^p L = -sum_j alpha_j^T z^j L.  Its eigenvalues are those of the similar
    # J C^T J (J: reversal): alpha in the first block column (reversed), the identity
    # blocks above the diagonal -- the form LAPACK's Hessenberg QR is fastest on here.
    ct = np.zeros((k, k))
    ct[n_in:, : k - n_in] = np.eye(k - n_in)
    ct[:, k - n_in :] = -alpha  # C^T
    z = scipy.linalg.eigvals(ct[::-1, ::-1].copy(), overwrite_a=True, check_finite=False)  # no eigenvectors: only in-band poles need L
    with np.errstate(divide="ignore", invalid="ignore"):
        lam = np.log(z) / dt
    wn = np.abs(lam)
    ok = np.isfinite(lam) & (lam.imag > 0) & (lam.real < 0) & (wn >= 2 * np.pi * fmin) & (wn <= 2 * np.pi * fmax)
    lam, z = lam[ok], z[ok]
    order = np.argsort(np.abs(lam))
    lam, z = lam[order], z[order]
    return PoleSet(p, lam, np.abs(lam) / (2 * np.pi), -lam.real / np.abs(lam), _participation(alpha, z, p, n_in))


def _participation(alpha: np.ndarray, z: np.ndarray, p: int, n_in: int) -> np.ndarray:
    """Unit participation vectors ``L_r``: the null vectors of ``A(z_r)^T = z_r^p I + sum_j alpha_j^T z_r^j``.

    The first block of the companion eigenvector; one batched SVD of the (n_in, n_in)
    matrices of all poles (the right singular vector of the smallest singular value).
    """
    if z.size == 0:
        return np.zeros((0, n_in), complex)
    powers = z[:, None] ** np.arange(p)[None, :]  # (n, p)
    a = (powers @ alpha.reshape(p, n_in * n_in)).reshape(-1, n_in, n_in)  # sum_j z^j alpha_j: one GEMM
    a_t = a.transpose(0, 2, 1) + (z**p)[:, None, None] * np.eye(n_in)
    vh = np.linalg.svd(a_t)[2]
    v = vh[:, -1, :].conj()
    return v / np.linalg.norm(v, axis=1, keepdims=True)


def plscf(freq: np.ndarray, h: np.ndarray, orders: list[int], fmin: float, fmax: float,
          workers: int | None = None) -> list[PoleSet]:
    """pLSCF poles of the FRFs ``h`` (n_f, n_out, n_in) on the lines ``freq`` for each model order.

    Each output is weighted by the inverse of its RMS over the lines (all outputs count
    alike; outputs below 1e-3 of the largest RMS are weighted like it).  Poles are kept when stable (``Re lambda < 0``) with ``fmin <= f_n <= fmax``.
    ``workers``: threads for the orders' eigenvalue problems (``None``: the CPUs
    available, see :mod:`dynmass.survey._tasks`; 1: a serial loop).
    """
    if freq.size < 2 or fmax <= 0:
        raise PhysicsError(f"band: expected at least 2 lines in the band, got {freq.size}")
    rms = np.sqrt(np.mean(h.real**2 + h.imag**2, axis=(0, 2)))
    if np.any(rms == 0):
        raise PhysicsError(f"frf: output {int(np.argmax(rms == 0))} is zero on every line of the band")
    hw = h * (1.0 / np.maximum(rms, 1e-3 * rms.max()))[None, :, None]
    dt = 1.0 / (2.0 * float(freq.max()))
    omega_dt = 2 * np.pi * freq * dt
    pmax = max(orders)
    n_in = h.shape[2]
    # one BLAS thread per call and fixed splits: the same arithmetic for any pool size
    with tasks(workers, len(orders)) as (run, pool):
        r, s, t = _normal_equations(omega_dt, hw, pmax, run)
        t_mat, g = _reduced_matrices(r, s, t, pmax, run)
        if pool is None:
            return [_order_poles(t_mat, g, p, n_in, dt, fmin, fmax) for p in orders]
        jobs = {i: pool.submit(_order_poles, t_mat, g, orders[i], n_in, dt, fmin, fmax)  # largest first: balanced
                for i in sorted(range(len(orders)), key=lambda i: -orders[i])}
        return [jobs[i].result() for i in range(len(orders))]  # an error: the lowest order's, as in the loop
