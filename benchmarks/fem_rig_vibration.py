"""Monte Carlo on virtual-rig records: fem with and without the vibration state, and tdoe.

Measures, per axis and rig configuration, the bias of the estimates against the truth (in
scatters), the ratio mean reported s.e. / scatter (1.0 is honest) and the scatter of each
method against tdoe's, and switches the rig's error sources off one at a time to find where
the biases shared by every method come from (issue 13).

Run from the repository root, one process per call (at most two at a time on this machine)::

    OPENBLAS_NUM_THREADS=1 OMP_NUM_THREADS=1 PYTHONPATH=$PWD python \\
        benchmarks/fem_rig_vibration.py run --axis pitch --config turb --seeds 30 \\
        --methods fem,femvib,tdoe --out build/mc_rig.jsonl
    python benchmarks/fem_rig_vibration.py report build/mc_rig.jsonl
    python benchmarks/fem_rig_vibration.py synthetic --seeds 30   # the slow test's record

``run`` appends one JSON line per seed and method (so that a cut-off run keeps what it did);
``report`` prints the table.  Seeds are ``first_seed + k`` (default 20_000).  Every record is
12 s, pitch and yaw 3-2-1-1, roll doublet; gyro errors are corrected by the compatibility
check as in chapter 04b, except in the configurations with an ideal gyro (no errors, no check).
"""

from __future__ import annotations

import argparse
import json
import pathlib
import sys
import time
import warnings

import numpy as np
import pandas as pd

import sidlib as sid
from sidlib import rig
from sidlib.actuator import PAPER_SERVO
from sidlib.imu import IMU

SHAPES = {"pitch": "3-2-1-1", "yaw": "3-2-1-1", "roll": "doublet"}
TURB = rig.ROUGH_RIG["turbulence_intensity"]
#: Attitudes that are truth plus white noise (no fusion filter memory): reference noise only.
_WHITE_ATT = dict(attitude_reference_noise_deg=0.05, attitude_time_constant_s=1e-6)
#: name -> (fly options, apply the compatibility check)
CONFIGS = {
    "turb": ({"turbulence_intensity": TURB}, True),
    "rough": (dict(rig.ROUGH_RIG), True),
    "friction": ({"turbulence_intensity": TURB, "friction_dps2": rig.ROUGH_RIG["friction_dps2"]},
                 True),
    "stiffness": ({"turbulence_intensity": TURB,
                   "stiffness_alpha2": rig.ROUGH_RIG["stiffness_alpha2"]}, True),
    "novib": ({"turbulence_intensity": TURB, "vibration": False}, True),
    "noturb": ({}, True),
    "quiet": ({"vibration": False}, True),
    "gyro_ideal": ({"turbulence_intensity": TURB, "imu": IMU(gyro_errors={})}, False),
    "att_white": ({"turbulence_intensity": TURB, "imu": IMU(**_WHITE_ATT)}, True),
    "imu_ideal": ({"turbulence_intensity": TURB, "imu": IMU(gyro_errors={}, **_WHITE_ATT)},
                  False),
    "quiet_imu_ideal": ({"vibration": False, "imu": IMU(gyro_errors={}, **_WHITE_ATT)}, False),
    "servo_ideal": ({"turbulence_intensity": TURB, "servo": PAPER_SERVO}, True),
    "nobg": ({"turbulence_intensity": TURB, "background": False}, True),
}


def fit(method, m, axis, compat):
    """One fit: (estimates, plain s.e., corrected s.e. or None, converged, seconds)."""
    kw = {"fem": {"method": "fem"},
          "femvib": {"method": "fem", "vibration_state": rig.vibration_state(axis)},
          "tdoe": {"method": "tdoe"},
          "fdoe": {"method": "fdoe"}}[method]
    t0 = time.perf_counter()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        r = sid.estimation.estimate(m, axis, compat=compat, on_singular="warn", **kw)
    sec = r.std_errors_corrected
    return (r.params.to_dict(), r.std_errors.to_dict(),
            None if sec is None else sec.to_dict(), bool(r.converged), time.perf_counter() - t0)


def run(args):
    opts, use_compat = CONFIGS[args.config]
    out = pathlib.Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    methods = args.methods.split(",")
    for k in range(args.seeds):
        seed = args.first_seed + k
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            m = rig.simulate_maneuver(args.axis, SHAPES[args.axis], seed=seed, **opts)
        stop = any("rig stop" in str(w.message) for w in caught)
        compat = sid.compat.estimate_compatibility(m) if use_compat else None
        for meth in methods:
            try:
                est, se, sec, conv, dt = fit(meth, m, args.axis, compat)
            except Exception as exc:  # noqa: BLE001 - record the failure, go on
                est, se, sec, conv, dt = {}, {}, None, False, 0.0
                print(f"seed {seed} {meth}: {type(exc).__name__}: {exc}", file=sys.stderr)
            row = {"axis": args.axis, "config": args.config, "seed": seed, "method": meth,
                   "est": est, "se": se, "se_corrected": sec, "converged": conv,
                   "seconds": round(dt, 2), "rig_stop": stop}
            with out.open("a") as fh:
                fh.write(json.dumps(row) + "\n")
        print(f"{args.axis} {args.config} seed {seed} done", flush=True)


def _truth(axis):
    model = rig.truth_model(axis)
    return {p.name: p.nominal for p in model.params}


def summarise(rows):
    """Table per (axis, config, method, parameter): n, bias/scatter, s.e./scatter, ..."""
    df = pd.DataFrame(rows)
    # the seeds every method of a configuration has fitted (a cut-off run leaves one partial)
    n_meth = df.groupby(["axis", "config"])["method"].transform("nunique")
    n_have = df.groupby(["axis", "config", "seed"])["method"].transform("nunique")
    df = df[n_have == n_meth]
    out = []
    for (axis, config, method), g in df.groupby(["axis", "config", "method"]):
        g = g[g["converged"] & ~g["rig_stop"]]
        truth = _truth(axis)
        names = [k for k in truth if k in (g["est"].iloc[0] if len(g) else {})]
        for p in names:
            est = np.array([e[p] for e in g["est"]])
            se = np.array([s[p] for s in g["se"]])
            sec = np.array([(s or {}).get(p, np.nan) for s in g["se_corrected"]])
            scatter = est.std(ddof=1)
            out.append({"axis": axis, "config": config, "method": method, "param": p,
                        "n": len(est), "truth": truth[p], "mean": est.mean(),
                        "scatter": scatter, "bias/scatter": (est.mean() - truth[p]) / scatter,
                        "se/scatter": se.mean() / scatter,
                        "se_corr/scatter": np.nanmean(sec) / scatter if np.any(np.isfinite(sec))
                        else np.nan,
                        "seconds": g["seconds"].mean()})
    tab = pd.DataFrame(out)
    if len(tab):
        ref = tab[tab["method"] == "tdoe"].set_index(["axis", "config", "param"])["scatter"]
        key = list(zip(tab["axis"], tab["config"], tab["param"]))
        tab["scatter/tdoe"] = [tab["scatter"].iloc[i] / ref.get(k, np.nan)
                               for i, k in enumerate(key)]
    return tab


def report(args):
    rows = [json.loads(line) for p in args.files for line in open(p)]
    tab = summarise(rows)
    with pd.option_context("display.width", 200, "display.max_rows", 1000):
        print(tab.round(3).to_string(index=False))


def synthetic(args):
    """fem with and without the vibration state, and tdoe, on the unit tests' pitch record.

    The rig's pitch truth model simulated exactly plus the 8 Hz resonance and white noise
    (``tests/test_filter_error_rig.vibration_record``), seeds 100 + k: the slow test's case.
    """
    sys.path.insert(0, str(pathlib.Path(__file__).resolve().parents[1] / "tests"))
    from test_filter_error_rig import vibration_record

    from sidlib.estimation import fem, tdoe
    names = ["V_T", "m_w", "m_q", "m_eta", "tau_eta"]
    fits = {"fem": lambda t, u, z, m: fem(t, u, z, m, warn=False),
            "femvib": lambda t, u, z, m: fem(t, u, z, m, warn=False,
                                             vibration_state=rig.vibration_state("pitch")),
            "tdoe": lambda t, u, z, m: tdoe(t, u, z, m, warn=False)}
    est = {k: [] for k in fits}
    se = {k: [] for k in fits}
    for s in range(args.seeds):
        t, u, z, model = vibration_record(100 + s)
        for k, f in fits.items():
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                r = f(t, u, z, model)
            est[k].append(r.params[names].to_numpy())
            se[k].append(r.std_errors[names].to_numpy())
    truth = np.array([model.values()[k] for k in names])
    for k in fits:
        e, s_ = np.array(est[k]), np.array(se[k])
        sc = e.std(axis=0, ddof=1)
        print(k, "bias/scatter", np.round((e.mean(0) - truth) / sc, 2),
              "se/scatter", np.round(s_.mean(0) / sc, 2), "scatter", np.round(sc, 4))


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    sub = ap.add_subparsers(dest="cmd", required=True)
    r = sub.add_parser("run")
    r.add_argument("--axis", choices=list(SHAPES), required=True)
    r.add_argument("--config", choices=list(CONFIGS), default="turb")
    r.add_argument("--seeds", type=int, default=30)
    r.add_argument("--first-seed", type=int, default=20_000)
    r.add_argument("--methods", default="fem,femvib,tdoe")
    r.add_argument("--out", default="build/mc_rig.jsonl")
    p = sub.add_parser("report")
    p.add_argument("files", nargs="+")
    y = sub.add_parser("synthetic")
    y.add_argument("--seeds", type=int, default=30)
    args = ap.parse_args(argv)
    {"run": run, "report": report, "synthetic": synthetic}[args.cmd](args)


if __name__ == "__main__":
    main()
