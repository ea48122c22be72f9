"""fem on the virtual rig's records: the structural vibration as output-disturbance states (issue 13).

The rig's 8 Hz mode (:func:`sidlib.rig.rig_vibration`) adds a lightly damped, noise-driven
motion to the attitude and its rate to the gyro; ``fem(vibration_state=...)`` models it as two
unmeasured states.  The synthetic records here are the rig's pitch truth model, simulated
exactly, plus that resonance and white measurement noise, so the truth is known.
"""

import math

import numpy as np
import pytest

import sidlib as sid
from sidlib import rig
from sidlib.estimation import estimate, fem, tdoe
from sidlib.estimation import filter_error as fe
from sidlib.exceptions import EstimationError

DT = 0.01                                   # s
VIB_RMS_RAD = math.radians(0.02)            # the rig's pitch vibration, rad


def vibration_record(seed, *, rms_rad=VIB_RMS_RAD, duration_s=12.0):
    """Pitch 3-2-1-1 on the rig's truth model + the 8 Hz resonance + white noise (SI)."""
    model = rig.truth_model("pitch")
    N = int(round(duration_s / DT))
    t = np.arange(N) * DT
    eta = np.zeros(N)
    for k0, k1, s in ((100, 190, 1), (190, 250, -1), (250, 280, 1), (280, 310, -1)):
        eta[k0:k1] = math.radians(1.0) * s
    y = model.simulate(t, eta[None])
    rng = np.random.default_rng(seed)
    ang, rate = rig.rig_vibration(N, DT, rms_rad=rms_rad, rng=rng)
    z = y + np.vstack([ang, rate]) + rng.normal(0.0, [[math.radians(0.05)],
                                                      [math.radians(0.35)]], (2, N))
    return t, eta[None], z, model


def intensity(rms_rad, frequency_hz=8.0, damping=rig.VIBRATION_DAMPING):
    """Intensity f of the resonator a'' + 2ζω a' + ω² a = f e of angle rms ``rms_rad``."""
    w = 2.0 * math.pi * frequency_hz
    return rms_rad * math.sqrt(4.0 * damping * w ** 3)


def test_vibration_state_augments_the_model():
    model = rig.truth_model("pitch")
    vib = fe._vibration_spec(model, rig.vibration_state("pitch", estimate_frequency=True), DT)
    aug, cols, free, x0, _, units = fe._add_vibration(
        model, vib, DT, process_noise=None, free=list(model.free_names), x0=[0.1, 0.2],
        shaping=[], units=None)
    assert list(aug.states) == ["w", "q", "vib_angle", "vib_rate"]
    assert aug.outputs == model.outputs and aug.delays == model.delays
    A, B, C, D = aug.matrices()
    A0, B0, C0, D0 = model.matrices()
    w = 2 * math.pi * 8.0
    np.testing.assert_allclose(A[:2, :2], A0)
    np.testing.assert_allclose(A[2:, 2:], [[0.0, 1.0], [-w * w, -2 * 0.02 * w]])
    assert np.all(A[:2, 2:] == 0) and np.all(A[2:, :2] == 0) and np.all(B[2:] == 0)
    np.testing.assert_allclose(B[:2], B0)
    np.testing.assert_allclose(C, np.hstack([C0, [[1.0, 0.0], [0.0, 1.0]]]))   # theta += a, q += a'
    np.testing.assert_allclose(D, D0)
    assert list(cols) == ["w", "q", "vib"]
    np.testing.assert_array_equal(cols["vib"], [0, 0, 0, 1])                # drives the mode's rate
    np.testing.assert_array_equal(cols["q"], [0, 1, 0, 0])
    assert free == list(model.free_names) + ["freq_vib"] and "zeta_vib" in aug.param_names
    np.testing.assert_array_equal(x0, [0.1, 0.2, 0.0, 0.0])
    assert units["f_vib"] == "rad/s/√s" and aug.units["freq_vib"] == "Hz"
    # a process-noise list and a mapping are carried over; an empty list leaves only the mode
    _, cols, *_ = fe._add_vibration(model, vib, DT, process_noise={"g": [0.0, 2.0]}, free=None,
                                    x0=None, shaping=[], units=None)
    np.testing.assert_array_equal(cols["g"], [0, 2, 0, 0])
    _, cols, *_ = fe._add_vibration(model, vib, DT, process_noise=[], free=None, x0=None,
                                    shaping=[], units=None)
    assert list(cols) == ["vib"]
    # a fixed gust column is padded; without a vibration state nothing changes
    (g,) = fe._gust_states(model, {"c": {"enters": [0.0, 1.0], "tau_s": 0.5}})
    *_, shaping, _ = fe._add_vibration(model, vib, DT, process_noise=None, free=None, x0=None,
                                       shaping=[g], units=None)
    np.testing.assert_array_equal(shaping[0].fixed, [0, 1, 0, 0])
    assert fe._add_vibration(model, None, DT, process_noise=None, free=None, x0=None,
                             shaping=[g], units=None)[0] is model


def test_rig_vibration_state_is_where_the_rig_applies_its_vibration():
    cmd = np.zeros(300)
    for axis in ("pitch", "yaw", "roll"):
        spec = rig.vibration_state(axis)
        assert spec["frequency_hz"] == sid.hawk.VIBRATION_FREQUENCY_HZ
        assert spec["damping"] == rig.VIBRATION_DAMPING
        on = rig.fly(axis, cmd, seed=3, background=False)
        off = rig.fly(axis, cmd, seed=3, background=False, vibration=False)
        (att, role_a), (rate, role_r) = spec["outputs"].items()
        assert (role_a, role_r) == ("angle", "rate")
        row = list(sid.io.ATTITUDE_COLUMNS).index(att)
        assert row == list(sid.io.GYRO_COLUMNS).index(rate)
        d_att = on.true_attitudes_rad[row] - off.true_attitudes_rad[row]
        d_rate = on.true_rates_rad_s[row] - off.true_rates_rad_s[row]
        # the angle and the rate of one mode: the rate is the derivative of the angle
        assert np.corrcoef(np.gradient(d_att, DT), d_rate)[0, 1] > 0.95
        assert np.std(d_att) > 0
        fe._vibration_spec(rig.truth_model(axis), spec, DT)          # a valid spec for fem
    with pytest.raises(sid.exceptions.ModelError, match="unknown rig axis"):
        rig.vibration_state("heave")


@pytest.mark.parametrize("spec, match", [
    ("8 Hz", "mapping"),
    ({"frequency_hz": 8.0, "damping": 0.02}, "missing"),
    ({"frequency_hz": 8.0, "damping": 0.02, "outputs": {"q": "rate"}, "f": 1}, "unknown keys"),
    ({"frequency_hz": 60.0, "damping": 0.02, "outputs": {"q": "rate"}}, "Nyquist"),
    ({"frequency_hz": -8.0, "damping": 0.02, "outputs": {"q": "rate"}}, "Nyquist"),
    ({"frequency_hz": "x", "damping": 0.02, "outputs": {"q": "rate"}}, "numbers"),
    ({"frequency_hz": 8.0, "damping": 1.5, "outputs": {"q": "rate"}}, "damping"),
    ({"frequency_hz": 8.0, "damping": 0.02, "outputs": {}}, "non-empty"),
    ({"frequency_hz": 8.0, "damping": 0.02, "outputs": {"p": "rate"}}, "not an output"),
    ({"frequency_hz": 8.0, "damping": 0.02, "outputs": {"q": "acceleration"}}, "'angle' or"),
    ({"frequency_hz": 8.0, "damping": 0.02, "outputs": {"q": "rate"}, "name": "q"}, "clashes"),
])
def test_bad_vibration_specs_are_refused(spec, match):
    t, u, z, model = vibration_record(0, duration_s=2.0)
    with pytest.raises(EstimationError, match=match):
        fem(t, u, z, model, vibration_state=spec)


def test_a_vibration_name_clashing_with_the_process_noise_is_refused():
    model = rig.truth_model("pitch")
    vib = fe._vibration_spec(model, dict(rig.vibration_state("pitch"), name="g"), DT)
    with pytest.raises(EstimationError, match="process-noise name"):
        fe._add_vibration(model, vib, DT, process_noise={"g": [0.0, 1.0]}, free=None, x0=None,
                          shaping=[], units=None)
    with pytest.raises(EstimationError, match="not states"):
        fe._add_vibration(model, vib, DT, process_noise=["x"], free=None, x0=None,
                          shaping=[], units=None)


def test_fem_with_the_vibration_state_recovers_the_truth():
    t, u, z, model = vibration_record(7)
    spec = rig.vibration_state("pitch")
    r = estimate((t, u, z), model, method="fem", process_noise=[], vibration_state=spec)
    assert r.converged and r.method == "fem"
    truth = {p.name: p.nominal for p in model.params} | {"f_vib": intensity(VIB_RMS_RAD)}
    names = list(truth)
    err = (r.params[names] - np.array(list(truth.values()))) / r.std_errors[names]
    assert (err.abs() < 3.0).all(), err
    info = r.info["vibration_states"]["vib"]
    assert info["frequency_hz"] == 8.0 and info["outputs"] == {"theta": "angle", "q": "rate"}
    assert abs(info["rms_angle_rad"] / VIB_RMS_RAD - 1.0) < 0.3
    assert r.fixed["freq_vib"] == 8.0 and r.units["f_vib"] == "rad/s/√s"
    # the innovations are white once the mode is modelled: no 8 Hz peak left in q
    q = r.residuals["q"].to_numpy()
    spec_q = np.abs(np.fft.rfft(q)) ** 2
    f = np.fft.rfftfreq(q.size, DT)
    near = (f > 7.0) & (f < 9.0)
    assert spec_q[near].mean() < 2.0 * spec_q[(f > 12) & (f < 40)].mean()
    # the frequency estimated too, from a start 10 % off
    r2 = fem(t, u, z, model, process_noise=[], start=r,
             vibration_state=dict(spec, frequency_hz=7.2, estimate_frequency=True))
    assert r2.converged and abs(r2.params["freq_vib"] - 8.0) < 3 * r2.std_errors["freq_vib"]
    assert r2.std_errors["freq_vib"] < 0.1


def test_output_error_without_the_vibration_state_sees_the_peak():
    """The same record without the mode: an 8 Hz peak is left in the q residuals."""
    t, u, z, model = vibration_record(7)
    r = tdoe(t, u, z, model)
    q = r.residuals["q"].to_numpy()
    spec_q = np.abs(np.fft.rfft(q)) ** 2
    f = np.fft.rfftfreq(q.size, DT)
    assert spec_q[(f > 7.0) & (f < 9.0)].mean() > 10.0 * spec_q[(f > 12) & (f < 40)].mean()


@pytest.mark.slow
def test_fem_with_the_vibration_state_is_honest_where_fem_without_is_biased():
    """Monte Carlo on the pitch record with the rig's 8 Hz resonance (8 seeds, ~25 s).

    Measured on 30 seeds (100-129, by ``benchmarks/fem_rig_vibration.py synthetic``): with the vibration state the bias is at most 0.5 scatter and
    s.e./scatter 0.98-1.25; fem without it (white process noise on w and q) is biased by
    2.1-4.4 scatters in m_w, m_q, m_eta, with m_q off by ~0.7 (4.4 x its scatter 0.166)
    against the vibration-state fit's s.e. of ~0.008.  With 8 seeds a bias is known to
    ~0.35 scatter and a ratio to ~27 %, hence |bias| < 1.5 and s.e./scatter in
    [0.5, 2.5]; fem without the state fails the bias check, and on two seeds its m_q
    misses by more than 10 of the vibration-state fit's standard errors.
    """
    names = ["V_T", "m_w", "m_q", "m_eta", "tau_eta"]
    spec = rig.vibration_state("pitch")
    est, se = [], []
    for s in range(8):
        t, u, z, model = vibration_record(100 + s)
        r = fem(t, u, z, model, vibration_state=spec, warn=False, on_singular="warn")
        est.append(r.params[names].to_numpy())
        se.append(r.std_errors[names].to_numpy())
    truth = np.array([model.values()[k] for k in names])
    est, se = np.array(est), np.array(se)
    scatter = est.std(axis=0, ddof=1)
    bias = (est.mean(axis=0) - truth) / scatter
    ratio = se.mean(axis=0) / scatter
    assert np.all(np.abs(bias) < 1.5), bias
    assert np.all((ratio > 0.5) & (ratio < 2.5)), ratio
    for s in range(2):                       # the same records without the state
        t, u, z, model = vibration_record(100 + s)
        plain = fem(t, u, z, model, warn=False, on_singular="warn")
        assert abs(plain.params["m_q"] - truth[2]) > 10 * se[:, 2].mean(), plain.params["m_q"]
