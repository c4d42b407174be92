"""Correlation: MAC, cross-orthogonality, FRAC, pairing and matrix_plot."""

from __future__ import annotations

import numpy as np
import pytest

import dynmass as dm


def fe() -> dm.FEModel:
    return dm.examples.shaker_fe(fixture=dm.examples.survey_fixture())


def test_mac_is_scale_and_phase_invariant_and_detects_orthogonality() -> None:
    rng = np.random.default_rng(0)
    phi = np.linalg.qr(rng.standard_normal((10, 4)))[0]
    scaled = phi * np.array([2.0, -1.0, 1j, 3 * np.exp(0.4j)])
    m = dm.mac(phi, scaled)
    np.testing.assert_allclose(m, np.eye(4), atol=1e-12)
    assert dm.mac(phi).shape == (4, 4)
    v = rng.standard_normal(10)
    w = rng.standard_normal(10)
    expect = (v @ w) ** 2 / ((v @ v) * (w @ w))
    assert dm.mac(v, w)[0, 0] == pytest.approx(expect, rel=1e-12)


def test_mac_of_modal_models_uses_common_dofs() -> None:
    full = dm.examples.shaker_survey(n_modes=8)
    part = full.sel(dm.examples.SURVEY_DOFS)
    m = dm.mac(full, part)
    assert m.shape == (8, 8)
    np.testing.assert_allclose(np.diag(m), 1.0, atol=1e-12)


def test_cross_orthogonality_of_fe_modes_with_their_mass_is_identity() -> None:
    model = fe()
    mm = model.modes().truncate(n_modes=8)
    c = dm.cross_orthogonality(mm.shapes * 7.0, mm.shapes, model.M)  # any scaling of the test set
    np.testing.assert_allclose(np.abs(c), np.eye(8), atol=1e-8)
    lo, hi = dm.AKERS_SILLS["strict"]
    assert (lo, hi) == (0.95, 0.05) and dm.AKERS_SILLS["acceptable"] == (0.90, 0.10)
    with pytest.raises(dm.errors.ShapeError, match="mass"):
        dm.cross_orthogonality(mm.shapes, mm.shapes, np.eye(3))


def test_frac_and_pairing() -> None:
    survey = dm.examples.shaker_survey(n_modes=8, dofs=dm.examples.SURVEY_DOFS)
    f = np.geomspace(2.0, 30.0, 500)
    a = survey.accelerance(f, inp=dm.examples.TABLE_DOFS)
    np.testing.assert_allclose(dm.frac(a, a * 2.0), 1.0, atol=1e-12)
    shifted = dm.ModalModel(survey.shapes, survey.freq * 1.05, survey.zeta, None, survey.dofs)
    assert dm.frac(a, shifted.accelerance(f, inp=dm.examples.TABLE_DOFS)).max() < 0.99
    perm = [3, 0, 7, 1, 2, 6, 5, 4]
    other = dm.ModalModel(survey.shapes[:, perm], survey.freq[perm] * 1.01, survey.zeta[perm], None, survey.dofs)
    table = dm.pair_modes(other, survey)
    # repeated roots: any mode of the same frequency is a valid partner
    np.testing.assert_allclose(table.freq_error, 0.01, rtol=1e-9)
    assert np.all(table.mac > 1 - 1e-9)
    assert "MAC" in str(table)


def test_matrix_plot_outlines_threshold_violations() -> None:
    import matplotlib

    matplotlib.use("Agg")
    m = np.array([[0.99, 0.2], [0.01, 0.85]])
    ax = dm.matrix_plot(m, thresholds=dm.AKERS_SILLS["acceptable"]).ax
    assert len(ax.patches) == 2  # 0.2 off-diagonal and 0.85 diagonal
