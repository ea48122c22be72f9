"""fem under a first-order gust (0.5 s) on the pitch, yaw and roll models: Monte Carlo (issue 13).

Run from the repository root:
``python benchmarks/fem_gust_montecarlo.py --seeds 100 --seed 2024 --workers 2 --out build/fem_gust_mc.npz``.
The records are those of ``tests/gust_cases.gust_case`` (the fdoe and tdoe gust tests').  On each
record: fem with ``gust_state`` describing the gust (tau known = 0.5 s, and tau estimated from
a start of 0.5 s), tdoe (plain and Morelli–Klein corrected bounds) and fdoe (block-jackknife
corrected bounds, started at the truth as in the fdoe test).  Prints per parameter the mean
reported s.e. over the sample scatter, the bias over the scatter, and each method's scatter
relative to the first method's; saves every estimate and s.e. to ``--out``.
"""
import argparse
import os
import sys
import time
import warnings

for _v in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_v, "1")
sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "tests"))

import numpy as np  # noqa: E402

import sidlib as sid  # noqa: E402
from gust_cases import DT, gust_case, gust_spec  # noqa: E402
from sidlib.estimation import FrequencyData  # noqa: E402

METHODS = ("fem", "fem_tau", "fem_white", "tdoe", "fdoe")


def fit_one(job):
    """(case, i, {method: (estimates, s.e., corrected s.e. or NaN)}) for record i."""
    case, i, m, t, eta, z, ft, methods = job
    out = {}
    warnings.simplefilter("ignore")
    names = m.free_names
    for meth in methods:
        try:
            if meth == "fem_white":       # white process noise on every state, no gust state
                r = sid.estimation.fem(t, eta[None], z, m, warn=False, on_singular="warn")
                keys = names
                se_c = np.full(len(keys), np.nan)
            elif meth.startswith("fem"):
                r = sid.estimation.fem(t, eta[None], z, m, warn=False, on_singular="warn",
                                       gust_state=gust_spec(case, estimate_tau=meth == "fem_tau"))
                keys = names + ["f_g"] + (["tau_g"] if meth == "fem_tau" else [])
                se_c = np.full(len(keys), np.nan)
            elif meth == "tdoe":
                r = sid.estimation.tdoe(t, eta[None], z, m, warn=False)
                keys = names
                se_c = r.std_errors_corrected[keys].to_numpy()
            else:
                T = t.size * DT
                r = sid.estimation.fdoe(model=m, start=m.nominal, time_response=False,
                                        data=FrequencyData(ft.f_hz, ft(eta[None]), ft(z), T, 0.02,
                                                           transform=ft))
                keys = names
                se_c = r.std_errors_corrected[keys].to_numpy()
            vals = r.params.reindex(keys).to_numpy()
            se = r.std_errors.reindex(keys).to_numpy()
            out[meth] = (vals, se, se_c, bool(r.converged))
        except sid.exceptions.EstimationError:
            out[meth] = None
    return case, i, out


def summarise(case, names, truth, res, fem_scatter=None):
    """Print and return the table of one method."""
    ok = [x for x in res if x is not None]
    est = np.array([x[0] for x in ok])
    se = np.array([x[1] for x in ok])
    sec = np.array([x[2] for x in ok])
    scatter = est.std(axis=0, ddof=1)
    k = min(len(names), est.shape[1])
    rows = {"se/scatter": se.mean(axis=0)[:k] / scatter[:k],
            "bias/scatter": (est.mean(axis=0)[:k] - truth[:k]) / scatter[:k]}
    if np.all(np.isfinite(sec)):
        rows["corr se/scatter"] = sec.mean(axis=0)[:k] / scatter[:k]
    if fem_scatter is not None:
        kk = min(k, fem_scatter.size)
        rows["scatter/fem's"] = scatter[:kk] / fem_scatter[:kk]
    return scatter, rows, len(ok), sum(not x[3] for x in ok)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, default=100)
    ap.add_argument("--seed", type=int, default=2024)
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--cases", default="pitch,yaw,roll")
    ap.add_argument("--methods", default="fem,fem_tau,tdoe,fdoe",
                    help=f"comma-separated, of {', '.join(METHODS)}")
    ap.add_argument("--out", default="build/fem_gust_mc.npz")
    a = ap.parse_args(argv)
    methods = a.methods.split(",")
    jobs, meta = [], {}
    for case in a.cases.split(","):
        m, t, eta, Z = gust_case(case, a.seeds, a.seed)
        ft = sid.transforms.FourierTransform(t.size, DT, band_hz=sid.transforms.default_band(t.size * DT))
        meta[case] = m
        jobs += [(case, i, m, t, eta, Z[i], ft, methods) for i in range(a.seeds)]
    t0 = time.time()
    if a.workers > 1:
        import multiprocessing as mp
        with mp.get_context("spawn").Pool(a.workers) as pool:
            results = pool.map(fit_one, jobs, chunksize=4)
    else:
        results = [fit_one(j) for j in jobs]
    print(f"{len(jobs)} records in {time.time() - t0:.0f} s ({a.workers} workers), "
          f"seed {a.seed}, {a.seeds} records per case")
    save = {}
    for case, m in meta.items():
        names = m.free_names
        truth = np.array(list(m.nominal[names]) + [0.4 * np.sqrt(2 / 0.5), 0.5])
        per = {meth: [o[meth] for c, _, o in results if c == case] for meth in methods}
        for meth in methods:
            for j, key in enumerate(("est", "se", "sec")):
                save[f"{case}_{meth}_{key}"] = np.array(
                    [x[j] if x is not None else np.full(len(per[meth][0][0]) if per[meth][0] else 0,
                                                         np.nan) for x in per[meth]])
        sc_fem = summarise(case, names, truth, per[methods[0]])[0]
        print(f"\n== {case}: truth {dict(zip(names, truth.round(4)))}, f_g 0.8, tau_g 0.5")
        for meth in methods:
            sc, rows, n_ok, n_nc = summarise(case, names + ["f_g", "tau_g"], truth, per[meth],
                                             None if meth == methods[0] else sc_fem)
            print(f"-- {meth}: {n_ok} fits ({a.seeds - n_ok} refused), {n_nc} not converged")
            for label, v in rows.items():
                print(f"   {label:16s}" + " ".join(f"{n}={x:6.3f}" for n, x in
                                                  zip(names + ["f_g", "tau_g"], v)))
    os.makedirs(os.path.dirname(a.out) or ".", exist_ok=True)
    np.savez(a.out, **save)
    print(f"saved {a.out}")


if __name__ == "__main__":
    main()
