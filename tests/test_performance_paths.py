"""The fast paths of issue 22 give the numbers of the plain paths they replace.

* closed loop: ``simulate`` (the carrier fast path, block-major history store, the
  controller's cheaper per-block screens) equals a loop of the rig's general block
  step ``Rig.advance`` driven by the public controller API, sample by sample and
  update by update;
* the controller still refuses a block with a NaN or inf sample (the per-block
  finiteness screen is now one sum), naming the channel and the sample.

Tolerances: the two rig paths sum the same products in a different order (round-off
~1e-16 of the response); the controller's windowed mean is a difference of running sums
over the run, which amplifies that by the run length over the window (~1e3 here).
"""

from __future__ import annotations

import os
import subprocess
import sys

import numpy as np
import pytest

from dynmass import timedomain as td
from dynmass.errors import PhysicsError
from dynmass.examples.setups import example_setup
from dynmass.testing import assert_frf_close


def closed_loop_case():
    plant, shaker, _ = example_setup(n_modes=12)
    from dynmass import examples as ex

    ctrl = td.SineController(td.SineSweep(20.0, 40.0, 8.0), 9.80665, ["C1", "C2", "C3", "C4"], limits=[td.Limit("My", 8.0e3), td.Limit((ex.TANK_OX, 3), 3.0 * 9.80665)], monitor=["Fz"], loop=td.LoopOptions(compression=0.03, update=0.01, delay=1))
    return plant, shaker, ctrl


def test_closed_loop_fast_path_equals_general_block_step():
    plant, shaker, ctrl = closed_loop_case()
    fs = 2000.0
    res = td.simulate(plant, shaker, ctrl, fs, progress=False)
    assert res.status == "completed"
    fast_updates = {k: np.array(v, copy=True) for k, v in ctrl.records.items()}

    # the same run by the general block step (no carrier, no fast path), public API only
    rig = td.Rig(plant, shaker, fs, ctrl.block_length(fs))
    h = rig.frequency_response([ctrl.sweep.f_start], list(ctrl.control))[0]
    drive = ctrl.start(fs, gain=float(ctrl.combine(np.abs(h), np.angle(h))))
    chans = list(ctrl.channels)
    ys, us = [], []
    while drive is not None:
        y = rig.advance(drive.samples, chans)
        ys.append(y)
        us.append(drive.samples)
        drive = ctrl.step(y)
    y_ref = np.hstack(ys)
    idx = [res.labels.index(c) for c in chans]
    assert res.data.shape[1] == y_ref.shape[1]
    assert_frf_close(res.data[idx], y_ref, rtol=1e-12, per_line=False, equal_nan=False)
    assert_frf_close(res.drive, np.hstack(us), rtol=1e-12, per_line=False, equal_nan=False)
    for key in ("amplitude", "control", "command", "drive"):
        assert_frf_close(fast_updates[key], ctrl.records[key], rtol=1e-12, per_line=False, equal_nan=False)
    # the history channels the loop did not compute (current, voltage, ...) are rebuilt
    # from the stored block states: check one against the general step of a fresh rig
    rig2 = td.Rig(plant, shaker, fs, ctrl.block_length(fs))
    n = rig2.n
    cur = np.hstack([rig2.advance(res.drive[s : s + n], ["current"])[0] for s in range(0, res.drive.size, n)])
    assert_frf_close(res.data[res.labels.index("current")], cur, rtol=1e-12, per_line=False, equal_nan=False)


@pytest.mark.parametrize("bad", [np.nan, np.inf, -np.inf])
def test_controller_still_refuses_a_non_finite_sample(bad):
    _, _, ctrl = closed_loop_case()
    ctrl.start(2000.0, gain=1.0)
    y = np.ones((len(ctrl.channels), ctrl.block_length(2000.0)))
    y[2, 7] = bad
    with pytest.raises(PhysicsError, match=r"C3.*index 7 of block 0"):
        ctrl.step(y)


def test_controller_accepts_a_block_whose_sum_overflows():
    """Finite samples near the float maximum: the one-sum screen overflows, the exact
    test clears the block (no false NaN/inf refusal)."""
    _, _, ctrl = closed_loop_case()
    ctrl.start(2000.0, gain=1.0)
    y = np.full((len(ctrl.channels), ctrl.block_length(2000.0)), 1e307)
    with np.errstate(over="ignore", invalid="ignore"):
        assert not np.isfinite(y.sum())
        try:
            ctrl.step(y)
        except PhysicsError as e:
            assert "NaN or inf" not in str(e)


_FAULTS = """
import resource, sys, numpy as np
import dynmass as dm
if sys.argv[1] == "keep":
    assert dm.keep_freed_memory() and dm.keep_freed_memory()   # idempotent
x = np.ones(1_000_000); del x                                   # 8 MB, then freed
before = resource.getrusage(resource.RUSAGE_SELF).ru_minflt
for _ in range(5):
    x = np.ones(1_000_000); del x
print(resource.getrusage(resource.RUSAGE_SELF).ru_minflt - before)
"""


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="glibc's allocator")
def test_keep_freed_memory_reuses_freed_arrays_instead_of_page_faulting_them_afresh():
    """With distributed's ``MALLOC_TRIM_THRESHOLD_=64 KiB`` every 8 MB array is mmapped and
    page-faulted afresh (thousands of faults); after ``keep_freed_memory`` the freed
    block is reused (a few faults at most)."""
    env = {k: v for k, v in os.environ.items() if not k.startswith("MALLOC_")}  # a local cluster's nanny may have set them
    env.update({"MALLOC_TRIM_THRESHOLD_": "65536", "PYTHONPATH": os.pathsep.join(sys.path)})
    faults = {}
    for mode in ("default", "keep"):
        out = subprocess.run([sys.executable, "-c", _FAULTS, mode], env=env, capture_output=True, text=True, check=True)
        faults[mode] = int(out.stdout.split()[-1])
    assert faults["default"] > 1000, faults      # 5 x 8 MB of fresh pages (fewer faults than pages: huge pages, fault-around)
    assert faults["keep"] < 100, faults


def _allocator_set() -> bool:
    from dynmass import _memory

    return _memory._applied is True


def test_study_workers_reuse_freed_memory_and_the_environment_is_left_alone(tmp_path):
    """A study's worker processes run their cases with the allocator settings; starting the local
    cluster leaves no MALLOC_ variable in this process's environment (the nanny would have left
    its pre-spawn variables there for every later subprocess)."""
    from distributed import Client

    from dynmass import studies

    before = {k: v for k, v in os.environ.items() if k.startswith("MALLOC_")}
    study = studies.Study("sine_test", {"damping_scale": studies.Uniform(0.8, 1.2)}, n_cases=2, seed=1,
                          fixed={"n_freq": 50})
    with studies.local_cluster(1) as cluster, Client(cluster) as client:
        assert not any(client.run(_allocator_set).values())  # a fresh worker: not yet
        study.run(client=client, store=tmp_path / "s.zarr")
        assert all(client.run(_allocator_set).values())
    assert {k: v for k, v in os.environ.items() if k.startswith("MALLOC_")} == before
