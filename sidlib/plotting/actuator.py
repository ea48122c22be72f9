"""Actuator figures: bench runs, frequency response with coherence, rate limit."""

from __future__ import annotations

import matplotlib.ticker as ticker
import numpy as np
import scipy.signal

from ..actuator import PAPER_SERVO
from ..bench import bench_signals, measured_rate_limit
from ._base import check_kwargs, style, subplots

__all__ = ["plot_bench_runs", "plot_frequency_response", "plot_rate_limit"]

_LINE_KW = ("color", "linewidth", "alpha")


def plot_bench_runs(runs, *, surface=None, t_range_s=None, title=None, ax=None,
                    **kwargs):
    """Plot bench runs: command and measured deflection against time.

    Parameters
    ----------
    runs : Maneuver or sequence of Maneuver
        Bench runs (:func:`sidlib.bench.bench_sweep`, ``axis="bench"``).
    surface : str, optional
        ``eta``, ``zeta`` or ``xi``; default the first present.
    t_range_s : (float, float), optional
        Time window shown [s] (default the whole record).
    title : str, optional
        Figure title.
    ax : sequence of two Axes, optional
        Axes for the command and the measured outputs.
    **kwargs
        ``linewidth``, ``alpha`` of the lines.

    Returns
    -------
    matplotlib.figure.Figure
    """

    check_kwargs(kwargs, _LINE_KW, "plot_bench_runs")
    cmd, out, fs = bench_signals(runs, surface)
    t = np.arange(cmd.shape[-1]) / fs
    k = slice(None) if t_range_s is None else (t >= t_range_s[0]) & (t <= t_range_s[1])
    lw = kwargs.get("linewidth", 0.8)
    with style():
        fig, (a0, a1) = subplots(2, 1, ax=ax, sharex=True, figsize=(7.0, 4.5))
        a0.plot(t[k], np.rad2deg(cmd[0][k]), color="k", lw=lw)
        a0.set_ylabel("command [deg]")
        for i, y in enumerate(out):
            a1.plot(t[k], np.rad2deg(y[k]), lw=lw, alpha=kwargs.get("alpha", 0.8),
                    label=f"run {i + 1}")
        a1.set_ylabel("measured deflection [deg]")
        a1.set_xlabel("time [s]")
        a1.legend(loc="upper right", ncol=min(len(out), 5))
        if title:
            a0.set_title(title)
    return fig


def plot_frequency_response(freq_response, fit=None, *, reference="paper",
                            band_hz=None, title=None, ax=None, **kwargs):
    """Bode plot of a measured frequency response, fit and Eq. 13, with coherence.

    Parameters
    ----------
    freq_response : FrequencyResponseEstimate
        From :func:`sidlib.bench.frequency_response_estimate`.
    fit : ServoFit, optional
        A fit (:func:`sidlib.bench.fit_servo`) drawn over the data.
    reference : "paper", Servo or None, default "paper"
        A reference model drawn dashed: the servo of Eq. 13 by default.
    band_hz : (float, float), optional
        Frequency range shown [Hz]; default the fit band, or 0.1-10 Hz.
    title : str, optional
        Figure title.
    ax : sequence of three Axes, optional
        Axes for magnitude, phase and coherence.
    **kwargs
        ``color`` of the measured points, ``alpha``.

    Returns
    -------
    matplotlib.figure.Figure
    """

    check_kwargs(kwargs, _LINE_KW, "plot_frequency_response")
    if band_hz is None:
        band_hz = fit.band_hz if fit is not None else (0.1, 10.0)
    fr = freq_response.band(band_hz)
    ref = PAPER_SERVO if isinstance(reference, str) and reference == "paper" else reference
    ff = np.geomspace(band_hz[0], band_hz[1], 400)
    with style():
        fig, (am, ap, ac) = subplots(3, 1, ax=ax, sharex=True, figsize=(7.0, 6.5))
        c = kwargs.get("color", "C0")
        a = kwargs.get("alpha", 0.7)
        am.semilogx(fr.f_hz, fr.magnitude_db, ".", ms=3, color=c, alpha=a,
                    label="measured (H1)")
        ap.semilogx(fr.f_hz, np.rad2deg(np.unwrap(np.angle(fr.H))), ".", ms=3,
                    color=c, alpha=a)
        ac.semilogx(fr.f_hz, fr.coherence, ".", ms=3, color=c, alpha=a)
        if fit is not None:
            Hf = fit.frequency_response(ff)
            wn, z = fit.params["wn_rad_s"], fit.params["zeta"]
            am.semilogx(ff, 20 * np.log10(np.abs(Hf)), color="C3", lw=1.4,
                        label=f"fit: ωn = {wn:.2f} rad/s, ζ = {z:.3f}")
            ap.semilogx(ff, np.rad2deg(np.unwrap(np.angle(Hf))), color="C3", lw=1.4)
        if ref is not None:
            Hr = ref.frequency_response(ff)
            w2, a1 = ref.coefficients
            am.semilogx(ff, 20 * np.log10(np.abs(Hr)), "k--", lw=1.0,
                        label=f"Eq. 13: {w2:.3f}/(s²+{a1:.3f}s+{w2:.3f})"
                        if ref is PAPER_SERVO else "reference")
            ap.semilogx(ff, np.rad2deg(np.unwrap(np.angle(Hr))), "k--", lw=1.0)
            for axx in (am, ap, ac):
                axx.axvline(ref.wn_rad_s / (2 * np.pi), color="0.6", lw=0.8, ls=":")
        am.set_ylabel("magnitude [dB]")
        ap.set_ylabel("phase [deg]")
        ac.set_ylabel("coherence γ² [-]")
        ac.set_ylim(0, 1.05)
        ac.set_xlabel("frequency [Hz]")
        ac.xaxis.set_major_locator(ticker.LogLocator(base=10, subs=(1.0, 2.0, 5.0)))
        ac.xaxis.set_major_formatter(ticker.FormatStrFormatter("%g"))
        ac.xaxis.set_minor_formatter(ticker.NullFormatter())
        am.legend(loc="lower left")
        if title:
            am.set_title(title)
    return fig


def plot_rate_limit(runs, estimate=None, *, servo=None, surface=None, t_range_s=None,
                    title=None, ax=None, **kwargs):
    """Deflection rate of bench runs against time, with the rate limit seen.

    Parameters
    ----------
    runs : Maneuver or sequence of Maneuver
        Large-amplitude bench runs.
    estimate : RateLimitEstimate, optional
        From :func:`sidlib.bench.measured_rate_limit`; its linear servo model
        draws the rate the command demands.  Computed with ``servo`` if None.
    servo : Servo, optional
        The linear servo model, when ``estimate`` is not given (one of the
        two is required: no default borrows the paper's servo).
    surface : str, optional
        ``eta``, ``zeta`` or ``xi``; default the first present.
    t_range_s : (float, float), optional
        Time window shown [s].
    title : str, optional
        Figure title.
    ax : Axes, optional
        Axes to draw into.
    **kwargs
        ``color``, ``linewidth``, ``alpha`` of the measured rate.

    Returns
    -------
    matplotlib.figure.Figure
    """

    check_kwargs(kwargs, _LINE_KW, "plot_rate_limit")
    cmd, out, fs = bench_signals(runs, surface)
    if estimate is None and servo is None:
        raise TypeError("plot_rate_limit needs estimate= (a RateLimitEstimate) or servo= "
                        "(the linear servo model, e.g. sidlib.actuator.PAPER_SERVO)")
    est = estimate if estimate is not None else measured_rate_limit(cmd, out, fs, servo=servo)
    t = np.arange(cmd.shape[-1]) / fs
    win = max(5, int(round(0.05 * fs)) | 1)
    rate = np.rad2deg(scipy.signal.savgol_filter(out[0], win, 2, deriv=1, delta=1 / fs))
    lin = np.rad2deg(scipy.signal.savgol_filter(est.servo.simulate(t, cmd[0]), win, 2,
                                                deriv=1, delta=1 / fs))
    lin_label = "linear servo (Eq. 13)" if est.servo == PAPER_SERVO else "linear servo model"
    k = slice(None) if t_range_s is None else (t >= t_range_s[0]) & (t <= t_range_s[1])
    with style():
        fig, a = subplots(1, 1, ax=ax)
        a.plot(t[k], lin[k], color="0.6", lw=0.8, label=lin_label)
        a.plot(t[k], rate[k], color=kwargs.get("color", "C0"),
               lw=kwargs.get("linewidth", 0.9), alpha=kwargs.get("alpha", 1.0),
               label="measured (run 1)")
        for sgn in (1, -1):
            a.axhline(sgn * est.rate_limit_dps, color="C3", ls="--", lw=1.0,
                      label=f"rate limit seen: {est.rate_limit_dps:.0f} deg/s"
                      if sgn > 0 else None)
        a.set_xlabel("time [s]")
        a.set_ylabel("deflection rate [deg/s]")
        top = max(np.abs(lin[k]).max(), np.abs(rate[k]).max())
        a.set_ylim(-1.15 * top, 1.6 * top)          # room for the legend
        a.legend(loc="upper left", ncol=2)
        if title:
            a.set_title(title)
    return fig
