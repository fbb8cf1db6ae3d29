"""The exceptions of mpsflow: everything raised on purpose is an :class:`MpsError`.

The classes are made by the extension (``mpsflow._core``) from the engine's error type and
published here:

* :class:`MpsError` — the base class.
* :class:`InvalidParameterError` — also a ``ValueError``; ``.name``, ``.value``, ``.allowed``.
* :class:`UnstableError` (alias :data:`SimulationUnstable`) — also a ``RuntimeError``; ``.step``,
  ``.time``, ``.particle``, ``.cause`` (a :class:`Cause`) and ``.kind`` (``cause.kind``).
* :class:`CheckpointError` — ``CheckpointError(path, reason)``; ``.path``, ``.reason``.
* :class:`Cause` — why a run went unstable: ``cause.kind`` is ``"non_finite"``, ``"too_fast"``,
  ``"courant"``, ``"through_wall"``, ``"out_of_domain"`` or ``"solver"``, the variant's fields are
  attributes (``cause.speed``) and ``cause.fields``, and ``str(cause)`` is the message.

And one warning, :class:`LostParticleWarning`: water left the domain and was removed (counted in
:attr:`Simulation.lost <mpsflow.Simulation.lost>`).

Each keeps its constructor's arguments as ``args``, so it pickles (dask sends exceptions between
processes); ``str(e)`` is its message.
"""

from __future__ import annotations

from ._core import Cause, CheckpointError, InvalidParameterError, MpsError, UnstableError

__all__ = [
    "MpsError",
    "InvalidParameterError",
    "UnstableError",
    "SimulationUnstable",
    "CheckpointError",
    "Cause",
    "LostParticleWarning",
    "invalid",
]


def invalid(name: str, value: object, allowed: str) -> InvalidParameterError:
    """An :class:`InvalidParameterError` with the standard message."""
    return InvalidParameterError(f"{name} = {value!r} is not allowed: {allowed}", name, repr(value), allowed)


#: Another name of :class:`UnstableError`.
SimulationUnstable = UnstableError


class LostParticleWarning(UserWarning):
    """Water particles left the domain (over the top of an open tank, off the end of an apron)
    and were removed from the run, which goes on: :attr:`Simulation.lost
    <mpsflow.Simulation.lost>` counts them. Given once per simulation, at the first loss; the
    option ``lost_particles="error"`` stops the run instead (an :class:`UnstableError` with the
    cause ``"out_of_domain"``)."""
