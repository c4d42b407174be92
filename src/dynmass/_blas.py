"""BLAS thread control: :func:`single_blas_thread` and :func:`worker_count` (low layer, no dynmass imports).

OpenBLAS's thread count is process-wide: limiting it to one thread also holds for
the Python threads of a pool running LAPACK calls concurrently (LAPACK releases the
GIL), so each call does the same arithmetic whatever the pool size.
"""

from __future__ import annotations

import contextlib
import ctypes
import os
import re
from collections.abc import Iterator
from typing import Any

__all__ = ["single_blas_thread", "worker_count"]

_BLAS_SYMBOLS = (
    ("scipy_openblas_set_num_threads64_", "scipy_openblas_get_num_threads64_"),
    ("scipy_openblas_set_num_threads", "scipy_openblas_get_num_threads"),
    ("openblas_set_num_threads", "openblas_get_num_threads"),
)
_blas_handles: list[tuple[Any, Any]] | None = None


def _openblas_handles() -> list[tuple[Any, Any]]:
    """(set, get) thread-count functions of the OpenBLAS libraries loaded in this process."""
    global _blas_handles
    if _blas_handles is not None:
        return _blas_handles
    found: list[tuple[Any, Any]] = []
    try:
        with open("/proc/self/maps") as fh:
            paths = sorted({m.group(1) for line in fh if (m := re.search(r"(/\S*openblas\S*\.so\S*)", line))})
        for path in paths:
            lib = ctypes.CDLL(path)
            for set_name, get_name in _BLAS_SYMBOLS:
                if hasattr(lib, set_name) and hasattr(lib, get_name):
                    fset, fget = getattr(lib, set_name), getattr(lib, get_name)
                    fset.argtypes, fset.restype, fget.restype = [ctypes.c_int], None, ctypes.c_int
                    found.append((fset, fget))
                    break
    except (OSError, AttributeError):  # pragma: no cover - not Linux / not OpenBLAS
        found = []
    _blas_handles = found
    return found


@contextlib.contextmanager
def single_blas_thread() -> Iterator[None]:
    """Run the block with one BLAS thread (small matrices: threads only cost time).

    Uses ``threadpoolctl`` when installed, else the OpenBLAS libraries loaded by numpy
    and scipy directly; a no-op when neither is available.  Use it around a real-time
    loop of :meth:`~dynmass.timedomain.Rig.advance` too.

    Examples
    --------
    >>> import numpy as np
    >>> from dynmass.timedomain import single_blas_thread
    >>> with single_blas_thread():
    ...     float((2.0 * np.eye(3) @ np.ones(3)).sum())
    6.0
    """
    try:
        from threadpoolctl import threadpool_limits
    except ImportError:
        threadpool_limits = None
    if threadpool_limits is not None:  # pragma: no cover - optional dependency
        with threadpool_limits(1, user_api="blas"):
            yield
        return
    handles = _openblas_handles()
    saved = [fget() for _, fget in handles]
    for fset, _ in handles:
        fset(1)
    try:
        yield
    finally:
        for (fset, _), n in zip(handles, saved):
            fset(max(1, int(n)))


def worker_count(workers: int | None, tasks: int) -> int:
    """Threads for ``tasks`` independent LAPACK calls: ``workers``, or the CPUs this process may use.

    ``None`` means ``len(os.sched_getaffinity(0))`` (``os.cpu_count()`` where that is
    not available); never more than ``tasks``, at least 1.

    Examples
    --------
    >>> worker_count(1, 60), worker_count(8, 3), worker_count(None, 1)
    (1, 3, 1)
    """
    if workers is None:
        try:
            workers = len(os.sched_getaffinity(0))
        except AttributeError:  # pragma: no cover - not Linux
            workers = os.cpu_count() or 1
    return max(1, min(int(workers), int(tasks)))
