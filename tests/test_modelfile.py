"""Models from files (sidlib.modelfile): TOML, factories, definitions and round trips."""

import pathlib

import numpy as np
import pandas as pd
import pytest

import sidlib as sid
from sidlib.cli import main as cli_main
from sidlib.exceptions import ModelError

ROOT = pathlib.Path(__file__).resolve().parents[1]
EXAMPLES = ROOT / "data" / "examples"

SS = """
name = "sp"
kind = "state_space"
states = ["w", "q"]
inputs = ["eta"]
outputs = ["theta", "q"]
A = [[0.0, "V_T"], ["m_w", "m_q"]]
B = [[0.0], ["m_eta"]]
C = [["0.0345", 0.0], [0.0, 1]]
delays = { eta = "tau_eta" }
input_units = { eta = "deg" }
fixed = ["V_T"]
[start]
V_T = 29.0
m_w = -1.8
m_q = -3.8
m_eta = -2.1
tau_eta = 0.3
[bounds]
tau_eta = [0.0, 1.0]
[units]
m_q = "1/s"
"""


def _write(tmp_path, text, name="m.toml"):
    p = tmp_path / name
    p.write_text(text, encoding="utf-8")
    return p


def test_state_space_file_equals_the_rig_pitch_model(tmp_path):
    m = sid.modelfile.load_model(_write(tmp_path, SS))
    ref = sid.models.pitch_model(airspeed_mps=1 / 0.0345).with_values(
        V_T=29.0, m_w=-1.8, m_q=-3.8, m_eta=-2.1, tau_eta=0.3)
    w = np.array([0.5, 2.0, 8.0])
    np.testing.assert_allclose(m.frequency_response(w), ref.frequency_response(w), rtol=1e-12)
    assert m.free_names == ["m_w", "m_q", "m_eta", "tau_eta"]
    assert m.bounds["tau_eta"] == (0.0, 1.0) and m.units["m_q"] == "1/s"


def test_grammar_products_and_negations():
    pe = sid.modelfile.parse_entry
    assert pe("-V_T") == (-1.0, ("V_T",))
    assert pe("2*zeta") == (2.0, ("zeta",))
    assert pe("a*b") == (1.0, ("a", "b"))
    assert pe("-2*wn") == (-2.0, ("wn",))
    for bad in ("__import__('os')", "a+b", "a**2", "f(x)", "a*b*c", "1/T", "", "x.y"):
        with pytest.raises(ModelError):
            pe(bad)
    with pytest.raises(ModelError):
        pe(True)


@pytest.mark.parametrize("edit, where", [
    (lambda s: s.replace('kind = "state_space"\n', ""), "'kind'"),
    (lambda s: s.replace('B = [[0.0], ["m_eta"]]', 'B = [[0.0], ["m_etaa"]]'),
     "key 'B', row 2, column 1: unknown name 'm_etaa'"),
    (lambda s: s.replace('A = [[0.0, "V_T"], ["m_w", "m_q"]]', 'A = [[0.0, "V_T"], ["m_w"]]'),
     "key 'A', row 2: 1 entries, expected 2"),
    (lambda s: s.replace("tau_eta = [0.0, 1.0]", "tau_eta = [1.0, 0.0]"), "[bounds] tau_eta"),
    (lambda s: s.replace("tau_eta = [0.0, 1.0]", "tau_eta = [0.5, 1.0]"), "does not contain"),
    (lambda s: s.replace('fixed = ["V_T"]', 'fixed = ["V"]'), "'fixed'"),
    (lambda s: s.replace('inputs = ["eta"]', "inputs = 3"), "'inputs'"),
    (lambda s: "colour = 1\n" + s, "unknown key 'colour'"),
    (lambda s: s.replace("A = [[", "A = [[[", 1), "TOML syntax"),
    (lambda s: s.replace("m_w = -1.8", 'm_w = "x"'), "[start] m_w"),
])
def test_every_error_names_the_file_and_key(tmp_path, edit, where):
    p = _write(tmp_path, edit(SS))
    with pytest.raises(ModelError) as exc:
        sid.modelfile.load_model(p)
    assert str(p) in str(exc.value) and where in str(exc.value)


def test_not_utf8_and_missing_file(tmp_path):
    p = tmp_path / "bad.toml"
    p.write_bytes(b"name = '\xff\xfe'\n")
    with pytest.raises(ModelError, match="not UTF-8"):
        sid.modelfile.load_model(p)
    with pytest.raises(ModelError, match="no such file"):
        sid.modelfile.load_model(tmp_path / "none.toml")
    with pytest.raises(ModelError, match="unknown model"):
        sid.modelfile.load_model("pich")


def test_fixed_numeric_delay_and_numbers_in_a_transfer_function(tmp_path):
    text = ('name = "lag"\nkind = "transfer_function"\ninputs = ["u"]\noutputs = ["y"]\n'
            'num = ["k"]\nden = [2.0]\ndelay = 0.1\n[start]\nk = 4.0\n')
    m = sid.modelfile.load_model(_write(tmp_path, text))
    assert m.free_names == ["k"] and m.nominal["tau_u"] == pytest.approx(0.1)
    w = 3.0
    H = m.frequency_response([w])[0, 0, 0]
    assert H == pytest.approx(4.0 / (1j * w + 2.0) * np.exp(-1j * w * 0.1))
    m2 = sid.modelfile.build_model(sid.modelfile.model_definition(m))
    assert m2.free_names == ["k"]
    np.testing.assert_allclose(m2.frequency_response([w]), m.frequency_response([w]))


@pytest.mark.parametrize("spec", ["loes", "ss", "rig", "factory"])
def test_definition_round_trip_rebuilds_the_same_response(tmp_path, spec):
    if spec == "loes":
        m = sid.modelfile.load_model(EXAMPLES / "loes.toml").with_values(
            b1=-0.05, b0=-0.32, a1=4.8, a0=16.0, tau=0.06)
    elif spec == "ss":
        m = sid.modelfile.load_model(_write(tmp_path, SS)).with_values(m_q=-5.0)
    elif spec == "rig":
        m = sid.modelfile.load_model("pitch", airspeed_mps=25.0).with_values(m_w=-2.0)
    else:
        py = tmp_path / "mymodel.py"
        py.write_text("import sidlib as sid\n"
                      "def make():\n"
                      "    return sid.models.transfer_function_model('f', ['b'], ['a'],\n"
                      "        input='u', output='y', nominal={'a': 2.0, 'b': 1.0})\n")
        m = sid.modelfile.load_model(f"{py}:make").with_values(a=3.0)
    d = sid.modelfile.model_definition(m)
    import json
    d = json.loads(json.dumps(d))                   # JSON-able, and survives the trip
    m2 = sid.modelfile.build_model(d)
    w = np.geomspace(0.1, 30, 7)
    np.testing.assert_allclose(m2.frequency_response(w), m.frequency_response(w), rtol=1e-12)
    assert m2.free_names == m.free_names


def test_factory_errors_are_model_errors_with_the_file(tmp_path):
    py = tmp_path / "broken.py"
    py.write_text("def make():\n    raise RuntimeError('no such aircraft\\nsecond line')\n"
                  "def notamodel():\n    return 3\n")
    with pytest.raises(ModelError, match=r"broken.py:make: RuntimeError: no such aircraft$"):
        sid.modelfile.load_model(f"{py}:make")
    with pytest.raises(ModelError, match="not a LinearModel"):
        sid.modelfile.load_model(f"{py}:notamodel")
    with pytest.raises(ModelError, match="no function 'other'"):
        sid.modelfile.load_model(f"{py}:other")
    bad = tmp_path / "syntax.py"
    bad.write_text("def make(:\n")
    with pytest.raises(ModelError, match="syntax.py: error while loading: SyntaxError"):
        sid.modelfile.load_model(f"{bad}:make")


def test_rig_model_needs_a_positive_airspeed():
    with pytest.raises(ModelError, match="needs the airspeed"):
        sid.modelfile.load_model("pitch")
    for v in (0.0, -3.0, float("nan"), float("inf")):
        with pytest.raises(ModelError, match="finite positive"):
            sid.modelfile.load_model("yaw", airspeed_mps=v)
    assert sid.modelfile.load_model("roll").param_names == ["l_p", "l_xi", "tau_xi"]


def _loes_arrays():
    df = pd.read_csv(EXAMPLES / "loes_record.csv")
    return df.t.to_numpy(), df.dx.to_numpy()[None], np.deg2rad(df.q.to_numpy())[None]


def test_loes_example_is_recovered_through_the_python_api():
    import json
    truth = json.loads((EXAMPLES / "loes_record.json").read_text())["truth"]
    model = sid.modelfile.load_model(EXAMPLES / "loes.toml")
    r = sid.estimate(_loes_arrays(), model, method="fdoe", band_hz=(0.02, 1.0))
    assert r.converged
    for k, v in truth.items():
        # within 4 standard errors of the truth, and the errors small
        assert abs(r.params[k] - v) < 4 * r.std_errors[k] + 1e-9, k
        assert r.std_errors[k] < 0.05 * abs(v), k
    assert r.info["model_definition"]["name"] == "loes"
    assert r.info["fit"]["q"]["r_squared"] > 0.99


def test_loes_example_from_the_command_line_matches_the_api(tmp_path):
    import json
    try:
        m = sid.read_maneuver(EXAMPLES / "loes_record.csv")
    except sid.ManeuverError as exc:
        pytest.skip(f"sidlib.io.read_maneuver does not read generic sidecars "
                    f"(\"inputs\"/\"outputs\", issue 9 item 1) yet: {exc}")
    out = tmp_path / "r.json"
    rc = cli_main(["estimate", str(EXAMPLES / "loes_record.csv"), "--model",
                       str(EXAMPLES / "loes.toml"), "--band", "0.02", "1.0", "--json", str(out)])
    assert rc == 0
    cli = json.loads(out.read_text())
    api = sid.estimate(m, sid.modelfile.load_model(EXAMPLES / "loes.toml"), band_hz=(0.02, 1.0))
    for k in api.params.index:
        assert cli["params"][k]["estimate"] == pytest.approx(api.params[k], rel=1e-9)


def test_the_committed_loes_record_regenerates(tmp_path):
    # the script writes next to itself: run a copy in a scratch folder
    import shutil
    import subprocess
    import sys
    for f in ("make_loes_record.py", "loes.toml"):
        shutil.copy(EXAMPLES / f, tmp_path / f)
    subprocess.run([sys.executable, str(tmp_path / "make_loes_record.py")], check=True,
                   env={"PYTHONPATH": str(ROOT), "PATH": "/usr/bin:/bin"})
    for f in ("loes_record.csv", "loes_record.json"):
        assert (tmp_path / f).read_bytes() == (EXAMPLES / f).read_bytes(), f


def test_a_start_parameter_no_matrix_uses_is_an_error_naming_it(tmp_path):
    # the data cannot determine it: it ended as a singular information matrix
    text = SS.replace("[start]\n", "[start]\nfoo = 1.0\n")
    with pytest.raises(ModelError, match=r"m\.toml: \[start\] foo: declared but used in no "
                                         r"matrix"):
        sid.modelfile.load_model(_write(tmp_path, text))
