"""fem on a user's record: the generic short period (tests/short_period.py) under a gust.

The records are generic (inputs/outputs in the sidecar, no axis, no airspeed):
a 3-2-1-1 elevator from 1 s and its mirror at 10 s, white process noise on
``alpha'`` (a vertical gust, intensity ``f`` rad/√s) and white measurement
noise, 50 Hz, 20 s.  :func:`sidlib.estimate` subtracts each signal's mean over
the trim (the second before the input); under the gust that mean is off by
the gust's response and fem sees a constant offset on the whole record.
"""

import re
import warnings

import numpy as np
import pytest
from scipy.linalg import expm

import sidlib as sid
from sidlib import cli
from sidlib.exceptions import EstimationError, FitWarning
from sidlib.estimation import filter_error

from short_period import SP_TOML, TRUTH, mirrored_3211, state_matrices

DT = 0.02
UNITS = {"de": "rad", "alpha": "rad", "q": "rad/s"}


def gust_record(seed, f, *, truth=TRUTH, duration_s=20.0, amplitude=0.03, feedback=0.0,
                sub=10):
    """A generic record of the short period with a white gust ``f`` [rad/√s] on alpha'.

    The elevator is linearly interpolated between samples (fem's default hold),
    or held with an alpha feedback ``feedback`` [rad/rad] (which flies an
    unstable short period).  Measurement noise 5e-4 rad (alpha), 1e-3 rad/s (q).
    """
    rng = np.random.default_rng(seed)
    t = np.arange(0.0, duration_s, DT)
    cmd = mirrored_3211(t, duration_s, amplitude)
    A, B = state_matrices(truth)
    h = DT / sub
    E = expm(np.block([[A, B[:, None]], [np.zeros((1, 3))]]) * h)
    Phi, Gam = E[:2, :2], E[:2, 2]
    x = np.zeros(2)
    va, vq = rng.normal(0, 5e-4, t.size), rng.normal(0, 1e-3, t.size)
    # the gust's draws in one call: the same numbers, in the same order, as one per sub-step
    gust = (f * np.sqrt(h) * rng.normal(size=(t.size, sub))).tolist()
    alpha, q, de = np.zeros(t.size), np.zeros(t.size), np.zeros(t.size)
    for k in range(t.size):
        alpha[k], q[k] = x[0] + va[k], x[1] + vq[k]
        de[k] = cmd[k] + feedback * alpha[k]
        nxt = cmd[min(k + 1, t.size - 1)]
        for j in range(sub):
            u = de[k] if feedback else de[k] + (nxt - de[k]) * (j + 0.5) / sub
            x = Phi @ x + Gam * u
            x[0] += gust[k][j]
    return sid.Maneuver.from_arrays(t, {"de": de, "alpha": alpha, "q": q}, inputs=["de"],
                                    outputs=["alpha", "q"], units=UNITS, name=f"gust{seed}")


@pytest.fixture(scope="module")
def model():
    return sid.modelfile.model_from_toml(SP_TOML)


@pytest.fixture(scope="module")
def strong_gust():
    return gust_record(103, 0.06)


def _fit(record, model, **kw):
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        r = sid.estimate(record, model, method="fem", **kw)
    return r, [str(w.message) for w in caught if issubclass(w.category, FitWarning)]


# The records and fits that several tests read, made once per module (a record is
# ~0.4 s of simulation, a fit 0.3-1.3 s); the tests only read them.

@pytest.fixture(scope="module")
def calm():
    """White measurement noise only (no gust)."""
    return gust_record(3, 0.0)


@pytest.fixture(scope="module")
def calm_fit(calm, model):
    return _fit(calm, model)


@pytest.fixture(scope="module")
def gust():
    """A moderate gust (0.02 rad/√s)."""
    return gust_record(101, 0.02)


@pytest.fixture(scope="module")
def gust_fit(gust, model):
    return _fit(gust, model)


@pytest.fixture(scope="module")
def gust_bias_fit(gust, model):
    return _fit(gust, model, bias=["alpha", "q"])


@pytest.fixture(scope="module")
def gust_arrays_fem(gust, model):
    """``fem`` on :func:`gust`'s arrays (no trim mask): the result and the warnings it gave."""
    t, U, Z = gust.t, gust["de"][None], np.vstack([gust["alpha"], gust["q"]])
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        warnings.filterwarnings("error", category=DeprecationWarning, module="sidlib")
        r = sid.estimation.fem(t, U, Z, model)
    return r, caught


def test_fem_warns_when_the_subtracted_trim_leaves_an_offset_that_moves_the_estimates(
        strong_gust, model):
    r, msgs = _fit(strong_gust, model)
    note = [m for m in msgs if "constant offset" in m]
    assert len(note) == 1 and "--bias alpha q" in note[0] and "std_error" in note[0]
    assert r.info["trim"] in note[0] and r.info["trim_samples"] == 49
    assert r.info["trim_offset_test"] > 13.8              # chi-square(2) at 0.999


def test_the_offset_is_the_trims_and_output_biases_remove_it(strong_gust, model):
    # the same record without the detrend, or with estimated output biases: no offset
    # left, and the estimates agree with the truth within their bounds
    for kw in ({"detrend": False}, {"bias": ["alpha", "q"]}):
        r, msgs = _fit(strong_gust, model, **kw)
        assert not [m for m in msgs if "constant offset" in m], kw
        err = (r.params[list(TRUTH)] - np.array(list(TRUTH.values()))) / r.std_errors[list(TRUTH)]
        assert (err.abs() < 3.5).all(), (kw, err.round(2).to_dict())
    with_bias = r                                       # the fit with output biases
    trim_mean = [strong_gust["alpha"][:49].mean(), strong_gust["q"][:49].mean()]
    np.testing.assert_allclose(with_bias.params[["bias_alpha", "bias_q"]], -np.array(trim_mean),
                               atol=2e-3)


def test_a_record_without_process_noise_has_no_offset_warning(calm_fit):
    # white measurement noise only: the trim's mean (49 samples: the second before the input
    # starts at 1 s) is off by its noise, far too little
    # to move a parameter by a standard error
    r, msgs = calm_fit
    assert not [m for m in msgs if "constant offset" in m]
    assert "trim" not in r.info and r.info["trim_samples"] == 49


def test_the_offset_test_predicts_the_shift_of_a_bias_fit(gust_fit, gust_bias_fit):
    # the score test's Gauss-Newton step is the bias fit's change to first order (the
    # relaxation then moves the noise model too: measured -1.7 against -1.15)
    r, _ = gust_fit
    rb, _ = gust_bias_fit
    got = r.info["trim"]
    moved = ((rb.params[list(TRUTH)] - r.params[list(TRUTH)]) / r.std_errors[list(TRUTH)])
    worst = moved.abs().idxmax()
    assert f"{worst} by" in got
    predicted = float(got.split(f"{worst} by ")[1].split(" std_error")[0])
    assert 0.5 < predicted / moved[worst] < 2.0


def test_fem_without_a_trim_mask_does_no_offset_test(gust, gust_arrays_fem, model):
    t, U, Z = gust.t, gust["de"][None], np.vstack([gust["alpha"], gust["q"]])
    r, _ = gust_arrays_fem
    assert "trim_offset_test" not in r.info
    with pytest.raises(EstimationError, match="boolean mask"):
        sid.estimation.fem(t, U, Z, model, trim=np.ones(3, bool))


def test_the_command_line_prints_the_offset_note(strong_gust, model, tmp_path, capsys):
    sid.io.write_maneuver(strong_gust, tmp_path / "gust.csv")
    (tmp_path / "sp.toml").write_text(SP_TOML)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        rc = cli.main(["estimate", str(tmp_path / "gust.csv"), "--model",
                       str(tmp_path / "sp.toml"), "--method", "fem"])
    out = capsys.readouterr().out
    assert rc == 0
    assert "note: the outputs carry a constant offset" in out and "--bias alpha q" in out


def test_a_noise_covariance_lost_to_rounding_is_nan_not_an_error():
    # a far unstable member of the batch (e^{A dt} ~ 1e300) next to a normal one
    A = np.array([[[-1.0, 1.0], [-9.0, -2.5]], [[3.0e4, 1.0], [5.0e4, 2.0e4]]])
    G = np.array([[[0.02, 0.0], [0.0, 0.0]]] * 2)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        Q = filter_error._noise_covariances(A, G, 0.02)
    assert np.all(np.isfinite(Q[0])) and not np.any(np.isfinite(np.diagonal(Q[1])))


def test_fem_refuses_a_barely_excited_unstable_record_with_a_reason(model):
    # unstable short period (Ma = +5) flown with alpha feedback, 6 s of a 0.06 deg input:
    # fdoe's start is far off and the filter cannot be formed there (was a LinAlgError)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        rec = gust_record(7, 0.02, truth=dict(TRUTH, Ma=5.0), duration_s=6.0,
                          amplitude=0.001, feedback=0.8)
        with pytest.raises(EstimationError, match="fem: the Kalman filter (cannot be formed|broke"
                                                  " down)"):
            sid.estimate(rec, model, method="fem", hold="zoh")


def test_a_fit_that_finds_no_process_noise_says_it_is_output_error(calm, calm_fit, tmp_path,
                                                                  capsys):
    r, _ = calm_fit
    assert not any(k.startswith("f_") for k in r.params.index)
    assert "output-error fit" in r.info["no_process_noise"]
    assert "f_alpha" in r.info["no_process_noise"] and "f_q" in r.info["no_process_noise"]
    sid.io.write_maneuver(calm, tmp_path / "calm.csv")
    (tmp_path / "sp.toml").write_text(SP_TOML)
    assert cli.main(["estimate", str(tmp_path / "calm.csv"), "--model", str(tmp_path / "sp.toml"),
                     "--method", "fem"]) == 0
    assert "note: fem found no process noise" in capsys.readouterr().out


def test_a_gust_record_has_no_output_error_note(gust_bias_fit):
    r, _ = gust_bias_fit
    assert r.params["f_alpha"] > 0 and "no_process_noise" not in r.info


def test_the_measurement_noise_floor_warning_names_both_causes(gust_arrays_fem):
    # white sensors, R of alpha small against the gust's per-sample effect (2.5e-7 rad^2
    # against 8e-6): the relaxation floors it, which is not a filtered sensor
    _, caught = gust_arrays_fem
    assert [w for w in caught if issubclass(w.category, FitWarning)
            and re.search(r"\['alpha'\].*too small against the process noise", str(w.message))], \
        [str(w.message) for w in caught]


def test_with_output_biases_fems_bounds_hold_under_a_gust(model):
    # the advice of the offset warning, as a Monte Carlo (audit: 30 seeds, scatter/s.e.
    # 0.77-1.08, |bias| <= 0.44 scatter): here 8 seeds, the pooled errors in standard
    # errors of the five parameters (40 values, rms known to about +-25 %)
    z = []
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        for seed in range(200, 208):
            r = sid.estimate(gust_record(seed, 0.02), model, method="fem", bias=["alpha", "q"])
            z.append((r.params[list(TRUTH)] - np.array(list(TRUTH.values())))
                     / r.std_errors[list(TRUTH)])
    z = np.array(z)
    rms = float(np.sqrt(np.mean(z ** 2)))
    assert 0.6 < rms < 1.5, z.round(2)
    assert np.abs(z).max() < 4.0, z.round(2)


def test_hold_zoh_fits_a_held_input_from_the_command_line(model, tmp_path, capsys):
    # the unstable short period flown by an alpha feedback whose elevator is held between
    # samples: --hold zoh is the record's hold; tdoe has no such option
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        rec = gust_record(11, 0.02, truth=dict(TRUTH, Ma=5.0), feedback=0.8)
    sid.io.write_maneuver(rec, tmp_path / "held.csv")
    (tmp_path / "sp.toml").write_text(SP_TOML)
    args = ["estimate", str(tmp_path / "held.csv"), "--model", str(tmp_path / "sp.toml"),
            "--bias", "alpha", "q"]
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        assert cli.main(args + ["--method", "fem", "--hold", "zoh"]) == 0
    row = [ln.split() for ln in capsys.readouterr().out.splitlines() if ln.startswith("Ma ")][0]
    assert abs(float(row[1]) - 5.0) < 3 * float(row[2])
    assert cli.main(args + ["--method", "tdoe", "--hold", "zoh"]) == 2
    assert "--hold is an option of fem" in capsys.readouterr().err
