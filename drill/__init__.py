"""drill: the torsional drill string (1.1)/(3.2) with set-valued friction, its exact
characteristics solution, and the funnel controller (FC) -- built on :mod:`monotone`.

Helpers add their public names below, one import line per module (never rewrite this file).
"""
from .model import DrillString, Section
from .result import SimulationResult, EnergyBalance
from .funnel import Funnel, FunnelController, FunnelViolation
from . import closed_loop, presets
from .simulate import simulate
from . import friction, grid
import importlib.util as _ilu
if _ilu.find_spec(__name__ + ".characteristics") is not None:  # written by another engineer
    from . import characteristics
from . import config, sweep, studies
from . import layered
