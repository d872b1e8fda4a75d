"""The contract of a resolvent J_λ = (I + λA)⁻¹: what an evaluation returns, its parameter check, and
the registry of solver paths by name.

:class:`ResolventResult` and :func:`check_lambda` are shared by every operator.  The operators reach
the solver-based paths by name (``op.resolve(x, lam, method="clarabel")``, ``Sum.resolve``) through
:func:`resolvent_path`, without importing the solvers, which stand above them; the solvers' face
(:mod:`monotone.solvers`, imported by ``import monotone``) fills the registry with
:func:`register_resolvent_path`.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Callable

import numpy as np

from monotone.numbers import real_number

from monotone.errors import ConvergenceError

__all__ = ["ConvergenceError", "ResolventResult", "check_lambda", "register_resolvent_path", "resolvent_path"]


@dataclass
class ResolventResult:
    """Result of a resolvent evaluation J_lam x = (I + lam A)^{-1} x.

    ``exact`` is True for closed forms (correct to rounding); otherwise ``tol`` bounds the
    residual of the resolvent inclusion as reported by the method (solver tolerance).
    """

    value: np.ndarray
    exact: bool
    tol: float
    method: str
    iterations: int = 0
    info: dict[str, Any] = field(default_factory=dict)


def check_lambda(lam) -> float:
    """Validate a resolvent parameter: lam must be a finite number > 0."""
    lam_f = real_number("lam", lam, kind="a positive number", finite=False)
    if not np.isfinite(lam_f) or lam_f <= 0.0:
        raise ValueError(f"lam must be > 0 (resolvent (I + lam A)^-1 needs lam > 0), got {lam!r}")
    return lam_f



_PATHS: dict[str, Callable] = {}


def register_resolvent_path(name: str, solve: Callable) -> None:
    """Register a solver path: ``"clarabel"`` -> prox_clarabel(op, x, lam), ``"sum"`` ->
    resolve_sum(S, x, lam, method) (done by the face of :mod:`monotone.solvers`, which
    ``import monotone`` imports)."""
    _PATHS[name] = solve


def resolvent_path(name: str) -> Callable:
    """The registered solver path ``name`` (ValueError if none is registered)."""
    try:
        return _PATHS[name]
    except KeyError:
        raise ValueError(f"no resolvent path {name!r} is registered (import monotone: its solvers' face registers them)") from None
