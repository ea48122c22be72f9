"""Validation by prediction as a flight-test user runs it: their own short period, not the Hawk.

An estimation 3-2-1-1 and separate 1-1-2 records of the generic short period
(:mod:`short_period`), estimated and validated as a user would, in Python and
on the command line.
"""

import json
import warnings

import numpy as np
import pytest
from scipy import signal

import sidlib as sid
from short_period import SP_TOML, TRUTH, noisy_record, response
from sidlib.cli import main
from sidlib.exceptions import FitWarning
from sidlib.validation import validate


def _record(name, shape, *, seed, x0=(0.0, 0.0), start_s=1.0, offset=(0.0, 0.0)):
    """A 12 s, 50 Hz record of ``shape`` (0.03 rad, 0.5 s pulses) from ``start_s``.

    ``x0`` is the state (alpha [rad], q [rad/s]) at t = 0 (a record still
    moving at its start), ``offset`` a trim added to alpha and q [rad, rad/s].
    """
    t = np.arange(0, 12, 0.02)
    de = sid.inputs.multistep(shape, t, pulse_width_s=0.5, amplitude=0.03, start_s=start_s)
    A = [[TRUTH["Za"], 1.0], [TRUTH["Ma"], TRUTH["Mq"]]]
    B = [[TRUTH["Zde"]], [TRUTH["Mde"]]]
    y = (signal.lsim((A, B, np.eye(2), np.zeros((2, 1))), de, t, X0=x0)[1]
         if any(x0) else response(t, de))
    return noisy_record(t, de, y + np.asarray(offset), seed=seed, name=name,
                        input={"start_s": start_s})


@pytest.fixture(scope="module")
def model_file(tmp_path_factory):
    path = tmp_path_factory.mktemp("sp_user") / "sp.toml"
    path.write_text(SP_TOML)
    return path


@pytest.fixture(scope="module")
def good(model_file):
    """The estimate of a clean 3-2-1-1: converged, no warning."""
    return sid.estimate(_record("ident", "3-2-1-1", seed=0), str(model_file), method="fdoe")


@pytest.fixture(scope="module")
def warned(model_file):
    """The estimate of a record still moving at its start (it warns: R², not at rest)."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return sid.estimate(_record("moving", "1-1-2", seed=9, x0=(0.02, 0.1), start_s=0.0),
                            str(model_file), method="fdoe")


@pytest.fixture(scope="module")
def other():
    """A separate 1-1-2 validation record of the same aircraft."""
    return _record("val112", "1-1-2", seed=1)


# -- an estimate its own record does not support --------------------------------

def test_an_estimate_that_warned_when_fitted_is_not_validated_by_good_metrics(warned, other):
    assert warned.info["warnings"]                # the premise: the fit warned
    with pytest.warns(FitWarning, match="warned when fitted"):
        v = validate(warned, other)
    assert any("warned when fitted" in w for w in v.warnings)
    assert any("warned when fitted" in w
               for w in sid.validation.ValidationResult.from_dict(v.to_dict()).warnings)


def test_an_estimate_that_did_not_converge_is_not_validated(good, other):
    d = good.to_dict()
    d.update(converged=False, reason="iteration limit reached")
    stuck = sid.results.EstimationResult.from_dict(d)
    with pytest.warns(FitWarning, match="did not converge .iteration limit reached."):
        v = validate(stuck, other)
    assert any("did not converge" in w for w in v.warnings)


def test_a_converged_estimate_without_warnings_validates_without_a_fit_warning(good, other):
    with warnings.catch_warnings():
        warnings.simplefilter("error", FitWarning)
        assert validate(good, other).warnings == ()


def test_validate_command_says_a_warned_estimate_is_not_to_be_trusted(warned, other, tmp_path,
                                                                      capsys):
    est, rec, out = tmp_path / "est.json", tmp_path / "val112.csv", tmp_path / "val.json"
    warned.to_json(est)
    sid.io.write_maneuver(other, rec)
    capsys.readouterr()
    assert main(["validate", str(est), str(rec), "--json", str(out)]) == 0
    captured = capsys.readouterr()
    lines = [x for x in captured.err.splitlines() if "warned when fitted" in x]
    assert len(lines) == 1 and lines[0].startswith("sidlib: warning:")
    assert "flagged: none (but see the warning)" in captured.out
    assert any("warned when fitted" in w for w in json.loads(out.read_text())["warnings"])


# -- a number the data support ---------------------------------------------------

def test_theil_coefficient_of_a_prediction_does_not_improve_with_the_record_trim(good):
    """A 0.08 rad alpha trim kept (no detrend) is taken by the bias, not counted as fit."""
    plain = validate(good, _record("val112", "1-1-2", seed=1)).metrics
    trimmed = validate(good, _record("val112", "1-1-2", seed=1, offset=(0.08, 0.0)),
                       detrend=False).metrics
    assert trimmed.loc["alpha", "rms"] == pytest.approx(plain.loc["alpha", "rms"], rel=1e-3)
    assert trimmed.loc["alpha", "tic"] == pytest.approx(plain.loc["alpha", "tic"], rel=0.05)


# -- an unstable model ------------------------------------------------------------

def _with_ma(result, ma):
    """The estimate with Ma [1/s²] replaced (Ma > Za Mq makes the short period unstable)."""
    d = result.to_dict()
    d["params"]["Ma"]["estimate"] = ma
    return sid.results.EstimationResult.from_dict(d)


def test_an_unstable_model_whose_prediction_diverges_says_the_metrics_measure_that(good,
                                                                                   other):
    unstable = _with_ma(good, 5.0)                     # a real root of about +0.5 1/s
    with pytest.warns(FitWarning, match="unstable .eigenvalue 0.4"):
        v = validate(unstable, other)
    assert any("diverges whatever the model's accuracy" in w for w in v.warnings)


def test_a_mode_that_grows_little_over_the_record_is_no_divergence(good, other):
    # s² + 3.7 s + 3.0 - Ma = 0 has the root +0.05 1/s: 1.8 times over the 12 s record
    slow = _with_ma(good, 0.05 ** 2 + 3.7 * 0.05 + TRUTH["Za"] * TRUTH["Mq"])
    assert sid.estimation.unstable_eigenvalue(slow.model_object.matrices()[0]) is not None
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        v = validate(slow, other)
    assert not any("unstable" in w for w in v.warnings)


# -- the gyro corrections of the estimate -----------------------------------------

@pytest.fixture(scope="module")
def gyro_records():
    """A 3-2-1-1 and a 1-1-2 whose q gyro reads 8 % high with a 0.004 rad/s bias."""
    recs = []
    for name, shape, seed in (("ident_g", "3-2-1-1", 21), ("val_g", "1-1-2", 22)):
        m = _record(name, shape, seed=seed)
        recs.append(m._with_columns({"q": m["q"] * 1.08 + 0.004}))
    return recs


def test_a_record_predicted_without_the_gyro_corrections_of_the_estimate_warns(
        model_file, gyro_records, tmp_path):
    ident, val = gyro_records
    gyro = {"lambda_q": 0.08, "b_q": 0.004}
    r = sid.estimate(ident, str(model_file), compat=gyro)
    assert r.info["compat"] == gyro
    back = sid.results.EstimationResult.from_json(r.to_json(tmp_path / "est.json"))
    assert back.info["compat"] == gyro
    for res in (r, back):
        with pytest.warns(sid.exceptions.CompatibilityWarning, match="corrected gyro q"):
            v = validate(res, val)
        assert any("uncorrected" in w for w in v.warnings)
    with warnings.catch_warnings():
        warnings.simplefilter("error", sid.exceptions.CompatibilityWarning)
        assert validate(back, val, compat=gyro).warnings == ()


def test_a_result_json_with_malformed_gyro_corrections_is_refused(good):
    d = good.to_dict()
    d["compat"] = {"lambda_q": "eight percent"}
    with pytest.raises(sid.InputError, match="'compat'"):
        sid.results.EstimationResult.from_dict(d)


@pytest.mark.parametrize("ma", [2000.0, 5000.0])    # huge but finite; beyond floating point
def test_a_prediction_that_overflows_is_refused_naming_the_record_and_the_eigenvalue(good,
                                                                                   other, ma):
    with pytest.raises(sid.EstimationError, match=r"val112: the prediction .* overflows "
                                                  r".*unstable, eigenvalue"):
        validate(_with_ma(good, ma), other)
    with pytest.raises(sid.EstimationError, match="initial-state response|prediction"):
        validate(_with_ma(good, ma), other, estimate_x0=True)


def test_validate_command_refuses_an_overflowing_prediction_in_one_line(good, other, tmp_path,
                                                                        capsys):
    est, rec, out = tmp_path / "boom.json", tmp_path / "val112.csv", tmp_path / "val.json"
    _with_ma(good, 5000.0).to_json(est)
    sid.io.write_maneuver(other, rec)
    capsys.readouterr()
    assert main(["validate", str(est), str(rec), "--json", str(out)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("sidlib validate: error:") and "overflows" in err[0]
    assert not out.exists()


def test_a_record_moving_at_its_start_is_told_the_flags_that_work_on_validate(good, tmp_path,
                                                                              capsys):
    # its warning named only sidlib estimate's --method tdoe --estimate-x0 STATE, which
    # validate does not take (an argparse error); validate's own flags are named now, and work
    est, rec = tmp_path / "good.json", tmp_path / "moving.csv"
    good.to_json(est)
    sid.io.write_maneuver(_record("moving", "1-1-2", seed=9, x0=(0.02, 0.1), start_s=0.0), rec)
    capsys.readouterr()
    assert main(["validate", str(est), str(rec)]) == 0
    err = capsys.readouterr().err
    assert "may not start at rest" in err and "sidlib validate --estimate-x0 --no-detrend" in err
    assert main(["validate", str(est), str(rec), "--estimate-x0", "--no-detrend"]) == 0
    assert "may not start at rest" not in capsys.readouterr().err
