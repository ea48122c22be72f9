"""Nonlinear state-space models written as Python functions, and RK4.

A :class:`NonlinearModel` is ``x' = f(x, u, p)``, ``y = h(x, u, p)`` with
``f`` and ``h`` written by the user in numpy; :func:`rk4_simulate`
integrates it by a fixed-step fourth-order Runge-Kutta at the data rate,
inputs interpolated linearly (midpoint values for the two middle stages).
The time-domain output-error estimator (:func:`sidlib.estimation.tdoe`)
fits such models; :func:`rk4_newton` is how it gets a trajectory and its
sensitivities together: Newton's method on all samples at once, each
iteration one batched call of ``f`` over every sample and perturbation
(:func:`rk4_linearise`) and one linear recursion (:func:`linear_recursion`),
instead of ``4 (N - 1)`` sequential small calls; :func:`rk4_scalar` (Python
floats) is the sequential fall-back.
:func:`longitudinal_model` is a worked nonlinear aircraft (V, alpha, theta,
q) for examples, tests and benchmarks.

Writing a nonlinear model
-------------------------
``f(x, u, p)`` and ``h(x, u, p)`` receive

* ``x`` — the states: a sequence of ``n_states`` floats, or an array of
  shape ``(n_states, B)`` (``B`` sets evaluated together); unpack with
  ``V, alpha, theta, q = x``;
* ``u`` — the inputs: a sequence of floats, or an array ``(n_inputs, B)``
  (``(n_inputs, N, 1)`` in ``h``);
* ``p`` — a dict of parameter name to float, or to an array of shape ``(B,)``;

and return a sequence of ``n_states`` (``f``) or ``n_outputs`` (``h``)
values that broadcast to the shape of ``x[0]``.  Use elementwise numpy
operations only (``np.sin``, ``*``, ``np.where`` ...), no Python ``if`` on
array values and no in-place writes into ``x``.  ``h`` is called once for the
whole record with ``x`` of shape ``(n_states, N, B)``; when it is omitted the
outputs are the states named in ``outputs``.

The worked example below (also in :class:`NonlinearModel`, so that
``help(sidlib.models.NonlinearModel)`` shows it) fits a model to noisy
simulated data.
"""

from __future__ import annotations

import textwrap
from dataclasses import dataclass, field, replace

import numpy as np

from .._lazy import lazy_module
from ..exceptions import ModelError

# scipy costs ~0.3 s of import: loaded when a banded solve first runs (issue 12)
scipy = lazy_module("scipy", "scipy.linalg")

__all__ = [
    "LONGITUDINAL_TRUTH",
    "NonlinearModel",
    "longitudinal_model",
    "linear_recursion",
    "rk4_linearise",
    "rk4_newton",
    "rk4_scalar",
    "rk4_sensitivities",
    "rk4_simulate",
    "rk4_step_batch",
]

# The worked example, written once: appended to the module docstring and to
# NonlinearModel's (doctests run both).
_WORKED_EXAMPLE = """\
A first-order pitch-rate model with a nonlinear damping term,
``q' = Mq q + Mq3 q³ + Md δ``, fitted to noisy simulated data:

>>> import numpy as np
>>> from sidlib.models import NonlinearModel
>>> from sidlib.estimation import tdoe
>>> def f(x, u, p):
...     q, = x
...     return [p["Mq"] * q + p["Mq3"] * q**3 + p["Md"] * u[0]]
>>> model = NonlinearModel("pitch_rate", states=["q"], inputs=["de"], outputs=["q"],
...                        params={"Mq": -1.0, "Mq3": 0.0, "Md": 1.0}, f=f)
>>> t = np.arange(0.0, 10.0, 0.02)
>>> de = np.where((t > 1) & (t < 2), 1.0, 0.0) - np.where((t > 2) & (t < 3), 1.0, 0.0)
>>> truth = {"Mq": -2.0, "Mq3": -0.5, "Md": 3.0}
>>> q = model.simulate(t, de[None], truth)[0]
>>> z = q + np.random.default_rng(0).normal(0.0, 0.01, t.size)
>>> result = tdoe(t, de[None], z[None], model)
>>> result.summary()[["estimate", "std_error"]].round(2)  # doctest: +NORMALIZE_WHITESPACE
           estimate  std_error
parameter
Mq            -1.99       0.01
Mq3           -0.51       0.02
Md             3.00       0.01
>>> bool(result.converged)
True
"""
__doc__ += "\nExample\n-------\n" + _WORKED_EXAMPLE


@dataclass(frozen=True)
class NonlinearModel:
    """A nonlinear state-space model written as Python functions.

    Parameters
    ----------
    name : str
        Model name.
    states, inputs, outputs : list of str
        Names; outputs that equal states need no ``h``.
    params : dict of str to float
        Parameter names and nominal (starting) values.
    f : callable
        ``f(x, u, p) -> sequence of n_states arrays``, the state derivative
        (broadcast convention: :mod:`sidlib.models.nonlinear`).
    h : callable, optional
        ``h(x, u, p) -> sequence of n_outputs arrays``; default: the states
        named in ``outputs``.
    x0 : dict of str to float, optional
        Initial state (SI); default zeros, or the first measured value of an
        output that is a state.
    fixed : list of str
        Parameters held at their nominal values.
    units : dict of str to str
        Unit of each parameter, for the result tables.
    description : str
        One paragraph.

    See Also
    --------
    rk4_simulate, longitudinal_model, sidlib.estimation.tdoe

    Examples
    --------
    """

    name: str
    states: list
    inputs: list
    outputs: list
    params: dict
    f: object
    h: object = None
    x0: dict = None
    fixed: list = field(default_factory=list)
    units: dict = field(default_factory=dict)
    description: str = ""

    def __post_init__(self):
        object.__setattr__(self, "states", list(self.states))
        object.__setattr__(self, "inputs", list(self.inputs))
        object.__setattr__(self, "outputs", list(self.outputs))
        object.__setattr__(self, "params", {k: float(v) for k, v in dict(self.params).items()})
        if self.h is None:
            missing = [o for o in self.outputs if o not in self.states]
            if missing:
                raise ModelError(f"model {self.name}: outputs {missing} are not states; "
                                 "give h(x, u, p)")
        unknown = [k for k in self.fixed if k not in self.params]
        if unknown:
            raise ModelError(f"model {self.name}: fixed names {unknown} are not parameters")

    @property
    def param_names(self):
        """All parameter names."""
        return list(self.params)

    @property
    def free_names(self):
        """Names of the parameters estimated by default."""
        return [k for k in self.params if k not in self.fixed]

    def with_values(self, **values):
        """Copy with new nominal values."""
        p = dict(self.params)
        for k, v in values.items():
            if k not in p:
                raise ModelError(f"model {self.name}: unknown parameter {k!r}")
            p[k] = float(v)
        return replace(self, params=p)

    def initial_state(self, z=None):
        """Initial state (n_states,): ``x0`` entries, else first measured outputs, else 0."""
        x0 = np.zeros(len(self.states))
        for i, s in enumerate(self.states):
            if self.x0 and s in self.x0:
                x0[i] = float(self.x0[s])
            elif z is not None and s in self.outputs and self.h is None:
                x0[i] = float(z[self.outputs.index(s), 0])
        return x0

    def outputs_of(self, X, U, p):
        """Outputs (n_out, N, B) from states X (n_states, N, B) and inputs U (n_in, N)."""
        if self.h is None:
            idx = [self.states.index(o) for o in self.outputs]
            return X[idx]
        Y = self.h(X, U[:, :, None], p)
        return np.stack(np.broadcast_arrays(*Y, X[0]))[:-1]

    def simulate(self, t_s, u, theta=None, x0=None):
        """Simulate the outputs for one parameter set.

        Parameters
        ----------
        t_s : array_like, shape (N,), s
            Uniform sample times.
        u : array_like, shape (n_inputs, N)
            Inputs (SI).
        theta : dict, optional
            Parameter values overriding the nominal ones.
        x0 : array_like, shape (n_states,), optional
            Initial state (default :meth:`initial_state`).

        Returns
        -------
        ndarray, shape (n_outputs, N)
        """
        p = dict(self.params)
        p.update({k: float(v) for k, v in (theta or {}).items()})
        pb = {k: np.array([v]) for k, v in p.items()}
        u = np.atleast_2d(np.asarray(u, float))
        t = np.asarray(t_s, float)
        x0 = self.initial_state() if x0 is None else np.asarray(x0, float)
        X = rk4_scalar(self.f, t, u, x0, p)         # one set: Python floats are fastest
        X = rk4_simulate(self.f, t, u, x0[:, None], pb) if X is None else X[:, :, None]
        return self.outputs_of(X, u, pb)[..., 0]


NonlinearModel.__doc__ = NonlinearModel.__doc__.rstrip(" ") + textwrap.indent(_WORKED_EXAMPLE, "    ")


def rk4_simulate(f, t_s, u, x0, p):
    """Integrate ``x' = f(x, u, p)`` by fixed-step RK4 at the sample rate.

    Parameters
    ----------
    f : callable
        State derivative in broadcast style (:mod:`sidlib.models.nonlinear`).
    t_s : ndarray, shape (N,), s
        Uniform sample times.
    u : ndarray, shape (n_inputs, N) or (n_inputs, N, B)
        Inputs at the samples, linearly interpolated in between.
    x0 : ndarray, shape (n_states, B)
        Initial states of the B parameter sets.
    p : dict of str to ndarray (B,)
        Parameters.

    Returns
    -------
    X : ndarray, shape (n_states, N, B)
    """
    N = t_s.size
    dt = float(t_s[1] - t_s[0])
    if u.ndim == 2:
        u = u[:, :, None]
    um = 0.5 * (u[:, 1:] + u[:, :-1])
    uk_all = [u[:, k] for k in range(N)]        # pre-sliced: the loop is the hot path
    um_all = [um[:, k] for k in range(N - 1)]
    n, B = x0.shape
    X = np.empty((n, N, B))
    x = np.array(x0, dtype=float)
    X[:, 0] = x
    h2, h6, h3 = 0.5 * dt, dt / 6.0, dt / 3.0
    shape = x.shape

    def call(xx, uu):
        d = f(xx, uu, p)
        if not isinstance(d, np.ndarray):
            try:
                d = np.array(d, dtype=float)
            except ValueError:                 # ragged: some entries scalars
                d = np.stack(np.broadcast_arrays(*d, xx[0]))[:-1]
        if d.shape != shape:
            d = np.broadcast_to(d, shape)
        return d

    # the model's return type is checked once; a list of (B,) arrays takes the fast path
    probe = f(x, uk_all[0], p)
    fast = (isinstance(probe, (list, tuple)) and len(probe) == n
            and all(isinstance(d, np.ndarray) and d.shape == (B,) for d in probe))
    array = np.array
    for k in range(N - 1):
        uk, umk = uk_all[k], um_all[k]
        if fast:
            k1 = array(f(x, uk, p))
            k2 = array(f(x + h2 * k1, umk, p))
            k3 = array(f(x + h2 * k2, umk, p))
            k4 = array(f(x + dt * k3, uk_all[k + 1], p))
        else:
            k1 = call(x, uk)
            k2 = call(x + h2 * k1, umk)
            k3 = call(x + h2 * k2, umk)
            k4 = call(x + dt * k3, uk_all[k + 1])
        x = x + (h6 * (k1 + k4) + h3 * (k2 + k3))
        X[:, k + 1] = x
    return X


def rk4_scalar(f, t_s, u, x0, p):
    """Sequential RK4 of one parameter set with Python floats (low call overhead).

    Parameters
    ----------
    f : callable
        State derivative; here called with lists of floats and a dict of floats.
    t_s : ndarray, shape (N,), s
        Uniform sample times.
    u : ndarray, shape (n_inputs, N)
        Inputs at the samples, linearly interpolated in between.
    x0 : array_like, shape (n_states,)
        Initial state.
    p : dict of str to float or ndarray (1,)
        Parameters.

    Returns
    -------
    ndarray, shape (n_states, N), or None
        The trajectory; None when ``f`` cannot take floats (then use
        :func:`rk4_simulate`).
    """
    N = t_s.size
    dt = float(t_s[1] - t_s[0])
    h2, h6, h3 = 0.5 * dt, dt / 6.0, dt / 3.0
    ul = u.T.tolist()                                    # N lists of n_in floats
    um = (0.5 * (u[:, 1:] + u[:, :-1])).T.tolist()
    pf = {k: float(np.asarray(v).ravel()[0]) for k, v in p.items()}
    x = [float(v) for v in x0]
    n = len(x)
    out = [x]
    try:
        for k in range(N - 1):
            uk, umk = ul[k], um[k]
            k1 = f(x, uk, pf)
            k2 = f([x[i] + h2 * k1[i] for i in range(n)], umk, pf)
            k3 = f([x[i] + h2 * k2[i] for i in range(n)], umk, pf)
            k4 = f([x[i] + dt * k3[i] for i in range(n)], ul[k + 1], pf)
            x = [x[i] + h6 * (k1[i] + k4[i]) + h3 * (k2[i] + k3[i]) for i in range(n)]
            out.append(x)
    except (TypeError, AttributeError, IndexError, ValueError):
        return None
    return np.array(out, dtype=float).T                  # (n, N)


def rk4_step_batch(f, x, u0, um, u1, p, dt):
    """One RK4 step for a batch of states and parameter sets.

    Parameters
    ----------
    f : callable
        State derivative in broadcast style.
    x : ndarray, shape (n_states, B)
        States at the start of the step.
    u0, um, u1 : ndarray, shape (n_inputs, B)
        Inputs at the start, middle and end of the step.
    p : dict of str to ndarray (B,)
        Parameters.
    dt : float, s
        Step.

    Returns
    -------
    ndarray, shape (n_states, B)
        States at the end of the step.
    """
    a, b = _rk4_stages(f, x, u0, um, u1, p, dt)
    return x + a + b


def _rk4_stages(f, x, u0, um, u1, p, dt):
    """The two halves of an RK4 step's increment, ``dt/6 (k1 + k4)`` and ``dt/3 (k2 + k3)``."""
    def call(xx, uu):
        d = f(xx, uu, p)
        if not isinstance(d, np.ndarray):
            try:
                d = np.array(d, dtype=float)
            except ValueError:
                d = np.stack(np.broadcast_arrays(*d, xx[0]))[:-1]
        return np.broadcast_to(d, xx.shape)
    k1 = call(x, u0)
    k2 = call(x + 0.5 * dt * k1, um)
    k3 = call(x + 0.5 * dt * k2, um)
    k4 = call(x + dt * k3, u1)
    return dt / 6.0 * (k1 + k4), dt / 3.0 * (k2 + k3)


def rk4_sensitivities(f, t_s, u, X, p, free, h_x, h_p):
    """Sensitivities dx_k/dθ of an RK4 trajectory, all steps linearised at once.

    The one-step maps x_{k+1} = F(x_k, u, θ) are differentiated by central
    differences at every sample simultaneously (one batched RK4 step over
    ``(N-1)·2(n + n_p)`` parameter/state sets, :func:`rk4_linearise`), then
    the linear recursion ``S_{k+1} = Φ_k S_k + Γ_k`` can be run by the caller
    (:func:`linear_recursion`).

    Parameters
    ----------
    f, t_s, u, X, p, free, h_x, h_p
        As for :func:`rk4_linearise`; ``X`` is the nominal trajectory (e.g.
        from :func:`rk4_scalar`), ``h_x`` and ``h_p`` the central-difference
        steps.

    Returns
    -------
    Phi : ndarray, shape (N - 1, n_states, n_states)
        ``dF/dx`` of each step.
    Gamma : ndarray, shape (N - 1, n_states, len(free))
        ``dF/dtheta`` of each step.
    """
    _, Phi, Gam = rk4_linearise(f, t_s, u, X, p, free, h_x, h_p, central=True)
    return Phi, Gam


#: glibc's largest dynamic mmap threshold on 64-bit systems (32 MiB, mallopt(3)): freeing a
#: larger block leaves the threshold where it is
_GLIBC_MMAP_THRESHOLD_MAX = 32 * 1024 * 1024


def _heap_for_temporaries(nbytes):
    """Let glibc's malloc serve a batch's temporaries from its heap; does nothing else.

    glibc serves a block larger than its mmap threshold (128 KiB when a
    process starts) by a fresh mmap, whose pages fault in one by one when
    first written and go back to the system when it is freed.  It raises
    the threshold to the size of an mmap'd block when that block is freed,
    and the heap's trim threshold to twice that (mallopt(3), "dynamic mmap
    threshold").  A batched model call makes dozens of temporaries of
    0.1-1 MB: in a process that has not freed anything large yet, every one
    of them is mapped, faulted in page by page and unmapped again (measured
    on the longitudinal tdoe benchmark: ~7000 page faults and a third of the
    fit's time).  Allocating ``nbytes`` and freeing them at once raises the
    threshold as glibc's own rule does after any large numpy array: no page
    is written, no setting is changed, and where malloc is not glibc's this
    is an allocation and a free that cost microseconds.
    """
    n = min(int(nbytes), _GLIBC_MMAP_THRESHOLD_MAX) // 8
    if n > 16384:                                # at or below glibc's starting threshold
        np.empty(n)


def rk4_linearise(f, t_s, u, X, p, free, h_x, h_p, *, central=False):
    """The one-step RK4 maps along a trajectory and their derivatives, all samples at once.

    ``x_{k+1} = F(x_k, u, θ)`` is evaluated at every sample ``X[:, k]`` of the
    given trajectory together with its perturbations, in one batched RK4 step
    (columns ordered perturbation-major): the nominal ``F`` and forward
    differences from it (``1 + n + n_p`` sets per sample), or central
    differences (``1 + 2 (n + n_p)`` sets).  The differences are taken of
    the increments ``F(x) − x`` (the state's own perturbation added as
    applied), not of ``F``: a state of ~50 (an airspeed) would add its
    rounding, ~1e-14, to a parameter's one-step effect of ~1e-9.

    Parameters
    ----------
    f : callable
        State derivative in broadcast style.
    t_s : ndarray, shape (N,), s
        Uniform sample times.
    u : ndarray, shape (n_inputs, N)
        Inputs at the samples.
    X : ndarray, shape (n_states, N)
        The trajectory (need not be an RK4 solution: Newton iterates are not).
    p : dict of str to float or ndarray (1,)
        Nominal parameters.
    free : sequence of str
        Parameters differentiated (may be empty).
    h_x : ndarray, shape (n_states,)
        Difference steps of the states (state units).
    h_p : ndarray, shape (len(free),)
        Difference steps of the free parameters.
    central : bool
        Central differences instead of forward ones.

    Returns
    -------
    F : ndarray, shape (N - 1, n_states)
        ``F(X[:, k])``.
    Phi : ndarray, shape (N - 1, n_states, n_states)
        ``dF/dx`` of each step.
    Gamma : ndarray, shape (N - 1, n_states, len(free))
        ``dF/dtheta`` of each step.
    """
    n, N = X.shape
    K = N - 1
    free = list(free)
    nd = n + len(free)
    m = 1 + (2 if central else 1) * nd              # nominal, +steps, (-steps)
    # at their peak the RK4 stages hold ~2.5 times the batch's inputs (k1 … k4, the stage
    # states, the model's temporaries: 7.0 MB for 2.8 MB of states, parameters and inputs
    # on the longitudinal benchmark, tracemalloc); freeing twice the inputs puts glibc's
    # mmap threshold above every temporary and its trim threshold (4x) above that peak
    _heap_for_temporaries(2 * 8 * m * K * (n + len(p) + 3 * u.shape[0]))
    steps = np.concatenate([h_x, h_p])
    xs = np.repeat(X[:, None, :-1], m, axis=1)       # (n, m, K)
    for i in range(n):
        xs[i, 1 + i] += h_x[i]
        if central:
            xs[i, 1 + nd + i] -= h_x[i]
    pf = {k: float(np.asarray(v).ravel()[0]) for k, v in p.items()}
    pb = {k: np.full(m * K, v) for k, v in pf.items() if k not in free}
    for j, k in enumerate(free):
        col = np.full(m, pf[k])
        col[1 + n + j] += h_p[j]
        if central:
            col[1 + nd + n + j] -= h_p[j]
        pb[k] = np.repeat(col, K)
    u0 = np.tile(u[:, :-1], (1, m))
    u1 = np.tile(u[:, 1:], (1, m))
    um = 0.5 * (u1 + u0)
    dt = float(t_s[1] - t_s[0])
    a, b = _rk4_stages(f, xs.reshape(n, m * K), u0, um, u1, pb, dt)
    a, b = a.reshape(n, m, K), b.reshape(n, m, K)
    F = X[:, :-1] + a[:, 0] + b[:, 0]                # rk4_step_batch's sums, bit for bit
    # the differences of the increments, not of the states: x (~V = 50 m/s) would add
    # its rounding (~1e-14) to differences of ~1e-9 (a parameter's effect over one step);
    # the states' own perturbation enters exactly as applied
    dX = a + b
    if central:
        D = (dX[:, 1:1 + nd] - dX[:, 1 + nd:]) / (2.0 * steps)[None, :, None]
        for i in range(n):
            D[i, i] += (xs[i, 1 + i] - xs[i, 1 + nd + i]) / (2.0 * h_x[i])
    else:
        D = (dX[:, 1:] - dX[:, :1]) / steps[None, :, None]
        for i in range(n):
            D[i, i] += (xs[i, 1 + i] - xs[i, 0]) / h_x[i]
    J = np.moveaxis(D, 2, 0)                         # (K, n, n + n_p)
    return F.T, J[:, :, :n], J[:, :, n:]


def linear_recursion(Phi, G, M0):
    """Run ``M[k+1] = Phi[k] M[k] + G[k]`` (a time-varying linear recursion).

    Parameters
    ----------
    Phi : ndarray, shape (K, n, n)
        Step matrices.
    G : ndarray, shape (K, n, c)
        Input terms.
    M0 : ndarray, shape (n, c)
        Initial value.

    Returns
    -------
    M : ndarray, shape (K + 1, n, c)
    """
    # one banded triangular solve (LAPACK dtbtrs through scipy.linalg.lapack; numpy has no
    # matrix recursion): the unknowns M[1..K] stacked, I on the diagonal and -Phi[k] below
    # it, 2n - 1 sub-diagonals.  The recursion in compiled code (before: a blocked Python
    # recursion, 2 sqrt(K) steps of batched products), equal to rounding
    Phi = np.asarray(Phi, dtype=float)
    K, n, _ = Phi.shape
    c = G.shape[2]
    if K == 0:
        return np.array(M0, dtype=float)[None]
    rhs = np.array(G, dtype=float).reshape(K * n, c)
    rhs[:n] += Phi[0] @ M0
    ab = np.zeros((2 * n, K * n))            # lower band storage: ab[r - q, q] = T[r, q]
    for i in range(n):
        for j in range(n):                   # T[k n + i, (k - 1) n + j] = -Phi[k][i, j]
            ab[n + i - j, j:(K - 1) * n:n] = -Phi[1:, i, j]
    x, info = scipy.linalg.lapack.dtbtrs(ab, rhs, uplo="L", trans="N", diag="U")
    M = np.empty((K + 1, n, c))
    M[0] = M0
    M[1:] = x.reshape(K, n, c)
    return M


def rk4_newton(f, t_s, u, X_guess, p, free, h_x, h_p, S0, *, tol=1e-8, max_iter=12,
               full_first=False, central=True):
    """An RK4 trajectory and its sensitivities by Newton's method over all samples at once.

    The sequential recursion ``x_{k+1} = F(x_k, θ)`` (``x_0`` fixed) is
    solved as one nonlinear system in all samples: each Newton iteration
    evaluates the one-step maps and their state derivatives at every sample
    in one batched call (:func:`rk4_linearise`) and corrects the trajectory
    by the linear recursion ``δ_{k+1} = Φ_k δ_k + (F(x_k) − x_{k+1})``.  From
    a good guess (the previous trajectory moved by its sensitivities) one or
    two iterations reach the RK4 solution to rounding, at the cost of a few
    large numpy calls instead of ``4 (N − 1)`` small ones.  The last
    iteration also differentiates by the parameters, and the same recursion
    gives the sensitivities ``S_{k+1} = Φ_k S_k + Γ_k``.

    Parameters
    ----------
    f, t_s, u, p
        As for :func:`rk4_linearise`.
    X_guess : ndarray, shape (n_states, N)
        Starting trajectory; its first column is the initial state.
    free : sequence of str
        Parameters differentiated (the first ``len(free)`` columns of ``S``).
    h_x : ndarray, shape (n_states,)
        Forward-difference steps of the states.
    h_p : ndarray, shape (len(free),)
        Forward-difference steps of the parameters.
    S0 : ndarray, shape (n_states, P)
        Sensitivities of the initial state (``P >= len(free)`` columns).
    tol : float
        Convergence: the last correction at most ``tol`` times each state's
        largest magnitude.
    max_iter : int
        Iteration limit.
    full_first : bool
        Differentiate by the parameters from the first iteration (when the
        guess is already close).
    central : bool
        Central differences in the last iteration, which gives the
        sensitivities (the others, which only correct the trajectory, use
        forward differences).

    Returns
    -------
    X : ndarray, shape (n_states, N), or None
        The RK4 trajectory; None when Newton did not converge (then
        integrate sequentially, :func:`rk4_scalar`).
    S : ndarray, shape (N, n_states, P), or None
        ``dX/dθ``.
    """
    X = np.array(X_guess, dtype=float)
    n, N = X.shape
    P = S0.shape[1]
    npar = len(free)
    scale = np.maximum(np.max(np.abs(X), axis=1), 1e-3)
    full = full_first
    with np.errstate(all="ignore"):
        for _ in range(max_iter):
            F, Phi, Gam = rk4_linearise(f, t_s, u, X, p, free if full else (), h_x,
                                        h_p if full else h_p[:0], central=full and central)
            r = F - X[:, 1:].T                                        # defects (K, n)
            if not np.all(np.isfinite(r)) or not np.all(np.isfinite(Phi)):
                return None, None
            if full:
                G = np.zeros((N - 1, n, 1 + P))
                G[:, :, 0] = r
                G[:, :, 1:1 + npar] = Gam
                M0 = np.zeros((n, 1 + P))
                M0[:, 1:] = S0
            else:
                G, M0 = r[:, :, None], np.zeros((n, 1))
            M = linear_recursion(Phi, G, M0)
            X += M[:, :, 0].T
            small = float(np.max(np.abs(M[:, :, 0]) / scale))
            if not np.isfinite(small):
                return None, None
            if full and small <= tol:
                return X, M[:, :, 1:]
            full = small <= 1e-4            # Newton is quadratic: the next one is ~small**2
    return None, None


# -- a nonlinear longitudinal aircraft, for examples, tests and benchmarks --------

#: Aerodynamic coefficients of :func:`longitudinal_model` (a light aircraft,
#: per rad; ``CLq``, ``Cmq`` per unit of q c / (2 V)).
LONGITUDINAL_TRUTH = {
    "CL0": 0.25, "CLa": 4.8, "CLq": 7.0, "CLde": 0.40,
    "CD0": 0.030, "CDa": 0.10, "CDa2": 0.50,
    "Cm0": 0.02, "Cma": -0.70, "Cmq": -12.0, "Cmde": -1.10,
}
#: Mass [kg], wing area [m²], chord [m], pitch inertia [kg m²], air density [kg/m³].
_LON = {"mass": 1000.0, "S": 16.0, "c": 1.5, "Iy": 1800.0, "rho": 1.2, "g": 9.81}


_QSM = 0.5 * _LON["rho"] * _LON["S"] / _LON["mass"]     # qbar S / (m V²) [1/m]
_QSI = 0.5 * _LON["rho"] * _LON["S"] * _LON["c"] / _LON["Iy"]
_HC = 0.5 * _LON["c"]
_G = _LON["g"]


def _lon_f(x, u, p):
    # numpy broadcast style, constants folded: about 35 array operations.  On arrays the
    # sums are accumulated in place (``_lin``) and ``_QSM V²`` formed once: the same
    # products and sums in the same order, bit for bit, with fewer temporaries; a third
    # of a call is its four sines and cosines
    V, alpha, theta, q = x
    qhat = q * _HC / V
    de = u[0]
    CL = _lin(p["CL0"], p["CLa"], alpha, p["CLq"], qhat, p["CLde"], de)
    CD = p["CD0"] + (p["CDa"] + p["CDa2"] * alpha) * alpha
    Cm = _lin(p["Cm0"], p["Cma"], alpha, p["Cmq"], qhat, p["Cmde"], de)
    V2 = V * V
    qsv = _QSM * V2
    T = p["thrust"] * (1.0 / _LON["mass"])        # thrust per unit mass [m/s²]
    gam = theta - alpha
    Vdot = T * np.cos(alpha) - qsv * CD - _G * np.sin(gam)
    adot = q + (_G * np.cos(gam) - T * np.sin(alpha) - qsv * CL) / V
    return [Vdot, adot, q, _QSI * V2 * Cm]


def _lin(c0, c1, x1, c2, x2, c3, x3):
    """``c0 + c1 x1 + c2 x2 + c3 x3``, left to right; in place when ``c1 x1`` is an array."""
    s = c1 * x1
    if not isinstance(s, np.ndarray) or s.shape != np.broadcast_shapes(
            np.shape(c0), s.shape, np.shape(c2), np.shape(x2), np.shape(c3), np.shape(x3)):
        return c0 + s + c2 * x2 + c3 * x3
    s += c0                                        # c0 + c1 x1 (addition commutes exactly)
    s += c2 * x2
    s += c3 * x3
    return s


def longitudinal_model(airspeed_mps=50.0, coefficients=None):
    """A nonlinear longitudinal aircraft model (states V, α, θ, q), trimmed.

    A light aircraft (1000 kg, 16 m² wing) with the aerodynamic model
    ``CL = CL0 + CLa α + CLq q̂ + CLde δe``, ``CD = CD0 + CDa α + CDa2 α²``,
    ``Cm = Cm0 + Cma α + Cmq q̂ + Cmde δe`` (``q̂ = q c / 2V``): eleven
    aerodynamic parameters, plus the (fixed) thrust.  It shows how a
    flight-test user writes a nonlinear model for :func:`tdoe`.

    Parameters
    ----------
    airspeed_mps : float, m/s
        Trim airspeed (level flight).
    coefficients : dict, optional
        Aerodynamic coefficients (default :data:`LONGITUDINAL_TRUTH`).

    Returns
    -------
    model : NonlinearModel
        Inputs ``["de"]`` (elevator, rad, *total* deflection), outputs and
        states ``["V", "alpha", "theta", "q"]`` (m/s, rad, rad, rad/s);
        nominal values = the coefficients; ``thrust`` [N] fixed at trim.
        ``model.x0`` is the trim state.
    trim : dict
        ``V``, ``alpha``, ``theta``, ``de`` [rad] and ``thrust`` [N] at trim.

    Examples
    --------
    >>> from sidlib.models import longitudinal_model
    >>> model, trim = longitudinal_model()
    >>> round(trim["alpha"], 4), len(model.free_names)
    (0.0331, 11)
    """
    import scipy.optimize  # scipy.optimize costs ~0.3 s to import and sidlib estimate never needs it
    coef = dict(LONGITUDINAL_TRUTH if coefficients is None else coefficients)
    V = float(airspeed_mps)

    def eqs(z):
        alpha, de, T = z
        p = dict(coef, thrust=T)
        d = _lon_f(np.array([V, alpha, alpha, 0.0]), np.array([de]), p)
        return [d[0], d[1], d[3]]

    alpha, de, T = scipy.optimize.fsolve(eqs, [0.02, 0.0, 500.0], xtol=1e-13)
    trim = {"V": V, "alpha": float(alpha), "theta": float(alpha), "de": float(de),
            "thrust": float(T)}
    params = dict(coef, thrust=float(T))
    units = {k: "1/rad" for k in coef}
    units.update({"CL0": "", "CD0": "", "Cm0": "", "CDa2": "1/rad²", "thrust": "N"})
    model = NonlinearModel(
        "longitudinal", states=["V", "alpha", "theta", "q"], inputs=["de"],
        outputs=["V", "alpha", "theta", "q"], params=params, f=_lon_f,
        x0={"V": V, "alpha": trim["alpha"], "theta": trim["theta"], "q": 0.0},
        fixed=["thrust"], units=units,
        description="Nonlinear longitudinal light-aircraft model (V, alpha, theta, q).")
    return model, trim
