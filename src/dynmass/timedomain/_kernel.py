"""Compiled closed loop: many control blocks of plant + tracking estimator + compression in one call.

The optional ``fast`` extra (numba).  :func:`run_blocks` advances a linear
:class:`~dynmass.timedomain.Rig` on its precomputed carrier responses and a
:class:`~dynmass.timedomain.SineController` with the synchronous tracking estimator,
block after block, with the arithmetic of :meth:`Rig.advance_carrier` and
:meth:`SineController.step` in the same order::

    [y; x1] = [Psi; Phi^n] x0 + g a [Y_car[b]; X_car[b]]        (the rig, one GEMV)
    S[k]    = S[-1] + sum_{m<=k} y[m] e^(-i theta_m)            (running demodulated sums)
    A       = |2i (S_end - S(k1 - 1 - W)) / W|                  (one-cycle tracking average)
    e       = min(20 log10(ref / combine(A_control)), limit margins),  a <- a 10^(c e / 20)

It leaves the loop (returning to the Python path, which handles that block exactly as
before) at everything rarer: a clipped or limited block, the amplifier limiter, a
non-finite sample, the end of a chunk of carrier responses, the last block, and an abort
(finished by the controller's own check).  Results agree with the numpy path to round-off
(the transcendental functions of numpy's SIMD loops may differ from libm in the last bit).
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING, Any

import numpy as np

# compiled with error_model="numpy" (see _lazyjit: a change of the jit flags must touch this file,
# numba's on-disk cache is keyed on it)
from .._lazyjit import LazyJit

if TYPE_CHECKING:  # pragma: no cover
    from .controller import DriveBlock, SineController
    from .simulate import Rig

__all__ = ["available", "run_blocks", "supports"]

#: exit codes of the block loop
CONTINUE, SLOW, ABORT = 0, 1, 2
#: control strategies the compiled loop knows (their numpy forms are in SineController.step / combine)
_STRATEGY_CODE = {"average": 0, "max": 1, "min": 2, "weighted": 3}

#: the compiled :func:`_blocks` and its callees (numba, on first use), or None
_JIT = LazyJit(globals(), "_blocks", ("_rig_block", "_estimate_block", "_combine", "_control_block"))


def available() -> bool:
    """True when numba is installed (the ``fast`` extra); compiles the loop on first use."""
    return _JIT.available()


def _kernel() -> Any:
    return _JIT()


def supports(rig: Rig, ctrl: SineController) -> bool:
    """Whether the compiled loop can run this rig and controller (else the numpy path)."""
    est = ctrl.estimator
    return (rig.linear and est.kind == "tracking" and est.bandwidth is None
            and (len(ctrl.control) == 1 or ctrl.strategy in _STRATEGY_CODE) and len(ctrl.control) <= 128)


def _rig_block(b, j, ga, n, stack, car_y, car_x, car, e_rows, e_vals, dt, dyn_pos, dyn_lim, nsel, state, eprev,
               x0, y):
    """:meth:`Rig.advance_carrier` for block ``b`` (chunk row ``j``, drive ``ga`` carrier) into ``y``.

    ``[y; x1] = [Psi_live; Phi^n] x0 + ga [Y_car[j]; X_car[j]]`` (plus ``E dw/dt``).  Returns
    the new state, or an empty array when the limiter would act or a sample is not finite
    (nothing changed: the block goes to the Python path).
    """
    nlive = car_y.shape[1]
    x0[:] = state
    both = stack @ x0
    for i in range(nlive):
        for k in range(n):
            y[i, k] = both[i * n + k] + ga * car_y[j, i, k]
    if e_rows.size:
        ext = np.empty(n + 2)
        ext[0] = eprev[0]
        ext[1] = eprev[1]
        for k in range(n):
            ext[k + 2] = ga * car[b, k]
        for q in range(e_rows.size):
            for k in range(n):
                y[e_rows[q], k] += e_vals[q] * ((3 * ext[k + 2] - 4 * ext[k + 1] + ext[k]) / (2 * dt))
    if dyn_pos >= 0:
        mx = 0.0
        for k in range(n):
            mx = max(mx, abs(y[dyn_pos, k]))
        if mx > dyn_lim:
            return np.empty(0)
    for i in range(nsel):
        for k in range(n):
            if not math.isfinite(y[i, k]):
                return np.empty(0)
    off = nlive * n
    x1 = np.empty(state.size)
    for i in range(state.size):
        x1[i] = both[off + i] + ga * car_x[j, i]
    return x1


def _estimate_block(y, b, s0, n, emi, buf, ctot, isc, fs, cycles, wmax, f, amp, r_amp, r_phase):
    """:meth:`AmplitudeEstimator.update` (tracking, synchronous average) of block ``b``; returns ``valid``.

    ``S[k] = S_prev + sum_{m<=k} y[m] e^(-i theta_m)`` into the ring ``buf``; amplitude and
    phase of ``c = 2i (S_end - S(k1 - 1 - W)) / W`` (``S`` interpolated at the window start).
    """
    h = buf.shape[1]
    k0 = isc[0]
    k1 = k0 + n
    isc[0] = k1
    for i in range(buf.shape[0]):
        cr = 0.0
        ci = 0.0
        p0 = k0 % h
        for k in range(n):
            e = emi[s0 + k]
            cr += y[i, k] * e.real
            ci += y[i, k] * e.imag
            pos = p0 + k
            if pos >= h:
                pos -= h
            buf[i, pos] = complex(cr + ctot[i].real, ci + ctot[i].imag)
        ctot[i] = buf[i, (k1 - 1) % h]
    wr = min(cycles * fs / f, float(wmax))
    valid = k1 >= wr
    wr = min(wr, float(k1))
    start = k1 - 1 - wr
    i0 = math.floor(start)
    fr = start - i0
    scl = 1.0 / wr  # numpy's complex / real: times the reciprocal
    for i in range(buf.shape[0]):
        c0 = buf[i, i0 % h] if i0 >= 0 else 0j
        if fr == 0:
            old_r, old_i = c0.real, c0.imag
        else:
            c1 = buf[i, (i0 + 1) % h] if i0 + 1 >= 0 else 0j
            old_r = (1 - fr) * c0.real + fr * c1.real
            old_i = (1 - fr) * c0.imag + fr * c1.imag
        mr = (ctot[i].real - old_r) * scl
        mi = (ctot[i].imag - old_i) * scl
        c_re = -2 * mi  # c = 2i mean
        c_im = 2 * mr
        amp[i] = math.hypot(c_re, c_im)  # libm, as np.hypot in AmplitudeEstimator.update
        r_amp[b, i] = amp[i]
        r_phase[b, i] = math.atan2(c_im, c_re)
    return valid


def _combine(amp, ctrl_idx, strategy, weights, part):
    """The control value of :meth:`SineController.step` (``amp[idx].sum()`` in numpy's pairwise order)."""
    m = ctrl_idx.size
    if m == 1:
        return amp[ctrl_idx[0]]
    if strategy == 0:
        if m < 8:
            tot = 0.0
            for q in range(m):
                tot += amp[ctrl_idx[q]]
        else:
            for q in range(8):
                part[q] = amp[ctrl_idx[q]]
            q = 8
            while q + 8 <= m:
                for jj in range(8):
                    part[jj] += amp[ctrl_idx[q + jj]]
                q += 8
            tot = (part[0] + part[1] + (part[2] + part[3])) + (part[4] + part[5] + (part[6] + part[7]))
            while q < m:
                tot += amp[ctrl_idx[q]]
                q += 1
        return tot / m
    sel = np.empty(m)
    for q in range(m):
        sel[q] = amp[ctrl_idx[q]]
    if strategy == 1:
        return sel.max()
    if strategy == 2:
        return sel.min()
    return np.dot(sel, weights)


def _control_block(b, ctrl, valid, n, amp, refb, tblock, limb, lim_idx, notch, lim_alarm, lim_abort, cfg, fsc, lim_dev,
                   r_error, r_notch, r_limiting, r_corr, r_command, r_alarm):
    """:meth:`SineController.step` after the estimate: notching, the integral update, alarm / abort.

    ``e = min(20 log10(ref / ctrl), -margin_k)``, ``a <- a 10^(d / 20)`` with ``d = c e`` limited
    to the rate and to +-20 dB.  Returns True when the run must abort at this block.
    """
    compression, max_rate, max_drive, alarm_db, abort_db, grace, fs = cfg
    ref = refb[b]
    e_c = 20 * math.log10(ref / max(ctrl, 1e-300))
    r_error[b] = -e_c
    err = e_c
    nlim = lim_idx.size
    if nlim:
        best = math.inf
        kbest = 0
        for q in range(nlim):
            lim_dev[q] = 20 * math.log10(max(amp[lim_idx[q]], 1e-300) / limb[q, b])
            el = -lim_dev[q] if notch[q] else math.inf
            if el < best:
                best = el
                kbest = q
        if best < err:
            r_notch[b] = best - err
            r_limiting[b] = kbest
            err = best
    delta = 0.0
    abort = False
    if valid:
        delta = compression * err
        if max_rate == max_rate:
            lim = max_rate * n / fs
            delta = min(max(delta, -lim), lim)
        delta = min(max(delta, -20.0), 20.0)
        fsc[0] *= 10 ** (delta / 20)
        if fsc[0] > max_drive:
            delta -= 20 * math.log10(fsc[0] / max_drive)
            fsc[0] = max_drive
        if tblock[b] > grace:
            dev = 20 * math.log10(max(ctrl, 1e-300) / ref)
            notched = r_notch[b] < 0
            alarm = dev > alarm_db or (dev < -alarm_db and not notched)
            abort = dev > abort_db or (dev < -abort_db and not notched)
            for q in range(nlim):
                alarm = alarm or lim_dev[q] > lim_alarm[q]
                abort = abort or lim_dev[q] > lim_abort[q]
            r_alarm[b] = alarm
    r_corr[b] = delta
    r_command[b] = fsc[0]
    return abort


def _blocks(b, b_stop, chunk0, n, nsel, gain, clip, rig_in, rig_rec, est_in, ctl_in, cfg, queue, fsc, isc, recs):
    """Blocks ``b .. b_stop - 1`` of the closed loop; returns ``(next block, exit code)``.

    ``fsc = [integrator a, applied a]``, ``isc = [samples seen, queue head, rig sample k]``
    (updated in place, as are the rig state, the ring and the records).
    """
    stack, car_y, car_x, car, e_rows, e_vals, dt, dyn_pos, dyn_lim, state, eprev = rig_in
    rec_x0, rec_amp, rec_fast, rec_m, yout, yout_dst, yout_src = rig_rec
    emi, buf, ctot, fs, cycles, wmax, fblock = est_in
    refb, tblock, limb, lim_idx, notch, lim_alarm, lim_abort, ctrl_idx, strategy, weights = ctl_in
    r_amp, r_phase, r_valid, r_drive, r_control, r_error, r_notch, r_limiting, r_corr, r_command, r_alarm = recs
    y = np.empty((car_y.shape[1], n))
    x0 = np.empty(state.size)
    amp = np.empty(buf.shape[0])
    lim_dev = np.empty(lim_idx.size)
    part = np.empty(8)
    while b < b_stop:
        a = fsc[1]
        if not abs(a) <= clip:
            return b, SLOW
        ga = gain * a
        x1 = _rig_block(b, b - chunk0, ga, n, stack, car_y, car_x, car, e_rows, e_vals, dt, dyn_pos, dyn_lim, nsel,
                        state, eprev, x0, y)
        if x1.size == 0:
            return b, SLOW
        state[:] = x1
        rec_x0[b] = x0
        rec_amp[b] = a
        rec_fast[b] = True
        rec_m[b] = n
        s0 = b * n
        for q in range(yout_dst.size):
            yout[yout_dst[q], s0 : s0 + n] = y[yout_src[q]]
        isc[2] += n
        eprev[0] = ga * car[b, n - 2]
        eprev[1] = ga * car[b, n - 1]
        valid = _estimate_block(y, b, s0, n, emi, buf, ctot, isc, fs, cycles, wmax, fblock[b], amp, r_amp, r_phase)
        r_valid[b] = valid
        r_drive[b] = a
        ctrl = _combine(amp, ctrl_idx, strategy, weights, part)
        r_control[b] = ctrl
        if _control_block(b, ctrl, valid, n, amp, refb, tblock, limb, lim_idx, notch, lim_alarm, lim_abort, cfg, fsc,
                          lim_dev, r_error, r_notch, r_limiting, r_corr, r_command, r_alarm):
            return b, ABORT
        if queue.size:  # SineController._next: the drive of the next block (n_updates is the caller's)
            qh = isc[1]
            fsc[1] = queue[qh]
            queue[qh] = fsc[0]
            isc[1] = (qh + 1) % queue.size
        else:
            fsc[1] = fsc[0]
        b += 1
    return b, CONTINUE


def _opt(v: float | None) -> float:
    return math.nan if v is None else float(v)


def run_blocks(rig: Rig, ctrl: SineController, drive: DriveBlock, kernel: Any) -> tuple[DriveBlock | None, bool]:
    """Advance from ``drive`` (block ``b``, amplitude ``a``) to the end of the carrier chunk.

    Returns the next drive block and whether it needs the Python path (the rig's
    :meth:`~Rig.advance` and :meth:`~SineController.step`) before the loop may resume.
    """
    from .simulate import _CHUNK

    b = drive.index
    rig._carrier_chunk(b)
    chunk0 = rig._car_chunk * _CHUNK
    b_stop = min(chunk0 + _CHUNK, ctrl._nb - 1)
    r = rig._rec
    assert r is not None and drive.amplitude is not None
    est = ctrl.estimator
    car_rec = rig._car_rec
    dst, src = (np.zeros(0, np.int64), np.zeros(0, np.int64)) if car_rec is None else car_rec
    yout = r["yout"] if r["yout"] is not None else np.zeros((1, 1))
    e_rows = np.array([j for j, _ in rig._car_E], dtype=np.int64)
    e_vals = np.array([e for _, e in rig._car_E], dtype=float)
    dyn_pos, dyn_lim = (-1, math.inf) if rig._car_dyn is None else (rig._car_dyn, float(rig._dyn[1]))  # type: ignore[index]
    lims = ctrl.limits
    lim_alarm = np.array([_opt(lim.alarm_db if lim.alarm_db is not None else ctrl.alarm_db) for lim in lims])
    lim_abort = np.array([_opt(lim.abort_db if lim.abort_db is not None else ctrl.abort_db) for lim in lims])
    queue = np.array(ctrl._queue, dtype=float)
    fsc = np.array([ctrl._a, drive.amplitude])
    ctot = np.ascontiguousarray(est._ctot)
    isc = np.array([est._seen, 0, rig.k], dtype=np.int64)
    rec = ctrl.records
    assert ctrl._emi is not None
    clip = math.inf if rig._clip is None else rig._clip / rig.gain
    max_drive = math.inf if ctrl.max_drive is None else float(ctrl.max_drive)
    weights = np.zeros(1) if ctrl.weights is None else ctrl.weights
    rig_in = (rig._car_stack, rig._car_y, rig._car_x, rig._carrier, e_rows, e_vals, float(rig.dt), int(dyn_pos), dyn_lim,
              rig.state, rig._eprev)
    rig_rec = (r["x0"], r["amp"], r["fast"], r["m"], yout, np.asarray(dst, np.int64), np.asarray(src, np.int64))
    est_in = (ctrl._emi, est._buf, ctot, float(est._fs), float(est.cycles), int(est._wmax), ctrl._fblock)
    ctl_in = (ctrl._refb, ctrl._tblock, ctrl._limb, ctrl._lim_idx.astype(np.int64), ctrl._notch, lim_alarm, lim_abort,
              ctrl._ctrl_idx.astype(np.int64), _STRATEGY_CODE.get(ctrl.strategy, 0), weights)
    cfg = (float(ctrl.compression), _opt(ctrl.max_rate), max_drive, _opt(ctrl.alarm_db), _opt(ctrl.abort_db),
           float(ctrl.grace), float(ctrl.fs))
    recs = tuple(rec[k] for k in ("amplitude", "phase", "valid", "drive", "control", "error_db", "notch_db", "limiting",
                                  "correction_db", "command", "alarm"))
    b_end, code = kernel(b, b_stop, chunk0, rig.n, rig._car_nsel, float(rig.gain), clip, rig_in, rig_rec, est_in, ctl_in,
                         cfg, queue, fsc, isc, recs)
    b_end = int(b_end)
    # back into the Python objects: estimator, controller, rig
    est._seen = int(isc[0])
    est._ctot = ctot
    rig.k = int(isc[2])
    ctrl._a = float(fsc[0])
    qh = int(isc[1])
    ctrl._queue.clear()
    ctrl._queue.extend(np.roll(queue, -qh).tolist())
    done = b_end if code != ABORT else b_end + 1  # blocks fully processed
    if done > b:
        r["nb"] = done
    if code == ABORT:  # the controller's own check sets the reason and starts the shut-down ramp
        ctrl._applied = float(fsc[1])
        amp = rec["amplitude"][b_end]
        lim_dev = ctrl._limit_db(amp, b_end) if lims else None
        ctrl._check(b_end, float(rec["control"][b_end]), float(ctrl._refb[b_end]), lim_dev, float(ctrl._tblock[b_end]),
                    float(ctrl._fblock[b_end]))
        return ctrl._next(b_end), False
    if b_end == b:
        return drive, True
    ctrl.n_updates = b_end
    ctrl._b = b_end
    return ctrl._block(b_end, float(fsc[1])), code == SLOW
