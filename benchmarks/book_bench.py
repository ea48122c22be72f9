"""Issue 12: where the book's time goes, per chapter and per cell, this tree against a baseline.

Run:  ``python benchmarks/book_bench.py [--before DIR] [--repeat N] [--only 01 04 ...] [--top K]``

Each chapter's code cells (read with nbformat) run, in order, in one fresh
Python process with ``PYTHONPATH`` set to the tree (its own ``book/`` and its
own ``sidlib``), ``MPLBACKEND=Agg`` and one BLAS thread, with ``output_dir``
set to a temporary folder as ``sidlib book`` sets it (so figures and tables
are written, as in a book run).  A cell's last expression is formatted as
Jupyter would (``_repr_html_``/``_repr_png_`` or ``repr``).  Each cell is
timed in CPU time (``time.process_time`` plus the CPU of waited-for child
processes: chapter 06 runs its campaign on a process pool); ``start``, the
interpreter's own start, is in each chapter's total (the imports of the
chapter's first code cell are in that cell; nbformat's import is in neither).

With ``--before DIR`` every chapter runs in both trees, the trees taking
turns, ``--repeat`` times each; medians are printed per chapter with the
ratio before / after, and the ``--top`` costliest cells of the tree.
The machine may be shared: read the ratios.
"""

import argparse
import json
import os
import pathlib
import statistics
import subprocess
import sys
import tempfile

ROOT = pathlib.Path(__file__).resolve().parents[1]

# The child: run one notebook's code cells, print one JSON line of times.
_CHILD = r"""
import ast, json, os, sys, time
t_start = time.process_time()     # the interpreter's start (a kernel's start stands in for it)
import nbformat
path, out = sys.argv[1], sys.argv[2]
nb = nbformat.read(path, as_version=4)
cells = [c for c in nb.cells if c.cell_type == "code"]
ns = {"__name__": "__main__"}

def cpu():
    t = os.times()
    return time.process_time() + t.children_user + t.children_system

def show(value):
    if value is None:
        return
    for meth in ("_repr_html_", "_repr_png_"):
        f = getattr(value, meth, None)
        if f is not None:
            f()
            return
    repr(value)

times = []
t_first = cpu()
for i, c in enumerate(cells):
    src = c.source
    tree = ast.parse(src)
    last = None
    if tree.body and isinstance(tree.body[-1], ast.Expr):
        last = ast.Expression(tree.body.pop().value)
    t0 = cpu()
    exec(compile(tree, f"<cell {i}>", "exec"), ns)
    if i == 0:                       # the parameters cell, then papermill's injected one
        ns["output_dir"] = out
    if last is not None:
        show(eval(compile(last, f"<cell {i}>", "eval"), ns))
    times.append(cpu() - t0)
print(json.dumps({"start": t_start, "cells": times}))
"""


def run_chapter(tree, stem):
    """CPU times [s] of one chapter in ``tree``: ``{"start": s, "cells": [s, ...]}``."""
    env = {**os.environ, "PYTHONPATH": str(tree), "MPLBACKEND": "Agg",
           "OPENBLAS_NUM_THREADS": "1", "OMP_NUM_THREADS": "1", "MKL_NUM_THREADS": "1",
           "PYTHONWARNINGS": "ignore"}
    with tempfile.TemporaryDirectory(prefix="book_bench_") as out:
        proc = subprocess.run([sys.executable, "-c", _CHILD, str(pathlib.Path(tree) / "book" / f"{stem}.ipynb"),
                               out], env=env, cwd=out, capture_output=True, text=True)
    if proc.returncode:
        raise SystemExit(f"{tree} {stem}: failed\n{proc.stderr[-3000:]}")
    return json.loads(proc.stdout.strip().splitlines()[-1])


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--before", help="baseline tree (a checkout with sidlib/ and book/)")
    ap.add_argument("--repeat", type=int, default=2)
    ap.add_argument("--only", nargs="*", help="chapter stems (prefixes), default all")
    ap.add_argument("--top", type=int, default=3, help="costliest cells shown per chapter")
    args = ap.parse_args(argv)
    stems = sorted(p.stem for p in (ROOT / "book").glob("[0-9][0-9]*.ipynb"))
    if args.only:
        stems = [s for s in stems if any(s.startswith(o) for o in args.only)]
    trees = {"after": ROOT}
    if args.before:
        trees = {"before": pathlib.Path(args.before), "after": ROOT}
    print(f"load average at start: {os.getloadavg()[0]:.2f}", flush=True)
    totals = {k: 0.0 for k in trees}
    head = f"{'chapter':18s}" + "".join(f"{k:>9s}" for k in trees) + ("    ratio" if args.before else "")
    print(head + "   [CPU s, median of %d: interpreter start + cells]" % args.repeat)
    detail = []
    for stem in stems:
        runs = {k: [] for k in trees}
        for _ in range(args.repeat):
            for k, tree in trees.items():           # the trees take turns
                runs[k].append(run_chapter(tree, stem))
        med = {}
        for k, rs in runs.items():
            cells = [statistics.median(r["cells"][i] for r in rs) for i in range(len(rs[0]["cells"]))]
            med[k] = {"start": statistics.median(r["start"] for r in rs), "cells": cells,
                      "total": statistics.median(r["start"] + sum(r["cells"]) for r in rs)}
            totals[k] += med[k]["total"]
        line = f"{stem:18s}" + "".join(f"{med[k]['total']:9.2f}" for k in trees)
        if args.before:
            line += f"{med['before']['total'] / med['after']['total']:9.2f}"
        print(line, flush=True)
        a = med["after"]["cells"]
        top = sorted(range(len(a)), key=lambda i: -a[i])[:args.top]
        for i in top:
            row = f"  {stem} cell {i:2d}: after {a[i]:.2f}"
            if args.before and len(med["before"]["cells"]) == len(a):
                b = med["before"]["cells"][i]
                row += f"  before {b:.2f}  ratio {b / a[i] if a[i] else float('nan'):.2f}"
            detail.append(row)
    line = f"{'total':18s}" + "".join(f"{totals[k]:9.2f}" for k in trees)
    if args.before:
        line += f"{totals['before'] / totals['after']:9.2f}"
    print(line)
    print("costliest cells (median CPU s):")
    print("\n".join(detail))
    print(f"load average at end: {os.getloadavg()[0]:.2f}")


if __name__ == "__main__":
    main()
