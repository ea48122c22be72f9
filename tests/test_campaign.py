"""Campaigns: sweep files checked before they run, resumable runs, pool and Dask alike."""

from __future__ import annotations

import json
import os
import pathlib
import signal
import subprocess
import sys
import textwrap
import time

import numpy as np
import pandas as pd
import pytest

from sidlib import cli
from sidlib import campaign as camp_module
from sidlib.campaign import CampaignError, load_spec, record, run_campaign, RECORD_ENV

ROOT = pathlib.Path(__file__).resolve().parents[1]

# Short records (4 s) and the fast equation-error fit keep every run near a second.
SPEC = """
[campaign]
name = "tiny"
stages = ["simulate", "estimate"]
seeds = {seeds}
[fixed]
axis = "pitch"
shape = "doublet"
duration_s = 4.0
method = "fdee"
[sweep]
{sweep}
"""
PW = "pulse_width_s = [0.3, 0.4]"


def _write(tmp_path, text, name="spec.toml"):
    p = tmp_path / name
    p.write_text(textwrap.dedent(text))
    return p


def _same(a, b):
    """Tables equal except the wall times of independent executions."""
    pd.testing.assert_frame_equal(a.drop(columns="wall_s"), b.drop(columns="wall_s"))


@pytest.fixture(scope="module")
def reference(tmp_path_factory):
    """An uninterrupted pool run of the 8-run sweep (2 pulse widths x 4 seeds)."""
    d = tmp_path_factory.mktemp("ref")
    spec = _write(d, SPEC.format(seeds=4, sweep=PW))
    res = run_campaign(spec, d / "out", workers=2, progress=False)
    return spec, res


def test_uninterrupted_run_recovers_the_truth(reference):
    _, res = reference
    t = res.results
    assert (res.finished, res.failed, res.skipped) == (8, 0, 0)
    assert t["run_id"].nunique() == 8 and t["error"].isna().all()
    assert list(t.columns[:6]) == ["run_id", "seed", "axis", "shape", "duration_s", "method"]
    m_q = t[t.parameter == "m_q"]
    # equation error on 4 s records: within 10 % of the truth
    assert np.all(np.abs(m_q.estimate - m_q.truth) < 0.1 * np.abs(m_q.truth))
    back = pd.read_parquet(res.out_dir / "results.parquet")
    pd.testing.assert_frame_equal(back, t)
    spec = json.loads((res.out_dir / "spec.json").read_text())
    assert spec["hash"] == load_spec(reference[0]).hash


def _wait_for_runs(proc, out, n=2, timeout_s=120):
    """Wait until ``n`` runs are saved in ``out``; fail if the campaign ended before."""
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        if len(list((out / "runs").glob("*.parquet"))) >= n or proc.poll() is not None:
            break
        time.sleep(0.05)
    assert proc.poll() is None, "the campaign finished before it could be stopped"


def test_sigkill_then_resume_equals_uninterrupted(reference, tmp_path):
    spec, ref = reference
    out = tmp_path / "out"
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    proc = subprocess.Popen([sys.executable, "-m", "sidlib", "campaign", str(spec), "--out",
                             str(out), "--workers", "1"], env=env, start_new_session=True,
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    try:
        _wait_for_runs(proc, out)
        os.kill(proc.pid, signal.SIGKILL)
        proc.wait()
    finally:
        try:  # the orphaned pool worker of the killed process
            os.killpg(proc.pid, signal.SIGKILL)
        except ProcessLookupError:
            pass
    done = {p.name: pd.read_parquet(p) for p in (out / "runs").glob("*.parquet")}
    assert 2 <= len(done) < 8
    assert not (out / "results.parquet").exists()
    assert cli.main(["campaign", str(spec), "--out", str(out), "--workers", "2"]) == 0
    res = run_campaign(spec, out, progress=False)       # a third call: nothing left to do
    assert (res.finished, res.failed, res.skipped) == (0, 0, 8)
    for name, df in done.items():                          # not recomputed: same rows, wall_s
        pd.testing.assert_frame_equal(pd.read_parquet(out / "runs" / name), df)
    _same(res.results, ref.results)


@pytest.fixture(scope="module")
def reference_long(tmp_path_factory):
    """An uninterrupted pool run of the sweep with 30 seeds (60 runs): its runs take 15-20 ms
    each now (issue 12), and the 8-run sweep could end between two polls of the test, before
    its Ctrl-C (exit 0 instead of 130 under a loaded CI)."""
    d = tmp_path_factory.mktemp("ref_long")
    spec = _write(d, SPEC.format(seeds=30, sweep=PW))
    return spec, run_campaign(spec, d / "out", workers=2, progress=False)


def _ctrl_c(cmd, out, n=2):
    """Start ``cmd``, press Ctrl-C once ``n`` runs are saved in ``out``: (process, stderr)."""
    # Ctrl-C as a terminal delivers it: a suite started in the background (`make test &`)
    # passes SIGINT on ignored, and the campaign would then rightly run on to the end
    proc = subprocess.Popen(cmd, env=dict(os.environ, PYTHONPATH=str(ROOT)),
                            start_new_session=True, stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True,
                            preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))
    try:
        _wait_for_runs(proc, out, n)
        # a terminal's Ctrl-C: SIGINT to the whole process group, the pool's workers too
        os.killpg(proc.pid, signal.SIGINT)
        _, stderr = proc.communicate(timeout=60)
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait()
    return proc, stderr


def test_ctrl_c_stops_the_pool_in_one_line_exit_130_and_the_same_command_resumes(
        reference_long, tmp_path):
    spec, ref = reference_long
    out = tmp_path / "out"
    cmd = [sys.executable, "-m", "sidlib", "campaign", str(spec), "--out", str(out),
           "--workers", "2"]
    proc, stderr = _ctrl_c(cmd, out)
    assert proc.returncode == 130
    assert len(stderr.strip().splitlines()) == 1 and "Traceback" not in stderr, stderr
    saved = len(list((out / "runs").glob("*.parquet")))
    assert 2 <= saved < 60
    assert stderr.strip() == (f"interrupted: {saved} of 60 runs saved in {out}; the same "
                              "command resumes")
    time.sleep(0.5)
    with pytest.raises(ProcessLookupError):     # no worker of the pool is left running
        os.killpg(proc.pid, 0)
    assert cli.main(cmd[3:]) == 0
    _same(pd.read_parquet(out / "results.parquet"), ref.results)


@pytest.mark.slow
def test_ctrl_c_of_a_dask_campaign_is_one_line_too(tmp_path):
    # the cluster cancels the runs in flight; Dask and tornado logged each cancelled future
    # and each worker's lost heartbeat, with tracebacks, in about every second Ctrl-C
    pytest.importorskip("distributed")
    spec = _write(tmp_path, SPEC.format(seeds=100, sweep=PW))
    out = tmp_path / "out"
    cmd = [sys.executable, "-m", "sidlib", "campaign", str(spec), "--out", str(out),
           "--workers", "2", "--dask", "local"]
    proc, stderr = _ctrl_c(cmd, out, n=4)
    assert proc.returncode == 130
    assert len(stderr.strip().splitlines()) == 1, stderr
    assert stderr.startswith("interrupted: ") and "the same command resumes" in stderr


@pytest.mark.slow
def test_dask_local_cluster_gives_the_pool_table(reference, tmp_path):
    pytest.importorskip("distributed")
    _, ref = reference
    # seed 0 of the same sweep: the same two runs (run ids) as the pool's first seed
    spec = _write(tmp_path, SPEC.format(seeds=1, sweep=PW))
    res = run_campaign(spec, tmp_path / "out", workers=1, dask="local", progress=False)
    assert res.finished == 2
    pool = ref.results[ref.results.run_id.isin(res.results.run_id)].reset_index(drop=True)
    assert pool.run_id.nunique() == 2
    _same(res.results, pool)


def test_a_raising_run_is_recorded_and_the_rest_complete(tmp_path):
    spec = _write(tmp_path, SPEC.format(seeds=[3], sweep="band_hz = [[0.5, 3.0], [0.2, 0.4]]"))
    res = run_campaign(spec, tmp_path / "out", workers=2, progress=False, csv=True)
    assert (res.finished, res.failed) == (1, 1)
    t = res.results
    bad = t[t.band_hz == "[0.2, 0.4]"]
    assert len(bad) == 1 and bad.parameter.isna().all() and not bad.converged.any()
    assert bad.error.iloc[0].startswith("ManeuverError:") and "2/T" in bad.error.iloc[0]
    good = t[t.band_hz == "[0.5, 3.0]"]
    assert set(good.parameter) == {"V_T", "m_w", "m_q", "m_eta", "tau_eta"}
    assert good.error.isna().all()
    assert (tmp_path / "out" / "results.csv").is_file()
    again = run_campaign(spec, tmp_path / "out", progress=False)   # a failure is not redone
    assert (again.finished, again.failed, again.skipped) == (0, 0, 2)


def test_the_table_is_the_same_assembled_in_memory_or_read_back(tmp_path):
    # the runs of this call are kept in memory and the others read from their files: a
    # table with a failed run (its text columns all missing) must not depend on which
    spec = _write(tmp_path, SPEC.format(seeds=[3], sweep="band_hz = [[0.5, 3.0], [0.2, 0.4]]"))
    first = run_campaign(spec, tmp_path / "out", workers=1, progress=False)
    assert first.failed == 1
    for c in ("parameter", "stage", "error"):      # one type, whichever runs failed
        assert first.results[c].dtype == first.results["run_id"].dtype
    again = run_campaign(spec, tmp_path / "out", progress=False)      # all read back
    assert again.skipped == 2
    pd.testing.assert_frame_equal(again.results, first.results)
    pd.testing.assert_frame_equal(pd.read_parquet(tmp_path / "out" / "results.parquet"),
                                  first.results)


def test_run_files_of_the_previous_format_resume(tmp_path):
    # earlier versions wrote each run with pandas (its metadata, object columns of None)
    spec = _write(tmp_path, SPEC.format(seeds=2, sweep=PW))
    ref = run_campaign(spec, tmp_path / "ref", workers=2, progress=False)
    out = tmp_path / "out"
    run_campaign(spec, out, workers=2, progress=False)
    (out / "results.parquet").unlink()
    for f in sorted((out / "runs").glob("*.parquet"))[:2]:
        df = pd.read_parquet(f)
        df["error"] = df["error"].astype(object).where(df["error"].notna(), None)
        df.to_parquet(f, engine="pyarrow", index=False)
    res = run_campaign(spec, out, progress=False)
    assert res.skipped == 4
    _same(res.results, ref.results)


def test_records_glob_over_the_hawk_campaign(tmp_path):
    spec = _write(tmp_path, f"""
        [campaign]
        name = "hawk_pitch"
        stages = ["compat", "estimate"]
        [fixed]
        method = "fdee"
        [records]
        glob = "{ROOT / 'data' / 'hawk'}/pitch_*.csv"
        """)
    s = load_spec(spec)
    n = len(list((ROOT / "data" / "hawk").glob("pitch_*.csv")))
    assert n >= 2 and len(s.run_table()) == n and s.keys[0] == "record"
    res = run_campaign(s, tmp_path / "out", workers=2, progress=False)
    t = res.results
    assert res.finished + res.failed == n and t.record.nunique() == n
    ok = t[t.error.isna()]
    assert {"lambda_q", "b_q", "m_w"} <= set(ok.parameter)
    lam = ok[ok.parameter == "lambda_q"]
    assert np.all(np.abs(lam.estimate - lam.truth) < 5 * lam.std_error_corrected)


def test_grid_and_random_modes():
    grid = load_spec({"campaign": {"name": "g", "stages": ["simulate"], "seeds": [5, 7]},
                      "fixed": {"axis": "pitch"},
                      "sweep": {"shape": ["3-2-1-1", "1-1-2-3", "1-1-2"],
                                "amplitude_deg": [1.0, 2.0]}})
    runs = grid.run_table()
    assert len(runs) == 12 and len({r[0] for r in runs}) == 12
    assert [r[1] for r in runs[:2]] == [5, 7]
    assert {(r[2]["shape"], r[2]["amplitude_deg"]) for r in runs} == {
        (s, a) for s in ("3-2-1-1", "1-1-2-3", "1-1-2") for a in (1.0, 2.0)}
    rand = {"campaign": {"name": "r", "stages": ["simulate"], "seeds": 1},
            "fixed": {"axis": "pitch"},
            "sweep": {"mode": "random", "n": 50, "seed": 3, "pulse_width_s": [0.2, 0.5],
                      "shape": ["doublet", "1-1-2"]}}
    a = load_spec(rand)
    pw = np.array([r["pulse_width_s"] for r in a.runs])
    assert len(pw) == 50 and pw.min() >= 0.2 and pw.max() <= 0.5 and pw.std() > 0.05
    assert {r["shape"] for r in a.runs} == {"doublet", "1-1-2"}
    b = load_spec(rand)
    assert a.run_table() == b.run_table()                  # seeded: the same samples
    rand["sweep"] = dict(rand["sweep"], seed=4)
    c = load_spec(rand)
    assert c.runs != a.runs


BAD = {
    "unknown key": ('pulse_widht_s = 0.3', "fixed.pulse_widht_s"),
    "bad type": ('pulse_width_s = "wide"', "fixed.pulse_width_s"),
    "bad range": ('pulse_width_s = -0.3', "fixed.pulse_width_s"),
    "bad method": ('method = "magic"', "fixed.method"),
    "bad shape": ('shape = "4-4"', "fixed.shape"),
    "empty sweep list": ('[sweep]\namplitude_deg = []', "sweep.amplitude_deg"),
}


@pytest.mark.parametrize("case", list(BAD))
def test_bad_spec_is_exit_2_with_one_line_naming_the_key(case, tmp_path, capsys):
    line, key = BAD[case]
    text = ('[campaign]\nname = "x"\nstages = ["simulate", "estimate"]\nseeds = 2\n'
            '[fixed]\naxis = "pitch"\n' + ('' if "shape" in line else 'shape = "3-2-1-1"\n')
            + line + "\n")
    spec = _write(tmp_path, text)
    assert cli.main(["campaign", str(spec), "--out", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and key in err[0], err
    assert not (tmp_path / "out").exists()                 # refused before anything ran


def test_bad_spec_from_the_shell_is_exit_2(tmp_path):
    spec = _write(tmp_path, '[campaign]\nname = "x"\nstages = ["estimate", "simulate"]\n')
    r = subprocess.run([sys.executable, "-m", "sidlib", "campaign", str(spec), "--out",
                        str(tmp_path / "o")], capture_output=True, text=True,
                       env=dict(os.environ, PYTHONPATH=str(ROOT)))
    assert r.returncode == 2 and len(r.stderr.strip().splitlines()) == 1
    assert "campaign.stages" in r.stderr and "Traceback" not in r.stderr


@pytest.mark.parametrize("spec, key", [
    ({"campaign": {"name": "x", "stages": ["compat"]}}, "campaign.stages"),
    ({"campaign": {"name": "x", "stages": ["simulate"]}, "fixed": {"axis": "pitch"}},
     "fixed.shape"),
    ({"campaign": {"name": "x", "stages": ["simulate"], "seeds": 0},
      "fixed": {"axis": "pitch", "shape": "doublet"}}, "campaign.seeds"),
    ({"campaign": {"name": "x", "stages": ["simulate"]},
      "fixed": {"axis": "pitch", "shape": "doublet"}, "sweep": {}}, "sweep"),
    ({"campaign": {"name": "x", "stages": ["simulate"]},
      "fixed": {"axis": "pitch", "shape": "doublet"},
      "sweep": {"mode": "random", "n": 3, "amplitude_deg": [2.0, 1.0]}}, "sweep.amplitude_deg"),
    ({"campaign": {"name": "x", "stages": ["simulate", "estimate"]},
      "fixed": {"axis": "pitch", "shape": "doublet", "compat.tol": 1e-6}}, "fixed.compat.tol"),
    ({"campaign": {"name": "x", "stages": ["estimate"]},
      "records": {"glob": "/nonexistent/*.csv"}}, "records.glob"),
])
def test_spec_errors_name_the_key(spec, key):
    with pytest.raises(CampaignError) as info:
        load_spec(spec)
    assert str(info.value).startswith(key)


def test_aliases_and_dotted_keys_reach_their_stage():
    s = load_spec({"campaign": {"name": "x", "stages": ["simulate", "compat", "estimate"]},
                   "fixed": {"axis": "pitch", "shape": "doublet", "turbulence": 0.5,
                             "compat": {"tol": 1e-8}, "tol": 1e-7, "f_max_hz": 2.5}})
    from sidlib.campaign import _stage_kwargs
    keys = s.runs[0]
    assert _stage_kwargs("simulate", keys, s.stages)["turbulence_intensity"] == 0.5
    assert _stage_kwargs("compat", keys, s.stages)["tol"] == 1e-8
    assert _stage_kwargs("estimate", keys, s.stages) == {"tol": 1e-7, "f_max_hz": 2.5}


def test_a_used_folder_refuses_another_spec_and_a_user_folder_is_not_touched(reference,
                                                                              tmp_path):
    spec, ref = reference
    other = _write(tmp_path, SPEC.format(seeds=3, sweep=PW), "other.toml")
    with pytest.raises(CampaignError, match="different campaign"):
        run_campaign(other, ref.out_dir, progress=False)
    user = tmp_path / "mine"
    user.mkdir()
    (user / "notes.txt").write_text("keep")
    with pytest.raises(CampaignError, match="not a campaign folder"):
        run_campaign(spec, user, progress=False)
    assert sorted(p.name for p in user.iterdir()) == ["notes.txt"]


def test_record_does_nothing_outside_a_campaign(tmp_path, monkeypatch):
    monkeypatch.delenv(RECORD_ENV, raising=False)
    assert record("x", 1.5) == 1.5
    assert list(tmp_path.iterdir()) == []
    target = tmp_path / "rec.json"
    monkeypatch.setenv(RECORD_ENV, str(target))
    record("x", np.float64(1.5), std_error=0.1)
    record("y", 2, truth=2.5)
    got = json.loads(target.read_text())
    assert got["x"]["value"] == 1.5 and got["x"]["std_error"] == 0.1 and got["y"]["truth"] == 2.5


@pytest.mark.slow
def test_notebook_sweep_collects_recorded_values(tmp_path):
    nbformat = pytest.importorskip("nbformat")
    nb = nbformat.v4.new_notebook()
    nb.metadata["kernelspec"] = {"name": "python3", "display_name": "Python 3",
                                 "language": "python"}
    params = nbformat.v4.new_code_cell("gain: float = 1.0  # a gain\nseed: int = 0\n"
                                       "output_dir: str = ''")
    params.metadata["tags"] = ["parameters"]
    nb.cells = [params, nbformat.v4.new_code_cell(
        "import numpy as np\nfrom sidlib.campaign import record\n"
        "x = np.random.default_rng(seed).normal()\nrecord('gx', gain * x, truth=0.0)")]
    nbformat.write(nb, tmp_path / "tiny.ipynb")
    spec = _write(tmp_path, """
        [campaign]
        name = "nb"
        notebook = "tiny.ipynb"
        seeds = [1]
        [sweep]
        gain = [1.0, 3.0]
        """)
    res = run_campaign(spec, tmp_path / "out", workers=2, progress=False)
    t = res.results
    assert res.finished == 2 and t.error.isna().all() and set(t.parameter) == {"gx"}
    for seed in (1,):
        x = np.random.default_rng(seed).normal()
        got = t[t.seed == seed].set_index("gain").estimate
        assert got[1.0] == pytest.approx(x) and got[3.0] == pytest.approx(3 * x)
    assert len(list((tmp_path / "out" / "notebooks").glob("*.ipynb"))) == 2
    bad = _write(tmp_path, '[campaign]\nname = "nb"\nnotebook = "tiny.ipynb"\n'
                 '[fixed]\ngian = 2.0\n', "bad.toml")
    with pytest.raises(CampaignError, match="fixed.gian"):
        load_spec(bad)


def test_validate_stage(tmp_path):
    spec = {"campaign": {"name": "v", "stages": ["simulate", "estimate", "validate"]},
            "fixed": {"axis": "pitch", "shape": "doublet", "duration_s": 4.0, "method": "fdee",
                      "validation_shape": "1-1-2"}}
    res = run_campaign(load_spec(spec), tmp_path / "out", workers=1, progress=False)
    v = res.validation
    assert {"run_id", "seed", "output", "rms", "nrmse", "r2", "tic", "rms_ratio"} <= set(v.columns)
    assert set(v["output"]) == {"theta", "q"} and len(v) == 2
    assert (v["rms_ratio"] < 2.0).all()
    assert (tmp_path / "out" / "validation.parquet").is_file()


def _synthetic_table(seed=0):
    """A campaign table with known scatter: m_w scatter 0.1, reported 0.05."""
    rng = np.random.default_rng(seed)
    rows = []
    for pw in (0.2, 0.3, 0.4):
        for s in range(200):
            for name, truth, sd, se in (("m_w", -1.8, 0.1 * pw / 0.3, 0.05), ("m_q", -3.8, 0.2, 0.2)):
                rows.append({"run_id": f"{pw}-{s}", "seed": s, "pulse_width_s": pw,
                             "parameter": name, "stage": "estimate",
                             "estimate": truth + sd * rng.standard_normal(),
                             "std_error": se, "std_error_corrected": se, "truth": truth,
                             "converged": True, "error": None, "wall_s": 1.0})
    return pd.DataFrame(rows)


def test_monte_carlo_summary_measures_the_scatter():
    from sidlib.campaign import monte_carlo_summary

    s = monte_carlo_summary(_synthetic_table(), by="pulse_width_s")
    assert list(s.index.names) == ["pulse_width_s", "parameter"]
    assert s.loc[(0.3, "m_w"), "ratio"] == pytest.approx(2.0, rel=0.15)
    assert s.loc[(0.3, "m_q"), "ratio"] == pytest.approx(1.0, rel=0.15)
    assert s.loc[(0.4, "m_w"), "scatter"] > s.loc[(0.2, "m_w"), "scatter"]
    assert (s["n"] == 200).all()


def test_campaign_plots_return_figures_of_the_table():
    import matplotlib
    matplotlib.use("Agg")
    import sidlib.plotting as splt

    t = _synthetic_table()
    fig = splt.plot_standard_errors(t[t.pulse_width_s == 0.3], title="mc")
    ax = fig.axes[0]
    heights = [p.get_height() for p in ax.patches]
    assert len(heights) == 6
    assert heights[0] == pytest.approx(100 * 0.1 / 1.8, rel=0.15)   # m_w scatter, % of truth
    assert heights[2] == pytest.approx(100 * 0.05 / 1.8)             # m_w reported
    fig2 = splt.plot_accuracy(t, "pulse_width_s", parameters=["m_w"], mark=(0.3, "rule"))
    y = fig2.axes[0].lines[0].get_ydata()
    assert y[0] < y[1] < y[2]
    fig3 = splt.plot_accuracy(t.assign(pulse_width_s=t.pulse_width_s.astype(str)),
                              "pulse_width_s")
    assert [tl.get_text() for tl in fig3.axes[0].get_xticklabels()] == ["0.2", "0.3", "0.4"]
    with pytest.raises(ValueError, match="nope"):
        splt.plot_accuracy(t, "nope")
    matplotlib.pyplot.close("all")


def test_runs_whose_key_has_values_of_different_kinds_still_make_one_table():
    # Arrow cannot unify text in one run's column with a number in another's: the
    # table falls back to pandas' concat, an object column, as before this was Arrow
    import pyarrow as pa

    from sidlib.campaign import _concat
    one = pa.table({"key": pa.array(["auto"]), "estimate": pa.array([1.0])})
    two = pa.table({"key": pa.array([3]), "estimate": pa.array([2.0])})
    t = _concat([one, two])
    assert isinstance(t, pd.DataFrame) and t["key"].tolist() == ["auto", 3]
    assert t["estimate"].tolist() == [1.0, 2.0]
