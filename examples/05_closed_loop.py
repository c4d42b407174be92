"""Closed-loop simulation of the shaker / controller / spacecraft interaction: the paper's study.

The paper's last section connected the actual sweep oscillator and servo-control system
to an analog-computer model of the Mariner Mars 1971 propulsion subsystem, the shaker
(flexures, trunnions, amplifier electrics) and ran 10-80 Hz sweeps "varying test
parameters such as structural damping, structural shaker frequencies, sweep rate,
compressor speeds", with "some degree of nonlinearities for both damping and natural
frequencies of some critical modes"; what mattered was "the rate of change of
correction (compressor speed)".

This script does the same digitally, faster than real time, on the built-in models:

* plant: system modes of the example shaker (survey with the 500 kg fixture, fixture
  removed) carrying the Mariner-like spacecraft (``dm.combine_modes``), 40 modes, with
  control accelerometers, interface loads and tank accelerations as outputs;
* shaker electrics: voltage amplifier, coil resistance and inductance, back-EMF;
* controller: 1 g, 10 -> 80 Hz at 2 oct/min, average of 4 accelerometers, tracking
  filter, 10 ms updates, one block of delay, notching on the overturning moment and on
  the oxidiser-tank vertical acceleration;
* cases: baseline, damping halved and doubled, a slow and a fast compressor, and a
  softening tank mode whose damping rises with amplitude;
* and the paper's truncation against the full plant: the modes up to the top of the
  band (the interface force peak comes out about a third low: the modes just above the
  band still carry much of it), and strictly the modes in the band -- which drops
  the 2-10 Hz suspension and body modes that carry the mass line, so that the control
  loop sees a different plant and aborts.

Writes ``05_control_error.png`` (control error and drive-correction rate against
frequency for every case), ``05_tank_response.png`` and ``05_baseline.png`` into
``--out`` (default: cwd), and prints the metrics table.

Run: ``python examples/05_closed_loop.py [--out DIR] [--fs 5000] [--rate 2]``
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np

import dynmass as dm
from dynmass import timedomain as td
from dynmass.examples.setups import example_setup

EX = dm.examples
TANK = (EX.TANK_OX, 3)


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--out", type=Path, default=Path("."))
    ap.add_argument("--fs", type=float, default=5000.0)
    ap.add_argument("--rate", type=float, default=2.0, help="sweep rate, oct/min")
    args = ap.parse_args()
    args.out.mkdir(parents=True, exist_ok=True)

    plant, shaker, ctrl = example_setup(10.0, 80.0, args.rate, n_modes=40)
    ctrl = ctrl.replace(limits=[td.Limit("My", 8.0e3), td.Limit(TANK, 4.0 * dm.G)])
    print(plant, shaker, ctrl, sep="\n")
    k = plant.mode_near(42.4)
    print(f"nonlinear candidate: mode {k} at {plant.freq[k]:.2f} Hz (zeta {plant.zeta[k]:.3f}), the oxidiser-tank mode")
    soft = td.NonlinearMode(k, ref=2.0 * dm.G, freq_shift=-0.05, damping_factor=1.0, channel=TANK, max_ratio=2.0)

    cases = [
        td.Case("baseline"),
        td.Case("damping x0.5", damping=0.5),
        td.Case("damping x2", damping=2.0),
        td.Case("slow compressor (3 dB/s max)", max_rate=3.0),
        td.Case("fast compressor (c = 0.3)", compression=0.3),
        td.Case("softening tank mode", nonlinear=[soft]),
    ]
    t = time.perf_counter()
    study = td.run_cases(plant, shaker, ctrl, args.fs, cases)
    el = time.perf_counter() - t
    test_time = ctrl.sweep.duration * len(cases)
    print(f"\n{len(cases)} runs of {ctrl.sweep.duration:.1f} s at {args.fs:g} Hz in {el:.1f} s "
          f"({test_time / el:.0f}x faster than real time)\n")
    print(study.table())

    fig = study.plot().figure
    p1 = args.out / "05_control_error.png"
    fig.savefig(p1, dpi=110, bbox_inches="tight")
    plt.close(fig)

    # tank response per case, and the paper's truncation against the full plant
    fig, (a1, a2) = plt.subplots(2, 1, figsize=(10, 7), sharex=True)
    for lab, r in zip(study.labels, study.results):
        ok = r.updates["valid"]
        a1.semilogy(r.updates["freq"][ok], r.estimate(TANK)[ok] / dm.G, lw=0.9, label=lab)
    a1.axhline(4.0, color="k", ls="--", lw=0.8, label="tank limit (notching)")
    a1.set_ylabel("oxidiser tank z [g]")
    a1.set_title("tank response: damping, compressor speed and a softening mode")
    a1.legend(fontsize="small")
    base = study.results[0]
    runs = [("all 40 modes", base)]
    for band in ((0.0, 80.0), (10.0, 80.0)):
        tp = plant.truncate(band=band)
        r = td.simulate(tp, shaker, ctrl, args.fs, progress=False)
        status = f", ABORTED at {r.metrics['abort_freq']:.1f} Hz" if r.aborted else ""
        runs.append((f"{tp.n_modes} modes in {band[0]:g}-{band[1]:g} Hz{status}", r))
    for lab, r in runs:
        ok = r.updates["valid"]
        a2.semilogy(r.updates["freq"][ok], r.estimate("Fz")[ok], lw=0.9, label=lab)
    a2.set_ylabel("interface force Fz [N]")
    a2.set_xlabel("frequency [Hz]")
    a2.set_title("modal truncation to the test band")
    a2.legend(fontsize="small")
    for a in (a1, a2):
        a.grid(True, which="both", alpha=0.3)
    p2 = args.out / "05_tank_response.png"
    fig.savefig(p2, dpi=110, bbox_inches="tight")
    plt.close(fig)

    fig = base.plot(channels=["Fz", TANK]).figure
    p3 = args.out / "05_baseline.png"
    fig.savefig(p3, dpi=110, bbox_inches="tight")
    plt.close(fig)

    peaks = {lab: float(np.nanmax(r.estimate(TANK))) / dm.G for lab, r in zip(study.labels, study.results)}
    print("\npeak oxidiser-tank response [g]: " + ", ".join(f"{k}: {v:.2f}" for k, v in peaks.items()))
    fz_full = np.nanmax(base.estimate("Fz"))
    for lab, r in runs[1:]:
        fz = np.nanmax(r.estimate("Fz"))
        print(f"peak Fz with {lab}: {fz:.0f} N vs {fz_full:.0f} N with all modes ({100 * (fz / fz_full - 1):+.1f} %)")
    print(f"\nplots written to {p1}, {p2}, {p3}")


if __name__ == "__main__":
    main()
