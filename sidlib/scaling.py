"""Dynamic scaling laws: similarity parameters and model/full-scale ratios.

A wind-tunnel model says something about the full-size aircraft only if the
two are geometrically, kinematically and dynamically similar (Sec. IV of the
paper). This module computes the nondimensional groups of Sec. IV (Mach,
Strouhal, Froude, Reynolds, relative density, relative radius of gyration),
the model/full-scale ratios (items 1-7 of Sec. IV), and, with
:func:`scale_aircraft`, the properties a dynamically scaled model must have
and which similarity parameters it cannot match at the same time.

Units are SI throughout: m, kg, kg m², s, m/s, kg/m³, Pa s.

References
----------
.. [1] The paper, ``../shared/reference/hawk-wind-tunnel-paper.md``, Sec. IV.
.. [2] Wolowicz, C. H., Bowman, J. S. and Gilbert, W. P., "Similitude
   Requirements and Scaling Relationships as Applied to Model Testing",
   NASA TP-1435, 1979.
.. [3] ISO 2533:1975 / U.S. Standard Atmosphere 1976 (ISA below 20 km).
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field

import numpy as np
import pandas as pd

from .exceptions import InputError

__all__ = [
    "G0_MPS2",
    "Atmosphere",
    "isa_atmosphere",
    "sutherland_viscosity",
    "mach_number",
    "strouhal_number",
    "froude_number",
    "reynolds_number",
    "relative_density",
    "relative_radius_of_gyration",
    "scaling_ratios",
    "Aircraft",
    "ScaledAircraft",
    "scale_aircraft",
    "HAWK",
    "SMALL_UAV",
]

#: Standard acceleration of gravity [m/s²].
G0_MPS2 = 9.80665

# ISA constants (ISO 2533). No core dependency (numpy, scipy, control, pandas)
# provides a standard atmosphere, so the two lowest layers are written out
# here; `fluids` or `ambiance` would add a dependency for ~20 lines of code.
_R_AIR = 287.05287        # specific gas constant of air [J/(kg K)]
_GAMMA = 1.4              # ratio of specific heats [-]
_T0 = 288.15              # sea-level temperature [K]
_P0 = 101325.0            # sea-level pressure [Pa]
_LAPSE = -0.0065          # troposphere lapse rate [K/m]
_H_TROPOPAUSE = 11000.0   # [m] (geopotential)
_H_TOP = 20000.0          # top of the isothermal layer [m]
_SUTHERLAND_BETA = 1.458e-6   # [kg/(m s K^0.5)]
_SUTHERLAND_S = 110.4         # Sutherland's constant [K]


def _out(x):
    """Return a Python float for a 0-d result, else the array."""
    x = np.asarray(x, dtype=float)
    return float(x) if x.ndim == 0 else x


def sutherland_viscosity(temperature_k):
    """Return the dynamic viscosity of air by Sutherland's law.

    Parameters
    ----------
    temperature_k : float or array_like
        Static temperature [K].

    Returns
    -------
    float or ndarray
        Dynamic viscosity μ = β T^1.5 / (T + S) [Pa s], β = 1.458e-6,
        S = 110.4 K (ISA values).

    Examples
    --------
    >>> round(sutherland_viscosity(288.15) * 1e5, 4)
    1.7894
    """
    t = np.asarray(temperature_k, dtype=float)
    mu = _SUTHERLAND_BETA * t ** 1.5 / (t + _SUTHERLAND_S)
    return float(mu) if mu.ndim == 0 else mu


@dataclass(frozen=True)
class Atmosphere:
    """State of the standard atmosphere at one altitude.

    Attributes
    ----------
    altitude_m : float
        Geopotential altitude [m].
    temperature_k : float
        Static temperature [K].
    pressure_pa : float
        Static pressure [Pa].
    density_kgm3 : float
        Density [kg/m³].
    speed_of_sound_mps : float
        Speed of sound [m/s].
    viscosity_pas : float
        Dynamic viscosity [Pa s] (Sutherland).
    """

    altitude_m: float
    temperature_k: float
    pressure_pa: float
    density_kgm3: float
    speed_of_sound_mps: float
    viscosity_pas: float

    @property
    def kinematic_viscosity_m2s(self) -> float:
        """Kinematic viscosity ν = μ / ρ [m²/s]."""
        return self.viscosity_pas / self.density_kgm3


def _air(temperature_k, pressure_pa, altitude_m=np.nan):
    rho = pressure_pa / (_R_AIR * temperature_k)
    return Atmosphere(
        altitude_m=float(altitude_m), temperature_k=float(temperature_k),
        pressure_pa=float(pressure_pa), density_kgm3=float(rho),
        speed_of_sound_mps=float(np.sqrt(_GAMMA * _R_AIR * temperature_k)),
        viscosity_pas=sutherland_viscosity(temperature_k))


def isa_atmosphere(altitude_m: float = 0.0) -> Atmosphere:
    """Return the International Standard Atmosphere at an altitude.

    Parameters
    ----------
    altitude_m : float, default 0.0
        Geopotential altitude, -500 ... 20000 m (troposphere and the
        isothermal lower stratosphere).

    Returns
    -------
    Atmosphere
        Temperature [K], pressure [Pa], density [kg/m³], speed of sound [m/s]
        and viscosity [Pa s].

    Raises
    ------
    sidlib.InputError
        Outside -500 ... 20000 m.

    Notes
    -----
    Hand-written: no core dependency of sidlib has a standard atmosphere.
    Troposphere T = T0 + L h, p = p0 (T/T0)^(-g0/(L R)); above 11 km
    T = 216.65 K and p decays exponentially.

    Examples
    --------
    >>> sl = isa_atmosphere(0.0)
    >>> print(round(sl.density_kgm3, 4), round(sl.speed_of_sound_mps, 2))
    1.225 340.29
    >>> tp = isa_atmosphere(11000.0)
    >>> print(round(tp.temperature_k, 2), round(tp.pressure_pa, 0), round(tp.density_kgm3, 4))
    216.65 22632.0 0.3639
    """
    h = float(altitude_m)
    if not -500.0 <= h <= _H_TOP:
        raise InputError(f"altitude_m must be within -500 ... {_H_TOP:.0f} m, got {altitude_m!r}")
    expo = -G0_MPS2 / (_LAPSE * _R_AIR)
    if h <= _H_TROPOPAUSE:
        t = _T0 + _LAPSE * h
        p = _P0 * (t / _T0) ** expo
    else:
        t = _T0 + _LAPSE * _H_TROPOPAUSE
        p11 = _P0 * (t / _T0) ** expo
        p = p11 * np.exp(-G0_MPS2 * (h - _H_TROPOPAUSE) / (_R_AIR * t))
    return _air(t, p, h)


def mach_number(airspeed_mps, speed_of_sound_mps):
    """Return the Mach number M = V / a (Sec. IV, item 1).

    Parameters
    ----------
    airspeed_mps : float or array_like
        True airspeed V [m/s].
    speed_of_sound_mps : float or array_like
        Local speed of sound a [m/s].

    Returns
    -------
    float or ndarray
        Mach number [-].

    Examples
    --------
    >>> round(mach_number(30.0, 340.29), 4)
    0.0882
    """
    return _out(np.asarray(airspeed_mps, float) / np.asarray(speed_of_sound_mps, float))


def strouhal_number(omega_rad_s, length_m, airspeed_mps):
    """Return the Strouhal number Sr = ω l / V (Sec. IV, item 2).

    Parameters
    ----------
    omega_rad_s : float or array_like
        Oscillation frequency ω [rad/s].
    length_m : float or array_like
        Characteristic length l [m].
    airspeed_mps : float or array_like
        Airspeed V [m/s].

    Returns
    -------
    float or ndarray
        Strouhal number [-] (the reduced frequency based on l).

    Examples
    --------
    >>> round(strouhal_number(2 * np.pi * 1.17, 0.175, 30.0), 4)
    0.0429
    """
    return _out(np.asarray(omega_rad_s, float) * np.asarray(length_m, float)
            / np.asarray(airspeed_mps, float))


def froude_number(airspeed_mps, length_m, g_mps2=G0_MPS2):
    """Return the Froude number Fr = V / sqrt(g l) (Sec. IV, item 3).

    Parameters
    ----------
    airspeed_mps : float or array_like
        Airspeed V [m/s].
    length_m : float or array_like
        Characteristic length l [m].
    g_mps2 : float, default 9.80665
        Acceleration of gravity [m/s²].

    Returns
    -------
    float or ndarray
        Froude number [-].

    Examples
    --------
    >>> round(froude_number(30.0, 0.175), 2)
    22.9
    """
    return _out(np.asarray(airspeed_mps, float)
            / np.sqrt(np.asarray(g_mps2, float) * np.asarray(length_m, float)))


def reynolds_number(airspeed_mps, length_m, density_kgm3, viscosity_pas):
    """Return the Reynolds number Re = ρ V l / μ (Sec. IV, item 4).

    Parameters
    ----------
    airspeed_mps : float or array_like
        Airspeed V [m/s].
    length_m : float or array_like
        Characteristic length l [m] (usually the mean chord).
    density_kgm3 : float or array_like
        Air density ρ [kg/m³].
    viscosity_pas : float or array_like
        Dynamic viscosity μ [Pa s].

    Returns
    -------
    float or ndarray
        Reynolds number [-].

    Examples
    --------
    >>> sl = isa_atmosphere(0.0)
    >>> print(f"{reynolds_number(30.0, 0.175, sl.density_kgm3, sl.viscosity_pas):.4g}")
    3.594e+05
    """
    return _out(np.asarray(density_kgm3, float) * np.asarray(airspeed_mps, float)
            * np.asarray(length_m, float) / np.asarray(viscosity_pas, float))


def relative_density(mass_kg, density_kgm3, wing_area_m2, length_m):
    """Return the relative density RD = 2 m / (ρ S l) (Sec. IV, item 5).

    Parameters
    ----------
    mass_kg : float or array_like
        Mass m [kg].
    density_kgm3 : float or array_like
        Air density ρ [kg/m³].
    wing_area_m2 : float or array_like
        Wing area S [m²].
    length_m : float or array_like
        Characteristic length l [m].

    Returns
    -------
    float or ndarray
        Relative density (mass parameter) [-].

    Examples
    --------
    >>> round(relative_density(5700.0, 1.225, 16.7, 2.1), 1)
    265.4
    """
    return _out(2.0 * np.asarray(mass_kg, float)
            / (np.asarray(density_kgm3, float) * np.asarray(wing_area_m2, float)
               * np.asarray(length_m, float)))


def relative_radius_of_gyration(inertia_kgm2, mass_kg, length_m):
    """Return the relative radius of gyration K = (r_g / l)² (Sec. IV, item 6).

    Parameters
    ----------
    inertia_kgm2 : float or array_like
        Moment of inertia I = m r_g² [kg m²].
    mass_kg : float or array_like
        Mass m [kg].
    length_m : float or array_like
        Characteristic length l [m].

    Returns
    -------
    float or ndarray
        K = I / (m l²) [-].

    Examples
    --------
    >>> round(relative_radius_of_gyration(4.0, 1.0, 4.0), 3)   # r_g = 2 m
    0.25
    """
    return _out(np.asarray(inertia_kgm2, float)
            / (np.asarray(mass_kg, float) * np.asarray(length_m, float) ** 2))


def scaling_ratios(scale: float, *, density_ratio: float = 1.0,
                   velocity_ratio: float | None = None) -> pd.Series:
    """Return the model/full-scale ratios of Sec. IV for a geometric scale.

    Parameters
    ----------
    scale : float
        Geometric scale λ = l_m / l_a, e.g. 1/12.
    density_ratio : float, default 1.0
        Air density ratio ρ_m / ρ_a.
    velocity_ratio : float, optional
        V_m / V_a; default the Froude-scaled value sqrt(λ) (equal gravity).

    Returns
    -------
    pandas.Series
        Model/full-scale ratios indexed by ``length``, ``area``, ``density``,
        ``mass``, ``inertia``, ``velocity``, ``time``, ``frequency``,
        ``gravity``, ``angular_rate``, ``angle`` (all [-]).

    Notes
    -----
    Items 1-7 of Sec. IV: mass λ³ ρm/ρa (equal relative density), inertia
    λ⁵ ρm/ρa (equal relative radius of gyration), time τ = λ V_a / V_m (equal
    Strouhal number). The gravity ratio that keeps the Froude number equal is
    g_m/g_a = (V_m/V_a)² / λ = λ / τ². The paper prints item 6 as
    V_m/(λ V_a), which is 1/τ and not dimensionally an acceleration ratio;
    sidlib uses the Froude relation, which gives V_m/V_a = sqrt(λ) and
    τ = sqrt(λ) at equal gravity.

    Examples
    --------
    >>> r = scaling_ratios(1 / 12)
    >>> print(round(r["time"], 4), round(r["velocity"], 4), f"{r['inertia']:.3e}")
    0.2887 0.2887 4.019e-06
    """
    lam = float(scale)
    if not lam > 0:
        raise InputError(f"scale must be positive, got {scale!r}")
    sigma = float(density_ratio)
    if not sigma > 0:
        raise InputError(f"density_ratio must be positive, got {density_ratio!r}")
    v = np.sqrt(lam) if velocity_ratio is None else float(velocity_ratio)
    if not v > 0:
        raise InputError(f"velocity_ratio must be positive, got {velocity_ratio!r}")
    tau = lam / v
    return pd.Series({
        "length": lam,
        "area": lam ** 2,
        "density": sigma,
        "mass": lam ** 3 * sigma,
        "inertia": lam ** 5 * sigma,
        "velocity": v,
        "time": tau,
        "frequency": 1.0 / tau,
        "gravity": v ** 2 / lam,
        "angular_rate": 1.0 / tau,
        "angle": 1.0,
    }, name="model/full-scale")


@dataclass(frozen=True)
class Aircraft:
    """Description of an aircraft (or a model of one) for scaling.

    Parameters
    ----------
    name : str
        Label.
    mass_kg : float
        Mass [kg].
    span_m : float
        Wing span b [m].
    chord_m : float
        Mean aerodynamic chord c̄ [m]; the characteristic length l of the
        similarity parameters.
    wing_area_m2 : float
        Wing area S [m²].
    length_m : float
        Overall length [m].
    inertias_kgm2 : dict
        Moments of inertia ``{"Ixx": ..., "Iyy": ..., "Izz": ...}`` [kg m²].
    airspeed_mps : float
        Flight (or tunnel) true airspeed [m/s].
    altitude_m : float, default 0.0
        ISA altitude of the flight condition [m].
    density_kgm3 : float, optional
        Air density [kg/m³]; default the ISA density at ``altitude_m``.
    temperature_k : float, optional
        Air temperature [K] for viscosity and speed of sound; default ISA at
        ``altitude_m``.
    frequency_hz : float, optional
        A characteristic oscillation frequency (e.g. the short period) [Hz],
        used for the Strouhal number.
    g_mps2 : float, default 9.80665
        Acceleration of gravity [m/s²].
    source : str, default ""
        Where the figures come from.
    """

    name: str
    mass_kg: float
    span_m: float
    chord_m: float
    wing_area_m2: float
    length_m: float
    inertias_kgm2: dict
    airspeed_mps: float
    altitude_m: float = 0.0
    density_kgm3: float | None = None
    temperature_k: float | None = None
    frequency_hz: float | None = None
    g_mps2: float = G0_MPS2
    source: str = field(default="", compare=False)

    def __post_init__(self):
        for name in ("mass_kg", "span_m", "chord_m", "wing_area_m2", "length_m",
                     "airspeed_mps", "g_mps2"):
            value = getattr(self, name)
            if not (np.isfinite(value) and value > 0):
                raise InputError(f"Aircraft {self.name!r}: {name} must be positive, got {value!r}")
        for key, value in dict(self.inertias_kgm2).items():
            if not (np.isfinite(value) and value > 0):
                raise InputError(
                    f"Aircraft {self.name!r}: inertia {key} must be positive, got {value!r}")

    @property
    def atmosphere(self) -> Atmosphere:
        """Air at the flight condition (ISA, overridden by density/temperature)."""
        isa = isa_atmosphere(self.altitude_m)
        t = isa.temperature_k if self.temperature_k is None else float(self.temperature_k)
        rho = isa.density_kgm3 if self.density_kgm3 is None else float(self.density_kgm3)
        air = _air(t, rho * _R_AIR * t, self.altitude_m)
        return air

    def similarity(self) -> pd.Series:
        """Return the nondimensional groups of Sec. IV for this aircraft.

        Returns
        -------
        pandas.Series
            ``Mach``, ``Reynolds``, ``Froude``, ``Strouhal`` (NaN without
            ``frequency_hz``), ``relative_density`` and ``K_xx``, ``K_yy``,
            ``K_zz`` (relative radii of gyration, from ``Ixx`` ...), all [-],
            with l = ``chord_m``.
        """
        air = self.atmosphere
        l, v = self.chord_m, self.airspeed_mps
        out = {
            "Mach": mach_number(v, air.speed_of_sound_mps),
            "Reynolds": reynolds_number(v, l, air.density_kgm3, air.viscosity_pas),
            "Froude": froude_number(v, l, self.g_mps2),
            "Strouhal": (np.nan if self.frequency_hz is None
                         else strouhal_number(2 * np.pi * self.frequency_hz, l, v)),
            "relative_density": relative_density(self.mass_kg, air.density_kgm3,
                                                 self.wing_area_m2, l),
        }
        for key, value in self.inertias_kgm2.items():
            out["K_" + key[1:].lower()] = relative_radius_of_gyration(value, self.mass_kg, l)
        return pd.Series({k: float(v) for k, v in out.items()}, name=self.name)

    def properties(self) -> pd.Series:
        """Return the dimensional properties as a Series (SI units in the index)."""
        air = self.atmosphere
        out = {
            "span [m]": self.span_m, "chord [m]": self.chord_m,
            "wing area [m^2]": self.wing_area_m2, "length [m]": self.length_m,
            "mass [kg]": self.mass_kg,
        }
        for key, value in self.inertias_kgm2.items():
            out[f"{key} [kg m^2]"] = value
        out.update({
            "airspeed [m/s]": self.airspeed_mps,
            "density [kg/m^3]": air.density_kgm3,
            "frequency [Hz]": np.nan if self.frequency_hz is None else self.frequency_hz,
        })
        return pd.Series({k: float(v) for k, v in out.items()}, name=self.name)


@dataclass(frozen=True)
class ScaledAircraft:
    """Result of :func:`scale_aircraft`: the model a scale requires.

    Attributes
    ----------
    full_scale : Aircraft
        The aircraft scaled.
    model : Aircraft
        The dynamically scaled model (required mass, inertias, airspeed ...).
    scale : float
        Geometric scale λ.
    density_ratio : float
        ρ_m / ρ_a.
    ratios : pandas.Series
        Model/full-scale ratios, see :func:`scaling_ratios`.
    similarity : pandas.DataFrame
        One row per nondimensional group: ``full_scale``, ``model``,
        ``ratio`` (model/full-scale) and ``matched`` (within ``rtol``; a
        Strouhal number without ``frequency_hz`` is NaN and counts as matched).
    mismatched : list of str
        The groups that are not matched (e.g. ``["Mach", "Reynolds"]``).
    notes : list of str
        One sentence per mismatch, with its ratio and the reason.
    """

    full_scale: Aircraft
    model: Aircraft
    scale: float
    density_ratio: float
    ratios: pd.Series
    similarity: pd.DataFrame
    mismatched: list
    notes: list

    def summary(self) -> pd.DataFrame:
        """Return full-scale and model properties side by side.

        Returns
        -------
        pandas.DataFrame
            Index: property with its unit; columns ``full_scale``, ``model``,
            ``ratio`` (model/full-scale).
        """
        a, m = self.full_scale.properties(), self.model.properties()
        return pd.DataFrame({"full_scale": a, "model": m, "ratio": m / a})

    def mismatch_report(self) -> str:
        """Return the notes on unmatched similarity parameters as text."""
        if not self.notes:
            return "All similarity parameters are matched."
        return "\n".join(self.notes)


def _reason(name, ratio, values):
    if name == "Reynolds":
        if ratio > 1:
            return (f"Reynolds number ratio {ratio:.3g}: the model's Re is above the "
                    "full-scale one (denser or less viscous test air, or a faster model); "
                    "the boundary layer is not the full-scale one either.")
        return (f"Reynolds number ratio {ratio:.3g}: a small model in the same air cannot "
                "reach the full-scale Re (it needs a full-size model or a different test "
                "medium); trip wires are used to promote turbulent flow (Sec. IV).")
    if name == "Mach":
        text = (f"Mach number ratio {ratio:.3g}: the model flies "
                f"{'faster' if ratio > 1 else 'slower'} in air with about the same speed of "
                "sound; compressibility is not represented")
        if max(values) < 0.3:
            return text + f" (both below M = 0.3, M = {max(values):.2f} at most: negligible)."
        return text + "."
    if name == "Froude":
        return (f"Froude number ratio {ratio:.3g}: the tunnel speed differs from the "
                "Froude-scaled speed, so gravity (weight against aerodynamic force) "
                "is out of scale.")
    if name == "Strouhal":
        return f"Strouhal number ratio {ratio:.3g}."
    return f"{name} ratio {ratio:.3g}."


def scale_aircraft(full_scale: Aircraft, scale: float, *, density_ratio: float = 1.0,
                   model_airspeed_mps: float | None = None,
                   model_temperature_k: float = 288.15, rtol: float = 0.02,
                   name: str | None = None) -> ScaledAircraft:
    """Return the properties a dynamically scaled model must have.

    Parameters
    ----------
    full_scale : Aircraft
        The full-size aircraft and its flight condition.
    scale : float
        Geometric scale λ = l_m / l_a (e.g. ``1 / 12``).
    density_ratio : float, default 1.0
        Air density ratio ρ_m / ρ_a of the test to the flight condition.
    model_airspeed_mps : float, optional
        Airspeed of the test [m/s]. Default the Froude-scaled speed
        V_a sqrt(λ), which matches the Froude number; a given speed (e.g. the
        tunnel's 30 m/s) sets the time scale τ = λ V_a / V_m instead.
    model_temperature_k : float, default 288.15
        Temperature of the test air [K] (viscosity and speed of sound).
    rtol : float, default 0.02
        Relative tolerance within which a parameter counts as matched.
    name : str, optional
        Name of the model; default ``"<name> 1/<1/λ> model"``.

    Returns
    -------
    ScaledAircraft
        The model, the ratios, a similarity table and the list of similarity
        parameters that cannot be matched at the same time, with notes.

    Notes
    -----
    Geometry scales with λ, mass with λ³ ρm/ρa (relative density kept),
    inertia with λ⁵ ρm/ρa (relative radii of gyration kept) and time with
    τ = λ V_a/V_m (Strouhal number kept), as in Sec. IV. In air, keeping the
    Froude number forces V_m = V_a sqrt(λ), so the Reynolds number falls by
    λ^1.5 ρm/ρa μa/μm and the Mach number by sqrt(λ) a_a/a_m: Froude,
    Reynolds and Mach cannot all be matched with a small model.

    Examples
    --------
    >>> res = scale_aircraft(HAWK, 1 / 12)
    >>> print(res.mismatched)
    ['Mach', 'Reynolds']
    >>> print(round(res.model.mass_kg, 2), round(res.model.airspeed_mps, 1))
    3.3 30.0
    >>> print(round(res.similarity.loc["Reynolds", "ratio"], 4))
    0.0241
    """
    if not isinstance(full_scale, Aircraft):
        raise InputError(f"full_scale must be an Aircraft, got {type(full_scale).__name__}")
    lam = float(scale)
    if not 0 < lam:
        raise InputError(f"scale must be positive, got {scale!r}")
    air_a = full_scale.atmosphere
    v_a = full_scale.airspeed_mps
    v_m = v_a * np.sqrt(lam) if model_airspeed_mps is None else float(model_airspeed_mps)
    if not (np.isfinite(v_m) and v_m > 0):
        raise InputError(f"model_airspeed_mps must be positive, got {model_airspeed_mps!r}")
    ratios = scaling_ratios(lam, density_ratio=density_ratio, velocity_ratio=v_m / v_a)
    label = name or f"{full_scale.name} 1/{1 / lam:.3g} model"
    model = dataclasses.replace(
        full_scale,
        name=label,
        mass_kg=full_scale.mass_kg * ratios["mass"],
        span_m=full_scale.span_m * lam,
        chord_m=full_scale.chord_m * lam,
        wing_area_m2=full_scale.wing_area_m2 * lam ** 2,
        length_m=full_scale.length_m * lam,
        inertias_kgm2={k: v * ratios["inertia"] for k, v in full_scale.inertias_kgm2.items()},
        airspeed_mps=v_m,
        altitude_m=0.0,
        density_kgm3=air_a.density_kgm3 * ratios["density"],
        temperature_k=float(model_temperature_k),
        frequency_hz=(None if full_scale.frequency_hz is None
                      else full_scale.frequency_hz * ratios["frequency"]),
        g_mps2=full_scale.g_mps2,
        source=f"scaled from {full_scale.name} by sidlib.scaling.scale_aircraft",
    )
    sim_a, sim_m = full_scale.similarity(), model.similarity()
    table = pd.DataFrame({"full_scale": sim_a, "model": sim_m})
    table["ratio"] = table["model"] / table["full_scale"]
    table["matched"] = np.isclose(table["ratio"], 1.0, rtol=rtol, atol=0.0) | table[
        "ratio"].isna()
    table.index.name = "parameter"
    mismatched = sorted(k for k in table.index if not table.loc[k, "matched"])
    notes = [_reason(k, table.loc[k, "ratio"], table.loc[k, ["full_scale", "model"]])
             for k in mismatched]
    return ScaledAircraft(full_scale=full_scale, model=model, scale=lam,
                          density_ratio=float(density_ratio), ratios=ratios,
                          similarity=table, mismatched=mismatched, notes=notes)


def _inertias(mass_kg, span_m, length_m, rx, ry, rz):
    """Roskam's estimate I = m (R d / 2)² from nondimensional radii of gyration."""
    return {
        "Ixx": mass_kg * (rx * span_m / 2) ** 2,
        "Iyy": mass_kg * (ry * length_m / 2) ** 2,
        "Izz": mass_kg * (rz * (span_m + length_m) / 4) ** 2,
    }


#: BAe Hawk T1, approximate public figures (Jane's All the World's Aircraft;
#: manufacturer brochures): span 9.39 m, length 11.17 m (without probe),
#: wing area 16.7 m², mean chord about 2.1 m, a typical flying mass of about
#: 5700 kg. Inertias are *estimates*, not published data: Roskam's
#: nondimensional radii of gyration for jet trainers (R_x 0.26, R_y 0.36,
#: R_z 0.49). The flight condition, 104 m/s (about 200 kt) at sea level, is
#: chosen so that the Froude-scaled speed of a 1/12 model is the tunnel's
#: 30 m/s; the 0.34 Hz short-period frequency is the model's 1.17 Hz
#: (Eq. 5 with Δt = 0.3 s) scaled back by sqrt(12).
HAWK = Aircraft(
    name="BAe Hawk T1",
    mass_kg=5700.0,
    span_m=9.39,
    chord_m=2.1,
    wing_area_m2=16.7,
    length_m=11.17,
    inertias_kgm2=_inertias(5700.0, 9.39, 11.17, 0.26, 0.36, 0.49),
    airspeed_mps=104.0,
    altitude_m=0.0,
    frequency_hz=0.35 / 0.3 / np.sqrt(12.0),
    source="approximate public figures (Jane's); inertias estimated (Roskam radii)",
)

#: A small fixed-wing UAV, illustrative figures (not a specific vehicle):
#: 2.0 m span, 0.55 m² wing, 5 kg, 20 m/s at 500 m; inertias estimated with
#: Roskam-style radii of gyration (R_x 0.25, R_y 0.35, R_z 0.45).
SMALL_UAV = Aircraft(
    name="small UAV",
    mass_kg=5.0,
    span_m=2.0,
    chord_m=0.28,
    wing_area_m2=0.55,
    length_m=1.4,
    inertias_kgm2=_inertias(5.0, 2.0, 1.4, 0.25, 0.35, 0.45),
    airspeed_mps=20.0,
    altitude_m=500.0,
    frequency_hz=1.0,
    source="illustrative figures; inertias estimated (Roskam radii)",
)
