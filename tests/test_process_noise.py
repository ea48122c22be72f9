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


@pytest.mark.parametrize("idx", [np.arange(0, 97, 4), np.array([0, 3, 4, 9, 30, 31, 60, 96]),
                                 np.array([5])])
def test_the_sampled_covariances_are_those_of_the_dense_maps(idx):
    # on a regular grid and at any increasing samples (the REML's are jittered)
    N = 97
    F, b, Cz = mle._gm_noise_system(A2, C2, DT, 0.3)
    K = mle._sampled_covariances(F, b, Cz, idx)
    rows = (np.arange(2)[:, None] * N + idx[None, :]).ravel()
    for Kj, T in zip(K, _dense_toeplitz(mle._impulse(F, b, Cz, N))):
        Td = T[rows]
        assert_allclose(Kj, Td @ Td.T, rtol=0, atol=1e-13 * np.abs(Kj).max())


def test_the_line_searchs_value_is_the_objectives():
    # the REML objective by triangular solves (the line search's) and by the inverse
    rng = np.random.default_rng(4)
    F, b, Cz = mle._gm_noise_system(A2, C2, DT, 0.3)
    idx = np.sort(rng.choice(97, 30, replace=False))
    K = mle._sampled_covariances(F, b, Cz, idx)
    K = K / np.array([np.trace(k) / k.shape[0] for k in K])[:, None, None]
    X = np.linalg.qr(rng.normal(size=(60, 3)))[0]
    y = rng.normal(size=60)
    for eta in (np.zeros(4), np.array([1.0, -2.0, 0.5, -1.0])):
        full = mle._reml_objective(eta, K, y, X, 2, np.array([30, 30]))[0]
        assert_allclose(mle._reml_objective(eta, K, y, X, 2, np.array([30, 30]),
                                            value_only=True), full, rtol=1e-12)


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
    ratios, short, noise = [], [], []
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
        noise.append(info["noise_var"] / np.deg2rad(NOISE_DEG) ** 2)
        # the autoregressive bound on the same residuals
        ar = np.sqrt(np.diag(mle.autoregressive_residual_covariance(vh, dv, s, Mi)))
        short.append(ar / exact)
    ratios = np.array(ratios)
    # the white noise from ~100 samples per output: each within 50 %, their mean within 20 %
    assert np.all(np.abs(np.log(noise)) < np.log(1.5)), noise
    assert np.all(np.abs(np.mean(noise, axis=0) - 1) < 0.2), np.mean(noise, axis=0)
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


def _vibration(rng, N, f_hz, amp, width_hz=0.3):
    """A narrow-band random vibration at ``f_hz`` of rms ``amp`` over the record: the rig's
    noise-driven resonance (:func:`sidlib.rig.rig_vibration`), ``width_hz`` wide."""
    x = sid.rig.rig_vibration(N, DT, rms_rad=1.0, frequency_hz=f_hz,
                              damping=width_hz / f_hz / 2, rng=rng)[0]
    return amp * x / x.std()


def test_the_measurement_spectrum_is_white_in_the_band_under_a_vibration_above_it():
    # white residuals with a narrow-band 8 Hz vibration of 3x the white variance: in the
    # sensitivities' band (the pitch model's, below ~2.5 Hz) the measurement noise is the
    # white level, not the whole variance; at 8 Hz it is the vibration
    m, t, dv, _ = _fitted_residuals("pitch", 1, 0.0)
    A, _, C, _ = m.matrices()
    rng = np.random.default_rng(8)
    s = np.deg2rad(NOISE_DEG) ** 2
    v = rng.normal(size=(2, t.size)) * np.sqrt(s)[:, None]
    v[1] += _vibration(rng, t.size, 8.0, np.sqrt(3 * s[1]))
    sys_ = mle._gm_noise_system(A, C, DT, 0.5)
    nfft = 4096
    total = np.var(v, axis=1)
    S, r_in = mle._measurement_spectrum(v, dv / total[:, None, None], np.zeros(2), total, *sys_,
                                        nfft)
    # (the resonance's skirt adds ~20 % to the white level between 1 and 25 Hz)
    assert np.all((r_in > 0.8 * s) & (r_in < 1.4 * s)), r_in / s
    f_hz = np.fft.rfftfreq(nfft, DT)
    assert np.all(np.abs(S[:, f_hz < 1.5].mean(axis=1) / r_in - 1) < 1e-12)      # white there
    assert total[1] > 3.5 * s[1]
    assert S[1, np.argmin(abs(f_hz - 8.0))] > 10 * s[1]
    # white residuals alone: white at their variance
    w = rng.normal(size=(2, t.size)) * np.sqrt(s)[:, None]
    S, r_in = mle._measurement_spectrum(w, dv / s[:, None, None], np.zeros(2), s, *sys_, nfft)
    assert_allclose(r_in, s, rtol=0.2)
    assert_allclose(S.mean(axis=1), s, rtol=0.2)


def test_a_vibration_above_the_band_does_not_widen_the_bound():
    # the same gust records with an 8 Hz vibration added to the rate (3x its noise
    # variance, orthogonal to the sensitivities): the jittered REML takes it for white
    # noise and the sandwich for what it is above the band, so the bound stays, where
    # regular samples alias it into a gust and a white model spreads it into the band
    m, t, dv, recs = _fitted_residuals("pitch", 4, 0.4)
    A, _, C, _ = m.matrices()
    rng = np.random.default_rng(9)
    s_n = np.deg2rad(NOISE_DEG) ** 2
    ratios = []
    for vh, s, Mi in recs:
        base = mle.process_noise_residual_covariance(vh, dv, s, Mi, A, C, DT)
        vib = vh.copy()
        vib[1] += _vibration(rng, t.size, 8.0, np.sqrt(3 * s_n[1]))
        s2 = np.mean(vib * vib, axis=1)
        Mi2 = np.linalg.inv(np.einsum("onp,onq->pq", dv, dv / s2[:, None, None]))
        cov = mle.process_noise_residual_covariance(vib, dv, s2, Mi2, A, C, DT)
        ratios.append(np.sqrt(np.diag(cov) / np.diag(base)))
    assert np.all(np.abs(np.mean(ratios, axis=0) - 1) < 0.15), np.mean(ratios, axis=0)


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


def test_tdoe_chooses_the_bound_by_the_model():
    # the default for a linear model: the larger of the process-noise and the
    # autoregressive bound, parameter by parameter; for a NonlinearModel (no state and
    # output matrices to carry a gust) the autoregression
    m, t, eta, Z = gust_case("roll", 1, 4, gust=0.03)
    r = sid.estimation.tdoe(t, eta[None], Z[0], m)
    pn = sid.estimation.tdoe(t, eta[None], Z[0], m, colored="process-noise")
    ar = sid.estimation.tdoe(t, eta[None], Z[0], m, colored="autoregressive")
    assert r.info["corrected_bounds"] == "larger"
    back = type(r).from_json(r.to_json())                 # and the JSON says so
    assert back.info["corrected_bounds"] == "larger"
    assert_allclose(back.std_errors_corrected, r.std_errors_corrected, rtol=1e-15)
    assert_allclose(r.std_errors_corrected,
                    np.maximum(pn.std_errors_corrected, ar.std_errors_corrected), rtol=1e-12)
    corr = lambda c: c / np.sqrt(np.outer(np.diag(c), np.diag(c)))   # noqa: E731
    assert_allclose(corr(r.cov_corrected.to_numpy()), corr(pn.cov_corrected.to_numpy()),
                    atol=1e-12)                                      # the process-noise ones
    nl = sid.models.NonlinearModel(
        name="first order", states=["x"], inputs=["u"], outputs=["x"],
        params={"a": -1.0, "b": 1.0},
        f=lambda x, u, p: [p["a"] * x[0] + p["b"] * u[0]])
    tt = np.arange(400) * 0.01
    u = np.where((tt > 1) & (tt < 2), 1.0, 0.0)
    z = nl.simulate(tt, u[None]) + np.random.default_rng(1).normal(size=(1, 400)) * 0.01
    assert sid.estimation.tdoe(tt, u[None], z, nl).info["corrected_bounds"] == "autoregressive"
    with pytest.raises(EstimationError, match="needs a linear model"):
        sid.estimation.tdoe(tt, u[None], z, nl, colored="larger")


def test_the_larger_covariance_keeps_the_first_ones_correlations():
    rng = np.random.default_rng(3)
    a, b = rng.normal(size=(2, 3, 3))
    ca, cb = a @ a.T, b @ b.T
    c = mle.larger_covariance(ca, cb)
    assert_allclose(np.diag(c), np.maximum(np.diag(ca), np.diag(cb)))
    corr = lambda x: x / np.sqrt(np.outer(np.diag(x), np.diag(x)))   # noqa: E731
    assert_allclose(corr(c), corr(ca))
    assert np.all(np.linalg.eigvalsh(c) > -1e-12)


def test_no_gust_in_the_residuals_gives_the_autoregressive_bound():
    # white residuals: the gust fails its likelihood-ratio test and the residuals' colour,
    # if any, is the autoregression's to measure
    m, t, eta, _ = gust_case("pitch", 1, 4, gust=0.0)
    rng = np.random.default_rng(6)
    z = m.simulate(t, eta[None]) + rng.normal(size=(2, t.size)) * np.deg2rad(NOISE_DEG)[:, None]
    r = sid.estimation.tdoe(t, eta[None], z, m)
    ar = sid.estimation.tdoe(t, eta[None], z, m, colored="autoregressive")
    assert r.info["corrected_bounds"] == "autoregressive"
    assert_allclose(r.std_errors_corrected, ar.std_errors_corrected, rtol=1e-12)


@pytest.mark.parametrize("n", [1200, 1250, 1500, 1999, 3001])
def test_the_measurement_spectrum_has_its_grids_size_for_every_record_length(n):
    # the smoothing window's width was even for some lengths (2 * 8 * 4096 // 1500 + 1 = 44),
    # and tdoe on a 15 s record at 100 Hz ended in an IndexError
    A, C = A2, C2
    rng = np.random.default_rng(n)
    v = rng.normal(size=(2, n)) * 1e-3
    t = np.arange(n) * DT
    dv = np.stack([np.sin(2 * np.pi * 0.5 * t), np.cos(2 * np.pi * 0.3 * t)], axis=-1)
    dv = np.broadcast_to(dv, (2, n, 2)).copy()
    nfft = 1 << int(np.ceil(np.log2(2 * n)))
    s = np.full(2, 1e-6)
    S, r_in = mle._measurement_spectrum(v, dv / s[:, None, None], np.zeros(2), s,
                                        *mle._gm_noise_system(A, C, DT, 0.5), nfft)
    assert S.shape == (2, nfft // 2 + 1)
    assert np.all(np.isfinite(r_in))


def test_tdoe_fits_a_rig_record_of_fifteen_seconds():
    m = sid.rig.simulate_maneuver("roll", "doublet", seed=1000, start_s=4.0, duration_s=15.0)
    r = sid.estimate(m, "roll", method="tdoe")
    assert r.converged and r.info["corrected_bounds"] in ("larger", "autoregressive")
