"""How each cost grows: log-log plot of time against modes, lines and DOFs, with fitted exponents.

Times (best of ``--repeat``) of

* ``CraigBampton.dynamic_mass`` against the number of modes (4000 lines) and of lines
  (1500 modes) -- expected exponent 1 in both (one GEMM, linear in each);
* ``dm.sine_test`` (one control channel, 200-mode specimen) against the lines -- 1;
* the closed loop ``td.simulate`` (20-22 Hz, 10 kHz) against the plant's modes -- the
  per-block products grow with the states (n_s = 2 N + 1): 1 while per-block overheads
  dominate, towards 2 for large models;
* ``dm.lmfbs`` (two free-free spring-mass chains, 10 pairs, 20 lines) against the DOFs
  per substructure -- 2 (the update ``Y - Y B^T X`` is an outer product per line);

and the exponent ``p`` of ``t ~ x^p`` fitted on the upper half of each range (where the
fixed costs no longer dominate).  BLAS runs on one thread (set before numpy loads), so
that the other core's load does not show as a change of slope.  Writes
``docs/img/performance_scaling.png`` and prints the table with the load average.

Run: ``python benchmarks/scaling.py [--repeat 3] [--out docs/img/performance_scaling.png]``
"""

from __future__ import annotations

import os

for _v in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):  # one core, before numpy loads
    os.environ[_v] = "1"

import argparse  # noqa: E402
import sys  # noqa: E402
import time  # noqa: E402

import numpy as np  # noqa: E402
from _harness import load_average  # noqa: E402
from bench_lmfbs import random_chain  # noqa: E402

import dynmass as dm  # noqa: E402
from dynmass import timedomain as td  # noqa: E402
from dynmass.examples.setups import example_setup  # noqa: E402


def best(fn, repeat: int) -> float:
    t = np.inf
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        t = min(t, time.perf_counter() - t0)
    return t


def fit_exponent(x: np.ndarray, t: np.ndarray) -> float:
    """Slope of log t against log x over the upper half of the range."""
    k = x.size // 2
    return float(np.polyfit(np.log(x[k:]), np.log(t[k:]), 1)[0])


def series(repeat: int) -> dict[str, tuple[str, np.ndarray, np.ndarray]]:
    out: dict[str, tuple[str, np.ndarray, np.ndarray]] = {}
    ex = dm.examples
    f4k = np.linspace(1.0, 2000.0, 4000)
    modes = np.array([100, 200, 400, 800, 1500, 3000])
    out["dynamic_mass vs modes (4000 lines)"] = ("modes", modes, np.array([
        best(lambda cb=ex.random_craig_bampton(int(n), 3, 0, fmin=5.0, fmax=2000.0): cb.dynamic_mass(f4k), repeat)
        for n in modes]))
    cb = ex.random_craig_bampton(1500, 3, 0, fmin=5.0, fmax=2000.0)
    lines = np.array([500, 1000, 2000, 4000, 8000, 16000])
    out["dynamic_mass vs lines (1500 modes)"] = ("lines", lines, np.array([
        best(lambda f=np.linspace(1.0, 2000.0, int(n)): cb.dynamic_mass(f), repeat) for n in lines]))
    spec = ex.random_craig_bampton(200, 12, 1)
    survey, fixture = ex.shaker_survey(), ex.survey_fixture()
    level = dm.SineProfile.from_g([5, 2000], 1.0)
    out["sine_test vs lines (200 modes)"] = ("lines", lines, np.array([
        best(lambda f=np.geomspace(5.0, 2000.0, int(n)): dm.sine_test(
            survey, spec, ex.TABLE_DOFS, ex.DRIVE, (13, 3), level, f, fixture=fixture), repeat) for n in lines]))
    nm = np.array([10, 15, 20, 30, 40, 60])
    t_cl = []
    for n in nm:
        plant, shaker, _ = example_setup(n_modes=int(n))
        ctrl = td.SineController(td.SineSweep(20.0, 22.0, 2.0), 9.80665, ["C1", "C2", "C3", "C4"], loop=td.LoopOptions(compression=0.03, update=0.01, delay=1))
        t_cl.append(best(lambda p=plant, s=shaker, c=ctrl: td.simulate(p, s, c, 10000.0, progress=False), repeat))
    out["closed loop vs plant modes (4.1 s sweep)"] = ("modes", nm, np.array(t_cl))
    dofs = np.array([50, 100, 200, 300, 400, 600])
    f20 = np.linspace(1.0, 800.0, 20)
    t_lm = []
    for n in dofs:
        fa, fb = random_chain(int(n), 1, 1), random_chain(int(n), 100001, 2)
        ya, yb = fa.modes().accelerance(f20), fb.modes().accelerance(f20)
        pairs = list(zip(fa.dofs[-10:], fb.dofs[:10]))
        t_lm.append(best(lambda ya=ya, yb=yb, pairs=pairs: dm.lmfbs([ya, yb], pairs), repeat))
    out["lmfbs vs DOFs per part (20 lines)"] = ("DOFs", dofs, np.array(t_lm))
    return out


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--out", default=os.path.join(os.path.dirname(__file__), "..", "docs", "img", "performance_scaling.png"))
    args = ap.parse_args()
    la0 = load_average()
    data = series(args.repeat)
    la1 = load_average()
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 3, figsize=(13, 4.2))
    groups = {"modes": axes[0], "lines": axes[1], "DOFs": axes[2]}
    print(f"cost growth  [{la0} at the start, {la1} at the end]")
    for name, (xlabel, x, t) in data.items():
        p = fit_exponent(x.astype(float), t)
        print(f"  {name:<44} exponent {p:5.2f}   " + "  ".join(f"{xi:g}:{ti * 1e3:.1f}ms" for xi, ti in zip(x, t)))
        ax = groups[xlabel]
        ax.loglog(x, t * 1e3, "o-", label=f"{name}: p = {p:.2f}")
    for xlabel, ax in groups.items():
        ax.set_xlabel(xlabel)
        ax.set_ylabel("best time [ms]")
        ax.grid(True, which="both", alpha=0.3)
        ax.legend(fontsize=7)
    fig.suptitle(f"dynmass cost growth, t ~ x^p fitted on the upper half ({la1})", fontsize=9)
    fig.tight_layout()
    fig.savefig(args.out, dpi=110)
    print(f"wrote {os.path.normpath(args.out)}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
