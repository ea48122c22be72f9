"""Maneuver files: the brief's interchange contract and every rejection it lists."""

import hashlib
import json
import re
import warnings

import numpy as np
import pandas as pd
import pytest
from numpy.testing import assert_allclose

import sidlib as sid
from sidlib.exceptions import ManeuverError, SaturationWarning
from sidlib.io import check_band, read_maneuver, to_si, from_si, write_maneuver


def _write_pair(tmp_path, csv_text, meta=None, stem="m"):
    meta = meta if meta is not None else {
        "axis": "pitch", "airspeed_mps": 30.0, "sample_rate_hz": 100.0,
        "units": {"t": "s", "eta_cmd": "deg", "q": "deg/s", "theta": "deg"}}
    (tmp_path / f"{stem}.csv").write_text(csv_text)
    (tmp_path / f"{stem}.json").write_text(json.dumps(meta))
    return tmp_path / f"{stem}.csv"


def _good_csv(n=5, dt=0.01):
    rows = ["t,eta_cmd,q,theta"]
    rows += [f"{i * dt:.2f},1.0,{i * 0.5},{i * 0.1}" for i in range(n)]
    return "\n".join(rows) + "\n"


def _digest(p):
    return hashlib.sha256(p.read_bytes()).hexdigest()


class TestRead:
    def test_units_are_converted_to_si_at_the_edge(self, tmp_path):
        m = read_maneuver(_write_pair(tmp_path, _good_csv()))
        assert_allclose(m["eta_cmd"], np.deg2rad(1.0), rtol=1e-15)
        assert_allclose(m["q"][2], np.deg2rad(1.0), rtol=1e-15)
        assert m.units["q"] == "deg/s"          # the file's units are remembered
        assert m.t[0] == 0.0 and m.dt == pytest.approx(0.01)
        assert m.duration_s == pytest.approx(0.05)

    def test_radian_units_pass_unchanged(self, tmp_path):
        meta = {"axis": "pitch", "airspeed_mps": 30, "sample_rate_hz": 100,
                "units": {"t": "s", "eta_cmd": "rad", "q": "rad/s", "theta": "rad"}}
        m = read_maneuver(_write_pair(tmp_path, _good_csv(), meta))
        assert_allclose(m["q"][2], 1.0)

    def test_reader_never_modifies_its_input(self, tmp_path):
        p = _write_pair(tmp_path, _good_csv())
        before = (_digest(p), _digest(p.with_suffix(".json")))
        read_maneuver(p)
        assert (_digest(p), _digest(p.with_suffix(".json"))) == before

    def test_round_trip_is_lossless(self, tmp_path):
        rng = np.random.default_rng(0)
        t = np.arange(0, 3, 0.01)
        cols = {c: 0.3 * rng.normal(size=t.size) for c in ("eta_cmd", "p", "q", "r", "phi", "theta", "psi")}
        m = sid.Maneuver.from_arrays(t, cols, axis="pitch", airspeed_mps=30.0,
                                     truth={"m_w": -1.7897}, input={"shape": "3-2-1-1"})
        write_maneuver(m, tmp_path / "rt.csv")
        m2 = read_maneuver(tmp_path / "rt.csv")
        assert list(m2.data.columns) == list(m.data.columns)
        assert_allclose(m2.data.to_numpy(), m.data.to_numpy(), rtol=1e-15, atol=0)
        assert_allclose(m2.t, m.t, rtol=0, atol=1e-15)
        assert m2.truth == {"m_w": -1.7897} and m2.meta["input"]["shape"] == "3-2-1-1"

    def test_writer_refuses_to_overwrite(self, tmp_path):
        p = _write_pair(tmp_path, _good_csv())
        m = read_maneuver(p)
        with pytest.raises(FileExistsError):
            write_maneuver(m, p, overwrite=True)       # its own input, even when asked
        write_maneuver(m, tmp_path / "copy.csv")
        with pytest.raises(FileExistsError):
            write_maneuver(m, tmp_path / "copy.csv")


#: Meta change meaning "write JSON null" (None removes the key).
NULL = object()
#: Meta changes that turn the default pitch sidecar into a generic record.
GENERIC = {"axis": None, "airspeed_mps": None, "inputs": ["eta_cmd"], "outputs": ["q", "theta"],
           "units": {"t": "s", "eta_cmd": "cm", "q": "deg/s", "theta": "deg"}}

BAD_CASES = {
    # name: (csv text, meta changes, expected column, expected row, words in the message)
    "missing column": ("t,eta_cmd,q\n0,1,2\n0.01,1,2\n", {}, "theta", None, "missing required column"),
    "non-numeric": ("t,eta_cmd,q,theta\n0,1,2,3\n0.01,1,abc,3\n", {}, "q", 2, "not a number"),
    "empty cell": ("t,eta_cmd,q,theta\n0,1,2,3\n0.01,1,,3\n", {}, "q", 2, "empty cell"),
    "nan": ("t,eta_cmd,q,theta\n0,1,2,3\n0.01,1,2,nan\n", {}, "theta", 2, "NaN"),
    "inf": ("t,eta_cmd,q,theta\n0,1,2,3\n0.01,inf,2,3\n", {}, "eta_cmd", 2, "Inf"),
    "non-monotonic time": ("t,eta_cmd,q,theta\n0,1,2,3\n0.01,1,2,3\n0.005,1,2,3\n", {}, "t", 3,
                           "not increasing"),
    "non-uniform time": ("t,eta_cmd,q,theta\n0,1,2,3\n0.01,1,2,3\n0.03,1,2,3\n", {}, "t", 3,
                         "non-uniform"),
    "unknown unit": (None, {"units": {"t": "s", "eta_cmd": "deg", "q": "furlong/s", "theta": "deg"}},
                     "q", None, "unknown unit"),
    "wrong kind of unit": (None, {"units": {"t": "s", "eta_cmd": "deg", "q": "deg", "theta": "deg"}},
                           "q", None, "not a unit of rate"),
    "undeclared unit": (None, {"units": {"t": "s", "eta_cmd": "deg", "theta": "deg"}}, "q", None,
                        "no unit declared"),
    "missing meta key": (None, {"sample_rate_hz": None}, "sample_rate_hz", None, "missing required key"),
    "unknown axis": (None, {"axis": "sideways"}, "axis", None, "unknown axis"),
    # sidecar values of the wrong JSON type (issue 9: each was a traceback)
    "units a list": (None, {"units": ["s", "deg"]}, "units", None, "must be a map"),
    "unit not a string": (None, {"units": {"t": "s", "eta_cmd": "deg", "q": ["deg/s"],
                                           "theta": "deg"}}, "q", None, "non-empty string"),
    "empty unit": (None, {"units": {"t": "s", "eta_cmd": "deg", "q": "", "theta": "deg"}},
                   "q", None, "non-empty string"),
    "truth a list": (None, {"truth": [1, 2]}, "truth", None, "must be an object"),
    "truth gyro error a string": (None, {"truth": {"lambda_q": "big"}}, "truth.lambda_q", None,
                                  "must be a number"),
    "actuator a list": (None, {"actuator": [22.0, 0.67]}, "actuator", None, "must be an object"),
    "actuator wn a string": (None, {"actuator": {"wn": "fast", "zeta": 0.7}}, "actuator.wn",
                             None, "must be a number"),
    "actuator without zeta": (None, {"actuator": {"wn": 22.0}}, "actuator", None,
                              "missing 'zeta'"),
    "gyro range a string": (None, {"gyro_range_dps": "150"}, "gyro_range_dps", None,
                            "must be a number"),
    "gyro range null": (None, {"gyro_range_dps": NULL}, "gyro_range_dps", None,
                        "must be a number"),
    "airspeed of 400 digits": (None, {"airspeed_mps": int("9" * 400)}, "airspeed_mps", None,
                               "must be a finite number"),
    "airspeed zero": (None, {"airspeed_mps": 0}, "airspeed_mps", None, "must be above 0"),
    "airspeed negative": (None, {"airspeed_mps": -30.0}, "airspeed_mps", None,
                          "must be above 0"),
    "airspeed a string": (None, {"airspeed_mps": "30"}, "airspeed_mps", None, "must be a number"),
    "airspeed true": (None, {"airspeed_mps": True}, "airspeed_mps", None, "must be a number"),
    "sample rate zero": (None, {"sample_rate_hz": 0}, "sample_rate_hz", None, "must be above 0"),
    "input start a string": (None, {"input": {"start_s": "1.0"}}, "input.start_s", None,
                             "must be a number"),
    "input a number": (None, {"input": 3}, "input", None, "must be an object"),
    "description a number": (None, {"description": 3}, "description", None, "must be a string"),
    "duplicate column": ("t,eta_cmd,q,theta,q\n0,1,2,3,4\n0.01,1,2,3,4\n", {}, "q", None,
                         "duplicate column"),
    "empty column name": ("t,eta_cmd,q,theta,\n0,1,2,3,4\n0.01,1,2,3,4\n", {}, "#5", None,
                          "empty column name"),
    "huge value": ("t,eta_cmd,q,theta\n0,1,2,3\n0.01,1,2,1e120\n", {}, "theta", 2,
                   "magnitude above"),
    # generic records (sidecar inputs/outputs)
    "inputs not a list": (None, dict(GENERIC, inputs="eta_cmd"), "inputs", None,
                          "non-empty list of column names"),
    "inputs of numbers": (None, dict(GENERIC, inputs=[1, 2]), "inputs", None,
                          "non-empty list of column names"),
    "input not in the csv": (None, dict(GENERIC, inputs=["delta_e"]), "inputs", None,
                             "not in"),
    "outputs missing": (None, dict(GENERIC, outputs=None), "outputs", None,
                        "both 'inputs' and 'outputs'"),
    "input is also an output": (None, dict(GENERIC, outputs=["q", "eta_cmd"]), "outputs", None,
                                "both an input and an output"),
    "generic column without unit": (None, dict(GENERIC, units={"t": "s", "eta_cmd": "cm",
                                                               "q": "deg/s"}), "theta", None,
                                    "no unit declared"),
    "generic time in cm": (None, dict(GENERIC, units={"t": "cm", "eta_cmd": "cm", "q": "deg/s",
                                                      "theta": "deg"}), "t", None,
                           "not a unit of time"),
    # an angle unit sidlib cannot read is refused, not kept unconverted (57x gains before)
    "generic angle unit per minute": (None, dict(GENERIC, units={
        "t": "s", "eta_cmd": "cm", "q": "deg/min", "theta": "deg"}), "q", None,
        "looks like an angle unit"),
    "generic milliradians": (None, dict(GENERIC, units={
        "t": "s", "eta_cmd": "cm", "q": "deg/s", "theta": "mrad"}), "theta", None,
        "looks like an angle unit"),
    "rig rate per minute": (None, {"units": {"t": "s", "eta_cmd": "deg", "q": "°/min",
                                             "theta": "deg"}}, "q", None, "unknown unit"),
}


def write_bad_case(tmp_path, case):
    """Write the maneuver of BAD_CASES[case]; return its CSV path."""
    text, changes = BAD_CASES[case][:2]
    meta = {"axis": "pitch", "airspeed_mps": 30.0, "sample_rate_hz": 100.0,
            "units": {"t": "s", "eta_cmd": "deg", "q": "deg/s", "theta": "deg"}}
    for k, v in changes.items():
        if v is None:
            meta.pop(k, None)
        else:
            meta[k] = None if v is NULL else v
    return _write_pair(tmp_path, text or _good_csv(), meta)


@pytest.mark.parametrize("case", sorted(BAD_CASES))
def test_bad_files_are_rejected_naming_file_column_row(tmp_path, case):
    _, _, column, row, words = BAD_CASES[case]
    p = write_bad_case(tmp_path, case)
    with pytest.raises(ManeuverError) as info:
        read_maneuver(p)
    err = info.value
    assert err.column == column
    assert err.row == row
    assert words in str(err)
    assert str(tmp_path / "m.") in str(err)        # the file is named
    assert "\n" not in str(err)                    # one line


#: CSV text not written with commas, or led by a comment, and what the refusal says.
NOT_A_COMMA_CSV = {
    "semicolons": ("t;eta_cmd;q;theta\n0;1;2;3\n0,01;1;2;3\n",
                   "the header has no comma; it looks separated by ';': write the CSV with "
                   "commas"),
    "tabs": ("t\teta_cmd\tq\ttheta\n0\t1\t2\t3\n0.01\t1\t2\t3\n",
             "the header has no comma; it looks separated by tabs"),
    "comment line": ("# logged 2026-12-01, rig 2\nt,eta_cmd,q,theta\n0,1,2,3\n",
                     "line 1 is a comment ('# logged 2026-12-01, rig 2'): the first line must "
                     "be the header row"),
}


@pytest.mark.parametrize("case", sorted(NOT_A_COMMA_CSV))
def test_a_csv_not_written_with_commas_or_led_by_a_comment_is_refused_saying_so(
        tmp_path, capsys, case):
    """Before: 'column t: missing required column', which sent users looking for a t."""
    text, words = NOT_A_COMMA_CSV[case]
    p = _write_pair(tmp_path, text)
    with pytest.raises(ManeuverError) as info:
        read_maneuver(p)
    assert str(info.value).startswith(f"{p}: {words}")       # the file, then what it saw
    assert "\n" not in str(info.value)
    from sidlib.cli import main
    before = _digest(p)
    assert main(["check", str(p)]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and words in err and "Traceback" not in err
    assert _digest(p) == before


def test_a_utf8_byte_order_mark_is_dropped(tmp_path):
    """What Excel (and Notepad) write; before, the CSV's was "column t: missing"."""
    plain = read_maneuver(_write_pair(tmp_path, _good_csv(), stem="plain"))
    p = _write_pair(tmp_path, _good_csv(), stem="bom")
    for f in (p, p.with_suffix(".json")):
        f.write_bytes(b"\xef\xbb\xbf" + f.read_bytes())
    m = read_maneuver(p)
    assert m.columns == plain.columns and m.meta == plain.meta
    assert_allclose(m.data.to_numpy(), plain.data.to_numpy(), rtol=0, atol=0)


def test_the_sidecars_path_reads_the_csv_beside_it(tmp_path):
    """Before: ``sidlib check rec/x.json`` said 'rec/x.json.csv: file not found'."""
    p = _write_pair(tmp_path, _good_csv())
    m = read_maneuver(p.with_suffix(".json"))
    assert m.path == p and m.name == "m"
    assert_allclose(m.data.to_numpy(), read_maneuver(p).data.to_numpy(), rtol=0, atol=0)
    p.unlink()
    with pytest.raises(ManeuverError, match="file not found") as e:
        read_maneuver(p.with_suffix(".json"))
    assert e.value.file == str(p)                      # the CSV it looked for


def test_the_writer_takes_the_sidecars_path_for_the_pair(tmp_path):
    m = read_maneuver(_write_pair(tmp_path, _good_csv()))
    assert write_maneuver(m, tmp_path / "copy.json") == (tmp_path / "copy.csv",
                                                         tmp_path / "copy.json")


def test_check_takes_the_sidecars_path(tmp_path, capsys):
    from sidlib.cli import main
    p = _write_pair(tmp_path, _good_csv())
    assert main(["check", str(p.with_suffix(".json"))]) == 0
    assert capsys.readouterr().out.startswith(f"{p}: ok")


def test_missing_sidecar_and_missing_file(tmp_path):
    (tmp_path / "lonely.csv").write_text(_good_csv())
    with pytest.raises(ManeuverError, match="sidecar not found"):
        read_maneuver(tmp_path / "lonely.csv")
    with pytest.raises(ManeuverError, match="file not found"):
        read_maneuver(tmp_path / "absent.csv")


def test_malformed_json_names_the_line(tmp_path):
    p = _write_pair(tmp_path, _good_csv())
    p.with_suffix(".json").write_text('{"axis": "pitch",\n "units": }')
    with pytest.raises(ManeuverError, match="not valid JSON.*line 2"):
        read_maneuver(p)


def test_saturated_gyro_samples_warn_with_their_count(tmp_path):
    # the record declares its gyro's range: samples at it are saturated, runs or not
    text = "t,eta_cmd,q,theta\n" + "".join(
        f"{i * 0.01:.2f},0,{150.0 if i in (2, 3, 7) else 10.0},0\n" for i in range(10))
    meta = {"axis": "pitch", "airspeed_mps": 30.0, "sample_rate_hz": 100.0,
            "gyro_range_dps": 150.0,
            "units": {"t": "s", "eta_cmd": "deg", "q": "deg/s", "theta": "deg"}}
    p = _write_pair(tmp_path, text, meta)
    with pytest.warns(SaturationWarning, match=r"column q, row 3: 3 saturated"):
        m = read_maneuver(p)
    assert sid.io.saturated_samples(m)["q"] == 3
    del meta["gyro_range_dps"]                # no range: two equal samples are no clip
    p = _write_pair(tmp_path, text, meta)
    with warnings.catch_warnings():
        warnings.simplefilter("error", SaturationWarning)
        assert sid.io.saturated_samples(read_maneuver(p))["q"] == 0


def test_clean_file_raises_no_warning(tmp_path):
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        read_maneuver(_write_pair(tmp_path, _good_csv()))


class TestBand:
    def test_band_rule_two_over_T(self):
        check_band(10.0, (0.2, 3.0))              # 2/T = 0.2 Hz: fine
        with pytest.raises(ManeuverError, match="record too short"):
            check_band(0.5, (0.1, 3.0))           # 2/T = 4 Hz > 3 Hz

    def test_lower_edge_below_two_over_T_warns(self):
        with pytest.warns(UserWarning, match="below 2/T"):
            check_band(10.0, (0.1, 3.0))

    def test_band_above_nyquist(self, pitch_record):
        with pytest.raises(ManeuverError, match="Nyquist"):
            check_band(pitch_record, (1.0, 60.0))

    def test_malformed_band(self):
        # the estimators' rule: a band from 0 Hz is refused here too, not later
        for band in ((3.0, 1.0), (0.0, 3.0), (-1.0, 3.0), (0.2, float("inf"))):
            with pytest.raises(ManeuverError, match=r"0 < f0 < f1"):
                check_band(10.0, band)


#: Spellings of each angle unit a record may use, and the unit they mean.
ANGLE_SPELLINGS = {
    "deg": ["DEG", "Deg", "°", "degree", "degrees", " deg "],
    "rad": ["RAD", "radian", "radians"],
    "deg/s": ["deg/sec", "DEG/S", "°/s", "°/sec", "degrees/second", "deg / s", "Deg/Sec"],
    "rad/s": ["rad/sec", "RAD/S", "radians/s", "rad/second"],
    "deg/s^2": ["deg/sec^2", "°/s²", "deg/s2", "DEG/SEC2", "degrees/s^2"],
    "rad/s^2": ["rad/sec^2", "rad/sec²", "RAD/S2"],
}


@pytest.mark.parametrize("canonical, spelled", [(c, s) for c, ss in ANGLE_SPELLINGS.items()
                                                 for s in ss])
def test_spellings_of_an_angle_unit_convert_as_the_unit(tmp_path, canonical, spelled):
    """Before: a generic record's 'deg/sec' was kept unconverted (gains 57x too large)."""
    text = "t,u,y\n" + "".join(f"{i * 0.01:.2f},{i},{2.0 * i}\n" for i in range(10))
    meta = {"sample_rate_hz": 100.0, "inputs": ["u"], "outputs": ["y"],
            "units": {"t": "sec", "u": "cm", "y": spelled}}
    m = read_maneuver(_write_pair(tmp_path, text, meta))
    assert_allclose(m["y"], to_si(2.0 * np.arange(10), canonical), rtol=1e-15)
    assert m.data_units["y"] == sid.io._data_unit(canonical, True)   # SI, as the canonical
    assert m.units["y"] == spelled                                      # the file's word kept


def test_a_rig_maneuver_reads_spelled_units_too(tmp_path):
    meta = {"axis": "pitch", "airspeed_mps": 30.0, "sample_rate_hz": 100.0,
            "units": {"t": "SEC", "eta_cmd": "degrees", "q": "°/s", "theta": "Deg"}}
    m = read_maneuver(_write_pair(tmp_path, _good_csv(), meta))
    assert_allclose(m["q"][2], np.deg2rad(1.0), rtol=1e-15)
    write_maneuver(m, tmp_path / "copy.csv")                # written back in the same words
    m2 = read_maneuver(tmp_path / "copy.csv")
    assert m2.units == m.units
    assert_allclose(m2.data.to_numpy(), m.data.to_numpy(), rtol=1e-15)


@pytest.mark.parametrize("unit", ["°C", "degF", "deg C", "cm", "N", "m/s²"])
def test_a_generic_records_non_angle_units_are_kept_as_given(tmp_path, unit):
    """Temperatures name degrees but are no angles: kept, values untouched."""
    text = "t,u,y,oat\n" + "".join(f"{i * 0.01:.2f},{i},{i},{15.0 + i}\n" for i in range(10))
    meta = {"sample_rate_hz": 100.0, "inputs": ["u"], "outputs": ["y"],
            "units": {"t": "s", "u": "cm", "y": "deg/s", "oat": unit}}
    m = read_maneuver(_write_pair(tmp_path, text, meta))
    assert_allclose(m["oat"], 15.0 + np.arange(10), rtol=0)
    assert m.data_units["oat"] == unit


def test_unit_helpers_are_inverse():
    assert_allclose(from_si(to_si([1.0, 90.0], "deg"), "deg"), [1.0, 90.0], rtol=1e-15)
    assert to_si(1.0, "g") == pytest.approx(9.80665)


def test_maneuver_repr_and_copy(pitch_record):
    assert "pitch_demo" in repr(pitch_record) and "100 Hz" in repr(pitch_record)
    c = pitch_record.copy(airspeed_mps=25.0)
    assert c.airspeed_mps == 25.0 and pitch_record.airspeed_mps == 30.0
    assert isinstance(c.data, pd.DataFrame)


class TestGenericRecord:
    """Sidecar ``inputs``/``outputs``: any columns, angle units to SI, other units kept."""

    def _record(self, tmp_path, **extra):
        text = "t,u_cm,y,acc,force\n" + "".join(
            f"{i * 0.01:.2f},{0.5 * i},{2.0 * i},{0.1 * i},{3.0 * i}\n" for i in range(20))
        meta = {"sample_rate_hz": 100.0, "inputs": ["u_cm"], "outputs": ["y", "acc"],
                "units": {"t": "s", "u_cm": "cm", "y": "deg/s", "acc": "m/s²", "force": "N"},
                "description": "elevator stick in cm, pitch rate"}
        meta.update(extra)
        return _write_pair(tmp_path, text, meta, stem="rec")

    def test_reads_without_rig_columns_and_keeps_non_angle_units(self, tmp_path):
        m = read_maneuver(self._record(tmp_path))
        assert m.is_generic and m.axis is None and m.airspeed_mps is None
        assert m.inputs == ("u_cm",) and m.outputs == ("y", "acc")
        assert_allclose(m["u_cm"][3], 1.5, rtol=0)              # cm: untouched
        assert_allclose(m["force"][3], 9.0, rtol=0)             # N: untouched
        assert_allclose(m["y"][3], np.deg2rad(6.0), rtol=1e-15)  # deg/s: to rad/s
        assert m.data_units == {"t": "s", "u_cm": "cm", "y": "rad/s", "acc": "m/s²",
                                "force": "N"}
        assert m.units["y"] == "deg/s" and m.description.startswith("elevator")

    def test_rig_maneuver_has_no_inputs_or_outputs(self, pitch_record):
        assert not pitch_record.is_generic
        assert pitch_record.inputs is None and pitch_record.outputs is None
        assert pitch_record.data_units["q"] == "rad/s"

    def test_round_trip_keeps_units_and_values(self, tmp_path):
        m = read_maneuver(self._record(tmp_path, airspeed_mps=55.0))
        write_maneuver(m, tmp_path / "copy.csv")
        m2 = read_maneuver(tmp_path / "copy.csv")
        assert m2.units == m.units and m2.inputs == m.inputs and m2.airspeed_mps == 55.0
        assert_allclose(m2.data.to_numpy(), m.data.to_numpy(), rtol=1e-15, atol=0)

    def test_from_arrays_builds_a_generic_record(self, tmp_path):
        t = np.arange(0, 1, 0.01)
        m = sid.Maneuver.from_arrays(t, {"u": 0 * t + 1.0, "y": np.sin(t)}, inputs=["u"],
                                     outputs=["y"], units={"u": "cm", "y": "rad"})
        assert m.is_generic and m.data_units["u"] == "cm"
        assert "inputs=['u']" in repr(m)
        write_maneuver(m, tmp_path / "g.csv")
        assert read_maneuver(tmp_path / "g.csv").units == {"u": "cm", "y": "rad", "t": "s"}
        with pytest.raises(sid.exceptions.InputError, match="cannot write values held in 'cm'"):
            write_maneuver(m, tmp_path / "g2.csv", units={"u": "m"})
        assert not (tmp_path / "g2.csv").exists()

    def test_from_arrays_applies_the_sidecar_rules(self):
        t = np.arange(0, 1, 0.01)
        with pytest.raises(ManeuverError, match="no unit declared"):
            sid.Maneuver.from_arrays(t, {"u": t, "y": t}, inputs=["u"], outputs=["y"])
        with pytest.raises(ManeuverError, match="must be above 0"):
            sid.Maneuver.from_arrays(t, {"q": t}, axis="pitch", airspeed_mps=0.0)
        with pytest.raises(ManeuverError, match="not in the record"):
            sid.Maneuver.from_arrays(t, {"u": t}, inputs=["u"], outputs=["z"],
                                     units={"u": "cm"})

    def test_writer_refuses_what_the_reader_would_reject(self, tmp_path):
        t = np.arange(0, 1, 0.01)
        m = sid.Maneuver.from_arrays(t, {"eta_cmd": t, "q": t, "theta": t}, axis="pitch")
        with pytest.raises(ManeuverError, match="airspeed_mps: missing required key"):
            write_maneuver(m, tmp_path / "no_speed.csv")
        assert not any(tmp_path.iterdir())

    @pytest.mark.parametrize("bad, words", [(np.nan, "NaN value"), (np.inf, "Inf value"),
                                            (-np.inf, "Inf value"),
                                            (1e120, "magnitude above 1e+100")])
    @pytest.mark.parametrize("generic", [False, True], ids=["rig", "generic"])
    def test_from_arrays_refuses_what_the_reader_rejects_naming_column_and_index(
            self, bad, words, generic):
        """Before: a NaN was kept, and write_maneuver wrote a file the reader rejects."""
        t = np.arange(0, 10, 0.01)
        theta = np.sin(t)
        theta[500] = bad
        kind = (dict(inputs=["eta_cmd"], outputs=["q", "theta"],
                     units={"eta_cmd": "deg", "q": "deg/s", "theta": "deg"}) if generic
                else dict(axis="pitch", airspeed_mps=30.0))
        with pytest.raises(ManeuverError, match=f"^column theta: {re.escape(words)}.* at "
                                                "index 500(: not a measurement.*)?$"):
            sid.Maneuver.from_arrays(t, {"eta_cmd": 0 * t, "q": 0 * t, "theta": theta}, **kind)

    def test_from_arrays_refuses_a_non_finite_time_naming_its_index(self):
        t = np.arange(0, 1, 0.01)
        t[7] = np.nan
        with pytest.raises(ManeuverError, match="^column t: NaN value at index 7$"):
            sid.Maneuver.from_arrays(t, {"q": 0 * t}, axis="pitch")

    def test_from_arrays_says_a_column_must_be_1d_and_gives_its_shape(self):
        t = np.arange(900) * 0.01
        with pytest.raises(ManeuverError, match=r"^column q: must be a 1-D array of 900 "
                                                r"samples \(as t\), got shape \(900, 1\)$"):
            sid.Maneuver.from_arrays(t, {"q": t[:, None]}, axis="pitch")

    @pytest.mark.parametrize("bad, words", [(np.nan, "NaN value"), (np.inf, "Inf value"),
                                            (-1e200, "magnitude above")])
    def test_writer_refuses_a_value_the_reader_rejects_and_writes_nothing(self, tmp_path,
                                                                          bad, words):
        t = np.arange(0, 1, 0.01)
        m = sid.Maneuver.from_arrays(t, {"eta_cmd": t, "q": t, "theta": t}, axis="pitch",
                                     airspeed_mps=30.0)
        data = m.data.copy()
        data.iloc[41, data.columns.get_loc("q")] = bad    # edited after it was built
        with pytest.raises(ManeuverError, match=f"column q, row 42: {words}.*not written"):
            write_maneuver(m.copy(data=data), tmp_path / "bad.csv")
        assert not any(tmp_path.iterdir())

    def test_bench_run_may_declare_still_air(self):
        m = read_maneuver(__import__("pathlib").Path(__file__).resolve().parents[1]
                          / "data" / "hawk" / "bench_sweep_1.csv")
        assert m.axis == "bench" and m.airspeed_mps == 0.0


def test_the_fast_reader_gives_the_strict_readers_values(tmp_path):
    # issue 12: the C-parser fast path must agree bit for bit with the strict path
    import pandas as pd
    from sidlib.io import _parse_clean, _parse_numeric, _read_header   # noqa: PLC2701
    rng = np.random.default_rng(3)
    x = rng.standard_normal((500, 3)) * 10.0 ** rng.integers(-8, 8, (500, 3))
    text = ["t,a,b"] + [f"{0.01 * i!r}, {a:.17g},{b:.6e}" for i, (_, a, b) in enumerate(x)]
    f = tmp_path / "r.csv"
    f.write_text("\n".join(text) + "\n")
    header = _read_header(f)
    raw = pd.read_csv(f, dtype=str, keep_default_na=False, skipinitialspace=True)
    raw.columns = header
    fast, strict = _parse_clean(f, header), _parse_numeric(raw, f)
    for c in header:
        assert np.array_equal(fast[c], strict[c]), c
    f.write_text("\n".join(text[:10] + ["0.1,1.0,oops"]) + "\n")
    assert _parse_clean(f, header) is None          # the strict path names the cell
