"""No confident numbers from data that cannot support them; no Hawk defaults (issue 9).

Each case of the issue: q ≡ 0 and constant records are refused by every
method; commands from one maneuver with responses from another warn that the
model explains little (R²); commands beyond the actuator's limits warn with
the sample count; a compat file for the wrong gyro warns; a command without an
actuator model, and an airspeed of 0, are errors; the paper's empirical column
appears only for the Hawk campaign.
"""

import json
import shutil
import warnings

import numpy as np
import pytest

import sidlib as sid
from sidlib.cli import main as cli_main
from sidlib.compat import estimate_compatibility
from sidlib.estimation import estimate
from sidlib.estimation.common import MIN_R_SQUARED
from sidlib.exceptions import (
    ActuatorLimitWarning,
    CompatibilityWarning,
    EstimationError,
    FitWarning,
    IdentifiabilityError,
)

METHODS = ["fdee", "fdoe", "tdoe"]


@pytest.fixture(scope="module")
def hawk():
    return sid.datasets.load_maneuver("hawk", "pitch_3211")


@pytest.fixture(scope="module")
def other():
    return sid.datasets.load_maneuver("hawk", "pitch_112")


@pytest.mark.parametrize("method", METHODS)
def test_an_output_that_does_not_vary_is_refused(hawk, method):
    m = hawk.copy(data=hawk.data.assign(q=0.0))
    with pytest.raises(IdentifiabilityError, match="q do not vary"):
        estimate(m, "pitch", method=method)


@pytest.mark.parametrize("method", METHODS)
def test_a_record_of_constants_is_refused(hawk, method):
    m = hawk.copy(data=hawk.data.assign(**{c: 0.3 for c in hawk.data.columns}))
    with pytest.raises(IdentifiabilityError, match="do not move"):
        estimate(m, "pitch", method=method)


def test_an_input_with_no_energy_in_the_band_is_refused():
    t = np.arange(0, 20, 0.01)
    u = np.sin(2 * np.pi * 8.0 * t)[None]          # all of it at 8 Hz
    tf = sid.models.transfer_function_model("lag", ["b"], ["a"], nominal={"a": 2.0, "b": 1.0})
    z = tf.simulate(t, u) + 1e-3 * np.random.default_rng(0).normal(size=(1, t.size))
    for method in ("fdee", "fdoe"):
        with pytest.raises(IdentifiabilityError, match="input u has no energy on the band"):
            sid.estimate((t, u, z), tf, method=method, band_hz=(0.1, 3.0))


@pytest.mark.parametrize("method", METHODS)
def test_responses_from_another_maneuver_warn_and_say_so(hawk, other, method):
    d = hawk.data.copy()
    for c in ("p", "q", "r", "phi", "theta", "psi"):
        d[c] = other.data[c].to_numpy()
    if method == "tdoe":
        # output error from the (wrong) frequency-domain start sees an unstable
        # model and refuses, pointing to fem: also no confident answer
        with warnings.catch_warnings(record=True) as seen:
            warnings.simplefilter("always")
            try:
                r = estimate(hawk.copy(data=d), "pitch", method=method)
            except sid.EstimationError as exc:
                assert "fem" in str(exc)
                return
        assert any(issubclass(w.category, FitWarning) for w in seen)
    else:
        with pytest.warns(FitWarning, match="explains little"):
            r = estimate(hawk.copy(data=d), "pitch", method=method)
    assert any("R²" in w for w in r.info["warnings"])
    assert min(s["r_squared"] for s in r.info["fit"].values()) < MIN_R_SQUARED


@pytest.mark.parametrize("method", METHODS)
def test_a_good_fit_has_no_warning_and_high_r_squared(hawk, method):
    # with its gyro checked first (the paper's order): without, the gyro's 2.6 % scale
    # error is the one warning
    raw = estimate(hawk, "pitch", method=method)
    assert len(raw.info["warnings"]) == 1 and "gyro q reads +2.6 %" in raw.info["warnings"][0]
    with warnings.catch_warnings():
        warnings.simplefilter("error", FitWarning)
        r = estimate(hawk, "pitch", method=method, compat=estimate_compatibility(hawk))
    assert r.info["warnings"] == []
    assert all(s["r_squared"] > 0.95 and s["theil"] < 0.1 for s in r.info["fit"].values())


def test_a_command_beyond_the_position_limit_warns_with_the_count(hawk):
    m = hawk.copy(data=hawk.data.assign(eta_cmd=hawk.data["eta_cmd"] * 40.0))   # 40 deg
    with pytest.warns(ActuatorLimitWarning, match=r"\d+ samples beyond the position limit ±25 deg"):
        r = estimate(m, "pitch", method="fdee")
    assert any("position limit" in w for w in r.info["warnings"])


def test_a_compat_file_for_another_gyro_warns(hawk, tmp_path):
    p = tmp_path / "compat.json"
    p.write_text(json.dumps({"lambda_r": -0.07, "b_r": -0.009}))
    with pytest.warns(CompatibilityWarning, match="covers r but not q"):
        estimate(hawk, "pitch", method="fdee", compat=p)


def test_a_command_without_an_actuator_model_is_refused(hawk):
    m = hawk.copy(actuator=None)
    with pytest.raises(EstimationError, match="gives no actuator model"):
        estimate(m, "pitch", method="fdee")
    # the user may ask for the paper's servo (what the campaign was flown with) ...
    paper = estimate(m, "pitch", method="fdee", servo="paper")
    side = estimate(hawk, "pitch", method="fdee")
    assert paper.params.to_numpy() == pytest.approx(side.params.to_numpy(), rel=1e-6)
    # ... or take the command for the deflection, which shows up in the delay
    none = estimate(m, "pitch", method="fdee", servo="none")
    assert none.params["tau_eta"] > side.params["tau_eta"] + 0.02
    # a measured deflection column needs no actuator at all
    d = sid.actuator.surface_deflection(hawk)
    meas = estimate(m.copy(data=m.data.assign(eta=d["eta"].to_numpy())), "pitch", method="fdee")
    assert meas.params.to_numpy() == pytest.approx(side.params.to_numpy(), rel=1e-6)


@pytest.mark.parametrize("v", [0.0, -30.0, float("nan"), None])
def test_airspeed_must_be_finite_and_positive(hawk, v):
    meta = dict(hawk.meta)
    if v is None:
        meta.pop("airspeed_mps")
    else:
        meta["airspeed_mps"] = v
    m = sid.Maneuver(hawk.data, meta, name="mine")
    with pytest.raises(EstimationError, match="mine: .*airspeed"):
        estimate(m, "pitch", method="fdee")
    r = estimate(m, "pitch", method="fdee", airspeed_mps=29.0356)     # the user's own value
    assert r.converged


def test_an_airspeed_a_model_does_not_use_is_an_error_not_ignored(tmp_path):
    roll = sid.datasets.load_maneuver("hawk", "roll_doublet")
    with pytest.raises(EstimationError, match="model roll uses no airspeed"):
        estimate(roll, "roll", method="fdee", airspeed_mps=45.0)
    toml = tmp_path / "loes.toml"
    shutil.copy(sid.datasets.data_root() / "examples" / "loes.toml", toml)
    loes = sid.read_maneuver(sid.datasets.data_root() / "examples" / "loes_record.csv")
    with pytest.raises(EstimationError, match="uses no airspeed"):
        estimate(loes, str(toml), method="fdee", airspeed_mps=45.0)


def test_empirical_column_only_for_the_hawk_campaign(hawk):
    assert "empirical" in estimate(hawk, "pitch", method="fdee").summary().columns
    mine = hawk.copy()
    mine.meta.pop("campaign")
    assert "empirical" not in estimate(mine, "pitch", method="fdee").summary().columns


def test_cli_refusals_exit_2_with_one_line(hawk, tmp_path, capsys):
    for f in ("pitch_3211.csv", "pitch_3211.json"):
        shutil.copy(hawk.path.with_name(f), tmp_path / f)
    meta = json.loads((tmp_path / "pitch_3211.json").read_text())
    del meta["actuator"]
    (tmp_path / "pitch_3211.json").write_text(json.dumps(meta))
    csv = str(tmp_path / "pitch_3211.csv")
    before = (tmp_path / "pitch_3211.json").read_bytes()
    assert cli_main(["estimate", csv, "--model", "pitch", "--method", "fdee"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "no actuator model" in err[0]
    assert cli_main(["estimate", csv, "--model", "pitch", "--method", "fdee",
                         "--servo", "paper"]) == 0
    capsys.readouterr()
    meta["airspeed_mps"] = 0
    (tmp_path / "pitch_3211.json").write_text(json.dumps(meta))
    assert cli_main(["estimate", csv, "--model", "pitch", "--servo", "paper"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    # the reader refuses it first, naming the key (0 is not "missing")
    assert len(err) == 1 and "airspeed_mps" in err[0] and "above 0" in err[0]
    (tmp_path / "pitch_3211.json").write_bytes(before)
    # a model file with an error: exit 2, one line naming the file
    bad = tmp_path / "bad.toml"
    bad.write_text('name = "x"\nkind = "state_space"\n')
    assert cli_main(["estimate", csv, "--model", str(bad), "--airspeed", "29"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "bad.toml" in err[0]
    assert (tmp_path / "pitch_3211.csv").read_bytes() == hawk.path.read_bytes()
    assert before == (tmp_path / "pitch_3211.json").read_bytes()   # the CLI changed nothing


def test_cli_q_zero_exits_2(hawk, tmp_path, capsys):
    import pandas as pd
    for f in ("pitch_3211.csv", "pitch_3211.json"):
        shutil.copy(hawk.path.with_name(f), tmp_path / f)
    df = pd.read_csv(tmp_path / "pitch_3211.csv")
    df["q"] = 0.0
    df.to_csv(tmp_path / "pitch_3211.csv", index=False)
    for method in METHODS:
        assert cli_main(["estimate", str(tmp_path / "pitch_3211.csv"), "--model", "pitch",
                             "--method", method]) == 2
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and "q do not vary" in err[0]


# -- a parameter left out of the fit keeps its value: never the Hawk's, unsaid ---------------

@pytest.fixture(scope="module")
def at_45_mps():
    """A record of another aircraft: the virtual rig's pitch record, declared at 45 m/s."""
    return sid.rig.simulate_maneuver("pitch", "3-2-1-1", seed=0).copy(airspeed_mps=45.0)


def test_a_fixed_parameter_at_the_papers_value_is_warned_of(at_45_mps):
    """Before: V_T silently fixed at the Hawk's 29.0356 m/s on a record flown at 45."""
    with pytest.warns(sid.exceptions.PaperValueWarning,
                      match=r"Table 2 values for the Hawk: V_T = 29.0356 m/s"):
        r = estimate(at_45_mps, "pitch", method="fdee", free=["m_w", "m_q", "m_eta", "tau_eta"])
    assert any("V_T = 29.0356" in w for w in r.info["warnings"])


def test_every_fixed_paper_value_is_named():
    m = sid.rig.simulate_maneuver("roll", "3-2-1-1", seed=1)
    with pytest.warns(sid.exceptions.PaperValueWarning, match=r"l_xi = -4.3589 .*tau_xi = 0.2009 s"):
        estimate(m, "roll", method="fdee", free=["l_p"])


@pytest.mark.parametrize("case", ["own value", "all estimated", "the paper's campaign"])
def test_no_warning_when_the_values_are_the_users_or_the_papers_own_record(at_45_mps, hawk,
                                                                           case):
    free = ["m_w", "m_q", "m_eta", "tau_eta"]
    record, model = at_45_mps, "pitch"
    if case == "own value":
        model = sid.models.pitch_model(45.0).with_values(V_T=45.0)
    elif case == "all estimated":
        free = None
    else:
        record = hawk
    with warnings.catch_warnings():
        warnings.simplefilter("error", sid.exceptions.PaperValueWarning)
        estimate(record, model, method="fdee", free=free)


def test_a_misspelt_start_name_is_an_error_not_ignored(hawk):
    with pytest.raises(EstimationError, match="'m_qq' is not a parameter of model pitch"):
        estimate(hawk, "pitch", start={"m_qq": -3.0})
    # the estimators' own parameters and another fit's estimates are starts too
    tdoe = estimate(hawk, "pitch", method="tdoe", start={"m_q": -3.0, "bias_q": 0.0})
    assert tdoe.converged
    assert estimate(hawk, "pitch", method="tdoe", start=estimate(hawk, "pitch")).converged


def _short_period_at(fs, folder=None):
    from short_period import response
    t = np.arange(int(12 * fs)) / fs
    de = np.where((t >= 1.0) & (t < 2.0), 0.03, 0.0) - np.where((t >= 2.0) & (t < 3.0), 0.03, 0.0)
    y = response(t, de)
    m = sid.Maneuver.from_arrays(t, {"de": de, "alpha": y[:, 0], "q": y[:, 1]}, name="sp5",
                                 inputs=["de"], outputs=["alpha", "q"],
                                 units={"de": "rad", "alpha": "rad", "q": "rad/s"})
    return m if folder is None else sid.write_maneuver(m, folder / "sp5.csv")[0]


@pytest.mark.parametrize("method", ["fdee", "fdoe"])
def test_a_record_too_slow_for_the_default_band_says_the_default_is_the_problem(method):
    # 5 Hz: Nyquist 2.5 Hz, below the default band's 3 Hz; the refusal named a band edge
    # "3 Hz" the user never gave
    from short_period import SP_TOML
    with pytest.raises(sid.exceptions.ManeuverError,
                       match=r"default band's upper edge 3 Hz .*Nyquist frequency 2\.5 Hz.*"
                             r"give band_hz \(--band\) below 2\.5 Hz"):
        estimate(_short_period_at(5.0), sid.modelfile.model_from_toml(SP_TOML), method=method)


def test_the_cli_names_the_default_band_of_a_record_too_slow_for_it(tmp_path, capsys):
    from short_period import SP_TOML
    (tmp_path / "sp.toml").write_text(SP_TOML)
    csv = _short_period_at(5.0, tmp_path)
    assert cli_main(["estimate", str(csv), "--model", str(tmp_path / "sp.toml")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "default band's upper edge 3 Hz" in err[0] and "--band" in err[0]


@pytest.mark.parametrize("kw", [{"estimate_x0": True}, {"bias": True}])
def test_tdoe_names_a_flag_where_it_needs_a_list_of_names(kw):
    # estimate_x0=True (validate's flag) ended in "TypeError: 'bool' object is not iterable"
    from short_period import SP_TOML
    m = _short_period_at(50.0)
    with pytest.raises(EstimationError, match=rf"{next(iter(kw))} must be a list of names, e\.g\."):
        estimate(m, sid.modelfile.model_from_toml(SP_TOML), method="tdoe", **kw)


def test_tdoe_takes_one_name_alone_as_a_list_of_one():
    # estimate_x0="alpha" was read as its letters ("'a' is not a state")
    from short_period import SP_TOML
    m = _short_period_at(50.0)
    model = sid.modelfile.model_from_toml(SP_TOML)
    one = estimate(m, model, method="tdoe", estimate_x0="alpha", bias="q")
    listed = estimate(m, model, method="tdoe", estimate_x0=["alpha"], bias=["q"])
    assert "x0_alpha" in one.params.index and "bias_q" in one.params.index
    np.testing.assert_allclose(one.params, listed.params, rtol=1e-12)
