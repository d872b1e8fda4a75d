"""monotone.evolution: the implicit Euler (Evans) scheme (2.2) for x'(t) ∈ −A_t x(t) + f(t), its
partitions, step functions and convergence studies (``scheme``, Def. 2.4), and the boundary control
systems (2.3)/(2.4) with the lifting of Lemma 2.8 and the hypotheses of Prop. 2.9 (``boundary``).
Imports monotone.operators and monotone.laws; the resolvents it needs are the operators' own."""
from __future__ import annotations

from .scheme import Partition, Trajectory, implicit_euler, ConvergenceStudy, convergence_study, observed_orders
from .boundary import BoundaryControlSystem, BoundaryTrajectory, Prop29Report, check_prop_2_9

__all__ = ["Partition", "Trajectory", "implicit_euler", "ConvergenceStudy", "convergence_study", "observed_orders",
           "BoundaryControlSystem", "BoundaryTrajectory", "Prop29Report", "check_prop_2_9"]
