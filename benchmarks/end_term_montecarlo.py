"""Records cut while the response still moves: fdoe/fdee bias against the end-term check.

Run:  ``python benchmarks/end_term_montecarlo.py [--seeds 30] [--case pitch yaw roll sp]``

Cases: the virtual rig's pitch and yaw 3-2-1-1 (input over at 3.1 s) and roll
doublet (over at 1.3 s), ``sid.rig.simulate_maneuver(..., duration_s=T, seed=s)``;
a generic short period (``tests/short_period.py``), a 3-2-1-1 of 0.5 s pulses
over at 4.5 s, white noise.  Each record is fitted by fdoe, fdoe with
``boundary=True`` and fdee.  Printed per case, duration and method, for the
parameter with the largest mean predicted move: bias / scatter and mean s.e. /
scatter (plain fit and boundary fit), the mean error over the s.e., the end
term's measured part (fit minus boundary fit, over the fit's s.e.), the
predicted one (``-info["end_term_shift"]``, its sign made that of the error),
the median largest |shift| and the fraction of records past
:data:`sidlib.estimation.common.END_TERM_SHIFT` (those that warn).  The rig's
records also carry its model error (gyro errors, the IMU's filter): their bias
against the truth is not the end term's; compare the last columns.  About 2
minutes for 30 seeds on one core.
"""

import os

for _v in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_v, "1")

import argparse
import pathlib
import sys
import warnings

import numpy as np

import sidlib as sid
from sidlib.estimation.common import END_TERM_SHIFT

sys.path.insert(0, str(pathlib.Path(__file__).resolve().parents[1] / "tests"))
from short_period import SP_TOML, TRUTH, response  # noqa: E402

SP = sid.modelfile.model_from_toml(SP_TOML)


def _short_period(duration_s, seed):
    t = np.arange(0, duration_s, 0.02)
    de = 0.03 * sid.inputs.multistep("3-2-1-1", t, pulse_width_s=0.5, start_s=1.0)
    y = response(t, de)
    rng = np.random.default_rng(seed)
    m = sid.Maneuver.from_arrays(t, {"de": de, "alpha": y[:, 0] + rng.normal(0, 5e-4, t.size),
                                     "q": y[:, 1] + rng.normal(0, 1e-3, t.size)},
                                 inputs=["de"], outputs=["alpha", "q"],
                                 units={"de": "rad", "alpha": "rad", "q": "rad/s"},
                                 input={"start_s": 1.0})
    return m, TRUTH


def _rig(axis, shape):
    def make(duration_s, seed):
        m = sid.rig.simulate_maneuver(axis, shape, duration_s=duration_s, seed=seed)
        return m, m.truth
    return make


CASES = {
    "pitch": ([3.5, 4, 5, 6, 8, 12], _rig("pitch", "3-2-1-1"), "pitch"),
    "yaw": ([3.5, 4, 5, 6, 8, 12], _rig("yaw", "3-2-1-1"), "yaw"),
    "roll": ([1.6, 2, 3, 4, 6, 12], _rig("roll", "doublet"), "roll"),
    "sp": ([4.7, 5, 5.5, 6, 8, 12], _short_period, SP),
}
FITS = (("fdoe", {}), ("fdoe_b", {"boundary": True}), ("fdee", {}))


def run(case, duration_s, seeds):
    """Errors, s.e. and predicted moves per fit: dict of method -> arrays (seeds, n_p)."""
    _, make, model = CASES[case]
    out = {k: {"err": [], "se": [], "shift": []} for k, _ in FITS}
    names = None
    for seed in range(seeds):
        m, truth = make(duration_s, seed)
        for key, kw in FITS:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                r = sid.estimate(m, model, method=key[:4], **kw)
            names = names or [k for k in r.params.index if not k.startswith(("x0_", "xT_"))]
            out[key]["err"].append([r.params[k] - truth[k] for k in names])
            out[key]["se"].append([r.std_errors[k] for k in names])
            sh = r.info.get("end_term_shift")
            out[key]["shift"].append([sh[k] for k in names] if sh else [np.nan] * len(names))
    return names, {k: {a: np.array(v) for a, v in d.items()} for k, d in out.items()}


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, default=30)
    ap.add_argument("--case", nargs="+", choices=list(CASES), default=list(CASES))
    a = ap.parse_args()
    print(f"{'case':6}{'T s':>5} {'meth':5} {'param':>7} {'b/sc':>7} {'se/sc':>6} {'b/se':>6} "
          f"{'bnd b/sc':>8} {'bnd se/sc':>9} {'end/se':>7} {'pred':>6} {'max|pred|':>9} {'warn':>5}")
    for case in a.case:
        for d in CASES[case][0]:
            names, res = run(case, d, a.seeds)
            b = res["fdoe_b"]
            for key in ("fdoe", "fdee"):
                f = res[key]
                i = int(np.nanargmax(np.abs(np.nanmean(f["shift"], axis=0))))
                e, s, eb, sb = f["err"][:, i], f["se"][:, i], b["err"][:, i], b["se"][:, i]
                sc, scb = e.std(ddof=1), eb.std(ddof=1)
                largest = np.nanmax(np.abs(f["shift"]), axis=1)
                print(f"{case:6}{d:5g} {key:5} {names[i]:>7} {e.mean() / sc:7.1f} "
                      f"{s.mean() / sc:6.2f} {np.mean(e / s):6.2f} {eb.mean() / scb:8.1f} "
                      f"{sb.mean() / scb:9.2f} {np.mean((e - eb) / s):7.2f} "
                      f"{-np.mean(f['shift'][:, i]):6.2f} {np.median(largest):9.2f} "
                      f"{np.mean(largest > END_TERM_SHIFT):5.2f}", flush=True)


if __name__ == "__main__":
    main()
