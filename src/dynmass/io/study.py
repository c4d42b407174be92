"""Moved to :mod:`dynmass.workflows` (``schema``, ``load``); this module is kept so old
imports work.

Its names are looked up by module name on first use (as :mod:`dynmass.io` does for
``load_study``), so importing ``dynmass.io`` or this shim imports nothing above the file
formats until a moved name is asked for.
"""

import importlib
from typing import Any

__all__ = [
    "Study",
    "SineTestStudy",
    "FlightStudy",
    "ClosedLoopStudy",
    "ModelRef",
    "FrequencyGrid",
    "load_study",
    "parse_study",
    "parse_dofs",
    "study_text",
]

#: where the names of the former module live now
_MOVED_TO = ("dynmass.workflows.schema", "dynmass.workflows.load")


def __getattr__(name: str) -> Any:
    """The names of the former module (the study models, the loader, ``G``, private helpers)."""
    for module in map(importlib.import_module, _MOVED_TO):
        if name in vars(module):
            return vars(module)[name]
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
