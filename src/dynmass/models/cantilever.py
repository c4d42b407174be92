"""Cantilevered (Craig-Bampton) substructure seen from its interface (paper Eq. 6-12)."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from .._validate import (
    as_array,
    as_freq,
    check_allocation,
    check_posdef,
    check_possemidef,
    per_mode,
    truncation_mask,
)
from ..dofs import DOF, as_dofs, dofs, format_dof, index_of
from ..errors import FrequencyGridError, LabelError, PhysicsError, ShapeError
from ..frf import FRF, DynamicMass
from ._kernel import modal_admittance, modal_sum
from .rigid import check_rigid_body_mass

__all__ = ["CraigBampton", "Recovery", "EffectiveMass", "Transmissibility"]


class Transmissibility(FRF):
    """Output accelerations per unit interface acceleration, (n_f, n_out, n_b)."""

    kind = "transmissibility"
    units = "-"


class Recovery:
    """Acceleration transformation matrix (ATM) of a Craig-Bampton model.

    Maps the model's coordinates ``[a_b; a_q]`` (interface accelerations, then modal
    accelerations) to labelled physical outputs: ``a_out = atm @ [a_b; a_q]``, as
    delivered with coupled-loads models (the ``T_b`` and ``T_q`` blocks side by side).

    Parameters
    ----------
    atm : array_like (n_out, n_b + N)
    labels : sequence of (node, component), length n_out

    Examples
    --------
    >>> import numpy as np, dynmass as dm
    >>> r = dm.Recovery(np.ones((1, 7)), [(201, 1)])
    >>> r.labels
    ((201, 1),)
    """

    def __init__(self, atm: Any, labels: Any) -> None:
        self.atm = as_array(atm, "atm", ndim=2)
        self.labels = as_dofs(labels, "labels")
        if self.atm.shape[0] != len(self.labels):
            raise ShapeError(
                f"atm: has {self.atm.shape[0]} rows but {len(self.labels)} labels were given"
            )

    def sel(self, labels: Any) -> Recovery:
        """The rows of the outputs ``labels``, in that order."""
        idx = index_of(self.labels, labels, "labels", "the recovery matrix")
        return Recovery(self.atm[idx], [self.labels[i] for i in idx])

    def __repr__(self) -> str:
        return f"Recovery({len(self.labels)} outputs x {self.atm.shape[1]} coordinates)"


#: residual mass eigenvalue (relative to diag M_RR) below which a CB mass matrix is indefinite
_RESIDUAL_TOL = 1e-6


@dataclass(frozen=True)
class EffectiveMass:
    """Modal effective masses of a cantilevered model.

    Attributes
    ----------
    per_mode : ndarray (N, n_b, n_b)
        ``M_ER[:, n] M_ER[:, n]^T / mu_n`` for each mode.
    rigid : ndarray (n_b, n_b)
        ``M_RR``.
    residual : ndarray (n_b, n_b)
        ``M_RR - sum_n per_mode[n]`` = ``S(inf)`` (Eq. 11 as w -> inf).
    freq : ndarray (N,)
        Modal frequencies (Hz).
    labels : tuple of DOF
    """

    per_mode: np.ndarray
    rigid: np.ndarray
    residual: np.ndarray
    freq: np.ndarray
    labels: tuple[DOF, ...]

    @property
    def percent(self) -> np.ndarray:
        """Diagonal terms in % of the rigid mass diagonal, (N, n_b)."""
        d = np.diagonal(self.per_mode, axis1=1, axis2=2)
        return 100.0 * d / np.diag(self.rigid)[None, :]

    @property
    def cumulative(self) -> np.ndarray:
        """Cumulative sums of :attr:`percent` over the modes, (N, n_b)."""
        return np.cumsum(self.percent, axis=0)

    def table(self, max_rows: int | None = 30) -> str:
        """Text table: frequency, then per diagonal term the % of the rigid mass and the
        running cumulative % (``mode %  cum %``), the sum and the residual."""
        names = [format_dof(d) for d in self.labels]
        head1 = f"{'':>4} {'':>9} " + " ".join(f"{n:^15}" for n in names)
        head = f"{'mode':>4} {'f [Hz]':>9} " + " ".join(f"{'%':>7} {'cum %':>7}" for _ in names)
        rows = [head1, head, "-" * len(head)]
        pct, cum = self.percent, self.cumulative
        n = pct.shape[0] if max_rows is None else min(pct.shape[0], max_rows)
        for i in range(n):
            rows.append(f"{i + 1:>4} {self.freq[i]:>9.3f} " + " ".join(f"{v:>7.2f} {c:>7.2f}" for v, c in zip(pct[i], cum[i])))
        if n < pct.shape[0]:
            rows.append(f"{'...':>4} ({pct.shape[0] - n} more modes)")
        rows.append("-" * len(head))
        rows.append(f"{'sum':>14} " + " ".join(f"{'':>7} {v:>7.2f}" for v in cum[-1]))
        res = 100 * np.diag(self.residual) / np.diag(self.rigid)
        rows.append(f"{'residual':>14} " + " ".join(f"{'':>7} {v:>7.2f}" for v in res))
        return "\n".join(rows)

    def __str__(self) -> str:
        return self.table()


class CraigBampton:
    """Substructure from its cantilevered (fixed-interface) normal modes, Eq. 6.

    Parameters
    ----------
    mbb : array_like (n_b, n_b)
        Rigid-body mass matrix ``M_RR`` about the interface (symmetric positive definite;
        a null direction at round-off, smallest eigenvalue ``>= -n_b eps lambda_max``, is
        accepted: Nastran reductions give ones).  A boundary of one node's six DOFs is
        checked for the rigid-body structure by
        :func:`~dynmass.models.rigid.check_rigid_body_mass` (wrong DOF order refused).
    mbq : array_like (n_b, N)
        Rigid-elastic coupling ``M_ER`` (``M_RE = M_ER^T``).
    freq : array_like (N,)
        Fixed-interface natural frequencies in Hz (> 0).
    zeta : float or array_like (N,)
        Modal damping ratios (>= 0).
    gen_mass : float or array_like (N,), optional
        Generalised masses ``mu_n`` (> 0), default 1.
    boundary : sequence of DOF, optional
        Interface DOF labels; default ``dofs(1, "123456")`` when n_b = 6.
    recovery : Recovery, optional
        ATM for interior outputs.
    kbb : array_like (n_b, n_b), optional
        Boundary stiffness for a statically *in*determinate interface (several nodes);
        adds ``-K_bb / w^2`` to the dynamic mass.  Zero (the paper's case) by default.

    Notes
    -----
    ``Z_n(w) = mu_n - mu_n w_n^2 / w^2 - 2 i mu_n zeta_n w_n / w`` (Eq. 9) and the
    dynamic mass seen from the interface is ``S(w) = M_RR - M_ER Z(w)^-1 M_RE``
    (Eq. 11), computed for all lines as one matrix product.  ``S(0) = M_RR`` and
    ``S(inf) = M_RR - sum`` of the effective masses (the residual mass).

    Examples
    --------
    >>> import numpy as np, dynmass as dm
    >>> m, k = 2.0, 2.0 * (2 * np.pi * 10) ** 2          # 10 Hz oscillator on the base
    >>> cb = dm.CraigBampton([[m]], [[np.sqrt(m)]], [10.0], 0.0, boundary=[(1, 3)])
    >>> S = cb.dynamic_mass([0.0, 5.0])
    >>> np.round(S.data[:, 0, 0].real, 6)                 # m wn^2 / (wn^2 - w^2)
    array([2.      , 2.666667])
    """

    def __init__(
        self,
        mbb: Any,
        mbq: Any,
        freq: Any,
        zeta: Any = 0.0,
        gen_mass: Any = None,
        boundary: Any = None,
        recovery: Recovery | None = None,
        kbb: Any = None,
    ) -> None:
        self.mbb = as_array(mbb, "mbb", ndim=2)
        n_b = self.mbb.shape[0]
        if self.mbb.shape != (n_b, n_b):
            raise ShapeError(f"mbb: expected a square (n_b, n_b) matrix, got {self.mbb.shape}")
        if kbb is None:  # a statically determinate interface: the rigid-body mass is definite
            check_posdef(self.mbb, "mbb")
        else:  # several interface grids: M_bb may be semi-definite (massless b-set combinations, round-off nulls)
            check_possemidef(self.mbb, "mbb")
        self.mbq = as_array(mbq, "mbq", ndim=2, allow_empty=True)
        if self.mbq.shape[0] != n_b:
            raise ShapeError(f"mbq: expected shape (n_b={n_b}, N), got {self.mbq.shape}")
        n = self.mbq.shape[1]
        self.freq = np.atleast_1d(as_array(freq, "freq", ndim=(0, 1), allow_empty=True))
        if self.freq.shape != (n,):
            raise ShapeError(f"freq: expected {n} modal frequencies (one per column of mbq), got shape {self.freq.shape}")
        if np.any(self.freq <= 0):
            raise ShapeError(
                f"freq: fixed-interface modes must have frequencies > 0 Hz, got {self.freq.min():g} "
                "(rigid-body motion is carried by the interface DOFs)"
            )
        self.zeta = per_mode(zeta, n, "zeta", default=0.0)
        self.gen_mass = per_mode(gen_mass, n, "gen_mass", default=1.0, positive=True)
        if n:
            # the CB mass matrix [[M_RR, M_ER], [M_RE, mu]] is positive (semi-)definite iff the
            # residual mass M_RR - sum of effective masses is: checked unit-free (scaled by diag M_RR)
            diag = np.diag(self.mbb)
            d = 1.0 / np.sqrt(np.maximum(diag, np.finfo(float).eps * diag.max()))  # a massless DOF: no 1/0
            res = (self.mbb - (self.mbq / self.gen_mass) @ self.mbq.T) * np.outer(d, d)
            low = float(np.linalg.eigvalsh(0.5 * (res + res.T))[0])
            if low < -_RESIDUAL_TOL:
                raise PhysicsError(
                    f"mbq: the effective masses exceed the rigid-body mass M_RR (the residual mass M_RR - "
                    f"M_ER mu^-1 M_RE has a negative eigenvalue, {low:.3g} of diag M_RR): the Craig-Bampton mass "
                    "matrix would be indefinite -- check mbq's scaling against gen_mass (mass-normalised modes?)"
                )
        if boundary is None:
            if n_b != 6:
                raise LabelError(f"boundary: labels are required when n_b = {n_b} (default is node 1, '123456')")
            boundary = dofs(1, "123456")
        self.boundary = as_dofs(boundary, "boundary")
        if len(self.boundary) != n_b:
            raise ShapeError(f"boundary: expected {n_b} labels (rows of mbb), got {len(self.boundary)}")
        check_rigid_body_mass(self.mbb, self.boundary, "mbb (in the order of boundary)")
        if kbb is None:
            self.kbb = None
        else:
            self.kbb = as_array(kbb, "kbb", shape=(n_b, n_b))
            check_possemidef(self.kbb, "kbb")
        if recovery is not None:
            if not isinstance(recovery, Recovery):
                raise LabelError(f"recovery: expected a dm.Recovery, got {type(recovery).__name__}")
            if recovery.atm.shape[1] != n_b + n:
                raise ShapeError(
                    f"recovery: the ATM must have n_b + N = {n_b + n} columns ([a_b; a_q]), got {recovery.atm.shape[1]}"
                )
        self.recovery = recovery

    @property
    def n_modes(self) -> int:
        """Number of fixed-interface modes ``N``."""
        return self.mbq.shape[1]

    def __repr__(self) -> str:
        fr = f", {self.freq[0]:.3g}..{self.freq[-1]:.3g} Hz" if self.n_modes else ""
        rec = f", {len(self.recovery.labels)} recovery outputs" if self.recovery else ""
        return f"CraigBampton(n_b={len(self.boundary)}, N={self.n_modes}{fr}, mass={self.mbb[0, 0]:g}{rec})"

    # -------------------------------------------------------------- physics
    def admittance(self, freq: Any) -> np.ndarray:
        """``Z_n(w)^-1`` for all lines and modes, (n_f, N) (Eq. 9)."""
        f = as_freq(freq)
        return modal_admittance(f, self.freq, self.zeta, self.gen_mass)

    def dynamic_mass(self, freq: Any) -> DynamicMass:
        """``S(w) = M_RR - M_ER Z(w)^-1 M_RE`` (Eq. 11) on the grid ``freq`` (Hz)."""
        f = as_freq(freq)
        n_b = len(self.boundary)
        check_allocation(
            16.0 * f.size * n_b * n_b, f"freq: the dynamic mass ({f.size} lines x {n_b} x {n_b}, complex)",
            "evaluate fewer lines (or in chunks of freq)",
        )
        data = self.mbb[None, :, :] - modal_sum(f, self.freq, self.zeta, self.gen_mass, self.mbq, self.mbq)
        if self.kbb is not None:
            w2 = (2 * np.pi * f) ** 2
            if np.any(w2 == 0):
                raise FrequencyGridError("freq: 0 Hz is not defined with a boundary stiffness kbb (K/w^2)")
            data -= self.kbb[None] / w2[:, None, None]
        return DynamicMass(f, data, self.boundary, self.boundary)

    def _base_accel(self, f: np.ndarray, a_b: Any) -> np.ndarray:
        a = as_array(a_b, "a_b", complex_ok=True, ndim=(1, 2, 3))
        n_b = len(self.boundary)
        if a.ndim == 1:
            a = np.broadcast_to(a, (f.size, a.shape[0]))
        if a.shape[:2] != (f.size, n_b):
            raise ShapeError(f"a_b: expected ({n_b},), ({f.size}, {n_b}) or ({f.size}, {n_b}, k), got {a.shape}")
        return a

    def modal_acceleration(self, freq: Any, a_b: Any) -> np.ndarray:
        """``a_q = -Z(w)^-1 M_RE a_b`` (Eq. 8).

        ``a_b`` is (n_b,) (same on every line), (n_f, n_b) or (n_f, n_b, k); the result
        has the same layout with N modal accelerations.
        """
        f = as_freq(freq)
        a = self._base_accel(f, a_b)
        y = self.admittance(f)
        mre_a = np.einsum("bn,fb...->fn...", self.mbq, a)
        return -(y.reshape(y.shape + (1,) * (a.ndim - 2)) * mre_a)

    def interface_force(self, freq: Any, a_b: Any) -> np.ndarray:
        """Reaction forces at the interface ``f = S(w) a_b`` (Eq. 10, 12)."""
        f = as_freq(freq)
        a = self._base_accel(f, a_b)
        s = self.dynamic_mass(f).data
        return s @ a if a.ndim == 3 else (s @ a[..., None])[..., 0]

    def transmissibility(self, freq: Any, outputs: Any = None) -> Transmissibility:
        """Recovered output accelerations per unit interface acceleration, (n_f, n_out, n_b).

        ``T = T_b + T_q (-Z^-1 M_RE)`` from the ATM blocks.
        """
        rec = self._need_recovery()
        if outputs is not None:
            rec = rec.sel(outputs)
        f = as_freq(freq)
        n_b = len(self.boundary)
        tb, tq = rec.atm[:, :n_b], rec.atm[:, n_b:]
        check_allocation(
            16.0 * f.size * len(rec.labels) * n_b,
            f"freq, outputs: the transmissibility ({f.size} lines x {len(rec.labels)} outputs x {n_b}, complex)",
            "ask for fewer outputs or lines",
        )
        data = tb[None].astype(complex) - modal_sum(f, self.freq, self.zeta, self.gen_mass, tq, self.mbq)
        return Transmissibility(f, data, rec.labels, self.boundary)

    def recover(self, freq: Any, a_b: Any, outputs: Any = None) -> np.ndarray:
        """Output accelerations ``T_b a_b + T_q a_q`` for the interface motion ``a_b``.

        Returns (n_f, n_out) or (n_f, n_out, k), ordered as ``self.recovery.labels``
        (or ``outputs``).
        """
        f = as_freq(freq)
        a = self._base_accel(f, a_b)
        t = self.transmissibility(f, outputs).data
        return t @ a if a.ndim == 3 else (t @ a[..., None])[..., 0]

    def _need_recovery(self) -> Recovery:
        if self.recovery is None:
            raise LabelError("recovery: this CraigBampton model has no recovery matrix (pass recovery=dm.Recovery(...))")
        return self.recovery

    def effective_mass(self) -> EffectiveMass:
        """Per-mode effective masses ``M_ER[:, n] M_ER[:, n]^T / mu_n`` and the residual mass."""
        q = self.mbq
        per = q.T[:, :, None] * q.T[:, None, :] / self.gen_mass[:, None, None]
        return EffectiveMass(per, self.mbb.copy(), self.mbb - per.sum(axis=0), self.freq.copy(), self.boundary)

    def truncate(self, fmax: float | None = None, n_modes: int | None = None) -> CraigBampton:
        """Keep the modes below ``fmax`` Hz and/or the first ``n_modes``."""
        keep = truncation_mask(self.freq, fmax, n_modes)
        n_b = len(self.boundary)
        rec = None
        if self.recovery is not None:
            cols = np.r_[np.arange(n_b), n_b + np.flatnonzero(keep)]
            rec = Recovery(self.recovery.atm[:, cols], self.recovery.labels)
        out = CraigBampton(
            self.mbb, self.mbq[:, keep], self.freq[keep], self.zeta[keep], self.gen_mass[keep],
            self.boundary, rec, self.kbb,
        )
        return self._carry_nastran(out, keep)

    # ------------------------------------------ Nastran superelements (dynmass.io.read_superelement)
    #: unit system of the matrices (text); models read from Nastran files say what they were converted from
    units: str = "SI (m, kg, s, N, rad)"
    #: ``(length in m, mass in kg, name)`` of the file a model was read from, or None
    file_units: tuple[float, float, str] | None = None
    #: boundary grids (node -> dynmass.io.nastran.Grid: location, output system) of a model read from Nastran
    grids: dict[int, Any] | None = None
    #: coordinate systems (cid -> dynmass.io.nastran.CoordSystem) of a model read from Nastran
    coords: dict[int, Any] | None = None
    #: element-force recovery in displacement form (rows ``ltm_labels`` = (element, item)), loads = ltm_disp @ [x_b; q]
    ltm_disp: np.ndarray | None = None
    ltm_labels: tuple[tuple[int, int], ...] | None = None
    #: findings of the reader's checks
    notes: list[str] | None = None
    #: recovery labels that are load channels (label -> load name), see models.superelement.with_load_channels
    load_channels: dict[tuple[int, int], str] | None = None

    def _carry_nastran(self, out: CraigBampton, keep: np.ndarray) -> CraigBampton:
        """Copy the Nastran attributes (units, grids, ...) to a truncated model."""
        for attr in ("units", "file_units", "grids", "coords", "ltm_labels", "notes", "load_channels"):
            if attr in self.__dict__:
                setattr(out, attr, getattr(self, attr))
        if self.ltm_disp is not None:
            n_b = len(self.boundary)
            out.ltm_disp = self.ltm_disp[:, np.r_[np.arange(n_b), n_b + np.flatnonzero(keep)]]
        return out

    def rigidize(self, ref: Any = (0.0, 0.0, 0.0), node: int = 1, method: str = "rbe2", **kwargs: Any) -> CraigBampton:
        """The model seen from one 6-DOF point ``node`` at ``ref`` (m, basic): see
        :func:`dynmass.models.superelement.rigidize` (RBE2: rigid interface; RBE3: weighted)."""
        from .superelement import rigidize

        return rigidize(self, ref, node, method, **kwargs)
