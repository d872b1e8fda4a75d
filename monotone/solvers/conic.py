"""clarabel resolvents: the proximal problem (P) of a potential and the conic programs of D + B.

See :mod:`monotone.solvers.dispatch` for the mathematics (proximal problem, two-block elimination, gap
form, error bounds).  The conic form of a scalar law is the law's own hook
``ScalarLaw.conic_potential`` (and ``ScalarLaw.conjugate`` for the gap form): no law is known
here by name.  :class:`ConicBuilder` is public so that other programs (a time
stepper's step problem) assemble theirs from the same hooks.
"""
from __future__ import annotations

import math

import weakref
from dataclasses import dataclass
from typing import Any

import numpy as np
import scipy.sparse as sp

from monotone.laws.nemytskii import Nemytskii
from monotone.laws.scalar import batch_laws
from monotone.operators.maximal import MaximalMonotone, Product, Scaled, Sum, Translate
from .polish import ActiveSet
from monotone.errors import ConvergenceError
from monotone.operators.resolvent import ResolventResult, check_lambda
from monotone.laws.scalar import ScalarLaw
from monotone.operators.spaces import Space

__all__ = ["ConicBuilder", "ConicResolvent", "prox_clarabel", "TwoBlockStructure", "two_block_structure",
           "solver_failure", "status_name", "weights_of", "sub_gram", "as_sparse", "translate_parts",
           "cached_conic", "CONIC_CACHE", "CACHE_PER_OP", "DEFAULT_TOL", "DEFAULT_TOL_EXP", "DEFAULT_TOL_GAP"]

DEFAULT_TOL = 1e-12
"""clarabel stopping tolerances (tol_gap_abs, tol_gap_rel, tol_feas) used by default."""
DEFAULT_TOL_EXP = 1e-8
"""... and for programs with exponential cones (FunnelBarrier), followed by the Newton polish."""
DEFAULT_TOL_GAP = 1e-12
"""... and for the gap form (relative to the offset ||x||_X^2 of its objective)."""

#: a clarabel answer must be accurate to COMPONENT_RTOL·(1 + |y_i|) in every component (read
#: from its X-norm error bound), else it is polished exactly or refused
COMPONENT_RTOL = 1e-6
#: ... when the weights make one component's bound SPREAD times the best one's
SPREAD = 1e3


def solver_failure(msg: str, *, status: str | None = None, iterations: int | None = None,
             method: str | None = None) -> ConvergenceError:
    """A :class:`~monotone.errors.ConvergenceError` carrying the solver's outcome as attributes:
    ``status`` (clarabel's status name, e.g. ``"MaxIterations"``, ``"NumericalError"``, or
    ``"MaxIterations"`` for the Douglas--Rachford cap), ``iterations`` and ``method``, so that a
    caller (``implicit_euler``, a sweep) can report it without parsing the message."""
    exc = ConvergenceError(msg)
    exc.status, exc.iterations, exc.method = status, iterations, method
    return exc


def status_name(status) -> str:
    """``SolverStatus.MaxIterations`` -> ``"MaxIterations"``."""
    s = str(status)
    return s.rsplit(".", 1)[-1]


def weights_of(space: Space):
    """1-D diagonal weights, or the dense Gram matrix."""
    return space.weights if space.is_diagonal else np.asarray(space.gram_matrix(), float)


def sub_gram(w, idx: np.ndarray):
    if np.ndim(w) == 1:
        return sp.diags(w[idx]).tocsr()
    return sp.csr_matrix(w[np.ix_(idx, idx)])


def as_sparse(M) -> sp.csr_matrix:
    return M.tocsr().astype(float) if sp.issparse(M) else sp.csr_matrix(np.asarray(M, float))




class ConicBuilder:
    """Accumulates min 1/2 z^T P z + q^T z  s.t.  A z + s = b, s in K  (clarabel's standard form).

    Variables 0..nvar0-1 are the unknowns y; epigraph/auxiliary variables are appended.  Cones:
    "zero", "nonneg", "soc" (blocks of 3 rows: s = (t, a, b) with t >= ||(a, b)||) and "exp"
    (blocks of 3 rows); ``rows_`` adds raw rows, ``leq`` / ``eq`` linear constraints,
    ``quad`` / ``lin`` the diagonal quadratic and the linear cost.
    """

    def __init__(self, nvar0: int):
        self.nvar = nvar0
        self.P: list[tuple[np.ndarray, np.ndarray, np.ndarray]] = []
        self.q: list[tuple[np.ndarray, np.ndarray]] = []
        self.rows: dict[str, list] = {"zero": [], "nonneg": [], "soc": [], "exp": []}
        self.nrows = {"zero": 0, "nonneg": 0, "soc": 0, "exp": 0}

    def new_vars(self, k: int) -> np.ndarray:
        """The indices of ``k`` new variables of the conic program."""
        idx = np.arange(self.nvar, self.nvar + k)
        self.nvar += k
        return idx

    def quad(self, idx, vals):
        """Add 1/2 sum vals_i z_idx_i^2 (diagonal P entries)."""
        idx = np.asarray(idx, int)
        self.P.append((idx, idx, np.broadcast_to(np.asarray(vals, float), idx.shape).copy()))

    def lin(self, idx, vals):
        """Add ``vals`` to the linear objective coefficients of the variables ``idx``."""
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
        """Add the equality rows Σ_terms coeff·x[cols] = rhs (``terms``: a list of (columns, coefficients))."""
        m = np.size(rhs)
        r = np.concatenate([np.arange(m)] * len(terms))
        c = np.concatenate([np.asarray(col, int) for col, _ in terms])
        v = np.concatenate([np.broadcast_to(np.asarray(co, float), (m,)) for _, co in terms])
        self.rows_("zero", m, r, c, v, np.broadcast_to(np.asarray(rhs, float), (m,)))

    def assemble(self, P0: sp.spmatrix):
        """The clarabel problem data (P, q, A, b, cones) with quadratic part ``P0`` (upper triangle used)."""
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
        for cone in ("zero", "nonneg", "soc", "exp"):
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
            elif cone == "soc":  # second-order cones of dimension 3: (t, a, b), t >= ||(a, b)||
                cones.extend(clarabel.SecondOrderConeT(3) for _ in range(m // 3))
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



# -- potentials and conjugates of the operators ---------------------------------------------------
def _scalar_terms(B: ConicBuilder, laws: list, cols: np.ndarray, scale: np.ndarray, w: np.ndarray, lam: float):
    """Nemytskii potential lam * sum_i w_i phi_i(s_i y_i) / s_i on variables ``cols``."""
    if np.any(cols < 0):
        raise ValueError("prox_clarabel: a nonzero law acts on an eliminated (Zero) block")
    for law, idx in batch_laws(laws):
        s = scale[idx]
        law.conic_potential(B, cols[idx], s, lam * w[idx] / s)


def _potential_terms(B: ConicBuilder, op, cols: np.ndarray, w, lam: float):
    """Add lam * Phi_E(y) (Euclidean potential with W op = d Phi_E) of ``op`` on ``cols``."""
    if np.ndim(w) == 2 and not np.any(w - np.diag(np.diag(w))):  # a diagonal block of a Gram matrix
        w = np.diag(w).copy()
    if op.is_zero:
        return
    if isinstance(op, Product):
        for i, f in enumerate(op.factors):
            sl = op.space.block(i)
            wi = w[sl] if np.ndim(w) == 1 else w[sl, sl]
            _potential_terms(B, f, cols[sl], wi, lam)
        return
    if isinstance(op, Translate):
        A, f = translate_parts(op)
        if np.any(cols < 0):
            raise ValueError("prox_clarabel: a Translate acts on an eliminated (Zero) block")
        Wf = w * f if np.ndim(w) == 1 else w @ f
        B.lin(cols, lam * Wf)
        _potential_terms(B, A, cols, w, lam)
        return
    if isinstance(op, Scaled):  # c A = d(c Phi)
        _potential_terms(B, op.operator, cols, w, lam * float(op.c))
        return
    if isinstance(op, Sum) and op.linear_part() is None:  # several potentials: Phi_1 + Phi_2 + ...
        for t in op.terms:
            _potential_terms(B, t, cols, w, lam)
        if op.shift is not None:
            Wf = w * op.shift if np.ndim(w) == 1 else w @ op.shift
            if np.any(cols < 0):
                raise ValueError("prox_clarabel: a shift acts on an eliminated (Zero) block")
            B.lin(cols, lam * Wf)
        return
    if isinstance(op, Nemytskii):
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
    if op.is_linear:
        Wm = np.diag(w) if np.ndim(w) == 1 else w
        S = as_sparse(sp.csr_matrix(Wm) @ as_sparse(op.matrix))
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


def _conjugate_terms(B: ConicBuilder, op, zcols: np.ndarray, w, lam: float):
    """Add (lam Phi_E)^*(z) on the variables ``zcols`` (Phi_E the potential of ``op``).

    For an entry c phi(s y) with c = w / s: (lam c phi(s .))^*(z) = lam c phi^*(z / (lam w)).
    """
    if np.ndim(w) == 2 and not np.any(w - np.diag(np.diag(w))):
        w = np.diag(w).copy()
    if op.is_zero:
        B.eq([(zcols, 1.0)], np.zeros(zcols.size))
        return
    if isinstance(op, Product):
        for i, f in enumerate(op.factors):
            sl = op.space.block(i)
            _conjugate_terms(B, f, zcols[sl], w[sl] if np.ndim(w) == 1 else w[sl, sl], lam)
        return
    if isinstance(op, Scaled):
        _conjugate_terms(B, op.operator, zcols, w, lam * float(op.c))
        return
    if isinstance(op, Nemytskii) or (isinstance(op, ScalarLaw) and op.space.dim == 1):
        if np.ndim(w) != 1:
            raise ValueError("clarabel gap form: a Nemytskii relation needs a diagonally weighted space")
        laws = list(op.laws) if isinstance(op, Nemytskii) else [op]
        scale = np.asarray(op.scale if isinstance(op, Nemytskii) else [1.0], float)
        conj = {id(l): l.conjugate() for l in laws}
        for law, idx in batch_laws([conj[id(l)] for l in laws]):
            law.conic_potential(B, zcols[idx], 1.0 / (lam * w[idx]), lam * w[idx] / scale[idx])
        return
    raise ValueError(f"clarabel gap form: {type(op).__name__} is not supported (Zero, Nemytskii, Product, "
                     "Scaled of scalar laws with the hooks conic_potential and conjugate)")


def translate_parts(op):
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
        """The eliminated matrix H(λ) = I + λM22 − λ²M21M12 of the two-block resolvent (module docstring)."""
        n2 = self.I2.size
        inner = sp.identity(n2, format="csr") + lam * self.M22
        if self.I1.size:
            inner = inner - lam * lam * (self.M21 @ self.M12)
        return (self.W2 @ inner).tocsr()


def _zero_indices(op, offset: int = 0) -> list[np.ndarray]:
    """Coordinates on which ``op`` is the Zero operator (whole Zero factors of Products)."""
    if op.is_zero:
        return [np.arange(offset, offset + op.space.dim)]
    if isinstance(op, Product):
        out = []
        for i, f in enumerate(op.factors):
            out += _zero_indices(f, offset + op.space.block(i).start)
        return out
    if isinstance(op, Sum) and op.linear_part() is None and op.shift is None and op.terms:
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
    M = as_sparse(D.matrix)
    if M.shape != (n, n):
        raise ValueError(f"D.matrix must have shape ({n}, {n}), got {M.shape}")
    if B.space.dim != n:
        raise ValueError(f"D and B must act on the same space: dims {n} and {B.space.dim}")
    z = _zero_indices(B)
    I1 = np.unique(np.concatenate(z)) if z else np.zeros(0, int)
    mask = np.ones(n, bool)
    mask[I1] = False
    I2 = np.nonzero(mask)[0]
    W = weights_of(X)
    if I1.size:
        if M[I1][:, I1].count_nonzero():
            raise ValueError("two-block form needs D[I1, I1] = 0 on the Zero block of B")
        if np.ndim(W) == 2 and np.abs(W[np.ix_(I1, I2)]).max() > 0:
            raise ValueError("two-block form needs a Gram matrix block diagonal w.r.t. the Zero block")
    st = TwoBlockStructure(I1, I2, M[I1][:, I2].tocsr(), M[I2][:, I1].tocsr(), M[I2][:, I2].tocsr(),
                           sub_gram(W, I2))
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
        self._M = as_sparse(D.matrix) if D is not None else None
        self._shift = None
        self._gap = False
        self._weak = _weak
        core = B
        if isinstance(B, Translate):  # J_{A+f}(x) = J_A(x - lam f) handled by a shift of x
            core, f = translate_parts(B)
            self._shift = lam * f
        if isinstance(core, ScalarLaw) and core.space.dim == 1:  # elementwise on R^n with Euclidean weights
            self.space = Space(int(n) if n is not None else 1, name="R^n")
            w = self.space.weights
        else:
            self.space = core.space
            w = weights_of(self.space)
        nn = self.space.dim
        if D is None:
            I2 = np.arange(nn)
            P0 = sub_gram(w, I2)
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
        builder = ConicBuilder(I2.size)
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
        if not getattr(self._solver, "is_data_update_allowed", lambda: True)():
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
        builder = ConicBuilder(nn)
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
        builder.rows_("zero", 1, [0], t, [1.0], [1.0])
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
        status = status_name(sol.status)
        z = np.asarray(sol.x, dtype=float)
        if status == "Solved" and not np.all(np.isfinite(z)):
            status = "NonFiniteSolution"  # a "Solved" status with NaN/inf entries is a failure too
        solved = status == "Solved"
        fail = dict(status=status, iterations=int(sol.iterations), method=self.method)
        msg = (f"clarabel did not solve the resolvent problem ({self.method}, lam={self.lam}): "
               f"status {status} after {sol.iterations} iterations "
               f"(primal residual {getattr(sol, 'r_prim', math.nan):.3g}, "
               f"dual residual {getattr(sol, 'r_dual', math.nan):.3g})")
        # "AlmostSolved" (clarabel's reduced tolerances met) is accepted only as the starting
        # point of a polish that then verifies the inclusion exactly, independently of clarabel
        if status in ("DualInfeasible", "PrimalInfeasible") and not self._gap:
            # the prox problem (P) is strongly convex and feasible: an infeasibility certificate is
            # clarabel failing on the scale of the data, not a property of the problem
            msg += (f"; problem (P) is strongly convex and feasible, so this status means the data are outside the "
                    f"range clarabel resolves: max|x| = {float(np.max(np.abs(x), initial=0.0)):.3g} against the "
                    f"problem's own scale (its quadratic and cone data; Coulomb levels, weights {self._wrange()})")
        if not solved and not (polish and status == "AlmostSolved" and np.all(np.isfinite(z))):
            raise solver_failure(msg, **fail)
        y = np.empty(self.space.dim)
        y2 = z[: self._I2.size]
        y[self._I2] = y2
        if self._I1.size:
            y[self._I1] = x[self._I1] - self.lam * (self._M12 @ y2)
        gap = abs(sol.obj_val - sol.obj_val_dual)
        info = {"status": str(sol.status), "duality_gap": gap, "solve_time": sol.solve_time,
                "r_prim": getattr(sol, "r_prim", math.nan), "r_dual": getattr(sol, "r_dual", math.nan),
                "clarabel_tol": self.tol}
        # error bound in X: sqrt(2 gap) (strong convexity of (P)); for the gap form the primal
        # objective is E(y) >= ||y - J x||^2 with E(J x) = 0, so sqrt(max(E(y), gap))
        bound = (np.sqrt(max(sol.obj_val - self._offset, 0.0) + gap) if self._gap
                 else np.sqrt(2.0 * gap))
        res = ResolventResult(y, exact=False, tol=float(bound), method=self.method,
                              iterations=int(sol.iterations), info=info)
        # the bound is in X: component i is known only to bound/sqrt(w_i); with weights spread
        # over many decades a "Solved" answer can be far off in a light component (issue 14)
        comp = self._component_bound(float(bound))
        info["component_tol"] = comp
        # loose: a component resolved SPREAD times worse than the best one and worse than
        # COMPONENT_RTOL relative (uniform weights keep clarabel's X-norm answer as before)
        loose = bool(np.any((comp > SPREAD * comp.min()) & (comp > COMPONENT_RTOL * (1.0 + np.abs(y)))))
        if loose and not polish:
            polish = True   # verify (and repair) by the exact active-set polish, or fail below
        if polish:
            pol = self._active_set().polish_from(x, y)
            if pol is not None and (solved or pol.exact):
                pol.method = f"{self.method} + {pol.method}"
                pol.iterations = res.iterations
                pol.info["clarabel"] = info
                res = pol
            elif not solved:
                raise solver_failure(msg + "; the active-set polish could not verify a solution from it", **fail)
            elif loose:
                raise solver_failure(
                    f"clarabel's answer ({self.method}, lam={self.lam}) is not accurate per component: the error "
                    f"bound {float(bound):.3g} in X allows {float(np.max(comp)):.3g} in a component (weights "
                    f"{self._wrange()}), above {COMPONENT_RTOL:g}·(1 + |y_i|), and the active-set polish could not "
                    f"verify it; rescale the space's weights to a narrower range", **fail)
        if scalar_in:
            res.value = float(res.value[0])
        return res

    def _component_bound(self, bound: float) -> np.ndarray:
        """|y_i - (J x)_i| <= bound / sqrt(w_i) for diagonal weights w (the X-norm bound read per
        component); for a Gram-matrix space bound / sqrt(λ_min(W))."""
        sp_ = self.space
        if sp_.is_diagonal:
            return bound / np.sqrt(np.asarray(sp_.weights, float))
        lmin = float(np.linalg.eigvalsh(np.asarray(sp_.gram_matrix(), float)).min())
        return np.full(sp_.dim, bound / math.sqrt(max(lmin, 1e-300)))

    def _wrange(self) -> str:
        sp_ = self.space
        if sp_.is_diagonal:
            w = np.asarray(sp_.weights, float)
            return f"in [{w.min():.3g}, {w.max():.3g}]"
        return "a Gram matrix"

    def __repr__(self) -> str:
        return (f"ConicResolvent({self.method}, lam={self.lam}, {self.n_variables} variables, "
                f"{self.n_constraints} conic rows, tol={self.tol})")

    def _active_set(self):
        if getattr(self, "_active", None) is None:
            n = self.space.dim
            M = self._M if self._M is not None else sp.csr_matrix((n, n))
            W = weights_of(self.space)
            Wn = sp.diags(W).tocsr() if np.ndim(W) == 1 else sp.csr_matrix(W)
            core = self._core()
            if core is None:
                raise ValueError("ConicResolvent: the operator B no longer exists")
            if isinstance(core, ScalarLaw) and core.space.dim == 1:
                core = Nemytskii(self.space, core)
            self._active = ActiveSet(M, core, self.lam, Wn)
        return self._active


# cache: B -> {(id(D), lam, n, tol, max_iter): (weakref(D) or None, ConicResolvent)}
CONIC_CACHE: "weakref.WeakKeyDictionary[Any, dict]" = weakref.WeakKeyDictionary()
CACHE_PER_OP = 16


def cached_conic(B, lam, D, tol, max_iter, n=None, form="auto", owner=None) -> ConicResolvent:
    """Cached ConicResolvent, weakly keyed by ``owner`` (default B; the Sum when B is a composite
    built afresh by ``Sum.nonlinear_part()``, which the solver then holds strongly)."""
    owner = B if owner is None else owner
    weak = owner is B
    key = (id(D) if D is not None else None, id(B) if not weak else None, float(lam), n, tol, int(max_iter), form)
    try:
        d = CONIC_CACHE.setdefault(owner, {})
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
    if len(d) >= CACHE_PER_OP:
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
    return cached_conic(op, lam, None, tol, max_iter, n).solve(x, polish=polish)
