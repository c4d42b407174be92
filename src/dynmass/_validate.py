"""Input checks shared by every public entry point (private).

Each helper takes the argument's *name* so that the message tells the user which
argument was wrong, what was expected and what came.
"""

from __future__ import annotations

import os
from typing import Any

import numpy as np

from .errors import (
    AllocationError,
    FrequencyGridError,
    InputTypeError,
    PhysicsError,
    ShapeError,
    SingularSystemError,
)


def _describe(x: Any) -> str:
    if isinstance(x, np.ndarray):
        return f"array of shape {x.shape} and dtype {x.dtype}"
    return f"{type(x).__name__} {x!r}"[:120]


def as_array(
    x: Any,
    name: str,
    *,
    ndim: int | tuple[int, ...] | None = None,
    shape: tuple[int | None, ...] | None = None,
    complex_ok: bool = False,
    allow_empty: bool = False,
) -> np.ndarray:
    """Convert ``x`` to a finite float (or complex) array and check its shape."""
    if isinstance(x, (str, bytes)) or x is None:
        raise InputTypeError(f"{name}: expected a numeric array, got {_describe(x)}")
    try:
        arr = np.asarray(x)
    except Exception as err:  # ragged lists and the like
        raise InputTypeError(f"{name}: expected a numeric array, got {_describe(x)} ({err})") from None
    if arr.dtype == object or not (
        np.issubdtype(arr.dtype, np.number) or np.issubdtype(arr.dtype, np.bool_)
    ):
        raise InputTypeError(f"{name}: expected a numeric array, got dtype {arr.dtype}")
    if np.iscomplexobj(arr):
        if not complex_ok:
            if np.any(arr.imag != 0):
                raise InputTypeError(f"{name}: expected real values, got complex {_describe(arr)}")
            arr = arr.real
        arr = arr.astype(np.complex128, copy=False)
    else:
        arr = arr.astype(np.float64, copy=False)
    if ndim is not None:
        ndims = (ndim,) if isinstance(ndim, int) else ndim
        if arr.ndim not in ndims:
            want = " or ".join(f"{d}-D" for d in ndims)
            raise ShapeError(f"{name}: expected a {want} array, got shape {arr.shape}")
    if shape is not None:
        if arr.ndim != len(shape) or any(s is not None and s != a for s, a in zip(shape, arr.shape)):
            want = "(" + ", ".join("*" if s is None else str(s) for s in shape) + ")"
            raise ShapeError(f"{name}: expected shape {want}, got {arr.shape}")
    if arr.size == 0 and not allow_empty:
        raise ShapeError(f"{name}: expected a non-empty array, got shape {arr.shape}")
    if not np.all(np.isfinite(arr)):
        bad = np.argwhere(~np.isfinite(arr))[0]
        raise PhysicsError(f"{name}: contains NaN or inf (first at index {tuple(int(i) for i in bad)})")
    return arr


def as_freq(f: Any, name: str = "freq", *, allow_zero: bool = True) -> np.ndarray:
    """A 1-D strictly increasing, finite, non-negative frequency grid in Hz."""
    arr = np.atleast_1d(as_array(f, name, ndim=(0, 1)))
    if np.any(arr < 0):
        raise FrequencyGridError(f"{name}: frequencies must be >= 0 Hz, got min {arr.min():g}")
    if not allow_zero and np.any(arr == 0):
        raise FrequencyGridError(
            f"{name}: 0 Hz is not defined for this model (K/w^2 is infinite); start above 0"
        )
    if arr.size > 1:
        check_increasing(arr, f"{name}:")
    return arr


def check_increasing(f: np.ndarray, what: str) -> None:
    """Refuse a 1-D frequency array (Hz) that is not strictly increasing, naming the first offending pair.

    ``what`` starts the message: ``"freq:"`` gives ``"freq: must be strictly increasing, ..."``.
    """
    d = np.diff(f)
    if np.any(d <= 0):
        i = int(np.argmax(d <= 0))
        raise FrequencyGridError(
            f"{what} must be strictly increasing, got {f[i]:g} Hz followed by {f[i + 1]:g} Hz at index {i + 1}"
        )


def check_symmetric(a: np.ndarray, name: str, rtol: float = 1e-8) -> None:
    scale = max(float(np.max(np.abs(a))), np.finfo(float).tiny)
    asym = float(np.max(np.abs(a - a.T)))
    if asym > rtol * scale:
        i, j = np.unravel_index(np.argmax(np.abs(a - a.T)), a.shape)
        raise PhysicsError(
            f"{name}: must be symmetric, but {name}[{i},{j}]={a[i, j]:g} and "
            f"{name}[{j},{i}]={a[j, i]:g} (relative asymmetry {asym / scale:.2e})"
        )


def check_posdef(a: np.ndarray, name: str, *, null_ok: bool = False) -> None:
    """Symmetric positive definite (Cholesky); with ``null_ok`` also a round-off null direction.

    Definiteness is judged relative to the largest eigenvalue: a symmetric eigen-solver
    returns each eigenvalue of an ``n x n`` matrix to about ``n eps lambda_max`` (its
    backward error), so with ``null_ok`` a smallest eigenvalue ``>= -n eps lambda_max``
    is round-off around a null direction (a massless direction of a Nastran-reduced
    boundary mass, e.g. ``-1.4e-16 lambda_max``) and is accepted; anything more
    negative is refused.
    """
    check_symmetric(a, name)
    sym = 0.5 * (a + a.T)
    try:
        np.linalg.cholesky(sym)
        return
    except np.linalg.LinAlgError:
        pass
    w = np.linalg.eigvalsh(sym)
    top = max(float(np.abs(w).max()), np.finfo(float).tiny)
    tol = sym.shape[0] * np.finfo(float).eps * top
    if null_ok and w[0] >= -tol and w[-1] > 0:
        return
    rel = f" ({w[0] / top:.2g} of the largest |eigenvalue|)" if w[-1] > 0 else ""
    raise PhysicsError(
        f"{name}: must be positive definite{' (to round-off, -n eps lambda_max)' if null_ok else ''}, "
        f"smallest eigenvalue is {w[0]:g}{rel}"
    )


def check_possemidef(a: np.ndarray, name: str, rtol: float = 1e-9) -> None:
    """Symmetric positive semi-definite: smallest eigenvalue ``>= -rtol`` times the largest |eigenvalue|."""
    check_symmetric(a, name)
    w = np.linalg.eigvalsh(0.5 * (a + a.T))
    if w[0] < -rtol * max(float(np.abs(w).max()), 1e-300):
        raise PhysicsError(
            f"{name}: must be positive semi-definite (a stiffness or mass never gives energy back), "
            f"smallest eigenvalue is {w[0]:g}"
        )


def per_mode(x: Any, n: int, name: str, *, default: float | None = None, positive: bool = False) -> np.ndarray:
    """Broadcast a scalar or (n,) array of modal parameters; check sign."""
    if x is None:
        if default is None:
            raise InputTypeError(f"{name}: a value is required")
        x = default
    arr = as_array(x, name, ndim=(0, 1))
    if arr.ndim == 0:
        arr = np.full(n, float(arr))
    if arr.shape != (n,):
        raise ShapeError(f"{name}: expected a scalar or {n} values (one per mode), got shape {arr.shape}")
    if positive and np.any(arr <= 0):
        i = int(np.argmax(arr <= 0))
        raise PhysicsError(f"{name}: must be > 0, got {arr[i]:g} for mode {i}")
    if not positive and np.any(arr < 0):
        i = int(np.argmax(arr < 0))
        raise PhysicsError(f"{name}: must be >= 0, got {arr[i]:g} for mode {i}")
    return arr


def _rcond(a: np.ndarray) -> np.ndarray:
    """Reciprocal 2-norm condition numbers of a stack of square matrices (0 for singular)."""
    s = np.linalg.svd(a, compute_uv=False)
    with np.errstate(divide="ignore", invalid="ignore"):
        rc = s[..., -1] / s[..., 0]
    return np.where(np.isfinite(rc), rc, 0.0)


def solve_lines(
    a: np.ndarray, b: np.ndarray, freq: np.ndarray, what: str, *, rcond_min: float = 1e-14
) -> np.ndarray:
    """Solve ``a[k] x[k] = b[k]`` for every frequency line ``k`` in one batched call.

    ``a`` is (n_f, n, n), ``b`` is (n_f, n, m).  A singular (or numerically singular,
    reciprocal condition below ``rcond_min``) line raises :class:`SingularSystemError`
    naming the frequencies.  The check costs almost nothing on well-conditioned lines:
    ``|x| |a| / |b|`` is a lower bound of the condition number, and only the lines where
    it is large (or the solution is not finite) get their singular values computed.
    """
    n = a.shape[-1]
    try:
        x = np.linalg.solve(a, b)
    except np.linalg.LinAlgError:
        bad = np.array([np.linalg.matrix_rank(ak) < n for ak in a])
    else:
        def peak(v: np.ndarray) -> np.ndarray:
            return np.abs(v).reshape(v.shape[0], -1).max(axis=1)

        with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
            growth = peak(x) * peak(a) / peak(b)
        suspect = ~(growth < 0.1 / rcond_min)  # NaN/inf included
        if not suspect.any():
            return x
        bad = np.zeros(a.shape[0], bool)
        bad[suspect] = _rcond(a[suspect]) < rcond_min
        bad |= ~np.isfinite(x).reshape(x.shape[0], -1).all(axis=1)
        if not bad.any():
            return x
    lines = np.flatnonzero(bad)
    shown = ", ".join(f"{freq[i]:g}" for i in lines[:8]) + (" ..." if lines.size > 8 else "")
    raise SingularSystemError(f"{what} is singular at {lines.size} frequency line(s): {shown} Hz")


#: fraction of the physical memory one operation may ask for before it is refused
MEMORY_FRACTION = 0.5


def memory_limit() -> float:
    """Bytes one operation may allocate: :data:`MEMORY_FRACTION` of the physical memory.

    ``inf`` where the platform does not tell (no ``os.sysconf``).
    """
    try:
        phys = os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES")
    except (AttributeError, ValueError, OSError):
        return float("inf")
    return MEMORY_FRACTION * phys if phys > 0 else float("inf")


def check_allocation(nbytes: float, what: str, hint: str = "") -> None:
    """Refuse an operation that would need more than :func:`memory_limit` bytes.

    ``what`` starts with the argument(s) that make it so and says what would be
    allocated, e.g. ``"freq, out, inp: the accelerance (64 lines x 2e5 x 2e5, complex)"``;
    the message adds the GiB needed and the limit.  Raises
    :class:`~dynmass.errors.AllocationError` (a ``MemoryError`` and a ``ValueError``)
    *before* anything is allocated, instead of a bare numpy ``MemoryError`` from deep
    inside -- or the machine swapping.
    """
    limit = memory_limit()
    if nbytes > limit:
        gib = nbytes / 2**30
        raise AllocationError(
            f"{what} needs {f'{gib:,.0f}' if gib >= 10 else f'{gib:.3g}'} GiB, more than the {limit / 2**30:.3g} GiB one operation may use "
            f"({MEMORY_FRACTION:.0%} of the physical memory){'; ' + hint if hint else ''}"
        )


def count(n: Any, name: str, *, minimum: int = 1, optional: bool = True) -> int | None:
    """An integer count such as a number of modes (``None`` allowed when ``optional``).

    Integer-valued floats (``10.0``, e.g. from a parameter grid) are accepted.
    """
    if n is None and optional:
        return None
    if isinstance(n, (float, np.floating)) and float(n).is_integer():
        n = int(n)
    if isinstance(n, bool) or not isinstance(n, (int, np.integer)):
        raise InputTypeError(f"{name}: expected an integer >= {minimum}{' or None' if optional else ''}, got {n!r}")
    if n < minimum:
        raise ShapeError(f"{name}: expected an integer >= {minimum}, got {int(n)}")
    return int(n)


def truncation(fmax: Any, n_modes: Any) -> tuple[float | None, int | None]:
    """Checked ``fmax`` (Hz, >= 0, or None) and ``n_modes`` (integer >= 0, or None) of a ``truncate``."""
    f = None
    if fmax is not None:
        f = float(as_array(fmax, "fmax", ndim=0))
        if f < 0:
            raise PhysicsError(f"fmax: expected a frequency >= 0 Hz, got {f:g}")
    return f, count(n_modes, "n_modes", minimum=0)


def truncation_mask(freq: np.ndarray, fmax: Any, n_modes: Any, keep_always: np.ndarray | None = None) -> np.ndarray:
    """Modes a ``truncate(fmax, n_modes)`` keeps: ``freq <= fmax`` and among the first ``n_modes``.

    ``keep_always`` (bool per mode, e.g. the rigid modes) are kept whatever the limits;
    ``fmax`` and ``n_modes`` are checked by :func:`truncation`.

    Examples
    --------
    >>> import numpy as np
    >>> truncation_mask(np.array([0.0, 5.0, 50.0, 80.0]), 60.0, 2, np.array([True, False, False, False])).tolist()
    [True, True, False, False]
    """
    f, n = truncation(fmax, n_modes)
    keep = np.ones(freq.size, bool)
    if f is not None:
        keep &= freq <= f
    if n is not None:
        keep &= np.arange(freq.size) < n
    if keep_always is not None:
        keep |= keep_always
    return keep
