"""Errors a model raises; the FMU layer turns them into fmi2Error with a log message."""
import math


def number_text(value) -> str:
    """The shortest of %.15g, %.16g and %.17g that reads back as the same double: what the
    native FMUs print (log.c's number_text), so both variants word a message alike."""
    try:
        x = float(value)
    except (TypeError, ValueError, OverflowError):
        return repr(value)
    if not math.isfinite(x):
        return f"{x:g}"
    for digits in (15, 16):
        text = f"{x:.{digits}g}"
        if float(text) == x:
            return text
    return f"{x:.17g}"


class ParameterError(ValueError):
    """A parameter value that makes no physical sense. Names the parameter and its value."""

    def __init__(self, name: str, value, reason: str):
        super().__init__(f"parameter {name} = {number_text(value)} is invalid: {reason}")
        self.name = name
        self.value = value


# Why parameters that each pass their rule still give no usable model (the native FMUs say
# the same, fmu.h): the parameter named is the one whose default alone makes it usable.
NOT_FINITE = "gives derived matrices or frequencies that are not finite"
SINGULAR_INERTIA = "gives an inertia matrix B0 that is singular in double precision"
# B0 counts as singular when a Cholesky pivot squared falls below this fraction of its
# largest diagonal entry: solving with it would lose about 12 of the 16 digits
SMALLEST_PIVOT = 1e-12


def non_finite_initial(name: str) -> str:
    return f"gives a non-finite initial {name}"


class StepError(RuntimeError):
    """A step that could not be taken; the state is left as it was before the step."""
