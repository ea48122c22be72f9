"""sidlib estimate's options on a user's generic record: --df, --servo, --airspeed."""

import numpy as np
import pytest
import scipy.signal as ss

from sidlib.actuator import PAPER_SERVO
from sidlib.cli import main
from sidlib.io import Maneuver, write_maneuver

TRUTH = dict(Za=-1.2, Ma=-9.0, Mq=-2.5, Mde=-12.0, Zde=-0.15)

SP_TOML = """name = "short_period"
kind = "state_space"
inputs = ["de"]
outputs = ["alpha", "q"]
states = ["alpha", "q"]
A = [["Za", 1.0], ["Ma", "Mq"]]
B = [["Zde"], ["Mde"]]
C = [[1, 0], [0, 1]]
[start]
Za = -1.0
Ma = -5.0
Mq = -1.0
Mde = -5.0
Zde = 0.0
"""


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
    sp = ss.StateSpace([[TRUTH["Za"], 1.0], [TRUTH["Ma"], TRUTH["Mq"]]],
                       [[TRUTH["Zde"]], [TRUTH["Mde"]]], np.eye(2), np.zeros((2, 1)))
    _, y, _ = ss.lsim(sp, de, tf)
    y = y[::k]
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
