"""An open-loop unstable aircraft flown under feedback: no confident wrong answer.

The generic short period (``short_period.py``) with Ma = +5 (a real root of
+0.48 1/s), its elevator the pilot's 3-2-1-1 plus 0.8 times the measured
alpha, a gust on alpha' (:func:`short_period.feedback_record`).  The record is
bounded and ends at rest; the fitted model's open-loop response diverges.

* tdoe simulates open loop: from its stable nominal start it converges to a
  stable model far from the truth (Ma ~ 1 against 5, "more than 10 standard
  errors", sometimes with no warning).  The front end's fdoe start is
  unstable there, or stable only within its errors, and tdoe now refuses
  when its fit contradicts it, naming fem; a stable aircraft whose fdoe fit
  is unstable by chance (near the stability boundary) keeps its tdoe fit.
* fdoe and fdee fit such a record's unstable model, whose open-loop
  response diverges (time-domain R² -9e4): the warning says the model is
  unstable, which is right only for an unstable aircraft flown under
  feedback and wrong for a stable one (fdee's side minimum from a zero
  delay), gives the band's R² (and distrusts the estimates when that is
  poor), and names fem, since turbulence carried by the feedback biases both.
"""

import warnings

import numpy as np
import pytest
from scipy import signal

import sidlib as sid
from sidlib.estimation.common import unstable_eigenvalue
from sidlib.exceptions import EstimationError, FitWarning, IdentifiabilityError
from short_period import (SP_TOML, TRUTH, UNSTABLE_TRUTH, feedback_record, noisy_record,
                          state_feedback_record)


@pytest.fixture(scope="module")
def model():
    return sid.modelfile.model_from_toml(SP_TOML)


def _quiet_estimate(m, model, **kw):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return sid.estimate(m, model, **kw)


def test_tdoe_refuses_its_stable_fit_of_an_unstable_aircraft_flown_under_feedback(model):
    # seed 0: tdoe from the nominal values converged, stable, to Ma 2.7 +- 0.18 (truth 5) and
    # Zde 1.6 +- 0.08 (truth -0.15) with no warning (R² 0.58 and 0.86); fdoe's fit is
    # unstable (+0.70 1/s) and far from it
    m = feedback_record(0)
    with pytest.raises(EstimationError, match=r"fdoe fits this record with an unstable model"
                       r".*contradicts it \(chi-squared .* on 5 parameters.*method='fem'.*"
                       r"hold='zoh'"):
        _quiet_estimate(m, model, method="tdoe")


def test_tdoe_refuses_a_fit_that_leaves_an_fdoe_start_stable_only_within_its_errors(model):
    # seed 23: fdoe's fit is stable by 1 s.e. (-0.048 +- 0.052 1/s); tdoe started from it
    # and converged to Ma 2.9 +- 0.3 (truth 5), Zde 1.05 +- 0.10 (truth -0.15)
    m = feedback_record(23)
    with pytest.raises(EstimationError, match=r"fdoe's fit of this record is not clearly "
                       r"stable .*contradicts it.*method='fem'"):
        _quiet_estimate(m, model, method="tdoe")


def test_tdoe_names_the_cure_when_it_cannot_separate_the_parameters_of_an_unstable_record(model):
    # seed 1: from the nominal values the information matrix ends singular; the cure is
    # fem, not fixing parameters
    m = feedback_record(1)
    with pytest.raises(EstimationError, match=r"unstable aircraft, flown under feedback.*"
                       r"method='fem'.*information matrix is singular") as e:
        _quiet_estimate(m, model, method="tdoe")
    assert isinstance(e.value.__cause__, IdentifiabilityError)


def test_fem_fits_the_unstable_aircraft_tdoe_refuses(model):
    # the cure the messages name: fem with the controller's held input
    r = _quiet_estimate(feedback_record(0), model, method="fem", hold="zoh", bias=["alpha", "q"])
    for k, v in UNSTABLE_TRUTH.items():
        assert abs(r.params[k] - v) < 3 * r.std_errors_corrected[k], k


#: A stable aircraft at the stability boundary (root -0.0027 1/s).
NEUTRAL = dict(TRUTH, Ma=2.99)


def _neutral_record():
    """Barely excited (0.003 rad): fdoe's fit is unstable by chance (+0.006 1/s; 8 of 40 seeds)."""
    t = np.arange(0, 20, 0.02)
    de = (sid.inputs.multistep("3-2-1-1", t, pulse_width_s=0.5, amplitude=0.003, start_s=1.0)
          - sid.inputs.multistep("3-2-1-1", t, pulse_width_s=0.5, amplitude=0.003, start_s=10.0))
    A = [[NEUTRAL["Za"], 1.0], [NEUTRAL["Ma"], NEUTRAL["Mq"]]]
    B = [[NEUTRAL["Zde"]], [NEUTRAL["Mde"]]]
    y = signal.lsim((A, B, np.eye(2), np.zeros((2, 1))), de, t)[1]
    return noisy_record(t, de, y, seed=0, input={"start_s": 1.0})


def test_tdoe_keeps_its_fit_when_an_unstable_fdoe_start_agrees_with_it(model):
    # tdoe starts from the nominal values, ends stable within fdoe's bounds, and is kept
    m = _neutral_record()
    first = _quiet_estimate(m, model, method="fdoe")
    assert unstable_eigenvalue(model.matrices(dict(first.params))[0]) is not None
    r = _quiet_estimate(m, model, method="tdoe")
    assert r.info["start"].startswith("nominal")
    for k, v in NEUTRAL.items():
        assert abs(r.params[k] - v) < 3 * r.std_errors[k], k


def _fit_warnings(m, model, method):
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        r = sid.estimate(m, model, method=method)
    return r, [str(w.message) for w in caught if issubclass(w.category, FitWarning)]


@pytest.mark.parametrize("method", ["fdoe", "fdee"])
def test_a_right_unstable_fit_is_told_its_model_is_unstable_with_its_band_fit(model, method):
    # the fit is right (Ma 6 within 3 s.e.); its open-loop response diverges (R² -9e4): the
    # warning says the model is unstable and what that means, gives the band's R² (0.99-1.0)
    # and does not call the estimates untrustworthy
    r, msgs = _fit_warnings(state_feedback_record(), model, method)
    assert abs(r.params["Ma"] - 6.0) < 3 * r.std_errors["Ma"]
    assert len(msgs) == 1, msgs
    assert "the fitted model is unstable (eigenvalue 0.68" in msgs[0]
    assert "on the band it explains R²" in msgs[0] and "method='fem'" in msgs[0]
    assert "hold='zoh'" in msgs[0]            # fem with FOH on a held input: Mq 3-9 s.e. off
    assert "not to be trusted" not in msgs[0]
    assert min(st["r_squared"] for st in r.info["fit_band"].values()) > 0.98
    assert max(st["r_squared"] for st in r.info["fit"].values()) < -1e3   # time domain


def test_an_unstable_fit_that_explains_little_on_its_band_is_not_to_be_trusted(model):
    # fdee under the gust's feedback: the alpha equation's band R² 0.38 (Mq 9 s.e. off
    # over 30 seeds, benchmarks/unstable_feedback.py)
    r, msgs = _fit_warnings(feedback_record(1), model, "fdee")
    assert r.info["fit_band"]["alpha_dot"]["r_squared"] < 0.5
    assert len(msgs) == 1 and "fitted model is unstable" in msgs[0]
    assert "below 0.5 for alpha_dot: the estimates and standard errors are not to be " \
           "trusted" in msgs[0]


def test_an_unstable_fit_whose_response_overflows_is_warned_of(model):
    # a strong gust (0.1 rad/sqrt(s)): fdoe fits the feedback law's inverse (Za 59 +- 31, an
    # eigenvalue of +59 1/s; Mq -2.0 +- 0.1 against -2.5); its response overflows, R² NaN,
    # which used to pass without a word
    r, msgs = _fit_warnings(feedback_record(0, gust=0.1), model, "fdoe")
    assert not np.isfinite(r.info["fit"]["alpha"]["r_squared"])
    assert len(msgs) == 1 and "R² alpha overflows" in msgs[0] and "method='fem'" in msgs[0]


def test_a_side_minimum_of_a_stable_aircraft_is_still_warned_of():
    # the rig's pitch model from a zero delay: m_q > 0, band R² 0.78 (test_estimation.py's
    # test_fdee_converges_from_zero): the warning says such a fit is wrong for a stable aircraft
    m = sid.rig.simulate_maneuver("pitch", "3-2-1-1", seed=0)
    rig = sid.models.pitch_model(30.0)
    t, U, Z = sid.estimation.prepare_maneuver(
        m, rig, compat={"lambda_q": m.truth["lambda_q"], "b_q": m.truth["b_q"]})
    with pytest.warns(FitWarning, match=r"the fitted model is unstable .*explains little.*"
                      r"for a stable one this fit is wrong"):
        sid.estimation.fdee(t, U, Z, rig, delay_start="zero")


def test_a_slightly_unstable_fit_whose_response_follows_the_record_is_not_warned(model):
    # fdoe's +0.006 1/s root on the neutral record: the response stays close over 20 s
    r, msgs = _fit_warnings(_neutral_record(), model, "fdoe")
    assert unstable_eigenvalue(r.model_object.matrices()[0]) is not None
    assert not msgs and "fit_band" not in r.info
