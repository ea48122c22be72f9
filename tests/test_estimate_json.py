"""The estimate JSON is complete and reusable: a saved result predicts a new record.

Round trips for every method on rig models and on a TOML model: the document
keeps the brief's keys and adds model (with its definition), record, units,
corrected standard errors, fit statistics, warnings and the sidlib version;
``EstimationResult.from_json`` rebuilds a result whose model, with the
estimates as values, validates a record exactly as the in-memory result does.
"""

import json
import pathlib
import warnings

import numpy as np
import pytest
from numpy.testing import assert_allclose

import sidlib as sid
from sidlib.results import EstimationResult
from sidlib.validation import validate

DATA = pathlib.Path(__file__).resolve().parents[1] / "data"
BRIEF_KEYS = {"params", "correlation", "converged", "iterations", "cost", "method", "band_hz"}
METRICS = ["rms", "nrmse", "r2", "tic", "rms_identification", "nrmse_identification",
           "r2_identification", "tic_identification", "rms_ratio", "power_in_band"]


def _rig_case(axis, ident_name, val_name, gyro, method):
    ident = sid.datasets.load_maneuver("hawk", ident_name)
    other = sid.datasets.load_maneuver("hawk", val_name)
    corr = {k: ident.truth[k] for k in (f"lambda_{gyro}", f"b_{gyro}")}
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")   # fem's noise-floor note on filtered gyros
        r = sid.estimate(ident, axis, method=method, compat=corr)
    return r, other, corr


def _toml_case(method):
    rec = sid.read_maneuver(DATA / "examples" / "loes_record.csv")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        r = sid.estimate(rec, DATA / "examples" / "loes.toml", method=method,
                         band_hz=(0.02, 1.0))
    return r, rec, None


CASES = {
    "pitch-fdee": lambda: _rig_case("pitch", "pitch_3211", "pitch_112", "q", "fdee"),
    "pitch-fdoe": lambda: _rig_case("pitch", "pitch_3211", "pitch_112", "q", "fdoe"),
    "yaw-tdoe": lambda: _rig_case("yaw", "yaw_3211", "yaw_112", "r", "tdoe"),
    "roll-fem": lambda: _rig_case("roll", "roll_doublet", "roll_112", "p", "fem"),
    **{f"toml-{m}": (lambda m=m: _toml_case(m)) for m in ("fdee", "fdoe", "tdoe", "fem")},
}


@pytest.fixture(scope="module", params=sorted(CASES))
def case(request, tmp_path_factory):
    r, other, corr = CASES[request.param]()
    path = r.to_json(tmp_path_factory.mktemp("json") / "estimate.json")
    return request.param, r, other, corr, path


def test_the_document_keeps_the_brief_and_adds_what_reuse_needs(case):
    name, r, _, _, path = case
    d = json.loads(path.read_text(), parse_constant=lambda c: pytest.fail(f"{c} in JSON"))
    assert BRIEF_KEYS <= set(d)
    assert d["model"]["name"] == r.model
    assert d["model"]["definition"] == r.info["model_definition"]
    assert d["record"] == r.maneuver and d["record_file"].endswith(".csv")
    assert set(d["units"]) == set(r.params.index)
    assert d["sidlib_version"] == sid.__version__
    assert d["warnings"] == r.info["warnings"]
    if r.std_errors_corrected is not None:
        assert all("std_error_corrected" in e for e in d["params"].values())
    assert set(d["fit"]) == set(r.info["fit"])
    for out, e in d["fit"].items():
        # the unit of the RMS is named, and the statistics are the estimator's own
        assert e["unit"] == r.info["output_units"][out] and e["unit"]
        assert e["rms"] == pytest.approx(r.info["fit"][out]["rms"], rel=1e-12)
        assert e["r2"] == pytest.approx(r.info["fit"][out]["r_squared"], rel=1e-12)
        assert e["tic"] == pytest.approx(r.info["fit"][out]["theil"], rel=1e-12)
        assert e["bias_removed"]["rms"] <= e["rms"]
    if name.startswith("toml"):
        assert d["fit"]["q"]["unit"] == "rad/s" and d["units"]["b1"] == "rad/s per cm"


def test_read_back_it_summarises_as_before(case):
    _, r, _, _, path = case
    back = EstimationResult.from_json(path)
    a, b = r.summary(), back.summary()
    assert list(a.columns) == list(b.columns) and list(a.index) == list(b.index)
    num = a.select_dtypes("number").columns
    assert_allclose(b[num].to_numpy(float), a[num].to_numpy(float), rtol=1e-14)
    assert (b["unit"] == a["unit"]).all()
    assert back.info["warnings"] == r.info["warnings"]


def test_read_back_its_model_has_the_estimates_as_values(case):
    _, r, other, _, path = case
    back = EstimationResult.from_json(path)
    m = back.model_object
    assert m is not None and list(m.outputs) == list(r.model_object.outputs)
    t = np.arange(0, 5, 0.01)
    u = np.sin(2 * np.pi * 0.7 * t)[None].repeat(len(m.inputs), axis=0) * 0.01
    assert_allclose(m.simulate(t, u), r.model_object.simulate(t, u), rtol=1e-12, atol=1e-15)
    # and not the starting values of the definition: a changed estimate changes it
    p = r.params.index[0]
    d = json.loads(path.read_text())
    d["params"][p]["estimate"] = 1.5 * d["params"][p]["estimate"] + 0.1
    moved = EstimationResult.from_dict(d).model_object
    assert not np.allclose(moved.simulate(t, u), m.simulate(t, u))


def test_validating_the_saved_result_gives_the_in_memory_metrics(case):
    _, r, other, corr, path = case
    v_mem = validate(r, other, compat=corr)
    v_json = validate(EstimationResult.from_json(path), other, compat=corr)
    assert_allclose(v_json.metrics[METRICS].to_numpy(float),
                    v_mem.metrics[METRICS].to_numpy(float), rtol=1e-12)
    assert_allclose(v_json.params, v_mem.params, rtol=1e-12, atol=1e-15)
    assert v_json.identification_record == v_mem.identification_record == r.maneuver
    assert v_json.flagged == v_mem.flagged
    assert v_json.warnings == v_mem.warnings       # (the toml case predicts its own record)


def test_a_definition_that_cannot_be_rebuilt_is_a_model_error(case):
    _, _, _, _, path = case
    d = json.loads(path.read_text())
    d["model"]["definition"] = {"rig": "glider"}
    with pytest.raises(sid.ModelError):
        EstimationResult.from_dict(d)
    d["model"]["definition"] = [1, 2]
    with pytest.raises(sid.InputError, match="definition"):
        EstimationResult.from_dict(d)


def test_a_document_without_a_definition_reads_but_cannot_predict():
    r = sid.estimate(sid.datasets.load_maneuver("hawk", "roll_doublet"), "roll",
                     method="fdee", compat={"lambda_p": 0.1254, "b_p": 0.0048})
    d = r.to_dict()
    d["model"] = "roll"           # an older file: the model by name only
    for k in ("fit", "warnings", "sidlib_version", "output_units"):
        d.pop(k)
    back = EstimationResult.from_dict(d)
    assert back.model == "roll" and back.model_object is None
    assert back.identification_metrics().empty
    with pytest.raises(sid.EstimationError, match="no model"):
        validate(back, sid.datasets.load_maneuver("hawk", "roll_112"))
