"""monotone.solvers: resolvents that need a solver (Minty, Thm 2.2) — the banded engine
(:mod:`monotone.solvers.banded`), clarabel's conic programs (``conic``), the exact active-set polish
(``polish``), Douglas–Rachford splitting (``splitting``) and the choice among them for a sum D + B
(``dispatch``: :func:`resolve_sum`, and which path each operator takes).  This face registers the
solver paths that the operators reach by name (``op.resolve(x, lam, method="clarabel")``, ``Sum.resolve``)."""
from __future__ import annotations

from monotone.operators.resolvent import register_resolvent_path

from .banded import BandedInclusion, BandedResolvent, banded_resolvent
from .conic import (ConicBuilder, ConicResolvent, prox_clarabel, TwoBlockStructure, two_block_structure,
                    DEFAULT_TOL, DEFAULT_TOL_EXP, DEFAULT_TOL_GAP)
from .polish import ActiveSet
from .splitting import SplittingResolvent
from .dispatch import resolve_sum

# the paths that the operators reach by name (monotone.operators.resolvent.resolvent_path)
register_resolvent_path("clarabel", prox_clarabel)
register_resolvent_path("sum", resolve_sum)

__all__ = ["BandedInclusion", "BandedResolvent", "banded_resolvent", "ConicBuilder", "ConicResolvent",
           "prox_clarabel", "TwoBlockStructure", "two_block_structure", "DEFAULT_TOL", "DEFAULT_TOL_EXP",
           "DEFAULT_TOL_GAP", "ActiveSet", "SplittingResolvent", "resolve_sum"]
