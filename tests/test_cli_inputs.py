"""Every file a command reads is an input, never an output, even with --overwrite.

The rule is checked before anything runs, so most cases here need no real
record: the refusal comes first, and the file is unchanged.
"""

import os

import pytest

from sidlib.cli import main


def _refused(capsys, argv, victim, words="refusing to overwrite an input file"):
    before = victim.read_bytes()
    assert main(argv) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and words in err[0] and "Traceback" not in err[0], err
    assert victim.read_bytes() == before


def _file(path, text="keep me\n"):
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(text)
    return path


def test_estimate_json_never_replaces_the_model_toml(tmp_path, capsys):
    m = _file(tmp_path / "m.toml")
    _refused(capsys, ["estimate", str(tmp_path / "r.csv"), "--model", str(m),
                      "--json", str(m), "--overwrite"], m)


def test_estimate_json_never_replaces_a_factorys_python_file(tmp_path, capsys):
    f = _file(tmp_path / "fac.py", "def build():\n    return None\n")
    _refused(capsys, ["estimate", str(tmp_path / "r.csv"), "--model", f"{f}:build",
                      "--json", str(f), "--overwrite"], f)


def test_estimate_json_never_replaces_the_compat_file(tmp_path, capsys):
    c = _file(tmp_path / "corrections.txt")
    _refused(capsys, ["estimate", str(tmp_path / "r.csv"), "--model", "roll",
                      "--compat", str(c), "--json", str(c), "--overwrite"], c)


def test_estimate_json_never_replaces_an_input_through_a_hard_link(tmp_path, capsys):
    m = _file(tmp_path / "m.toml")
    link = tmp_path / "link.json"
    os.link(m, link)
    _refused(capsys, ["estimate", str(tmp_path / "r.csv"), "--model", str(m),
                      "--json", str(link), "--overwrite"], m)


def test_a_model_files_json_namesake_is_no_input(tmp_path, capsys):
    # the record's sidecar rule (X.csv reads X.json) is for records only:
    # m.json beside m.toml may be replaced when asked
    m = _file(tmp_path / "m.toml")
    out = _file(tmp_path / "m.json")
    assert main(["estimate", str(tmp_path / "absent.csv"), "--model", str(m),
                 "--json", str(out), "--overwrite"]) == 2
    assert "input file" not in capsys.readouterr().err


@pytest.mark.parametrize("which", ["estimate", "record", "sidecar", "compat"])
@pytest.mark.parametrize("flag", ["--json", "--plot"])
def test_validate_outputs_never_replace_any_input(tmp_path, capsys, which, flag):
    files = {"estimate": _file(tmp_path / "est.json"), "record": _file(tmp_path / "r.csv"),
             "sidecar": _file(tmp_path / "r.json"), "compat": _file(tmp_path / "c.json")}
    _refused(capsys, ["validate", str(files["estimate"]), str(files["record"]),
                      "--compat", str(files["compat"]), flag, str(files[which]),
                      "--overwrite"], files[which])


@pytest.mark.parametrize("where", ["results.csv", "spec.json", "runs/sweep.toml",
                                   "notebooks/sweep.toml"])
def test_campaign_never_writes_over_its_sweep_file(tmp_path, capsys, where):
    spec = _file(tmp_path / "camp" / where)
    _refused(capsys, ["campaign", str(spec), "--out", str(tmp_path / "camp"), "--csv"], spec)


def test_book_never_writes_over_its_notebooks(tmp_path, capsys):
    nb = _file(tmp_path / "build" / "notebooks" / "01_x.ipynb", "{}")
    _refused(capsys, ["book", "--out", str(tmp_path / "build"),
                      "--notebooks", str(nb.parent)], nb)


def test_compat_json_never_replaces_the_record_even_with_overwrite(tmp_path, capsys):
    rec = _file(tmp_path / "r.csv")
    _file(tmp_path / "r.json")
    _refused(capsys, ["compat", str(rec), "--json", str(rec), "--overwrite"], rec)
