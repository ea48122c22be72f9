"""tdoe's corrected bounds under first-order gusts on the rig models: s.e. / Monte Carlo scatter.

Run:  ``python benchmarks/tdoe_gust_bounds.py --case yaw --seeds 100 --seed 11 [--gust 0.4] [--out FILE]``

The records are the slow test's (``tests/gust_cases.gust_case``:
pitch, yaw or roll rig model, 12 s 3-2-1-1 through the paper's servo, a 0.5 s
first-order gust entering like the stiffness state, white measurement noise).
Every record is fitted by tdoe; printed per parameter: plain and corrected
(autoregressive, the default, and Morelli–Klein) mean s.e. / sample std of
the estimates, and the bias / scatter.  ``--out`` writes them as JSON
(``build/`` is ignored by git).
"""

import os

for _v in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_v, "1")

import argparse
import json
import pathlib
import sys
import time
import warnings

import numpy as np

import sidlib as sid
from sidlib.exceptions import EstimationError

ROOT = pathlib.Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "tests"))
from gust_cases import gust_case as _gust_case  # noqa: E402  the tests' records, once


def measure(case, n, seed, gust=0.4):
    """Ratios s.e. / scatter and bias / scatter for ``n`` records of ``case``."""
    m, t, eta, Z = _gust_case(case, n, seed, gust=gust)
    rows, refused = [], 0
    t0 = time.perf_counter()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        for i in range(n):
            try:
                r = sid.estimation.tdoe(t, eta[None], Z[i], m, warn=False)
                mk = sid.estimation.tdoe(t, eta[None], Z[i], m, warn=False,
                                         colored="morelli-klein", start=r.params.to_dict())
            except EstimationError:        # unstable or unidentifiable: refused
                refused += 1
                continue
            rows.append((r.params.to_numpy(), r.std_errors.to_numpy(),
                         r.std_errors_corrected.to_numpy(), mk.std_errors_corrected.to_numpy()))
    est, se, sec, mk = (np.array(x) for x in zip(*rows))
    scatter = est.std(axis=0, ddof=1)
    truth = m.nominal[m.free_names].to_numpy()
    out = {"case": case, "seeds": n, "seed": seed, "gust": gust, "refused": refused,
           "seconds": round(time.perf_counter() - t0, 1), "names": list(m.free_names)}
    for key, val in (("plain", se.mean(0) / scatter), ("autoregressive", sec.mean(0) / scatter),
                     ("morelli-klein", mk.mean(0) / scatter),
                     ("bias", (est.mean(0) - truth) / scatter)):
        out[key] = dict(zip(m.free_names, np.round(val, 3).tolist()))
    return out


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--case", choices=["pitch", "yaw", "roll"], required=True)
    ap.add_argument("--seeds", type=int, default=100)
    ap.add_argument("--seed", type=int, default=11)
    ap.add_argument("--gust", type=float, default=0.4,
                    help="gust rms (m/s pitch and yaw, rad/s roll; the slow test's 0.4)")
    ap.add_argument("--out", type=pathlib.Path)
    a = ap.parse_args(argv)
    res = measure(a.case, a.seeds, a.seed, a.gust)
    print(json.dumps(res, indent=1))
    if a.out:
        a.out.write_text(json.dumps(res, indent=1))


if __name__ == "__main__":
    main()
