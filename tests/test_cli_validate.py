"""``sidlib validate MODEL.json REC.csv``: metrics, JSON, figure; bad inputs are one line, status 2."""

import hashlib
import json
import pathlib
import shutil
import subprocess
import sys

import pytest

import sidlib as sid
from sidlib.cli import main
from sidlib.results import EstimationResult
from sidlib.validation import validate

HAWK = pathlib.Path(__file__).resolve().parents[1] / "data" / "hawk"
EXAMPLES = HAWK.parent / "examples"


def _digest(folder):
    return {p.name: hashlib.sha256(p.read_bytes()).hexdigest()
            for p in sorted(pathlib.Path(folder).iterdir()) if p.is_file()}


@pytest.fixture(scope="module")
def work(tmp_path_factory):
    """Copies of the campaign's pitch runs and an estimate written by the command line."""
    d = tmp_path_factory.mktemp("validate")
    for stem in ("pitch_3211", "pitch_112", "roll_112"):
        for ext in (".csv", ".json"):
            shutil.copy(HAWK / f"{stem}{ext}", d / f"{stem}{ext}")
    compat = d / "compat.json"
    compat.write_text(json.dumps({"lambda_q": 0.0273, "b_q": -0.0030}))
    assert main(["estimate", str(d / "pitch_3211.csv"), "--model", "pitch",
                 "--compat", str(compat), "--json", str(d / "est.json")]) == 0
    assert main(["compat", str(d / "pitch_3211.csv"), "--gyros", "q",
                 "--json", str(d / "compat_cli.json")]) == 0
    return d


def test_validate_prints_the_metrics_with_units_and_the_flags(work, capsys):
    capsys.readouterr()
    before = _digest(work)
    assert main(["validate", str(work / "est.json"), str(work / "pitch_112.csv"),
                 "--compat", str(work / "compat.json")]) == 0
    out = capsys.readouterr().out
    assert "rms_identification" in out and "rms_ratio" in out and "r2" in out
    assert "rad/s" in out and "theta" in out
    assert "flagged: none" in out and "output biases" in out
    assert _digest(work) == before          # nothing written, nothing changed


def test_validate_json_is_the_api_validation_of_the_saved_estimate(work, capsys, tmp_path):
    out = tmp_path / "v.json"
    assert main(["validate", str(work / "est.json"), str(work / "pitch_112.csv"),
                 "--compat", str(work / "compat.json"), "--json", str(out)]) == 0
    d = json.loads(out.read_text())
    assert d["model"] == "pitch" and d["record"] == "pitch_112"
    assert d["identification_record"] == "pitch_3211"
    assert d["outputs"]["q"]["unit"] == "rad/s" and d["outputs"]["theta"]["unit"] == "rad"
    assert set(d["biases"]) == {"bias_theta", "bias_q"}
    v = validate(EstimationResult.from_json(work / "est.json"),
                 sid.read_maneuver(work / "pitch_112.csv"), compat=work / "compat.json")
    for o in ("theta", "q"):
        for k in ("rms", "nrmse", "r2", "tic", "rms_identification", "rms_ratio"):
            assert d["outputs"][o][k] == pytest.approx(v.metrics.loc[o, k], rel=1e-12)
    assert 0.5 < d["outputs"]["q"]["rms_ratio"] < 2.0


def test_validate_plot_writes_a_png_and_never_clobbers(work, capsys, tmp_path):
    png = tmp_path / "v.png"
    args = ["validate", str(work / "est.json"), str(work / "pitch_112.csv"), "--plot", str(png)]
    assert main(args) == 0
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    png.write_bytes(b"mine")
    capsys.readouterr()
    assert main(args) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "exists" in err and "--overwrite" in err
    assert png.read_bytes() == b"mine"
    assert main(args + ["--overwrite"]) == 0
    assert png.read_bytes()[:4] == b"\x89PNG"


@pytest.mark.parametrize("name", ["x.noext", "x.txt", "x"])
def test_validate_plot_refuses_a_name_matplotlib_cannot_write_before_writing_anything(
        work, capsys, tmp_path, name):
    out, plot = tmp_path / "v.json", tmp_path / name
    capsys.readouterr()
    assert main(["validate", str(work / "est.json"), str(work / "pitch_112.csv"),
                 "--json", str(out), "--plot", str(plot)]) == 2
    captured = capsys.readouterr()
    err = captured.err.strip()
    assert len(err.splitlines()) == 1 and "Traceback" not in err, err
    assert "not a figure format" in err and ".png" in err and ".pdf" in err
    assert captured.out == "" and list(tmp_path.iterdir()) == []   # nothing printed or written


def test_validate_plot_writes_the_format_its_suffix_names_in_any_case(work, tmp_path):
    plot = tmp_path / "v.PDF"
    assert main(["validate", str(work / "est.json"), str(work / "pitch_112.csv"),
                 "--plot", str(plot)]) == 0
    assert plot.read_bytes()[:5] == b"%PDF-"


def test_validate_json_refuses_an_existing_file_and_an_input(work, capsys, tmp_path):
    out = tmp_path / "v.json"
    out.write_text("keep")
    base = ["validate", str(work / "est.json"), str(work / "pitch_112.csv")]
    assert main(base + ["--json", str(out)]) == 2
    assert out.read_text() == "keep"
    before = _digest(work)
    for target in ("est.json", "pitch_112.json", "pitch_112.csv"):
        assert main(base + ["--json", str(work / target), "--overwrite"]) == 2
        assert "input file" in capsys.readouterr().err
    assert _digest(work) == before


def _bad_cases(work, tmp):
    est = json.loads((work / "est.json").read_text())
    cases = {}
    cases["record lacks the model's inputs"] = (work / "est.json", work / "roll_112.csv",
                                                "lacks the model's column")
    cases["a maneuver sidecar, not an estimate"] = (work / "pitch_112.json",
                                                    work / "pitch_112.csv", "not a result")
    compat = tmp / "compat_result.json"
    sid.compat.CompatibilityResult.from_covariance(
        {"lambda_q": 0.02}, [[1e-6]], method="tdoe-compat").to_json(compat)
    cases["a compat result, not an estimate"] = (compat, work / "pitch_112.csv",
                                                 "a compatibility result")
    cases["sidlib compat's JSON, not an estimate"] = (work / "compat_cli.json",
                                                      work / "pitch_112.csv",
                                                      "a compatibility result")
    broken = dict(est, model={"name": "pitch", "definition": {"rig": "glider"}})
    (tmp / "broken.json").write_text(json.dumps(broken))
    cases["a definition that cannot be rebuilt"] = (tmp / "broken.json", work / "pitch_112.csv",
                                                    "glider")
    bad_toml = dict(est, model={"name": "x", "definition": {"name": "x", "kind": "wave"}})
    (tmp / "bad_toml.json").write_text(json.dumps(bad_toml))
    cases["a file-model definition of an unknown kind"] = (tmp / "bad_toml.json",
                                                           work / "pitch_112.csv", "kind")
    (tmp / "list.json").write_text("[1, 2]")
    cases["a JSON list"] = (tmp / "list.json", work / "pitch_112.csv", "not a result")
    (tmp / "latin1.json").write_bytes(b"{\"params\": \"\xe9\"}")
    cases["not UTF-8"] = (tmp / "latin1.json", work / "pitch_112.csv", "UTF-8")
    cases["missing estimate file"] = (tmp / "nope.json", work / "pitch_112.csv", "not found")
    cases["missing record"] = (work / "est.json", tmp / "nope.csv", "nope")
    return cases


CASE_NAMES = ["record lacks the model's inputs", "a maneuver sidecar, not an estimate",
              "a compat result, not an estimate", "sidlib compat's JSON, not an estimate",
              "a definition that cannot be rebuilt",
              "a file-model definition of an unknown kind", "a JSON list", "not UTF-8",
              "missing estimate file", "missing record"]


@pytest.mark.parametrize("case", CASE_NAMES)
def test_bad_inputs_are_one_line_and_status_2(work, tmp_path, capsys, case):
    est, rec, words = _bad_cases(work, tmp_path)[case]
    before, before_tmp = _digest(work), _digest(tmp_path)
    out = tmp_path / "out.json"
    capsys.readouterr()
    assert main(["validate", str(est), str(rec), "--json", str(out)]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1, err
    assert err.startswith("sidlib validate: error:") and "Traceback" not in err
    assert words in err, err
    assert not out.exists()
    assert _digest(work) == before and _digest(tmp_path) == before_tmp


def test_a_toml_model_estimate_validates_from_the_command_line(tmp_path, capsys):
    for ext in (".csv", ".json"):
        shutil.copy(EXAMPLES / f"loes_record{ext}", tmp_path / f"loes_record{ext}")
    shutil.copy(EXAMPLES / "loes.toml", tmp_path / "loes.toml")
    rec = tmp_path / "loes_record.csv"
    assert main(["estimate", str(rec), "--model", str(tmp_path / "loes.toml"),
                 "--band", "0.02", "1.0", "--json", str(tmp_path / "est.json")]) == 0
    (tmp_path / "loes.toml").unlink()       # the JSON alone rebuilds the model
    assert main(["validate", str(tmp_path / "est.json"), str(rec),
                 "--json", str(tmp_path / "v.json")]) == 0
    d = json.loads((tmp_path / "v.json").read_text())
    assert d["outputs"]["q"]["unit"] == "rad/s"
    # predicting its own record: the residuals are those of the fit
    assert d["outputs"]["q"]["rms_ratio"] == pytest.approx(1.0, abs=0.05)


def test_no_traceback_in_a_subprocess(work, tmp_path):
    r = subprocess.run([sys.executable, "-m", "sidlib", "validate", str(work / "est.json"),
                        str(work / "roll_112.csv")], capture_output=True, text=True)
    assert r.returncode == 2 and "Traceback" not in r.stderr
    assert len(r.stderr.strip().splitlines()) == 1


def test_validate_on_the_identification_record_or_a_copy_warns_in_one_line(work, tmp_path,
                                                                           capsys):
    for ext in (".csv", ".json"):
        shutil.copy(work / f"pitch_3211{ext}", tmp_path / f"copy{ext}")
    for rec in (work / "pitch_3211.csv", tmp_path / "copy.csv"):
        out = tmp_path / f"v_{rec.stem}.json"
        capsys.readouterr()
        assert main(["validate", str(work / "est.json"), str(rec), "--compat",
                     str(work / "compat.json"), "--json", str(out)]) == 0
        captured = capsys.readouterr()
        lines = [x for x in captured.err.splitlines() if "identified from" in x]
        assert len(lines) == 1 and lines[0].startswith("sidlib: warning:"), captured.err
        assert "not a prediction" in lines[0]
        assert "no prediction" in captured.out
        assert json.loads(out.read_text())["warnings"] == [lines[0][len("sidlib: warning: "):]]


def test_validate_on_another_record_warns_of_nothing(work, capsys):
    capsys.readouterr()
    assert main(["validate", str(work / "est.json"), str(work / "pitch_112.csv"),
                 "--compat", str(work / "compat.json")]) == 0
    assert "identified from" not in capsys.readouterr().err
