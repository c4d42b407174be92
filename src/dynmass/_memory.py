"""Keep freed memory in the process for the next array (glibc's allocator settings).

A sine test of 5000 lines allocates and frees a few dozen arrays of 0.5-5 MB per case.
glibc serves such blocks with ``mmap`` and gives them back to the kernel with ``munmap``
when they are freed (its threshold adapts only up to the largest block freed so far, and
``distributed`` sets ``MALLOC_TRIM_THRESHOLD_=64 KiB`` for its workers, which turns the
adaptation off), so every new array is page-faulted afresh: the kernel zeroes each 4 KiB
page on first touch.  On a virtual machine whose host reclaims guest memory that costs
2-7 us per page (measured: a fresh 4 MB array 2.5-6.6 ms to fill, a reused one 0.16 ms),
and it serialises the processes of a study on the hypervisor: a 5000-line sine-test case
took 180 ms instead of 60 ms with other jobs on the machine.

:func:`keep_freed_memory` sets glibc's ``M_MMAP_THRESHOLD`` (blocks below it come from the
heap, which keeps what is freed), ``M_TRIM_THRESHOLD`` (free heap kept before it is given
back) and ``M_TOP_PAD`` in the calling process.  The study engine calls it in the
processes that run cases (its workers, and the client for ``scheduler="serial"`` or
threads); a script that runs many cases itself can call ``dm.keep_freed_memory()``.
Elsewhere than glibc (macOS, Windows, musl) it does nothing and returns False.
"""

from __future__ import annotations

import ctypes
import sys

#: glibc's mallopt parameters
_M_TRIM_THRESHOLD, _M_TOP_PAD, _M_MMAP_THRESHOLD = -1, -2, -3
#: blocks below this are served from the heap (glibc's largest allowed value on 64-bit)
MMAP_THRESHOLD = 32 * 2**20
#: free memory at the top of the heap kept for reuse before it is given back
TRIM_THRESHOLD = 256 * 2**20
#: extra memory asked for with each heap extension
TOP_PAD = 64 * 2**20

#: the same settings as environment variables, for processes started afresh
MALLOC_ENV = {
    "MALLOC_MMAP_THRESHOLD_": str(MMAP_THRESHOLD),
    "MALLOC_TRIM_THRESHOLD_": str(TRIM_THRESHOLD),
    "MALLOC_TOP_PAD_": str(TOP_PAD),
}

_applied: bool | None = None


def keep_freed_memory() -> bool:
    """Make glibc keep freed blocks below 32 MB for reuse in this process (idempotent).

    Returns
    -------
    bool
        True when the settings are in force (glibc), False where there is no glibc.

    Notes
    -----
    The process then holds on to up to :data:`TRIM_THRESHOLD` bytes of freed memory
    (its resident size does not shrink after a large case); nothing else changes --
    the arithmetic and its results are the same to the bit.

    Examples
    --------
    >>> import dynmass as dm
    >>> dm.keep_freed_memory() in (True, False)
    True
    """
    global _applied
    if _applied is None:
        _applied = _mallopt()
    return _applied


def _mallopt() -> bool:
    if not sys.platform.startswith("linux"):
        return False
    try:
        mallopt = ctypes.CDLL(None).mallopt  # the process's own symbols: libc's (no ldconfig search)
    except (OSError, AttributeError):
        return False
    mallopt.argtypes, mallopt.restype = [ctypes.c_int, ctypes.c_int], ctypes.c_int
    ok = mallopt(_M_MMAP_THRESHOLD, MMAP_THRESHOLD) == 1
    ok = mallopt(_M_TRIM_THRESHOLD, TRIM_THRESHOLD) == 1 and ok
    ok = mallopt(_M_TOP_PAD, TOP_PAD) == 1 and ok
    return ok
