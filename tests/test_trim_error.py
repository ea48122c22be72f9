"""The error of the subtracted trim mean is in tdoe's corrected bounds.

``sid.estimate`` removes the mean of the samples before the input (the trim)
from every signal.  That mean's noise is then a constant offset on the whole
record, which the fit takes partly for a parameter change.  When the inputs
separate the parameters poorly (two surfaces moved together) it is about half
the variance, and bounds without it were 0.61-0.74 of the scatter.
"""

import warnings

import numpy as np
import pytest
from scipy import signal

import sidlib as sid
from sidlib import mle
from short_period import SP_TOML, TRUTH

FS = 50.0
T = np.arange(0.0, 20.0, 1.0 / FS)

# the short period with a second surface (a flap) that moves with the elevator
TOML2 = (SP_TOML.replace('inputs = ["de"]', 'inputs = ["de", "df"]')
         .replace('B = [["Zde"], ["Mde"]]', 'B = [["Zde", "Zdf"], ["Mde", "Mdf"]]')
         .replace("Zde = 0.0\n", "Zde = 0.0\nZdf = 0.0\nMdf = -1.0\n"))
TRUTH2 = {**TRUTH, "Zdf": -0.3, "Mdf": -4.0}
CONTROLS = ["Mde", "Zde", "Zdf", "Mdf"]


def _inputs(rho=0.95):
    """A 3-2-1-1 elevator from 1 s and a flap correlated with it by ``rho``."""
    de = sid.inputs.multistep("3-2-1-1", T, pulse_width_s=0.5, amplitude=0.03, start_s=1.0)
    w = signal.lfilter(*signal.butter(2, 2.0 / (FS / 2)),
                       np.random.default_rng(123).normal(size=T.size))
    w = np.where((T >= 1.0) & (T <= 4.5), w, 0.0)
    w -= de * (w @ de) / (de @ de)
    b = np.sqrt(1 - rho ** 2) / rho * np.linalg.norm(de) / np.linalg.norm(w)
    return de, 0.5 * (de + b * w)


def _states(de, df):
    A = [[TRUTH2["Za"], 1.0], [TRUTH2["Ma"], TRUTH2["Mq"]]]
    B = [[TRUTH2["Zde"], TRUTH2["Zdf"]], [TRUTH2["Mde"], TRUTH2["Mdf"]]]
    return signal.lsim((A, B, np.eye(2), np.zeros((2, 2))), np.c_[de, df], T)[1]


def _record(seed, de, df, x):
    rng = np.random.default_rng(seed)
    cols = {"de": de, "df": df, "alpha": x[:, 0] + rng.normal(0, 5e-4, T.size),
            "q": x[:, 1] + rng.normal(0, 1e-3, T.size)}
    return sid.Maneuver.from_arrays(T, cols, inputs=["de", "df"], outputs=["alpha", "q"],
                                    units={"de": "rad", "df": "rad", "alpha": "rad",
                                           "q": "rad/s"})


def test_the_trim_term_of_white_noise_is_the_variance_of_the_trim_mean():
    # one output with a bias-like sensitivity: the parameter moves one for one with the offset
    rng = np.random.default_rng(0)
    N, L, sigma = 100000, 50, 0.3
    v = rng.normal(0.0, sigma, (1, N))
    dv = np.ones((1, N, 1))
    s = np.array([sigma ** 2])
    M_inv = np.array([[sigma ** 2 / N]])
    trim = np.zeros(N, bool)
    trim[:L] = True
    got = mle.trim_offset_covariance(v, dv, s, M_inv, trim)[0, 0]
    assert got == pytest.approx(sigma ** 2 / L, rel=0.1)     # its own scatter: 2.4 %


def test_the_trim_term_measures_the_colour_of_the_noise():
    # AR(1) residuals: the variance of an L-sample mean is far above sigma^2 / L
    rng = np.random.default_rng(1)
    N, L, phi = 40000, 40, 0.9
    e = rng.normal(0.0, 1.0, N)
    v = signal.lfilter([1.0], [1.0, -phi], e)[None]
    var = 1.0 / (1 - phi ** 2)
    k = np.arange(1, L)
    exact = var / L * (1 + 2 * np.sum((1 - k / L) * phi ** k))
    trim = np.zeros(N, bool)
    trim[:L] = True
    got = mle.trim_offset_covariance(v, np.ones((1, N, 1)), np.array([var]),
                                     np.array([[var / N]]), trim)[0, 0]
    assert exact > 5 * var / L
    assert got == pytest.approx(exact, rel=0.15)


def test_a_zero_mean_input_has_almost_no_trim_term():
    # a doublet's response integrates to nothing: a constant offset looks like no parameter
    de = sid.inputs.multistep("doublet", T, pulse_width_s=0.5, amplitude=0.03, start_s=1.0)
    m = _record(0, de, 0.0 * de, _states(de, 0.0 * de))
    model = sid.modelfile.model_from_toml(SP_TOML)
    cols = {k: m[k] for k in ("de", "alpha", "q")}
    m1 = sid.Maneuver.from_arrays(T, cols, inputs=["de"], outputs=["alpha", "q"],
                                  units={"de": "rad", "alpha": "rad", "q": "rad/s"})
    r = sid.estimate(m1, model, method="tdoe")
    plain = sid.estimate(m1, model, method="tdoe", detrend=False)
    assert r.info["trim_samples"] > 2
    assert "trim_samples" not in plain.info
    ratio = (r.std_errors_corrected / plain.std_errors_corrected)[list(TRUTH)]
    assert ratio.max() < 1.05


def test_tdoe_bounds_hold_the_trim_error_under_correlated_inputs():
    model = sid.modelfile.model_from_toml(TOML2)
    de, df = _inputs(0.95)
    x = _states(de, df)
    est, sec, se = [], [], []
    notes = 0
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        for seed in range(30):
            r = sid.estimate(_record(seed, de, df, x), model, method="tdoe")
            est.append(r.params[CONTROLS])
            sec.append(r.std_errors_corrected[CONTROLS])
            se.append(r.std_errors[CONTROLS])
            notes += "trim" in r.info
    scatter = np.std(np.array(est, float), axis=0, ddof=1)
    corrected = np.mean(np.array(sec, float), axis=0) / scatter
    plain = np.mean(np.array(se, float), axis=0) / scatter
    # without the trim term both bounds were 0.61-0.74 of the scatter
    assert plain.max() < 0.8
    assert np.all((corrected > 0.8) & (corrected < 1.3)), corrected
    assert notes >= 25                          # and the fit says where the error comes from


def test_the_trim_note_names_the_cure_and_the_cli_prints_it(tmp_path, capsys):
    de, df = _inputs(0.95)
    m = _record(3, de, df, _states(de, df))
    toml = tmp_path / "sp2.toml"
    toml.write_text(TOML2)
    csv = tmp_path / "rec.csv"
    sid.io.write_maneuver(m, csv)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        r = sid.estimate(m, sid.modelfile.model_from_toml(TOML2), method="tdoe")
        biased = sid.estimate(m, sid.modelfile.model_from_toml(TOML2), method="tdoe",
                              bias=["alpha", "q"])
    assert "bias=[...]" in r.info["trim"] and "samples before the input" in r.info["trim"]
    assert "coloured_residuals" not in r.info    # the residuals are white: only the trim
    assert "trim" not in biased.info              # the biases take the offset
    from sidlib import cli
    assert cli.main(["estimate", str(csv), "--model", str(toml), "--method", "tdoe"]) == 0
    out = capsys.readouterr().out
    assert "plus the error of the trim's mean" in out
    assert "note: the trim's mean" in out


def test_a_trim_mask_of_the_wrong_shape_is_refused():
    de, df = _inputs(0.95)
    m = _record(0, de, df, _states(de, df))
    model = sid.modelfile.model_from_toml(TOML2)
    t, U, Z = sid.estimation.prepare_maneuver(m, model)
    with pytest.raises(sid.exceptions.EstimationError, match="boolean mask of the 1000"):
        sid.estimation.tdoe(t, U, Z, model, trim=np.ones(10, bool))
