"""Errors a model raises; the FMU layer turns them into fmi2Error with a log message."""


class ParameterError(ValueError):
    """A parameter value that makes no physical sense. Names the parameter and its value."""

    def __init__(self, name: str, value, reason: str):
        super().__init__(f"parameter {name} = {value!r} is invalid: {reason}")
        self.name = name
        self.value = value


class StepError(RuntimeError):
    """A step that could not be taken; the state is left as it was before the step."""


def require_finite(name: str, value: float) -> None:
    if not (value == value and abs(value) != float("inf")):
        raise ParameterError(name, value, "must be a finite number")


def require_positive(name: str, value: float) -> None:
    require_finite(name, value)
    if value <= 0.0:
        raise ParameterError(name, value, "must be positive")


def require_non_negative(name: str, value: float) -> None:
    require_finite(name, value)
    if value < 0.0:
        raise ParameterError(name, value, "must not be negative")


def require_efficiency(name: str, value: float) -> None:
    require_finite(name, value)
    if not 0.0 < value <= 1.0:
        raise ParameterError(name, value, "an efficiency must lie in (0, 1]")
