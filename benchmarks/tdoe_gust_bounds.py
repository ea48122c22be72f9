"""tdoe's corrected bounds under first-order gusts on the rig models: s.e. / Monte Carlo scatter.

Run:  ``python benchmarks/tdoe_gust_bounds.py --case yaw --seeds 100 --seed 11 [--gust 0.4]
[--fixed-noise] [--exact] [--jobs 2] [--out FILE]``

The records are the slow test's (``tests/gust_cases.gust_case``:
pitch, yaw or roll rig model, 12 s 3-2-1-1 through the paper's servo, a 0.5 s
first-order gust entering like the stiffness state, white measurement noise).
Every record is fitted by tdoe; printed per parameter: plain and corrected
(process-noise, autoregressive, Morelli–Klein, and the larger of the first
two per record and parameter, the default for these linear models) mean
s.e. / sample std of the estimates, and the bias / scatter.  ``--jobs N`` fits the records on N processes.  ``--fixed-noise`` also fits every
record with the noise variances held fixed (``tdoe(noise_var=...)``) at
their true values (the mean square of the residuals at the truth over the
records) and prints the scatter of the maximum-likelihood estimates over
that of the fixed-weight ones: what the weights re-estimated from the
fitted residuals (Eq. 21) cost.  ``--exact`` prints the linearised sandwich
with the true residual covariance (:func:`gust_cases.residual_covariance`),
the sensitivities at the truth and the fit's mean noise variances as
weights, over the scatter: what first-order theory gives with nothing
estimated.  ``--out`` writes
them as JSON (``build/`` is ignored by git).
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
from concurrent.futures import ProcessPoolExecutor

import numpy as np

import sidlib as sid
from sidlib.exceptions import EstimationError

ROOT = pathlib.Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "tests"))
from gust_cases import gust_case as _gust_case  # noqa: E402  the tests' records, once
from gust_cases import residual_covariance  # noqa: E402


def _fit_one(args):
    """One record: (params, plain, autoregressive, Morelli–Klein, process-noise s.e., noise)."""
    t, eta, z, m = args
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        try:
            r = sid.estimation.tdoe(t, eta[None], z, m, warn=False, colored="autoregressive")
            mk = sid.estimation.tdoe(t, eta[None], z, m, warn=False,
                                     colored="morelli-klein", start=r.params.to_dict())
            pn = sid.estimation.tdoe(t, eta[None], z, m, warn=False,
                                     colored="process-noise", start=r.params.to_dict())
        except EstimationError:        # unstable or unidentifiable: refused
            return None
    return (r.params.to_numpy(), r.std_errors.to_numpy(), r.std_errors_corrected.to_numpy(),
            mk.std_errors_corrected.to_numpy(), pn.std_errors_corrected.to_numpy(),
            r.noise.to_numpy())


def measure(case, n, seed, gust=0.4, fixed_noise=False, exact=False, jobs=1):
    """Ratios s.e. / scatter and bias / scatter for ``n`` records of ``case``."""
    m, t, eta, Z = _gust_case(case, n, seed, gust=gust)
    t0 = time.perf_counter()
    work = [(t, eta, Z[i], m) for i in range(n)]
    if jobs > 1:
        with ProcessPoolExecutor(jobs) as pool:
            fits = list(pool.map(_fit_one, work, chunksize=4))
    else:
        fits = [_fit_one(w) for w in work]
    kept = [i for i, f in enumerate(fits) if f is not None]
    refused = n - len(kept)
    est, se, sec, mk, pn, noise = (np.array(x) for x in zip(*[fits[i] for i in kept]))
    scatter = est.std(axis=0, ddof=1)
    truth = m.nominal[m.free_names].to_numpy()
    out = {"case": case, "seeds": n, "seed": seed, "gust": gust, "refused": refused,
           "seconds": round(time.perf_counter() - t0, 1), "names": list(m.free_names)}
    for key, val in (("plain", se.mean(0) / scatter), ("autoregressive", sec.mean(0) / scatter),
                     ("morelli-klein", mk.mean(0) / scatter),
                     ("process-noise", pn.mean(0) / scatter),
                     ("larger", np.maximum(pn, sec).mean(0) / scatter),
                     ("bias", (est.mean(0) - truth) / scatter)):
        out[key] = dict(zip(m.free_names, np.round(val, 3).tolist()))
    if fixed_noise:
        y_true = m.simulate(t, eta[None])
        s_bar = np.mean((Z - y_true[None]) ** 2, axis=(0, 2))      # the residuals at the truth
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            fixed = np.array([sid.estimation.tdoe(t, eta[None], Z[i], m, warn=False, colored=False,
                                                  noise_var=s_bar).params.to_numpy()
                              for i in kept])
        out["ml_over_fixed_noise_scatter"] = dict(zip(
            m.free_names, np.round(scatter / fixed.std(axis=0, ddof=1), 3).tolist()))
    if exact:
        out["exact_sandwich"] = dict(zip(m.free_names, np.round(
            _exact_sandwich(m, t, eta, residual_covariance(case, gust=gust),
                            np.mean(noise, axis=0)) / scatter, 3).tolist()))
    return out


def _exact_sandwich(m, t, eta, cov, s):
    """Standard errors M⁻¹ Gᵀ W Σ W G M⁻¹ at the truth, weights ``1/s``, Σ = ``cov``."""
    th = m.free_values()
    G = []
    for j in range(th.size):
        d = np.zeros_like(th)
        d[j] = 1e-6 * max(1.0, abs(th[j]))
        G.append(((m.simulate(t, eta[None], theta=th + d)
                   - m.simulate(t, eta[None], theta=th - d)) / (2 * d[j])).ravel())
    G = np.stack(G, axis=-1)                                    # (n_out N, n_p)
    WG = G / np.repeat(s, t.size)[:, None]
    Mi = np.linalg.inv(G.T @ WG)
    return np.sqrt(np.diag(Mi @ (WG.T @ cov @ WG) @ Mi))


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--case", choices=["pitch", "yaw", "roll"], required=True)
    ap.add_argument("--seeds", type=int, default=100)
    ap.add_argument("--seed", type=int, default=11)
    ap.add_argument("--gust", type=float, default=0.4,
                    help="gust rms (m/s pitch and yaw, rad/s roll; the slow test's 0.4)")
    ap.add_argument("--fixed-noise", action="store_true",
                    help="also fit with the noise variances held at their true values")
    ap.add_argument("--exact", action="store_true",
                    help="also the linearised sandwich with the true residual covariance")
    ap.add_argument("--jobs", type=int, default=1, help="worker processes")
    ap.add_argument("--out", type=pathlib.Path)
    a = ap.parse_args(argv)
    res = measure(a.case, a.seeds, a.seed, a.gust, a.fixed_noise, a.exact, a.jobs)
    print(json.dumps(res, indent=1))
    if a.out:
        a.out.write_text(json.dumps(res, indent=1))


if __name__ == "__main__":
    main()
