"""Campaigns: declarative parameter sweeps, resumable, into one Parquet table.

A *sweep file* (TOML) says what to run; :func:`run_campaign` runs it on a
local process pool or a Dask cluster and writes one tidy table.

Sweep file
----------
``[campaign]``
    ``name``; ``stages``, an ordered subset of ``simulate``, ``compat``,
    ``estimate``, ``validate`` (or ``notebook = "book/04_estimation.ipynb"``
    instead: see below); ``seeds``, a count *n* (seeds ``0 .. n-1``) or a
    list of seeds.
``[fixed]``
    Keys held at one value for every run.
``[sweep]``
    Lists of values, run as a grid (the product of all lists); or
    ``mode = "random"`` with ``n`` samples, ``seed`` (default 0) and for each
    key a range ``[lo, hi]`` (uniform) or a list of strings (picked
    uniformly).
``[records]``
    ``glob = "data/hawk/pitch_*.csv"`` or ``manifest = "records.csv"`` (a
    CSV with a ``path`` column; any other column is a per-record key)
    replaces ``simulate``: each record is one more sweep dimension, the
    ``record`` key.  Relative paths (records, ``model`` files) are relative
    to the sweep file's folder.  Its stages use no seed: ``seeds`` other
    than one is refused.

``model`` (the estimate stage) is a rig model's name, a ``MODEL.toml`` path
or ``"file.py:factory"``, as for :func:`sidlib.estimation.estimate`; each
is loaded once when the spec is (a bad file is a spec error) and sent to
the workers as its definition.  Without one a run takes the rig model of its
axis (the simulated ``axis``, a record sidecar's ``axis``); a record that
declares no rig axis is refused.

Keys are the keyword arguments of the stage functions, read from their
signatures (so a new keyword works without editing a list):
:func:`sidlib.rig.simulate_maneuver` (``axis``, ``shape``,
``pulse_width_s``, ``amplitude_deg``, ``duration_s`` ...),
:func:`sidlib.compat.estimate_compatibility` (``kinematics``, ``gyros``
...), :func:`sidlib.estimation.estimate` (``model``, ``method``,
``band_hz``, ``df_hz`` ...), plus :data:`ALIASES` and :data:`EXTRA_KEYS`.
A key several stages accept (``tol``, ``max_iter``) goes to each of them;
a dotted key (``compat.tol = 1e-8``) goes to that stage only.

Each run's seed is passed to ``simulate_maneuver`` unchanged, so runs with
the same seed at different sweep points see the same noise realisation
(common random numbers: differences between sweep points are not masked
by noise); a validation maneuver uses a seed derived from it with
:func:`numpy.random.default_rng`.

Output folder
-------------
``DIR/spec.json`` (the spec and its canonical hash: a different spec on a
used folder is refused), ``DIR/runs/<run_id>.parquet`` (each run, written
atomically when it finishes), ``DIR/results.parquet`` (and
``validation.parquet`` with the ``validate`` stage; ``.csv`` copies on
request) assembled from the run files in the spec's run order.  Running the
same spec on the same folder again resumes: finished runs (and runs that
failed, whose error is recorded) are not run again; a record whose file (CSV or
sidecar) changed since its run is run again.  Delete a run's file to run it
again.  Ctrl-C stops the runs under way (:class:`CampaignInterrupted`);
the runs saved are kept.

``std_error`` is the standard error the stage's command prints: for
``estimate`` the Cramér-Rao bound, for ``compat`` the result's
``std_errors`` (by its ``covariance``, the coloured-residual bound by
default: its plain Cramér-Rao bounds were 5-40x below the scatter).
``std_error_corrected`` is its bound corrected for coloured residuals (NaN
where the stage gives none).  ``warnings`` holds sidlib's warnings of the
run (``Category: first line``, joined by `` | ``; null when none): a record
not at rest, a fit that explains little, a gyro left uncorrected ... are the
same in a sweep as from the command line.

Notebook sweeps
---------------
With ``notebook = PATH`` in ``[campaign]`` each parameter set runs that
notebook with papermill (its ``parameters`` cell defines the allowed keys)
into ``DIR/notebooks/<run_id>.ipynb``, with ``output_dir`` set to
``DIR/notebooks/<run_id>/``.  Values the notebook passes to :func:`record`
become rows of the same table.
"""

from __future__ import annotations

import concurrent.futures as cf
import contextlib
import dataclasses
import glob as globmod
import hashlib
import inspect
import itertools
import json
import logging
import math
import os
import pathlib
import signal
import time
import tomllib
import traceback
import warnings

import numpy as np
import pandas as pd
import pyarrow as pa
import pyarrow.parquet as pq

from . import compat as compat_stage
from . import estimation, inputs, modelfile, models, rig, transforms, validation
from ._threads import one_blas_thread_for_good
from .exceptions import SidlibError

_EXC_MODULE = SidlibError.__module__          # where sidlib's warning categories live
from .io import read_maneuver, read_metadata
from .montecarlo import RESULT_COLUMNS, monte_carlo_summary

__all__ = [
    "ALIASES",
    "EXTRA_KEYS",
    "RECORD_ENV",
    "STAGES",
    "CampaignError",
    "CampaignInterrupted",
    "CampaignResult",
    "CampaignSpec",
    "load_spec",
    "monte_carlo_summary",
    "record",
    "run_campaign",
]

#: The pipeline stages a campaign can run, in their order.
STAGES = ("simulate", "compat", "estimate", "validate")

#: Short names of stage keywords: key -> (stage, keyword).
ALIASES = {
    "turbulence": ("simulate", "turbulence_intensity"),
}

#: Keys that are no function's keyword, handled by the stage itself:
#: ``f_max_hz`` (Hz) the upper band edge with the default lower edge 2/T;
#: ``validation_shape`` the input shape of the validation maneuver.
EXTRA_KEYS = {
    "f_max_hz": "estimate",
    "validation_shape": "validate",
}

#: The stages that use a run's seed (a [records] campaign runs none of them).
_SEEDED_STAGES = ("simulate", "validate")

#: Environment variable naming the JSON file :func:`record` writes to.
RECORD_ENV = "SIDLIB_CAMPAIGN_RECORD"

# Keywords a campaign sets itself, or that take Python objects, not TOML values.
_NOT_KEYS = {"seed", "name", "imu", "servo", "truth", "start", "reference", "compat",
             "maneuver", "maneuver_or_data", "free"}

# The result columns of a run and their types: the same whether it succeeded or failed.
_RESULT_TYPES = {"parameter": pa.string(), "stage": pa.string(), "estimate": pa.float64(),
                 "std_error": pa.float64(), "std_error_corrected": pa.float64(),
                 "truth": pa.float64(), "converged": pa.bool_(), "error": pa.string(),
                 "warnings": pa.string(), "wall_s": pa.float64()}
_RESULT_COLUMNS = list(_RESULT_TYPES)
assert set(_RESULT_COLUMNS) | {"run_id", "seed"} == set(RESULT_COLUMNS)   # one list of them


class CampaignError(SidlibError, ValueError):
    """A sweep file or campaign folder that cannot be run (names the key at fault)."""


class CampaignInterrupted(KeyboardInterrupt):
    """Ctrl-C stopped a campaign: the runs saved so far are kept, and running the same
    campaign on the folder again resumes.

    Attributes
    ----------
    saved, total : int
        Runs whose file is in the folder, and runs of the campaign.
    out_dir : pathlib.Path
        The campaign folder.
    """

    def __init__(self, saved, total, out_dir):
        super().__init__(f"interrupted: {saved} of {total} runs saved in {out_dir}; running "
                         "the same campaign on it again resumes")
        self.saved, self.total, self.out_dir = saved, total, out_dir


# -- the stage functions and their keywords --------------------------------------

def _stage_functions():
    return {"simulate": rig.simulate_maneuver, "compat": compat_stage.estimate_compatibility,
            "estimate": estimation.estimate, "validate": validation.validate}


def _stage_keywords(stage, func):
    keys = {}
    for name, p in inspect.signature(func).parameters.items():
        if p.kind in (p.VAR_KEYWORD, p.VAR_POSITIONAL) or name in _NOT_KEYS:
            continue
        if stage == "validate":  # validate(result, maneuver, *, compat=None)
            continue
        keys[name] = p.default
    return keys


def _keyword_table(stages):
    """Map key -> list of (stage, keyword, default) for the stages asked for."""
    funcs = _stage_functions()
    table = {}
    for stage in stages:
        if stage not in funcs:
            continue
        for kw, default in _stage_keywords(stage, funcs[stage]).items():
            table.setdefault(kw, []).append((stage, kw, default))
    for key, (stage, kw) in ALIASES.items():
        if stage in stages:
            table[key] = [(stage, kw, inspect.Parameter.empty)]
    for key, stage in EXTRA_KEYS.items():
        if stage in stages:
            table[key] = [(stage, key, None)]
    return table


# -- value checks ------------------------------------------------------------------

def _is_number(v):
    return isinstance(v, (int, float)) and not isinstance(v, bool)


def _check_choice(key, value, choices):
    if value not in choices:
        raise CampaignError(f"{key}: {value!r} is not one of {', '.join(map(str, choices))}")


def _check_shape(key, value):
    try:
        inputs.multistep_duration_s(value, 1.0)
    except (SidlibError, ValueError, TypeError) as exc:
        raise CampaignError(f"{key}: {value!r} is not an input shape ({exc})") from None


def _check_model(key, value):
    # only its type here: the model itself is loaded once by _load_models
    if not isinstance(value, str) or not value:
        raise CampaignError(f"{key}: expected a rig model name, a MODEL.toml path or "
                            f"'file.py:factory', got {value!r}")


def _check_value(key, kw, default, value):
    """Refuse a value of the wrong type or out of range, naming ``key``."""
    if isinstance(value, dict):
        raise CampaignError(f"{key}: expected a value, got a table")
    if isinstance(default, bool):
        if not isinstance(value, bool):
            raise CampaignError(f"{key}: expected true or false, got {value!r}")
    elif _is_number(default) and not _is_number(value):
        raise CampaignError(f"{key}: expected a number, got {value!r}")
    elif isinstance(default, str) and not isinstance(value, str):
        raise CampaignError(f"{key}: expected a string, got {value!r}")
    if _is_number(value) and not math.isfinite(value):
        raise CampaignError(f"{key}: must be finite, got {value!r}")
    if kw.endswith(("_s", "_hz")) and kw != "start_s":
        vals = value if isinstance(value, list) else [value]
        if not all(_is_number(v) and v > 0 for v in vals):
            raise CampaignError(f"{key}: must be positive, got {value!r}")
    if kw in ("turbulence_intensity",) and not (_is_number(value) and value >= 0):
        raise CampaignError(f"{key}: must be a number >= 0, got {value!r}")
    if kw in ("max_iter",) and not (isinstance(value, int) and value > 0):
        raise CampaignError(f"{key}: must be a positive integer, got {value!r}")
    if kw == "band_hz" and not (isinstance(value, list) and len(value) == 2
                                and value[0] < value[1]):
        raise CampaignError(f"{key}: expected [f0, f1] with f0 < f1, got {value!r}")
    if kw == "axis":
        _check_choice(key, value, list(rig.RIG_AXES))
    elif kw == "method":
        _check_choice(key, value, sorted(estimation.METHODS))
    elif kw in ("shape", "validation_shape"):
        _check_shape(key, value)
    elif kw == "model":
        _check_model(key, value)
    elif kw == "kinematics":
        _check_choice(key, value, ["linear", "nonlinear"])
    elif kw == "gyros":
        gy = value if isinstance(value, list) else [value]
        if not gy or not all(g in ("p", "q", "r") for g in gy):
            raise CampaignError(f"{key}: expected gyros among p, q, r, got {value!r}")


def _check_notebook_value(key, info, value):
    kind = (info.get("inferred_type_name") or "None").lower()
    ok = {"int": lambda v: isinstance(v, int) and not isinstance(v, bool),
          "float": _is_number, "bool": lambda v: isinstance(v, bool),
          "str": lambda v: isinstance(v, str)}.get(kind, lambda v: True)
    if not ok(value):
        raise CampaignError(f"{key}: expected {kind}, got {value!r}")


# -- the spec -----------------------------------------------------------------------

@dataclasses.dataclass
class CampaignSpec:
    """A parsed and checked sweep file.

    Attributes
    ----------
    name : str
        Campaign name.
    stages : tuple of str
        Stages run in order (``("notebook",)`` for a notebook sweep).
    seeds : list of int
        Seeds of the runs.
    runs : list of dict
        Every run's keys (fixed, swept, ``record``) without the seed, in run
        order; each is run once per seed.
    keys : list of str
        Names of the fixed and swept keys (the table's key columns).
    raw : dict
        The parsed TOML, whose canonical hash identifies the campaign.
    notebook : str or None
        Notebook of a notebook sweep (absolute path).
    base_dir : pathlib.Path
        Folder relative paths are resolved against.
    models : dict
        Each ``model`` value of the runs, loaded when the spec was: the
        value as written -> a rig model's name or the model's definition
        (:func:`sidlib.modelfile.model_definition`, plain data a worker
        process rebuilds the model from).
    digests : dict
        Each record's path (as in :attr:`runs`) -> the sha256 of its CSV and
        sidecar, part of its runs' ids (:meth:`run_table`).
    """

    name: str
    stages: tuple
    seeds: list
    runs: list
    keys: list
    raw: dict
    notebook: str | None = None
    base_dir: pathlib.Path = dataclasses.field(default_factory=pathlib.Path.cwd)
    models: dict = dataclasses.field(default_factory=dict)
    digests: dict = dataclasses.field(default_factory=dict)

    @property
    def hash(self):
        """Canonical hash (sha256 hex) of the sweep file's content and its model files'.

        A model given as a file (TOML, factory) enters by its loaded definition:
        an edited model file is another campaign, not a resumed one (its runs so
        far were fitted with the old model).  With rig models only, the sweep
        file's content alone.
        """
        files = {k: v for k, v in self.models.items() if not isinstance(v, str)}
        return _hash({"spec": self.raw, "models": files} if files else self.raw)

    def run_table(self):
        """Every run to do, in order: list of (run_id, seed, keys).

        A record's run id holds the record's content (:attr:`digests`): a
        record edited since its run is run again on resume, not read back
        with the old record's results."""
        return [(_run_id(keys, seed, self.digests.get(keys.get("record"))), seed, keys)
                for keys in self.runs for seed in self.seeds]


def _canonical(obj):
    return json.dumps(obj, sort_keys=True, separators=(",", ":"), default=str)


def _hash(obj):
    return hashlib.sha256(_canonical(obj).encode()).hexdigest()


def _run_id(keys, seed, digest=None):
    ident = {"keys": keys, "seed": int(seed)}
    if digest is not None:
        ident["record_sha256"] = digest
    return _hash(ident)[:16]


def _record_digest(path):
    """sha256 hex of a record's CSV and its JSON sidecar (the bytes a run reads)."""
    h = hashlib.sha256()
    for p in (path, path.with_suffix(".json")):
        h.update(p.name.encode())
        if p.is_file():
            with open(p, "rb") as f:
                for chunk in iter(lambda: f.read(1 << 20), b""):
                    h.update(chunk)
    return h.hexdigest()


def _flatten(table, where):
    """``{"compat": {"tol": 1}}`` -> ``{"compat.tol": 1}`` (dotted keys)."""
    out = {}
    for k, v in table.items():
        if isinstance(v, dict) and k in STAGES:
            for k2, v2 in v.items():
                out[f"{k}.{k2}"] = v2
        else:
            out[k] = v
    return out


def _resolve_key(key, table, where):
    """Targets of ``key``: list of (stage, keyword, default); refuse unknown keys."""
    stage, _, kw = key.rpartition(".")
    cands = table.get(kw, [])
    if stage:
        cands = [c for c in cands if c[0] == stage]
    if not cands:
        raise CampaignError(f"{where}.{key}: unknown key (not a keyword of the stages "
                            f"{', '.join(sorted({c[0] for v in table.values() for c in v}))})")
    return cands


def _seeds(value):
    if isinstance(value, bool) or value is None:
        raise CampaignError(f"campaign.seeds: expected a count or a list of ints, got {value!r}")
    if isinstance(value, int):
        if value < 1:
            raise CampaignError(f"campaign.seeds: must be at least 1, got {value}")
        return list(range(value))
    if isinstance(value, list) and value and all(
            isinstance(s, int) and not isinstance(s, bool) and s >= 0 for s in value):
        if len(set(value)) != len(value):
            raise CampaignError("campaign.seeds: repeated seeds")
        return list(value)
    raise CampaignError(f"campaign.seeds: expected a count or a list of ints >= 0, got {value!r}")


def _sweep_points(sweep):
    """The sweep's parameter sets (list of dict) and its key names."""
    sweep = dict(sweep)
    mode = sweep.pop("mode", "grid")
    if mode not in ("grid", "random"):
        raise CampaignError(f"sweep.mode: {mode!r} is not 'grid' or 'random'")
    if mode == "grid":
        for k in ("n", "seed"):
            if k in sweep:
                raise CampaignError(f"sweep.{k}: only with mode = \"random\"")
        sweep = _flatten(sweep, "sweep")
        for k, v in sweep.items():
            if not isinstance(v, list) or not v:
                raise CampaignError(f"sweep.{k}: expected a non-empty list of values")
        names = list(sweep)
        return [dict(zip(names, combo)) for combo in itertools.product(*sweep.values())], names
    n = sweep.pop("n", None)
    if not (isinstance(n, int) and not isinstance(n, bool) and n >= 1):
        raise CampaignError(f"sweep.n: random mode needs a sample count n >= 1, got {n!r}")
    seed = sweep.pop("seed", 0)
    if not (isinstance(seed, int) and seed >= 0):
        raise CampaignError(f"sweep.seed: expected an int >= 0, got {seed!r}")
    sweep = _flatten(sweep, "sweep")
    if not sweep:
        raise CampaignError("sweep: random mode with no key to sample")
    rng = np.random.default_rng(seed)
    cols = {}
    for k, v in sweep.items():
        if isinstance(v, list) and v and all(isinstance(x, str) for x in v):
            cols[k] = [v[i] for i in rng.integers(0, len(v), n)]
        elif (isinstance(v, list) and len(v) == 2 and all(_is_number(x) for x in v)
              and v[0] < v[1]):
            cols[k] = [float(x) for x in rng.uniform(v[0], v[1], n)]
        else:
            raise CampaignError(f"sweep.{k}: random mode needs a range [lo, hi] with lo < hi "
                                f"or a list of strings, got {v!r}")
    names = list(sweep)
    return [{k: cols[k][i] for k in names} for i in range(n)], names


def _records(spec, base):
    rec = spec.get("records")
    if rec is None:
        return None, []
    unknown = set(rec) - {"glob", "manifest"}
    if unknown:
        raise CampaignError(f"records.{sorted(unknown)[0]}: unknown key (glob or manifest)")
    if ("glob" in rec) == ("manifest" in rec):
        raise CampaignError("records: give one of glob or manifest")
    if "glob" in rec:
        pattern = rec["glob"]
        if not isinstance(pattern, str):
            raise CampaignError(f"records.glob: expected a string, got {pattern!r}")
        full = pattern if os.path.isabs(pattern) else str(base / pattern)
        paths = sorted(globmod.glob(full))
        if not paths:
            where = ("" if os.path.isabs(pattern) else
                     f" (a relative pattern is relative to the sweep file's folder, {base})")
            raise CampaignError(f"records.glob: {pattern!r} matches no file{where}")
        return [{"record": _rel(p, base)} for p in paths], []
    man = rec["manifest"]
    mpath = pathlib.Path(man) if os.path.isabs(man) else base / man
    if not mpath.is_file():
        raise CampaignError(f"records.manifest: {man!r} is not a file")
    df = pd.read_csv(mpath)
    if "path" not in df.columns:
        raise CampaignError(f"records.manifest: {man!r} has no 'path' column")
    extra = [c for c in df.columns if c != "path"]
    out = []
    for row in df.itertuples(index=False):
        d = row._asdict()
        p = pathlib.Path(d.pop("path"))
        p = p if p.is_absolute() else mpath.parent / p
        if not p.is_file():
            raise CampaignError(f"records.manifest: {p} does not exist")
        out.append({"record": _rel(p, base), **{k: _plain(v) for k, v in d.items()}})
    return out, extra


def _rel(path, base):
    try:
        return str(pathlib.Path(path).resolve().relative_to(pathlib.Path(base).resolve()))
    except ValueError:
        return str(pathlib.Path(path).resolve())


def _plain(v):
    return v.item() if isinstance(v, np.generic) else v


def load_spec(path_or_dict, *, base_dir=None):
    """Read and check a sweep file, before anything runs.

    Parameters
    ----------
    path_or_dict : str, path-like or dict
        A TOML sweep file, or its content already parsed.
    base_dir : str or path-like, optional
        Folder relative paths (records, notebook) are resolved against;
        default the sweep file's folder (the working directory for a dict).

    Returns
    -------
    CampaignSpec

    Raises
    ------
    CampaignError
        An unknown key, an empty sweep, a bad value or a missing stage
        prerequisite, naming the key.

    Examples
    --------
    >>> spec = load_spec({"campaign": {"name": "pw", "stages": ["simulate"], "seeds": 2},
    ...                   "fixed": {"axis": "pitch", "shape": "3-2-1-1"},
    ...                   "sweep": {"pulse_width_s": [0.2, 0.3]}})
    >>> len(spec.run_table()), spec.keys
    (4, ['axis', 'shape', 'pulse_width_s'])
    >>> load_spec({"campaign": {"name": "x", "stages": ["simulate"]},
    ...            "fixed": {"axis": "pitch", "shape": "3-2-1-1", "pulse_wdth_s": 0.3}})
    Traceback (most recent call last):
    ...
    sidlib.campaign.CampaignError: fixed.pulse_wdth_s: unknown key (not a keyword of the stages simulate)
    """
    if isinstance(path_or_dict, dict):
        raw = path_or_dict
        base = pathlib.Path(base_dir or pathlib.Path.cwd())
    else:
        path = pathlib.Path(path_or_dict)
        try:
            raw = tomllib.loads(path.read_text())
        except tomllib.TOMLDecodeError as exc:
            raise CampaignError(f"{path}: not a TOML file ({exc})") from None
        base = pathlib.Path(base_dir) if base_dir else path.resolve().parent
    raw = json.loads(json.dumps(raw, default=str))  # plain JSON types, the file's order
    unknown = set(raw) - {"campaign", "fixed", "sweep", "records"}
    if unknown:
        raise CampaignError(f"{sorted(unknown)[0]}: unknown table (campaign, fixed, sweep, "
                            "records)")
    camp = raw.get("campaign")
    if not isinstance(camp, dict):
        raise CampaignError("campaign: the [campaign] table is missing")
    bad = set(camp) - {"name", "stages", "seeds", "notebook"}
    if bad:
        raise CampaignError(f"campaign.{sorted(bad)[0]}: unknown key")
    name = camp.get("name")
    if not isinstance(name, str) or not name:
        raise CampaignError("campaign.name: expected a non-empty string")
    seeds = _seeds(camp.get("seeds", 1))
    records, record_keys = _records(raw, base)
    fixed = raw.get("fixed", {})
    if not isinstance(fixed, dict):
        raise CampaignError("fixed: expected a table")
    fixed = _flatten(fixed, "fixed")
    if "sweep" in raw:
        if not isinstance(raw["sweep"], dict) or not raw["sweep"]:
            raise CampaignError("sweep: empty sweep (give a list of values per key, or leave "
                                "out [sweep])")
        points, swept = _sweep_points(raw["sweep"])
    else:
        points, swept = [{}], []
    both = set(fixed) & set(swept)
    if both:
        raise CampaignError(f"sweep.{sorted(both)[0]}: also in [fixed]")

    notebook = camp.get("notebook")
    if notebook is not None:
        if "stages" in camp:
            raise CampaignError("campaign.notebook: give stages or notebook, not both")
        nb = pathlib.Path(notebook)
        nb = nb if nb.is_absolute() else base / nb
        if not nb.is_file():
            raise CampaignError(f"campaign.notebook: {notebook!r} is not a file")
        stages = ("notebook",)
        _check_notebook_keys(nb, fixed, points, records)
        notebook = str(nb.resolve())
    else:
        stages = _check_stages(camp.get("stages"), records)
        _check_stage_keys(stages, fixed, points, records, record_keys)
    if records is not None and len(seeds) > 1 and not set(stages) & set(_SEEDED_STAGES):
        raise CampaignError(f"campaign.seeds: {len(seeds)} seeds, but a [records] "
                            f"campaign's stages ({', '.join(stages)}) use no seed: each record "
                            "would run that many times with the same result; leave seeds out")

    keys = list(fixed) + [k for k in swept if k not in fixed] + record_keys
    runs = []
    for rec in (records or [None]):
        for p in points:
            run = dict(fixed)
            run.update(p)
            if rec is not None:
                run.update(rec)
            runs.append(run)
    if records is not None:
        keys = ["record"] + keys
    loaded = {} if notebook else _load_models(stages, runs, fixed, record_keys, base)
    digests = {r["record"]: _record_digest(pathlib.Path(base) / r["record"])
               for r in records or []}
    return CampaignSpec(name=name, stages=stages, seeds=seeds, runs=runs, keys=keys, raw=raw,
                        notebook=notebook, base_dir=base, models=loaded, digests=digests)


def _check_stages(stages, records):
    if not isinstance(stages, list) or not stages:
        raise CampaignError("campaign.stages: expected a non-empty list of "
                            f"{', '.join(STAGES)} (or campaign.notebook)")
    for s in stages:
        if s not in STAGES:
            raise CampaignError(f"campaign.stages: unknown stage {s!r} ({', '.join(STAGES)})")
    if len(set(stages)) != len(stages) or list(stages) != sorted(stages, key=STAGES.index):
        raise CampaignError(f"campaign.stages: must be in the order {', '.join(STAGES)}, "
                            "each once")
    if records is not None and "simulate" in stages:
        raise CampaignError("campaign.stages: [records] replaces 'simulate'; drop one")
    if records is None and "simulate" not in stages:
        raise CampaignError(f"campaign.stages: {stages[0]!r} needs a record: add 'simulate' "
                            "or a [records] table")
    if "validate" in stages and "estimate" not in stages:
        raise CampaignError("campaign.stages: 'validate' needs 'estimate' before it")
    if "validate" in stages and records is not None:
        raise CampaignError("campaign.stages: 'validate' on [records] is not supported yet "
                            "(it simulates the validation maneuver)")
    return tuple(stages)


def _check_stage_keys(stages, fixed, points, records, record_keys):
    table = _keyword_table(stages)
    values = {k: [v] for k, v in fixed.items()}
    for p in points:
        for k, v in p.items():
            values.setdefault(k, []).append(v)
    for rec in records or []:
        for k in record_keys:
            values.setdefault(k, []).append(rec[k])
    for key, vals in values.items():
        where = "fixed" if key in fixed else ("sweep" if key not in record_keys else "records")
        for stage, kw, default in _resolve_key(key, table, where):
            for v in vals:
                _check_value(f"{where}.{key}", kw, default, v)
    if "simulate" in stages:
        for req in ("axis", "shape"):
            if req not in values:
                raise CampaignError(f"fixed.{req}: the simulate stage needs {req!r} "
                                    "(in [fixed] or [sweep])")
    if "validate" in stages and "validation_shape" not in values:
        raise CampaignError("fixed.validation_shape: the validate stage needs the shape of "
                            "the validation maneuver")
    if "f_max_hz" in values and "band_hz" in values:
        raise CampaignError("fixed.f_max_hz: give band_hz or f_max_hz, not both")


def _model_key(run):
    """The key of a run that names its model (``model`` or ``estimate.model``), or None."""
    return next((k for k in ("estimate.model", "model") if k in run), None)


def _model_at(value, base):
    """A model spec with its file (``.toml``, a factory's ``file.py``) taken relative to ``base``."""
    src = modelfile.model_source_path(value)
    if src is None or src.is_absolute():
        return value
    full = str(pathlib.Path(base) / src)
    return full if value.endswith(".toml") else f"{full}:{value.rpartition(':')[2]}"


def _sidecar(path):
    """A record's sidecar as a dict; None when it cannot be read (the run then reports the
    record's own error)."""
    try:
        return read_metadata(path)
    except (SidlibError, OSError):
        return None


def _load_models(stages, runs, fixed, record_keys, base):
    """Load each model the runs name once, and make sure every estimate run has one.

    Returns the value as written -> a rig model's name or the model's definition.  A
    run without a model takes the rig model of its record's axis (a simulated run's
    ``axis``, a record sidecar's ``axis``), as the estimate stage always did; a record
    that declares no rig axis (a generic record) needs ``model``."""
    if "estimate" not in stages:
        return {}
    loaded = {}
    for run in runs:
        key = _model_key(run)
        if key is None:
            meta = _sidecar(pathlib.Path(base) / run["record"]) if "record" in run else None
            if meta is not None and meta.get("axis") not in models.RIG_MODELS:
                why = ("its sidecar declares no axis" if meta.get("axis") is None
                       else f"no rig model is named after its axis {meta['axis']!r}")
                raise CampaignError(
                    f"fixed.model: the estimate stage needs a model for {run['record']} ({why}):"
                    " give model = a MODEL.toml path, 'file.py:factory' or one of "
                    f"{', '.join(sorted(models.RIG_MODELS))} in [fixed]")
            continue
        where = ("fixed" if key in fixed else "records" if key in record_keys else "sweep")
        value = run[key]
        if value not in loaded:
            if value in models.RIG_MODELS:
                loaded[value] = value
            else:
                try:
                    loaded[value] = modelfile.model_definition(_model_at(value, base))
                except SidlibError as exc:
                    raise CampaignError(f"{where}.{key}: {str(exc).splitlines()[0]}") from None
        if "airspeed_mps" in run and not modelfile.uses_airspeed(loaded[value]):
            raise CampaignError(f"{where}.{key}: model {value} uses no airspeed: "
                                f"airspeed_mps = {run['airspeed_mps']!r} would not be used; "
                                "leave it out")
    return loaded


def _check_notebook_keys(nb, fixed, points, records):
    # papermill is a heavy optional import: only notebook sweeps need it
    import papermill

    params = papermill.inspect_notebook(str(nb))
    if not params:
        raise CampaignError(f"campaign.notebook: {nb.name} has no cell tagged 'parameters'")
    if records is not None:
        raise CampaignError("records: notebook sweeps take their records from the notebook's "
                            "own parameters")
    for where, table in [("fixed", fixed)] + [("sweep", p) for p in points]:
        for key, value in table.items():
            if key in ("seed", "output_dir"):
                raise CampaignError(f"{where}.{key}: set by the campaign itself")
            if key not in params:
                raise CampaignError(f"{where}.{key}: unknown key (not a parameter of "
                                    f"{nb.name}: {', '.join(params)})")
            _check_notebook_value(f"{where}.{key}", params[key], value)


# -- one run ------------------------------------------------------------------------

def _stage_kwargs(stage, keys, stages):
    table = _keyword_table(stages)
    out = {}
    # a dotted key (compat.tol) overrides the same key without a stage (tol)
    for key, value in sorted(keys.items(), key=lambda kv: "." in kv[0]):
        if key == "record":
            continue
        for st, kw, _ in _resolve_key(key, table, "fixed"):
            if st == stage:
                out[kw] = tuple(value) if kw == "band_hz" else value
    return out


def _result_rows(res, stage, converged):
    if stage == "compat":
        # std_error is what `sidlib compat` reports (its `covariance`, the coloured-residual
        # bound by default); std_error_corrected the coloured bound whatever `covariance`
        # says, as for an estimate.  Its plain Cramér-Rao bound, 5-40x below the scatter,
        # is not in the table (24x on a user's records: z-scores of RMS 30 against 1.3-1.5)
        by = res.std_errors_by_method
        colored = by["colored"] if by is not None and "colored" in by else None
        est, se, sec = res.params, res.std_errors, colored
    else:
        est, se, sec = res.params, res.std_errors, res.std_errors_corrected
    truth = pd.Series(res.reference.get("truth", {}), dtype=float)
    sec = pd.Series(np.nan, index=est.index) if sec is None else sec
    return [{"parameter": str(p), "stage": stage, "estimate": float(est[p]),
             "std_error": float(se.get(p, np.nan)),
             "std_error_corrected": float(sec.get(p, np.nan)),
             "truth": float(truth.get(p, np.nan)), "converged": bool(converged)}
            for p in est.index]


def _default_gyros(maneuver):
    # the axis' own gyro: the scale factor of an axis the maneuver barely moves
    # is not determined by it
    axis = rig.RIG_AXES.get(getattr(maneuver, "axis", None))
    return [axis["rate"]] if axis and axis["rate"] in maneuver.columns else None


def _run_model(name, maneuver, loaded):
    """The model of an estimate run: its rig name, or rebuilt from the definition loaded
    with the spec; without one the rig model of the maneuver's axis (checked at load)."""
    if name is None:
        return maneuver.axis
    got = (loaded or {}).get(name, name)
    return modelfile.build_model(got) if isinstance(got, dict) else got


def _run_stages(keys, seed, stages, base_dir, models=None):
    """Run the stages of one run; return (result rows, validation rows).

    ``models``: :attr:`CampaignSpec.models`."""
    rows, vrows = [], []
    if "simulate" in stages:
        kw = _stage_kwargs("simulate", keys, stages)
        maneuver = rig.simulate_maneuver(kw.pop("axis"), kw.pop("shape"), seed=int(seed), **kw)
    else:
        p = pathlib.Path(keys["record"])
        maneuver = read_maneuver(p if p.is_absolute() else pathlib.Path(base_dir) / p)
    compat = None
    if "compat" in stages:
        kw = _stage_kwargs("compat", keys, stages)
        kw.setdefault("gyros", _default_gyros(maneuver))
        compat = compat_stage.estimate_compatibility(maneuver, **kw)
        rows += _result_rows(compat, "compat", compat.converged)
    if "estimate" in stages:
        kw = _stage_kwargs("estimate", keys, stages)
        model = _run_model(kw.pop("model", None), maneuver, models)
        f_max = kw.pop("f_max_hz", None)
        if f_max is not None:
            kw["band_hz"] = transforms.default_band(maneuver.duration_s, float(f_max),
                                                    df_hz=kw.get("df_hz", 0.02))
        res = estimation.estimate(maneuver, model, compat=compat, **kw)
        rows += _result_rows(res, "estimate", res.converged)
        if "validate" in stages:
            vseed = int(np.random.default_rng([int(seed), 1]).integers(2**31))
            skw = _stage_kwargs("simulate", keys, stages)
            skw.pop("shape")
            vman = rig.simulate_maneuver(skw.pop("axis"), keys["validation_shape"],
                                         seed=vseed, **skw)
            metrics = validation.validate(res, vman, compat=compat).metrics
            for out, m in metrics.iterrows():
                vrows.append({"output": str(out), **{c: float(m[c]) for c in metrics.columns}})
    return rows, vrows


def _run_notebook(run_id, keys, seed, notebook, out_dir):
    # papermill is a heavy optional import: only notebook sweeps need it
    import papermill

    nb_dir = pathlib.Path(out_dir) / "notebooks"
    art = nb_dir / run_id
    art.mkdir(parents=True, exist_ok=True)
    rec_path = art / "record.json"
    if rec_path.exists():
        rec_path.unlink()  # a half-done earlier attempt: start again
    old = os.environ.get(RECORD_ENV)
    os.environ[RECORD_ENV] = str(rec_path)
    try:
        papermill.execute_notebook(
            notebook, str(nb_dir / f"{run_id}.ipynb"),
            parameters={**keys, "seed": int(seed), "output_dir": str(art)},
            progress_bar=False, cwd=str(pathlib.Path(notebook).parent))
    finally:
        if old is None:
            os.environ.pop(RECORD_ENV, None)
        else:
            os.environ[RECORD_ENV] = old
    recorded = json.loads(rec_path.read_text()) if rec_path.exists() else {}
    rows = []
    for name, v in recorded.items():
        rows.append({"parameter": name, "stage": "notebook", "estimate": v.get("value"),
                     "std_error": v.get("std_error"), "std_error_corrected": np.nan,
                     "truth": v.get("truth"), "converged": v.get("converged", True)})
    return rows, []


def _execute(run_id, seed, keys, stages, base_dir, notebook, out_dir, models=None):
    """One run, in a worker: every exception becomes a recorded error.

    ``models``: :attr:`CampaignSpec.models` (plain data: it travels to a worker)."""
    t0 = time.perf_counter()
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        try:
            if notebook:
                rows, vrows = _run_notebook(run_id, keys, seed, notebook, out_dir)
            else:
                rows, vrows = _run_stages(keys, seed, stages, base_dir, models)
            error = None
        except Exception as exc:  # noqa: BLE001 - a failed run is recorded, the rest go on
            rows, vrows = [], []
            msg = str(exc).splitlines()[0] if str(exc) else ""
            error = f"{type(exc).__name__}: {msg}"
            if not isinstance(exc, SidlibError):
                error += " | " + traceback.format_exc(limit=-1).strip().splitlines()[-2].strip()
    # sidlib's own warnings (a record not at rest, a fit that explains little ...): what the
    # commands print, kept with the run's rows instead of lost in the worker
    said = list(dict.fromkeys(f"{w.category.__name__}: {str(w.message).splitlines()[0]}"
                              for w in caught if w.category.__module__ == _EXC_MODULE))
    warned = " | ".join(said) if said else None
    wall = time.perf_counter() - t0
    if not rows:
        rows = [{"parameter": None, "stage": None, "estimate": np.nan, "std_error": np.nan,
                 "std_error_corrected": np.nan, "truth": np.nan, "converged": False}]
    for r in rows:
        r["error"] = error
        r["warnings"] = warned
        r["wall_s"] = wall
    for r in vrows:
        r["wall_s"] = wall
    return run_id, rows, vrows


# -- the folder ---------------------------------------------------------------------

def _table_value(v):
    return json.dumps(v) if isinstance(v, (list, dict)) else v


def _run_table(run_id, seed, keys, spec, rows, columns, types=None):
    """One run's rows as an Arrow table: run id, seed, the spec's keys, then ``columns``.

    Built column by column from the rows' Python values (a pandas frame per
    run cost 4-6x more than the numbers in it, issue 12); the keys' types
    are inferred, ``types`` fixes those of the given columns."""
    n = len(rows)
    data = {"run_id": pa.array([run_id] * n, pa.string()),
            "seed": pa.array([int(seed)] * n, pa.int64())}
    for k in spec.keys:
        data[k] = pa.array([_table_value(keys.get(k))] * n)
    types = types or {}
    for c in columns:
        data[c] = pa.array([r.get(c) for r in rows], types.get(c))
    return pa.table(data)


def _write_atomic(table, path, *, small=False):
    """Write an Arrow table (or a DataFrame) to ``path`` as Parquet, atomically.

    ``small``: a run file of a few rows, written without compression,
    statistics or dictionaries (each is a fixed cost per file, and nothing
    reads a run file column by column)."""
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    if isinstance(table, pd.DataFrame):
        table.to_parquet(tmp, engine="pyarrow", index=False)
    elif small:
        pq.write_table(table, tmp, compression="none", write_statistics=False,
                       use_dictionary=False)
    else:
        pq.write_table(table, tmp)
    os.replace(tmp, path)


def _prepare_dir(out_dir, spec):
    out = pathlib.Path(out_dir)
    sj = out / "spec.json"
    if sj.exists():
        try:
            old = json.loads(sj.read_text())
        except ValueError:
            raise CampaignError(f"{sj}: not a campaign's spec.json") from None
        if old.get("hash") != spec.hash:
            raise CampaignError(f"{out}: used by a different campaign "
                                f"({old.get('name')!r}, spec hash {str(old.get('hash'))[:12]}); "
                                "choose another --out folder")
    elif out.exists() and any(out.iterdir()):
        raise CampaignError(f"{out}: not empty and not a campaign folder (no spec.json); "
                            "refusing to write into it")
    (out / "runs").mkdir(parents=True, exist_ok=True)
    if not sj.exists():
        tmp = out / ".spec.json.tmp"
        tmp.write_text(json.dumps({"name": spec.name, "hash": spec.hash, "spec": spec.raw},
                                  indent=2) + "\n")
        os.replace(tmp, sj)
    return out


@dataclasses.dataclass
class CampaignResult:
    """What a campaign produced.

    Attributes
    ----------
    results : pandas.DataFrame
        The tidy table (``results.parquet``): one row per run and parameter.
    validation : pandas.DataFrame
        Validation metrics (``validation.parquet``), one row per run and output.
    finished, failed, skipped : int
        Runs completed now, runs that raised now (error recorded), runs found
        done in the folder and not run again.
    out_dir : pathlib.Path
        The campaign folder.
    wall_s : float, s
        Wall time of this call.
    keys : list of str
        The spec's key columns (:attr:`CampaignSpec.keys`).
    """

    results: pd.DataFrame
    validation: pd.DataFrame
    finished: int
    failed: int
    skipped: int
    out_dir: pathlib.Path
    wall_s: float
    keys: list = dataclasses.field(default_factory=list)

    def failures(self):
        """The failed runs of the table, this call's and earlier ones, in run order.

        Returns
        -------
        pandas.DataFrame
            One row per failed run: ``run_id``, ``seed``, the keys, ``error``.
        """
        t = self.results
        if "error" not in t:
            return t.iloc[:0]
        bad = t[t["error"].notna()].drop_duplicates("run_id")
        return bad[["run_id", "seed", *[k for k in self.keys if k in bad], "error"]]

    @property
    def all_failed(self):
        """Whether every run of the table failed (nothing to analyse)."""
        t = self.results
        return bool(len(t)) and len(self.failures()) == t["run_id"].nunique()

    def summary_line(self):
        """One line: counts, where the table is, and the first failed run with its error."""
        line = (f"{self.finished} finished, {self.failed} failed, {self.skipped} skipped "
                f"(done before) in {self.wall_s:.1f} s -> {self.out_dir / 'results.parquet'}")
        bad = self.failures()
        t = self.results
        warned = t[t["warnings"].notna()] if "warnings" in t else t.iloc[:0]
        if not (len(bad) or len(warned)):
            return line
        n = t["run_id"].nunique()
        varying = [k for k in self.keys if t[k].astype(str).nunique() > 1]
        if len(warned):
            first = warned.iloc[0]
            line += (f"; {warned['run_id'].nunique()} of {n} runs warned (the table's "
                     f"'warnings'), the first ({_run_label(first, varying)}): "
                     f"{first['warnings'].split(' | ')[0]}")
        if len(bad):
            first = bad.iloc[0]
            line += (f"; {'all ' if self.all_failed else ''}{len(bad)} of {n} runs failed, "
                     f"the first ({_run_label(first, varying)}): {first['error']}")
        return line


def _run_label(row, varying):
    """A run named for a person: its record, else its seed and the keys that vary."""
    if "record" in row:
        return f"record {row['record']}"
    return ", ".join([f"seed {row['seed']}"] + [f"{k} = {row[k]}" for k in varying])


@dataclasses.dataclass
class _Progress:
    bar: object = None
    done: int = 0
    failed: int = 0

    def update(self, failed):
        self.done += 1
        self.failed += bool(failed)
        if self.bar is not None:
            self.bar.set_postfix_str(f"done {self.done - self.failed}, failed {self.failed}",
                                     refresh=False)
            self.bar.update(1)


def _init_worker():
    """A pool worker's initializer: Ctrl-C ignored, one BLAS thread.

    Ctrl-C reaches the whole process group, and it is the parent's to handle
    (it ends the workers); a worker would print a traceback of its own.  The
    pool runs a run per core: threaded BLAS in each worker on top of that
    cost 2.3-2.8 times the CPU of a run (:mod:`sidlib._threads`)."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    one_blas_thread_for_good()


def _quiet_logs():
    """No log record below CRITICAL in this process from now on (run on a Dask worker as its
    campaign is stopped: its scheduler goes first, and the worker would log the lost
    heartbeat with a traceback of its own)."""
    logging.disable(logging.ERROR)


def _executor(workers, dask):
    """A concurrent.futures executor (a process pool or a Dask client's) and a closer.

    ``close(abort=True)`` also stops the runs under way (after Ctrl-C)."""
    if dask is None:
        ex = cf.ProcessPoolExecutor(max_workers=workers, initializer=_init_worker)

        def close_pool(abort=False):
            if abort:
                # a pool has no public way to stop its running tasks before Python 3.14
                # (terminate_workers): end its processes; their runs are redone on resume
                for proc in list((getattr(ex, "_processes", None) or {}).values()):
                    proc.terminate()
            ex.shutdown(wait=True, cancel_futures=True)
        return ex, close_pool
    # dask is a heavy optional dependency: imported only for a Dask campaign
    from distributed import Client, LocalCluster

    if dask == "local":
        # its worker processes start with Ctrl-C ignored (inherited), as a pool's: it is
        # ours to handle, and each of them would print a traceback of its own
        old = signal.signal(signal.SIGINT, signal.SIG_IGN)
        try:
            cluster = LocalCluster(n_workers=workers, threads_per_worker=1, processes=True,
                                   dashboard_address=None)
        finally:
            signal.signal(signal.SIGINT, old)
        client = Client(cluster)
    else:
        cluster = None
        client = Client(dask)

    # the Client's executor implements concurrent.futures.Executor: one code path
    ex = client.get_executor(pure=False)

    def close(abort=False):
        if not abort:
            client.close()
            if cluster is not None:
                cluster.close()
            return
        # Ctrl-C: the cluster cancels the runs in flight, and Dask and tornado log each
        # cancelled future and lost heartbeat (tracebacks included, from loggers whose
        # levels dask's config sets one by one): noise after the one line we print
        previous = logging.root.manager.disable
        logging.disable(logging.ERROR)
        try:
            if cluster is not None:        # our own workers: a remote cluster's logs are theirs
                with contextlib.suppress(Exception):
                    client.run(_quiet_logs, wait=True)
            client.close()
            if cluster is not None:
                cluster.close()
        finally:
            logging.disable(previous)
    return ex, close


def run_campaign(spec_or_path, out_dir, *, workers=None, dask=None, progress=True, csv=False):
    """Run a campaign into a folder, resuming what an earlier call left.

    Parameters
    ----------
    spec_or_path : CampaignSpec, dict, str or path-like
        The sweep (see the module docstring).
    out_dir : str or path-like
        Campaign folder; created, or resumed when it holds this campaign.
    workers : int, optional
        Worker processes (default ``os.cpu_count()``); with ``dask="local"``
        the LocalCluster's workers.
    dask : {"local"} or str, optional
        ``"local"``: a :class:`dask.distributed.LocalCluster`; an address such
        as ``"tcp://host:8786"``: the scheduler there (its workers need
        sidlib, and for a records campaign the record files).  Default: a
        local process pool.
    progress : bool
        Show a progress bar (tqdm, on stderr when it is a terminal).
    csv : bool
        Also write ``results.csv`` (and ``validation.csv``).

    Returns
    -------
    CampaignResult

    Raises
    ------
    CampaignError
        A bad spec, or a folder used by another campaign, before anything runs.
    """
    t0 = time.perf_counter()
    spec = spec_or_path if isinstance(spec_or_path, CampaignSpec) else load_spec(spec_or_path)
    if workers is not None and (not isinstance(workers, int) or workers < 1):
        raise CampaignError(f"workers: expected a positive integer, got {workers!r}")
    workers = workers or os.cpu_count() or 1
    out = _prepare_dir(out_dir, spec)
    runs_dir = out / "runs"
    todo_all = spec.run_table()
    done_ids = {p.stem for p in runs_dir.glob("*.parquet") if not p.name.endswith(
        ".validation.parquet")}
    todo = [r for r in todo_all if r[0] not in done_ids]
    skipped = len(todo_all) - len(todo)
    prog = _Progress()
    fresh, vfresh = {}, {}              # this call's runs, kept: not read back from their files
    if todo:
        if progress:
            # tqdm is a heavy optional import: only for the progress bar
            from tqdm.auto import tqdm

            prog.bar = tqdm(total=len(todo_all), initial=skipped, unit="run",
                            desc=spec.name, disable=None, smoothing=0.1)
        ex, close = _executor(workers, dask)
        interrupted = False
        try:
            futs = [ex.submit(_execute, rid, seed, keys, spec.stages, str(spec.base_dir),
                              spec.notebook, str(out), spec.models)
                    for rid, seed, keys in todo]
            index = {rid: (seed, keys) for rid, seed, keys in todo}
            for fut in cf.as_completed(futs):
                rid, rows, vrows = fut.result()
                seed, keys = index[rid]
                if vrows:
                    vtab = _run_table(rid, seed, keys, spec, vrows, list(vrows[0]))
                    _write_atomic(vtab, runs_dir / f"{rid}.validation.parquet", small=True)
                    vfresh[rid] = vtab
                # the run file is written last: it is what marks the run done
                tab = _run_table(rid, seed, keys, spec, rows, _RESULT_COLUMNS, _RESULT_TYPES)
                _write_atomic(tab, runs_dir / f"{rid}.parquet", small=True)
                fresh[rid] = tab
                prog.update(rows[0]["error"] is not None)
        except KeyboardInterrupt:
            interrupted = True
            raise CampaignInterrupted(skipped + len(fresh), len(todo_all), out) from None
        finally:
            if prog.bar is not None:
                prog.bar.close()
            close(abort=interrupted)
    results, validation = _assemble(out, todo_all, fresh, vfresh)
    _write_atomic(results, out / "results.parquet")
    if len(validation):
        _write_atomic(validation, out / "validation.parquet")
    results, validation = _to_pandas(results), _to_pandas(validation)
    if csv:
        results.to_csv(out / "results.csv", index=False)
        if len(validation):
            validation.to_csv(out / "validation.csv", index=False)
    return CampaignResult(results=results, validation=validation,
                          finished=prog.done - prog.failed, failed=prog.failed,
                          skipped=skipped, out_dir=out, wall_s=time.perf_counter() - t0,
                          keys=list(spec.keys))


def _read_run(path):
    # files of earlier versions carry pandas' schema metadata: not part of the table
    return pq.read_table(path).replace_schema_metadata(None)


def _concat(tables):
    """The runs' tables in order as one table; a DataFrame when their columns do not unify."""
    if not tables:
        return pa.table({})
    try:
        # a column null in some runs (a failed run, a key a record lacks) or integer in
        # some and float in others takes the wider type, as pandas.concat gave
        return pa.concat_tables(tables, promote_options="permissive")
    except (pa.ArrowInvalid, pa.ArrowTypeError, pa.ArrowNotImplementedError):
        # a key with values of different kinds (text in one run, a number in
        # another): an object column, as before
        return pd.concat([t.to_pandas() for t in tables], ignore_index=True)


def _to_pandas(table):
    return table if isinstance(table, pd.DataFrame) else table.to_pandas()


def _assemble(out, run_table, fresh, vfresh):
    """Results and validation tables of every finished run, in the spec's run order.

    Runs of this call come from ``fresh``/``vfresh`` (run id -> Arrow table);
    the others are read from their run files."""
    def gather(kept, suffix):
        tables = []
        for rid, _, _ in run_table:
            t = kept.get(rid)
            if t is None:
                p = out / "runs" / f"{rid}{suffix}"
                t = _read_run(p) if p.exists() else None
            if t is not None:
                tables.append(t)
        return tables

    tables = gather(fresh, ".parquet")
    vtables = gather(vfresh, ".validation.parquet")
    return _concat(tables), _concat(vtables)


# -- values recorded by a notebook ---------------------------------------------------

def record(name, value, *, std_error=None, truth=None, converged=True):
    """Record a value of a notebook run for a notebook campaign.

    In a campaign's notebook run, the environment variable :data:`RECORD_ENV`
    names a JSON file and the value is added to it, to become a row of the
    campaign's table (``parameter = name``, ``estimate = value`` ...).  In
    any other run (the variable unset) it does nothing.

    Parameters
    ----------
    name : str
        Name of the value (the table's ``parameter``), e.g. ``"m_w"``.
    value : float
        The value, in its own units (say them in ``name`` or the notebook).
    std_error : float, optional
        Its standard error, same units.
    truth : float, optional
        Its true value, when known (simulated data).
    converged : bool
        Whether the fit that produced it converged.

    Returns
    -------
    float
        ``value``, so that ``x = record("x", f())`` reads naturally.

    Examples
    --------
    >>> record("m_w", -1.79, std_error=0.08)   # outside a campaign: no effect
    -1.79
    """
    if not isinstance(name, str) or not name:
        raise CampaignError(f"record: name must be a non-empty string, got {name!r}")
    path = os.environ.get(RECORD_ENV)
    if not path:
        return value
    path = pathlib.Path(path)
    data = json.loads(path.read_text()) if path.exists() else {}

    def num(x):
        return None if x is None else float(x)
    data[name] = {"value": num(value), "std_error": num(std_error), "truth": num(truth),
                  "converged": bool(converged)}
    tmp = path.with_name(f".{path.name}.tmp")
    tmp.write_text(json.dumps(data, indent=1))
    os.replace(tmp, path)
    return value

