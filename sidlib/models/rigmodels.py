"""The rig models of Sec. V (Eqs. 1-4) as parameterised linear models.

Each model is one entry of a table (:data:`RIG_MODEL_SPECS`): its states,
input, outputs with units, its parameters with units, bounds and one-line
descriptions, and a small function building ``(A, B, C, D)`` from the
parameter values -- the equation itself.  The factories
:func:`pitch_model`, :func:`yaw_model` (:func:`dutch_roll_model`),
:func:`roll_model` and :func:`heave_pitch_model` read that table; their
nominal values are the Table 2 estimates (:data:`sidlib.hawk.TABLE2_ESTIMATES`),
the truth of the simulated campaign.

On the rig the pitch attitude is the angle of attack (``w = V theta``) and a
positive yaw angle is a negative sideslip (``v = -V psi``), with ``V`` the
tunnel speed, a fixed argument ``airspeed_mps`` of the factory, not a
parameter, and required: no model borrows the paper's 30 m/s (pass
:data:`sidlib.hawk.AIRSPEED_MPS` to ask for it).  Control derivatives are per
degree of surface deflection.

Examples
--------
>>> import sidlib as sid
>>> sorted(sid.models.RIG_MODELS)
['dutch_roll', 'heave_pitch', 'pitch', 'roll', 'yaw']
>>> sid.models.rig_model("pitch", airspeed_mps=25.0).parameter_table().loc["m_q", "unit"]
'1/s'
"""

from __future__ import annotations

import functools
from dataclasses import dataclass
from typing import Callable

from .. import hawk
from ..exceptions import ModelError
from .linear import DELAY_BOUNDS_S, LinearModel, Parameter

__all__ = [
    "PARAMETER_UNITS",
    "RIG_MODEL_SPECS",
    "RIG_MODELS",
    "RigModelSpec",
    "dutch_roll_model",
    "heave_pitch_model",
    "pitch_model",
    "rig_model",
    "roll_model",
    "yaw_model",
]

#: Units of the rig-model parameters (control derivatives per degree).
PARAMETER_UNITS = {
    "V_T": "m/s",
    "z_w": "1/s", "z_q": "m/(s·rad)", "z_eta": "m/s² per deg",
    "m_w": "1/(m·s)", "m_q": "1/s", "m_eta": "rad/s² per deg",
    "n_v": "1/(m·s)", "n_r": "1/s", "n_zeta": "rad/s² per deg",
    "l_p": "1/s", "l_xi": "rad/s² per deg",
    "tau_eta": "s", "tau_zeta": "s", "tau_xi": "s",
}

_V_BOUNDS = (1.0, 100.0)


# -- the equations: parameters p (dict) -> A, B, C, D (B, D per deg) ---------
def _build_pitch(p, airspeed_mps):
    # Eq. 2: w' = V_T q, q' = m_w w + m_q q + m_eta eta; theta = w / V
    return ([[0.0, p["V_T"]], [p["m_w"], p["m_q"]]],
            [[0.0], [p["m_eta"]]],
            [[1.0 / airspeed_mps, 0.0], [0.0, 1.0]],
            [[0.0], [0.0]])


def _build_yaw(p, airspeed_mps):
    # Eq. 4: v' = -V_T r, r' = n_v v + n_r r + n_zeta zeta; psi = -v / V
    return ([[0.0, -p["V_T"]], [p["n_v"], p["n_r"]]],
            [[0.0], [p["n_zeta"]]],
            [[-1.0 / airspeed_mps, 0.0], [0.0, 1.0]],
            [[0.0], [0.0]])


def _build_roll(p):
    # Eq. 3 with phi' = p: p' = l_p p + l_xi xi
    return ([[p["l_p"], 0.0], [1.0, 0.0]],
            [[p["l_xi"]], [0.0]],
            [[0.0, 1.0], [1.0, 0.0]],
            [[0.0], [0.0]])


def _build_heave_pitch(p, airspeed_mps):
    # Eq. 1: w' = z_w w + z_q q + z_eta eta, q' = m_w w + m_q q + m_eta eta;
    # alpha = w / V, az = w' - V q
    A = [[p["z_w"], p["z_q"]], [p["m_w"], p["m_q"]]]
    B = [[p["z_eta"]], [p["m_eta"]]]
    C = [[1.0 / airspeed_mps, 0.0], [0.0, 1.0],
         [p["z_w"], p["z_q"] - airspeed_mps]]
    D = [[0.0], [0.0], [p["z_eta"]]]
    return A, B, C, D


@dataclass(frozen=True)
class RigModelSpec:
    """The definition of one rig model (one row of :data:`RIG_MODEL_SPECS`).

    Parameters
    ----------
    name : str
        Model name (the ``--model`` of the command line).
    states : dict of str to str
        State name -> unit.
    input : str
        The surface (``"eta"``, ``"zeta"``, ``"xi"``), in deg in the model.
    outputs : dict of str to str
        Output name -> unit.
    params : tuple of (str, str, tuple or None)
        ``(name, description, bounds)``; units from :data:`PARAMETER_UNITS`,
        ``None`` for unbounded.  The last one is the input's delay.
    build : callable
        ``build(p)`` or ``build(p, airspeed_mps)`` -> ``(A, B, C, D)``.
    nominal : callable
        ``nominal(airspeed_mps) -> dict`` of nominal values, m/s in.
    description : str
        One line, citing the equation.
    uses_airspeed : bool
        Whether ``build`` takes the tunnel speed ``airspeed_mps`` [m/s].
    """

    name: str
    states: dict
    input: str
    outputs: dict
    params: tuple
    build: Callable
    nominal: Callable
    description: str
    uses_airspeed: bool = True

    def model(self, airspeed_mps=None) -> LinearModel:
        """The :class:`LinearModel` of this spec.

        Parameters
        ----------
        airspeed_mps : float, m/s
            Tunnel speed in the outputs, finite and positive: required by the
            models that use it (no default: the paper's 30 m/s is
            :data:`sidlib.hawk.AIRSPEED_MPS`, to be asked for), not taken by
            the others.

        Returns
        -------
        LinearModel

        Raises
        ------
        ModelError
            When ``airspeed_mps`` is missing (or not a finite positive number)
            for a model that uses it, or given to one that does not.
        """
        if self.uses_airspeed:
            V = _airspeed(self.name, airspeed_mps)
            build = functools.partial(self.build, airspeed_mps=V)
        elif airspeed_mps is not None:
            raise ModelError(f"model {self.name} takes no airspeed_mps")
        else:
            V, build = None, self.build
        nominal = self.nominal(V)
        params = [Parameter(k, nominal[k], unit=PARAMETER_UNITS[k], description=d,
                            **({} if b is None else {"bounds": b}))
                  for k, d, b in self.params]
        return LinearModel(
            self.name, list(self.states), [self.input], list(self.outputs), params, build,
            delays={self.input: self.params[-1][0]}, input_units={self.input: "deg"},
            state_units=dict(self.states), output_units=dict(self.outputs),
            description=self.description, affine=True)


def _airspeed(name, airspeed_mps):
    if airspeed_mps is None:
        raise ModelError(f"model {name} needs the tunnel speed: give airspeed_mps [m/s] "
                         f"(the paper's rig ran at sidlib.hawk.AIRSPEED_MPS = "
                         f"{hawk.AIRSPEED_MPS:g} m/s)")
    try:
        V = float(airspeed_mps)
    except (TypeError, ValueError):
        V = float("nan")
    if isinstance(airspeed_mps, bool) or not (V > 0 and V < float("inf")):
        raise ModelError(f"model {name}: airspeed_mps must be a finite positive number "
                         f"of m/s, got {airspeed_mps!r}")
    return V


def _table2(axis):
    return lambda airspeed_mps: dict(hawk.TABLE2_ESTIMATES[axis])


def _heave_pitch_nominal(airspeed_mps):
    t = hawk.TABLE2_ESTIMATES["pitch"]
    # Eq. 1 reduced to the constrained Eq. 2: no heave force, z_q = V
    return {"z_w": 0.0, "z_q": airspeed_mps, "m_w": t["m_w"], "m_q": t["m_q"],
            "z_eta": 0.0, "m_eta": t["m_eta"], "tau_eta": t["tau_eta"]}


#: The rig models of Sec. V, one spec each (:class:`RigModelSpec`).
RIG_MODEL_SPECS = {
    "pitch": RigModelSpec(
        "pitch", {"w": "m/s", "q": "rad/s"}, "eta", {"theta": "rad", "q": "rad/s"},
        (("V_T", "tunnel velocity in the w kinematics", _V_BOUNDS),
         ("m_w", "pitch stiffness, dq'/dw (concise)", None),
         ("m_q", "pitch damping, dq'/dq (concise)", None),
         ("m_eta", "elevator effectiveness, dq'/deta per deg", None),
         ("tau_eta", "equivalent elevator time delay", DELAY_BOUNDS_S)),
        _build_pitch, _table2("pitch"),
        "Constrained pitch (short period) on the rig, Eq. 2."),
    "yaw": RigModelSpec(
        "yaw", {"v": "m/s", "r": "rad/s"}, "zeta", {"psi": "rad", "r": "rad/s"},
        (("V_T", "tunnel velocity in the v kinematics", _V_BOUNDS),
         ("n_v", "directional stiffness, dr'/dv (concise)", None),
         ("n_r", "yaw damping, dr'/dr (concise)", None),
         ("n_zeta", "rudder effectiveness, dr'/dzeta per deg", None),
         ("tau_zeta", "equivalent rudder time delay", DELAY_BOUNDS_S)),
        _build_yaw, _table2("yaw"), "Dutch roll on the rig, Eq. 4."),
    "roll": RigModelSpec(
        "roll", {"p": "rad/s", "phi": "rad"}, "xi", {"phi": "rad", "p": "rad/s"},
        (("l_p", "roll damping, dp'/dp", None),
         ("l_xi", "aileron effectiveness, dp'/dxi per deg", None),
         ("tau_xi", "equivalent aileron time delay", DELAY_BOUNDS_S)),
        _build_roll, _table2("roll"), "Roll subsidence on the rig, Eq. 3.",
        uses_airspeed=False),
    "heave_pitch": RigModelSpec(
        "heave_pitch", {"w": "m/s", "q": "rad/s"}, "eta",
        {"alpha": "rad", "q": "rad/s", "az": "m/s²"},
        (("z_w", "heave damping, dw'/dw (concise)", None),
         ("z_q", "dw'/dq (concise, includes the trim speed)", None),
         ("m_w", "pitch stiffness, dq'/dw (concise)", None),
         ("m_q", "pitch damping, dq'/dq (concise)", None),
         ("z_eta", "elevator heave force, dw'/deta per deg", None),
         ("m_eta", "elevator effectiveness, dq'/deta per deg", None),
         ("tau_eta", "equivalent elevator time delay", DELAY_BOUNDS_S)),
        _build_heave_pitch, _heave_pitch_nominal,
        "Heave and pitch (short period approximation), Eq. 1."),
}


def pitch_model(airspeed_mps: float | None = None) -> LinearModel:
    """Constrained pitch model of the rig (Eq. 2).

    States ``[w, q]`` (normal velocity [m/s], pitch rate [rad/s]), input
    ``eta`` (elevator, rad in, derivatives per deg), outputs ``[theta, q]``.

    Parameters
    ----------
    airspeed_mps : float, m/s
        Tunnel speed V [m/s] used in the output ``theta = w / V`` (on the rig
        alpha = theta and w = V alpha).  Fixed, unlike ``V_T``.
        Required (a ModelError without it: no default borrows the paper's
        30 m/s, :data:`sidlib.hawk.AIRSPEED_MPS`).

    Returns
    -------
    LinearModel
        Parameters ``V_T`` [m/s], ``m_w`` [1/(m·s)], ``m_q`` [1/s], ``m_eta``
        [rad/s² per deg], ``tau_eta`` [s]; nominal = Table 2 estimates.

    Notes
    -----
    ``w' = V_T q``, ``q' = m_w w + m_q q + m_eta eta(t - tau_eta)``.  The
    short period has ``wn² = -m_w V_T`` and ``2 zeta wn = -m_q``.  With
    ``theta = w / airspeed_mps`` the kinematics give
    ``theta' = (V_T / airspeed_mps) q``, which is what makes ``V_T``
    identifiable from theta and q together, as in the paper.

    Examples
    --------
    >>> import sidlib as sid
    >>> m = sid.models.pitch_model(25.0)
    >>> m.free_names
    ['V_T', 'm_w', 'm_q', 'm_eta', 'tau_eta']
    """
    return RIG_MODEL_SPECS["pitch"].model(airspeed_mps)


def yaw_model(airspeed_mps: float | None = None) -> LinearModel:
    """Dutch roll (yaw) model of the rig (Eq. 4).

    States ``[v, r]`` (sideslip velocity [m/s], yaw rate [rad/s]), input
    ``zeta`` (rudder, rad in, derivatives per deg), outputs ``[psi, r]``.

    Parameters
    ----------
    airspeed_mps : float, m/s
        Tunnel speed V [m/s] in ``psi = -v / V`` (at wings level a positive
        yaw angle is a negative sideslip, Sec. V).
        Required (a ModelError without it: no default borrows the paper's
        30 m/s, :data:`sidlib.hawk.AIRSPEED_MPS`).

    Returns
    -------
    LinearModel
        Parameters ``V_T`` [m/s], ``n_v`` [1/(m·s)], ``n_r`` [1/s],
        ``n_zeta`` [rad/s² per deg], ``tau_zeta`` [s]; nominal = Table 2.

    Notes
    -----
    ``v' = -V_T r``, ``r' = n_v v + n_r r + n_zeta zeta(t - tau_zeta)``:
    ``wn² = n_v V_T``, ``2 zeta wn = -n_r``.

    Examples
    --------
    >>> import sidlib as sid
    >>> dr = sid.models.yaw_model(25.0).modes().loc["dutch_roll"]
    >>> round(float(dr["wn_rad_s"]), 3), round(float(dr["zeta"]), 3)
    (5.191, 0.16)
    """
    return RIG_MODEL_SPECS["yaw"].model(airspeed_mps)


#: Alias: the yaw model is the dutch roll model of Eq. 4.
dutch_roll_model = yaw_model


def roll_model() -> LinearModel:
    """Roll subsidence model of the rig (Eq. 3 with phi' = p).

    States ``[p, phi]`` (roll rate [rad/s], roll angle [rad]), input ``xi``
    (aileron, rad in, derivatives per deg), outputs ``[phi, p]``.

    Returns
    -------
    LinearModel
        Parameters ``l_p`` [1/s], ``l_xi`` [rad/s² per deg], ``tau_xi`` [s];
        nominal = Table 2.  Roll time constant ``-1/l_p``.

    Examples
    --------
    >>> import sidlib as sid
    >>> round(float(sid.models.roll_model().modes().loc["roll_subsidence",
    ...                                                 "time_constant_s"]), 4)
    0.2684
    """
    return RIG_MODEL_SPECS["roll"].model()


def heave_pitch_model(airspeed_mps: float | None = None) -> LinearModel:
    """Heave and pitch (short period, 4-DOF rig) model (Eq. 1).

    States ``[w, q]``, input ``eta`` (rad in, derivatives per deg), outputs
    ``[alpha, q, az]``: ``alpha = w / V`` [rad], ``q`` [rad/s] and the normal
    acceleration perturbation ``az = w' - V q`` [m/s²] (body z down).

    Parameters
    ----------
    airspeed_mps : float, m/s
        Tunnel speed V [m/s].
        Required (a ModelError without it: no default borrows the paper's
        30 m/s, :data:`sidlib.hawk.AIRSPEED_MPS`).

    Returns
    -------
    LinearModel
        Parameters ``z_w`` [1/s], ``z_q`` [m/(s·rad)] (concise, including
        the trim speed), ``m_w``, ``m_q``, ``z_eta`` [m/s² per deg],
        ``m_eta``, ``tau_eta``.  Nominal values reduce Eq. 1 to the
        constrained Eq. 2 (``z_w = z_eta = 0``, ``z_q = V``) with Table 2's
        pitch derivatives; set ``z_w``, ``z_eta`` for a free model.

    Examples
    --------
    >>> import sidlib as sid
    >>> sid.models.heave_pitch_model(25.0).free_names
    ['z_w', 'z_q', 'm_w', 'm_q', 'z_eta', 'm_eta', 'tau_eta']
    """
    return RIG_MODEL_SPECS["heave_pitch"].model(airspeed_mps)


#: Rig model factories by name (:func:`rig_model`).
RIG_MODELS = {
    "pitch": pitch_model,
    "yaw": yaw_model,
    "dutch_roll": yaw_model,
    "roll": roll_model,
    "heave_pitch": heave_pitch_model,
}


def rig_model(name: str, **kwargs) -> LinearModel:
    """Rig model by name: ``"pitch"``, ``"yaw"`` (``"dutch_roll"``), ``"roll"``, ``"heave_pitch"``.

    Parameters
    ----------
    name : str
        Model name (the ``--model`` of the command line).
    **kwargs
        Passed to the factory: ``airspeed_mps`` [m/s], required for the
        models with an airspeed (all but roll), refused by roll.

    Returns
    -------
    LinearModel

    Raises
    ------
    ModelError
        For an unknown name, or an airspeed missing or not wanted.

    Examples
    --------
    >>> import sidlib as sid
    >>> sid.models.rig_model("roll").param_names
    ['l_p', 'l_xi', 'tau_xi']
    """
    try:
        factory = RIG_MODELS[name]
    except KeyError:
        raise ModelError(f"unknown model {name!r}; choose from "
                         f"{sorted(RIG_MODELS)}") from None
    if factory is roll_model and kwargs.pop("airspeed_mps", None) is not None:
        raise ModelError("model roll takes no airspeed_mps")      # None: nothing asked
    return factory(**kwargs)
