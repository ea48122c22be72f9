"""Specification of sidlib.bench on a user's own servo: what the bench data cannot support is
refused or warned of, never printed as a confident number.

The servos here are not the paper's (wn 30-120 rad/s, gains not 1, delays, limits).
"""

import dataclasses
import warnings

import numpy as np
import pytest
from numpy.testing import assert_allclose

from sidlib.actuator import Servo
from sidlib.bench import (EXCITATION_MARGIN, MAX_RESIDUAL_VARIANCE, MIN_PHASE_LAG_DEG,
                          bench_sweep, fit_servo, frequency_response_estimate,
                          measured_rate_limit)
from sidlib.exceptions import (EstimationError, FitWarning, IdentifiabilityWarning, ModelError,
                               RecordWarning)

OWN = Servo(40.0, 0.6)


def _fit(truth, fit_kw=None, **sweep_kw):
    sweep_kw = {"duration_s": 30.0, "seed": 0} | sweep_kw
    return fit_servo(frequency_response_estimate(bench_sweep(truth, **sweep_kw)),
                     **(fit_kw or {}))


def test_an_adequate_fit_of_a_users_servo_is_silent_and_its_residual_variance_is_near_one():
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        fit = _fit(OWN)
    assert_allclose(fit.params, [40.0, 0.6], rtol=2e-3)
    assert 0.3 < fit.residual_variance < 2.0
    assert fit.residual_variance == fit.cost / (2 * fit.n_freq - 2)


@pytest.mark.parametrize("case", ["gain 0.8 left at 1", "20 ms delay left out",
                                  "rate limit binding", "command in deg, output in rad"])
def test_a_model_that_does_not_fit_the_bench_data_warns(case):
    truth, sweep_kw, fit_kw = OWN, {}, {}
    if case == "gain 0.8 left at 1":
        truth = dataclasses.replace(OWN, gain=0.8)
    elif case == "20 ms delay left out":
        sweep_kw = {"delay_s": 0.02}
    elif case == "rate limit binding":
        truth, sweep_kw = dataclasses.replace(OWN, rate_limit_dps=300.0), {"amplitude_deg": 20.0}
    runs = bench_sweep(truth, duration_s=30.0, seed=0, **sweep_kw)
    fr = frequency_response_estimate(runs)
    if case == "command in deg, output in rad":
        cmd = np.stack([np.rad2deg(r.data["eta_cmd"].to_numpy()) for r in runs])
        out = np.stack([r.data["eta"].to_numpy() for r in runs])
        fr = frequency_response_estimate(cmd, out, 100.0)
    with pytest.warns(FitWarning, match="does not fit these data") as rec:
        fit = fit_servo(fr, **fit_kw)
    assert fit.residual_variance > MAX_RESIDUAL_VARIANCE
    msg = " ".join(str(w.message) for w in rec if w.category is FitWarning)
    assert f"{fit.residual_variance:.3g}" in msg
    if case == "gain 0.8 left at 1":
        assert "fit_gain=True" in msg
        # and the remedy it names gives the truth back, silently
        with warnings.catch_warnings():
            warnings.simplefilter("error")
            assert_allclose(fit_servo(fr, fit_gain=True).params, [40.0, 0.6, 0.8], rtol=2e-3)
    if case == "20 ms delay left out":
        assert "fit_delay=True" in msg


def test_a_parameter_on_its_bound_warns():
    # no delay on the bench: the fitted delay ends on its bound 0
    with pytest.warns(IdentifiabilityWarning, match="delay_s ended on its bound"):
        fit = _fit(OWN, fit_kw={"fit_delay": True})
    assert fit.delay_s < 1e-9
    # a real delay is measured, not pinned
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        fit = _fit(OWN, fit_kw={"fit_delay": True}, delay_s=0.005)
    assert_allclose(fit.delay_s, 0.005, atol=2e-4)


def test_the_committed_bench_runs_are_fitted_without_a_warning():
    import sidlib as sid

    runs = list(sid.datasets.load_campaign("hawk", axis="bench").values())
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        fit = fit_servo(frequency_response_estimate(runs), band_hz=(0.2, 8.0))
    assert fit.n_freq == 484                     # every frequency of the band is fitted


def test_a_single_record_warns_that_its_coherence_says_nothing():
    fr = frequency_response_estimate(bench_sweep(OWN, repeats=1, seed=0, duration_s=30.0))
    assert fr.n_averages == 1
    assert_allclose(fr.band((0.2, 8.0)).coherence, 1.0, atol=1e-9)
    with pytest.warns(RecordWarning, match="coherence is 1 by construction") as rec:
        fit_servo(fr)
    # its weights are arbitrary, so no misfit is judged from them
    assert not [w for w in rec if w.category is FitWarning]
    # Welch segments of the one record average, and say nothing of the kind
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        fit_servo(frequency_response_estimate(bench_sweep(OWN, repeats=1, seed=0),
                                              nperseg=1024))


def test_frequencies_beyond_what_the_sweep_excites_are_not_fitted_and_that_is_said():
    # a 120 rad/s (19 Hz) servo swept 0.1-3 Hz, fitted on the default 0.2-8 Hz
    fr = frequency_response_estimate(bench_sweep(Servo(120.0, 0.7), f1_hz=3.0, seed=0))
    with pytest.warns(RecordWarning, match="reaches beyond"):
        fit = fit_servo(fr, band_hz=(0.2, 8.0))
    band = fr.band((0.2, 8.0)).f_hz
    top = EXCITATION_MARGIN * 1.3 * 3.0          # the sweep's end, its leakage and the margin
    assert 0.9 * np.count_nonzero(band <= 3.0) < fit.n_freq <= np.count_nonzero(band <= top)
    # a linear sweep's thin lowest bins are within the margin: no warning, nothing left out
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        fit = fit_servo(frequency_response_estimate(
            bench_sweep(OWN, method="linear", seed=0, duration_s=30.0)), band_hz=(0.2, 8.0))
    assert fit.n_freq == frequency_response_estimate(
        bench_sweep(OWN, method="linear", seed=0, duration_s=30.0)).band((0.2, 8.0)).f_hz.size


def test_a_sweep_that_stops_well_below_the_servos_bandwidth_warns_of_extrapolation():
    fr = frequency_response_estimate(bench_sweep(Servo(120.0, 0.7), f1_hz=3.0, seed=0))
    with pytest.warns(IdentifiabilityWarning, match="extrapolated"):
        fit_servo(fr, band_hz=(0.2, 3.0))
    # data reaching a phase lag of MIN_PHASE_LAG_DEG (0.1-10 Hz sweep fitted to 8 Hz: 36 deg)
    # measure wn, though the servo's 19 Hz lies beyond them
    fr = frequency_response_estimate(bench_sweep(Servo(120.0, 0.7), seed=0))
    assert -fr.band((7.9, 8.0)).phase_deg[-1] > MIN_PHASE_LAG_DEG
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        assert_allclose(fit_servo(fr, band_hz=(0.2, 8.0)).params["wn_rad_s"], 120.0, rtol=5e-3)


# -- rate limit --------------------------------------------------------------------------------
def test_a_rate_limit_that_does_not_bind_is_reported_as_a_lower_bound_with_a_warning():
    truth = dataclasses.replace(OWN, rate_limit_dps=300.0)
    small = bench_sweep(truth, amplitude_deg=5.0, repeats=2, seed=1, duration_s=30.0)
    with pytest.warns(RecordWarning, match="does not bind.*lower bound"):
        est = measured_rate_limit(small, servo=OWN)
    assert not est.binding and est.rate_limit_dps < 0.6 * 300.0
    big = bench_sweep(truth, amplitude_deg=20.0, repeats=2, seed=1, duration_s=30.0)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        est = measured_rate_limit(big, servo=OWN)
    assert est.binding
    assert_allclose(est.rate_limit_dps, 300.0, rtol=0.03)


@pytest.mark.parametrize("which", ["both", "output", "command"])
def test_bench_data_in_degrees_given_as_rad_are_refused_by_the_rate_limit(which):
    runs = bench_sweep(dataclasses.replace(OWN, rate_limit_dps=300.0), amplitude_deg=5.0,
                       repeats=2, seed=1, duration_s=20.0)
    cmd = np.stack([r.data["eta_cmd"].to_numpy() for r in runs])
    out = np.stack([r.data["eta"].to_numpy() for r in runs])
    if which in ("both", "command"):
        cmd = np.rad2deg(cmd)
    if which in ("both", "output"):
        out = np.rad2deg(out)
    with pytest.raises(EstimationError, match="are these degrees"):
        measured_rate_limit(cmd, out, 100.0, servo=OWN)


def test_the_default_band_is_what_the_command_excites_not_the_papers():
    # a 120 rad/s servo logged at 200 Hz and swept to 40 Hz: the default band reaches past
    # its 19 Hz natural frequency (the paper's 0.2-8 Hz would not), below 0.8 of Nyquist
    runs = bench_sweep(Servo(120.0, 0.7), sample_rate_hz=200.0, f1_hz=40.0, seed=0,
                       duration_s=30.0)
    fr = frequency_response_estimate(runs)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        fit = fit_servo(fr)
        paper_band = fit_servo(fr, band_hz=(0.2, 8.0))
    lo, hi = fit.band_hz
    assert lo < 0.1 and 40.0 < hi <= 0.8 * 100.0
    assert fit.std_errors["wn_rad_s"] < 0.5 * paper_band.std_errors["wn_rad_s"]
    assert abs(fit.params["wn_rad_s"] - 120.0) < 4 * fit.std_errors["wn_rad_s"]
    # a 50 Hz log stops the default band at 0.8 of its 25 Hz Nyquist
    runs = bench_sweep(OWN, sample_rate_hz=50.0, f1_hz=24.0, seed=0, duration_s=30.0)
    assert fit_servo(frequency_response_estimate(runs)).band_hz[1] == pytest.approx(20.0)


def test_a_bench_simulation_needs_the_servo_it_simulates():
    # no default borrows the paper's servo: the Hawk's is PAPER_SERVO, asked for by name
    with pytest.raises(TypeError, match="servo"):
        bench_sweep(duration_s=10.0)
    with pytest.raises(ModelError, match="needs the servo on the bench"):
        bench_sweep(None, duration_s=10.0)
    run = bench_sweep(OWN, duration_s=10.0, repeats=1)[0]
    assert Servo.from_metadata(run.meta["truth"]) == OWN
