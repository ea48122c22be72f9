"""A rig record fitted without the compatibility check says when its gyro's scale is off.

The paper checks the gyros against the attitudes first; skipped, a 2.7 % pitch
gyro scale error moved V_T by 11 standard errors and m_w by 8 (fdoe), silently.
"""

import warnings

import numpy as np
import pytest

import sidlib as sid
from sidlib.estimation.common import GYRO_SCALE_LIMIT, gyro_scale_against_attitude
from sidlib.exceptions import CompatibilityWarning

ROOT = __import__("pathlib").Path(__file__).resolve().parents[1]
NO_ERRORS = {k: 0.0 for k in ("lambda_p", "b_p", "lambda_q", "b_q", "lambda_r", "b_r")}


def _gyro_warnings(m, axis, **kw):
    with warnings.catch_warnings(record=True) as w:
        warnings.simplefilter("always")
        sid.estimate(m, axis, **kw)
    return [str(x.message) for x in w if issubclass(x.category, CompatibilityWarning)
            and "no compatibility correction" in str(x.message)]


def test_a_committed_record_without_compat_warns_with_the_gyros_scale_error():
    m = sid.read_maneuver(ROOT / "data" / "hawk" / "pitch_3211.csv")
    (msg,) = _gyro_warnings(m, "pitch")
    assert "gyro q reads +2.6 % against the rate of theta" in msg and "--compat" in msg
    assert _gyro_warnings(m, "pitch", compat=sid.compat.estimate_compatibility(m)) == []


@pytest.mark.parametrize("axis, shape, gyro, attitude", [
    ("pitch", "3-2-1-1", "q", "theta"), ("yaw", "3-2-1-1", "r", "psi"),
    ("roll", "doublet", "p", "phi")])
def test_the_screen_measures_the_scale_error_and_is_quiet_on_calibrated_gyros(axis, shape, gyro,
                                                                             attitude):
    m = sid.rig.simulate_maneuver(axis, shape, seed=3)
    lam = gyro_scale_against_attitude(m.t, m[gyro], m[attitude])
    assert lam == pytest.approx(m.truth[f"lambda_{gyro}"], abs=0.01)       # 2.7-12.5 %
    for seed in range(5):
        clean = sid.rig.simulate_maneuver(axis, shape, seed=seed,
                                          imu=sid.imu.IMU(gyro_errors=NO_ERRORS))
        lam = gyro_scale_against_attitude(clean.t, clean[gyro], clean[attitude])
        assert abs(lam) < GYRO_SCALE_LIMIT          # scatter 0.2-0.4 %, 20 seeds
        assert _gyro_warnings(clean, axis) == []


def test_a_generic_record_is_not_screened():
    # free flight couples the attitudes (theta' = q cos phi - r sin phi): only the rig's
    # single-axis records have kinematics exact enough for the screen
    m = sid.rig.simulate_maneuver("pitch", "3-2-1-1", seed=0)
    meta = {k: v for k, v in m.meta.items() if k not in ("axis",)}
    g = sid.Maneuver.from_arrays(m.t, {"eta": m["eta_cmd"], "q": m["q"], "theta": m["theta"]},
                                 inputs=["eta"], outputs=["q", "theta"],
                                 units={"eta": "rad", "q": "rad/s", "theta": "rad"},
                                 airspeed_mps=meta["airspeed_mps"])
    assert _gyro_warnings(g, "pitch") == []
    assert np.isnan(gyro_scale_against_attitude(m.t, m["q"], np.zeros(m.t.size)))
