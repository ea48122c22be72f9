"""Specification of sidlib.inputs with a user's own parameters: an input that the sample times
cannot carry is refused, and one that they cut off is warned of, never silently another input.
"""

import warnings

import numpy as np
import pytest

from sidlib.exceptions import InputError, InputWarning
from sidlib.inputs import (effective_band_hz, frequency_sweep, multisine, multistep,
                           relative_peak_factor, signal_energy_spectrum)

T100 = np.arange(0.0, 5.0, 0.01)          # 5 s at 100 Hz


@pytest.mark.parametrize("width", [0.004, 0.008, 0.015, 0.0199])
def test_a_pulse_under_two_samples_is_refused(width):
    with pytest.raises(InputError, match="under two samples.*step 0.01 s"):
        multistep("3-2-1-1", T100, pulse_width_s=width)


def test_a_pulse_of_two_samples_keeps_its_shape():
    u = multistep("3-2-1-1", T100, pulse_width_s=0.02, start_s=1.0)
    levels = np.diff(np.flatnonzero(np.diff(np.concatenate(([0.0], u, [0.0]))) != 0))
    assert levels.tolist() == [6, 4, 2, 2]


def test_a_multistep_cut_off_by_the_end_of_the_record_warns():
    with pytest.warns(InputWarning, match="runs from 1 to 8 s.*cut off"):
        multistep("3-2-1-1", T100, pulse_width_s=1.0, start_s=1.0)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        multistep("3-2-1-1", T100, pulse_width_s=0.5, start_s=1.0)   # ends at 4.5 s


@pytest.mark.parametrize("bad", [{"start_s": np.nan}, {"amplitude": np.inf}])
def test_a_multistep_with_a_non_finite_start_or_amplitude_is_refused(bad):
    with pytest.raises(InputError, match="finite"):
        multistep("doublet", T100, pulse_width_s=0.3, **bad)


@pytest.mark.parametrize("f1", [50.0, 80.0])
def test_a_sweep_at_or_above_nyquist_is_refused(f1):
    with pytest.raises(InputError, match="Nyquist frequency 50 Hz"):
        frequency_sweep(T100, f0_hz=0.1, f1_hz=f1)


def test_a_sweep_below_nyquist_puts_its_energy_where_it_says():
    u = frequency_sweep(T100, f0_hz=20.0, f1_hz=40.0)
    f, e = signal_energy_spectrum(u, T100)
    peak = f[np.argmax(e)]
    assert 20.0 <= peak <= 40.0


def test_a_sweep_with_a_non_finite_frequency_is_refused():
    with pytest.raises(InputError, match="finite"):
        frequency_sweep(T100, f0_hz=0.1, f1_hz=np.nan)


@pytest.mark.parametrize("window", [{"duration_s": 20.0}, {"start_s": 10.0, "duration_s": 2.0}])
def test_a_sweep_cut_off_by_the_record_warns(window):
    with pytest.warns(InputWarning, match="cut off"):
        frequency_sweep(T100, f0_hz=0.1, f1_hz=10.0, **window)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        frequency_sweep(T100, f0_hz=0.1, f1_hz=10.0)              # the whole record
        frequency_sweep(T100, f0_hz=0.1, f1_hz=10.0, start_s=1.0, duration_s=3.0)


def test_a_multisine_band_below_the_records_one_over_t_warns():
    # 5 s record: 1/T = 0.2 Hz, so 0.05-0.2 Hz cannot be excited
    with pytest.warns(InputWarning, match="below the record's 1/T = 0.2 Hz"):
        ms = multisine(T100, band_hz=(0.05, 0.25))
    assert ms.frequencies_hz.tolist() == [0.2]
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        multisine(T100, band_hz=(0.2, 2.0))
        multisine(T100, band_hz=(0.0, 2.0))        # "from the lowest": no claim about 0 Hz


def test_a_multisine_asked_for_more_components_than_its_band_holds_warns():
    with pytest.warns(InputWarning, match="holds only 10 harmonics"):
        ms = multisine(T100, band_hz=(0.2, 2.0), n_components=50)
    assert len(ms.frequencies_hz) == 10


@pytest.mark.parametrize("amplitude", [0.0, -0.1, np.nan])
def test_a_multisine_amplitude_must_be_a_positive_peak(amplitude):
    with pytest.raises(InputError, match="amplitude is the peak"):
        multisine(T100, band_hz=(0.2, 2.0), amplitude=amplitude)


def test_a_multisines_design_reproduces_its_samples():
    ms = multisine(T100, band_hz=(0.2, 2.0), amplitude=0.1)
    u = sum(a * np.sin(2 * np.pi * f * T100 + p)
            for f, a, p in zip(ms.frequencies_hz, ms.amplitudes, ms.phases_rad))
    np.testing.assert_allclose(u, ms.u, atol=1e-12)


@pytest.mark.parametrize("bad", [[], [0.0, 1.0, np.nan], [1.0, np.inf]])
def test_the_peak_factor_of_no_or_non_finite_samples_is_refused(bad):
    with pytest.raises(InputError, match="finite samples"):
        relative_peak_factor(bad)


@pytest.mark.parametrize("n", [1, 2])
def test_an_effective_band_needs_a_grid_to_locate_it_on(n):
    with pytest.raises(InputError, match="n_points"):
        effective_band_hz("3-2-1-1", pulse_width_s=0.3, n_points=n)
