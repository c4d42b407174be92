"""FRF containers (:mod:`dynmass.frf`): labels, arithmetic, selection, xarray, plots, inverse
(split from test_foundation.py)."""

from __future__ import annotations

import numpy as np
import pytest

import dynmass as dm
from _helpers import F
from dynmass.errors import (
    FrequencyGridError,
    InputTypeError,
    LabelError,
    ShapeError,
    SingularSystemError,
)


# ------------------------------------------------------------- containers
def test_add_sub_align_by_label():
    f = np.array([1.0, 2.0])
    a = dm.DynamicMass(f, np.ones((2, 2, 2)), [(1, 1), (1, 2)], [(1, 1), (1, 2)])
    b = dm.DynamicMass(f, 2 * np.ones((2, 2, 2)), [(1, 2), (2, 1)], [(1, 2), (2, 1)])
    c = a + b
    assert c.out == ((1, 1), (1, 2), (2, 1))
    assert c[(1, 2), (1, 2)][0] == 3.0
    assert c[(1, 1), (2, 1)][0] == 0.0
    assert c[(2, 1), (2, 1)][0] == 2.0
    back = c - b
    assert np.allclose(back.sel(out=a.out, inp=a.inp).data, a.data)
    with pytest.raises(FrequencyGridError):
        a + dm.DynamicMass([1.0, 3.0], np.ones((2, 2, 2)), a.out, a.inp)
    with pytest.raises(InputTypeError):
        a + dm.Accelerance(f, np.ones((2, 2, 2)), a.out, a.inp)


def test_sel_relabel_and_getitem(sc_cb):
    S = sc_cb.dynamic_mass(F[:5])
    s = S.sel(out=[(1, 3)], inp=[(1, 5), (1, 3)])
    assert s.shape == (5, 1, 2)
    assert np.allclose(s.data[:, 0, 1], S[(1, 3), (1, 3)])
    assert S.relabel({1: 13}).out[0] == (13, 1)
    with pytest.raises(LabelError, match="unknown"):
        S.sel(out=[(2, 3)])


def test_to_xarray_complex_and_labels(sc_cb):
    S = sc_cb.dynamic_mass(F[:7])
    da = S.to_xarray()
    assert da.dims == ("freq", "out", "inp")
    assert da.dtype == np.complex128
    assert da["out_node"].dtype.kind == "i" and list(da["out_component"].values) == [1, 2, 3, 4, 5, 6]
    back = dm.DynamicMass.from_xarray(da)
    assert np.array_equal(back.data, S.data) and back.out == S.out


def test_plot_returns_axes(sc_cb):
    import matplotlib

    matplotlib.use("Agg")
    drawn = sc_cb.dynamic_mass(F).plot()
    fig, am = drawn.figure, drawn.axes["frf/magnitude"]
    assert am.get_xscale() == "log" and am.get_yscale() == "log"
    assert len(am.lines) == 6
    import matplotlib.pyplot as plt

    plt.close(fig)


def test_inv_singular_line_names_frequency():
    f = np.array([1.0, 2.0, 3.0])
    d = np.ones((3, 2, 2), complex)
    d[0] = np.eye(2)
    d[2] = np.eye(2)
    with pytest.raises(SingularSystemError, match="2 Hz"):
        dm.DynamicMass(f, d, dm.dofs(1, "12"), dm.dofs(1, "12")).inv()
    with pytest.raises(ShapeError, match="square"):
        dm.Accelerance(f, np.ones((3, 1, 2)), [(1, 1)], dm.dofs(1, "12")).inv()
