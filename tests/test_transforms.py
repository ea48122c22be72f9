"""Specification of sidlib.transforms: finite Fourier transforms, sine series, smoothing."""

import warnings

import numpy as np
import pytest
from numpy.testing import assert_allclose

from sidlib.exceptions import InputError, ManeuverError
from sidlib.transforms import (MAX_BAND_FREQUENCIES, MIN_BAND_FREQUENCIES, FourierTransform,
                               default_band, derivative, fourier_sine_coefficients,
                               fourier_transform, frequency_grid, smooth)

DT = 0.01
T_END = 20.0
T = np.arange(0.0, T_END + DT / 2, DT)          # 2001 samples, span 20 s
BAND = (0.1, 3.0)


def _direct(x, t, f_hz):
    """dt times the plain sum over samples, phase referred to t[0]."""
    E = np.exp(-2j * np.pi * np.outer(f_hz, t - t[0]))
    return (t[1] - t[0]) * (np.asarray(x) @ E.T)


# -- frequency grid and band ---------------------------------------------------

def test_band_grid_is_uniform_from_f0_to_f1_at_df():
    f = frequency_grid(BAND, 0.02)
    assert f.size == 146
    assert_allclose(f[[0, -1]], BAND, atol=1e-12)
    assert_allclose(np.diff(f), 0.02, rtol=1e-9)


def test_default_band_is_two_over_T_rounded_up_to_the_grid():
    assert default_band(20.0) == (0.1, 3.0)
    assert default_band(15.0) == (0.14, 3.0)       # 2/15 = 0.1333 -> 0.14
    assert default_band(12.0, 2.5) == (0.18, 2.5)   # 0.1667 -> 0.18
    with pytest.raises(ManeuverError, match="too short"):
        default_band(0.5)                           # 2/T = 4 Hz > 3 Hz


@pytest.mark.parametrize("kwargs, match", [
    (dict(band_hz=(3.0, 1.0)), "band_hz"),
    (dict(band_hz=(-0.1, 1.0)), "band_hz"),
    (dict(band_hz=(0.1, 80.0)), "Nyquist"),
    (dict(band_hz=(0.1, 1.0), df_hz=0.0), "df_hz"),
    (dict(band_hz="wide"), "band_hz"),
])
def test_bad_band_or_resolution_is_rejected_naming_the_value(kwargs, match):
    with pytest.raises(ValueError, match=match):
        fourier_transform(np.ones(T.size), T, **kwargs)


def test_bad_records_are_rejected():
    with pytest.raises(ManeuverError, match="at least 8"):
        fourier_transform(np.ones(5), T[:5], f_hz=[1.0])
    t_bad = T.copy()
    t_bad[100] += 0.004
    with pytest.raises(ManeuverError, match="uniformly"):
        fourier_transform(np.ones(T.size), t_bad, band_hz=BAND)
    with pytest.raises(ValueError, match="samples"):
        fourier_transform(np.ones(T.size - 1), T, band_hz=BAND)
    with pytest.raises(ValueError, match="n = 2001"):
        FourierTransform(T.size, DT, band_hz=BAND)(np.ones(100))


# -- the transform ----------------------------------------------------------------

def test_chirp_z_sum_equals_the_direct_dft_sum():
    rng = np.random.default_rng(0)
    x = rng.standard_normal((3, T.size))
    f, X = fourier_transform(x, T, band_hz=BAND, end_correction="none")
    assert_allclose(X, _direct(x, T, f), rtol=1e-10, atol=1e-10 * np.abs(X).max())


def test_long_record_with_many_frequencies_sums_without_the_full_matrix():
    # 40 001 samples x 150 frequencies is beyond the largest DFT matrix formed:
    # the factored phase must give the same sum (checked at a few frequencies)
    rng = np.random.default_rng(3)
    n, dt = 40001, 0.005
    x = rng.standard_normal(n)
    ft = FourierTransform(n, dt, band_hz=(0.02, 3.0), df_hz=0.02, end_correction="none")
    assert ft.f_hz.size * n > 4_000_000
    X = ft(x)
    pick = [0, 37, ft.f_hz.size - 1]
    ref = np.exp(-2j * np.pi * np.outer(ft.f_hz[pick], np.arange(n) * dt)) @ x * dt
    assert_allclose(X[pick], ref, rtol=1e-10, atol=1e-10 * np.abs(ref).max())



def test_time_axis_can_be_any_axis_and_the_class_matches_the_function():
    rng = np.random.default_rng(1)
    x = rng.standard_normal((T.size, 2))
    f, X0 = fourier_transform(x, T, band_hz=BAND, axis=0)
    ft = FourierTransform(T.size, DT, band_hz=BAND)
    assert_allclose(ft.f_hz, f)
    assert_allclose(ft.omega_rad_s, 2 * np.pi * f)
    assert_allclose(X0, ft(x.T).T, rtol=1e-12)
    assert X0.shape == (f.size, 2)


def test_uniform_grid_chirp_z_and_arbitrary_frequencies_agree():
    rng = np.random.default_rng(2)
    x = np.cumsum(rng.standard_normal(T.size)) * DT
    f, X = fourier_transform(x, T, band_hz=BAND)
    f_odd = np.concatenate([f[::7], [0.0, 1.2345]])            # not a uniform grid
    _, Xd = fourier_transform(x, T, f_hz=f_odd)
    assert_allclose(Xd[:-2], X[::7], rtol=1e-10, atol=1e-12)


@pytest.mark.parametrize("degree", [0, 1, 2, 3])
def test_cubic_end_correction_integrates_cubics_exactly(degree):
    # x(t) = (t/T)^k has a closed-form finite transform; the cubic rule is exact.
    f = np.array([0.0, 0.1, 0.73, 2.0, 3.0, 17.0])
    w = 2 * np.pi * f
    x = (T / T_END) ** degree
    _, X = fourier_transform(x, T, f_hz=f)
    exact = [_poly_exp_integral(degree, wk) for wk in w]
    assert_allclose(X, exact, rtol=1e-10, atol=1e-11)


def _poly_exp_integral(k, w):
    """Closed form of the integral of (t/T)^k e^{-jwt} over [0, T]."""
    if w == 0:
        return T_END / (k + 1)
    # repeated integration by parts: I_k = [-(t/T)^k e^{-jwt}/(jw)] + k/(jwT) I_{k-1}
    I = (1 - np.exp(-1j * w * T_END)) / (1j * w)
    for m in range(1, k + 1):
        I = -np.exp(-1j * w * T_END) / (1j * w) + m / (1j * w * T_END) * I
    return I


def test_end_correction_makes_the_exponential_transform_accurate():
    # x = e^{-a t} does not end at zero... and does not start at zero.
    a = 1.0
    x = np.exp(-a * T)
    f = frequency_grid(BAND, 0.02)
    s = a + 2j * np.pi * f
    exact = (1 - np.exp(-s * T_END)) / s
    err = {}
    for rule in ("none", "trapezoid", "cubic"):
        _, X = fourier_transform(x, T, band_hz=BAND, end_correction=rule)
        err[rule] = np.max(np.abs(X - exact) / np.abs(exact))
    assert err["none"] > 0.05            # the plain DFT approximation: O(dt) end error
    assert 1e-4 < err["trapezoid"] < 5e-3
    assert err["cubic"] < 1e-9           # O(dt^4)


def test_rectangular_pulse_matches_its_analytic_transform_to_order_dt():
    # a unit pulse on 0..1 s: it starts at 1 (an end point) and jumps at 1 s.
    # Every rule is O(dt) at the interior jump; the end correction cannot help
    # there, but it removes the O(dt) error of the start.
    x = (T <= 1.0 + 1e-9).astype(float)
    f = frequency_grid(BAND, 0.02)
    w = 2 * np.pi * f
    exact = (1 - np.exp(-1j * w * 1.0)) / (1j * w)
    err = {}
    for rule in ("none", "trapezoid", "cubic"):
        _, X = fourier_transform(x, T, band_hz=BAND, end_correction=rule)
        err[rule] = np.max(np.abs(X - exact))
    assert err["none"] > 0.9 * DT                 # dt/2 at the start + dt/2 at the jump
    assert err["trapezoid"] < 0.6 * DT            # only the jump is left
    assert err["cubic"] < 1.2 * DT


def test_transform_is_linear():
    rng = np.random.default_rng(3)
    x, y = rng.standard_normal((2, T.size))
    ft = FourierTransform(T.size, DT, band_hz=BAND)
    assert_allclose(ft(2.5 * x - 0.5 * y), 2.5 * ft(x) - 0.5 * ft(y), rtol=1e-12, atol=1e-12)


def test_derivative_rule_with_boundary_terms():
    # F[x'] = jw F[x] + x(T) e^{-jwT} - x(0)   (phase referred to t[0] = 0)
    x = np.sin(2 * np.pi * 0.7 * T) + 0.3 * T ** 2 / T_END + 0.2
    xdot = 2 * np.pi * 0.7 * np.cos(2 * np.pi * 0.7 * T) + 0.6 * T / T_END
    f, X = fourier_transform(x, T, band_hz=BAND)
    _, Xd = fourier_transform(xdot, T, band_hz=BAND)
    w = 2 * np.pi * f
    rhs = 1j * w * X + x[-1] * np.exp(-1j * w * T_END) - x[0]
    assert_allclose(Xd, rhs, rtol=1e-7, atol=1e-7)   # O(dt^4) quadrature error


def test_phase_is_referred_to_the_first_sample():
    x = np.exp(-T)
    f, X = fourier_transform(x, T, band_hz=BAND)
    _, X_shift = fourier_transform(x, T + 100.0, band_hz=BAND)
    assert_allclose(X_shift, X, rtol=1e-12)


# -- Fourier sine series (Fig. 6) --------------------------------------------------------

def test_sine_series_of_a_sine_series_returns_its_coefficients():
    M = T.size - 1
    j = np.arange(M + 1)
    x = 0.7 + 0.1 * j / M + 2.0 * np.sin(np.pi * 5 * j / M) - 0.5 * np.sin(np.pi * 40 * j / M)
    f, b = fourier_sine_coefficients(x, T)
    assert_allclose(f[[4, 39]], [5 / (2 * T_END), 40 / (2 * T_END)])
    expect = np.zeros(M - 1)
    expect[[4, 39]] = [2.0, -0.5]
    assert_allclose(b, expect, atol=1e-12)
    f3, b3 = fourier_sine_coefficients(x, T, n_max=10)
    assert b3.shape == (10,) and f3.shape == (10,)


def test_sine_coefficients_show_rigid_body_band_noise_floor_and_vibration():
    # Fig. 6: content below 3 Hz, a flat floor, a bump near 8 Hz
    rng = np.random.default_rng(4)
    sigma = np.deg2rad(0.05)
    x = (np.deg2rad(3) * np.sin(2 * np.pi * 0.6 * T) * np.exp(-0.1 * T)
         + np.deg2rad(0.1) * np.sin(2 * np.pi * 8.0 * T)
         + sigma * rng.standard_normal(T.size))
    f, b = fourier_sine_coefficients(x, T)
    M = T.size - 1
    floor = np.sqrt(np.mean(b[(f > 20)] ** 2))
    assert_allclose(floor, sigma * np.sqrt(2 / M), rtol=0.1)       # E b^2 = 2 sigma^2 / M
    assert np.max(np.abs(b[f < 3])) > 100 * floor
    near8 = np.abs(b[(f > 7.5) & (f < 8.5)]).max()
    assert near8 > 10 * floor
    assert np.abs(b[(f > 4) & (f < 7)]).max() < 5 * floor


# -- optimal Fourier smoothing ----------------------------------------------------------------

def _known_signal(t):
    return (np.sin(2 * np.pi * 0.5 * t) + 0.5 * np.sin(2 * np.pi * 1.3 * t + 1.0)
            + 0.3 * np.exp(-((t - 8.0) / 1.5) ** 2) + 0.05 * t)


@pytest.mark.parametrize("seed", [0, 1, 2, 3])
def test_smoothing_removes_most_of_the_noise_and_estimates_its_level(seed):
    rng = np.random.default_rng(seed)
    sigma = 0.05
    s = _known_signal(T)
    res = smooth(s + sigma * rng.standard_normal(T.size), DT)
    err = res.x - s
    assert np.std(err) < 0.35 * sigma                      # raw error is sigma
    assert abs(res.noise_std / sigma - 1) < 0.10           # noise level within 10 %
    assert np.asarray(res).shape == T.shape
    assert 0.5 < res.cutoff_hz < 10


def test_noise_estimate_is_unbiased_over_repeats():
    sigma = 0.02
    s = _known_signal(T)
    est = [smooth(s + sigma * np.random.default_rng(10 + k).standard_normal(T.size),
                  DT).noise_std for k in range(20)]
    assert abs(np.mean(est) / sigma - 1) < 0.05


def test_smoothing_several_records_at_once_and_along_an_axis():
    rng = np.random.default_rng(5)
    s = _known_signal(T)
    x = np.stack([s, 2 * s]) + np.array([[0.01], [0.05]]) * rng.standard_normal((2, T.size))
    res = smooth(x.T, DT, axis=0)
    assert res.x.shape == (T.size, 2)
    assert_allclose(res.noise_std, [0.01, 0.05], rtol=0.12)
    single = smooth(x[1], DT)
    assert_allclose(res.x[:, 1], single.x, rtol=1e-12)


def test_f_max_limits_the_smoother_to_the_rigid_body_band():
    rng = np.random.default_rng(6)
    s = _known_signal(T)
    vib = 0.2 * np.sin(2 * np.pi * 8.0 * T)
    res = smooth(s + vib + 0.01 * rng.standard_normal(T.size), DT, f_max_hz=3.0)
    assert res.cutoff_hz <= 3.0
    assert np.std((res.x - s)[200:-200]) < 0.02          # the 8 Hz vibration is gone
    assert np.all(res.weights[res.f_hz > 3.0] == 0)


def test_smoothed_derivative_beats_finite_differences():
    rng = np.random.default_rng(7)
    s = _known_signal(T)
    sdot = np.gradient(s, DT, edge_order=2)
    x = s + 0.01 * rng.standard_normal(T.size)
    raw = derivative(x, DT, smooth=False)
    smo = derivative(x, DT)
    inner = slice(50, -50)
    assert np.std((raw - sdot)[inner]) > 0.5            # 0.01 * sqrt(2)/(2 dt) ~ 0.7
    assert np.std((smo - sdot)[inner]) < 0.05


def test_smoothing_rejects_bad_input():
    with pytest.raises(ManeuverError, match="32"):
        smooth(np.ones(10), DT)
    with pytest.raises(ValueError, match="dt"):
        smooth(np.ones(100), -0.01)
    x = np.ones(100)
    x[3] = np.nan
    with pytest.raises(ValueError, match="NaN"):
        smooth(x, DT)


# -- Fig. 6 plot ----------------------------------------------------------------------------------

def test_plot_fourier_coefficients_draws_the_coefficients():
    import matplotlib.pyplot as plt
    from sidlib.plotting.transforms import plot_fourier_coefficients

    rng = np.random.default_rng(8)
    x = np.deg2rad(2) * np.sin(2 * np.pi * 0.6 * T) + 1e-3 * rng.standard_normal(T.size)
    fig = plot_fourier_coefficients(x, T, f_max_hz=12.0)
    ax = fig.axes[0]
    assert "Hz" in ax.get_xlabel() and "deg" in ax.get_ylabel()
    assert ax.get_xlim()[1] <= 12.5
    fig2, ax2 = plt.subplots()
    assert plot_fourier_coefficients(x, T, ax=ax2) is fig2
    with pytest.raises(TypeError, match="unexpected"):
        plot_fourier_coefficients(x, T, colour="red")


def test_plot_fourier_coefficients_marks_a_structural_mode():
    from sidlib.plotting.transforms import plot_fourier_coefficients

    x = np.deg2rad(2) * np.sin(2 * np.pi * 0.6 * T)
    ax = plot_fourier_coefficients(x, T, f_max_hz=12.0, band_hz=(None, 3.0), mark_hz=[8.0]).axes[0]
    marks = sorted(line.get_xdata()[0] for line in ax.lines[1:])
    assert marks == [3.0, 8.0]
    assert [line.get_linestyle() for line in ax.lines[1:]] == ["--", "-."]


# -- what a band grid must hold (the record decides) ------------------------------

N12, DT12 = 600, 0.02                               # a 12 s record: 1/T = 0.0833 Hz


@pytest.mark.parametrize("df", [0.0, -0.02, np.nan, np.inf, "fine"])
def test_df_must_be_a_positive_finite_number(df):
    with pytest.raises(InputError, match="df_hz must be"):
        FourierTransform(N12, DT12, band_hz=(0.18, 3.0), df_hz=df)


def test_a_grid_with_fewer_than_the_minimum_frequencies_is_refused_with_the_df_that_works():
    with pytest.raises(InputError, match=f"leaves 3 frequencies.*at least "
                                         f"{MIN_BAND_FREQUENCIES}") as info:
        FourierTransform(N12, DT12, band_hz=(1.0, 3.0), df_hz=1.0)
    largest = float(str(info.value).split("df_hz <= ")[1].split()[0])
    ft = FourierTransform(N12, DT12, band_hz=(1.0, 3.0), df_hz=largest)
    assert ft.f_hz.size == MIN_BAND_FREQUENCIES


def test_a_large_grid_finer_than_a_tenth_of_the_resolution_is_refused_before_it_is_built():
    # 28 000 frequencies would need a 25 GB noise kernel downstream
    with pytest.raises(InputError, match=r"finer than a tenth.*1/T = 0\.0833 Hz") as info:
        FourierTransform(N12, DT12, band_hz=(0.17, 3.0), df_hz=1e-4)
    assert "df_hz >= 0.00833 Hz" in str(info.value)
    FourierTransform(N12, DT12, band_hz=(0.17, 3.0), df_hz=1 / 120)   # the floor itself


def test_a_small_oversampled_grid_is_allowed():
    # a 2 s record at the default 0.02 Hz: 25 frequencies a resolution, but only 141
    ft = FourierTransform(200, 0.01, band_hz=(1.0, 3.8))
    assert ft.f_hz.size == 141


def test_a_grid_of_more_than_the_maximum_frequencies_is_refused():
    with pytest.raises(InputError, match=f"more than {MAX_BAND_FREQUENCIES}"):
        frequency_grid((0.0, 100.0), 0.005)


def test_default_band_blames_a_coarse_df_not_the_record():
    with pytest.raises(InputError, match="df_hz = 5 Hz is too coarse"):
        default_band(12.0, df_hz=5.0)


def test_default_band_warns_when_df_drops_more_than_1_over_T_at_the_low_edge():
    with pytest.warns(UserWarning, match=r"2/T = 0\.167 Hz rounded up .* is 0\.3 Hz"):
        assert default_band(12.0, df_hz=0.3) == (0.3, 3.0)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        assert default_band(12.0, df_hz=0.02) == (0.18, 3.0)      # the paper's rounding
        assert default_band(120.0, df_hz=0.02) == (0.02, 3.0)     # df above 1/T, edge kept


def test_an_upper_edge_off_the_grid_by_more_than_1_over_T_warns():
    with pytest.warns(UserWarning, match=r"upper edge 3 Hz falls to 2\.9 Hz"):
        FourierTransform(N12, DT12, band_hz=(0.2, 3.0), df_hz=0.3)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        FourierTransform(N12, DT12, band_hz=(0.2, 2.99), df_hz=0.02)   # 0.01 Hz below
