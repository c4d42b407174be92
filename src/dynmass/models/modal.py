"""Structure known by its normal modes (free, constrained or measured): Appendix Eq. A1-A12, 34."""

from __future__ import annotations

from typing import Any

import numpy as np

from .._validate import as_array, as_freq, check_allocation, check_symmetric, per_mode, solve_lines, truncation_mask
from ..dofs import DOF, as_dofs, index_of
from ..errors import InputTypeError, LabelError, PhysicsError, ShapeError
from ..frf import Accelerance, DynamicMass
from ._kernel import chunk_rows, modal_sum

__all__ = ["ModalModel", "RIGID_OMEGA2", "rigid_cutoff"]

#: default rigid-body rule: a mode with ``omega_n^2 < RIGID_OMEGA2`` (rad^2/s^2) is rigid --
#: pyyeti's (``pyyeti.nastran.op2.rdnas2cam`` counts ``lambda < 0.005`` as rigid-body modes,
#: its ODE solvers take ``|k| < 0.005`` of mass-normalised modes), i.e. below 0.01125 Hz
RIGID_OMEGA2 = 0.005


def rigid_cutoff(rigid_below: Any = None) -> float:
    """The frequency in Hz below which a mode is rigid: ``rigid_below``, or by default
    ``sqrt(RIGID_OMEGA2) / (2 pi)`` = 0.01125 Hz; ``0`` keeps only exact zeros rigid.

    Examples
    --------
    >>> round(rigid_cutoff(), 5), rigid_cutoff(0)
    (0.01125, 0.0)
    """
    if rigid_below is None:
        return float(np.sqrt(RIGID_OMEGA2) / (2 * np.pi))
    if isinstance(rigid_below, (bool, np.bool_)):
        raise InputTypeError(f"rigid_below: expected a frequency in Hz (>= 0) or None, got {rigid_below!r}")
    cut = float(as_array(rigid_below, "rigid_below", ndim=0))
    if cut < 0:
        raise PhysicsError(f"rigid_below: expected a frequency >= 0 Hz (0 = only exact zeros are rigid), got {cut:g}")
    return cut


class ModalModel:
    """Normal-mode model: ``a_u = V_u Y(w) V_F^T F`` (Eq. A5).

    Parameters
    ----------
    shapes : array_like (n_dof, N)
        Mode shapes, rows labelled by ``dofs``.
    freq : array_like (N,)
        Natural frequencies in Hz; 0 marks a rigid-body mode (term ``phi phi^T / mu``,
        Eq. 34).
    zeta : float or array_like (N,)
        Modal damping ratios (>= 0).
    gen_mass : float or array_like (N,), optional
        Generalised masses (> 0), default 1.
    dofs : sequence of (node, component)
        Labels of the rows of ``shapes``.
    damping : array_like (N, N), optional
        Full generalised damping matrix ``B`` (non-proportional damping, e.g. from a
        modal combination).  Replaces ``2 mu zeta w_n`` on the diagonal; the response
        then needs one ``N x N`` solve per line.
    rigid_below : float, optional
        Modes with ``freq < rigid_below`` (Hz) are rigid-body modes: their frequency is
        set to exactly 0.  A free-free eigen-solution (every real Nastran run) gives its
        rigid-body modes as 1e-5..1e-3 Hz; counted as elastic they would make the 0 Hz
        accelerance 0 and the dynamic mass singular.  Default (``None``): pyyeti's rule
        ``omega_n^2 < 0.005 rad^2/s^2`` (:data:`RIGID_OMEGA2`, below 0.01125 Hz); ``0``:
        only exact zeros are rigid.  The frequencies as given stay in ``freq_given``.

    Notes
    -----
    ``Y_n = w^2 / (mu_n (w^2 - w_n^2 - 2 i zeta_n w w_n))`` (Eq. A9); with a full
    damping matrix ``Y = w^2 (w^2 mu - i w B - gamma)^-1``.

    Examples
    --------
    >>> import numpy as np, dynmass as dm
    >>> mm = dm.ModalModel([[1.0]], [0.0], 0.0, gen_mass=4.0, dofs=[(1, 1)])   # rigid 4 kg
    >>> complex(mm.dynamic_mass([1.0, 10.0]).data[1, 0, 0])
    (4+0j)
    """

    def __init__(
        self, shapes: Any, freq: Any, zeta: Any = 0.0, gen_mass: Any = None, dofs: Any = None, damping: Any = None,
        *, rigid_below: Any = None,
    ) -> None:
        self.shapes = as_array(shapes, "shapes", ndim=2)
        n_dof, n = self.shapes.shape
        given = np.atleast_1d(as_array(freq, "freq", ndim=(0, 1)))
        if given.shape != (n,):
            raise ShapeError(f"freq: expected {n} natural frequencies (columns of shapes), got shape {given.shape}")
        if np.any(given < 0):
            raise PhysicsError(f"freq: natural frequencies must be >= 0 Hz, got {given.min():g}")
        self.rigid_below = rigid_cutoff(rigid_below)
        self.freq_given = given
        self.freq = np.where(given < self.rigid_below, 0.0, given)
        self.zeta = per_mode(zeta, n, "zeta", default=0.0)
        self.gen_mass = per_mode(gen_mass, n, "gen_mass", default=1.0, positive=True)
        if dofs is None:
            raise LabelError("dofs: the DOF labels of the rows of shapes are required")
        self.dofs = as_dofs(dofs, "dofs")
        if len(self.dofs) != n_dof:
            raise ShapeError(f"dofs: expected {n_dof} labels (rows of shapes), got {len(self.dofs)}")
        if damping is None:
            self.damping = None
        else:
            b = as_array(damping, "damping", shape=(n, n))
            check_symmetric(b, "damping")
            if np.linalg.eigvalsh(0.5 * (b + b.T))[0] < -1e-9 * max(1.0, float(np.abs(b).max())):
                raise PhysicsError("damping: the generalised damping matrix must be positive semi-definite")
            self.damping = b

    @property
    def n_modes(self) -> int:
        """Number of modes (rigid-body modes included)."""
        return self.shapes.shape[1]

    @property
    def rigid(self) -> np.ndarray:
        """Boolean mask of the rigid-body modes (frequency 0 after the ``rigid_below`` rule)."""
        return self.freq == 0

    def __repr__(self) -> str:
        nr = int(self.rigid.sum())
        return (
            f"ModalModel({self.n_modes} modes ({nr} rigid), {len(self.dofs)} DOFs, "
            f"{self.freq.max():.4g} Hz max{', full damping' if self.damping is not None else ''})"
        )

    def _rows(self, labels: Any, name: str) -> tuple[np.ndarray, tuple[DOF, ...]]:
        if labels is None:
            return np.arange(len(self.dofs)), self.dofs
        idx = index_of(self.dofs, labels, name, "the modal model", nonempty=True)
        return idx, tuple(self.dofs[i] for i in idx)

    def accelerance(self, freq: Any, out: Any = None, inp: Any = None) -> Accelerance:
        """Accelerance ``V_u Y(w) V_F^T`` (Eq. A5, with rigid modes as in Eq. 34).

        ``out`` are the response DOFs (default all), ``inp`` the force DOFs (default ``out``).
        """
        f = as_freq(freq)
        io_, out_l = self._rows(out, "out")
        ii, inp_l = self._rows(inp if inp is not None else out, "inp")
        vu, vf = self.shapes[io_], self.shapes[ii]
        check_allocation(
            16.0 * f.size * io_.size * ii.size,
            f"freq, out, inp: the accelerance ({f.size} lines x {io_.size} outputs x {ii.size} inputs, complex)",
            "ask for fewer out / inp DOFs (default: all) or fewer lines",
        )
        if self.damping is None:
            data = modal_sum(f, self.freq, self.zeta, self.gen_mass, vu, vf)
        else:
            data = self._full_damping(f, vu, vf)
        return Accelerance(f, data, out_l, inp_l)

    def _full_damping(self, f: np.ndarray, vu: np.ndarray, vf: np.ndarray) -> np.ndarray:
        if np.any(f == 0):
            raise PhysicsError("freq: 0 Hz is not supported with a full damping matrix; start above 0")
        n = self.n_modes
        mu = np.diag(self.gen_mass)
        gam = np.diag(self.gen_mass * (2 * np.pi * self.freq) ** 2)
        out = np.empty((f.size, vu.shape[0], vf.shape[0]), complex)
        step = chunk_rows(f.size, 16 * n * (n + vf.shape[0]))
        for s in range(0, f.size, step):
            w = 2 * np.pi * f[s : s + step, None, None]
            assert self.damping is not None
            z = w * w * mu - 1j * w * self.damping - gam
            rhs = np.broadcast_to(vf.T.astype(complex), (w.shape[0], n, vf.shape[0]))
            x = solve_lines(z, rhs, f[s : s + step], "the modal impedance")
            out[s : s + step] = vu @ (w * w * x)
        return out

    def dynamic_mass(self, freq: Any, out: Any = None, inp: Any = None) -> DynamicMass:
        """Dynamic mass ``[V_u Y(w) V_F^T]^-1`` (Eq. A12); needs as many ``out`` as ``inp`` DOFs."""
        a = self.accelerance(freq, out, inp)
        if len(a.out) != len(a.inp):
            raise ShapeError(
                f"dynamic_mass: needs as many response DOFs (out: {len(a.out)}) as force DOFs (inp: {len(a.inp)})"
            )
        return a.inv()

    def mass_normalized(self) -> ModalModel:
        """Same model with unit generalised masses."""
        s = 1.0 / np.sqrt(self.gen_mass)
        damping = None if self.damping is None else self.damping * s[:, None] * s[None, :]
        return ModalModel(self.shapes * s, self.freq, self.zeta, None, self.dofs, damping, rigid_below=self.rigid_below)

    def truncate(self, fmax: float | None = None, n_modes: int | None = None) -> ModalModel:
        """Keep the modes with ``freq <= fmax`` and/or the first ``n_modes`` (rigid modes always kept)."""
        keep = truncation_mask(self.freq, fmax, n_modes, self.rigid)
        damping = None if self.damping is None else self.damping[np.ix_(keep, keep)]
        return ModalModel(
            self.shapes[:, keep], self.freq[keep], self.zeta[keep], self.gen_mass[keep], self.dofs, damping,
            rigid_below=self.rigid_below,
        )

    def sel(self, dofs: Any) -> ModalModel:
        """The same modes seen at a subset of the DOFs."""
        idx, labels = self._rows(dofs, "dofs")
        return ModalModel(self.shapes[idx], self.freq, self.zeta, self.gen_mass, labels, self.damping, rigid_below=self.rigid_below)
