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
from monotone.laws.piecewise import Zero
from monotone.operators.linear import Linear
from monotone.laws.nemytskii import Nemytskii
from monotone.operators.maximal import MaximalMonotone, Product
from monotone.operators.resolvent import ResolventResult, check_lambda

__all__ = ["BandedResolvent", "banded_resolvent", "banded_resolvent_reason"]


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


class BandedResolvent:
    """(I + λ(D + B))⁻¹ for the two-block structure of the module docstring, by elimination to
    (R) and :class:`BandedInclusion`.  ``D``: a ``Linear`` on a diagonal space; ``B``: a
    ``Product`` of ``Zero`` and ``Nemytskii`` factors, or one ``Nemytskii``.  The split X = X1 × X2:
    first the ``Zero`` factors as X1; if that does not give the structure, the split of the graph
    of D into its two colour classes (:func:`_bipartite_X1`: e.g. a staggered grid whose laws act
    on one family of unknowns only, the entries with ``Zero`` laws of the other family as X1).
    The eliminated H is used in the natural order of X2.  ``ValueError`` naming the failed condition when no split gives
    the structure (D[X1, X1] ≠ 0, coupling not skew in X, H not banded or not symmetric)."""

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
            raise ValueError("B has no Nemytskii factor")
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
        n = X.dim
        mask = np.ones(n, bool)
        mask[I1] = False
        I2 = np.flatnonzero(mask)
        w = X.weights
        M11, M12 = M[I1][:, I1], M[I1][:, I2].tocsr()
        M21, M22 = M[I2][:, I1].tocsr(), M[I2][:, I2].tocsr()
        if M11.count_nonzero():
            raise ValueError("two-block form needs D[X1, X1] = 0 on the Zero block of B")
        W1, W2 = sp.diags(w[I1]), sp.diags(w[I2])
        C = (W2 @ M21 + (W1 @ M12).T)
        ref = max(abs(W2 @ M21).max() if M21.nnz else 0.0, 1e-300)
        if C.nnz and abs(C).max() > 1e-12 * ref:
            raise ValueError("D is not skew in the weights of X on the coupling of the two blocks")
        S22 = W2 @ M22
        if S22.nnz and abs(S22 - S22.T).max() > 1e-12 * max(abs(S22).max(), 1e-300):
            raise ValueError("D[X2, X2] is not symmetric in the weights of X")
        H = (W2 + lam * S22 + lam * lam * (M12.T @ W1 @ M12)).tocsr()
        laws2, s2, w2 = [laws[i] for i in I2], scale[I2], w[I2]
        inc = BandedInclusion(H, laws2, w2, lam, s2, **kw)
        self.inc = inc
        self.I1, self.I2, self.M12, self.M21, self.w2, self.lam, self.space = (as_slice(I1), as_slice(I2), M12, M21,
                                                                             w2, lam, X)
        self.n1 = I1.size

    def solve(self, x, y0=None) -> ResolventResult:
        """J_λ x; ``y0`` an optional warm start (a full state of X)."""
        x = self.space.check_vector(x, "x")
        lam = self.lam
        x1, x2 = x[self.I1], x[self.I2]
        b = self.w2 * (x2 - lam * (self.M21 @ x1)) if self.n1 else self.w2 * x2
        r = self.inc.solve(b, None if y0 is None else np.asarray(y0, float)[self.I2])
        v2, f2 = r.value, r.info["selection"]
        y = np.empty(self.space.dim)
        y[self.I2] = v2
        if self.n1:
            y[self.I1] = x1 - lam * (self.M12 @ v2)
        sel = np.zeros(self.space.dim)
        sel[self.I2] = f2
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
