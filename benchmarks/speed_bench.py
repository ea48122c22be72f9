"""Issue 12 speed benchmark: the rows of the issue's table, this tree against a named baseline.

Run:  ``python benchmarks/speed_bench.py [--before DIR] [--repeat N]``

``--before DIR`` is a checkout of the previous implementation (for example
``git archive main | tar -x -C /tmp/before12a``); every row is then timed
in both trees in this one run (each in its own process, the trees taking
turns: two rounds of the in-process rows, the smaller median kept, and the
fresh processes alternating run by run) and the ratio before / after printed.  Rows:

* ``process``  — ``sidlib estimate data/hawk/pitch_3211.csv --model pitch``
  as a fresh process (wall time, median of N);
* ``cli``      — the same through ``sidlib.cli.main`` in-process;
* ``estimate`` — ``sid.estimate(maneuver, "pitch")`` on a loaded maneuver
  (prepare + fdoe);
* ``servo``    — a rate-limited servo whose limits do not bind, 12 s at 100 Hz,
  also against its own sequential loop (the fall-back) in the same process;
* ``tdoe_nl``  — tdoe of the nonlinear longitudinal model (4 states, 11
  parameters, 600 samples; :func:`estimation_bench.longitudinal_case`);
* ``run``      — one Monte Carlo run of ``benchmarks/campaign_bench.py``:
  ``sid.rig.simulate_maneuver`` (pitch 3-2-1-1, 12 s) + compat + fdoe;
* ``simulate`` — the ``simulate_maneuver`` of that run alone.
* ``tf``       — fdoe (fdee start and time response included) of the
  transfer-function case of :func:`estimation_bench.tf_case` (1 in 1 out with
  delay, 164 s at 32 Hz = 5241 samples, 50 frequencies);
* ``estimate_fit`` — the ``estimate`` row with the servo's deflections given
  (``servo="none"`` on a record whose command already passed the servo): the
  fit alone, preparation without the actuator model.

Medians of N repeats; the in-process rows in CPU time (one thread).  ``OMP_NUM_THREADS``/``OPENBLAS_NUM_THREADS`` are set
to 1 for stable small-matrix timings; the machine may be shared, so read the
ratios, not the absolute times.
"""

import os

for _v in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_v, "1")          # one core: stable small-matrix timings

import argparse
import dataclasses
import json
import pathlib
import subprocess
import sys
import time
import warnings

import numpy as np

ROOT = pathlib.Path(__file__).resolve().parents[1]
CSV = ROOT / "data" / "hawk" / "pitch_3211.csv"


def _median(fn, repeat):
    fn()                                    # warm-up (imports, caches)
    ts = []
    for _ in range(repeat):
        t0 = time.process_time()            # CPU time: one thread, steadier on a shared machine
        fn()
        ts.append(time.process_time() - t0)
    return float(np.median(ts))


def in_process(repeat):
    """Times [s] of the in-process rows in the tree on sys.path."""
    import contextlib
    import io

    import sidlib as sid
    import sidlib.cli
    from estimation_bench import TF_BAND_HZ, tf_case       # the tree's sidlib, on sys.path
    from sidlib.actuator import PAPER_SERVO, Servo

    out = {}
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        m = sid.read_maneuver(CSV)
        out["estimate"] = _median(lambda: sid.estimate(m, "pitch"), repeat)
        # the same record with the deflections the servo gives, taken as they are
        t, U, _ = sid.estimation.prepare_maneuver(m, sid.models.pitch_model(29.0), detrend=False)
        md = m.data.copy()
        md["eta_cmd"] = U[0]
        m_fit = dataclasses.replace(m, data=md)
        out["estimate_fit"] = _median(lambda: sid.estimate(m_fit, "pitch", servo="none"), repeat)
        tf, tt, tu, tz = tf_case()
        out["tf"] = _median(lambda: sid.estimation.fdoe(tt, tu, tz, tf, band_hz=TF_BAND_HZ),
                            repeat)

        def cli():
            with contextlib.redirect_stdout(io.StringIO()):
                sidlib.cli.main(["estimate", str(CSV), "--model", "pitch"])
        out["cli"] = _median(cli, repeat)
        servo = dataclasses.replace(PAPER_SERVO, rate_limit_dps=200.0, position_limit_deg=25.0)
        t = np.arange(1201) * 0.01
        c = np.deg2rad(0.5) * np.sign(np.sin(2 * np.pi * 0.4 * t))
        out["servo"] = _median(lambda: servo.simulate(t, c), repeat)
        from estimation_bench import longitudinal_case
        lon, tl, de, z, start = longitudinal_case()
        out["tdoe_nl"] = _median(lambda: sid.estimation.tdoe(tl, de[None], z, lon, start=start),
                                 max(3, repeat // 3))
        from campaign_bench import one_run, simulate
        seeds = iter(range(10 ** 6))
        out["simulate"] = _median(lambda: simulate(next(seeds)), repeat)
        out["run"] = _median(lambda: one_run(next(seeds)), repeat)
        if hasattr(Servo, "_linear_unless_limits_bind"):
            Servo._linear_unless_limits_bind = lambda *a, **k: None   # force the loop
            out["servo_loop"] = _median(lambda: servo.simulate(t, c), repeat)
    return out


def process(trees, repeat):
    """Median wall time [s] of ``sidlib estimate`` as a fresh process in each tree.

    The trees take turns, run by run, so that a change of the machine's load
    falls on both.
    """
    cmd = [sys.executable, "-m", "sidlib", "estimate", str(CSV), "--model", "pitch"]
    ts = {tree: [] for tree in trees}
    for _ in range(repeat):
        for tree in trees:
            env = dict(os.environ, PYTHONPATH=str(tree))
            t0 = time.perf_counter()
            subprocess.run(cmd, env=env, check=True, stdout=subprocess.DEVNULL, cwd=tree)
            ts[tree].append(time.perf_counter() - t0)
    return {tree: float(np.median(v)) for tree, v in ts.items()}


def run_tree(tree, repeat, script=__file__):
    """The JSON that ``script --in-process --repeat N`` prints, run on ``tree``'s sidlib."""
    env = dict(os.environ, PYTHONPATH=str(tree))
    res = subprocess.run([sys.executable, str(script), "--in-process", "--repeat", str(repeat)],
                         env=env, check=True, capture_output=True, text=True, cwd=tree)
    return json.loads(res.stdout.strip().splitlines()[-1])


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--before", type=pathlib.Path, help="checkout of the baseline")
    ap.add_argument("--repeat", type=int, default=15)
    ap.add_argument("--in-process", action="store_true", help=argparse.SUPPRESS)
    a = ap.parse_args()
    if a.in_process:
        print(json.dumps(in_process(a.repeat)))
        return
    trees = [ROOT] + ([a.before.resolve()] if a.before else [])
    # in-process rows: two rounds, the trees taking turns; the smaller median of each
    rounds = [{tree: run_tree(tree, a.repeat) for tree in trees} for _ in range(2)]
    res = {tree: {k: min(r[tree][k] for r in rounds) for k in rounds[0][tree]}
           for tree in trees}
    for tree, wall in process(trees, max(3, a.repeat // 3)).items():
        res[tree]["process"] = wall
    after = res[ROOT]
    before = res[trees[-1]] if a.before else {}
    print(f"{'row':<12}{'before [ms]':>12}{'after [ms]':>12}{'before/after':>14}")
    for k in ("process", "cli", "estimate", "estimate_fit", "tf", "servo", "tdoe_nl", "run", "simulate"):
        b = before.get(k)
        print(f"{k:<12}{(f'{1e3 * b:.1f}' if b else '-'):>12}{1e3 * after[k]:>12.1f}"
              f"{(f'{b / after[k]:.2f}' if b else '-'):>14}")
    if "servo_loop" in after:
        print(f"servo: sequential loop (fall-back) / linear path, same process: "
              f"{after['servo_loop'] / after['servo']:.2f}")


if __name__ == "__main__":
    main()
