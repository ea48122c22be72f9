"""Shared plotting set-up: the house style and a figure/axes helper.

Nothing here touches matplotlib's global state: every plot function draws
inside ``with style():``, which sets and restores only its own keys.
"""

import contextlib

import matplotlib
import numpy as np

__all__ = ["rcParams", "style", "subplots", "check_kwargs"]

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
