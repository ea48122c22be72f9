"""Validation by prediction (Figs. 12–13): metrics, biases, the campaign's 1-1-2 runs."""

import json

import numpy as np
import pandas as pd
import pytest
from numpy.testing import assert_allclose

import sidlib as sid
from sidlib.validation import (R2_LIMIT, RMS_RATIO_LIMIT, fit_metrics, predict,
                               residual_spectrum, validate)

RUNS = [("pitch", "pitch_3211", "pitch_112", "q", "m_q"),
        ("yaw", "yaw_3211", "yaw_112", "r", "n_r"),
        ("roll", "roll_doublet", "roll_112", "p", "l_p")]


# -- metrics by hand -----------------------------------------------------------

def test_metrics_of_a_constant_offset_are_computable_by_hand():
    z = np.array([0.0, 1.0, 2.0, 3.0])
    m = fit_metrics(z, z + 0.5).iloc[0]
    assert m["rms"] == pytest.approx(0.5)
    assert m["nrmse"] == pytest.approx(0.5 / 3.0)
    assert m["r2"] == pytest.approx(1 - 4 * 0.25 / 5.0)          # Σ(z-z̄)² = 5
    rms_z, rms_y = np.sqrt(np.mean(z ** 2)), np.sqrt(np.mean((z + 0.5) ** 2))
    assert m["tic"] == pytest.approx(0.5 / (rms_z + rms_y))


def test_a_perfect_prediction_has_zero_error_and_unit_r2():
    z = np.sin(np.linspace(0, 6, 50))[None]
    m = fit_metrics(z, z).iloc[0]
    assert m["rms"] == 0 and m["tic"] == 0 and m["r2"] == 1


def test_a_prediction_of_zero_has_theil_coefficient_one():
    z = np.sin(np.linspace(0, 6, 50))
    assert fit_metrics(z, 0 * z).iloc[0]["tic"] == pytest.approx(1.0)


def test_an_output_without_variance_has_no_r2_rather_than_a_number():
    m = fit_metrics(np.ones(10), np.ones(10)).iloc[0]
    assert np.isnan(m["r2"]) and np.isnan(m["nrmse"])


def test_metrics_refuse_mismatched_shapes():
    with pytest.raises(sid.InputError):
        fit_metrics(np.ones((2, 10)), np.ones((1, 10)))


def test_residual_power_of_a_sinusoid_lies_in_its_band():
    dt = 0.01
    t = np.arange(0, 40, dt)
    v = np.sin(2 * np.pi * 1.0 * t)[None]
    f, P, frac = residual_spectrum(v, dt, band_hz=(0.5, 1.5))
    assert f[np.argmax(P[0])] == pytest.approx(1.0, abs=0.1)
    assert frac[0] > 0.95
    assert residual_spectrum(v, dt, band_hz=(5.0, 10.0))[2][0] < 0.01


# -- prediction ------------------------------------------------------------------

def _record(model, bias=0.0, seed=0):
    t = np.arange(0, 12, 0.01)
    eta = np.deg2rad(sid.inputs.multistep("1-1-2", t, pulse_width_s=0.3, amplitude=1.0,
                                          start_s=1.0))
    y = model.simulate(t, eta[None])
    rng = np.random.default_rng(seed)
    z = y + bias + rng.normal(size=y.shape) * 1e-5
    cols = {"eta": eta, "theta": z[0], "q": z[1]}
    return sid.Maneuver.from_arrays(t, cols, axis="pitch", airspeed_mps=30.0, name="rec")


def test_predict_holds_the_model_and_recovers_added_output_biases():
    m = sid.models.pitch_model(30.0)
    rec = _record(m, bias=np.array([[0.0], [0.0]]))
    t, Z, Y, nuis = predict(m, rec, detrend=False)
    assert_allclose(nuis.to_numpy(), 0.0, atol=1e-5)
    shifted = rec.copy(data=rec.data.assign(q=rec.data["q"] + 0.01))
    _, Z2, Y2, nuis2 = predict(m, shifted, detrend=False)
    assert nuis2["bias_q"] == pytest.approx(0.01, abs=1e-5)
    assert nuis2["bias_theta"] == pytest.approx(0.0, abs=1e-5)
    assert fit_metrics(Z2, Y2)["rms"].max() < 2e-5


def test_predict_can_estimate_the_initial_state_of_a_record_in_motion():
    m = sid.models.pitch_model(30.0)
    t = np.arange(0, 6, 0.01)
    x0 = np.array([0.02, 0.05])
    z = m.simulate(t, np.zeros((1, t.size)), x0=x0)
    rec = sid.Maneuver.from_arrays(t, {"eta": 0 * t, "theta": z[0], "q": z[1]}, axis="pitch",
                                   airspeed_mps=30.0)
    _, Z, Y, nuis = predict(m, rec, detrend=False, biases=False, estimate_x0=True)
    assert_allclose(nuis[["x0_w", "x0_q"]].to_numpy(), x0, rtol=1e-6)
    assert fit_metrics(Z, Y)["rms"].max() < 1e-9


# -- the campaign: the paper's validation ------------------------------------------

@pytest.fixture(scope="module")
def campaign_validations():
    out = {}
    for axis, ident_name, val_name, gyro, damping in RUNS:
        ident = sid.datasets.load_maneuver("hawk", ident_name)
        other = sid.datasets.load_maneuver("hawk", val_name)
        corr = {k: ident.truth[k] for k in (f"lambda_{gyro}", f"b_{gyro}")}
        r = sid.estimate(ident, axis, compat=corr)
        wrong = type(r)(**{**r.__dict__, "model_object":
                           r.model_object.with_values(**{damping: 1.3 * r.params[damping]})})
        out[axis] = (validate(r, other, compat=corr), validate(wrong, other, compat=corr))
    return out


@pytest.mark.parametrize("axis", ["pitch", "yaw", "roll"])
def test_prediction_residuals_are_of_the_size_of_the_identification_residuals(
        campaign_validations, axis):
    # the paper: "the prediction residuals were of roughly the same magnitude"
    v, _ = campaign_validations[axis]
    assert v.metrics["rms_ratio"].between(0.5, 2.0).all(), v.summary()
    assert (v.metrics["r2"] > 0.95).all()
    assert v.flagged == {}
    assert v.estimated == ("output biases",)


@pytest.mark.parametrize("axis", ["pitch", "yaw", "roll"])
def test_a_model_with_a_derivative_30_percent_off_is_flagged(campaign_validations, axis):
    good, bad = campaign_validations[axis]
    assert bad.flagged, bad.summary()
    assert (bad.metrics["rms_ratio"] > good.metrics["rms_ratio"]).all()
    assert any(f"limit {RMS_RATIO_LIMIT:g}" in why or f"{R2_LIMIT:g}" in why
               for why in bad.flagged.values())


def test_validation_json_is_valid_and_names_its_units(campaign_validations, tmp_path):
    v, _ = campaign_validations["pitch"]
    d = json.loads(v.to_json())
    assert set(d["outputs"]) == {"theta", "q"}
    assert set(d["outputs"]["q"]) >= {"rms", "nrmse", "r2", "tic", "rms_identification",
                                      "rms_ratio", "unit"}
    assert d["outputs"]["q"]["unit"] == "rad/s"
    assert d["record"] == "pitch_112" and d["identification_record"] == "pitch_3211"
    assert set(d["biases"]) == {"bias_theta", "bias_q"}
    path = v.to_json(tmp_path / "v.json")
    with pytest.raises(FileExistsError):
        v.to_json(path)
    back = type(v).from_json(path)
    assert_allclose(back.metrics["rms_ratio"], v.metrics["rms_ratio"], rtol=1e-15)
    assert back.record == "pitch_112" and back.flagged == v.flagged
    assert isinstance(v, sid.results.FitResult)


def test_bias_standard_errors_are_finite_and_small(campaign_validations):
    v, _ = campaign_validations["yaw"]
    assert np.all(np.isfinite(v.std_errors))
    assert np.all(v.std_errors < v.metrics["rms"].max())


def test_validation_summary_and_figures(campaign_validations):
    vs = [campaign_validations[a][0] for a in ("pitch", "yaw", "roll")]
    s = vs[0].summary()
    assert s.index.name == "output" and list(s.index) == ["theta", "q"]
    assert {"unit", "rms", "rms_identification", "rms_ratio", "r2", "tic"} <= set(s.columns)
    fig12 = sid.plotting.validation.plot_validation(vs)
    assert len(fig12.axes) == 6
    fig13 = vs[0].plot(kind="residuals")
    assert len(fig13.axes) == 4
    with pytest.raises(TypeError):
        sid.plotting.validation.plot_validation(vs, colour="red")


def test_a_result_without_a_model_cannot_be_validated():
    r = sid.results.EstimationResult.from_covariance(pd.Series({"a": 1.0}), [[0.01]])
    m = _record(sid.models.pitch_model(30.0))
    with pytest.raises(sid.EstimationError, match="no model"):
        validate(r, m)


# -- a user's generic record: its units, and its own record ---------------------------

def _sp_record(name, shape, *, units=None, scale=None, seed=0):
    """A 12 s, 50 Hz generic short-period record (``units`` as the sidecar's, angles in
    deg by default; ``scale`` multiplies a column as stored, e.g. a unit kept as given)."""
    from short_period import response

    t = np.arange(0, 12.0, 0.02)
    de = np.deg2rad(sid.inputs.multistep(shape, t, pulse_width_s=0.4, amplitude=2.0,
                                         start_s=1.0))
    y = response(t, de) + np.random.default_rng(seed).normal(0, np.deg2rad([0.05, 0.1]),
                                                             (t.size, 2))
    cols = {"de": de, "alpha": y[:, 0], "q": y[:, 1]}
    for c, k in (scale or {}).items():
        cols[c] = cols[c] * k
    return sid.Maneuver.from_arrays(
        t, cols, name=name, inputs=["de"], outputs=["alpha", "q"],
        units={"t": "s", "de": "deg", "alpha": "deg", "q": "deg/s", **(units or {})})


@pytest.fixture(scope="module")
def sp_estimate(tmp_path_factory):
    from short_period import SP_TOML

    path = tmp_path_factory.mktemp("sp") / "sp.toml"
    path.write_text(SP_TOML)
    return sid.estimate(_sp_record("ident", "3-2-1-1"), str(path), method="fdoe")


def test_the_estimate_records_the_units_of_the_model_inputs(sp_estimate):
    d = sp_estimate.to_dict()
    assert d["input_units"] == {"de": "rad"} and d["output_units"] == {"alpha": "rad",
                                                                       "q": "rad/s"}
    back = sid.results.EstimationResult.from_dict(d)
    assert back.info["input_units"] == {"de": "rad"}


@pytest.mark.parametrize("kind, column, unit", [("input", "de", "cm"),
                                                ("output", "q", "m/s")])
def test_a_record_in_other_units_than_the_identification_is_refused_naming_both(
        sp_estimate, kind, column, unit):
    other = _sp_record("other", "1-1-2", units={column: unit}, scale={column: 57.3})
    with pytest.raises(sid.ManeuverError) as e:
        validate(sp_estimate, other)
    msg = str(e.value)
    assert f"column {column}" in msg and f"model {kind} {column}" in msg
    assert unit in msg and ("rad" if kind == "input" else "rad/s") in msg, msg


def test_a_record_in_deg_predicts_a_model_identified_from_one_in_rad(sp_estimate):
    other = _sp_record("other", "1-1-2", units={"de": "rad", "alpha": "rad", "q": "rad/s"})
    assert validate(sp_estimate, other).flagged == {}


def test_an_estimate_json_without_input_units_compares_the_outputs_only(sp_estimate):
    d = sp_estimate.to_dict()
    del d["input_units"]
    old = sid.results.EstimationResult.from_dict(d)
    other = _sp_record("other", "1-1-2", units={"de": "cm"}, scale={"de": 57.3})
    v = validate(old, other)                       # not refused: nothing to compare with
    assert v.flagged                               # (and the prediction is wrong)
    with pytest.raises(sid.ManeuverError, match="model output q"):
        validate(old, _sp_record("other", "1-1-2", units={"q": "m/s"}))


def test_validating_on_the_identification_record_warns_that_it_is_no_prediction(sp_estimate):
    again = _sp_record("ident", "3-2-1-1")             # the same samples, rebuilt
    with pytest.warns(sid.exceptions.RecordWarning, match="identified from"):
        v = validate(sp_estimate, again)
    assert len(v.warnings) == 1 and "not a prediction" in v.warnings[0]
    back = type(v).from_dict(json.loads(v.to_json()))
    assert back.warnings == v.warnings


def test_a_copy_of_the_identification_record_under_another_name_is_caught(sp_estimate):
    copy = _sp_record("renamed", "3-2-1-1")
    with pytest.warns(sid.exceptions.RecordWarning, match="the same samples"):
        validate(sp_estimate, copy)


def test_another_record_or_one_sample_changed_is_a_prediction(sp_estimate):
    import warnings

    ident = _sp_record("ident", "3-2-1-1")
    q = ident["q"].copy()
    q[300] += 1e-6
    changed = sid.Maneuver.from_arrays(
        ident.t, {"de": ident["de"], "alpha": ident["alpha"], "q": q}, name="ident",
        inputs=["de"], outputs=["alpha", "q"],
        units={"t": "s", "de": "deg", "alpha": "deg", "q": "deg/s"})
    with warnings.catch_warnings():
        warnings.simplefilter("error", sid.exceptions.RecordWarning)
        for other in (changed, _sp_record("other", "1-1-2")):
            assert validate(sp_estimate, other).warnings == ()


def test_a_compatibility_result_read_as_an_estimate_is_refused_as_what_it_is():
    c = sid.compat.CompatibilityResult.from_covariance({"lambda_q": 0.02, "b_q": 0.001},
                                                       np.diag([1e-6, 1e-8]), method="tdoe-compat")
    with pytest.raises(sid.InputError, match="a compatibility result .* not an estimate"):
        sid.results.EstimationResult.from_json(c.to_json())
