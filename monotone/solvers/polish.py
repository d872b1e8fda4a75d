"""The active-set / Newton polish of y + lam M y + lam f = x, f ∈ B(y), B a product of scalar laws.

From a solver-accurate value (clarabel, Douglas--Rachford) the pieces of the laws' graphs
(``ScalarLaw.pieces``) nearest to it are identified and the inclusion is solved on them exactly
(one linear solve for polyhedral pieces, damped Newton with the barrier piece), then verified.
"""
from __future__ import annotations

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla

from monotone.laws.nemytskii import Nemytskii
from monotone.operators.maximal import Product
from monotone.operators.resolvent import ResolventResult
from monotone.laws.scalar import ScalarLaw
from monotone.laws.smooth import barrier, barrier_derivative

__all__ = ["ActiveSet", "flat_laws", "piece_table"]


def flat_laws(op, n: int):
    """Per coordinate (law, scale) lists of a polyhedral Product/Nemytskii/Zero, or None."""
    laws: list = [None] * n
    scale = np.ones(n)

    def walk(o, off):
        if o.is_zero:
            return True  # laws stay None = zero law
        if isinstance(o, Product):
            return all(walk(f, off + o.space.block(i).start) for i, f in enumerate(o.factors))
        if isinstance(o, Nemytskii):
            k = len(o.laws)
            laws[off:off + k] = list(o.laws)
            scale[off:off + k] = np.asarray(o.scale, float)
            return True
        if isinstance(o, ScalarLaw) and o.space.dim == 1:
            laws[off] = o
            return True
        return False

    if not walk(op, 0):
        return None
    return laws, scale


# a piece of a polyhedral graph in the (u, f) plane (the hook ScalarLaw.pieces):
#   kind 0: f = p + q u for u in [lo, hi];   kind 1: u = p, f in [lo, hi];   kind 2: barrier k u/(1-u^2)
_ZERO_PIECES = [(0, 0.0, 0.0, -np.inf, np.inf)]


def piece_table(laws):
    """Arrays (n, K) of piece parameters, padded with kind -1; None if some law is not polyhedral."""
    cache: dict[int, list] = {}
    plist = []
    for law in laws:
        key = id(law)
        if key not in cache:
            pcs = _ZERO_PIECES if law is None else law.pieces()
            if pcs is None:
                return None
            cache[key] = pcs
        plist.append(cache[key])
    K = max(len(p) for p in plist)
    n = len(plist)
    T = np.zeros((5, n, K))
    T[0] = -1
    for i, pcs in enumerate(plist):
        for j, pc in enumerate(pcs):
            T[:, i, j] = pc
    return T


def _select_pieces(T, u, f, exclude=None):
    """Index of the piece nearest to (u_i, f_i) for each coordinate (``exclude``: (rows, pieces)
    that must not be chosen -- the pieces whose ranges the last trial violated)."""
    kind, p, q, lo, hi = T
    uu, ff = u[:, None], f[:, None]
    # graph piece: distance to the segment, approximated by clipping u to [lo, hi]
    uc = np.clip(uu, lo, hi)
    d_graph = np.hypot(uu - uc, ff - (p + q * uc))
    fc = np.clip(ff, lo, hi)
    d_vert = np.hypot(uu - p, ff - fc)
    d = np.where(kind == 0, d_graph, np.where(kind == 1, d_vert, np.where(kind == 2, 0.0, np.inf)))
    if exclude is not None:
        d[exclude] = np.inf
    return np.argmin(d, axis=1)


def _barrier(k, u):
    """F(u) = k u / (1 - u^2) and F'(u) = k (1 + u^2) / (1 - u^2)^2 (the FunnelBarrier piece,
    :func:`monotone.laws.barrier`)."""
    return barrier(u, k), barrier_derivative(u, k)


def _polish(M: sp.csr_matrix, T, scale, x, lam, y, f, Wn, max_rounds: int = 20, newton_max: int = 60):
    """Active-set / Newton polish of y + lam M y + lam f = x, f_i ∈ F_i(s_i y_i).

    Each F_i is a union of pieces (the hook ``ScalarLaw.pieces``): linear graph pieces f = p + q u on [lo, hi],
    vertical pieces u = p with f ∈ [lo, hi], or the smooth barrier piece (kind 2).  For the
    pieces nearest to the current (u, f) the equations are solved (one linear solve if there is
    no smooth piece, else damped Newton); the pieces' ranges are then verified, and the pieces
    re-selected if they fail (primal-dual active set).  Returns (y, f, residual_norm, smooth) with
    f ∈ B(y) by construction, or None when the pieces do not settle.
    """
    n = y.size
    rows = np.arange(n)
    xs = 1.0 + np.abs(x).max()
    exclude = None
    tried: set[bytes] = set()
    for _ in range(max_rounds):
        sel = _select_pieces(T, scale * y, f, exclude)
        key = sel.tobytes()
        if key in tried:  # cycling: give up, the caller keeps its solver-accurate value
            return None
        tried.add(key)
        kind, p, q, lo, hi = (a[rows, sel] for a in T)
        V = kind == 1
        Sm = kind == 2
        G = ~V
        Gi, Vi = np.nonzero(G)[0], np.nonzero(V)[0]
        sG = scale[Gi]
        smG = Sm[Gi]
        y = y.copy()
        y[Vi] = p[V] / scale[V]
        if smG.any() and np.any(np.abs(sG[smG] * y[Gi][smG]) >= 1):
            return None
        dense = isinstance(M, np.ndarray)  # small problems: dense algebra (less overhead)
        MG = M[Gi]
        MGG = MG[:, Gi] if dense else MG[:, Gi].tocsc()
        bG = x[Gi] - (lam * (MG[:, Vi] @ y[Vi]) if Vi.size else 0.0)

        def fG(yG):
            u = sG * yG
            val, der = p[G] + q[G] * u, q[G] * sG
            if smG.any():
                fv, dv = _barrier(p[G][smG], u[smG])
                val = val.copy()
                val[smG], der = fv, der.copy()
                der[smG] = dv * sG[smG]
            return val, der

        yG = y[Gi]
        ok = False
        for _it in range(newton_max if smG.any() else 1):
            val, der = fG(yG)
            R = yG + lam * (MGG @ yG) + lam * val - bG
            try:
                if not Gi.size:
                    step = np.zeros(0)
                elif dense:
                    K = lam * MGG
                    K[np.diag_indices_from(K)] += 1.0 + lam * der
                    step = np.linalg.solve(K, R)
                else:
                    K = (sp.identity(Gi.size, format="csc") + lam * MGG + sp.diags(lam * der)).tocsc()
                    step = np.atleast_1d(spla.spsolve(K, R))
            except (RuntimeError, np.linalg.LinAlgError):
                return None
            if not np.all(np.isfinite(step)):
                return None
            t = 1.0
            if smG.any():  # damping: stay inside |u| < 1 on the barrier entries
                while t > 1e-12 and np.any(np.abs(sG[smG] * (yG - t * step)[smG]) >= 1):
                    t *= 0.5
            yG = yG - t * step
            if not smG.any() or np.max(np.abs(t * step)) <= 4 * np.finfo(float).eps * (1 + np.abs(yG).max()):
                ok = True
                break
        if not ok:
            return None
        y[Gi] = yG
        f = (x - y - lam * (M @ y)) / lam
        f[Gi] = fG(yG)[0]
        # verify: u in [lo, hi] on graph pieces, f in [lo, hi] on vertical pieces (to rounding)
        u = scale * y
        # rounding-level slack: in u on the scale of s x, in f on the scale of x / lam
        span = 1e-12 * (1.0 + np.abs(u).max() + np.abs(scale * x).max())
        spanV = 1e-12 * (1.0 + np.abs(f).max() + xs / lam)
        lin = G & ~Sm
        badG = lin & ((u < lo - span) | (u > hi + span))
        badV = V & ((f < lo - spanV) | (f > hi + spanV))
        if not badG.any() and not badV.any():
            # snap to the pieces exactly (moves by rounding only), then measure the residual
            uL = np.clip(u[lin], lo[lin], hi[lin])
            y[lin] = uL / scale[lin]
            f[lin] = p[lin] + q[lin] * uL
            f[Vi] = np.clip(f[Vi], lo[V], hi[V])
            r = x - y - lam * (M @ y) - lam * f
            return y, f, float(np.sqrt(max(np.dot(r, Wn @ r), 0.0))), bool(Sm.any())
        # primal-dual active set: re-select from the trial point, never the violated piece again
        bad = np.nonzero(badG | badV)[0]
        exclude = (bad, sel[bad])
        f = (x - y - lam * (M @ y)) / lam
    return None


class ActiveSet:
    """Active-set polish for y + lam M y + lam f = x, f ∈ B(y), B polyhedral (built once per B, M)."""

    def __init__(self, M: sp.csr_matrix, B, lam: float, Wn: sp.csr_matrix):
        self.M, self.lam, self.Wn = M, lam, Wn
        self.T = None
        fl = flat_laws(B, M.shape[0])
        if fl is not None:
            T = piece_table(fl[0])
            if T is not None:
                self.T, self.scale = T, fl[1]

    @property
    def available(self) -> bool:
        return self.T is not None

    def polish_from(self, x, y) -> ResolventResult | None:
        """Exact J_lam x from an approximation ``y``; None if B is not polyhedral or it fails."""
        if self.T is None:
            return None
        lam = self.lam
        f = (x - y - lam * (self.M @ y)) / lam
        M = self.M
        if M.shape[0] <= 400:
            if getattr(self, "_Md", None) is None:
                self._Md = M.toarray()
            M = self._Md
        out = _polish(M, self.T, self.scale, x, lam, y, f, self.Wn)
        if out is None:
            return None
        y, f, res, smooth = out
        xn = max(1.0, float(np.sqrt(max(np.dot(x, self.Wn @ x), 0.0))))
        if res > 1e-9 * xn:
            return None
        # polyhedral pieces and a rounding-level residual: exact; otherwise (barrier pieces, or a
        # larger residual) the measured residual r bounds the error, ||y - J x||_X <= ||r||_X
        # (y = J(x - r) exactly and J is nonexpansive)
        exact = (not smooth) and res <= 1e-12 * xn
        return ResolventResult(y, exact=exact, tol=res, method="Newton" if smooth else "active-set",
                               info={"residual": res})
