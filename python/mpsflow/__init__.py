"""mpsflow: free-surface and porous-media flow with the Moving Particle Semi-implicit method.

Quick look::

    import mpsflow as mf
    sim = mf.cases.dam_break(spacing=0.01)
    sim.run(until=0.3, progress=True)
    print(sim.surge_front())
"""

from . import cases, media, output, plots, probes, scenefile
from .errors import Cause, CheckpointError, InvalidParameterError, LostParticleWarning, MpsError, SimulationUnstable, UnstableError
from .media import Medium
from .probes import Probe, steady
from .scene import DUMMY, FLUID, INFLOW, WALL, Box, Polygon, Scene
from .scenefile import Case
from .simulation import Simulation, option_schema
from .sweep import sweep

__all__ = [
    "Box",
    "Polygon",
    "Scene",
    "Simulation",
    "Medium",
    "media",
    "cases",
    "probes",
    "steady",
    "MpsError",
    "InvalidParameterError",
    "UnstableError",
    "SimulationUnstable",
    "CheckpointError",
    "Cause",
    "LostParticleWarning",
    "FLUID",
    "WALL",
    "DUMMY",
    "INFLOW",
    "scenefile",
    "Case",
    "Probe",
    "output",
    "plots",
    "sweep",
    "option_schema",
]
__version__ = "0.1.0"
