"""The rig's MEMS inertial measurement unit (Sec. III, Eq. 12, Table 1).

The sensor model of the virtual rig (:mod:`sidlib.rig`): gyros with the scale
factor and bias errors of Eq. 12 (Table 1 by default), white noise, 16-bit
quantisation over ±150 deg/s with saturation, and attitudes from the IMU's
own fusion filter (:func:`complementary_filter`, standing in for the unit's
Kalman filter), sampled at 100 Hz.  Units: rates in rad/s and angles in rad
inside, deg/s and deg in the argument names that say so.

References
----------
The paper, Sec. III (the IMU: ±2 g, ±150 deg/s, 16-bit, 100 Hz, Kalman-filtered
attitudes), Eq. 12 and Table 1 (gyro errors).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from scipy import signal as _signal

from . import hawk
from .exceptions import ModelError
from .io import GYRO_COLUMNS

__all__ = ["IMU", "complementary_filter"]

@dataclass(frozen=True)
class IMU:
    """The rig's MEMS inertial measurement unit (Sec. III, Eq. 12).

    Parameters
    ----------
    gyro_errors : dict, optional
        ``lambda_p, b_p, lambda_q, b_q, lambda_r, b_r``: scale factor errors
        (dimensionless) and biases (rad/s) of Eq. 12; Table 1 by default.
        Missing keys are zero.
    gyro_noise_dps : float, deg/s
        Rms white noise per sample (0.35 deg/s: 0.05 deg/s/sqrt(Hz) over
        the 50 Hz Nyquist band).
    gyro_range_dps : float, deg/s
        Full-scale range; outputs saturate at +-range.
    adc_bits : int
        Converter resolution: one step is ``2 * range / 2**adc_bits``.
    attitude_reference_noise_deg : float, deg
        Rms white noise of the absolute attitude reference fused by the
        attitude filter (accelerometer/magnetometer analogue).
    attitude_time_constant_s : float, s
        Crossover time constant of the complementary attitude filter.
    attitude_range_deg : float, deg
        Range over which the attitudes are quantised (16 bits).
    sample_rate_hz : float, Hz
        Output rate (100 Hz maximum in the paper).

    Raises
    ------
    ModelError
        For a negative noise level or a non-positive range, time constant or
        rate.

    Examples
    --------
    >>> imu = IMU()
    >>> print(f"{imu.lsb_dps:.6f}")
    0.004578
    >>> y = imu.measure_rates(np.zeros((3, 4)))          # bias only
    >>> print(np.round(np.rad2deg(y[:, 0]), 3))
    [ 0.275 -0.174 -0.504]
    """

    gyro_errors: dict = field(default_factory=lambda: dict(hawk.TABLE1_GYRO_ERRORS))
    gyro_noise_dps: float = 0.35
    gyro_range_dps: float = hawk.IMU_GYRO_RANGE_DPS
    adc_bits: int = hawk.IMU_ADC_BITS
    attitude_reference_noise_deg: float = 0.5
    attitude_time_constant_s: float = 1.0
    attitude_range_deg: float = 180.0
    sample_rate_hz: float = hawk.IMU_SAMPLE_RATE_HZ

    def __post_init__(self):
        for name in ("gyro_noise_dps", "attitude_reference_noise_deg"):
            value = getattr(self, name)
            if not (np.isfinite(value) and value >= 0):
                raise ModelError(f"{name} is a standard deviation: need {name} >= 0, got {value}")
        for name in ("gyro_range_dps", "attitude_time_constant_s", "attitude_range_deg",
                     "sample_rate_hz"):
            value = getattr(self, name)
            if not (np.isfinite(value) and value > 0):
                raise ModelError(f"need {name} > 0, got {value}")

    @property
    def lsb_dps(self):
        """Gyro quantisation step, deg/s."""
        return 2.0 * self.gyro_range_dps / 2 ** self.adc_bits

    @property
    def scale_factors(self):
        """``(lambda_p, lambda_q, lambda_r)``, ndarray (3,)."""
        return np.array([float(self.gyro_errors.get(f"lambda_{g}", 0.0)) for g in GYRO_COLUMNS])

    @property
    def biases_rad_s(self):
        """``(b_p, b_q, b_r)``, rad/s, ndarray (3,)."""
        return np.array([float(self.gyro_errors.get(f"b_{g}", 0.0)) for g in GYRO_COLUMNS])

    def gyro_noise(self, n, rng):
        """White gyro noise, rad/s, ndarray (3, n)."""
        rng = np.random.default_rng(rng)
        return np.deg2rad(self.gyro_noise_dps) * rng.standard_normal((3, n))

    def quantise_rates(self, rate_rad_s):
        """Saturate at +-range and round to the converter step.

        Parameters
        ----------
        rate_rad_s : array_like, rad/s

        Returns
        -------
        ndarray, rad/s
            Multiples of :attr:`lsb_dps` (in deg/s) within +-range; a
            saturated sample reads exactly +-range.
        """
        x = np.rad2deg(np.asarray(rate_rad_s, dtype=float))
        x = np.round(np.clip(x, -self.gyro_range_dps, self.gyro_range_dps) / self.lsb_dps)
        return np.deg2rad(np.clip(x * self.lsb_dps, -self.gyro_range_dps, self.gyro_range_dps))

    def measure_rates(self, true_rates_rad_s, *, noise_rad_s=None):
        """Gyro outputs for true body rates (Eq. 12, then saturation and ADC).

        Parameters
        ----------
        true_rates_rad_s : array_like, shape (3, n), rad/s
            True ``p, q, r``.
        noise_rad_s : array_like, shape (3, n), rad/s, optional
            Additive white noise (see :meth:`gyro_noise`); none if omitted.

        Returns
        -------
        ndarray, shape (3, n), rad/s
            ``quantise((1 + lambda) y + b + noise)``.
        """
        y = np.asarray(true_rates_rad_s, dtype=float)
        ym = (1.0 + self.scale_factors)[:, None] * y + self.biases_rad_s[:, None]
        if noise_rad_s is not None:
            ym = ym + noise_rad_s
        return self.quantise_rates(ym)

    def quantise_attitudes(self, att_rad):
        """Round attitudes to the 16-bit step over +-``attitude_range_deg``, rad."""
        lsb = 2.0 * self.attitude_range_deg / 2 ** self.adc_bits
        return np.deg2rad(np.round(np.rad2deg(np.asarray(att_rad, dtype=float)) / lsb) * lsb)

    def measure_attitudes(self, true_att_rad, *, noise_rad_s=None, rng=None, warmup_s=None):
        """Attitudes from the IMU's (calibrated) fusion filter.

        Runs :func:`complementary_filter` on true-scale delta angles (the
        increments of the true attitudes plus ``noise_rad_s * dt``) and on a
        reference (truth plus white noise of ``attitude_reference_noise_deg``).
        The filter is warmed up for ``warmup_s`` (default five time
        constants) on the first attitude, as if the IMU had been running.

        Parameters
        ----------
        true_att_rad : array_like, shape (3, n), rad
            True ``phi, theta, psi``.
        noise_rad_s : array_like, shape (3, n), rad/s, optional
            Gyro noise of the same samples (the filter sees the same gyros).
        rng : numpy.random.Generator or int
            For the reference noise (and the warm-up gyro noise).
        warmup_s : float, s, optional

        Returns
        -------
        ndarray, shape (3, n), rad
        """
        rng = np.random.default_rng(rng)
        att = np.asarray(true_att_rad, dtype=float)
        dt = 1.0 / self.sample_rate_hz
        tau = self.attitude_time_constant_s
        nw = int(round((5.0 * tau if warmup_s is None else warmup_s) / dt))
        n = att.shape[1]
        ref_sigma = np.deg2rad(self.attitude_reference_noise_deg)
        ref_noise = ref_sigma * rng.standard_normal((3, nw + n))
        warm_gyro = np.deg2rad(self.gyro_noise_dps) * rng.standard_normal((3, nw))
        gyro = np.zeros((3, n)) if noise_rad_s is None else np.asarray(noise_rad_s)
        full = np.concatenate([np.repeat(att[:, :1], nw, axis=1), att], axis=1)
        delta = np.diff(full, axis=1, prepend=full[:, :1])
        delta = delta + np.concatenate([warm_gyro, gyro], axis=1) * dt
        est = complementary_filter(delta, full + ref_noise, dt_s=dt, time_constant_s=tau)
        return self.quantise_attitudes(est[:, nw:])

    def to_metadata(self):
        """The sensor model as a JSON-able dict (units in the keys)."""
        return {
            "gyro_errors": {k: float(v) for k, v in self.gyro_errors.items()},
            "gyro_noise_dps": float(self.gyro_noise_dps),
            "gyro_range_dps": float(self.gyro_range_dps),
            "adc_bits": int(self.adc_bits),
            "gyro_lsb_dps": float(self.lsb_dps),
            "attitude_filter": "complementary (calibrated, true-scale gyro + absolute reference)",
            "attitude_reference_noise_deg": float(self.attitude_reference_noise_deg),
            "attitude_time_constant_s": float(self.attitude_time_constant_s),
            "attitude_range_deg": float(self.attitude_range_deg),
            "sample_rate_hz": float(self.sample_rate_hz),
        }


def complementary_filter(delta_angle_rad, reference_rad, *, dt_s, time_constant_s,
                         initial_rad=None):
    """Fuse integrated rate with an absolute attitude reference.

    ``est[k] = a * (est[k-1] + delta[k]) + (1 - a) * ref[k]`` with
    ``a = T / (T + dt)``: the rate integral is trusted above ``1/(2 pi T)``,
    the reference below (a steady-state Kalman filter of the same structure
    when both noises are white).

    Parameters
    ----------
    delta_angle_rad : array_like, shape (..., n), rad
        Angle increments over each sample interval (rate times dt).
    reference_rad : array_like, shape (..., n), rad
        Absolute (noisy) attitude measurements.
    dt_s : float, s
        Sample interval.
    time_constant_s : float, s
        Crossover time constant ``T``.
    initial_rad : array_like, shape (...), rad, optional
        Estimate before the first sample; default ``reference[..., 0]``.

    Returns
    -------
    ndarray, shape (..., n), rad

    Examples
    --------
    >>> t = np.arange(0, 5, 0.01)
    >>> truth = np.sin(t)
    >>> d = np.diff(truth, prepend=truth[0])
    >>> est = complementary_filter(d, truth, dt_s=0.01, time_constant_s=1.0)
    >>> bool(np.max(np.abs(est - truth)) < 1e-12)      # exact increments: no error
    True
    """
    d = np.asarray(delta_angle_rad, dtype=float)
    ref = np.asarray(reference_rad, dtype=float)
    if d.shape != ref.shape:
        raise ModelError(f"delta_angle_rad {d.shape} and reference_rad {ref.shape} differ")
    a = time_constant_s / (time_constant_s + dt_s)
    x0 = ref[..., 0] if initial_rad is None else np.asarray(initial_rad, dtype=float)
    zi = (a * np.broadcast_to(x0, d.shape[:-1]))[..., None]
    est, _ = _signal.lfilter([1.0], [1.0, -a], a * d + (1.0 - a) * ref, axis=-1, zi=zi)
    return est
