"""Property-based tests (hypothesis): write→read round trips of maneuver files.

Random rig maneuvers and random generic records, units included. The writer's
default float format is the shortest text that reads back to the same double,
so values round-trip exactly up to the unit conversion: deg ↔ rad costs at
most a few ulps (rtol 1e-14); kept units (cm, N ...) and rad are exact.
"""

import string

import numpy as np
from hypothesis import given, settings, strategies as st
from numpy.testing import assert_allclose

import pytest

from sidlib.io import (ACCEL_COLUMNS, ATTITUDE_COLUMNS, COMMAND_COLUMNS, GYRO_COLUMNS,
                       REQUIRED_COLUMNS, Maneuver, read_maneuver, write_maneuver)

RTOL = 1e-14            # a multiply and a divide by pi/180, both ways

ANGLE_UNITS = {"angle": ["deg", "rad"], "rate": ["deg/s", "rad/s"],
               "angular_accel": ["deg/s^2", "rad/s²", "deg/s²", "rad/s2"]}
KEPT_UNITS = ["cm", "N", "m/s²", "m/s^2", "g", "1", "Pa", "kg m^2", "%"]
RATES_HZ = [10.0, 20.0, 50.0, 64.0, 100.0, 200.0, 250.0, 1000.0]

FAST = settings(max_examples=25, deadline=None)


def _values(draw, n):
    seed = draw(st.integers(0, 2**32 - 1))
    scale = draw(st.sampled_from([1e-6, 1e-2, 1.0, 3.0, 1e3, 1e6]))
    return scale * np.random.default_rng(seed).normal(size=n)


@st.composite
def rig_maneuvers(draw):
    rate = draw(st.sampled_from(RATES_HZ))
    n = draw(st.integers(2, 400))
    axis = draw(st.sampled_from(["pitch", "yaw", "roll", "lon", "lat"]))
    pool = COMMAND_COLUMNS + GYRO_COLUMNS + ATTITUDE_COLUMNS + ACCEL_COLUMNS
    need = [n if isinstance(n, str) else draw(st.sampled_from(n))
            for n in REQUIRED_COLUMNS[axis]]            # the writer refuses fewer
    extra = draw(st.lists(st.sampled_from(pool), max_size=len(pool), unique=True))
    cols = list(dict.fromkeys(need + extra))
    units = {"t": draw(st.sampled_from(["s", "ms"]))}
    for c in cols:
        kind = ("rate" if c in GYRO_COLUMNS else "accel" if c in ACCEL_COLUMNS else "angle")
        units[c] = draw(st.sampled_from(["m/s^2", "g"] if kind == "accel"
                                        else ANGLE_UNITS[kind]))
    t = np.arange(n) / rate
    return Maneuver.from_arrays(t, {c: _values(draw, n) for c in cols}, axis=axis,
                                airspeed_mps=draw(st.floats(1.0, 400.0)), units=units)


NAMES = st.text(string.ascii_letters + "_", min_size=1, max_size=8).filter(lambda s: s != "t")


@st.composite
def generic_records(draw):
    rate = draw(st.sampled_from(RATES_HZ))
    n = draw(st.integers(2, 400))
    names = draw(st.lists(NAMES, min_size=2, max_size=6, unique=True))
    k = draw(st.integers(1, len(names) - 1))
    units = {}
    for c in names:
        kind = draw(st.sampled_from(["kept", "angle", "rate", "angular_accel"]))
        units[c] = draw(st.sampled_from(KEPT_UNITS if kind == "kept" else ANGLE_UNITS[kind]))
    t = np.arange(n) / rate
    extra = {}
    if draw(st.booleans()):
        extra["airspeed_mps"] = draw(st.floats(0.5, 900.0))
    return Maneuver.from_arrays(t, {c: _values(draw, n) for c in names}, inputs=names[:k],
                                outputs=names[k:], units=units,
                                description="random record", **extra)


def _round_trip(m, folder):
    write_maneuver(m, folder / "m.csv", overwrite=True)
    return read_maneuver(folder / "m.csv")


def _same(m, m2):
    assert list(m2.data.columns) == list(m.data.columns)
    assert m2.units == m.units and m2.data_units == m.data_units
    assert m2.sample_rate_hz == m.sample_rate_hz and len(m2.data) == len(m.data)
    assert_allclose(m2.data.to_numpy(), m.data.to_numpy(), rtol=RTOL, atol=0)
    assert_allclose(m2.t, m.t, rtol=RTOL, atol=0)


@pytest.mark.filterwarnings("ignore::sidlib.exceptions.SaturationWarning")
@FAST
@given(m=rig_maneuvers())
def test_rig_maneuvers_round_trip(tmp_path_factory, m):
    m2 = _round_trip(m, tmp_path_factory.mktemp("rig"))
    _same(m, m2)
    assert not m2.is_generic and m2.axis == m.axis and m2.airspeed_mps == m.airspeed_mps


@FAST
@given(m=generic_records())
def test_generic_records_round_trip(tmp_path_factory, m):
    m2 = _round_trip(m, tmp_path_factory.mktemp("gen"))
    _same(m, m2)
    assert m2.is_generic and m2.inputs == m.inputs and m2.outputs == m.outputs
    assert m2.airspeed_mps == m.airspeed_mps and m2.description == "random record"
    for c, u in m.units.items():      # kept units: values exactly as given
        if u in KEPT_UNITS:
            assert m2.data_units[c] == u
            assert np.array_equal(m2[c], m[c])
