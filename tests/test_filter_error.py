"""The filter-error method (issue 13, item 3) and tdoe's refusal of unstable systems.

The cases are a small-UAV short period, states ``w`` [m/s] and ``q`` [rad/s],
outputs ``alpha = w/V`` [rad] and ``q``, elevator ``de`` [rad], simulated
exactly (zero-order hold, process noise by its exact discrete covariance) so
that the truth is known.
"""

import numpy as np
import pytest
import scipy.linalg

import sidlib as sid
from sidlib.estimation import METHODS, estimate, fem, tdoe
from sidlib.exceptions import EstimationError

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
    for k in range(N):
        X[:, k] = x
        Z[:, k] = C @ x + rng.normal(0.0, sigma)
        U[k] = pilot[k] + feedback[0] * Z[0, k] + feedback[1] * Z[1, k]
        x = Phi @ x + G[:, 0] * U[k] + Lq @ rng.normal(size=n)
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
        est_oe.append(tdoe(t, U, Z, model, warn=False).params[names].to_numpy())
    est_fe, se_fe, est_oe = map(np.array, (est_fe, se_fe, est_oe))
    scatter = est_fe.std(axis=0, ddof=1)
    ratio = scatter / se_fe.mean(axis=0)
    assert np.all((ratio > 0.75) & (ratio < 1.33)), dict(zip(names, ratio))
    bias = (est_fe.mean(axis=0) - np.array(list(STABLE.values()))) / scatter
    assert np.all(np.abs(bias) < 0.3), dict(zip(names, bias))
    assert np.all(scatter < est_oe.std(axis=0, ddof=1)), (scatter, est_oe.std(axis=0, ddof=1))
