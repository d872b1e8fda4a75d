"""drill: the torsional drill string (1.1)/(3.2) with set-valued friction, its exact
characteristics solution, and the funnel controller (FC) -- built on :mod:`monotone`.

The names a user needs are here: the model (:class:`DrillString`, :class:`Section`), the
simulator (:func:`simulate`) and its result, the funnel (:class:`Funnel`,
:class:`FunnelController`) and the industrial controllers (:class:`PI`, :class:`SoftTorque`,
:class:`ZTorque`, :mod:`controllers`); the modules :mod:`friction`, :mod:`grid`, :mod:`characteristics`,
:mod:`closed_loop`, :mod:`presets`, :mod:`config`, :mod:`sweep` and :mod:`studies` are
importable as attributes.
"""
from drill import presets, studies
from drill.numerics import characteristics
from drill.control import closed_loop
from drill import controllers
from drill.studies import config
from drill.model import friction
from drill.numerics import grid
from drill.studies import sweep
from drill.control.funnel import Funnel, FunnelController, FunnelViolation
from drill.control.controllers import PI, SoftTorque, ZTorque
from drill.model.drill_string import DrillString, Section
from drill.result import EnergyBalance, SimulationResult
from drill.simulate import simulate

__all__ = ["DrillString", "Section", "SimulationResult", "EnergyBalance", "Funnel", "FunnelController",
           "FunnelViolation", "PI", "SoftTorque", "ZTorque", "simulate", "controllers", "characteristics", "closed_loop", "config", "friction", "grid",
           "presets", "studies", "sweep"]
