"""Moved to :mod:`dynmass.workflows` (``run`` and one runner module per kind); this module
is kept so old imports work.

Its names are looked up by module name on first use (as :mod:`dynmass.io` does for
``run_study``), so importing this shim imports no runner until a moved name is asked for.
"""

import importlib
from typing import Any

__all__ = ["RunResult", "run_study"]

#: where the names of the former module live now
_MOVED_TO = tuple(f"dynmass.workflows.{m}" for m in ("run", "_common", "sine", "flight", "closed_loop"))


def __getattr__(name: str) -> Any:
    """The names of the former module (``run_study``, ``RunResult``, the runners' private helpers)."""
    for module in map(importlib.import_module, _MOVED_TO):
        if name in vars(module):
            return vars(module)[name]
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
