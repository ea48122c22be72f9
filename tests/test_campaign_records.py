"""Campaigns over a user's own records and model: the model as `sidlib estimate` takes it,
failures that say what failed, Ctrl-C, and the columns meaning what the commands print."""

from __future__ import annotations

import pathlib

import numpy as np
import pandas as pd
import pytest

import sidlib as sid
from sidlib import cli
from sidlib.campaign import CampaignError, load_spec, run_campaign
from sidlib.io import Maneuver, write_maneuver

from short_period import SP_TOML, TRUTH, noisy_record, response

ROOT = pathlib.Path(__file__).resolve().parents[1]


def _sweep_record(path, seed, *, fs_hz=50.0, duration_s=20.0, overwrite=False):
    """A generic short-period record (no axis, no airspeed): a 0.1-3 Hz elevator sweep."""
    t = np.arange(0, duration_s, 1 / fs_hz)
    f = 0.1 + (3.0 - 0.1) * t / duration_s
    de = np.deg2rad(2.0) * np.sin(2 * np.pi * np.cumsum(f) / fs_hz) * (t > 1.0)
    z = response(t, de) + np.random.default_rng(seed).normal(0, np.deg2rad([0.05, 0.1]),
                                                             (t.size, 2))
    m = Maneuver.from_arrays(t, {"de": de, "alpha": z[:, 0], "q": z[:, 1]}, name=path.stem,
                             inputs=["de"], outputs=["alpha", "q"],
                             units={"t": "s", "de": "deg", "alpha": "deg", "q": "deg/s"})
    return write_maneuver(m, path, float_format="%.8f", overwrite=overwrite)[0]


@pytest.fixture(scope="module")
def user(tmp_path_factory):
    """A user's folder: recs/ (three generic records), model/sp.toml, specs/ for sweep files."""
    d = tmp_path_factory.mktemp("user")
    (d / "recs").mkdir()
    for seed in range(3):
        _sweep_record(d / "recs" / f"sweep_{seed}.csv", seed)
    (d / "model").mkdir()
    (d / "model" / "sp.toml").write_text(SP_TOML)
    (d / "model" / "factory.py").write_text(
        "import pathlib\nfrom sidlib.modelfile import model_from_toml\n\n\ndef build():\n"
        "    return model_from_toml((pathlib.Path(__file__).parent / 'sp.toml').read_text())\n")
    (d / "specs").mkdir()
    return d


def _spec(folder, fixed, *, stages=("estimate",), extra="", name="spec.toml",
          glob="../recs/*.csv"):
    lines = "\n".join(f"{k} = {v}" for k, v in fixed.items())
    p = folder / "specs" / name
    p.write_text(f'[campaign]\nname = "user"\nstages = {list(stages)!r}\n{extra}\n'
                 f'[records]\nglob = "{glob}"\n[fixed]\n{lines}\n'.replace("'", '"'))
    return p


def _one_line_error(capsys):
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1, err
    return err[0]


def test_a_records_campaign_estimates_a_toml_model_given_relative_to_the_sweep_file(
        user, tmp_path):
    path = _spec(user, {"model": '"../model/sp.toml"'}, name="toml.toml")
    path.write_text(path.read_text() + '[sweep]\nmethod = ["fdoe", "tdoe"]\n')
    res = run_campaign(path, tmp_path / "out", workers=2, progress=False)
    t = res.results
    assert (res.finished, res.failed) == (6, 0) and t.error.isna().all()
    truth = t.parameter.map(TRUTH)
    z = (t.estimate - truth) / t.std_error
    assert set(t.parameter) == set(TRUTH) and np.all(np.abs(z) < 4), z.round(1).tolist()
    # the same numbers as sid.estimate on the record with the model file
    rec = user / "recs" / "sweep_1.csv"
    direct = sid.estimate(sid.read_maneuver(rec), str(user / "model" / "sp.toml"),
                          method="tdoe")
    got = t[(t.method == "tdoe") & t.record.str.endswith("sweep_1.csv")].set_index("parameter")
    np.testing.assert_allclose(got.estimate[direct.params.index], direct.params, rtol=1e-9)
    np.testing.assert_allclose(got.std_error[direct.params.index], direct.std_errors, rtol=1e-9)


def test_a_factory_model_is_loaded_in_each_worker(user, tmp_path):
    path = _spec(user, {"model": '"../model/factory.py:build"', "method": '"fdoe"'},
                 name="factory.toml")
    s = load_spec(path)
    assert s.models["../model/factory.py:build"] == {
        "factory": f"{(user / 'model' / 'factory.py').resolve()}:build"}
    res = run_campaign(s, tmp_path / "out", workers=2, progress=False)
    t = res.results
    assert res.finished == 3 and t.error.isna().all() and set(t.parameter) == set(TRUTH)


@pytest.mark.slow
def test_a_toml_model_reaches_dask_workers_as_its_definition(user, tmp_path):
    pytest.importorskip("distributed")
    path = _spec(user, {"model": '"../model/sp.toml"', "method": '"fdoe"'}, name="dask.toml")
    pool = run_campaign(path, tmp_path / "pool", workers=2, progress=False)
    dask = run_campaign(path, tmp_path / "dask", workers=1, dask="local", progress=False)
    assert dask.finished == 3
    pd.testing.assert_frame_equal(dask.results.drop(columns="wall_s"),
                                  pool.results.drop(columns="wall_s"))


@pytest.mark.parametrize("model, says", [
    ('"../model/nope.toml"', "no such file"),
    ('"../model/broken.toml"', "TOML syntax error"),
    ('"../model/factory.py:nope"', "no function 'nope'"),
    ('"short_period"', "unknown model 'short_period'"),
])
def test_a_model_that_cannot_be_loaded_is_a_spec_error_naming_the_key(user, tmp_path, capsys,
                                                                      model, says):
    (user / "model" / "broken.toml").write_text("name = [\n")
    path = _spec(user, {"model": model}, name="bad_model.toml")
    assert cli.main(["campaign", str(path), "--out", str(tmp_path / "out")]) == 2
    line = _one_line_error(capsys)
    assert "fixed.model:" in line and says in line, line
    assert not (tmp_path / "out").exists()                 # refused before anything ran


def test_an_airspeed_for_a_model_file_is_refused_not_ignored(user):
    path = _spec(user, {"model": '"../model/sp.toml"', "airspeed_mps": 40.0},
                 name="airspeed.toml")
    with pytest.raises(CampaignError, match=r"^fixed\.model: model \.\./model/sp\.toml uses "
                                            "no airspeed"):
        load_spec(path)


def test_generic_records_without_a_model_are_refused_at_load(user, tmp_path, capsys):
    path = _spec(user, {"method": '"fdoe"'}, name="no_model.toml")
    assert cli.main(["campaign", str(path), "--out", str(tmp_path / "out")]) == 2
    line = _one_line_error(capsys)
    assert "fixed.model: the estimate stage needs a model" in line
    assert "sweep_0.csv" in line and "declares no axis" in line
    assert not (tmp_path / "out").exists()


def test_rig_records_without_a_model_take_their_axis_rig_model():
    s = load_spec({"campaign": {"name": "hawk", "stages": ["estimate"]},
                   "records": {"glob": str(ROOT / "data" / "hawk" / "pitch_*.csv")}})
    assert s.models == {} and all("model" not in r for r in s.runs)


def test_a_campaign_whose_runs_all_fail_exits_1_naming_the_first_record_and_error(
        user, tmp_path, capsys):
    # 40 Hz is above the records' Nyquist frequency (25 Hz): every run fails
    path = _spec(user, {"model": '"../model/sp.toml"', "band_hz": "[1.0, 40.0]"},
                 name="all_fail.toml")
    assert cli.main(["campaign", str(path), "--out", str(tmp_path / "out")]) == 1
    line = _one_line_error(capsys)
    assert "all 3 of 3 runs failed" in line and "sweep_0.csv" in line
    assert "ManeuverError" in line and "Nyquist" in line
    # resumed, nothing to run: still every run failed
    assert cli.main(["campaign", str(path), "--out", str(tmp_path / "out")]) == 1
    assert "all 3 of 3 runs failed" in _one_line_error(capsys)


def test_a_campaign_with_some_failed_runs_exits_0_and_names_the_first(user, tmp_path, capsys):
    path = _spec(user, {"model": '"../model/sp.toml"'}, name="some_fail.toml")
    path.write_text(path.read_text() + '[sweep]\nband_hz = [[0.2, 3.0], [1.0, 40.0]]\n')
    assert cli.main(["campaign", str(path), "--out", str(tmp_path / "out")]) == 0
    out = capsys.readouterr().out.strip().splitlines()
    assert len(out) == 1 and "3 of 6 runs failed, the first (record " in out[0]
    assert "all 3" not in out[0]


def _pitch_record(folder, seed):
    m = sid.rig.simulate_maneuver("pitch", "3-2-1-1", seed=seed, duration_s=12.0)
    return write_maneuver(m, folder / f"pitch_{seed}.csv")[0]


@pytest.mark.parametrize("covariance", [None, "cramer-rao"])
def test_compat_std_error_is_what_sidlib_compat_reports(tmp_path, covariance):
    (tmp_path / "recs").mkdir()
    rec = _pitch_record(tmp_path / "recs", 4)
    fixed = {"kinematics": "nonlinear"}
    if covariance:
        fixed["covariance"] = covariance
    res = run_campaign(load_spec({"campaign": {"name": "c", "stages": ["compat"]},
                                  "fixed": fixed, "records": {"glob": "recs/*.csv"}},
                                 base_dir=tmp_path), tmp_path / "out", workers=1,
                       progress=False)
    t = res.results.set_index("parameter")
    c = sid.compat.estimate_compatibility(sid.read_maneuver(rec), gyros=["q"], **fixed)
    np.testing.assert_allclose(t.estimate[c.params.index], c.params, rtol=1e-9)
    np.testing.assert_allclose(t.std_error[c.params.index], c.std_errors, rtol=1e-9)
    colored = c.std_errors_by_method["colored"]
    np.testing.assert_allclose(t.std_error_corrected[c.params.index], colored, rtol=1e-9)
    # the plain Cramér-Rao bound is several times smaller: it is in neither column
    assert np.all(c.cr_std_errors < 0.7 * colored)


def test_seeds_on_a_records_campaign_are_refused(user):
    path = _spec(user, {"model": '"../model/sp.toml"'}, extra="seeds = 6", name="seeds.toml")
    with pytest.raises(CampaignError, match=r"^campaign\.seeds: 6 seeds, but a \[records\] "
                                            r"campaign's stages \(estimate\) use no seed"):
        load_spec(path)
    one = _spec(user, {"model": '"../model/sp.toml"'}, extra="seeds = [7]", name="seed1.toml")
    assert [seed for _, seed, _ in load_spec(one).run_table()] == [7, 7, 7]


def test_a_glob_matching_nothing_says_it_is_relative_to_the_sweep_file(user):
    path = _spec(user, {"model": '"../model/sp.toml"'}, glob="../recs/*.CSV", name="glob.toml")
    with pytest.raises(CampaignError) as info:
        load_spec(path)
    msg = str(info.value)
    assert msg.startswith("records.glob: '../recs/*.CSV' matches no file")
    assert "relative to the sweep file's folder" in msg and str(user / "specs") in msg


def test_an_edited_model_file_is_another_campaign_not_a_resume(tmp_path):
    # the runs done so far were fitted with the old model: resuming would mix the two
    d = tmp_path / "user"
    (d / "specs").mkdir(parents=True)
    (d / "recs").mkdir()
    _sweep_record(d / "recs" / "sweep_0.csv", 0)
    (d / "sp.toml").write_text(SP_TOML)
    path = _spec(d, {"model": '"../sp.toml"', "method": '"fdoe"'})
    before = load_spec(path).hash
    run_campaign(path, tmp_path / "out", workers=1, progress=False)
    assert load_spec(path).hash == before                  # the same files: a resume
    (d / "sp.toml").write_text(SP_TOML.replace("Mq = -1.0", "Mq = -2.0"))
    assert load_spec(path).hash != before
    with pytest.raises(CampaignError, match="used by a different campaign"):
        run_campaign(path, tmp_path / "out", workers=1, progress=False)


def test_an_edited_record_is_run_again_on_resume_and_the_others_are_not(tmp_path):
    # its run id held only its path: a record re-exported with corrections kept the old
    # record's results on resume, silently
    d = tmp_path / "user"
    (d / "specs").mkdir(parents=True)
    (d / "recs").mkdir()
    for seed in range(2):
        _sweep_record(d / "recs" / f"sweep_{seed}.csv", seed)
    (d / "sp.toml").write_text(SP_TOML)
    path = _spec(d, {"model": '"../sp.toml"', "method": '"fdoe"'})
    first = run_campaign(path, tmp_path / "out", workers=1, progress=False)
    again = run_campaign(path, tmp_path / "out", workers=1, progress=False)
    assert (first.finished, again.finished, again.skipped) == (2, 0, 2)
    _sweep_record(d / "recs" / "sweep_1.csv", 7, overwrite=True)    # the same file, new data
    edited = run_campaign(path, tmp_path / "out", workers=1, progress=False)
    assert (edited.finished, edited.skipped) == (1, 1)
    t = edited.results
    new = t[t.record.str.endswith("sweep_1.csv")].set_index("parameter").estimate
    direct = sid.estimate(sid.read_maneuver(d / "recs" / "sweep_1.csv"), str(d / "sp.toml"))
    assert np.allclose(new[list(TRUTH)], direct.params[list(TRUTH)], rtol=1e-9)
    assert len(t) == len(first.results)                     # the old run is not in the table


def test_a_runs_warnings_are_kept_in_the_table_and_counted(tmp_path):
    # they were silenced in the worker: a record cut while its response still moves gave
    # fdoe 3 standard errors off with no word in the table
    d = tmp_path / "user"
    (d / "specs").mkdir(parents=True)
    (d / "recs").mkdir()
    for name, duration_s in (("a_long", 12.0), ("b_cut", 4.5)):
        t = np.arange(0, duration_s, 0.02)
        de = 0.03 * sid.inputs.multistep("3-2-1-1", t, pulse_width_s=0.4, start_s=1.0)
        m = noisy_record(t, de, response(t, de), 1, input={"start_s": 1.0}, name=name)
        write_maneuver(m, d / "recs" / f"{name}.csv", float_format="%.9f")
    (d / "sp.toml").write_text(SP_TOML)
    res = run_campaign(_spec(d, {"model": '"../sp.toml"', "method": '"fdoe"'}),
                       tmp_path / "out", workers=1, progress=False)
    w = res.results.drop_duplicates("run_id").set_index("record")["warnings"]
    assert w.isna().tolist() == [True, False]
    assert w.iloc[1].startswith("RecordWarning: the record does not end at rest")
    assert "1 of 2 runs warned" in res.summary_line() and "b_cut.csv" in res.summary_line()
    # the summary of the Monte Carlo still takes the table (warnings is no sweep key)
    sid.montecarlo.monte_carlo_summary(res.results[res.results.record.str.contains("a_long")])
