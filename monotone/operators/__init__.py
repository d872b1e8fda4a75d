"""monotone.operators: the objects of the paper's §2 — a real Hilbert space X (``spaces``), the closed
convex images of Lemma 2.4 (``sets``), relations A ⊆ X × X (``relation``), maximal monotone operators
and their combinations (``maximal``, Def. 2.1), what a resolvent J_λ = (I + λA)⁻¹ returns and the
registry of the solver paths (``resolvent``), linear operators (``linear``) and subdifferentials of
convex functions written with cvxpy (``convex``).  Imports only the foundation (numbers, errors)."""
from __future__ import annotations

from .spaces import Space, ProductSpace, as_space, dot
from .sets import ConvexSet, Point, Interval, Box, ProductSet, EmptySet
from .relation import (Relation, Function, GraphRelation, FiniteSet, InverseRelation, ScaledRelation, RelationSum,
                       ProductRelation, set_sum, set_scale, set_translate)
from .resolvent import ResolventResult, check_lambda, register_resolvent_path, resolvent_path
from .maximal import MaximalMonotone, ZeroOperator, Product, Translate, Scaled, Inverse, Sum, cartesian, same_space
from .linear import Linear
from .convex import Subdifferential

__all__ = ["Space", "ProductSpace", "as_space", "dot", "ConvexSet", "Point", "Interval", "Box", "ProductSet",
           "EmptySet", "Relation", "Function", "GraphRelation", "FiniteSet", "InverseRelation", "ScaledRelation",
           "RelationSum", "ProductRelation", "set_sum", "set_scale", "set_translate", "ResolventResult",
           "check_lambda", "register_resolvent_path", "resolvent_path", "MaximalMonotone", "ZeroOperator",
           "Product", "Translate", "Scaled", "Inverse", "Sum", "cartesian", "same_space", "Linear",
           "Subdifferential"]
