"""Specification of sidlib.models: rig models against closed forms (Sec. V)."""

import dataclasses
import pickle

import control
import numpy as np
import pytest
from numpy.testing import assert_allclose

import sidlib as sid
from sidlib.exceptions import ModelError
from sidlib.hawk import TABLE2_EMPIRICAL as HAWK_EMPIRICAL
from sidlib.hawk import TABLE2_ESTIMATES as HAWK_TRUTH
from sidlib.models import (LinearModel, Parameter,
                           heave_pitch_model, pitch_model, rig_model, roll_model,
                           transfer_function_model, yaw_model)

DEG = np.pi / 180


def _rig(name):
    """A rig model by name, at 30 m/s where it takes an airspeed."""
    return rig_model(name) if name == "roll" else rig_model(name, airspeed_mps=30.0)


# -- the rig models: parameter names, truth, units ----------------------------------
def test_rig_models_carry_the_command_line_parameter_names_and_table_2_nominals():
    assert pitch_model(30.0).param_names == ["V_T", "m_w", "m_q", "m_eta", "tau_eta"]
    assert yaw_model(30.0).param_names == ["V_T", "n_v", "n_r", "n_zeta", "tau_zeta"]
    assert roll_model().param_names == ["l_p", "l_xi", "tau_xi"]
    for axis in ("pitch", "yaw", "roll"):
        m = _rig(axis)
        assert m.nominal.to_dict() == HAWK_TRUTH[axis]
        assert set(HAWK_EMPIRICAL[axis]) <= set(m.param_names)
    assert HAWK_TRUTH["pitch"]["m_eta"] == -2.1343
    assert HAWK_EMPIRICAL["roll"]["l_p"] == -5.32


def test_rig_model_names_and_unknown_name():
    assert _rig("dutch_roll").param_names == yaw_model(30.0).param_names
    assert _rig("heave_pitch").n_states == 2
    with pytest.raises(ModelError, match="unknown model"):
        rig_model("spiral")


@pytest.mark.parametrize("name", ["pitch", "yaw", "dutch_roll", "heave_pitch"])
def test_a_rig_model_with_an_airspeed_takes_no_default_one(name):
    """No default borrows the paper's 30 m/s: the airspeed is asked for, by name."""
    with pytest.raises(ModelError, match=r"needs the tunnel speed: give airspeed_mps .* 30 m/s"):
        rig_model(name)
    with pytest.raises(ModelError, match=r"needs the tunnel speed"):
        sid.models.RIG_MODELS[name]()
    for bad in (0.0, -5.0, float("nan"), float("inf"), True, "fast"):
        with pytest.raises(ModelError, match="finite positive number"):
            rig_model(name, airspeed_mps=bad)
    with pytest.raises(ModelError, match="takes no airspeed_mps"):
        rig_model("roll", airspeed_mps=30.0)


def test_every_rig_parameter_states_its_unit():
    for name in ("pitch", "yaw", "roll", "heave_pitch"):
        m = _rig(name)
        assert all(p.unit for p in m.params), name
    assert pitch_model(30.0).units["m_w"] == "1/(m·s)"
    assert pitch_model(30.0).units["m_eta"] == "rad/s² per deg"
    assert pitch_model(30.0).units["tau_eta"] == "s"


def test_control_derivatives_are_per_degree_and_matrices_act_on_rad():
    m = pitch_model(30.0)
    A, B, C, D = m.matrices()
    assert_allclose(B[1, 0], HAWK_TRUTH["pitch"]["m_eta"] * 180 / np.pi, rtol=1e-12)
    assert_allclose(A, [[0, 29.0356], [-1.7897, -3.7925]], rtol=1e-12)
    assert_allclose(C, [[1 / 30.0, 0], [0, 1]], rtol=1e-12)


def test_pitch_response_is_several_degrees_for_two_degrees_of_elevator():
    """The brief: per-degree derivatives give pitch responses of several degrees."""
    m = pitch_model(30.0)
    t = np.arange(0, 10, 0.01)
    y = m.simulate(t, np.full(t.size, 2 * DEG))
    theta_ss = -HAWK_TRUTH["pitch"]["m_eta"] * 2 / HAWK_TRUTH["pitch"]["m_w"] / 30.0
    assert_allclose(y[0, -1], theta_ss, rtol=1e-3)
    assert 3.0 < abs(np.rad2deg(y[0]).min()) < 10.0


# -- closed forms of the modes --------------------------------------------------------
@pytest.mark.parametrize("V_T,m_w,m_q", [(29.0356, -1.7897, -3.7925), (30, -1.64, -4.01),
                                         (25, -3.0, -1.0)])
def test_short_period_frequency_and_damping(V_T, m_w, m_q):
    sp = pitch_model(30.0).modes({"V_T": V_T, "m_w": m_w, "m_q": m_q}).loc["short_period"]
    wn = np.sqrt(-m_w * V_T)
    assert_allclose(sp["wn_rad_s"], wn, rtol=1e-12)
    assert_allclose(2 * sp["zeta"] * sp["wn_rad_s"], -m_q, rtol=1e-12)
    assert_allclose(sp["period_s"], 2 * np.pi / (wn * np.sqrt(1 - sp["zeta"] ** 2)),
                    rtol=1e-12)


def test_short_period_of_the_hawk_is_about_7_rad_s():
    sp = pitch_model(30.0).modes().loc["short_period"]
    assert_allclose(sp["wn_rad_s"], 7.2088, atol=1e-3)
    assert_allclose(sp["zeta"], 0.2630, atol=1e-3)


def test_dutch_roll_frequency_and_damping():
    t = HAWK_TRUTH["yaw"]
    dr = yaw_model(30.0).modes().loc["dutch_roll"]
    assert_allclose(dr["wn_rad_s"], np.sqrt(t["n_v"] * t["V_T"]), rtol=1e-12)
    assert_allclose(2 * dr["zeta"] * dr["wn_rad_s"], -t["n_r"], rtol=1e-12)


@pytest.mark.parametrize("l_p", [-3.7253, -5.32, -1.0])
def test_roll_time_constant_is_minus_one_over_l_p(l_p):
    modes = roll_model().modes({"l_p": l_p})
    assert_allclose(modes.loc["roll_subsidence", "time_constant_s"], -1 / l_p, rtol=1e-12)
    assert modes.loc["roll_subsidence", "kind"] == "real"
    assert np.isnan(modes.loc["roll_subsidence", "period_s"])


def test_yaw_output_psi_is_minus_v_over_airspeed():
    m = yaw_model(airspeed_mps=25.0)
    A, B, C, D = m.matrices()
    assert_allclose(C[0], [-1 / 25.0, 0.0])
    assert_allclose(A[0], [0.0, -HAWK_TRUTH["yaw"]["V_T"]])


def test_heave_pitch_at_nominal_reduces_to_the_constrained_pitch_model():
    t = np.arange(0, 6, 0.01)
    u = 2 * DEG * ((t > 1) & (t < 1.5))
    hp = heave_pitch_model(airspeed_mps=30.0).simulate(t, u)
    p = pitch_model(airspeed_mps=30.0).with_values(V_T=30.0).simulate(t, u)
    assert_allclose(hp[:2], p, atol=1e-12)
    # az = w' - V q: zero while the model is constrained (w' = V q)
    assert_allclose(hp[2], 0.0, atol=1e-9)


# -- frequency response and delays ---------------------------------------------------
def test_frequency_response_equals_python_control_without_delay():
    m = pitch_model(30.0).with_values(tau_eta=0.0)
    w = np.geomspace(0.1, 60, 80)
    assert_allclose(m.frequency_response(w), m.ss().frequency_response(w).complex,
                    rtol=1e-10)


@pytest.mark.parametrize("model", [pitch_model(30.0), yaw_model(30.0), roll_model()])
def test_delay_phase_is_minus_omega_tau(model):
    w = np.linspace(0.2, 15, 40)
    tau = model.delays_s()[0]
    assert tau > 0.2
    ratio = model.frequency_response(w) / model.with_values(
        {model.delays[model.inputs[0]]: 0.0}).frequency_response(w)
    assert_allclose(ratio, np.broadcast_to(np.exp(-1j * w * tau), ratio.shape), rtol=1e-12)
    assert_allclose(np.unwrap(np.angle(ratio[0, 0])), -w * tau, atol=1e-10)


# -- simulation ------------------------------------------------------------------------
def test_simulate_equals_control_forced_response():
    m = yaw_model(30.0).with_values(tau_zeta=0.0)
    t = np.arange(0, 8, 0.01)
    u = 3 * DEG * np.sin(2 * np.pi * 0.8 * t) * (t > 0.5)
    r = control.forced_response(m.ss(), t, u)
    assert_allclose(m.simulate(t, u), r.outputs, atol=1e-12)


def test_simulate_delay_is_an_input_time_shift_with_linear_interpolation():
    m = pitch_model(30.0)                                   # tau_eta = 0.3125 s: fractional
    t = np.arange(0, 6, 0.01)
    u = 2 * DEG * np.sin(2 * np.pi * 0.9 * t) * (t > 1)
    shifted = np.interp(t - 0.3125, t, u)
    r = control.forced_response(m.with_values(tau_eta=0.0).ss(), t, shifted)
    assert_allclose(m.simulate(t, u), r.outputs, atol=1e-12)


def test_roll_step_response_matches_the_analytic_solution():
    l_p, l_xi, tau = -3.7253, -4.3589, 0.2009
    m = roll_model()
    t = np.arange(0, 3, 0.001)
    a = 0.5 * DEG
    y = m.step_response(t, amplitude=a)
    ts = np.clip(t - tau, 0, None)
    p = -(l_xi * 180 / np.pi) * a / l_p * (1 - np.exp(l_p * ts))
    phi = -(l_xi * 180 / np.pi) * a / l_p * (ts - (1 - np.exp(l_p * ts)) / -l_p)
    # the step passes the delay between samples: error of about one sample
    assert_allclose(y[1], p, atol=2e-3 * np.abs(p).max())
    assert_allclose(y[0], phi, atol=2e-3 * np.abs(phi).max())


def test_short_period_step_response_matches_the_second_order_closed_form():
    m = pitch_model(30.0).with_values(tau_eta=0.0)
    V, m_w, m_q, m_eta = 29.0356, -1.7897, -3.7925, -2.1343 * 180 / np.pi
    t = np.arange(0, 4, 0.01)
    y = m.step_response(t, amplitude=DEG)
    wn, z = np.sqrt(-m_w * V), -m_q / (2 * np.sqrt(-m_w * V))
    wd = wn * np.sqrt(1 - z ** 2)
    # q/eta = m_eta s / (s² - m_q s - m_w V): q(t) = m_eta/wd e^{-z wn t} sin(wd t)
    q = m_eta * DEG / wd * np.exp(-z * wn * t) * np.sin(wd * t)
    assert_allclose(y[1], q, atol=1e-10)


def test_inputs_before_t0_are_held_at_their_first_value():
    m = roll_model()
    t = np.arange(0, 1, 0.01)
    y = m.simulate(t, np.full(t.size, DEG))            # constant from before t0
    y0 = m.with_values(tau_xi=0.0).simulate(t, np.full(t.size, DEG))
    assert_allclose(y, y0, atol=1e-14)


def test_zoh_and_foh_agree_for_piecewise_constant_inputs_at_the_steps():
    m = roll_model().with_values(tau_xi=0.0)
    t = np.arange(0, 2, 0.01)
    u = np.full(t.size, DEG)
    assert_allclose(m.simulate(t, u, method="zoh"), m.simulate(t, u), atol=1e-12)


def test_nonuniform_time_is_propagated_exactly():
    m = roll_model().with_values(tau_xi=0.0)
    tu = np.arange(0, 1, 0.01)
    uu = DEG * np.sin(7 * tu)
    # an extra sample on a straight segment changes nothing under first-order hold
    t = np.sort(np.concatenate([tu, [0.555]]))
    y = m.simulate(t, np.interp(t, tu, uu))
    keep = t != 0.555
    assert_allclose(y[:, keep], m.simulate(tu, uu), atol=1e-13)


def test_simulate_rejects_wrong_input_shape():
    with pytest.raises(ModelError, match="shape"):
        pitch_model(30.0).simulate(np.arange(10) * 0.01, np.zeros((2, 10)))


# -- parameters, vectors, copies --------------------------------------------------------
def test_theta_as_mapping_series_or_free_vector():
    m = pitch_model(30.0).with_fixed("V_T")
    assert m.free_names == ["m_w", "m_q", "m_eta", "tau_eta"]
    A1 = m.matrices({"m_q": -5.0})[0]
    A2 = m.matrices(m.nominal.drop("V_T").replace(-3.7925, -5.0))[0]
    A3 = m.matrices([-1.7897, -5.0, -2.1343, 0.3125])[0]
    assert_allclose(A1, A2)
    assert_allclose(A1, A3)
    assert_allclose(m.free_values({"m_q": -5.0}), [-1.7897, -5.0, -2.1343, 0.3125])
    with pytest.raises(ModelError, match="unknown parameter"):
        m.matrices({"m_alpha": 1.0})
    with pytest.raises(ModelError, match="expected 4"):
        m.matrices([1.0, 2.0])


def test_with_free_with_fixed_with_values_return_new_models():
    m = pitch_model(30.0)
    f = m.with_free(["m_w", "m_q"], only=True)
    assert f.free_names == ["m_w", "m_q"]
    assert m.free_names == ["V_T", "m_w", "m_q", "m_eta", "tau_eta"]
    assert m.with_fixed("tau_eta").with_free("tau_eta").free_names == m.free_names
    assert m.with_values(m_w=-2.0).nominal["m_w"] == -2.0
    assert m.nominal["m_w"] == -1.7897
    assert m.with_bounds(m_q=(-10.0, 0.0)).bounds["m_q"] == (-10.0, 0.0)
    with pytest.raises(ModelError):
        m.with_fixed("z_w")


def test_parameter_bounds_must_be_ordered():
    with pytest.raises(ModelError, match="bounds"):
        Parameter("a", 0.0, bounds=(1.0, -1.0))


def test_build_with_wrong_shapes_is_a_model_error():
    with pytest.raises(ModelError, match="shapes"):
        LinearModel("bad", ["x"], ["u"], ["y"], [Parameter("a", 1.0)],
                    lambda p: ([[p["a"]]], [[1.0, 2.0]], [[1.0]], [[0.0]]))


def test_models_pickle():
    for name in ("pitch", "yaw", "roll", "heave_pitch"):
        m = _rig(name)
        m2 = pickle.loads(pickle.dumps(m))
        assert_allclose(m2.matrices()[0], m.matrices()[0])
    tf = transfer_function_model("g", ["b0"], ["a1", "a0"], nominal={"b0": 1, "a1": 2, "a0": 3})
    assert_allclose(pickle.loads(pickle.dumps(tf)).matrices()[0], tf.matrices()[0])


# -- Jacobians ----------------------------------------------------------------------------
def test_jacobians_of_affine_rig_models_are_exact():
    m = pitch_model(30.0)
    dA, dB, dC, dD = m.jacobians()
    assert dA.shape == (5, 2, 2) and dB.shape == (5, 2, 1) and dC.shape == (5, 2, 2)
    i = m.free_names.index
    assert_allclose(dA[i("V_T")], [[0, 1], [0, 0]], atol=0)
    assert_allclose(dA[i("m_q")], [[0, 0], [0, 1]], atol=0)
    assert_allclose(dB[i("m_eta")], [[0], [180 / np.pi]], rtol=1e-15)
    assert not dA[i("tau_eta")].any() and not dB[i("tau_eta")].any()
    assert_allclose(m.delay_jacobian(), [[0], [0], [0], [0], [1]])


def test_jacobians_of_a_nonlinear_user_model_by_central_differences():
    def build(p):
        return ([[-p["k"] ** 2, 1.0], [0.0, -1.0 / p["c"]]], [[0.0], [p["k"] * p["c"]]],
                [[1.0, 0.0]], [[0.0]])

    m = LinearModel("nl", ["x1", "x2"], ["u"], ["y"],
                    [Parameter("k", 2.0), Parameter("c", 0.5)], build,
                    input_units={"u": "deg"})
    dA, dB, dC, dD = m.jacobians({"k": 1.5, "c": 0.8})
    assert_allclose(dA[0], [[-3.0, 0], [0, 0]], rtol=1e-8)
    assert_allclose(dA[1], [[0, 0], [0, 1 / 0.64]], rtol=1e-8)
    assert_allclose(dB[:, 1, 0], np.array([0.8, 1.5]) * 180 / np.pi, rtol=1e-8)
    assert m._affine is False


# -- transfer-function models ----------------------------------------------------------------
def test_transfer_function_model_matches_its_rational_function_and_delay():
    nom = {"b1": -2.0, "b0": -3.0, "a1": 3.8, "a0": 52.0, "tau": 0.3}
    m = transfer_function_model("q_eta", ["b1", "b0"], ["a1", "a0"], input="eta",
                                output="q", delay="tau", nominal=nom, input_unit="deg")
    assert m.param_names == ["b1", "b0", "a1", "a0", "tau"]
    assert m.inputs == ("eta",) and m.outputs == ("q",)
    w = np.geomspace(0.1, 30, 50)
    s = 1j * w
    H = (nom["b1"] * s + nom["b0"]) / (s ** 2 + nom["a1"] * s + nom["a0"]) \
        * np.exp(-s * nom["tau"]) * 180 / np.pi
    assert_allclose(m.frequency_response(w)[0, 0], H, rtol=1e-10)


def test_biproper_transfer_function_with_fixed_coefficients():
    m = transfer_function_model("lead", ["b1", 2.0], [5.0], nominal={"b1": 1.0})
    assert m.param_names == ["b1"]
    w = np.array([0.0, 1.0, 100.0])
    assert_allclose(m.frequency_response(w)[0, 0], (1j * w + 2) / (1j * w + 5), rtol=1e-12)
    with pytest.raises(ModelError):
        transfer_function_model("bad", ["a", "b", "c"], ["d"])


def test_modes_table_columns():
    df = sid.models.roll_model().modes()
    assert list(df.columns) == ["eigenvalue", "wn_rad_s", "zeta", "time_constant_s",
                                "period_s", "kind"]
    assert "integrator_0" in df.index


# -- the one discretisation core (sidlib.models.discrete) ------------------------------
from sidlib.models import (RIG_MODEL_SPECS, discretise, discretise_noise,  # noqa: E402
                           simulate_linear_batch, simulate_states)


def _random_stable(rng, n, m, r):
    """A random stable system: eigenvalues with real parts in [-6, -0.3]."""
    Q = np.linalg.qr(rng.standard_normal((n, n)))[0]
    lam = -rng.uniform(0.3, 6.0, n)
    T = np.triu(rng.standard_normal((n, n)), 1)
    A = Q @ (np.diag(lam) + T) @ Q.T
    return A, rng.standard_normal((n, m)), rng.standard_normal((r, n)), rng.standard_normal((r, m))


@pytest.mark.parametrize("seed", range(4))
@pytest.mark.parametrize("method", ["foh", "zoh"])
def test_discretisation_core_equals_control_forced_response(seed, method):
    rng = np.random.default_rng(seed)
    n, m, r = 1 + seed, 1 + seed % 2, 2
    A, B, C, D = _random_stable(rng, n, m, r)
    t = np.arange(0.0, 5.0, 0.02)
    U = rng.standard_normal((m, t.size))
    x0 = rng.standard_normal(n)
    sys = control.ss(A, B, C, D)
    if method == "zoh":                      # the held input: python-control's own sampling
        sys = control.sample_system(sys, 0.02, method="zoh")
    ref = control.forced_response(sys, t if method == "foh" else None, U, X0=x0,
                                  return_x=True)
    X = simulate_states(A, B, t, U, x0, method=method)
    assert_allclose(X, ref.states, atol=1e-10 * np.abs(ref.states).max())
    Y = simulate_linear_batch(A[None], B[None], C[None], D[None], t, U, x0[None], method=method)
    assert_allclose(Y[0], ref.outputs, atol=1e-10 * np.abs(ref.outputs).max())


def test_batched_discretisation_equals_one_system_at_a_time_and_scipy_zoh():
    import scipy.signal

    rng = np.random.default_rng(7)
    systems = [_random_stable(rng, 3, 2, 1) for _ in range(4)]
    A = np.stack([s[0] for s in systems])
    B = np.stack([s[1] for s in systems])
    for method in ("foh", "zoh"):
        batch = discretise(A, B, 0.05, method)
        for i, (Ai, Bi, Ci, Di) in enumerate(systems):
            for Mb, Mi in zip(batch, discretise(Ai, Bi, 0.05, method)):
                assert_allclose(Mb[i], Mi, rtol=1e-13, atol=1e-15)
    Ad, Bd, *_ = scipy.signal.cont2discrete((A[0], B[0], np.eye(3), np.zeros((3, 2))), 0.05)
    Phi, G0, G1 = discretise(A[0], B[0], 0.05, "zoh")
    # the eigendecomposition path is accurate relative to the matrix's norm (~1e-16 here),
    # not entry by entry: Phi[0, 1] ~ 3e-5 differs from scipy's by 4e-17
    assert_allclose(Phi, Ad, rtol=1e-12, atol=1e-15 * np.abs(Ad).max())
    assert_allclose(G0, Bd, rtol=1e-12, atol=1e-15 * np.abs(Bd).max())
    assert not G1.any()


def test_defective_system_falls_back_to_step_by_step_and_stays_exact():
    A = np.array([[-1.0, 1.0], [0.0, -1.0]])             # a Jordan block: no modal basis
    B = np.array([[0.0], [1.0]])
    t = np.arange(0.0, 4.0, 0.01)
    u = np.sin(3 * t)[None]
    ref = control.forced_response(control.ss(A, B, np.eye(2), 0), t, u, return_x=True)
    assert_allclose(simulate_states(A, B, t, u), ref.states, atol=1e-12)


def test_nonuniform_steps_equal_an_ode_solution_of_the_interpolated_input():
    from scipy.integrate import solve_ivp

    rng = np.random.default_rng(3)
    A, B, C, D = _random_stable(rng, 2, 1, 1)
    t = np.cumsum(np.r_[0.0, rng.uniform(0.005, 0.03, 150)])
    u = np.sin(2 * t)[None]
    # python-control needs uniform steps; a tight ODE solve of the linearly
    # interpolated input (first-order hold) is the reference here
    ref = solve_ivp(lambda s, x: A @ x + B[:, 0] * np.interp(s, t, u[0]), (t[0], t[-1]),
                    np.zeros(2), t_eval=t, rtol=1e-11, atol=1e-13, max_step=0.005)
    assert_allclose(simulate_states(A, B, t, u), ref.y, atol=1e-9)


def test_discretise_rejects_an_unknown_hold():
    with pytest.raises(ModelError, match="'foh' or 'zoh'"):
        discretise([[0.0]], [[1.0]], 0.1, "tustin")


def test_discrete_noise_keeps_the_stationary_covariance():
    import scipy.linalg

    A, G = np.array([[0.0, 1.0], [-25.0, -2.0]]), np.array([[0.0], [1.0]])
    P = scipy.linalg.solve_continuous_lyapunov(A, -G @ G.T)
    Phi, L = discretise_noise(A, G, 0.01)
    # a stationary process stays stationary: P = Phi P Phi' + Qd
    assert_allclose(Phi @ P @ Phi.T + L @ L.T, P, rtol=1e-10, atol=1e-14)


def test_servo_linear_and_limited_paths_agree_with_the_core_and_python_control():
    t = np.arange(0.0, 2.0, 0.01)
    cmd = np.deg2rad(3.0) * np.sin(2 * np.pi * 1.3 * t)
    servo = sid.actuator.PAPER_SERVO
    ref = control.forced_response(servo.transfer_function(), t, cmd).outputs
    assert_allclose(servo.simulate(t, cmd), ref, atol=1e-12)
    wide = dataclasses.replace(sid.actuator.PAPER_SERVO, rate_limit_dps=1e9, position_limit_deg=1e9)
    assert_allclose(wide.simulate(t, cmd, max_step_s=0.01), ref, atol=1e-12)


def test_rig_axis_integration_is_the_core_zoh_of_mid_step_inputs():
    m = sid.rig.truth_model("pitch")
    dtf = 0.001
    t = np.arange(0.0, 3.0, dtf)
    u = np.deg2rad(1.0) * np.sin(2 * np.pi * 0.7 * t)
    gust = np.zeros_like(u)
    q, theta, n_stop = sid.rig._simulate_axis(m, u, gust, dtf, limit_rad=None, axis="pitch")
    A, B, C, D = m.matrices()
    u_mid = np.r_[0.5 * (u[:-1] + u[1:]), u[-1]]
    sampled = control.sample_system(control.ss(A, B, C, D), dtf, method="zoh")
    ref = control.forced_response(sampled, None, u_mid[None]).outputs    # D = 0
    assert n_stop == 0
    assert_allclose(theta, ref[0], atol=1e-12)
    assert_allclose(q, ref[1], atol=1e-12)


def test_tdoe_linear_path_uses_the_core_and_equals_the_model_simulation():
    from sidlib.estimation import tdoe

    m = pitch_model(30.0)
    t = np.arange(0.0, 6.0, 0.01)
    u = np.deg2rad(1.0) * np.sign(np.sin(2 * np.pi * 0.5 * t)) * (t > 1)
    y = m.simulate(t, u)
    r = tdoe(t, u[None], y, m, colored=False, warn=False)
    assert_allclose(np.asarray(r.outputs).T, y, atol=1e-9)   # started at the truth
    A, B, C, D = m.matrices()
    ud = sid.models.delay_inputs(t, u[None], m.delays_s())
    assert_allclose(simulate_linear_batch(A[None], B[None], C[None], D[None], t, ud)[0],
                    y, atol=1e-13)


# -- the rig models are one table ------------------------------------------------------
def test_every_rig_model_spec_builds_its_factory_model():
    for name, spec in RIG_MODEL_SPECS.items():
        m = _rig(name)
        assert m.states == tuple(spec.states) and m.outputs == tuple(spec.outputs)
        assert m.param_names == [p[0] for p in spec.params]
        assert m.delays == {spec.input: spec.params[-1][0]}
        assert m.input_units == {spec.input: "deg"}
        assert all(m.units[k] for k in m.param_names)
        assert all(p.description for p in m.params)


def test_rig_model_nominals_are_hawk_table_2():
    for axis in ("pitch", "yaw", "roll"):
        assert _rig(axis).nominal.to_dict() == sid.hawk.TABLE2_ESTIMATES[axis]
    hp = heave_pitch_model(airspeed_mps=25.0).nominal
    assert hp["z_q"] == 25.0 and hp["z_w"] == 0.0 and hp["z_eta"] == 0.0
    assert hp["m_eta"] == sid.hawk.TABLE2_ESTIMATES["pitch"]["m_eta"]


def test_roll_model_takes_no_airspeed():
    with pytest.raises(ModelError, match="no airspeed"):
        RIG_MODEL_SPECS["roll"].model(30.0)


# -- import direction: hawk <- models <- actuator <- rig -------------------------------
def _sidlib_imports(path):
    import ast

    tree = ast.parse(path.read_text())
    out = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.ImportFrom) and node.level:
            mod = (node.module or "").split(".")[0]
            out |= {mod} if mod else {a.name for a in node.names}
        elif isinstance(node, ast.ImportFrom) and (node.module or "").startswith("sidlib"):
            out.add(node.module.split(".")[1] if "." in node.module else "")
    return out


def test_hawk_is_plain_data_and_models_import_neither_estimation_rig_nor_actuator():
    import pathlib

    root = pathlib.Path(sid.__file__).parent
    assert _sidlib_imports(root / "hawk.py") <= {"exceptions"}
    for f in (root / "models").glob("*.py"):
        assert not _sidlib_imports(f) & {"estimation", "rig", "actuator", "compat"}, f
    assert sid.actuator.PAPER_SERVO.coefficients == pytest.approx(
        (sid.hawk.SERVO_WN2_RAD2_S2, sid.hawk.SERVO_2ZETA_WN_RAD_S), rel=1e-14)
