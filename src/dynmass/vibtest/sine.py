"""Virtual sine vibration test of a specimen on a shaker (paper Eq. 23-32).

The shaker is known by its modal survey with a rigid fixture (a
:class:`~dynmass.ModalModel`, or an :class:`~dynmass.Accelerance` already evaluated);
the fixture (dynamic mass ``S1 = M0``, Eq. 25) is removed and the specimen (a
:class:`~dynmass.CraigBampton` model, dynamic mass ``S2``, Eq. 24) is attached at the
table DOFs.  With the general coupling of :meth:`Accelerance.attach`

``A2 = A_survey.attach(S2 - S1)``    (the accelerance form of Eq. 26)

column ``drive`` of ``A2`` is every acceleration per unit drive force -- the drive may
be the armature coil or a table DOF.  The controller holds the control acceleration
(one channel, or several combined) at the reference level, so on each frequency line
the drive force is ``level / |control per unit force|`` and every other response
scales from the unit-drive solution.  The interface force on the specimen is
``S2 a_interface`` (Eq. 12) and the specimen's interior responses come from its
recovery matrix (:meth:`CraigBampton.recover`).

With control value ``c(w)`` per unit drive (strategy applied to the amplitudes), the
drive force is ``F = level / c`` with its phase set so that the complex mean of the
control channels is real positive.

Notching: responses are linear in the level line by line, so with limits on some
channels the achieved level is ``level * min(1, min_c limit_c / |response_c|)``.

The paper's own form (Eq. 28-32), valid when the drive is at an interface DOF
(``a_r = -H_1^-1 H_2 a_z`` with ``H = M1 - S1 + S2``), is :func:`sine_test_eq32`.

Examples
--------
>>> import numpy as np, dynmass as dm
>>> ex = dm.examples
>>> res = dm.sine_test(ex.shaker_survey(), ex.spacecraft(), ex.TABLE_DOFS, ex.DRIVE, (13, 3),
...                    dm.SineProfile.from_g([5, 100], 1.0), np.geomspace(5, 100, 400),
...                    fixture=ex.survey_fixture())
>>> bool(np.allclose(np.abs(res.interface_accel[:, 2]), dm.G))
True
"""

from __future__ import annotations

import dataclasses
import warnings
from collections.abc import Mapping
from typing import Any

import numpy as np

from .._validate import as_freq, check_allocation
from ..frf import Accelerance, DynamicMass
from ..models.cantilever import CraigBampton
from ..models.modal import ModalModel
from ..models.rigid import RigidBody
from ..profile import SineProfile
from .capability import CapabilityWarning, ShakerRatings, _capability, resolve_ratings
from .control import ControlChannels, ControlValue
from .levels import _reference_level
from .notching import Limits, notch
from .results import SineTestResult
from .setup import MemoryEstimate, TestSetup, UnitDrive
from .sweep import swept_unit

__all__ = ["sine_test"]


def sine_test(
    shaker: ModalModel | Accelerance,
    specimen: CraigBampton | DynamicMass,
    interface: Any,
    drive: Any,
    control: Any,
    level: SineProfile,
    freq: Any,
    fixture: RigidBody | DynamicMass | None = None,
    strategy: str = "average",
    accelerometers: Any = None,
    limits: Mapping[Any, Any] | None = None,
    *,
    weights: Any = None,
    body: int | None = None,
    body_point: Any = None,
    interface_point: Any = (0.0, 0.0, 0.0),
    interface_normal: Any = (0.0, 0.0, 1.0),
    capability: Mapping[str, float | None] | ShakerRatings | None = None,
    plane_tol: float = 1e-6,
    sweep_rate: float | None = None,
) -> SineTestResult:
    """Virtual sine vibration test: specimen on a shaker known by its modal survey (Eq. 23-32).

    Parameters
    ----------
    shaker : ModalModel or Accelerance
        The shaker as surveyed -- with the fixture ``fixture`` mounted when given.  A
        modal model is evaluated at the DOFs the test needs; an accelerance must hold
        them among its outputs (interface, drive, body, control/limit DOFs on the shaker)
        and inputs (interface and drive) on the grid ``freq``.
    specimen : CraigBampton or DynamicMass
        The specimen seen from its interface (Eq. 24); with a Craig-Bampton model
        its recovery outputs are computed too.
    interface : sequence of DOF
        Shaker DOFs the specimen is attached to: the specimen's ``boundary[i]`` goes on
        ``interface[i]`` (by position, e.g. node 1 -> table node 13).
    drive : DOF
        Where the drive force acts: the armature coil (``(12, 3)`` in the example) or an
        interface DOF.
    control : DOF, sequence of DOF or None
        Control channel(s): interface DOFs, specimen recovery outputs or shaker DOFs.
        ``None`` when ``accelerometers`` are given (both may be combined).
    level : SineProfile
        Reference control level, units explicit: :meth:`SineProfile.from_g` or
        :meth:`SineProfile.from_ms2` (a bare number is refused: 1.0 meant as 1 g is 0.1 g).
    freq : array_like
        Frequency lines in Hz (> 0, increasing).
    fixture : RigidBody or DynamicMass, optional
        The survey fixture to remove (Eq. 25), on interface DOFs.
    strategy : {"average", "max", "min", "weighted", "vector"}
        How several control channels make the control value: mean, maximum or minimum
        of the amplitudes, weighted mean of the amplitudes (``weights``), or amplitude of
        the complex mean.
    accelerometers : sequence, optional
        Control accelerometers on the rigid interface plane: ``(position, direction)``
        or ``(position, direction, name)`` tuples, dicts, :class:`Accelerometer`, or an
        (n, 6) array.  Their signal is ``direction . (a + alpha x r)``.
    limits : dict, optional
        Notching limits, channel -> number, :class:`SineProfile` or (n_f,) array
        (amplitudes).  Channels: ``"Fx" "Fy" "Fz" "Mx" "My" "Mz"`` (interface load on
        the specimen: primary, force limiting) or a DOF label of a recovered output, an
        interface DOF or a shaker DOF (response limiting: secondary).

    Other Parameters
    ----------------
    weights : array_like, optional
        Channel weights for ``strategy="weighted"`` (control DOFs, then accelerometers).
    body : int, optional
        Shaker body node (its 6 DOFs in the shaker model): the table motion relative to
        the body is returned as ``armature_relative``.
    body_point : (3,) array, optional
        Position of the body node: its rigid motion is then transported to the interface
        point before subtracting (``a_rel = a_table - T a_body``); by default the DOFs are
        subtracted component by component (exact for the rotations, the paper's Fig. 3).
    interface_point, interface_normal : (3,) arrays
        Interface node and normal of the rigid interface plane (for the accelerometers).
    capability : dict or ShakerRatings, optional
        Shaker ratings, on top of those a :class:`~dynmass.vibtest.RatedShaker` carries
        (the built-in survey does; always checked): ``force`` (N), ``stroke`` (m, p-p
        ``2|a|/w^2``), ``velocity`` (m/s), ``acceleration`` (m/s^2), ``moment`` (N m,
        overturning); exceedances go to ``result.warnings`` and a :class:`CapabilityWarning`.
    plane_tol : float
        Distance in m an accelerometer may be off the interface plane.
    sweep_rate : float, optional
        Upward logarithmic sweep rate, oct/min: the responses are the swept ones
        (:func:`dynmass.vibtest.sweep.swept_unit`, Reed & Kabe closed form per fitted
        peak) instead of the steady state; notching acts on them.  Use a grid fine
        enough to resolve the peaks (several lines per half-power bandwidth).

    Returns
    -------
    SineTestResult
        Composed of the stages :class:`~dynmass.vibtest.TestSetup`,
        :class:`~dynmass.vibtest.ControlChannels` and :func:`~dynmass.vibtest.notch`.

    Examples
    --------
    >>> import numpy as np, dynmass as dm
    >>> ex = dm.examples
    >>> acc = [((0.5 * np.cos(t), 0.5 * np.sin(t), 0.0), (0, 0, 1)) for t in np.arange(8) * np.pi / 4]
    >>> one_g = dm.SineProfile.from_g([5, 100], 1.0)
    >>> res = dm.sine_test(ex.shaker_survey(), ex.spacecraft(), ex.TABLE_DOFS, ex.DRIVE, None, one_g,
    ...                    np.geomspace(5, 100, 200), fixture=ex.survey_fixture(), accelerometers=acc,
    ...                    limits={"My": 8e3}, body=ex.SHAKER_BODY)
    >>> bool(np.abs(res.force("My")).max() <= 8e3 * (1 + 1e-9))
    True
    """
    setup = TestSetup(shaker, specimen, interface, drive, fixture, body=body, body_point=body_point,
                      interface_point=interface_point)
    f = as_freq(freq, "freq", allow_zero=False)
    ctrl = ControlChannels.parse(setup, control, accelerometers, strategy, weights, interface_point=interface_point,
                                 interface_normal=interface_normal, plane_tol=plane_tol)
    lims = Limits.parse(setup, limits)
    ratings = resolve_ratings(shaker, capability)
    setup = setup.with_outputs([*ctrl.dofs, *lims.dofs])
    mem = setup.memory(f.size)  # unit-drive arrays + (one chunk of work, then their scaled copies in the result)
    check_allocation(_sine_peak(mem), f"freq: the sine test ({f.size} lines, {mem.describe()}; the result holds a "
                     "copy of the responses)", "evaluate fewer lines, fewer recovered outputs or a smaller interface")
    unit = setup.unit_drive(f)
    cv = ctrl.evaluate(unit)
    if sweep_rate is not None:
        unit = swept_unit(unit, cv, sweep_rate)
    ref = _reference_level(level, f)
    drive_full = (ref / cv.value) * cv.phase  # (n_f,) drive force at the full reference level
    lim_vals = lims.values(f)
    factor, limiting, notches = notch(lim_vals, lims.responses(unit) * drive_full[:, None], f, lims.names, lims.kinds)
    result = _assemble(unit, ctrl, cv, ref, drive_full * factor, factor, body, limit_names=tuple(lims.names),
                       limit_kinds=tuple(lims.kinds), limit_values=lim_vals, limiting=limiting, notches=notches,
                       ratings=ratings)
    result = dataclasses.replace(result, warnings=_capability(result, ratings))
    if result.warnings:
        warnings.warn("; ".join(result.warnings), CapabilityWarning, stacklevel=2)
    return result


def _sine_peak(mem: MemoryEstimate) -> int:
    """Peak bytes of :func:`sine_test`: the unit-drive responses, then one chunk of work or the result's copies."""
    return mem.outputs + max(mem.work, mem.outputs)


def _assemble(unit: UnitDrive, ctrl: ControlChannels, cv: ControlValue, ref: np.ndarray, dforce: np.ndarray,
              factor: np.ndarray, body: int | None, **limits: Any) -> SineTestResult:
    """The responses of the unit-drive solution scaled by the drive force ``dforce`` of each line.

    ``limits``: the notching outcome (``limit_names``, ``limit_kinds``, ``limit_values``,
    ``limiting``, ``notches``) and the ``ratings``.
    """
    d = dforce[:, None]
    return SineTestResult(
        freq=unit.freq, reference=ref, level=ref * factor, notch_factor=factor,
        control_accel=cv.channels * d, control_value=cv.value * np.abs(dforce), control_names=ctrl.names,
        strategy=ctrl.strategy, weights=ctrl.weights, interface=unit.interface, interface_accel=unit.interface_accel * d,
        interface_force=unit.interface_force * d, drive=unit.drive, drive_force=dforce,
        recovered=unit.recovered * d, recovered_labels=unit.recovered_labels,
        shaker_accel=unit.shaker_accel * d, shaker_labels=unit.shaker_labels, body=None if body is None else int(body),
        armature_relative=None if unit.armature_relative is None else unit.armature_relative * d,
        **limits,
    )
