"""Deferred imports of heavy packages (issue 12: ``sidlib estimate`` starts quickly).

``pd = lazy_module("pandas")`` at the top of a module stands for
``import pandas as pd``: the package is imported on the first attribute
access (``pd.DataFrame``), so a path that never touches it (the command
line's ``estimate``, which works on arrays) never pays for it — pandas is
~0.7 s, any scipy submodule ~0.3 s.

Written by hand: the standard library's :class:`importlib.util.LazyLoader`
(and the ``lazy_loader`` package built on it) registers the module in
``sys.modules`` before it runs, so other libraries that probe
``sys.modules.get("pandas")`` (matplotlib's unit converters, pyarrow, numpy's
``__array__`` helpers ...) would trigger the full import anyway, and a check
that a run left pandas out of ``sys.modules`` could not be made.

Examples
--------
>>> json_ = lazy_module("json")
>>> json_.dumps([1, 2])
'[1, 2]'
>>> lazy_module("os", "os.path").path.sep in ("/", "\\\\")
True
>>> isinstance_of([1], lazy_module("collections"), "UserList", "deque")
False
"""

import sys
from importlib import import_module

__all__ = ["lazy_module", "isinstance_of"]


class _LazyModule:
    """Stand-in for a module, imported on first attribute access."""

    __slots__ = ("_names", "_module")

    def __init__(self, names):
        self._names = names
        self._module = None

    def _load(self):
        module = self._module
        if module is None:
            for name in self._names[1:]:      # submodules first: "import scipy.linalg"
                import_module(name)
            module = self._module = import_module(self._names[0])
        return module

    def __getattr__(self, attr):
        return getattr(self._load(), attr)

    def __dir__(self):
        return dir(self._load())

    def __repr__(self):
        state = "loaded" if self._module is not None else "not yet imported"
        return f"<lazy module {self._names[0]!r} ({state})>"


def lazy_module(name, *submodules):
    """A stand-in for ``import name`` that imports on first attribute access.

    Parameters
    ----------
    name : str
        The module the stand-in behaves as (``"pandas"``, ``"scipy.linalg"``).
    *submodules : str
        Submodules imported with it, so that ``scipy = lazy_module("scipy",
        "scipy.linalg")`` stands for ``import scipy.linalg`` (``scipy.linalg.expm``
        works on first use).

    Returns
    -------
    object
        Attribute access goes to the imported module.
    """
    return _LazyModule((name, *submodules))


def isinstance_of(obj, module, *names):
    """``isinstance(obj, (module.NAME, ...))`` without importing ``module`` to ask.

    Parameters
    ----------
    obj : object
        What to test.
    module : object
        A :func:`lazy_module` stand-in (or a module).
    *names : str
        Type names in it (``"DataFrame"``, ``"Series"``).

    Returns
    -------
    bool
        False while the module is not imported: then no object is of its
        types (``isinstance(x, pd.DataFrame)`` on a path that never built a
        DataFrame stays free).
    """
    if isinstance(module, _LazyModule) and module._module is None:
        if module._names[0] not in sys.modules:
            return False
    return isinstance(obj, tuple(getattr(module, n) for n in names))
