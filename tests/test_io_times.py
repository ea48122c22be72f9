"""A record's sample times: what the reader and ``Maneuver.from_arrays`` accept, and what
they hand on.

A file's times are text, and a logger writes them with a few digits: a 30 Hz log written to
the microsecond is off a uniform grid by up to 1.5e-5 of a step.  The reader accepts steps
within 1e-3 of the declared one, but the estimators, the servo and the transforms need a
grid uniform to 1e-6; so a record the reader accepts is handed on uniform, and one it
refuses is refused where it is read, naming the file, column and row.
"""

import json

import numpy as np
import pytest

import sidlib as sid
from sidlib._grid import SAMPLING_ATOL, SAMPLING_RTOL, first_off_step
from sidlib.exceptions import ManeuverError
from sidlib.io import Maneuver, read_maneuver


def _pitch_record(tmp_path, t_text, rate_hz, stem="log"):
    """A pitch maneuver at ``rate_hz`` with times written as ``t_text`` (format strings)."""
    rng = np.random.default_rng(3)
    n = len(t_text)
    rows = ["t,eta_cmd,q,theta"] + [
        f"{tt},{e:.6f},{q:.6f},{th:.6f}"
        for tt, e, q, th in zip(t_text, rng.normal(size=n), rng.normal(size=n),
                                rng.normal(size=n))]
    (tmp_path / f"{stem}.csv").write_text("\n".join(rows) + "\n")
    (tmp_path / f"{stem}.json").write_text(json.dumps({
        "axis": "pitch", "airspeed_mps": 25.0, "sample_rate_hz": rate_hz,
        "units": {"t": "s", "eta_cmd": "deg", "q": "deg/s", "theta": "deg"}}))
    return tmp_path / f"{stem}.csv"


def _uniform_for_the_estimators(t):
    """As the estimators and the servo test (the first step) and the transforms (the mean)."""
    mean = (t[-1] - t[0]) / (t.size - 1)
    return all(first_off_step(t, step, rtol=SAMPLING_RTOL, atol=SAMPLING_ATOL)[1] is None
               for step in (None, mean))


def test_times_written_to_the_microsecond_are_handed_on_uniform(tmp_path):
    k = np.arange(900)
    path = _pitch_record(tmp_path, [f"{x:.6f}" for x in k / 30.0], 30.0)
    text = np.loadtxt(path, delimiter=",", skiprows=1, usecols=0)
    assert not _uniform_for_the_estimators(text)          # the case: off by up to 1.5e-5
    t = read_maneuver(path).t
    assert _uniform_for_the_estimators(t)
    assert t[0] == text[0] and t[-1] == text[-1]            # the file's first and last sample
    assert np.max(np.abs(t - text)) <= 1e-6     # by the text's rounding (its ends' included)


def test_the_servo_takes_such_a_record(tmp_path):
    """Before: read, then refused by the servo ('needs uniformly sampled ... t_s')."""
    k = np.arange(360)                                     # 12 s at 30 Hz
    path = _pitch_record(tmp_path, [f"{x:.6f}" for x in k / 30.0], 30.0)
    m = read_maneuver(path)
    servo = sid.actuator.Servo(wn_rad_s=60.0, zeta=0.7, rate_limit_dps=300.0)
    assert servo.simulate(m.t, m["eta_cmd"]).shape == m.t.shape


def test_times_uniform_to_rounding_are_kept_bit_for_bit(tmp_path):
    t_text = [repr(float(x)) for x in np.arange(500) / 100.0]
    t = read_maneuver(_pitch_record(tmp_path, t_text, 100.0)).t
    np.testing.assert_array_equal(t, np.array([float(x) for x in t_text]))


@pytest.mark.parametrize("fault, bad_row, words", [
    ("dropped", 6, "non-uniform sampling: step 0.066667 s, expected 0.0333333 s"),
    ("repeated", 6, "not increasing"),
])
def test_a_timing_fault_is_refused_naming_file_column_and_row(tmp_path, fault, bad_row, words):
    k = list(range(40))
    if fault == "dropped":
        del k[5]                                   # data row 6 is the seventh sample's time
    else:
        k[5] = 4                                   # data row 6 repeats row 5's time
    path = _pitch_record(tmp_path, [f"{x / 30.0:.6f}" for x in k], 30.0)
    with pytest.raises(ManeuverError, match=words) as e:
        read_maneuver(path)
    assert (e.value.file, e.value.column, e.value.row) == (str(path), "t", bad_row)


def test_a_step_off_the_declared_rate_is_refused(tmp_path):
    """Uniform times at 30 Hz under a sidecar that says 32 Hz."""
    path = _pitch_record(tmp_path, [repr(float(x)) for x in np.arange(40) / 30.0], 32.0)
    with pytest.raises(ManeuverError, match=r"\(30 Hz\) against sample_rate_hz 32 \(0.03125 s\)"):
        read_maneuver(path)


def test_from_arrays_applies_the_readers_rule():
    t = np.round(np.arange(900) / 30.0, 6)
    m = Maneuver.from_arrays(t, {"q": np.zeros(t.size)}, axis="pitch")
    assert _uniform_for_the_estimators(m.t) and m.t[-1] == t[-1]
    assert m.sample_rate_hz == pytest.approx(30.0, rel=1e-7)   # the times' own rate
    exact = np.arange(900) * 0.01
    assert Maneuver.from_arrays(exact, {"q": exact}, axis="pitch").t is not exact  # own copy
    np.testing.assert_array_equal(Maneuver.from_arrays(exact, {"q": exact}, axis="pitch").t,
                                  exact)


@pytest.mark.parametrize("t, words", [
    (np.r_[0.0, 0.01, 0.02, 0.04, 0.05], "non-uniform sampling: step 0.02 s at index 3"),
    (np.r_[0.0, 0.01, 0.02, 0.015, 0.03], "not increasing .* at index 3"),
    (np.r_[0.0, 0.01, np.nan, 0.03], "NaN value at index 2"),
])
def test_from_arrays_refuses_a_timing_fault_naming_the_sample(t, words):
    """Before: accepted, with a sample rate from the mean step, and refused later by the
    servo or the estimator."""
    with pytest.raises(ManeuverError, match=words) as e:
        Maneuver.from_arrays(t, {"q": np.zeros(t.size)}, axis="pitch")
    assert e.value.column == "t" and e.value.row is None


@pytest.mark.parametrize("rate_hz, decimals", [(60.0, 3), (30.0, 4), (32.0, 3), (50.0, 2), (100.0, 2)])
def test_times_rounded_to_their_last_digit_are_read(tmp_path, rate_hz, decimals):
    """A 60 Hz log written to the millisecond steps 16, 17, 17, 16 ... ms: up to 6 % off a
    step, but never more than one digit, and a dropped sample is a whole step."""
    t_text = [f"{x:.{decimals}f}" for x in np.arange(600) / rate_hz]
    t = read_maneuver(_pitch_record(tmp_path, t_text, rate_hz)).t
    assert _uniform_for_the_estimators(t)
    assert np.max(np.abs(t - np.arange(600) / rate_hz)) <= 10.0 ** -decimals
    m = Maneuver.from_arrays(np.array([float(x) for x in t_text]), {"q": np.zeros(600)},
                             axis="pitch")
    assert _uniform_for_the_estimators(m.t)


@pytest.mark.parametrize("fault, words", [("dropped", "one sample missing?"),
                                          ("doubled", "a sample too many?")])
def test_rounded_times_still_show_a_dropped_or_doubled_sample(tmp_path, fault, words):
    k = list(range(600))
    if fault == "dropped":
        del k[100]
    else:
        k.insert(100, 99.5)                        # a sample half way: a doubled rate
    t_text = [f"{x / 60.0:.3f}" for x in k]
    with pytest.raises(ManeuverError, match="non-uniform sampling") as e:
        read_maneuver(_pitch_record(tmp_path, t_text, 60.0))
    assert e.value.row == 101 and str(e.value).endswith(words)


@pytest.mark.parametrize("rate_hz", [10.0, 50.0, 100.0, 1000.0])
@pytest.mark.parametrize("fault, words", [
    ("dropped", r"non-uniform sampling: step [\d.]+ s, expected [\d.]+ s \(sample_rate_hz "
                r"[\d.]+\); one sample missing\?$"),
    ("doubled", r"time is not increasing \(.*\); the same time twice: a doubled row\?$"),
], ids=["dropped", "doubled"])
def test_a_dropped_or_doubled_row_in_times_written_to_6_decimals_says_so(tmp_path, rate_hz,
                                                                         fault, words):
    """Before: 100 Hz times written '0.010000' were judged written to 0.01 s (their values
    are multiples of it) and the dropped row was called 'too coarse ... more digits'."""
    k = list(range(300))
    if fault == "dropped":
        del k[100]                                 # data row 101 follows the gap
    else:
        k.insert(100, 99)                          # data row 101 repeats row 100
    path = _pitch_record(tmp_path, [f"{x / rate_hz:.6f}" for x in k], rate_hz)
    with pytest.raises(ManeuverError, match=words) as e:
        read_maneuver(path)
    assert (e.value.file, e.value.column, e.value.row) == (str(path), "t", 101)
    assert "coarse" not in str(e.value)


def test_a_dropped_sample_of_an_exact_grid_in_memory_says_so_at_its_index():
    t = np.delete(np.arange(300) * 0.01, 100)
    with pytest.raises(ManeuverError, match=r"step 0.02 s at index 100, expected 0.01 s; one "
                                            r"sample missing\?$"):
        Maneuver.from_arrays(t, {"q": np.zeros(t.size)}, axis="pitch")


def test_times_too_coarse_for_the_rate_are_refused_saying_so(tmp_path):
    """30 Hz written to 0.01 s: a digit is 30 % of a step, a timing fault and the text's
    rounding cannot be told apart."""
    t_text = [f"{x:.2f}" for x in np.arange(90) / 30.0]
    with pytest.raises(ManeuverError, match="written to 0.01 s, too coarse .* more digits"):
        read_maneuver(_pitch_record(tmp_path, t_text, 30.0))


def test_the_digit_is_found_in_other_time_units(tmp_path):
    """Times in ms written to 0.1 ms at 60 Hz (a digit of 1e-4 s)."""
    path = _pitch_record(tmp_path, [f"{x:.1f}" for x in 1e3 * np.arange(300) / 60.0], 60.0)
    meta = json.loads(path.with_suffix(".json").read_text())
    meta["units"]["t"] = "ms"
    path.with_suffix(".json").write_text(json.dumps(meta))
    assert _uniform_for_the_estimators(read_maneuver(path).t)


# -- the rule as properties: any rounding the rule allows passes, any dropped sample does not --

from hypothesis import given, settings, strategies as st  # noqa: E402

_RATES_HZ = st.sampled_from([10.0, 24.0, 25.0, 30.0, 32.0, 50.0, 60.0, 64.0, 100.0, 120.0,
                             200.0, 250.0, 400.0, 1000.0])


@st.composite
def _rounded_grids(draw):
    """Times ``t0 + k / rate`` written with the fewest decimals the rule still resolves."""
    rate = draw(_RATES_HZ)
    d = draw(st.integers(int(np.ceil(-np.log10(0.25 / rate))), 9))
    n = draw(st.integers(3, 2000))
    t0 = round(draw(st.floats(0.0, 1e3)), d)
    return rate, d, np.round(t0 + np.arange(n) / rate, d)


@settings(max_examples=60, deadline=None)
@given(_rounded_grids())
def test_any_grid_rounded_to_a_digit_of_a_quarter_step_or_less_is_read_uniform(grid):
    rate, d, t = grid
    m = Maneuver.from_arrays(t, {"q": np.zeros(t.size)}, axis="pitch")
    assert _uniform_for_the_estimators(m.t)
    assert m.t[0] == t[0] and m.t[-1] == t[-1]
    # the step the ends give: off by at most their rounding over the record
    assert abs(1.0 / m.sample_rate_hz - 1.0 / rate) <= 10.0 ** -d / (t.size - 1) + 1e-9 / rate


@settings(max_examples=60, deadline=None)
@given(_rounded_grids(), st.data())
def test_a_dropped_sample_in_any_such_grid_is_refused_at_its_index(grid, data):
    rate, d, t = grid
    if t.size < 6:                       # a median step needs most steps to be right
        t = np.round(t[0] + np.arange(6) / rate, d)
    k = data.draw(st.integers(1, t.size - 2))
    with pytest.raises(ManeuverError, match=f"non-uniform sampling: .* at index {k}"):
        Maneuver.from_arrays(np.delete(t, k), {"q": np.zeros(t.size - 1)}, axis="pitch")


@pytest.mark.parametrize("true_hz, declared_hz, decimals", [(100.0, 50.0, 2), (25.0, 50.0, 6),
                                                             (60.0, 30.0, 3)])
def test_times_all_at_another_rate_than_declared_name_both_rates(tmp_path, true_hz,
                                                                 declared_hz, decimals):
    """Before: every step 0.01 s against 50 Hz was 'row 2 ... a sample too many?'."""
    t_text = [f"{x / true_hz:.{decimals}f}" for x in range(300)]
    with pytest.raises(ManeuverError) as e:
        read_maneuver(_pitch_record(tmp_path, t_text, declared_hz))
    msg = str(e.value)
    assert e.value.column == "t" and e.value.row is None
    assert f"({true_hz:g} Hz) against sample_rate_hz {declared_hz:g}" in msg, msg
    assert "missing" not in msg and "too many" not in msg
