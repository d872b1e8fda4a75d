r"""The θ-scheme of a staggered port-Hamiltonian system, one banded inclusion per step (issue 27).

The semi-discrete system (S) of :mod:`monotone.phs.discretise` in the class y that carries the
relations ("kept") and the other class z:

    A_y ẏ = K z + g_y u − W F(y),      A_z ż = −Kᵀ y + g_z u

(K = −Gᵀ for y = flows, K = G for y = efforts).  One step t_{k−1} → t_k = t_{k−1} + h with
x̄ = θ x_k + (1 − θ) x_{k−1}, ū = θ u_k + (1 − θ) u_{k−1} (θ = 1: implicit Euler, the paper's
Evans scheme (2.2); θ = ½: the implicit midpoint rule on the skew part, relations implicit):

    A_y (y_k − y_{k−1}) = h K z̄ + h g_y ū − h W f_k,  f_k ∈ F(y_k)
    A_z (z_k − z_{k−1}) = −h Kᵀ ȳ + h g_z ū.

Eliminating z_k (diagonal A_z) leaves, as in the drill string's stepper,

    H y_k + h W F(y_k) ∋ r,   H = A_y + (θh)² K A_z⁻¹ Kᵀ  (SPD, banded: block tridiagonal),
    r = A_y y_{k−1} + h K(z_{k−1} + θh A_z⁻¹ g_z ū) − θ(1 − θ)h² K A_z⁻¹ Kᵀ y_{k−1} + h g_y ū,

solved by :class:`monotone.solvers.banded.BandedInclusion` (O(N) per step, set-valued laws exact; no
relations: one banded Cholesky factorisation per step size), then z_k = z_{k−1} + h A_z⁻¹(g_z ū − Kᵀȳ).

Discrete energy balance (exact for every θ, recorded every step):

    E_k − E_{k−1} + (θ − ½)‖x_k − x_{k−1}‖²_A = h ū·(gᵀ x̄) − h ȳ·W f_k                  (EB)

(E = ½‖x‖²_A; supplied power through the collocated outputs gᵀx, dissipation by the relations
with f_k the selection the step made; θ = ½ has no numerical dissipation).
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Callable

import numpy as np
import scipy.sparse as sp

from monotone.solvers.banded import BandedInclusion
from monotone.solvers.banded.matrices import bands_of
from monotone.errors import ConvergenceError, NonFiniteError
from monotone.evolution import Partition, Trajectory
from monotone.operators import Space

from .discretise import StaggeredPHS
from .kernels import CSR, BandedSPD, pack, step_finish, step_solve

__all__ = ["PHSStepper", "PHSTrajectory", "simulate"]

_EMPTY, _EMPTY2, _EMPTY_I = np.zeros(0), np.zeros((0, 0)), np.zeros(0, np.int64)
_ULP = np.finfo(float).eps


class _Factor:
    """The data of one step size h: H's bands, the eliminated class's operators, the solver."""

    def __init__(self, st: "PHSStepper", h: float):
        d, th = st.disc, st.theta
        self.h = h
        K, Az = st.K, st.A_z
        # the top impedance of a feedback u = κ z + v, z = −gᵀx (implicit): on the eliminated class
        # it enlarges the diagonal A_z (Ã = A_z + hθ Σ κ g_z²), on the kept class it adds hθ κ g_y g_yᵀ to H
        self.Az_t = Az + h * th * (st.g_z ** 2 @ st.kappa) if st.kappa.any() else Az
        KA = (K @ sp.diags(1.0 / self.Az_t)).tocsr()
        S = (KA @ K.T).tocsr()                       # K Ã⁻¹ Kᵀ (symmetric PSD)
        self.S = S
        H = (sp.diags(st.A_y) + (th * h) ** 2 * S).tocsr()
        if st.kappa.any():
            gk = st.g_y * np.sqrt(st.kappa)[None, :]
            H = (H + h * th * sp.csr_matrix(gk @ gk.T)).tocsr()
        self.bands = bands_of(H, st.A_y.size)
        self.KA = KA
        self.inc = self.chol = self.schur = None
        rel = np.flatnonzero(d.relation_mask)
        if d.has_relations and (rel.size > 2 or st.solver == "banded"):
            self.inc = BandedInclusion(self.bands, d.laws, d.W, h, tol=st.tol, rows=True, max_iter=st.max_iter,
                                       units_free=True)
        else:
            self.chol = BandedSPD(self.bands)
            if rel.size:
                # relations at <= 2 entries (port relations): the Schur complement onto them.
                # y = a − Γ_I (h W_I f_I), a = H⁻¹r, Γ_I = H⁻¹E_I; on I: S⁻¹y_I + h W_I F(y_I) ∋ S⁻¹a_I, S = (H⁻¹)_II
                E = np.zeros((st.A_y.size, rel.size))
                E[rel, np.arange(rel.size)] = 1.0
                Gam = self.chol.solve(E)
                S = Gam[rel]
                Sinv = np.linalg.inv(0.5 * (S + S.T))
                laws = [d.laws[i] for i in rel]
                if rel.size == 1:
                    lam = h * d.W[rel[0]] * S[0, 0]
                    gam = float(laws[0].gamma) if not laws[0].monotone else 0.0
                    if gam > 0 and not 1.0 - lam * gam > 0:
                        raise ValueError(
                            f"dt={h:.6g} is too large for the non-monotone port law {type(laws[0]).__name__} "
                            f"(gamma={gam:.6g}): the step is uniquely solvable only if 1 - lam*gamma > 0 with "
                            f"lam = dt*c*(H^-1)_ii = {lam:.6g}, here {1.0 - lam * gam:.3g}; reduce dt")
                    self.schur = (rel, np.ascontiguousarray(Gam[:, 0]), Sinv, laws[0].scalar_resolver(), lam)
                elif all(l.monotone for l in laws):
                    self.schur = (rel, Gam, Sinv, TwoPorts(Sinv, laws, h * d.W[rel]), None)
                else:
                    inc = BandedInclusion([np.diag(Sinv).copy(), np.array([Sinv[0, 1]])], laws, d.W[rel], h,
                                          tol=st.tol, rows=True, max_iter=st.max_iter, window=None, units_free=True)
                    self.schur = (rel, Gam, Sinv, inc, None)
        # the constant operators of the step packed for the two compiled calls (kernels.step_solve / step_finish)
        Sc = self.S.tocsr() if th != 1.0 else sp.csr_matrix((st.A_y.size, st.A_y.size))
        Sc.sort_indices()
        fa, fb = self.chol.factor_arrays() if self.chol is not None else (np.zeros(0), np.zeros(0))
        self.p = self.chol.p if self.chol is not None else -1
        K, KT, gy, gz = st._K, st._KT, st._gy_csc, st._gz_csc
        self.pack = pack([K.indptr, K.indices, KT.indptr, KT.indices, gz[0], gz[1], gy[0], gy[1], Sc.indptr, Sc.indices],
                         [K.data, KT.data, gz[2], gy[2], Sc.data, st.A_z, self.Az_t, st.A_y, fa, fb])
        self.one = None
        if self.schur is not None:
            self.gmat = np.ascontiguousarray(self.schur[1].reshape(st.A_y.size, -1))   # H⁻¹E_I, (n, |I|)
            self.irel = np.asarray(rel, np.int64)
            if self.schur[4] is not None:
                self.one = (int(rel[0]), float(Sinv[0, 0]), self.schur[3], self.schur[4], float(h * d.W[rel[0]]))


class TwoPorts:
    r"""The inclusion of two port relations after the Schur complement, M y + Λ F(y) ∋ c (M the
    SPD 2 × 2 inverse of (H⁻¹)_II, Λ = h W_I, F = (F₁, F₂) monotone scalar laws), solved exactly
    by nesting their float resolvents.  For fixed y₂ the first row gives
    y₁(y₂) = J_{(λ₁/M₁₁)F₁}((c₁ − M₁₂y₂)/M₁₁); the second is then 0 ∈ ψ(y₂) + λ₂F₂(y₂) with
    ψ(y₂) = M₁₂y₁(y₂) + M₂₂y₂ − c₂ continuous, with slopes in [M₂₂(1 − ρ), M₂₂],
    ρ = M₁₂²/(M₁₁M₂₂) < 1.  Its solution is the root of

        r(y₂) = y₂ − J_{(λ₂/M₂₂)F₂}(y₂ − ψ(y₂)/M₂₂),

    a function with slopes in [1 − ρ, 1] (the inner map has slopes in [0, ρ]): strictly increasing, so
    one root, bracketed from any point y by [y − r/(1 − ρ), y − r] (r > 0; mirrored for r < 0)
    and found by secant steps kept inside the bracket (bisection otherwise) until the bracket is
    a few ulps wide or |r| is at its rounding level; for piecewise-linear laws the secant through
    the guess and its slope-1 bound is exact on the root's piece (three evaluations).
    ``solve(c, y0)`` -> (y, evaluations of r)."""

    MAX_EVAL = 200

    def __init__(self, M: np.ndarray, laws, lam: np.ndarray):
        self.M11, self.M12, self.M22 = float(M[0, 0]), float(0.5 * (M[0, 1] + M[1, 0])), float(M[1, 1])
        self.rho = self.M12 * self.M12 / (self.M11 * self.M22)
        if not (self.M11 > 0 and self.M22 > 0 and self.rho < 1.0):
            raise ValueError("the two ports' Schur complement is not positive definite")
        self.J1, self.J2 = laws[0].scalar_resolver(), laws[1].scalar_resolver()
        self.l1, self.l2 = float(lam[0]) / self.M11, float(lam[1]) / self.M22

    def _r(self, y2: float, c1: float, c2: float) -> tuple[float, float, float]:
        """(r(y₂), p₂ = J₂(inner argument) (= y₂ − r), the rounding scale of r: 4 ulps of
        |y₂| + |inner argument|)."""
        y1 = self.J1((c1 - self.M12 * y2) / self.M11, self.l1)
        arg = y2 - (self.M12 * y1 + self.M22 * y2 - c2) / self.M22
        p2 = self.J2(arg, self.l2)
        return y2 - p2, p2, 4.0 * _ULP * (abs(y2) + abs(arg))

    def _point(self, p2: float, c1: float) -> np.ndarray:
        """The solution from the accepted p₂: (y₁(p₂), p₂) — the resolvents' values, so that an
        entry on a kink of its law (a sticking damper, a closed valve) is exactly on it."""
        return np.array([self.J1((c1 - self.M12 * p2) / self.M11, self.l1), p2])

    def solve(self, c, y0) -> tuple[np.ndarray, int]:
        """(y, evaluations of r) for the right-hand side c, from the guess y0 (its second entry)."""
        c1, c2 = float(c[0]), float(c[1])
        y = float(y0[1])
        if not math.isfinite(y):
            y = 0.0
        r, y1, eps = self._r(y, c1, c2)
        n = 1
        if abs(r) <= eps:
            return self._point(y1, c1), n
        # the root lies in [y − r g, y − r] (r > 0) or [y − r, y − r g] (r < 0), g = 1/(1 − ρ);
        # y − r is the bound on the root's side of slope 1: its r has the sign of r (or is 0)
        g = 1.0 / (1.0 - self.rho)
        far = y - r * g
        pad = 8.0 * _ULP * (abs(y) + abs(r) * g)
        x1 = y - r
        r1, y11, eps1 = self._r(x1, c1, c2)
        n += 1
        if abs(r1) <= eps1:
            return self._point(y11, c1), n
        if (r1 > 0.0) == (r > 0.0):
            # secant through (y, r), (x1, r1): exact on one linear piece; kept inside the bracket
            t = x1 - r1 * (x1 - y) / (r1 - r) if r1 != r else far
            lo, hi = (far - pad, x1) if r > 0 else (x1, far + pad)
            if not (lo < t < hi):
                t = far
            near, rn = x1, r1
        else:                                             # (rounding put x1 past the root)
            t, near, rn = x1, y, r
        rt, y1t, epst = self._r(t, c1, c2)
        n += 1
        if abs(rt) <= epst:
            return self._point(y1t, c1), n
        # a bracket [a, b] with r(a) < 0 < r(b), then regula falsi (Illinois) to rounding
        if (rt > 0.0) == (rn > 0.0):
            a_, b_ = (far - pad, far + pad)
            x, rx, y1x, _ = (a_, *self._r(a_, c1, c2)) if rn > 0 else (b_, *self._r(b_, c1, c2))
            n += 1
            pts = [(t, rt, y1t), (x, rx, y1x)]
        else:
            pts = [(t, rt, y1t), (near, rn, self._r(near, c1, c2)[1])]
            n += 1
        neg = [p for p in pts if p[1] < 0.0]
        pos = [p for p in pts if p[1] > 0.0]
        while not (neg and pos):                          # widen until the signs differ (rounding only)
            w = 2.0 * (abs(r) * g + pad)
            a_ = min(p[0] for p in pts) - w
            b_ = max(p[0] for p in pts) + w
            for x in (a_, b_):
                rx, y1x, _ = self._r(x, c1, c2)
                pts.append((x, rx, y1x))
                n += 1
            neg = [p for p in pts if p[1] < 0.0]
            pos = [p for p in pts if p[1] > 0.0]
            if n > self.MAX_EVAL:
                raise ConvergenceError("two port relations: no bracket of the Schur inclusion's root")
        a, ra, y1a = max(neg, key=lambda p: p[0])
        b, rb, y1b = min(pos, key=lambda p: p[0])
        side = 0
        while n < self.MAX_EVAL:
            if b - a <= 4.0 * _ULP * max(abs(a), abs(b)):
                return self._point(self._r(0.5 * (a + b), c1, c2)[1], c1), n + 1
            t = b - rb * (b - a) / (rb - ra)
            if not (a < t < b):
                t = 0.5 * (a + b)
            rt, y1t, epst = self._r(t, c1, c2)
            n += 1
            if abs(rt) <= epst:
                return self._point(y1t, c1), n
            if rt < 0.0:
                a, ra = t, rt
                if side == -1:
                    rb *= 0.5
                side = -1
            else:
                b, rb = t, rt
                if side == 1:
                    ra *= 0.5
                side = 1
        raise ConvergenceError(f"two port relations: the Schur inclusion's root not found to rounding in "
                               f"{self.MAX_EVAL} evaluations (bracket [{a:.17g}, {b:.17g}])")


@dataclass
class PHSTrajectory(Trajectory):
    """A :class:`monotone.Trajectory` of the co-energy state y = (e, v) of a :class:`StaggeredPHS`
    (its norm the energy norm, ½‖y‖² = E)
    with the inputs u(t_k) (``inputs``, (n_t, m)), the collocated outputs gᵀy (``outputs``; the
    supplied power is u·outputs), and the energy record of (EB) per step: ``energy`` E_k,
    ``supplied``, ``dissipated``, ``numerical`` ((θ − ½)‖Δx‖²_A), ``balance_residual``
    |E_k − E_{k−1} + numerical − supplied + dissipated| / max(E scale), ``selections`` f_k on the
    relation entries (or None), ``iterations`` of the banded engine per step."""

    inputs: np.ndarray | None = None
    outputs: np.ndarray | None = None
    energy: np.ndarray | None = None
    supplied: np.ndarray | None = None
    dissipated: np.ndarray | None = None
    numerical: np.ndarray | None = None
    balance_residual: np.ndarray | None = None
    selections: np.ndarray | None = None
    iterations: np.ndarray | None = None
    disc: StaggeredPHS | None = field(default=None, repr=False)

    def flows(self, k: int = -1) -> np.ndarray:
        """The node flows (N + 1, k) at time index k (prescribed flows from the input)."""
        return self.disc.flows(self.values[k], self.inputs[k])

    def efforts(self, k: int = -1) -> np.ndarray:
        return self.disc.efforts(self.values[k])

    def flow_at(self, end: str, pair: int = 0) -> np.ndarray:
        """The flow f_pair at the end ("left" / "right") over time."""
        j = 0 if end == "left" else self.disc.N
        return np.array([self.disc.flows(y, u)[j, pair] for y, u in zip(self.values, self.inputs)])

    def boundary_effort(self, end: str, pair: int = 0) -> np.ndarray:
        """The physical effort σ_pair at the end over time (the trace of the cell variable's
        co-energy: a force, a voltage, a pressure), from the port: an Effort port's u (or 0); a Flow
        port's reaction e = m_end (u_k − u_{k−1})/h + (Gᵀē)_end (the removed node's balance, with
        its half-cell mass; NaN at t_0 — the θ-average of the effort over the step, i.e. a value at
        t_{k−1} + θh: read it there (second order for θ = ½)); a Relation's e = −c f_k − m (v_k − v_{k−1})/h (f_k the
        selection of the step; NaN at t_0); a Capacitor's e = −z; then σ = ∓e/κ."""
        d = self.disc
        S = d.system
        if end not in ("left", "right"):
            raise ValueError(f"end must be 'left' or 'right', got {end!r}")
        if not (isinstance(pair, (int, np.integer)) and 0 <= pair < d.k):
            raise ValueError(f"pair must be an integer in 0..{d.k - 1}, got {pair!r}")
        port = (S.left if end == "left" else S.right)[pair]
        kappa = S.pairs[pair].kappa
        sgn = -kappa if end == "left" else kappa            # e = sgn · σ
        j = 0 if end == "left" else d.N
        n_t = self.times.size
        th = float(self.info.get("theta", 1.0))
        from .description import Capacitor, Effort, Flow, Relation
        if isinstance(port, Effort):
            if not port.input:
                return np.zeros(n_t)
            col = d.inputs.index((end, pair))
            return self.inputs[:, col] * S.input_gains.get((end, pair), 1.0)
        e = np.full(n_t, np.nan)
        h = np.diff(self.times)
        if isinstance(port, Capacitor):
            e = -self.values[:, d.cap_index[(end, pair)]]
        elif isinstance(port, Flow):
            col = d._full_col(j, pair)
            gcol = d._Gfull[:, col].toarray().ravel()
            E = self.values[:, :d.nQ]
            Eb = th * E[1:] + (1.0 - th) * E[:-1]
            f = self.flows_at(j, pair)
            e[1:] = d.node_mass[j, pair] * np.diff(f) / h + Eb @ gcol
        else:   # Relation
            i = d.nQ + d.p_index[j, pair]
            v = self.values[:, i]
            r = int(np.flatnonzero(np.flatnonzero(d.relation_mask) == d.p_index[j, pair])[0])
            e[1:] = -port.factor * self.selections[:, r] - port.mass * np.diff(v) / h
        return e / sgn

    def flows_at(self, j: int, pair: int) -> np.ndarray:
        """The flow at node j of the pair over time (a prescribed flow from the input)."""
        d = self.disc
        i = d.p_index[j, pair]
        if i >= 0:
            return self.values[:, d.nQ + i].copy()
        for col, (jj, a, gain) in d._flow_inputs.items():
            if (jj, a) == (j, pair):
                return gain * self.inputs[:, col]
        return np.zeros(self.times.size)

    def to_pandas(self, columns=None):
        import pandas as pd

        df = pd.DataFrame({"t": self.times, "energy": self.energy})
        for i in range(self.outputs.shape[1]):
            df[f"u{i}"] = self.inputs[:, i]
            df[f"y{i}"] = self.outputs[:, i]
        return df


class PHSStepper:
    """The θ-scheme (module docstring) of a :class:`StaggeredPHS`.

    ``theta`` in [½, 1]; ``tol`` the banded engine's row tolerance (its ``rows=True`` test with
    ``units_free=True``: max_j |residual_j|/H_jj <= tol · max(max_j |r_j|/H_jj, max_j |y_start,j|),
    the same iterations in any consistent units), ``max_iter`` its cap.  ``solver``: "auto" —
    relations at one or two entries (port relations only) by the Schur complement onto them after
    one compiled banded LDLᵀ solve (one relation: its scalar resolvent, exact; two monotone ones:
    :class:`TwoPorts`, exact; two with a non-monotone law: a 2 × 2 banded inclusion),
    more (distributed relations) by :class:`monotone.solvers.banded.BandedInclusion` on the whole kept
    class; "banded": always the latter (a cross-check).  ``impedance``: κ >= 0 per input for the
    feedback u = κ z + v (:meth:`step_feedback`; the drill string's top impedance), else 0."""

    def __init__(self, disc: StaggeredPHS, theta: float = 1.0, *, tol: float = 1e-12, max_iter: int = 50,
                 solver: str = "auto", impedance=None):
        if not isinstance(disc, StaggeredPHS):
            raise ValueError(f"disc must be a StaggeredPHS, got {type(disc).__name__}")
        th = float(theta)
        if not (0.5 <= th <= 1.0):
            raise ValueError(f"theta must satisfy 1/2 <= theta <= 1 (energy-stable θ-scheme), got {theta}")
        if not (tol > 0):
            raise ValueError(f"tol must be > 0, got {tol}")
        if solver not in ("auto", "banded"):
            raise ValueError(f"solver must be 'auto' or 'banded', got {solver!r}")
        self.disc, self.theta, self.tol, self.max_iter, self.solver = disc, th, float(tol), int(max_iter), solver
        if disc.kept == "P":
            self.A_y, self.A_z, self.K = disc.A_P, disc.A_Q, (-disc.G.T).tocsr()
            self.g_y, self.g_z = disc.g_P, disc.g_Q
            self.iy, self.iz = slice(disc.nQ, disc.dim), slice(0, disc.nQ)
        else:
            self.A_y, self.A_z, self.K = disc.A_Q, disc.A_P, disc.G.tocsr()
            self.g_y, self.g_z = disc.g_Q, disc.g_P
            self.iy, self.iz = slice(0, disc.nQ), slice(disc.nQ, disc.dim)
        self.KT = self.K.T.tocsr()
        self._K, self._KT = CSR(self.K), CSR(self.KT)
        cols = lambda g: [(np.flatnonzero(g[:, c]), g[np.flatnonzero(g[:, c]), c]) for c in range(g.shape[1])]
        self._gy_cols, self._gz_cols = cols(self.g_y), cols(self.g_z)
        csc = lambda g: (sp.csc_matrix(g).indptr.astype(np.int64), sp.csc_matrix(g).indices.astype(np.int64),
                         sp.csc_matrix(g).data.astype(float))
        self._gy_csc, self._gz_csc = csc(self.g_y), csc(self.g_z)
        kap = np.zeros(disc.m) if impedance is None else np.broadcast_to(np.asarray(impedance, float), (disc.m,)).copy()
        if not np.all(np.isfinite(kap)) or np.any(kap < 0):
            raise ValueError(f"impedance must be finite and >= 0 per input (a dissipative feedback u = κz + v), got {impedance}")
        for c in np.flatnonzero(kap):
            nz = np.count_nonzero(self.g_z[:, c])
            if nz > 1:
                raise ValueError(f"impedance on input {c}: its input vector has {nz} entries in the eliminated class "
                                 f"(a diagonal elimination needs one); not implemented for this port")
        self.kappa = kap
        self._cache: dict[float, _Factor] = {}
        self._by_h: dict[float, _Factor] = {}          # the factors by the caller's h (no rounding of the key)

    def factor(self, h: float) -> _Factor:
        key = float(f"{float(h):.12g}")
        f = self._cache.get(key)
        if f is None:
            if not np.isfinite(h) or h <= 0:
                raise ValueError(f"step size h must be finite and > 0, got {h}")
            if len(self._cache) > 16:
                self._cache.clear()
            f = self._cache[key] = _Factor(self, key)
        return f

    def step(self, y_old: np.ndarray, u_old, u_new, h: float):
        """One step: (y_k, f_k on the kept class (zeros without relations), engine iterations).
        ``u_old``, ``u_new``: the inputs at t_{k−1}, t_k (with an ``impedance``, see :meth:`step_feedback`)."""
        y, f, its, _ = self.step_feedback(y_old, u_old, u_new, h)
        return y, f, its

    def collocated(self, y: np.ndarray) -> np.ndarray:
        """z = −gᵀy: the collocated outputs with the drill string's sign (supplied power −u·z; for
        the drill's top torque z is the top velocity)."""
        d = self.disc
        return -(d.g_Q.T @ y[:d.nQ] + d.g_P.T @ y[d.nQ:])

    def step_feedback(self, y_old: np.ndarray, u_old, v_new, h: float):
        """One step with the feedback u_k = κ z_k + v_k (κ = ``impedance``, z = :meth:`collocated`,
        implicit in z_k; without an impedance u_k = v_k): (y_k, f_k, iterations, u_k)."""
        F = self._by_h.get(h) if isinstance(h, float) else None
        if F is None:
            F = self.factor(h)
            if len(self._by_h) > 16:
                self._by_h.clear()
            self._by_h[float(h)] = F
        h = F.h
        th = self.theta
        m = self.disc.m
        u_old = np.asarray(u_old, float).reshape(m)
        v_new = np.asarray(v_new, float).reshape(m)
        w = v_new if th == 1.0 else th * v_new + (1.0 - th) * u_old
        if not (isinstance(y_old, np.ndarray) and y_old.dtype == np.float64 and y_old.flags.c_contiguous):
            y_old = np.ascontiguousarray(y_old, dtype=float)
        if not w.flags.c_contiguous:
            w = np.ascontiguousarray(w)
        iy, iz = self.iy, self.iz
        y0, z0 = y_old[iy], y_old[iz]
        ny = y0.size
        zeta, r, y = np.empty(z0.size), np.empty(ny), np.empty(ny)
        il, I, xl, X = F.pack
        step_solve(il, I, xl, X, F.p, z0, y0, w, h, th, zeta, r, y)
        gmat, cvec, irel, yrel = _EMPTY2, _EMPTY, _EMPTY_I, _EMPTY
        its = 0
        if F.inc is not None:
            res = F.inc.solve(r, y0=y0)
            y = np.ascontiguousarray(res.value, dtype=float)
            f = np.asarray(res.info["selection"], float)
            its = int(res.iterations)
        else:
            f = np.zeros(ny)
            if F.one is not None:              # one relation: the scalar resolvent, exact
                i, s00, solver, lam, hW = F.one
                a = y.item(i)
                yi = solver(a, lam)
                c = s00 * (a - yi)             # h W_i f_i
                f[i] = c / hW
                gmat, cvec, irel, yrel = F.gmat, np.array([c]), F.irel, np.array([yi])
            elif F.schur is not None:
                rel, Gam, Sinv, solver, _ = F.schur
                a = y[rel]
                if isinstance(solver, TwoPorts):
                    yrel, its = solver.solve(Sinv @ a, y0[rel])
                else:
                    res = solver.solve(Sinv @ a, y0=y0[rel])
                    yrel, its = np.ascontiguousarray(res.value, dtype=float), int(res.iterations)
                cvec = Sinv @ (a - yrel)       # h W_I f_I
                f[rel] = cvec / (h * self.disc.W[rel])
                gmat, irel = F.gmat, F.irel
        out = np.empty(y_old.size)
        acc = step_finish(il, I, xl, X, zeta, y, y0, th, h, gmat, cvec, irel, yrel, out, iy.start, iz.start)
        if not math.isfinite(acc):
            bad = int(np.flatnonzero(~np.isfinite(out))[0])
            raise NonFiniteError(f"non-finite state after a step (entry {bad})")
        u_new = v_new + self.kappa * self.collocated(out) if self.kappa.any() else v_new
        return out, f, its, u_new

    def simulate(self, u, y0, t) -> PHSTrajectory:
        """Run the scheme on the partition ``t`` (a :class:`Partition` or times) from the co-energy
        state ``y0`` with the inputs ``u`` (callable t ↦ R^m, a float for m = 1, or an array
        (len(t), m)); energy balance (EB) recorded at every step.  With an ``impedance`` ``u`` gives
        v of the feedback u = κz + v and ``inputs`` records the applied u."""
        d = self.disc
        P = Partition(t)
        tt, hs = P.t, P.steps
        m = d.m
        try:
            if callable(u):
                U = np.array([np.broadcast_to(np.asarray(u(s), float), (m,)) for s in tt]).reshape(tt.size, m)
            else:
                a = np.asarray(u, float)
                U = np.broadcast_to(a, (m,)) if a.ndim <= 1 and a.size in (1, m) and not (a.ndim == 1 and a.size == tt.size != m) else a
                U = np.broadcast_to(U, (tt.size, m)).copy() if U.ndim == 1 else U.reshape(tt.size, m)
        except ValueError:
            raise ValueError(f"u must be a callable t -> R^m, a constant or an array of shape (len(t), m) = "
                             f"({tt.size}, {m})") from None
        if not np.all(np.isfinite(U)):
            raise ValueError("u must be finite")
        y0 = np.asarray(y0, float)
        if y0.shape != (d.dim,) or not np.all(np.isfinite(y0)):
            raise ValueError(f"y0 must be a finite vector of length {d.dim} (StaggeredPHS.state builds one)")
        A = np.concatenate([d.A_Q, d.A_P])
        g = np.vstack([d.g_Q, d.g_P])
        n_t = tt.size
        U = U.copy()
        if self.kappa.any():                      # U: the v of u = κz + v, replaced by the applied u
            U[0] = U[0] + self.kappa * self.collocated(y0)
        Y = np.empty((n_t, d.dim))
        Y[0] = y0
        E = np.empty(n_t)
        E[0] = 0.5 * float(np.dot(A * y0, y0))
        sup, dis, num, res = (np.zeros(n_t - 1) for _ in range(4))
        its = np.zeros(n_t - 1, dtype=int)
        nrel = int(d.relation_mask.sum())
        sel = np.zeros((n_t - 1, nrel)) if nrel else None
        th = self.theta
        Wk = d.W
        for k in range(1, n_t):
            h = float(hs[k - 1])
            y, f, its[k - 1], U[k] = self.step_feedback(Y[k - 1], U[k - 1], U[k], h)
            Y[k] = y
            E[k] = 0.5 * float(np.dot(A * y, y))
            xb = th * y + (1.0 - th) * Y[k - 1]
            ub = th * U[k] + (1.0 - th) * U[k - 1]
            dx = y - Y[k - 1]
            sup[k - 1] = h * float(np.dot(ub, g.T @ xb)) if m else 0.0
            dis[k - 1] = h * float(np.dot(Wk * f, xb[self.iy]))
            num[k - 1] = (th - 0.5) * float(np.dot(A * dx, dx))
            scale = max(E[k], E[k - 1], abs(sup[k - 1]), abs(dis[k - 1]), 1e-300)
            res[k - 1] = abs(E[k] - E[k - 1] + num[k - 1] - sup[k - 1] + dis[k - 1]) / scale
            if sel is not None:
                sel[k - 1] = f[d.relation_mask]
        outs = Y @ g
        return PHSTrajectory(tt, Y, Space(A, name="energy"), {"theta": th}, inputs=U, outputs=outs, energy=E, supplied=sup,
                             dissipated=dis, numerical=num, balance_residual=res, selections=sel, iterations=its,
                             disc=d)


def simulate(disc: StaggeredPHS, u, y0, t, *, theta: float = 1.0, tol: float = 1e-12) -> PHSTrajectory:
    """:meth:`PHSStepper.simulate` in one call."""
    return PHSStepper(disc, theta, tol=tol).simulate(u, y0, t)
