"""The settings of :class:`~dynmass.timedomain.SineController`, in four option groups.

A sine controller has some twenty knobs; they fall into four groups a test engineer
sets separately, each a frozen dataclass:

* :class:`EstimatorOptions` -- how the control amplitudes are measured (the estimator,
  its averaging cycles, bandwidth and order);
* :class:`LoopOptions` -- the control loop (compression, maximum correction rate, the
  update interval and the measurement-to-drive delay);
* :class:`DriveOptions` -- the drive signal (initial amplitude, start level, shut-down
  ramp, the DAC ceiling);
* :class:`AlarmOptions` -- the tolerances on the control deviation (alarm, abort, the
  grace time at the start).

The flat keywords of earlier releases (``SineController(..., compression=0.03)``) still
work for one release, with a :class:`DeprecationWarning` naming the group to use.

Examples
--------
>>> from dynmass.timedomain import SineController, SineDwell, LoopOptions, DriveOptions
>>> ctrl = SineController(SineDwell(40.0, 0.1), 9.81, (13, 3), loop=LoopOptions(update=0.01),
...                       drive=DriveOptions(drive0=1.0))
>>> ctrl.loop.update, ctrl.drive0
(0.01, 1.0)
"""

from __future__ import annotations

from dataclasses import dataclass, fields
from typing import Any

from .._legacy import options_from_flat

__all__ = ["GROUPS", "AlarmOptions", "DriveOptions", "EstimatorOptions", "LoopOptions", "groups_from_legacy"]


@dataclass(frozen=True)
class EstimatorOptions:
    """How the control and limit amplitudes are estimated (:class:`AmplitudeEstimator`).

    Parameters
    ----------
    estimator : {"tracking", "peak", "rms", "average"}
        The amplitude estimator.
    cycles : float
        Averaging length in periods of the drive frequency.
    bandwidth : float, optional
        Fixed bandwidth (Hz) of the tracking filter instead of ``cycles``.
    order : int
        Order of the low-pass of the tracking filter.
    """

    estimator: str = "tracking"
    cycles: float = 1.0
    bandwidth: float | None = None
    order: int = 2


@dataclass(frozen=True)
class LoopOptions:
    """The control loop: ``drive_{k+1} = drive_k 10^(c e_k / 20)``, ``e_k`` the dB error.

    Parameters
    ----------
    compression : float
        Fraction ``c`` of the dB error corrected per update (1 = full correction).
    max_rate : float, optional
        Maximum drive correction speed in dB/s (the "compressor speed").
    update : float
        Control update interval in s (the block length).
    delay : int
        Extra blocks between a measurement and the first drive block that uses it.
    """

    compression: float = 0.05
    max_rate: float | None = None
    update: float = 0.01
    delay: int = 1


@dataclass(frozen=True)
class DriveOptions:
    """The drive signal.

    Parameters
    ----------
    drive0 : float, optional
        Initial drive amplitude (V); default from the pre-test gain given to ``start``.
    start_db : float
        Start that many dB relative to the pre-test drive (e.g. -6).
    shutdown : float
        Drive shut-down ramp time on abort (s).
    max_drive : float, optional
        Drive amplitude ceiling (V, the DAC range).
    """

    drive0: float | None = None
    start_db: float = 0.0
    shutdown: float = 0.5
    max_drive: float | None = None


@dataclass(frozen=True)
class AlarmOptions:
    """Tolerances on the control deviation from the reference.

    Parameters
    ----------
    alarm_db, abort_db : float or None
        Alarm and abort tolerances (dB; also the default margins of the limits); None
        disables.
    grace : float
        No alarm / abort during the first ``grace`` seconds.
    """

    alarm_db: float | None = 3.0
    abort_db: float | None = 6.0
    grace: float = 0.5


#: keyword of each group in ``SineController(...)`` -> its dataclass
GROUPS: dict[str, type] = {"estimation": EstimatorOptions, "loop": LoopOptions, "drive": DriveOptions,
                           "alarms": AlarmOptions}
_FIELD_GROUP = {f.name: group for group, cls in GROUPS.items() for f in fields(cls)}


def groups_from_legacy(owner: str, given: dict[str, Any], legacy: dict[str, Any]) -> dict[str, Any]:
    """The four option groups from the ``given`` groups and the deprecated flat keywords.

    A flat keyword (``compression=0.03``) goes into its group with a
    :class:`DeprecationWarning`; an unknown keyword, a group of the wrong type, or a flat
    keyword together with its own group is refused (:func:`dynmass._legacy.options_from_flat`,
    shared with the HIL link options).

    Examples
    --------
    >>> import warnings
    >>> with warnings.catch_warnings():
    ...     warnings.simplefilter("ignore")
    ...     groups_from_legacy("SineController", {}, {"compression": 0.03})["loop"].compression
    0.03
    """
    return options_from_flat(owner, GROUPS, given, legacy, _FIELD_GROUP, "dm.timedomain")
