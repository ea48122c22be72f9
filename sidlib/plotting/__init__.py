"""Figures of the paper as functions: each takes data or results, returns a Figure.

Import as ``import sidlib.plotting as splt``; ``import sidlib`` alone never
imports matplotlib.
"""

from ._base import rcParams, subplots  # noqa: F401
from .inputs import plot_inputs, plot_input_spectrum  # noqa: F401
from .rig import plot_maneuver, plot_sensor_errors  # noqa: F401
from .actuator import plot_bench_runs, plot_frequency_response, plot_rate_limit  # noqa: F401
from .transforms import plot_fourier_coefficients  # noqa: F401
from .compat import plot_compatibility  # noqa: F401
from .estimation import plot_fit, plot_residuals, plot_frequency_fit  # noqa: F401
from .campaign import plot_accuracy, plot_standard_errors  # noqa: F401

__all__ = ["rcParams", "subplots", "plot_inputs", "plot_input_spectrum", "plot_maneuver", "plot_sensor_errors", "plot_bench_runs", "plot_frequency_response", "plot_rate_limit", "plot_fourier_coefficients", "plot_compatibility", "plot_fit", "plot_residuals", "plot_frequency_fit", "plot_accuracy", "plot_standard_errors"]
