"""Specification of sidlib.scaling: Sec. IV similarity parameters and scaling laws."""

import dataclasses

import numpy as np
import pandas as pd
import pytest
from numpy.testing import assert_allclose

from sidlib.exceptions import InputError
from sidlib.scaling import (
    G0_MPS2,
    HAWK,
    SMALL_UAV,
    Aircraft,
    froude_number,
    isa_atmosphere,
    mach_number,
    relative_density,
    relative_radius_of_gyration,
    reynolds_number,
    scale_aircraft,
    scaling_ratios,
    strouhal_number,
    sutherland_viscosity,
)


# --- ISA ------------------------------------------------------------------------

def test_isa_sea_level():
    sl = isa_atmosphere(0.0)
    assert_allclose(sl.temperature_k, 288.15, rtol=1e-12)
    assert_allclose(sl.pressure_pa, 101325.0, rtol=1e-12)
    assert_allclose(sl.density_kgm3, 1.225, rtol=1e-4)
    assert_allclose(sl.speed_of_sound_mps, 340.294, rtol=1e-5)
    assert_allclose(sl.viscosity_pas, 1.7894e-5, rtol=1e-4)
    assert_allclose(sl.kinematic_viscosity_m2s, 1.4607e-5, rtol=1e-3)


def test_isa_tropopause_and_stratosphere():
    tp = isa_atmosphere(11000.0)
    assert_allclose(tp.temperature_k, 216.65, rtol=1e-9)
    assert_allclose(tp.pressure_pa, 22632.1, rtol=1e-4)
    assert_allclose(tp.density_kgm3, 0.36392, rtol=1e-4)
    assert_allclose(tp.speed_of_sound_mps, 295.07, rtol=1e-4)
    assert_allclose(tp.viscosity_pas, 1.4216e-5, rtol=1e-4)
    st = isa_atmosphere(20000.0)
    assert_allclose(st.temperature_k, 216.65, rtol=1e-9)
    assert_allclose(st.pressure_pa, 5474.89, rtol=1e-3)
    # continuity across the tropopause
    below, above = isa_atmosphere(10999.999), isa_atmosphere(11000.001)
    assert_allclose(below.pressure_pa, above.pressure_pa, rtol=1e-6)


def test_isa_outside_its_range_raises():
    with pytest.raises(InputError, match="altitude_m"):
        isa_atmosphere(30000.0)


def test_sutherland_viscosity_increases_with_temperature():
    mu = sutherland_viscosity(np.array([200.0, 288.15, 400.0]))
    assert np.all(np.diff(mu) > 0)
    assert_allclose(mu[1], 1.7894e-5, rtol=1e-4)


# --- similarity parameters ------------------------------------------------------------

def test_reynolds_number_of_a_known_case():
    # 1 m chord at 10 m/s in sea-level air: Re = 1.225 * 10 * 1 / 1.7894e-5
    sl = isa_atmosphere(0.0)
    assert_allclose(reynolds_number(10.0, 1.0, sl.density_kgm3, sl.viscosity_pas),
                    6.846e5, rtol=1e-3)
    # the 1/12 Hawk model chord at the tunnel's 30 m/s
    assert_allclose(reynolds_number(30.0, 2.1 / 12, 1.225, 1.7894e-5), 3.594e5, rtol=1e-3)


def test_groups_definitions():
    assert_allclose(mach_number(170.147, 340.294), 0.5, rtol=1e-9)
    assert_allclose(strouhal_number(2.0, 3.0, 6.0), 1.0, rtol=1e-12)
    assert_allclose(froude_number(np.sqrt(G0_MPS2 * 4.0), 4.0), 1.0, rtol=1e-12)
    assert_allclose(froude_number(2.0, 1.0, g_mps2=4.0), 1.0, rtol=1e-12)
    assert_allclose(relative_density(1.0, 1.0, 2.0, 1.0), 1.0, rtol=1e-12)
    assert_allclose(relative_radius_of_gyration(9.0, 1.0, 1.5), 4.0, rtol=1e-12)
    assert_allclose(mach_number([34.0294, 68.0588], 340.294), [0.1, 0.2], rtol=1e-9)
    assert isinstance(mach_number(30.0, 340.0), float)


# --- ratios of Sec. IV ------------------------------------------------------------------

@pytest.mark.parametrize("lam", [1 / 12, 1 / 3, 0.5])
def test_froude_scaling_identities(lam):
    r = scaling_ratios(lam)                      # equal density, Froude-scaled velocity
    assert_allclose(r["velocity"], np.sqrt(lam), rtol=1e-12)
    assert_allclose(r["time"], np.sqrt(lam), rtol=1e-12)
    assert_allclose(r["frequency"], 1 / np.sqrt(lam), rtol=1e-12)
    assert_allclose(r["mass"], lam ** 3, rtol=1e-12)
    assert_allclose(r["inertia"], lam ** 5, rtol=1e-12)
    assert_allclose(r["gravity"], 1.0, rtol=1e-12)
    assert_allclose(r["area"], lam ** 2, rtol=1e-12)


def test_density_ratio_and_given_velocity():
    lam, sigma = 1 / 12, 0.8
    r = scaling_ratios(lam, density_ratio=sigma, velocity_ratio=0.5)
    assert_allclose(r["mass"], lam ** 3 * sigma, rtol=1e-12)        # item 4
    assert_allclose(r["inertia"], lam ** 5 * sigma, rtol=1e-12)     # item 5
    assert_allclose(r["time"], lam / 0.5, rtol=1e-12)               # item 7
    assert_allclose(r["gravity"], 0.5 ** 2 / lam, rtol=1e-12)       # Froude kept
    with pytest.raises(InputError):
        scaling_ratios(-1.0)


# --- scale_aircraft -----------------------------------------------------------------------

def test_scaled_model_keeps_the_nondimensional_groups_it_can():
    res = scale_aircraft(HAWK, 1 / 12)
    sim = res.similarity
    for name in ("Froude", "Strouhal", "relative_density", "K_xx", "K_yy", "K_zz"):
        assert_allclose(sim.loc[name, "ratio"], 1.0, rtol=1e-10), name
        assert sim.loc[name, "matched"]
    m = res.model
    assert_allclose(m.span_m, HAWK.span_m / 12, rtol=1e-12)
    assert_allclose(m.mass_kg, HAWK.mass_kg / 12 ** 3, rtol=1e-12)
    assert_allclose(m.inertias_kgm2["Iyy"], HAWK.inertias_kgm2["Iyy"] / 12 ** 5, rtol=1e-12)
    assert_allclose(m.airspeed_mps, HAWK.airspeed_mps / np.sqrt(12), rtol=1e-12)
    assert_allclose(m.frequency_hz, HAWK.frequency_hz * np.sqrt(12), rtol=1e-12)


def test_mismatch_report_names_reynolds_and_mach_for_a_froude_scaled_hawk():
    res = scale_aircraft(HAWK, 1 / 12)
    assert res.mismatched == ["Mach", "Reynolds"]
    # in the same air: Re falls by lambda^1.5, Mach by lambda^0.5
    assert_allclose(res.similarity.loc["Reynolds", "ratio"], 12 ** -1.5, rtol=1e-9)
    assert_allclose(res.similarity.loc["Mach", "ratio"], 12 ** -0.5, rtol=1e-9)
    text = res.mismatch_report()
    assert "Reynolds" in text and "Mach" in text and "0.0241" in text


def test_a_reynolds_ratio_above_one_is_not_reported_as_a_small_model_falling_short():
    # a full-size UAV in denser sea-level air: Re 4 % above flight, once told it "cannot reach" it
    density_ratio = isa_atmosphere(0.0).density_kgm3 / SMALL_UAV.atmosphere.density_kgm3
    res = scale_aircraft(SMALL_UAV, 1.0, density_ratio=density_ratio)
    assert res.mismatched == ["Reynolds"]
    assert res.similarity.loc["Reynolds", "ratio"] > 1
    text = res.mismatch_report()
    assert "above the full-scale" in text and "cannot reach" not in text


@pytest.mark.parametrize("speed", [-5.0, 0.0])
def test_a_non_positive_model_airspeed_is_refused_by_its_own_name(speed):
    # it was reported as "velocity_ratio must be positive", a name the caller never gave
    with pytest.raises(InputError, match="model_airspeed_mps"):
        scale_aircraft(HAWK, 1 / 12, model_airspeed_mps=speed)


def test_tunnel_speed_breaks_froude_similarity():
    res = scale_aircraft(HAWK, 1 / 12, model_airspeed_mps=40.0)
    assert "Froude" in res.mismatched
    v_ratio = 40.0 / HAWK.airspeed_mps
    assert_allclose(res.similarity.loc["Froude", "ratio"], v_ratio / np.sqrt(1 / 12),
                    rtol=1e-9)
    assert_allclose(res.ratios["time"], (1 / 12) / v_ratio, rtol=1e-12)
    # Strouhal still matched: frequencies scale with 1/tau
    assert res.similarity.loc["Strouhal", "matched"]


def test_density_ratio_enters_mass_and_inertia():
    res = scale_aircraft(HAWK, 1 / 12, density_ratio=0.5)
    assert_allclose(res.model.mass_kg, HAWK.mass_kg * 0.5 / 12 ** 3, rtol=1e-12)
    assert_allclose(res.model.atmosphere.density_kgm3,
                    0.5 * HAWK.atmosphere.density_kgm3, rtol=1e-12)
    assert res.similarity.loc["relative_density", "matched"]


def test_summary_table():
    res = scale_aircraft(SMALL_UAV, 1 / 3)
    table = res.summary()
    assert list(table.columns) == ["full_scale", "model", "ratio"]
    assert_allclose(table.loc["span [m]", "ratio"], 1 / 3, rtol=1e-12)
    assert_allclose(table.loc["mass [kg]", "ratio"], 1 / 27, rtol=1e-12)
    assert isinstance(res.similarity, pd.DataFrame)
    # a UAV model at 1/3 loses far less Reynolds number than a 1/12 Hawk
    hawk = scale_aircraft(HAWK, 1 / 12)
    assert (res.similarity.loc["Reynolds", "ratio"]
            > 5 * hawk.similarity.loc["Reynolds", "ratio"])


def test_hawk_description_public_figures():
    assert_allclose([HAWK.span_m, HAWK.length_m, HAWK.wing_area_m2, HAWK.chord_m,
                     HAWK.mass_kg], [9.39, 11.17, 16.7, 2.1, 5700.0], rtol=1e-12)
    # 1/12 span fits the tunnel's ~0.9 m limit (Sec. II)
    assert HAWK.span_m / 12 < 0.9


def test_bad_aircraft_raises():
    with pytest.raises(InputError, match="mass_kg"):
        dataclasses.replace(HAWK, mass_kg=-1.0)
    with pytest.raises(InputError):
        scale_aircraft("Hawk", 1 / 12)
    with pytest.raises(InputError):
        Aircraft("x", 1.0, 1.0, 0.1, 0.1, 1.0, {"Ixx": 0.0}, 10.0)
