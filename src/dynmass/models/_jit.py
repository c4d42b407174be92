"""Compiled admittance pass of the modal sum (private; the optional ``fast`` extra, numba).

:func:`unit_parts` fills the stacked real and imaginary parts of ``1 / (a - i b)``,
``a = w^2 - w_n^2``, ``b = 2 zeta_n w_n w``, in one pass over the ``(lines, modes)``
block, with the operations of the numpy path in the same order (so the results are the
same to the last bit, ``tests/test_random.py``).  Without numba, :func:`kernel` returns
None and :func:`dynmass.models._kernel._table_sum` uses its numpy passes.
"""

from __future__ import annotations

from typing import Any

import numpy as np

# compiled with error_model="numpy" (see _lazyjit: a change of the jit flags must touch this file,
# numba's on-disk cache is keyed on it)
from .._lazyjit import LazyJit

#: set False to use the numpy passes even with numba installed (tests compare the two)
ENABLED = True


def _unit_parts(w: np.ndarray, w2: np.ndarray, wn2: np.ndarray, c: np.ndarray, g: np.ndarray, k: int) -> None:
    """``g[i] = a m``, ``g[k + i] = b m`` with ``m = 1 / (a^2 + b^2)`` for the lines ``i < k``."""
    n_e = wn2.size
    for i in range(k):
        wi, w2i = w[i], w2[i]
        for j in range(n_e):
            a = w2i - wn2[j]
            b = wi * c[j]
            m = 1.0 / (a * a + b * b)
            g[i, j] = a * m
            g[k + i, j] = b * m


#: the compiled :func:`_unit_parts` (numba, on first use), or None
_JIT = LazyJit(globals(), "_unit_parts")


def kernel() -> Any:
    """The compiled :func:`_unit_parts`, or None without numba (or when :data:`ENABLED` is False)."""
    return _JIT() if ENABLED else None
