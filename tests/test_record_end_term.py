"""A record cut while its response still moves warns in fdoe and fdee (the end-term check).

The frequency-domain methods leave out the end term ``x(T) e^{-jωT}``.  A record
whose input is over and whose outputs are back near their starting level, but
still oscillating, passes the record check (``not_at_rest``), yet biases fdoe by
several standard errors.  The fit itself predicts that bias: one Gauss-Newton step
with the end state fitted (``result.info["end_term_shift"]``, in standard errors).
It warns past ``END_TERM_SHIFT`` (one standard error); it does not on the
committed records nor on the rough rig's turbulent ones.

A generic short period (``short_period.py``) and the virtual rig, simulated here.
"""

import pathlib
import warnings

import numpy as np
import pytest

import sidlib as sid
from sidlib.estimation.common import END_TERM_SHIFT, not_at_rest
from sidlib.exceptions import RecordWarning
from short_period import SP_TOML, noisy_record, response

NEW = "fitting its end state would move"


def _model():
    return sid.modelfile.model_from_toml(SP_TOML)


def _cut_3211(duration_s, seed=0):
    """The short period's 3-2-1-1 (0.5 s pulses, over at 4.5 s), cut at ``duration_s``."""
    t = np.arange(0, duration_s, 0.02)
    de = 0.03 * sid.inputs.multistep("3-2-1-1", t, pulse_width_s=0.5, start_s=1.0)
    y = response(t, de)
    return noisy_record(t, de, y, seed, input={"start_s": 1.0})


def _fit(m, model, method, **kw):
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        r = sid.estimate(m, model, method=method, **kw)
    return r, [str(w.message) for w in caught if issubclass(w.category, RecordWarning)]


def _worst(r):
    shift = r.info["end_term_shift"]
    k = max(shift, key=lambda k: abs(shift[k]))
    return k, shift[k]


def test_a_record_cut_while_the_response_still_moves_passes_the_record_check():
    m = _cut_3211(4.7)                 # 0.2 s after the input: the response rings on
    t, U, Z = sid.estimation.prepare_maneuver(m, _model())
    assert not_at_rest(t, U, Z) == ([], [])


def test_fdoe_warns_when_the_end_term_would_move_an_estimate_by_a_standard_error():
    m = _cut_3211(4.7)
    r, msgs = _fit(m, _model(), "fdoe")
    k, shift = _worst(r)
    assert abs(shift) > 3 * END_TERM_SHIFT
    assert len(msgs) == 1 and NEW in msgs[0] and k in msgs[0]
    assert "boundary=True (--boundary)" in msgs[0] and "tdoe" in msgs[0]


def test_the_predicted_move_is_what_fitting_the_end_state_does():
    # the check's number against fdoe with boundary=True on the same record
    for duration in (4.7, 5.5):
        m = _cut_3211(duration)
        r, _ = _fit(m, _model(), "fdoe")
        rb, msgs = _fit(m, _model(), "fdoe", boundary=True)
        assert not msgs                                  # its end terms are fitted
        k, shift = _worst(r)
        moved = (rb.params[k] - r.params[k]) / r.std_errors[k]
        assert shift == pytest.approx(moved, rel=0.3), (duration, k)


def test_the_book_campaigns_4_s_pitch_record_warns_and_boundary_does_not():
    # book/06_campaign.ipynb with duration_s 4: m_q 4.3 standard errors off, silently
    m = sid.rig.simulate_maneuver("pitch", "3-2-1-1", duration_s=4.0, seed=3)
    r, msgs = _fit(m, "pitch", "fdoe")
    assert _worst(r)[0] == "m_q" and any(NEW in s and "m_q" in s for s in msgs)
    rb, msgs = _fit(m, "pitch", "fdoe", boundary=True)
    assert not msgs
    assert abs(rb.params["m_q"] - m.truth["m_q"]) < 3 * rb.std_errors["m_q"]


def test_fdee_warns_on_the_rigs_roll_doublet_cut_at_2_s():
    m = sid.rig.simulate_maneuver("roll", "doublet", duration_s=2.0, seed=1)
    t, U, Z = sid.estimation.prepare_maneuver(m, sid.rig.truth_model("roll"))
    assert not_at_rest(t, U, Z) == ([], [])
    r, msgs = _fit(m, "roll", "fdee")
    assert abs(_worst(r)[1]) > END_TERM_SHIFT
    assert len(msgs) == 1 and NEW in msgs[0] and "--method fdoe --boundary" in msgs[0]


def test_fdee_in_transfer_function_form_has_the_check_too():
    tf = sid.models.transfer_function_model("q_de", ["b1", "b0"], ["a1", "a0"],
                                            input="de", output="q")
    r, msgs = _fit(_cut_3211(4.7), tf, "fdee")
    assert abs(_worst(r)[1]) > END_TERM_SHIFT and any(NEW in s for s in msgs)
    r, msgs = _fit(_cut_3211(12.0), tf, "fdee")
    assert abs(_worst(r)[1]) < 0.1 and not msgs


@pytest.mark.parametrize("method", ["fdoe", "fdee"])
def test_a_fully_decayed_record_has_a_negligible_end_term_and_does_not_warn(method):
    r, msgs = _fit(_cut_3211(12.0), _model(), method)
    assert abs(_worst(r)[1]) < 0.1 and not msgs


def test_tdoe_and_boundary_fits_carry_no_end_term_check():
    m = _cut_3211(4.7)
    for method, kw in (("tdoe", {}), ("fdoe", {"boundary": True})):
        r, msgs = _fit(m, _model(), method, **kw)
        assert "end_term_shift" not in r.info and not any(NEW in s for s in msgs)


def test_the_record_check_warns_first_and_alone():
    # an input still moving at the end: the record's own warning, not a second one
    t = np.arange(0, 20, 0.02)
    de = np.where(t > 2, 0.02 * np.sin(2 * np.pi * t), 0.0)
    y = response(t, de)
    m = sid.Maneuver.from_arrays(t, {"de": de, "alpha": y[:, 0], "q": y[:, 1]},
                                 inputs=["de"], outputs=["alpha", "q"],
                                 units={"de": "rad", "alpha": "rad", "q": "rad/s"},
                                 input={"start_s": 2.0})
    _, msgs = _fit(m, _model(), "fdoe")
    assert len(msgs) == 1 and "input de still moves" in msgs[0]


_COMMITTED = [(c, n) for c in ("hawk", "hawk_rough") for n in sid.rig.HAWK_CAMPAIGN]


@pytest.mark.parametrize("campaign,name", _COMMITTED)
def test_no_committed_rig_record_warns_of_its_end_term(campaign, name):
    m = sid.datasets.load_maneuver(campaign, name)
    for method in ("fdoe", "fdee"):
        r, msgs = _fit(m, m.meta["axis"], method)
        assert abs(_worst(r)[1]) < 0.5, (method, r.info["end_term_shift"])
        # roll 1-1-2 ends at a new roll angle: the record check says so, on purpose
        expected = 1 if name == "roll_112" else 0
        assert len(msgs) == expected and not any(NEW in s for s in msgs), msgs


def test_the_example_record_does_not_warn_of_its_end_term():
    ex = pathlib.Path(__file__).resolve().parents[1] / "data" / "examples"
    m = sid.read_maneuver(ex / "loes_record.csv")
    model = sid.modelfile.load_model(ex / "loes.toml")
    for method in ("fdoe", "fdee"):
        r, msgs = _fit(m, model, method)
        assert abs(_worst(r)[1]) < 0.5 and not msgs


@pytest.mark.parametrize("seed", [11, 12])
def test_the_rough_rig_with_turbulence_does_not_warn_of_its_end_term(seed):
    for name, (axis, shape) in sid.rig.HAWK_CAMPAIGN.items():
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")        # a roll at the rig's stop, say
            m = sid.rig.simulate_maneuver(axis, shape, seed=seed, **sid.rig.ROUGH_RIG)
        for method in ("fdoe", "fdee"):
            r, msgs = _fit(m, axis, method)
            assert abs(_worst(r)[1]) < END_TERM_SHIFT, (name, method)
            assert not any(NEW in s for s in msgs), (name, method)
