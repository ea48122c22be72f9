"""The paper's facts about the 1/12-scale Hawk on the 4-DOF rig, in one place.

Plain data only (floats, tuples and dicts of them), each with the table,
equation or section of the paper it comes from.  This module imports nothing
from sidlib, so that :mod:`sidlib.models`, :mod:`sidlib.actuator` and
:mod:`sidlib.rig` can all build on it.  No default of a user-facing function
should read these numbers unless the function is *about* the paper (the
virtual rig, the book); a user's own record never inherits them silently.

Units: as the names say; gyro biases in rad/s; control derivatives per
*degree* of surface deflection, as the paper quotes them.

References
----------
.. [1] Pattinson, Lowenberg and Goman, "Characterizing stability and control
   of subscale aircraft from wind-tunnel dynamic motion", J. Aircraft (the
   paper in ``reference/``).

Examples
--------
>>> import sidlib as sid
>>> sid.hawk.TABLE2_ESTIMATES["pitch"]["m_eta"]
-2.1343
>>> sid.hawk.SERVO_WN2_RAD2_S2, sid.hawk.SERVO_2ZETA_WN_RAD_S
(482.657, 29.432)
"""

from __future__ import annotations

__all__ = [
    "TABLE1_GYRO_ERRORS",
    "TABLE1_STD_ERRORS",
    "TABLE2_ESTIMATES",
    "TABLE2_STD_ERRORS",
    "TABLE2_EMPIRICAL",
    "SERVO_WN2_RAD2_S2",
    "SERVO_2ZETA_WN_RAD_S",
    "RIG_LIMIT_DEG",
    "RIG_YAW_RANGE_DEG",
    "RIG_HEAVE_TRAVEL_M",
    "TUNNEL_SECTION_M",
    "TUNNEL_MAX_SPEED_MPS",
    "AIRSPEED_MPS",
    "ALPHA_DEG",
    "MODEL_SCALE",
    "MAX_SPAN_M",
    "IMU_GYRO_RANGE_DPS",
    "IMU_ACCEL_RANGE_G",
    "IMU_MAG_RANGE_GAUSS",
    "IMU_ADC_BITS",
    "IMU_SAMPLE_RATE_HZ",
    "PULSE_WIDTH_S",
    "RIGID_BODY_BAND_HZ",
    "VIBRATION_FREQUENCY_HZ",
    "CORRELATION_THRESHOLD",
]

# -- Table 1: gyro error parameters of Eq. 12 (Eqs. 24-26), output error -------

#: Table 1: scale factor errors lambda (-) and biases b (rad/s) of the gyros.
TABLE1_GYRO_ERRORS = {
    "lambda_p": 0.1254, "b_p": 0.0048,
    "lambda_q": 0.0273, "b_q": -0.0030,
    "lambda_r": -0.0723, "b_r": -0.0088,
}

#: Table 1: Cramer-Rao standard errors of the gyro errors (same keys and units).
TABLE1_STD_ERRORS = {
    "lambda_p": 1.34e-3, "b_p": 3.37e-4,
    "lambda_q": 2.49e-3, "b_q": 2.46e-4,
    "lambda_r": 5.41e-3, "b_r": 1.52e-4,
}

# -- Table 2: stability and control derivatives (frequency-domain output error) --

#: Table 2: estimates of the rig models' parameters (Eqs. 2-4), the truth of
#: the simulated campaign.  V_T m/s; m_w, n_v 1/(m s); m_q, n_r, l_p 1/s;
#: m_eta, n_zeta, l_xi rad/s^2 per deg; delays s.
TABLE2_ESTIMATES = {
    "pitch": {"V_T": 29.0356, "m_w": -1.7897, "m_q": -3.7925,
              "m_eta": -2.1343, "tau_eta": 0.3125},
    "yaw": {"V_T": 30.5353, "n_v": 0.8824, "n_r": -1.6654,
            "n_zeta": -0.6616, "tau_zeta": 0.2847},
    "roll": {"l_p": -3.7253, "l_xi": -4.3589, "tau_xi": 0.2009},
}

#: Table 2: Cramer-Rao standard errors of :data:`TABLE2_ESTIMATES` (same units).
TABLE2_STD_ERRORS = {
    "pitch": {"V_T": 0.2338, "m_w": 0.0829, "m_q": 0.4355,
              "m_eta": 0.1595, "tau_eta": 0.0067},
    "yaw": {"V_T": 0.2337, "n_v": 0.0289, "n_r": 0.1843,
            "n_zeta": 0.0377, "tau_zeta": 0.0061},
    "roll": {"l_p": 0.4921, "l_xi": 0.4742, "tau_xi": 0.0053},
}

#: Table 2: the "Empirical estimate" column (DATCOM-like analysis; no delays).
TABLE2_EMPIRICAL = {
    "pitch": {"V_T": 30.0, "m_w": -1.64, "m_q": -4.01, "m_eta": -2.60},
    "yaw": {"V_T": 30.0, "n_v": 1.28, "n_r": -1.53, "n_zeta": -0.67},
    "roll": {"l_p": -5.32, "l_xi": -3.43},
}

# -- Eq. 13: the servo, y/delta = 482.657 / (s^2 + 29.432 s + 482.657) ---------

#: Eq. 13: wn^2 of the servo, rad^2/s^2 (wn = 21.97 rad/s, "approximately 22").
SERVO_WN2_RAD2_S2 = 482.657
#: Eq. 13: 2 zeta wn of the servo, rad/s (zeta = 0.670).
SERVO_2ZETA_WN_RAD_S = 29.432

# -- Sec. II: rig and tunnel ---------------------------------------------------

#: Sec. II: rotation limits of the gimbal in roll and pitch, +- deg.
RIG_LIMIT_DEG = 30.0
#: Sec. II: yaw is unlimited, deg.
RIG_YAW_RANGE_DEG = 360.0
#: Sec. II: vertical (heave) travel along the rod, approximately, m.
RIG_HEAVE_TRAVEL_M = 0.75
#: Sec. II: open working section of the tunnel, width x height, m.
TUNNEL_SECTION_M = (1.5, 1.1)
#: Sec. II: maximum tunnel speed, m/s.
TUNNEL_MAX_SPEED_MPS = 40.0
#: Sec. II: largest wing span the rig takes, approximately, m.
MAX_SPAN_M = 0.9
#: Sec. VI: the model is one-twelfth scale.
MODEL_SCALE = 1.0 / 12.0
#: Sec. VI: tunnel speed of all the tests, m/s.
AIRSPEED_MPS = 30.0
#: Sec. VI: angle of attack of all the tests, deg.
ALPHA_DEG = 0.0

# -- Sec. III: the IMU ---------------------------------------------------------

#: Sec. III: gyro range, +- deg/s.
IMU_GYRO_RANGE_DPS = 150.0
#: Sec. III: accelerometer range, +- g.
IMU_ACCEL_RANGE_G = 2.0
#: Sec. III: magnetometer range, +- gauss.
IMU_MAG_RANGE_GAUSS = 2.0
#: Sec. III: analog-to-digital conversion, bits.
IMU_ADC_BITS = 16
#: Sec. III: maximum sample rate, Hz.
IMU_SAMPLE_RATE_HZ = 100.0

# -- Sec. VI: inputs and analysis ----------------------------------------------

#: Sec. VI.A: pulse widths by axis, s (elevator and rudder 0.3, aileron 0.15).
PULSE_WIDTH_S = {"pitch": 0.3, "yaw": 0.3, "roll": 0.15}
#: Sec. VI.C, Fig. 6: rigid-body content lies below 3 Hz, Hz.
RIGID_BODY_BAND_HZ = 3.0
#: Sec. VI.C, Fig. 6: the rig's structural vibration peak, Hz.
VIBRATION_FREQUENCY_HZ = 8.0
#: Sec. VII, Tables 3-5: pairwise correlations above this are flagged.
CORRELATION_THRESHOLD = 0.9
