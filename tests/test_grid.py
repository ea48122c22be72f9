"""One uniform-grid test (sidlib._grid.first_off_step) and each caller's refusal of a bad grid.

The helper against the general test it stands for (``np.isclose`` of each
step with the reference, and a positive step), on its edges (a bad step at
the start, middle and end, non-increasing grids, one sample, NaN); then
every caller: the same bad grid is refused with the caller's own error and
the information its message gave before (file/row in io, the bad step in
transforms), or the fast path declines it.
"""

import json

import numpy as np
import pytest
from numpy.testing import assert_allclose

import sidlib as sid
from sidlib import _grid, actuator
from sidlib._grid import first_off_step
from sidlib.actuator import PAPER_SERVO, Servo
from sidlib.estimation import common, equation_error
from sidlib.exceptions import EstimationError, ManeuverError, ModelError
from sidlib.models import discrete
from sidlib.transforms import FourierTransform, fourier_transform

RTOL, ATOL = _grid.SAMPLING_RTOL, _grid.SAMPLING_ATOL
T = np.arange(1200) * 0.01


def _general(t, step, rtol, atol):
    """The first step off the grid by np.isclose (the test the helper stands for)."""
    d = np.diff(t)
    on = np.isclose(d, step, rtol=rtol, atol=atol) & (d > 0)
    return None if on.all() else int(np.flatnonzero(~on)[0])


# -- the helper's contract ---------------------------------------------------

def test_a_uniform_grid_gives_its_first_step_and_no_break():
    step, bad = first_off_step(T, rtol=RTOL, atol=ATOL)
    assert bad is None and step == T[1] - T[0] and isinstance(step, float)


@pytest.mark.parametrize("where", [0, 1, 600, T.size - 2])
def test_one_bad_step_is_found_where_it_is(where):
    t = T.copy()
    t[where + 1:] += 0.003                      # step ``where`` is 0.013 s
    assert first_off_step(t, 0.01, rtol=RTOL, atol=ATOL) == (0.01, where)
    step, bad = first_off_step(t, rtol=RTOL, atol=ATOL)
    assert step == t[1] - t[0]                  # by default the first step is the reference:
    assert bad == (1 if where == 0 else where)  # a bad first step shows at the second


def test_the_tolerance_is_inclusive_and_relative_to_the_step():
    t = T.copy()
    t[500:] += 0.5e-6 * 0.01                    # half the tolerance: on the grid
    assert first_off_step(t, rtol=RTOL, atol=ATOL)[1] is None
    t[700:] += 2e-6 * 0.01                      # twice it: off
    assert first_off_step(t, rtol=RTOL, atol=ATOL)[1] == 699
    assert first_off_step(t, rtol=1e-3)[1] is None


def test_an_explicit_step_is_the_reference():
    t = np.arange(50) * 0.0100004               # within 1e-3 of 0.01, not within 1e-6
    assert first_off_step(t, 0.01, rtol=1e-3) == (0.01, None)
    assert first_off_step(t, 0.01, rtol=1e-6)[1] == 0


def test_it_agrees_with_isclose_on_random_grids():
    rng = np.random.default_rng(0)
    for _ in range(300):
        n = int(rng.integers(2, 40))
        t = np.cumsum(np.r_[rng.normal(0, 5), np.full(n - 1, 10 ** rng.uniform(-4, 1))])
        k = rng.integers(0, n - 1, rng.integers(0, 3))
        t[k] += rng.choice([1e-12, 1e-9, 1e-7, 1e-5, -1.0]) * (t[1] - t[0])  # some off
        for rtol, atol in ((RTOL, ATOL), (_grid.EXACT_RTOL, ATOL), (_grid.CSV_RTOL, 0.0),
                           (_grid.DELAY_GRID_RTOL, 0.0)):
            ref = t[1] - t[0] if rng.random() < 0.5 else None
            step, bad = first_off_step(t, ref, rtol=rtol, atol=atol)
            assert step == t[1] - t[0]
            assert bad == _general(t, step, rtol, atol)


def test_a_non_positive_step_is_never_on_the_grid():
    back = T[::-1].copy()
    assert first_off_step(back, rtol=RTOL, atol=ATOL) == (back[1] - back[0], 0)
    assert first_off_step(np.zeros(5), rtol=RTOL, atol=ATOL) == (0.0, 0)
    # a tolerance wide enough to reach zero from the step still refuses the
    # zero and the backward steps (the sign is then tested on its own)
    t = np.array([0.0, 1.0, 1.0, 2.0, 1.5])
    assert first_off_step(t, rtol=1.5)[1] == 1
    assert first_off_step(t, 0.0, rtol=1.0, atol=5.0)[1] == 1
    assert first_off_step(np.array([0.0, 1e-13, 1e-13, 2e-13]), rtol=RTOL, atol=ATOL)[1] == 1


def test_one_sample_or_none_has_no_step_to_break():
    step, bad = first_off_step(np.array([3.0]), rtol=RTOL)
    assert np.isnan(step) and bad is None
    assert first_off_step(np.array([]), 0.01, rtol=RTOL) == (0.01, None)


@pytest.mark.parametrize("where, expect", [(0, 0), (1, 0), (400, 399), (T.size - 1, T.size - 2)])
def test_nan_and_inf_are_off_the_grid(where, expect):
    for bad_value in (np.nan, np.inf):
        t = T.copy()
        t[where] = bad_value
        assert first_off_step(t, rtol=RTOL, atol=ATOL)[1] == expect
    assert first_off_step(T, np.nan, rtol=RTOL)[1] == 0


def test_the_grid_is_not_modified():
    t = T.copy()
    t[5] += 1.0
    before = t.copy()
    first_off_step(t, rtol=RTOL, atol=ATOL)
    first_off_step(t, 0.0, rtol=2.0)
    assert np.array_equal(t, before)


# -- each caller: the same bad grid, its own error and message ---------------

def _bad_t():
    t = T.copy()
    t[301] += 0.004                              # step 300: 0.014 s, step 301: 0.006 s
    return t


def test_servo_refuses_a_bad_grid_naming_the_step():
    for servo in (PAPER_SERVO, Servo(22.0, 0.67, rate_limit_dps=100.0)):
        with pytest.raises(ModelError, match=r"uniformly sampled.*step 0\.014 s at index 300"):
            servo.simulate(_bad_t(), np.zeros(T.size))


def test_servo_with_limits_refuses_time_that_runs_backwards():
    """A bug fixed: np.allclose took a uniform backward (or constant) grid as uniform.

    Without limits simulate_states refused it ("t_s must increase"); with limits
    the loop ran on a negative step and returned ~-1.6 rad for a 0.1 rad command.
    """
    limited = Servo(22.0, 0.67, rate_limit_dps=100.0)
    back = T[:100][::-1].copy()
    cmd = np.where(back > 0.5, 0.1, 0.0)
    for t in (back, np.zeros(100)):
        for servo in (limited, PAPER_SERVO):
            with pytest.raises(ModelError, match="increasing|must increase"):
                servo.simulate(t, cmd)
    # and the held-command fast path declines it (the general path then refuses)
    assert actuator._held_response(limited, back, cmd, 10) is None


def test_held_response_declines_a_bad_grid_and_takes_a_good_one():
    cmd = np.where(T > 1.0, 0.02, 0.0)
    assert actuator._held_response(PAPER_SERVO, _bad_t(), cmd, 10) is None
    y, binds = actuator._held_response(PAPER_SERVO, T, cmd, 10)
    assert not binds and y.shape == T.shape
    t = T.copy()
    t[600:] += 0.5e-6 * 0.01                    # within the sampling tolerance
    assert actuator._held_response(PAPER_SERVO, t, cmd, 10) is not None


def test_estimation_records_refuse_a_bad_grid_naming_the_step():
    with pytest.raises(EstimationError, match=r"uniform and increasing.*step 0\.014 s at index 300"):
        common._uniform_time(_bad_t())
    with pytest.raises(EstimationError, match="uniform and increasing"):
        common._uniform_time(T[::-1])
    with pytest.raises(EstimationError, match="at least 8"):
        common._uniform_time(T[:7])
    model = sid.models.pitch_model(30.0)
    with pytest.raises(EstimationError, match="index 300"):
        common.as_record(_bad_t(), np.zeros((1, T.size)), np.zeros((2, T.size)), model)
    assert common._uniform_time(list(T)) is not None


def test_discretisation_takes_one_step_only_on_an_exactly_uniform_grid():
    assert discrete._uniform_step(T) == T[1] - T[0]
    t = T.copy()
    t[600:] += 1e-7 * 0.01                      # a record's sampling, not the 1e-9 exactness
    assert discrete._uniform_step(t) is None
    assert discrete._uniform_step(_bad_t()) is None
    with pytest.raises(ModelError, match="must increase"):
        discrete._uniform_step(np.r_[0.0, 0.013, 0.02, 0.02, 0.03])   # off first, then flat
    t_nan = T.copy()
    t_nan[50] = np.nan
    assert discrete._uniform_step(t_nan) is None                       # as before: no raise
    # the general path on the grid found not uniform gives the same states to rounding
    A, B = np.array([[-2.0]]), np.array([[2.0]])
    U = np.ones((1, T.size))
    assert_allclose(discrete.simulate_states(A, B, t, U), discrete.simulate_states(A, B, T, U),
                    rtol=1e-9, atol=1e-12)


def test_transforms_refuse_a_bad_time_grid_naming_the_step_and_row():
    with pytest.raises(ManeuverError, match=r"step 0\.014 s vs mean") as err:
        fourier_transform(np.ones(T.size), _bad_t(), band_hz=(0.1, 2.0))
    assert err.value.column == "t" and err.value.row == 302
    with pytest.raises(ManeuverError, match="finite and increasing"):
        fourier_transform(np.ones(T.size), T[::-1], band_hz=(0.1, 2.0))


def test_transform_frequency_grid_step_only_when_uniform():
    f = 0.1 + np.arange(100) * 0.02
    assert FourierTransform(1200, 0.01, f_hz=f).df_hz == pytest.approx(0.02, rel=1e-12)
    assert FourierTransform(1200, 0.01, f_hz=np.r_[f[:50], f[51:]]).df_hz is None
    assert FourierTransform(1200, 0.01, f_hz=[1.5]).df_hz == 1.0
    assert FourierTransform(1200, 0.01, f_hz=f[::-1]).df_hz is None


def test_delay_grid_phases_by_powers_only_on_a_uniform_grid():
    jw = 2j * np.pi * np.linspace(0.1, 3.0, 40)
    grid = np.linspace(0.0, 0.4, 21)
    direct = np.exp(-np.outer(grid, jw))
    E = equation_error._build_phases(grid, jw)
    assert_allclose(E, direct, rtol=1e-12, atol=1e-12)
    assert not np.array_equal(E, direct)                      # the powers, not exponentials
    off = grid.copy()
    off[7] += 1e-10                                           # beyond DELAY_GRID_RTOL
    assert np.array_equal(equation_error._build_phases(off, jw), np.exp(-np.outer(off, jw)))


def _write(tmp_path, times, rate_hz=100.0):
    rows = ["t,eta_cmd,q,theta"] + [f"{x!r},1.0,0.5,0.1" for x in times]
    (tmp_path / "m.csv").write_text("\n".join(rows) + "\n")
    (tmp_path / "m.json").write_text(json.dumps({
        "axis": "pitch", "airspeed_mps": 30.0, "sample_rate_hz": rate_hz,
        "units": {"t": "s", "eta_cmd": "deg", "q": "deg/s", "theta": "deg"}}))
    return tmp_path / "m.csv"


def test_read_maneuver_names_file_row_and_step(tmp_path):
    t = [0.0, 0.01, 0.02, 0.035, 0.045]
    with pytest.raises(ManeuverError, match=r"non-uniform sampling: step 0\.015 s, expected 0\.01 s"
                       ) as err:
        sid.io.read_maneuver(_write(tmp_path, t))
    assert (err.value.row, err.value.column) == (4, "t") and err.value.file.endswith("m.csv")
    # a backward step is named before an earlier step that is only off the grid
    with pytest.raises(ManeuverError, match="not increasing") as err:
        sid.io.read_maneuver(_write(tmp_path, [0.0, 0.015, 0.02, 0.02, 0.03]))
    assert err.value.row == 4
    # the CSV's rounding of t (within 1e-3 of a step) is not a fault
    m = sid.io.read_maneuver(_write(tmp_path, [0.0, 0.01, 0.020005, 0.03, 0.04]))
    assert m.t.size == 5
