"""monotone.laws: scalar laws F: R ⇉ R (maximal monotone graphs) and the Nemytskii operator (3.1) that
applies them pointwise — the extension interface :class:`ScalarLaw` / :class:`SmoothLaw` (``scalar``),
smooth laws (``smooth``), the closed-form set-valued laws Coulomb, Saturation, DeadZone, NormalCone,
Relay, Zero (``piecewise``) and :class:`Nemytskii` (``nemytskii``).  Imports monotone.operators."""
from __future__ import annotations

from .scalar import ScalarLaw, SmoothLaw, MissingHookError, SlowPathWarning, check_step, law_parameter, batch_laws
from .smooth import MonotoneFunction, FunnelBarrier, barrier, barrier_derivative, barrier_equation
from .piecewise import Coulomb, Saturation, DeadZone, NormalCone, Relay, Zero
from .nemytskii import Nemytskii

__all__ = ["ScalarLaw", "SmoothLaw", "MissingHookError", "SlowPathWarning", "check_step", "law_parameter",
           "batch_laws", "MonotoneFunction", "FunnelBarrier", "barrier", "barrier_derivative", "barrier_equation",
           "Coulomb", "Saturation", "DeadZone", "NormalCone", "Relay", "Zero", "Nemytskii"]
