"""Maneuver files: the CSV + JSON interchange format of the brief.

A *maneuver* is two files with the same stem: ``NAME.csv`` (a header row, then
one row per uniformly spaced sample; column ``t`` is time) and ``NAME.json``
(metadata: ``axis``, ``airspeed_mps``, ``sample_rate_hz``, ``units`` and,
optionally, ``actuator``, ``input`` and ``truth``).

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
import json
import math
import pathlib
import warnings
from dataclasses import dataclass, field

import numpy as np
import pandas as pd

from . import hawk
from .exceptions import ManeuverError, SaturationWarning

__all__ = [
    "Maneuver",
    "read_maneuver",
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

#: Range of the paper's MEMS gyros, ±150 deg/s, in rad/s.
GYRO_RANGE_RAD_S = float(np.deg2rad(hawk.IMU_GYRO_RANGE_DPS))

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
    "m/s^2": ("accel", 1.0),
    "m/s2": ("accel", 1.0),
    "g": ("accel", 9.80665),
    "m/s": ("speed", 1.0),
    "1": ("none", 1.0),
    "-": ("none", 1.0),
}
_SI = {"time": "s", "angle": "rad", "rate": "rad/s", "accel": "m/s^2",
       "speed": "m/s", "none": "1"}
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


def validate_units(units, *, file=None):
    """Check a ``units`` map (column → unit) and return its SI factors.

    Parameters
    ----------
    units : dict of str to str
        Declared unit of each column.
    file : str, optional
        Named in error messages.

    Returns
    -------
    dict of str to float
        Factor that converts each column to SI (s, rad, rad/s, m/s^2).

    Raises
    ------
    ManeuverError
        For a unit sidlib does not know, or one of the wrong kind for a
        contract column (e.g. ``q`` in ``deg``).
    """
    if not isinstance(units, dict):
        raise ManeuverError("'units' must be a map of column to unit",
                            file=file, column="units")
    factors = {}
    for col, unit in units.items():
        if unit not in _UNITS:
            raise ManeuverError(
                f"unknown unit {unit!r} (known: {', '.join(_UNITS)})",
                file=file, column=col)
        kind, factor = _UNITS[unit]
        want = _KIND.get(col)
        if want is not None and kind != want:
            raise ManeuverError(
                f"unit {unit!r} is not a unit of {want} "
                f"(use {', '.join(u for u, (k, _) in _UNITS.items() if k == want)})",
                file=file, column=col)
        factors[col] = factor
    return factors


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
    return np.asarray(values, dtype=float) * _UNITS[unit][1]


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
    return np.asarray(values, dtype=float) / _UNITS[unit][1]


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
        and optionally ``actuator``, ``input``, ``truth``.
    name : str
        The stem of the files.
    path : pathlib.Path, optional
        The CSV it was read from.

    Notes
    -----
    Treat a ``Maneuver`` as immutable: methods that change something
    (:meth:`copy`) return a new one.
    """

    data: pd.DataFrame
    meta: dict = field(default_factory=dict)
    name: str = "maneuver"
    path: pathlib.Path | None = None

    # -- construction -----------------------------------------------------
    @classmethod
    def from_arrays(cls, t_s, columns, *, axis, airspeed_mps=0.0, name="maneuver",
                    units=None, **meta):
        """Build a maneuver from a time vector and SI-unit columns.

        Parameters
        ----------
        t_s : array_like, s
            Uniformly spaced sample times.
        columns : dict of str to array_like
            Signals in SI units (rad, rad/s, m/s^2).
        axis : str
            One of :data:`AXES`.
        airspeed_mps : float, m/s
            Tunnel speed.
        name : str
            Stem used when written.
        units : dict, optional
            Units to write the file in; defaults to deg, deg/s, s, m/s^2.
        **meta
            Further sidecar entries (``actuator``, ``input``, ``truth`` ...).
        """
        t = np.asarray(t_s, dtype=float)
        if t.ndim != 1 or t.size < 2:
            raise ManeuverError("t must be a 1-D array of at least 2 samples",
                                column="t")
        dt = float(np.mean(np.diff(t)))
        df = pd.DataFrame({k: np.asarray(v, dtype=float) for k, v in columns.items()},
                          index=pd.Index(t, name="t"))
        if units is None:
            units = {"t": "s"}
            for c in df.columns:
                kind = _KIND.get(c)
                if kind is not None:
                    units[c] = _DEFAULT_WRITE_UNITS[kind]
        m = dict(axis=axis, airspeed_mps=float(airspeed_mps),
                 sample_rate_hz=float(round(1.0 / dt, 9)), units=dict(units))
        m.update(meta)
        return cls(df, m, name=name)

    def copy(self, data=None, **meta_updates):
        """Return a new maneuver, optionally with new data or metadata entries."""
        meta = _copy.deepcopy(self.meta)
        meta.update(meta_updates)
        return Maneuver(self.data.copy() if data is None else data, meta,
                        name=self.name, path=self.path)

    # -- convenient views -------------------------------------------------
    @property
    def t(self):
        """Sample times, s (ndarray)."""
        return self.data.index.to_numpy(dtype=float)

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
        return len(self.data) * self.dt

    @property
    def axis(self):
        """Declared axis: pitch, yaw, roll, lon, lat or bench."""
        return self.meta.get("axis")

    @property
    def airspeed_mps(self):
        """Tunnel speed, m/s."""
        return float(self.meta.get("airspeed_mps", 0.0))

    @property
    def units(self):
        """Units of the file (column → unit); the data themselves are SI."""
        return dict(self.meta.get("units", {}))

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
        return self.data[column].to_numpy(dtype=float)

    def __repr__(self):
        cols = ", ".join(self.data.columns)
        return (f"Maneuver({self.name!r}, axis={self.axis!r}, "
                f"{len(self.data)} samples at {self.sample_rate_hz:g} Hz, "
                f"T={self.duration_s:.2f} s, columns=[{cols}])")


# -- reading ---------------------------------------------------------------

def _sidecar_path(csv_path):
    return csv_path.with_suffix(".json")


def _read_meta(json_path):
    if not json_path.is_file():
        raise ManeuverError("metadata sidecar not found (a maneuver is NAME.csv + NAME.json)",
                            file=json_path)
    try:
        meta = json.loads(json_path.read_text())
    except json.JSONDecodeError as exc:
        raise ManeuverError(f"not valid JSON: {exc.msg} at line {exc.lineno}",
                            file=json_path) from None
    except UnicodeDecodeError:
        raise ManeuverError("not a text file", file=json_path) from None
    if not isinstance(meta, dict):
        raise ManeuverError("metadata must be a JSON object", file=json_path)
    for key in ("axis", "airspeed_mps", "sample_rate_hz", "units"):
        if key not in meta:
            raise ManeuverError("missing required key", file=json_path, column=key)
    if meta["axis"] not in AXES:
        raise ManeuverError(f"unknown axis {meta['axis']!r} (one of {', '.join(AXES)})",
                            file=json_path, column="axis")
    for key in ("airspeed_mps", "sample_rate_hz"):
        v = meta[key]
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
            raise ManeuverError(f"must be a finite number, got {v!r}",
                                file=json_path, column=key)
    if meta["sample_rate_hz"] <= 0:
        raise ManeuverError("must be positive", file=json_path, column="sample_rate_hz")
    return meta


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


def _check_time(t, sample_rate_hz, csv_path):
    if t.size < 2:
        raise ManeuverError("record has fewer than 2 samples", file=csv_path, column="t")
    d = np.diff(t)
    bad = np.flatnonzero(d <= 0)
    if bad.size:
        i = int(bad[0])
        raise ManeuverError(
            f"time is not increasing ({t[i]:g} s then {t[i + 1]:g} s)",
            file=csv_path, column="t", row=i + 2)
    dt = 1.0 / float(sample_rate_hz)
    # 1e-3·dt allows for rounding in the CSV text, not for dropped samples.
    off = np.abs(d - dt) > 1e-3 * dt
    if off.any():
        i = int(np.flatnonzero(off)[0])
        raise ManeuverError(
            f"non-uniform sampling: step {d[i]:.6g} s, expected {dt:.6g} s "
            f"(sample_rate_hz {sample_rate_hz:g})",
            file=csv_path, column="t", row=i + 2)


def read_maneuver(path, *, required=None, gyro_range_rad_s=None):
    """Read and validate a maneuver (``NAME.csv`` + ``NAME.json``).

    Parameters
    ----------
    path : str or path-like
        The CSV file (or the stem; ``.csv`` is appended when missing).
    required : sequence of str, optional
        Columns that must be present; defaults to those of the declared
        axis (:data:`REQUIRED_COLUMNS`).
    gyro_range_rad_s : float, optional, rad/s
        Gyro full-scale range for the saturation check; defaults to the
        sidecar's ``gyro_range_dps`` or ±150 deg/s.

    Returns
    -------
    Maneuver
        Samples in SI units (s, rad, rad/s, m/s^2), the sidecar as ``meta``.

    Raises
    ------
    ManeuverError
        Naming file, column and row, for: a missing file or sidecar key,
        missing required columns, non-numeric values, NaN/Inf, non-monotonic
        or non-uniform time, unknown or wrong-kind units.

    Warns
    -----
    SaturationWarning
        When gyro samples sit at the range limit, with their count.

    Notes
    -----
    The files are only read, never modified.
    """
    csv_path = pathlib.Path(path)
    if csv_path.suffix.lower() != ".csv":
        csv_path = csv_path.with_name(csv_path.name + ".csv")
    if not csv_path.is_file():
        raise ManeuverError("file not found", file=csv_path)
    meta = _read_meta(_sidecar_path(csv_path))
    json_path = _sidecar_path(csv_path)

    try:
        raw = pd.read_csv(csv_path, dtype=str, keep_default_na=False,
                          skipinitialspace=True)
    except pd.errors.EmptyDataError:
        raise ManeuverError("empty file (no header row)", file=csv_path) from None
    except (pd.errors.ParserError, UnicodeDecodeError) as exc:
        raise ManeuverError(f"not a readable CSV: {str(exc).splitlines()[0]}",
                            file=csv_path) from None
    raw.columns = [str(c).strip() for c in raw.columns]
    dup = raw.columns[raw.columns.duplicated()]
    if len(dup):
        raise ManeuverError("duplicate column", file=csv_path, column=dup[0])
    if "t" not in raw.columns:
        raise ManeuverError("missing required column", file=csv_path, column="t")
    axis = meta["axis"]
    for need in (required if required is not None else REQUIRED_COLUMNS[axis]):
        options = (need,) if isinstance(need, str) else tuple(need)
        if not any(o in raw.columns for o in options):
            raise ManeuverError(
                f"missing required column for axis {axis!r}"
                + (f" (one of {', '.join(options)})" if len(options) > 1 else ""),
                file=csv_path, column=options[0])

    units = meta["units"]
    factors = validate_units(units, file=json_path)
    for col in raw.columns:
        if col in _KIND and col not in units:
            raise ManeuverError("no unit declared in the sidecar's 'units'",
                                file=json_path, column=col)
    if raw.shape[0] == 0:
        raise ManeuverError("no data rows", file=csv_path)

    values = _parse_numeric(raw, csv_path)
    t = values.pop("t") * factors["t"]
    _check_time(t, meta["sample_rate_hz"], csv_path)

    data = pd.DataFrame({c: v * factors.get(c, 1.0) for c, v in values.items()},
                        index=pd.Index(t, name="t"))
    limit = gyro_range_rad_s
    if limit is None:
        limit = math.radians(meta.get("gyro_range_dps", 150.0))
    for col in GYRO_COLUMNS:
        if col in data:
            n_sat = int(np.count_nonzero(np.abs(data[col].to_numpy()) >= limit * (1 - 1e-6)))
            if n_sat:
                first = int(np.flatnonzero(np.abs(data[col].to_numpy()) >= limit * (1 - 1e-6))[0])
                warnings.warn(
                    f"{csv_path}: column {col}, row {first + 1}: {n_sat} saturated "
                    f"gyro sample(s) at ±{math.degrees(limit):g} deg/s",
                    SaturationWarning, stacklevel=2)
    return Maneuver(data, meta, name=csv_path.stem, path=csv_path)


def saturated_samples(maneuver, gyro_range_rad_s=GYRO_RANGE_RAD_S):
    """Count gyro samples at the range limit, per gyro column.

    Parameters
    ----------
    maneuver : Maneuver
    gyro_range_rad_s : float, rad/s
        Full-scale range of the gyros (default ±150 deg/s).

    Returns
    -------
    dict of str to int
    """
    return {c: int(np.count_nonzero(np.abs(maneuver[c]) >= gyro_range_rad_s * (1 - 1e-6)))
            for c in GYRO_COLUMNS if c in maneuver.data}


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
        The CSV path (``.csv`` appended when missing); the sidecar goes beside it.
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
    """
    csv_path = pathlib.Path(path)
    if csv_path.suffix.lower() != ".csv":
        csv_path = csv_path.with_name(csv_path.name + ".csv")
    json_path = _sidecar_path(csv_path)
    if maneuver.path is not None and csv_path.resolve() == pathlib.Path(maneuver.path).resolve():
        raise FileExistsError(f"{csv_path}: refusing to overwrite the maneuver's own input file")
    for p in (csv_path, json_path):
        if p.exists() and not overwrite:
            raise FileExistsError(f"{p}: exists (overwrite=True, or --overwrite on the command line, replaces it)")

    out_units = {"t": "s"}
    recorded = maneuver.units
    for col in maneuver.data.columns:
        if units and col in units:
            out_units[col] = units[col]
        elif col in recorded:
            out_units[col] = recorded[col]
        elif col in _KIND:
            out_units[col] = _DEFAULT_WRITE_UNITS[_KIND[col]]
    if units and "t" in units:
        out_units["t"] = units["t"]
    validate_units(out_units, file=json_path)

    frame = pd.DataFrame({"t": from_si(maneuver.t, out_units["t"])})
    for col in maneuver.data.columns:
        v = maneuver[col]
        frame[col] = from_si(v, out_units[col]) if col in out_units else v
    meta = _copy.deepcopy(maneuver.meta)
    meta["units"] = out_units
    meta.setdefault("sample_rate_hz", maneuver.sample_rate_hz)
    csv_path.parent.mkdir(parents=True, exist_ok=True)
    frame.to_csv(csv_path, index=False, float_format=float_format, lineterminator="\n")
    json_path.write_text(json.dumps(_jsonable(meta), indent=2, sort_keys=False) + "\n")
    return csv_path, json_path


# -- band check ------------------------------------------------------------

def check_band(maneuver_or_duration_s, band_hz, *, file=None):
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
    if not (0 <= f0 < f1):
        raise ManeuverError(f"band [{f0:g}, {f1:g}] Hz must satisfy 0 <= f0 < f1", file=file)
    if f1 > nyq:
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
