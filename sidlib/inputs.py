"""Input design: multistep inputs, frequency sweeps and multisines.

The inputs applied to the control surfaces decide which dynamics a test can
identify (Sec. VI.A of the paper). This module builds them as sampled time
histories and gives the closed-form energy spectra of the multistep shapes,
which show why a 3-2-1-1 excites a wider band than a doublet.

Multistep shapes are written as sequences of signed integers: each entry is
one rectangular pulse, its magnitude the pulse length in units of the pulse
width ``Δt`` and its sign the pulse direction. The named shapes of Fig. 4 are
the alternating-sign sequences that start positive (Klein & Morelli, 2006,
Sec. 9.3; Jategaonkar, 2006, Sec. 2.5):

============  ==================  ======================
name          pattern             duration
============  ==================  ======================
``doublet``   ``[+1, -1]``        ``2 Δt``
``3-2-1-1``   ``[+3, -2, +1, -1]`` ``7 Δt``
``1-1-2-3``   ``[+1, -1, +2, -3]`` ``7 Δt``
``1-1-2``     ``[+1, -1, +2]``     ``4 Δt``
============  ==================  ======================

``1-1-2-3`` is the 3-2-1-1 played backwards with its sign flipped, so the two
have the same energy spectrum. Any other sequence, e.g. ``[2, -1, -1, 2]``,
is accepted as a user pattern.

Units: time in s, frequency in Hz. The amplitude carries whatever unit the
caller uses (sidlib's surface commands are rad internally); energy spectra are
in that unit squared times s².

References
----------
.. [1] The paper, ``../shared/reference/hawk-wind-tunnel-paper.md``, Sec. VI.A,
   Eq. 5 and Fig. 4.
.. [2] Klein, V. and Morelli, E. A., *Aircraft System Identification: Theory
   and Practice*, AIAA, 2006, Ch. 9 (input design, relative peak factor).
.. [3] Schroeder, M. R., "Synthesis of low-peak-factor signals and binary
   sequences with low autocorrelation", IEEE Trans. Inf. Theory 16(1), 1970.
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass, field

import numpy as np
import pandas as pd
from scipy import signal as _signal

from .exceptions import InputError, InputWarning

__all__ = [
    "MULTISTEP_SHAPES",
    "multistep_pattern",
    "multistep",
    "multistep_duration_s",
    "pulse_width_s",
    "natural_frequency_hz",
    "energy_spectrum",
    "effective_band_hz",
    "signal_energy_spectrum",
    "frequency_sweep",
    "sweep_frequency_hz",
    "Multisine",
    "multisine",
    "schroeder_phases",
    "relative_peak_factor",
]

#: Named multistep shapes of Fig. 4 as signed pulse multiples of Δt.
MULTISTEP_SHAPES: dict[str, tuple[int, ...]] = {
    "doublet": (1, -1),
    "3-2-1-1": (3, -2, 1, -1),
    "1-1-2-3": (1, -1, 2, -3),
    "1-1-2": (1, -1, 2),
}

# Tolerance, in units of Δt, for snapping sample times onto pulse edges so
# that t = start + k Δt falls in pulse k whatever the floating-point rounding.
_EDGE_TOL = 1e-9


def multistep_pattern(shape) -> tuple[int, ...]:
    """Return the signed pulse multiples of a multistep shape.

    Parameters
    ----------
    shape : str or sequence of int
        A name of :data:`MULTISTEP_SHAPES` (``"doublet"``, ``"3-2-1-1"``,
        ``"1-1-2-3"``, ``"1-1-2"``) or a sequence of nonzero signed integers,
        each the length of one pulse in units of the pulse width and its sign.

    Returns
    -------
    tuple of int
        The pattern, e.g. ``(3, -2, 1, -1)``.

    Raises
    ------
    sidlib.InputError
        If the name is unknown, or the sequence is empty or holds zeros or
        non-integers.

    Examples
    --------
    >>> multistep_pattern("3-2-1-1")
    (3, -2, 1, -1)
    >>> multistep_pattern([2, -1, -1, 2])
    (2, -1, -1, 2)
    """
    if isinstance(shape, str):
        key = shape.strip().lower()
        if key not in MULTISTEP_SHAPES:
            raise InputError(
                f"unknown multistep shape {shape!r}; expected one of "
                f"{', '.join(MULTISTEP_SHAPES)} or a sequence of signed integers")
        return MULTISTEP_SHAPES[key]
    try:
        values = [float(v) for v in shape]
    except (TypeError, ValueError):
        raise InputError(
            f"multistep shape must be a name or a sequence of signed integers, "
            f"got {shape!r}") from None
    if not values:
        raise InputError("multistep shape is empty")
    pattern = []
    for v in values:
        if v != round(v) or v == 0:
            raise InputError(
                f"multistep pulse multiples must be nonzero integers, got {shape!r}")
        pattern.append(int(round(v)))
    return tuple(pattern)


def _check_positive(name, value):
    value = float(value)
    if not np.isfinite(value) or value <= 0:
        raise InputError(f"{name} must be a positive number, got {value!r}")
    return value


def _sample_step(t):
    """Typical step [s] of sample times (median of the positive steps), None for one time."""
    steps = np.diff(np.unique(t.ravel()))
    return float(np.median(steps)) if steps.size else None


def _warn_if_cut(what, begin, end, t):
    """InputWarning when [begin, end] [s] reaches outside the sample times ``t``."""
    if t.size < 2:
        return
    half = 0.5 * (_sample_step(t) or 0.0)
    first, last = float(t.min()), float(t.max())
    if begin < first - half or end > last + half:
        warnings.warn(f"{what} runs from {begin:g} to {end:g} s but t_s covers {first:g} to "
                      f"{last:g} s: the input is cut off", InputWarning, stacklevel=3)


def _pulse_edges(pattern, pulse_width_s):
    """Start times of each pulse and the end of the last, relative to start [s]."""
    return np.concatenate(([0.0], np.cumsum(np.abs(pattern)))) * pulse_width_s


def multistep_duration_s(shape, pulse_width_s: float) -> float:
    """Return the length of a multistep input.

    Parameters
    ----------
    shape : str or sequence of int
        Multistep shape, see :func:`multistep_pattern`.
    pulse_width_s : float
        Pulse width Δt [s].

    Returns
    -------
    float
        Duration of the whole input, ``sum(|n_k|) Δt`` [s].

    Examples
    --------
    >>> round(multistep_duration_s("3-2-1-1", 0.3), 3)
    2.1
    """
    pattern = multistep_pattern(shape)
    width = _check_positive("pulse_width_s", pulse_width_s)
    return float(sum(abs(n) for n in pattern) * width)


def multistep(shape, t_s, *, pulse_width_s: float, amplitude: float = 1.0,
              start_s: float = 1.0) -> np.ndarray:
    """Sample a multistep input (doublet, 3-2-1-1, ...) at given times.

    Parameters
    ----------
    shape : str or sequence of int
        Multistep shape, see :func:`multistep_pattern`.
    t_s : array_like
        Sample times [s], any shape.
    pulse_width_s : float
        Pulse width Δt [s]; see :func:`pulse_width_s` for Eq. 5.
    amplitude : float, default 1.0
        Pulse height, in the unit wanted for ``u`` (e.g. rad of surface
        command). A negative amplitude mirrors the shape.
    start_s : float, default 1.0
        Time the first pulse starts [s].

    Returns
    -------
    u : ndarray
        Same shape as ``t_s``: ``amplitude * sign(n_k)`` inside pulse ``k``
        (closed on the left, open on the right) and 0 before and after.

    Raises
    ------
    sidlib.InputError
        For an unknown shape, a non-positive pulse width, one under two
        sample steps of ``t_s``, or a non-finite start or amplitude.

    Warns
    -----
    sidlib.exceptions.InputWarning
        If the input runs outside ``t_s`` (it is cut off).

    See Also
    --------
    energy_spectrum : the closed-form |U(f)|² of the same input.
    sidlib.plotting.plot_inputs : Fig. 4.

    Notes
    -----
    Sample times on a pulse edge (within 1e-9 Δt) belong to the pulse that
    starts there, so ``t = start_s + k Δt`` on a uniform grid never suffers
    from rounding.

    Examples
    --------
    >>> t = np.arange(0.0, 3.0, 0.1)
    >>> u = multistep("3-2-1-1", t, pulse_width_s=0.3, amplitude=2.0, start_s=0.5)
    >>> print(u[4:16])
    [ 0.  2.  2.  2.  2.  2.  2.  2.  2.  2. -2. -2.]
    >>> round(float(np.sum(u) * 0.1), 6)   # net area 2 * (3 - 2 + 1 - 1) * 0.3
    0.6
    """
    pattern = multistep_pattern(shape)
    width = _check_positive("pulse_width_s", pulse_width_s)
    t = np.asarray(t_s, dtype=float)
    start_s = float(start_s)
    if not np.isfinite(start_s) or not np.isfinite(float(amplitude)):
        raise InputError(f"start_s and amplitude must be finite, got {start_s!r}, {amplitude!r}")
    step = _sample_step(t)
    if step is not None and width < 2 * step * (1 - 1e-9):
        raise InputError(
            f"pulse_width_s {width:g} s is under two samples of t_s (step {step:g} s): its "
            f"pulses would be {int(width // step)} or {int(width // step) + 1} samples long, "
            f"another input than the one asked for; use at least {2 * step:g} s or sample faster")
    _warn_if_cut(f"the multistep {pattern}", start_s,
                 start_s + sum(abs(n) for n in pattern) * width, t)
    k = (t - start_s) / width          # time in units of Δt
    k_round = np.round(k)
    k = np.where(np.abs(k - k_round) < _EDGE_TOL, k_round, k)
    edges = np.concatenate(([0], np.cumsum(np.abs(pattern))))
    index = np.searchsorted(edges, k, side="right") - 1
    levels = np.concatenate((np.sign(pattern).astype(float), [0.0]))
    inside = (index >= 0) & (index < len(pattern))
    u = np.where(inside, levels[np.clip(index, 0, len(pattern))], 0.0)
    return float(amplitude) * u


def pulse_width_s(fn_hz):
    """Return the multistep pulse width Δt = 0.35 / f_n (Eq. 5).

    Parameters
    ----------
    fn_hz : float or array_like
        Predicted natural frequency of the mode to excite [Hz].

    Returns
    -------
    float or ndarray
        Pulse width Δt [s].

    Raises
    ------
    sidlib.InputError
        If a frequency is not positive.

    See Also
    --------
    natural_frequency_hz : the inverse rule.

    Notes
    -----
    Implements Eq. 5 of the paper, the rule of thumb of Klein & Morelli
    (2006): a 3-2-1-1 with this Δt puts the mode near the middle of the band
    the input excites.

    Examples
    --------
    >>> round(pulse_width_s(1.17), 3)
    0.299
    """
    return _eq5(fn_hz, "fn_hz")


def natural_frequency_hz(pulse_width_s):
    """Return the natural frequency f_n = 0.35 / Δt a pulse width targets.

    Parameters
    ----------
    pulse_width_s : float or array_like
        Pulse width Δt [s].

    Returns
    -------
    float or ndarray
        Natural frequency f_n [Hz] (Eq. 5 solved for f_n).

    Examples
    --------
    >>> round(natural_frequency_hz(0.3), 3)
    1.167
    """
    return _eq5(pulse_width_s, "pulse_width_s")


def _eq5(x, name):
    """0.35 / x, Eq. 5 read either way (Δt from f_n or f_n from Δt)."""
    a = np.asarray(x, dtype=float)
    if np.any(~np.isfinite(a)) or np.any(a <= 0):
        raise InputError(f"{name} must be positive, got {x!r}")
    out = 0.35 / a
    return float(out) if out.ndim == 0 else out


def _fourier_transform(pattern, f_hz, width, amplitude):
    """Closed-form U(f) of the pulse train, time origin at its start."""
    f = np.asarray(f_hz, dtype=float)
    edges = _pulse_edges(pattern, width)
    u = np.zeros(f.shape, dtype=complex)
    for k, n in enumerate(pattern):
        length = abs(n) * width
        centre = edges[k] + 0.5 * length
        u += (np.sign(n) * length * np.sinc(f * length)
              * np.exp(-2j * np.pi * f * centre))
    return amplitude * u


def energy_spectrum(shape, f_hz, *, pulse_width_s: float, amplitude: float = 1.0):
    """Return the closed-form energy spectrum |U(f)|² of a multistep input.

    Parameters
    ----------
    shape : str or sequence of int
        Multistep shape, see :func:`multistep_pattern`.
    f_hz : array_like
        Frequencies [Hz], any shape, f >= 0 (the spectrum is even in f).
    pulse_width_s : float
        Pulse width Δt [s].
    amplitude : float, default 1.0
        Pulse height (unit of u).

    Returns
    -------
    ndarray
        |U(f)|² at ``f_hz`` [unit of u squared times s²], where
        U(f) = ∫ u(t) exp(-j 2π f t) dt.

    See Also
    --------
    effective_band_hz : the band where this spectrum is above a fraction of
        its peak.
    signal_energy_spectrum : the same quantity for a sampled signal.

    Notes
    -----
    A pulse of height ``s A`` and length ``L = |n| Δt`` centred on ``c`` has
    the transform ``s A L sinc(f L) exp(-j 2π f c)`` (sinc(x) = sin(πx)/(πx));
    U(f) is the sum over the pulses, so for a doublet

    .. math:: |U(f)|^2 = 4 A^2 Δt^2 \\sin^4(π f Δt) / (π f Δt)^2 .

    The start time only changes the phase of U, not |U|². Every multistep on
    the Δt grid has a zero at f = 1/Δt.

    Examples
    --------
    >>> f = np.array([0.0, 1.0, 2.0])
    >>> print(np.round(energy_spectrum("doublet", f, pulse_width_s=0.5), 4))
    [0.     0.4053 0.    ]
    >>> print(np.round(energy_spectrum("3-2-1-1", [0.0], pulse_width_s=0.5), 4))
    [0.25]
    """
    pattern = multistep_pattern(shape)
    width = _check_positive("pulse_width_s", pulse_width_s)
    return np.abs(_fourier_transform(pattern, f_hz, width, float(amplitude))) ** 2


def effective_band_hz(shape, *, pulse_width_s: float, fraction: float = 0.5,
                      n_points: int = 4001) -> tuple[float, float]:
    """Return the band where a multistep's energy is above a fraction of its peak.

    Parameters
    ----------
    shape : str or sequence of int
        Multistep shape, see :func:`multistep_pattern`.
    pulse_width_s : float
        Pulse width Δt [s].
    fraction : float, default 0.5
        Threshold relative to the peak of |U(f)|² (0.5 is the half-power,
        -3 dB, band).
    n_points : int, default 4001
        Grid points over 0 ... 1/Δt used to locate the band (the edges are
        then refined by linear interpolation).

    Returns
    -------
    (f_lo, f_hi) : tuple of float
        The lowest and highest frequency [Hz] below 1/Δt where
        |U(f)|² >= fraction * max |U|². ``f_lo`` is 0 for shapes with a net
        area (a nonzero mean), which excite down to steady state.

    Notes
    -----
    The search stops at 1/Δt, the first zero common to every multistep on
    the Δt grid; side lobes above it are lower than 10 % of the peak for the
    named shapes. A band that is wider on a logarithmic frequency axis
    (larger ``f_hi / f_lo``) is what makes the 3-2-1-1 a better
    identification input than the doublet (Klein & Morelli, 2006, Ch. 9):
    at half power the doublet covers about 1.7 octaves, the 3-2-1-1 about
    3.2.

    Examples
    --------
    >>> lo, hi = effective_band_hz("doublet", pulse_width_s=0.3)
    >>> print(round(lo, 2), round(hi, 2))
    0.61 1.94
    >>> lo, hi = effective_band_hz("3-2-1-1", pulse_width_s=0.3)
    >>> print(round(lo, 2), round(hi, 2))
    0.15 1.4
    """
    width = _check_positive("pulse_width_s", pulse_width_s)
    if not 0 < fraction < 1:
        raise InputError(f"fraction must be in (0, 1), got {fraction!r}")
    if int(n_points) < 3:
        raise InputError(f"n_points must be at least 3 to locate a band, got {n_points!r}")
    f = np.linspace(0.0, 1.0 / width, int(n_points))
    e = energy_spectrum(shape, f, pulse_width_s=width)
    level = fraction * e.max()
    above = np.flatnonzero(e >= level)
    i, j = above[0], above[-1]

    def _cross(a, b):  # linear interpolation of the crossing between a and b
        ea, eb = e[a], e[b]
        return f[a] + (level - ea) * (f[b] - f[a]) / (eb - ea)

    f_lo = f[i] if i == 0 else _cross(i - 1, i)
    f_hi = f[j] if j == len(f) - 1 else _cross(j, j + 1)
    return float(f_lo), float(f_hi)


def signal_energy_spectrum(u, t_s, *, pad: int = 8):
    """Return the energy spectrum |U(f)|² of a sampled signal by FFT.

    Parameters
    ----------
    u : array_like, shape (N,)
        Uniformly sampled signal (any unit).
    t_s : array_like, shape (N,)
        Sample times [s], uniform.
    pad : int, default 8
        Zero-padding factor: the FFT length is ``pad * N`` rounded up to a
        power of two when ``pad > 1`` (a finer frequency grid); ``pad=1``
        keeps the record's own grid k/(N Δt).

    Returns
    -------
    f_hz : ndarray
        Frequencies 0 ... Nyquist [Hz].
    energy : ndarray
        |U(f)|² with U(f) = Δt Σ u_n exp(-j 2π f t_n) (rectangle rule for the
        Fourier integral) [unit of u squared times s²].

    Examples
    --------
    >>> t = np.arange(0.0, 4.0, 0.001)
    >>> u = multistep("doublet", t, pulse_width_s=0.5, start_s=1.0)
    >>> f, e = signal_energy_spectrum(u, t)
    >>> k = np.argmin(np.abs(f - 1.0))
    >>> exact = energy_spectrum("doublet", f[k], pulse_width_s=0.5)
    >>> print(round(float(e[k]), 3), round(float(exact), 3))
    0.4 0.4
    """
    u = np.asarray(u, dtype=float)
    t = np.asarray(t_s, dtype=float)
    if u.ndim != 1 or t.shape != u.shape or u.size < 2:
        raise InputError(
            f"u and t_s must be 1-D of the same length >= 2, got {u.shape} and {t.shape}")
    dt = (t[-1] - t[0]) / (t.size - 1)
    n_fft = u.size if pad <= 1 else int(2 ** np.ceil(np.log2(pad * u.size)))
    spectrum = dt * np.fft.rfft(u, n=n_fft)
    return np.fft.rfftfreq(n_fft, d=dt), np.abs(spectrum) ** 2


def _sweep_window(t, start_s, duration_s):
    start = float(t.min()) if start_s is None else float(start_s)
    duration = float(t.max()) - start if duration_s is None else float(duration_s)
    _check_positive("duration_s", duration)
    return start, duration


def sweep_frequency_hz(t_s, *, f0_hz: float, f1_hz: float, method: str = "linear",
                       start_s: float | None = None, duration_s: float | None = None):
    """Return the instantaneous frequency of a frequency sweep.

    Parameters
    ----------
    t_s : array_like
        Times [s].
    f0_hz, f1_hz : float
        Frequency at the start and at the end of the sweep [Hz].
    method : {"linear", "logarithmic"}, default "linear"
        Linear in time, or exponential (constant time per octave).
    start_s, duration_s : float, optional
        Start and length of the sweep [s]; default the span of ``t_s``.

    Returns
    -------
    ndarray
        f(t) [Hz]: ``f0 + (f1 - f0) τ`` or ``f0 (f1/f0)^τ`` with
        ``τ = (t - start) / duration`` clipped to [0, 1].

    Examples
    --------
    >>> print(sweep_frequency_hz([0.0, 5.0, 10.0], f0_hz=0.1, f1_hz=10.0,
    ...                          method="logarithmic"))
    [ 0.1  1.  10. ]
    """
    t = np.asarray(t_s, dtype=float)
    start, duration = _sweep_window(t, start_s, duration_s)
    tau = np.clip((t - start) / duration, 0.0, 1.0)
    method = _check_method(method, f0_hz, f1_hz)
    if method == "linear":
        return f0_hz + (f1_hz - f0_hz) * tau
    return f0_hz * (f1_hz / f0_hz) ** tau


def _check_method(method, f0_hz, f1_hz):
    if not (np.isfinite(float(f0_hz)) and np.isfinite(float(f1_hz))):
        raise InputError(f"sweep frequencies must be finite, got f0_hz={f0_hz!r}, f1_hz={f1_hz!r}")
    method = str(method).lower()
    if method in ("log", "logarithmic"):
        method = "logarithmic"
    if method not in ("linear", "logarithmic"):
        raise InputError(
            f"sweep method must be 'linear' or 'logarithmic', got {method!r}")
    if f0_hz < 0 or f1_hz < 0 or (method == "logarithmic" and min(f0_hz, f1_hz) <= 0):
        raise InputError(
            f"sweep frequencies must be positive, got f0_hz={f0_hz!r}, f1_hz={f1_hz!r}")
    return method


def frequency_sweep(t_s, *, f0_hz: float, f1_hz: float, amplitude: float = 1.0,
                    method: str = "linear", start_s: float | None = None,
                    duration_s: float | None = None) -> np.ndarray:
    """Sample a linear or logarithmic frequency sweep (chirp).

    Parameters
    ----------
    t_s : array_like
        Sample times [s].
    f0_hz, f1_hz : float
        Instantaneous frequency at the start and the end of the sweep [Hz].
    amplitude : float, default 1.0
        Sine amplitude (unit of u).
    method : {"linear", "logarithmic"}, default "linear"
        Passed to :func:`scipy.signal.chirp`.
    start_s, duration_s : float, optional
        Start and length of the sweep [s]; default the span of ``t_s``.
        Outside the sweep the signal is 0.

    Returns
    -------
    u : ndarray
        ``amplitude * sin(phase(t))``, starting at 0 with zero phase, same
        shape as ``t_s``.

    Raises
    ------
    sidlib.InputError
        For a frequency at or above the Nyquist frequency of ``t_s`` (it
        would alias), a non-finite or negative one, or an unknown method.

    Warns
    -----
    sidlib.exceptions.InputWarning
        If the sweep runs outside ``t_s`` (it is cut off before ``f1_hz``).

    See Also
    --------
    sweep_frequency_hz : its instantaneous frequency.
    sidlib.bench.bench_sweep : servo bench runs built on it.

    Examples
    --------
    >>> t = np.linspace(0.0, 20.0, 2001)
    >>> u = frequency_sweep(t, f0_hz=0.2, f1_hz=5.0, amplitude=0.1)
    >>> print(round(float(u[0]), 6), round(float(np.abs(u).max()), 3))
    0.0 0.1
    """
    t = np.asarray(t_s, dtype=float)
    start, duration = _sweep_window(t, start_s, duration_s)
    method = _check_method(method, f0_hz, f1_hz)
    step = _sample_step(t)
    if step is not None and max(f0_hz, f1_hz) >= 0.5 / step:
        raise InputError(
            f"sweep reaches {max(f0_hz, f1_hz):g} Hz, at or above the Nyquist frequency "
            f"{0.5 / step:g} Hz of t_s (step {step:g} s): its samples would alias to a lower "
            f"frequency; lower f1_hz or sample faster")
    _warn_if_cut(f"the sweep {f0_hz:g}-{f1_hz:g} Hz", start, start + duration, t)
    # phi=-90 deg turns scipy's cosine into a sine that starts from zero.
    u = _signal.chirp(t - start, f0=f0_hz, t1=duration, f1=f1_hz,
                      method=method, phi=-90.0)
    inside = (t >= start) & (t <= start + duration)
    return float(amplitude) * np.where(inside, u, 0.0)


def relative_peak_factor(u) -> float:
    """Return the relative peak factor of a signal.

    Parameters
    ----------
    u : array_like
        Signal samples (any unit).

    Returns
    -------
    float
        RPF = (max u - min u) / (2 √2 rms(u)); 1 for a single sinusoid,
        larger for peakier signals (Klein & Morelli, 2006, Eq. 9.24).

    Examples
    --------
    >>> t = np.linspace(0.0, 1.0, 1000, endpoint=False)
    >>> round(relative_peak_factor(np.sin(2 * np.pi * 3 * t)), 3)
    1.0
    """
    u = np.asarray(u, dtype=float)
    if u.size == 0 or not np.all(np.isfinite(u)):
        raise InputError(f"relative_peak_factor needs finite samples, got {u.size} samples"
                         f"{'' if u.size == 0 else ' with NaN or Inf'}")
    rms = np.sqrt(np.mean(u ** 2))
    if rms == 0:
        raise InputError("relative_peak_factor of an all-zero signal")
    return float((u.max() - u.min()) / (2.0 * np.sqrt(2.0) * rms))


def schroeder_phases(power) -> np.ndarray:
    """Return Schroeder's low-peak-factor phases for given component powers.

    Parameters
    ----------
    power : array_like, shape (M,)
        Relative power of each harmonic component (need not sum to 1).

    Returns
    -------
    ndarray, shape (M,)
        Phases φ_k = -2π Σ_{i<k} (k - i) p_i [rad] wrapped to [0, 2π), with
        p normalised to sum 1 and φ_1 = 0 (Schroeder, 1970). For flat power
        this is φ_k = -π k (k - 1) / M.

    Examples
    --------
    >>> print(np.round(schroeder_phases(np.ones(4)), 4))
    [0.     4.7124 1.5708 3.1416]
    """
    p = np.asarray(power, dtype=float)
    if p.ndim != 1 or p.size == 0 or np.any(p < 0) or p.sum() <= 0:
        raise InputError(f"power must be a 1-D array of non-negative values, got {power!r}")
    p = p / p.sum()
    m = p.size
    k = np.arange(1, m + 1)
    phases = np.array([-2.0 * np.pi * np.sum((kk - k[:kk - 1]) * p[:kk - 1]) for kk in k])
    return np.mod(phases, 2.0 * np.pi)


@dataclass(frozen=True)
class Multisine:
    """A multisine input and its design.

    Behaves as an array of its samples (``np.asarray(ms)`` gives ``ms.u``).

    Attributes
    ----------
    u : ndarray, shape (N,)
        Samples, peak ``|u|`` equal to the requested amplitude (unit of u).
    t_s : ndarray, shape (N,)
        Sample times [s].
    frequencies_hz : ndarray, shape (M,)
        Component frequencies, harmonics of 1/T [Hz].
    amplitudes : ndarray, shape (M,)
        Component sine amplitudes (unit of u).
    phases_rad : ndarray, shape (M,)
        Component phases [rad].
    rpf : float
        Relative peak factor of ``u`` (see :func:`relative_peak_factor`).
    phase_method : str
        ``"schroeder"`` or ``"random"``.
    band_hz : tuple of float
        The requested band (f_lo, f_hi) [Hz].
    """

    u: np.ndarray
    t_s: np.ndarray
    frequencies_hz: np.ndarray
    amplitudes: np.ndarray
    phases_rad: np.ndarray
    rpf: float
    phase_method: str
    band_hz: tuple = field(default=(0.0, 0.0))

    def __array__(self, dtype=None, copy=None):
        return np.asarray(self.u, dtype=dtype)

    def __len__(self):
        return len(self.u)

    def summary(self):
        """Return the design as a DataFrame (one row per component).

        Returns
        -------
        pandas.DataFrame
            Columns ``frequency_hz``, ``amplitude``, ``phase_rad``.
        """
        return pd.DataFrame({"frequency_hz": self.frequencies_hz,
                             "amplitude": self.amplitudes,
                             "phase_rad": self.phases_rad})


def _sum_of_harmonics(tau, dt, k, freqs, a, phi):
    """``sum_j a_j sin(2 pi f_j tau + phi_j)`` for harmonics ``f_j = k_j / (N dt)``.

    On uniform samples ``tau_n = n dt`` the sum is an inverse real FFT,
    ``u_n = N/2 irfft(a e^{i(phi - pi/2)})_n`` (the components are harmonics
    of the record's 1/T, below Nyquist): N log N work instead of the N x M
    sines of the direct sum (a 60 s bench multisine, 175 components: ~40x
    faster).  Samples off the uniform grid (by more than 1e-9 of a step) take
    the direct sum.

    Parameters
    ----------
    tau : ndarray, shape (N,)
        Sample times from the first [s].
    dt : float
        Sample interval [s].
    k : ndarray of int, shape (M,)
        Harmonic numbers, 1 <= k < N/2.
    freqs : ndarray, shape (M,)
        Frequencies k / (N dt) [Hz].
    a, phi : ndarray, shape (M,)
        Amplitudes (unit of u) and phases [rad].

    Returns
    -------
    ndarray, shape (N,)
    """
    n = tau.size
    if np.abs(tau - np.arange(n) * dt).max() <= 1e-9 * dt:
        spectrum = np.zeros(n // 2 + 1, dtype=complex)
        spectrum[k] = a * np.exp(1j * (phi - 0.5 * np.pi))
        return 0.5 * n * np.fft.irfft(spectrum, n)
    return np.sum(a[:, None] * np.sin(2.0 * np.pi * freqs[:, None] * tau[None, :] + phi[:, None]),
                  axis=0)


def multisine(t_s, *, band_hz, amplitude: float = 1.0, n_components: int | None = None,
              phases: str = "schroeder", power=None, rng=None, seed=None) -> Multisine:
    """Build a multisine over a band with low relative peak factor.

    Parameters
    ----------
    t_s : array_like, shape (N,)
        Uniform sample times [s]; the record length T = N Δt sets the
        frequency resolution 1/T.
    band_hz : (float, float)
        Band (f_lo, f_hi) [Hz] to excite; components are the harmonics
        k/T inside it.
    amplitude : float, default 1.0
        Peak |u| of the result (unit of u), so a surface limit can be met;
        positive.
    n_components : int, optional
        Number of components, spread evenly over the in-band harmonics;
        default all of them (fewer in the band warn).
    phases : {"schroeder", "random"}, default "schroeder"
        Schroeder's low-peak-factor phases, or uniform random phases (for
        comparison; needs ``rng`` or ``seed``).
    power : array_like, shape (M,), optional
        Relative power per component; default flat.
    rng : numpy.random.Generator, optional
        Random generator for ``phases="random"``.
    seed : int, optional
        Seed for ``np.random.default_rng`` when ``rng`` is not given.

    Returns
    -------
    Multisine
        Samples ``u`` and the design; ``rpf`` is its relative peak factor.

    Raises
    ------
    sidlib.InputError
        If the band holds no harmonic of 1/T, the amplitude is not positive,
        or the options are invalid.

    Warns
    -----
    sidlib.exceptions.InputWarning
        If the band starts below 1/T (nothing below 1/T is excited), or
        holds fewer harmonics than ``n_components``.

    Notes
    -----
    With the components on harmonics of 1/T the signal is periodic over the
    record, so its finite Fourier transform is zero outside the band
    (Klein & Morelli, 2006, Sec. 9.4).

    Examples
    --------
    >>> t = np.arange(0.0, 20.0, 0.01)
    >>> ms = multisine(t, band_hz=(0.2, 2.0), amplitude=0.1)
    >>> print(len(ms.frequencies_hz), round(float(np.abs(ms.u).max()), 3))
    37 0.1
    >>> r = multisine(t, band_hz=(0.2, 2.0), phases="random", seed=0)
    >>> bool(ms.rpf < r.rpf)
    True
    """
    t = np.asarray(t_s, dtype=float)
    if t.ndim != 1 or t.size < 4:
        raise InputError(f"t_s must be 1-D with at least 4 samples, got shape {t.shape}")
    dt = (t[-1] - t[0]) / (t.size - 1)
    period = t.size * dt
    f_lo, f_hi = (float(b) for b in band_hz)
    if not 0 <= f_lo < f_hi:
        raise InputError(f"band_hz must satisfy 0 <= f_lo < f_hi, got {band_hz!r}")
    if f_hi >= 0.5 / dt:
        raise InputError(
            f"band_hz upper edge {f_hi} Hz is at or above the Nyquist frequency {0.5 / dt} Hz")
    amplitude = float(amplitude)
    if not (np.isfinite(amplitude) and amplitude > 0):
        raise InputError(f"amplitude is the peak |u| of the multisine and must be a positive "
                         f"number, got {amplitude!r}")
    k = np.arange(max(1, int(np.ceil(f_lo * period - 1e-9))),
                  int(np.floor(f_hi * period + 1e-9)) + 1)
    if k.size == 0:
        raise InputError(
            f"band_hz {band_hz!r} holds no harmonic of 1/T = {1 / period:.4g} Hz; "
            "lengthen the record or widen the band")
    if 0 < f_lo < (1 - 1e-9) / period:
        warnings.warn(
            f"band_hz starts at {f_lo:g} Hz, below the record's 1/T = {1 / period:.4g} Hz "
            f"(T = {period:g} s): its lowest component is at {1 / period:.4g} Hz and nothing "
            f"below is excited; a record of {1 / f_lo:.4g} s or more reaches {f_lo:g} Hz",
            InputWarning, stacklevel=2)
    if n_components is not None:
        n = int(n_components)
        if n < 1:
            raise InputError(f"n_components must be >= 1, got {n_components!r}")
        k = np.unique(np.round(np.linspace(k[0], k[-1], min(n, k.size))).astype(int))
        if k.size < n:
            warnings.warn(
                f"n_components={n}, but band_hz {band_hz!r} holds only {k.size} harmonics of "
                f"1/T = {1 / period:.4g} Hz: the multisine has {k.size} components; lengthen "
                f"the record for more", InputWarning, stacklevel=2)
    freqs = k / period
    p = np.ones(k.size) if power is None else np.asarray(power, dtype=float)
    if p.shape != k.shape:
        raise InputError(f"power must have {k.size} entries, got shape {p.shape}")
    phase_method = str(phases).lower()
    if phase_method == "schroeder":
        phi = schroeder_phases(p)
    elif phase_method == "random":
        if rng is None:
            if seed is None:
                raise InputError("phases='random' needs rng or seed")
            rng = np.random.default_rng(seed)
        phi = rng.uniform(0.0, 2.0 * np.pi, k.size)
    else:
        raise InputError(f"phases must be 'schroeder' or 'random', got {phases!r}")
    a = np.sqrt(p / p.sum())
    u = _sum_of_harmonics(t - t[0], dt, k, freqs, a, phi)
    scale = amplitude / np.abs(u).max()
    u = u * scale
    return Multisine(u=u, t_s=t, frequencies_hz=freqs, amplitudes=a * scale,
                     phases_rad=phi, rpf=relative_peak_factor(u), phase_method=phase_method,
                     band_hz=(f_lo, f_hi))
