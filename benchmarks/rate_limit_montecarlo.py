"""Monte Carlo of :func:`sidlib.bench.measured_rate_limit`: bias and standard error.

Run:  ``python benchmarks/rate_limit_montecarlo.py [--seeds 30] [--repeats 2]``

Bench sweeps (:func:`sidlib.bench.bench_sweep`, 0.1-10 Hz logarithmic, 60 s,
100 Hz) of a servo whose rate limit is set (wn 40 rad/s, zeta 0.6, 300 deg/s,
and a fast one, wn 120 rad/s, zeta 0.7, 400 deg/s swept to 20 Hz), at
amplitudes from barely binding (the linear demand 10 % above the limit) to
binding over much of the sweep, with two noise levels (0.05 and 0.5 deg).
The rate limit is measured against the true linear servo.  Printed per case:
the linear demand, how many seeds bind and how many are measured (a standard
error), the mean plateau fits, the mean estimate, its bias, the bias over the
mean standard error, the sample scatter over the mean standard error, and the
estimate of the differentiated rate's plateau (what measured_rate_limit
reported before, the median of |rate| within 5 % of its 0.99 quantile) for
comparison.  About 5 minutes for 30 seeds on one core.
"""

import os

for _v in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_v, "1")

import argparse
import pathlib
import sys
import warnings

import numpy as np
import scipy.signal

sys.path.insert(0, str(pathlib.Path(__file__).resolve().parents[1]))

from sidlib.actuator import Servo  # noqa: E402
from sidlib.bench import bench_signals, bench_sweep, measured_rate_limit  # noqa: E402

#: (label, true servo, bench_sweep keywords)
CASES = [(f"wn40 R300 amp{a:g}", Servo(40.0, 0.6, rate_limit_dps=300.0),
          {"amplitude_deg": a}) for a in (11.0, 12.0, 14.0, 20.0, 30.0)] + [
         ("wn120 R400 amp10 f1 20", Servo(120.0, 0.7, rate_limit_dps=400.0),
          {"amplitude_deg": 10.0, "f1_hz": 20.0})]


def differentiated_plateau(runs, window_s=0.05, quantile=0.99):
    """The former estimate: median of the Savitzky-Golay |rate| within 5 % of its quantile."""
    _, y, fs = bench_signals(runs)
    win = max(5, int(round(window_s * fs)) | 1)
    a = np.abs(np.rad2deg(scipy.signal.savgol_filter(y, win, 2, deriv=1, delta=1 / fs,
                                                     axis=-1))[:, win:-win]).ravel()
    return float(np.median(a[a >= 0.95 * np.quantile(a, quantile)]))


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, default=30)
    ap.add_argument("--repeats", type=int, default=2)
    ap.add_argument("--noise", type=float, nargs="+", default=[0.05, 0.5])
    args = ap.parse_args(argv)
    print(f"{args.seeds} seeds, {args.repeats} repeats per record")
    print("| case | noise deg | demand deg/s | binding | measured | plateau fits | mean | bias "
          "| bias/s.e. | scatter/s.e. | before: mean |")
    print("|---|---|---|---|---|---|---|---|---|---|---|")
    for label, truth, kw in CASES:
        lin = Servo(truth.wn_rad_s, truth.zeta)
        for noise in args.noise:
            est, se, fits, before, binding, demand = [], [], [], [], 0, []
            for seed in range(args.seeds):
                runs = bench_sweep(truth, seed=seed, repeats=args.repeats, noise_deg=noise, **kw)
                with warnings.catch_warnings():
                    warnings.simplefilter("ignore")
                    e = measured_rate_limit(runs, servo=lin)
                binding += e.binding
                demand.append(e.linear_peak_dps)
                before.append(differentiated_plateau(runs))
                if e.measured:
                    est.append(e.rate_limit_dps)
                    se.append(e.std_error_dps)
                    fits.append(e.n_plateaus)
            R = truth.rate_limit_dps
            row = f"| {label} | {noise:g} | {np.mean(demand):.0f} | {binding}/{args.seeds} | {len(est)}"
            if len(est) >= 2:
                est, se = np.array(est), np.array(se)
                row += (f" | {np.mean(fits):.0f} | {est.mean():.2f} | {est.mean() - R:+.2f} | "
                        f"{(est.mean() - R) / se.mean():+.2f} | {est.std(ddof=1) / se.mean():.2f}")
            else:
                row += " | - | - | - | - | -"
            print(row + f" | {np.mean(before):.1f} |", flush=True)


if __name__ == "__main__":
    main()
