"""monotone: relations, maximal monotone operators, resolvents, implicit-Euler (Evans) schemes
and Fattorini lifting of boundary inputs -- the abstract layer of Berger, Govindaraj, Mitra and
Reis, *Analysis and funnel control for nonlinear drill strings*, §2.

Helpers add their public names below, one import line per module (never rewrite this file).
"""
from .spaces import Space, ProductSpace, as_space
from .sets import ConvexSet, Point, Interval, Box, ProductSet, EmptySet
from .operators import ResolventResult, MaximalMonotone, ScalarLaw, Coulomb, check_lambda
from .evolution import Partition, Trajectory, implicit_euler, ConvergenceStudy, convergence_study
from .operators import (Saturation, DeadZone, NormalCone, Relay, MonotoneFunction, FunnelBarrier, Zero, Linear, Nemytskii, Product, Translate, Scaled, Inverse, Sum, ConvergenceError)
from .relation import Relation, Function, GraphRelation, FiniteSet, cartesian, set_sum, set_scale, set_translate
from .resolvent import ConicResolvent, prox_clarabel, TwoBlockStructure, two_block_structure, SplittingResolvent, resolve_sum
from .boundary import BoundaryControlSystem, BoundaryTrajectory, Prop29Report, check_prop_2_9
from .relation import InverseRelation, ScaledRelation, RelationSum, ProductRelation
from .checks import CheckResult, CheckFailed, check_monotone, check_firmly_nonexpansive, check_resolvent_inclusion, dot_test, check_minty, check_lemma_2_7
from .evolution import NonFiniteError
from .errors import SolverFailure
from .convex import Subdifferential
