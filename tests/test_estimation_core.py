"""The shared modified Newton-Raphson core on problems with closed-form answers."""

import warnings

import numpy as np
import pytest
from numpy.testing import assert_allclose

from sidlib import mle as nr
from sidlib.exceptions import (
    ConvergenceWarning,
    IdentifiabilityError,
    IdentifiabilityWarning,
)


def _linear_problem(X, z, **kw):
    """Residuals z - X theta for a batch of thetas (one output)."""
    def residuals(thetas):
        return (z[None, :] - thetas @ X.T)[:, None, :]
    return nr.MLProblem(residuals=residuals, names=[f"p{i}" for i in range(X.shape[1])], **kw)


def test_linear_regression_matches_least_squares():
    rng = np.random.default_rng(0)
    X = np.column_stack([np.ones(200), rng.normal(size=200), rng.normal(size=200)])
    z = X @ [1.0, -2.0, 0.5] + rng.normal(0, 0.1, 200)
    fit = nr.minimize_ml(_linear_problem(X, z), np.zeros(3))
    beta, *_ = np.linalg.lstsq(X, z, rcond=None)
    assert fit.converged
    assert_allclose(fit.theta, beta, rtol=1e-8)
    s2 = np.mean((z - X @ beta) ** 2)           # ML (1/N) noise variance, Eq. 21
    assert_allclose(fit.s, [s2], rtol=1e-8)
    assert_allclose(fit.cov, s2 * np.linalg.inv(X.T @ X), rtol=1e-6)


def test_nonlinear_exponential_from_poor_start():
    t = np.linspace(0, 4, 300)
    rng = np.random.default_rng(1)
    z = 2.0 * np.exp(-1.5 * t) + rng.normal(0, 0.01, t.size)

    def residuals(th):
        return (z[None] - th[:, :1] * np.exp(-th[:, 1:] * t[None]))[:, None, :]

    fit = nr.minimize_ml(nr.MLProblem(residuals=residuals, names=["a", "b"]), [0.5, 5.0])
    assert fit.converged
    assert_allclose(fit.theta, [2.0, 1.5], atol=5 * np.sqrt(np.diag(fit.cov)).max())
    assert fit.cost_history[-1] < fit.cost_history[0]


def test_bounds_are_respected():
    X = np.ones((50, 1))
    z = np.full(50, -3.0) + np.random.default_rng(2).normal(0, 0.1, 50)
    fit = nr.minimize_ml(_linear_problem(X, z, lower=[-1.0], upper=[10.0]), [5.0],
                         on_singular="warn")
    assert fit.theta[0] == pytest.approx(-1.0)
    assert fit.converged and "bounds" in fit.reason


def test_max_iter_marks_not_converged_with_warning():
    t = np.linspace(0, 4, 300)
    z = 2.0 * np.exp(-1.5 * t)

    def residuals(th):
        return (z[None] - th[:, :1] * np.exp(-th[:, 1:] * t[None]))[:, None, :]

    with pytest.warns(ConvergenceWarning, match="max_iter"):
        fit = nr.minimize_ml(nr.MLProblem(residuals=residuals, names=["a", "b"]),
                             [0.5, 5.0], max_iter=1)
    assert not fit.converged and "max_iter" in fit.reason


def test_singular_information_names_the_parameters():
    rng = np.random.default_rng(3)
    x = rng.normal(size=100)
    X = np.column_stack([x, 2 * x, rng.normal(size=100)])    # p0 and p1 inseparable
    z = X @ [1.0, 1.0, 1.0] + rng.normal(0, 0.1, 100)
    with pytest.raises(IdentifiabilityError) as err:
        nr.minimize_ml(_linear_problem(X, z), np.zeros(3))
    assert set(err.value.params) == {"p0", "p1"}
    with pytest.warns(IdentifiabilityWarning):
        fit = nr.minimize_ml(_linear_problem(X, z), np.zeros(3), on_singular="warn")
    assert np.isnan(fit.cov[0, 0]) and np.isfinite(fit.cov[2, 2])
    assert fit.unidentifiable == ["p0", "p1"]


def test_zero_sensitivity_parameter_is_reported():
    X = np.column_stack([np.ones(50), np.zeros(50)])
    z = np.ones(50) + np.random.default_rng(4).normal(0, 0.1, 50)
    with pytest.raises(IdentifiabilityError) as err:
        nr.minimize_ml(_linear_problem(X, z), np.zeros(2))
    assert err.value.params == ["p1"]


def test_complex_residual_information_has_factor_two():
    """Circular complex noise: the CR bound of a complex mean matches Monte Carlo."""
    rng = np.random.default_rng(5)
    n, S = 400, 0.2                              # E|v|^2 = S, Re and Im each S/2
    G = np.exp(1j * np.linspace(0, 3, n))
    est = []
    for _ in range(300):
        z = 1.5 * G + np.sqrt(S / 2) * (rng.normal(size=n) + 1j * rng.normal(size=n))

        def residuals(th, z=z):
            return (z[None] - th[:, :1] * G[None])[:, None, :]

        fit = nr.minimize_ml(nr.MLProblem(residuals=residuals, names=["a"],
                                          complex_residuals=True), [0.0])
        est.append(fit.theta[0])
    se = np.sqrt(fit.cov[0, 0])
    assert_allclose(se, np.sqrt(S / (2 * n)), rtol=0.1)
    assert_allclose(np.std(est), se, rtol=0.15)


def test_finite_difference_jacobian_is_batched_and_accurate():
    calls = []

    def residuals(th):
        calls.append(th.shape[0])
        return np.sin(th)[:, None, :] * np.ones((1, 1, 3))[..., :2].sum()

    th = np.array([0.3, -1.2])
    _, dv = nr.finite_difference_jacobian(lambda b: np.sin(b)[:, None, :], th, np.full(2, 1e-5))
    assert_allclose(dv[0], np.diag(np.cos(th)), atol=1e-9)
    nr.finite_difference_jacobian(residuals, th, np.full(2, 1e-5))
    assert calls == [5]                      # one batch of 2 n + 1 parameter sets


def test_colored_correction_reduces_to_plain_for_white_residuals():
    rng = np.random.default_rng(6)
    N = 2000
    X = np.column_stack([np.ones(N), np.sin(np.linspace(0, 20, N))])
    z = X @ [0.5, 1.0] + rng.normal(0, 0.1, N)
    fit = nr.minimize_ml(_linear_problem(X, z), np.zeros(2))
    cc = nr.colored_residual_covariance(fit.v, fit.dv, fit.s, fit.cov)
    assert_allclose(np.sqrt(np.diag(cc)), np.sqrt(np.diag(fit.cov)), rtol=0.25)
    # strongly coloured (random-walk-like) residuals inflate the bound
    e = np.convolve(rng.normal(0, 0.1, N), np.ones(40) / 40 ** 0.5, mode="same")
    fit2 = nr.minimize_ml(_linear_problem(X, X @ [0.5, 1.0] + e), np.zeros(2))
    cc2 = nr.colored_residual_covariance(fit2.v, fit2.dv, fit2.s, fit2.cov)
    assert cc2[0, 0] > 5 * fit2.cov[0, 0]


def test_autoregressive_correction_matches_the_exact_sandwich():
    """AR(1) residuals (phi 0.9, from rest) on a slow regressor: the exact covariance is known.

    The mean corrected variance of 50 fits is compared with the exact
    ``(XᵀX)⁻¹ Xᵀ Σ X (XᵀX)⁻¹``.  Measured on five sets of 100 fits: 0.95-1.01
    of it (without the absorption correction 0.92-0.97, Morelli–Klein
    0.70-0.88, the plain bounds 0.05); 50 fits scatter by ~3.5 %, so
    [0.87, 1.12] is over three sigma either side."""
    from scipy.signal import lfilter
    rng = np.random.default_rng(3)
    N, phi = 1000, 0.9
    tt = np.arange(N)
    X = np.column_stack([np.ones(N), np.sin(2 * np.pi * tt / 200.0)])
    XtX_inv = np.linalg.inv(X.T @ X)
    first = np.minimum(tt[:, None], tt[None, :]) + 1
    cov_e = phi ** np.abs(tt[:, None] - tt[None, :]) * (1 - phi ** (2 * first)) / (1 - phi ** 2)
    exact = np.diag(XtX_inv @ X.T @ cov_e @ X @ XtX_inv)
    noise = lfilter([1.0], [1.0, -phi], rng.normal(size=(50, N)), axis=1)
    var, plain = [], []
    for e in noise:
        fit = nr.minimize_ml(_linear_problem(X, X @ [0.5, 1.0] + e), np.zeros(2))
        var.append(np.diag(nr.autoregressive_residual_covariance(fit.v, fit.dv, fit.s, fit.cov)))
        plain.append(np.diag(fit.cov))
    ratio = np.mean(var, axis=0) / exact
    assert np.all((ratio > 0.87) & (ratio < 1.12)), ratio
    assert np.all(np.mean(plain, axis=0) / exact < 0.1)
    # the same residuals give the same bound (the bootstrap draws are seeded)
    c1 = nr.autoregressive_residual_covariance(fit.v, fit.dv, fit.s, fit.cov)
    assert_allclose(nr.autoregressive_residual_covariance(fit.v, fit.dv, fit.s, fit.cov), c1)

def test_no_warning_when_converged():
    X = np.ones((20, 1))
    z = np.arange(20.0)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        fit = nr.minimize_ml(_linear_problem(X, z), [0.0])
    assert fit.converged and fit.iterations <= 3


def test_failing_trial_steps_are_damped_not_fatal():
    """A trial point where the model cannot be evaluated is treated as a failed step."""
    t = np.linspace(0, 4, 200)
    z = 2.0 * np.exp(-1.5 * t)

    def residuals(th):
        if np.any(th[:, 1] > 3.0):
            raise np.linalg.LinAlgError("cannot evaluate there")
        return (z[None] - th[:, :1] * np.exp(-th[:, 1:] * t[None]))[:, None, :]

    fit = nr.minimize_ml(nr.MLProblem(residuals=residuals, names=["a", "b"]), [0.2, 2.9])
    assert fit.converged
    assert_allclose(fit.theta, [2.0, 1.5], rtol=1e-4)
