"""Issue 12: the array paths that keep pandas out of ``sidlib estimate`` give what pandas gave.

``Maneuver`` holds its columns as arrays and builds ``.data`` on first access;
results hold arrays and build their Series/DataFrames on first read; the
command line's JSON and table come from the arrays.  These tests check that
every lazily built object has the values and types the eager code built, that
the array-path JSON and table equal the pandas-path ones, and (a behaviour
test, in a fresh interpreter) that an estimate through the command line
leaves pandas (and scipy: the servo's and the fit's discretisation are numpy's,
:func:`sidlib.models.discretise`) unimported.
"""

import dataclasses
import json
import pathlib
import pickle
import subprocess
import sys
import warnings

import numpy as np
import pandas as pd
import pytest

import sidlib as sid
from sidlib._lazy import isinstance_of, lazy_module
from sidlib.actuator import PAPER_SERVO, surface_deflection
from sidlib.io import _parse_clean, _read_header  # noqa: PLC2701
from sidlib.results import EstimationResult, FitResult, deferred_frame, deferred_series

ROOT = pathlib.Path(__file__).resolve().parents[1]
PITCH = ROOT / "data" / "hawk" / "pitch_3211.csv"


def _fresh(code):
    """Run ``code`` in a fresh interpreter of this tree; its last stdout line, parsed as JSON."""
    env = {"PYTHONPATH": str(ROOT), "MPLBACKEND": "Agg", "OPENBLAS_NUM_THREADS": "1"}
    out = subprocess.run([sys.executable, "-c", code], env=env, cwd=ROOT, check=True,
                         capture_output=True, text=True, timeout=120)
    return json.loads(out.stdout.strip().splitlines()[-1])


@pytest.mark.parametrize("extra", [[], ["--json", "OUT"]])
def test_a_command_line_estimate_leaves_pandas_and_scipy_unimported(tmp_path, extra):
    extra = [str(tmp_path / "r.json") if a == "OUT" else a for a in extra]
    argv = ["estimate", str(PITCH), "--model", "pitch", *extra]
    code = ("import contextlib, io, json, sys, sidlib.cli\n"
            "with contextlib.redirect_stdout(io.StringIO()) as out:\n"
            f"    status = sidlib.cli.main({argv!r})\n"
            "print(json.dumps([status, sorted(m for m in ('pandas', 'matplotlib', 'control', "
            "'pyarrow', 'scipy', 'scipy.linalg', 'numpy.ma') if m in sys.modules), "
            "out.getvalue()]))")
    status, loaded, printed = _fresh(code)
    assert status == 0
    assert loaded == []
    assert "m_eta" in printed and "converged: True" in printed
    if extra:                                  # the JSON written from the arrays is complete
        d = json.loads((tmp_path / "r.json").read_text())
        assert set(d["params"]) == {"V_T", "m_w", "m_q", "m_eta", "tau_eta"}
        assert d["fit"] and d["noise"] and d["reference"]["truth"]


def test_the_check_can_fail_when_scipy_linalg_is_imported():
    # the servo's exponential is numpy's; a defective matrix still reaches scipy's expm
    code = ("import json, sys, sidlib as sid\n"
            "sid.models.discretise([[-1.0, 0.0], [0.0, -2.0]], [[1.0], [1.0]], 0.1)\n"
            "first = 'scipy.linalg' in sys.modules\n"
            "sid.models.discretise([[0.0, 1.0], [0.0, 0.0]], [[0.0], [1.0]], 0.1)\n"
            "print(json.dumps([first, 'scipy.linalg' in sys.modules]))")
    assert _fresh(code) == [False, True]


def test_the_check_can_fail_when_pandas_is_imported():
    # the same probe reports pandas after a step that needs it
    code = ("import json, sys, sidlib as sid\n"
            f"m = sid.read_maneuver({str(PITCH)!r}); m.data\n"
            "print(json.dumps('pandas' in sys.modules))")
    assert _fresh(code) is True


# -- Maneuver on arrays ----------------------------------------------------------------------

def test_a_read_maneuvers_frame_is_the_one_the_eager_reader_built():
    m = sid.read_maneuver(PITCH)
    assert m._frame is None                    # nothing built by reading
    raw = pd.read_csv(PITCH)
    units = m.units
    k = {c: (np.pi / 180 if units[c] in ("deg", "deg/s") else 1.0) for c in raw.columns}
    expected = pd.DataFrame({c: raw[c].to_numpy() * k[c] for c in raw.columns if c != "t"},
                            index=pd.Index(raw["t"].to_numpy() * k["t"], name="t"))
    pd.testing.assert_frame_equal(m.data, expected, check_exact=True)
    assert m.data is m.data                    # built once
    for c in m.columns:
        assert np.array_equal(m[c], m.data[c].to_numpy())
        assert not m[c].flags.writeable        # as pandas' copy-on-write views were
    assert m.columns == tuple(m.data.columns)
    assert np.array_equal(m.t, m.data.index.to_numpy())


def test_a_maneuver_on_arrays_behaves_like_one_on_a_frame():
    m = sid.read_maneuver(PITCH)
    f = sid.Maneuver(m.data.copy(), dict(m.meta), name=m.name, path=m.path)
    assert f.columns == m.columns and repr(f) == repr(m)
    assert f.duration_s == m.duration_s and f.data_units == m.data_units
    assert np.array_equal(f["q"], m["q"]) and np.array_equal(f.t, m.t)
    with pytest.raises(KeyError):
        m["nope"]
    fresh = sid.read_maneuver(PITCH)             # its frame not built: copies share the arrays
    c = fresh.copy(truth={})
    assert c["q"] is fresh["q"] and c.meta["truth"] == {} and fresh.meta["truth"]
    md = m.data.copy()
    md["q"] = 0.0
    r = dataclasses.replace(m, data=md)        # still a dataclass field
    assert np.all(r["q"] == 0.0) and np.any(m["q"] != 0.0)
    p = pickle.loads(pickle.dumps(m))
    assert p.columns == m.columns and np.array_equal(p["theta"], m["theta"])


def test_an_edit_of_the_frame_is_what_the_maneuver_holds():
    # once .data is built it is the maneuver: what estimation reads (m[col], m.t) follows it
    m = sid.read_maneuver(PITCH)
    q = m["q"].copy()
    m.data["q"] = 2 * m.data["q"]
    m.data.loc[m.data.index[0], "theta"] = 0.5
    assert np.array_equal(m["q"], 2 * q) and m["theta"][0] == 0.5
    m.data["extra"] = 1.0
    assert "extra" in m.columns and np.array_equal(m.t, m.data.index.to_numpy())
    assert np.array_equal(m.copy()["q"], 2 * q)


def test_from_arrays_copies_the_callers_arrays():
    t = np.arange(0, 2, 0.01)
    q = np.sin(t)
    m = sid.Maneuver.from_arrays(t, {"eta_cmd": 0 * t, "q": q, "theta": q}, axis="pitch",
                                 airspeed_mps=30.0)
    q[:] = 0.0
    assert q.flags.writeable and np.any(m["q"] != 0.0)
    with pytest.raises(sid.ManeuverError, match="q: has 3 samples"):
        sid.Maneuver.from_arrays(t, {"q": [1.0, 2.0, 3.0]}, axis="pitch")


@pytest.mark.parametrize("body, why", [
    ("0.0,1\n0.01,\"2\"\n", "a quoted cell"),
    ("0.0,1\n   \n0.01,2\n", "a blank line"),
    ("0.0,1\n0.01,nan\n", "NaN"),
    ("0.0,1\n0.01,1_0\n", "an underscore"),
    ("", "no rows"),
])
def test_the_fast_reader_leaves_what_it_does_not_take_cleanly_to_the_strict_one(tmp_path, body,
                                                                                 why):
    f = tmp_path / "x.csv"
    f.write_text("t,q\n" + body)
    with warnings.catch_warnings():
        warnings.simplefilter("error")          # and says nothing itself
        assert _parse_clean(f, _read_header(f)) is None, why


def test_deflections_as_arrays_are_the_frames_columns():
    m = sid.read_maneuver(PITCH)
    frame = surface_deflection(m, PAPER_SERVO)
    arrays = surface_deflection(m, PAPER_SERVO, as_frame=False)
    assert list(arrays) == list(frame.columns)
    for k, v in arrays.items():
        assert np.array_equal(v, frame[k].to_numpy())


# -- results on arrays ---------------------------------------------------------------------

def _pair(rng, n, *, corrected, refs):
    names = [f"p{i}" for i in range(n)]
    names[-1] = "a_much_longer_parameter_name"
    a = rng.standard_normal((n, n))
    cov = a @ a.T * 1e-3
    est = rng.standard_normal(n) * 10.0 ** rng.integers(-3, 3, n)
    kw = dict(units={names[0]: "1/s", names[1]: "rad/s² per deg"}, method="demo",
              band_hz=(0.1, 3.0), converged=True, iterations=4, cost=1.5)
    cc = cov * 1.7 if corrected else None
    reference = {}
    if refs:
        reference = {"truth": {n_: 1.0 for n_ in names[:-1]}, "empirical": {names[0]: -2.0}}
    lazy = FitResult.from_arrays(est, cov, names, cov_corrected=cc, reference=reference, **kw)
    eager = FitResult.from_covariance(pd.Series(est, index=names), cov, cov_corrected=cc,
                                      reference={k: pd.Series(v, dtype=float)
                                                 for k, v in reference.items()}, **kw)
    return lazy, eager


@pytest.mark.parametrize("corrected, refs", [(False, False), (True, True), (True, False)])
def test_fields_built_from_arrays_equal_the_eager_ones(corrected, refs):
    lazy, eager = _pair(np.random.default_rng(4), 4, corrected=corrected, refs=refs)
    assert lazy.to_dict() == eager.to_dict()            # the array path of the JSON
    assert lazy.correlated(0.5) == eager.correlated(0.5)
    for f in ("params", "std_errors", "cov", "std_errors_corrected", "cov_corrected"):
        a, b = getattr(lazy, f), getattr(eager, f)
        if b is None:
            assert a is None
        elif isinstance(b, pd.DataFrame):
            pd.testing.assert_frame_equal(a, b, check_exact=True)
        else:
            pd.testing.assert_series_equal(a, b, check_exact=True)
        assert getattr(lazy, f) is a                    # built once
    assert lazy.reference.keys() == eager.reference.keys()
    for k in lazy.reference:
        pd.testing.assert_series_equal(lazy.reference[k], eager.reference[k], check_names=False)
    pd.testing.assert_frame_equal(lazy.corr, eager.corr, check_exact=True)
    pd.testing.assert_frame_equal(lazy.summary(), eager.summary(), check_exact=True)
    assert lazy.to_dict() == eager.to_dict()            # the built path of the same JSON


@pytest.mark.parametrize("fmt", ["{:.4f}", "{:.6g}", "{:+.2e}"])
def test_the_table_from_arrays_is_pandas_to_string(fmt):
    rng = np.random.default_rng(7)
    for n, corrected, refs in [(1, False, False), (3, True, True), (6, True, False),
                               (5, False, True)]:
        lazy, eager = _pair(rng, max(n, 2), corrected=corrected, refs=refs)
        text = lazy._summary_text_from_arrays(fmt.format)
        assert text is not None
        with pd.option_context("display.width", 200, "display.max_columns", 20):
            assert text == eager.summary().to_string(float_format=fmt.format)
        assert lazy.summary_text(fmt.format) == eager.summary_text(fmt.format) == text


def test_an_estimates_json_and_table_are_the_same_before_and_after_building():
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        r = sid.estimate(sid.read_maneuver(PITCH), "pitch")
    assert isinstance(r, EstimationResult)
    before, table = r.to_dict(), r.summary_text()
    assert all(type(r.__dict__[f]).__name__ == "_Later" for f in ("params", "cov", "noise"))
    for f in ("params", "std_errors", "cov", "reference", "fixed", "noise", "residuals",
              "outputs", "measured", "residuals_f", "outputs_f", "measured_f",
              "std_errors_corrected", "cov_corrected"):
        getattr(r, f)
    assert isinstance(r.params, pd.Series) and isinstance(r.measured, pd.DataFrame)
    assert r.measured.index.name == "t" and r.residuals_f.index.name == "f_hz"
    pd.testing.assert_frame_equal(r.residuals, r.measured - r.outputs)
    assert r.to_dict() == before
    assert r.summary_text() == table
    p = pickle.loads(pickle.dumps(r))                   # deferred fields pickle built
    pd.testing.assert_series_equal(p.params, r.params)


def test_deferred_frames_and_series_build_what_they_say():
    X = np.arange(6.0).reshape(2, 3)
    r = EstimationResult.from_arrays([1.0], [[4.0]], ["k"],
                                     measured=deferred_frame(X, [0.0, 0.1, 0.2], ["a", "b"], "t"),
                                     noise=deferred_series([0.5], ["a"], name="s"))
    pd.testing.assert_frame_equal(
        r.measured, pd.DataFrame(X.T, index=pd.Index([0.0, 0.1, 0.2], name="t"),
                                 columns=["a", "b"]))
    pd.testing.assert_series_equal(r.noise, pd.Series([0.5], index=["a"], name="s"))
    assert r.std_errors["k"] == 2.0


def test_lazy_modules_import_on_first_use_only():
    probe = lazy_module("sidlib_no_such_module_12j")
    assert "not yet imported" in repr(probe)
    assert isinstance_of(1, probe, "Anything") is False     # not importable: never asked
    with pytest.raises(ModuleNotFoundError):
        probe.attribute
    pdl = lazy_module("pandas")
    assert isinstance_of(pd.Series(dtype=float), pdl, "Series")
    assert not isinstance_of({}, pdl, "Series", "DataFrame")


def test_summary_does_not_rename_the_shared_index_of_params():
    # it used to set .name on the Index that params, std_errors and cov share
    lazy, eager = _pair(np.random.default_rng(5), 3, corrected=True, refs=True)
    for r in (lazy, eager):
        assert r.summary().index.name == "parameter"
        assert r.params.index.name is None and r.std_errors_corrected.index.name is None


def test_only_heavy_packages_are_imported_lazily():
    # lazy_module is for what ``sidlib estimate`` must not pay for, not to hide imports
    import ast
    pkg = ROOT / "sidlib"
    named = set()
    for path in pkg.rglob("*.py"):
        for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
            if (isinstance(node, ast.Call) and getattr(node.func, "id", None) == "lazy_module"
                    and path.name != "_lazy.py"):
                named.update(a.value for a in node.args)
    assert named and named <= {"pandas", "scipy", "scipy.linalg"}, named


def test_the_fitted_model_is_built_on_first_read_with_the_estimates():
    # sidlib estimate never reads the fitted model: its copy (~0.1 ms) waits for a reader
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        r = sid.estimate(sid.read_maneuver(PITCH), "pitch")
        unread = sid.estimate(sid.read_maneuver(PITCH), "pitch")
    assert type(r.__dict__["model_object"]).__name__ == "_Later"
    model = r.model_object
    assert model is r.model_object                                  # built once
    values = model.values()
    for k in r.params.index:
        assert values[k] == r.params[k]
    assert values["tau_eta"] == r.params["tau_eta"]
    copy = pickle.loads(pickle.dumps(unread))                       # built for the pickle
    assert type(unread.__dict__["model_object"]).__name__ != "_Later"
    assert copy.model_object.values() == values
    for a, b in zip(copy.model_object.matrices(), model.matrices()):
        np.testing.assert_array_equal(a, b)
