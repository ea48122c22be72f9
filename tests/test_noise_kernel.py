"""The covariance of transformed white noise on an oversampled grid (fast unit tests)."""

import numpy as np
import pytest
from numpy.testing import assert_allclose

import sidlib as sid
from sidlib.estimation.common import noise_kernel


@pytest.mark.parametrize("n, dt, band, df", [(1200, 0.01, (0.17, 3.0), 0.02),
                                             (50, 0.1, (0.4, 5.0), 0.05)])
def test_kernel_equals_brute_force_sum_of_weights(n, dt, band, df):
    ft = sid.transforms.FourierTransform(n, dt, band_hz=band, df_hz=df)
    W = ft(np.eye(n), axis=0)                      # transform of each unit sample, (F, n)
    Kb, Lb = W @ W.conj().T, W @ W.T
    scale = np.mean(np.real(np.diag(Kb)))
    K, L = noise_kernel(ft.f_hz, n * dt, ft)
    assert_allclose(K, Kb / scale, atol=1e-12)
    assert_allclose(L, Lb / scale, atol=1e-12)
    assert_allclose(K, K.conj().T, atol=1e-14)


def test_kernel_matches_monte_carlo_covariance_of_transformed_noise():
    n, dt = 600, 0.01
    ft = sid.transforms.FourierTransform(n, dt, band_hz=(0.34, 3.0))
    X = ft(np.random.default_rng(1).normal(size=(4000, n)))
    C = X.T @ X.conj() / X.shape[0]
    K, _ = noise_kernel(ft.f_hz, n * dt, ft)
    scale = np.mean(np.real(np.diag(C)))
    assert scale == pytest.approx(n * dt * dt, rel=0.03)   # E|X|² = σ² dt T
    assert np.abs(C / scale - K).max() < 0.06              # 4000 records: ~1/sqrt(4000)


def test_continuous_kernel_is_the_limit_and_grid_spacing_decorrelates():
    ft = sid.transforms.FourierTransform(1200, 0.01, band_hz=(0.17, 3.0))
    K, L = noise_kernel(ft.f_hz, 12.0, ft)
    Kc, Lc = noise_kernel(ft.f_hz, 12.0)
    assert np.abs(K - Kc).max() < 5e-3
    assert np.abs(L - Lc).max() < 5e-3
    # frequencies 1/T apart are uncorrelated, neighbours on a 4x finer grid are not
    assert abs(K[10, 11]) > 0.85
    assert abs(K[10, 14]) < 0.05                           # 0.08 Hz ≈ 1/T apart
    # the complementary covariance matters only near 0 Hz (at most ~7 % here)
    assert np.abs(L).max() < 0.1


def test_white_noise_kernel_sandwich_reduces_to_independent_bound():
    rng = np.random.default_rng(0)
    dv = rng.normal(size=(2, 30, 3)) + 1j * rng.normal(size=(2, 30, 3))
    s = np.array([0.5, 2.0])
    M = sid.mle.information_matrix(dv, s, complex_residuals=True)
    M_inv = np.linalg.inv(M)
    cov = sid.mle.kernel_residual_covariance(dv, s, M_inv, np.eye(30))
    assert_allclose(cov, M_inv, rtol=1e-12)
    # fully correlated pairs of bins carry the information of one
    K = np.kron(np.eye(15), np.ones((2, 2)))
    dv2 = np.repeat(dv[:, ::2], 2, axis=1)
    M2 = sid.mle.information_matrix(dv2, s, complex_residuals=True)
    cov2 = sid.mle.kernel_residual_covariance(dv2, s, np.linalg.inv(M2), K)
    M1 = sid.mle.information_matrix(dv[:, ::2], s, complex_residuals=True)
    assert_allclose(cov2, np.linalg.inv(M1), rtol=1e-10)
