"""Models from files: ``MODEL.toml`` and ``file.py:factory``, and back.

A user's own model reaches sidlib in one of three ways, each usable from the
command line (``sidlib estimate REC.csv --model SPEC``) and from Python:

* a rig model by name (``"pitch"``, ``"yaw"``, ``"roll"``; Sec. V of the paper);
* a TOML file describing a transfer function or a state-space model
  (:func:`load_model`), for example SIDPAC's classic low-order equivalent
  system ``q/u = (b1 s + b0) exp(-s tau) / (s² + a1 s + a0)``::

      name = "loes"
      kind = "transfer_function"
      inputs = ["dx"]
      outputs = ["q"]
      num = ["b1", "b0"]          # highest power first
      den = ["a1", "a0"]          # below the leading 1
      delay = "tau"

* ``path/to/file.py:factory``, a Python function of no arguments returning a
  :class:`sidlib.models.LinearModel` or a nonlinear model (the user's own
  code, loaded with :mod:`importlib`).

:func:`model_definition` turns any of them into a JSON-able dict, and
:func:`build_model` rebuilds the model from it, so that a saved estimate can
rebuild the model it was fitted with.

The TOML format
---------------
Top-level keys:

``name`` (str), ``kind`` (``"transfer_function"`` or ``"state_space"``),
``inputs``, ``outputs`` (lists of names; columns of the record), optional
``description`` (str), ``fixed`` (list of parameter names held at their
starting values), ``input_units`` (table input -> ``"rad"`` or ``"deg"``: the
unit the control coefficients are per; default ``"rad"``, i.e. per unit of
the record's column as read), and the tables ``[start]`` (name = value),
``[bounds]`` (name = [lo, hi]) and ``[units]`` (name = "unit string").

A transfer function (one input, one output) has ``num`` and ``den``
(coefficients below the leading 1, highest power first) and an optional
``delay``; each entry is a parameter name or a number (a fixed constant).
Parameters start at 0 unless ``[start]`` says otherwise.

A state-space model has ``states`` (names), matrices ``A``, ``B``, ``C`` and
optionally ``D`` (lists of rows; D defaults to zeros) and an optional
``delays`` table (input -> parameter name or number [s]).  Every parameter
of a state-space model is declared by its starting value in ``[start]``, so
that a misspelt name in a matrix is an error, not a new parameter.  A matrix
entry is a number or an expression of the small grammar::

    entry  := ["-"] factor ["*" factor]
    factor := number | name

e.g. ``-V_T``, ``2*zeta``, ``-2*zeta*wn`` is *not* allowed (two products);
write a parameter for it.  Entries are parsed with :mod:`ast` restricted to
those nodes; nothing is evaluated.

Every error (a missing key, a wrong type, an unknown name, a matrix of the
wrong shape, bad bounds, a file that is not UTF-8 or not TOML) is a
:class:`~sidlib.exceptions.ModelError` naming the file and the key (and for a
matrix the row and column, counted from 1).

Examples
--------
>>> import numpy as np, sidlib as sid
>>> text = '''
... name = "loes"
... kind = "transfer_function"
... inputs = ["dx"]
... outputs = ["q"]
... num = ["b1", "b0"]
... den = ["a1", "a0"]
... delay = "tau"
... [start]
... b1 = 1.0
... b0 = 2.0
... a1 = 3.0
... a0 = 50.0
... '''
>>> m = sid.modelfile.model_from_toml(text)
>>> m.param_names
['b1', 'b0', 'a1', 'a0', 'tau']
>>> round(float(m.frequency_response([0.0])[0, 0, 0].real), 4)
0.04
>>> d = sid.modelfile.model_definition(m)
>>> m2 = sid.modelfile.build_model(d)
>>> bool(np.allclose(m2.frequency_response([1.0, 5.0]), m.frequency_response([1.0, 5.0])))
True
"""

from __future__ import annotations

import ast
import copy
import functools
import importlib.util
import inspect
import math
import os
import pathlib
import tomllib

import numpy as np

from . import models
from .exceptions import ModelError

__all__ = [
    "KINDS",
    "build_model",
    "load_model",
    "model_definition",
    "model_from_toml",
    "model_source_path",
    "uses_airspeed",
    "parse_entry",
]

#: The model kinds a TOML file may declare.
KINDS = ("transfer_function", "state_space")

_COMMON_KEYS = {"name", "kind", "inputs", "outputs", "description", "fixed", "input_units",
                "start", "bounds", "units"}
_KIND_KEYS = {"transfer_function": {"num", "den", "delay"},
              "state_space": {"states", "A", "B", "C", "D", "delays"}}
_GRAMMAR = "a number, name, -name, number*name or name*name"


# -- the entry grammar ----------------------------------------------------------

def _factor(node, where, text):
    sign = 1.0
    if isinstance(node, ast.UnaryOp) and isinstance(node.op, (ast.USub, ast.UAdd)):
        sign = -1.0 if isinstance(node.op, ast.USub) else 1.0
        node = node.operand
    if (isinstance(node, ast.Constant) and isinstance(node.value, (int, float))
            and not isinstance(node.value, bool)):
        return sign * float(node.value), None
    if isinstance(node, ast.Name):
        return sign, node.id
    raise ModelError(f"{where}: {text!r} is not {_GRAMMAR}")


def parse_entry(value, where="entry"):
    """Parse one model entry: a number or ``[-] factor [* factor]``.

    Parameters
    ----------
    value : str, int or float
        The entry as written in the TOML file.
    where : str
        Location for error messages (file, key, row, column).

    Returns
    -------
    coefficient : float
        The numeric factor.
    names : tuple of str
        Parameter names multiplied in (empty for a number).

    Raises
    ------
    ModelError
        For anything outside the grammar (nothing is ever evaluated).

    Examples
    --------
    >>> parse_entry("-V_T")
    (-1.0, ('V_T',))
    >>> parse_entry("2*zeta")
    (2.0, ('zeta',))
    >>> parse_entry(0.5)
    (0.5, ())
    """
    if isinstance(value, bool) or not isinstance(value, (int, float, str)):
        raise ModelError(f"{where}: expected {_GRAMMAR}, got {type(value).__name__} {value!r}")
    if not isinstance(value, str):
        if not math.isfinite(value):
            raise ModelError(f"{where}: {value!r} is not a finite number")
        return float(value), ()
    try:
        node = ast.parse(value.strip(), mode="eval").body
    except SyntaxError:
        raise ModelError(f"{where}: cannot parse {value!r}; an entry is {_GRAMMAR}") from None
    sign = 1.0
    if (isinstance(node, ast.UnaryOp) and isinstance(node.op, ast.USub)
            and isinstance(node.operand, ast.BinOp)):
        sign, node = -1.0, node.operand
    factors = ([node.left, node.right] if isinstance(node, ast.BinOp)
               and isinstance(node.op, ast.Mult) else [node])
    coef, names = sign, []
    for f in factors:
        c, n = _factor(f, where, value)
        coef *= c
        if n is not None:
            names.append(n)
    if not math.isfinite(coef):
        raise ModelError(f"{where}: {value!r} is not finite")
    return coef, tuple(names)


class _MatrixBuild:
    """Picklable ``build(p) -> (A, B, C, D)`` of parsed matrix entries."""

    def __init__(self, matrices):
        self.matrices = matrices       # tuple of 4 tuples of rows of (coef, names)

    def __call__(self, p):
        return tuple(np.array([[c * math.prod(p[n] for n in names) for c, names in row]
                               for row in M], dtype=float) for M in self.matrices)


class _Defined:
    """A model's build function together with the definition it came from."""

    def __init__(self, build, definition):
        self.build = build
        self.definition = definition

    def __call__(self, p):
        return self.build(p)


def _tag(model, definition):
    # LinearModel keeps its build callable through with_values/with_free, so the
    # definition travels with every copy (the fitted model of a result included)
    if isinstance(model, models.LinearModel):
        model.build = _Defined(model.build, copy.deepcopy(definition))
    return model


# -- TOML ---------------------------------------------------------------------

def _names(d, key, src, *, required=True):
    if key not in d:
        if required:
            raise ModelError(f"{src}: missing key {key!r}")
        return []
    v = d[key]
    if isinstance(v, str):
        v = [v]
    if (not isinstance(v, list) or not v
            or not all(isinstance(x, str) and x.isidentifier() for x in v)):
        raise ModelError(f"{src}: key {key!r} must be a list of names, got {v!r}")
    if len(set(v)) != len(v):
        raise ModelError(f"{src}: key {key!r} has duplicate names {v!r}")
    return list(v)


def _table(d, key, src):
    v = d.get(key, {})
    if not isinstance(v, dict):
        raise ModelError(f"{src}: [{key}] must be a table (name = value), got {v!r}")
    return v


def _matrix(d, key, src, shape, known):
    rows, cols = shape
    if key not in d:
        if key == "D":
            return tuple(tuple((0.0, ()) for _ in range(cols)) for _ in range(rows))
        raise ModelError(f"{src}: missing key {key!r}")
    M = d[key]
    if rows == 0 and M == []:
        return ()
    if not isinstance(M, list) or len(M) != rows:
        raise ModelError(f"{src}: key {key!r} must be a list of {rows} rows, got "
                         f"{len(M) if isinstance(M, list) else type(M).__name__}")
    out = []
    for i, row in enumerate(M, 1):
        if not isinstance(row, list) or len(row) != cols:
            n = len(row) if isinstance(row, list) else type(row).__name__
            raise ModelError(f"{src}: key {key!r}, row {i}: {n} entries, expected {cols}")
        r = []
        for j, e in enumerate(row, 1):
            where = f"{src}: key {key!r}, row {i}, column {j}"
            c, names = parse_entry(e, where)
            bad = [n for n in names if n not in known]
            if bad:
                raise ModelError(f"{where}: unknown name {bad[0]!r}; declare every parameter "
                                 "with its starting value in [start]")
            r.append((c, names))
        out.append(tuple(r))
    return tuple(out)


def _delay_entry(v, where):
    """A delay: a parameter name (free) or a number of seconds (fixed)."""
    c, names = parse_entry(v, where)
    if names and (c != 1.0 or len(names) != 1):
        raise ModelError(f"{where}: a delay is a parameter name or a number of seconds, "
                         f"got {v!r}")
    if not names and c < 0:
        raise ModelError(f"{where}: a delay cannot be negative, got {v!r}")
    return names[0] if names else c


def _float_table(t, key, src, allowed):
    out = {}
    for k, v in t.items():
        if k not in allowed:
            raise ModelError(f"{src}: [{key}] names {k!r}, which is not a parameter of the "
                             f"model ({', '.join(allowed) or 'none'})")
        out[k] = v
    return out


def _finish(model, d, src, params, extra_fixed=()):
    """Apply [start], [bounds], [units] and fixed to a model's parameters."""
    start = _float_table(_table(d, "start", src), "start", src, params)
    for k, v in start.items():
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
            raise ModelError(f"{src}: [start] {k} must be a finite number, got {v!r}")
    bounds = _float_table(_table(d, "bounds", src), "bounds", src, params)
    for k, v in bounds.items():
        ok = (isinstance(v, list) and len(v) == 2
              and all(isinstance(b, (int, float)) and not isinstance(b, bool) for b in v))
        if not ok or not v[0] < v[1]:
            raise ModelError(f"{src}: [bounds] {k} must be [lo, hi] with lo < hi, got {v!r}")
        s = start.get(k, model.nominal[k])
        if not v[0] <= s <= v[1]:
            raise ModelError(f"{src}: [bounds] {k} = {v!r} does not contain its starting "
                             f"value {s:g}")
    units = _float_table(_table(d, "units", src), "units", src, params)
    for k, v in units.items():
        if not isinstance(v, str):
            raise ModelError(f"{src}: [units] {k} must be a string, got {v!r}")
    fixed = _names(d, "fixed", src, required=False) + list(extra_fixed)
    unknown = [k for k in fixed if k not in params]
    if unknown:
        raise ModelError(f"{src}: key 'fixed' names {unknown[0]!r}, which is not a parameter "
                         f"of the model ({', '.join(params)})")
    new = []
    for p in model.params:
        lo, hi = bounds.get(p.name, p.bounds)
        new.append(models.Parameter(p.name, start.get(p.name, p.nominal),
                                    free=p.free and p.name not in fixed,
                                    bounds=(float(lo), float(hi)),
                                    unit=units.get(p.name, p.unit), description=p.description))
    return models.LinearModel(model.name, model.states, model.inputs, model.outputs, new,
                              model.build, delays=model.delays, input_units=model.input_units,
                              description=model.description)


def _numeric_delays(d):
    """Names of the fixed parameters standing for delays given as numbers."""
    if d.get("kind") == "transfer_function":
        dl = {d["inputs"][0]: d["delay"]} if "delay" in d else {}
    else:
        dl = d.get("delays", {})
    return {f"tau_{k}" for k, v in dl.items() if not isinstance(v, str)}


def _input_units(d, src, inputs):
    iu = _table(d, "input_units", src)
    for k, v in iu.items():
        if k not in inputs or v not in ("rad", "deg"):
            raise ModelError(f"{src}: [input_units] {k} = {v!r}: an input of the model "
                             "(rad or deg)")
    return dict(iu)


def _from_dict(d, src):
    if not isinstance(d, dict):
        raise ModelError(f"{src}: a model definition is a table of keys, got {d!r}")
    for key in ("name", "kind"):
        if key not in d:
            raise ModelError(f"{src}: missing key {key!r}")
        if not isinstance(d[key], str) or not d[key]:
            raise ModelError(f"{src}: key {key!r} must be a non-empty string, got {d[key]!r}")
    kind = d["kind"]
    if kind not in KINDS:
        raise ModelError(f"{src}: key 'kind' is {kind!r}; one of {', '.join(KINDS)}")
    extra = sorted(set(d) - _COMMON_KEYS - _KIND_KEYS[kind])
    if extra:
        raise ModelError(f"{src}: unknown key {extra[0]!r} for a {kind} model (known: "
                         f"{', '.join(sorted(_COMMON_KEYS | _KIND_KEYS[kind]))})")
    desc = d.get("description", "")
    if not isinstance(desc, str):
        raise ModelError(f"{src}: key 'description' must be a string")
    inputs, outputs = _names(d, "inputs", src), _names(d, "outputs", src)
    iu = _input_units(d, src, inputs)
    start = _table(d, "start", src)
    if kind == "transfer_function":
        if len(inputs) != 1 or len(outputs) != 1:
            raise ModelError(f"{src}: a transfer function has one input and one output, got "
                             f"inputs {inputs} and outputs {outputs}")
        coefs = {}
        for key in ("num", "den"):
            v = d.get(key)
            if not isinstance(v, list) or not v:
                raise ModelError(f"{src}: key {key!r} must be a non-empty list of parameter "
                                 f"names and numbers, got {v!r}")
            coefs[key] = []
            for j, e in enumerate(v, 1):
                c, names = parse_entry(e, f"{src}: key {key!r}, entry {j}")
                if names and (c != 1.0 or len(names) != 1):
                    raise ModelError(f"{src}: key {key!r}, entry {j}: a coefficient is a "
                                     f"parameter name or a number, got {e!r}")
                coefs[key].append(names[0] if names else c)
        delay = fixed_delay = None
        if "delay" in d:
            delay = _delay_entry(d["delay"], f"{src}: key 'delay'")
            if not isinstance(delay, str):
                fixed_delay, delay = delay, f"tau_{inputs[0]}"
        names = [c for c in coefs["num"] + coefs["den"] if isinstance(c, str)]
        if delay in names:
            raise ModelError(f"{src}: key 'delay': {delay!r} is also a coefficient")
        try:
            m = models.transfer_function_model(
                d["name"], coefs["num"], coefs["den"], input=inputs[0], output=outputs[0],
                delay=delay, input_unit=iu.get(inputs[0], "rad"),
                nominal={delay: fixed_delay} if fixed_delay is not None else None)
        except ModelError as exc:
            raise ModelError(f"{src}: {exc}") from None
        m = _finish(m, d, src, m.param_names, [delay] if fixed_delay is not None else ())
    else:
        states = _names(d, "states", src)
        params = list(start)
        for k in params:
            if not k.isidentifier():
                raise ModelError(f"{src}: [start] {k!r} is not a valid parameter name")
        delays, extra_params = {}, []
        dl = _table(d, "delays", src)
        for inp, v in dl.items():
            if inp not in inputs:
                raise ModelError(f"{src}: [delays] {inp!r} is not an input ({', '.join(inputs)})")
            e = _delay_entry(v, f"{src}: [delays] {inp}")
            if isinstance(e, str):
                if e not in start:
                    raise ModelError(f"{src}: [delays] {inp}: unknown name {e!r}; declare it "
                                     "with its starting value in [start]")
                delays[inp] = e
            else:
                name = f"tau_{inp}"
                if name in start:
                    raise ModelError(f"{src}: [delays] {inp}: a fixed delay is named {name}, "
                                     "which [start] already uses")
                delays[inp] = name
                extra_params.append(models.Parameter(name, e, free=False, unit="s"))
        n, m_in, n_out = len(states), len(inputs), len(outputs)
        mats = tuple(_matrix(d, k, src, shape, set(start))
                     for k, shape in (("A", (n, n)), ("B", (n, m_in)), ("C", (n_out, n)),
                                      ("D", (n_out, m_in))))
        used = {n for M in mats for row in M for _, names in row for n in names}
        unused = [k for k in params if k not in used and k not in delays.values()]
        if unused:
            raise ModelError(f"{src}: [start] {unused[0]}: declared but used in no matrix "
                             "(A, B, C, D) or delay, so no data can determine it; remove it "
                             "or correct the misspelt entry")
        plist = [models.Parameter(k, 0.0, bounds=(0.0, 5.0) if k in delays.values() else
                                  (-math.inf, math.inf), unit="s" if k in delays.values()
                                  else "") for k in params] + extra_params
        try:
            m = models.LinearModel(d["name"], states, inputs, outputs, plist,
                                   _MatrixBuild(mats), delays=delays, input_units=iu,
                                   description=desc or "State-space model from a file.")
        except ModelError as exc:
            raise ModelError(f"{src}: {exc}") from None
        m = _finish(m, d, src, m.param_names)
    return _tag(m, d)


def model_from_toml(text, *, source="<toml>"):
    """Build a model from the text of a ``MODEL.toml`` file.

    Parameters
    ----------
    text : str
        TOML text (format in the module docstring).
    source : str
        Name of the file, for error messages.

    Returns
    -------
    sidlib.models.LinearModel

    Raises
    ------
    ModelError
        For TOML syntax errors and every inconsistency of the definition.
    """
    try:
        d = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ModelError(f"{source}: TOML syntax error: {exc}") from None
    return _from_dict(d, source)


def model_source_path(spec):
    """The file a model spec reads, as :func:`load_model` reads it.

    Parameters
    ----------
    spec : str or path-like
        As for :func:`load_model`.

    Returns
    -------
    pathlib.Path or None
        The ``.toml`` file, the ``file.py`` of ``file.py:factory``, or None
        for a rig model's name (or a spec that names no file).

    Examples
    --------
    >>> model_source_path("models/m.py:build").as_posix(), model_source_path("pitch")
    ('models/m.py', None)
    """
    s = os.fspath(spec) if isinstance(spec, os.PathLike) else str(spec)
    if s in models.RIG_MODELS:
        return None
    if s.endswith(".toml"):
        return pathlib.Path(s)
    if ".py:" in s:
        return pathlib.Path(s.rpartition(":")[0])
    return None


def _load_factory(spec):
    path_s, sep, func = str(spec).rpartition(":")
    if not sep or not path_s.endswith(".py") or not func.isidentifier():
        raise ModelError(f"{spec}: a factory is given as path/to/file.py:function")
    path = pathlib.Path(path_s)
    if not path.is_file():
        raise ModelError(f"{path}: no such file")
    try:
        mod_spec = importlib.util.spec_from_file_location(f"sidlib_user_model_{path.stem}", path)
        module = importlib.util.module_from_spec(mod_spec)
        mod_spec.loader.exec_module(module)
    except Exception as exc:  # noqa: BLE001 - the user's own code: report it, no traceback
        raise ModelError(f"{path}: error while loading: {_one_line(exc)}") from None
    factory = getattr(module, func, None)
    if not callable(factory):
        raise ModelError(f"{path}: no function {func!r}")
    try:
        model = factory()
    except Exception as exc:  # noqa: BLE001 - the user's own code: report it, no traceback
        raise ModelError(f"{path}:{func}: {_one_line(exc)}") from None
    if not all(hasattr(model, a) for a in ("param_names", "inputs", "outputs", "simulate")):
        raise ModelError(f"{path}:{func} returned {type(model).__name__}, not a LinearModel "
                         "or NonlinearModel")
    return _tag(model, {"factory": f"{path.resolve()}:{func}"})


def _one_line(exc):
    msg = str(exc).strip().splitlines()
    return f"{type(exc).__name__}: {msg[0]}" if msg else type(exc).__name__


def load_model(spec, *, airspeed_mps=None):
    """A model from a rig name, a ``MODEL.toml`` file or ``file.py:factory``.

    Parameters
    ----------
    spec : str or path-like
        ``"pitch"``, ``"yaw"``, ``"roll"`` (or another name of
        :data:`sidlib.models.RIG_MODELS`), a path ending in ``.toml``, or
        ``path/to/file.py:function``.
    airspeed_mps : float, m/s, optional
        Airspeed of a rig model's output equation (required by those that
        have one: pitch, yaw, heave_pitch).

    Returns
    -------
    sidlib.models.LinearModel or NonlinearModel

    Raises
    ------
    ModelError
        For an unknown name, an unreadable or inconsistent file, a rig model
        without its airspeed, an airspeed for a model that uses none
        (:func:`uses_airspeed`), or an error in the user's factory.
    """
    s = os.fspath(spec) if isinstance(spec, os.PathLike) else spec
    if not isinstance(s, str):
        raise ModelError(f"model spec must be a name or a path, got {spec!r}")
    if airspeed_mps is not None and not uses_airspeed(s):
        raise ModelError(f"model {s} uses no airspeed: airspeed_mps (--airspeed) "
                         f"{airspeed_mps!r} is not used; leave it out")
    if s in models.RIG_MODELS:
        return _rig(s, airspeed_mps)
    if s.endswith(".toml"):
        path = pathlib.Path(s)
        try:
            raw = path.read_bytes()
        except FileNotFoundError:
            raise ModelError(f"{path}: no such file") from None
        except OSError as exc:
            raise ModelError(f"{path}: cannot read: {exc.strerror}") from None
        try:
            text = raw.decode("utf-8")
        except UnicodeDecodeError:
            raise ModelError(f"{path}: not UTF-8 text") from None
        return model_from_toml(text, source=str(path))
    if ".py:" in s:
        return _load_factory(s)
    raise ModelError(f"unknown model {s!r}: give a rig model ({', '.join(sorted(models.RIG_MODELS))}"
                     "), a MODEL.toml file or path/to/file.py:function")


def uses_airspeed(spec):
    """Whether a model spec takes the run's airspeed (``airspeed_mps``).

    Only the rig models with an output equation in the airspeed do (those
    whose builder in :data:`sidlib.models.RIG_MODELS` takes ``airspeed_mps``:
    pitch, yaw, heave_pitch); a TOML model or a factory states its own
    constants.

    Parameters
    ----------
    spec : str or path-like
        As for :func:`load_model`.

    Returns
    -------
    bool

    Examples
    --------
    >>> uses_airspeed("pitch"), uses_airspeed("roll"), uses_airspeed("my.toml")
    (True, False, False)
    """
    s = os.fspath(spec) if isinstance(spec, os.PathLike) else spec
    return isinstance(s, str) and s in models.RIG_MODELS and _rig_takes_airspeed(s)


@functools.lru_cache(maxsize=None)
def _rig_takes_airspeed(name):
    # inspect.signature is ~15 us, on every sid.estimate of a rig model (issue 12)
    return "airspeed_mps" in inspect.signature(models.RIG_MODELS[name]).parameters


def _rig(name, airspeed_mps):
    if name == "roll":
        return models.rig_model(name)
    if airspeed_mps is None:
        raise ModelError(f"model {name} needs the airspeed (airspeed_mps)")
    return models.rig_model(name, airspeed_mps=airspeed_mps)   # it checks finite, positive


@functools.lru_cache(maxsize=None)
def _rig_param_names_cached(name):
    return tuple(_rig(name, 1.0).param_names)


def _rig_param_names(name):
    """Parameter names of a rig model (they do not depend on the airspeed), built once."""
    return list(_rig_param_names_cached(name))


def _rig_airspeed(model):
    b = getattr(model, "build", None)
    if isinstance(b, functools.partial):
        return b.keywords.get("airspeed_mps")
    return None


def model_definition(model_or_spec, *, airspeed_mps=None):
    """A JSON-able description of a model, enough to rebuild it.

    Parameters
    ----------
    model_or_spec : LinearModel, NonlinearModel, str, path-like or dict
        A model built by this module or a rig model; or a spec as for
        :func:`load_model`; or a definition (returned checked, as a copy).
    airspeed_mps : float, m/s, optional
        Airspeed for a rig model given by name.

    Returns
    -------
    dict
        The TOML content with ``[start]`` set to the model's current values
        (a file model); ``{"rig": name, "airspeed_mps": v, "values": {...}}``
        (a rig model); ``{"factory": "path:function", "values": {...}}`` (a
        factory).

    Raises
    ------
    ModelError
        For a model that came from none of these (a hand-built object).
    """
    if isinstance(model_or_spec, dict):
        build_model(model_or_spec)
        return copy.deepcopy(model_or_spec)
    if isinstance(model_or_spec, (str, os.PathLike)):
        s = os.fspath(model_or_spec)
        if s in models.RIG_MODELS:
            return model_definition(_rig(s, airspeed_mps))
        if ".py:" in s and not s.endswith(".toml"):
            path_s, _, func = s.rpartition(":")
            _load_factory(s)
            return {"factory": f"{pathlib.Path(path_s).resolve()}:{func}"}
        model_or_spec = load_model(s)
    m = model_or_spec
    b = getattr(m, "build", None)
    raw = m.values() if isinstance(m, models.LinearModel) else getattr(m, "params", {})
    values = {k: float(v) for k, v in dict(raw).items()}
    if isinstance(b, _Defined):
        d = copy.deepcopy(b.definition)
        if "factory" in d:
            d["values"] = values
        else:
            numeric = _numeric_delays(d)
            d["start"] = {k: v for k, v in values.items() if k not in numeric}
        return d
    name = getattr(m, "name", None)
    if isinstance(m, models.LinearModel) and name in models.RIG_MODELS:
        v = _rig_airspeed(m)
        if _rig_param_names(name) == m.param_names:
            d = {"rig": name}
            if v is not None:
                d["airspeed_mps"] = float(v)
            d["values"] = values
            return d
    raise ModelError(f"model {name!r} was not built from a rig name, a TOML file or a "
                     "factory; it has no definition to save")


def build_model(definition):
    """Rebuild a model from :func:`model_definition`'s dict.

    Parameters
    ----------
    definition : dict
        ``{"rig": ...}``, ``{"factory": ...}`` or the content of a TOML model
        file (``{"name": ..., "kind": ...}``).

    Returns
    -------
    sidlib.models.LinearModel or NonlinearModel

    Raises
    ------
    ModelError
        For a definition that is not one of those, or is inconsistent.
    """
    if not isinstance(definition, dict):
        raise ModelError(f"a model definition is a dict, got {type(definition).__name__}")
    d = copy.deepcopy(definition)
    values = d.pop("values", None)
    if values is not None and not isinstance(values, dict):
        raise ModelError("model definition: 'values' must be a mapping name -> value")
    if "rig" in d:
        m = _rig(d["rig"], d.get("airspeed_mps"))
    elif "factory" in d:
        m = _load_factory(d["factory"])
    else:
        return _from_dict(d, "model definition")
    if values:
        if isinstance(m, models.LinearModel):
            m = m.with_values(values)
        else:
            m = m.with_values(**values)
    return m
