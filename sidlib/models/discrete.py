"""Exact discretisation and propagation of linear systems, written once.

Every linear simulation in sidlib goes through this module: the rig models
(:meth:`sidlib.models.LinearModel.simulate`), the virtual rig
(:mod:`sidlib.rig`), the servo (:class:`sidlib.actuator.Servo`) and the
time-domain output-error estimator (:func:`sidlib.estimation.tdoe`).

For ``x' = A x + B u`` over a step ``h`` with the input

* held (zero-order hold, ``"zoh"``): ``x+ = Phi x + G0 u_k``;
* linearly interpolated (first-order hold, ``"foh"``, the assumption of
  :func:`control.forced_response`): ``x+ = Phi x + G0 u_k + G1 u_k+1``;

``Phi``, ``G0`` and ``G1`` come from one matrix exponential of a block
matrix (Van Loan's method),

.. math::

    \\exp\\left(\\begin{bmatrix} A h & B h & 0 \\\\ 0 & 0 & I \\\\ 0 & 0 & 0
    \\end{bmatrix}\\right) = \\begin{bmatrix} \\Phi & G_0 + G_1 & G_1 \\\\
    \\cdot & \\cdot & \\cdot \\end{bmatrix}.

Why not :func:`scipy.signal.cont2discrete`: it is not batched (the
estimator discretises one system per parameter perturbation, all at once, and
:func:`scipy.linalg.expm` takes stacked matrices), and its ``"foh"`` returns
a state-transformed realisation (``x - G1 u``) whose states are not the
physical ones, which the rig's stops and the servo's limits act on.  This
module therefore writes the block-matrix exponential by hand, once.

The block exponential is itself evaluated through the eigendecomposition of
``A`` when its eigenvectors are well conditioned (``Phi = V exp(Lambda h)
V^-1``, ``G0 + G1 = h V phi1(Lambda h) V^-1 B``, ``G1 = h V phi2(Lambda h)
V^-1 B`` with ``phi1(z) = (e^z - 1)/z``, ``phi2(z) = (e^z - 1 - z)/z^2``),
which needs numpy only: importing scipy.linalg for :func:`scipy.linalg.expm`
costs ~0.25 s, a third of a fresh ``sidlib estimate`` (issue 12), whose only
exponentials are those of the 2-state servo and the fitted model.  Repeated
or nearly repeated eigenvalues (a defective ``A`` such as a double
integrator, or eigenvectors with a condition number above 1e4) fall back to
scipy's Pade :func:`scipy.linalg.expm` of the block matrix, and so does every
discretisation inside :func:`scipy_expm` (the virtual rig, whose committed
campaigns regenerate bit for bit, and the filter-error method's filters: the
two evaluations differ by rounding).  Not a hand-written Pade approximant of
the block matrix: that is scipy's expm written again.  Per call the
eigendecomposition is slower than scipy's expm on a 2x2 (~120 against
~55-85 us), which an estimate (two calls) never notices.

The discrete recursion is run mode by mode as a vectorised first-order scan
(diagonalising ``Phi``), which is much faster than a Python loop; a loop is
the fall-back when the eigenvectors are ill-conditioned.

References
----------
.. [1] Van Loan, C. F., "Computing integrals involving the matrix
   exponential", IEEE Trans. Automatic Control 23(3), 1978.
.. [2] Franklin, Powell and Workman, *Digital Control of Dynamic Systems*,
   3rd ed., 1998, sec. 6.3 (triangle hold equivalent).

Examples
--------
A first-order lag ``x' = -2 x + 2 u`` driven by a unit step reaches
``1 - exp(-2 t)`` exactly at the samples:

>>> import numpy as np
>>> from sidlib.models import simulate_states
>>> t = np.arange(0.0, 2.0, 0.1)
>>> x = simulate_states([[-2.0]], [[2.0]], t, np.ones((1, t.size)), [0.0], method="zoh")
>>> bool(np.allclose(x[0], 1 - np.exp(-2 * t)))
True
"""

from __future__ import annotations

import contextlib
import contextvars
import functools
import math

import numpy as np

from ..exceptions import ModelError
from .._grid import EXACT_RTOL, SAMPLING_ATOL, first_off_step
from .._lazy import lazy_module

# imported on first use: ``sidlib estimate`` never needs them (issue 12)
scipy = lazy_module("scipy", "scipy.linalg")

__all__ = [
    "HOLDS",
    "discretise",
    "scipy_expm",
    "discretise_noise",
    "propagate",
    "simulate_states",
    "simulate_linear_batch",
    "modal_outputs",
]

#: The input holds understood by :func:`discretise`.
HOLDS = ("zoh", "foh")

#: Largest condition number of the eigenvectors for modal propagation.
_MAX_COND = 1e6
#: Largest ``Phi`` (elements) whose modal basis :func:`propagate` remembers.
_MODAL_CACHE_ELEMENTS = 64

#: Largest 1-norm condition number of the eigenvectors of ``A`` for the
#: eigendecomposition's discretisation (its error is about this times the
#: rounding unit, relative to the norms: ~1e-12 at most, against the ~1e-16
#: of scipy's Pade approximant); above it, :func:`scipy.linalg.expm`.
_EXPM_MAX_COND = 1e4

#: |z| below which phi1(z), phi2(z) are summed as their Taylor series (the
#: closed forms lose digits to cancellation there), and the coefficients
#: 1/(j+2)!, j = 1..14, of phi2's (0.5**14/16! ~ 3e-18 is the first term left out).
_SERIES_RADIUS = 0.5
_PHI2_SERIES = 1.0 / np.array([math.factorial(j + 2) for j in range(1, 15)], dtype=float)

# True inside ``with scipy_expm():`` (a context variable: per thread and task)
_USE_SCIPY_EXPM = contextvars.ContextVar("sidlib_scipy_expm", default=False)


@contextlib.contextmanager
def scipy_expm():
    """Discretise with :func:`scipy.linalg.expm` only, inside a ``with`` block.

    The virtual rig (:mod:`sidlib.rig`) runs in one, so that its maneuvers
    (and the committed campaigns under ``data/``) are bit for bit those of
    scipy's Pade approximant; elsewhere :func:`discretise` takes numpy's
    eigendecomposition when it is well conditioned (the two differ by rounding,
    ~1e-15 relative).  Usable as a decorator.  Per thread (a context variable).

    Examples
    --------
    >>> from sidlib.models import discretise, scipy_expm
    >>> with scipy_expm():
    ...     Phi, G0, G1 = discretise([[-1.0]], [[1.0]], 0.1, "zoh")
    >>> round(float(Phi[0, 0]), 12)
    0.904837418036
    """
    token = _USE_SCIPY_EXPM.set(True)
    try:
        yield
    finally:
        _USE_SCIPY_EXPM.reset(token)


def _phi12(z):
    """``phi1(z) = (e^z - 1)/z`` and ``phi2(z) = (e^z - 1 - z)/z^2``, elementwise (complex z).

    The Taylor series ``sum_j z^j/(j+k)!`` where ``|z| < 1/2`` (the closed
    forms lose digits to cancellation there), the closed forms elsewhere
    (``phi2 = (phi1 - 1)/z`` then loses at most a factor ~5).  Written by
    hand: numpy and scipy have no phi functions (scipy.special.exprel is phi1
    for real arguments only).

    >>> import numpy as np
    >>> p1, p2 = _phi12(np.array([0.0, 2.0 + 0j]))
    >>> np.allclose(p1, [1.0, (np.exp(2) - 1) / 2]), np.allclose(p2, [0.5, (np.exp(2) - 3) / 4])
    (True, True)
    """
    z = np.asarray(z, dtype=complex)
    small = np.abs(z) < _SERIES_RADIUS
    if small.all():                                  # the usual case: |lambda h| small
        p2 = 0.5 + np.cumprod(np.repeat(z[..., None], _PHI2_SERIES.size, -1), -1) @ _PHI2_SERIES
        return 1.0 + z * p2, p2
    zb = np.where(small, 1.0, z)                     # no division by (near) zero
    p1 = np.expm1(zb) / zb
    p2 = (p1 - 1.0) / zb
    if small.any():
        zs = np.where(small, z, 0.0)
        p2s = 0.5 + np.cumprod(np.repeat(zs[..., None], _PHI2_SERIES.size, -1), -1) @ _PHI2_SERIES
        p1 = np.where(small, 1.0 + zs * p2s, p1)
        p2 = np.where(small, p2s, p2)
    return p1, p2


def _discretise_eig(A, B, dt_s, method):
    """``(Phi, G0, G1)`` through the eigendecomposition of ``A``, or None when it is ill-conditioned."""
    n = A.shape[-1]
    if n == 0:
        return None
    try:
        lam, V = np.linalg.eig(A)                        # (..., n), (..., n, n)
        Vi = np.linalg.inv(V)
    except np.linalg.LinAlgError:                        # NaN/Inf in A, or V exactly singular
        return None
    cond = np.abs(V).sum(axis=-2).max(axis=-1) * np.abs(Vi).sum(axis=-2).max(axis=-1)
    if not np.all(cond <= _EXPM_MAX_COND):               # also catches NaN
        return None
    z = lam * dt_s
    p1, p2 = _phi12(z)
    ViB = Vi @ B
    Phi = ((V * np.exp(z)[..., None, :]) @ Vi).real
    S = (V @ ((dt_s * p1)[..., :, None] * ViB)).real     # G0 + G1 (the whole input, zoh)
    if A.ndim != B.ndim or A.shape[:-2] != B.shape[:-2]:   # a batch broadcast between A and B
        batch = np.broadcast_shapes(A.shape[:-2], B.shape[:-2])
        Phi = np.broadcast_to(Phi, batch + Phi.shape[-2:]).copy()
        S = np.broadcast_to(S, batch + S.shape[-2:]).copy()
    if method == "zoh":
        return Phi, S, np.zeros(S.shape)
    G1 = (V @ ((dt_s * p2)[..., :, None] * ViB)).real
    return Phi, S - G1, np.broadcast_to(G1, S.shape).copy()


def _check_method(method):
    if method not in HOLDS:
        raise ModelError(f"method must be 'foh' or 'zoh', got {method!r}")


def discretise(A, B, dt_s, method="foh", *, cache=False):
    """Exact discretisation of ``x' = A x + B u`` over one step.

    Parameters
    ----------
    A : array_like, shape (..., n, n), 1/s
        State matrices (a leading batch shape is allowed).
    B : array_like, shape (..., n, m)
        Input matrices (units of state/s per unit of input).
    dt_s : float, s
        Step.
    method : {"foh", "zoh"}, default "foh"
        Input linearly interpolated between the samples, or held.
    cache : bool, default False
        Remember the result for the last 32 distinct systems (no batch),
        keyed by the exact bytes of ``A``, ``B`` and the step, so that it is
        bit for bit the result computed again; the arrays returned are then
        read-only and shared between the callers.  For the systems every
        run of a campaign discretises again (the virtual rig's axes on its
        fine grid, the servo; issue 12).

    Returns
    -------
    Phi : ndarray, shape (..., n, n)
        ``exp(A dt)``.
    G0, G1 : ndarray, shape (..., n, m)
        Input matrices of ``x+ = Phi x + G0 u_k + G1 u_k+1``; ``G1`` is zero
        for ``"zoh"``.

    Raises
    ------
    ModelError
        For an unknown ``method``.

    Notes
    -----
    Through the eigendecomposition of ``A`` (numpy only) when its
    eigenvectors' condition number is at most 1e4; else, or inside
    :func:`scipy_expm`, Van Loan's block matrix through
    :func:`scipy.linalg.expm` (see the module notes).

    Examples
    --------
    >>> from sidlib.models import discretise
    >>> Phi, G0, G1 = discretise([[0.0]], [[1.0]], 0.5, "foh")  # an integrator
    >>> float(Phi[0, 0]), float(G0[0, 0]), float(G1[0, 0])
    (1.0, 0.25, 0.25)
    """
    _check_method(method)
    A = np.asarray(A, dtype=float)
    B = np.asarray(B, dtype=float)
    if cache and A.ndim == 2 and B.ndim == 2:
        A, B = np.ascontiguousarray(A), np.ascontiguousarray(B)
        # keyed by the evaluation too: the rig's (inside scipy_expm) and the estimate's
        # servo are the same system, and the rig's must stay scipy's bit for bit
        return _discretise_of(A.shape, A.tobytes(), B.shape, B.tobytes(), float(dt_s), method,
                              _USE_SCIPY_EXPM.get())
    if not _USE_SCIPY_EXPM.get():
        fast = _discretise_eig(A, B, dt_s, method)
        if fast is not None:
            return fast
    n, m = A.shape[-1], B.shape[-1]
    batch = np.broadcast_shapes(A.shape[:-2], B.shape[:-2])
    k = n + (2 * m if method == "foh" else m)
    M = np.zeros(batch + (k, k))
    M[..., :n, :n] = A * dt_s
    M[..., :n, n:n + m] = B * dt_s
    if method == "foh":
        M[..., n:n + m, n + m:] = np.eye(m)
    E = scipy.linalg.expm(M)
    Phi = E[..., :n, :n]
    if method == "foh":
        G1 = E[..., :n, n + m:]
        return Phi, E[..., :n, n:n + m] - G1, G1
    return Phi, E[..., :n, n:n + m], np.zeros(batch + (n, m))


def _frozen(*arrays):
    """The arrays, read-only (a cache hands the same arrays to every caller)."""
    for a in arrays:
        a.flags.writeable = False
    return arrays


@functools.lru_cache(maxsize=32)
def _discretise_of(a_shape, a_bytes, b_shape, b_bytes, dt_s, method, scipy_only):
    """:func:`discretise` of the matrices given by their bytes, read-only.

    ``scipy_only``: whether :func:`scipy_expm` is on (part of the key; the
    call below runs in the caller's context, so under the same setting)."""
    A = np.frombuffer(a_bytes).reshape(a_shape)
    B = np.frombuffer(b_bytes).reshape(b_shape)
    assert scipy_only == _USE_SCIPY_EXPM.get()
    return _frozen(*(np.array(M) for M in discretise(A, B, dt_s, method)))


def discretise_noise(A, G, dt_s):
    """Exact discretisation of ``x' = A x + G w`` with unit white noise ``w``.

    Parameters
    ----------
    A : array_like, shape (..., n, n), 1/s
        State matrix (a batch broadcasts over the leading axes).
    G : array_like, shape (..., n, q)
        Noise input matrix.
    dt_s : float, s
        Step.

    Returns
    -------
    Phi : ndarray, shape (..., n, n)
        ``exp(A dt)``.
    L : ndarray, shape (..., n, n)
        Lower Cholesky factor of the discrete noise covariance
        ``Qd = int_0^dt exp(A s) G G' exp(A' s) ds``, so that
        ``x+ = Phi x + L e`` with ``e`` standard normal.

    Notes
    -----
    Van Loan's block-matrix exponential [1]_ for the covariance integral.

    Examples
    --------
    >>> from sidlib.models import discretise_noise
    >>> Phi, L = discretise_noise([[0.0]], [[1.0]], 0.25)   # a random walk
    >>> round(float(L[0, 0] ** 2), 12)
    0.25
    """
    A = np.asarray(A, dtype=float)
    G = np.asarray(G, dtype=float)
    n = A.shape[-1]
    batch = np.broadcast_shapes(A.shape[:-2], G.shape[:-2])
    M = np.zeros(batch + (2 * n, 2 * n))
    M[..., :n, :n] = -A
    M[..., :n, n:] = G @ np.swapaxes(G, -1, -2)
    M[..., n:, n:] = np.swapaxes(A, -1, -2)
    E = scipy.linalg.expm(M * dt_s)
    phi = np.swapaxes(E[..., n:, n:], -1, -2)
    qd = phi @ E[..., :n, n:]
    qd = 0.5 * (qd + np.swapaxes(qd, -1, -2))
    return phi, np.linalg.cholesky(qd + 1e-300 * np.eye(n))


def _first_order_scan(lam, s, *, overwrite=False):
    """``y[k] = lam y[k-1] + s[k]``, ``y[0] = s[0]``, along the last axis, all modes at once.

    A recursive filter in log2(K) vectorised passes (Hillis-Steele prefix
    scan: after the pass with stride ``d`` each sample holds the sum of its
    last ``2d`` terms).  scipy.signal.lfilter does the same mode by mode, but
    importing scipy.signal costs ~0.8 s, more than the command line's whole
    budget, and numpy has no recursive filter.

    ``overwrite=True`` runs the scan in ``s`` itself (an array the caller
    owns, of the result's dtype) instead of a copy.

    >>> import numpy as np
    >>> _first_order_scan(np.array([0.5]), np.array([[2.0, 1.0, 1.0, 1.0]])).tolist()
    [[2.0, 2.0, 2.0, 2.0]]
    """
    y = s if overwrite else np.array(s)
    p = np.array(lam)[..., None]
    K = y.shape[-1]
    t = np.empty(np.broadcast_shapes(p.shape[:-1] + (K,), y.shape), dtype=np.result_type(p, y))
    d = 1
    while d < K:
        # in place, into one work array: the same products and sums as
        # y[d:] = y[d:] + p y[:-d] (bit for bit), without two temporaries per pass
        np.multiply(p, y[..., :-d], out=t[..., :K - d])
        y[..., d:] += t[..., :K - d]
        p = p * p
        d *= 2
    return y


def _modal_basis(Phi):
    """``(lam, V, inv(V))`` of the stacked ``Phi``, or None when ``V`` is ill-conditioned."""
    lam, V = np.linalg.eig(Phi)                          # (nb, n), (nb, n, n)
    if np.any(np.linalg.cond(V) > _MAX_COND):
        return None
    return lam, V, np.linalg.inv(V)


@functools.lru_cache(maxsize=32)
def _modal_basis_of(shape, data):
    basis = _modal_basis(np.frombuffer(data).reshape(shape))
    return None if basis is None else _frozen(*basis)


def _propagate_modal(Phi, W, x0):
    """Modal propagation, or None when an eigenvector matrix is ill-conditioned.

    The modal basis of a small ``Phi`` (at most ``_MODAL_CACHE_ELEMENTS``
    elements: one system, as the virtual rig and the servo propagate in
    every run of a campaign) is remembered by its exact bytes, so that the
    eigen-decomposition is not repeated; the same LAPACK calls on the same
    numbers give the same basis, so the states are bit for bit the same.
    """
    nb, K, n = W.shape
    if Phi.size <= _MODAL_CACHE_ELEMENTS:
        Phi = np.ascontiguousarray(Phi)
        basis = _modal_basis_of(Phi.shape, Phi.tobytes())
    else:
        basis = _modal_basis(Phi)
    if basis is None:
        return None
    lam, V, Vi = basis
    # the modal initial state and inputs straight into one work array (nb, n, K + 1),
    # scanned in place: the same sums as concatenating them, without two copies
    Zs = np.empty((nb, n, K + 1), dtype=complex)
    np.einsum("bij,bj->bi", Vi, x0.astype(complex), out=Zs[:, :, 0])
    np.einsum("bij,bkj->bik", Vi, W, out=Zs[:, :, 1:])  # modal inputs
    Zs = _first_order_scan(lam, Zs, overwrite=True)
    return np.einsum("bij,bjk->bki", V, Zs).real         # (nb, K + 1, n)


def propagate(Phi, W, x0):
    """Run ``x[k+1] = Phi x[k] + W[k]`` for a batch of systems.

    Parameters
    ----------
    Phi : ndarray, shape (nb, n, n)
        Discrete state matrices.
    W : ndarray, shape (nb, K, n)
        Input terms of each step (units of the state).
    x0 : ndarray, shape (nb, n)
        Initial states.

    Returns
    -------
    X : ndarray, shape (nb, K + 1, n)
        States, ``X[:, 0] = x0``.

    Notes
    -----
    Mode by mode (a recursive first-order filter per mode) when ``Phi`` is
    diagonalisable with well-conditioned eigenvectors (condition number at
    most 1e6), else step by step.

    Examples
    --------
    >>> import numpy as np
    >>> from sidlib.models import propagate
    >>> X = propagate(np.array([[[0.5]]]), np.ones((1, 3, 1)), np.zeros((1, 1)))
    >>> X[0, :, 0].tolist()
    [0.0, 1.0, 1.5, 1.75]
    """
    Phi = np.asarray(Phi, dtype=float)
    W = np.asarray(W, dtype=float)
    x = np.array(x0, dtype=float)
    nb, K, n = W.shape
    X = _propagate_modal(Phi, W, x)
    if X is not None:
        return X
    X = np.empty((nb, K + 1, n))
    X[:, 0] = x
    PhiT = np.ascontiguousarray(np.swapaxes(Phi, 1, 2))
    if n == 1:
        ph = Phi[:, 0, 0]
        for k in range(K):
            x = ph[:, None] * x + W[:, k]
            X[:, k + 1] = x
    else:
        for k in range(K):
            x = np.matmul(x[:, None, :], PhiT)[:, 0] + W[:, k]
            X[:, k + 1] = x
    return X


def _step_inputs(G0, G1, U):
    """Input terms ``G0 u_k + G1 u_k+1`` of each step, shape (nb, K, n)."""
    return (np.einsum("bnm,bmk->bkn", G0, U[:, :, :-1])
            + np.einsum("bnm,bmk->bkn", G1, U[:, :, 1:]))


def _uniform_step(t):
    """The step of a uniform grid, or None when the grid is not uniform.

    Raises ModelError when ``t`` does not increase (a non-positive step is
    always off the grid, so that is tested only for a grid found not uniform).
    """
    dt, bad = first_off_step(t, rtol=EXACT_RTOL, atol=SAMPLING_ATOL)
    if bad is None:
        return dt
    if np.any(np.diff(t) <= 0):
        raise ModelError("t_s must increase")
    return None


def modal_outputs(A, B, C, D, t_s, U, method="foh"):
    """Outputs of ``x' = A x + B u, y = C x + D u`` from ``x(0) = 0`` on a uniform grid, modally.

    The outputs of :func:`simulate_states` (then ``C X + D U``) through the
    eigendecomposition of ``A`` itself: with ``A = V Λ V⁻¹`` each mode obeys
    ``z[k+1] = e^{λ dt} z[k] + dt (φ1 − φ2)(λ dt) b u[k] + dt φ2(λ dt) b
    u[k+1]`` (``b`` its row of ``V⁻¹ B``; first-order hold, :func:`discretise`),
    so neither ``Phi``, ``G0``, ``G1`` nor the eigendecomposition of ``Phi``
    that :func:`propagate` makes is formed, and of a complex-conjugate pair
    of modes only one is scanned (the other's contribution is its
    conjugate: ``y = Re Σ w_i (C V)_i z_i`` with ``w_i = 2`` for the pair's
    representative).  The same numbers to rounding (~1e-12 relative: the
    eigendecomposition's error, bounded by :data:`_EXPM_MAX_COND`).  Not for
    the virtual rig, whose states must stay bit for bit those of
    :func:`propagate`.

    Parameters
    ----------
    A, B, C, D : ndarray, shapes (n, n), (n, m), (r, n), (r, m)
        State-space matrices (SI; ``A`` in 1/s).
    t_s : ndarray (N,), s
        Increasing sample times.
    U : ndarray (m, N)
        Inputs at the samples (already delayed).
    method : {"foh", "zoh"}
        Input hold (see :func:`discretise`).

    Returns
    -------
    ndarray (r, N) or None
        None when the grid is not uniform (or has one sample), or ``A`` has
        no eigendecomposition with eigenvectors of 1-norm condition number
        at most :data:`_EXPM_MAX_COND` (defective or nearly so), or no
        states: the caller takes the general path.

    Raises
    ------
    ModelError
        For times that do not increase or an unknown ``method``.

    Examples
    --------
    >>> import numpy as np
    >>> y = modal_outputs(np.array([[-1.0]]), np.array([[1.0]]), np.eye(1), np.zeros((1, 1)),
    ...                   np.array([0.0, 0.5, 1.0]), np.ones((1, 3)))
    >>> np.round(y[0], 6).tolist()
    [0.0, 0.393469, 0.632121]
    """
    _check_method(method)
    n = A.shape[0]
    t = np.asarray(t_s, dtype=float).ravel()
    dt_s = _uniform_step(t) if t.size > 1 else None
    if n == 0 or dt_s is None:
        return None
    try:
        lam, V = np.linalg.eig(A)
        Vi = np.linalg.inv(V)
    except np.linalg.LinAlgError:
        return None
    cond = np.abs(V).sum(axis=0).max() * np.abs(Vi).sum(axis=0).max()
    if not cond <= _EXPM_MAX_COND:                      # also catches NaN
        return None
    keep = lam.imag >= 0                                 # real modes and one of each pair
    if np.iscomplexobj(lam) and np.count_nonzero(lam.imag > 0) != np.count_nonzero(lam.imag < 0):
        return None                                      # no exact pairs (not seen for real A)
    weight = np.where(lam.imag[keep] > 0, 2.0, 1.0)
    lam, CV, ViB = lam[keep], (C @ V)[:, keep] * weight, (Vi @ B)[keep]
    z = lam * dt_s
    p1, p2 = _phi12(z)
    b0 = dt_s * (p1 - p2) if method == "foh" else dt_s * p1
    Bu = ViB @ U                                         # (n_kept, N), complex
    Zs = np.empty(Bu.shape, dtype=complex)
    Zs[:, 0] = 0.0
    np.multiply(b0[:, None], Bu[:, :-1], out=Zs[:, 1:])
    if method == "foh":
        Zs[:, 1:] += (dt_s * p2)[:, None] * Bu[:, 1:]
    Zs = _first_order_scan(np.exp(z), Zs, overwrite=True)
    return (CV @ Zs).real + D @ U


def simulate_states(A, B, t_s, U, x0=None, *, method="foh"):
    """States of ``x' = A x + B u`` at the sample times, exactly.

    Parameters
    ----------
    A : array_like, shape (n, n), 1/s
        State matrix.
    B : array_like, shape (n, m)
        Input matrix (state units/s per unit of input).
    t_s : array_like, shape (N,), s
        Increasing sample times; uniform or not.
    U : array_like, shape (m, N)
        Inputs at the samples.
    x0 : array_like, shape (n,), optional
        Initial state (default zeros).
    method : {"foh", "zoh"}, default "foh"
        Input hold between samples (see :func:`discretise`).

    Returns
    -------
    X : ndarray, shape (n, N)
        States at ``t_s``.

    Raises
    ------
    ModelError
        For times that do not increase or an unknown ``method``.

    Notes
    -----
    On a uniform grid, one discretisation and :func:`propagate`; otherwise
    the step is discretised interval by interval (one matrix exponential per
    distinct step).  With ``"foh"`` the result equals
    :func:`control.forced_response`.
    """
    _check_method(method)
    A = np.asarray(A, dtype=float)
    B = np.asarray(B, dtype=float)
    t = np.asarray(t_s, dtype=float).ravel()
    U = np.asarray(U, dtype=float)
    n = A.shape[0]
    x0 = np.zeros(n) if x0 is None else np.asarray(x0, dtype=float).ravel()
    if t.size < 2:
        return x0[:, None].copy()
    dt = _uniform_step(t)
    if dt is not None:
        Phi, G0, G1 = discretise(A, B, dt, method)
        W = _step_inputs(G0[None], G1[None], U[None])
        return propagate(Phi[None], W, x0[None])[0].T
    X = np.empty((n, t.size))
    X[:, 0] = x0
    cache = {}
    for k, h in enumerate(np.diff(t)):
        key = round(float(h), 12)
        if key not in cache:
            cache[key] = discretise(A, B, h, method)
        Phi, G0, G1 = cache[key]
        X[:, k + 1] = Phi @ X[:, k] + G0 @ U[:, k] + G1 @ U[:, k + 1]
    return X


def simulate_linear_batch(A, B, C, D, t_s, U, x0=None, *, method="foh"):
    """Simulate a batch of linear systems on a uniform grid, exactly.

    Parameters
    ----------
    A, B, C, D : ndarray, shapes (nb, n, n), (nb, n, m), (nb, r, n), (nb, r, m)
        State-space matrices of each system (SI inputs).
    t_s : ndarray, shape (N,), s
        Uniform sample times.
    U : ndarray, shape (nb, m, N) or (m, N)
        Inputs (already delayed), shared by all systems when 2-D.
    x0 : ndarray, shape (nb, n), optional
        Initial states (default zeros).
    method : {"foh", "zoh"}, default "foh"
        Input hold between samples (see :func:`discretise`).

    Returns
    -------
    Y : ndarray, shape (nb, r, N)
        Outputs.

    Examples
    --------
    Two first-order lags with time constants 0.5 s and 1 s, unit step:

    >>> import numpy as np
    >>> from sidlib.models import simulate_linear_batch
    >>> A = np.array([[[-2.0]], [[-1.0]]]); B = -A
    >>> C = np.ones((2, 1, 1)); D = np.zeros((2, 1, 1))
    >>> t = np.arange(0.0, 1.01, 0.01)
    >>> Y = simulate_linear_batch(A, B, C, D, t, np.ones((1, t.size)))
    >>> np.round(Y[:, 0, -1], 4).tolist()
    [0.8647, 0.6321]
    """
    A = np.asarray(A, dtype=float)
    nb, n, _ = A.shape
    t = np.asarray(t_s, dtype=float).ravel()
    U = np.asarray(U, dtype=float)
    if U.ndim == 2:
        U = np.broadcast_to(U, (nb,) + U.shape)
    Phi, G0, G1 = discretise(A, B, float(t[1] - t[0]), method)
    x = np.zeros((nb, n)) if x0 is None else np.array(x0, dtype=float)
    X = propagate(Phi, _step_inputs(G0, G1, U), x)
    return np.einsum("brn,bkn->brk", C, X) + np.einsum("brm,bmk->brk", D, U)
