"""Servo actuator model and its limits (Eq. 13).

The Hawk model's surfaces were driven by small servos characterised, on the
bench, by the second-order transfer function of Eq. 13 of the paper,

.. math::

    \\frac{y(s)}{\\delta(s)} = \\frac{482.657}{s^2 + 29.432 s + 482.657}
    = \\frac{\\omega_n^2}{s^2 + 2\\zeta\\omega_n s + \\omega_n^2},

with position and rate limits, and simple gains for the linkages (Sec. VI.C).
Since the surfaces were not measured, the deflections used in estimation were
inferred from the logged commands through this model
(:func:`surface_deflection`).

This module provides the model (:class:`Servo`, :data:`PAPER_SERVO`) and its
simulation (linear, or nonlinear when the limits bind); its identification
from bench tests is :mod:`sidlib.bench`.

Commands and deflections are in rad (SI, as everywhere inside sidlib); the
limits in deg and deg/s, as the maneuver sidecar gives them
(``rate_limit_dps``, ``position_limit_deg``).

References
----------
Pattinson, Lowenberg and Goman, "Characterizing stability and control of
subscale aircraft from wind-tunnel dynamic motion", Eq. 13 and Sec. VI.C.
"""

from __future__ import annotations

import math
import pathlib
from dataclasses import dataclass
from typing import Mapping

import numpy as np

from . import hawk
from .exceptions import ManeuverError, ModelError
from .io import SURFACE_COLUMNS
from .models import discretise, propagate, simulate_states
from .results import read_json_file
from ._cache import BoundedCache
from ._grid import SAMPLING_ATOL, SAMPLING_RTOL, first_off_step
from ._lazy import lazy_module

# imported on first use: ``sidlib estimate`` never needs them (issue 12)
pd = lazy_module("pandas")

__all__ = [
    "Servo",
    "PAPER_SERVO",
    "surface_deflection",
    "deflection_arrays",
]



@dataclass(frozen=True)
class Servo:
    """Second-order servo with linkage gain and rate and position limits.

    Parameters
    ----------
    wn_rad_s : float
        Natural frequency [rad/s].  Required: a servo's dynamics are the
        user's to give (from its bench fit, :func:`sidlib.bench.fit_servo`,
        or its data sheet); the paper's are :data:`PAPER_SERVO`.
    zeta : float
        Damping ratio [-].  Required, as ``wn_rad_s``.
    gain : float, default 1.0
        Linkage gain: surface deflection per servo deflection [-].
    rate_limit_dps : float or None, default None
        Rate limit of the deflection [deg/s]; None for none.
    position_limit_deg : float or None, default None
        Position limit of the deflection, symmetric [deg]; None for none.

    Notes
    -----
    Eq. 13 of the paper in ``(wn, zeta)`` form,
    ``delta/cmd = gain wn² / (s² + 2 zeta wn s + wn²)``.  The limits act on
    the surface deflection (the output, after the linkage gain); with a
    linear linkage this is the same as servo limits scaled by ``gain``.

    No parameter defaults to the paper's servo: the Hawk's ``wn`` and
    ``zeta`` enter only when asked for, as :data:`PAPER_SERVO` (with limits:
    ``dataclasses.replace(PAPER_SERVO, rate_limit_dps=...)``).

    Examples
    --------
    >>> import sidlib as sid
    >>> s = sid.actuator.PAPER_SERVO
    >>> round(s.wn_rad_s, 3), round(s.zeta, 4)
    (21.969, 0.6698)
    >>> [round(float(c), 3) for c in s.transfer_function().den[0][0]]
    [1.0, 29.432, 482.657]
    >>> sid.actuator.Servo(30.0, 0.7, rate_limit_dps=250.0).limited
    True
    """

    wn_rad_s: float
    zeta: float
    gain: float = 1.0
    rate_limit_dps: float | None = None
    position_limit_deg: float | None = None

    def __post_init__(self):
        for k in ("wn_rad_s", "zeta", "gain"):
            object.__setattr__(self, k, float(getattr(self, k)))
        if not (self.wn_rad_s > 0 and self.zeta > 0 and math.isfinite(self.gain)):
            raise ModelError(f"servo needs wn_rad_s > 0, zeta > 0 and a finite "
                             f"gain; got {self.wn_rad_s}, {self.zeta}, {self.gain}")
        for k in ("rate_limit_dps", "position_limit_deg"):
            v = getattr(self, k)
            if v is not None:
                v = float(v)
                if not v > 0:
                    raise ModelError(f"servo {k} must be positive or None, got {v}")
                object.__setattr__(self, k, v)

    # -- representations ------------------------------------------------
    @property
    def coefficients(self) -> tuple:
        """``(wn², 2 zeta wn)`` [rad²/s², rad/s]: Eq. 13's 482.657 and 29.432."""
        return self.wn_rad_s ** 2, 2.0 * self.zeta * self.wn_rad_s

    @property
    def limited(self) -> bool:
        """Whether a rate or position limit is set."""
        return self.rate_limit_dps is not None or self.position_limit_deg is not None

    def transfer_function(self):
        """The linear model as a :class:`control.TransferFunction` (no limits)."""
        import control  # lazy: python-control takes ~0.5 s to import

        w2, a1 = self.coefficients
        return control.tf([self.gain * w2], [1.0, a1, w2])

    def frequency_response(self, f_hz) -> np.ndarray:
        """Complex frequency response of the linear model at ``f_hz`` [Hz]."""
        s = 2j * np.pi * np.asarray(f_hz, dtype=float)
        w2, a1 = self.coefficients
        return self.gain * w2 / (s ** 2 + a1 * s + w2)

    @classmethod
    def from_metadata(cls, meta: Mapping) -> "Servo":
        """Servo from a sidecar ``actuator`` entry.

        Parameters
        ----------
        meta : mapping
            Keys ``wn`` [rad/s], ``zeta``, and optionally ``gain``,
            ``rate_limit_dps`` [deg/s], ``position_limit_deg`` [deg] (null or
            missing for none).  ``wn_rad_s`` is accepted for ``wn``.

        Returns
        -------
        Servo

        Raises
        ------
        ManeuverError
            If ``wn`` or ``zeta`` is missing or a value is not a number.

        Notes
        -----
        The servo of the same entry is built once and shared (a Servo is
        immutable; the estimators read a sidecar's servo twice a fit).
        """
        meta = dict(meta)
        try:
            key = (cls, tuple(sorted(meta.items())))
            hash(key)
        except TypeError:                     # a value that is not a plain number
            return cls._from_metadata(meta)
        return _FROM_METADATA.get(key, lambda: cls._from_metadata(meta))

    @classmethod
    def _from_metadata(cls, meta):
        wn = meta.get("wn", meta.get("wn_rad_s"))
        if wn is None or "zeta" not in meta:
            raise ManeuverError("actuator metadata needs 'wn' [rad/s] and 'zeta'",
                                column="actuator")
        try:
            return cls(wn_rad_s=float(wn), zeta=float(meta["zeta"]),
                       gain=float(meta.get("gain", 1.0) if meta.get("gain") is not None
                                  else 1.0),
                       rate_limit_dps=_opt_float(meta.get("rate_limit_dps")),
                       position_limit_deg=_opt_float(meta.get("position_limit_deg")))
        except (TypeError, ValueError) as exc:
            raise ManeuverError(f"bad actuator metadata {meta}: {exc}",
                                column="actuator") from None

    @classmethod
    def from_json(cls, path) -> "Servo":
        """Servo from a servo JSON file (``sidlib servo --json``, :meth:`ServoFit.to_json`).

        Parameters
        ----------
        path : str or path-like
            The file.  Its ``servo`` object holds the sidecar ``actuator``
            keys (:meth:`from_metadata`): ``wn`` [rad/s], ``zeta``, and, when
            measured or known, ``gain``, ``rate_limit_dps`` [deg/s] and
            ``position_limit_deg`` [deg]; a key left out is a gain of 1 or no
            limit.

        Returns
        -------
        Servo

        Raises
        ------
        ManeuverError
            A file that cannot be read, is not JSON or is not a servo JSON
            (no ``servo`` object with ``wn`` and ``zeta``), naming the file.
        """
        p = pathlib.Path(path)
        d = read_json_file(p, "servo")
        meta = d.get("servo") if isinstance(d, dict) else None
        if not isinstance(meta, dict) or not {"wn", "zeta"} <= set(meta):
            what = ("a maneuver sidecar (its servo is its 'actuator' entry)"
                    if isinstance(d, dict) and "actuator" in d and "units" in d else
                    "an estimate or compat result" if isinstance(d, dict) and "params" in d
                    else "a JSON document of another kind")
            raise ManeuverError(f"not a servo JSON (no 'servo' object with 'wn' and 'zeta'; "
                                f"this is {what}): write one with 'sidlib servo BENCH.csv "
                                "--json SERVO.json'", file=p)
        try:
            return cls.from_metadata(meta)
        except (ManeuverError, ModelError) as exc:
            raise ManeuverError(str(getattr(exc, "message", exc)), file=p,
                                column="servo") from None

    def to_metadata(self) -> dict:
        """The sidecar ``actuator`` entry (JSON-able dict, see :meth:`from_metadata`)."""
        return {"wn": self.wn_rad_s, "zeta": self.zeta, "gain": self.gain,
                "rate_limit_dps": self.rate_limit_dps,
                "position_limit_deg": self.position_limit_deg}

    def held_course_change(self, ft, X, x):
        """How the transform of this servo's output changes when its course between samples is integrated.

        ``X = ft(x)`` reads the deflection's samples ``x`` by ``ft``'s rule (a
        cubic through them).  The servo's course between samples is its
        response to the command held over each interval (a zero-order hold,
        as :func:`deflection_arrays` computes it): in closed form per
        interval, so its finite Fourier transform is exact,

            d̃ = H(jω) c̃ + r_c(jω)·(x_0 − x_M e^{−jωT}),   c̃ = dt φ(θ) Σ_{n<M} c_n e^{−jθn},

        ``H`` the servo's frequency response, ``r_c = e₁ᵀ(jωI − A)⁻¹``, ``φ(θ) =
        (1 − e^{−jθ})/(jθ)``, ``θ = ω dt``, ``x_n`` the servo's state
        (deflection, rate).  The command's sum comes from the deflection's
        (the samples obey ``x_{n+1} = Φ x_n + Γ c_n``: ``Σ d_n z^{−n} = H_d(z)
        Σ c_n z^{−n}`` plus the ends), and the deflection's sum from ``X``; the
        servo starts at rest and its rate at the end follows from the last
        three samples (the command taken constant over the last two
        intervals).  So the change is ``r X + c``, ``r`` per frequency and
        ``c`` from the first and last four samples, as
        :meth:`sidlib.transforms.FourierTransform.rule_change`: a few vector
        operations.  The limits are not modelled (where one binds the course
        is not this response).  Written by hand: no library gives the Fourier
        transform of a held command's response from its samples.  Exact to
        rounding up to Nyquist (tests/test_intersample.py, against the course
        on a 64x finer grid).

        Parameters
        ----------
        ft : sidlib.transforms.FourierTransform
            The transform that made ``X``.
        X : complex ndarray (n_freq,)
            ``ft(x)``, rad·s.
        x : ndarray (n,), rad
            The deflection's samples (any constant offset: the servo's rest
            level moves with it).

        Returns
        -------
        complex ndarray (n_freq,)
            The exact transform of the course minus ``X``, rad·s.
        """
        r, G, index = _course_parts(self, ft)
        return r * X + np.asarray(x)[index] @ G

    # -- simulation -----------------------------------------------------
    def simulate(self, t_s, cmd_rad, *, max_step_s: float = 1e-3) -> np.ndarray:
        """Surface deflection for a sampled command.

        Parameters
        ----------
        t_s : array_like, shape (N,)
            Uniform, increasing sample times [s].
        cmd_rad : array_like, shape (N,) or (..., N)
            Commanded deflection [rad], linearly interpolated between samples.
        max_step_s : float, default 1e-3
            Largest integration step [s] used when limits are set.

        Returns
        -------
        ndarray, same shape as ``cmd_rad``
            Deflection [rad].  The servo starts at rest at ``gain * cmd[0]``.

        Raises
        ------
        ModelError
            If ``cmd_rad`` and ``t_s`` differ in length, or a step of ``t_s``
            is off its first step by more than
            :data:`sidlib._grid.SAMPLING_RTOL` (or is not positive).

        Notes
        -----
        Without limits the second-order system is propagated exactly
        (first-order hold of the command, matrix exponential): the result
        equals :func:`control.forced_response` of :meth:`transfer_function`.

        With limits the model is the usual *rate-limited second-order servo*:
        states deflection ``d`` and rate ``v``, ``v' = wn²(gain cmd - d) - 2
        zeta wn v``, ``d' = v``.  Each sub-step of at most ``max_step_s``
        advances the linear system exactly, then clips ``v`` to the rate limit,
        limits the change of ``d`` over the sub-step to ``rate limit * step``
        and clips ``d`` to the position limit (zeroing ``v`` against the stop).
        Where no limit binds this is exactly the linear solution; where one
        binds, |dd/dt| never exceeds the limit and the error is of the order
        of one sub-step.

        Examples
        --------
        >>> import numpy as np, sidlib as sid
        >>> t = np.arange(0, 1, 0.01)
        >>> s = sid.actuator.Servo(22.0, 0.67, rate_limit_dps=100.0)
        >>> d = s.simulate(t, np.where(t > 0.1, np.deg2rad(20.0), 0.0))
        >>> round(float(np.rad2deg(np.abs(np.diff(d)).max() / 0.01)), 1)
        100.0
        """
        t = np.asarray(t_s, dtype=float).ravel()
        c = np.asarray(cmd_rad, dtype=float)
        if c.shape[-1] != t.size:
            raise ModelError(f"cmd_rad has {c.shape[-1]} samples, t_s has {t.size}")
        if t.size < 2:
            return self.gain * c.copy()
        dt, bad = first_off_step(t, rtol=SAMPLING_RTOL, atol=SAMPLING_ATOL)
        if bad is not None:
            raise ModelError(
                "Servo.simulate needs uniformly sampled, increasing t_s: step "
                f"{t[bad + 1] - t[bad]:g} s at index {bad}, first step {dt:g} s")
        flat = c.reshape(-1, t.size)
        out = np.empty_like(flat)
        for i, row in enumerate(flat):
            out[i] = (self._simulate_limited(dt, row, max_step_s) if self.limited
                      else self._simulate_linear(t, row))
        return out.reshape(c.shape)

    def _matrices(self):
        w2, a1 = self.coefficients
        A = np.array([[0.0, 1.0], [-w2, -a1]])
        B = np.array([[0.0], [w2 * self.gain]])
        return A, B

    def _simulate_linear(self, t, cmd):
        A, B = self._matrices()
        # offset so the rest state at cmd[0] is the origin
        X = simulate_states(A, B, t, (cmd - cmd[0])[None, :], method="foh")
        return X[0] + self.gain * cmd[0]

    def _linear_unless_limits_bind(self, P, G0, G1, fine, n_sub, R, L, dmax):
        """The limited loop's output when no limit binds (then it is linear), else None.

        The same fine-grid recursion as :meth:`_simulate_limited`, run at once
        by the discretisation core (:func:`sidlib.models.propagate`) from the
        rest state at the first command, and checked afterwards against the
        rate, step and position limits exactly as the loop tests them.
        """
        u = fine - fine[0]
        d0 = self.gain * fine[0]
        if abs(d0) > L:
            return None
        W = u[:-1, None] * G0 + u[1:, None] * G1
        X = propagate(P[None], W[None], np.zeros((1, 2)))[0]
        d, v = X[:, 0] + d0, X[:, 1]
        if (np.abs(v[1:]).max(initial=0.0) > R or np.abs(d).max() > L
                or np.abs(np.diff(d)).max(initial=0.0) > dmax):
            return None
        return d[::n_sub].copy()

    def _simulate_limited(self, dt, cmd, max_step_s):
        n_sub = max(1, int(math.ceil(dt / max_step_s - 1e-9)))
        h = dt / n_sub
        A, B = self._matrices()
        P, G0, G1 = discretise(A, B, h, "foh", cache=True)
        G0, G1 = G0[:, 0], G1[:, 0]
        p00, p01, p10, p11 = (float(v) for v in P.ravel())
        g00, g01 = float(G0[0]), float(G0[1])
        g10, g11 = float(G1[0]), float(G1[1])
        R = math.inf if self.rate_limit_dps is None else math.radians(self.rate_limit_dps)
        L = math.inf if self.position_limit_deg is None else math.radians(
            self.position_limit_deg)
        dmax = R * h
        fine = (cmd if n_sub == 1 else
                np.interp(np.arange(n_sub * (cmd.size - 1) + 1) / n_sub,
                          np.arange(cmd.size), cmd))
        linear = self._linear_unless_limits_bind(P, G0, G1, fine, n_sub, R, L, dmax)
        if linear is not None:
            return linear
        fine = fine.tolist()                 # the loop below runs on Python floats
        d = min(max(self.gain * cmd[0], -L), L)
        v = 0.0
        out = np.empty(cmd.size)
        out[0] = d
        k = 0
        for j in range(cmd.size - 1):
            for _ in range(n_sub):
                u0, u1 = fine[k], fine[k + 1]
                k += 1
                dn = p00 * d + p01 * v + g00 * u0 + g10 * u1
                vn = p10 * d + p11 * v + g01 * u0 + g11 * u1
                if vn > R:
                    vn = R
                elif vn < -R:
                    vn = -R
                step = dn - d
                if step > dmax:
                    dn = d + dmax
                elif step < -dmax:
                    dn = d - dmax
                if dn > L:
                    dn = L
                    vn = min(vn, 0.0)
                elif dn < -L:
                    dn = -L
                    vn = max(vn, 0.0)
                d, v = dn, vn
            out[j + 1] = d
        return out


#: The servos :meth:`Servo.from_metadata` built, by entry.
_FROM_METADATA = BoundedCache(8)

#: :meth:`Servo.held_course_change`'s constants per servo and grid.
_COURSE = BoundedCache(8)


def _course_parts(servo, ft):
    """``(r, G, index)`` of :meth:`Servo.held_course_change` for a servo and a transform.

    The change is ``r X + x[index] @ G``; built once per servo and grid.
    """
    w = ft.omega_rad_s
    key = (servo.coefficients, ft.n, float(ft.dt), ft.end_correction, w.tobytes())

    def build():
        dt, n = float(ft.dt), int(ft.n)
        w2, a1 = servo.coefficients
        A, B = servo._matrices()
        B = B / servo.gain if servo.gain else B       # the ratio H/H_d is free of the gain
        P, G0, _ = discretise(A, B, dt, "zoh")
        Gam = G0[:, 0]
        theta = w * dt
        z = np.exp(1j * theta)
        det_d = (z - P[0, 0]) * (z - P[1, 1]) - P[0, 1] * P[1, 0]
        Rd = np.stack([z - P[1, 1], np.full_like(z, P[0, 1])]) / det_d         # e1ᵀ(zI − Φ)⁻¹
        det_c = w2 - w * w + 1j * a1 * w
        Rc = np.stack([1j * w + a1, np.ones_like(z)]) / det_c                  # e1ᵀ(jωI − A)⁻¹
        Hd = Rd[0] * Gam[0] + Rd[1] * Gam[1]
        H = Rc[1] * B[1, 0]
        phi = (1.0 - 1.0 / z) / (1j * theta)
        K = dt * H * phi / Hd                # c̃ = dt φ Σc, Σc from Σd by 1/H_d
        W, d = ft.quadrature_weights
        end = ft.end_phase
        E = np.concatenate([d.T, end * np.conj(d).T])                           # (8, F)
        RdP = Rd.T @ P                                                          # (F, 2)
        # the rate at the end from the last three samples, the command constant over them
        M2 = np.array([[P[0, 1], Gam[0]], [P[0, 1] * P[1, 1], P[0, 1] * Gam[1] + Gam[0]]])
        rhs = np.array([[0.0, 1.0, -P[0, 0]],                    # d_M, d_M-1, d_M-2
                        [1.0, -P[0, 0], -P[0, 1] * P[1, 0]]])
        vc = np.linalg.solve(M2, rhs)                            # (v_M-2, c) per sample
        vm1 = np.array([0.0, 0.0, P[1, 0]]) + P[1, 1] * vc[0] + Gam[1] * vc[1]
        vM = np.array([0.0, P[1, 0], 0.0]) + P[1, 1] * vm1 + Gam[1] * vc[1]
        r = K / (dt * W) - 1.0
        G = -(K / W) * E
        G[0] += Rc[0] - K * z * Rd[0]                          # the start, at rest
        aM = end * (K * RdP[:, 0] - Rc[0])
        bM = end * (K * RdP[:, 1] - Rc[1])
        G[4] += aM
        G[4:7] += bM * vM[:, None]
        index = np.r_[0:4, n - 1 - np.arange(4)]
        return r, G, index

    return _COURSE.get(key, build)


def _opt_float(v):
    return None if v is None else float(v)


#: The servo of Eq. 13 of the paper (no limits: the paper gives none).
PAPER_SERVO = Servo(math.sqrt(hawk.SERVO_WN2_RAD2_S2),
                    hawk.SERVO_2ZETA_WN_RAD_S / (2.0 * math.sqrt(hawk.SERVO_WN2_RAD2_S2)))


def surface_deflection(maneuver, servo=None, *, hold="zoh", oversample=10,
                       surfaces=None, as_frame=True) -> pd.DataFrame:
    """Surface deflections inferred from the logged commands.

    Parameters
    ----------
    maneuver : Maneuver
        With one or more of ``eta_cmd``, ``zeta_cmd``, ``xi_cmd`` [rad].
    servo : Servo, dict of str to Servo, or None
        The actuator model, one for all surfaces or one per surface (keys
        ``eta``, ``zeta``, ``xi``).  None reads the sidecar ``actuator`` entry
        (one ``{wn, zeta, gain, rate_limit_dps, position_limit_deg}`` dict, or
        such dicts by surface); a surface with no servo there is an error
        (pass :data:`PAPER_SERVO` to use the paper's Eq. 13 servo).
    hold : {"zoh", "linear"}
        How a command behaves between samples. ``"zoh"`` (default): held
        until the next sample, as a digital command link sends it and as
        :mod:`sidlib.rig` simulates; the servo then runs on a grid
        ``oversample`` times finer with the steps centred on the sample
        instants. ``"linear"``: interpolated linearly between samples. The
        two differ by a delay of half a sample (5 ms at 100 Hz), which would
        otherwise end up in an estimated time delay.
    oversample : int
        Fine-grid factor for ``hold="zoh"``.
    surfaces : sequence of str, optional
        Surfaces to compute (default: every command present).
    as_frame : bool
        False returns the arrays (dict surface → ndarray, rad) without
        building a DataFrame (the estimators' path, which never imports pandas).

    Returns
    -------
    pandas.DataFrame
        Columns ``eta``/``zeta``/``xi`` [rad] for the commands present, on the
        maneuver's time index (a dict of the same columns' arrays when
        ``as_frame=False``).

    Raises
    ------
    ManeuverError
        If the maneuver has no command column or bad actuator metadata.

    Notes
    -----
    The paper's approach (Sec. VI.C): the surfaces were not measured, so the
    deflections are the commands passed through the bench-identified servo
    model of Eq. 13, with linkage gains and limits.  Any transmission delay is
    *not* applied here; it is estimated with the model (``tau_eta`` ...).

    Examples
    --------
    >>> import numpy as np, sidlib as sid
    >>> t = np.arange(0, 3, 0.01)
    >>> m = sid.Maneuver.from_arrays(
    ...     t, {"eta_cmd": np.deg2rad(2.0) * (t > 1), "q": 0 * t, "theta": 0 * t},
    ...     axis="pitch", airspeed_mps=30.0)
    >>> d = sid.actuator.surface_deflection(m, sid.actuator.PAPER_SERVO)
    >>> round(float(np.rad2deg(d["eta"].iloc[-1])), 3)
    2.0
    """
    cols = [s for s in SURFACE_COLUMNS if f"{s}_cmd" in maneuver.columns
            and (surfaces is None or s in surfaces)]
    if not cols:
        raise ManeuverError("no command column (eta_cmd, zeta_cmd, xi_cmd)",
                            file=getattr(maneuver, "path", None), column="eta_cmd")
    servos = _servos_for(maneuver, servo, cols)
    out, _ = deflection_arrays(maneuver, servos, cols, hold=hold, oversample=oversample)
    # the index from the arrays: asking for maneuver.data would turn the maneuver
    # into its frame for good
    return pd.DataFrame(out, index=pd.Index(maneuver.t, name="t")) if as_frame else out


def deflection_arrays(maneuver, servos, surfaces, *, hold="zoh", oversample=10):
    """Deflections as arrays, with each servo's response without its limits.

    What :func:`surface_deflection` computes, for given servos, as arrays and
    together with the linear part that ``sidlib.estimation`` checks the
    limits on, so that the servo is simulated once for both.

    Parameters
    ----------
    maneuver : Maneuver
        With the command columns ``<surface>_cmd`` [rad].
    servos : dict of str to Servo
        The actuator model of each surface.
    surfaces : sequence of str
        Surfaces to compute (``eta``, ``zeta``, ``xi``), each with a servo.
    hold : {"zoh", "linear"}
        How a command behaves between samples (see :func:`surface_deflection`).
    oversample : int
        Fine-grid factor for ``hold="zoh"``.

    Returns
    -------
    deflections : dict of str to ndarray (N,), rad
        The surface deflections (the sequential limited loop where a limit
        binds).
    linear : dict of str to ndarray (N,), rad
        For ``hold="zoh"``: the response without the limits at the sample
        instants, the command held (empty for ``hold="linear"``, and for
        records that are not uniformly sampled).

    Raises
    ------
    ModelError
        For an unknown ``hold``.

    Notes
    -----
    For a held command the servo runs on the coarse grid
    (:func:`_held_response`, exact to rounding); the fine-grid
    :meth:`Servo.simulate` only where a limit binds.
    """
    if hold not in ("zoh", "linear"):
        raise ModelError(f"hold must be 'zoh' or 'linear', got {hold!r}")
    t = maneuver.t
    out, linear = {}, {}
    for s in surfaces:
        cmd = maneuver[f"{s}_cmd"]
        if hold == "linear":
            out[s] = servos[s].simulate(t, cmd)
            continue
        k = int(oversample)
        fast = _held_response(servos[s], t, cmd, k)
        if fast is not None:
            linear[s], binds = fast
            if not binds:
                out[s] = linear[s]
                continue
        # the general path: the fine grid through Servo.simulate (its sequential
        # loop where a limit binds)
        dt = float(t[1] - t[0])
        tf = t[0] + (np.arange(t.size * k) + 0.5) * dt / k
        y = servos[s].simulate(tf, np.repeat(cmd, k)).reshape(t.size, k)
        out[s] = _at_samples(y)
    return out, linear


def _at_samples(y):
    """Fine-grid values (N, k) at the sample instants: t_n lies half-way between
    fine points k n - 1 and k n."""
    prev = np.concatenate([[y[0, 0]], y[:-1, -1]])
    return 0.5 * (prev + y[:, 0])


def _held_response(servo, t, cmd, k, max_step_s=1e-3):
    """The linear servo's response to a held command, on the coarse grid.

    :func:`surface_deflection` holds each command over its sample interval
    on a grid ``k`` times finer, and Servo.simulate runs the recursion
    ``x_{j+1} = Φ x_j + G0 u_j + G1 u_{j+1}`` (first-order hold) over
    ``s`` sub-steps per fine step (``s = 1`` without limits, else enough to
    keep each below ``max_step_s``): ``K = k s`` sub-steps per sample, the
    input constant but for a ramp to the next command over the last ``s``.
    That collapses exactly to a recursion over the samples,

        x_{n+1} = Φ^K x_n + S_K g c_n + ρ_s (c_{n+1} − c_n),

    ``g = G0 + G1``, ``S_i = Σ_{l<i} Φ^l``, ``ρ_0 = 0``, ``ρ_r = Φ ρ_{r-1} +
    ((r − 1) G0 + r G1)/s``, propagated by :func:`sidlib.models.propagate`
    over N samples instead of N·K; the sub-steps within each sample are then
    one batched affine map, ``x_{Kn+i} = Φ^i x_n + S_i g c_n (+ ρ_{i-K+s}
    Δc_n on the ramp)``.  The same numbers as the sub-step scan to rounding
    (tests/test_fast_paths.py); written by hand (no library collapses a
    piecewise-constant input onto a coarser grid).

    Parameters
    ----------
    servo : Servo
        The actuator model.
    t : ndarray (N,), s
        Sample times (uniform).
    cmd : ndarray (N,), rad
        Commands, held between samples.
    k : int
        Fine steps per sample.
    max_step_s : float, s
        Servo.simulate's largest sub-step when limits are set.

    Returns
    -------
    (y, binds) or None
        ``y`` (N,) [rad]: the response without limits at the sample instants;
        ``binds``: whether a limit binds anywhere (tested on every sub-step as
        :meth:`Servo._linear_unless_limits_bind` tests the loop's; then the
        deflection is not ``y``).  None for fewer than two samples or a
        grid that is not uniform.
    """
    if t.size < 2 or k < 1:
        return None
    dt, bad = first_off_step(t, rtol=SAMPLING_RTOL, atol=SAMPLING_ATOL)
    if bad is not None:
        return None
    h = float(t[0] + 1.5 * dt / k - (t[0] + 0.5 * dt / k))   # the fine grid's step
    ns = max(1, int(math.ceil(h / max_step_s - 1e-9))) if servo.limited else 1
    h = h / ns
    K = k * ns
    P, G0, G1, powers, sums, rho, bound = _held_constants(servo, h, K, ns)
    c = cmd - cmd[0]                               # about the rest state at cmd[0]
    dc = np.diff(c)
    d0 = servo.gain * cmd[0]
    W = c[:-1, None] * sums[K] + dc[:, None] * rho[ns]
    X = propagate(powers[K][None], W[None], np.zeros((1, 2)))[0]       # (N, 2)
    R = L = math.inf
    if servo.limited:
        R = math.inf if servo.rate_limit_dps is None else math.radians(servo.rate_limit_dps)
        L = math.inf if servo.position_limit_deg is None else math.radians(
            servo.position_limit_deg)
        if ns == 1 and _limits_clear(bound, G1, X, c, dc, d0, R, L, h):
            # no sub-step can reach a limit: only the two sub-steps the samples need
            first = X[:, 0] + d0
            last = (X @ powers[K - 1].T + c[:, None] * sums[K - 1])[:, 0] + d0
            return _at_samples(np.stack([first, last], axis=1)), False
    sub = np.matmul(X[None], powers[:K].transpose(0, 2, 1)) + c[None, :, None] * sums[:K, None]
    if ns > 1:
        # the ramp to the next command over the last ns - 1 sub-steps of each sample
        sub[K - ns + 1:, :-1] += rho[1:ns, None] * dc[None, :, None]
    d = sub[:, :, 0].T + d0                        # (N, K)
    binds = False
    if servo.limited:
        last = t.size * K - ns + 1                 # the sub-steps end at the last fine point
        v = sub[:, :, 1].T.ravel()[:last]
        ds = d.ravel()[:last]
        binds = bool(abs(d0) > L or np.abs(v[1:]).max(initial=0.0) > R
                     or np.abs(ds).max() > L
                     or np.abs(np.diff(ds)).max(initial=0.0) > R * h)
    return _at_samples(d[:, ::ns]), binds


#: The constants of :func:`_held_response` per servo and sub-step (a campaign's
#: records share one servo and one grid; issue 12).
_HELD = BoundedCache(8)


def _held_constants(servo, h, K, ns):
    """:func:`_held_response`'s matrices for a servo and sub-step, built once and kept.

    They depend on the servo's coefficients and gain, the sub-step ``h`` and
    the sub-step counts only, not on the command: the sub-step's first-order
    hold ``Φ, G0, G1``; ``Φ^0 .. Φ^K``; ``S_i g``; the ramp's ``ρ_r``; and
    what :func:`_limits_clear` needs of them (``x* = (I − Φ)⁻¹ g``, or None
    when ``I − Φ`` is singular, ``max_i |Φ^i − I|`` and ``max_i |Φ^{i+1} −
    Φ^i|`` of the first row).  The same arithmetic as building them call by
    call, so the same bits (read-only arrays, shared by every call).

    Parameters
    ----------
    servo : Servo
        The actuator model.
    h : float, s
        Sub-step.
    K, ns : int
        Sub-steps per sample and per fine step.

    Returns
    -------
    tuple
        ``(P, G0, G1, powers, sums, rho, bound)``, ``bound = (xs, a, step)``.
    """
    key = (servo.coefficients, float(servo.gain), float(h), int(K), int(ns))

    def build():
        A, B = servo._matrices()
        P, G0, G1 = discretise(A, B, h, "foh", cache=True)
        G0, G1 = G0[:, 0], G1[:, 0]
        g = G0 + G1
        powers = np.empty((K + 1, 2, 2))               # Φ^0 .. Φ^K
        sums = np.zeros((K + 1, 2))                    # S_i g
        powers[0] = np.eye(2)
        for i in range(K):
            powers[i + 1] = P @ powers[i]
            sums[i + 1] = sums[i] + powers[i] @ g
        rho = np.zeros((ns + 1, 2))
        for r in range(1, ns + 1):
            rho[r] = P @ rho[r - 1] + ((r - 1) * G0 + r * G1) / ns
        try:
            xs = np.linalg.solve(np.eye(2) - P, g)
        except np.linalg.LinAlgError:
            xs = None
        if xs is not None and not np.all(np.isfinite(xs)):
            xs = None
        a = np.abs(powers[:K] - np.eye(2)).max(axis=0)                      # (2, 2)
        step = np.abs(np.diff(powers[:, 0], axis=0)).max(axis=0)            # (2,)
        return P, G0, G1, powers, sums, rho, (xs, a, step)

    return _HELD.get(key, build)


def _limits_clear(bound, G1, X, c, dc, d0, R, L, h):
    """Whether no sub-step of the held-command response can reach a limit (a bound).

    For one sub-step per fine step (``ns = 1``) the sub-step ``i`` of sample
    ``n`` is ``Φ^i x_n + S_i g c_n = Φ^i e_n + x* c_n`` with the steady state
    ``x* = (I − Φ)⁻¹ g`` of a unit command and ``e_n = x_n − x* c_n``, and
    the first sub-step of the next sample differs from the last one of this
    by ``(Φ^K − Φ^{K−1}) e_n + G1 Δc_n``.  The sub-step is ``x_n + (Φ^i − I)
    e_n``, so with ``ē = max_n |e_n|`` (per state)

        |d| ≤ max_n |d0 + x_n,0| + max_i |(Φ^i − I)_0·| ē,
        |rate| ≤ max_n |x_n,1| + max_i |(Φ^i − I)_1·| ē,
        |Δd| ≤ max_i |(Φ^{i+1} − Φ^i)_0·| ē + |G1_0| max|Δc|,

    tight when the K sub-steps are short against the servo's time constants.

    When every bound is below its limit by a margin far above rounding,
    :func:`_held_response`'s check on every sub-step would find nothing and
    is skipped (a few passes over N numbers instead of over N·K); otherwise
    (a limit binds or comes near) False, and the check on every sub-step
    decides.  Written by hand: a bound specific to this collapse.

    Parameters
    ----------
    bound : tuple
        ``(x*, max_i |Φ^i − I|, max_i |Φ^{i+1} − Φ^i|_0·)`` of the servo and
        sub-step (:func:`_held_constants`; ``x*`` None when ``I − Φ`` is
        singular).
    G1 : ndarray (2,)
        ``G1`` of the sub-step (first-order hold).
    X : ndarray (N, 2)
        States at the samples (about the rest state).
    c : ndarray (N,), rad
        Commands about the first.
    dc : ndarray (N - 1,), rad
        Their differences.
    d0 : float, rad
        Deflection of the rest state.
    R : float, rad/s
        Rate limit (inf for none).
    L : float, rad
        Position limit (inf for none).
    h : float, s
        Sub-step.

    Returns
    -------
    bool
    """
    xs, amax, stepm = bound
    if xs is None:
        return False
    e = np.abs(X - c[:, None] * xs).max(axis=0)                       # ē (2,)
    cm = float(np.abs(c).max())
    dcm = float(np.abs(dc).max(initial=0.0))
    a = amax @ e                                                       # (2,): position, rate
    step = float(stepm @ e) + abs(G1[0]) * dcm
    # margin: many times the rounding of terms of the size of the states and commands
    tol = 1e-9 * (float(np.abs(X).max()) + cm * (1.0 + float(np.abs(xs).max())) + abs(d0))
    pos = float(np.abs(X[:, 0] + d0).max()) + a[0]
    rate = float(np.abs(X[:, 1]).max()) + a[1]
    return bool(pos + tol < L and rate + tol < R and step + tol < R * h)


def _servos_for(maneuver, servo, cols):
    """The servo of each commanded surface: given, or from the sidecar, never assumed.

    A surface for which neither the caller nor the sidecar gives a servo is an
    error: the paper's Eq. 13 servo is used only when asked for
    (``servo=PAPER_SERVO``).
    """
    file = getattr(maneuver, "path", None) or getattr(maneuver, "name", None)

    def missing(s):
        raise ManeuverError(f"no actuator model for {s}_cmd: give one in the sidecar "
                            "('actuator') or pass servo= (sidlib.actuator.PAPER_SERVO is the "
                            "paper's Eq. 13 servo)", file=file, column="actuator")

    if isinstance(servo, Servo):
        return {s: servo for s in cols}
    if isinstance(servo, Mapping):
        return {s: servo[s] if s in servo else missing(s) for s in cols}
    if servo is not None:
        raise ModelError(f"servo must be a Servo, a dict of Servo or None, got {servo!r}")
    meta = getattr(maneuver, "actuator", None) or maneuver.meta.get("actuator")
    if not meta:
        missing(cols[0])
    try:
        if "wn" in meta or "wn_rad_s" in meta:
            one = Servo.from_metadata(meta)
            return {s: one for s in cols}
        return {s: Servo.from_metadata(meta[s]) if s in meta else missing(s) for s in cols}
    except ManeuverError as exc:
        if exc.column == "actuator" and "no actuator model" in exc.message:
            raise
        raise ManeuverError(exc.message, file=file, column="actuator") from None
