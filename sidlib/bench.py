"""Bench tests of a servo actuator: sweeps, frequency response, fit, rate limit.

The paper characterised the elevator, rudder and aileron servos on the bench
(Sec. VI.C, Eq. 13) before any tunnel run: repeated frequency sweeps of a
servo in isolation (:func:`bench_sweep`), a frequency response estimate with
coherence averaged over segments and repeats
(:func:`frequency_response_estimate`), a coherence-weighted fit of ``wn`` and
``zeta`` (:func:`fit_servo`, a :class:`ServoFit`) and the rate limit seen in
a large-amplitude sweep (:func:`measured_rate_limit`).  The servo model itself
is :mod:`sidlib.actuator`.

Units: commands and deflections in rad (SI, as everywhere inside sidlib),
limits in deg and deg/s, frequencies in Hz or rad/s as their names say.

References
----------
.. [1] Pattinson, Lowenberg and Goman, "Characterizing stability and control
   of subscale aircraft from wind-tunnel dynamic motion", Eq. 13, Sec. VI.C.
.. [2] Bendat and Piersol, *Random Data*, 4th ed., Wiley 2010, ch. 9
   (frequency response and coherence estimates and their random errors).
.. [3] Tischler and Remple, *Aircraft and Rotorcraft System Identification*,
   2nd ed., AIAA 2012 (coherence-weighted transfer-function fits).
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass, field
from typing import Sequence

import numpy as np
import pandas as pd
import scipy.optimize
import scipy.signal

from .actuator import Servo
from .exceptions import (EstimationError, FitWarning, IdentifiabilityWarning, InputError,
                         ManeuverError, ModelError, RecordWarning)
from .io import SURFACE_COLUMNS, Maneuver
from .results import FitResult, json_number, with_fit_fields_doc

__all__ = [
    "bench_sweep",
    "bench_signals",
    "frequency_response_estimate",
    "FrequencyResponseEstimate",
    "fit_servo",
    "ServoFit",
    "measured_rate_limit",
    "RateLimitEstimate",
    "servo_document",
    "bench_surfaces",
]


def bench_sweep(servo: Servo, *, f0_hz: float = 0.1,
                f1_hz: float = 10.0, duration_s: float = 60.0,
                amplitude_deg: float = 5.0, sample_rate_hz: float = 100.0,
                noise_deg: float = 0.05, seed: int = 0, repeats: int = 3,
                method: str = "logarithmic", delay_s: float = 0.0,
                quiet_s: float = 1.0, surface: str = "eta",
                oversample: int = 10) -> list:
    """Simulate repeated frequency-sweep bench runs of a servo in isolation.

    Parameters
    ----------
    servo : Servo
        The servo on the bench (the truth), limits included.  Required: the
        paper's is :data:`~sidlib.actuator.PAPER_SERVO`, yours is yours.
    f0_hz, f1_hz : float, default 0.1, 10.0
        Start and end frequency of the sweep [Hz].
    duration_s : float, default 60.0
        Length of the sweep [s]; each run is ``duration_s + 2 quiet_s`` long.
    amplitude_deg : float, default 5.0
        Command amplitude [deg].
    sample_rate_hz : float, default 100.0
        Logging rate [Hz].
    noise_deg : float, default 0.05
        Standard deviation of white measurement noise on the output [deg].
    seed : int, default 0
        Seed of ``np.random.default_rng`` for the noise.
    repeats : int, default 3
        Number of runs.
    method : {"logarithmic", "linear"}, default "logarithmic"
        Frequency law of :func:`scipy.signal.chirp`.
    delay_s : float, default 0.0
        Pure delay between command and servo on the bench [s] (e.g. the
        command link), applied by linear interpolation.
    quiet_s : float, default 1.0
        Zero command before and after the sweep [s], so that each run starts
        and ends with the servo at rest.
    surface : {"eta", "zeta", "xi"}, default "eta"
        Column names of the runs (``<surface>_cmd`` and ``<surface>``).
    oversample : int, default 10
        The servo is driven by the continuous sweep, simulated at
        ``oversample * sample_rate_hz`` and then sampled, as a bench logger
        samples a continuous signal.

    Returns
    -------
    list of Maneuver
        One per run, ``axis="bench"``, columns ``<surface>_cmd`` and the
        measured deflection ``<surface>`` [rad]; sidecar ``input`` (the sweep),
        ``actuator`` and ``truth`` (the servo), ``seed`` and ``repeat``.

    Raises
    ------
    ModelError
        For a sweep above the Nyquist frequency, non-positive sizes or a
        negative ``noise_deg``.

    Notes
    -----
    The command is a constant-amplitude sweep starting from zero
    (``scipy.signal.chirp`` with ``phi=-90``) between quiet periods, the same
    in every run; each run has independent noise, as in the paper's "number
    of repeat runs".  Because the servo sees the continuous sweep (not a
    piecewise-linear reconstruction of the samples), the sampled command and
    output are related by Eq. 13 itself, up to the noise.

    Examples
    --------
    >>> import sidlib as sid
    >>> runs = sid.bench.bench_sweep(sid.actuator.Servo(40.0, 0.6), duration_s=20.0,
    ...                              repeats=2, seed=0)
    >>> len(runs), runs[0].axis, list(runs[0].data.columns)
    (2, 'bench', ['eta_cmd', 'eta'])
    """
    if not isinstance(servo, Servo):
        raise ModelError(f"bench_sweep needs the servo on the bench, a sidlib.actuator.Servo "
                         f"(PAPER_SERVO for the paper's), got {servo!r}")
    if surface not in SURFACE_COLUMNS:
        raise ModelError(f"surface must be one of {SURFACE_COLUMNS}, got {surface!r}")
    if not (0 < f0_hz < f1_hz < sample_rate_hz / 2):
        raise ModelError(f"need 0 < f0_hz < f1_hz < Nyquist ({sample_rate_hz / 2} Hz);"
                         f" got f0_hz={f0_hz}, f1_hz={f1_hz}")
    if duration_s <= 0 or repeats < 1:
        raise ModelError(f"need duration_s > 0 and repeats >= 1, got "
                         f"{duration_s}, {repeats}")
    if not (np.isfinite(noise_deg) and noise_deg >= 0):
        raise ModelError(f"noise_deg is a standard deviation: need noise_deg >= 0, got {noise_deg}")
    rng = np.random.default_rng(seed)
    oversample = max(1, int(oversample))
    n = int(round((duration_s + 2 * quiet_s) * sample_rate_hz)) + 1
    t = np.arange(n) / sample_rate_hz
    tf = np.arange((n - 1) * oversample + 1) / (sample_rate_hz * oversample)

    def sweep(tt):
        ts = tt - quiet_s
        on = (ts >= 0) & (ts <= duration_s)
        return np.where(on, np.deg2rad(amplitude_deg) * scipy.signal.chirp(
            np.clip(ts, 0, duration_s), f0=f0_hz, t1=duration_s, f1=f1_hz,
            method=method, phi=-90.0), 0.0)

    cmd = sweep(t)
    clean = servo.simulate(tf, sweep(tf - delay_s))[::oversample]
    runs = []
    for r in range(repeats):
        meas = clean + np.deg2rad(noise_deg) * rng.standard_normal(n)
        runs.append(Maneuver.from_arrays(
            t, {f"{surface}_cmd": cmd, surface: meas}, axis="bench",
            airspeed_mps=0.0, name=f"bench_sweep_{surface}_{r + 1}",
            input={"shape": "sweep", "f0_hz": f0_hz, "f1_hz": f1_hz,
                   "duration_s": duration_s, "quiet_s": quiet_s,
                   "amplitude_deg": amplitude_deg, "method": method},
            actuator=servo.to_metadata(),
            truth={**servo.to_metadata(), "delay_s": delay_s},
            noise_deg=noise_deg, seed=seed, repeat=r + 1))
    return runs


def bench_signals(runs, surface: str | None = None):
    """Command and measured output arrays of bench runs.

    Parameters
    ----------
    runs : Maneuver or sequence of Maneuver
        Bench runs (``axis="bench"``) of equal length and rate.
    surface : str, optional
        The surface (columns ``<surface>_cmd`` and ``<surface>``); default
        the first of :func:`bench_surfaces`.

    Returns
    -------
    cmd : ndarray, shape (n_runs, N)
        Commands [rad].
    out : ndarray, shape (n_runs, N)
        Measured deflections [rad].
    sample_rate_hz : float
        Sampling rate [Hz].

    Raises
    ------
    ManeuverError
        If the columns are missing or the runs differ in length or rate.
    """
    runs = [runs] if not isinstance(runs, Sequence) else list(runs)
    if not runs:
        raise ManeuverError("no bench runs given")
    if surface is None:
        found = bench_surfaces(runs[0])
        if not found:
            raise ManeuverError("bench run needs <surface>_cmd and <surface> columns",
                                file=runs[0].path, column="eta")
        surface = found[0]
    fs = runs[0].sample_rate_hz
    n = len(runs[0].data)
    for m in runs:
        for c in (f"{surface}_cmd", surface):
            if c not in m.data.columns:
                raise ManeuverError("missing bench column", file=m.path, column=c)
        if len(m.data) != n or not np.isclose(m.sample_rate_hz, fs):
            raise ManeuverError("bench runs differ in length or sample rate",
                                file=m.path)
    cmd = np.stack([m.data[f"{surface}_cmd"].to_numpy(float) for m in runs])
    out = np.stack([m.data[surface].to_numpy(float) for m in runs])
    return cmd, out, float(fs)


def bench_surfaces(run) -> list:
    """The surfaces a record benches: each column ``X`` logged with its command ``X_cmd``.

    Parameters
    ----------
    run : Maneuver
        A bench run (``eta``, ``zeta``, ``xi``) or a generic record (any
        name, e.g. ``flap_cmd`` and ``flap``).

    Returns
    -------
    list of str
        ``eta``, ``zeta``, ``xi`` first (in that order), then the others in
        column order.
    """
    cols = list(run.columns)
    pairs = [c for c in cols if c != "t" and f"{c}_cmd" in cols]
    return [s for s in SURFACE_COLUMNS if s in pairs] + [c for c in pairs
                                                          if c not in SURFACE_COLUMNS]


@dataclass(frozen=True)
class FrequencyResponseEstimate:
    """Nonparametric frequency response estimate with coherence.

    Parameters
    ----------
    f_hz : ndarray, shape (K,)
        Frequencies [Hz].
    H : ndarray of complex, shape (K,)
        H1 estimate ``G_xy / G_xx`` (output per command, [rad/rad]).
    coherence : ndarray, shape (K,)
        Ordinary coherence ``|G_xy|² / (G_xx G_yy)`` [-].
    n_averages : int
        Number of segments averaged (over all repeats).
    sample_rate_hz : float
        Sampling rate [Hz].
    nperseg : int
        Segment length [samples].
    G_xx, G_yy : ndarray, shape (K,)
        Averaged auto-spectra of command and output [rad²/Hz].
    G_xy : ndarray of complex, shape (K,)
        Averaged cross-spectrum [rad²/Hz].

    Attributes
    ----------
    magnitude_db, phase_deg, random_error : ndarray, shape (K,)
        ``20 log10 |H|`` [dB], unwrapped phase [deg], and the normalised
        random error of |H| (Bendat and Piersol, Eq. 9.90) [-].
    """

    f_hz: np.ndarray
    H: np.ndarray
    coherence: np.ndarray
    n_averages: int
    sample_rate_hz: float
    nperseg: int
    G_xx: np.ndarray = field(repr=False)
    G_yy: np.ndarray = field(repr=False)
    G_xy: np.ndarray = field(repr=False)

    @property
    def omega_rad_s(self) -> np.ndarray:
        """Frequencies [rad/s]."""
        return 2 * np.pi * self.f_hz

    @property
    def magnitude_db(self) -> np.ndarray:
        """Gain ``20 log10 |H|`` [dB]."""
        return 20 * np.log10(np.abs(self.H))

    @property
    def phase_deg(self) -> np.ndarray:
        """Unwrapped phase [deg]."""
        return np.rad2deg(np.unwrap(np.angle(self.H)))

    @property
    def random_error(self) -> np.ndarray:
        """Normalised random error of |H|, ``sqrt(1-γ²)/(|γ| sqrt(2 n_d))`` [-]."""
        g2 = np.clip(self.coherence, 1e-12, 1.0)
        return np.sqrt(1 - g2) / (np.sqrt(g2) * np.sqrt(2 * self.n_averages))

    def band(self, band_hz) -> "FrequencyResponseEstimate":
        """The estimate restricted to ``band_hz = (f0, f1)`` [Hz], inclusive."""
        k = (self.f_hz >= band_hz[0]) & (self.f_hz <= band_hz[1])
        return FrequencyResponseEstimate(
            self.f_hz[k], self.H[k], self.coherence[k], self.n_averages,
            self.sample_rate_hz, self.nperseg, self.G_xx[k], self.G_yy[k],
            self.G_xy[k])

    def to_frame(self) -> pd.DataFrame:
        """Table indexed by ``f_hz``: magnitude_db, phase_deg, coherence, real, imag."""
        return pd.DataFrame({"magnitude_db": self.magnitude_db,
                             "phase_deg": self.phase_deg,
                             "coherence": self.coherence,
                             "real": self.H.real, "imag": self.H.imag},
                            index=pd.Index(self.f_hz, name="f_hz"))


def _bench_arrays(cmd, out, sample_rate_hz):
    """(cmd, out) as 2-D arrays (runs x samples) and the sample rate, from runs or arrays."""
    if out is None:
        cmd, out, fs = bench_signals(cmd)
        sample_rate_hz = fs if sample_rate_hz is None else sample_rate_hz
    if sample_rate_hz is None:
        raise EstimationError("sample_rate_hz is required with array inputs")
    return (np.atleast_2d(np.asarray(cmd, dtype=float)),
            np.atleast_2d(np.asarray(out, dtype=float)), sample_rate_hz)


def frequency_response_estimate(cmd, out=None, sample_rate_hz=None, *,
                                nperseg: int | None = None,
                                noverlap: int | None = None,
                                window: str | None = None,
                                detrend: str | bool | None = None):
    """Frequency response and coherence from command/output records.

    Parameters
    ----------
    cmd : array_like, shape (N,) or (n_runs, N); or bench runs
        Commands [rad], one row per repeat run.  A Maneuver or a list of
        bench Maneuvers may be given instead (then ``out`` and
        ``sample_rate_hz`` are taken from them, see :func:`bench_signals`).
    out : array_like, same shape as ``cmd``
        Measured outputs [rad].
    sample_rate_hz : float
        Sampling rate [Hz].
    nperseg : int, optional
        Welch segment length [samples].  Default: the whole record, so the
        spectra are averaged over the repeat runs only (needs two or more
        runs for a coherence below one).
    noverlap : int, optional
        Overlap [samples], default ``nperseg // 2``.
    window : str, optional
        Window passed to :func:`scipy.signal.csd`/:func:`scipy.signal.welch`;
        default ``"boxcar"`` for whole records, ``"hann"`` for segments.
    detrend : str or False, optional
        Passed to scipy; default False for whole records, ``"constant"`` for
        segments.

    Returns
    -------
    FrequencyResponseEstimate
        ``H = G_xy / G_xx`` and ``γ² = |G_xy|²/(G_xx G_yy)`` with the
        spectra averaged over all segments of all runs; zero frequency
        dropped.

    Raises
    ------
    EstimationError
        For mismatched shapes or too short records.

    Notes
    -----
    The H1 estimator is unbiased by noise on the output, the situation of a
    bench test whose command is known exactly.  Averaging the spectra over
    the repeats (rather than averaging the H of each run) is what makes the
    coherence meaningful: with a single segment it would be one.

    Whole records are the default because a sweep is not stationary: in a
    windowed segment the excitation at a given frequency sits at one place
    under the window, and the output, lagging by the group delay of the
    servo, is weighted differently from the input.  For the paper's servo and
    10 s Hann segments this biases |H| by about 1 %, and the fitted damping by
    about as much; whole records of runs that start and end at rest (see
    ``quiet_s`` of :func:`bench_sweep`) have no such bias.  Use ``nperseg``
    for stationary inputs (noise, multisines) or long records.

    Examples
    --------
    >>> import numpy as np, sidlib as sid
    >>> runs = sid.bench.bench_sweep(sid.actuator.PAPER_SERVO, duration_s=30.0, repeats=3,
    ...                              seed=0)
    >>> fr = sid.bench.frequency_response_estimate(runs)
    >>> k = np.argmin(abs(fr.f_hz - 1.0))
    >>> H_eq13 = sid.actuator.PAPER_SERVO.frequency_response(fr.f_hz[k])
    >>> round(float(abs(fr.H[k] / H_eq13)), 2), bool(fr.coherence[k] > 0.99)
    (1.0, True)
    """
    x, y, sample_rate_hz = _bench_arrays(cmd, out, sample_rate_hz)
    if x.shape != y.shape:
        raise EstimationError(f"cmd has shape {x.shape}, out {y.shape}")
    N = x.shape[-1]
    whole = nperseg is None or int(nperseg) >= N
    nperseg = N if nperseg is None else int(nperseg)
    if window is None:
        window = "boxcar" if whole else "hann"
    if detrend is None:
        detrend = False if whole else "constant"
    if not 8 <= nperseg <= N:
        raise EstimationError(f"nperseg={nperseg} must be between 8 and the record "
                              f"length {N}")
    noverlap = nperseg // 2 if noverlap is None else int(noverlap)
    kw = dict(fs=sample_rate_hz, window=window, nperseg=nperseg,
              noverlap=noverlap, detrend=detrend, axis=-1)
    f, Gxy = scipy.signal.csd(x, y, **kw)
    _, Gxx = scipy.signal.welch(x, **kw)
    _, Gyy = scipy.signal.welch(y, **kw)
    Gxy, Gxx, Gyy = Gxy.mean(axis=0), Gxx.mean(axis=0), Gyy.mean(axis=0)
    k = f > 0
    f, Gxy, Gxx, Gyy = f[k], Gxy[k], Gxx[k], Gyy[k]
    with np.errstate(divide="ignore", invalid="ignore"):
        H = Gxy / Gxx
        coh = np.clip(np.abs(Gxy) ** 2 / (Gxx * Gyy), 0.0, 1.0)
    n_seg = 1 + (N - nperseg) // (nperseg - noverlap)
    return FrequencyResponseEstimate(f, H, np.nan_to_num(coh), int(n_seg * x.shape[0]),
                                     float(sample_rate_hz), nperseg, Gxx, Gyy, Gxy)


#: Weighted residual variance above which :func:`fit_servo` warns that its model does not fit
#: (:class:`~sidlib.exceptions.FitWarning`).  With weights from the coherence, an adequate
#: model gives about 1 (0.6-1.2 over 2-5 repeat runs; up to 3.2 with 5 s Hann segments, whose
#: window bias the docstring of :func:`frequency_response_estimate` describes); a gain of 0.99
#: fixed at 1 gives about 5, a 2 ms delay left out about 9.
MAX_RESIDUAL_VARIANCE = 4.0

#: Command power per log frequency, ``G_xx f``, as a fraction of its peak, below which
#: :func:`fit_servo` takes a frequency as not excited (beyond a sweep's end, the leakage of
#: its finite length): a 0.1-3 Hz sweep of a 120 rad/s servo fitted to 8 Hz gave wn 5 standard
#: errors high.  A logarithmic sweep has a flat ``G_xx f`` over its band, a linear one a
#: rising one.
EXCITATION_FLOOR = 1e-2
#: Factor by which the excited band is widened on either side (a third of an octave) before
#: :func:`fit_servo` leaves frequencies out, so that a band edge near a sweep's end is kept.
EXCITATION_MARGIN = 1.25
#: Phase lag [deg] the data must reach, below the fitted natural frequency, before
#: :func:`fit_servo` takes wn and zeta as measured rather than extrapolated (warns otherwise):
#: a 0.1-3 Hz sweep of a 120 rad/s servo reaches 13 deg, a 0.1-8 Hz one 36 deg.
MIN_PHASE_LAG_DEG = 30.0

#: Largest command or deflection [rad] :func:`measured_rate_limit` takes as one (90 deg):
#: beyond it the data are degrees given as rad, and every rate would be 57 times too large.
MAX_DEFLECTION_RAD = np.pi / 2

#: Fewest samples of one rate-limit plateau :func:`measured_rate_limit` fits a line to
#: (a slope with a residual), and fewest such plateau fits it takes a limit and its
#: standard error from (a scatter).
MIN_PLATEAU_SAMPLES = 3
MIN_PLATEAUS = 3

#: Largest RMS miss of the measured deflection by the servo model limited at the measured
#: rate limit, over the noise on the plateaus, :func:`measured_rate_limit` takes silently:
#: about 1 for the servo's own model (fit_servo of its small sweep), 7-60 for another servo's.
MAX_PLATEAU_MISFIT = 2.0

#: Units of the servo fit's parameters and of the Eq. 13 coefficients.
_SERVO_UNITS = {"wn_rad_s": "rad/s", "zeta": "-", "gain": "-", "delay_s": "s",
                "wn2": "rad^2/s^2", "two_zeta_wn": "rad/s"}


@with_fit_fields_doc
@dataclass(frozen=True, eq=False, kw_only=True, repr=False)
class ServoFit(FitResult):
    """Result of a servo transfer-function fit (:func:`fit_servo`).

    ``params`` are ``wn_rad_s`` [rad/s], ``zeta`` [-], and if fitted
    ``gain`` [-] and ``delay_s`` [s]; ``cost`` is the weighted sum of
    squared residuals at the optimum [-]; ``converged`` whether
    :func:`scipy.optimize.least_squares` reported success.

    Parameters
    ----------
    n_freq : int
        Number of frequencies used.
    freq_response : FrequencyResponseEstimate, optional
        The data fitted (whole range); not written to JSON (None when read
        back).

    Notes
    -----
    The JSON document adds ``n_freq``, ``servo`` (the fitted servo as a
    sidecar ``actuator`` entry, :meth:`servo_metadata`; read back by
    :meth:`Servo.from_json`), ``delay_s``, ``residual_variance`` and, when
    the data are held, ``n_averages``.
    """

    method: str = "servo-fit"
    n_freq: int = 0
    freq_response: FrequencyResponseEstimate | None = field(default=None, repr=False)

    @property
    def servo(self) -> Servo:
        """The fitted servo (no limits; see :func:`measured_rate_limit`)."""
        return Servo(float(self.params["wn_rad_s"]), float(self.params["zeta"]),
                     gain=float(self.params.get("gain", 1.0)))

    @property
    def residual_variance(self) -> float:
        """Weighted residual variance ``cost / (2 n_freq - n_params)`` [-].

        About 1 when the model fits the data within the noise the coherence
        shows; much larger (see :data:`MAX_RESIDUAL_VARIANCE`) when it does
        not, and then the estimates and standard errors mean little.
        """
        return float(self.cost) / max(2 * int(self.n_freq) - len(self.params), 1)

    @property
    def delay_s(self) -> float:
        """Fitted delay [s] (0 if not fitted)."""
        return float(self.params.get("delay_s", 0.0))

    def frequency_response(self, f_hz) -> np.ndarray:
        """Fitted model's complex response at ``f_hz`` [Hz], delay included.

        Parameters
        ----------
        f_hz : array_like, Hz
            Frequencies.

        Returns
        -------
        ndarray of complex
        """
        f = np.asarray(f_hz, dtype=float)
        return self.servo.frequency_response(f) * np.exp(-2j * np.pi * f * self.delay_s)

    def transfer_function(self):
        """Fitted rational part as a :class:`control.TransferFunction`."""
        return self.servo.transfer_function()

    def coefficients(self) -> pd.DataFrame:
        """Eq. 13 coefficients ``wn2`` = wn² [rad²/s²] and ``two_zeta_wn`` [rad/s].

        Standard errors by the delta method from :attr:`cov`.

        Returns
        -------
        pandas.DataFrame
            Index ``parameter``; columns ``estimate``, ``std_error``.
        """
        wn, z = self.params["wn_rad_s"], self.params["zeta"]
        J = np.zeros((2, len(self.params)))
        J[0, 0] = 2 * wn
        J[1, 0], J[1, 1] = 2 * z, 2 * wn
        C = J @ self.cov.to_numpy() @ J.T
        return pd.DataFrame({"estimate": [wn ** 2, 2 * z * wn],
                             "std_error": np.sqrt(np.diag(C))},
                            index=pd.Index(["wn2", "two_zeta_wn"], name="parameter"))

    def _summary_rows(self):
        rows = pd.concat([pd.DataFrame({"estimate": self.params,
                                        "std_error": self.std_errors}), self.coefficients()])
        units = _SERVO_UNITS | dict(self.units)
        rows["unit"] = [units.get(n, "") for n in rows.index]
        return rows

    def summary(self, truth: Servo | None = None, reference=None) -> pd.DataFrame:
        """Estimates and the Eq. 13 coefficients, like :meth:`FitResult.summary`.

        Parameters
        ----------
        truth : Servo, optional
            The true servo: adds columns ``truth`` and ``error_in_se`` for
            ``wn_rad_s``, ``zeta``, ``gain``, ``wn2``, ``two_zeta_wn``.
        reference : mapping, pandas.Series, pandas.DataFrame or str, optional
            Further reference columns, as in :meth:`FitResult.summary`.

        Returns
        -------
        pandas.DataFrame
            Index ``parameter``: the parameters then ``wn2`` and
            ``two_zeta_wn`` (Eq. 13's 482.657 and 29.432); columns
            ``estimate, std_error, pct_error, unit`` and the references.
        """
        refs = self._references(reference)
        if truth is not None:
            w2, a1 = truth.coefficients
            refs["truth"] = pd.Series({"wn_rad_s": truth.wn_rad_s, "zeta": truth.zeta,
                                       "gain": truth.gain, "wn2": w2, "two_zeta_wn": a1})
        return super().summary(reference=refs)

    def _subject(self):
        return f"of {self.n_freq} frequencies"

    def servo_metadata(self) -> dict:
        """The fitted servo as a sidecar ``actuator`` entry of what was measured.

        Returns
        -------
        dict
            ``wn`` [rad/s] and ``zeta``, and ``gain`` when fitted: no
            limits (a frequency sweep measures none, see
            :func:`servo_document`) and no gain that was only assumed (1,
            the sidecar's default for a key left out).
        """
        meta = {"wn": json_number(self.params["wn_rad_s"]),
                "zeta": json_number(self.params["zeta"])}
        if "gain" in self.params.index:
            meta["gain"] = json_number(self.params["gain"])
        return meta

    def _extra_dict(self):
        d = {"n_freq": int(self.n_freq), "servo": self.servo_metadata(),
             "delay_s": json_number(self.delay_s),
             "residual_variance": json_number(self.residual_variance)}
        if self.freq_response is not None:
            d["n_averages"] = int(self.freq_response.n_averages)
        return d

    @classmethod
    def _extra_kwargs(cls, d):
        return {"n_freq": int(d.get("n_freq", 0))}


def _servo_model(theta, names, s):
    p = dict(zip(names, theta))
    wn, z = p["wn_rad_s"], p["zeta"]
    H = p.get("gain", 1.0) * wn ** 2 / (s ** 2 + 2 * z * wn * s + wn ** 2)
    if "delay_s" in p:
        H = H * np.exp(-s * p["delay_s"])
    return H


def fit_servo(freq_response: FrequencyResponseEstimate, *,
              band_hz: tuple | None = None, fit_delay: bool = False,
              fit_gain: bool = False, min_coherence: float = 0.6,
              smooth_bins: int = 15) -> ServoFit:
    """Fit ``wn`` and ``zeta`` (and a delay) to a measured frequency response.

    Parameters
    ----------
    freq_response : FrequencyResponseEstimate
        From :func:`frequency_response_estimate`.
    band_hz : (float, float), optional
        Frequency band fitted [Hz].  Default: the band the command excites
        (see Notes), up to 0.8 of the Nyquist frequency; the paper's servo
        was fitted on (0.2, 8.0).
    fit_delay : bool, default False
        Also fit a pure delay ``exp(-s delay_s)``.
    fit_gain : bool, default False
        Also fit the static gain (default: unity, as Eq. 13).
    min_coherence : float, default 0.6
        Frequencies of lower coherence are left out [-].
    smooth_bins : int, default 15
        Width of the running mean [frequency bins] applied to the noise
        spectrum ``(1 - γ²) G_yy`` in the weights.

    Returns
    -------
    ServoFit
        Estimates, standard errors, covariance; ``.summary()``.

    Raises
    ------
    InputError
        If the band is not ``0 < f0 < f1`` or reaches above the Nyquist
        frequency of the runs (it would be cut silently to the data).
    EstimationError
        If fewer usable frequencies than parameters remain in the band.

    Warns
    -----
    FitWarning
        If the weighted residual variance exceeds :data:`MAX_RESIDUAL_VARIANCE`.
    IdentifiabilityWarning
        If a parameter ends on its bound, or ``wn`` lies beyond the data.
    RecordWarning
        If the band reaches beyond what the command excites, or the estimate
        is a single average.

    Notes
    -----
    Weighted nonlinear least squares (:func:`scipy.optimize.least_squares`)
    of the complex error ``H_meas - H_model``, each frequency weighted by the
    inverse of the random-error variance of the H1 estimate,
    ``n_d γ² / ((1 - γ²) |H|²) = n_d G_xx / G_nn`` (Bendat and Piersol;
    coherence weighting as in CIFER), with the noise spectrum
    ``G_nn = (1 - γ²) G_yy`` smoothed over ``smooth_bins`` frequencies.
    Standard errors are ``sqrt(diag((JᵀJ)⁻¹) s²)`` with ``s²`` the residual
    variance.  With Hann-windowed segments neighbouring bins are correlated,
    which makes them somewhat optimistic.  Start values: ``wn`` from the
    -90 deg phase crossing, ``zeta`` from the gain there, ``1/(2|H|)``.

    ``s²`` (:attr:`ServoFit.residual_variance`) is about 1 when the model
    fits within the noise; above :data:`MAX_RESIDUAL_VARIANCE` the fit warns
    (:class:`~sidlib.exceptions.FitWarning`): a gain not 1 left at 1, a delay
    left out, a rate limit binding in the sweep or mixed units bias ``wn`` and
    ``zeta`` by many standard errors (a 0.8 gain fixed at 1: ``zeta`` 40 %
    high).  A parameter that ends on its bound warns too
    (:class:`~sidlib.exceptions.IdentifiabilityWarning`).

    Frequencies the command does not excite (``G_xx f`` below
    :data:`EXCITATION_FLOOR` of its peak, the band so found widened by
    :data:`EXCITATION_MARGIN`: beyond a sweep's end, say) are left out, with a
    :class:`~sidlib.exceptions.RecordWarning`: their coherence stays high on
    the sweep's leakage, and a 0.1-3 Hz sweep of a 120 rad/s servo fitted to
    8 Hz gave ``wn`` 5 standard errors high.  Data whose phase lag stays
    below :data:`MIN_PHASE_LAG_DEG` under the fitted natural frequency warn
    that ``wn`` and ``zeta`` are extrapolated.  A single average (one whole
    record) warns too: its coherence is 1 by construction.

    Examples
    --------
    >>> import sidlib as sid
    >>> runs = sid.bench.bench_sweep(sid.actuator.PAPER_SERVO, repeats=3, seed=0)
    >>> fit = sid.bench.fit_servo(sid.bench.frequency_response_estimate(runs))
    >>> s = fit.summary(truth=sid.actuator.PAPER_SERVO)
    >>> rel = (s["estimate"] / s["truth"] - 1).abs()
    >>> bool(rel["wn_rad_s"] < 0.01), bool(rel["zeta"] < 0.02)
    (True, True)
    """
    if freq_response.n_averages < 2:
        warnings.warn(
            "fit_servo: the frequency response is one average (one whole record): its "
            "coherence is 1 by construction, so it can neither leave out the frequencies "
            "the command does not excite nor weight the others by their noise; bench two or "
            "more repeat runs, or give frequency_response_estimate an nperseg",
            RecordWarning, stacklevel=2)
    lo_x, hi_x = _excited_band_hz(freq_response)
    nyquist = 0.5 * freq_response.sample_rate_hz
    if band_hz is None:
        band_hz = (lo_x, min(hi_x, 0.8 * nyquist))
    try:
        f0, f1 = (float(b) for b in band_hz)
    except (TypeError, ValueError):
        raise InputError(f"band_hz must be two numbers in Hz, got {band_hz!r}") from None
    if not 0 < f0 < f1:
        raise InputError(f"band_hz [{f0:g}, {f1:g}] Hz must satisfy 0 < f0 < f1")
    if f1 > nyquist:
        raise InputError(f"band_hz upper edge {f1:g} Hz is above the Nyquist frequency "
                         f"{nyquist:g} Hz of the bench runs")
    fr = freq_response.band((f0, f1))
    g2 = np.clip(fr.coherence, 0.0, 1.0 - 1e-9)
    excited = (fr.f_hz >= lo_x) & (fr.f_hz <= hi_x)
    keep = (g2 >= min_coherence) & np.isfinite(fr.H) & excited
    names = ["wn_rad_s", "zeta"] + (["gain"] if fit_gain else []) + \
        (["delay_s"] if fit_delay else [])
    if keep.sum() < len(names) + 1:
        raise EstimationError(
            f"only {int(keep.sum())} frequencies with coherence >= {min_coherence} "
            f"in band {band_hz} Hz within the {lo_x:.3g}-{hi_x:.3g} Hz the command excites; "
            f"need more than {len(names)}")
    if not excited.all():
        warnings.warn(
            f"fit_servo: band_hz {tuple(band_hz)} Hz reaches beyond the {lo_x:.3g}-{hi_x:.3g} Hz "
            f"the command excites (its power per log frequency, G_xx f, above "
            f"{EXCITATION_FLOOR:g} of its peak, widened by {EXCITATION_MARGIN:g}); fitting "
            f"only that part: set band_hz within the sweep", RecordWarning, stacklevel=2)
    # random error of H1: var(H_k) = G_nn,k / (n_d G_xx,k), with the noise
    # spectrum G_nn = (1 - γ²) G_yy smoothed across neighbouring frequencies
    # (a few averages give a noisy coherence, and noisy weights a poor fit)
    gnn = (1 - g2) * fr.G_yy.real
    gnn = _smooth(np.where(np.isfinite(gnn), gnn, 0.0), smooth_bins)
    var = gnn / (max(fr.n_averages, 1) * fr.G_xx.real)
    f, H, g2, var = fr.f_hz[keep], fr.H[keep], g2[keep], var[keep]
    s = 2j * np.pi * f
    sigma = np.sqrt(np.maximum(var, 1e-12 * np.abs(H).max() ** 2))

    # start values from the -90 deg phase crossing (after removing no delay)
    ph = np.unwrap(np.angle(H))
    i = int(np.argmin(np.abs(ph + np.pi / 2)))
    wn0 = 2 * np.pi * f[i]
    z0 = float(np.clip(1.0 / (2 * max(abs(H[i]), 1e-3)), 0.05, 2.0))
    x0 = [wn0, z0] + ([float(abs(H[0]))] if fit_gain else []) + \
        ([0.0] if fit_delay else [])
    lo = [1e-3, 1e-3] + ([0.0] if fit_gain else []) + ([0.0] if fit_delay else [])
    hi = [np.inf, 10.0] + ([np.inf] if fit_gain else []) + ([1.0] if fit_delay else [])

    def resid(theta):
        e = (H - _servo_model(theta, names, s)) / sigma
        return np.concatenate([e.real, e.imag])

    res = scipy.optimize.least_squares(resid, x0, bounds=(lo, hi), x_scale="jac",
                                       method="trf")
    if fit_delay and not res.success:
        res = scipy.optimize.least_squares(resid, res.x, bounds=(lo, hi))
    J = res.jac
    dof = max(2 * f.size - len(names), 1)
    s2 = float(res.fun @ res.fun) / dof
    _warn_if_servo_model_misfits(s2 if freq_response.n_averages > 1 else 0.0, res.x, names,
                                 lo, hi, fit_gain, fit_delay)
    fn_hz = res.x[0] / (2 * np.pi)
    if -np.rad2deg(ph[-1]) < MIN_PHASE_LAG_DEG and fn_hz > f.max():
        warnings.warn(
            f"fit_servo: the data stop at {f.max():.3g} Hz, below the fitted natural frequency "
            f"{fn_hz:.3g} Hz (wn {res.x[0]:.4g} rad/s; the phase lag reached only "
            f"{-np.rad2deg(ph[-1]):.0f} deg of the 90 at wn): wn and zeta are extrapolated "
            f"beyond the data; sweep past the servo's bandwidth and fit a band that reaches it",
            IdentifiabilityWarning, stacklevel=2)
    try:
        cov = np.linalg.inv(J.T @ J) * s2
    except np.linalg.LinAlgError:
        cov = np.linalg.pinv(J.T @ J) * s2
    idx = pd.Index(names, name="parameter")
    return ServoFit(
        params=pd.Series(res.x, index=idx, name="estimate"),
        std_errors=pd.Series(np.sqrt(np.diag(cov)), index=idx, name="std_error"),
        cov=pd.DataFrame(cov, index=idx, columns=idx),
        band_hz=(float(band_hz[0]), float(band_hz[1])),
        cost=float(res.fun @ res.fun), n_freq=int(f.size), units={n: _SERVO_UNITS[n] for n in names},
        converged=bool(res.success), freq_response=freq_response)


def _excited_band_hz(fr):
    """Lowest and highest frequency [Hz] where ``G_xx f`` is above EXCITATION_FLOOR of its peak."""
    p = np.nan_to_num(fr.G_xx.real * fr.f_hz)
    k = np.flatnonzero(p >= EXCITATION_FLOOR * p.max())
    return float(fr.f_hz[k[0]]) / EXCITATION_MARGIN, float(fr.f_hz[k[-1]]) * EXCITATION_MARGIN


def _warn_if_servo_model_misfits(s2, theta, names, lo, hi, fit_gain, fit_delay):
    """Warn of a fit whose model does not describe the data, or that ends on a bound."""
    # within 1e-9 (s, rad/s or -) of a bound: least_squares stops a hair inside it
    pinned = [n for n, v, a, b in zip(names, theta, lo, hi) if v <= a + 1e-9 or v >= b - 1e-9]
    if pinned:
        warnings.warn(f"fit_servo: {', '.join(pinned)} ended on "
                      f"{'its bound' if len(pinned) == 1 else 'their bounds'}: the estimate is the bound, not a measured value, and its standard "
                      "error is not a confidence in it", IdentifiabilityWarning, stacklevel=3)
    if s2 > MAX_RESIDUAL_VARIANCE:
        causes = ([] if fit_gain else ["a gain other than 1 (fit_gain=True)"]) + \
            ([] if fit_delay else ["a pure delay (fit_delay=True)"]) + \
            ["a rate or position limit binding in the sweep (a smaller amplitude)",
             "command and output in different units"]
        warnings.warn(
            f"fit_servo: the second-order model does not fit these data: the weighted residual "
            f"variance is {s2:.3g}, about 1 for a model that fits within the noise the "
            f"coherence shows, so wn, zeta and their standard errors are not to be trusted; "
            f"look for {', '.join(causes)}", FitWarning, stacklevel=3)


def _smooth(x, n):
    n = max(1, min(int(n), x.size))
    if n == 1:
        return x
    k = np.ones(n) / n
    num = np.convolve(x, k, mode="same")
    den = np.convolve(np.ones_like(x), k, mode="same")
    return num / den


@dataclass(frozen=True)
class RateLimitEstimate:
    """Rate limit seen in a bench run (:func:`measured_rate_limit`).

    Parameters
    ----------
    rate_limit_dps : float
        The rate limit [deg/s] when ``binding`` and ``std_error_dps`` is
        finite: the slope of the measured deflection on the plateaus where
        the servo moves at its limit, fitted to the samples (a line per
        plateau, their slopes averaged with the weights of least squares).
        Otherwise the plateau of the differentiated rate (the median of the
        |rate| samples within 5 % of its ``quantile``-quantile, over all
        runs), which reads low on plateaus too short to measure and is, when
        the limit does not bind, the highest rate reached, a lower bound of
        the limit (:func:`measured_rate_limit` warns in both cases).
    peak_rate_dps : float
        Largest measured |rate| [deg/s] (noise included).
    linear_peak_dps : float
        Largest |rate| the *linear* servo model would reach for the same
        command [deg/s].
    fraction_at_limit : float
        Fraction of samples within 5 % of ``rate_limit_dps`` [-].
    binding : bool
        Whether the limit binds: the linear model's rate, differentiated
        the same way, has a ``quantile`` at least 10 % above the measured
        one.
    servo : Servo
        The linear servo model the measured rate was compared with (no
        limits).
    std_error_dps : float, default nan
        Standard error of ``rate_limit_dps`` [deg/s], from the scatter of the
        per-plateau slopes (independent segments of the record); NaN when the
        limit does not bind or its plateaus are too short to measure it.
    n_plateaus : int, default 0
        Number of plateau fits (plateaus times runs) behind the estimate.
    """

    rate_limit_dps: float
    peak_rate_dps: float
    linear_peak_dps: float
    fraction_at_limit: float
    binding: bool
    servo: Servo
    std_error_dps: float = float("nan")
    n_plateaus: int = 0

    def __float__(self):
        return float(self.rate_limit_dps)

    @property
    def measured(self) -> bool:
        """Whether ``rate_limit_dps`` is the limit (binding, with a standard error)."""
        return bool(self.binding and np.isfinite(self.std_error_dps))

    def to_dict(self) -> dict:
        """The estimate as plain JSON types: rates [deg/s], ``binding``, ``fraction_at_limit``."""
        return {"rate_limit_dps": json_number(self.rate_limit_dps),
                "std_error_dps": json_number(self.std_error_dps),
                "binding": bool(self.binding),
                "n_plateaus": int(self.n_plateaus),
                "peak_rate_dps": json_number(self.peak_rate_dps),
                "linear_peak_dps": json_number(self.linear_peak_dps),
                "fraction_at_limit": json_number(self.fraction_at_limit)}


def servo_document(fit: ServoFit, *, rate_limit: RateLimitEstimate | None = None,
                   position_limit_deg: float | None = None) -> dict:
    """The servo JSON: a bench fit, its servo as a sidecar ``actuator`` entry, and the limits.

    Parameters
    ----------
    fit : ServoFit
        From :func:`fit_servo`.
    rate_limit : RateLimitEstimate, optional
        From :func:`measured_rate_limit`: its ``rate_limit_dps`` [deg/s]
        enters the servo only when it is the limit (``measured``: binding,
        with a standard error); otherwise it is a lower bound or an
        unmeasured value, kept under ``rate_limit`` only.
    position_limit_deg : float, optional
        The servo's position limit [deg] when known (a data sheet: a sweep
        does not measure it).

    Returns
    -------
    dict
        :meth:`ServoFit.to_dict` (estimates, standard errors, correlation,
        fit statistics) whose ``servo`` has exactly the sidecar's
        ``actuator`` keys of what was measured or given (``wn``, ``zeta``,
        ``gain`` when fitted, ``rate_limit_dps`` when measured,
        ``position_limit_deg`` when given), plus ``rate_limit`` (the
        measurement) when one was made.  :meth:`Servo.from_json` reads it;
        a key left out is no limit (or a gain of 1), never a paper value.

    Raises
    ------
    InputError
        A ``position_limit_deg`` that is not a positive number.
    """
    d = fit.to_dict()
    servo = dict(d["servo"])
    if rate_limit is not None:
        d["rate_limit"] = rate_limit.to_dict()
        if rate_limit.measured:
            servo["rate_limit_dps"] = json_number(rate_limit.rate_limit_dps)
    if position_limit_deg is not None:
        try:
            pos = float(position_limit_deg)
        except (TypeError, ValueError):
            pos = float("nan")
        if not (np.isfinite(pos) and pos > 0):
            raise InputError(f"position_limit_deg must be a positive number of degrees, "
                             f"got {position_limit_deg!r}")
        servo["position_limit_deg"] = pos
    d["servo"] = servo
    return d


def _rate_plateaus(x, sample_rate_hz, servo, rate_limit_dps):
    """Where a servo with this rate limit moves at its limit, sample by sample.

    Parameters
    ----------
    x : ndarray, shape (n_runs, N)
        Commands [rad].
    sample_rate_hz : float
        Sampling rate [Hz].
    servo : Servo
        The linear servo model (its limits are replaced).
    rate_limit_dps : float
        The rate limit to simulate [deg/s].

    Returns
    -------
    list of (int, int, int)
        ``(run, start, stop)``: samples ``start:stop`` of run ``run`` on one
        plateau, every step between them at the limit.
    """
    lim = Servo(servo.wn_rad_s, servo.zeta, gain=servo.gain, rate_limit_dps=rate_limit_dps)
    t = np.arange(x.shape[-1]) / float(sample_rate_hz)
    commands, which = ((x, np.arange(len(x))) if len(x) == 1 else
                       np.unique(x, axis=0, return_inverse=True))    # repeats share one
    step = np.abs(np.diff(lim.simulate(t, commands), axis=-1)) * float(sample_rate_hz)
    at_limit = step >= np.deg2rad(rate_limit_dps) * (1.0 - 1e-6)
    found = []
    for r, k in enumerate(np.ravel(which)):
        edges = np.diff(np.r_[0, at_limit[k].astype(np.int8), 0])
        found += [(r, a, b + 1) for a, b in zip(np.flatnonzero(edges == 1),
                                                np.flatnonzero(edges == -1))]
    return found


def _plateau_slopes(y, sample_rate_hz, plateaus):
    """Lines fitted to the samples of each plateau.

    Returns their |slope| [deg/s] and weight ``sum (t - tbar)^2`` [s^2], and
    the RMS residual about them [rad] (the noise, where the plateaus are right).
    """
    slopes, weights, ss, dof = [], [], 0.0, 0
    for r, a, b in plateaus:
        if b - a < MIN_PLATEAU_SAMPLES:
            continue
        tc = np.arange(b - a) / float(sample_rate_hz)
        tc = tc - tc.mean()
        w = float(tc @ tc)
        seg = y[r, a:b] - y[r, a:b].mean()
        slope = float(tc @ seg) / w
        slopes.append(abs(float(np.rad2deg(slope))))
        weights.append(w)
        ss += float(np.sum((seg - slope * tc) ** 2))
        dof += b - a - 2
    return np.asarray(slopes), np.asarray(weights), float(np.sqrt(ss / dof)) if dof else np.nan


def _plateau_rate_limit(x, y, sample_rate_hz, servo, start_dps, max_iter=20):
    """Rate limit [deg/s], its standard error, the number of plateau fits and their RMS residual [rad].

    NaN for the limit and its standard error when there are fewer than
    :data:`MIN_PLATEAUS` plateau fits.

    The plateaus are where the servo model, limited at the current estimate,
    moves at its limit (a fixed point: the estimate is remade from the
    plateaus it predicts until it settles within 0.05 standard errors or
    the plateaus repeat); on each, a line fitted to the
    measured samples gives the rate, which no differentiator window rounds.
    The estimate is the least-squares pooled slope (weights ``sum (t - tbar)^2``)
    and its standard error the weighted scatter of the slopes about it,
    ``sqrt(sum w (s - R)^2 / ((K - 1) sum w))``: plateaus are independent
    segments, whereas the differentiated samples of one are correlated.
    """
    R, se, noise, seen = float(start_dps), float("nan"), float("nan"), set()
    for _ in range(max_iter):
        plateaus = tuple(_rate_plateaus(x, sample_rate_hz, servo, R))
        if plateaus in seen:          # samples fitted before: settled (or in a cycle of sets
            break                     # whose estimates differ within the noise)
        seen.add(plateaus)
        slopes, w, noise = _plateau_slopes(y, sample_rate_hz, plateaus)
        if slopes.size < MIN_PLATEAUS:
            return float("nan"), float("nan"), int(slopes.size), noise
        new = float(w @ slopes / w.sum())
        se = float(np.sqrt(w @ (slopes - new) ** 2 / ((slopes.size - 1) * w.sum())))
        done = abs(new - R) <= max(0.05 * se, 1e-6 * R)    # settled within the noise
        R = new
        if done:
            break
    return R, se, int(slopes.size), noise


def measured_rate_limit(cmd, out=None, sample_rate_hz=None, *, servo: Servo,
                        window_s: float = 0.05, quantile: float = 0.99) -> RateLimitEstimate:
    """Report the rate limit seen in a (large-amplitude) bench sweep.

    Parameters
    ----------
    cmd : array_like, shape (N,) or (n_runs, N); or bench runs
        Commands [rad] (or Maneuvers, as for
        :func:`frequency_response_estimate`).
    out : array_like, same shape
        Measured deflections [rad].
    sample_rate_hz : float
        Sampling rate [Hz].
    servo : Servo
        Linear model of the servo for the rate the command *demands* (its
        limits are ignored): the fit to a small-amplitude sweep of the same
        servo (:attr:`ServoFit.servo`), or :data:`~sidlib.actuator.PAPER_SERVO`
        for the paper's.  Required: a default would judge a user's servo by
        the Hawk's.
    window_s : float, default 0.05
        Savitzky-Golay differentiation window [s] (quadratic fit, at least 5
        samples) of the rate that says whether the limit binds.
    quantile : float, default 0.99
        Quantile of |rate| that locates the plateau of the differentiated
        rate [-]: robust to noise spikes.  The median of the samples within
        5 % of it is compared with the linear model's (``binding``) and
        starts the plateau fit.

    Returns
    -------
    RateLimitEstimate

    Raises
    ------
    EstimationError
        If the command or deflection goes beyond :data:`MAX_DEFLECTION_RAD`
        (data in degrees given as rad), or ``servo`` is not a Servo.

    Warns
    -----
    RecordWarning
        If the limit does not bind: ``rate_limit_dps`` is then a lower bound.
        If the servo model limited at the estimate misses the deflection by
        more than :data:`MAX_PLATEAU_MISFIT` times the noise (another servo's
        model: it mistimes the plateaus).  If it binds on fewer than :data:`MIN_PLATEAUS` plateaus of
        :data:`MIN_PLATEAU_SAMPLES` samples: ``rate_limit_dps`` is then the
        differentiated rate's plateau, which reads low, and ``std_error_dps``
        NaN.

    Notes
    -----
    Where the rate limit binds the deflection is a straight line of slope
    ± the limit.  A differentiator rounds the ends of each such plateau over
    its window, and a plateau located by a quantile of the differentiated
    rate also takes in the peaks of the cycles that nearly bind: on a limit
    that binds briefly (a few samples per half cycle) both read low (5-7 %
    low on 3-5 sample plateaus).  So the limit is fitted instead to the
    samples themselves, plateau by plateau, on the plateaus the servo model
    limited at the estimate predicts (``servo`` then also times the
    plateaus: give the model of this servo); see ``_plateau_rate_limit``.
    Its standard error is the scatter of the per-plateau slopes; the
    Monte Carlo in ``benchmarks/rate_limit_montecarlo.py`` checks both.

    Examples
    --------
    >>> import sidlib as sid
    >>> import dataclasses
    >>> servo = dataclasses.replace(sid.actuator.PAPER_SERVO, rate_limit_dps=200.0)
    >>> runs = sid.bench.bench_sweep(servo, amplitude_deg=20.0, repeats=2,
    ...                                 duration_s=30.0, seed=0)
    >>> est = sid.bench.measured_rate_limit(runs, servo=sid.actuator.PAPER_SERVO)
    >>> round(est.rate_limit_dps / 10) * 10, est.binding, est.std_error_dps < 1.0
    (200, True, True)
    """
    x, y, sample_rate_hz = _bench_arrays(cmd, out, sample_rate_hz)
    for what, a in (("command", x), ("deflection", y)):
        peak = float(np.nanmax(np.abs(a)))
        if peak > MAX_DEFLECTION_RAD:
            raise EstimationError(
                f"measured_rate_limit: the {what} reaches {peak:.4g} rad "
                f"({np.rad2deg(peak):.0f} deg), beyond the {np.rad2deg(MAX_DEFLECTION_RAD):.0f} "
                f"deg no control surface moves: are these degrees? Give rad (a bench file's "
                f"sidecar 'units' of 'deg' converts them)")
    dt = 1.0 / float(sample_rate_hz)
    win = max(5, int(round(window_s * sample_rate_hz)) | 1)
    rate = np.rad2deg(scipy.signal.savgol_filter(y, win, 2, deriv=1, delta=dt, axis=-1))
    a = np.abs(rate[:, win:-win]).ravel()
    top = float(np.quantile(a, quantile))
    R = float(np.median(a[a >= 0.95 * top]))       # centre of the plateau
    if not isinstance(servo, Servo):
        raise EstimationError(f"measured_rate_limit needs servo=, the linear model of the "
                              f"servo (e.g. fit_servo(...).servo of a small-amplitude sweep, "
                              f"or sidlib.actuator.PAPER_SERVO for the paper's), got {servo!r}")
    lin = Servo(servo.wn_rad_s, servo.zeta, gain=servo.gain)
    t = np.arange(x.shape[-1]) * dt
    # the same differentiator on the linear model's output, so that the
    # comparison is like for like
    lin_rate = np.rad2deg(scipy.signal.savgol_filter(
        lin.simulate(t, x), win, 2, deriv=1, delta=dt, axis=-1))
    lin_a = np.abs(lin_rate[:, win:-win]).ravel()
    binding = bool(np.quantile(lin_a, quantile) > 1.1 * R)
    se, n_fits = float("nan"), 0
    if not binding:
        warnings.warn(
            f"measured_rate_limit: the rate limit does not bind in these runs (the linear "
            f"servo's demand, {np.quantile(lin_a, quantile):.4g} deg/s, is within 10 % of the "
            f"rate reached): rate_limit_dps = {R:.4g} deg/s is the highest rate the servo "
            f"reached, a lower bound of its limit, not the limit; sweep at a larger amplitude",
            RecordWarning, stacklevel=2)
    else:
        fitted, se, n_fits, noise = _plateau_rate_limit(x, y, sample_rate_hz, lin, R)
        if np.isfinite(fitted):
            R = fitted
            limited = Servo(lin.wn_rad_s, lin.zeta, gain=lin.gain, rate_limit_dps=R)
            misfit = float(np.sqrt(np.mean((y - limited.simulate(t, x)) ** 2))) / noise
            if misfit > MAX_PLATEAU_MISFIT:
                warnings.warn(
                    f"measured_rate_limit: the servo model limited at {R:.4g} deg/s misses "
                    f"the measured deflection by {misfit:.3g} times the noise on the plateaus: "
                    f"it is not this servo's, and the plateaus it times are partly off the "
                    f"limit, so rate_limit_dps and its standard error are not to be trusted; "
                    f"give servo= the fit to a small-amplitude sweep of this servo",
                    RecordWarning, stacklevel=2)
        else:
            warnings.warn(
                f"measured_rate_limit: the rate limit binds in these runs, but on {n_fits} "
                f"plateau(s) of {MIN_PLATEAU_SAMPLES} samples or more (at least {MIN_PLATEAUS} "
                f"needed): too briefly to measure it; rate_limit_dps = {R:.4g} deg/s is the "
                f"differentiated rate's plateau, which reads low here, and has no standard "
                f"error. Sweep at a larger amplitude or to a higher frequency so that the limit "
                f"binds longer, or sample faster than {sample_rate_hz:g} Hz",
                RecordWarning, stacklevel=2)
    return RateLimitEstimate(
        rate_limit_dps=R, peak_rate_dps=float(a.max()),
        linear_peak_dps=float(lin_a.max()),
        fraction_at_limit=float(np.mean(np.abs(a - R) <= 0.05 * R)),
        binding=binding, servo=lin, std_error_dps=se, n_plateaus=n_fits)
