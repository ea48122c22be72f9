"""Property-based tests (hypothesis) of the pieces everything else rests on."""

import math

import numpy as np
import pytest

hypothesis = pytest.importorskip("hypothesis")
from hypothesis import given, settings  # noqa: E402
from hypothesis import strategies as st  # noqa: E402

import sidlib as sid  # noqa: E402

FAST = settings(max_examples=25, deadline=None)
SLOW = settings(max_examples=4, deadline=None)


@FAST
@given(n=st.integers(64, 600), dt=st.sampled_from([0.01, 0.02, 0.005]),
       f0=st.floats(0.05, 2.0), width=st.floats(0.2, 5.0), seed=st.integers(0, 2 ** 16))
def test_transform_equals_the_direct_sum(n, dt, f0, width, seed):
    nyq = 0.5 / dt
    f1 = min(f0 + width, nyq)
    if f1 <= f0 + 0.02:
        return
    x = np.random.default_rng(seed).normal(size=(2, n))
    ft = sid.transforms.FourierTransform(n, dt, band_hz=(f0, f1), df_hz=0.02)
    # the direct sum, written out: S(f) = sum_k x_k exp(-j 2 pi f k dt)
    k = np.arange(n)
    direct = x @ np.exp(-2j * np.pi * np.outer(k * dt, ft.f_hz))
    np.testing.assert_allclose(ft.dft_sum(x), direct, atol=1e-9 * np.sqrt(n) * 10)


coef = st.floats(-20, 20, allow_nan=False).filter(lambda v: abs(v) > 1e-3)


@FAST
@given(num=st.lists(coef, min_size=1, max_size=3), den=st.lists(coef, min_size=2, max_size=3),
       tau=st.floats(0.0, 0.5), w=st.lists(st.floats(0.01, 50.0), min_size=1, max_size=5))
def test_toml_transfer_function_matches_control_tf(num, den, tau, w):
    import control
    num = num[:len(den) + 1]
    names_n = [f"b{i}" for i in range(len(num))]
    names_d = [f"a{i}" for i in range(len(den))]
    q = lambda xs: "[" + ", ".join(f'"{x}"' for x in xs) + "]"  # noqa: E731
    start = "\n".join(f"{k} = {v!r}" for k, v in zip(names_n + names_d + ["tau"],
                                                      num + den + [tau]))
    text = (f'name = "h"\nkind = "transfer_function"\ninputs = ["u"]\noutputs = ["y"]\n'
            f'num = {q(names_n)}\nden = {q(names_d)}\ndelay = "tau"\n[start]\n{start}\n')
    m = sid.modelfile.model_from_toml(text)
    w = np.asarray(w)
    H = m.frequency_response(w)[0, 0]
    G = control.tf(num, [1.0] + den)
    ref = np.array([complex(G(1j * wi)) for wi in w]) * np.exp(-1j * w * tau)
    np.testing.assert_allclose(H, ref, rtol=1e-7, atol=1e-9 * (1 + np.abs(ref).max()))
    m2 = sid.modelfile.build_model(sid.modelfile.model_definition(m))
    np.testing.assert_allclose(m2.frequency_response(w)[0, 0], H, rtol=1e-12)


def _second_order(wn, zeta, gain, tau):
    truth = {"b0": gain * wn ** 2, "a1": 2 * zeta * wn, "a0": wn ** 2, "tau": tau}
    model = sid.models.transfer_function_model(
        "so", ["b0"], ["a1", "a0"], input="u", output="y", delay="tau",
        nominal={"b0": 1.0, "a1": 1.0, "a0": 1.0, "tau": 0.0})
    t = np.arange(0.0, 20.0, 0.01)
    u = sid.inputs.multistep("3-2-1-1", t, pulse_width_s=0.35 / (wn / 2 / math.pi),
                             amplitude=1.0, start_s=1.0)[None]
    z = model.with_values(truth).simulate(t, u)
    return model, truth, t, u, z


@SLOW
@given(wn=st.floats(2.0, 10.0), zeta=st.floats(0.3, 0.9), gain=st.floats(-3.0, 3.0)
       .filter(lambda g: abs(g) > 0.2), tau=st.floats(0.02, 0.3),
       method=st.sampled_from(["fdee", "fdoe", "tdoe"]))
def test_estimators_recover_stable_second_order_systems(wn, zeta, gain, tau, method):
    model, truth, t, u, z = _second_order(wn, zeta, gain, tau)
    start = {k: v * 1.15 for k, v in truth.items()}   # near, not at, the truth
    r = sid.estimate((t, u, z), model, method=method, band_hz=(0.1, 4.0),
                     start=None if method == "fdee" else start)
    for k, v in truth.items():
        assert r.params[k] == pytest.approx(v, rel=2e-2, abs=2e-3), (k, r.params.to_dict())
