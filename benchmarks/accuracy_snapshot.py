"""Accuracy snapshot: estimates and standard errors that speed work must not move.

Run:  ``python benchmarks/accuracy_snapshot.py --write FILE``  (record)
      ``python benchmarks/accuracy_snapshot.py --check FILE``  (compare, exit 1 on a change)

Cases: fdee/fdoe/tdoe/fem on the shipped campaign's pitch 3-2-1-1, yaw 3-2-1-1 and
roll doublet (``data/hawk``); fdoe/fdee on the LOES example (``data/examples``);
tdoe on the nonlinear longitudinal model (4 states, 11 parameters, 600 samples).
Every estimate and standard error must stay within 1e-6 relative (``--rtol``).
"""

import os

for _v in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_v, "1")          # one core: the same arithmetic every run

import argparse
import json
import pathlib
import sys
import warnings

import sidlib as sid
from estimation_bench import longitudinal_case  # same folder: the nonlinear case, once

ROOT = pathlib.Path(__file__).resolve().parents[1]


def _row(r):
    return {"params": {k: float(v) for k, v in r.params.items()},
            "std_errors": {k: float(v) for k, v in r.std_errors.items()}}


def snapshot():
    out = {}
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        for axis, name in (("pitch", "pitch_3211"), ("yaw", "yaw_3211"), ("roll", "roll_doublet")):
            m = sid.read_maneuver(ROOT / "data" / "hawk" / f"{name}.csv")
            for method in ("fdee", "fdoe", "tdoe", "fem"):
                out[f"{name}/{method}"] = _row(sid.estimate(m, axis, method=method))
        loes = sid.read_maneuver(ROOT / "data" / "examples" / "loes_record.csv")
        model = sid.modelfile.load_model(ROOT / "data" / "examples" / "loes.toml")
        for method in ("fdee", "fdoe"):
            out[f"loes/{method}"] = _row(sid.estimate(loes, model, method=method,
                                                      band_hz=(0.02, 1.0)))
        lon, t, de, z, _ = longitudinal_case()   # the benchmark's record, started further out
        start = {k: 1.2 * v for k, v in sid.models.LONGITUDINAL_TRUTH.items()}
        out["longitudinal/tdoe"] = _row(sid.estimation.tdoe(t, de[None], z, lon, start=start))
    return out


def compare(old, new, rtol):
    bad = []
    for case, rec in old.items():
        for kind in ("params", "std_errors"):
            for k, v in rec[kind].items():
                w = new[case][kind][k]
                if not abs(w - v) <= rtol * max(abs(v), 1e-300):
                    bad.append(f"{case} {kind} {k}: {v!r} -> {w!r} (rel {abs(w - v) / abs(v):.2e})")
    return bad


if __name__ == "__main__":
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    g = ap.add_mutually_exclusive_group(required=True)
    g.add_argument("--write", type=pathlib.Path)
    g.add_argument("--check", type=pathlib.Path)
    ap.add_argument("--rtol", type=float, default=1e-6)
    a = ap.parse_args()
    snap = snapshot()
    if a.write:
        a.write.write_text(json.dumps(snap, indent=1))
        print(f"wrote {len(snap)} cases to {a.write}")
    else:
        bad = compare(json.loads(a.check.read_text()), snap, a.rtol)
        print("\n".join(bad) or f"all {len(snap)} cases within {a.rtol:g} relative")
        sys.exit(1 if bad else 0)
