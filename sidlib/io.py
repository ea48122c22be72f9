"""Maneuver files: the CSV + JSON interchange format of the brief.

A *maneuver* is two files with the same stem: ``NAME.csv`` (a header row, then
one row per uniformly spaced sample; column ``t`` is time) and ``NAME.json``
(metadata: ``axis``, ``airspeed_mps``, ``sample_rate_hz``, ``units`` and,
optionally, ``gyro_range_dps`` (the gyros' full-scale range, for the
saturation check of :func:`find_saturation`), ``actuator``, ``input`` and
``truth``).

Besides these *rig maneuvers* a sidecar may describe a **generic record**: it
declares ``"inputs": [...]`` and ``"outputs": [...]`` (any column names of the
CSV) with ``sample_rate_hz`` and ``units``; then no rig column is required,
``axis`` and ``airspeed_mps`` are optional and ``description`` may say what
the record is. Angle units of a generic record (``deg``, ``rad/s``,
``deg/s^2`` ..., also spelled ``DEG/SEC``, ``°/s``, ``degrees``: see
:func:`validate_units`) are converted to SI like a rig maneuver's; one naming
degrees or radians otherwise (``deg/min``) is refused; any other unit string
(``cm``, ``N``, ``g``, ``m/s²`` ...) is kept as given, with the values
untouched, and reported by :attr:`Maneuver.data_units`.

:func:`read_maneuver` validates both files, converts every column to one
internal system of units (s, rad, rad/s, m/s^2) and returns a
:class:`Maneuver`; :func:`write_maneuver` writes one back (angles in deg,
rates in deg/s by default). Nothing here ever writes to a file that was read.

Examples
--------
>>> import numpy as np, tempfile, pathlib
>>> t = np.arange(0, 2, 0.01)
>>> m = Maneuver.from_arrays(t, {"eta_cmd": np.deg2rad(np.sin(t)),
...                             "q": 0.1 * np.cos(t), "theta": 0.1 * np.sin(t)},
...                          axis="pitch", airspeed_mps=30.0)
>>> d = pathlib.Path(tempfile.mkdtemp())
>>> _ = write_maneuver(m, d / "demo.csv")
>>> m2 = read_maneuver(d / "demo.csv")
>>> print(m2.axis, m2.sample_rate_hz, len(m2.data))
pitch 100.0 200
>>> print(m2.units["q"])
deg/s
"""

from __future__ import annotations

import copy as _copy
import csv as _csv
import json
import math
import pathlib
import re
import warnings
from dataclasses import dataclass, field

import numpy as np

from . import hawk
from .exceptions import InputError, ManeuverError, SaturationWarning
from ._grid import CSV_RTOL, SAMPLING_ATOL, SAMPLING_RTOL, first_off_step
from ._lazy import lazy_module

# imported on first use: ``sidlib estimate`` never needs them (issue 12)
pd = lazy_module("pandas")

__all__ = [
    "Maneuver",
    "read_maneuver",
    "read_metadata",
    "write_maneuver",
    "check_band",
    "validate_units",
    "to_si",
    "from_si",
    "COMMAND_COLUMNS",
    "SURFACE_COLUMNS",
    "GYRO_COLUMNS",
    "ATTITUDE_COLUMNS",
    "ACCEL_COLUMNS",
    "KNOWN_COLUMNS",
    "AXES",
    "REQUIRED_COLUMNS",
    "GYRO_RANGE_RAD_S",
    "GyroSaturation",
    "find_saturation",
    "AIRSPEED_RANGE_MPS",
    "MAX_ABS_VALUE",
]

#: Servo commands (elevator, rudder, aileron).
COMMAND_COLUMNS = ("eta_cmd", "zeta_cmd", "xi_cmd")
#: Measured surface deflections.
SURFACE_COLUMNS = ("eta", "zeta", "xi")
#: Rate gyros: roll, pitch, yaw rate.
GYRO_COLUMNS = ("p", "q", "r")
#: Attitudes: roll, pitch, yaw angle.
ATTITUDE_COLUMNS = ("phi", "theta", "psi")
#: Accelerometers.
ACCEL_COLUMNS = ("ax", "ay", "az")
#: Every column the contract names, besides ``t``.
KNOWN_COLUMNS = (COMMAND_COLUMNS + GYRO_COLUMNS + ATTITUDE_COLUMNS
                 + ACCEL_COLUMNS + SURFACE_COLUMNS)

#: Range of the paper's MEMS gyros (Sec. III, the IMU of Table 1: ±150 deg/s), in rad/s.
#: The virtual rig's IMU, and for a user who asks for it
#: (``read_maneuver(path, gyro_range_rad_s=GYRO_RANGE_RAD_S)``); never a default: a
#: record is judged against its own ``gyro_range_dps``, or else its data
#: (:func:`find_saturation`).
GYRO_RANGE_RAD_S = float(np.deg2rad(hawk.IMU_GYRO_RANGE_DPS))

# Fewest consecutive samples at a gyro column's extreme value that the data-only check
# (no range known) calls clipping. A smooth peak touches its top value at one sample, or
# at two when the top falls midway between two samples (or one quantisation step holds
# two); a third equal sample means the signal stopped at its extreme, which a rate gyro
# does when it clips. Longer would miss short clips (a 0.15 s aileron pulse clips a few
# samples at 100 Hz). Slow, coarsely quantised data can also give three, hence the
# warning asks ("clipped?") and says how to make the check exact.
_CLIP_RUN_SAMPLES = 3

_KIND = {"t": "time"}
_KIND.update({c: "angle" for c in COMMAND_COLUMNS + SURFACE_COLUMNS + ATTITUDE_COLUMNS})
_KIND.update({c: "rate" for c in GYRO_COLUMNS})
_KIND.update({c: "accel" for c in ACCEL_COLUMNS})

# unit -> (kind, factor to SI)
_UNITS = {
    "s": ("time", 1.0),
    "ms": ("time", 1e-3),
    "rad": ("angle", 1.0),
    "deg": ("angle", math.pi / 180.0),
    "rad/s": ("rate", 1.0),
    "deg/s": ("rate", math.pi / 180.0),
    "rad/s^2": ("angular_accel", 1.0),
    "rad/s²": ("angular_accel", 1.0),
    "rad/s2": ("angular_accel", 1.0),
    "deg/s^2": ("angular_accel", math.pi / 180.0),
    "deg/s²": ("angular_accel", math.pi / 180.0),
    "deg/s2": ("angular_accel", math.pi / 180.0),
    "m/s^2": ("accel", 1.0),
    "m/s²": ("accel", 1.0),
    "m/s2": ("accel", 1.0),
    "g": ("accel", 9.80665),
    "m/s": ("speed", 1.0),
    "1": ("none", 1.0),
    "-": ("none", 1.0),
}
# Other spellings of the angle and time units above (case-insensitive, spaces ignored):
# "deg/sec", "DEG/S", "°/s", "degrees", "rad/sec^2", "°/s²", "sec" ... (_unit_of)
_ANGLE_SPELLINGS = {"deg": "deg", "degs": "deg", "degree": "deg", "degrees": "deg",
                    "°": "deg", "rad": "rad", "rads": "rad", "radian": "rad",
                    "radians": "rad"}
_TIME_SPELLINGS = {"s": "s", "sec": "s", "secs": "s", "second": "s", "seconds": "s",
                   "ms": "ms", "msec": "ms", "millisecond": "ms", "milliseconds": "ms"}
_SPELLED = re.compile(r"(?P<angle>[a-z°]+)(?:/(?P<per>s|sec|second)(?P<sq>\^2|2|²)?)?")
# Units that name degrees without being angles (temperatures): kept as given, not refused.
_NOT_ANGLE = re.compile(r"(°|deg|degs|degree|degrees)_?(c|f|celsius|fahrenheit)")
_SI = {"time": "s", "angle": "rad", "rate": "rad/s", "angular_accel": "rad/s^2",
       "accel": "m/s^2", "speed": "m/s", "none": "1"}
# The kinds a generic record converts to SI; its other units are kept as given.
_GENERIC_CONVERTED = ("time", "angle", "rate", "angular_accel")

#: Airspeeds a sidecar may declare, m/s: beyond any air vehicle outside it
#: (and the rig models' 1/V terms overflow for tiny V).
AIRSPEED_RANGE_MPS = (1e-3, 1e5)
#: Largest magnitude a record's value may have (after conversion to SI): far
#: beyond any measurement, and small enough that the estimators' sums of
#: squares cannot overflow double precision.
MAX_ABS_VALUE = 1e100
_DEFAULT_WRITE_UNITS = {"time": "s", "angle": "deg", "rate": "deg/s",
                        "accel": "m/s^2"}

#: Axes a maneuver may declare; ``bench`` is a servo bench run (sidlib's own).
AXES = ("pitch", "yaw", "roll", "lon", "lat", "bench")

#: Columns each axis must have; a tuple inside means "one of these".
REQUIRED_COLUMNS = {
    "pitch": (("eta_cmd", "eta"), "q", "theta"),
    "lon": (("eta_cmd", "eta"), "q", "theta"),
    "yaw": (("zeta_cmd", "zeta"), "r", "psi"),
    "roll": (("xi_cmd", "xi"), "p", "phi"),
    "lat": (("zeta_cmd", "zeta", "xi_cmd", "xi"), "p", "r", "phi", "psi"),
    "bench": (COMMAND_COLUMNS, SURFACE_COLUMNS),
}


def _unit_of(unit):
    """``(kind, factor to SI)`` of a unit string, or None when sidlib does not know it.

    A key of ``_UNITS`` as written, or a spelling of an angle or time unit:
    case and spaces aside, ``sec``/``second`` for ``s``, ``°``/``degree(s)``
    for ``deg``, ``radian(s)`` for ``rad``, ``/s^2``, ``/s2`` or ``/s²`` for
    an angular acceleration (``DEG/SEC``, ``°/s²``, ``radians/second``).
    """
    if not isinstance(unit, str):
        return None
    known = _UNITS.get(unit)
    if known is not None:
        return known
    u = "".join(unit.split()).lower()
    if u in _TIME_SPELLINGS:
        return _UNITS[_TIME_SPELLINGS[u]]
    m = _SPELLED.fullmatch(u)
    if m is None or m["angle"] not in _ANGLE_SPELLINGS:
        return None
    key = _ANGLE_SPELLINGS[m["angle"]] + ("" if m["per"] is None else "/s") + (
        "^2" if m["sq"] else "")
    return _UNITS[key]


def _looks_like_an_angle(unit):
    """True for a unit string naming degrees or radians (``deg/min``, ``mrad``, ``°/h``),
    but not a temperature (``°C``, ``degF``)."""
    u = "".join(unit.split()).lower()
    return (any(a in u for a in ("deg", "rad", "°"))
            and _NOT_ANGLE.fullmatch(u) is None)


def validate_units(units, *, file=None, generic=False):
    """Check a ``units`` map (column → unit) and return its SI factors.

    Parameters
    ----------
    units : dict of str to str
        Declared unit of each column.
    file : str, optional
        Named in error messages.
    generic : bool
        Rules of a generic record: angle units (and time) convert to SI,
        any other non-empty unit string is kept as given (factor 1), except
        one that names degrees or radians in a way sidlib cannot read
        (``deg/min``, ``mrad``): refused, not kept unconverted. For a
        rig maneuver (default) every unit must be one sidlib knows, of the
        right kind for a contract column.

    Returns
    -------
    dict of str to float
        Factor that converts each column to the units of
        :attr:`Maneuver.data`.

    Raises
    ------
    ManeuverError
        For a unit that is not a non-empty string, a unit sidlib does not
        know (rig maneuver; for a generic record, one that looks like an
        angle unit), or one of the wrong kind (e.g. ``q`` in ``deg``, or
        ``t`` in anything but ``s``/``ms``).

    Notes
    -----
    Angle and time units may be spelled ``deg/sec``, ``DEG/S``, ``°/s``,
    ``degrees``, ``rad/sec^2``, ``°/s²``, ``sec`` ...: case and spaces aside,
    ``sec``/``second`` for ``s``, ``°``/``degree(s)`` for ``deg``,
    ``radian(s)`` for ``rad``, and ``/s^2``, ``/s2`` or ``/s²``.

    Examples
    --------
    >>> validate_units({"t": "s", "u": "deg", "y": "cm"}, generic=True)["u"]
    0.017453292519943295
    >>> validate_units({"t": "sec", "q": "°/sec"}, generic=True)["q"]
    0.017453292519943295
    """
    if not isinstance(units, dict):
        raise ManeuverError(f"'units' must be a map of column to unit, got "
                            f"{_json_type(units)}", file=file, column="units")
    factors = {}
    for col, unit in units.items():
        if not isinstance(unit, str) or not unit.strip():
            raise ManeuverError(f"unit must be a non-empty string, got {unit!r}",
                                file=file, column=col)
        known = _unit_of(unit)
        want = "time" if col == "t" else (None if generic else _KIND.get(col))
        if known is None and generic:
            if want is None and _looks_like_an_angle(unit):
                raise ManeuverError(
                    f"unit {unit!r} looks like an angle unit but is not one sidlib can "
                    "read (deg, rad, deg/s, rad/s, deg/s^2, rad/s^2, or spellings such as "
                    "deg/sec, °/s, degrees): give the column in one of them",
                    file=file, column=col)
            if want is None:
                factors[col] = 1.0          # kept as given (cm, N, m/s² ...)
                continue
            known = (None, None)            # t in cm: say it is not a time
        if known is None:
            raise ManeuverError(
                f"unknown unit {unit!r} (known: {', '.join(_UNITS)})",
                file=file, column=col)
        kind, factor = known
        if want is not None and kind != want:
            raise ManeuverError(
                f"unit {unit!r} is not a unit of {want} "
                f"(use {', '.join(u for u, (k, _) in _UNITS.items() if k == want)})",
                file=file, column=col)
        factors[col] = factor if (not generic or kind in _GENERIC_CONVERTED) else 1.0
    return factors


def _data_unit(unit, generic):
    """Unit of a column's values once read (SI, or as given when kept)."""
    kind = (_unit_of(unit) or (None,))[0]
    if kind is None or (generic and kind not in _GENERIC_CONVERTED):
        return unit
    return _SI[kind]


def _json_type(v):
    """The JSON name of a value's type, for messages."""
    if v is None:
        return "null"
    if isinstance(v, bool):
        return "a boolean"
    if isinstance(v, (int, float)):
        return "a number"
    if isinstance(v, str):
        return "a string"
    if isinstance(v, (list, tuple)):
        return "a list"
    if isinstance(v, dict):
        return "an object"
    return type(v).__name__


def to_si(values, unit):
    """Convert ``values`` from ``unit`` to SI (s, rad, rad/s, m/s^2).

    Parameters
    ----------
    values : array_like
        Numbers in ``unit``.
    unit : str
        One of the units a sidecar may declare (``deg``, ``deg/s``, ``g`` ...).

    Returns
    -------
    ndarray
        The values in SI units.

    Examples
    --------
    >>> float(to_si(180.0, "deg"))
    3.141592653589793
    """
    return np.asarray(values, dtype=float) * _factor(unit)


def from_si(values, unit):
    """Convert ``values`` from SI to ``unit`` (inverse of :func:`to_si`).

    Parameters
    ----------
    values : array_like
        Numbers in SI units.
    unit : str
        Target unit.

    Returns
    -------
    ndarray
    """
    return np.asarray(values, dtype=float) / _factor(unit)


def _factor(unit):
    known = _unit_of(unit)
    if known is None:
        raise InputError(f"unknown unit {unit!r} (known: {', '.join(_UNITS)})")
    return known[1]


@dataclass(eq=False)
class Maneuver:
    """One maneuver: uniformly sampled signals in SI units and their metadata.

    Parameters
    ----------
    data : pandas.DataFrame
        One column per signal, indexed by time ``t`` [s]; angles in rad,
        rates in rad/s, accelerations in m/s^2.
    meta : dict
        The sidecar: ``axis``, ``airspeed_mps`` [m/s], ``sample_rate_hz``
        [Hz], ``units`` (the units of the file it came from, or to write),
        and optionally ``gyro_range_dps`` [deg/s], ``actuator``, ``input``,
        ``truth``.
    name : str
        The stem of the files.
    path : pathlib.Path, optional
        The CSV it was read from.

    Notes
    -----
    Treat a ``Maneuver`` as immutable: methods that change something
    (:meth:`copy`) return a new one.

    A maneuver read from a file (or built by :meth:`from_arrays`) holds its
    columns as read-only arrays and builds :attr:`data` on first access, so
    that work on the arrays (``m["q"]``, :attr:`t`, :attr:`columns`) never
    imports pandas (issue 12: the command line starts quickly).
    """

    data: pd.DataFrame
    meta: dict = field(default_factory=dict)
    name: str = "maneuver"
    path: pathlib.Path | None = None

    @classmethod
    def _of_arrays(cls, t, columns, meta, *, name="maneuver", path=None):
        """A maneuver on arrays (``t`` [s], column → SI array), its frame built when asked."""
        m = cls(None, meta, name=name, path=path)
        m._t = _frozen(t)
        m._columns = {c: _frozen(v) for c, v in columns.items()}
        return m

    @property
    def columns(self):
        """Names of the signal columns (tuple of str, without ``t``), in file order."""
        if self._columns is not None:
            return tuple(self._columns)
        return tuple(self._frame.columns)

    # -- construction -----------------------------------------------------
    @classmethod
    def from_arrays(cls, t_s, columns, *, axis=None, airspeed_mps=None, name="maneuver",
                    units=None, inputs=None, outputs=None, **meta):
        """Build a maneuver or a generic record from a time vector and columns.

        Parameters
        ----------
        t_s : array_like, s
            Uniformly spaced, increasing sample times: each step within 1e-3
            (or one written digit) of the median step, as a file's steps
            must be of its declared rate.  Times off a uniform grid by more
            than 1e-6 of a step (rounded timestamps) are spread evenly between
            the first and the last, as :func:`read_maneuver` does.
        columns : dict of str to array_like
            Signals: in SI units (rad, rad/s, m/s^2) for rig columns and
            angle-unit columns, in their declared unit for the kept units of
            a generic record (``cm``, ``N`` ...).
        axis : str, optional
            One of :data:`AXES`; required unless ``inputs``/``outputs`` make
            this a generic record.
        airspeed_mps : float, m/s, optional
            Tunnel speed or airspeed; omitted from the sidecar when None
            (never invented). Must lie in :data:`AIRSPEED_RANGE_MPS` (a
            ``bench`` run may give 0).
        name : str
            Stem used when written.
        units : dict, optional
            Units to write the file in; defaults to deg, deg/s, s, m/s^2 for
            rig columns. A generic record must give the unit of every column.
        inputs, outputs : sequence of str, optional
            Column names: give both to build a generic record.
        **meta
            Further sidecar entries (``actuator``, ``input``, ``truth``,
            ``description`` ...).

        Raises
        ------
        ManeuverError
            For the same time, value and sidecar rules as :func:`read_maneuver`
            (time not increasing or not uniform, a NaN, Inf or a magnitude
            above :data:`MAX_ABS_VALUE`, a column that is not 1-D of t's length,
            wrong types, an airspeed out of range, inputs naming absent
            columns ...), naming the column and the sample's index.
        """
        t = np.array(t_s, dtype=float)
        if t.ndim != 1 or t.size < 2:
            raise ManeuverError("t must be a 1-D array of at least 2 samples",
                                column="t")
        _check_values({"t": t}, None)
        t = _check_time(t, None, None)            # as the reader checks a file's times
        dt = (float(t[-1]) - float(t[0])) / (t.size - 1)
        cols = {k: np.array(v, dtype=float) for k, v in columns.items()}   # our own copies
        for k, v in cols.items():
            if v.ndim != 1:
                raise ManeuverError(f"must be a 1-D array of {t.size} samples (as t), got "
                                    f"shape {v.shape}", column=k)
            if v.shape != t.shape:
                raise ManeuverError(f"has {v.size} samples, t has {t.size}", column=k)
        _check_values(cols, None)                  # as the reader checks a file's cells
        generic = inputs is not None or outputs is not None
        if units is None:
            units = {"t": "s"}
            if not generic:
                for c in cols:
                    kind = _KIND.get(c)
                    if kind is not None:
                        units[c] = _DEFAULT_WRITE_UNITS[kind]
        m = {}                  # the brief's key order: axis, airspeed, rate, units
        if axis is not None:
            m["axis"] = axis
        if airspeed_mps is not None:
            m["airspeed_mps"] = airspeed_mps
        m["sample_rate_hz"] = float(round(1.0 / dt, 9))
        m["units"] = dict(units)
        m["units"].setdefault("t", "s")
        if generic:
            m["inputs"] = list(inputs) if isinstance(inputs, (list, tuple)) else inputs
            m["outputs"] = list(outputs) if isinstance(outputs, (list, tuple)) else outputs
        m.update(meta)
        _validate_meta(m, file=None, complete=False)
        _check_columns(m, ["t", *cols], file=None, csv_file=None, required=())
        if "airspeed_mps" in m:
            m["airspeed_mps"] = float(m["airspeed_mps"])
        return cls._of_arrays(t, cols, m, name=name)

    def copy(self, data=None, **meta_updates):
        """Return a new maneuver, optionally with new data or metadata entries."""
        meta = _copy.deepcopy(self.meta)
        meta.update(meta_updates)
        if data is None and self._columns is not None:   # read-only arrays: shared
            return Maneuver._of_arrays(self._t, self._columns, meta, name=self.name,
                                       path=self.path)
        return Maneuver(self.data.copy() if data is None else data, meta,
                        name=self.name, path=self.path)

    def _with_columns(self, columns, **meta_updates):
        """A copy with the columns ``columns`` (name → SI array) replaced, as :meth:`copy`.

        A maneuver on arrays gives one on arrays, sharing the columns not
        replaced (they are read-only); one on a frame gives a copy of the frame
        with the columns set (issue 12: correcting three gyros no longer builds
        and copies the whole DataFrame).  Every column named must exist.
        """
        if self._columns is None:
            data = self.data.copy()
            for c, v in columns.items():
                data[c] = v
            return self.copy(data=data, **meta_updates)
        meta = _copy.deepcopy(self.meta)
        meta.update(meta_updates)
        cols = dict(self._columns)
        for c, v in columns.items():
            if c not in cols:
                raise KeyError(c)
            cols[c] = np.array(v, dtype=float)
        return Maneuver._of_arrays(self._t, cols, meta, name=self.name, path=self.path)

    # -- convenient views -------------------------------------------------
    @property
    def t(self):
        """Sample times, s (ndarray)."""
        if self._t is not None:
            return self._t
        return self._frame.index.to_numpy(dtype=float)

    @property
    def dt(self):
        """Sample interval, s."""
        return 1.0 / self.sample_rate_hz

    @property
    def sample_rate_hz(self):
        """Sample rate, Hz."""
        return float(self.meta["sample_rate_hz"])

    @property
    def duration_s(self):
        """Record length T = N·dt, s (the T of the band rule 2/T)."""
        return len(self.t) * self.dt

    @property
    def axis(self):
        """Declared axis: pitch, yaw, roll, lon, lat, bench, or None (generic record)."""
        return self.meta.get("axis")

    @property
    def is_generic(self):
        """True for a generic record (sidecar ``inputs``/``outputs``), False for a rig maneuver."""
        return "inputs" in self.meta or "outputs" in self.meta

    @property
    def inputs(self):
        """Input column names of a generic record (tuple of str).

        None for a rig maneuver: which of its columns drive a model
        (commands through an actuator, or measured deflections) depends on
        the model, see :data:`REQUIRED_COLUMNS`.
        """
        return tuple(self.meta["inputs"]) if self.is_generic else None

    @property
    def outputs(self):
        """Output column names of a generic record (tuple of str); None for a rig maneuver."""
        return tuple(self.meta["outputs"]) if self.is_generic else None

    @property
    def description(self):
        """What the record is (the sidecar's ``description``), or None."""
        return self.meta.get("description")

    @property
    def airspeed_mps(self):
        """Tunnel speed or airspeed, m/s; None when the sidecar gives none."""
        v = self.meta.get("airspeed_mps")
        return None if v is None else float(v)

    @property
    def units(self):
        """Units of the file (column → unit); see :attr:`data_units` for the data."""
        return dict(self.meta.get("units", {}))

    @property
    def data_units(self):
        """Unit of each column of :attr:`data` (column → unit).

        SI (``s``, ``rad``, ``rad/s``, ``rad/s^2``, ``m/s^2``) for every
        converted column; a generic record's other units (``cm``, ``N``,
        ``g`` ...) as declared, since their values are kept as given.
        Columns of a rig maneuver without a declared unit are left out.
        """
        units, generic = self.units, self.is_generic
        return {c: _data_unit(units[c], generic)
                for c in ("t", *self.columns) if c in units}

    @property
    def truth(self):
        """True parameter values for simulated data ({} when unknown)."""
        return dict(self.meta.get("truth", {}) or {})

    @property
    def actuator(self):
        """Actuator metadata (wn, zeta, rate_limit_dps, ...) or None."""
        return self.meta.get("actuator")

    def __getitem__(self, column):
        """Column ``column`` as an ndarray in SI units."""
        if self._columns is not None:
            try:
                return self._columns[column]
            except (KeyError, TypeError):
                pass                    # pandas' own error for a missing column
        return self.data[column].to_numpy(dtype=float)

    def __repr__(self):
        cols = ", ".join(self.columns)
        kind = (f"inputs={list(self.inputs)}, outputs={list(self.outputs)}" if self.is_generic
                else f"axis={self.axis!r}")
        return (f"Maneuver({self.name!r}, {kind}, "
                f"{len(self.t)} samples at {self.sample_rate_hz:g} Hz, "
                f"T={self.duration_s:.2f} s, columns=[{cols}])")


# -- reading ---------------------------------------------------------------

def _sidecar_path(csv_path):
    return csv_path.with_suffix(".json")


def _csv_path(path):
    """The CSV of a maneuver named by ``path``: ``NAME.csv``; ``NAME.json`` (its sidecar)
    or the stem ``NAME`` name the same pair (``.csv`` appended to any other name)."""
    csv_path = pathlib.Path(path)
    if csv_path.suffix.lower() == ".json":
        return csv_path.with_suffix(".csv")
    if csv_path.suffix.lower() != ".csv":
        return csv_path.with_name(csv_path.name + ".csv")
    return csv_path


def read_metadata(path):
    """A maneuver's sidecar, read and checked as :func:`read_maneuver` reads it.

    Parameters
    ----------
    path : str or path-like
        ``NAME.csv``, ``NAME.json`` or ``NAME`` (the pair's name).

    Returns
    -------
    dict

    Raises
    ------
    ManeuverError
        A missing or unreadable sidecar, or a value of the wrong type, naming the file.
    """
    return _read_meta(_sidecar_path(_csv_path(path)))


def _read_meta(json_path):
    if not json_path.is_file():
        raise ManeuverError("metadata sidecar not found (a maneuver is NAME.csv + NAME.json)",
                            file=json_path)
    try:
        meta = json.loads(json_path.read_bytes().decode("utf-8-sig"))   # a BOM: dropped
    except json.JSONDecodeError as exc:
        raise ManeuverError(f"not valid JSON: {exc.msg} at line {exc.lineno}",
                            file=json_path) from None
    except UnicodeDecodeError:
        raise ManeuverError("not a UTF-8 text file", file=json_path) from None
    except RecursionError:
        raise ManeuverError("JSON nested too deeply", file=json_path) from None
    _validate_meta(meta, file=json_path)
    return meta


# Sidecar numbers that must be finite when present: key -> (lower bound, strict).
_INPUT_NUMBERS = ("start_s", "pulse_width_s", "amplitude_deg", "duration_s", "f0_hz",
                  "f1_hz", "quiet_s")
_ACTUATOR_NUMBERS = {"wn": (0.0, True), "wn_rad_s": (0.0, True), "zeta": (0.0, True),
                     "gain": (None, False), "rate_limit_dps": (0.0, True),
                     "position_limit_deg": (0.0, True)}
_GYRO_ERROR_KEYS = tuple(f"{k}_{g}" for g in GYRO_COLUMNS for k in ("lambda", "b"))


def _number(value, key, file, *, minimum=None, strict=True, maximum=None):
    """``value`` as a float, or a ManeuverError naming ``key``."""
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise ManeuverError(f"must be a number, got {_json_type(value)}",
                            file=file, column=key)
    try:
        v = float(value)
    except OverflowError:
        v = math.inf
    if not math.isfinite(v):
        raise ManeuverError(f"must be a finite number, got {str(value)[:20]}"
                            + ("..." if len(str(value)) > 20 else ""), file=file, column=key)
    if minimum is not None and (v <= minimum if strict else v < minimum):
        raise ManeuverError(f"must be {'above' if strict else 'at least'} {minimum:g}, "
                            f"got {v:g}", file=file, column=key)
    if maximum is not None and v > maximum:
        raise ManeuverError(f"must be at most {maximum:g}, got {v:g}", file=file, column=key)
    return v


def _names(value, key, file):
    if (not isinstance(value, list) or not value
            or not all(isinstance(c, str) and c.strip() for c in value)):
        raise ManeuverError(f"must be a non-empty list of column names, got "
                            f"{_json_type(value)}" + (f" {value!r}" if isinstance(value, list)
                                                      else ""), file=file, column=key)
    dup = sorted({c for c in value if value.count(c) > 1})
    if dup:
        raise ManeuverError(f"names column {dup[0]!r} twice", file=file, column=key)
    if "t" in value:
        raise ManeuverError("cannot name the time column 't'", file=file, column=key)


def _check_actuator(act, key, file):
    if "wn" not in act and "wn_rad_s" not in act:
        # one servo per surface: {"eta": {...}, ...}
        if not act or not all(isinstance(v, dict) for v in act.values()):
            raise ManeuverError("must give 'wn' [rad/s] and 'zeta', or one such object "
                                "per surface", file=file, column=key)
        for surface, one in act.items():
            _check_actuator(one, f"{key}.{surface}", file)
        return
    if "zeta" not in act:
        raise ManeuverError("missing 'zeta'", file=file, column=key)
    for k, (lo, strict) in _ACTUATOR_NUMBERS.items():
        v = act.get(k)
        if v is None and k in ("gain", "rate_limit_dps", "position_limit_deg"):
            continue                      # optional (null: no limit / unit gain)
        if k in act or k in ("zeta",):
            _number(v, f"{key}.{k}", file, minimum=lo, strict=strict)


def _validate_meta(meta, *, file, complete=True):
    """Check a sidecar's keys and value types (the one place for these rules).

    ``complete=False`` (a record built in Python) skips the required-key
    checks but checks every value that is given.
    """
    if not isinstance(meta, dict):
        raise ManeuverError(f"metadata must be a JSON object, got {_json_type(meta)}",
                            file=file)
    generic = "inputs" in meta or "outputs" in meta
    if generic:
        for key in ("inputs", "outputs"):
            if key not in meta:
                raise ManeuverError("a generic record declares both 'inputs' and 'outputs'",
                                    file=file, column=key)
            _names(meta[key], key, file)
        both = sorted(set(meta["inputs"]) & set(meta["outputs"]))
        if both:
            raise ManeuverError(f"column {both[0]!r} is both an input and an output",
                                file=file, column="outputs")
    required = ("sample_rate_hz", "units") if generic else (
        ("axis", "sample_rate_hz", "units") if meta.get("axis") == "bench"
        else ("axis", "airspeed_mps", "sample_rate_hz", "units"))
    for key in required if complete else ():
        if key not in meta:
            raise ManeuverError("missing required key"
                                + (" (or declare 'inputs' and 'outputs': a generic record)"
                                   if key == "axis" else ""), file=file, column=key)
    if "axis" in meta and (not isinstance(meta["axis"], str) or meta["axis"] not in AXES):
        raise ManeuverError(f"unknown axis {meta['axis']!r} (one of {', '.join(AXES)})",
                            file=file, column="axis")
    if "sample_rate_hz" in meta:
        _number(meta["sample_rate_hz"], "sample_rate_hz", file, minimum=0.0)
    if "airspeed_mps" in meta:
        v = meta["airspeed_mps"]
        if not (meta.get("axis") == "bench" and v == 0 and not isinstance(v, bool)):
            # a bench run may say 0 (still air); anything else flies
            lo, hi = AIRSPEED_RANGE_MPS
            v = _number(v, "airspeed_mps", file, minimum=0.0, maximum=hi)
            if v < lo:
                raise ManeuverError(f"must be at least {lo:g} m/s, got {v:g}",
                                    file=file, column="airspeed_mps")
    if "units" in meta:
        validate_units(meta["units"], file=file, generic=generic)
    if "gyro_range_dps" in meta:
        _number(meta["gyro_range_dps"], "gyro_range_dps", file, minimum=0.0)
    if "description" in meta and not isinstance(meta["description"], str):
        raise ManeuverError(f"must be a string, got {_json_type(meta['description'])}",
                            file=file, column="description")
    for key in ("actuator", "input", "truth"):
        v = meta.get(key)
        if v is not None and not isinstance(v, dict):
            raise ManeuverError(f"must be an object (or null), got {_json_type(v)}",
                                file=file, column=key)
    if meta.get("actuator"):
        _check_actuator(meta["actuator"], "actuator", file)
    for k in _INPUT_NUMBERS:
        if (meta.get("input") or {}).get(k) is not None:
            _number(meta["input"][k], f"input.{k}", file)
    truth = meta.get("truth") or {}
    nested = truth.get("gyro_errors")
    if nested is not None and not isinstance(nested, dict):
        raise ManeuverError(f"must be an object, got {_json_type(nested)}",
                            file=file, column="truth.gyro_errors")
    for where, d in (("truth", truth), ("truth.gyro_errors", nested or {})):
        for k in _GYRO_ERROR_KEYS:
            if k in d:
                _number(d[k], f"{where}.{k}", file)


def _check_columns(meta, header, *, file, csv_file, required=None):
    """Columns against the sidecar: inputs/outputs present, required rig
    columns present, a unit declared for each (the generic record: for all)."""
    generic = "inputs" in meta or "outputs" in meta
    cols = set(header)
    if "t" not in cols:
        raise ManeuverError("missing required column", file=csv_file, column="t")
    if generic:
        for key in ("inputs", "outputs"):
            for c in meta[key]:
                if c not in cols:
                    raise ManeuverError(f"{key} names column {c!r}, which is not in "
                                        f"{csv_file or 'the record'}", file=file, column=key)
    axis = meta.get("axis")
    need = required if required is not None else (() if generic or axis is None
                                                   else REQUIRED_COLUMNS[axis])
    for n in need:
        options = (n,) if isinstance(n, str) else tuple(n)
        if not any(o in cols for o in options):
            raise ManeuverError(
                "missing required column" + (f" for axis {axis!r}" if axis else "")
                + (f" (one of {', '.join(options)})" if len(options) > 1 else ""),
                file=csv_file, column=options[0])
    units = meta.get("units", {})
    for col in header:
        if col not in units and (generic or col in _KIND):
            raise ManeuverError("no unit declared in the sidecar's 'units'",
                                file=file, column=col)


def _read_header(csv_path):
    """The raw header row (pandas renames duplicates, so read it ourselves).

    A UTF-8 byte-order mark (what Excel writes) is dropped; a first line that
    is a ``#`` comment, or has no comma but semicolons or tabs, is refused
    saying so.
    """
    try:
        with open(csv_path, newline="", encoding="utf-8-sig") as f:
            header = next(_csv.reader(f), None)
    except UnicodeDecodeError:
        raise ManeuverError("not a UTF-8 text file", file=csv_path) from None
    except _csv.Error as exc:
        raise ManeuverError(f"not a readable CSV: {exc}", file=csv_path) from None
    if not header:
        raise ManeuverError("empty file (no header row)", file=csv_path)
    first = ",".join(header)
    if first.lstrip().startswith("#"):
        shown = first.strip()[:40] + ("..." if len(first.strip()) > 40 else "")
        raise ManeuverError(f"line 1 is a comment ({shown!r}): the first line must be the "
                            "header row (remove the comment lines)", file=csv_path)
    if len(header) == 1:
        for sep, name in ((";", "';'"), ("\t", "tabs")):
            if sep in first:
                raise ManeuverError(f"the header has no comma; it looks separated by {name}: "
                                    "write the CSV with commas", file=csv_path)
    header = [c.strip() for c in header]
    for i, c in enumerate(header):
        if not c:
            raise ManeuverError("empty column name in the header", file=csv_path,
                                column=f"#{i + 1}")
        if header.index(c) != i:
            raise ManeuverError("duplicate column name in the header", file=csv_path,
                                column=c)
    return header


def _parse_numeric(raw, csv_path):
    """Turn the string frame into floats, naming the first bad cell."""
    out = {}
    for col in raw.columns:
        s = raw[col].str.strip()
        num = pd.to_numeric(s, errors="coerce")
        bad = num.isna() & ~s.str.lower().isin(["nan", "+nan", "-nan"])
        if bad.any():
            i = int(np.flatnonzero(bad.to_numpy())[0])
            val = s.iloc[i]
            what = "empty cell" if val == "" else f"not a number: {val!r}"
            raise ManeuverError(what, file=csv_path, column=col, row=i + 1)
        arr = num.to_numpy(dtype=float)
        finite = np.isfinite(arr)
        if not finite.all():
            i = int(np.flatnonzero(~finite)[0])
            raise ManeuverError(f"{'NaN' if np.isnan(arr[i]) else 'Inf'} value",
                                file=csv_path, column=col, row=i + 1)
        out[col] = arr
    return out


def _parse_clean(csv_path, header):
    """The columns as floats when every cell is a finite number, else None.

    The fast path of :func:`read_maneuver`: numbers with a fixed count of
    decimals (what ``sidlib simulate`` writes) by :func:`_parse_fixed_decimals`,
    anything else by ``numpy.loadtxt``'s C reader straight to floats
    (correctly rounded, as is ``pandas.to_numeric`` on the strict path; a
    test checks they agree), without importing pandas.  Anything loadtxt
    does not accept cleanly (a non-numeric or empty cell, a ragged row, a
    quoted cell, NaN/Inf, no rows) returns None and the strict reader
    (:func:`_parse_numeric`) finds and names it.
    """
    try:
        with open(csv_path, "rb") as f:
            f.readline()                  # the header, read by _read_header
            arr = _parse_fixed_decimals(f.read(), len(header))
    except OSError:
        arr = None
    if arr is None:
        try:
            with open(csv_path, encoding="utf-8", newline="") as f, warnings.catch_warnings():
                warnings.simplefilter("ignore")   # "input contained no data": the strict path says so
                next(f, None)                 # the header, read by _read_header
                arr = np.loadtxt(f, dtype=float, delimiter=",", comments=None, ndmin=2).T
        except (ValueError, TypeError, UnicodeDecodeError):
            return None
    if arr.shape[1] == 0 or arr.shape[0] != len(header) or not np.isfinite(arr).all():
        return None
    arr = np.ascontiguousarray(arr)       # one contiguous row per column
    return dict(zip(header, arr))


_POW10 = np.array([float(10 ** k) for k in range(23)])     # exact doubles


def _parse_fixed_decimals(body, n_cols):
    """Rows of decimals with one count of decimals (bytes after the header) as floats, or None.

    Every field must be: leading spaces, an optional ``-``, one or more
    digits, a point and the same number ``k >= 1`` of digits as the first
    field (``%.6f`` gives ``-12.345678``), at most 15 digits; rows end in
    ``\n`` (the last may not).  The value is the integer ``m`` of the digits
    divided by ``10^k``: ``m`` and ``10^k`` are exact doubles and IEEE
    division rounds correctly, so the result is the correctly rounded
    decimal, bit for bit what ``numpy.loadtxt`` (strtod) gives, from a
    few passes over the fields' last bytes (~0.3 ms for 10 000 cells
    against loadtxt's ~2 ms, one strtod per cell).  Anything else (other
    decimals, exponents, ``+``, NaN/Inf, quotes, tabs, ``\r``, empty fields
    or lines, ragged rows) returns None for the general reader.  Written by
    hand: numpy's readers parse every cell through strtod, and the faster
    ones of pandas and pyarrow cost 0.2-0.4 s to import in a fresh
    ``sidlib estimate``.

    Parameters
    ----------
    body : bytes
        The CSV after its header line.
    n_cols : int
        Columns per row.

    Returns
    -------
    ndarray (n_cols, n_rows) or None
    """
    b = np.frombuffer(body, dtype=np.uint8)
    if b.size == 0:
        return None
    if b[-1] != 10:
        b = np.append(b, np.uint8(10))
    seps = np.flatnonzero((b == 44) | (b == 10))       # each field's end
    is_nl = b[seps] == 10
    n_rows = seps.size // max(n_cols, 1)
    if (n_rows == 0 or seps.size != n_rows * n_cols
            or np.count_nonzero(is_nl) != n_rows or not is_nl[n_cols - 1::n_cols].all()):
        return None                                    # ragged rows
    length = np.diff(seps, prepend=-1) - 1
    first = body[:seps[0]]
    if b"." not in first:
        return None
    k = len(first) - 1 - first.rfind(b".")
    if not 1 <= k <= 14 or length.min() < k + 2 or length.max() > 24:
        return None
    if not (b[seps - (k + 1)] == 46).all():
        return None                                    # the point not k digits from the end
    m = np.zeros(seps.size, dtype=np.int64)
    for j in range(1, k + 1):                          # the decimals
        d = b[seps - j] - np.uint8(48)
        if not (d < 10).all():
            return None
        m += d.astype(np.int64) * 10 ** (j - 1)
    # the integer part, right to left: digits (at least one), then a '-', then spaces
    out = np.zeros(seps.size, dtype=bool)             # past the digits (a sign or a space seen)
    neg = np.zeros(seps.size, dtype=bool)
    for j in range(k + 2, int(length.max()) + 1):
        here = length >= j
        c = b[np.where(here, seps - j, 0)]
        d = c - np.uint8(48)
        dig = here & (d < 10)
        minus = here & (c == 45)
        space = here & (c == 32)
        if (((dig | minus) & out) | (here & ~(dig | minus | space))).any():
            return None
        if j - 2 >= 15:
            if dig.any():
                return None                            # more than 15 digits: not exact
        else:
            m += np.where(dig, d, 0).astype(np.int64) * 10 ** (j - 2)
        neg |= minus
        out |= minus | space
    if not ((b[seps - (k + 2)] - np.uint8(48)) < 10).all() or m.max() >= 2 ** 53:
        return None                                    # no integer digit; or not exact
    x = m / _POW10[k]
    x = np.where(neg, -x, x)
    return x.reshape(n_rows, n_cols).T


#: Times written with a last digit coarser than this fraction of a step cannot
#: be told from a timing fault by their text (``_check_time``).
_COARSEST_TIME_DIGIT = 0.25


def _time_resolution(t):
    """The last decimal digit the times were written to, s (0.0 when not decimal).

    ``10**-d`` for the fewest decimals ``d`` (0-9) that write every value to
    within a thousandth of that digit.  Floats parsed from ``d``-decimal text
    meet that by far (``|t| 10**d`` eps); times of full precision meet it for
    no ``d`` (each sample would have to fall within 1e-3 of a digit by
    chance).  Written by hand: numpy has no inverse of ``round``.
    """
    for d in range(10):
        r = t * 10.0 ** d
        if np.all(np.abs(r - np.rint(r)) <= 1e-3):
            return 10.0 ** -d
    return 0.0


def _check_time(t, sample_rate_hz, csv_path):
    """The record's times, checked against the declared rate; on one uniform grid.

    Every step must lie within :data:`~sidlib._grid.CSV_RTOL` of ``1 /
    sample_rate_hz`` (``sample_rate_hz`` None: of the median step), widened
    by the last digit the times were written to (two roundings of half a
    digit each), so long as that digit is at most a quarter of a step: a
    60 Hz log written to the millisecond has steps of 16 and 17 ms, a
    dropped or doubled sample is a whole step off.  The estimators, the servo
    and the transforms take a grid uniform to
    :data:`~sidlib._grid.SAMPLING_RTOL` (1e-6 of a step); times that pass
    here but not there are returned as ``np.linspace(t[0], t[-1], N)``: the
    same first and last sample, the text's rounding spread evenly.  Times
    uniform to a quarter of that come back as given.  ``csv_path`` None (an
    in-memory record) names the sample's index instead of the file's row.

    The digit is inferred from the values (:func:`_time_resolution`), so times
    at a step of whole digits (100 Hz: every time a multiple of 0.01 s, written
    ``0.010000`` or ``0.01``) show the grid's digit, not a rounding: rounding to
    it keeps each step whole, so such a digit widens nothing and is not called
    too coarse, and a dropped or doubled sample is named as one.  Times whose
    every step is alike but not the declared one are named as a rate that is
    not the declared one (both rates), not as a fault of their first row.
    """
    if t.size < 2:
        raise ManeuverError("record has fewer than 2 samples", file=csv_path, column="t")
    mean = (float(t[-1]) - float(t[0])) / (t.size - 1)
    # no declared rate: the median step, which one dropped or doubled sample does not move
    step = float(np.median(np.diff(t))) if sample_rate_hz is None else 1.0 / float(sample_rate_hz)
    dt, i = first_off_step(t, step, rtol=CSV_RTOL)
    # the step a digit is measured against: the declared one, else the mean (a median of
    # rounded steps is itself rounded: 24 Hz to 0.01 s has steps of 0.04 and 0.05 s)
    scale = abs(mean if sample_rate_hz is None else step) * (1.0 + 1e-9)
    digit = 0.0
    if i is not None:                # only then: the digits' cost is for rounded times alone
        digit = _time_resolution(t)
        if digit > _COARSEST_TIME_DIGIT * scale and _a_step_of_whole_digits(
                t, step, digit, declared=sample_rate_hz is not None):
            # times at a step of whole digits (100 Hz, 0.01 s, however many zeros are
            # written): rounding to the digit keeps every step whole, so the digit is the
            # grid's, not a rounding that could hide a timing fault
            digit = 0.0
        if 0.0 < digit <= _COARSEST_TIME_DIGIT * scale:
            # a rounded step is one of the two multiples of the digit around the true step,
            # so it is within one digit of the declared step and of the median one
            dt, i = first_off_step(t, step, rtol=CSV_RTOL, atol=digit * (1.0 + 1e-6))
    if i is None:
        # kept as given only when uniform well within what every consumer tests, whichever
        # step it tests against (the first: estimators, servo; the mean: transforms)
        if first_off_step(t, mean, rtol=SAMPLING_RTOL / 4, atol=SAMPLING_ATOL / 4)[1] is None:
            return t
        return np.linspace(t[0], t[-1], t.size)
    # a non-positive step is off the grid too: name the first one before any other
    back = np.flatnonzero(np.diff(t) <= 0)
    where = {"file": csv_path, "column": "t"}
    if back.size:
        i = int(back[0])
    if csv_path is not None:
        where["row"], at = i + 2, ""
    else:
        at = f" at index {i + 1}"
    coarse = ("" if digit <= _COARSEST_TIME_DIGIT * scale else
              f"; the times are written to {digit:g} s, too coarse to tell a step of "
              f"{scale:.6g} s from a timing fault: write them with more digits")
    if back.size:
        doubled = ("; the same time twice: a doubled row?" if t[i + 1] == t[i] and not coarse
                   else "")
        raise ManeuverError(
            f"time is not increasing ({t[i]:g} s then {t[i + 1]:g} s{at}){coarse}{doubled}",
            **where)
    if sample_rate_hz is not None:
        # every step alike, but not the declared one: the rate is wrong, not a sample
        # (the mean step: the median of rounded steps is itself rounded)
        tol = digit * (1.0 + 1e-6) if digit <= _COARSEST_TIME_DIGIT * scale else 0.0
        if mean > 0 and first_off_step(t, mean, rtol=CSV_RTOL, atol=tol)[1] is None:
            raise ManeuverError(
                f"the times step {mean:.4g} s ({1.0 / mean:.4g} Hz) against sample_rate_hz "
                f"{sample_rate_hz:g} ({step:.6g} s): correct the sidecar's sample_rate_hz "
                "or the times", file=csv_path, column="t")
    rate = ("" if sample_rate_hz is None else f" (sample_rate_hz {sample_rate_hz:g})")
    raise ManeuverError(
        f"non-uniform sampling: step {t[i + 1] - t[i]:.6g} s{at}, expected {dt:.6g} s{rate}"
        f"{coarse or _step_fault(t[i + 1] - t[i], dt)}", **where)


def _a_step_of_whole_digits(t, step, digit, *, declared):
    """True when the times' grid steps a whole number (1, 2 ...) of ``digit``.

    ``step`` is the declared step (``declared``), or the median step, itself a
    multiple of the digit when the times are: then the grid's step only when
    all steps but one (or 1 %) are it, as a grid rounded at another step has
    steps of two values (60 Hz to 1 ms: 16 and 17 ms).
    """
    n = step / digit
    if n < 1.0 - 1e-6 or abs(n - round(n)) > 1e-6 * n:
        return False
    if declared:
        return True
    off = ~(np.abs(np.diff(t) - step) <= 1e-3 * digit)
    return np.count_nonzero(off) <= max(1, 0.01 * off.size)


def _step_fault(step, expected):
    """What an off step looks like, for the message: samples missing, or one too many."""
    n = step / expected
    if n > 1.5 and abs(n - round(n)) <= 0.1:
        k = round(n) - 1
        return "; one sample missing?" if k == 1 else f"; {k} samples missing?"
    if 0.0 < n < 0.75 and abs(1.0 / n - round(1.0 / n)) <= 0.1 * round(1.0 / n):
        return "; a sample too many?"
    return ""


def read_maneuver(path, *, required=None, gyro_range_rad_s=None):
    """Read and validate a maneuver (``NAME.csv`` + ``NAME.json``).

    Parameters
    ----------
    path : str or path-like
        The CSV file, or its sidecar ``NAME.json`` (the CSV beside it is
        read), or the stem (``.csv`` is appended when missing).
    required : sequence of str, optional
        Columns that must be present; defaults to those of the declared
        axis (:data:`REQUIRED_COLUMNS`), none beyond ``inputs``/``outputs``
        for a generic record.
    gyro_range_rad_s : float, optional, rad/s
        Gyro full-scale range for the saturation check; defaults to the
        sidecar's ``gyro_range_dps``. With neither, only clipping seen in
        the data is warned of (see :func:`find_saturation`); pass
        :data:`GYRO_RANGE_RAD_S` to judge against the paper's ±150 deg/s.

    Returns
    -------
    Maneuver
        Samples in SI units (s, rad, rad/s, m/s^2; a generic record's
        non-angle units as given, see :attr:`Maneuver.data_units`), the
        sidecar as ``meta``.  Times that pass the check below but are off
        a uniform grid by more than 1e-6 of a step (times written with a
        few digits) are spread evenly between the file's first and last:
        the estimators need a grid uniform to 1e-6.

    Raises
    ------
    ManeuverError
        Naming file, column (or sidecar key) and row, for: a missing file or
        sidecar key, a sidecar value of the wrong JSON type (``units``,
        ``actuator``, ``input``, ``truth`` not objects, a non-numeric
        ``gyro_range_dps`` or ``input.start_s`` ...), an airspeed that is
        not a finite number in :data:`AIRSPEED_RANGE_MPS` (0 is an error,
        except for a ``bench`` run), ``inputs``/``outputs`` that are not
        lists of CSV column names, duplicate or empty header names, missing
        required columns, non-numeric values, NaN/Inf, magnitudes above
        :data:`MAX_ABS_VALUE`, non-monotonic or non-uniform time (a step
        more than 1e-3 of ``1 / sample_rate_hz`` off it, or more than the
        last digit the times are written to, when that digit is at most a
        quarter of a step), unknown, empty or wrong-kind units.

    Warns
    -----
    SaturationWarning
        When gyro samples sit at the range limit, or (no range known) are
        flat at the column's extreme value, with their count and rows.

    Notes
    -----
    The files are only read, never modified.
    """
    csv_path = _csv_path(path)
    if not csv_path.is_file():
        raise ManeuverError("file not found", file=csv_path)
    json_path = _sidecar_path(csv_path)
    meta = _read_meta(json_path)
    generic = "inputs" in meta
    header = _read_header(csv_path)
    _check_columns(meta, header, file=json_path, csv_file=csv_path, required=required)
    values = _parse_clean(csv_path, header)
    if values is None:                    # something is wrong: find and name it
        try:
            raw = pd.read_csv(csv_path, dtype=str, keep_default_na=False,
                              skipinitialspace=True, encoding="utf-8")
        except pd.errors.EmptyDataError:
            raise ManeuverError("empty file (no header row)", file=csv_path) from None
        except (pd.errors.ParserError, UnicodeDecodeError) as exc:
            raise ManeuverError(f"not a readable CSV: {str(exc).splitlines()[0]}",
                                file=csv_path) from None
        raw.columns = header
    factors = validate_units(meta["units"], file=json_path, generic=generic)
    if values is None:
        if raw.shape[0] == 0:
            raise ManeuverError("no data rows", file=csv_path)
        values = _parse_numeric(raw, csv_path)
    t = _check_time(values.pop("t") * factors["t"], meta["sample_rate_hz"], csv_path)

    data = {c: v * factors.get(c, 1.0) for c, v in values.items()}
    _check_values(data, csv_path, parsed=True)
    m = Maneuver._of_arrays(t, data, meta, name=csv_path.stem, path=csv_path)
    for found in find_saturation(m, gyro_range_rad_s).values():
        warnings.warn(f"{csv_path}: {found.describe()}", SaturationWarning, stacklevel=2)
    return m


class _FrameField:
    """``Maneuver.data``: the DataFrame given, or built from the arrays on first access.

    A data descriptor on the dataclass field, so that ``Maneuver(df, meta)``,
    ``dataclasses.replace(m, data=df)`` and pickling work as on a plain field.
    """

    def __get__(self, obj, owner=None):
        if obj is None:
            return self
        d = obj.__dict__
        frame = d.get("_frame")
        if frame is None and d.get("_columns") is not None:
            frame = d["_frame"] = pd.DataFrame(dict(d["_columns"]),
                                               index=pd.Index(d["_t"], name="t"))
            # from now on the frame is the maneuver: a user may edit it in place
            # (m.data["q"] *= 2), and m["q"], m.t and m.columns must see that
            d["_t"] = d["_columns"] = None
        return frame

    def __set__(self, obj, value):
        obj.__dict__.update(_frame=value, _t=None, _columns=None)


Maneuver.data = _FrameField()
Maneuver.data.__doc__ = """The signals (pandas.DataFrame), one column each, indexed by ``t`` [s].

Angles in rad, rates in rad/s, accelerations in m/s^2 (a generic record's
kept units as declared, see :attr:`Maneuver.data_units`).  Built on first
access when the maneuver holds arrays (read from a file, or from_arrays).
"""


def _frozen(values):
    """A maneuver's own float array, made read-only (its columns are not edited in place)."""
    a = np.asarray(values, dtype=float)
    a.flags.writeable = False
    return a


def _check_values(data, file, *, parsed=False):
    """Refuse a NaN, an Inf or a value beyond MAX_ABS_VALUE, naming its cell.

    ``data``: column → SI array.  The cell is the file's row, or with ``file``
    None (a record in memory) the sample's index, as the time checks name it.
    ``parsed``: the values were read finite from the file, so an Inf is a
    unit conversion's overflow, a magnitude like the others.
    """
    rows = [int(np.argmax(bad)) if bad.any() else None      # NaN fails <= too
            for bad in (~(np.abs(v) <= MAX_ABS_VALUE) for v in data.values())]
    hits = [(i, j) for j, i in enumerate(rows) if i is not None]
    if not hits:
        return
    i, j = min(hits)                  # the first row, then the first column in it
    column = list(data)[j]
    x = float(data[column][i])
    what, why = ((f"magnitude above {MAX_ABS_VALUE:g} (in SI units)",
                  ": not a measurement (check the units)") if math.isfinite(x) or parsed
                 else ("NaN value" if math.isnan(x) else "Inf value", ""))
    if file is None:
        raise ManeuverError(f"{what} at index {i}{why}", column=column)
    raise ManeuverError(what + why, file=file, column=column, row=i + 1)


@dataclass(frozen=True)
class GyroSaturation:
    """Saturated samples of one gyro column, as :func:`find_saturation` found them.

    Attributes
    ----------
    column : str
        The gyro column (``p``, ``q`` or ``r``; in a generic record also any
        column in a rate unit).
    count : int
        Number of saturated samples.
    runs : tuple of (int, int)
        First and last data row (1-based, the header not counted) of each
        run of consecutive saturated samples, in order.
    range_rad_s : float or None, rad/s
        The range the samples were judged against; None when no range was
        known and the samples were seen flat at the column's extreme value.
    extremes_rad_s : tuple of float, rad/s
        The flat extreme values (data-only check); empty otherwise. In the
        column's own unit for a generic record's ``p``/``q``/``r`` whose
        unit is no rate (kept as given).
    unit : str
        The column's unit in its file (a rate unit), else the unit its
        values are held in, for the message.
    """

    column: str
    count: int
    runs: tuple
    range_rad_s: float | None
    extremes_rad_s: tuple = ()
    unit: str = "rad/s"

    def describe(self):
        """One line saying what was found, where, and (data-only) how to check it exactly."""
        if self.range_rad_s is not None:
            return (f"column {self.column}, row {self.runs[0][0]}: {self.count} saturated "
                    f"gyro sample(s) at ±{math.degrees(self.range_rad_s):g} deg/s")
        shown = [f"{a}-{b}" for a, b in self.runs[:3]] + (["…"] if len(self.runs) > 3 else [])
        rate = (_unit_of(self.unit) or ("",))[0] == "rate"
        values = "/".join(f"{v / (_factor(self.unit) if rate else 1.0):.6g}"
                          for v in self.extremes_rad_s)
        return (f"column {self.column}, rows {', '.join(shown)}: {self.count} samples flat at "
                f"its extreme value{'s' if len(self.extremes_rad_s) > 1 else ''} {values} "
                f"{self.unit} (clipped?); give gyro_range_dps in the sidecar to check against "
                "the gyro's range")


def _runs(mask, shortest=1):
    """(start, stop) index pairs of the runs of True in ``mask`` at least ``shortest`` long."""
    edges = np.diff(np.concatenate(([0], mask.view(np.int8), [0])))
    starts, stops = np.flatnonzero(edges == 1), np.flatnonzero(edges == -1)
    keep = stops - starts >= shortest
    return starts[keep], stops[keep]


def _gyro_columns(maneuver):
    """The record's gyro columns: ``p q r`` present, and a generic record's columns in a
    rate unit (``deg/s``, ``rad/sec`` ...), in that order."""
    cols = maneuver.columns
    gyros = [c for c in GYRO_COLUMNS if c in cols]
    if maneuver.is_generic:
        units = maneuver.units
        gyros += [c for c in cols if c not in GYRO_COLUMNS
                  and (_unit_of(units.get(c)) or ("",))[0] == "rate"]
    return gyros


def find_saturation(maneuver, gyro_range_rad_s=None):
    """Which gyro samples of a record are saturated, per gyro column.

    The one place that answers it, for :func:`read_maneuver`,
    :func:`saturated_samples`, the compatibility check and ``sidlib check``.

    Parameters
    ----------
    maneuver : Maneuver
        The record; its sidecar (``meta``) may declare ``gyro_range_dps``.
    gyro_range_rad_s : float, optional, rad/s
        Full-scale range of the gyros; defaults to the record's declared
        ``gyro_range_dps`` (sidecar). A sample with ``|x| >= range (1 -
        1e-6)`` is saturated. With no range known, the data are the only
        evidence: a run of at least 3 consecutive samples exactly equal to
        the column's largest (or, separately, its most negative) value is
        taken as clipping, and the samples in such runs are counted. No
        range is borrowed: pass :data:`GYRO_RANGE_RAD_S` to judge against
        the paper's ±150 deg/s.

    Returns
    -------
    dict of str to GyroSaturation
        Only the gyro columns with saturated samples: ``p``, ``q``, ``r``
        and, in a generic record, any column whose unit is a rate
        (``deg/s``, ``rad/sec`` ...). A generic record's ``p``/``q``/``r``
        in a unit that is no rate (values kept as given) is judged by its
        data alone, the range being in rad/s.

    Examples
    --------
    >>> import numpy as np
    >>> q = np.deg2rad(np.r_[np.linspace(0, 199, 50), np.full(7, 200.0), 0.0])
    >>> m = Maneuver.from_arrays(np.arange(q.size) * 0.01, {"q": q}, axis="pitch",
    ...                          airspeed_mps=30.0, units={"q": "deg/s"})
    >>> print(find_saturation(m)["q"].describe())  # doctest: +NORMALIZE_WHITESPACE
    column q, rows 51-57: 7 samples flat at its extreme value 200 deg/s (clipped?);
    give gyro_range_dps in the sidecar to check against the gyro's range
    >>> find_saturation(Maneuver.from_arrays(m.t, {"q": q}, axis="pitch",
    ...                 airspeed_mps=30.0, gyro_range_dps=2000.0))
    {}
    """
    if gyro_range_rad_s is None and maneuver.meta.get("gyro_range_dps") is not None:
        gyro_range_rad_s = math.radians(maneuver.meta["gyro_range_dps"])
    units = maneuver.units
    found = {}
    for c in _gyro_columns(maneuver):
        x = np.asarray(maneuver[c], dtype=float)
        unit = units.get(c, "rad/s")
        in_rad_s = (_unit_of(unit) or ("",))[0] == "rate"
        if not in_rad_s:              # a generic record's p in "1": its values as given
            unit = _data_unit(unit, True)
        range_rad_s = gyro_range_rad_s if in_rad_s else None
        # the runs only where a sample is saturated (or an extreme repeats): a clean
        # record costs one comparison per column (sidlib estimate reads one, issue 12)
        if range_rad_s is not None:
            sat = np.abs(x) >= range_rad_s * (1 - 1e-6)
            if not sat.any():
                continue
            starts, stops = _runs(sat)
            extremes = ()
        else:
            hi, lo = float(x.max()), float(x.min())
            # each sign's extreme on its own; a constant column did not clip, it did not move
            extremes = () if hi == lo else (hi,) * (hi > 0) + (lo,) * (lo < 0)
            flat = np.zeros(x.shape, dtype=bool)
            clipped_at = []
            for v in extremes:
                at = x == v
                if np.count_nonzero(at) < _CLIP_RUN_SAMPLES:
                    continue
                runs = list(zip(*_runs(at, _CLIP_RUN_SAMPLES)))
                for a, b in runs:
                    flat[a:b] = True
                if runs:
                    clipped_at.append(v)
            if not clipped_at:
                continue
            starts, stops = _runs(flat)
            extremes = tuple(clipped_at)
        if starts.size:
            found[c] = GyroSaturation(
                c, int((stops - starts).sum()),
                tuple((int(a) + 1, int(b)) for a, b in zip(starts, stops)),
                None if range_rad_s is None else float(range_rad_s), extremes, unit)
    return found


def saturated_samples(maneuver, gyro_range_rad_s=None):
    """Count saturated gyro samples, per gyro column.

    Parameters
    ----------
    maneuver : Maneuver
    gyro_range_rad_s : float, optional, rad/s
        Full-scale range of the gyros; defaults to the record's declared
        ``gyro_range_dps``, else only clipping seen in the data counts
        (the rule of :func:`find_saturation`, which this counts).

    Returns
    -------
    dict of str to int
        Every gyro column of the record (for a generic record: ``p q r``
        present and its columns in a rate unit).
    """
    found = find_saturation(maneuver, gyro_range_rad_s)
    return {c: found[c].count if c in found else 0 for c in _gyro_columns(maneuver)}


__all__.append("saturated_samples")


# -- writing ---------------------------------------------------------------

def _jsonable(obj):
    if isinstance(obj, dict):
        return {str(k): _jsonable(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_jsonable(v) for v in obj]
    if isinstance(obj, np.ndarray):
        return _jsonable(obj.tolist())
    if isinstance(obj, np.generic):
        return obj.item()
    return obj


def write_maneuver(maneuver, path, *, units=None, overwrite=False, float_format=None):
    """Write a maneuver as ``NAME.csv`` + ``NAME.json``.

    Parameters
    ----------
    maneuver : Maneuver
    path : str or path-like
        The CSV path (``.csv`` appended when missing; ``NAME.json`` names
        the same pair); the sidecar goes beside it.
    units : dict, optional
        Units to write each column in; defaults to the maneuver's recorded
        units, then deg for angles, deg/s for rates, s for time.
    overwrite : bool
        Refuse (``FileExistsError``) to replace existing files unless True,
        and never replace the files the maneuver was read from.
    float_format : str, optional
        ``printf`` format for the CSV numbers; by default the shortest text
        that reads back to the same double (lossless).

    Returns
    -------
    (csv_path, json_path) : tuple of pathlib.Path

    Raises
    ------
    ManeuverError
        For what :func:`read_maneuver` would reject (a sidecar rule, a NaN,
        Inf or too large a value, named by the row it would have); nothing
        is written then.
    FileExistsError
        For an existing file (unless ``overwrite``) or the maneuver's own.
    """
    csv_path = _csv_path(path)
    json_path = _sidecar_path(csv_path)
    if maneuver.path is not None and csv_path.resolve() == pathlib.Path(maneuver.path).resolve():
        raise FileExistsError(f"{csv_path}: refusing to overwrite the maneuver's own input file")
    for p in (csv_path, json_path):
        if p.exists() and not overwrite:
            raise FileExistsError(f"{p}: exists (overwrite=True, or --overwrite on the command line, replaces it)")

    generic = maneuver.is_generic
    recorded = maneuver.units
    out_units = {"t": recorded.get("t", "s")}
    for col in maneuver.columns:
        if units and col in units:
            out_units[col] = units[col]
        elif col in recorded:
            out_units[col] = recorded[col]
        elif col in _KIND and not generic:
            out_units[col] = _DEFAULT_WRITE_UNITS[_KIND[col]]
    if units and "t" in units:
        out_units["t"] = units["t"]
    meta = _copy.deepcopy(maneuver.meta)
    meta["units"] = out_units
    meta.setdefault("sample_rate_hz", maneuver.sample_rate_hz)
    # what the reader would refuse is not written
    _validate_meta(meta, file=json_path)
    _check_columns(meta, ["t", *maneuver.columns], file=json_path, csv_file=csv_path)
    try:
        _check_values({"t": maneuver.t, **{c: maneuver[c] for c in maneuver.columns}},
                      csv_path)
    except ManeuverError as exc:
        raise ManeuverError(f"{exc.message}: not written (the reader rejects it)",
                            file=exc.file, column=exc.column, row=exc.row) from None

    held = maneuver.data_units
    frame = pd.DataFrame({"t": from_si(maneuver.t, out_units["t"])})
    for col in maneuver.columns:
        v = maneuver[col]
        if col not in out_units:
            frame[col] = v
            continue
        unit = out_units[col]
        if _data_unit(unit, generic) != held.get(col, _data_unit(unit, generic)):
            raise InputError(f"{json_path}: column {col}: cannot write values held in "
                             f"{held[col]!r} as {unit!r} (sidlib converts angle and time "
                             "units only)")
        frame[col] = v if _data_unit(unit, generic) == unit else from_si(v, unit)
    csv_path.parent.mkdir(parents=True, exist_ok=True)
    frame.to_csv(csv_path, index=False, float_format=float_format, lineterminator="\n",
                 encoding="utf-8")
    json_path.write_text(json.dumps(_jsonable(meta), indent=2, sort_keys=False,
                                    ensure_ascii=False) + "\n", encoding="utf-8")
    return csv_path, json_path


# -- band check ------------------------------------------------------------

def check_band(maneuver_or_duration_s, band_hz, *, file=None, default=False):
    """Check that a record is long enough for a frequency band.

    The lower band edge must be at least 2/T, so that every analysed
    frequency holds at least two whole periods of the record (Sec. VI.C).

    Parameters
    ----------
    maneuver_or_duration_s : Maneuver or float
        The record, or its length T in s.
    band_hz : (float, float), Hz
        Lower and upper band edges.
    file : str, optional
        Named in messages (defaults to the maneuver's path).
    default : bool
        The band is the default one (:func:`sidlib.transforms.default_band`), not
        the user's: a refusal says so, and how to give one.

    Raises
    ------
    ManeuverError
        When the band is malformed, above the Nyquist frequency, or when
        2/T lies above its upper edge (the record is too short).

    Warns
    -----
    UserWarning
        When 2/T lies above the lower edge.
    """
    if isinstance(maneuver_or_duration_s, Maneuver):
        m = maneuver_or_duration_s
        T = m.duration_s
        nyq = 0.5 * m.sample_rate_hz
        file = file or m.path or m.name
    else:
        T = float(maneuver_or_duration_s)
        nyq = math.inf
    try:
        f0, f1 = (float(b) for b in band_hz)
    except (TypeError, ValueError):
        raise ManeuverError(f"band must be two numbers in Hz, got {band_hz!r}",
                            file=file) from None
    if not (0 < f0 < f1 < math.inf):        # the estimators' rule (frequency_data)
        raise ManeuverError(f"band [{f0:g}, {f1:g}] Hz must satisfy 0 < f0 < f1", file=file)
    if f1 > nyq:
        if default:
            raise ManeuverError(
                f"the default band's upper edge {f1:g} Hz is above the Nyquist frequency "
                f"{nyq:g} Hz of this {2 * nyq:g} Hz record: give band_hz (--band) below "
                f"{nyq:g} Hz, or use tdoe or fem", file=file)
        raise ManeuverError(f"band upper edge {f1:g} Hz is above the Nyquist "
                            f"frequency {nyq:g} Hz", file=file)
    fmin = 2.0 / T
    if fmin > f1:
        raise ManeuverError(
            f"record too short for the band: 2/T = {fmin:.3g} Hz (T = {T:.3g} s) "
            f"is above the upper frequency {f1:g} Hz", file=file)
    if f0 < fmin * (1 - 1e-9):
        warnings.warn(
            f"{file}: band lower edge {f0:g} Hz is below 2/T = {fmin:.3g} Hz "
            f"(T = {T:.3g} s): fewer than two periods of the lowest frequency "
            "fit in the record", UserWarning, stacklevel=2)
