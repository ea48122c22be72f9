"""Virtual-rig figures: a maneuver's time histories and the IMU's errors."""

from __future__ import annotations

import numpy as np

from ..actuator import surface_deflection
from ..exceptions import InputError, ManeuverError
from ._base import check_kwargs, display_unit, style, subplots

__all__ = ["plot_maneuver", "plot_overlay", "plot_sensor_errors"]

_LABELS = {
    "eta": "elevator η", "zeta": "rudder ζ", "xi": "aileron ξ",
    "p": "p", "q": "q", "r": "r", "phi": "φ", "theta": "θ", "psi": "ψ",
}
_COLORS = {"p": "C0", "q": "C1", "r": "C2", "phi": "C0", "theta": "C1", "psi": "C2",
           "eta": "C1", "zeta": "C2", "xi": "C0"}


def plot_maneuver(maneuver, *, ax=None, deflections=True, servo=None, title=None,
                  **kwargs):
    """Plot a maneuver: commands, deflections, rates, attitudes (stacked).

    A generic record (``maneuver.is_generic``) is drawn as its own signals
    instead: its inputs, then its outputs, then its other columns (e.g. the
    attitudes of a compatibility run), the signals of one unit sharing a
    panel (the three groups apart), each labelled with its unit (rad and
    rad/s shown in deg and deg/s).

    Parameters
    ----------
    maneuver : sidlib.io.Maneuver
        A rig maneuver with ``*_cmd``, gyro and attitude columns (SI inside,
        plotted in deg and deg/s), or a generic record.
    ax : sequence of matplotlib Axes, optional
        Axes to draw into: for a rig maneuver 4 with ``deflections``, else 3;
        for a generic record one per panel (the distinct units of its inputs,
        plus those of its outputs, plus those of its other columns).
    deflections : bool, default True
        Add a panel of the surface deflections inferred from the commands
        through the servo model (:func:`sidlib.actuator.surface_deflection`,
        before the transmission delay).  Rig maneuvers only.
    servo : sidlib.actuator.Servo, optional
        Servo for the deflections; default the sidecar's ``actuator``.  Rig
        maneuvers only.
    title : str, optional
        Figure title; default the maneuver name and input.
    **kwargs
        ``figsize`` of a new figure.

    Returns
    -------
    matplotlib.figure.Figure

    Examples
    --------
    >>> import sidlib as sid, sidlib.plotting as splt
    >>> m = sid.rig.simulate_maneuver("roll", "doublet", seed=0)
    >>> fig = splt.plot_maneuver(m)
    >>> len(fig.axes)
    4
    """

    check_kwargs(kwargs, ("figsize",), "plot_maneuver")
    if maneuver.is_generic:
        return _plot_record(maneuver, ax=ax, title=title, figsize=kwargs.get("figsize"))
    cols = list(maneuver.data.columns)
    cmds = [c for c in cols if c.endswith("_cmd")]
    gyros = [c for c in ("p", "q", "r") if c in cols]
    atts = [c for c in ("phi", "theta", "psi") if c in cols]
    t = maneuver.t
    panels = ["cmd"] + (["defl"] if deflections and cmds else []) + ["rates", "atts"]
    with style():
        fig, axes = subplots(len(panels), 1, ax=ax, sharex=True,
                             figsize=kwargs.get("figsize", (7.0, 1.9 * len(panels))))
        axes = np.atleast_1d(axes)
        for a, panel in zip(axes, panels):
            if panel == "cmd":
                for c in cmds:
                    s = c[:-4]
                    a.plot(t, np.rad2deg(maneuver[c]), color=_COLORS.get(s),
                           drawstyle="steps-post", label=f"{_LABELS.get(s, s)} command")
                a.set_ylabel("command [deg]")
            elif panel == "defl":
                d = surface_deflection(maneuver, servo)
                for s in d.columns:
                    a.plot(t, np.rad2deg(d[s].to_numpy()), color=_COLORS.get(s),
                           label=f"{_LABELS.get(s, s)} (servo model)")
                a.set_ylabel("deflection [deg]")
            elif panel == "rates":
                for c in gyros:
                    a.plot(t, np.rad2deg(maneuver[c]), color=_COLORS[c], lw=0.8,
                           label=_LABELS[c])
                a.set_ylabel("rate [deg/s]")
            else:
                for c in atts:
                    a.plot(t, np.rad2deg(maneuver[c]), color=_COLORS[c], lw=0.8,
                           label=_LABELS[c])
                a.set_ylabel("attitude [deg]")
            a.legend(loc="upper right", ncol=3, fontsize="small", frameon=True, framealpha=0.85)
        axes[-1].set_xlabel("time [s]")
        if title is None:
            title = _default_title(maneuver)
        if title:
            fig.suptitle(title)
        fig.align_ylabels(list(axes))
    return fig


def _default_title(maneuver):
    """The maneuver's name, its input shape and pulse width when the sidecar gives them."""
    inp = maneuver.meta.get("input") or {}
    shape = inp.get("shape") if isinstance(inp, dict) else None
    title = maneuver.name + (f": {shape}" if shape else "")
    if isinstance(inp, dict) and inp.get("pulse_width_s"):
        title += f", Δt = {inp['pulse_width_s']:g} s"
    return title


def _plot_record(record, *, ax, title, figsize):
    """:func:`plot_maneuver` of a generic record: inputs, outputs, other columns, by unit."""
    units = record.data_units
    others = [c for c in record.columns if c not in record.inputs + record.outputs]
    panels = []                 # (display unit, scale, [columns]): inputs, outputs, others
    for names in (record.inputs, record.outputs, others):
        groups = {}
        for c in names:
            groups.setdefault(display_unit(units.get(c, "")), []).append(c)
        panels += [(u, k, cs) for (u, k), cs in groups.items()]
    t = record.t
    with style():
        fig, axes = subplots(len(panels), 1, ax=ax, sharex=True,
                             figsize=figsize or (7.0, 1.9 * len(panels)))
        axes = np.atleast_1d(axes)
        for a, (u, k, cs) in zip(axes, panels):
            for c in cs:
                a.plot(t, k * record[c], lw=0.8, label=c)
            a.set_ylabel(f"{', '.join(cs)} [{u}]" if u else ", ".join(cs))
            a.legend(loc="upper right", ncol=3, fontsize="small", frameon=True, framealpha=0.85)
        axes[-1].set_xlabel("time [s]")
        if title is None:
            title = _default_title(record)
        if title:
            fig.suptitle(title)
        fig.align_ylabels(list(axes))
    return fig


def plot_sensor_errors(flight, *, ax=None, title="IMU errors", **kwargs):
    """Plot measured minus true gyros and attitudes of a rig flight.

    The gyro errors show the bias and scale factor of Eq. 12 (Table 1), the
    noise and the quantisation; the attitude errors, two orders of magnitude
    smaller, show why the paper could treat the attitudes as error free.

    Parameters
    ----------
    flight : sidlib.rig.RigFlight
        From :func:`sidlib.rig.fly`.
    ax : sequence of 2 matplotlib Axes, optional
    title : str, optional
    **kwargs
        ``figsize`` of a new figure.

    Returns
    -------
    matplotlib.figure.Figure
    """

    check_kwargs(kwargs, ("figsize",), "plot_sensor_errors")
    t = flight.t_s
    with style():
        fig, axes = subplots(2, 1, ax=ax, sharex=True, figsize=kwargs.get("figsize", (7.0, 4.5)))
        for i, c in enumerate(("p", "q", "r")):
            axes[0].plot(t, np.rad2deg(flight.rates_rad_s[i] - flight.true_rates_rad_s[i]),
                         color=_COLORS[c], lw=0.6, label=f"{c} measured − true")
        axes[0].set_ylabel("gyro error [deg/s]")
        for i, c in enumerate(("phi", "theta", "psi")):
            axes[1].plot(t, np.rad2deg(flight.attitudes_rad[i] - flight.true_attitudes_rad[i]),
                         color=_COLORS[c], lw=0.6, label=f"{_LABELS[c]} measured − true")
        axes[1].set_ylabel("attitude error [deg]")
        axes[1].set_xlabel("time [s]")
        for a in axes:
            a.legend(loc="upper right", ncol=3, fontsize="small", frameon=True, framealpha=0.85)
        if title:
            fig.suptitle(title)
        fig.align_ylabels(list(axes))
    return fig


def plot_overlay(maneuvers, column, *, ax=None, title=None, **kwargs):
    """Plot one signal of several maneuvers on one axes, to compare them.

    Parameters
    ----------
    maneuvers : mapping of str to sidlib.io.Maneuver, or sequence of Maneuver
        Legend label -> maneuver (e.g. the same input without and with
        turbulence), or the maneuvers, labelled by their names (a name that
        two share gets its position, ``#1``, ``#2`` ...).
    column : str
        The column to plot (SI inside: rad and rad/s are shown in deg and
        deg/s, other units as they are).
    ax : matplotlib.axes.Axes, optional
        Axes to draw into.
    title : str, optional
        Axes title.
    **kwargs
        ``figsize`` of a new figure.

    Returns
    -------
    matplotlib.figure.Figure

    Raises
    ------
    InputError
        When ``maneuvers`` is empty.
    ManeuverError
        When a maneuver has no column ``column`` (naming its columns).

    Examples
    --------
    >>> import sidlib as sid, sidlib.plotting as splt
    >>> quiet = sid.rig.simulate_maneuver("pitch", "3-2-1-1", seed=0, duration_s=6.0)
    >>> gusty = sid.rig.simulate_maneuver("pitch", "3-2-1-1", seed=0, duration_s=6.0,
    ...                                   turbulence_intensity=0.003)
    >>> fig = splt.plot_overlay({"quiet": quiet, "gusty": gusty}, "theta")
    >>> len(fig.axes[0].lines)
    2
    """

    check_kwargs(kwargs, ("figsize",), "plot_overlay")
    maneuvers = _labelled(maneuvers)
    if not maneuvers:
        raise InputError("plot_overlay: no maneuvers given")
    for label, m in maneuvers.items():
        if column not in m.columns:
            raise ManeuverError(f"plot_overlay: maneuver {label!r} has no column {column!r}; "
                                f"its columns: {', '.join(m.columns)}",
                                file=m.path, column=column)
    units = {m.data_units.get(column) for m in maneuvers.values()}
    shown, scale = display_unit(units.pop()) if len(units) == 1 else (None, 1.0)
    with style():
        fig, a = subplots(ax=ax, figsize=kwargs.get("figsize", (7.0, 3.0)))
        for i, (label, m) in enumerate(maneuvers.items()):
            a.plot(m.t, m[column] * scale, lw=1.2 if i == 0 else 0.8, label=label)
        a.set_xlabel("time [s]")
        name = _LABELS.get(column, column)
        a.set_ylabel(f"{name} [{shown}]" if shown else name)
        if title:
            a.set_title(title)
        a.legend()
    return fig


def _labelled(maneuvers):
    """``{label: maneuver}`` of a mapping, a sequence or one maneuver (labels: the names)."""
    if hasattr(maneuvers, "items"):
        return dict(maneuvers)
    if hasattr(maneuvers, "data") and hasattr(maneuvers, "t"):
        maneuvers = [maneuvers]
    maneuvers = list(maneuvers)
    names = [m.name for m in maneuvers]
    return {(n if names.count(n) == 1 else f"{n} #{i + 1}"): m
            for i, (n, m) in enumerate(zip(names, maneuvers))}
