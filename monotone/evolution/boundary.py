"""Nonlinear abstract boundary control systems (paper §2.2, (2.4), Lemma 2.8, Prop. 2.9).

Finite-dimensional form (docs/architecture.md).  The state space is a :class:`Space` X = R^n;
the domain of the "free" operator is dom(D_f) = X x R^m, the extra m coordinates s being the
boundary traces, and

    𝔄(x, s) = D x + E s + B(x),      𝔭(x, s) = s,

with D the operator with homogeneous boundary data (D = D_f restricted to ker 𝔭), E the n x m
matrix through which boundary values enter, B : X ⇉ X maximal monotone.  The boundary control
system (2.4) is  x' ∈ -𝔄(x, s),  𝔭(x, s) = s = u(t),  i.e. the non-autonomous problem (2.1) with

    A_t x = D x + E u(t) + B(x).

Lifting (Lemma 2.8).  p_i = (P[:, i], e_i), so 𝔭 p_i = e_i; x̃(t) = Σ p_i u_i(t) has state
part P u(t).  With z = x - P u (so z ∈ ker 𝔭 = X) the lifted operators with constant domain are

    𝒜_t z = 𝔄(z + x̃(t)) + x̃'(t) = D z + B(z + P u) + (D P + E) u + P u'.

Sign: z' = x' - x̃' ∈ -𝔄(z + x̃) - x̃', so "+ x̃'" as in Lemma 2.8.  The proof of Prop. 2.9
prints A_t z = D z + B(z + x̃) + D_f x̃ - x̃' -- that sign is a typo (as is the "+" in front of
the difference quotient of x̃ in the display ``eq:gen-z`` of the proof of Lemma 2.8); the code
follows Lemma 2.8's statement.

Numbering follows docs/architecture.md.  The LaTeX source (one shared theorem counter) numbers
Lemma 2.8 as 2.10 (``lem:equivalence-lifting``), Prop. 2.9 as 2.11 (``prop:specbcs``), the
system (2.4) as (2.6) (``eq:bndcont``) and (2.5) as (2.11) (``eq:B2shift``).  Under (2.5) B(z + P u) = B(z) and 𝒜_t = (D + B) + c(t).

Implicit Euler on the lifted problem with x̃' replaced by the difference quotient
d_k = (x̃(t_k) - x̃(t_{k-1}))/h_k (the g_k correction of Lemma 2.8's proof) reproduces the
direct iterates exactly: x_k = z_k + P u(t_k).  With the exact x̃'(t_k) the iterates differ by
O(h) and converge to the same limit.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import scipy.sparse as sp

from .scheme import Partition, Trajectory, implicit_euler
from monotone.operators.linear import Linear
from monotone.operators.maximal import MaximalMonotone, Translate
from monotone.operators.sets import EmptySet
from monotone.operators.spaces import Space, as_space

__all__ = ["BoundaryControlSystem", "BoundaryTrajectory", "Prop29Report", "check_prop_2_9"]


def _as_matrix(M, rows: int, name: str, cols: int | None = None):
    if sp.issparse(M):
        M = M.tocsr().astype(float)
    else:
        M = np.asarray(M, dtype=float)
        if M.ndim == 1:
            M = M[:, None]
    if M.ndim != 2 or M.shape[0] != rows or (cols is not None and M.shape[1] != cols):
        want = f"({rows}, {cols})" if cols is not None else f"({rows}, m) or ({rows},)"
        raise ValueError(f"{name} must have shape {want}, got {M.shape}")
    data = M.data if sp.issparse(M) else M
    if not np.all(np.isfinite(data)):
        raise ValueError(f"{name} must be finite")
    return M


@dataclass
class BoundaryTrajectory(Trajectory):
    """A :class:`Trajectory` of the state x of a boundary control system, plus the boundary
    values ``inputs[k] = u(t_k)`` (shape (n+1, m), so 𝔭(x_k, s_k) = u(t_k)) and, for a lifted
    run, the lifted iterates ``lifted[k] = z_k = x_k - P u(t_k)`` (else None)."""

    inputs: np.ndarray | None = None
    lifted: np.ndarray | None = None


@dataclass
class Prop29Report:
    """Outcome of :func:`check_prop_2_9` (hypotheses of Prop. 2.9, plus 0 ∈ int dom B).

    ``skew_defect`` = max over the dot tests of |<x, Dy> + <Dx, y>| / (||x|| ||Dy|| + ||Dx|| ||y||);
    ``shift_defect`` = largest discrepancy between B(x) and B(x + P u) found (images compared by
    projecting probe points; resolvents compared through J(y + P u) = J(y) + P u);
    ``interior_radius`` = radius of the probed ball around 0.
    """

    skew_adjoint: bool
    skew_defect: float
    shift_invariant: bool
    shift_defect: float
    zero_interior: bool
    interior_radius: float
    samples: int
    messages: list[str] = field(default_factory=list)

    @property
    def ok(self) -> bool:
        """True when all the hypotheses of Prop. 2.9 checked here hold (skew-adjointness, shift invariance,
        zero interior)."""
        return self.skew_adjoint and self.shift_invariant and self.zero_interior

    def raise_if_failed(self) -> None:
        """Raise a ValueError listing the violated hypotheses of Prop. 2.9, if any."""
        if not self.ok:
            raise ValueError("BoundaryControlSystem violates Prop. 2.9: " + "; ".join(self.messages))

    def __str__(self) -> str:
        mark = lambda b: "ok  " if b else "FAIL"
        return "\n".join([
            "Prop. 2.9 hypotheses:",
            f"  [{mark(self.skew_adjoint)}] (i)   D = D_f|ker p skew-adjoint in X   (dot-test defect {self.skew_defect:.2e})",
            f"  [{mark(self.shift_invariant)}] (ii)  B(x + P u) = B(x)  (2.5)          (defect {self.shift_defect:.2e})",
            f"  [{mark(self.zero_interior)}] (iii) 0 ∈ int dom B                    (ball radius {self.interior_radius:g})",
        ] + [f"  {m}" for m in self.messages])


class BoundaryControlSystem:
    """The boundary control system (2.4) in the finite-dimensional form 𝔄(x, s) = Dx + Es + B(x),
    𝔭(x, s) = s, with lifting vectors p_i = (P[:, i], e_i) (§2.2, Lemma 2.8, Prop. 2.9).

    Parameters
    ----------
    X:
        The state space (a :class:`Space`, or anything :func:`as_space` accepts).
    D:
        D = D_f restricted to ker 𝔭 (homogeneous boundary data): a ``Linear`` operator or an
        n x n matrix (dense or scipy sparse).  Prop. 2.9 (i) asks it to be skew-adjoint in X.
    E:
        n x m matrix (1-D for m = 1): D_f(x, s) = D x + E s.
    B:
        The maximal monotone part B : X ⇉ X, or None for B = 0.
    lifts:
        P, n x m (1-D for m = 1): the state parts of the lifting vectors p_i.
    generator:
        Optional operator to use for the resolvents of D + B (e.g. a fast structured solver);
        by default ``Linear(X, D) + B`` from :mod:`monotone.operators`.
    """

    def __init__(self, X, D, E, B: MaximalMonotone | None = None, *, lifts, generator: MaximalMonotone | None = None):
        self.space: Space = as_space(X)
        n = self.space.dim
        Dm = getattr(D, "matrix", D)
        if isinstance(D, MaximalMonotone) and getattr(D, "space", self.space) != self.space:
            raise ValueError("D must act on the space X")
        self._D_linear = D if (isinstance(D, MaximalMonotone) and hasattr(D, "matrix")) else None
        self.D = _as_matrix(Dm, n, "D", n)
        self.E = _as_matrix(E, n, "E")
        self.m = self.E.shape[1]
        self.P = _as_matrix(lifts, n, "lifts", self.m)
        if sp.issparse(self.P):
            self.P = self.P.toarray()
        if sp.issparse(self.E):
            self.E = self.E.toarray()
        if B is not None:
            if not isinstance(B, MaximalMonotone):
                raise ValueError(f"B must be a MaximalMonotone operator on X or None, got {type(B).__name__}")
            if getattr(B, "space", None) is not None and B.space.dim != n:
                raise ValueError(f"B acts on a space of dim {B.space.dim}, expected dim X = {n}")
        self.B = B
        if generator is not None:
            if not isinstance(generator, MaximalMonotone):
                raise ValueError("generator must be a MaximalMonotone operator (the operator D + B)")
            if generator.space.dim != n:
                raise ValueError(f"generator acts on dim {generator.space.dim}, expected {n}")
        self._generator = generator
        self._shift_checked: bool | None = None

    # -- structure ------------------------------------------------------------------------------
    @property
    def n(self) -> int:
        """The dimension of the state space X."""
        return self.space.dim

    @property
    def D_f(self) -> np.ndarray:
        """The n x (n + m) matrix of D_f on dom(D_f) = X x R^m: D_f(x, s) = [D | E] (x, s)."""
        Dd = self.D.toarray() if sp.issparse(self.D) else self.D
        return np.hstack([Dd, self.E])

    @property
    def D_f_lifts(self) -> np.ndarray:
        """D_f p_i = D P[:, i] + E[:, i] as the columns of an n x m array."""
        return np.asarray(self.D @ self.P) + self.E

    def lifting(self, u) -> np.ndarray:
        """State part of the lifting x̃ = Σ p_i u_i of Lemma 2.8: P u."""
        return self.P @ self._u_vec(u, "u")

    @property
    def generator(self) -> MaximalMonotone:
        """The operator D + B whose resolvents the scheme uses (maximal monotone under Prop. 2.9)."""
        if self._generator is None:
            self._generator = self._library_generator()
        return self._generator

    def _library_generator(self) -> MaximalMonotone:
        """Linear(X, D) + B (a Sum with linear_part() = D, as the θ-variant needs)."""
        if getattr(self, "_library_gen", None) is None:
            L = self._D_linear if self._D_linear is not None else Linear(self.space, self.D)
            self._library_gen = L if self.B is None else L + self.B
        return self._library_gen

    def A(self, u) -> MaximalMonotone:
        """A_t of (2.4) for the boundary value u = u(t):  x ↦ D x + E u + B(x)."""
        return Translate(self.generator, self.E @ self._u_vec(u, "u"))

    def lifted_operator(self, u, udot) -> MaximalMonotone:
        """𝒜_t of Lemma 2.8 for u = u(t), udot = x̃'-coefficients u'(t), under (2.5):
        z ↦ D z + B(z) + (D P + E) u + P udot."""
        return Translate(self.generator, self._lift_shift(self._u_vec(u, "u"), self._u_vec(udot, "udot")))

    def _lift_shift(self, u: np.ndarray, ud: np.ndarray) -> np.ndarray:
        return self.D_f_lifts @ u + self.P @ ud

    def _u_vec(self, u, name: str) -> np.ndarray:
        a = np.atleast_1d(np.asarray(u, dtype=float)).ravel()
        if a.size != self.m:
            raise ValueError(f"{name} must have length m = {self.m}, got {a.size}")
        if not np.all(np.isfinite(a)):
            raise ValueError(f"{name} must be finite")
        return a

    def _u_values(self, u, t: np.ndarray, name: str = "u") -> np.ndarray:
        if callable(u):
            return np.array([self._u_vec(u(s), f"{name}(t)") for s in t])
        a = np.asarray(u, dtype=float)
        if a.ndim == 1 and self.m == 1:
            a = a[:, None]
        if a.shape != (t.size, self.m):
            raise ValueError(f"{name} given as an array must have shape (len(t), m) = ({t.size}, {self.m}), got {a.shape}")
        if not np.all(np.isfinite(a)):
            raise ValueError(f"{name} must be finite")
        return a

    # -- checks ---------------------------------------------------------------------------------
    def check(self, **kw) -> "Prop29Report":
        """:func:`check_prop_2_9` on this system."""
        return check_prop_2_9(self, **kw)

    def validate(self, **kw) -> "Prop29Report":
        """Run :func:`check_prop_2_9`; raise ``ValueError`` naming every failed hypothesis."""
        rep = check_prop_2_9(self, **kw)
        rep.raise_if_failed()
        return rep

    # -- simulation -----------------------------------------------------------------------------
    def simulate(self, u, x0, t, *, lifted: bool = False, udot=None, difference_quotient: bool = True,
                 theta: float = 1.0, check_shift: bool = True) -> BoundaryTrajectory:
        """Implicit Euler (2.2) for (2.4), directly or through the lifting of Lemma 2.8.

        Direct (``lifted=False``): x_k = J_{h_k(D+B)}(x_{k-1} - h_k E u(t_k)), i.e.
        (x_k - x_{k-1})/h_k ∈ -𝔄(x_k, s_k) with 𝔭(x_k, s_k) = s_k = u(t_k).

        Lifted (``lifted=True``): z_0 = x0 - P u(0) and
        z_k = J_{h_k 𝒜_{t_k}}(z_{k-1}) = J_{h_k(D+B)}(z_{k-1} - h_k[(DP + E) u(t_k) + P d_k]),
        with d_k = (u(t_k) - u(t_{k-1}))/h_k (``difference_quotient=True``, Lemma 2.8's g_k
        correction; then x_k = z_k + P u(t_k) equals the direct iterate up to solver tolerance)
        or d_k = ``udot(t_k)`` (``difference_quotient=False``: the lifted problem of Lemma 2.8
        discretised as it stands; O(h) away from the direct iterates, same limit).  Uses (2.5),
        B(z + P u) = B(z), which is checked on samples first (``check_shift``).

        ``u`` is a callable t -> R^m (a float for m = 1) or an array of the values u(t_k).
        ``theta`` selects the θ-variant of :func:`implicit_euler` on the linear part D (resolvents
        of θD + B from :mod:`monotone`, also when a ``generator`` was given); the
        boundary terms of D_f(x, s) = D x + E s are then weighted like D, i.e. E u(t_k) is replaced
        by E(θ u(t_k) + (1-θ) u(t_{k-1})) (and (DP + E) u likewise, and udot in the exact-derivative
        lifted run).  This is the θ-method applied to D_f itself: θ = 1/2 is second order for
        smooth data and the lifting identity above holds for every θ.
        Returns a :class:`BoundaryTrajectory` of the state x (with ``lifted`` = z for lifted runs).
        """
        P_ = Partition(t)
        tt, h = P_.t, P_.steps
        x0 = self.space.check_vector(x0, "x0")
        U = self._u_values(u, tt)
        theta = float(theta)
        Ub = U[1:] if theta == 1.0 else theta * U[1:] + (1.0 - theta) * U[:-1]
        # the θ-variant needs the split D + B: a user generator is used for theta = 1 only
        op = self.generator if theta == 1.0 else self._library_generator()
        if not lifted:
            if udot is not None or not difference_quotient:
                raise ValueError("udot / difference_quotient=False apply to lifted=True only")
            f = -(Ub @ self.E.T)
            tr = implicit_euler(op, x0, tt, f, theta=theta, return_trajectory=True)
            return BoundaryTrajectory(tr.times, tr.values, self.space, tr.info, inputs=U, lifted=None)
        if difference_quotient:
            if udot is not None:
                raise ValueError("udot is used only with difference_quotient=False")
            Ud = np.diff(U, axis=0) / h[:, None]
        else:
            if udot is None:
                raise ValueError("difference_quotient=False needs udot (the derivative u'(t))")
            Udv = self._u_values(udot, tt, "udot")
            Ud = Udv[1:] if theta == 1.0 else theta * Udv[1:] + (1.0 - theta) * Udv[:-1]
        if check_shift and self.B is not None and self._shift_checked is None:
            rep = check_prop_2_9(self, samples=4, check_skew=False, check_interior=False)
            self._shift_checked = rep.shift_invariant
        if check_shift and self._shift_checked is False:
            raise ValueError("lifted simulation needs Prop. 2.9 (ii), B(x + P u) = B(x) (2.5), which fails for "
                             "this system; simulate with lifted=False")
        z0 = x0 - self.P @ U[0]
        f = -(Ub @ self.D_f_lifts.T + Ud @ self.P.T)
        tr = implicit_euler(op, z0, tt, f, theta=theta, return_trajectory=True)
        xs = tr.values + U @ self.P.T
        return BoundaryTrajectory(tr.times, xs, self.space, tr.info, inputs=U, lifted=tr.values)

    def __repr__(self) -> str:
        return f"BoundaryControlSystem(n={self.n}, m={self.m}, B={self.B!r})"


# ----------------------------------------------------------------------------------------------
# Prop. 2.9 checks
# ----------------------------------------------------------------------------------------------
def _sets_differ(S1, S2, probes: np.ndarray) -> float:
    """Largest projection discrepancy of probe points onto two closed convex sets (0 if equal)."""
    e1, e2 = isinstance(S1, EmptySet), isinstance(S2, EmptySet)
    if e1 or e2:
        return 0.0 if (e1 and e2) else np.inf
    d = 0.0
    for q in probes:
        a, b = S1.project(q), S2.project(q)
        d = max(d, float(np.linalg.norm(a - b)) / (1.0 + float(np.linalg.norm(q))))
    return d


def check_prop_2_9(system: BoundaryControlSystem, *, samples: int = 8, radius: float = 1e-3, scale: float = 1.0,
                   tol: float = 1e-9, shift_tol: float = 1e-8, rng: np.random.Generator | int | None = 0, check_skew: bool = True,
                   check_interior: bool = True) -> Prop29Report:
    """Check the hypotheses of Prop. 2.9 on a (discretised) boundary control system.

    (i)   D = D_f|ker 𝔭 is skew-adjoint in X: dot tests <x, Dy>_X + <Dx, y>_X = 0 on ``samples``
          random pairs, relative defect <= ``tol``.
    (ii)  defect <= ``shift_tol`` (relative; resolvents of B may be solver-accurate).
    (ii)  (2.5): x + P u ∈ dom B and B(x + P u) = B(x) for sampled x ∈ dom B (scale ``scale``)
          and u: images compared by projecting probe points onto both (closed convex sets
          are equal iff all projections agree), and resolvents through the equivalent
          J_{λB}(y + P u) = J_{λB}(y) + P u.
    (iii) 0 ∈ int dom B: exactly from ``B.domain_box()`` when B knows it (lo < 0 < hi in every
          coordinate), otherwise by probing: the points ±radius·e_i (all i) and ``samples``
          random points of the sphere of that radius lie in dom B (for convex int dom B the
          cross-polytope they span is then inside).
    Returns a :class:`Prop29Report`; it does not raise (see :meth:`BoundaryControlSystem.validate`).
    """
    if int(samples) != samples or samples < 1:
        raise ValueError(f"samples must be a positive integer, got {samples}")
    for name, v in (("radius", radius), ("scale", scale), ("tol", tol), ("shift_tol", shift_tol)):
        if not np.isfinite(v) or v <= 0:
            raise ValueError(f"{name} must be finite and > 0, got {v}")
    rng = np.random.default_rng(rng)
    X, n, m = system.space, system.n, system.m
    msgs: list[str] = []

    skew_def = 0.0
    if check_skew:
        for _ in range(samples):
            x, y = rng.standard_normal(n), rng.standard_normal(n)
            Dx, Dy = np.asarray(system.D @ x).ravel(), np.asarray(system.D @ y).ravel()
            den = X.norm(x) * X.norm(Dy) + X.norm(Dx) * X.norm(y)
            num = abs(X.inner(x, Dy) + X.inner(Dx, y))
            skew_def = max(skew_def, num / den if den > 0 else 0.0)
    skew_ok = skew_def <= tol
    if not skew_ok:
        msgs.append(f"(i) D = D_f restricted to ker p is not skew-adjoint in X: <x, Dy> + <Dx, y> != 0 "
                    f"(relative dot-test defect {skew_def:.3e} > tol {tol:g})")

    B = system.B
    shift_def, int_ok = 0.0, True
    if B is not None:
        has_image = True
        for _ in range(samples):
            x = scale * rng.standard_normal(n)
            uu = scale * rng.standard_normal(m)
            for _ in range(8):  # find a point of dom B along the ray
                if B.in_domain(x):
                    break
                x = 0.5 * x
            xs = x + system.P @ uu
            if has_image:
                try:
                    S1, S2 = B.image(x), B.image(xs)
                except NotImplementedError:
                    has_image = False
                else:
                    ref = S1 if not isinstance(S1, EmptySet) else S2
                    c = 0.0 if isinstance(ref, EmptySet) else float(np.linalg.norm(ref.nearest_to_zero()))
                    probes = (1.0 + c) * rng.standard_normal((4, n))
                    shift_def = max(shift_def, _sets_differ(S1, S2, probes))
            y = scale * rng.standard_normal(n)
            lam = float(np.exp(rng.uniform(np.log(0.1), np.log(10.0))))
            Jy, Jys = B.resolvent(y, lam), B.resolvent(y + system.P @ uu, lam)
            d = float(np.linalg.norm(Jys - Jy - system.P @ uu)) / (1.0 + float(np.linalg.norm(y)) + float(np.linalg.norm(system.P @ uu)))
            shift_def = max(shift_def, d)
        box = B.domain_box() if (check_interior and hasattr(B, "domain_box")) else None
        if box is not None:
            # structural: int dom B ⊇ the open box (lo, hi) and dom B ⊂ [lo, hi]
            lo, hi = np.asarray(box[0], float), np.asarray(box[1], float)
            bad_i = np.flatnonzero(~((lo < 0.0) & (hi > 0.0)))
            int_ok = bad_i.size == 0
            if not int_ok:
                i = int(bad_i[0])
                msgs.append(f"(iii) 0 is not in the interior of dom B: dom B ⊂ [lo, hi] with lo[{i}] = {lo[i]:g}, "
                            f"hi[{i}] = {hi[i]:g} (coordinate {i}; {bad_i.size} coordinate(s) in all)")
        elif check_interior:
            probes = [radius * s * e for e in np.eye(n) for s in (1.0, -1.0)]
            for _ in range(samples):
                v = rng.standard_normal(n)
                probes.append(radius * v / np.linalg.norm(v))
            bad = [p for p in probes if not B.in_domain(p)]
            int_ok = not bad
            if bad:
                msgs.append(f"(iii) 0 is not in the interior of dom B: {len(bad)} of {len(probes)} points of the ball "
                            f"of radius {radius:g} around 0 lie outside dom B (e.g. {np.round(bad[0], 12).tolist()[:6]})")
    shift_ok = shift_def <= shift_tol
    if not shift_ok:
        msgs.append(f"(ii) B is not shift-invariant along the lifts (2.5): B(x + P u) != B(x) "
                    f"(defect {shift_def:.3e})")
    return Prop29Report(skew_ok, skew_def, shift_ok, shift_def, int_ok, radius, samples, msgs)
