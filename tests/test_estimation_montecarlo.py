"""Monte Carlo checks of the standard errors (slow: run in CI, ~1-2 min in all).

* fdoe, white measurement noise, 200 records: the scatter of every estimate
  matches its mean Cramér–Rao standard error within 20 % and the mean lies
  within 0.2 standard errors of the truth.
* fdoe, white noise, records of 10 s and of 30 s (the 0.02 Hz grid 5 and
  1.7 times finer than 1/T), 400 records: the exact bounds (noise kernel
  of the grid, :func:`sidlib.estimation.common.noise_kernel`) within
  [0.9, 1.1] of the scatter.
* fdoe with first-order gusts, pitch, yaw and roll models, 60 records: the
  corrected bounds (block jackknife over frequency blocks) within [0.75, 1.4]
  of the scatter where the plain ones are off by more than 1.6 somewhere.
* tdoe with the same gusts on the rig models (roll's at the rig's own
  turbulence level), 60 records: the plain bounds below half the scatter
  everywhere; the corrected ones within [0.75, 1.33]: the process-noise
  model of the residuals (REML) on every model, the default autoregression
  on pitch and yaw (on roll it is 0.5-0.7); never optimistic for roll under
  the pitch test's gust, where its estimates are too nonlinear in the gust
  for any linearised bound.
* tdoe with tunnel turbulence (coloured residuals), 200 records: the
  coloured-residual correction brings the bounds within 30 % of the scatter,
  where the conventional bounds are far too small.

The records are generated directly from the pitch model (Eq. 2) and the
paper's servo, integrated on a grid ten times finer than the data and
sampled, with noise added in one vectorised step; no rig files are involved.
"""

import warnings

import numpy as np
import pytest

import sidlib as sid
from sidlib.estimation import FrequencyData
from sidlib.exceptions import EstimationError

# the gust records (shared with tests/test_filter_error.py and benchmarks/fem_gust_montecarlo.py)
from gust_cases import GUST_ENTRY as _GUST_ENTRY  # noqa: F401
from gust_cases import gust_case as _gust_case
from gust_cases import turbulent_records as _turbulent_records

N_RUNS = 200
DT = 0.01


def _pitch_record(oversample=10):
    m = sid.models.pitch_model(30.0)
    tf = np.arange(0, 12, DT / oversample)
    cmd = np.deg2rad(sid.inputs.multistep("3-2-1-1", tf, pulse_width_s=0.3, amplitude=1.5))
    eta_f = sid.actuator.PAPER_SERVO.simulate(tf, cmd)
    y_f = m.simulate(tf, eta_f[None])
    return m, tf[::oversample], eta_f[::oversample], y_f[:, ::oversample]


@pytest.mark.slow
def test_fdoe_standard_errors_match_monte_carlo_scatter():
    m, t, eta, y = _pitch_record()
    sig = np.deg2rad([0.2, 1.0])                       # theta [deg], q [deg/s] rms
    ft = sid.transforms.FourierTransform(t.size, DT, band_hz=sid.transforms.default_band(12.0))
    U = ft(eta[None])
    rng = np.random.default_rng(2024)
    Z = ft(y[None] + rng.normal(size=(N_RUNS, 2, t.size)) * sig[None, :, None])
    est, se = [], []
    for i in range(N_RUNS):
        r = sid.estimation.fdoe(model=m, data=FrequencyData(ft.f_hz, U, Z[i], 12.0, 0.02),
                                time_response=False)
        assert r.converged
        est.append(r.params.to_numpy())
        se.append(r.std_errors.to_numpy())
    est, se = np.array(est), np.array(se)
    truth = m.nominal[m.free_names].to_numpy()
    ratio = est.std(axis=0, ddof=1) / se.mean(axis=0)
    bias = (est.mean(axis=0) - truth) / se.mean(axis=0)
    assert np.all(np.abs(ratio - 1) < 0.2), dict(zip(m.free_names, ratio.round(3)))
    assert np.all(np.abs(bias) < 0.2), dict(zip(m.free_names, bias.round(3)))


def _tdoe_monte_carlo(m, t, u, Z, colored=True):
    """tdoe on every record of Z (n, n_out, N): estimates, s.e., corrected, refusals."""
    out, refused = [], 0
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        for i in range(Z.shape[0]):
            try:
                r = sid.estimation.tdoe(t, u[None], Z[i], m, warn=False, colored=colored)
            except EstimationError as e:
                assert "method='fem'" in str(e)        # refused as unstable
                refused += 1
                continue
            out.append((r.params.to_numpy(), r.std_errors.to_numpy(),
                        r.std_errors_corrected.to_numpy()))
    return [np.array(x) for x in zip(*out)] + [refused]


@pytest.mark.slow
def test_tdoe_colored_residual_correction_with_turbulence():
    m = sid.models.pitch_model(30.0)
    t = np.arange(0, 12, DT)
    cmd = np.deg2rad(sid.inputs.multistep("3-2-1-1", t, pulse_width_s=0.3, amplitude=1.5))
    eta = sid.actuator.PAPER_SERVO.simulate(t, cmd)
    Z = _turbulent_records(m, t, eta, np.random.default_rng(7), N_RUNS)
    # the autoregressive correction (the default, the process-noise one, is tested on the
    # same model under gusts below, where it costs ~0.1 s a fit)
    est, se, sec, refused = _tdoe_monte_carlo(m, t, eta, Z, "autoregressive")
    assert refused == 0
    scatter = est.std(axis=0, ddof=1)
    plain, corrected = se.mean(axis=0) / scatter, sec.mean(axis=0) / scatter
    assert np.all(np.abs(corrected - 1) < 0.3), dict(zip(m.free_names, corrected.round(3)))
    assert np.all(np.abs(plain - 1) > 0.3), dict(zip(m.free_names, plain.round(3)))


def _multistep_record(m, T_s, pulse_width_s, amplitude_deg, oversample=10):
    """Clean response of ``m`` to a 3-2-1-1 through the paper's servo, T_s long."""
    tf = np.arange(0, T_s, DT / oversample)
    cmd = np.deg2rad(sid.inputs.multistep("3-2-1-1", tf, pulse_width_s=pulse_width_s,
                                          amplitude=amplitude_deg))
    u_f = sid.actuator.PAPER_SERVO.simulate(tf, cmd)
    y_f = m.simulate(tf, u_f[None])
    return tf[::oversample], u_f[::oversample], y_f[:, ::oversample]


def _fdoe_monte_carlo(m, t, u, Z_time):
    """fdoe on every record of Z_time (n, 2, N), one transform; estimates, s.e., corrected."""
    T = t.size * DT
    ft = sid.transforms.FourierTransform(t.size, DT, band_hz=sid.transforms.default_band(T))
    U, Z = ft(u[None]), ft(Z_time)
    truth = m.nominal
    out = []
    for i in range(Z.shape[0]):
        # started at the truth: the minimum is the one fdee's start reaches (tested
        # above), and skipping fdee halves the run time
        r = sid.estimation.fdoe(model=m, start=truth, time_response=False,
                                data=FrequencyData(ft.f_hz, U, Z[i], T, 0.02, transform=ft))
        assert r.converged
        out.append((r.params.to_numpy(), r.std_errors.to_numpy(),
                    r.std_errors_corrected.to_numpy()))
    return [np.array(x) for x in zip(*out)]


@pytest.mark.slow
@pytest.mark.parametrize("T_s", [10.0, 30.0])
def test_fdoe_white_noise_bounds_exact_for_any_record_length(T_s):
    """Exact white-noise bounds within [0.9, 1.1] of the scatter, 400 seeds.

    With 2400 seeds the scatter / mean s.e. is 0.99-1.02 at 10 s and
    0.99-1.01 at 30 s (see the fdoe module docstring); the tau_eta excess
    of 1.04-1.16 seen before with 150 seeds was sampling scatter.
    """
    m = sid.models.pitch_model(30.0)
    t, eta, y = _multistep_record(m, T_s, 0.3, 1.5)
    sig = np.deg2rad([0.2, 1.0])
    rng = np.random.default_rng(int(T_s))
    Zt = y[None] + rng.normal(size=(400, 2, t.size)) * sig[None, :, None]
    est, se, _ = _fdoe_monte_carlo(m, t, eta, Zt)
    scatter = est.std(axis=0, ddof=1)
    ratio = scatter / se.mean(axis=0)
    bias = (est.mean(axis=0) - m.nominal[m.free_names].to_numpy()) / scatter
    names = m.free_names
    # 400 seeds: a scatter is uncertain by 1/sqrt(2·399) = 3.5 % (1 sigma), so
    # [0.9, 1.1] is 2.8 sigma; the grid-blind bounds this replaced were 0.65-0.70
    assert np.all((ratio > 0.9) & (ratio < 1.1)), dict(zip(names, ratio.round(3)))
    assert np.all(np.abs(bias) < 0.2), dict(zip(names, bias.round(3)))


@pytest.mark.slow
@pytest.mark.parametrize("case", ["pitch", "yaw", "roll"])
def test_fdoe_corrected_bounds_with_turbulence(case):
    """Corrected fdoe bounds under first-order gusts (0.5 s), 60 seeds.

    With 100 seeds (two independent sets) the corrected s.e. / scatter is
    0.93-1.19 (pitch), 0.88-1.25 (yaw) and 0.91-1.08 (roll), against
    0.29-2.2 for the plain bounds and 0.64-1.05 for the smoothed
    cross-spectrum sandwich the block jackknife replaced (see the
    output_error module docstring).  These 60 seeds give 0.81-1.32.
    """
    m, t, eta, Z = _gust_case(case, 60, 11)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        est, se, sec = _fdoe_monte_carlo(m, t, eta, Z)
    scatter = est.std(axis=0, ddof=1)
    plain, corrected = se.mean(axis=0) / scatter, sec.mean(axis=0) / scatter
    bias = (est.mean(axis=0) - m.nominal[m.free_names].to_numpy()) / scatter
    names = m.free_names
    # 60 seeds: a scatter is uncertain by 1/sqrt(2·59) = 9 % (1 sigma); the
    # cross-spectrum sandwich this replaced reached 0.6-0.65 for yaw's n_r
    assert np.all((corrected > 0.75) & (corrected < 1.4)), dict(zip(names, corrected.round(3)))
    assert np.any(np.abs(np.log(plain)) > np.log(1.6)), dict(zip(names, plain.round(3)))
    # the estimator's own bias under gusts (yaw n_r: 0.18 of the scatter at 100 seeds,
    # 0.46 at these 60), not a property of the bounds
    assert np.all(np.abs(bias) < 0.5), dict(zip(names, bias.round(3)))


#: the gust of each case's test (m/s pitch and yaw, rad/s roll): roll's 0.1 rad/s
#: drifts the roll angle by 17 deg over a record (median; the virtual rig's 1 %
#: turbulence, 20-30 deg), the pitch and yaw tests' 0.4 would drift it by 67 deg
TDOE_GUST = {"pitch": 0.4, "yaw": 0.4, "roll": 0.1}


@pytest.mark.slow
@pytest.mark.parametrize("case, colored", [("pitch", True), ("yaw", True), ("roll", True),
                                           ("pitch", "autoregressive"),
                                           ("yaw", "autoregressive")])
def test_tdoe_corrected_bounds_with_gusts_on_the_rig_models(case, colored):
    """tdoe under first-order gusts (0.5 s) on the rig models, 40 or 60 seeds.

    The default (the larger of the process-noise and the autoregressive
    bound) on every model (40 seeds: it costs ~0.1 s a fit), the
    autoregression alone on pitch and yaw (60).  Measured by
    ``benchmarks/tdoe_gust_bounds.py`` with 100 seeds (seed 11), mean
    corrected s.e. / scatter: the default pitch 0.95-1.09, yaw 0.98-1.17,
    roll 0.89-1.20 (1.14-1.28 with seed 12); the process-noise bound alone
    0.91-1.03, 0.94-1.11, 0.85-1.17; the autoregression 0.91-1.03,
    0.82-0.92 and 0.47-0.69 (roll: the fit absorbs the drift of the roll
    angle, which is why roll is tested with the default only),
    Morelli–Klein 0.81-0.98, 0.62-1.01 and 0.29-0.49, the plain bounds
    0.05-0.42.  These 40 seeds: the default pitch 0.96-1.19, yaw 0.96-1.15,
    roll 1.10-1.20, where the autoregression gives roll 0.59-0.93 (outside
    the band).
    """
    n = 40 if colored is True else 60
    m, t, eta, Z = _gust_case(case, n, 11, gust=TDOE_GUST[case])
    est, se, sec, refused = _tdoe_monte_carlo(m, t, eta, Z, colored)
    scatter = est.std(axis=0, ddof=1)
    plain, corrected = se.mean(axis=0) / scatter, sec.mean(axis=0) / scatter
    bias = (est.mean(axis=0) - m.nominal[m.free_names].to_numpy()) / scatter
    names = m.free_names
    assert refused == 0
    assert np.all(plain < 0.5), dict(zip(names, plain.round(3)))
    # 40 (60) seeds: a ratio is uncertain by ~11 (9) % (1 sigma); the autoregressive
    # correction gives roll 0.47-0.69 with 100 seeds, outside the band
    assert np.all((corrected > 0.75) & (corrected < 1.33)), dict(zip(names, corrected.round(3)))
    # the estimator's own bias under gusts (yaw n_r 0.25-0.30 of the scatter with
    # 100 seeds, 0.46 on these 60), not a property of the bounds
    assert np.all(np.abs(bias) < 0.6), dict(zip(names, bias.round(3)))


@pytest.mark.slow
def test_tdoe_roll_bounds_are_not_optimistic_when_the_angle_wanders():
    """Roll under the 0.4 rad/s gust: the angle wanders by tens of degrees.

    The estimates are heavy-tailed there (excess kurtosis up to 33) and no
    linearised bound measures their scatter; the default bound is
    pessimistic for l_p and l_xi (2.95-3.03 with 100 seeds, 3.5-3.7 on
    these 60; the process-noise one 2.8, the autoregressive one 2.0-2.2),
    never optimistic (Morelli–Klein's tau_xi: 0.57).  fem with the gust as a state is honest there
    (tests/test_filter_error.py).
    """
    m, t, eta, Z = _gust_case("roll", 60, 11, gust=0.4)
    # a gust can leave the roll model's near-zero eigenvalue slightly positive at
    # the solution, and tdoe refuses an unstable model (1 of these 60)
    est, se, sec, refused = _tdoe_monte_carlo(m, t, eta, Z)
    corrected = sec.mean(axis=0) / est.std(axis=0, ddof=1)
    assert refused <= 3
    assert np.all((corrected > 0.75) & (corrected < 4.0)), dict(zip(m.free_names,
                                                                  corrected.round(3)))
