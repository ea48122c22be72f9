"""sidlib estimate's options on a user's generic record: --df, --servo, --airspeed,
--boundary, --bias, --estimate-x0, --no-detrend (and validate's)."""

import json

import numpy as np
import pytest

from sidlib.actuator import PAPER_SERVO
from sidlib.cli import main
from sidlib.exceptions import ModelError
from sidlib.io import Maneuver, write_maneuver
from sidlib.modelfile import load_model
from sidlib.rig import simulate_maneuver

from short_period import SP_TOML, TRUTH, response


def _3211(t, start=1.0, width=0.4, amp=np.deg2rad(2.0)):
    u, s = np.zeros_like(t), start
    for n, sign in ((3, 1), (2, -1), (1, 1), (1, -1)):
        u[(t >= s) & (t < s + n * width)] = sign * amp
        s += n * width
    return u


def _short_period_record(folder, name, *, command, servo=None, seed=0):
    """A 12 s, 50 Hz generic record of the short period; the input column is
    ``de_cmd`` (the deflection ``servo`` makes of it, the command held between
    samples) when ``command``, else ``de``."""
    k = 10                                          # simulated on a 500 Hz grid
    t = np.arange(0, 12.0, 0.02)
    cmd = _3211(t)
    tf = np.arange(t.size * k) * 0.02 / k
    de = np.repeat(cmd, k) if servo is None else servo.simulate(tf, np.repeat(cmd, k))
    y = response(tf, de)[::k]
    rng = np.random.default_rng(seed)
    z = y + rng.normal(0, np.deg2rad([0.05, 0.1]), y.shape)
    u = "de_cmd" if command else "de"
    m = Maneuver.from_arrays(t, {u: cmd, "alpha": z[:, 0], "q": z[:, 1]}, name=name,
                             inputs=[u], outputs=["alpha", "q"],
                             units={"t": "s", u: "deg", "alpha": "deg", "q": "deg/s"})
    return write_maneuver(m, folder / f"{name}.csv", float_format="%.8f")[0]


@pytest.fixture
def sp_model(tmp_path):
    p = tmp_path / "sp.toml"
    p.write_text(SP_TOML)
    return p


def _estimates(out):
    rows = {}
    for line in out.splitlines():
        parts = line.split()
        if parts and parts[0] in TRUTH:
            rows[parts[0]] = float(parts[1])
    return rows


# -- --df ------------------------------------------------------------------------------

@pytest.mark.parametrize("df, words", [("0.0001", "finer than a tenth"),
                                       ("1", "leaves 3 frequencies"),
                                       ("5", "too coarse"),
                                       ("0", "positive and finite"),
                                       ("nan", "positive and finite")])
def test_a_df_the_record_cannot_support_is_one_line_status_2(tmp_path, capsys, sp_model, df,
                                                             words):
    rec = _short_period_record(tmp_path, "r", command=False)
    assert main(["estimate", str(rec), "--model", str(sp_model), "--df", df]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and words in err[0] and "df_hz" in err[0], err


# -- --servo on a generic record's command column --------------------------------------

def test_servo_paper_passes_a_generic_command_column_through_the_servo(tmp_path, capsys,
                                                                      sp_model):
    rec = _short_period_record(tmp_path, "c", command=True, servo=PAPER_SERVO)
    assert main(["estimate", str(rec), "--model", str(sp_model), "--servo", "paper"]) == 0
    paper = _estimates(capsys.readouterr().out)
    assert main(["estimate", str(rec), "--model", str(sp_model), "--servo", "none"]) == 0
    none = _estimates(capsys.readouterr().out)
    assert set(paper) == set(TRUTH)
    for k, v in TRUTH.items():
        if k != "Zde":          # Zde is small and loosely determined either way
            assert paper[k] == pytest.approx(v, rel=0.05), (k, paper[k])
    # the servo's lag is what --servo none gets wrong
    assert abs(none["Mde"] - TRUTH["Mde"]) > 5 * abs(paper["Mde"] - TRUTH["Mde"])


# -- --airspeed ------------------------------------------------------------------------

def _pitch_record(folder, name, *, drop_airspeed=False, generic=False):
    """A simulated rig pitch run (its sidecar at the run's airspeed), optionally without the
    airspeed, or rewritten as a generic record (inputs/outputs, no axis or airspeed)."""
    m = simulate_maneuver("pitch", "3-2-1-1", seed=3, duration_s=12.0)
    csv, js = write_maneuver(m, folder / f"{name}.csv", float_format="%.6f")
    meta = json.loads(js.read_text())
    if drop_airspeed or generic:
        meta.pop("airspeed_mps")
    if generic:
        meta.pop("axis")
        meta.update(inputs=["eta_cmd"], outputs=["q", "theta"])
    js.write_text(json.dumps(meta))
    return csv


def _one_line(capsys, words):
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and words in err[0], err
    return err[0]


def test_airspeed_on_a_model_that_uses_none_is_an_error(tmp_path, capsys, sp_model):
    rec = _short_period_record(tmp_path, "r", command=False)
    for v in ("0", "45"):
        assert main(["estimate", str(rec), "--model", str(sp_model), "--airspeed", v]) == 2
        _one_line(capsys, "uses no airspeed")
    rig = _pitch_record(tmp_path, "p")
    assert main(["estimate", str(rig), "--model", "roll", "--airspeed", "30"]) == 2
    _one_line(capsys, "model roll uses no airspeed")


def test_load_model_refuses_an_airspeed_it_would_not_use(sp_model):
    with pytest.raises(ModelError, match="uses no airspeed"):
        load_model(sp_model, airspeed_mps=30.0)
    with pytest.raises(ModelError, match="uses no airspeed"):
        load_model("roll", airspeed_mps=30.0)


def test_airspeed_that_contradicts_the_sidecar_is_an_error_and_an_equal_one_is_not(
        tmp_path, capsys):
    rec = _pitch_record(tmp_path, "p")
    v = json.loads(rec.with_suffix(".json").read_text())["airspeed_mps"]
    assert main(["estimate", str(rec), "--model", "pitch", "--airspeed", f"{v + 15}"]) == 2
    _one_line(capsys, "contradicts")
    assert main(["estimate", str(rec), "--model", "pitch", "--airspeed", "0"]) == 2
    _one_line(capsys, "must be a finite positive number")           # 0 is an error
    assert main(["estimate", str(rec), "--model", "pitch", "--airspeed", f"{v}",
                 "--json", str(tmp_path / "e.json")]) == 0
    d = json.loads((tmp_path / "e.json").read_text())
    assert d["model"]["definition"]["airspeed_mps"] == v


def test_airspeed_supplies_a_generic_records_missing_airspeed(tmp_path, capsys):
    rec = _pitch_record(tmp_path, "g", generic=True)
    assert main(["estimate", str(rec), "--model", "pitch"]) == 2
    _one_line(capsys, "needs the airspeed")
    assert main(["estimate", str(rec), "--model", "pitch", "--airspeed", "45",
                 "--json", str(tmp_path / "e.json")]) == 0
    d = json.loads((tmp_path / "e.json").read_text())
    assert d["model"]["definition"]["airspeed_mps"] == 45.0


def test_a_rig_sidecar_without_airspeed_says_to_add_it_even_with_airspeed(tmp_path, capsys):
    rec = _pitch_record(tmp_path, "b", drop_airspeed=True)
    assert main(["estimate", str(rec), "--model", "pitch", "--airspeed", "45"]) == 2
    line = _one_line(capsys, "column airspeed_mps: missing required key")
    assert '"airspeed_mps": 45' in line


# -- --boundary ------------------------------------------------------------------------

def test_boundary_fits_a_record_that_ends_in_motion_without_the_warning(tmp_path, capsys,
                                                                       sp_model):
    t = np.arange(0, 20, 0.02)
    de = np.where(t > 2, np.deg2rad(1.0) * np.sin(2 * np.pi * t), 0.0)    # a sine to the end
    z = response(t, de) + np.random.default_rng(1).normal(0, np.deg2rad([0.03, 0.06]),
                                                           (t.size, 2))
    m = Maneuver.from_arrays(t, {"de": de, "alpha": z[:, 0], "q": z[:, 1]}, name="end",
                             inputs=["de"], outputs=["alpha", "q"], input={"start_s": 2.0},
                             units={"t": "s", "de": "rad", "alpha": "rad", "q": "rad/s"})
    rec = write_maneuver(m, tmp_path / "end.csv", float_format="%.9f")[0]
    assert main(["estimate", str(rec), "--model", str(sp_model)]) == 0
    assert "does not end at rest" in capsys.readouterr().err
    assert main(["estimate", str(rec), "--model", str(sp_model), "--boundary"]) == 0
    out, err = capsys.readouterr()
    assert "does not end at rest" not in err and "xT_q" in out
    est = _estimates(out)
    assert est["Za"] == pytest.approx(TRUTH["Za"], rel=0.1)
    assert main(["estimate", str(rec), "--model", str(sp_model), "--boundary",
                 "--method", "tdoe"]) == 2
    _one_line(capsys, "--boundary is an option of fdoe")


# -- --estimate-x0, --no-detrend, --bias ---------------------------------------------------

def _moving_record(folder, seed=0):
    """A short period released at alpha 0.02 rad, q 0.1 rad/s, the 3-2-1-1 from 0.5 s."""
    from scipy import signal
    t = np.arange(0, 12, 0.02)
    de = _3211(t, start=0.5)
    A = [[TRUTH["Za"], 1.0], [TRUTH["Ma"], TRUTH["Mq"]]]
    x = signal.lsim((A, [[TRUTH["Zde"]], [TRUTH["Mde"]]], np.eye(2), np.zeros((2, 1))), de, t,
                    X0=[0.02, 0.1])[1]
    z = x + np.random.default_rng(seed).normal(0, [5e-4, 1e-3], x.shape)
    m = Maneuver.from_arrays(t, {"de": de, "alpha": z[:, 0], "q": z[:, 1]}, name="moving",
                             inputs=["de"], outputs=["alpha", "q"],
                             units={"t": "s", "de": "rad", "alpha": "rad", "q": "rad/s"})
    return write_maneuver(m, folder / "moving.csv", float_format="%.9f")[0]


def _errors(path):
    """Largest error against the truth: relative, and in corrected standard errors."""
    d = json.loads(path.read_text())["params"]
    return (max(abs(d[k]["estimate"] / v - 1) for k, v in TRUTH.items()),
            max(abs(d[k]["estimate"] - v) / d[k]["std_error_corrected"] for k, v in TRUTH.items()))


def test_a_record_that_starts_in_motion_is_fitted_with_its_initial_state(tmp_path, capsys,
                                                                      sp_model):
    rec = _moving_record(tmp_path)
    a, b = tmp_path / "a.json", tmp_path / "b.json"
    assert main(["estimate", str(rec), "--model", str(sp_model), "--method", "tdoe",
                 "--json", str(a)]) == 0
    err = capsys.readouterr().err
    assert "may not start at rest" in err and "--estimate-x0 STATE ... --no-detrend" in err
    assert _errors(a)[0] > 0.1                          # the warning is right: 10 % off
    assert main(["estimate", str(rec), "--model", str(sp_model), "--method", "tdoe",
                 "--estimate-x0", "alpha", "q", "--no-detrend", "--json", str(b)]) == 0
    out, err = capsys.readouterr()
    assert "may not start at rest" not in err and "x0_q" in out
    rel, in_se = _errors(b)
    assert rel < 0.05 and in_se < 3.5
    x0 = json.loads(b.read_text())["params"]["x0_alpha"]
    assert x0["estimate"] == pytest.approx(0.02, abs=4 * x0["std_error"])
    # and validate predicts it the same way, when asked
    assert main(["validate", str(b), str(rec)]) == 0
    plain = capsys.readouterr().out
    assert main(["validate", str(b), str(rec), "--estimate-x0", "--no-detrend"]) == 0
    fitted = capsys.readouterr().out
    assert "initial states" in fitted and "initial states" not in plain
    assert "flagged: none" in fitted and "flagged: alpha" in plain


def test_bias_adds_an_output_bias_to_tdoe(tmp_path, capsys, sp_model):
    rec = _short_period_record(tmp_path, "r", command=False)
    assert main(["estimate", str(rec), "--model", str(sp_model), "--method", "tdoe",
                 "--bias", "q", "--json", str(tmp_path / "e.json")]) == 0
    assert "bias_q" in json.loads((tmp_path / "e.json").read_text())["params"]


@pytest.mark.parametrize("words, method, message", [
    (["--bias", "q"], "fdoe", "--bias is an option of tdoe and fem"),
    (["--bias", "q"], "fdee", "--bias is an option of tdoe and fem"),
    (["--estimate-x0", "q"], "fem", "--estimate-x0 is an option of tdoe"),
    (["--estimate-x0", "beta"], "tdoe", "'beta' is not a state of short_period"),
    (["--bias", "r"], "tdoe", "'r' is not an output of short_period"),
])
def test_bias_and_initial_states_are_refused_where_they_do_not_apply(tmp_path, capsys,
                                                                     sp_model, words, method,
                                                                     message):
    rec = _short_period_record(tmp_path, "r", command=False)
    assert main(["estimate", str(rec), "--model", str(sp_model), "--method", method,
                 *words]) == 2
    _one_line(capsys, message)
