"""Benchmark of the estimators on the Hawk pitch maneuver, against a do-it-yourself baseline.

Run:  ``python benchmarks/estimation_bench.py [--repeat N]``

Times, on one core and in the same process:

* ``fdoe``  — frequency-domain output error, transform and equation-error
  start included (what ``sidlib estimate --method fdoe`` does);
* ``fdee``  — frequency-domain equation error from zero;
* ``tdoe``  — time-domain output error;
* baseline — what a user would write without sidlib: ``scipy.optimize.least_squares``
  over a ``control.forced_response`` simulation of the same model (delay by
  interpolating the input), finite-difference Jacobian, same starting values
  as tdoe;

and prints the ratios baseline / method.  The same for the transfer-function
case of issue 12 (:func:`tf_case`: the LOES model of ``data/examples/loes.toml``,
1 input, 1 output, with delay, a 164 s record at 32 Hz = 5241 samples, a band of
50 frequencies): fdoe with its fdee start and time response against the same
do-it-yourself baseline.  Then it fits the nonlinear
longitudinal aircraft model (4 states V, α, θ, q; 11 aerodynamic parameters;
600 samples at 10 Hz) by tdoe and prints the time per fit against its named
baseline, a plain scalar-Python loop (:func:`scalar_tdoe`: RK4 over Python
floats, one extra trajectory per parameter for forward-difference
sensitivities, Gauss-Newton with the noise re-estimated, the same stopping
rule).  ``python benchmarks/speed_bench.py --before DIR`` times the same
nonlinear fit against the previous implementation.
"""

import os

for _v in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_v, "1")          # one core

import argparse
import pathlib
import time
import warnings

import numpy as np

import sidlib as sid


def _timeit(fn, repeat):
    fn()                                   # warm-up (imports, caches)
    ts = []
    for _ in range(repeat):
        t0 = time.process_time()           # CPU time: one thread, steadier on a shared machine
        out = fn()
        ts.append(time.process_time() - t0)
    return float(np.median(ts)), out


def _pitch_data():
    try:
        m = sid.datasets.load_maneuver("hawk", "pitch_3211")
    except Exception:  # noqa: BLE001 - campaign not generated yet
        m = sid.rig.simulate_maneuver("pitch", "3-2-1-1", seed=0)
    compat = {k: m.truth[k] for k in ("lambda_q", "b_q")} if m.truth else None
    model = sid.models.pitch_model(m.airspeed_mps or 30.0)
    t, U, Z = sid.estimation.prepare_maneuver(m, model, compat=compat)
    return m, model, t, U, Z


#: True values of the transfer-function case (those of data/examples/loes_record.json).
TF_TRUTH = {"b1": -0.05, "b0": -0.32, "a1": 4.8, "a0": 16.0, "tau": 0.06}
#: Its band: 50 frequencies at 0.02 Hz.
TF_BAND_HZ = (0.1, 1.08)


def tf_case():
    """The issue's transfer-function case: (model, t [s], U [cm], Z [rad/s]).

    ``q/dx = (b1 s + b0) e^{-sτ} / (s² + a1 s + a0)`` (data/examples/loes.toml),
    a logarithmic stick sweep 0.05–1.5 Hz of 2 cm, 5241 samples at 32 Hz
    (163.8 s), pitch-rate noise 0.05 deg/s (seed 0).
    """
    root = pathlib.Path(__file__).resolve().parents[1]
    model = sid.modelfile.load_model(root / "data" / "examples" / "loes.toml")
    t = np.arange(5241) / 32.0
    dx = sid.inputs.frequency_sweep(t, f0_hz=0.05, f1_hz=1.5, amplitude=2.0,
                                    method="logarithmic", start_s=2.0, duration_s=150.0)
    q = model.with_values(TF_TRUTH).simulate(t, dx[None])[0]
    q = q + np.random.default_rng(0).normal(0.0, np.deg2rad(0.05), t.size)
    return model, t, dx[None], q[None]


def _baseline(model, t, U, Z, start):
    """scipy least_squares over control.forced_response: the way a user would do it."""
    import control
    from scipy.optimize import least_squares

    names = model.free_names
    w = 1.0 / Z.std(axis=1)
    count = [0]

    def simulate(theta):
        count[0] += 1
        p = dict(zip(names, theta))
        A, B, C, D = model.matrices(p)
        tau = model.delays_s(p)
        u = np.array([np.interp(t - d, t, ui) for d, ui in zip(tau, U)])
        return control.forced_response(control.ss(A, B, C, D), t, u).outputs

    def residual(theta):
        return ((Z - simulate(theta)) * w[:, None]).ravel()

    sol = least_squares(residual, start, x_scale="jac")    # 2-point finite differences
    return dict(zip(names, sol.x)), count[0]


def main(repeat=5):
    m, model, t, U, Z = _pitch_data()
    truth = {k: m.truth.get(k, v) for k, v in model.nominal.items()}
    start = np.array([0.8 * truth[k] for k in model.free_names])
    start_map = dict(zip(model.free_names, start))
    print(f"Hawk pitch maneuver {m.name}: {t.size} samples, T = {m.duration_s:g} s, "
          f"band {sid.transforms.default_band(m.duration_s)} Hz")

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        t_fdoe, r_oe = _timeit(lambda: sid.estimation.fdoe(t, U, Z, model, time_response=False),
                               repeat)
        t_fdee, r_ee = _timeit(lambda: sid.estimation.fdee(t, U, Z, model, time_response=False),
                               repeat)
        t_tdoe, r_td = _timeit(lambda: sid.estimation.tdoe(t, U, Z, model, start=start_map),
                               repeat)
        t_base, (p_base, nfev) = _timeit(lambda: _baseline(model, t, U, Z, start),
                                         max(1, repeat // 2))

    print(f"\n{'method':<34}{'time [ms]':>10}{'baseline / method':>20}")
    for label, tt in [("fdoe (transform + fdee start)", t_fdoe), ("fdee (from zero)", t_fdee),
                      ("tdoe (start 0.8 x truth)", t_tdoe)]:
        print(f"{label:<34}{1e3 * tt:>10.2f}{t_base / tt:>20.1f}")
    print(f"{'baseline least_squares+control':<34}{1e3 * t_base:>10.2f}{1.0:>20.1f}"
          f"   ({nfev} simulations)")
    print("\nestimates:")
    for k in model.free_names:
        print(f"  {k:<8} truth {truth[k]:>9.4f}  fdoe {r_oe.params[k]:>9.4f}  fdee "
              f"{r_ee.params[k]:>9.4f}  tdoe {r_td.params[k]:>9.4f}  baseline {p_base[k]:>9.4f}")

    # transfer function with delay, 5241 samples, 50 frequencies
    tf, tt, tu, tz = tf_case()
    tstart = np.array([0.8 * TF_TRUTH[k] for k in tf.free_names])
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        t_tf, r_tf = _timeit(lambda: sid.estimation.fdoe(tt, tu, tz, tf, band_hz=TF_BAND_HZ),
                             repeat)
        t_tfb, (p_tfb, nfev_tf) = _timeit(lambda: _baseline(tf, tt, tu, tz, tstart),
                                          max(1, repeat // 2))
    print(f"\ntransfer function with delay ({tt.size} samples at 32 Hz, "
          f"{r_tf.info['n_freq']} frequencies):")
    print(f"{'fdoe (fdee start, time response)':<34}{1e3 * t_tf:>10.2f}{t_tfb / t_tf:>20.1f}")
    print(f"{'baseline least_squares+control':<34}{1e3 * t_tfb:>10.2f}{1.0:>20.1f}"
          f"   ({nfev_tf} simulations)")
    for k in tf.free_names:
        print(f"  {k:<8} truth {TF_TRUTH[k]:>9.4f}  fdoe {r_tf.params[k]:>9.4f}  "
              f"baseline {p_tfb[k]:>9.4f}")

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        lon, tl, de, z, lstart = longitudinal_case()
        t_lon, r_lon = _timeit(lambda: sid.estimation.tdoe(tl, de[None], z, lon, start=lstart),
                               max(1, repeat // 2))
        t_sc, (p_sc, it_sc) = _timeit(lambda: scalar_tdoe(lon, tl, de, z, lstart),
                                      max(1, repeat // 4))
    print(f"\nnonlinear longitudinal model by tdoe ({len(r_lon.params)} parameters, "
          f"{tl.size} samples at 10 Hz, start 1.1 x truth): {1e3 * t_lon:.0f} ms per fit, "
          f"{r_lon.iterations} iterations, converged={r_lon.converged}")
    print(f"baseline plain scalar-Python loop: {1e3 * t_sc:.0f} ms per fit ({it_sc} iterations); "
          f"baseline / tdoe {t_sc / t_lon:.1f}; largest estimate difference "
          f"{max(abs(p_sc[k] / r_lon.params[k] - 1) for k in p_sc):.1e} relative")


def longitudinal_case():
    """The nonlinear benchmark case: model, t [s], elevator [rad], noisy outputs, start."""
    lon, trim = sid.models.longitudinal_model()
    tl = np.arange(600) * 0.1
    de = trim["de"] + np.deg2rad(sid.inputs.multistep("3-2-1-1", tl, pulse_width_s=1.0,
                                                      amplitude=2.0, start_s=2.0))
    y = lon.simulate(tl, de[None])
    sig = np.array([0.1, np.deg2rad(0.1), np.deg2rad(0.1), np.deg2rad(0.2)])
    z = y + np.random.default_rng(0).normal(size=y.shape) * sig[:, None]
    lstart = {k: 1.1 * v for k, v in sid.models.LONGITUDINAL_TRUTH.items()}
    return lon, tl, de, z, lstart


def scalar_tdoe(model, t, de, z, start, tol=1e-6, max_iter=50):
    """The named baseline: output error written as a plain scalar-Python loop.

    RK4 over Python floats (the model function called on floats), the
    sensitivities by forward differences (one more trajectory per
    parameter), Gauss-Newton on the ML cost with S_vv re-estimated from the
    residuals each iteration, stopped when the relative cost change is below
    ``tol`` (the paper's rule).  Returns (estimates, iterations).
    """
    f = model.f
    names = model.free_names
    dt = float(t[1] - t[0])
    ul = de.tolist()
    um = (0.5 * (de[1:] + de[:-1])).tolist()
    x0 = model.initial_state().tolist()
    n = len(x0)

    def trajectory(theta):
        p = dict(model.params)
        p.update(zip(names, theta))
        x, out = x0, [x0]
        for k in range(len(ul) - 1):
            k1 = f(x, [ul[k]], p)
            k2 = f([x[i] + 0.5 * dt * k1[i] for i in range(n)], [um[k]], p)
            k3 = f([x[i] + 0.5 * dt * k2[i] for i in range(n)], [um[k]], p)
            k4 = f([x[i] + dt * k3[i] for i in range(n)], [ul[k + 1]], p)
            x = [x[i] + dt / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i]) for i in range(n)]
            out.append(x)
        return np.array(out).T

    theta = np.array([start[k] for k in names])
    y = trajectory(theta)
    for it in range(1, max_iter + 1):
        v = z - y
        w = 1.0 / np.mean(v ** 2, axis=1)                 # S_vv from the residuals
        q0 = float(np.sum(w[:, None] * v ** 2))
        h = 1e-6 * np.maximum(np.abs(theta), 1e-2)
        J = np.stack([(trajectory(theta + h[j] * np.eye(theta.size)[j]) - y) / h[j]
                      for j in range(theta.size)], axis=-1)          # (n_out, N, n_p)
        H = np.einsum("onp,o,onq->pq", J, w, J)
        g = np.einsum("onp,o,on->p", J, w, v)
        theta = theta + np.linalg.solve(H, g)
        y = trajectory(theta)
        q = float(np.sum(w[:, None] * (z - y) ** 2))      # same S_vv: the paper's rule
        if abs(q0 - q) < tol * q0:
            break
    return dict(zip(names, theta)), it


if __name__ == "__main__":
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=5, help="timed repetitions (median)")
    main(ap.parse_args().repeat)
