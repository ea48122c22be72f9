"""sidlib: aircraft system identification from dynamic test data.

Import convention: ``import sidlib as sid``.

Pipeline stages, one module each
--------------------------------
hawk         the paper's numbers: Tables 1-2, Eq. 13 servo, rig, tunnel, IMU
io           maneuver files (CSV + JSON sidecar): read, validate, write
datasets     the campaigns shipped in ``data/``
scaling      dynamic scaling laws and similarity parameters (Sec. IV)
inputs       multistep inputs, sweeps, multisines, energy spectra (Sec. VI.A)
models       linear (with delays), rig (Sec. V) and nonlinear models; discretisation
modelfile    a user's own model: MODEL.toml or file.py:factory, and back
actuator     servo model and its limits (Eq. 13)
bench        the servo's bench tests: sweeps, frequency response, fit, rate limit
imu          the rig's IMU: gyro errors (Eq. 12), noise, quantisation, attitude filter
rig          the virtual wind-tunnel rig: dynamics, vibration, turbulence, campaigns
transforms   finite Fourier transforms on a band, Fourier smoothing (Sec. VI.C)
compat       data compatibility check of gyros and attitudes (Sec. VI.B)
estimation   equation error and output error, frequency and time domain
validation   prediction of other maneuvers with an identified model (Figs. 12-13)
results      result types: estimates, standard errors, correlations, summaries
plotting     the paper's figures as functions returning matplotlib Figures
cli          the ``sidlib`` command line
"""

from importlib import import_module as _import_module

__version__ = "0.1.0"

_SUBMODULES = (
    "exceptions", "hawk", "io", "datasets", "scaling", "inputs", "models", "modelfile",
    "actuator", "bench", "imu", "rig", "transforms", "compat", "estimation", "validation", "results", "book",
)

from .exceptions import *  # noqa: F401,F403,E402
from .io import Maneuver, read_maneuver, write_maneuver  # noqa: F401,E402


def __getattr__(name):
    # Stage modules load on first use so that ``import sidlib`` stays light.
    if name in _SUBMODULES or name == "plotting":
        return _import_module(f".{name}", __name__)
    if name == "estimate":
        return _import_module(".estimation", __name__).estimate
    raise AttributeError(f"module 'sidlib' has no attribute {name!r}")


__all__ = ["Maneuver", "read_maneuver", "write_maneuver", "estimate", *_SUBMODULES, "plotting"]
