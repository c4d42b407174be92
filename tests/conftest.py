"""Shared fixtures: the example models, built once per session (they are immutable in use:
a test that needs to modify one makes its own copy)."""

from __future__ import annotations

import numpy as np
import pytest

import dynmass as dm


@pytest.fixture(autouse=True)
def _numpy_print_options():
    """Every test starts and ends with the same numpy print options.

    Importing pyyeti (a reference in several tests) changes them process-wide; an error
    message that prints an array would then depend on which tests ran before it (the
    rendered docs/errors.md did).
    """
    saved = np.get_printoptions()
    yield
    np.set_printoptions(**saved)


@pytest.fixture(scope="session")
def spacecraft() -> dm.CraigBampton:
    """The example spacecraft (Craig-Bampton, all its modes): ``dm.examples.spacecraft()``."""
    return dm.examples.spacecraft()


@pytest.fixture(scope="session")
def shaker_survey():  # -> dm.examples.RatedShaker
    """The example shaker with its head expander, from its survey: ``dm.examples.shaker_survey()``."""
    return dm.examples.shaker_survey()


@pytest.fixture(scope="session")
def survey_fixture() -> dm.RigidBody:
    """The rigid survey fixture of the example shaker: ``dm.examples.survey_fixture()``."""
    return dm.examples.survey_fixture()


# the example spacecraft as FE and its Craig-Bampton model on the base (test_models, test_frf)
@pytest.fixture(scope="module")
def sc_fe():
    return dm.examples.spacecraft_fe()


@pytest.fixture(scope="module")
def sc_cb(sc_fe):
    return sc_fe.craig_bampton(dm.dofs(1, "123456"))
