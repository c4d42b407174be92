"""Shaker electrics: power amplifier and moving coil, coupled into the modal plant.

The coil of an electrodynamic shaker obeys (SPEC section 2, closed loop)::

    L di/dt + R i + Bl v = e,        F = Bl i  at the drive DOF,

with ``v = b^T eta'`` the coil velocity (relative to the magnet when the plant has a
reaction DOF) and ``e`` the amplifier output.  The amplifier is

* voltage mode: ``e = clip(G u, +-V_max)``; the coil current is a state of the coupled
  system (back-EMF ``Bl v`` feeds the structure's velocity back into the electrics);
* current mode: ``i = clip(G u, +-I_max)`` (an ideal current source: the coil
  inductance and back-EMF only set the voltage the amplifier must deliver,
  ``e = R i + L di/dt + Bl v``).

With the plant's modal equations ``mu eta'' + B eta' + Gamma eta = b F`` the coupled
system is linear, ``x' = A x + B_u w`` with ``x = [eta; eta'; i]`` (voltage mode,
``w = e``) or ``x = [eta; eta']`` (current mode, ``w = i``); :func:`coupled_state_space`
returns it with every output.  The amplifier's clipping of the command is a static
nonlinearity on a known input and is applied exactly; a limit on a *state-dependent*
quantity (the current in voltage mode, the voltage in current mode) is applied per
control block by :class:`~dynmass.timedomain.simulate.Rig` (see its notes).
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np

from .._lazyload import moved_names
from .._validate import as_freq, solve_lines
from ..errors import InputTypeError, PhysicsError
from .plant import Label, Plant, find_label, label_list

__all__ = ["Amplifier", "Shaker", "StateSpace", "coupled_state_space", "ELECTRICAL_CHANNELS"]

#: outputs added by the electrics: coil current (A), amplifier output voltage (V), drive force (N)
ELECTRICAL_CHANNELS = ("current", "voltage", "force")


def _positive(x: Any, name: str, allow_zero: bool = False, allow_none: bool = False) -> float | None:
    if x is None and allow_none:
        return None
    try:
        v = float(x)
    except (TypeError, ValueError):
        raise InputTypeError(f"{name}: expected a number, got {x!r}") from None
    if not np.isfinite(v) or v < 0 or (v == 0 and not allow_zero):
        raise PhysicsError(f"{name}: expected a finite value {'>= 0' if allow_zero else '> 0'}, got {v:g}")
    return v


@dataclass(frozen=True)
class Amplifier:
    """Power amplifier of the shaker.

    Parameters
    ----------
    mode : {"voltage", "current"}
        Output quantity controlled by the amplifier.
    gain : float
        ``G``: V/V (voltage mode) or A/V (current mode) from the controller drive ``u``.
    voltage_limit, current_limit : float, optional
        Output limits (amplitudes, V and A).  The one on the controlled quantity clips
        the output; the other acts as a per-block gain reduction (a protection limiter).

    Examples
    --------
    >>> Amplifier("current", gain=200.0, current_limit=2000.0).mode
    'current'
    """

    mode: str = "voltage"
    gain: float = 25.0
    voltage_limit: float | None = None
    current_limit: float | None = None

    def __post_init__(self) -> None:
        if self.mode not in ("voltage", "current"):
            raise InputTypeError(f"mode: expected 'voltage' or 'current', got {self.mode!r}")
        _positive(self.gain, "gain")
        _positive(self.voltage_limit, "voltage_limit", allow_none=True)
        _positive(self.current_limit, "current_limit", allow_none=True)


@dataclass(frozen=True)
class Shaker:
    """Moving-coil shaker electrics: force factor, coil resistance and inductance, amplifier.

    Parameters
    ----------
    bl : float
        Force factor ``Bl`` in N/A (= V s/m).
    resistance : float
        Coil resistance ``R`` in ohm (> 0).
    inductance : float
        Coil inductance ``L`` in H (>= 0; 0 makes the coil purely resistive).
    amplifier : Amplifier

    Notes
    -----
    ``L di/dt + R i + Bl v = G u`` and ``F = Bl i`` (SPEC section 2).  The electrical
    pole is at ``R / (2 pi L)`` Hz; the back-EMF adds the electrical damping
    ``Bl^2 / R`` to the drive point in voltage mode.

    Examples
    --------
    >>> from dynmass.examples.setups import example_shaker
    >>> s = example_shaker()
    >>> round(s.bl * s.amplifier.gain * 10.0 / s.resistance / 1e3)   # kN at 10 V, blocked coil
    833
    """

    bl: float = 100.0
    resistance: float = 0.03
    inductance: float = 8.0e-5
    amplifier: Amplifier = field(default_factory=Amplifier)

    def __post_init__(self) -> None:
        _positive(self.bl, "bl")
        _positive(self.resistance, "resistance")
        _positive(self.inductance, "inductance", allow_zero=True)
        if not isinstance(self.amplifier, Amplifier):
            raise InputTypeError(f"amplifier: expected a dm.timedomain.Amplifier, got {type(self.amplifier).__name__}")

    def replace(self, **changes: Any) -> Shaker:
        """A copy with some parameters changed (``amplifier=`` or the coil's)."""
        return replace(self, **changes)

    @property
    def electrical_pole(self) -> float:
        """``R / (2 pi L)`` in Hz (inf for a resistive coil)."""
        return np.inf if self.inductance == 0 else self.resistance / (2 * np.pi * self.inductance)


@dataclass
class StateSpace:
    """Continuous coupled system ``x' = A x + B w``, ``y = C x + D w + E w'``.

    ``w`` is the amplifier output (voltage, or current in current mode), or the drive
    force when there is no shaker.  ``E`` is the ``L di/dt`` term of the voltage in
    current mode (zero otherwise).  ``input_gain`` is ``G`` (``w = G u`` before any
    limit), ``labels`` the output labels (plant outputs, then :data:`ELECTRICAL_CHANNELS`
    when a shaker is present), ``n_modes`` the modal part of the state.
    """

    A: np.ndarray
    B: np.ndarray
    C: np.ndarray
    D: np.ndarray
    E: np.ndarray
    labels: tuple[Label, ...]
    input: str
    input_gain: float
    n_modes: int

    @property
    def n_states(self) -> int:
        return int(self.A.shape[0])

    def index(self, label: Any) -> int:
        return find_label(self.labels, label, "label", "the coupled system")

    def frequency_response(self, freq: Any, outputs: Any = None, per_command: bool = True) -> np.ndarray:
        """``C (i w I - A)^-1 B + D + i w E`` (n_f, n_out), per unit controller drive ``u``
        (``per_command=True``: times ``input_gain``) or per unit ``w``.
        """
        f = as_freq(freq)
        idx = (np.arange(len(self.labels)) if outputs is None
               else np.array([self.index(o) for o in label_list(outputs, "outputs")]))
        w = 2 * np.pi * f
        z = 1j * w[:, None, None] * np.eye(self.n_states)[None] - self.A[None]
        x = solve_lines(z, np.broadcast_to(self.B.astype(complex)[:, None], (f.size, self.n_states, 1)), f,
                        "i w I - A")[..., 0]
        h = x @ self.C[idx].T + self.D[idx][None, :] + (1j * w)[:, None] * self.E[idx][None, :]
        return h * (self.input_gain if per_command else 1.0)


def coupled_state_space(
    plant: Plant, shaker: Shaker | None = None, gamma: np.ndarray | None = None, damping: np.ndarray | None = None
) -> StateSpace:
    """The plant with the shaker electrics as one linear state-space system.

    Parameters
    ----------
    plant : Plant
    shaker : Shaker, optional
        ``None``: the input is the drive force itself (N), no electrical outputs.
    gamma, damping : arrays, optional
        Modal stiffnesses (N,) and damping matrix (N, N) replacing the plant's (used for
        amplitude-dependent modes).

    Notes
    -----
    Voltage mode, ``x = [eta; eta'; i]``, ``w = e``::

        A = [[0,        I,                    0              ],
             [-mu^-1 G, -mu^-1 B,             mu^-1 b Bl     ],
             [0,        -(Bl/L) b^T,          -R/L           ]],   B = [0; 0; 1/L]

    With ``L = 0`` the current is eliminated: ``i = (e - Bl b^T eta') / R``.  Current
    mode, ``x = [eta; eta']``, ``w = i``: ``B = [0; mu^-1 b Bl]``.  Force input (no
    shaker): ``B = [0; mu^-1 b]``.

    Examples
    --------
    >>> import dynmass as dm
    >>> mm = dm.ModalModel([[1.0]], [0.0], 0.0, gen_mass=10.0, dofs=[(1, 3)])
    >>> from dynmass.examples.setups import example_shaker
    >>> ss = coupled_state_space(Plant(mm, (1, 3)), example_shaker("current"))
    >>> ss.A.shape, ss.labels[-3:]
    ((2, 2), ('current', 'voltage', 'force'))
    """
    if not isinstance(plant, Plant):
        raise InputTypeError(f"plant: expected a dm.timedomain.Plant, got {type(plant).__name__}")
    if shaker is not None and not isinstance(shaker, Shaker):
        raise InputTypeError(f"shaker: expected a dm.timedomain.Shaker or None, got {type(shaker).__name__}")
    n = plant.n_modes
    g = plant.gamma if gamma is None else np.asarray(gamma, float)
    bm = plant.damping if damping is None else np.asarray(damping, float)
    minv = 1.0 / plant.mu
    cq, cv, df = plant.output_matrices(g, bm)  # y = cq eta + cv eta' + df F
    b = plant.b
    n_out = len(plant.labels)
    a_mech = np.zeros((2 * n, 2 * n))
    a_mech[:n, n:] = np.eye(n)
    a_mech[n:, :n] = -minv[:, None] * g[None, :] * np.eye(n)
    a_mech[n:, n:] = -minv[:, None] * bm
    fcol = np.r_[np.zeros(n), minv * b]  # d/dt of the state per unit force
    c_mech = np.hstack([cq, cv])
    if shaker is None:
        return StateSpace(a_mech, fcol, c_mech, df, np.zeros(n_out), tuple(plant.labels), "force", 1.0, n)
    bl, r, ind = shaker.bl, shaker.resistance, shaker.inductance
    amp = shaker.amplifier
    labels = tuple(plant.labels) + ELECTRICAL_CHANNELS
    vrow = np.r_[np.zeros(n), b]  # coil velocity b^T eta'
    if amp.mode == "current":
        # w = i; F = Bl i; voltage = R i + Bl v + L di/dt
        c = np.vstack([c_mech, np.zeros(2 * n), bl * vrow, np.zeros(2 * n)])
        d = np.r_[bl * df, 1.0, r, bl]
        e = np.zeros(n_out + 3)
        e[n_out + 1] = ind
        return StateSpace(a_mech, bl * fcol, c, d, e, labels, "current", amp.gain, n)
    if ind > 0:
        a = np.zeros((2 * n + 1, 2 * n + 1))
        a[: 2 * n, : 2 * n] = a_mech
        a[: 2 * n, -1] = bl * fcol
        a[-1, : 2 * n] = -(bl / ind) * vrow
        a[-1, -1] = -r / ind
        bu = np.r_[np.zeros(2 * n), 1.0 / ind]
        cur = np.r_[np.zeros(2 * n), 1.0]
        c = np.vstack([np.hstack([c_mech, (bl * df)[:, None]]), cur, np.zeros(2 * n + 1), bl * cur])
        d = np.r_[np.zeros(n_out), 0.0, 1.0, 0.0]
        return StateSpace(a, bu, c, d, np.zeros(n_out + 3), labels, "voltage", amp.gain, n)
    # resistive coil: i = (e - Bl v) / R
    a = a_mech - (bl * bl / r) * np.outer(fcol, vrow)
    bu = (bl / r) * fcol
    cur_c, cur_d = -(bl / r) * vrow, 1.0 / r
    c = np.vstack([c_mech + np.outer(bl * df, cur_c), cur_c, np.zeros(2 * n), bl * cur_c])
    d = np.r_[bl * df * cur_d, cur_d, 1.0, bl * cur_d]
    return StateSpace(a, bu, c, d, np.zeros(n_out + 3), labels, "voltage", amp.gain, n)


#: ``example_shaker`` moved to the examples layer (:mod:`dynmass.examples.setups`): found there, with a warning
__getattr__ = moved_names(__name__, {"example_shaker": "dynmass.examples.setups"})
