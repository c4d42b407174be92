"""The built-in study cases (moved from ``studies.py``): each registers itself with the
study engine under the name a study file uses (``case = "sine_test"``).

* :func:`sine_test_case` -- the virtual sine test of the example Mariner-like spacecraft
  on the example shaker (paper Eq. 23-32), damping and frequencies scaled per mode or
  per group (:func:`scaled_spacecraft`), reduced by :func:`sine_metrics`;
* :func:`closed_loop_case` -- one closed-loop simulation of the sine test;
* :func:`sdof_case` -- a single-mode base-driven oscillator with a closed-form answer.
"""

from __future__ import annotations

import functools
from collections.abc import Sequence
from typing import Any

import numpy as np

from ..studies.engine import _register_builtin
from ..studies.helpers import dof_coords, per_mode_values
from ..studies.parameters import StudyError

__all__ = ["closed_loop_case", "scaled_spacecraft", "sdof_case", "sine_metrics", "sine_test_case"]


# ============================================================================ built-in cases
@functools.lru_cache(maxsize=4)
def _sine_models(n_modes: int | None) -> tuple[Any, Any, Any]:
    """Shaker survey, survey fixture and spacecraft CB of the examples (built once per process)."""
    from .. import examples

    survey = examples.shaker_survey()
    fixture = examples.survey_fixture()
    cb = examples.spacecraft(n_modes=n_modes)
    return survey, fixture, cb


def scaled_spacecraft(damping_scale: Any = 1.0, freq_shift: Any = 0.0, bands: Sequence[float] | None = None,
                      n_modes: int | None = None) -> Any:
    """The example spacecraft Craig-Bampton model with scaled modal damping and frequencies.

    ``zeta_n -> damping_scale_n zeta_n`` and ``f_n -> (1 + freq_shift_n) f_n``, each
    given as a scalar, per band of ``bands`` (Hz edges) or per mode
    (:func:`per_mode_values`); the mass matrices (``M_RR``, ``M_ER``) and the recovery
    are kept, so the rigid-body and effective masses do not change (Eq. 6-12).
    """
    from ..models.cantilever import CraigBampton

    _, _, cb = _sine_models(n_modes)
    ds_ = per_mode_values(damping_scale, cb.freq, bands, "damping_scale")
    fs = per_mode_values(freq_shift, cb.freq, bands, "freq_shift")
    if np.any(ds_ < 0):
        raise StudyError(f"damping_scale: must be >= 0, got {ds_.min():g}")
    if np.any(fs <= -1):
        raise StudyError(f"freq_shift: must be > -1 (a relative shift), got {fs.min():g}")
    return CraigBampton(cb.mbb, cb.mbq, cb.freq * (1.0 + fs), cb.zeta * ds_, cb.gen_mass, cb.boundary, cb.recovery, cb.kbb)


def sine_test_case(
    damping_scale: Any = 1.0,
    freq_shift: Any = 0.0,
    level: float = 9.80665,
    fmin: float = 5.0,
    fmax: float = 100.0,
    n_freq: int = 400,
    bands: Sequence[float] | None = None,
    n_modes: int | None = None,
    drive: str = "coil",
    strategy: str = "average",
    moment_limit: float | None = None,
    spectra: bool = False,
) -> dict[str, Any]:
    """One virtual sine test (paper Eq. 23-32) of the example spacecraft on the example shaker.

    The shaker is its modal survey with the 500 kg fixture (``dm.examples``); the
    fixture is removed and the spacecraft Craig-Bampton model -- damping scaled by
    ``damping_scale`` and frequencies shifted by ``freq_shift`` (relative, per mode or
    per band, see :func:`scaled_spacecraft`) -- attached at the table; the controller
    holds the vertical table acceleration at ``level`` (m/s^2, so ``1 * dm.G`` is
    1 g) from ``fmin`` to ``fmax`` Hz on ``n_freq`` log-spaced lines.

    Parameters
    ----------
    drive : {"coil", "interface"}
        Drive at the armature coil ``dm.examples.DRIVE`` or at the interface.
    moment_limit : float, optional
        Overturning-moment limit (N m) on channels ``Mx`` and ``My``; the
        controller notches the level there.
    spectra : bool
        Also return the bending moment against frequency (an array metric with a
        ``freq`` coordinate, for envelopes).

    Returns
    -------
    dict
        ``max_interface_moment`` (N m, max over lines of ``|Mx|``, ``|My|``),
        ``freq_max_moment`` (Hz), ``max_axial_force`` (N, ``|Fz|``),
        ``max_drive_force`` (N), ``drive_margin`` (rated force / max drive force),
        ``max_tank_accel`` (m/s^2, recovered tank translations), ``notch_depth_db``
        (dB >= 0: depth of the deepest notch, ``-20 log10`` of the lowest achieved /
        reference level), ``n_notches``, ``abort`` (the drive force exceeds the
        shaker rating ``dm.examples.RATED_FORCE``), ``peak_accel`` (m/s^2 per
        recovered output, integer coordinates ``output_node``/``output_component``),
        and with ``spectra`` ``moment_spectrum`` (N m against ``freq``).
    """
    from .. import examples
    from ..profile import SineProfile
    from ..sinetest import sine_test

    survey, fixture, _ = _sine_models(n_modes)
    cb = scaled_spacecraft(damping_scale, freq_shift, bands, n_modes)
    if drive not in ("coil", "interface"):
        raise StudyError(f"drive: expected 'coil' or 'interface', got {drive!r}")
    if not (0 < float(fmin) < float(fmax)):
        raise StudyError(f"fmin, fmax: expected 0 < fmin < fmax, got {fmin}, {fmax}")
    f = np.geomspace(float(fmin), float(fmax), int(n_freq))
    drv = examples.DRIVE if drive == "coil" else (examples.SHAKER_TABLE, 3)
    limits = None if moment_limit is None else {"Mx": float(moment_limit), "My": float(moment_limit)}
    ref = SineProfile.from_ms2([f[0], f[-1]], float(level))  # the case's level is in m/s^2 (see above)
    res = sine_test(survey, cb, examples.TABLE_DOFS, drv, (examples.SHAKER_TABLE, 3), ref, f,
                    fixture=fixture, strategy=strategy, limits=limits)
    return sine_metrics(res, spectra=spectra)


def sine_metrics(res: Any, spectra: bool = False) -> dict[str, Any]:
    """Reduce a :func:`dynmass.sine_test` result to the named metrics of :func:`sine_test_case`.

    Works for any 6-DOF interface test whose specimen has recovery outputs (tank
    metrics use the example's tank nodes when present, NaN otherwise).
    """
    import xarray as xr

    from .. import examples

    f = np.asarray(res.freq)
    fi = np.abs(np.asarray(res.interface_force))
    names = list(res.force_names)
    mcols = [names.index(c) for c in ("Mx", "My") if c in names]
    mom = fi[:, mcols].max(axis=1) if mcols else np.zeros(f.size)
    k = int(np.argmax(mom))
    fz = fi[:, names.index("Fz")] if "Fz" in names else fi.max(axis=1)
    drive_f = np.abs(np.asarray(res.drive_force))
    rec = np.abs(np.asarray(res.recovered))
    labels = list(res.recovered_labels)
    tanks = [j for j, d in enumerate(labels) if d[0] in (examples.TANK_OX, examples.TANK_FUEL)]
    factor = float(np.min(np.asarray(res.notch_factor)))
    out: dict[str, Any] = {
        "max_interface_moment": float(mom[k]),
        "freq_max_moment": float(f[k]),
        "max_axial_force": float(fz.max()),
        "max_drive_force": float(drive_f.max()),
        "drive_margin": float(examples.RATED_FORCE / max(float(drive_f.max()), np.finfo(float).tiny)),
        "max_tank_accel": float(rec[:, tanks].max()) if tanks else float("nan"),
        "notch_depth_db": max(0.0, float(-20 * np.log10(max(factor, np.finfo(float).tiny)))),
        "n_notches": len(res.notches),
        "abort": bool(drive_f.max() > examples.RATED_FORCE),
        "peak_accel": xr.DataArray(rec.max(axis=0) if rec.size else np.zeros(len(labels)), dims=("output",),
                                   coords=dof_coords(labels, "output")),
    }
    if spectra:
        out["moment_spectrum"] = xr.DataArray(mom, dims=("freq",), coords={"freq": f})
    return out


def sdof_case(freq: float = 10.0, zeta: float = 0.05, mass: float = 100.0, level: float = 1.0,
              fmin: float = 1.0, fmax: float = 100.0, n_freq: int = 2000) -> dict[str, float | complex]:
    """A single-mode specimen driven at its base (Craig-Bampton, Eq. 6-12): a check case.

    ``freq`` (Hz), ``zeta``, ``mass`` (kg, all of it modal), base acceleration
    ``level`` (m/s^2) on ``n_freq`` log-spaced lines.  With all the mass modal, the
    transmissibility is ``S / m = (1 + 2 i zeta r) / (1 - r^2 + 2 i zeta r)``
    (``r = f / freq``), whose peak lies at ``r^2 = (sqrt(1 + 8 zeta^2) - 1) / (4 zeta^2)``.

    Returns ``peak_transmissibility``, ``peak_freq`` (Hz), ``peak_force`` (N, base
    reaction) and the complex ``force_at_fn`` (N, reaction phasor at ``freq``).
    """
    from ..models.cantilever import CraigBampton

    cb = CraigBampton([[mass]], [[np.sqrt(mass)]], [freq], zeta, boundary=[(1, 3)])
    f = np.geomspace(fmin, fmax, int(n_freq))
    s = cb.dynamic_mass(f).data[:, 0, 0]
    t = s / mass  # mass-point transmissibility = S / m for a single mode with all the mass modal
    k = int(np.argmax(np.abs(t)))
    return {
        "peak_transmissibility": float(np.abs(t[k])),
        "peak_freq": float(f[k]),
        "peak_force": float(np.abs(s[k]) * level),
        "force_at_fn": complex(cb.dynamic_mass([freq]).data[0, 0, 0] * level),
    }


@functools.lru_cache(maxsize=4)
def _closed_loop_setup(f_start: float, f_end: float, n_modes: int, limits: bool) -> tuple[Any, Any, Any]:
    from .setups import example_setup

    return example_setup(f_start=f_start, f_end=f_end, rate=4.0, level_g=1.0, n_modes=n_modes, limits=limits)


def closed_loop_case(
    damping_scale: float = 1.0,
    sweep_rate: float = 4.0,
    compression: float = 0.03,
    max_rate: float | None = None,
    level: float = 9.80665,
    nl_freq_shift: float = 0.0,
    nl_damping_factor: float = 0.0,
    nl_mode_near: float | None = None,
    f_start: float = 20.0,
    f_end: float = 24.0,
    n_modes: int = 12,
    fs: float = 2000.0,
    limits: bool = True,
) -> dict[str, Any]:
    """One closed-loop simulation of the sine test (the paper's parametric study).

    The built-in set-up of :func:`dynmass.examples.setups.example_setup` (example shaker
    electrics and spacecraft in ``n_modes`` system modes, four control
    accelerometers, moment and tank notching when ``limits``) swept from ``f_start``
    to ``f_end`` Hz at ``sweep_rate`` oct/min and ``level`` m/s^2, with every modal
    damping scaled by ``damping_scale``, the controller's ``compression`` per update
    and ``max_rate`` (dB/s, ``None`` = the base setting), and optionally a nonlinear
    mode (:class:`dynmass.timedomain.NonlinearMode`) -- the plant mode nearest
    ``nl_mode_near`` Hz (default mid-sweep) with frequency shift ``nl_freq_shift`` and
    damping factor ``nl_damping_factor`` at an oxidiser-tank vertical acceleration of
    ``level``.

    Returns the simulation metrics (``max_overshoot_db``, ``max_undershoot_db``,
    ``rms_error_db``, ``max_rate_db_s``, ``max_limit_db``, ``max_notch_db``,
    ``aborted``, ...; :class:`dynmass.timedomain.TimeResult`) and ``abort`` (bool).
    """
    from .. import examples
    from ..timedomain import Case, NonlinearMode, simulate

    plant, shaker, ctrl = _closed_loop_setup(float(f_start), float(f_end), int(n_modes), bool(limits))
    nonlinear = None
    if nl_freq_shift or nl_damping_factor:
        near = 0.5 * (float(f_start) + float(f_end)) if nl_mode_near is None else float(nl_mode_near)
        nonlinear = (NonlinearMode(plant.mode_near(near), ref=float(level), freq_shift=float(nl_freq_shift),
                                   damping_factor=float(nl_damping_factor), channel=(examples.TANK_OX, 3)),)
    case = Case(damping=float(damping_scale), rate=float(sweep_rate), compression=float(compression),
                max_rate=None if max_rate is None else float(max_rate), nonlinear=nonlinear)
    p, c = case.apply(plant, ctrl.replace(reference=float(level)))
    res = simulate(p, shaker, c, float(fs), progress=False, record=[c.control[0]], decimate=1000)
    out: dict[str, Any] = {k: float(v) for k, v in res.metrics.items() if k != "realtime_ratio"}
    out["abort"] = bool(res.metrics.get("aborted", 0.0))
    return out


#: built-in case functions, by the name a study file uses


#: built-in case functions, by the name a study file uses (``dm.studies.CASES``)
_register_builtin("sine_test", sine_test_case)
_register_builtin("closed_loop", closed_loop_case)
_register_builtin("sdof", sdof_case)
