"""drill: the torsional drill string (1.1)/(3.2) with set-valued friction, its exact
characteristics solution, and the funnel controller (FC) -- built on :mod:`monotone`.

The names a user needs are here: the model (:class:`DrillString`, :class:`Section`), the
simulator (:func:`simulate`) and its result, the funnel (:class:`Funnel`,
:class:`FunnelController`) and the industrial controllers (:class:`PI`, :class:`SoftTorque`,
:class:`ZTorque`, :mod:`controllers`); the modules :mod:`friction`, :mod:`grid`, :mod:`characteristics`,
:mod:`closed_loop`, :mod:`presets`, :mod:`config`, :mod:`sweep` and :mod:`studies` are
importable as attributes.

Every name is loaded on first use (PEP 562 module ``__getattr__``): ``import drill`` costs
nothing, ``drill.DrillString`` imports :mod:`drill.model.drill_string` (and with it numpy,
scipy and :mod:`monotone`) when it is first touched, so ``drill --help`` does not pay for the solvers.
``drill.simulate`` is the function (its module is :mod:`drill.simulation`); ``drill.friction``,
``drill.characteristics`` and ``drill.controllers`` are the modules of :mod:`drill.model`,
:mod:`drill.numerics` and :mod:`drill.control` themselves, however they are reached.
"""
from __future__ import annotations

import importlib
from typing import TYPE_CHECKING, Any

#: public name -> the module that defines it
_NAMES = {"DrillString": "drill.model.drill_string", "Section": "drill.model.drill_string",
          "SimulationResult": "drill.result", "EnergyBalance": "drill.result",
          "Funnel": "drill.control.funnel", "FunnelController": "drill.control.funnel",
          "FunnelViolation": "drill.control.funnel", "simulate": "drill.simulation",
          "PI": "drill.control.controllers", "SoftTorque": "drill.control.controllers",
          "ZTorque": "drill.control.controllers"}
#: modules that are public attributes of the package
_MODULES = {"characteristics": "drill.numerics.characteristics", "closed_loop": "drill.control.closed_loop",
            "config": "drill.studies.config", "friction": "drill.model.friction", "grid": "drill.numerics.grid",
            "presets": "drill.presets", "studies": "drill.studies", "sweep": "drill.studies.sweep",
            "controllers": "drill.control.controllers"}

__all__ = ["DrillString", "Section", "SimulationResult", "EnergyBalance", "Funnel", "FunnelController",
           "FunnelViolation", "PI", "SoftTorque", "ZTorque", "simulate", "controllers", "characteristics", "closed_loop", "config", "friction", "grid",
           "presets", "studies", "sweep"]

if TYPE_CHECKING:  # pragma: no cover - for type checkers and IDEs only
    from drill import presets, studies
    from drill.control import closed_loop
    from drill.control import controllers
    from drill.control.controllers import PI, SoftTorque, ZTorque
    from drill.control.funnel import Funnel, FunnelController, FunnelViolation
    from drill.model import friction
    from drill.model.drill_string import DrillString, Section
    from drill.numerics import characteristics, grid
    from drill.result import EnergyBalance, SimulationResult
    from drill.simulation import simulate
    from drill.studies import config, sweep


def _version() -> str:
    """The installed version of the ``drillfunnel`` distribution, which ships drill and monotone:
    ``monotone.__version__`` is its one home ("0+unknown" when the sources run uninstalled)."""
    from monotone import __version__

    return __version__


def __getattr__(name: str) -> Any:
    if name == "__version__":
        value = _version()
    elif name in _NAMES:
        value = getattr(importlib.import_module(_NAMES[name]), name)
    elif name in _MODULES:
        value = importlib.import_module(_MODULES[name])
    else:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(__all__))

