"""sidlib.plotting on a user's records and tables, not only the rig's (from the user audit).

* plot_maneuver of a generic record draws its own inputs, outputs and other columns,
  with their units;
* plot_fourier_coefficients defaults to a generic record's first output, and a
  missing column is an error naming it and the record's columns;
* the campaign figures take the stage the table has (or the one asked for);
* a result read from JSON says it holds no time responses and how to get them;
* plot_overlay takes a list of maneuvers as well as a dict.

A generic short-period aircraft (``short_period.py``, no Hawk value anywhere).
"""

import matplotlib

matplotlib.use("Agg")

import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pandas as pd  # noqa: E402
import pytest  # noqa: E402

import sidlib as sid  # noqa: E402
import sidlib.plotting as splt  # noqa: E402
from short_period import response  # noqa: E402


@pytest.fixture(autouse=True)
def _close_figures():
    yield
    plt.close("all")


def _record(name="sp", seed=0, nz=False):
    t = np.arange(0.0, 12.0, 0.02)
    de = np.where((t > 1.0) & (t < 2.0), 0.02, 0.0) - np.where((t >= 2.0) & (t < 3.0), 0.02, 0.0)
    y = response(t, de)
    rng = np.random.default_rng(seed)
    cols = {"de": de, "alpha": y[:, 0] + rng.normal(0, 5e-4, t.size),
            "q": y[:, 1] + rng.normal(0, 1e-3, t.size)}
    units = {"de": "rad", "alpha": "rad", "q": "rad/s"}
    outputs = ["alpha", "q"]
    if nz:
        cols["nz"] = 0.8 * y[:, 0]
        units["nz"] = "1"
        outputs.append("nz")
    return sid.Maneuver.from_arrays(t, cols, inputs=["de"], outputs=outputs, units=units,
                                    name=name)


# -- plot_maneuver --------------------------------------------------------------------------

def test_plot_maneuver_of_a_generic_record_draws_its_inputs_and_outputs_with_units():
    m = _record()
    fig = splt.plot_maneuver(m)
    axes = fig.axes
    assert [a.get_ylabel() for a in axes] == ["de [deg]", "alpha [deg]", "q [deg/s]"]
    assert [[line.get_label() for line in a.lines] for a in axes] == [["de"], ["alpha"], ["q"]]
    np.testing.assert_allclose(axes[2].lines[0].get_ydata(), np.rad2deg(m["q"]))
    assert axes[-1].get_xlabel() == "time [s]"
    assert fig._suptitle.get_text() == "sp"


def test_plot_maneuver_of_a_generic_record_groups_signals_of_one_unit():
    fig, axes = plt.subplots(4, 1)
    assert splt.plot_maneuver(_record(nz=True), ax=axes) is fig
    assert [a.get_ylabel() for a in axes] == ["de [deg]", "alpha [deg]", "q [deg/s]", "nz [1]"]
    # inputs and outputs apart even of one unit; outputs of one unit share a panel
    m = _record().copy(inputs=["de", "q"], outputs=["alpha"])
    assert [a.get_ylabel() for a in splt.plot_maneuver(m).axes] == [
        "de [deg]", "q [deg/s]", "alpha [deg]"]
    m = _record().copy(units={"t": "s", "de": "rad", "alpha": "rad", "q": "rad"})
    fig = splt.plot_maneuver(m)
    assert [a.get_ylabel() for a in fig.axes] == ["de [deg]", "alpha, q [deg]"]
    assert [line.get_label() for line in fig.axes[1].lines] == ["alpha", "q"]
    # a column neither input nor output is drawn too, last
    m = _record(nz=True).copy(outputs=["alpha", "q"])
    assert [a.get_ylabel() for a in splt.plot_maneuver(m).axes] == [
        "de [deg]", "alpha [deg]", "q [deg/s]", "nz [1]"]


def test_plot_maneuver_of_a_rig_maneuver_keeps_its_four_panels():
    m = sid.rig.simulate_maneuver("pitch", "3-2-1-1", seed=0, duration_s=6.0)
    labels = [a.get_ylabel() for a in splt.plot_maneuver(m).axes]
    assert labels == ["command [deg]", "deflection [deg]", "rate [deg/s]", "attitude [deg]"]


# -- plot_fourier_coefficients --------------------------------------------------------------

def test_fourier_coefficients_of_a_generic_record_default_to_its_first_output():
    m = _record()
    ax = splt.plot_fourier_coefficients(m).axes[0]
    assert ax.get_ylabel() == "|b_k| of alpha [deg]"
    f, b = sid.transforms.fourier_sine_coefficients(m["alpha"], m.t)
    keep = f <= 15.0
    np.testing.assert_allclose(ax.lines[0].get_ydata(), np.rad2deg(np.abs(b[keep])))
    assert splt.plot_fourier_coefficients(m, column="q").axes[0].get_ylabel() == \
        "|b_k| of q [deg/s]"
    m = _record(nz=True)                       # a column in its own unit is not scaled
    ax = splt.plot_fourier_coefficients(m, column="nz").axes[0]
    assert ax.get_ylabel() == "|b_k| of nz [1]"
    _, b = sid.transforms.fourier_sine_coefficients(m["nz"], m.t)
    np.testing.assert_allclose(ax.lines[0].get_ydata(), np.abs(b[keep]))


def test_fourier_coefficients_of_a_missing_column_name_it_and_the_record_columns():
    with pytest.raises(sid.ManeuverError, match=r"column theta: .*'sp' has no column "
                       r"'theta'; its columns: de, alpha, q"):
        splt.plot_fourier_coefficients(_record(), column="theta")
    rig = sid.rig.simulate_maneuver("pitch", "3-2-1-1", seed=0, duration_s=6.0)
    assert splt.plot_fourier_coefficients(rig).axes[0].get_ylabel() == "|b_k| of theta [deg]"


# -- campaign figures ----------------------------------------------------------------------

def _campaign_table(stages=("compat",), seeds=40):
    """A campaign table with known scatter per stage: b_q 2e-4 about 0.01 rad/s, reported 1e-4."""
    rng = np.random.default_rng(1)
    rows = []
    for stage in stages:
        for record in ("c0.csv", "c1.csv"):
            for seed in range(seeds):
                for name, truth, sd, se in (("b_q", 0.01, 2e-4, 1e-4),
                                            ("lambda_q", 0.04, 4e-4, 4e-4)):
                    rows.append({"run_id": f"{record}-{seed}", "seed": seed, "record": record,
                                 "parameter": f"{name}_{stage}" if stage != "compat" else name,
                                 "stage": stage, "estimate": truth + sd * rng.standard_normal(),
                                 "std_error": se, "std_error_corrected": se, "truth": truth,
                                 "converged": True, "error": None, "wall_s": 1.0})
    return pd.DataFrame(rows)


def test_campaign_figures_of_a_compat_campaign_summarise_its_compat_stage():
    t = _campaign_table()
    ax = splt.plot_standard_errors(t[t.record == "c0.csv"]).axes[0]
    assert [tl.get_text() for tl in ax.get_xticklabels()] == ["b_q", "lambda_q"]
    heights = [p.get_height() for p in ax.patches]
    assert heights[0] == pytest.approx(100 * 2e-4 / 0.01, rel=0.3)     # b_q scatter, % of truth
    assert heights[2] == pytest.approx(100 * 1e-4 / 0.01)              # b_q reported
    labels = ax.get_legend_handles_labels()[1]
    assert "reported by compat" in labels and "reported (Cramér–Rao)" not in labels
    ax = splt.plot_accuracy(t, "record").axes[0]
    assert [line.get_label() for line in ax.lines[::2]] == ["b_q RMS error", "lambda_q RMS error"]
    assert [tl.get_text() for tl in ax.get_xticklabels()] == ["c0.csv", "c1.csv"]


def test_campaign_figures_take_the_estimate_stage_first_or_the_stage_asked_for():
    t = _campaign_table(("compat", "estimate"), seeds=10)
    names = [tl.get_text() for tl in splt.plot_standard_errors(t).axes[0].get_xticklabels()]
    assert names == ["b_q_estimate", "lambda_q_estimate"]
    ax = splt.plot_accuracy(t, "record", stage="compat").axes[0]
    assert [line.get_label() for line in ax.lines[::2]] == ["b_q RMS error", "lambda_q RMS error"]
    with pytest.raises(sid.InputError, match=r"stage 'notebook' is not in the table "
                       r"\(its stages: compat, estimate\)"):
        splt.plot_standard_errors(t, stage="notebook")
    t2 = _campaign_table(("compat", "notebook"), seeds=10)
    with pytest.raises(sid.InputError, match="stages compat, notebook and no 'estimate'; "
                       "give stage="):
        splt.plot_accuracy(t2, "record")


def test_a_table_of_several_sweep_points_or_truths_is_not_pooled_into_one_sample():
    # the scatter of two methods (or of records with other truths) is no Monte Carlo
    # scatter, and the bias was taken against the first row's truth
    t = _campaign_table()
    two = pd.concat([t.assign(method="fdoe"), t.assign(method="tdoe")])
    with pytest.raises(sid.InputError, match=r"several sweep points \(method: fdoe, tdoe\); "
                       r"summarise by it \(by='method'\)"):
        splt.plot_standard_errors(two)
    s = sid.montecarlo.monte_carlo_summary(two, by="method", stage="compat")
    assert s.loc[("tdoe", "b_q"), "n"] == 80
    other = t.copy()
    other.loc[other.record == "c1.csv", "truth"] *= 1.1
    with pytest.raises(sid.InputError, match="rows of b_q have different truths"):
        sid.montecarlo.monte_carlo_summary(other, stage="compat")
    assert sid.montecarlo.monte_carlo_summary(other, by="record", stage="compat").shape[0] == 4


# -- results read from JSON ----------------------------------------------------------------

def _fit(method="fdoe"):
    import warnings
    from short_period import SP_TOML
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return sid.estimate(_record(), sid.modelfile.model_from_toml(SP_TOML), method=method)


def test_a_result_read_from_json_says_it_holds_no_time_responses_and_how_to_get_them():
    r = _fit()
    assert len(splt.plot_fit(r).axes) == 2                 # the fit itself has them
    rj = sid.results.EstimationResult.from_json(r.to_json())
    for plot in (splt.plot_fit, splt.plot_residuals):
        with pytest.raises(sid.InputError) as e:
            plot(rj)
        msg = str(e.value)
        assert "holds no time responses" in msg and "read from JSON" in msg
        assert "sidlib.estimate" in msg and "sidlib.validation.validate" in msg
        assert "time_response" not in msg
    # the way out it names works: the model the JSON records predicts the record
    v = sid.validation.validate(rj, _record(seed=1))
    assert len(splt.plot_validation(v).axes) == 2
    # without a model to predict with, only the re-fit is offered
    bare = sid.results.EstimationResult.from_covariance(pd.Series({"a": 1.0}), [[0.01]])
    with pytest.raises(sid.InputError, match="sidlib.estimate for them$"):
        splt.plot_fit(bare)


def test_frequency_fit_of_a_time_domain_or_json_result_says_why_it_has_no_transforms():
    r = _fit()
    assert len(splt.plot_frequency_fit(r).axes) == 2
    for res in (_fit("tdoe"), sid.results.EstimationResult.from_json(r.to_json())):
        with pytest.raises(sid.InputError, match="no Fourier transforms .*time-domain fit "
                           ".*read from JSON .*method='fdoe' or 'fdee'"):
            splt.plot_frequency_fit(res)
    assert _fit("fdee").measured_f is not None             # the methods it names have them


# -- plot_overlay ---------------------------------------------------------------------------

def test_plot_overlay_takes_a_list_of_maneuvers_labelled_by_their_names():
    a, b = _record("flight 1", seed=0), _record("flight 2", seed=1)
    ax = splt.plot_overlay([a, b], "q").axes[0]
    assert [line.get_label() for line in ax.lines] == ["flight 1", "flight 2"]
    assert ax.get_ylabel() == "q [deg/s]"
    np.testing.assert_allclose(ax.lines[1].get_ydata(), np.rad2deg(b["q"]))
    ax = splt.plot_overlay((a, _record("flight 1", seed=2)), "alpha").axes[0]
    assert [line.get_label() for line in ax.lines] == ["flight 1 #1", "flight 1 #2"]
    assert [line.get_label() for line in splt.plot_overlay(a, "q").axes[0].lines] == ["flight 1"]
    with pytest.raises(sid.ManeuverError, match="'flight 1' has no column 'theta'; "
                       "its columns: de, alpha, q"):
        splt.plot_overlay([a, b], "theta")
    with pytest.raises(sid.InputError, match="no maneuvers"):
        splt.plot_overlay([], "q")
