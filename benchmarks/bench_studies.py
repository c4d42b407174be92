"""Benchmark of dynmass.studies: sine-test Monte Carlo on 1 and 2 Dask workers.

Measures, for the built-in virtual sine test case (``studies.sine_test_case``):

* the plain serial loop ``[sine_test_case(**p) for p in study.cases()]`` (the reference);
* ``Study.run(scheduler="serial")`` -- the same in this process, plus the zarr store;
* ``Study.run`` on a LocalCluster of 1 and 2 worker processes (one thread each, BLAS
  threads 1) -- throughput, speed-up against the serial loop and the overhead per case
  ``(T_workers * n_workers - T_serial) / n_cases``, split into the time the workers
  spent outside the cases (batching, transfer, scheduling) and the cases' own slow-down
  in the workers (CPU contention: on 2 cores the client, the scheduler and any other
  job share the cores with the workers).

Three case functions: the default sine test (400 lines, ~7 ms) over ``--cases``
cases, a fine-grid sine test (``--heavy-freq`` lines, ~100 ms, memory-bound) over
``--heavy-cases`` cases and the closed-loop simulation (``dm.timedomain``, ~70 ms,
compute-bound) over ``--closed-loop-cases``; for cases of >= 50 ms the target is a
speed-up >= 1.7 on 2 workers.  The cluster start-up (about a
second) is reported apart and not counted in the throughput.

The issue-22 target (``--target-cases``, default 40 cases of 3000 lines, ~55 ms): the
serial loop, ``Study.run`` on 2 workers and a plain ``multiprocessing.Pool(2)`` (the
floor of any scheduler) interleaved ``--target-repeat`` times, with the load average,
the client's CPU time per case and the number of store writes and tasks of each run;
then the same with a busy loop pinned to core 0 (``--competing``).  Targets: >= 1.7x
on 2 workers, >= 1.3x with the competing process.

Usage::

    python benchmarks/bench_studies.py --only-target   # the issue-22 target only

    python benchmarks/bench_studies.py                 # 2000 + 60 + 40 cases
    python benchmarks/bench_studies.py --cases 200 --heavy-cases 20 --closed-loop-cases 20   # quicker
    python benchmarks/bench_studies.py --repeat 3      # best of 3 (on a shared machine)
"""

from __future__ import annotations

import os

# one BLAS thread in this process too, as in the workers: a fair serial reference
for _var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

import argparse  # noqa: E402
import json  # noqa: E402
import shutil  # noqa: E402
import tempfile  # noqa: E402
import time  # noqa: E402
from pathlib import Path  # noqa: E402
from typing import Any  # noqa: E402

from _harness import busy_core  # noqa: E402

import dynmass as dm  # noqa: E402
from dynmass import studies  # noqa: E402
from dynmass.studies import LogNormal, Normal, Study, Uniform  # noqa: E402


def make_study(n_cases: int, n_freq: int) -> Study:
    return Study(
        "sine_test",
        {
            "damping_scale": LogNormal(1.0, 0.3, size=2),  # per band: below / above 40 Hz
            "freq_shift": Normal(0.0, 0.03),
            "level": Uniform(4.9, 9.8),
        },
        n_cases=n_cases,
        seed=2024,
        fixed={"n_freq": n_freq, "bands": [0.0, 40.0, float("inf")]},
        name=f"sine test MC ({n_freq} lines)",
    )


def make_closed_loop_study(n_cases: int) -> Study:
    return Study(
        "closed_loop",
        {"damping_scale": LogNormal(1.0, 0.3), "sweep_rate": Uniform(1.5, 3.0), "compression": Uniform(0.02, 0.1)},
        n_cases=n_cases,
        seed=7,
        fixed={"f_start": 20.0, "f_end": 28.0},
        name="closed-loop MC",
    )


def _warm() -> None:
    dm.keep_freed_memory()  # every process that runs cases: the same allocator as the study's workers
    studies.sine_test_case(n_freq=20)  # builds the example models once per process
    studies.closed_loop_case(f_start=20.0, f_end=20.2)


def serial_loop(st: Study) -> float:
    t0 = time.perf_counter()
    for p in st.cases():
        st.func(**st.fixed, **p)
    return time.perf_counter() - t0


def bench(st: Study, workers: list[int], tmp: Path, repeat: int) -> dict[str, float]:
    """Best of ``repeat`` timings (the 2 cores may be shared with other jobs)."""
    from distributed import Client

    out: dict[str, float] = {"n_cases": st.n_cases}
    _warm()
    out["serial_loop"] = min(serial_loop(st) for _ in range(repeat))
    best = None
    for _ in range(repeat):
        st.run(scheduler="serial", store=tmp / "serial.zarr", overwrite=True)
        if best is None or st.last_run["wall_seconds"] < best["wall_seconds"]:
            best = dict(st.last_run)
    assert best is not None
    out["serial_store"] = best["wall_seconds"]
    for w in workers:
        t0 = time.perf_counter()
        with studies.local_cluster(w) as cluster, Client(cluster) as client:
            out[f"startup_{w}"] = time.perf_counter() - t0
            client.run(_warm)
            best = None
            for _ in range(repeat):
                ds = st.run(client=client, store=tmp / f"w{w}.zarr", overwrite=True)
                assert int(ds.attrs["n_done"]) == st.n_cases
                if best is None or st.last_run["wall_seconds"] < best["wall_seconds"]:
                    best = dict(st.last_run)
            assert best is not None
            out[f"workers_{w}"] = best["wall_seconds"]
            out[f"case_seconds_{w}"] = best["case_seconds"]
            out[f"batch_size_{w}"] = best["batch_size"]
    return out


def _pool_case(args: tuple[dict, dict]) -> None:
    fixed, p = args
    studies.sine_test_case(**fixed, **p)


def target(n_cases: int, n_freq: int, repeat: int, tmp: Path, competing: bool) -> dict[str, Any]:
    """The issue-22 target: ``n_cases`` sine-test cases, serial loop vs ``Study.run`` on 2 workers.

    Interleaved in the same run (serial loop, 2 workers, plain ``multiprocessing.Pool``
    of 2 -- the floor of any scheduler -- then again), ``repeat`` times, the load
    average beside each pair.  The client's CPU time per case (``time.process_time``
    of this process, which holds the client, the scheduler and the store writes) is
    measured during each ``Study.run``: the load-independent part of the overhead.
    With ``competing``, a busy loop pinned to core 0 runs throughout.
    """
    import multiprocessing as mp

    import xarray as xr
    from distributed import Client

    st = make_study(n_cases, n_freq)
    ctx = mp.get_context("spawn")
    rows: list[dict[str, float]] = []
    _warm()
    with studies.local_cluster(2) as cluster, Client(cluster) as client, ctx.Pool(2, initializer=_warm) as pool:
        client.run(_warm)
        ref = st.run(scheduler="serial", store=tmp / "ref.zarr", overwrite=True)
        ds = st.run(client=client, store=tmp / "t.zarr", overwrite=True)
        xr.testing.assert_identical(ds, ref)  # bit for bit: the same store content as the serial run
        jobs = [(st.fixed, p) for p in st.cases()]
        pool.map(_pool_case, jobs[:4], chunksize=1)
        with busy_core(competing, settle=1.0):
            for _ in range(repeat):
                la = os.getloadavg()[0]
                ts = serial_loop(st)
                t0, c0 = time.perf_counter(), time.process_time()
                st.run(client=client, store=tmp / "t.zarr", overwrite=True)
                tw, cw = time.perf_counter() - t0, time.process_time() - c0
                lr = dict(st.last_run)
                t0 = time.perf_counter()
                pool.map(_pool_case, jobs, chunksize=1)
                tp = time.perf_counter() - t0
                rows.append({"load": la, "serial": ts, "workers_2": tw, "pool_2": tp, "client_cpu": cw,
                             "writes": lr.get("writes", lr["batches"]), "tasks": lr["batches"]})
    return {"n_cases": n_cases, "n_freq": n_freq, "competing": competing, "rows": rows}


def report_target(r: dict[str, Any]) -> list[str]:
    n = r["n_cases"]
    title = f"target: {n} sine-test cases, {r['n_freq']} lines" + (", busy loop on core 0" if r["competing"] else "")
    lines = [f"## {title}",
             "  load  serial   ms/case  2 workers  speed-up  Pool(2)  speed-up  client CPU/case  writes  tasks"]
    for x in r["rows"]:
        lines.append(f"  {x['load']:4.1f}  {x['serial']:6.2f} s  {1e3 * x['serial'] / n:5.0f}   {x['workers_2']:6.2f} s  "
                     f"{x['serial'] / x['workers_2']:6.2f}x  {x['pool_2']:6.2f} s {x['serial'] / x['pool_2']:6.2f}x  "
                     f"{1e3 * x['client_cpu'] / n:8.2f} ms     {int(x['writes']):4d}  {int(x['tasks']):5d}")
    sp = sorted(x["serial"] / x["workers_2"] for x in r["rows"])
    want = 1.3 if r["competing"] else 1.7
    ms = min(x["serial"] for x in r["rows"]) / n * 1e3
    best = sp[-1]
    lines.append(f"  speed-up on 2 workers: best {best:.2f}x, median {sp[len(sp) // 2]:.2f}x (target >= {want}x for "
                 f"cases of >= 50 ms, {ms:.0f} ms here): {'met' if best >= want else 'NOT met'} (best pair)")
    return lines


def report(title: str, r: dict[str, float], workers: list[int]) -> list[str]:
    n = int(r["n_cases"])
    ts = r["serial_loop"]
    lines = [f"## {title}: {n} cases", f"serial loop          {ts:8.2f} s  {n / ts:8.1f} cases/s  "
             f"({1e3 * ts / n:.1f} ms per case)",
             f"Study.run serial     {r['serial_store']:8.2f} s  {n / r['serial_store']:8.1f} cases/s  "
             f"(overhead {1e3 * (r['serial_store'] - ts) / n:+.2f} ms per case)"]
    for w in workers:
        t = r[f"workers_{w}"]
        inside = r[f"case_seconds_{w}"]
        over = (t * w - ts) / n  # worker time beyond the serial loop
        idle = (t * w - inside) / n  # worker time not spent inside a case: the machinery's own cost
        lines.append(f"dask {w} worker(s)     {t:8.2f} s  {n / t:8.1f} cases/s  speed-up {ts / t:5.2f}x  "
                     f"overhead {1e3 * over:+.2f} ms per case (outside the cases {1e3 * idle:+.2f} ms; the cases "
                     f"themselves ran {inside / ts:.2f}x the serial time; batches of {int(r[f'batch_size_{w}'])}, "
                     f"cluster start {r[f'startup_{w}']:.1f} s)")
    return lines


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--cases", type=int, default=2000, help="light sine-test cases (default 2000)")
    ap.add_argument("--freq", type=int, default=400, help="frequency lines of a light case (default 400)")
    ap.add_argument("--heavy-cases", type=int, default=60, help="fine-grid cases (default 60; 0 skips)")
    ap.add_argument("--heavy-freq", type=int, default=6000, help="frequency lines of a fine-grid case (default 6000)")
    ap.add_argument("--closed-loop-cases", type=int, default=40,
                    help="closed-loop simulation cases (dm.timedomain, ~70 ms each; default 40; 0 skips)")
    ap.add_argument("--workers", type=int, nargs="+", default=[1, 2])
    ap.add_argument("--repeat", type=int, default=1, help="best of this many timings (default 1)")
    ap.add_argument("--json", type=Path, help="also write the timings here")
    ap.add_argument("--target-cases", type=int, default=40,
                    help="cases of the issue-22 target (serial vs 2 workers interleaved; default 40; 0 skips)")
    ap.add_argument("--target-freq", type=int, default=3000, help="lines of a target case (default 3000, ~55 ms quiet)")
    ap.add_argument("--target-repeat", type=int, default=5, help="interleaved repetitions of the target (default 5)")
    ap.add_argument("--competing", choices=["no", "yes", "both"], default="both",
                    help="the target with a busy loop on one core too (default both)")
    ap.add_argument("--only-target", action="store_true", help="run the target only")
    args = ap.parse_args()
    if args.only_target:
        args.cases = args.heavy_cases = args.closed_loop_cases = 0
    # the workers keep freed arrays for reuse (glibc settings of dynmass._memory, set by the study
    # engine); the serial loop and Pool(2) (forked from here) get the same allocator: a fair reference
    print(f"glibc allocator keeps freed blocks in every process: {dm.keep_freed_memory()}", flush=True)

    tmp = Path(tempfile.mkdtemp(prefix="bench_studies_"))
    results: dict[str, dict[str, float]] = {}
    lines: list[str] = []
    try:
        if args.target_cases > 0:
            for comp in {"no": [False], "yes": [True], "both": [False, True]}[args.competing]:
                key = "target_competing" if comp else "target"
                results[key] = target(args.target_cases, args.target_freq, args.target_repeat, tmp, comp)
                lines += report_target(results[key])
                print("\n".join(report_target(results[key])), flush=True)
        if args.cases > 0:
            results["light"] = bench(make_study(args.cases, args.freq), args.workers, tmp, args.repeat)
            lines += report(f"sine test, {args.freq} lines", results["light"], args.workers)
        if args.heavy_cases > 0:
            results["heavy"] = bench(make_study(args.heavy_cases, args.heavy_freq), args.workers, tmp, args.repeat)
            lines += report(f"sine test, {args.heavy_freq} lines", results["heavy"], args.workers)
            r = results["heavy"]
            per_case = r["serial_loop"] / r["n_cases"]
            if 2 in args.workers:
                sp = r["serial_loop"] / r["workers_2"]
                ok = "met" if sp >= 1.7 else "NOT met"
                lines.append(f"target: >= 1.7x on 2 workers for cases of >= 50 ms ({1e3 * per_case:.0f} ms here): "
                             f"{sp:.2f}x -> {ok}")
        if args.closed_loop_cases > 0:
            results["closed_loop"] = r = bench(make_closed_loop_study(args.closed_loop_cases), args.workers, tmp,
                                               args.repeat)
            lines += report("closed-loop simulation 20-28 Hz", r, args.workers)
            if 2 in args.workers:
                sp = r["serial_loop"] / r["workers_2"]
                lines.append(f"target: >= 1.7x on 2 workers for cases of >= 50 ms "
                             f"({1e3 * r['serial_loop'] / r['n_cases']:.0f} ms here): {sp:.2f}x -> "
                             f"{'met' if sp >= 1.7 else 'NOT met'}")
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    print("\n".join(lines))
    if args.json:
        args.json.write_text(json.dumps(results, indent=2))


if __name__ == "__main__":
    main()
