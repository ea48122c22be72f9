"""Exceptions and warnings raised by sidlib.

Every error that a user can cause (a bad file, a bad argument, a model that
cannot be identified from the data) is a subclass of :class:`SidlibError`, so
the command line can turn it into a one-line message and exit status 2 while
real bugs still show a traceback.
"""

__all__ = [
    "SidlibError",
    "ManeuverError",
    "InputError",
    "ModelError",
    "EstimationError",
    "IdentifiabilityError",
    "ConvergenceWarning",
    "SaturationWarning",
    "IdentifiabilityWarning",
    "FitWarning",
    "ActuatorLimitWarning",
    "CompatibilityWarning",
    "PaperValueWarning",
    "RecordWarning",
    "InputWarning",
]


class SidlibError(Exception):
    """Base class of every user-facing sidlib error."""


class ManeuverError(SidlibError, ValueError):
    """A maneuver file or record that cannot be used.

    Parameters
    ----------
    message : str
        What is wrong, in one line.
    file : str or path-like, optional
        The file the problem was found in.
    column : str, optional
        The column (CSV header name or JSON key) at fault.
    row : int, optional
        The 1-based data row (the header is row 0), as a spreadsheet shows it
        less one, so ``row=1`` is the first sample.

    Examples
    --------
    >>> str(ManeuverError("not a number", file="a.csv", column="q", row=3))
    'a.csv: column q, row 3: not a number'
    """

    def __init__(self, message, *, file=None, column=None, row=None):
        self.message = str(message)
        self.file = None if file is None else str(file)
        self.column = column
        self.row = row
        super().__init__(self.__str__())

    def __str__(self):
        where = []
        if self.column is not None:
            where.append(f"column {self.column}")
        if self.row is not None:
            where.append(f"row {self.row}")
        prefix = f"{self.file}: " if self.file else ""
        loc = ", ".join(where)
        return f"{prefix}{loc + ': ' if loc else ''}{self.message}"


class InputError(SidlibError, ValueError):
    """A bad argument to a design or analysis function (shape, band, scale ...)."""


class ModelError(SidlibError, ValueError):
    """A model definition or parameter vector that is inconsistent."""


class EstimationError(SidlibError, ValueError):
    """An estimation problem that cannot be set up or solved as asked."""


class IdentifiabilityError(EstimationError):
    """Parameters that the data cannot separate (singular information matrix).

    Attributes
    ----------
    params : list of str
        The parameters responsible.
    """

    def __init__(self, message, params=()):
        self.params = list(params)
        super().__init__(message)


class ConvergenceWarning(UserWarning):
    """An iterative estimator stopped before its convergence test was met."""


class SaturationWarning(UserWarning):
    """A sensor record contains samples at the sensor's range limit."""


class IdentifiabilityWarning(UserWarning):
    """Parameters are highly correlated or nearly unidentifiable."""


class FitWarning(UserWarning):
    """A fitted model explains little of an output (R² below the threshold).

    See :data:`sidlib.estimation.common.MIN_R_SQUARED`.
    """


class ActuatorLimitWarning(UserWarning):
    """Commands drive an actuator beyond its position or rate limit."""


class PaperValueWarning(UserWarning):
    """A value of the paper's Hawk enters a fit of a record that is not the paper's.

    A rig model's parameters start at the paper's Table 2 estimates; one
    left out of ``free`` stays there, in an answer about another aircraft.
    """


class RecordWarning(UserWarning):
    """A record breaks an assumption of the method fitting it.

    For example, a frequency-domain fit of a record that does not end at
    rest: the finite Fourier transform's end terms, which its model leaves
    out, then bias the estimates beyond their standard errors.
    """


class InputWarning(UserWarning):
    """A designed input that is not all it was asked to be.

    For example a multistep or a sweep cut off by the end of its sample
    times, or a multisine whose band starts below the record's 1/T.
    """


class CompatibilityWarning(UserWarning):
    """A gyro correction is incomplete or biased.

    It does not cover a gyro that is being fitted, or the compatibility
    check's linear (small-angle) kinematics bias its estimates
    (:mod:`sidlib.compat`).
    """
