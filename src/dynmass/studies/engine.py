"""The study engine: :class:`Study`, the Dask client and cluster, the case registry (moved from ``studies.py``)."""

from __future__ import annotations

import contextlib
import functools
import hashlib
import json
import math
import os
import re
import time
import uuid
import zlib
from collections.abc import Callable, Iterator, Mapping, Sequence
from typing import TYPE_CHECKING, Any

import numpy as np

from .._validate import check_allocation
from ..errors import InputTypeError
from .analysis import load
from .helpers import _func_name, _jsonable
from .metrics import _run_batch
from .parameters import FAILED, Distribution, Grid, StudyError, _as_parameter, _check_name, _uniforms
from .store import _lock_store, _Store, _Writer

if TYPE_CHECKING:  # pragma: no cover
    import xarray

# ============================================================================ the study
class Study:
    """A parameter study or Monte Carlo over a case function.

    Parameters
    ----------
    func : callable or str
        ``func(**fixed, **params)`` for one case; returns a dict of metrics, or any
        result object reduced by ``metrics``.  A string names a built-in case
        (:data:`CASES`, e.g. ``"sine_test"``) or one registered with :func:`register_case`.
    parameters : dict
        ``name -> Grid | distribution | list of values | constant``.
    metrics : list of str or dict, optional
        ``None``: keep every entry of the dict ``func`` returns; a list: keep these
        keys; a dict ``name -> key or callable(result)``: reduce the result.  Each
        metric is a number (float, int, bool, complex) or a fixed-shape array, or an
        :class:`xarray.DataArray` (its dims and numeric coordinates are kept).
    n_cases : int, optional
        Monte Carlo sample size (required when any parameter is random).
    seed : int
        Seed of the random parameters (reproducible; each parameter draws from a
        generator seeded by ``(seed, crc32(name))``).
    sampling : {"random", "lhs"}
        Plain Monte Carlo, or a Latin hypercube (each parameter's ``n_cases`` values
        fall one per equal-probability stratum).
    fixed : dict, optional
        Constants passed to every call (merged with constant ``parameters``).
    name : str, optional
        A title for reports.

    Notes
    -----
    The cases are laid out flat, grid parameters varying in C order (the last grid
    parameter fastest) and the Monte Carlo sample index fastest of all; the result of
    :meth:`run` has one dimension per grid parameter, then ``case``.

    Examples
    --------
    >>> from dynmass.studies import Study, Uniform
    >>> st = Study(lambda x, k: {"y": k * x}, {"x": Uniform(0, 1), "k": 2.0}, n_cases=4, seed=1)
    >>> ds = st.run(scheduler="serial", store=None)
    >>> bool((ds["y"] == 2 * ds["x"]).all())
    True
    """

    def __init__(
        self,
        func: Callable[..., Any] | str,
        parameters: Mapping[str, Any],
        metrics: Sequence[str] | Mapping[str, Any] | None = None,
        *,
        n_cases: int | None = None,
        seed: int = 0,
        sampling: str = "random",
        fixed: Mapping[str, Any] | None = None,
        name: str | None = None,
    ) -> None:
        self.func = resolve_case(func) if isinstance(func, str) else func
        if not callable(self.func):
            raise InputTypeError(f"func: expected a callable or the name of a case, got {type(func).__name__}")
        if not isinstance(parameters, Mapping) or not parameters:
            raise InputTypeError(f"parameters: expected a non-empty dict name -> values, got {parameters!r}"[:200])
        self.parameters: dict[str, Grid | Distribution] = {}
        if fixed is not None and not isinstance(fixed, Mapping):
            raise InputTypeError(f"fixed: expected a dict name -> constant, got {type(fixed).__name__} {fixed!r}"[:200])
        self.fixed: dict[str, Any] = dict(fixed or {})
        for pname, spec in parameters.items():
            _check_name(pname, "parameters")
            p = _as_parameter(pname, spec)
            if p is None:
                self.fixed[pname] = spec
            else:
                self.parameters[pname] = p
        for fname in self.fixed:
            _check_name(fname, "fixed")
        if not self.parameters:
            raise StudyError("parameters: at least one parameter must vary (a Grid, a list or a distribution)")
        self.metrics = _as_metrics(metrics)
        clash = sorted(set(self.metrics or ()) & (set(self.parameters) | set(self.fixed)))
        if clash:
            raise StudyError(f"metrics: names {clash} are also parameters; rename the metrics")
        self.grid_names = tuple(k for k, v in self.parameters.items() if isinstance(v, Grid))
        self.random_names = tuple(k for k, v in self.parameters.items() if isinstance(v, Distribution))
        if sampling not in ("random", "lhs"):
            raise StudyError(f"sampling: expected 'random' or 'lhs', got {sampling!r}")
        self.sampling = sampling
        if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0:
            raise InputTypeError(f"seed: expected an integer >= 0, got {seed!r}")
        self.seed = int(seed)
        if self.random_names:
            if n_cases is None or isinstance(n_cases, bool) or not isinstance(n_cases, (int, np.integer)) or n_cases < 1:
                raise StudyError(
                    f"n_cases: a Monte Carlo study (random parameters {list(self.random_names)}) needs n_cases >= 1, "
                    f"got {n_cases!r}"
                )
            self.n_samples: int | None = int(n_cases)
        else:
            if n_cases is not None:
                raise StudyError(f"n_cases: only for random parameters; this grid study has {self._grid_count()} cases")
            self.n_samples = None
        self.name = name or case_name(self.func)
        self._table: dict[str, np.ndarray] | None = None
        self._fp: str | None = None
        #: timings of the last :meth:`run`: wall and in-case seconds, batches, cases run
        self.last_run: dict[str, float] = {}
        self._timeout: float | None = None

    # -------------------------------------------------------------- layout
    def _grid_count(self) -> int:
        return int(np.prod([len(self.parameters[g]) for g in self.grid_names], dtype=np.int64))  # type: ignore[arg-type]

    @property
    def dims(self) -> tuple[str, ...]:
        """Dimensions of the result (grid parameters, then ``case`` for Monte Carlo)."""
        return self.grid_names + (("case",) if self.random_names else ())

    @property
    def shape(self) -> tuple[int, ...]:
        gs = tuple(len(self.parameters[g]) for g in self.grid_names)  # type: ignore[arg-type]
        return gs + ((self.n_samples,) if self.n_samples is not None else ())

    @property
    def n_cases(self) -> int:
        """Total number of cases (product of :attr:`shape`)."""
        return int(np.prod(self.shape, dtype=np.int64))

    def samples(self) -> dict[str, np.ndarray]:
        """The Monte Carlo draws, ``name -> (n_cases[, size])`` (reproducible)."""
        out = {}
        for pname in self.random_names:
            dist = self.parameters[pname]
            assert isinstance(dist, Distribution) and self.n_samples is not None
            rng = np.random.default_rng([self.seed, zlib.crc32(pname.encode())])
            k = dist.size or 1
            vals = dist.ppf(_uniforms(self.n_samples, k, rng, self.sampling))
            out[pname] = vals[:, 0] if dist.size is None else vals
        return out

    def table(self) -> dict[str, np.ndarray]:
        """Parameter values of every flat case, ``name -> (n_cases[, size])``.

        String values are given as integer codes into ``parameters[name].labels``.
        """
        if self._table is None:
            check_allocation(8 * len(self.shape) * self.n_cases, f"the case table of {self.n_cases} cases (n_cases and the grids)")
            idx = np.indices(self.shape).reshape(len(self.shape), -1)
            tab: dict[str, np.ndarray] = {}
            for j, gname in enumerate(self.grid_names):
                g = self.parameters[gname]
                assert isinstance(g, Grid)
                tab[gname] = g._array[idx[j]]
            samples = self.samples()
            for rname in self.random_names:
                tab[rname] = samples[rname][idx[-1]]
            self._table = {k: tab[k] for k in self.parameters}
        return self._table

    def case(self, i: int) -> dict[str, Any]:
        """Keyword parameters of flat case ``i`` (without the constants)."""
        if not 0 <= i < self.n_cases:
            raise StudyError(f"case: index must be in 0..{self.n_cases - 1}, got {i}")
        return self._cases_slice(i, i + 1)[0]

    def cases(self) -> list[dict[str, Any]]:
        """Keyword parameters of every case, in the flat order (without the constants)."""
        return self._cases_slice(0, self.n_cases)

    def _cases_slice(self, start: int, stop: int) -> list[dict[str, Any]]:
        tab = self.table()
        out: list[dict[str, Any]] = [{} for _ in range(stop - start)]
        for pname, arr in tab.items():
            labels = self.parameters[pname].labels
            seg = arr[start:stop]
            for k in range(stop - start):
                v = seg[k]
                if labels is not None:
                    out[k][pname] = labels[int(v)]
                elif v.ndim:
                    out[k][pname] = v.copy()
                else:
                    out[k][pname] = v.item()
        return out

    def describe(self, legacy: bool = False) -> dict[str, Any]:
        """JSON description (stored in the zarr attributes); ``legacy``: name a built-in
        case as before the split of ``studies.py`` (``"dynmass.studies:sine_test_case"``)."""
        return {
            "name": self.name,
            "func": case_name(self.func, legacy),
            "grid": list(self.grid_names),
            "random": list(self.random_names),
            "dims": list(self.dims),
            "shape": list(self.shape),
            "n_cases": self.n_cases,
            "n_samples": self.n_samples,
            "seed": self.seed,
            "sampling": self.sampling,
            "parameters": {k: _jsonable(v.spec()) for k, v in self.parameters.items()},
            "fixed": _jsonable(self.fixed),
            "metrics": None if self.metrics is None else {k: (v if isinstance(v, str) else case_name(v, legacy))
                                                         for k, v in self.metrics.items()},
        }

    def fingerprint(self) -> str:
        """Hash of the case function name, constants, parameters and every case's values.

        A built-in case is named by its registry name (``"case:sine_test"``), so the
        fingerprint does not depend on the module that defines it.
        """
        if self._fp is None:
            self._fp = self._hash(self.describe())
        return self._fp

    def accepted_fingerprints(self) -> tuple[str, ...]:
        """The fingerprints a store of this study may hold: :meth:`fingerprint`, and for a
        built-in case the one written before ``studies.py`` was split (its function named
        ``"dynmass.studies:<function>"``), so existing stores still resume."""
        legacy = self.describe(legacy=True)
        if legacy == self.describe():
            return (self.fingerprint(),)
        return (self.fingerprint(), self._hash(legacy))

    def _hash(self, described: dict[str, Any]) -> str:
        h = hashlib.sha256(json.dumps({k: v for k, v in described.items() if k != "name"}, sort_keys=True).encode())
        for pname, arr in self.table().items():
            h.update(pname.encode())
            h.update(np.ascontiguousarray(arr).tobytes())
        return h.hexdigest()

    def __repr__(self) -> str:
        grids = [g for g in (self.parameters[k] for k in self.grid_names) if isinstance(g, Grid)]
        parts = [f"{k}{list(g.values)!r}" if len(g) <= 4 else f"{k}[{len(g)}]" for k, g in zip(self.grid_names, grids)]
        parts += [f"{k}~{self.parameters[k]!r}" for k in self.random_names]
        mc = f", {self.n_samples} samples ({self.sampling}, seed {self.seed})" if self.n_samples else ""
        return f"Study({case_name(self.func)}: {' x '.join(parts)}{mc}; {self.n_cases} cases)"

    # -------------------------------------------------------------- running
    def run(
        self,
        client: Any = None,
        scheduler: str | None = None,
        store: Any = "study.zarr",
        *,
        workers: int | None = None,
        processes: bool = True,
        batch_size: int | None = None,
        progress: bool | Callable[[int, int], Any] | None = None,
        errors: str = "raise",
        retry_failed: bool = False,
        overwrite: bool = False,
        max_in_flight: int | None = None,
        timeout: float | None = None,
        write_interval: float | None = None,
    ) -> xarray.Dataset:
        """Run the cases not yet in ``store`` and return every result.

        Parameters
        ----------
        client : distributed.Client, optional
            Run on this client's cluster.
        scheduler : str, optional
            Address of a running scheduler (``"tcp://host:8786"``), or ``"serial"`` to
            run in this process without dask.  Default: the ``DASK_SCHEDULER_ADDRESS``
            environment variable / ``scheduler-address`` dask setting, else a
            :class:`~distributed.LocalCluster` started (and closed) here.
        store : str, path, zarr store or None
            Where the results stream to (zarr, one chunk per batch).  An existing
            store of the *same* study is resumed: finished cases are not run again.
            ``None`` keeps the results in memory.
        workers : int, optional
            Worker processes of the local cluster (default: the CPU count).
        processes : bool
            Local cluster with worker processes (default) or threads.
        batch_size : int, optional
            Cases per task (and per zarr chunk of a new store).  Default: adaptive
            (:class:`_Tasks`): the first tasks are single cases; then each task takes
            about 0.5 s of the measured case time, but never more than
            ``remaining / (2 * worker threads)`` cases, so that the tasks shrink
            towards the end and no worker idles while another runs a long last task;
            a new store is then chunked by ``min(n_cases, 256)``.  A resumed store
            keeps its chunks (tasks need not match them).
        progress : bool or callable, optional
            ``True`` shows a rich progress bar (cases, cases per second, time left;
            on stderr and only on a terminal); a callable gets ``(done, total)``
            after each batch finished.
        errors : {"raise", "skip"}
            A case that raises aborts the study (``"raise"``; finished batches stay in
            the store) or is marked ``status = 2`` with its message in the store's
            ``failures`` attribute (``"skip"``).
        retry_failed : bool
            Run cases marked failed again.
        overwrite : bool
            Start afresh even if ``store`` holds a study.
        max_in_flight : int, optional
            Batches submitted at once (default 4 per worker thread, at least 8).
        timeout : float, optional
            Seconds one case may run; a case still running then is marked failed
            (``status = 2``, "timed out" in ``failures``) whatever ``errors`` is, and
            the study goes on.  (Python cannot stop the case's thread: it is left
            running until its worker process ends.)  A case that kills its worker
            process (segfault, out-of-memory kill, ``os._exit``) is likewise marked
            failed with the reason; a rerun tries neither again unless ``retry_failed``.
        write_interval : float, optional
            Seconds between two writes into the store.  Default: adaptive -- the
            finished batches are held in memory and written together once the time
            since the last write is 50 times that write's duration (writing takes at
            most ~2 % of the client's time), at most 30 s; ``0`` writes each batch as
            it finishes.  Everything finished is written at the end, on an error and
            on an interrupt (Ctrl-C); only a hard kill of this process loses the
            results of the last interval (they are run again on resume).

        Returns
        -------
        xarray.Dataset
            As :func:`load`: dims :attr:`dims` (+ the metrics' own), the metrics as
            data variables, the parameters as coordinates and ``status``.

        Notes
        -----
        Every process that runs cases -- the workers, and this process with
        ``scheduler="serial"`` or a threads cluster -- calls
        :func:`dynmass.keep_freed_memory` first: glibc then keeps freed blocks below 32 MB
        for reuse instead of page-faulting each new array afresh (1.5-3x faster cases on a
        virtual machine), and the process holds on to up to 256 MB of freed memory.
        """
        if errors not in ("raise", "skip"):
            raise StudyError(f"errors: expected 'raise' or 'skip', got {errors!r}")
        if timeout is not None:
            if isinstance(timeout, bool) or not isinstance(timeout, (int, float, np.integer, np.floating)):
                raise InputTypeError(f"timeout: expected None or a number of seconds > 0, got {timeout!r}")
            if not (math.isfinite(float(timeout)) and float(timeout) > 0):
                raise StudyError(f"timeout: expected a finite number of seconds > 0, got {timeout!r}")
            timeout = float(timeout)
        self._timeout = timeout
        if batch_size is not None and (isinstance(batch_size, bool) or not isinstance(batch_size, (int, np.integer)) or batch_size < 1):
            raise InputTypeError(f"batch_size: expected an integer >= 1, got {batch_size!r}")
        if workers is not None and (not isinstance(workers, (int, np.integer)) or workers < 1):
            raise InputTypeError(f"workers: expected an integer >= 1, got {workers!r}")
        if write_interval is not None and (isinstance(write_interval, bool) or not isinstance(
                write_interval, (int, float, np.integer, np.floating)) or not 0 <= float(write_interval) < math.inf):
            raise InputTypeError(f"write_interval: expected None or a number of seconds >= 0, got {write_interval!r}")
        serial = scheduler in ("serial", "sync", "synchronous")
        with dask_client(client, None if serial else scheduler, workers, processes, serial=serial) as client:
            n_threads = 1 if serial else max(1, sum(client.nthreads().values()))
            t_start, c_start = time.perf_counter(), time.process_time()
            interval = None if write_interval is None else float(write_interval)
            chunk = batch_size or min(self.n_cases, 256)
            fresh = not serial and isinstance(store, (str, os.PathLike)) and (overwrite or not os.path.exists(store))
            with contextlib.ExitStack() as stack:
                if fresh:  # nothing to resume: the store is created while the first tasks go out
                    from concurrent.futures import ThreadPoolExecutor

                    self.fingerprint()  # (in this thread: the table and hash are cached for the store's thread)
                    fd = _lock_store(os.fspath(store))  # here: a store in use is refused before any case runs
                    pool = stack.enter_context(ThreadPoolExecutor(1, thread_name_prefix="dynmass-store"))
                    fut = pool.submit(_Store, self, os.fspath(store), chunk, overwrite, fd)
                    w = _Writer(fut, errors, retry_failed, interval, self.n_cases)
                else:
                    w = _Writer(_Store(self, store, chunk, overwrite), errors, retry_failed, interval)
                stack.callback(w.close)
                tasks = _Tasks(w.finished, n_threads, batch_size)
                try:
                    self._run_on(w, tasks, client, serial, n_threads, progress, errors, max_in_flight)
                finally:
                    w.flush()  # what finished is kept, whatever stopped the run
                st = w.st
                ds = load(st.store)
        self.last_run = {"wall_seconds": time.perf_counter() - t_start, "case_seconds": st.case_seconds,
                         "batches": float(w.batches), "cases": float(st.cases_written),
                         "batch_size": st.cases_written / max(w.batches, 1), "chunk": float(st.batch),
                         "writes": float(w.writes), "write_seconds": w.write_seconds,
                         "client_cpu_seconds": time.process_time() - c_start}
        return ds

    def _run_on(self, w: _Writer, tasks: _Tasks, client: Any, serial: bool, n_threads: int, progress: Any,
                errors: str, max_in_flight: int | None) -> None:
        total = self.n_cases
        with _progress_reporter(progress, total, self.name) as report:
            report(w.done, total)
            if serial:
                while (ab := tasks.next()) is not None:
                    a, b = ab
                    res = _run_batch(self.func, self.metrics, self.fixed, a, self._cases_slice(a, b), errors, self._timeout)
                    tasks.observe(res)
                    w.add(res)
                    report(w.done, total)
            else:
                window = max_in_flight or max(8, 4 * n_threads)
                self._run_dask(client, w, tasks, errors, window, total, report)

    def _run_dask(self, client: Any, w: _Writer, tasks: _Tasks, errors: str, window: int, total: int,
                  report: Callable[[int, int], None]) -> None:
        """Run the tasks ``tasks`` cuts on the cluster, at most ``window`` at a time.

        A batch whose task fails with ``KilledWorker`` (a case that kills its worker
        process: segfault, out-of-memory kill, ``os._exit``) is split into single cases,
        which then run one at a time with nothing else in flight (a worker's death also
        fails the tasks queued on it); a single case that kills its worker twice alone is
        marked failed with the reason.
        """
        from distributed import as_completed

        tag = uuid.uuid4().hex[:8]
        where: dict[Any, tuple[int, int]] = {}
        strikes: dict[int, int] = {}
        attempt = [0]
        func, fixed = self.func, self.fixed
        if _pickled_size(func) > SCATTER_BYTES:  # a case function carrying a model: sent once, not with each task
            [func] = client.scatter([func], broadcast=True, hash=False)
        if _pickled_size(fixed) > SCATTER_BYTES:  # constants holding a model (the same for every case)
            [fixed] = client.scatter([fixed], broadcast=True, hash=False)

        def submit(a: int, b: int) -> Any:
            attempt[0] += 1
            fut = client.submit(_run_batch, func, self.metrics, fixed, a, self._cases_slice(a, b), errors,
                                self._timeout, key=f"dynmass-study-{tag}-{a}-{attempt[0]}", pure=False)
            where[fut] = (a, b)
            return fut

        first: list[Any] = []  # a single case per worker thread until a case time is known (then up to the window)
        while len(first) < min(window, tasks.threads) and (ab := tasks.next()) is not None:
            first.append(submit(*ab))
        pending = set(first)
        alone: list[tuple[int, int]] = []  # cases of killed batches: run one at a time, nothing else in flight
        ac = as_completed(first, with_results=True, raise_errors=False)  # results fetched in the background
        try:
            for fut, res in ac:
                pending.discard(fut)
                a, b = where.pop(fut)
                ok = fut.status != "error"
                if not ok:
                    exc = fut.exception()
                    fut.release()
                    if not _is_killed_worker(exc):
                        raise exc  # a CaseError (errors="raise") or a failure of the machinery
                    alone += self._after_killed_worker(w, a, b, exc, strikes)
                else:
                    fut.release()
                    tasks.observe(res)
                refill: list[tuple[int, int]] = []
                if alone:
                    refill = [alone.pop(0)] if not pending else []
                else:
                    while len(pending) + len(refill) < window and (ab := tasks.next()) is not None:
                        refill.append(ab)
                for a_b in refill:  # first: the workers are fed before the client writes
                    nxt = submit(*a_b)
                    pending.add(nxt)
                    ac.add(nxt)
                if ok:
                    w.add(res)
                report(w.done, total)
        finally:
            if pending:
                client.cancel(list(pending))

    def _after_killed_worker(self, w: _Writer, a: int, b: int, err: BaseException,
                             strikes: dict[int, int]) -> list[tuple[int, int]]:
        """Batches to run next after batch ``a:b`` killed its workers (singles), or mark the case failed."""
        todo = np.flatnonzero(~w.finished[a:b]) + a
        if b - a > 1:
            return [(int(i), int(i) + 1) for i in todo]
        strikes[a] = strikes.get(a, 0) + 1
        if strikes[a] < 2:  # alone this time: a neighbour's crash may have taken it down the first time
            return [(a, b)]
        desc = (f"case {a} {self.case(a)!r}: KilledWorker: the case killed its worker process (a segfault, an "
                f"out-of-memory kill or os._exit?), {strikes[a]} times alone: {err}")
        w.add({"start": a, "status": np.array([FAILED], np.int8), "values": {}, "meta": {}, "errors": {str(a): desc[:500]},
               "seconds": 0.0})
        return []


@contextlib.contextmanager
def dask_client(client: Any = None, scheduler: str | None = None, workers: int | None = None, processes: bool = True,
                *, serial: bool = False) -> Iterator[Any]:
    """The dask client a study runs on (closing what it opened on exit).

    ``client`` as given; else ``scheduler`` (an address such as ``"tcp://host:8786"``),
    the ``DASK_SCHEDULER_ADDRESS`` environment variable or the ``scheduler-address``
    dask setting; else a :func:`local_cluster` of ``workers`` started here.  ``serial``
    yields None (run in this process, no dask).

    Examples
    --------
    >>> from dynmass.studies import dask_client
    >>> with dask_client(serial=True) as c:
    ...     print(c)
    None
    """
    if serial:
        yield None
        return
    if client is not None:
        yield client
        return
    from distributed import Client

    address = scheduler or os.environ.get("DASK_SCHEDULER_ADDRESS") or _dask_config_address()
    own_cluster = None
    if address:
        if not isinstance(address, str) or ("://" not in address and ":" not in address):
            raise InputTypeError(f"scheduler: expected an address such as 'tcp://host:8786' or 'serial', got {address!r}")
        own = Client(address)
    else:
        own_cluster = local_cluster(workers, processes)
        own = Client(own_cluster)
    try:
        yield own
    finally:
        own.close()
        if own_cluster is not None:
            own_cluster.close()


def default_batch_size(n_cases: int, n_threads: int, per_thread: int = 8, largest: int = 256) -> int:
    """Cases per batch: about ``per_thread`` batches per worker thread, at most ``largest``.

    Among 1x..2x ``per_thread`` batches per thread it takes the first whose batch count
    is a multiple of ``n_threads`` (no worker idles while another runs the last batch).

    Examples
    --------
    >>> default_batch_size(60, 2), default_batch_size(2000, 2)
    (3, 125)
    """
    n, t = max(int(n_cases), 1), max(int(n_threads), 1)
    first = None
    for k in range(per_thread, 2 * per_thread + 1):
        b = min(largest, max(1, math.ceil(n / (k * t))))
        first = b if first is None else first
        if math.ceil(n / b) % t == 0:
            return b
    return first or 1


#: a case function or constants larger than this (pickled, bytes) are scattered to the workers once
SCATTER_BYTES = 256 * 2**10


def _pickled_size(obj: Any) -> int:
    """Bytes of ``obj`` pickled as dask sends it (0 when it does not pickle: dask will say why)."""
    try:
        import cloudpickle

        return len(cloudpickle.dumps(obj))
    except Exception:
        return 0


class _Tasks:
    r"""Cuts the cases still to run into tasks ``(start, stop)``: guided by the measured case time.

    With ``batch_size`` every task has that many cases.  Otherwise the tasks are
    single cases until one has finished (its time is measured; :meth:`Study.run`
    submits one per worker thread before that), and then a task of ``n`` cases has

    .. math:: n = \max\Big(1, \min\Big(\Big\lceil \frac{T}{t} \Big\rceil,
              \Big\lceil \frac{R}{2 P} \Big\rceil, 256\Big)\Big)

    with :math:`t` the mean seconds per case so far, :math:`T` = :data:`TASK_SECONDS`
    (the per-task cost of dask, ~ms, is then well below 1 %), :math:`R` the cases not
    yet submitted and :math:`P` the worker threads (guided self-scheduling: the tasks
    shrink towards the end, so no worker idles while another runs a long last one --
    also when one core is slowed by another job).  A task never spans a finished case.

    Examples
    --------
    >>> import numpy as np
    >>> t = _Tasks(np.zeros(40, bool), 2, None)
    >>> t.next(), t.next()
    ((0, 1), (1, 2))
    >>> t.observe({"seconds": 0.12, "status": np.ones(2)})  # 60 ms per case
    >>> t.next()   # min(ceil(0.5 / 0.06), ceil(38 / 4)) = 9 cases
    (2, 11)
    """

    def __init__(self, finished: np.ndarray, n_threads: int, batch_size: int | None) -> None:
        todo = ~np.asarray(finished, bool)
        edges = np.flatnonzero(np.diff(np.concatenate([[0], todo.view(np.int8), [0]])))
        self.runs = [(int(a), int(b)) for a, b in zip(edges[::2], edges[1::2])]
        self.left = int(np.count_nonzero(todo))
        self.threads, self.fixed = max(1, n_threads), batch_size
        self.seconds, self.cases, self.cut = 0.0, 0, 0

    def observe(self, res: Mapping[str, Any]) -> None:
        """Learn the case time from a finished batch's result."""
        self.seconds += float(res.get("seconds", 0.0))
        self.cases += len(res["status"])

    def size(self) -> int:
        """Cases of the next task."""
        if self.fixed:
            return int(self.fixed)
        if self.cases == 0:
            return 1
        per_case = max(self.seconds / self.cases, 1e-6)
        return max(1, min(math.ceil(TASK_SECONDS / per_case), math.ceil(self.left / (2 * self.threads)), 256))

    def next(self) -> tuple[int, int] | None:
        """The next task, or None when every case is submitted."""
        if not self.runs:
            return None
        a, b = self.runs[0]
        stop = min(b, a + self.size())
        if stop == b:
            self.runs.pop(0)
        else:
            self.runs[0] = (stop, b)
        self.left -= stop - a
        self.cut += 1
        return a, stop


#: seconds of case time a task aims at (adaptive batch size)
TASK_SECONDS = 0.5


def _is_killed_worker(err: Any) -> bool:
    try:
        from distributed.scheduler import KilledWorker
    except ImportError:  # pragma: no cover
        return False
    return isinstance(err, KilledWorker)


def _dask_config_address() -> str | None:
    try:
        import dask

        return dask.config.get("scheduler-address", None) or dask.config.get("scheduler_address", None)
    except Exception:  # pragma: no cover
        return None


#: dask settings of :func:`local_cluster` (its workers get them too): not distributed's 64 KiB
#: ``MALLOC_TRIM_THRESHOLD_`` (each batch sets glibc's allocator to reuse freed blocks instead,
#: :func:`dynmass.keep_freed_memory`; as environment variables the nanny would also leave them in
#: the caller's ``os.environ``, for every process the user starts afterwards);
#: no statistical profiler in the workers (it samples every worker thread each 10 ms), a system
#: monitor (psutil, in the scheduler, each nanny and each worker) every 5 s instead of 0.5 s, the
#: event-loop health tick every 200 ms instead of 20 ms, the workers' memory check every 1 s instead
#: of 0.1 s -- on a 2-core machine every such cycle is taken from the cases (measured idle: the
#: client process 40 -> 30 ms of CPU per second, the workers and nannies 68 -> 43 ms/s at load 9)
LOCAL_CLUSTER_CONFIG: dict[str, Any] = {"distributed.nanny.pre-spawn-environ.MALLOC_TRIM_THRESHOLD_": None,
                                        "distributed.worker.profile.enabled": False,
                                        "distributed.admin.system-monitor.interval": "5s",
                                        "distributed.admin.system-monitor.gil.enabled": False,
                                        "distributed.admin.tick.interval": "200ms",
                                        "distributed.worker.memory.monitor-interval": "1s",
                                        "distributed.deploy.cluster-repr-interval": "5s"}

#: thread settings of the local worker processes (one BLAS thread per worker)
WORKER_ENV = {"OMP_NUM_THREADS": "1", "OPENBLAS_NUM_THREADS": "1", "MKL_NUM_THREADS": "1", "NUMEXPR_NUM_THREADS": "1"}


def local_cluster(workers: int | None = None, processes: bool = True, **kwargs: Any) -> Any:
    """A :class:`distributed.LocalCluster` set up for studies (what :meth:`Study.run` starts).

    ``workers`` single-threaded workers (default: the CPU count), worker processes
    with one BLAS thread each (:data:`WORKER_ENV`), neither the workers' statistical
    profiler nor a frequent system monitor (:data:`LOCAL_CLUSTER_CONFIG`), without
    distributed's ``MALLOC_TRIM_THRESHOLD_`` of 64 KiB (every array above 128 KiB would be
    mmapped and page-faulted afresh, and a sine-test case run 1.5-3x slower; each batch
    sets glibc to keep freed blocks below 32 MB for reuse, :mod:`dynmass._memory`), a
    dashboard on a free port and quiet logs.
    ``kwargs`` go to :class:`~distributed.LocalCluster`.

    Examples
    --------
    >>> from dynmass import studies
    >>> with studies.local_cluster(2, processes=False) as cluster:   # doctest: +SKIP
    ...     ds = study.run(client=cluster.get_client())
    """
    import logging

    import dask
    from distributed import LocalCluster

    n = workers or max(1, os.cpu_count() or 1)
    kw: dict[str, Any] = {"n_workers": n, "threads_per_worker": 1, "processes": processes, "dashboard_address": ":0",
                          "silence_logs": logging.ERROR}
    if processes:
        kw["env"] = dict(WORKER_ENV)
    kw.update(kwargs)
    with dask.config.set(LOCAL_CLUSTER_CONFIG):
        return LocalCluster(**kw)


class _progress_reporter:
    """Context manager giving a ``report(done, total)`` callable.

    ``progress=True``: a rich bar on stderr -- cases done of the total, the cases per
    second of this run (cases resumed from the store not counted), elapsed and
    remaining time -- shown only when stderr is a terminal (as the other progress
    bars of dynmass), redrawn at most 4 times a second so that it costs the workers
    nothing; a callable is called as given.
    """

    def __init__(self, progress: Any, total: int, title: str) -> None:
        self.progress, self.total, self.title = progress, total, title
        self._bar: Any = None

    def __enter__(self) -> Callable[[int, int], None]:
        if self.progress is True:
            import sys

            from rich.console import Console
            from rich.progress import (
                BarColumn,
                MofNCompleteColumn,
                Progress,
                TextColumn,
                TimeElapsedColumn,
                TimeRemainingColumn,
            )

            console = Console(stderr=True)
            if not (console.is_terminal and sys.stderr.isatty()):
                return lambda done, total: None
            self._bar = Progress(TextColumn("{task.description}", markup=False), BarColumn(), MofNCompleteColumn(),
                                 TextColumn("cases  {task.fields[rate]}"), TimeElapsedColumn(), TimeRemainingColumn(),
                                 console=console, refresh_per_second=4)
            self._bar.__enter__()
            task = self._bar.add_task(self.title[:40], total=self.total, rate="")
            first: list[float] = []

            def report(done: int, total: int) -> None:
                now = time.perf_counter()
                if not first:
                    first[:] = [now, float(done)]
                rate = (done - first[1]) / (now - first[0]) if now > first[0] and done > first[1] else 0.0
                self._bar.update(task, completed=done, total=total, rate=_rate_text(rate))

            return report
        if callable(self.progress):
            return self.progress  # type: ignore[no-any-return]
        return lambda done, total: None

    def __exit__(self, *exc: Any) -> None:
        if self._bar is not None:
            self._bar.__exit__(*exc)


def _rate_text(rate: float) -> str:
    """``"12.3 cases/s"`` (or ``"4.1 s/case"`` below one case per second); empty before the first case.

    Examples
    --------
    >>> _rate_text(12.34), _rate_text(0.25), _rate_text(0.0)
    ('12.3 cases/s', '4.0 s/case', '')
    """
    if rate <= 0:
        return ""
    return f"{rate:.1f} cases/s" if rate >= 1 else f"{1 / rate:.1f} s/case"


def _as_metrics(metrics: Any) -> dict[str, Any] | None:
    if metrics is None:
        return None
    if isinstance(metrics, str):
        metrics = [metrics]
    if isinstance(metrics, Mapping):
        out = {}
        for k, v in metrics.items():
            _check_name(k, "metrics")
            if not (callable(v) or isinstance(v, str)):
                raise InputTypeError(f"metrics[{k!r}]: expected a key of the case's dict or a callable, got {type(v).__name__}")
            out[k] = v
        return out
    if isinstance(metrics, Sequence):
        return {_check_name(k, "metrics"): k for k in metrics}
    raise InputTypeError(f"metrics: expected None, a list of names or a dict name -> callable, got {type(metrics).__name__}")




# ============================================================================ the case registry
#: the module whose import registers the built-in cases (:func:`_register_builtin`); a
#: constant of this code -- a study file only ever names a case, never a module
BUILTIN_CASES_MODULE = "dynmass.examples.cases"
#: built-in case functions by name, filled by :data:`BUILTIN_CASES_MODULE` on import
_BUILTINS: dict[str, Callable[..., Any]] = {}
#: case functions registered by the caller's Python code (:func:`register_case`)
_REGISTERED: dict[str, Callable[..., Any]] = {}
#: entry-point group through which installed packages offer case functions
ENTRY_POINT_GROUP = "dynmass.cases"


def _load_builtins() -> dict[str, Callable[..., Any]]:
    """The built-in cases, their module imported on first use (the engine knows no application)."""
    if not _BUILTINS:
        import importlib

        importlib.import_module(BUILTIN_CASES_MODULE)
    return _BUILTINS


def _register_builtin(name: str, func: Callable[..., Any]) -> Callable[..., Any]:
    """Register a built-in case (called by :data:`BUILTIN_CASES_MODULE` when imported)."""
    _BUILTINS[name] = func
    return func


class _BuiltinCases(Mapping[str, Callable[..., Any]]):
    """Read-only view of the built-in cases that loads them on first use."""

    def __getitem__(self, name: str) -> Callable[..., Any]:
        return _load_builtins()[name]

    def __iter__(self) -> Iterator[str]:
        return iter(_load_builtins())

    def __len__(self) -> int:
        return len(_load_builtins())

    def __repr__(self) -> str:
        return repr(_load_builtins())


#: built-in case functions, by the name a study file uses
CASES: Mapping[str, Callable[..., Any]] = _BuiltinCases()


def case_name(func: Any, legacy: bool = False) -> str:
    """The name a study records for ``func``: ``"case:NAME"`` for a built-in case,
    ``"module:qualname"`` otherwise; ``legacy`` gives the name used before the split of
    ``studies.py`` (built-ins were ``"dynmass.studies:<function>"``)."""
    if isinstance(func, functools.partial):
        kw = ", ".join(f"{k}={v!r}" for k, v in sorted(func.keywords.items()))
        return f"partial({case_name(func.func, legacy)}, {kw})"
    mod = getattr(func, "__module__", None)
    if mod == BUILTIN_CASES_MODULE:
        if legacy:
            return f"dynmass.studies:{getattr(func, '__qualname__', '')}"
        for name, builtin in _load_builtins().items():
            if builtin is func:
                return f"case:{name}"
    return _func_name(func)


def register_case(name: str, func: Callable[..., Any]) -> Callable[..., Any]:
    """Make ``func`` available to study files as ``case = "<name>"``.

    A study file is data: it may only *name* a case function that Python code has
    offered -- a built-in (:data:`CASES`), one registered here, or one an installed
    package declares in the ``dynmass.cases`` entry-point group.  A
    ``"module:function"`` string is never imported.

    Examples
    --------
    >>> from dynmass import studies
    >>> _ = studies.register_case("double", lambda x: {"y": 2 * x})
    >>> studies.resolve_case("double")(x=2.0)
    {'y': 4.0}
    >>> del studies.engine._REGISTERED["double"]  # (this example leaves the registry as it found it)
    """
    if not isinstance(name, str) or not re.fullmatch(r"[A-Za-z_][A-Za-z0-9_.-]{0,99}", name):
        raise InputTypeError(f"register_case: name must be a short identifier such as 'my_case', got {name!r}")
    if name in CASES:
        raise StudyError(f"register_case: {name!r} is a built-in case; choose another name")
    if not callable(func):
        raise InputTypeError(f"register_case: func must be callable, got {type(func).__name__}")
    _REGISTERED[name] = func
    return func


def _entry_point_case(name: str) -> Callable[..., Any] | None:
    from importlib.metadata import entry_points

    for ep in entry_points(group=ENTRY_POINT_GROUP):
        if ep.name == name:
            obj = ep.load()  # the installed package's own declaration, not a name from the file
            if not callable(obj):
                raise StudyError(f"case: entry point {name!r} of {ENTRY_POINT_GROUP!r} is not callable")
            return obj  # type: ignore[no-any-return]
    return None


def resolve_case(name: str) -> Callable[..., Any]:
    """The case function a study names: built-in (:data:`CASES`), registered
    (:func:`register_case`) or an installed ``dynmass.cases`` entry point.

    A ``"module:function"`` string is refused: a study file must not choose code to run.
    """
    if not isinstance(name, str):
        raise InputTypeError(f"case: expected the name of a case, got {type(name).__name__}")
    known = sorted(CASES) + sorted(_REGISTERED)
    if name in CASES:
        return CASES[name]
    if name in _REGISTERED:
        return _REGISTERED[name]
    if ":" in name or "/" in name:
        raise StudyError(
            f"case: {name[:100]!r} looks like a module path; a study file may only name a built-in or registered "
            f"case ({', '.join(known)}): register your function in Python with "
            "dm.studies.register_case(name, func) or pass the callable to Study"
        )
    found = _entry_point_case(name) if re.fullmatch(r"[A-Za-z_][A-Za-z0-9_.-]{0,99}", name) else None
    if found is not None:
        return found
    raise StudyError(
        f"case: unknown case {name[:100]!r}; known cases are {known} (register your own with "
        "dm.studies.register_case(name, func), or an entry point in the 'dynmass.cases' group)"
    )


