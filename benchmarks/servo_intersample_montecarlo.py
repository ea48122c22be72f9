"""An input computed through a servo: how far fdoe/fdee's estimates are off when the servo is
fast against the sampling, and what each intersample check predicts for it.

Run:  ``python benchmarks/servo_intersample_montecarlo.py [--seeds 20] [--rates 25 50 100]
[--wndt 0.1 0.22 0.5 1 2 3 4] [--time-domain]``

A generic short period (``tests/short_period.py``), 12 s, driven through a
:class:`sidlib.actuator.Servo` (``zeta`` 0.7, ``wn`` = wn·dt / dt) from a held
command column ``de_cmd``: a 3-2-1-1 of 0.4 s pulses of 2 deg from 1 s, held
between its samples.  The truth: the servo and the short period as one
system, propagated exactly with the command held (zero-order hold of the
four-state system: the servo's exact course), sampled; white noise as
``short_period.noisy_record``.  The deflection the fit reads is sidlib's
(:func:`sidlib.estimation.prepare_maneuver` with the servo: its 10x fine grid).

Each record is fitted by fdoe and fdee as ``sid.estimate`` fits it, and again
with the input's transform replaced by the exact transform of the servo's
course (its held-command response integrated on a grid 64 times finer than
the samples), the reading the cubic of the samples stands in for.  Printed
per rate, wn·dt and method, for the parameter with the largest mean
prediction: the mean error over the s.e. against the truth of the fit
(``z fit``) and of the exact-course refit (``z ex``); the check of a measured
input (cubic against linear between samples, ``info["intersample_shift"]``
with the input passed as measured: ``lin``); the measured move of the exact
course (refit minus fit over the s.e., ``meas``); the prediction sidlib
makes for a servo input (``pred``, ``info["intersample_shift"]`` from
``sid.estimate``) and its largest miss over the seeds; the fraction that
warns.  About eight minutes for 20 seeds on one (loaded) core.  ``--time-domain``
fits tdoe and fem (``hold`` zoh and foh) to the same records instead: the mean
error over the s.e. per parameter (they read the same deflection samples,
linear or held, not the servo's course).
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

import sidlib as sid
from sidlib.estimation import fdee, fdoe, prepare_maneuver
from sidlib.estimation.common import INTERSAMPLE_SHIFT, frequency_data
from sidlib.transforms import FourierTransform

sys.path.insert(0, str(pathlib.Path(__file__).resolve().parents[1] / "tests"))
from short_period import SP_TOML, TRUTH, servo_record  # noqa: E402

SP = sid.modelfile.model_from_toml(SP_TOML)
ZETA = 0.7


def _fit(method, data, known):
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        r = method(data=data, model=SP, time_response=False, servo_inputs=known)
    return r, any("between its samples" in str(w.message) for w in caught)


def row(fs, wndt, method, seeds):
    servo = sid.actuator.Servo(wndt * fs, ZETA)
    names = list(TRUTH)
    acc = {k: [] for k in ("zfit", "zex", "lin", "meas", "pred")}
    warned = 0
    for seed in range(seeds):
        m, (d_fine, h) = servo_record(fs, servo, seed)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            t, U, Z = prepare_maneuver(m, SP, servo=servo)
        data = frequency_data(t, U, Z, SP)
        # the servo input as sid.estimate passes it, and as a measured input
        known = sid.estimation.common.servo_inputs(m, SP, servo)
        r, w = _fit(method, data, known)
        warned += w
        rl, _ = _fit(method, data, [False])
        ex = dataclasses.replace(data, U=data.U + exact_minus_cubic(data, d_fine, h))
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            r1 = method(data=ex, model=SP, time_response=False, warn=False)
        se = r.std_errors[names].to_numpy()
        truth = np.array([TRUTH[k] for k in names])
        acc["zfit"].append((r.params[names].to_numpy() - truth) / se)
        acc["zex"].append((r1.params[names].to_numpy() - truth) / r1.std_errors[names].to_numpy())
        acc["lin"].append([rl.info["intersample_shift"][k] for k in names])
        acc["meas"].append((r1.params[names].to_numpy() - r.params[names].to_numpy()) / se)
        sh = r.info.get("intersample_shift")
        acc["pred"].append([sh[k] for k in names] if sh else [np.nan] * len(names))
    a = {k: np.array(v) for k, v in acc.items()}
    k = int(np.nanargmax(np.abs(np.nanmean(a["meas"], axis=0))))
    miss = np.nanmax(np.abs(a["pred"] - a["meas"])) if np.isfinite(a["pred"]).any() else np.nan
    return (names[k], *(np.mean(a[c][:, k]) for c in ("zfit", "zex", "lin", "meas", "pred")),
            miss, warned / seeds)


def exact_minus_cubic(data, d_fine, h):
    """The exact course's transform minus the fit's ``U`` (1, n_freq): the course (on the
    fine grid of step ``h``) less the trim mean that prepare_maneuver took off the samples
    (the record starts at rest at zero, so its first sample is minus that mean), cubic on
    the fine grid."""
    ft = FourierTransform(d_fine.size, h, f_hz=data.f_hz)
    return ft(d_fine + data.u[0, 0])[None] - data.U


def time_domain(fs, wndt, seeds):
    """Mean error over the s.e. of tdoe and fem (``hold`` zoh and foh) per parameter, fitted
    by ``sid.estimate`` to the same records: whether they cure the reading (they read the
    same deflection samples, linear or held)."""
    servo = sid.actuator.Servo(wndt * fs, ZETA)
    names = list(TRUTH)
    truth = np.array([TRUTH[k] for k in names])
    out = {}
    for seed in range(seeds):
        m, _ = servo_record(fs, servo, seed)
        for label, method, kw in (("tdoe", "tdoe", {}), ("fem zoh", "fem", {"hold": "zoh"}),
                                  ("fem foh", "fem", {"hold": "foh"})):
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                r = sid.estimate(m, SP, method=method, **kw)
            out.setdefault(label, []).append((r.params[names].to_numpy() - truth)
                                             / r.std_errors[names].to_numpy())
    for label, z in out.items():
        print(f"{fs:4g} {wndt:5g} {label:>7} " + " ".join(
            f"{k}={v:+.2f}" for k, v in zip(names, np.mean(z, axis=0))), flush=True)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, default=20)
    ap.add_argument("--rates", type=float, nargs="+", default=[25, 50, 100])
    ap.add_argument("--wndt", type=float, nargs="+", default=[0.1, 0.22, 0.5, 1, 2, 3, 4])
    ap.add_argument("--time-domain", action="store_true",
                    help="tdoe and fem instead (mean error over the s.e. per parameter)")
    args = ap.parse_args(argv)
    if args.time_domain:
        print(f"{args.seeds} seeds a row; zeta {ZETA}; mean (estimate - truth) / s.e.")
        for fs in args.rates:
            for wndt in args.wndt:
                time_domain(fs, wndt, args.seeds)
        return
    print(f"threshold {INTERSAMPLE_SHIFT:g} s.e.; {args.seeds} seeds a row; zeta {ZETA}")
    print(f"{'Hz':>4} {'wn*dt':>5} {'wn':>6} {'method':>6} {'param':>5} {'z fit':>6} "
          f"{'z ex':>6} {'lin':>6} {'meas':>6} {'pred':>6} {'|p-m|max':>8} {'warns':>5}")
    for fs in args.rates:
        for wndt in args.wndt:
            for method in (fdoe, fdee):
                name, zf, zx, lin, meas, pred, miss, w = row(fs, wndt, method, args.seeds)
                print(f"{fs:4g} {wndt:5g} {wndt * fs:6.1f} {method.__name__:>6} {name:>5} "
                      f"{zf:6.2f} {zx:6.2f} {lin:6.2f} {meas:6.2f} {pred:6.2f} {miss:8.2f} "
                      f"{w:5.2f}", flush=True)


if __name__ == "__main__":
    main()
