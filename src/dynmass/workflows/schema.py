"""Study files: one TOML file describes a sine test, a flight identification and
prediction, or a closed-loop simulation.

Files are read with :mod:`tomllib` and validated with pydantic: unknown keys are
errors, and every physical value carries its unit in its key (``level_g`` or
``level_ms2``, ``start_hz``, ``value_n``, ``stroke_m``...).  Relative paths in a
study file are relative to the study file's folder.  A model is
``"builtin:NAME"`` (:data:`dynmass.io.models.BUILTINS`), a file path, or a table
``{file = "...", format = "op4", boundary = "1:123456", zeta = 0.02, n_modes = 20}``.

DOF labels are written ``"13:3"`` (node 13, component 3), ``"13:123456"`` (six
components), ``"201-Tx"``, ``[13, 3]`` or a list of those.

A sine-test study::

    kind = "sine_test"
    title = "Vertical sine test"

    [models]
    shaker = "builtin:shaker_survey"
    specimen = "builtin:spacecraft"
    fixture = "builtin:survey_fixture"

    [frequency]
    start_hz = 5.0
    stop_hz = 100.0
    points = 400

    [sine_test]
    interface = "13:123456"
    drive = "12:3"
    control = "13:3"
    level_g = 1.0

    [[sine_test.limits]]
    channel = "My"
    value_nm = 8000.0

Examples
--------
>>> import dynmass as dm, tempfile, pathlib
>>> p = pathlib.Path(tempfile.mkdtemp()) / "s.toml"
>>> _ = p.write_text('kind = "sine_test"\\n[models]\\nshaker = "builtin:shaker_survey"\\n'
...                  'specimen = "builtin:spacecraft"\\n[frequency]\\nstart_hz = 5\\nstop_hz = 50\\n'
...                  'points = 10\\n[sine_test]\\ninterface = "13:123456"\\ndrive = "12:3"\\n'
...                  'control = "13:3"\\nlevel = 1.0\\n')
>>> try:
...     dm.io.load_study(p)
... except dm.errors.FileFormatError as err:
...     print(str(err).split(": ", 1)[1])
sine_test.level: unknown key (units must be explicit: use level_g or level_ms2)
"""

from __future__ import annotations

import re
from pathlib import Path
from typing import Annotated, Any, Literal

import numpy as np
from pydantic import (
    BaseModel,
    ConfigDict,
    Field,
    PrivateAttr,
    TypeAdapter,
    field_validator,
    model_validator,
)

from ..dofs import COMPONENT_NAMES, DOF, as_dofs, dofs
from ..errors import DynmassError, FileFormatError
from ..units import G

__all__ = [
    "Study",
    "SineTestStudy",
    "FlightStudy",
    "ClosedLoopStudy",
    "CLAStudy",
    "RandomTestStudy",
    "ModelRef",
    "FrequencyGrid",
    "parse_dofs",
]

_COMP = {v.lower(): k for k, v in COMPONENT_NAMES.items()}

#: hints for keys written without a unit (or with an unknown one)
_HINTS = {
    "level": "level_g or level_ms2",
    "start": "start_hz",
    "stop": "stop_hz",
    "fmin": "start_hz",
    "fmax": "stop_hz or fmax_hz",
    "freq": "start_hz/stop_hz, lines_hz or freq_hz",
    "lines": "lines_hz",
    "value": "value_n (force), value_nm (moment), value_g or value_ms2 (acceleration)",
    "force": "force_n",
    "stroke": "stroke_m",
    "velocity": "velocity_ms",
    "a_max": "a_max_g or a_max_ms2",
    "v_max": "v_max_ms",
    "d_max": "d_max_m",
    "dt": "dt_s",
    "duration": "duration_s",
    "band": "band_hz",
    "position": "position_m",
    "asd": "asd_g2_hz (with asd_freq_hz) or standard",
}


# --------------------------------------------------------------- DOF specs
def _one_dof_str(s: str) -> tuple[DOF, ...]:
    m = re.fullmatch(r"\s*(\d+)\s*:\s*([0-6]+)\s*", s)
    if m:
        return dofs(int(m.group(1)), m.group(2))
    m = re.fullmatch(r"\s*(\d+)\s*-\s*([A-Za-z]{1,2}|[0-6])\s*", s)
    if m:
        c = m.group(2)
        comp = int(c) if c.isdigit() else _COMP.get(c.lower())
        if comp is not None:
            return ((int(m.group(1)), comp),)
    raise FileFormatError(f"DOF label {s!r}: write 'node:components' such as '13:3' or '13:123456', or '201-Tx'")


def parse_dofs(spec: Any, name: str = "dofs") -> tuple[DOF, ...]:
    """DOF labels from a study value: ``"13:3"``, ``"13:123456"``, ``"201-Tx"``, ``[13, 3]`` or a list of those.

    Examples
    --------
    >>> parse_dofs(["13:3", [201, 1], "202-Ty"])
    ((13, 3), (201, 1), (202, 2))
    """
    try:
        if isinstance(spec, str):
            return as_dofs(_one_dof_str(spec), name)
        if isinstance(spec, (list, tuple)):
            if len(spec) == 2 and all(isinstance(v, int) and not isinstance(v, bool) for v in spec):
                return as_dofs([tuple(spec)], name)
            out: list[DOF] = []
            for item in spec:
                if isinstance(item, str):
                    out += list(_one_dof_str(item))
                elif isinstance(item, (list, tuple)) and len(item) == 2:
                    out.append((item[0], item[1]))
                else:
                    raise FileFormatError(f"{name}: cannot read DOF label {item!r}")
            return as_dofs(out, name)
    except FileFormatError as err:
        raise FileFormatError(f"{name}: {err}") from None
    except DynmassError as err:
        raise FileFormatError(str(err)) from None
    raise FileFormatError(f"{name}: expected DOF labels such as '13:3' or [[13, 3], [13, 5]], got {spec!r}")


DofSpec = str | list[int] | list[str | list[int]]



def _builtin_or_file(v: Any) -> Any:
    """A plain string entry: ``"builtin:NAME"`` names a built-in model or record, anything else a file."""
    if isinstance(v, str):
        return {"builtin": v.split(":", 1)[1]} if v.startswith("builtin:") else {"file": v}
    return v

class _Strict(BaseModel):
    model_config = ConfigDict(extra="forbid", str_strip_whitespace=True)


class _StudyFile(_Strict):
    """What every study file has: its ``kind`` (each kind narrows it to its tag), a ``title`` (each
    kind gives its default), a ``description``, and the file it was read from (set by the loader).

    A kind's own sections follow these fields; its ``output`` table comes last (pydantic keeps
    the order of the fields, and the first error of a file is reported in that order)."""

    kind: str
    title: str
    description: str = ""
    _path: Path | None = PrivateAttr(default=None)

    @property
    def base_dir(self) -> Path:
        """The study file's folder (relative paths in the file are relative to it), else the current folder."""
        return self._path.parent if self._path is not None else Path.cwd()


#: a control strategy (the names of :data:`dynmass.channels.STRATEGIES`)
_Strategy = Literal["average", "max", "min", "weighted", "vector"]
#: a positive number
_Positive = Annotated[float, Field(gt=0)]
#: a level: one value or one per breakpoint
_Level = _Positive | list[_Positive]
#: breakpoint frequencies (Hz)
_Breakpoints = list[_Positive]


def _check_dofs(v: Any, name: str) -> Any:
    if v is not None:
        parse_dofs(v, name)
    return v


# ------------------------------------------------------------------ models
class ModelRef(_Strict):
    """A model: ``builtin`` name or ``file`` (relative to the study file), with reader options."""

    builtin: str | None = None
    file: str | None = None
    format: Literal["op4", "uff", "netcdf"] | None = None
    boundary: DofSpec | None = None
    dofmap: str | None = None
    zeta: Annotated[float, Field(ge=0, lt=1)] | list[Annotated[float, Field(ge=0, lt=1)]] | None = None
    n_modes: Annotated[int, Field(gt=0)] | None = None
    fmax_hz: Annotated[float, Field(gt=0)] | None = None
    dofs: DofSpec | None = None

    @model_validator(mode="before")
    @classmethod
    def _from_string(cls, v: Any) -> Any:
        return _builtin_or_file(v)

    @model_validator(mode="after")
    def _one_source(self) -> ModelRef:
        if (self.builtin is None) == (self.file is None):
            raise ValueError("give exactly one of builtin (e.g. 'builtin:spacecraft') or file")
        _check_dofs(self.boundary, "boundary")
        _check_dofs(self.dofs, "dofs")
        return self

    def label(self) -> str:
        return f"builtin:{self.builtin}" if self.builtin else str(self.file)

    def open(self, base_dir: Path) -> Any:
        """Read or build the model (paths relative to ``base_dir``)."""
        from ..io.models import open_model

        return open_model(
            self.label(), base_dir=base_dir, fmt=self.format,
            boundary=None if self.boundary is None else parse_dofs(self.boundary, "boundary"),
            dofmap=self.dofmap, zeta=self.zeta, n_modes=self.n_modes, fmax=self.fmax_hz,
            dofs=None if self.dofs is None else parse_dofs(self.dofs, "dofs"),
        )


class FrequencyGrid(_Strict):
    """Frequency lines in Hz: ``start_hz``/``stop_hz``/``points`` (``spacing`` log or linear) or ``lines_hz``."""

    start_hz: Annotated[float, Field(gt=0)] | None = None
    stop_hz: Annotated[float, Field(gt=0)] | None = None
    points: Annotated[int, Field(ge=2, le=1_000_000)] | None = None
    spacing: Literal["log", "linear"] = "log"
    lines_hz: list[Annotated[float, Field(gt=0)]] | None = None

    @model_validator(mode="after")
    def _complete(self) -> FrequencyGrid:
        if self.lines_hz is not None:
            if any(v is not None for v in (self.start_hz, self.stop_hz, self.points)):
                raise ValueError("give either lines_hz or start_hz/stop_hz/points, not both")
            if len(self.lines_hz) < 1 or np.any(np.diff(self.lines_hz) <= 0):
                raise ValueError("lines_hz must be strictly increasing")
            return self
        if None in (self.start_hz, self.stop_hz, self.points):
            raise ValueError("give start_hz, stop_hz and points (or lines_hz)")
        assert self.start_hz is not None and self.stop_hz is not None
        if self.stop_hz <= self.start_hz:
            raise ValueError(f"stop_hz ({self.stop_hz}) must be above start_hz ({self.start_hz})")
        return self

    def values(self) -> np.ndarray:
        if self.lines_hz is not None:
            return np.asarray(self.lines_hz, float)
        assert self.start_hz is not None and self.stop_hz is not None and self.points is not None
        fn = np.geomspace if self.spacing == "log" else np.linspace
        return fn(self.start_hz, self.stop_hz, self.points)


def _output_name(v: str | None) -> str | None:
    """An output file name (relative, no ``..``); the containment check is run_study's."""
    from .._atomic import check_output_name

    if v is not None:  # a ValueError here reads "output.<key>: ..."
        try:
            check_output_name(v, "")
        except ValueError as err:
            raise ValueError(str(err).removeprefix(": ")) from None
    return v


class Output(_Strict):
    """Files written into the output folder (names relative to ``--out``).

    ``uff`` (flight and closed-loop studies): time histories as UFF 58.
    """

    results: str = "results.nc"
    report: str | None = "report.html"
    csv: str | None = "results.csv"
    uff: str | None = None
    plots: bool = True

    @field_validator("results", "report", "csv", "uff")
    @classmethod
    def _name(cls, v: str | None) -> str | None:
        return _output_name(v)

    def paths(self, out: Path) -> dict[str, Path]:
        """Every output file of the study, each checked to resolve inside ``out``."""
        from .._atomic import contained_path

        return {key: contained_path(out, getattr(self, key), f"output.{key}")
                for key in ("results", "report", "csv", "uff") if getattr(self, key) is not None}


# -------------------------------------------------------------- sine test
_FORCES = ("Fx", "Fy", "Fz")
_MOMENTS = ("Mx", "My", "Mz")


class Limit(_Strict):
    """A notching limit: ``channel`` and one value with its unit; a list with ``freq_hz`` is a profile."""

    channel: str
    value_n: float | list[float] | None = None
    value_nm: float | list[float] | None = None
    value_g: float | list[float] | None = None
    value_ms2: float | list[float] | None = None
    freq_hz: list[Annotated[float, Field(gt=0)]] | None = None

    @model_validator(mode="after")
    def _unit(self) -> Limit:
        given = {k: v for k, v in (("value_n", self.value_n), ("value_nm", self.value_nm),
                                   ("value_g", self.value_g), ("value_ms2", self.value_ms2)) if v is not None}
        if len(given) != 1:
            raise ValueError(f"limit on {self.channel!r}: give exactly one of value_n, value_nm, value_g, value_ms2")
        key, val = next(iter(given.items()))
        if self.channel in _FORCES and key != "value_n":
            raise ValueError(f"limit on {self.channel!r} is a force: give value_n (N), not {key}")
        if self.channel in _MOMENTS and key != "value_nm":
            raise ValueError(f"limit on {self.channel!r} is a moment: give value_nm (N m), not {key}")
        if self.channel not in _FORCES + _MOMENTS:
            parse_dofs(self.channel, "channel")
            if key not in ("value_g", "value_ms2"):
                raise ValueError(f"limit on DOF {self.channel!r} is an acceleration: give value_g or value_ms2, not {key}")
        vals = np.atleast_1d(np.asarray(val, float))
        if np.any(vals <= 0):
            raise ValueError(f"limit on {self.channel!r}: values must be > 0")
        if isinstance(val, list):
            if self.freq_hz is None or len(self.freq_hz) != len(val):
                raise ValueError(f"limit on {self.channel!r}: a list of values needs freq_hz of the same length")
        elif self.freq_hz is not None:
            raise ValueError(f"limit on {self.channel!r}: freq_hz needs a list of values")
        return self

    def key(self) -> Any:
        if self.channel in _FORCES + _MOMENTS:
            return self.channel
        return parse_dofs(self.channel, "channel")[0]

    def value(self) -> Any:
        """The limit in SI (float, or a SineProfile for a list)."""
        k, scale, units = next(
            (k, sc, u)
            for k, sc, u in (("value_n", 1.0, "N"), ("value_nm", 1.0, "N m"), ("value_g", G, "m/s^2"), ("value_ms2", 1.0, "m/s^2"))
            if getattr(self, k) is not None
        )
        v = getattr(self, k)
        if isinstance(v, list):
            from ..profile import SineProfile

            return SineProfile(self.freq_hz, np.asarray(v, float) * scale, units=units, name=f"{self.channel} limit")
        return float(v) * scale


class Capability(_Strict):
    """Shaker ratings checked during the test."""

    force_n: Annotated[float, Field(gt=0)] | None = None
    stroke_m: Annotated[float, Field(gt=0)] | None = None
    velocity_ms: Annotated[float, Field(gt=0)] | None = None


class AccelerometerSpec(_Strict):
    position_m: Annotated[list[float], Field(min_length=3, max_length=3)]
    direction: Annotated[list[float], Field(min_length=3, max_length=3)]
    name: str = ""


class _TestSetUp(_Strict):
    """The keys every virtual test's section starts with (``[sine_test]``, ``[random_test]``, the
    sine test of a ``cla`` study): where the shaker drives the specimen, and how it is controlled
    (control DOFs or accelerometers, the strategy and its weights).  The DOF strings are checked
    first; :meth:`_need_control` is called by each kind where its checks ask for it."""

    interface: DofSpec
    drive: DofSpec
    control: DofSpec | None = None
    accelerometers: list[AccelerometerSpec] | None = None
    strategy: _Strategy = "average"
    weights: list[float] | None = None

    @model_validator(mode="after")
    def _check_set_up(self) -> _TestSetUp:
        for nm in ("interface", "drive", "control"):
            _check_dofs(getattr(self, nm), nm)
        return self

    def _need_control(self) -> None:
        if self.control is None and not self.accelerometers:
            raise ValueError("give control DOFs or accelerometers")


class SineTestSection(_TestSetUp):
    """Arguments of :func:`dynmass.sine_test`, units in the keys."""

    level_g: _Level | None = None
    level_ms2: _Level | None = None
    level_freq_hz: _Breakpoints | None = None
    a_max_g: Annotated[float, Field(gt=0)] | None = None
    a_max_ms2: Annotated[float, Field(gt=0)] | None = None
    v_max_ms: Annotated[float, Field(gt=0)] | None = None
    d_max_m: Annotated[float, Field(gt=0)] | None = None
    body: int | None = None
    capability: Capability | None = None
    limits: list[Limit] = []

    @model_validator(mode="after")
    def _check(self) -> SineTestSection:
        self._level_ok(self.level_g, self.level_ms2, self.level_freq_hz)
        if self.a_max_g is not None and self.a_max_ms2 is not None:
            raise ValueError("give at most one of a_max_g or a_max_ms2")
        self._need_control()
        return self

    @staticmethod
    def _level_ok(level_g: Any, level_ms2: Any, freq_hz: Any) -> None:
        if (level_g is None) == (level_ms2 is None):
            raise ValueError("give exactly one of level_g or level_ms2 (units must be explicit)")
        lev = level_g if level_g is not None else level_ms2
        if isinstance(lev, list):
            if freq_hz is None or len(freq_hz) != len(lev):
                raise ValueError("a list of levels needs level_freq_hz breakpoints of the same length")
        elif freq_hz is not None:
            raise ValueError("level_freq_hz needs a list of levels (level_g = [...])")

    @staticmethod
    def _profile(level_g: Any, level_ms2: Any, freq_hz: Any, v_max: Any, d_max: Any, freq: np.ndarray,
                 a_max: float | None = None) -> Any:
        """The level as a SineProfile; ``a_max`` in m/s^2."""
        from ..profile import SineProfile

        lev = level_g if level_g is not None else level_ms2
        fb = freq_hz if freq_hz is not None else [float(freq[0]), float(freq[-1])]
        if float(fb[0]) == float(fb[-1]):
            fb = [float(fb[0]), float(fb[0]) * (1 + 1e-12)]
        kw = {"v_max": v_max, "d_max": d_max}
        if level_g is not None:
            return SineProfile.from_g(fb, lev, **kw, a_max_g=None if a_max is None else a_max / G)
        return SineProfile.from_ms2(fb, lev, **kw, a_max=a_max)

    def level(self, freq: np.ndarray) -> Any:
        """The reference level: a SineProfile (SI) over ``freq`` or the breakpoints."""
        a_max = self.a_max_ms2 if self.a_max_g is None else self.a_max_g * G
        return self._profile(self.level_g, self.level_ms2, self.level_freq_hz, self.v_max_ms, self.d_max_m, freq, a_max)


class SineModels(_Strict):
    shaker: ModelRef
    specimen: ModelRef
    fixture: ModelRef | None = None


class SineTestStudy(_StudyFile):
    """A virtual sine test (:func:`dynmass.sine_test`)."""

    kind: Literal["sine_test"]
    title: str = "Virtual sine test"
    models: SineModels
    frequency: FrequencyGrid | None = None
    sine_test: SineTestSection
    output: Output = Output()


# ------------------------------------------------------------- random test
class RandomLimit(_Strict):
    """A force limit of a random test: an interface channel and its ASD, unit in the key:
    ``value_n2_hz`` (N^2/Hz, forces ``Fx Fy Fz``) or ``value_n2m2_hz`` ((N m)^2/Hz, moments)."""

    channel: Literal["Fx", "Fy", "Fz", "Mx", "My", "Mz"]
    value_n2_hz: Annotated[float, Field(gt=0)] | None = None
    value_n2m2_hz: Annotated[float, Field(gt=0)] | None = None

    @model_validator(mode="after")
    def _unit(self) -> RandomLimit:
        force = self.channel in _FORCES
        given, wrong = ("value_n2_hz", "value_n2m2_hz") if force else ("value_n2m2_hz", "value_n2_hz")
        if getattr(self, given) is None or getattr(self, wrong) is not None:
            raise ValueError(f"channel {self.channel} needs {given} ({'N^2/Hz' if force else '(N m)^2/Hz'})")
        return self

    def value(self) -> float:
        return float(self.value_n2_hz if self.value_n2_hz is not None else _given_float(self.value_n2m2_hz))


def _given_float(v: float | None) -> float:
    assert v is not None  # the validator checked it is set
    return v


class RandomTestSection(_TestSetUp):
    """A virtual random test (:func:`dynmass.random_test`): the set-up as ``[sine_test]``,
    the level a published one (``standard``, :func:`dynmass.standard_level`) or
    breakpoints ``asd_g2_hz`` (g^2/Hz) at ``asd_freq_hz`` (Hz, log-log between them)."""

    standard: str | None = None
    asd_g2_hz: list[Annotated[float, Field(gt=0)]] | None = None
    asd_freq_hz: list[Annotated[float, Field(gt=0)]] | None = None
    body: int | None = None
    limits: list[RandomLimit] = []

    @model_validator(mode="after")
    def _check(self) -> RandomTestSection:
        if (self.standard is None) == (self.asd_g2_hz is None):
            raise ValueError("give exactly one of standard (e.g. 'gevs-workmanship') or asd_g2_hz with asd_freq_hz")
        if self.asd_g2_hz is not None and (self.asd_freq_hz is None or len(self.asd_freq_hz) != len(self.asd_g2_hz)):
            raise ValueError("asd_g2_hz needs asd_freq_hz breakpoints of the same length")
        if self.asd_g2_hz is None and self.asd_freq_hz is not None:
            raise ValueError("asd_freq_hz goes with asd_g2_hz (breakpoints in g^2/Hz)")
        self._need_control()
        return self

    def level(self) -> Any:
        """The reference level as a :class:`dynmass.RandomProfile`."""
        from ..asd import RandomProfile, standard_level

        if self.standard is not None:
            return standard_level(self.standard)
        return RandomProfile.from_g2(self.asd_freq_hz, self.asd_g2_hz)


class RandomTestStudy(_StudyFile):
    """A virtual random vibration test (:func:`dynmass.random_test`)."""

    kind: Literal["random_test"]
    title: str = "Virtual random vibration test"
    models: SineModels
    frequency: FrequencyGrid
    random_test: RandomTestSection
    output: Output = Output()


# ------------------------------------------------------------------ flight
class Measurement(_Strict):
    """Measured accelerations: a UFF 58 time-history or CSV ``file``, or ``builtin = "shutdown_record"``
    (the synthetic engine-shutdown record of :func:`dynmass.examples.shutdown_record`)."""

    file: str | None = None
    builtin: Literal["shutdown_record"] | None = None
    format: Literal["uff", "csv"] | None = None
    channels: DofSpec | None = None
    noise: Annotated[float, Field(ge=0)] | None = None
    seed: int | None = None
    duration_s: Annotated[float, Field(gt=0)] | None = None
    dt_s: Annotated[float, Field(gt=0)] | None = None

    @model_validator(mode="before")
    @classmethod
    def _from_string(cls, v: Any) -> Any:
        return _builtin_or_file(v)

    @model_validator(mode="after")
    def _c(self) -> Measurement:
        if (self.file is None) == (self.builtin is None):
            raise ValueError("give exactly one of file or builtin (e.g. 'builtin:shutdown_record')")
        if self.file is not None and any(v is not None for v in (self.noise, self.seed, self.duration_s, self.dt_s)):
            raise ValueError("noise, seed, duration_s and dt_s are options of the builtin record only")
        _check_dofs(self.channels, "channels")
        return self

    def label(self) -> str:
        return f"builtin:{self.builtin}" if self.builtin else str(self.file)


class FlightModels(_Strict):
    """``composite``: flown vehicle (launch vehicle + old spacecraft), free-free; ``old``/``new``: the
    spacecraft seen from the interface (both needed for a prediction)."""

    composite: ModelRef
    old: ModelRef | None = None
    new: ModelRef | None = None

    @model_validator(mode="after")
    def _pair(self) -> FlightModels:
        if (self.old is None) != (self.new is None):
            raise ValueError("a prediction needs both old and new spacecraft models (or neither)")
        return self


class FlightSection(_Strict):
    """Arguments of :func:`dynmass.identify_force` (and :func:`dynmass.predict_response`)."""

    force_dofs: DofSpec
    meas_dofs: DofSpec | None = None
    band_hz: Annotated[float, Field(gt=0)] | Annotated[list[Annotated[float, Field(ge=0)]], Field(min_length=2, max_length=2)] | None = None
    regularization: Literal["tikhonov", "tsvd", "none"] = "tikhonov"
    alpha: Literal["gcv"] | Annotated[float, Field(gt=0)] = "gcv"
    pre_event_s: Annotated[float, Field(gt=0)] | None = None
    difference: bool = False
    #: channel noise levels to weight the measurements by: "pre_event" or one std per channel
    noise: Literal["pre_event"] | list[Annotated[float, Field(gt=0)]] | None = None
    #: "wiener": denoise the measured spectra before the inversion (noise levels from noise / the pre-event window)
    denoise: Literal["wiener"] | None = None
    interface: DofSpec | None = None
    srs_q: Annotated[float, Field(gt=0)] = 10.0

    @model_validator(mode="after")
    def _c(self) -> FlightSection:
        for nm in ("force_dofs", "meas_dofs", "interface"):
            _check_dofs(getattr(self, nm), nm)
        if isinstance(self.band_hz, list) and self.band_hz[1] <= self.band_hz[0]:
            raise ValueError("band_hz: the upper edge must be above the lower one")
        if self.denoise is not None and self.pre_event_s is None and not isinstance(self.noise, list):
            raise ValueError("denoise: 'wiener' needs pre_event_s (or noise = [std, ...]) for the noise levels")
        if self.noise == "pre_event" and self.pre_event_s is None:
            raise ValueError("noise: 'pre_event' needs pre_event_s (the leading window the levels come from)")
        return self

    def band(self) -> Any:
        return tuple(self.band_hz) if isinstance(self.band_hz, list) else self.band_hz


class FlightStudy(_StudyFile):
    """Flight forcing functions: identification (Eq. 33-34) and prediction on a new spacecraft."""

    kind: Literal["flight"]
    title: str = "Flight forcing functions"
    models: FlightModels
    measurement: Measurement
    flight: FlightSection
    output: Output = Output()


# -------------------------------------------------------------- closed loop
class PlantSection(_Strict):
    """The coupled test set-up as a plant (:class:`dynmass.timedomain.Plant`), from
    :func:`dynmass.combine_modes` of the shaker survey, the specimen and the fixture."""

    interface: DofSpec
    drive: DofSpec
    reaction: DofSpec | None = None
    outputs: DofSpec | None = None
    accelerometers: list[AccelerometerSpec] = []
    accelerometer_node: int | None = None
    n_modes: Annotated[int, Field(gt=0)] | None = None
    band_hz: Annotated[list[Annotated[float, Field(ge=0)]], Field(min_length=2, max_length=2)] | None = None

    @model_validator(mode="after")
    def _c(self) -> PlantSection:
        for nm in ("interface", "drive", "reaction", "outputs"):
            _check_dofs(getattr(self, nm), nm)
        if self.accelerometers and self.accelerometer_node is None:
            raise ValueError("accelerometers need accelerometer_node (the interface node they sit on)")
        return self


class Electrics(_Strict):
    """Shaker electrics: ``builtin = "example_shaker"`` or the coil and amplifier values (SI)."""

    builtin: Literal["example_shaker"] | None = None
    amplifier_mode: Literal["voltage", "current"] = "voltage"
    bl_n_per_a: Annotated[float, Field(gt=0)] | None = None
    resistance_ohm: Annotated[float, Field(gt=0)] | None = None
    inductance_h: Annotated[float, Field(ge=0)] | None = None
    amplifier_gain: Annotated[float, Field(gt=0)] | None = None
    voltage_limit_v: Annotated[float, Field(gt=0)] | None = None
    current_limit_a: Annotated[float, Field(gt=0)] | None = None

    @model_validator(mode="after")
    def _c(self) -> Electrics:
        custom = (self.bl_n_per_a, self.resistance_ohm, self.inductance_h, self.amplifier_gain)
        if self.builtin is not None and any(v is not None for v in (*custom, self.voltage_limit_v, self.current_limit_a)):
            raise ValueError("give builtin or the coil/amplifier values, not both")
        if self.builtin is None and any(v is None for v in custom):
            raise ValueError("give builtin = 'example_shaker' or all of bl_n_per_a, resistance_ohm, inductance_h, amplifier_gain")
        return self


class Sweep(_Strict):
    start_hz: Annotated[float, Field(gt=0)]
    stop_hz: Annotated[float, Field(gt=0)]
    rate_oct_per_min: Annotated[float, Field(gt=0)] | None = None
    rate_hz_per_s: Annotated[float, Field(gt=0)] | None = None

    @model_validator(mode="after")
    def _c(self) -> Sweep:
        if (self.rate_oct_per_min is None) == (self.rate_hz_per_s is None):
            raise ValueError("give exactly one of rate_oct_per_min (log sweep) or rate_hz_per_s (linear sweep)")
        return self


class ControllerSection(_Strict):
    """Arguments of :class:`dynmass.timedomain.SineController` (units in the keys)."""

    control: DofSpec | list[str] | str
    level_g: _Level | None = None
    level_ms2: _Level | None = None
    level_freq_hz: _Breakpoints | None = None
    strategy: _Strategy = "average"
    weights: list[float] | None = None
    estimator: Literal["tracking", "peak", "rms", "average"] = "tracking"
    compression: Annotated[float, Field(gt=0)] = 0.05
    max_rate_db_per_s: Annotated[float, Field(gt=0)] | None = None
    update_s: Annotated[float, Field(gt=0)] = 0.01
    delay: Annotated[int, Field(ge=0)] = 1
    alarm_db: Annotated[float, Field(gt=0)] | None = 3.0
    abort_db: Annotated[float, Field(gt=0)] | None = 6.0
    limits: list[Limit] = []
    monitor: list[str] = []

    @model_validator(mode="after")
    def _c(self) -> ControllerSection:
        SineTestSection._level_ok(self.level_g, self.level_ms2, self.level_freq_hz)
        for m in self.monitor:
            if m not in _FORCES + _MOMENTS and not re.fullmatch(r"[A-Za-z_][A-Za-z0-9_]*", m):
                parse_dofs(m, "monitor")
        return self

    def channels(self) -> list[Any]:
        return _channels(self.control)

    def level(self, f0: float, f1: float) -> Any:
        return SineTestSection._profile(self.level_g, self.level_ms2, self.level_freq_hz, None, None,
                                        np.array([min(f0, f1), max(f0, f1)]))


def _channels(spec: Any) -> list[Any]:
    """Channel labels: names such as ``"C1"``/``"My"`` stay strings, DOF strings become labels."""
    items = [spec] if isinstance(spec, str) or (isinstance(spec, list) and len(spec) == 2 and all(isinstance(v, int) for v in spec)) else list(spec)
    out: list[Any] = []
    for it in items:
        if isinstance(it, str) and not re.fullmatch(r"\s*\d+\s*[-:].*", it):
            out.append(it.strip())
        else:
            out += list(parse_dofs(it, "control"))
    return out


class Simulation(_Strict):
    fs_hz: Annotated[float, Field(gt=0)] = 2000.0
    duration_s: Annotated[float, Field(gt=0)] | None = None
    decimate: Annotated[int, Field(ge=1)] = 1
    record: list[str] | None = None


class ClosedLoopStudy(_StudyFile):
    """Closed-loop shaker simulation (:func:`dynmass.timedomain.simulate`)."""

    kind: Literal["closed_loop"]
    title: str = "Closed-loop sine test simulation"
    models: SineModels
    plant: PlantSection
    electrics: Electrics | None = None
    sweep: Sweep
    controller: ControllerSection
    simulation: Simulation = Simulation()
    output: Output = Output()


# ------------------------------------------------------ coupled loads analysis
class CLAModels(_Strict):
    """``composite``: the flown vehicle (identification, as a ``flight`` study); ``launch_vehicle`` and
    ``spacecraft``: free-free FE models joined at the interface for the CLA; ``shaker``, ``specimen``
    (the spacecraft seen from its base) and ``fixture``: the sine test, as a ``sine_test`` study."""

    composite: ModelRef
    launch_vehicle: ModelRef
    spacecraft: ModelRef
    shaker: ModelRef
    specimen: ModelRef
    fixture: ModelRef | None = None


class CLAEvent(_Strict):
    """A flight event of the CLA: the identified forcing function, ``cases`` load cases.

    Case 1 is the identified force times ``scale``; cases 2.. multiply each force component by
    ``1 + dispersion N(0, 1)`` (independent draws, ``seed``)."""

    name: Annotated[str, Field(pattern=r"^[A-Za-z][A-Za-z0-9_-]{0,39}$")]
    cases: Annotated[int, Field(ge=1, le=1000)] = 1
    dispersion: Annotated[float, Field(ge=0, le=1)] = 0.0
    seed: int = 0
    scale: Annotated[float, Field(gt=0)] = 1.0

    @model_validator(mode="after")
    def _c(self) -> CLAEvent:
        if self.cases > 1 and self.dispersion == 0:
            raise ValueError(f"event {self.name!r}: {self.cases} cases with dispersion = 0 are identical; "
                             "give dispersion > 0 (1-sigma relative scatter) or cases = 1")
        return self


class CLASection(_Strict):
    """The coupled loads analysis: the spacecraft's ``spacecraft_base`` DOFs go on the launch vehicle's
    ``interface`` DOFs (by position); coupled modes up to ``fmax_hz``; uncertainty factors ``uf``
    (rigid, elastic, dynamic, static) on every recovery set."""

    interface: DofSpec
    spacecraft_base: DofSpec
    fmax_hz: Annotated[float, Field(gt=0)]
    zeta: Annotated[float, Field(ge=0, lt=1)] | None = None
    uf: Annotated[list[Annotated[float, Field(gt=0)]], Field(min_length=4, max_length=4)] = [1.0, 1.0, 1.0, 1.0]
    outputs: DofSpec | None = None
    events: Annotated[list[CLAEvent], Field(min_length=1)]
    statistics: Annotated[list[Annotated[float, Field(gt=0, lt=1)]], Field(min_length=2, max_length=2)] | None = None

    @model_validator(mode="after")
    def _c(self) -> CLASection:
        for nm in ("interface", "spacecraft_base", "outputs"):
            _check_dofs(getattr(self, nm), nm)
        if len(parse_dofs(self.interface)) != len(parse_dofs(self.spacecraft_base)):
            raise ValueError("interface and spacecraft_base: one spacecraft DOF per interface DOF (by position)")
        names = [e.name for e in self.events]
        if len(set(names)) != len(names):
            raise ValueError(f"events: names must be unique, got {names}")
        if self.statistics is not None and min(e.cases for e in self.events) < 2:
            raise ValueError("statistics: the k-factor statistics need at least 2 cases in every event")
        return self


class EquivalentSineSection(_Strict):
    """Equivalent sine (SRS / Q) of the CLA interface acceleration along ``axis`` (1, 2, 3 = x, y, z),
    enveloped over events and cases, smoothed (breakpoints ``smoothing_oct`` apart), times
    ``test_factor``: the sine test's level.  SRS lines from ``start_hz`` to ``stop_hz``, spaced by
    ``f / (4 Q)`` (module :mod:`dynmass.flight.eqsine`)."""

    q: Annotated[float, Field(gt=1)] = 10.0
    test_factor: Annotated[float, Field(gt=0)] = 1.25
    smoothing_oct: Annotated[float, Field(gt=0, le=2)] = 1.0 / 6.0
    start_hz: Annotated[float, Field(gt=0)]
    stop_hz: Annotated[float, Field(gt=0)]
    axis: Literal[1, 2, 3] = 3

    @model_validator(mode="after")
    def _c(self) -> EquivalentSineSection:
        if self.stop_hz <= self.start_hz:
            raise ValueError(f"stop_hz ({self.stop_hz}) must be above start_hz ({self.start_hz})")
        return self

    def freq(self) -> np.ndarray:
        """SRS lines: ratio ``1 + 1/(4 Q)`` from start_hz to stop_hz (both included)."""
        n = int(np.ceil(np.log(self.stop_hz / self.start_hz) / np.log1p(0.25 / self.q))) + 1
        f = np.geomspace(self.start_hz, self.stop_hz, max(n, 2))
        f[[0, -1]] = self.start_hz, self.stop_hz  # exact ends (geomspace may round the last one up)
        return f


class CLASineTestSection(_TestSetUp):
    """The sine test set from the CLA: level = the equivalent sine, notch limits = ``limit_factor`` x the
    CLA interface loads on ``limit_channels``; other keys as ``[sine_test]`` of a sine_test study."""

    body: int | None = None
    capability: Capability | None = None
    limit_channels: Annotated[list[Literal["Fx", "Fy", "Fz", "Mx", "My", "Mz"]], Field(min_length=1)] = [
        "Fx", "Fy", "Fz", "Mx", "My", "Mz"]
    limit_factor: Annotated[float, Field(gt=0)] = 1.0
    limits: list[Limit] = []

    @model_validator(mode="after")
    def _c(self) -> CLASineTestSection:
        self._need_control()
        if len(set(self.limit_channels)) != len(self.limit_channels):
            raise ValueError(f"limit_channels: each channel once, got {self.limit_channels}")
        twice = [lim.channel for lim in self.limits if lim.channel in self.limit_channels]
        if twice:
            raise ValueError(f"limits: {twice} already get their limit from the CLA (limit_channels)")
        return self


class CLAOutput(Output):
    """As :class:`Output`; ``csv`` is the stem of one envelope table per recovery set
    (``<stem>_<set>.csv``), ``excel`` a workbook of the same tables (needs openpyxl)."""

    results: str = "cla.nc"
    csv: str | None = "cla.csv"
    excel: str | None = None

    @field_validator("excel")
    @classmethod
    def _excel_name(cls, v: str | None) -> str | None:
        return _output_name(v)

    def paths(self, out: Path) -> dict[str, Path]:
        from .._atomic import contained_path

        paths = super().paths(out)
        if self.excel is not None:
            paths["excel"] = contained_path(out, self.excel, "output.excel")
        return paths


class CLAStudy(_StudyFile):
    """Identification -> coupled loads analysis -> equivalent sine -> notched sine test (issue 20)."""

    kind: Literal["cla"]
    title: str = "Coupled loads analysis and the sine test set from it"
    models: CLAModels
    measurement: Measurement
    flight: FlightSection
    cla: CLASection
    equivalent_sine: EquivalentSineSection
    frequency: FrequencyGrid | None = None
    sine_test: CLASineTestSection
    output: CLAOutput = CLAOutput()

    @model_validator(mode="after")
    def _c(self) -> CLAStudy:
        if self.flight.interface is not None:
            raise ValueError("flight.interface: not used in a cla study (the CLA interface is cla.interface)")
        es = self.equivalent_sine
        if self.frequency is not None:
            f = self.frequency.values()
            if f[0] < es.start_hz * (1 - 1e-12) or f[-1] > es.stop_hz * (1 + 1e-12):
                raise ValueError(f"frequency: the test lines ({f[0]:g}..{f[-1]:g} Hz) must lie within the equivalent "
                                 f"sine's band {es.start_hz:g}..{es.stop_hz:g} Hz (its level is not defined outside)")
        return self


Study = Annotated[SineTestStudy | RandomTestStudy | FlightStudy | ClosedLoopStudy | CLAStudy, Field(discriminator="kind")]
_ADAPTER: TypeAdapter[Any] = TypeAdapter(Study)
