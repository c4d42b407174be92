"""Metric reduction and the batch runner that runs on the workers (moved from ``studies.py``)."""

from __future__ import annotations

import time
from collections.abc import Callable, Mapping, Sequence
from typing import TYPE_CHECKING, Any

import numpy as np

from .._memory import keep_freed_memory
from .parameters import DONE, FAILED, RESERVED, CaseError, StudyError

if TYPE_CHECKING:  # pragma: no cover
    pass

# ============================================================================ metric reduction (runs on the workers)
def _split_object_coord(name: str, dim: str, values: np.ndarray) -> dict[str, tuple[tuple[str, ...], np.ndarray]]:
    items = list(values.ravel())
    if items and all(isinstance(v, tuple) and len(v) == 2 for v in items):
        try:
            return {
                f"{name}_node": ((dim,), np.array([int(v[0]) for v in items], dtype=np.int64)),
                f"{name}_component": ((dim,), np.array([int(v[1]) for v in items], dtype=np.int64)),
            }
        except (TypeError, ValueError):
            pass
    raise StudyError(
        f"coordinate {name!r}: only numeric coordinates or (node, component) DOF labels can be stored, "
        f"got {items[:3]!r}..."
    )


def _metric_value(name: str, value: Any) -> tuple[np.ndarray, tuple[str, ...], dict[str, tuple[tuple[str, ...], np.ndarray]]]:
    """(values, dims, coords) of one metric of one case."""
    if value is None:
        raise StudyError(f"metric {name!r}: the case returned None")
    coords: dict[str, tuple[tuple[str, ...], np.ndarray]] = {}
    if hasattr(value, "dims") and hasattr(value, "coords") and hasattr(value, "values"):  # xarray.DataArray
        arr = np.asarray(value.values)
        dims = tuple(str(d) for d in value.dims)
        for cname in value.coords:
            c = value.coords[cname]
            cv = np.asarray(c.values)
            if cv.dtype == object:
                if len(c.dims) != 1:
                    raise StudyError(f"metric {name!r}: coordinate {cname!r} of objects must be 1-D")
                coords.update(_split_object_coord(str(cname), str(c.dims[0]), cv))
            elif cv.dtype.kind in "biufcM":
                coords[str(cname)] = (tuple(str(d) for d in c.dims), cv)
            else:
                raise StudyError(f"metric {name!r}: coordinate {cname!r} has dtype {cv.dtype}; only numbers are stored")
    else:
        try:
            arr = np.asarray(value)
        except Exception as err:
            raise StudyError(f"metric {name!r}: cannot convert {type(value).__name__} to an array ({err})") from None
        dims = tuple(f"{name}_dim{j}" for j in range(arr.ndim))
    if arr.dtype.kind not in "biufc":
        raise StudyError(
            f"metric {name!r}: expected numbers, bools or complex values, got dtype {arr.dtype} "
            f"({type(value).__name__}); return integer codes for labels"
        )
    for d in dims:
        if d in RESERVED:
            raise StudyError(f"metric {name!r}: dimension name {d!r} is reserved")
    return arr, dims, coords


def _reduce(result: Any, metrics: Any) -> dict[str, Any]:
    """Apply the study's ``metrics`` to one case's result."""
    if metrics is None:
        if not isinstance(result, Mapping):
            raise StudyError(
                f"the case function returned {type(result).__name__}, not a dict of metrics; "
                "pass metrics={name: callable(result)} to reduce it"
            )
        return dict(result)
    out: dict[str, Any] = {}
    for name, how in metrics.items():
        if callable(how):
            out[name] = how(result)
        else:
            if not isinstance(result, Mapping) or how not in result:
                have = sorted(result) if isinstance(result, Mapping) else type(result).__name__
                raise StudyError(f"metric {name!r}: the case result has no key {how!r} (it has {have})")
            out[name] = result[how]
    return out


class _CaseTimeout(Exception):
    """A case ran longer than the study's ``timeout``."""


def _call_case(func: Callable[..., Any], kwargs: Mapping[str, Any], timeout: float | None) -> Any:
    """``func(**kwargs)``, given up after ``timeout`` seconds (:class:`_CaseTimeout`).

    The case runs in a daemon thread; Python cannot stop a thread, so a case that
    never returns is left running there (it ends with the worker process) while the
    batch goes on.
    """
    if timeout is None:
        return func(**kwargs)
    import threading

    box: list[Any] = []

    def target() -> None:
        try:
            box.append((True, func(**kwargs)))
        except BaseException as err:  # handed to the caller's thread
            box.append((False, err))

    th = threading.Thread(target=target, name="dynmass-case", daemon=True)
    th.start()
    th.join(timeout)
    if not box:
        raise _CaseTimeout(f"timed out after {timeout:g} s (the study's timeout)")
    ok, value = box[0]
    if not ok:
        raise value
    return value


def _run_batch(
    func: Callable[..., Any],
    metrics: Mapping[str, Any] | None,
    fixed: Mapping[str, Any],
    start: int,
    cases: Sequence[Mapping[str, Any]],
    on_error: str,
    timeout: float | None = None,
) -> dict[str, Any]:
    """Run one batch of cases (on a worker) and stack the metrics.

    A case that raises is a failed case (``on_error="skip"``) or aborts the batch with
    :class:`CaseError`; a case that runs past ``timeout`` seconds is always a failed case.
    """
    keep_freed_memory()  # this process runs cases: freed arrays reused, not page-faulted afresh (dynmass._memory)
    n = len(cases)
    status = np.full(n, DONE, dtype=np.int8)
    per_case: list[dict[str, Any] | None] = []
    errors: dict[str, str] = {}
    meta: dict[str, Any] = {}
    t0 = time.perf_counter()
    for k, params in enumerate(cases):
        try:
            res = _call_case(func, {**fixed, **params}, timeout)
            vals = _reduce(res, metrics)
            conv = {}
            for name, v in vals.items():
                arr, dims, coords = _metric_value(name, v)
                if name in meta:
                    m_dims, m_shape, m_coords = meta[name]
                    if dims != m_dims or arr.shape != m_shape:
                        raise StudyError(
                            f"metric {name!r}: shape {arr.shape} with dims {dims} differs from {m_shape} {m_dims} "
                            f"of an earlier case; a metric must have the same shape in every case"
                        )
                    for cn, (_cd, cv) in coords.items():
                        if cn not in m_coords or not np.array_equal(m_coords[cn][1], cv):
                            raise StudyError(f"metric {name!r}: coordinate {cn!r} differs between cases")
                else:
                    meta[name] = (dims, arr.shape, coords)
                conv[name] = arr
            if per_case and per_case[0] is not None and set(conv) != set(per_case[0]):
                raise StudyError(f"the case returned metrics {sorted(conv)}, an earlier case {sorted(per_case[0])}")
            per_case.append(conv)
        except Exception as err:
            desc = f"case {start + k} {dict(params)!r}: {type(err).__name__}: {err}"
            if on_error == "raise" and not isinstance(err, _CaseTimeout):
                raise CaseError(desc) from err
            status[k] = FAILED
            errors[str(start + k)] = desc[:500]
            per_case.append(None)
    values: dict[str, np.ndarray] = {}
    ok = [c for c in per_case if c is not None]
    if ok:
        for name in ok[0]:
            dt = np.result_type(*[c[name] for c in ok])
            shape = meta[name][1]
            buf = np.empty((n, *shape), dtype=dt)
            buf[...] = _fill_value(dt)
            for k, c in enumerate(per_case):
                if c is not None:
                    buf[k] = c[name]
            values[name] = buf
    return {"start": start, "status": status, "values": values, "meta": meta, "errors": errors,
            "seconds": time.perf_counter() - t0}


def _fill_value(dt: np.dtype) -> Any:
    if dt.kind == "c":
        return complex(np.nan, np.nan)
    if dt.kind == "f":
        return np.nan
    if dt.kind == "b":
        return False
    return 0


