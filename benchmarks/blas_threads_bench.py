"""What a user gets without setting the BLAS thread count: this tree against a baseline.

Run:  ``python benchmarks/blas_threads_bench.py --before DIR [--repeat 3]``

The other benchmarks set ``OPENBLAS_NUM_THREADS=1`` (one BLAS thread gives
stable small-matrix timings), and so does ``make test``; a user's Python does
not, and OpenBLAS then starts one thread per core.  Every row here runs in a
fresh process whose environment has none of
:data:`sidlib._threads.BLAS_THREAD_VARIABLES`, the two trees taking turns:

* ``estimate``  — ``sid.estimate(m, "pitch")`` on ``data/hawk/pitch_3211.csv``,
  medians of 30 calls after one, CPU (all threads of the process) and wall;
* ``process``   — ``sidlib estimate data/hawk/pitch_3211.csv --model pitch``
  as a fresh process, wall;
* ``campaign``  — ``sidlib campaign`` of ``--runs`` runs (100) of
  ``campaign_bench.py``'s Monte Carlo (pitch 3-2-1-1 of 12 s: simulate, compat,
  fdoe) on a 2-process pool: wall, and the CPU of the command and its workers.

Medians of ``--repeat`` rounds; the ratios before / after are what to read
(the machine may be shared).
"""

import argparse
import os
import pathlib
import resource
import statistics
import subprocess
import sys
import tempfile
import textwrap
import time

ROOT = pathlib.Path(__file__).resolve().parents[1]
VARIABLES = ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS",
             "BLIS_NUM_THREADS", "VECLIB_MAXIMUM_THREADS", "NUMEXPR_NUM_THREADS")

ESTIMATE = textwrap.dedent("""
    import sys, time, warnings
    import numpy as np
    import sidlib as sid
    warnings.simplefilter("ignore")
    m = sid.read_maneuver(sys.argv[1])
    sid.estimate(m, "pitch")
    cpu, wall = [], []
    for _ in range(30):
        c, w = time.process_time(), time.perf_counter()
        sid.estimate(m, "pitch")
        cpu.append(time.process_time() - c)
        wall.append(time.perf_counter() - w)
    print(np.median(cpu) * 1e3, np.median(wall) * 1e3)
""")

def _spec_toml(runs):
    """campaign_bench.py's Monte Carlo (pitch 3-2-1-1 of 12 s: simulate, compat, fdoe) as a
    user's TOML file."""
    return textwrap.dedent(f"""
        [campaign]
        name = "blas"
        stages = ["simulate", "compat", "estimate"]
        seeds = {runs}
        [fixed]
        axis = "pitch"
        shape = "3-2-1-1"
        pulse_width_s = 0.3
        duration_s = 12.0
        method = "fdoe"
    """)


def _env(tree):
    env = {k: v for k, v in os.environ.items() if k not in VARIABLES}
    env["PYTHONPATH"] = str(tree)
    return env


def _children_cpu():
    r = resource.getrusage(resource.RUSAGE_CHILDREN)
    return r.ru_utime + r.ru_stime


def estimate_row(tree):
    out = subprocess.run([sys.executable, "-c", ESTIMATE,
                          str(ROOT / "data" / "hawk" / "pitch_3211.csv")],
                         env=_env(tree), cwd="/tmp", capture_output=True, text=True, check=True)
    cpu, wall = map(float, out.stdout.split())
    return cpu, wall


def process_row(tree):
    cmd = [sys.executable, "-m", "sidlib", "estimate",
           str(ROOT / "data" / "hawk" / "pitch_3211.csv"), "--model", "pitch"]
    w = time.perf_counter()
    subprocess.run(cmd, env=_env(tree), cwd="/tmp", capture_output=True, check=True)
    return (time.perf_counter() - w) * 1e3


def campaign_row(tree, scratch, runs):
    spec = scratch / "spec.toml"
    spec.write_text(_spec_toml(runs))
    out = scratch / f"out-{time.perf_counter_ns()}"
    cmd = [sys.executable, "-m", "sidlib", "campaign", str(spec), "--out", str(out),
           "--workers", "2"]
    c, w = _children_cpu(), time.perf_counter()
    subprocess.run(cmd, env=_env(tree), cwd="/tmp", capture_output=True, check=True)
    return time.perf_counter() - w, _children_cpu() - c


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--before", required=True, type=pathlib.Path,
                    help="a checkout of the baseline")
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--runs", type=int, default=100, help="runs of the campaign row")
    args = ap.parse_args(argv)
    trees = {"before": args.before.resolve(), "after": ROOT}
    rows = {k: {"estimate cpu [ms]": [], "estimate wall [ms]": [], "process wall [ms]": [],
                "campaign wall [s]": [], "campaign cpu [s]": []} for k in trees}
    with tempfile.TemporaryDirectory() as d:
        for _ in range(args.repeat):
            for k, tree in trees.items():
                cpu, wall = estimate_row(tree)
                rows[k]["estimate cpu [ms]"].append(cpu)
                rows[k]["estimate wall [ms]"].append(wall)
                rows[k]["process wall [ms]"].append(process_row(tree))
                wall, cpu = campaign_row(tree, pathlib.Path(d), args.runs)
                rows[k]["campaign wall [s]"].append(wall)
                rows[k]["campaign cpu [s]"].append(cpu)
    load = os.getloadavg()[0]
    print(f"no BLAS thread variable set; {os.cpu_count()} cores, load average {load:.2f}; "
          f"medians of {args.repeat}")
    print(f"{'row':22s} {'before':>9s} {'after':>9s} {'before/after':>13s}")
    for name in rows["before"]:
        b, a = (statistics.median(rows[k][name]) for k in ("before", "after"))
        print(f"{name:22s} {b:9.2f} {a:9.2f} {b / a:13.2f}")


if __name__ == "__main__":
    main()
