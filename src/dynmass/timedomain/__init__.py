"""Closed-loop simulation of a sine vibration test: shaker electrics, controller, structure.

The paper's last section simulated "the dynamic characteristics of the propulsion
subsystem, the vibration exciter, and amplifier electrical characteristics" on an analog
computer with the actual sweep oscillator and servo-control in the loop.  This package is
its digital, faster-than-real-time counterpart:

* :mod:`~dynmass.timedomain.plant` -- the coupled test set-up in system modes
  (:func:`dynmass.combine_modes`), with outputs for control accelerometers, interface
  loads, recovered responses and the coil velocity;
* :mod:`~dynmass.timedomain.shaker` -- power amplifier and moving coil
  (``L di/dt + R i + Bl v = G u``, ``F = Bl i``);
* :mod:`~dynmass.timedomain.controller` -- sweep oscillator, amplitude estimation,
  multi-channel strategy, compression, notching, alarm / abort;
* :mod:`~dynmass.timedomain.simulate` -- exact block-by-block simulation and its result;
* :mod:`~dynmass.timedomain.parametric` -- the paper's parametric study (damping,
  sweep rate, compressor speed, nonlinear modes).

Examples
--------
>>> from dynmass import timedomain as td
>>> from dynmass.examples.setups import example_setup
>>> plant, shaker, ctrl = example_setup(f_start=20.0, f_end=21.0, rate=4.0, n_modes=12, limits=False)
>>> res = td.simulate(plant, shaker, ctrl, fs=2000.0, progress=False, record=["C1"])
>>> res.status
'completed'
"""

from .._lazyload import lazy_package
from .control_options import AlarmOptions, DriveOptions, EstimatorOptions, LoopOptions
from .controller import (
    ESTIMATORS,
    STRATEGIES,
    AmplitudeEstimator,
    DriveBlock,
    Limit,
    SineController,
    SineDwell,
    SineSweep,
    stability_limit,
)
from .parametric import Case, StudyResult, grid, run_cases
from .plant import (
    FORCE_CHANNELS,
    NonlinearMode,
    Plant,
    channel_name,
    fe_system_modes,
    interface_load_rows,
    table_accelerometers,
)
from .shaker import ELECTRICAL_CHANNELS, Amplifier, Shaker, StateSpace, coupled_state_space
from .simulate import Rig, TimeResult, simulate, single_blas_thread

__all__ = [
    "AlarmOptions",
    "DriveOptions",
    "ELECTRICAL_CHANNELS",
    "EstimatorOptions",
    "LoopOptions",
    "ESTIMATORS",
    "FORCE_CHANNELS",
    "STRATEGIES",
    "Amplifier",
    "AmplitudeEstimator",
    "Case",
    "DriveBlock",
    "Limit",
    "NonlinearMode",
    "Plant",
    "Rig",
    "Shaker",
    "SineController",
    "SineDwell",
    "SineSweep",
    "StateSpace",
    "StudyResult",
    "TimeResult",
    "channel_name",
    "coupled_state_space",
    "fe_system_modes",
    "grid",
    "interface_load_rows",
    "run_cases",
    "simulate",
    "single_blas_thread",
    "stability_limit",
    "table_accelerometers",
]

from .realtime import ControllerResult, HilController, HilResult, HilServer, pretest_gain

__all__ += ["ControllerResult", "HilController", "HilResult", "HilServer", "pretest_gain"]

#: the example set-up, moved to the examples layer (:mod:`dynmass.examples.setups`) and kept
#: here by name for old code; loaded on first use, so importing timedomain imports no example
_MOVED = {
    "example_plant": "dynmass.examples.setups",
    "example_setup": "dynmass.examples.setups",
    "example_shaker": "dynmass.examples.setups",
}
__getattr__, __dir__ = lazy_package(__name__, globals(), _MOVED, ())
