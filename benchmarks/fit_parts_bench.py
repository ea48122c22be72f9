"""The frequency-domain fits of issue 12 in their parts, this tree against a named baseline.

Run:  ``python benchmarks/fit_parts_bench.py --before DIR [--rounds 8] [--batch 5]``

``--before DIR`` is a checkout of the previous implementation (for example
``git -C /work/main archive main | tar -x -C /tmp/base-h-12i``).  As in
``run_parts_bench.py`` one worker per tree takes turns with the other,
``--batch`` calls of one part at a time (CPU time per call, medians, one BLAS
thread).  Parts:

* ``tf``            — ``fdoe`` of :func:`estimation_bench.tf_case` (1 in 1 out
  with delay, 5241 samples at 32 Hz, 50 frequencies; transform, fdee start,
  fit, covariances, result with its time response): the ``tf`` row of
  ``speed_bench.py``;
* ``tf_transform``, ``tf_fdee_start``, ``tf_fdoe_data`` — its parts: the band
  transform (``frequency_data``), the fdee start (``equation_error_fit``) and
  ``fdoe(data=...)`` (everything after the transform);
* ``estimate``      — ``sid.estimate(m, "pitch")`` on the loaded
  ``data/hawk/pitch_3211.csv`` (prepare with the rate- and position-limited
  servo of its sidecar, fdoe): the ``estimate`` row;
* ``estimate_fit``  — the same with the servo's deflections given
  (``servo="none"``): the ``estimate_fit`` row;
* ``prepare``, ``transform``, ``fdee_start``, ``fdoe_data``, ``covariances``
  — the parts of ``estimate``: ``prepare_maneuver`` (servo and limit
  warning), ``frequency_data``, ``equation_error_fit``, ``fdoe(data=...)`` and
  ``frequency_covariances`` of its fit;
* ``result``        — ``frequency_result`` of that fit (result assembly and
  time response; not this round's work, for reference).
"""

import dataclasses
import os
import pathlib
import sys
import warnings

HERE = pathlib.Path(__file__).resolve().parent
ROOT = HERE.parent
PARTS = ("tf", "tf_transform", "tf_fdee_start", "tf_fdoe_data", "estimate", "estimate_fit",
         "prepare", "transform", "fdee_start", "fdoe_data", "covariances", "result")


def worker():
    """The jobs of :data:`PARTS` in the tree on PYTHONPATH, served to the parent."""
    for v in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
        os.environ[v] = "1"
    sys.path.insert(0, str(HERE))
    from estimation_bench import TF_BAND_HZ, tf_case
    from run_parts_bench import serve

    import sidlib as sid
    from sidlib.estimation import common, equation_error

    warnings.simplefilter("ignore")
    m = sid.read_maneuver(ROOT / "data" / "hawk" / "pitch_3211.csv")
    model = sid.models.pitch_model(m.airspeed_mps)
    t, U, Z = sid.estimation.prepare_maneuver(m, model)
    md = m.data.copy()
    md["eta_cmd"] = sid.estimation.prepare_maneuver(m, model, detrend=False)[1][0]
    m_fit = dataclasses.replace(m, data=md)
    d = common.frequency_data(t, U, Z, model)
    pm = common.ParamMap(model, model.free_names)
    fit = sid.estimation.fdoe(data=d, model=model)
    core = _core_fit(sid, common, pm, d)
    tfm, tt, tu, tz = tf_case()
    dtf = common.frequency_data(tt, tu, tz, tfm, band_hz=TF_BAND_HZ)
    pmtf = common.ParamMap(tfm, tfm.free_names)
    jobs = {
        "tf": lambda i: sid.estimation.fdoe(tt, tu, tz, tfm, band_hz=TF_BAND_HZ),
        "tf_transform": lambda i: common.frequency_data(tt, tu, tz, tfm, band_hz=TF_BAND_HZ),
        "tf_fdee_start": lambda i: equation_error.equation_error_fit(pmtf, dtf, on_singular="warn",
                                                                     warn=False),
        "tf_fdoe_data": lambda i: sid.estimation.fdoe(data=dtf, model=tfm),
        "estimate": lambda i: sid.estimate(m, "pitch"),
        "estimate_fit": lambda i: sid.estimate(m_fit, "pitch", servo="none"),
        "prepare": lambda i: sid.estimation.prepare_maneuver(m, model),
        "transform": lambda i: common.frequency_data(t, U, Z, model),
        "fdee_start": lambda i: equation_error.equation_error_fit(pm, d, on_singular="warn",
                                                                  warn=False),
        "fdoe_data": lambda i: sid.estimation.fdoe(data=d, model=model),
        "covariances": lambda i: common.frequency_covariances(core, d),
        "result": lambda i: common.frequency_result(
            core, list(pm.names), pm, d, model, method="fdoe", name="", model_name=None,
            reference=None, time_response=True, n_model=len(pm.names)),
    }
    del fit
    serve(jobs)


def _core_fit(sid, common, pm, d):
    """The fdoe core fit (before covariances and result assembly) of the pitch record."""
    from sidlib import mle
    from sidlib.estimation import equation_error, output_error

    ee, _ = equation_error.equation_error_fit(pm, d, on_singular="warn", warn=False)
    jac, res = output_error._fdoe_problem(pm, d, False)
    prob = mle.MLProblem(residuals=res, jacobian=jac, names=list(pm.names), lower=pm.lower,
                         upper=pm.upper, complex_residuals=True)
    return mle.minimize_ml(prob, pm.start(dict(zip(pm.names, ee.theta))))


def main():
    sys.path.insert(0, str(HERE))
    from run_parts_bench import cli

    cli(__file__, worker, PARTS, __doc__.splitlines()[0], rounds=8)

if __name__ == "__main__":
    main()
