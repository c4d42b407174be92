"""Compile a module's kernel with numba on first use (private; the optional ``fast`` extra).

One mechanism for every compiled kernel (the closed loop, the CLA recurrence, the
modal-sum admittances): :class:`LazyJit` imports numba only when the kernel is first
asked for, compiles with ``cache=True, nogil=True, error_model="numpy"`` (no fastmath: the
compiled code does the numpy path's IEEE operations; numpy's error model also lets a
division be vectorised -- Python's checks every divisor for zero, a branch per element
that kept the admittance pass scalar and 5x slower).  numba's on-disk cache is keyed on
the kernel's source file (its bytecode, mtime and size), not on these flags: a change
of the flags here must also touch every kernel module, or stale caches keep the old ones, and gives None when numba is not installed, so
the caller runs its numpy path.
"""

from __future__ import annotations

from typing import Any


class LazyJit:
    """The compiled ``entry`` of a module (its callees compiled first, in place), or None.

    Parameters
    ----------
    namespace : dict
        The module's ``globals()``: ``entry`` and ``callees`` are looked up there, and the
        compiled callees replace them so that the compiled entry calls compiled code.
    entry : str
        Name of the function to compile.
    callees : sequence of str
        Functions ``entry`` calls, in the order to compile them (callees first).

    Attributes
    ----------
    tried : bool
        Whether numba was looked for (set it with ``compiled = None`` to act as without numba).
    compiled : callable or None

    Examples
    --------
    >>> import numpy as np
    >>> from dynmass.models import _jit                   # the modal-sum admittances
    >>> kern = _jit._JIT()                                 # compiled, or None without numba
    >>> g = np.empty((2, 1))                               # 1 / (a - i b) = (a + i b) / 13, a = 3, b = 2
    >>> w, w2, wn2, c = np.array([2.0]), np.array([4.0]), np.array([1.0]), np.array([1.0])
    >>> kern is None or (kern(w, w2, wn2, c, g, 1) is None and bool(np.allclose(g[:, 0], [3 / 13, 2 / 13])))
    True
    """

    def __init__(self, namespace: dict[str, Any], entry: str, callees: tuple[str, ...] = ()) -> None:
        self._namespace, self._entry, self._callees = namespace, entry, callees
        self.tried = False
        self.compiled: Any = None

    def __call__(self) -> Any:
        """The compiled entry (compiling it on the first call), or None without numba."""
        if not self.tried:
            self.tried = True
            try:
                import numba
            except ImportError:
                self.compiled = None
            else:
                jit = numba.njit(cache=True, nogil=True, error_model="numpy")
                for name in self._callees:
                    self._namespace[name] = jit(self._namespace[name])
                self.compiled = jit(self._namespace[self._entry])
        return self.compiled

    def available(self) -> bool:
        """True when numba is installed; compiles on first use."""
        return self() is not None
