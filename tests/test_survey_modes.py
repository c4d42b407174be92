"""fit_modes (pLSCF + LSFD) and ModeFit: pyyeti's ERA system and the built-in shaker survey."""

from __future__ import annotations

import functools

import numpy as np
import pytest
import scipy.linalg as la

import dynmass as dm
from dynmass.survey import fit_modes

# pyyeti.era's doctest system (M = I, damping diagonalised by the modes)
ERA_K = np.array([[4185.1498, 576.6947, 3646.8923], [576.6947, 2104.9252, -28.0450], [3646.8923, -28.0450, 3451.5583]])
ERA_D = np.array([[4.96765646, 0.97182432, 4.0162425], [0.97182432, 6.71403672, -0.86138453],
                  [4.0162425, -0.86138453, 4.28850828]])
ERA_DOFS = [(1, 1), (2, 1), (3, 1)]


def era_accelerance(f: np.ndarray) -> dm.Accelerance:
    """Exact accelerance of M a + D v + K x = F: A = -w^2 (K - w^2 + i w D)^-1 (monolithic solve)."""
    w = 2 * np.pi * f[:, None, None]
    z = ERA_K[None] - w**2 * np.eye(3)[None] + 1j * w * ERA_D[None]
    return dm.Accelerance(f, -(w**2) * np.linalg.inv(z), ERA_DOFS, ERA_DOFS)


def test_era_system_poles_and_shapes() -> None:
    frf = era_accelerance(np.linspace(0.2, 20.0, 2000))
    fit = fit_modes(frf, band=(0.5, 20.0), orders=20)
    np.testing.assert_allclose(fit.freq, [1.33603, 7.39083, 13.79671], atol=1e-4)
    np.testing.assert_allclose(fit.zeta, [0.02, 0.075, 0.05], atol=1e-4)
    # against the eigensolution itself, and the shapes (mass-normalised, M = I)
    w2, phi = la.eigh(ERA_K)
    wn = np.sqrt(w2)
    zeta = np.diag(phi.T @ ERA_D @ phi) / (2 * wn)
    np.testing.assert_allclose(fit.freq, wn / (2 * np.pi), rtol=1e-6)
    np.testing.assert_allclose(fit.zeta, zeta, rtol=1e-5)
    mm = fit.to_modal_model()
    assert np.all(np.diag(dm.mac(mm.shapes, phi)) > 1 - 1e-8)
    np.testing.assert_allclose(np.abs(mm.shapes), np.abs(phi), atol=1e-5)
    assert np.all(fit.mpc > 1 - 1e-8)
    # one reference is enough for distinct modes
    one = fit_modes(frf.sel(inp=[(1, 1)]), band=(0.5, 20.0), orders=30)
    np.testing.assert_allclose(one.freq, wn / (2 * np.pi), rtol=1e-6)
    # the synthesised FRF reproduces the data
    err = np.abs(fit.synthesize().data - fit.frf.data).max() / np.abs(fit.frf.data).max()
    assert err < 1e-5


def test_manual_selection_and_diagram_marks() -> None:
    frf = era_accelerance(np.linspace(0.2, 20.0, 1000))
    fit = fit_modes(frf, band=(0.5, 20.0), orders=16, select=None)
    assert fit.n_modes == 0
    with pytest.raises(dm.errors.PhysicsError, match="no pole selected"):
        fit.to_modal_model()
    fit.select([13.8, 1.3, 7.4])
    np.testing.assert_allclose(fit.freq, [1.33603, 7.39083, 13.79671], atol=1e-4)
    assert all(s.shape == p.freq.shape for s, p in zip(fit.status, fit.poles))
    assert (fit.status[-1] == 4).sum() >= 3  # the three modes are stable in f, d and vector


@functools.cache
def shaker_fit() -> tuple[dm.survey.ModeFit, dm.ModalModel]:
    """FRFs of the full shaker + fixture (18 modes) at table + body per table forces, 2 % noise."""
    ex = dm.examples
    f = np.geomspace(1.0, 100.0, 4000)
    a = ex.shaker_survey().accelerance(f, out=ex.SURVEY_DOFS, inp=ex.TABLE_DOFS)
    rng = np.random.default_rng(0)
    noise = 0.02 * (rng.standard_normal(a.shape) + 1j * rng.standard_normal(a.shape)) / np.sqrt(2)
    noisy = dm.Accelerance(f, a.data * (1 + noise), a.out, a.inp)
    return fit_modes(noisy, band=(1.5, 100.0), orders=40), ex.shaker_survey(n_modes=12, dofs=ex.SURVEY_DOFS)


def subspace_mac(fitted: np.ndarray, true: np.ndarray, freq: np.ndarray, tol: float = 2e-3) -> np.ndarray:
    """MAC of each true mode with the span of the fitted modes of its (repeated) frequency.

    A repeated root (the shaker is axisymmetric) has no preferred basis; for an
    isolated mode this is the ordinary MAC.
    """
    out = np.empty(true.shape[1])
    for j in range(true.shape[1]):
        group = np.abs(freq - freq[j]) <= tol * freq[j]
        q, _ = np.linalg.qr(fitted[:, group])
        out[j] = np.sum((q.T @ true[:, j]) ** 2) / np.sum(true[:, j] ** 2)
    return out


def test_shaker_survey_modes_with_2pct_noise() -> None:
    fit, true = shaker_fit()
    assert fit.n_modes == 12
    np.testing.assert_allclose(fit.freq, true.freq, rtol=1e-3)
    np.testing.assert_allclose(fit.zeta, true.zeta, rtol=0.10)
    mm = fit.to_modal_model()
    assert mm.dofs == true.dofs
    assert subspace_mac(mm.shapes, true.shapes, true.freq).min() >= 0.995
    # mass scaling: the driving-point modal constants phi_k^2 of each cluster
    dp = [true.dofs.index(d) for d in dm.examples.TABLE_DOFS]
    for f0 in np.unique(np.round(true.freq, 2)):
        g = np.abs(true.freq - f0) < 0.01
        q_true = true.shapes[dp][:, g] @ true.shapes[dp][:, g].T
        q_fit = mm.shapes[dp][:, g] @ mm.shapes[dp][:, g].T
        assert np.abs(q_fit - q_true).max() <= 0.05 * np.abs(q_true).max()


def test_sine_test_on_fitted_survey_reproduces_true_peaks() -> None:
    fit, true = shaker_fit()
    ex = dm.examples
    f = np.geomspace(5.0, 100.0, 1500)
    level = dm.SineProfile.from_g([5.0, 100.0], 1.0)
    z = (ex.SHAKER_TABLE, 3)
    args = (ex.spacecraft(), ex.TABLE_DOFS, z, z, level, f)
    kw = dict(fixture=ex.survey_fixture(), body=ex.SHAKER_BODY)
    ref = dm.sine_test(true, *args, **kw)
    got = dm.sine_test(fit.to_modal_model(), *args, **kw)
    for res_a, res_b in ((ref, got),):
        ry_a, ry_b = np.abs(res_a.armature_relative[:, 4]).max(), np.abs(res_b.armature_relative[:, 4]).max()
        my_a, my_b = np.abs(res_a.force("My")).max(), np.abs(res_b.force("My")).max()
        assert abs(ry_b / ry_a - 1) < 0.02
        assert abs(my_b / my_a - 1) < 0.02


def test_plot_and_uff55_roundtrip(tmp_path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    frf = era_accelerance(np.linspace(0.2, 20.0, 800))
    fit = fit_modes(frf, band=(0.5, 20.0), orders=12)
    ax = fit.plot_stabilization().ax
    assert ax.get_xlabel() == "frequency (Hz)" and "model order" in ax.get_ylabel()
    path = fit.write_uff(tmp_path / "modes.uff")
    back = dm.io.read_modal_model(path)
    np.testing.assert_allclose(back.freq, fit.freq, rtol=1e-5)
    np.testing.assert_allclose(back.zeta, fit.zeta, rtol=1e-4)
    assert np.all(np.diag(dm.mac(back, fit.to_modal_model())) > 1 - 1e-8)


def test_bad_inputs_are_refused() -> None:
    frf = era_accelerance(np.linspace(0.2, 20.0, 100))
    with pytest.raises(dm.errors.PhysicsError, match="band"):
        fit_modes(frf, band=(10.0, 5.0))
    with pytest.raises(dm.errors.InputTypeError, match="frf"):
        fit_modes(frf.inv())
    with pytest.raises(dm.errors.InputTypeError, match="quantity"):
        fit_modes(frf, quantity="force")
    fit = fit_modes(frf.sel(out=[(1, 1), (2, 1)], inp=[(3, 1)]), orders=10)
    with pytest.raises(dm.errors.LabelError, match="driving_points"):
        fit.to_modal_model()


def test_participation_factors_are_the_companion_eigenvectors() -> None:
    """L_r from the null vectors of A(z_r)^T (batched SVD) = the first block of the companion eigenvectors."""
    from dynmass.survey import polymax

    rng = np.random.default_rng(3)
    p, n_in = 6, 3
    alpha = rng.standard_normal((p * n_in, n_in))
    k = p * n_in
    comp = np.zeros((k, k))
    comp[: k - n_in, n_in:] = np.eye(k - n_in)
    comp[k - n_in :, :] = -np.hstack([alpha[j * n_in : (j + 1) * n_in].T for j in range(p)])
    z, vec = np.linalg.eig(comp)  # the independent reference: eigenvectors [L; z L; ...]
    got = polymax._participation(alpha, z, p, n_in)
    ref = vec[:n_in].T / np.linalg.norm(vec[:n_in].T, axis=1, keepdims=True)
    mac = np.abs(np.sum(ref.conj() * got, axis=1)) ** 2
    np.testing.assert_allclose(mac, 1.0, atol=1e-8)


def test_poles_are_the_eigenvalues_of_the_textbook_companion() -> None:
    """_poles (eigenvalues of the similar J C^T J) = ln(eig(C)) / dt of the companion C written out."""
    from dynmass.survey import polymax

    rng = np.random.default_rng(7)
    p, n_in, dt = 5, 3, 1e-3
    k = p * n_in
    alpha = 0.3 * rng.standard_normal((k, n_in))
    m = np.zeros((k + n_in, k + n_in))  # reduced normal matrix whose solution is alpha: [[I, -alpha], [., .]]
    m[:k, :k] = np.eye(k)
    m[:k, k:] = -alpha
    comp = np.zeros((k, k))
    comp[: k - n_in, n_in:] = np.eye(k - n_in)
    comp[k - n_in :, :] = -np.hstack([alpha[j * n_in : (j + 1) * n_in].T for j in range(p)])
    lam = np.log(np.linalg.eigvals(comp).astype(complex)) / dt
    lam = np.sort_complex(lam[(lam.imag > 0) & (lam.real < 0)])
    assert lam.size >= 2  # the check can fail: there are stable poles to compare
    got = polymax._poles(m, p, n_in, dt, 0.0, 1.0 / dt)
    np.testing.assert_allclose(np.sort_complex(got.lam), lam, rtol=1e-10)


def test_batched_span_check_is_the_least_squares_projection() -> None:
    """_in_span_rows (one batched SVD, used by the stability marks) = |P v|^2 / |v|^2 of the lstsq projector."""
    from dynmass.survey.modefit import _in_span_rows

    rng = np.random.default_rng(5)
    bases = rng.standard_normal((6, 2, 4)) + 1j * rng.standard_normal((6, 2, 4))
    bases[3, 1] = 2.0 * bases[3, 0]  # a rank-deficient pair (a repeated root's duplicate vector)
    v = rng.standard_normal((6, 4)) + 1j * rng.standard_normal((6, 4))
    v[0] = 0.3 * bases[0, 0] - 1.2j * bases[0, 1]  # in the span: 1
    ref = []
    for b, x in zip(bases, v):
        coef = np.linalg.lstsq(b.T, x, rcond=None)[0]
        ref.append(np.sum(np.abs(b.T @ coef) ** 2) / np.sum(np.abs(x) ** 2))
    got = _in_span_rows(v, bases)
    np.testing.assert_allclose(got, ref, rtol=1e-12)
    assert abs(got[0] - 1.0) < 1e-12 and got.min() < 0.9  # the check can fail both ways
