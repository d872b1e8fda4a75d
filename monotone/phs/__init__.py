"""monotone.phs: declarative linear 1-D port-Hamiltonian systems with monotone ports (issue 27).

Describe the PDE (:class:`PortHamiltonianSystem`: P₁, P₀, H, ports at both ends, distributed
relations), discretise it structure-preservingly (:class:`StaggeredPHS`: exact discrete power
balance, the lifted :class:`monotone.BoundaryControlSystem` of §2.2), and step it
(:class:`PHSStepper`: the θ-scheme, one banded inclusion per step, the energy balance recorded
at every step).  Examples: :mod:`monotone.phs.examples`.  Docs: docs/phs_*.md.
"""
from .description import (Capacitor, Effort, Flow, LinearPort, PortHamiltonianSystem, Relation, BoundaryFormReport,
                          check_boundary_form, piecewise_constant)
from .discretise import StaggeredPHS
from .scheme import PHSStepper, PHSTrajectory, simulate

__all__ = ["PortHamiltonianSystem", "Effort", "Flow", "Relation", "Capacitor", "LinearPort", "piecewise_constant",
           "check_boundary_form", "BoundaryFormReport", "StaggeredPHS", "PHSStepper", "PHSTrajectory", "simulate"]
