"""Bad-input sweep: every public entry point x the bad inputs it was tried with.

Each row of :data:`ROWS` is one bad call: the entry point, a description of the bad
input, a zero-argument callable that makes the call, the :mod:`dynmass.errors` class
the user must get and a regex the message must match (at least the argument's name).
The parametrised test checks that

* the exception is a :class:`dynmass.errors.DynmassError` (and of the expected class),
* its message matches the regex (it names the argument),
* it was *raised by dynmass code*: the last frame of its traceback is a file of the
  dynmass package, so no bare numpy/scipy traceback escapes from deep inside.

The same table is the documentation: ``tools/gen_errors_doc.py`` renders it (with the
messages the calls really produce) into ``docs/errors.md``, and
:func:`test_errors_doc_is_up_to_date` fails when the committed page differs.
Rows marked ``xfail`` are known gaps in modules whose owners are still working on them.
"""

from __future__ import annotations

import atexit
import dataclasses
import functools
import importlib.util
import re
import shutil
import sys
import tempfile
import traceback
import warnings
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import scipy.sparse as sp

import dynmass as dm
from dynmass import timedomain as td
from dynmass.errors import (
    AllocationError,
    DynmassError,
    FileFormatError,
    FrequencyGridError,
    InputTypeError,
    LabelError,
    PhysicsError,
    ShapeError,
    SingularSystemError,
)
from dynmass.examples.setups import example_plant, example_setup, example_shaker
from dynmass.timedomain.control_options import GROUPS

ROOT = Path(__file__).resolve().parents[1]
PACKAGE_DIR = Path(dm.__file__).resolve().parent


@dataclass(frozen=True)
class Row:
    """One bad call: ``call()`` must raise ``exc`` with a message matching ``match``."""

    entry: str
    bad: str
    call: Callable[[], Any]
    exc: type[DynmassError]
    match: str
    xfail: str | None = None


# ------------------------------------------------------------------ small models
F = np.array([5.0, 10.0, 20.0])
NAN = float("nan")
INF = float("inf")
Z3 = (1, 3)


@functools.cache
def tmpdir() -> Path:
    """A scratch folder for the file rows (its path is masked in the docs), removed at exit."""
    path = Path(tempfile.mkdtemp(prefix="dynmass-bad-input-"))
    atexit.register(shutil.rmtree, path, ignore_errors=True)
    return path


def tmpfile(name: str, content: bytes | str | None = None) -> Path:
    p = tmpdir() / name
    if content is not None:
        p.write_bytes(content.encode() if isinstance(content, str) else content)
    return p


@functools.cache
def cb() -> dm.CraigBampton:
    return dm.examples.spacecraft(n_modes=6)


@functools.cache
def cb_plain() -> dm.CraigBampton:
    return dm.CraigBampton([[2.0]], [[1.0]], [10.0], 0.02, boundary=[Z3])


@functools.cache
def survey() -> dm.ModalModel:
    return dm.examples.shaker_survey()


@functools.cache
def fe() -> dm.FEModel:
    k = 1e4 * np.array([[2.0, -1.0], [-1.0, 1.0]])
    return dm.FEModel(np.eye(2), k, None, [(1, 1), (2, 1)])


def dmass(n: int = 1, freq: Any = F, node: int = 1, value: complex = 2.0) -> dm.DynamicMass:
    labels = [(node + i, 3) for i in range(n)]
    f = np.asarray(freq, float)
    return dm.DynamicMass(f, np.broadcast_to(value * np.eye(n, dtype=complex), (f.size, n, n)), labels, labels)


def accel(n: int = 1, node: int = 1) -> dm.Accelerance:
    return dmass(n, node=node).inv()


@functools.cache
def huge_sparse_fe(n: int = 100_000) -> dm.FEModel:
    """A model too large for any dense operation (cheap to build: diagonal sparse matrices)."""
    eye = sp.identity(n, format="csr")
    return dm.FEModel(eye, 1e4 * eye, None, dm.dofs(range(1, n + 1), "0"))


@functools.cache
def huge_modal(n_dof: int = 20_000) -> dm.ModalModel:
    """A modal model with many DOFs whose shape matrix is a zero-copy broadcast view."""
    shapes = np.broadcast_to(np.ones((1, 1)), (n_dof, 1))
    return dm.ModalModel(shapes, [10.0], 0.02, dofs=dm.dofs(range(1, n_dof + 1), "0"))


@functools.cache
def wide_cb(n_b: int = 200) -> dm.CraigBampton:
    """A Craig-Bampton model with a 200-DOF interface: 640 kB per frequency line."""
    return dm.CraigBampton(np.eye(n_b), np.full((n_b, 1), 0.01), [10.0], 0.02, boundary=dm.dofs(range(1, n_b + 1), "0"))


def sine(**kw: Any) -> Any:
    ex = dm.examples
    args: dict[str, Any] = dict(
        shaker=survey(), specimen=cb(), interface=ex.TABLE_DOFS, drive=ex.DRIVE, control=(13, 3),
        level=dm.SineProfile.from_ms2([5, 100], 9.81), freq=np.geomspace(5, 100, 20), fixture=ex.survey_fixture(),
    )
    args.update(kw)
    return dm.sine_test(**args)


def profile() -> dm.SineProfile:
    return dm.SineProfile.from_g([5.0, 100.0], 1.0)


@functools.cache
def composite() -> dm.ModalModel:
    return dm.examples.composite_modes(fmax=200.0)


def identify(**kw: Any) -> Any:
    ex = dm.examples
    args: dict[str, Any] = dict(
        accel=np.zeros((2000, 6)), dt=1e-3, model=composite(), force_dofs=ex.FORCE_DOFS, meas_dofs=ex.MEAS_DOFS,
    )
    args.update(kw)
    return dm.identify_force(**args)


def predict(**kw: Any) -> Any:
    ex = dm.examples
    args: dict[str, Any] = dict(
        force=np.zeros((2000, 6)), model=composite(), force_dofs=ex.FORCE_DOFS, interface=ex.LV_INTERFACE,
        old=ex.spacecraft(n_modes=6), new=ex.new_spacecraft(), dt=1e-3,
    )
    args.update(kw)
    return dm.predict_response(**args)


@functools.cache
def plant() -> td.Plant:
    return example_plant(n_modes=6)


def controller(**kw: Any) -> td.SineController:
    """The constructor with ``kw``; a setting of an option group goes into that group (LoopOptions, ...)."""
    args: dict[str, Any] = dict(sweep=td.SineSweep(20.0, 21.0, 4.0), reference=9.81, control="C1")
    groups: dict[str, dict[str, Any]] = {}
    for key, value in kw.items():
        group = next((g for g, cls in GROUPS.items() if key in {f.name for f in dataclasses.fields(cls)}), None)
        if group is None:
            args[key] = value
        else:
            groups.setdefault(group, {})[key] = value
    opts = {g: GROUPS[g](**v) for g, v in groups.items()}
    return td.SineController(args.pop("sweep"), args.pop("reference"), args.pop("control"), **args, **opts)


def started(ctrl: td.SineController) -> td.SineController:
    ctrl.start(2000.0, gain=1.0)
    return ctrl


def run_sim(**kw: Any) -> Any:
    args: dict[str, Any] = dict(plant=plant(), shaker=example_shaker(), controller=controller(), fs=2000.0,
                                duration=0.05, progress=False)
    args.update(kw)
    return td.simulate(**args)


def study_file(text: str) -> Path:
    return tmpfile("study.toml", text)


R = Row
S = dm.SineProfile
FL = dm.forcelimit

# ------------------------------------------------------------------------ the table
ROWS: list[Row] = [
    # ---- DOF labels
    R("dm.dofs", "component 7", lambda: dm.dofs(1, "7"), LabelError, r"components: expected 1..6"),
    R("dm.dofs", "empty component string", lambda: dm.dofs(1, ""), LabelError, r"components"),
    R("dm.dofs", "components not digits ('1x')", lambda: dm.dofs(1, "1x"), LabelError, r"components"),
    R("dm.dofs", "components as list with a letter", lambda: dm.dofs(1, [1, "a"]), LabelError, r"components"),
    R("dm.dofs", "negative node id", lambda: dm.dofs(-1, "3"), LabelError, r"nodes.*>= 0"),
    R("dm.dofs", "node id not an integer (1.5)", lambda: dm.dofs(1.5, "3"), LabelError, r"nodes"),
    R("dm.dofs", "nodes = None", lambda: dm.dofs(None, "3"), LabelError, r"nodes"),
    R("dm.dofs", "nodes as a string", lambda: dm.dofs("abc", "3"), LabelError, r"nodes"),
    R("dm.dofs", "repeated component ('33')", lambda: dm.dofs(1, "33"), LabelError, r"components.*once"),
    R("dm.dofs", "repeated node id", lambda: dm.dofs([4, 4], "3"), LabelError, r"nodes.*once"),
    R("dm.as_dofs", "None", lambda: dm.as_dofs(None), InputTypeError, r"dofs"),
    R("dm.as_dofs", "a bare integer", lambda: dm.as_dofs(5), LabelError, r"dofs"),
    R("dm.as_dofs", "a string", lambda: dm.as_dofs("13"), LabelError, r"dofs"),
    R("dm.as_dofs", "a triple (1, 2, 3)", lambda: dm.as_dofs([(1, 2, 3)]), LabelError, r"dofs.*pair"),
    R("dm.as_dofs", "non-integer node 1.5", lambda: dm.as_dofs([(1.5, 2)]), LabelError, r"dofs.*integer"),
    R("dm.as_dofs", "component 9", lambda: dm.as_dofs([(1, 9)]), LabelError, r"dofs.*component"),
    R("dm.as_dofs", "node as a string", lambda: dm.as_dofs([("a", 1)]), LabelError, r"dofs.*node"),
    R("dm.as_dofs", "duplicate labels", lambda: dm.as_dofs([(1, 1), (1, 1)]), LabelError, r"dofs.*duplicate"),
    R("dm.as_dofs", "NaN node", lambda: dm.as_dofs([(NAN, 1)]), LabelError, r"dofs"),
    # ---- containers
    R("dm.DynamicMass", "unsorted freq", lambda: dm.DynamicMass([2.0, 1.0], np.ones((2, 1, 1)), [Z3], [Z3]),
      FrequencyGridError, r"freq.*increasing"),
    R("dm.DynamicMass", "duplicate frequency", lambda: dm.DynamicMass([1.0, 1.0], np.ones((2, 1, 1)), [Z3], [Z3]),
      FrequencyGridError, r"freq.*increasing"),
    R("dm.DynamicMass", "NaN in freq", lambda: dm.DynamicMass([1.0, NAN], np.ones((2, 1, 1)), [Z3], [Z3]),
      PhysicsError, r"freq.*NaN"),
    R("dm.DynamicMass", "negative freq", lambda: dm.DynamicMass([-1.0, 1.0], np.ones((2, 1, 1)), [Z3], [Z3]),
      FrequencyGridError, r"freq.*>= 0"),
    R("dm.DynamicMass", "2-D freq", lambda: dm.DynamicMass(np.ones((2, 2)), np.ones((2, 1, 1)), [Z3], [Z3]),
      ShapeError, r"freq"),
    R("dm.DynamicMass", "empty freq", lambda: dm.DynamicMass([], np.ones((0, 1, 1)), [Z3], [Z3]),
      ShapeError, r"freq.*non-empty"),
    R("dm.DynamicMass", "data shape does not match freq/out/inp",
      lambda: dm.DynamicMass(F, np.ones((3, 2, 2)), [Z3], [Z3]), ShapeError, r"data.*expected shape"),
    R("dm.DynamicMass", "1-D data", lambda: dm.DynamicMass(F, np.ones(3), [Z3], [Z3]), ShapeError, r"data"),
    R("dm.DynamicMass", "inf in data", lambda: dm.DynamicMass(F, np.full((3, 1, 1), INF), [Z3], [Z3]),
      PhysicsError, r"data.*NaN or inf"),
    R("dm.DynamicMass", "data of strings", lambda: dm.DynamicMass(F, np.full((3, 1, 1), "a"), [Z3], [Z3]),
      InputTypeError, r"data.*numeric"),
    R("dm.DynamicMass", "data = None", lambda: dm.DynamicMass(F, None, [Z3], [Z3]), InputTypeError, r"data"),
    R("dm.DynamicMass", "ragged data", lambda: dm.DynamicMass([1.0], [[[1.0]], [[1.0, 2.0]]], [Z3], [Z3]),
      InputTypeError, r"data"),
    R("dm.DynamicMass", "duplicate out labels", lambda: dm.DynamicMass(F, np.ones((3, 2, 1)), [Z3, Z3], [Z3]),
      LabelError, r"out.*duplicate"),
    R("dm.DynamicMass", "malformed inp label", lambda: dm.DynamicMass(F, np.ones((3, 1, 1)), [Z3], [(1, 2, 3)]),
      LabelError, r"inp"),
    R("dm.Accelerance", "freq as a string", lambda: dm.Accelerance("1 2 3", np.ones((3, 1, 1)), [Z3], [Z3]),
      InputTypeError, r"freq"),
    R("dm.Accelerance", "unsorted freq", lambda: dm.Accelerance([3.0, 1.0, 2.0], np.ones((3, 1, 1)), [Z3], [Z3]),
      FrequencyGridError, r"freq"),
    R("dm.Accelerance", "NaN in data", lambda: dm.Accelerance(F, np.full((3, 1, 1), NAN), [Z3], [Z3]),
      PhysicsError, r"data"),
    R("dm.Accelerance", "too few out labels", lambda: dm.Accelerance(F, np.ones((3, 2, 2)), [Z3], [Z3, (2, 3)]),
      ShapeError, r"data.*\(n_freq, n_out, n_in\)"),
    R("DynamicMass.inv", "non-square (2 out, 1 inp)",
      lambda: dm.DynamicMass(F, np.ones((3, 2, 1)), [Z3, (2, 3)], [Z3]).inv(), ShapeError, r"inv.*square"),
    R("DynamicMass.inv", "singular at some lines",
      lambda: dm.DynamicMass(F, np.zeros((3, 2, 2)), [Z3, (2, 3)], [Z3, (2, 3)]).inv(),
      SingularSystemError, r"inv.*singular.*Hz"),
    R("Accelerance.inv", "non-square", lambda: dm.Accelerance(F, np.ones((3, 1, 2)), [Z3], [Z3, (2, 3)]).inv(),
      ShapeError, r"inv.*square"),
    R("Accelerance.inv", "singular (zero accelerance)", lambda: dm.Accelerance(F, np.zeros((3, 1, 1)), [Z3], [Z3]).inv(),
      SingularSystemError, r"inv.*singular"),
    R(".sel", "unknown out label", lambda: dmass().sel(out=[(9, 9 - 6)]), LabelError, r"out.*unknown"),
    R(".sel", "malformed inp label", lambda: dmass().sel(inp=[(1,)]), LabelError, r"inp"),
    R(".sel", "duplicate labels", lambda: dmass().sel(out=[Z3, Z3]), LabelError, r"out.*duplicate"),
    R(".sel", "inp = a number", lambda: dmass().sel(inp=3.0), LabelError, r"inp"),
    R(".sel", "empty selection", lambda: dmass().sel(out=[]), LabelError, r"out.*at least one"),
    R(".relabel", "node id as a string", lambda: dmass().relabel({1: "a"}), LabelError, r"nodes"),
    R(".relabel", "two nodes renamed onto one", lambda: dmass(2).relabel({1: 2}), LabelError, r"out.*duplicate"),
    R(".relabel", "nodes as a list of pairs", lambda: dmass().relabel([(1, 13)]), InputTypeError, r"nodes"),
    R("DynamicMass +/-", "different frequency grids", lambda: dmass() + dmass(freq=[1.0, 2.0, 3.0]),
      FrequencyGridError, r"\+: the frequency grids"),
    R("DynamicMass +/-", "DynamicMass - Accelerance", lambda: dmass() - accel(), InputTypeError, r"-: both operands"),
    R("DynamicMass +/-", "DynamicMass + number", lambda: dmass() + 1.0, InputTypeError, r"\+"),
    R("DynamicMass +/-", "scaled by an array", lambda: dmass() * np.ones(3), InputTypeError, r"\*"),
    R("Accelerance.attach", "dS is an Accelerance", lambda: accel().attach(accel()), InputTypeError, r"dS"),
    R("Accelerance.attach", "dS is a numpy array", lambda: accel().attach(np.ones((3, 1, 1))), InputTypeError, r"dS"),
    R("Accelerance.attach", "dS not square", lambda: accel().attach(dm.DynamicMass(F, np.ones((3, 1, 1)), [Z3], [(2, 3)])),
      LabelError, r"dS.*square"),
    R("Accelerance.attach", "dS on another frequency grid", lambda: accel().attach(dmass(freq=[1.0, 2.0, 3.0])),
      FrequencyGridError, r"attach.*frequency grids"),
    R("Accelerance.attach", "dS at DOFs the accelerance lacks", lambda: accel().attach(dmass(node=7)),
      LabelError, r"attach.*missing"),
    R("Accelerance.attach", "singular coupled system (attach -M to M^-1)", lambda: accel().attach(-dmass()),
      SingularSystemError, r"attach.*singular.*Hz"),
    # ---- rigid body, recovery
    R("dm.dofs", "a node id beyond 32 bits", lambda: dm.dofs(2**40, "1"), LabelError, r"node ids must be 0\.\.2147483647"),
    R("dm.io.save", "path None", lambda: dm.io.save(cb(), None), InputTypeError, r"path.*NoneType"),
    R("FEModel.modes", "more modes than DOFs", lambda: dm.examples.spacecraft_fe().modes(n=100), ShapeError,
      r"n: the model has 48 DOFs, so 48 modes at most; 100 were asked for"),
    R("FEModel.craig_bampton", "more modes than interior DOFs",
      lambda: dm.examples.spacecraft_fe().craig_bampton(dm.dofs(1), n_modes=100), ShapeError,
      r"n_modes: the model has 42 interior DOFs"),
    R("dm.RigidBody", "zero mass", lambda: dm.RigidBody(0.0, inertia=[1, 1, 1]), PhysicsError, r"mass.*> 0"),
    R("dm.RigidBody", "principal moments breaking the triangle inequality", lambda: dm.RigidBody(1.0, inertia=[1, 1, 5]),
      PhysicsError, r"inertia.*triangle inequality"),
    R("dm.RigidBody", "negative mass", lambda: dm.RigidBody(-5.0, inertia=[1, 1, 1]), PhysicsError, r"mass"),
    R("dm.RigidBody", "NaN mass", lambda: dm.RigidBody(NAN, inertia=[1, 1, 1]), PhysicsError, r"mass.*NaN"),
    R("dm.RigidBody", "mass as an array", lambda: dm.RigidBody([1.0, 2.0], inertia=[1, 1, 1]), ShapeError, r"mass"),
    R("dm.RigidBody", "mass as a string", lambda: dm.RigidBody("10 kg", inertia=[1, 1, 1]), InputTypeError, r"mass"),
    R("dm.RigidBody", "cg with 2 coordinates", lambda: dm.RigidBody(1.0, cg=(0, 0), inertia=[1, 1, 1]),
      ShapeError, r"cg"),
    R("dm.RigidBody", "inf in ref", lambda: dm.RigidBody(1.0, inertia=[1, 1, 1], ref=(0, 0, INF)), PhysicsError, r"ref"),
    R("dm.RigidBody", "inertia missing", lambda: dm.RigidBody(1.0), PhysicsError, r"inertia"),
    R("dm.RigidBody", "non-symmetric inertia", lambda: dm.RigidBody(1.0, inertia=[[1, 0.5, 0], [0, 1, 0], [0, 0, 1]]),
      PhysicsError, r"inertia.*symmetric"),
    R("dm.RigidBody", "negative principal inertia", lambda: dm.RigidBody(1.0, inertia=[1, -1, 1]),
      PhysicsError, r"inertia.*positive definite"),
    R("dm.RigidBody", "inertia 2x2", lambda: dm.RigidBody(1.0, inertia=np.eye(2)), PhysicsError, r"inertia.*3x3"),
    R("dm.RigidBody", "node id as a string", lambda: dm.RigidBody(1.0, inertia=[1, 1, 1], node="a"), LabelError, r"node"),
    R("dm.RigidBody", "negative node id", lambda: dm.RigidBody(1.0, inertia=[1, 1, 1], node=-3), LabelError, r"node"),
    R("RigidBody.dynamic_mass", "unsorted freq", lambda: dm.RigidBody(1.0, inertia=[1, 1, 1]).dynamic_mass([2.0, 1.0]),
      FrequencyGridError, r"freq"),
    R("RigidBody.dynamic_mass", "NaN line", lambda: dm.RigidBody(1.0, inertia=[1, 1, 1]).dynamic_mass([1.0, NAN]),
      PhysicsError, r"freq.*NaN"),
    R("RigidBody.dynamic_mass", "empty grid", lambda: dm.RigidBody(1.0, inertia=[1, 1, 1]).dynamic_mass([]),
      ShapeError, r"freq.*non-empty"),
    R("dm.Recovery", "1-D atm", lambda: dm.Recovery(np.ones(7), [(201, 1)]), ShapeError, r"atm"),
    R("dm.Recovery", "NaN in atm", lambda: dm.Recovery(np.full((1, 7), NAN), [(201, 1)]), PhysicsError, r"atm.*NaN"),
    R("dm.Recovery", "rows != labels", lambda: dm.Recovery(np.ones((2, 7)), [(201, 1)]), ShapeError, r"atm.*labels"),
    R("dm.Recovery", "duplicate labels", lambda: dm.Recovery(np.ones((2, 7)), [(201, 1), (201, 1)]),
      LabelError, r"labels.*duplicate"),
    R("dm.Recovery", "atm of strings", lambda: dm.Recovery([["a"] * 7], [(201, 1)]), InputTypeError, r"atm"),
    # ---- Craig-Bampton
    R("dm.CraigBampton", "mbb not square", lambda: dm.CraigBampton(np.ones((2, 3)), np.ones((2, 1)), [10.0], boundary=[Z3, (1, 4)]),
      ShapeError, r"mbb.*square"),
    R("dm.CraigBampton", "mbb not symmetric", lambda: dm.CraigBampton([[2.0, 1.0], [0.0, 2.0]], np.ones((2, 1)), [10.0],
                                                                      boundary=[Z3, (1, 4)]),
      PhysicsError, r"mbb.*symmetric"),
    R("dm.CraigBampton", "negative mass (mbb not positive definite)", lambda: dm.CraigBampton([[-2.0]], [[1.0]], [10.0], boundary=[Z3]),
      PhysicsError, r"mbb.*positive definite"),
    R("dm.CraigBampton", "zero mass", lambda: dm.CraigBampton([[0.0]], [[1.0]], [10.0], boundary=[Z3]),
      PhysicsError, r"mbb.*positive definite"),
    R("dm.CraigBampton", "NaN in mbb", lambda: dm.CraigBampton([[NAN]], [[1.0]], [10.0], boundary=[Z3]), PhysicsError, r"mbb.*NaN"),
    R("dm.CraigBampton", "mbq with the wrong number of rows", lambda: dm.CraigBampton([[2.0]], np.ones((2, 1)), [10.0], boundary=[Z3]),
      ShapeError, r"mbq"),
    R("dm.CraigBampton", "freq count != modes", lambda: dm.CraigBampton([[2.0]], [[1.0]], [10.0, 20.0], boundary=[Z3]),
      ShapeError, r"freq"),
    R("dm.CraigBampton", "zero modal frequency", lambda: dm.CraigBampton([[2.0]], [[1.0]], [0.0], boundary=[Z3]),
      ShapeError, r"freq.*> 0"),
    R("dm.CraigBampton", "negative zeta", lambda: dm.CraigBampton([[2.0]], [[1.0]], [10.0], -0.1, boundary=[Z3]),
      PhysicsError, r"zeta"),
    R("dm.CraigBampton", "zero generalised mass", lambda: dm.CraigBampton([[2.0]], [[1.0]], [10.0], 0.0, 0.0, boundary=[Z3]),
      PhysicsError, r"gen_mass"),
    R("dm.CraigBampton", "boundary count != n_b", lambda: dm.CraigBampton([[2.0]], [[1.0]], [10.0], boundary=[Z3, (1, 4)]),
      ShapeError, r"boundary"),
    R("dm.CraigBampton", "boundary missing for n_b != 6", lambda: dm.CraigBampton([[2.0]], [[1.0]], [10.0]), LabelError, r"boundary"),
    R("dm.CraigBampton", "recovery not a dm.Recovery", lambda: dm.CraigBampton([[2.0]], [[1.0]], [10.0], boundary=[Z3],
                                                                               recovery=np.ones((1, 2))),
      LabelError, r"recovery"),
    R("dm.CraigBampton", "recovery with wrong column count",
      lambda: dm.CraigBampton([[2.0]], [[1.0]], [10.0], boundary=[Z3], recovery=dm.Recovery(np.ones((1, 3)), [(2, 3)])),
      ShapeError, r"recovery.*columns"),
    R("dm.CraigBampton", "effective masses above the rigid mass (indefinite CB mass matrix)",
      lambda: dm.CraigBampton(np.eye(2), np.ones((2, 1)), [10.0], boundary=[Z3, (2, 3)]), PhysicsError,
      r"mbq.*effective masses exceed"),
    R("dm.CraigBampton", "non-symmetric kbb",
      lambda: dm.CraigBampton(np.eye(2), 0.5 * np.ones((2, 1)), [10.0], boundary=[Z3, (2, 3)], kbb=[[1.0, 2.0], [0.0, 1.0]]),
      PhysicsError, r"kbb.*symmetric"),
    R("CraigBampton.dynamic_mass", "unsorted freq", lambda: cb().dynamic_mass([10.0, 5.0]), FrequencyGridError, r"freq.*increasing"),
    R("CraigBampton.dynamic_mass", "duplicate lines", lambda: cb().dynamic_mass([5.0, 5.0]), FrequencyGridError, r"freq"),
    R("CraigBampton.dynamic_mass", "NaN line", lambda: cb().dynamic_mass([5.0, NAN]), PhysicsError, r"freq.*NaN"),
    R("CraigBampton.dynamic_mass", "inf line", lambda: cb().dynamic_mass([5.0, INF]), PhysicsError, r"freq.*NaN or inf"),
    R("CraigBampton.dynamic_mass", "negative line", lambda: cb().dynamic_mass([-5.0, 5.0]), FrequencyGridError, r"freq.*>= 0"),
    R("CraigBampton.dynamic_mass", "empty grid", lambda: cb().dynamic_mass([]), ShapeError, r"freq.*non-empty"),
    R("CraigBampton.dynamic_mass", "complex freq", lambda: cb().dynamic_mass([5.0 + 1j]), InputTypeError, r"freq.*real"),
    R("CraigBampton.dynamic_mass", "freq = None", lambda: cb().dynamic_mass(None), InputTypeError, r"freq"),
    R("CraigBampton.dynamic_mass", "exactly at an undamped mode",
      lambda: dm.CraigBampton([[2.0]], [[1.0]], [10.0], 0.0, boundary=[Z3]).dynamic_mass([10.0]),
      SingularSystemError, r"freq.*10 Hz.*undamped"),
    R("CraigBampton.dynamic_mass", "0 Hz with a boundary stiffness kbb",
      lambda: dm.CraigBampton(np.eye(2), 0.5 * np.ones((2, 1)), [10.0], boundary=[Z3, (2, 3)], kbb=np.eye(2)).dynamic_mass([0.0, 1.0]),
      FrequencyGridError, r"freq.*0 Hz"),
    R("CraigBampton.dynamic_mass", "result beyond memory (1e6 lines x 200 x 200)",
      lambda: wide_cb().dynamic_mass(np.arange(1.0, 1_000_001.0)), AllocationError, r"freq.*GiB"),
    R("CraigBampton.recover", "model has no recovery matrix", lambda: cb_plain().recover(F, [1.0]), LabelError, r"recovery"),
    R("CraigBampton.recover", "a_b of the wrong length", lambda: cb().recover(F, np.ones(5)), ShapeError, r"a_b"),
    R("CraigBampton.recover", "a_b with NaN", lambda: cb().recover(F, [NAN] * 6), PhysicsError, r"a_b.*NaN"),
    R("CraigBampton.recover", "a_b lines != freq lines", lambda: cb().recover(F, np.ones((2, 6))), ShapeError, r"a_b"),
    R("CraigBampton.recover", "unknown outputs", lambda: cb().recover(F, np.ones(6), outputs=[(999, 1)]),
      LabelError, r"labels.*unknown"),
    R("CraigBampton.modal_acceleration", "a_b 4-D", lambda: cb().modal_acceleration(F, np.ones((3, 6, 1, 1))), ShapeError, r"a_b"),
    R("CraigBampton.modal_acceleration", "a_b of strings", lambda: cb().modal_acceleration(F, ["x"] * 6), InputTypeError, r"a_b"),
    R("CraigBampton.modal_acceleration", "unsorted freq", lambda: cb().modal_acceleration([2.0, 1.0], np.ones(6)),
      FrequencyGridError, r"freq"),
    R("CraigBampton.modal_acceleration", "inf in a_b", lambda: cb().modal_acceleration(F, [INF] * 6), PhysicsError, r"a_b"),
    # ---- modal model
    R("dm.ModalModel", "1-D shapes", lambda: dm.ModalModel([1.0, 2.0], [10.0], dofs=[Z3]), ShapeError, r"shapes"),
    R("dm.ModalModel", "freq count != columns", lambda: dm.ModalModel(np.ones((1, 2)), [10.0], dofs=[Z3]), ShapeError, r"freq"),
    R("dm.ModalModel", "negative natural frequency", lambda: dm.ModalModel([[1.0]], [-1.0], dofs=[Z3]), PhysicsError, r"freq.*>= 0"),
    R("dm.ModalModel", "NaN in shapes", lambda: dm.ModalModel([[NAN]], [1.0], dofs=[Z3]), PhysicsError, r"shapes.*NaN"),
    R("dm.ModalModel", "negative zeta", lambda: dm.ModalModel([[1.0]], [1.0], -0.01, dofs=[Z3]), PhysicsError, r"zeta"),
    R("dm.ModalModel", "zeta count != modes", lambda: dm.ModalModel([[1.0]], [1.0], [0.1, 0.1], dofs=[Z3]), ShapeError, r"zeta"),
    R("dm.ModalModel", "negative generalised mass", lambda: dm.ModalModel([[1.0]], [1.0], 0.0, -1.0, dofs=[Z3]),
      PhysicsError, r"gen_mass.*> 0"),
    R("dm.ModalModel", "dofs missing", lambda: dm.ModalModel([[1.0]], [1.0]), LabelError, r"dofs"),
    R("dm.ModalModel", "dofs count != rows", lambda: dm.ModalModel([[1.0]], [1.0], dofs=[Z3, (2, 3)]), ShapeError, r"dofs"),
    R("dm.ModalModel", "non-symmetric damping matrix", lambda: dm.ModalModel(np.eye(2), [1.0, 2.0], dofs=[Z3, (2, 3)],
                                                                             damping=[[1.0, 0.5], [0.0, 1.0]]),
      PhysicsError, r"damping.*symmetric"),
    R("dm.ModalModel", "negative damping matrix", lambda: dm.ModalModel(np.eye(2), [1.0, 2.0], dofs=[Z3, (2, 3)],
                                                                        damping=-np.eye(2)),
      PhysicsError, r"damping.*semi-definite"),
    R("dm.ModalModel", "damping of the wrong shape", lambda: dm.ModalModel(np.eye(2), [1.0, 2.0], dofs=[Z3, (2, 3)],
                                                                            damping=np.eye(3)),
      ShapeError, r"damping"),
    R("ModalModel.accelerance", "unknown out label", lambda: survey().accelerance(F, out=[(999, 3)]), LabelError, r"out.*unknown"),
    R("ModalModel.accelerance", "unknown inp label", lambda: survey().accelerance(F, out=[(13, 3)], inp=[(999, 3)]),
      LabelError, r"inp.*unknown"),
    R("ModalModel.accelerance", "unsorted freq", lambda: survey().accelerance([20.0, 10.0]), FrequencyGridError, r"freq"),
    R("ModalModel.accelerance", "NaN freq", lambda: survey().accelerance([NAN]), PhysicsError, r"freq"),
    R("ModalModel.accelerance", "exactly at an undamped mode",
      lambda: dm.ModalModel([[1.0]], [10.0], 0.0, dofs=[Z3]).accelerance([10.0]), SingularSystemError, r"freq.*undamped"),
    R("ModalModel.accelerance", "0 Hz with a full damping matrix",
      lambda: dm.ModalModel(np.eye(2), [1.0, 2.0], dofs=[Z3, (2, 3)], damping=np.eye(2)).accelerance([0.0, 1.0]),
      PhysicsError, r"freq.*0 Hz"),
    R("ModalModel.accelerance", "empty out list", lambda: survey().accelerance(F, out=[]), LabelError, r"out.*at least one"),
    R("ModalModel.dynamic_mass", "out and inp counts differ",
      lambda: survey().dynamic_mass(F, out=[(13, 3)], inp=[(13, 3), (13, 1)]), ShapeError, r"out.*inp"),
    R("ModalModel.dynamic_mass", "fewer modes than DOFs (singular accelerance)",
      lambda: dm.ModalModel([[1.0], [1.0]], [10.0], 0.02, dofs=[Z3, (2, 3)]).dynamic_mass(F), SingularSystemError, r"singular"),
    R("ModalModel.dynamic_mass", "malformed out label", lambda: survey().dynamic_mass(F, out=[(13,)]), LabelError, r"out"),
    # ---- FE model
    R("dm.FEModel", "M not square", lambda: dm.FEModel(np.ones((2, 3)), np.eye(2), dofs=[(1, 1), (2, 1)]), ShapeError, r"M.*square"),
    R("dm.FEModel", "K of another size", lambda: dm.FEModel(np.eye(2), np.eye(3), dofs=[(1, 1), (2, 1)]), ShapeError, r"K"),
    R("dm.FEModel", "M not symmetric", lambda: dm.FEModel([[1.0, 0.1], [0.0, 1.0]], np.eye(2), dofs=[(1, 1), (2, 1)]),
      PhysicsError, r"M.*symmetric"),
    R("dm.FEModel", "negative mass", lambda: dm.FEModel([[-1.0]], [[1.0]], dofs=[(1, 1)]), PhysicsError, r"M.*positive definite"),
    R("dm.FEModel", "zero mass", lambda: dm.FEModel([[0.0]], [[1.0]], dofs=[(1, 1)]), PhysicsError, r"M.*positive definite"),
    R("dm.FEModel", "indefinite K", lambda: dm.FEModel(np.eye(2), [[1.0, 0.0], [0.0, -1.0]], dofs=[(1, 1), (2, 1)]),
      PhysicsError, r"K.*semi-definite"),
    R("dm.FEModel", "non-symmetric C", lambda: dm.FEModel(np.eye(2), np.eye(2), [[1.0, 1.0], [0.0, 1.0]], dofs=[(1, 1), (2, 1)]),
      PhysicsError, r"C.*symmetric"),
    R("dm.FEModel", "NaN in K", lambda: dm.FEModel(np.eye(1), [[NAN]], dofs=[(1, 1)]), PhysicsError, r"K.*NaN"),
    R("dm.FEModel", "inf in a sparse M", lambda: dm.FEModel(sp.csr_matrix([[INF]]), [[1.0]], dofs=[(1, 1)]),
      PhysicsError, r"M.*NaN or inf"),
    R("dm.FEModel", "non-symmetric sparse K", lambda: dm.FEModel(np.eye(2), sp.csr_matrix([[1.0, 1.0], [0.0, 1.0]]),
                                                                 dofs=[(1, 1), (2, 1)]),
      PhysicsError, r"K.*symmetric"),
    R("dm.FEModel", "dofs count != size", lambda: dm.FEModel(np.eye(2), np.eye(2), dofs=[(1, 1)]), ShapeError, r"dofs"),
    R("dm.FEModel", "dofs missing", lambda: dm.FEModel(np.eye(2), np.eye(2)), LabelError, r"dofs"),
    R("dm.FEModel", "M of strings", lambda: dm.FEModel([["a"]], [[1.0]], dofs=[(1, 1)]), InputTypeError, r"M"),
    R("dm.FEModel", "complex M", lambda: dm.FEModel([[1.0 + 1j]], [[1.0]], dofs=[(1, 1)]), InputTypeError, r"M.*real"),
    R("dm.FEModel", "complex sparse M", lambda: dm.FEModel(sp.csr_matrix([[1.0 + 1j]]), [[1.0]], dofs=[(1, 1)]),
      InputTypeError, r"M.*complex"),
    R("dm.FEModel", "indefinite sparse M (positive diagonal)",
      lambda: dm.FEModel(sp.csr_matrix([[1.0, 2.0], [2.0, 1.0]]), np.eye(2), dofs=[(1, 1), (2, 1)]),
      PhysicsError, r"M.*positive definite.*minor"),
    R("dm.FEModel", "negative diagonal in a sparse K", lambda: dm.FEModel(np.eye(2), sp.diags([1.0, -1.0]).tocsr(),
                                                                           dofs=[(1, 1), (2, 1)]),
      PhysicsError, r"K.*semi-definite"),
    R("dm.FEModel", "empty matrices", lambda: dm.FEModel(np.zeros((0, 0)), np.zeros((0, 0)), dofs=[]), ShapeError, r"M.*non-empty"),
    R("FEModel.dynamic_mass", "0 Hz line", lambda: fe().dynamic_mass([0.0, 1.0], [(1, 1)]), FrequencyGridError, r"freq.*0 Hz"),
    R("FEModel.dynamic_mass", "unknown dofs", lambda: fe().dynamic_mass(F, [(9, 1)]), LabelError, r"dofs.*unknown"),
    R("FEModel.dynamic_mass", "dofs = None", lambda: fe().dynamic_mass(F, None), InputTypeError, r"dofs"),
    R("FEModel.dynamic_mass", "empty dofs", lambda: fe().dynamic_mass(F, []), LabelError, r"dofs.*at least one"),
    R("FEModel.dynamic_mass", "unsorted freq", lambda: fe().dynamic_mass([2.0, 1.0], [(1, 1)]), FrequencyGridError, r"freq"),
    R("FEModel.dynamic_mass", "interior resonance of an undamped model",
      lambda: dm.FEModel(np.eye(2), np.diag([0.0, (2 * np.pi * 10) ** 2]), dofs=[(1, 1), (2, 1)]).dynamic_mass([10.0], [(1, 1)]),
      SingularSystemError, r"interior impedance.*singular.*10 Hz"),
    R("FEModel.dynamic_mass", "model too large for a dense solve (100000 DOFs)",
      lambda: huge_sparse_fe().dynamic_mass([10.0], [(1, 0)]), AllocationError, r"GiB"),
    R("FEModel.accelerance", "0 Hz line", lambda: fe().accelerance([0.0]), FrequencyGridError, r"freq.*0 Hz"),
    R("FEModel.accelerance", "unknown out label", lambda: fe().accelerance(F, out=[(7, 1)]), LabelError, r"out.*unknown"),
    R("FEModel.accelerance", "empty inp list", lambda: fe().accelerance(F, out=[(1, 1)], inp=[]), LabelError, r"inp.*at least one"),
    R("FEModel.accelerance", "at an undamped resonance",
      lambda: dm.FEModel(np.eye(1), [[(2 * np.pi * 10) ** 2]], dofs=[(1, 1)]).accelerance([10.0]),
      SingularSystemError, r"singular.*10 Hz"),
    R("FEModel.accelerance", "model too large for a dense solve (100000 DOFs)",
      lambda: huge_sparse_fe().accelerance([10.0], out=[(1, 0)]), AllocationError, r"GiB"),
    R("FEModel.craig_bampton", "unknown boundary", lambda: fe().craig_bampton([(9, 1)]), LabelError, r"boundary.*unknown"),
    R("FEModel.craig_bampton", "every DOF on the boundary", lambda: fe().craig_bampton([(1, 1), (2, 1)]),
      LabelError, r"boundary.*every DOF"),
    R("FEModel.craig_bampton", "boundary does not hold the structure",
      lambda: dm.FEModel(np.eye(2), np.zeros((2, 2)), dofs=[(1, 1), (2, 1)]).craig_bampton([(1, 1)]),
      PhysicsError, r"boundary"),
    R("FEModel.craig_bampton", "n_modes = 0", lambda: fe().craig_bampton([(1, 1)], n_modes=0), ShapeError, r"n_modes"),
    R("FEModel.craig_bampton", "n_modes as a string", lambda: fe().craig_bampton([(1, 1)], n_modes="all"),
      InputTypeError, r"n_modes"),
    R("FEModel.craig_bampton", "negative zeta", lambda: fe().craig_bampton([(1, 1)], zeta=-0.1), PhysicsError, r"zeta"),
    R("FEModel.craig_bampton", "model too large for a dense reduction", lambda: huge_sparse_fe().craig_bampton([(1, 0)]),
      AllocationError, r"GiB"),
    R("FEModel.modes", "n = 0", lambda: fe().modes(0), ShapeError, r"n"),
    R("FEModel.modes", "n negative", lambda: fe().modes(-2), ShapeError, r"n"),
    R("FEModel.modes", "n = 2.5", lambda: fe().modes(2.5), InputTypeError, r"n"),
    R("FEModel.modes", "zeta count != modes", lambda: fe().modes(zeta=[0.1, 0.1, 0.1]), ShapeError, r"zeta"),
    R("FEModel.modes", "NaN rigid_tol", lambda: fe().modes(rigid_tol=NAN), PhysicsError, r"rigid_tol"),
    R("FEModel.modes", "model too large for a dense eigen-solution", lambda: huge_sparse_fe().modes(5), AllocationError, r"GiB"),
    R("ModalModel.accelerance", "result beyond memory (3000 lines x 20000 x 20000)", lambda: huge_modal().accelerance(np.arange(1.0, 3001.0)),
      AllocationError, r"GiB"),
    # ---- coupling
    R("dm.couple", "one part only", lambda: dm.couple(dmass()), InputTypeError, r"couple.*two"),
    R("dm.couple", "a part that is not a DynamicMass", lambda: dm.couple(dmass(), accel()), InputTypeError, r"couple: part 1"),
    R("dm.couple", "parts on different grids", lambda: dm.couple(dmass(), dmass(freq=[1.0, 2.0, 3.0])),
      FrequencyGridError, r"couple.*frequency grids"),
    R("dm.couple", "parts sharing no DOF", lambda: dm.couple(dmass(), dmass(node=5)), LabelError, r"couple: part \d.*shares no DOF"),
    R("dm.couple", "non-square part", lambda: dm.couple(dmass(), dm.DynamicMass(F, np.ones((3, 1, 1)), [Z3], [(2, 3)])),
      LabelError, r"couple: part 1.*square"),
    R("dm.couple", "a numpy array", lambda: dm.couple(dmass(), np.ones((3, 1, 1))), InputTypeError, r"couple: part 1"),
    R("dm.uncouple", "part with DOFs total lacks", lambda: dm.uncouple(dmass(), dmass(node=4)), LabelError, r"uncouple.*part"),
    R("dm.uncouple", "part is the whole of total", lambda: dm.uncouple(dmass(), dmass()), LabelError, r"uncouple.*nothing"),
    R("dm.uncouple", "different grids", lambda: dm.uncouple(dmass(), dmass(freq=[1.0, 2.0, 3.0])),
      FrequencyGridError, r"uncouple.*frequency grids"),
    R("dm.uncouple", "total is an Accelerance", lambda: dm.uncouple(accel(), dmass()), InputTypeError, r"uncouple: total"),
    R("dm.lmfbs", "not a list", lambda: dm.lmfbs(accel(), [(Z3, (2, 3))]), InputTypeError, r"accelerances"),
    R("dm.lmfbs", "empty list", lambda: dm.lmfbs([], [(Z3, (2, 3))]), InputTypeError, r"accelerances"),
    R("dm.lmfbs", "a DynamicMass in the list", lambda: dm.lmfbs([accel(), dmass(node=2)], [(Z3, (2, 3))]),
      InputTypeError, r"accelerances\[1\]"),
    R("dm.lmfbs", "labels repeated across parts", lambda: dm.lmfbs([accel(), accel()], [(Z3, Z3)]),
      LabelError, r"accelerances.*appears in parts"),
    R("dm.lmfbs", "unknown label in a pair", lambda: dm.lmfbs([accel(), accel(node=2)], [(Z3, (9, 3))]),
      LabelError, r"pairs\[0\].*not DOFs"),
    R("dm.lmfbs", "no pairs", lambda: dm.lmfbs([accel(), accel(node=2)], []), LabelError, r"pairs"),
    R("dm.lmfbs", "pairs as a string", lambda: dm.lmfbs([accel(), accel(node=2)], "1-3,2-3"), InputTypeError, r"pairs"),
    R("dm.lmfbs", "a DOF paired with itself", lambda: dm.lmfbs([accel(), accel(node=2)], [(Z3, Z3)]),
      LabelError, r"pairs\[0\].*itself"),
    R("dm.lmfbs", "redundant pair", lambda: dm.lmfbs([accel(), accel(node=2)], [(Z3, (2, 3)), ((2, 3), Z3)]),
      LabelError, r"pairs\[1\].*redundant"),
    R("dm.lmfbs", "a pair of three labels", lambda: dm.lmfbs([accel(), accel(node=2)], [(Z3, (2, 3), (2, 3))]),
      LabelError, r"pairs\[0\]"),
    R("dm.lmfbs", "different grids", lambda: dm.lmfbs([accel(), dmass(node=2, freq=[1.0, 2.0, 3.0]).inv()], [(Z3, (2, 3))]),
      FrequencyGridError, r"lmfbs.*frequency grids"),
    R("dm.interface_forces", "coupled is a DynamicMass", lambda: dm.interface_forces(dmass(), dmass()), InputTypeError, r"coupled"),
    R("dm.interface_forces", "part not square",
      lambda: dm.interface_forces(accel(), dm.DynamicMass(F, np.ones((3, 1, 1)), [Z3], [(2, 3)])), LabelError, r"part"),
    R("dm.interface_forces", "part DOFs not outputs of coupled", lambda: dm.interface_forces(accel(), dmass(node=3)),
      LabelError, r"interface_forces.*part"),
    R("dm.interface_forces", "different grids", lambda: dm.interface_forces(accel(), dmass(freq=[1.0, 2.0, 3.0])),
      FrequencyGridError, r"interface_forces.*frequency grids"),
    R("dm.combine_modes", "shaker is a CraigBampton", lambda: dm.combine_modes(cb(), cb(), dm.examples.TABLE_DOFS),
      InputTypeError, r"shaker"),
    R("dm.combine_modes", "specimen is a ModalModel", lambda: dm.combine_modes(survey(), survey(), dm.examples.TABLE_DOFS),
      InputTypeError, r"specimen"),
    R("dm.combine_modes", "interface of 3 labels for 6 boundary DOFs",
      lambda: dm.combine_modes(survey(), cb(), dm.dofs(13, "123")), ShapeError, r"interface"),
    R("dm.combine_modes", "interface components in another order",
      lambda: dm.combine_modes(survey(), cb(), dm.dofs(13, "213456")), LabelError, r"interface.*components"),
    R("dm.combine_modes", "interface unknown to the shaker", lambda: dm.combine_modes(survey(), cb(), dm.dofs(99)),
      LabelError, r"interface.*unknown"),
    R("dm.combine_modes", "fixture on another node",
      lambda: dm.combine_modes(survey(), cb(), dm.examples.TABLE_DOFS, fixture=dm.RigidBody(1.0, inertia=[1, 1, 1], node=5)),
      LabelError, r"fixture"),
    R("dm.combine_modes", "non-symmetric fixture matrix",
      lambda: dm.combine_modes(survey(), cb(), dm.examples.TABLE_DOFS, fixture=np.triu(np.ones((6, 6)))),
      PhysicsError, r"fixture.*symmetric"),
    R("dm.combine_modes", "fixture heavier than the survey carries",
      lambda: dm.combine_modes(survey(), cb(), dm.examples.TABLE_DOFS, fixture=1e7 * np.eye(6)),
      PhysicsError, r"combine_modes.*positive definite"),
    R("dm.combine_modes", "fmax = NaN", lambda: dm.combine_modes(survey(), cb(), dm.examples.TABLE_DOFS, fmax=NAN),
      PhysicsError, r"fmax"),
    R("dm.combine_modes", "n_modes = 0", lambda: dm.combine_modes(survey(), cb(), dm.examples.TABLE_DOFS, n_modes=0),
      ShapeError, r"n_modes"),
    R("dm.combine_modes", "n_modes = 2.5", lambda: dm.combine_modes(survey(), cb(), dm.examples.TABLE_DOFS, n_modes=2.5),
      InputTypeError, r"n_modes"),
    R("dm.combine_modes", "fmax as a string", lambda: dm.combine_modes(survey(), cb(), dm.examples.TABLE_DOFS, fmax="100 Hz"),
      InputTypeError, r"fmax"),
    R("dm.combine_modes", "negative fmax", lambda: dm.combine_modes(survey(), cb(), dm.examples.TABLE_DOFS, fmax=-1.0),
      PhysicsError, r"fmax"),
    R("dm.combine_modes", "fmax below every mode", lambda: dm.combine_modes(survey(), cb(), dm.examples.TABLE_DOFS, fmax=0.5),
      ShapeError, r"fmax.*no system mode"),
    # ---- virtual sine test
    R("dm.sine_test", "shaker is a CraigBampton", lambda: sine(shaker=cb()), InputTypeError, r"shaker"),
    R("dm.sine_test", "specimen is a RigidBody", lambda: sine(specimen=dm.examples.survey_fixture()), InputTypeError, r"specimen"),
    R("dm.sine_test", "0 Hz line", lambda: sine(freq=[0.0, 10.0]), FrequencyGridError, r"freq.*0 Hz"),
    R("dm.sine_test", "unsorted freq", lambda: sine(freq=[20.0, 10.0]), FrequencyGridError, r"freq.*increasing"),
    R("dm.sine_test", "control orthogonal to the drive (table Ty under a Tz drive)", lambda: sine(control=(13, 2)),
      SingularSystemError, r"control.*does not respond"),
    R("dm.SineProfile", "units='g' (levels must be SI)", lambda: dm.SineProfile([5.0, 100.0], 1.0, units="g"),
      PhysicsError, r"units.*from_g"),
    R("dm.SineProfile", "unknown units", lambda: dm.SineProfile([5.0, 100.0], 1.0, units="furlong"), PhysicsError,
      r"units.*furlong"),
    R("dm.sine_test", "interface not on the shaker (with a fixture)", lambda: sine(interface=dm.dofs(99), control=(99, 3)),
      LabelError, r"interface.*not in the shaker"),
    R("dm.sine_test_eq32", "fewer survey modes than interface DOFs",
      lambda: dm.sine_test_eq32(dm.examples.shaker_survey(n_modes=4), cb(), dm.examples.TABLE_DOFS, (13, 3), 9.81,
                                [10.0, 20.0], fixture=dm.examples.survey_fixture()),
      SingularSystemError, r"shaker: Eq. 32 .* at least 6 survey modes, got 4"),
    R("dm.sine_test", "control as a malformed string", lambda: sine(control="table"), LabelError, r"control.*'table'"),
    R("dm.sine_test", "NaN level", lambda: sine(level=NAN), InputTypeError, r"level.*SineProfile"),
    R("dm.sine_test", "negative level", lambda: sine(level=-1.0), InputTypeError, r"level.*SineProfile"),
    R("dm.sine_test", "level array of the wrong length", lambda: sine(level=np.ones(3)), InputTypeError, r"level"),
    R("dm.sine_test", "profile not covering freq", lambda: sine(level=S([10.0, 50.0], 9.81)), FrequencyGridError, r"freq"),
    R("dm.sine_test", "unknown control DOF", lambda: sine(control=(999, 3)), LabelError, r"control"),
    R("dm.sine_test", "no control channel", lambda: sine(control=None), LabelError, r"control"),
    R("dm.sine_test", "two drive DOFs", lambda: sine(drive=[(12, 3), (13, 3)]), LabelError, r"drive"),
    R("dm.sine_test", "drive DOF unknown to the shaker", lambda: sine(drive=(77, 3)), LabelError, r"shaker.*lacks"),
    R("dm.sine_test", "unknown strategy", lambda: sine(strategy="median"), InputTypeError, r"strategy"),
    R("dm.sine_test", "unknown limit channel", lambda: sine(limits={"Fq": 1.0}), LabelError, r"limits.*Fq"),
    R("dm.sine_test", "zero limit", lambda: sine(limits={"Fz": 0.0}), PhysicsError, r"limits.*> 0"),
    R("dm.sine_test", "limits not a dict", lambda: sine(limits=[1.0]), InputTypeError, r"limits"),
    R("dm.sine_test", "interface of 3 DOFs", lambda: sine(interface=dm.dofs(13, "123")), ShapeError, r"interface"),
    R("dm.sine_test", "weighted without weights", lambda: sine(strategy="weighted"), InputTypeError, r"weights"),
    R("dm.sine_test", "weights of the wrong length", lambda: sine(strategy="weighted", weights=[1.0, 1.0]), ShapeError, r"weights"),
    R("dm.sine_test", "accelerometer off the interface plane",
      lambda: sine(control=None, accelerometers=[((0.5, 0.0, 0.3), (0, 0, 1))]), PhysicsError, r"accelerometers\[0\]"),
    R("dm.sine_test", "accelerometer direction zero", lambda: sine(control=None, accelerometers=[((0.5, 0.0, 0.0), (0, 0, 0))]),
      PhysicsError, r"accelerometers\[0\]\.direction"),
    R("dm.sine_test", "accelerometer array (n, 5)", lambda: sine(control=None, accelerometers=np.ones((2, 5))),
      ShapeError, r"accelerometers"),
    R("dm.sine_test", "negative plane_tol", lambda: sine(control=None, accelerometers=[((0.5, 0.0, 0.0), (0, 0, 1))], plane_tol=-1.0),
      PhysicsError, r"plane_tol"),
    R("dm.sine_test", "body id as a string", lambda: sine(body="11"), InputTypeError, r"body"),
    R("dm.sine_test", "fixture is a ModalModel", lambda: sine(fixture=survey()), InputTypeError, r"fixture"),
    R("dm.sine_test", "fixture on another node",
      lambda: sine(fixture=dm.RigidBody(500.0, inertia=[1, 1, 1], node=77)), LabelError, r"fixture"),
    R("dm.sine_test", "capability with an unknown key", lambda: sine(capability={"power": 1.0}), LabelError, r"capability"),
    # ---- sine profiles
    R("dm.SineProfile", "one breakpoint", lambda: S([10.0], 1.0), ShapeError, r"freq.*two"),
    R("dm.SineProfile", "zero breakpoint frequency", lambda: S([0.0, 10.0], 1.0), FrequencyGridError, r"freq.*> 0"),
    R("dm.SineProfile", "unsorted breakpoints", lambda: S([10.0, 5.0], 1.0), FrequencyGridError, r"freq.*increasing"),
    R("dm.SineProfile", "duplicate breakpoints", lambda: S([5.0, 5.0], 1.0), FrequencyGridError, r"freq.*increasing"),
    R("dm.SineProfile", "NaN level", lambda: S([5.0, 10.0], [1.0, NAN]), PhysicsError, r"level.*NaN"),
    R("dm.SineProfile", "zero level", lambda: S([5.0, 10.0], [1.0, 0.0]), PhysicsError, r"level.*> 0"),
    R("dm.SineProfile", "level count != breakpoints", lambda: S([5.0, 10.0], [1.0, 2.0, 3.0]), ShapeError, r"level"),
    R("dm.SineProfile", "negative v_max", lambda: S([5.0, 10.0], 1.0, v_max=-1.0), PhysicsError, r"v_max"),
    R("dm.SineProfile", "d_max as a string", lambda: S([5.0, 10.0], 1.0, d_max="1 mm"), InputTypeError, r"d_max"),
    R("SineProfile.from_g", "levels as strings", lambda: S.from_g([5.0, 10.0], ["1g", "2g"]), InputTypeError, r"levels_g"),
    R("SineProfile.from_g", "inf level", lambda: S.from_g([5.0, 10.0], INF), PhysicsError, r"levels_g"),
    R("SineProfile.from_g", "2-D levels", lambda: S.from_g([5.0, 10.0], np.ones((2, 2))), ShapeError, r"levels_g"),
    R("SineProfile.__call__", "evaluated outside its band", lambda: profile()([1.0, 10.0]), FrequencyGridError, r"freq"),
    R("SineProfile.__call__", "NaN frequency", lambda: profile()([NAN]), PhysicsError, r"freq"),
    R("SineProfile.__call__", "frequencies as a string", lambda: profile()("10 Hz"), InputTypeError, r"freq"),
    R("SineProfile.sweep_time", "zero sweep rate", lambda: profile().sweep_time(0.0), PhysicsError, r"rate"),
    R("SineProfile.sweep_time", "NaN sweep rate", lambda: profile().sweep_time(NAN), PhysicsError, r"rate"),
    R("SineProfile.sweep_time", "rate as a string", lambda: profile().sweep_time("2 oct/min"), InputTypeError, r"rate"),
    # ---- force limits
    R("forcelimit.semi_empirical", "zero mass", lambda: FL.semi_empirical(profile(), 0.0, 50.0), PhysicsError, r"mass"),
    R("forcelimit.semi_empirical", "NaN f0", lambda: FL.semi_empirical(profile(), 100.0, NAN), PhysicsError, r"f0"),
    R("forcelimit.semi_empirical", "negative roll-off n", lambda: FL.semi_empirical(profile(), 100.0, 50.0, n=-1.0),
      PhysicsError, r"n:"),
    R("forcelimit.semi_empirical", "number accel without freq", lambda: FL.semi_empirical(9.81, 100.0, 50.0),
      InputTypeError, r"freq"),
    R("forcelimit.semi_empirical", "0 Hz line", lambda: FL.semi_empirical(9.81, 100.0, 50.0, freq=[0.0, 10.0]),
      PhysicsError, r"freq"),
    R("forcelimit.semi_empirical", "accel array of the wrong length",
      lambda: FL.semi_empirical(np.ones(3), 100.0, 50.0, freq=[5.0, 10.0]), ShapeError, r"accel"),
    R("forcelimit.semi_empirical", "negative acceleration", lambda: FL.semi_empirical(-9.81, 100.0, 50.0, freq=[5.0, 10.0]),
      PhysicsError, r"accel.*>= 0"),
    R("forcelimit.semi_empirical_psd", "negative PSD", lambda: FL.semi_empirical_psd([10.0, 20.0], [-1.0, 1.0], 10.0, 50.0),
      PhysicsError, r"accel_psd"),
    R("forcelimit.semi_empirical_psd", "NaN in the PSD", lambda: FL.semi_empirical_psd([10.0, 20.0], [NAN, 1.0], 10.0, 50.0),
      PhysicsError, r"accel_psd.*NaN"),
    R("forcelimit.semi_empirical_psd", "PSD of the wrong length",
      lambda: FL.semi_empirical_psd([10.0, 20.0], [1.0, 1.0, 1.0], 10.0, 50.0), ShapeError, r"accel_psd"),
    R("forcelimit.semi_empirical_psd", "zero mass", lambda: FL.semi_empirical_psd([10.0, 20.0], 1.0, 0.0, 50.0),
      PhysicsError, r"mass"),
    R("forcelimit.simple_tdof", "zero mass ratio", lambda: FL.simple_tdof(0.0), PhysicsError, r"mass_ratio"),
    R("forcelimit.simple_tdof", "Q <= 0.5", lambda: FL.simple_tdof(1.0, Q=0.4), PhysicsError, r"Q"),
    R("forcelimit.simple_tdof", "three Q values", lambda: FL.simple_tdof(1.0, Q=[10, 20, 30]), PhysicsError, r"Q"),
    R("forcelimit.simple_tdof", "NaN mass ratio", lambda: FL.simple_tdof(NAN), PhysicsError, r"mass_ratio"),
    R("forcelimit.complex_tdof", "negative modal mass", lambda: FL.complex_tdof(-1.0, 1.0, 1.0, 1.0), PhysicsError, r"source_modal"),
    R("forcelimit.complex_tdof", "zero residual mass", lambda: FL.complex_tdof(1.0, 0.0, 1.0, 1.0), PhysicsError, r"source_residual"),
    R("forcelimit.complex_tdof", "tuning reversed", lambda: FL.complex_tdof(1.0, 1.0, 1.0, 1.0, tuning=(2.0, 0.5)),
      PhysicsError, r"tuning"),
    R("forcelimit.complex_tdof", "tuning of 3 values", lambda: FL.complex_tdof(1.0, 1.0, 1.0, 1.0, tuning=(0.5, 1.0, 2.0)),
      ShapeError, r"tuning"),
    R("forcelimit.modal_masses", "model is a ModalModel", lambda: FL.modal_masses(survey(), (1, 3), (0, 100)),
      InputTypeError, r"model"),
    R("forcelimit.modal_masses", "DOF not on the boundary", lambda: FL.modal_masses(cb(), (5, 3), (0, 100)), LabelError, r"dof"),
    R("forcelimit.modal_masses", "band reversed", lambda: FL.modal_masses(cb(), (1, 3), (100, 0)), PhysicsError, r"band"),
    R("forcelimit.tdof_force_limit", "zero nfl", lambda: FL.tdof_force_limit(profile(), 0.0, 100.0), PhysicsError, r"nfl"),
    R("forcelimit.tdof_force_limit", "accel is a number", lambda: FL.tdof_force_limit(9.81, 1.5, 100.0), InputTypeError, r"accel"),
    R("forcelimit.tdof_force_limit", "negative mass", lambda: FL.tdof_force_limit(profile(), 1.5, -100.0), PhysicsError, r"mass"),
    R("forcelimit.force_limits", "accel is a number", lambda: FL.force_limits(9.81, cb()), InputTypeError, r"accel"),
    R("forcelimit.force_limits", "load is a ModalModel", lambda: FL.force_limits(profile(), survey()), InputTypeError, r"load"),
    R("forcelimit.force_limits", "axis 4 (a rotation)", lambda: FL.force_limits(profile(), cb(), axis=4), LabelError, r"axis"),
    R("forcelimit.force_limits", "unknown method", lambda: FL.force_limits(profile(), cb(), method="magic"),
      InputTypeError, r"method"),
    R("forcelimit.force_limits", "TDOF method without source", lambda: FL.force_limits(profile(), cb(), method="simple-tdof"),
      InputTypeError, r"source"),
    R("forcelimit.force_limits", "negative source mass",
      lambda: FL.force_limits(profile(), cb(), method="simple-tdof", source=-100.0), PhysicsError, r"source"),
    # ---- files
    R("dm.io.read_op4", "missing file", lambda: dm.io.read_op4(tmpfile("missing.op4")), FileFormatError, r"OP4.*does not exist"),
    R("dm.io.read_op4", "empty file", lambda: dm.io.read_op4(tmpfile("empty.op4", b"")), FileFormatError, r"OP4.*empty"),
    R("dm.io.read_op4", "garbage bytes", lambda: dm.io.read_op4(tmpfile("junk.op4", bytes(range(256)) * 4)), FileFormatError, r"OP4"),
    R("dm.io.read_op4", "a folder", lambda: dm.io.read_op4(tmpdir()), FileFormatError, r"OP4.*not a file"),
    R("dm.io.read_op4", "path = None", lambda: dm.io.read_op4(None), InputTypeError, r"path"),
    R("dm.io.read_op4", "absent matrix name", lambda: dm.io.read_op4(op4_file(), names=["XYZ"]), FileFormatError, r"XYZ"),
    R("dm.io.read_op4", "names = an integer", lambda: dm.io.read_op4(op4_file(), names=3), InputTypeError, r"names"),
    R("dm.io.read_craig_bampton", "file without MAA/KAA", lambda: dm.io.read_craig_bampton(op4_file()), FileFormatError, r"MAA"),
    R("dm.io.read_craig_bampton", "missing file", lambda: dm.io.read_craig_bampton(tmpfile("none.op4")), FileFormatError, r"exist"),
    R("dm.io.read_craig_bampton", "negative zeta", lambda: dm.io.read_craig_bampton(cb_op4_file(), zeta=-1.0),
      PhysicsError, r"zeta: must be >= 0"),
    R("dm.io.read_craig_bampton", "truncated file",
      lambda: dm.io.read_craig_bampton(tmpfile("cut.op4", cb_op4_file().read_bytes()[:200])), FileFormatError, r"OP4"),
    R("dm.io.read_cb_op4", "unknown names role", lambda: dm.io.read_cb_op4(op4_file(), names={"XAA": "Q"}), FileFormatError, r"names"),
    R("dm.io.read_cb_op4", "names as a list", lambda: dm.io.read_cb_op4(cb_op4_file(), names=["MAA"]), InputTypeError, r"names"),
    R("dm.io.read_cb_op4", "bad boundary labels", lambda: dm.io.read_cb_op4(cb_op4_file(), boundary=[(1, 9)] * 6),
      FileFormatError, r"boundary"),
    R("dm.io.read_uff", "missing file", lambda: dm.io.read_uff(tmpfile("none.uff")), FileFormatError, r"UFF.*does not exist"),
    R("dm.io.read_uff", "empty file", lambda: dm.io.read_uff(tmpfile("empty.uff", b"")), FileFormatError, r"UFF.*empty"),
    R("dm.io.read_uff", "plain text", lambda: dm.io.read_uff(tmpfile("text.uff", "hello, not a universal file\n")),
      FileFormatError, r"UFF"),
    R("dm.io.read_uff", "path is a number", lambda: dm.io.read_uff(3.5), InputTypeError, r"path"),
    R("dm.io.load", "missing file", lambda: dm.io.load(tmpfile("none.nc")), FileFormatError, r"does not exist"),
    R("dm.io.load", "not netCDF", lambda: dm.io.load(tmpfile("x.nc", b"CDF\x01 not really")), FileFormatError, r"netCDF"),
    R("dm.io.load", "empty file", lambda: dm.io.load(tmpfile("e.nc", b"")), FileFormatError, r"netCDF|empty"),
    R("dm.io.load", "path = None", lambda: dm.io.load(None), InputTypeError, r"path"),
    R("dm.io.read_time_csv", "no time column", lambda: dm.io.read_time_csv(tmpfile("nt.csv", "x,201-Tx\n0,1\n")),
      FileFormatError, r"time"),
    R("dm.io.read_time_csv", "bad component name", lambda: dm.io.read_time_csv(tmpfile("bc.csv", "time [s],201-Qx\n0,1\n")),
      FileFormatError, r"component"),
    R("dm.io.read_time_csv", "binary junk", lambda: dm.io.read_time_csv(tmpfile("bin.csv", b"\xff\xfe\x00bad")),
      FileFormatError, r"UTF-8"),
    R("dm.io.read_time_csv", "ragged rows", lambda: dm.io.read_time_csv(tmpfile("rag.csv", "time [s],201-Tx\n0,1\n1\n")),
      FileFormatError, r"CSV"),
    R("dm.io.read_time_csv", "NaN sample", lambda: dm.io.read_time_csv(tmpfile("nan.csv", "time [s],201-Tx\n0,1\n1,nan\n")),
      FileFormatError, r"CSV"),
    R("dm.io.read_time_csv", "unknown dofs selection",
      lambda: dm.io.read_time_csv(tmpfile("ok.csv", "time [s],201-Tx\n0,1\n0.1,2\n"), dofs=[(5, 1)]), LabelError, r"dofs"),
    R("dm.io.read_time_csv", "unsorted time", lambda: dm.io.read_time_csv(tmpfile("uns.csv", "time [s],201-Tx\n1,1\n0,2\n")),
      FileFormatError, r"time.*increasing"),
    R("dm.io.read_time_csv", "duplicate time", lambda: dm.io.read_time_csv(tmpfile("dup.csv", "time [s],201-Tx\n0,1\n0,2\n")),
      FileFormatError, r"time.*increasing"),
    R("dm.io.read_time_csv", "path is a list", lambda: dm.io.read_time_csv(["a.csv"]), InputTypeError, r"path"),
    R("dm.io.load_study", "invalid TOML", lambda: dm.io.load_study(study_file("kind = [")), FileFormatError, r"TOML"),
    R("dm.io.load_study", "unknown kind", lambda: dm.io.load_study(study_file('kind = "magic"\n')), FileFormatError, r"kind"),
    R("dm.io.load_study", "missing file", lambda: dm.io.load_study(tmpfile("none.toml")), FileFormatError, r"exist"),
    R("dm.io.load_study", "not UTF-8", lambda: dm.io.load_study(tmpfile("bad.toml", b"\xff\xfe")), FileFormatError, r"UTF-8"),
    # ---- time domain
    R("td.SineSweep", "zero start frequency", lambda: td.SineSweep(0.0, 10.0, 1.0), PhysicsError, r"f_start"),
    R("td.SineSweep", "NaN end frequency", lambda: td.SineSweep(5.0, NAN, 1.0), PhysicsError, r"f_end"),
    R("td.SineSweep", "negative rate", lambda: td.SineSweep(5.0, 10.0, -1.0), PhysicsError, r"rate"),
    R("td.SineSweep", "rate as a string", lambda: td.SineSweep(5.0, 10.0, "fast"), InputTypeError, r"rate"),
    R("td.SineSweep", "unknown spacing", lambda: td.SineSweep(5.0, 10.0, 1.0, spacing="cubic"), InputTypeError, r"spacing"),
    R("td.SineSweep", "f_end == f_start", lambda: td.SineSweep(5.0, 5.0, 1.0), PhysicsError, r"f_end"),
    R("td.SineController", "sweep is a number", lambda: controller(sweep=10.0), InputTypeError, r"sweep"),
    R("td.SineController", "NaN reference", lambda: controller(reference=NAN), PhysicsError, r"reference"),
    R("td.SineController", "no control channel", lambda: controller(control=[]), LabelError, r"control"),
    R("td.SineController", "malformed control label", lambda: controller(control=[(1, 2, 3)]), LabelError, r"control"),
    R("td.SineController", "unknown strategy", lambda: controller(strategy="median"), InputTypeError, r"strategy"),
    R("td.SineController", "negative weights", lambda: controller(strategy="weighted", weights=[-1.0]), ShapeError, r"weights"),
    R("td.SineController", "zero compression", lambda: controller(compression=0.0), PhysicsError, r"compression"),
    R("td.SineController", "update inf", lambda: controller(update=INF), PhysicsError, r"update"),
    R("td.SineController", "negative delay", lambda: controller(delay=-1), InputTypeError, r"delay"),
    R("td.SineController", "unknown estimator", lambda: controller(estimator="fft"), InputTypeError, r"estimator"),
    R("td.SineController", "limits of numbers", lambda: controller(limits=[3.0]), InputTypeError, r"limits"),
    R("td.SineController", "monitor = an integer", lambda: controller(monitor=3), LabelError, r"monitor"),
    R("SineController.step", "NaN in the measured block", lambda: started(controller()).step(np.full((1, 20), NAN)),
      PhysicsError, r"measured.*NaN"),
    R("SineController.step", "measured block of the wrong shape", lambda: started(controller()).step(np.zeros((2, 20))),
      ShapeError, r"measured"),
    R("SineController.start", "zero sample rate", lambda: controller().start(0.0, gain=1.0), PhysicsError, r"fs"),
    R("SineController.start", "no drive0 and no gain", lambda: controller().start(2000.0), InputTypeError, r"drive0"),
    R("SineController.start", "run beyond memory (1e10 s)", lambda: controller().start(2000.0, gain=1.0, duration=1e10),
      AllocationError, r"duration.*GiB"),
    R("td.Amplifier", "unknown mode", lambda: td.Amplifier("power"), InputTypeError, r"mode"),
    R("td.Amplifier", "zero gain", lambda: td.Amplifier(gain=0.0), PhysicsError, r"gain"),
    R("td.Amplifier", "NaN current limit", lambda: td.Amplifier(current_limit=NAN), PhysicsError, r"current_limit"),
    R("td.Amplifier", "gain as a string", lambda: td.Amplifier(gain="high"), InputTypeError, r"gain"),
    R("td.Shaker", "negative resistance", lambda: td.Shaker(resistance=-0.1), PhysicsError, r"resistance"),
    R("td.Shaker", "zero force factor", lambda: td.Shaker(bl=0.0), PhysicsError, r"bl"),
    R("td.Shaker", "inf inductance", lambda: td.Shaker(inductance=INF), PhysicsError, r"inductance"),
    R("td.Shaker", "amplifier is a number", lambda: td.Shaker(amplifier=25.0), InputTypeError, r"amplifier"),
    R("td.Plant", "model is a CraigBampton", lambda: td.Plant(cb(), (1, 3)), InputTypeError, r"model"),
    R("td.Plant", "drive unknown", lambda: td.Plant(survey(), (999, 3)), LabelError, r"drive"),
    R("td.Plant", "drive is two labels", lambda: td.Plant(survey(), [(12, 3), (13, 3)]), LabelError, r"drive"),
    R("td.Plant", "unknown output", lambda: td.Plant(survey(), (12, 3), outputs=[(999, 1)]), LabelError, r"outputs"),
    R("td.Plant", "band with no mode", lambda: td.Plant(survey(), (12, 3), band=(1e5, 2e5)), ShapeError, r"band"),
    R("td.Plant", "band reversed", lambda: td.Plant(survey(), (12, 3), band=(100.0, 10.0)), PhysicsError, r"band"),
    R("td.Plant", "n_modes = 0", lambda: td.Plant(survey(), (12, 3), n_modes=0), ShapeError, r"n_modes"),
    R("td.Plant", "n_modes = 2.5", lambda: td.Plant(survey(), (12, 3), n_modes=2.5), InputTypeError, r"n_modes"),
    R("td.Plant", "n_modes as a string", lambda: td.Plant(survey(), (12, 3), n_modes="all"), InputTypeError, r"n_modes"),
    R("td.Plant", "channel weights with NaN", lambda: td.Plant(survey(), (12, 3), channels={"C": {(13, 3): NAN}}),
      PhysicsError, r"channels"),
    R("td.simulate", "controller is a dict", lambda: run_sim(controller={}), InputTypeError, r"controller"),
    R("td.simulate", "plant is a ModalModel", lambda: run_sim(plant=survey()), InputTypeError, r"plant"),
    R("td.simulate", "shaker is a number", lambda: run_sim(shaker=1.0), InputTypeError, r"shaker"),
    R("td.simulate", "zero sample rate", lambda: run_sim(fs=0.0), PhysicsError, r"fs"),
    R("td.simulate", "NaN sample rate", lambda: run_sim(fs=NAN), PhysicsError, r"fs"),
    R("td.simulate", "control channel not an output of the plant",
      lambda: run_sim(controller=controller(control="C9")), LabelError, r"channels"),
    R("td.simulate", "negative duration", lambda: run_sim(duration=-1.0), PhysicsError, r"duration"),
    R("td.simulate", "decimate = 0", lambda: run_sim(decimate=0), InputTypeError, r"decimate"),
    R("td.simulate", "unknown record channel", lambda: run_sim(record=["nope"]), LabelError, r"record"),
    R("td.simulate", "fs as a string", lambda: run_sim(fs="fast"), InputTypeError, r"fs"),
    R("td.simulate", "negative nl_rtol", lambda: run_sim(nl_rtol=-1.0), PhysicsError, r"nl_rtol"),
    R("td.simulate", "duration beyond memory (1e9 s)", lambda: run_sim(duration=1e9), AllocationError, r"duration.*GiB"),
    R("td.simulate", "sample rate beyond memory (1e12 Hz)", lambda: run_sim(fs=1e12), AllocationError, r"fs.*GiB"),
    # ---- flight forcing functions, SRS (flight.py, signal.py: their owners are still working)
    R("dm.identify_force", "accel 1-D", lambda: identify(accel=np.zeros(2000)), ShapeError, r"accel"),
    R("dm.identify_force", "NaN in accel", lambda: identify(accel=np.full((2000, 6), NAN)), PhysicsError, r"accel.*NaN"),
    R("dm.identify_force", "accel columns != meas_dofs", lambda: identify(accel=np.zeros((2000, 5))), ShapeError, r"accel"),
    R("dm.identify_force", "zero dt", lambda: identify(dt=0.0), PhysicsError, r"dt"),
    R("dm.identify_force", "fewer measurements than forces", lambda: identify(meas_dofs=dm.dofs(1020, "123")),
      ShapeError, r"meas_dofs"),
    R("dm.identify_force", "unknown force DOF", lambda: identify(force_dofs=dm.dofs(77)), LabelError, r"force_dofs.*unknown"),
    R("dm.identify_force", "unknown regularization", lambda: identify(regularization="lasso"), InputTypeError, r"regularization"),
    R("dm.identify_force", "model is a CraigBampton", lambda: identify(model=cb()), InputTypeError, r"model"),
    R("dm.identify_force", "band reversed", lambda: identify(band=(100.0, 10.0)), FrequencyGridError, r"band"),
    R("dm.identify_force", "negative alpha", lambda: identify(alpha=-1.0), PhysicsError, r"alpha"),
    R("dm.identify_force", "NaN t0", lambda: identify(t0=NAN), DynmassError, r"t0"),
    R("dm.identify_force", "a record beyond memory (1e10 samples)",
      lambda: identify(accel=np.broadcast_to(0.0, (10**10, 6))), AllocationError, r"accel.*record"),
    R("dm.identify_force", "unknown denoise method", lambda: identify(denoise="median"), InputTypeError, r"denoise"),
    R("dm.identify_force", "denoise without noise levels", lambda: identify(denoise="wiener"), InputTypeError,
      r"denoise.*pre_event"),
    R("dm.identify_force", "unknown noise keyword", lambda: identify(noise="white"), InputTypeError, r"noise"),
    R("dm.identify_force", "noise='pre_event' without pre_event", lambda: identify(noise="pre_event"), InputTypeError,
      r"noise.*pre_event"),
    R("dm.identify_force", "noise: a constant pre-event window", lambda: identify(noise="pre_event", pre_event=0.2),
      PhysicsError, r"noise.*constant"),
    R("dm.identify_force", "noise of the wrong length", lambda: identify(noise=np.ones(5)), ShapeError, r"noise"),
    R("dm.identify_force", "zero noise level", lambda: identify(noise=np.r_[np.ones(5), 0.0]), PhysicsError, r"noise"),
    R("dm.identify_force", "NaN noise level", lambda: identify(noise=np.r_[np.ones(5), NAN]), PhysicsError, r"noise"),
    R("dm.predict_response", "array force without dt", lambda: predict(dt=None), InputTypeError, r"dt"),
    R("dm.predict_response", "force columns != force_dofs", lambda: predict(force=np.zeros((2000, 4))), ShapeError, r"force"),
    R("dm.predict_response", "NaN in force", lambda: predict(force=np.full((2000, 6), NAN)), PhysicsError, r"force.*NaN"),
    R("dm.predict_response", "unknown interface node", lambda: predict(interface=77), LabelError, r"interface"),
    R("dm.predict_response", "new is a number", lambda: predict(new=3.0), InputTypeError, r"new"),
    R("dm.predict_response", "band reversed", lambda: predict(band=(100.0, 10.0)), FrequencyGridError, r"band"),
    R("dm.predict_response", "Q <= 0.5", lambda: predict(Q=0.1), PhysicsError, r"Q"),
    R("dm.srs", "NaN in signal", lambda: dm.srs([0.0, NAN, 0.0], 1e-3, [10.0]), PhysicsError, r"signal.*NaN"),
    R("dm.srs", "zero dt", lambda: dm.srs(np.zeros(10), 0.0, [10.0]), PhysicsError, r"dt"),
    R("dm.srs", "freq above Nyquist", lambda: dm.srs(np.zeros(10), 1e-3, [600.0]), FrequencyGridError, r"freq"),
    R("dm.srs", "unsorted freq", lambda: dm.srs(np.zeros(10), 1e-3, [20.0, 10.0]), FrequencyGridError, r"freq"),
    R("dm.srs", "Q <= 0.5", lambda: dm.srs(np.zeros(10), 1e-3, [10.0], Q=0.1), PhysicsError, r"Q"),
    R("dm.srs", "unknown kind", lambda: dm.srs(np.zeros(10), 1e-3, [10.0], kind="velocity"), InputTypeError, r"kind"),
    R("dm.srs", "3-D signal", lambda: dm.srs(np.zeros((10, 1, 1)), 1e-3, [10.0]), ShapeError, r"signal"),
    R("dm.srs", "empty signal", lambda: dm.srs([], 1e-3, [10.0]), ShapeError, r"signal"),
    R("dm.srs", "up-sampling beyond memory (ppc = 1e14)", lambda: dm.srs(np.zeros(10), 1e-3, [400.0], ppc=1e14),
      DynmassError, r"ppc"),
    # ---- parameter studies
    R("dm.studies.Study", "func not callable", lambda: dm.studies.Study(3.0, {"x": [1, 2]}), InputTypeError, r"func"),
    R("dm.studies.Study", "empty parameters", lambda: dm.studies.Study(lambda x: {"y": x}, {}), InputTypeError, r"parameters"),
    R("dm.studies.Study", "unknown built-in case", lambda: dm.studies.Study("no_such_case", {"x": [1]}), dm.studies.StudyError, r"case"),
    R("dm.studies.Study", "unknown sampling", lambda: dm.studies.Study(lambda x: {"y": x}, {"x": [1]}, sampling="sobol"),
      dm.studies.StudyError, r"sampling"),
    R("dm.studies.Study", "negative n_cases", lambda: dm.studies.Study(lambda x: {"y": x}, {"x": [1]}, n_cases=-3),
      dm.studies.StudyError, r"n_cases"),
    R("dm.studies.Study", "fixed is not a dict", lambda: dm.studies.Study(lambda x: {"y": x}, {"x": [1]}, fixed=3),
      DynmassError, r"fixed"),
    R("Study.run", "n_cases beyond memory (1e15)",
      lambda: dm.studies.Study(lambda x: {"y": x}, {"x": dm.studies.Uniform(0, 1)}, n_cases=10**15).run(scheduler="serial", store=None),
      DynmassError, r"n_cases"),
    R("Study.run", "scheduler address malformed",
      lambda: dm.studies.Study(lambda x: {"y": x}, {"x": [1]}).run(scheduler="nope", store=None),
      DynmassError, r"scheduler"),
    # ---- issue 14: HIL server and controller options (token, accept, verdict, resync)
    R("rt.HilServer", "token too short", lambda: hil_server(token="abc"), InputTypeError, r"token.*8\.\.256"),
    R("rt.HilServer", "token with a NUL", lambda: hil_server(token="abcdefgh\x00"), InputTypeError, r"token"),
    R("rt.HilServer", "accept not HOST:PORT", lambda: hil_server(accept="127.0.0.1:http"), InputTypeError, r"accept"),
    R("rt.HilServer", "accept an empty list", lambda: hil_server(accept=[]), InputTypeError, r"accept"),
    R("rt.HilServer", "miss_budget 150 %", lambda: hil_server(miss_budget=150.0), PhysicsError, r"miss_budget"),
    R("rt.HilServer", "resync 0", lambda: hil_server(resync=0.0), PhysicsError, r"resync"),
    R("rt.HilController", "token a number", lambda: hil_controller(token=123), InputTypeError, r"token"),
    R("rt.HilController", "local_port 70000", lambda: hil_controller(local_port=70000), PhysicsError, r"local_port"),
    # ---- issue 13: vibtest (sine test level units, shaker ratings, non-passive fixture removal)
    R("dm.sine_test", "bare float level (1.0 meant as 1 g)", lambda: sine(level=1.0), InputTypeError,
      r"level: expected a dm.SineProfile.*from_g.*from_ms2"),
    R("dm.sine_test", "level as a callable of freq", lambda: sine(level=lambda f: 9.81 + 0 * f), InputTypeError,
      r"level.*SineProfile"),
    R("dm.sine_test", "level profile in N (a force, not an acceleration)",
      lambda: sine(level=dm.SineProfile([5.0, 100.0], 100.0, units="N")), PhysicsError, r"level.*acceleration"),
    R("dm.sine_test_eq32", "bare float level",
      lambda: dm.sine_test_eq32(survey(), cb(), dm.examples.TABLE_DOFS, (13, 3), 9.81, [10.0, 20.0],
                                fixture=dm.examples.survey_fixture()), InputTypeError, r"level.*from_g.*from_ms2"),
    R("dm.sine_test", "negative overturning-moment rating", lambda: sine(capability={"moment": -1.0}), PhysicsError,
      r"capability\['moment'\].*> 0"),
    R("dm.sine_test", "capability as a list", lambda: sine(capability=[160e3]), InputTypeError, r"capability"),
    R("vibtest.ShakerRatings", "zero force rating", lambda: dm.vibtest.ShakerRatings(force=0.0), PhysicsError,
      r"capability\['force'\]"),
    R("vibtest.RatedShaker", "ratings as a dict", lambda: dm.vibtest.RatedShaker(survey(), {"force": 1.0}), InputTypeError,
      r"ratings"),
    R("dm.sine_test", "5000 kg fixture removed from a 500 kg survey (negative residual mass)",
      lambda: sine(fixture=dm.RigidBody(5000.0, cg=(0.0, 0.0, 0.2), inertia=[400.0, 400.0, 600.0], node=13)),
      PhysicsError, r"fixture: removing it leaves a negative mass"),
    # ---- issue 13/14: file readers
    R("dm.io.read_op4", "60-byte file declaring 15000 x 15000",
      lambda: dm.io.read_op4(tmpfile("bomb.op4", "   15000   15000       2       2KAA     1P,3E23.16\n       1       1       2\n"
                                                 " 1.0E+00\n   15001       1       2\n 1.0E+00\n")),
      AllocationError, r"'KAA' \(15,000 x 15,000.*read budget.*sparse=True"),
    R("dm.io.read_op4", "max_bytes negative", lambda: dm.io.read_op4(op4_file(), max_bytes=-1.0), InputTypeError, r"max_bytes"),
    R("dm.io.read_op4", "sparse = 'yes'", lambda: dm.io.read_op4(op4_file(), sparse="yes"), InputTypeError, r"sparse"),
    R("dm.io.read_op4", "superelement as text", lambda: dm.io.read_op4(op4_file(), superelement="101"), InputTypeError,
      r"superelement"),
    R("dm.io.read_op4", "superelement of a file without blocks", lambda: dm.io.read_op4(op4_file(), superelement=101),
      FileFormatError, r"superelement.*no SE_START"),
    R("dm.io.read_op4", "blocks repeating names, no superelement",
      lambda: dm.io.read_op4(se_op4_file()), FileFormatError, r"superelement= one of \[101, 102\]"),
    R("dm.io.read_op4", "superelement not in the file", lambda: dm.io.read_op4(se_op4_file(), superelement=7),
      FileFormatError, r"no block for superelement 7.*\[101, 102\]"),
    R("dm.io.read_uff", "max_bytes below the file's parse size", lambda: dm.io.read_uff(uff58_file(12, 13), max_bytes=100.0),
      AllocationError, r"universal file.*read budget"),
    R("dm.io.read_uff", "58 force per force", lambda: dm.io.read_uff(uff58_file(13, 13)), FileFormatError,
      r"record #1 \(function type 4.*excitation force per excitation force"),
    R("dm.io.read_uff", "58 record shorter than declared", lambda: dm.io.read_uff(uff58_file(12, 13, declared=1000)),
      FileFormatError, r"record #1 .*declares 1000 samples but holds 800"),
    R("dm.io.load", "freq in an unknown unit", lambda: dm.io.load(nc_file(freq_units="furlong/fortnight")), FileFormatError,
      r"freq variable has units 'furlong/fortnight'"),
    R("dm.io.load", "14 KB file declaring 3.2 GB", lambda: dm.io.load(nc_file(bomb=True)), AllocationError,
      r"netCDF variables \(largest 'data' \(20000, 20000\)\).*read budget"),
    R("dm.io.read_time_csv", "acceleration record in [m]",
      lambda: dm.io.read_time_csv(tmpfile("m.csv", "time [s],201-Tz [m]\n0,1\n0.1,2\n"), quantity="acceleration"),
      FileFormatError, r"'201-Tz' is in 'm' \(a displacement\), not an acceleration"),
    R("dm.io.read_time_csv", "acceleration record in [N]",
      lambda: dm.io.read_time_csv(tmpfile("n.csv", "time [s],201-Tz [N]\n0,1\n0.1,2\n"), quantity="acceleration"),
      FileFormatError, r"'201-Tz' is in 'N' \(a force\), not an acceleration"),
    R("dm.io.read_time_csv", "unknown quantity", lambda: dm.io.read_time_csv(tmpfile("q.csv", "time [s],201-Tz\n0,1\n"),
                                                                            quantity="accel"), FileFormatError, r"quantity"),
    R("dm.io.read_time_csv", "max_bytes below the parse size",
      lambda: dm.io.read_time_csv(tmpfile("b.csv", "time [s],201-Tz\n0,1\n0.1,2\n"), max_bytes=10.0),
      AllocationError, r"CSV file.*read budget"),
    # ---- issue 19: random vibration
    R("dm.RandomProfile", "a breakpoint ASD of 0 (log-log)", lambda: dm.RandomProfile([20, 2000], [0.0, 1.0]),
      PhysicsError, r"asd: .*> 0"),
    R("dm.RandomProfile", "units in g^2/Hz", lambda: dm.RandomProfile([20, 2000], 1.0, units="g^2/Hz"),
      PhysicsError, r"from_g2"),
    R("dm.RandomProfile", "decreasing breakpoints", lambda: dm.RandomProfile([200, 20], 1.0),
      FrequencyGridError, r"increasing"),
    R("RandomProfile.from_table", "a slope at a single frequency", lambda: dm.RandomProfile.from_table([(20, "+3 dB/oct")]),
      InputTypeError, r"band"),
    R("RandomProfile.from_table", "slope text not in dB/oct", lambda: dm.RandomProfile.from_table(
        [(20, 0.01), ((20, 80), "+3 dB/decade")]), InputTypeError, r"dB/oct"),
    R("RandomProfile.from_table", "printed level off its slope by 3 dB", lambda: dm.RandomProfile.from_table(
        [(20, 0.02), ((20, 80), "+3 dB/oct"), ((80, 500), 0.04)]), PhysicsError, r"inconsistent"),
    R("dm.standard_level", "unknown key", lambda: dm.standard_level("gevs"), LabelError, r"catalogue"),
    R("dm.standard_level", "key not a string", lambda: dm.standard_level(3), LabelError, r"key"),  # type: ignore[arg-type]
    R("dm.psd_response", "one ASD for two inputs", lambda: dm.psd_response(
        dm.Accelerance(F, np.ones((3, 1, 2), complex), [Z3], [Z3, (2, 3)]), 1.0), ShapeError, r"ambiguous"),
    R("dm.psd_response", "cross-spectral matrix not Hermitian", lambda: dm.psd_response(
        dm.Accelerance(F, np.ones((3, 1, 2), complex), [Z3], [Z3, (2, 3)]), np.array([[[1, 0.5j], [0.5j, 1]]] * 3)),
      PhysicsError, r"Hermitian"),
    R("dm.psd_response", "coherence above 1", lambda: dm.psd_response(
        dm.Accelerance(F, np.ones((3, 1, 2), complex), [Z3], [Z3, (2, 3)]), np.array([[[1.0, 2.0], [2.0, 1.0]]] * 3)),
      PhysicsError, r"semi-definite"),
    R("dm.psd_response", "array without freq", lambda: dm.psd_response(np.ones((3, 1, 1)), 1.0), InputTypeError, r"freq"),
    R("dm.psd_response", "negative ASD", lambda: dm.psd_response(
        dm.Accelerance(F, np.ones((3, 1, 2), complex), [Z3], [Z3, (2, 3)]), -np.ones((3, 2))), PhysicsError, r">= 0"),
    R("dm.force_limit_asd", "a sine profile as the acceleration spec", lambda: dm.force_limit_asd(
        dm.SineProfile.from_g([20, 2000], 1.0), dm.examples.spacecraft()), InputTypeError, r"RandomProfile"),
    R("dm.force_limit_asd", "C2 <= 0", lambda: dm.force_limit_asd(
        dm.standard_level("gevs-workmanship"), dm.examples.spacecraft(), C2=0.0), PhysicsError, r"C2"),
    R("dm.random_test", "a sine level", lambda: dm.random_test(
        dm.examples.shaker_survey(), dm.examples.spacecraft(), dm.examples.TABLE_DOFS, dm.examples.DRIVE, (13, 3),
        dm.SineProfile.from_g([20, 2000], 1.0), [30.0, 60.0], fixture=dm.examples.survey_fixture()),
      InputTypeError, r"level: .*ASD"),
    R("dm.random_test", "bare float level (0.04 meant as g^2/Hz)", lambda: dm.random_test(
        dm.examples.shaker_survey(), dm.examples.spacecraft(), dm.examples.TABLE_DOFS, dm.examples.DRIVE, (13, 3),
        0.04, [30.0, 60.0], fixture=dm.examples.survey_fixture()), InputTypeError, r"level: expected a dm.RandomProfile.*from_g2"),
    R("dm.random_test", "freq outside the level", lambda: dm.random_test(
        dm.examples.shaker_survey(), dm.examples.spacecraft(), dm.examples.TABLE_DOFS, dm.examples.DRIVE, (13, 3),
        dm.standard_level("gevs-workmanship"), [10.0, 60.0], fixture=dm.examples.survey_fixture()),
      FrequencyGridError, r"level"),
    R("dm.random_test", "a sine force limit", lambda: dm.random_test(
        dm.examples.shaker_survey(), dm.examples.spacecraft(), dm.examples.TABLE_DOFS, dm.examples.DRIVE, (13, 3),
        dm.standard_level("gevs-workmanship"), [30.0, 60.0], fixture=dm.examples.survey_fixture(),
        limits={"Fz": dm.SineProfile.from_g([20, 2000], 1.0)}), InputTypeError, r"limits\['Fz'\]"),
    # ---- issue 16: Nastran superelements (read_superelement, rigidize, system_modes)
    R("dm.io.read_superelement", "OP4 without its ASM file",
      lambda: dm.io.read_superelement(tmpfile("lonely.op4", _nastran_file("outboard.op4").read_bytes()), units="mm-kg-s"),
      FileFormatError, r"ASM"),
    R("dm.io.read_superelement", "no units given or declared", lambda: dm.io.read_superelement(_nastran_file("outboard.op4")),
      FileFormatError, r"units"),
    R("dm.io.read_superelement", "unknown unit system",
      lambda: dm.io.read_superelement(_nastran_file("outboard.op4"), units="mm-kg-fortnight"), FileFormatError, r"units"),
    R("dm.io.read_superelement", "units = a number", lambda: dm.io.read_superelement(_nastran_file("outboard.op4"), units=5),
      InputTypeError, r"units"),
    R("dm.io.read_superelement", "nas2cam OP2 without se=",
      lambda: dm.io.read_superelement(_nastran_file("nas2cam.op2"), units="mm-kg-s"), FileFormatError, r"se="),
    R("dm.io.read_superelement", "garbage ASM beside the OP4", lambda: dm.io.read_superelement(_junk_superelement(), units="mm-kg-s"),
      FileFormatError, r"ASM"),
    R("CraigBampton.rigidize", "unknown method", lambda: cb().rigidize(method="rbe9"), InputTypeError, r"method"),
    R("CraigBampton.rigidize", "ref of 2 numbers", lambda: cb().rigidize(ref=(0.0, 1.0)), ShapeError, r"ref"),
    R("dm.system_modes", "one component", lambda: dm.system_modes(cb()), InputTypeError, r"components"),
    R("dm.system_modes", "components sharing no DOF",
      lambda: dm.system_modes(cb(), dm.CraigBampton([[1.0]], [[0.5]], [10.0], boundary=[(99, 3)])), LabelError, r"components"),
    # ---- issue 17: survey (FRF estimation, modal analysis, virtual point, correlation)
    R("dm.estimate_frf", "arrays without fs", lambda: dm.estimate_frf(np.ones(64), np.ones(64)), PhysicsError, r"fs"),
    R("dm.estimate_frf", "nperseg longer than the record", lambda: dm.estimate_frf(np.ones(64), np.ones(64), fs=10.0, nperseg=100),
      ShapeError, r"nperseg"),
    R("dm.estimate_frf", "H2 with two inputs", lambda: dm.estimate_frf(np.ones((64, 2)), np.ones(64), fs=10.0, estimator="H2"),
      ShapeError, r"estimator"),
    R("dm.estimate_frf", "unknown estimator", lambda: dm.estimate_frf(np.ones(64), np.ones(64), fs=10.0, estimator="H3"),
      InputTypeError, r"estimator"),
    R("dm.fit_modes", "band reversed", lambda: dm.fit_modes(survey_frf(), band=(50.0, 5.0)), PhysicsError, r"band"),
    R("dm.fit_modes", "a DynamicMass", lambda: dm.fit_modes(dm.examples.survey_fixture().dynamic_mass([1.0, 2.0, 3.0, 4.0, 5.0])),
      InputTypeError, r"frf"),
    R("dm.fit_modes", "unknown quantity", lambda: dm.fit_modes(survey_frf(), quantity="force"), InputTypeError, r"quantity"),
    R("ModeFit.to_modal_model", "no driving point",
      lambda: dm.fit_modes(survey_frf().sel(out=[(2, 1)]), orders=8).to_modal_model(), LabelError, r"driving_points"),
    R("dm.virtual_point", "one triax", lambda: dm.virtual_point([[0.0, 0.0, 0.0]]), PhysicsError, r"positions"),
    R("dm.virtual_point", "orientation not orthonormal", lambda: dm.virtual_point([[0, 0, 0], [1, 0, 0], [0, 1, 0]], orientations=2 * np.eye(3)),
      PhysicsError, r"orientations"),
    R("dm.mac", "shapes on different DOF counts", lambda: dm.mac(np.ones((3, 2)), np.ones((4, 2))), ShapeError, r"a, b"),
    R("dm.cross_orthogonality", "mass of the wrong size", lambda: dm.cross_orthogonality(np.eye(3), np.eye(3), np.eye(2)),
      ShapeError, r"mass"),
    # ---- issue 13: models, containers, coupling, signals
    R("DynamicMass.__mul__", "scaled by NaN", lambda: cb().dynamic_mass(F) * NAN, PhysicsError, r"scale factor.*finite"),
    R("DynamicMass.__mul__", "scaled by a string", lambda: cb().dynamic_mass(F) * "2", InputTypeError, r"scaled by a number"),
    R("DynamicMass.sel_freq", "band holds no line", lambda: cb().dynamic_mass(F).sel_freq(100.0, 200.0), FrequencyGridError,
      r"fmin, fmax.*no frequency line"),
    R("DynamicMass.sel_freq", "NaN fmax", lambda: cb().dynamic_mass(F).sel_freq(fmax=NAN), PhysicsError, r"fmax"),
    R("dm.RigidBody", "mass is a bool", lambda: dm.RigidBody(True, inertia=[1.0, 1.0, 1.0]), InputTypeError, r"mass.*bool"),
    R("ModalModel.truncate", "n_modes = 2.5", lambda: survey().truncate(n_modes=2.5), InputTypeError, r"n_modes"),
    R("ModalModel.truncate", "negative fmax", lambda: survey().truncate(fmax=-1.0), PhysicsError, r"fmax"),
    R("CraigBampton.truncate", "n_modes = 2.5", lambda: cb().truncate(n_modes=2.5), InputTypeError, r"n_modes"),
    R("dm.CraigBampton", "negative kbb", lambda: dm.CraigBampton(np.eye(2), 0.5 * np.ones((2, 1)), [10.0], boundary=[Z3, (2, 3)],
      kbb=-1e6 * np.eye(2)), PhysicsError, r"kbb.*semi-definite"),
    R("dm.spectrum", "n = 1e12 (beyond memory)", lambda: dm.spectrum(np.zeros(8), 1e-3, n=10**12), AllocationError, r"^n: "),
    R("dm.spectrum", "n = 2.5", lambda: dm.spectrum(np.zeros(8), 1e-3, n=2.5), InputTypeError, r"^n: "),
    R("dm.inverse_spectrum", "n = 1e12 (beyond memory)", lambda: dm.inverse_spectrum(np.zeros(8, complex), 10**12),
      AllocationError, r"^n: "),
    R("dm.srs", "unknown peak convention", lambda: dm.srs(np.zeros(10), 1e-3, [10.0], convention="scipy"), InputTypeError,
      r"convention"),
    # ---- issue 14: study files are data, outputs stay inside --out, cases that hang
    R("dm.studies.Study", "case named as module:function", lambda: dm.studies.Study("subprocess:run", {"x": [1]}),
      DynmassError, r"case: 'subprocess:run' looks like a module path"),
    R("dm.studies.load_config", "store outside --out", lambda: dm.studies.load_config(
        text='[study]\ncase = "sdof"\nstore = "../s.zarr"\n[study.parameters]\nzeta = { values = [0.01] }\n'),
      DynmassError, r"study\.store: '\.\./s\.zarr' climbs out"),
    R("dm.io.parse_study", "output results outside --out", lambda: dm.io.parse_study(
        {"kind": "sine_test", "models": {"shaker": "builtin:shaker_survey", "specimen": "builtin:spacecraft"},
         "sine_test": {"interface": "13:123456", "drive": "12:3", "control": "13:3", "level_g": 1.0},
         "output": {"results": "/tmp/x.nc"}}),
      DynmassError, r"output\.results: '/tmp/x\.nc' is an absolute path"),
    R("Study.run", "timeout not positive",
      lambda: dm.studies.Study(lambda x: {"y": x}, {"x": [1]}).run(scheduler="serial", store=None, timeout=0),
      DynmassError, r"timeout"),
    # ---- issue 20: coupled loads analysis (dynmass.flight: modal_time, recovery, cla, tables, eqsine)
    R("flight.ModalSystem", "negative natural frequency", lambda: dm.flight.ModalSystem([-1.0, 2.0]), PhysicsError, r"freq"),
    R("flight.ModalSystem", "damping ratio 1.2", lambda: dm.flight.ModalSystem([1.0], zeta=1.2), PhysicsError, r"zeta"),
    R("flight.ModalSystem", "residual flexibility on a rigid-body mode",
      lambda: dm.flight.ModalSystem([0.0, 5.0], residual=[0]), PhysicsError, r"residual"),
    R("flight.modal_time_response", "modal forces for another number of modes",
      lambda: dm.flight.modal_time_response(dm.flight.ModalSystem([1.0, 2.0]), np.ones((3, 10)), 1e-3), ShapeError, r"force"),
    R("flight.modal_time_response", "dt = 0",
      lambda: dm.flight.modal_time_response(dm.flight.ModalSystem([1.0]), np.ones((1, 10)), 0.0), PhysicsError, r"dt"),
    R("flight.modal_time_response", "hold order 2",
      lambda: dm.flight.modal_time_response(dm.flight.ModalSystem([1.0]), np.ones((1, 10)), 1e-3, order=2), PhysicsError,
      r"order"),
    R("flight.TimeEvent", "input map with the wrong number of inputs",
      lambda: dm.flight.TimeEvent("e", np.ones((2, 3, 10)), 1e-3, np.ones((4, 2))), ShapeError, r"input_map"),
    R("flight.TimeEvent", "negative dt", lambda: dm.flight.TimeEvent("e", np.ones((1, 1, 10)), -1e-3, np.ones((4, 1))),
      PhysicsError, r"dt"),
    R("flight.FrequencyEvent", "negative PSD",
      lambda: dm.flight.FrequencyEvent("w", [1.0, 2.0], -np.ones((1, 1, 2)), np.ones((2, 1)), kind="psd"), PhysicsError, r"PSD"),
    R("flight.FrequencyEvent", "unknown kind 'shock'",
      lambda: dm.flight.FrequencyEvent("w", [1.0, 2.0], np.ones((1, 1, 2)), np.ones((2, 1)), kind="shock"), InputTypeError,
      r"kind"),
    R("flight.RecoverySet", "neither atm nor dtm", lambda: dm.flight.RecoverySet("x"), InputTypeError, r"atm"),
    R("flight.RecoverySet", "labels for another number of rows",
      lambda: dm.flight.RecoverySet("x", atm=np.ones((2, 3)), labels=["a"]), ShapeError, r"labels"),
    R("flight.RecoverySet", "three uncertainty factors",
      lambda: dm.flight.RecoverySet("x", atm=np.ones((2, 3)), uf=(1, 1, 1.25)), PhysicsError, r"uf"),
    R("flight.coupled_loads", "recovery set for another number of modes",
      lambda: dm.flight.coupled_loads(dm.flight.ModalSystem([0.0, 1.0]),
                                      [dm.flight.TimeEvent("e", np.ones((1, 1, 10)), 1e-3, np.ones((2, 1)))],
                                      [dm.flight.RecoverySet("x", atm=np.ones((1, 3)))]), ShapeError, r"modes"),
    R("flight.coupled_loads", "two events of the same name",
      lambda: dm.flight.coupled_loads(dm.flight.ModalSystem([0.0, 1.0]),
                                      [dm.flight.TimeEvent("e", np.ones((1, 1, 10)), 1e-3, np.ones((2, 1)))] * 2,
                                      [dm.flight.RecoverySet("x", atm=np.ones((1, 2)))]), LabelError, r"twice"),
    R("flight.coupled_loads", "keep names an unknown set",
      lambda: dm.flight.coupled_loads(dm.flight.ModalSystem([0.0, 1.0]),
                                      [dm.flight.TimeEvent("e", np.ones((1, 1, 10)), 1e-3, np.ones((2, 1)))],
                                      [dm.flight.RecoverySet("x", atm=np.ones((1, 2)))], keep=["y"]), LabelError, r"keep"),
    R("flight.k_factor", "one case", lambda: dm.flight.k_factor(0.99, 0.90, 1), PhysicsError, r"at least 2"),
    R("flight.k_factor", "probability 99 (percent, not a fraction)", lambda: dm.flight.k_factor(99, 0.90, 10), PhysicsError,
      r"probabilities"),
    R("flight.equivalent_sine", "no events", lambda: dm.flight.equivalent_sine({}, [1.0, 2.0]), InputTypeError, r"histories"),
    R("flight.equivalent_sine", "test factor 0",
      lambda: dm.flight.equivalent_sine({"e": (np.ones(100), 1e-3)}, [1.0, 2.0], test_factor=0.0), PhysicsError, r"test_factor"),
    # ---- issue 18: test day (SineRun, predict_full_level, check_linearity, sweep rate)
    R("dm.SineRun", "transmissibility with the channels first", lambda: dm.SineRun(
        [10.0, 20.0, 30.0], [1.0, 1.0, 1.0], ["Fz"], np.ones((1, 3))), ShapeError, r"transmissibility.*\(lines, channels\)"),
    R("dm.SineRun", "a control of 0 m/s^2", lambda: dm.SineRun([10.0, 20.0], [1.0, 0.0], ["Fz"], np.ones((2, 1))),
      PhysicsError, r"control"),
    R("dm.SineRun", "a NaN transmissibility", lambda: dm.SineRun([10.0, 20.0], [1.0, 1.0], ["Fz"], [[1.0], [np.nan]]),
      PhysicsError, r"NaN"),
    R("dm.predict_full_level", "level = 1.0 (a bare number)", lambda: dm.predict_full_level(
        dm.SineRun([10.0, 20.0], [1.0, 1.0], ["Fz"], np.ones((2, 1))), 1.0), InputTypeError, r"level: .*SineProfile"),
    R("dm.predict_full_level", "a limit on a channel not measured", lambda: dm.predict_full_level(
        dm.SineRun([10.0, 20.0], [1.0, 1.0], ["Fz"], np.ones((2, 1))), S.from_g([10, 20], 1.0), {"My": 1e3}),
      LabelError, r"limits: channel 'My'"),
    R("dm.predict_full_level", "compression on a run without sweep rate", lambda: dm.predict_full_level(
        dm.SineRun([10.0, 20.0], [1.0, 1.0], ["Fz"], np.ones((2, 1))), S.from_g([10, 20], 1.0), compression=0.03),
      PhysicsError, r"sweep_rate"),
    R("dm.predict_full_level", "smooth = 4 (even)", lambda: dm.predict_full_level(
        dm.SineRun([10.0, 20.0], [1.0, 1.0], ["Fz"], np.ones((2, 1))), S.from_g([10, 20], 1.0), smooth=4),
      PhysicsError, r"smooth"),
    R("dm.check_linearity", "runs without a common channel", lambda: dm.check_linearity(
        dm.SineRun([10.0, 20.0], [1.0, 1.0], ["Fz"], np.ones((2, 1))),
        dm.SineRun([10.0, 20.0], [1.0, 1.0], ["My"], np.ones((2, 1)))), LabelError, r"channels"),
    R("dm.swept_peak", "sweep rate in Hz/s (500)", lambda: dm.swept_peak(20.0, 0.01, 500.0), PhysicsError, r"oct/min"),
    R("dm.SineRun.read", "a .txt file", lambda: dm.SineRun.read(tmpfile("run.txt", "x")), FileFormatError,
      r"\.csv, \.nc or \.uff"),
    R("dm.SineRun.read", "a CSV without channel columns", lambda: dm.SineRun.read(
        tmpfile("run.csv", "freq [Hz],control\n10,1\n20,1\n")), FileFormatError, r"no channel column"),
    # ---- issue 21: plots (sine-test PlotResult, armature allowable) and the dynmass random breakpoint table
    R("SineTestResult.plot", "allowable <= 0", lambda: sine().plot(["armature"], allowable=0.0), PhysicsError,
      r"^allowable: expected an allowable rotational acceleration > 0 in rad/s\^2"),
    R("SineTestResult.plot", "one Axes for the four drive panels",
      lambda: sine().plot(["drive"], ax=importlib.import_module("matplotlib.pyplot").subplots()[1]), InputTypeError,
      r"^ax: give the axes of one plot"),
    R("dynmass random --table", "three numbers on a line", lambda: importlib.import_module("dynmass.cli.random")
      .read_breakpoints(tmpfile("lvl.csv", "20 0.01 3\n")), DynmassError, r"^table: line 1 of .* must be"),
    R("dynmass random --table", "one breakpoint", lambda: importlib.import_module("dynmass.cli.random")
      .read_breakpoints(tmpfile("lvl1.csv", "20 0.01\n")), DynmassError, r"^table: .* holds 1 breakpoint"),
    # --- testday18 ---
    R("dm.SineRun", "sweep_start above the first line", lambda: dm.SineRun(
        [10.0, 20.0], [1.0, 1.0], ["Fz"], np.ones((2, 1)), sweep_rate=2.0, sweep_start=12.0), PhysicsError,
      r"^sweep_start: .* at or below the first line"),
    R("dm.predict_full_level", "sweep_rate= for a run without a rate", lambda: dm.predict_full_level(
        dm.SineRun([10.0, 20.0], [1.0, 1.0], ["Fz"], np.ones((2, 1))), S.from_g([10, 20], 1.0), sweep_rate=4.0),
      PhysicsError, r"^sweep_rate: the low-level run .* has no sweep rate"),
    R("dm.predict_full_level", "another sweep_rate without the controller's compression", lambda: dm.predict_full_level(
        dm.SineRun([10.0, 20.0], [1.0, 1.0], ["Fz"], np.ones((2, 1)), sweep_rate=2.0), S.from_g([10, 20], 1.0),
        sweep_rate=4.0), PhysicsError, r"^compression: the control error .* give compression="),
    R("dynmass testday --level", "a profile CSV without units", lambda: importlib.import_module("dynmass.cli.testday")
      .level_profile(str(tmpfile("lvlprof.csv", "freq [Hz],level\n5,1\n100,1\n")), (5.0, 100.0)), DynmassError,
      r"^--level: .* needs its unit in the header"),
    # --- cla20 ---
    R("dm.io.parse_study", "cla study naming a function", lambda: dm.io.parse_study(
        _cla_study(cla={"drfunc": "os.system"})), FileFormatError, r"cla\.drfunc: unknown key"),
    R("dm.io.parse_study", "cla study: Excel workbook outside --out", lambda: dm.io.parse_study(
        _cla_study(output={"excel": "../cla.xlsx"})), FileFormatError, r"output\.excel"),
    R("dm.io.parse_study", "cla study: 5 cases without dispersion", lambda: dm.io.parse_study(
        _cla_study(cla={"events": [{"name": "e", "cases": 5}]})), FileFormatError, r"dispersion"),
    R("flight.RecoverySet", "unknown psd_rss rule", lambda: dm.flight.RecoverySet("a", atm=np.ones((2, 2)),
      psd_rss="max"), InputTypeError, r"psd_rss"),
    R("flight.coupled_loads", "workers = 0", lambda: dm.flight.coupled_loads(dm.flight.ModalSystem([1.0]), [
        dm.flight.TimeEvent("e", np.ones((1, 1, 10)), 1e-3, np.ones((1, 1)))], [dm.flight.RecoverySet("a", atm=[[1.0]])],
        workers=0), InputTypeError, r"workers"),
    # --- studies22 ---
    R("dm.studies.Study", "negative write_interval",
      lambda: dm.studies.Study(lambda x: {"y": x}, {"x": [1]}).run(scheduler="serial", store=None, write_interval=-1.0),
      InputTypeError, r"^write_interval: expected None or a number of seconds >= 0"),
    # --- clafast20 ---
    R("flight.modal_time_response", "engine 'fast'", lambda: dm.flight.modal_time_response(
        dm.flight.ModalSystem([1.0]), np.ones((1, 10)), 1e-3, engine="fast"), InputTypeError, r"^engine: expected 'auto'"),
    R("flight.coupled_loads", "engine 'jit'", lambda: dm.flight.coupled_loads(dm.flight.ModalSystem([1.0]), [
        dm.flight.TimeEvent("e", np.ones((1, 1, 10)), 1e-3, np.ones((1, 1)))], [dm.flight.RecoverySet("a", atm=[[1.0]])],
        engine="jit"), InputTypeError, r"^engine: expected 'auto'"),
]


def _cla_study(**sections: dict[str, Any]) -> dict[str, Any]:
    """examples/studies/cla.toml as a dict, with ``sections`` merged into its tables."""
    import tomllib

    with open(Path(__file__).parent.parent / "examples" / "studies" / "cla.toml", "rb") as fh:
        data = tomllib.load(fh)
    for key, extra in sections.items():
        data[key] = {**data[key], **extra}
    return data


def hil_server(**kw: Any) -> Any:
    from dynmass.timedomain import realtime as rt

    with rt.HilServer(example_plant(n_modes=4), None, 2000.0, 20, ["C1"], **kw):
        pass


def hil_controller(**kw: Any) -> Any:
    from dynmass.timedomain import realtime as rt

    ctrl = example_setup(20.0, 22.0, n_modes=4, limits=False)[2]
    return rt.HilController(ctrl, ("127.0.0.1", 9), gain=1.0, **kw)


def _nastran_file(name: str) -> Path:
    """A file of pyyeti's shipped Nastran run nas2cam_extseout."""
    import pyyeti

    return Path(pyyeti.__file__).parent / "tests" / "nas2cam_extseout" / name


@functools.cache
def _junk_superelement() -> Path:
    """outboard.op4 with a garbage outboard-like ASM beside it."""
    tmpfile("junkse.asm", "GRID*  this is not\nSECONCT ,,, bad\n" + "x" * 200)
    return tmpfile("junkse.op4", _nastran_file("outboard.op4").read_bytes())


@functools.cache
def survey_frf() -> dm.Accelerance:
    """Accelerance of a 2-mode model at 2 DOFs, driving point (1, 1)."""
    mm = dm.ModalModel([[1.0, 0.5], [0.3, -1.0]], [10.0, 25.0], 0.02, dofs=[(1, 1), (2, 1)])
    return mm.accelerance(np.linspace(2.0, 40.0, 300), inp=[(1, 1)])


@functools.cache
def op4_file() -> Path:
    return dm.io.write_op4(tmpfile("plain.op4"), {"KAA": np.eye(2)})


@functools.cache
def cb_op4_file() -> Path:
    return dm.io.write_craig_bampton(tmpfile("cb.op4"), cb())


# issue 13/14 (file readers): files for the rows above
@functools.cache
def se_op4_file() -> Path:
    import pyyeti.nastran.op4 as yop4

    p = tmpfile("se.op4")
    yop4.write(str(p), ["SE_START", "MAA", "SE_START", "MAA"], [np.array([[101.0]]), np.eye(2), np.array([[102.0]]), np.eye(3)])
    return p


def uff58_file(num: int, den: int, declared: int | None = None) -> Path:
    import pyuff

    f = np.linspace(5.0, 50.0, 800)
    d = pyuff.prepare_58(
        binary=0, id1="t", id2="NONE", id3="NONE", id4="NONE", id5="NONE", func_type=4, ver_num=0, load_case_id=0,
        rsp_ent_name="NONE", rsp_node=201, rsp_dir=3, ref_ent_name="NONE", ref_node=1, ref_dir=3, ord_data_type=6,
        num_pts=800, abscissa_spacing=0, abscissa_min=0.0, abscissa_inc=0.0, z_axis_value=0.0, abscissa_spec_data_type=18,
        abscissa_len_unit_exp=0, abscissa_force_unit_exp=0, abscissa_temp_unit_exp=0, abscissa_axis_units_lab="Hz",
        ordinate_spec_data_type=num, ordinate_len_unit_exp=0, ordinate_force_unit_exp=0, ordinate_temp_unit_exp=0,
        ordinate_axis_units_lab="NONE", orddenom_spec_data_type=den, orddenom_len_unit_exp=0, orddenom_force_unit_exp=0,
        orddenom_temp_unit_exp=0, orddenom_axis_units_lab="NONE", z_axis_spec_data_type=0, z_axis_len_unit_exp=0,
        z_axis_force_unit_exp=0, z_axis_temp_unit_exp=0, z_axis_axis_units_lab="NONE", data=np.ones(800, complex), x=f)
    p = tmpfile(f"f{num}_{den}_{declared}.uff")
    p.unlink(missing_ok=True)
    pyuff.UFF(str(p)).write_sets([d], mode="add")
    if declared is not None:
        p.write_text(p.read_text().replace(f"{6:10d}{800:10d}", f"{6:10d}{declared:10d}", 1))
    return p


def nc_file(freq_units: str | None = None, bomb: bool = False) -> Path:
    if bomb:
        import h5netcdf

        p = tmpfile("bomb.nc")
        p.unlink(missing_ok=True)
        with h5netcdf.File(p, "w") as f:
            f.dimensions = {"a": 20000, "b": 20000}
            f.create_variable("data", ("a", "b"), float, chunks=(1000, 1000))
        return p
    ds = dm.io.netcdf.to_dataset(cb())
    ds["freq"].attrs["units"] = freq_units
    return dm.io.write_dataset(ds, tmpfile("units.nc"))


# ------------------------------------------------------------------------ checks
#: the public entry points the sweep must cover (the hardening issue's list)
REQUIRED = (
    "dm.dofs", "dm.as_dofs", "dm.DynamicMass", "dm.Accelerance", "DynamicMass.inv", "Accelerance.inv", ".sel",
    "DynamicMass +/-", "Accelerance.attach", "dm.RigidBody", "dm.Recovery", "dm.CraigBampton",
    "CraigBampton.dynamic_mass", "CraigBampton.recover", "CraigBampton.modal_acceleration", "dm.ModalModel",
    "ModalModel.accelerance", "ModalModel.dynamic_mass", "dm.FEModel", "FEModel.dynamic_mass", "FEModel.accelerance",
    "FEModel.craig_bampton", "FEModel.modes", "dm.couple", "dm.uncouple", "dm.lmfbs", "dm.interface_forces",
    "dm.combine_modes", "dm.sine_test", "dm.SineProfile", "SineProfile.from_g", "forcelimit.semi_empirical",
    "forcelimit.simple_tdof", "forcelimit.complex_tdof", "forcelimit.force_limits", "dm.io.read_op4",
    "dm.io.read_craig_bampton", "dm.io.read_cb_op4", "dm.io.read_uff", "dm.io.load", "dm.io.read_time_csv",
    "dm.io.load_study", "td.SineSweep", "td.SineController", "td.Amplifier", "td.Shaker", "td.Plant", "td.simulate",
    "dm.identify_force", "dm.predict_response", "dm.srs", "dm.studies.Study",
)

_OUTCOMES: dict[int, BaseException | None] = {}


def outcome(row: Row) -> BaseException | None:
    """Run a row's call once; return the exception it raised (None when nothing was raised)."""
    key = id(row)
    if key not in _OUTCOMES:
        err: BaseException | None = None
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            try:
                row.call()
            except Exception as exc:
                err = exc
        _OUTCOMES[key] = err
    return _OUTCOMES[key]


def raised_in(err: BaseException) -> Path:
    """File of the frame where ``err`` was raised (the last frame of its traceback)."""
    frames = traceback.extract_tb(err.__traceback__)
    return Path(frames[-1].filename).resolve()


def _param(row: Row) -> Any:
    marks = [pytest.mark.xfail(strict=True, reason=row.xfail)] if row.xfail else []
    return pytest.param(row, id=f"{row.entry} | {row.bad}", marks=marks)


@pytest.mark.parametrize("row", [_param(r) for r in ROWS])
def test_bad_input(row: Row) -> None:
    err = outcome(row)
    assert err is not None, f"{row.entry}: no error for {row.bad}"
    assert isinstance(err, DynmassError), f"{row.entry}: {type(err).__module__}.{type(err).__name__}: {err}"
    assert isinstance(err, row.exc), f"{row.entry}: expected {row.exc.__name__}, got {type(err).__name__}: {err}"
    assert re.search(row.match, str(err)), f"{row.entry}: message {str(err)!r} does not match {row.match!r}"
    where = raised_in(err)
    assert where.is_relative_to(PACKAGE_DIR), f"{row.entry}: raised in {where}, outside dynmass"


def test_every_row_is_distinct_and_documented() -> None:
    keys = [(r.entry, r.bad) for r in ROWS]
    assert len(set(keys)) == len(keys), "two rows with the same entry point and description"
    assert all(r.match for r in ROWS)
    covered = {r.entry for r in ROWS}
    assert not set(REQUIRED) - covered, f"entry points without a bad-input row: {sorted(set(REQUIRED) - covered)}"
    thin = [e for e in REQUIRED if sum(r.entry == e for r in ROWS) < 2]
    assert not thin, f"entry points tried with fewer than 2 bad inputs: {thin}"


def _gen_module() -> Any:
    spec = importlib.util.spec_from_file_location("gen_errors_doc", ROOT / "tools" / "gen_errors_doc.py")
    assert spec and spec.loader
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def test_errors_doc_is_up_to_date() -> None:
    """docs/errors.md is exactly what tools/gen_errors_doc.py renders from ROWS."""
    gen = _gen_module()
    committed = (ROOT / "docs" / "errors.md").read_text(encoding="utf-8")
    assert committed == gen.render(sys.modules[__name__]), "docs/errors.md is stale: run `python tools/gen_errors_doc.py`"

