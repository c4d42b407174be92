"""Least-squares frequency-domain (LSFD) mode shapes with lower and upper residuals.

With the poles ``lambda_r`` and participation factors ``L_r`` known (pLSCF), the FRF
of output ``o`` is linear in the mode shapes ``psi_or`` and the residuals:

``H_oi(s) = sum_r [psi_or L_ri s^q / (s - lambda_r) + conj(psi_or L_ri) s^q / (s - conj(lambda_r))]
+ LR_oi s^q / s^2 + UR_oi s^q``,  ``s = i w``,

``q = 2`` for accelerance, 1 for mobility, 0 for receptance.  The residual terms are
the modes below (``LR``: mass-like) and above (``UR``: stiffness-like) the band.  The
residue of mode ``r`` is the rank-one matrix ``R_r = psi_r L_r^T`` (poly-reference LSFD:
repeated roots with independent participation vectors separate).  Real and imaginary
parts are stacked so that the conjugate pairs are enforced; the design matrix is the
same for every output, hence one least-squares solve with ``n_out`` right-hand sides.
"""

from __future__ import annotations

import numpy as np
import scipy.linalg

from .._validate import check_allocation

__all__ = ["lsfd"]

#: exponent of s in the FRF of each quantity (H = s^q x receptance)
POWER = {"receptance": 0, "mobility": 1, "accelerance": 2}


def _design(freq: np.ndarray, lam: np.ndarray, L: np.ndarray, q: int, residuals: tuple[str, ...]) -> np.ndarray:
    """Complex design matrix (n_f, n_in, 2 N + n_res n_in) of the real unknowns."""
    s = 2j * np.pi * freq
    sq = s**q
    n_in = L.shape[1]
    p = sq[:, None] / (s[:, None] - lam[None, :])  # (n_f, N)
    c = sq[:, None] / (s[:, None] - lam[None, :].conj())
    pl = p[:, None, :] * L.T[None, :, :]  # (n_f, n_in, N)
    cl = c[:, None, :] * L.T.conj()[None, :, :]
    cols = [pl + cl, 1j * (pl - cl)]
    eye = np.eye(n_in)[None]
    if "lower" in residuals:
        cols.append((sq / (s * s))[:, None, None] * eye)
    if "upper" in residuals:
        cols.append(sq[:, None, None] * eye)
    return np.concatenate(cols, axis=2)


def lsfd(
    freq: np.ndarray, h: np.ndarray, lam: np.ndarray, L: np.ndarray, quantity: str, residuals: tuple[str, ...]
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Mode shapes ``psi`` (n_out, N) and residuals ``LR``, ``UR`` (n_out, n_in) of ``h`` (n_f, n_out, n_in).

    A residual not asked for is returned as zeros.
    """
    n_f, n_out, n_in = h.shape
    n = lam.size
    check_allocation(16.0 * n_f * n_in * (2 * n + 2 * n_in + n_out), "frf: the LSFD design matrix", "use a narrower band")
    g = _design(freq, lam, L, POWER[quantity], residuals)  # (n_f, n_in, n_col)
    a = np.concatenate([g.real.reshape(n_f * n_in, -1), g.imag.reshape(n_f * n_in, -1)])
    rhs = h.transpose(0, 2, 1).reshape(n_f * n_in, n_out)
    b = np.concatenate([rhs.real, rhs.imag])
    scale = np.linalg.norm(a, axis=0)
    scale[scale == 0] = 1.0
    q_mat, r_mat = np.linalg.qr(a / scale)  # one thin QR of the shared design, then one GEMM for all outputs
    x = scipy.linalg.solve_triangular(r_mat, q_mat.T @ b, check_finite=False) / scale[:, None]  # (n_col, n_out)
    psi = (x[:n] + 1j * x[n : 2 * n]).T
    k = 2 * n
    lr = np.zeros((n_out, n_in))
    ur = np.zeros((n_out, n_in))
    if "lower" in residuals:
        lr = x[k : k + n_in].T
        k += n_in
    if "upper" in residuals:
        ur = x[k : k + n_in].T
    return psi, lr, ur


def synthesize(
    freq: np.ndarray, lam: np.ndarray, L: np.ndarray, psi: np.ndarray, lr: np.ndarray, ur: np.ndarray, quantity: str
) -> np.ndarray:
    """The modal model's FRF (n_f, n_out, n_in) on ``freq``."""
    s = 2j * np.pi * freq
    sq = s**POWER[quantity]
    p = sq[:, None] / (s[:, None] - lam[None, :])
    c = sq[:, None] / (s[:, None] - lam[None, :].conj())
    h = np.einsum("kr,or,ri->koi", p, psi, L) + np.einsum("kr,or,ri->koi", c, psi.conj(), L.conj())
    return h + (sq / (s * s))[:, None, None] * lr[None] + sq[:, None, None] * ur[None]
