"""Type stubs of the Rust extension ``mpsflow._core`` (the engine; use :class:`mpsflow.Simulation`)."""

from typing import Any, Optional, Sequence, Union

import numpy as np
import numpy.typing as npt

class Simulation:
    """The engine: one scene with fixed parameters. Arrays in and out are copies."""

    def __init__(
        self,
        dim: int,
        spacing: float,
        positions: npt.NDArray[np.float64],
        kinds: npt.NDArray[np.uint8],
        domain_lo: Sequence[float],
        domain_hi: Sequence[float],
        periodic: Sequence[bool],
        solids: npt.NDArray[np.float64],
        free_surface: bool,
        dt: float,
        media: Sequence[tuple[float, float, float, float]] = ...,
        zones: Sequence[tuple[str, Sequence[float], int]] = ...,
        inflow: Optional[tuple[str, Sequence[float]]] = ...,
        outflow: Optional[tuple[int, float, float]] = ...,
        packing: Optional[tuple[float, float]] = ...,
        **options: Any,
    ) -> None: ...
    def step(self, n: int) -> None:
        """Advances ``n`` steps with the GIL released; Ctrl-C stops between steps."""
    @property
    def dim(self) -> int: ...
    @property
    def time(self) -> float: ...
    @property
    def steps(self) -> int: ...
    @property
    def dt(self) -> float: ...
    @property
    def spacing(self) -> float: ...
    @property
    def positions(self) -> npt.NDArray[np.float64]: ...
    @property
    def velocities(self) -> npt.NDArray[np.float64]: ...
    @property
    def pressure(self) -> npt.NDArray[np.float64]: ...
    @property
    def kind(self) -> npt.NDArray[np.uint8]: ...
    @property
    def number_density(self) -> npt.NDArray[np.float64]: ...
    @property
    def porosity(self) -> npt.NDArray[np.float64]: ...
    @property
    def on_surface(self) -> npt.NDArray[np.bool_]: ...
    @property
    def effects(self) -> list[str]: ...
    @property
    def parameters(self) -> dict[str, Any]: ...
    @property
    def kernel(self) -> dict[str, float]: ...
    @property
    def solver_stats(self) -> dict[str, float]: ...
    @property
    def phase_times(self) -> dict[str, float]: ...
    @property
    def effect_times(self) -> dict[str, float]: ...
    def advance_to(self, end: float) -> None: ...
    @property
    def open_boundary_counts(self) -> tuple[int, int]: ...
    @property
    def absorbed_at_inflow(self) -> int: ...
    def velocity_profile(
        self, position: float, axis: int, width: float, across: int, bin: float
    ) -> tuple[npt.NDArray[np.float64], npt.NDArray[np.float64], npt.NDArray[np.uint64]]: ...
    def mean_velocity(self, position: float, axis: int, width: float) -> Optional[float]: ...
    def surge_front(self, axis: int) -> Optional[float]: ...
    def state(self) -> dict[str, Any]:
        """The state that carries over between steps (arrays and numbers), for checkpoints."""
    def restore(self, state: dict[str, Any]) -> None:
        """Puts back a ``state()`` of a simulation of the same scene and parameters."""

def build_particles(
    dim: int,
    spacing: float,
    layers: int,
    shapes: list[tuple[str, list[float], list[float]]],
    periodic: list[Optional[tuple[float, float]]],
    domain: Optional[tuple[list[float], list[float]]] = None,
    packing: str = "square",
) -> tuple[
    npt.NDArray[np.float64], npt.NDArray[np.uint8], list[float], list[float], npt.NDArray[np.float64],
    Optional[tuple[float, float]],
]:
    """Particles of a scene built from shapes ('water', 'solid', 'tank', 'open_tank') on the square or
    hexagonal lattice; the last item is the hexagonal lattice's spacings (a, b), or None."""

# --- exceptions (made by the binding from the engine's error type; see mpsflow.errors) ---

class MpsError(Exception):
    """Base class of every error mpsflow raises on purpose."""

class _InvalidParameter(MpsError):
    def __init__(self, message: object, name: object = "", value: object = "", allowed: object = "") -> None: ...
    @property
    def name(self) -> Any: ...
    @property
    def value(self) -> Any: ...
    @property
    def allowed(self) -> Any: ...

class InvalidParameterError(_InvalidParameter, ValueError):
    """A parameter or input is outside what is allowed (also a ValueError)."""

class Cause:
    """Why a run went unstable: ``kind``, the variant's fields (attributes and ``fields``);
    ``str()`` is the message."""

    def __init__(self, kind: str, message: str, fields: Optional[dict[str, Union[int, float, str, None]]] = None) -> None: ...
    @property
    def kind(self) -> str: ...
    @property
    def fields(self) -> dict[str, Union[int, float, str, None]]: ...
    def __getattr__(self, name: str) -> Union[int, float, str, None]: ...

class _Unstable(MpsError):
    def __init__(self, message: object, step: int = 0, time: float = 0.0, particle: int = -1, cause: object = "") -> None: ...
    @property
    def step(self) -> int: ...
    @property
    def time(self) -> float: ...
    @property
    def particle(self) -> int: ...
    @property
    def cause(self) -> Any:
        """A :class:`Cause` (for errors raised by the engine)."""
    @property
    def kind(self) -> Optional[str]: ...

class UnstableError(_Unstable, RuntimeError):
    """A run went unstable (also a RuntimeError); the simulation keeps the state before the failing step."""

class CheckpointError(MpsError):
    """A checkpoint file cannot be written or read back."""

    def __init__(self, path: object, reason: str) -> None: ...
    @property
    def path(self) -> str: ...
    @property
    def reason(self) -> str: ...
