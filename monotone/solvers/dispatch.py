r"""The resolvent of a sum D + B, :func:`resolve_sum`, and which path each operator takes (Minty, Thm 2.2:
(I + lam A)^{-1} is defined on all of X).

Closed forms live with the operators and laws (:mod:`monotone.operators`, :mod:`monotone.laws`).  The
solver-based paths for the resolvent J_lam x = (I + lam A)^{-1} x, each returning a
:class:`~monotone.operators.ResolventResult` that says whether the value is exact (to rounding)
or solver-accurate, and to what tolerance.

Which path each operator takes
------------------------------
* ``ScalarLaw`` / ``Nemytskii`` / ``Product`` / ``Translate`` / ``Scaled``: the closed form of
  ``op.resolve`` (exact).  :func:`prox_clarabel` (or ``op.resolve(x, lam, method="clarabel")``)
  solves the proximal problem (P) below with clarabel instead -- solver-accurate.  The conic
  form of a scalar law is its own hook ``ScalarLaw.conic_potential`` (the conjugate's, for the
  gap form, ``ScalarLaw.conjugate``; the pieces of the polish, ``ScalarLaw.pieces``).  Built in:
  Coulomb (epigraph t >= |u|, viscous part in P), NormalCone (bounds, equality if lo = hi),
  Relay (u = p - m, p, m >= 0), DeadZone (r >= |u| - w, r >= 0, cost r^2), Saturation (Huber as
  inf-convolution: min_a (k/2) a^2 + M|u - a|), FunnelBarrier (two exponential cones
  (r, 1, 1 -+ u)), Zero (nothing), a Sum of these (sum of potentials), a symmetric monotone
  ``Linear`` (quadratic).  ``MonotoneFunction`` (and any law without the hook) has no
  conic form: ``ValueError`` naming the hook.
* ``Sum`` D + B (D = ``S.linear_part()``, B = ``S.nonlinear_part()``), :func:`resolve_sum`:

  - ``method="clarabel"``: :class:`ConicResolvent`.  If B is Zero on a set I1 of blocks with
    D[I1, I1] = 0 (the two-block form of first-order wave systems; for the drill string
    I1 = tau, I2 = (L, L_b)) the I1 unknowns are eliminated and one SPD conic program in the
    I2 unknowns is solved; if D is symmetric monotone (I1 = {}) nothing is eliminated.  For any
    other monotone D (general skew D, or no block to eliminate) the *gap form* of the monotone
    variational inequality is solved instead (below; needs conic forms of phi and of its
    conjugate phi*: the laws' ``conjugate`` hooks -- Coulomb, NormalCone, Relay, DeadZone,
    Saturation, Zero).  Built once per
    (D, B, lam), re-solved with only q (and b) updated.
  - ``method="splitting"``: :class:`SplittingResolvent`, Douglas--Rachford on F = (I + lam D) - x
    and lam B (one sparse LU per lam, the closed-form resolvent of B per iteration), for any
    monotone ``Linear`` D and any B with a resolvent.
  - ``method=None``: the two-block / symmetric clarabel program when the structure and a conic
    form exist (robust, iteration count independent of n and lam); else Douglas--Rachford
    (+ polish; fastest for moderate lam ||D||), capped at 500 iterations, falling back to the
    clarabel gap form when it stalls.
  - ``polish=True`` (default in :func:`resolve_sum`): when every law of B is polyhedral
    (its ``pieces`` hook: Coulomb, NormalCone, Relay, DeadZone, Saturation, Zero) a primal-dual active-set step on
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

import numpy as np

from .splitting import cached_splitting
from .conic import cached_conic, prox_clarabel, translate_parts
from monotone.operators.maximal import Sum, Translate
from monotone.operators.resolvent import check_lambda, ResolventResult
from monotone.errors import ConvergenceError
from monotone.solvers.banded.twoblock import banded_resolvent

__all__ = ["resolve_sum"]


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
    if isinstance(S, Translate):  # (D + B) + f, as built by ``D + B + f``
        S, f = translate_parts(S)
        x = x - lam * f
    if not hasattr(S, "linear_part"):
        raise ValueError(f"resolve_sum: S must be a Sum (D + B), got {type(S).__name__}")
    D = S.linear_part()
    B = S.nonlinear_part()
    if method not in (None, "clarabel", "splitting"):
        raise ValueError(f"method must be None, 'clarabel' or 'splitting', got {method!r}")
    if B is not None and isinstance(B, Translate):  # J_{S + f}(x) = J_S(x - lam f)
        B, f = translate_parts(B)
        x = x - lam * f
        if B.is_zero:
            B = None
    # cache owner: B itself when it is one of the terms of S (persistent), else S (B is then a
    # composite that S.nonlinear_part() builds afresh on every call)
    own = B if (B is None or any(B is t for t in getattr(S, "terms", [B]))) else S
    if D is None and B is not None and isinstance(B, Sum):
        # several nonlinear terms and no linear part: only the proximal problem of the summed potentials
        return cached_conic(B, lam, None, tol, max_iter or 200, owner=own).solve(x, polish=polish)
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
        # 0. the O(N) banded two-block path (monotone.solvers.banded) when D is banded skew and B separable
        fast = banded_resolvent(own, D, B, lam)
        if fast is not None:
            try:
                return fast.solve(x)
            except ConvergenceError as exc:
                # never observed; then the general path, counted and named, not silent
                try:
                    res = resolve_sum(S_in, x_in, lam, method="clarabel")
                except ValueError:
                    res = resolve_sum(S_in, x_in, lam, method="splitting")
                res.info["fallbacks"] = 1
                res.info["banded_error"] = str(exc)
                res.method += f" (fallback from the banded path: {exc})"
                return res
        # 1. the two-block (or symmetric) clarabel program when the structure and a conic form exist
        try:
            solver = cached_conic(B, lam, D, tol, max_iter or 200, form="two-block", owner=own)
        except ValueError:
            solver = None
        if solver is not None:
            return solver.solve(x, polish=polish)
        # 2. Douglas-Rachford (+ polish), capped; 3. if it stalls (lam ||D|| >> 1), the gap form
        try:
            return cached_splitting(D, B, lam, tol or 1e-10, min(max_iter or 5000, 500), polish, owner=own).solve(x)
        except ConvergenceError as exc:
            try:
                solver = cached_conic(B, lam, D, None, 200, form="gap", owner=own)
            except ValueError:
                raise exc from None
            res = solver.solve(x, polish=polish)
            res.info["splitting"] = str(exc)
            return res
    if method == "clarabel":
        return cached_conic(B, lam, D, tol, max_iter or 200, owner=own).solve(x, polish=polish)
    return cached_splitting(D, B, lam, tol or 1e-10, max_iter or 5000, polish, owner=own).solve(x)
