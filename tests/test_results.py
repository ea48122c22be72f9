"""FitResult and its subclasses: tables like Tables 1-5, the --json contract, compare()."""

import json

import numpy as np
import pandas as pd
import pytest
from numpy.testing import assert_allclose, assert_array_equal

from sidlib.results import EstimationResult, compare

NAMES = ["V_T", "m_w", "m_q", "m_eta", "tau_eta"]


@pytest.fixture
def result():
    est = pd.Series([29.0356, -1.7897, -3.7925, -2.1343, 0.3125], index=NAMES)
    se = np.array([0.2338, 0.0829, 0.4355, 0.1595, 0.0067])
    r = np.eye(5)
    r[0, 1] = r[1, 0] = 0.40
    r[2, 3] = r[3, 2] = 0.95           # one flagged pair
    r[1, 4] = r[4, 1] = -0.56
    cov = r * np.outer(se, se)
    return EstimationResult.from_covariance(
        est, cov, method="fdoe", band_hz=(0.18, 3.0), model="pitch", maneuver="pitch_3211",
        iterations=4, cost=-1234.5, converged=True,
        units={"V_T": "m/s", "m_w": "1/(m s)", "m_q": "1/s", "m_eta": "1/(s^2 deg)",
               "tau_eta": "s"},
        reference={"truth": {"m_w": -1.8, "m_q": -3.8}, "empirical": {"V_T": 30.0, "m_w": -1.64}})


def test_summary_is_table_2(result):
    s = result.summary()
    assert list(s.columns) == ["estimate", "std_error", "pct_error", "unit", "truth",
                               "empirical", "error_in_se"]
    assert list(s.index) == NAMES
    # 100 s / |theta| as printed in Table 2 (V_T 0.81 %, m_q 11.48 %)
    assert_allclose(s.loc["V_T", "pct_error"], 100 * 0.2338 / 29.0356, rtol=1e-12)
    assert_allclose(s.loc["m_q", "pct_error"], 100 * 0.4355 / 3.7925, rtol=1e-12)
    assert np.isnan(s.loc["tau_eta", "empirical"])
    assert_allclose(s.loc["m_w", "truth"], -1.8)
    assert_allclose(s.loc["m_w", "error_in_se"], (-1.7897 + 1.8) / 0.0829, rtol=1e-12)
    assert np.isnan(s.loc["V_T", "error_in_se"])         # no truth for V_T
    assert s.loc["m_eta", "unit"] == "1/(s^2 deg)" and s.loc["V_T", "unit"] == "m/s"


def test_summary_reference_forms(result):
    assert list(result.summary(reference={}).columns) == ["estimate", "std_error", "pct_error",
                                                          "unit"]
    s = result.summary(reference=pd.Series({"m_w": 1.0}, name="other"))
    assert s.loc["m_w", "other"] == 1.0
    s = result.summary(reference={"m_w": 2.0})
    assert s.loc["m_w", "reference"] == 2.0
    assert "empirical" in result.summary(reference="empirical").columns


def test_correlation_and_flags(result):
    c = result.corr
    assert_allclose(np.diag(c), 1.0)
    assert_allclose(c.loc["m_q", "m_eta"], 0.95)
    tab = result.correlation_table(decimals=2)
    assert np.isnan(tab.loc["m_w", "V_T"]) and tab.loc["V_T", "m_w"] == 0.40
    assert result.correlated(0.9) == [("m_q", "m_eta", pytest.approx(0.95))]
    assert len(result.correlated(0.5)) == 2 and len(result.correlated(0.3)) == 3


def test_to_dict_keeps_the_cli_schema(result):
    d = result.to_dict()
    assert set(d) >= {"params", "correlation", "converged", "iterations", "cost", "method",
                      "band_hz"}
    assert list(d["params"]) == NAMES
    assert set(d["params"]["m_w"]) == {"estimate", "std_error"}
    assert_allclose(d["params"]["m_w"]["std_error"], 0.0829)
    assert_allclose(d["correlation"]["m_q"]["m_eta"], 0.95)
    assert d["band_hz"] == [0.18, 3.0] and d["method"] == "fdoe" and d["iterations"] == 4
    json.dumps(d)      # plain JSON types only


def test_json_round_trip(result, tmp_path):
    p = tmp_path / "r.json"
    result.to_json(p)
    back = EstimationResult.from_json(p)
    assert_allclose(back.params, result.params)
    assert_allclose(back.std_errors, result.std_errors)
    assert_allclose(back.corr.to_numpy(), result.corr.to_numpy(), atol=1e-12)
    assert back.band_hz == (0.18, 3.0) and back.converged
    assert EstimationResult.from_json(result.to_json()).method == "fdoe"


def test_html_and_repr(result):
    html = result._repr_html_()
    assert "<table" in html and "m_eta" in html and "m_q–m_eta" in html
    assert "converged=True" in repr(result)


def test_compare_side_by_side(result):
    other = EstimationResult.from_covariance(result.params * 1.01, result.cov, method="fdee")
    tab = compare([result, other], names=["OE", "EE"])
    assert list(tab.columns.get_level_values(0).unique()) == ["OE", "EE"]
    assert_allclose(tab[("EE", "estimate")], result.params * 1.01)
    with pytest.raises(ValueError):
        compare([result, other], names=["only one"])
    assert list(compare([result, result]).columns.get_level_values(0).unique()) == ["fdoe", "fdoe_2"]


def test_frozen(result):
    import dataclasses
    with pytest.raises(dataclasses.FrozenInstanceError):
        result.cost = 0.0


# -- one base for every fitted thing ---------------------------------------------------------

import dataclasses  # noqa: E402

import sidlib as sid  # noqa: E402
from sidlib.actuator import PAPER_SERVO  # noqa: E402
from sidlib.bench import ServoFit  # noqa: E402
from sidlib.compat import CompatibilityResult, estimate_compatibility  # noqa: E402
from sidlib.exceptions import ManeuverError  # noqa: E402
from sidlib.results import FitResult  # noqa: E402

from test_compat import TABLE1, synthetic_record  # noqa: E402

BRIEF_KEYS = {"params", "correlation", "converged", "iterations", "cost", "method", "band_hz"}


def _strict_json(text):
    """json.loads that refuses NaN/Infinity (Python's json accepts them; JSON does not)."""
    def refuse(c):
        raise ValueError(f"not JSON: {c}")
    return json.loads(text, parse_constant=refuse)


def _with_nan(r):
    """The result with a NaN estimate, a NaN covariance row/column and an infinite cost."""
    params = r.params.copy()
    params.iloc[-1] = np.nan
    cov = r.cov.copy()
    cov.iloc[-1, :] = np.nan
    cov.iloc[:, -1] = np.nan
    se = r.std_errors.copy()
    se.iloc[-1] = np.nan
    return dataclasses.replace(r, params=params, cov=cov, std_errors=se, cost=np.inf)


@pytest.fixture(scope="module")
def compat_result():
    m, _ = synthetic_record(nonlinear=False, gyro_noise_dps=0.3, seed=8)
    return estimate_compatibility(m, gyros=["q", "r"])


@pytest.fixture(scope="module")
def servo_fit():
    runs = sid.bench.bench_sweep(sid.actuator.PAPER_SERVO, repeats=2, seed=1)
    return sid.bench.fit_servo(sid.bench.frequency_response_estimate(runs),
                                  fit_delay=True)


@pytest.fixture
def estimation_result(result):
    cc = result.cov * 1.7
    return dataclasses.replace(result, cov_corrected=cc, std_errors_corrected=np.sqrt(
        pd.Series(np.diag(cc), index=result.params.index)), cost_history=(3.0, 2.0, np.nan),
        reason="relative cost change below tol", noise=pd.Series({"q": 1e-4}))


def _assert_same_fit(back, r):
    assert type(back) is type(r)
    assert_array_equal(back.params, r.params)
    assert_array_equal(back.std_errors, r.std_errors)
    assert_array_equal(back.cov, r.cov)
    assert list(back.params.index) == list(r.params.index)
    assert list(back.cov.index) == list(r.cov.index) == list(back.cov.columns)
    assert_array_equal(back.corr, r.corr)
    for attr in ("units", "method", "converged", "iterations", "band_hz"):
        assert getattr(back, attr) == getattr(r, attr), attr
    assert_array_equal(back.cost, r.cost if np.isfinite(r.cost) else np.nan)
    assert set(back.reference) == set(r.reference)
    for k in r.reference:
        assert_array_equal(back.reference[k], r.reference[k])
        assert list(back.reference[k].index) == list(r.reference[k].index)
    for attr in ("std_errors_corrected", "cov_corrected"):
        if getattr(r, attr) is None:
            assert getattr(back, attr) is None
        else:
            assert_array_equal(getattr(back, attr), getattr(r, attr))


def test_the_three_results_share_one_base(estimation_result, compat_result, servo_fit):
    for r in (estimation_result, compat_result, servo_fit):
        assert isinstance(r, FitResult)
        for name in ("corr", "pct_errors", "correlated", "correlation_table", "summary",
                     "to_dict", "to_json", "from_dict", "from_json", "_repr_html_"):
            overridden = name in vars(type(r))          # written again by the subclass
            assert not overridden or (name == "summary" and type(r) is ServoFit), \
                (type(r).__name__, name)


@pytest.mark.parametrize("which", ["estimation", "compat", "servo"])
def test_nan_gives_valid_json_and_an_exact_round_trip(which, estimation_result, compat_result,
                                                      servo_fit, tmp_path):
    r = _with_nan({"estimation": estimation_result, "compat": compat_result,
                   "servo": servo_fit}[which])
    text = r.to_json()
    d = _strict_json(text)                    # NaN and Inf are null, not bare NaN
    assert set(d) >= BRIEF_KEYS | {"covariance", "units", "reference"}
    last = list(r.params.index)[-1]
    assert d["params"][last] == {"estimate": None, "std_error": None} | (
        {"std_error_corrected": d["params"][last]["std_error_corrected"]}
        if r.std_errors_corrected is not None else {})
    assert d["cost"] is None and d["covariance"][last][last] is None
    back = type(r).from_json(text)
    _assert_same_fit(back, r)
    # and through a file, returning the path; the base reads any subclass's file
    p = r.to_json(tmp_path / "r.json")
    assert p == tmp_path / "r.json" and _strict_json(p.read_text()) == d
    _assert_same_fit(type(r).from_json(p), r)
    _assert_same_fit(type(r).from_json(str(p)), r)
    assert type(FitResult.from_json(p)) is FitResult


def test_estimation_result_round_trips_its_record(estimation_result):
    back = EstimationResult.from_json(estimation_result.to_json())
    _assert_same_fit(back, estimation_result)
    assert back.model == "pitch" and back.maneuver == "pitch_3211"
    assert back.reason == estimation_result.reason
    assert_array_equal(back.cost_history, [3.0, 2.0, np.nan])
    assert_array_equal(back.noise, estimation_result.noise)


def test_compat_result_round_trips_its_own_keys(compat_result, tmp_path):
    d = compat_result.to_dict()
    assert d["method"] == "tdoe-compat" and d["band_hz"] is None
    assert set(d["corrections"]) == {"lambda_q", "b_q", "lambda_r", "b_r"}
    back = CompatibilityResult.from_json(compat_result.to_json())
    _assert_same_fit(back, compat_result)
    assert back.units == {"lambda_q": "-", "b_q": "rad/s", "lambda_r": "-", "b_r": "rad/s"}
    assert back.kinematics == "linear" and back.covariance == "colored"
    assert back.maneuvers == ("synthetic",) and not back.smooth_gyros
    pd.testing.assert_frame_equal(back.std_errors_by_method, compat_result.std_errors_by_method,
                                  check_exact=True)
    pd.testing.assert_frame_equal(back.nuisance, compat_result.nuisance, check_exact=True)
    pd.testing.assert_frame_equal(back.noise, compat_result.noise, check_exact=True)
    assert_array_equal(back.cr_std_errors, compat_result.cr_std_errors)
    assert back.attitudes is None
    # the file read back corrects a maneuver exactly as the result does
    m, _ = synthetic_record(nonlinear=False, gyro_noise_dps=0.3, seed=8)
    assert_array_equal(back.corrected(m)["q"], compat_result.corrected(m)["q"])
    assert_array_equal(sid.compat.apply_compatibility(m, compat_result.to_json(
        tmp_path / "c.json"))["r"], compat_result.corrected(m)["r"])
    with pytest.raises(sid.exceptions.InputError, match="no attitude reconstruction"):
        back.plot()


def test_servo_fit_round_trips_its_servo(servo_fit):
    d = _strict_json(servo_fit.to_json())
    assert d["servo"]["wn"] == float(servo_fit.params["wn_rad_s"])
    back = ServoFit.from_json(servo_fit.to_json())
    _assert_same_fit(back, servo_fit)
    assert back.servo == servo_fit.servo and back.delay_s == servo_fit.delay_s
    assert back.n_freq == servo_fit.n_freq and back.freq_response is None
    assert_array_equal(back.frequency_response([1.0, 5.0]),
                       servo_fit.frequency_response([1.0, 5.0]))
    pd.testing.assert_frame_equal(back.summary(truth=PAPER_SERVO),
                                  servo_fit.summary(truth=PAPER_SERVO), check_exact=True)


def test_the_same_things_have_the_same_names_in_every_summary(estimation_result, compat_result,
                                                             servo_fit):
    tables = {"estimation": estimation_result.summary(reference="truth"),
              "compat": compat_result.summary(),
              "servo": servo_fit.summary(truth=PAPER_SERVO)}
    for name, s in tables.items():
        assert s.index.name == "parameter", name
        cols = list(s.columns)
        assert cols[:3] == ["estimate", "std_error", "pct_error"], name
        assert cols[cols.index("unit") + 1:] == ["truth", "error_in_se"], name
        assert_allclose(s["pct_error"], 100 * s["std_error"] / s["estimate"].abs())
        assert_allclose(s["error_in_se"], (s["estimate"] - s["truth"]) / s["std_error"])
        assert s["unit"].map(type).eq(str).all(), name
    assert list(tables["estimation"].columns) == ["estimate", "std_error", "pct_error",
                                                  "std_error_corrected", "unit", "truth",
                                                  "error_in_se"]
    # truth of the simulated compat record is the stored reference
    assert_allclose(tables["compat"]["truth"], [TABLE1[k] for k in tables["compat"].index])


def test_repr_is_short_and_points_to_the_summary(estimation_result, compat_result, servo_fit,
                                                 capsys):
    for r in (estimation_result, compat_result, servo_fit):
        text = repr(r)
        assert len(text.splitlines()) <= 2 and len(text) < 200, text
        assert text.startswith(f"<{type(r).__name__} ") and "see .summary()" in text
        assert "converged=" in text and f"{len(r.params)} parameters" in text
        assert r.method in text
        html = r._repr_html_()
        assert "<table" in html and list(r.params.index)[0] in html
    print(compat_result)
    assert len(capsys.readouterr().out.splitlines()) == 1
    assert "pitch" in repr(estimation_result) and "pitch_3211" in repr(estimation_result)
    assert "synthetic" in repr(compat_result)


def test_to_json_refuses_to_overwrite(compat_result, servo_fit, result, tmp_path):
    for r in (result, compat_result, servo_fit):
        p = tmp_path / f"{type(r).__name__}.json"
        p.write_text("the user's file\n")
        with pytest.raises(FileExistsError):
            r.to_json(p)
        assert p.read_text() == "the user's file\n"
        assert r.to_json(p, overwrite=True) == p
        _assert_same_fit(type(r).from_json(p), r)


def test_brief_only_document_is_read_from_correlations(result):
    d = result.to_dict()
    brief = {k: d[k] for k in BRIEF_KEYS}
    back = EstimationResult.from_dict(brief)
    assert_allclose(back.cov, result.cov, rtol=1e-12)
    assert back.units == {} and back.reference == {}


def test_from_json_names_a_bad_file(tmp_path):
    p = tmp_path / "list.json"
    p.write_text("[1, 2]")
    with pytest.raises(ManeuverError, match="not a result document") as e:
        EstimationResult.from_json(p)
    assert e.value.file == str(p)
    with pytest.raises(ManeuverError, match="not found"):
        EstimationResult.from_json(tmp_path / "nope.json")
    bad = tmp_path / "bad.json"
    bad.write_bytes(b'{"params": {"a": {"estimate": "\xff"}}}')
    with pytest.raises(ManeuverError, match="UTF-8"):
        EstimationResult.from_json(bad)
    p.write_text('{"params": {"a": {"estimate": "x", "std_error": 1}}}')
    with pytest.raises(ManeuverError, match="params"):
        EstimationResult.from_json(p)
    with pytest.raises(sid.exceptions.InputError, match="not a result document"):
        EstimationResult.from_json("[1, 2]")
