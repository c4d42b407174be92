"""Models: dynamic mass and accelerance from every kind of model (split from test_foundation.py).

Every check is against an independent reference: closed-form 1- and 2-DOF systems,
the exact FE condensation, a direct solve of (K - w^2 M + i w C), hand values.
"""

from __future__ import annotations

import numpy as np
import pytest

import dynmass as dm
from _helpers import F, W
from dynmass.errors import (
    FrequencyGridError,
    InputTypeError,
    LabelError,
    PhysicsError,
    ShapeError,
    SingularSystemError,
)
from dynmass.testing import assert_frf_close


# ------------------------------------------------------------ closed forms
def sdof_base_cb(m=2.0, fn=10.0, zeta=0.03):
    """Mass m on spring/damper to the base: CB model with one mode."""
    return dm.CraigBampton([[m]], [[np.sqrt(m)]], [fn], zeta, boundary=[(1, 3)])


def test_one_dof_base_driven_dynamic_mass_closed_form():
    m, fn, zeta = 2.0, 10.0, 0.03
    wn = 2 * np.pi * fn
    S = sdof_base_cb(m, fn, zeta).dynamic_mass(F).data[:, 0, 0]
    # transmitted force / base acceleration: m (k + i w c) / (k - m w^2 + i w c)
    k, c = m * wn**2, 2 * m * zeta * wn
    exact = m * (k + 1j * W * c) / (k - m * W**2 + 1j * W * c)
    assert_frf_close(S, exact, rtol=1e-12, per_line=False)


def test_two_dof_chain_fe_condensation_closed_form():
    # base (DOF 1) -k1- m2 -k2- m3, free; drive at base: S = f / a_base
    m1, m2, m3, k1, k2 = 1.0, 3.0, 2.0, 4.0e4, 9.0e4
    M = np.diag([m1, m2, m3])
    K = np.array([[k1, -k1, 0], [-k1, k1 + k2, -k2], [0, -k2, k2]])
    fe = dm.FEModel(M, K, dofs=[(1, 1), (2, 1), (3, 1)])
    S = fe.dynamic_mass(F, [(1, 1)]).data[:, 0, 0]
    # independent: solve the interior for unit base displacement, force at base
    ex = np.empty(F.size, complex)
    for i, w in enumerate(W):
        z = K - w**2 * M
        x_int = np.linalg.solve(z[1:, 1:], -z[1:, 0])
        f0 = z[0, 0] + z[0, 1:] @ x_int
        ex[i] = f0 / (-(w**2))
    assert_frf_close(S, ex, rtol=1e-12, per_line=False)
    # the same system as a CB model with both modes kept
    cb = fe.craig_bampton([(1, 1)])
    assert_frf_close(cb.dynamic_mass(F).data[:, 0, 0], ex, rtol=1e-9, per_line=False)
    assert cb.mbb[0, 0] == pytest.approx(m1 + m2 + m3)


def test_rigid_body_mass_matrix_hand_values():
    m, cg, inertia = 100.0, np.array([0.1, -0.2, 0.5]), np.array([[10.0, 1.0, 0.5], [1.0, 12.0, -0.3], [0.5, -0.3, 8.0]])
    mm = dm.RigidBody(m, cg, inertia, ref=(0, 0, 0)).mass_matrix
    x, y, z = cg
    assert np.allclose(mm[:3, :3], m * np.eye(3))
    # static unbalance: moment about ref of F = m a (translation) is r x F
    assert mm[3, 1] == pytest.approx(-m * z) and mm[3, 2] == pytest.approx(m * y)
    assert mm[4, 0] == pytest.approx(m * z) and mm[5, 0] == pytest.approx(-m * y)
    # parallel axis: Ixx = Ixx_cg + m (y^2 + z^2), Ixy = Ixy_cg - m x y
    assert mm[3, 3] == pytest.approx(10.0 + m * (y * y + z * z))
    assert mm[3, 4] == pytest.approx(1.0 - m * x * y)
    assert mm[5, 5] == pytest.approx(8.0 + m * (x * x + y * y))
    assert np.allclose(mm, mm.T)
    # a rigid body moved with a_ref, alpha: the force/moment from first principles
    rng = np.random.default_rng(0)
    a, al = rng.normal(size=3), rng.normal(size=3)
    a_cg = a + np.cross(al, cg)
    force = m * a_cg
    moment = np.cross(cg, force) + inertia @ al
    assert np.allclose(mm @ np.r_[a, al], np.r_[force, moment])


def test_rigid_body_dynamic_mass_is_constant_and_labelled():
    b = dm.RigidBody(5.0, (0, 0, 0.1), [1, 1, 1], node=7)
    S = b.dynamic_mass(F[:3])
    assert S.out == dm.dofs(7, "123456")
    assert np.allclose(S.data, b.mass_matrix)


# ------------------------------------------------ Craig-Bampton vs FE exact
def test_craig_bampton_all_modes_equals_exact_condensation(sc_fe, sc_cb):
    base = dm.dofs(1, "123456")
    S_cb = sc_cb.dynamic_mass(F).data
    S_fe = sc_fe.dynamic_mass(F, base).data
    assert_frf_close(S_cb, S_fe, rtol=1e-8)


def test_static_limit_and_effective_masses(sc_cb):
    S0 = sc_cb.dynamic_mass([0.0]).data[0]
    assert np.allclose(S0, sc_cb.mbb, rtol=0, atol=1e-12 * np.abs(sc_cb.mbb).max())
    eff = sc_cb.effective_mass()
    assert np.allclose(eff.per_mode.sum(0) + eff.residual, sc_cb.mbb, atol=1e-9 * sc_cb.mbb.max())
    # all modes kept: residual mass is zero up to the penalty modes; S(inf) -> residual
    S_hi = sc_cb.dynamic_mass([1e7]).data[0]
    assert np.allclose(S_hi.real, eff.residual, atol=1e-4 * sc_cb.mbb.max())
    assert eff.cumulative[-1] == pytest.approx(100.0 * (1 - np.diag(eff.residual) / np.diag(sc_cb.mbb)))
    assert "residual" in eff.table()


def test_rigid_mass_matches_rigid_body_of_lumped_masses(sc_fe, sc_cb):
    # total mass equals the trace of the translational mass of the FE model / 3
    m_total = np.trace(sc_fe.M[0::6, 0::6] + sc_fe.M[1::6, 1::6] + sc_fe.M[2::6, 2::6]) / 3
    assert sc_cb.mbb[0, 0] == pytest.approx(m_total, rel=1e-12)
    assert 950 < m_total < 1100


def test_dynamic_mass_reciprocity(sc_cb):
    S = sc_cb.dynamic_mass(F).data
    assert_frf_close(S, np.swapaxes(S, 1, 2), rtol=1e-13, per_line=False)


def test_modal_acceleration_and_interface_force(sc_cb):
    a_b = np.zeros(6)
    a_b[2] = 1.0
    aq = sc_cb.modal_acceleration(F, a_b)
    # Eq. 7: f = M_RR a_b + M_ER a_q
    f = sc_cb.mbb @ a_b + aq @ sc_cb.mbq.T
    assert_frf_close(f, sc_cb.interface_force(F, a_b), rtol=1e-12, per_line=False)
    # Eq. 8: M_RE a_b + Z a_q = 0
    z = 1.0 / sc_cb.admittance(F)
    assert np.max(np.abs(sc_cb.mbq.T @ a_b + z * aq)) < 1e-9 * np.abs(sc_cb.mbq).max()


def test_recovery_equals_fe_interior_response(sc_fe, sc_cb):
    # base driven with unit vertical acceleration: interior response from the FE model directly
    base = dm.dofs(1, "123456")
    b = np.array([sc_fe.dofs.index(d) for d in base])
    i = np.setdiff1d(np.arange(sc_fe.n), b)
    K, M, C = sc_fe.K, sc_fe.M, sc_fe.C
    a_b = np.array([0, 0, 1.0, 0, 0.3, 0])
    outs = [(201, 1), (202, 3), (4, 2), (1, 3)]
    rec = sc_cb.recover(F, a_b, outputs=outs)
    x_b = -a_b / W[:, None] ** 2
    z = K[None] - W[:, None, None] ** 2 * M[None] + 1j * W[:, None, None] * C[None]
    rhs = -(z[:, i][:, :, b] @ x_b[..., None])
    x_i = np.linalg.solve(z[:, i][:, :, i], rhs)[..., 0]
    x = np.zeros((F.size, sc_fe.n), complex)
    x[:, b], x[:, i] = x_b, x_i
    acc = -(W[:, None] ** 2) * x
    want = acc[:, [sc_fe.dofs.index(o) for o in outs]]
    assert_frf_close(rec[..., None], want[..., None], rtol=1e-8)


def test_modal_accelerance_equals_direct_solve_classical_damping():
    # cantilevered (no rigid modes) with Rayleigh damping C = a M + b K
    fe0 = dm.examples.spacecraft_fe(stiffness_damping=0.0)
    keep = [k for k, d in enumerate(fe0.dofs) if d[0] != 1]
    M = fe0.M[np.ix_(keep, keep)]
    K = fe0.K[np.ix_(keep, keep)]
    C = 0.8 * M + 1.5e-4 * K
    fe = dm.FEModel(M, K, C, [fe0.dofs[k] for k in keep])
    mm = fe.modes()
    out = [(201, 1), (202, 3), (4, 2)]
    inp = [(201, 3), (301, 2)]
    A_modal = mm.accelerance(F, out=out, inp=inp).data
    A_direct = fe.accelerance(F, out=out, inp=inp).data
    assert_frf_close(A_modal, A_direct, rtol=1e-8)
    assert mm.zeta[0] == pytest.approx(0.5 * (0.8 / (2 * np.pi * mm.freq[0]) + 1.5e-4 * 2 * np.pi * mm.freq[0]))


def test_free_free_rigid_modes_and_dynamic_mass_from_modes(sc_fe):
    mm = sc_fe.modes()
    assert int(mm.rigid.sum()) == 6
    base = dm.dofs(1, "123456")
    # free-free dynamic mass at the base from all modes = exact condensation
    S_modal = mm.dynamic_mass(F, out=base).data
    S_fe = sc_fe.dynamic_mass(F, base).data
    assert_frf_close(S_modal, S_fe, rtol=1e-7)
    # rigid-only model gives the rigid mass (Eq. 34, rigid term phi phi^T / mu)
    rig = dm.ModalModel(mm.shapes[:, mm.rigid], np.zeros(6), 0.0, dofs=mm.dofs)
    S_r = rig.dynamic_mass(F[:2], out=base).data[0].real
    cb = sc_fe.craig_bampton(base, n_modes=2)
    assert np.allclose(S_r, cb.mbb, atol=1e-8 * cb.mbb.max())


def test_full_damping_matrix_reduces_to_modal_damping():
    rng = np.random.default_rng(2)
    shapes = rng.normal(size=(5, 4))
    fn = np.array([3.0, 7.0, 11.0, 20.0])
    zeta = np.array([0.01, 0.02, 0.05, 0.03])
    dofs = dm.dofs(1, "12345")
    a = dm.ModalModel(shapes, fn, zeta, dofs=dofs).accelerance(F)
    B = np.diag(2 * zeta * 2 * np.pi * fn)
    b = dm.ModalModel(shapes, fn, 0.0, dofs=dofs, damping=B).accelerance(F)
    assert_frf_close(b.data, a.data, rtol=1e-12)


def test_inverse_round_trip_and_accelerance_of_cb(sc_cb):
    S = sc_cb.dynamic_mass(F)
    A = S.inv()
    assert isinstance(A, dm.Accelerance)
    assert_frf_close(A.inv().data, S.data, rtol=1e-10)
    eye = S.data @ A.data
    assert np.allclose(eye, np.eye(6), atol=1e-9)


# ---------------------------------------------------------------- bad input
@pytest.mark.parametrize(
    "kwargs, err, match",
    [
        (dict(mbb=np.eye(5)), ShapeError, "boundary|mbq"),
        (dict(mbb=np.diag([1, 1, 1, 1, 1, -1.0])), PhysicsError, "positive definite"),
        (dict(mbb=np.eye(6) + np.triu(np.ones((6, 6)), 1)), PhysicsError, "symmetric"),
        (dict(zeta=-0.01), PhysicsError, "zeta"),
        (dict(gen_mass=0.0), PhysicsError, "gen_mass"),
        (dict(freq=[np.nan, 2.0]), PhysicsError, "NaN"),
        (dict(freq=[1.0]), ShapeError, "freq"),
        (dict(mbq=np.ones((5, 2))), ShapeError, "mbq"),
    ],
)
def test_craig_bampton_bad_input(kwargs, err, match):
    args = dict(mbb=np.eye(6) * 10, mbq=np.ones((6, 2)), freq=[1.0, 2.0], zeta=0.02)
    args.update(kwargs)
    with pytest.raises(err, match=match):
        dm.CraigBampton(**args)


def test_fe_bad_input():
    with pytest.raises(PhysicsError, match="symmetric"):
        dm.FEModel(np.eye(2), np.array([[1.0, 2.0], [0.0, 1.0]]), dofs=dm.dofs(1, "12"))
    with pytest.raises(PhysicsError, match="positive definite"):
        dm.FEModel(np.diag([1.0, -1.0]), np.eye(2), dofs=dm.dofs(1, "12"))
    with pytest.raises(ShapeError):
        dm.FEModel(np.eye(2), np.eye(3), dofs=dm.dofs(1, "12"))
    with pytest.raises(ShapeError, match="dofs"):
        dm.FEModel(np.eye(2), np.eye(2), dofs=dm.dofs(1, "123"))
    with pytest.raises(PhysicsError, match="NaN"):
        dm.FEModel(np.eye(2), np.array([[np.inf, 0], [0, 1.0]]), dofs=dm.dofs(1, "12"))
    fe = dm.FEModel(np.eye(2), np.eye(2), dofs=dm.dofs(1, "12"))
    with pytest.raises(LabelError, match="unknown"):
        fe.dynamic_mass([1.0], [(9, 1)])
    with pytest.raises(FrequencyGridError, match="0 Hz"):
        fe.dynamic_mass([0.0, 1.0], [(1, 1)])


def test_frequency_grid_errors(sc_cb):
    with pytest.raises(FrequencyGridError, match="increasing"):
        sc_cb.dynamic_mass([1.0, 3.0, 2.0])
    with pytest.raises(FrequencyGridError, match=">= 0"):
        sc_cb.dynamic_mass([-1.0, 3.0])
    with pytest.raises(PhysicsError, match="NaN"):
        sc_cb.dynamic_mass([1.0, np.nan])
    with pytest.raises(InputTypeError):
        sc_cb.dynamic_mass("10 Hz")


def test_modal_and_rigid_bad_input():
    with pytest.raises(ShapeError, match="dofs"):
        dm.ModalModel(np.ones((3, 2)), [1.0, 2.0], 0.01, dofs=dm.dofs(1, "12"))
    with pytest.raises(PhysicsError, match="freq"):
        dm.ModalModel(np.ones((2, 2)), [-1.0, 2.0], 0.01, dofs=dm.dofs(1, "12"))
    mm = dm.ModalModel(np.ones((2, 2)), [1.0, 2.0], 0.01, dofs=dm.dofs(1, "12"))
    with pytest.raises(LabelError, match="unknown"):
        mm.accelerance([1.0], out=[(3, 3)])
    with pytest.raises(ShapeError, match="as many"):
        mm.dynamic_mass([1.0], out=[(1, 1)], inp=dm.dofs(1, "12"))
    undamped = dm.ModalModel(np.ones((1, 1)), [5.0], 0.0, dofs=[(1, 1)])
    with pytest.raises(SingularSystemError, match="5 Hz"):
        undamped.accelerance([4.0, 5.0])
    with pytest.raises(PhysicsError, match="mass"):
        dm.RigidBody(-1.0, (0, 0, 0), [1, 1, 1])
    with pytest.raises(PhysicsError, match="positive definite"):
        dm.RigidBody(1.0, (0, 0, 0), [1, -1, 1])
    with pytest.raises(ShapeError, match="cg"):
        dm.RigidBody(1.0, (0, 0), [1, 1, 1])


def test_memory_bounded_chunking_matches_unchunked(monkeypatch, sc_cb):
    from dynmass.models import _kernel

    full = sc_cb.dynamic_mass(F).data
    monkeypatch.setattr(_kernel, "CHUNK_BYTES", 4096)
    chunked = sc_cb.dynamic_mass(F).data
    assert_frf_close(chunked, full, rtol=1e-14, per_line=False)
    monkeypatch.setattr(_kernel, "TABLE_BYTES", 16)  # force the batched branch
    batched = sc_cb.dynamic_mass(F).data
    assert_frf_close(batched, full, rtol=1e-13, per_line=False)


def test_beam_lumped_mass_has_the_section_rotary_inertia_about_each_axis():
    """Half the beam at each end: mass rho A L / 2; about local y the rotary inertia
    (rho A L / 2) L^2 / 12 + rho Iy L / 2, about local z the same with Iz, polar rho J L / 2."""
    from dynmass.models.elements import Assembly

    L, rho, A, Iy, Iz, J = 2.0, 2700.0, 1e-3, 3e-6, 1e-6, 4e-6
    asm = Assembly()
    asm.node(1, (0.0, 0.0, 0.0))
    asm.node(2, (0.0, L, 0.0))  # along global y; local y = cross(up=z, y) = -x, local z = z
    asm.beam(1, 2, E=70e9, G=27e9, A=A, Iy=Iy, Iz=Iz, J=J, rho=rho)
    fe = asm.build()
    mh = 0.5 * rho * A * L
    d = np.diag(fe.M)[:6]
    np.testing.assert_allclose(d[:3], mh, rtol=1e-14)
    np.testing.assert_allclose(d[3], mh * L**2 / 12 + 0.5 * rho * Iy * L, rtol=1e-14)  # about global x = -local y
    np.testing.assert_allclose(d[4], 0.5 * rho * J * L, rtol=1e-14)  # polar, about the beam axis
    np.testing.assert_allclose(d[5], mh * L**2 / 12 + 0.5 * rho * Iz * L, rtol=1e-14)  # about z = local z
    assert fe.M.sum() == pytest.approx(fe.M.trace())  # no coupling terms for a beam along an axis


# ------------------------------------------------ issue 13: real Nastran boundary masses
def _pyyeti_data(name):
    pytest.importorskip("pyyeti")
    import pathlib

    import pyyeti

    path = pathlib.Path(pyyeti.__file__).parent / "tests" / "nas2cam_extseout" / name
    if not path.exists():
        pytest.skip(f"pyyeti's test data {name} is not installed")
    return path


def test_inboard_craig_bampton_with_round_off_null_mass_direction_is_accepted_and_exact():
    # pyyeti's inboard.op4 (Nastran EXTSEOUT, 4 boundary grids + 8 modes): its M_RR has a
    # null direction at -1.4e-16 of the largest eigenvalue, which a Cholesky test refused.
    op4 = pytest.importorskip("pyyeti.nastran.op4")
    mats = op4.read(str(_pyyeti_data("inboard.op4")))
    m, k = mats["mxx"], mats["kxx"]
    b, q = slice(0, 24), slice(24, 32)
    w_rr = np.linalg.eigvalsh(m[b, b])
    assert w_rr[0] < 0 and abs(w_rr[0]) <= 24 * np.finfo(float).eps * w_rr[-1]  # the data is as described
    fn = np.sqrt(np.diag(k)[q]) / (2 * np.pi)
    zeta = 0.02
    cb = dm.CraigBampton(m[b, b], m[b, q], fn, zeta, None, dm.dofs([3, 11, 19, 27]), None, k[b, b])
    # independent reference: impose x_b and solve the full CB equations for q at each line,
    # F_b = (K_bb - w^2 M_bb) x_b - w^2 M_bq q,  (K_qq - w^2 I + i w C_qq) q = w^2 M_qb x_b, a = -w^2 x
    f = np.array([0.7, 3.0, 17.0, 150.0])
    S = cb.dynamic_mass(f).data
    for i, fi in enumerate(f):
        w = 2 * np.pi * fi
        cqq = np.diag(2 * zeta * 2 * np.pi * fn)
        zq = k[q, q] - w**2 * m[q, q] + 1j * w * cqq
        qx = np.linalg.solve(zq, w**2 * m[q, b])
        force = (k[b, b] - w**2 * m[b, b]) - w**2 * m[b, q] @ qx
        ref = force / (-(w**2))
        assert_frf_close(S[i], ref, rtol=1e-10, per_line=False)
    # a clearly indefinite boundary mass is still refused
    bad = m[b, b] - 1e-7 * w_rr[-1] * np.eye(24)  # 100x the semi-definiteness tolerance (1e-9), not at it
    with pytest.raises(PhysicsError, match="mbb"):
        dm.CraigBampton(bad, m[b, q], fn, zeta, None, dm.dofs([3, 11, 19, 27]), None, k[b, b])


def _assemble_modes():
    """pyyeti's assemble.op2 (NX free-free run): 54 mass-normalised modes at the 30 grid DOFs."""
    op2 = pytest.importorskip("pyyeti.nastran.op2")
    import warnings

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        post = op2.rdpostop2(str(_pyyeti_data("assemble.op2")), verbose=False, getougv1=True)
    ougv1 = post["mats"]["ougv1"][0]
    dof = ougv1["dof"].astype(int)
    grid = dof[:, 1] > 0
    lam = ougv1["lambda"]
    return ougv1["ougv1"][grid], np.sqrt(np.abs(lam)) / (2 * np.pi), [tuple(d) for d in dof[grid]], lam


def test_free_free_nastran_rigid_modes_near_zero_are_rigid():
    # issue 13: rigid-body modes of a real free-free run come out at 1e-5 Hz (lambda ~ +-1e-8);
    # counted as elastic, the 0 Hz accelerance was exactly 0 and the dynamic mass singular
    shapes, fn, labels, lam = _assemble_modes()
    assert np.all(fn[:6] > 1e-5) and np.all(fn[:6] < 1e-3) and fn[6] > 1.0  # the data is as described
    mm = dm.ModalModel(shapes, fn, 0.02, None, labels)
    assert mm.rigid.sum() == 6 and np.all(mm.freq[:6] == 0) and np.all(mm.freq_given == fn)
    assert np.count_nonzero(lam < 0.005) == 6  # pyyeti's own count (rdnas2cam: lambda < 0.005)
    exact = dm.ModalModel(shapes, np.r_[np.zeros(6), fn[6:]], 0.02, None, labels, rigid_below=0)
    f = np.array([0.0, 0.05, 0.5, 1.7, 10.0, 40.0])
    a, a0 = mm.accelerance(f).data, exact.accelerance(f).data
    assert_frf_close(a, a0, rtol=1e-12)
    # 0 Hz: the accelerance is the rigid-body flexibility Phi_r Phi_r^T, so the dynamic mass at
    # the 6 DOFs of grid 3 is the rigid-body mass about it: translational block m I
    node = dm.dofs(3)
    s0 = mm.dynamic_mass([0.0, 0.5], out=node).data[0].real
    pr = shapes[[labels.index(d) for d in node], :6]
    assert_frf_close(s0, np.linalg.inv(pr @ pr.T), rtol=1e-9, per_line=False)
    m = s0[0, 0]
    assert_frf_close(s0[:3, :3], m * np.eye(3), rtol=1e-6, per_line=False)
    dm.models.rigid.check_rigid_body_mass(s0, node, "S(0)")  # a real rigid-body mass has the structure
    # every model built from the modal model follows: truncation, selection, mass normalisation
    assert mm.truncate(fmax=5.0).rigid.sum() == 6 and mm.sel(node).rigid.sum() == 6
    # rigid_below = 0 keeps the old reading (elastic at 1e-5 Hz: zero accelerance at 0 Hz)
    old = dm.ModalModel(shapes, fn, 0.02, None, labels, rigid_below=0)
    assert old.rigid.sum() == 0 and np.abs(old.accelerance([0.0]).data).max() == 0.0
    # an explicit cut-off in Hz
    assert dm.ModalModel(shapes, fn, 0.02, None, labels, rigid_below=2.0).rigid.sum() == 9
    with pytest.raises(PhysicsError, match="rigid_below"):
        dm.ModalModel(shapes, fn, 0.02, None, labels, rigid_below=-1.0)


def test_boundary_in_another_dof_order_is_refused_with_the_likely_order():
    # issue 13: rows of M_RR / M_ER in the order 456123 labelled 123456 (rotations first in an
    # OP4 DOF map) were accepted and a 1 g sine test of the 820 kg spacecraft gave 385 kN axial
    from dynmass.models.rigid import check_rigid_body_mass

    sc = dm.examples.spacecraft()
    check_rigid_body_mass(sc.mbb, sc.boundary, "mbb")  # right order: accepted
    for order in ([3, 4, 5, 0, 1, 2], [0, 2, 1, 3, 4, 5], [5, 1, 2, 3, 4, 0]):
        p = np.array(order)
        with pytest.raises(PhysicsError, match=r"mbb.*rows look like the components") as err:
            dm.CraigBampton(sc.mbb[np.ix_(p, p)], sc.mbq[p], sc.freq, sc.zeta, sc.gen_mass, sc.boundary)
        # the true component of given row j is order[j] + 1: that order is among those named
        truth = "".join(str(k + 1) for k in order)
        assert truth in str(err.value)
        # labelling the rows by their true components makes the same model (accepted)
        relabelled = [(1, k + 1) for k in order]
        ok = dm.CraigBampton(sc.mbb[np.ix_(p, p)], sc.mbq[p], sc.freq, sc.zeta, sc.gen_mass, relabelled)
        S = ok.dynamic_mass([0.0, 30.0]).sel(sc.boundary, sc.boundary).data
        assert_frf_close(S, sc.dynamic_mass([0.0, 30.0]).data, rtol=1e-13, per_line=False)
    # an array fixture given in the wrong order is refused by combine_modes too
    fx = dm.examples.survey_fixture().mass_matrix
    p = np.array([3, 4, 5, 0, 1, 2])
    with pytest.raises(PhysicsError, match="fixture"):
        dm.combine_modes(dm.examples.shaker_survey(), sc, dm.examples.TABLE_DOFS, fixture=fx[np.ix_(p, p)])
    # a point mass (no rotational inertia) and a real Nastran rigid-body mass pass
    check_rigid_body_mass(np.diag([5.0, 5.0, 5.0, 0.0, 0.0, 0.0]), dm.dofs(7), "m")
    # a matrix that no order makes rigid: unequal translational masses
    with pytest.raises(PhysicsError, match="no order"):
        check_rigid_body_mass(np.diag([5.0, 6.0, 7.0, 1.0, 1.0, 9.0]), dm.dofs(7), "m")
    # not one node's six DOFs: not judged
    check_rigid_body_mass(np.diag([5.0, 6.0, 7.0, 1.0, 1.0, 1.0]), dm.dofs([1, 2], "123"), "m")
