"""The virtual wind-tunnel rig: simulated maneuvers with the paper's values as truth.

The paper's data are not public, so the book runs on maneuvers flown by this
simulation of the Cranfield dynamic rig (Secs. II, III and VI of the paper).
One maneuver is the chain

    command (deg, 100 Hz, held) -> servo with limits (Eq. 13)
    -> transmission delay tau (Table 2) -> rig dynamics (Eqs. 2-4, Table 2)
    -> rig stops (+-30 deg roll and pitch) -> 8 Hz rig vibration
    -> IMU: gyros with scale factor and bias (Eq. 12, Table 1), white noise,
       16-bit quantisation over +-150 deg/s, saturation; attitudes from the
       IMU's own fusion filter; 100 Hz.

Tunnel turbulence (a Dryden-like coloured disturbance entering the state
equations) is off by default and switched on with ``turbulence_intensity``.

Modelling choices (documented here once, recorded in every sidecar)
--------------------------------------------------------------------
* **Dynamics.** The three axes are decoupled, as in the paper (Sec. V): the
  truth models are :func:`sidlib.models.pitch_model`, ``yaw_model`` and
  ``roll_model`` with the Table 2 estimates as true values. Each is
  integrated exactly (:func:`sidlib.models.discretise`, zero-order hold of the
  smooth servo output taken at mid-step) at a fine step of one tenth of the sample
  interval (1 kHz for 100 Hz data) and sampled.
  The linear kinematics (Eqs. 9-11) hold exactly for the true signals.
* **Delay.** The delay acts between the logged command and the surface. A
  digital command link holds each 100 Hz command sample until the next
  (zero-order hold): sample ``k`` drives the servo over
  ``[t_k + tau, t_k+1 + tau)``, exactly, on the fine grid. The servo is time
  invariant, also with its limits, so delaying its input equals delaying its
  output. (Read as linearly interpolated samples, the held command lags by
  half a sample, 5 ms, which then appears in an estimated delay;
  :func:`sidlib.actuator.surface_deflection` holds commands by default,
  ``hold="zoh"``, and so do the estimators.)
* **Off-axis motion.** Every maneuver carries all three gyros and attitudes.
  The axes that are not driven get a small random *background* excitation:
  a first-order Gauss-Markov equivalent surface deflection (correlation time
  0.5 s, rms :data:`BACKGROUND_RMS_DEG`) through their own truth model, a
  stand-in for the rig's small off-axis motion (flow unsteadiness, residual
  coupling). Their rates are only ~1 deg/s, so a compatibility check finds
  the bias of those gyros well but their scale factor only weakly.
* **Gyros.** ``y_m = (1 + lambda) y + b + n`` (Eq. 12, Table 1 values,
  ``b`` in rad/s), ``n`` white, 0.35 deg/s rms per 100 Hz sample (a noise
  density of 0.05 deg/s/sqrt(Hz), typical of MEMS rate gyros); then clipped
  to +-150 deg/s and rounded to the 16-bit step 300/2**16 deg/s.
* **Attitudes.** The paper's IMU fuses its sensors with a Kalman filter and
  the paper found the attitudes error free compared with the gyros. Here the
  IMU's internal fusion is modelled as having been calibrated: a
  complementary filter (:func:`sidlib.imu.complementary_filter`, time constant 1 s)
  fuses the *true-scale* delta angles (truth plus the same gyro white noise,
  no scale factor or bias) with a noisy absolute reference (the
  accelerometer/magnetometer analogue, 0.5 deg rms white noise). Its error is
  about 0.04 deg rms, slowly varying, and it does **not** inherit the gyro
  scale factors and biases -- which is what lets the compatibility check
  estimate them (Eqs. 24-26). The filter is warmed up before the record
  starts, and its output is quantised to 16 bits over +-180 deg.
* **Vibration.** The rig's 8 Hz structural mode is a lightly damped
  (zeta = 0.02) resonator driven by white noise, one per axis, rms
  :data:`VIBRATION_RMS_DEG`. It is a real motion of the model, so it enters
  the gyros (as rate) and the attitudes (as angle) consistently and shows as
  a peak near 8 Hz in the Fourier coefficients (Fig. 6).
* **Turbulence.** Gust velocities ``w_g`` (pitch), ``v_g`` (yaw) with
  rms ``turbulence_intensity * V`` and correlation time ``L / V``
  (first-order Dryden form, scale length :data:`TURBULENCE_SCALE_M`, the
  tunnel's size) and a roll gust ``p_g`` (Dryden's roll-gust form, span
  :data:`SPAN_M`) enter the moment equations through ``m_w``, ``n_v`` and
  ``l_p``: ``q' += m_w w_g``, ``r' += n_v v_g``, ``p' -= l_p p_g``.
  The rig has no roll stiffness (Eq. 3), so roll is by far the most
  sensitive axis: at 1 % intensity the roll angle of a 12 s record wanders
  by 20-30 deg and may reach the stops (warned); 0.2-0.5 % keeps it to a
  few degrees.
* **Model error (the rough rig).** A real 4-DOF rig is not Eqs. 2-4. Two
  deterministic errors are options, off by default (the quiet ``hawk``
  campaign is unchanged, byte for byte), on in the ``hawk_rough`` campaign
  (:data:`ROUGH_RIG`):

  - ``friction_dps2``: **Coulomb friction of the gimbal bearings**, a
    constant torque opposing the rate (friction torque over inertia,
    deg/s², smoothed over +-0.5 deg/s). Every gimbal has it; it is the
    classic unmodelled effect of dynamic rigs, it adds an amplitude-dependent
    damping that no linear m_q, n_r, l_p reproduces, and it acts on the roll
    axis too, which has no aerodynamic stiffness to hide it.
  - ``stiffness_alpha2``: **a mild aerodynamic nonlinearity**, the static
    stiffness growing with the attitude squared, ``m_w (1 + k theta**2)`` and
    ``n_v (1 + k psi**2)`` (on the rig theta is alpha, -psi is beta): the
    pitching (yawing) moment curve of a swept wing steepens away from zero
    incidence. At k = 20 /rad² it is +2.4 % at 2 deg and +10 % at 4 deg.

  Both enter as an extra angular acceleration of the rate state, evaluated
  at each 1 ms step. Higher-order modes and servo compliance were not
  chosen: the 8 Hz structure already is a mode (outside the band), and a
  compliant linkage looks to the estimator like a different servo, which the
  bench runs identify.
* **Airspeed.** On the rig ``w = V theta`` and ``w' = V q`` with V the tunnel
  speed, so the kinematics ``theta' = q`` hold only if Eq. 2's ``V_T`` *is*
  the tunnel speed. Each pitch (yaw) run is therefore flown at a tunnel
  speed equal to Table 2's ``V_T`` of that axis, 29.0356 (30.5353) m/s, and
  the sidecar's ``airspeed_mps`` says so (``airspeed_nominal_mps`` is 30):
  then the compatibility check recovers Table 1 exactly and an estimator
  whose model takes ``airspeed_mps`` from the sidecar recovers Table 2
  (see :func:`truth_model`).
* **Randomness.** ``np.random.SeedSequence(seed)`` spawns one independent
  generator per noise source (gyro noise, attitude reference, vibration,
  turbulence, background), so switching one source off leaves the others'
  realisations unchanged and a seed reproduces a maneuver bit for bit.

References
----------
The paper: Secs. II (rig limits), III (IMU), VI.A (inputs), Eq. 12 and
Table 1 (gyro errors), Eq. 13 (servo), Table 2 (truth), Fig. 6 (vibration).
"""

from __future__ import annotations

import functools
import math
import pathlib
import warnings
from dataclasses import dataclass

import numpy as np
from scipy import linalg as _la
from scipy import signal as _signal

from . import actuator, bench, hawk, models
from ._threads import single_blas_thread
from .exceptions import InputError, ModelError, SaturationWarning, SidlibError
from .inputs import multistep, multistep_duration_s
from .imu import IMU
from .io import ATTITUDE_COLUMNS, GYRO_COLUMNS, Maneuver, write_maneuver

__all__ = [
    "RIG_AXES",
    "SURFACES",
    "DEFAULT_AMPLITUDE_DEG",
    "DEFAULT_DURATION_S",
    "VIBRATION_RMS_DEG",
    "BACKGROUND_RMS_DEG",
    "TURBULENCE_SCALE_M",
    "SPAN_M",
    "HAWK_CAMPAIGN",
    "ROUGH_RIG",
    "RigFlight",
    "rig_vibration",
    "gauss_markov",
    "turbulence",
    "gust_state",
    "vibration_state",
    "rig_servo",
    "truth_model",
    "fly",
    "simulate_maneuver",
    "simulate_bench_sweeps",
    "simulate_campaign",
    "shape_stem",
]

#: Axes the rig flies, with their surface, rate and attitude.
RIG_AXES = {
    "pitch": {"surface": "eta", "rate": "q", "attitude": "theta", "name": "elevator"},
    "yaw": {"surface": "zeta", "rate": "r", "attitude": "psi", "name": "rudder"},
    "roll": {"surface": "xi", "rate": "p", "attitude": "phi", "name": "aileron"},
}
#: Surface of each axis.
SURFACES = {a: v["surface"] for a, v in RIG_AXES.items()}

#: Default command amplitudes, deg. Chosen for responses of the paper's size:
#: pitch and yaw of several degrees, roll approaching but inside +-30 deg; the
#: 1-1-2 takes a larger elevator amplitude than the 3-2-1-1 (Sec. VI.A). The
#: ``None`` key is the fallback for other shapes.
DEFAULT_AMPLITUDE_DEG = {
    "pitch": {"3-2-1-1": 1.0, "1-1-2-3": 1.0, "1-1-2": 1.5, "doublet": 2.0, None: 1.0},
    "yaw": {"3-2-1-1": 2.0, "1-1-2-3": 2.0, "1-1-2": 3.0, "doublet": 3.0, None: 2.0},
    "roll": {"3-2-1-1": 0.5, "1-1-2-3": 0.5, "1-1-2": 1.0, "doublet": 4.0, None: 0.5},
}

#: Default record length, s (with the input starting at ``start_s``).
DEFAULT_DURATION_S = 12.0
#: Damping ratio of the vibration mode.
VIBRATION_DAMPING = 0.02
#: Rms angular vibration per axis, deg (rates are ~2*pi*8 times larger, deg/s).
VIBRATION_RMS_DEG = {"phi": 0.01, "theta": 0.02, "psi": 0.01}
#: Rms equivalent surface deflection of the off-axis background motion, deg.
BACKGROUND_RMS_DEG = {"pitch": 0.1, "yaw": 0.2, "roll": 0.02}
#: Correlation time of the background motion, s.
BACKGROUND_TIME_S = 0.5
#: Turbulence scale length, m (of the order of the 1.5 x 1.1 m working section).
TURBULENCE_SCALE_M = 0.5
#: Wing span of the 1/12 Hawk model, m (roll-gust scale).
SPAN_M = 0.78
#: Rate over which the Coulomb friction of the gimbals builds up, rad/s
#: (a smoothed sign: below it the friction acts like viscous damping).
_FRICTION_RATE_RAD_S = math.radians(0.5)
#: Internal integration steps per output sample.
_OVERSAMPLE = 10

#: The Hawk campaign: stem -> (axis, shape). Pulse widths and amplitudes default.
HAWK_CAMPAIGN = {
    "pitch_3211": ("pitch", "3-2-1-1"),
    "pitch_1123": ("pitch", "1-1-2-3"),
    "pitch_112": ("pitch", "1-1-2"),
    "pitch_doublet": ("pitch", "doublet"),
    "yaw_3211": ("yaw", "3-2-1-1"),
    "yaw_112": ("yaw", "1-1-2"),
    "roll_doublet": ("roll", "doublet"),
    "roll_112": ("roll", "1-1-2"),
}
#: The rough rig of the ``hawk_rough`` campaign: options of :func:`simulate_maneuver`
#: (module notes, model error), set so that Table 2's percent standard errors
#: fall in the paper's range.
ROUGH_RIG = {"turbulence_intensity": 0.009, "friction_dps2": 3.0, "stiffness_alpha2": 20.0}
#: Campaign name -> (maneuvers, rig options).
_CAMPAIGNS = {"hawk": (HAWK_CAMPAIGN, {}), "hawk_rough": (HAWK_CAMPAIGN, ROUGH_RIG)}
_N_BENCH = 3
#: Decimals written to the campaign CSVs (deg, deg/s, s).
_FLOAT_FORMAT = "%.6f"

_AXIS_ORDER = ("roll", "pitch", "yaw")  # rows p/phi, q/theta, r/psi


def rig_vibration(n, dt_s, *, rms_rad, frequency_hz=hawk.VIBRATION_FREQUENCY_HZ,
                  damping=VIBRATION_DAMPING, rng=None):
    """The rig's structural vibration: a noise-driven resonance.

    ``x'' + 2 zeta w x' + w**2 x = white noise``, sampled exactly and started
    from its stationary distribution, scaled to rms ``rms_rad``.

    Parameters
    ----------
    n : int
        Number of samples.
    dt_s : float, s
        Sample interval.
    rms_rad : float, rad
        Rms of the angular vibration.
    frequency_hz : float, Hz
        Natural frequency (8 Hz, Fig. 6).
    damping : float
        Damping ratio.
    rng : numpy.random.Generator or int

    Returns
    -------
    angle_rad : ndarray (n,), rad
    rate_rad_s : ndarray (n,), rad/s
        Its exact derivative.
    """
    rng = np.random.default_rng(rng)
    phi, L, P, P_chol = _vibration_process(float(frequency_hz), float(damping), float(dt_s))
    e = rng.standard_normal((n, 2))
    x = np.empty((n, 2))
    x[0] = P_chol @ e[0]
    noise = e @ L.T
    x[1:] = models.propagate(phi[None], noise[None, 1:], x[:1])[0, 1:]   # x[k] = phi x[k-1] + noise[k]
    scale = rms_rad / math.sqrt(P[0, 0])
    return scale * x[:, 0], scale * x[:, 1]


@functools.lru_cache(maxsize=8)
def _vibration_process(frequency_hz, damping, dt_s):
    """The sampled vibration resonance: ``phi``, ``L``, stationary ``P`` and its Cholesky factor.

    The same for every axis and every run of a campaign: computed once
    (issue 12), read-only.
    """
    w = 2.0 * math.pi * frequency_hz
    A = np.array([[0.0, 1.0], [-w * w, -2.0 * damping * w]])
    G = np.array([[0.0], [1.0]])
    phi, L = models.discretise_noise(A, G, dt_s)
    P = _la.solve_continuous_lyapunov(A, -G @ G.T)
    out = (np.array(phi), np.array(L), np.array(P), np.linalg.cholesky(P))
    for a in out:
        a.flags.writeable = False
    return out


def gauss_markov(n, dt_s, *, rms, time_constant_s, rng=None):
    """First-order Gauss-Markov (coloured) noise, started stationary.

    ``x[k+1] = a x[k] + rms sqrt(1 - a**2) e[k]`` with ``a = exp(-dt/T)``:
    exactly the sampled process with spectrum ``2 rms**2 T / (1 + (w T)**2)``.

    Parameters
    ----------
    n : int
    dt_s : float, s
    rms : float
        Standard deviation (units of the result).
    time_constant_s : float, s
        Correlation time ``T``.
    rng : numpy.random.Generator or int

    Returns
    -------
    ndarray (n,)
    """
    rng = np.random.default_rng(rng)
    a = math.exp(-dt_s / time_constant_s)
    e = rng.standard_normal(n)
    drive = rms * math.sqrt(1.0 - a * a) * e
    drive[0] = rms * e[0]
    x, _ = _signal.lfilter([1.0], [1.0, -a], drive, zi=[0.0])
    return x


def turbulence(n, dt_s, *, intensity, airspeed_mps=hawk.AIRSPEED_MPS,
               length_scale_m=TURBULENCE_SCALE_M, span_m=SPAN_M, rng=None):
    """Tunnel turbulence: Dryden-like gusts ``p_g``, ``w_g``, ``v_g``.

    Parameters
    ----------
    n : int
    dt_s : float, s
    intensity : float
        Turbulence intensity sigma/V (e.g. 0.01 for 1 %).
    airspeed_mps : float, m/s
    length_scale_m : float, m
        Scale length L; ``w_g`` and ``v_g`` have correlation time L/V.
    span_m : float, m
        Wing span b for the roll gust.
    rng : numpy.random.Generator or int

    Returns
    -------
    dict with ``p_g`` (rad/s), ``w_g`` (m/s), ``v_g`` (m/s), ndarrays (n,)

    Notes
    -----
    First-order (Dryden-like) forms: ``w_g``, ``v_g`` have rms ``intensity*V``
    and time constant ``L/V``; ``p_g`` has Dryden's rms
    ``sigma sqrt(0.8 / (L b)) (pi L / (4 b))**(1/6)`` and time constant
    ``4 b / (pi V)``.
    """
    rng = np.random.default_rng(rng)
    sigma = float(intensity) * airspeed_mps
    r = rng.spawn(3)
    T = length_scale_m / airspeed_mps
    sig_p = sigma * math.sqrt(0.8 / (length_scale_m * span_m)) * (
        math.pi * length_scale_m / (4.0 * span_m)) ** (1.0 / 6.0)
    return {
        "p_g": gauss_markov(n, dt_s, rms=sig_p,
                            time_constant_s=4.0 * span_m / (math.pi * airspeed_mps), rng=r[0]),
        "w_g": gauss_markov(n, dt_s, rms=sigma, time_constant_s=T, rng=r[1]),
        "v_g": gauss_markov(n, dt_s, rms=sigma, time_constant_s=T, rng=r[2]),
    }


def gust_state(axis, *, airspeed_mps=None, length_scale_m=TURBULENCE_SCALE_M,
               span_m=SPAN_M, estimate_tau=False):
    """The rig's gust of one axis as a shaping-filter state for ``fem(gust_state=...)``.

    The same first-order gust :func:`turbulence` flies, entering where
    :func:`fly` applies it (``q' += m_w w_g``, ``r' += n_v v_g``,
    ``p' -= l_p p_g``), with the correlation time of the run's airspeed.

    Parameters
    ----------
    axis : {"pitch", "yaw", "roll"}
    airspeed_mps : float, m/s
        Tunnel speed of the run (the correlation times are L/V and 4b/(πV)).
        Required: the record's, never the paper's by default
        (``sidlib.hawk.AIRSPEED_MPS`` to ask for it).
    length_scale_m : float, m
        Turbulence scale length L (the virtual rig's by default).
    span_m : float, m
        Wing span b, roll gust (the model's by default).
    estimate_tau : bool
        Estimate the correlation time too (starting at the rig's).

    Returns
    -------
    dict
        ``{gust name: {"enters", "tau_s", "estimate_tau", "unit"}}``.

    Examples
    --------
    >>> from sidlib import rig
    >>> spec = rig.gust_state("pitch", airspeed_mps=25.0)
    >>> spec["w_g"]["enters"], round(spec["w_g"]["tau_s"], 3)
    ({'q': 'w'}, 0.02)
    """
    _check_axis(axis)
    if airspeed_mps is None:
        raise InputError("gust_state needs the run's tunnel speed: give airspeed_mps [m/s] "
                         "(the gust's correlation time is L/V; the paper's rig ran at "
                         f"sidlib.hawk.AIRSPEED_MPS = {hawk.AIRSPEED_MPS:g} m/s)")
    v = _arg("airspeed_mps", airspeed_mps, "m/s", above=0.0)
    if axis == "roll":
        return {"p_g": {"enters": {"p": "-p"}, "tau_s": 4.0 * span_m / (math.pi * v),
                        "estimate_tau": bool(estimate_tau), "unit": "rad/s"}}
    air, rate, name = {"pitch": ("w", "q", "w_g"), "yaw": ("v", "r", "v_g")}[axis]
    return {name: {"enters": {rate: air}, "tau_s": length_scale_m / v,
                   "estimate_tau": bool(estimate_tau), "unit": "m/s"}}


def vibration_state(axis, *, estimate_frequency=False, estimate_damping=False):
    """The rig's structural mode of one axis as an output-disturbance state for fem.

    For ``fem(vibration_state=...)``: the resonator :func:`fly` adds
    (:func:`rig_vibration`, :data:`VIBRATION_DAMPING`, 8 Hz), its angle to
    the axis's attitude and its rate to its gyro.  On a real record read the
    frequency and damping off the spectrum (Fig. 6) and give them yourself.

    Parameters
    ----------
    axis : {"pitch", "yaw", "roll"}
    estimate_frequency : bool
        Estimate the frequency too (``freq_vib``, Hz, starting at the rig's).
    estimate_damping : bool
        Estimate the damping ratio too (``zeta_vib``).

    Returns
    -------
    dict
        ``{"frequency_hz", "damping", "outputs", "estimate_frequency",
        "estimate_damping", "name"}``.

    Examples
    --------
    >>> from sidlib import rig
    >>> spec = rig.vibration_state("pitch")
    >>> spec["frequency_hz"], spec["damping"], spec["outputs"]
    (8.0, 0.02, {'theta': 'angle', 'q': 'rate'})
    """
    _check_axis(axis)
    ax = RIG_AXES[axis]
    return {"frequency_hz": float(hawk.VIBRATION_FREQUENCY_HZ), "damping": VIBRATION_DAMPING,
            "outputs": {ax["attitude"]: "angle", ax["rate"]: "rate"},
            "estimate_frequency": bool(estimate_frequency),
            "estimate_damping": bool(estimate_damping), "name": "vib"}


# ---------------------------------------------------------------------------
# truth and servo
# ---------------------------------------------------------------------------

def rig_servo():
    """The rig's servo: the paper's Eq. 13 dynamics, unit linkage gain, with limits.

    The paper states that position and rate limits were accounted for but
    not their values; the rig uses +-25 deg and 300 deg/s, typical of the
    miniature RC servos of Fig. 3b. They do not bind at the default
    amplitudes.

    Returns
    -------
    sidlib.actuator.Servo
    """
    return actuator.Servo(wn_rad_s=actuator.PAPER_SERVO.wn_rad_s,
                          zeta=actuator.PAPER_SERVO.zeta, gain=1.0,
                          rate_limit_dps=300.0, position_limit_deg=25.0)


def truth_model(axis, airspeed_mps=None):
    """Truth rig model of ``axis``: Table 2 values, kinematically consistent.

    On the rig ``w = V theta`` and ``v = -V psi`` with V the tunnel speed, so
    ``w' = V q`` holds only when the model's ``V_T`` *is* the tunnel speed.
    The truth therefore flies each pitch (yaw) run at a tunnel speed equal
    to Table 2's ``V_T`` of that axis (29.0356 m/s, 30.5353 m/s; nominal
    30 m/s), so that the kinematics ``theta' = q``, ``psi' = r`` (Eqs. 10-11)
    hold exactly, the compatibility check can recover Table 1 and an
    estimator that takes the airspeed from the sidecar recovers Table 2.

    Parameters
    ----------
    axis : {"pitch", "yaw", "roll"}
    airspeed_mps : float, m/s, optional
        Tunnel speed of the run; default Table 2's ``V_T`` of ``axis``
        (30 m/s for roll). A pitch or yaw model flown off-axis in a run at
        another speed gets ``V_T`` equal to that speed.

    Returns
    -------
    sidlib.models.LinearModel
    """
    _check_axis(axis)
    values = dict(hawk.TABLE2_ESTIMATES[axis])
    if axis == "roll":
        return models.rig_model("roll").with_values(**values)
    if airspeed_mps is None:
        airspeed_mps = values["V_T"]
    values["V_T"] = float(airspeed_mps)
    return models.rig_model(axis, airspeed_mps=float(airspeed_mps)).with_values(**values)


def _model_airspeed(model, axis):
    """Tunnel speed a pitch/yaw model's output ``theta = w/V`` encodes, m/s."""
    if axis == "roll":
        return None
    A, B, C, D = model.matrices()
    i_rate, i_att = _model_indices(model, axis)
    return 1.0 / float(np.max(np.abs(C[i_att])))


def _run_models(axis, truth):
    """Truth models of the three axes for a run driven on ``axis``, and the airspeed."""
    _check_axis(axis)
    if isinstance(truth, dict):
        given = dict(truth)
    elif truth is not None:
        given = {axis: truth}
    else:
        given = {}
    driven = given.get(axis)
    driven = _default_truth(axis, None) if driven is None else driven
    v = hawk.AIRSPEED_MPS if axis == "roll" else float(f"{_model_airspeed(driven, axis):.10g}")
    out = {}
    for a in RIG_AXES:
        if a == axis:
            out[a] = driven
        elif given.get(a) is not None:
            out[a] = given[a]
        else:
            out[a] = _default_truth(a, None if a == "roll" else v)
    return out, float(v)


@functools.lru_cache(maxsize=16)
def _default_truth(axis, airspeed_mps):
    """:func:`truth_model`, built once per axis and speed.

    Issue 12: every run of a campaign built its three models anew.  Shared:
    the rig only reads its models (matrices, values, delays); a caller gets
    its own from :func:`truth_model`.
    """
    return truth_model(axis, airspeed_mps)


def _check_axis(axis):
    if axis not in RIG_AXES:
        raise ModelError(f"unknown rig axis {axis!r} (one of {', '.join(RIG_AXES)})")


def _model_indices(model, axis):
    """State / output indices of the rate and attitude of a rig model."""
    info = RIG_AXES[axis]
    try:
        i_rate = list(model.outputs).index(info["rate"])
        i_att = list(model.outputs).index(info["attitude"])
    except ValueError:
        raise ModelError(f"truth model for {axis} must output {info['rate']!r} and "
                         f"{info['attitude']!r}, has {list(model.outputs)}") from None
    return i_rate, i_att


def _air_state(model, axis):
    """Index of the air-velocity state (``w``, ``v``) of a pitch/yaw model, else None."""
    air = {"pitch": "w", "yaw": "v"}.get(axis)
    states = list(model.states)
    return states.index(air) if air in states else None


def _gust_column(model, axis, A):
    """Column through which this axis's gust enters ``x' = A x + ...``."""
    states = list(model.states)
    air = {"pitch": "w", "yaw": "v", "roll": "p"}[axis]
    rate = RIG_AXES[axis]["rate"]
    g = np.zeros(A.shape[0])
    if air in states and rate in states:
        i, j = states.index(rate), states.index(air)
        g[i] = A[i, j] * (-1.0 if axis == "roll" else 1.0)
    return g


# ---------------------------------------------------------------------------
# flying
# ---------------------------------------------------------------------------

@dataclass(frozen=True)
class RigFlight:
    """Everything one flight of the virtual rig produced (SI units).

    Attributes
    ----------
    axis : str
        Driven axis.
    airspeed_mps : float, m/s
        Tunnel speed of the run.
    t_s : ndarray (n,), s
        Sample times.
    command_rad : ndarray (n,), rad
        Logged command of the driven surface.
    deflection_rad : ndarray (n,), rad
        Servo output (before the transmission delay).
    true_rates_rad_s, true_attitudes_rad : ndarray (3, n)
        True ``p, q, r`` [rad/s] and ``phi, theta, psi`` [rad], vibration
        included (what the IMU senses).
    rates_rad_s, attitudes_rad : ndarray (3, n)
        Measured gyros and attitudes.
    rig_stop : dict
        Axis -> number of output samples at a rig stop.
    """

    axis: str
    airspeed_mps: float
    t_s: np.ndarray
    command_rad: np.ndarray
    deflection_rad: np.ndarray
    true_rates_rad_s: np.ndarray
    true_attitudes_rad: np.ndarray
    rates_rad_s: np.ndarray
    attitudes_rad: np.ndarray
    rig_stop: dict


def _held_on_grid(cmd, dt, tf, tau):
    """A held (ZOH) command delayed by ``tau``, as cell averages on the fine grid ``tf``.

    Sample ``k`` holds over ``[k dt + tau, (k+1) dt + tau)``; ``cmd[0]`` before.
    Each fine value is the mean of the staircase over its cell
    ``[tf - h/2, tf + h/2)``, so that the linear interpolation between fine
    values (how :meth:`sidlib.actuator.Servo.simulate` reads its input)
    puts every step edge at its exact time, also between fine points.
    """
    n = cmd.size
    h = float(tf[1] - tf[0])
    C = np.concatenate([[0.0], np.cumsum(cmd * dt)])

    def integral(s):                 # int_tau^s of the staircase
        x = (s - tau) / dt
        m = np.clip(np.floor(x).astype(int), 0, n - 1)
        return np.where(x <= 0.0, cmd[0] * (s - tau), C[m] + (x - m) * dt * cmd[m])

    return (integral(tf + 0.5 * h) - integral(tf - 0.5 * h)) / h


def _simulate_axis(model, u_fine, gust_fine, dtf, *, limit_rad, axis, friction_rad_s2=0.0,
                   stiffness_alpha2=0.0, every=1):
    """Simulate one rig axis on the fine grid, with its stops and model error.

    Each fine step is propagated exactly (matrix exponential) with the input
    held at its mid-interval value (the mean of the two end samples), which
    removes the half-step lag of a plain zero-order hold. The model error
    (module notes: gimbal friction ``friction_rad_s2``, stiffness growing
    with the square of the attitude ``stiffness_alpha2``) is an extra
    angular acceleration of the rate state, evaluated at the start of each
    fine step and held over it (explicit, 1 ms steps); with both zero the
    loop is the exact linear one.

    Returns (rate, attitude, n_stop): the outputs at every ``every``-th
    fine sample (``every=1``: the fine grid), ``n_stop`` counted on the fine grid.
    """
    A, B, C, D = (np.asarray(M, dtype=float) for M in model.matrices())
    nx = A.shape[0]
    g = _gust_column(model, axis, A)
    Bu = np.column_stack([B[:, 0], g])
    Ad, Bd, _ = models.discretise(A, Bu, dtf, "zoh", cache=True)    # the same in every run
    U = np.vstack([u_fine, gust_fine])
    U = np.concatenate([0.5 * (U[:, :-1] + U[:, 1:]), U[:, -1:]], axis=1)
    drive = Bd @ U                                   # (nx, N): step k -> k + 1
    i_rate, i_att = _model_indices(model, axis)
    c_att = C[i_att]
    j_att = int(np.argmax(np.abs(c_att)))
    j_rate = int(np.argmax(np.abs(C[i_rate])))
    n = u_fine.size
    x = np.zeros((n, nx))
    xk = np.zeros(nx)
    n_stop = 0
    lim = None if limit_rad is None else limit_rad / abs(c_att[j_att])
    drive_t = drive.T
    rough = bool(friction_rad_s2) or bool(stiffness_alpha2)
    if rough:
        j_air = _air_state(model, axis)
        k_stiff = 0.0 if j_air is None else float(stiffness_alpha2) * A[j_rate, j_air]
        b_acc = models.discretise(A, np.eye(nx)[:, [j_rate]], dtf, "zoh", cache=True)[1][:, 0]
        c_rate, c_att_j = C[i_rate, j_rate], c_att[j_att]
    k0 = 1
    if not rough:
        # linear unless the stop binds: the exact recursion as one vectorised scan
        # (models.propagate), checked afterwards; the loop below only from the first
        # sample past the stop
        x = models.propagate(Ad[None], drive_t[None, :-1], xk[None])[0]
        if lim is None:
            k0 = n
        else:
            over = np.nonzero(np.abs(x[:, j_att]) > lim)[0]
            k0 = int(over[0]) if over.size else n
            xk = x[k0 - 1].copy()
    for k in range(k0, n):
        xk = Ad @ xk + drive_t[k - 1]
        if rough:
            # Coulomb friction of the gimbal (smoothed over +-_FRICTION_RATE_RAD_S)
            # and the attitude-squared growth of the stiffness m_w (n_v)
            acc = -friction_rad_s2 * math.tanh(c_rate * x[k - 1, j_rate] / _FRICTION_RATE_RAD_S)
            if k_stiff:
                acc += k_stiff * x[k - 1, j_air] * (c_att_j * x[k - 1, j_att]) ** 2
            xk = xk + b_acc * (acc / c_rate)
        if lim is not None and abs(xk[j_att]) > lim:
            # an inelastic stop: the attitude stays at the limit and the rate
            # driving into it is taken out
            s = math.copysign(1.0, xk[j_att])
            xk[j_att] = s * lim
            if np.sign(C[i_rate, j_rate] * xk[j_rate]) == s * np.sign(c_att[j_att]):
                xk[j_rate] = 0.0
            n_stop += 1
        x[k] = xk
    # only the two outputs the rig reads, only at the samples it keeps (issue 12: the
    # whole output on the fine grid was ten times the rows and all the columns);
    # each value is the same dot product as before
    rows = [i_rate, i_att]
    y = x[::every] @ C[rows].T + np.outer(u_fine[::every], D[rows, 0])
    return y[:, 0], y[:, 1], n_stop


# The rig's discretisations (servo, axis dynamics) stay scipy's Pade expm, which the
# committed campaigns were made with: numpy's eigendecomposition path (what sidlib
# estimate uses, issue 12) differs by rounding, and they must regenerate bit for bit.
@models.scipy_expm()
def fly(axis, command_rad, *, seed=0, imu=None, servo=None, truth=None, vibration=True,
        turbulence_intensity=0.0, background=True, friction_dps2=0.0, stiffness_alpha2=0.0,
        sample_rate_hz=hawk.IMU_SAMPLE_RATE_HZ):
    """Fly the virtual rig with a logged command sequence.

    Parameters
    ----------
    axis : {"pitch", "yaw", "roll"}
        The driven axis (its surface gets the command).
    command_rad : array_like (n,), rad
        The command at each sample, held until the next (zero-order hold).
    seed : int
        Seeds every noise source (see module notes).
    imu : IMU, optional
        Sensor model; :class:`IMU` () by default.
    servo : sidlib.actuator.Servo, optional
        Servo and linkage; :func:`rig_servo` by default.
    truth : LinearModel or dict of axis to LinearModel, optional
        Truth model(s); :func:`truth_model` of each axis by default. A single
        model is the driven axis's. The model's delay parameter is the
        transmission delay.
    vibration : bool or float
        8 Hz rig vibration on (True), off (False/0), or scaled by a factor.
    turbulence_intensity : float
        Tunnel turbulence sigma/V; 0 (default) switches it off.
    background : bool
        Small random motion of the axes not driven (module notes).
    friction_dps2 : float or dict, deg/s²
        Coulomb friction of the gimbal axes as an angular deceleration
        (friction torque over inertia), one value for all axes or a dict
        ``{"pitch": ..., "yaw": ..., "roll": ...}`` (missing axes none);
        0 (default) switches it off (module notes, model error).
    stiffness_alpha2 : float, 1/rad²
        Growth of the aerodynamic stiffness with the square of the
        attitude: ``m_w -> m_w (1 + k theta**2)``, ``n_v -> n_v (1 + k psi**2)``;
        0 (default) switches it off.
    sample_rate_hz : float, Hz
        Output sample rate (the IMU's).

    Returns
    -------
    RigFlight

    Warns
    -----
    SaturationWarning
        When the model reaches a rig stop (+-30 deg roll or pitch; the
        attitude is held there) or a gyro saturates.
    """
    _check_axis(axis)
    imu = IMU(sample_rate_hz=sample_rate_hz) if imu is None else imu
    if imu.sample_rate_hz != sample_rate_hz:
        raise ModelError(f"imu.sample_rate_hz {imu.sample_rate_hz:g} Hz differs from "
                         f"sample_rate_hz {sample_rate_hz:g} Hz")
    servo = rig_servo() if servo is None else servo
    cmd = np.asarray(command_rad, dtype=float)
    n = cmd.size
    dt = 1.0 / sample_rate_hz
    dtf = dt / _OVERSAMPLE
    nf = n * _OVERSAMPLE
    tf = np.arange(nf) * dtf
    models, airspeed = _run_models(axis, truth)
    rng_gyro, rng_att, rng_vib, rng_turb, rng_bg = (
        np.random.default_rng(s) for s in np.random.SeedSequence(seed).spawn(5))

    # command -> delay -> servo on the fine grid; sample k is held over
    # [t_k + tau, t_k+1 + tau) (zero-order hold), the trim value before
    t = np.arange(n) * dt
    tau = float(np.asarray(models[axis].delays_s())[0])
    u_drive = np.asarray(servo.simulate(tf, _held_on_grid(cmd, dt, tf, tau)), dtype=float)
    deflection = np.asarray(servo.simulate(tf, _held_on_grid(cmd, dt, tf, 0.0)),
                            dtype=float)[::_OVERSAMPLE]

    friction = _per_axis("friction_dps2", friction_dps2)
    stiffness_alpha2 = _arg("stiffness_alpha2", stiffness_alpha2, "1/rad²", least=0.0, most=1e4)
    gusts = (turbulence(nf, dtf, intensity=turbulence_intensity,
                        airspeed_mps=airspeed, rng=rng_turb)
             if turbulence_intensity else None)
    bg_rngs = rng_bg.spawn(3)
    rates = np.zeros((3, n))
    atts = np.zeros((3, n))
    stops = {}
    for row, a in enumerate(_AXIS_ORDER):
        if a == axis:
            u = u_drive
        elif background:
            u = gauss_markov(nf, dtf, rms=math.radians(BACKGROUND_RMS_DEG[a]),
                             time_constant_s=BACKGROUND_TIME_S, rng=bg_rngs[row])
        else:
            u = np.zeros(nf)
        gust = (np.zeros(nf) if gusts is None
                else gusts[{"pitch": "w_g", "yaw": "v_g", "roll": "p_g"}[a]])
        limit = None if a == "yaw" else math.radians(hawk.RIG_LIMIT_DEG)
        rate, att, n_stop = _simulate_axis(
            models[a], u, gust, dtf, limit_rad=limit, axis=a,
            friction_rad_s2=math.radians(friction[a]), stiffness_alpha2=stiffness_alpha2,
            every=_OVERSAMPLE)
        rates[row] = rate
        atts[row] = att
        if n_stop:
            stops[a] = int(np.count_nonzero(
                np.abs(atts[row]) >= math.radians(hawk.RIG_LIMIT_DEG) * (1 - 1e-9)))
            warnings.warn(f"rig stop: the model reached ±{hawk.RIG_LIMIT_DEG:g} deg in {a} "
                          f"({stops[a]} samples held at the stop); reduce the amplitude",
                          SaturationWarning, stacklevel=2)

    if vibration:
        scale = 1.0 if vibration is True else float(vibration)
        vib_rngs = rng_vib.spawn(3)
        for row, att_name in enumerate(ATTITUDE_COLUMNS):
            ang, rate = rig_vibration(n, dt, rms_rad=scale * math.radians(
                VIBRATION_RMS_DEG[att_name]), rng=vib_rngs[row])
            atts[row] += ang
            rates[row] += rate

    noise = imu.gyro_noise(n, rng_gyro)
    meas_rates = imu.measure_rates(rates, noise_rad_s=noise)
    n_sat = np.count_nonzero(np.abs(meas_rates) >= math.radians(imu.gyro_range_dps) * (1 - 1e-9))
    if n_sat:
        warnings.warn(f"{n_sat} gyro sample(s) saturated at ±{imu.gyro_range_dps:g} deg/s",
                      SaturationWarning, stacklevel=2)
    meas_atts = imu.measure_attitudes(atts, noise_rad_s=noise, rng=rng_att)
    return RigFlight(axis=axis, airspeed_mps=airspeed, t_s=t, command_rad=cmd,
                     deflection_rad=deflection, true_rates_rad_s=rates,
                     true_attitudes_rad=atts, rates_rad_s=meas_rates,
                     attitudes_rad=meas_atts, rig_stop=stops)


def _per_axis(name, value):
    """A non-negative value per rig axis, deg/s² (scalar for all, or a dict)."""
    if isinstance(value, dict):
        unknown = set(value) - set(RIG_AXES)
        if unknown:
            raise InputError(f"{name}: unknown rig axis {sorted(unknown)} "
                             f"(one of {', '.join(RIG_AXES)})")
        return {a: _arg(f"{name}[{a}]", value.get(a, 0.0), "deg/s²", least=0.0, most=1e4)
                for a in RIG_AXES}
    v = _arg(name, value, "deg/s²", least=0.0, most=1e4)
    return {a: v for a in RIG_AXES}


def shape_stem(shape):
    """File-stem form of an input shape: ``"3-2-1-1"`` -> ``"3211"``.

    Parameters
    ----------
    shape : str or sequence of int
        A named shape or signed pulse multiples (negative written ``m``).

    Returns
    -------
    str

    Examples
    --------
    >>> shape_stem("3-2-1-1"), shape_stem("doublet"), shape_stem([3, -2, 1, -1])
    ('3211', 'doublet', '3m21m1')
    """
    if isinstance(shape, str):
        return shape.replace("-", "")
    return "".join(str(int(s)).replace("-", "m") for s in shape)


def _shape_label(shape):
    return shape if isinstance(shape, str) else [int(s) for s in shape]


def _default_amplitude(axis, shape):
    table = DEFAULT_AMPLITUDE_DEG[axis]
    key = shape if isinstance(shape, str) else None
    return table.get(key, table[None])


@single_blas_thread
def simulate_maneuver(axis, shape, *, pulse_width_s=None, amplitude_deg=None,
                      duration_s=None, seed=0, imu=None, servo=None, truth=None,
                      vibration=True, turbulence_intensity=0.0, background=True,
                      friction_dps2=0.0, stiffness_alpha2=0.0,
                      sample_rate_hz=hawk.IMU_SAMPLE_RATE_HZ, start_s=1.0, name=None):
    """Fly one multistep maneuver on the virtual rig.

    Parameters
    ----------
    axis : {"pitch", "yaw", "roll"}
        Elevator, rudder or aileron input.
    shape : str or sequence of int
        ``"doublet"``, ``"3-2-1-1"``, ``"1-1-2-3"``, ``"1-1-2"`` or signed
        pulse multiples (see :func:`sidlib.inputs.multistep`).
    pulse_width_s : float, s, optional
        Pulse width; the paper's by default (0.3 s elevator and rudder,
        0.15 s aileron).
    amplitude_deg : float, deg, optional
        Command amplitude; :data:`DEFAULT_AMPLITUDE_DEG` by default.
    duration_s : float, s, optional
        Record length; 12 s by default (longer if the input needs it).
    seed : int
        Seed of every random source; the same seed gives the same maneuver
        bit for bit.
    imu, servo, truth, vibration, turbulence_intensity, background
        See :func:`fly`.
    friction_dps2, stiffness_alpha2
        Model error of the rig, off by default; see :func:`fly`. When on,
        the sidecar's ``truth.rig.model_error`` records it.
    sample_rate_hz : float, Hz
    start_s : float, s
        Time at which the input starts.
    name : str, optional
        Maneuver name (file stem); ``"{axis}_{shape}"`` by default.

    Returns
    -------
    sidlib.io.Maneuver
        Columns ``{surface}_cmd, p, q, r, phi, theta, psi`` in SI; the
        sidecar holds ``axis``, ``airspeed_mps``, ``sample_rate_hz``,
        ``gyro_range_dps``, ``actuator``, ``input`` and ``truth`` (model
        parameters, gyro errors, seed, noise levels).

    Raises
    ------
    InputError
        For a number that is not finite or out of range: ``pulse_width_s``
        (0, 60] s, ``amplitude_deg`` (0, 90] deg (the sign pattern comes
        from ``shape``), ``turbulence_intensity`` [0, 1], ``duration_s``
        (0, 3600] s and long enough for the input, ``sample_rate_hz``,
        ``start_s`` >= 0, a negative ``seed``.

    Examples
    --------
    >>> m = simulate_maneuver("pitch", "3-2-1-1", seed=0)
    >>> m.meta["input"]["shape"], m.truth["m_w"], m.airspeed_mps
    ('3-2-1-1', -1.7897, 29.0356)
    >>> print(f"{np.rad2deg(np.abs(m['theta']).max()):.1f} deg")
    4.2 deg
    """

    _check_axis(axis)
    info = RIG_AXES[axis]
    pw = hawk.PULSE_WIDTH_S[axis] if pulse_width_s is None else _arg(
        "pulse_width_s", pulse_width_s, "s", above=0.0, most=60.0)
    amp = _default_amplitude(axis, shape) if amplitude_deg is None else _arg(
        "amplitude_deg", amplitude_deg, "deg", above=0.0, most=90.0)
    turbulence_intensity = _arg("turbulence_intensity", turbulence_intensity, "",
                                least=0.0, most=1.0)
    sample_rate_hz = _arg("sample_rate_hz", sample_rate_hz, "Hz", above=0.0, most=1e5)
    start_s = _arg("start_s", start_s, "s", least=0.0, most=3600.0)
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0:
        raise InputError(f"seed must be a non-negative integer, got {seed!r}")
    need = start_s + multistep_duration_s(shape, pw) + 2.0
    if duration_s is None:
        duration_s = max(DEFAULT_DURATION_S, math.ceil(need))
    duration_s = _arg("duration_s", duration_s, "s", above=0.0, most=3600.0)
    if duration_s < need - 2.0:
        raise InputError(f"duration_s {duration_s:g} s cuts the input off (it ends at "
                         f"{need - 2.0:g} s; give at least {math.ceil(need):g} s)")
    if duration_s * sample_rate_hz > _MAX_SAMPLES:
        raise InputError(f"{duration_s:g} s at {sample_rate_hz:g} Hz is more than "
                         f"{_MAX_SAMPLES:g} samples")
    n = int(round(duration_s * sample_rate_hz))
    t = np.arange(n) / sample_rate_hz
    cmd = np.deg2rad(multistep(shape, t, pulse_width_s=pw, amplitude=amp, start_s=start_s))
    imu = IMU(sample_rate_hz=sample_rate_hz) if imu is None else imu
    servo = rig_servo() if servo is None else servo
    models, airspeed = _run_models(axis, truth)
    flight = fly(axis, cmd, seed=seed, imu=imu, servo=servo, truth=models,
                 vibration=vibration, turbulence_intensity=turbulence_intensity,
                 background=background, friction_dps2=friction_dps2,
                 stiffness_alpha2=stiffness_alpha2, sample_rate_hz=sample_rate_hz)
    cols = {f"{info['surface']}_cmd": cmd}
    for i, g in enumerate(GYRO_COLUMNS):
        cols[g] = flight.rates_rad_s[i]
    for i, a in enumerate(ATTITUDE_COLUMNS):
        cols[a] = flight.attitudes_rad[i]

    params = {k: float(v) for k, v in models[axis].values().items()}
    truth_meta = dict(params)
    truth_meta.update({k: float(imu.gyro_errors.get(k, 0.0)) for k in hawk.TABLE1_GYRO_ERRORS})
    vib = 0.0 if not vibration else (1.0 if vibration is True else float(vibration))
    truth_meta.update({
        "model": axis,
        "seed": int(seed),
        "off_axis": {a: {k: float(v) for k, v in models[a].values().items()}
                     for a in RIG_AXES if a != axis},
        "sensor": imu.to_metadata(),
        "rig": {
            "vibration_frequency_hz": hawk.VIBRATION_FREQUENCY_HZ if vib else None,
            "vibration_damping": VIBRATION_DAMPING,
            "vibration_rms_deg": {k: v * vib for k, v in VIBRATION_RMS_DEG.items()},
            "turbulence_intensity": float(turbulence_intensity),
            "turbulence_scale_m": TURBULENCE_SCALE_M,
            "background_rms_deg": ({a: BACKGROUND_RMS_DEG[a] for a in RIG_AXES if a != axis}
                                   if background else {}),
            "background_time_s": BACKGROUND_TIME_S,
            "rig_limit_deg": hawk.RIG_LIMIT_DEG,
            "rig_stop_samples": dict(flight.rig_stop),
            "integration_step_s": 1.0 / (sample_rate_hz * _OVERSAMPLE),
        },
        "simulated_by": "sidlib.rig.simulate_maneuver (virtual rig)",
    })
    friction = _per_axis("friction_dps2", friction_dps2)
    if any(friction.values()) or stiffness_alpha2:
        # recorded only when on, so the quiet campaign's sidecars stay as they were
        truth_meta["rig"]["model_error"] = {
            "coulomb_friction_dps2": friction,
            "friction_smoothing_dps": math.degrees(_FRICTION_RATE_RAD_S),
            "stiffness_alpha2_per_rad2": float(stiffness_alpha2),
            "note": "not in the identified model: the truth values above are those of "
                    "the linear part",
        }
    input_meta = {"shape": _shape_label(shape), "pulse_width_s": pw, "amplitude_deg": amp,
                  "surface": info["surface"], "start_s": float(start_s)}
    return Maneuver.from_arrays(
        t, cols, axis=axis, airspeed_mps=airspeed, airspeed_nominal_mps=hawk.AIRSPEED_MPS,
        name=name or f"{axis}_{shape_stem(shape)}",
        gyro_range_dps=float(imu.gyro_range_dps), actuator=_servo_meta(servo),
        input=input_meta, truth=truth_meta)


#: Most samples one simulated maneuver may have (about 28 h at 100 Hz).
_MAX_SAMPLES = 1e7


def _arg(name, value, unit, *, above=None, least=None, most=None):
    """A finite float within bounds, or an InputError naming the argument."""
    # argument checks of simulate_maneuver: one place, one message shape
    try:
        v = float(value)
    except (TypeError, ValueError, OverflowError):
        raise InputError(f"{name} must be a number{f' [{unit}]' if unit else ''}, "
                         f"got {value!r}") from None
    u = f" {unit}" if unit else ""
    if not math.isfinite(v):
        raise InputError(f"{name} must be finite, got {v}")
    if above is not None and v <= above:
        raise InputError(f"{name} must be above {above:g}{u}, got {v:g}")
    if least is not None and v < least:
        raise InputError(f"{name} must be at least {least:g}{u}, got {v:g}")
    if most is not None and v > most:
        raise InputError(f"{name} must be at most {most:g}{u}, got {v:g}")
    return v


def _servo_meta(servo):
    meta = servo.to_metadata() if hasattr(servo, "to_metadata") else {}
    return {k: (None if v is None else float(v)) for k, v in meta.items()}


# ---------------------------------------------------------------------------
# bench and campaign
# ---------------------------------------------------------------------------

@models.scipy_expm()                     # bit for bit the committed bench runs (see fly)
def simulate_bench_sweeps(n_runs=_N_BENCH, *, seed=0, servo=None, **kwargs):
    """Repeat frequency-sweep runs of the rig's servo on the bench.

    Thin wrapper over :func:`sidlib.bench.bench_sweep` with the rig's
    servo (:func:`rig_servo`, limits included) and the campaign's names.

    Parameters
    ----------
    n_runs : int
        Number of repeat runs (the paper used "a number of repeat runs").
    seed : int
        Seed of the bench runs' measurement noise (``1000 * seed + 100`` is
        passed on, so the bench and the maneuvers of a campaign never share
        a stream).
    servo : sidlib.actuator.Servo, optional
    **kwargs
        Passed to :func:`sidlib.bench.bench_sweep` (``f0_hz``, ``f1_hz``,
        ``duration_s``, ``amplitude_deg``, ``noise_deg`` ...).

    Returns
    -------
    list of sidlib.io.Maneuver
        Axis ``bench``: columns ``eta_cmd`` (command) and ``eta`` (measured
        servo position), named ``bench_sweep_1`` ...
    """
    servo = rig_servo() if servo is None else servo
    runs = bench.bench_sweep(servo, seed=1000 * int(seed) + 100, repeats=int(n_runs),
                                **kwargs)
    out = []
    for i, m in enumerate(runs):
        m = m.copy()
        m.name = f"bench_sweep_{i + 1}"
        out.append(m)
    return out


def simulate_campaign(name="hawk", out_dir="data/hawk", *, seed=0, overwrite=False):
    """Fly and write a whole campaign (the Hawk campaign of the book).

    Maneuver ``i`` of the campaign (in :data:`HAWK_CAMPAIGN` order) uses seed
    ``1000 * seed + i``; the bench runs (:func:`simulate_bench_sweeps`) use
    ``1000 * seed + 100``. The CSVs carry six decimals (deg, deg/s, s).

    Parameters
    ----------
    name : str
        Campaign name: ``"hawk"`` (the quiet rig) or ``"hawk_rough"`` (the
        same maneuvers on the rough rig, :data:`ROUGH_RIG`).
    out_dir : str or path-like
        Folder to write into (created).
    seed : int
        Campaign seed.
    overwrite : bool
        Replace existing files.

    Returns
    -------
    list of pathlib.Path
        The CSV and JSON files written, in order.

    Raises
    ------
    SidlibError
        For an unknown campaign name.
    """
    if name not in _CAMPAIGNS:
        raise SidlibError(f"unknown campaign {name!r} (known: {', '.join(_CAMPAIGNS)})")
    out = pathlib.Path(out_dir)
    paths = []
    runs, options = _CAMPAIGNS[name]
    for i, (stem, (axis, shape)) in enumerate(runs.items()):
        # "campaign" marks the paper's own campaigns: only their records get the
        # paper's reference columns (empirical estimates) beside a fit
        m = simulate_maneuver(axis, shape, seed=1000 * int(seed) + i, name=stem,
                              **options).copy(campaign=name)
        paths.extend(write_maneuver(m, out / f"{stem}.csv", overwrite=overwrite,
                                    float_format=_FLOAT_FORMAT))
    for m in simulate_bench_sweeps(seed=seed):
        m = m.copy(campaign=name)
        paths.extend(write_maneuver(m, out / f"{m.name}.csv", overwrite=overwrite,
                                    float_format=_FLOAT_FORMAT))
    return paths

