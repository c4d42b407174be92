"""One way to store results: :class:`ResultMixin` (private module).

Every result class of dynmass (``SineTestResult``, ``RandomTestResult``,
``TimeResult``, ``StudyResult``, ``HilResult``, ``ControllerResult``,
``ForceEstimate``, ``PredictedResponse``, ``CLAResults``) provides only
``to_xarray()``; this mixin gives it ``to_netcdf(path)``, written by the one writer
:func:`dynmass.io.netcdf.write_dataset` (native complex, atomic) with the provenance
attributes (``creator``, ``created``, ``conventions``) and ``dynmass_kind`` (the class
name).  :func:`read_result` is the matching reader for the ``from_netcdf`` of the
classes that have one; it also reads the older files that stored complex arrays as
``<name>__re``/``<name>__im`` pairs.

Examples
--------
>>> import numpy as np, tempfile, pathlib, xarray as xr
>>> from dataclasses import dataclass
>>> @dataclass(frozen=True)
... class Demo(ResultMixin):
...     x: np.ndarray
...     def to_xarray(self):
...         return xr.Dataset({"x": (("n",), self.x)})
>>> p = pathlib.Path(tempfile.mkdtemp()) / "demo.nc"
>>> ds = read_result(Demo(np.array([1 + 2j])).to_netcdf(p), "Demo")
>>> complex(ds["x"][0]), ds.attrs["dynmass_kind"], ds.attrs["creator"].startswith("dynmass")
((1+2j), 'Demo', True)
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import TYPE_CHECKING

from ..errors import FileFormatError
from ._common import provenance

if TYPE_CHECKING:  # pragma: no cover
    import xarray

__all__ = ["ResultMixin", "read_result"]


class ResultMixin:
    """``to_netcdf(path)`` for a class that provides ``to_xarray()``: the one netCDF writer of results."""

    __slots__ = ()

    def to_xarray(self) -> xarray.Dataset:  # pragma: no cover - every result class overrides it
        raise NotImplementedError

    def to_netcdf(self, path: str | os.PathLike[str]) -> Path:
        """Write :meth:`to_xarray` to a netCDF-4 file: complex kept native, provenance, atomic.

        The global attributes gain ``dynmass_kind`` (the class name), ``creator``,
        ``created`` and ``conventions``; the file is written beside the target and
        renamed (an interrupted write never leaves half a file).  Returns the path.
        """
        from .netcdf import write_dataset

        ds = self.to_xarray()
        ds.attrs.update(provenance(dynmass_kind=type(self).__name__))
        return write_dataset(ds, path)


def read_result(path: str | os.PathLike[str], kind: str, *, legacy: str | None = None,
                max_bytes: float | None = None) -> xarray.Dataset:
    """The dataset of a result file written by :meth:`ResultMixin.to_netcdf` for class ``kind``.

    ``<name>__re``/``<name>__im`` pairs of older files come back as complex variables.
    A file of another kind raises :class:`~dynmass.errors.FileFormatError`; ``legacy``
    is the ``kind`` attribute older files carried instead of ``dynmass_kind``.
    """
    from .netcdf import read_dataset

    ds = read_dataset(path, max_bytes=max_bytes)
    got = ds.attrs.get("dynmass_kind")
    if got != kind and not (legacy is not None and got is None and ds.attrs.get("kind") == legacy):
        raise FileFormatError(
            f"path: {os.fspath(path)!r} does not hold a dynmass {kind} (its dynmass_kind is {got!r}); "
            f"read it with dynmass.io.read_dataset"
        )
    for name in map(str, ds.data_vars):  # a split complex variable whose other half is missing
        if name.endswith(("__re", "__im")):
            other = name[:-4] + ("__im" if name.endswith("__re") else "__re")
            raise FileFormatError(f"path: variable {other!r} is missing in {os.fspath(path)!r} "
                                  f"(the other part of the complex {name[:-4]!r})")
    return ds

