"""Coupling and uncoupling of substructures (paper Eq. 13-22), LM-FBS and modal combination.

Four routes, one physics -- Newton's law ``F = M(w) a`` at the interfaces:

* **Impedance form** (Eq. 17-22): dynamic masses at the same DOFs add.
  :func:`couple` sums them and checks that they really share interface DOFs;
  :func:`uncouple` subtracts a part (``M2 = M1 - S1 + S2``, Eq. 22, is
  ``couple(uncouple(M1, S1), S2)``).
* **Accelerance form**: :meth:`dynmass.Accelerance.attach` attaches a dynamic mass to a
  system known by its accelerance (a modal survey with fewer modes than DOFs, a drive
  away from the interface); uncoupling is attaching a negative dynamic mass.
* **Lagrange-multiplier frequency-based substructuring** (:func:`lmfbs`): several
  substructures known by their accelerances, compatibility given as pairs of DOF labels;
  decoupling by including the part to remove with its accelerance negated.
* **Modal combination** (:func:`combine_modes`): undamped modes of a surveyed shaker
  (fixture mass removed) combined with a Craig-Bampton specimen, the non-proportional
  damping kept as a full matrix -- the plant of the time-domain simulation.

:func:`interface_forces` gives the force between the parts for any coupled solution.

Conventions (SPEC section 1): Hz at the API, ``exp(-i w t)`` Fourier, DOF labels
``(node, component)``, frequency-first arrays.

Examples
--------
>>> import numpy as np, dynmass as dm
>>> f = np.array([2.0, 20.0])
>>> a = dm.DynamicMass(f, np.full((2, 1, 1), 2.0 + 0j), [(1, 3)], [(1, 3)])
>>> b = dm.DynamicMass(f, np.full((2, 1, 1), 3.0 + 0j), [(1, 3)], [(1, 3)])
>>> total = dm.couple(a, b)
>>> total.interface, complex(total.data[0, 0, 0])
(((1, 3),), (5+0j))
>>> complex(dm.uncouple(total, b).data[1, 0, 0])
(2+0j)
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np
import scipy.linalg as sla

from ._validate import as_array, as_freq, check_symmetric, count, solve_lines, truncation_mask
from .dofs import DOF, as_dofs, format_dof, index_of
from .errors import InputTypeError, LabelError, PhysicsError, ShapeError
from .frf import FRF, Accelerance, DynamicMass, check_same_grid
from .models.cantilever import CraigBampton
from .models.modal import ModalModel
from .models.rigid import RigidBody, check_rigid_body_mass

__all__ = [
    "CombinedModes",
    "ForceTransmissibility",
    "check_passive",
    "combine_modes",
    "couple",
    "interface_forces",
    "lmfbs",
    "uncouple",
]

#: a DOF whose row and column fall below this fraction of their size in ``total`` is
#: taken as belonging to the removed part only (dropped by :func:`uncouple`)
UNCOUPLE_DROP_RTOL = 1e-10


#: a quasi-static mass eigenvalue below ``-PASSIVE_RTOL`` times the reference scale is
#: negative beyond round-off (a difference of two computed dynamic masses: ~1e-12)
PASSIVE_RTOL = 1e-8
#: the mass-plus-spring fit ``S = M - G / w^2`` through two lines must predict the third
#: to this fraction of its size, else the lines are not quasi-static and are not judged
QUASI_STATIC_FIT = 1e-3


class ForceTransmissibility(FRF):
    """Interface force per unit input force, (n_f, n_interface, n_in), in N/N.

    ``out`` labels the interface DOFs where the force acts (on the part named in the
    call that made it), ``inp`` the input forces of the coupled system.
    """

    kind = "force_transmissibility"
    units = "N/N"


# ----------------------------------------------------------------------------- helpers
def _short(labels: Sequence[DOF], n: int = 8) -> str:
    items = ", ".join(format_dof(d) for d in labels[:n])
    return "[" + items + (" ..." if len(labels) > n else "") + "]"


def _unpack(items: tuple[Any, ...]) -> list[Any]:
    if len(items) == 1 and isinstance(items[0], (list, tuple)):
        return list(items[0])
    return list(items)


def _check_square(x: Any, name: str, cls: type[FRF]) -> None:
    if not isinstance(x, cls):
        raise InputTypeError(f"{name}: expected a dm.{cls.__name__}, got {type(x).__name__}")
    if x.out != x.inp:
        raise LabelError(
            f"{name}: must be square with the same labels for out and inp (a {cls.__name__} seen from its "
            f"DOFs), got out={_short(x.out)} and inp={_short(x.inp)}"
        )


class _Groups:
    """Union-find over integers (connectivity of parts and of paired DOFs)."""

    def __init__(self, n: int) -> None:
        self.parent = list(range(n))

    def find(self, i: int) -> int:
        while self.parent[i] != i:
            self.parent[i] = self.parent[self.parent[i]]
            i = self.parent[i]
        return i

    def union(self, i: int, j: int) -> bool:
        ri, rj = self.find(i), self.find(j)
        if ri == rj:
            return False
        self.parent[rj] = ri
        return True


# -------------------------------------------------------------------- impedance form
def couple(*dynamic_masses: DynamicMass) -> DynamicMass:
    """Couple substructures at their common DOFs: the dynamic masses add (Eq. 19-21).

    ``M = S_1 + S_2 + ...`` aligned by DOF label (union of the DOFs, shared DOFs add).
    Each part must be square (``out == inp``), on the same frequency grid, and the parts
    must form one connected structure through shared DOF labels -- a part that shares
    nothing is an error (usually an interface node left unrenamed; use
    :meth:`~dynmass.DynamicMass.relabel`, e.g. ``S.relabel({1: 13})``).

    Parameters
    ----------
    *dynamic_masses : DynamicMass
        Two or more parts (a single list of parts is accepted too).

    Returns
    -------
    DynamicMass
        The coupled dynamic mass, with the attribute ``interface``: the tuple of DOF
        labels shared by at least two parts, in order of appearance.

    Raises
    ------
    LabelError
        A part shares no DOF with the others (the message lists its DOFs), or a part
        is not square.
    FrequencyGridError
        The parts are on different frequency grids.

    Examples
    --------
    >>> import numpy as np, dynmass as dm
    >>> f = np.array([1.0, 10.0])
    >>> shaker = dm.RigidBody(100.0, inertia=[1, 1, 1], node=13).dynamic_mass(f)
    >>> sc = dm.examples.spacecraft().dynamic_mass(f).relabel({1: 13})
    >>> M = dm.couple(shaker, sc)
    >>> len(M.interface), bool(np.isclose(M.data[0, 2, 2], 100 + sc.data[0, 2, 2]))
    (6, True)
    """
    parts = _unpack(dynamic_masses)
    if len(parts) < 2:
        raise InputTypeError(f"couple: expected at least two dynamic masses, got {len(parts)}")
    for k, p in enumerate(parts):
        _check_square(p, f"couple: part {k}", DynamicMass)
        if k:
            check_same_grid(parts[0].freq, p.freq, f"couple: the frequency grids of part 0 and part {k}")
    owners: dict[DOF, list[int]] = {}
    for k, p in enumerate(parts):
        for d in p.out:
            owners.setdefault(d, []).append(k)
    groups = _Groups(len(parts))
    for ks in owners.values():
        for k in ks[1:]:
            groups.union(ks[0], k)
    for k, p in enumerate(parts):
        if all(len(owners[d]) == 1 for d in p.out):
            others = [d for j, q in enumerate(parts) if j != k for d in q.out]
            raise LabelError(
                f"couple: part {k} (DOFs {_short(p.out)}) shares no DOF with the other parts "
                f"(DOFs {_short(others)}); give the interface the same labels on both sides, "
                "e.g. S.relabel({1: 13})"
            )
    roots = {groups.find(k) for k in range(len(parts))}
    if len(roots) > 1:
        sets: dict[int, list[int]] = {}
        for k in range(len(parts)):
            sets.setdefault(groups.find(k), []).append(k)
        raise LabelError(
            f"couple: the parts form {len(roots)} separate structures (parts {list(sets.values())}); "
            "each group shares no DOF with the others"
        )
    total = parts[0]
    for p in parts[1:]:
        total = total + p
    total.interface = tuple(d for d, ks in owners.items() if len(ks) > 1)
    return total


def uncouple(total: DynamicMass, part: DynamicMass, *, allow_negative_mass: bool = False) -> DynamicMass:
    """Remove a substructure: subtract its dynamic mass at its DOFs (Eq. 22).

    ``M - S_part``.  Every DOF of ``part`` must be a DOF of ``total``.  A DOF that only
    the removed part had (its row and column vanish to round-off,
    ``<= 1e-10`` of their size in ``total``) is dropped from the result, so that
    ``uncouple(couple(a, b), b)`` returns ``a`` on ``a``'s DOFs.

    Parameters
    ----------
    total : DynamicMass
        The assembled dynamic mass (e.g. of the shaker loaded by the survey fixture).
    part : DynamicMass
        The part to remove, square, on the same grid.

    Returns
    -------
    DynamicMass
        With the attributes ``interface`` (the part's DOFs that remain: where it was
        attached) and ``dropped`` (the DOFs removed with it).

    Raises
    ------
    LabelError
        ``part`` has DOFs that ``total`` lacks (named), or nothing would remain.
    FrequencyGridError
        Different frequency grids.
    PhysicsError
        The result has a negative mass (:func:`check_passive`, scaled by ``total``): the
        part is heavier than the whole.  ``allow_negative_mass=True`` skips the check
        (for an intermediate result that is coupled again at once).

    Examples
    --------
    >>> import numpy as np, dynmass as dm
    >>> f = np.array([1.0, 10.0])
    >>> survey = dm.examples.shaker_survey()
    >>> M1 = survey.dynamic_mass(f, out=dm.examples.TABLE_DOFS)
    >>> M = dm.uncouple(M1, dm.examples.survey_fixture().dynamic_mass(f))
    >>> M.interface == dm.examples.TABLE_DOFS
    True
    """
    _check_square(total, "uncouple: total", DynamicMass)
    _check_square(part, "uncouple: part", DynamicMass)
    check_same_grid(total.freq, part.freq, "uncouple: the frequency grids of total and part")
    have = set(total.out)
    missing = [d for d in part.out if d not in have]
    if missing:
        raise LabelError(
            f"uncouple: the DOFs {_short(missing)} of part are not DOFs of total (which has {_short(total.out)}); "
            "relabel the part onto the structure's nodes"
        )
    res: Any = total - part  # aligned by label, keeps total's order (Any: extra attributes below)
    idx = index_of(res.out, part.out, "part")
    scale_r = np.abs(total.data[:, idx, :]).max(axis=(0, 2))
    scale_c = np.abs(total.data[:, :, idx]).max(axis=(0, 1))
    left_r = np.abs(res.data[:, idx, :]).max(axis=(0, 2))
    left_c = np.abs(res.data[:, :, idx]).max(axis=(0, 1))
    gone = (left_r <= UNCOUPLE_DROP_RTOL * scale_r) & (left_c <= UNCOUPLE_DROP_RTOL * scale_c)
    dropped = tuple(part.out[i] for i in np.flatnonzero(gone))
    if len(dropped) == len(res.out):
        raise LabelError("uncouple: removing part leaves nothing (part is the whole of total)")
    if dropped:
        keep = [d for d in res.out if d not in set(dropped)]
        res = res.sel(out=keep, inp=keep)
    res.interface = tuple(d for d in part.out if d not in set(dropped))
    res.dropped = dropped
    if not allow_negative_mass:
        check_passive(res, "uncouple: the result (total - part)", reference=total.sel(res.out, res.inp))
    return res


def _quasi_static_mass(freq: np.ndarray, data: np.ndarray, lines: Sequence[int]) -> np.ndarray | None:
    """Mass ``M`` of ``S(w) ~ M - G / w^2`` at three lines (fit on two, checked on the third).

    Below the first resonance ``M`` is the rigid-body (static) mass and ``G`` the stiffness
    of a grounded structure; above the last one ``M`` is the residual mass.  A 0 Hz line is
    ``M`` itself.  ``None`` when the lines do not follow the fit (a resonance nearby).
    """
    sym = 0.5 * (data + np.swapaxes(data, 1, 2)).real
    i, j, k = lines
    if freq[i] == 0:
        return sym[i]
    if len({i, j, k}) < 3 or freq[i] == freq[j]:
        return None
    x = 1.0 / (2 * np.pi * freq[[i, j, k]]) ** 2
    g = (sym[i] - sym[j]) / (x[1] - x[0])
    m = sym[i] + g * x[0]
    pred = m - g * x[2]
    if np.abs(pred - sym[k]).max() > QUASI_STATIC_FIT * max(np.abs(sym[k]).max(), 1e-300):
        return None
    return m


def check_passive(
    S: DynamicMass, name: str = "the dynamic mass", *, reference: DynamicMass | None = None, rtol: float = PASSIVE_RTOL
) -> None:
    """Refuse a dynamic mass with a negative mass: no passive structure has one.

    A passive structure's dynamic mass follows ``S(w) ~ M_0 - K / w^2`` below its first
    resonance (``M_0`` its rigid-body mass, ``K`` the stiffness to ground, if any) and
    ``S(w) ~ M_inf - G / w^2`` above its last (``M_inf`` the residual mass, Eq. 11 as
    ``w -> inf``); both ``M_0`` and ``M_inf`` are positive semi-definite.  This fits that
    form to the three lowest and the three highest lines (a 0 Hz line is ``M_0``
    itself), keeps a fit only where it predicts its third line to
    :data:`QUASI_STATIC_FIT`, and raises when a kept mass has an eigenvalue below
    ``-rtol`` times the scale: the largest |eigenvalue| of the same fit of ``reference``
    (e.g. the assembly a part was removed from), else of ``S``'s own.  The typical cause
    is removing a part heavier than the whole (``uncouple``, a survey fixture heavier
    than the survey's).  Grids without quasi-static ends are not judged.

    Raises
    ------
    PhysicsError
        Names ``name``, the end of the band, the negative mass and the likely cause.

    Examples
    --------
    >>> import numpy as np, dynmass as dm
    >>> f = np.array([1.0, 2.0, 4.0])
    >>> light = dm.DynamicMass(f, np.full((3, 1, 1), 2.0 + 0j), [(1, 3)], [(1, 3)])
    >>> dm.coupling.check_passive(light)                     # 2 kg: silent
    >>> try:
    ...     dm.coupling.check_passive(light * -1.0, "residual")
    ... except dm.errors.PhysicsError as err:
    ...     print(str(err)[:43])
    residual: has a negative mass eigenvalue -2
    """
    if not isinstance(S, DynamicMass):
        raise InputTypeError(f"S: expected a dm.DynamicMass, got {type(S).__name__}")
    n = S.freq.size
    if n < 3 and not (n and S.freq[0] == 0):
        return
    ends = (("low", [0, min(1, n - 1), min(2, n - 1)]), ("high", [n - 1, n - 2, n - 3]))
    for end, lines in ends:
        if end == "high" and n < 3:
            continue
        m = _quasi_static_mass(S.freq, S.data, lines)
        if m is None:
            continue
        w, v = np.linalg.eigh(m)
        ref_m = None if reference is None else _quasi_static_mass(reference.freq, reference.data, lines)
        scale = float(np.abs(np.linalg.eigvalsh(ref_m if ref_m is not None else m)).max())
        if w[0] < -rtol * max(scale, 1e-300):
            dof = S.out[int(np.argmax(np.abs(v[:, 0])))]
            f0 = S.freq[lines[0]]
            where = "at 0 Hz" if f0 == 0 else (
                f"at the bottom of the band, {f0:g} Hz (static mass)" if end == "low"
                else f"at the top of the band, {f0:g} Hz (residual mass)"
            )
            raise PhysicsError(
                f"{name}: has a negative mass eigenvalue {w[0]:.4g} (kg, kg m, kg m^2) along {format_dof(dof)} "
                f"{where}: no passive structure "
                "has one -- usually a part heavier than the whole was removed (check the part's mass and that it "
                "belongs to this assembly)"
            )


def interface_forces(coupled: Accelerance, part: DynamicMass) -> ForceTransmissibility:

    """Force on ``part`` at its interface DOFs per unit input force of a coupled system.

    Newton's law for the part alone (Eq. 12, 17): ``f = S_part(w) a_b`` with ``a_b``
    the interface accelerations of the coupled solution, ``a_b = A_coupled[b, :] F``.
    The result is the force the rest of the structure exerts on ``part`` (the part
    exerts the opposite force on the rest).  Works for any coupled accelerance: from
    ``couple(...).inv()``, from :meth:`~dynmass.Accelerance.attach` or from
    :func:`lmfbs`.

    Parameters
    ----------
    coupled : Accelerance
        Accelerance of the coupled system; its outputs must include the DOFs of ``part``.
    part : DynamicMass
        Dynamic mass of the part (square), labelled at the coupled system's DOFs.

    Returns
    -------
    ForceTransmissibility
        (n_f, n_b, n_in): ``out`` = the part's DOFs, ``inp`` = ``coupled.inp``.

    Examples
    --------
    >>> import numpy as np, dynmass as dm
    >>> f = np.array([5.0])
    >>> m1 = dm.DynamicMass(f, np.full((1, 1, 1), 2.0 + 0j), [(1, 3)], [(1, 3)])
    >>> m2 = dm.DynamicMass(f, np.full((1, 1, 1), 3.0 + 0j), [(1, 3)], [(1, 3)])
    >>> A = dm.couple(m1, m2).inv()
    >>> round(float(dm.interface_forces(A, m2).data[0, 0, 0].real), 12)   # 3 / (2 + 3)
    0.6
    """
    if not isinstance(coupled, Accelerance):
        raise InputTypeError(f"coupled: expected a dm.Accelerance, got {type(coupled).__name__}")
    _check_square(part, "part", DynamicMass)
    check_same_grid(coupled.freq, part.freq, "interface_forces: the frequency grids of coupled and part")
    missing = [d for d in part.out if d not in set(coupled.out)]
    if missing:
        raise LabelError(
            f"interface_forces: the DOFs {_short(missing)} of part are not outputs of the coupled accelerance "
            f"(outputs {_short(coupled.out)})"
        )
    b = index_of(coupled.out, part.out, "part")
    data = part.data @ coupled.data[:, b, :]
    return ForceTransmissibility(coupled.freq, data, part.out, coupled.inp)


# ------------------------------------------------------------------------------ LM-FBS
def lmfbs(accelerances: Sequence[Accelerance], pairs: Sequence[tuple[Any, Any]], return_forces: bool = False) -> Any:
    """Lagrange-multiplier frequency-based substructuring (coupling and decoupling).

    The substructures' accelerances are stacked block-diagonally, ``Y = diag(Y_1,
    Y_2, ...)``, and each pair ``(label_a, label_b)`` asks that the two DOFs move together
    (compatibility ``B u = 0`` with a signed Boolean ``B``: +1 at ``label_a``, -1 at
    ``label_b``) with equal and opposite interface forces ``-B^T lambda``.  The coupled
    accelerance is::

        Y_c = Y - Y B^T (B Y B^T)^-1 B Y

    -- the accelerance counterpart of adding dynamic masses (Eq. 19-22).  ``B`` is never
    formed: ``Y B^T`` is differences of columns of the parts' blocks and ``B Y B^T``
    differences of their entries, and only the small ``(n_pairs, n_pairs)`` interface
    system is solved per line (batched, no pseudo-inverse, no full accelerance
    inverted), so truncated modal models work.

    **Decoupling**: include the part to remove with its accelerance *negated* (``-Y_p``,
    its labels renamed to be distinct, e.g. ``(-Y_p).relabel({13: 913})``) and pair its
    interface DOFs with the same DOFs of the assembly.  The result at the assembly's
    other DOFs is the accelerance without the part (the negated part's own rows are
    meaningless).  Only the interface DOFs of the part are needed.

    Parameters
    ----------
    accelerances : sequence of Accelerance
        Square accelerances (``out == inp``) on the same frequency grid; DOF labels must
        be distinct across the parts.
    pairs : sequence of (label_a, label_b)
        DOFs that move together, e.g. ``list(zip(dm.dofs(13), dm.dofs(1)))``.  A pair
        implied by others (a closed loop of pairs) is redundant and rejected.
    return_forces : bool
        Also return the interface forces ``lambda`` per unit input force, an array
        (n_f, n_pairs, n_dof): ``lambda[:, k, :]`` acts on the DOF ``label_b`` of pair
        ``k`` and ``-lambda[:, k, :]`` on ``label_a``.

    Returns
    -------
    Accelerance, or (Accelerance, ndarray) with ``return_forces``
        Over the union of all labels, in the order of the parts (both members of a pair
        remain, with equal motion).

    Raises
    ------
    LabelError
        A label is unknown to every part, labels repeat across parts, or a pair is
        redundant.
    FrequencyGridError
        The parts are on different grids.
    SingularSystemError
        ``B Y B^T`` is singular at some lines (the message names the frequencies).

    Examples
    --------
    >>> import numpy as np, dynmass as dm
    >>> f = np.array([3.0])
    >>> ya = dm.Accelerance(f, np.full((1, 1, 1), 0.5 + 0j), [(1, 1)], [(1, 1)])   # 2 kg
    >>> yb = dm.Accelerance(f, np.full((1, 1, 1), 1 / 3 + 0j), [(2, 1)], [(2, 1)])  # 3 kg
    >>> yc = dm.lmfbs([ya, yb], [((1, 1), (2, 1))])
    >>> np.round(yc.data[0].real, 12)          # 1 / (2 + 3) everywhere
    array([[0.2, 0.2],
           [0.2, 0.2]])
    """
    parts, labels, where = _lmfbs_parts(accelerances)
    ga, gb = _lmfbs_pairs(pairs, labels, where)
    freq = parts[0].freq
    offs, ybt, by = _signed_blocks(parts, ga, gb)
    bybt = ybt[:, ga, :] - ybt[:, gb, :]
    lam = solve_lines(bybt, by, freq, "lmfbs: the interface system B Y B^T")
    n_f, n = freq.size, len(labels)
    out = np.empty((n_f, n, n), complex)
    np.matmul(ybt, -lam, out=out)
    for p, a in enumerate(parts):
        s, e = offs[p], offs[p + 1]
        out[:, s:e, s:e] += a.data
    res = parts[0]._new(out, labels, labels)  # inputs were validated: skip a pass over the big result
    if return_forces:
        return res, lam
    return res


def _lmfbs_parts(accelerances: Any) -> tuple[list[Accelerance], list[DOF], dict[DOF, int]]:
    """The parts (square, one grid), the union of their labels and each label's row in ``diag(Y_1, Y_2, ...)``."""
    parts = list(accelerances) if isinstance(accelerances, (list, tuple)) else None
    if parts is None:
        raise InputTypeError(f"accelerances: expected a list of dm.Accelerance, got {type(accelerances).__name__}")
    if not parts:
        raise InputTypeError("accelerances: expected at least one dm.Accelerance, got an empty list")
    for k, a in enumerate(parts):
        _check_square(a, f"accelerances[{k}]", Accelerance)
        if k:
            check_same_grid(parts[0].freq, a.freq, f"lmfbs: the frequency grids of accelerances[0] and accelerances[{k}]")
    labels: list[DOF] = [d for a in parts for d in a.out]
    where: dict[DOF, int] = {}
    part_of_label: dict[DOF, int] = {}
    for k, a in enumerate(parts):
        for d in a.out:
            if d in part_of_label:
                raise LabelError(
                    f"accelerances: DOF {format_dof(d)} {d} appears in parts {part_of_label[d]} and {k}; labels must "
                    "be distinct across the parts (pair them instead; relabel a part with .relabel({old: new}))"
                )
            part_of_label[d] = k
            where[d] = len(where)
    return parts, labels, where


def _lmfbs_pairs(pairs: Any, labels: list[DOF], where: dict[DOF, int]) -> tuple[np.ndarray, np.ndarray]:
    """Rows ``(g_a, g_b)`` of the signed Boolean ``B`` (+1 at ``label_a``, -1 at ``label_b``), full rank.

    A pair that closes a loop of previous pairs (the union-find of tied DOFs) would make
    ``B`` rank deficient and is rejected.
    """
    if isinstance(pairs, (str, bytes)) or not isinstance(pairs, Sequence):
        raise InputTypeError(f"pairs: expected a list of (label_a, label_b), got {type(pairs).__name__}")
    if not pairs:
        raise LabelError("pairs: at least one pair of DOF labels that move together is required")
    ga = np.empty(len(pairs), dtype=int)
    gb = np.empty(len(pairs), dtype=int)
    groups = _Groups(len(labels))
    for k, pr in enumerate(pairs):
        lab = as_dofs(pr, f"pairs[{k}]", allow_duplicates=True)
        if len(lab) != 2:
            raise LabelError(f"pairs[{k}]: expected a pair (label_a, label_b) of DOF labels, got {pr!r}")
        unknown = [d for d in lab if d not in where]
        if unknown:
            raise LabelError(
                f"pairs[{k}]: DOF labels {unknown} are not DOFs of any of the accelerances "
                f"(they have {len(labels)} DOFs, e.g. {_short(labels, 6)})"
            )
        if lab[0] == lab[1]:
            raise LabelError(f"pairs[{k}]: pairs a DOF with itself, {lab[0]}")
        ga[k], gb[k] = where[lab[0]], where[lab[1]]
        if not groups.union(int(ga[k]), int(gb[k])):
            raise LabelError(
                f"pairs[{k}] ({format_dof(lab[0])}, {format_dof(lab[1])}) is redundant: the two DOFs are already "
                "tied together by the previous pairs (B would be rank deficient)"
            )
    return ga, gb


def _signed_blocks(parts: list[Accelerance], ga: np.ndarray, gb: np.ndarray
                   ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``(offsets, Y B^T, B Y)`` without forming ``B``: signed columns and rows of the parts' blocks."""
    freq = parts[0].freq
    n_f, n, n_c = freq.size, int(sum(len(a.out) for a in parts)), ga.size
    offs = np.cumsum([0] + [len(a.out) for a in parts])
    pa = np.searchsorted(offs, ga, side="right") - 1
    pb = np.searchsorted(offs, gb, side="right") - 1
    ybt = np.zeros((n_f, n, n_c), complex)  # Y B^T: signed columns of the parts' blocks
    by = np.zeros((n_f, n_c, n), complex)  # B Y: signed rows
    for p, a in enumerate(parts):
        s, e = offs[p], offs[p + 1]
        ka = np.flatnonzero(pa == p)
        kb = np.flatnonzero(pb == p)
        if ka.size:
            ia = ga[ka] - s
            ybt[:, s:e, ka] = a.data[:, :, ia]
            by[:, ka, s:e] = a.data[:, ia, :]
        if kb.size:
            ib = gb[kb] - s
            ybt[:, s:e, kb] -= a.data[:, :, ib]
            by[:, kb, s:e] -= a.data[:, ib, :]
    return offs, ybt, by


# ------------------------------------------------------------------ modal combination
class CombinedModes(ModalModel):
    """Modes of a shaker + specimen test set-up from :func:`combine_modes`.

    A :class:`~dynmass.ModalModel` (mass-normalised system modes, ``.freq`` in Hz, the
    full generalised damping matrix ``.damping``) over ``dofs = shaker_dofs +
    specimen_dofs``, with what a time-domain plant needs besides.

    Attributes
    ----------
    shaker_dofs : tuple of DOF
        The shaker's DOFs (rows of the survey), first in ``dofs``.
    specimen_dofs : tuple of DOF
        The specimen's recovery outputs, after the shaker's in ``dofs``.
    interface : tuple of DOF
        The shaker DOFs where the specimen's base is attached.
    boundary : dict
        ``{specimen boundary label: shaker interface label}``.
    shaker_modal : ndarray (N_shaker, N)
        Shaker survey coordinates of each system mode, ``q_sh = shaker_modal @ eta``.
    specimen_modal : ndarray (N_specimen, N)
        Specimen fixed-interface coordinates, ``q_sp = specimen_modal @ eta``.
    load_mass, load_stiffness : ndarray (n_b, N)
        Force on the specimen at the interface (labels ``interface``) from the system
        modal coordinates ``eta``: ``f_b = load_mass @ eta'' + load_stiffness @ eta``
        (Eq. 7 plus ``K_bb x_b`` for an indeterminate interface; zero otherwise).
    coupled_mass, coupled_stiffness, coupled_damping : ndarray (N, N)
        The matrices in the coordinates ``[q_sh; q_sp]`` before the eigen-solution.

    Notes
    -----
    The system equations in modal coordinates ``eta`` are
    ``eta'' + damping eta' + diag(w_n^2) eta = shapes[inputs]^T F``; the damping matrix
    is generally full (non-proportional), ``.zeta`` holds only the equivalent diagonal
    ratios ``damping[n, n] / (2 w_n)`` for information.
    """

    def __init__(self, shapes: np.ndarray, freq: np.ndarray, zeta: np.ndarray, dofs: Sequence[DOF],
                 damping: np.ndarray, **extra: Any) -> None:
        super().__init__(shapes, freq, zeta, None, dofs, damping)
        self.shaker_dofs: tuple[DOF, ...] = extra["shaker_dofs"]
        self.specimen_dofs: tuple[DOF, ...] = extra["specimen_dofs"]
        self.interface: tuple[DOF, ...] = extra["interface"]
        self.boundary: dict[DOF, DOF] = extra["boundary"]
        self.shaker_modal: np.ndarray = extra["shaker_modal"]
        self.specimen_modal: np.ndarray = extra["specimen_modal"]
        self.load_mass: np.ndarray = extra["load_mass"]
        self.load_stiffness: np.ndarray = extra["load_stiffness"]
        self.coupled_mass: np.ndarray = extra["coupled_mass"]
        self.coupled_stiffness: np.ndarray = extra["coupled_stiffness"]
        self.coupled_damping: np.ndarray = extra["coupled_damping"]

    def _extra(self) -> dict[str, Any]:
        names = ("shaker_dofs", "specimen_dofs", "interface", "boundary", "shaker_modal", "specimen_modal",
                 "load_mass", "load_stiffness", "coupled_mass", "coupled_stiffness", "coupled_damping")
        return {k: getattr(self, k) for k in names}

    def __repr__(self) -> str:
        nr = int(self.rigid.sum())
        top = f", {self.freq.max():.4g} Hz max" if self.n_modes else ""
        return (
            f"CombinedModes({self.n_modes} modes ({nr} rigid), {len(self.shaker_dofs)} shaker DOFs + "
            f"{len(self.specimen_dofs)} specimen outputs{top}, full damping)"
        )

    def _subset(self, keep: np.ndarray) -> CombinedModes:
        ex = self._extra()
        for k in ("shaker_modal", "specimen_modal", "load_mass", "load_stiffness"):
            ex[k] = ex[k][:, keep]
        assert self.damping is not None
        return CombinedModes(self.shapes[:, keep], self.freq[keep], self.zeta[keep], self.dofs,
                             self.damping[np.ix_(keep, keep)], **ex)

    def truncate(self, fmax: float | None = None, n_modes: int | None = None) -> CombinedModes:
        """Keep the system modes with ``freq <= fmax`` and/or the first ``n_modes`` (rigid modes kept)."""
        keep = truncation_mask(self.freq, fmax, n_modes, self.rigid)
        return self._subset(keep)

    def sel(self, dofs: Any) -> CombinedModes:
        """The same system modes seen at a subset of the DOFs."""
        idx, labels = self._rows(dofs, "dofs")
        ex = self._extra()
        ex["shaker_dofs"] = tuple(d for d in labels if d in set(self.shaker_dofs))
        ex["specimen_dofs"] = tuple(d for d in labels if d in set(self.specimen_dofs))
        assert self.damping is not None
        return CombinedModes(self.shapes[idx], self.freq, self.zeta, labels, self.damping, **ex)

    def mass_normalized(self) -> CombinedModes:
        """The system modes are already mass-normalised: returns ``self``."""
        return self

    def modal_response(self, freq: Any, inp: Any) -> np.ndarray:
        """Modal accelerations ``eta''`` per unit force at ``inp``, (n_f, N, n_in), f > 0."""
        f = as_freq(freq)
        ii, _ = self._rows(inp, "inp")
        return self._full_damping(f, np.eye(self.n_modes), self.shapes[ii])

    def interface_force(self, freq: Any, inp: Any = None) -> ForceTransmissibility:
        """Force on the specimen at the interface per unit force at ``inp`` (default: shaker DOFs).

        ``f_b = (load_mass - load_stiffness / w^2) eta''`` (Eq. 7 in system modes).
        """
        f = as_freq(freq, allow_zero=False)
        inp_l = self.shaker_dofs if inp is None else as_dofs(inp, "inp")
        eta = self.modal_response(f, inp_l)
        w2 = (2 * np.pi * f)[:, None, None] ** 2
        data = self.load_mass @ eta - (self.load_stiffness @ eta) / w2
        return ForceTransmissibility(f, data, self.interface, inp_l)


def _fixture_mass(fixture: Any, iface: tuple[DOF, ...]) -> np.ndarray:
    n_b = len(iface)
    if fixture is None:
        return np.zeros((n_b, n_b))
    if isinstance(fixture, RigidBody):
        labels = fixture.labels
        extra = [d for d in labels if d not in set(iface)]
        if extra:
            raise LabelError(
                f"fixture: the rigid body sits at DOFs {_short(labels)} but the interface is {_short(iface)}; "
                "give it node= the interface node"
            )
        idx = index_of(labels, iface, "interface", "the fixture")
        return fixture.mass_matrix[np.ix_(idx, idx)]
    m0 = as_array(fixture, "fixture", shape=(n_b, n_b))
    check_symmetric(m0, "fixture")
    check_rigid_body_mass(m0, iface, "fixture (in the order of interface)")
    return m0


def _eig_low_accurate(k: np.ndarray, m: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``K psi = lam M psi``, ``psi^T M psi = I``, ascending, by the shifted flexibility form.

    ``eigh(K, M)`` gives every eigenvalue to an absolute accuracy of about
    ``eps * lam_max``, i.e. a *relative* error ``eps * lam_max / lam`` in the low modes
    (1e-10 for a shaker with a 1e6 stiffness ratio -- 1e-8 in a lightly damped
    response).  Solving ``M psi = mu (K + s M) psi`` instead, ``mu = 1 / (lam + s)``,
    puts that accuracy on the low modes, which dominate the response.  The shift
    ``s = (2 pi 1 Hz)^2`` keeps ``K + s M`` definite with rigid-body modes.
    """
    s = (2 * np.pi) ** 2
    mu, psi = sla.eigh(m, k + s * m)
    mu, psi = mu[::-1], psi[:, ::-1]
    lam = 1.0 / mu - s
    psi = psi / np.sqrt(np.einsum("ij,ik,kj->j", psi, m, psi))[None, :]
    return lam, psi


def combine_modes(
    shaker: ModalModel,
    specimen: CraigBampton,
    interface: Any,
    fixture: Any = None,
    fmax: float | None = None,
    n_modes: int | None = None,
) -> CombinedModes:
    """Undamped modes of a surveyed shaker (fixture removed) carrying a Craig-Bampton specimen.

    The modal combination of the paper's closed-loop section ("the two separate models
    were then mathematically combined using a modified modal combination technique")
    built on the same substitution as Eq. 22: the shaker is known by the modes of its
    survey with a rigid fixture of mass ``M0`` on the table, the fixture is removed
    and the specimen attached.  In the coordinates ``[q_sh; q_sp]`` (shaker survey
    coordinates, specimen fixed-interface coordinates; the specimen base moves with the
    table, ``x_b = Phi_t q_sh``)::

        M = [[mu_sh + Phi_t^T (M_RR - M0) Phi_t,  Phi_t^T M_ER],
             [M_RE Phi_t,                         mu_sp       ]]
        K = diag(gamma_sh + Phi_t^T K_bb Phi_t, gamma_sp)       (Eq. A8; K_bb = 0 normally)
        C = diag(beta_sh, beta_sp)                               (Eq. A7; or the shaker's full damping)

    The undamped eigenproblem ``K psi = w^2 M psi`` is solved and mass-normalised
    (``psi^T M psi = I``); the damping becomes ``psi^T C psi``, which is generally
    *full* (the shaker and specimen dampings are not proportional to the system's
    mass and stiffness) and is kept, not diagonalised.  Shapes are
    ``Phi psi_sh`` at the shaker's DOFs and ``ATM [Phi_t psi_sh; psi_sp]`` at the
    specimen's recovery outputs.  With all modes kept on both sides the result is the
    exact modal model of the monolithic system.

    Parameters
    ----------
    shaker : ModalModel
        Survey of the shaker loaded by the fixture (all its DOFs of interest, including
        the drive and the interface; rigid-body modes allowed).  Truncate it first with
        :meth:`~dynmass.ModalModel.truncate` to use fewer survey modes.
    specimen : CraigBampton
        The specimen cantilevered at its base (truncate with
        :meth:`~dynmass.CraigBampton.truncate`); its ``recovery`` outputs become DOFs of
        the result.
    interface : sequence of DOF
        The shaker DOFs (e.g. the 6 table DOFs) where the specimen's ``boundary`` DOFs
        attach, in the same order and with the same components.
    fixture : RigidBody or array_like (n_b, n_b), optional
        The survey fixture to remove (a 6x6 mass matrix in ``interface`` order).
    fmax : float, optional
        Keep the system modes with ``freq <= fmax`` Hz (rigid modes always kept).
    n_modes : int, optional
        Keep the first ``n_modes`` system modes.

    Returns
    -------
    CombinedModes
        A :class:`~dynmass.ModalModel` with ``.freq`` (Hz), ``.shapes`` over
        ``shaker.dofs + specimen.recovery.labels``, ``.damping`` (N x N) and the
        attributes described in :class:`CombinedModes`.

    Raises
    ------
    LabelError
        Interface DOFs missing from the shaker, a component mismatch with the
        specimen's boundary, a fixture elsewhere, or recovery labels that repeat a
        shaker DOF.
    PhysicsError
        The combined mass matrix is not positive definite (usually: a fixture heavier
        than the truncated survey can shed).

    Examples
    --------
    >>> import dynmass as dm
    >>> ex = dm.examples
    >>> sys = dm.combine_modes(ex.shaker_survey(), ex.spacecraft(), ex.TABLE_DOFS, fixture=ex.survey_fixture())
    >>> sys.n_modes, len(sys.dofs), sys.damping.shape
    (60, 27, (60, 60))
    """
    iface, it = _checked_interface(shaker, specimen, interface)
    phi = shaker.shapes
    phi_t = phi[it]
    m, k, c = _coupled_matrices(shaker, specimen, phi_t, _fixture_mass(fixture, iface))
    fn, psi = _system_modes(m, k, int(np.count_nonzero(shaker.freq == 0)))
    damp, zeta = _modal_damping(psi, c, fn)
    n_s = phi.shape[1]
    psi_s, psi_p = psi[:n_s], psi[n_s:]
    shapes, labels, spec_labels = _recovered_shapes(shaker, specimen, phi_t, psi_s, psi_p)
    mrr, mer = specimen.mbb, specimen.mbq
    load_mass = mrr @ phi_t @ psi_s + mer @ psi_p
    load_stiff = np.zeros_like(load_mass) if specimen.kbb is None else specimen.kbb @ phi_t @ psi_s
    res = CombinedModes(
        shapes, fn, zeta, labels, damp,
        shaker_dofs=tuple(shaker.dofs), specimen_dofs=spec_labels, interface=iface,
        boundary=dict(zip(specimen.boundary, iface)), shaker_modal=psi_s, specimen_modal=psi_p,
        load_mass=load_mass, load_stiffness=load_stiff, coupled_mass=m, coupled_stiffness=k, coupled_damping=c,
    )
    return _kept_modes(res, fmax, n_modes)


def _checked_interface(shaker: Any, specimen: Any, interface: Any) -> tuple[tuple[DOF, ...], np.ndarray]:
    """The interface labels and their rows in the survey: one per specimen boundary DOF, same components."""
    if not isinstance(shaker, ModalModel):
        raise InputTypeError(f"shaker: expected a dm.ModalModel (the survey), got {type(shaker).__name__}")
    if not isinstance(specimen, CraigBampton):
        raise InputTypeError(f"specimen: expected a dm.CraigBampton, got {type(specimen).__name__}")
    iface = as_dofs(interface, "interface")
    n_b = len(specimen.boundary)
    if len(iface) != n_b:
        raise ShapeError(
            f"interface: expected {n_b} DOF labels (one per specimen boundary DOF {_short(specimen.boundary)}), "
            f"got {len(iface)}"
        )
    bad = [(b, i) for b, i in zip(specimen.boundary, iface) if b[1] != i[1]]
    if bad:
        raise LabelError(
            f"interface: components must match the specimen's boundary DOFs in order, got {bad[:3]} "
            "(specimen boundary, interface)"
        )
    return iface, index_of(shaker.dofs, iface, "interface", "the shaker modal model")


def _coupled_matrices(shaker: ModalModel, specimen: CraigBampton, phi_t: np.ndarray, m0: np.ndarray
                      ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``M, K, C`` in ``[q_sh; q_sp]``: fixture ``M0`` removed, specimen base on the table (Eq. A7-A8)."""
    mu_s = shaker.gen_mass
    w_s = 2 * np.pi * shaker.freq
    mrr, mer = specimen.mbb, specimen.mbq
    mu_p = specimen.gen_mass
    w_p = 2 * np.pi * specimen.freq
    n_s, n_p = phi_t.shape[1], mer.shape[1]
    n = n_s + n_p
    m = np.zeros((n, n))
    m[:n_s, :n_s] = np.diag(mu_s) + phi_t.T @ (mrr - m0) @ phi_t
    m[:n_s, n_s:] = phi_t.T @ mer
    m[n_s:, :n_s] = m[:n_s, n_s:].T
    m[n_s:, n_s:] = np.diag(mu_p)
    m = 0.5 * (m + m.T)
    k = np.zeros((n, n))
    k[:n_s, :n_s] = np.diag(mu_s * w_s**2)
    if specimen.kbb is not None:
        k[:n_s, :n_s] += phi_t.T @ specimen.kbb @ phi_t
    k[n_s:, n_s:] = np.diag(mu_p * w_p**2)
    k = 0.5 * (k + k.T)
    c = np.zeros((n, n))
    c[:n_s, :n_s] = np.diag(2 * mu_s * shaker.zeta * w_s) if shaker.damping is None else shaker.damping
    c[n_s:, n_s:] = np.diag(2 * mu_p * specimen.zeta * w_p)
    return m, k, c


def _system_modes(m: np.ndarray, k: np.ndarray, n_rig: int) -> tuple[np.ndarray, np.ndarray]:
    """Undamped system modes ``K psi = w^2 M psi``, ``psi^T M psi = I``: ``(f_n in Hz, psi)``.

    The ``n_rig`` rigid-body modes of the survey stay at exactly 0 Hz; each mode's
    largest coordinate is positive (deterministic signs).
    """
    ev = np.linalg.eigvalsh(m)
    if ev[0] <= 1e-12 * ev[-1]:
        raise PhysicsError(
            f"combine_modes: the combined mass matrix is not positive definite (smallest eigenvalue {ev[0]:g}); "
            "the fixture mass removed exceeds what the survey modes carry at the interface -- keep more survey "
            "modes or check the fixture"
        )
    lam, psi = _eig_low_accurate(k, m)
    lam = np.clip(lam, 0.0, None)
    if n_rig:
        lam[:n_rig][lam[:n_rig] <= 1e-8 * max(lam.max(), 1.0)] = 0.0
    big = np.argmax(np.abs(psi), axis=0)
    psi = psi * np.sign(psi[big, np.arange(psi.shape[1])])[None, :]
    return np.sqrt(lam) / (2 * np.pi), psi


def _modal_damping(psi: np.ndarray, c: np.ndarray, fn: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The full modal damping ``psi^T C psi`` (kept, not diagonalised) and ``zeta_n = d_nn / (2 w_n)``."""
    damp = psi.T @ c @ psi
    damp = 0.5 * (damp + damp.T)
    with np.errstate(divide="ignore", invalid="ignore"):
        zeta = np.where(fn > 0, np.diag(damp) / (2 * 2 * np.pi * np.where(fn > 0, fn, 1.0)), 0.0)
    return damp, np.clip(zeta, 0.0, None)


def _recovered_shapes(shaker: ModalModel, specimen: CraigBampton, phi_t: np.ndarray, psi_s: np.ndarray,
                      psi_p: np.ndarray) -> tuple[np.ndarray, list[DOF], tuple[DOF, ...]]:
    """Shapes ``Phi psi_sh`` at the shaker's DOFs and ``ATM [Phi_t psi_sh; psi_sp]`` at the specimen's outputs."""
    shapes = shaker.shapes @ psi_s
    labels = list(shaker.dofs)
    spec_labels: tuple[DOF, ...] = ()
    if specimen.recovery is not None:
        rec = specimen.recovery
        clash = [d for d in rec.labels if d in set(shaker.dofs)]
        if clash:
            raise LabelError(
                f"specimen: recovery outputs {_short(clash)} repeat DOF labels of the shaker; renumber the "
                "specimen's nodes (its DOFs must be distinct from the shaker's)"
            )
        shapes = np.vstack([shapes, rec.atm @ np.vstack([phi_t @ psi_s, psi_p])])
        spec_labels = rec.labels
        labels += list(spec_labels)
    return shapes, labels, spec_labels


def _kept_modes(res: CombinedModes, fmax: Any, n_modes: Any) -> CombinedModes:
    """The system modes with ``freq <= fmax`` (rigid ones always) and/or the first ``n_modes``."""
    if fmax is None and n_modes is None:
        return res
    if fmax is not None:
        fmax = float(as_array(fmax, "fmax", ndim=0))
        if fmax < 0:
            raise PhysicsError(f"fmax: expected a frequency >= 0 Hz, got {fmax:g}")
        if not np.any((res.freq <= fmax) | res.rigid):
            raise ShapeError(f"fmax: no system mode lies below {fmax:g} Hz (the lowest is {res.freq.min():.4g} Hz)")
    return res.truncate(fmax, count(n_modes, "n_modes"))
