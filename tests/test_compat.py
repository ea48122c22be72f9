"""Specification of sidlib.compat: the data compatibility check (Sec. VI.B, Table 1)."""

import json
import warnings

import numpy as np
import pytest
from numpy.testing import assert_allclose

import sidlib as sid
from sidlib.compat import (GYRO_PARAMS, apply_compatibility, estimate_compatibility,
                           reconstruct_attitudes)
from sidlib.exceptions import (CompatibilityWarning, IdentifiabilityError,
                               IdentifiabilityWarning, ManeuverError, SaturationWarning)

TABLE1 = sid.hawk.TABLE1_GYRO_ERRORS
DT = 0.01


# -- a synthetic record, independent of the virtual rig ------------------------------

def _attitude_history(t, amplitude_deg, seed):
    """Smooth random multisine attitudes phi, theta, psi and their rates (rad, rad/s)."""
    rng = np.random.default_rng(seed)
    att = np.zeros((3, t.size))
    rate = np.zeros((3, t.size))
    for i, amp in enumerate(np.deg2rad(amplitude_deg)):
        freqs = np.array([0.12, 0.3, 0.5, 0.75, 1.1])
        ph = rng.uniform(0, 2 * np.pi, freqs.size)
        a = amp / np.sqrt(freqs.size) * rng.uniform(0.5, 1.0, freqs.size)
        w = 2 * np.pi * freqs
        att[i] = np.sum(a[:, None] * np.sin(w[:, None] * t + ph[:, None]), axis=0)
        rate[i] = np.sum((a * w)[:, None] * np.cos(w[:, None] * t + ph[:, None]), axis=0)
    return att, rate


def _body_rates(att, att_rate):
    """Inverse of Eqs. 6-8: p, q, r from attitudes and their rates."""
    phi, theta = att[0], att[1]
    dphi, dtheta, dpsi = att_rate
    p = dphi - dpsi * np.sin(theta)
    q = dtheta * np.cos(phi) + dpsi * np.cos(theta) * np.sin(phi)
    r = -dtheta * np.sin(phi) + dpsi * np.cos(theta) * np.cos(phi)
    return np.vstack([p, q, r])


def synthetic_record(*, seed=0, duration_s=20.0, amplitude_deg=(10.0, 8.0, 12.0),
                     errors=TABLE1, gyro_noise_dps=0.0, attitude_noise_deg=0.0,
                     nonlinear=True, noise_seed=None, name="synthetic"):
    """Gyros with Eq. 12 errors and noise, attitudes nearly error free."""
    t = np.arange(0, duration_s, DT)
    att, att_rate = _attitude_history(t, amplitude_deg, seed)
    w = _body_rates(att, att_rate) if nonlinear else att_rate
    rng = np.random.default_rng(seed + 1000 if noise_seed is None else noise_seed)
    cols = {}
    for i, g in enumerate("pqr"):
        cols[g] = ((1 + errors[f"lambda_{g}"]) * w[i] + errors[f"b_{g}"]
                   + np.deg2rad(gyro_noise_dps) * rng.standard_normal(t.size))
    for i, a in enumerate(("phi", "theta", "psi")):
        cols[a] = att[i] + np.deg2rad(attitude_noise_deg) * rng.standard_normal(t.size)
    m = sid.Maneuver.from_arrays(t, cols, axis="lat", name=name, truth=dict(errors))
    return m, w


def _within(res, k=3.0):
    s = res.summary()
    return (s["estimate"] - s["truth"]).abs() / s["std_error"] < k


# -- kinematics -------------------------------------------------------------------

@pytest.mark.parametrize("kinematics", ["linear", "nonlinear"])
def test_reconstruction_integrates_the_kinematics(kinematics):
    t = np.arange(0, 10, DT)
    att, att_rate = _attitude_history(t, (20.0, 15.0, 30.0), seed=3)
    w = _body_rates(att, att_rate) if kinematics == "nonlinear" else att_rate
    rec = reconstruct_attitudes(t, w, att[:, 0], kinematics=kinematics)
    assert_allclose(rec, att, atol=np.deg2rad(1e-4))


def test_linear_kinematics_are_wrong_at_large_angles():
    t = np.arange(0, 10, DT)
    att, att_rate = _attitude_history(t, (20.0, 15.0, 30.0), seed=3)
    w = _body_rates(att, att_rate)
    lin = reconstruct_attitudes(t, w, att[:, 0], kinematics="linear")
    assert np.max(np.abs(lin - att)) > np.deg2rad(1.0)


# -- estimation on exact data ----------------------------------------------------------

def test_noise_free_linear_record_gives_table1_exactly():
    m, _ = synthetic_record(nonlinear=False)
    res = estimate_compatibility(m)
    assert res.converged and res.iterations <= 10
    assert_allclose(res.params[list(GYRO_PARAMS)], [TABLE1[n] for n in GYRO_PARAMS],
                    rtol=0, atol=1e-6)        # O(dt^4) integration error


def test_nonlinear_kinematics_are_needed_for_large_angle_records():
    m, _ = synthetic_record(amplitude_deg=(20.0, 15.0, 25.0))
    res = estimate_compatibility(m, kinematics="nonlinear")
    assert_allclose(res.params[list(GYRO_PARAMS)], [TABLE1[n] for n in GYRO_PARAMS],
                    rtol=1e-5, atol=1e-7)
    with pytest.warns(CompatibilityWarning, match="kinematics='nonlinear'"):
        lin = estimate_compatibility(m, kinematics="linear")
    assert np.max(np.abs(lin.params - res.params)) > 1e-3


def test_corrected_gyros_are_the_true_rates():
    m, w = synthetic_record(nonlinear=False)
    res = estimate_compatibility(m)
    c = res.corrected(m)
    for i, g in enumerate("pqr"):
        assert_allclose(c[g], w[i], atol=1e-6)
    assert c.meta["compat"]["lambda_q"] == pytest.approx(res.params["lambda_q"])
    assert_allclose(m["q"], (1 + TABLE1["lambda_q"]) * w[1] + TABLE1["b_q"])  # input untouched


# -- noisy records ------------------------------------------------------------------------

def test_noisy_record_estimates_within_three_standard_errors():
    m, _ = synthetic_record(nonlinear=False, gyro_noise_dps=0.3, attitude_noise_deg=0.02,
                            seed=4)
    res = estimate_compatibility(m)
    assert res.converged
    assert _within(res).all(), res.summary()
    # the plain Cramér-Rao bounds are much smaller than the honest ones
    assert (res.std_errors / res.cr_std_errors).min() > 2


def test_smoothing_the_gyros_first_changes_little():
    m, _ = synthetic_record(nonlinear=False, gyro_noise_dps=0.3, attitude_noise_deg=0.02,
                            seed=5)
    raw = estimate_compatibility(m)
    smo = estimate_compatibility(m, smooth_gyros=True)
    assert smo.smooth_gyros
    assert ((smo.params - raw.params).abs() / raw.std_errors).max() < 0.3


def test_several_maneuvers_share_the_gyro_errors():
    m1, _ = synthetic_record(nonlinear=False, gyro_noise_dps=0.3, seed=6, name="a")
    m2, _ = synthetic_record(nonlinear=False, gyro_noise_dps=0.3, seed=7, name="b")
    both = estimate_compatibility([m1, m2])
    one = estimate_compatibility(m1)
    assert list(both.nuisance.index) == [f"{a}0[{s}]" for s in "ab"
                                         for a in ("phi", "theta", "psi")]
    assert (both.std_errors < one.std_errors).all()
    assert both.attitudes.index.nlevels == 2
    assert _within(both).all()


def test_result_summary_is_table1():
    m, _ = synthetic_record(nonlinear=False, gyro_noise_dps=0.3, seed=8)
    res = estimate_compatibility(m)
    s = res.summary()
    assert list(s.index) == list(GYRO_PARAMS)
    assert list(s.columns) == ["estimate", "std_error", "pct_error", "unit", "truth",
                               "error_in_se"]
    assert list(s["unit"]) == ["-", "rad/s"] * 3
    assert_allclose(s["pct_error"], 100 * s["std_error"] / s["estimate"].abs())
    assert_allclose(s["truth"], [TABLE1[n] for n in GYRO_PARAMS])
    assert_allclose(res.corr.to_numpy(), res.corr.to_numpy().T)
    assert_allclose(np.diag(res.corr), 1.0)
    assert set(res.std_errors_by_method.columns) == {"colored", "morelli-klein", "cramer-rao"}
    assert list(res.attitudes.columns) == ["phi_measured", "phi_reconstructed",
                                           "theta_measured", "theta_reconstructed",
                                           "psi_measured", "psi_reconstructed"]
    assert_allclose(res.residuals["theta"], res.attitudes["theta_measured"]
                    - res.attitudes["theta_reconstructed"])


def test_json_document_has_exactly_the_cli_schema(tmp_path):
    m, _ = synthetic_record(nonlinear=False, gyro_noise_dps=0.3, seed=9)
    res = estimate_compatibility(m, gyros=["q", "r"])
    d = res.to_dict()
    assert set(d) >= {"params", "correlation", "converged", "iterations", "cost", "method",
                      "band_hz"}
    assert d["corrections"] == {k: d["params"][k]["estimate"] for k in d["params"]}
    assert list(d["params"]) == ["lambda_q", "b_q", "lambda_r", "b_r"]
    assert set(d["params"]["b_q"]) == {"estimate", "std_error"}
    assert d["method"] == "tdoe-compat" and d["band_hz"] is None
    assert d["correlation"]["b_q"]["b_q"] == pytest.approx(1.0)
    path = res.to_json(tmp_path / "compat.json")
    assert json.loads(path.read_text()) == json.loads(json.dumps(d))
    with pytest.raises(FileExistsError):
        res.to_json(path)
    # the file corrects a maneuver like the result does
    a = apply_compatibility(m, path)
    b = apply_compatibility(m, res)
    c = apply_compatibility(m, d)
    assert_allclose(a["q"], b["q"])
    assert_allclose(c["r"], b["r"])
    assert_allclose(a["p"], m["p"])               # p not estimated: untouched


def test_apply_compatibility_rejects_bad_sources(tmp_path):
    m, _ = synthetic_record(nonlinear=False)
    with pytest.raises(ManeuverError, match="not found"):
        apply_compatibility(m, tmp_path / "nope.json")
    bad = tmp_path / "bad.json"
    bad.write_text("{")
    with pytest.raises(ManeuverError, match="JSON"):
        apply_compatibility(m, bad)
    with pytest.raises(ManeuverError, match="'m_w' is not a gyro correction") as e:
        apply_compatibility(m, {"params": {"m_w": {"estimate": 1.0}}})
    assert e.value.column == "m_w"
    with pytest.raises(ManeuverError, match="no gyro parameters"):
        apply_compatibility(m, {"params": {}})
    with pytest.raises(TypeError):
        apply_compatibility(m, 3.0)


# -- bad records -------------------------------------------------------------------------------

def test_missing_attitude_is_named():
    m, _ = synthetic_record(nonlinear=False)
    m2 = m.copy(data=m.data.drop(columns=["theta"]))
    with pytest.raises(ManeuverError, match="theta") as e:
        estimate_compatibility(m2, gyros=["q"])
    assert e.value.column == "theta"


def test_too_short_record_is_rejected():
    m, _ = synthetic_record(duration_s=0.5, nonlinear=False)
    with pytest.raises(ManeuverError, match="too short"):
        estimate_compatibility(m)


def test_saturated_gyros_warn_with_their_count():
    m, _ = synthetic_record(nonlinear=False)
    data = m.data.copy()
    data.iloc[100:107, data.columns.get_loc("q")] = np.deg2rad(150.0)
    data.iloc[300, data.columns.get_loc("q")] = -np.deg2rad(150.0)
    # the record declares its gyro's range: all 8 samples at it count, the lone one too
    with pytest.warns(SaturationWarning, match=r"column q, row 101: 8 saturated .*"
                                               r"; the compatibility estimates will be biased"):
        estimate_compatibility(m.copy(data=data, gyro_range_dps=150.0))


def test_nan_sample_is_located():
    m, _ = synthetic_record(nonlinear=False)
    data = m.data.copy()
    data.iloc[41, data.columns.get_loc("r")] = np.nan
    with pytest.raises(ManeuverError, match="row 42"):
        estimate_compatibility(m.copy(data=data))


def test_axis_without_motion_is_unidentifiable():
    m, _ = synthetic_record(nonlinear=False)
    data = m.data.copy()
    data["p"] = TABLE1["b_p"]
    data["phi"] = 0.0
    with pytest.raises(IdentifiabilityError) as e:
        estimate_compatibility(m.copy(data=data))
    assert "lambda_p" in e.value.params


def test_bad_options_are_rejected():
    m, _ = synthetic_record(nonlinear=False)
    for kw in (dict(kinematics="euler"), dict(gyros=["x"]), dict(covariance="huber"),
               dict(max_iter=0), dict(tol=0)):
        with pytest.raises(ValueError):
            estimate_compatibility(m, **kw)


# -- the attitude error model ------------------------------------------------------------------

def test_attitude_errors_are_unidentifiable_with_linear_kinematics():
    m, _ = synthetic_record(nonlinear=False, gyro_noise_dps=0.3)
    with pytest.raises(IdentifiabilityError, match="not identifiable") as e:
        estimate_compatibility(m, attitude_errors=True)
    assert "lambda_phi" in e.value.params and "b_psi" in e.value.params


def test_attitude_errors_with_nonlinear_kinematics_are_refused_or_flagged():
    # psi enters no other equation, so its bias is the initial yaw: refused.
    m, _ = synthetic_record(amplitude_deg=(20.0, 15.0, 25.0), gyro_noise_dps=0.3)
    with pytest.raises(IdentifiabilityError) as e:
        estimate_compatibility(m, kinematics="nonlinear", attitude_errors=True)
    assert "b_psi" in e.value.params
    assert "psi0" in str(e.value)


def test_a_parameter_the_record_cannot_determine_is_refused_before_iterating(monkeypatch):
    # the single-axis rig's pitch record has no yaw: b_psi and psi0 are refused at the start,
    # where the fit crept along the singular direction for all its iterations (8-60 s)
    m = sid.rig.simulate_maneuver("pitch", "3-2-1-1", seed=0)

    def no_fit(*a, **k):
        raise AssertionError("the fit ran")

    monkeypatch.setattr(sid.compat, "minimize_ml", no_fit)
    with pytest.raises(IdentifiabilityError, match="does not determine b_psi, psi0") as e:
        estimate_compatibility(m, kinematics="nonlinear", attitude_errors=True)
    assert set(e.value.params) == {"b_psi", "psi0"}


def test_attitude_scale_factors_alone_are_flagged_by_their_correlation():
    m, _ = synthetic_record(amplitude_deg=(20.0, 15.0, 25.0), gyro_noise_dps=0.3, seed=2)
    m = m.copy(data=m.data.drop(columns=["psi"]))       # phi and theta only
    with warnings.catch_warnings(record=True) as rec:
        warnings.simplefilter("always")
        try:
            res = estimate_compatibility(m, kinematics="nonlinear", attitude_errors=True)
        except IdentifiabilityError as e:              # refusing is also honest
            assert e.params
            return
    flagged = [w for w in rec if issubclass(w.category, IdentifiabilityWarning)]
    assert flagged and "lambda_phi" in str(flagged[0].message)
    assert any(abs(r) > 0.9 for *_, r in res.correlated(0.9))


# -- plots --------------------------------------------------------------------------------------

def test_plot_compatibility_shows_measured_and_reconstructed_in_deg():
    import matplotlib.pyplot as plt
    from sidlib.plotting import plot_compatibility

    m, _ = synthetic_record(nonlinear=False, gyro_noise_dps=0.3)
    res = estimate_compatibility(m)
    fig = plot_compatibility(res, "theta")
    ax = fig.axes[0]
    assert "deg" in ax.get_ylabel() and "s" in ax.get_xlabel()
    assert len(ax.lines) == 2
    assert_allclose(ax.lines[0].get_ydata(), np.rad2deg(m["theta"]))
    fig = res.plot(residuals=True)
    assert len(fig.axes) == 6
    _, axs = plt.subplots(3, 1)
    assert plot_compatibility(res, ax=axs) is axs[0].figure
    with pytest.raises(ValueError, match="attitude"):
        plot_compatibility(res, "alpha")
    with pytest.raises(TypeError):
        plot_compatibility(res, bogus=1)


# -- the virtual rig and the campaign (Table 1) -----------------------------------------------

RIG_RUNS = [("pitch", "3-2-1-1", "q"), ("yaw", "3-2-1-1", "r"), ("roll", "doublet", "p")]


@pytest.mark.parametrize("axis, shape, gyro", RIG_RUNS)
def test_rig_maneuver_gives_its_gyro_errors_within_three_standard_errors(axis, shape, gyro):
    m = sid.rig.simulate_maneuver(axis, shape, seed=3)
    res = estimate_compatibility(m, gyros=[gyro])
    assert res.converged
    assert _within(res).all(), res.summary()


def _campaign_runs():
    try:
        camp = sid.datasets.load_campaign("hawk")
    except Exception:                                   # not generated yet
        return None
    runs = {}
    for m in camp.values():
        shape = str((m.meta.get("input") or {}).get("shape", ""))
        for axis, want, gyro in RIG_RUNS:
            if m.axis == axis and shape == want and gyro not in runs:
                runs[gyro] = m
    return runs if len(runs) == 3 else None


def test_campaign_gyro_errors_are_within_three_standard_errors_of_the_truth():
    runs = _campaign_runs()
    if runs is None:
        pytest.skip("campaign data/hawk not available")
    for gyro, m in runs.items():
        res = estimate_compatibility(m, gyros=[gyro])
        assert _within(res).all(), (m.name, res.summary())
        # all six from each run too: every one within 3 SE
        full = estimate_compatibility(m)
        assert _within(full).all(), (m.name, full.summary())


def _rig_repeats(axis, shape, n_repeats):
    """The same rig flight measured with ``n_repeats`` independent noise seeds."""
    surface = sid.rig.RIG_AXES[axis]["surface"]
    m = sid.rig.simulate_maneuver(axis, shape, seed=0)
    flight = sid.rig.fly(axis, m[f"{surface}_cmd"], seed=0)
    imu = sid.imu.IMU()
    for k in range(n_repeats):
        rng = np.random.default_rng([k, 2026])
        noise = imu.gyro_noise(flight.t_s.size, rng)
        rates = imu.measure_rates(flight.true_rates_rad_s, noise_rad_s=noise)
        att = imu.measure_attitudes(flight.true_attitudes_rad, noise_rad_s=noise, rng=rng)
        cols = dict(zip(("p", "q", "r"), rates)) | dict(zip(("phi", "theta", "psi"), att))
        yield sid.Maneuver.from_arrays(flight.t_s, cols, axis=axis, name=f"{axis}_{k}")


@pytest.mark.slow
@pytest.mark.parametrize("axis, shape, gyro", RIG_RUNS)
def test_monte_carlo_scatter_matches_the_reported_standard_errors(axis, shape, gyro):
    """100 noise seeds on one rig flight: scatter vs mean reported SE.

    The reported (coloured-residual corrected) standard errors agree with the
    scatter to within 25 %; the paper's plain Cramér-Rao bounds do not --
    they are several times too small, because the integrated gyro noise
    makes the attitude residuals a random walk.
    """
    est, se = [], []
    for m in _rig_repeats(axis, shape, 100):
        res = estimate_compatibility(m, gyros=[gyro])
        est.append(res.params.to_numpy())
        se.append(res.std_errors_by_method.to_numpy())
    est, se = np.array(est), np.array(se).mean(axis=0)
    cols = list(res.std_errors_by_method.columns)
    scatter = est.std(axis=0, ddof=1)
    ratio = {c: scatter / se[:, j] for j, c in enumerate(cols)}
    truth = np.array([TABLE1[n] for n in res.params.index])
    bias = np.abs(est.mean(axis=0) - truth)
    assert np.all(bias < 3 * scatter / np.sqrt(len(est)) + 0.3 * scatter)
    assert np.all(np.abs(ratio["colored"] - 1) < 0.25), ratio
    assert np.all(ratio["cramer-rao"] > 2.5), ratio          # plain bounds: too small
    assert ratio["morelli-klein"][1] > 2.5, ratio            # biases: residual colour alone fails


@pytest.mark.slow
def test_monte_carlo_with_independent_attitude_noise():
    """The same check on synthetic data whose attitudes are independent of the gyros."""
    est, se = [], []
    for k in range(100):
        m, _ = synthetic_record(nonlinear=False, duration_s=12.0, gyro_noise_dps=0.35,
                                attitude_noise_deg=0.05, seed=11, noise_seed=500 + k)
        res = estimate_compatibility(m)
        est.append(res.params.to_numpy())
        se.append(res.std_errors_by_method["colored"].to_numpy())
    ratio = np.array(est).std(axis=0, ddof=1) / np.array(se).mean(axis=0)
    assert np.all(np.abs(ratio - 1) < 0.25), ratio


# -- --compat files that are not corrections ------------------------------------------------

BAD_COMPAT_FILES = {
    "list": (b'[{"lambda_q": 0.1}]', None, "JSON object"),
    "number": (b"0.1", None, "JSON object"),
    "not utf-8": (b'{"lambda_q": 0.1, "b_q": "\xff\xfe"}', None, "UTF-8"),
    "unknown key": (b'{"lambda_q": 0.1, "m_w": -1.8}', "m_w", "not a gyro correction"),
    "text value": (b'{"lambda_q": "0.1"}', "lambda_q", "not a finite number"),
    "null value": (b'{"params": {"b_q": {"estimate": null, "std_error": 1}}}', "b_q",
                   "not a finite number"),
    "true value": (b'{"corrections": {"b_q": true}}', "b_q", "not a finite number"),
}


@pytest.mark.parametrize("case", sorted(BAD_COMPAT_FILES))
def test_bad_compat_file_is_named_with_its_key(tmp_path, case):
    content, key, words = BAD_COMPAT_FILES[case]
    m, _ = synthetic_record(nonlinear=False)
    p = tmp_path / "bad.json"
    p.write_bytes(content)
    with pytest.raises(ManeuverError, match=words) as e:
        apply_compatibility(m, p)
    assert e.value.file == str(p) and e.value.column == key


@pytest.fixture(scope="module")
def pitch_csv(tmp_path_factory):
    path = tmp_path_factory.mktemp("pitch") / "pitch.csv"
    sid.io.write_maneuver(sid.rig.simulate_maneuver("pitch", "3-2-1-1", seed=0), path)
    return path


@pytest.mark.parametrize("case", sorted(BAD_COMPAT_FILES))
def test_estimate_with_a_bad_compat_file_is_status_2_and_one_line(tmp_path, capsys, pitch_csv,
                                                                  case):
    from sidlib.cli import main

    p = tmp_path / "bad.json"
    p.write_bytes(BAD_COMPAT_FILES[case][0])
    assert main(["estimate", str(pitch_csv), "--model", "pitch", "--method", "fdee",
                 "--compat", str(p)]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "Traceback" not in err
    assert str(p) in err and BAD_COMPAT_FILES[case][2] in err
