"""Specification of sidlib.actuator: the servo of Eq. 13, its limits, its bench fit."""

import dataclasses

import control
import numpy as np
import pytest
from numpy.testing import assert_allclose

import sidlib as sid
from sidlib.actuator import PAPER_SERVO, Servo, surface_deflection
from sidlib.bench import (bench_signals, bench_sweep, fit_servo, frequency_response_estimate,
                          measured_rate_limit)
from sidlib.exceptions import EstimationError, ManeuverError, ModelError, RecordWarning

DEG = np.pi / 180


# -- the model -------------------------------------------------------------------------
def test_paper_servo_is_eq_13():
    w2, a1 = PAPER_SERVO.coefficients
    assert_allclose([w2, a1], [482.657, 29.432], rtol=1e-12)
    assert_allclose(PAPER_SERVO.wn_rad_s, 21.969, atol=1e-3)     # "approximately 22 rad/s"
    tf = PAPER_SERVO.transfer_function()
    assert_allclose(tf.num[0][0], [482.657], rtol=1e-12)
    assert_allclose(tf.den[0][0], [1.0, 29.432, 482.657], rtol=1e-12)
    f = np.array([0.5, 3.5, 8.0])
    assert_allclose(PAPER_SERVO.frequency_response(f),
                    tf(2j * np.pi * f), rtol=1e-12)


def test_servo_validates_its_parameters():
    with pytest.raises(ModelError):
        Servo(wn_rad_s=-1.0, zeta=0.7)
    with pytest.raises(ModelError):
        Servo(22.0, 0.67, rate_limit_dps=0.0)


def test_no_servo_parameter_defaults_to_the_paper():
    # a user's servo never silently gets the Hawk's dynamics: wn and zeta are theirs to give
    with pytest.raises(TypeError, match="wn_rad_s"):
        Servo()
    with pytest.raises(TypeError, match="zeta"):
        Servo(30.0, rate_limit_dps=100.0)
    limited = dataclasses.replace(PAPER_SERVO, rate_limit_dps=100.0)   # the paper's, asked for
    assert (limited.wn_rad_s, limited.zeta, limited.rate_limit_dps) == (
        PAPER_SERVO.wn_rad_s, PAPER_SERVO.zeta, 100.0)


@pytest.mark.parametrize("servo", [PAPER_SERVO, Servo(15.0, 0.4, gain=0.8),
                                   dataclasses.replace(PAPER_SERVO, rate_limit_dps=1e4,
                                                       position_limit_deg=90.0)])
def test_small_amplitude_simulation_equals_python_control(servo):
    t = np.arange(0, 5, 0.01)
    cmd = 1 * DEG * np.sin(2 * np.pi * 1.7 * t) * np.exp(-0.2 * t)
    r = control.forced_response(servo.transfer_function(), t, cmd)
    assert_allclose(servo.simulate(t, cmd), r.outputs, atol=1e-12)


def test_unlimited_step_response_matches_the_second_order_closed_form():
    t = np.arange(0, 1, 0.001)
    d = PAPER_SERVO.simulate(t, np.full(t.size, 1.0)) - 1.0        # at rest at cmd[0]
    assert_allclose(d, 0.0, atol=1e-12)
    wn, z = PAPER_SERVO.wn_rad_s, PAPER_SERVO.zeta
    wd = wn * np.sqrt(1 - z ** 2)
    step = np.where(t >= 0.1, 1.0, 0.0)
    d = PAPER_SERVO.simulate(t, step)
    # the sampled step ramps over the sample before t = 0.1 s (first-order
    # hold): to second order a step at the middle of that ramp
    ts = np.clip(t - 0.0995, 0, None)
    exact = 1 - np.exp(-z * wn * ts) * (np.cos(wd * ts) + z / np.sqrt(1 - z ** 2)
                                        * np.sin(wd * ts))
    assert_allclose(d, exact, atol=1e-4)


def test_rate_limit_binds_at_exactly_the_limit():
    servo = dataclasses.replace(PAPER_SERVO, rate_limit_dps=150.0)
    t = np.arange(0, 2, 0.01)
    cmd = 20 * DEG * (t > 0.5)
    d = servo.simulate(t, cmd)
    rate = np.rad2deg(np.diff(d)) / 0.01
    assert_allclose(np.abs(rate).max(), 150.0, rtol=1e-9)
    assert (np.abs(rate) > 149.99).sum() >= 5           # it binds for a while
    assert_allclose(d[-1], 20 * DEG, rtol=1e-3)         # and still gets there
    # a slow ramp stays linear
    lin = PAPER_SERVO.simulate(t, 2 * DEG * np.sin(t))
    assert_allclose(servo.simulate(t, 2 * DEG * np.sin(t)), lin, atol=1e-12)


def test_position_limit_binds_at_exactly_the_limit():
    servo = dataclasses.replace(PAPER_SERVO, position_limit_deg=10.0)
    t = np.arange(0, 2, 0.01)
    d = servo.simulate(t, 15 * DEG * np.sin(2 * np.pi * 1.0 * t))
    assert_allclose(np.abs(d).max(), 10 * DEG, rtol=1e-12)
    assert (np.abs(d) >= 10 * DEG - 1e-12).sum() >= 10


def test_linkage_gain_scales_the_deflection_and_limits_act_on_the_surface():
    t = np.arange(0, 2, 0.01)
    cmd = 5 * DEG * (t > 0.2)
    d = dataclasses.replace(PAPER_SERVO, gain=0.6).simulate(t, cmd)
    assert_allclose(d[-1], 3 * DEG, rtol=1e-6)
    d = dataclasses.replace(PAPER_SERVO, gain=2.0, position_limit_deg=8.0).simulate(t, cmd)
    assert_allclose(d[-1], 8 * DEG, rtol=1e-12)


def test_simulate_accepts_several_records():
    t = np.arange(0, 1, 0.01)
    cmd = np.stack([DEG * np.sin(5 * t), 2 * DEG * np.sin(5 * t)])
    d = dataclasses.replace(PAPER_SERVO, rate_limit_dps=500.0).simulate(t, cmd)
    assert d.shape == cmd.shape
    assert_allclose(d[1], 2 * d[0], rtol=1e-9, atol=1e-15)


# -- metadata and deflections from commands ------------------------------------------------
def test_metadata_round_trip_and_errors():
    s = Servo(20.0, 0.7, gain=1.1, rate_limit_dps=300.0, position_limit_deg=25.0)
    assert Servo.from_metadata(s.to_metadata()) == s
    assert Servo.from_metadata({"wn": 22.0, "zeta": 0.67}) == Servo(22.0, 0.67)
    with pytest.raises(ManeuverError, match="wn"):
        Servo.from_metadata({"zeta": 0.7})
    with pytest.raises(ManeuverError):
        Servo.from_metadata({"wn": "fast", "zeta": 0.7})


def _maneuver(actuator=None):
    t = np.arange(0, 3, 0.01)
    cols = {"eta_cmd": 4 * DEG * (t > 1), "zeta_cmd": 2 * DEG * (t > 1.5),
            "q": 0 * t, "theta": 0 * t}
    meta = {} if actuator is None else {"actuator": actuator}
    return sid.Maneuver.from_arrays(t, cols, axis="pitch", airspeed_mps=30.0, **meta)


def test_surface_deflection_uses_the_sidecar_actuator():
    m = _maneuver({"wn": 30.0, "zeta": 0.7, "gain": 0.5, "rate_limit_dps": 20.0,
                   "position_limit_deg": None})
    d = surface_deflection(m)
    assert list(d.columns) == ["eta", "zeta"]
    assert d.index.equals(m.data.index)
    rate = np.rad2deg(np.diff(d["eta"].to_numpy())) / 0.01
    assert_allclose(np.abs(rate).max(), 20.0, rtol=1e-9)
    assert_allclose(d["eta"].iloc[-1], 2 * DEG, rtol=1e-3)


def test_surface_deflection_per_surface_metadata_and_no_silent_paper_servo():
    both = {"eta": {"wn": 22.0, "zeta": 0.7, "gain": 2.0}, "zeta": {"wn": 22.0, "zeta": 0.7}}
    m = _maneuver(both)
    d = surface_deflection(m)
    assert_allclose(d["eta"].iloc[-1], 8 * DEG, rtol=1e-4)
    # a surface without a servo in the sidecar is an error, never the paper's Eq. 13
    with pytest.raises(sid.ManeuverError, match="no actuator model for zeta_cmd"):
        surface_deflection(_maneuver({"eta": both["eta"]}))
    with pytest.raises(sid.ManeuverError, match="no actuator model for eta_cmd"):
        surface_deflection(_maneuver())
    with pytest.raises(sid.ManeuverError, match="no actuator model for zeta_cmd"):
        surface_deflection(_maneuver(), servo={"eta": PAPER_SERVO})
    # ... unless asked for
    t = m.data.index.to_numpy()
    asked = surface_deflection(_maneuver(), servo=PAPER_SERVO, hold="linear")
    assert_allclose(asked["eta"], PAPER_SERVO.simulate(t, m.data["eta_cmd"].to_numpy()))
    explicit = surface_deflection(m, servo=dataclasses.replace(PAPER_SERVO, gain=3.0))
    assert_allclose(explicit["eta"].iloc[-1], 12 * DEG, rtol=1e-4)


def test_held_commands_drive_the_servo_from_their_sample_instant():
    # A digital link holds command n over [t_n, t_n+1): the deflection is the
    # servo's response to a true step at the first non-zero sample, whereas
    # linear interpolation starts the step half a sample early.
    m = _maneuver()
    t = m.data.index.to_numpy()
    cmd = m.data["eta_cmd"].to_numpy()
    t_step = t[np.flatnonzero(cmd)[0]]
    fine = np.arange(0, 3, 1e-4)
    exact = np.interp(t, fine, PAPER_SERVO.simulate(fine, 4 * DEG * (fine >= t_step - 1e-9)))
    held = surface_deflection(m, PAPER_SERVO)["eta"].to_numpy()
    linear = surface_deflection(m, PAPER_SERVO, hold="linear")["eta"].to_numpy()
    assert_allclose(held, exact, atol=2e-3 * 4 * DEG)
    assert np.abs(linear - exact).max() > 10 * np.abs(held - exact).max()
    with pytest.raises(sid.ModelError, match="hold"):
        surface_deflection(m, PAPER_SERVO, hold="cubic")


def test_surface_deflection_needs_a_command():
    t = np.arange(0, 1, 0.01)
    m = sid.Maneuver.from_arrays(t, {"eta": 0 * t, "q": 0 * t, "theta": 0 * t},
                                 axis="pitch", airspeed_mps=30.0)
    with pytest.raises(ManeuverError, match="command"):
        surface_deflection(m)


# -- bench runs --------------------------------------------------------------------------------
@pytest.fixture(scope="module")
def paper_bench():
    return bench_sweep(PAPER_SERVO, repeats=3, seed=0)


def test_bench_runs_are_reproducible_maneuvers(paper_bench):
    again = bench_sweep(PAPER_SERVO, repeats=3, seed=0)
    assert [r.axis for r in paper_bench] == ["bench"] * 3
    assert_allclose(paper_bench[2].data["eta"], again[2].data["eta"], atol=0)
    cmd, out, fs = bench_signals(paper_bench)
    assert fs == 100.0 and cmd.shape == out.shape == (3, 6201)
    assert_allclose(cmd[0], cmd[1], atol=0)                   # same sweep ...
    assert np.abs(out[0] - out[1]).max() > 0                  # ... different noise
    assert_allclose(np.rad2deg(np.std(out[0] - out[1])), 0.05 * np.sqrt(2), rtol=0.05)
    assert paper_bench[0].meta["input"]["shape"] == "sweep"
    assert Servo.from_metadata(paper_bench[0].actuator) == PAPER_SERVO


def test_bench_sweep_rejects_a_sweep_above_nyquist():
    with pytest.raises(ModelError, match="Nyquist"):
        bench_sweep(PAPER_SERVO, f1_hz=60.0)


def test_bench_sweep_rejects_a_negative_noise_level():
    # it was taken as its absolute value: a noise of -0.1 deg gave the fit of 0.1 deg
    with pytest.raises(ModelError, match="noise_deg >= 0"):
        bench_sweep(PAPER_SERVO, noise_deg=-0.1, duration_s=5.0, repeats=1)


@pytest.mark.parametrize("band", [(0.2, 80.0), (0.0, 8.0), (8.0, 0.2)])
def test_fit_band_above_nyquist_or_malformed_is_refused_not_cut_to_the_data(paper_bench, band):
    fr = frequency_response_estimate(paper_bench)
    with pytest.raises(sid.InputError, match="band_hz"):
        fit_servo(fr, band_hz=band)


def test_noise_free_frequency_response_is_eq_13():
    runs = bench_sweep(PAPER_SERVO, repeats=2, seed=0, noise_deg=0.0)
    fr = frequency_response_estimate(runs).band((0.2, 9.0))
    assert_allclose(fr.H, PAPER_SERVO.frequency_response(fr.f_hz), rtol=2e-3)
    assert_allclose(fr.coherence, 1.0, atol=1e-9)


def test_coherence_drops_where_noise_dominates(paper_bench):
    cmd, out, fs = bench_signals(paper_bench)
    fr = frequency_response_estimate(cmd, out, fs)
    assert fr.n_averages == 3
    inside = fr.band((0.5, 8.0)).coherence
    outside = fr.band((20.0, 45.0)).coherence                # not excited by the sweep
    assert inside.min() > 0.95
    assert np.median(outside) < 0.8
    # Welch segments are allowed and average more
    assert frequency_response_estimate(cmd, out, fs, nperseg=1024).n_averages > 3
    with pytest.raises(EstimationError):
        frequency_response_estimate(cmd, out[:2], fs)


def test_fit_recovers_eq_13_within_the_issue_tolerances(paper_bench):
    """Issue 3: wn within 1 %, zeta within 2 % of 482.657/(s²+29.432s+482.657)."""
    fit = fit_servo(frequency_response_estimate(paper_bench), band_hz=(0.2, 8.0))
    s = fit.summary(truth=PAPER_SERVO)
    assert fit.converged
    error_pct = 100 * (s["estimate"] - s["truth"]) / s["truth"]
    assert abs(error_pct["wn_rad_s"]) < 1.0
    assert abs(error_pct["zeta"]) < 2.0
    assert abs(error_pct["wn2"]) < 2.0
    assert abs(error_pct["two_zeta_wn"]) < 2.0
    # the estimate is honest: truth within 4 standard errors
    for k in ("wn_rad_s", "zeta"):
        assert abs(s.loc[k, "error_in_se"]) < 4
    assert_allclose(s["error_in_se"], (s["estimate"] - s["truth"]) / s["std_error"])
    assert list(s.columns) == ["estimate", "std_error", "pct_error", "unit", "truth",
                               "error_in_se"]
    assert s.index.name == "parameter"
    assert list(s["unit"]) == ["rad/s", "-", "rad^2/s^2", "rad/s"]
    assert fit.servo == Servo(fit.params["wn_rad_s"], fit.params["zeta"])


def test_fit_of_a_different_servo_with_delay_and_gain():
    truth = Servo(wn_rad_s=35.0, zeta=0.5, gain=0.8)
    runs = bench_sweep(truth, repeats=3, seed=3, delay_s=0.02, f1_hz=12.0)
    fit = fit_servo(frequency_response_estimate(runs), band_hz=(0.2, 10.0),
                    fit_delay=True, fit_gain=True)
    assert_allclose(fit.params["wn_rad_s"], 35.0, rtol=0.01)
    assert_allclose(fit.params["zeta"], 0.5, rtol=0.02)
    assert_allclose(fit.params["gain"], 0.8, rtol=0.01)
    assert_allclose(fit.delay_s, 0.02, atol=1e-3)
    assert fit.corr.shape == (4, 4)


def test_fit_needs_coherent_frequencies(paper_bench):
    fr = frequency_response_estimate(paper_bench)
    with pytest.raises(EstimationError, match="coherence"):
        fit_servo(fr, band_hz=(30.0, 40.0), min_coherence=0.99)


def test_measured_rate_limit_in_a_large_amplitude_sweep():
    servo = dataclasses.replace(PAPER_SERVO, rate_limit_dps=200.0)
    runs = bench_sweep(servo, amplitude_deg=20.0, repeats=2, duration_s=40.0, seed=2)
    est = measured_rate_limit(runs, servo=PAPER_SERVO)
    assert est.binding
    assert_allclose(est.rate_limit_dps, 200.0, rtol=0.03)
    assert est.linear_peak_dps > 1.3 * 200.0
    assert_allclose(float(est), est.rate_limit_dps)
    assert est.servo == PAPER_SERVO
    # no limit: the rate the linear servo reaches, and not binding
    free = measured_rate_limit(bench_sweep(PAPER_SERVO, amplitude_deg=20.0, repeats=2,
                                           duration_s=40.0, seed=2), servo=PAPER_SERVO)
    assert not free.binding
    assert free.rate_limit_dps > 250.0


def test_measured_rate_limit_judges_the_servo_by_the_model_it_is_given():
    # another aircraft's servo (16 rad/s, 120 deg/s): its own linear model says what the
    # command demands and when the servo is on its limit; another servo's model mistimes the
    # plateaus the limit is fitted on, and that is said
    own = Servo(16.0, 0.7, rate_limit_dps=120.0)
    runs = bench_sweep(own, amplitude_deg=20.0, repeats=2, duration_s=40.0, seed=3)
    est = measured_rate_limit(runs, servo=dataclasses.replace(own, rate_limit_dps=None))
    assert_allclose(est.rate_limit_dps, 120.0, rtol=0.03)
    assert est.binding and not est.servo.limited
    assert est.linear_peak_dps < 250.0
    with pytest.warns(RecordWarning, match="not this servo's"):
        hawk = measured_rate_limit(runs, servo=PAPER_SERVO)
    assert hawk.linear_peak_dps > 300.0
    # a slow servo (12 rad/s) whose own demand barely reaches its 150 deg/s: the limit does
    # not bind, which the Hawk's faster servo, taken as its model, would contradict
    slow = Servo(12.0, 0.8, rate_limit_dps=150.0)
    runs = bench_sweep(slow, amplitude_deg=20.0, repeats=2, duration_s=40.0, seed=3)
    assert not measured_rate_limit(runs, servo=dataclasses.replace(slow, rate_limit_dps=None)
                                   ).binding
    assert measured_rate_limit(runs, servo=PAPER_SERVO).binding
    with pytest.raises(TypeError, match="servo"):
        measured_rate_limit(runs)
    with pytest.raises(EstimationError, match="servo="):
        measured_rate_limit(runs, servo=None)


@pytest.mark.slow
def test_fit_standard_errors_agree_with_monte_carlo_scatter():
    est, se = [], []
    for seed in range(30):
        fit = fit_servo(frequency_response_estimate(
            bench_sweep(PAPER_SERVO, repeats=3, seed=seed, noise_deg=0.2)))
        est.append(fit.params.to_numpy())
        se.append(fit.std_errors.to_numpy())
    est, se = np.array(est), np.array(se)
    scatter = est.std(axis=0, ddof=1)
    assert_allclose(se.mean(axis=0), scatter, rtol=0.45)
    bias = est.mean(axis=0) - [PAPER_SERVO.wn_rad_s, PAPER_SERVO.zeta]
    assert np.all(np.abs(bias) < 4 * scatter / np.sqrt(len(est)))


# -- plots -----------------------------------------------------------------------------------
def test_actuator_plots_return_figures(paper_bench):
    import matplotlib.figure
    import sidlib.plotting as splt

    fr = frequency_response_estimate(paper_bench)
    fit = fit_servo(fr)
    for fig in (splt.plot_bench_runs(paper_bench, t_range_s=(0, 10)),
                splt.plot_frequency_response(fr, fit),
                splt.plot_rate_limit(paper_bench, servo=PAPER_SERVO)):
        assert isinstance(fig, matplotlib.figure.Figure)
    with pytest.raises(TypeError, match="servo="):
        splt.plot_rate_limit(paper_bench)
    assert len(splt.plot_frequency_response(fr).axes) == 3
    assert "[Hz]" in splt.plot_frequency_response(fr).axes[2].get_xlabel()
    with pytest.raises(TypeError, match="unexpected"):
        splt.plot_bench_runs(paper_bench, colour="r")


def test_from_metadata_builds_an_entrys_servo_once_and_refuses_a_bad_entry_every_time():
    meta = {"wn": 40.0, "zeta": 0.7, "rate_limit_dps": None}
    one = Servo.from_metadata(meta)
    assert Servo.from_metadata(dict(meta)) is one and one == Servo(40.0, 0.7)
    assert Servo.from_metadata({**meta, "wn": 41.0}).wn_rad_s == 41.0
    assert Servo.from_metadata({**meta, "note": ["bench 3"]}) == one     # unhashable: built
    for _ in range(2):
        with pytest.raises(ManeuverError, match="needs 'wn'"):
            Servo.from_metadata({"zeta": 0.7})
