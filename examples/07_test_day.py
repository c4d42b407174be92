"""Test day: the low-level run, the predicted full-level run (predictive notching), the check.

Every spacecraft sine campaign runs a low-level sine first, measures the transmissibilities
and the interface forces, decides the full-level notches from them and afterwards
correlates what was measured with what was predicted.  Here the time-domain closed loop
of :mod:`dynmass.timedomain` stands in for the test:

* the built-in set-up (example shaker + spacecraft, 4 control accelerometers averaged,
  compression 0.03 per 10 ms update) swept 5 -> 100 Hz at 2 oct/min at 0.25 g, with 1 %
  noise on every channel amplitude: the *measured low-level run*;
* ``dm.predict_full_level`` at 1 g with the limits My 8 kN m (primary), Fz 20 kN (primary)
  and the oxidiser-tank vertical acceleration 3 g (secondary), through the controller's
  loop lag (compression 0.03, one update of delay, the tracking filter's half period) and
  a 5-line average of the noisy run: the notch table, peaks and margins;
* the same closed loop at 1 g with those limits: the *full-level run*, compared with the
  prediction (notch depths and band edges, peaks per channel), the linearity check of the
  two runs, and the test-vs-prediction report ``07_test_day.html``;
* the prediction for a 4 oct/min full-level run (``sweep_rate=4``: the peaks re-swept, the
  control error through the controller's loop at that rate) against the 4 oct/min closed loop.

Run: ``python examples/07_test_day.py [--out DIR]`` (about a minute).
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

import dynmass as dm
from dynmass import timedomain as td
from dynmass.examples.setups import example_setup

LIMITS = {"My": 8.0e3, "Fz": 2.0e4, (dm.examples.TANK_OX, 3): 3.0 * dm.G}


def closed_loop_run(level_g: float, noise: float, seed: int, rate: float = 2.0) -> dm.SineRun:
    """The built-in closed-loop sine test at ``level_g``, as a measured run."""
    plant, shaker, ctrl = example_setup(f_start=5.0, f_end=100.0, rate=rate, level_g=level_g)
    ctrl = ctrl.replace(limits=[td.Limit(ch, v) for ch, v in LIMITS.items()])
    res = td.simulate(plant, shaker, ctrl, fs=2000.0, progress=False)
    return dm.SineRun.from_time_result(res, noise=noise, seed=seed, name=f"closed loop {level_g:g} g")


def main(out: Path) -> None:
    low = closed_loop_run(0.25, noise=0.01, seed=7)
    full = closed_loop_run(1.0, noise=0.0, seed=0)
    one_g = dm.SineProfile.from_g([5.0, 100.0], 1.0)
    pred = dm.predict_full_level(low, one_g, LIMITS, compression=0.03, smooth=5)
    print(pred)
    print("\nmeasured at 1 g:")
    for n in full.notches():
        if n.depth_db > 1.0:
            print(f"  notch {n.start:.3f}-{n.end:.3f} Hz, {n.depth_db:.2f} dB")
    for p, m in zip((n for n in pred.notches if n.depth_db > 1.0), (n for n in full.notches() if n.depth_db > 1.0)):
        print(f"  predicted - measured: depth {p.depth_db - m.depth_db:+.2f} dB, edges "
              f"{100 * (p.start / m.start - 1):+.2f} % / {100 * (p.end / m.end - 1):+.2f} %")
    for c in full.channels:
        meas = np.abs(full.response(c)).max()
        print(f"  peak {c:<8} predicted {pred.peak(c).value:10.4g}, measured {meas:10.4g} "
              f"({100 * (pred.peak(c).value / meas - 1):+.1f} %)")
    print("\nat 4 oct/min (the low-level run re-swept):")
    fast = closed_loop_run(1.0, noise=0.0, seed=0, rate=4.0)
    at4 = dm.predict_full_level(low, one_g, LIMITS, compression=0.03, smooth=5, sweep_rate=4.0)
    for c in fast.channels:
        meas = np.abs(fast.response(c)).max()
        print(f"  peak {c:<8} predicted {at4.peak(c).value:10.4g}, measured {meas:10.4g} "
              f"({100 * (at4.peak(c).value / meas - 1):+.1f} %)")
    print()
    print(dm.check_linearity(low, full).verdict)
    path = dm.write_testday_report(out / "07_test_day.html", full, pred, title="Test day: 1 g run vs prediction from 0.25 g")
    print(f"report written to {path}")


if __name__ == "__main__":
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", type=Path, default=Path.cwd())
    main(ap.parse_args().out)
