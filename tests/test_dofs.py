"""DOF labels (:mod:`dynmass.dofs`; split from test_foundation.py)."""

from __future__ import annotations

import pytest

import dynmass as dm
from dynmass.errors import (
    LabelError,
)


# ---------------------------------------------------------------- DOF labels
def test_dofs_helper_order_and_validation():
    assert dm.dofs(5, "123456") == tuple((5, c) for c in range(1, 7))
    assert dm.dofs([1, 2], "35") == ((1, 3), (1, 5), (2, 3), (2, 5))
    with pytest.raises(LabelError, match="component"):
        dm.dofs(1, "7")
    with pytest.raises(LabelError, match="duplicate"):
        dm.as_dofs([(1, 1), (1, 1)])
    with pytest.raises(LabelError, match="pair"):
        dm.as_dofs([(1, 2, 3)])
    with pytest.raises(LabelError, match="integer"):
        dm.as_dofs([(1.5, 2)])
    assert dm.as_dofs((3, 4)) == ((3, 4),)
