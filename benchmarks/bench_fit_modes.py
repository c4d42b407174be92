"""Benchmark: ``dm.fit_modes`` against sdypy-EMA's LSCF/LSFD and SDynPy's PolyPy.

The same FRFs for all: a modal model of 100 response DOFs and 4 references (the
references are 4 of the responses: driving points), 12 modes between 15 and 180 Hz
(1-3 % damping, random real shapes) plus modes above the band, on 4000 lines
0.05..200 Hz (a uniform grid from 0 is what sdypy-EMA needs), with 1 % complex
multiplicative noise.  Band 5..195 Hz for all (sdypy-EMA: ``lower``/``upper``), model
orders 1..60 ("orders up to 60", issue 17):

    dm.fit_modes 1..60  pLSCF, matrix denominator of degree p = 1..60 (4 x 4 coefficients:
                        4 p poles, 4..240), 60 models; automatic selection, pole
                        refinement, poly-reference LSFD with residuals
    dm.fit_modes 1..30  the same with p = 1..30 (4..120 poles): the same largest model
                        as sdypy-EMA's (120 poles)
    sdypy-EMA           Model(..., pol_order_high=60).get_poles('lscf'): its orders k = 1..60
                        are scalar common denominators of degree 2 k (2..120 poles), 60
                        models, over the 400 FRFs; select_closest_poles(true frequencies,
                        f_window=4 Hz: its default 50 Hz window drifts to the neighbouring
                        modes here and misses 7 of the 12), get_constants('lsfd')
    SDynPy PolyPy       compute_poles(orders 1..60: the pLSCF of dm.fit_modes 1..60), the fully
                        stable poles of order 60 closest to the true ones, compute_shapes

Work: the eigenvalue problems dominate the pole part of all three.  dm 1..60 solves
companion problems of size 4 p (sum of n^3: 2.1e8), sdypy-EMA of size 2 k (2.7e7,
8x less), dm 1..30 of size 4 p (1.4e7).  sdypy-EMA's own cost is its Python loop over
the 400 FRFs per order (``S_o^T R^-1 S_o``), which dm.fit_modes does for all orders at
once (one triangular solve, one batched product over the outputs, a cumulative sum).
The peers are given the true frequencies to pick from (manual picking); dm.fit_modes
picks by itself.  Pole errors: for each true mode, the relative frequency and damping
error of the picked pole; shapes: MAC of the mode shapes with the true ones.
Timing: the runs are interleaved, best of ``--repeat`` (3) for dm.fit_modes, sdypy-EMA and
the bare-numpy floors (the same method written plainly, no refinement), SDynPy once in a
subprocess (it is slow).  SDynPy's import calls ``repr(pyvista.GPUInfo())``
(``sdynpy/core/sdynpy_geometry.py``), which opens a VTK OpenGL render window and
segfaults without a display (``QT_QPA_PLATFORM=offscreen`` does not help: the window
is VTK's, not Qt's); the child stubs ``pyvista.GPUInfo`` to raise the RuntimeError that
SDynPy itself treats as "no GPU" (plotting disabled, nothing of the fit touches it).
If it still fails, the reason is printed.  Wall and CPU seconds are printed: with one
BLAS thread the CPU time is the work done, whatever the machine load.  Last, the
"concurrency" line times the eigenvalue problems of the 60 orders (matrices of the same
sizes) serially, on 2 threads and on 2 processes: why dm.fit_modes runs them serially.

Run: ``python benchmarks/bench_fit_modes.py [--threads 1] [--repeat 3] [--skip-peers]``
Install the peers with ``pip install sdypy-EMA sdynpy`` (bench extra only).
Target: dm.fit_modes at least 5x faster than each peer, pole errors no larger.
"""

from __future__ import annotations

import argparse
import contextlib
import io
import json
import os
import subprocess
import sys
import time

from _threads import set_blas_threads

if __name__ == "__main__":
    set_blas_threads()
os.environ.setdefault("QT_QPA_PLATFORM", "offscreen")  # SDynPy imports Qt

import numpy as np

import dynmass as dm

N_OUT, N_REF, N_LINES, ORDER = 100, 4, 4000, 60
BAND = (5.0, 195.0)


Run = tuple[tuple[float, float], np.ndarray, np.ndarray, np.ndarray]  # (wall s, CPU s), freq, zeta, shapes


def _clock() -> tuple[float, float]:
    return time.perf_counter(), time.process_time()


def _since(t0: tuple[float, float]) -> tuple[float, float]:
    """Wall and CPU seconds since ``t0`` (one BLAS thread: the CPU time is the work, whatever the load)."""
    w, c = _clock()
    return w - t0[0], c - t0[1]


def system(seed: int = 0) -> tuple[dm.ModalModel, dm.Accelerance]:
    """True modal model and its noisy accelerance (n_f, 100, 4)."""
    rng = np.random.default_rng(seed)
    f_in = np.sort(rng.uniform(15.0, 180.0, 12))
    f_in = f_in + np.arange(12) * 0.0  # distinct
    freq = np.concatenate([f_in, [260.0, 400.0, 700.0]])
    zeta = np.concatenate([rng.uniform(0.01, 0.03, 12), [0.02, 0.02, 0.02]])
    shapes = rng.standard_normal((N_OUT, freq.size))
    dofs = [(k + 1, 3) for k in range(N_OUT)]
    true = dm.ModalModel(shapes, freq, zeta, None, dofs)
    f = np.arange(1, N_LINES + 1) * (200.0 / N_LINES)
    refs = [dofs[k] for k in (3, 31, 62, 90)]
    a = true.accelerance(f, inp=refs)
    noise = 0.01 * (rng.standard_normal(a.shape) + 1j * rng.standard_normal(a.shape)) / np.sqrt(2)
    return true, dm.Accelerance(f, a.data * (1 + noise), a.out, a.inp)


def errors(f_true: np.ndarray, z_true: np.ndarray, f_fit: np.ndarray, z_fit: np.ndarray) -> tuple[float, float, int]:
    """Max relative frequency and damping errors over the true modes (nearest fitted pole), misses."""
    ef, ez, miss = [], [], 0
    for ft, zt in zip(f_true, z_true):
        if f_fit.size == 0:
            miss += 1
            continue
        j = int(np.argmin(np.abs(f_fit - ft)))
        if abs(f_fit[j] / ft - 1) > 0.01:
            miss += 1
            continue
        ef.append(abs(f_fit[j] / ft - 1))
        ez.append(abs(z_fit[j] / zt - 1))
    return (max(ef) if ef else np.nan), (max(ez) if ez else np.nan), miss


def run_dynmass(frf: dm.Accelerance, order: int = ORDER) -> Run:
    t0 = _clock()
    fit = dm.fit_modes(frf, band=BAND, orders=order)
    mm = fit.to_modal_model()
    return _since(t0), fit.freq, fit.zeta, mm.shapes


def run_sdypy(frf: dm.Accelerance, f_true: np.ndarray) -> Run:
    from sdypy import EMA

    h = frf.data.reshape(frf.freq.size, -1).T  # (400 FRFs, n_f)
    t0 = _clock()
    with contextlib.redirect_stdout(io.StringIO()), contextlib.redirect_stderr(io.StringIO()):
        model = EMA.Model(h, frf.freq, lower=BAND[0], upper=BAND[1], pol_order_high=ORDER, frf_form="accelerance")
        model.get_poles("lscf", show_progress=False)
        model.select_closest_poles(list(f_true), f_window=4)
        model.get_constants(method="lsfd")
    el = _since(t0)
    shapes = np.asarray(model.A).reshape(N_OUT, N_REF, -1)[:, 0, :]  # modal constants of reference 1
    return el, np.asarray(model.nat_freq), np.asarray(model.nat_xi), shapes


def _polypy_child() -> None:
    """In a subprocess: PolyPy on the benchmark FRFs; prints one JSON line (time, poles, shapes)."""
    true, frf = system()
    # sdynpy_geometry calls repr(pyvista.GPUInfo()) at import: VTK opens an OpenGL render
    # window, which segfaults without a display (offscreen Qt does not help: it is VTK's
    # window).  A RuntimeError there is SDynPy's own "no GPU" path (plotting disabled);
    # stubbed in this child process only, nothing of the fit uses plotting.
    import pyvista

    def _no_gpu(*args: object, **kwargs: object) -> None:
        raise RuntimeError("no OpenGL display in the benchmark child")

    pyvista.GPUInfo = _no_gpu
    with contextlib.redirect_stdout(io.StringIO()):  # its "No GPU Found" notice
        import sdynpy as sdpy

    print("imported", file=sys.stderr, flush=True)
    from sdynpy.modal.sdynpy_polypy import PolyPy

    out = sdpy.coordinate_array([d[0] for d in frf.out], 3)
    inp = sdpy.coordinate_array([d[0] + 1000 for d in frf.inp], 3)
    coords = np.stack(np.broadcast_arrays(out[:, None], inp[None, :]), axis=-1)
    tfa = sdpy.data_array(sdpy.data.FunctionTypes.FREQUENCY_RESPONSE_FUNCTION, frf.freq,
                          np.moveaxis(frf.data, 0, -1), coords)
    t0 = _clock()
    with contextlib.redirect_stdout(io.StringIO()):
        pp = PolyPy(tfa, min_frequency=BAND[0], max_frequency=BAND[1], displacement_derivative=2)
        pp.compute_poles(np.arange(1, ORDER + 1))
        poles = pp.pole_list[0]  # highest order first
        stable = poles[poles["part_stable"]] if poles["part_stable"].any() else poles
        pick = [int(np.argmin(np.abs(stable["omega"] / (2 * np.pi) - f))) for f in true.freq[:12]]
        chosen = stable[np.unique(pick)]
        pp.compute_shapes(chosen)
    el = _since(t0)
    shapes = np.asarray(pp.shapes.shape_matrix).T if hasattr(pp.shapes, "shape_matrix") else np.zeros((N_OUT, 0))
    shapes = np.real_if_close(shapes[:N_OUT])
    print(json.dumps({"time": list(el), "freq": (chosen["omega"] / (2 * np.pi)).tolist(), "zeta": chosen["zeta"].tolist(),
                      "shapes": shapes.real.tolist(), "shapes_imag": np.imag(shapes).tolist()}))


def run_polypy() -> Run | str:
    """PolyPy in a subprocess (``--polypy-child``): its result, or why it is unavailable."""
    env = dict(os.environ, QT_QPA_PLATFORM="offscreen")
    try:
        cp = subprocess.run([sys.executable, os.path.abspath(__file__), "--polypy-child",
                             "--threads", os.environ.get("OPENBLAS_NUM_THREADS", "1")],
                            capture_output=True, text=True, env=env, timeout=1800, check=False)
    except subprocess.TimeoutExpired:
        return "unavailable (no result in 30 min)"
    if cp.returncode != 0:
        if "No module named 'sdynpy'" in cp.stderr:
            return "unavailable (not installed)"
        where = "the run" if "imported" in cp.stderr else "import"
        what = f"signal {-cp.returncode}" if cp.returncode < 0 else f"exit {cp.returncode}"
        return f"unavailable ({where} crashed: {what})"
    r = json.loads(cp.stdout.strip().splitlines()[-1])
    return tuple(r["time"]), np.array(r["freq"]), np.array(r["zeta"]), np.array(r["shapes"]) + 1j * np.array(r["shapes_imag"])


def run_floor(frf: dm.Accelerance, f_true: np.ndarray, order: int = ORDER) -> Run:
    """Bare-numpy floor: pLSCF normal equations, reduced per order, eigenvalues, one LSFD solve.

    Written plainly (no refinement, no stabilisation, no selection logic): the lag sums
    by one complex GEMM, ``M_p = T - sum_o S_o^T R^-1 S_o`` of every order from one
    Cholesky solve at the highest order and a cumulative sum (the blocks are nested), ``alpha``
    and the companion eigenvalues (eigenvectors at the highest order only); the poles nearest the true
    frequencies, their participation vectors, and one least-squares solve for the
    residues of all FRFs (free residues, lower/upper residuals).
    """
    t0 = _clock()
    keep = (frf.freq >= BAND[0]) & (frf.freq <= BAND[1])
    f, h = frf.freq[keep], frf.data[keep]
    h = h / np.sqrt(np.mean(np.abs(h) ** 2, axis=(0, 2)))[None, :, None]
    n_f, n_out, n_in = h.shape
    dt = 1.0 / (2.0 * f.max())
    lag = np.exp(1j * np.arange(-order, order + 1)[:, None] * 2 * np.pi * f[None, :] * dt)  # (2P+1, n_f)
    r_lag = lag.sum(axis=1).real
    s_lag = -(lag @ h.reshape(n_f, -1)).real.reshape(-1, n_out, n_in)
    t_lag = (lag @ np.einsum("kom,kon->kmn", h.conj(), h).reshape(n_f, -1)).real.reshape(-1, n_in, n_in)
    j = np.arange(order + 1)
    d = j[None, :] - j[:, None] + order  # block Toeplitz index
    nb = (order + 1) * n_in
    s_rows = s_lag[d].transpose(0, 2, 1, 3).reshape(order + 1, n_out * nb)
    t_mat = t_lag[d].transpose(0, 2, 1, 3).reshape(nb, nb)
    u = np.linalg.solve(np.linalg.cholesky(r_lag[d]), s_rows).reshape(order + 1, n_out, nb)  # nested in the order
    g = np.cumsum(u.transpose(0, 2, 1) @ u, axis=0)
    for p in range(1, order + 1):
        k = p * n_in
        m = t_mat[: k + n_in, : k + n_in] - g[p, : k + n_in, : k + n_in]
        alpha = -np.linalg.solve(m[:k, :k], m[:k, k:])
        comp = np.zeros((k, k))
        comp[: k - n_in, n_in:] = np.eye(k - n_in)
        comp[k - n_in:, :] = -alpha.reshape(p, n_in, n_in).transpose(2, 0, 1).reshape(n_in, k)
        if p < order:
            np.linalg.eigvals(comp)  # the stabilisation diagram needs every order's poles
        else:
            z, vec = np.linalg.eig(comp)
            with np.errstate(divide="ignore", invalid="ignore"):
                lam = np.log(z) / dt
            ok = (lam.imag > 0) & (lam.real < 0)
            lam, L = lam[ok], vec[:n_in, ok].T
    pick = np.unique([int(np.argmin(np.abs(np.abs(lam) / (2 * np.pi) - ft))) for ft in f_true])
    lam, L = lam[pick], L[pick]
    s = 2j * np.pi * f
    pc = s[:, None] ** 2 / (s[:, None] - lam[None, :])
    cc = s[:, None] ** 2 / (s[:, None] - lam[None, :].conj())
    g = np.concatenate([pc[:, None, :] * L.T[None] + cc[:, None, :] * L.T.conj()[None],
                        1j * (pc[:, None, :] * L.T[None] - cc[:, None, :] * L.T.conj()[None]),
                        np.broadcast_to(np.eye(n_in)[None], (n_f, n_in, n_in)) + 0j,
                        (s**2)[:, None, None] * np.eye(n_in)[None]], axis=2).reshape(n_f * n_in, -1)
    rhs = frf.data[keep].transpose(0, 2, 1).reshape(n_f * n_in, n_out)
    x = np.linalg.lstsq(np.concatenate([g.real, g.imag]), np.concatenate([rhs.real, rhs.imag]), rcond=None)[0]
    el = _since(t0)
    n = lam.size
    psi = (x[:n] + 1j * x[n:2 * n]).T
    return el, np.abs(lam) / (2 * np.pi), -lam.real / np.abs(lam), (psi * np.exp(-1j * np.angle(psi[:1]))).real


def _eigvals_orders(mats: list[np.ndarray]) -> int:
    for a in mats:
        np.linalg.eigvals(a)
    return 0


def concurrency_check(repeat: int = 3) -> str:
    """The 60 orders' eigenvalue problems (random matrices of the sizes 4..240) serially, on 2 threads, on 2 processes.

    Why ``dm.fit_modes`` runs them serially: LAPACK releases the GIL, yet two threads
    do not overlap them (OpenBLAS serialises concurrent small BLAS calls: dhseqr's), two
    processes do -- on a free second core.
    """
    import multiprocessing as mp
    import threading

    if "fork" not in mp.get_all_start_methods():
        return "skipped (no fork start method on this platform)"
    rng = np.random.default_rng(0)
    mats = [rng.standard_normal((4 * p, 4 * p)) for p in range(ORDER, 0, -1)]
    halves = [mats[0::2], mats[1::2]]
    ts, tt, tp = [], [], []
    with mp.get_context("fork").Pool(2) as pool:
        for _ in range(repeat):
            t0 = time.perf_counter()
            _eigvals_orders(mats)
            ts.append(time.perf_counter() - t0)
            t0 = time.perf_counter()
            th = [threading.Thread(target=_eigvals_orders, args=(h,)) for h in halves]
            for t in th:
                t.start()
            for t in th:
                t.join()
            tt.append(time.perf_counter() - t0)
            t0 = time.perf_counter()
            pool.map(_eigvals_orders, halves)
            tp.append(time.perf_counter() - t0)
    s, t, p = min(ts), min(tt), min(tp)
    return (f"eigenvalue problems of orders 1..{ORDER} (sizes 4..{4 * ORDER}): serial {s:.3f} s, 2 threads {t:.3f} s "
            f"({s / t:.2f}x), 2 processes {p:.3f} s ({s / p:.2f}x)")


def shape_mac(true: dm.ModalModel, f_fit: np.ndarray, shapes: np.ndarray) -> float:
    """Smallest MAC of a true in-band mode with the fitted shape of its nearest pole."""
    if shapes.size == 0 or shapes.shape[1] != f_fit.size:
        return float("nan")
    m = dm.mac(true.shapes[:, :12], shapes)
    return float(min(m[i, int(np.argmin(np.abs(f_fit - true.freq[i])))] for i in range(12)))


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--threads", default="1")
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--skip-peers", action="store_true")
    ap.add_argument("--polypy-child", action="store_true", help=argparse.SUPPRESS)
    args = ap.parse_args()
    if args.polypy_child:
        _polypy_child()
        return
    true, frf = system()
    ft, zt = true.freq[:12], true.zeta[:12]
    import dynmass.survey  # noqa: F401  (the import is not part of the timing)

    half = ORDER // 2
    cands = {f"dm.fit_modes 1..{ORDER}": lambda: run_dynmass(frf),
             f"dm.fit_modes 1..{half}": lambda: run_dynmass(frf, half)}
    if not args.skip_peers:
        cands["sdypy-EMA LSCF/LSFD"] = lambda: run_sdypy(frf, ft)
    cands[f"floor 1..{ORDER}"] = lambda: run_floor(frf, ft)
    cands[f"floor 1..{half}"] = lambda: run_floor(frf, ft, half)
    load0 = os.getloadavg()
    runs: dict[str, list[Run]] = {k: [] for k in cands}
    for _ in range(args.repeat):  # interleaved: the machine load drifts, ratios of the same round count
        for name, fn in cands.items():
            runs[name].append(fn())
    polypy = run_polypy() if not args.skip_peers else "skipped"
    if not isinstance(polypy, str):
        runs[f"SDynPy PolyPy 1..{ORDER}"] = [polypy]
    print(f"{N_OUT} outputs x {N_REF} references x {N_LINES} lines, band {BAND[0]:g}..{BAND[1]:g} Hz, 1 % noise, "
          f"{os.environ.get('OPENBLAS_NUM_THREADS')} BLAS thread(s); best of {args.repeat} interleaved rounds "
          "(wall / CPU seconds of each round)")
    for k, v in runs.items():
        print(f"  {k:<24} " + ", ".join(f"{r[0][0]:.2f}/{r[0][1]:.2f}" for r in v))
    print(f"{'method':<24} {'wall (s)':>9} {'CPU (s)':>8} {'max df/f':>10} {'max dz/z':>9} {'missed':>6} {'min MAC':>8}")
    best = {k: (min(r[0][0] for r in v), min(r[0][1] for r in v)) for k, v in runs.items()}
    for name, v in runs.items():
        _, f_fit, z_fit, shapes = min(v, key=lambda r: r[0][0])
        ef, ez, miss = errors(ft, zt, np.asarray(f_fit), np.asarray(z_fit))
        print(f"{name:<24} {best[name][0]:9.2f} {best[name][1]:8.2f} {ef:10.2e} {ez:9.2e} {miss:6d} "
              f"{shape_mac(true, np.asarray(f_fit), shapes):8.4f}")
    if isinstance(polypy, str):
        print(f"SDynPy: {polypy}")
    for o in (ORDER, half):
        dm_k, fl_k = f"dm.fit_modes 1..{o}", f"floor 1..{o}"
        print(f"{dm_k}: / {fl_k} = {best[dm_k][0] / best[fl_k][0]:.2f} wall, {best[dm_k][1] / best[fl_k][1]:.2f} CPU")
        for peer in ("sdypy-EMA LSCF/LSFD", f"SDynPy PolyPy 1..{ORDER}"):
            if peer in best:
                rounds = ", ".join(f"{p[0][0] / d[0][0]:.1f}" for p, d in zip(runs[peer], runs[dm_k]))
                ratio = best[peer][0] / best[dm_k][0]
                print(f"    {peer} / {dm_k} = {ratio:.1f}x wall (rounds {rounds}), "
                      f"{best[peer][1] / best[dm_k][1]:.1f}x CPU  (target 5x: {'met' if ratio >= 5 else 'not met'})")
    print("concurrency: " + concurrency_check())
    print("load average before: " + " ".join(f"{x:.2f}" for x in load0)
          + ", after: " + " ".join(f"{x:.2f}" for x in os.getloadavg()) + f" ({os.cpu_count()} cores)")


if __name__ == "__main__":
    main()
