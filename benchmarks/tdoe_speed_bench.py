"""Issue 12, tdoe rows: this tree against a named baseline, the trees taking turns.

Run:  ``python benchmarks/tdoe_speed_bench.py --before DIR [--rounds R] [--repeat N]``

``--before DIR`` is a checkout of the previous implementation (for example
``git -C /work/main archive main | tar -x -C /tmp/base-h-12h``).  Each round
runs every row in a fresh process of each tree in turn (one-thread BLAS), N
timed calls after a warm-up, CPU time (``time.process_time``); the median over
all rounds' calls is printed with the ratio before / after, and the largest
relative difference of the estimates, standard errors and corrected standard
errors between the trees.  Rows:

* ``tdoe_nl``       — tdoe of the nonlinear longitudinal model (4 states, 11
  parameters, 600 samples; :func:`estimation_bench.longitudinal_case`), the
  default corrected bound (autoregressive); speed_bench's ``tdoe_nl`` row;
* ``tdoe_nl_plain`` — the same with ``colored=False`` (the fit alone);
* ``tdoe_nl_mk``    — the same with ``colored="morelli-klein"``;
* ``ar_bound``      — :func:`sidlib.mle.autoregressive_residual_covariance` alone
  on that fit's residuals;
* ``pitch_tdoe``    — ``sid.estimate(read_maneuver("data/hawk/pitch_3211.csv"),
  "pitch", method="tdoe")`` (the rig pitch model, 1200 samples).

The machine may be shared: read the ratios, and the load printed with them.
"""

import os

for _v in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_v, "1")          # one core: stable small-matrix timings

import argparse
import json
import pathlib
import subprocess
import sys
import time
import warnings

import numpy as np

ROOT = pathlib.Path(__file__).resolve().parents[1]
ROWS = ("tdoe_nl", "tdoe_nl_plain", "tdoe_nl_mk", "ar_bound", "pitch_tdoe")


def _times(fn, repeat):
    fn()                                    # warm-up (imports, caches)
    ts = []
    for _ in range(repeat):
        t0 = time.process_time()
        fn()
        ts.append(time.process_time() - t0)
    return ts


def _result(r):
    return [np.asarray(r.params, float).tolist(), np.asarray(r.std_errors, float).tolist(),
            np.asarray(r.std_errors_corrected, float).tolist()
            if r.std_errors_corrected is not None else []]


def in_process(repeat):
    """Times [s] and results of the rows in the tree on sys.path."""
    sys.path.insert(0, str(pathlib.Path(__file__).resolve().parent))
    import sidlib as sid
    from estimation_bench import longitudinal_case
    from sidlib import mle
    out, res = {}, {}
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        lon, t, de, z, start = longitudinal_case()
        for row, colored in (("tdoe_nl", True), ("tdoe_nl_plain", False),
                             ("tdoe_nl_mk", "morelli-klein")):
            def fit(colored=colored):
                return sid.estimation.tdoe(t, de[None], z, lon, start=start, colored=colored)
            out[row] = _times(fit, repeat)
            res[row] = _result(fit())
        cap = {}
        orig = mle.autoregressive_residual_covariance

        def grab(v, dv, s, M_inv, **kw):
            cap["args"] = (v, dv, s, M_inv)
            return orig(v, dv, s, M_inv, **kw)
        mle.autoregressive_residual_covariance = grab
        sid.estimation.tdoe(t, de[None], z, lon, start=start)
        mle.autoregressive_residual_covariance = orig
        out["ar_bound"] = _times(lambda: orig(*cap["args"]), repeat)
        res["ar_bound"] = [np.sqrt(np.diag(orig(*cap["args"]))).tolist()]
        m = sid.read_maneuver(ROOT / "data" / "hawk" / "pitch_3211.csv")
        out["pitch_tdoe"] = _times(lambda: sid.estimate(m, "pitch", method="tdoe"), repeat)
        res["pitch_tdoe"] = _result(sid.estimate(m, "pitch", method="tdoe"))
    return {"times": out, "results": res}


def run_tree(tree, repeat):
    """One fresh process of ``tree`` (its sidlib first on the path): times and results."""
    res = subprocess.run([sys.executable, __file__, "--worker", str(repeat)], check=True,
                         env=dict(os.environ, PYTHONPATH=str(tree)), cwd=tree,
                         capture_output=True, text=True)
    return json.loads(res.stdout.strip().splitlines()[-1])


def _rel(a, b):
    a, b = np.asarray(a, float), np.asarray(b, float)
    return float(np.max(np.abs(a - b) / np.maximum(np.abs(b), 1e-300))) if b.size else 0.0


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--before", type=pathlib.Path, help="checkout of the baseline")
    ap.add_argument("--rounds", type=int, default=3, help="turns of each tree")
    ap.add_argument("--repeat", type=int, default=7, help="timed calls per turn")
    a = ap.parse_args()
    trees = [ROOT] + ([a.before.resolve()] if a.before else [])
    times = {tree: {k: [] for k in ROWS} for tree in trees}
    results = {}
    for _ in range(a.rounds):
        for tree in trees:
            r = run_tree(tree, a.repeat)
            for k in ROWS:
                times[tree][k] += r["times"][k]
            results[tree] = r["results"]
    print(f"load average {os.getloadavg()[0]:.1f} / {os.getloadavg()[1]:.1f} (1 / 5 min), "
          f"{a.rounds} rounds x {a.repeat} calls per tree, CPU-time medians")
    print(f"{'row':<15}{'before [ms]':>12}{'after [ms]':>12}{'before/after':>14}"
          f"{'  max rel. diff (est / s.e. / corrected s.e.)'}")
    for k in ROWS:
        after = 1e3 * float(np.median(times[ROOT][k]))
        if a.before:
            before = 1e3 * float(np.median(times[trees[-1]][k]))
            diffs = " / ".join(f"{_rel(x, y):.1e}" for x, y in
                               zip(results[ROOT][k], results[trees[-1]][k]))
            print(f"{k:<15}{before:>12.1f}{after:>12.1f}{before / after:>14.2f}  {diffs}")
        else:
            print(f"{k:<15}{'-':>12}{after:>12.1f}{'-':>14}")


if __name__ == "__main__":
    if sys.argv[1:2] == ["--worker"]:        # one tree's turn, in its own process
        print(json.dumps(in_process(int(sys.argv[2]))))
    else:
        main()
