"""Parameter studies and Monte Carlo on dask (dynmass.studies).

Checks: a study's results equal a plain serial loop over the same cases (grid and
Monte Carlo, on a 2-worker LocalCluster); a worker killed mid-study (SIGKILL of a
worker process) still gives every case exactly once; an interrupted run resumed from
its zarr store does not recompute finished cases; complex metrics stay complex; the
statistics against closed forms / scipy; the built-in cases against independent
references (closed-form oscillator, FE model with scaled stiffness and damping).
"""

from __future__ import annotations

import logging
import math
import os
import signal
import sys
import threading
import time
from pathlib import Path

import matplotlib

matplotlib.use("Agg")

from typing import Any

import cloudpickle
import numpy as np
import pytest
import xarray as xr

import dynmass as dm
from dynmass import studies
from dynmass.errors import FileFormatError, InputTypeError
from dynmass.studies import Choice, Grid, LogNormal, LogUniform, Normal, Study, StudyError, Uniform

distributed = pytest.importorskip("distributed")

# worker processes get the case functions below by value (no need to import this file there)
cloudpickle.register_pickle_by_value(sys.modules[__name__])

CALLS_ENV = "DYNMASS_TEST_CALLS"


# ------------------------------------------------------------------ case functions used below
def _log_call(idx: float) -> None:
    path = os.environ.get(CALLS_ENV)
    if path:
        with open(path, "a") as fh:  # one short line per call, O_APPEND: safe across processes
            fh.write(f"{int(idx)}\n")


def rich_case(a: float, b: int, x: float = 0.0) -> dict:
    """Scalars, a complex array, a bool and a DataArray with DOF labels."""
    labels = [(201, 1), (201, 3), (4, 2)]
    return {
        "y": a + 2.0 * b + x,
        "z": np.array([a, b]) * (1.0 + 2.0j) + x,
        "flag": a > 1.0,
        "count": int(b) + 1,
        "accel": xr.DataArray(np.array([a, b, x]), dims=("output",), coords=studies.dof_coords(labels, "output")),
        "spec": xr.DataArray(a * np.arange(4.0), dims=("freq",), coords={"freq": np.array([1.0, 2.0, 4.0, 8.0])}),
    }


def slow_case(idx: float, delay: float = 0.0) -> dict:
    _log_call(idx)
    if delay:
        time.sleep(delay)
    return {"index": idx, "sq": idx * idx, "c": complex(idx, -idx)}


def failing_case(idx: float) -> dict:
    if int(idx) in (3, 7):
        raise ArithmeticError(f"bad case {idx}")
    return {"v": 10.0 * idx}


def hanging_case(idx: float) -> dict:
    if int(idx) == 2:
        time.sleep(20)  # "never" returns
    return {"v": idx}


def changing_keys(idx: float) -> dict:
    return {"a": idx} if idx < 2 else {"a": idx, "b": 2 * idx}


def changing_shape(idx: float) -> dict:
    return {"a": np.full(1 if idx < 2 else 2, idx)}


def turning_complex(idx: float) -> dict:
    return {"v": float(idx) if idx < 4 else complex(idx, 1.0)}


# ------------------------------------------------------------------ fixtures
@pytest.fixture(scope="module")
def threads_client():
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=False, dashboard_address=":0",
                                  silence_logs=logging.ERROR) as cluster, distributed.Client(cluster) as client:
        yield client


def _calls(path: Path) -> list[int]:
    return [int(v) for v in path.read_text().split()] if path.exists() else []


# ------------------------------------------------------------------ equals a plain serial loop
def test_grid_study_equals_serial_loop(threads_client, tmp_path):
    st = Study(rich_case, {"a": [0.0, 1.5, 2.0], "b": Grid([0, 1, 2, 3])})
    ds = st.run(client=threads_client, store=tmp_path / "g.zarr", batch_size=5)
    assert ds["y"].dims == ("a", "b") and ds.sizes == {"a": 3, "b": 4, "z_dim0": 2, "output": 3, "freq": 4}
    assert (ds["status"] == studies.DONE).all()
    for a in (0.0, 1.5, 2.0):
        for b in (0, 1, 2, 3):
            ref = rich_case(a, b)
            got = ds.sel(a=a, b=b)
            assert got["y"].item() == ref["y"]
            np.testing.assert_array_equal(got["z"].values, ref["z"])
            assert got["flag"].item() == ref["flag"] and got["count"].item() == ref["count"]
            np.testing.assert_array_equal(got["accel"].values, ref["accel"].values)
            np.testing.assert_array_equal(got["spec"].values, ref["spec"].values)
    assert ds["z"].dtype == np.complex128 and ds["flag"].dtype == bool and ds["count"].dtype.kind == "i"
    # labels as integer coordinates, the metric's own coordinate kept
    assert ds["output_node"].values.tolist() == [201, 201, 4]
    assert ds["output_component"].values.tolist() == [1, 3, 2]
    assert ds["freq"].values.tolist() == [1.0, 2.0, 4.0, 8.0]
    # the same study in this process (no dask) gives identical results
    xr.testing.assert_identical(ds, st.run(scheduler="serial", store=None, batch_size=5))


def test_monte_carlo_equals_serial_loop_and_is_reproducible(threads_client, tmp_path):
    params = {"a": Uniform(0.0, 3.0), "b": Choice([0, 1, 2], p=[0.2, 0.3, 0.5]), "x": Normal(0.0, 1.0)}
    st = Study(rich_case, params, ["y", "z", "accel"], n_cases=37, seed=11)
    ds = st.run(client=threads_client, store=tmp_path / "mc.zarr")
    assert ds["y"].dims == ("case",) and ds.sizes["case"] == 37
    for i, p in enumerate(st.cases()):
        ref = rich_case(**p)
        assert ds["a"].values[i] == p["a"] and ds["x"].values[i] == p["x"] and ds["b"].values[i] == p["b"]
        assert ds["y"].values[i] == ref["y"]
        np.testing.assert_array_equal(ds["z"].values[i], ref["z"])
        np.testing.assert_array_equal(ds["accel"].values[i], ref["accel"].values)
    assert set(ds.data_vars) == {"status", "y", "z", "accel"}  # metrics=list keeps these
    # reproducible: same seed -> the same draws; another seed -> others; a new parameter changes no other draw
    same = Study(rich_case, params, n_cases=37, seed=11).table()
    np.testing.assert_array_equal(same["a"], st.table()["a"])
    assert not np.allclose(Study(rich_case, params, n_cases=37, seed=12).table()["a"], same["a"])
    more = Study(rich_case, {**params, "extra": LogNormal(1.0, 0.1)}, n_cases=37, seed=11).table()
    np.testing.assert_array_equal(more["x"], same["x"])


def test_mixed_grid_and_monte_carlo_share_the_sample():
    st = Study(rich_case, {"b": [0, 1], "a": Uniform(0, 1), "x": 0.5}, n_cases=6, seed=2)
    assert st.dims == ("b", "case") and st.shape == (2, 6) and st.n_cases == 12
    ds = st.run(scheduler="serial", store=None)
    assert ds["y"].dims == ("b", "case")
    # common random numbers: both grid points see the same draws of a; the constant x is passed
    np.testing.assert_allclose(ds["y"].sel(b=1) - ds["y"].sel(b=0), 2.0, rtol=0, atol=1e-12)
    np.testing.assert_allclose(ds["y"].sel(b=0), ds["a"] + 0.5, rtol=0, atol=1e-12)


def test_distributions_follow_their_laws():
    from scipy import stats

    n = 3000
    st = Study(slow_case, {"idx": Uniform(0, 1), "delay": Normal(2.0, 0.5, low=1.0, high=3.5)}, n_cases=n, seed=5)
    t = st.table()
    assert stats.kstest(t["idx"], stats.uniform(0, 1).cdf).pvalue > 1e-3
    tn = stats.truncnorm((1.0 - 2.0) / 0.5, (3.5 - 2.0) / 0.5, loc=2.0, scale=0.5)
    assert stats.kstest(t["delay"], tn.cdf).pvalue > 1e-3
    assert t["delay"].min() >= 1.0 and t["delay"].max() <= 3.5
    lg = Study(slow_case, {"idx": LogNormal(2.0, 0.3), "delay": LogUniform(0.1, 10.0)}, n_cases=n, seed=5).table()
    assert stats.kstest(np.log(lg["idx"]), stats.norm(np.log(2.0), 0.3).cdf).pvalue > 1e-3
    assert stats.kstest(np.log10(lg["delay"]), stats.uniform(-1, 2).cdf).pvalue > 1e-3
    ch = Study(slow_case, {"idx": Choice([1, 2, 3], p=[0.5, 0.3, 0.2])}, n_cases=n, seed=1).table()["idx"]
    np.testing.assert_allclose([np.mean(ch == v) for v in (1, 2, 3)], [0.5, 0.3, 0.2], atol=0.03)
    # Latin hypercube: exactly one sample per equal-probability stratum
    lhs = Study(slow_case, {"idx": Uniform(0, 1, size=3)}, n_cases=50, seed=3, sampling="lhs").table()["idx"]
    assert lhs.shape == (50, 3)
    for j in range(3):
        assert sorted(np.floor(lhs[:, j] * 50).astype(int)) == list(range(50))


# ------------------------------------------------------------------ robustness: killed worker, interruption
def test_killed_worker_still_gives_every_case_once(tmp_path):
    calls = tmp_path / "calls.txt"
    st = Study(slow_case, {"idx": Grid(np.arange(40.0))}, fixed={"delay": 0.04})
    killed = []

    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=":0",
                                  silence_logs=logging.CRITICAL, env={CALLS_ENV: str(calls)}) as cluster, \
            distributed.Client(cluster) as client:

        def kill_one(done, total):
            if done >= 4 and not killed:
                pids = client.run(os.getpid)
                addr, pid = sorted(pids.items())[0]
                os.kill(pid, signal.SIGKILL)  # hard kill mid-study; the nanny restarts the process
                killed.append(addr)

        ds = st.run(client=client, store=tmp_path / "kill.zarr", batch_size=2, progress=kill_one)
    assert killed
    assert (ds["status"] == studies.DONE).all()
    np.testing.assert_array_equal(ds["index"].values, np.arange(40.0))
    np.testing.assert_array_equal(ds["sq"].values, np.arange(40.0) ** 2)
    np.testing.assert_array_equal(ds["c"].values, np.arange(40.0) * (1 - 1j))
    n_calls = _calls(calls)
    assert set(n_calls) == set(range(40)) and len(n_calls) >= 40  # a batch of the killed worker may run twice


class _Stop(Exception):
    pass


@pytest.mark.parametrize("where", ["serial", "dask"])
def test_interrupted_run_resumes_without_recomputing(where, threads_client, tmp_path, monkeypatch):
    calls1, calls2 = tmp_path / "calls1.txt", tmp_path / "calls2.txt"
    store = tmp_path / "resume.zarr"
    st = Study(slow_case, {"idx": Grid(np.arange(30.0))}, fixed={"delay": 0.002})
    kw = {"scheduler": "serial"} if where == "serial" else {"client": threads_client}

    def stop_after_two(done, total):
        if done >= 6:
            raise _Stop

    monkeypatch.setenv(CALLS_ENV, str(calls1))
    with pytest.raises(_Stop):
        st.run(store=store, batch_size=3, progress=stop_after_two, **kw)
    part = studies.load(store)
    done1 = set(np.flatnonzero(part["status"].values == studies.DONE))
    assert 6 <= len(done1) < 30 and part.attrs["n_done"] == len(done1)
    assert np.isnan(part["sq"].values[part["status"].values == studies.PENDING]).all()

    monkeypatch.setenv(CALLS_ENV, str(calls2))
    seen = []
    ds = st.run(store=store, progress=lambda d, t: seen.append(d), **kw)
    again = _calls(calls2)
    assert not done1 & set(again)  # finished cases are never recomputed
    assert set(again) == set(range(30)) - done1 and len(again) == 30 - len(done1)
    assert seen[0] == len(done1) and seen[-1] == 30
    np.testing.assert_array_equal(ds["sq"].values, np.arange(30.0) ** 2)
    # a third run has nothing to do
    monkeypatch.setenv(CALLS_ENV, str(tmp_path / "calls3.txt"))
    xr.testing.assert_identical(st.run(store=store, **kw), ds)
    assert _calls(tmp_path / "calls3.txt") == []


def test_store_of_another_study_is_refused(tmp_path):
    store = tmp_path / "s.zarr"
    Study(slow_case, {"idx": [1.0, 2.0]}).run(scheduler="serial", store=store)
    other = Study(slow_case, {"idx": [1.0, 3.0]})
    with pytest.raises(StudyError, match="another study"):
        other.run(scheduler="serial", store=store)
    ds = other.run(scheduler="serial", store=store, overwrite=True)
    assert ds["sq"].values.tolist() == [1.0, 9.0]
    import zarr

    zarr.open_group(tmp_path / "plain.zarr", mode="w").create_array("x", shape=(2,), dtype="f8")
    with pytest.raises(StudyError, match="not a dynmass study"):
        other.run(scheduler="serial", store=tmp_path / "plain.zarr")
    with pytest.raises(FileFormatError, match="not a dynmass study"):
        studies.load(tmp_path / "plain.zarr")



#: what ``studies.py`` before its split into a package (commit 91feb83) wrote into the store
#: of ``Study("sdof", {"zeta": [0.02, 0.05, 0.1]}, fixed={"n_freq": 50})``: the built-in case
#: named by its module path, and the fingerprint hashed with that name
OLD_SDOF_FUNC = "dynmass.studies:sdof_case"
OLD_SDOF_FINGERPRINT = "610160d671967a78bb6695f3a60b97139bd1f7a6d8b1379c9306d558f4e85473"


def test_store_written_with_the_old_fingerprint_resumes(tmp_path):
    import zarr

    st = Study("sdof", {"zeta": [0.02, 0.05, 0.1]}, fixed={"n_freq": 50})
    assert st.describe()["func"] == "case:sdof"  # built-ins are fingerprinted by their registry name
    assert OLD_SDOF_FINGERPRINT in st.accepted_fingerprints() and st.fingerprint() != OLD_SDOF_FINGERPRINT
    path = tmp_path / "old.zarr"
    st.run(scheduler="serial", store=path)
    group = zarr.open_group(str(path), mode="a")  # make it the store the old code wrote, its last case unfinished
    meta = dict(group.attrs["dynmass_study"])
    group.attrs["dynmass_study"] = {**meta, "name": OLD_SDOF_FUNC, "func": OLD_SDOF_FUNC, "fingerprint": OLD_SDOF_FINGERPRINT}
    status = group["status"]
    status[2] = studies.PENDING
    ds = Study("sdof", {"zeta": [0.02, 0.05, 0.1]}, fixed={"n_freq": 50}).run(scheduler="serial", store=path)
    assert (ds["status"] == studies.DONE).all()
    direct = studies.sdof_case(zeta=0.1, n_freq=50)  # the resumed case, recomputed: the direct call's values
    for key, value in direct.items():
        assert ds[key].sel(zeta=0.1).item() == value
    assert zarr.open_group(str(path), mode="r").attrs["dynmass_study"]["fingerprint"] == OLD_SDOF_FINGERPRINT
    other = Study("sdof", {"zeta": [0.02, 0.05, 0.2]}, fixed={"n_freq": 50})  # a different study still is refused
    with pytest.raises(StudyError, match="another study"):
        other.run(scheduler="serial", store=path)


def test_case_errors_raise_or_are_recorded(tmp_path):
    st = Study(failing_case, {"idx": Grid(np.arange(10.0))})
    store = tmp_path / "e.zarr"
    with pytest.raises(studies.CaseError, match=r"case 3 .*ArithmeticError: bad case 3"):
        st.run(scheduler="serial", store=store, batch_size=2)
    part = studies.load(store)
    assert part["status"].values[:3].tolist() == [1, 1, 0]  # the batches before the failure are kept
    ds = st.run(scheduler="serial", store=store, errors="skip")
    assert ds["status"].values.tolist() == [1, 1, 1, 2, 1, 1, 1, 2, 1, 1]
    assert np.isnan(ds["v"].values[[3, 7]]).all() and ds["v"].values[8] == 80.0
    assert "bad case 7" in ds.attrs["failures"]
    # summaries ignore the failed cases
    assert studies.summary(ds)["v"].sel(stat="max").item() == 90.0


def test_case_error_on_a_cluster_keeps_finished_batches(threads_client, tmp_path):
    st = Study(failing_case, {"idx": Grid(np.arange(10.0))})
    with pytest.raises(studies.CaseError, match="bad case"):
        st.run(client=threads_client, store=tmp_path / "e.zarr", batch_size=2, max_in_flight=1)
    assert studies.load(tmp_path / "e.zarr")["status"].values[:2].tolist() == [1, 1]
    ds = st.run(client=threads_client, store=tmp_path / "e.zarr", errors="skip")
    assert ds.attrs["n_failed"] == 2 and ds.attrs["n_done"] == 8
    assert st.last_run["cases"] == 8 and st.last_run["batches"] >= 2 and st.last_run["case_seconds"] >= 0
    assert 1 <= st.last_run["writes"] <= st.last_run["batches"]


@pytest.mark.parametrize("where", ["serial", "dask"])
def test_a_case_past_its_timeout_is_marked_failed(where, threads_client, tmp_path):
    kw = {"scheduler": "serial"} if where == "serial" else {"client": threads_client}
    st = Study(hanging_case, {"idx": Grid(np.arange(5.0))})
    t0 = time.perf_counter()
    ds = st.run(store=tmp_path / "t.zarr", batch_size=2, timeout=0.5, **kw)  # errors="raise": a timeout still does not abort
    assert time.perf_counter() - t0 < 15
    assert ds["status"].values.tolist() == [1, 1, 2, 1, 1]
    np.testing.assert_array_equal(ds["v"].values[[0, 1, 3, 4]], [0.0, 1.0, 3.0, 4.0])
    assert "case 2" in ds.attrs["failures"] and "timed out after 0.5 s" in ds.attrs["failures"]
    # a rerun does not try it again unless asked
    again = st.run(store=tmp_path / "t.zarr", timeout=0.5, **kw)
    assert st.last_run["cases"] == 0 and again["status"].values[2] == studies.FAILED
    cfg = studies.load_config(text=TOML + "\n").study  # the study file key
    assert studies.load_config(text=TOML.replace("seed = 3", "seed = 3\ntimeout_s = 2.5")).timeout == 2.5
    assert cfg is not None
    for bad, err in ((0, StudyError), (float("inf"), StudyError), ("1", InputTypeError)):
        with pytest.raises(err, match="timeout"):
            st.run(scheduler="serial", store=None, timeout=bad)
    with pytest.raises(FileFormatError, match="timeout_s"):
        studies.load_config(text=TOML.replace("seed = 3", "seed = 3\ntimeout_s = -1"))


@pytest.mark.parametrize("func, message", [(changing_keys, "same metrics"), (changing_shape, "same shape")])
def test_metrics_must_agree_across_batches_as_within_one(func, message, tmp_path):
    st = Study(func, {"idx": Grid(np.arange(6.0))})
    with pytest.raises(studies.CaseError, match=f"case 2 .*{message}"):
        st.run(scheduler="serial", store=tmp_path / "r.zarr", batch_size=2)
    ds = st.run(scheduler="serial", store=tmp_path / "s.zarr", batch_size=2, errors="skip")
    assert ds["status"].values.tolist() == [1, 1, 2, 2, 2, 2]
    assert set(ds.data_vars) == {"status", "a"} and message in ds.attrs["failures"]
    # the same rule within one batch
    ds1 = st.run(scheduler="serial", store=tmp_path / "t.zarr", batch_size=6, errors="skip")
    assert ds1["status"].values.tolist() == [1, 1, 2, 2, 2, 2]


WIDEN_STEPS = []


def test_an_interrupt_while_a_metric_is_widened_loses_nothing(tmp_path, monkeypatch):
    """Interrupt the study at every write into the store in turn: a case marked done always holds its value."""
    import zarr

    real = zarr.Array.__setitem__
    st = Study(turning_complex, {"idx": Grid(np.arange(6.0))})
    ref = np.array([turning_complex(i)["v"] for i in range(6)], dtype=complex)
    k = 0
    while True:
        k += 1
        store = tmp_path / f"w{k}.zarr"
        count = [0]

        def interrupting(self, sel, value, _count=count, _k=k):
            _count[0] += 1
            if _count[0] == _k:
                raise _Stop
            return real(self, sel, value)

        monkeypatch.setattr(zarr.Array, "__setitem__", interrupting)
        try:
            st.run(scheduler="serial", store=store, batch_size=2, write_interval=0)  # each batch written alone
            finished = True
        except _Stop:
            finished = False
        monkeypatch.setattr(zarr.Array, "__setitem__", real)
        if store.exists() and (store / "zarr.json").exists():
            try:
                part = studies.load(store)
            except FileFormatError:
                part = None
            if part is not None and "v" in part:
                done = part["status"].values == studies.DONE
                np.testing.assert_array_equal(part["v"].values[done], ref[done], err_msg=f"k={k}")
            ds = st.run(scheduler="serial", store=store)
            assert (ds["status"] == studies.DONE).all()
            np.testing.assert_array_equal(ds["v"].values, ref)
            assert not [n for n in zarr.open_group(store).array_keys() if n.endswith(".widened")]
        if finished:
            break
    assert k > 10


LOCK_HOLDER = """
import sys, time
import cloudpickle
from dynmass.studies import Study, Grid
def case(idx):
    with open(sys.argv[2], "a") as fh:
        fh.write(f"{int(idx)}\\n")
    time.sleep(0.15)
    return {"sq": idx * idx}
Study(case, {"idx": Grid([float(i) for i in range(12)])}, name="locked").run(scheduler="serial", store=sys.argv[1], batch_size=1)
"""


def test_a_second_run_on_a_store_in_use_is_refused(tmp_path):
    import subprocess

    store, calls = tmp_path / "s.zarr", tmp_path / "calls.txt"
    env = {**os.environ, "PYTHONPATH": str(Path(dm.__file__).parents[1])}
    proc = subprocess.Popen([sys.executable, "-c", LOCK_HOLDER, str(store), str(calls)], env=env)
    try:
        t0 = time.monotonic()
        while not calls.exists() and time.monotonic() - t0 < 120:
            time.sleep(0.05)
        assert calls.exists()
        st = Study(slow_case, {"idx": Grid(np.arange(12.0))})
        for kw in ({}, {"overwrite": True}):
            with pytest.raises(StudyError, match=rf"in use by another study run \(process {proc.pid}"):
                st.run(scheduler="serial", store=store, **kw)
    finally:
        assert proc.wait(timeout=300) == 0
    assert sorted(_calls(calls)) == list(range(12))  # the first run was not disturbed
    ds = studies.load(store)
    assert (ds["status"] == studies.DONE).all() and ds["sq"].values.tolist() == [float(i * i) for i in range(12)]
    # the lock is released with the run: the same store can be used again
    assert Study(slow_case, {"idx": [1.0]}).run(scheduler="serial", store=store, overwrite=True)["sq"].item() == 1.0


def test_complex_metrics_are_never_truncated(tmp_path):
    store = tmp_path / "c.zarr"
    ds = Study(turning_complex, {"idx": Grid(np.arange(8.0))}).run(scheduler="serial", store=store, batch_size=2)
    assert ds["v"].dtype == np.complex128
    np.testing.assert_array_equal(ds["v"].values[:4], np.arange(4.0))
    np.testing.assert_array_equal(ds["v"].values[4:], np.arange(4.0, 8.0) + 1j)
    flat = xr.open_zarr(store, consolidated=False)  # the store itself: flat over case, complex kept
    assert flat["v"].dtype == np.complex128 and flat["v"].values[5] == 5 + 1j


def test_scheduler_address_from_environment(monkeypatch, tmp_path):
    with distributed.LocalCluster(n_workers=1, threads_per_worker=1, processes=False, dashboard_address=":0",
                                  silence_logs=logging.ERROR) as cluster:
        monkeypatch.setenv("DASK_SCHEDULER_ADDRESS", cluster.scheduler_address)
        ds = Study(slow_case, {"idx": [1.0, 2.0, 3.0]}).run(store=None)
        assert ds["sq"].values.tolist() == [1.0, 4.0, 9.0]
        assert any(str(p).startswith("dynmass-study") for p in cluster.scheduler.task_prefixes)


# ------------------------------------------------------------------ statistics against references
def test_sensitivity_closed_forms():
    # full factorial of an additive function: first-order shares Var(a) / Var(y) exactly
    ds = Study(lambda a, b: {"y": a + 2.0 * b, "c": 1.0}, {"a": [0.0, 1.0, 2.0], "b": [0.0, 1.0]}).run(
        scheduler="serial", store=None)
    s = studies.sensitivity(ds)
    np.testing.assert_allclose(s["y"].values, [0.4, 0.6], rtol=1e-12)  # (2/3) / (5/3), 1 / (5/3)
    assert np.isnan(s["c"].values).all()  # a constant metric has no sensitivity
    # Monte Carlo of a linear function: standardised regression coefficients b_i std(x_i) / std(y)
    st = Study(lambda a, b, c: {"y": 3.0 * a - b}, {"a": Uniform(0, 1), "b": Normal(0, 1), "c": Uniform(0, 1)},
               n_cases=400, seed=4)
    mc = st.run(scheduler="serial", store=None)
    src = studies.sensitivity(mc, method="src")["y"]
    y = mc["y"].values
    np.testing.assert_allclose(src.sel(parameter="a"), 3.0 * mc["a"].std() / y.std(), rtol=1e-9)
    np.testing.assert_allclose(src.sel(parameter="b"), -mc["b"].std() / y.std(), rtol=1e-9)
    assert abs(src.sel(parameter="c")) < 1e-9
    from scipy.stats import spearmanr

    rho = studies.sensitivity(mc)["y"]
    for p in "abc":
        np.testing.assert_allclose(rho.sel(parameter=p), spearmanr(mc[p].values, y).statistic, rtol=1e-12, atol=1e-14)


def test_summary_percentiles_and_vector_parameters():
    n = 2000
    st = Study(lambda u: {"m": u[0], "v": np.array(u) * 2.0, "flag": u[1] > 0.75},
               {"u": Uniform(0, 1, size=2)}, n_cases=n, seed=9, sampling="lhs")
    ds = st.run(scheduler="serial", store=None)
    assert ds["u"].dims == ("case", "u_index")
    s = studies.summary(ds)
    assert list(s["stat"].values) == ["mean", "std", "min", "P50", "P95", "P99", "max"]
    m = ds["m"].values
    np.testing.assert_allclose(s["m"].sel(stat=["P50", "P95", "P99"]).values, np.percentile(m, [50, 95, 99]), rtol=1e-12)
    np.testing.assert_allclose(s["m"].sel(stat="P95").item(), 0.95, atol=1.0 / n)  # LHS: within one stratum
    np.testing.assert_allclose(s["v"].sel(stat="max").values, 2.0 * ds["u"].max("case").values)
    np.testing.assert_allclose(s["flag"].sel(stat="mean").item(), 0.25, atol=1.0 / n)
    sens = studies.sensitivity(ds)
    assert list(sens["parameter"].values) == ["u[0]", "u[1]"]
    np.testing.assert_allclose(sens["m"].values, [1.0, 0.0], atol=0.06)
    pct = studies.percentiles(ds, q=(10, 90), metrics="m")
    np.testing.assert_allclose(pct["m"].values, np.percentile(m, [10, 90]), rtol=1e-12)


def test_plots_and_report(tmp_path):
    import matplotlib.pyplot as plt

    st = Study(rich_case, {"b": [0, 1], "a": Uniform(0, 2), "x": Normal(0, 0.1)}, n_cases=30, seed=1)
    ds = st.run(scheduler="serial", store=None)
    for fig in (p.figure for p in (studies.plot_envelope(ds, "spec"), studies.plot_envelope(ds, "y", x="b"),
                                   studies.plot_histogram(ds, "y"), studies.plot_scatter(ds, "y", "a"),
                                   studies.plot_sensitivity(ds))):
        assert fig.axes
        plt.close(fig)
    with pytest.raises(StudyError, match="not a dimension"):
        studies.plot_envelope(ds, "y", x="freq")
    html = studies.write_report(ds, tmp_path / "r.html").read_text()
    assert "Summary over the cases" in html and html.count("<img") >= 5


# ------------------------------------------------------------------ built-in cases against references
def test_sdof_case_against_closed_form():
    ds = Study("sdof", {"zeta": [0.02, 0.05, 0.1]}, fixed={"freq": 12.0, "fmin": 5.0, "fmax": 30.0, "n_freq": 20000}).run(
        scheduler="serial", store=None)
    for z in (0.02, 0.05, 0.1):
        r2 = (np.sqrt(1 + 8 * z * z) - 1) / (4 * z * z)
        t = abs((1 + 2j * z * np.sqrt(r2)) / (1 - r2 + 2j * z * np.sqrt(r2)))
        got = ds.sel(zeta=z)
        # the grid peak is below the true peak by at most ~(half a line step / zeta)^2
        assert t * (1 - 2e-5) < got["peak_transmissibility"].item() <= t * (1 + 1e-12)
        np.testing.assert_allclose(got["peak_freq"].item(), 12.0 * np.sqrt(r2), rtol=2e-3)
        # complex reaction at resonance: m a (1 + 2 i z) / (2 i z), with a = 1 m/s^2, m = 100 kg
        np.testing.assert_allclose(got["force_at_fn"].item(), 100 * (1 + 2j * z) / (2j * z), rtol=1e-12)


def test_scaled_spacecraft_equals_fe_with_scaled_stiffness_and_damping():
    c, d = 1.07, 1.6  # frequency factor, damping factor
    cb = studies.scaled_spacecraft(damping_scale=d, freq_shift=c - 1.0)
    fe = dm.examples.spacecraft_fe()
    # K -> c^2 K scales every fixed-interface frequency by c; C -> d c C then scales zeta by d (C = b K)
    ref = dm.FEModel(fe.M, c * c * fe.K, d * c * fe.C, fe.dofs)
    f = np.geomspace(2.0, 300.0, 500)
    s_ref = ref.dynamic_mass(f, cb.boundary).data
    s = cb.dynamic_mass(f).data
    assert np.max(np.abs(s - s_ref)) < 1e-8 * np.max(np.abs(s_ref))
    base = dm.examples.spacecraft()
    np.testing.assert_allclose(cb.freq, c * base.freq, rtol=1e-14)
    np.testing.assert_allclose(cb.effective_mass().per_mode, base.effective_mass().per_mode, rtol=1e-12, atol=1e-12)
    # per band: modes below 40 Hz get 0.5, the others 2
    cb2 = studies.scaled_spacecraft(damping_scale=[0.5, 2.0], bands=[0.0, 40.0, np.inf])
    np.testing.assert_allclose(cb2.zeta, base.zeta * np.where(base.freq < 40.0, 0.5, 2.0), rtol=1e-14)


def test_sine_test_case_against_a_direct_sine_test():
    ex = dm.examples
    f = np.geomspace(5.0, 100.0, 120)
    res = dm.sine_test(ex.shaker_survey(), ex.spacecraft(), ex.TABLE_DOFS, ex.DRIVE, (13, 3), dm.SineProfile.from_g([5, 100], 0.5), f,
                                fixture=ex.survey_fixture())
    m = studies.sine_test_case(level=0.5 * dm.G, n_freq=120, spectra=True)
    mom = np.abs(res.interface_force[:, 3:5]).max(axis=1)
    np.testing.assert_allclose(m["max_interface_moment"], mom.max(), rtol=1e-12)
    np.testing.assert_allclose(m["moment_spectrum"].values, mom, rtol=1e-12)
    np.testing.assert_allclose(m["max_drive_force"], np.abs(res.drive_force).max(), rtol=1e-12)
    assert m["notch_depth_db"] == 0.0 and not m["abort"]
    # the response is linear in the level; more damping lowers the peak moment
    m2 = studies.sine_test_case(level=1.0 * dm.G, n_freq=120)
    np.testing.assert_allclose(m2["max_interface_moment"], 2 * m["max_interface_moment"], rtol=1e-10)
    assert studies.sine_test_case(damping_scale=2.0, n_freq=120)["max_interface_moment"] < m2["max_interface_moment"]
    # a moment limit notches the level: the deepest notch brings the peak moment down to the limit
    lim = 0.5 * m2["max_interface_moment"]
    m3 = studies.sine_test_case(level=1.0 * dm.G, n_freq=120, moment_limit=lim)
    np.testing.assert_allclose(m3["max_interface_moment"], lim, rtol=1e-9)
    assert m3["notch_depth_db"] > 0 and m3["n_notches"] >= 1


def test_closed_loop_case_against_a_direct_simulation():
    from dynmass import timedomain as td
    from dynmass.examples.setups import example_setup

    plant, shaker, ctrl = example_setup(f_start=20.0, f_end=21.0, rate=4.0, level_g=1.0, n_modes=12, limits=True)
    p, c = td.Case(damping=0.5, rate=8.0, compression=0.1).apply(plant, ctrl)
    ref = td.simulate(p, shaker, c, 2000.0, progress=False, record=["C1"]).metrics
    ds = Study("closed_loop", {"damping_scale": [0.5, 1.0]},
               fixed={"sweep_rate": 8.0, "compression": 0.1, "f_start": 20.0, "f_end": 21.0}).run(
        scheduler="serial", store=None)
    got = ds.sel(damping_scale=0.5)
    for k in ("max_overshoot_db", "rms_error_db", "max_limit_db", "aborted"):
        np.testing.assert_allclose(got[k].item(), ref[k], rtol=1e-12, atol=1e-12)
    assert ds["abort"].dtype == bool


def test_sine_test_monte_carlo_on_two_workers(threads_client, tmp_path):
    st = Study("sine_test", {"damping_scale": LogNormal(1.0, 0.3, size=2), "freq_shift": Normal(0.0, 0.03)},
               n_cases=8, seed=3, fixed={"n_freq": 80, "bands": [0.0, 40.0, float("inf")], "spectra": True})
    ds = st.run(client=threads_client, store=tmp_path / "sine.zarr")
    for i in (0, 5):
        ref = studies.sine_test_case(**st.case(i), **st.fixed)
        assert ds["max_interface_moment"].values[i] == ref["max_interface_moment"]
        np.testing.assert_array_equal(ds["peak_accel"].values[i], ref["peak_accel"].values)
    assert ds["output_node"].values.tolist()[:3] == [201, 201, 201]
    assert ds["moment_spectrum"].dims == ("case", "freq")
    env = studies.summary(ds, "moment_spectrum")["moment_spectrum"]
    assert (env.sel(stat="P95") <= env.sel(stat="max") + 1e-9).all()


# ------------------------------------------------------------------ study files and the command line
TOML = """
[study]
case = "sdof"
name = "oscillator damping"
n_cases = 12
seed = 3
sampling = "lhs"
metrics = ["peak_transmissibility", "force_at_fn"]

[study.fixed]
n_freq = 500

[study.parameters]
freq = { values = [8.0, 12.0] }
zeta = { distribution = "loguniform", low = 0.01, high = 0.1 }
mass = 50.0
"""


def test_load_config():
    cfg = studies.load_config(text=TOML)
    st = cfg.study
    assert st.dims == ("freq", "case") and st.n_cases == 24 and st.fixed == {"n_freq": 500, "mass": 50.0}
    assert isinstance(st.parameters["zeta"], LogUniform) and st.sampling == "lhs" and cfg.store == "study.zarr"
    ref = Study(studies.sdof_case, {"freq": [8.0, 12.0], "zeta": LogUniform(0.01, 0.1), "mass": 50.0},
                ["peak_transmissibility", "force_at_fn"], n_cases=12, seed=3, sampling="lhs", fixed={"n_freq": 500})
    assert ref.fingerprint() == st.fingerprint()
    for bad, msg in [(TOML.replace("seed = 3", "seed = 3\nsed = 4"), "sed"),
                     (TOML.replace('low = 0.01', 'lo = 0.01'), "zeta"),
                     (TOML.replace('case = "sdof"', 'case = "nope"'), "unknown case"),
                     ("[study\n", "invalid TOML"),
                     (TOML.replace("[study]", "[studies]"), "study")]:
        with pytest.raises(FileFormatError, match=msg):
            studies.load_config(text=bad)


def test_cli_study(tmp_path):
    from typer.testing import CliRunner

    from dynmass.cli import app

    path = tmp_path / "study.toml"
    path.write_text(TOML)
    out = tmp_path / "out"
    r = CliRunner().invoke(app, ["study", str(path), "--scheduler", "serial", "--out", str(out)])
    assert r.exit_code == 0, r.output
    assert "peak_transmissibility" in r.output and (out / "report.html").exists()
    ds = studies.load(out / "study.zarr")
    assert ds.attrs["n_done"] == 24 and ds["force_at_fn"].dtype == np.complex128
    # a rerun resumes (nothing left to do) on a 2-worker local cluster
    r = CliRunner().invoke(app, ["study", str(path), "--workers", "2", "--out", str(out)])
    assert r.exit_code == 0, r.output
    bad = tmp_path / "bad.toml"
    bad.write_text(TOML.replace("seed = 3", "seeds = 3"))
    r = CliRunner().invoke(app, ["study", str(bad), "--scheduler", "serial", "--out", str(out)])
    assert r.exit_code != 0 and "seeds" in r.output


def test_study_file_cannot_name_code_to_run(tmp_path):
    """A study file is data: ``case = "subprocess:run"`` with shell arguments is refused (exit 2)."""
    from typer.testing import CliRunner

    from dynmass.cli import app

    marker = tmp_path / "pwned"
    path = tmp_path / "evil.toml"
    path.write_text(f"""
[study]
case = "subprocess:run"
[study.fixed]
args = "touch {marker}"
shell = true
[study.parameters]
check = {{ values = [false, true] }}
""")
    r = CliRunner().invoke(app, ["study", str(path), "--scheduler", "serial", "--out", str(tmp_path / "out")])
    assert r.exit_code == 2, r.output
    assert "error:" in r.output and "case:" in r.output and "module path" in r.output
    assert not marker.exists() and not (tmp_path / "out" / "study.zarr").exists()
    for name in ("os:system", "builtins:eval", "dynmass.studies:sdof_case", "subprocess.run"):
        with pytest.raises(FileFormatError, match="case"):
            studies.load_config(text=TOML.replace('case = "sdof"', f'case = "{name}"'))
    # the caller's Python code may offer its own functions; a callable is passed directly
    studies.register_case("test_twice", lambda freq, zeta, mass, n_freq: {"peak_transmissibility": 2.0 * freq,
                                                                         "force_at_fn": 1j * zeta})
    st = studies.load_config(text=TOML.replace('case = "sdof"', 'case = "test_twice"')).study
    ds = st.run(scheduler="serial", store=None)
    np.testing.assert_array_equal(ds["peak_transmissibility"].sel(freq=12.0).values, 24.0)
    assert Study(slow_case, {"idx": [2.0]}).run(scheduler="serial", store=None)["sq"].item() == 4.0
    with pytest.raises(StudyError, match="built-in"):
        studies.register_case("sdof", slow_case)


def nan_case(idx: float) -> dict:
    return {"v": float("nan") if int(idx) % 10 == 9 else float(idx), "ok": 1.0}


def always_failing(idx: float) -> dict:
    raise ArithmeticError(f"no result for {idx}")


def test_nan_results_are_counted_and_reported(tmp_path):
    """100 cases, 10 return NaN: the statistics say they are over 90 cases and count the 10 NaN."""
    ds = Study(nan_case, {"idx": Grid(np.arange(100.0))}).run(scheduler="serial", store=tmp_path / "n.zarr")
    s = studies.summary(ds)
    finite = np.array([i for i in range(100) if i % 10 != 9], float)
    assert s["v"].sel(stat="max").item() == finite.max() and s["v"].sel(stat="mean").item() == pytest.approx(finite.mean())
    assert s["v"].attrs["n_nan"] == 10 and s["v"].attrs["n_used"] == 90
    assert s["ok"].attrs["n_nan"] == 0 and s["ok"].attrs["n_used"] == 100
    assert ds["v"].attrs["n_nan"] == 10 and ds["ok"].attrs["n_nan"] == 0
    header, rows = studies._summary_rows(ds)
    row = dict(zip(header, rows[0]))
    assert row["cases"] == "90" and row["NaN"] == "10" and "over the 90 finite cases" in row["note"]
    html = studies.write_report(ds, tmp_path / "r.html").read_text()
    assert "returned NaN" in html and "constant = 1" in html
    ds.drop_attrs(deep=False).to_netcdf(tmp_path / "n.nc")
    assert xr.open_dataset(tmp_path / "n.nc")["v"].attrs["n_nan"] == 10


def test_cli_study_exits_1_when_every_case_failed(tmp_path):
    from typer.testing import CliRunner

    from dynmass.cli import app

    studies.register_case("test_always_failing", always_failing)
    path = tmp_path / "f.toml"
    path.write_text('[study]\ncase = "test_always_failing"\nerrors = "skip"\n[study.parameters]\nidx = { values = [1.0, 2.0] }\n')
    r = CliRunner().invoke(app, ["study", str(path), "--scheduler", "serial", "--out", str(tmp_path / "o"), "--no-report"])
    assert r.exit_code == 1, r.output
    assert "error: every case failed (2 failed" in r.output


def test_report_of_a_constant_metric_and_histograms_per_grid_level(tmp_path):
    import matplotlib.pyplot as plt

    # a metric equal in every case up to round-off (a moment held at its notching limit): no finite bins
    st = Study(lambda b, a: {"y": 10.0 * b + a, "held": 8000.0 * (1.0 + (a > 0.5) * 2.2e-16)},
               {"b": [1.0, 2.0], "a": Uniform(0, 1)}, n_cases=40, seed=2)
    ds = st.run(scheduler="serial", store=None)
    assert np.ptp(ds["held"].values) > 0  # not exactly constant
    html = studies.write_report(ds, tmp_path / "r.html").read_text()
    assert "constant = 8000" in html
    drawn = studies.plot_histogram(ds, "held")
    fig, ax = drawn.figure, drawn.ax
    assert "constant = 8000" in ax.get_title()
    plt.close(fig)
    # the grid parameter b separates two populations: one histogram and its percentiles per level
    drawn = studies.plot_histogram(ds, "y", q=(50,))
    fig, ax = drawn.figure, drawn.ax
    p50 = sorted(line.get_xdata()[0] for line in ax.get_lines())
    ref = sorted(np.percentile(ds["y"].sel(b=b).values, 50) for b in (1.0, 2.0))
    np.testing.assert_allclose(p50, ref, rtol=1e-12)
    assert "per b" in ax.get_title()
    plt.close(fig)


# ------------------------------------------------------------------ bad input
@pytest.mark.parametrize(
    "make, err, msg",
    [
        (lambda: Grid([]), StudyError, "at least one"),
        (lambda: Grid([1.0, 1.0]), StudyError, "unique"),
        (lambda: Grid([1.0, "a"]), InputTypeError, "all numbers or all strings"),
        (lambda: Grid("abc"), InputTypeError, "sequence"),
        (lambda: Uniform(2.0, 1.0), StudyError, "high > low"),
        (lambda: Uniform(0.0, float("nan")), StudyError, "finite"),
        (lambda: Normal(0.0, 0.0), StudyError, "std > 0"),
        (lambda: LogNormal(-1.0, 0.2), StudyError, "median > 0"),
        (lambda: LogUniform(0.0, 1.0), StudyError, "0 < low"),
        (lambda: Choice([1, 2], p=[0.5, 0.6]), StudyError, "summing to 1"),
        (lambda: Uniform(0, 1, size=0), InputTypeError, "size"),
        (lambda: Study(slow_case, {"idx": Uniform(0, 1)}), StudyError, "n_cases"),
        (lambda: Study(slow_case, {"idx": [1.0]}, n_cases=3), StudyError, "only for random"),
        (lambda: Study(slow_case, {"not valid": [1.0]}), InputTypeError, "identifiers"),
        (lambda: Study(slow_case, {"case": [1.0]}), StudyError, "reserved"),
        (lambda: Study(slow_case, {"idx": 1.0}), StudyError, "at least one parameter"),
        (lambda: Study(slow_case, {"idx": {1, 2}}), InputTypeError, "parameters"),
        (lambda: Study(42, {"idx": [1.0]}), InputTypeError, "callable"),
        (lambda: Study("nope", {"idx": [1.0]}), StudyError, "unknown case"),
        (lambda: Study("math:nothing", {"idx": [1.0]}), StudyError, "looks like a module path"),
        (lambda: Study(slow_case, {"idx": [1.0]}, sampling="sobol"), StudyError, "sampling"),
        (lambda: Study(slow_case, {"idx": [1.0]}, metrics=3), InputTypeError, "metrics"),
        (lambda: Study(slow_case, {"idx": [1.0]}, metrics=["idx"]), StudyError, "also parameters"),
        (lambda: Study(slow_case, {"idx": [1.0]}).run(scheduler="serial", store=None, errors="ignore"), StudyError, "errors"),
        (lambda: Study(slow_case, {"idx": [1.0]}).run(scheduler="serial", store=None, batch_size=0), InputTypeError, "batch_size"),
        (lambda: Study(slow_case, {"idx": [1.0]}, metrics=["nope"]).run(scheduler="serial", store=None), StudyError, "no key 'nope'"),
        (lambda: Study(lambda idx: {"s": "text"}, {"idx": [1.0]}).run(scheduler="serial", store=None), StudyError, "expected numbers"),
        (lambda: Study(lambda idx: {"s": np.ones(int(idx))}, {"idx": [1.0, 2.0]}).run(scheduler="serial", store=None),
         StudyError, "same shape"),
        (lambda: Study(lambda idx: 3.0, {"idx": [1.0]}).run(scheduler="serial", store=None), StudyError, "not a dict"),
        (lambda: studies.per_mode_values([1.0, 2.0], [1.0, 2.0, 3.0]), StudyError, "one per mode"),
        (lambda: studies.per_mode_values([1.0], [5.0], bands=[10.0, 20.0]), StudyError, "outside the bands"),
        (lambda: studies.scaled_spacecraft(freq_shift=-1.5), StudyError, "freq_shift"),
        (lambda: studies.sensitivity(xr.Dataset()), StudyError, "Dataset of a study"),
    ],
)
def test_bad_input(make, err, msg):
    with pytest.raises(err, match=msg):
        make()


def test_per_mode_values():
    fn = [5.0, 30.0, 80.0]
    np.testing.assert_array_equal(studies.per_mode_values(2.0, fn), [2.0, 2.0, 2.0])
    np.testing.assert_array_equal(studies.per_mode_values([1.0, 2.0], fn, bands=[0, 20, np.inf]), [1.0, 2.0, 2.0])
    np.testing.assert_array_equal(studies.per_mode_values([1.0, 2.0, 3.0], fn), [1.0, 2.0, 3.0])


def test_string_grid_and_repr():
    st = Study(lambda mode, x: {"y": x * (2.0 if mode == "hi" else 1.0)}, {"mode": ["lo", "hi"], "x": [1.0, 3.0]})
    ds = st.run(scheduler="serial", store=None, progress=True)
    assert ds["y"].sel(mode="hi", x=3.0).item() == 6.0 and list(ds["mode"].values) == ["lo", "hi"]
    assert "4 cases" in repr(st)
    assert studies.sensitivity(ds)["y"].sel(parameter="x").item() > 0.5


def dying_case(idx: float) -> dict:
    _log_call(idx)
    if int(idx) == 3:
        os._exit(13)  # kills the worker process, as a segfault or an OOM kill would
    return {"v": 2.0 * idx}


def test_a_case_that_kills_its_worker_is_marked_failed_and_the_study_completes(tmp_path):
    import dask

    calls = tmp_path / "calls.txt"
    store = tmp_path / "k.zarr"
    st = Study(dying_case, {"idx": Grid(np.arange(8.0))})
    with dask.config.set({"distributed.scheduler.allowed-failures": 0}), \
            distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=":0",
                                     silence_logs=logging.CRITICAL, env={CALLS_ENV: str(calls)}) as cluster, \
            distributed.Client(cluster) as client:
        # errors="raise": the dying case does not abort it.  Run under a watchdog: a study waiting for workers
        # that never come back must fail this test, not hang the suite.
        box: dict[str, Any] = {}
        runner = threading.Thread(target=lambda: box.update(ds=st.run(client=client, store=store, batch_size=2)),
                                  daemon=True)
        runner.start()
        runner.join(timeout=600)
        if runner.is_alive():
            pytest.fail("the study did not complete within 600 s after its worker was killed")
        ds = box["ds"]
        assert ds["status"].values.tolist() == [1, 1, 1, 2, 1, 1, 1, 1]
        np.testing.assert_array_equal(ds["v"].values[[0, 1, 2, 4, 5, 6, 7]], 2.0 * np.array([0, 1, 2, 4, 5, 6, 7.0]))
        assert "case 3" in ds.attrs["failures"] and "killed its worker" in ds.attrs["failures"]
        n_calls = len(_calls(calls))
        # a rerun does not try it again (and so does not die the same way) unless asked
        again = st.run(client=client, store=store)
        assert st.last_run["cases"] == 0 and len(_calls(calls)) == n_calls and again["status"].values[3] == studies.FAILED


def test_a_study_file_reads_through_the_one_loader_as_kind_study(tmp_path):
    """dm.io.load_study (the loader of dynmass run) reads a legacy [study] file, and one with
    kind = "study", as the parameter study load_config (dynmass study) gives: the same fingerprint."""
    legacy = tmp_path / "legacy.toml"
    legacy.write_text(TOML)
    explicit = tmp_path / "explicit.toml"
    explicit.write_text('kind = "study"\n' + TOML)
    want = studies.load_config(legacy)
    for path in (legacy, explicit):
        cfg = dm.io.load_study(path)
        assert cfg.kind == "study" and cfg.source == path.resolve()
        assert cfg.study.fingerprint() == want.study.fingerprint() and cfg.store == want.store
    assert dm.io.parse_study({"kind": "study", **__import__("tomllib").loads(TOML)}).study.fingerprint() == want.study.fingerprint()
    with pytest.raises(FileFormatError, match="dynmass study"):
        dm.io.run_study(legacy, tmp_path / "out")
    assert not (tmp_path / "out").exists()


# ------------------------------------------------------------------ the client's writes and the task sizes (issue 22)
def test_buffered_writes_give_the_same_store_as_writing_each_batch(threads_client, tmp_path):
    """Few large writes (default) and one write per batch leave identical stores, equal to a plain loop."""
    st = Study(rich_case, {"a": Uniform(0.0, 3.0), "b": Choice([0, 1, 2]), "x": Normal(0.0, 1.0)}, n_cases=23, seed=5)
    ds = st.run(client=threads_client, store=tmp_path / "buffered.zarr")
    buffered = dict(st.last_run)
    each = st.run(client=threads_client, store=tmp_path / "each.zarr", write_interval=0)
    assert st.last_run["writes"] == st.last_run["batches"] > buffered["writes"] >= 1
    xr.testing.assert_identical(ds, each)
    xr.testing.assert_identical(ds, studies.load(tmp_path / "each.zarr"))
    for i, p in enumerate(st.cases()):
        ref = rich_case(**p)
        assert ds["y"].values[i] == ref["y"]
        np.testing.assert_array_equal(ds["z"].values[i], ref["z"])
        np.testing.assert_array_equal(ds["accel"].values[i], ref["accel"].values)
    assert buffered["client_cpu_seconds"] > 0 and buffered["write_seconds"] > 0


def test_an_interrupt_in_a_write_of_many_metrics_marks_none_of_its_cases_done(tmp_path, monkeypatch):
    """The metrics of a write go to zarr together; one failing leaves the cases pending, and a rerun completes."""
    from zarr.core.array import AsyncArray

    real = AsyncArray.setitem
    calls = [0]

    async def failing(self, *args, **kwargs):
        calls[0] += 1
        if calls[0] == 3:
            raise _Stop
        return await real(self, *args, **kwargs)

    st = Study(slow_case, {"idx": Grid(np.arange(10.0))})
    store = tmp_path / "m.zarr"
    monkeypatch.setattr(AsyncArray, "setitem", failing)
    with pytest.raises(_Stop):
        st.run(scheduler="serial", store=store, batch_size=5, write_interval=0)
    monkeypatch.setattr(AsyncArray, "setitem", real)
    part = studies.load(store)
    assert calls[0] >= 3 and (part["status"].values != studies.DONE).all()
    ds = st.run(scheduler="serial", store=store)
    assert (ds["status"] == studies.DONE).all()
    np.testing.assert_array_equal(ds["sq"].values, np.arange(10.0) ** 2)
    np.testing.assert_array_equal(ds["c"].values, np.arange(10.0) * (1 - 1j))


def test_tasks_cover_every_case_to_run_once_and_shrink_towards_the_end():
    from dynmass.studies.engine import TASK_SECONDS, _Tasks

    finished = np.zeros(200, bool)
    finished[[0, 1, 50, 51, 52, 199]] = True
    tasks = _Tasks(finished, 2, None)
    got, sizes = [], []
    while (ab := tasks.next()) is not None:
        a, b = ab
        assert not finished[a:b].any() and b > a  # never spans a finished case
        got += list(range(a, b))
        sizes.append(b - a)
        tasks.observe({"seconds": 0.01 * (b - a), "status": np.ones(b - a)})  # 10 ms per case
    assert sorted(got) == list(np.flatnonzero(~finished)) and len(set(got)) == len(got)
    assert sizes[0] == 1  # a single case until a case time is known
    assert max(sizes) <= math.ceil(TASK_SECONDS / 0.01)  # ~0.5 s of case time per task
    assert sizes[-1] == 1 and sizes[-1] < max(sizes)  # guided: the last tasks are short
    fixed = _Tasks(np.zeros(10, bool), 2, 4)
    assert [fixed.next(), fixed.next(), fixed.next(), fixed.next()] == [(0, 4), (4, 8), (8, 10), None]


def big_constant_case(idx: float, table: np.ndarray) -> dict:
    return {"v": float(table[int(idx)]) * 2.0}


def test_a_large_constant_is_sent_to_the_workers_once(threads_client, tmp_path):
    table = np.arange(100_000.0) ** 0.5  # 800 kB: scattered, not pickled into each task
    st = Study(big_constant_case, {"idx": Grid(np.arange(12.0))}, fixed={"table": table})
    ds = st.run(client=threads_client, store=tmp_path / "big.zarr")
    np.testing.assert_array_equal(ds["v"].values, 2.0 * table[:12])


def test_progress_bar_is_off_without_a_terminal(capsys):
    from dynmass.studies.engine import _progress_reporter, _rate_text

    with _progress_reporter(True, 10, "t") as report:  # pytest captures stderr: not a terminal
        report(3, 10)
    assert capsys.readouterr().err == ""
    assert _rate_text(12.34) == "12.3 cases/s" and _rate_text(0.25) == "4.0 s/case" and _rate_text(0.0) == ""


def test_a_fresh_store_in_use_is_refused_before_any_case_runs(threads_client, tmp_path, monkeypatch):
    """The store of a fresh run is created in the background, but its lock is taken first, in the caller."""
    from dynmass.studies.store import _lock_store, _unlock_store

    store = tmp_path / "busy.zarr"
    calls = tmp_path / "calls.txt"
    monkeypatch.setenv(CALLS_ENV, str(calls))
    fd = _lock_store(str(store))  # as another run holding it
    try:
        with pytest.raises(StudyError, match="in use by another study run"):
            Study(slow_case, {"idx": Grid(np.arange(4.0))}).run(client=threads_client, store=store, overwrite=True)
    finally:
        _unlock_store(fd)
    assert _calls(calls) == []
    ds = Study(slow_case, {"idx": Grid(np.arange(4.0))}).run(client=threads_client, store=store, overwrite=True)
    np.testing.assert_array_equal(ds["sq"].values, np.arange(4.0) ** 2)
