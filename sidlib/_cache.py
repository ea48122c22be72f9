"""A bounded memo of values built from arrays (issue 12: a campaign reuses one grid).

Several fits of a campaign, or of a parameter sweep, transform their records
on the same frequency grid and fit models of the same structure, so the
tables built from the grid (DFT matrices, quadrature weights, the noise
kernel) and the exact Jacobians of sidlib's affine models are built once and
kept for the next fits.  :class:`BoundedCache` is that memo, used by
:mod:`sidlib.transforms`, :mod:`sidlib.estimation.common` and
:mod:`sidlib.models.linear`.

Written by hand: :func:`functools.lru_cache` memoises a function by its
arguments, which must then be hashable, while these values are built from
arrays and objects (a grid, a transform, a model) that the caller summarises
in a key (their bytes, sizes and floats).  The oldest entry is dropped first
(the entries are reused run after run, not in a recency pattern worth
tracking), and the arrays of an entry are made read-only, since every caller
shares them.

Examples
--------
>>> import numpy as np
>>> cache = BoundedCache(2)
>>> a = cache.get("a", lambda: np.arange(3))
>>> cache.get("a", lambda: None) is a, a.flags.writeable
(True, False)
>>> _ = cache.get("b", lambda: 1.0); _ = cache.get("c", lambda: 2.0)
>>> "a" in cache, len(cache)
(False, 2)
"""

import numpy as np

__all__ = ["BoundedCache", "read_only"]


def read_only(value):
    """``value`` with its arrays made read-only: an ndarray, or the ndarrays of a (nested) tuple."""
    if isinstance(value, np.ndarray):
        value.setflags(write=False)
    elif isinstance(value, tuple):
        for a in value:
            read_only(a)
    return value


class BoundedCache:
    """The last ``maxsize`` values built, by key, first in first out.

    Parameters
    ----------
    maxsize : int
        How many entries are kept.
    """

    __slots__ = ("maxsize", "_entries")

    def __init__(self, maxsize):
        self.maxsize = int(maxsize)
        self._entries = {}

    def get(self, key, build):
        """The value of ``key``; built by ``build()`` and kept the first time.

        Parameters
        ----------
        key : hashable
            What determines the value (the caller's summary of its inputs).
        build : callable
            No arguments; returns the value: an ndarray, a (nested) tuple of them
            (made read-only) or any other object (kept as it is).

        Returns
        -------
        object
            The kept value (the same object on every call).
        """
        try:
            return self._entries[key]
        except KeyError:
            pass
        value = read_only(build())
        if len(self._entries) >= self.maxsize:
            self._entries.pop(next(iter(self._entries)))
        self._entries[key] = value
        return value

    def __contains__(self, key):
        return key in self._entries

    def __len__(self):
        return len(self._entries)

    def clear(self):
        """Forget every entry."""
        self._entries.clear()
