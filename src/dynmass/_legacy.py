"""Flat keywords of earlier releases mapped onto option groups (private).

One mechanism for every object whose flat keywords were grouped into frozen option
dataclasses (``SineController(compression=...)`` -> ``loop=LoopOptions(...)``,
``HilServer(window=...)`` -> ``link=LinkOptions(...)``): each accepted flat keyword
belongs to one group field; it is moved into its group with one
:class:`DeprecationWarning` text, and the refusals (an unknown keyword, a group of the
wrong type, a flat keyword together with its own group) have one wording.
"""

from __future__ import annotations

import warnings
from collections.abc import Mapping
from dataclasses import replace
from typing import Any

from .errors import InputTypeError

__all__ = ["options_from_flat"]


def options_from_flat(owner: str, classes: Mapping[str, type], given: Mapping[str, Any], flat: Mapping[str, Any],
                      field_group: Mapping[str, str], where: str, stacklevel: int = 3) -> dict[str, Any]:
    """The option groups of ``owner`` from the groups ``given`` and the deprecated ``flat`` keywords.

    Parameters
    ----------
    owner : str
        The class whose constructor is called (named in the messages).
    classes : mapping
        Group keyword -> its frozen dataclass (``{"loop": LoopOptions, ...}``).
    given : mapping
        Group keyword -> the group passed (None or absent: not passed).
    flat : mapping
        The flat keywords passed.
    field_group : mapping
        Each flat keyword ``owner`` still accepts -> the group keyword it belongs to (it
        names a field of that group's dataclass).
    where : str
        The public namespace of the dataclasses, for the messages (``"dm.timedomain"``).
    stacklevel : int
        Of the warning, as the caller would give it to :func:`warnings.warn` (3: the
        user's call of ``owner(...)`` when ``owner.__init__`` calls the caller).

    Returns
    -------
    dict
        Group keyword -> the group: the one given, else the defaults with the flat
        keywords of that group (``dataclasses.replace``, so the group validates them).

    Examples
    --------
    >>> from dataclasses import dataclass
    >>> @dataclass(frozen=True)
    ... class Loop:
    ...     gain: float = 1.0
    >>> import warnings
    >>> with warnings.catch_warnings(record=True) as w:
    ...     warnings.simplefilter("always")
    ...     out = options_from_flat("Thing", {"loop": Loop}, {}, {"gain": 2.0}, {"gain": "loop"}, "dm")
    >>> out["loop"].gain, str(w[0].message)
    (2.0, "Thing: the flat keywords ['gain'] are deprecated; pass loop=Loop(gain=...) instead")
    """
    unknown = sorted(set(flat) - set(field_group))
    if unknown:
        raise InputTypeError(f"{owner}: unexpected keyword(s) {unknown}")
    out: dict[str, Any] = {}
    hints = []
    for group, cls in classes.items():
        value = given.get(group)
        if value is not None and not isinstance(value, cls):
            raise InputTypeError(f"{group}: expected a {where}.{cls.__name__}, got {type(value).__name__}")
        mine = {k: v for k, v in flat.items() if field_group[k] == group}
        if mine and value is not None:
            raise InputTypeError(f"{owner}: give either {group}={cls.__name__}(...) or the keywords {sorted(mine)}, "
                                 "not both")
        out[group] = replace(cls(), **mine) if mine else (cls() if value is None else value)
        if mine:
            hints.append(f"{group}={cls.__name__}(" + ", ".join(f"{k}=..." for k in sorted(mine)) + ")")
    if flat:
        warnings.warn(f"{owner}: the flat keywords {sorted(flat)} are deprecated; pass {'; '.join(hints)} instead",
                      DeprecationWarning, stacklevel=stacklevel + 1)
    return out
