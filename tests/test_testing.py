"""dynmass.testing.assert_frf_close: the per-line criterion, the message, the checks."""

from __future__ import annotations

import numpy as np
import pytest

import dynmass as dm
from dynmass.errors import PhysicsError
from dynmass.testing import assert_frf_close

FREQ = np.geomspace(1.0, 1000.0, 31)


@pytest.fixture(scope="module")
def mass() -> dm.DynamicMass:
    # the rigid body's dynamic mass is frequency independent: every line has the same scale
    return dm.RigidBody(500.0, cg=(0, 0, 0.25), inertia=[20.0, 20.0, 30.0]).dynamic_mass(FREQ)


def test_passes_within_rtol_and_names_the_worst_line_and_its_frequency(mass: dm.DynamicMass) -> None:
    assert_frf_close(mass, mass, rtol=0.0)
    data = mass.data.copy()
    data[7, 1, 5] += 500.0 * 2e-6          # 2e-6 of the line's largest entry (the mass, 500 kg)
    data[20, 0, 0] += 500.0 * 5e-6         # the worst line: 5e-6
    bumped = dm.DynamicMass(mass.freq, data, mass.out, mass.inp)
    assert_frf_close(bumped, mass, rtol=6e-6)
    with pytest.raises(AssertionError) as err:
        assert_frf_close(bumped, mass, rtol=1e-6)
    msg = str(err.value)
    assert "2 of 31 lines" in msg
    assert f"worst at line 20 (f = {FREQ[20]:g} Hz)" in msg
    assert f"out {mass.out[0]}, inp {mass.inp[0]}" in msg
    assert "relative error 5.000e-06" in msg


def test_per_line_scales_each_line_by_its_own_largest_entry() -> None:
    # an FRF spanning 12 decades: 1e-9 of the small line is far below the whole array's round-off
    desired = np.array([[1.0, 0.5], [1e12, 2e11]])[:, :, None]
    actual = desired * np.array([1 + 1e-6, 1.0])[:, None, None]
    assert_frf_close(actual, desired, rtol=1e-9, per_line=False)
    with pytest.raises(AssertionError, match="worst at line 0"):
        assert_frf_close(actual, desired, rtol=1e-9)
    assert_frf_close(actual, desired, rtol=0.0, atol=2e-6)      # |error| 1e-6 <= atol


def test_refuses_mismatched_grids_labels_shapes_and_nans(mass: dm.DynamicMass) -> None:
    other = dm.RigidBody(500.0, inertia=[1.0, 1.0, 1.0]).dynamic_mass(FREQ * 1.01)
    with pytest.raises(AssertionError, match="frequency grids"):
        assert_frf_close(other, mass, rtol=1.0)
    with pytest.raises(AssertionError, match="shape"):
        assert_frf_close(mass.data[:, :3], mass, rtol=1.0)
    relabelled = dm.DynamicMass(mass.freq, mass.data, [*mass.out[1:], mass.out[0]], mass.inp)
    with pytest.raises(AssertionError, match="out DOFs"):
        assert_frf_close(relabelled, mass, rtol=1.0)
    a = np.array([1.0, np.nan, 3.0])
    assert_frf_close(a, a.copy(), rtol=0.0)                       # NaN in both: equal
    with pytest.raises(AssertionError, match="line 1"):
        assert_frf_close(a, np.array([1.0, 2.0, 3.0]), rtol=1.0)
    with pytest.raises(PhysicsError, match="rtol"):
        assert_frf_close(a, a, rtol=-1.0)
    with pytest.raises(PhysicsError, match="scalar"):
        assert_frf_close(1.0, a, rtol=1.0)


def test_assert_frf_close_equal_nan():
    a = np.array([1.0, np.nan])
    assert_frf_close(a, a.copy(), rtol=1e-12)  # the same NaN: equal by default
    with pytest.raises(AssertionError):
        assert_frf_close(a, a.copy(), rtol=1e-12, equal_nan=False)
