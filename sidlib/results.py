"""Result types of every fit: estimates, standard errors, correlations, JSON.

:class:`FitResult` is the one base of every fitted thing in sidlib: the
estimates with their standard errors and covariance, the correlation
matrix, percent errors, a table laid out like Tables 1–2 of the paper
(:meth:`FitResult.summary`) and an exact JSON round trip
(:meth:`FitResult.to_json`, :meth:`FitResult.from_json`).  Every estimator of
:mod:`sidlib.estimation` returns an :class:`EstimationResult` (adding the
convergence record, residuals and model outputs); the compatibility check
returns a :class:`sidlib.compat.CompatibilityResult` and the servo fit a
:class:`sidlib.bench.ServoFit`.  :func:`compare` puts several results side
by side.

Examples
--------
>>> import numpy as np, pandas as pd
>>> from sidlib.results import EstimationResult
>>> cov = pd.DataFrame([[0.01, 0.002], [0.002, 0.04]], index=["a", "b"],
...                    columns=["a", "b"])
>>> r = EstimationResult.from_covariance(pd.Series({"a": -1.0, "b": 2.0}), cov,
...                                      method="fdoe", band_hz=(0.1, 3.0),
...                                      units={"a": "1/s", "b": "1/(s deg)"})
>>> r.summary().round(2)  # doctest: +NORMALIZE_WHITESPACE
           estimate  std_error  pct_error       unit
parameter
a              -1.0        0.1       10.0        1/s
b               2.0        0.2       10.0  1/(s deg)
>>> round(float(r.corr.loc["a", "b"]), 3)
0.1
"""

from __future__ import annotations

import inspect
import json
import math
import pathlib
from dataclasses import KW_ONLY, dataclass, field
from functools import cached_property

import numpy as np

from . import __version__, modelfile
from .exceptions import InputError, ManeuverError
from ._lazy import isinstance_of, lazy_module

# imported on first use: ``sidlib estimate`` never needs them (issue 12)
pd = lazy_module("pandas")

__all__ = ["FitResult", "EstimationResult", "axis_index", "compare", "fit_metrics", "labels",
           "deferred", "deferred_series", "deferred_frame", "read_json_file"]


#: Display width and column count of the printed tables (:meth:`FitResult.summary_text`).
_DISPLAY_WIDTH, _DISPLAY_COLUMNS = 200, 20

#: pandas.Index objects already built (immutable, so safe to share): building one
#: from a list of strings costs ~0.1 ms, more than a whole small fit's arithmetic.
_INDEXES = {}


def _remembered(key, make):
    idx = _INDEXES.get(key)
    if idx is None:
        if len(_INDEXES) >= 256:
            _INDEXES.clear()
        idx = _INDEXES[key] = make()
    return idx


def labels(names, name=None):
    """A pandas.Index of the given names, shared between calls.

    Parameters
    ----------
    names : sequence of str
        Labels (parameter, output or column names).
    name : str, optional
        Name of the index.

    Returns
    -------
    pandas.Index
        The same (immutable) object for the same names.

    Examples
    --------
    >>> labels(["a", "b"]) is labels(("a", "b"))
    True
    """
    names = tuple(names)
    return _remembered(("labels", names, name), lambda: pd.Index(list(names), name=name))


def axis_index(values, name):
    """A pandas.Index of a numeric axis (sample times [s], frequencies [Hz]), shared.

    Parameters
    ----------
    values : ndarray (N,)
        The axis values (s or Hz).
    name : str
        Name of the index (``"t"``, ``"f_hz"``).

    Returns
    -------
    pandas.Index
        The same (immutable) object for the same values and name.
    """
    a = np.ascontiguousarray(values, dtype=float)
    return _remembered(("axis", a.size, a.tobytes(), name), lambda: pd.Index(a.copy(), name=name))


def _values(x, names):
    """Values of a Series (by ``names``) or DataFrame (columns ``names``) as a float array.

    Selecting by a list of labels re-indexes (~0.2 ms); most results are already
    in that order, and then the values are taken as they are.
    """
    own = x.columns if isinstance(x, pd.DataFrame) else x.index
    if list(own) == list(names):
        return x.to_numpy(dtype=float)
    return (x[list(names)] if isinstance(x, pd.DataFrame) else x.reindex(names)).to_numpy(
        dtype=float)


def _series(x, name=None):
    if x is None:
        return None
    if isinstance(x, pd.Series):
        return x.astype(float)
    return pd.Series(dict(x), dtype=float, name=name)


def read_json_file(path, what="result"):
    """The JSON document of a file, or a :class:`ManeuverError` naming it.

    Parameters
    ----------
    path : str or path-like
        The file.
    what : str
        What the file should be, for the messages (``"result"``, ``"servo"``).

    Returns
    -------
    object
        The parsed document.

    Raises
    ------
    ManeuverError
        A file that is missing, a folder, not UTF-8 text or not valid JSON.
    """
    p = pathlib.Path(path)
    try:
        return json.loads(p.read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise ManeuverError(f"{what} file not found", file=p) from None
    except IsADirectoryError:
        raise ManeuverError(f"is a folder, not a {what} JSON", file=p) from None
    except UnicodeDecodeError:
        raise ManeuverError("not a UTF-8 text file", file=p) from None
    except json.JSONDecodeError as e:
        raise ManeuverError(f"not valid JSON ({e.msg}, line {e.lineno})", file=p) from None


def json_number(x):
    """A float for JSON: NaN and Inf become None (JSON has no such numbers)."""
    x = float(x)
    return x if math.isfinite(x) else None


def _unnum(x):
    return float("nan") if x is None else float(x)


class _Later:
    """A field's value to be built on first access (a Series or DataFrame of arrays).

    ``raw`` keeps what a reader of the arrays needs without building it:
    ``(values, names)`` of a Series, ``(matrix, names)`` of a square frame,
    ``{key: (values, names)}`` of a dict of Series (``reference``).
    """

    __slots__ = ("make", "raw")

    def __init__(self, make, raw=None):
        self.make, self.raw = make, raw


def deferred(make):
    """A result field's value that :func:`make` builds on its first read.

    Parameters
    ----------
    make : callable
        Called without arguments, once, when the field is first read (e.g.
        a function building a DataFrame of residuals).

    Returns
    -------
    object
        Pass it as the field's value to a :class:`FitResult` constructor.

    Examples
    --------
    >>> r = FitResult.from_arrays([1.0], [[0.04]], ["k"], units={"k": "1/s"})
    >>> r.to_dict()["params"]["k"]
    {'estimate': 1.0, 'std_error': 0.2}
    >>> type(r.params).__name__, type(r.cov).__name__
    ('Series', 'DataFrame')
    """
    return _Later(make)


def deferred_series(values, names, name=None):
    """A Series field's value (``values`` by ``names``) built on first read.

    Parameters
    ----------
    values : array_like (n,)
        The values (floats, in the field's units).
    names : sequence of str
        Their labels.
    name : str, optional
        The Series' name.

    Returns
    -------
    object
        Pass it as the field's value; :meth:`FitResult.to_dict` reads the
        values without building the Series.
    """
    return _series_later(values, names, name)


def deferred_frame(values, index, names, index_name):
    """A DataFrame field's value (one column per row of ``values``) built on first read.

    Parameters
    ----------
    values : ndarray (n, N)
        One row per column (SI units of the signals, or their transforms).
    index : ndarray (N,)
        The axis: sample times [s] or frequencies [Hz].
    names : sequence of str
        Column names.
    index_name : str
        ``"t"`` or ``"f_hz"``.

    Returns
    -------
    object
        Pass it as the field's value; the JSON's fit statistics are computed
        from ``values`` without building the frame.
    """
    names = tuple(names)
    return _Later(lambda: pd.DataFrame(np.asarray(values).T, index=axis_index(index, index_name),
                                       columns=labels(names)), (values, names))


def _rows_of(obj, name):
    """(values (n, N), column names) of a DataFrame field, unbuilt or built; None if absent."""
    v = obj.__dict__.get(name)
    if type(v) is _Later:
        return v.raw
    if v is None:
        return None
    return v.to_numpy(dtype=float).T, tuple(v.columns)


def _series_later(values, names, name=None):
    """A Series of ``values`` [float] by ``names``, built on first access."""
    v = np.asarray(values, dtype=float)
    names = tuple(names)
    return _Later(lambda: pd.Series(v, index=labels(names), dtype=float, name=name), (v, names))


def _square_later(matrix, names):
    """A square DataFrame of ``matrix`` with ``names`` on both axes, built on first access."""
    c = np.asarray(matrix, dtype=float)
    names = tuple(names)
    return _Later(lambda: pd.DataFrame(c, index=labels(names), columns=labels(names)), (c, names))


class _Deferred:
    """Data descriptor of a dataclass field that may hold a :class:`_Later` (issue 12).

    The dataclass' ``__init__`` stores the value through it; the first read
    builds a ``_Later`` and keeps the result, so a result's Series and
    DataFrames cost nothing (and need no pandas) until they are used, and
    are then the same objects on every access.
    """

    def __init__(self, name):
        self.name = name

    def __get__(self, obj, owner=None):
        if obj is None:
            return self
        v = obj.__dict__[self.name]
        if type(v) is _Later:
            v = obj.__dict__[self.name] = v.make()
        return v

    def __set__(self, obj, value):
        obj.__dict__[self.name] = value


def _defer(*names):
    """Class decorator (outside ``@dataclass``): fields ``names`` accept :class:`_Later` values.

    The class's ``_DEFERRED`` lists them, its bases' included (what pickling builds)."""
    def wrap(cls):
        for n in names:
            setattr(cls, n, _Deferred(n))
        cls._DEFERRED = getattr(cls, "_DEFERRED", ()) + names
        return cls
    return wrap


def _raw(obj, name):
    """The arrays of field ``name`` without building it: see :class:`_Later`."""
    v = obj.__dict__[name]
    if type(v) is _Later:
        return v.raw
    if v is None:
        return None
    if name == "reference":
        return {k: _raw_series(s) for k, s in v.items()}
    if isinstance_of(v, pd, "DataFrame"):
        return v.to_numpy(dtype=float), tuple(v.index)
    return _raw_series(v)


def _raw_series(s):
    s = _series(s)
    return s.to_numpy(dtype=float), tuple(s.index)


def _correlation(c):
    """Correlation matrix of a covariance matrix ``c`` (ndarray): |r| <= 1, unit diagonal."""
    d = np.sqrt(np.diag(c))
    with np.errstate(invalid="ignore", divide="ignore"):
        r = np.clip(c / np.outer(d, d), -1.0, 1.0)
    np.fill_diagonal(r, 1.0)
    return r


def _array_to_dict(c, names):
    rows = np.asarray(c, dtype=float).tolist()
    return {a: {b: json_number(x) for b, x in zip(names, row)} for a, row in zip(names, rows)}


def _values_to_dict(values, names):
    return {str(k): json_number(v) for k, v in zip(names, np.asarray(values, float).tolist())}


def _matrix_to_dict(df):
    names = list(df.index)
    rows = df.to_numpy(dtype=float).tolist()
    return {a: {b: json_number(x) for b, x in zip(names, row)} for a, row in zip(names, rows)}


def _matrix_from_dict(d, names, key):
    try:
        return pd.DataFrame([[_unnum(d[a][b]) for b in names] for a in names],
                            index=names, columns=names, dtype=float)
    except (KeyError, TypeError, ValueError) as e:
        raise InputError(f"result JSON: {key!r} must be a map NAME -> NAME -> number "
                         f"over the parameters ({type(e).__name__}: {e})") from None


def _series_to_dict(s):
    return {str(k): json_number(v) for k, v in s.items()}


def _series_from_dict(d, key, name=None):
    if not isinstance(d, dict):
        raise InputError(f"result JSON: {key!r} must be a map of name to number")
    try:
        return pd.Series({k: _unnum(v) for k, v in d.items()}, dtype=float, name=name)
    except (TypeError, ValueError):
        raise InputError(f"result JSON: {key!r} holds a value that is not a number") from None


def fit_metrics(z, y, *, centre=True, as_frame=True):
    """Residual RMS, normalised RMS, R² and Theil inequality coefficient per output.

    Parameters
    ----------
    z : array_like (n_outputs, N) or (N,)
        Measured outputs (any unit; the RMS comes out in it); complex
        transforms on a band are measured by their magnitudes.
    y : array_like, same shape
        Model outputs.
    centre : bool
        Remove the mean of ``z`` in R²'s total sum of squares (False for
        transforms on a band, which have no mean to remove).
    as_frame : bool
        Return a DataFrame (default) or a dict of arrays (what an estimator
        records for every fit, without building a table).

    Returns
    -------
    pandas.DataFrame or dict of str to ndarray
        One row per output (``0, 1, ...``), columns ``rms``, ``nrmse``,
        ``r2``, ``tic``.  ``nrmse`` and ``r2`` are NaN for an output with no
        range or variance.

    Examples
    --------
    >>> import numpy as np
    >>> z = np.array([0.0, 1.0, 2.0, 3.0])
    >>> fit_metrics(z, z + 0.5).round(3).iloc[0].to_dict()
    {'rms': 0.5, 'nrmse': 0.167, 'r2': 0.8, 'tic': 0.12}
    """
    z, y = np.atleast_2d(np.asarray(z)), np.atleast_2d(np.asarray(y))
    if z.shape != y.shape:
        raise InputError(f"z and y must have the same shape, got {z.shape} and {y.shape}")
    power = lambda x: np.abs(x) ** 2  # noqa: E731 - real or complex alike
    v = z - y
    pv = power(v)
    rms = np.sqrt(np.mean(pv, axis=-1))
    rng = np.ptp(z, axis=-1) if np.isrealobj(z) else np.full(z.shape[0], np.nan)
    zc = z - z.mean(axis=-1, keepdims=True) if centre else z
    ss_tot = np.sum(power(zc), axis=-1)
    denom = np.sqrt(np.mean(power(z), axis=-1)) + np.sqrt(np.mean(power(y), axis=-1))
    with np.errstate(divide="ignore", invalid="ignore"):
        nrmse = np.where(rng > 0, rms / rng, np.nan)
        r2 = np.where(ss_tot > 0, 1.0 - np.sum(pv, axis=-1) / ss_tot, np.nan)
        tic = np.where(denom > 0, rms / denom, np.nan)
    out = {"rms": rms, "nrmse": nrmse, "r2": r2, "tic": tic}
    return pd.DataFrame(out) if as_frame else out


#: Keys of one output's fit statistics in the JSON ``fit`` block.
_FIT_KEYS = ("rms", "nrmse", "r2", "tic")


def frame_to_dict(df):
    """A small table as {column: {row: value}} (NaN -> None)."""
    return {str(c): _series_to_dict(df[c]) for c in df.columns}


def frame_from_dict(d, key):
    if not isinstance(d, dict):
        raise InputError(f"result JSON: {key!r} must be a map of column to {{row: number}}")
    return pd.DataFrame({c: _series_from_dict(v, f"{key}.{c}") for c, v in d.items()})


#: The fields every :class:`FitResult` has, documented once and appended to the
#: docstring of each subclass (so that each documents all its fields).
_FIT_FIELDS_DOC = """\
params : pandas.Series
    Estimates of the free parameters, indexed by name, in the units given
    by ``units``.
std_errors : pandas.Series
    Standard errors of ``params`` (same index and units).
cov : pandas.DataFrame
    Covariance matrix of ``params``.
converged : bool
    Whether the estimator's convergence test was met.
iterations : int
    Number of iterations taken.
cost : float
    Final value of the estimator's cost function.
method : str
    Name of the estimator (``"fdoe"``, ``"tdoe-compat"``, ``"servo-fit"`` ...).
band_hz : (float, float) or None, Hz
    Frequency band of a frequency-domain fit; None in the time domain.
units : dict of str to str
    Unit of each parameter (``"-"`` dimensionless, ``""`` unknown).
reference : dict of str to pandas.Series
    Reference values shown by :meth:`summary`, e.g. ``{"truth": ...,
    "empirical": ...}``.
std_errors_corrected : pandas.Series, optional
    Standard errors corrected for coloured residuals (Morelli & Klein 1997).
cov_corrected : pandas.DataFrame, optional
    The corrected covariance matrix.
"""


def with_fit_fields_doc(cls):
    """Class decorator: insert :data:`_FIT_FIELDS_DOC` in the field section."""
    doc = inspect.cleandoc(cls.__doc__ or "")
    for header in ("Parameters\n----------\n", "Attributes\n----------\n"):
        if header in doc:
            cls.__doc__ = doc.replace(header, header + _FIT_FIELDS_DOC, 1)
            return cls
    raise TypeError(f"{cls.__name__}: docstring has no Parameters/Attributes section")


@with_fit_fields_doc
@_defer("params", "std_errors", "cov", "reference", "std_errors_corrected", "cov_corrected")
@dataclass(frozen=True, eq=False, repr=False)
class FitResult:
    """Estimates, standard errors, covariance and fit record of one fit.

    The base of every fitted thing of sidlib (:class:`EstimationResult`,
    :class:`sidlib.compat.CompatibilityResult`,
    :class:`sidlib.bench.ServoFit`): it owns the correlation matrix,
    the percent errors, the Table 2 style :meth:`summary` and the JSON
    interchange (:meth:`to_json`/:meth:`from_json`), once.

    Parameters
    ----------

    Notes
    -----
    :meth:`to_dict` writes the brief's ``--json`` schema (``params``,
    ``correlation``, ``converged``, ``iterations``, ``cost``, ``method``,
    ``band_hz``) plus ``covariance`` (the matrix itself, so that
    :meth:`from_dict` loses no precision), ``units``, ``reference`` and,
    when present, ``std_error_corrected`` in each ``params`` entry and
    ``covariance_corrected``.  Non-finite numbers are written as null.
    Subclasses add their own keys through ``_extra_dict``/``_extra_kwargs``.

    Examples
    --------
    >>> import pandas as pd
    >>> r = FitResult.from_covariance(pd.Series({"k": 2.0}), [[0.01]],
    ...                               units={"k": "1/s"}, method="demo")
    >>> r
    <FitResult demo: 1 parameter, converged=True (see .summary())>
    >>> FitResult.from_json(r.to_json()).summary()  # doctest: +NORMALIZE_WHITESPACE
               estimate  std_error  pct_error unit
    parameter
    k               2.0        0.1        5.0  1/s
    """

    params: pd.Series
    std_errors: pd.Series
    cov: pd.DataFrame
    _: KW_ONLY
    converged: bool = True
    iterations: int = 0
    cost: float = float("nan")
    method: str = ""
    band_hz: tuple | None = None
    units: dict = field(default_factory=dict)
    reference: dict = field(default_factory=dict)
    std_errors_corrected: pd.Series | None = None
    cov_corrected: pd.DataFrame | None = None

    # -- construction -----------------------------------------------------
    @classmethod
    def from_covariance(cls, params, cov, **kwargs):
        """Build a result from estimates and a covariance matrix.

        Parameters
        ----------
        params : pandas.Series or mapping
            Estimates by name.
        cov : pandas.DataFrame or array_like, shape (n, n)
            Covariance in the order of ``params``.
        **kwargs
            Further fields of the class; ``cov_corrected`` (array_like) also
            sets ``std_errors_corrected``.

        Returns
        -------
        FitResult
            An instance of the class it is called on.
        """
        params = _series(params)
        names = labels(params.index)
        c = np.asarray(cov, dtype=float)
        cov = pd.DataFrame(c, index=names, columns=names)
        se = pd.Series(np.sqrt(np.clip(np.diag(c), 0, None)), index=names)
        if "std_errors_corrected" not in kwargs and kwargs.get("cov_corrected") is not None:
            cc = np.asarray(kwargs["cov_corrected"], dtype=float)
            kwargs["cov_corrected"] = pd.DataFrame(cc, index=names, columns=names)
            kwargs["std_errors_corrected"] = pd.Series(
                np.sqrt(np.clip(np.diag(cc), 0, None)), index=names)
        if kwargs.get("band_hz") is not None:
            kwargs["band_hz"] = tuple(float(b) for b in kwargs["band_hz"])
        kwargs["reference"] = {k: _series(v, k) for k, v in kwargs.get("reference", {}).items()
                               if v is not None}
        return cls(params=params, std_errors=se, cov=cov, **kwargs)

    @classmethod
    def from_arrays(cls, estimates, cov, names, *, cov_corrected=None, reference=None,
                    **kwargs):
        """:meth:`from_covariance` on arrays, its Series and DataFrames built on first use.

        The same values and types as ``from_covariance(pd.Series(estimates,
        index=names), cov, ...)``; pandas is imported only when a field
        (``params``, ``cov`` ...) is read, never by :meth:`to_dict`,
        :meth:`correlated` or :meth:`summary_text` (issue 12: the command
        line's ``estimate`` runs without pandas).

        Parameters
        ----------
        estimates : array_like (n,)
            Estimates, in the units given by ``units``.
        cov : array_like (n, n)
            Their covariance.
        names : sequence of str
            Parameter names.
        cov_corrected : array_like (n, n), optional
            Corrected covariance (also sets ``std_errors_corrected``).
        reference : dict of str to mapping, optional
            Reference values by name (truth, empirical ...).
        **kwargs
            Further fields of the class.

        Returns
        -------
        FitResult
            An instance of the class it is called on.
        """
        names = tuple(names)
        c = np.asarray(cov, dtype=float)
        kw = dict(kwargs)
        if cov_corrected is not None:
            cc = np.asarray(cov_corrected, dtype=float)
            kw["cov_corrected"] = _square_later(cc, names)
            kw["std_errors_corrected"] = _series_later(np.sqrt(np.clip(np.diag(cc), 0, None)),
                                                       names)
        if kw.get("band_hz") is not None:
            kw["band_hz"] = tuple(float(b) for b in kw["band_hz"])
        refs = {k: (np.array(list(dict(v).values()), dtype=float), tuple(dict(v)))
                for k, v in dict(reference or {}).items() if v is not None}
        kw["reference"] = _Later(lambda: {k: pd.Series(v, index=labels(n), dtype=float)
                                          for k, (v, n) in refs.items()}, refs)
        return cls(params=_series_later(estimates, names),
                   std_errors=_series_later(np.sqrt(np.clip(np.diag(c), 0, None)), names),
                   cov=_square_later(c, names), **kw)

    def __getstate__(self):
        # pickled (a campaign's worker) with every deferred field built
        for f in type(self)._DEFERRED:
            getattr(self, f)
        return self.__dict__

    # -- derived quantities ----------------------------------------------
    @cached_property
    def corr(self):
        """Correlation matrix of the estimates (pandas.DataFrame)."""
        return pd.DataFrame(_correlation(self.cov.to_numpy(dtype=float)), index=self.cov.index,
                            columns=self.cov.columns)

    def _corr_array(self):
        """(correlation matrix ndarray, names), from the arrays when nothing is built yet."""
        if "corr" in self.__dict__:
            return self.corr.to_numpy(), tuple(self.corr.index)
        c, names = _raw(self, "cov")
        return _correlation(c), tuple(names)

    @property
    def pct_errors(self):
        """Standard errors in percent of the estimates, 100 s / |θ| (pandas.Series)."""
        with np.errstate(divide="ignore", invalid="ignore"):
            return 100.0 * self.std_errors / self.params.abs()

    def correlated(self, threshold=0.9):
        """Pairs of parameters whose correlation exceeds ``threshold`` in magnitude.

        Parameters
        ----------
        threshold : float
            Flag ``|r| > threshold`` (0.9 as in Klein & Morelli).

        Returns
        -------
        list of (str, str, float)
            ``(name_a, name_b, r)`` for each flagged pair.
        """
        r, names = self._corr_array()
        return [(names[i], names[j], float(r[i, j]))
                for i in range(len(names)) for j in range(i + 1, len(names))
                if np.isfinite(r[i, j]) and abs(r[i, j]) > threshold]

    def correlation_table(self, *, decimals=None):
        """Upper triangle of the correlation matrix, like Tables 3–5.

        Parameters
        ----------
        decimals : int, optional
            Round to this many decimals.

        Returns
        -------
        pandas.DataFrame
            Correlation coefficients above and on the diagonal, NaN below.
        """
        r = self.corr.to_numpy().copy()
        r[np.tril_indices_from(r, -1)] = np.nan
        df = pd.DataFrame(r, index=self.corr.index, columns=self.corr.columns)
        return df.round(decimals) if decimals is not None else df

    def _summary_rows(self):
        """Rows of :meth:`summary` before the percent and reference columns."""
        df = pd.DataFrame({"estimate": self.params, "std_error": self.std_errors})
        if self.std_errors_corrected is not None:
            df["std_error_corrected"] = self.std_errors_corrected
        df["unit"] = [self.units.get(n, "") for n in df.index]
        return df

    def _references(self, reference):
        if reference is None:
            return dict(self.reference)
        if isinstance(reference, str):
            if reference not in self.reference:
                raise InputError(f"no stored reference {reference!r} "
                                 f"(have: {', '.join(self.reference) or 'none'})")
            return {reference: self.reference[reference]}
        if isinstance(reference, pd.DataFrame):
            return {c: reference[c] for c in reference.columns}
        if isinstance(reference, pd.Series):
            return {reference.name or "reference": reference}
        refs = dict(reference)
        if refs and not all(isinstance(v, (pd.Series, dict)) for v in refs.values()):
            refs = {"reference": pd.Series(refs, dtype=float)}
        return refs

    def summary(self, reference=None):
        """Table of estimates laid out like Tables 1 and 2 of the paper.

        Parameters
        ----------
        reference : mapping, pandas.Series, pandas.DataFrame or str, optional
            Extra columns: a Series (named by its ``name`` or ``"reference"``),
            a dict of name to Series/mapping, a DataFrame, or the key of a
            stored reference.  By default every stored reference (e.g. truth,
            empirical) is shown.

        Returns
        -------
        pandas.DataFrame
            Index ``parameter``; columns ``estimate``, ``std_error``,
            ``pct_error`` (= 100 s/|θ|), ``std_error_corrected`` when
            available, ``unit``, the reference columns, and with a ``truth``
            reference ``error_in_se`` = (estimate - truth) / std_error.
        """
        rows = self._summary_rows()
        with np.errstate(divide="ignore", invalid="ignore"):
            pct = 100.0 * rows["std_error"] / rows["estimate"].abs()
        rows.insert(2, "pct_error", pct)
        for k, v in self._references(reference).items():
            rows[k] = _series(v).reindex(rows.index)
        if "truth" in rows.columns:
            with np.errstate(divide="ignore", invalid="ignore"):
                rows["error_in_se"] = (rows["estimate"] - rows["truth"]) / rows["std_error"]
        rows.index = rows.index.rename("parameter")   # a new Index: params.index is shared
        return rows

    def summary_text(self, float_format=None):
        """:meth:`summary` as text, as ``summary().to_string(float_format=...)`` prints it.

        Parameters
        ----------
        float_format : callable, optional
            Formats each number (default ``"{:.4f}".format``).

        Returns
        -------
        str
            The table (display width 200, at most 20 columns).  Laid out
            from the arrays while the fields are still held as arrays (no
            pandas: the command line's ``estimate``), else by pandas; a test checks
            that the two agree character for character.
        """
        ff = float_format or "{:.4f}".format
        text = self._summary_text_from_arrays(ff)
        if text is not None:
            return text
        with pd.option_context("display.width", _DISPLAY_WIDTH,
                               "display.max_columns", _DISPLAY_COLUMNS):
            return self.summary().to_string(float_format=ff)

    def _summary_text_from_arrays(self, ff):
        """The layout of ``DataFrame.to_string`` for :meth:`summary`'s table, or None.

        Written by hand (pandas' own formatter is what the command line must
        not import): the index left-aligned, every column right-aligned to
        the wider of its header and its cells, one space between columns,
        a leading space on text cells and on numeric headers, numbers by
        ``ff`` and NaN as ``NaN``.  None when that simple layout would not be pandas' (a field
        already built, the table wider than the display, long text cells).
        """
        if any(type(self.__dict__.get(f)) is not _Later
               for f in ("params", "std_errors", "reference")):
            return None
        est, names = _raw(self, "params")
        se, se_names = _raw(self, "std_errors")
        if se_names != names:
            return None
        with np.errstate(divide="ignore", invalid="ignore"):
            cols = {"estimate": est, "std_error": se, "pct_error": 100.0 * se / np.abs(est)}
        sec = _raw(self, "std_errors_corrected")
        if sec is not None:
            if sec[1] != names:
                return None
            cols["std_error_corrected"] = sec[0]
        cols["unit"] = [str(self.units.get(n, "")) for n in names]
        for k, (v, n) in _raw(self, "reference").items():
            if k in cols:
                return None
            at = dict(zip(n, v.tolist()))
            cols[k] = np.array([at.get(p, np.nan) for p in names], dtype=float)
        if "truth" in cols:
            with np.errstate(divide="ignore", invalid="ignore"):
                cols["error_in_se"] = (est - cols["truth"]) / se
        cells = {}
        for k, v in cols.items():
            if k == "unit":
                cells[k] = [f" {u}" for u in v]
                if any(len(u) > 50 for u in v):
                    return None           # pandas would shorten them (max_colwidth)
            else:
                cells[k] = ["NaN" if math.isnan(x) else ff(x) for x in v.tolist()]
        index = [str(n) for n in names]
        w0 = max([len("parameter"), *map(len, index)])
        # a numeric column's header gets a leading space, as its cells' signs do
        widths = {k: max([len(k) + (k != "unit"), *map(len, c)]) for k, c in cells.items()}
        if len(cols) > _DISPLAY_COLUMNS or w0 + sum(w + 1 for w in widths.values()) > _DISPLAY_WIDTH:
            return None
        head = " " * w0 + "".join(" " + k.rjust(widths[k]) for k in cells)
        lines = [head, "parameter".ljust(len(head))]
        for i, n in enumerate(index):
            lines.append(n.ljust(w0) + "".join(" " + c[i].rjust(widths[k])
                                               for k, c in cells.items()))
        return "\n".join(lines)

    # -- interchange ------------------------------------------------------
    def to_dict(self):
        """The brief's ``--json`` document as a dict of plain JSON types.

        Returns
        -------
        dict
            ``{"params": {NAME: {"estimate", "std_error"}}, "correlation":
            {NAME: {NAME: r}}, "converged", "iterations", "cost", "method",
            "band_hz": [f0, f1] or None}`` plus ``covariance``, ``units``,
            ``reference`` (see Notes of :class:`FitResult`) and the keys of
            the subclass.  NaN and Inf are None.
        """
        est, names = _raw(self, "params")
        names, est = list(names), est.tolist()
        se = self._values_of("std_errors", names).tolist()
        sec = (None if _raw(self, "std_errors_corrected") is None
               else self._values_of("std_errors_corrected", names).tolist())
        corr, corr_names = self._corr_array()
        cov, cov_names = _raw(self, "cov")
        params = {}
        for i, n in enumerate(names):
            params[n] = {"estimate": json_number(est[i]), "std_error": json_number(se[i])}
            if sec is not None:
                params[n]["std_error_corrected"] = json_number(sec[i])
        d = {
            "params": params,
            "correlation": _array_to_dict(corr, corr_names),
            "converged": bool(self.converged),
            "iterations": int(self.iterations),
            "cost": json_number(self.cost),
            "method": str(self.method),
            "band_hz": None if self.band_hz is None else [json_number(b) for b in self.band_hz],
            "covariance": _array_to_dict(cov, cov_names),
            "units": {str(k): str(v) for k, v in self.units.items()},
            "reference": {str(k): _values_to_dict(v, n)
                          for k, (v, n) in _raw(self, "reference").items()},
        }
        if _raw(self, "cov_corrected") is not None:
            d["covariance_corrected"] = _array_to_dict(*_raw(self, "cov_corrected"))
        d.update(self._extra_dict())
        return d

    def _values_of(self, field_name, names):
        """Values of a Series field in the order ``names``, from its arrays when unbuilt."""
        v, own = _raw(self, field_name)
        if list(own) == list(names):
            return v
        return _values(getattr(self, field_name), names)

    def _extra_dict(self):
        """Keys a subclass adds to :meth:`to_dict`."""
        return {}

    @classmethod
    def _extra_kwargs(cls, d):
        """Fields of a subclass read back from its :meth:`to_dict` keys."""
        return {}

    @classmethod
    def from_dict(cls, d):
        """Rebuild a result from its :meth:`to_dict` document.

        Parameters
        ----------
        d : dict
            The document.  Without ``covariance`` (e.g. a file of another
            program with only the brief's keys) the covariance is rebuilt
            from the standard errors and the correlations.

        Returns
        -------
        FitResult
            An instance of the class it is called on.

        Raises
        ------
        InputError
            A document that is not a result (missing ``params``, values
            that are not numbers), naming the key.
        """
        if not isinstance(d, dict) or not isinstance(d.get("params"), dict):
            raise InputError("result JSON: not a result document (needs an object 'params' "
                             "of NAME -> {estimate, std_error})")
        names = list(d["params"])
        try:
            est = pd.Series({n: _unnum(d["params"][n]["estimate"]) for n in names}, dtype=float)
            se = pd.Series({n: _unnum(d["params"][n].get("std_error")) for n in names},
                           dtype=float)
            sec = None
            if names and all("std_error_corrected" in d["params"][n] for n in names):
                sec = pd.Series({n: _unnum(d["params"][n]["std_error_corrected"])
                                 for n in names}, dtype=float)
        except (KeyError, TypeError, ValueError, AttributeError) as e:
            raise InputError(f"result JSON: 'params' entries must be {{estimate, std_error}} "
                             f"numbers ({type(e).__name__}: {e})") from None
        if d.get("covariance") is not None:
            cov = _matrix_from_dict(d["covariance"], names, "covariance")
        else:
            corr = d.get("correlation") or {}
            r = (_matrix_from_dict(corr, names, "correlation").to_numpy() if corr
                 else np.eye(len(names)))
            cov = pd.DataFrame(r * np.outer(se, se), index=names, columns=names)
        cc = d.get("covariance_corrected")
        cc = None if cc is None else _matrix_from_dict(cc, names, "covariance_corrected")
        band = d.get("band_hz")
        units = d.get("units") or {}
        refs = d.get("reference") or {}
        if not isinstance(units, dict) or not isinstance(refs, dict):
            raise InputError("result JSON: 'units' and 'reference' must be objects")
        kwargs = dict(
            converged=bool(d.get("converged", True)), iterations=int(d.get("iterations", 0)),
            cost=_unnum(d.get("cost")), method=str(d.get("method", "")),
            band_hz=None if band is None else tuple(_unnum(b) for b in band),
            units={str(k): str(v) for k, v in units.items()},
            reference={k: _series_from_dict(v, f"reference.{k}", name=k)
                       for k, v in refs.items()},
            std_errors_corrected=sec, cov_corrected=cc)
        kwargs.update(cls._extra_kwargs(d))
        return cls(params=est, std_errors=se, cov=cov, **kwargs)

    def to_json(self, path=None, *, overwrite=False, indent=2):
        """:meth:`to_dict` as JSON text, returned or written to a file.

        Parameters
        ----------
        path : str or path-like, optional
            File to write; when None the text is returned.
        overwrite : bool
            Replace an existing file (by default refuse).
        indent : int
            JSON indentation.

        Returns
        -------
        str or pathlib.Path
            The text when ``path`` is None, else the path written.

        Raises
        ------
        FileExistsError
            ``path`` exists and ``overwrite`` is False.
        """
        text = json.dumps(self.to_dict(), indent=indent, allow_nan=False)
        if path is None:
            return text
        p = pathlib.Path(path)
        with open(p, "w" if overwrite else "x", encoding="utf-8") as fh:
            fh.write(text + "\n")
        return p

    @classmethod
    def from_json(cls, path_or_text):
        """Read a result written by :meth:`to_json`.

        Parameters
        ----------
        path_or_text : str or path-like
            A file name or the JSON text itself.

        Returns
        -------
        FitResult
            An instance of the class it is called on.

        Raises
        ------
        ManeuverError
            A file that cannot be read or is not valid JSON (naming it).
        InputError
            A document that is not a result.
        """
        s = path_or_text if isinstance(path_or_text, str) else None
        if s is not None and s.lstrip()[:1] in ("{", "["):
            try:
                return cls.from_dict(json.loads(s))
            except json.JSONDecodeError as e:
                raise InputError(f"result JSON text not valid ({e.msg})") from None
        p = pathlib.Path(path_or_text)
        d = read_json_file(p)
        try:
            return cls.from_dict(d)
        except InputError as e:
            raise ManeuverError(str(e), file=p) from None

    # -- display ------------------------------------------------------------
    def _subject(self):
        """What was fitted to what, for :meth:`__repr__` ('' when unknown)."""
        return ""

    def _status_line(self):
        n = len(self.params)
        subject = self._subject()
        band = ("" if self.band_hz is None
                else f", band {self.band_hz[0]:.3g}–{self.band_hz[1]:.3g} Hz")
        its = f", {self.iterations} iterations" if self.iterations else ""
        return (f"{self.method or 'fit'}{' ' + subject if subject else ''}{band}: "
                f"{n} parameter{'s' if n != 1 else ''}, converged={self.converged}{its}")

    def __repr__(self):
        return f"<{type(self).__name__} {self._status_line()} (see .summary())>"

    def _repr_html_(self):
        flagged = self.correlated()
        extra = ""
        if flagged:
            extra = ("<p>|r| &gt; 0.9: "
                     + ", ".join(f"{a}–{b} {r:+.2f}" for a, b, r in flagged) + "</p>")
        return (f"<p>{type(self).__name__} {self._status_line()}</p>"
                + self.summary().to_html(float_format=lambda v: f"{v:.4g}") + extra)


@with_fit_fields_doc
@_defer("fixed", "noise", "residuals", "outputs", "measured", "residuals_f", "outputs_f",
        "measured_f", "model_object")
@dataclass(frozen=True, eq=False, kw_only=True, repr=False)
class EstimationResult(FitResult):
    """Estimates, Cramér–Rao standard errors and the fit record of one estimation.

    Parameters
    ----------
    model : str
        Name of the model.
    maneuver : str
        Name of the maneuver (record) the model was fitted to.
    cost_history : tuple of float
        Cost after each iteration, starting with the starting values.
    reason : str
        Why the iteration stopped.
    fixed : pandas.Series
        Values of the parameters held fixed.
    noise : pandas.Series
        Estimated residual variance (time domain) or power spectral density
        (frequency domain, Eq. 21) of each output or equation.
    residuals, outputs, measured : pandas.DataFrame, optional
        Time-domain residuals, model outputs and measurements, indexed by
        time ``t`` [s], one column per output (SI units).
    residuals_f, outputs_f, measured_f : pandas.DataFrame, optional
        Their finite Fourier transforms (complex, unit of signal times s),
        indexed by frequency ``f_hz``.
    model_object : object, optional
        The fitted model itself (e.g. a :class:`sidlib.models.LinearModel`
        with the estimates as nominal values), for plots and predictions.
    info : dict
        Further details (information matrix condition, timings ...).

    Notes
    -----
    Implements the reporting of Sec. VII: estimates with their Cramér–Rao
    standard errors ``s`` and ``100 s / |θ|`` (Table 2) and the pairwise
    correlation coefficients (Tables 3–5), flagged when ``|r| > 0.9``.
    ``cov`` is the inverse information matrix; control derivatives are per
    degree in ``units``.  The JSON document adds ``model``, ``record``,
    ``cost_history``, ``reason``, ``fixed`` and ``noise``, ``record_file``,
    ``fit`` (per output: residual RMS in the named SI ``unit``, normalised
    RMS, R², Theil's inequality coefficient, and the same with the mean
    residual removed under ``bias_removed``), ``output_units``,
    ``input_units`` (of each model input's column, its command column for a
    command; absent in files of older versions), ``record_digest``
    (:func:`sidlib.estimation.common.record_digest` of the record: a
    validation recognises a copy of it; absent in older files), ``compat``
    (the gyro corrections ``lambda_<g>``, ``b_<g>`` [-, rad/s] applied to
    the record, when any were: a validation corrects its record alike),
    ``warnings`` and ``sidlib_version``, and, for a time-domain fit with
    corrected bounds, ``corrected_bounds`` (which correction:
    ``"larger"``, ``"process-noise"``, ``"autoregressive"`` or
    ``"morelli-klein"``, see :func:`sidlib.estimation.tdoe`); ``model`` is ``{"name",
    "definition"}`` (:func:`sidlib.modelfile.model_definition`).  The time
    series and the model object are not written: :meth:`from_json` rebuilds
    the model from its definition with the estimates and fixed values as its
    values (``model_object``, a :class:`~sidlib.exceptions.ModelError` when
    it cannot be rebuilt), so that a result read back can predict a new
    record (:func:`sidlib.validation.validate`).
    """

    model: str = ""
    maneuver: str = ""
    cost_history: tuple = ()
    reason: str = ""
    fixed: pd.Series = field(default_factory=lambda: pd.Series(dtype=float))
    noise: pd.Series = field(default_factory=lambda: pd.Series(dtype=float))
    residuals: pd.DataFrame | None = None
    outputs: pd.DataFrame | None = None
    measured: pd.DataFrame | None = None
    residuals_f: pd.DataFrame | None = None
    outputs_f: pd.DataFrame | None = None
    measured_f: pd.DataFrame | None = None
    model_object: object = field(default=None, repr=False)
    info: dict = field(default_factory=dict, repr=False)

    def _subject(self):
        return f"fit of {self.model or 'model'} to {self.maneuver or 'data'}"

    # -- the identification record's fit ----------------------------------
    def identification_residuals(self, *, biases=True):
        """Time-domain residuals of the identification record.

        Parameters
        ----------
        biases : bool
            Remove each output's mean residual (an output bias), as
            :func:`sidlib.validation.validate` does on a new record.

        Returns
        -------
        pandas.DataFrame or None
            Index ``t`` [s], one column per output (SI); None when the result
            carries no time series (e.g. read back from JSON).
        """
        if self.measured is None or self.outputs is None:
            return None
        cols = [c for c in self.measured.columns if c in self.outputs.columns]
        v = self.measured[cols] - self.outputs[cols]
        return v - v.mean() if biases else v

    def identification_metrics(self, *, biases=True):
        """Residual RMS, normalised RMS, R² and Theil coefficient of the fit per output.

        Parameters
        ----------
        biases : bool
            Metrics with each output's mean residual removed (what a
            validation compares its prediction with), else of the raw
            residuals (the same numbers as ``info["fit"]`` of a time-domain
            fit).

        Returns
        -------
        pandas.DataFrame
            Index ``output``; columns ``rms`` (SI unit of the output),
            ``nrmse``, ``r2``, ``tic`` (see :func:`fit_metrics`).  From the
            time series when the result has them, else from the ``fit``
            document it was read from; empty when neither is known.
        """
        v = self.identification_residuals(biases=biases)
        if v is not None:
            cols = list(v.columns)
            z = self.measured[cols].to_numpy().T
            m = fit_metrics(z, z - v.to_numpy().T)
            m.index = pd.Index(cols, name="output")
            return m
        stored = self.info.get("fit_document") or {}
        rows = {o: (e.get("bias_removed") if biases else e) or {} for o, e in stored.items()}
        rows = {o: e for o, e in rows.items() if e and stored[o].get("domain") == "time"}
        m = pd.DataFrame({o: {k: _unnum(e.get(k)) for k in _FIT_KEYS} for o, e in rows.items()},
                         index=list(_FIT_KEYS), dtype=float).T
        m.index.name = "output"
        return m

    def _fit_document(self):
        """The JSON ``fit`` block: per output RMS, R², TIC with the RMS unit named."""
        units = self.info.get("output_units") or {}
        measured, outputs = _rows_of(self, "measured"), _rows_of(self, "outputs")
        if measured is not None and outputs is not None:
            # identification_metrics(biases=False / True), on the arrays
            (zm, zn), (yo, yn) = measured, outputs
            cols = [c for c in zn if c in yn]
            z = np.asarray(zm, dtype=float)[[zn.index(c) for c in cols]]
            v = z - np.asarray(yo, dtype=float)[[yn.index(c) for c in cols]]
            raw = fit_metrics(z, z - v, as_frame=False)
            unbiased = fit_metrics(z, z - (v - v.mean(axis=1, keepdims=True)), as_frame=False)
            return {str(o): {**{k: json_number(raw[k][i]) for k in _FIT_KEYS},
                             "unit": str(units.get(o, "")), "domain": "time",
                             "bias_removed": {k: json_number(unbiased[k][i])
                                              for k in _FIT_KEYS}}
                    for i, o in enumerate(cols)}
        fit = self.info.get("fit")
        if fit and self.info.get("fit_domain") == "band":
            # transforms on the band: the RMS is in the output's unit times s
            return {str(o): {"rms": json_number(e["rms"]), "r2": json_number(e["r_squared"]),
                             "tic": json_number(e["theil"]),
                             "unit": f"{units[o]} s" if units.get(o) else "",
                             "domain": "band"}
                    for o, e in fit.items()}
        return dict(self.info.get("fit_document") or {})

    def _extra_dict(self):
        definition = self.info.get("model_definition")
        return {"model": {"name": str(self.model), "definition": definition},
                "record": str(self.maneuver or self.info.get("record") or ""),
                "record_file": str(self.info.get("record") or ""),
                "cost_history": [json_number(c) for c in self.cost_history],
                "reason": str(self.reason), "fixed": _values_to_dict(*_raw(self, "fixed")),
                "noise": _values_to_dict(*_raw(self, "noise")),
                "fit": self._fit_document(),
                "output_units": {str(k): str(v) for k, v in
                                 (self.info.get("output_units") or {}).items()},
                **({"input_units": {str(k): str(v) for k, v in self.info["input_units"].items()}}
                   if self.info.get("input_units") is not None else {}),
                **({"record_digest": str(self.info["record_digest"])}
                   if self.info.get("record_digest") else {}),
                **({"compat": {str(k): json_number(v) for k, v in self.info["compat"].items()}}
                   if self.info.get("compat") else {}),
                "warnings": [str(w) for w in self.info.get("warnings") or ()],
                "sidlib_version": str(self.info.get("sidlib_version") or __version__),
                **({"corrected_bounds": str(self.info["corrected_bounds"])}
                   if self.info.get("corrected_bounds") else {})}

    @classmethod
    def _extra_kwargs(cls, d):
        if "corrections" in d and "kinematics" in d:   # what CompatibilityResult writes
            raise InputError("a compatibility result (gyro corrections, as 'sidlib compat "
                             "--json' writes), not an estimate (as 'sidlib estimate --json' "
                             "writes); gyro corrections go to --compat (compat=)")
        model = d.get("model", "")
        if isinstance(model, dict):  # {"name", "definition"}; a bare name in older files
            name, definition = str(model.get("name", "")), model.get("definition")
        else:
            name, definition = str(model or ""), None
        fit = d.get("fit") or {}
        warns = d.get("warnings") or []
        ounits = d.get("output_units") or {}
        if not (isinstance(fit, dict) and all(isinstance(e, dict) for e in fit.values())):
            raise InputError("result JSON: 'fit' must be a map output -> {rms, r2, tic, unit}")
        iunits = d.get("input_units")      # absent in files written before sidlib wrote it
        if not isinstance(warns, list) or not isinstance(ounits, dict) or not isinstance(
                iunits, (dict, type(None))):
            raise InputError("result JSON: 'warnings' must be a list, 'output_units' and "
                             "'input_units' objects")
        if definition is not None and not isinstance(definition, dict):
            raise InputError("result JSON: 'model.definition' must be an object")
        record = str(d.get("record", ""))
        info = {"model_definition": definition, "record": str(d.get("record_file") or record),
                "fit_document": fit,
                "output_units": {str(k): str(v) for k, v in ounits.items()},
                "warnings": [str(w) for w in warns],
                "sidlib_version": str(d.get("sidlib_version", ""))}
        if iunits is not None:
            info["input_units"] = {str(k): str(v) for k, v in iunits.items()}
        if d.get("record_digest"):
            info["record_digest"] = str(d["record_digest"])
        compat = d.get("compat")
        if compat is not None:
            if not (isinstance(compat, dict) and all(isinstance(v, (int, float))
                                                     and not isinstance(v, bool)
                                                     for v in compat.values())):
                raise InputError("result JSON: 'compat' must be an object NAME -> number "
                                 "(the gyro corrections the estimate applied)")
            info["compat"] = {str(k): float(v) for k, v in compat.items()}
        if d.get("corrected_bounds"):       # which coloured-residual correction (tdoe)
            info["corrected_bounds"] = str(d["corrected_bounds"])
        fixed = _series_from_dict(d.get("fixed") or {}, "fixed")
        estimates = {n: _unnum(e["estimate"]) for n, e in d["params"].items()}
        return {"model": name, "maneuver": record,
                "cost_history": tuple(_unnum(c) for c in d.get("cost_history") or ()),
                "reason": str(d.get("reason", "")), "fixed": fixed,
                "noise": _series_from_dict(d.get("noise") or {}, "noise"),
                "info": info, "model_object": _rebuilt_model(definition, fixed, estimates)}


    def plot(self, kind="fit", **kwargs):
        """Plot the fit (Fig. 10), the residuals (Fig. 11) or the frequency fit.

        Parameters
        ----------
        kind : {"fit", "residuals", "frequency"}
            Which figure.
        **kwargs
            Passed to the plot function of :mod:`sidlib.plotting.estimation`.

        Returns
        -------
        matplotlib.figure.Figure
        """
        from .plotting import estimation as _pe

        funcs = {"fit": _pe.plot_fit, "residuals": _pe.plot_residuals,
                 "frequency": _pe.plot_frequency_fit}
        if kind not in funcs:
            raise InputError(f"kind must be one of {sorted(funcs)}, got {kind!r}")
        return funcs[kind](self, **kwargs)




def _rebuilt_model(definition, fixed, estimates):
    """The model of a definition with the fixed values and estimates as its values."""
    if definition is None:
        return None
    model = modelfile.build_model(definition)
    known = set(model.param_names)
    values = {k: float(v) for k, v in {**dict(fixed), **estimates}.items()
              if k in known and np.isfinite(v)}
    if not values:
        return model
    # LinearModel.with_values takes a mapping, NonlinearModel.with_values keywords
    return model.with_values(values) if hasattr(model, "nominal") else model.with_values(**values)


def compare(results, names=None, *, columns=("estimate", "std_error")):
    """Side-by-side table of several results (statsmodels ``summary_col`` style).

    Parameters
    ----------
    results : sequence of EstimationResult
        The results to compare.
    names : sequence of str, optional
        Column labels; default ``method`` of each result (numbered when
        repeated).
    columns : sequence of str
        Which summary columns to show for each result.

    Returns
    -------
    pandas.DataFrame
        Rows: the union of the parameter names; columns: a MultiIndex
        (result name, summary column).

    Examples
    --------
    >>> import pandas as pd
    >>> from sidlib.results import EstimationResult, compare
    >>> a = EstimationResult.from_covariance(pd.Series({"k": 1.0}), [[0.01]], method="fdee")
    >>> b = EstimationResult.from_covariance(pd.Series({"k": 1.1}), [[0.04]], method="fdoe")
    >>> compare([a, b]).round(2).to_numpy().tolist()
    [[1.0, 0.1, 1.1, 0.2]]
    """
    results = list(results)
    if names is None:
        names, seen = [], {}
        for r in results:
            base = r.method or "result"
            seen[base] = seen.get(base, 0) + 1
            names.append(base if seen[base] == 1 else f"{base}_{seen[base]}")
    names = list(names)
    if len(names) != len(results):
        raise InputError(f"names: expected {len(results)} names, got {len(names)}")
    frames = {n: r.summary(reference={})[list(columns)] for n, r in zip(names, results)}
    order = []
    for r in results:
        order += [p for p in r.params.index if p not in order]
    out = pd.concat(frames, axis=1).reindex(order)
    out.index.name = "parameter"
    return out
