"""Linear operators x ↦ M x as maximal monotone operators (monotone iff sym(W M) is PSD)."""
from __future__ import annotations

from typing import Any

import numpy as np
import scipy.sparse as sp

from monotone.numbers import real_array
from .maximal import MaximalMonotone
from .resolvent import ResolventResult, check_lambda
from .sets import ConvexSet, Point
from .spaces import Space, as_space

__all__ = ["Linear"]


class Linear(MaximalMonotone):
    """A linear operator x ↦ M x on the space X (M dense or scipy.sparse).

    Monotone in X iff the symmetric part of W M is positive semidefinite (W the Gram matrix);
    skew-adjoint iff W M is antisymmetric.  Used as a maximal monotone operator (``resolve``, or
    as a term of :class:`Sum`), monotonicity is checked once and a ``ValueError`` raised if it
    fails.  The check: the symmetric part S = (WM + (WM)^T)/2 is zero (skew), or diagonally
    dominant with nonnegative diagonal (Gershgorin), or its least eigenvalue is >= -tol ||WM||
    (dense ``eigvalsh`` for n <= 3000; beyond, a Lanczos estimate ``eigsh(which='SA', tol=1e-4)`` of
    the least eigenvalue -- a Ritz value, so never below the true one).

    The resolvent solves (I + lam M) y = x by LU (``splu`` / ``lu_factor``), factorisation cached
    per lam; ``exact=True``.
    """

    _CACHE = 8
    is_linear = True

    def __init__(self, X: Space | int, M, name: str = "M", tol: float = 1e-10):
        self.space = as_space(X)
        n = self.space.dim
        if sp.issparse(M):
            real_array(name, M.data)  # no complex or boolean entries (never drop an imaginary part)
            M = sp.csr_matrix(M, dtype=float)
            ok = np.all(np.isfinite(M.data))
        else:
            M = np.array(real_array(name, M), dtype=float)
            if M.ndim == 0 and n == 1:
                M = M.reshape(1, 1)
            ok = np.all(np.isfinite(M))
        if M.shape != (n, n):
            raise ValueError(f"Linear: M must have shape ({n}, {n}) to act on {self.space!r}, got {M.shape}")
        if not ok:
            raise ValueError("Linear: M must be finite")
        self.matrix = M
        self.name = name
        self.tol = float(tol)
        self._factors: dict[float, Any] = {}
        self._monotone_checked = False

    @property
    def is_sparse(self) -> bool:
        """True when the matrix is a scipy sparse matrix."""
        return sp.issparse(self.matrix)

    @property
    def full_domain(self) -> bool:
        return True

    def apply(self, x) -> np.ndarray:
        """M x."""
        return np.asarray(self.matrix @ self._vec(x), dtype=float).ravel()

    def image(self, x) -> ConvexSet:
        return Point(self.apply(x))

    def in_domain(self, x, tol: float = 0.0) -> bool:
        self._vec(x)
        return True

    def minimal_section(self, x):
        return self.apply(x)

    def _wm(self):
        X = self.space
        M = self.matrix
        if X.is_diagonal:
            return (sp.diags(X.weights) @ M).tocsr() if self.is_sparse else X.weights[:, None] * M
        W = X.gram_matrix()
        return W @ (M.toarray() if self.is_sparse else M)

    def symmetric_part(self):
        """S = (W M + (W M)^T) / 2: ⟨x, M x⟩_X = x^T S x."""
        A = self._wm()
        return (A + A.T) * 0.5

    def adjoint(self) -> "Linear":
        """M* = W^{-1} M^T W, the adjoint in the inner product of X."""
        X = self.space
        M = self.matrix
        if X.is_diagonal:
            if self.is_sparse:
                Ms = (sp.diags(1.0 / X.weights) @ M.T @ sp.diags(X.weights)).tocsr()
            else:
                Ms = (M.T * X.weights[None, :]) / X.weights[:, None]
        else:
            Md = M.toarray() if self.is_sparse else M
            Ms = X.inv_riesz(Md.T @ X.gram_matrix())
        return Linear(X, Ms, name=f"{self.name}*")

    @staticmethod
    def _norm(A) -> float:
        return float(sp.linalg.norm(A)) if sp.issparse(A) else float(np.linalg.norm(A))

    def is_skew(self, tol: float | None = None) -> bool:
        """||sym(W M)||_F <= tol ||W M||_F: M is skew-adjoint in X (⟨x, My⟩ = -⟨Mx, y⟩)."""
        tol = self.tol if tol is None else float(tol)
        A = self._wm()
        nA = self._norm(A)
        return bool(self._norm((A + A.T) * 0.5) <= tol * max(nA, np.finfo(float).tiny))

    def min_symmetric_eigenvalue(self) -> float:
        """The least eigenvalue of sym(W M) (Lanczos for large sparse M)."""
        S = self.symmetric_part()
        n = self.dim
        if sp.issparse(S) and n > 3000:
            from scipy.sparse.linalg import ArpackNoConvergence, eigsh

            try:  # a Ritz value is >= the least eigenvalue; relative accuracy 1e-4 suffices for the sign test
                return float(eigsh(S.tocsc(), k=1, which="SA", tol=1e-4, maxiter=20 * n,
                                   return_eigenvectors=False)[0])
            except ArpackNoConvergence as exc:  # pragma: no cover
                raise ValueError(f"Linear: could not verify monotonicity (Lanczos did not converge: {exc})") from None
        Sd = S.toarray() if sp.issparse(S) else S
        return float(np.linalg.eigvalsh(Sd)[0])

    def is_monotone(self, tol: float | None = None) -> bool:
        """⟨x, M x⟩_X >= 0 for all x, i.e. sym(W M) PSD (to tol relative to ||W M||)."""
        tol = self.tol if tol is None else float(tol)
        if self.is_skew(tol):
            return True
        S = self.symmetric_part()
        if sp.issparse(S):
            d = S.diagonal()
            off = np.asarray(abs(S).sum(axis=1)).ravel() - np.abs(d)
        else:
            d = np.diag(S)
            off = np.abs(S).sum(axis=1) - np.abs(d)
        if np.all(d >= off):
            return True
        return self.min_symmetric_eigenvalue() >= -tol * self._norm(self._wm())

    def require_monotone(self) -> None:
        """Raise ValueError unless M is monotone in X (checked once, cached)."""
        if self._monotone_checked:
            return
        if not self.is_monotone():
            lmin = self.min_symmetric_eigenvalue()
            raise ValueError(f"Linear {self.name}: not monotone in {self.space!r}: the symmetric part of W M has "
                             f"eigenvalue {lmin:.6g} < 0, so it is not a maximal monotone operator")
        self._monotone_checked = True

    def _factor(self, lam: float):
        f = self._factors.get(lam)
        if f is None:
            n = self.dim
            if self.is_sparse:
                from scipy.sparse.linalg import splu

                lu = splu((sp.identity(n, format="csc") + lam * self.matrix).tocsc())
                f = lu.solve
            else:
                from scipy.linalg import lu_factor, lu_solve

                lu = lu_factor(np.eye(n) + lam * self.matrix)
                f = lambda b, lu=lu: lu_solve(lu, b)
            if len(self._factors) >= self._CACHE:
                self._factors.pop(next(iter(self._factors)))
            self._factors[lam] = f
        return f

    def resolve(self, x, lam, method: str | None = None) -> ResolventResult:
        """(I + lam M)^{-1} x by a cached LU factorisation (``method``: None, 'closed' or 'lu')."""
        lam = check_lambda(lam)
        if method not in (None, "closed", "exact", "lu"):
            raise ValueError(f"Linear.resolve: method must be None or 'lu', got {method!r}")
        x = self._vec(x)
        self.require_monotone()
        y = self._factor(lam)(x)
        return ResolventResult(np.asarray(y, dtype=float), exact=True, tol=0.0, method="linear solve (LU)")

    def __add__(self, other):
        return super().__add__(other)

    def __repr__(self) -> str:
        kind = "sparse" if self.is_sparse else "dense"
        return f"Linear({self.name}, {kind} {self.dim}x{self.dim} on {self.space!r})"


