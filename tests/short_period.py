"""A generic aircraft's short period for the tests of user records (no Hawk value in it).

States alpha [rad] and q [rad/s], elevator de [rad]; :data:`SP_TOML` is the model file a
user writes for it, :data:`TRUTH` the values the records are simulated with.
"""

import numpy as np
from scipy import signal

TRUTH = {"Za": -1.2, "Ma": -9.0, "Mq": -2.5, "Mde": -12.0, "Zde": -0.15}

SP_TOML = """name = "short_period"
kind = "state_space"
inputs = ["de"]
outputs = ["alpha", "q"]
states = ["alpha", "q"]
A = [["Za", 1.0], ["Ma", "Mq"]]
B = [["Zde"], ["Mde"]]
C = [[1, 0], [0, 1]]
[start]
Za = -1.0
Ma = -5.0
Mq = -1.0
Mde = -5.0
Zde = 0.0
"""


def response(t, de):
    """The states (alpha, q) for the elevator ``de`` [rad] at times ``t`` [s]: (N, 2)."""
    A = [[TRUTH["Za"], 1.0], [TRUTH["Ma"], TRUTH["Mq"]]]
    B = [[TRUTH["Zde"]], [TRUTH["Mde"]]]
    return signal.lsim((A, B, np.eye(2), np.zeros((2, 1))), de, t)[1]


def noisy_record(t, de, y, seed=0, **meta):
    """A generic record (Maneuver) of the elevator ``de`` [rad] and the states ``y`` (N, 2),
    alpha and q with white noise of 5e-4 rad and 1e-3 rad/s; ``meta`` goes to the sidecar."""
    import sidlib as sid
    rng = np.random.default_rng(seed)
    cols = {"de": de, "alpha": y[:, 0] + rng.normal(0, 5e-4, t.size),
            "q": y[:, 1] + rng.normal(0, 1e-3, t.size)}
    return sid.Maneuver.from_arrays(t, cols, inputs=["de"], outputs=["alpha", "q"],
                                    units={"de": "rad", "alpha": "rad", "q": "rad/s"}, **meta)
