"""The modal sum shared by every modal model (private).

One formula, one place: the modal admittance ``Y_n(w)`` of Eq. A9 (equal to
``1 / Z_n(w)`` of Eq. 9) and the sum ``sum_n Y_n(w) l_n r_n^T`` done as one real GEMM
over all frequency lines, in chunks that keep memory bounded.
"""

from __future__ import annotations

import numpy as np

from ..errors import SingularSystemError
from . import _jit

#: bytes allowed for one chunk of (n_f, N) complex work arrays
CHUNK_BYTES = 64 * 2**20
#: bytes for one chunk of admittances in the GEMM path (cache-sized)
CACHE_BYTES = 4 * 2**20
#: bytes for one pass of the admittances (four (n_sub, N) buffers: L2-sized)
BLOCK_BYTES = 2**20
#: bytes of stacked real and imaginary admittances per GEMM of the modal sum (a block that
#: stays in the shared cache between the admittance pass and the GEMM: 256 lines of 1500
#: modes; 16 MiB blocks made the 1500-mode dynamic mass 1.5x slower)
GEMM_BYTES = 6 * 2**20
#: above this size the (N, n_l*n_r) outer-product table is not formed
TABLE_BYTES = 256 * 2**20


def _admittance_parts(w: np.ndarray, fn: np.ndarray, zeta: np.ndarray, mu: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Real and imaginary parts of Y_n for angular frequencies ``w`` (n,), in real arithmetic."""
    wn = 2 * np.pi * fn[None, :]
    wc = w[:, None]
    w2 = wc * wc
    dr = w2 - wn * wn
    di = (-2.0 * zeta[None, :] * wn) * wc
    mag = dr * dr
    mag += di * di
    mag *= mu[None, :]
    with np.errstate(divide="ignore", invalid="ignore"):
        sc = w2 / mag
        yr = dr * sc
        yi = di
        yi *= -sc
    rigid = fn == 0
    if rigid.any():
        yr[:, rigid] = 1.0 / mu[rigid]
        yi[:, rigid] = 0.0
    return yr, yi


def _check_finite(yr: np.ndarray, freq: np.ndarray, fn: np.ndarray) -> None:
    if not np.isfinite(yr).all():
        k, n = np.argwhere(~np.isfinite(yr))[0]
        raise SingularSystemError(
            f"freq: line {freq[k]:g} Hz is exactly the natural frequency of undamped mode {n} "
            f"({fn[n]:g} Hz, zeta = 0); the response is infinite there -- add damping or move the line"
        )


def modal_admittance(freq: np.ndarray, fn: np.ndarray, zeta: np.ndarray, mu: np.ndarray) -> np.ndarray:
    """``Y_n(w) = w^2 / (mu_n (w^2 - w_n^2 - 2 i zeta_n w w_n))`` (Eq. A9), shape (n_f, N).

    Rigid modes (``fn == 0``) give ``1 / mu_n`` (Eq. 34).  At ``w = 0`` elastic terms
    are 0.  An undamped mode evaluated exactly at its natural frequency raises.
    Under ``exp(-i w t)`` Fourier convention (SPEC section 1).
    """
    yr, yi = _admittance_parts(2 * np.pi * freq, fn, zeta, mu)
    _check_finite(yr, freq, fn)
    y = np.empty(yr.shape, np.complex128)
    y.real, y.imag = yr, yi
    return y


def chunk_rows(n_f: int, per_row_bytes: int, budget: int | None = None) -> int:
    """Lines per chunk so that a chunk's work array stays within ``budget`` bytes."""
    budget = CHUNK_BYTES if budget is None else budget
    return max(1, min(n_f, budget // max(per_row_bytes, 1)))


def _check_undamped(w2: np.ndarray, wn2: np.ndarray, c: np.ndarray, freq: np.ndarray, fn: np.ndarray) -> None:
    """Refuse a line exactly at the natural frequency of an undamped elastic mode (Y infinite)."""
    und = np.flatnonzero((c == 0) & (fn > 0))
    if und.size:
        hit = w2[:, None] - wn2[None, und] == 0
        if hit.any():
            k, j = np.argwhere(hit)[0]
            yr = np.zeros((1, fn.size))
            yr[0, und[j]] = np.nan
            _check_finite(yr, freq[k : k + 1], fn)


def _unit_parts(w: np.ndarray, w2: np.ndarray, wn2: np.ndarray, c: np.ndarray, a: np.ndarray, b: np.ndarray,
                m: np.ndarray, t: np.ndarray) -> None:
    """``a <- a / (a^2 + b^2)``, ``b <- b / (a^2 + b^2)`` with ``a = w^2 - w_n^2``, ``b = 2 zeta w_n w``.

    In place, eight passes over ``(k, N)`` buffers (cache-sized); ``(a + i b) / (a^2 + b^2)
    = 1 / (a - i b)`` is ``Y_n mu_n / w^2`` of Eq. A9.
    """
    np.subtract(w2[:, None], wn2[None, :], out=a)
    np.multiply(w[:, None], c[None, :], out=b)
    np.multiply(a, a, out=m)
    np.multiply(b, b, out=t)
    m += t
    np.divide(1.0, m, out=m)
    a *= m
    b *= m


def _table_sum(freq: np.ndarray, fn: np.ndarray, zeta: np.ndarray, table: np.ndarray, flat: np.ndarray) -> None:
    """``flat[k] = sum_n mu_n Y_n(w_k) table[n]`` for a real ``table`` (N, p), into complex ``flat`` (n_f, p).

    ``mu_n Y_n = w^2 / (w^2 - w_n^2 - 2 i zeta_n w w_n)``; the caller folds ``1 / mu_n``
    into the table.  The line factor ``w^2`` is applied after the product (to ``p``
    columns instead of ``N``), rigid modes (``mu_n Y_n = 1``, Eq. 34) are one constant row, and
    real and imaginary parts of a block of lines are stacked into one real GEMM
    ``(2 n_block, N) @ (N, p)`` over cache-sized blocks.
    """
    w = 2 * np.pi * freq
    w2 = w * w
    wn = 2 * np.pi * fn
    wn2, c = wn * wn, 2.0 * zeta * wn
    _check_undamped(w2, wn2, c, freq, fn)
    rigid = fn == 0
    const = table[rigid].sum(axis=0)
    el = ~rigid
    wn2, c = wn2[el], c[el]
    tab = table[el] if rigid.any() else table
    n_f, n_e = freq.size, wn2.size
    step = chunk_rows(n_f, 16 * max(n_e, 1), GEMM_BYTES)  # lines per GEMM: few BLAS calls
    sub = chunk_rows(step, 8 * 4 * max(n_e, 1), BLOCK_BYTES)  # lines per admittance pass: in cache
    fused = _jit.kernel() if n_e else None  # the compiled one-pass admittances (fast extra), same bits
    g = np.empty((2 * step, n_e))
    m, t = (np.empty((0, n_e)), np.empty((0, n_e))) if fused is not None else (np.empty((sub, n_e)), np.empty((sub, n_e)))
    for s in range(0, n_f, step):
        k = min(step, n_f - s)
        sl = slice(s, s + k)
        if n_e:
            gk = g[: 2 * k]
            if fused is not None:
                fused(w[sl], w2[sl], wn2, c, gk, k)
            else:
                for j in range(0, k, sub):
                    q = min(sub, k - j)
                    _unit_parts(w[s + j : s + j + q], w2[s + j : s + j + q], wn2, c, gk[j : j + q],
                                gk[k + j : k + j + q], m[:q], t[:q])
            r = gk @ tab
            r *= np.tile(w2[sl], 2)[:, None]
            flat[sl].real = r[:k] + const
            flat[sl].imag = r[k:]
        else:
            flat[sl] = const
    if not np.isfinite(flat).all():
        raise SingularSystemError("modal data: the modal sum is not finite; check fn, zeta and gen_mass for NaN or inf")


def modal_sum(
    freq: np.ndarray, fn: np.ndarray, zeta: np.ndarray, mu: np.ndarray, left: np.ndarray, right: np.ndarray
) -> np.ndarray:
    """``out[k] = sum_n Y_n(w_k) left[:, n] right[:, n]^T`` for all lines ``k``.

    ``Y_n`` is :func:`modal_admittance`; ``left`` (n_l, N) and ``right`` (n_r, N) are
    real.  When the outer-product table ``(N, n_l n_r)`` is small (only its
    ``n (n + 1) / 2`` distinct columns when ``left == right``) the sum is one stacked
    real GEMM per cache-sized block of lines (:func:`_table_sum`: ``w^2`` applied after the
    product, ``1 / mu_n`` folded into the table), else a batched complex product.
    """
    n_f, n_modes = freq.size, fn.size
    n_l, n_r = left.shape[0], right.shape[0]
    out = np.empty((n_f, n_l, n_r), np.complex128)
    if n_modes == 0:
        out[:] = 0
        return out
    if n_modes * n_l * n_r * 8 <= TABLE_BYTES:
        if n_l == n_r and (left is right or np.array_equal(left, right)):  # symmetric: n (n + 1) / 2 columns
            iu, ju = np.triu_indices(n_l)
            tri = np.empty((n_f, iu.size), np.complex128)
            table = left.T[:, iu]
            table *= (left.T / mu[:, None])[:, ju]
            _table_sum(freq, fn, zeta, table, tri)
            out[:, iu, ju] = tri
            out[:, ju, iu] = tri
            return out
        table = (left.T[:, :, None] * (right.T / mu[:, None])[:, None, :]).reshape(n_modes, n_l * n_r)
        _table_sum(freq, fn, zeta, table, out.reshape(n_f, n_l * n_r))
        return out
    w = 2 * np.pi * freq
    step = chunk_rows(n_f, 16 * n_l * n_modes)
    for s in range(0, n_f, step):
        sl = slice(s, s + step)
        yr, yi = _admittance_parts(w[sl], fn, zeta, mu)
        _check_finite(yr, freq[sl], fn)
        y = yr + 1j * yi
        out[sl] = (left[None, :, :] * y[:, None, :]) @ right.T
    return out
