"""Independent tasks of the survey fits, serially or on a small thread pool.

LAPACK and BLAS release the GIL, so the orders' eigenvalue problems, the poles of a
refinement sweep and fixed halves of the large products run concurrently.  Inside
:func:`tasks` BLAS uses one thread (process-wide), and every split is fixed (never
sized by the number of workers): the same calls on the same operands whatever the
pool size, so the results do not depend on it.
"""

from __future__ import annotations

import contextlib
from collections.abc import Callable, Iterator, Sequence
from concurrent.futures import ThreadPoolExecutor
from typing import Any

import numpy as np

from .._blas import single_blas_thread, worker_count

__all__ = ["Runner", "matmul_halves", "matmul_task", "serial", "tasks"]

#: ``run(fn, items) -> [fn(x) for x in items]``, serially or on a thread pool
Runner = Callable[[Callable[[Any], Any], Sequence[Any]], list[Any]]


def serial(fn: Callable[[Any], Any], items: Sequence[Any]) -> list[Any]:
    """The runner of one worker: ``[fn(x) for x in items]``."""
    return [fn(x) for x in items]


@contextlib.contextmanager
def tasks(workers: int | None, n_tasks: int) -> Iterator[tuple[Runner, ThreadPoolExecutor | None]]:
    """A runner (and its pool, ``None`` when serial) of ``worker_count(workers, n_tasks)`` threads, one BLAS thread.

    Examples
    --------
    >>> with tasks(2, 3) as (run, pool):
    ...     run(lambda x: x * x, [1, 2, 3])
    [1, 4, 9]
    """
    n = worker_count(workers, n_tasks)
    with single_blas_thread():
        if n == 1:
            yield serial, None
            return
        with ThreadPoolExecutor(n) as pool:
            yield (lambda fn, items: list(pool.map(fn, items))), pool


def matmul_task(ab: tuple[np.ndarray, np.ndarray]) -> np.ndarray:
    return np.matmul(ab[0], ab[1])


def matmul_halves(a: np.ndarray, b: np.ndarray, run: Runner = serial) -> np.ndarray:
    """``a @ b`` as two tasks: the two halves of the columns of ``b`` (a fixed split).

    Examples
    --------
    >>> import numpy as np
    >>> a, b = np.arange(6.0).reshape(2, 3), np.arange(12.0).reshape(3, 4)
    >>> bool(np.array_equal(matmul_halves(a, b), a @ b))
    True
    """
    h = b.shape[-1] // 2
    return np.concatenate(run(matmul_task, [(a, b[..., :h]), (a, b[..., h:])]), axis=-1)
