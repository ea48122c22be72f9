"""Saturated gyros are judged against the record's own range, never the Hawk's borrowed one.

The contract (brief): a reader warns of saturated gyro samples, with their count. The range
is the caller's (``gyro_range_rad_s=``), else the sidecar's ``gyro_range_dps``; with neither,
only clipping seen in the data (at least 3 consecutive samples exactly at a column's extreme
value) is warned of. The paper's ±150 deg/s is for the Hawk rig and for whoever asks for it.
One rule (:func:`sidlib.io.find_saturation`) serves ``read_maneuver``, ``saturated_samples``,
the compatibility check and ``sidlib check`` alike.
"""

import json
import pathlib
import re
import warnings

import numpy as np
import pytest

import sidlib as sid
from sidlib.cli import main
from sidlib.compat import estimate_compatibility
from sidlib.exceptions import SaturationWarning
from sidlib.io import find_saturation, read_maneuver, saturated_samples

from test_compat import synthetic_record

PEAK_DPS = 200.0
DATA = pathlib.Path(__file__).resolve().parents[1] / "data"


def _fast_record(**meta):
    """Consistent p, q, r and attitudes (linear kinematics) with q peaking at 200 deg/s."""
    m, _ = synthetic_record(nonlinear=False)
    k = PEAK_DPS / np.abs(np.rad2deg(m["q"])).max()
    m, _ = synthetic_record(nonlinear=False, amplitude_deg=(10.0, 8.0 * k, 12.0))
    cols = {c: np.asarray(m[c]) for c in m.columns}
    cols.update(zeta_cmd=np.zeros(m.t.size), xi_cmd=np.zeros(m.t.size))  # axis lat needs them
    return sid.Maneuver.from_arrays(m.t, cols, axis="lat", airspeed_mps=30.0, name="fast",
                                    **meta)


def _on_disk(tmp_path, m):
    csv, _ = sid.write_maneuver(m, tmp_path / f"{m.name}.csv")
    return csv


def _no_saturation_warning(fn, *args):
    with warnings.catch_warnings():
        warnings.simplefilter("error", SaturationWarning)
        return fn(*args)


def _check(capsys, csv):
    """``sidlib check``: status, stdout, stderr (the file's path written as CSV)."""
    status = main(["check", str(csv)])
    cap = capsys.readouterr()
    return status, cap.out.replace(str(csv), "CSV"), cap.err.replace(str(csv), "CSV")


@pytest.mark.parametrize("meta", [{}, {"gyro_range_dps": 2000.0}],
                         ids=["no declared range", "declared 2000 deg/s"])
def test_a_smooth_200_dps_pitch_rate_is_not_called_saturated(tmp_path, capsys, meta):
    m = _fast_record(**meta)
    assert 190.0 < np.abs(np.rad2deg(m["q"])).max() < 210.0
    csv = _on_disk(tmp_path, m)
    read = _no_saturation_warning(read_maneuver, csv)
    assert find_saturation(read) == {} and saturated_samples(read)["q"] == 0
    _no_saturation_warning(estimate_compatibility, read)
    _no_saturation_warning(estimate_compatibility, m)
    status, out, err = _check(capsys, csv)
    assert status == 0 and "saturated" not in out + err and "clipped" not in out + err


def test_the_same_record_declaring_150_dps_is_warned_with_count_and_first_row(tmp_path,
                                                                             capsys):
    csv = _on_disk(tmp_path, _fast_record(gyro_range_dps=150.0))
    with pytest.warns(SaturationWarning) as caught:
        read = read_maneuver(csv)
    at_range = np.abs(np.rad2deg(read["q"])) >= 150.0 * (1 - 1e-6)
    n, first = int(np.count_nonzero(at_range)), int(np.argmax(at_range)) + 1
    assert n > 10
    words = rf"column q, row {first}: {n} saturated gyro sample\(s\) at ±150 deg/s"
    assert len(caught) == 1 and str(caught[0].message).startswith(f"{csv}: ")
    assert re.search(words, str(caught[0].message))
    assert saturated_samples(read) == {"p": 0, "q": n, "r": 0}
    with pytest.warns(SaturationWarning, match=words + ".*compatibility estimates will be biased"):
        estimate_compatibility(read)
    status, out, err = _check(capsys, csv)
    assert status == 0 and f"saturated gyro samples: q {n}" in out
    assert len(err.strip().splitlines()) == 1 and "Traceback" not in err


def test_the_callers_range_wins_over_the_sidecar_and_the_hawks_range_is_there_on_request(
        tmp_path):
    csv = _on_disk(tmp_path, _fast_record(gyro_range_dps=2000.0))
    with pytest.warns(SaturationWarning, match="at ±150 deg/s"):
        m = read_maneuver(csv, gyro_range_rad_s=sid.io.GYRO_RANGE_RAD_S)
    assert saturated_samples(m) == {"p": 0, "q": 0, "r": 0}     # its own 2000 deg/s
    assert saturated_samples(m, sid.io.GYRO_RANGE_RAD_S)["q"] > 0


# -- no range known: the data are the only evidence -----------------------------------

def _pitch_record(tmp_path, q_dps, name="pitch"):
    """A pitch record without gyro_range_dps whose q [deg/s] is given."""
    t = np.arange(q_dps.size) * 0.01
    m = sid.Maneuver.from_arrays(t, {"eta_cmd": np.zeros(t.size), "q": np.deg2rad(q_dps),
                                     "theta": np.zeros(t.size)},
                                 axis="pitch", airspeed_mps=30.0, name=name)
    return _on_disk(tmp_path, m)


def _pulse(n=400, peak_s=1.003):
    """A smooth, asymmetric-in-sampling 200 deg/s pulse (one top sample)."""
    t = np.arange(n) * 0.01
    return PEAK_DPS * np.exp(-(((t - peak_s) / 0.3) ** 2)) - 20.0 * np.sin(t)


def test_a_gyro_flat_at_its_extreme_for_7_samples_is_warned_from_the_data(tmp_path, capsys):
    q = _pulse()
    top = int(np.argmax(q))
    q[top - 3:top + 4] = q[top]                     # 7 samples clipped at the extreme
    csv = _pitch_record(tmp_path, q)
    rows = f"{top - 3 + 1}-{top + 3 + 1}"
    words = rf"column q, rows {rows}: 7 samples flat at its extreme value .* deg/s \(clipped\?\)"
    with pytest.warns(SaturationWarning, match=words + "; give gyro_range_dps in the sidecar"):
        m = read_maneuver(csv)
    assert saturated_samples(m) == {"q": 7}
    assert find_saturation(m)["q"].runs == ((top - 2, top + 4),)
    status, out, err = _check(capsys, csv)
    assert status == 0 and "flat at their extreme (clipped?): q 7" in out
    assert len(err.strip().splitlines()) == 1 and "Traceback" not in err
    assert "±150" not in out + err and "150 deg/s" not in out + err   # nobody asked for it


def test_a_smooth_peak_that_repeats_its_top_value_twice_is_not_clipping(tmp_path):
    q = _pulse()
    top = int(np.argmax(q))
    q[top + 1] = q[top]                             # a top midway between two samples
    m = _no_saturation_warning(read_maneuver, _pitch_record(tmp_path, q))
    assert saturated_samples(m) == {"q": 0}


def test_three_samples_at_the_extreme_are_the_shortest_clip():
    q = _pulse()
    top = int(np.argmax(q))
    q[top + 1] = q[top + 2] = q[top]
    m = sid.Maneuver.from_arrays(np.arange(q.size) * 0.01, {"q": np.deg2rad(q)},
                                 axis="pitch", airspeed_mps=30.0)
    assert saturated_samples(m) == {"q": 3}


def test_each_sign_is_judged_at_its_own_extreme(tmp_path):
    q = _pulse()                                    # +200 deg/s top, about -20 deg/s trough
    bottom = int(np.argmin(q))
    q[bottom:bottom + 5] = q[bottom]                # clipped below, far from the +200 top
    with pytest.warns(SaturationWarning, match=r"5 samples flat at its extreme value -"):
        m = read_maneuver(_pitch_record(tmp_path, q))
    assert find_saturation(m)["q"].runs == ((bottom + 1, bottom + 5),)


def test_a_still_gyro_is_not_clipped():
    t = np.arange(300) * 0.01
    m = sid.Maneuver.from_arrays(t, {"p": np.zeros(t.size), "q": np.full(t.size, 0.01),
                                     "r": np.sin(t)}, axis="lat", airspeed_mps=30.0)
    assert saturated_samples(m) == {"p": 0, "q": 0, "r": 0}


def test_compat_warns_of_clipping_seen_in_the_data():
    m, _ = synthetic_record(nonlinear=False)
    data = m.data.copy()
    data.iloc[100:107, data.columns.get_loc("q")] = np.abs(m["q"]).max() * 1.1
    with pytest.warns(SaturationWarning, match=r"column q, rows 101-107: 7 samples flat .*"
                                               r"if clipped, the compatibility estimates"):
        estimate_compatibility(m.copy(data=data))


# -- a generic record: p q r, and any column in a rate unit, are its gyros -------------

def _generic_record(tmp_path, clip_dps=None, **meta):
    """A generic record: stick u [cm], p [deg/s], roll rate wx [rad/sec], a stick force
    [N] and an angle [deg], p and wx (the same motion) clipped at ``clip_dps``."""
    rate = _pulse()
    if clip_dps is not None:
        rate = np.clip(rate, -clip_dps, clip_dps)
    t = np.arange(rate.size) * 0.01
    flat = np.full(t.size, 5.0)
    flat[:3] = 0.0                              # flat at its extreme: but a force, no gyro
    m = sid.Maneuver.from_arrays(
        t, {"u": np.zeros(t.size), "p": np.deg2rad(rate), "wx": np.deg2rad(rate),
            "force": flat, "bank": np.deg2rad(flat)},
        inputs=["u"], outputs=["p", "wx"], name="generic",
        units={"t": "s", "u": "cm", "p": "deg/s", "wx": "rad/sec", "force": "N",
               "bank": "deg"}, **meta)
    n = 0 if clip_dps is None else int(np.count_nonzero(np.abs(rate) >= clip_dps))
    return _on_disk(tmp_path, m), n


def test_a_generic_records_gyros_are_judged_against_its_declared_range(tmp_path, capsys):
    """Before: find_saturation returned {} for any generic record; sidlib check said ok."""
    csv, n = _generic_record(tmp_path, clip_dps=150.0, gyro_range_dps=150.0)
    assert n > 10
    with pytest.warns(SaturationWarning) as caught:
        m = read_maneuver(csv)
    said = [str(w.message) for w in caught]
    assert len(said) == 2 and all(f"{n} saturated gyro sample(s) at ±150 deg/s" in w
                                  for w in said)
    assert said[0].startswith(f"{csv}: column p,") and "column wx," in said[1]
    assert saturated_samples(m) == {"p": n, "wx": n}           # not u, force, bank
    status, out, err = _check(capsys, csv)
    assert status == 0 and f"saturated gyro samples: p {n}, wx {n}" in out


def test_the_callers_range_judges_a_generic_records_gyros(tmp_path):
    csv, n = _generic_record(tmp_path, clip_dps=150.0)
    with pytest.warns(SaturationWarning, match="at ±150 deg/s"):
        m = read_maneuver(csv, gyro_range_rad_s=np.deg2rad(150.0))
    assert saturated_samples(m, np.deg2rad(150.0)) == {"p": n, "wx": n}


def test_a_generic_records_gyro_flat_at_its_extreme_is_warned_from_the_data(tmp_path):
    csv, n = _generic_record(tmp_path, clip_dps=150.0)
    with pytest.warns(SaturationWarning) as caught:
        m = read_maneuver(csv)
    said = [str(w.message) for w in caught]
    assert len(said) == 2
    assert re.search(rf"column p, rows .*: {n} samples flat at its extreme value 150 deg/s "
                     r"\(clipped\?\)", said[0])
    assert "column wx, rows" in said[1] and f"{np.deg2rad(150.0):.6g} rad/sec" in said[1]
    assert saturated_samples(m) == {"p": n, "wx": n}


def test_a_generic_record_never_borrows_the_hawks_range(tmp_path):
    csv, _ = _generic_record(tmp_path)                 # a smooth 200 deg/s peak, no range
    m = _no_saturation_warning(read_maneuver, csv)
    assert saturated_samples(m) == {"p": 0, "wx": 0}


def test_a_generic_records_p_in_no_rate_unit_is_judged_by_its_data_alone():
    q = _pulse()
    q[10:20] = q.max()                                  # flat at its top for 10 samples
    t = np.arange(q.size) * 0.01
    m = sid.Maneuver.from_arrays(t, {"u": np.zeros(t.size), "q": q}, inputs=["u"],
                                 outputs=["q"], units={"t": "s", "u": "cm", "q": "1"},
                                 gyro_range_dps=1.0)    # in rad/s: not for a column in "1"
    found = find_saturation(m)["q"]
    assert found.count == 10 and found.range_rad_s is None
    assert f"extreme value {q.max():.6g} 1 " in found.describe()


# -- the Hawk rig keeps its IMU, and says so in what it writes -------------------------

@pytest.mark.parametrize("campaign", ["hawk", "hawk_rough"])
def test_the_committed_campaigns_declare_their_gyro_range(campaign):
    with_gyros = 0
    for js in sorted((DATA / campaign).glob("*.json")):
        meta = json.loads(js.read_text())
        header = js.with_suffix(".csv").read_text().split("\n", 1)[0].split(",")
        if set(header) & set(sid.io.GYRO_COLUMNS):
            with_gyros += 1
            assert meta["gyro_range_dps"] == sid.hawk.IMU_GYRO_RANGE_DPS, js.name
    assert with_gyros == 8
