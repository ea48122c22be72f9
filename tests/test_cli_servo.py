"""``sidlib servo BENCH.csv ...``: a user's servo fitted from their bench records into a
SERVO.json, which ``sidlib estimate/validate --servo SERVO.json`` then use.

The servos here are not the paper's; nothing of the paper's servo may enter the JSON.
"""

import dataclasses
import hashlib
import json

import numpy as np
import pytest

import sidlib as sid
from sidlib.actuator import PAPER_SERVO, Servo
from sidlib.bench import bench_sweep
from sidlib.cli import main
from sidlib.io import Maneuver, write_maneuver

from short_period import SP_TOML, TRUTH
from test_cli_estimate_options import _short_period_record

OWN = Servo(35.0, 0.45)            # a user's servo: neither the paper's wn 22 nor zeta 0.67
SIDECAR_KEYS = {"wn", "zeta", "gain", "rate_limit_dps", "position_limit_deg"}


def _bench(folder, servo, stem="bench", **kw):
    """Bench runs of ``servo`` written as maneuver files; their CSV paths (as str)."""
    kw = {"duration_s": 30.0, "repeats": 3, "seed": 0} | kw
    return [str(write_maneuver(r, folder / f"{stem}_{i + 1}.csv")[0])
            for i, r in enumerate(bench_sweep(servo, **kw))]


def _servo_json(capsys, folder, runs, *extra, name="servo.json"):
    out = folder / name
    assert main(["servo", *runs, *extra, "--json", str(out)]) == 0, capsys.readouterr().err
    captured = capsys.readouterr()
    return json.loads(out.read_text()), captured.out, captured.err


def _digest(paths):
    return {p: hashlib.sha256(open(p, "rb").read()).hexdigest() for p in paths}


@pytest.fixture(scope="module")
def own_bench(tmp_path_factory):
    return _bench(tmp_path_factory.mktemp("bench"), OWN)


# -- the fit ---------------------------------------------------------------------------

def test_the_fitted_wn_and_zeta_of_a_users_servo_are_within_three_standard_errors(
        tmp_path, capsys, own_bench):
    doc, out, err = _servo_json(capsys, tmp_path, own_bench)
    p = doc["params"]
    for name, truth in (("wn_rad_s", OWN.wn_rad_s), ("zeta", OWN.zeta)):
        assert abs(p[name]["estimate"] - truth) < 3 * p[name]["std_error"], (name, p[name])
        assert 0 < p[name]["std_error"] < 0.05 * truth
    # the printed table: estimate, std_error, unit, as the estimate's
    row = next(line.split() for line in out.splitlines() if line.startswith("wn_rad_s"))
    assert float(row[1]) == pytest.approx(p["wn_rad_s"]["estimate"], rel=1e-5)
    assert row[3] == "rad/s"
    assert "residual variance" in out and err == ""
    # simulated runs: their sidecars' truth beside the estimate, as estimate shows it
    assert "truth" in out.splitlines()[0] and float(row[4]) == OWN.wn_rad_s


def test_a_linkage_gain_is_fitted_with_fit_gain_and_written_to_the_servo(tmp_path, capsys):
    truth = dataclasses.replace(OWN, gain=0.8)
    doc, _, err = _servo_json(capsys, tmp_path, _bench(tmp_path, truth), "--fit-gain")
    g = doc["params"]["gain"]
    assert abs(g["estimate"] - 0.8) < 3 * g["std_error"]
    assert doc["servo"]["gain"] == g["estimate"] and "does not fit" not in err


def test_the_servo_json_holds_exactly_the_sidecar_keys_of_what_was_measured(
        tmp_path, capsys, own_bench):
    doc, _, _ = _servo_json(capsys, tmp_path, own_bench)
    assert set(doc["servo"]) == {"wn", "zeta"}      # no gain assumed, no limit borrowed
    assert doc["servo"]["wn"] == doc["params"]["wn_rad_s"]["estimate"]
    assert doc["servo"]["zeta"] == doc["params"]["zeta"]["estimate"]
    for key in ("params", "correlation", "covariance", "band_hz", "n_freq", "n_averages",
                "residual_variance", "converged", "surface", "records", "warnings"):
        assert key in doc, key
    assert doc["n_averages"] == 3 and doc["surface"] == "eta" and doc["records"] == own_bench
    assert 0.3 < doc["residual_variance"] < 2.0
    doc, _, _ = _servo_json(capsys, tmp_path, own_bench, "--position-limit", "18",
                            name="with_limit.json")
    assert set(doc["servo"]) == {"wn", "zeta", "position_limit_deg"}
    assert doc["servo"]["position_limit_deg"] == 18.0
    assert set(doc["servo"]) <= SIDECAR_KEYS
    assert Servo.from_json(tmp_path / "with_limit.json") == Servo(
        doc["servo"]["wn"], doc["servo"]["zeta"], position_limit_deg=18.0)


def test_any_surface_name_of_a_generic_bench_record_is_fitted(tmp_path, capsys):
    runs = []
    for i, r in enumerate(bench_sweep(OWN, duration_s=30.0, repeats=2, seed=1)):
        m = Maneuver.from_arrays(r.t, {"flap_cmd": r["eta_cmd"], "flap": r["eta"]},
                                 name=f"flap_{i}", inputs=["flap_cmd"], outputs=["flap"],
                                 units={"t": "s", "flap_cmd": "deg", "flap": "deg"})
        runs.append(str(write_maneuver(m, tmp_path / f"flap_{i}.csv")[0]))
    doc, _, _ = _servo_json(capsys, tmp_path, runs)
    assert doc["surface"] == "flap"
    p = doc["params"]["wn_rad_s"]
    assert abs(p["estimate"] - OWN.wn_rad_s) < 3 * p["std_error"]


# -- the rate limit ----------------------------------------------------------------------

def test_a_binding_rate_limit_is_measured_in_large_amplitude_runs_and_written(tmp_path, capsys):
    truth = dataclasses.replace(OWN, rate_limit_dps=250.0)
    small = _bench(tmp_path, truth, "small", amplitude_deg=2.0)
    large = _bench(tmp_path, truth, "large", amplitude_deg=20.0, seed=1)
    doc, out, err = _servo_json(capsys, tmp_path, small, "--rate-limit", *large)
    assert doc["rate_limit"]["binding"] is True and doc["rate_limit"]["records"] == large
    assert doc["servo"]["rate_limit_dps"] == pytest.approx(250.0, rel=0.05)
    assert set(doc["servo"]) == {"wn", "zeta", "rate_limit_dps"}
    p = doc["params"]["wn_rad_s"]             # the small sweep, where the limit does not bind
    assert abs(p["estimate"] - OWN.wn_rad_s) < 3 * p["std_error"]
    assert "rate limit: 2" in out and "does not bind" not in err


def test_a_rate_limit_that_does_not_bind_is_a_warning_and_stays_out_of_the_servo(
        tmp_path, capsys, own_bench):
    doc, out, err = _servo_json(capsys, tmp_path, own_bench, "--rate-limit")
    assert "rate_limit_dps" not in doc["servo"]
    assert doc["rate_limit"]["binding"] is False and doc["rate_limit"]["records"] == own_bench
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("sidlib: warning:")
    assert "does not bind" in lines[0] and "lower bound" in out
    assert any("does not bind" in w for w in doc["warnings"])


def test_a_binding_rate_limit_in_the_fitted_runs_warns_that_the_model_does_not_fit(
        tmp_path, capsys):
    runs = _bench(tmp_path, dataclasses.replace(OWN, rate_limit_dps=250.0), amplitude_deg=20.0)
    doc, _, err = _servo_json(capsys, tmp_path, runs, "--rate-limit")
    assert doc["servo"]["rate_limit_dps"] == pytest.approx(250.0, rel=0.05)
    assert "sidlib: warning: fit_servo: the second-order model does not fit" in err
    assert any("does not fit" in w for w in doc["warnings"])


# -- estimate and validate with the fitted servo ----------------------------------------

@pytest.fixture(scope="module")
def slow_servo_case(tmp_path_factory):
    """A short-period record whose command went through a slow user servo, its bench runs'
    SERVO.json, and the model file."""
    d = tmp_path_factory.mktemp("roundtrip")
    truth = Servo(15.0, 0.5)
    runs = _bench(d, truth, seed=4)
    assert main(["servo", *runs, "--json", str(d / "servo.json")]) == 0
    (d / "sp.toml").write_text(SP_TOML)
    rec = _short_period_record(d, "sp", command=True, servo=truth, seed=2)
    other = _short_period_record(d, "sp_other", command=True, servo=truth, seed=3)
    return d, truth, rec, other


def _with_actuator(rec, servo):
    """A copy of the record whose sidecar states ``servo`` (the truth) as its actuator."""
    src = rec.with_suffix(".json")
    meta = json.loads(src.read_text()) | {"actuator": servo.to_metadata()}
    out = rec.with_name(rec.stem + "_true.csv")
    out.write_bytes(rec.read_bytes())
    out.with_suffix(".json").write_text(json.dumps(meta))
    return out


def _estimate(rec, model, *servo):
    out = rec.with_name(f"est_{rec.stem}_{len(servo) and servo[-1].replace('/', '_')}.json")
    assert main(["estimate", str(rec), "--model", str(model), *servo, "--json", str(out),
                 "--overwrite"]) == 0
    return json.loads(out.read_text())["params"]


def test_estimate_with_the_fitted_servo_json_agrees_with_the_true_servo(slow_servo_case,
                                                                        capsys):
    d, truth, rec, _ = slow_servo_case
    fitted = _estimate(rec, d / "sp.toml", "--servo", str(d / "servo.json"))
    true = _estimate(_with_actuator(rec, truth), d / "sp.toml")
    none = _estimate(rec, d / "sp.toml", "--servo", "none")
    for k in TRUTH:
        assert abs(fitted[k]["estimate"] - true[k]["estimate"]) < 0.2 * true[k]["std_error"], k
    # the servo matters: without it Mde is far off what the true servo gives
    gap = abs(none["Mde"]["estimate"] - true["Mde"]["estimate"])
    assert gap > 5 * true["Mde"]["std_error"]
    # the Python API reads the same file
    for path in (str(d / "servo.json"), d / "servo.json"):
        res = sid.estimate(sid.read_maneuver(rec), sid.modelfile.load_model(d / "sp.toml"),
                           servo=path)
        assert float(res.params["Mde"]) == pytest.approx(fitted["Mde"]["estimate"], rel=1e-9)


def test_validate_with_the_fitted_servo_json_predicts_a_record_without_an_actuator(
        slow_servo_case, capsys):
    d, truth, rec, other = slow_servo_case
    est = d / "est_for_validate.json"
    assert main(["estimate", str(rec), "--model", str(d / "sp.toml"), "--servo",
                 str(d / "servo.json"), "--json", str(est)]) == 0
    capsys.readouterr()
    assert main(["validate", str(est), str(other)]) == 2           # no actuator: refused
    assert "actuator" in capsys.readouterr().err
    v_fit, v_true = d / "v_fit.json", d / "v_true.json"
    assert main(["validate", str(est), str(other), "--servo", str(d / "servo.json"),
                 "--json", str(v_fit)]) == 0
    assert main(["validate", str(est), str(_with_actuator(other, truth)), "--json",
                 str(v_true)]) == 0
    v_none = d / "v_none.json"
    assert main(["validate", str(est), str(other), "--servo", "none", "--json",
                 str(v_none)]) == 0
    fit, true, none = (json.loads(p.read_text())["outputs"] for p in (v_fit, v_true, v_none))
    for o in ("alpha", "q"):
        assert fit[o]["rms"] == pytest.approx(true[o]["rms"], rel=0.01), o
        assert none[o]["rms"] > 1.5 * true[o]["rms"], o     # the servo matters


# -- bad input: one line, status 2 -----------------------------------------------------

def _one_line_error(capsys, argv, *words):
    assert main(argv) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "error:" in err[0], err
    for w in words:
        assert w in err[0], (w, err[0])


def test_a_record_that_is_not_a_bench_record_is_refused(capsys):
    pitch = str(sid.datasets.path("hawk") / "pitch_3211.csv")
    _one_line_error(capsys, ["servo", pitch], "pitch_3211.csv", "not a bench record")


def test_a_generic_record_without_a_command_and_deflection_pair_is_refused(capsys):
    loes = str(sid.datasets.path("hawk").parent / "examples" / "loes_record.csv")
    _one_line_error(capsys, ["servo", loes], "loes_record.csv", "<surface>_cmd with <surface>")


def test_a_missing_bench_column_is_refused_naming_file_and_column(capsys, own_bench):
    _one_line_error(capsys, ["servo", *own_bench, "--surface", "xi"], "bench_1.csv",
                    "column xi_cmd", "benches eta")


def test_a_band_above_nyquist_is_refused(capsys, own_bench):
    _one_line_error(capsys, ["servo", *own_bench, "--band", "0.5", "60"], "--band",
                    "Nyquist frequency 50 Hz")


def test_runs_of_different_lengths_are_refused(tmp_path, capsys, own_bench):
    short = _bench(tmp_path, OWN, "short", duration_s=20.0, repeats=1)
    _one_line_error(capsys, ["servo", own_bench[0], *short], "short_1.csv",
                    "differ in length")


def test_command_and_deflection_in_different_quantities_are_refused(tmp_path, capsys):
    r = bench_sweep(OWN, duration_s=10.0, repeats=1)[0]
    m = Maneuver.from_arrays(r.t, {"flap_cmd": r["eta_cmd"], "flap": r["eta"]}, name="mixed",
                             inputs=["flap_cmd"], outputs=["flap"],
                             units={"t": "s", "flap_cmd": "deg", "flap": "mm"})
    rec = str(write_maneuver(m, tmp_path / "mixed.csv")[0])
    _one_line_error(capsys, ["servo", rec], "mixed.csv", "same quantity")


def test_records_benching_two_surfaces_need_surface(tmp_path, capsys):
    r = bench_sweep(OWN, duration_s=10.0, repeats=1)[0]
    m = Maneuver.from_arrays(r.t, {"eta_cmd": r["eta_cmd"], "eta": r["eta"],
                                   "xi_cmd": r["eta_cmd"], "xi": r["eta"]},
                             axis="bench", airspeed_mps=0.0, name="two")
    rec = str(write_maneuver(m, tmp_path / "two.csv")[0])
    _one_line_error(capsys, ["servo", rec], "benches eta, xi", "--surface")


def test_a_position_limit_that_is_not_positive_is_refused(capsys, own_bench):
    _one_line_error(capsys, ["servo", *own_bench, "--position-limit", "0"], "--position-limit")


@pytest.mark.parametrize("case", ["estimate json", "sidecar", "not json", "bad wn", "missing"])
def test_estimate_refuses_a_servo_file_that_is_not_a_servo_json(tmp_path, capsys,
                                                                slow_servo_case, case):
    d, _, rec, _ = slow_servo_case
    bad = tmp_path / "bad.json"
    if case == "estimate json":
        assert main(["estimate", str(rec), "--model", str(d / "sp.toml"), "--servo", "none",
                     "--json", str(bad)]) == 0
        words = ("not a servo JSON", "estimate")
    elif case == "sidecar":
        bad.write_text(rec.with_suffix(".json").read_text())
        words = ("not a servo JSON",)
    elif case == "not json":
        bad.write_text("wn = 3\n")
        words = ("not valid JSON",)
    elif case == "bad wn":
        bad.write_text(json.dumps({"servo": {"wn": -4.0, "zeta": 0.5}}))
        words = ("wn_rad_s > 0",)
    else:
        words = ("not found",)
    capsys.readouterr()
    _one_line_error(capsys, ["estimate", str(rec), "--model", str(d / "sp.toml"),
                             "--servo", str(bad)], "bad.json", *words)


def test_paper_and_none_keep_their_meaning_and_a_misspelling_is_a_usage_error(
        slow_servo_case, capsys):
    d, _, rec, _ = slow_servo_case
    paper = _estimate(rec, d / "sp.toml", "--servo", "paper")
    res = sid.estimate(sid.read_maneuver(rec), sid.modelfile.load_model(d / "sp.toml"),
                       servo=PAPER_SERVO)
    assert paper["Mde"]["estimate"] == pytest.approx(float(res.params["Mde"]), rel=1e-12)
    with pytest.raises(SystemExit) as stop:
        main(["estimate", str(rec), "--model", str(d / "sp.toml"), "--servo", "papr"])
    assert stop.value.code == 2 and "not paper, none or a SERVO.json" in capsys.readouterr().err


# -- files: nothing overwritten unless asked, never an input -----------------------------

def test_the_servo_json_never_replaces_an_input_and_an_output_only_with_overwrite(
        tmp_path, capsys, own_bench):
    inputs = own_bench + [p.replace(".csv", ".json") for p in own_bench]
    before = _digest(inputs)
    for target in (own_bench[0], own_bench[1].replace(".csv", ".json")):
        _one_line_error(capsys, ["servo", *own_bench, "--json", target, "--overwrite"],
                        "refusing to overwrite an input file")
    out = tmp_path / "s.json"
    out.write_text("keep")
    _one_line_error(capsys, ["servo", *own_bench, "--json", str(out)], "exists",
                    "--overwrite")
    assert out.read_text() == "keep"
    assert main(["servo", *own_bench, "--json", str(out), "--overwrite"]) == 0
    assert json.loads(out.read_text())["servo"]["wn"] > 0
    assert _digest(inputs) == before


def test_estimate_json_never_replaces_the_servo_json_it_reads(slow_servo_case, capsys):
    d, _, rec, _ = slow_servo_case
    servo = d / "servo.json"
    before = servo.read_text()
    _one_line_error(capsys, ["estimate", str(rec), "--model", str(d / "sp.toml"), "--servo",
                             str(servo), "--json", str(servo), "--overwrite"],
                    "refusing to overwrite an input file")
    assert servo.read_text() == before
    assert np.isfinite(Servo.from_json(servo).wn_rad_s)
