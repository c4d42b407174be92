"""Moved to :mod:`dynmass.examples.export` (this module is kept so old imports work).

Its names are looked up by module name on first use, so importing this shim imports no
example until a moved name is asked for.
"""

import importlib
from typing import Any

__all__ = ["SETS", "export_examples"]


def __getattr__(name: str) -> Any:
    """``SETS`` and ``export_examples`` of :mod:`dynmass.examples.export`."""
    module = importlib.import_module("dynmass.examples.export")
    if name in vars(module):
        return vars(module)[name]
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
