"""Douglas--Rachford splitting for the resolvent of a sum D + B (:class:`SplittingResolvent`) and its
cache (:func:`cached_splitting`); :func:`resolve_sum` chooses it.

See :mod:`monotone.solvers.dispatch` for the choice of path and the error bounds.
"""
from __future__ import annotations

import weakref
from typing import Any

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla

from .conic import CACHE_PER_OP, as_sparse, solver_failure, weights_of
from monotone.operators.maximal import MaximalMonotone
from .polish import ActiveSet
from monotone.operators.resolvent import ResolventResult, check_lambda

__all__ = ["SplittingResolvent", "cached_splitting", "SPLIT_CACHE"]


class SplittingResolvent:
    r"""(I + lam (D + B))^{-1} by Douglas--Rachford splitting (any monotone ``Linear`` D, Thm 2.3).

    Splits 0 ∈ F(y) + lam B(y), F(y) = (I + lam D) y - x (affine, 1-strongly monotone):
    y_k = J_{gF} z_k (one sparse LU, built once per lam), w_k = J_{g lam B}(2 y_k - z_k) (the
    closed-form resolvent of B), z_{k+1} = z_k + w_k - y_k.  Stops when the certified residual
    ||r||_X, r = x - w - lam D w - lam b, b = (2y - z - w)/(g lam) ∈ B(w), is below
    tol * max(1, ||x||_X); raises ``ConvergenceError`` (a ``RuntimeError``, ``.status`` =
    "MaxIterations") after ``max_iter`` iterations, and at once ("NonFinite") if B's resolvent
    returns NaN/inf.  When B is
    polyhedral an active-set polish makes the result exact to rounding.
    """

    def __init__(self, D, B: MaximalMonotone, lam: float, *, tol: float = 1e-10, max_iter: int = 5000,
                 gamma: float | None = None, polish: bool = True, _weak: bool = False):
        self.lam = lam = check_lambda(lam)
        if not (np.isfinite(tol) and tol > 0):
            raise ValueError(f"tol must be > 0, got {tol}")
        if int(max_iter) < 1:
            raise ValueError(f"max_iter must be >= 1, got {max_iter}")
        self._Bref = weakref.ref(B) if _weak else (lambda b=B: b)
        self.space = B.space
        n = self.space.dim
        self.M = as_sparse(D.matrix) if D is not None else sp.csr_matrix((n, n))
        if self.M.shape != (n, n):
            raise ValueError(f"D.matrix must have shape ({n}, {n}), got {self.M.shape}")
        W = weights_of(self.space)
        self.Wn = sp.diags(W).tocsr() if np.ndim(W) == 1 else sp.csr_matrix(W)
        if gamma is None:
            nrm = float(np.sqrt(spla.norm(self.M, 1) * spla.norm(self.M, np.inf))) if self.M.nnz else 0.0
            gamma = 1.0 / np.sqrt(1.0 + lam * nrm)
        if not (np.isfinite(gamma) and gamma > 0):
            raise ValueError(f"gamma must be > 0, got {gamma}")
        self.gamma = float(gamma)
        self.tol, self.max_iter, self.polish = float(tol), int(max_iter), bool(polish)
        K = ((1.0 + gamma) * sp.identity(n, format="csc") + gamma * lam * self.M).tocsc()
        self._lu = spla.splu(K)
        self._active = ActiveSet(self.M, B, lam, self.Wn) if polish else None

    def _norm(self, v):
        return float(np.sqrt(max(np.dot(v, self.Wn @ v), 0.0)))

    def polish_from(self, x, y) -> ResolventResult | None:
        """The exact J_λ x polished from an approximation ``y`` (the active polishing path), or None where B is not
        polyhedral or polishing fails."""
        return None if self._active is None else self._active.polish_from(x, y)

    def solve(self, x, z0=None) -> ResolventResult:
        """The resolvent J_λ(A + B) x by Douglas–Rachford splitting (started from ``z0`` if given), as a
        ResolventResult."""
        x = self.space.check_vector(x, "x")
        lam, g = self.lam, self.gamma
        B = self._Bref()
        if B is None:
            raise ValueError("SplittingResolvent: the operator B no longer exists")
        z = x.copy() if z0 is None else self.space.check_vector(z0, "z0")
        scale = max(1.0, self._norm(x))
        res = np.inf
        next_polish = 1e-4
        for k in range(1, self.max_iter + 1):
            y = self._lu.solve(z + g * x)
            v = 2.0 * y - z
            w = np.asarray(B.resolve(v, g * lam).value, float)
            b = (v - w) / (g * lam)
            r = x - w - lam * (self.M @ w) - lam * b
            res = self._norm(r)
            if not np.isfinite(res):  # a NaN/inf from B's resolvent never converges: say so now
                bad = np.flatnonzero(~np.isfinite(w))
                where = (f"the resolvent of B returned a non-finite value in component {int(bad[0])}"
                         if bad.size else "the residual is non-finite")
                raise solver_failure(f"Douglas-Rachford splitting failed at iteration {k}: {where} "
                               f"(status NonFinite)", status="NonFinite", iterations=k,
                               method="splitting (Douglas-Rachford)")
            if res <= self.tol * scale:
                pol = self.polish_from(x, w)
                if pol is not None:
                    pol.method, pol.iterations = f"splitting (Douglas-Rachford) + {pol.method}", k
                    return pol
                return ResolventResult(w, exact=False, tol=res, method="splitting (Douglas-Rachford)",
                                       iterations=k, info={"residual": res, "gamma": g})
            if self._active is not None and self._active.available and res <= next_polish * scale:
                pol = self.polish_from(x, w)
                if pol is not None:
                    pol.method, pol.iterations = f"splitting (Douglas-Rachford) + {pol.method}", k
                    return pol
                next_polish *= 1e-2
            z = z + w - y
        raise solver_failure(f"Douglas-Rachford splitting did not converge: residual {res:.3g} > "
                       f"tol*max(1,||x||) = {self.tol * scale:.3g} after max_iter={self.max_iter} iterations "
                       f"(status MaxIterations)", status="MaxIterations", iterations=self.max_iter,
                       method="splitting (Douglas-Rachford)")


# ------------------------------------------------------------------------------------------------
# the cache of splitting resolvents (per owner: D, lam, tol, max_iter, polish)
# ------------------------------------------------------------------------------------------------
SPLIT_CACHE: "weakref.WeakKeyDictionary[Any, dict]" = weakref.WeakKeyDictionary()


def cached_splitting(D, B, lam, tol, max_iter, polish=True, owner=None) -> SplittingResolvent:
    owner = B if owner is None else owner
    weak = owner is B
    key = (id(D), float(lam), float(tol), int(max_iter), bool(polish))
    try:
        d = SPLIT_CACHE.setdefault(owner, {})
    except TypeError:
        return SplittingResolvent(D, B, lam, tol=tol, max_iter=max_iter, polish=polish)
    hit = d.get(key)
    if hit is not None and hit[0]() is D:
        return hit[1]
    s = SplittingResolvent(D, B, lam, tol=tol, max_iter=max_iter, polish=polish, _weak=weak)
    if len(d) >= CACHE_PER_OP:
        d.pop(next(iter(d)))
    d[key] = (weakref.ref(D), s)
    return s
