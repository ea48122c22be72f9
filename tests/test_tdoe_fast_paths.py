"""Issue 12 (h-12h): tdoe's fast paths give the numbers of the general ones.

The autoregressive bound's VAR filters as banded LAPACK solves against the
step-by-step recursions, the bootstrap's meats by the blocked recursion
(h-12t) against the adjoint's loop, with its fall-backs; the nonlinear RK4
linearisation's fast paths against the general batched evaluation, and its
temporaries served from glibc's heap in a fresh process (page faults counted,
not time).  No timing here (benchmarks/speed_bench.py).
"""

import os
import platform
import subprocess
import sys
import textwrap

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


def _spy(monkeypatch, name):
    """The calls of ``mle.<name>`` from now on (it still runs)."""
    calls = []
    orig = getattr(mle, name)

    def spy(*a):
        calls.append(a)
        return orig(*a)
    monkeypatch.setattr(mle, name, spy)
    return calls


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
    calls = _spy(monkeypatch, "_var_order_by_solves")
    assert mle._var_order(x, 6) == 1
    assert len(calls) == 1


@pytest.mark.parametrize("order", [1, 3])
def test_var_fit_is_the_least_squares_of_the_lagged_regression(order):
    """The batched normal equations in the records' orientation (order 1 on a
    view of the records) against LAPACK's least squares of ``_lagged``'s
    regressors, record by record; the residual covariance from its residuals."""
    rng = np.random.default_rng(order)
    A0 = np.stack([_var(rng, order, 3, 0.9) for _ in range(4)])
    x = np.stack([np.moveaxis(mle._var_simulate(a, rng.normal(size=(1, 500, 3)))[0], 0, 1)
                  for a in A0])                                       # (4, 3, 500)
    A, Se = mle._var_fit(x, order)
    for b in range(4):
        X, Y = mle._lagged(x[b], order, order)
        coef = np.linalg.lstsq(X, Y, rcond=None)[0]
        ref = np.swapaxes(coef.T.reshape(3, order, 3), 0, 1)
        assert_allclose(A[b], ref, rtol=1e-10, atol=1e-12)
        E = Y - X @ coef
        assert_allclose(Se[b], E.T @ E / E.shape[0], rtol=1e-10)
    assert np.max(np.abs(A - A0)) < 0.2          # and the fit finds the generating VAR


def _boot_meat_by_the_loop(A, Se, WG):
    """The bootstrap meats' diagonals the general way: the adjoint step by step, then the meat."""
    return mle._var_meat(mle._var_adjoint(A, np.broadcast_to(WG, (A.shape[0],) + WG.shape)),
                         Se, diagonal=True)


def _boot_batch(rng, B, p, n, N, c, radius=0.9):
    A = np.stack([_var(rng, p, n, radius) for _ in range(B)])
    R = rng.normal(size=(B, n, n))
    Se = R @ np.swapaxes(R, 1, 2) + 0.1 * np.eye(n)
    return A, Se, rng.normal(size=(N, n, c))


@pytest.mark.parametrize("B,p,n,N,c", [(5, 1, 4, 600, 11), (3, 2, 2, 301, 3), (4, 3, 2, 157, 2),
                                       (2, 1, 1, 50, 1), (2, 8, 2, 90, 2)])
def test_blocked_bootstrap_meat_equals_the_step_by_step_one(monkeypatch, B, p, n, N, c):
    """The blocked recursion (block starts by one product, the carries block by
    block, the blocks together) against the adjoint's loop and the meat of its
    output; records that are not a whole number of blocks, and orders up to 8
    (with 90 samples the block is 9 long, barely more than p)."""
    rng = np.random.default_rng(B + 10 * p + 100 * n + N)
    A, Se, WG = _boot_batch(rng, B, p, n, N, c)
    ref = _boot_meat_by_the_loop(A, Se, WG)
    calls = _spy(monkeypatch, "_var_adjoint")
    fast = mle._var_boot_meat(A, Se, WG)
    assert not calls                                    # the blocked path ran
    assert_allclose(fast, ref, rtol=1e-12)
    # not a tautology: a different innovation covariance changes the meat
    assert not np.allclose(mle._var_boot_meat(A, 2 * Se, WG), ref, rtol=0.5)


@pytest.mark.parametrize("case", ["short", "explosive"])
def test_blocked_bootstrap_meat_falls_back_to_the_loop(monkeypatch, case):
    """A record no longer than the order (one block) and a VAR that grows by more
    than ``_VAR_BLOCK_MAX_GAIN`` over a block (spectral radius 1.5: 1.5^24 over
    the 24 samples of a block of 600) go step by step, with the same numbers."""
    rng = np.random.default_rng(11)
    if case == "short":
        A, Se, WG = _boot_batch(rng, 3, 2, 2, 2, 3)
    else:
        A, Se, WG = _boot_batch(rng, 3, 1, 2, 600, 3, radius=1.5)
    ref = _boot_meat_by_the_loop(A, Se, WG)
    calls = _spy(monkeypatch, "_var_adjoint")
    got = mle._var_boot_meat(A, Se, WG)
    assert len(calls) == 1
    assert_allclose(got, ref, rtol=1e-13)
    # a mildly explosive VAR (1.01: 1.27 over a block) stays on the blocked path
    A, Se, WG = _boot_batch(rng, 3, 1, 2, 600, 3, radius=1.01)
    assert_allclose(mle._var_boot_meat(A, Se, WG), _boot_meat_by_the_loop(A, Se, WG),
                    rtol=1e-11)
    assert len(calls) == 2                              # only the reference's own call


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
    monkeypatch.setattr(mle, "_var_boot_meat", _boot_meat_by_the_loop)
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


_FAULTS_OF_FRESH_FITS = textwrap.dedent("""
    import resource, warnings
    import numpy as np
    import sidlib as sid
    from sidlib.models import nonlinear
    lon, trim = sid.models.longitudinal_model()
    t = np.arange(600) * 0.1
    de = trim["de"] + np.deg2rad(sid.inputs.multistep("3-2-1-1", t, pulse_width_s=1.0,
                                                      amplitude=2.0, start_s=2.0))
    y = lon.simulate(t, de[None])
    z = y + np.random.default_rng(0).normal(size=y.shape) * np.array([0.1, 2e-3, 2e-3, 4e-3])[:, None]
    start = {k: 1.1 * v for k, v in sid.models.LONGITUDINAL_TRUTH.items()}
    warnings.simplefilter("ignore")

    def second_fit_faults():
        for _ in range(2):
            f0 = resource.getrusage(resource.RUSAGE_SELF).ru_minflt
            sid.estimation.tdoe(t, de[None], z, lon, start=start, colored=False)
        return resource.getrusage(resource.RUSAGE_SELF).ru_minflt - f0
    # without the released block first: once released, glibc's threshold stays raised
    released = nonlinear._heap_for_temporaries
    nonlinear._heap_for_temporaries = lambda nbytes: None
    without = second_fit_faults()
    nonlinear._heap_for_temporaries = released
    print(without, second_fit_faults())
""")


@pytest.mark.skipif(platform.system() != "Linux" or platform.libc_ver()[0] != "glibc",
                    reason="glibc's malloc thresholds")
def test_nonlinear_fit_temporaries_come_from_the_heap_in_a_fresh_process():
    """In a fresh interpreter, where nothing large has been freed yet, a
    nonlinear fit of the longitudinal model (4 states, 11 parameters, 600
    samples, the fit alone) page-faults a few hundred times at most once
    :func:`_heap_for_temporaries` has released its block; without it, every
    batched temporary is a fresh mmap, thousands of faults per fit (the
    second fit of each kind counted: the first one grows the heap)."""
    env = {k: v for k, v in os.environ.items() if not k.startswith("MALLOC_")}
    env["OPENBLAS_NUM_THREADS"] = "1"
    r = subprocess.run([sys.executable, "-c", _FAULTS_OF_FRESH_FITS], env=env,
                       capture_output=True, text=True, timeout=120, check=True)
    without, with_heap = map(int, r.stdout.split()[-2:])
    assert with_heap < 500, with_heap
    assert without > 10 * max(with_heap, 100), without     # the mechanism is the one named
