"""Files in and out: OP4, UFF, netCDF, CSV and study files.

Round trips are checked for identity; models read from files are checked against the
in-memory model and against independent references (the FE model's exact
condensation, unit-invariant accelerances); every bad-file case raises
FileFormatError, and a fuzz test per reader shows that nothing else escapes.
"""

from __future__ import annotations

import os
import subprocess
import sys
import warnings
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import dynmass as dm
from dynmass.errors import AllocationError, DynmassError, FileFormatError
from dynmass.io import ModelCheckWarning
from dynmass.testing import assert_frf_close

#: what a reader may raise on a corrupt or hostile file: a format error, or -- a size field
#: mutated into a plausible but huge declared size -- the read-budget refusal, before allocating
REFUSED = (FileFormatError, AllocationError)

F = np.geomspace(1.0, 300.0, 400)
FUZZ = settings(max_examples=50, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])


@pytest.fixture(scope="module")
def cb():
    return dm.examples.spacecraft()


@pytest.fixture(scope="module")
def survey():
    return dm.examples.shaker_survey()


@pytest.fixture(scope="module")
def files(tmp_path_factory, cb, survey):
    """Valid files of every kind (the fuzz tests start from them)."""
    d = tmp_path_factory.mktemp("files")
    out = {
        "op4b": dm.io.write_craig_bampton(d / "cb.op4", cb.truncate(n_modes=6)),
        "op4a": dm.io.write_craig_bampton(d / "cba.op4", cb.truncate(n_modes=4), binary=False),
        "uff55": dm.io.write_modal_model(d / "m.uff", survey.truncate(n_modes=4)),
        "uff58": dm.io.write_accelerance(d / "a.uff", survey.accelerance(F[:20], out=[(13, 3), (12, 3)], inp=[(12, 3)])),
        "uff58a": dm.io.write_accelerance(d / "aa.uff", survey.accelerance(F[:20], out=[(13, 3)], inp=[(12, 3)]), binary=False),
        "nc": dm.io.save(cb.truncate(n_modes=3), d / "cb.nc"),
        "csv": dm.io.write_time_csv(d / "t.csv", time=np.arange(20) * 1e-3, data=np.sin(np.arange(40.0)).reshape(20, 2),
                                    dofs=[(201, 1), (4, 3)]),
    }
    return out


# =================================================================== OP4
def test_op4_matrices_round_trip_identical_binary_and_ascii(tmp_path):
    rng = np.random.default_rng(1)
    mats = {"A": rng.standard_normal((5, 3)), "KAA": np.diag([1.0, 2.0, 3e12]), "C": rng.standard_normal((2, 4)) + 1j * rng.standard_normal((2, 4)),
            "TINY": np.array([[1e-300, -2.5e-17]])}
    for binary in (True, False):
        p = dm.io.write_op4(tmp_path / f"m{binary}.op4", mats, binary=binary)
        back = dm.io.read_op4(p)
        assert list(back) == list(mats)
        for k, v in mats.items():
            assert back[k].dtype == v.dtype
            assert np.array_equal(back[k], v), (binary, k)
    assert list(dm.io.read_op4(p, names=["kaa"])) == ["KAA"]
    with pytest.raises(FileFormatError, match="no matrix"):
        dm.io.read_op4(p, names=["MAA"])


def test_cb_from_op4_same_dynamic_mass_as_in_memory_and_fe_reference(tmp_path, cb):
    """OP4 -> CraigBampton gives the in-memory model's S(w) (binary: exact) and the FE condensation."""
    p = dm.io.write_craig_bampton(tmp_path / "sc.op4", cb)
    with warnings.catch_warnings():
        warnings.simplefilter("error", ModelCheckWarning)  # a clean CB model passes every check
        back = dm.io.read_cb_op4(p)
    assert back.notes == []
    cb2 = back.model
    assert cb2.boundary == cb.boundary and cb2.recovery.labels == cb.recovery.labels
    s_mem, s_file = cb.dynamic_mass(F).data, cb2.dynamic_mass(F).data
    assert_frf_close(s_file, s_mem, rtol=1e-14, per_line=False)
    assert_frf_close(cb2.transmissibility(F).data, cb.transmissibility(F).data, rtol=1e-13, per_line=False)
    assert np.allclose(cb2.zeta, cb.zeta, rtol=1e-13) and np.allclose(cb2.freq, cb.freq, rtol=1e-14)
    # independent reference: the exact condensation of the FE model onto the interface
    ref = dm.examples.spacecraft_fe().dynamic_mass(F, dm.dofs(1, "123456")).data
    assert_frf_close(s_file, ref, rtol=1e-7, per_line=False)
    # ascii OP4 with 17 digits is exact too
    pa = dm.io.write_craig_bampton(tmp_path / "sca.op4", cb, binary=False)
    assert_frf_close(dm.io.read_craig_bampton(pa).dynamic_mass(F).data, s_mem, rtol=1e-14, per_line=False)


def test_cb_op4_bset_sources_user_text_aset_and_uset(tmp_path, cb):
    small = cb.truncate(n_modes=5)
    n_b, n = 6, 11
    base = tmp_path / "sc.op4"
    dm.io.write_craig_bampton(base, small)
    mats = dm.io.read_op4(base)
    core = {k: mats[k] for k in ("MAA", "KAA", "BAA")}
    p = dm.io.write_op4(tmp_path / "nomap.op4", core)
    with pytest.raises(FileFormatError, match=r"b-set .* is unknown"):
        dm.io.read_craig_bampton(p)
    ref = small.dynamic_mass(F).data
    # by the user
    assert_frf_close(dm.io.read_craig_bampton(p, dm.dofs(1, "123456")).dynamic_mass(F).data, ref, rtol=1e-14, per_line=False)
    # a text DOF map with header and comment
    txt = tmp_path / "bset.csv"
    txt.write_text("node, component  # header\n" + "".join(f"1, {c}\n" for c in range(1, 7)))
    assert dm.io.read_dofmap(txt) == dm.dofs(1, "123456")
    assert dm.io.read_craig_bampton(p, dofmap=txt).boundary == dm.dofs(1, "123456")
    # an a-set map: b-set then modal SPOINTs (component 0)
    aset = np.array([(1, c) for c in range(1, 7)] + [(9000 + k, 0) for k in range(n - n_b)], float)
    pa = dm.io.write_op4(tmp_path / "aset.op4", {**core, "USET": np.column_stack([aset, np.zeros((n, 2))])})
    assert dm.io.read_craig_bampton(pa).boundary == dm.dofs(1, "123456")
    bad = aset.copy()
    bad[[0, 7]] = bad[[7, 0]]  # a modal SPOINT before a b-set DOF
    pb = dm.io.write_op4(tmp_path / "badaset.op4", {**core, "DOFMAP": bad})
    with pytest.raises(FileFormatError, match=r"b-set .* must come first"):
        dm.io.read_craig_bampton(pb)


def test_cb_op4_checks_non_unit_gen_mass_and_boundary_stiffness(tmp_path, cb):
    """Scaled modes (mu != 1) and a K_bb block warn but give the physically right S(w)."""
    small = cb.truncate(n_modes=6)
    s = np.array([0.5, 2.0, 3.0, 1.0, 0.1, 7.0])  # shapes phi -> s phi: q -> q / s, mu -> s^2 mu
    scaled = dm.CraigBampton(small.mbb, small.mbq * s, small.freq, small.zeta, s**2, small.boundary,
                             dm.Recovery(small.recovery.atm * np.r_[np.ones(6), s], small.recovery.labels))
    p = dm.io.write_craig_bampton(tmp_path / "scaled.op4", scaled)
    with pytest.warns(ModelCheckWarning, match="generalised masses are not unity"):
        back = dm.io.read_craig_bampton(p)
    assert np.allclose(back.gen_mass, s**2)
    assert_frf_close(back.dynamic_mass(F).data, small.dynamic_mass(F).data, rtol=1e-13, per_line=False)   # invariant under modal scaling
    assert_frf_close(back.recover(F, np.eye(6)[2]), small.recover(F, np.eye(6)[2]), rtol=1e-12, per_line=False)
    # boundary stiffness: statically indeterminate interface is kept as kbb
    mats = dm.io.read_op4(dm.io.write_craig_bampton(tmp_path / "k.op4", small))
    kbb = 1e5 * np.diag([1.0, 2.0, 3.0, 4.0, 5.0, 6.0])
    mats["KAA"][:6, :6] = kbb
    pk = dm.io.write_op4(tmp_path / "kbb.op4", mats)
    with pytest.warns(ModelCheckWarning, match="K_bb is not ~0"):
        bk = dm.io.read_cb_op4(pk)
    assert np.allclose(bk.model.kbb, kbb)
    want = small.dynamic_mass(F).data - kbb[None] / ((2 * np.pi * F) ** 2)[:, None, None]
    assert_frf_close(bk.model.dynamic_mass(F).data, want, rtol=1e-13, per_line=False)
    # zeta given overrides BAA; without BAA and zeta the model is undamped, with a note
    assert np.allclose(dm.io.read_craig_bampton(p, zeta=0.05, warn=False).zeta, 0.05)
    del mats["BAA"]
    mats["KAA"][:6, :6] = 0.0
    with pytest.warns(ModelCheckWarning, match="undamped"):
        assert np.all(dm.io.read_craig_bampton(dm.io.write_op4(tmp_path / "nob.op4", mats)).zeta == 0)


def test_cb_op4_bad_files(tmp_path, cb, files):
    good = dm.io.read_op4(files["op4b"])
    # truncated, binary and ascii
    for key in ("op4b", "op4a"):
        raw = Path(files[key]).read_bytes()
        for cut in (len(raw) // 2, len(raw) - 30, 10):
            t = tmp_path / f"trunc_{key}_{cut}.op4"
            t.write_bytes(raw[:cut])
            with pytest.raises(FileFormatError, match=r"truncated|empty"):
                dm.io.read_op4(t)
    # wrong matrix sizes
    for name, change, msg in [
        ("kaa", {"KAA": good["KAA"][:-1, :-1]}, "KAA has shape"),
        ("atm", {"ATM": good["ATM"][:, :-1]}, "ATM has 11 columns"),
        ("rect", {"MAA": good["MAA"][:, :-1]}, "MAA must be square"),
        ("atmdof", {"ATMDOF": good["ATMDOF"][:-1]}, "ATM has 9 rows but 8 labels"),
        ("bdof", {"BDOF": np.array([(1, c) for c in range(1, 7)] + [(2, c) for c in range(1, 7)], float)}, "no modal coordinates"),
        ("nonsym", {"MAA": good["MAA"] + np.triu(np.ones_like(good["MAA"]), 1)}, "not symmetric"),
        ("kneg", {"KAA": good["KAA"] - 2 * np.diag(np.r_[np.zeros(6), np.diag(good["KAA"])[6:]])}, "modal stiffness"),
    ]:
        p = dm.io.write_op4(tmp_path / f"{name}.op4", {**good, **change})
        with pytest.raises(FileFormatError, match=msg):
            dm.io.read_craig_bampton(p)
    p = dm.io.write_op4(tmp_path / "nomaa.op4", {"KAA": good["KAA"]})
    with pytest.raises(FileFormatError, match="no MAA"):
        dm.io.read_craig_bampton(p)
    with pytest.raises(FileFormatError, match="does not exist"):
        dm.io.read_op4(tmp_path / "missing.op4")
    with pytest.raises(FileFormatError, match="names"):
        dm.io.write_op4(tmp_path / "x.op4", {"WAYTOOLONGNAME": np.eye(2)})


def test_op4_read_needs_no_pyyeti_write_restores_print_options_and_clear_message_when_missing(tmp_path, monkeypatch,
                                                                                             files):
    """Reading is dynmass's own (no pyyeti, no scipy for a dense read); writing imports pyyeti, whose import
    changes numpy's print options: restored."""
    code = (
        "import sys, numpy as np, dynmass as dm\n"
        f"dm.io.read_op4({str(files['op4b'])!r})\n"
        "assert not {'pyyeti', 'scipy'} & set(sys.modules), sorted(m for m in sys.modules if m.split('.')[0] in ('pyyeti', 'scipy'))[:5]\n"
        f"dm.io.write_op4({str(tmp_path / 'w.op4')!r}, {{'KAA': np.eye(2)}})\n"
        "assert 'pyyeti' in sys.modules\n"
        "print(np.get_printoptions()['legacy'])\n"
    )
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stderr
    assert r.stdout.strip() == "False"
    from dynmass.io import op4 as op4mod

    monkeypatch.setattr(op4mod, "_OP4_CACHE", {})
    monkeypatch.setitem(sys.modules, "pyyeti", None)
    monkeypatch.setitem(sys.modules, "pyyeti.nastran", None)
    with pytest.raises(ImportError, match=r"pip install 'dynmass\[nastran\]'"):
        dm.io.write_op4(tmp_path / "x.op4", {"KAA": np.eye(2)})
    assert set(dm.io.read_op4(files["op4b"])) >= {"MAA", "KAA"}  # reading needs no pyyeti


def test_cb_op4_ltm_labels_default_to_scalar_rows(tmp_path, cb):
    small = cb.truncate(n_modes=3)
    ltm = dm.Recovery(np.arange(2 * 9, dtype=float).reshape(2, 9), [(1001, 1), (1001, 2)])
    p = dm.io.write_craig_bampton(tmp_path / "l.op4", small, ltm=ltm)
    back = dm.io.read_cb_op4(p)
    assert back.ltm.labels == ltm.labels and np.array_equal(back.ltm.atm, ltm.atm)
    mats = dm.io.read_op4(p)
    del mats["LTMDOF"]
    back2 = dm.io.read_cb_op4(dm.io.write_op4(tmp_path / "l2.op4", mats))
    assert back2.ltm.labels == ((1, 0), (2, 0))


@FUZZ
@given(data=st.data())
def test_fuzz_op4_reader_only_raises_file_format_error(tmp_path, files, data):
    raw = Path(files[data.draw(st.sampled_from(["op4b", "op4a"]))]).read_bytes()
    how = data.draw(st.sampled_from(["random", "truncate", "mutate"]))
    if how == "random":
        blob = data.draw(st.binary(max_size=400))
    elif how == "truncate":
        blob = raw[: data.draw(st.integers(0, len(raw)))]
    else:
        arr = bytearray(raw)
        for _ in range(data.draw(st.integers(1, 8))):
            arr[data.draw(st.integers(0, len(arr) - 1))] = data.draw(st.integers(0, 255))
        blob = bytes(arr)
    p = tmp_path / "fuzz.op4"
    p.write_bytes(blob)
    try:
        out = dm.io.read_op4(p)
    except REFUSED:
        return
    assert all(isinstance(v, np.ndarray) and v.ndim == 2 for v in out.values())


# =================================================================== UFF
def _rounded_model():
    """A modal model whose values are exactly representable in UFF 55's E13.5 format."""
    rng = np.random.default_rng(3)
    shapes = np.array([[float(f"{x:.5e}") for x in row] for row in rng.standard_normal((12, 4))])
    return dm.ModalModel(shapes, [0.0, 12.345, 45.678, 123.45], [0.0, 0.02, 0.015, 0.03], [1.0, 2.5, 1.0, 0.75],
                         dm.dofs(11, "123456") + dm.dofs(13, "123456"))


def test_uff55_round_trip_identical(tmp_path):
    mm = _rounded_model()
    nodes = {11: (0.0, 0.0, -0.5), 13: (0.123456789012345, 0.0, 1e-9)}
    c = dm.io.read_uff(dm.io.write_modal_model(tmp_path / "m.uff", mm, nodes=nodes))
    back = c.modes
    assert back.dofs == mm.dofs
    for a in ("shapes", "freq", "zeta", "gen_mass"):
        assert np.array_equal(getattr(back, a), getattr(mm, a)), a
    assert set(c.nodes) == {11, 13} and np.array_equal(c.nodes[13], np.array(nodes[13]))  # 2411: double precision
    assert c.units["units_code"] == 1 and c.datasets[:2] == (164, 2411)


def test_uff55_survey_model_within_format_precision_and_fixed_point(tmp_path, survey):
    back = dm.io.read_modal_model(dm.io.write_modal_model(tmp_path / "s.uff", survey))
    assert back.dofs == survey.dofs
    assert np.allclose(back.freq, survey.freq, rtol=5e-6, atol=0)
    dofs = (*dm.examples.TABLE_DOFS, (12, 3))
    # 6-digit frequencies move a resonance by ~5e-6 f_n: with zeta ~ 0.3 % the FRF changes by <~ 5e-6 / zeta
    assert_frf_close(back.accelerance(F, out=dofs, inp=dofs).data, survey.accelerance(F, out=dofs, inp=dofs).data, rtol=2e-3, per_line=False)
    again = dm.io.read_modal_model(dm.io.write_modal_model(tmp_path / "s2.uff", back))
    assert np.array_equal(again.shapes, back.shapes) and np.array_equal(again.freq, back.freq)
    sub = dm.io.read_modal_model(tmp_path / "s.uff", dofs=[(13, 3)], zeta=0.01)
    assert sub.dofs == ((13, 3),) and np.all(sub.zeta == 0.01)


def test_uff58_frf_and_time_round_trip_identical(tmp_path, survey):
    A = survey.accelerance(F, out=(*dm.examples.TABLE_DOFS, (12, 3)), inp=[(12, 3), (13, 3)])
    B = dm.io.read_accelerance(dm.io.write_accelerance(tmp_path / "a.uff", A))
    assert np.array_equal(B.freq, A.freq) and np.array_equal(B.data, A.data)
    assert B.out == A.out and B.inp == A.inp and isinstance(B, dm.Accelerance)
    # writing over an existing file (the pyuff binary 'overwrite' trap) leaves a readable file
    A2 = A.sel(out=[(13, 3)], inp=[(12, 3)])
    B2 = dm.io.read_accelerance(dm.io.write_accelerance(tmp_path / "a.uff", A2))
    assert np.array_equal(B2.data, A2.data) and B2.out == ((13, 3),)
    # ascii 58: 12 digits of data, 6 of an uneven abscissa
    B3 = dm.io.read_accelerance(dm.io.write_accelerance(tmp_path / "aa.uff", A, binary=False))
    assert_frf_close(B3.data, A.data, rtol=1e-10, per_line=False)
    assert np.allclose(B3.freq, A.freq, rtol=5e-6)
    # a dynamic mass stays a dynamic mass
    S = A.sel(out=[(13, 3), (12, 3)], inp=[(12, 3), (13, 3)]).inv()
    S2 = dm.io.read_frf(dm.io.write_frf(tmp_path / "s.uff", S))
    assert isinstance(S2, dm.DynamicMass) and np.array_equal(S2.data, S.data)
    # time histories: exact samples and time axis (dt = 1/2048 is not a 6-digit number)
    t = np.arange(3000) / 2048.0
    x = np.random.default_rng(0).standard_normal((3000, 3))
    th = dm.io.read_time_histories(dm.io.write_time_histories(tmp_path / "t.uff", time=t, data=x, dofs=[(201, 1), (201, 2), (4, 3)]))
    assert np.array_equal(th.data, x) and np.array_equal(th.time, t) and th.dt == 1 / 2048.0
    assert th.dofs == ((201, 1), (201, 2), (4, 3)) and th.units == "m/s^2"
    assert th.sel([(4, 3)]).data.shape == (3000, 1)


def _pyuff_write(path, sets):
    import pyuff

    pyuff.UFF(str(path)).write_sets(sets, mode="add")


def _set58(rsp, ref, x, data, num=12, den=13, func=4, num_lab="NONE"):
    import pyuff

    return pyuff.prepare_58(
        binary=0, id1="t", id2="NONE", id3="NONE", id4="NONE", id5="NONE", func_type=func, ver_num=0, load_case_id=0,
        rsp_ent_name="NONE", rsp_node=rsp[0], rsp_dir=rsp[1], ref_ent_name="NONE", ref_node=ref[0], ref_dir=ref[1],
        ord_data_type=6 if np.iscomplexobj(data) else 4, num_pts=len(x), abscissa_spacing=0, abscissa_min=0.0,
        abscissa_inc=0.0, z_axis_value=0.0, abscissa_spec_data_type=18, abscissa_len_unit_exp=0, abscissa_force_unit_exp=0,
        abscissa_temp_unit_exp=0, abscissa_axis_units_lab="Hz", ordinate_spec_data_type=num, ordinate_len_unit_exp=0,
        ordinate_force_unit_exp=0, ordinate_temp_unit_exp=0, ordinate_axis_units_lab=num_lab, orddenom_spec_data_type=den,
        orddenom_len_unit_exp=0, orddenom_force_unit_exp=0, orddenom_temp_unit_exp=0, orddenom_axis_units_lab="NONE",
        z_axis_spec_data_type=0, z_axis_len_unit_exp=0, z_axis_force_unit_exp=0, z_axis_temp_unit_exp=0,
        z_axis_axis_units_lab="NONE", data=np.asarray(data), x=np.asarray(x, float),
    )


def test_uff_units_signs_and_receptance_conversion(tmp_path, survey):
    """Files in mm/N units (164), a -Z direction and a displacement FRF all give the SI accelerance."""
    import pyuff

    mm_units = pyuff.prepare_164(units_code=5, units_description="mm newton", temp_mode=1, length=1000.0, force=1.0,
                                 temp=1.0, temp_offset=273.15)
    mm = survey.sel(dm.dofs(13, "123456")).truncate(n_modes=6)
    sets = [mm_units]
    for k in range(mm.n_modes):
        r = {f"r{c}": np.array([mm.shapes[c - 1, k] * (1000.0 if c <= 3 else 1.0)]) for c in range(1, 7)}
        sets.append(pyuff.prepare_55(model_type=1, analysis_type=2, data_ch=3, spec_data_type=8, data_type=2,
                                     n_data_per_node=6, load_case=1, mode_n=k + 1, freq=float(mm.freq[k]),
                                     modal_m=float(mm.gen_mass[k] * 1000.0), modal_damp_vis=float(mm.zeta[k]), modal_damp_his=0.0,
                                     node_nums=np.array([13]), **r))
    _pyuff_write(tmp_path / "mm.uff", sets)
    back = dm.io.read_modal_model(tmp_path / "mm.uff")
    d = dm.dofs(13, "123456")
    assert_frf_close(back.accelerance(F, out=d, inp=d).data, mm.accelerance(F, out=d, inp=d).data, rtol=2e-3, per_line=False)  # E13.5 precision
    # FRFs: mm/s^2 per N with the response along -Z; a receptance (m/N) -> accelerance; a 'g' label
    f = np.array([float(f"{x:.5e}") for x in np.geomspace(5.0, 50.0, 30)])  # exact in the ascii abscissa format
    a = survey.accelerance(f, out=[(13, 3)], inp=[(12, 3)]).data[:, 0, 0]
    w = 2 * np.pi * f
    _pyuff_write(tmp_path / "frf.uff", [mm_units, _set58((13, -3), (12, 3), f, -1000.0 * a)])
    assert_frf_close(dm.io.read_accelerance(tmp_path / "frf.uff").data[:, 0, 0], a, rtol=1e-10, per_line=False)
    _pyuff_write(tmp_path / "rec.uff", [_set58((13, 3), (12, 3), f, a / (1j * w) ** 2, num=8)])
    assert_frf_close(dm.io.read_accelerance(tmp_path / "rec.uff").data[:, 0, 0], a, rtol=1e-10, per_line=False)
    _pyuff_write(tmp_path / "g.uff", [_set58((13, 3), (12, 3), f, a / dm.G, num_lab="g")])
    assert_frf_close(dm.io.read_accelerance(tmp_path / "g.uff").data[:, 0, 0], a, rtol=1e-10, per_line=False)


def test_uff55_without_modal_mass_is_mass_normalised_in_file_units(tmp_path):
    """A 1 kg oscillator written in N-mm units: shapes mass-normalised in the file's units
    (phi = sqrt(1000)); modal_m = 1 and modal_m = 0 (not given) both read as 1 kg."""
    import pyuff

    units = pyuff.prepare_164(units_code=5, units_description="mm", temp_mode=1, length=1000.0, force=1.0, temp=1.0,
                              temp_offset=273.15)
    acc = []
    for modal_m in (1.0, 0.0):
        mode = pyuff.prepare_55(model_type=1, analysis_type=2, data_ch=2, spec_data_type=8, data_type=2,
                                n_data_per_node=3, load_case=1, mode_n=1, freq=10.0, modal_m=modal_m, modal_damp_vis=0.0,
                                modal_damp_his=0.0, node_nums=np.array([1]), r1=np.zeros(1), r2=np.zeros(1),
                                r3=np.array([np.sqrt(1000.0)]))
        _pyuff_write(tmp_path / f"m{modal_m}.uff", [units, mode])
        m = dm.io.read_modal_model(tmp_path / f"m{modal_m}.uff")
        acc.append(m.accelerance([1000.0], out=[(1, 3)], inp=[(1, 3)]).data[0, 0, 0])
    # far above the 10 Hz mode the accelerance of a 1 kg mass is 1 / (1 kg) (x w^2/(w^2 - w_n^2))
    assert acc[0] == pytest.approx(1.0 / (1 - 1e-4), rel=1e-5) and acc[1] == pytest.approx(acc[0], rel=1e-12)


def test_truncated_uff_is_refused(tmp_path, files):
    """pyuff silently drops a cut-off last dataset: the reader refuses a file that does not
    end with a dataset's closing '-1' line (55 modes, binary 58 FRFs and time histories)."""
    ex = dm.examples
    dm.io.write_frf(tmp_path / "frf.uff", ex.shaker_survey().accelerance(F[:40], out=[(13, 3), (13, 1)], inp=[(12, 3)]))
    dm.io.write_time_histories(tmp_path / "th.uff", time=np.arange(500) * 1e-3, data=np.ones((500, 2)),
                               dofs=[(1, 3), (1, 1)])
    for src, read in ((files["uff55"], dm.io.read_modal_model), (tmp_path / "frf.uff", dm.io.read_frf),
                      (tmp_path / "th.uff", dm.io.read_time_histories)):
        raw = src.read_bytes()
        read(src)  # complete: fine
        for frac in (0.3, 0.77, 0.999):
            cut = tmp_path / f"cut_{frac}_{src.name}"
            cut.write_bytes(raw[: int(len(raw) * frac)])
            with pytest.raises(FileFormatError, match="truncated"):
                read(cut)


def test_time_csv_units_are_converted_or_refused(tmp_path):
    p = tmp_path / "g.csv"
    p.write_text("time [ms],1020-Tz [g],1020-Rx [rad/s^2],1020-Tx\n0,1,2,3\n10,2,3,4\n")
    th = dm.io.read_time_csv(p)
    assert np.allclose(th.time, [0.0, 0.01]) and np.allclose(th.data[:, 0], [dm.G, 2 * dm.G])
    assert np.array_equal(th.data[:, 1:], [[2.0, 3.0], [3.0, 4.0]]) and th.units == "mixed"
    p.write_text("time [s],1020-Tz [furlong]\n0,1\n0.01,2\n")
    with pytest.raises(FileFormatError, match="'furlong'"):
        dm.io.read_time_csv(p)
    p.write_text("time [h],1020-Tz\n0,1\n1,2\n")
    with pytest.raises(FileFormatError, match=r"time column.*'h'"):
        dm.io.read_time_csv(p)
    # a mixed (translation + rotation) history writes per-channel SI units and reads back
    th = dm.io.TimeHistory(np.arange(3) * 0.1, np.ones((3, 2)), [(1, 3), (1, 5)], "mixed")
    dm.io.write_time_csv(tmp_path / "m.csv", th)
    back = dm.io.read_time_csv(tmp_path / "m.csv")
    assert np.array_equal(back.data, th.data) and "rad/s^2" in (tmp_path / "m.csv").read_text()
    with pytest.raises(FileFormatError, match="units 'furlong' would not read back"):
        dm.io.write_time_csv(tmp_path / "x.csv", time=[0.0, 0.1], data=np.ones((2, 1)), dofs=[(1, 3)], units="furlong")
    # what the readers refuse, the writers refuse too
    with pytest.raises(DynmassError, match="strictly increasing"):
        dm.io.write_time_csv(tmp_path / "x.csv", time=[0.1, 0.0], data=np.ones((2, 1)), dofs=[(1, 3)])
    with pytest.raises(DynmassError, match="NaN"):
        dm.io.write_time_histories(tmp_path / "x.uff", time=[0.0, 0.1], data=[[1.0], [np.nan]], dofs=[(1, 3)])
    assert not (tmp_path / "x.csv").exists() and not (tmp_path / "x.uff").exists()


def test_uff_bad_files(tmp_path, files, survey):
    with pytest.raises(FileFormatError, match="no dataset 55"):
        dm.io.read_modal_model(files["uff58"])
    with pytest.raises(FileFormatError, match="no dataset 58 FRF"):
        dm.io.read_accelerance(files["uff55"])
    with pytest.raises(FileFormatError, match="no dataset 58 time history"):
        dm.io.read_time_histories(files["uff58"])
    S = survey.accelerance(F[:5], out=[(13, 3)], inp=[(13, 3)]).inv()
    with pytest.raises(FileFormatError, match="dynamic masses"):
        dm.io.read_accelerance(dm.io.write_frf(tmp_path / "s.uff", S))
    f = np.geomspace(5.0, 50.0, 10)
    one = np.ones(10, complex)
    _pyuff_write(tmp_path / "inc.uff", [_set58((13, 3), (12, 3), f, one), _set58((13, 1), (12, 3), f, one),
                                        _set58((13, 3), (13, 3), f, one)])
    with pytest.raises(FileFormatError, match="incomplete"):
        dm.io.read_accelerance(tmp_path / "inc.uff")
    _pyuff_write(tmp_path / "grid.uff", [_set58((13, 3), (12, 3), f, one), _set58((13, 1), (12, 3), f * 1.1, one)])
    with pytest.raises(FileFormatError, match="different frequency axes"):
        dm.io.read_accelerance(tmp_path / "grid.uff")
    (tmp_path / "empty.uff").write_bytes(b"")
    with pytest.raises(FileFormatError, match="empty"):
        dm.io.read_uff(tmp_path / "empty.uff")
    (tmp_path / "text.uff").write_text("hello, this is not a universal file\n")
    with pytest.raises(FileFormatError):
        dm.io.read_uff(tmp_path / "text.uff")
    import pyuff

    cplx = pyuff.prepare_55(model_type=1, analysis_type=3, data_ch=2, spec_data_type=8, data_type=5, n_data_per_node=3,
                            load_case=1, mode_n=1, eig=-1 + 10j, modal_a=1j, modal_b=1j, node_nums=np.array([1]),
                            r1=np.array([1 + 1j]), r2=np.array([0j]), r3=np.array([0j]))
    _pyuff_write(tmp_path / "cplx.uff", [cplx])
    with pytest.warns(ModelCheckWarning, match="skipped 1 of 1"), pytest.raises(FileFormatError, match="complex modes"):
        dm.io.read_modal_model(tmp_path / "cplx.uff")


@FUZZ
@given(data=st.data())
def test_fuzz_uff_reader_only_raises_file_format_error(tmp_path, files, data):
    raw = Path(files[data.draw(st.sampled_from(["uff55", "uff58", "uff58a"]))]).read_bytes()
    how = data.draw(st.sampled_from(["random", "truncate", "mutate"]))
    if how == "random":
        blob = data.draw(st.binary(max_size=400))
    elif how == "truncate":
        blob = raw[: data.draw(st.integers(0, len(raw)))]
    else:
        arr = bytearray(raw)
        for _ in range(data.draw(st.integers(1, 8))):
            arr[data.draw(st.integers(0, len(arr) - 1))] = data.draw(st.sampled_from(b"0123456789-+. eE\n\x00\xff"))
        blob = bytes(arr)
    p = tmp_path / "fuzz.uff"
    p.write_bytes(blob)
    try:
        dm.io.read_uff(p)
    except REFUSED:
        pass


# ================================================================ netCDF
def test_netcdf_models_and_frfs_round_trip_identical(tmp_path, cb, survey):
    A = survey.accelerance(F, out=dm.examples.TABLE_DOFS, inp=[(12, 3)])
    S = cb.dynamic_mass(F)
    for obj in (A, S):
        back = dm.io.load(dm.io.save(obj, tmp_path / f"{obj.kind}.nc"))
        assert type(back) is type(obj) and back.out == obj.out and back.inp == obj.inp
        assert back.data.dtype == np.complex128 and np.array_equal(back.data, obj.data) and np.array_equal(back.freq, obj.freq)
    kbb_cb = dm.CraigBampton(cb.mbb, cb.mbq, cb.freq, cb.zeta, cb.gen_mass * 2.0, cb.boundary, cb.recovery, np.eye(6) * 1e3)
    back = dm.io.load(dm.io.save(kbb_cb, tmp_path / "cb.nc", attrs={"source": "test"}))
    for a in ("mbb", "mbq", "freq", "zeta", "gen_mass", "kbb"):
        assert np.array_equal(getattr(back, a), getattr(kbb_cb, a)), a
    assert back.boundary == cb.boundary and back.recovery.labels == cb.recovery.labels
    assert np.array_equal(back.dynamic_mass(F).data, kbb_cb.dynamic_mass(F).data)
    damped = dm.ModalModel(survey.shapes, survey.freq, 0.0, survey.gen_mass, survey.dofs,
                           damping=np.diag(np.full(survey.n_modes, 3.0)) + 0.1)
    for mm in (survey, damped):
        b = dm.io.load(dm.io.save(mm, tmp_path / "mm.nc"))
        assert b.dofs == mm.dofs and np.array_equal(b.shapes, mm.shapes) and np.array_equal(b.zeta, mm.zeta)
        assert (b.damping is None) == (mm.damping is None)
    fx = dm.RigidBody(123.0, cg=(0.1, -0.2, 0.3), inertia=[[3.0, 0.1, 0.0], [0.1, 4.0, 0.0], [0.0, 0.0, 5.0]], ref=(1, 2, 3), node=7)
    b = dm.io.load(dm.io.save(fx, tmp_path / "fx.nc"))
    assert b.node == 7 and np.array_equal(b.mass_matrix, fx.mass_matrix)
    ds = dm.io.read_dataset(tmp_path / "cb.nc")
    assert ds.attrs["dynmass_kind"] == "CraigBampton" and ds.attrs["source"] == "test" and "created" in ds.attrs
    assert ds["freq"].attrs["units"] == "Hz" and ds["b_node"].dtype == np.int64


def test_netcdf_complex_never_silently_loses_the_imaginary_part(tmp_path):
    import xarray as xr

    z = np.array([1 + 2j, -3.5 - 4j])
    ds = xr.Dataset({"z": ("k", z)})
    ds["z"].encoding["dtype"] = "float64"  # the trap: this cast keeps only the real part
    back = dm.io.read_dataset(dm.io.write_dataset(ds, tmp_path / "z.nc"))
    assert back["z"].dtype == np.complex128 and np.array_equal(back["z"].values, z)


def test_netcdf_write_is_atomic(tmp_path, monkeypatch, cb):
    import xarray as xr

    target = dm.io.save(cb.truncate(n_modes=2), tmp_path / "keep.nc")
    before = target.read_bytes()

    def broken(self, path, *a, **k):
        Path(path).write_bytes(b"\x89HDF half written")
        raise KeyboardInterrupt

    monkeypatch.setattr(xr.Dataset, "to_netcdf", broken)
    with pytest.raises(KeyboardInterrupt):
        dm.io.save(cb, target)
    assert target.read_bytes() == before
    assert [p.name for p in tmp_path.iterdir()] == ["keep.nc"]


def test_sine_test_results_file_reloads_same_arrays(tmp_path):
    ex = dm.examples
    f = np.geomspace(5.0, 100.0, 60)
    res = dm.sine_test(ex.shaker_survey(), ex.spacecraft(), ex.TABLE_DOFS, ex.DRIVE, (13, 3), dm.SineProfile.from_g([5, 100], 1.0), f, fixture=ex.survey_fixture())
    ds = dm.io.read_dataset(res.to_netcdf(tmp_path / "r.nc"))
    for name in ("interface_force", "interface_accel", "recovered", "drive_force"):
        assert ds[name].dtype == np.complex128 and np.array_equal(ds[name].values, getattr(res, name)), name
    assert list(zip(ds["output_node"].values.tolist(), ds["output_component"].values.tolist())) == list(res.recovered_labels)


def test_netcdf_bad_files(tmp_path, survey):
    import xarray as xr

    (tmp_path / "x.nc").write_bytes(b"CDF\x01 not really")
    with pytest.raises(FileFormatError, match="netCDF"):
        dm.io.load(tmp_path / "x.nc")
    xr.Dataset({"freq": ("mode", [1.0])}, attrs={"dynmass_kind": "CraigBampton"}).to_netcdf(tmp_path / "cb.nc", engine="h5netcdf")
    with pytest.raises(FileFormatError, match="missing"):
        dm.io.load(tmp_path / "cb.nc")
    with pytest.raises(FileFormatError, match="cannot save"):
        dm.io.save(object(), tmp_path / "o.nc")
    plain = dm.io.load(dm.io.save(xr.Dataset({"a": ("t", [1.0, 2.0])}), tmp_path / "plain.nc"))
    assert isinstance(plain, xr.Dataset) and plain["a"].values.tolist() == [1.0, 2.0]


@pytest.mark.filterwarnings("ignore::pytest.PytestUnraisableExceptionWarning")  # h5netcdf's File.__del__ after a failed open
@FUZZ
@given(data=st.data())
def test_fuzz_netcdf_reader_only_raises_file_format_error(tmp_path, files, data):
    raw = Path(files["nc"]).read_bytes()
    how = data.draw(st.sampled_from(["random", "truncate", "mutate"]))
    if how == "random":
        blob = data.draw(st.binary(max_size=400))
    elif how == "truncate":
        blob = raw[: data.draw(st.integers(0, len(raw)))]
    else:
        arr = bytearray(raw)
        for _ in range(data.draw(st.integers(1, 8))):
            arr[data.draw(st.integers(0, len(arr) - 1))] = data.draw(st.integers(0, 255))
        blob = bytes(arr)
    p = tmp_path / "fuzz.nc"
    p.write_bytes(blob)
    try:
        dm.io.load(p)
    except REFUSED:
        pass


# =================================================================== CSV
def test_csv_table_and_time_histories_round_trip_identical(tmp_path):
    rng = np.random.default_rng(5)
    cols = {"freq": np.geomspace(1, 100, 7), "force_Fz": rng.standard_normal(7) + 1j * rng.standard_normal(7), "n": np.arange(7.0)}
    tab = dm.io.read_table(dm.io.write_table(tmp_path / "t.csv", cols, {"freq": "Hz", "force_Fz": "N"}))
    assert list(tab.columns) == list(cols) and tab.units == {"freq": "Hz", "force_Fz": "N"}
    for k, v in cols.items():
        assert np.array_equal(tab[k], v), k
    assert any(c.startswith("creator: dynmass") for c in tab.comments)
    t = np.arange(50) / 512.0
    x = rng.standard_normal((50, 2)) * 1e-7
    th = dm.io.read_time_csv(dm.io.write_time_csv(tmp_path / "h.csv", time=t, data=x, dofs=[(201, 1), (4, 6)]))
    assert th.dofs == ((201, 1), (4, 6)) and np.array_equal(th.data, x) and np.array_equal(th.time, t)
    from dynmass.io.csv import parse_dof_name

    assert parse_dof_name("201-Tz") == parse_dof_name("201:3") == parse_dof_name("201-3") == (201, 3)


def test_csv_bad_files(tmp_path):
    cases = {
        "ragged": "a,b\n1,2\n3\n",
        "nonnum": "a,b\n1,x\n",
        "noheader": "",
        "nodata": "a,b\n",
        "dup": "a,a\n1,2\n",
        "nan": "a\nnan\n",
    }
    for name, text in cases.items():
        (tmp_path / f"{name}.csv").write_text(text)
        with pytest.raises(FileFormatError):
            dm.io.read_table(tmp_path / f"{name}.csv")
    (tmp_path / "bin.csv").write_bytes(b"\xff\xfe\x00bad")
    with pytest.raises(FileFormatError, match="UTF-8"):
        dm.io.read_table(tmp_path / "bin.csv")
    (tmp_path / "chan.csv").write_text("time [s],201-Qx\n0,1\n")
    with pytest.raises(FileFormatError, match="component"):
        dm.io.read_time_csv(tmp_path / "chan.csv")
    (tmp_path / "notime.csv").write_text("x,201-Tx\n0,1\n")
    with pytest.raises(FileFormatError, match="time"):
        dm.io.read_time_csv(tmp_path / "notime.csv")


@FUZZ
@given(data=st.data())
def test_fuzz_csv_reader_only_raises_file_format_error(tmp_path, files, data):
    raw = Path(files["csv"]).read_bytes()
    if data.draw(st.booleans()):
        blob = data.draw(st.binary(max_size=300))
    else:
        arr = bytearray(raw)
        for _ in range(data.draw(st.integers(1, 8))):
            arr[data.draw(st.integers(0, len(arr) - 1))] = data.draw(st.sampled_from(b"0123456789-+.,eE\n\"[] x\xff"))
        blob = bytes(arr)
    p = tmp_path / "fuzz.csv"
    p.write_bytes(blob)
    try:
        dm.io.read_time_csv(p)
    except REFUSED:
        pass


# ================================================================= studies
STUDIES = Path(__file__).resolve().parents[1] / "examples" / "studies"


def _study_text(**replace):
    text = (STUDIES / "sine_test.toml").read_text()
    for old, new in replace.items():
        assert old in text, old
        text = text.replace(old, new)
    return text


def test_example_study_validates_with_si_values():
    s = dm.io.load_study(STUDIES / "sine_test.toml")
    assert s.kind == "sine_test" and s.base_dir == STUDIES
    f = s.frequency.values()
    assert f.size == 600 and f[0] == 5.0 and np.isclose(f[-1], 100.0)
    lev = s.sine_test.level(f)
    assert np.isclose(float(lev(10.0)), dm.G) and np.isclose(float(lev(5.0)), 0.5 * dm.G)
    lim = {x.key(): x.value() for x in s.sine_test.limits}
    assert lim["My"] == 8000.0 and np.isclose(lim[(201, 3)], 3 * dm.G)
    assert dm.io.parse_dofs(s.sine_test.interface) == dm.examples.TABLE_DOFS


@pytest.mark.parametrize(
    ("old", "new", "message"),
    [
        ("level_g = [0.5, 1.0, 1.0]", "level = [0.5, 1.0, 1.0]", "sine_test.level: unknown key .*level_g or level_ms2"),
        ("start_hz = 5.0", "start = 5.0", "frequency.start: unknown key .*start_hz"),
        ("points = 600", "points = 600\nbogus = 1", "frequency.bogus: unknown key"),
        ("value_nm = 8000.0", "value_n = 8000.0", "is a moment: give value_nm"),
        ("value_g = 3.0", "value_nm = 3.0", "is an acceleration: give value_g or value_ms2"),
        ("level_g = [0.5, 1.0, 1.0]", "level_ms2 = 9.81\nlevel_g = 1.0", "exactly one of level_g or level_ms2"),
        ('interface = "13:123456"', 'interface = "13:789"', "interface.*DOF label"),
        ('kind = "sine_test"', 'kind = "sinetest"', "kind: expected"),
        ("stop_hz = 100.0", "stop_hz = 1.0", "stop_hz .* must be above start_hz"),
        ('shaker = "builtin:shaker_survey"', "shaker = 3", "models.shaker"),
        ("points = 600", "points = 600\n[frequency]", "invalid TOML"),
        ("level_g = [0.5, 1.0, 1.0]", "level_g = [0.5, 1.0, -1.0]", r"sine_test\.level_g\[2\]: Input should be greater than 0$"),
    ],
)
def test_study_bad_keys_and_units_are_one_line_errors(tmp_path, old, new, message):
    p = tmp_path / "bad.toml"
    p.write_text(_study_text(**{old: new}))
    with pytest.raises(FileFormatError, match=message) as info:
        dm.io.load_study(p)
    assert "\n" not in str(info.value)


def test_study_unknown_builtin_and_wrong_model_type(tmp_path):
    p = tmp_path / "s.toml"
    p.write_text(_study_text(**{'specimen = "builtin:spacecraft"': 'specimen = "builtin:nope"'}))
    with pytest.raises(FileFormatError, match="unknown built-in 'nope'"):
        dm.io.run_study(p, tmp_path / "out")
    p.write_text(_study_text(**{'specimen = "builtin:spacecraft"': 'specimen = "builtin:survey_fixture"'}))
    with pytest.raises(FileFormatError, match="specimen must be a CraigBampton or DynamicMass"):
        dm.io.run_study(p, tmp_path / "out")


def test_run_study_equals_direct_sine_test_call(tmp_path):
    ex = dm.examples
    study = dm.io.parse_study({
        "kind": "sine_test",
        "models": {"shaker": "builtin:shaker_survey", "specimen": {"builtin": "spacecraft", "n_modes": 20},
                   "fixture": "builtin:survey_fixture"},
        "frequency": {"start_hz": 5.0, "stop_hz": 80.0, "points": 80, "spacing": "linear"},
        "sine_test": {"interface": "13:123456", "drive": [12, 3], "control": ["13:3"], "level_ms2": 9.0,
                      "limits": [{"channel": "Fz", "value_n": 2.0e4}]},
        "output": {"plots": False, "report": None, "csv": "r.csv"},
    })
    run = dm.io.run_study(study, tmp_path)
    f = np.linspace(5.0, 80.0, 80)
    ref = dm.sine_test(ex.shaker_survey(), ex.spacecraft(n_modes=20), ex.TABLE_DOFS, ex.DRIVE, [(13, 3)], dm.SineProfile.from_ms2([f[0], f[-1]], 9.0), f,
                       fixture=ex.survey_fixture(), limits={"Fz": 2.0e4})
    assert_frf_close(run.result.interface_force, ref.interface_force, rtol=1e-12, per_line=False)
    tab = dm.io.read_table(tmp_path / "r.csv")
    assert np.array_equal(tab["force_Fz"], run.result.interface_force[:, 2])
    assert np.abs(tab["force_Fz"]).max() <= 2.0e4 * (1 + 1e-9)


@FUZZ
@given(text=st.text(max_size=300))
def test_fuzz_study_reader_only_raises_file_format_error(tmp_path, text):
    p = tmp_path / "fuzz.toml"
    p.write_text(text, encoding="utf-8")
    try:
        dm.io.load_study(p)
    except REFUSED:
        pass


@pytest.mark.parametrize("name", sorted(p.name for p in STUDIES.glob("*.toml")))
def test_every_example_study_validates(name):
    s = dm.io.load_study(STUDIES / name)
    assert s.kind in ("sine_test", "random_test", "flight", "closed_loop", "cla") and s.title


@pytest.mark.filterwarnings("ignore::dynmass.flight.PaddingWarning")  # a short record, on purpose (speed)
def test_flight_study_from_files_equals_direct_calls(tmp_path):
    """identify_force + predict_response through a study: record from UFF 58, composite from netCDF, spacecraft from OP4."""
    ex = dm.examples
    rec = ex.shutdown_record(noise=0.02, duration=2.0)
    comp = ex.composite_modes(fmax=150.0)
    d = tmp_path / "files"
    dm.io.write_time_histories(d / "rec.uff", time=rec.time, data=rec.accel, dofs=rec.meas_dofs)
    dm.io.save(comp, d / "comp.nc")
    dm.io.write_craig_bampton(d / "old.op4", ex.spacecraft())
    dm.io.write_craig_bampton(d / "new.op4", ex.new_spacecraft())
    (d / "study.toml").write_text(
        'kind = "flight"\n[models]\ncomposite = "comp.nc"\nold = "old.op4"\nnew = "new.op4"\n'
        '[measurement]\nfile = "rec.uff"\n[flight]\nforce_dofs = "1000:123456"\nband_hz = 80.0\npre_event_s = 0.2\n'
        'difference = true\nnoise = "pre_event"\ninterface = "1020:123456"\n[output]\nplots = false\nreport = "r.html"\ncsv = "f.csv"\n'
        'uff = "f.uff"\n'
    )
    run = dm.io.run_study(d / "study.toml", tmp_path / "out")
    ident, pred = run.result
    ref = dm.identify_force(rec.accel, rec.dt, comp, ex.FORCE_DOFS, ex.MEAS_DOFS, band=80.0, pre_event=0.2, difference=True,
                            noise="pre_event")
    # the same identification from bit-identical inputs: equal up to round-off amplified by the per-line
    # inversion (BLAS kernels may sum in another order for arrays at other addresses / thread counts)
    assert_frf_close(ident.force, ref.force, rtol=10 * np.finfo(float).eps * np.nanmax(ref.cond), per_line=False)
    assert ident.noise is not None
    ref_p = dm.predict_response(ref, comp, None, ex.LV_INTERFACE, ex.spacecraft(), ex.new_spacecraft(), band=80.0)
    assert_frf_close(pred.interface_force, ref_p.interface_force, rtol=1e-9, per_line=False)
    # the identified force written as UFF 58 (N) and CSV reloads identically
    th = dm.io.read_time_histories(tmp_path / "out" / "f.uff")
    assert th.units == "N" and np.array_equal(th.data, ident.force) and th.dofs == ex.FORCE_DOFS
    assert np.array_equal(dm.io.read_table(tmp_path / "out" / "f.csv")["force_1000-Tz"], ident.force[:, 2])
    assert "Model: composite (comp.nc)" in (tmp_path / "out" / "r.html").read_text()
    # the built-in record of a study is the example's record
    from dynmass.io.run import _measurement

    s = dm.io.parse_study({"kind": "flight", "models": {"composite": "builtin:composite_modes"},
                           "measurement": "builtin:shutdown_record", "flight": {"force_dofs": "1000:123456"}})
    with pytest.raises(FileFormatError, match="noise: 'pre_event' needs pre_event_s"):
        dm.io.parse_study({"kind": "flight", "models": {"composite": "builtin:composite_modes"},
                           "measurement": "builtin:shutdown_record", "flight": {"force_dofs": "1000:123456",
                                                                                 "noise": "pre_event"}})
    s.measurement.duration_s, s.measurement.noise = 2.0, 0.02
    th2 = _measurement(s)
    assert np.array_equal(th2.data, rec.accel) and th2.dofs == rec.meas_dofs and th2.dt == rec.dt


# ========================================= issue 13/14: real files, sizes and budgets
PYYETI_DATA = None
try:  # pyyeti's shipped Nastran test data (pip install pyyeti); the tests below skip without it
    import pyyeti as _pyyeti

    PYYETI_DATA = Path(_pyyeti.__file__).parent / "tests"
except ImportError:  # pragma: no cover
    pass
needs_pyyeti = pytest.mark.skipif(PYYETI_DATA is None or not PYYETI_DATA.is_dir(), reason="pyyeti's test data not installed")

# valid ascii OP4 files and their binary twins (same matrices, written by pyyeti or Nastran)
ASCII_TWINS = {
    "cdbin_ascii_sparse_bigmat.op4": "cdbin.op4",
    "cdbin_ascii_sparse_nonbigmat.op4": "cdbin.op4",
    "nas_large_dim_bigmat_ascii.op4": "nas_large_dim_bigmat_binary.op4",
    "nas_large_dim_nonbigmat_ascii.op4": "nas_large_dim_nonbigmat_binary.op4",
    "nas_large_dim_dense_ascii.op4": "nas_large_dim_dense_binary.op4",
}
# Nastran output files (nas2cam DMAP): one block of matrices per superelement
SE_FILES = [
    "cla_test_data/nas2cam.op4", "cla_test_data_2020/nas2cam.op4", "nas2cam/with_se_nas2cam.op4",
    "nas2cam/with_se_convemap_nas2cam.op4", "nas2cam_csuper/nas2cam.op4", "nas2cam_extseout/nas2cam.op4",
    "nas2cam_extseout/nas2cam_notall6_msc2017.op4", "nas2cam_extseout/nas2cam_notall6_msc2017_b.op4",
    "nas2cam_extseout/nas2cam_notall6_nx2021.op4", "nastran_drm12/inboard_nas2cam.op4",
]


def _sparse_diff(a, b):
    import scipy.sparse as sp

    d = sp.csc_array(a) - sp.csc_array(b)
    return float(abs(d).max()) if d.nnz else 0.0


@needs_pyyeti
@pytest.mark.parametrize("name", sorted(ASCII_TWINS))
def test_valid_ascii_op4_files_read_and_match_their_binary_twin_and_pyyeti(name):
    from pyyeti.nastran import op4 as yop4

    d = PYYETI_DATA / "nastran_op4_data"
    big = "large_dim" in name
    got = dm.io.read_op4(d / name, sparse=True if big else False)
    twin = dm.io.read_op4(d / ASCII_TWINS[name], sparse=True if big else False)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        ynames, ymats, *_ = yop4.read(str(d / name), into="list", sparse=True if big else False)
    assert list(got) == [n.upper() for n in ynames] == list(twin)
    for key, ym in zip(got, ymats):
        scale = max(_sparse_diff(ym, 0 * ym) if big else float(np.abs(ym).max()), 1e-300)
        if big:  # 10^7 x 10^7: compared sparse
            assert got[key].shape == ym.shape and _sparse_diff(got[key], ym) <= 1e-15 * scale
            assert _sparse_diff(got[key], twin[key]) <= 1e-15 * scale  # ascii E23.16 keeps float64
        else:
            assert np.abs(got[key] - ym).max() <= 1e-15 * scale
            assert np.abs(got[key] - twin[key]).max() <= 1e-15 * scale


@needs_pyyeti
def test_a_huge_sparse_op4_is_too_large_to_read_densely_not_corrupt():
    p = PYYETI_DATA / "nastran_op4_data" / "nas_large_dim_dense_binary.op4"
    with pytest.raises(dm.errors.AllocationError, match=r"MATD.*10,000,001 x 10,000,001.*read budget.*sparse=True"):
        dm.io.read_op4(p)
    m = dm.io.read_op4(p, names=["MATD22A"], sparse=True)["MATD22A"]
    assert m.shape == (10_000_001, 10_000_001) and m.nnz > 0
    # the 5 x 7 matrix of the same file reads densely, and equals its sparse reading
    small = dm.io.read_op4(p, names="MATD21")["MATD21"]
    assert small.shape == (5, 7) and np.array_equal(small, dm.io.read_op4(p, names="MATD21", sparse=True)["MATD21"].toarray())


@needs_pyyeti
@pytest.mark.parametrize("rel_path", SE_FILES)
def test_nastran_superelement_op4_files_read_block_by_block(rel_path):
    from pyyeti.nastran import op4 as yop4

    p = PYYETI_DATA / rel_path
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        ynames, ymats, *_ = yop4.read(str(p), into="list")
    blocks = dm.io.read_op4_blocks(p)
    # independent partition of pyyeti's list at the SE_START markers
    ids = [int(m[0, 0]) for n, m in zip(ynames, ymats) if n == "se_start"]
    assert list(blocks) == list(dict.fromkeys(ids + ([0] if "loop_end" in ynames else [])))
    n_read = sum(len(b) for b in blocks.values())
    assert n_read == sum(n not in ("se_start", "loop_end") for n in ynames)
    names = [n for b in blocks.values() for n in b]
    if len(set(names)) < len(names):  # blocks repeat names: the caller must pick
        with pytest.raises(FileFormatError, match=r"superelement= one of \[" + str(ids[0])):
            dm.io.read_op4(p)
    else:
        flat = dm.io.read_op4(p)
        assert sorted(flat) == sorted(names) and "SE_START" not in flat
    for se, block in blocks.items():
        one = dm.io.read_op4(p, superelement=se)
        assert list(one) == list(block) and all(np.array_equal(one[k], block[k]) for k in block)
    se0 = ids[0]
    j = ynames.index("se_start")
    first = ynames[j + 1]
    assert np.array_equal(dm.io.read_op4(p, names=[first], superelement=se0)[first.upper()], ymats[j + 1])
    with pytest.raises(FileFormatError, match=r"no block for superelement 99999.*holds \["):
        dm.io.read_op4(p, superelement=99999)


def test_op4_superelement_option_on_a_plain_file_and_bad_types(tmp_path):
    p = dm.io.write_op4(tmp_path / "k.op4", {"KAA": np.eye(2)})
    with pytest.raises(FileFormatError, match="no SE_START markers"):
        dm.io.read_op4(p, superelement=101)
    with pytest.raises(dm.errors.InputTypeError, match="superelement"):
        dm.io.read_op4(p, superelement="101")
    with pytest.raises(dm.errors.InputTypeError, match="sparse"):
        dm.io.read_op4(p, sparse="yes")
    assert list(dm.io.read_op4_blocks(p)) == [0]


def _peak_of(func):
    import tracemalloc

    tracemalloc.start()
    try:
        func()
    finally:
        peak = tracemalloc.get_traced_memory()[1]
        tracemalloc.stop()
    return peak


def test_tiny_op4_declaring_a_huge_matrix_is_refused_before_allocating(tmp_path):
    p = tmp_path / "bomb.op4"  # 60-odd bytes: a 15000 x 15000 double matrix (1.7 GiB dense), one value stored
    p.write_text("   15000   15000       2       2KAA     1P,3E23.16\n       1       1       2\n 1.0E+00\n"
                 "   15001       1       2\n 1.0E+00\n")

    def read():
        with pytest.raises(dm.errors.AllocationError, match=r"'KAA' \(15,000 x 15,000, read densely\).*needs 3.35 GiB.*read budget"):
            dm.io.read_op4(p)

    assert _peak_of(read) < 50e6
    # the budget is the caller's: a small one refuses a small matrix too
    q = dm.io.write_op4(tmp_path / "k.op4", {"KAA": np.eye(100)})
    with pytest.raises(dm.errors.AllocationError, match=r"read budget of 7\.45e-06 GiB"):
        dm.io.read_op4(q, max_bytes=8000)
    assert np.array_equal(dm.io.read_op4(q, max_bytes=1e6)["KAA"], np.eye(100))
    with pytest.raises(dm.errors.InputTypeError, match="max_bytes"):
        dm.io.read_op4(q, max_bytes=-1)


def _set55(k, nodes, shape, *, complex_mode, freq=20.0):
    import pyuff

    common = dict(id1="cplx" if complex_mode else "real", id2="x", id3="NONE", id4="NONE", id5="NONE", model_type=1,
                  data_ch=2, spec_data_type=8, n_data_per_node=3, load_case=1, mode_n=k, node_nums=nodes,
                  r1=shape[:, 0], r2=shape[:, 1], r3=shape[:, 2])
    if complex_mode:  # LMS Test.Lab style: complex eigenvalue first order (3), modal A and B
        return pyuff.prepare_55(analysis_type=3, data_type=5, eig=-1.0 + 2j * np.pi * freq, modal_a=1j, modal_b=1.0 + 0j,
                                **common)
    return pyuff.prepare_55(analysis_type=2, data_type=2, freq=freq, modal_m=1.0, modal_damp_vis=0.02, modal_damp_his=0.0,
                            **common)


def test_uff55_complex_modes_are_skipped_with_a_warning_nodes_and_real_modes_read(tmp_path):
    import pyuff

    rng = np.random.default_rng(5)
    nodes = np.array([1, 2, 3, 4])
    xyz = rng.standard_normal((4, 3))
    z = np.zeros(4, int)
    real = [rng.standard_normal((4, 3)) for _ in range(2)]
    sets = [pyuff.prepare_15(node_nums=nodes, def_cs=z, disp_cs=z, color=z + 1, x=xyz[:, 0], y=xyz[:, 1], z=xyz[:, 2]),
            pyuff.prepare_2411(node_nums=nodes + 10, def_cs=z, disp_cs=z, color=z + 1, x=xyz[:, 0], y=xyz[:, 1], z=xyz[:, 2])]
    sets += [_set55(k + 1, nodes, rng.standard_normal((4, 3)) + 1j * rng.standard_normal((4, 3)), complex_mode=True,
                    freq=10.0 + k) for k in range(3)]
    sets += [_set55(k + 1, nodes, real[k], complex_mode=False, freq=30.0 + k) for k in range(2)]
    _pyuff_write(tmp_path / "lab.uff", sets)
    with pytest.warns(ModelCheckWarning, match=r"skipped 3 of 5 dataset-55 records \(#1, #2, #3\) of analysis type 3.*read 2 real"):
        c = dm.io.read_uff(tmp_path / "lab.uff")
    assert sorted(c.nodes) == [1, 2, 3, 4, 11, 12, 13, 14] and np.allclose(c.nodes[3], xyz[2]) and len(c.notes) == 1
    assert np.allclose(c.modes.freq, [30.0, 31.0])
    for k in range(2):  # E13.5 keeps 6 significant digits
        assert np.abs(c.modes.shapes[:, k] - real[k].reshape(-1)).max() <= 5e-6 * np.abs(real[k]).max()
    # only complex modes: the nodes still read, the modal model is refused with the reason
    _pyuff_write(tmp_path / "only.uff", sets[:1] + sets[2:5])
    with pytest.warns(ModelCheckWarning, match="skipped 3 of 3"):
        assert sorted(dm.io.read_uff(tmp_path / "only.uff").nodes) == [1, 2, 3, 4]
    with pytest.warns(ModelCheckWarning), pytest.raises(FileFormatError, match=r"no real normal modes.*analysis type 3"):
        dm.io.read_modal_model(tmp_path / "only.uff")


def test_uff_reader_keeps_pyuffs_prints_off_stdout(tmp_path, files, monkeypatch, capsys):
    import pyuff

    original = pyuff.UFF.read_sets

    def chatty(self, *a, **k):
        print("pyuff debug: reading sets")  # what pyuff does for some datasets
        return original(self, *a, **k)

    monkeypatch.setattr(pyuff.UFF, "read_sets", chatty)
    dm.io.read_modal_model(files["uff55"])
    assert capsys.readouterr().out == ""


@pytest.mark.parametrize(("num", "den", "power"), [(12, 12, 0), (8, 12, 2), (12, 8, -2), (11, 12, 1)])
def test_uff58_motion_per_motion_is_a_transmissibility_not_an_accelerance(tmp_path, num, den, power):
    f = np.linspace(5.0, 50.0, 10)
    x = 1.001 + 0.01j * f  # e.g. a base-drive transmissibility a_out / a_in
    _pyuff_write(tmp_path / "t.uff", [_set58((201, 3), (1, 3), f, x, num=num, den=den)])
    frf = dm.io.read_frf(tmp_path / "t.uff")
    assert isinstance(frf, dm.Transmissibility) and not isinstance(frf, dm.Accelerance)
    # converted to acceleration per acceleration: a = (i w)^n x for the numerator, and the denominator
    want = x * (2j * np.pi * f) ** power
    assert np.abs(frf.data[:, 0, 0] - want).max() <= 1e-10 * np.abs(want).max()
    with pytest.raises(FileFormatError, match=r"Transmissibility.*not accelerances"):
        dm.io.read_accelerance(tmp_path / "t.uff")


@pytest.mark.parametrize(("num", "den", "words"), [(13, 13, "excitation force per excitation force"),
                                                    (3, 13, "strain per excitation force"), (0, 0, "unknown per unknown")])
def test_uff58_unsupported_frf_kinds_are_refused_naming_the_record(tmp_path, num, den, words):
    f = np.linspace(5.0, 50.0, 10)
    sets = [_set58((201, 3), (1, 3), f, np.ones(10, complex)), _set58((202, 3), (1, 3), f, np.ones(10, complex), num=num, den=den)]
    _pyuff_write(tmp_path / "ff.uff", sets)
    with pytest.raises(FileFormatError, match=rf"record #2 \(function type 4.*{words}"):
        dm.io.read_frf(tmp_path / "ff.uff")


def test_uff58_record_shorter_than_declared_is_refused(tmp_path):
    f = np.linspace(5.0, 50.0, 800)
    _pyuff_write(tmp_path / "ok.uff", [_set58((201, 3), (1, 3), f, np.ones(800, complex))])
    assert dm.io.read_frf(tmp_path / "ok.uff").freq.size == 800
    text = (tmp_path / "ok.uff").read_text()
    head = next(line for line in text.splitlines() if line.startswith(f"{6:10d}{800:10d}"))
    (tmp_path / "short.uff").write_text(text.replace(head, f"{6:10d}{1000:10d}" + head[20:], 1))
    with pytest.raises(FileFormatError, match=r"record #1 .*declares 1000 samples but holds 800"):
        dm.io.read_frf(tmp_path / "short.uff")


def test_uff_read_budget_is_checked_before_parsing(tmp_path, files):
    size = Path(files["uff58"]).stat().st_size
    with pytest.raises(dm.errors.AllocationError, match=r"universal file.*read budget"):
        dm.io.read_uff(files["uff58"], max_bytes=size)
    assert dm.io.read_uff(files["uff58"], max_bytes=100 * size).frf is not None


@pytest.mark.parametrize(("unit", "factor"), [("rad/s", 1 / (2 * np.pi)), ("1/s", 1.0), ("kHz", 1e3), ("Hz", 1.0)])
def test_netcdf_freq_units_are_converted_to_hz(tmp_path, survey, unit, factor):
    A = survey.accelerance(F[:6], out=[(13, 3)], inp=[(13, 3)])
    ds = dm.io.netcdf.to_dataset(A)
    ds = ds.assign_coords(freq=ds["freq"].copy(data=A.freq / factor).assign_attrs(units=unit))
    back = dm.io.load(dm.io.write_dataset(ds, tmp_path / "a.nc"))
    assert np.allclose(back.freq, A.freq, rtol=1e-14) and np.array_equal(back.data, A.data)
    mm = survey.truncate(n_modes=3)
    ds = dm.io.netcdf.to_dataset(mm)
    ds["freq"] = ds["freq"].copy(data=mm.freq / factor).assign_attrs(units=unit)
    assert np.allclose(dm.io.load(dm.io.write_dataset(ds, tmp_path / "m.nc")).freq, mm.freq, rtol=1e-14)


def test_netcdf_unknown_freq_unit_is_refused(tmp_path, cb):
    ds = dm.io.netcdf.to_dataset(cb.truncate(n_modes=3))
    ds["freq"].attrs["units"] = "furlong/fortnight"
    with pytest.raises(FileFormatError, match=r"freq variable has units 'furlong/fortnight'.*rad/s"):
        dm.io.load(dm.io.write_dataset(ds, tmp_path / "u.nc"))


def test_tiny_netcdf_declaring_gigabytes_is_refused_before_allocating(tmp_path):
    import h5netcdf

    p = tmp_path / "bomb.nc"  # a 20000 x 20000 float64 variable never written: fill values, a few KB on disk
    with h5netcdf.File(p, "w") as f:
        f.dimensions = {"a": 20000, "b": 20000}
        f.create_variable("data", ("a", "b"), float, chunks=(1000, 1000))
        f.attrs["dynmass_kind"] = "Dataset"
    assert p.stat().st_size < 100_000

    def read():
        with pytest.raises(dm.errors.AllocationError, match=r"netCDF variables \(largest 'data' \(20000, 20000\)\).*read budget"):
            dm.io.load(p)

    assert _peak_of(read) < 50e6


@pytest.mark.parametrize(("unit", "what"), [("m", "displacement"), ("N", "force"), ("kN", "force"), ("m/s", "velocity")])
def test_acceleration_records_in_other_units_are_refused(tmp_path, unit, what):
    p = tmp_path / "rec.csv"
    p.write_text(f"time [s],201-Tz [{unit}],201-Tx [g]\n0,1,0\n0.01,2,0\n")
    with pytest.raises(FileFormatError, match=rf"channel '201-Tz' is in '{unit}' \(a {what}\), not an acceleration"):
        dm.io.read_time_csv(p, quantity="acceleration")
    th = dm.io.read_time_csv(p)  # any quantity: read as declared, in SI
    assert th.units == "mixed" and np.allclose(th.data[:, 1], 0.0)
    # the accelerations of the same record read (g converted, no unit = SI)
    p.write_text("time [s],201-Tz [g],201-Rx [rad/s^2],201-Ty\n0,1,2,3\n0.01,2,3,4\n")
    acc = dm.io.read_time_csv(p, quantity="acceleration")
    assert np.allclose(acc.data[:, 0], [dm.G, 2 * dm.G]) and np.array_equal(acc.data[:, 2], [3.0, 4.0])
    with pytest.raises(FileFormatError, match="quantity"):
        dm.io.read_time_csv(p, quantity="accel")


def test_uff_acceleration_records_in_other_units_are_refused(tmp_path):
    t = np.arange(10) * 0.01
    p = dm.io.write_time_histories(tmp_path / "x.uff", time=t, data=np.ones((10, 1)), dofs=[(201, 3)], quantity="displacement")
    with pytest.raises(FileFormatError, match=r"in 'm', not acceleration"):
        dm.io.read_time_histories(p, quantity="acceleration")
    assert dm.io.read_time_histories(p, quantity="displacement").units == "m"


def test_csv_read_budget_is_checked_before_parsing(tmp_path, files):
    size = Path(files["csv"]).stat().st_size
    with pytest.raises(dm.errors.AllocationError, match=r"parsing the CSV file.*read budget"):
        dm.io.read_time_csv(files["csv"], max_bytes=size)
    big = tmp_path / "big.csv"  # 3 MB of text: refused with a 10 MB budget, without parsing
    big.write_text("time [s],201-Tz\n" + "0.000000000000000001,1.00000000000000001\n" * 75_000)

    def read():
        with pytest.raises(dm.errors.AllocationError):
            dm.io.read_table(big, max_bytes=10e6)

    assert _peak_of(read) < 1e6
    assert dm.io.read_time_csv(files["csv"], max_bytes=100 * size).data.shape == (20, 2)


# pyuff's repository data (not in its wheel): `git clone https://github.com/ladisk/pyuff` and set PYUFF_DATA=<clone>/data
PYUFF_DATA = Path(os.environ["PYUFF_DATA"]) if os.environ.get("PYUFF_DATA") else None


@pytest.mark.skipif(PYUFF_DATA is None or not (PYUFF_DATA / "uff55 sample_test record10.uff").is_file(),
                    reason="pyuff's repository data not available (set PYUFF_DATA)")
def test_pyuff_repository_complex_mode_file_is_read_with_a_warning():
    p = PYUFF_DATA / "uff55 sample_test record10.uff"
    with pytest.warns(ModelCheckWarning, match="skipped 1 of 1 dataset-55 records.*analysis type 3"):
        c = dm.io.read_uff(p)
    assert c.modes is None and c.notes


def test_tiny_binary_op4_declaring_a_huge_matrix_is_refused_before_allocating(tmp_path):
    import struct

    def record(fmt, *vals):
        body = struct.pack("<" + fmt, *vals)
        return struct.pack("<i", len(body)) + body + struct.pack("<i", len(body))

    # header (ncol, nrow, form, type 2 = real double, name) and the end-of-matrix column ncol+1: 60 bytes
    raw = record("4i8s", 16000, 16000, 2, 2, b"KAA     ") + record("3id", 16001, 1, 2, 1.0)
    p = tmp_path / "bomb.op4"
    p.write_bytes(raw)
    assert p.stat().st_size == 60
    assert dm.io.read_op4(p, sparse=True)["KAA"].shape == (16000, 16000)  # a valid (all-zero) matrix

    def read():
        with pytest.raises(dm.errors.AllocationError, match=r"'KAA' \(16,000 x 16,000, read densely\)"):
            dm.io.read_op4(p)

    assert _peak_of(read) < 50e6


def test_random_test_study_equals_a_direct_random_test(tmp_path):
    """examples/studies/random_test.toml through run_study: results.nc and the report hold what
    dm.random_test gives called directly with the same models, level and limits."""
    import tomllib

    data = tomllib.loads((STUDIES / "random_test.toml").read_text())
    data["frequency"]["points"] = 150  # fewer lines: the comparison does not need 800
    data["output"]["plots"] = False
    run = dm.io.run_study(dm.io.parse_study(data), tmp_path)
    ex = dm.examples
    f = np.geomspace(20.0, 2000.0, 150)
    direct = dm.random_test(ex.shaker_survey(), ex.spacecraft(), ex.TABLE_DOFS, ex.DRIVE, (13, 3),
                            dm.standard_level("gevs-workmanship"), f, fixture=ex.survey_fixture(), limits={"Fz": 2.0e5})
    ds = dm.io.read_dataset(tmp_path / "results.nc")
    for name in ("reference", "level", "notch_factor", "drive_psd", "interface_force_psd", "recovered_psd"):
        np.testing.assert_allclose(ds[name].values, getattr(direct, name), rtol=1e-12, atol=0, err_msg=name)
    assert run.result.summary().control_grms == pytest.approx(direct.control_grms, rel=1e-12)
    assert direct.notches  # the Fz limit notches: the limit reached the run
    html = (tmp_path / "report.html").read_text()
    assert "gevs-workmanship" in html and "grms" in html and f"{direct.summary().reference_grms:.4g} grms" in html


def test_random_test_study_level_in_g2_per_hz(tmp_path):
    """asd_g2_hz breakpoints are g^2/Hz: without limits, the controlled table ASD is the level times g^2."""
    study = dm.io.parse_study({
        "kind": "random_test",
        "models": {"shaker": "builtin:shaker_survey", "specimen": "builtin:spacecraft", "fixture": "builtin:survey_fixture"},
        "frequency": {"start_hz": 20.0, "stop_hz": 2000.0, "points": 60},
        "random_test": {"interface": "13:123456", "drive": "12:3", "control": "13:3",
                        "asd_g2_hz": [0.02, 0.02], "asd_freq_hz": [20.0, 2000.0]},
        "output": {"plots": False, "report": None, "csv": None},
    })
    run = dm.io.run_study(study, tmp_path)
    np.testing.assert_allclose(run.result.interface_accel_psd[:, 2], 0.02 * dm.G**2, rtol=1e-9)
    with pytest.raises(dm.errors.FileFormatError, match="asd_g2_hz"):
        dm.io.parse_study({**study.model_dump(mode="json", exclude={"title", "description", "output"}),
                           "random_test": {"interface": "13:123456", "drive": "12:3", "control": "13:3",
                                           "asd_g2_hz": [0.02, 0.02]}})
    with pytest.raises(dm.errors.FileFormatError, match=r"random_test.asd: unknown key \(units must be explicit: use asd_g2_hz"):
        dm.io.parse_study({"kind": "random_test", "models": {"shaker": "builtin:shaker_survey", "specimen": "builtin:spacecraft"},
                           "frequency": {"start_hz": 20.0, "stop_hz": 2000.0, "points": 60},
                           "random_test": {"interface": "13:123456", "drive": "12:3", "control": "13:3", "asd": 0.02}})
