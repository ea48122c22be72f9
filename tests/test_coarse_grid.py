"""A frequency grid much coarser than the record's resolution is noted, with the df that uses it all.

The default 0.02 Hz grid takes one frequency in 2.4 of a 120 s record's: its
standard errors were 1.6 times those of df = 1/T, with no word.
"""

import warnings

import numpy as np
import pytest

import sidlib as sid
from sidlib import cli
from sidlib.estimation.common import COARSE_GRID

ROOT = __import__("pathlib").Path(__file__).resolve().parents[1]
REC = ROOT / "data" / "examples" / "loes_record.csv"
MODEL = str(ROOT / "data" / "examples" / "loes.toml")


def _fit(**kw):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return sid.estimate(sid.read_maneuver(REC), MODEL, band_hz=(0.02, 1.0), **kw)


def test_a_coarse_grid_is_noted_with_the_loss_it_costs():
    coarse, fine = _fit(), _fit(df_hz=1.0 / 120.0)
    note = coarse.info["grid"]
    assert "2.4 times coarser" in note and "--df 0.00833" in note and "about 1.5 times" in note
    assert "grid" not in fine.info
    ratio = (coarse.std_errors / fine.std_errors).to_numpy()
    assert np.all((ratio > 1.3) & (ratio < 1.9))       # what the note says it costs


@pytest.mark.parametrize("name", ["pitch_3211", "yaw_3211", "roll_doublet"])
def test_the_rigs_12_s_records_are_not_noted(name):
    m = sid.read_maneuver(ROOT / "data" / "hawk" / f"{name}.csv")
    assert m.duration_s * 0.02 < COARSE_GRID
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        assert "grid" not in sid.estimate(m, m.meta["axis"]).info


def test_sidlib_estimate_prints_the_grid_note(capsys):
    assert cli.main(["estimate", str(REC), "--model", MODEL, "--band", "0.02", "1.0"]) == 0
    assert "note: the df_hz = 0.02 Hz grid is 2.4 times coarser" in capsys.readouterr().out
