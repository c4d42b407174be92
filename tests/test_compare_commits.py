"""The pure helpers of benchmarks/compare_commits.py (table, output agreement, API probe); no timing here."""

from __future__ import annotations

import importlib.util
import math
import sys
from pathlib import Path

import numpy as np

_PATH = Path(__file__).resolve().parents[1] / "benchmarks" / "compare_commits.py"
_spec = importlib.util.spec_from_file_location("compare_commits", _PATH)
assert _spec is not None and _spec.loader is not None
cc = importlib.util.module_from_spec(_spec)
sys.modules["compare_commits"] = cc  # its dataclass looks its module up
_spec.loader.exec_module(cc)


def test_table_has_one_row_per_workload_and_states_the_skip_reason():
    rows = [{"name": "a", "base_best": 0.25, "head_best": 0.3, "head_over_base": 1.2, "cpu_head_over_base": 1.1,
             "max_rel_diff": 3e-14,
             "load_before": 1.25, "load_after": 2.0},
            {"name": "b", "skip": "base: this commit has no dynmass.fit_modes", "load_before": 2.0, "load_after": 2.0}]
    lines = cc.format_table(rows).splitlines()
    assert len(lines) == 2 + len(rows)
    assert all(line.count("|") == lines[0].count("|") for line in lines)
    assert lines[2].split("|")[1:-1] == [" a ", " 0.2500 ", " 0.3000 ", " 1.20 ", " 1.10 ", " 3.0e-14 ", " 1.2 / 2.0 "]
    assert "skipped: base: this commit has no dynmass.fit_modes" in lines[3]


def test_max_rel_diff_is_the_worst_array_relative_to_its_own_maximum():
    rng = np.random.default_rng(0)
    x = rng.standard_normal((7, 3)) + 1j * rng.standard_normal((7, 3))
    y = x.copy()
    y[2, 1] += 1e-6
    z = np.array([4.0, -8.0])
    got = cc.max_rel_diff({"x": y, "z": z * (1 + 1e-9)}, {"x": x, "z": z})
    assert math.isclose(got, max(1e-6 / np.abs(x).max(), 8e-9 / 8.0), rel_tol=1e-6)
    assert cc.max_rel_diff({"x": x[:3]}, {"x": x}) == math.inf


def test_missing_name_finds_an_absent_public_name():
    assert cc.missing_name(("dynmass.flight.identify_force", "dynmass.sine_test")) is None
    assert cc.missing_name(("dynmass.sine_test", "dynmass.no_such_function")) == "dynmass.no_such_function"
    assert cc.missing_name(("dynmass.no_such_package.f",)) == "dynmass.no_such_package.f"
