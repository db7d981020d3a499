"""Errors a model raises; the FMU layer turns them into fmi2Error with a log message."""
import math


def number_text(value) -> str:
    """The shortest of %.15g, %.16g and %.17g that reads back as the same double: what the
    native FMUs print (fmi2.c's number_text), so both variants word a message alike."""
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


class StepError(RuntimeError):
    """A step that could not be taken; the state is left as it was before the step."""
