"""Subdifferentials of convex functions written with cvxpy atoms, and their resolvents.

For a proper, convex, lower semicontinuous φ : X → (−∞, ∞] on a finite-dimensional Hilbert space
X = (R^n, ⟨x, y⟩ = xᵀWy), the subdifferential A = ∂φ (with respect to that inner product:
∂_W φ = W⁻¹ ∂φ) is maximal monotone (Rockafellar; the paper's Def. 2.1), and its resolvent
(Lemma 2.3) is the proximal map

    J_λ x = (I + λ∂φ)⁻¹ x = prox_{λφ}(x) = argmin_v  λ φ(v) + ½ ‖v − x‖²_W.

:class:`Subdifferential` takes φ as a callable ``phi(v)`` returning a cvxpy expression of the
cvxpy variable ``v`` (optionally with constraints describing dom φ), for example

* a friction disc φ(v) = μ‖v‖₂ on R² (``mu * cp.norm(v, 2)``): J_λ is block soft thresholding
  v ↦ v·max(0, 1 − λμ/‖v‖) (for W = I);
* Coulomb friction φ(v) = level·|v| (``level * cp.abs(v)``): soft thresholding;
* an anisotropic norm ``cp.norm(cp.multiply(d, v), 1)``, a Huber function ``cp.sum(cp.huber(v, M))``;
* the indicator of a convex set C: ``(0, [lo <= v, v <= hi])``, whose subdifferential is the
  normal cone N_C and whose resolvent is the projection onto C.

The proximal problem is built ONCE, when the operator is constructed, as a cvxpy problem with
Parameters for x and λ that follows cvxpy's disciplined parametrised programming rules (DPP), so
cvxpy compiles it to a conic program on the first solve and every later solve only substitutes
the new x and λ; clarabel (an interior point method) solves it.  cvxpy is imported lazily: it is
an optional dependency (``pip install 'drillfunnel[convex]'``), and ``import monotone`` does not
need it.
"""
from __future__ import annotations

import math
import time
import warnings
from typing import Any, Callable

import numpy as np

from monotone.errors import ConvergenceError
from .maximal import MaximalMonotone
from .resolvent import ResolventResult, check_lambda
from .spaces import Space, as_space

__all__ = ["Subdifferential"]

#: clarabel's stopping tolerances used by default (absolute and relative duality gap, primal and
#: dual feasibility).  With these the computed prox of norms, |·|, Huber and interval constraints
#: agrees with the closed forms to <= 1e-7 (1 + ||x||) away from their kinks (worst seen ~2e-8,
#: tests/monotone/test_convex.py).  At a kink (strict complementarity fails, e.g. |x| = λ·level
#: for Coulomb) and for exponential-cone atoms (log, exp, entropy) an interior point method is
#: only as accurate as its duality gap allows: ||v − J_λx||_X <= sqrt(2 gap) since the prox
#: objective is 1-strongly convex, reported as ``info["error_bound"]`` (~1e-5 at this tolerance).
#: Tighter tolerances end in clarabel's AlmostSolved (cvxpy's optimal_inaccurate) in double precision.
DEFAULT_TOL = 1e-10


def _cvxpy():
    try:
        import cvxpy as cp
    except ImportError:  # pragma: no cover - exercised only without the optional extra
        raise ImportError("monotone.Subdifferential needs cvxpy (the optional extra 'convex': "
                          "pip install 'drillfunnel[convex]')") from None
    return cp


class Subdifferential(MaximalMonotone):
    """A = ∂φ for a convex φ written with cvxpy atoms; resolvent J_λ = prox_{λφ} (Lemma 2.3).

    Parameters
    ----------
    phi:
        ``phi(v) -> expression`` or ``phi(v) -> (expression, [constraints])``, where ``v`` is a
        ``cvxpy.Variable`` of shape ``(n,)`` and the expression is a scalar (size 1) convex cvxpy
        expression (DCP) of ``v``; the constraints (cvxpy constraints on ``v``, DCP) restrict
        dom φ, i.e. φ + ι_C.  ``phi`` is called once, at construction.
    space:
        The space X: an integer n (Euclidean R^n), positive weights (diagonal Gram matrix W) or a
        :class:`~monotone.operators.Space` (diagonal or with a symmetric positive definite Gram
        matrix).  The subdifferential and the prox are taken in the inner product of X.
    tol:
        clarabel's tolerances (``tol_gap_abs``, ``tol_gap_rel``, ``tol_feas``); reported as
        ``ResolventResult.tol``.
    max_iter:
        clarabel's iteration cap.

    Raises ``ValueError`` naming ``phi``, ``space``, ``tol`` or ``max_iter`` for bad input (φ not a
    callable, not a scalar, not convex by cvxpy's DCP rules, not DPP with cvxpy parameters of its
    own, constraints that are not DCP).  :meth:`resolve` raises
    :class:`~monotone.errors.ConvergenceError` (with ``status``) when clarabel does not solve.
    """

    name = "∂φ"

    def __init__(self, phi: Callable[[Any], Any], space: int | np.ndarray | Space = 1, *,
                 tol: float = DEFAULT_TOL, max_iter: int = 200):
        cp = _cvxpy()
        if not callable(phi):
            raise ValueError(f"phi must be a callable v -> cvxpy expression, got {type(phi).__name__}")
        try:
            self.space = as_space(space)
        except (TypeError, ValueError) as exc:
            raise ValueError(f"space must be a dimension, positive weights or a monotone.Space: {exc}") from None
        tol_f = float(tol) if isinstance(tol, (int, float)) and not isinstance(tol, bool) else math.nan
        if not (math.isfinite(tol_f) and 0.0 < tol_f < 1.0):
            raise ValueError(f"tol must be a number in (0, 1), got {tol!r}")
        if isinstance(max_iter, bool) or not isinstance(max_iter, (int, np.integer)) or max_iter < 1:
            raise ValueError(f"max_iter must be an integer >= 1, got {max_iter!r}")
        self.tol, self.max_iter = tol_f, int(max_iter)
        n = self.space.dim
        v = cp.Variable(n, name="v")
        try:
            out = phi(v)
        except Exception as exc:  # noqa: BLE001 - report the user's callable failing
            raise ValueError(f"phi(v) raised {type(exc).__name__}: {exc} (v is a cvxpy.Variable of shape ({n},))") \
                from None
        expr, cons = out if isinstance(out, tuple) else (out, [])
        if isinstance(expr, (int, float, np.integer, np.floating)) and not isinstance(expr, bool):
            expr = cp.Constant(float(expr))
        if not isinstance(expr, cp.Expression):
            raise ValueError(f"phi(v) must return a cvxpy expression (or (expression, constraints)), "
                             f"got {type(expr).__name__}")
        if expr.size != 1:
            raise ValueError(f"phi(v) must be a scalar expression (size 1), got shape {expr.shape}")
        if expr.is_complex():
            raise ValueError("phi(v) must be real-valued")
        if not expr.is_convex():
            raise ValueError(f"phi(v) must be convex by cvxpy's DCP rules, got curvature {expr.curvature} "
                             f"for {expr}")
        cons = list(cons) if isinstance(cons, (list, tuple)) else [cons]
        for i, c in enumerate(cons):
            if not isinstance(c, cp.constraints.constraint.Constraint):
                raise ValueError(f"phi(v): constraints[{i}] must be a cvxpy constraint, got {type(c).__name__}")
            if not c.is_dcp():
                raise ValueError(f"phi(v): constraints[{i}] ({c}) must be DCP (a convex set)")
        self._cp, self._v, self._phi, self._cons = cp, v, cp.sum(expr), cons
        self._x = cp.Parameter(n, name="x")
        self._lam = cp.Parameter(nonneg=True, name="lam")
        if self.space.is_diagonal:
            resid = cp.multiply(np.sqrt(self.space.weights), v - self._x)
        else:                         # ½‖v − x‖²_W = ½‖Lᵀ(v − x)‖², W = L Lᵀ
            resid = np.linalg.cholesky(self.space.gram_matrix()).T @ (v - self._x)
        #: the parametrised prox problem, built once (``builds`` counts constructions of it)
        self.problem = cp.Problem(cp.Minimize(self._lam * self._phi + 0.5 * cp.sum_squares(resid)), cons)
        self.builds = 1
        if not self.problem.is_dcp(dpp=True):
            raise ValueError("phi(v) must follow cvxpy's DPP rules (parameters of phi may enter only "
                             "affinely or as nonnegative scales); the prox problem is not DPP")
        self._solver_opts = {"max_iter": self.max_iter, "tol_gap_abs": self.tol, "tol_gap_rel": self.tol,
                             "tol_feas": self.tol}
        self._gap_problem = None
        self.solves = 0

    # -- the operator --------------------------------------------------------------------------
    @property
    def full_domain(self) -> bool:
        """dom ∂φ = X when φ has no constraints and no atom restricts its domain."""
        return not self._cons and not self._phi.domain

    def resolve(self, x, lam) -> ResolventResult:
        """J_λ x = prox_{λφ}(x) = argmin_v λφ(v) + ½‖v − x‖²_X (Lemma 2.3), by clarabel on the
        problem compiled once.  ``exact`` is False; ``tol`` is clarabel's tolerance; ``info``
        holds cvxpy's ``status``, ``error_bound`` (sqrt(2 × the duality-gap tolerance), a bound on
        the distance to the exact prox in ||·||_X, see DEFAULT_TOL) and the ``solve_time``.  Raises ConvergenceError (``status``)
        when clarabel does not report an optimal solution."""
        lam = check_lambda(lam)
        x = self._vec(x)
        cp = self._cp
        self._x.value, self._lam.value = x, lam
        t0 = time.perf_counter()
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")   # "Solution may be inaccurate": raised below instead
            try:
                self.problem.solve(solver=cp.CLARABEL, **self._solver_opts)
            except cp.error.SolverError as exc:
                raise _failure(f"Subdifferential.resolve: clarabel failed ({exc})", "SolverError") from None
        self.solves += 1
        status = self.problem.status
        if status == cp.INFEASIBLE:
            raise ValueError("phi: the constraints of phi(v) are infeasible, dom φ is empty (φ must be proper)")
        if status != cp.OPTIMAL or self._v.value is None or not np.all(np.isfinite(self._v.value)):
            raise _failure(f"Subdifferential.resolve: clarabel did not solve the prox problem at lam={lam:g}: "
                           f"status {status} (tol={self.tol:g}, max_iter={self.max_iter})", str(status))
        st = self.problem.solver_stats
        # clarabel stops when the duality gap is <= tol * max(1, |objective|); the prox objective
        # is 1-strongly convex in ||·||_X, so the distance to the exact prox is <= sqrt(2 gap)
        bound = math.sqrt(2.0 * self.tol * max(1.0, abs(float(self.problem.value))))
        return ResolventResult(np.array(self._v.value, float).reshape(self.dim), False, self.tol,
                               "cvxpy/clarabel prox", int(st.num_iters or 0),
                               {"status": status, "error_bound": bound, "solve_time": time.perf_counter() - t0})

    def image(self, x):
        """Not available: ∂φ(x) of a general cvxpy expression has no computable set form here.
        The resolvent (:meth:`resolve`, ``resolvent``, ``yosida``) is what this operator provides;
        :meth:`fenchel_young_gap` measures whether a given g lies in ∂φ(x)."""
        raise NotImplementedError("Subdifferential.image: ∂φ(x) of a cvxpy expression is not computed as a set; "
                                  "use resolve()/yosida(), or fenchel_young_gap(x, g) to test g ∈ ∂φ(x)")

    def potential(self, x) -> float:
        """φ(x) (+inf outside dom φ, i.e. when a constraint of phi or an atom's domain is violated)."""
        return self._evaluate(self._vec(x), 0.0)

    def in_domain(self, x, tol: float = 0.0) -> bool:
        """x ∈ dom ∂φ, tested as φ(x) < ∞ (constraints and atom domains satisfied to ``tol``).
        For φ finite on a closed convex set this is dom φ ⊇ dom ∂φ (equal on the interior)."""
        return math.isfinite(self._evaluate(self._vec(x), float(tol)))

    def fenchel_young_gap(self, x, g) -> float:
        """φ(x) + φ*(Wg) − ⟨g, x⟩_X ≥ 0, which is 0 exactly when g ∈ ∂_W φ(x) (Fenchel-Young).
        φ*(s) = −min_u (φ(u) − sᵀu) is computed by clarabel on a second problem, also compiled
        once; the gap is +inf when x ∉ dom φ or Wg ∉ dom φ* (the minimum is unbounded)."""
        cp = self._cp
        x, g = self._vec(x), self._vec(g, "g")
        fx = self._evaluate(x, 1e-9)
        if not math.isfinite(fx):
            return math.inf
        s = self.space.riesz(g)
        if self._gap_problem is None:
            self._s = cp.Parameter(self.dim, name="s")
            self._gap_problem = cp.Problem(cp.Minimize(self._phi - self._s @ self._v), self._cons)
            self.builds += 1
        self._s.value = s
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            try:
                self._gap_problem.solve(solver=cp.CLARABEL, **self._solver_opts)
            except cp.error.SolverError as exc:
                raise _failure(f"Subdifferential.fenchel_young_gap: clarabel failed ({exc})", "SolverError") from None
        status = self._gap_problem.status
        if status in (cp.UNBOUNDED, cp.UNBOUNDED_INACCURATE):
            return math.inf
        if status != cp.OPTIMAL:
            raise _failure(f"Subdifferential.fenchel_young_gap: status {status}", str(status))
        return max(fx - float(s @ x) - float(self._gap_problem.value), 0.0)

    # -- helpers -------------------------------------------------------------------------------
    def _evaluate(self, x: np.ndarray, tol: float) -> float:
        self._v.value = x
        try:
            for c in list(self._cons) + list(self._phi.domain):
                viol = c.violation()
                if not np.all(np.asarray(viol) <= tol):
                    return math.inf
            val = self._phi.value
        finally:
            self._v.value = None
        return float(val) if val is not None and np.isfinite(val) else math.inf

    def __repr__(self) -> str:
        return f"Subdifferential(phi={self._phi}, space={self.space!r}, tol={self.tol:g})"


def _failure(msg: str, status: str) -> ConvergenceError:
    exc = ConvergenceError(msg)
    exc.status = status
    return exc
