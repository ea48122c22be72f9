"""Specification of the small-angle check of sidlib.compat's linear kinematics.

The linear kinematics (Eqs. 9-11) neglect terms of Eqs. 6-8 that grow with
the attitudes.  When the record's attitudes follow the full kinematics and
those terms shift a gyro estimate by more than its standard error, the
linear check warns (CompatibilityWarning) and says to use the nonlinear
kinematics; when the terms do not matter, or the record's attitudes follow
the linear kinematics (the virtual rig's), it is silent.
"""

import re
import warnings

import numpy as np
import pytest

import sidlib as sid
from sidlib.compat import CompatibilityResult, GYRO_PARAMS, estimate_compatibility
from sidlib.exceptions import CompatibilityWarning

from test_compat import synthetic_record

NOISE = dict(gyro_noise_dps=0.1, attitude_noise_deg=0.02)


def _linear_fit(m):
    """The linear check and its CompatibilityWarning messages."""
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        res = estimate_compatibility(m)
    return res, [str(w.message) for w in caught if issubclass(w.category, CompatibilityWarning)]


def _errors_in_se(res, reference):
    return (res.params[list(GYRO_PARAMS)] - reference).abs() / res.std_errors[list(GYRO_PARAMS)]


def _truth(m):
    return np.array([m.truth[n] for n in GYRO_PARAMS])


def test_linear_kinematics_warn_on_a_large_attitude_record_and_nonlinear_recovers_the_truth():
    # 10 deg of bank, 6 deg of pitch, 12 deg of heading, full kinematics (the audit's case)
    m, _ = synthetic_record(amplitude_deg=(10.0, 6.0, 12.0), seed=2, **NOISE)
    lin, msgs = _linear_fit(m)
    assert len(msgs) == 1
    assert "kinematics='nonlinear'" in msgs[0] and "--kinematics nonlinear" in msgs[0]
    assert msgs[0] in lin.warnings                        # kept in the result, too
    assert _errors_in_se(lin, _truth(m)).max() > 3         # the linear answer is biased ...
    nonlinear = estimate_compatibility(m, kinematics="nonlinear")
    assert (_errors_in_se(nonlinear, _truth(m)) < 3).all(), nonlinear.summary()
    assert nonlinear.warnings == ()
    # ... and the warning names the most shifted estimate, with the shift the two fits show
    name, shift = re.search(r"shift (\w+) by ([-+][\d.e+-]+)", msgs[0]).groups()
    diff = lin.params[list(GYRO_PARAMS)] - nonlinear.params[list(GYRO_PARAMS)]
    assert name == (diff.abs() / lin.std_errors[list(GYRO_PARAMS)]).idxmax()
    assert float(shift) == pytest.approx(diff[name], rel=0.1)


def test_several_maneuvers_are_checked_together():
    big = [synthetic_record(amplitude_deg=(10.0, 6.0, 12.0), seed=s, name=f"big{s}", **NOISE)[0]
           for s in (2, 3)]
    lin, msgs = _linear_fit(big)
    assert len(msgs) == 1 and msgs[0].startswith("big2, big3:")


def test_linear_kinematics_do_not_warn_on_a_small_attitude_record():
    m, _ = synthetic_record(amplitude_deg=(0.5, 0.4, 0.7), seed=1, gyro_noise_dps=0.3,
                            attitude_noise_deg=0.02)
    lin, msgs = _linear_fit(m)
    assert msgs == [] and lin.warnings == ()
    # silent because it does not matter: the full kinematics move no estimate by 1 SE
    nonlinear = estimate_compatibility(m, kinematics="nonlinear")
    assert (_errors_in_se(lin, nonlinear.params[list(GYRO_PARAMS)]) < 1).all()


def test_large_attitudes_that_follow_the_linear_kinematics_do_not_warn():
    # the virtual rig's case: each attitude the integral of its own rate, at 20 deg
    m, _ = synthetic_record(amplitude_deg=(20.0, 15.0, 25.0), nonlinear=False, seed=1, **NOISE)
    lin, msgs = _linear_fit(m)
    assert msgs == []
    assert (_errors_in_se(lin, _truth(m)) < 3).all(), lin.summary()
    # the neglected terms are large here: it is the record that rules them out
    nonlinear = estimate_compatibility(m, kinematics="nonlinear")
    assert _errors_in_se(lin, nonlinear.params[list(GYRO_PARAMS)]).max() > 3


@pytest.mark.parametrize("campaign", ["hawk", "hawk_rough"])
def test_committed_rig_records_do_not_warn(campaign):
    try:
        records = sid.datasets.load_campaign(campaign)
    except Exception:                                   # not generated yet
        pytest.skip(f"campaign data/{campaign} not available")
    flights = [m for m in records.values() if m.axis != "bench"]
    assert flights
    for m in flights:
        assert _linear_fit(m)[1] == [], m.name


def test_a_record_without_roll_attitude_is_not_checked():
    # pitch alone (q, theta): neither the check nor the nonlinear kinematics are possible
    m, _ = synthetic_record(amplitude_deg=(10.0, 6.0, 12.0), seed=2, **NOISE)
    pitch = sid.Maneuver.from_arrays(m.t, {"q": m["q"], "theta": m["theta"]}, axis="pitch")
    assert _linear_fit(pitch)[1] == []


def test_warnings_are_written_to_json_and_read_back(tmp_path):
    m, _ = synthetic_record(amplitude_deg=(10.0, 6.0, 12.0), seed=2, **NOISE)
    lin, msgs = _linear_fit(m)
    assert msgs
    d = lin.to_dict()
    assert d["warnings"] == msgs
    back = CompatibilityResult.from_json(lin.to_json(tmp_path / "c.json"))
    assert back.warnings == tuple(msgs)


def test_cli_compat_shows_the_warning_on_one_line(tmp_path, capsys):
    from sidlib.cli import main

    m, _ = synthetic_record(amplitude_deg=(10.0, 6.0, 12.0), seed=2, **NOISE)
    # a file of the lateral axis needs a command and a speed (unused by the check)
    m = sid.Maneuver.from_arrays(m.t, {c: m[c] for c in m.columns} | {"xi_cmd": 0 * m.t},
                                 axis="lat", airspeed_mps=25.0, name="big")
    csv, _ = sid.io.write_maneuver(m, tmp_path / "big.csv")
    assert main(["compat", str(csv)]) == 0
    err = [line for line in capsys.readouterr().err.splitlines() if "small-angle" in line]
    assert len(err) == 1 and err[0].startswith("sidlib: warning:")
    assert "--kinematics nonlinear" in err[0]
