"""The campaign runner's own cost per run: this tree against a baseline tree, in one run.

Run:  ``python benchmarks/campaign_overhead.py --before DIR [--runs 1000] [--repeat 3]``

``run_campaign`` on a sweep of ``--runs`` seeds (pitch 3-2-1-1, simulate +
compat + fdoe) with the run itself replaced by its recorded rows (one real
run, done once), so that what is timed is what the runner adds to every
run: dispatch to the process pool (2 workers), the run's Parquet file, and
the assembly of ``results.parquet``.  Each tree is timed in its own
process, the trees taking turns; wall-time medians of ``--repeat``.
``--before DIR`` is a checkout of the previous implementation (for example
``git archive main | tar -x -C /tmp/before``).
"""

import os

for _v in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_v, "1")

import argparse
import json
import pathlib
import subprocess
import sys
import tempfile
import time

ROOT = pathlib.Path(__file__).resolve().parents[1]

_CHILD = r"""
import json, sys, tempfile, time, warnings
import sidlib.campaign as camp
warnings.simplefilter("ignore")
n = int(sys.argv[1])
spec = camp.load_spec({"campaign": {"name": "overhead", "stages": ["simulate", "compat", "estimate"],
                                    "seeds": n},
                       "fixed": {"axis": "pitch", "shape": "3-2-1-1", "pulse_width_s": 0.3,
                                 "method": "fdoe"}})
rid0, seed0, keys0 = spec.run_table()[0]
_, rows0, vrows0 = camp._execute(rid0, seed0, keys0, spec.stages, str(spec.base_dir), None, "")
def canned(run_id, seed, keys, stages, base_dir, notebook, out_dir, models=None):
    return run_id, [dict(r) for r in rows0], []
camp._execute = canned          # the pool forks: its workers see the canned run too
with tempfile.TemporaryDirectory() as d:
    t0 = time.perf_counter()
    res = camp.run_campaign(spec, d + "/out", workers=2, progress=False)
    wall = time.perf_counter() - t0
assert res.finished == n and len(res.results) == n * len(rows0)
print(json.dumps({"wall_s": wall}))
"""


def one(tree, n):
    env = dict(os.environ, PYTHONPATH=str(tree))
    out = subprocess.run([sys.executable, "-c", _CHILD, str(n)], env=env, check=True,
                         capture_output=True, text=True, cwd=tempfile.gettempdir())
    return json.loads(out.stdout.strip().splitlines()[-1])["wall_s"]


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--before", type=pathlib.Path, required=True)
    ap.add_argument("--runs", type=int, default=1000)
    ap.add_argument("--repeat", type=int, default=3)
    a = ap.parse_args(argv)
    times = {"before": [], "after": []}
    for _ in range(a.repeat):
        times["before"].append(one(a.before, a.runs))
        times["after"].append(one(ROOT, a.runs))
    med = {k: sorted(v)[len(v) // 2] for k, v in times.items()}
    print(f"runner overhead for {a.runs} runs (2 workers, wall, median of {a.repeat}):")
    for k in ("before", "after"):
        print(f"  {k:6s} {med[k]:7.2f} s  ({1e3 * med[k] / a.runs:.2f} ms per run)")
    print(f"  before/after {med['before'] / med['after']:.2f}")


if __name__ == "__main__":
    main()
