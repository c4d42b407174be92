"""Names of a package loaded on first use (PEP 562), for the subpackages (private).

:func:`lazy_package` gives a package's module-level ``__getattr__`` and ``__dir__``:
a name of the ``lazy`` table is imported from its module on first access and kept in
the package namespace; a submodule is imported when asked for as an attribute.
"""

from __future__ import annotations

import importlib
from collections.abc import Callable, Mapping
from typing import Any


def lazy_package(package: str, namespace: dict[str, Any], lazy: Mapping[str, str], submodules: tuple[str, ...],
                 hidden: tuple[str, ...] = ()) -> tuple[Callable[[str], Any], Callable[[], list[str]]]:
    """``(__getattr__, __dir__)`` for the package ``package`` whose ``globals()`` is ``namespace``.

    Parameters
    ----------
    package : str
        The package's ``__name__``.
    namespace : dict
        Its ``globals()``; a loaded name is stored there (the next access is direct).
    lazy : mapping
        Public name -> the module that defines it.
    submodules : tuple of str
        Submodules reachable as attributes (listed by ``dir``).
    hidden : tuple of str
        Further submodules reachable as attributes but not listed (deprecated shims).

    Examples
    --------
    >>> getattr_, dir_ = lazy_package("dynmass.models", {}, {"RigidBody": "dynmass.models.rigid"}, ("rigid",))
    >>> getattr_("RigidBody").__name__, "rigid" in dir_()
    ('RigidBody', True)
    """

    def __getattr__(name: str) -> Any:
        if name in lazy:
            value = getattr(importlib.import_module(lazy[name]), name)
            namespace[name] = value
            return value
        if name in submodules or name in hidden:
            return importlib.import_module(f"{package}.{name}")
        raise AttributeError(f"module {package!r} has no attribute {name!r}")

    def __dir__() -> list[str]:
        return sorted(set(namespace) | set(lazy) | set(submodules))

    return __getattr__, __dir__


def moved_names(module: str, moved: Mapping[str, str]) -> Callable[[str], Any]:
    """A module's ``__getattr__`` for names that moved elsewhere: found there, with a DeprecationWarning.

    Parameters
    ----------
    module : str
        The old module's ``__name__``.
    moved : mapping
        Name -> the module that defines it now.

    Examples
    --------
    >>> import warnings
    >>> getattr_ = moved_names("dynmass.old", {"RigidBody": "dynmass.models.rigid"})
    >>> with warnings.catch_warnings(record=True) as w:
    ...     warnings.simplefilter("always")
    ...     cls = getattr_("RigidBody")
    >>> cls.__name__, "moved to dynmass.models.rigid" in str(w[0].message)
    ('RigidBody', True)
    """

    def __getattr__(name: str) -> Any:
        if name not in moved:
            raise AttributeError(f"module {module!r} has no attribute {name!r}")
        import warnings

        warnings.warn(f"{module}.{name} moved to {moved[name]}.{name}; import it from there "
                      f"(the old place goes in a later release)", DeprecationWarning, stacklevel=2)
        return getattr(importlib.import_module(moved[name]), name)

    return __getattr__
