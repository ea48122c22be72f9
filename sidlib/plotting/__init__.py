"""Figures of the paper as functions: each takes data or results, returns a Figure.

Import as ``import sidlib.plotting as splt``; ``import sidlib`` alone never
imports matplotlib.

=============================  ============  ====================================
function                       module        figure
=============================  ============  ====================================
plot_inputs                    inputs        input time histories
plot_input_spectrum            inputs        input energy spectra (Fig. 4)
plot_maneuver                  rig           a maneuver's signals
plot_sensor_errors             rig           IMU error model
plot_overlay                   rig           one signal of several maneuvers
plot_bench_runs                actuator      servo bench runs
plot_frequency_response        actuator      servo frequency response (Eq. 13)
plot_rate_limit                actuator      servo rate limit
plot_fourier_coefficients      transforms    Fourier sine coefficients (Fig. 6)
plot_compatibility             compat        reconstructed attitudes (Figs. 7-9)
plot_fit                       estimation    measured and identified (Fig. 10)
plot_residuals                 estimation    residuals and spectra (Fig. 11)
plot_frequency_fit             estimation    transforms on the band
plot_validation                validation    prediction (Figs. 12-13)
plot_standard_errors           campaign      reported errors vs Monte Carlo scatter
plot_accuracy                  campaign      accuracy across a sweep
=============================  ============  ====================================

Each figure module is loaded when one of its functions is first asked for
(as scipy loads its subpackages), so that a result's ``plot()`` hook, which
imports just its own figure module, does not import every stage of the
pipeline with it.
"""

from importlib import import_module as _import_module

from ._base import rcParams, subplots  # noqa: F401

_WHERE = {
    "plot_inputs": "inputs", "plot_input_spectrum": "inputs",
    "plot_maneuver": "rig", "plot_sensor_errors": "rig", "plot_overlay": "rig",
    "plot_bench_runs": "actuator", "plot_frequency_response": "actuator",
    "plot_rate_limit": "actuator",
    "plot_fourier_coefficients": "transforms",
    "plot_compatibility": "compat",
    "plot_fit": "estimation", "plot_residuals": "estimation", "plot_frequency_fit": "estimation",
    "plot_validation": "validation",
    "plot_standard_errors": "campaign", "plot_accuracy": "campaign",
}
_MODULES = sorted(set(_WHERE.values()))


def __getattr__(name):
    if name in _WHERE:
        return getattr(_import_module(f".{_WHERE[name]}", __name__), name)
    if name in _MODULES:
        return _import_module(f".{name}", __name__)
    raise AttributeError(f"module 'sidlib.plotting' has no attribute {name!r}")


def __dir__():
    return sorted(set(globals()) | set(_WHERE) | set(_MODULES))


__all__ = ["rcParams", "subplots", *_WHERE]
