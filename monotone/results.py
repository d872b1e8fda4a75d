"""What a resolvent evaluation returns, its parameter check, and the registry of solver paths.

:class:`ResolventResult` and :func:`check_lambda` are shared by every operator; the solver-based
paths (``monotone.conic``: clarabel, ``monotone.splitting``: sums D + B) register themselves here
with :func:`register_resolvent_path`, so that the operators reach them by name
(``op.resolve(x, lam, method="clarabel")``) without importing the solver modules (no import
cycle between the operators and the solvers).
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Callable

import numpy as np

from .numbers import real_number

from .errors import ConvergenceError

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
    resolve_sum(S, x, lam, method) (done on import of ``monotone.conic`` / ``monotone.splitting``,
    which ``import monotone`` performs)."""
    _PATHS[name] = solve


def resolvent_path(name: str) -> Callable:
    """The registered solver path ``name`` (ValueError if none is registered)."""
    try:
        return _PATHS[name]
    except KeyError:
        raise ValueError(f"no resolvent path {name!r} is registered (import monotone to load the solvers)") from None
