"""This round's parts of the estimate path, this tree against a baseline: minimum CPU times.

Run:  ``python benchmarks/min_ab_bench.py --before DIR [--rounds 4] [--repeat 300]``

On a loaded 2-core machine the medians of ``speed_bench.py`` move by 10-20 %
from run to run; the minimum of many repeats of a millisecond call is what
the code costs when it is not interrupted.  Each tree runs in its own
process, the trees taking turns ``--rounds`` times; per part the smallest
minimum and the median of the medians are printed, with the ratios.  Parts
(``data/hawk/pitch_3211.csv``): ``read_maneuver``; ``held_response`` (the
servo of its sidecar on the held command, :func:`sidlib.actuator._held_response`);
``prepare`` (``prepare_maneuver``: servo and limit warning); ``estimate``
(``sid.estimate(m, "pitch")``); ``cli`` (``sidlib.cli.main`` in-process,
read + estimate + table).
"""

import os

for _v in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_v, "1")          # one core: stable small-matrix timings

import argparse
import contextlib
import io
import json
import pathlib
import sys
import time
import warnings

import numpy as np

sys.path.insert(0, str(pathlib.Path(__file__).resolve().parent))
from speed_bench import run_tree  # noqa: E402  (the sibling script)

ROOT = pathlib.Path(__file__).resolve().parents[1]
CSV = ROOT / "data" / "hawk" / "pitch_3211.csv"
PARTS = ("read_maneuver", "held_response", "prepare", "estimate", "cli")


def in_process(repeat):
    """{part: (min, median)} [s] in the tree on sys.path."""
    import sidlib as sid
    import sidlib.cli
    from sidlib import actuator
    from sidlib.estimation import common

    warnings.simplefilter("ignore")
    m = sid.read_maneuver(CSV)
    model = sid.models.pitch_model(m.airspeed_mps)
    servo = common._servo_of(m, None, ["eta"])["eta"]

    def cli():
        with contextlib.redirect_stdout(io.StringIO()):
            sidlib.cli.main(["estimate", str(CSV), "--model", "pitch"])

    jobs = {"read_maneuver": lambda: sid.read_maneuver(CSV),
            "held_response": lambda: actuator._held_response(servo, m.t, m["eta_cmd"], 10),
            "prepare": lambda: common.prepare_maneuver(m, model),
            "estimate": lambda: sid.estimate(m, "pitch"),
            "cli": cli}
    out = {}
    for k in PARTS:
        f = jobs[k]
        for _ in range(20):
            f()
        ts = []
        for _ in range(repeat):
            t0 = time.process_time()
            f()
            ts.append(time.process_time() - t0)
        out[k] = (min(ts), float(np.median(ts)))
    return out


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--before", type=pathlib.Path, required=False)
    ap.add_argument("--rounds", type=int, default=4)
    ap.add_argument("--repeat", type=int, default=300)
    ap.add_argument("--in-process", action="store_true", help=argparse.SUPPRESS)
    a = ap.parse_args()
    if a.in_process:
        print(json.dumps(in_process(a.repeat)))
        return
    trees = ([a.before.resolve()] if a.before else []) + [ROOT]
    runs = {tree: [] for tree in trees}
    for _ in range(a.rounds):
        for tree in trees:
            runs[tree].append(run_tree(tree, a.repeat, script=__file__))
    best = {tree: {k: (min(r[k][0] for r in rs), float(np.median([r[k][1] for r in rs])))
                   for k in PARTS} for tree, rs in runs.items()}
    after = best[ROOT]
    before = best[trees[0]] if a.before else None
    print(f"{'part':<15}{'before min/med [ms]':>21}{'after min/med [ms]':>21}{'ratio min/med':>16}")
    for k in PARTS:
        am, ad = after[k]
        if before:
            bm, bd = before[k]
            print(f"{k:<15}{1e3 * bm:>12.2f} /{1e3 * bd:>6.2f}{1e3 * am:>13.2f} /{1e3 * ad:>6.2f}"
                  f"{bm / am:>10.2f} /{bd / ad:>5.2f}")
        else:
            print(f"{k:<15}{'-':>21}{1e3 * am:>13.2f} /{1e3 * ad:>6.2f}")


if __name__ == "__main__":
    main()
