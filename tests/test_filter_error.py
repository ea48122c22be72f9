"""The filter-error method (issue 13, item 3) and tdoe's refusal of unstable systems.

The cases are a small-UAV short period, states ``w`` [m/s] and ``q`` [rad/s],
outputs ``alpha = w/V`` [rad] and ``q``, elevator ``de`` [rad], simulated
exactly (zero-order hold, process noise by its exact discrete covariance) so
that the truth is known.  The last test takes the rig models (pitch, yaw, roll)
under a first-order gust of 0.5 s, the records of tests/gust_cases.py.
"""

import warnings

import numpy as np
import pytest
import scipy.linalg

import sidlib as sid
from sidlib.estimation import METHODS, estimate, fem, tdoe
from sidlib.exceptions import EstimationError

from gust_cases import gust_case, gust_spec
from test_estimation_montecarlo import _fdoe_monte_carlo

V = 25.0        # airspeed, m/s
DT = 0.01       # s

#: Unstable short period (M_w > 0, issue 13): eigenvalues +0.5 and -4 1/s.
UNSTABLE = {"Z_w": -1.5, "M_w": 0.2, "M_q": -2.0, "M_de": -12.8}
#: A stable one.
STABLE = {"Z_w": -3.0, "M_w": -0.3, "M_q": -3.0, "M_de": -12.8}


def _build(p):
    return ([[p["Z_w"], V], [p["M_w"], p["M_q"]]], [[0.0], [p["M_de"]]],
            [[1.0 / V, 0.0], [0.0, 1.0]], [[0.0], [0.0]])


def uav_model(values):
    P = sid.models.Parameter
    return sid.models.LinearModel(
        "uav_pitch", ["w", "q"], ["de"], ["alpha", "q"],
        [P("Z_w", values["Z_w"], unit="1/s"), P("M_w", values["M_w"], unit="1/(m·s)"),
         P("M_q", values["M_q"], unit="1/s"), P("M_de", values["M_de"], unit="1/s²")],
        _build)


def simulate(truth, seed, *, f=(0.0, 0.0), sigma=(0.002, 0.005), feedback=(0.0, 0.0),
             duration_s=12.0, amplitude_rad=0.02):
    """Exact zoh simulation with process noise F = diag(f) and output feedback.

    ``de_k = pilot_k + k_alpha z_alpha,k + k_q z_q,k`` from the *measured*
    outputs (an unstable aircraft is flown closed loop); the recorded input
    is the total ``de``.
    """
    rng = np.random.default_rng(seed)
    N = int(round(duration_s / DT))
    t = np.arange(N) * DT
    A, B, C, D = uav_model(truth).matrices()
    n = 2
    M = np.zeros((3, 3))
    M[:2, :2], M[:2, 2:] = A * DT, B * DT
    E = scipy.linalg.expm(M)
    Phi, G = E[:2, :2], E[:2, 2:]
    Fq = np.diag(np.asarray(f, float) ** 2)
    W = np.zeros((2 * n, 2 * n))
    W[:n, :n], W[:n, n:], W[n:, n:] = -A * DT, Fq * DT, A.T * DT
    EW = scipy.linalg.expm(W)
    Qd = Phi @ EW[:n, n:]
    Lq = np.linalg.cholesky(0.5 * (Qd + Qd.T) + 1e-300 * np.eye(n)) if np.any(f) else np.zeros((n, n))
    pilot = np.zeros(N)                 # a 3-2-1-1 of 0.4 s pulses from t = 1 s
    for k0, k1, s in ((100, 220, 1), (220, 300, -1), (300, 340, 1), (340, 380, -1)):
        pilot[k0:k1] = amplitude_rad * s
    x = np.zeros(n)
    X, Z, U = np.zeros((n, N)), np.zeros((2, N)), np.zeros(N)
    # the draws in one call, the same numbers in the same order as two calls a step:
    # the measurement noise (scaled as rng.normal(0.0, sigma) scales it), then the process noise
    e = rng.standard_normal((N, 2 + n))
    v = 0.0 + np.asarray(sigma, float) * e[:, :2]
    for k in range(N):
        X[:, k] = x
        Z[:, k] = C @ x + v[k]
        U[k] = pilot[k] + feedback[0] * Z[0, k] + feedback[1] * Z[1, k]
        x = Phi @ x + G[:, 0] * U[k] + Lq @ e[k, 2:]
    return t, U[None], Z


def test_fem_is_registered_everywhere():
    assert METHODS["fem"] is fem
    from sidlib import cli
    ns = cli.build_parser().parse_args(["estimate", "x.csv", "--model", "pitch",
                                        "--method", "fem"])
    assert ns.method == "fem"


def test_fem_refuses_a_nonlinear_model():
    model, _ = sid.estimation.longitudinal_model()
    t = np.arange(0, 2, 0.02)
    with pytest.raises(EstimationError, match="extended Kalman filter"):
        fem(t, np.zeros((1, t.size)), np.zeros((4, t.size)), model)


def test_fem_equals_output_error_without_process_noise():
    t, U, Z = simulate(STABLE, 1, amplitude_rad=0.03)
    model = uav_model({k: 0.8 * v for k, v in STABLE.items()})
    r_oe = tdoe(t, U, Z, model)
    r_fe = fem(t, U, Z, model, hold="foh")
    assert r_fe.converged and r_fe.method == "fem"
    names = list(STABLE)
    # the intensities go to zero (reported fixed there) or are negligible
    for k in ("f_w", "f_q"):
        val = r_fe.params.get(k, r_fe.fixed.get(k))
        assert val is not None and val < 1e-3 * (1.0 if k == "f_q" else V)
    diff = (r_fe.params[names] - r_oe.params[names]).abs()
    assert (diff < 0.1 * r_oe.std_errors[names]).all(), diff / r_oe.std_errors[names]
    np.testing.assert_allclose(r_fe.std_errors[names], r_oe.std_errors[names], rtol=0.1)
    # the measurement noise is the output-error residual variance
    np.testing.assert_allclose(r_fe.noise[["alpha", "q"]], r_oe.noise[["alpha", "q"]], rtol=0.05)


def test_fem_with_no_process_noise_at_all_is_output_error():
    """``process_noise=[]`` (no intensity to estimate) is output error itself."""
    t, U, Z = simulate(STABLE, 2, amplitude_rad=0.03)
    model = uav_model({k: 0.9 * v for k, v in STABLE.items()})
    r_oe = tdoe(t, U, Z, model)
    r_fe = fem(t, U, Z, model, process_noise=[])
    assert r_fe.converged and not any(k.startswith("f_") for k in r_fe.params.index)
    names = list(STABLE)
    # the same optimum up to the two fits' stopping rules (measured 1.4e-3 s.e.); a
    # 1e-6 floor column keeps the filter's Riccati equation regular (1e-12 of Qd)
    assert ((r_fe.params[names] - r_oe.params[names]).abs()
            < 1e-2 * r_oe.std_errors[names]).all()
    np.testing.assert_allclose(r_fe.std_errors[names], r_oe.std_errors[names], rtol=5e-3)


@pytest.fixture(scope="module")
def unstable_record():
    return simulate(UNSTABLE, 7, f=(0.3, 0.05), feedback=(0.0, 0.2), duration_s=12.0)


def test_fem_identifies_an_unstable_short_period(unstable_record):
    t, U, Z = unstable_record
    model = uav_model({"Z_w": -1.0, "M_w": 0.0, "M_q": -1.0, "M_de": -8.0})
    r = fem(t, U, Z, model, hold="zoh")
    assert r.converged
    truth = dict(UNSTABLE, f_w=0.3, f_q=0.05)
    err = (r.params[list(truth)] - np.array(list(truth.values()))) / r.std_errors[list(truth)]
    assert (err.abs() < 3.0).all(), err
    assert r.params["M_w"] > 0          # it says the aircraft is unstable
    np.testing.assert_allclose(r.noise[["alpha", "q"]], [0.002 ** 2, 0.005 ** 2], rtol=0.3)
    assert r.to_dict()["method"] == "fem"


def test_tdoe_refuses_an_unstable_short_period(unstable_record):
    t, U, Z = unstable_record
    with pytest.raises(EstimationError, match="method='fem'"):
        tdoe(t, U, Z, uav_model(UNSTABLE))
    # through the front end (start from fdoe) it refuses too, or gets it right
    try:
        r = estimate((t, U, Z), uav_model({"Z_w": -1.0, "M_w": 0.0, "M_q": -1.0,
                                           "M_de": -8.0}), method="tdoe")
    except EstimationError as e:
        assert "fem" in str(e)
    else:
        err = (r.params[list(UNSTABLE)] - np.array(list(UNSTABLE.values()))) / r.std_errors
        assert (err.abs() < 3.0).all(), err


def test_tdoe_still_fits_a_stable_system():
    t, U, Z = simulate(STABLE, 3, amplitude_rad=0.03)
    r = tdoe(t, U, Z, uav_model(STABLE))
    assert r.converged


@pytest.mark.slow
def test_fem_bounds_match_the_scatter_under_turbulence():
    """Monte Carlo: fem's bounds are honest and its estimates beat output error's."""
    seeds = range(40)     # 40: the ratio is known to ~11 %, hence [0.75, 1.33]
    model = uav_model(STABLE)
    names = list(STABLE)
    est_fe, se_fe, est_oe = [], [], []
    for s in seeds:
        t, U, Z = simulate(STABLE, 100 + s, f=(0.4, 0.06), duration_s=10.0, amplitude_rad=0.03)
        r = fem(t, U, Z, model, hold="zoh", warn=False)
        est_fe.append(r.params[names].to_numpy())
        se_fe.append(r.std_errors[names].to_numpy())
        # output error's estimates only: its coloured-residual bound is not needed here
        est_oe.append(tdoe(t, U, Z, model, warn=False, colored=False).params[names].to_numpy())
    est_fe, se_fe, est_oe = map(np.array, (est_fe, se_fe, est_oe))
    scatter = est_fe.std(axis=0, ddof=1)
    ratio = scatter / se_fe.mean(axis=0)
    assert np.all((ratio > 0.75) & (ratio < 1.33)), dict(zip(names, ratio))
    bias = (est_fe.mean(axis=0) - np.array(list(STABLE.values()))) / scatter
    assert np.all(np.abs(bias) < 0.3), dict(zip(names, bias))
    assert np.all(scatter < est_oe.std(axis=0, ddof=1)), (scatter, est_oe.std(axis=0, ddof=1))


# ---------------------------------------------------------------------------
# coloured gusts as shaping-filter states (gust_state)
# ---------------------------------------------------------------------------

TAU_G = 0.5     # gust correlation time, s


def simulate_gust(truth, seed, *, gust_rms=1.0, tau_s=TAU_G, sigma=(0.002, 0.005),
                  duration_s=12.0, amplitude_rad=0.03):
    """Exact zoh simulation with a first-order gust ``w_g`` entering like ``w``.

    ``x' = A x + A[:, w] w_g + B de``, ``w_g' = −w_g/τ + f e``, ``f = rms √(2/τ)``:
    the augmented system is discretised exactly (its noise by Van Loan).
    """
    rng = np.random.default_rng(seed)
    N = int(round(duration_s / DT))
    t = np.arange(N) * DT
    A, B, C, _ = uav_model(truth).matrices()
    Aa = np.zeros((3, 3))
    Aa[:2, :2], Aa[:2, 2], Aa[2, 2] = A, A[:, 0], -1.0 / tau_s
    Ba = np.vstack([B, [[0.0]]])
    f = gust_rms * np.sqrt(2.0 / tau_s)
    Phi, Lq = sid.models.discretise_noise(Aa, np.array([[0.0], [0.0], [f]]), DT)
    _, G0, _ = sid.models.discretise(Aa, Ba, DT, "zoh")
    de = np.zeros(N)
    for k0, k1, s in ((100, 220, 1), (220, 300, -1), (300, 340, 1), (340, 380, -1)):
        de[k0:k1] = amplitude_rad * s
    x = np.array([0.0, 0.0, gust_rms * rng.normal()])
    Z = np.zeros((2, N))
    e = rng.standard_normal((N, 5))      # per step: measurement noise (2), then process noise (3)
    v = 0.0 + np.asarray(sigma, float) * e[:, :2]
    for k in range(N):
        Z[:, k] = C @ x[:2] + v[k]
        x = Phi @ x + G0[:, 0] * de[k] + Lq @ e[k, 2:]
    return t, de[None], Z


GUST = {"w_g": {"enters": "w", "tau_s": TAU_G, "unit": "m/s"}}


def test_gust_state_augments_the_model():
    from sidlib.estimation import filter_error as fe
    model = uav_model(STABLE)
    spec = {"w_g": {"enters": "w", "tau_s": 0.5}, "q_g": {"enters": {"q": "-w"}, "tau_s": 2.0,
                                                         "estimate_tau": True},
            "c_g": {"enters": [0.0, 3.0], "tau_s": 1.0}}
    gusts = fe._gust_states(model, spec)
    t = np.arange(10) * DT
    prob = fe._FilterProblem(model, t, np.zeros((1, 10)), np.zeros((2, 10)), list(STABLE),
                             np.zeros((2, 0)), [], x0=None, bias=(), hold="zoh", gusts=gusts)
    assert prob.names == list(STABLE) + ["f_w_g", "f_q_g", "f_c_g", "tau_q_g"]
    th = np.array([STABLE[k] for k in STABLE] + [1.0, 1.0, 1.0, 3.0])
    A, B, C, D = prob.matrices(th[None])
    A0, B0, C0, _ = model.matrices()
    np.testing.assert_allclose(A[0, :2, :2], A0)
    np.testing.assert_allclose(A[0, :2, 2], A0[:, 0])                    # like w
    np.testing.assert_allclose(A[0, :2, 3], [0.0, -A0[1, 0]])           # q' -= M_w q_g
    np.testing.assert_allclose(A[0, :2, 4], [0.0, 3.0])                 # fixed column
    np.testing.assert_allclose(np.diag(A[0])[2:], [-2.0, -1.0 / 3.0, -1.0])   # tau_q_g estimated
    assert np.all(B[0, 2:] == 0) and np.all(C[0, :, 2:] == 0)
    assert prob.G.shape == (5, 3) and np.all(prob.G[2:] == np.eye(3))
    for bad, match in (({"x": {"enters": "z", "tau_s": 1.0}}, "not a state"),
                       ({"x": {"enters": "w", "tau_s": -1.0}}, "positive"),
                       ({"x": {"enters": "w"}}, "tau_s"),
                       ({"x": {"enters": [0.0], "tau_s": 1.0}}, "column"),
                       ({"w": {"enters": "w", "tau_s": 1.0}}, "differ"),
                       ({"x": {"enters": "w", "tau_s": 1.0, "tau": 2}}, "unknown keys")):
        with pytest.raises(EstimationError, match=match):
            fe._gust_states(model, bad)


def test_rig_gust_state_matches_where_the_rig_applies_its_gust():
    from sidlib import rig
    from sidlib.estimation import filter_error as fe
    for axis, name in (("pitch", "w_g"), ("yaw", "v_g"), ("roll", "p_g")):
        model = rig.truth_model(axis)
        spec = rig.gust_state(axis, airspeed_mps=29.0)
        (g,) = fe._gust_states(model, spec)
        A = model.matrices()[0]
        np.testing.assert_allclose(g.column(A[None])[0], rig._gust_column(model, axis, A))
        assert g.name == name and g.tau_s > 0


def test_rig_gust_state_asks_for_the_airspeed_of_the_run():
    # the correlation time is L/V: never the paper's 30 m/s unasked
    from sidlib import hawk, rig
    from sidlib.exceptions import InputError
    with pytest.raises(InputError, match="needs the run's tunnel speed"):
        rig.gust_state("pitch")
    with pytest.raises(InputError, match="above 0"):
        rig.gust_state("yaw", airspeed_mps=0.0)
    fast, paper = (rig.gust_state("pitch", airspeed_mps=v)["w_g"]["tau_s"]
                   for v in (2 * hawk.AIRSPEED_MPS, hawk.AIRSPEED_MPS))
    assert fast == pytest.approx(paper / 2, rel=1e-12)


def test_fem_with_a_gust_state_recovers_the_truth():
    t, U, Z = simulate_gust(STABLE, 11, gust_rms=1.0)
    r = fem(t, U, Z, uav_model({k: 0.8 * v for k, v in STABLE.items()}), hold="zoh",
            gust_state=GUST)
    assert r.converged and "f_w_g" in r.params and "f_w" not in r.params
    truth = dict(STABLE, f_w_g=np.sqrt(2.0 / TAU_G))
    err = (r.params[list(truth)] - np.array(list(truth.values()))) / r.std_errors[list(truth)]
    assert (err.abs() < 3.0).all(), err
    assert r.info["gust_states"]["w_g"]["tau_s"] == TAU_G
    assert abs(r.info["gust_states"]["w_g"]["rms"] - 1.0) < 3 * r.std_errors["f_w_g"] * np.sqrt(TAU_G / 2)
    assert r.units["f_w_g"] == "m/s/√s"
    # the correlation time estimated too
    r2 = fem(t, U, Z, uav_model(STABLE), hold="zoh",
             gust_state={"w_g": dict(GUST["w_g"], tau_s=0.3, estimate_tau=True)})
    assert r2.converged
    assert abs(r2.params["tau_w_g"] - TAU_G) < 3 * r2.std_errors["tau_w_g"]


@pytest.mark.slow
def test_fem_with_a_gust_state_is_honest_under_coloured_gusts():
    """Monte Carlo, a 0.5 s gust: with the shaping-filter state fem's bounds are honest.

    24 seeds (the ratio is known to ~15 %, hence [0.7, 1.45]; a bias to ~0.2
    scatter, hence 0.6).  Measured on 32 seeds: ratios 0.82–1.21, biases
    below 0.37 scatter; the same fits with white process noise instead are
    biased by 1.4–9.8 scatters with ratios 1.4–2.1 (the module docstring).
    """
    names = list(STABLE)
    truth = np.array(list(STABLE.values()) + [np.sqrt(2.0 / TAU_G)])
    est, se, est_oe = [], [], []
    for s in range(24):
        t, U, Z = simulate_gust(STABLE, 1000 + s, gust_rms=1.0, duration_s=10.0)
        r = fem(t, U, Z, uav_model(STABLE), hold="zoh", gust_state=GUST, warn=False,
                on_singular="warn")
        est.append(r.params[names + ["f_w_g"]].to_numpy())
        se.append(r.std_errors[names + ["f_w_g"]].to_numpy())
        est_oe.append(tdoe(t, U, Z, uav_model(STABLE), warn=False, on_singular="warn",
                           colored=False).params[names].to_numpy())   # estimates only
    est, se, est_oe = map(np.array, (est, se, est_oe))
    scatter = est.std(axis=0, ddof=1)
    ratio = scatter / se.mean(axis=0)
    assert np.all((ratio > 0.7) & (ratio < 1.45)), ratio
    bias = (est.mean(axis=0) - truth) / scatter
    assert np.all(np.abs(bias) < 0.6), bias
    assert np.all(scatter[:4] < est_oe.std(axis=0, ddof=1)), (scatter, est_oe.std(axis=0, ddof=1))


# ---------------------------------------------------------------------------
# the rig models (pitch, yaw, roll) under a first-order gust of 0.5 s (issue 13)
# ---------------------------------------------------------------------------

#: Records per axis of the slow test below: fem + fdoe on each, ~1.5-2.5 s a record.
N_RIG_GUST = 24


@pytest.mark.slow
@pytest.mark.parametrize("case", ["pitch", "yaw", "roll"])
def test_fem_honest_on_the_rig_models_under_a_gust(case):
    """Monte Carlo on the rig models, gust of 0.5 s (tests/gust_cases.py), tau known.

    With 100 seeds (seed 2024, ``benchmarks/fem_gust_montecarlo.py``; the
    module docstring) fem's s.e. / scatter is 0.89-1.10 (pitch), 0.93-1.03
    (yaw), 0.91-0.99 (roll), |bias| / scatter at most 0.26 (pitch m_q), and
    output error scatters 1.5-36 times more; a second set (seed 7) 0.87-1.20,
    |bias| at most 0.14.  With 24 seeds a ratio is known
    to ~15 % (1 sigma) and a bias to ~0.2 scatter, hence the bands below,
    which the bounds that are not honest miss by far: on the same records
    tdoe's plain s.e. / scatter is 0.07-0.49, fdoe's plain reaches 0.29-0.44
    on every axis (and 1.8-2.0 for V_T).
    """
    m, t, eta, Z = gust_case(case, N_RIG_GUST, 5)
    names = m.free_names
    est, se = [], []
    for z in Z:
        r = fem(t, eta[None], z, m, gust_state=gust_spec(case), warn=False)
        assert r.converged
        est.append(r.params[names].to_numpy())
        se.append(r.std_errors[names].to_numpy())
    est, se = np.array(est), np.array(se)
    scatter = est.std(axis=0, ddof=1)
    ratio = se.mean(axis=0) / scatter
    bias = (est.mean(axis=0) - m.nominal[names].to_numpy()) / scatter
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        est_oe = _fdoe_monte_carlo(m, t, eta, Z)[0]
    # measured on these 24 seeds (seed 5): s.e. / scatter 0.79-0.94 (pitch), 0.85-1.11
    # (yaw), 1.05-1.08 (roll); |bias| / scatter at most 0.21, 0.13, 0.36 (roll tau_xi);
    # fdoe scatters 1.24 (pitch m_q) to 20 times more.  White process noise on every
    # state instead of the gust state misses both bands (100 seeds: 0.25-0.82, biases
    # 1.5-4.7 scatters on every axis), as do fdoe's plain bounds (0.35-0.64 somewhere)
    assert np.all((ratio > 0.7) & (ratio < 1.45)), dict(zip(names, ratio.round(3)))
    assert np.all(np.abs(bias) < 0.6), dict(zip(names, bias.round(3)))
    assert np.all(scatter < est_oe.std(axis=0, ddof=1)), dict(zip(names, (est_oe.std(
        axis=0, ddof=1) / scatter).round(2)))
