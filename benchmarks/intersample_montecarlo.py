"""Coarsely sampled inputs: the predicted move of fdoe/fdee's estimates between the input's
readings (cubic or linear between samples) against refits with the other reading.

Run:  ``python benchmarks/intersample_montecarlo.py [--seeds 20] [--rates 8 10 20 50 100]``

A generic short period (``tests/short_period.py``), 12 s, a 3-2-1-1 of 0.4 s
pulses of 2 deg from 1 s, sampled at each rate; white noise as
``short_period.noisy_record``.  Two true inputs between the samples:

* ``linear``: the sampled command interpolated linearly (a first-order hold,
  tdoe's reading),
* ``smooth``: the 3-2-1-1 through a 0.15 s first-order lag (a surface's
  course), sampled;

the response is simulated on a grid 20 times finer.  Each record is fitted
by fdoe and fdee as they are (the input read cubic between samples) and again
with the input's transform read linear (the same ``FrequencyData`` with
``U`` changed by :func:`sidlib.estimation.common.input_rule_change`).
Printed per rate, input and method, for the parameter with the largest mean
predicted move: the mean predicted move ``info["intersample_shift"]`` and
the mean measured one (linear-read fit minus fit, over the fit's s.e.), the
largest difference between the two over the seeds, the fraction that warns
(|shift| > :data:`~sidlib.estimation.common.INTERSAMPLE_SHIFT`), and the
mean error over the s.e. of the fit and of the linear-read fit (which
reading the truth favours).  About a minute for 20 seeds on one core.
"""

import os

for _v in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_v, "1")

import argparse
import dataclasses
import pathlib
import sys
import warnings

import numpy as np
from scipy import signal

import sidlib as sid
from sidlib.estimation import fdee, fdoe
from sidlib.estimation.common import INTERSAMPLE_SHIFT, frequency_data, input_rule_change

sys.path.insert(0, str(pathlib.Path(__file__).resolve().parents[1] / "tests"))
from short_period import SP_TOML, TRUTH, response  # noqa: E402

SP = sid.modelfile.model_from_toml(SP_TOML)
FINE = 20


def _3211(t, start=1.0, width=0.4, amp=np.deg2rad(2.0)):
    u, s = np.zeros_like(t), start
    for n, sign in ((3, 1), (2, -1), (1, 1), (1, -1)):
        u[(t >= s) & (t < s + n * width - 1e-9)] = sign * amp
        s += n * width
    return u


def record(fs, kind, seed, duration_s=12.0):
    """(t, U, Z) of the short period sampled at ``fs`` [Hz], true input ``kind``."""
    n = int(round(duration_s * fs))
    t = np.arange(n) / fs
    tf = np.arange((n - 1) * FINE + 1) / (fs * FINE)
    if kind == "linear":
        u_f = np.interp(tf, t, _3211(t))
    else:
        u_f = signal.lsim(([1.0], [0.15, 1.0]), _3211(tf), tf)[1]
    y = response(tf, u_f)[::FINE]
    rng = np.random.default_rng(seed)
    z = np.vstack([y[:, 0] + rng.normal(0, 5e-4, n), y[:, 1] + rng.normal(0, 1e-3, n)])
    return t, u_f[::FINE][None], z


def row(fs, kind, method, seeds):
    pred, meas, z0, z1, warned = [], [], [], [], 0
    for seed in range(seeds):
        t, U, Z = record(fs, kind, seed)
        data = frequency_data(t, U, Z, SP)
        other = dataclasses.replace(data, U=data.U + input_rule_change(data))
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            r = method(data=data, model=SP, time_response=False)
        warned += any("between its samples" in str(w.message) for w in caught)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            r1 = method(data=other, model=SP, time_response=False, warn=False)
        names = list(r.info["intersample_shift"])
        se = r.std_errors[names].to_numpy()
        pred.append([r.info["intersample_shift"][k] for k in names])
        meas.append(((r1.params[names] - r.params[names]) / se).to_numpy())
        truth = np.array([TRUTH[k] for k in names])
        z0.append((r.params[names].to_numpy() - truth) / se)
        z1.append((r1.params[names].to_numpy() - truth) / r1.std_errors[names].to_numpy())
    pred, meas = np.array(pred), np.array(meas)
    k = int(np.argmax(np.abs(pred.mean(axis=0))))
    return (names[k], pred[:, k].mean(), meas[:, k].mean(), np.abs(pred - meas).max(),
            warned / seeds, np.mean(z0, axis=0)[k], np.mean(z1, axis=0)[k])


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, default=20)
    ap.add_argument("--rates", type=float, nargs="+", default=[8, 10, 20, 50, 100])
    args = ap.parse_args(argv)
    print(f"threshold {INTERSAMPLE_SHIFT:g} s.e.; {args.seeds} seeds a row; shift = "
          "linear-read fit minus fit, over the fit's s.e.")
    print(f"{'Hz':>5} {'input':>7} {'method':>6} {'param':>5} {'pred':>6} {'meas':>6} "
          f"{'|p-m|max':>8} {'warns':>5} {'z cubic':>7} {'z lin':>6}")
    for fs in args.rates:
        for kind in ("linear", "smooth"):
            for method in (fdoe, fdee):
                name, p, m, d, w, a, b = row(fs, kind, method, args.seeds)
                print(f"{fs:5g} {kind:>7} {method.__name__:>6} {name:>5} {p:6.2f} {m:6.2f} "
                      f"{d:8.2f} {w:5.2f} {a:7.2f} {b:6.2f}", flush=True)


if __name__ == "__main__":
    main()
