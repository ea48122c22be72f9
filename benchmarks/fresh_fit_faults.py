"""A nonlinear tdoe fit in a fresh process: page faults and CPU time, with and without the heap.

Run:  ``python benchmarks/fresh_fit_faults.py [--procs N]``

Each of ``N`` fresh interpreters per variant fits the nonlinear case of
:func:`estimation_bench.longitudinal_case` (4 states, 11 parameters, 600
samples; the fit alone)
twice and reports the second fit's minor page faults and CPU time.  The
baseline, timed in the same run and alternating process by process, is the
same tree with :func:`sidlib.models.nonlinear._heap_for_temporaries` replaced
by a no-op: glibc then serves every batched temporary above its starting mmap
threshold (128 KiB) by a fresh mmap, faulted in page by page (mallopt(3),
"dynamic mmap threshold").  Both kinds of fit are timed: ``colored=False``
(plain Cramér-Rao bounds) and the default coloured-residual bound.

What a user sees is the first fit of a process; the second is reported here
because the first also pays for imports' lazy parts and for growing the heap,
in both variants alike.
"""

import os

for _v in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_v, "1")          # one core: stable small-matrix timings

import argparse
import platform
import statistics
import subprocess
import sys
import textwrap

_HERE = os.path.dirname(os.path.abspath(__file__))

_CHILD = textwrap.dedent("""
    import resource, sys, time, warnings
    import sidlib as sid
    from sidlib.models import nonlinear
    if sys.argv[1] == "without":
        nonlinear._heap_for_temporaries = lambda nbytes: None
    colored = sys.argv[2] == "colored"
    sys.path.insert(0, sys.argv[3])
    from estimation_bench import longitudinal_case
    lon, t, de, z, start = longitudinal_case()
    warnings.simplefilter("ignore")
    for _ in range(2):
        f0 = resource.getrusage(resource.RUSAGE_SELF).ru_minflt
        c0 = time.process_time()
        sid.estimation.tdoe(t, de[None], z, lon, start=start, colored=colored)
        c1 = time.process_time()
    print(resource.getrusage(resource.RUSAGE_SELF).ru_minflt - f0, 1e3 * (c1 - c0))
""")


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--procs", type=int, default=5, help="fresh processes per variant and kind")
    args = ap.parse_args(argv)
    if platform.system() != "Linux" or platform.libc_ver()[0] != "glibc":
        print("glibc's malloc only: nothing to measure here")
        return
    env = {k: v for k, v in os.environ.items() if not k.startswith("MALLOC_")}
    print(f"{args.procs} fresh processes per cell, the second fit of each; "
          f"load average {os.getloadavg()[0]:.1f}")
    print(f"{'fit':10s} {'without: faults':>16s} {'[ms]':>7s} {'with: faults':>13s} "
          f"{'[ms]':>7s} {'ratio':>6s}")
    for kind in ("plain", "colored"):
        cells = {"without": [], "with": []}
        for _ in range(args.procs):
            for variant in cells:                           # alternating, process by process
                r = subprocess.run([sys.executable, "-c", _CHILD, variant, kind, _HERE], env=env,
                                   capture_output=True, text=True, check=True)
                faults, ms = r.stdout.split()[-2:]
                cells[variant].append((int(faults), float(ms)))
        (fw, tw), (fh, th) = ([statistics.median(c[i] for c in cells[v]) for i in (0, 1)]
                              for v in ("without", "with"))
        print(f"{kind:10s} {fw:16.0f} {tw:7.1f} {fh:13.0f} {th:7.1f} {tw / th:6.2f}")


if __name__ == "__main__":
    main()
