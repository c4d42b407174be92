"""Benchmark two commits of dynmass against each other, in the same run (issue 15).

Issue 15 (the layered architecture) is done when "the benchmarks in benchmarks/ give
the same ratios as before (no speed lost to the refactor, measured in the same run
against the previous commit)".  This driver measures exactly that: it exports the
``src/`` tree of both commits (``git archive``) into a temporary directory, starts one
long-lived worker subprocess per commit with ``PYTHONPATH=<that tree>/src`` and
otherwise the same environment (same interpreter, same BLAS threads), and sends both
workers the same workloads -- the dynmass calls each benchmark of ``benchmarks/`` times,
with the benchmark's own inputs (the workload builders are imported from the
``bench_*.py`` files of the checkout running this script, so both commits get the same
code for the inputs).  Each workload runs once untimed in each worker (warm-up: numba
compilation, caches), then ``--repeat`` times interleaved base / head / base / head,
and the best of each is kept.  The outputs of the two commits are compared (max
relative difference, printed), and a workload that the base commit's public API lacks
is skipped with the reason.

Default base: ``e01708b`` ("tests: the flight tests build their periodic records with
the module's _periodic_record ..."), the parent of the earliest pure move of the layered
redesign.  Every branch of the refactor forked from it: ``98f0a99`` moved
``sinetest.py``/``forcelimit.py`` into ``vibtest/`` (the earliest move),
``09bc627`` ``timedomain/realtime.py`` into ``realtime/``, ``b4cb28c`` ``studies.py`` into
``studies/``; all three descend from ``e01708b``, the last commit of main with the old
flat tree (``sinetest.py``, ``studies.py``, ``io/run.py``).  Commits after it also add
features and speed-ups (compiled modal sum and closed loop, new applications): the
head/base ratios are those of the whole step, refactor included.

Run::

    nice -n 10 python benchmarks/compare_commits.py [--base COMMIT] [--head HEAD] [--repeat 5]
        [--blas-threads 1] [--sweep-seconds 10] [--only NAME ...] [--json results.json]

Ratios on a loaded, shared machine are noisy: read them with the load averages printed
beside each row, and rerun a row that looks slower before believing it.
"""

from __future__ import annotations

import argparse
import contextlib
import inspect
import json
import math
import os
import pickle
import subprocess
import sys
import tarfile
import tempfile
import time
import traceback
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import IO, Any

BASE_COMMIT = "e01708b34f11dafd89bdc192aa49740f4dd32fb9"
HERE = Path(__file__).resolve().parent

OPTIONS: dict[str, float] = {"sweep_s": 10.0}  #: set by the driver's ``configure`` request
Runner = Callable[[], Any]
Fingerprint = Callable[[Any], dict[str, Any]]


# --------------------------------------------------------------------------- workloads (worker side)
def _dynamic_mass() -> tuple[Runner, Fingerprint]:
    """``CraigBampton.dynamic_mass``, 1500 modes x 4000 lines (``bench_dynamic_mass.py``)."""
    import numpy as np
    from bench_dynamic_mass import random_cb

    cb, f = random_cb(1500), np.linspace(1.0, 2000.0, 4000)
    return lambda: cb.dynamic_mass(f).data, lambda s: {"S": s}


def _sine_test() -> tuple[Runner, Fingerprint]:
    """``dm.sine_test``, 10 000 lines, 8 accelerometers, 2 limits, body (``bench_sinetest.py``)."""
    from bench_sinetest import full_test

    import dynmass as dm

    args, kw, _ = full_test()
    return (lambda: dm.sine_test(*args, **kw),
            lambda r: {k: getattr(r, k) for k in ("level", "interface_force", "drive_force", "recovered")})


def _lmfbs() -> tuple[Runner, Fingerprint]:
    """``dm.lmfbs`` of two 200-DOF substructures, 10 chunks of 10 lines spread over 1-800 Hz (``bench_lmfbs.py``)."""
    import numpy as np
    from bench_lmfbs import N_DOF, N_PAIRS, random_chain

    import dynmass as dm

    fa, fb = random_chain(N_DOF, 1, seed=1), random_chain(N_DOF, 1001, seed=2)
    pairs = list(zip(fa.dofs[-N_PAIRS:], fb.dofs[:N_PAIRS]))
    ma, mb = fa.modes(), fb.modes()
    freq = np.linspace(1.0, 800.0, 2000)
    chunks = [(ma.accelerance(f), mb.accelerance(f)) for f in np.split(freq, 200)[::20]]

    def run() -> list[Any]:
        return [dm.lmfbs([ya, yb], pairs).data[:, ::7, ::7] for ya, yb in chunks]

    return run, lambda out: {"Y": np.stack(out)}


def _flight(alpha: Any) -> Callable[[], tuple[Runner, Fingerprint]]:
    """``dm.identify_force``, 6 channels x 2**17 samples, ``alpha`` fixed or ``"gcv"`` (``bench_flight.py``)."""

    def build() -> tuple[Runner, Fingerprint]:
        from bench_flight import flight_case

        import dynmass as dm

        lv = dm.examples
        model, accel, _, dt = flight_case()
        return (lambda: dm.identify_force(accel, dt, model, lv.FORCE_DOFS, lv.MEAS_DOFS, pre_event=1.0,
                                          difference=True, alpha=alpha),
                lambda est: {"force": est.force, "alpha": est.alpha})

    return build


def _srs() -> tuple[Runner, Fingerprint]:
    """``dm.srs`` of the 6 flight channels x 2**17 samples at 60 frequencies, Q = 10 (``bench_flight.py``)."""
    import numpy as np
    from bench_flight import flight_case

    import dynmass as dm

    _, accel, _, dt = flight_case()
    freq = np.geomspace(2.0, 500.0, 60)
    return lambda: dm.srs(accel, dt, freq, Q=10), lambda s: {"srs": s}


def _random(part: str) -> Callable[[], tuple[Runner, Fingerprint]]:
    """``bench_random.py``: the accelerance (modal sum) alone, or ``psd_response`` + ``rms`` on it."""

    def build() -> tuple[Runner, Fingerprint]:
        import numpy as np
        from bench_random import N_IN, N_LINES, N_OUT, system

        import dynmass as dm

        phi, fn, zeta, mu = system()
        labels = [(k + 1, 3) for k in range(N_OUT + N_IN)]
        mm = dm.ModalModel(phi, fn, zeta, gen_mass=mu, dofs=labels)
        f, s_in = np.linspace(1.0, 2000.0, N_LINES), np.ones((N_LINES, N_IN))
        if part == "accelerance":
            return lambda: mm.accelerance(f, out=labels[:N_OUT], inp=labels[N_OUT:]).data, lambda h: {"H": h}
        acc = mm.accelerance(f, out=labels[:N_OUT], inp=labels[N_OUT:])
        return lambda: dm.psd_response(acc, s_in), lambda r: {"psd": r.psd, "rms": r.rms()}

    return build


def _closed_loop(engine: str | None) -> Callable[[], tuple[Runner, Fingerprint]]:
    """``td.simulate`` of the built-in 5-100 Hz test at 10 kHz, shortened (``bench_timedomain.py``).

    The sweep lasts ``OPTIONS["sweep_s"]`` seconds (``--sweep-seconds``, default 10; the
    benchmark's 2 oct/min is 129.7 s).

    ``engine=None``: the default engine; ``"numpy"``: the numpy path (a commit whose
    ``simulate`` has no ``engine`` keyword has only that path, and is called without it).
    """

    def build() -> tuple[Runner, Fingerprint]:
        from dynmass import timedomain as td

        plant, shaker, ctrl = td.example_setup(5.0, 100.0, rate=60 * math.log2(20.0) / OPTIONS["sweep_s"])
        kw: dict[str, Any] = {}
        if engine is not None and "engine" in inspect.signature(td.simulate).parameters:
            kw["engine"] = engine
        return (lambda: td.simulate(plant, shaker, ctrl, 1e4, progress=False, **kw),
                lambda r: {"data": r.data, "amplitude": r.updates["amplitude"]})

    return build


def _fit_modes() -> tuple[Runner, Fingerprint]:
    """``dm.fit_modes``, pLSCF orders 1..60 on 400 noisy FRFs x 4000 lines (``bench_fit_modes.py``)."""
    import bench_fit_modes as bfm

    import dynmass as dm

    _, frf = bfm.system()
    return lambda: dm.fit_modes(frf, band=bfm.BAND, orders=bfm.ORDER), lambda fit: {"freq": fit.freq, "zeta": fit.zeta}


def _cla() -> tuple[Runner, Fingerprint]:
    """``dynmass.flight.coupled_loads``, 500 modes x 20 000 steps x 20 cases, 30 rows (``bench_cla.py``)."""
    import numpy as np
    from bench_cla import run_dynmass, system

    rng = np.random.default_rng(0)
    sys_, dt = system(500), 1e-3
    t_in, forces, atm = rng.standard_normal((500, 6)), rng.standard_normal((20, 6, 20000)), rng.standard_normal((30, 500))
    return lambda: run_dynmass(sys_, t_in, forces, atm, dt), lambda ex: {"extremes": ex}


@dataclass(frozen=True)
class Workload:
    """One timed dynmass call: its name, the public names it needs and its builder."""

    name: str
    requires: tuple[str, ...]
    build: Callable[[], tuple[Runner, Fingerprint]]


WORKLOADS = (
    Workload("dynamic mass 1500 modes x 4000 lines", ("dynmass.CraigBampton",), _dynamic_mass),
    Workload("sine test 10 000 lines, 8 acc, 2 limits", ("dynmass.sine_test",), _sine_test),
    Workload("LM-FBS 2 x 200 DOF, 10 chunks x 10 lines", ("dynmass.lmfbs",), _lmfbs),
    Workload("flight identify_force, GCV", ("dynmass.identify_force",), _flight("gcv")),
    Workload("flight identify_force, fixed alpha", ("dynmass.identify_force",), _flight(1e-3)),
    Workload("srs 6 ch x 2**17 x 60 freq", ("dynmass.srs",), _srs),
    Workload("random: accelerance 500 modes x 4000 lines", ("dynmass.ModalModel",), _random("accelerance")),
    Workload("random: psd_response + rms", ("dynmass.psd_response",), _random("psd")),
    Workload("closed loop 5-100 Hz sweep, default engine", ("dynmass.timedomain.simulate",), _closed_loop(None)),
    Workload("closed loop 5-100 Hz sweep, numpy path", ("dynmass.timedomain.simulate",), _closed_loop("numpy")),
    Workload("fit_modes orders 1..60", ("dynmass.fit_modes",), _fit_modes),
    Workload("CLA 500 modes x 20 000 steps x 20 cases", ("dynmass.flight.coupled_loads",), _cla),
)


def missing_name(requires: tuple[str, ...]) -> str | None:
    """The first dotted name of ``requires`` that the imported dynmass lacks, else None.

    Parameters
    ----------
    requires : tuple of str
        Dotted names such as ``"dynmass.flight.coupled_loads"``: the first part is imported,
        the rest looked up as attributes (sub-packages imported on the way).

    Examples
    --------
    >>> missing_name(("os.path.join",)) is None
    True
    >>> missing_name(("os.no_such_name",))
    'os.no_such_name'
    """
    import importlib

    for dotted in requires:
        parts = dotted.split(".")
        try:
            obj: Any = importlib.import_module(parts[0])
            for k, part in enumerate(parts[1:], 1):
                try:
                    obj = getattr(obj, part)
                except AttributeError:
                    obj = importlib.import_module(".".join(parts[: k + 1]))
        except (ImportError, AttributeError):
            return dotted
    return None


# --------------------------------------------------------------------------- the worker process
def _send(stream: IO[bytes], msg: Any) -> None:
    """Write one pickled message to ``stream`` and flush it (requests and answers alike)."""
    pickle.dump(msg, stream, protocol=pickle.HIGHEST_PROTOCOL)
    stream.flush()


def _handle(msg: tuple, state: dict[str, Any]) -> Any:
    """Answer one request of the driver: ``info``, ``configure``, ``setup``, ``run`` or ``drop``."""
    op = msg[0]
    if op == "configure":
        OPTIONS.update(msg[1])
        return dict(OPTIONS)
    if op == "info":
        import numpy as np

        import dynmass

        return {"dynmass": dynmass.__file__, "numpy": np.__version__, "python": sys.version.split()[0]}
    wl = {w.name: w for w in WORKLOADS}[msg[1]]
    if op == "setup":
        lacking = missing_name(wl.requires)
        if lacking is not None:
            return {"skip": f"this commit has no {lacking}"}
        t0 = time.perf_counter()
        run, fingerprint = wl.build()
        run()  # warm-up, untimed: numba compilation, caches, first-touch pages
        state[wl.name] = (run, fingerprint)
        return {"setup_s": time.perf_counter() - t0}
    if op == "run":
        run, fingerprint = state[wl.name]
        t0, c0 = time.perf_counter(), time.process_time()
        out = run()
        wall, cpu = time.perf_counter() - t0, time.process_time() - c0
        return {"wall": wall, "cpu": cpu, "out": fingerprint(out) if msg[2] else None}
    if op == "drop":
        state.pop(wl.name, None)
        return {}
    raise ValueError(f"unknown request {op!r}")


def worker_main() -> None:
    """Serve the driver's pickled requests on stdin; answers go to the original stdout.

    Anything the workloads print goes to stderr, so it cannot corrupt the answers.
    """
    answers = os.fdopen(os.dup(1), "wb")
    os.dup2(2, 1)
    sys.stdout = sys.stderr
    requests = sys.stdin.buffer
    state: dict[str, Any] = {}
    while True:
        try:
            msg = pickle.load(requests)
        except EOFError:
            return
        if msg[0] == "quit":
            return
        try:
            _send(answers, {"ok": _handle(msg, state)})
        except Exception:  # the driver reports it and goes on with the other workloads
            _send(answers, {"error": traceback.format_exc()})


# --------------------------------------------------------------------------- the driver
class Worker:
    """A worker subprocess running this file with ``--worker`` on one exported tree."""

    def __init__(self, label: str, tree: Path, blas_threads: int) -> None:
        env = dict(os.environ, PYTHONPATH=str(tree / "src"), NUMBA_CACHE_DIR=str(tree / "numba_cache"))
        for var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
            env[var] = str(blas_threads)
        self.label = label
        self.proc = subprocess.Popen([sys.executable, str(Path(__file__).resolve()), "--worker"],
                                     stdin=subprocess.PIPE, stdout=subprocess.PIPE, env=env, cwd=str(HERE))

    def ask(self, *msg: Any) -> dict[str, Any]:
        """Send one request; return the answer, or ``{"error": text}``."""
        assert self.proc.stdin is not None and self.proc.stdout is not None
        _send(self.proc.stdin, msg)
        try:
            ans = pickle.load(self.proc.stdout)
        except EOFError:
            return {"error": f"the {self.label} worker died (exit code {self.proc.wait()})"}
        return ans["ok"] if "ok" in ans else ans

    def close(self) -> None:
        """Ask the worker to quit, and wait for it."""
        with contextlib.suppress(BrokenPipeError, OSError):
            assert self.proc.stdin is not None
            _send(self.proc.stdin, ("quit",))
            self.proc.stdin.close()
        try:
            self.proc.wait(timeout=30)
        except subprocess.TimeoutExpired:
            self.proc.kill()
            self.proc.wait()


def git(*args: str) -> str:
    """Output of a git command in the repository holding this file."""
    return subprocess.run(["git", "-C", str(HERE.parent), *args], check=True, capture_output=True, text=True).stdout.strip()


@contextlib.contextmanager
def exported(commits: dict[str, str]) -> Iterator[dict[str, Path]]:
    """Export ``src/`` of each commit with ``git archive`` into a temporary directory, removed afterwards.

    Parameters
    ----------
    commits : dict
        ``{label: full sha}``.

    Yields
    ------
    dict
        ``{label: tree}``, each tree holding ``src/`` of its commit.
    """
    with tempfile.TemporaryDirectory(prefix="dynmass-compare-") as tmp:
        trees = {}
        for label, sha in commits.items():
            tree = Path(tmp) / label
            tree.mkdir()
            tar = tree / "src.tar"
            git("archive", "--format=tar", "-o", str(tar), sha, "src")
            with tarfile.open(tar) as tf:
                tf.extractall(tree, filter="data")
            tar.unlink()
            trees[label] = tree
        yield trees


def max_rel_diff(a: dict[str, Any], b: dict[str, Any]) -> float:
    """Largest ``max |a_k - b_k| / max |b_k|`` over the arrays of two fingerprints (inf on a shape mismatch).

    Examples
    --------
    >>> import numpy as np
    >>> max_rel_diff({"x": np.array([1.0, 2.0])}, {"x": np.array([1.0, 2.002])})  # doctest: +ELLIPSIS
    0.000999...
    """
    import numpy as np

    worst = 0.0
    for key in b:
        x, y = np.asarray(a.get(key)), np.asarray(b[key])
        if x.shape != y.shape:
            return math.inf
        scale = float(np.max(np.abs(y))) if y.size else 0.0
        diff = float(np.max(np.abs(x - y))) if y.size else 0.0
        worst = max(worst, diff / scale if scale > 0 else diff)
    return worst


def load1() -> float:
    """The 1-minute load average (nan where the OS has none)."""
    try:
        return os.getloadavg()[0]
    except (AttributeError, OSError):
        return math.nan


def measure(wl: Workload, workers: dict[str, Worker], repeat: int) -> dict[str, Any]:
    """Set up ``wl`` in both workers, time it interleaved base/head ``repeat`` times, compare the outputs.

    Returns
    -------
    dict
        ``name``, ``load_before``/``load_after``, and either ``skip`` (the reason) or, per
        label, the best wall time ``<label>_best`` and all times ``<label>_times``, the
        ratio ``head_over_base``, the same of the best CPU times ``cpu_head_over_base``
        (less sensitive to the load with one BLAS thread) and ``max_rel_diff`` of the outputs.
    """
    row: dict[str, Any] = {"name": wl.name, "load_before": load1()}
    for label, w in workers.items():
        ans = w.ask("setup", wl.name)
        if "skip" in ans or "error" in ans:
            row["skip"] = f"{label}: {ans.get('skip') or ans['error'].strip().splitlines()[-1]}"
            if "error" in ans:
                print(ans["error"], file=sys.stderr)
            break
        row[f"{label}_setup_s"] = ans["setup_s"]
    if "skip" not in row:
        outs: dict[str, Any] = {}
        for k in range(repeat):
            for label, w in workers.items():
                ans = w.ask("run", wl.name, k == 0)
                if "error" in ans:
                    raise RuntimeError(f"{wl.name} failed in the {label} worker:\n{ans['error']}")
                row.setdefault(f"{label}_times", []).append(ans["wall"])
                row.setdefault(f"{label}_cpu", []).append(ans["cpu"])
                if k == 0:
                    outs[label] = ans["out"]
        for label in workers:
            row[f"{label}_best"] = min(row[f"{label}_times"])
        row["head_over_base"] = row["head_best"] / row["base_best"]
        row["cpu_head_over_base"] = min(row["head_cpu"]) / min(row["base_cpu"])
        row["max_rel_diff"] = max_rel_diff(outs["head"], outs["base"])
    for w in workers.values():
        w.ask("drop", wl.name)
    row["load_after"] = load1()
    return row


def format_table(rows: list[dict[str, Any]]) -> str:
    """The rows of :func:`measure` as a Markdown table (skipped workloads with their reason).

    Examples
    --------
    >>> print(format_table([{"name": "w", "base_best": 0.2, "head_best": 0.1, "head_over_base": 0.5,
    ...                      "cpu_head_over_base": 0.55, "max_rel_diff": 1e-15, "load_before": 2.0, "load_after": 3.1}]))
    | workload | base best [s] | head best [s] | head/base | CPU head/base | max rel. diff | load before/after |
    |---|---:|---:|---:|---:|---:|---:|
    | w | 0.2000 | 0.1000 | 0.50 | 0.55 | 1.0e-15 | 2.0 / 3.1 |
    """
    lines = ["| workload | base best [s] | head best [s] | head/base | CPU head/base | max rel. diff | load before/after |",
             "|---|---:|---:|---:|---:|---:|---:|"]
    for r in rows:
        load = f"{r['load_before']:.1f} / {r['load_after']:.1f}"
        if "skip" in r:
            lines.append(f"| {r['name']} | -- | -- | skipped: {r['skip']} | | | {load} |")
        else:
            lines.append(f"| {r['name']} | {r['base_best']:.4f} | {r['head_best']:.4f} | {r['head_over_base']:.2f} "
                         f"| {r['cpu_head_over_base']:.2f} | {r['max_rel_diff']:.1e} | {load} |")
    return "\n".join(lines)


def parse_args(argv: list[str] | None = None) -> argparse.Namespace:
    """The command line of the driver (``--worker`` is the internal worker mode)."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--base", default=BASE_COMMIT, help="base commit (default: the last one before issue 15's moves)")
    ap.add_argument("--head", default="HEAD", help="head commit (default HEAD)")
    ap.add_argument("--repeat", type=int, default=5, help="timed runs per commit and workload, best kept")
    ap.add_argument("--blas-threads", type=int, default=1, help="BLAS threads of both workers")
    ap.add_argument("--sweep-seconds", type=float, default=10.0, help="length of the closed-loop sweep")
    ap.add_argument("--only", nargs="*", default=None, help="workloads whose name contains one of these words")
    ap.add_argument("--json", type=Path, default=None, help="save the rows and the run's metadata here")
    ap.add_argument("--worker", action="store_true", help=argparse.SUPPRESS)
    return ap.parse_args(argv)


def main(argv: list[str] | None = None) -> int:
    """Export both commits, run the workloads, print the table (and save it with ``--json``)."""
    args = parse_args(argv)
    if args.worker:
        worker_main()
        return 0
    commits = {"base": git("rev-parse", "--verify", f"{args.base}^{{commit}}"),
               "head": git("rev-parse", "--verify", f"{args.head}^{{commit}}")}
    chosen = [w for w in WORKLOADS if not args.only or any(s.lower() in w.name.lower() for s in args.only)]
    for label, sha in commits.items():
        print(f"{label}: {git('log', '-1', '--format=%h %ad %s', '--date=short', sha)[:110]}")
    print(f"best of {args.repeat}, interleaved; {args.blas_threads} BLAS thread(s); closed-loop sweep "
          f"{args.sweep_seconds:g} s; load average {load1():.1f} on {os.cpu_count()} cores")
    rows: list[dict[str, Any]] = []
    with exported(commits) as trees:
        workers = {label: Worker(label, tree, args.blas_threads) for label, tree in trees.items()}
        try:
            for label, w in workers.items():
                info = w.ask("info")
                if "error" in info or not info["dynmass"].startswith(str(trees[label])):
                    raise RuntimeError(f"the {label} worker does not import its own tree: {info}")
                w.ask("configure", {"sweep_s": args.sweep_seconds})
            for wl in chosen:
                row = measure(wl, workers, args.repeat)
                rows.append(row)
                print(format_table([row]).splitlines()[-1], flush=True)
        finally:
            for w in workers.values():
                w.close()
    print()
    print(format_table(rows))
    if args.json is not None:
        meta = {"base": commits["base"], "head": commits["head"], "repeat": args.repeat,
                "blas_threads": args.blas_threads, "sweep_s": args.sweep_seconds, "cores": os.cpu_count()}
        args.json.write_text(json.dumps({"meta": meta, "rows": rows}, indent=1, default=float))
    return 0


if __name__ == "__main__":
    sys.exit(main())
