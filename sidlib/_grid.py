"""Is a grid of times (or frequencies) uniform, what is its step, where does it break.

One answer to a question that records, servos, discretisations, transforms
and delay searches all ask: :func:`first_off_step` returns the grid's step
and the index of its first step off that step (or None).  Each caller keeps
its own error and message; the tolerances are here, named, each with why it
is what it is.  Low in the import graph on purpose: it imports only numpy.

Written by hand: ``np.allclose(np.diff(t), step, rtol, atol)`` answers only
yes or no, not where, and its checks and temporaries (~40 µs on a few
thousand steps) cost more than the test itself on the estimation paths.

Examples
--------
>>> import numpy as np
>>> t = np.arange(6) * 0.01
>>> first_off_step(t, rtol=SAMPLING_RTOL, atol=SAMPLING_ATOL)[1] is None
True
>>> t[4] += 0.003
>>> first_off_step(t, rtol=SAMPLING_RTOL, atol=SAMPLING_ATOL)[1]
3
"""

import math

import numpy as np

__all__ = ["first_off_step", "SAMPLING_RTOL", "SAMPLING_ATOL", "EXACT_RTOL",
           "FREQUENCY_RTOL", "CSV_RTOL", "DELAY_GRID_RTOL"]

#: A record's sampling (estimation, transforms, servo): times computed as
#: ``t0 + k dt`` or parsed from full-precision text differ from a uniform
#: grid by ~1e-12 relative; 1e-6 of a step allows that with margin and is
#: still far below any real timing fault (a dropped sample is 100 %).
SAMPLING_RTOL = 1e-6
#: Absolute slack of the same checks [s]: the rounding of the times
#: themselves (``eps * 1000 s`` is ~2e-13 s), which a relative test of a
#: small step would not allow for.
SAMPLING_ATOL = 1e-12
#: A discretisation on one step for the whole grid (sidlib.models.discrete):
#: stricter than a record's 1e-6 because the one ``Φ(dt)`` must give the
#: step-by-step path's numbers to rounding (a step error ``e`` moves each
#: step's ``Φ`` by ~``e |A| dt``); it uses :data:`SAMPLING_ATOL` as slack.
EXACT_RTOL = 1e-9
#: A frequency grid ``f0 + k df`` (sidlib.transforms): its rounding grows
#: with the frequencies, so the tolerance is this fraction of the larger of
#: the step and the highest frequency, as an absolute tolerance [Hz].
FREQUENCY_RTOL = 1e-9
#: A maneuver file's times against its declared ``sample_rate_hz``
#: (sidlib.io): allows the rounding of ``t`` in the CSV text (a few digits),
#: not a dropped or doubled sample.
CSV_RTOL = 1e-3
#: A grid of delays (sidlib.estimation.equation_error): the phases are built
#: as powers of one step's phase, equal to the direct exponentials only on a
#: grid uniform to rounding (``np.linspace``/``np.arange``); no absolute slack.
DELAY_GRID_RTOL = 1e-12


def first_off_step(t, step=None, *, rtol, atol=0.0):
    """The grid's step and the index of its first step off that step.

    Step ``i`` (from ``t[i]`` to ``t[i+1]``) is on the grid when it is
    positive and ``|t[i+1] - t[i] - step| <= atol + rtol * |step|`` (the test
    of ``np.allclose``).  A non-positive step is always off, so a grid with
    no step off also increases.  NaN is off (it compares false).

    Parameters
    ----------
    t : ndarray (N,) of float, s (or Hz)
        The grid, 1-D (not converted: callers hold an ndarray already).
    step : float, optional, s (or Hz)
        The step to test against; default the first step ``t[1] - t[0]``.
        Give the declared step (``1 / sample_rate_hz``), or the mean step
        ``(t[-1] - t[0]) / (N - 1)``, where that is the reference.
    rtol : float
        Relative tolerance, a fraction of ``|step|`` (keyword, no default:
        each caller names its own, see the module's constants).
    atol : float, default 0.0, s (or Hz)
        Absolute tolerance.

    Returns
    -------
    step : float, s (or Hz)
        The step tested against (NaN for fewer than two samples and no
        ``step`` given).
    index : int or None
        The first step off the grid (the samples ``index`` and
        ``index + 1``), or None when every step is on it (always None for
        fewer than two samples: there is no step to break).

    Notes
    -----
    One subtraction, one absolute value and one comparison, in place; the
    positivity test is needed (and made) only when the tolerance reaches
    down to zero from ``step`` (a degenerate or non-positive ``step``):
    otherwise every step within the tolerance is positive already.

    Examples
    --------
    >>> import numpy as np
    >>> first_off_step(np.array([0.0, 0.5, 1.0, 1.6]), rtol=1e-6)
    (0.5, 2)
    >>> first_off_step(np.array([0.0, 0.5, 1.0]), step=0.4, rtol=0.3)
    (0.4, None)
    >>> first_off_step(np.array([1.0, 0.5, 0.0]), rtol=1e-6)
    (-0.5, 0)
    """
    if t.size < 2:
        return (math.nan if step is None else float(step)), None
    d = t[1:] - t[:-1]
    h = float(d[0]) if step is None else float(step)
    tol = atol + rtol * abs(h)
    if h > tol:
        d -= h
        np.abs(d, out=d)
        on = d <= tol
    else:                       # the tolerance reaches zero (or h is NaN): test the sign too
        with np.errstate(invalid="ignore"):                  # inf - inf: off, quietly
            on = (d > 0) & (np.abs(d - h) <= tol)
    if on.all():
        return h, None
    return h, int(np.argmin(on))
