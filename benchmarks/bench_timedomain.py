"""Benchmark: closed-loop sine test simulation against real time and its numpy floor (issues 6, 22).

A 5-100 Hz logarithmic sweep at 2 oct/min (60 log2(20) / 2 = 129.7 s of test) at
10 kHz sampling (1.3 million samples), with a 30-mode plant of the example shaker +
spacecraft (system modes from ``dm.combine_modes``) plus the shaker electrics (voltage
amplifier, coil inductance and back-EMF: 61 states), the built-in controller (4 control
accelerometers averaged, tracking filter, 10 ms updates, one block of delay, 2 limit
channels with notching, 3 monitors) and the default time histories (controller
channels, current, voltage, force, coil velocity, stroke).  Pinned to one core (BLAS
with one thread).

The *floor* is the same per-block arithmetic as bare numpy in a plain loop, with the
precomputed powers of the exact discretisation (built outside its timing): per control
block ``[y; x1] = [Psi; Phi^n] x0 + a [Y_car; X_car]`` (the carrier responses of all blocks
in one GEMM), the demodulation ``y e^{-i theta}`` and its running sum of the controller
channels, the windowed mean over one cycle, the averaged control, the notching limits
and the integral update ``a *= 10^(c e / 20)`` with one block of delay.  dynmass and the
floor are timed interleaved, best of 5 (``_harness.py``); printed: the ratio to real time,
dynmass/floor, and each one's peak traced memory.  dynmass runs twice: with the compiled
block loop (``engine="numba"``, the ``fast`` extra; compiled once before the timing, the
first call of a fresh install compiles for ~15-40 s and caches) and with the numpy path
(``engine="numpy"``); the two results must be identical (checked, printed).  ``--check``
exits non-zero below 50x (the fastest engine available).

Run: ``python benchmarks/bench_timedomain.py [--fs 10000] [--modes 30] [--repeat 5] [--check]``
"""

from __future__ import annotations

import os

for _v in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):  # one core, before numpy loads
    os.environ[_v] = "1"

import argparse  # noqa: E402
import math  # noqa: E402
import sys  # noqa: E402
import time  # noqa: E402

import numpy as np  # noqa: E402
from _harness import interleaved, load_average, report  # noqa: E402

from dynmass import timedomain as td  # noqa: E402
from dynmass.examples.setups import example_setup  # noqa: E402
from dynmass.timedomain import _kernel  # noqa: E402


def floor_setup(plant, shaker, ctrl, fs: float):
    """Precomputed matrices of the floor (not timed) and the floor loop itself."""
    rig = td.Rig(plant, shaker, fs, ctrl.block_length(fs))
    live = rig.indices(list(ctrl.channels), "channels")
    ctrl.start(fs, gain=1.0)
    car = ctrl.carrier()
    psi, toep = rig._disc.rows(live)
    n, ns, nch = rig.n, rig.n_states, live.size
    stack = np.vstack([psi.reshape(-1, ns), rig._disc.phin])  # [Psi_live; Phi^n]
    toep = toep.reshape(-1, n)
    wmat = rig._disc.w
    emi = np.exp(-1j * ctrl._theta[: car.size]).reshape(car.shape)
    f_b = ctrl._fblock[: car.shape[0]]
    ref_b = ctrl._refb[: car.shape[0]]
    lim_b = ctrl._limb[:, : car.shape[0]]
    n_ctrl, lim_idx = len(ctrl.control), ctrl._lim_idx
    h = math.ceil(fs / ctrl.sweep.f_min) + 2
    g, comp = rig.gain, ctrl.compression

    def floor() -> float:
        ycar = (car @ toep.T).reshape(car.shape[0], nch, n)  # carrier response of every block
        xcar = car @ wmat
        x = np.zeros(ns)
        ring = np.zeros((nch, h), complex)
        ctot = np.zeros(nch, complex)
        a, queued, k = 1.0, 1.0, 0
        for b in range(car.shape[0]):
            both = stack @ x
            y = both[: nch * n].reshape(nch, n) + (g * a) * ycar[b]
            x = both[nch * n :] + (g * a) * xcar[b]
            cs = np.cumsum(y * emi[b], axis=1) + ctot[:, None]
            ctot = cs[:, -1]
            ring[:, (k + np.arange(n)) % h] = cs
            k += n
            win = min(k, round(fs / f_b[b]))
            amp = np.abs(2 * (ctot - ring[:, (k - 1 - win) % h]) / win)
            err = 20 * math.log10(ref_b[b] / amp[:n_ctrl].mean())
            err = min(err, float(np.min(20 * np.log10(lim_b[:, b] / amp[lim_idx]))))
            a, queued = queued, queued * 10 ** (comp * err / 20)
        return a

    return floor


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--fs", type=float, default=10000.0)
    ap.add_argument("--modes", type=int, default=30)
    ap.add_argument("--fmin", type=float, default=5.0)
    ap.add_argument("--fmax", type=float, default=100.0)
    ap.add_argument("--rate", type=float, default=2.0, help="oct/min")
    ap.add_argument("--repeat", type=int, default=5)
    ap.add_argument("--amplifier", default="voltage")
    ap.add_argument("--check", action="store_true", help="exit 1 if below 50x real time")
    args = ap.parse_args()
    try:  # pin the process to one CPU as well, where the OS allows it
        os.sched_setaffinity(0, {min(os.sched_getaffinity(0))})
    except (AttributeError, OSError):
        pass

    t0 = time.perf_counter()
    plant, shaker, ctrl = example_setup(args.fmin, args.fmax, args.rate, n_modes=args.modes, mode=args.amplifier)
    _, _, ctrl_floor = example_setup(args.fmin, args.fmax, args.rate, n_modes=args.modes, mode=args.amplifier)
    floor = floor_setup(plant, shaker, ctrl_floor, args.fs)
    t_model = time.perf_counter() - t0
    print(plant)
    print(shaker)
    print(ctrl)
    print(f"model set-up (combine_modes, plant, the floor's matrices): {t_model:.3f} s (not counted)")
    test_time = ctrl.sweep.duration
    n_samples = ctrl.total_samples(args.fs)
    print(f"test: {test_time:.2f} s of sweep, {n_samples:,} samples at {args.fs:g} Hz, "
          f"{-(-n_samples // ctrl.block_length(args.fs)):,} control updates")

    cands = {}
    if _kernel.available():
        t0 = time.perf_counter()
        td.simulate(plant, shaker, ctrl, args.fs, duration=0.5, progress=False, engine="numba")  # compile / load cache
        print(f"numba: compiled (or loaded from its cache) in {time.perf_counter() - t0:.1f} s (not counted)")
        cands["dynmass"] = lambda: td.simulate(plant, shaker, ctrl, args.fs, progress=False, engine="numba")
    else:
        print("numba not installed (pip install dynmass[fast]): the numpy path only")
    cands["dynmass (numpy)"] = lambda: td.simulate(plant, shaker, ctrl, args.fs, progress=False, engine="numpy")
    if "dynmass" not in cands:
        cands["dynmass"] = cands.pop("dynmass (numpy)")
    cands["floor"] = floor
    res_all = interleaved(cands, args.repeat)
    report("closed loop, 129.7 s sweep at 10 kHz", res_all, unit=1.0, unit_name="s ")
    best = res_all["dynmass"]["best"]
    res = res_all["dynmass"]["out"]
    ratio = test_time / best
    n_up = res.updates["time"].size
    rt = {k: f"{test_time / v['best']:.1f}x" for k, v in res_all.items()}
    print("real-time factor: " + ", ".join(f"{k} {v}" for k, v in rt.items()) + f"  [{load_average()}]")
    print(f"best: {best:.3f} s for {test_time:.1f} s of test -> {ratio:.1f}x faster than real time "
          f"({1e6 * best / n_up:.1f} us per control update, {1e9 * best / n_samples:.0f} ns per sample); "
          f"floor {test_time / res_all['floor']['best']:.1f}x real time  [{load_average()}]")
    if "dynmass (numpy)" in res_all:
        other = res_all["dynmass (numpy)"]["out"]
        d_hist = float(np.max(np.abs(res.data - other.data)) / np.max(np.abs(other.data)))
        d_upd = max(float(np.nanmax(np.abs(res.updates[k] - other.updates[k]))) for k in ("amplitude", "control", "command"))
        print(f"numba vs numpy: time histories differ by {d_hist:.1e} (relative), controller records by {d_upd:.1e}")
    m = res.metrics
    print(f"result: {res.status}; control error +{m['max_overshoot_db']:.2f} / -{m['max_undershoot_db']:.2f} dB "
          f"(rms {m['rms_error_db']:.3f} dB), max correction rate {m['max_rate_db_s']:.2f} dB/s, "
          f"deepest notch {m['max_notch_db']:.2f} dB, {len(res.labels)} recorded channels")
    if args.check and ratio < 50:
        print("FAIL: below 50x real time")
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
