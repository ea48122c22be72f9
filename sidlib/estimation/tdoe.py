"""Time-domain output error for linear and user-written nonlinear models.

The model output ``y(t, θ)`` is simulated over the record and the residuals
``v = z − y`` of every output are minimised in the maximum-likelihood sense
by the shared modified Newton–Raphson core (:mod:`sidlib.mle`), with the noise
variances re-estimated from the residuals.  Two kinds of model are accepted:

* a :class:`sidlib.models.LinearModel` (the rig models, transfer functions),
  simulated by the exact first-order-hold discretisation, input delays
  included;
* a :class:`NonlinearModel`: state derivative ``f(x, u, p)`` and output
  ``h(x, u, p)`` written by the user in numpy, integrated by a fixed-step
  fourth-order Runge–Kutta at the data rate, inputs interpolated linearly
  (midpoint values for the two middle stages).

Initial states and output biases can be estimated as nuisance parameters
(named ``x0_<state>`` and ``bias_<output>``).  Sensitivities of a nonlinear
model come from finite differences of the one-step RK4 map, evaluated at
every sample *at once* (one batched call of the model function over all
samples and perturbations) and chained along the trajectory; the nominal
trajectory itself is integrated with the model function called on Python
floats, which keeps the sequential part cheap.  (``sensitivities="batch"``
instead integrates all perturbed parameter sets together.)  So the model
functions must be written in numpy broadcast style, working on floats and on
arrays alike (see below).  The standard errors are reported both as the
conventional Cramér–Rao bounds and corrected for coloured residuals
(Morelli & Klein 1997), which is what real residuals need.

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

Example
-------
A first-order pitch-rate model with a nonlinear damping term,
``q' = Mq q + Mq3 q³ + Md δ``, fitted to noisy simulated data:

>>> import numpy as np
>>> from sidlib.estimation import NonlinearModel, tdoe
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

References
----------
Klein, V. and Morelli, E. A., *Aircraft System Identification*, AIAA 2006,
ch. 6 (output error) and sec. 6.5 (coloured residuals); Morelli, E. A. and
Klein, V., J. Guidance, Control, and Dynamics 20(1), 1997.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import scipy.linalg

from ..exceptions import EstimationError, ModelError
from ..models import delay_inputs
from .. import mle
from .common import ParamMap, as_record, build_result, start_mapping

__all__ = [
    "LONGITUDINAL_TRUTH",
    "NonlinearModel",
    "longitudinal_model",
    "rk4_simulate",
    "simulate_linear_batch",
    "tdoe",
]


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
        (see the module docstring for the broadcast convention).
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
        from dataclasses import replace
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
        x0 = self.initial_state() if x0 is None else np.asarray(x0, float)
        X = rk4_simulate(self.f, np.asarray(t_s, float), u, x0[:, None], pb)
        return self.outputs_of(X, u, pb)[..., 0]


def rk4_simulate(f, t_s, u, x0, p):
    """Integrate ``x' = f(x, u, p)`` by fixed-step RK4 at the sample rate.

    Parameters
    ----------
    f : callable
        State derivative in broadcast style (module docstring).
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


def _rk4_scalar(f, t_s, u, x0, p):
    """Sequential RK4 of one parameter set with Python floats (low call overhead).

    ``f`` receives lists of floats; returns None when it cannot (then the
    array path is used).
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


def _rk4_step_batch(f, x, u0, um, u1, p, dt):
    """One RK4 step for a batch: x (n, B), inputs (n_in, B), p of (B,) arrays."""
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
    return x + dt / 6.0 * (k1 + k4) + dt / 3.0 * (k2 + k3)


def _rk4_sensitivities(f, t_s, u, X, p, free, h_x, h_p):
    """Sensitivities dx_k/dθ of an RK4 trajectory, all steps linearised at once.

    The one-step maps x_{k+1} = F(x_k, u, θ) are differentiated by central
    differences at every sample simultaneously (one batched RK4 step over
    ``(N-1)·(2(n + n_p) + 1)`` parameter/state sets), then the linear
    recursion ``S_{k+1} = Φ_k S_k + Γ_k`` is run.  Returns (Φ, Γ) per step.
    """
    n, N = X.shape
    npar = len(free)
    dt = float(t_s[1] - t_s[0])
    K = N - 1
    m = 2 * (n + npar)
    xs = np.repeat(X[:, :-1, None], m, axis=2)                    # (n, K, m)
    for i in range(n):
        xs[i, :, 2 * i] += h_x[i]
        xs[i, :, 2 * i + 1] -= h_x[i]
    pb = {k: np.full((K, m), float(np.asarray(v).ravel()[0])) for k, v in p.items()}
    for j, k in enumerate(free):
        c = 2 * (n + j)
        pb[k][:, c] += h_p[j]
        pb[k][:, c + 1] -= h_p[j]
    u0 = u[:, :-1, None]
    u1 = u[:, 1:, None]
    um = 0.5 * (u0 + u1)
    Xn = _rk4_step_batch(f, xs.reshape(n, -1), np.broadcast_to(u0, (u.shape[0], K, m)).reshape(u.shape[0], -1),
                         np.broadcast_to(um, (u.shape[0], K, m)).reshape(u.shape[0], -1),
                         np.broadcast_to(u1, (u.shape[0], K, m)).reshape(u.shape[0], -1),
                         {k: v.ravel() for k, v in pb.items()}, dt).reshape(n, K, m)
    D = (Xn[:, :, 0::2] - Xn[:, :, 1::2])                         # (n, K, n + npar)
    Phi = D[:, :, :n] / (2.0 * h_x)[None, None, :]                # (n, K, n): dF_i/dx_j
    Gam = D[:, :, n:] / (2.0 * h_p)[None, None, :]                # (n, K, npar)
    return np.moveaxis(Phi, 1, 0), np.moveaxis(Gam, 1, 0)         # (K, n, n), (K, n, npar)


def _foh_matrices(A, B, dt):
    """Batched exact first-order-hold discretisation: Φ, Γ0, Γ1 (B_batch, ...)."""
    nb, n, _ = A.shape
    m = B.shape[-1]
    M = np.zeros((nb, n + 2 * m, n + 2 * m))
    M[:, :n, :n] = A * dt
    M[:, :n, n:n + m] = B * dt
    M[:, n:n + m, n + m:] = np.eye(m)
    E = scipy.linalg.expm(M)
    Phi = E[:, :n, :n]
    G1 = E[:, :n, n + m:]
    G0 = E[:, :n, n:n + m] - G1
    return Phi, G0, G1


def _propagate_modal(Phi, W, x0):
    """x_{k+1} = Φ x_k + w_k for a batch, mode by mode with scipy.signal.lfilter.

    Returns None when an eigenvector matrix is ill-conditioned (then the
    caller propagates step by step).
    """
    from scipy.signal import lfilter

    nb, K, n = W.shape
    lam, V = np.linalg.eig(Phi)                          # (nb, n), (nb, n, n)
    if np.any(np.linalg.cond(V) > 1e6):
        return None
    Vi = np.linalg.inv(V)
    Zw = np.einsum("bij,bkj->bik", Vi, W)                # modal inputs (nb, n, K)
    z0 = np.einsum("bij,bj->bi", Vi, x0.astype(complex))
    Zs = np.empty((nb, n, K + 1), dtype=complex)
    Zs[:, :, 0] = z0
    for b in range(nb):
        for i in range(n):
            Zs[b, i, 1:], _ = lfilter([1.0], [1.0, -lam[b, i]], Zw[b, i], zi=[lam[b, i] * z0[b, i]])
    return np.einsum("bij,bjk->bki", V, Zs).real         # (nb, N, n)


def simulate_linear_batch(A, B, C, D, t_s, U, x0=None):
    """Simulate B_batch linear systems on a uniform grid (exact FOH).

    Parameters
    ----------
    A, B, C, D : ndarray, shapes (nb, n, n), (nb, n, m), (nb, r, n), (nb, r, m)
        State-space matrices of each system (SI inputs).
    t_s : ndarray, shape (N,), s
        Uniform sample times.
    U : ndarray, shape (nb, m, N) or (m, N)
        Inputs (already delayed).
    x0 : ndarray, shape (nb, n), optional
        Initial states (default zeros).

    Returns
    -------
    Y : ndarray, shape (nb, r, N)
    """
    nb, n, _ = A.shape
    N = t_s.size
    dt = float(t_s[1] - t_s[0])
    if U.ndim == 2:
        U = np.broadcast_to(U, (nb,) + U.shape)
    Phi, G0, G1 = _foh_matrices(A, B, dt)
    W = np.einsum("bnm,bmk->bkn", G0, U[:, :, :-1]) + np.einsum("bnm,bmk->bkn", G1, U[:, :, 1:])
    x = np.zeros((nb, n)) if x0 is None else np.array(x0, dtype=float)
    X = _propagate_modal(Phi, W, x)
    if X is not None:
        return np.einsum("brn,bkn->brk", C, X) + np.einsum("brm,bmk->brk", D, U)
    X = np.empty((nb, N, n))
    X[:, 0] = x
    PhiT = np.ascontiguousarray(np.swapaxes(Phi, 1, 2))
    if n == 1:
        ph = Phi[:, 0, 0]
        for k in range(N - 1):
            x = ph[:, None] * x + W[:, k]
            X[:, k + 1] = x
    else:
        for k in range(N - 1):
            x = np.matmul(x[:, None, :], PhiT)[:, 0] + W[:, k]
            X[:, k + 1] = x
    return np.einsum("brn,bkn->brk", C, X) + np.einsum("brm,bmk->brk", D, U)




class _UseBatch(Exception):
    """The model function cannot take floats: fall back to batched differences."""


class _TimeProblem:
    """Residuals of a time-domain output-error fit, batched over parameter sets."""

    def __init__(self, model, t, U, Z, free, *, x0=None, estimate_x0=(), bias=()):
        self.model, self.t, self.U, self.Z = model, t, U, Z
        self.linear = not isinstance(model, NonlinearModel)
        self.x0_names = list(estimate_x0)
        self.bias_names = list(bias)
        states = list(model.states)
        outputs = list(model.outputs)
        for s in self.x0_names:
            if s not in states:
                raise EstimationError(f"estimate_x0: {s!r} is not a state of {model.name} ({states})")
        for o in self.bias_names:
            if o not in outputs:
                raise EstimationError(f"bias: {o!r} is not an output of {model.name} ({outputs})")
        self.x0_idx = [states.index(s) for s in self.x0_names]
        self.bias_idx = [outputs.index(o) for o in self.bias_names]
        if self.linear:
            self.pm = ParamMap(model, free)
            self.model_free = self.pm.names
            base_x0 = np.zeros(len(states)) if x0 is None else np.asarray(x0, float)
        else:
            unknown = [k for k in free if k not in model.params]
            if unknown:
                raise EstimationError(f"unknown parameters {unknown} of {model.name}")
            self.model_free = list(free)
            base_x0 = model.initial_state(Z) if x0 is None else np.asarray(x0, float)
        self.base_x0 = base_x0
        self.names = (self.model_free + [f"x0_{s}" for s in self.x0_names]
                      + [f"bias_{o}" for o in self.bias_names])
        self.n_model = len(self.model_free)

    def start(self, start):
        th = np.zeros(len(self.names))
        if self.linear:
            th[:self.n_model] = self.pm.start(start)
        else:
            p = dict(self.model.params)
            p.update({k: v for k, v in start_mapping(start).items() if k in p})
            th[:self.n_model] = [p[k] for k in self.model_free]
        extra = start_mapping(start)
        for i, s in enumerate(self.x0_names):
            th[self.n_model + i] = extra.get(f"x0_{s}", self.base_x0[self.x0_idx[i]])
        for i, o in enumerate(self.bias_names):
            th[self.n_model + len(self.x0_names) + i] = extra.get(f"bias_{o}", 0.0)
        return th

    def bounds(self):
        lo = np.full(len(self.names), -np.inf)
        hi = np.full(len(self.names), np.inf)
        if self.linear:
            lo[:self.n_model], hi[:self.n_model] = self.pm.lower, self.pm.upper
        return lo, hi

    def typical(self, th0):
        typ = np.maximum(np.abs(th0), 1e-2)
        if self.n_model < len(typ):
            zs = np.maximum(np.std(self.Z, axis=1), 1e-6)
            for i, o in enumerate(self.bias_idx):
                typ[self.n_model + len(self.x0_names) + i] = max(abs(th0[self.n_model + len(self.x0_names) + i]), zs[o])
            for i in range(len(self.x0_names)):
                typ[self.n_model + i] = max(abs(th0[self.n_model + i]), 1e-3)
        return typ

    def outputs(self, thetas):
        nb = thetas.shape[0]
        x0 = np.repeat(self.base_x0[None, :], nb, axis=0)
        for i, j in enumerate(self.x0_idx):
            x0[:, j] = thetas[:, self.n_model + i]
        th_m = thetas[:, :self.n_model]
        if self.linear:
            mats = [self.pm.matrices(th) for th in th_m]
            A, B, C, D = (np.stack([mm[k] for mm in mats]) for k in range(4))
            taus = [self.pm.delays(th) for th in th_m]
            if any(np.any(tt) for tt in taus):
                U = np.stack([delay_inputs(self.t, self.U, tt) for tt in taus])
            else:
                U = self.U
            Y = simulate_linear_batch(A, B, C, D, self.t, U, x0)
        else:
            p = {k: np.full(nb, v) for k, v in self.model.params.items()}
            for i, k in enumerate(self.model_free):
                p[k] = th_m[:, i].copy()
            X = rk4_simulate(self.model.f, self.t, self.U, x0.T.copy(), p)
            Y = np.moveaxis(self.model.outputs_of(X, self.U, p), -1, 0)   # (nb, r, N)
        for i, o in enumerate(self.bias_idx):
            Y[:, o] += thetas[:, self.n_model + len(self.x0_names) + i][:, None]
        return Y

    def residuals(self, thetas):
        return self.Z[None] - self.outputs(thetas)

    def _params(self, th):
        p = dict(self.model.params)
        for i, k in enumerate(self.model_free):
            p[k] = float(th[i])
        return p

    def jacobian(self, th):
        """Residuals and sensitivities of a nonlinear model: sequential nominal
        trajectory in floats, sensitivities from the linearised one-step maps."""
        p = self._params(th)
        x0 = self.base_x0.copy()
        for i, j in enumerate(self.x0_idx):
            x0[j] = th[self.n_model + i]
        X = _rk4_scalar(self.model.f, self.t, self.U, x0, p)
        if X is None:                      # f does not take floats: array path
            self.jacobian = None
            raise _UseBatch()
        n, N = X.shape
        npar = self.n_model
        scale = np.maximum(np.max(np.abs(X), axis=1), 1e-3)
        h_x = 1e-6 * scale
        h_p = 1e-6 * np.maximum(np.abs(th[:npar]), self.typ[:npar])
        S = np.zeros((N, n, len(self.names)))
        for i, j in enumerate(self.x0_idx):
            S[0, j, npar + i] = 1.0
        if npar or self.x0_idx:
            Phi, Gam = _rk4_sensitivities(self.model.f, self.t, self.U, X, p,
                                          self.model_free, h_x, h_p)
            Sk = S[0]
            G = np.zeros((n, len(self.names)))
            for k in range(N - 1):
                G[:, :npar] = Gam[k]
                Sk = Phi[k] @ Sk + G
                S[k + 1] = Sk
        pb = {k: np.array([v]) for k, v in p.items()}
        Y = self.model.outputs_of(X[:, :, None], self.U, pb)[..., 0]        # (r, N)
        if self.model.h is None:
            idx = [self.model.states.index(o) for o in self.model.outputs]
            dY = np.moveaxis(S[:, idx, :], 0, 1)                           # (r, N, P)
        else:
            dY = self._output_sensitivity(X, S, p, th)
        for i, o in enumerate(self.bias_idx):
            Y[o] += th[self.n_model + len(self.x0_names) + i]
            dY[o, :, self.n_model + len(self.x0_names) + i] = 1.0
        return self.Z - Y, -dY

    def _output_sensitivity(self, X, S, p, th):
        """dy/dθ = ∂h/∂x S + ∂h/∂θ by central differences of h, all samples at once."""
        n = X.shape[0]
        npar = self.n_model
        m = 2 * (n + npar)
        scale = np.maximum(np.max(np.abs(X), axis=1), 1e-3)
        h_x = 1e-6 * scale
        h_p = 1e-6 * np.maximum(np.abs(th[:npar]), self.typ[:npar])
        xs = np.repeat(X[:, :, None], m, axis=2)
        for i in range(n):
            xs[i, :, 2 * i] += h_x[i]
            xs[i, :, 2 * i + 1] -= h_x[i]
        pb = {k: np.full(m, v) for k, v in p.items()}
        for j, k in enumerate(self.model_free):
            pb[k][2 * (n + j)] += h_p[j]
            pb[k][2 * (n + j) + 1] -= h_p[j]
        Yp = self.model.outputs_of(xs, self.U, pb)                        # (r, N, m)
        D = Yp[:, :, 0::2] - Yp[:, :, 1::2]
        Hx = D[:, :, :n] / (2 * h_x)
        Hp = D[:, :, n:] / (2 * h_p)
        dY = np.einsum("rkn,knp->rkp", Hx, S)
        dY[:, :, :npar] += Hp
        return dY


def tdoe(t_s, u, z, model, *, start=None, free=None, x0=None, estimate_x0=(), bias=(),
         tol=1e-6, max_iter=50, colored=True, max_lag="auto", on_singular="raise",
         name="", model_name=None, units=None, reference=None, fd_step=1e-5, warn=True,
         sensitivities="linearised"):
    """Time-domain output-error estimation (linear or nonlinear model).

    Parameters
    ----------
    t_s : array_like, shape (N,), s
        Uniform sample times.
    u : array_like, shape (n_inputs, N)
        Inputs in SI units (rad for surfaces), in the model's input order.
    z : array_like, shape (n_outputs, N)
        Measured outputs in SI units, in the model's output order.
    model : LinearModel or NonlinearModel
        The model; its nominal values are the default starting values.
    start : mapping or EstimationResult, optional
        Starting values by name (model parameters, ``x0_<state>``,
        ``bias_<output>``).
    free : list of str, optional
        Model parameters to estimate (default: the model's free ones).
    x0 : array_like, shape (n_states,), optional
        Initial state (SI); default zeros for a linear model, first measured
        outputs for a nonlinear one.
    estimate_x0 : sequence of str
        States whose initial value is estimated (nuisance parameters).
    bias : sequence of str
        Outputs given an estimated constant bias (nuisance parameters).
    tol : float
        Relative cost change for convergence (paper's rule).
    max_iter : int
        Iteration limit.
    colored : bool
        Also compute the coloured-residual correction of the bounds.
    max_lag : "auto", int or None
        Largest residual-autocorrelation lag in the correction (see
        :func:`sidlib.mle.colored_residual_covariance`;
        ``None`` for all lags as in Morelli & Klein).
    on_singular : {"raise", "warn"}
        Singular information matrix handling (see
        :func:`sidlib.estimation.mle.covariance`).
    name : str
        Name of the record (for the result).
    model_name : str, optional
        Name for the result (default ``model.name``).
    units : dict, optional
        Parameter units for the result.
    reference : dict, optional
        Reference values (e.g. ``{"truth": {...}}``) shown by ``summary()``.
    fd_step : float
        Relative finite-difference step.
    warn : bool
        Warn when not converged.
    sensitivities : {"linearised", "batch"}
        Nonlinear models: ``"linearised"`` (default) integrates the nominal
        trajectory alone, with the model function called on Python floats,
        and obtains the output sensitivities from the one-step RK4 maps
        differentiated at all samples at once (one big batched call) and
        chained, ``S_{k+1} = Φ_k S_k + Γ_k``; ``"batch"`` integrates all
        perturbed parameter sets together (central differences).  Both give
        the derivatives of the same RK4 discretisation.  Linear models always
        use the batched exact discretisation.

    Returns
    -------
    sidlib.results.EstimationResult
        ``method="tdoe"``; ``std_errors`` conventional, ``std_errors_corrected``
        for coloured residuals; time-domain ``residuals``/``outputs``/``measured``;
        ``band_hz`` is ``(0, Nyquist)``, every frequency of the record.

    Raises
    ------
    EstimationError
        On inconsistent data and model sizes or unknown names; when the
        model is unstable (an eigenvalue of A with positive real part) at the
        starting values or at the solution, or its simulated response
        diverges — output error cannot identify an unstable system, the
        message points to :func:`sidlib.estimation.fem`.
    IdentifiabilityError
        When the information matrix is singular at the solution.

    Notes
    -----
    Implements the output-error method of Klein & Morelli ch. 6 with the
    modified Newton–Raphson of Eqs. 22–23 and S_vv from Eq. 21.
    """
    t, U, Z = as_record(t_s, u, z, model)
    if free is None:
        free = model.free_names
    prob = _TimeProblem(model, t, U, Z, list(free), x0=x0, estimate_x0=estimate_x0, bias=bias)
    th0 = prob.start(start)

    def refuse_unstable(th, where):
        # output error simulates open loop: an unstable model's response diverges and the
        # fit drifts to a stable, confidently wrong answer (issue 13), so refuse it
        if prob.linear:
            lam = np.linalg.eigvals(prob.pm.matrices(th[:prob.n_model])[0])
            worst = lam[np.argmax(lam.real)] if lam.size else 0.0
            if lam.size and worst.real > 1e-6 * max(1.0, float(np.max(np.abs(lam)))):
                raise EstimationError(
                    f"tdoe: the model is unstable at the {where} (eigenvalue "
                    f"{complex(worst):.3g} 1/s); output error cannot identify an unstable "
                    "system because its simulated response diverges: use method='fem' (the "
                    "filter-error method), or start from stable values if the aircraft is "
                    "stable")
        with np.errstate(all="ignore"):
            y = prob.outputs(th[None])[0]
        zmax = float(np.max(np.abs(Z))) or 1.0
        if not np.all(np.isfinite(y)) or float(np.max(np.abs(y))) > 1e3 * zmax:
            raise EstimationError(
                f"tdoe: the simulated response diverges at the {where} (largest output "
                f"{float(np.max(np.abs(y))):.3g} against {zmax:.3g} measured); output error "
                "cannot fit an unstable system: use method='fem' (the filter-error method)")

    refuse_unstable(th0, "starting values")
    lo, hi = prob.bounds()
    prob.typ = prob.typical(th0)
    jac = None
    if not prob.linear and sensitivities == "linearised":
        try:
            prob.jacobian(th0)
            jac = prob.jacobian
        except _UseBatch:
            jac = None
    elif sensitivities not in ("linearised", "batch"):
        raise EstimationError(f"sensitivities must be 'linearised' or 'batch', got "
                              f"{sensitivities!r}")
    mp = mle.MLProblem(residuals=prob.residuals, jacobian=jac, names=prob.names, lower=lo,
                           upper=hi, typical=prob.typ, fd_step=fd_step)
    fit = mle.minimize_ml(mp, th0, tol=tol, max_iter=max_iter, on_singular=on_singular,
                              warn=warn)
    refuse_unstable(fit.theta, "solution")
    cov_c = None
    if colored and not fit.unidentifiable:
        cov_c = mle.colored_residual_covariance(fit.v, fit.dv, fit.s, fit.cov, max_lag=max_lag)
    Y = Z - fit.v
    return build_result(
        fit, prob.names, method="tdoe", model=model, model_name=model_name, maneuver=name,
        units=units, reference=reference, t=t, Z=Z, Y=Y, output_names=list(model.outputs),
        cov_corrected=cov_c, param_map=prob.pm if prob.linear else None,
        n_model=prob.n_model, band_hz=(0.0, 0.5 / float(t[1] - t[0])))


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
    # numpy broadcast style, constants folded: about 35 array operations
    V, alpha, theta, q = x
    qhat = q * _HC / V
    de = u[0]
    CL = p["CL0"] + p["CLa"] * alpha + p["CLq"] * qhat + p["CLde"] * de
    CD = p["CD0"] + (p["CDa"] + p["CDa2"] * alpha) * alpha
    Cm = p["Cm0"] + p["Cma"] * alpha + p["Cmq"] * qhat + p["Cmde"] * de
    V2 = V * V
    T = p["thrust"] * (1.0 / _LON["mass"])        # thrust per unit mass [m/s²]
    gam = theta - alpha
    Vdot = T * np.cos(alpha) - _QSM * V2 * CD - _G * np.sin(gam)
    adot = q + (_G * np.cos(gam) - T * np.sin(alpha) - _QSM * V2 * CL) / V
    return [Vdot, adot, q, _QSI * V2 * Cm]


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
    >>> from sidlib.estimation import longitudinal_model
    >>> model, trim = longitudinal_model()
    >>> round(trim["alpha"], 4), len(model.free_names)
    (0.0331, 11)
    """
    from scipy.optimize import fsolve

    coef = dict(LONGITUDINAL_TRUTH if coefficients is None else coefficients)
    V = float(airspeed_mps)

    def eqs(z):
        alpha, de, T = z
        p = dict(coef, thrust=T)
        d = _lon_f(np.array([V, alpha, alpha, 0.0]), np.array([de]), p)
        return [d[0], d[1], d[3]]

    alpha, de, T = fsolve(eqs, [0.02, 0.0, 500.0], xtol=1e-13)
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
