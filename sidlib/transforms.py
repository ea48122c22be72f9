"""Finite Fourier transforms on a band, Fourier sine series and optimal smoothing.

The frequency-domain stages of the paper (Sec. VI.C) work with the finite
Fourier transform of a record of length T,

.. math:: \\tilde x(f) = \\int_{t_0}^{t_0+T} x(t)\\, e^{-j 2\\pi f (t - t_0)}\\, dt ,

evaluated on a uniform grid of frequencies inside a band (the paper: 2/T to
3 Hz at 0.02 Hz).  The discrete sum on that grid is computed directly, as
a matrix product with ``e^{-jω_k t_j}`` (O(F·N), cheaper than a chirp-z
transform for the few hundred frequencies of a band); a cubic end correction turns the sum into
an accurate approximation of the integral for records that do not start and
end at zero.

Contents
--------
fourier_transform          finite Fourier transform of a record on a band
FourierTransform           the same, with its set-up (the DFT matrix) precomputed
default_band               the paper's band (2/T, 3 Hz) on the df grid
fourier_sine_coefficients  sine-series coefficients of a detrended record (Fig. 6)
smooth                     optimal Fourier (Wiener) smoothing, noise estimate
SmoothResult               what :func:`smooth` returns
derivative                 smoothed numerical differentiation

Conventions
-----------
* The time origin of every transform is the first sample, ``t[0]``: the
  phase of :math:`\\tilde x` is referred to the start of the record.  A
  signal delayed inside the record therefore gets the factor
  :math:`e^{-j\\omega\\tau}` exactly; only consistency matters for the
  estimators, which transform inputs and outputs alike.
* The integral runs over the sampled span ``[t[0], t[-1]]``, i.e.
  (N-1)·dt; the record length of the band rule is ``T = N·dt``
  (:attr:`sidlib.io.Maneuver.duration_s`).
* The transform has the units of ``x`` times seconds.

References
----------
.. [1] Klein, V., and Morelli, E. A., *Aircraft System Identification:
   Theory and Practice*, AIAA, 2006, Chapter 11 (finite Fourier transform,
   chirp-z transform, optimal Fourier smoothing).
.. [2] Morelli, E. A., "Estimating noise characteristics from flight test
   data using optimal Fourier smoothing", *Journal of Aircraft*, 32(4),
   1995, pp. 689-695 (ref. 25 of the paper).
.. [3] Press, W. H., et al., *Numerical Recipes*, 3rd ed., Sec. 13.9,
   "Computing Fourier integrals using the FFT" (the end-corrected cubic
   scheme used here).
"""

from __future__ import annotations

import math
import warnings
from dataclasses import dataclass, field

import numpy as np

from ._cache import BoundedCache
from ._grid import FREQUENCY_RTOL, SAMPLING_ATOL, SAMPLING_RTOL, first_off_step
from .exceptions import InputError, ManeuverError

__all__ = [
    "fourier_transform",
    "FourierTransform",
    "default_band",
    "frequency_grid",
    "fourier_sine_coefficients",
    "smooth",
    "SmoothResult",
    "derivative",
    "END_CORRECTIONS",
    "MIN_BAND_FREQUENCIES",
    "MAX_BAND_FREQUENCIES",
]

#: Quadrature rules understood by ``end_correction``.
END_CORRECTIONS = ("cubic", "linear", "trapezoid", "none")

_MIN_SAMPLES = 8

#: Fewest frequencies a band grid may hold: the smallest block of the
#: estimators' corrected standard errors (blocks of at least 9 frequencies).
MIN_BAND_FREQUENCIES = 9
#: Most frequencies a band grid may hold: the estimators' noise kernel is a
#: dense F × F complex matrix (two of them: 3.2 GB at 10 000).
MAX_BAND_FREQUENCIES = 10_000
#: A grid finer than 1/(OVERSAMPLING·T) adds frequencies that carry nothing
#: new (neighbours within a tenth of the record's resolution 1/T); it is
#: refused once it holds more than :data:`OVERSAMPLED_FREQUENCIES`.
OVERSAMPLING = 10
OVERSAMPLED_FREQUENCIES = 1000
_GL_NODES, _GL_WEIGHTS = np.polynomial.legendre.leggauss(12)
_GL_NODES = 0.5 * (_GL_NODES + 1.0)          # on [0, 1]
_GL_WEIGHTS = 0.5 * _GL_WEIGHTS


# -- frequency grid and validation -----------------------------------------

def frequency_grid(band_hz, df_hz=0.02):
    """Uniform frequencies from ``band_hz[0]`` to ``band_hz[1]`` at ``df_hz``.

    Parameters
    ----------
    band_hz : (float, float), Hz
        Lowest and highest frequency; the top is included when it lies on
        the grid (to within 1e-9 of a step).
    df_hz : float, Hz
        Spacing.

    Returns
    -------
    f_hz : ndarray, Hz

    Examples
    --------
    >>> frequency_grid((0.1, 0.2), 0.02).round(3).tolist()
    [0.1, 0.12, 0.14, 0.16, 0.18, 0.2]
    """
    f0, f1 = _check_band(band_hz)
    df = _check_positive(df_hz, "df_hz")
    m = _grid_size(f0, f1, df)
    if m > MAX_BAND_FREQUENCIES:
        raise InputError(
            f"df_hz = {df:g} Hz puts {m:.0f} frequencies in the band {f0:g}–{f1:g} Hz, "
            f"more than {MAX_BAND_FREQUENCIES}: use df_hz >= "
            f"{_step_for(f0, f1, MAX_BAND_FREQUENCIES):.3g} Hz or a narrower band")
    return f0 + df * np.arange(int(m))


def _grid_size(f0, f1, df):
    """Frequencies of the grid f0, f0 + df, ... <= f1 (a float: it may be huge)."""
    return math.floor((f1 - f0) / df + 1e-9) + 1.0


def _step_for(f0, f1, count):
    """The step that puts ``count`` frequencies on f0..f1."""
    return (f1 - f0) / max(count - 1, 1)


def _band_grid(band_hz, df_hz, n, dt):
    """:func:`frequency_grid` for a record of ``n`` samples at ``dt``: refused when the
    record cannot support it.

    Parameters
    ----------
    band_hz : (float, float), Hz
        The band asked for.
    df_hz : float, Hz
        The step.
    n : int
        Samples (the record length is T = n·dt).
    dt : float, s
        Sample interval.

    Returns
    -------
    f_hz : ndarray, Hz

    Raises
    ------
    InputError
        A band above the Nyquist frequency; fewer than
        :data:`MIN_BAND_FREQUENCIES` frequencies; or more than
        :data:`OVERSAMPLED_FREQUENCIES` on a grid finer than 1/(10 T).

    Warns
    -----
    UserWarning
        When the grid's top frequency lies more than 1/T below the band's.
    """
    f0, f1 = _check_band(band_hz)
    df = _check_positive(df_hz, "df_hz")
    n, dt = _check_sizes(n, dt, [f0, f1])
    duration_s = n * dt
    m = _grid_size(f0, f1, df)
    floor = 1.0 / (OVERSAMPLING * duration_s)
    if df < floor * (1 - 1e-9) and m > OVERSAMPLED_FREQUENCIES:
        raise InputError(
            f"df_hz = {df:g} Hz is finer than a tenth of the record's resolution "
            f"1/T = {1.0 / duration_s:.3g} Hz (T = {duration_s:.3g} s): {m:.0f} frequencies "
            f"with no more information than {_grid_size(f0, f1, floor):.0f}; "
            f"use df_hz >= {floor:.3g} Hz")
    if m < MIN_BAND_FREQUENCIES:
        raise InputError(
            f"df_hz = {df:g} Hz leaves {m:.0f} frequencies in the band {f0:g}–{f1:g} Hz; "
            f"an estimate needs at least {MIN_BAND_FREQUENCIES}: use df_hz <= "
            f"{_step_for(f0, f1, MIN_BAND_FREQUENCIES):.3g} Hz or a wider band")
    f = frequency_grid((f0, f1), df)
    res = 1.0 / duration_s
    if f1 - float(f[-1]) > res * (1 + 1e-9):
        warnings.warn(
            f"the band's upper edge {f1:g} Hz falls to {float(f[-1]):g} Hz on the "
            f"df_hz = {df:g} Hz grid from {f0:g} Hz, more than the record's resolution "
            f"1/T = {res:.3g} Hz below it", UserWarning, stacklevel=3)
    return f


def default_band(duration_s, f_max_hz=3.0, *, df_hz=0.02):
    """The paper's analysis band: (2/T, f_max) with 2/T rounded up to the grid.

    With the lower limit 2/T every frequency of the band holds at least two
    full periods in the record (Sec. VI.C).

    Parameters
    ----------
    duration_s : float, s
        Record length T (``Maneuver.duration_s``).
    f_max_hz : float, Hz
        Upper limit (3 Hz in the paper).
    df_hz : float, Hz
        Grid spacing to which 2/T is rounded up.

    Returns
    -------
    (f0_hz, f1_hz) : tuple of float, Hz

    Raises
    ------
    ManeuverError
        When 2/T is not below ``f_max_hz`` (record too short for the band).

    Examples
    --------
    >>> default_band(15.0)
    (0.14, 3.0)
    """
    T = _check_positive(duration_s, "duration_s")
    f1 = _check_positive(f_max_hz, "f_max_hz")
    df = _check_positive(df_hz, "df_hz")
    f0 = math.ceil(2.0 / T / df - 1e-9) * df
    f0 = round(f0, 12)
    if 2.0 / T >= f1:
        raise ManeuverError(
            f"record too short for the band: T = {T:g} s gives 2/T = {2.0 / T:g} Hz, "
            f"not below f_max_hz = {f1:g} Hz")
    if f0 >= f1:
        raise InputError(
            f"df_hz = {df:g} Hz is too coarse for the band 2/T = {2.0 / T:.3g} Hz to "
            f"{f1:g} Hz: 2/T rounded up to the grid is {f0:g} Hz; use df_hz <= "
            f"{_step_for(2.0 / T, f1, MIN_BAND_FREQUENCIES):.3g} Hz")
    if f0 - 2.0 / T > 1.0 / T * (1 + 1e-9):
        warnings.warn(
            f"default band: 2/T = {2.0 / T:.3g} Hz rounded up to the df_hz = {df:g} Hz grid "
            f"is {f0:g} Hz, which drops more than the record's resolution 1/T = "
            f"{1.0 / T:.3g} Hz at the band's low end; df_hz <= {1.0 / T:.3g} Hz keeps it",
            UserWarning, stacklevel=2)
    return (f0, float(f1))


def _check_positive(value, name):
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise InputError(f"{name} must be a number, got {value!r}") from None
    if not np.isfinite(v) or v <= 0:
        raise InputError(f"{name} must be positive and finite, got {value!r}")
    return v


def _check_band(band_hz):
    try:
        f0, f1 = (float(b) for b in band_hz)
    except (TypeError, ValueError):
        raise InputError(f"band_hz must be a pair (f0, f1) in Hz, got {band_hz!r}") from None
    if not (np.isfinite(f0) and np.isfinite(f1)) or f0 < 0 or f1 <= f0:
        raise InputError(f"band_hz must satisfy 0 <= f0 < f1, got {band_hz!r}")
    return f0, f1


def _check_sizes(n, dt, f_hz):
    if int(n) != n or n < _MIN_SAMPLES:
        raise ManeuverError(
            f"a finite Fourier transform needs at least {_MIN_SAMPLES} samples, got {n}")
    dt = _check_positive(dt, "dt")
    nyq = 0.5 / dt
    f = np.asarray(f_hz, dtype=float)
    if f.ndim != 1 or f.size == 0 or not np.all(np.isfinite(f)):
        raise InputError("f_hz must be a non-empty 1-D array of finite values, "
                         f"got shape {f.shape}")
    if f.max() > nyq * (1 + 1e-12) or f.min() < 0:
        raise InputError(
            f"frequencies must lie in [0, Nyquist = {nyq:g} Hz]; got {f.min():g} .. {f.max():g} Hz")
    return int(n), dt


def _time_step(t):
    t = np.asarray(t, dtype=float)
    if t.ndim != 1 or t.size < 2:
        raise ManeuverError(f"t must be a 1-D time vector, got shape {t.shape}", column="t")
    dt = float(np.mean(np.diff(t)))
    if not np.all(np.isfinite(t)) or dt <= 0:
        raise ManeuverError("t must be finite and increasing", column="t")
    dt, bad = first_off_step(t, dt, rtol=SAMPLING_RTOL, atol=SAMPLING_ATOL)
    if bad is not None:
        raise ManeuverError(
            f"time is not uniformly sampled (step {t[bad + 1] - t[bad]:g} s vs mean {dt:g} s)",
            column="t", row=bad + 2)
    return dt


def _uniform_step(f):
    """The step of a uniform grid, or None when ``f`` is not uniform."""
    if f.size == 1:
        return 1.0
    step = (f[-1] - f[0]) / (f.size - 1)
    step, bad = first_off_step(f, step, rtol=0.0,
                               atol=FREQUENCY_RTOL * max(step, abs(f[-1])))
    return step if bad is None else None       # (a non-positive step is never on it)


# -- end-corrected quadrature ----------------------------------------------

def _lagrange_cubic(s):
    """The four cubic Lagrange basis polynomials on nodes 0, 1, 2, 3 at ``s``."""
    s = np.asarray(s, dtype=float)
    return np.stack([
        -(s - 1) * (s - 2) * (s - 3) / 6.0,
        s * (s - 2) * (s - 3) / 2.0,
        -s * (s - 1) * (s - 3) / 2.0,
        s * (s - 1) * (s - 2) / 6.0,
    ])


def _quadrature_weights(theta, rule):
    """Interior factor W(θ) and left-end corrections d_j(θ), j = 0..3.

    With θ = ω·dt the integral is approximated by

        dt · [ W Σ_j x_j e^{-jθj}
               + Σ_{i<4} d_i x_i + e^{-jθM} Σ_{i<4} conj(d_i) x_{M-i} ]

    (M = N-1).  For ``rule="cubic"`` the weights are the exact integrals of
    the piecewise-cubic interpolant of the samples (4-point Lagrange cubic on
    each interval, one-sided at the two end intervals) times e^{-jωt}:
    W(θ) is the transform of the interior interpolation kernel, the d_j
    correct the first and last three intervals.  They are evaluated by
    12-point Gauss-Legendre quadrature on each unit interval, which is
    exact to rounding for |θ| <= π and has no small-θ cancellation.
    """
    theta = np.asarray(theta, dtype=float)
    if rule == "none":
        return np.ones_like(theta, dtype=complex), np.zeros(theta.shape + (4,), complex)
    if rule == "linear":
        return _linear_weights(theta)
    if rule == "trapezoid":
        d = np.zeros(theta.shape + (4,), complex)
        d[..., 0] = -0.5
        return np.ones_like(theta, dtype=complex), d
    if rule != "cubic":
        raise InputError(f"end_correction must be one of {END_CORRECTIONS}, got {rule!r}")
    u, gw = _GL_NODES, _GL_WEIGHTS
    E = np.exp(-1j * theta[..., None] * u) * gw                  # (..., q)
    g = np.einsum("iq,...q->...i", _lagrange_cubic(u + 1.0), E)  # interior interval
    h = np.einsum("iq,...q->...i", _lagrange_cubic(u), E)        # first interval
    ph = lambda k: np.exp(-1j * theta * k)                       # noqa: E731
    W = sum(ph(1 - i) * g[..., i] for i in range(4))
    d = np.empty(theta.shape + (4,), complex)
    for j in range(4):
        c = h[..., j].copy()
        for k in range(max(1, j - 2), j + 2):
            c += ph(k) * g[..., j - k + 1]
        d[..., j] = c - ph(j) * W
    return W, d


def _linear_weights(theta):
    """W(θ) and d_j(θ) of the exact integral of the piecewise-linear interpolant.

    Sample ``j`` carries the hat function on ``[j-1, j+1]``; its integral
    with ``e^{-jθs}`` is ``W = 2 Re h`` with ``h = ∫_0^1 (1 − s) e^{-jθs} ds``
    (``W = sinc²(θ/2)``); the first sample keeps only the half ``h`` (so
    ``d_0 = h − W``, ``d_1..3 = 0``), the last the conjugate half.  The
    same samples read as linear between them, a first-order hold (tdoe's
    and fem's ``hold="foh"``), instead of the cubic of ``"cubic"``.
    """
    h = (np.exp(-1j * theta[..., None] * _GL_NODES) * (_GL_WEIGHTS * (1.0 - _GL_NODES))).sum(-1)
    W = (2.0 * h.real).astype(complex)
    d = np.zeros(theta.shape + (4,), complex)
    d[..., 0] = h - W
    return W, d


#: Largest DFT matrix formed [complex elements, 16 bytes each]; beyond it the
#: phase is factored (:func:`_direct_dft`).
_DFT_MATRIX_ELEMENTS = 4_000_000
_DFT_TABLES = BoundedCache(4)


def _dft_tables(theta, n):
    """The DFT matrix ``e^{-jθ_k j}`` as (n, F), or for a large F·n the factored tables.

    Remembered for the last few grids (a campaign reuses one).  The factored form
    is ``R[r, k] = e^{-jθ_k r}`` (B, F) and ``P[q, k] = e^{-jθ_k qB}`` (Q, F) with
    ``B ≈ √n``, ``B·Q ≥ n``.
    """
    def build():
        if theta.size * n <= _DFT_MATRIX_ELEMENTS:
            # stored (n, F), C-contiguous: its float view (n, 2F) serves real data
            return (np.exp(-1j * np.outer(np.arange(n), theta)),)
        B = max(1, math.isqrt(n - 1) + 1)
        Q = -(-n // B)
        return (np.exp(-1j * np.outer(np.arange(B), theta)),
                np.exp(-1j * np.outer(np.arange(Q) * B, theta)))
    return _DFT_TABLES.get((n, theta.size, theta.tobytes()), build)


def _direct_dft(x, theta, n, bins=False):
    """``Σ_j x_j e^{-jθ_k j}`` over the last axis of ``x``, for every θ_k.

    ``bins`` is :func:`_fft_bins` of ``(theta, n)`` when the caller has it
    (False: found here).

    The definition of the transform at the chosen frequencies, O(F·n) (cheaper
    than a chirp-z transform for F up to a few hundred, and free of
    scipy.signal's import; SIDPAC's ``fint`` sums directly too), written by
    hand: one (…, n) × (n, F) matrix product.  When the F × n matrix would be
    large (long records with many frequencies) the phase is split as
    ``e^{-jθ(qB + r)} = e^{-jθqB} e^{-jθr}``, ``B ≈ √n``: one (…, Q, B) × (B, F)
    product and a weighted sum over ``q``, F (B + Q) exponentials instead of
    F·n and no F × n matrix.

    When the frequencies are whole multiples of one step that divides the
    sampling rate a whole number of times (the default bands: multiples of
    0.02 Hz at 100 Hz or 32 Hz), the same sums are bins of one zero-padded
    (or, for records longer than the period, folded) real FFT,
    :func:`numpy.fft.rfft`: O(N' log N') instead of O(F·n) and no table
    (:func:`_fft_bins`).  The two agree to rounding (tests/test_fast_paths.py).
    """
    bins = _fft_bins(theta, n) if bins is False else bins
    if bins is not None:
        return _fft_dft(x, n, *bins)
    tables = _dft_tables(theta, n)
    if len(tables) == 1:
        E = tables[0]
        if not np.iscomplexobj(x):
            # real samples: one real BLAS product with the (re, im) pairs of the
            # matrix side by side (numpy's mixed real-complex matmul does not use BLAS)
            return (np.ascontiguousarray(x, dtype=float) @ E.view(float)).view(complex)
        return x @ E
    R, P = tables
    B, Q = R.shape[0], P.shape[0]
    pad = Q * B - n
    if pad:
        x = np.concatenate([x, np.zeros(x.shape[:-1] + (pad,), x.dtype)], axis=-1)
    Y = x.reshape(x.shape[:-1] + (Q, B)) @ R                  # (..., Q, F)
    return np.einsum("...qf,qf->...f", Y, P)


#: Relative tolerance for frequencies to count as whole FFT bins.
_BIN_TOL = 1e-9


def _fft_bins(theta, n):
    """``(N', bins)`` with ``θ_k = 2π bins_k / N'`` exactly to rounding, or None.

    None when the frequencies are not whole multiples of one FFT bin, when
    ``N'`` would be more than 2^22, or when the FFT would cost more than the
    direct sum (``N' log₂ N'`` against ``F·n``).
    """
    if theta.size < 2:
        return None
    step = float(theta[1] - theta[0])
    if not step > 0:
        return None
    period = 2 * math.pi / step
    size = int(round(period))
    if size < 2 or size > 2 ** 22 or abs(period - size) > _BIN_TOL * period:
        return None
    k = theta * (size / (2 * math.pi))
    bins = np.rint(k)
    if np.abs(k - bins).max() > _BIN_TOL * size or bins[0] < 0 or bins[-1] > size // 2:
        return None
    if size * math.log2(size) > theta.size * n:
        return None
    return size, bins.astype(np.intp)


def _fft_dft(x, n, size, bins):
    """``Σ_j x_j e^{-j2π b j / N'}`` at the bins ``b``: one real or complex FFT of length N'.

    ``e^{-j2π b j / N'}`` has period N' in ``j``, so a record longer than N' is
    folded first (its segments of N' samples summed).
    """
    x = np.asarray(x)
    if n > size:
        q = -(-n // size)
        pad = q * size - n
        if pad:
            x = np.concatenate([x, np.zeros(x.shape[:-1] + (pad,), x.dtype)], axis=-1)
        x = x.reshape(x.shape[:-1] + (q, size)).sum(axis=-2)
    if np.iscomplexobj(x):
        return np.fft.fft(x, size, axis=-1)[..., bins]
    return np.fft.rfft(x, size, axis=-1)[..., bins]


_WEIGHTS = BoundedCache(16)


def _cached_weights(theta, rule):
    """:func:`_quadrature_weights`, remembered (read-only) for the last few grids."""
    return _WEIGHTS.get((rule, theta.size, theta.tobytes()),
                        lambda: _quadrature_weights(theta, rule))


def _end_table(theta, n, rule):
    """The end corrections as one table, and the FFT bins, for records of ``n`` samples.

    Returns ``(index, E, bins, endphase)``: the samples ``x_0..x_3,
    x_M..x_{M-3}`` (``M = n - 1``) by ``index``, whose product with ``E`` (8,
    F) is ``Σ_{i<4} d_ki x_i + e^{-jθ_k M} Σ_{i<4} conj(d_ki) x_{M-i}``;
    ``bins`` is :func:`_fft_bins` (or None); ``endphase`` is ``e^{-jθ_k M}``.
    Remembered (read-only) for the last few grids.
    """
    def build():
        W, d = _cached_weights(theta, rule)
        endphase = np.exp(-1j * theta * (n - 1))
        E = np.concatenate([d.T, endphase * np.conj(d).T])          # (8, F)
        index = np.r_[0:4, n - 1 - np.arange(4)]
        endphase.flags.writeable = False
        return index, E, _fft_bins(theta, n), endphase
    return _WEIGHTS.get(("ends", rule, n, theta.size, theta.tobytes()), build)


class FourierTransform:
    """Finite Fourier transform on a frequency band, with its set-up cached.

    Computes, for records of ``n`` samples at interval ``dt``,

    .. math:: \\tilde x(f_k) = \\int_{t_0}^{t_0 + (n-1)dt} x(t) e^{-j 2\\pi f_k (t-t_0)} dt

    on ``f_k = band_hz[0] + k·df_hz`` up to ``band_hz[1]``.  The sum is
    evaluated directly (a matrix product with ``e^{-jθ_k j}``, the matrix
    remembered for the last few grids); the end
    correction (``"cubic"`` by default) makes it an accurate integral.

    Parameters
    ----------
    n : int
        Samples per record (at least 8).
    dt : float, s
        Sample interval.
    band_hz : (float, float), Hz
        Lowest and highest frequency (see :func:`default_band`).
    df_hz : float, Hz
        Frequency resolution (0.02 Hz in the paper).  The band must hold at
        least :data:`MIN_BAND_FREQUENCIES` and at most
        :data:`MAX_BAND_FREQUENCIES` frequencies, and at most 1000 on a grid
        finer than 1/(10 T), T = n·dt (:class:`~sidlib.exceptions.InputError`
        otherwise, saying the df that works).
    end_correction : {"cubic", "linear", "trapezoid", "none"}
        ``"cubic"``: exact integral of the piecewise-cubic interpolant
        (error O(dt^4) for smooth records); ``"linear"``: exact integral of
        the piecewise-linear interpolant (the samples read as a first-order
        hold); ``"trapezoid"``: trapezoid rule;
        ``"none"``: ``dt`` times the plain discrete sum (the DFT
        approximation, error O(dt) when the record does not end at zero).

    Attributes
    ----------
    f_hz : ndarray, Hz
        The frequencies.
    omega_rad_s : ndarray, rad/s
        The same in rad/s.
    n, dt, band_hz, df_hz, end_correction
        As given.

    Notes
    -----
    Implements the finite Fourier transform of Sec. VI.C (the paper uses a
    chirp-z transform; the direct sum gives the same numbers at O(F·N)); the
    end correction follows the cubic scheme of Numerical Recipes Sec. 13.9, in
    the spirit of SIDPAC's ``fint`` (which applies third-order Filon-type
    end corrections to the sum) [1]_.  The phase is referred to the
    first sample.

    References
    ----------
    .. [1] Morelli, E. A., "System Identification Programs for Aircraft
       (SIDPAC)", AIAA 2002-4704.

    Examples
    --------
    The transform of x = e^{-t} over 0..10 s at 1 Hz against the closed form
    (1 - e^{-(1+jω)T}) / (1 + jω):

    >>> import numpy as np
    >>> t = np.arange(0, 10.0001, 0.01)
    >>> ft = FourierTransform(t.size, 0.01, f_hz=[1.0])
    >>> s = 1 + 2j * np.pi * 1.0
    >>> bool(abs(ft(np.exp(-t))[0] - (1 - np.exp(-s * 10)) / s) < 1e-9)
    True
    """

    def __init__(self, n, dt, *, band_hz=None, df_hz=0.02, f_hz=None,
                 end_correction="cubic"):
        if (band_hz is None) == (f_hz is None):
            raise InputError("give exactly one of band_hz or f_hz")
        if f_hz is None:
            f = _band_grid(band_hz, df_hz, n, dt)
        else:
            f = np.asarray(f_hz, float).ravel()
        self.n, self.dt = _check_sizes(n, dt, f)
        if end_correction not in END_CORRECTIONS:
            raise InputError(f"end_correction must be one of {END_CORRECTIONS}, "
                             f"got {end_correction!r}")
        self.end_correction = end_correction
        self.f_hz = f
        self.omega_rad_s = 2 * np.pi * f
        self.band_hz = (float(f[0]), float(f[-1]))
        self.df_hz = float(df_hz) if f_hz is None else _uniform_step(f)
        theta = self.omega_rad_s * self.dt
        self._W, self._d = _cached_weights(theta, end_correction)
        self._ends, self._E, self._bins, self._endphase = _end_table(theta, self.n,
                                                                     end_correction)
        self._theta = theta

    def __repr__(self):
        return (f"FourierTransform(n={self.n}, dt={self.dt:g}, band_hz=({self.band_hz[0]:g}, "
                f"{self.band_hz[1]:g}), {self.f_hz.size} frequencies, "
                f"end_correction={self.end_correction!r})")

    @property
    def quadrature_weights(self):
        """The weights of the end-corrected sum, per frequency.

        The transform is ``X_k = dt [W_k Σ_n x_n e^{-jθ_k n} + Σ_{i<4} d_ki
        x_i + e^{-jθ_k M} Σ_{i<4} conj(d_ki) x_{M-i}]`` with ``θ_k = ω_k
        dt`` and ``M = n - 1``: sample ``n`` enters with the weight ``w_kn =
        W_k e^{-jθ_k n}`` plus the end corrections on the first and last
        four samples (what the covariance of transformed noise needs, see
        :func:`sidlib.estimation.common.noise_kernel`).

        Returns
        -------
        W : complex ndarray (n_freq,)
            Interior factor.
        d : complex ndarray (n_freq, 4)
            Corrections of the first four samples (their conjugates, times
            ``e^{-jθ_k M}``, correct the last four).
        """
        return self._W.copy(), self._d.copy()

    @property
    def end_phase(self):
        """``e^{-jω_k (n-1) dt}``: the phase of the record's last sample, per frequency.

        Returns
        -------
        complex ndarray (n_freq,)
            Read-only (shared with the transform's cached tables).
        """
        return self._endphase

    def rule_change(self, X, x, rule):
        """How ``X``, this transform of ``x``, changes when ``x`` is integrated with another rule.

        The rules differ only in the weights ``W`` and the end corrections
        applied to the same plain sum (:attr:`quadrature_weights`), so the
        sum is recovered from ``X`` (``W`` of the cubic rule is at least
        0.43 up to Nyquist, the others' 1) and reweighted: the change is ``r X + c``
        (:meth:`rule_change_parts`), a few vector operations, no second
        transform.

        Parameters
        ----------
        X : complex ndarray (..., n_freq)
            This transform of ``x`` (frequency last), units of x times s.
        x : ndarray (..., n)
            The samples (time last); only the first and last four are read.
        rule : {"cubic", "linear", "trapezoid", "none"}
            The other rule.

        Returns
        -------
        complex ndarray (..., n_freq)
            The transform under ``rule`` minus ``X``, units of x times s.
        """
        r, c = self.rule_change_parts(x, rule)
        return r * X + c

    def rule_change_parts(self, x, rule):
        """The change of the transform under another rule as ``r X + c`` (:meth:`rule_change`).

        ``r = W'/W − 1`` per frequency, the same for every record, and ``c``
        from the first and last four samples alone (zero for a record at
        zero at both ends).

        Parameters
        ----------
        x : ndarray (..., n)
            The samples (time last).
        rule : {"cubic", "linear", "trapezoid", "none"}
            The other rule.

        Returns
        -------
        r : complex ndarray (n_freq,)
            Read-only (cached with the grid).
        c : complex ndarray (..., n_freq)
            Units of x times s.
        """
        if rule not in END_CORRECTIONS:
            raise InputError(f"rule must be one of {END_CORRECTIONS}, got {rule!r}")
        theta, n, own, E = self._theta, self.n, self.end_correction, self._E

        def build():
            W2 = _cached_weights(theta, rule)[0]
            E2 = _end_table(theta, n, rule)[1]
            r = W2 / self._W - 1.0
            G = (E2 - E) - E * r                # the ends' part of X removed, theirs added
            return r, G
        r, G = _WEIGHTS.get(("rule", own, rule, n, theta.size, theta.tobytes()), build)
        return r, (self.dt * np.asarray(x)[..., self._ends]) @ G

    def dft_sum(self, x, axis=-1):
        """The plain sum Σ_j x_j e^{-jω_k j dt} (no dt, no end correction)."""
        x = np.asarray(x)
        last = axis == -1 or axis == x.ndim - 1       # the usual case: no axis moved
        if not last:
            x = np.moveaxis(x, axis, -1)
        if x.shape[-1] != self.n:
            raise InputError(f"x has {x.shape[-1]} samples along axis {axis}, "
                             f"this transform was set up for n = {self.n}")
        S = _direct_dft(x, self._theta, self.n, self._bins)
        return S if last else np.moveaxis(S, -1, axis)

    def __call__(self, x, axis=-1):
        """Transform ``x`` (time along ``axis``); returns units of x times s.

        Parameters
        ----------
        x : array_like
            Real or complex samples, ``n`` along ``axis``.
        axis : int
            Time axis; in the result it is the frequency axis.

        Returns
        -------
        X : complex ndarray
        """
        x = np.asarray(x)
        last = axis == -1 or axis == x.ndim - 1
        if not last:
            x = np.moveaxis(x, axis, -1)
        if not np.all(np.isfinite(x)):
            raise InputError("x contains NaN or Inf")
        S = self.dft_sum(x, axis=-1)
        # the end corrections of the first and last four samples: one (…, 8) x (8, F) product
        X = self.dt * (self._W * S + x[..., self._ends] @ self._E)
        return X if last else np.moveaxis(X, -1, axis)


def fourier_transform(x, t, *, band_hz=None, df_hz=0.02, f_hz=None, axis=-1,
                      end_correction="cubic"):
    """Finite Fourier transform of a sampled record on a frequency band.

    Parameters
    ----------
    x : array_like
        Samples, uniformly spaced in time along ``axis``.
    t : array_like, s
        Sample times (1-D, uniform); only ``t[1]-t[0]`` and the count matter,
        the phase is referred to ``t[0]``.
    band_hz : (float, float), Hz, optional
        Band; default :func:`default_band` of the record length ``N·dt``.
    df_hz : float, Hz
        Frequency resolution of the band grid.
    f_hz : array_like, Hz, optional
        Explicit frequencies instead of a band (any set; the sum is direct).
    axis : int
        Time axis of ``x``.
    end_correction : {"cubic", "trapezoid", "none"}
        See :class:`FourierTransform`.

    Returns
    -------
    f_hz : ndarray, Hz
    X : complex ndarray
        Units of ``x`` times s; the frequency axis replaces ``axis``.

    Raises
    ------
    ManeuverError
        Non-uniform time, fewer than 8 samples, or a record too short for
        the default band.
    ValueError
        A bad band, resolution or frequency set (the value is named).

    Examples
    --------
    A unit rectangular pulse of 1 s has |X(0.5 Hz)| = 2/π s:

    >>> import numpy as np
    >>> t = np.arange(0, 4.0001, 0.01)
    >>> x = ((t >= 1) & (t <= 2)).astype(float)
    >>> f, X = fourier_transform(x, t, f_hz=[0.5])
    >>> round(float(abs(X[0])), 3)
    0.637
    """
    dt = _time_step(t)
    x = np.asarray(x)
    n = x.shape[axis]
    if len(t) != n:
        raise InputError(f"t has {len(t)} samples but x has {n} along axis {axis}")
    if f_hz is None and band_hz is None:
        band_hz = default_band(n * dt, df_hz=df_hz)
    ft = FourierTransform(n, dt, band_hz=band_hz if f_hz is None else None,
                          df_hz=df_hz, f_hz=f_hz, end_correction=end_correction)
    return ft.f_hz, ft(x, axis=axis)


# -- Fourier sine series ---------------------------------------------------

def _endpoint_line(x, x0, xM):
    M = x.shape[-1] - 1
    s = np.arange(M + 1) / M
    return x0[..., None] + (xM - x0)[..., None] * s


def _scipy_fft():
    """scipy.fft, imported on first use (the sine series and the smoother only)."""
    import scipy.fft  # pulls in scipy.special (~0.3 s); the band transform never needs it
    return scipy.fft


def _sine_coefficients(g):
    """b_k, k = 1..M-1, with g_j = Σ_k b_k sin(π k j / M) for j = 0..M."""
    M = g.shape[-1] - 1
    return _scipy_fft().dst(g[..., 1:M], type=1, axis=-1) / M


def fourier_sine_coefficients(x, t, *, n_max=None, axis=-1):
    """Fourier sine-series coefficients of a record detrended by its end points.

    The record minus the straight line through its first and last samples
    vanishes at both ends; reflected about the origin it is odd and periodic
    over 2T', so it is represented exactly by the sine series
    g_j = Σ_k b_k sin(π k j / M), j = 0..M (a type-I discrete sine
    transform).  Coefficient k has frequency k / (2 M dt) Hz.  This is the
    plot of Fig. 6 of the paper: rigid-body content at low frequency, a
    flat noise floor, structural vibration as a bump.

    Parameters
    ----------
    x : array_like
        Samples along ``axis``.
    t : array_like, s
        Uniform sample times.
    n_max : int, optional
        Keep only the first ``n_max`` coefficients.
    axis : int
        Time axis of ``x``.

    Returns
    -------
    f_hz : ndarray, Hz
        Frequencies of the coefficients, k / (2 (N-1) dt), k = 1..
    b_k : ndarray
        Coefficients in the units of ``x``; the coefficient axis replaces
        ``axis``.  For white noise of standard deviation σ,
        E[b_k²] = 2σ²/(N-1).

    Examples
    --------
    >>> import numpy as np
    >>> t = np.arange(0, 2.0001, 0.01)
    >>> f, b = fourier_sine_coefficients(np.sin(np.pi * 3 * t / 2.0), t)
    >>> round(float(f[2]), 3), round(float(b[2]), 6)
    (0.75, 1.0)
    """
    dt = _time_step(t)
    x = np.moveaxis(np.asarray(x, dtype=float), axis, -1)
    if x.shape[-1] != len(t):
        raise InputError(f"t has {len(t)} samples but x has {x.shape[-1]}")
    if x.shape[-1] < _MIN_SAMPLES:
        raise ManeuverError(f"need at least {_MIN_SAMPLES} samples, got {x.shape[-1]}")
    M = x.shape[-1] - 1
    g = x - _endpoint_line(x, x[..., 0], x[..., -1])
    b = _sine_coefficients(g)
    f = np.arange(1, M) / (2.0 * M * dt)
    if n_max is not None:
        if int(n_max) < 1:
            raise InputError(f"n_max must be a positive integer, got {n_max!r}")
        b, f = b[..., :int(n_max)], f[:int(n_max)]
    return f, np.moveaxis(b, -1, axis)


# -- optimal Fourier smoothing ----------------------------------------------

_MEDIAN_CHI2_1 = 0.454936423119572   # median of a chi-square variable with 1 dof
_SIGNAL_THRESHOLD = 10.0  # P_k / N^2 that marks certain signal (false alarm ~1e-9)


@dataclass(frozen=True)
class SmoothResult:
    """Result of :func:`smooth` (behaves as the smoothed array in numpy).

    Attributes
    ----------
    x : ndarray
        Smoothed record (same shape and units as the input).
    noise_std : float or ndarray
        Estimated standard deviation of the white measurement noise, units
        of x (one per record along the leading axes).
    cutoff_hz : float or ndarray, Hz
        Highest frequency passed by the filter (with a non-zero weight).
    f_hz : ndarray, Hz
        Frequencies of the sine-series coefficients.
    b_k : ndarray
        Sine-series coefficients of the detrended input.
    weights : ndarray
        Wiener filter weights applied to ``b_k`` (0..1).
    dt : float, s
        Sample interval.
    end_values : (ndarray, ndarray)
        First and last values of the end-point line that was removed
        (locally fitted when ``smooth_ends``), units of x.
    """

    x: np.ndarray
    noise_std: np.ndarray | float
    cutoff_hz: np.ndarray | float
    f_hz: np.ndarray
    b_k: np.ndarray
    weights: np.ndarray
    dt: float
    end_values: tuple = field(default=(), repr=False)

    def __array__(self, dtype=None, copy=None):
        return np.asarray(self.x, dtype=dtype)

    def derivative(self):
        """Time derivative of the smoothed record, units of x per s.

        Differentiates the smoothed sine series term by term (and the end
        point line), so no finite differences of noisy data are taken.
        """
        x0, xM = self.end_values
        M = self.b_k.shape[-1] + 1
        T = M * self.dt
        c = self.weights * self.b_k * (np.pi * np.arange(1, M) / T)
        padded = np.concatenate([np.zeros(c.shape[:-1] + (1,)), c,
                                 np.zeros(c.shape[:-1] + (1,))], axis=-1)
        series = _scipy_fft().dct(padded, type=1, axis=-1) / 2.0
        return series + ((xM - x0) / T)[..., None]


def _noise_power(b, f, band):
    sel = (f >= band[0]) & (f <= band[1])
    if np.count_nonzero(sel) < 8:
        raise InputError(f"noise_band_hz {band} holds fewer than 8 sine coefficients")
    b2 = b[..., sel] ** 2
    rough = np.median(b2, axis=-1) / _MEDIAN_CHI2_1
    # mean of the coefficients not far above the floor (vibration peaks out):
    # as robust as the median, three times as efficient
    keep = b2 <= 20.0 * rough
    return np.sum(np.where(keep, b2, 0.0), axis=-1) / np.maximum(np.sum(keep, axis=-1), 1)


def _power_cutoff(w, P, N2, f, fraction=0.99):
    """Frequency below which ``fraction`` of the passed signal power lies."""
    S2 = w * np.maximum(P - N2, 0.0)
    c = np.cumsum(S2)
    if c[-1] <= 0:
        return f[0]
    return f[min(int(np.searchsorted(c, fraction * c[-1])), f.size - 1)]


def _end_value(x, L):
    """Value at sample 0 of a least-squares quadratic over the first L samples."""
    s = np.arange(L, dtype=float)
    V = np.vander(s, 3)
    coef, *_ = np.linalg.lstsq(V, x[:L], rcond=None)
    return coef[-1]


def _moving_mean(x, size):
    """Mean over ``size`` (odd) neighbours along the last axis, ends repeated.

    ``scipy.ndimage.uniform_filter1d(x, size, mode="nearest")`` to rounding;
    a sum of shifted slices (no running sum, whose cancellation would lose
    the small values of a spectrum with a large dynamic range), and no
    scipy.ndimage import (~0.2 s) for five additions.

    >>> _moving_mean(np.array([0.0, 0.0, 5.0, 0.0, 0.0]), 5).tolist()
    [1.0, 1.0, 1.0, 1.0, 1.0]
    """
    h = size // 2
    p = np.pad(x, [(0, 0)] * (x.ndim - 1) + [(h, h)], mode="edge")
    n = x.shape[-1]
    total = p[..., :n].copy()
    for j in range(1, size):
        total += p[..., j:j + n]
    return total / size


def _smooth_1d(x, dt, f_max_hz, noise_band_hz, smooth_ends):
    n = x.size
    M = n - 1
    f = np.arange(1, M) / (2.0 * M * dt)
    nyq = 0.5 / dt
    band = (0.5 * nyq, nyq) if noise_band_hz is None else noise_band_hz

    def pass_(x0, xM):
        b = _sine_coefficients(x - _endpoint_line(x, np.asarray(x0), np.asarray(xM)))
        N2 = float(_noise_power(b, f, band))
        P = _moving_mean(b ** 2, 5)
        w = np.clip(1.0 - N2 / np.maximum(P, 1e-300), 0.0, 1.0)
        strong = np.flatnonzero(P > _SIGNAL_THRESHOLD * N2)
        w[(strong[-1] + 1) if strong.size else 0:] = 0.0
        if f_max_hz is not None:
            w[f > f_max_hz] = 0.0
        return b, N2, P, w

    x0, xM = x[0], x[-1]
    b, N2, P, w = pass_(x0, xM)
    if smooth_ends:
        fc = _power_cutoff(w, P, N2, f, 0.99)
        L = int(np.clip(round(0.25 / (fc * dt)), 5, max(5, n // 4)))
        x0 = _end_value(x, L)
        xM = _end_value(x[::-1], L)
        b, N2, P, w = pass_(x0, xM)
    passed = np.flatnonzero(w > 0)
    kc = int(passed[-1]) + 1 if passed.size else 0
    xs = _endpoint_line(x, np.asarray(x0), np.asarray(xM))
    series = np.zeros(n)
    series[1:M] = _scipy_fft().idst(w * b * M, type=1)
    xs = xs + series
    sigma = math.sqrt(M * N2 / 2.0)
    cutoff = float(f[kc - 1]) if kc > 0 else 0.0
    return xs, sigma, cutoff, b, w, x0, xM


def smooth(x, dt, *, f_max_hz=None, noise_band_hz=None, smooth_ends=True, axis=-1):
    """Optimal Fourier (Wiener) smoothing of a noisy record, with noise estimate.

    Steps (after Morelli 1995, ref. 25 of the paper):

    1. remove the straight line through the end points, so the remainder is
       zero at both ends and its odd periodic extension is continuous;
    2. expand it in a Fourier sine series (:func:`fourier_sine_coefficients`);
    3. estimate the white-noise floor N² of the coefficients from the high
       frequencies (a mean that ignores coefficients 20 times above the
       median level, so a vibration peak does not bias it), and the
       signal power from the data as S_k² = max(P_k − N², 0), P_k being
       b_k² averaged over five neighbouring coefficients;
    4. weight each coefficient by the Wiener factor S_k²/(S_k² + N²) =
       1 − N²/P_k up to the cut-off frequency -- the last frequency at which
       P_k exceeds 10 N², a level pure noise reaches with a probability of
       about 1e-9 -- and by zero above it and above ``f_max_hz``;
    5. sum the weighted series and add back the end-point line.

    The end points themselves are noisy; with ``smooth_ends`` they are
    replaced by a local quadratic least-squares fit over a quarter period of
    the frequency holding 99 % of the passed signal power, before the final
    pass (SIDPAC's ``smoo`` low-pass
    filters its end points for the same reason).

    The noise standard deviation follows from E[b_k²] = 2σ²/(N−1) for white
    noise.

    Parameters
    ----------
    x : array_like
        Samples along ``axis``; several records may be stacked on the other
        axes.
    dt : float, s
        Sample interval.
    f_max_hz : float, Hz, optional
        Pass nothing above this frequency (e.g. 3 Hz to keep only the
        rigid-body band and drop the 8 Hz rig vibration).
    noise_band_hz : (float, float), Hz, optional
        Band holding only noise; default the upper half, Nyquist/2..Nyquist.
    smooth_ends : bool
        Estimate the end points by a local fit instead of taking the raw
        (noisy) samples.
    axis : int
        Time axis.

    Returns
    -------
    SmoothResult
        ``.x`` the smoothed record, ``.noise_std`` (units of x), ``.weights``,
        ``.cutoff_hz``...; ``np.asarray(result)`` is the smoothed record.

    Notes
    -----
    Morelli models the signal part of |b_k| parametrically; here the signal
    power is taken from the locally averaged coefficients themselves (a
    non-parametric Wiener filter), which needs no user-selected cut-off.
    The ideas follow SIDPAC's ``smoo``/``wnfilt``/``compzs``; no code is
    taken from it.

    Examples
    --------
    >>> import numpy as np
    >>> rng = np.random.default_rng(0)
    >>> t = np.arange(0, 20, 0.01)
    >>> s = np.sin(2 * np.pi * 0.5 * t) + 0.5 * np.sin(2 * np.pi * 1.3 * t)
    >>> res = smooth(s + 0.05 * rng.standard_normal(t.size), 0.01)
    >>> round(float(res.noise_std), 2)
    0.05
    >>> bool(np.std(res.x - s) < 0.015)
    True
    """
    dt = _check_positive(dt, "dt")
    x = np.moveaxis(np.asarray(x, dtype=float), axis, -1)
    if x.shape[-1] < 32:
        raise ManeuverError(f"smoothing needs at least 32 samples, got {x.shape[-1]}")
    if not np.all(np.isfinite(x)):
        raise InputError("x contains NaN or Inf")
    if noise_band_hz is not None:
        noise_band_hz = _check_band(noise_band_hz)
    if f_max_hz is not None:
        f_max_hz = _check_positive(f_max_hz, "f_max_hz")
    flat = x.reshape(-1, x.shape[-1])
    out = [_smooth_1d(row, dt, f_max_hz, noise_band_hz, smooth_ends)
           for row in flat]
    shape = x.shape[:-1]

    def stack(i, tail=True):
        arr = np.array([o[i] for o in out])
        return arr.reshape(shape + arr.shape[1:]) if tail else arr.reshape(shape)

    xs = np.moveaxis(stack(0), -1, axis)
    sig, cut = stack(1, False), stack(2, False)
    M = x.shape[-1] - 1
    return SmoothResult(
        x=xs,
        noise_std=float(sig) if sig.ndim == 0 else sig,
        cutoff_hz=float(cut) if cut.ndim == 0 else cut,
        f_hz=np.arange(1, M) / (2.0 * M * dt),
        b_k=stack(3), weights=stack(4), dt=dt,
        end_values=(stack(5, False), stack(6, False)),
    )


def derivative(x, dt, *, smooth=True, axis=-1, **smooth_kw):
    """Numerical time derivative, by default of the optimally smoothed record.

    Parameters
    ----------
    x : array_like
        Samples along ``axis``.
    dt : float, s
        Sample interval.
    smooth : bool
        True: differentiate the Fourier-smoothed series term by term
        (:func:`smooth`); False: second-order central differences
        (:func:`numpy.gradient`), which amplify noise by about 0.7/dt.
    axis : int
        Time axis.
    **smooth_kw
        Passed to :func:`smooth` (``f_max_hz``, ``noise_band_hz``...).

    Returns
    -------
    ndarray
        Units of x per second.

    Examples
    --------
    >>> import numpy as np
    >>> rng = np.random.default_rng(1)
    >>> t = np.arange(0, 20, 0.01)
    >>> x = np.sin(2 * np.pi * 0.4 * t) + 0.01 * rng.standard_normal(t.size)
    >>> err = derivative(x, 0.01) - 2 * np.pi * 0.4 * np.cos(2 * np.pi * 0.4 * t)
    >>> bool(np.std(err[50:-50]) < 0.05)
    True
    """
    dt = _check_positive(dt, "dt")
    if not smooth:
        return np.gradient(np.asarray(x, dtype=float), dt, axis=axis)
    res = _smooth_module_fn(x, dt, axis=axis, **smooth_kw)
    return np.moveaxis(res.derivative(), -1, axis)


_smooth_module_fn = smooth
