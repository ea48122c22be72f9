"""Shared plotting set-up: the house style and a figure/axes helper.

Nothing here touches matplotlib's global state: every plot function draws
inside ``with style():``, which sets and restores only its own keys.
"""

import contextlib

import matplotlib
import numpy as np

__all__ = ["rcParams", "style", "subplots", "check_kwargs", "display_unit", "measured_vs_model"]

#: Style applied, locally, by every sidlib plot function (through :func:`style`).
rcParams = {
    "figure.figsize": (7.0, 4.5),
    "figure.dpi": 100,
    "savefig.dpi": 150,
    "axes.grid": True,
    "grid.alpha": 0.3,
    "axes.spines.top": False,
    "axes.spines.right": False,
    "legend.frameon": False,
    "font.size": 9,
}


def subplots(nrows=1, ncols=1, *, ax=None, **fig_kw):
    """Return ``(fig, axes)``, reusing the given axes when ``ax`` is not None.

    Parameters
    ----------
    nrows, ncols : int
        Grid of a new figure.
    ax : matplotlib.axes.Axes or sequence of Axes, optional
        Axes to draw into instead of a new figure; their count must be
        ``nrows * ncols``.
    **fig_kw
        Passed to :func:`matplotlib.pyplot.subplots` for a new figure.

    Returns
    -------
    fig : matplotlib.figure.Figure
    axes : ndarray of Axes, shape (nrows, ncols) squeezed as pyplot does
    """
    # pyplot picks a backend when first imported: only when a figure is made
    import matplotlib.pyplot as plt

    if ax is None:
        fig, axes = plt.subplots(nrows, ncols, squeeze=False, **fig_kw)
    else:
        axes = np.atleast_1d(np.asarray(ax, dtype=object))
        if axes.size != nrows * ncols:
            raise ValueError(
                f"ax: expected {nrows * ncols} axes, got {axes.size}")
        axes = axes.reshape(nrows, ncols)
        fig = axes.flat[0].figure
    if nrows * ncols == 1:
        return fig, axes[0, 0]
    if nrows == 1 or ncols == 1:
        return fig, axes.ravel()
    return fig, axes


def check_kwargs(kwargs, allowed, func):
    """Raise ``TypeError`` naming any keyword of ``kwargs`` not in ``allowed``."""
    unknown = sorted(set(kwargs) - set(allowed))
    if unknown:
        raise TypeError(f"{func}() got unexpected keyword(s): {', '.join(unknown)}")


@contextlib.contextmanager
def style():
    """Apply :data:`rcParams` for the duration of a ``with`` block.

    Unlike ``plt.rc_context`` it saves and restores only the keys it sets,
    so a backend that pyplot resolves inside the block (Jupyter's inline
    backend at a notebook's first plot) keeps its own settings; with
    ``rc_context`` the inline backend's interactive mode was undone on exit
    and every later figure of a notebook stayed hidden.
    """
    old = {k: matplotlib.rcParams[k] for k in rcParams}
    matplotlib.rcParams.update(rcParams)
    try:
        yield
    finally:
        matplotlib.rcParams.update(old)


#: SI units shown in the units engineers read: angles in degrees.
DISPLAY_UNITS = {"rad": ("deg", 180.0 / np.pi), "rad/s": ("deg/s", 180.0 / np.pi),
                 "rad/s^2": ("deg/s²", 180.0 / np.pi)}


def display_unit(unit):
    """The unit to label a plot with and the factor from ``unit`` to it.

    Parameters
    ----------
    unit : str
        SI unit of the data (``"rad"``, ``"rad/s"`` ...; any other unit is
        shown as it is).

    Returns
    -------
    label : str
    scale : float
    """
    return DISPLAY_UNITS.get(unit, (unit, 1.0))


def measured_vs_model(panels, *, ax=None, labels=("measured", "model")):
    """Measured and model time histories, one column per record, one row per output.

    Parameters
    ----------
    panels : list of (str, pandas.DataFrame, pandas.DataFrame, callable)
        For each record: its title, the measured and the model outputs
        (index time [s], one column per output, SI), and a function of an
        output name returning ``(unit label, scale)``.
    ax : array of matplotlib Axes, optional
        Shape (n_outputs, n_records).
    labels : (str, str)
        Legend labels of the measured and the model lines.

    Returns
    -------
    matplotlib.figure.Figure
    """
    nrow = max(meas.shape[1] for _, meas, _, _ in panels)
    fig, axes = subplots(nrow, len(panels), ax=ax, sharex="col",
                         figsize=(3.5 * len(panels) + 0.5, 1.9 * nrow + 0.4))
    axes = np.asarray(axes, dtype=object).reshape(nrow, len(panels))
    for j, (title, meas, model, unit_of) in enumerate(panels):
        t = meas.index.to_numpy()
        for i, name in enumerate(meas.columns):
            u, k = unit_of(name)
            a = axes[i, j]
            a.plot(t, k * meas[name].to_numpy(), lw=0.8, label=labels[0])
            a.plot(t, k * model[name].to_numpy(), lw=1.0, ls="--", label=labels[1])
            a.set_ylabel(f"{name} [{u}]" if u else name)
            if i == 0:
                a.set_title(title)
            if i == len(meas.columns) - 1:
                a.set_xlabel("time [s]")
        axes[0, j].legend(loc="best")
    return fig
