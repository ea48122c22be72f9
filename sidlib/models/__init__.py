"""Models: linear state space with delays, the rig models, nonlinear models.

One package for every model sidlib simulates or fits, and the one place where
linear systems are discretised:

linear      :class:`Parameter`, :class:`LinearModel` (Eqs. 14-15: named
            parameters, one delay per input, control derivatives per deg),
            :func:`delay_inputs`, :func:`transfer_function_model`
discrete    exact zero- and first-order-hold discretisation
            (:func:`discretise`, :func:`discretise_noise`), propagation
            (:func:`propagate`, :func:`simulate_states`), the batched
            simulator (:func:`simulate_linear_batch`), used by the models, the
            virtual rig, the servo and the time-domain estimator, and the
            modal outputs of a fit's time response (:func:`modal_outputs`)
rigmodels   the rig models of Sec. V, table-driven (:data:`RIG_MODEL_SPECS`):
            :func:`pitch_model` (Eq. 2), :func:`yaw_model` (Eq. 4),
            :func:`roll_model` (Eq. 3), :func:`heave_pitch_model` (Eq. 1),
            :func:`rig_model`, :data:`RIG_MODELS`, :data:`PARAMETER_UNITS`
nonlinear   :class:`NonlinearModel` (user-written ``f``, ``h`` in numpy),
            :func:`rk4_simulate` and its helpers, :func:`longitudinal_model`

Everything listed is importable from ``sidlib.models`` directly.  The
paper's numbers (Table 2 truth, standard errors, empirical values) are in
:mod:`sidlib.hawk`.

Examples
--------
>>> import sidlib as sid
>>> m = sid.models.pitch_model(30.0)
>>> round(float(m.modes().loc["short_period", "wn_rad_s"]), 3)
7.209
"""

from . import discrete, linear, nonlinear, rigmodels
from .discrete import *  # noqa: F401,F403
from .linear import *  # noqa: F401,F403
from .nonlinear import *  # noqa: F401,F403
from .rigmodels import *  # noqa: F401,F403

__all__ = (discrete.__all__ + linear.__all__ + rigmodels.__all__ + nonlinear.__all__)
