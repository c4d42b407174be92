"""Reaction forces at the interface: the dynamic mass of the example spacecraft.

Reproduces the paper's section "Reaction Forces and Moments at the Interface of Two
Substructures" (Eq. 6-12) on the built-in Mariner-like spacecraft: the 6x6 dynamic
mass seen from the base, its static limit (the rigid mass M_RR), and the modal
effective-mass table.  Writes ``01_dynamic_mass.png`` into ``--out`` (default: cwd).

Run: ``python examples/01_dynamic_mass.py [--out DIR]``
"""

from __future__ import annotations

import argparse
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import numpy as np

import dynmass as dm


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--out", type=Path, default=Path("."))
    args = ap.parse_args()

    cb = dm.examples.spacecraft()  # cantilevered at node 1, all 42 modes
    print(cb)
    print("\nRigid-body mass matrix M_RR about the interface (Eq. 6):")
    with np.printoptions(precision=1, suppress=True, linewidth=120):
        print(cb.mbb)
    print("\nModal effective masses (% of M_RR diagonal):")
    print(cb.effective_mass().table(max_rows=15))

    f = np.geomspace(1.0, 300.0, 3000)
    S = cb.dynamic_mass(f)  # Eq. 11
    print(f"\nS(0) = M_RR check: {np.abs(cb.dynamic_mass([0.0]).data[0] - cb.mbb).max():.1e}")
    k = int(np.argmax(np.abs(S[(1, 3), (1, 3)])))
    print(f"vertical apparent mass peaks at {f[k]:.2f} Hz: |S_zz| = {abs(S[(1, 3), (1, 3)][k]):.0f} kg")
    k = int(np.argmax(np.abs(S[(1, 5), (1, 3)])))
    print(
        f"overturning moment per unit vertical base acceleration (S_Ry,z) peaks at {f[k]:.2f} Hz: "
        f"{abs(S[(1, 5), (1, 3)][k]):.0f} kg m -- the asymmetry of the tanks"
    )
    fig = S.plot(pairs=[((1, 1), (1, 1)), ((1, 3), (1, 3)), ((1, 5), (1, 5)), ((1, 5), (1, 3))]).figure
    fig.suptitle("Dynamic mass of the example spacecraft at its base (Eq. 11)")
    args.out.mkdir(parents=True, exist_ok=True)
    path = args.out / "01_dynamic_mass.png"
    fig.savefig(path, dpi=110, bbox_inches="tight")
    print(f"plot written to {path}")


if __name__ == "__main__":
    main()
