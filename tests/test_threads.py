"""sidlib's fits run on one BLAS thread unless the user set the count (sidlib._threads).

Threaded BLAS on sidlib's small matrices cost 2-3 times the CPU of a fit, and up to 9
times its wall time on a shared machine (benchmarks/blas_threads_bench.py).  The suite
runs with OPENBLAS_NUM_THREADS=1 (Makefile): each test here removes the variables and
starts the BLAS at two threads, as a user's Python would on a 2-core machine.
"""

import concurrent.futures as cf
import threading
import warnings

import numpy as np
import pytest
from threadpoolctl import ThreadpoolController

import sidlib as sid
from sidlib import _threads
from sidlib.estimation import output_error

ROOT = __import__("pathlib").Path(__file__).resolve().parents[1]


def _blas_threads():
    return max(i["num_threads"] for i in ThreadpoolController().info()
               if i["user_api"] == "blas")


@pytest.fixture
def two_threads(monkeypatch):
    """No thread variable in the environment and the BLAS at two threads."""
    for v in _threads.BLAS_THREAD_VARIABLES:
        monkeypatch.delenv(v, raising=False)
    limit = ThreadpoolController().limit(limits=2, user_api="blas")
    if _blas_threads() < 2:
        limit.restore_original_limits()
        pytest.skip("this BLAS runs on one thread only")
    yield
    limit.restore_original_limits()


def test_a_block_runs_on_one_blas_thread_and_the_count_comes_back(two_threads):
    with _threads.one_blas_thread():
        assert _blas_threads() == 1
        with _threads.one_blas_thread():           # nested: nothing more
            assert _blas_threads() == 1
        assert _blas_threads() == 1
    assert _blas_threads() == 2


def test_a_count_the_user_set_is_kept(two_threads, monkeypatch):
    monkeypatch.setenv("OMP_NUM_THREADS", "2")
    with _threads.one_blas_thread():
        assert _blas_threads() == 2


def test_another_python_thread_leaves_the_count_alone(two_threads):
    # OpenBLAS has one pool per process: threads that limit it in turn undo each other
    seen = []

    def work():
        with _threads.one_blas_thread():
            seen.append(_blas_threads())

    th = threading.Thread(target=work)
    th.start()
    th.join()
    assert seen == [2]


def test_sid_estimate_fits_on_one_blas_thread_and_restores_the_users(two_threads,
                                                                      monkeypatch):
    seen = []
    inner = output_error.frequency_result

    def spy(*args, **kwargs):
        seen.append(_blas_threads())
        return inner(*args, **kwargs)

    monkeypatch.setattr(output_error, "frequency_result", spy)
    m = sid.read_maneuver(ROOT / "data" / "hawk" / "pitch_3211.csv")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        sid.estimate(m, "pitch")
    assert seen == [1]
    assert _blas_threads() == 2


def test_an_error_in_the_fit_restores_the_count(two_threads):
    with pytest.raises(sid.ModelError):
        sid.estimate((np.arange(10.0), np.zeros((1, 10)), np.zeros((2, 10))), "no_such_model")
    assert _blas_threads() == 2


def _worker_threads():
    return _blas_threads()


def test_a_campaign_pool_worker_runs_on_one_blas_thread(two_threads):
    from sidlib.campaign import _init_worker
    with cf.ProcessPoolExecutor(max_workers=1, initializer=_init_worker) as ex:
        assert ex.submit(_worker_threads).result() == 1
