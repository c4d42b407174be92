"""dynmass -- spacecraft structural dynamics built on the dynamic mass.

Newton's law in the frequency domain, ``F = M(w) a``, for substructures seen from
their interfaces; coupling and uncoupling by adding and subtracting dynamic masses;
and on that base the virtual sine test, flight forcing functions and the closed-loop
simulation of a shaker test.  Conventions: SI units, Hz at the API, ``exp(-i w t)``
Fourier transform, DOF labels ``(node, component 1..6)``, frequency-first arrays.

The names below are loaded on first use (PEP 562), so that ``import dynmass`` and the
command line's ``--help`` do not pay for the whole scientific stack.

>>> import dynmass as dm
>>> cb = dm.examples.spacecraft()
>>> S = cb.dynamic_mass([0.0, 10.0])
>>> bool(abs(S.data[0] - cb.mbb).max() < 1e-9)
True
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING, Any

from ._version import __version__
from .units import G

#: public name -> module that defines it (a module name alone: the name is that submodule)
_LAZY: dict[str, str] = {
    # submodules
    "errors": "dynmass.errors",
    "examples": "dynmass.examples",
    "forcelimit": "dynmass.forcelimit",
    "io": "dynmass.io",
    "studies": "dynmass.studies",
    "timedomain": "dynmass.timedomain",
    "vibtest": "dynmass.vibtest",
    "asd": "dynmass.asd",
    "psd": "dynmass.psd",
    "survey": "dynmass.survey",
    "flight": "dynmass.flight",
    "coupling": "dynmass.coupling",
    "models": "dynmass.models",
    "frf": "dynmass.frf",
    "profile": "dynmass.profile",
    "signal": "dynmass.signal",
    "sinetest": "dynmass.sinetest",
    "channels": "dynmass.channels",
    "report": "dynmass.report",
    "testing": "dynmass.testing",
    # DOF labels (``dm.dofs`` is the module ``dynmass.dofs``, callable as its function ``dofs``)
    "dofs": "dynmass.dofs",
    "as_dofs": "dynmass.dofs",
    "format_dof": "dynmass.dofs",
    # containers, models
    "Accelerance": "dynmass.frf",
    "DynamicMass": "dynmass.frf",
    "CraigBampton": "dynmass.models",
    "EffectiveMass": "dynmass.models",
    "FEModel": "dynmass.models",
    "ModalModel": "dynmass.models",
    "Recovery": "dynmass.models",
    "RigidBody": "dynmass.models",
    "Transmissibility": "dynmass.models",
    # coupling
    "CombinedModes": "dynmass.coupling",
    "ForceTransmissibility": "dynmass.coupling",
    "combine_modes": "dynmass.coupling",
    "couple": "dynmass.coupling",
    "interface_forces": "dynmass.coupling",
    "lmfbs": "dynmass.coupling",
    "uncouple": "dynmass.coupling",
    "SystemModes": "dynmass.models.assembly",
    "system_modes": "dynmass.models.assembly",
    # applications
    "ForceEstimate": "dynmass.flight",
    "PredictedResponse": "dynmass.flight",
    "identify_force": "dynmass.flight",
    "predict_response": "dynmass.flight",
    "SineProfile": "dynmass.profile",
    "inverse_spectrum": "dynmass.signal",
    "spectrum": "dynmass.signal",
    "srs": "dynmass.signal",
    "Accelerometer": "dynmass.sinetest",
    "CapabilityWarning": "dynmass.sinetest",
    "SineTestResult": "dynmass.sinetest",
    "sine_test": "dynmass.sinetest",
    "sine_test_eq32": "dynmass.sinetest",
    # random vibration
    "RandomProfile": "dynmass.asd",
    "standard_level": "dynmass.asd",
    "ResponsePSD": "dynmass.psd",
    "psd_response": "dynmass.psd",
    "RandomTestResult": "dynmass.vibtest",
    "force_limit_asd": "dynmass.vibtest",
    "random_test": "dynmass.vibtest",
    # coupled loads analysis and the equivalent sine (in dynmass.flight)
    "ModalSystem": "dynmass.flight",
    "ModalTimeResponse": "dynmass.flight",
    "modal_time_response": "dynmass.flight",
    "TimeEvent": "dynmass.flight",
    "FrequencyEvent": "dynmass.flight",
    "RecoverySet": "dynmass.flight",
    "coupled_loads": "dynmass.flight",
    "CLAResults": "dynmass.flight",
    "SetExtremes": "dynmass.flight",
    "EquivalentSine": "dynmass.flight",
    "equivalent_sine": "dynmass.flight",
    "sine_test_limits": "dynmass.flight",
    "k_factor": "dynmass.flight",
    # survey: FRF estimation, modal analysis, virtual point, correlation
    "MeasuredFRF": "dynmass.survey",
    "estimate_frf": "dynmass.survey",
    "ModeFit": "dynmass.survey",
    "fit_modes": "dynmass.survey",
    "AKERS_SILLS": "dynmass.survey",
    "PairingTable": "dynmass.survey",
    "cross_orthogonality": "dynmass.survey",
    "frac": "dynmass.survey",
    "mac": "dynmass.survey",
    "matrix_plot": "dynmass.survey",
    "pair_modes": "dynmass.survey",
    "virtual_point": "dynmass.survey",
    # test day (issue 18)
    "SineRun": "dynmass.vibtest.testday",
    "FullLevelPrediction": "dynmass.vibtest.testday",
    "LinearityCheck": "dynmass.vibtest.testday",
    "predict_full_level": "dynmass.vibtest.testday",
    "check_linearity": "dynmass.vibtest.testday",
    "swept_peak": "dynmass.vibtest.sweep",
    "write_testday_report": "dynmass.vibtest.testday_report",
    "keep_freed_memory": "dynmass._memory",
}

__all__ = ["G", "__version__", *_LAZY]


def __getattr__(name: str) -> Any:
    """Load a public name on first use and keep it in the module namespace."""
    target = _LAZY.get(name)
    if target is None:
        raise AttributeError(f"module 'dynmass' has no attribute {name!r}")
    module = importlib.import_module(target)
    value = module if target.rsplit(".", 1)[-1] == name else getattr(module, name)
    if name == "dofs":  # the module itself, callable as the function (see dynmass.dofs)
        value = module
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(_LAZY))


if TYPE_CHECKING:  # the static view of the same names (mypy, IDEs)
    from . import (
        asd,
        channels,
        coupling,
        errors,
        examples,
        flight,
        forcelimit,
        frf,
        io,
        models,
        profile,
        psd,
        report,
        signal,
        sinetest,
        studies,
        survey,
        testing,
        timedomain,
        vibtest,
    )
    from ._memory import keep_freed_memory
    from .asd import RandomProfile, standard_level
    from .coupling import CombinedModes, ForceTransmissibility, combine_modes, couple, interface_forces, lmfbs, uncouple
    from .dofs import as_dofs, dofs, format_dof
    from .flight import (
        CLAResults,
        EquivalentSine,
        ForceEstimate,
        FrequencyEvent,
        ModalSystem,
        ModalTimeResponse,
        PredictedResponse,
        RecoverySet,
        SetExtremes,
        TimeEvent,
        coupled_loads,
        equivalent_sine,
        identify_force,
        k_factor,
        modal_time_response,
        predict_response,
        sine_test_limits,
    )
    from .frf import Accelerance, DynamicMass
    from .models import CraigBampton, EffectiveMass, FEModel, ModalModel, Recovery, RigidBody, Transmissibility
    from .models.assembly import SystemModes, system_modes
    from .profile import SineProfile
    from .psd import ResponsePSD, psd_response
    from .signal import inverse_spectrum, spectrum, srs
    from .sinetest import Accelerometer, CapabilityWarning, SineTestResult, sine_test, sine_test_eq32
    from .survey import (
        AKERS_SILLS,
        MeasuredFRF,
        ModeFit,
        PairingTable,
        cross_orthogonality,
        estimate_frf,
        fit_modes,
        frac,
        mac,
        matrix_plot,
        pair_modes,
        virtual_point,
    )
    from .vibtest import RandomTestResult, force_limit_asd, random_test
    from .vibtest.sweep import swept_peak
    from .vibtest.testday import FullLevelPrediction, LinearityCheck, SineRun, check_linearity, predict_full_level
    from .vibtest.testday_report import write_testday_report
