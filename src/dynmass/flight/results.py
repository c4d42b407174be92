"""Result containers of the flight chain: :class:`ForceEstimate` and :class:`PredictedResponse`."""

from __future__ import annotations

import warnings
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np

from .._plotting import PlotResult, new_axes
from ..dofs import DOF, format_dof
from ..errors import InputTypeError
from ..io._results import ResultMixin

if TYPE_CHECKING:  # pragma: no cover
    import xarray


def _former_axes(ax: Any, axes: Any) -> Any:
    """``ax``, or ``axes`` (its former spelling, with a :class:`DeprecationWarning`)."""
    if axes is None:
        return ax
    warnings.warn("plot: the keyword axes= is deprecated; pass ax= (the same axes)", DeprecationWarning, stacklevel=3)
    if ax is not None:
        raise InputTypeError("plot: give ax= only (axes= is its former spelling)")
    return axes


# =================================================================== results
@dataclass(frozen=True, repr=False)
class ForceEstimate(ResultMixin):
    """Forcing function identified from a flight record (:func:`identify_force`).

    Attributes
    ----------
    time : ndarray (n_t,)
        Sample times in s (``t0 + k dt``).
    dt : float
    force : ndarray (n_t, n_force)
        The identified forces (N, N m) -- the *change* from the pre-event level
        (see :attr:`pre_event_force` and :attr:`total_force`).
    force_dofs, meas_dofs : tuple of DOF
    freq : ndarray (n_f,)
        Lines of the padded FFT (Hz); :attr:`spectrum` and :attr:`accel_spectrum`
        (properties) are the force and the measurement on them.
    alpha : float
        The relative regularisation level used (``lambda_k = alpha s_1(w_k)``); 0 for
        the plain inverse.
    regularization : str or None
    cond : ndarray (n_f,)
        2-norm condition number of ``A(w)`` per line, in the consistent units of
        ``scale`` (NaN outside the band).
    in_band : ndarray (n_f,) bool
    band : (float, float)
        Lines kept (Hz).
    measured, resimulated : ndarray (n_t, n_meas)
        The pre-processed, band-limited measurement and the identified force pushed
        back through the model.
    residual_norm : float
        ``||measured - resimulated|| / ||measured||``.
    pre_event_force : ndarray (n_force,)
        Quasi-static force of the removed pre-event level, ``M(0) a_level``.
    n_fft : int
    difference : bool
    gcv : (levels, values) or None
        The GCV curve when ``alpha="gcv"``.
    length : float
        The characteristic length of ``scale`` (m).
    noise : ndarray (n_meas,) or None
        The channel noise levels the measurements were weighted by (``noise=``).
    """

    time: np.ndarray
    dt: float
    force: np.ndarray
    force_dofs: tuple[DOF, ...]
    meas_dofs: tuple[DOF, ...]
    freq: np.ndarray
    alpha: float
    regularization: str | None
    cond: np.ndarray
    in_band: np.ndarray
    band: tuple[float, float]
    measured: np.ndarray
    resimulated: np.ndarray
    residual_norm: float
    pre_event_force: np.ndarray
    n_fft: int
    difference: bool
    gcv: tuple[np.ndarray, np.ndarray] | None = field(default=None)
    length: float = 1.0
    noise: np.ndarray | None = None

    @property
    def spectrum(self) -> np.ndarray:
        """``numpy.fft.rfft`` of the zero-padded :attr:`force`, (n_f, n_force) (numpy scaling)."""
        return np.fft.rfft(self.force, self.n_fft, axis=0)

    @property
    def accel_spectrum(self) -> np.ndarray:
        """Same for the pre-processed measurement :attr:`measured`, (n_f, n_meas)."""
        return np.fft.rfft(self.measured, self.n_fft, axis=0)

    @property
    def residual(self) -> np.ndarray:
        """``measured - resimulated`` (n_t, n_meas)."""
        return self.measured - self.resimulated

    @property
    def total_force(self) -> np.ndarray:
        """:attr:`force` plus the pre-event level (n_t, n_force)."""
        return self.force + self.pre_event_force[None, :]

    def __repr__(self) -> str:
        reg = "plain inverse" if self.regularization is None else f"{self.regularization} alpha={self.alpha:.3g}"
        ok = np.isfinite(self.cond)
        cmax = f"{self.cond[ok].max():.3g}" if ok.any() else "n/a"
        return (
            f"ForceEstimate({self.time.size} samples at dt={self.dt:g} s, {len(self.force_dofs)} forces from "
            f"{len(self.meas_dofs)} measurements, band {self.band[0]:g}..{self.band[1]:g} Hz, {reg}, "
            f"max cond {cmax}, residual {self.residual_norm:.3g})"
        )

    def to_xarray(self) -> xarray.Dataset:
        """As an :class:`xarray.Dataset` (dims ``time``, ``freq``, ``force_dof``, ``meas_dof``)."""
        import xarray as xr

        fn, fc = (np.array([d[k] for d in self.force_dofs]) for k in (0, 1))
        mn, mc = (np.array([d[k] for d in self.meas_dofs]) for k in (0, 1))
        return xr.Dataset(
            {
                "force": (("time", "force_dof"), self.force, {"units": "N, N m"}),
                "measured": (("time", "meas_dof"), self.measured),
                "resimulated": (("time", "meas_dof"), self.resimulated),
                "spectrum": (("freq", "force_dof"), self.spectrum),
                "cond": (("freq",), self.cond),
                "pre_event_force": (("force_dof",), self.pre_event_force),
                **({} if self.noise is None else {"noise": (("meas_dof",), self.noise)}),
            },
            coords={
                "time": ("time", self.time, {"units": "s"}),
                "freq": ("freq", self.freq, {"units": "Hz"}),
                "force_node": ("force_dof", fn),
                "force_component": ("force_dof", fc),
                "meas_node": ("meas_dof", mn),
                "meas_component": ("meas_dof", mc),
            },
            attrs={
                "regularization": str(self.regularization),
                "alpha": self.alpha,
                "band": list(self.band),
                "residual_norm": self.residual_norm,
                "fft": "numpy.fft.rfft of the zero-padded record (no dt, no 1/N); exp(-i w t)",
            },
        )

    def plot(self, component: int = 0, response: int | None = None, axes: Any = None, *, ax: Any = None) -> PlotResult:
        """The paper's Figs. 5-6: a response and a force component in time and frequency.

        A :class:`~dynmass.PlotResult`: figure ``"force"``, axes ``"force/response"``
        (response time history), ``"force/response_spectrum"`` (its Fourier amplitude
        ``dt |A|``), ``"force/force"`` (force time history), ``"force/force_spectrum"``
        (``dt |F|``).  ``ax``: four existing axes (2 x 2 or row by row) to draw into
        (``axes`` is its former spelling).
        """
        r = component if response is None else response
        r = min(r, len(self.meas_dofs) - 1)
        ax = _former_axes(ax, axes)
        new = ax is None
        fig, panel = new_axes(ax, 4, nrows=2, ncols=2, figsize=(11, 6.5))
        ax = np.array(panel, dtype=object).reshape(2, 2)
        pos = self.freq > 0
        mlab, flab = format_dof(self.meas_dofs[r]), format_dof(self.force_dofs[component])
        ax[0, 0].plot(self.time, self.measured[:, r], lw=0.8, label="measured (pre-processed)")
        ax[0, 0].plot(self.time, self.resimulated[:, r], lw=0.8, ls="--", label="re-simulated")
        ax[0, 0].set(title=f"response {mlab}", xlabel="time [s]", ylabel="acceleration")
        ax[0, 0].legend(fontsize="small")
        ax[0, 1].semilogy(self.freq[pos], self.dt * np.abs(self.accel_spectrum[pos, r]) + 1e-300, lw=0.8)
        ax[0, 1].set(title=f"Fourier transform of {mlab}", xlabel="frequency [Hz]", ylabel="|A(f)| dt")
        ax[1, 0].plot(self.time, self.force[:, component], lw=0.8, color="C3")
        ax[1, 0].set(title=f"identified forcing function {flab}", xlabel="time [s]", ylabel="force")
        ax[1, 1].semilogy(self.freq[pos], self.dt * np.abs(self.spectrum[pos, component]) + 1e-300, lw=0.8, color="C3")
        ax[1, 1].set(title=f"Fourier transform of {flab}", xlabel="frequency [Hz]", ylabel="|F(f)| dt")
        for a in ax[:, 1]:
            a.axvspan(self.band[0], self.band[1], color="0.9", zorder=-1)
            a.set_xlim(0, min(self.freq[-1], 1.5 * self.band[1]))
        for a in ax.flat:
            a.grid(True, alpha=0.3)
        if new:
            fig.tight_layout()
        names = ("response", "response_spectrum", "force", "force_spectrum")
        return PlotResult.of({"force": fig}, {f"force/{n}": a for n, a in zip(names, panel)})


@dataclass(frozen=True, repr=False)
class PredictedResponse(ResultMixin):
    """Response of a new spacecraft on the launch vehicle (:func:`predict_response`).

    Attributes
    ----------
    time : ndarray (n_t,)
    dt : float
    interface : tuple of DOF
        The interface DOF labels (on the launch vehicle side).
    interface_accel : ndarray (n_t, 6)
        Interface accelerations with the new spacecraft.
    interface_force : ndarray (n_t, 6)
        Force and moment exerted on the new spacecraft at the interface
        (``S_new(w) a_b``, Eq. 10/12).
    recovered : ndarray (n_t, n_rec)
        Accelerations recovered inside the new spacecraft (its ATM).
    recovered_dofs : tuple of DOF
    srs_freq : ndarray (n_srs,)
    srs : ndarray (n_srs, n_rec)
        Shock response spectra (absolute acceleration, ``Q``) of :attr:`recovered`.
    interface_srs : ndarray (n_srs, 6)
        Same for the interface accelerations.
    Q : float
    band : (float, float)
    n_fft : int
    """

    time: np.ndarray
    dt: float
    interface: tuple[DOF, ...]
    interface_accel: np.ndarray
    interface_force: np.ndarray
    recovered: np.ndarray
    recovered_dofs: tuple[DOF, ...]
    srs_freq: np.ndarray
    srs: np.ndarray
    interface_srs: np.ndarray
    Q: float
    band: tuple[float, float]
    n_fft: int

    @property
    def peak_interface_force(self) -> np.ndarray:
        """``max |interface_force|`` per component (6,)."""
        return np.abs(self.interface_force).max(axis=0)

    def __repr__(self) -> str:
        pk = self.peak_interface_force
        return (
            f"PredictedResponse({self.time.size} samples at dt={self.dt:g} s, interface node {self.interface[0][0]}, "
            f"peak |F| = {pk[:3].max():.4g} N, peak |M| = {pk[3:].max():.4g} N m, {len(self.recovered_dofs)} recovered "
            f"outputs, SRS Q={self.Q:g} on {self.srs_freq.size} frequencies)"
        )

    def to_xarray(self) -> xarray.Dataset:
        """As an :class:`xarray.Dataset` (dims ``time``, ``interface_dof``, ``output``, ``srs_freq``)."""
        import xarray as xr

        inn, ic = (np.array([d[k] for d in self.interface]) for k in (0, 1))
        rn, rc = (np.array([d[k] for d in self.recovered_dofs], dtype=int) for k in (0, 1))
        return xr.Dataset(
            {
                "interface_accel": (("time", "interface_dof"), self.interface_accel),
                "interface_force": (("time", "interface_dof"), self.interface_force),
                "recovered": (("time", "output"), self.recovered),
                "srs": (("srs_freq", "output"), self.srs),
                "interface_srs": (("srs_freq", "interface_dof"), self.interface_srs),
            },
            coords={
                "time": ("time", self.time, {"units": "s"}),
                "srs_freq": ("srs_freq", self.srs_freq, {"units": "Hz"}),
                "interface_node": ("interface_dof", inn),
                "interface_component": ("interface_dof", ic),
                "output_node": ("output", rn),
                "output_component": ("output", rc),
            },
            attrs={"Q": self.Q, "band": list(self.band)},
        )

    def plot(self, axes: Any = None, *, ax: Any = None) -> PlotResult:
        """Interface force, interface acceleration and the SRS of the recovered outputs.

        A :class:`~dynmass.PlotResult`: figure ``"prediction"``, axes ``"prediction/force"``,
        ``"prediction/accel"``, ``"prediction/srs"``; ``ax``: three existing axes to draw
        into (``axes`` is its former spelling).
        """
        ax = _former_axes(ax, axes)
        new = ax is None
        fig, ax = new_axes(ax, 3, ncols=3, figsize=(14, 4))
        for j, d in enumerate(self.interface[:3]):
            ax[0].plot(self.time, self.interface_force[:, j], lw=0.8, label=format_dof(d))
            ax[1].plot(self.time, self.interface_accel[:, j], lw=0.8, label=format_dof(d))
        ax[0].set(title="interface force on the spacecraft", xlabel="time [s]", ylabel="N")
        ax[1].set(title="interface acceleration", xlabel="time [s]", ylabel="m/s^2")
        curves = self.srs if self.srs.shape[1] else self.interface_srs
        labels = self.recovered_dofs if self.srs.shape[1] else self.interface[:3]
        for j, d in enumerate(labels):
            ax[2].loglog(self.srs_freq, curves[:, j], lw=0.9, label=format_dof(d))
        ax[2].set(title=f"SRS (absolute acceleration, Q={self.Q:g})", xlabel="frequency [Hz]", ylabel="peak m/s^2")
        for a in ax:
            a.grid(True, which="both", alpha=0.3)
            a.legend(fontsize="x-small")
        if new:
            fig.tight_layout()
        return PlotResult.of({"prediction": fig}, {f"prediction/{n}": a for n, a in zip(("force", "accel", "srs"), ax)})
