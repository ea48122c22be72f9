"""Fuzzing the command line (issue 9, "Crashes and clobbering").

Each crafted bad input must give exit status 2, exactly one line on stderr
naming the problem (argparse's usage line aside), no traceback, unchanged
input files and no output written or overwritten.
"""

import hashlib
import json
import math
import subprocess
import sys

import pytest

from sidlib.cli import main
from sidlib.exceptions import InputError
from sidlib.rig import simulate_maneuver

from test_io import BAD_CASES, _good_csv, _write_pair, write_bad_case


def _digests(folder):
    return {p.name: hashlib.sha256(p.read_bytes()).hexdigest()
            for p in sorted(folder.iterdir()) if p.is_file()}


def _one_error_line(err, words=None):
    lines = [ln for ln in err.strip().splitlines() if not ln.startswith("usage:")]
    assert len(lines) == 1, err
    assert "Traceback" not in err and "error" in lines[0]
    if words is not None:
        assert words in lines[0], lines[0]
    return lines[0]


COMMANDS = {
    "check": ["check"],
    "compat": ["compat", "--json", "OUT"],
    "estimate": ["estimate", "--model", "pitch", "--json", "OUT"],
}


@pytest.mark.parametrize("command", sorted(COMMANDS))
@pytest.mark.parametrize("case", sorted(BAD_CASES))
def test_bad_files_are_one_line_status_2_and_touch_nothing(tmp_path, capsys, case, command):
    _, _, column, _, words = BAD_CASES[case]
    folder = tmp_path / "in"
    folder.mkdir()
    p = write_bad_case(folder, case)
    out = tmp_path / "out.json"
    before = _digests(folder)
    argv = [a if a != "OUT" else str(out) for a in COMMANDS[command]]
    assert main([argv[0], str(p), *argv[1:]]) == 2
    line = _one_error_line(capsys.readouterr().err, words)
    assert f"column {column}" in line
    assert _digests(folder) == before
    assert not out.exists()


@pytest.mark.parametrize("command", ["compat", "estimate"])
def test_json_out_refuses_an_existing_file_unless_overwrite(tmp_path, capsys, command):
    # --overwrite is checked before anything runs: an absent maneuver proves it
    out = tmp_path / "result.json"
    out.write_text('{"mine": true}\n')
    extra = ["--model", "pitch"] if command == "estimate" else []
    assert main([command, str(tmp_path / "absent.csv"), *extra, "--json", str(out)]) == 2
    _one_error_line(capsys.readouterr().err, "exists (--overwrite replaces it)")
    assert out.read_text() == '{"mine": true}\n'
    # with --overwrite the refusal is gone (and the missing maneuver is what fails)
    assert main([command, str(tmp_path / "absent.csv"), *extra, "--json", str(out),
                 "--overwrite"]) == 2
    _one_error_line(capsys.readouterr().err, "file not found")
    assert out.read_text() == '{"mine": true}\n'


def test_overwrite_never_replaces_an_input(tmp_path, capsys):
    p = _write_pair(tmp_path, _good_csv())
    before = _digests(tmp_path)
    assert main(["compat", str(p), "--json", str(p.with_suffix(".json")), "--overwrite"]) == 2
    _one_error_line(capsys.readouterr().err, "refusing to overwrite an input file")
    assert _digests(tmp_path) == before


def test_json_out_that_is_a_folder(tmp_path, capsys):
    assert main(["estimate", str(tmp_path / "x.csv"), "--model", "roll",
                 "--json", str(tmp_path)]) == 2
    _one_error_line(capsys.readouterr().err, "is a folder")


def test_bare_sidlib_prints_usage_to_stderr(capsys):
    assert main([]) == 2
    cap = capsys.readouterr()
    assert cap.out == "" and "usage: sidlib" in cap.err
    _one_error_line(cap.err, "give a command")


SIMULATE_BAD = [
    (["--duration", "0"], "duration_s must be above 0"),
    (["--duration", "-5"], "duration_s must be above 0"),
    (["--duration", "nan"], "duration_s must be finite"),
    (["--duration", "inf"], "duration_s must be finite"),
    (["--duration", "1e9"], "duration_s must be at most"),
    (["--duration", "1.5"], "cuts the input off"),
    (["--pulse-width", "-0.3"], "pulse_width_s must be above 0"),
    (["--pulse-width", "nan"], "pulse_width_s must be finite"),
    (["--pulse-width", "1e10"], "pulse_width_s must be at most"),
    (["--amplitude", "-2"], "amplitude_deg must be above 0"),
    (["--amplitude", "nan"], "amplitude_deg must be finite"),
    (["--amplitude", "1e300"], "amplitude_deg must be at most"),
    (["--turbulence", "-0.1"], "turbulence_intensity must be at least 0"),
    (["--turbulence", "nan"], "turbulence_intensity must be finite"),
    (["--turbulence", "1e10"], "turbulence_intensity must be at most"),
    (["--seed", "-1"], "seed must be a non-negative integer"),
]


@pytest.mark.parametrize("args, words", SIMULATE_BAD)
def test_simulate_validates_its_numbers(tmp_path, capsys, args, words):
    out = tmp_path / "out"
    assert main(["simulate", "--axis", "pitch", "--shape", "doublet", "--out", str(out),
                 *args]) == 2
    _one_error_line(capsys.readouterr().err, words)
    assert not out.exists()


def test_simulate_maneuver_raises_the_same_input_error():
    with pytest.raises(InputError, match="duration_s must be finite"):
        simulate_maneuver("pitch", "doublet", duration_s=math.nan)
    with pytest.raises(InputError, match="amplitude_deg must be above 0"):
        simulate_maneuver("roll", "doublet", amplitude_deg=-1.0)


def test_numpy_warnings_reach_the_user_with_context(tmp_path, capsys):
    # a record of vanishing numbers: numpy divides by zero deep inside fdee
    text = "t,eta_cmd,q,theta\n" + "".join(
        f"{i * 0.01:.2f},{1e-300 * (i % 7)},{1e-300 * (i % 5)},{1e-300 * (i % 3)}\n"
        for i in range(1200))
    p = _write_pair(tmp_path, text)
    main(["estimate", str(p), "--model", "pitch", "--method", "fdee"])
    err = capsys.readouterr().err
    for line in err.splitlines():
        if "encountered in" in line:
            assert line.startswith("sidlib: warning: numerical trouble in ")
            assert "do not trust the numbers" in line
    assert "Traceback" not in err
    assert len(err.splitlines()) == len(set(err.splitlines()))      # each said once


# a real process costs seconds (imports): a few cases prove no traceback escapes
SUBPROCESS_CASES = [("airspeed of 400 digits", "estimate"), ("duplicate column", "compat")]


@pytest.mark.parametrize("case, command", SUBPROCESS_CASES)
def test_a_real_process_shows_no_traceback(tmp_path, case, command):
    folder = tmp_path / "in"
    folder.mkdir()
    p = write_bad_case(folder, case)
    before = _digests(folder)
    extra = ["--model", "pitch"] if command == "estimate" else []
    r = subprocess.run([sys.executable, "-m", "sidlib", command, str(p), *extra,
                        "--json", str(tmp_path / "o.json")], capture_output=True, text=True)
    assert r.returncode == 2
    _one_error_line(r.stderr, BAD_CASES[case][4])
    assert r.stdout == "" and _digests(folder) == before
    assert not (tmp_path / "o.json").exists()


def test_bare_sidlib_in_a_real_process():
    r = subprocess.run([sys.executable, "-m", "sidlib"], capture_output=True, text=True)
    assert r.returncode == 2 and r.stdout == ""
    _one_error_line(r.stderr, "give a command")


def test_simulate_nan_in_a_real_process(tmp_path):
    r = subprocess.run([sys.executable, "-m", "sidlib", "simulate", "--axis", "yaw",
                        "--shape", "1-1-2", "--duration", "nan", "--out", str(tmp_path / "o")],
                       capture_output=True, text=True)
    assert r.returncode == 2
    _one_error_line(r.stderr, "duration_s must be finite")
    assert not (tmp_path / "o").exists()


def test_check_names_a_generic_record(tmp_path, capsys):
    text = "t,stick,q\n" + "".join(f"{i * 0.01:.2f},{i % 3},{i % 4}\n" for i in range(10))
    p = _write_pair(tmp_path, text, {"sample_rate_hz": 100, "inputs": ["stick"],
                                     "outputs": ["q"],
                                     "units": {"t": "s", "stick": "cm", "q": "deg/s"}})
    assert main(["check", str(p)]) == 0
    out = capsys.readouterr().out
    assert "generic record: inputs [stick [cm]], outputs [q [deg/s]]" in out
    assert "kept as given (not converted): stick [cm]" in out
    json.loads(p.with_suffix(".json").read_text())
