"""The built-in closed-loop test set-up: example shaker electrics, plant and controller.

These functions build the example set-up of the closed-loop section (example shaker +
Mariner-like spacecraft, 4 control accelerometers, a 1 g sweep) from the built-in
models of :mod:`~dynmass.examples.shaker` and :mod:`~dynmass.examples.spacecraft`.
They live in the examples layer: :mod:`dynmass.timedomain` holds the physics and
re-exports these names by name (``td.example_setup`` etc., loaded on first use), so
importing the application imports no example.

Examples
--------
>>> from dynmass.examples.setups import example_setup
>>> plant, shaker, ctrl = example_setup(f_start=20.0, f_end=21.0, rate=4.0, n_modes=12, limits=False)
>>> ctrl.control, shaker.amplifier.mode
(('C1', 'C2', 'C3', 'C4'), 'voltage')
"""

from __future__ import annotations

import numpy as np

from .. import coupling
from ..errors import InputTypeError
from ..timedomain.control_options import LoopOptions
from ..timedomain.controller import Limit, SineController, SineSweep
from ..timedomain.plant import Plant, fe_system_modes, table_accelerometers
from ..timedomain.shaker import Amplifier, Shaker
from ..units import G
from .shaker import DRIVE, SHAKER_BODY, SHAKER_TABLE, TABLE_DOFS, shaker_fe, shaker_survey, survey_fixture
from .spacecraft import SPACECRAFT_OUTPUTS, TANK_FUEL, TANK_OX, spacecraft, spacecraft_fe

__all__ = ["example_plant", "example_setup", "example_shaker"]


def example_shaker(mode: str = "voltage") -> Shaker:
    """Electrics of the example shaker (160 kN rated, :data:`dynmass.examples.RATED_FORCE`).

    ``Bl = 100 N/A`` (1600 A at the rated force), ``R = 0.03 ohm``, ``L = 80 uH``
    (electrical pole at 60 Hz), amplifier 25 V/V with 250 V / 2000 A limits (voltage
    mode) or 200 A/V (current mode).
    """
    if mode == "voltage":
        amp = Amplifier("voltage", gain=25.0, voltage_limit=250.0, current_limit=2000.0)
    elif mode == "current":
        amp = Amplifier("current", gain=200.0, voltage_limit=250.0, current_limit=2000.0)
    else:
        raise InputTypeError(f"mode: expected 'voltage' or 'current', got {mode!r}")
    return Shaker(100.0, 0.03, 8.0e-5, amp)


def example_plant(
    n_modes: int | None = 30, band: tuple[float, float] | None = None, method: str = "auto",
    radius: float = 0.5, n_accelerometers: int = 4,
) -> Plant:
    """The built-in test set-up: example shaker + Mariner-like spacecraft, as a plant.

    System modes from :func:`dynmass.combine_modes` (survey of the shaker with the 500
    kg fixture, fixture removed, spacecraft Craig-Bampton model on the table) when it
    is available (``method="auto"`` or ``"combine"``), else from the monolithic FE model
    ``shaker_fe().join(spacecraft_fe(), {1: 13})`` (``method="fe"``; the specimen's
    coordinates are rebuilt by :func:`~dynmass.timedomain.interface_load_rows`).

    Outputs: table DOFs (node 13), coil and body vertical, tank and bus-top
    translations, ``n_accelerometers`` vertical control accelerometers ``C1..`` on a
    circle of ``radius`` on the table, the interface loads ``Fx .. Mz``, coil velocity
    and stroke.
    """
    ang = 2 * np.pi * np.arange(n_accelerometers) / max(n_accelerometers, 1)
    acc = table_accelerometers(SHAKER_TABLE, np.c_[radius * np.cos(ang), radius * np.sin(ang), np.zeros_like(ang)])
    outputs = [*TABLE_DOFS, DRIVE, (SHAKER_BODY, 3), *SPACECRAFT_OUTPUTS]
    cb = spacecraft()
    if method not in ("auto", "combine", "fe"):
        raise InputTypeError(f"method: expected 'auto', 'combine' or 'fe', got {method!r}")
    combine = getattr(coupling, "combine_modes", None)
    if method == "combine" or (method == "auto" and combine is not None):
        if combine is None:  # pragma: no cover - only before dm.combine_modes exists
            raise InputTypeError("method: dm.combine_modes is not available")
        model = combine(shaker_survey(), cb, TABLE_DOFS, fixture=survey_fixture())
        return Plant(model, DRIVE, outputs, channels=acc, band=band, n_modes=n_modes)
    fe = shaker_fe().join(spacecraft_fe(), {1: 13})
    return Plant(fe_system_modes(fe), DRIVE, outputs, channels=acc, specimen=cb, interface=TABLE_DOFS,
                 band=band, n_modes=n_modes)


def example_setup(
    f_start: float = 5.0, f_end: float = 100.0, rate: float = 2.0, level_g: float = 1.0, n_modes: int = 30,
    mode: str = "voltage", limits: bool = True,
) -> tuple[Plant, Shaker, SineController]:
    """The built-in closed-loop test: example shaker + spacecraft, 4 control accelerometers, 1 g sweep.

    Control: average of ``C1..C4`` (vertical, on the table at r = 0.5 m), tracking
    filter over one cycle, compression 0.03 per 10 ms update, delay one block.  Limits
    (``limits=True``): overturning moment ``My`` at 8 kN m and the oxidiser-tank
    vertical acceleration at 3 g (notching); monitors: ``Fz`` and both tanks' vertical
    accelerations.
    """
    plant = example_plant(n_modes=n_modes)
    shaker = example_shaker(mode)
    lim: list[Limit] = []
    if limits:
        lim = [Limit("My", 8.0e3), Limit((TANK_OX, 3), 3.0 * G)]
    ctrl = SineController(
        SineSweep(f_start, f_end, rate), level_g * G, ["C1", "C2", "C3", "C4"], limits=lim,
        monitor=["Fz", (TANK_OX, 3), (TANK_FUEL, 3)], loop=LoopOptions(compression=0.03, update=0.01, delay=1),
    )
    return plant, shaker, ctrl
