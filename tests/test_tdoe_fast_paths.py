"""Issue 12 (h-12h): tdoe's fast paths give the numbers of the general ones.

The autoregressive bound's VAR filters as banded LAPACK solves against the
step-by-step recursions; the nonlinear RK4 linearisation's fast paths against
the general batched evaluation.  No timing here (benchmarks/speed_bench.py).
"""

import numpy as np
import pytest
from numpy.testing import assert_allclose

from sidlib import mle


def _var(rng, p, n, radius=0.9):
    """A stable VAR(p) of n channels (companion spectral radius ``radius``)."""
    A = rng.normal(size=(p, n, n))
    C = np.zeros((p * n, p * n))
    C[:n] = np.concatenate(list(A), axis=1)
    C[n:, :-n] = np.eye((p - 1) * n)
    c = radius / max(abs(np.linalg.eigvals(C)))          # A_l c^l scales the roots by c
    return A * c ** np.arange(1, p + 1)[:, None, None]


@pytest.mark.parametrize("p,n", [(1, 1), (1, 4), (3, 2), (8, 2)])
def test_banded_var_solves_equal_the_recursions(p, n):
    rng = np.random.default_rng(p * 10 + n)
    A = _var(rng, p, n)
    N, c = 301, 5
    g = rng.normal(size=(N, n, c))
    u = mle._var_solve(A, g, adjoint=True)
    ref = mle._var_adjoint(A, g)
    assert_allclose(u, ref, rtol=0, atol=1e-12 * np.max(np.abs(ref)))
    e = rng.normal(size=(c, N, n))
    x = mle._var_solve(A, np.moveaxis(e, 0, -1), adjoint=False)
    ref = mle._var_simulate(A, e)
    assert_allclose(np.moveaxis(x, -1, 0), ref, rtol=0, atol=1e-12 * np.max(np.abs(ref)))
    # the adjoint is the transpose: <Φ⁻¹ e, g> = <e, Φ⁻ᵀ g>
    assert np.isclose(np.sum(x[:, :, 0] * g[:, :, 0]), np.sum(e[0] * u[:, :, 0]), rtol=1e-10)


def test_var_meat_equals_its_definition():
    rng = np.random.default_rng(4)
    B, N, n, n_p = 3, 50, 2, 4
    u = rng.normal(size=(B, N, n, n_p))
    L = rng.normal(size=(B, n, n))
    Se = L @ np.swapaxes(L, 1, 2)
    full = sum(np.einsum("kia,ij,kjb->ab", u[b], Se[b], u[b]) for b in range(B))
    assert_allclose(mle._var_meat(u, Se, diagonal=True), np.diag(full), rtol=1e-13)
    assert_allclose(mle._var_meat(u[0], Se[0]), np.einsum("kia,ij,kjb->ab", u[0], Se[0], u[0]),
                    rtol=1e-13)


@pytest.mark.parametrize("p,n,N,order", [(1, 1, 200, 1), (2, 4, 601, 2), (3, 2, 400, 3),
                                         (4, 3, 2000, 3)])
def test_var_order_from_one_cholesky_equals_the_solves(p, n, N, order):
    """The BIC order from one Cholesky factor against one solve per order (on a
    VAR(4) whose last lag is weak the BIC takes 3)."""
    rng = np.random.default_rng(100 * p + n)
    A = _var(rng, p, n, radius=0.9)
    x = np.moveaxis(mle._var_simulate(A, rng.normal(size=(1, N, n)))[0], 0, 1)
    max_order = 8
    X, Y = mle._lagged(x, max_order, max_order)
    slow = mle._var_order_by_solves(X.T @ X, X.T @ Y, Y.T @ Y, n, Y.shape[0], max_order)
    assert mle._var_order(x, max_order) == slow
    assert slow == order                    # the data know their order: a test that can fail


def test_var_order_falls_back_to_the_solves_on_a_singular_gram(monkeypatch):
    """A channel that is all zero: the Gram matrix is singular, the factorisation
    fails and the order-by-order solves decide (stopping at the first singular
    block, as before)."""
    rng = np.random.default_rng(7)
    x = rng.normal(size=(2, 300))
    x[1] = 0.0
    calls = []
    orig = mle._var_order_by_solves

    def spy(*a):
        calls.append(a)
        return orig(*a)
    monkeypatch.setattr(mle, "_var_order_by_solves", spy)
    assert mle._var_order(x, 6) == 1
    assert len(calls) == 1


def test_autoregressive_covariance_equals_the_step_by_step_one(monkeypatch):
    """The whole bound with the banded solves against the loops (the previous
    implementation's arithmetic): round-off only."""
    rng = np.random.default_rng(5)
    n, N, n_p = 2, 400, 3
    A = _var(rng, 2, n, radius=0.95)
    e = rng.normal(size=(1, N, n))
    v = np.moveaxis(mle._var_simulate(A, e)[0], 0, 1)                # (n, N) coloured
    dv = rng.normal(size=(n, N, n_p))
    s = np.var(v, axis=1)
    M_inv = np.linalg.inv(np.einsum("onp,o,onq->pq", dv, 1 / s, dv))
    fast = mle.autoregressive_residual_covariance(v, dv, s, M_inv)

    def loops(A, b, *, adjoint):
        if adjoint:
            return mle._var_adjoint(A, b)
        return np.moveaxis(mle._var_simulate(A, np.moveaxis(b, -1, 0)), 0, -1)
    monkeypatch.setattr(mle, "_var_solve", loops)
    slow = mle.autoregressive_residual_covariance(v, dv, s, M_inv)
    assert_allclose(fast, slow, rtol=1e-10)
    assert not np.allclose(fast, M_inv, rtol=0.05)        # coloured: the correction is not nil


@pytest.mark.parametrize("K,n,c", [(1, 1, 1), (2, 3, 2), (599, 4, 12), (100, 1, 3)])
def test_linear_recursion_equals_the_plain_loop(K, n, c):
    from sidlib.models import linear_recursion
    rng = np.random.default_rng(K + n + c)
    Phi = np.eye(n) + 0.05 * rng.normal(size=(K, n, n))
    G = rng.normal(size=(K, n, c))
    M0 = rng.normal(size=(n, c))
    ref = [M0]
    for k in range(K):
        ref.append(Phi[k] @ ref[-1] + G[k])
    ref = np.array(ref)
    assert_allclose(linear_recursion(Phi, G, M0), ref, rtol=0, atol=1e-12 * np.max(np.abs(ref)))
    assert linear_recursion(Phi[:0], G[:0], M0).shape == (1, n, c)
