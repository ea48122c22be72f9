"""Estimation on virtual-rig data and on plain records: truth within 3 standard errors."""

import json

import numpy as np
import pandas as pd
import pytest
from numpy.testing import assert_allclose

import sidlib as sid
from sidlib.estimation import NonlinearModel, estimate, fdee, fdoe, tdoe
from sidlib.exceptions import EstimationError, ManeuverError

GYRO = {"pitch": "q", "yaw": "r", "roll": "p"}
SHAPE = {"pitch": "3-2-1-1", "yaw": "3-2-1-1", "roll": "doublet"}   # as in the paper


@pytest.fixture(scope="module")
def rig():
    """The paper's three estimation maneuvers, flown on the virtual rig (seed 0, the campaign seed)."""
    return {a: sid.rig.simulate_maneuver(a, SHAPE[a], seed=0) for a in GYRO}


def _compat(m, axis):
    g = GYRO[axis]
    return {f"lambda_{g}": m.truth[f"lambda_{g}"], f"b_{g}": m.truth[f"b_{g}"]}


@pytest.mark.parametrize("method", ["fdee", "fdoe", "tdoe"])
@pytest.mark.parametrize("axis", ["pitch", "yaw", "roll"])
def test_rig_estimates_within_three_standard_errors(rig, axis, method):
    m = rig[axis]
    r = estimate(m, axis, method=method, compat=_compat(m, axis))
    assert r.converged, r.reason
    truth = pd.Series({k: m.truth[k] for k in r.params.index})
    # time-domain residuals are coloured: use the corrected bounds there
    se = r.std_errors_corrected if method == "tdoe" else r.std_errors
    z = (r.params - truth) / se
    assert np.all(np.abs(z) < 3.0), z.round(2).to_dict()
    assert set(r.summary().columns) >= {"estimate", "std_error", "pct_error", "truth"}
    if method != "tdoe":
        assert r.band_hz[1] == 3.0 and r.band_hz[0] == pytest.approx(0.18)


def test_fdee_converges_from_zero(rig):
    """Equation error from all-zero derivatives (the paper's claim).

    The cost is multimodal in the delay: from tau = 0 too the iteration can
    stop in a side minimum, which is why the default starts the delay from a
    coarse grid search on the linear sub-problem (derivatives still zero).
    """
    m = rig["pitch"]
    model = sid.models.pitch_model(30.0)
    t, U, Z = sid.estimation.prepare_maneuver(m, model, compat=_compat(m, "pitch"))
    g = fdee(t, U, Z, model)                                   # derivatives from zero
    with pytest.warns(sid.exceptions.FitWarning, match="explains little"):
        # everything from zero stops in a side minimum in tau, and says so
        z = fdee(t, U, Z, model, delay_start="zero")
    assert g.converged and g.cost_history[-1] < g.cost_history[0]
    assert abs(g.params["tau_eta"] - 0.3125) < 3 * g.std_errors["tau_eta"]
    assert g.cost <= z.cost + 1e-9 * abs(z.cost)               # never worse than plain zero
    # started at the grid's best delay, the derivatives still converge from zero
    zz = fdee(t, U, Z, model, delay_start="zero", start={"tau_eta": 0.3})
    assert_allclose(zz.params, g.params, rtol=1e-5)


def test_fdoe_defaults_to_fdee_start_and_reports_band(rig):
    m = rig["roll"]
    r = estimate(m, "roll", compat=_compat(m, "roll"))
    assert r.method == "fdoe" and r.iterations <= 5
    assert list(r.noise.index) == ["phi", "p"]
    assert r.residuals_f.shape == (r.info["n_freq"], 2)
    assert r.residuals.shape == (m.t.size, 2)
    assert r.info["info_scale"] == pytest.approx(min(1.0, m.duration_s * 0.02))
    d = r.to_dict()
    assert set(d["params"]) == {"l_p", "l_xi", "tau_xi"}


def test_band_checked_against_record(rig):
    with pytest.raises(ManeuverError, match="too short"):
        estimate(rig["pitch"], "pitch", band_hz=(0.05, 0.1))


def test_unknown_method():
    with pytest.raises(EstimationError, match="unknown method"):
        estimate((np.arange(10.0), np.zeros((1, 10)), np.zeros((2, 10))), "pitch",
                 method="ls")


def test_estimate_file_with_compat_json(rig, tmp_path):
    m = rig["yaw"]
    csv, _ = sid.write_maneuver(m, tmp_path / "yaw_3211.csv")
    cj = tmp_path / "compat.json"
    cj.write_text(json.dumps({"params": {k: {"estimate": v, "std_error": 0.0}
                                         for k, v in _compat(m, "yaw").items()}}))
    r = sid.estimation.estimate_file(csv, "yaw", method="fdoe", compat_path=cj)
    assert r.converged and r.maneuver == "yaw_3211"
    assert abs(r.params["n_zeta"] - m.truth["n_zeta"]) < 3 * r.std_errors["n_zeta"]


def _tf_record(seed=0, noise=2e-4):
    tf = sid.models.transfer_function_model(
        "q_eta", ["b1", "b0"], ["a1", "a0"], input="eta", output="q", delay="tau")
    truth = {"b1": -2.0, "b0": -3.0, "a1": 3.8, "a0": 52.0, "tau": 0.3}
    t = np.arange(0, 12, 0.01)
    cmd = sid.inputs.multistep("3-2-1-1", t, pulse_width_s=0.3, amplitude=0.05)
    eta = sid.actuator.PAPER_SERVO.simulate(t, cmd)
    q = tf.simulate(t, eta[None], truth)[0]
    q = q + np.random.default_rng(seed).normal(0, noise, t.size)
    return tf, truth, t, eta, q


def test_transfer_function_model_from_plain_arrays():
    """q/eta = (b1 s + b0) e^{-s tau} / (s^2 + a1 s + a0) in a few lines."""
    tf, truth, t, eta, q = _tf_record()
    ee = fdee(t, eta, q, tf)                                  # from zero
    oe = fdoe(t, {"eta": eta}, pd.DataFrame({"q": q}), tf)    # by name, from ee
    for r in (ee, oe):
        assert r.converged
        z = (r.params - pd.Series(truth)) / r.std_errors
        assert np.all(np.abs(z) < 3.0), z.round(2).to_dict()
    assert np.all(oe.std_errors < ee.std_errors)   # output error is the efficient one


def test_state_equation_error_needs_states_from_outputs():
    m = sid.models.pitch_model(30.0)
    bad = sid.models.LinearModel(
        "two_in", ["w", "q"], ["eta", "x"], ["q"],
        [sid.models.Parameter("m_q", -3.0)],
        lambda p: ([[0, 30.0], [-1.8, p["m_q"]]], [[0, 0], [1, 1]], [[0, 1]], [[0, 0]]))
    t = np.arange(0, 4, 0.01)
    with pytest.raises(EstimationError, match="states"):
        fdee(t, np.vstack([np.sin(2 * t), np.cos(3 * t)]), np.sin(t)[None], bad)
    with pytest.raises(EstimationError, match="shape"):
        fdee(t, np.zeros((3, t.size)), np.sin(t)[None], m)


def test_fdoe_boundary_terms_for_a_record_ending_in_motion():
    tf, truth, t, eta, q = _tf_record(noise=1e-4)
    n = int(5.0 / 0.01)                 # cut the record while still moving
    plain = fdoe(t[:n], eta[:n], q[:n], tf, band_hz=(0.4, 3.0), start=truth)
    bound = fdoe(t[:n], eta[:n], q[:n], tf, band_hz=(0.4, 3.0), start=truth, boundary=True)
    err = lambda r: np.abs((r.params[list(truth)] - pd.Series(truth)) / pd.Series(truth)).max()
    assert err(bound) < err(plain)
    assert "x0_x1" in bound.params.index


def test_fdoe_boundary_terms_sit_at_the_last_sample_so_the_error_is_second_order():
    # the end term x(T) e^{-jωT} of the transform holds T = (N - 1) dt, the time of the last
    # sample (common.end_phase); with N dt its phase was ω dt off, and a noise-free record cut
    # in motion came out with an error falling only as dt (Zde 18 % off at 20 Hz, 3 % at 100)
    from short_period import SP_TOML, TRUTH, response
    model = sid.modelfile.model_from_toml(SP_TOML)

    def worst(fs):
        t = np.arange(int(4.0 * fs)) / fs
        de = 0.03 * np.sin(2 * np.pi * 0.7 * t) * np.exp(-0.2 * t) * (t > 0.5)
        k = 20
        tf = np.arange(t.size * k) / (fs * k)
        y = response(tf, np.interp(tf, t, de))[::k]           # still moving at the end
        r = fdoe(t, de[None], y.T, model, band_hz=(0.3, 3.0), boundary=True, start=TRUTH,
                 warn=False)
        return max(abs(r.params[p] - v) / abs(v) for p, v in TRUTH.items())

    coarse, fine = worst(20.0), worst(100.0)
    assert fine < 1e-3 and coarse / fine > 15, (coarse, fine)   # 5x the rate: 25x smaller


def test_tdoe_linear_with_bias_and_initial_state():
    m = sid.models.roll_model()
    t = np.arange(0, 6, 0.01)
    xi = sid.actuator.PAPER_SERVO.simulate(
        t, np.deg2rad(sid.inputs.multistep("doublet", t, pulse_width_s=0.15, amplitude=1.5)))
    x0 = [0.0, np.deg2rad(2.0)]                  # start banked 2 deg
    z = m.simulate(t, xi[None], x0=x0)
    z[1] += 0.01                                 # a roll-gyro bias [rad/s]
    z = z + np.random.default_rng(1).normal(0, 1, z.shape) * np.array([[5e-4], [5e-3]])
    r = tdoe(t, xi[None], z, m, estimate_x0=["phi"], bias=["p"])
    assert r.converged
    truth = pd.Series({"l_p": -3.7253, "l_xi": -4.3589, "tau_xi": 0.2009,
                       "x0_phi": np.deg2rad(2.0), "bias_p": 0.01})
    assert np.all(np.abs((r.params - truth) / r.std_errors) < 3.0)
    assert r.std_errors_corrected is not None


def _short_period(x, u, p):
    alpha, q = x
    return [q + p["Za"] * alpha + p["Za3"] * alpha ** 3,
            p["Ma"] * alpha + p["Mq"] * q + p["Md"] * u[0]]


def test_user_nonlinear_model_recovers_truth():
    """A user writes f(x, u, p) with a cubic lift term; tdoe finds the truth."""
    model = NonlinearModel("sp", states=["alpha", "q"], inputs=["de"], outputs=["alpha", "q"],
                           params={"Za": -1.0, "Za3": 0.0, "Ma": -5.0, "Mq": -1.0, "Md": -5.0},
                           f=_short_period)
    truth = {"Za": -1.2, "Za3": -8.0, "Ma": -9.0, "Mq": -2.5, "Md": -12.0}
    t = np.arange(0, 10, 0.02)
    de = np.deg2rad(sid.inputs.multistep("3-2-1-1", t, pulse_width_s=0.4, amplitude=8.0))
    y = model.simulate(t, de[None], truth)
    z = y + np.random.default_rng(2).normal(0, 1, y.shape) * np.deg2rad([[0.05], [0.2]])
    r = tdoe(t, de[None], z, model)
    assert r.converged
    zs = (r.params - pd.Series(truth)) / r.std_errors
    assert np.all(np.abs(zs) < 3.0), zs.round(2).to_dict()
    assert r.std_errors["Za3"] < 0.2 * abs(truth["Za3"])      # the nonlinearity is seen


def test_nonlinear_longitudinal_aircraft():
    model, trim = sid.estimation.longitudinal_model()
    t = np.arange(600) * 0.1                       # 600 samples at 10 Hz
    de = trim["de"] + np.deg2rad(sid.inputs.multistep("3-2-1-1", t, pulse_width_s=1.0,
                                                      amplitude=2.0, start_s=2.0))
    y = model.simulate(t, de[None])
    sig = np.array([0.1, np.deg2rad(0.1), np.deg2rad(0.1), np.deg2rad(0.2)])
    z = y + np.random.default_rng(0).normal(size=y.shape) * sig[:, None]
    truth = pd.Series(sid.estimation.LONGITUDINAL_TRUTH)
    r = tdoe(t, de[None], z, model, start=truth * 1.2)
    assert r.converged and len(r.params) == 11
    assert np.all(np.abs((r.params - truth) / r.std_errors) < 3.0)


def test_nonlinear_model_rejects_missing_h():
    with pytest.raises(sid.ModelError if hasattr(sid, "ModelError") else Exception):
        NonlinearModel("x", ["a"], ["u"], ["b"], {"k": 1.0}, f=lambda x, u, p: [x[0]])


def test_plots_of_figs_10_and_11(rig):
    import matplotlib
    matplotlib.use("Agg")
    m = rig["pitch"]
    r = estimate(m, "pitch", compat=_compat(m, "pitch"))
    f1 = sid.plotting.plot_fit([r, r], title="Fig. 10")
    assert len(f1.axes) == 4
    f2 = sid.plotting.plot_residuals(r)
    assert len(f2.axes) == 4 and "PSD" in f2.axes[1].get_ylabel()
    f3 = sid.plotting.plot_frequency_fit(r)
    assert f3.axes[-1].get_xlabel() == "frequency [Hz]"
    assert r.plot("residuals") is not None
    with pytest.raises(TypeError):
        sid.plotting.plot_fit(r, bogus=1)


def test_linearised_and_batched_sensitivities_agree():
    """Both ways of differentiating the RK4 trajectory give the same fit; a model
    function that cannot take floats falls back to the batched path."""
    def f_arrays_only(x, u, p):
        alpha, q = x
        a = alpha.copy()                      # floats have no .copy(): array path only
        return [q + p["Za"] * a + p["Za3"] * a ** 3, p["Ma"] * a + p["Mq"] * q + p["Md"] * u[0]]

    truth = {"Za": -1.2, "Za3": -8.0, "Ma": -9.0, "Mq": -2.5, "Md": -12.0}
    t = np.arange(0, 6, 0.02)
    de = np.deg2rad(sid.inputs.multistep("3-2-1-1", t, pulse_width_s=0.4, amplitude=8.0))
    fits = []
    for f, mode in [(_short_period, "linearised"), (_short_period, "batch"),
                    (f_arrays_only, "linearised")]:
        model = NonlinearModel("sp", ["alpha", "q"], ["de"], ["alpha", "q"],
                               {"Za": -1.0, "Za3": 0.0, "Ma": -5.0, "Mq": -1.0, "Md": -5.0}, f=f)
        y = model.simulate(t, de[None], truth)
        z = y + np.random.default_rng(4).normal(0, 1, y.shape) * np.deg2rad([[0.05], [0.2]])
        fits.append(tdoe(t, de[None], z, model, sensitivities=mode))
    for r in fits[1:]:
        assert_allclose(r.params, fits[0].params, rtol=1e-5)
        assert_allclose(r.std_errors, fits[0].std_errors, rtol=1e-3)


def test_nonlinear_model_with_output_function():
    """h(x, u, p) adds a measured 'normal acceleration' output; both sensitivity paths agree."""
    def h(x, u, p):
        alpha, q = x
        return [alpha, q, 30.0 * (p["Za"] * alpha + p["Za3"] * alpha ** 3)]

    truth = {"Za": -1.2, "Za3": -8.0, "Ma": -9.0, "Mq": -2.5, "Md": -12.0}
    model = NonlinearModel("sp_az", ["alpha", "q"], ["de"], ["alpha", "q", "az"],
                           {"Za": -1.0, "Za3": 0.0, "Ma": -5.0, "Mq": -1.0, "Md": -5.0},
                           f=_short_period, h=h)
    t = np.arange(0, 6, 0.02)
    de = np.deg2rad(sid.inputs.multistep("3-2-1-1", t, pulse_width_s=0.4, amplitude=8.0))
    y = model.simulate(t, de[None], truth)
    z = y + np.random.default_rng(5).normal(0, 1, y.shape) * np.array([[1e-3], [3e-3], [0.05]])
    a = tdoe(t, de[None], z, model)
    b = tdoe(t, de[None], z, model, sensitivities="batch")
    assert a.converged and list(a.noise.index) == ["alpha", "q", "az"]
    assert_allclose(a.params, b.params, rtol=1e-5)
    assert np.all(np.abs((a.params - pd.Series(truth)) / a.std_errors) < 3.0)


def _roll_doublet(seed):
    """The roll model's response to a 6 s aileron doublet through the paper's servo, white noise."""
    m = sid.models.roll_model()
    t = np.arange(0, 6, 0.01)
    xi = sid.actuator.PAPER_SERVO.simulate(
        t, np.deg2rad(sid.inputs.multistep("doublet", t, pulse_width_s=0.15, amplitude=1.5)))
    noise = np.random.default_rng(seed).normal(0, 1, (2, t.size)) * [[5e-4], [5e-3]]
    return m, t, xi, m.simulate(t, xi[None]) + noise


def test_tdoe_colored_options():
    """The autoregressive correction or Morelli–Klein on request, none, or an error."""
    m, t, xi, z = _roll_doublet(seed=2)
    ar = tdoe(t, xi[None], z, m, colored="autoregressive")
    mk = tdoe(t, xi[None], z, m, colored="morelli-klein")
    assert tdoe(t, xi[None], z, m, colored=False).std_errors_corrected is None
    assert ar.params.equals(mk.params)        # the same fit: only the bounds differ
    # white residuals: both corrections near the plain bound, and different from each other
    for r in (ar, mk):
        assert np.all(np.abs(r.std_errors_corrected / r.std_errors - 1) < 0.25)
    assert not np.allclose(ar.std_errors_corrected, mk.std_errors_corrected)
    with pytest.raises(EstimationError, match="colored"):
        tdoe(t, xi[None], z, m, colored="window")


def test_tdoe_with_known_noise_variances():
    """noise_var fixes the weights: at the ML fit's own variances the ML estimate is the fixed point."""
    m, t, xi, z = _roll_doublet(seed=4)
    ml = tdoe(t, xi[None], z, m, colored=False, tol=1e-12, max_iter=200)
    fixed = tdoe(t, xi[None], z, m, colored=False, tol=1e-12, noise_var=ml.noise.to_numpy())
    assert_allclose(fixed.noise.to_numpy(), ml.noise.to_numpy(), rtol=0)     # held, not re-estimated
    assert np.all(np.abs(fixed.params - ml.params) < 1e-3 * ml.std_errors)
    assert_allclose(fixed.std_errors, ml.std_errors, rtol=1e-6)
    # other weights give another (still unbiased) weighted least-squares answer
    other = tdoe(t, xi[None], z, m, colored=False, noise_var=[1e-3, 1e-5])
    assert_allclose(other.noise.to_numpy(), [1e-3, 1e-5], rtol=0)
    assert not np.allclose(other.params, ml.params, rtol=1e-6)
    for bad, msg in (([1e-6], "2 outputs"), ([1e-6, -1.0], "positive")):
        with pytest.raises(EstimationError, match=msg):
            tdoe(t, xi[None], z, m, noise_var=bad)
