"""One campaign run in its parts, this tree against a named baseline, the trees taking turns.

Run:  ``python benchmarks/run_parts_bench.py --before DIR [--rounds 6] [--batch 5]``

``--before DIR`` is a checkout of the previous implementation (for example
``git archive main | tar -x -C /tmp/before12e``).  One worker process per
tree stays alive for the whole run; the workers take turns, ``--batch`` calls
of one part at a time, for ``--rounds`` rounds, so that a change of the
machine's load falls on both trees alike.  Parts (CPU time per call, medians):

* ``run``             — :func:`campaign_bench.one_run` (simulate + compat + fdoe);
* ``simulate``        — :func:`campaign_bench.simulate` alone;
* ``compat``          — ``sid.compat.estimate_compatibility(m, gyros=["q"])``
  on simulated records;
* ``estimate_compat`` — ``sid.estimation.estimate(m, "pitch", method="fdoe",
  compat=c)`` on them (prepare with the servo and the gyro correction, fdoe).

Every worker uses one BLAS thread.  On a shared machine read the ratios.
"""

import argparse
import json
import os
import pathlib
import subprocess
import sys
import time
import warnings

HERE = pathlib.Path(__file__).resolve().parent
ROOT = HERE.parent
PARTS = ("run", "simulate", "compat", "estimate_compat")


def worker():
    """Serve ``<part> <n>`` lines from stdin with a JSON list of n CPU times [s]."""
    for v in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
        os.environ[v] = "1"
    sys.path.insert(0, str(HERE))
    import campaign_bench as cb                  # the tree's sidlib, from PYTHONPATH
    import sidlib as sid

    warnings.simplefilter("ignore")
    records = [cb.simulate(1000 + i) for i in range(5)]
    corrections = [sid.compat.estimate_compatibility(m, gyros=["q"]) for m in records]
    seeds = iter(range(10 ** 6))
    jobs = {
        "run": lambda i: cb.one_run(next(seeds)),
        "simulate": lambda i: cb.simulate(next(seeds)),
        "compat": lambda i: sid.compat.estimate_compatibility(records[i % 5], gyros=["q"]),
        "estimate_compat": lambda i: sid.estimation.estimate(
            records[i % 5], "pitch", method="fdoe", compat=corrections[i % 5]),
    }
    serve(jobs)


def serve(jobs):
    """Warm every job up, then answer ``<part> <n>`` lines from stdin with n CPU times [s]."""
    for job in jobs.values():
        job(0)                                   # warm-up: imports, caches
    for line in sys.stdin:
        part, n = line.split()
        times = []
        for i in range(int(n)):
            t0 = time.process_time()
            jobs[part](i)
            times.append(time.process_time() - t0)
        print(json.dumps(times), flush=True)


def take_turns(script, trees, parts, rounds, batch):
    """Median CPU time [ms] of each part in each tree, one ``script --worker`` per tree.

    The workers take turns, ``batch`` calls of one part at a time, for
    ``rounds`` rounds, so that a change of the machine's load falls on every
    tree alike.  Returns ``{tree_key: {part: ms}}``.
    """
    import numpy as np

    procs = {k: subprocess.Popen([sys.executable, str(script), "--worker"], cwd=tree, text=True,
                                 stdin=subprocess.PIPE, stdout=subprocess.PIPE,
                                 env=dict(os.environ, PYTHONPATH=str(tree)))
             for k, tree in trees.items()}
    times = {k: {p: [] for p in parts} for k in trees}
    try:
        for _ in range(rounds):
            for part in parts:
                for k, p in procs.items():
                    p.stdin.write(f"{part} {batch}\n")
                    p.stdin.flush()
                    times[k][part].extend(json.loads(p.stdout.readline()))
    finally:
        for p in procs.values():
            p.stdin.close()
            p.wait()
    return {k: {p: 1e3 * float(np.median(v)) for p, v in t.items()} for k, t in times.items()}


def print_ratios(res, parts):
    """The table: before, after [ms] and before/after per part."""
    print(f"{'part':<16}{'before [ms]':>12}{'after [ms]':>12}{'before/after':>14}")
    for part in parts:
        b, f = res["before"][part], res["after"][part]
        print(f"{part:<16}{b:>12.2f}{f:>12.2f}{b / f:>14.2f}")


def cli(script, worker, parts, description, rounds=6):
    """The command line of a parts benchmark: ``--before DIR [--rounds] [--batch]``."""
    ap = argparse.ArgumentParser(description=description)
    ap.add_argument("--before", type=pathlib.Path, help="checkout of the baseline (required)")
    ap.add_argument("--rounds", type=int, default=rounds)
    ap.add_argument("--batch", type=int, default=5)
    ap.add_argument("--worker", action="store_true", help=argparse.SUPPRESS)
    a = ap.parse_args()
    if a.worker:
        worker()
        return
    if a.before is None:
        ap.error("--before DIR is required")
    trees = {"before": a.before.resolve(), "after": ROOT}
    print_ratios(take_turns(script, trees, parts, a.rounds, a.batch), parts)


def main():
    cli(__file__, worker, PARTS, __doc__.splitlines()[0])

if __name__ == "__main__":
    main()
