"""Native files: models and results as netCDF-4 (HDF5, written with h5netcdf).

* complex arrays stay complex (h5netcdf's complex type: real and imaginary parts
  as float64, the layout of netCDF's nc-complex convention);
* DOF labels are integer coordinates ``<dim>_node`` and ``<dim>_component``;
* frequencies carry ``units = "Hz"``, other variables their SI unit; the global
  attributes hold ``dynmass_kind`` (the class saved), ``creator``, ``created``,
  ``conventions`` and any ``attrs`` given;
* a file is written to a temporary file beside the target and renamed, so an
  interrupted run never leaves a half-written result.

Layouts (dimension names)
-------------------------
=============================  =====================================================
``DynamicMass``/``Accelerance`` ``data(freq, out, inp)`` (its ``.to_xarray()``)
``CraigBampton``               ``mbb(b, b2)``, ``mbq(b, mode)``, ``freq(mode)``,
                               ``zeta(mode)``, ``gen_mass(mode)``, optional
                               ``kbb(b, b2)``, ``atm(out, coord)``
``ModalModel``                 ``shapes(dof, mode)``, ``freq``, ``zeta``,
                               ``gen_mass``, optional ``damping(mode, mode2)``
``RigidBody``                  ``mass``, ``cg(xyz)``, ``inertia(xyz, xyz2)``,
                               ``ref(xyz)``, attribute ``node``
=============================  =====================================================

Examples
--------
>>> import numpy as np, dynmass as dm, tempfile, pathlib
>>> A = dm.examples.shaker_survey().accelerance([5.0, 50.0], out=dm.examples.TABLE_DOFS)
>>> p = pathlib.Path(tempfile.mkdtemp()) / "A.nc"
>>> _ = dm.io.save(A, p)
>>> B = dm.io.load(p)
>>> bool(np.array_equal(A.data, B.data)), B.out == A.out
(True, True)
"""

from __future__ import annotations

import os
from collections.abc import Mapping
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from ..errors import DynmassError, FileFormatError
from ..frf import FRF, Accelerance, DynamicMass
from ..models.cantilever import CraigBampton, Recovery, Transmissibility
from ..models.modal import ModalModel
from ..models.rigid import RigidBody
from ._common import atomic_path, check_read_size, existing_file, provenance, wrap_errors

if TYPE_CHECKING:  # pragma: no cover
    import xarray

__all__ = ["save", "load", "write_dataset", "read_dataset", "to_dataset", "from_dataset"]

_HDF5_SIGNATURE = b"\x89HDF\r\n\x1a\n"
_FRF_CLASSES: dict[str, type[FRF]] = {"DynamicMass": DynamicMass, "Accelerance": Accelerance, "Transmissibility": Transmissibility}


def _label_coords(dim: str, labels: Any) -> dict[str, Any]:
    arr = np.array(labels, dtype=np.int64).reshape(-1, 2)
    return {f"{dim}_node": (dim, arr[:, 0]), f"{dim}_component": (dim, arr[:, 1])}


def _labels(ds: Any, dim: str) -> list[tuple[int, int]]:
    try:
        return list(zip(ds[f"{dim}_node"].values.tolist(), ds[f"{dim}_component"].values.tolist()))
    except KeyError:
        raise FileFormatError(f"netCDF: the file lacks the DOF-label coordinates {dim}_node/{dim}_component") from None


def to_dataset(obj: Any, attrs: Mapping[str, Any] | None = None) -> xarray.Dataset:
    """The :class:`xarray.Dataset` that :func:`save` writes for ``obj``."""
    import xarray as xr

    if isinstance(obj, FRF):
        ds = obj.to_xarray().to_dataset(name="data")
        kind = type(obj).__name__
    elif isinstance(obj, CraigBampton):
        coords: dict[str, Any] = _label_coords("b", obj.boundary)
        v: dict[str, Any] = {
            "mbb": (("b", "b2"), obj.mbb, {"units": "kg", "long_name": "M_RR rigid-body mass about the interface"}),
            "mbq": (("b", "mode"), obj.mbq, {"long_name": "M_ER rigid-elastic coupling"}),
            "freq": (("mode",), obj.freq, {"units": "Hz", "long_name": "fixed-interface natural frequency"}),
            "zeta": (("mode",), obj.zeta, {"units": "1", "long_name": "modal viscous damping ratio"}),
            "gen_mass": (("mode",), obj.gen_mass, {"long_name": "generalised mass mu_n"}),
        }
        if obj.kbb is not None:
            v["kbb"] = (("b", "b2"), obj.kbb, {"units": "N/m", "long_name": "boundary stiffness"})
        if obj.recovery is not None:
            coords.update(_label_coords("out", obj.recovery.labels))
            v["atm"] = (("out", "coord"), obj.recovery.atm, {"long_name": "acceleration transformation matrix, columns [a_b; a_q]"})
        ds = xr.Dataset(v, coords=coords)
        kind = "CraigBampton"
    elif isinstance(obj, ModalModel):
        coords = _label_coords("dof", obj.dofs)
        v = {
            "shapes": (("dof", "mode"), obj.shapes, {"long_name": "mode shapes"}),
            "freq": (("mode",), obj.freq, {"units": "Hz"}),
            "zeta": (("mode",), obj.zeta, {"units": "1"}),
            "gen_mass": (("mode",), obj.gen_mass, {"long_name": "generalised mass mu_n"}),
        }
        if obj.damping is not None:
            v["damping"] = (("mode", "mode2"), obj.damping, {"long_name": "generalised damping matrix"})
        ds = xr.Dataset(v, coords=coords)
        kind = "ModalModel"
    elif isinstance(obj, RigidBody):
        ds = xr.Dataset(
            {
                "mass": ((), obj.mass, {"units": "kg"}),
                "cg": (("xyz",), obj.cg, {"units": "m"}),
                "inertia": (("xyz", "xyz2"), obj.inertia, {"units": "kg m^2", "long_name": "inertia tensor about the CG"}),
                "ref": (("xyz",), obj.ref, {"units": "m"}),
            },
            attrs={"node": int(obj.node)},
        )
        kind = "RigidBody"
    elif isinstance(obj, xr.Dataset):
        ds = obj.copy()
        kind = str(obj.attrs.get("dynmass_kind", "Dataset"))
    elif isinstance(obj, xr.DataArray):
        ds = obj.to_dataset(name=obj.name or "data")
        kind = "Dataset"
    else:
        raise FileFormatError(
            f"obj: cannot save a {type(obj).__name__}; expected DynamicMass, Accelerance, CraigBampton, "
            "ModalModel, RigidBody or an xarray Dataset (results have their own .to_netcdf)"
        )
    ds.attrs.update(provenance(dynmass_kind=kind))
    if attrs:
        ds.attrs.update({k: (v if isinstance(v, (int, float, np.number, np.ndarray)) else str(v)) for k, v in attrs.items() if v is not None})
    return ds


def write_dataset(ds: Any, path: str | os.PathLike[str]) -> Path:
    """Write an :class:`xarray.Dataset` (or DataArray) to netCDF atomically, complex kept.

    Any ``dtype`` encoding that would cast a complex variable to a real type is
    dropped (that cast keeps only the real part, with just a warning).
    """
    import xarray as xr

    if isinstance(ds, xr.DataArray):
        ds = ds.to_dataset(name=ds.name or "data")
    if not isinstance(ds, xr.Dataset):
        raise FileFormatError(f"ds: expected an xarray Dataset, got {type(ds).__name__}")
    ds = ds.copy()
    for name in list(ds.variables):
        var = ds.variables[name]
        if np.iscomplexobj(var.values):
            enc = dict(var.encoding)
            if "dtype" in enc and not np.issubdtype(np.dtype(enc["dtype"]), np.complexfloating):
                enc.pop("dtype")
            var.encoding = enc
        elif var.dtype == bool:
            ds[name] = var.astype(np.int8)
    with atomic_path(path) as tmp:
        ds.to_netcdf(tmp, engine="h5netcdf")
    return Path(path)


def _declared_bytes(p: Path) -> tuple[float, str]:
    """Bytes the variables of a netCDF-4 file take in memory (from their shapes, nothing read), and the largest."""
    import h5netcdf

    total, big, big_n = 0.0, "", -1.0
    with h5netcdf.File(p, "r") as f:
        groups = [f]
        while groups:
            g = groups.pop()
            groups.extend(g.groups.values())
            for name, var in g.variables.items():
                n = float(np.prod([float(k) for k in var.shape])) * np.dtype(var.dtype).itemsize if var.shape else 8.0
                total += n
                if n > big_n:
                    big, big_n = f"{name!r} {tuple(int(k) for k in var.shape)}", n
    return total, big


def read_dataset(path: str | os.PathLike[str], *, max_bytes: float | None = None) -> xarray.Dataset:
    """Read a netCDF file into memory (the file is closed on return).

    Complex variables stored as ``<name>__re``/``<name>__im`` pairs (as the older
    ``SineTestResult.to_netcdf`` did) come back as one complex variable.  The sizes the
    file declares are checked against ``max_bytes`` (default
    :data:`dynmass.io.READ_BUDGET`) before anything is read: an HDF5 file can declare
    gigabytes of never-written (fill-value) data in a few kilobytes.
    """
    import xarray as xr

    p = existing_file(path, "netCDF")
    if p.stat().st_size == 0:
        raise FileFormatError(f"netCDF: {str(p)!r} is empty")
    with open(p, "rb") as fh:
        head = fh.read(8)
    if head != _HDF5_SIGNATURE:
        kind = "a netCDF-3 (classic) file; write netCDF-4" if head[:3] == b"CDF" else "not a netCDF-4/HDF5 file"
        raise FileFormatError(f"netCDF: {str(p)!r} is {kind}")

    need, big = wrap_errors("netCDF", p, lambda: _declared_bytes(p))
    check_read_size(2 * need, f"netCDF variables (largest {big})", p, max_bytes)

    def _go() -> Any:
        with xr.open_dataset(p, engine="h5netcdf") as ds:
            return ds.load()

    ds = wrap_errors("netCDF", p, _go)
    return _join_complex(ds)


def _join_complex(ds: Any) -> Any:
    """Recombine ``<name>__re`` / ``<name>__im`` pairs (files that store complex split) into complex variables."""
    pairs = [n[:-4] for n in ds.data_vars if str(n).endswith("__re") and f"{str(n)[:-4]}__im" in ds.data_vars]
    for base in pairs:
        re_, im_ = ds[f"{base}__re"], ds[f"{base}__im"]
        attrs = {k: v for k, v in re_.attrs.items() if k != "complex_part"}
        ds = ds.drop_vars([f"{base}__re", f"{base}__im"])
        ds[base] = re_.copy(data=re_.values + 1j * im_.values).assign_attrs(attrs)
    return ds


def save(obj: Any, path: str | os.PathLike[str], *, attrs: Mapping[str, Any] | None = None) -> Path:
    """Save a model or FRF (or an xarray Dataset) as netCDF; :func:`load` reads it back.

    Parameters
    ----------
    obj : DynamicMass, Accelerance, CraigBampton, ModalModel, RigidBody or xarray.Dataset
    path : path-like
    attrs : mapping, optional
        Extra global attributes (provenance: source files, study, ...).

    Examples
    --------
    >>> import dynmass as dm, tempfile, pathlib
    >>> p = pathlib.Path(tempfile.mkdtemp()) / "fixture.nc"
    >>> _ = dm.io.save(dm.examples.survey_fixture(), p, attrs={"source": "example"})
    >>> dm.io.load(p).mass
    500.0
    """
    return write_dataset(to_dataset(obj, attrs), path)


def _need(ds: Any, names: tuple[str, ...], kind: str) -> None:
    missing = [n for n in names if n not in ds.variables]
    if missing:
        raise FileFormatError(f"netCDF: a {kind} file needs the variables {list(names)}; missing {missing}")


#: units of a ``freq`` variable -> factor to Hz (no ``units`` attribute: Hz)
FREQ_UNITS = {
    "": 1.0, "hz": 1.0, "hertz": 1.0, "1/s": 1.0, "s-1": 1.0, "s^-1": 1.0, "cycles/s": 1.0, "cps": 1.0,
    "khz": 1e3, "rad/s": 1 / (2 * np.pi), "rad s-1": 1 / (2 * np.pi), "rad/sec": 1 / (2 * np.pi), "radian/s": 1 / (2 * np.pi),
    "rad s^-1": 1 / (2 * np.pi), "rpm": 1 / 60.0,
}


def _freq_in_hz(ds: Any) -> Any:
    """``ds`` with its ``freq`` variable in Hz (converted from rad/s, kHz, rpm, ...); an unknown unit is refused."""
    if "freq" not in ds.variables:
        return ds
    unit = str(ds["freq"].attrs.get("units", "")).strip()
    key = " ".join(unit.lower().split())
    if key not in FREQ_UNITS:
        raise FileFormatError(
            f"netCDF: the freq variable has units {unit!r}; expected Hz (or rad/s, 1/s, kHz, rpm, converted to Hz) -- "
            "fix the file's freq units attribute"
        )
    if FREQ_UNITS[key] == 1.0 and key in ("", "hz"):
        return ds
    f = ds["freq"]
    new = f.copy(data=np.asarray(f.values, float) * FREQ_UNITS[key]).assign_attrs({**f.attrs, "units": "Hz"})
    return ds.assign_coords(freq=new) if "freq" in ds.coords else ds.assign(freq=new)


def from_dataset(ds: Any) -> Any:
    """Rebuild the object :func:`to_dataset` described (an unknown kind returns ``ds``).

    A ``freq`` variable in rad/s, 1/s, kHz or rpm (its ``units`` attribute) is converted
    to Hz; an unknown unit is refused (:data:`FREQ_UNITS`).
    """
    kind = str(ds.attrs.get("dynmass_kind", ""))
    if kind in (*_FRF_CLASSES, "CraigBampton", "ModalModel"):
        ds = _freq_in_hz(ds)
    try:
        if kind in _FRF_CLASSES:
            _need(ds, ("data", "freq"), kind)
            da = ds["data"]
            for c in ("out_node", "out_component", "inp_node", "inp_component"):
                if c not in ds.variables:
                    raise FileFormatError(f"netCDF: a {kind} file needs the coordinate {c}")
            return _FRF_CLASSES[kind].from_xarray(da)
        if kind == "CraigBampton":
            _need(ds, ("mbb", "mbq", "freq", "zeta", "gen_mass"), kind)
            rec = None
            if "atm" in ds.variables:
                rec = Recovery(ds["atm"].values, _labels(ds, "out"))
            kbb = ds["kbb"].values if "kbb" in ds.variables else None
            return CraigBampton(
                ds["mbb"].values, ds["mbq"].values, ds["freq"].values, ds["zeta"].values, ds["gen_mass"].values,
                _labels(ds, "b"), rec, kbb,
            )
        if kind == "ModalModel":
            _need(ds, ("shapes", "freq", "zeta", "gen_mass"), kind)
            damping = ds["damping"].values if "damping" in ds.variables else None
            return ModalModel(ds["shapes"].values, ds["freq"].values, ds["zeta"].values, ds["gen_mass"].values, _labels(ds, "dof"), damping)
        if kind == "RigidBody":
            _need(ds, ("mass", "cg", "inertia", "ref"), kind)
            return RigidBody(float(ds["mass"].values), ds["cg"].values, ds["inertia"].values, ds["ref"].values, int(ds.attrs.get("node", 1)))
    except FileFormatError:
        raise
    except (DynmassError, KeyError, ValueError, TypeError) as err:
        raise FileFormatError(f"netCDF: the {kind} data are not valid: {err}") from None
    return ds


def load(path: str | os.PathLike[str], *, max_bytes: float | None = None) -> Any:
    """Load what :func:`save` wrote: the model/FRF object, or an xarray Dataset.

    Raises :class:`FileFormatError` for a file that is not netCDF/HDF5, lacks the
    variables of its ``dynmass_kind`` or gives ``freq`` in an unknown unit, and
    :class:`~dynmass.errors.AllocationError` for one that declares more data than
    ``max_bytes`` (see :func:`read_dataset`).
    """
    return from_dataset(read_dataset(path, max_bytes=max_bytes))
