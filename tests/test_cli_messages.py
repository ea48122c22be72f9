"""The command line's messages agree with what the estimators do."""

import json

import numpy as np
import pytest

from sidlib.cli import _r2_text, main

from test_cli_estimate_options import _short_period_record, sp_model  # noqa: F401 (fixture)


def _err_lines(capsys):
    return [ln for ln in capsys.readouterr().err.strip().splitlines()
            if not ln.startswith("usage:") and not ln.startswith(" ")]


@pytest.mark.parametrize("band", [("0", "3"), ("-1", "3"), ("3", "1"), ("nan", "3")])
def test_check_and_estimate_refuse_a_band_by_one_rule_with_one_message(tmp_path, capsys,
                                                                       sp_model, band):
    rec = _short_period_record(tmp_path, "r", command=False)
    for argv in (["check", str(rec)], ["estimate", str(rec), "--model", str(sp_model)]):
        with pytest.raises(SystemExit) as info:            # argparse's exit: status 2
            main([*argv, "--band", *band])
        assert info.value.code == 2
    check, estimate = _err_lines(capsys)
    assert "0 < F0 < F1" in check
    assert check.split("error: ")[1] == estimate.split("error: ")[1]


def test_check_says_when_a_record_is_too_short_for_the_default_band(tmp_path, capsys,
                                                                  sp_model):
    rec = _short_period_record(tmp_path, "r", command=False)
    short = tmp_path / "short.csv"
    short.write_text("".join(rec.read_text().splitlines(keepends=True)[:10]))
    short.with_suffix(".json").write_text(rec.with_suffix(".json").read_text())
    assert main(["check", str(short)]) == 0
    cap = capsys.readouterr()
    assert "default band: none" in cap.out
    assert "record too short for the band" in cap.err and "fdoe" in cap.err
    assert main(["estimate", str(short), "--model", str(sp_model)]) == 2
    assert "record too short for the band" in capsys.readouterr().err
    assert main(["check", str(rec)]) == 0
    assert "default band 0.18–3 Hz: ok" in capsys.readouterr().out


@pytest.mark.parametrize("value, text", [(0.9957, "0.9957"), (-3.25, "-3.25"),
                                         (-999.0, "-999"), (-1.3e75, "< -1000"),
                                         (np.nan, "nan")])
def test_r2_prints_readably(value, text):
    assert _r2_text(value) == text


def test_validate_prints_a_diverging_predictions_r2_as_below_a_floor(tmp_path, capsys,
                                                                    sp_model):
    rec = _short_period_record(tmp_path, "r", command=False)
    est = tmp_path / "e.json"
    assert main(["estimate", str(rec), "--model", str(sp_model), "--json", str(est)]) == 0
    d = json.loads(est.read_text())
    d["model"]["definition"]["start"]["Ma"] = 9.0           # an unstable short period
    d["params"]["Ma"]["estimate"] = 9.0
    est.write_text(json.dumps(d))
    capsys.readouterr()
    assert main(["validate", str(est), str(rec)]) == 0
    out = capsys.readouterr().out
    header, *rows = out.splitlines()[:4]
    col = header.split().index("r2") + 1                 # the rows lead with the output name
    r2 = [row.replace("< -1000", "<-1000").split()[col] for row in rows if row.split()[0] in
          ("alpha", "q")]
    assert r2 == ["<-1000", "<-1000"], out
