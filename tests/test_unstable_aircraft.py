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
"""

import warnings

import numpy as np
import pytest
from scipy import signal

import sidlib as sid
from sidlib.estimation.common import unstable_eigenvalue
from sidlib.exceptions import EstimationError, IdentifiabilityError
from short_period import SP_TOML, TRUTH, feedback_record, noisy_record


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
                       r".*contradicts it \(chi-squared .* on 5 parameters.*method='fem'"):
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
    with pytest.raises(EstimationError, match=r"unstable aircraft flown under feedback.*"
                       r"method='fem'.*information matrix is singular") as e:
        _quiet_estimate(m, model, method="tdoe")
    assert isinstance(e.value.__cause__, IdentifiabilityError)


def test_fem_fits_the_unstable_aircraft_tdoe_refuses(model):
    r = _quiet_estimate(feedback_record(0), model, method="fem", hold="zoh", bias=["alpha", "q"])
    assert abs(r.params["Ma"] - 5.0) < 3 * r.std_errors["Ma"]


def test_tdoe_keeps_its_fit_when_an_unstable_fdoe_start_agrees_with_it(model):
    # a stable aircraft at the stability boundary (root -0.0027 1/s), barely excited: fdoe's
    # fit is unstable by chance (+0.006 1/s, 8 of 40 seeds), tdoe starts from the nominal
    # values, ends stable within fdoe's bounds, and is kept
    truth = dict(TRUTH, Ma=2.99)
    t = np.arange(0, 20, 0.02)
    de = (sid.inputs.multistep("3-2-1-1", t, pulse_width_s=0.5, amplitude=0.003, start_s=1.0)
          - sid.inputs.multistep("3-2-1-1", t, pulse_width_s=0.5, amplitude=0.003, start_s=10.0))
    A = [[truth["Za"], 1.0], [truth["Ma"], truth["Mq"]]]
    y = signal.lsim((A, [[truth["Zde"]], [truth["Mde"]]], np.eye(2), np.zeros((2, 1))), de, t)[1]
    m = noisy_record(t, de, y, seed=0, input={"start_s": 1.0})
    first = _quiet_estimate(m, model, method="fdoe")
    assert unstable_eigenvalue(model.matrices(dict(first.params))[0]) is not None
    r = _quiet_estimate(m, model, method="tdoe")
    assert r.info["start"].startswith("nominal")
    for k, v in truth.items():
        assert abs(r.params[k] - v) < 3 * r.std_errors[k], k
