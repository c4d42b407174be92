"""Closed-loop simulation of shaker electrics, sine controller and structure, faster than real time.

The coupled plant (:class:`~dynmass.timedomain.plant.Plant` with
:class:`~dynmass.timedomain.shaker.Shaker` electrics, one linear system
``x' = A x + B w``) is discretised **exactly** at the sample rate for a drive held
constant over each sample (zero-order hold, as a DAC does)::

    Phi = e^(A dt),  Gam = int_0^dt e^(A s) ds B      (one matrix exponential of [[A, B], [0, 0]] dt)

and advanced one control block (``n`` samples, the controller's update interval) at a
time without a loop over samples.  With the state ``x0`` at the start of a block and the
block's input ``w[0..n-1]``::

    y[k] = C Phi^k x0 + sum_{m<k} C Phi^(k-1-m) Gam w[m] + D w[k]
    x[n] = Phi^n x0 + sum_m Phi^(n-1-m) Gam w[m]

i.e. ``y = Psi x0 + T w`` with ``Psi`` the stacked ``C Phi^k`` and ``T`` the
lower-triangular block-Toeplitz matrix of the Markov parameters ``C Phi^l Gam``: two
matrix products per block (``Phi^k`` by repeated doubling, once).  This is exact, not an
integration scheme: the only approximation is the zero-order hold of the drive itself.

Speed: within a block the drive is ``a sin(theta[k])`` with ``a`` fixed by the
controller and the oscillator phase known in advance, so the zero-state response of every
block to its unit carrier is precomputed in large matrix products; the sequential
loop then costs ``Psi x0 + a Y0[k]`` for the few channels the controller reads.  All
other outputs are computed after the run from the stored block states and inputs, again
as large matrix products.

Amplifier limits: clipping of the amplifier's own output (voltage in voltage mode,
current in current mode) is a static function of the known drive and is applied
exactly, sample by sample.  A limit on the *other* quantity (the coil current of a
voltage amplifier, the voltage of a current amplifier) depends on the state; it is
applied per block as a gain reduction of the whole block's drive (an amplifier
protection limiter with a one-block attack): the largest ``g <= 1`` for which
``|free + g forced| <= limit`` at every sample of the block, exact because the block is
linear in its input (``g = 0`` when the free response alone exceeds the limit).  In
current mode the gain moves linearly from the previous block's value to ``g`` over the
first quarter of the block (the coil current cannot step: a step would put ``L di/dt``
spikes into the very voltage being limited; the ramp's own ``L di/dt`` is part of the
exact block response the gain is chosen on); in voltage mode it applies to the whole block.  Amplitude-dependent modes
(:class:`~dynmass.timedomain.plant.NonlinearMode`) are updated between blocks and the
system re-discretised when a parameter moved by more than ``nl_rtol``.
"""

from __future__ import annotations

import contextlib
import ctypes
import dataclasses
import math
import re
import warnings
from collections.abc import Iterator, Sequence
from typing import TYPE_CHECKING, Any

import numpy as np
import scipy.linalg as sla
import scipy.optimize

from .._lazyload import moved_names
from .._plotting import PlotResult, new_axes
from .._validate import check_allocation
from ..errors import InputTypeError, PhysicsError, ShapeError
from ..io._results import ResultMixin
from . import _kernel
from .controller import DriveBlock, SineController
from .plant import Label, Plant, channel_name, find_label, label_list
from .shaker import Shaker, StateSpace, coupled_state_space

if TYPE_CHECKING:  # pragma: no cover
    import xarray

__all__ = ["Rig", "TimeResult", "simulate", "single_blas_thread"]

#: blocks per chunk of precomputed carrier responses / post-pass products
_CHUNK = 512

_BLAS_SYMBOLS = (
    ("scipy_openblas_set_num_threads64_", "scipy_openblas_get_num_threads64_"),
    ("scipy_openblas_set_num_threads", "scipy_openblas_get_num_threads"),
    ("openblas_set_num_threads", "openblas_get_num_threads"),
)
_blas_handles: list[tuple[Any, Any]] | None = None


def _openblas_handles() -> list[tuple[Any, Any]]:
    """(set, get) thread-count functions of the OpenBLAS libraries loaded in this process."""
    global _blas_handles
    if _blas_handles is not None:
        return _blas_handles
    found: list[tuple[Any, Any]] = []
    try:
        with open("/proc/self/maps") as fh:
            paths = sorted({m.group(1) for line in fh if (m := re.search(r"(/\S*openblas\S*\.so\S*)", line))})
        for path in paths:
            lib = ctypes.CDLL(path)
            for set_name, get_name in _BLAS_SYMBOLS:
                if hasattr(lib, set_name) and hasattr(lib, get_name):
                    fset, fget = getattr(lib, set_name), getattr(lib, get_name)
                    fset.argtypes, fset.restype, fget.restype = [ctypes.c_int], None, ctypes.c_int
                    found.append((fset, fget))
                    break
    except (OSError, AttributeError):  # pragma: no cover - not Linux / not OpenBLAS
        found = []
    _blas_handles = found
    return found


@contextlib.contextmanager
def single_blas_thread() -> Iterator[None]:
    """Run the block loop with one BLAS thread (small matrices: threads only cost time).

    Uses ``threadpoolctl`` when installed, else the OpenBLAS libraries loaded by numpy
    and scipy directly; a no-op when neither is available.  Use it around a real-time
    loop of :meth:`Rig.advance` too.
    """
    try:
        from threadpoolctl import threadpool_limits
    except ImportError:
        threadpool_limits = None
    if threadpool_limits is not None:  # pragma: no cover - optional dependency
        with threadpool_limits(1, user_api="blas"):
            yield
        return
    handles = _openblas_handles()
    saved = [fget() for _, fget in handles]
    for fset, _ in handles:
        fset(1)
    try:
        yield
    finally:
        for (fset, _), n in zip(handles, saved):
            fset(max(1, int(n)))


def _squarings(phi: np.ndarray, n: int) -> list[np.ndarray]:
    """``[Phi, Phi^2, Phi^4, ...]`` up to the largest power of two below ``n``."""
    out = [phi]
    while 2 ** len(out) < n:
        out.append(out[-1] @ out[-1])
    return out


def _doubling_rows(c: np.ndarray, sq: list[np.ndarray], n: int, transpose: bool = False) -> np.ndarray:
    """``c Phi^j`` (or ``c Phi^(j T)``) for j = 0..n-1, (n, k, n_s), by repeated doubling
    (no loop over j): ``rows[m:2m] = rows[:m] @ Phi^m`` with the squarings ``sq``.
    """
    out = np.empty((n, *c.shape))
    out[0] = c
    have, j = 1, 0
    while have < n:
        m = min(have, n - have)
        np.matmul(out[:m], sq[j].T if transpose else sq[j], out=out[have : have + m])
        have += m
        j += 1
    return out


def _power(sq: list[np.ndarray], m: int) -> np.ndarray:
    """``Phi^m`` from the squarings (binary expansion of m)."""
    res = None
    j = 0
    while m:
        if m & 1:
            res = sq[j] if res is None else res @ sq[j]
        m >>= 1
        j += 1
        if m and j >= len(sq):
            sq.append(sq[-1] @ sq[-1])
    assert res is not None
    return res


class _Discrete:
    """Exact ZOH discretisation of a StateSpace and its block matrices for ``n`` samples.

    ``Psi[o, k] = C[o] Phi^k`` and the Toeplitz matrix of ``C[o] Phi^l Gam`` are built
    lazily for the output rows asked for (cached), ``W[m] = Phi^(n-1-m) Gam``.
    """

    def __init__(self, ss: StateSpace, dt: float, n: int) -> None:
        ns = ss.n_states
        aug = np.zeros((ns + 1, ns + 1))
        aug[:ns, :ns] = ss.A * dt
        aug[:ns, ns] = ss.B * dt
        e = sla.expm(aug)
        self.phi = e[:ns, :ns]
        self.gam = e[:ns, ns]
        self.ss = ss
        self.n = n
        self._sq = _squarings(self.phi, n)
        v = _doubling_rows(self.gam[None, :], self._sq, n, transpose=True)[:, 0]  # (Phi^j Gam)^T, j < n
        self.w = v[::-1].copy()  # (n, n_s): Phi^(n-1-m) Gam
        self.phin = _power(self._sq, n)
        self._rows: dict[bytes, tuple[np.ndarray, np.ndarray]] = {}
        self._pow: dict[int, np.ndarray] = {n: self.phin}

    def rows(self, idx: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``(psi (k, n, n_s), toep (k, n, n))`` for output rows ``idx``."""
        idx = np.asarray(idx, dtype=int)
        key = idx.tobytes()
        hit = self._rows.get(key)
        if hit is not None:
            return hit
        n = self.n
        psi = np.ascontiguousarray(_doubling_rows(self.ss.C[idx], self._sq, n).transpose(1, 0, 2))  # (k, n, n_s)
        h = psi @ self.gam  # Markov parameters (k, n)
        k = np.arange(n)
        lag = k[:, None] - k[None, :] - 1
        t = np.where(lag[None] >= 0, h[:, np.clip(lag, 0, None)], 0.0)
        t[:, k, k] = self.ss.D[idx][:, None]
        if len(self._rows) >= 8:
            self._rows.pop(next(iter(self._rows)))
        self._rows[key] = (psi, t)
        return psi, t

    def rows_sub(self, idx: np.ndarray, m: int) -> tuple[np.ndarray, np.ndarray]:
        psi, t = self.rows(idx)
        if m == self.n:
            return psi, t
        return psi[:, :m], t[:, :m, :m]

    def state_sub(self, m: int) -> tuple[np.ndarray, np.ndarray]:
        """``(W_m (m, n_s), Phi^m)`` for a block of ``m <= n`` samples."""
        p = self._pow.get(m)
        if p is None:
            p = self._pow[m] = _power(self._sq, m)
        return self.w[self.n - m :], p


class Rig:
    """Plant + shaker discretised at ``fs``, advanced one control block at a time.

    The piece a real-time loop calls too: :meth:`advance` takes the drive samples of a
    block (the controller output ``u``, V) and returns the outputs over that block.

    Parameters
    ----------
    plant : Plant
    shaker : Shaker or None
        ``None``: the drive is the force itself (N).
    fs : float
        Sample rate (Hz).
    block : int
        Samples per control block (the controller's update interval times ``fs``).
    nl_rtol : float
        A nonlinear mode is re-discretised when its resonant response would change by more
        than this fraction: ``|df / f| > nl_rtol zeta`` (a shift of ``nl_rtol`` of the
        half-power bandwidth) or ``|dzeta / zeta| > nl_rtol``.

    Attributes
    ----------
    labels : tuple
        Output labels (plant outputs, then ``"current", "voltage", "force"`` with a shaker).
    state : ndarray (n_s,)
        ``[eta; eta'; i]`` at the start of the next block.

    Examples
    --------
    >>> import numpy as np, dynmass as dm
    >>> mm = dm.ModalModel([[1.0]], [0.0], 0.0, gen_mass=10.0, dofs=[(1, 3)])
    >>> rig = Rig(Plant(mm, (1, 3)), None, fs=1000.0, block=10)
    >>> y = rig.advance(np.ones(10), channels=[(1, 3)])      # 1 N on 10 kg
    >>> float(y[0, -1])
    0.1
    """

    def __init__(self, plant: Plant, shaker: Shaker | None, fs: float, block: int, nl_rtol: float = 0.02) -> None:
        if not isinstance(plant, Plant):
            raise InputTypeError(f"plant: expected a dm.timedomain.Plant, got {type(plant).__name__}")
        try:
            fs = float(fs)
        except (TypeError, ValueError):
            raise InputTypeError(f"fs: expected a sample rate in Hz, got {fs!r}") from None
        if not (math.isfinite(fs) and fs > 0):
            raise PhysicsError(f"fs: expected a sample rate > 0 Hz, got {fs!r}")
        if isinstance(block, bool) or not isinstance(block, (int, np.integer)) or block < 1:
            raise InputTypeError(f"block: expected a number of samples >= 1, got {block!r}")
        alias = (plant.freq > fs / 2) & (plant.zeta < 0.5)
        if alias.any():  # the discretisation stays exact, but such modes answer the images of the held drive
            warnings.warn(
                f"fs: {int(alias.sum())} lightly damped plant mode(s) above fs/2 = {fs / 2:g} Hz (first at "
                f"{plant.freq[alias][0]:.4g} Hz, zeta {plant.zeta[alias][0]:.3g}); they respond to the images of the "
                "zero-order-held drive and alias into the outputs -- raise fs or truncate the plant",
                UserWarning, stacklevel=3,
            )
        self.plant, self.shaker, self.fs, self.n = plant, shaker, fs, int(block)
        self.dt = 1.0 / fs
        try:
            self.nl_rtol = float(nl_rtol)
        except (TypeError, ValueError):
            raise InputTypeError(f"nl_rtol: expected a number, got {nl_rtol!r}") from None
        if not (math.isfinite(self.nl_rtol) and self.nl_rtol > 0):
            raise PhysicsError(f"nl_rtol: expected a finite tolerance > 0, got {nl_rtol!r}")
        self.ss = coupled_state_space(plant, shaker)
        self.labels: tuple[Label, ...] = self.ss.labels
        n_s = self.ss.n_states
        check_allocation(
            8.0 * self.n * (3 * n_s + self.n),
            f"fs, block: a control block of {self.n:,} samples (update interval x fs) with {n_s} states "
            f"(block matrices {self.n:,} x {n_s} and {self.n:,} x {self.n:,})",
            "lower fs or shorten the controller's update interval",
        )
        self._disc = _Discrete(self.ss, self.dt, self.n)
        amp = None if shaker is None else shaker.amplifier
        self.gain = 1.0 if amp is None else amp.gain
        self._clip = None
        self._dyn: tuple[int, float] | None = None  # (output index, limit) of the per-block limiter
        if amp is not None:
            if amp.mode == "voltage":
                self._clip = amp.voltage_limit
                if amp.current_limit is not None:
                    self._dyn = (self.labels.index("current"), amp.current_limit)
            else:
                self._clip = amp.current_limit
                if amp.voltage_limit is not None:
                    self._dyn = (self.labels.index("voltage"), amp.voltage_limit)
        self._deriv = np.flatnonzero(self.ss.E)  # outputs with an L di/dt term
        # current mode: the limiter gain ramps over a block (continuous current), see the module notes
        self._ramp = amp is not None and amp.mode == "current" and self._dyn is not None
        self._nl = tuple(plant.nonlinear)
        self._nl_chan = [None if nl.channel is None else self.index(nl.channel) for nl in self._nl]
        self._nl_base = [(float(plant.freq[nl.mode]), float(plant.zeta[nl.mode])) for nl in self._nl]
        self.reset()

    # ----------------------------------------------------------------- basics
    @property
    def n_states(self) -> int:
        return self.ss.n_states

    @property
    def linear(self) -> bool:
        return not self._nl

    def index(self, label: Any) -> int:
        """Position of an output label."""
        return find_label(self.labels, label, "label", "the rig")

    def indices(self, labels: Any, name: str = "channels") -> np.ndarray:
        """Positions of output labels."""
        return np.array([find_label(self.labels, x, name, "the rig") for x in label_list(labels, name)], dtype=int)

    def reset(self, state: Any = None) -> None:
        """Back to rest (or to ``state``) at sample 0; clears recording and nonlinear state."""
        ns = self.n_states
        if state is None:
            self.state = np.zeros(ns)
        else:
            x = np.asarray(state, float)
            if x.shape != (ns,):
                raise ShapeError(f"state: expected ({ns},), got {x.shape}")
            self.state = x.copy()
        self.k = 0
        self._eprev = np.zeros(2)
        self._g_prev = 1.0  # limiter gain at the end of the last block (current mode ramps from it)
        self._rec: dict[str, Any] | None = None
        self._carrier: np.ndarray | None = None
        self._plans: dict[bytes, Any] = {}
        if getattr(self, "rediscretisations", 0):
            self._disc = _Discrete(self.ss, self.dt, self.n)
        self._nl_cur = list(self._nl_base)
        self._nl_buf: dict[int, np.ndarray] = {}
        for nl, ch, (f0, _) in zip(self._nl, self._nl_chan, self._nl_base):
            if ch is not None:
                f_low = f0 * (1 + min(0.0, nl.freq_shift) * nl.max_ratio)
                self._nl_buf[ch] = np.zeros(max(self._nl_buf.get(ch, np.zeros(0)).size, math.ceil(self.fs / f_low) + 1))
        self.rediscretisations = 0

    def __repr__(self) -> str:
        kind = "force input" if self.shaker is None else f"{self.shaker.amplifier.mode} amplifier"
        return f"Rig({self.plant.n_modes} modes, {self.n_states} states, {kind}, fs={self.fs:g} Hz, block={self.n})"

    # -------------------------------------------------------- frequency domain
    def frequency_response(self, freq: Any, outputs: Any = None) -> np.ndarray:
        """Continuous-time response per unit drive ``u`` (n_f, n_out) complex (no limits)."""
        return self.ss.frequency_response(freq, outputs)

    def discrete_frequency_response(self, freq: Any, outputs: Any = None) -> np.ndarray:
        """Steady-state response of the discretised system to a sampled sine, per unit ``u``:
        ``C (z I - Phi)^-1 Gam + D``, ``z = e^(i w dt)`` (the zero-order-hold FRF).
        """
        f = np.atleast_1d(np.asarray(freq, float))
        idx = np.arange(len(self.labels)) if outputs is None else self.indices(outputs)
        d = self._disc
        z = np.exp(2j * np.pi * f * self.dt)
        m = z[:, None, None] * np.eye(self.n_states)[None] - d.phi[None]
        x = np.linalg.solve(m, np.broadcast_to(d.gam.astype(complex)[:, None], (f.size, self.n_states, 1)))[..., 0]
        h = x @ self.ss.C[idx].T + self.ss.D[idx][None, :]
        if self._deriv.size:  # backward-difference derivative term
            dz = (3 - 4 / z + 1 / z**2) / (2 * self.dt)
            h = h + dz[:, None] * self.ss.E[idx][None, :]
        return h * self.gain

    # ------------------------------------------------------------- recording
    def start_recording(self, n_blocks: int, outputs: Any = None, decimate: int = 1) -> None:
        """Keep block states and inputs (for :meth:`history`) for up to ``n_blocks`` blocks."""
        if isinstance(decimate, bool) or not isinstance(decimate, (int, np.integer)) or decimate < 1:
            raise InputTypeError(f"decimate: expected an integer >= 1, got {decimate!r}")
        if outputs is None:
            rec_idx = np.arange(len(self.labels))
        elif isinstance(outputs, str) or not isinstance(outputs, tuple | list) or len(outputs) > 0:
            rec_idx = self.indices(outputs, "record")
        else:
            rec_idx = np.zeros(0, dtype=int)
        nt = n_blocks * self.n
        self._rec = {
            "idx": rec_idx, "dec": int(decimate), "nb": 0,
            "x0": np.zeros((n_blocks, self.n_states)), "w": np.zeros(nt), "u": np.zeros(nt),
            "m": np.zeros(n_blocks, dtype=int), "gain": np.ones(n_blocks),
            "fast": np.zeros(n_blocks, dtype=bool), "amp": np.zeros(n_blocks),
            "y": None if self.linear else np.zeros((rec_idx.size, nt)),
            "yout": None, "live_pos": np.full(rec_idx.size, -1),
            "nl": np.zeros((n_blocks, len(self._nl), 2)),
        }
        self._plans = {}

    def prepare_carrier(self, carrier: np.ndarray, channels: Any) -> None:
        """Precompute (lazily, in chunks) the zero-state responses to the unit drive carrier
        of every full block, for the output ``channels`` a controller reads.
        """
        if not self.linear:
            return
        c = np.asarray(carrier, float)
        if c.ndim != 2 or c.shape[1] != self.n:
            raise ShapeError(f"carrier: expected (n_blocks, {self.n}), got {c.shape}")
        req = np.asarray(channels, dtype=int) if isinstance(channels, np.ndarray) else self.indices(channels)
        idx = req
        if self._dyn is not None and self._dyn[0] not in req:
            idx = np.r_[req, self._dyn[0]]
        self._carrier = c
        self._car_idx = np.asarray(idx, dtype=int)
        d = self._disc
        psi, toep = d.rows(self._car_idx)
        self._car_psi = psi.reshape(-1, self.n_states)  # (n_live n, n_s)
        # kept row-major: a column-major copy runs ~1.5x faster per block but sums in another
        # order, and the controller's feedback amplifies that round-off to ~1e-11 (not identical)
        self._car_stack = np.vstack([self._car_psi, d.phin])
        self._car_toep = toep.reshape(-1, self.n)  # (n_live n, n)
        self._car_chunk = -1
        self._car_nsel = int(req.size)
        self._car_dyn = None if self._dyn is None else int(np.flatnonzero(self._car_idx == self._dyn[0])[0])
        self._car_E = [(j, float(self.ss.E[o])) for j, o in enumerate(self._car_idx) if self.ss.E[o]]
        r = self._rec
        self._car_rec = None
        if r is not None:  # the loop's outputs of recorded channels go straight into the history
            pos = {int(o): j for j, o in enumerate(self._car_idx)}
            r["live_pos"] = np.array([pos.get(int(i), -1) for i in r["idx"]], dtype=int)
            rows = np.flatnonzero(r["live_pos"] >= 0)
            if rows.size:
                r["yout"] = np.zeros((r["idx"].size, r["w"].size))
                self._car_rec = (rows, r["live_pos"][rows])

    def _carrier_chunk(self, b: int) -> None:
        ch = b // _CHUNK
        if ch == self._car_chunk:
            return
        assert self._carrier is not None
        blk = self._carrier[ch * _CHUNK : (ch + 1) * _CHUNK]
        self._car_y = (blk @ self._car_toep.T).reshape(blk.shape[0], self._car_idx.size, self.n)
        self._car_x = blk @ self._disc.w
        self._car_chunk = ch

    # --------------------------------------------------------------- stepping
    def advance(self, drive: Any, channels: Any = None, *, amplitude: float | None = None, block: int | None = None) -> np.ndarray:
        """Advance one block with the controller drive ``u`` (n,) and return the outputs.

        Parameters
        ----------
        drive : array_like (n,) or DriveBlock
            Drive samples (V); at most :attr:`n` samples (a shorter last block is fine).
        channels : labels or index array, optional
            Outputs to return (default all :attr:`labels`).
        amplitude, block : optional
            When the drive is ``amplitude * carrier[block]`` of :meth:`prepare_carrier`,
            the precomputed responses are used (same result, faster).

        Returns
        -------
        ndarray (n_channels, n)
        """
        if isinstance(drive, DriveBlock):
            amplitude, block, drive = drive.amplitude, drive.index, drive.samples
        u = np.asarray(drive, float)
        if u.ndim != 1 or not 1 <= u.size <= self.n:
            raise ShapeError(f"drive: expected a 1-D block of 1..{self.n} samples, got shape {u.shape}")
        if not np.all(np.isfinite(u)):
            raise PhysicsError("drive: contains NaN or inf")
        if channels is None:
            sel = np.arange(len(self.labels))
        elif isinstance(channels, np.ndarray) and channels.dtype.kind == "i":
            sel = channels
        else:
            sel = self.indices(channels)
        x0 = self.state
        m = u.size
        gain_used = 1.0
        fast = (
            amplitude is not None and block is not None and self._carrier is not None and m == self.n
            and block < self._carrier.shape[0]
            and (self._clip is None or abs(self.gain * amplitude) <= self._clip)
            and self._g_prev == 1.0
            and sel.size == self._car_nsel and np.array_equal(sel, self._car_idx[: sel.size])
        )
        if fast:
            assert amplitude is not None and block is not None
            yf = self.advance_carrier(block, amplitude)
            if yf is not None:
                return yf
        w = self.gain * u
        if self._clip is not None:
            w = np.clip(w, -self._clip, self._clip)
        calc, dyn_pos, rec_pos, nl_pos = self._plan(sel)
        w_raw = w
        ramp = np.minimum(1.0, np.arange(1, m + 1) / max(1.0, m * _RAMP_FRACTION)) if self._ramp else None

        def scaled(g: float) -> np.ndarray:  # the block's drive at limiter gain g (linear in g)
            if ramp is None:
                return w_raw * g
            return w_raw * (self._g_prev + (g - self._g_prev) * ramp)

        if ramp is not None and self._g_prev != 1.0:
            w = scaled(1.0)
        y_all = self._block_out(calc, x0, w)
        if dyn_pos is not None:
            lim = self._dyn[1]  # type: ignore[index]
            if float(np.abs(y_all[dyn_pos]).max()) > lim:
                free = self._block_out(calc[dyn_pos : dyn_pos + 1], x0, scaled(0.0))[0]
                gain_used = _feasible_gain(free, y_all[dyn_pos] - free, lim, skip_unreachable=ramp is not None)
                w = scaled(gain_used)
                y_all = self._block_out(calc, x0, w)
        if ramp is not None:
            self._g_prev = gain_used
        wm, phim = self._disc.state_sub(m)
        self.state = phim @ x0 + wm.T @ w
        b = self.k // self.n
        r = self._rec
        if r is not None and b < r["x0"].shape[0]:
            s = b * self.n
            r["x0"][b] = x0
            r["w"][s : s + m] = w
            r["u"][s : s + m] = u
            r["m"][b] = m
            r["gain"][b] = gain_used
            r["nb"] = b + 1
            if rec_pos is not None:
                r["y"][:, s : s + m] = y_all[rec_pos]
        self.k += m
        self._eprev = w[-2:].copy() if m >= 2 else np.array([self._eprev[-1], w[-1]])
        if self._nl:
            self._update_nonlinear(y_all, nl_pos, b)
        return y_all[: sel.size]

    def _plan(self, sel: np.ndarray) -> tuple[np.ndarray, int | None, np.ndarray | None, list[int | None]]:
        """Rows to compute for a block (``sel`` first, then the limiter's, the nonlinear
        modes' and -- nonlinear runs -- the recorded channels) and where each sits (cached).
        """
        key = sel.tobytes()
        plan = self._plans.get(key)
        if plan is not None:
            return plan
        rows = [int(i) for i in sel]
        extra = [self._dyn[0]] if self._dyn else []
        extra += [i for i in self._nl_chan if i is not None]
        if self._rec is not None and self._rec["y"] is not None:
            extra += [int(i) for i in self._rec["idx"]]
        for i in extra:
            if i not in rows:
                rows.append(i)
        calc = np.array(rows, dtype=int)
        pos = {c: j for j, c in enumerate(rows)}
        dyn_pos = None if self._dyn is None else pos[self._dyn[0]]
        rec_pos = None
        if self._rec is not None and self._rec["y"] is not None:
            rec_pos = np.array([pos[int(i)] for i in self._rec["idx"]], dtype=int)
        nl_pos = [None if c is None else pos[c] for c in self._nl_chan]
        plan = (calc, dyn_pos, rec_pos, nl_pos)
        self._plans[key] = plan
        return plan

    def advance_carrier(self, block: int, amplitude: float) -> np.ndarray | None:
        """Fast path of :meth:`advance` for the drive ``amplitude * carrier[block]``.

        Returns the channels given to :meth:`prepare_carrier` (n_live, n), or None (state
        unchanged) when the per-block limiter would act -- call :meth:`advance` then.
        """
        if self._g_prev != 1.0:  # the limiter gain is still ramping back (current mode)
            return None
        if block // _CHUNK != self._car_chunk:
            self._carrier_chunk(block)
        j = block - self._car_chunk * _CHUNK
        ga = self.gain * amplitude
        x0 = self.state
        car = self._carrier
        assert car is not None
        both = self._car_stack @ x0  # [Psi_live; Phi^n] x0 in one product
        nl_ = self._car_psi.shape[0]
        y = both[:nl_].reshape(-1, self.n)
        y += ga * self._car_y[j]
        if self._car_E:
            w = ga * car[block]
            dw = _backward_derivative(w, self._eprev, self.dt)
            for jj, ee in self._car_E:
                y[jj] += ee * dw
        if self._car_dyn is not None and np.abs(y[self._car_dyn]).max() > self._dyn[1]:  # type: ignore[index]
            return None
        self.state = both[nl_:] + ga * self._car_x[j]
        r = self._rec
        if r is not None:
            r["x0"][block] = x0
            r["amp"][block] = amplitude
            r["fast"][block] = True
            r["m"][block] = self.n
            r["nb"] = block + 1
            if self._car_rec is not None:  # recorded channels the loop computes: straight into the history
                s0 = block * self.n
                r["yout"][self._car_rec[0], s0 : s0 + self.n] = y[self._car_rec[1]]
        self.k += self.n
        self._eprev = ga * car[block, -2:]
        return y[: self._car_nsel]

    def _block_out(self, calc: np.ndarray, x0: np.ndarray, w: np.ndarray) -> np.ndarray:
        m = w.size
        psi, toep = self._disc.rows_sub(calc, m)
        y = (psi @ x0) + toep @ w  # (k, m)
        if self._deriv.size:
            dw = _backward_derivative(w, self._eprev, self.dt)
            for j, o in enumerate(calc):
                if self.ss.E[o]:
                    y[j] += self.ss.E[o] * dw
        return y

    # -------------------------------------------------------------- nonlinear
    def _update_nonlinear(self, y_all: np.ndarray, nl_pos: list[int | None], b: int) -> None:
        pl = self.plant
        n = pl.n_modes
        x = self.state
        new = []
        for nl, ch, pos, (f0, z0), (fc, _zc) in zip(self._nl, self._nl_chan, nl_pos, self._nl_base, self._nl_cur):
            if ch is None:
                wn = 2 * np.pi * fc
                amp = math.hypot(x[nl.mode], x[n + nl.mode] / wn)
            else:  # peak over the last period of the mode (a block may be shorter than a cycle)
                buf = self._nl_buf[ch]
                yb = np.abs(y_all[pos])
                m = yb.size
                if m >= buf.size:
                    buf[:] = yb[-buf.size :]
                else:
                    buf[:-m] = buf[m:]
                    buf[-m:] = yb
                per = min(buf.size, max(1, math.ceil(self.fs / fc)))
                amp = float(buf[-per:].max())
            new.append(nl.parameters(f0, z0, amp))
        if self._rec is not None and b < self._rec["nl"].shape[0]:
            self._rec["nl"][b] = np.array(self._nl_cur).reshape(len(self._nl), 2)
        # re-discretise when the resonant response would move by more than nl_rtol:
        # |df / f| / zeta (a shift within the half-power band) or |dzeta / zeta|
        moved = any(abs(fn / fc - 1) > self.nl_rtol * max(zc, 1e-6) or abs(zn - zc) > self.nl_rtol * max(zc, 1e-12)
                    for (fn, zn), (fc, zc) in zip(new, self._nl_cur))
        if not moved:
            return
        self._nl_cur = new
        gamma = pl.gamma.copy()
        damp = pl.damping.copy()
        for nl, (fn, zn) in zip(self._nl, new):
            wn = 2 * np.pi * fn
            gamma[nl.mode] = pl.mu[nl.mode] * wn * wn
            damp[nl.mode, nl.mode] = 2 * pl.mu[nl.mode] * zn * wn
        self._disc = _Discrete(coupled_state_space(pl, self.shaker, gamma, damp), self.dt, self.n)
        self.rediscretisations += 1

    # ------------------------------------------------------------ post-pass
    def history(self) -> tuple[tuple[Label, ...], np.ndarray, np.ndarray, np.ndarray]:
        """Recorded outputs after a run: ``(labels, y (n_out, n_t), u (n_t,), w (n_t,))``.

        For a linear rig the outputs are computed here from the stored block states and
        inputs (``y = Psi x0 + T w`` for all blocks as large matrix products), except the
        channels the fast loop already produced (stored as they came); for a nonlinear one
        they were stored during the run.  ``u`` is the controller drive, ``w`` the
        amplifier output after limits.  Decimated by the ``decimate`` given to
        :meth:`start_recording`.
        """
        r = self._rec
        if r is None:
            raise InputTypeError("history: call start_recording() before the run")
        if r.get("hist") is not None and r["hist"][0] == r["nb"]:
            return r["hist"][1]
        out = self._history(r)
        r["hist"] = (r["nb"], out)
        return out

    def _history(self, r: dict[str, Any]) -> tuple[tuple[Label, ...], np.ndarray, np.ndarray, np.ndarray]:
        n = self.n
        nb = r["nb"]
        nt = int(r["m"][:nb].sum())
        dec = r["dec"]
        idx = np.asarray(r["idx"], dtype=int)
        labels = tuple(self.labels[i] for i in idx)
        fast = r["fast"][:nb].copy()
        fastb = np.flatnonzero(fast)
        if fastb.size and self._carrier is not None:  # drive of the fast-path blocks: amplitude x carrier
            a = r["amp"][fastb]
            car = self._carrier[fastb]
            r["u"][: nb * n].reshape(-1, n)[fastb] = a[:, None] * car
            r["w"][: nb * n].reshape(-1, n)[fastb] = (self.gain * a)[:, None] * car
        keep = slice(0, nt, dec)
        u_out, w_out = r["u"][keep].copy(), r["w"][keep].copy()
        if r["y"] is not None:
            return labels, np.ascontiguousarray(r["y"][:, keep]), u_out, w_out
        d = self._disc
        w = r["w"]
        ns = self.n_states
        live_rows = np.flatnonzero(r["live_pos"] >= 0) if r.get("yout") is not None else np.zeros(0, dtype=int)
        y = r["yout"][:, :nt] if live_rows.size else np.empty((idx.size, nt))
        other = np.setdiff1d(np.arange(idx.size), live_rows)
        nfull = int(np.count_nonzero(r["m"][:nb] == n))
        # channels not produced by the loop: all full blocks by large products
        if other.size:
            oi = idx[other]
            psi_o, toep_o = d.rows(oi)
            psi = psi_o.reshape(-1, ns)
            toep = toep_o.reshape(-1, n)
            for s0 in range(0, nfull, _CHUNK):
                e0 = min(s0 + _CHUNK, nfull)
                blk = r["x0"][s0:e0] @ psi.T + w[s0 * n : e0 * n].reshape(e0 - s0, n) @ toep.T
                y[other, s0 * n : e0 * n] = blk.reshape(e0 - s0, oi.size, n).transpose(1, 0, 2).reshape(oi.size, -1)
        # channels of the loop: already in place for the fast blocks, recomputed for the others
        redo = np.flatnonzero(~fast[:nfull]) if live_rows.size else np.zeros(0, dtype=int)
        loop_blocks = [*redo.tolist(), *range(nfull, nb)]
        for b in loop_blocks:
            m = int(r["m"][b])
            rows = live_rows if b < nfull else np.arange(idx.size)
            oi = idx[rows]
            psi_m, toep_m = d.rows_sub(oi, m)
            y[rows, b * n : b * n + m] = psi_m @ r["x0"][b] + toep_m @ w[b * n : b * n + m]
        if self._deriv.size:  # the L di/dt term of the voltage (current mode), where not already in
            dw = _backward_derivative(w[:nt], np.zeros(2), self.dt)
            live_set = set(live_rows.tolist())
            for j, o in enumerate(idx):
                e_o = self.ss.E[o]
                if not e_o:
                    continue
                if j not in live_set:
                    y[j] += e_o * dw
                else:
                    for b in loop_blocks:
                        sl = slice(b * n, b * n + int(r["m"][b]))
                        y[j, sl] += e_o * dw[sl]
        return labels, (y if dec == 1 and y.shape[1] == nt else np.ascontiguousarray(y[:, keep])), u_out, w_out


#: current mode: the limiter gain ramps to its new value over this fraction of a block
_RAMP_FRACTION = 0.25


def _feasible_gain(free: np.ndarray, forced: np.ndarray, limit: float, *, skip_unreachable: bool = False) -> float:
    """Largest ``g`` in [0, 1] with ``|free + g forced| <= limit`` at every sample.

    A sample that no ``g`` in [0, 1] brings within the limit (the free response alone
    exceeds it) gives ``g = 0``; with ``skip_unreachable`` it does not constrain ``g``
    instead (current mode: the first samples of a block still carry the previous block's
    gain), and if the remaining samples conflict, ``g`` minimises the largest excess
    ``max_k |free_k + g forced_k|`` (convex in ``g``).
    """
    with np.errstate(divide="ignore", invalid="ignore"):
        a = (-limit - free) / forced
        b = (limit - free) / forced
    ok_still = np.abs(free) <= limit
    lo = np.where(forced > 0, a, np.where(forced < 0, b, np.where(ok_still, -np.inf, np.inf)))
    hi = np.where(forced > 0, b, np.where(forced < 0, a, np.where(ok_still, np.inf, -np.inf)))
    if not skip_unreachable:
        g_lo, g_hi = max(0.0, float(lo.max())), min(1.0, float(hi.min()))
        return g_hi if g_lo <= g_hi else 0.0
    sat = np.maximum(lo, 0.0) <= np.minimum(hi, 1.0)  # samples some g in [0, 1] can bring within the limit
    if not sat.any():
        return 0.0
    g_lo, g_hi = max(0.0, float(lo[sat].max())), min(1.0, float(hi[sat].min()))
    if g_lo <= g_hi:
        return g_hi
    res = scipy.optimize.minimize_scalar(lambda x: float(np.max(np.abs(free + x * forced))), bounds=(0.0, 1.0),
                                         method="bounded", options={"xatol": 1e-6})
    return float(res.x)


def _backward_derivative(w: np.ndarray, prev: np.ndarray, dt: float) -> np.ndarray:
    """Second-order backward difference ``(3 w[k] - 4 w[k-1] + w[k-2]) / (2 dt)``."""
    ext = np.r_[prev[-2:], w]
    return (3 * ext[2:] - 4 * ext[1:-1] + ext[:-2]) / (2 * dt)


# ---------------------------------------------------------------------------- result
@dataclasses.dataclass(frozen=True, eq=False, repr=False, kw_only=True)
class TimeResult(ResultMixin):
    """Outcome of :func:`simulate` (a frozen dataclass).

    Attributes
    ----------
    fs : float
        Sample rate of the simulation; the stored histories are decimated by ``decimate``.
    time : ndarray (n_t,)
    labels : tuple
        Recorded output labels; ``data`` (n_out, n_t) holds their time histories
        (accelerations m/s^2, loads N / N m, ``current`` A, ``voltage`` V, ``force`` N).
    drive : ndarray (n_t,)
        Controller output ``u`` (V).
    updates : dict of ndarray
        Per control update: ``time``, ``freq``, ``reference``, ``control`` (combined
        estimate), ``amplitude`` (n_u, n_channels) estimates of :attr:`channels`,
        ``phase``, ``drive`` (amplitude applied in that block), ``command`` (integrator),
        ``error_db`` (control - reference), ``correction_db``, ``rate_db_s`` (drive
        correction speed), ``notch_db``, ``limiting``, ``alarm``, ``valid``,
        ``limit_levels`` (n_u, n_limits), ``limiter_gain``.
    channels : tuple
        Labels the controller measured (control, limits, monitors).
    status : {"completed", "aborted"}
    metrics : dict
        ``max_overshoot_db``, ``max_undershoot_db`` (outside notches), ``rms_error_db``,
        ``max_abs_error_db``, ``max_rate_db_s``, ``max_limit_db`` (largest limit-channel
        excess over its level), ``max_notch_db``, ``alarm_time`` (s), ``aborted``,
        ``abort_time``, ``abort_freq``, ``final_freq``, ``realtime_ratio``.  The control
        metrics count the valid updates after the ``grace`` time and before an abort.
    """

    fs: float
    decimate: int
    time: np.ndarray
    labels: tuple[Label, ...]
    data: np.ndarray
    drive: np.ndarray
    amplifier_output: np.ndarray
    updates: dict[str, np.ndarray]
    channels: tuple[Label, ...]
    control: tuple[Label, ...]
    limit_channels: tuple[Label, ...]
    status: str
    abort_reason: str = ""
    nonlinear: np.ndarray | None = None
    settings: dict[str, Any] = dataclasses.field(default_factory=dict)
    elapsed: float = math.nan
    grace: float = 0.0
    abort_time: float = math.nan
    abort_freq: float = math.nan
    metrics: dict[str, float] = dataclasses.field(init=False)

    def __post_init__(self) -> None:
        put = object.__setattr__  # frozen: normalised once, here
        for name in ("labels", "channels", "control", "limit_channels"):
            put(self, name, tuple(getattr(self, name)))
        put(self, "settings", dict(self.settings))
        put(self, "elapsed", float(self.elapsed))
        put(self, "grace", float(self.grace))
        put(self, "metrics", self._metrics(self.abort_time, self.abort_freq))

    # ------------------------------------------------------------- access
    @property
    def aborted(self) -> bool:
        return self.status == "aborted"

    @property
    def duration(self) -> float:
        """Simulated test time (s)."""
        return float(self.updates["time"][-1]) if self.updates["time"].size else 0.0

    def __getitem__(self, label: Any) -> np.ndarray:
        """Time history of a recorded output (or ``"drive"``)."""
        if isinstance(label, str) and label == "drive":
            return self.drive
        return self.data[find_label(self.labels, label, "label", "the result")]

    def estimate(self, label: Any) -> np.ndarray:
        """Per-update amplitude estimate of a measured channel (n_u,)."""
        return self.updates["amplitude"][:, find_label(self.channels, label, "label", "the controller's channels")]

    def _metrics(self, abort_time: float, abort_freq: float) -> dict[str, float]:
        u = self.updates
        ok = u["valid"] & (u["time"] > self.grace) & np.isfinite(u["error_db"])
        if self.aborted and np.isfinite(abort_time):  # not the shut-down ramp
            ok &= u["time"] <= abort_time + 1e-12
        err = u["error_db"][ok]
        notched = u["notch_db"][ok] < 0
        free = err[~notched]
        dt = np.diff(u["time"][:2])[0] if u["time"].size > 1 else 1.0
        lim = np.empty(0)
        if u["limit_levels"].shape[1] and ok.any():
            la = np.array([u["amplitude"][ok, self.channels.index(c)] for c in self.limit_channels]).T
            lim = 20 * np.log10(np.maximum(la, 1e-300) / u["limit_levels"][ok])
        nan = math.nan
        return {
            "max_overshoot_db": float(err.max()) if err.size else nan,
            "max_undershoot_db": float((-free).max()) if free.size else nan,
            "rms_error_db": float(np.sqrt(np.mean(free**2))) if free.size else nan,
            "max_abs_error_db": float(np.abs(free).max()) if free.size else nan,
            "max_rate_db_s": float(np.abs(u["rate_db_s"]).max()) if u["rate_db_s"].size else nan,
            "max_limit_db": float(lim.max()) if lim.size else nan,
            "max_notch_db": float(-u["notch_db"].min()) if u["notch_db"].size else 0.0,
            "alarm_time": float(np.count_nonzero(u["alarm"]) * dt),
            "aborted": float(self.aborted),
            "abort_time": float(abort_time),
            "abort_freq": float(abort_freq),
            "final_freq": float(u["freq"][-1]) if u["freq"].size else nan,
            "realtime_ratio": self.duration / self.elapsed if self.elapsed > 0 else nan,
        }

    def __repr__(self) -> str:
        m = self.metrics
        ab = f", ABORTED at {m['abort_freq']:.4g} Hz ({self.abort_reason})" if self.aborted else ""
        return (
            f"TimeResult({self.duration:.4g} s at {self.fs:g} Hz, {len(self.labels)} outputs, "
            f"{self.updates['time'].size} updates, control error {m['max_overshoot_db']:+.2f}.."
            f"{-m['max_undershoot_db']:+.2f} dB, max rate {m['max_rate_db_s']:.3g} dB/s, "
            f"{m['realtime_ratio']:.3g}x real time{ab})"
        )

    # --------------------------------------------------------------- plots
    def plot(self, channels: Sequence[Any] | None = None, *, ax: Any = None) -> PlotResult:
        """Achieved control profile, limit channels, drive and correction rate against frequency,
        and the coil current / drive time histories, as a :class:`~dynmass.PlotResult`.

        One figure ``"closed_loop"`` of four axes ``"closed_loop/profile"``, ``".../error"``,
        ``".../drive"`` (its twin ``".../rate"``) and ``".../time"``; ``ax``: four existing
        axes (row by row) to draw into instead.
        """
        u = self.updates
        f = u["freq"]
        ok = u["valid"]
        new = ax is None
        fig, panel = new_axes(ax, 4, nrows=2, ncols=2, figsize=(12, 8))
        ax = np.array(panel, dtype=object).reshape(2, 2)
        a = ax[0, 0]
        a.loglog(f, u["reference"], "k--", lw=1, label="reference")
        a.loglog(f[ok], u["control"][ok], label="control")
        for c in (channels or ()):
            a.loglog(f[ok], self.estimate(c)[ok], lw=0.8, label=channel_name(c))
        a.set_ylabel("amplitude")
        a.set_title("achieved profile")
        a.legend(fontsize="small")
        a.grid(True, which="both", alpha=0.3)
        a = ax[0, 1]
        a.semilogx(f[ok], u["error_db"][ok], label="control - reference")
        for k, c in enumerate(self.limit_channels):
            lev = u["limit_levels"][:, k]
            a.semilogx(f[ok], 20 * np.log10(np.maximum(self.estimate(c)[ok], 1e-300) / lev[ok]), lw=0.8,
                       label=f"{channel_name(c)} - limit")
        a.axhline(0, color="k", lw=0.5)
        a.set_ylabel("dB")
        a.set_title("control error and limit channels")
        a.legend(fontsize="small")
        a.grid(True, which="both", alpha=0.3)
        a = ax[1, 0]
        with np.errstate(divide="ignore"):
            a.semilogx(f, np.where(u["drive"] > 0, 20 * np.log10(np.where(u["drive"] > 0, u["drive"], 1.0)), np.nan),
                       label="drive [dBV]")
        a2 = a.twinx()
        a2.semilogx(f, u["rate_db_s"], color="C1", lw=0.8, label="correction rate [dB/s]")
        a.set_xlabel("frequency [Hz]")
        a.set_ylabel("drive amplitude [dB re 1 V]")
        a2.set_ylabel("correction rate [dB/s]")
        a.set_title("drive and rate of change of the correction")
        a.grid(True, which="both", alpha=0.3)
        a = ax[1, 1]
        if "current" in self.labels:
            a.plot(self.time, self["current"], lw=0.5, label="coil current [A]")
            a.set_ylabel("A")
        else:
            a.plot(self.time, self.drive, lw=0.5, label="drive [V]")
        a.set_xlabel("time [s]")
        a.set_title("time history" + (f" -- ABORTED: {self.abort_reason}" if self.aborted else ""), fontsize="small")
        a.legend(fontsize="small")
        a.grid(True, alpha=0.3)
        if new:
            fig.tight_layout()
        names = ("profile", "error", "drive", "time")
        return PlotResult.of({"closed_loop": fig}, {**{f"closed_loop/{n}": p for n, p in zip(names, panel)},
                                                    "closed_loop/rate": a2})

    # --------------------------------------------------------------- export
    def to_xarray(self) -> xarray.Dataset:
        """As an :class:`xarray.Dataset` (dims ``time``, ``output``, ``update``, ``channel``, ``limit``)."""
        import xarray as xr

        u = self.updates
        names = [channel_name(x) for x in self.labels]
        chans = [channel_name(x) for x in self.channels]
        lims = [channel_name(x) for x in self.limit_channels]
        ds = xr.Dataset(
            {
                "response": (("output", "time"), self.data),
                "drive": (("time",), self.drive, {"units": "V"}),
                "amplifier_output": (("time",), self.amplifier_output),
                **{k: (("update",), np.asarray(u[k], float if u[k].dtype != bool else np.int8))
                   for k in ("freq", "reference", "control", "drive", "command", "correction_db", "rate_db_s",
                             "error_db", "notch_db", "limiting", "alarm", "valid", "limiter_gain")
                   if k != "drive"},
                "update_drive": (("update",), u["drive"], {"units": "V"}),
                "estimate": (("update", "channel"), u["amplitude"]),
                "estimate_phase": (("update", "channel"), u["phase"]),
                "limit_level": (("update", "limit"), u["limit_levels"]),
            },
            coords={"time": ("time", self.time, {"units": "s"}), "output": names,
                    "update_time": ("update", u["time"]), "channel": chans, "limit": lims},
            attrs={"fs": self.fs, "decimate": self.decimate, "status": self.status, "abort_reason": self.abort_reason,
                   "control": ",".join(channel_name(c) for c in self.control),
                   **{f"metric_{k}": float(v) for k, v in self.metrics.items()},
                   **{f"setting_{k}": v for k, v in self.settings.items() if isinstance(v, int | float | str)}},
        )
        if self.nonlinear is not None:
            ds["nonlinear_freq"] = (("update", "nonlinear_mode"), self.nonlinear[:, :, 0])
            ds["nonlinear_zeta"] = (("update", "nonlinear_mode"), self.nonlinear[:, :, 1])
        return ds


# ------------------------------------------------------------------------ simulate
def simulate(
    plant: Plant,
    shaker: Shaker | None,
    controller: SineController,
    fs: float,
    duration: float | None = None,
    progress: bool = True,
    *,
    record: Any = None,
    decimate: int = 1,
    nl_rtol: float = 0.02,
    engine: str = "auto",
) -> TimeResult:
    """Run the closed loop: controller -> amplifier -> coil -> structure -> accelerometers -> controller.

    Parameters
    ----------
    plant : Plant
    shaker : Shaker or None
        Electrics (``None``: the controller drives the force directly, in N).
    controller : SineController
        Its ``channels`` must be outputs of the plant / electrics.
    fs : float
        Sample rate (Hz).
    duration : float, optional
        Simulated time (default: the sweep time).
    progress : bool
        Show a rich progress bar.
    record : labels or "all", optional
        Outputs to keep as time histories (default: the controller's channels, the
        electrical channels, coil velocity and stroke).
    decimate : int
        Keep every ``decimate``-th sample of the histories.
    nl_rtol : float
        See :class:`Rig`.
    engine : {"auto", "numba", "numpy"}
        ``"numba"``: the compiled block loop of the ``fast`` extra (``pip install
        dynmass[fast]``) for a linear rig with the synchronous tracking estimator and the
        average / max / min / weighted strategies, several times faster; the same
        arithmetic as the numpy path, results equal to round-off (1e-12).  ``"auto"`` (the
        default) takes it when numba is installed and the set-up allows it, else numpy.

    Returns
    -------
    TimeResult

    Notes
    -----
    Exact between control updates (see the module notes).  When the controller has no
    ``drive0``, the initial drive comes from a pre-test on the rig's frequency response
    at the start frequency (what a controller's self-check does).

    Examples
    --------
    >>> import dynmass as dm
    >>> from dynmass import timedomain as td
    >>> from dynmass.examples.setups import example_plant, example_shaker
    >>> plant, shaker = example_plant(n_modes=12), example_shaker()
    >>> ctrl = td.SineController(td.SineSweep(20.0, 22.0, 4.0), 9.81, ["C1", "C2", "C3", "C4"])
    >>> res = td.simulate(plant, shaker, ctrl, fs=2000.0, progress=False, record=["C1", "current"])
    >>> res.status, abs(res.metrics["max_abs_error_db"]) < 0.5
    ('completed', True)
    """
    if not isinstance(controller, SineController):
        raise InputTypeError(f"controller: expected a dm.timedomain.SineController, got {type(controller).__name__}")
    if engine not in ("auto", "numba", "numpy"):
        raise InputTypeError(f"engine: expected 'auto', 'numba' or 'numpy', got {engine!r}")
    if engine == "numba" and not _kernel.available():
        raise InputTypeError("engine: 'numba' needs the numba package (pip install dynmass[fast]); "
                             "use engine='numpy' or 'auto'")
    with single_blas_thread():
        return _simulate(plant, shaker, controller, fs, duration, progress, record, decimate, nl_rtol, engine)


def _run_loop(rig: Rig, controller: SineController, drive: DriveBlock | None, live: np.ndarray, kern: Any,
              progress: bool) -> None:
    """The block loop of :func:`simulate`: the compiled loop where it applies (``kern``), else per
    block the rig's carrier fast path or its general step, and the controller's step."""
    nb, n, fast = controller._nb, rig.n, rig.linear
    clip = math.inf if rig._clip is None else rig._clip / rig.gain
    bar = None
    if progress:
        from rich.progress import BarColumn, Progress, TextColumn, TimeRemainingColumn

        bar = Progress(TextColumn("closed loop"), BarColumn(), TextColumn("{task.fields[freq]:>8.2f} Hz"),
                       TimeRemainingColumn(), transient=True)
        bar.start()
        task = bar.add_task("sim", total=nb, freq=controller.sweep.f_start)
    every = max(1, nb // 200)
    retry, backoff = 0, 1  # after an exit without progress (limiter, clipping): the Python path for a while
    try:
        while drive is not None:
            if (kern is not None and drive.index >= retry and drive.amplitude is not None and drive.index < nb - 1
                    and controller.status == "running" and rig._g_prev == 1.0 and abs(drive.amplitude) <= clip):
                b_in = drive.index
                drive, slow = _kernel.run_blocks(rig, controller, drive, kern)
                if bar is not None and drive is not None:
                    bar.update(task, completed=drive.index, freq=drive.freq)
                if drive is None or not slow:
                    continue
                backoff = 1 if drive.index > b_in else min(2 * backoff, 64)
                retry = drive.index + backoff
            y = None
            a = drive.amplitude
            if fast and a is not None and drive.samples.size == n and abs(a) <= clip and drive.index < nb - 1:
                y = rig.advance_carrier(drive.index, a)
            if y is None:
                y = rig.advance(drive.samples, live)
            if bar is not None and drive.index % every == 0:
                bar.update(task, completed=drive.index, freq=drive.freq)
            drive = controller.step(y)
    finally:
        if bar is not None:
            bar.stop()


def _simulate(plant: Plant, shaker: Shaker | None, controller: SineController, fs: float, duration: float | None,
              progress: bool, record: Any, decimate: int, nl_rtol: float, engine: str = "numpy") -> TimeResult:
    import time as _time

    t_start = _time.perf_counter()
    rig = Rig(plant, shaker, fs, controller.block_length(fs), nl_rtol)
    live = rig.indices(list(controller.channels), "controller.channels")
    gain = None
    if controller.drive0 is None:
        h = rig.frequency_response([controller.sweep.f_start], list(controller.control))[0]
        gain = float(controller.combine(np.abs(h), np.angle(h)))
        if not gain > 0:
            raise PhysicsError("controller: the control channels do not respond to the drive at the start frequency")
    drive: DriveBlock | None = controller.start(rig.fs, gain=gain, duration=duration)
    nb = controller._nb
    if isinstance(record, str) and record == "all":
        record = None
    elif record is None:
        record = list(controller.channels)
        record += [c for c in ("current", "voltage", "force", "coil_velocity", "stroke") if c in rig.labels and c not in record]
    rig.start_recording(nb, record, decimate)
    fast = rig.linear
    if fast:
        rig.prepare_carrier(controller.carrier(), live)
    kern = _kernel._kernel() if fast and engine != "numpy" and _kernel.supports(rig, controller) else None
    if engine == "numba" and kern is None:
        raise InputTypeError("engine: 'numba' runs a linear plant with the synchronous tracking estimator and the "
                             "average / max / min / weighted strategies only; use engine='numpy' or 'auto'")
    _run_loop(rig, controller, drive, live, kern, progress)
    labels, data, u, w = rig.history()
    elapsed = _time.perf_counter() - t_start
    nu = controller.n_updates
    recs = {k: (v[:nu] if isinstance(v, np.ndarray) and v.shape[:1] == (nb,) else v) for k, v in controller.records.items()}
    recs["rate_db_s"] = recs["correction_db"] * fs / controller.block_length(fs)  # per actual block
    assert rig._rec is not None
    recs["limiter_gain"] = rig._rec["gain"][:nu].copy()
    nl = rig._rec["nl"][:nu].copy() if plant.nonlinear else None
    t = np.arange(data.shape[1]) * decimate / rig.fs
    sw = controller.sweep
    settings = {
        "fs": rig.fs, "update": controller.update, "delay": controller.delay, "compression": controller.compression,
        "max_rate": -1.0 if controller.max_rate is None else controller.max_rate, "estimator": controller.estimator_kind,
        "strategy": controller.strategy, "f_start": sw.f_start, "f_end": sw.f_end,
        "rate": getattr(sw, "rate", 0.0), "n_modes": plant.n_modes,
        "amplifier": "none" if shaker is None else shaker.amplifier.mode,
        "rediscretisations": rig.rediscretisations,
    }
    return TimeResult(
        fs=rig.fs, decimate=decimate, time=t, labels=labels, data=data, drive=u, amplifier_output=w, updates=recs,
        channels=controller.channels, control=controller.control,
        limit_channels=tuple(lim.channel for lim in controller.limits), status=controller.status,
        abort_reason=controller.abort_reason, abort_time=controller.abort_time, abort_freq=controller.abort_freq,
        nonlinear=nl, settings=settings, elapsed=elapsed, grace=controller.grace,
    )


#: ``example_setup`` moved to the examples layer (:mod:`dynmass.examples.setups`): found there, with a warning
__getattr__ = moved_names(__name__, {"example_setup": "dynmass.examples.setups"})
