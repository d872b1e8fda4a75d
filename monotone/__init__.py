"""monotone: relations, maximal monotone operators, resolvents, implicit-Euler (Evans) schemes
and Fattorini lifting of boundary inputs -- the abstract layer of Berger, Govindaraj, Mitra and
Reis, *Analysis and funnel control for nonlinear drill strings*, §2.

Layers, each importing only those below it::

    monotone.phs          declarative port-Hamiltonian systems with monotone ports (issue 27)
    monotone.evolution    the implicit Euler scheme (2.2), boundary control systems (2.3), Prop. 2.9
    monotone.solvers      resolvents that need a solver: the banded engine, clarabel, splitting, resolve_sum
    monotone.laws         scalar laws (ScalarLaw, SmoothLaw, Coulomb, ...) and the Nemytskii operator (3.1)
    monotone.operators    spaces, convex sets, relations, maximal monotone operators, Linear, ResolventResult
    numbers, errors, roots   the foundation: number validation, SolverFailure, the scalar root finder

``monotone.checks`` (the checks any user can run on their own operator) and ``monotone.demo`` stand
beside them.  Every name below is importable from here (``import monotone as mt``) and from its
subpackage.  A new scalar law is one subclass of :class:`ScalarLaw` or :class:`SmoothLaw` (see the
recipe in ``ScalarLaw``'s docstring).
"""
from __future__ import annotations

from importlib.metadata import PackageNotFoundError as _NotFound, version as _dist_version

try:  # the version of the distribution that ships monotone and drill (pyproject.toml, the one home)
    __version__ = _dist_version("drillfunnel")
except _NotFound:  # the sources run without being installed
    __version__ = "0+unknown"

from .errors import SolverFailure, NonFiniteError, ConvergenceError
from .roots import scalar_root, bracketed_roots
from .operators import (Space, ProductSpace, as_space, ConvexSet, Point, Interval, Box, ProductSet, EmptySet,
                        Relation, Function, GraphRelation, FiniteSet, set_sum, set_scale, set_translate,
                        InverseRelation, ScaledRelation, RelationSum, ProductRelation, ResolventResult,
                        check_lambda, MaximalMonotone, ZeroOperator, Product, Translate, Scaled, Inverse, Sum,
                        cartesian, Linear, Subdifferential)
from .laws import (ScalarLaw, SmoothLaw, MissingHookError, MonotoneFunction, FunnelBarrier, Coulomb, Saturation,
                   DeadZone, NormalCone, Relay, Zero, Nemytskii)
from .solvers import (ConicBuilder, ConicResolvent, prox_clarabel, TwoBlockStructure, two_block_structure,
                      SplittingResolvent, resolve_sum, BandedInclusion, BandedResolvent)
from .evolution import (Partition, Trajectory, implicit_euler, ConvergenceStudy, convergence_study,
                        BoundaryControlSystem, BoundaryTrajectory, Prop29Report, check_prop_2_9, observed_orders)
from .checks import (CheckResult, CheckFailed, check_monotone, check_firmly_nonexpansive,
                     check_resolvent_inclusion, dot_test, check_minty, check_lemma_2_7)

__all__ = ["SolverFailure", "NonFiniteError", "ConvergenceError", "scalar_root", "bracketed_roots", "Space",
           "ProductSpace", "as_space", "ConvexSet", "Point", "Interval", "Box", "ProductSet", "EmptySet",
           "Relation", "Function", "GraphRelation", "FiniteSet", "set_sum", "set_scale", "set_translate",
           "InverseRelation", "ScaledRelation", "RelationSum", "ProductRelation", "ResolventResult",
           "check_lambda", "MaximalMonotone", "ZeroOperator", "Product", "Translate", "Scaled", "Inverse", "Sum",
           "cartesian", "Linear", "Subdifferential", "ScalarLaw", "SmoothLaw", "MissingHookError",
           "MonotoneFunction", "FunnelBarrier", "Coulomb", "Saturation", "DeadZone", "NormalCone", "Relay", "Zero",
           "Nemytskii", "ConicBuilder", "ConicResolvent", "prox_clarabel", "TwoBlockStructure",
           "two_block_structure", "SplittingResolvent", "resolve_sum", "BandedInclusion", "BandedResolvent",
           "Partition", "Trajectory", "implicit_euler", "ConvergenceStudy", "convergence_study",
           "BoundaryControlSystem", "BoundaryTrajectory", "Prop29Report", "check_prop_2_9", "observed_orders",
           "CheckResult", "CheckFailed", "check_monotone", "check_firmly_nonexpansive",
           "check_resolvent_inclusion", "dot_test", "check_minty", "check_lemma_2_7"]
