"""Benchmark: CraigBampton.dynamic_mass against its numpy floor and pyyeti's cb.cbtf, in one run.

1500 fixed-interface modes x 4000 frequency lines, six unit base accelerations.
pyyeti computes the interface force for one base-acceleration vector per call (with
its ``save`` cache across the six calls); dynmass computes the full 6x6 dynamic mass
(Eq. 11) as one matrix product over all lines.  The *floor* is the same arithmetic as
bare numpy written plainly: the complex admittances of all lines at once, their real and
imaginary parts stacked into one real GEMM against the ``(N, 21)`` table of the distinct
products divided by the modal masses.  The three are timed interleaved, best of 5 (see ``_harness.py``); printed:
dynmass/floor, pyyeti/dynmass, the agreement and each one's peak traced memory, and the
peak memory of a long grid (chunked processing).

Run: ``python benchmarks/bench_dynamic_mass.py [--modes 1500] [--lines 4000] [--repeat 5] [--busy]``
(needs the ``[bench]`` extra for pyyeti).
"""

from __future__ import annotations

import argparse

import numpy as np
from _harness import busy_core, interleaved, load_average, peak_memory, report

import dynmass as dm


def random_cb(n_modes: int, seed: int = 0) -> dm.CraigBampton:
    """A physical random CB model (effective masses summing to 0.9 M_RR), 5..2000 Hz."""
    return dm.examples.random_craig_bampton(n_modes, n_out=3, seed=seed, fmin=5.0, fmax=2000.0, zeta=0.02)


def floor_dynamic_mass(cb: dm.CraigBampton, f: np.ndarray) -> np.ndarray:
    """Bare numpy: ``M_RR - w^2 sum_n M_ER[:, n] M_ER[:, n]^T / (mu_n (w^2 - w_n^2 - 2 i zeta w w_n))``.

    The same arithmetic as :func:`dynmass.models._kernel.modal_sum`, written plainly over all
    lines at once: ``1/mu`` folded into the table of the 21 distinct products ``M_ER[i] M_ER[j]``
    (the dynamic mass is symmetric), the real and imaginary admittance parts stacked into one
    real GEMM, ``w^2`` applied to the 21 columns afterwards.
    """
    w = 2 * np.pi * f[:, None]
    wn = 2 * np.pi * cb.freq[None, :]
    adm = 1.0 / (w**2 - wn**2 - 2j * cb.zeta * w * wn)
    i, j = np.triu_indices(6)
    table = (cb.mbq[i] * cb.mbq[j] / cb.gen_mass).T  # (N, 21)
    st = np.concatenate([adm.real, adm.imag]) @ table  # one real GEMM, (2 n_f, 21)
    half = (st[: f.size] + 1j * st[f.size :]) * w**2
    s = np.empty((f.size, 6, 6), complex)
    s[:, i, j] = half
    s[:, j, i] = half
    return cb.mbb[None] - s


def pyyeti_setup(cb: dm.CraigBampton, f: np.ndarray):
    try:
        npopts = np.get_printoptions()
        import pyyeti.cb as ycb

        np.set_printoptions(**npopts)
    except ImportError:
        print("pyyeti not installed (pip install -e '.[bench]'): no peer comparison")
        return None
    n = cb.n_modes
    wn = 2 * np.pi * cb.freq
    m = np.block([[cb.mbb, cb.mbq], [cb.mbq.T, np.diag(cb.gen_mass)]])
    b = np.zeros((6 + n, 6 + n))
    k = np.zeros((6 + n, 6 + n))
    b[6:, 6:] = np.diag(2 * cb.zeta * wn * cb.gen_mass)
    k[6:, 6:] = np.diag(wn**2 * cb.gen_mass)
    bset = np.arange(6)

    def pyyeti_all() -> np.ndarray:
        save: dict = {}
        cols = []
        for j in range(6):
            a = np.zeros(6)
            a[j] = 1.0
            cols.append(ycb.cbtf(m, b, k, a, f, bset, save=save).frc)
        return np.stack(cols, axis=-1).transpose(1, 0, 2)  # (n_f, 6 forces, 6 inputs)

    return pyyeti_all


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--modes", type=int, default=1500)
    ap.add_argument("--lines", type=int, default=4000)
    ap.add_argument("--repeat", type=int, default=5)
    ap.add_argument("--busy", action="store_true", help="a busy loop on core 0 throughout (target >= 40x)")
    args = ap.parse_args()

    cb = random_cb(args.modes)
    f = np.linspace(1.0, 2000.0, args.lines)
    cands = {"dynmass": lambda: cb.dynamic_mass(f).data, "floor": lambda: floor_dynamic_mass(cb, f)}
    peer = pyyeti_setup(cb, f)
    if peer is not None:
        cands["pyyeti cb.cbtf"] = peer
    with busy_core(args.busy):
        res = interleaved(cands, args.repeat)
    report(f"CraigBampton.dynamic_mass, {args.modes} modes x {args.lines} lines"
           + (", busy loop on core 0" if args.busy else ""), res,
           peer="pyyeti cb.cbtf" if peer is not None else None)
    S = res["dynmass"]["out"]
    for name in cands:
        if name != "dynmass":
            ref = res[name]["out"]
            print(f"  max relative difference to {name}: {np.max(np.abs(S - ref)) / np.max(np.abs(ref)):.2e}")

    # memory on a long grid stays bounded: chunks of CHUNK_BYTES
    f_long = np.linspace(1.0, 2000.0, 50_000)
    peak = peak_memory(lambda: cb.dynamic_mass(f_long))
    naive = f_long.size * cb.n_modes * 16
    out_bytes = f_long.size * 36 * 16
    print(
        f"50000 lines: peak traced memory {peak / 2**20:7.1f} MiB (result {out_bytes / 2**20:.1f} MiB; "
        f"an unchunked (n_f, N) complex work array alone would be {naive / 2**20:.0f} MiB)  [{load_average()}]"
    )


if __name__ == "__main__":
    main()
