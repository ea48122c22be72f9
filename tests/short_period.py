"""A generic aircraft's short period for the tests of user records (no Hawk value in it).

States alpha [rad] and q [rad/s], elevator de [rad]; :data:`SP_TOML` is the model file a
user writes for it, :data:`TRUTH` the values the records are simulated with.
"""

import numpy as np
from scipy import signal

TRUTH = {"Za": -1.2, "Ma": -9.0, "Mq": -2.5, "Mde": -12.0, "Zde": -0.15}

SP_TOML = """name = "short_period"
kind = "state_space"
inputs = ["de"]
outputs = ["alpha", "q"]
states = ["alpha", "q"]
A = [["Za", 1.0], ["Ma", "Mq"]]
B = [["Zde"], ["Mde"]]
C = [[1, 0], [0, 1]]
[start]
Za = -1.0
Ma = -5.0
Mq = -1.0
Mde = -5.0
Zde = 0.0
"""


def response(t, de):
    """The states (alpha, q) for the elevator ``de`` [rad] at times ``t`` [s]: (N, 2)."""
    A = [[TRUTH["Za"], 1.0], [TRUTH["Ma"], TRUTH["Mq"]]]
    B = [[TRUTH["Zde"]], [TRUTH["Mde"]]]
    return signal.lsim((A, B, np.eye(2), np.zeros((2, 1))), de, t)[1]


def noisy_record(t, de, y, seed=0, **meta):
    """A generic record (Maneuver) of the elevator ``de`` [rad] and the states ``y`` (N, 2),
    alpha and q with white noise of 5e-4 rad and 1e-3 rad/s; ``meta`` goes to the sidecar."""
    import sidlib as sid
    rng = np.random.default_rng(seed)
    cols = {"de": de, "alpha": y[:, 0] + rng.normal(0, 5e-4, t.size),
            "q": y[:, 1] + rng.normal(0, 1e-3, t.size)}
    return sid.Maneuver.from_arrays(t, cols, inputs=["de"], outputs=["alpha", "q"],
                                    units={"de": "rad", "alpha": "rad", "q": "rad/s"}, **meta)


#: An unstable short period (Ma > 0: a real root of +0.48 1/s) for the feedback records.
UNSTABLE_TRUTH = dict(TRUTH, Ma=5.0)


def mirrored_3211(t, duration_s, amplitude):
    """A 3-2-1-1 of 0.5 s pulses of ``amplitude`` [rad] at 1 s, and its mirror at half the
    ``duration_s`` [s] record, on the times ``t`` [s]."""
    import sidlib as sid
    return (sid.inputs.multistep("3-2-1-1", t, pulse_width_s=0.5, amplitude=amplitude,
                                 start_s=1.0)
            - sid.inputs.multistep("3-2-1-1", t, pulse_width_s=0.5, amplitude=amplitude,
                                   start_s=1.0 + duration_s / 2))


def state_matrices(truth=TRUTH):
    """``A`` (2, 2) and ``B`` (2,) of the short period with the values ``truth``."""
    return (np.array([[truth["Za"], 1.0], [truth["Ma"], truth["Mq"]]]),
            np.array([truth["Zde"], truth["Mde"]]))


def feedback_record(seed, *, truth=UNSTABLE_TRUTH, gain=0.8, gust=0.02, duration_s=20.0,
                    amplitude=0.03):
    """A record of the short period flown under feedback, as an unstable aircraft is flown.

    The elevator is a 3-2-1-1 command (``amplitude`` rad at 1 s, its mirror
    at half the record) plus ``gain`` times the *measured* alpha [rad/rad],
    held between the 50 Hz samples (a digital controller); a white gust of
    ``gust`` rad/sqrt(s) drives alpha', and alpha and q carry the noise of
    :func:`noisy_record`.  The closed loop is stable and the record ends at
    rest; the open-loop model (``truth``) need not be.
    """
    import sidlib as sid
    from scipy.linalg import expm
    rng = np.random.default_rng(seed)
    dt = 0.02
    t = np.arange(0, duration_s, dt)
    cmd = mirrored_3211(t, duration_s, amplitude)
    A, B = state_matrices(truth)
    M = expm(np.block([[A, B[:, None]], [np.zeros((1, 3))]]) * dt)
    Phi, Gam = M[:2, :2], M[:2, 2]
    # the gust's exact discrete covariance over a sample (Van Loan 1978)
    V = expm(np.block([[-A, np.diag([gust ** 2, 0.0])], [np.zeros((2, 2)), A.T]]) * dt)
    Qd = V[2:, 2:].T @ V[:2, 2:]
    noise = rng.normal(0, 1, (t.size, 2)) * [5e-4, 1e-3]
    w = rng.multivariate_normal(np.zeros(2), (Qd + Qd.T) / 2, t.size, method="cholesky")
    x = np.zeros(2)
    Y = np.zeros((t.size, 2))
    de = np.zeros(t.size)
    for k in range(t.size):
        Y[k] = x + noise[k]
        de[k] = cmd[k] + gain * Y[k, 0]
        x = Phi @ x + Gam * de[k] + w[k]
    cols = {"de": de, "alpha": Y[:, 0], "q": Y[:, 1]}
    return sid.Maneuver.from_arrays(t, cols, inputs=["de"], outputs=["alpha", "q"],
                                    units={"de": "rad", "alpha": "rad", "q": "rad/s"},
                                    input={"start_s": 1.0})


def state_feedback_record(ma=6.0, gain=(-1.5, -0.3)):
    """Ma = ``ma`` (6: a root at +0.68 1/s) flown to rest by a feedback on the true states.

    The elevator is a 0.02 rad doublet at 1 s less ``gain`` (K, rad per rad and
    per rad/s) times the true alpha and q, ``de = cmd - K x``; no gust; alpha and
    q with 2e-4 rad and 4e-4 rad/s of noise (seed 0), 20 s at 50 Hz.
    """
    import sidlib as sid
    A = np.array([[TRUTH["Za"], 1.0], [ma, TRUTH["Mq"]]])
    B = np.array([[TRUTH["Zde"]], [TRUTH["Mde"]]])
    K = np.array([gain])
    t = np.arange(0, 20, 0.02)
    cmd = np.where((t >= 1) & (t < 2), 0.02, 0.0) - np.where((t >= 2) & (t < 3), 0.02, 0.0)
    x = signal.lsim((A - B @ K, B, np.eye(2), np.zeros((2, 1))), cmd, t)[2]
    rng = np.random.default_rng(0)
    return sid.Maneuver.from_arrays(
        t, {"de": cmd - (K @ x.T)[0], "alpha": x[:, 0] + rng.normal(0, 2e-4, t.size),
            "q": x[:, 1] + rng.normal(0, 4e-4, t.size)},
        inputs=["de"], outputs=["alpha", "q"], units={"de": "rad", "alpha": "rad", "q": "rad/s"},
        input={"start_s": 1.0})


def held_states(A, B, h, c):
    """States of ``x' = A x + B c`` from rest, ``c`` held over each step ``h`` [s]: (len(c), n)."""
    from scipy import linalg
    n = A.shape[0]
    M = linalg.expm(np.block([[A, B], [np.zeros((1, n + 1))]]) * h)
    return signal.dlsim((M[:n, :n], M[:n, n:], np.eye(n), np.zeros((n, 1)), h), c)[2]


def _servo_A_B(servo):
    w2, a1 = servo.coefficients
    return np.array([[0.0, 1.0], [-w2, -a1]]), np.array([[0.0], [w2 * servo.gain]])


def servo_course(servo, fs, cmd, k=64):
    """The exact course of ``servo`` (a ``sidlib.actuator.Servo``) from rest for the command
    ``cmd`` [rad] held between its samples at ``fs`` [Hz], on a grid ``k`` times finer:
    ``(d, h)``, the deflection [rad] at the fine points and their step [s]."""
    A, B = _servo_A_B(servo)
    d = held_states(A, B, 1.0 / (fs * k), np.repeat(cmd, k)[:(cmd.size - 1) * k + 1])[:, 0]
    return d, 1.0 / (fs * k)


def servo_record(fs, servo, seed=0, duration_s=12.0):
    """The short period through ``servo`` from a held command column ``de_cmd`` (a 3-2-1-1 of
    0.4 s pulses of 2 deg from 1 s, sampled at ``fs`` [Hz]), servo and aircraft propagated
    exactly with the command held, white noise as :func:`noisy_record`; the servo in the
    sidecar.  Returns the Maneuver and :func:`servo_course` of the command."""
    import sidlib as sid
    n = int(round(duration_s * fs))
    t = np.arange(n) / fs
    cmd = np.deg2rad(2.0) * sid.inputs.multistep("3-2-1-1", t, pulse_width_s=0.4, start_s=1.0)
    As, Bs = _servo_A_B(servo)
    A = np.zeros((4, 4))
    A[:2, :2] = As
    A[2:, 2:] = [[TRUTH["Za"], 1.0], [TRUTH["Ma"], TRUTH["Mq"]]]
    A[2:, 0] = TRUTH["Zde"], TRUTH["Mde"]
    X = held_states(A, np.vstack([Bs, np.zeros((2, 1))]), 1.0 / fs, cmd)
    rng = np.random.default_rng(seed)
    cols = {"de_cmd": cmd, "alpha": X[:, 2] + rng.normal(0, 5e-4, n),
            "q": X[:, 3] + rng.normal(0, 1e-3, n)}
    m = sid.Maneuver.from_arrays(t, cols, inputs=["de_cmd"], outputs=["alpha", "q"],
                                 units={"de_cmd": "rad", "alpha": "rad", "q": "rad/s"},
                                 input={"start_s": 1.0}, actuator=servo.to_metadata())
    return m, servo_course(servo, fs, cmd)
