r"""Resolvents that need a solver (Minty, Thm 2.2: (I + lam A)^{-1} is defined on all of X).

Closed forms live with the operators (``monotone/operators.py``).  This module provides the
solver-based paths for the resolvent J_lam x = (I + lam A)^{-1} x, each returning a
:class:`~monotone.operators.ResolventResult` that says whether the value is exact (to rounding)
or solver-accurate, and to what tolerance.

Which path each operator takes
------------------------------
* ``ScalarLaw`` / ``Nemytskii`` / ``Product`` / ``Translate`` / ``Scaled``: the closed form of
  ``op.resolve`` (exact).  :func:`prox_clarabel` (or ``op.resolve(x, lam, method="clarabel")``)
  solves the proximal problem (P) below with clarabel instead -- solver-accurate.  Conic forms:
  Coulomb (epigraph t >= |u|, viscous part in P), NormalCone (bounds, equality if lo = hi),
  Relay (u = p - m, p, m >= 0), DeadZone (r >= |u| - w, r >= 0, cost r^2), Saturation (Huber as
  inf-convolution: min_a (k/2) a^2 + M|u - a|), FunnelBarrier (two exponential cones
  (r, 1, 1 -+ u)), Zero (nothing), a Sum of these (sum of potentials), a symmetric monotone
  ``Linear`` (quadratic).  ``MonotoneFunction`` (and any law without one of these forms) has no
  conic form: ``ValueError``.
* ``Sum`` D + B (D = ``S.linear_part()``, B = ``S.nonlinear_part()``), :func:`resolve_sum`:

  - ``method="clarabel"``: :class:`ConicResolvent`.  If B is Zero on a set I1 of blocks with
    D[I1, I1] = 0 (the two-block form of first-order wave systems; for the drill string
    I1 = tau, I2 = (L, L_b)) the I1 unknowns are eliminated and one SPD conic program in the
    I2 unknowns is solved; if D is symmetric monotone (I1 = {}) nothing is eliminated.  For any
    other monotone D (general skew D, or no block to eliminate) the *gap form* of the monotone
    variational inequality is solved instead (below; needs conic forms of phi and of its
    conjugate phi*: Coulomb, NormalCone, Relay, DeadZone, Saturation, Zero).  Built once per
    (D, B, lam), re-solved with only q (and b) updated.
  - ``method="splitting"``: :class:`SplittingResolvent`, Douglas--Rachford on F = (I + lam D) - x
    and lam B (one sparse LU per lam, the closed-form resolvent of B per iteration), for any
    monotone ``Linear`` D and any B with a resolvent.
  - ``method=None``: the two-block / symmetric clarabel program when the structure and a conic
    form exist (robust, iteration count independent of n and lam); else Douglas--Rachford
    (+ polish; fastest for moderate lam ||D||), capped at 500 iterations, falling back to the
    clarabel gap form when it stalls.
  - ``polish=True`` (default in :func:`resolve_sum`): when every law of B is polyhedral
    (Coulomb, NormalCone, Relay, DeadZone, Saturation, Zero) a primal-dual active-set step on
    the pieces of the graphs, identified from the solver's value, solves the inclusion exactly
    (``exact=True``, ``tol`` = the measured residual, rounding level); with FunnelBarrier laws a
    damped Newton iteration on the smooth pieces does the same (``exact=False``, ``tol`` = the
    measured residual, a rigorous error bound).  If the polish cannot verify its pieces, the
    solver-accurate value is returned unchanged.
* ``Sum`` without a linear part and several nonlinear terms: the proximal problem of the summed
  potentials (clarabel).

Tolerances: clarabel runs at tol_gap_abs = tol_gap_rel = tol_feas = 1e-12 for QP/SOCP and the
gap form (whose objective carries the constant offset ||x||_X^2, so that the relative gap is
meaningful: E itself has optimal value 0, and without the offset clarabel needed 66 iterations
at n = 1e4 and failed at n = 1e5; with it, 15-18 at every n), and 1e-8
when exponential cones are present (clarabel does not reliably reach "Solved" at 1e-12 on exp
cones: 5 of 60 random barrier problems ended "AlmostSolved").  Any status other than ``Solved``
(and a "Solved" point with NaN/inf entries, reported as status "NonFiniteSolution") raises
``ConvergenceError`` (a ``RuntimeError``) carrying clarabel's status in its message and as the
attributes ``status``, ``iterations``, ``method``; Douglas--Rachford's iteration cap raises it
with status "MaxIterations", a NaN from B's resolvent inside the splitting with "NonFinite" --
with one exception: with ``polish=True`` an "AlmostSolved" point is used as the start of the polish, and
returned only if the polish then verifies the inclusion exactly (independently of clarabel).

Derivation of the proximal problem (weighted spaces, scaled Nemytskii)
----------------------------------------------------------------------
On X = (R^n, <x, y> = x^T W y) an operator B is the subdifferential of a convex Phi *in the
inner product of X* when W B = \partial_E Phi_E (Euclidean subdifferential of Phi_E).  For a
Nemytskii relation (B y)_i = F_i(s_i y_i) (eq. (3.1)) with F_i = \partial phi_i, s_i > 0 and
diagonal W, Phi_E(y) = sum_i w_i phi_i(s_i y_i) / s_i, because
\partial/\partial y_i [w_i phi_i(s_i y_i)/s_i] = w_i F_i(s_i y_i).  The resolvent inclusion
y + lam B(y) ∋ x, multiplied by W, is the optimality condition of

    min_y  1/2 y^T W y - (W x)^T y + lam Phi_E(y).                                    (P)

For the drill string (L block: w_j = Delta_j / rho_j, s_j = 1/rho_j) this is
lam sum_j Delta_j phi_d(v_j), the discrete dissipation potential.

Two-block elimination (D + B)
-----------------------------
With index sets I1 (B = 0 there, M11 = 0) and I2 (the rest),
y1 = x1 - lam M12 y2 and (I + lam M22 - lam^2 M21 M12) y2 + lam B2(y2) ∋ x2 - lam M21 x1.
Multiplying by W2 gives H y2 + lam W2 B2(y2) ∋ W2 (x2 - lam M21 x1) with
H = W2 (I + lam M22 - lam^2 M21 M12).  When D is skew in X, W2 M21 = -(W1 M12)^T, so
H = W2 + lam W2 M22 + lam^2 M12^T W1 M12, symmetric positive definite (M22 = 0 or W2 M22
symmetric PSD), and (P) with W replaced by H is the conic program solved.  The structure is
detected from the matrix: H must be symmetric to rounding.

Gap form (general monotone D)
-----------------------------
With F(y) = W((I + lam M) y - x) (strongly monotone) the inclusion is 0 ∈ F(y) + lam dPhi_E(y).
By Fenchel--Young, E(y) = <F(y), y> + lam Phi_E(y) + (lam Phi_E)^*(-F(y)) >= 0 with equality
exactly at y = J_lam x, and E(y) >= <F(y) - F(y*), y - y*> >= ||y - y*||_X^2.  E is convex and
conic-representable ((c phi(s .))^* = c phi^*(. / (c s)) with phi^* again one of the laws:
Coulomb <-> DeadZone / NormalCone, NormalCone <-> Relay, Saturation -> NormalCone + viscous,
Zero -> {0}), so clarabel minimises it with an auxiliary z = W x - (W + lam W M) y (a zero-cone
row block whose right-hand side is updated with x).  The reported bound is sqrt(E(y)).  For
polyhedral B this is the convex QP form of the monotone (mixed) LCP; it stays robust where the
splitting stalls (lam ||D|| >> 1).

Error bounds reported
---------------------
(P) is strongly convex with modulus 1 in the norm of X (in the reduced problem
y^T H y >= ||y||_X^2 with equality for skew D), so the clarabel duality gap g bounds the error:
||y - J_lam x||_X <= sqrt(2 g).  That is the ``tol`` of a clarabel result.  For the splitting,
the iterate w and the element b = (v - w)/(gamma lam) ∈ B(w) produced by the resolvent of B
give the inclusion residual r = x - w - lam D w - lam b, and w = J_lam(x - r) exactly, so
||w - J_lam x||_X <= ||r||_X (nonexpansiveness): that is the ``tol`` of a splitting result.
A polished result carries the measured residual ||r||_X, r = x - y - lam D y - lam b with
b ∈ B(y) built from the identified pieces (rounding level; ``exact=True`` for polyhedral B).
"""
from __future__ import annotations

import weakref
from dataclasses import dataclass
from typing import Any

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla

from . import operators as _ops
from .operators import ConvergenceError, MaximalMonotone, ResolventResult, ScalarLaw, check_lambda
from .spaces import Space

__all__ = [
    "ConicResolvent",
    "prox_clarabel",
    "TwoBlockStructure",
    "two_block_structure",
    "SplittingResolvent",
    "resolve_sum",
]

DEFAULT_TOL = 1e-12
"""clarabel stopping tolerances (tol_gap_abs, tol_gap_rel, tol_feas) used by default."""
DEFAULT_TOL_EXP = 1e-8
"""... and for programs with exponential cones (FunnelBarrier), followed by the Newton polish."""
DEFAULT_TOL_GAP = 1e-12
"""... and for the gap form (relative to the offset ||x||_X^2 of its objective)."""


def _failure(msg: str, *, status: str | None = None, iterations: int | None = None,
             method: str | None = None) -> ConvergenceError:
    """A :class:`~monotone.operators.ConvergenceError` carrying the solver's outcome as attributes:
    ``status`` (clarabel's status name, e.g. ``"MaxIterations"``, ``"NumericalError"``, or
    ``"MaxIterations"`` for the Douglas--Rachford cap), ``iterations`` and ``method``, so that a
    caller (``implicit_euler``, a sweep) can report it without parsing the message."""
    exc = ConvergenceError(msg)
    exc.status, exc.iterations, exc.method = status, iterations, method
    return exc


def _status_name(status) -> str:
    """``SolverStatus.MaxIterations`` -> ``"MaxIterations"``."""
    s = str(status)
    return s.rsplit(".", 1)[-1]


# ------------------------------------------------------------------------------------------------
# helpers: classes of the core (looked up lazily: engineer "core" adds them concurrently)
# ------------------------------------------------------------------------------------------------
def _cls(name: str):
    return getattr(_ops, name, None)


def _isinst(obj, name: str) -> bool:
    c = _cls(name)
    return c is not None and isinstance(obj, c)


def _weights_of(space: Space):
    """1-D diagonal weights, or the dense Gram matrix."""
    return space.weights if space.is_diagonal else np.asarray(space.gram_matrix(), float)


def _sub_gram(w, idx: np.ndarray):
    if np.ndim(w) == 1:
        return sp.diags(w[idx]).tocsr()
    return sp.csr_matrix(w[np.ix_(idx, idx)])


def _as_sparse(M) -> sp.csr_matrix:
    return M.tocsr().astype(float) if sp.issparse(M) else sp.csr_matrix(np.asarray(M, float))


# ------------------------------------------------------------------------------------------------
# conic model builder
# ------------------------------------------------------------------------------------------------
class _ConicBuilder:
    """Accumulates min 1/2 z^T P z + q^T z  s.t.  A z + s = b, s in K  (clarabel's standard form).

    Variables 0..nvar0-1 are the unknowns y; epigraph/auxiliary variables are appended.
    """

    def __init__(self, nvar0: int):
        self.nvar = nvar0
        self.P: list[tuple[np.ndarray, np.ndarray, np.ndarray]] = []
        self.q: list[tuple[np.ndarray, np.ndarray]] = []
        self.rows: dict[str, list] = {"zero": [], "nonneg": [], "exp": []}
        self.nrows = {"zero": 0, "nonneg": 0, "exp": 0}

    def new_vars(self, k: int) -> np.ndarray:
        idx = np.arange(self.nvar, self.nvar + k)
        self.nvar += k
        return idx

    def quad(self, idx, vals):
        """Add 1/2 sum vals_i z_idx_i^2 (diagonal P entries)."""
        idx = np.asarray(idx, int)
        self.P.append((idx, idx, np.broadcast_to(np.asarray(vals, float), idx.shape).copy()))

    def lin(self, idx, vals):
        idx = np.asarray(idx, int)
        self.q.append((idx, np.broadcast_to(np.asarray(vals, float), idx.shape).copy()))

    def rows_(self, cone: str, nrows: int, r, c, v, b):
        """Add ``nrows`` rows of cone type ``cone``: entries (r, c, v) with local row index r."""
        base = self.nrows[cone]
        self.rows[cone].append((np.asarray(r, int) + base, np.asarray(c, int), np.asarray(v, float),
                                np.asarray(b, float)))
        self.nrows[cone] += nrows
        return base

    def leq(self, terms: list[tuple[np.ndarray, np.ndarray]], rhs):
        """Rows sum_k coef_k * z_{col_k} <= rhs (elementwise over m rows): nonnegative cone."""
        m = np.size(rhs)
        r = np.concatenate([np.arange(m)] * len(terms))
        c = np.concatenate([np.asarray(col, int) for col, _ in terms])
        v = np.concatenate([np.broadcast_to(np.asarray(co, float), (m,)) for _, co in terms])
        self.rows_("nonneg", m, r, c, v, np.broadcast_to(np.asarray(rhs, float), (m,)))

    def eq(self, terms, rhs):
        m = np.size(rhs)
        r = np.concatenate([np.arange(m)] * len(terms))
        c = np.concatenate([np.asarray(col, int) for col, _ in terms])
        v = np.concatenate([np.broadcast_to(np.asarray(co, float), (m,)) for _, co in terms])
        self.rows_("zero", m, r, c, v, np.broadcast_to(np.asarray(rhs, float), (m,)))

    def assemble(self, P0: sp.spmatrix):
        import clarabel

        n = self.nvar
        P0 = sp.triu(P0).tocoo()
        rows = [P0.row] + [a for a, _, _ in self.P]
        cols = [P0.col] + [b for _, b, _ in self.P]
        vals = [P0.data] + [c for _, _, c in self.P]
        P = sp.csc_matrix((np.concatenate(vals), (np.concatenate(rows), np.concatenate(cols))), shape=(n, n))
        P = sp.triu(P).tocsc()  # clarabel reads the upper triangle of the symmetric P
        P.sum_duplicates()
        q = np.zeros(n)
        for idx, v in self.q:
            np.add.at(q, idx, v)
        blocks, bs, cones, off = [], [], [], 0
        for cone in ("zero", "nonneg", "exp"):
            m = self.nrows[cone]
            if m == 0:
                continue
            rr = np.concatenate([a for a, _, _, _ in self.rows[cone]]) + off
            cc = np.concatenate([b for _, b, _, _ in self.rows[cone]])
            vv = np.concatenate([c for _, _, c, _ in self.rows[cone]])
            blocks.append((rr, cc, vv))
            bs.append(np.concatenate([d for _, _, _, d in self.rows[cone]]))
            if cone == "zero":
                cones.append(clarabel.ZeroConeT(m))
            elif cone == "nonneg":
                cones.append(clarabel.NonnegativeConeT(m))
            else:
                cones.extend(clarabel.ExponentialConeT() for _ in range(m // 3))
            off += m
        if blocks:
            A = sp.csc_matrix((np.concatenate([v for _, _, v in blocks]),
                               (np.concatenate([r for r, _, _ in blocks]), np.concatenate([c for _, c, _ in blocks]))),
                              shape=(off, n))
            A.sum_duplicates()
            b = np.concatenate(bs)
        else:  # clarabel needs at least the shapes; an empty zero cone is accepted
            A = sp.csc_matrix((0, n))
            b = np.zeros(0)
        return P, q, A, b, cones


# -- potentials of scalar laws ------------------------------------------------------------------
def _law_group_terms(B: _ConicBuilder, laws: list, cols: np.ndarray, s: np.ndarray, c: np.ndarray):
    """Add c_i * phi_i(s_i y_{cols_i}) for laws of one class (c_i = lam w_i / s_i)."""
    law0 = laws[0]
    name = getattr(law0, "spec_name", type(law0).__name__)
    m = cols.size
    if name == "Zero":
        return
    if name == "Coulomb":
        a = np.array([l.level for l in laws], float)
        b = np.array([l.viscous for l in laws], float)
        if np.any(b > 0):  # (b/2) u^2 with u = s y
            B.quad(cols, c * b * s * s)
        k = a > 0
        if np.any(k):  # a |u| = a s |y| <= a s t, t >= |y|  (s > 0)
            t = B.new_vars(int(k.sum()))
            B.lin(t, c[k] * a[k] * s[k])
            B.leq([(cols[k], 1.0), (t, -1.0)], np.zeros(t.size))
            B.leq([(cols[k], -1.0), (t, -1.0)], np.zeros(t.size))
        return
    if name == "NormalCone":  # indicator of [lo, hi] + (viscous/2) u^2
        lo = np.array([l.lo for l in laws], float)
        hi = np.array([l.hi for l in laws], float)
        b = np.array([getattr(l, "viscous", 0.0) for l in laws], float)
        if np.any(b > 0):
            B.quad(cols, c * b * s * s)
        pt = lo == hi
        if np.any(pt):
            B.eq([(cols[pt], s[pt])], lo[pt])
        k = np.isfinite(hi) & ~pt
        if np.any(k):
            B.leq([(cols[k], s[k])], hi[k])
        k = np.isfinite(lo) & ~pt
        if np.any(k):
            B.leq([(cols[k], -s[k])], -lo[k])
        return
    if name == "Relay":  # support function hi max(u, 0) + lo min(u, 0) of [lo, hi]
        lo = np.array([l.lo for l in laws], float)
        hi = np.array([l.hi for l in laws], float)
        fl, fh = np.isfinite(lo), np.isfinite(hi)
        k = fl & fh  # u = p - m, p, m >= 0, cost hi p - lo m
        if np.any(k):
            p = B.new_vars(int(k.sum()))
            mm = B.new_vars(int(k.sum()))
            B.lin(p, c[k] * hi[k])
            B.lin(mm, -c[k] * lo[k])
            B.eq([(cols[k], s[k]), (p, -1.0), (mm, 1.0)], np.zeros(p.size))
            B.leq([(p, -1.0)], np.zeros(p.size))
            B.leq([(mm, -1.0)], np.zeros(p.size))
        k = fl & ~fh  # hi = inf: u <= 0, cost lo u
        if np.any(k):
            B.lin(cols[k], c[k] * lo[k] * s[k])
            B.leq([(cols[k], s[k])], np.zeros(int(k.sum())))
        k = ~fl & fh  # lo = -inf: u >= 0, cost hi u
        if np.any(k):
            B.lin(cols[k], c[k] * hi[k] * s[k])
            B.leq([(cols[k], -s[k])], np.zeros(int(k.sum())))
        k = ~fl & ~fh  # u = 0
        if np.any(k):
            B.eq([(cols[k], s[k])], np.zeros(int(k.sum())))
        return
    if name == "DeadZone":  # phi(u) = (k/2) max(|u| - w, 0)^2 = min (k/2) r^2, r >= |u| - w, r >= 0
        w = np.array([l.width for l in laws], float)
        kk = np.array([getattr(l, "slope", 1.0) for l in laws], float)
        r = B.new_vars(m)
        B.quad(r, c * kk)
        B.leq([(cols, s), (r, -1.0)], w)
        B.leq([(cols, -s), (r, -1.0)], w)
        B.leq([(r, -1.0)], np.zeros(m))
        return
    if name == "Saturation":  # F = clip(k u, -M, M): Huber phi(u) = min_a (k/2) a^2 + M |u - a|
        M = np.array([l.level for l in laws], float)
        kk = np.array([getattr(l, "slope", 1.0) for l in laws], float)
        a = B.new_vars(m)
        t = B.new_vars(m)
        B.quad(a, c * kk)
        B.lin(t, c * M)
        B.leq([(cols, s), (a, -1.0), (t, -1.0)], np.zeros(m))
        B.leq([(cols, -s), (a, 1.0), (t, -1.0)], np.zeros(m))
        return
    if name == "FunnelBarrier":  # phi(e) = -(k/2) [log(1 - e) + log(1 + e)]; (r, 1, 1 -+ e) in K_exp
        kk = np.array([l.k for l in laws], float)
        r1 = B.new_vars(m)
        r2 = B.new_vars(m)
        B.lin(r1, -0.5 * c * kk)
        B.lin(r2, -0.5 * c * kk)
        rows, cols_, vals, rhs = [], [], [], []
        for j, (rr, sign) in enumerate(((r1, 1.0), (r2, -1.0))):
            base = 3 * np.arange(m) + 3 * m * j
            # cone vector (x, y, z) = b - A z:  x = r, y = 1, z = 1 - sign * s * e
            rows += [base, base + 2]
            cols_ += [rr, cols]
            vals += [-np.ones(m), sign * s]
        b = np.tile([0.0, 1.0, 1.0], 2 * m)
        B.rows_("exp", 6 * m, np.concatenate(rows), np.concatenate(cols_), np.concatenate(vals), b)
        return
    if name == "MonotoneFunction":
        raise ValueError("prox_clarabel: MonotoneFunction has no conic (QP/SOCP/exp-cone) form of its "
                         "potential; use its closed-form resolvent (op.resolve) or method='splitting'")
    raise ValueError(f"prox_clarabel: no conic form is known for the scalar law {name}; "
                     "supported: Coulomb, NormalCone, DeadZone, Saturation, FunnelBarrier, Zero")


def _scalar_terms(B: _ConicBuilder, laws: list, cols: np.ndarray, scale: np.ndarray, w: np.ndarray, lam: float):
    """Nemytskii potential lam * sum_i w_i phi_i(s_i y_i) / s_i on variables ``cols``."""
    if np.any(cols < 0):
        raise ValueError("prox_clarabel: a nonzero law acts on an eliminated (Zero) block")
    groups: dict[type, list[int]] = {}
    for i, law in enumerate(laws):
        groups.setdefault(type(law), []).append(i)
    for _, idx in groups.items():
        idx = np.asarray(idx, int)
        s = scale[idx]
        _law_group_terms(B, [laws[i] for i in idx], cols[idx], s, lam * w[idx] / s)


def _potential_terms(B: _ConicBuilder, op, cols: np.ndarray, w, lam: float):
    """Add lam * Phi_E(y) (Euclidean potential with W op = d Phi_E) of ``op`` on ``cols``."""
    if np.ndim(w) == 2 and not np.any(w - np.diag(np.diag(w))):  # a diagonal block of a Gram matrix
        w = np.diag(w).copy()
    if _isinst(op, "Zero"):
        return
    if _isinst(op, "Product"):
        for i, f in enumerate(op.factors):
            sl = op.space.block(i)
            wi = w[sl] if np.ndim(w) == 1 else w[sl, sl]
            _potential_terms(B, f, cols[sl], wi, lam)
        return
    if _isinst(op, "Translate"):
        A, f = _translate_parts(op)
        if np.any(cols < 0):
            raise ValueError("prox_clarabel: a Translate acts on an eliminated (Zero) block")
        Wf = w * f if np.ndim(w) == 1 else w @ f
        B.lin(cols, lam * Wf)
        _potential_terms(B, A, cols, w, lam)
        return
    if _isinst(op, "Scaled"):  # c A = d(c Phi)
        _potential_terms(B, op.operator, cols, w, lam * float(op.c))
        return
    if _isinst(op, "Sum") and op.linear_part() is None:  # several potentials: Phi_1 + Phi_2 + ...
        for t in op.terms:
            _potential_terms(B, t, cols, w, lam)
        if op.shift is not None:
            Wf = w * op.shift if np.ndim(w) == 1 else w @ op.shift
            if np.any(cols < 0):
                raise ValueError("prox_clarabel: a shift acts on an eliminated (Zero) block")
            B.lin(cols, lam * Wf)
        return
    if _isinst(op, "Nemytskii"):
        if np.ndim(w) != 1:
            raise ValueError("prox_clarabel: a Nemytskii relation needs a diagonally weighted space")
        scale = np.ones(len(op.laws)) if op.scale is None else np.asarray(op.scale, float)
        _scalar_terms(B, list(op.laws), cols, scale, w, lam)
        return
    if isinstance(op, ScalarLaw):
        if np.ndim(w) != 1:
            raise ValueError("prox_clarabel: a scalar law needs a diagonally weighted space")
        _scalar_terms(B, [op] * cols.size, cols, np.ones(cols.size), w, lam)
        return
    if _isinst(op, "Linear"):
        Wm = np.diag(w) if np.ndim(w) == 1 else w
        S = _as_sparse(sp.csr_matrix(Wm) @ _as_sparse(op.matrix))
        if abs(S - S.T).max() > 1e-12 * max(abs(S).max(), 1e-300):
            raise ValueError("prox_clarabel: a Linear part of B must be symmetric in the inner product "
                             "of X (W M symmetric) to be a potential; put skew parts in D")
        if np.any(cols < 0):
            raise ValueError("prox_clarabel: a Linear part of B acts on an eliminated block")
        S = S.tocoo()
        B.P.append((cols[S.row], cols[S.col], lam * S.data))  # triu is taken in assemble
        return
    raise ValueError(f"prox_clarabel: {type(op).__name__} has no known conic (QP/SOCP/exp-cone) form; "
                     "supported: Zero, scalar laws with a convex potential, Nemytskii, Product, Translate, "
                     "symmetric monotone Linear")


class _Spec:
    """A scalar law given by name and parameters (conjugates of the core laws, for the gap form)."""

    def __init__(self, spec_name: str, **params):
        self.spec_name = spec_name
        self.__dict__.update(params)


def _conjugate_spec(law):
    """The law whose potential is phi* (Fenchel conjugate of the potential phi of ``law``)."""
    name = type(law).__name__
    if name == "Zero":  # phi = 0: phi* = indicator of {0}
        return _Spec("NormalCone", lo=0.0, hi=0.0, viscous=0.0)
    if name == "Coulomb":  # a|u| + b u^2/2: phi* = (1/2b) max(|z| - a, 0)^2, or indicator |z| <= a
        if law.viscous > 0:
            return _Spec("DeadZone", width=law.level, slope=1.0 / law.viscous)
        return _Spec("NormalCone", lo=-law.level, hi=law.level, viscous=0.0)
    if name == "NormalCone" and getattr(law, "viscous", 0.0) == 0.0:  # support function of [lo, hi]
        return _Spec("Relay", lo=law.lo, hi=law.hi)
    if name == "Relay":
        return _Spec("NormalCone", lo=law.lo, hi=law.hi, viscous=0.0)
    if name == "DeadZone":  # (k/2) max(|u| - w, 0)^2: phi* = w|z| + z^2/(2k)
        return _Spec("Coulomb", level=law.width, viscous=1.0 / law.slope)
    if name == "Saturation":  # Huber: phi* = z^2/(2k) + indicator |z| <= M
        return _Spec("NormalCone", lo=-law.level, hi=law.level, viscous=1.0 / law.slope)
    raise ValueError(f"clarabel gap form: no conic form of the conjugate potential of {name}; "
                     "supported: Coulomb, NormalCone, Relay, DeadZone, Saturation, Zero")


def _conjugate_terms(B: _ConicBuilder, op, zcols: np.ndarray, w, lam: float):
    """Add (lam Phi_E)^*(z) on the variables ``zcols`` (Phi_E the potential of ``op``).

    For an entry c phi(s y) with c = w / s: (lam c phi(s .))^*(z) = lam c phi^*(z / (lam w)).
    """
    if np.ndim(w) == 2 and not np.any(w - np.diag(np.diag(w))):
        w = np.diag(w).copy()
    if _isinst(op, "Zero"):
        B.eq([(zcols, 1.0)], np.zeros(zcols.size))
        return
    if _isinst(op, "Product"):
        for i, f in enumerate(op.factors):
            sl = op.space.block(i)
            _conjugate_terms(B, f, zcols[sl], w[sl] if np.ndim(w) == 1 else w[sl, sl], lam)
        return
    if _isinst(op, "Scaled"):
        _conjugate_terms(B, op.operator, zcols, w, lam * float(op.c))
        return
    if _isinst(op, "Nemytskii") or (isinstance(op, ScalarLaw) and op.space.dim == 1):
        if np.ndim(w) != 1:
            raise ValueError("clarabel gap form: a Nemytskii relation needs a diagonally weighted space")
        laws = list(op.laws) if _isinst(op, "Nemytskii") else [op]
        scale = np.asarray(getattr(op, "scale", None) if _isinst(op, "Nemytskii") else [1.0], float)
        specs = [_conjugate_spec(l) for l in laws]
        groups: dict[str, list[int]] = {}
        for i, sp_ in enumerate(specs):
            groups.setdefault(sp_.spec_name, []).append(i)
        for _, idx in groups.items():
            idx = np.asarray(idx, int)
            _law_group_terms(B, [specs[i] for i in idx], zcols[idx], 1.0 / (lam * w[idx]), lam * w[idx] / scale[idx])
        return
    raise ValueError(f"clarabel gap form: {type(op).__name__} is not supported (Zero, Nemytskii, Product, "
                     "Scaled of Coulomb / NormalCone / Relay / DeadZone / Saturation laws)")


def _translate_parts(op):
    A = getattr(op, "operator", None)
    if A is None:
        A = getattr(op, "A", None)
    f = getattr(op, "shift", None)
    if f is None:
        f = getattr(op, "f", None)
    if A is None or f is None:
        raise ValueError("Translate: cannot read its operator and shift")
    return A, np.asarray(f, float)


# ------------------------------------------------------------------------------------------------
# structure of D + B
# ------------------------------------------------------------------------------------------------
@dataclass
class TwoBlockStructure:
    """Index sets and blocks of D = [[0, M12], [M21, M22]] w.r.t. (I1 | I2), B = 0 on I1.

    ``I1`` may be empty (D symmetric monotone: no elimination).  ``H_of(lam)`` is the SPD matrix
    W2 (I + lam M22 - lam^2 M21 M12) of the reduced problem.
    """

    I1: np.ndarray
    I2: np.ndarray
    M12: sp.csr_matrix
    M21: sp.csr_matrix
    M22: sp.csr_matrix
    W2: sp.csr_matrix

    def H_of(self, lam: float) -> sp.csr_matrix:
        n2 = self.I2.size
        inner = sp.identity(n2, format="csr") + lam * self.M22
        if self.I1.size:
            inner = inner - lam * lam * (self.M21 @ self.M12)
        return (self.W2 @ inner).tocsr()


def _zero_indices(op, offset: int = 0) -> list[np.ndarray]:
    """Coordinates on which ``op`` is the Zero operator (whole Zero factors of Products)."""
    if _isinst(op, "Zero"):
        return [np.arange(offset, offset + op.space.dim)]
    if _isinst(op, "Product"):
        out = []
        for i, f in enumerate(op.factors):
            out += _zero_indices(f, offset + op.space.block(i).start)
        return out
    if _isinst(op, "Sum") and op.linear_part() is None and op.shift is None and op.terms:
        # a sum is zero where every term is
        sets = [set(np.concatenate(z).tolist()) if z else set() for z in
                (_zero_indices(t, offset) for t in op.terms)]
        common = sorted(set.intersection(*sets))
        return [np.array(common, int)] if common else []
    return []


def two_block_structure(D, B, lam: float | None = None) -> TwoBlockStructure:
    """Detect the two-block form of ``D + B`` (D a ``Linear``) or raise ``ValueError`` with the reason.

    I1 = the coordinates of the Zero factors of B; requires D[I1, I1] = 0, the Gram matrix
    block diagonal w.r.t. (I1, I2), and H = W2 (I + lam M22 - lam^2 M21 M12) symmetric
    (true for skew D with M22 = 0); ``lam`` defaults to 1 for the symmetry test.
    """
    X = D.space
    n = X.dim
    M = _as_sparse(D.matrix)
    if M.shape != (n, n):
        raise ValueError(f"D.matrix must have shape ({n}, {n}), got {M.shape}")
    if B.space.dim != n:
        raise ValueError(f"D and B must act on the same space: dims {n} and {B.space.dim}")
    z = _zero_indices(B)
    I1 = np.unique(np.concatenate(z)) if z else np.zeros(0, int)
    mask = np.ones(n, bool)
    mask[I1] = False
    I2 = np.nonzero(mask)[0]
    W = _weights_of(X)
    if I1.size:
        if M[I1][:, I1].count_nonzero():
            raise ValueError("two-block form needs D[I1, I1] = 0 on the Zero block of B")
        if np.ndim(W) == 2 and np.abs(W[np.ix_(I1, I2)]).max() > 0:
            raise ValueError("two-block form needs a Gram matrix block diagonal w.r.t. the Zero block")
    st = TwoBlockStructure(I1, I2, M[I1][:, I2].tocsr(), M[I2][:, I1].tocsr(), M[I2][:, I2].tocsr(),
                           _sub_gram(W, I2))
    H = st.H_of(1.0 if lam is None else float(lam))
    asym = abs(H - H.T).max() if H.nnz else 0.0
    if asym > 1e-10 * max(abs(H).max(), 1e-300):
        what = ("D is not skew in X on the coupling, or D[I2, I2] is not symmetric in X"
                if I1.size else "B has no Zero block to eliminate and D is not symmetric in X")
        raise ValueError(f"no two-block form: the reduced matrix is not symmetric ({what}); "
                         "use method='splitting'")
    return st


# ------------------------------------------------------------------------------------------------
# clarabel resolvent (built once, re-solved)
# ------------------------------------------------------------------------------------------------
class ConicResolvent:
    r"""(I + lam (D + B))^{-1} as a clarabel conic program built once and re-solved (Thm 2.2).

    ``D`` is ``None`` (proximal problem (P) of B, B = \partial Phi in X) or a monotone
    ``Linear``: with the two-block structure of :func:`two_block_structure` the Zero blocks are
    eliminated (``form="two-block"``), otherwise the gap form of the monotone VI is solved
    (``form="gap"``); ``form="auto"`` picks the first that applies.  ``B`` must have a conic
    potential (and, for the gap form, a conic conjugate).  Only q (and, in the gap form, b)
    depend on x, so each :meth:`solve` updates them and re-solves.

    Parameters
    ----------
    B, lam, D:
        the operator, resolvent parameter lam > 0, optional linear part.
    tol:
        clarabel tol_gap_abs = tol_gap_rel = tol_feas; default ``DEFAULT_TOL`` = 1e-12 for
        QP/SOCP, ``DEFAULT_TOL_EXP`` = 1e-8 when exponential cones are present (clarabel does not
        reliably reach 1e-12 on them; the Newton polish of :meth:`solve` recovers full accuracy).
    max_iter:
        clarabel iteration cap; a non-``Solved`` status raises ``ConvergenceError`` (a
        ``RuntimeError``) carrying clarabel's status (message and ``.status``).
    n:
        length of x when ``B`` is a scalar law acting elementwise.
    form:
        "auto" | "two-block" | "gap" (see above).
    """

    def __init__(self, B: MaximalMonotone, lam: float, D=None, *, tol: float | None = None,
                 max_iter: int = 200, n: int | None = None, form: str = "auto", _weak: bool = False):
        import clarabel

        self.lam = lam = check_lambda(lam)
        if tol is not None and not (np.isfinite(tol) and tol > 0):
            raise ValueError(f"tol must be > 0, got {tol}")
        if int(max_iter) < 1:
            raise ValueError(f"max_iter must be >= 1, got {max_iter}")
        self._M = _as_sparse(D.matrix) if D is not None else None
        self._shift = None
        self._gap = False
        self._weak = _weak
        core = B
        if _isinst(B, "Translate"):  # J_{A+f}(x) = J_A(x - lam f) handled by a shift of x
            core, f = _translate_parts(B)
            self._shift = lam * f
        if isinstance(core, ScalarLaw) and core.space.dim == 1:  # elementwise on R^n with Euclidean weights
            self.space = Space(int(n) if n is not None else 1, name="R^n")
            w = self.space.weights
        else:
            self.space = core.space
            w = _weights_of(self.space)
        nn = self.space.dim
        if D is None:
            I2 = np.arange(nn)
            P0 = _sub_gram(w, I2)
            self._Q = P0.tocsr()          # q = q_const - Q x
            self._I1 = np.zeros(0, int)
            self.structure = None
            self.method = "clarabel prox"
        else:
            if D.space.dim != nn:
                raise ValueError(f"D and B must act on the same space: dims {D.space.dim} and {nn}")
            if form not in ("auto", "two-block", "gap"):
                raise ValueError(f"form must be 'auto', 'two-block' or 'gap', got {form!r}")
            st = None
            if form != "gap":
                try:
                    st = two_block_structure(D, core, lam)
                except ValueError:
                    if form == "two-block":
                        raise
            self.structure = st
        if D is not None and st is None:
            self._init_gap(core, lam, D, w, tol, max_iter)
            return
        if D is not None:
            I2, self._I1 = st.I2, st.I1
            P0 = st.H_of(lam)
            P0 = 0.5 * (P0 + P0.T)
            # q = -W2 (x2 - lam M21 x1) = -Q x with Q = W2 [ -lam M21 | I ] in (I1 | I2) columns
            Qc = sp.hstack([-lam * (st.W2 @ st.M21), st.W2]).tocsr()
            perm = np.concatenate([st.I1, st.I2])
            Q = sp.csr_matrix((Qc.data, perm[Qc.indices], Qc.indptr), shape=(I2.size, nn))
            self._Q = Q
            self._M12 = st.M12
            self.method = "clarabel two-block" if st.I1.size else "clarabel symmetric"
        self._I2 = I2
        cols = -np.ones(nn, int)
        cols[I2] = np.arange(I2.size)
        builder = _ConicBuilder(I2.size)
        _potential_terms(builder, core, cols, w, lam)
        P, q, A, b, cones = builder.assemble(sp.csr_matrix(P0))
        if tol is None:
            tol = DEFAULT_TOL_EXP if builder.nrows["exp"] else DEFAULT_TOL
        self._q_const = q
        self._make_solver(core, P, q, A, b, cones, tol, max_iter)

    def _make_solver(self, core, P, q, A, b, cones, tol, max_iter):
        import clarabel

        # the caches below are keyed weakly by B: hold B only weakly there (``_weak``), so that a
        # cached solver does not keep its key alive
        self._core = weakref.ref(core) if self._weak else (lambda c=core: c)
        self.n_variables, self.n_constraints = P.shape[0], A.shape[0]
        settings = clarabel.DefaultSettings()
        settings.verbose = False
        settings.presolve_enable = False
        settings.input_sparse_dropzeros = False
        settings.chordal_decomposition_enable = False
        settings.tol_gap_abs = settings.tol_gap_rel = settings.tol_feas = float(tol)
        settings.max_iter = int(max_iter)
        self.tol = float(tol)
        self._solver = clarabel.DefaultSolver(P, q, A, b, cones, settings)
        if not self._solver.is_data_update_allowed():
            raise RuntimeError("clarabel does not allow data updates with these settings")

    def _init_gap(self, core, lam, D, w, tol, max_iter):
        """General monotone D: minimise the Fenchel gap of 0 ∈ F(y) + lam dPhi_E(y),
        F(y) = W((I + lam M) y - x):  E(y) = <F(y), y> + lam Phi_E(y) + (lam Phi_E)^*(-F(y)) >= 0,
        E = 0 exactly at J_lam x, and E(y) >= ||y - J_lam x||_X^2 (strong monotonicity of F)."""
        nn = self.space.dim
        Wsp = sp.diags(w).tocsr() if np.ndim(w) == 1 else sp.csr_matrix(w)
        K = (Wsp @ (sp.identity(nn, format="csr") + lam * self._M)).tocsr()
        P0 = (K + K.T).tocsr()          # 1/2 y^T P0 y = y^T K y
        self._I2, self._I1 = np.arange(nn), np.zeros(0, int)
        self._Q = Wsp                    # q_y = -W x
        cols = np.arange(nn)
        builder = _ConicBuilder(nn)
        _potential_terms(builder, core, cols, w, lam)
        z = builder.new_vars(nn)
        Kc = K.tocoo()
        # z + K y = W x  (zero cone; b updated with x)
        base = builder.rows_("zero", nn, np.concatenate([np.arange(nn), Kc.row]), np.concatenate([z, Kc.col]),
                             np.concatenate([np.ones(nn), Kc.data]), np.zeros(nn))
        _conjugate_terms(builder, core, z, w, lam)
        # offset variable t = 1 with cost ||x||_X^2: E has optimal value 0, so without an offset
        # clarabel's relative gap criterion is void and the absolute one grows hard with n
        t = builder.new_vars(1)
        self._t_row = builder.rows_("zero", 1, [0], t, [1.0], [1.0])
        self._t_col = int(t[0])
        P, q, A, b, cones = builder.assemble(P0)
        if builder.nrows["exp"]:
            raise ValueError("clarabel gap form: exponential-cone laws are not supported")
        self._bx_rows = base + np.arange(nn)
        self._b_const = b
        self._Wb = Wsp
        self._gap = True
        self._q_const = q
        self.method = "clarabel gap (monotone VI)"
        self._make_solver(core, P, q, A, b, cones, DEFAULT_TOL_GAP if tol is None else tol, max_iter)

    def solve(self, x, polish: bool = False) -> ResolventResult:
        """J_lam x: solver-accurate, ``tol`` = sqrt(2 * duality gap) bounds the error in X.

        ``polish=True``: when every law of B is polyhedral (or the FunnelBarrier), refine by the
        active-set / Newton polish; a verified polish is exact to rounding (polyhedral) or carries
        its measured inclusion residual as ``tol`` (barrier); otherwise the clarabel value is kept.
        """
        import clarabel

        scalar_in = np.ndim(x) == 0
        xa = np.atleast_1d(np.asarray(x, float)).ravel()
        x = self.space.check_vector(xa, "x")
        if self._shift is not None:
            x = x - self._shift
        q = self._q_const.copy()
        q[: self._I2.size] -= self._Q @ x
        if self._gap:
            b = self._b_const.copy()
            Wx = self._Wb @ x
            b[self._bx_rows] = Wx
            self._offset = max(float(np.dot(x, Wx)), 1.0)
            q[self._t_col] = self._offset
            self._solver.update(q=q, b=b)
        else:
            self._solver.update(q=q)
        sol = self._solver.solve()
        status = _status_name(sol.status)
        z = np.asarray(sol.x, dtype=float)
        if status == "Solved" and not np.all(np.isfinite(z)):
            status = "NonFiniteSolution"  # a "Solved" status with NaN/inf entries is a failure too
        solved = status == "Solved"
        fail = dict(status=status, iterations=int(sol.iterations), method=self.method)
        msg = (f"clarabel did not solve the resolvent problem ({self.method}, lam={self.lam}): "
               f"status {status} after {sol.iterations} iterations "
               f"(primal residual {sol.r_prim:.3g}, dual residual {sol.r_dual:.3g})")
        # "AlmostSolved" (clarabel's reduced tolerances met) is accepted only as the starting
        # point of a polish that then verifies the inclusion exactly, independently of clarabel
        if not solved and not (polish and status == "AlmostSolved" and np.all(np.isfinite(z))):
            raise _failure(msg, **fail)
        y = np.empty(self.space.dim)
        y2 = z[: self._I2.size]
        y[self._I2] = y2
        if self._I1.size:
            y[self._I1] = x[self._I1] - self.lam * (self._M12 @ y2)
        gap = abs(sol.obj_val - sol.obj_val_dual)
        info = {"status": str(sol.status), "duality_gap": gap, "solve_time": sol.solve_time,
                "r_prim": sol.r_prim, "r_dual": sol.r_dual, "clarabel_tol": self.tol}
        # error bound in X: sqrt(2 gap) (strong convexity of (P)); for the gap form the primal
        # objective is E(y) >= ||y - J x||^2 with E(J x) = 0, so sqrt(max(E(y), gap))
        bound = (np.sqrt(max(sol.obj_val - self._offset, 0.0) + gap) if self._gap
                 else np.sqrt(2.0 * gap))
        res = ResolventResult(y, exact=False, tol=float(bound), method=self.method,
                              iterations=int(sol.iterations), info=info)
        if polish:
            pol = self._active_set().polish_from(x, y)
            if pol is not None and (solved or pol.exact):
                pol.method = f"{self.method} + {pol.method}"
                pol.iterations = res.iterations
                pol.info["clarabel"] = info
                res = pol
            elif not solved:
                raise _failure(msg + "; the active-set polish could not verify a solution from it", **fail)
        if scalar_in:
            res.value = float(res.value[0])
        return res

    def __repr__(self) -> str:
        return (f"ConicResolvent({self.method}, lam={self.lam}, {self.n_variables} variables, "
                f"{self.n_constraints} conic rows, tol={self.tol})")

    def _active_set(self):
        if getattr(self, "_active", None) is None:
            n = self.space.dim
            M = self._M if self._M is not None else sp.csr_matrix((n, n))
            W = _weights_of(self.space)
            Wn = sp.diags(W).tocsr() if np.ndim(W) == 1 else sp.csr_matrix(W)
            core = self._core()
            if core is None:
                raise ValueError("ConicResolvent: the operator B no longer exists")
            if isinstance(core, ScalarLaw) and core.space.dim == 1:
                core = _ops.Nemytskii(self.space, core)
            self._active = _ActiveSet(M, core, self.lam, Wn)
        return self._active


# cache: B -> {(id(D), lam, n, tol, max_iter): (weakref(D) or None, ConicResolvent)}
_CACHE: "weakref.WeakKeyDictionary[Any, dict]" = weakref.WeakKeyDictionary()
_CACHE_PER_OP = 16


def _cached(B, lam, D, tol, max_iter, n=None, form="auto", owner=None) -> ConicResolvent:
    """Cached ConicResolvent, weakly keyed by ``owner`` (default B; the Sum when B is a composite
    built afresh by ``Sum.nonlinear_part()``, which the solver then holds strongly)."""
    owner = B if owner is None else owner
    weak = owner is B
    key = (id(D) if D is not None else None, id(B) if not weak else None, float(lam), n, tol, int(max_iter), form)
    try:
        d = _CACHE.setdefault(owner, {})
    except TypeError:  # unhashable / not weak-referenceable: no caching
        return ConicResolvent(B, lam, D, tol=tol, max_iter=max_iter, n=n, form=form)
    hit = d.get(key)
    if hit is not None:
        ref, solver = hit
        if (ref is None and D is None) or (ref is not None and ref() is D):
            if isinstance(solver, ValueError):  # structure / conic form known to be missing
                raise ValueError(str(solver))
            return solver
    try:
        solver = ConicResolvent(B, lam, D, tol=tol, max_iter=max_iter, n=n, form=form, _weak=weak)
    except ValueError as exc:
        solver = exc
    if len(d) >= _CACHE_PER_OP:
        d.pop(next(iter(d)))
    d[key] = (weakref.ref(D) if D is not None else None, solver)
    if isinstance(solver, ValueError):
        raise solver
    return solver


def prox_clarabel(op: MaximalMonotone, x, lam, *, tol: float | None = None, max_iter: int = 200,
                  polish: bool = False) -> ResolventResult:
    r"""Resolvent (I + lam B)^{-1} x = prox of lam Phi in X, B = \partial Phi, via clarabel.

    Solves (P) (module docstring) as a sparse QP / SOCP / exponential-cone program.  The solver
    is built once per (op, lam, tol, max_iter) and cached; later calls only update q.  A
    ``ScalarLaw`` acts elementwise on an array ``x`` (Euclidean weights).  ``MonotoneFunction``
    and other laws without a conic potential raise ``ValueError``; a solve that clarabel does not
    finish as ``Solved`` raises ``ConvergenceError`` (a ``RuntimeError``) with its status in the
    message and as ``.status``.  ``polish=True`` refines the
    value by the active-set / Newton polish (see :meth:`ConicResolvent.solve`).
    """
    lam = check_lambda(lam)
    n = np.size(x) if (isinstance(op, ScalarLaw) and op.space.dim == 1) else None
    return _cached(op, lam, None, tol, max_iter, n).solve(x, polish=polish)


# ------------------------------------------------------------------------------------------------
# splitting (Douglas--Rachford) and the active-set polish
# ------------------------------------------------------------------------------------------------
def _flat_laws(op, n: int):
    """Per coordinate (law, scale) lists of a polyhedral Product/Nemytskii/Zero, or None."""
    laws: list = [None] * n
    scale = np.ones(n)

    def walk(o, off):
        if _isinst(o, "Zero"):
            return True  # laws stay None = zero law
        if _isinst(o, "Product"):
            return all(walk(f, off + o.space.block(i).start) for i, f in enumerate(o.factors))
        if _isinst(o, "Nemytskii"):
            k = len(o.laws)
            laws[off:off + k] = list(o.laws)
            if o.scale is not None:
                scale[off:off + k] = np.asarray(o.scale, float)
            return True
        if isinstance(o, ScalarLaw) and o.space.dim == 1:
            laws[off] = o
            return True
        return False

    if not walk(op, 0):
        return None
    return laws, scale


# a piece of a polyhedral graph in the (u, f) plane:
#   kind 0: f = p + q u for u in [lo, hi];   kind 1: u = p, f in [lo, hi]
def _law_pieces(law) -> list[tuple[int, float, float, float, float]] | None:
    inf = np.inf
    if law is None or type(law).__name__ == "Zero":
        return [(0, 0.0, 0.0, -inf, inf)]
    name = type(law).__name__
    if name == "Coulomb":
        a, b = law.level, law.viscous
        if a == 0:
            return [(0, 0.0, b, -inf, inf)]
        return [(1, 0.0, 0.0, -a, a), (0, a, b, 0.0, inf), (0, -a, b, -inf, 0.0)]
    if name == "NormalCone":
        lo, hi, b = float(law.lo), float(law.hi), float(getattr(law, "viscous", 0.0))
        if lo == hi:
            return [(1, lo, 0.0, -inf, inf)]
        out = [(0, 0.0, b, lo, hi)]
        if np.isfinite(lo):
            out.append((1, lo, 0.0, -inf, b * lo))
        if np.isfinite(hi):
            out.append((1, hi, 0.0, b * hi, inf))
        return out
    if name == "Relay":
        lo, hi = float(law.lo), float(law.hi)
        out = [(1, 0.0, 0.0, lo, hi)]
        if np.isfinite(hi):
            out.append((0, hi, 0.0, 0.0, inf))
        if np.isfinite(lo):
            out.append((0, lo, 0.0, -inf, 0.0))
        return out
    if name == "DeadZone":
        w, k = float(law.width), float(getattr(law, "slope", 1.0))
        return [(0, 0.0, 0.0, -w, w), (0, -k * w, k, w, inf), (0, k * w, k, -inf, -w)]
    if name == "Saturation":
        M, k = float(law.level), float(getattr(law, "slope", 1.0))
        return [(0, 0.0, k, -M / k, M / k), (0, M, 0.0, M / k, inf), (0, -M, 0.0, -inf, -M / k)]
    if name == "FunnelBarrier":  # smooth piece f = k u / (1 - u^2) on (-1, 1): Newton
        return [(2, float(law.k), 0.0, -1.0, 1.0)]
    return None


def _piece_table(laws):
    """Arrays (n, K) of piece parameters, padded with kind -1; None if some law is not polyhedral."""
    cache: dict[int, list] = {}
    plist = []
    for law in laws:
        key = id(law)
        if key not in cache:
            pcs = _law_pieces(law)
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
    """F(u) = k u / (1 - u^2) and F'(u) = k (1 + u^2) / (1 - u^2)^2 (the FunnelBarrier piece)."""
    d = (1.0 - u) * (1.0 + u)
    return k * u / d, k * (1.0 + u * u) / (d * d)


def _polish(M: sp.csr_matrix, T, scale, x, lam, y, f, Wn, max_rounds: int = 20, newton_max: int = 60):
    """Active-set / Newton polish of y + lam M y + lam f = x, f_i ∈ F_i(s_i y_i).

    Each F_i is a union of pieces (``_law_pieces``): linear graph pieces f = p + q u on [lo, hi],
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


class _ActiveSet:
    """Active-set polish for y + lam M y + lam f = x, f ∈ B(y), B polyhedral (built once per B, M)."""

    def __init__(self, M: sp.csr_matrix, B, lam: float, Wn: sp.csr_matrix):
        self.M, self.lam, self.Wn = M, lam, Wn
        self.T = None
        fl = _flat_laws(B, M.shape[0])
        if fl is not None:
            T = _piece_table(fl[0])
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
        self.M = _as_sparse(D.matrix) if D is not None else sp.csr_matrix((n, n))
        if self.M.shape != (n, n):
            raise ValueError(f"D.matrix must have shape ({n}, {n}), got {self.M.shape}")
        W = _weights_of(self.space)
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
        self._active = _ActiveSet(self.M, B, lam, self.Wn) if polish else None

    def _norm(self, v):
        return float(np.sqrt(max(np.dot(v, self.Wn @ v), 0.0)))

    def polish_from(self, x, y) -> ResolventResult | None:
        return None if self._active is None else self._active.polish_from(x, y)

    def solve(self, x, z0=None) -> ResolventResult:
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
                raise _failure(f"Douglas-Rachford splitting failed at iteration {k}: {where} "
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
        raise _failure(f"Douglas-Rachford splitting did not converge: residual {res:.3g} > "
                       f"tol*max(1,||x||) = {self.tol * scale:.3g} after max_iter={self.max_iter} iterations "
                       f"(status MaxIterations)", status="MaxIterations", iterations=self.max_iter,
                       method="splitting (Douglas-Rachford)")


# ------------------------------------------------------------------------------------------------
# D + B dispatcher
# ------------------------------------------------------------------------------------------------
_SPLIT_CACHE: "weakref.WeakKeyDictionary[Any, dict]" = weakref.WeakKeyDictionary()


def resolve_sum(S, x, lam, method: str | None = None, *, tol: float | None = None, max_iter: int | None = None,
                polish: bool = True) -> ResolventResult:
    r"""Resolvent (I + lam (D + B))^{-1} x of a ``Sum`` S = D + B (Rockafellar, Thm 2.3; Minty, Thm 2.2).

    ``D = S.linear_part()`` (a monotone ``Linear`` or None), ``B = S.nonlinear_part()``.

    method:
        ``"clarabel"``  -- :class:`ConicResolvent`: the two-block elimination (B = 0 on the
        blocks eliminated, D skew between them), the symmetric case, or else the gap form of
        the monotone VI; ``ValueError`` if B has no conic form (e.g. ``MonotoneFunction``).
        ``"splitting"`` -- :class:`SplittingResolvent` (Douglas--Rachford), needs B.resolve.
        ``None``        -- the two-block / symmetric clarabel program when that structure and
        a conic form exist; else Douglas--Rachford (capped at 500 iterations), and if it
        stalls (lam ||D|| >> 1) the clarabel gap form.
    polish:
        when B is polyhedral (Coulomb, NormalCone, DeadZone, Saturation, Zero), refine the
        result by an active-set linear solve; a verified polish returns ``exact=True``.
    tol, max_iter:
        clarabel tolerance / iteration cap (defaults 1e-12, 200) or splitting tolerance on the
        certified residual / iteration cap (defaults 1e-10, 5000).
    """
    lam = check_lambda(lam)
    x = S.space.check_vector(x, "x")
    S_in, x_in = S, x
    if _isinst(S, "Translate"):  # (D + B) + f, as built by ``D + B + f``
        S, f = _translate_parts(S)
        x = x - lam * f
    if not hasattr(S, "linear_part"):
        raise ValueError(f"resolve_sum: S must be a Sum (D + B), got {type(S).__name__}")
    D = S.linear_part()
    B = S.nonlinear_part()
    X = S.space
    if method not in (None, "clarabel", "splitting"):
        raise ValueError(f"method must be None, 'clarabel' or 'splitting', got {method!r}")
    if B is not None and _isinst(B, "Translate"):  # J_{S + f}(x) = J_S(x - lam f)
        B, f = _translate_parts(B)
        x = x - lam * f
        if _isinst(B, "Zero"):
            B = None
    # cache owner: B itself when it is one of the terms of S (persistent), else S (B is then a
    # composite that S.nonlinear_part() builds afresh on every call)
    own = B if (B is None or any(B is t for t in getattr(S, "terms", [B]))) else S
    if D is None and B is not None and _isinst(B, "Sum"):
        # several nonlinear terms and no linear part: only the proximal problem of the summed potentials
        return _cached(B, lam, None, tol, max_iter or 200, owner=own).solve(x, polish=polish)
    if B is None:  # purely linear: one sparse LU, exact
        if D is None:
            return ResolventResult(x.copy(), exact=True, tol=0.0, method="identity")
        r = D.resolve(x, lam)  # cached LU of (I + lam M)
        return ResolventResult(np.asarray(r.value, float), exact=True, tol=0.0, method="linear solve (LU)")
    if D is None:
        if method == "clarabel":
            return prox_clarabel(B, x, lam, tol=tol, max_iter=max_iter or 200, polish=polish)
        return B.resolve(x, lam)
    if method is None:
        # 0. the O(N) banded two-block path (monotone.banded) when D is banded skew and B separable
        from .banded import banded_resolvent, solve_or_fallback

        fast = banded_resolvent(own, D, B, lam)
        if fast is not None:
            return solve_or_fallback(fast, x, S_in, x_in, lam)
        # 1. the two-block (or symmetric) clarabel program when the structure and a conic form exist
        try:
            solver = _cached(B, lam, D, tol, max_iter or 200, form="two-block", owner=own)
        except ValueError:
            solver = None
        if solver is not None:
            return solver.solve(x, polish=polish)
        # 2. Douglas-Rachford (+ polish), capped; 3. if it stalls (lam ||D|| >> 1), the gap form
        try:
            return _splitter(D, B, lam, tol or 1e-10, min(max_iter or 5000, 500), polish, owner=own).solve(x)
        except ConvergenceError as exc:
            try:
                solver = _cached(B, lam, D, None, 200, form="gap", owner=own)
            except ValueError:
                raise exc from None
            res = solver.solve(x, polish=polish)
            res.info["splitting"] = str(exc)
            return res
    if method == "clarabel":
        return _cached(B, lam, D, tol, max_iter or 200, owner=own).solve(x, polish=polish)
    return _splitter(D, B, lam, tol or 1e-10, max_iter or 5000, polish, owner=own).solve(x)


def _splitter(D, B, lam, tol, max_iter, polish=True, owner=None) -> SplittingResolvent:
    owner = B if owner is None else owner
    weak = owner is B
    key = (id(D), float(lam), float(tol), int(max_iter), bool(polish))
    try:
        d = _SPLIT_CACHE.setdefault(owner, {})
    except TypeError:
        return SplittingResolvent(D, B, lam, tol=tol, max_iter=max_iter, polish=polish)
    hit = d.get(key)
    if hit is not None and hit[0]() is D:
        return hit[1]
    s = SplittingResolvent(D, B, lam, tol=tol, max_iter=max_iter, polish=polish, _weak=weak)
    if len(d) >= _CACHE_PER_OP:
        d.pop(next(iter(d)))
    d[key] = (weakref.ref(D), s)
    return s
