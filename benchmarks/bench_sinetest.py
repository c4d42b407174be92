"""Benchmark of the virtual sine test against its numpy floor: 10 000 lines, 200-mode specimen.

Plain script (``python benchmarks/bench_sinetest.py [--repeat 5]``).  The specimen is a
synthetic, physically consistent Craig-Bampton model: a rigid-body ``M_RR`` and
``M_ER = L X`` with ``L L^T = M_RR`` and ``X X^T = 0.9 I`` (random effective masses
summing to 90 % of the rigid mass, so the residual mass 0.1 M_RR is positive definite),
200 modes between 8 and 2000 Hz, and a random 12-output recovery matrix.

The *floor* is the same arithmetic as bare numpy written plainly: the specimen's modal
admittances and dynamic mass (two real GEMMs against the outer-product table), one
batched solve of the 6x6 interface system ``(I + A_tt S) a_t = A_td`` for all lines, the
8 accelerometer readings, the interface moment and the 12 recovered outputs (one GEMM of
the modal accelerations ``Y (M_ER^T a_t)`` against ``T_q``) and the notched drive scale.
The shaker's accelerance at the table and drive DOFs and the rigid fixture's dynamic
mass are the same dynmass calls in both.  dynmass and the floor are timed interleaved,
best of ``--repeat`` (``_harness.py``), with each one's peak traced memory.
"""

from __future__ import annotations

import argparse

import numpy as np
from _harness import interleaved, report

import dynmass as dm


def synthetic_cb(n_modes: int = 200, n_out: int = 12, seed: int = 1) -> dm.CraigBampton:
    return dm.examples.random_craig_bampton(n_modes, n_out, seed)


def accel_matrix(acc: list) -> np.ndarray:
    """Rows ``[d, r x d]``: the reading of a rigid table's motion ``(a, alpha)`` along ``d`` at ``r``."""
    return np.array([np.r_[d, np.cross(r, d)] for r, d in acc], float)


def floor_sine_test(cb, survey, fixture, f, level, acc_g, lim_my, lim_rec, k_rec):
    ex = dm.examples
    out = [*ex.TABLE_DOFS, ex.DRIVE]
    a = survey.accelerance(f, out=out, inp=out).data  # same call as dynmass
    s_fix = fixture.dynamic_mass(f).data
    w = 2 * np.pi * f[:, None]
    wn = 2 * np.pi * cb.freq[None, :]
    y = w**2 / (cb.gen_mass * (w**2 - wn**2 - 2j * cb.zeta * w * wn))
    table = (cb.mbq.T[:, :, None] * cb.mbq.T[:, None, :]).reshape(cb.n_modes, -1)
    s = cb.mbb[None] - (y.real @ table + 1j * (y.imag @ table)).reshape(f.size, 6, 6) - s_fix
    a_t = np.linalg.solve(np.eye(6) + a[:, :6, :6] @ s, a[:, :6, 6:])[..., 0]  # per unit drive
    ctrl = np.abs(a_t @ acc_g.T).mean(axis=1)
    my = np.abs((s @ a_t[..., None])[:, 4, 0])
    atm = cb.recovery.atm
    rec = a_t @ atm[:, :6].T - (y * (a_t @ cb.mbq)) @ atm[:, 6:].T
    scale = np.minimum(level / ctrl, np.minimum(lim_my / my, lim_rec / np.abs(rec[:, k_rec])))
    return scale[:, None] * a_t, scale[:, None] * rec


def full_test(lines: int = 10_000) -> tuple[tuple, dict, int]:
    """Arguments of the benchmark's full test (8 accelerometers, 2 limits, body, rated force).

    Returns ``(args, kwargs, k_rec)`` for ``dm.sine_test(*args, **kwargs)`` and the index of
    the limited recovered output; also used by ``compare_commits.py``.
    """
    ex = dm.examples
    cb = synthetic_cb()
    survey, fixture = ex.shaker_survey(), ex.survey_fixture()
    f = np.geomspace(5.0, 2000.0, lines)
    level = dm.SineProfile.from_g([5, 2000], 1.0)
    acc = [((0.4 * np.cos(t), 0.4 * np.sin(t), 0.0), (0, 0, 1)) for t in np.arange(8) * np.pi / 4]
    labels = list(cb.recovery.labels)
    k_rec = labels.index((100, 3)) if (100, 3) in labels else 0
    kw = dict(fixture=fixture, accelerometers=acc, limits={"My": 1e4, labels[k_rec]: 50.0}, body=ex.SHAKER_BODY,
              capability=dict(force=ex.RATED_FORCE))
    return (survey, cb, ex.TABLE_DOFS, ex.DRIVE, None, level, f), kw, k_rec


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--lines", type=int, default=10_000)
    ap.add_argument("--repeat", type=int, default=5)
    args = ap.parse_args()
    ex = dm.examples
    targs, kw, k_rec = full_test(args.lines)
    survey, cb, _, _, _, level, f = targs
    fixture, acc = kw["fixture"], kw["accelerometers"]

    def single() -> object:
        return dm.sine_test(survey, cb, ex.TABLE_DOFS, ex.DRIVE, (13, 3), level, f, fixture=fixture)

    def full() -> object:
        return dm.sine_test(*targs, **kw)

    acc_g = accel_matrix(acc)

    def floor() -> object:
        return floor_sine_test(cb, survey, fixture, f, 9.80665, acc_g, 1e4, 50.0, k_rec)

    single()  # warm-up
    print(f"sine test, {f.size} lines, specimen {cb}")
    res = interleaved({"dynmass (1 control channel)": single, "dynmass": full, "floor": floor}, args.repeat)
    report("dm.sine_test, 8 accelerometers, 2 limits, body vs its floor", res)


if __name__ == "__main__":
    main()
