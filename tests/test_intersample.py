"""A coarsely sampled input warns in fdoe and fdee when its reading between samples moves an estimate.

The finite Fourier transform integrates the cubic interpolant of the input's
samples; tdoe reads them linear between samples.  The samples cannot tell which
the input did, and below about 20 Hz the two readings put a short period's Mde
several standard errors apart.  The fit predicts the move by one Gauss-Newton
step (``result.info["intersample_shift"]``, in standard errors, for the input
read linear) and warns past ``INTERSAMPLE_SHIFT``.  An input computed from its
held command through a servo has a known course between samples, the servo's
response: the cubic through its samples is checked against that course instead
(``Servo.held_course_change``), which matters when the servo is fast against the
sampling.  ``benchmarks/intersample_montecarlo.py`` and
``benchmarks/servo_intersample_montecarlo.py`` are the Monte Carlos.

A generic short period (``short_period.py``).
"""

import dataclasses
import pathlib
import types
import warnings

import numpy as np
import pytest

import sidlib as sid
from sidlib.actuator import PAPER_SERVO, Servo
from sidlib.cli import main
from sidlib.estimation import fdee, fdoe
from sidlib.estimation.common import (INTERSAMPLE_SHIFT, frequency_data, input_rule_change,
                                     warn_if_intersample_matters)
from sidlib.exceptions import FitWarning
from sidlib.io import write_maneuver
from sidlib.transforms import FourierTransform
from short_period import SP_TOML, TRUTH, noisy_record, response, servo_course, servo_record

NEW = "between its samples"
DATA = pathlib.Path(__file__).resolve().parents[1] / "data"


def _model(toml=SP_TOML):
    return sid.modelfile.model_from_toml(toml)


def _3211_record(fs, seed=0, k=20):
    """12 s of the short period at ``fs`` Hz: a 3-2-1-1 of 0.4 s pulses of 0.035 rad from
    1 s, linear between its samples, the response simulated ``k`` times finer."""
    n = int(round(12.0 * fs))
    t = np.arange(n) / fs
    cmd = 0.035 * sid.inputs.multistep("3-2-1-1", t, pulse_width_s=0.4, start_s=1.0)
    tf = np.arange((n - 1) * k + 1) / (fs * k)
    y = response(tf, np.interp(tf, t, cmd))[::k]
    return noisy_record(t, cmd, y, seed, input={"start_s": 1.0})


def _fit(m, model, method="fdoe"):
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        r = sid.estimate(m, model, method=method)
    return r, [str(w.message) for w in caught
               if issubclass(w.category, FitWarning) and NEW in str(w.message)]


def _worst(r):
    shift = r.info["intersample_shift"]
    k = max(shift, key=lambda k: abs(shift[k]))
    return k, shift[k]


def test_the_linear_rule_is_the_exact_transform_of_the_linear_interpolant():
    dt, n = 0.125, 96
    t = np.arange(n) * dt
    x = np.random.default_rng(0).normal(size=n)
    ft = FourierTransform(n, dt, band_hz=(0.2, 3.0), end_correction="linear")
    tf = np.linspace(0, t[-1], (n - 1) * 200 + 1)         # the interpolant, finely
    w = 2 * np.pi * ft.f_hz
    exact = np.trapezoid(np.interp(tf, t, x) * np.exp(-1j * np.outer(w, tf)), tf, axis=1)
    assert np.abs(ft(x) - exact).max() < 1e-5 * np.abs(exact).max()


@pytest.mark.parametrize("rule", ["linear", "trapezoid", "none"])
def test_rule_change_is_the_other_rules_transform_minus_this_ones(rule):
    n, dt = 120, 0.1
    x = np.random.default_rng(1).normal(size=(2, n))
    ft = FourierTransform(n, dt, band_hz=(0.2, 4.0))
    other = FourierTransform(n, dt, band_hz=(0.2, 4.0), end_correction=rule)
    X = ft(x)
    assert np.allclose(ft.rule_change(X, x, rule), other(x) - X, rtol=0, atol=1e-13)


@pytest.mark.parametrize("method", ["fdoe", "fdee"])
def test_a_record_sampled_at_8_hz_warns_that_its_estimates_rest_on_the_inputs_reading(method):
    r, said = _fit(_3211_record(8.0), _model(), method)
    k, v = _worst(r)
    assert k == "Mde" and abs(v) > INTERSAMPLE_SHIFT
    assert len(said) == 1 and "Mde" in said[0] and "sample the input faster" in said[0]
    assert r.info["intersample"] == said[0]


def _fit_and_refit(method, m, **kw):
    """The fit of ``m`` as it is, and refitted with its input's transform read linear."""
    data = frequency_data(*sid.estimation.prepare_maneuver(m, _model()), _model())
    other = dataclasses.replace(data, U=data.U + input_rule_change(data))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return (method(data=data, model=_model(), time_response=False, **kw),
                method(data=other, model=_model(), time_response=False, **kw))


@pytest.mark.parametrize("method", [fdoe, fdee])
def test_the_predicted_move_is_what_refitting_with_the_linear_reading_does(method):
    r, r1 = _fit_and_refit(method, _3211_record(10.0, seed=3))
    measured = (r1.params - r.params) / r.std_errors
    for k, v in r.info["intersample_shift"].items():
        assert abs(v - measured[k]) < 0.1 + 0.1 * abs(measured[k]), k
    assert abs(measured["Mde"]) > 2 * INTERSAMPLE_SHIFT


@pytest.mark.parametrize("method", ["fdoe", "fdee"])
def test_a_record_sampled_at_100_hz_does_not_warn(method):
    r, said = _fit(_3211_record(100.0, k=4), _model(), method)
    assert said == [] and "intersample" not in r.info
    assert abs(_worst(r)[1]) < 0.5


def test_fdee_in_transfer_function_form_has_the_check_too():
    tf = sid.models.transfer_function_model("q_de", ["b1", "b0"], ["a1", "a0"],
                                            input="de", output="q")
    r, said = _fit(_3211_record(8.0), tf, "fdee")
    assert abs(_worst(r)[1]) > INTERSAMPLE_SHIFT and len(said) == 1


@pytest.mark.parametrize("method", ["fdoe", "fdee"])
def test_a_record_through_a_slow_servo_is_checked_against_its_course_and_does_not_warn(method):
    # the Hawk's servo: wn 22 rad/s at 100 Hz, wn*dt 0.22 (read linear, l_xi moved 1.37 s.e.)
    m = sid.read_maneuver(DATA / "hawk" / "roll_doublet.csv")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        r = sid.estimate(m, "roll", method=method)
    assert "intersample" not in r.info
    assert 0 < abs(_worst(r)[1]) < 0.05


def test_tdoe_carries_no_intersample_check():
    r, said = _fit(_3211_record(8.0), _model(), "tdoe")
    assert said == [] and "intersample_shift" not in r.info


def test_sidlib_estimate_prints_the_note(tmp_path, capsys):
    rec = write_maneuver(_3211_record(8.0), tmp_path / "sp8.csv")[0]
    model = tmp_path / "sp.toml"
    model.write_text(SP_TOML)
    assert main(["estimate", str(rec), "--model", str(model)]) == 0
    out = capsys.readouterr()
    assert any(line.startswith("note: fdoe: reading the input linear") for line in
               out.out.splitlines())
    assert NEW in out.err


def test_fdoe_with_boundary_terms_predicts_the_move_too():
    r, r1 = _fit_and_refit(fdoe, _3211_record(10.0, seed=1), boundary=True)
    shift = r.info["intersample_shift"]
    assert set(shift) == {"Za", "Ma", "Mq", "Mde", "Zde"}         # no nuisance state
    measured = (r1.params["Mde"] - r.params["Mde"]) / r.std_errors["Mde"]
    assert abs(shift["Mde"] - measured) < 0.1 + 0.1 * abs(measured)


def test_an_input_whose_course_is_known_keeps_its_transform():
    data = frequency_data(*sid.estimation.prepare_maneuver(_3211_record(8.0), _model()),
                          _model())
    two = dataclasses.replace(data, U=np.vstack([data.U, data.U]), u=np.vstack([data.u, data.u]))
    change = input_rule_change(two, known=[True, False])
    assert np.all(change[0] == 0) and np.allclose(change[1], input_rule_change(data)[0])
    assert input_rule_change(data, known=[True]) is None


def test_a_command_taken_for_the_deflection_is_read_linear_and_one_through_a_servo_by_its_course():
    rec = _3211_record(8.0)
    cols = {"de_cmd": rec["de"], "alpha": rec["alpha"], "q": rec["q"]}
    m = sid.Maneuver.from_arrays(rec.t, cols, inputs=["de_cmd"], outputs=["alpha", "q"],
                                 units={"de_cmd": "rad", "alpha": "rad", "q": "rad/s"},
                                 input={"start_s": 1.0})
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        held = sid.estimate(m, _model(), servo="none")
        servo = sid.estimate(m, _model(), servo="paper")
    data = frequency_data(*sid.estimation.prepare_maneuver(m, _model(), servo="paper"), _model())
    course = PAPER_SERVO.held_course_change(data.transform, data.U[0], data.u[0])
    assert abs(_worst(held)[1]) > INTERSAMPLE_SHIFT
    assert np.array_equal(input_rule_change(data, [PAPER_SERVO])[0], course)
    assert 0 < abs(_worst(servo)[1]) != abs(_worst(held)[1])


# -- an input through a servo: the cubic of its samples against the servo's course -------

ZETA = 0.7


def test_held_course_change_is_the_exact_transform_of_the_servos_course_minus_the_cubic():
    fs, servo = 25.0, Servo(50.0, 0.6, gain=1.3)          # wn*dt 2
    t = np.arange(200) / fs
    # from rest at a level, steps, the last two samples before the end: moving at the end
    cmd = 0.01 + 0.03 * ((t > 1.0) & (t < 2.0)) - 0.02 * (t > t[-4])
    d, h = servo_course(servo, fs, cmd - cmd[0])
    d = d + servo.gain * cmd[0]
    x = d[::64]
    ft = FourierTransform(t.size, 1 / fs, band_hz=(0.2, 10.0))
    exact = FourierTransform(d.size, h, f_hz=ft.f_hz)(d)
    X = ft(x)
    change = servo.held_course_change(ft, X, x)
    assert np.abs(exact - X).max() > 1e-3 * np.abs(X).max()          # the cubic misses it
    assert np.abs(X + change - exact).max() < 1e-7 * np.abs(X).max()


def _fit_servo(m, method):
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        r = sid.estimate(m, _model(), method=method)
    return r, [str(w.message) for w in caught
               if issubclass(w.category, FitWarning) and NEW in str(w.message)]


@pytest.mark.parametrize("method", ["fdoe", "fdee"])
def test_a_servo_fast_against_the_sampling_warns_that_the_cubic_misses_its_course(method):
    m, _ = servo_record(25.0, Servo(100.0, ZETA))                   # wn*dt 4
    r, said = _fit_servo(m, method)
    assert abs(_worst(r)[1]) > INTERSAMPLE_SHIFT
    assert len(said) == 1 and r.info["intersample"] == said[0]
    assert "servo's course between its samples" in said[0] and "wn*dt 4" in said[0]
    assert "log the command and the response faster" in said[0]
    assert "instead of cubic" not in said[0] and "tdoe (which" not in said[0]


@pytest.mark.parametrize("method", [fdoe, fdee])
def test_the_predicted_move_of_a_servo_input_is_what_refitting_with_its_course_does(method):
    servo = Servo(75.0, ZETA)                                          # wn*dt 3 at 25 Hz
    m, (d, h) = servo_record(25.0, servo)
    data = frequency_data(*sid.estimation.prepare_maneuver(m, _model()), _model())
    # the course's exact transform, less the trim's mean prepare_maneuver took off (the
    # record starts at rest at zero)
    exact = FourierTransform(d.size, h, f_hz=data.f_hz)(d + data.u[0, 0])
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        r = method(data=data, model=_model(), time_response=False, servo_inputs=[servo])
        r1 = method(data=dataclasses.replace(data, U=exact[None]), model=_model(),
                    time_response=False)
    measured = (r1.params - r.params) / r.std_errors
    for k, v in r.info["intersample_shift"].items():
        assert abs(v - measured[k]) < 0.1 + 0.15 * abs(measured[k]), k
    k, v = _worst(r)
    assert abs(measured[k]) > INTERSAMPLE_SHIFT
    # the bias is the reading: with the servo's course the estimate is back at the truth
    assert abs((r1.params[k] - TRUTH[k]) / r1.std_errors[k]) < 0.5 < abs(v) - 0.5


@pytest.mark.parametrize("inputs, says, not_says", [
    ([False], "sample the input faster", "servo's course"),
    ([Servo(80.0, ZETA)], "log the command and the response faster", "instead of cubic"),
    ([Servo(80.0, ZETA), False], "the measured ones linear instead of cubic", "tdoe (which"),
])
def test_the_warning_names_the_reading_each_kind_of_input_was_checked_against(inputs, says,
                                                                              not_says):
    res = types.SimpleNamespace(info={"intersample_shift": {"Mq": 1.5, "Mde": -0.2}})
    with pytest.warns(FitWarning) as caught:
        assert warn_if_intersample_matters(res, "fdoe", 0.04, inputs)
    msg = str(caught[0].message)
    assert res.info["intersample"] == msg and "Mq by 1.5 standard errors" in msg
    assert says in msg and not_says not in msg
    assert ("wn*dt 3.2 at 0.04 s" in msg) == any(isinstance(k, Servo) for k in inputs)


def test_sidlib_estimate_prints_the_servo_note_for_a_record_through_a_fast_servo(tmp_path,
                                                                                 capsys):
    m, _ = servo_record(25.0, Servo(100.0, ZETA))                      # the sidecar's servo
    rec = write_maneuver(m, tmp_path / "fast_servo.csv")[0]
    model = tmp_path / "sp.toml"
    model.write_text(SP_TOML)
    assert main(["estimate", str(rec), "--model", str(model)]) == 0
    out = capsys.readouterr()
    assert any(line.startswith("note: fdoe: the cubic through the samples of an input "
                               "computed through its servo") for line in out.out.splitlines())
    assert "servo's course between its samples" in out.err
