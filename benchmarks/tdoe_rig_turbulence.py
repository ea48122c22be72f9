"""tdoe's corrected bounds on the virtual rig under tunnel turbulence: s.e. / Monte Carlo scatter.

Run:  ``python benchmarks/tdoe_rig_turbulence.py --axis roll --seeds 30 [--turbulence 0.009]
[--shape 3-2-1-1] [--jobs 2] [--out FILE]``

Each seed flies one maneuver on the rig (``sidlib.rig.simulate_maneuver``:
the paper's servo, IMU, vibration, Dryden-like turbulence of the given
intensity, the quiet rig otherwise), corrects its gyros by the
compatibility check and fits it by tdoe, the paper's model of the axis,
with the autoregressive and the process-noise corrections.  Printed per
parameter: mean s.e. / sample std of the estimates (plain, autoregressive,
process-noise, and the larger of the two per record and parameter: tdoe's
default for these linear models) and bias / scatter.
"""

import os

for _v in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_v, "1")

import argparse
import json
import pathlib
import time
import warnings
from concurrent.futures import ProcessPoolExecutor

import numpy as np

import sidlib as sid
from sidlib.exceptions import EstimationError


def _fit_one(args):
    axis, shape, seed, turbulence = args
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        m = sid.rig.simulate_maneuver(axis, shape, seed=seed, turbulence_intensity=turbulence)
        try:
            compat = sid.compat.estimate_compatibility(m)     # the gyros corrected first
            r = sid.estimate(m, axis, method="tdoe", compat=compat, colored="autoregressive")
            pn = sid.estimate(m, axis, method="tdoe", compat=compat, colored="process-noise",
                              start=r.params.to_dict())
        except EstimationError:
            return None
    return (r.params.to_numpy(), r.std_errors.to_numpy(), r.std_errors_corrected.to_numpy(),
            pn.std_errors_corrected.to_numpy(), list(r.params.index),
            [float(m.meta["truth"][k]) for k in r.params.index])


def measure(axis, n, turbulence, shape, jobs=1):
    t0 = time.perf_counter()
    work = [(axis, shape, 1000 + i, turbulence) for i in range(n)]
    if jobs > 1:
        with ProcessPoolExecutor(jobs) as pool:
            fits = list(pool.map(_fit_one, work))
    else:
        fits = [_fit_one(w) for w in work]
    kept = [f for f in fits if f is not None]
    est, se, ar, pn = (np.array([f[i] for f in kept]) for i in range(4))
    names, truth = kept[0][4], np.array(kept[0][5])
    scatter = est.std(axis=0, ddof=1)
    out = {"axis": axis, "shape": shape, "turbulence": turbulence, "seeds": n,
           "refused": n - len(kept), "seconds": round(time.perf_counter() - t0, 1)}
    for key, val in (("plain", se.mean(0) / scatter), ("autoregressive", ar.mean(0) / scatter),
                     ("process-noise", pn.mean(0) / scatter),
                     ("larger", np.maximum(pn, ar).mean(0) / scatter),
                     ("bias", (est.mean(0) - truth) / scatter),
                     ("scatter_over_truth", scatter / np.abs(truth))):
        out[key] = dict(zip(names, np.round(val, 3).tolist()))
    return out


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--axis", choices=["pitch", "yaw", "roll"], required=True)
    ap.add_argument("--seeds", type=int, default=30)
    ap.add_argument("--turbulence", type=float, default=0.009,
                    help="turbulence intensity sigma/V (the rough campaign's 0.009)")
    ap.add_argument("--shape", default="3-2-1-1")
    ap.add_argument("--jobs", type=int, default=1)
    ap.add_argument("--out", type=pathlib.Path)
    a = ap.parse_args(argv)
    res = measure(a.axis, a.seeds, a.turbulence, a.shape, a.jobs)
    print(json.dumps(res, indent=1))
    if a.out:
        a.out.write_text(json.dumps(res, indent=1))


if __name__ == "__main__":
    main()
