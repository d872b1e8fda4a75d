"""drill: the torsional drill string (1.1)/(3.2) with set-valued friction, its exact
characteristics solution, and the funnel controller (FC) -- built on :mod:`monotone`.

The names a user needs are here: the model (:class:`DrillString`, :class:`Section`), the
simulator (:func:`simulate`) and its result, the funnel (:class:`Funnel`,
:class:`FunnelController`); the modules :mod:`friction`, :mod:`grid`, :mod:`characteristics`,
:mod:`closed_loop`, :mod:`presets`, :mod:`config`, :mod:`sweep` and :mod:`studies` are
importable as attributes.
"""
from . import characteristics, closed_loop, config, friction, grid, presets, studies, sweep
from .funnel import Funnel, FunnelController, FunnelViolation
from .model import DrillString, Section
from .result import EnergyBalance, SimulationResult
from .simulate import simulate

__all__ = ["DrillString", "Section", "SimulationResult", "EnergyBalance", "Funnel", "FunnelController",
           "FunnelViolation", "simulate", "characteristics", "closed_loop", "config", "friction", "grid",
           "presets", "studies", "sweep"]
