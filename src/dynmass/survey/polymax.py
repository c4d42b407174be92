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
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.linalg

from .._validate import check_allocation
from ..errors import PhysicsError, SingularSystemError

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


def _real_lag_products(c: np.ndarray, s: np.ndarray, x: np.ndarray) -> np.ndarray:
    """``Re(exp(i w dt d) x)`` summed over the lines for ``d = -p..p`` from the ``d >= 0`` halves.

    ``c, s`` (p + 1, n_f): cos and sin of ``w dt d``; ``x`` complex (n_f, k).  With
    ``Re(e^{+-i phi} x) = cos phi Re x -+ sin phi Im x`` two real GEMMs give all lags.
    """
    re, im = c @ x.real, s @ x.imag
    return np.concatenate([(re + im)[:0:-1], re - im])  # lags -p..-1 then 0..p


def _normal_equations(omega_dt: np.ndarray, h: np.ndarray, p: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Lag sums of R, S_o and sum_o T_o up to order p (weighted FRFs ``h`` (n_f, n_out, n_in))."""
    n_f, n_out, n_in = h.shape
    phase = np.arange(p + 1)[:, None] * omega_dt[None, :]
    c, sn = np.cos(phase), np.sin(phase)
    r = np.concatenate([c.sum(axis=1)[:0:-1], c.sum(axis=1)])  # (2p+1,)
    s = -_real_lag_products(c, sn, h.reshape(n_f, n_out * n_in)).reshape(2 * p + 1, n_out, n_in)
    hh = np.matmul(h.transpose(0, 2, 1).conj(), h)  # (n_f, n_in, n_in): the sum over outputs first, batched GEMM
    t = _real_lag_products(c, sn, hh.reshape(n_f, n_in * n_in)).reshape(2 * p + 1, n_in, n_in)
    return r, s, t


def _reduced_matrices(r: np.ndarray, s: np.ndarray, t: np.ndarray, pmax: int, orders: list[int]) -> list[np.ndarray]:
    """``M_p = sum_o T_o - S_o^T R^-1 S_o`` for every order ``p`` from the lag sums of order ``pmax``.

    The order-``p`` blocks are the leading blocks of the order-``pmax`` ones, and the
    Cholesky factor of ``R`` is nested too, so ``U = chol(R)^-1 [S_1 ... S_n_out]`` is
    computed once: ``sum_o S_o^T R_p^-1 S_o`` is the leading block of
    ``sum_{j <= p} G_j``, ``G_j = sum_o U[j, o]^T U[j, o]`` (one batched BLAS product and
    a cumulative sum for all orders).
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
    u = scipy.linalg.solve_triangular(np.linalg.cholesky(rr), s_rows, lower=True).reshape(pmax + 1, n_out, n)
    g = np.matmul(u.transpose(0, 2, 1), u)  # (P+1, n, n): G_j, one batched GEMM over the outputs
    for j in range(1, pmax + 1):  # cumulative sum in place (np.cumsum along axis 0 is slow here)
        g[j] += g[j - 1]
    out = []
    for p in orders:
        k = (p + 1) * n_in
        m = t_mat[:k, :k] - g[p, :k, :k]
        out.append(0.5 * (m + m.T))
    return out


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


def plscf(freq: np.ndarray, h: np.ndarray, orders: list[int], fmin: float, fmax: float) -> list[PoleSet]:
    """pLSCF poles of the FRFs ``h`` (n_f, n_out, n_in) on the lines ``freq`` for each model order.

    Each output is weighted by the inverse of its RMS over the lines (all outputs count
    alike; outputs below 1e-3 of the largest RMS are weighted like it).  Poles are kept when stable (``Re lambda < 0``) with ``fmin <= f_n <= fmax``.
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
    r, s, t = _normal_equations(omega_dt, hw, pmax)
    n_in = h.shape[2]
    return [_poles(m, p, n_in, dt, fmin, fmax) for m, p in zip(_reduced_matrices(r, s, t, pmax, orders), orders)]
