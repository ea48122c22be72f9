"""The command line: subcommands of the brief, exit status 2 with one line for user errors."""

import json
import pathlib
import subprocess
import sys

import pytest

from sidlib.cli import main

from test_io import BAD_CASES, _good_csv, _write_pair, write_bad_case


def test_help_lists_the_briefs_subcommands(capsys):
    with pytest.raises(SystemExit) as info:
        main(["--help"])
    assert info.value.code == 0
    out = capsys.readouterr().out
    for cmd in ("simulate", "compat", "estimate", "validate", "campaign", "book", "check"):
        assert cmd in out


def test_python_dash_m_is_the_same_program():
    r = subprocess.run([sys.executable, "-m", "sidlib", "--help"], capture_output=True, text=True)
    assert r.returncode == 0 and "estimate" in r.stdout


def test_check_accepts_a_good_file(tmp_path, capsys):
    p = _write_pair(tmp_path, _good_csv())
    assert main(["check", str(p)]) == 0
    assert "ok" in capsys.readouterr().out


@pytest.mark.parametrize("case", sorted(BAD_CASES))
def test_check_rejects_bad_files_with_one_line_and_status_2(tmp_path, capsys, case):
    _, _, column, _, words = BAD_CASES[case]
    p = write_bad_case(tmp_path, case)
    assert main(["check", str(p)]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "Traceback" not in err
    assert words in err and f"column {column}" in err


def test_check_band_too_short(tmp_path, capsys):
    p = _write_pair(tmp_path, _good_csv(n=50))
    assert main(["check", str(p), "--band", "0.1", "3"]) == 2
    assert "record too short" in capsys.readouterr().err


def test_saturation_is_a_one_line_warning_not_an_error(tmp_path, capsys):
    text = "t,eta_cmd,q,theta\n" + "".join(
        f"{i * 0.01:.2f},0,{-150.0 if i == 4 else 1.0},0\n" for i in range(10))
    p = _write_pair(tmp_path, text, {          # the sidecar says the gyro's range
        "axis": "pitch", "airspeed_mps": 30.0, "sample_rate_hz": 100.0,
        "gyro_range_dps": 150.0,
        "units": {"t": "s", "eta_cmd": "deg", "q": "deg/s", "theta": "deg"}})
    assert main(["check", str(p)]) == 0
    cap = capsys.readouterr()
    assert "warning" in cap.err and "1 saturated" in cap.err
    assert "q 1" in cap.out


def test_missing_file_is_status_2_in_a_subprocess(tmp_path):
    r = subprocess.run([sys.executable, "-m", "sidlib", "check", str(tmp_path / "nope.csv")],
                       capture_output=True, text=True)
    assert r.returncode == 2
    assert r.stderr.count("\n") == 1 and "file not found" in r.stderr


def test_unknown_option_is_status_2(capsys):
    with pytest.raises(SystemExit) as info:
        main(["estimate", "x.csv", "--model", "banana"])
    assert info.value.code == 2


def test_every_subcommand_is_built_and_a_missing_file_is_one_line(capsys):
    # validate and campaign were stubs that said "not built yet"
    for argv in (["validate", "model.json", "m.csv"], ["campaign", "no_such_sweep.toml",
                                                      "--out", "unused_dir"]):
        assert main(argv) == 2
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and "not built yet" not in err[0], err
    assert not pathlib.Path("unused_dir").exists()


def test_json_output_never_overwrites_the_input(tmp_path, capsys):
    p = _write_pair(tmp_path, _good_csv())
    before = p.with_suffix(".json").read_text()
    assert main(["compat", str(p), "--json", str(p.with_suffix(".json"))]) == 2
    assert "refusing to overwrite" in capsys.readouterr().err
    assert p.with_suffix(".json").read_text() == before
    json.loads(before)


HAWK = __import__("pathlib").Path(__file__).resolve().parents[1] / "data" / "hawk"


@pytest.mark.parametrize("args, words", [
    (["--band", "0.01", "0.05"], "record too short"),
    (["--band", "0.2", "80"], "Nyquist"),
    (["--df", "-1"], "df_hz must be positive"),
    (["--compat", "/nonexistent/compat.json"], "compatibility file not found"),
])
def test_estimate_user_errors_are_one_line_and_status_2(capsys, args, words):
    assert main(["estimate", str(HAWK / "roll_doublet.csv"), "--model", "roll", *args]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and words in err


def test_estimate_rejects_a_malformed_compat_file(tmp_path, capsys):
    bad = tmp_path / "compat.json"
    bad.write_text('{"params": 3}')
    assert main(["estimate", str(HAWK / "roll_doublet.csv"), "--model", "roll",
                 "--compat", str(bad)]) == 2
    assert "column params" in capsys.readouterr().err


def test_compat_then_estimate_writes_the_contract_json(tmp_path, capsys):
    c, e = tmp_path / "compat.json", tmp_path / "roll.json"
    assert main(["compat", str(HAWK / "roll_doublet.csv"), "--gyros", "p", "--json", str(c)]) == 0
    assert set(json.loads(c.read_text())["params"]) == {"lambda_p", "b_p"}
    assert main(["estimate", str(HAWK / "roll_doublet.csv"), "--model", "roll",
                 "--compat", str(c), "--json", str(e)]) == 0
    out = json.loads(e.read_text())
    assert set(out) >= {"params", "correlation", "converged", "iterations", "cost", "method",
                        "band_hz"}
    assert list(out["params"]) == ["l_p", "l_xi", "tau_xi"]
    truth = json.loads((HAWK / "roll_doublet.json").read_text())["truth"]
    for name, p in out["params"].items():
        assert abs(p["estimate"] - truth[name]) < 3 * p["std_error"]


def test_tdoe_estimate_says_what_its_corrected_bounds_are(tmp_path, capsys):
    e = tmp_path / "roll.json"
    assert main(["estimate", str(HAWK / "roll_doublet.csv"), "--model", "roll",
                 "--method", "tdoe", "--json", str(e)]) == 0
    text = capsys.readouterr().out
    assert "std_error_corrected: the larger of the process-noise and the autoregressive" in text
    assert json.loads(e.read_text())["corrected_bounds"] == "larger"


def test_book_command_passes_parameters_indexes_artefacts_and_reports_failures(tmp_path, capsys):
    from test_book_command import write_tiny_book

    nb = write_tiny_book(tmp_path / "nb", fail=True)
    out = tmp_path / "out"
    # -p values are JSON when they parse (2.5), else strings (table_9_cli)
    assert main(["book", "--out", str(out), "--notebooks", str(nb), "-p", "scale", "2.5",
                 "-p", "name", "table_9_cli"]) == 1
    captured = capsys.readouterr()
    assert "Traceback" not in captured.err
    errors = [ln for ln in captured.err.splitlines() if "error" in ln]
    assert len(errors) == 1 and "02_fails.ipynb: cell [4] `raise ValueError('boom')`" in errors[0]
    assert "01_tiny.ipynb" in captured.out and "FAILED" in captured.out  # the time summary
    index = (out / "index.html").read_text()
    assert "A tiny table scaled by 2.5" in index and "artefacts/table_9_cli.csv" in index


@pytest.mark.parametrize("args, message", [
    (["-p", "no_such_parameter", "1"], "'no_such_parameter' is declared by no notebook"),
    (["-p", "scale", "fast"], "'scale' of 01_tiny.ipynb is float"),
    (["--only", "99"], "no notebook matches 99"),
])
def test_book_command_bad_input_is_exit_2_with_one_line(tmp_path, capsys, args, message):
    from test_book_command import write_tiny_book

    nb = write_tiny_book(tmp_path / "nb")
    assert main(["book", "--out", str(tmp_path / "out"), "--notebooks", str(nb)] + args) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and message in err[0]
    assert not (tmp_path / "out").exists()


def test_book_command_refuses_a_folder_it_did_not_write(tmp_path, capsys):
    (tmp_path / "paper.tex").write_text("mine")
    assert main(["book", "--out", str(tmp_path)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "not written by 'sidlib book'" in err[0]
    assert [p.name for p in tmp_path.iterdir()] == ["paper.tex"]


def test_simulate_one_maneuver_then_check_it(tmp_path, capsys):
    assert main(["simulate", "--axis", "roll", "--shape", "doublet", "--seed", "3",
                 "--out", str(tmp_path), "--name", "r"]) == 0
    assert main(["check", str(tmp_path / "r.csv")]) == 0
    assert "axis roll" in capsys.readouterr().out
    meta = json.loads((tmp_path / "r.json").read_text())
    assert meta["input"]["shape"] == "doublet" and meta["input"]["pulse_width_s"] == 0.15
    assert main(["simulate", "--axis", "roll", "--shape", "doublet", "--seed", "3",
                 "--out", str(tmp_path), "--name", "r"]) == 2      # never overwrites
    assert main(["simulate", "--axis", "roll", "--shape", "7-x", "--out", str(tmp_path)]) == 2


@pytest.mark.parametrize("name", ["../escape", "sub/r", "..", ".", "", "a\\b", "r.csv"])
def test_simulate_name_must_be_a_file_stem_inside_out(tmp_path, capsys, name):
    out = tmp_path / "out"
    capsys.readouterr()
    assert main(["simulate", "--axis", "roll", "--shape", "doublet", "--out", str(out),
                 "--name", name]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "--name" in err and "stem" in err, err
    assert list(tmp_path.iterdir()) == []          # nothing written, inside --out or out of it
