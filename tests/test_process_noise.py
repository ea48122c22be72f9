"""tdoe's process-noise bound (issue 13): the residuals modelled as the model's response to a gust.

The parts (sampled covariances, FFT products with the Toeplitz maps) against
dense matrices; the whole against the sandwich with the true residual
covariance on records of the roll model under a first-order gust, where the
fitted residuals have lost much of their low-frequency power to the fit and
the autoregressive bound is optimistic.  The Monte Carlo check against the
scatter of the estimates is in tests/test_estimation_montecarlo.py.
"""

import numpy as np
import pytest
from numpy.testing import assert_allclose

import sidlib as sid
from sidlib import mle
from sidlib.exceptions import EstimationError

from gust_cases import DT, NOISE_DEG, _driven, gust_case, residual_covariance

A2 = np.array([[-3.0, 0.0], [1.0, 0.0]])          # a roll-like model: one neutral mode
C2 = np.array([[0.0, 1.0], [1.0, 0.2]])


def _dense_toeplitz(h):
    """The channel maps T_j (n_y N, N) written out: T[(o, k), i] = h[o, k − i]."""
    N = h.shape[-1]
    k = np.arange(N)
    lag = k[:, None] - k[None, :]
    return [np.where(lag >= 0, hj[:, np.clip(lag, 0, None)], 0.0).reshape(-1, N) for hj in h]


def test_the_sampled_covariances_are_those_of_the_dense_maps():
    N, step = 97, 4
    F, b, Cz = mle._gm_noise_system(A2, C2, DT, 0.3)
    K = mle._sampled_covariances(F, b, Cz, N, step)
    rows = (np.arange(2)[:, None] * N + np.arange(0, N, step)[None, :]).ravel()
    for Kj, T in zip(K, _dense_toeplitz(mle._impulse(F, b, Cz, N))):
        Td = T[rows]
        assert_allclose(Kj, Td @ Td.T, rtol=0, atol=1e-13 * np.abs(Kj).max())


def test_the_fft_products_are_those_of_the_dense_maps():
    rng = np.random.default_rng(1)
    N = 97
    F, b, Cz = mle._gm_noise_system(A2, C2, DT, 0.3)
    h = mle._impulse(F, b, Cz, N)
    top = mle._Toeplitz(h)
    X, Y = rng.normal(size=(2, N, 3)), rng.normal(size=(2, N, 3))
    c = np.array([0.7, 1.9])
    Ts = _dense_toeplitz(h)
    for j, T in enumerate(Ts):
        assert_allclose(top.tt(X)[j], T.T @ X.reshape(2 * N, 3), atol=1e-12)
        assert_allclose(top.cum[j].ravel(), np.diag(T @ T.T), atol=1e-14)
    assert_allclose(top.t(Y, c).reshape(2 * N, 3), sum(cj * T @ Yj for cj, T, Yj in zip(c, Ts, Y)),
                    atol=1e-12)


def test_the_gust_model_is_the_generators_gust():
    # the model's discrete gust is the records' (tests/gust_cases: a first-order
    # Gauss-Markov gust, interpolated over a step where the model holds it): the
    # variance it gives every sample is the true one to within the hold's half step
    m = sid.models.roll_model()
    A, _, C, _ = m.matrices()
    N = 1200
    top = mle._Toeplitz(mle._impulse(*mle._gm_noise_system(A, C, DT, 0.5), N))
    gust_var = (A[0, 0] * 0.03) ** 2                 # l_p p_g, p_g of 0.03 rad/s rms
    model = gust_var * top.cum[0] + (np.deg2rad(NOISE_DEG) ** 2)[:, None]
    true = np.diag(residual_covariance("roll", gust=0.03)).reshape(2, N)
    assert_allclose(model[:, 100:], true[:, 100:], rtol=0.03)


def _fitted_residuals(case, n, gust, seed=3):
    """Residuals of ``n`` gust records linearised at the truth, as the fit leaves them."""
    m, t, eta, Z = gust_case(case, n, seed, gust=gust)
    th = m.free_values()
    y0 = m.simulate(t, eta[None])
    G = []
    for j in range(th.size):
        d = np.zeros_like(th)
        d[j] = 1e-6 * max(1.0, abs(th[j]))
        G.append((m.simulate(t, eta[None], theta=th - d) - m.simulate(t, eta[None], theta=th + d))
                 / (2 * d[j]))
    dv = np.stack(G, axis=-1)                                        # (2, N, n_p) residual sens.
    out = []
    for z in Z:
        v, s = z - y0, None
        for _ in range(3):                                           # ML weights, as tdoe's
            s = np.mean(v * v, axis=1) if s is None else np.mean(vh * vh, axis=1)
            WG = dv / s[:, None, None]
            Mi = np.linalg.inv(np.einsum("onp,onq->pq", dv, WG))
            vh = v - dv @ (Mi @ np.einsum("onp,on->p", WG, v))
        out.append((vh, s, Mi))
    return m, t, dv, out


def test_the_bound_is_the_sandwich_with_the_true_residual_covariance():
    # roll under a mild gust: the fitted residuals keep ~60 % of the angle's power;
    # the bound from the estimated gust model is the one the true covariance gives
    # at the same weights (the expected ones)
    m, t, dv, recs = _fitted_residuals("roll", 6, 0.03)
    A, _, C, _ = m.matrices()
    Sx = residual_covariance("roll", gust=0.03)
    G = dv.reshape(-1, dv.shape[-1])
    ratios, short = [], []
    for vh, s, Mi in recs:
        cov, info = mle.process_noise_residual_covariance(vh, dv, s, Mi, A, C, DT,
                                                          full_output=True)
        W = np.repeat(1 / info["residual_var"], t.size)
        WG = G * W[:, None]
        Mb = np.linalg.inv(G.T @ WG)
        exact = np.sqrt(np.diag(Mb @ (WG.T @ Sx @ WG) @ Mb))
        ratios.append(np.sqrt(np.diag(cov)) / exact)
        # the gust it found enters p' (rms l_p * 0.03 rad/s), not phi'
        assert info["gust"]
        assert 0.3 < info["gust_var"][0] / (A[0, 0] * 0.03) ** 2 < 3
        assert info["gust_var"][1] < 0.01 * info["gust_var"][0]
        assert_allclose(info["noise_var"], np.deg2rad(NOISE_DEG) ** 2, rtol=0.35)
        # the autoregressive bound on the same residuals
        ar = np.sqrt(np.diag(mle.autoregressive_residual_covariance(vh, dv, s, Mi)))
        short.append(ar / exact)
    ratios = np.array(ratios)
    # one record's gust estimate is uncertain (its correlation time most), the mean is not
    assert np.all((ratios > 0.5) & (ratios < 2)), ratios
    assert np.all(np.abs(np.log(ratios.mean(axis=0))) < np.log(1.25)), ratios.mean(axis=0)
    assert np.all(np.mean(short, axis=0) < 0.75), np.mean(short, axis=0)


def test_white_residuals_give_the_conventional_bound():
    m, t, dv, _ = _fitted_residuals("pitch", 1, 0.0)
    A, _, C, _ = m.matrices()
    rng = np.random.default_rng(5)
    s = np.deg2rad(NOISE_DEG) ** 2
    ratios = []
    for _ in range(4):
        v = rng.normal(size=(2, t.size)) * np.sqrt(s)[:, None]
        WG = dv / s[:, None, None]
        Mi = np.linalg.inv(np.einsum("onp,onq->pq", dv, WG))
        vh = v - dv @ (Mi @ np.einsum("onp,on->p", WG, v))
        cov = mle.process_noise_residual_covariance(vh, dv, s, Mi, A, C, DT)
        ratios.append(np.sqrt(np.diag(cov) / np.diag(Mi)))
    assert np.all(np.abs(np.mean(ratios, axis=0) - 1) < 0.1), ratios


def test_tdoe_reports_the_process_noise_bound():
    m, t, eta, Z = gust_case("roll", 1, 4, gust=0.03)
    r = sid.estimation.tdoe(t, eta[None], Z[0], m, colored="process-noise")
    ar = sid.estimation.tdoe(t, eta[None], Z[0], m, colored="autoregressive")
    assert np.allclose(r.params, ar.params)
    assert np.all(r.std_errors_corrected > r.std_errors)
    assert np.all(r.std_errors_corrected > ar.std_errors_corrected)


def test_the_process_noise_bound_needs_a_linear_model():
    nl = sid.models.NonlinearModel(
        name="first order", states=["x"], inputs=["u"], outputs=["x"],
        params={"a": -1.0, "b": 1.0},
        f=lambda x, u, p: [p["a"] * x[0] + p["b"] * u[0]])
    t = np.arange(200) * 0.01
    with pytest.raises(EstimationError, match="needs a linear model"):
        sid.estimation.tdoe(t, np.ones((1, 200)), np.ones((1, 200)), nl, colored="process-noise")
    with pytest.raises(EstimationError, match="process-noise"):
        sid.estimation.tdoe(t, np.ones((1, 200)), np.ones((1, 200)), nl, colored="kalman")


def test_a_failed_noise_model_falls_back_to_the_autoregressive_bound(monkeypatch):
    m, t, eta, Z = gust_case("pitch", 1, 4, gust=0.4)

    def broken(*args, **kwargs):
        raise np.linalg.LinAlgError("Matrix is not positive definite")

    monkeypatch.setattr(mle, "process_noise_residual_covariance", broken)
    with pytest.warns(sid.exceptions.FitWarning, match="autoregressive"):
        r = sid.estimation.tdoe(t, eta[None], Z[0], m, colored="process-noise")
    ar = sid.estimation.tdoe(t, eta[None], Z[0], m, colored="autoregressive")
    assert np.allclose(r.std_errors_corrected, ar.std_errors_corrected)
