"""drill.model: the physics of the drill string (1.1)/(3.2): :mod:`drill.model.drill_string` (the string, its
sections and validation) and :mod:`drill.model.friction` (the friction laws)."""
from drill.model.drill_string import DrillString, Section

__all__ = ["DrillString", "Section"]
