"""The exception classes of ``mpsflow._core``, run by the binding once at module initialisation
(``errors.rs`` compiles this file into the extension and runs it with ``__name__`` set to
``mpsflow._core``, the classes' module; it is not a module of the package).

They are Python classes because the wheel is built for CPython's limited API (abi3, 3.9 on), where
PyO3 cannot subclass a built-in exception with a ``#[pyclass]`` (before 3.12). Each keeps its
constructor's arguments as ``args``, so that pickling (``cls(*args)``) rebuilds it, and ``str()``
is its message; the attributes are read-only properties.
"""

import operator


class MpsError(Exception):
    """Base class of every error mpsflow raises on purpose."""

    def __init__(self, *args):
        super().__init__(*args)


class _InvalidParameter(MpsError):
    """The fields of `InvalidParameterError` (which is also a `ValueError`)."""

    def __init__(self, message, name="", value="", allowed=""):
        fields = tuple("" if v is None else v for v in (name, value, allowed))
        self._message = message
        self._name, self._value, self._allowed = fields
        super().__init__(message, *fields)

    name = property(lambda self: self._name, doc="The parameter.")
    value = property(lambda self: self._value, doc="The value given.")
    allowed = property(lambda self: self._allowed, doc="What is allowed.")

    def __str__(self):
        return str(self._message)


class InvalidParameterError(_InvalidParameter, ValueError):
    """A parameter or input is outside what is allowed (also a ValueError).

    ``InvalidParameterError(message, name='', value='', allowed='')``.

    Attributes
    ----------
    name, value, allowed : str
        The parameter, the value given, and what is allowed.
    """


class _Unstable(MpsError):
    """The fields of `UnstableError` (which is also a `RuntimeError`)."""

    def __init__(self, message, step=0, time=0.0, particle=-1, cause=""):
        step, particle = operator.index(step), operator.index(particle)
        if step < 0:
            raise OverflowError(f"step = {step}: a step number ≥ 0")
        self._message, self._step, self._time, self._particle = message, step, float(time), particle
        self._cause = "" if cause is None else cause
        super().__init__(message, self._step, self._time, self._particle, self._cause)

    step = property(lambda self: self._step, doc="The step that failed (the simulation is still at ``step - 1``).")
    time = property(lambda self: self._time, doc="The time that step would have reached [s].")
    particle = property(lambda self: self._particle, doc="Index of the particle the failure is about.")
    cause = property(lambda self: self._cause, doc="What went wrong: a :class:`Cause`.")
    kind = property(
        lambda self: self._cause.kind if hasattr(self._cause, "kind") else None,
        doc="The cause's short name (``cause.kind``; None if the cause has none).",
    )

    def __str__(self):
        return str(self._message)


class UnstableError(_Unstable, RuntimeError):
    """A run went unstable (also a RuntimeError). The simulation keeps the state from before the failing step.

    ``UnstableError(message, step=0, time=0.0, particle=-1, cause='')``.

    Attributes
    ----------
    step : int
        The step that failed (the simulation is still at ``step - 1``).
    time : float
        The time that step would have reached [s].
    particle : int
        Index of the particle the failure is about (for a failed pressure solve: the particle of the
        unknown the solver names, else of the first unknown).
    cause : Cause
        What went wrong, a typed value: ``cause.kind`` is one of ``'non_finite'``, ``'too_fast'``,
        ``'courant'``, ``'through_wall'``, ``'out_of_domain'``, ``'solver'``; the variant's fields are
        attributes (``cause.speed``, ``cause.limit``, ``cause.solver``, ...) and ``cause.fields``;
        ``str(cause)`` is the message (see :class:`mpsflow._core.Cause`).
    kind : str
        ``cause.kind``.
    """


class CheckpointError(MpsError):
    """A checkpoint file cannot be written or read back: missing, truncated, corrupted (its SHA-256
    checksum does not match), of another format version, or not a checkpoint at all.

    Attributes
    ----------
    path : str
        The file.
    reason : str
        What is wrong with it.
    """

    def __init__(self, path, reason):
        if not isinstance(reason, str):
            raise TypeError(f"reason: a str, not {type(reason).__name__}")
        self._path, self._reason = str(path), reason
        self._message = f"checkpoint {self._path!r}: {reason}"
        super().__init__(self._path, reason)

    path = property(lambda self: self._path, doc="The file.")
    reason = property(lambda self: self._reason, doc="What is wrong with it.")

    def __str__(self):
        return self._message
