"""One way to store results, one plot return type (docs/architecture.md, "Results and plots").

Every result class writes ``to_netcdf`` through :class:`dynmass.io._results.ResultMixin`
(native complex, provenance, ``dynmass_kind``, atomic); every public ``plot*`` returns a
:class:`dynmass.PlotResult` and draws into given axes with ``ax=``.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

import dynmass as dm
from dynmass import timedomain as td
from dynmass.errors import FileFormatError
from dynmass.flight.tables import CLAResults, SetExtremes
from dynmass.io._common import provenance
from dynmass.io._results import ResultMixin
from dynmass.timedomain import realtime as rt

ex = dm.examples
PROVENANCE = ("creator", "created", "conventions", "dynmass_kind")


@pytest.fixture(scope="module")
def sine():
    freq = np.geomspace(5.0, 100.0, 60)
    return dm.sine_test(ex.shaker_survey(), ex.spacecraft(), ex.TABLE_DOFS, ex.DRIVE, (13, 3),
                        dm.SineProfile.from_g([5, 100], 1.0), freq, fixture=ex.survey_fixture(), limits={"My": 8e3},
                        body=ex.SHAKER_BODY)


@pytest.fixture(scope="module")
def random():
    return dm.random_test(ex.shaker_survey(), ex.spacecraft(), ex.TABLE_DOFS, ex.DRIVE, (13, 3),
                          dm.RandomProfile.from_g2([20, 2000], 0.01), np.geomspace(20, 2000, 80),
                          fixture=ex.survey_fixture())


@pytest.fixture(scope="module")
def closed_loop():
    plant, shaker, ctrl = td.example_setup(20.0, 20.5, 4.0, n_modes=12, limits=False)
    res = td.simulate(plant, shaker, ctrl, 2000.0, progress=False, record=["C1"])
    study = td.run_cases(plant, shaker, ctrl, 2000.0, [td.Case(damping=0.5)])
    return res, study


@pytest.fixture(scope="module")
def hil():
    plant, shaker, ctrl = td.example_setup(20.0, 21.0, rate=60.0, n_modes=12, limits=False)
    return rt.run_pair(plant, shaker, ctrl.replace(delay=2), 2000.0, lead=2)


def _force_estimate() -> dm.ForceEstimate:
    rng = np.random.default_rng(3)
    n, nf = 64, 2
    force, meas = rng.standard_normal((n, nf)), rng.standard_normal((n, 3))
    return dm.ForceEstimate(
        time=np.arange(n) * 1e-3, dt=1e-3, force=force, force_dofs=((1, 3), (1, 5)), meas_dofs=((2, 1), (2, 2), (2, 3)),
        freq=np.fft.rfftfreq(n, 1e-3), alpha=1e-3, regularization="tikhonov", cond=np.full(n // 2 + 1, 10.0),
        in_band=np.ones(n // 2 + 1, bool), band=(0.0, 100.0), measured=meas, resimulated=0.9 * meas,
        residual_norm=0.1, pre_event_force=np.zeros(nf), n_fft=n, difference=False,
    )


def _predicted() -> dm.PredictedResponse:
    rng = np.random.default_rng(4)
    n = 32
    return dm.PredictedResponse(
        time=np.arange(n) * 1e-3, dt=1e-3, interface=tuple((1, c) for c in range(1, 7)),
        interface_accel=rng.standard_normal((n, 6)), interface_force=rng.standard_normal((n, 6)),
        recovered=rng.standard_normal((n, 2)), recovered_dofs=((5, 1), (5, 3)), srs_freq=np.geomspace(5, 50, 4),
        srs=rng.random((4, 2)), interface_srs=rng.random((4, 6)), Q=10.0, band=(0.0, 100.0), n_fft=n,
    )


def _cla() -> CLAResults:
    ext = SetExtremes("loads", "liftoff", ("r1", "r2"), "N", np.array([[1.0], [2.0]]), np.array([[-1.0], [-3.0]]),
                      np.array([[0.1], [0.2]]), np.array([[0.3], [0.4]]), ("case1",))
    return CLAResults({"liftoff": {"loads": ext}}, {}, {})


def _all_results(sine, random, closed_loop, hil) -> list[ResultMixin]:
    return [sine, random, *closed_loop, *hil, _force_estimate(), _predicted(), _cla()]


def test_every_result_class_writes_through_the_one_writer(sine, random, closed_loop, hil, tmp_path):
    results = _all_results(sine, random, closed_loop, hil)
    kinds = {type(r).__name__ for r in results}
    assert kinds == {"SineTestResult", "RandomTestResult", "TimeResult", "StudyResult", "HilResult",
                     "ControllerResult", "ForceEstimate", "PredictedResponse", "CLAResults"}
    n_complex = 0
    for r in results:
        assert type(r).to_netcdf is ResultMixin.to_netcdf, type(r).__name__  # no class writes its own file
        name = type(r).__name__
        path = r.to_netcdf(tmp_path / f"{name}.nc")
        assert sorted(p.name for p in tmp_path.glob(f"*{name}*")) == [f"{name}.nc"]  # no temporary left
        back = dm.io.read_dataset(path)
        assert all(k in back.attrs for k in PROVENANCE), name
        assert back.attrs["dynmass_kind"] == name and back.attrs["creator"].startswith("dynmass ")
        ref = r.to_xarray()
        for var in ref.data_vars:
            want, got = ref[var].values, back[var].values
            if np.iscomplexobj(want):  # stored natively: complex comes back complex, imaginary part and all
                n_complex += 1
                assert got.dtype == want.dtype, (name, var)
                assert np.array_equal(got.imag, want.imag) and np.array_equal(got.real, want.real), (name, var)
            elif want.dtype.kind in "fiub":
                np.testing.assert_array_equal(got.astype(want.dtype) if want.dtype == bool else got, want,
                                              err_msg=f"{name}.{var}")
    assert n_complex >= 10  # SineTestResult, RandomTestResult and ForceEstimate hold complex arrays


def test_sine_result_round_trips_complex_natively(sine, tmp_path):
    path = sine.to_netcdf(tmp_path / "sine.nc")
    ds = dm.io.read_dataset(path)
    assert ds["interface_force"].dtype == np.complex128 and not any(str(v).endswith("__re") for v in ds.variables)
    assert np.abs(sine.interface_force.imag).max() > 0
    back = dm.SineTestResult.from_netcdf(path)
    for name in ("interface_force", "drive_force", "recovered", "armature_relative", "control_accel"):
        assert np.array_equal(getattr(back, name), getattr(sine, name)), name
    assert back.notches == sine.notches and back.interface == sine.interface
    with pytest.raises(FileFormatError, match="does not hold a dynmass SineTestResult"):
        dm.SineTestResult.from_netcdf(_force_estimate().to_netcdf(tmp_path / "other.nc"))


def test_old_split_complex_files_still_read(sine, tmp_path):
    """A file written as the old SineTestResult.to_netcdf did (complex as __re/__im pairs)."""
    ds = sine.to_xarray()
    for name in [str(n) for n in ds.data_vars]:
        v = ds[name]
        if np.iscomplexobj(v.values):
            attrs = dict(v.attrs, complex_part="real")
            ds[f"{name}__re"] = v.copy(data=v.values.real).assign_attrs(attrs)
            ds[f"{name}__im"] = v.copy(data=v.values.imag).assign_attrs(dict(attrs, complex_part="imag"))
            ds = ds.drop_vars(name)
    ds.attrs["complex_split"] = "__re/__im"
    ds.attrs.update(provenance(content="dynmass.SineTestResult"))
    path = tmp_path / "old.nc"
    ds.to_netcdf(path, engine="h5netcdf")
    assert "dynmass_kind" not in dm.io.read_dataset(path).attrs
    back = dm.SineTestResult.from_netcdf(path)
    for name in ("interface_accel", "interface_force", "drive_force", "recovered", "shaker_accel", "armature_relative",
                 "control_accel"):
        assert np.array_equal(getattr(back, name), getattr(sine, name)), name
    assert np.iscomplexobj(back.interface_force) and back.limit_names == sine.limit_names
    # a damaged old file: one half of a split complex variable missing -> refused as a format error
    ds.drop_vars("interface_force__im").to_netcdf(tmp_path / "half.nc", engine="h5netcdf")
    with pytest.raises(FileFormatError, match=r"'interface_force__im' is missing.*'interface_force'"):
        dm.SineTestResult.from_netcdf(tmp_path / "half.nc")


def test_results_are_frozen(sine, closed_loop):
    res = closed_loop[0]
    for obj, attr in ((sine, "warnings"), (res, "status")):
        with pytest.raises(dataclasses.FrozenInstanceError):
            setattr(obj, attr, None)
    again = dataclasses.replace(res)  # rebuilt from its fields: the same metrics
    assert again.metrics.keys() == res.metrics.keys()
    assert all(a == b or (a != a and b != b) for a, b in zip(again.metrics.values(), res.metrics.values()))
    before = list(sine.warnings)
    assert dataclasses.replace(sine, warnings=["w"]).warnings == ["w"] and sine.warnings == before


def test_every_plot_returns_a_plot_result_and_takes_ax(sine, random, closed_loop):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    res, study = closed_loop
    A = ex.shaker_survey().accelerance([5.0, 50.0, 100.0], out=ex.TABLE_DOFS)
    drawn = [sine.plot(), random.plot(), res.plot(), study.plot(), A.plot(), dm.SineProfile.from_g([5, 100], 1.0).plot(),
             dm.RandomProfile.from_g2([20, 2000], 0.01).plot(), dm.matrix_plot(np.eye(2)), _force_estimate().plot(),
             _predicted().plot()]
    for p in drawn:
        assert isinstance(p, dm.PlotResult) and len(p) >= 1 and p.axes
        assert all(a.figure is p[name.split("/")[0]] for name, a in p.axes.items())
        p.close()
    # ax=: into the axes given, nothing new
    for draw in (lambda a: random.plot(["level"], ax=a), lambda a: dm.SineProfile.from_g([5, 100], 1.0).plot(ax=a),
                 lambda a: dm.matrix_plot(np.eye(2), a)):
        fig, ax = plt.subplots()
        p = draw(ax)
        assert p.ax is ax and p.figure is fig
        plt.close(fig)
    fig, ax = plt.subplots()
    fig2, axs = plt.subplots(2, 2)
    p = res.plot(ax=axs)
    assert p.figure is fig2 and p.axes["closed_loop/profile"] is axs[0, 0]
    fig3, (am, ap) = plt.subplots(2, 1)
    p = A.plot(ax=(am, ap))
    assert p.axes["frf/phase"] is ap and any(k.startswith("frf/magnitude/") for k in p.lines)
    with pytest.raises(dm.errors.InputTypeError, match="one Axes for one plot"):
        random.plot(ax=ax)
    for f in (fig, fig2, fig3):
        plt.close(f)


def test_plot_result_savefig(tmp_path):
    import matplotlib

    matplotlib.use("Agg")
    one = dm.SineProfile([5.0, 100.0], [9.81, 9.81]).plot()
    one.savefig(tmp_path / "one.png")
    assert (tmp_path / "one.png").stat().st_size > 0
    one.close()
