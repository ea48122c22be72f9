"""The virtual rig: sensors, dynamics, vibration, limits, sidecar and the committed campaign."""

import json
import math
import pathlib
import warnings

import numpy as np
import pytest
from numpy.testing import assert_allclose, assert_array_equal
from scipy.integrate import cumulative_trapezoid

import sidlib as sid
from sidlib import rig
from sidlib.exceptions import ModelError, SaturationWarning, SidlibError
from sidlib.hawk import TABLE2_ESTIMATES as HAWK_TRUTH

DATA = pathlib.Path(__file__).resolve().parents[1] / "data" / "hawk"
LSB_DPS = 300.0 / 2 ** 16
CLEAN_IMU = sid.imu.IMU(gyro_errors={}, gyro_noise_dps=0.0, attitude_reference_noise_deg=0.0)


def _t(n=1200, fs=100.0):
    return np.arange(n) / fs


def _step(amplitude_deg, n=1200, start=100):
    return np.deg2rad(np.where(np.arange(n) >= start, amplitude_deg, 0.0))


def _spectrum(x, dt):
    f = np.fft.rfftfreq(x.size, dt)
    return f, np.abs(np.fft.rfft(x - x.mean())) * dt


def _band(f, X, lo, hi):
    return X[(f >= lo) & (f < hi)].mean()


def _fit_gyro(rate, att, t):
    """Least-squares lambda, b from att(t) = att0 + (int rate dt - b t) / (1 + lambda)."""
    X = np.column_stack([cumulative_trapezoid(rate, t, initial=0.0), -t, np.ones_like(t)])
    c, *_ = np.linalg.lstsq(X, att, rcond=None)
    lam = 1.0 / c[0] - 1.0
    return lam, c[1] * (1.0 + lam)


@pytest.fixture(scope="module")
def pitch_3211():
    return rig.simulate_maneuver("pitch", "3-2-1-1", seed=0)


# -- IMU ----------------------------------------------------------------------

def test_table1_defaults_are_the_papers():
    assert sid.hawk.TABLE1_GYRO_ERRORS == {"lambda_p": 0.1254, "b_p": 0.0048, "lambda_q": 0.0273,
                                      "b_q": -0.0030, "lambda_r": -0.0723, "b_r": -0.0088}
    assert sid.imu.IMU().gyro_errors == sid.hawk.TABLE1_GYRO_ERRORS


@pytest.mark.parametrize("bad", [{"gyro_noise_dps": -1.0}, {"attitude_reference_noise_deg": -0.5},
                                 {"gyro_range_dps": 0.0}, {"sample_rate_hz": 0.0}])
def test_imu_refuses_a_negative_noise_or_a_non_positive_size(bad):
    # a negative gyro noise was taken as its absolute value
    with pytest.raises(sid.ModelError, match=next(iter(bad))):
        sid.imu.IMU(**bad)


def test_gyro_applies_eq12_scale_factor_and_bias_to_within_one_lsb():
    imu = sid.imu.IMU(gyro_noise_dps=0.0)
    true = np.deg2rad(np.array([[-80.0, 0.0, 40.0], [10.0, 0.0, -25.0], [60.0, 0.0, -5.0]]))
    lam = np.array([0.1254, 0.0273, -0.0723])[:, None]
    b = np.array([0.0048, -0.0030, -0.0088])[:, None]
    assert_allclose(np.rad2deg(imu.measure_rates(true)), np.rad2deg((1 + lam) * true + b),
                    rtol=0, atol=LSB_DPS / 2 + 1e-12)


def test_gyro_output_is_16_bit_quantised_over_150_dps():
    imu = sid.imu.IMU()
    assert_allclose(imu.lsb_dps, 300.0 / 65536, rtol=1e-15)
    x = np.deg2rad(np.linspace(-120, 120, 1001))
    codes = np.rad2deg(imu.quantise_rates(x)) / imu.lsb_dps
    assert_allclose(codes, np.round(codes), rtol=0, atol=1e-9)
    on_code = 218 * LSB_DPS                      # about 1 deg/s
    y = np.rad2deg(imu.quantise_rates(np.deg2rad([on_code - 0.4 * LSB_DPS, on_code,
                                                  on_code + 0.4 * LSB_DPS])))
    assert_allclose(y, on_code, rtol=0, atol=1e-12)


def test_gyro_saturates_at_exactly_plus_minus_150_dps():
    imu = sid.imu.IMU(gyro_errors={}, gyro_noise_dps=0.0)
    y = np.rad2deg(imu.measure_rates(np.deg2rad(np.array([[200.0], [-151.0], [149.0]]))))
    assert_allclose(y[:, 0], [150.0, -150.0, 149.0], rtol=0, atol=LSB_DPS)
    assert y[0, 0] == 150.0 and y[1, 0] == -150.0


def test_a_saturating_maneuver_warns_and_its_file_is_flagged_by_the_reader(tmp_path):
    with pytest.warns(SaturationWarning, match="saturated at ±150 deg/s"):
        m = rig.simulate_maneuver("roll", "doublet", amplitude_deg=8.0, seed=0)
    assert np.rad2deg(m["p"]).min() == -150.0 or np.rad2deg(m["p"]).max() == 150.0
    csv, js = sid.write_maneuver(m, tmp_path / "sat.csv", float_format="%.6f")
    # the rig is the Hawk's: its sidecar declares the IMU's range, the reader judges by it
    assert json.loads(js.read_text())["gyro_range_dps"] == 150.0
    with pytest.warns(SaturationWarning, match=r"saturated gyro sample\(s\) at ±150 deg/s"):
        sid.read_maneuver(csv)


def test_gyro_noise_has_the_documented_rms():
    noise = sid.imu.IMU().gyro_noise(200_000, np.random.default_rng(1))
    assert_allclose(np.rad2deg(noise.std(axis=1)), 0.35, rtol=0.01)


def test_complementary_filter_is_exact_for_exact_increments_and_reference():
    t = _t(500)
    truth = 0.2 * np.sin(2 * np.pi * 0.7 * t)
    d = np.diff(truth, prepend=truth[0])
    est = sid.imu.complementary_filter(d, truth, dt_s=0.01, time_constant_s=1.0)
    assert_allclose(est, truth, rtol=0, atol=1e-14)


def test_complementary_filter_follows_the_reference_at_low_frequency():
    # a gyro bias of 1 deg/s on the increments settles to a steady offset
    # of bias * T, instead of the drift bias * t of pure integration
    n, dt, tau = 4000, 0.01, 1.0
    d = np.full(n, np.deg2rad(1.0) * dt)
    est = sid.imu.complementary_filter(d, np.zeros(n), dt_s=dt, time_constant_s=tau)
    assert_allclose(np.rad2deg(est[-1]), 1.0 * tau, rtol=1e-6)       # 1 deg, not 40 deg


def test_attitudes_are_nearly_error_free_and_do_not_inherit_gyro_errors():
    f = rig.fly("pitch", _step(1.0), seed=3)
    err = np.rad2deg(f.attitudes_rad - f.true_attitudes_rad)
    assert np.all(err.std(axis=1) < 0.08)          # ~0.04 deg rms
    assert np.all(np.abs(err).max(axis=1) < 0.3)
    assert np.all(np.abs(err.mean(axis=1)) < 0.05)  # no bias drift (b_r alone: 6 deg in 12 s)


@pytest.mark.parametrize("axis, shape, gyro, att", [
    ("pitch", "3-2-1-1", "q", "theta"), ("yaw", "3-2-1-1", "r", "psi"),
    ("roll", "doublet", "p", "phi")])
def test_attitudes_are_consistent_with_true_scale_rates_so_table1_is_recoverable(
        axis, shape, gyro, att):
    m = rig.simulate_maneuver(axis, shape, seed=5)
    lam, b = _fit_gyro(m[gyro], m[att], m.t)
    assert_allclose(lam, sid.hawk.TABLE1_GYRO_ERRORS[f"lambda_{gyro}"], atol=0.012)
    assert_allclose(b, sid.hawk.TABLE1_GYRO_ERRORS[f"b_{gyro}"], atol=6e-4)


# -- dynamics ---------------------------------------------------------------

def test_pitch_step_settles_at_the_closed_form_attitude():
    p = HAWK_TRUTH["pitch"]
    f = rig.fly("pitch", _step(1.0), seed=0, imu=CLEAN_IMU, vibration=False, background=False)
    theta_ss = -p["m_eta"] / (p["m_w"] * p["V_T"])          # rad per deg of elevator
    assert_allclose(f.true_attitudes_rad[1, -1], theta_ss, rtol=1e-3)
    assert_allclose(f.attitudes_rad[1, -1], theta_ss, rtol=2e-3)
    assert abs(f.true_rates_rad_s[1, -1]) < 1e-4


def test_yaw_step_settles_at_the_closed_form_heading():
    p = HAWK_TRUTH["yaw"]
    f = rig.fly("yaw", _step(1.0), seed=0, imu=CLEAN_IMU, vibration=False, background=False)
    psi_ss = p["n_zeta"] / (p["n_v"] * p["V_T"])            # psi = -v/V, v = -n_zeta/n_v
    assert_allclose(f.true_attitudes_rad[2, -1], psi_ss, rtol=2e-3)


def test_roll_rate_settles_at_minus_l_xi_over_l_p():
    p = HAWK_TRUTH["roll"]
    f = rig.fly("roll", _step(0.02, n=400), seed=0, imu=CLEAN_IMU, vibration=False,
                background=False)
    assert_allclose(f.true_rates_rad_s[0, -1], -p["l_xi"] / p["l_p"] * 0.02, rtol=1e-3)


@pytest.mark.parametrize("axis, row", [("pitch", 1), ("yaw", 2), ("roll", 0)])
def test_response_starts_after_the_transmission_delay(axis, row):
    tau = {"pitch": 0.3125, "yaw": 0.2847, "roll": 0.2009}[axis]
    f = rig.fly(axis, _step(0.2, n=300), seed=0, vibration=False, background=False)
    t = f.t_s
    r = f.true_rates_rad_s[row]
    assert np.all(r[t < 1.0 + tau - 1e-9] == 0.0)
    assert np.abs(r[(t > 1.0 + tau + 0.02) & (t < 1.0 + tau + 0.2)]).min() > 0


def test_true_kinematics_are_the_linear_eqs_9_to_11():
    f = rig.fly("roll", np.deg2rad(np.where((_t() > 1) & (_t() < 1.15), 3.0, 0.0)),
                seed=2, vibration=False)
    t = f.t_s
    for i in range(3):
        recon = f.true_attitudes_rad[i, 0] + cumulative_trapezoid(
            f.true_rates_rad_s[i], t, initial=0.0)
        assert_allclose(np.rad2deg(recon), np.rad2deg(f.true_attitudes_rad[i]), rtol=0,
                        atol=0.02)


def test_rig_stop_holds_roll_at_30_deg_and_warns():
    with pytest.warns(SaturationWarning, match="rig stop"):
        f = rig.fly("roll", _step(0.2), seed=0, imu=CLEAN_IMU, vibration=False,
                    background=False)
    phi = np.rad2deg(f.true_attitudes_rad[0])
    assert phi.min() == pytest.approx(-30.0, abs=1e-9)
    assert np.all(np.abs(phi) <= 30.0 + 1e-9)
    held = np.abs(phi) >= 30.0 - 1e-9
    assert f.rig_stop["roll"] == held.sum() > 100
    assert np.all(f.true_rates_rad_s[0, held][1:] == 0.0)


def test_default_maneuvers_stay_inside_the_limits_without_warnings():
    with warnings.catch_warnings():
        warnings.simplefilter("error", SaturationWarning)
        m = rig.simulate_maneuver("roll", "doublet", seed=1)
    assert m.truth["rig"]["rig_stop_samples"] == {}
    assert np.abs(np.rad2deg(m["p"])).max() < 150.0


# -- sizes of the default responses --------------------------------------------

@pytest.mark.parametrize("axis, shape, att, lo, hi", [
    ("pitch", "3-2-1-1", "theta", 2.0, 10.0), ("pitch", "1-1-2", "theta", 3.0, 12.0),
    ("yaw", "3-2-1-1", "psi", 2.0, 12.0), ("yaw", "1-1-2", "psi", 2.0, 12.0),
    ("roll", "doublet", "phi", 8.0, 28.0), ("roll", "1-1-2", "phi", 8.0, 28.0)])
def test_default_responses_have_the_papers_size(axis, shape, att, lo, hi):
    m = rig.simulate_maneuver(axis, shape, seed=0)
    peak = np.rad2deg(np.abs(m[att])).max()
    assert lo < peak < hi


def test_default_pulse_widths_are_the_papers():
    assert rig.simulate_maneuver("roll", "doublet").meta["input"]["pulse_width_s"] == 0.15
    assert rig.simulate_maneuver("yaw", "1-1-2").meta["input"]["pulse_width_s"] == 0.3


def test_every_maneuver_has_all_gyros_and_attitudes_with_small_off_axis_motion(pitch_3211):
    m = pitch_3211
    assert list(m.data.columns) == ["eta_cmd", "p", "q", "r", "phi", "theta", "psi"]
    for c in ("p", "r"):
        assert 0.3 < np.rad2deg(m[c]).std() < 5.0
    assert np.rad2deg(m["q"]).std() > 3 * np.rad2deg(m["p"]).std()


# -- vibration and turbulence ------------------------------------------------

def test_vibration_shows_as_a_peak_near_8_hz_in_the_measured_pitch_rate(pitch_3211):
    f, Q = _spectrum(pitch_3211["q"], 0.01)
    peak = _band(f, Q, 7.5, 8.5)
    assert peak > 3 * _band(f, Q, 5.0, 7.0) and peak > 3 * _band(f, Q, 9.5, 12.0)
    assert f[(f > 4) & (f < 20)][np.argmax(Q[(f > 4) & (f < 20)])] == pytest.approx(8.0, abs=0.5)
    m0 = rig.simulate_maneuver("pitch", "3-2-1-1", seed=0, vibration=False)
    f0, Q0 = _spectrum(m0["q"], 0.01)
    assert _band(f0, Q0, 7.5, 8.5) < 1.5 * _band(f0, Q0, 5.0, 7.0)


def test_vibration_resonator_has_the_requested_rms_and_frequency():
    ang, rate = rig.rig_vibration(100_000, 0.01, rms_rad=1e-3, rng=0)
    assert_allclose(ang.std(), 1e-3, rtol=0.05)
    assert_allclose(rate.std() / ang.std(), 2 * np.pi * 8.0, rtol=0.05)


def test_gauss_markov_has_its_rms_and_correlation_time():
    x = rig.gauss_markov(400_000, 0.01, rms=2.0, time_constant_s=0.5, rng=0)
    assert_allclose(x.std(), 2.0, rtol=0.03)
    lag = 50                                                # one time constant
    assert_allclose(np.corrcoef(x[:-lag], x[lag:])[0, 1], math.exp(-1.0), atol=0.03)


def test_turbulence_is_off_by_default_and_enters_the_dynamics_when_on():
    base = dict(seed=4, vibration=False, background=False)
    cmd = _step(0.0)
    calm = rig.fly("pitch", cmd, **base)
    assert np.all(calm.true_rates_rad_s[1] == 0.0)
    gusty = rig.fly("pitch", cmd, turbulence_intensity=0.01, **base)
    assert 0.05 < np.rad2deg(gusty.true_attitudes_rad[1]).std() < 5.0
    g = rig.turbulence(200_000, 0.001, intensity=0.01, airspeed_mps=30.0, rng=0)
    assert_allclose(g["w_g"].std(), 0.3, rtol=0.05)
    m = rig.simulate_maneuver("yaw", "3-2-1-1", turbulence_intensity=0.005)
    assert m.truth["rig"]["turbulence_intensity"] == 0.005
    assert rig.simulate_maneuver("yaw", "3-2-1-1").truth["rig"]["turbulence_intensity"] == 0.0


# -- seeds ------------------------------------------------------------------------

def test_a_seed_reproduces_a_maneuver_bit_for_bit(pitch_3211):
    again = rig.simulate_maneuver("pitch", "3-2-1-1", seed=0)
    assert_array_equal(again.data.to_numpy(), pitch_3211.data.to_numpy())
    assert again.meta == pitch_3211.meta


def test_different_seeds_give_different_noise(pitch_3211):
    other = rig.simulate_maneuver("pitch", "3-2-1-1", seed=1)
    assert_array_equal(other["eta_cmd"], pitch_3211["eta_cmd"])
    assert not np.array_equal(other["q"], pitch_3211["q"])
    assert other.truth["seed"] == 1


def test_switching_vibration_off_leaves_the_other_noise_unchanged():
    a = rig.fly("pitch", _step(1.0), seed=9)
    b = rig.fly("pitch", _step(1.0), seed=9, vibration=False)
    vib = a.true_rates_rad_s - b.true_rates_rad_s
    assert_allclose(np.rad2deg(a.rates_rad_s - b.rates_rad_s),
                    np.rad2deg(vib * (1 + sid.imu.IMU().scale_factors[:, None])),
                    rtol=0, atol=1.01 * LSB_DPS)


# -- sidecar, io --------------------------------------------------------------------

def test_sidecar_records_truth_input_actuator_and_airspeed(pitch_3211):
    meta = pitch_3211.meta
    assert meta["axis"] == "pitch" and meta["sample_rate_hz"] == 100.0
    assert meta["airspeed_mps"] == HAWK_TRUTH["pitch"]["V_T"]
    assert meta["airspeed_nominal_mps"] == 30.0
    assert meta["input"] == {"shape": "3-2-1-1", "pulse_width_s": 0.3, "amplitude_deg": 1.0,
                             "surface": "eta", "start_s": 1.0}
    assert_allclose(meta["actuator"]["wn"] ** 2, 482.657, rtol=1e-12)
    assert_allclose(2 * meta["actuator"]["zeta"] * meta["actuator"]["wn"], 29.432, rtol=1e-12)
    assert meta["actuator"]["gain"] == 1.0
    truth = pitch_3211.truth
    for k, v in HAWK_TRUTH["pitch"].items():
        assert truth[k] == v
    for k, v in sid.hawk.TABLE1_GYRO_ERRORS.items():
        assert truth[k] == v
    assert truth["seed"] == 0 and truth["sensor"]["gyro_noise_dps"] == 0.35
    assert truth["off_axis"]["roll"] == HAWK_TRUTH["roll"]


def test_round_trip_through_io(pitch_3211, tmp_path):
    csv, js = sid.write_maneuver(pitch_3211, tmp_path / "m.csv", float_format="%.6f")
    back = sid.read_maneuver(csv)
    assert back.meta["truth"] == pitch_3211.meta["truth"]
    assert back.meta["input"] == pitch_3211.meta["input"]
    assert list(back.data.columns) == list(pitch_3211.data.columns)
    assert_allclose(np.rad2deg(back.data.to_numpy()), np.rad2deg(pitch_3211.data.to_numpy()),
                    rtol=0, atol=6e-7)
    assert_allclose(back.t, pitch_3211.t, rtol=0, atol=1e-9)


def test_unknown_axis_and_campaign_are_user_errors(tmp_path):
    with pytest.raises(ModelError, match="unknown rig axis"):
        rig.simulate_maneuver("heave", "doublet")
    with pytest.raises(SidlibError, match="unknown campaign"):
        rig.simulate_campaign("concorde", tmp_path)


# -- the committed campaign ---------------------------------------------------------

def test_bench_sweeps_are_repeat_runs_of_the_rig_servo():
    runs = rig.simulate_bench_sweeps(seed=0)
    assert [m.name for m in runs] == ["bench_sweep_1", "bench_sweep_2", "bench_sweep_3"]
    assert all(m.axis == "bench" for m in runs)
    assert_array_equal(runs[0]["eta_cmd"], runs[1]["eta_cmd"])
    assert not np.array_equal(runs[0]["eta"], runs[1]["eta"])


def test_committed_campaign_regenerates_bit_for_bit(tmp_path):
    paths = rig.simulate_campaign("hawk", tmp_path, seed=0)
    written = sorted(p.name for p in paths)
    committed = sorted(p.name for p in DATA.iterdir() if p.suffix in (".csv", ".json"))
    assert written == committed
    stems = {p.stem for p in paths}
    assert stems == set(rig.HAWK_CAMPAIGN) | {f"bench_sweep_{i}" for i in (1, 2, 3)}
    for name in written:
        assert (tmp_path / name).read_bytes() == (DATA / name).read_bytes(), name


def test_committed_campaign_reads_cleanly_and_is_small():
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        c = sid.datasets.load_campaign("hawk")
    for stem, (axis, shape) in rig.HAWK_CAMPAIGN.items():
        m = c[stem]
        assert m.axis == axis and m.meta["input"]["shape"] == shape
        assert 10.0 <= m.duration_s <= 15.0
    assert sum(p.stat().st_size for p in DATA.iterdir()) < 3_000_000
    readme = (DATA / "README.md").read_text()
    assert "simulated" in readme and "sidlib simulate --campaign hawk --out data/hawk --seed 0" \
        in readme


# -- plots --------------------------------------------------------------------------------

def test_plot_maneuver_draws_stacked_panels_with_units(pitch_3211):
    import sidlib.plotting as splt
    fig = splt.plot_maneuver(pitch_3211)
    labels = [a.get_ylabel() for a in fig.axes]
    assert labels == ["command [deg]", "deflection [deg]", "rate [deg/s]", "attitude [deg]"]
    assert fig.axes[-1].get_xlabel() == "time [s]"
    assert len(fig.axes[2].lines) == 3 and len(fig.axes[3].lines) == 3
    fig3 = splt.plot_maneuver(pitch_3211, deflections=False)
    assert len(fig3.axes) == 3
    with pytest.raises(TypeError):
        splt.plot_maneuver(pitch_3211, colour="red")


def test_plot_sensor_errors_reuses_given_axes():
    import matplotlib.pyplot as plt
    import sidlib.plotting as splt
    f = rig.fly("yaw", _step(1.0, n=300), seed=0)
    fig, axes = plt.subplots(2, 1)
    assert splt.plot_sensor_errors(f, ax=axes) is fig
    assert axes[0].get_ylabel() == "gyro error [deg/s]"


def test_plot_overlay_draws_one_signal_of_each_maneuver_in_display_units():
    import matplotlib.pyplot as plt
    import sidlib.plotting as splt
    quiet = rig.simulate_maneuver("pitch", "3-2-1-1", seed=0, duration_s=6.0)
    gusty = rig.simulate_maneuver("pitch", "3-2-1-1", seed=0, duration_s=6.0,
                                  turbulence_intensity=0.003)
    fig = splt.plot_overlay({"quiet": quiet, "gusty": gusty}, "theta", title="gusts")
    ax = fig.axes[0]
    assert [line.get_label() for line in ax.lines] == ["quiet", "gusty"]
    assert ax.get_ylabel() == "θ [deg]" and ax.get_title() == "gusts"
    np.testing.assert_allclose(ax.lines[1].get_ydata(), np.rad2deg(gusty["theta"]))
    assert splt.plot_overlay({"q": quiet}, "q").axes[0].get_ylabel() == "q [deg/s]"
    fig2, ax2 = plt.subplots()
    assert splt.plot_overlay({"quiet": quiet}, "theta", ax=ax2) is fig2
    with pytest.raises(ValueError, match="'gusty' has no column 'alpha'"):
        splt.plot_overlay({"gusty": gusty}, "alpha")
    with pytest.raises(ValueError, match="no maneuvers"):
        splt.plot_overlay({}, "theta")
    with pytest.raises(TypeError):
        splt.plot_overlay({"quiet": quiet}, "theta", colour="red")


# -- model error of the rough rig (issue 13 item 1) ---------------------------------------

def test_gimbal_friction_slows_the_roll_and_stiffness_nonlinearity_stiffens_pitch():
    cmd = np.deg2rad(np.where((np.arange(300) >= 100) & (np.arange(300) < 115), 0.5, 0.0))
    kw = dict(seed=3, vibration=False, background=False)
    free = rig.fly("roll", cmd, **kw)
    rubbed = rig.fly("roll", cmd, friction_dps2=30.0, **kw)
    # friction takes energy out: the roll angle gained after the pulse is smaller
    assert abs(rubbed.true_attitudes_rad[0, -1]) < 0.9 * abs(free.true_attitudes_rad[0, -1])
    step = np.deg2rad(np.where(np.arange(300) >= 50, 3.0, 0.0))
    lin = rig.fly("pitch", step, **kw)
    stiff = rig.fly("pitch", step, stiffness_alpha2=200.0, **kw)
    # m_w < 0 grows with theta**2: a stiffer spring holds a smaller steady pitch
    assert abs(stiff.true_attitudes_rad[1, -1]) < 0.95 * abs(lin.true_attitudes_rad[1, -1])
    with pytest.raises(sid.InputError, match="friction_dps2"):
        rig.fly("roll", cmd, friction_dps2={"heave": 1.0})
    with pytest.raises(sid.InputError, match="stiffness_alpha2"):
        rig.fly("roll", cmd, stiffness_alpha2=-1.0)
