"""Benchmark of campaigns: a Monte Carlo of simulate, compat, fdoe, three ways.

Run:  ``python benchmarks/campaign_bench.py [--runs 1000] [--workers 2]``

Reports runs per second for the same sweep (pitch 3-2-1-1, ``--runs`` seeds):

* serial — one run after another in this process (the baseline: what a
  loop over :func:`sidlib.rig.simulate_maneuver`, compat and estimate does);
* pool — :func:`sidlib.campaign.run_campaign` on a local process pool;
* dask — the same on a Dask LocalCluster with ``--workers`` workers;

and prints the ratios to the serial baseline.  Every run uses one BLAS thread.
"""

import os

for _v in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_v, "1")          # one core per run

import argparse
import tempfile
import time
import warnings

import sidlib as sid
import sidlib.campaign as camp


def _spec(n, duration_s):
    return camp.load_spec({
        "campaign": {"name": "bench", "stages": ["simulate", "compat", "estimate"], "seeds": n},
        "fixed": {"axis": "pitch", "shape": "3-2-1-1", "pulse_width_s": 0.3,
                  "duration_s": duration_s, "method": "fdoe"}})


def simulate(seed, duration_s=12.0):
    """The maneuver of one run: pitch 3-2-1-1 on the virtual rig."""
    return sid.rig.simulate_maneuver("pitch", "3-2-1-1", pulse_width_s=0.3,
                                     duration_s=duration_s, seed=seed)


def one_run(seed, duration_s=12.0):
    """One run of the sweep: simulate, compat, fdoe."""
    m = simulate(seed, duration_s)
    c = sid.compat.estimate_compatibility(m, gyros=["q"])
    return sid.estimation.estimate(m, "pitch", method="fdoe", compat=c)


def _serial(n, duration_s):
    t0 = time.perf_counter()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        for seed in range(n):
            one_run(seed, duration_s)
    return time.perf_counter() - t0


def _campaign(n, duration_s, workers, dask):
    with tempfile.TemporaryDirectory() as d:
        t0 = time.perf_counter()
        res = camp.run_campaign(_spec(n, duration_s), os.path.join(d, "out"), workers=workers,
                                dask=dask, progress=False)
        wall = time.perf_counter() - t0
    assert res.finished == n and res.failed == 0, res.summary_line()
    return wall


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=1000, help="Monte Carlo runs (default 1000)")
    ap.add_argument("--serial-runs", type=int, default=None,
                    help="runs of the serial baseline (default --runs; its rate is per run)")
    ap.add_argument("--workers", type=int, default=2, help="pool and Dask workers (default 2)")
    ap.add_argument("--duration", type=float, default=12.0, help="record length [s]")
    a = ap.parse_args()
    _serial(1, a.duration)                  # warm-up: imports
    ns = a.serial_runs or a.runs
    rates = {"serial": ns / _serial(ns, a.duration)}
    print(f"serial: {rates['serial']:.2f} runs/s ({ns} runs)", flush=True)
    rates["pool"] = a.runs / _campaign(a.runs, a.duration, a.workers, None)
    print(f"pool ({a.workers} processes): {rates['pool']:.2f} runs/s", flush=True)
    rates["dask"] = a.runs / _campaign(a.runs, a.duration, a.workers, "local")
    print(f"dask LocalCluster ({a.workers} workers): {rates['dask']:.2f} runs/s", flush=True)
    print(f"ratios to serial: pool {rates['pool'] / rates['serial']:.2f}x, "
          f"dask {rates['dask'] / rates['serial']:.2f}x  ({os.cpu_count()} CPUs)")


if __name__ == "__main__":
    main()
