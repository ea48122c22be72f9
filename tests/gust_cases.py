"""Records of the rig models under a first-order gust (issue 13), shared by the test files.

The pitch, yaw and roll models (Eqs. 2-4) with a first-order Gauss-Markov gust
entering one state equation like a state (pitch ``q' += m_w w_g``, yaw
``r' += n_v v_g``, roll ``p' += l_p p_g``), 12 s at 100 Hz, a 3-2-1-1 through
the paper's servo and white measurement noise.  Used by the fdoe and tdoe
Monte Carlo tests (tests/test_estimation_montecarlo.py), by fem's
(tests/test_filter_error.py) and by benchmarks/fem_gust_montecarlo.py.
"""

import functools

import numpy as np

import sidlib as sid
from sidlib.estimation import simulate_linear_batch

__all__ = ["DT", "GUST_ENTRY", "NOISE_DEG", "gust_case", "gust_spec", "residual_covariance",
           "turbulent_records"]

DT = 0.01       # s
NOISE_DEG = (0.05, 0.35)   # white measurement noise of the attitude [deg] and the rate [deg/s]

#: case -> (model factory, row, col): the gust enters state ``row``'s equation like state ``col``.
GUST_ENTRY = {"pitch": (functools.partial(sid.models.pitch_model, 30.0), 1, 0),  # w_g: q' via m_w
              "yaw": (functools.partial(sid.models.yaw_model, 30.0), 1, 0),      # v_g: r' via n_v
              "roll": (sid.models.roll_model, 0, 0)}                          # p_g: p' via l_p


def turbulent_records(m, t, eta, rng, n, tc_s=0.3, gust_mps=0.4, row=1, col=0):
    """Responses with a first-order Gauss-Markov gust entering state ``row`` like state ``col``.

    The defaults are the pitch model's w_g entering q' via m_w; yaw's v_g via
    n_v is the same, roll's p_g via l_p is ``row=0, col=0``.  The gust starts
    at zero (``w_g(0) = 0``), rms ``gust_mps`` (state ``col``'s unit),
    correlation time ``tc_s`` [s]; measurement noise 0.05 deg and 0.35 deg/s.
    """
    etad = np.interp(t - m.delays_s()[0], t, eta)
    Y = _driven(m, t, etad, rng.normal(size=(n, t.size)), gust_mps, tc_s, row, col)
    return Y + rng.normal(size=Y.shape) * np.deg2rad(NOISE_DEG)[None, :, None]


def _driven(m, t, u, z, gust, tc_s, row, col):
    """Outputs (n, 2, N) of ``m`` driven by the input ``u`` (N,) and a gust per row of ``z``.

    ``z`` (n, N): the unit innovations of a first-order Gauss-Markov gust of
    rms ``gust`` and correlation time ``tc_s`` [s], starting at zero, that
    enters state ``row``'s equation like state ``col``."""
    A, B, C, _ = m.matrices()
    n = z.shape[0]
    a = np.exp(-DT / tc_s)
    e = z * gust * np.sqrt(1 - a * a)
    wg = np.zeros((n, t.size))
    for k in range(1, t.size):
        wg[:, k] = a * wg[:, k - 1] + e[:, k]
    bg = np.zeros((2, 1))
    bg[row, 0] = A[row, col]
    Bg = np.hstack([B, bg])
    U = np.stack([np.broadcast_to(u, (n, t.size)), wg], axis=1)
    return simulate_linear_batch(np.broadcast_to(A, (n, 2, 2)), np.broadcast_to(Bg, (n, 2, 2)),
                                 np.broadcast_to(C, (n, 2, 2)), np.zeros((n, 2, 2)), t, U)


def gust_case(case, n, seed, *, gust=0.4):
    """Rig model ``case``, its 3-2-1-1 input and ``n`` records with first-order gusts (0.5 s).

    ``gust`` is the gust's rms (m/s for pitch and yaw, rad/s for roll)."""
    make, row, col = GUST_ENTRY[case]
    m = make()
    t = np.arange(0, 12, DT)
    cmd = np.deg2rad(sid.inputs.multistep("3-2-1-1", t, pulse_width_s=0.3, amplitude=1.5))
    eta = sid.actuator.PAPER_SERVO.simulate(t, cmd)
    Z = turbulent_records(m, t, eta, np.random.default_rng(seed), n, tc_s=0.5, gust_mps=gust,
                          row=row, col=col)
    return m, t, eta, Z


def gust_spec(case, *, tau_s=0.5, estimate_tau=False):
    """``fem(gust_state=...)`` describing :func:`gust_case`'s gust of ``case``."""
    make, row, col = GUST_ENTRY[case]
    states = list(make().states)
    return {"g": {"enters": {states[row]: states[col]}, "tau_s": tau_s,
                  "estimate_tau": estimate_tau}}


def residual_covariance(case, *, gust=0.4, tc_s=0.5):
    """The exact covariance of :func:`gust_case`'s residuals at the truth, (2N, 2N).

    Outputs stacked output by output (``v.ravel()`` of a (2, N) residual):
    the gust's response, from rest, through the model, plus the white
    measurement noise."""
    make, row, col = GUST_ENTRY[case]
    m = make()
    t = np.arange(0, 12, DT)
    N = t.size
    # the response to a unit innovation at each sample, one record per sample
    L = _driven(m, t, np.zeros(N), np.eye(N), gust, tc_s, row, col)
    L = L.transpose(1, 2, 0).reshape(2 * N, N)
    return L @ L.T + np.diag(np.repeat(np.deg2rad(NOISE_DEG) ** 2, N))
