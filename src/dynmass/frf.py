"""Frequency-response containers: dynamic mass and accelerance.

Both hold ``freq`` (Hz, 1-D, strictly increasing), ``data`` of shape
``(n_freq, n_out, n_in)`` complex128, and the DOF labels ``out`` and ``inp``.

* :class:`DynamicMass` ``M(w)``: ``F = M(w) a`` (paper Eq. 5) -- ``out`` labels the
  forces, ``inp`` the accelerations.
* :class:`Accelerance` ``A(w)``: ``a = A(w) F`` (paper Eq. A5) -- ``out`` labels the
  accelerations, ``inp`` the forces.

``DynamicMass + DynamicMass`` aligns by label and adds at shared DOFs: the paper's
coupling of substructures at a common interface (Eq. 19-22).  ``Accelerance.attach``
is the general coupling when the system is known by its accelerance (a modal survey
with fewer modes than DOFs, or a drive away from the interface).

Examples
--------
>>> import numpy as np, dynmass as dm
>>> f = np.array([1.0, 10.0])
>>> m = dm.DynamicMass(f, np.full((2, 1, 1), 2.0 + 0j), [(1, 3)], [(1, 3)])
>>> complex((m + m).data[0, 0, 0])
(4+0j)
>>> complex(m.inv().data[1, 0, 0])
(0.5+0j)
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import TYPE_CHECKING, Any, TypeVar

import numpy as np

from ._plotting import PlotResult, new_axes
from ._validate import as_array, as_freq, solve_lines
from .dofs import DOF, as_dofs, format_dof, index_of
from .errors import FrequencyGridError, InputTypeError, LabelError, PhysicsError, ShapeError

if TYPE_CHECKING:  # pragma: no cover
    import xarray

__all__ = ["FRF", "DynamicMass", "Accelerance", "check_same_grid"]

T = TypeVar("T", bound="FRF")


def check_same_grid(f1: np.ndarray, f2: np.ndarray, what: str = "frequency grids", rtol: float = 1e-9) -> None:
    """Raise :class:`FrequencyGridError` unless the two grids are the same lines."""
    if f1.shape != f2.shape or not np.allclose(f1, f2, rtol=rtol, atol=0.0):
        n1, n2 = f1.size, f2.size
        raise FrequencyGridError(
            f"{what} differ: {n1} lines {f1[0]:g}..{f1[-1]:g} Hz vs {n2} lines {f2[0]:g}..{f2[-1]:g} Hz; "
            "evaluate both models on the same freq"
        )


class FRF:
    """Common base of :class:`DynamicMass` and :class:`Accelerance`.

    Parameters
    ----------
    freq : array_like, shape (n_f,)
        Frequency lines in Hz, strictly increasing, >= 0.
    data : array_like, shape (n_f, n_out, n_in)
        Complex values, frequency first.
    out, inp : sequence of (node, component)
        DOF labels of the rows and columns.
    """

    kind = "frf"
    units = ""

    def __init__(self, freq: Any, data: Any, out: Any, inp: Any) -> None:
        self.freq = as_freq(freq, "freq")
        d = as_array(data, "data", complex_ok=True, ndim=(2, 3))
        if d.ndim == 2:  # single line given as a matrix
            d = d[None]
        self.data = np.ascontiguousarray(d, dtype=np.complex128)
        self.out = as_dofs(out, "out")
        self.inp = as_dofs(inp, "inp")
        want = (self.freq.size, len(self.out), len(self.inp))
        if self.data.shape != want:
            raise ShapeError(
                f"data: expected shape (n_freq, n_out, n_in) = {want} from freq, out and inp, "
                f"got {self.data.shape}"
            )

    # ------------------------------------------------------------------ basics
    @property
    def shape(self) -> tuple[int, int, int]:
        """``(n_freq, n_out, n_in)``."""
        return self.data.shape  # type: ignore[return-value]

    @property
    def is_square(self) -> bool:
        """True when the outputs are the inputs, in the same order (``inv`` needs it)."""
        return self.out == self.inp

    def _new(self: T, data: np.ndarray, out: Sequence[DOF] | None = None, inp: Sequence[DOF] | None = None) -> T:
        obj = object.__new__(type(self))
        obj.freq = self.freq
        obj.data = data
        obj.out = tuple(self.out if out is None else out)
        obj.inp = tuple(self.inp if inp is None else inp)
        return obj

    def __repr__(self) -> str:
        f = self.freq
        rng = f"{f[0]:g}..{f[-1]:g} Hz" if f.size else "empty"
        return (
            f"{type(self).__name__}({f.size} lines {rng}, out={len(self.out)} DOFs, "
            f"inp={len(self.inp)} DOFs)"
        )

    def copy(self: T) -> T:
        """A copy with its own ``data`` (the grid and the labels are shared: dynmass never changes them in place)."""
        return self._new(self.data.copy())

    def sel(self: T, out: Any = None, inp: Any = None) -> T:
        """Sub-block by labels (``None`` keeps all).  Order follows the labels given.

        Note that a sub-block of a dynamic mass is not the dynamic mass of a reduced
        system; use :meth:`FEModel.dynamic_mass` or invert an accelerance sub-block.
        """
        io_ = slice(None) if out is None else index_of(self.out, out, "out", f"this {type(self).__name__}", nonempty=True)
        ii = slice(None) if inp is None else index_of(self.inp, inp, "inp", f"this {type(self).__name__}", nonempty=True)
        data = self.data[:, io_][:, :, ii]
        new_out = self.out if out is None else as_dofs(out, "out")
        new_inp = self.inp if inp is None else as_dofs(inp, "inp")
        return self._new(np.ascontiguousarray(data), new_out, new_inp)

    def relabel(self: T, nodes: dict[int, int]) -> T:
        """Same data with node ids renamed, e.g. ``{1: 13}`` (components kept).

        Used to place a substructure's interface node on the node of the structure it
        is attached to.
        """
        if not isinstance(nodes, Mapping):
            raise InputTypeError(f"nodes: expected a dict {{old_node: new_node}}, got {type(nodes).__name__}")

        def is_id(x: Any) -> bool:
            if isinstance(x, bool):
                return False
            return isinstance(x, (int, np.integer)) or (isinstance(x, (float, np.floating)) and float(x).is_integer())

        bad = [(k, v) for k, v in nodes.items() if not (is_id(k) and is_id(v))]
        if bad:
            raise LabelError(f"nodes: node ids must be integers, got {bad[0][0]!r}: {bad[0][1]!r}")
        ren = {int(k): int(v) for k, v in nodes.items()}
        out = as_dofs([(ren.get(n, n), c) for n, c in self.out], "out")
        inp = as_dofs([(ren.get(n, n), c) for n, c in self.inp], "inp")
        return self._new(self.data, out, inp)

    def sel_freq(self: T, fmin: float | None = None, fmax: float | None = None) -> T:
        """Lines with ``fmin <= f <= fmax`` (at least one line must remain)."""
        keep = np.ones(self.freq.size, bool)
        bounds = {}
        for name, val in (("fmin", fmin), ("fmax", fmax)):
            if val is not None:
                bounds[name] = float(as_array(val, name, ndim=0))
        if "fmin" in bounds:
            keep &= self.freq >= bounds["fmin"]
        if "fmax" in bounds:
            keep &= self.freq <= bounds["fmax"]
        if not keep.any():
            rng = f"{self.freq[0]:g}..{self.freq[-1]:g} Hz" if self.freq.size else "no lines"
            raise FrequencyGridError(
                f"fmin, fmax: no frequency line lies in [{bounds.get('fmin', -np.inf):g}, {bounds.get('fmax', np.inf):g}] Hz "
                f"(this {type(self).__name__} has {rng}); widen the band"
            )
        obj = self._new(self.data[keep])
        obj.freq = self.freq[keep]
        return obj

    def __getitem__(self, key: tuple[Any, Any]) -> np.ndarray:
        """``frf[out_label, inp_label]`` -> the (n_f,) complex curve."""
        if not (isinstance(key, tuple) and len(key) == 2):
            raise InputTypeError("index: use frf[(node, comp), (node, comp)]")
        i = index_of(self.out, [key[0]], "out")[0]
        j = index_of(self.inp, [key[1]], "inp")[0]
        return self.data[:, i, j]

    # ---------------------------------------------------------------- algebra
    def _check_like(self, other: Any, op: str) -> None:
        if type(other) is not type(self):
            raise InputTypeError(
                f"{op}: both operands must be {type(self).__name__}, got {type(other).__name__}"
            )
        check_same_grid(self.freq, other.freq, f"{op}: the frequency grids")

    def __mul__(self: T, k: Any) -> T:
        if not np.isscalar(k) or isinstance(k, (bool, np.bool_, str, bytes)):
            raise InputTypeError(f"*: a {type(self).__name__} can be scaled by a number, got {type(k).__name__} {k!r}")
        factor = complex(k)  # type: ignore[arg-type]
        if not np.isfinite(factor):
            raise PhysicsError(f"*: the scale factor must be finite, got {k!r} (it would make every value NaN or inf)")
        return self._new(self.data * factor)

    __rmul__ = __mul__

    def __neg__(self: T) -> T:
        return self._new(-self.data)

    def _inverse(self, cls: type[FRF]) -> FRF:
        if len(self.out) != len(self.inp):
            raise ShapeError(
                f"inv: only a square {type(self).__name__} can be inverted, got {len(self.out)} outputs and "
                f"{len(self.inp)} inputs"
            )
        n = len(self.out)
        eye = np.broadcast_to(np.eye(n, dtype=complex), self.data.shape)
        inv = solve_lines(self.data, eye, self.freq, f"{type(self).__name__}.inv: the matrix")
        obj = object.__new__(cls)
        obj.freq, obj.data, obj.out, obj.inp = self.freq, inv, self.inp, self.out
        return obj

    # ------------------------------------------------------------------ export
    def to_xarray(self) -> xarray.DataArray:
        """As an :class:`xarray.DataArray` with dims ``freq``, ``out``, ``inp``.

        DOF labels become integer coordinates ``out_node``, ``out_component``,
        ``inp_node``, ``inp_component``; the array stays complex.
        """
        import xarray as xr

        on, oc = (np.array([d[k] for d in self.out], dtype=np.int64) for k in (0, 1))
        inn, ic = (np.array([d[k] for d in self.inp], dtype=np.int64) for k in (0, 1))
        return xr.DataArray(
            self.data,
            dims=("freq", "out", "inp"),
            coords={
                "freq": ("freq", self.freq, {"units": "Hz"}),
                "out_node": ("out", on),
                "out_component": ("out", oc),
                "inp_node": ("inp", inn),
                "inp_component": ("inp", ic),
            },
            name=self.kind,
            attrs={"kind": self.kind, "units": self.units, "convention": "exp(-i w t) Fourier, Re(X exp(i w t))"},
        )

    @classmethod
    def from_xarray(cls: type[T], da: xarray.DataArray) -> T:
        """Inverse of :meth:`to_xarray`."""
        out = list(zip(da["out_node"].values.tolist(), da["out_component"].values.tolist()))
        inp = list(zip(da["inp_node"].values.tolist(), da["inp_component"].values.tolist()))
        return cls(da["freq"].values, da.transpose("freq", "out", "inp").values, out, inp)

    def plot(self, pairs: Sequence[tuple[DOF, DOF]] | None = None, ax: Any = None, label: str | None = None) -> PlotResult:
        """Magnitude (log-log) and phase (deg) against Hz.

        Parameters
        ----------
        pairs : list of (out_label, inp_label), optional
            Curves to draw; default the diagonal of a square FRF, else up to 12 entries.
        ax : pair of matplotlib axes, optional
            Draw into these (magnitude, phase) instead of a new figure.

        Returns
        -------
        PlotResult
            Figure ``"frf"``, axes ``"frf/magnitude"`` and ``"frf/phase"``, the lines by
            ``"frf/magnitude/<label>"``.
        """
        if pairs is None:
            if len(self.out) == len(self.inp):
                pairs = list(zip(self.out, self.inp))
            else:
                pairs = [(o, i) for o in self.out for i in self.inp][:12]
        fig, (am, ap) = new_axes(ax, 2, nrows=2, sharex=True, figsize=(8, 6), height_ratios=(2, 1))
        f = self.freq
        for o, i in pairs:
            y = self[o, i]
            lab = label or f"{format_dof(o)} / {format_dof(i)}"
            pos = f > 0
            am.loglog(f[pos], np.abs(y[pos]) + 1e-300, label=lab)
            ap.semilogx(f[pos], np.degrees(np.angle(y[pos])), label=lab)
        am.set_ylabel(f"|{self.kind}| [{self.units}]")
        ap.set_ylabel("phase [deg]")
        ap.set_xlabel("frequency [Hz]")
        am.grid(True, which="both", alpha=0.3)
        ap.grid(True, which="both", alpha=0.3)
        if len(pairs) <= 12:
            am.legend(fontsize="small")
        return PlotResult.of({"frf": fig}, {"frf/magnitude": am, "frf/phase": ap})


class DynamicMass(FRF):
    """Dynamic (apparent) mass ``M(w)`` with ``F = M(w) a`` (paper Eq. 4-5, 11, A12).

    ``out`` labels the forces, ``inp`` the accelerations; for a substructure seen from
    its interface both are the interface DOFs.

    ``M1 + M2`` and ``M1 - M2`` align by label: the result spans the union of the DOFs
    and shared DOFs add -- coupling and uncoupling at a common interface (Eq. 20-22).

    Examples
    --------
    >>> import numpy as np, dynmass as dm
    >>> body = dm.RigidBody(10.0, cg=(0, 0, 0.1), inertia=np.eye(3))
    >>> S = body.dynamic_mass([1.0, 2.0])
    >>> float(S.data[0, 0, 0].real)
    10.0
    """

    kind = "dynamic_mass"
    units = "kg"

    def _combine(self, other: DynamicMass, sign: float, op: str) -> DynamicMass:
        self._check_like(other, op)
        out = list(self.out) + [d for d in other.out if d not in set(self.out)]
        inp = list(self.inp) + [d for d in other.inp if d not in set(self.inp)]
        data = np.zeros((self.freq.size, len(out), len(inp)), complex)
        data[:, : len(self.out), : len(self.inp)] = self.data
        io_ = index_of(out, other.out, "out")
        ii = index_of(inp, other.inp, "inp")
        data[:, io_[:, None], ii[None, :]] += sign * other.data
        return self._new(data, out, inp)

    def __add__(self, other: DynamicMass) -> DynamicMass:
        return self._combine(other, 1.0, "+")

    def __sub__(self, other: DynamicMass) -> DynamicMass:
        return self._combine(other, -1.0, "-")

    def inv(self) -> Accelerance:
        """The accelerance ``A = M^-1`` (square only); singular lines raise, naming the frequency."""
        return self._inverse(Accelerance)  # type: ignore[return-value]

    def expand(self, labels: Sequence[DOF]) -> DynamicMass:
        """Zero-padded onto ``labels`` (a superset of its DOFs), in that order."""
        labels = as_dofs(labels, "labels")
        io_ = index_of(labels, self.out, "labels")
        ii = index_of(labels, self.inp, "labels")
        data = np.zeros((self.freq.size, len(labels), len(labels)), complex)
        data[:, io_[:, None], ii[None, :]] = self.data
        return self._new(data, labels, labels)


class Accelerance(FRF):
    """Accelerance ``A(w)`` with ``a = A(w) F`` (paper Eq. A5).

    ``out`` labels the accelerations, ``inp`` the forces.  A system known by its
    accelerance is coupled to another substructure with :meth:`attach`.

    Examples
    --------
    >>> import numpy as np, dynmass as dm
    >>> f = np.array([1.0, 10.0])
    >>> a = dm.Accelerance(f, np.full((2, 1, 1), 0.5 + 0j), [(1, 3)], [(1, 3)])   # a 2 kg rigid mass
    >>> complex(a.inv().data[0, 0, 0])
    (2+0j)
    """

    kind = "accelerance"
    units = "1/kg"

    def inv(self) -> DynamicMass:
        """The dynamic mass ``M = A^-1`` (square only, Eq. A12)."""
        return self._inverse(DynamicMass)  # type: ignore[return-value]

    def attach(self, dS: DynamicMass, *, return_forces: bool = False) -> Any:
        """Accelerance after a substructure of dynamic mass ``dS`` is attached.

        ``A' = A - A[:, b] dS (I + A[b, b] dS)^-1 A[b, :]``, with ``b`` the DOFs of
        ``dS`` (they must be among this accelerance's outputs *and* inputs).  Only the
        small ``(n_b, n_b)`` system is solved per line -- no full accelerance is
        inverted, so a modal model with fewer modes than DOFs works.  Attaching
        ``-S`` removes a part of dynamic mass ``S`` (uncoupling; the paper's Eq. 22 is
        ``A.attach(S2 - S1)``).

        Parameters
        ----------
        dS : DynamicMass
            Square dynamic mass (``out == inp``) on the same frequency grid.
        return_forces : bool
            Also return the interface force on the attached part per unit input,
            ``f_b = dS a_b``, as an FRF of shape (n_f, n_b, n_in).

        Returns
        -------
        Accelerance, or (Accelerance, ndarray) with ``return_forces``.

        Examples
        --------
        >>> import numpy as np, dynmass as dm
        >>> f = np.array([5.0, 50.0])
        >>> m1 = dm.DynamicMass(f, np.full((2, 1, 1), 2.0 + 0j), [(1, 3)], [(1, 3)])
        >>> m2 = dm.DynamicMass(f, np.full((2, 1, 1), 3.0 + 0j), [(1, 3)], [(1, 3)])
        >>> round(complex(m1.inv().attach(m2).data[0, 0, 0]).real, 12)   # 1 / (2 + 3)
        0.2
        """
        if not isinstance(dS, DynamicMass):
            raise InputTypeError(f"dS: expected a DynamicMass, got {type(dS).__name__}")
        if dS.out != dS.inp:
            raise LabelError("dS: the attached dynamic mass must be square with out == inp labels")
        check_same_grid(self.freq, dS.freq, "attach: the frequency grids of the accelerance and dS")
        missing_o = [d for d in dS.inp if d not in set(self.out)]
        missing_i = [d for d in dS.inp if d not in set(self.inp)]
        if missing_o or missing_i:
            raise LabelError(
                "attach: the accelerance must contain the DOFs of dS among its outputs and inputs; "
                f"missing from outputs: {missing_o}, missing from inputs: {missing_i}"
            )
        bo = index_of(self.out, dS.inp, "dS")
        bi = index_of(self.inp, dS.inp, "dS")
        a_b_all = self.data[:, bo, :]  # (n_f, n_b, n_in)
        a_all_b = self.data[:, :, bi]  # (n_f, n_out, n_b)
        a_bb = a_b_all[:, :, bi]
        n_b = bo.size
        lhs = np.eye(n_b) + a_bb @ dS.data
        x = solve_lines(lhs, a_b_all, self.freq, "attach: the coupled interface system (I + A_bb dS)")
        forces = dS.data @ x  # force on the attached part per unit input
        new = self._new(self.data - a_all_b @ forces)
        if return_forces:
            return new, forces
        return new
