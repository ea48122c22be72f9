"""Specification of sidlib.inputs: multisteps, Eq. 5, energy spectra, sweeps, multisines."""

import numpy as np
import pytest
from numpy.testing import assert_allclose

from sidlib.exceptions import InputError, SidlibError
from sidlib.inputs import (
    MULTISTEP_SHAPES,
    effective_band_hz,
    energy_spectrum,
    frequency_sweep,
    multisine,
    multistep,
    multistep_duration_s,
    multistep_pattern,
    natural_frequency_hz,
    pulse_width_s,
    relative_peak_factor,
    schroeder_phases,
    signal_energy_spectrum,
    sweep_frequency_hz,
)

DT = 1e-3  # fine sampling step for numerical checks [s]


# --- multistep shapes --------------------------------------------------------

@pytest.mark.parametrize("name, pattern", [
    ("doublet", (1, -1)),
    ("3-2-1-1", (3, -2, 1, -1)),
    ("1-1-2-3", (1, -1, 2, -3)),
    ("1-1-2", (1, -1, 2)),
])
def test_named_shapes_are_alternating_sign_patterns(name, pattern):
    assert multistep_pattern(name) == pattern
    assert MULTISTEP_SHAPES[name] == pattern


@pytest.mark.parametrize("shape", ["doublet", "3-2-1-1", "1-1-2-3", "1-1-2", [2, -1, -1, 2]])
def test_pulse_areas_and_durations(shape):
    width, amp, start = 0.3, 2.5, 1.0
    t = np.arange(0.0, 5.0, DT)
    u = multistep(shape, t, pulse_width_s=width, amplitude=amp, start_s=start)
    pattern = multistep_pattern(shape)
    duration = multistep_duration_s(shape, width)
    assert_allclose(duration, sum(abs(n) for n in pattern) * width, rtol=1e-12)
    # zero outside [start, start + duration)
    assert np.all(u[t < start - DT / 2] == 0) and np.all(u[t >= start + duration - DT / 2] == 0)
    # each pulse has height +-amp and area sign * |n| * width * amp
    edges = start + np.concatenate(([0], np.cumsum(np.abs(pattern)))) * width
    for k, n in enumerate(pattern):
        inside = (t >= edges[k] - DT / 2) & (t < edges[k + 1] - DT / 2)
        assert_allclose(u[inside], np.sign(n) * amp, rtol=0, atol=0)
        assert_allclose(np.sum(u[inside]) * DT, np.sign(n) * abs(n) * width * amp, rtol=1e-9)
    assert_allclose(np.sum(u) * DT, sum(pattern) * width * amp, rtol=1e-9, atol=1e-12)


def test_multistep_edges_are_robust_to_rounding():
    # 100 Hz grid: 1.3 s = start + 1 pulse is the first sample of the second pulse
    t = np.arange(0, 300) * 0.01
    u = multistep("doublet", t, pulse_width_s=0.3, start_s=1.0)
    assert u[100] == 1.0 and u[129] == 1.0 and u[130] == -1.0 and u[159] == -1.0
    assert u[160] == 0.0 and u[99] == 0.0
    assert np.count_nonzero(u == 1.0) == 30 and np.count_nonzero(u == -1.0) == 30


def test_multistep_keeps_the_shape_of_t():
    t = np.linspace(0, 3, 301).reshape(7, 43)
    assert multistep("3-2-1-1", t, pulse_width_s=0.2).shape == (7, 43)


@pytest.mark.parametrize("bad", ["2-1-1", [], [1, 0, -1], [1.5, -1], "doublets", None])
def test_bad_shapes_raise_a_sidlib_error(bad):
    with pytest.raises(InputError):
        multistep_pattern(bad)


def test_bad_pulse_width_raises():
    with pytest.raises(SidlibError, match="pulse_width_s"):
        multistep("doublet", np.arange(3.0), pulse_width_s=0.0)


# --- Eq. 5 --------------------------------------------------------------------

def test_pulse_width_rule_eq5():
    assert_allclose(pulse_width_s(0.35 / 0.3), 0.3, rtol=1e-12)
    assert_allclose(pulse_width_s(1.17), 0.35 / 1.17, rtol=1e-12)
    assert_allclose(pulse_width_s([1.0, 2.0]), [0.35, 0.175], rtol=1e-12)
    assert_allclose(natural_frequency_hz(pulse_width_s(0.8)), 0.8, rtol=1e-12)
    with pytest.raises(InputError):
        pulse_width_s(-1.0)


# --- energy spectra -------------------------------------------------------------

def _doublet_closed_form(f, width, amp):
    x = np.pi * f * width
    with np.errstate(invalid="ignore", divide="ignore"):
        e = 4 * amp ** 2 * width ** 2 * np.sin(x) ** 4 / x ** 2
    return np.where(f == 0, 0.0, e)


def test_doublet_energy_spectrum_matches_its_closed_form():
    f = np.linspace(0.0, 10.0, 1001)
    for width, amp in [(0.3, 1.0), (0.15, 2.0), (1.0, 0.1)]:
        assert_allclose(energy_spectrum("doublet", f, pulse_width_s=width, amplitude=amp),
                        _doublet_closed_form(f, width, amp), rtol=1e-10, atol=1e-14)


@pytest.mark.parametrize("shape", ["doublet", "3-2-1-1", "1-1-2", [2, -1, -1, 3]])
def test_energy_spectrum_matches_fft_of_the_sampled_signal(shape):
    width, amp = 0.3, 1.5
    t = np.arange(0.0, 16.384, DT)
    u = multistep(shape, t, pulse_width_s=width, amplitude=amp, start_s=0.7)
    spectrum = DT * np.fft.rfft(u)                  # rectangle-rule Fourier integral
    f = np.fft.rfftfreq(u.size, DT)
    keep = f <= 5.0
    exact = energy_spectrum(shape, f[keep], pulse_width_s=width, amplitude=amp)
    # zero-order-hold sampling error is O(pi f DT) relative, < 2 % below 5 Hz
    assert_allclose(np.abs(spectrum[keep]) ** 2, exact, rtol=0, atol=0.02 * exact.max())
    # and Parseval: total energy = sum u^2 dt = amp^2 * duration
    assert_allclose(np.sum(u ** 2) * DT, amp ** 2 * multistep_duration_s(shape, width),
                    rtol=1e-9)
    f2, e2 = signal_energy_spectrum(u, t)
    sel = f2 <= 5.0
    assert_allclose(e2[sel], energy_spectrum(shape, f2[sel], pulse_width_s=width,
                                             amplitude=amp), rtol=0, atol=0.02 * exact.max())


def test_energy_spectrum_parseval_closed_form():
    # integral over all f of |U|^2 equals the time-domain energy amp^2 * duration
    width = 0.2
    f = np.linspace(-200.0, 200.0, 400001)
    e = energy_spectrum("3-2-1-1", np.abs(f), pulse_width_s=width)
    # the 1/f^2 tail beyond 200 Hz holds about 0.25 % of the energy
    assert_allclose(np.trapezoid(e, f), 7 * width, rtol=5e-3)


def test_time_reversed_sign_flipped_shapes_have_equal_spectra():
    f = np.linspace(0, 8, 400)
    assert_allclose(energy_spectrum("1-1-2-3", f, pulse_width_s=0.3),
                    energy_spectrum("3-2-1-1", f, pulse_width_s=0.3), rtol=1e-10, atol=1e-15)


@pytest.mark.parametrize("shape", ["doublet", "3-2-1-1", "1-1-2-3", "1-1-2", [4, -3, 2]])
def test_every_multistep_has_a_zero_at_one_over_dt(shape):
    for width in (0.15, 0.3):
        assert energy_spectrum(shape, [1 / width, 2 / width], pulse_width_s=width).max() < 1e-28


def test_3211_band_is_wider_than_the_doublets():
    width = 0.3
    d_lo, d_hi = effective_band_hz("doublet", pulse_width_s=width)
    s_lo, s_hi = effective_band_hz("3-2-1-1", pulse_width_s=width)
    assert s_lo < 0.5 * d_lo                         # reaches much lower frequencies
    assert np.log2(s_hi / s_lo) > 1.5 * np.log2(d_hi / d_lo)   # more octaves
    # and the Eq. 5 natural frequency lies inside both bands
    fn = natural_frequency_hz(width)
    assert d_lo < fn < d_hi and s_lo < fn < s_hi


def test_effective_band_of_the_doublet_solves_the_closed_form():
    width, fraction = 0.3, 0.5
    lo, hi = effective_band_hz("doublet", pulse_width_s=width, fraction=fraction)
    f = np.linspace(0, 1 / width, 20001)
    peak = _doublet_closed_form(f, width, 1.0).max()
    assert_allclose(_doublet_closed_form(np.array([lo, hi]), width, 1.0),
                    fraction * peak, rtol=1e-4)
    assert_allclose(effective_band_hz("doublet", pulse_width_s=2 * width),
                    np.array([lo, hi]) / 2, rtol=1e-4)   # band scales with 1/dt


# --- sweeps -----------------------------------------------------------------------

@pytest.mark.parametrize("method", ["linear", "logarithmic"])
def test_sweep_start_and_end_frequencies(method):
    f0, f1, duration = 0.5, 8.0, 30.0
    t = np.arange(0.0, duration, DT)
    u = frequency_sweep(t, f0_hz=f0, f1_hz=f1, amplitude=0.2, method=method)
    assert_allclose(u[0], 0.0, atol=1e-12)
    assert_allclose(np.abs(u).max(), 0.2, rtol=1e-3)
    # instantaneous frequency from successive upward zero crossings (interpolated)
    i = np.flatnonzero((u[:-1] < 0) & (u[1:] >= 0))
    t_cross = t[i] - u[i] * DT / (u[i + 1] - u[i])
    f_measured = 1.0 / np.diff(t_cross)
    t_mid = 0.5 * (t_cross[1:] + t_cross[:-1])
    expected = sweep_frequency_hz(t_mid, f0_hz=f0, f1_hz=f1, method=method, start_s=0.0,
                                  duration_s=t[-1])
    assert_allclose(f_measured, expected, rtol=0.01)
    assert_allclose(sweep_frequency_hz([0.0, t[-1]], f0_hz=f0, f1_hz=f1, method=method,
                                       duration_s=t[-1]), [f0, f1], rtol=1e-12)


def test_logarithmic_sweep_spends_equal_time_per_octave():
    f = sweep_frequency_hz(np.array([0.0, 10.0, 20.0, 30.0]), f0_hz=1.0, f1_hz=8.0,
                           method="logarithmic")
    assert_allclose(f, [1.0, 2.0, 4.0, 8.0], rtol=1e-12)


def test_sweep_is_zero_outside_its_window():
    t = np.arange(0.0, 10.0, 0.01)
    u = frequency_sweep(t, f0_hz=1.0, f1_hz=2.0, start_s=2.0, duration_s=5.0)
    assert np.all(u[t < 2.0] == 0) and np.all(u[t > 7.0 + 1e-9] == 0)
    assert np.abs(u[(t > 2.0) & (t < 7.0)]).max() > 0.99


def test_bad_sweep_options_raise():
    t = np.arange(0.0, 1.0, 0.01)
    with pytest.raises(InputError):
        frequency_sweep(t, f0_hz=0.0, f1_hz=2.0, method="logarithmic")
    with pytest.raises(InputError):
        frequency_sweep(t, f0_hz=1.0, f1_hz=2.0, method="quadratic")


# --- multisines ----------------------------------------------------------------------

def test_relative_peak_factor_of_a_sine_and_a_square_wave():
    t = np.arange(0.0, 10.0, DT)
    assert_allclose(relative_peak_factor(3 * np.sin(2 * np.pi * 0.7 * t)), 1.0, rtol=1e-4)
    assert_allclose(relative_peak_factor(np.sign(np.sin(2 * np.pi * 0.5 * t + 0.1))),
                    1 / np.sqrt(2), rtol=1e-3)


def test_schroeder_phases_flat_power_closed_form():
    m = 7
    k = np.arange(1, m + 1)
    assert_allclose(schroeder_phases(np.ones(m)), np.mod(-np.pi * k * (k - 1) / m, 2 * np.pi),
                    atol=1e-12)


@pytest.mark.parametrize("band", [(0.2, 2.0), (0.1, 3.0), (0.5, 1.5)])
def test_schroeder_multisine_has_lower_rpf_than_random_phases(band):
    t = np.arange(0.0, 40.0, 0.01)
    ms = multisine(t, band_hz=band, amplitude=0.1)
    rpf_random = [multisine(t, band_hz=band, phases="random", seed=s).rpf for s in range(20)]
    assert_allclose(ms.rpf, relative_peak_factor(ms.u), rtol=1e-12)
    assert ms.rpf < 1.5
    assert ms.rpf < min(rpf_random)
    assert ms.rpf < np.median(rpf_random) - 0.4


def test_multisine_spectrum_lies_within_the_band():
    dt, T = 0.01, 20.0
    t = np.arange(0.0, T, dt)
    band = (0.3, 2.5)
    ms = multisine(t, band_hz=band, amplitude=1.0)
    assert_allclose(np.abs(ms.u).max(), 1.0, rtol=1e-12)
    assert np.all((ms.frequencies_hz >= band[0]) & (ms.frequencies_hz <= band[1]))
    assert_allclose(np.diff(ms.frequencies_hz), 1 / T, rtol=1e-9)   # all harmonics of 1/T
    # components on harmonics of 1/T: the record's DFT is zero outside the band
    spectrum = np.abs(np.fft.rfft(ms.u)) ** 2
    f = np.fft.rfftfreq(t.size, dt)
    inside = (f >= band[0] - 1e-9) & (f <= band[1] + 1e-9)
    assert spectrum[~inside].sum() < 1e-20 * spectrum[inside].sum()
    # flat power: every component has the same DFT magnitude
    assert_allclose(spectrum[inside], spectrum[inside].mean(), rtol=1e-6)
    assert_allclose(np.asarray(ms), ms.u)


def test_multisine_component_count_and_random_reproducibility():
    t = np.arange(0.0, 20.0, 0.01)
    ms = multisine(t, band_hz=(0.2, 2.0), n_components=10)
    assert len(ms.frequencies_hz) == 10
    a = multisine(t, band_hz=(0.2, 2.0), phases="random", seed=3)
    b = multisine(t, band_hz=(0.2, 2.0), phases="random", rng=np.random.default_rng(3))
    assert_allclose(a.u, b.u)
    assert list(ms.summary().columns) == ["frequency_hz", "amplitude", "phase_rad"]


def test_multisine_errors():
    t = np.arange(0.0, 5.0, 0.01)
    with pytest.raises(InputError, match="harmonic"):
        multisine(t, band_hz=(0.01, 0.1))
    with pytest.raises(InputError, match="Nyquist"):
        multisine(t, band_hz=(1.0, 60.0))
    with pytest.raises(InputError, match="seed"):
        multisine(t, band_hz=(1.0, 2.0), phases="random")
