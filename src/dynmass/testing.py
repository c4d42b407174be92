"""Assertions for tests of frequency response data (like :mod:`numpy.testing`, for FRFs).

:func:`assert_frf_close` compares two frequency-first arrays, or two FRF containers
(:class:`~dynmass.DynamicMass`, :class:`~dynmass.Accelerance`, ...), line by line: at
each frequency line ``k`` the error is measured against the largest entry of the line,

    max_ij |A[k, i, j] - D[k, i, j]|  <=  atol + rtol * max_ij |D[k, i, j]|,

because an FRF spans decades across frequency (and across entries at a resonance), and
a matrix computed in double precision is accurate to round-off of its *largest* entry,
not of each entry.  ``per_line=False`` uses the largest entry of the whole array instead.
On failure the message names the worst line, its frequency, the worst entry and the
number of lines out of tolerance.

Examples
--------
>>> import numpy as np
>>> import dynmass as dm
>>> from dynmass.testing import assert_frf_close
>>> freq = np.linspace(1.0, 100.0, 50)
>>> m = dm.RigidBody(500.0, cg=(0, 0, 0.25), inertia=[20.0, 20.0, 30.0]).dynamic_mass(freq)
>>> assert_frf_close(m, m * (1 + 1e-12), rtol=1e-10)
>>> try:
...     assert_frf_close(m, m * 1.01, rtol=1e-3)
... except AssertionError as err:
...     print(str(err).splitlines()[0])
FRFs differ on 50 of 50 lines (rtol=0.001, atol=0, per line): worst at line 0 (f = 1 Hz)
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from .errors import PhysicsError

__all__ = ["assert_frf_close"]


def _unpack(x: Any, name: str) -> tuple[np.ndarray, np.ndarray | None, Any, Any]:
    """``(data, freq or None, out, inp)`` of an FRF container or an array."""
    if hasattr(x, "freq") and hasattr(x, "data"):
        return np.asarray(x.data), np.asarray(x.freq), getattr(x, "out", None), getattr(x, "inp", None)
    a = np.asarray(x)
    if a.ndim == 0:
        raise PhysicsError(f"{name}: expected a frequency-first array or an FRF, got a scalar")
    return a, None, None, None


def _check_tolerances(rtol: Any, atol: Any) -> tuple[float, float]:
    tols = []
    for v, name in ((rtol, "rtol"), (atol, "atol")):
        t = float(v)
        if not math.isfinite(t) or t < 0:
            raise PhysicsError(f"{name}: expected a finite value >= 0, got {v!r}")
        tols.append(t)
    return tols[0], tols[1]


def _check_alike(a: np.ndarray, d: np.ndarray, fa: Any, fd: Any, labels: tuple[Any, ...]) -> None:
    if a.shape != d.shape:
        raise AssertionError(f"FRFs differ in shape: actual {a.shape}, desired {d.shape}")
    if fa is not None and fd is not None and not np.allclose(fa, fd, rtol=1e-12, atol=0):
        raise AssertionError("FRFs are on different frequency grids (evaluate both on the same freq)")
    for what, la, ld in (("out", labels[0], labels[2]), ("inp", labels[1], labels[3])):
        if la is not None and ld is not None and list(la) != list(ld):
            raise AssertionError(f"FRFs differ in their {what} DOFs: actual {list(la)}, desired {list(ld)}")


def assert_frf_close(actual: Any, desired: Any, rtol: float, per_line: bool = True, atol: float = 0.0,
                     equal_nan: bool = True) -> None:
    """Assert that two frequency responses agree, line by line, relative to each line's largest entry.

    Passes when, at every frequency line ``k`` (axis 0),

        max |actual[k] - desired[k]|  <=  atol + rtol * S_k,

    with ``S_k = max |desired[k]|`` (``per_line=True``) or ``S_k = max |desired|`` over
    all lines (``per_line=False``).  A NaN in either that is not a NaN in both fails
(any NaN fails with ``equal_nan=False``).

    Parameters
    ----------
    actual, desired : FRF or array_like
        :class:`~dynmass.frf.FRF` containers (then the frequency grids and the DOF
        labels must agree too) or frequency-first arrays ``(n_freq, ...)``.
    rtol : float
        Relative tolerance (no default: choose it from the arithmetic of the test).
    per_line : bool
        Scale by each line's largest entry (default) or by the array's.
    atol : float
        Absolute tolerance, in the units of the data.
    equal_nan : bool
        Whether a NaN at the same place in both counts as equal (default); False for
        results that must be finite (a simulation that blew up on both paths fails).

    Raises
    ------
    AssertionError
        When they differ: the message names the worst line, its frequency (for FRF
        containers), the worst entry and the count of lines out of tolerance.

    Examples
    --------
    >>> import numpy as np
    >>> assert_frf_close(np.array([1.0, 1e6]), np.array([1.0, 1e6 + 1e-4]), rtol=1e-9)
    >>> assert_frf_close(np.array([1.0, 1e6]), np.array([1.001, 1e6]), rtol=1e-9, per_line=False)
    """
    rtol_, atol_ = _check_tolerances(rtol, atol)
    a, fa, oa, ia = _unpack(actual, "actual")
    d, fd, od, id_ = _unpack(desired, "desired")
    _check_alike(a, d, fa, fd, (oa, ia, od, id_))
    n = a.shape[0]
    diff = np.abs(a - d).reshape(n, -1)
    if equal_nan:
        diff[np.isnan(a).reshape(n, -1) & np.isnan(d).reshape(n, -1)] = 0.0
    diff[np.isnan(diff)] = np.inf
    mag = np.nan_to_num(np.abs(d), nan=0.0).reshape(n, -1)
    if not mag.shape[1]:
        return
    scale = mag.max(axis=1) if per_line else np.full(n, mag.max())
    err = diff.max(axis=1)
    allowed = atol_ + rtol_ * scale
    bad = err > allowed
    if not bad.any():
        return
    with np.errstate(invalid="ignore", divide="ignore"):  # inf / inf for a NaN entry (made inf below)
        excess = np.where(bad, err / np.where(allowed > 0, allowed, np.inf), -1.0)
    excess[bad & ~(excess >= 0)] = np.inf  # the NaN of inf / inf: out of tolerance
    excess[bad & (allowed == 0)] = np.inf
    k = int(np.argmax(excess))
    flat = int(np.argmax(diff[k]))
    entry = np.unravel_index(flat, a.shape[1:]) if a.ndim > 1 else ()
    where = f"line {k}" + (f" (f = {fd[k]:g} Hz)" if fd is not None else "")
    if oa is not None and ia is not None and len(entry) == 2:
        ent = f"out {oa[entry[0]]}, inp {ia[entry[1]]}"
    else:
        ent = f"index {tuple(int(i) for i in entry)}"
    rel = err[k] / scale[k] if scale[k] > 0 else math.inf
    raise AssertionError(
        f"FRFs differ on {int(bad.sum())} of {n} lines (rtol={rtol_:g}, atol={atol_:g}, "
        f"{'per line' if per_line else 'whole array'}): worst at {where}\n"
        f"  worst entry {ent}: actual {a[k].reshape(-1)[flat]!r}, desired {d[k].reshape(-1)[flat]!r}\n"
        f"  max |actual - desired| = {err[k]:.3e}, allowed {allowed[k]:.3e} (relative error {rel:.3e})")
