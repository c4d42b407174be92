"""The coupled test set-up as a modal state-space plant (closed-loop section of the paper).

The structure is known by its system modes ``eta`` (from :func:`dynmass.combine_modes`,
or any :class:`~dynmass.ModalModel`, e.g. the modes of a monolithic FE model)::

    mu eta'' + B eta' + Gamma eta = b F            (Eq. A1, B full or diag(2 mu zeta w_n))

with ``b = Phi[drive] - Phi[reaction]`` (the drive force ``F`` acts at the armature
coil; optionally its reaction ``-F`` on the shaker body).  Every output is linear in
the modal coordinates::

    y = R_acc eta'' + R_vel eta' + R_disp eta,     eta'' = mu^-1 (b F - B eta' - Gamma eta)

* accelerations at model DOFs (``R_acc = Phi[dof]``, Eq. A2) and virtual accelerometers
  (rigid-plane combinations of the interface DOFs);
* the interface load *on the specimen* ``f_b = M_RR a_b + M_ER a_q + K_bb x_b`` (Eq. 7,
  10, 12) in system modes: ``R_acc = M_RR Phi_b + M_ER Phi_q`` where ``Phi_q`` are the
  specimen's fixed-interface coordinates of each system mode.  A
  :class:`~dynmass.CombinedModes` carries these rows (``load_mass``, ``load_stiffness``);
  for any other modal model they are rebuilt from the interface rows and the specimen's
  Craig-Bampton model: an undamped system mode ``n`` satisfies the specimen's modal
  equations ``q'' + Omega^2 q = -M_RE x_b''``, so
  ``Phi_q[:, n] = w_n^2 (Omega^2 - w_n^2)^-1 M_RE Phi_b[:, n]`` (exact for every
  system mode, whatever the damping, because damping does not enter the rigid-body
  resultant of the specimen's internal forces);
* the coil velocity ``b^T eta'`` (the back-EMF of :mod:`~dynmass.timedomain.shaker`) and
  the armature stroke ``b^T eta``.

The state-space form with shaker electrics is built by
:func:`dynmass.timedomain.shaker.coupled_state_space` and discretised exactly by
:class:`dynmass.timedomain.simulate.Rig`.
"""

from __future__ import annotations

import warnings
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from .._lazyload import moved_names
from .._validate import as_array, as_freq, count, solve_lines
from ..channels import FORCE_CHANNELS, rigid_rows
from ..dofs import DOF, as_dofs, format_dof, index_of
from ..errors import InputTypeError, LabelError, PhysicsError, ShapeError
from ..models.cantilever import CraigBampton
from ..models.fe import FEModel
from ..models.modal import ModalModel

__all__ = [
    "FORCE_CHANNELS",
    "Label",
    "NonlinearMode",
    "Plant",
    "channel_name",
    "fe_system_modes",
    "interface_load_rows",
    "table_accelerometers",
]

#: FORCE_CHANNELS (from dm.channels): names of the interface-load outputs (load on the specimen, components 1..6)

#: an output label: a DOF ``(node, component)`` or a channel name
Label = DOF | str


def channel_name(label: Label) -> str:
    """Printable name of an output label: ``(201, 3) -> '201-Tz'``, names unchanged."""
    return label if isinstance(label, str) else format_dof(label)


def _is_dof(x: Any) -> bool:
    """``(node, component)``: a pair of integers."""
    return (
        isinstance(x, Sequence | np.ndarray) and not isinstance(x, str) and len(x) == 2
        and all(isinstance(v, (int, np.integer)) and not isinstance(v, bool) for v in x)
    )


def _as_label(x: Any, name: str) -> Label:
    if isinstance(x, str):
        return x
    if _is_dof(x):
        return as_dofs(x, name)[0]
    raise LabelError(f"{name}: expected a DOF label (node, component) or a channel name, got {x!r}")


def label_list(x: Any, name: str) -> list[Label]:
    """One label or a sequence of labels (DOF tuples and/or names) as a list."""
    if isinstance(x, str) or _is_dof(x):
        return [_as_label(x, name)]
    try:
        items = list(x)
    except TypeError:
        raise LabelError(f"{name}: expected an output label or a sequence of them, got {x!r}") from None
    if not items:
        raise LabelError(f"{name}: expected at least one output label")
    return [_as_label(v, name) for v in items]


def find_label(labels: Sequence[Label], wanted: Any, name: str, owner: str) -> int:
    """Index of one output label (DOF tuple or name; a DOF's printable name also matches)."""
    lab = _as_label(wanted, name)
    for i, x in enumerate(labels):
        if x == lab or (isinstance(lab, str) and not isinstance(x, str) and format_dof(x) == lab):
            return i
    shown = ", ".join(channel_name(x) for x in labels[:10])
    raise LabelError(f"{name}: {channel_name(lab)!r} is not an output of {owner} (it has: {shown}{' ...' if len(labels) > 10 else ''})")


# ----------------------------------------------------------------------------- helpers
def fe_system_modes(fe: FEModel, n_modes: int | None = None) -> ModalModel:
    """Normal modes of an FE model with the *full* generalised damping ``Phi^T C Phi``.

    :meth:`FEModel.modes` keeps only the diagonal of a non-classical ``C`` (and warns);
    a time-domain plant wants the exact damping of the assembled test set-up (e.g.
    shaker and specimen with different ``C = b K``), so the full matrix is kept.  With
    all modes this modal model reproduces ``fe.accelerance`` to round-off.

    Examples
    --------
    >>> import dynmass as dm
    >>> fe = dm.examples.shaker_fe().join(dm.examples.spacecraft_fe(), {1: 13})
    >>> mm = fe_system_modes(fe, n_modes=10)
    >>> mm.damping.shape
    (10, 10)
    """
    if not isinstance(fe, FEModel):
        raise InputTypeError(f"fe: expected a dm.FEModel, got {type(fe).__name__}")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", UserWarning)
        mm = fe.modes(n_modes)
    damping = None
    if fe.C is not None:
        c = fe.C.toarray() if hasattr(fe.C, "toarray") else np.asarray(fe.C)
        damping = mm.shapes.T @ c @ mm.shapes
        damping = 0.5 * (damping + damping.T)
    return ModalModel(mm.shapes, mm.freq, mm.zeta, None, mm.dofs, damping)


def table_accelerometers(
    node: int, positions: Any, direction: Any = (0.0, 0.0, 1.0), prefix: str = "C", ref: Any = (0.0, 0.0, 0.0)
) -> dict[str, dict[DOF, float]]:
    """Virtual control accelerometers on a rigid interface plane (the paper's eight control channels).

    The signal of an accelerometer at ``p`` with axis ``d`` is ``d . (a_ref + alpha x r)``,
    ``r = p - ref`` (rigid kinematics of the 6 DOFs of ``node``,
    :func:`dynmass.models.rigid.rigid_transform`).

    Returns
    -------
    dict name -> {DOF: weight}, usable as ``Plant(channels=...)``.

    Examples
    --------
    >>> acc = table_accelerometers(13, [(0.5, 0.0, 0.0)])
    >>> {k: round(v, 3) for k, v in acc["C1"].items() if v}
    {(13, 3): 1.0, (13, 5): -0.5}
    """
    pts = as_array(positions, "positions", ndim=(1, 2))
    pts = np.atleast_2d(pts)
    if pts.shape[1] != 3:
        raise ShapeError(f"positions: expected (n, 3) coordinates in m, got {pts.shape}")
    d = as_array(direction, "direction", shape=(3,))
    nd = float(np.linalg.norm(d))
    if nd == 0:
        raise PhysicsError("direction: must be a non-zero vector")
    d = d / nd
    rows = rigid_rows(pts, np.broadcast_to(d, pts.shape), ref)  # the kinematics of dm.channels
    labels = [(int(node), c) for c in range(1, 7)]
    return {f"{prefix}{k + 1}": {lab: float(v) for lab, v in zip(labels, w)} for k, w in enumerate(rows)}


def interface_load_rows(
    model: ModalModel, specimen: CraigBampton | None = None, interface: Any = None, rtol: float = 1e-9
) -> tuple[tuple[DOF, ...], np.ndarray, np.ndarray]:
    """Rows giving the interface load on the specimen from the system modal coordinates.

    ``f_b = load_mass @ eta'' + load_stiffness @ eta`` (Eq. 7/10/12 in system modes).

    Parameters
    ----------
    model : ModalModel
        System modes.  A :class:`~dynmass.CombinedModes` carries the rows already
        (``specimen`` not needed); otherwise ``specimen`` is required.
    specimen : CraigBampton, optional
        The specimen cantilevered at its base: ``M_RR``, ``M_ER``, fixed-interface
        frequencies ``Omega``, ``K_bb``.
    interface : sequence of DOF, optional
        The model DOFs where the specimen's ``boundary`` DOFs sit, in the same order
        (default ``specimen.boundary``).
    rtol : float
        A system mode whose frequency coincides with a specimen fixed-interface
        frequency to this relative tolerance cannot be resolved from the interface rows
        and raises.

    Returns
    -------
    (interface labels, load_mass (n_b, N), load_stiffness (n_b, N))

    Notes
    -----
    For an undamped system mode ``(w_n, phi_n)`` the specimen coordinates satisfy
    ``(Omega^2 - w_n^2) phi_q = w_n^2 M_RE phi_b``; the load on the specimen is
    ``M_RR a_b + M_ER a_q (+ K_bb x_b)``.  This is exactly ``S_2(w) a_b`` (Eq. 12)
    in the frequency domain when all modes are kept.
    """
    if hasattr(model, "load_mass") and hasattr(model, "interface") and specimen is None:
        iface = tuple(getattr(model, "interface"))  # noqa: B009 - a CombinedModes attribute
        return iface, np.asarray(getattr(model, "load_mass"), float), np.asarray(getattr(model, "load_stiffness"), float)  # noqa: B009
    if specimen is None:
        raise InputTypeError("specimen: a dm.CraigBampton is needed to form the interface loads of this modal model")
    if not isinstance(specimen, CraigBampton):
        raise InputTypeError(f"specimen: expected a dm.CraigBampton, got {type(specimen).__name__}")
    iface = specimen.boundary if interface is None else as_dofs(interface, "interface")
    if len(iface) != len(specimen.boundary):
        raise ShapeError(f"interface: expected {len(specimen.boundary)} DOF labels (the specimen's boundary), got {len(iface)}")
    # the relation below is linear in each mode column: any generalised-mass scaling works
    phi_b = model.shapes[index_of(model.dofs, iface, "interface", "the modal model")]
    w2 = (2 * np.pi * model.freq) ** 2
    om2 = (2 * np.pi * specimen.freq) ** 2
    den = om2[:, None] - w2[None, :]  # (n_q, N)
    near = np.abs(den) <= rtol * np.maximum(w2[None, :], om2[:, None])
    if np.any(near):
        j, n = np.argwhere(near)[0]
        raise PhysicsError(
            f"specimen: system mode {n} ({model.freq[n]:.6g} Hz) coincides with specimen fixed-interface mode {j} "
            f"({specimen.freq[j]:.6g} Hz); its specimen coordinates cannot be recovered from the interface rows "
            "-- use dm.combine_modes (which carries them)"
        )
    mre_phi = (specimen.mbq / specimen.gen_mass[None, :]).T @ phi_b  # mu_q^-1 M_RE phi_b, (n_q, N)
    phi_q = w2[None, :] * mre_phi / den  # specimen fixed-interface coordinates of each system mode
    load_mass = specimen.mbb @ phi_b + specimen.mbq @ phi_q
    load_stiff = np.zeros_like(load_mass) if specimen.kbb is None else specimen.kbb @ phi_b
    return tuple(iface), load_mass, load_stiff


def _load_names(iface: Sequence[DOF]) -> tuple[str, ...]:
    nodes = {n for n, _ in iface}
    comps = [c for _, c in iface]
    if len(nodes) == 1 and len(set(comps)) == len(comps) and all(1 <= c <= 6 for c in comps):
        return tuple(FORCE_CHANNELS[c - 1] for c in comps)
    return tuple(f"F{format_dof(d)}" for d in iface)


# ------------------------------------------------------------------------ nonlinear
@dataclass(frozen=True)
class NonlinearMode:
    """Amplitude-dependent natural frequency and damping of one plant mode.

    ``f_n(A) = f_n0 (1 + freq_shift r)``, ``zeta_n(A) = zeta_n0 (1 + damping_factor r)``
    with ``r = min(A / ref, max_ratio)``.  ``freq_shift < 0`` softens, ``> 0`` hardens;
    ``damping_factor > 0`` makes damping rise with amplitude.  ``A`` is the peak of the
    plant output ``channel`` over the last control block (e.g. a tank acceleration in
    m/s^2), or with ``channel=None`` the modal amplitude ``sqrt(eta^2 + (eta'/w_n)^2)``
    at the end of the block.  The simulator updates the mode once per block (the
    parameters of block ``k+1`` follow the amplitude of block ``k``).

    Parameters
    ----------
    mode : int
        Index of the mode in the plant (see :meth:`Plant.mode_near`).
    ref : float
        Amplitude at which the full ``freq_shift`` / ``damping_factor`` apply (> 0).
    freq_shift, damping_factor : float
    channel : DOF or str, optional
    max_ratio : float
        Cap on ``r`` (keeps the model physical for large excursions).

    Examples
    --------
    >>> nl = NonlinearMode(3, ref=20.0, freq_shift=-0.05, damping_factor=1.0)
    >>> [round(v, 4) for v in nl.parameters(30.0, 0.02, 10.0)]
    [29.25, 0.03]
    """

    mode: int
    ref: float
    freq_shift: float = 0.0
    damping_factor: float = 0.0
    channel: Any = None
    max_ratio: float = 5.0

    def __post_init__(self) -> None:
        if isinstance(self.mode, bool) or not isinstance(self.mode, (int, np.integer)) or self.mode < 0:
            raise InputTypeError(f"mode: expected a mode index >= 0, got {self.mode!r}")
        if not (np.isfinite(self.ref) and self.ref > 0):
            raise PhysicsError(f"ref: the reference amplitude must be > 0, got {self.ref!r}")
        if not np.isfinite(self.freq_shift) or not np.isfinite(self.damping_factor):
            raise PhysicsError("freq_shift, damping_factor: must be finite")
        if self.freq_shift * self.max_ratio <= -0.9:
            raise PhysicsError(
                f"freq_shift: {self.freq_shift:g} at max_ratio {self.max_ratio:g} would drive the frequency to "
                "<= 10 % of its linear value; reduce it or max_ratio"
            )
        if self.damping_factor * self.max_ratio <= -0.9:
            raise PhysicsError(f"damping_factor: {self.damping_factor:g} would make the damping vanish or negative")

    def parameters(self, f0: float, zeta0: float, amplitude: float) -> tuple[float, float]:
        """``(f_n, zeta_n)`` at ``amplitude``."""
        r = min(max(float(amplitude), 0.0) / self.ref, self.max_ratio)
        return f0 * (1.0 + self.freq_shift * r), zeta0 * (1.0 + self.damping_factor * r)


# ---------------------------------------------------------------------------- plant
class Plant:
    """Modal state-space model of the test set-up (shaker + specimen), force input.

    Parameters
    ----------
    model : ModalModel
        System modes (a :class:`~dynmass.CombinedModes` from :func:`dynmass.combine_modes`,
        or e.g. :func:`fe_system_modes` of a monolithic FE model), with or without a full
        ``damping`` matrix.  Any generalised masses.
    drive : DOF
        Where the drive force acts (the armature coil, ``dm.examples.DRIVE``).
    outputs : sequence of DOF, optional
        Acceleration outputs (rows of the model); default every DOF of ``model``.
    reaction : DOF, optional
        Where the reaction ``-F`` acts (the shaker body): the force is then a pair and
        the coil velocity is relative to the magnet.  Default: none (force at ``drive``
        only, as in :func:`dynmass.sine_test`).
    channels : mapping name -> {DOF: weight}, optional
        Virtual accelerometers (e.g. :func:`table_accelerometers`).
    specimen : CraigBampton, optional
        Specimen model to form the interface-load outputs ``Fx .. Mz`` when ``model`` is
        not a :class:`~dynmass.CombinedModes` (which carries them: they are added
        automatically).
    interface : sequence of DOF, optional
        Model DOFs of the specimen's boundary (for ``specimen``).
    band : (fmin, fmax), optional
        The paper's truncation: keep only the modes with ``fmin <= f_n <= fmax`` Hz.
    n_modes : int, optional
        Keep the lowest ``n_modes`` modes (after ``band``).
    nonlinear : sequence of NonlinearMode, optional
        Amplitude-dependent modes (indices after truncation).

    Attributes
    ----------
    labels : tuple
        Output labels: DOFs, channel names, ``"Fx" .. "Mz"``, ``"coil_velocity"``,
        ``"stroke"``.
    freq, mu, gamma, damping, b : arrays
        Modal data (Hz, generalised masses, stiffnesses ``mu w_n^2``, the N x N damping,
        the drive vector ``Phi[drive] - Phi[reaction]``).
    r_acc, r_vel, r_disp : (n_out, N)
        Output rows on ``eta''``, ``eta'``, ``eta``.

    Examples
    --------
    >>> import numpy as np, dynmass as dm
    >>> mm = dm.ModalModel([[1.0], [1.0]], [0.0], 0.0, gen_mass=10.0, dofs=[(1, 3), (2, 3)])
    >>> p = Plant(mm, (1, 3), outputs=[(2, 3)])
    >>> round(complex(p.frequency_response([5.0])[0, 0]).real, 12)        # 1 / 10 kg
    0.1
    """

    def __init__(
        self,
        model: ModalModel,
        drive: Any,
        outputs: Any = None,
        *,
        reaction: Any = None,
        channels: Mapping[str, Mapping[Any, float]] | None = None,
        specimen: CraigBampton | None = None,
        interface: Any = None,
        band: tuple[float, float] | None = None,
        n_modes: int | None = None,
        nonlinear: Sequence[NonlinearMode] = (),
    ) -> None:
        if not isinstance(model, ModalModel):
            raise InputTypeError(f"model: expected a dm.ModalModel (system modes), got {type(model).__name__}")
        n = model.n_modes
        if not _is_dof(drive):
            raise LabelError(f"drive: expected one DOF label (node, component), got {drive!r}")
        self.drive: DOF = as_dofs(drive, "drive")[0]
        self.reaction: DOF | None = None if reaction is None else as_dofs(reaction, "reaction")[0]
        shp = model.shapes
        b = shp[index_of(model.dofs, [self.drive], "drive", "the modal model")[0]].copy()
        if self.reaction is not None:
            b = b - shp[index_of(model.dofs, [self.reaction], "reaction", "the modal model")[0]]
        out_l = model.dofs if outputs is None else as_dofs(outputs, "outputs")
        rows_acc = [shp[index_of(model.dofs, out_l, "outputs", "the modal model")]]
        rows_disp = [np.zeros((len(out_l), n))]
        labels: list[Label] = list(out_l)
        for name, weights in (channels or {}).items():
            if not isinstance(name, str):
                raise InputTypeError(f"channels: names must be strings, got {name!r}")
            if not isinstance(weights, Mapping) or not weights:
                raise InputTypeError(f"channels[{name!r}]: expected a non-empty mapping DOF -> weight")
            ws = as_dofs(list(weights), f"channels[{name!r}]")
            idx = index_of(model.dofs, ws, f"channels[{name!r}]", "the modal model")
            wv = as_array([weights[k] for k in weights], f"channels[{name!r}] weights", ndim=1)
            rows_acc.append((wv @ shp[idx])[None])
            rows_disp.append(np.zeros((1, n)))
            labels.append(name)
        self.interface: tuple[DOF, ...] = ()
        if specimen is not None or hasattr(model, "load_mass"):
            iface, lm, ls = interface_load_rows(model, specimen, interface)
            self.interface = iface
            rows_acc.append(lm)
            rows_disp.append(ls)
            labels.extend(_load_names(iface))
        r_acc = np.vstack(rows_acc)
        r_disp = np.vstack(rows_disp)
        r_vel = np.zeros_like(r_acc)
        # coil velocity and stroke (relative to the body when a reaction DOF is given)
        r_acc = np.vstack([r_acc, np.zeros((2, n))])
        r_vel = np.vstack([r_vel, b[None], np.zeros((1, n))])
        r_disp = np.vstack([r_disp, np.zeros((1, n)), b[None]])
        labels += ["coil_velocity", "stroke"]
        if len(set(labels)) != len(labels):
            dup = sorted({channel_name(x) for x in labels if labels.count(x) > 1})
            raise LabelError(f"channels: output names must be unique, got duplicates {dup}")
        freq = model.freq.copy()
        mu = model.gen_mass.copy()
        w = 2 * np.pi * freq
        if model.damping is not None:
            damping = np.array(model.damping, float)
        else:
            damping = np.diag(2 * mu * model.zeta * w)
        keep = np.ones(n, bool)
        if band is not None:
            lo, hi = _band(band)
            keep &= (freq >= lo) & (freq <= hi)
        if n_modes is not None:
            keep &= np.cumsum(keep) <= count(n_modes, "n_modes")
        if not keep.any():
            raise ShapeError(f"band: no mode of the model lies in {band} Hz (modes {freq.min():.3g}..{freq.max():.3g} Hz)")
        self._init_arrays(
            tuple(labels), freq[keep], mu[keep], damping[np.ix_(keep, keep)], b[keep],
            r_acc[:, keep], r_vel[:, keep], r_disp[:, keep], tuple(nonlinear),
        )
        self.model_modes = int(n)

    # construction of modified copies ------------------------------------------------
    def _init_arrays(self, labels: tuple[Label, ...], freq: np.ndarray, mu: np.ndarray, damping: np.ndarray,
                     b: np.ndarray, r_acc: np.ndarray, r_vel: np.ndarray, r_disp: np.ndarray,
                     nonlinear: tuple[NonlinearMode, ...]) -> None:
        self.labels = labels
        self.freq = freq
        self.mu = mu
        self.gamma = mu * (2 * np.pi * freq) ** 2
        self.damping = damping
        self.b = b
        self.r_acc, self.r_vel, self.r_disp = r_acc, r_vel, r_disp
        for nl in nonlinear:
            if not isinstance(nl, NonlinearMode):
                raise InputTypeError(f"nonlinear: expected dm.timedomain.NonlinearMode items, got {type(nl).__name__}")
            if nl.mode >= freq.size:
                raise ShapeError(f"nonlinear: mode index {nl.mode} out of range (the plant has {freq.size} modes)")
            if freq[nl.mode] == 0:
                raise PhysicsError(f"nonlinear: mode {nl.mode} is a rigid-body mode")
            if nl.channel is not None:
                find_label(labels, nl.channel, "nonlinear.channel", "the plant")
        self.nonlinear = nonlinear

    def _copy(self, **changes: Any) -> Plant:
        new = object.__new__(Plant)
        new.drive, new.reaction, new.interface, new.model_modes = self.drive, self.reaction, self.interface, self.model_modes
        kw: dict[str, Any] = dict(labels=self.labels, freq=self.freq, mu=self.mu, damping=self.damping, b=self.b,
                  r_acc=self.r_acc, r_vel=self.r_vel, r_disp=self.r_disp, nonlinear=self.nonlinear)
        kw.update(changes)
        new._init_arrays(**kw)
        return new

    @classmethod
    def from_fe(cls, fe: FEModel, drive: Any, outputs: Any = None, *, n_modes: int | None = None, **kwargs: Any) -> Plant:
        """Plant from the modes of a monolithic FE model (full damping ``Phi^T C Phi``), see :func:`fe_system_modes`."""
        return cls(fe_system_modes(fe, n_modes), drive, outputs, **kwargs)

    def scaled_damping(self, factor: float) -> Plant:
        """The same plant with every modal damping multiplied by ``factor`` (the paper's parametric study)."""
        f = float(as_array(factor, "factor", ndim=0))
        if f < 0:
            raise PhysicsError(f"factor: damping scale must be >= 0, got {f:g}")
        return self._copy(damping=self.damping * f)

    def with_nonlinear(self, modes: Sequence[NonlinearMode] | NonlinearMode) -> Plant:
        """The same plant with amplitude-dependent ``modes`` (replacing any previous ones)."""
        if isinstance(modes, NonlinearMode):
            modes = (modes,)
        return self._copy(nonlinear=tuple(modes))

    def truncate(self, band: tuple[float, float] | None = None, n_modes: int | None = None) -> Plant:
        """Keep the modes in ``band`` (Hz) and/or the lowest ``n_modes`` (the paper's truncation)."""
        keep = np.ones(self.n_modes, bool)
        if band is not None:
            lo, hi = _band(band)
            keep &= (self.freq >= lo) & (self.freq <= hi)
        if n_modes is not None:
            keep &= np.cumsum(keep) <= int(n_modes)
        if not keep.any():
            raise ShapeError(f"band: no mode of the plant lies in {band} Hz")
        if self.nonlinear:
            raise PhysicsError("truncate: remove the nonlinear modes first (their indices would change)")
        return self._copy(freq=self.freq[keep], mu=self.mu[keep], damping=self.damping[np.ix_(keep, keep)],
                          b=self.b[keep], r_acc=self.r_acc[:, keep], r_vel=self.r_vel[:, keep], r_disp=self.r_disp[:, keep])

    # ------------------------------------------------------------------ properties
    @property
    def n_modes(self) -> int:
        return int(self.freq.size)

    @property
    def zeta(self) -> np.ndarray:
        """Equivalent modal damping ratios ``B_nn / (2 mu_n w_n)`` (0 for rigid modes)."""
        w = 2 * np.pi * self.freq
        with np.errstate(divide="ignore", invalid="ignore"):
            return np.where(w > 0, np.diag(self.damping) / (2 * self.mu * np.where(w > 0, w, 1.0)), 0.0)

    @property
    def classical(self) -> bool:
        """True when the damping matrix is diagonal."""
        off = self.damping - np.diag(np.diag(self.damping))
        return not np.any(off)

    def mode_near(self, freq: float) -> int:
        """Index of the mode whose frequency is closest to ``freq`` Hz."""
        return int(np.argmin(np.abs(self.freq - float(freq))))

    def index(self, label: Any) -> int:
        """Position of an output label in :attr:`labels`."""
        return find_label(self.labels, label, "label", "the plant")

    def __repr__(self) -> str:
        nl = f", {len(self.nonlinear)} nonlinear" if self.nonlinear else ""
        return (
            f"Plant({self.n_modes} modes {self.freq.min():.3g}..{self.freq.max():.4g} Hz, drive {format_dof(self.drive)}, "
            f"{len(self.labels)} outputs, {'classical' if self.classical else 'full'} damping{nl})"
        )

    # ---------------------------------------------------------------- physics
    def output_matrices(self, gamma: np.ndarray | None = None, damping: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``(C_q, C_v, D_f)``: outputs ``y = C_q eta + C_v eta' + D_f F`` with ``eta''`` eliminated."""
        g = self.gamma if gamma is None else gamma
        bm = self.damping if damping is None else damping
        ra = self.r_acc / self.mu[None, :]
        return self.r_disp - ra * g[None, :], self.r_vel - ra @ bm, ra @ self.b

    def frequency_response(self, freq: Any, outputs: Any = None) -> np.ndarray:
        """Outputs per unit drive force, (n_f, n_out) complex (harmonic ``Re(X e^{i w t})``).

        ``eta = (Gamma - w^2 mu + i w B)^-1 b``; ``y = (R_disp + i w R_vel - w^2 R_acc) eta``.
        Computed from the modal equations directly (an independent path from the
        state-space matrices used in the time domain).
        """
        f = as_freq(freq, allow_zero=not np.any(self.freq == 0))
        idx = np.arange(len(self.labels)) if outputs is None else np.array(
            [find_label(self.labels, o, "outputs", "the plant") for o in label_list(outputs, "outputs")]
        )
        w = 2 * np.pi * f
        z = (np.diag(self.gamma)[None] - (w * w)[:, None, None] * np.diag(self.mu)[None]
             + 1j * w[:, None, None] * self.damping[None])
        eta = solve_lines(z, np.broadcast_to(self.b.astype(complex)[:, None], (f.size, self.n_modes, 1)), f,
                          "the modal impedance Gamma - w^2 mu + i w B")[..., 0]
        ra, rv, rd = self.r_acc[idx], self.r_vel[idx], self.r_disp[idx]
        return eta @ rd.T + (1j * w[:, None]) * (eta @ rv.T) - (w * w)[:, None] * (eta @ ra.T)


def _band(band: Any) -> tuple[float, float]:
    arr = as_array(band, "band", shape=(2,))
    lo, hi = float(arr[0]), float(arr[1])
    if not (0 <= lo < hi):
        raise PhysicsError(f"band: expected (fmin, fmax) with 0 <= fmin < fmax, got ({lo:g}, {hi:g})")
    return lo, hi


#: ``example_plant`` moved to the examples layer (:mod:`dynmass.examples.setups`): found there, with a warning
__getattr__ = moved_names(__name__, {"example_plant": "dynmass.examples.setups"})
