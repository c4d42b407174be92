"""Experimental modal analysis: :func:`fit_modes` (pLSCF poles + LSFD shapes) and :class:`ModeFit`."""

from __future__ import annotations

import itertools
import warnings
from typing import Any

import numpy as np

from .._plotting import PlotResult
from .._validate import as_array
from ..dofs import as_dofs, index_of
from ..errors import InputTypeError, LabelError, PhysicsError, ShapeError
from ..frf import FRF, Accelerance, DynamicMass
from ..models.modal import ModalModel
from .lsfd import POWER, lsfd, synthesize
from .polymax import PoleSet, plscf
from .refine import refine_poles

__all__ = ["ModeFit", "fit_modes", "STATUS"]

#: stabilisation marks: new pole, stable frequency, + damping, + vector, all three
STATUS = ("new", "f", "fd", "fv", "stable")


def _vector_mac(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """MAC between the rows of a (n, k) and b (m, k): (n, m)."""
    num = np.abs(a.conj() @ b.T) ** 2
    den = np.outer(np.sum(np.abs(a) ** 2, axis=1), np.sum(np.abs(b) ** 2, axis=1))
    return num / np.where(den > 0, den, 1.0)


def _in_span(v: np.ndarray, basis: np.ndarray) -> float:
    """Fraction of ``|v|^2`` in the span of the rows of ``basis`` (the MAC for one row)."""
    if basis.shape[0] == 0:
        return 0.0
    u, sv, _ = np.linalg.svd(basis.T, full_matrices=False)
    u = u[:, sv > 1e-8 * sv[0]]
    return float(np.sum(np.abs(u.conj().T @ v) ** 2) / max(float(np.sum(np.abs(v) ** 2)), 1e-300))


def _in_span_rows(v: np.ndarray, bases: np.ndarray) -> np.ndarray:
    """:func:`_in_span` of each row ``v[i]`` (n, k) in the span of ``bases[i]`` (n, m, k): one batched SVD.

    Examples
    --------
    >>> import numpy as np
    >>> bases = np.array([[[1.0, 0.0, 0.0], [0.0, 1.0, 0.0]]] * 2)
    >>> np.round(_in_span_rows(np.array([[1.0, 1.0, 0.0], [0.0, 1.0, 1.0]]), bases), 12).tolist()
    [1.0, 0.5]
    """
    u, sv, _ = np.linalg.svd(bases.transpose(0, 2, 1), full_matrices=False)  # u (n, k, r)
    keep = sv > 1e-8 * sv[:, :1]
    captured = np.sum(np.abs(np.einsum("nkr,nk->nr", u.conj(), v)) ** 2 * keep, axis=1)
    return captured / np.maximum(np.sum(np.abs(v) ** 2, axis=1), 1e-300)


def _pair_status(prev: PoleSet, cur: PoleSet, tol_freq: float, tol_damp: float, tol_mac: float) -> np.ndarray:
    """Status codes of the poles of ``cur`` against the previous order ``prev`` (see :func:`_stability`)."""
    st = np.zeros(cur.freq.size, int)
    if not (prev.freq.size and cur.freq.size):
        return st
    j = np.argmin(np.abs(cur.freq[:, None] - prev.freq[None, :]), axis=1)
    f_ok = np.abs(cur.freq - prev.freq[j]) <= tol_freq * cur.freq
    d_ok = np.abs(cur.zeta - prev.zeta[j]) <= tol_damp * cur.zeta
    near = np.abs(cur.freq[:, None] - prev.freq[None, :]) <= tol_freq * cur.freq[:, None]  # (n_cur, n_prev)
    single = f_ok & (near.sum(axis=1) == 1)  # one candidate: the ordinary MAC, all at once
    v_ok = single & (_vector_mac(cur.L, prev.L)[np.arange(cur.freq.size), j] >= tol_mac)
    multi = np.flatnonzero(f_ok & ~single)  # several candidates: in their span, batched by count
    counts = near[multi].sum(axis=1)
    for m in np.unique(counts):
        cs = multi[counts == m]
        idx = np.nonzero(near[cs])[1].reshape(cs.size, m)  # row-major: each pole's candidates
        v_ok[cs] = _in_span_rows(cur.L[cs], prev.L[idx]) >= tol_mac
    st = np.where(f_ok, 1, 0) + (f_ok & d_ok) * 1 + (f_ok & v_ok) * 2
    return np.where(f_ok & d_ok & v_ok, 4, np.minimum(st, 3))


def _stability(poles: list[PoleSet], tol_freq: float, tol_damp: float, tol_mac: float) -> list[np.ndarray]:
    """Status code (index into :data:`STATUS`) of every pole against the previous order.

    Vector stability: the participation vector lies (to ``tol_mac``) in the span of the
    participation vectors of the previous order's poles within the frequency tolerance
    -- the MAC for an isolated mode, and independent of the (arbitrary) basis a repeated
    root comes out in.
    """
    return [np.zeros(poles[0].freq.size, int),
            *(_pair_status(prev, cur, tol_freq, tol_damp, tol_mac) for prev, cur in itertools.pairwise(poles))]


def _mpc(psi: np.ndarray) -> np.ndarray:
    """Modal phase collinearity of the columns of ``psi``: ``((l1 - l2) / (l1 + l2))^2``."""
    re, im = psi.real, psi.imag
    sxx, syy, sxy = (re * re).sum(0), (im * im).sum(0), (re * im).sum(0)
    tr = sxx + syy
    disc = np.sqrt((sxx - syy) ** 2 + 4 * sxy * sxy)
    return np.where(tr > 0, (disc / np.where(tr > 0, tr, 1.0)) ** 2, 1.0)


class ModeFit:
    """Result of :func:`fit_modes`: the stabilisation diagram, the selected poles and their shapes.

    Attributes
    ----------
    frf : Accelerance
        The FRFs in the band (what was fitted).
    quantity : str
        ``"accelerance"``, ``"mobility"`` or ``"receptance"``.
    poles : list of PoleSet
        pLSCF poles of every model order (the stabilisation diagram).
    status : list of ndarray
        Stability code of each pole (index into :data:`STATUS`).
    selected : list of (order index, pole index)
    lam, freq, zeta, L : ndarray
        Selected poles (refined; ``lam_plscf`` before refinement) (``freq`` undamped natural frequencies in Hz), participation
        factors (n_modes, n_in).
    shapes : ndarray (n_out, n_modes), complex
        LSFD mode shapes ``psi``; residues ``R_r = psi_r L_r^T``.
    lower, upper : ndarray (n_out, n_in)
        Residual terms (``LR s^q / s^2`` and ``UR s^q``).

    Examples
    --------
    >>> import numpy as np, dynmass as dm
    >>> true = dm.ModalModel([[1.0], [0.5]], [12.0], 0.01, dofs=[(1, 3), (2, 3)])
    >>> fit = dm.fit_modes(true.accelerance(np.linspace(5.0, 20.0, 600), inp=[(1, 3)]), orders=8)
    >>> fit.n_modes, round(float(fit.freq[0]), 6), round(float(fit.mpc[0]), 6)
    (1, 12.0, 1.0)
    """

    def __init__(self, frf: Accelerance, quantity: str, poles: list[PoleSet], status: list[np.ndarray],
                 tols: tuple[float, float, float], residuals: tuple[str, ...], refine: bool = True) -> None:
        self.frf, self.quantity, self.poles, self.status = frf, quantity, poles, status
        self.tols, self.residuals, self.refine = tols, residuals, refine
        self.selected: list[tuple[int, int]] = []
        self.lam = np.zeros(0, complex)
        self.L = np.zeros((0, frf.shape[2]), complex)
        self.shapes = np.zeros((frf.shape[1], 0), complex)
        self.lower = np.zeros(frf.shape[1:])
        self.upper = np.zeros(frf.shape[1:])

    # ------------------------------------------------------------- selection
    @property
    def orders(self) -> list[int]:
        """The model orders of the diagram."""
        return [p.order for p in self.poles]

    @property
    def freq(self) -> np.ndarray:
        """Undamped natural frequencies of the selected poles (Hz)."""
        return np.abs(self.lam) / (2 * np.pi)

    @property
    def zeta(self) -> np.ndarray:
        """Damping ratios of the selected poles."""
        return -self.lam.real / np.abs(self.lam) if self.lam.size else np.zeros(0)

    @property
    def n_modes(self) -> int:
        return int(self.lam.size)

    def __repr__(self) -> str:
        return (f"ModeFit({self.n_modes} modes {np.round(self.freq, 4).tolist()} Hz, "
                f"orders {self.orders[0]}..{self.orders[-1]}, {self.frf.shape[1]} outputs x {self.frf.shape[2]} references)")

    def _order_index(self, order: int | None) -> int:
        if order is None:
            return len(self.poles) - 1
        if order not in self.orders:
            raise ShapeError(f"order: expected one of the fitted model orders {self.orders[0]}..{self.orders[-1]}, got {order}")
        return self.orders.index(order)

    def auto_select(self, order: int | None = None, min_persistence: float = 0.25) -> ModeFit:
        """Select the fully stable poles of model ``order`` (default the highest) that persist.

        A pole is kept when its status is ``"stable"`` and a pole within the frequency and
        damping tolerances exists in at least ``min_persistence`` of the orders.  Two kept
        poles that agree in frequency, damping whose participation vector lies in the span of those
        already kept (to the vector tolerance) is the same mode seen twice: dropped.  Repeated roots (same
        frequency, independent participation) are both kept.
        """
        k = self._order_index(order)
        ps, tf, td, tv = self.poles[k], *self.tols
        cand = np.flatnonzero(self.status[k] == 4)
        keep: list[int] = []
        # orders holding a pole within the tolerances of each candidate: all orders' poles at once
        f_all, z_all = (np.concatenate([getattr(p, a) for p in self.poles] + [np.full(1, np.nan)]) for a in ("freq", "zeta"))  # NaN pad: never close
        starts = np.cumsum([0] + [p.freq.size for p in self.poles[:-1]])
        sizes = np.array([p.freq.size for p in self.poles])
        fc, zc = ps.freq[cand, None], ps.zeta[cand, None]
        close = (np.abs(f_all[None] - fc) <= tf * fc) & (np.abs(z_all[None] - zc) <= td * zc)
        hits = (np.logical_or.reduceat(close, starts, axis=1) & (sizes > 0)[None]).sum(axis=1)  # (n_cand,)
        for c, n_hit in zip(cand, hits):
            if n_hit < min_persistence * len(self.poles):
                continue
            near = [j for j in keep if abs(ps.freq[j] - ps.freq[c]) <= tf * ps.freq[c]]
            if _in_span(ps.L[c], ps.L[near]) < tv:
                keep.append(int(c))
        if not keep:
            raise PhysicsError(
                f"fit_modes: no stable pole persists at order {ps.order}; raise the orders, widen the tolerances or select manually"
            )
        return self._use([(k, j) for j in keep])

    def select(self, freqs: Any, order: int | None = None) -> ModeFit:
        """Manual selection: for each frequency (Hz) the nearest pole of model ``order``.

        A frequency given twice picks the two nearest poles (a repeated root).
        """
        k = self._order_index(order)
        ps = self.poles[k]
        want = np.atleast_1d(as_array(freqs, "freqs", ndim=(0, 1)))
        if want.size > ps.freq.size:
            raise ShapeError(f"freqs: {want.size} poles asked for, order {ps.order} has {ps.freq.size} in the band")
        picked: list[int] = []
        for f in want:
            dist = np.abs(ps.freq - f)
            dist[picked] = np.inf
            picked.append(int(np.argmin(dist)))
        return self._use([(k, j) for j in picked])

    def _use(self, sel: list[tuple[int, int]]) -> ModeFit:
        sel = sorted(sel, key=lambda kj: self.poles[kj[0]].freq[kj[1]])
        self.selected = sel
        self.lam = np.array([self.poles[k].lam[j] for k, j in sel])
        self.lam_plscf = self.lam.copy()
        self.L = np.array([self.poles[k].L[j] for k, j in sel])
        if self.refine and self.lam.size:
            groups = _clusters(np.abs(self.lam), self.tols[0] / 5)
            rep = np.array([self.lam[g].mean() for g in groups])
            rep = refine_poles(self.frf.freq, self.frf.data, rep, POWER[self.quantity])
            for g, lam in zip(groups, rep):
                self.lam[g] = lam
        self.shapes, self.lower, self.upper = lsfd(self.frf.freq, self.frf.data, self.lam, self.L, self.quantity, self.residuals)
        return self

    # ------------------------------------------------------------- results
    @property
    def residues(self) -> np.ndarray:
        """Residues ``R_r = psi_r L_r^T``: (n_modes, n_out, n_in)."""
        return self.shapes.T[:, :, None] * self.L[:, None, :]

    @property
    def mpc(self) -> np.ndarray:
        """Modal phase collinearity of each mode shape (1 = real mode)."""
        return _mpc(self.shapes)

    @property
    def mcf(self) -> np.ndarray:
        """Mode complexity factor ``1 - MPC`` (0 = real mode)."""
        return 1.0 - self.mpc

    def synthesize(self, freq: Any = None) -> Accelerance:
        """The fitted model's FRF (modes + residuals) on ``freq`` (default the fitted lines)."""
        f = self.frf.freq if freq is None else np.atleast_1d(as_array(freq, "freq", ndim=(0, 1)))
        h = synthesize(f, self.lam, self.L, self.shapes, self.lower, self.upper, self.quantity)
        return Accelerance(f, h, self.frf.out, self.frf.inp)

    def to_modal_model(self, driving_points: Any = None, repeated_tol: float = 2e-3) -> ModalModel:
        """Real-normalised, mass-scaled modes (unit generalised mass) from the driving points.

        For proportional damping the modal constant ``Q_r = 2 i w_d R_r`` is real and equals
        ``phi phi_ref^T`` (mass-normalised ``phi``).  Poles closer than ``repeated_tol``
        (relative frequency) form a cluster of ``m`` repeated roots; on the driving-point
        block ``Q_dd = Phi_d Phi_d^T`` (its ``m`` largest eigenpairs give ``Phi_d``) and
        ``Phi = Q_:d Phi_d (Phi_d^T Phi_d)^-1``.  The imaginary part of ``Q`` is dropped
        (see :attr:`mcf`).  Rows are the FRF outputs.

        Parameters
        ----------
        driving_points : sequence of DOF, optional
            Outputs that are also references (default: all such DOFs).
        repeated_tol : float
            Relative frequency gap below which poles are repeated roots.
        """
        if self.n_modes == 0:
            raise PhysicsError("to_modal_model: no pole selected; call auto_select() or select() first")
        dp = [d for d in self.frf.out if d in set(self.frf.inp)] if driving_points is None else list(as_dofs(driving_points, "driving_points"))
        if not dp:
            raise LabelError("driving_points: no output is also a reference, so the modes cannot be mass-scaled; measure a driving point")
        io_ = index_of(self.frf.out, dp, "driving_points", "the FRF outputs")
        ii = index_of(self.frf.inp, dp, "driving_points", "the FRF references")
        q = (2j * self.lam.imag[:, None, None] * self.residues).real  # (N, n_out, n_in)
        phi = np.zeros((self.frf.shape[1], self.n_modes))
        for members in _clusters(self.freq, repeated_tol):
            phi[:, members] = _scale_cluster(q[members].sum(axis=0), io_, ii, len(members), self.freq[members[0]])
        zeta = np.array(self.zeta)
        freq = np.array(self.freq)
        for members in _clusters(self.freq, repeated_tol):
            freq[members], zeta[members] = freq[members].mean(), zeta[members].mean()
        return ModalModel(phi, freq, zeta, None, self.frf.out)

    def write_uff(self, path: Any, nodes: Any = None, **kw: Any) -> Any:
        """Write :meth:`to_modal_model` as UFF 55 (via :func:`dynmass.io.write_modal_model`)."""
        from ..io.uff import write_modal_model

        return write_modal_model(path, self.to_modal_model(**kw), nodes=nodes, title="dynmass fit_modes")

    def plot_stabilization(self, ax: Any = None) -> PlotResult:
        """Stabilisation diagram over the FRF sum, a :class:`~dynmass.PlotResult` (axes ``"stabilization"``)."""
        from .plots import stabilization_plot

        return stabilization_plot(self, ax)


def _clusters(freq: np.ndarray, tol: float) -> list[list[int]]:
    """Groups of consecutive (sorted) frequencies closer than ``tol`` relative."""
    groups: list[list[int]] = []
    for i in np.argsort(freq):
        if groups and abs(freq[i] - freq[groups[-1][-1]]) <= tol * freq[i]:
            groups[-1].append(int(i))
        else:
            groups.append([int(i)])
    return groups


def _scale_cluster(q: np.ndarray, io_: np.ndarray, ii: np.ndarray, m: int, f: float) -> np.ndarray:
    """Mass-normalised shapes (n_out, m) of a cluster with modal constant ``q`` (n_out, n_in)."""
    qdd = q[np.ix_(io_, ii)]
    qdd = 0.5 * (qdd + qdd.T)
    if io_.size < m:
        raise PhysicsError(f"driving_points: {m} repeated roots at {f:.4g} Hz need at least {m} driving points, got {io_.size}")
    w, u = np.linalg.eigh(qdd)
    w, u = w[::-1][:m], u[:, ::-1][:, :m]
    if np.any(w <= 1e-9 * max(abs(w).max(), 1e-300)):
        raise PhysicsError(
            f"driving_points: the driving-point modal constant of the mode at {f:.4g} Hz is not positive "
            f"(eigenvalues {np.round(w, 12).tolist()}); the references do not excite it, or the FRF sign/quantity is wrong"
        )
    phi_d = u * np.sqrt(w)
    return q[:, ii] @ phi_d @ np.linalg.inv(phi_d.T @ phi_d)


def _as_band_frf(frf: Any, band: Any) -> tuple[Accelerance, float, float]:
    if isinstance(frf, DynamicMass) or not isinstance(frf, FRF):
        raise InputTypeError(f"frf: expected an Accelerance (or another FRF of responses per force), got {type(frf).__name__}")
    if band is None:
        fmin, fmax = float(frf.freq[frf.freq > 0][0]), float(frf.freq[-1])
    else:
        b = as_array(band, "band", shape=(2,))
        fmin, fmax = float(b[0]), float(b[1])
    if not 0 <= fmin < fmax:
        raise PhysicsError(f"band: expected (fmin, fmax) with 0 <= fmin < fmax in Hz, got ({fmin:g}, {fmax:g})")
    keep = (frf.freq >= fmin) & (frf.freq <= fmax) & (frf.freq > 0)
    if keep.sum() < 4:
        raise PhysicsError(f"band: ({fmin:g}, {fmax:g}) Hz holds {int(keep.sum())} lines of the FRF, at least 4 needed")
    return Accelerance(frf.freq[keep], frf.data[keep], frf.out, frf.inp), fmin, fmax


def fit_modes(
    frf: Any,
    band: Any = None,
    *,
    orders: Any = 40,
    quantity: str = "accelerance",
    select: str | None = "auto",
    tol_freq: float = 0.01,
    tol_damp: float = 0.05,
    tol_mac: float = 0.98,
    residuals: Any = ("lower", "upper"),
    min_persistence: float = 0.25,
    refine: bool = True,
) -> ModeFit:
    """Modes from FRFs: pLSCF (PolyMAX) poles over model orders, stabilisation, LSFD shapes.

    Parameters
    ----------
    frf : Accelerance (or MeasuredFRF)
        ``data[k, o, i]``: response ``o`` per unit force at reference ``i``.
    band : (fmin, fmax), optional
        Fit band in Hz (default all lines).  Poles outside are discarded.
    orders : int or sequence of int
        Model orders of the diagram (an int ``p`` means ``1..p``).  Order ``p`` has
        ``p n_in`` poles (``n_in`` references).
    quantity : {"accelerance", "mobility", "receptance"}
        What ``frf`` is (sets ``q`` in ``H = s^q x receptance`` and the residual forms).
    select : "auto" or None
        Select poles automatically (:meth:`ModeFit.auto_select`) or leave it to
        :meth:`ModeFit.select`.
    tol_freq, tol_damp, tol_mac
        Stabilisation tolerances between consecutive orders: relative frequency,
        relative damping, MAC of the participation vectors.
    residuals : sequence of {"lower", "upper"}
        Residual terms of the LSFD fit (out-of-band modes).
    min_persistence : float
        Fraction of the orders in which an automatically selected pole must appear.
    refine : bool
        Refine the selected poles by output-error least squares on the lines around
        each (:mod:`dynmass.survey.refine`); the pLSCF values stay in ``lam_plscf``.

    Returns
    -------
    ModeFit

    Notes
    -----
    Poles: ``H_o = B_o(z) A(z)^-1``, ``z = exp(i w dt)`` (see :mod:`dynmass.survey.polymax`);
    shapes: ``H = sum_r psi_r L_r^T s^q / (s - lambda_r) + c.c. + LR s^q / s^2 + UR s^q``.

    Examples
    --------
    >>> import numpy as np, dynmass as dm
    >>> true = dm.ModalModel(np.eye(2), [10.0, 25.0], [0.02, 0.03], dofs=[(1, 1), (2, 1)])
    >>> frf = true.accelerance(np.linspace(2.0, 40.0, 800))
    >>> fit = dm.fit_modes(frf, band=(5.0, 35.0), orders=12)
    >>> np.round(fit.freq, 6).tolist(), np.round(fit.zeta, 6).tolist()
    ([10.0, 25.0], [0.02, 0.03])
    >>> mm = fit.to_modal_model()
    >>> bool(np.allclose(np.abs(mm.shapes), np.eye(2), atol=1e-6))
    True
    """
    band_frf, fmin, fmax = _as_band_frf(frf, band)
    if quantity not in POWER:
        raise InputTypeError(f"quantity: expected one of {sorted(POWER)}, got {quantity!r}")
    res = tuple(residuals)
    if any(r not in ("lower", "upper") for r in res):
        raise InputTypeError(f"residuals: expected a subset of ('lower', 'upper'), got {residuals!r}")
    if isinstance(orders, (int, np.integer)):
        orders = list(range(1, int(orders) + 1))
    order_list = sorted({int(o) for o in np.atleast_1d(as_array(orders, "orders", ndim=(0, 1)))})
    if order_list[0] < 1:
        raise ShapeError(f"orders: model orders must be >= 1, got {order_list[0]}")
    n_f, n_out, n_in = band_frf.shape
    if n_f * n_out < (order_list[-1] + 1) * n_in:
        warnings.warn(f"orders: order {order_list[-1]} has more unknowns than the {n_f} lines x {n_out} outputs constrain", stacklevel=2)
    poles = plscf(band_frf.freq, band_frf.data, order_list, fmin, fmax)
    status = _stability(poles, tol_freq, tol_damp, tol_mac)
    fit = ModeFit(band_frf, quantity, poles, status, (tol_freq, tol_damp, tol_mac), res, bool(refine))
    if select == "auto":
        fit.auto_select(min_persistence=min_persistence)
    elif select is not None:
        raise InputTypeError(f"select: expected 'auto' or None, got {select!r}")
    return fit
