r"""(I + λ(D + B))⁻¹ for the two-block structure of :mod:`monotone.solvers.banded` (issue 13): the
elimination of the block without laws, which leaves the banded inclusion (R) solved by
:class:`monotone.solvers.banded.BandedInclusion`, and the recognition of the structure in ``D + B`` (the
``Zero`` factors of B, or a two-colouring of the graph of D) that ``resolve_sum`` uses to pick this
path automatically.
"""
from __future__ import annotations

import numpy as np
import scipy.sparse as sp

from .inclusion import BandedInclusion
from .local import as_slice
from .matrices import MAX_BANDWIDTH
from monotone.laws.piecewise import Zero
from monotone.operators.linear import Linear
from monotone.laws.nemytskii import Nemytskii
from monotone.operators.maximal import MaximalMonotone, Product
from monotone.operators.resolvent import ResolventResult, check_lambda

__all__ = ["TwoBlockElimination", "BandedResolvent", "banded_resolvent", "banded_resolvent_reason"]


# ------------------------------------------------------------------------------------------------
# the two-block resolvent of D + B
# ------------------------------------------------------------------------------------------------
def _factors(B: MaximalMonotone):
    if isinstance(B, Product):
        return list(B.factors)
    return [B]


def _bipartite_X1(M, zero: np.ndarray) -> np.ndarray | None:
    """The coordinates X1 of a two-block split found from the graph of D: a 2-colouring of the
    off-diagonal graph of M (bipartite, e.g. voltages | currents of a staggered grid), per connected
    component the colour class without nonzero laws (``zero``: B = 0 there) as X1.  None when the
    graph is not bipartite or a component has nonzero laws in both classes."""
    from scipy.sparse.csgraph import breadth_first_order, connected_components

    n = M.shape[0]
    G = (abs(M) + abs(M).T).tocsr()
    G.setdiag(0)
    G.eliminate_zeros()
    ncomp, lab = connected_components(G, directed=False)
    colour = np.full(n, -1)
    for c in range(ncomp):
        root = int(np.flatnonzero(lab == c)[0])
        order, pred = breadth_first_order(G, root, directed=False, return_predecessors=True)
        colour[root] = 0
        for i in order[1:]:                      # BFS order: the predecessor is coloured already
            colour[i] = 1 - colour[pred[i]]
    C = G.tocoo()
    if np.any(colour[C.row] == colour[C.col]):
        return None
    x1 = np.zeros(n, bool)
    for c in range(ncomp):
        comp = lab == c
        law0, law1 = np.any(comp & ~zero & (colour == 0)), np.any(comp & ~zero & (colour == 1))
        if law0 and law1:
            return None
        x1 |= comp & (colour == (0 if law1 else 1))      # the class without laws (class 1 if neither has)
    return np.flatnonzero(x1 & zero)


def _scaled(A: sp.csr_matrix, rows=None, cols=None) -> sp.csr_matrix:
    """diag(rows) A diag(cols) for a CSR matrix A (a copy; the scaling on its stored values)."""
    B = A.copy()
    if rows is not None:
        B.data *= np.repeat(rows, np.diff(B.indptr))
    if cols is not None:
        B.data *= cols[B.indices]
    return B


def _bands(A: sp.csr_matrix, m: int, what: str) -> list[np.ndarray]:
    """The diagonals [d, e1, ...] of the symmetric banded m × m matrix A (its upper part);
    ``ValueError`` naming ``what`` if A is not symmetric or not banded (:data:`MAX_BANDWIDTH`)."""
    C = A.tocoo()
    C.sum_duplicates()
    if C.nnz:
        asym = (A - A.T).tocoo()
        if asym.nnz and np.max(np.abs(asym.data)) > 1e-12 * max(float(np.max(np.abs(C.data))), 1e-300):
            raise ValueError(f"{what} is not symmetric")
    k = C.col - C.row
    p = int(np.max(np.abs(k))) if C.nnz else 0
    if p > MAX_BANDWIDTH or (p > 1 and 4 * p > m):
        raise ValueError(f"{what} is not banded: half-bandwidth {p} (n = {m}) in the natural order; the banded path "
                         f"needs p <= {MAX_BANDWIDTH} and, unless tridiagonal, 4p <= n")
    up = [np.zeros(m - j) for j in range(p + 1)]
    for j in range(p + 1):
        sel = k == j
        up[j][C.row[sel]] = C.data[sel]
    return up


class TwoBlockElimination:
    r"""The elimination of the law-free block (:mod:`monotone.solvers.banded.inclusion`, (R)), the
    one derivation of it that :class:`BandedResolvent` and the implicit step of a plant built on
    this layer (the drill string's step factor) use.

    On X = X1 × X2 with diagonal weights W1, W2 let M = [[0, M12], [M21, M22]] (``M``: the matrix
    on X, ``I1``: the coordinates of X1) be skew on the coupling, W2 M21 = −(W1 M12)ᵀ, with W2 M22
    symmetric.  For the operator I + λ [[0, M12], [M21, 0]] + λ₂₂ [[0, 0], [0, M22]] (λ₂₂ = λ for
    the resolvent of D = M; a θ-scheme scales the parts differently) and the variables y = s ⊙ x2
    (``scale`` s > 0, e.g. a Nemytskii relation's scale: y are then the laws' arguments; default 1),
    the first block row gives x1 = r1 − λ M12 S⁻¹ y and the second, times S⁻¹W2,

        H y + λ S⁻¹W2 B2(S⁻¹ y) ∋ b,   b = S⁻¹W2 (r2 − λ M21 r1),
        H = A0 + λ₂₂ A22 + λ² A12,  A0 = S⁻¹W2S⁻¹,  A22 = S⁻¹W2M22S⁻¹,  A12 = (M12S⁻¹)ᵀ W1 (M12S⁻¹)

    (symmetric; positive definite when W2 M22 is positive semidefinite).  The three parts are kept
    as the diagonals of symmetric banded matrices (``ValueError`` if one is not banded), so H at
    another step costs O(n): :meth:`bands`.
    ``ValueError`` naming the failed condition: D[X1, X1] ≠ 0, the coupling not skew in the weights,
    W2 M22 not symmetric."""

    def __init__(self, M, weights, I1, scale=None):
        M = sp.csr_matrix(M, dtype=float) if not sp.issparse(M) else M.tocsr()
        w = np.asarray(weights, dtype=float).ravel()
        n = w.size
        if M.shape != (n, n):
            raise ValueError(f"M must have shape ({n}, {n}) (the weights' length), got {M.shape}")
        I1 = np.asarray(I1, dtype=np.int64).ravel()
        mask = np.ones(n, bool)
        mask[I1] = False
        I2 = np.flatnonzero(mask)
        if I2.size == 0:
            raise ValueError("I1 leaves no coordinates to keep (X2 is empty)")
        s = np.ones(I2.size) if scale is None else np.broadcast_to(np.asarray(scale, float), (I2.size,)).copy()
        if not np.all(np.isfinite(s)) or np.any(s <= 0):
            raise ValueError("scale must be finite and > 0 in every entry of X2")
        s1, s2 = as_slice(I1), as_slice(I2)
        rows1, rows2 = M[s1], M[s2]
        M11, M12 = rows1[:, s1], rows1[:, s2].tocsr()
        M21, M22 = rows2[:, s1].tocsr(), rows2[:, s2].tocsr()
        if M11.count_nonzero():
            raise ValueError("two-block form needs D[X1, X1] = 0 on the Zero block of B")
        w1, w2 = w[I1], w[I2]
        m = I2.size
        sinv = 1.0 / s
        S21 = _scaled(M21, rows=w2)                    # W2 M21 = −(W1 M12)ᵀ: skew coupling
        if S21.nnz:
            C = S21 + _scaled(M12, rows=w1).T
            if C.nnz and np.max(np.abs(C.data)) > 1e-12 * max(float(np.max(np.abs(S21.data))), 1e-300):
                raise ValueError("D is not skew in the weights of X on the coupling of the two blocks")
        P = _scaled(M12, cols=sinv)                    # the coupling in the variables y
        self.A0 = w2 * sinv * sinv
        A12 = _bands((P.T @ _scaled(P, rows=w1)).tocsr(), m, "H") if I1.size else [np.zeros(m)]
        S22 = _scaled(M22, rows=w2 * sinv, cols=sinv)  # S⁻¹W2M22S⁻¹
        A22 = _bands(S22, m, "D[X2, X2] in the weights of X") if S22.nnz else [np.zeros(m)]
        p = max(len(A12), len(A22))
        self.A12 = A12 + [np.zeros(m - k) for k in range(len(A12), p)]
        self.A22 = A22 + [np.zeros(m - k) for k in range(len(A22), p)]
        self.I1, self.I2, self.n1, self.dim = s1, s2, I1.size, n
        self.M12, self.M21, self.P = M12, M21, P
        self.w2, self.sinv = w2, sinv
        self.s = None if scale is None else s          # (None: the variables are x2 themselves)
        self.law_weights = w2 * sinv                   # S⁻¹W2: the weights of B2 in (R) for y

    def bands(self, lam: float, lam22: float | None = None) -> list[np.ndarray]:
        """The diagonals [d, e1, ...] of H = A0 + λ₂₂ A22 + λ² A12 (class docstring; λ₂₂ = λ
        unless given)."""
        lam22 = lam if lam22 is None else lam22
        out = [self.A0 + lam22 * self.A22[0] + (lam * lam) * self.A12[0]]
        for k in range(1, len(self.A12)):
            out.append(lam22 * self.A22[k] + (lam * lam) * self.A12[k])
        return out

    def rhs(self, r, lam: float) -> np.ndarray:
        """b = S⁻¹W2 (r2 − λ M21 r1) of (R) for the right-hand side r of X."""
        r1, r2 = r[self.I1], r[self.I2]
        b = r2 - lam * (self.M21 @ r1) if self.n1 else np.array(r2, dtype=float)
        b *= self.w2
        if self.s is not None:
            b *= self.sinv
        return b

    def back(self, r, y, lam: float) -> np.ndarray:
        """The state of X from the solution y of (R): x2 = S⁻¹y, x1 = r1 − λ M12 x2."""
        x = np.empty(self.dim)
        x[self.I2] = y if self.s is None else y * self.sinv
        if self.n1:
            x[self.I1] = r[self.I1] - lam * (self.P @ y)
        return x


class BandedResolvent:
    """(I + λ(D + B))⁻¹ for the two-block structure of the module docstring, by elimination to
    (R) (:class:`TwoBlockElimination`) and :class:`BandedInclusion`.  ``D``: a ``Linear`` on a
    diagonal space; ``B``: a ``Product`` of ``Zero`` and ``Nemytskii`` factors, or one ``Nemytskii``.
    The split X = X1 × X2: first the ``Zero`` factors as X1; if that does not give the structure,
    the split of the graph of D into its two colour classes (:func:`_bipartite_X1`: e.g. a
    staggered grid whose laws act on one family of unknowns only, the entries with ``Zero`` laws of
    the other family as X1).  The eliminated H is used in the natural order of X2.  ``ValueError``
    naming the failed condition when no split gives the structure (D[X1, X1] ≠ 0, coupling not skew
    in X, H not banded or not symmetric)."""

    def __init__(self, D: Linear, B: MaximalMonotone, lam: float, **kw):
        lam = check_lambda(lam)
        if not isinstance(D, Linear):
            raise ValueError("D must be a monotone.Linear")
        X = D.space
        if not X.is_diagonal:
            raise ValueError("the banded path needs a diagonal (weighted) space")
        n = X.dim
        if B.space.dim != n:
            raise ValueError(f"D and B must act on the same space (dims {n}, {B.space.dim})")
        laws, scale, zfac = [], [], []
        for f in _factors(B):
            m = f.space.dim
            if isinstance(f, Zero):
                laws += [f] * m
                scale.append(np.ones(m))
                zfac.append(np.ones(m, bool))
            elif isinstance(f, Nemytskii):
                laws += list(f.laws)
                scale.append(np.broadcast_to(np.asarray(f.scale, float), (m,)))
                zfac.append(np.zeros(m, bool))
            else:
                raise ValueError(f"B must be a Product of Zero and Nemytskii factors, got a {type(f).__name__} factor")
        scale, zfac = np.concatenate(scale), np.concatenate(zfac)
        zero = np.array([isinstance(l, Zero) for l in laws])
        if zero.all():
            raise ValueError("B: every law of its Nemytskii factors is Zero, so (D + B) is linear: "
                             "resolve it with monotone.Linear (no law to eliminate)")
        M = sp.csr_matrix(D.matrix, dtype=float) if not sp.issparse(D.matrix) else D.matrix.tocsr()
        tried, err = [], None
        cands = [np.flatnonzero(zfac)]
        for I1 in cands + [None]:
            if I1 is None:
                I1 = _bipartite_X1(M, zero)
                if I1 is None or any(np.array_equal(I1, t) for t in tried):
                    break
            tried.append(I1)
            try:
                self._setup(M, X, I1, laws, scale, lam, kw)
                return
            except ValueError as exc:
                err = exc
        raise err if err is not None else ValueError("no two-block split of D found")

    def _setup(self, M, X, I1, laws, scale, lam, kw):
        el = TwoBlockElimination(M, X.weights, I1)        # in the variables x2 (the inclusion scales)
        I2 = np.arange(X.dim)[el.I2]
        laws2, s2 = [laws[i] for i in I2], scale[I2]
        self.inc = BandedInclusion(el.bands(lam), laws2, el.w2, lam, s2, **kw)
        self.elimination, self.lam, self.space = el, lam, X

    def solve(self, x, y0=None) -> ResolventResult:
        """J_λ x; ``y0`` an optional warm start (a full state of X)."""
        x = self.space.check_vector(x, "x")
        el = self.elimination
        r = self.inc.solve(el.rhs(x, self.lam), None if y0 is None else np.asarray(y0, float)[el.I2])
        y = el.back(x, r.value, self.lam)
        sel = np.zeros(self.space.dim)
        sel[el.I2] = r.info["selection"]
        r.value = y
        r.info["selection"] = sel
        r.method = "banded two-block elimination + " + r.method
        return r


_CACHE_KEY = "_banded_resolvents"


def _cached(owner, D, B, lam: float) -> tuple:
    """(solver or None, reason or None) for D + B at step λ, cached on ``owner`` (e.g. the ``Sum``)."""
    cache = owner.__dict__.setdefault(_CACHE_KEY, {})
    key = (id(D), id(B), float(lam))
    if key in cache:
        return cache[key]
    solver, reason = None, None
    if D is None or B is None:
        reason = "no linear part or no nonlinear part"
    else:
        try:
            solver = BandedResolvent(D, B, lam)
        except ValueError as exc:
            reason = str(exc)
    if len(cache) >= 8:
        cache.pop(next(iter(cache)))
    cache[key] = (solver, reason)
    return solver, reason


def banded_resolvent(owner, D, B, lam: float):
    """The (cached on ``owner``, e.g. the ``Sum``) :class:`BandedResolvent` of D + B for step λ,
    or None when the structure does not allow it (the reason: :func:`banded_resolvent_reason`)."""
    return _cached(owner, D, B, lam)[0]


def banded_resolvent_reason(owner, D, B, lam: float) -> str | None:
    """Why :func:`banded_resolvent` gave None for these arguments (None if it gave a solver); kept
    with the cached answer on ``owner``, not in global state."""
    return _cached(owner, D, B, lam)[1]
