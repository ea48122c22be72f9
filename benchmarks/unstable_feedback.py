"""An open-loop unstable short period flown under feedback: what each method says, over seeds.

Run:  ``python benchmarks/unstable_feedback.py [--seeds 30] [--seed0 0] [--gust 0.02]
[--ma 5] [--gain 0.8] [--no-fem]``

The records are the tests' (``tests/short_period.feedback_record``: the generic
short period with Ma = +5 (``--ma``), elevator = 3-2-1-1 command + 0.8 (``--gain``) * measured alpha,
held between samples, a white gust of 0.02 rad/sqrt(s) on alpha' (``--gust``),
20 s at 50 Hz).  Every record is fitted by ``sid.estimate`` with tdoe (counted: refused,
and why; kept), fdoe and fem (``hold="zoh"``, ``bias=["alpha", "q"]``, the
cure tdoe names); printed per method and parameter: bias / scatter and
scatter / median s.e. (plain and corrected), and for fdoe and fdee the
warnings of the fits.
"""

import os

for _v in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_v, "1")

import argparse
import collections
import pathlib
import re
import sys
import warnings

import numpy as np

import sidlib as sid

sys.path.insert(0, str(pathlib.Path(__file__).resolve().parents[1] / "tests"))
from short_period import SP_TOML, UNSTABLE_TRUTH, feedback_record  # noqa: E402


def _fit(m, model, **kw):
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        try:
            r = sid.estimate(m, model, **kw)
        except sid.exceptions.SidlibError as e:
            return None, str(e), []
    # the warnings without their numbers, to count them
    return r, None, sorted({re.sub(r"-?[0-9][0-9.e+-]*", "#", str(w.message).split(": ", 1)[-1])[:90]
                            for w in caught if issubclass(w.category, sid.exceptions.FitWarning)})


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, default=30)
    ap.add_argument("--seed0", type=int, default=0)
    ap.add_argument("--gust", type=float, default=0.02, help="rad/sqrt(s) on alpha'")
    ap.add_argument("--ma", type=float, default=UNSTABLE_TRUTH["Ma"], help="Ma, 1/s^2")
    ap.add_argument("--gain", type=float, default=0.8, help="alpha feedback, rad/rad")
    ap.add_argument("--no-fem", action="store_true", help="leave fem out (~2 s a record)")
    a = ap.parse_args(argv)
    model = sid.modelfile.model_from_toml(SP_TOML)
    truth = dict(UNSTABLE_TRUTH, Ma=a.ma)
    methods = {"tdoe": dict(method="tdoe"), "fdoe": dict(method="fdoe"),
               "fdee": dict(method="fdee")}
    if not a.no_fem:
        methods["fem"] = dict(method="fem", hold="zoh", bias=["alpha", "q"])
    fits = collections.defaultdict(list)
    refusals = collections.Counter()
    warned = collections.defaultdict(collections.Counter)
    for s in range(a.seed0, a.seed0 + a.seeds):
        m = feedback_record(s, truth=truth, gust=a.gust, gain=a.gain)
        for name, kw in methods.items():
            r, err, fw = _fit(m, model, **kw)
            if err is not None:
                why = ("contradicts its fdoe start" if "chi-squared" in err
                       else "singular, names fem" if "flown under feedback" in err
                       else err[:80])
                refusals[f"{name}: {why}"] += 1
                continue
            fits[name].append(r)
            for w in fw:
                warned[name][w] += 1
    print(f"{a.seeds} records (seeds {a.seed0}-{a.seed0 + a.seeds - 1}, gust {a.gust} "
          f"rad/sqrt(s), feedback {a.gain}), truth {truth}")
    for k, v in sorted(refusals.items()):
        print(f"  refused  {k}: {v}")
    for name, rs in fits.items():
        print(f"{name}: {len(rs)} fits")
        for k, v in truth.items():
            est = np.array([r.params[k] for r in rs])
            se = np.array([r.std_errors[k] for r in rs])
            sec = np.array([np.nan if r.std_errors_corrected is None
                            else r.std_errors_corrected[k] for r in rs])
            sd = est.std(ddof=1) if est.size > 1 else np.nan
            print(f"  {k:4s} mean {est.mean():8.3f}  bias/sd {(est.mean() - v) / sd:+6.2f}  "
                  f"sd/se {sd / np.median(se):5.2f}  sd/se_corrected {sd / np.nanmedian(sec):5.2f}")
        for w, c in warned[name].most_common(4):
            print(f"  warned x{c}: {w}")


if __name__ == "__main__":
    main()
