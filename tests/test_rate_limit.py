"""Specification of the rate limit measured on a user's servo (sidlib.bench.measured_rate_limit,
``sidlib servo --rate-limit``): unbiased where the plateaus determine it, with a standard error
from their scatter; warned of where they are too short, and a lower bound where it does not bind.

The servos here are not the paper's (wn 40 and 120 rad/s, limits 300 and 400 deg/s).
"""

import dataclasses
import json
import warnings

import numpy as np
import pytest

import sidlib.bench
from sidlib.actuator import Servo
from sidlib.bench import (bench_sweep, fit_servo, frequency_response_estimate,
                          measured_rate_limit, servo_document)
from sidlib.exceptions import RecordWarning

from test_cli_servo import _bench, _servo_json

OWN = Servo(40.0, 0.6)
FAST = Servo(120.0, 0.7)


def _measure(truth, **sweep_kw):
    """The rate limit of bench runs of ``truth``, measured against its linear servo, silently."""
    sweep_kw = {"repeats": 2, "seed": 1} | sweep_kw
    runs = bench_sweep(truth, **sweep_kw)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        return measured_rate_limit(runs, servo=Servo(truth.wn_rad_s, truth.zeta))


@pytest.mark.parametrize("truth, sweep_kw", [
    # the linear demand only 10 % above the limit: plateaus of 3-5 samples (was 285.9, -4.7 %)
    (dataclasses.replace(OWN, rate_limit_dps=300.0), {"amplitude_deg": 11.0}),
    # a fast servo whose limit binds near 20 Hz, sampled at 100 Hz (was 373.6, -6.6 %)
    (dataclasses.replace(FAST, rate_limit_dps=400.0), {"amplitude_deg": 10.0, "f1_hz": 20.0}),
], ids=["barely-binding", "binding-at-high-frequency"])
def test_a_limit_that_binds_briefly_is_measured_without_bias(truth, sweep_kw):
    est = _measure(truth, **sweep_kw)
    R = truth.rate_limit_dps
    assert abs(est.rate_limit_dps - R) < 0.01 * R, est
    assert est.binding and est.measured and est.n_plateaus >= sidlib.bench.MIN_PLATEAUS
    assert abs(est.rate_limit_dps - R) < 3 * est.std_error_dps, est
    assert 0 < est.std_error_dps < 0.01 * R


def test_the_standard_error_is_the_scatter_of_the_estimate_over_noise_seeds():
    # a short Monte Carlo (benchmarks/rate_limit_montecarlo.py has the long one): 10 runs of
    # one sweep, each with its own noise, each measured on its own
    truth = dataclasses.replace(OWN, rate_limit_dps=300.0)
    runs = bench_sweep(truth, amplitude_deg=14.0, duration_s=10.0, noise_deg=0.5, repeats=10,
                       seed=1)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        est = [measured_rate_limit(r, servo=OWN) for r in runs]
    values = np.array([e.rate_limit_dps for e in est])
    se = np.array([e.std_error_dps for e in est])
    assert 0.5 < values.std(ddof=1) / se.mean() < 2.0, (values, se)
    assert abs(values.mean() - 300.0) < 3 * se.mean() / np.sqrt(len(est)), (values, se)


def test_more_noise_gives_a_larger_standard_error_and_a_longer_binding_limit_a_smaller_one():
    truth = dataclasses.replace(OWN, rate_limit_dps=300.0)
    quiet = _measure(truth, amplitude_deg=14.0, duration_s=10.0)
    noisy = _measure(truth, amplitude_deg=14.0, duration_s=10.0, noise_deg=0.5)
    longer = _measure(truth, amplitude_deg=20.0, duration_s=10.0)
    assert noisy.std_error_dps > 3 * quiet.std_error_dps
    assert longer.std_error_dps < quiet.std_error_dps


def test_a_limit_that_binds_too_briefly_to_measure_warns_what_to_do_and_stays_out_of_the_servo():
    # a 20 s sweep that reaches the limit on a single short plateau per run
    truth = dataclasses.replace(OWN, rate_limit_dps=300.0)
    runs = bench_sweep(truth, amplitude_deg=11.0, duration_s=20.0, repeats=2, seed=1)
    with pytest.warns(RecordWarning, match="too briefly to measure") as caught:
        est = measured_rate_limit(runs, servo=OWN)
    message = str(caught[0].message)
    for advice in ("larger amplitude", "higher frequency", "sample faster"):
        assert advice in message
    assert est.binding and not est.measured and est.n_plateaus < sidlib.bench.MIN_PLATEAUS
    assert np.isnan(est.std_error_dps)
    fit = fit_servo(frequency_response_estimate(bench_sweep(OWN, duration_s=20.0, seed=0)))
    doc = servo_document(fit, rate_limit=est)
    assert "rate_limit_dps" not in doc["servo"]
    assert doc["rate_limit"]["binding"] is True and doc["rate_limit"]["std_error_dps"] is None


def test_a_limit_that_does_not_bind_stays_a_warned_lower_bound_without_a_standard_error():
    truth = dataclasses.replace(OWN, rate_limit_dps=300.0)
    runs = bench_sweep(truth, amplitude_deg=5.0, duration_s=20.0, repeats=2, seed=1)
    with pytest.warns(RecordWarning, match="does not bind.*lower bound"):
        est = measured_rate_limit(runs, servo=OWN)
    assert not est.binding and not est.measured
    assert est.rate_limit_dps < 300.0 and np.isnan(est.std_error_dps)
    assert est.to_dict()["std_error_dps"] is None


def test_sidlib_servo_prints_and_writes_the_rate_limit_with_its_standard_error(tmp_path, capsys):
    truth = dataclasses.replace(OWN, rate_limit_dps=300.0)
    small = _bench(tmp_path, truth, "small", amplitude_deg=2.0, repeats=2)
    large = _bench(tmp_path, truth, "large", amplitude_deg=14.0, repeats=2, seed=1)
    doc, out, _ = _servo_json(capsys, tmp_path, small, "--rate-limit", *large)
    rate = doc["rate_limit"]
    assert list(rate)[:2] == ["rate_limit_dps", "std_error_dps"]
    assert 0 < rate["std_error_dps"] < 0.01 * 300.0
    assert abs(rate["rate_limit_dps"] - 300.0) < 3 * rate["std_error_dps"]
    assert doc["servo"]["rate_limit_dps"] == rate["rate_limit_dps"]
    line = next(s for s in out.splitlines() if s.startswith("rate limit:"))
    assert f"{rate['rate_limit_dps']:.4g} ± {rate['std_error_dps']:.2g} deg/s" in line
    assert json.loads((tmp_path / "servo.json").read_text()) == doc
