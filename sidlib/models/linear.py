"""Parameterised linear state-space models with per-input time delays.

A :class:`LinearModel` is a continuous-time system

.. math::

    \\dot x = A(\\theta) x + B(\\theta) u(t - \\tau), \\qquad
    y = C(\\theta) x + D(\\theta) u(t - \\tau)

whose matrices are built from named parameters :math:`\\theta` by a small
user function, with one (optional) transport delay per input, itself a
parameter.  This is the form of Eqs. 14-15 of the paper.  The rig models of
Sec. V are instances (:mod:`sidlib.models.rigmodels`), and so is any
single-input transfer function (:func:`transfer_function_model`).

Units.  States, outputs and inputs are SI (m/s, rad, rad/s) inside sidlib.
Control derivatives are quoted, as in the paper, *per degree* of surface
deflection: a model declares ``input_units={"eta": "deg"}`` and
:meth:`LinearModel.matrices` then returns ``B`` and ``D`` multiplied by
180/pi, so that they act on inputs in rad.

References
----------
.. [1] Pattinson, Lowenberg and Goman, "Characterizing stability and control
   of subscale aircraft from wind-tunnel dynamic motion", J. Aircraft (the
   paper in ``reference/``), Sec. V and Sec. VI.C.
.. [2] Klein and Morelli, *Aircraft System Identification*, AIAA 2006.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass, replace
from typing import Callable, Mapping, Sequence

import numpy as np

from ..exceptions import ModelError
from .discrete import HOLDS, modal_outputs, simulate_states
from .._cache import BoundedCache, read_only
from .._lazy import isinstance_of, lazy_module

# imported on first use: ``sidlib estimate`` never needs them (issue 12)
pd = lazy_module("pandas")

__all__ = [
    "DELAY_BOUNDS_S",
    "delay_inputs",
    "Parameter",
    "LinearModel",
    "transfer_function_model",
]

_INPUT_SCALE = {"rad": 1.0, "deg": 180.0 / math.pi}

#: Exact Jacobians of declared-affine models whose build is sidlib's own, across model
#: instances: by build, parameter values, free set and input scale (bounded).
_SHARED_JACOBIANS = BoundedCache(64)


def _jacobian_key(build, p, free, scale):
    """Cache key of :data:`_SHARED_JACOBIANS`, or None for a build not to share.

    Only sidlib's own builds (a rig model's equation, bound to its airspeed
    by ``functools.partial``): deterministic functions of the values, so the
    same key gives the same central differences bit for bit; a user's build
    could read state that changes between instances, and is not shared.
    """
    func, args, kw = build, (), ()
    if isinstance(build, functools.partial):
        func, args, kw = build.func, build.args, tuple(sorted(build.keywords.items()))
    if not str(getattr(func, "__module__", "")).startswith("sidlib."):
        return None
    key = (func, args, kw, tuple(p.items()), free, tuple(scale))
    try:
        hash(key)
    except TypeError:
        return None
    return key
#: Default bounds of a delay parameter, s.
DELAY_BOUNDS_S = (0.0, 2.0)


@dataclass(frozen=True)
class Parameter:
    """One named model parameter.

    Parameters
    ----------
    name : str
        Label as in the command-line contract (``"m_w"``, ``"tau_eta"``).
    nominal : float
        Nominal (starting or truth) value, in ``unit``.
    free : bool, default True
        Whether an estimator should adjust it.
    bounds : (float, float), default (-inf, inf)
        Lower and upper bound, in ``unit``.
    unit : str, default ""
        Unit of the value, e.g. ``"1/s"`` or ``"rad/s² per deg"``.
    description : str, default ""
        One line saying what it is.
    """

    name: str
    nominal: float
    free: bool = True
    bounds: tuple = (-math.inf, math.inf)
    unit: str = ""
    description: str = ""

    def __post_init__(self):
        object.__setattr__(self, "nominal", float(self.nominal))
        lo, hi = (float(b) for b in self.bounds)
        if not lo <= hi:
            raise ModelError(f"parameter {self.name}: bounds {self.bounds} "
                             "are not ordered")
        object.__setattr__(self, "bounds", (lo, hi))


def _names(seq, what):
    if isinstance(seq, str):
        seq = [seq]
    out = tuple(str(s) for s in seq)
    if len(set(out)) != len(out):
        raise ModelError(f"{what}: duplicate names in {list(out)}")
    return out


def delay_inputs(t_s, u, delays_s):
    """Shift each input row by its delay: ``u_i(t - tau_i)``.

    Parameters
    ----------
    t_s : ndarray (N,), s
        Uniform sample times.
    u : ndarray (n_inputs, N)
        Inputs.
    delays_s : array_like (n_inputs,), s
        Delay of each input; fractional delays interpolate linearly.

    Returns
    -------
    ndarray (n_inputs, N)
        Delayed inputs; samples before ``t_s[0]`` are held at the first value
        (the rig is trimmed before the maneuver). ``u`` itself when no delay
        is set.
    """
    tau = np.asarray(delays_s, dtype=float)
    if not np.any(tau):
        return u
    ud = np.array(u, dtype=float, copy=True)
    for i, d in enumerate(tau):
        if d:
            ud[i] = np.interp(t_s - d, t_s, u[i])
    return ud


class LinearModel:
    """Continuous state-space model with named parameters and delays.

    Parameters
    ----------
    name : str
        Model name (``"pitch"``).
    states, inputs, outputs : list of str
        Names; outputs are named like maneuver columns where possible
        (``"theta"``, ``"q"``).
    params : list of Parameter
        All parameters, including delay parameters.
    build : callable
        ``build(p) -> (A, B, C, D)`` with ``p`` a dict name -> value; matrices
        in *model units*, i.e. ``B`` and ``D`` act on inputs in
        ``input_units``.  Must be a pure function of ``p`` (a module-level
        function or :func:`functools.partial` keeps the model picklable).
    delays : dict, optional
        Input name -> name of its delay parameter [s], e.g.
        ``{"eta": "tau_eta"}``.  Inputs not listed have no delay.
    input_units : dict, optional
        Input name -> ``"deg"`` or ``"rad"`` (default ``"rad"``): the unit
        that ``build``'s ``B`` and ``D`` columns are per.
    state_units, output_units : dict, optional
        Name -> unit string, for labels (default SI guesses are not made).
    description : str, optional
        One paragraph.
    affine : bool or None, optional
        Whether the matrices are affine in the parameters (then the
        Jacobians are constant and cached).  ``None`` detects it on the first
        call to :meth:`jacobians`.

    Raises
    ------
    ModelError
        For duplicate or unknown names, bad units, or matrices of the wrong
        shape.

    See Also
    --------
    transfer_function_model, pitch_model

    Notes
    -----
    Implements the system of Eqs. 14-15 of the paper: each input ``u_i`` is
    delayed by its own ``tau_i``, a factor ``exp(-j w tau_i)`` in the
    frequency domain.

    Examples
    --------
    A first-order lag with gain per degree and a delay, defined compactly:

    >>> import numpy as np
    >>> import sidlib as sid
    >>> def build(p):
    ...     return ([[p["a"]]], [[p["b"]]], [[1.0]], [[0.0]])
    >>> m = sid.models.LinearModel(
    ...     "lag", ["p"], ["xi"], ["p"],
    ...     [sid.models.Parameter("a", -2.0, unit="1/s"),
    ...      sid.models.Parameter("b", 1.0, unit="rad/s² per deg"),
    ...      sid.models.Parameter("tau", 0.1, unit="s")],
    ...     build, delays={"xi": "tau"}, input_units={"xi": "deg"})
    >>> A, B, C, D = m.matrices()
    >>> round(float(B[0, 0]), 4)    # per rad
    57.2958
    >>> round(float(m.modes()["time_constant_s"].iloc[0]), 3)
    0.5
    """

    def __init__(self, name: str, states: Sequence[str], inputs: Sequence[str],
                 outputs: Sequence[str], params: Sequence[Parameter],
                 build: Callable, *, delays: Mapping[str, str] | None = None,
                 input_units: Mapping[str, str] | None = None,
                 state_units: Mapping[str, str] | None = None,
                 output_units: Mapping[str, str] | None = None,
                 description: str = "", affine: bool | None = None):
        self.name = str(name)
        self.states = _names(states, "states")
        self.inputs = _names(inputs, "inputs")
        self.outputs = _names(outputs, "outputs")
        params = tuple(params)
        for p in params:
            if not isinstance(p, Parameter):
                raise ModelError(f"model {name}: params must be Parameter "
                                 f"objects, got {p!r}")
        self.params = params
        _names([p.name for p in params], "params")
        self._index = {p.name: i for i, p in enumerate(params)}
        self.build = build
        self.description = description
        delays = dict(delays or {})
        for inp, par in delays.items():
            if inp not in self.inputs:
                raise ModelError(f"model {name}: delay for unknown input {inp!r}")
            if par not in self._index:
                raise ModelError(f"model {name}: delay parameter {par!r} is "
                                 "not among the params")
        self.delays = delays
        input_units = {k: "rad" for k in self.inputs} | dict(input_units or {})
        for inp, unit in input_units.items():
            if inp not in self.inputs:
                raise ModelError(f"model {name}: input_units for unknown "
                                 f"input {inp!r}")
            if unit not in _INPUT_SCALE:
                raise ModelError(f"model {name}: input unit {unit!r} of "
                                 f"{inp} is not 'deg' or 'rad'")
        self.input_units = input_units
        self.state_units = dict(state_units or {})
        self.output_units = dict(output_units or {})
        self._scale = np.array([_INPUT_SCALE[input_units[k]] for k in self.inputs])
        self._nominal = {p.name: p.nominal for p in params}
        self._free = tuple(p.name for p in params if p.free)
        self._affine = affine
        # declared by the caller (not detected): a structural fact the estimators may use
        self._declared_affine = affine is True
        self._jac_cache = None
        #: exact Jacobians of an affine build by free set, shared by the copies
        self._jac_shared = {}
        # validate shapes once, at the nominal values
        self.matrices()

    # ------------------------------------------------------------------
    # descriptive properties
    @property
    def param_names(self) -> list:
        """Names of all parameters, in definition order."""
        return [p.name for p in self.params]

    @property
    def free_names(self) -> list:
        """Names of the free parameters, in definition order."""
        return list(self._free)

    @property
    def nominal(self) -> pd.Series:
        """Nominal values of all parameters (Series indexed by name)."""
        return pd.Series(self._nominal, name="nominal", dtype=float)

    @property
    def bounds(self) -> dict:
        """Parameter name -> (lower, upper) bound."""
        return {p.name: p.bounds for p in self.params}

    @property
    def units(self) -> dict:
        """Parameter name -> unit string."""
        return {p.name: p.unit for p in self.params}

    @property
    def n_states(self) -> int:
        """Number of states."""
        return len(self.states)

    @property
    def n_inputs(self) -> int:
        """Number of inputs."""
        return len(self.inputs)

    @property
    def n_outputs(self) -> int:
        """Number of outputs."""
        return len(self.outputs)

    @property
    def n_free(self) -> int:
        """Number of free parameters."""
        return len(self._free)

    def parameter(self, name: str) -> Parameter:
        """Return the :class:`Parameter` called ``name``."""
        try:
            return self.params[self._index[name]]
        except KeyError:
            raise ModelError(f"model {self.name}: no parameter {name!r}; "
                             f"has {self.param_names}") from None

    def parameter_table(self) -> pd.DataFrame:
        """Parameters as a table: nominal, free, lower, upper, unit, description."""
        rows = {p.name: {"nominal": p.nominal, "free": p.free,
                         "lower": p.bounds[0], "upper": p.bounds[1],
                         "unit": p.unit, "description": p.description}
                for p in self.params}
        return pd.DataFrame.from_dict(rows, orient="index")

    def __repr__(self):
        free = ", ".join(self._free)
        return (f"LinearModel({self.name!r}, states={list(self.states)}, "
                f"inputs={list(self.inputs)}, outputs={list(self.outputs)}, "
                f"free=[{free}])")

    # ------------------------------------------------------------------
    # parameter values
    def values(self, theta=None) -> dict:
        """Full parameter dict: nominal values overridden by ``theta``.

        Parameters
        ----------
        theta : mapping, pandas.Series, array_like or None
            A mapping/Series of (some) parameter values, by name; or a
            sequence of length :attr:`n_free` in :attr:`free_names` order.

        Returns
        -------
        dict
            Name -> float, every parameter.

        Raises
        ------
        ModelError
            For unknown names or a vector of the wrong length.
        """
        p = dict(self._nominal)
        if theta is None:
            return p
        # a vector first: isinstance against typing.Mapping (an ABC check through typing)
        # costs more than the rest of this for the estimators' ndarray of free values
        if type(theta) is not np.ndarray and (isinstance(theta, Mapping)
                                              or isinstance_of(theta, pd, "Series")):
            items = theta.items()
            unknown = [k for k in (theta.keys() if isinstance(theta, Mapping)
                                   else theta.index) if k not in p]
            if unknown:
                raise ModelError(f"model {self.name}: unknown parameter(s) "
                                 f"{unknown}; has {self.param_names}")
            for k, v in items:
                p[k] = float(v)
            return p
        vec = np.asarray(theta, dtype=float).ravel()
        if vec.size != len(self._free):
            raise ModelError(f"model {self.name}: parameter vector has "
                             f"{vec.size} values, expected {len(self._free)} "
                             f"({list(self._free)})")
        for k, v in zip(self._free, vec):
            p[k] = float(v)
        return p

    def free_values(self, theta=None) -> np.ndarray:
        """Values of the free parameters as a vector, in :attr:`free_names` order."""
        p = self.values(theta)
        return np.array([p[k] for k in self._free], dtype=float)

    def _replace(self, params):
        new = LinearModel(self.name, self.states, self.inputs, self.outputs,
                          params, self.build, delays=self.delays,
                          input_units=self.input_units,
                          state_units=self.state_units,
                          output_units=self.output_units,
                          description=self.description, affine=self._affine)
        new._declared_affine = self._declared_affine
        if self._affine:
            # constant Jacobians: every copy (new values, bounds, free set) shares them
            new._jac_shared = self._jac_shared
        return new

    def with_values(self, values: Mapping | None = None, **kw) -> "LinearModel":
        """Return a copy with new nominal values (by name).

        Examples
        --------
        >>> import sidlib as sid
        >>> sid.models.pitch_model(30.0).with_values(m_q=-4.0).nominal["m_q"]
        np.float64(-4.0)
        """
        p = self.values({**(dict(values) if values is not None else {}), **kw})
        return self._replace([replace(q, nominal=p[q.name]) for q in self.params])

    def with_free(self, names, *, only: bool = False) -> "LinearModel":
        """Return a copy with ``names`` free (and all others fixed if ``only``)."""
        names = set(_names(names, "names"))
        for n in names:
            self.parameter(n)
        return self._replace([replace(q, free=(q.name in names) or
                                      (q.free and not only))
                              for q in self.params])

    def with_fixed(self, names) -> "LinearModel":
        """Return a copy with ``names`` fixed at their nominal values."""
        names = set(_names(names, "names"))
        for n in names:
            self.parameter(n)
        return self._replace([replace(q, free=q.free and q.name not in names)
                              for q in self.params])

    def with_bounds(self, **bounds) -> "LinearModel":
        """Return a copy with new bounds, ``name=(lower, upper)``."""
        for n in bounds:
            self.parameter(n)
        return self._replace([replace(q, bounds=bounds.get(q.name, q.bounds))
                              for q in self.params])

    # ------------------------------------------------------------------
    # matrices
    def _build(self, p):
        A, B, C, D = (np.asarray(M, dtype=float) for M in self.build(p))
        n, m, r = len(self.states), len(self.inputs), len(self.outputs)
        if A.shape != (n, n) or B.shape != (n, m) or C.shape != (r, n) \
                or D.shape != (r, m):
            raise ModelError(
                f"model {self.name}: build returned shapes A{A.shape} "
                f"B{B.shape} C{C.shape} D{D.shape}, expected A{(n, n)} "
                f"B{(n, m)} C{(r, n)} D{(r, m)}")
        return A, B * self._scale, C, D * self._scale

    def matrices(self, theta=None):
        """State-space matrices acting on SI (rad) inputs.

        Parameters
        ----------
        theta : mapping, pandas.Series, array_like or None
            Parameter values overriding the nominal ones (see :meth:`values`).

        Returns
        -------
        A : ndarray, shape (n_states, n_states)
        B : ndarray, shape (n_states, n_inputs)
            Per rad of input (per-degree derivatives times 180/pi).
        C : ndarray, shape (n_outputs, n_states)
        D : ndarray, shape (n_outputs, n_inputs)
            Per rad of input.
        """
        return self._build(self.values(theta))

    def delays_s(self, theta=None) -> np.ndarray:
        """Input delays [s], shape (n_inputs,), 0 where an input has none."""
        p = self.values(theta)
        return np.array([p[self.delays[k]] if k in self.delays else 0.0
                         for k in self.inputs])

    def delay_jacobian(self) -> np.ndarray:
        """d tau / d theta_free, shape (n_free, n_inputs): 1 where a free
        parameter is an input's delay, else 0."""
        J = np.zeros((len(self._free), len(self.inputs)))
        for j, k in enumerate(self._free):
            for i, inp in enumerate(self.inputs):
                if self.delays.get(inp) == k:
                    J[j, i] = 1.0
        return J

    def _fd_jacobians(self, p, exact_affine=False):
        base = self._build(p)
        out = [np.zeros((len(self._free),) + M.shape) for M in base]
        for j, k in enumerate(self._free):
            # a large power-of-two step is exact for affine builds
            h = (2.0 ** math.ceil(math.log2(max(1.0, abs(p[k])))) if exact_affine
                 else 1e-6 * max(1.0, abs(p[k])))
            pp, pm = dict(p), dict(p)
            pp[k] += h
            pm[k] -= h
            for M, Mp, Mm in zip(out, self._build(pp), self._build(pm)):
                M[j] = (Mp - Mm) / (2 * h)
        return out

    def jacobians(self, theta=None):
        """Partial derivatives of the matrices by the free parameters.

        Central differences of ``build`` (exact up to rounding for models
        affine in the parameters, such as all the rig models, whose
        Jacobians are then computed once and cached).

        Parameters
        ----------
        theta : mapping, pandas.Series, array_like or None
            Point of evaluation (see :meth:`values`).

        Returns
        -------
        dA : ndarray, shape (n_free, n_states, n_states)
        dB : ndarray, shape (n_free, n_states, n_inputs)
            Per rad of input.
        dC : ndarray, shape (n_free, n_outputs, n_states)
        dD : ndarray, shape (n_free, n_outputs, n_inputs)

        Notes
        -----
        Delay parameters normally do not enter the matrices (their slices are
        zero); see :meth:`delay_jacobian`.  Treat the returned arrays as
        read-only: for affine models they are shared between calls.

        Examples
        --------
        >>> import sidlib as sid
        >>> m = sid.models.pitch_model(30.0)
        >>> dA, dB, dC, dD = m.jacobians()
        >>> dA[m.free_names.index("m_w")].tolist()
        [[0.0, 0.0], [1.0, 0.0]]
        """
        if self._jac_cache is not None:
            return self._jac_cache
        if self._affine and self._free in self._jac_shared:
            self._jac_cache = self._jac_shared[self._free]
            return self._jac_cache
        p = self.values(theta)
        if self._affine is None:
            jac = self._fd_jacobians(p)
            p2 = {k: v + 0.37 * (1.0 + abs(v)) for k, v in p.items()}
            try:
                jac2 = self._fd_jacobians(p2)
                self._affine = all(
                    np.allclose(a, b, rtol=1e-6, atol=1e-8 * (1 + np.abs(a).max()))
                    for a, b in zip(jac, jac2))
            except (ArithmeticError, ValueError, ModelError):
                self._affine = False
            if not self._affine:
                return tuple(jac)
        elif not self._affine:
            return tuple(self._fd_jacobians(p))
        # affine (declared, detected now or on the model this one was copied from):
        # the exact differences, shared by the copies (and, for sidlib's own declared
        # builds, by other instances at the same values: each estimate makes a new model)
        key = (_jacobian_key(self.build, p, self._free, self._scale)
               if self._declared_affine else None)
        def build():
            return tuple(self._fd_jacobians(p, exact_affine=True))
        jac = read_only(build()) if key is None else _SHARED_JACOBIANS.get(key, build)
        self._jac_cache = self._jac_shared[self._free] = jac
        return self._jac_cache

    def _transfer_polynomials(self):
        """Denominator and numerator of a transfer-function model, affine in the free vector.

        For a model made by :func:`transfer_function_model` (also through a
        model file, whose build wraps it) the coefficients of ``d(s) = s^n +
        a_{n-1} s^{n-1} + ... + a_0`` and of the numerator ``n(s)`` (per rad
        of input) are the parameters themselves, so ``d = base[0] + S[0] θ``
        and ``n = base[1] + S[1] θ`` exactly: no eigenvalues, no
        characteristic polynomial of the canonical form.

        Returns
        -------
        base : ndarray (2, n + 1)
            ``d`` and ``n`` (highest power first) with every free parameter
            zero (fixed parameters at their nominal values).
        S : ndarray (2, n + 1, n_free)
            Their constant derivatives by the free parameters.
        None
            When the model is not in transfer-function form.
        """
        build = self.build
        while not isinstance(build, _TFBuild):
            build = getattr(build, "build", None)      # modelfile's _Defined wraps it
            if build is None:
                return None
        n = len(build.den)
        p = self.values()
        free = {k: j for j, k in enumerate(self._free)}
        base = np.zeros((2, n + 1))
        S = np.zeros((2, n + 1, len(self._free)))
        base[0, 0] = 1.0
        scale = float(self._scale[0])
        for row, coefs, first, factor in ((0, build.den, 1, 1.0),
                                          (1, build.num, n + 1 - len(build.num), scale)):
            for i, c in enumerate(coefs, start=first):
                if isinstance(c, str) and c in free:
                    S[row, i, free[c]] += factor
                else:
                    base[row, i] += factor * build._val(c, p)
        return base, S

    def ss(self, theta=None):
        """The delay-free system as a :class:`control.StateSpace` (SI inputs)."""
        import control  # lazy: python-control takes ~0.5 s to import

        A, B, C, D = self.matrices(theta)
        return control.ss(A, B, C, D, states=list(self.states),
                          inputs=list(self.inputs), outputs=list(self.outputs),
                          name=self.name)

    # ------------------------------------------------------------------
    # responses
    def frequency_response(self, omega_rad_s, theta=None) -> np.ndarray:
        """Frequency response including the input delays.

        Parameters
        ----------
        omega_rad_s : array_like, shape (n_freq,)
            Angular frequencies [rad/s].
        theta : mapping, pandas.Series, array_like or None
            Parameter values (see :meth:`values`).

        Returns
        -------
        H : complex ndarray, shape (n_outputs, n_inputs, n_freq)
            ``C (jw I - A)^-1 B + D`` times ``exp(-j w tau_i)`` per input
            column; output units per rad of input.

        Notes
        -----
        Eqs. 14-15 of the paper.  The rational part equals
        :meth:`control.StateSpace.frequency_response` of :meth:`ss`; it is
        evaluated here by a batched linear solve for speed.

        Examples
        --------
        >>> import numpy as np, sidlib as sid
        >>> m = sid.models.roll_model()
        >>> H = m.frequency_response([1.0])             # with tau_xi
        >>> H0 = m.with_values(tau_xi=0.0).frequency_response([1.0])
        >>> round(float(np.angle(H[1, 0, 0] / H0[1, 0, 0])), 4)    # -w tau [rad]
        -0.2009
        """
        w = np.atleast_1d(np.asarray(omega_rad_s, dtype=float))
        A, B, C, D = self.matrices(theta)
        tau = self.delays_s(theta)
        n = A.shape[0]
        M = 1j * w[:, None, None] * np.eye(n) - A          # (F, n, n)
        X = np.linalg.solve(M, np.broadcast_to(B, (w.size,) + B.shape))
        H = np.einsum("rn,fnm->rmf", C, X) + D[:, :, None]
        if np.any(tau):
            H = H * np.exp(-1j * np.outer(tau, w))[None, :, :]
        return H


    def simulate(self, t_s, u, theta=None, x0=None, *, method: str = "foh",
                 return_states: bool = False):
        """Simulate the response to sampled inputs, delays included.

        Parameters
        ----------
        t_s : array_like, shape (N,)
            Sample times [s], increasing (uniform for the fast path).
        u : array_like, shape (n_inputs, N) or (N,) for one input
            Inputs in SI units (rad for surface deflections), *before* the
            delay.
        theta : mapping, pandas.Series, array_like or None
            Parameter values (see :meth:`values`).
        x0 : array_like, shape (n_states,), optional
            Initial state, SI (default zeros).
        method : {"foh", "zoh"}, default "foh"
            Inputs interpolated linearly between samples (exact first-order
            hold, the assumption of :func:`control.forced_response`) or held.
        return_states : bool, default False
            Also return the states.

        Returns
        -------
        y : ndarray, shape (n_outputs, N)
            Outputs, SI.
        x : ndarray, shape (n_states, N)
            Only if ``return_states``.

        Notes
        -----
        Each input is shifted by its delay ``tau_i`` using linear
        interpolation (fractional delays are exact for piecewise-linear
        inputs); samples before ``t_s[0]`` are held at the first value.  The
        system is then discretised exactly and propagated by
        :func:`sidlib.models.simulate_states` (interval by interval for
        non-uniform time).  The result equals
        :func:`control.forced_response` of :meth:`ss` on the shifted inputs.

        Examples
        --------
        Steady pitch attitude for a 2 deg elevator step (Eq. 2):

        >>> import numpy as np, sidlib as sid
        >>> m = sid.models.pitch_model(30.0)
        >>> t = np.arange(0, 10, 0.01)
        >>> y = m.simulate(t, np.full(t.size, np.deg2rad(2.0)))
        >>> round(float(np.rad2deg(y[0, -1])), 2)       # theta [deg]
        -4.56
        """
        t = np.asarray(t_s, dtype=float).ravel()
        U = np.asarray(u, dtype=float)
        if U.ndim == 1:
            U = U[None, :]
        if U.shape != (len(self.inputs), t.size):
            raise ModelError(f"model {self.name}: u has shape {U.shape}, "
                             f"expected {(len(self.inputs), t.size)}")
        if method not in HOLDS:
            raise ModelError(f"method must be 'foh' or 'zoh', got {method!r}")
        A, B, C, D = self.matrices(theta)
        Ud = delay_inputs(t, U, self.delays_s(theta))
        if t.size > 1 and np.any(np.diff(t) <= 0):
            raise ModelError(f"model {self.name}: t_s must increase")
        X = simulate_states(A, B, t, Ud, x0, method=method)
        Y = C @ X + D @ Ud
        return (Y, X) if return_states else Y

    def _modal_response(self, t_s, u, theta=None):
        """:meth:`simulate` from rest with first-order hold, by :func:`modal_outputs` if it can.

        The time response of a frequency-domain fit (issue 12): on a
        uniform grid with a diagonalisable ``A`` the outputs in ``A``'s own
        modal form, the same as :meth:`simulate` to rounding (~1e-12
        relative); else :meth:`simulate` itself.

        Parameters
        ----------
        t_s : ndarray (N,), s
            Increasing sample times.
        u : ndarray (n_inputs, N)
            Inputs, SI, before the delays.
        theta : mapping, pandas.Series, array_like or None
            Parameter values (see :meth:`values`).

        Returns
        -------
        ndarray (n_outputs, N)
            Outputs, SI.
        """
        t = np.asarray(t_s, dtype=float).ravel()
        U = np.asarray(u, dtype=float)
        if U.ndim == 2 and U.shape == (len(self.inputs), t.size) and np.all(np.diff(t) > 0):
            A, B, C, D = self.matrices(theta)
            Y = modal_outputs(A, B, C, D, t, delay_inputs(t, U, self.delays_s(theta)))
            if Y is not None:
                return Y
        return self.simulate(t, u, theta)

    def step_response(self, t_s, input=None, theta=None, *, amplitude=1.0):
        """Response to a step on one input at ``t_s[0]``, delay included.

        Parameters
        ----------
        t_s : array_like, shape (N,)
            Uniform sample times [s].
        input : str, optional
            Input stepped (default the first).
        theta : mapping, pandas.Series, array_like or None
            Parameter values (see :meth:`values`).
        amplitude : float, default 1.0
            Step size in SI units (rad for a surface).

        Returns
        -------
        ndarray, shape (n_outputs, N)
            Outputs, SI; the input is zero before ``t_s[0]``, so a delayed
            step arrives at ``t_s[0] + tau``.
        """
        i = 0 if input is None else self.inputs.index(input)
        t = np.asarray(t_s, dtype=float)
        U = np.zeros((len(self.inputs), t.size))
        U[i] = amplitude
        # Inputs before t0 are held at their first value, so a step at t0
        # with a delay would start at once: prepend a zero sample.
        if np.any(self.delays_s(theta)):
            dt = t[1] - t[0]
            tt = np.concatenate([[t[0] - dt], t])
            UU = np.concatenate([np.zeros((U.shape[0], 1)), U], axis=1)
            UU[i, 1] = amplitude
            return self.simulate(tt, UU, theta)[:, 1:]
        return self.simulate(t, U, theta)

    def modes(self, theta=None) -> pd.DataFrame:
        """Eigenvalues with natural frequency, damping, time constant, period.

        Returns
        -------
        pandas.DataFrame
            One row per real eigenvalue and per complex-conjugate pair (the
            one with positive imaginary part), columns ``eigenvalue``
            (complex, 1/s), ``wn_rad_s`` (|lambda|), ``zeta``
            (-Re lambda / |lambda|), ``time_constant_s`` (-1/lambda for a
            real eigenvalue, NaN for a pair), ``period_s`` (damped period
            2 pi / Im lambda for a pair, NaN for a real one), ``kind``
            (``"oscillatory"`` or ``"real"``).  Ordered by ``wn_rad_s``.

        Notes
        -----
        The same quantities as :func:`control.damp` (which prints).

        Examples
        --------
        >>> import sidlib as sid
        >>> sp = sid.models.pitch_model(30.0).modes().loc["short_period"]
        >>> round(float(sp["wn_rad_s"]), 3), round(float(sp["zeta"]), 3)
        (7.209, 0.263)
        """
        A = self.matrices(theta)[0]
        lam = np.linalg.eigvals(A)
        rows = []
        tol = 1e-9 * max(1.0, np.abs(lam).max(initial=0.0))
        for ev in sorted(lam, key=lambda z: (abs(z), -z.imag)):
            if ev.imag < -tol:
                continue
            wn = abs(ev)
            real = abs(ev.imag) <= tol
            if real:
                ev = complex(ev.real, 0.0)
            rows.append({
                "eigenvalue": ev,
                "wn_rad_s": wn,
                "zeta": -ev.real / wn if wn > 0 else np.nan,
                "time_constant_s": (-1.0 / ev.real if ev.real != 0 else np.inf)
                if real else np.nan,
                "period_s": np.nan if real else 2 * np.pi / ev.imag,
                "kind": "real" if real else "oscillatory",
            })
        df = pd.DataFrame(rows)
        df.index = _mode_names(self.name, df)
        return df


def _mode_names(model_name, df):
    names = {"pitch": "short_period", "heave_pitch": "short_period",
             "yaw": "dutch_roll", "roll": "roll_subsidence"}
    label = names.get(model_name)
    out, used = [], set()
    for i, row in df.iterrows():
        if label and label not in used and (
                (row["kind"] == "oscillatory" and label != "roll_subsidence")
                or (row["kind"] == "real" and label == "roll_subsidence"
                    and row["wn_rad_s"] > 0)):
            out.append(label)
            used.add(label)
        elif row["kind"] == "real" and row["wn_rad_s"] == 0:
            out.append(f"integrator_{i}")
        else:
            out.append(f"mode_{i}")
    return out


# ----------------------------------------------------------------------
# transfer-function models
class _TFBuild:
    """Picklable build function of a controllable-canonical-form model."""

    def __init__(self, num, den):
        self.num, self.den = tuple(num), tuple(den)

    @staticmethod
    def _val(c, p):
        return p[c] if isinstance(c, str) else float(c)

    def __call__(self, p):
        n = len(self.den)
        a = [self._val(c, p) for c in self.den][::-1]         # a0 .. a_{n-1}
        b = [self._val(c, p) for c in self.num][::-1]         # b0 .. b_k
        bn = b[n] if len(b) > n else 0.0
        b = (b + [0.0] * (n + 1))[:n]
        A = np.zeros((n, n))
        A[:-1, 1:] = np.eye(n - 1)
        A[-1, :] = -np.asarray(a)
        B = np.zeros((n, 1))
        B[-1, 0] = 1.0
        C = (np.asarray(b) - bn * np.asarray(a))[None, :]
        D = np.array([[bn]])
        return A, B, C, D


def transfer_function_model(name: str, num: Sequence, den: Sequence, *,
                            input: str = "u", output: str = "y",
                            delay: str | None = None,
                            nominal: Mapping[str, float] | None = None,
                            units: Mapping[str, str] | None = None,
                            bounds: Mapping[str, tuple] | None = None,
                            input_unit: str = "rad") -> LinearModel:
    """Single-input single-output transfer-function model with delay.

    ``y/u = (b_k s^k + ... + b_0) / (s^n + a_{n-1} s^{n-1} + ... + a_0)
    * exp(-s tau)``, realised in controllable canonical form.

    Parameters
    ----------
    name : str
        Model name.
    num : sequence of str or float
        Numerator coefficients, highest power first (length <= n + 1);
        strings are parameter names, numbers fixed constants.
    den : sequence of str or float
        Denominator coefficients *below the leading 1*, highest power first
        (length n >= 1).
    input, output : str
        Input and output names (``"eta"``, ``"q"``).
    delay : str, optional
        Name of the delay parameter [s].
    nominal : dict, optional
        Parameter name -> nominal value (default 0; delay default 0).
    units, bounds : dict, optional
        Parameter name -> unit string / (lower, upper).
    input_unit : {"rad", "deg"}, default "rad"
        Unit the numerator coefficients are per.

    Returns
    -------
    LinearModel
        States ``x1 .. xn``; parameters in the order num, den, delay.

    Raises
    ------
    ModelError
        For an empty denominator or too long a numerator.

    Examples
    --------
    The pitch-rate response of Eq. 2 as a transfer function:

    >>> import numpy as np, sidlib as sid
    >>> m = sid.models.transfer_function_model(
    ...     "q_eta", ["b1", "b0"], ["a1", "a0"], input="eta", output="q",
    ...     delay="tau", nominal={"b1": 1.0, "b0": 2.0, "a1": 3.0, "a0": 50.0})
    >>> H = m.frequency_response([0.0])
    >>> round(float(H[0, 0, 0].real), 4)
    0.04
    """
    num, den = list(num), list(den)
    if len(den) < 1:
        raise ModelError(f"model {name}: den needs at least one coefficient")
    if len(num) < 1 or len(num) > len(den) + 1:
        raise ModelError(f"model {name}: num has {len(num)} coefficients; "
                         f"at most {len(den) + 1} for a proper model")
    nominal = dict(nominal or {})
    units = dict(units or {})
    bounds = dict(bounds or {})
    names = [c for c in num + den if isinstance(c, str)]
    if delay is not None:
        names.append(delay)
        bounds.setdefault(delay, DELAY_BOUNDS_S)
        units.setdefault(delay, "s")
    unknown = set(nominal) - set(names)
    if unknown:
        raise ModelError(f"model {name}: nominal for unknown parameter(s) "
                         f"{sorted(unknown)}")
    params = [Parameter(k, nominal.get(k, 0.0), unit=units.get(k, ""),
                        bounds=bounds.get(k, (-math.inf, math.inf)))
              for k in dict.fromkeys(names)]
    n = len(den)
    return LinearModel(
        name, [f"x{i + 1}" for i in range(n)], [input], [output], params,
        _TFBuild(num, den), delays={input: delay} if delay else None,
        input_units={input: input_unit},
        description="Transfer-function model in controllable canonical form.",
        affine=True)
