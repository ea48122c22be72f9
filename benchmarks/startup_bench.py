"""Issue 12: where the fresh-process time of ``sidlib estimate`` goes, this tree against a baseline.

Run:  ``python benchmarks/startup_bench.py [--before DIR] [--repeat N]``

Wall-time medians of N fresh processes, every command taking its turn run by
run (so that a change of the machine's load falls on all of them):

* ``python``        — ``python -c pass`` (the interpreter alone);
* ``numpy``         — ``import numpy``;
* ``numpy+scipy.linalg`` — ``import numpy, scipy.linalg`` (what the servo's and the time
  response's matrix exponential, :func:`scipy.linalg.expm`, cost to import);
* ``numpy+pandas``  — ``import numpy, pandas``;
* ``estimate``      — ``sidlib estimate data/hawk/pitch_3211.csv --model pitch``
  in this tree and in ``--before``, with the ratio before / after.

It then prints which heavy packages each tree's estimate leaves in
``sys.modules``.  One-thread BLAS, as the other benchmarks.
"""

import os

for _v in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_v, "1")          # one core, as the other benchmarks

import argparse
import json
import pathlib
import subprocess
import sys
import time

import numpy as np

ROOT = pathlib.Path(__file__).resolve().parents[1]
CSV = ROOT / "data" / "hawk" / "pitch_3211.csv"
ESTIMATE = ["-m", "sidlib", "estimate", str(CSV), "--model", "pitch"]
PROBE = ("import contextlib, io, json, sys, sidlib.cli\n"
         "with contextlib.redirect_stdout(io.StringIO()):\n"
         f"    sidlib.cli.main({ESTIMATE[2:]!r})\n"
         "print(json.dumps(sorted(m for m in ('pandas', 'scipy', 'scipy.linalg', 'matplotlib',"
         " 'control', 'pyarrow') if m in sys.modules)))")


def _wall(args, tree):
    env = dict(os.environ, PYTHONPATH=str(tree))
    t0 = time.perf_counter()
    subprocess.run([sys.executable, *args], env=env, check=True, cwd=tree,
                   stdout=subprocess.DEVNULL)
    return time.perf_counter() - t0


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--before", type=pathlib.Path, help="checkout of the baseline")
    ap.add_argument("--repeat", type=int, default=9)
    a = ap.parse_args()
    rows = {"python": (["-c", "pass"], ROOT), "numpy": (["-c", "import numpy"], ROOT),
            "numpy+scipy.linalg": (["-c", "import numpy, scipy.linalg"], ROOT),
            "numpy+pandas": (["-c", "import numpy, pandas"], ROOT),
            "estimate (after)": (ESTIMATE, ROOT)}
    if a.before:
        rows["estimate (before)"] = (ESTIMATE, a.before.resolve())
    for args, tree in rows.values():                 # warm the file caches and .pyc
        _wall(args, tree)
    ts = {k: [] for k in rows}
    for _ in range(a.repeat):
        for k, (args, tree) in rows.items():
            ts[k].append(_wall(args, tree))
    med = {k: float(np.median(v)) for k, v in ts.items()}
    print(f"{'command':<22}{'wall [ms]':>10}")
    for k, v in med.items():
        print(f"{k:<22}{1e3 * v:>10.0f}")
    if a.before:
        print(f"estimate before/after: {med['estimate (before)'] / med['estimate (after)']:.2f}")
    for name, tree in [("after", ROOT)] + ([("before", a.before.resolve())] if a.before else []):
        env = dict(os.environ, PYTHONPATH=str(tree))
        out = subprocess.run([sys.executable, "-c", PROBE], env=env, cwd=tree, check=True,
                             capture_output=True, text=True).stdout.strip().splitlines()[-1]
        print(f"heavy packages left imported by the estimate ({name}): {json.loads(out)}")


if __name__ == "__main__":
    main()
