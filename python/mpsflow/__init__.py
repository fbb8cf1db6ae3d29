"""mpsflow: free-surface and porous-media flow with the Moving Particle Semi-implicit method.

Quick look::

    import mpsflow as mf
    sim = mf.cases.dam_break(spacing=0.01)
    sim.run(until=0.3, progress=True)
    print(sim.surge_front())
"""

from . import media
from .errors import CheckpointError, InvalidParameterError, MpsError, SimulationUnstable, UnstableError
from .media import Medium
from .scene import DUMMY, FLUID, INFLOW, WALL, Box, Polygon, Scene
from .simulation import Simulation
from . import cases

__all__ = [
    "Box", "Polygon", "Scene", "Simulation", "Medium", "media", "cases",
    "MpsError", "InvalidParameterError", "UnstableError", "SimulationUnstable", "CheckpointError",
    "FLUID", "WALL", "DUMMY", "INFLOW",
]
__version__ = "0.1.0"
