"""The uniform-grid test of :mod:`sidlib._grid` against the inline copies it replaced.

Run:  ``PYTHONPATH=TREE python benchmarks/grid_bench.py [--repeat N]``

Medians over N repeats (each the best of 3 timeit runs) of the time per call
[µs] of each inline test as it stood at f7e5b47 (copied below, for the good
path: a uniform grid that passes) and of :func:`first_off_step` with the
same tolerances, on a 12 s and a 60 s record at 100 Hz, the 100 Hz record
against its declared rate (io), and a 51-point delay grid (fdee).  One-thread
BLAS, as the other benchmarks.
"""

import os

for _v in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_v, "1")

import argparse
import statistics
import timeit

import numpy as np

from sidlib._grid import first_off_step


def servo_allclose(t):          # actuator.Servo.simulate
    dt = np.diff(t)
    return np.allclose(dt, dt[0], rtol=1e-6, atol=1e-12)


def held_inline(t):             # actuator._held_response
    dt = float(t[1] - t[0])
    return bool(np.all(np.abs(np.diff(t) - dt) <= 1e-12 + 1e-6 * abs(dt)))


def record_inline(t):           # estimation.common._uniform_time
    dt = np.diff(t)
    return bool(np.all(dt > 0) and np.all(np.abs(dt - dt[0]) <= 1e-12 + 1e-6 * abs(dt[0])))


def discrete_inline(t):         # models.discrete._uniform_step
    dt = np.diff(t)
    if np.any(dt <= 0):
        raise ValueError("t_s must increase")
    return float(dt[0]) if np.all(np.abs(dt - dt[0]) <= 1e-12 + 1e-9 * dt[0]) else None


def io_inline(t):               # io._check_time at 100 Hz
    d = np.diff(t)
    if np.flatnonzero(d <= 0).size:
        raise ValueError("not increasing")
    return not (np.abs(d - 0.01) > 1e-3 * 0.01).any()


def phases_inline(g):           # estimation.equation_error._build_phases
    step = g[1] - g[0]
    return bool(step > 0 and np.all(np.abs(np.diff(g) - step) <= 1e-12 * step))


PAIRS = {   # name: (old, new, which grid)
    "servo (allclose)": (servo_allclose,
                         lambda t: first_off_step(t, rtol=1e-6, atol=1e-12)[1] is None, "t"),
    "held servo": (held_inline, lambda t: first_off_step(t, rtol=1e-6, atol=1e-12)[1] is None, "t"),
    "estimation record": (record_inline,
                          lambda t: first_off_step(t, rtol=1e-6, atol=1e-12)[1] is None, "t"),
    "discretisation": (discrete_inline, lambda t: first_off_step(t, rtol=1e-9, atol=1e-12), "t"),
    "read_maneuver": (io_inline, lambda t: first_off_step(t, 0.01, rtol=1e-3)[1] is None, "t"),
    "delay grid": (phases_inline, lambda g: first_off_step(g, rtol=1e-12)[1] is None, "g"),
}


def per_call_us(f, x, repeat, number=2000):
    return statistics.median(min(timeit.repeat(lambda: f(x), number=number, repeat=3)) / number
                             * 1e6 for _ in range(repeat))


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=7)
    args = ap.parse_args()
    print(f"load average {os.getloadavg()[0]:.2f}")
    g = np.linspace(0.0, 0.5, 51)
    for n in (1200, 6000):
        t = np.arange(n) * 0.01
        for name, (old, new, which) in PAIRS.items():
            x = t if which == "t" else g
            if which == "g" and n != 1200:
                continue
            a, b = per_call_us(old, x, args.repeat), per_call_us(new, x, args.repeat)
            size = f"N={x.size}"
            print(f"{name:18s} {size:7s} inline {a:6.2f} us  first_off_step {b:6.2f} us  "
                  f"ratio {a / b:4.2f}")


if __name__ == "__main__":
    main()
