"""monotone: relations, maximal monotone operators, resolvents, implicit-Euler (Evans) schemes
and Fattorini lifting of boundary inputs -- the abstract layer of Berger, Govindaraj, Mitra and
Reis, *Analysis and funnel control for nonlinear drill strings*, §2.

Layers (each imports only those above it): spaces, sets, relation, errors; results, roots; operators;
linear, scalar; smooth, laws, nemytskii; polish, conic, splitting (the solver paths, which
register themselves with ``monotone.results``); resolvent (their public face); evolution,
boundary, checks, convex.  A new scalar law is one subclass of :class:`ScalarLaw` or :class:`SmoothLaw`
(see the recipe in ``ScalarLaw``'s docstring).
"""
from .spaces import Space, ProductSpace, as_space
from .sets import ConvexSet, Point, Interval, Box, ProductSet, EmptySet
from .relation import (Relation, Function, GraphRelation, FiniteSet, set_sum, set_scale, set_translate,
                       InverseRelation, ScaledRelation, RelationSum, ProductRelation)
from .errors import SolverFailure, NonFiniteError, ConvergenceError
from .results import ResolventResult, check_lambda
from .roots import scalar_root, bracketed_roots
from .operators import MaximalMonotone, ZeroOperator, Product, Translate, Scaled, Inverse, Sum, cartesian
from .linear import Linear
from .scalar import ScalarLaw, SmoothLaw, MissingHookError
from .smooth import MonotoneFunction, FunnelBarrier
from .laws import Coulomb, Saturation, DeadZone, NormalCone, Relay, Zero
from .nemytskii import Nemytskii
from .conic import ConicBuilder
from .resolvent import ConicResolvent, prox_clarabel, TwoBlockStructure, two_block_structure, SplittingResolvent, resolve_sum
from .evolution import Partition, Trajectory, implicit_euler, ConvergenceStudy, convergence_study
from .boundary import BoundaryControlSystem, BoundaryTrajectory, Prop29Report, check_prop_2_9
from .checks import CheckResult, CheckFailed, check_monotone, check_firmly_nonexpansive, check_resolvent_inclusion, dot_test, check_minty, check_lemma_2_7
from .convex import Subdifferential
