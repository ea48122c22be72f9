"""The fast paths of the frequency-domain fits and the servo give the general paths' numbers.

Issue 12: transfer-function models evaluated as polynomials in jω (fdee's Levy
residuals and fdoe's response), the 2-state resolvent in closed form, the
affinity of a model decided from its structure, the Jacobians of an affine
model shared by its copies, and the held-command servo collapsed onto the
coarse grid (with the fine-grid loop where a limit binds).  Each is checked
against the general path it replaces, and the fall-backs against the
conditions that must trigger them.
"""

import dataclasses
import io
import pathlib
import warnings

import numpy as np
import pytest
from numpy.testing import assert_allclose

import sidlib as sid
from sidlib import actuator
from sidlib._cache import BoundedCache
from sidlib import io as sid_io
from sidlib.actuator import PAPER_SERVO, Servo
from sidlib.estimation import common, equation_error, output_error
from sidlib.exceptions import ActuatorLimitWarning
from sidlib.models import LinearModel, Parameter, discrete, linear

TRUTH = {"b1": -2.0, "b0": -3.0, "a1": 3.8, "a0": 52.0, "tau": 0.3}


def _tf_record(model, seed=0):
    t = np.arange(0, 12, 0.01)
    cmd = sid.inputs.multistep("3-2-1-1", t, pulse_width_s=0.3, amplitude=0.05)
    eta = PAPER_SERVO.simulate(t, cmd)
    q = model.simulate(t, eta[None], TRUTH)[0]
    q = q + np.random.default_rng(seed).normal(0, 2e-4, t.size)
    return t, eta[None], q[None]


@pytest.fixture(scope="module")
def tf():
    model = sid.models.transfer_function_model(
        "q_eta", ["b1", "b0"], ["a1", "a0"], input="eta", output="q", delay="tau",
        input_unit="deg")
    t, u, z = _tf_record(model)
    fd = common.frequency_data(t, u, z, model)
    return model, fd, (t, u, z)


def test_transfer_polynomials_are_the_coefficients(tf):
    model = tf[0]
    base, S = model._transfer_polynomials()
    th = np.array([TRUTH[k] for k in model.free_names])
    den = base[0] + S[0] @ th
    num = base[1] + S[1] @ th
    assert_allclose(den, [1.0, 3.8, 52.0])
    assert_allclose(num, np.array([0.0, -2.0, -3.0]) * 180 / np.pi)      # per rad of input
    assert sid.models.pitch_model(30.0)._transfer_polynomials() is None


def test_transfer_polynomials_through_a_model_file():
    root = __import__("pathlib").Path(__file__).resolve().parents[1]
    model = sid.modelfile.load_model(root / "data" / "examples" / "loes.toml")
    assert model._transfer_polynomials() is not None


@pytest.mark.parametrize("scale", [0.0, 0.7, 1.0])
def test_levy_residuals_from_the_coefficients_equal_the_charpoly_path(tf, scale):
    model, fd, _ = tf
    pm = common.ParamMap(model, model.free_names)
    th = scale * np.array([TRUTH[k] for k in pm.names])
    fast = equation_error._TransferEE(pm, fd)
    general = equation_error._TransferEE(pm, fd, structure=False)
    assert fast.affine is True and general.affine is None
    v1, dv1 = fast(th)
    v2, dv2 = general(th)
    assert_allclose(v1, v2, rtol=1e-12, atol=1e-12 * np.abs(v2).max())
    assert_allclose(dv1, dv2, rtol=1e-12, atol=1e-12 * np.abs(dv2).max())
    assert_allclose(fast.measured, general.measured, rtol=1e-12)
    # the structural answer is the numerical test's
    lin = [i for i, k in enumerate(pm.names) if k != "tau"]
    assert equation_error._is_affine(general, th, lin)


@pytest.mark.parametrize("scale", [0.5, 1.0])
def test_polynomial_response_equals_the_state_space_one(tf, scale):
    model, fd, _ = tf
    pm = common.ParamMap(model, model.free_names)
    th = scale * np.array([TRUTH[k] for k in pm.names])
    Y1, dY1 = output_error._FreqResponse(pm, fd)(th)
    Y2, dY2 = output_error._FreqResponse(pm, fd, structure=False)(th)
    assert_allclose(Y1, Y2, rtol=1e-11, atol=1e-12 * np.abs(Y2).max())
    assert_allclose(dY1, dY2, rtol=1e-11, atol=1e-12 * np.abs(dY2).max())
    Y3, none = output_error._FreqResponse(pm, fd)(th, jac=False)
    assert none is None
    assert_allclose(Y3, Y1, rtol=1e-15)


def test_fdoe_and_fdee_of_a_transfer_function_equal_the_general_path(tf, monkeypatch):
    model, _, (t, u, z) = tf
    fast = [sid.estimation.fdoe(t, u, z, model), sid.estimation.fdee(t, u, z, model)]
    monkeypatch.setattr(LinearModel, "_transfer_polynomials", lambda self: None)
    slow = [sid.estimation.fdoe(t, u, z, model), sid.estimation.fdee(t, u, z, model)]
    for a, b in zip(fast, slow):
        assert_allclose(a.params, b.params, rtol=1e-7)
        assert_allclose(a.std_errors, b.std_errors, rtol=1e-6)
        assert_allclose(a.std_errors_corrected, b.std_errors_corrected, rtol=1e-6)


@pytest.mark.parametrize("n", [1, 2, 3])
def test_closed_form_resolvent_equals_the_inverse(n):
    rng = np.random.default_rng(n)
    A = rng.normal(size=(n, n)) - 2 * np.eye(n)
    jw = 1j * np.linspace(0.1, 30.0, 57)
    R = output_error._resolvent(jw, A)
    ref = np.linalg.inv(jw[:, None, None] * np.eye(n) - A).transpose(1, 2, 0)
    assert R.shape == (n, n, jw.size)
    assert_allclose(R, ref, rtol=1e-13, atol=1e-15)


def _siso_state_space():
    """Two states, output q only (C not square): fdee goes the Levy way through charpoly."""
    def build(p):
        return ([[0.0, 1.0], [p["m_w"], p["m_q"]]], [[0.0], [p["m_eta"]]], [[0.0, 1.0]], [[0.0]])
    params = [Parameter("m_w", -50.0), Parameter("m_q", -4.0), Parameter("m_eta", -20.0),
              Parameter("tau", 0.05, bounds=(0.0, 2.0))]
    return LinearModel("sp", ["theta", "q"], ["eta"], ["q"], params, build,
                       delays={"eta": "tau"})


def test_siso_state_space_model_keeps_the_general_path():
    model = _siso_state_space()
    assert model._transfer_polynomials() is None
    t = np.arange(0, 12, 0.01)
    eta = PAPER_SERVO.simulate(t, sid.inputs.multistep("3-2-1-1", t, pulse_width_s=0.3,
                                                        amplitude=0.02))
    z = model.simulate(t, eta[None]) + np.random.default_rng(1).normal(0, 1e-4, t.size)
    fd = common.frequency_data(t, eta[None], z, model)
    pm = common.ParamMap(model, model.free_names)
    ee = equation_error._TransferEE(pm, fd)
    assert ee.affine is None                      # decided numerically
    resp = output_error._FreqResponse(pm, fd)
    assert not resp.tf
    r = sid.estimation.fdoe(t, eta[None], z, model)
    assert_allclose(r.params[["m_w", "m_q", "m_eta"]], [-50.0, -4.0, -20.0], rtol=0.02)


def test_declared_affine_models_share_exact_jacobians():
    m = sid.models.pitch_model(30.0)
    ref = m._fd_jacobians(m.values(), exact_affine=True)
    a = m.with_free(m.free_names, only=True)
    b = m.with_values(m_q=-7.0).with_free(m.free_names, only=True)
    ja, jb = a.jacobians(), b.jacobians()
    for x, y, r in zip(ja, jb, ref):
        assert x is y                             # computed once, shared
        assert_allclose(x, r, rtol=0, atol=0)
    sub = m.with_free(["m_w", "m_q"], only=True).jacobians()
    assert sub[0].shape[0] == 2
    assert_allclose(sub[0], ref[0][[m.free_names.index("m_w"), m.free_names.index("m_q")]])


# -- the servo of the estimate path -------------------------------------------------------
def _general(servo, t, cmd, k=10):
    dt = t[1] - t[0]
    tf = t[0] + (np.arange(t.size * k) + 0.5) * dt / k
    return actuator._at_samples(servo.simulate(tf, np.repeat(cmd, k)).reshape(t.size, k))


@pytest.mark.parametrize("fs", [100.0, 50.0, 32.0])          # 1, 2 and 4 sub-steps per fine step
@pytest.mark.parametrize("servo", [PAPER_SERVO, dataclasses.replace(PAPER_SERVO, rate_limit_dps=300.0, position_limit_deg=25.0),
                                   Servo(15.0, 0.4, gain=0.8, rate_limit_dps=200.0)])
def test_held_servo_on_the_coarse_grid_equals_the_fine_grid(fs, servo):
    t = np.arange(0, 12, 1 / fs)
    cmd = np.deg2rad(sid.inputs.multistep("3-2-1-1", t, pulse_width_s=0.3, amplitude=1.5,
                                          start_s=1.0)) + 0.01
    y, binds = actuator._held_response(servo, t, cmd, 10)
    assert not binds
    ref = _general(servo, t, cmd)
    assert_allclose(y, ref, rtol=0, atol=1e-13 * np.abs(ref).max())


@pytest.mark.parametrize("servo", [dataclasses.replace(PAPER_SERVO, rate_limit_dps=300.0, position_limit_deg=10.0),
                                   dataclasses.replace(PAPER_SERVO, rate_limit_dps=40.0)])
def test_binding_limits_fall_back_to_the_sequential_loop(servo):
    t = np.arange(0, 12, 0.01)
    cmd = np.deg2rad(sid.inputs.multistep("3-2-1-1", t, pulse_width_s=0.3, amplitude=15.0,
                                          start_s=1.0))
    y, binds = actuator._held_response(servo, t, cmd, 10)
    assert binds
    m = sid.Maneuver.from_arrays(t, {"eta_cmd": cmd, "q": np.sin(t), "theta": np.cos(t)},
                                 axis="pitch", airspeed_mps=30.0)
    d = actuator.surface_deflection(m, servo)["eta"].to_numpy()
    assert_allclose(d, _general(servo, t, cmd), rtol=0, atol=0)      # the loop's numbers
    assert np.abs(d - y).max() > 1e-3                                 # which are not linear


def _held_full_check(servo, t, cmd, monkeypatch):
    """_held_response with its limit bound disabled: the check on every sub-step."""
    with monkeypatch.context() as mp:
        mp.setattr(actuator, "_limits_clear", lambda *a: False)
        return actuator._held_response(servo, t, cmd, 10)


@pytest.mark.parametrize("servo", [dataclasses.replace(PAPER_SERVO, rate_limit_dps=300.0, position_limit_deg=25.0),
                                   Servo(15.0, 0.4, gain=0.8, rate_limit_dps=200.0),
                                   Servo(30.0, 0.9, position_limit_deg=5.0)])
def test_limit_bound_skips_the_substep_check_with_the_same_numbers(servo, monkeypatch):
    t = np.arange(0, 12, 0.01)
    cmd = np.deg2rad(sid.inputs.multistep("3-2-1-1", t, pulse_width_s=0.3, amplitude=1.5,
                                          start_s=1.0)) + 0.01
    calls = []
    orig = actuator._limits_clear
    monkeypatch.setattr(actuator, "_limits_clear", lambda *a: calls.append(orig(*a)) or calls[-1])
    y, binds = actuator._held_response(servo, t, cmd, 10)
    assert calls == [True]                                   # the bound decided
    y_ref, binds_ref = _held_full_check(servo, t, cmd, monkeypatch)
    assert not binds and not binds_ref
    assert_allclose(y, y_ref, rtol=0, atol=1e-15 * np.abs(y_ref).max())
    assert_allclose(y, _general(servo, t, cmd), rtol=0, atol=1e-13 * np.abs(y_ref).max())


def test_limit_bound_defers_to_the_substep_check_near_and_beyond_the_limits(monkeypatch):
    t = np.arange(0, 12, 0.01)
    base = np.deg2rad(sid.inputs.multistep("3-2-1-1", t, pulse_width_s=0.3, amplitude=1.0,
                                           start_s=1.0))
    servo = dataclasses.replace(PAPER_SERVO, rate_limit_dps=300.0, position_limit_deg=10.0)
    rng = np.random.default_rng(3)
    seen = {True: 0, False: 0}
    for amp in np.concatenate([[9.5, 10.5, 15.0], rng.uniform(1.0, 16.0, 25)]):
        cmd = amp * base
        calls = []
        orig = actuator._limits_clear
        with monkeypatch.context() as mp:
            mp.setattr(actuator, "_limits_clear",
                       lambda *a: calls.append(orig(*a)) or calls[-1])
            y, binds = actuator._held_response(servo, t, cmd, 10)
        y_ref, binds_ref = _held_full_check(servo, t, cmd, monkeypatch)
        assert binds == binds_ref                            # never a different verdict
        assert_allclose(y, y_ref, rtol=0, atol=1e-15 * np.abs(y_ref).max())
        if calls[0]:
            assert not binds_ref                             # the bound is sound
        seen[calls[0]] += 1
        if amp >= 9.5:
            assert calls == [False] or not binds_ref         # near the limit: the full check
    assert seen[True] and seen[False]
    # at 10.5 deg the position limit binds: the bound cannot clear it
    assert actuator._held_response(servo, t, 10.5 * base, 10)[1]


def test_limit_bound_not_used_with_substeps(monkeypatch):
    """Two or more sub-steps per fine step (ns > 1): the ramp; always the full check."""
    t = np.arange(0, 12, 1 / 50.0)
    cmd = np.deg2rad(sid.inputs.multistep("3-2-1-1", t, pulse_width_s=0.3, amplitude=1.5,
                                          start_s=1.0))
    monkeypatch.setattr(actuator, "_limits_clear",
                        lambda *a: pytest.fail("the bound is for ns = 1 only"))
    y, binds = actuator._held_response(dataclasses.replace(PAPER_SERVO, rate_limit_dps=300.0), t, cmd, 10)
    assert not binds


def test_prepare_warns_from_the_same_simulation():
    t = np.arange(0, 12, 0.01)
    base = np.deg2rad(sid.inputs.multistep("3-2-1-1", t, pulse_width_s=0.3, amplitude=1.0,
                                           start_s=1.0))
    servo = dataclasses.replace(PAPER_SERVO, rate_limit_dps=300.0, position_limit_deg=10.0)
    model = sid.models.pitch_model(30.0)
    for amp, warns in ((1.0, False), (15.0, True)):
        m = sid.Maneuver.from_arrays(t, {"eta_cmd": amp * base, "q": np.sin(t),
                                         "theta": np.cos(t)}, axis="pitch", airspeed_mps=30.0)
        with warnings.catch_warnings(record=True) as w:
            warnings.simplefilter("always")
            _, U, _ = common.prepare_maneuver(m, model, servo=servo, detrend=False)
        got = [x for x in w if issubclass(x.category, ActuatorLimitWarning)]
        assert bool(got) is warns
        assert_allclose(U[0], _general(servo, t, amp * base), rtol=0,
                        atol=1e-13 if not warns else 0.0)
        if warns:
            # counted on the response without limits at the sample instants
            y, _ = actuator._held_response(servo, t, amp * base, 10)
            n = int(np.sum(np.abs(np.rad2deg(y)) > 10.0))
            assert f"{n} samples beyond the position limit ±10 deg" in str(got[0].message)


# -- discretisation through the eigendecomposition -------------------------------------------

def _random_systems(kind, rng, count=40):
    """Random (A, B, dt) of one kind: stable, unstable, oscillatory, with an integrator."""
    for _ in range(count):
        n, m = int(rng.integers(1, 6)), int(rng.integers(1, 4))
        Q = np.linalg.qr(rng.normal(size=(n, n)))[0] @ np.diag(rng.uniform(0.5, 2.0, n))
        re = rng.uniform(0.1, 30.0, n)
        if kind == "stable":
            lam = -re
        elif kind == "unstable":
            lam = re * rng.choice([-1.0, 1.0], n)
            lam[0] = abs(lam[0])
        else:
            lam = -re * (kind == "oscillatory")
        A = Q @ np.diag(lam) @ np.linalg.inv(Q)
        if kind == "oscillatory" and n >= 2:        # complex pairs, up to 40 rad/s
            w = rng.uniform(0.5, 40.0)
            A[:2, :2] = [[-re[0], w], [-w, -re[0]]]
            A = Q @ A @ np.linalg.inv(Q)
        if kind == "integrator":
            A[:, 0] = 0.0                           # a zero eigenvalue (x1' does not feed back)
            A[0, 0] = 0.0
        yield A, rng.normal(size=(n, m)), float(10 ** rng.uniform(-3, 0))


@pytest.mark.parametrize("kind", ["stable", "unstable", "oscillatory", "integrator"])
@pytest.mark.parametrize("method", ["zoh", "foh"])
def test_eigendecomposition_discretisation_equals_scipy_expm(kind, method):
    rng = np.random.default_rng(["stable", "unstable", "oscillatory", "integrator"].index(kind))
    used = 0
    for A, B, dt in _random_systems(kind, rng):
        fast = discrete._discretise_eig(A, B, dt, method)
        with discrete.scipy_expm():
            ref = discrete.discretise(A, B, dt, method)
        if fast is None:                            # ill-conditioned: discretise falls back
            continue
        used += 1
        for f, r in zip(fast, ref):
            assert f.shape == r.shape and f.dtype == r.dtype == float
            assert_allclose(f, r, rtol=0, atol=1e-11 * max(np.abs(r).max(), 1e-300))
    assert used >= 30                               # the fast path, not the fall-back, was tested


def test_eigendecomposition_discretisation_in_a_batch_and_at_small_steps():
    rng = np.random.default_rng(5)
    A = rng.normal(size=(7, 3, 3)) * 5
    B = rng.normal(size=(3, 2))                     # broadcast over the batch
    for dt in (1e-9, 1e-4, 0.01, 0.5):              # |lambda dt| on both sides of the series' radius
        fast = discrete._discretise_eig(A, B, dt, "foh")
        assert fast is not None
        with discrete.scipy_expm():
            ref = discrete.discretise(A, B, dt, "foh")
        assert [f.shape for f in fast] == [(7, 3, 3), (7, 3, 2), (7, 3, 2)]
        for f, r in zip(fast, ref):
            assert_allclose(f, r, rtol=0, atol=1e-12 * np.abs(r).max())


def test_phi_functions_equal_their_definitions():
    # beyond the series' radius (1/2) only, and both sides of it in one array
    z = np.array([0.3, -0.49j, 0.9, -0.99, 0.5j, 1.01, -3 + 4j, 20.0, -50.0], dtype=complex)
    for zz in (z[2:], z):
        p1, p2 = discrete._phi12(zz)
        assert_allclose(p1, np.expm1(zz) / zz, rtol=1e-14)
        assert_allclose(p2, (np.exp(zz) - 1 - zz) / zz**2, rtol=1e-12)
    z = np.array([1e-6j, 1e-12, 0.0])                    # near 0, where the closed forms cancel
    p1, p2 = discrete._phi12(z)
    assert_allclose(p1, 1 + z / 2 + z**2 / 6, rtol=1e-16)
    assert_allclose(p2, 0.5 + z / 6 + z**2 / 24, rtol=1e-16)


@pytest.mark.parametrize("A", [[[0.0, 1.0], [0.0, 0.0]],            # double integrator: defective
                               [[-2.0, 1.0], [0.0, -2.0]],          # a Jordan block
                               [[-2.0, 1e6], [0.0, -2.0 - 1e-6]]])  # nearly repeated: cond > 1e4
def test_defective_and_ill_conditioned_matrices_fall_back_to_scipy_expm(A, monkeypatch):
    B = [[0.0], [1.0]]
    assert discrete._discretise_eig(np.array(A), np.array(B), 0.1, "foh") is None
    with discrete.scipy_expm():
        ref = discrete.discretise(A, B, 0.1, "foh")
    calls = []
    real = discrete.scipy.linalg.expm
    monkeypatch.setattr(discrete.scipy.linalg, "expm", lambda M: calls.append(M) or real(M))
    got = discrete.discretise(A, B, 0.1, "foh")
    assert len(calls) == 1                          # the fall-back ran
    for g, r in zip(got, ref):
        assert np.array_equal(g, r)
    discrete.discretise([[-1.0, 0.0], [0.0, -3.0]], B, 0.1, "foh")
    assert len(calls) == 1                          # a diagonalisable one does not call it


def test_the_rig_discretises_with_scipy_expm(monkeypatch):
    # the committed campaigns were made with scipy's expm: the rig must keep calling it
    calls = []
    real = discrete.scipy.linalg.expm
    monkeypatch.setattr(discrete.scipy.linalg, "expm", lambda M: calls.append(M) or real(M))
    discrete._discretise_of.cache_clear()           # an earlier test's rig may have filled it
    sid.rig.fly("pitch", np.zeros(50), seed=0, vibration=False, background=False)
    assert len(calls) >= 2                          # the servo and the axis dynamics
    n = len(calls)
    PAPER_SERVO.simulate(np.arange(0, 0.5, 0.01), np.ones(50))
    assert len(calls) == n                          # outside the rig: the eigendecomposition
    assert not discrete._USE_SCIPY_EXPM.get()       # the rig left the switch as it found it


# -- the band transform ---------------------------------------------------------------------
@pytest.mark.parametrize("n, dt, band, fft", [(1200, 0.01, (0.18, 3.0), 5000),
                                             (5241, 1 / 32, (0.1, 1.08), 1600),   # folded
                                             (1000, 0.01, (0.15, 2.0), None),     # off the bins
                                             (1000, 0.013, (0.2, 2.0), None)])    # 1/(dt df) not whole
def test_fft_transform_equals_the_direct_sum(n, dt, band, fft):
    from sidlib import transforms
    ft = transforms.FourierTransform(n, dt, band_hz=band)
    bins = transforms._fft_bins(ft._theta, n)
    assert (bins is None) == (fft is None)
    if bins is not None:
        assert bins[0] == fft
    x = np.random.default_rng(0).normal(size=(3, n))
    ref = x @ np.exp(-1j * np.outer(np.arange(n), ft._theta))
    for data in (x, x + 0.5j * x[::-1]):
        want = data @ np.exp(-1j * np.outer(np.arange(n), ft._theta))
        got = transforms._direct_dft(data, ft._theta, n)
        assert_allclose(got, want, rtol=0, atol=1e-12 * np.abs(want).max())
    assert_allclose(ft.dft_sum(x[0]), ref[0], rtol=0, atol=1e-12 * np.abs(ref).max())



@pytest.mark.parametrize("n, dt, band, on_bins", [(1200, 0.01, (0.18, 3.0), True),
                                                 (5241, 1 / 32, (0.1, 1.08), True),
                                                 (1000, 0.013, (0.2, 2.0), False)])
@pytest.mark.parametrize("rule", ["cubic", "trapezoid"])
def test_end_table_transform_equals_the_end_corrected_sum(n, dt, band, on_bins, rule,
                                                          monkeypatch):
    # the end corrections as one (8, F) product, the FFT's bins found once per grid: the
    # weighted sum of quadrature_weights' definition, on and off the FFT grid
    from sidlib import transforms
    ft = transforms.FourierTransform(n, dt, band_hz=band, end_correction=rule)
    assert (ft._bins is not None) == on_bins
    if not on_bins:          # the fall-back: the direct sum, no FFT
        monkeypatch.setattr(transforms, "_fft_dft", lambda *a: pytest.fail("FFT off the bins"))
    W, d = ft.quadrature_weights
    th, M = ft.omega_rad_s * dt, n - 1
    rng = np.random.default_rng(1)
    x = rng.normal(size=(2, 3, n))
    for data in (x, x + 0.3j * x[..., ::-1]):
        S = data @ np.exp(-1j * np.outer(np.arange(n), th))
        want = dt * (W * S + data[..., :4] @ d.T
                     + np.exp(-1j * th * M) * (data[..., ::-1][..., :4] @ np.conj(d).T))
        got = ft(data)
        assert_allclose(got, want, rtol=0, atol=1e-12 * np.abs(want).max())
        assert_allclose(ft(np.moveaxis(data, -1, 0), axis=0), np.moveaxis(got, -1, 0),
                        rtol=0, atol=1e-13 * np.abs(want).max())


# -- fdee's delay grid and the Newton loop's normal equations (issue 12, round 4) -----------
def _grid_parts(seed=3, r=2, F=60, q=3, exact=False):
    """Random ``[J | v]`` parts of a grid search and the phases of a 9-point delay grid."""
    rng = np.random.default_rng(seed)

    def c(*shape):
        return rng.normal(size=shape) + 1j * rng.normal(size=shape)

    P, Q = c(r, F, q + 1), c(r, F, q + 1)
    if exact:       # v = -J δ for one δ at every delay: each grid point fits to zero residual
        delta = rng.normal(size=q)
        P[..., q], Q[..., q] = -P[..., :q] @ delta, -Q[..., :q] @ delta
    jw = 1j * 2 * np.pi * np.linspace(0.2, 3.0, F)
    return P, Q, equation_error._phases(np.arange(9) * 0.08, jw)


def test_grid_costs_from_gram_matrices_equal_the_direct_path():
    P, Q, E = _grid_parts()
    a = P[None] + Q[None] * E[:, None, :, None]
    direct = equation_error._grid_costs_direct(a[..., -1], a[..., :-1])
    gram = equation_error._grid_costs_gram(P, Q, E)
    assert gram is not None
    assert_allclose(gram, direct, rtol=1e-12, atol=1e-12)
    assert np.argmin(gram) == np.argmin(direct)
    # the solutions too
    c_d, d_d = equation_error._grid_costs_direct(a[..., -1], a[..., :-1], with_delta=True)
    c_g, d_g = equation_error._grid_costs_gram(P, Q, E, with_delta=True)
    assert np.array_equal(c_g, gram) and np.array_equal(c_d, direct)
    assert_allclose(d_g, d_d, rtol=1e-9, atol=1e-12 * np.abs(d_d).max())


def test_grid_costs_fall_back_where_the_fit_leaves_no_residual():
    P, Q, E = _grid_parts(exact=True)
    assert equation_error._grid_costs_gram(P, Q, E) is None


def _state_ee_of(name, model):
    """(FrequencyData, ParamMap, _StateEE) of a committed Hawk record and a rig model factory."""
    root = pathlib.Path(__file__).resolve().parents[1]
    m = sid.read_maneuver(root / "data" / "hawk" / f"{name}.csv")
    model = model(m.airspeed_mps)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        fd = common.frequency_data(*sid.estimation.prepare_maneuver(m, model), model)
    pm = common.ParamMap(model, model.free_names)
    return fd, pm, equation_error._StateEE(pm, fd)


@pytest.mark.parametrize("name, model", [("pitch_3211", sid.models.pitch_model),
                                         ("yaw_3211", sid.models.yaw_model)])
def test_delay_grid_start_is_the_general_paths(name, model, monkeypatch):
    fd, pm, ee = _state_ee_of(name, model)
    delay = [pm.names.index(k) for k in pm.delay_free]
    lin = [i for i in range(len(pm.names)) if i not in delay]
    th0 = np.zeros(len(pm.names))
    fast = equation_error._delay_grid_start(ee.on, fd, th0, lin, delay, pm)
    calls = []
    real = equation_error._grid_costs_direct
    monkeypatch.setattr(equation_error, "_grid_costs_gram", lambda *a, **k: None)
    monkeypatch.setattr(equation_error, "_grid_costs_direct",
                        lambda *a, **k: calls.append(1) or real(*a, **k))
    general = equation_error._delay_grid_start(ee.on, fd, th0, lin, delay, pm)
    assert calls and np.array_equal(fast, general) and fast[delay[0]] > 0
    # refined: the linear parameters are the sub-problem's solution at the chosen delay,
    # from the Gram path and the general one alike
    calls.clear()
    general = equation_error._delay_grid_start(ee.on, fd, th0, lin, delay, pm, refine=True)
    monkeypatch.undo()
    fast = equation_error._delay_grid_start(ee.on, fd, th0, lin, delay, pm, refine=True)
    assert calls and fast[delay[0]] == general[delay[0]] > 0
    solved, _ = equation_error._affine_solve(ee, np.where(np.isin(np.arange(th0.size), delay),
                                                          fast, th0), lin, n_pass=2)
    assert_allclose(fast, solved, rtol=1e-8)
    assert_allclose(general, solved, rtol=1e-8)


def test_weighted_normal_by_blas_equals_the_einsums():
    from sidlib import mle
    rng = np.random.default_rng(5)
    dv = rng.normal(size=(2, 150, 5)) + 1j * rng.normal(size=(2, 150, 5))
    v = (rng.normal(size=(150, 2)) + 1j * rng.normal(size=(150, 2))).T     # not contiguous
    w = np.array([3.0, 0.25])
    gw = dv * w[:, None, None]
    H_ref = np.real(np.einsum("onp,onq->pq", gw.conj(), dv))
    g_ref = np.real(np.einsum("onp,on->p", gw.conj(), v))
    H, g = mle._weighted_normal(v, dv, w)
    assert_allclose(H, H_ref, rtol=1e-13)
    assert_allclose(g, g_ref, rtol=1e-12, atol=1e-13 * np.abs(g_ref).max())
    assert_allclose(mle._power(v), np.sum(np.abs(v) ** 2, axis=-1), rtol=1e-14)
    assert_allclose(mle._power(np.ascontiguousarray(v)), np.sum(np.abs(v) ** 2, axis=-1),
                    rtol=1e-14)
    assert_allclose(mle.information_matrix(dv, 1.0 / w, complex_residuals=True), 2 * H_ref,
                    rtol=1e-13)


def test_real_residuals_keep_the_einsum_normal_equations():
    # fem's roll optimum sits at a rounding floor: time-domain fits keep the einsums' sums
    from sidlib import mle
    rng = np.random.default_rng(6)
    dv, v, w = rng.normal(size=(3, 200, 4)), rng.normal(size=(3, 200)), np.array([1.0, 2.0, 0.5])
    gw = dv * w[:, None, None]
    H, g = mle._weighted_normal(v, dv, w)
    assert np.array_equal(H, np.real(np.einsum("onp,onq->pq", gw.conj(), dv)))
    assert np.array_equal(g, np.real(np.einsum("onp,on->p", gw.conj(), v)))


def _pitch_data():
    root = __import__("pathlib").Path(__file__).resolve().parents[1]
    m = sid.read_maneuver(root / "data" / "hawk" / "pitch_3211.csv")
    model = sid.models.pitch_model(m.airspeed_mps)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        fd = common.frequency_data(*sid.estimation.prepare_maneuver(m, model), model)
    return model, fd


def test_fdee_start_without_covariance_gives_the_same_estimates():
    model, fd = _pitch_data()
    pm = common.ParamMap(model, model.free_names)
    full, _ = equation_error.equation_error_fit(pm, fd, on_singular="warn", warn=False)
    start, _ = equation_error.equation_error_fit(pm, fd, on_singular="warn", warn=False,
                                                 with_covariance=False)
    assert np.array_equal(full.theta, start.theta) and full.iterations == start.iterations
    assert start.cov is None and start.info is None and full.cov is not None
    # the closed-form branch (no free delay) likewise
    pm2 = common.ParamMap(model, [k for k in model.free_names if k != "tau_eta"])
    a, _ = equation_error.equation_error_fit(pm2, fd)
    b, _ = equation_error.equation_error_fit(pm2, fd, with_covariance=False)
    assert np.array_equal(a.theta, b.theta) and b.cov is None and a.cov is not None


@pytest.mark.parametrize("case", ["pitch", "tf"])
def test_refined_fdee_start_reaches_the_same_minimum_in_fewer_iterations(case, tf):
    if case == "pitch":
        model, fd = _pitch_data()
    else:
        model, fd = tf[0], tf[1]
    pm = common.ParamMap(model, model.free_names)
    plain, _ = equation_error.equation_error_fit(pm, fd, on_singular="warn", warn=False,
                                                 with_covariance=False)
    fast, _ = equation_error.equation_error_fit(pm, fd, on_singular="warn", warn=False,
                                                with_covariance=False, refined_start=True)
    assert plain.converged and fast.converged
    assert fast.iterations < plain.iterations
    assert_allclose(fast.theta, plain.theta, rtol=1e-4)           # fdee's own tol: 1e-6 in cost
    assert abs(fast.cost - plain.cost) <= 1e-6 * abs(plain.cost)
    # fdoe from either start: the same estimates and standard errors
    a = sid.estimation.fdoe(data=fd, model=model, time_response=False)
    b = sid.estimation.fdoe(data=fd, model=model, time_response=False, start="fdee")
    assert_allclose(a.params, b.params, rtol=1e-7)
    assert_allclose(a.std_errors, b.std_errors, rtol=1e-7)


def test_refined_start_changes_nothing_without_a_delay_grid(monkeypatch):
    model, fd = _pitch_data()
    pm = common.ParamMap(model, model.free_names)
    for kw in ({"delay_start": "zero"}, {"delay_grid_s": [0.3]}):
        plain, _ = equation_error.equation_error_fit(pm, fd, warn=False, **kw)
        fast, _ = equation_error.equation_error_fit(pm, fd, warn=False, refined_start=True, **kw)
        if "delay_start" in kw:
            assert np.array_equal(fast.theta, plain.theta)
            assert fast.cost_history == plain.cost_history
        else:   # a grid of its own is used as it is: only the linear sub-problem's start
            assert fast.cost_history[0] < plain.cost_history[0]
            assert_allclose(fast.theta, plain.theta, rtol=1e-4)
    pm2 = common.ParamMap(model, [k for k in model.free_names if k != "tau_eta"])
    a, _ = equation_error.equation_error_fit(pm2, fd)
    b, _ = equation_error.equation_error_fit(pm2, fd, refined_start=True)
    assert np.array_equal(a.theta, b.theta) and a.cost_history == b.cost_history
    # the time-domain methods' fdoe start keeps fdee's plain start (fem's roll optimum
    # follows its start's rounding)
    seen = []
    real = equation_error.equation_error_fit
    monkeypatch.setattr(output_error, "equation_error_fit",
                        lambda *a, **k: seen.append(k["refined_start"]) or real(*a, **k))
    root = pathlib.Path(__file__).resolve().parents[1]
    m = sid.read_maneuver(root / "data" / "hawk" / "roll_doublet.csv")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        sid.estimate(m, "roll", method="fdoe")
        sid.estimate(m, "roll", method="tdoe", colored=False)
    assert seen == [True, False]


def test_covariance_from_the_eigendecomposition_equals_the_inverse():
    from sidlib import mle
    rng = np.random.default_rng(8)
    G = rng.normal(size=(40, 5)) * np.array([1e3, 1.0, 1e-2, 5.0, 1e-4])
    M = G.T @ G
    cov, bad = mle.covariance(M, list("abcde"))
    assert not bad
    assert_allclose(cov, np.linalg.inv(M), rtol=1e-9)
    # a singular matrix still takes the reporting path
    M[:, 4] = M[4, :] = 0.0
    with pytest.warns(sid.exceptions.IdentifiabilityWarning):
        cov, bad = mle.covariance(M, list("abcde"), on_singular="warn")
    assert bad == ["e"] and np.isnan(cov[4]).all()
    assert_allclose(cov[:4, :4], np.linalg.inv(M[:4, :4]), rtol=1e-9)


def test_fitted_model_is_kept_for_the_same_estimates():
    model, _ = _pitch_data()
    pm = common.ParamMap(model, model.free_names)
    th = np.array([29.0, -1.8, -3.8, -2.1, 0.31])
    a = pm.fitted_model(th)
    assert pm.fitted_model(th.copy()) is a
    b = pm.fitted_model(th + 0.01)
    assert b is not a and b.nominal["m_q"] == pytest.approx(-3.79)
    assert a.nominal["m_q"] == pytest.approx(-3.8)


def test_scaled_solve_by_the_inverse_equals_the_least_squares():
    from sidlib import mle
    rng = np.random.default_rng(9)
    G = rng.normal(size=(60, 5)) * np.array([1e2, 1.0, 1e-1, 7.0, 1e-2])
    G[:, 1] += 0.9 * G[:, 3] / 7.0                      # correlated columns
    A, b = G.T @ G, rng.normal(size=5)
    fast = mle._scaled_solve(A, b, by_inverse=True)
    assert_allclose(fast, mle._scaled_solve(A, b), rtol=1e-10)
    assert_allclose(A @ fast, b, rtol=1e-9, atol=1e-12)


def test_scaled_solve_falls_back_to_the_truncating_least_squares(monkeypatch):
    from sidlib import mle
    # two parameters the data cannot separate: LAPACK's least squares truncates the
    # singular direction, the inverse would not (huge, opposite steps)
    A = np.array([[1.0, 1.0, 0.0], [1.0, 1.0 + 1e-15, 0.0], [0.0, 0.0, 2.0]])
    b = np.array([1.0, 1.0, 1.0])
    calls = []
    real = np.linalg.lstsq
    monkeypatch.setattr(mle.np.linalg, "lstsq", lambda *a, **k: calls.append(1) or real(*a, **k))
    x = mle._scaled_solve(A, b, by_inverse=True)
    assert calls
    assert_allclose(x, [0.5, 0.5, 0.5], rtol=1e-6)
    calls.clear()
    mle._scaled_solve(np.eye(3), b, by_inverse=True)
    assert not calls


@pytest.mark.parametrize("fresh_jacobians", [False, True])
def test_residuals_keep_their_structure_flags_only_for_the_same_jacobians(fresh_jacobians):
    # a declared-affine model hands out the same Jacobian arrays: the residual objects keep
    # whether D and dC enter (and fdee its jω x̃); new arrays every call: computed again
    model, fd = _pitch_data()
    pm = common.ParamMap(model, model.free_names)
    if fresh_jacobians:
        real = pm.jacobians
        pm.jacobians = lambda th: tuple(np.array(x) for x in real(th))
    ee, resp = equation_error._StateEE(pm, fd), output_error._FreqResponse(pm, fd)
    for th in ([29.0, -1.8, -3.8, -2.1, 0.31], [25.0, -1.0, -2.0, -1.0, 0.2]):
        th = np.array(th)
        for reused, new in ((ee, equation_error._StateEE(pm, fd)),
                            (resp, output_error._FreqResponse(pm, fd))):
            for a, b in zip(reused(th), new(th)):
                assert np.array_equal(a, b)
        assert (ee._has_d[0] is pm.jacobians(th)[3]) is not fresh_jacobians
        assert (resp._struct[1] is pm.jacobians(th)[3]) is not fresh_jacobians


# -- the CSV reader's fixed-decimal fast path ------------------------------------------------
def _loadtxt_columns(body):
    return np.loadtxt(io.StringIO(body), dtype=float, delimiter=",",
                      comments=None, ndmin=2).T


def _same_bits(a, b):
    return a.shape == b.shape and np.array_equal(a.view(np.int64), b.view(np.int64))


@pytest.mark.parametrize("k", [1, 3, 6, 9])
def test_fixed_decimals_are_loadtxts_doubles_bit_for_bit(k):
    rng = np.random.default_rng(k)
    x = rng.standard_normal((400, 4)) * 10.0 ** rng.integers(-3, 5, (400, 4))
    x[rng.random(x.shape) < 0.05] = 0.0
    x[0, 0] = -1e-12                              # prints as -0.000...: a negative zero
    rows = [f"{a:.{k}f},{b:{k + 8}.{k}f},{c:.{k}f}, {d:.{k}f}" for a, b, c, d in x]
    for body in ("\n".join(rows) + "\n", "\n".join(rows)):        # last newline optional
        got = sid_io._parse_fixed_decimals(body.encode(), 4)
        assert got is not None
        assert _same_bits(got, _loadtxt_columns(body))
    assert np.signbit(sid_io._parse_fixed_decimals(rows[0].encode(), 4)[0, 0])


def test_fixed_decimals_read_the_committed_campaigns_as_loadtxt_does():
    root = pathlib.Path(__file__).resolve().parents[1] / "data"
    files = sorted(root.glob("*/*.csv"))
    assert len(files) > 10
    for f in files:
        with open(f, "rb") as fh:
            header = fh.readline().decode().strip().split(",")
            body = fh.read()
        got = sid_io._parse_fixed_decimals(body, len(header))
        assert got is not None, f                  # the fast path is taken
        assert _same_bits(got, _loadtxt_columns(body.decode())), f
        clean = sid_io._parse_clean(f, header)
        assert all(_same_bits(clean[c], got[i]) for i, c in enumerate(header))


@pytest.mark.parametrize("body, why", [
    ("0.50,1.25\n0.5,1.25\n", "another count of decimals"),
    ("0.50,1.25e3\n", "an exponent"),
    ("0.50,+1.25\n", "a plus sign"),
    ("0.50,1.25\r\n0.60,1.25\r\n", "CRLF"),
    ("0.50,1.25\n\n0.60,1.25\n", "a blank line"),
    ("0.50,1 1.25\n", "a space inside a number"),
    ("0.50,1.25 \n", "a trailing space"),
    ("0.50,-.25\n", "no integer digit"),
    ("0.50,- 1.25\n", "a space after the sign"),
    ("0.50,--1.25\n", "two signs"),
    ("0.50,1-1.25\n", "a sign inside"),
    ("0.50,1.2.5\n", "two points"),
    ("0.50,1.25,3.00\n", "a ragged row"),
    ("0.50\n", "a ragged row (short)"),
    ("0.50,nan\n", "NaN"),
    ("0.50,\"1.25\"\n", "quotes"),
    ("0.50,\t1.25\n", "a tab"),
    ("0.50,1234567890123456.00\n", "more than 15 digits"),
    ("5,1\n", "no decimals"),
    ("", "no rows"),
])
def test_fixed_decimals_leave_anything_else_to_the_general_reader(body, why):
    assert sid_io._parse_fixed_decimals(body.encode(), 2) is None, why


def test_the_general_reader_still_takes_what_the_fast_path_leaves(tmp_path, monkeypatch):
    f = tmp_path / "x.csv"
    body = "0.5,1.25e3\n0.51,-2\n0.52, 7.000001\n"
    f.write_text("t,q\n" + body)
    calls = []
    orig = sid_io._parse_fixed_decimals
    monkeypatch.setattr(sid_io, "_parse_fixed_decimals", lambda *a: calls.append(orig(*a)))
    got = sid_io._parse_clean(f, ["t", "q"])
    assert calls == [None]                         # the fast path declined
    ref = _loadtxt_columns(body)
    assert _same_bits(np.vstack([got["t"], got["q"]]), ref)


def test_rate_count_skips_the_gradient_only_below_the_limit(monkeypatch):
    rng = np.random.default_rng(5)
    t = np.cumsum(rng.uniform(0.005, 0.015, 800))              # not uniform
    calls = []
    orig = np.gradient
    monkeypatch.setattr(common.np, "gradient", lambda *a: calls.append(1) or orig(*a))
    skipped = counted = 0
    for amp in rng.uniform(0.01, 2.0, 40):
        y = amp * np.sin(2 * np.pi * 1.5 * t) + 0.1 * amp * rng.standard_normal(t.size) * 0.01
        ref = int(np.sum(np.abs(np.rad2deg(orig(y, t))) > 300.0))
        calls.clear()
        assert common._samples_beyond_rate(y, t, 300.0) == ref
        if not calls:
            assert ref == 0                                     # skipped only with nothing to count
        skipped += not calls
        counted += ref > 0
    assert skipped and counted
    # beyond the limit the gradient is taken and counts
    y = np.deg2rad(400.0) * t
    calls.clear()
    assert common._samples_beyond_rate(y, t, 300.0) == t.size and calls == [1]
    # just below the limit: the bound may not clear it, the count is still 0
    y = np.deg2rad(300.0 * (1 - 1e-12)) * t
    assert common._samples_beyond_rate(y, t, 300.0) == 0


# -- the exact Jacobians of sidlib's declared-affine models, across instances --------------
def test_rig_model_jacobians_are_shared_across_instances_with_the_same_numbers(monkeypatch):
    a = sid.models.pitch_model(29.0).jacobians()
    b = sid.models.pitch_model(29.0).jacobians()
    assert all(x is y for x, y in zip(a, b))                  # computed once
    monkeypatch.setattr(linear, "_SHARED_JACOBIANS", BoundedCache(64))
    fresh = sid.models.pitch_model(29.0).jacobians()
    assert all(x is not y and np.array_equal(x, y) for x, y in zip(a, fresh))
    # another airspeed, other values or another free set: its own entry
    other = [sid.models.pitch_model(31.0).jacobians(),
             sid.models.pitch_model(29.0).with_values(m_q=-2.5).jacobians(),
             sid.models.pitch_model(29.0).with_free(["m_w", "m_q"], only=True).jacobians()]
    for jac in other:
        assert all(x is not y for x, y in zip(jac, fresh))
    assert len(linear._SHARED_JACOBIANS) == 4


def test_jacobians_of_a_users_build_are_not_shared():
    def build(p):
        return [[p["a"]]], [[p["b"]]], [[1.0]], [[0.0]]

    def make():
        return LinearModel("user", ["x"], ["u"], ["y"],
                           [Parameter("a", -1.0), Parameter("b", 2.0)], build, affine=True)
    a, b = make().jacobians(), make().jacobians()
    assert all(x is not y and np.array_equal(x, y) for x, y in zip(a, b))


def test_independent_frequencies_come_with_the_kernel_once_per_grid():
    t = np.arange(1200) * 0.01
    rng = np.random.default_rng(2)
    model = sid.models.pitch_model(29.0)
    u = rng.standard_normal((1, t.size))
    fd = common.frequency_data(t, u, rng.standard_normal((2, t.size)), model)
    K, L = fd.kernel
    assert fd.n_independent == float(np.real(np.trace(K)) ** 2 / np.sum(np.abs(K) ** 2))
    assert not K.flags.writeable and not L.flags.writeable
    # another record on the same grid: the same kernel and count, not computed again
    other = common.frequency_data(t, u, rng.standard_normal((2, t.size)), model)
    assert other.kernel[0] is K and other.n_independent == fd.n_independent
    # another record length: its own
    short = common.frequency_data(t[:1000], u[:, :1000], rng.standard_normal((2, 1000)), model)
    assert short.kernel[0] is not K and short.n_independent != fd.n_independent


def test_bounded_cache_builds_once_keeps_the_last_entries_and_shares_read_only_arrays():
    cache = BoundedCache(2)
    builds = []

    def build(v):
        def f():
            builds.append(v)
            return np.full(3, v), v
        return f
    a = cache.get("a", build(1.0))
    assert cache.get("a", build(9.0)) is a and builds == [1.0]      # built once
    assert not a[0].flags.writeable                                 # shared: read-only
    cache.get("b", build(2.0))
    cache.get("c", build(3.0))                                      # the oldest goes
    assert "a" not in cache and "b" in cache and "c" in cache and len(cache) == 2
    assert cache.get("a", build(4.0))[1] == 4.0 and "b" not in cache
    cache.clear()
    assert len(cache) == 0


_MODAL_SYSTEMS = {
    "pair": ([[-1.9, 1.0], [-48.0, -1.9]], [[0.0], [2.0]]),
    "real": ([[-1.0, 0.5], [0.0, -3.0]], [[1.0], [0.5]]),
    "mixed": ([[-0.5, 2.0, 0.0], [-2.0, -0.5, 1.0], [0.0, 0.0, -4.0]],
              [[0.0, 1.0], [1.0, 0.0], [0.3, 2.0]]),
}


@pytest.mark.parametrize("kind", sorted(_MODAL_SYSTEMS))
@pytest.mark.parametrize("method", ["foh", "zoh"])
def test_modal_outputs_equal_the_propagated_states(kind, method):
    A, B = (np.array(x, float) for x in _MODAL_SYSTEMS[kind])
    n, m = B.shape
    rng = np.random.default_rng(3)
    C, D = rng.normal(size=(2, n)), rng.normal(size=(2, m))
    t = np.arange(700) * 0.01
    U = np.cumsum(rng.normal(size=(m, t.size)), axis=1) * 0.01
    general = C @ discrete.simulate_states(A, B, t, U, method=method) + D @ U
    fast = discrete.modal_outputs(A, B, C, D, t, U, method)
    assert fast is not None
    assert_allclose(fast, general, rtol=0, atol=1e-12 * np.abs(general).max())


def test_modal_response_of_a_model_equals_simulate(tf):
    model, _, (t, u, _) = tf
    th = dict(TRUTH)
    assert_allclose(model._modal_response(t, u, th), model.simulate(t, u, th),
                    rtol=0, atol=1e-12 * np.abs(model.simulate(t, u, th)).max())
    m = sid.models.pitch_model(30.0)
    U = np.deg2rad(sid.inputs.multistep("3-2-1-1", t, pulse_width_s=0.3, amplitude=1.0))[None]
    assert_allclose(m._modal_response(t, U), m.simulate(t, U), rtol=0,
                    atol=1e-12 * np.abs(m.simulate(t, U)).max())


def test_modal_outputs_fall_back_for_defective_matrices_and_uneven_grids(monkeypatch):
    one = np.ones((1, 1))
    # a double integrator (defective) and a nearly defective pair: no modal form
    t5 = np.arange(5) * 0.01
    assert discrete.modal_outputs(np.array([[0.0, 1.0], [0.0, 0.0]]), np.array([[0.0], [1.0]]),
                                  np.eye(2)[:1], one, t5, np.ones((1, 5))) is None
    assert discrete.modal_outputs(np.array([[-1.0, 1.0], [0.0, -1.0 - 1e-9]]),
                                  np.array([[0.0], [1.0]]), np.eye(2)[:1], one, t5,
                                  np.ones((1, 5))) is None
    # an uneven grid: no modal form either
    assert discrete.modal_outputs(-one, one, one, one, t5 ** 2, np.ones((1, 5))) is None
    # the model's response then (and on an uneven grid) is simulate's, bit for bit
    model = LinearModel("dint", ["x", "v"], ["u"], ["x"], [Parameter("k", 1.0)],
                        lambda p: (np.array([[0.0, 1.0], [0.0, 0.0]]),
                                   np.array([[0.0], [p["k"]]]), np.eye(2)[:1], np.zeros((1, 1))))
    seen = []
    real = discrete.modal_outputs
    monkeypatch.setattr(linear, "modal_outputs", lambda *a: seen.append(1) or real(*a))
    t = np.arange(300) * 0.01
    u = np.sin(t)[None]
    assert np.array_equal(model._modal_response(t, u), model.simulate(t, u)) and seen
    seen.clear()
    tu = np.concatenate([t[:150], t[150:] + 0.003])
    pm = sid.models.pitch_model(30.0)
    assert np.array_equal(pm._modal_response(tu, u), pm.simulate(tu, u)) and seen


# -- issue 12, round 6: the held servo's constants kept, the blocks' scores in parameter space
def test_held_constants_are_built_once_per_servo_with_the_fresh_numbers(monkeypatch):
    monkeypatch.setattr(actuator, "_HELD", BoundedCache(8))
    t = np.arange(0, 12, 0.01)
    cmd = np.deg2rad(sid.inputs.multistep("3-2-1-1", t, pulse_width_s=0.3, amplitude=1.5,
                                          start_s=1.0)) + 0.01
    servo = dataclasses.replace(PAPER_SERVO, rate_limit_dps=300.0, position_limit_deg=25.0)
    y1, _ = actuator._held_response(servo, t, cmd, 10)
    kept = actuator._held_constants(servo, 1e-3, 10, 1)
    assert len(actuator._HELD) == 1
    y2, _ = actuator._held_response(dataclasses.replace(PAPER_SERVO, rate_limit_dps=300.0, position_limit_deg=25.0), t, cmd, 10)
    assert len(actuator._HELD) == 1 and actuator._held_constants(servo, 1e-3, 10, 1) is kept
    assert_allclose(y2, y1, rtol=0, atol=0)                  # the same numbers, call after call
    monkeypatch.setattr(actuator, "_HELD", BoundedCache(8))  # built afresh: the same bits
    assert_allclose(actuator._held_response(servo, t, cmd, 10)[0], y1, rtol=0, atol=0)
    other = Servo(15.0, 0.4, gain=0.8, rate_limit_dps=200.0)
    actuator._held_response(other, t, cmd, 10)
    assert len(actuator._HELD) == 2                           # another servo, another entry
    P, G0, G1, powers, sums, rho, (xs, a, step) = actuator._held_constants(other, 1e-3, 10, 1)
    assert_allclose(powers[10], np.linalg.matrix_power(P, 10), rtol=1e-14)
    assert_allclose(xs, np.linalg.solve(np.eye(2) - P, G0 + G1), rtol=1e-14)


def test_limit_bound_declines_without_a_steady_state():
    # x* = (I - Φ)⁻¹ g undefined: the bound cannot clear anything, the full check decides
    X, c = np.zeros((5, 2)), np.zeros(5)
    assert not actuator._limits_clear((None, np.zeros((2, 2)), np.zeros(2)), np.zeros(2), X, c,
                                      np.diff(c), 0.0, 1.0, 1.0, 1e-3)


def _block_problem(seed=0, n_out=2, F=40, n_p=3):
    rng = np.random.default_rng(seed)
    dv = rng.normal(size=(n_out, F, n_p)) + 1j * rng.normal(size=(n_out, F, n_p))
    v = rng.normal(size=(n_out, F)) + 1j * rng.normal(size=(n_out, F))
    s = np.array([0.7, 1.9])[:n_out]
    a = (dv / np.sqrt(s)[:, None, None]).reshape(-1, n_p)
    return v, dv, s, np.linalg.inv(2.0 * (a.conj().T @ a).real)


def _block_reference(v, dv, s, M_inv, block):
    """CR3 block by block, as its definition reads: (I − H_bb)⁻¹ on each block's rows."""
    A_inv = 2.0 * M_inv
    n_out, F, n_p = dv.shape
    score = []
    for idx in np.array_split(np.arange(F), int(np.ceil(F / block))):
        g = np.concatenate([dv[:, idx].reshape(-1, n_p).real, dv[:, idx].reshape(-1, n_p).imag])
        x = np.concatenate([v[:, idx].ravel().real, v[:, idx].ravel().imag])
        w = np.tile(np.repeat(1.0 / s, idx.size), 2)
        u = np.linalg.solve(np.eye(x.size) - g @ A_inv @ (g * w[:, None]).T, x)
        score.append((g * w[:, None]).T @ u)
    score = np.array(score)
    return A_inv @ (score.T @ score) @ A_inv


@pytest.mark.parametrize("F, block", [(40, 9), (142, 9), (37, 5)])
def test_block_scores_in_parameter_space_equal_the_blocks_own_solves(F, block, monkeypatch):
    v, dv, s, M_inv = _block_problem(F=F)
    calls = []
    orig = sid.mle._block_scores
    monkeypatch.setattr(sid.mle, "_block_scores", lambda *a: calls.append(1) or orig(*a))
    cov = sid.mle.block_residual_covariance(v, dv, s, M_inv, block=block)
    assert calls                                             # the fast path ran
    ref = _block_reference(v, dv, s, M_inv, block)
    assert_allclose(cov, ref, rtol=1e-11, atol=1e-13 * np.abs(ref).max())


def test_block_scores_fall_back_where_a_block_alone_fixes_the_parameters(monkeypatch):
    # one block holds all the information: I − G_b A⁻¹ = 0, the identity cannot be used
    v, dv, s, M_inv = _block_problem(F=9)
    n_p = dv.shape[-1]
    g = np.concatenate([dv.reshape(-1, n_p).real, dv.reshape(-1, n_p).imag])
    gwT = (g * np.tile(np.repeat(1.0 / s, 9), 2)[:, None]).T
    x = np.concatenate([v.ravel().real, v.ravel().imag])
    assert sid.mle._block_scores(g[None], gwT[None], x[None], 2.0 * M_inv) is None
    # the general path where the fast path declines: the same numbers as the fast path
    v, dv, s, M_inv = _block_problem(F=40)
    fast = sid.mle.block_residual_covariance(v, dv, s, M_inv, block=9)
    monkeypatch.setattr(sid.mle, "_BLOCK_MIN_RCOND", 2.0)    # every block declined
    calls = []
    orig = sid.mle._block_scores
    monkeypatch.setattr(sid.mle, "_block_scores", lambda *a: calls.append(orig(*a)) or calls[-1])
    general = sid.mle.block_residual_covariance(v, dv, s, M_inv, block=9)
    assert calls and all(c is None for c in calls)
    assert_allclose(general, fast, rtol=1e-11, atol=1e-13 * np.abs(fast).max())


def _captured_grid_parts(ee, fd, pm, monkeypatch, direct):
    """The (P, Q) that _delay_grid_start hands to the grid search, with or without ``direct``."""
    got = []
    real = equation_error._grid_costs
    with monkeypatch.context() as mp:
        mp.setattr(equation_error, "_grid_costs", lambda P, Q, E: got.append((P, Q)) or real(P, Q, E))
        delay = [pm.names.index(k) for k in pm.delay_free]
        lin = [i for i in range(len(pm.names)) if i not in delay]
        th = equation_error._delay_grid_start(ee.on, fd, np.zeros(len(pm.names)), lin, delay, pm,
                                              refine=True, direct=direct)
    return got, th


@pytest.mark.parametrize("name, model", [("pitch_3211", sid.models.pitch_model),
                                         ("yaw_3211", sid.models.yaw_model),
                                         ("roll_doublet", lambda v: sid.models.roll_model())])
def test_grid_parts_without_the_evaluations_are_their_bits(name, model, monkeypatch):
    fd, pm, ee = _state_ee_of(name, model)
    general, th_general = _captured_grid_parts(ee, fd, pm, monkeypatch, None)
    fast, th_fast = _captured_grid_parts(ee, fd, pm, monkeypatch, ee.grid_parts)
    assert general and len(fast) == len(general)
    for (P, Q), (Pg, Qg) in zip(fast, general):
        assert np.array_equal(P, Pg) and np.array_equal(Q, Qg)
    assert np.array_equal(th_fast, th_general)
    # and fdoe's start takes them
    calls = []
    real = equation_error._StateEE.grid_parts
    monkeypatch.setattr(equation_error._StateEE, "grid_parts",
                        lambda self, *a: calls.append(1) or real(self, *a))
    equation_error.equation_error_fit(pm, fd, on_singular="warn", warn=False,
                                      with_covariance=False, refined_start=True)
    assert calls


def test_grid_parts_decline_when_the_inputs_enter_the_outputs(monkeypatch):
    # y = x + d u: the states from the outputs depend on the inputs, the evaluations decide
    def build(p):
        return (np.array([[p["a"]]]), np.array([[p["b"]]]), np.eye(1), np.array([[p["d"]]]))

    model = LinearModel("direct", ["x"], ["u"], ["y"],
                        [Parameter("a", -2.0), Parameter("b", 3.0), Parameter("d", 0.5),
                         Parameter("tau", 0.1, bounds=(0.0, 1.0))], build,
                        delays={"u": "tau"}, affine=True)
    t = np.arange(1200) * 0.01
    u = np.deg2rad(sid.inputs.multistep("3-2-1-1", t, pulse_width_s=0.3, amplitude=1.0,
                                        start_s=1.0))
    y = model.simulate(t, u[None]) + np.random.default_rng(4).normal(0, 1e-4, t.size)
    fd = common.frequency_data(t, u[None], y, model)
    pm = common.ParamMap(model, model.free_names)
    ee = equation_error._StateEE(pm, fd)
    assert ee.grid_parts(np.array([-2.0, 3.0, 0.5, 0.0]), [0, 1, 2]) is None
    general, th_general = _captured_grid_parts(ee, fd, pm, monkeypatch, None)
    fast, th_fast = _captured_grid_parts(ee, fd, pm, monkeypatch, ee.grid_parts)
    assert np.array_equal(th_fast, th_general) and th_fast[3] > 0


def test_delay_grid_phases_are_kept_per_grid_and_band(monkeypatch):
    monkeypatch.setattr(equation_error, "_PHASES", BoundedCache(8))
    jw = 1j * 2 * np.pi * np.arange(9, 151) * 0.02
    grid = np.arange(0, 1 + 1e-12, 0.25 / 3.0 / 4)
    E = equation_error._phases(grid, jw)
    assert equation_error._phases(grid.copy(), jw.copy()) is E and not E.flags.writeable
    assert np.array_equal(E, equation_error._build_phases(grid, jw))    # the same bits
    assert_allclose(E, np.exp(-np.outer(grid, jw)), rtol=0, atol=1e-12)
    uneven = np.array([0.0, 0.1, 0.35, 0.4])                  # not uniform: the exponentials
    assert np.array_equal(equation_error._phases(uneven, jw), np.exp(-np.outer(uneven, jw)))
    assert equation_error._phases(grid, jw[:-1]) is not E and len(equation_error._PHASES) == 3


def test_values_of_a_vector_equal_those_of_a_list_and_a_mapping():
    # LinearModel.values takes an ndarray without the Mapping check (issue 12, round 7)
    m = sid.models.pitch_model(30.0)
    th = np.array([29.0, -1.8, -3.8, -2.1, 0.31])
    by_name = dict(zip(m.free_names, th.tolist()))
    assert m.values(th) == m.values(list(th)) == m.values(by_name)
    with pytest.raises(sid.exceptions.ModelError, match="parameter vector has 2 values"):
        m.values(np.zeros(2))


# --- multisine as an inverse real FFT (issue 12: the book's chapter 01) -------------------

def _direct_multisine(ms):
    tau = ms.t_s - ms.t_s[0]
    return np.sum(ms.amplitudes[:, None] * np.sin(2 * np.pi * ms.frequencies_hz[:, None] * tau
                                                  + ms.phases_rad[:, None]), axis=0)


@pytest.mark.parametrize("phases, n_components", [("schroeder", None), ("random", None),
                                                  ("schroeder", 7), ("random", 40)])
def test_multisine_by_irfft_is_the_direct_sum_of_sines(phases, n_components):
    for t in (np.arange(0.0, 60.0, 0.01), np.arange(0.0, 7.77, 0.02), np.arange(3.0, 23.0, 0.05)):
        ms = sid.inputs.multisine(t, band_hz=(0.1, 3.0), phases=phases, seed=3,
                                  n_components=n_components, amplitude=2.5)
        direct = _direct_multisine(ms)
        assert_allclose(ms.u, direct, rtol=0, atol=1e-12 * 2.5)
        assert ms.rpf == pytest.approx(sid.inputs.relative_peak_factor(direct), rel=1e-10)


def test_multisine_off_the_uniform_grid_takes_the_direct_sum(monkeypatch):
    t = np.arange(0.0, 20.0, 0.01)
    t_jit = t + np.random.default_rng(0).uniform(-1e-4, 1e-4, t.size) * (np.arange(t.size) % 2)
    t_jit[0], t_jit[-1] = t[0], t[-1]

    def no_fft(*args, **kwargs):
        raise AssertionError("the FFT path was taken")

    monkeypatch.setattr(np.fft, "irfft", no_fft)
    ms = sid.inputs.multisine(t_jit, band_hz=(0.2, 2.0))      # jittered: the direct sum
    assert_allclose(ms.u, _direct_multisine(ms), rtol=0, atol=1e-14)
    with pytest.raises(AssertionError, match="FFT path"):
        sid.inputs.multisine(t, band_hz=(0.2, 2.0))           # uniform: the FFT
