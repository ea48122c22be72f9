"""What the estimators assume of a record, checked on the record (from the user audit).

* Without ``input.start_s`` the trim is taken before the input first moves,
  never while it moves: a trim over a moving input shifts every signal by part
  of its response, and tdoe (which starts from rest) is then biased.
* A record that does not end at rest warns in the frequency-domain methods
  (their model has no end term); ``boundary=True`` and tdoe do not warn.
* fdoe starts from the model's own values, and says so, when equation error
  cannot see the model's states (a parameter in C); ``start="fdee"`` refuses.

A generic short-period aircraft (``short_period.py``, no Hawk value anywhere),
records simulated with its truth.
"""

import warnings

import numpy as np
import pytest

import sidlib as sid
from sidlib.estimation.common import input_onset, not_at_rest, trim_window
from sidlib.estimation.equation_error import StructureError
from sidlib.exceptions import RecordWarning
from short_period import SP_TOML, TRUTH, noisy_record, response, state_feedback_record

def _record(de, t, *, seed=0, nz=False, **meta):
    y = x = response(t, de)
    rng = np.random.default_rng(seed)
    cols = {"de": de, "alpha": y[:, 0] + rng.normal(0, 5e-4, t.size),
            "q": y[:, 1] + rng.normal(0, 1e-3, t.size)}
    outputs = ["alpha", "q"]
    units = {"de": "rad", "alpha": "rad", "q": "rad/s"}
    if nz:
        cols["nz"] = 0.8 * x[:, 0] + rng.normal(0, 5e-4, t.size)
        outputs, units["nz"] = ["q", "nz"], "1"
    return sid.Maneuver.from_arrays(t, cols, inputs=["de"], outputs=outputs, units=units,
                                    **meta)


def _sweep(t, start_s, f0=0.1, f1=2.0, end_s=None):
    end_s = t[-1] - 2.0 if end_s is None else end_s
    tau = np.clip(t - start_s, 0.0, end_s - start_s)
    k = np.log(f1 / f0) / (end_s - start_s)
    u = 0.03 * np.sin(2 * np.pi * f0 * (np.exp(k * tau) - 1) / k)
    return np.where((t >= start_s) & (t <= end_s), u, 0.0)


def _model():
    return sid.modelfile.model_from_toml(SP_TOML)


def test_the_onset_is_the_last_quiet_sample_before_the_input_moves():
    t = np.arange(0, 20, 0.02)
    for start in (0.5, 1.0, 4.0):
        u = _sweep(t, start)[None]
        assert start <= t[input_onset(t, u)] <= start + 0.021   # within a sample after
    assert input_onset(t, np.zeros((1, t.size))) is None


def test_without_a_declared_start_the_trim_ends_before_the_input_moves():
    t = np.arange(0, 60, 0.02)
    m = _record(_sweep(t, 1.0), t)
    w = trim_window(m, t, np.array([m["de"]]))
    assert t[w][-1] <= 1.0 + 1e-9 and w.sum() >= 45   # 0-1 s, not the first 5 % (3 s)
    # a declared start still wins, and without the inputs the rule is the old one
    assert t[trim_window(m, t)][-1] == pytest.approx(3.0 - 0.02, abs=0.021)


def test_tdoe_is_unbiased_on_a_record_whose_input_starts_inside_the_first_five_percent():
    t = np.arange(0, 60, 0.02)
    m = _record(_sweep(t, 1.0), t)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        r = sid.estimate(m, _model(), method="tdoe")
    z = (r.params[list(TRUTH)] - np.array(list(TRUTH.values()))) / r.std_errors[list(TRUTH)]
    assert np.abs(z).max() < 4, z.round(1).to_dict()  # was 26 s.e. on Ma with the 0-3 s trim


def test_a_record_that_ends_in_motion_warns_in_the_frequency_domain_methods():
    t = np.arange(0, 20, 0.02)
    de = np.where(t > 2, 0.02 * np.sin(2 * np.pi * t), 0.0)        # a 1 Hz sine to the end
    m = _record(de, t, input={"start_s": 2.0})
    for method in ("fdoe", "fdee"):
        with pytest.warns(RecordWarning, match="does not end at rest.*input de still moves"):
            r = sid.estimate(m, _model(), method=method)
        assert any("does not end at rest" in w for w in r.info["warnings"])
    with warnings.catch_warnings():
        warnings.simplefilter("error", RecordWarning)
        sid.estimate(m, _model(), method="fdoe", boundary=True)   # its end terms are fitted
        sid.estimate(m, _model(), method="tdoe")


def test_a_record_at_rest_at_both_ends_does_not_warn():
    t = np.arange(0, 30, 0.02)
    m = _record(_sweep(t, 2.0), t, input={"start_s": 2.0})
    assert not_at_rest(t, np.array([m["de"]]), np.array([m["alpha"], m["q"]])) == ([], [])
    with warnings.catch_warnings():
        warnings.simplefilter("error", RecordWarning)
        sid.estimate(m, _model(), method="fdoe")


def _3211_record(fs, duration_s, *, seed=0):
    """A 3-2-1-1 (0.4 s pulses from 1 s, over at 3.8 s) sampled at ``fs``, the input linearly
    interpolated between samples (the estimators' hold) in the simulation."""
    t = np.arange(int(round(duration_s * fs))) / fs
    de = np.zeros_like(t)
    s = 1.0
    for n, sign in ((3, 1), (2, -1), (1, 1), (1, -1)):
        de[(t >= s - 1e-9) & (t < s + 0.4 * n - 1e-9)] = sign * 0.03
        s += 0.4 * n
    k = 10
    tf = np.arange(t.size * k) / (fs * k)
    y = response(tf, np.interp(tf, t, de))[::k]
    return noisy_record(t, de, y, seed, input={"start_s": 1.0})


@pytest.mark.parametrize("fs", [20.0, 100.0, 250.0])
def test_a_response_still_decaying_at_the_end_warns_at_every_sample_rate(fs):
    # the input is over 0.7 s before the end, the short period is not: fdoe without its end
    # terms was 4-30 standard errors off with boundary=True, and warned at 20 Hz only (the
    # data's last 1 % is 5 samples: 0.25 s at 20 Hz, 0.02 s at 250 Hz)
    m = _3211_record(fs, 4.5)
    with pytest.warns(RecordWarning, match=r"does not end at rest \(fitting its end state "
                      r"would move Ma by 3\.\d standard errors"):
        sid.estimate(m, _model(), method="fdoe")
    # fdee's own (wider) interval holds what the end term moves it by: no warning
    with warnings.catch_warnings():
        warnings.simplefilter("error", RecordWarning)
        r = sid.estimate(m, _model(), method="fdee")
    assert max(abs(v) for v in r.info["end_term_shift"].values()) < 1.0
    with warnings.catch_warnings():
        warnings.simplefilter("error", RecordWarning)
        sid.estimate(m, _model(), method="fdoe", boundary=True)


def test_a_response_that_has_died_out_by_the_end_does_not_warn():
    m = _3211_record(100.0, 7.0)          # the response is at rest 3 s after the input
    with warnings.catch_warnings():
        warnings.simplefilter("error", RecordWarning)
        for method in ("fdoe", "fdee"):
            sid.estimate(m, _model(), method=method)


@pytest.mark.parametrize("name", ["pitch_3211", "yaw_3211", "roll_doublet", "pitch_112"])
def test_the_rig_records_end_at_rest(name):
    m = sid.datasets.load_maneuver("hawk_rough", name)
    with warnings.catch_warnings():
        warnings.simplefilter("error", RecordWarning)
        sid.estimate(m, m.meta["axis"], method="fdoe")          # the sidecar's airspeed


def test_an_unstable_aircraft_flown_to_rest_under_feedback_is_not_called_in_motion():
    # Ma = 6 makes the short period unstable (an eigenvalue at +0.68 1/s); a feedback on
    # alpha and q brings the record to rest. The fitted model's open-loop response diverges:
    # that says nothing about the record's end
    m = state_feedback_record()
    model = sid.modelfile.model_from_toml(SP_TOML.replace("Ma = -5.0", "Ma = 1.0"))
    for method in ("fdoe", "fdee"):
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            r = sid.estimate(m, model, method=method)
        assert r.params["Ma"] == pytest.approx(6.0, abs=0.1)
        assert not [w for w in caught if "does not end at rest" in str(w.message)], method


def _committed_fits():
    for campaign in ("hawk", "hawk_rough"):
        for stem in sid.datasets.list_maneuvers(campaign):
            if not stem.startswith("bench"):
                yield campaign, stem


@pytest.mark.parametrize("campaign,stem", list(_committed_fits()))
def test_the_committed_records_fitted_responses_end_at_rest(campaign, stem):
    # the end check of the fitted response adds no warning to the committed records (their
    # responses reach 6e-4 of their range at the end, the threshold is 1e-2)
    m = sid.datasets.load_maneuver(campaign, stem)
    for method in ("fdoe", "fdee"):
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            sid.estimate(m, m.meta["axis"], method=method)
        assert not [w for w in caught if "fitted model's response" in str(w.message)], method


def test_an_attitude_left_at_a_new_angle_is_not_at_rest():
    # a 1-1-2 has a net area: the rig's roll angle ends where the input left it
    m = sid.datasets.load_maneuver("hawk", "roll_112")
    model = sid.rig.truth_model("roll")
    t, U, Z = sid.estimation.prepare_maneuver(m, model)
    assert not_at_rest(t, U, Z) == ([], [model.outputs.index("phi")])


def test_fdoe_starts_from_the_models_values_when_equation_error_cannot_see_its_states():
    src = SP_TOML.replace('outputs = ["alpha", "q"]', 'outputs = ["q", "nz"]').replace(
        "C = [[1, 0], [0, 1]]", 'C = [[0, 1], ["Nza", 0]]') + "Nza = 1.0\n"
    model = sid.modelfile.model_from_toml(src)
    t = np.arange(0, 30, 0.02)
    m = _record(_sweep(t, 2.0), t, nz=True, input={"start_s": 2.0})
    r = sid.estimate(m, model, method="fdoe")
    assert r.info["start"].startswith("nominal (") and "enter C" in r.info["start"]
    for k, v in {**TRUTH, "Nza": 0.8}.items():
        assert abs(r.params[k] - v) < 4 * r.std_errors[k], k
    with pytest.raises(StructureError, match="needs a fixed C"):
        sid.estimate(m, model, method="fdoe", start="fdee")


def test_tdoe_starts_from_the_models_values_when_its_fdoe_start_wanders_off():
    # alpha is noise alone: the internal fdoe start does not converge and is unstable
    # (an eigenvalue of ~400 1/s); tdoe used to refuse it as "the starting values"
    t = np.arange(0, 30, 0.02)
    m = _record(_sweep(t, 2.0), t, input={"start_s": 2.0})
    rng = np.random.default_rng(5)
    m = sid.Maneuver.from_arrays(t, {"de": m["de"], "alpha": rng.normal(0, 1e-3, t.size),
                                     "q": m["q"]}, inputs=["de"], outputs=["alpha", "q"],
                                 units={"de": "rad", "alpha": "rad", "q": "rad/s"},
                                 input={"start_s": 2.0})
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        r = sid.estimate(m, _model(), method="tdoe")
    assert r.info["start"].startswith("nominal")
    assert any("explains little of alpha" in w for w in r.info["warnings"])


def test_the_corrected_bound_needs_two_frequency_blocks_a_parameter():
    # Monte Carlo (BLOCKS_PER_PARAMETER): with fewer the block bound is 1.3-13 times the
    # scatter; it is withheld, saying what grid or record would give it
    t = np.arange(0, 12, 0.02)
    de = np.deg2rad(sid.inputs.multistep("3-2-1-1", t, pulse_width_s=0.4, amplitude=2.0,
                                         start_s=1.0))
    m = _record(de, t, input={"start_s": 1.0})
    fine = sid.estimate(m, _model(), band_hz=(0.2, 3.0))
    assert np.isfinite(fine.std_errors_corrected).all()
    assert "corrected_bounds_withheld" not in fine.info
    coarse = sid.estimate(m, _model(), band_hz=(0.2, 3.0), df_hz=0.05)
    assert coarse.std_errors_corrected is None and np.isfinite(coarse.std_errors).all()
    assert "6 blocks of 9 frequencies for 5 parameters" in coarse.info["corrected_bounds_withheld"]
    assert "df <= 0.03" in coarse.info["corrected_bounds_withheld"]
    short = _record(de[:200], t[:200], input={"start_s": 1.0})          # 4 s
    r = sid.estimate(short, _model(), band_hz=(0.5, 3.0))
    assert "a longer record or a wider band" in r.info["corrected_bounds_withheld"]


def _in_motion_record(x0):
    from scipy import signal
    A = [[TRUTH["Za"], 1.0], [TRUTH["Ma"], TRUTH["Mq"]]]
    B = [[TRUTH["Zde"]], [TRUTH["Mde"]]]
    t = np.arange(0, 12, 0.02)
    de = np.deg2rad(sid.inputs.multistep("3-2-1-1", t, pulse_width_s=0.4, amplitude=2.0,
                                         start_s=1.0))
    y = signal.lsim((A, B, np.eye(2), np.zeros((2, 1))), de, t, X0=x0)[1]
    z = y + np.random.default_rng(0).normal(0, [5e-4, 1e-3], y.shape)
    return sid.Maneuver.from_arrays(t, {"de": de, "alpha": z[:, 0], "q": z[:, 1]},
                                    inputs=["de"], outputs=["alpha", "q"],
                                    units={"de": "rad", "alpha": "rad", "q": "rad/s"})


def test_a_record_that_starts_in_motion_warns_in_every_method():
    moving = _in_motion_record([0.02, 0.1])          # released, not trimmed
    for method in ("fdoe", "tdoe"):
        with pytest.warns(RecordWarning, match="may not start at rest: output q drifts"):
            sid.estimate(moving, sid.modelfile.model_from_toml(SP_TOML), method=method)
    with warnings.catch_warnings():
        warnings.simplefilter("error", RecordWarning)
        sid.estimate(_in_motion_record(None), sid.modelfile.model_from_toml(SP_TOML),
                     method="tdoe")


def test_the_rough_rigs_turbulence_in_its_trim_is_not_called_motion():
    for name in ("roll_doublet", "roll_112", "pitch_3211"):
        m = sid.datasets.load_maneuver("hawk_rough", name)
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            sid.estimation.prepare_maneuver(m, sid.rig.truth_model(m.meta["axis"]))
        assert not [w for w in caught if "start at rest" in str(w.message)], name


def test_coloured_residuals_are_noted_with_the_column_to_read():
    r = sid.estimate(sid.datasets.load_maneuver("hawk_rough", "yaw_3211"), "yaw",
                     method="tdoe")
    note = r.info["coloured_residuals"]
    assert "read std_error_corrected" in note and "n_r" in note
    white = _record(_sweep(np.arange(0, 30, 0.02), 2.0), np.arange(0, 30, 0.02),
                    input={"start_s": 2.0})
    assert "coloured_residuals" not in sid.estimate(white, _model()).info


def test_no_energy_on_a_coarse_grid_says_the_grid_may_miss_a_periodic_input():
    # a 3 s square wave over 70 periods: its lines (1/3, 1, 5/3 ... Hz) fall between a
    # 0.2 Hz grid's frequencies, though the input has plenty of energy in the band
    t = np.arange(0, 210, 0.02)
    de = 0.02 * np.sign(np.sin(2 * np.pi * t / 3.0 + 1e-9))
    with pytest.raises(sid.exceptions.IdentifiabilityError,
                       match="42 times coarser than the record's resolution.*try df_hz"):
        sid.estimate((t, de[None], response(t, de).T), _model(), df_hz=0.2,
                     band_hz=(0.3, 2.9))


def test_fdee_on_noisy_outputs_says_equation_error_is_biased_there():
    t = np.arange(0, 30, 0.02)
    de = _sweep(t, 2.0)
    y = response(t, de)
    z = y + np.random.default_rng(3).normal(0, 3 * y.std(axis=0), y.shape)   # SNR 1/3
    m = sid.Maneuver.from_arrays(t, {"de": de, "alpha": z[:, 0], "q": z[:, 1]},
                                 inputs=["de"], outputs=["alpha", "q"], input={"start_s": 2.0},
                                 units={"de": "rad", "alpha": "rad", "q": "rad/s"})
    with pytest.warns(sid.exceptions.FitWarning, match="equation error is biased toward zero"):
        sid.estimate(m, _model(), method="fdee")
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        sid.estimate(m, _model(), method="fdoe")
    assert not [w for w in caught if "equation error is biased" in str(w.message)]


def test_a_parameter_that_ends_on_its_bound_is_warned_of_not_reported_as_measured():
    # bounds that exclude the truth (Mde = -12): the fit stops on -10
    src = SP_TOML + "[bounds]\nMde = [-10.0, 0.0]\n"
    t = np.arange(0, 30, 0.02)
    m = _record(_sweep(t, 2.0), t, input={"start_s": 2.0})
    for method in ("fdoe", "tdoe"):
        with pytest.warns(sid.exceptions.IdentifiabilityWarning, match="Mde ended on its bound"):
            r = sid.estimate(m, sid.modelfile.model_from_toml(src), method=method)
        assert r.info["at_bounds"] == ["Mde"] and r.params["Mde"] == -10.0
    with warnings.catch_warnings():
        warnings.simplefilter("error", sid.exceptions.IdentifiabilityWarning)
        sid.estimate(m, _model(), method="fdoe")
