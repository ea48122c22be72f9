"""One BLAS thread for sidlib's small, batched linear algebra (issue 12).

sidlib's fits multiply and factor many small matrices (a few states, a few
hundred frequencies or samples).  A threaded BLAS splits such products over
its threads and spends more time handing them out and waiting than computing:
``sid.estimate`` on ``data/hawk/pitch_3211.csv`` took 10-21 ms of CPU (6-53 ms
wall on a shared 2-core machine) with OpenBLAS's default two threads against
5.6-7 ms on one, and a 100-run ``sidlib campaign`` on a 2-process pool 6.6-7.6 s
of CPU against 2.7-2.9 s (``benchmarks/blas_threads_bench.py``).  So the
public fits run on one BLAS thread, restored on return
(:func:`one_blas_thread`), and a campaign's worker processes on one for good
(:func:`one_blas_thread_for_good`).

A user who sets the thread count in the environment
(``OPENBLAS_NUM_THREADS``, ``OMP_NUM_THREADS``, ``MKL_NUM_THREADS``, ...)
keeps it: nothing is changed then.  Only the main thread changes the limit
(OpenBLAS has one pool per process; threads that set it in turn would undo
each other's limits), and a call within a limited call costs nothing more.

Built on :class:`threadpoolctl.ThreadpoolController` (what scikit-learn uses),
created once and again only when scipy has loaded its own BLAS since
(``ThreadpoolController.limit`` costs ~12 us; ``threadpool_limits``, which
finds the libraries anew on every call, ~300 us).
"""

import contextlib
import functools
import os
import sys
import threading

__all__ = ["BLAS_THREAD_VARIABLES", "one_blas_thread", "one_blas_thread_for_good",
           "single_blas_thread"]

#: Environment variables by which a user sets the BLAS/OpenMP thread count: any of
#: them set leaves the thread count alone.
BLAS_THREAD_VARIABLES = ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS",
                         "BLIS_NUM_THREADS", "VECLIB_MAXIMUM_THREADS", "NUMEXPR_NUM_THREADS")

_depth = 0                  # limited calls open in the main thread
_controller = [None, None]  # (ThreadpoolController, whether scipy's BLAS was loaded then)


def _user_set():
    return any(v in os.environ for v in BLAS_THREAD_VARIABLES)


def _get_controller():
    # scipy brings its own OpenBLAS (numpy's is another library): a controller made
    # before scipy was imported does not know it
    scipy_loaded = "scipy.linalg" in sys.modules
    if _controller[0] is None or _controller[1] != scipy_loaded:
        from threadpoolctl import ThreadpoolController  # noqa: PLC0415  25 ms: on first use
        _controller[:] = ThreadpoolController(), scipy_loaded
    return _controller[0]


@contextlib.contextmanager
def one_blas_thread():
    """Run the block with one BLAS thread, unless the user set the count (or it is set).

    Examples
    --------
    >>> import numpy as np
    >>> with one_blas_thread():
    ...     x = np.ones((3, 3)) @ np.ones(3)
    >>> x.tolist()
    [3.0, 3.0, 3.0]
    """
    global _depth
    if _depth or threading.current_thread() is not threading.main_thread() or _user_set():
        yield
        return
    limit = _get_controller().limit(limits=1, user_api="blas")
    _depth += 1
    try:
        yield
    finally:
        _depth -= 1
        limit.restore_original_limits()


def single_blas_thread(func):
    """Decorate a public fit so that it runs under :func:`one_blas_thread`."""
    @functools.wraps(func)
    def wrapper(*args, **kwargs):
        if _depth:                      # within a limited call already: no second limit
            return func(*args, **kwargs)
        with one_blas_thread():
            return func(*args, **kwargs)
    return wrapper


def one_blas_thread_for_good():
    """One BLAS thread in this process from now on (a worker process of sidlib's own pool).

    Unless the user set the count: then nothing changes.  The environment
    variables are set too, so that a BLAS loaded later (scipy's) starts with
    one thread.
    """
    if _user_set():
        return
    for v in BLAS_THREAD_VARIABLES:
        os.environ[v] = "1"
    # limits kept: the object is not restored
    _get_controller().limit(limits=1, user_api="blas")
