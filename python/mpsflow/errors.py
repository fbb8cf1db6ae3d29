"""The exceptions of mpsflow: everything raised on purpose is an :class:`MpsError`."""

from __future__ import annotations


class MpsError(Exception):
    """Base class of every error mpsflow raises on purpose."""


class InvalidParameterError(MpsError, ValueError):
    """A parameter or input is outside what is allowed.

    Attributes
    ----------
    name, value, allowed : str
        The parameter, the value given, and what is allowed.
    """

    def __init__(self, message: str, name: str = "", value: str = "", allowed: str = "") -> None:
        super().__init__(message)
        self.name, self.value, self.allowed = name, value, allowed


class UnstableError(MpsError, RuntimeError):
    """A run went unstable. The simulation keeps the state from before the failing step.

    Attributes
    ----------
    step : int
        The step that failed (the simulation is still at ``step - 1``).
    time : float
        The time that step would have reached [s].
    particle : int
        Index of the first particle found in trouble.
    cause : str
        What went wrong.
    """

    def __init__(self, message: str, step: int = 0, time: float = 0.0, particle: int = -1, cause: str = "") -> None:
        super().__init__(message)
        self.step, self.time, self.particle, self.cause = step, time, particle, cause


def invalid(name: str, value: object, allowed: str) -> InvalidParameterError:
    """An :class:`InvalidParameterError` with the standard message."""
    return InvalidParameterError(f"{name} = {value!r} is not allowed: {allowed}", name, repr(value), allowed)


#: Another name of :class:`UnstableError`.
SimulationUnstable = UnstableError


class CheckpointError(MpsError):
    """A checkpoint file cannot be written or read back: missing, truncated, corrupted (its
    SHA-256 checksum does not match), of another format version, or not a checkpoint at all.

    Attributes
    ----------
    path : str
        The file.
    reason : str
        What is wrong with it.
    """

    def __init__(self, path: object, reason: str) -> None:
        super().__init__(f"checkpoint {str(path)!r}: {reason}")
        self.path, self.reason = str(path), reason
