"""Benchmark: flight forcing-function identification (dynmass.identify_force).

Six interface channels x 2**17 samples (64 s at 2048 Hz) and a 100-mode free-free
model of the example launch vehicle + spacecraft (6 rigid-body modes), Tikhonov
regularisation with the level chosen by GCV, zero padding for the slowest mode,
differenced formulation.  Prints the best wall time of a few runs (the target is
under one second for all lines up to Nyquist), the band-limited case with its
accuracy (2 % noise), and the SRS time for the six channels.

The *floor* is the arithmetic of the fixed-level identification written plainly: the
FFT of the six records (same length as dynmass pads to), the model's 6 x 6 accelerance on
every line (the same dynmass call: its own floor is that of ``bench_dynamic_mass.py``),
one batched solve of the regularised normal equations ``(H^H H + alpha I) F = H^H A`` and
the inverse FFT.  dynmass (fixed level) and the floor are timed interleaved, best of 5
(``_harness.py``), with each one's peak traced memory.

Run: ``python benchmarks/bench_flight.py``
"""

from __future__ import annotations

import time

import numpy as np
from _harness import interleaved, report

import dynmass as dm
from dynmass import flight


def _best(fn, repeat: int = 5) -> tuple[float, object]:
    """Best wall time of ``repeat`` runs (and the result); the best CPU time is kept in _CPU."""
    best, out, cpu = np.inf, None, np.inf
    for _ in range(repeat):
        t0, c0 = time.perf_counter(), time.process_time()
        out = fn()
        best = min(best, time.perf_counter() - t0)
        cpu = min(cpu, time.process_time() - c0)
    _CPU[0] = cpu
    return best, out


_CPU = [0.0]


def flight_case(n: int = 2**17, dt: float = 1 / 2048) -> tuple[dm.ModalModel, np.ndarray, np.ndarray, float]:
    """The benchmark's record: ``(model, accel, force, dt)``, 6 channels x ``n`` samples, 2 % noise.

    Also used by ``compare_commits.py``.
    """
    lv = dm.examples
    model = lv.composite_modes(n_modes=100, dofs=lv.FORCE_DOFS + lv.MEAS_DOFS)
    _, force = lv.engine_shutdown(dt=dt, duration=n * dt, t_shutdown=2.0)
    force -= force[0]
    accel = flight.simulate_response(force, dt, model, lv.FORCE_DOFS, lv.MEAS_DOFS)
    rng = np.random.default_rng(1)
    accel += 0.02 * accel.std(axis=0) * rng.standard_normal(accel.shape)
    return model, accel, force, dt


def main() -> None:
    lv = dm.examples
    model, accel, force, dt = flight_case()
    print(f"model: {model}")
    print(f"record: {accel.shape[1]} channels x {accel.shape[0]} samples (2**17), dt = {dt:g} s")

    def run(**kw):
        return dm.identify_force(accel, dt, model, lv.FORCE_DOFS, lv.MEAS_DOFS, pre_event=1.0, difference=True, **kw)

    t_all, est = _best(run)
    print(f"identify_force, all {est.in_band.sum()} lines to Nyquist (n_fft {est.n_fft}), GCV alpha {est.alpha:.3g}: "
          f"{t_all:.3f} s wall, {_CPU[0]:.3f} s CPU  {'OK' if t_all < 1 else 'SLOW'} (target < 1 s)")
    t_band, est_b = _best(lambda: run(band=300.0))
    err = np.abs(est_b.force - force).max(axis=0)
    print(f"identify_force, band 0-300 Hz ({est_b.in_band.sum()} lines): {t_band:.3f} s; "
          f"thrust error {100 * err[2] / lv.THRUST:.2f} % of thrust, worst component {100 * err.max() / lv.THRUST:.2f} %")
    n_fft = est.n_fft
    f_lines = np.fft.rfftfreq(n_fft, dt)

    def floor() -> np.ndarray:
        a_w = np.fft.rfft(accel, n_fft, axis=0)  # (n_f, 6)
        h = model.accelerance(f_lines, out=lv.MEAS_DOFS, inp=lv.FORCE_DOFS).data  # (n_f, 6, 6)
        hh = np.conj(np.swapaxes(h, 1, 2))
        lhs = hh @ h + 1e-3 * np.abs(h).max() ** 2 * np.eye(h.shape[2])
        f_w = np.linalg.solve(lhs, (hh @ a_w[..., None]))[..., 0]
        return np.fft.irfft(f_w, n_fft, axis=0)[: accel.shape[0]]

    res = interleaved({"dynmass": lambda: run(alpha=1e-3), "floor": floor}, 5)
    report(f"identify_force, all lines, fixed level (no GCV), n_fft {n_fft}", res)
    freq = np.geomspace(2.0, 500.0, 60)
    t_srs, _ = _best(lambda: dm.srs(accel, dt, freq, Q=10), repeat=3)
    print(f"srs: 6 channels x 2**17 samples x 60 frequencies: {t_srs:.3f} s")


if __name__ == "__main__":
    main()
