r"""The O(N) resolvent of D + B for banded skew D and separable B (issue 13).

Problem
-------
On a diagonally weighted space X = X1 × X2 (weights W1, W2) let D be a monotone ``Linear``
with the two-block (bipartite) form D = [[0, M12], [M21, M22]], skew on the coupling in X
(W2 M21 = −(W1 M12)ᵀ; e.g. a staggered grid: strains | velocities, M12 bidiagonal), and let
B = 0 on X1 and B2 = a Nemytskii relation (B2 y)_i = F_i(s_i y_i) on X2 (scalar laws,
set-valued allowed; F_i + γ_i I monotone, γ_i >= 0 the law's ``gamma``).  The resolvent
Y = (I + λ(D + B))⁻¹ x eliminates Y1 = x1 − λ M12 Y2 and leaves (``monotone/solvers/dispatch.py``,
"Two-block elimination")

    H y + λ W2 B2(y) ∋ b,   H = W2 + λ W2 M22 + λ² M12ᵀ W1 M12,   b = W2 (x2 − λ M21 x1),   (R)

with H symmetric positive definite and banded (tridiagonal for a staggered grid).  (R) is the
optimality condition of the strongly convex problem
min ½ yᵀH y − bᵀy + λ Σ_i w_i φ_i(s_i y_i)/s_i (φ_i' = F_i, shifted by γ_i/2 u² if γ_i > 0:
then H̃ = H − λ W2 diag(γ s) must be positive definite -- checked, ``ValueError`` otherwise).
:class:`BandedInclusion` solves (R) for any SPD banded H (the stepper's eliminated step is
of this form with y = the nodal velocities); :class:`monotone.solvers.banded.BandedResolvent` does the
elimination.

Method: semismooth Newton on the forward-backward envelope, with a line search
---------------------------------------------------------------------------------
In the law variables u = s y (so that each law is applied to one coordinate) write (R) as
0 ∈ ∇q(u) + ∂g(u), q(u) = ½uᵀH̃u − b_uᵀu (H̃ SPD), g(u) = Σ c_i φ̃_i(u_i) separable convex.
With a diagonal metric Γ satisfying Γ⁻¹ ≻ H̃ (chosen per law group by Gershgorin:
Γ_i <= β / Σ_j |H_ij|, β = 0.9) let T(u) = prox^Γ_g(u − Γ∇q(u)) (componentwise the
laws' resolvents J_{μ_i F_i}, μ_i = Γ_i c_i, the γ-shift folded in:
J_{μ(F+γ)}(z) = J_{μ/(1+μγ) F}(z/(1+μγ))) and R(u) = u − T(u).  The forward-backward
envelope (Patrinos & Bemporad 2013; Stella, Themelis & Patrinos 2017)

    E(u) = min_w  q(u) + ∇q(u)ᵀ(w − u) + ½‖w − u‖²_{Γ⁻¹} + g(w)

is, for quadratic q, the partial minimum of a jointly convex function of (u, w) whose
quadratic part [[A, −A], [−A, Γ⁻¹]], A = Γ⁻¹ − H̃, is positive definite (Schur complement
Γ⁻¹ − A = H̃ ≻ 0); so E is strongly convex and C¹ with ∇E(u) = A R(u), Lipschitz, and its
unique minimiser is the unique solution of (R) (the fixed point of T).  With P = diag(∂T_i)
∈ [0, 1] (the slopes dJ/dx of the laws' resolvents: 0 where sticking, 1/(1 + μF') where
sliding) the Newton matrix G = A (I − P(I − ΓH̃)) = A(A⁻¹ − PΓ)A is symmetric and uniformly
positive definite (A⁻¹ − PΓ ⪰ A⁻¹ − Γ ≻ 0 because H̃ ≻ 0), for *every* P ∈ [0, 1]; the
direction d solves (I − P(I − ΓH̃)) d = −R, which after dividing the sliding rows by PΓ and
eliminating the sticking rows (P = 0: d_i = −R_i) is one SPD banded solve (a compiled LDLᵀ: the
twisted one for tridiagonal H̃, the band one of :mod:`monotone.solvers.banded.wide` otherwise): O(N p²).  So d is a gradient-related descent direction of E with
∇E·d = −Rᵀ(A⁻¹ − PΓ)⁻¹R < 0.

Step acceptance (no potentials needed: E is never evaluated).  Along the direction,
φ(t) = E(u + td) is convex with φ'(t) = R(u + td)ᵀA d, so φ'(t) <= σφ'(0) implies the
Armijo condition φ(t) − φ(0) <= tφ'(t) <= σtφ'(0), and any t' > t with φ'(t') <= 0 has
φ(t') <= φ(t).  One iteration: (a) t = 1 is accepted if ‖R‖ at the trial point is at most half
the smallest residual so far (a record); (b) if the trial point shows another sticking set,
the direction is recomputed once with the slopes seen there (any P ∈ [0, 1] gives a descent
direction); (c) t = 1, ½, ¼, ... down to 1e-3 until φ'(t) <= 1e-4 φ'(0), then doubled while
φ' stays <= 0 (at most 6 times); (d) if no t >= 1e-3 passes, the forward-backward step
u ← T(u), which decreases E by at least ½RᵀAR (E(T u) <= f(T u) = E(u) − ½RᵀAR for
quadratic q).  Global convergence: every non-record iteration decreases E by at least
c‖R‖² (c > 0 from the bounds on G and t >= 1e-3, or from ½RᵀAR), so if only finitely many
records occur, Σ‖R_k‖² < ∞ and R → 0; if infinitely many occur, ‖R‖ → 0 along them.  Either
way (error bound of the strongly convex problem, ‖u − u*‖ <= κ‖R(u)‖, and E decreasing between
records, whose sublevel sets shrink to u*) the iterates converge to u*.  Locally (semismooth
T, P an element of the generalised Jacobian) the unit step is a record and convergence is
superlinear; for piecewise-linear laws (Coulomb, normal cones, relays, dead zones) it is
finite: once the pieces are identified the Newton step solves the linear system of those
pieces, and the returned point p = T(u) has the sticking entries exactly on their kinks
(soft-threshold zeros, interval ends).  Cost per iteration: a few O(N) vector operations, the
laws' vectorised resolvents (one call per law object and metric group) and one banded
LDLᵀ factorisation (reused when the slopes did not change); measured 1-13 iterations per step.

Local passes (:meth:`BandedInclusion._window_pass`).  When the rows whose residual exceeds the
tolerance lie in clusters covering less than a quarter of the entries (e.g. a stick-slip front,
or a cluster of thousands of nodes that sticks at once; with the exact chain method, after the
first global iteration, any part of them), the restricted problems on windows
around the clusters (± ``window`` entries, the outside held fixed: again of the form (R), with a
principal block of H̃, so strongly convex) are solved exactly by the chain method of
:mod:`monotone.solvers.banded.chain` where it applies (tridiagonal M-matrix H, piecewise-linear laws: dynamic
programming along the window, no iteration), else by this method without windows, and the
result is accepted only if it is a record (‖R‖ at most half the smallest so far), else
discarded.  A cold start (no ``y0``: the law-free solution, whose residual is global) with the
chain method runs its pass first, over any part, before a Newton iteration (issue 25's random
two-block resolvent: one chain pass instead of one Newton iteration and a chain pass; without
the chain method 10-16 Newton iterations).  Accepted passes are records, so the convergence argument below is unchanged; each
costs O(window) per inner iteration instead of O(N).  Why: in the Newton matrix a sticking row
decouples, so a global iteration moves a stick/slip boundary by a bounded number of nodes; the
passes do those many cheap iterations locally (measured on the benchmark string at 1e5 cells,
the step where ~3200 nodes stick at once: 2 global iterations and 5 rounds instead of 111
global iterations).

Compiled passes.  For a tridiagonal H̃ (every staggered grid) the O(N) vector operations of an
iteration -- z = u − Γ(H̃u − b), R and ‖R‖, the certificate e = A R, A d, and the Newton solve with
its LDLᵀ factorisation -- are single passes compiled by numba (:mod:`monotone.solvers.banded.kernels`, imported
when such an inclusion is built); the algorithm above and every decision stay here.  Where every law
is piecewise linear with full domain, T(u) itself -- the forward step, the laws' resolvents and R --
is one compiled pass over the laws' tables (:mod:`monotone.solvers.banded.tables`, from their ``pieces()``, the
representation the chain method uses; :func:`monotone.solvers.banded.kernels.pwl_eval`), else the laws' own vectorised resolvents are called.  Wider
bands (half-bandwidth 2..8) have the same passes on the whole band (:mod:`monotone.solvers.banded.wide`),
used when no local pass restricts the matrix (``window=None``, the default for them); with an explicit
``window`` they run the algorithm with numpy passes.  The work vectors of a solve are recycled by the
next one (:meth:`BandedInclusion._new`).

Certificate.  p = T(u) satisfies (R) exactly with the right-hand side b + e, e = A R(u) (in y:
s e), and the element f = Γ⁻¹(z − p) of the subdifferential at p.  For the exact solution y* and
δ = p − y* (in y), H̃δ + λW(B̃(p) − B̃(y*)) ∋ s e with B̃ = B + γ s monotone, so
‖δ‖²_{H̃} <= (s e)ᵀδ <= ‖s e‖_{H̃⁻¹}‖δ‖_{H̃}: the error in the H̃-norm is at most ‖s e‖_{H̃⁻¹}; with
D = diag(H̃_jj − Σ_{k≠j} |H̃_jk|) > 0 (the Gershgorin margins, H̃ − D diagonally dominant, so H̃ ⪰ D)
it is at most ‖s e‖_{D⁻¹}, an O(n) pass (used when every margin is > 0; else one solve with the
factorised H̃).  That is the iteration's stopping test.  The reported ``tol`` is the same bound made
rounding-proof (:mod:`monotone.solvers.banded.certificate`: the residual of the returned y with its
selection clipped into the laws' intervals, each entry enlarged by the bound on its own rounding
error), which the iteration's floating-point e could undercut at the rounding level: the same units as ‖y‖_{H̃}, so no unit system enters
it, and no division by 1 − λγ (which rounded to 0 for λγ near 1 although H̃ ≻ 0).  For monotone
laws H̃ = H, and for the two-block resolvent H ⪰ the energy of the eliminated block
(:mod:`monotone.solvers.banded.twoblock`), so the error of the full resolvent in the norm of X is at most ``tol``.  No fallback to another method: the iteration cap (never
reached in the tests and benchmarks) raises ``ConvergenceError``; ``info["fallbacks"]`` is 0.

Active-set step (``active_set=True``; :mod:`monotone.solvers.banded.activeset`).  For a tridiagonal H
with one-kink piecewise-linear laws (Coulomb with or without viscous part, Zero) at every entry but
at most one special entry k (a Stribeck or LinearDrop bit): the stick/slip pattern guessed from
y0 and b, one twisted elimination towards k for that pattern with entry k solved inside it by its
own scalar resolvent (the Schur complement P at k exceeds λ w_k γ_k, so that resolvent exists),
the pattern updated by the semismooth Newton rule and exact chain windows where a stuck cluster
breaks loose; a point is returned only if the inclusion residual with an exact selection f ∈ F(y)
passes the stopping test, and its error bound is the certificate below.  Otherwise (at most
``ACTIVE_SET_MAX`` eliminations) the method below continues from its best point.  With the last
step's pattern the guess is right at ~30 % of the steps of a stick-slip run (one elimination) and
needs one or two more elsewhere.

API for a time stepper (build once per step size, call once per step)::

    inc = BandedInclusion(H_bands, laws, weights, lam, scale=None, active_set=False)   # H: [diag, off1, ...]
    res = inc.solve(b, y0=previous_y)       # ResolventResult: value y, iterations, tol, info
    res.info["selection"]                    # f ∈ B(y): λ W f = b − H y (friction torques)
"""
from __future__ import annotations

import math
from typing import Sequence

import numpy as np
from scipy.linalg import cho_solve_banded, cholesky_banded

from . import certificate as _certificate, local as _local
from .local import CHAIN_STORE, CHAIN_TUBE, SPECIAL_SWEEPS, as_slice, gamma_positive, group_gamma, law_hooks  # noqa: F401
from .matrices import bands_of, green_halfwidth, matvec, spd_factor_check, spd_solve
from monotone.errors import ConvergenceError, NonFiniteError
from monotone.numbers import boolean, integer, real_array, real_number
from .tables import entry_resolvent_tables, entry_tables, law_table, node_tables, quantise_slopes, resolvent_tables
from monotone.operators.resolvent import ResolventResult, check_lambda
from monotone.laws.scalar import ScalarLaw, batch_laws
from monotone.operators.spaces import dot

__all__ = ["law_hooks", "BandedInclusion", "as_slice"]

_EPS = np.finfo(float).eps


def _kernels():
    """The compiled passes (:mod:`monotone.solvers.banded.kernels`), imported on first use (numba)."""
    from . import kernels
    return kernels


def _wide_passes(Ht):
    """The compiled passes on a band of half-bandwidth >= 2 (:class:`monotone.solvers.banded.wide.WidePasses`)."""
    from .wide import WidePasses
    return WidePasses(Ht)


_TRACE = False
LOCAL_WINDOW_CAP = 2048
"""Largest automatic half-width of the local passes.  Beyond the Green's function's decay length
the passes are still correct (accepted only as records), but each round leaves a residual of the
size of the coupling across the window, so a short window costs more rounds; with Newton in the
passes, wide windows also stop fitting the quarter of the entries that made them worthwhile.
Measured on the benchmark string at 1e5 cells (decay length to 1e-18: ~4000 entries) over 2000
steps: with Newton passes, cap 256 took 5-9 rounds where they occur, 512 about 3 and 30 % less CPU
in all.  With the exact chain passes (and, after the first global iteration, windows allowed to
cover any part), two steppers stepped alternately in one process, paired CPU ratios against
1024: 512 1.05, 2048 0.88, 4096 0.93; without the wider coverage 3072 and 4096 had single steps
of 2-3 s (Newton alone on a stick-slip zone).  Checked again with the compiled T(u) (800 steps,
paired against 2048): 1024 1.08, 4096 1.04."""
SPECIAL_MAX = 64
"""Most entries whose laws have no piecewise-linear table (module docstring, "Special entries")
beside tabled ones for which the compiled passes and the chain method are still used."""
_IDENTITY_TABLE = (np.zeros(1), np.zeros(1), np.zeros(1), np.zeros(2))   # the table of Zero: J = identity
POOL_SIZE = 64
ACTIVE_SET_MAX = 8
"""Most eliminations of the active-set step before the semismooth Newton method takes its best point."""
"""Most work vectors an inclusion keeps between solves (:meth:`BandedInclusion._new`)."""


# ------------------------------------------------------------------------------------------------
# the banded inclusion H y + λ W B(y) ∋ b
# ------------------------------------------------------------------------------------------------
class BandedInclusion:
    """Solver of H y + λ W B(y) ∋ b (module docstring, (R)): H symmetric positive definite
    banded, (B y)_i = F_i(s_i y_i) with scalar laws ``laws`` (one per entry, or one for all),
    ``weights`` W > 0, ``scale`` s > 0 (default 1).  Built once per (H, laws, λ); :meth:`solve`
    per right-hand side.  ``beta`` in (0, 1): the fraction of the Gershgorin bound used for the
    metric Γ; ``tol``: stop when the error bound is below tol · max(1, ‖b‖_{W⁻¹}) (or at
    rounding level); ``max_iter``: cap (``ConvergenceError``); ``rows=True``: the stopping test
    in the maximum norm of the rows instead, max_j |(b − H y − λ W f)_j|/H_jj <= tol·(1 + max_j
    |b_j|/H_jj) (a time stepper's velocity tolerance; f the selection of B(y)); ``units_free=True``:
    the 1 of both tests (a velocity, a ‖b‖ in the caller's units) replaced by the problem's own
    scale y_ref = max(max_j |b_j|/H_jj, max_j |y_start,j|) (rows: <= tol·y_ref; the rounding-level
    exit against max(‖b‖_{W⁻¹}, y_ref max_j H_jj/√w_j)), so that the same problem in other units
    (y → a y, b → c b, H → (c/a) H) takes the same iterations; ``window``: the
    half-width of the local passes (``"auto"``: :func:`monotone.solvers.banded.green_halfwidth` of a tridiagonal H, None:
    no local passes; see :meth:`solve`)."""

    def __init__(self, H, laws: ScalarLaw | Sequence[ScalarLaw], weights, lam: float, scale=None, *,
                 beta: float = 0.9, tol: float = 1e-12, max_iter: int = 200, rows: bool = False,
                 window: int | str | None = "auto", units_free: bool = False, active_set: bool = False):
        lam = check_lambda(lam)
        w = real_array("weights", weights).ravel()
        n = w.size
        if n < 1 or not np.all(np.isfinite(w)) or np.any(w <= 0):
            raise ValueError("weights must be a nonempty vector of finite numbers > 0")
        s = np.ones(n) if scale is None else np.broadcast_to(real_array("scale", scale), (n,)).copy()
        if not np.all(np.isfinite(s)) or np.any(s <= 0):
            raise ValueError("scale must be finite and > 0 in every entry")
        if isinstance(laws, ScalarLaw):
            laws = [laws] * n
        laws = list(laws)
        if len(laws) != n or not all(isinstance(l, ScalarLaw) for l in laws):
            raise ValueError(f"laws must be one ScalarLaw or a list of {n} ScalarLaws")
        beta = real_number("beta", beta, kind="a number in (0, 1)")
        if not (0.0 < beta < 1.0):
            raise ValueError(f"beta must be in (0, 1), got {beta}")
        tol = real_number("tol", tol, kind="a number > 0", cond="> 0")
        max_iter = integer("max_iter", max_iter, cond=">= 1")
        rows = boolean("rows", rows)
        self._units_free = boolean("units_free", units_free)
        if not (tol > 0) or int(max_iter) < 1:
            raise ValueError(f"tol must be > 0 and max_iter >= 1, got tol={tol}, max_iter={max_iter}")
        self.n, self.lam, self.w, self.s = n, lam, w, s
        self.tol, self.max_iter = float(tol), int(max_iter)
        bands = bands_of(H, n)
        self._rows = 1.0 / bands[0] if rows else None
        self._hdinv = 1.0 / bands[0]
        self._hw_max = float(np.max(bands[0] / np.sqrt(w)))      # (units_free) y_ref ↦ the scale of ‖b‖_{W⁻¹}
        self._bands_y, self._laws, self._kw = bands, laws, dict(beta=beta, tol=tol)
        auto = window == "auto"           # (a short chain: no local passes, the cold start's chain pass still)
        if window == "auto":
            window = min(green_halfwidth(bands[0], bands[1]), LOCAL_WINDOW_CAP) if len(bands) == 2 else None
        if window is not None and (int(window) != window or window < 1):
            raise ValueError(f"window must be 'auto', None or an integer >= 1, got {window!r}")
        self.window = None if window is None or n < 8 * int(window) + 8 else int(window)
        # law variables u = s y: H_u = S⁻¹ H S⁻¹, c = λ w / s, b_u = b / s
        self.Hu = [bands[0] / (s * s)] + [bands[k] / (s[:-k] * s[k:]) for k in range(1, len(bands))]
        self.c = lam * w / s
        # the groups: a law object's entries, a family of one class as ONE law with array
        # parameters (monotone.laws.batch_laws: a callable ξ ↦ Coulomb(level(ξ)) costs one law)
        self._batches = batches = batch_laws(laws)
        by_id = {key: idx for key, (_, idx) in enumerate(batches)}
        gam = np.zeros(n)
        hooks = {}
        for key, (law, idx) in enumerate(batches):
            hooks[key] = law_hooks(law)
            gam[idx] = hooks[key][2]
        self.Ht0 = self.Hu[0] - self.c * gam            # diagonal of H̃ = H_u − diag(c γ)
        Ht = [self.Ht0] + self.Hu[1:]
        if not spd_factor_check(Ht):
            raise ValueError("H − λ W diag(γ s) is not positive definite: the step size λ is too large for the "
                             "non-monotone laws (γ > 0), or H is not positive definite; reduce lam")
        # the certificate's metric (module docstring, "Certificate"): the Gershgorin margins of H̃ in
        # the variables y (H̃ ⪰ diag(margin) when every margin is > 0), else the exact H̃⁻¹-norm
        Hy = [bands[0] - lam * w * gam * s] + list(bands[1:])
        margin = Hy[0].copy()
        for k in range(1, len(bands)):
            margin[:-k] -= np.abs(Hy[k])
            margin[k:] -= np.abs(Hy[k])
        self._cert_dinv = (1.0 / margin) if np.all(margin > 0) and np.all(np.isfinite(1.0 / margin)) else None
        rows = np.abs(self.Hu[0]).copy()
        for k in range(1, len(bands)):
            rows[:-k] += np.abs(self.Hu[k])
            rows[k:] += np.abs(self.Hu[k])
        mu_ideal = beta * self.c / rows                  # μ_i = Γ_i c_i with Γ_i = β / row sum
        self.groups = []                                 # (idx or slice, resolvent, slope, μ, γ)
        group_keys = []                                  # the batch (law) of each group
        self._group_pos = []                             # the positions of its entries in the batch
        self._group_laws = []                            # its law (array parameters: its entries')
        self.exact = True
        self.Gam = np.empty(n)
        for key, idx in by_id.items():
            law = batches[key][0]
            res, slope, g, exact = hooks[key]
            self.exact &= exact
            k = np.floor(np.log2(mu_ideal[idx]))
            for kk in np.unique(k):
                m = k == kk
                sub = idx[m]
                mu = float(np.min(mu_ideal[sub]))
                self.Gam[sub] = mu / self.c[sub]
                sel = slice(int(sub[0]), int(sub[-1]) + 1) if sub[-1] - sub[0] + 1 == sub.size else sub
                glaw = law if law.size is None or m.all() else law.take(np.flatnonzero(m))
                r_, s_ = (res, slope) if glaw is law else law_hooks(glaw)[:2]
                # (γ an array: a family of one class with its entries' own defects, entrywise shift)
                self.groups.append((sel, r_, s_, mu, g if not isinstance(g, np.ndarray) else group_gamma(g[m])))
                group_keys.append(key)
                self._group_pos.append(np.flatnonzero(m))
                self._group_laws.append(glaw)
        self.Ginv = 1.0 / self.Gam
        self._Ht = Ht
        self._winv = 1.0 / w
        self._free = None
        self._fact = None
        self._pool, self._taken = [], []             # work vectors, recycled across solves (:meth:`_new`)
        self._unit_scale = bool(np.all(s == 1.0))
        self._sinv = 1.0 / s
        self._idx = None                             # the rows of a local pass (:meth:`_window_pass`)
        self._ginv_c = self.Ginv / self.c
        # a tridiagonal H̃: the vector passes are compiled (monotone.solvers.banded.kernels), one pass each
        # (wider bands: the same passes on the whole band, monotone.solvers.banded.wide, where no local
        # pass restricts the matrix)
        self._k = _kernels() if len(Ht) == 2 else (_wide_passes(Ht) if len(Ht) > 2 and self.window is None else None)
        # piecewise-linear laws (their pieces() as tables, monotone.solvers.banded.tables): the exact finite
        # method of the local passes (monotone.solvers.banded.chain, on an M-matrix H) and T(u) in one compiled pass
        self._special, self._spec_idx, self._special_keys = [], np.zeros(0, np.int64), set()
        tables = self._tables(laws, by_id) if self._k is not None else None
        self._chain = self._pwl = None
        if tables is not None:
            if (self.window is not None or (auto and len(bands) == 2)) and not np.any(self._bands_y[1] > 0):
                self._chain = node_tables(batches, [tables[k] for k in range(len(batches))], n)
                from . import chain           # compiled (or loaded from numba's cache) here, not in a step
                self._chain_mod = chain
                self._chain_c = lam * w              # the laws' weights of the chain method
                self._mu_median = float(np.median(self.Gam * self.c))   # the laws' step against H's rows
                self._chain_fact = None
            self._setup_special(group_keys)
            runs = self._resolvent_runs(group_keys)
            self._pwl = resolvent_tables(runs, tables, n) if runs is not None else None
            if self._pwl is None and not any(gamma_positive(gm) and key not in self._special_keys
                                             for (_, _, _, _, gm), key in zip(self.groups, group_keys)):
                mu = np.empty(n)                 # too many runs: one table per entry at its own μ
                for sel, _, _, m_, _ in self.groups:
                    mu[sel] = m_
                self._pwl = entry_resolvent_tables(batches, [tables[k] for k in range(len(batches))], mu, n)
        self._far = self._far_factor()
        # the certificate's constants: A's diagonal Γ⁻¹ − diag H̃, s²/w and s/H_jj (rows test)
        self._A0, self._cw = self.Ginv - self.Ht0, self.s * self.s * self._winv
        self._sr = self.s * self._rows if self._rows is not None else np.empty(0)
        self._as = None
        if boolean("active_set", active_set):
            from . import activeset           # compiled (or loaded from numba's cache) here, not in a step
            self._as = activeset.setup(self, batches, tables)

    def _chain_factor(self):
        """The LDLᵀ of H (in y) for the chain method's comparison box over the whole chain, kept."""
        if self._chain_fact is None:
            piv, mul = np.empty(self.n), np.empty(self.n)
            _kernels().ldl_factor(self._bands_y[0], self._bands_y[1], piv, mul)
            self._chain_fact = (piv, mul)
        return self._chain_fact

    def _tables(self, laws, by_id) -> dict | None:
        """The piecewise-linear tables of the law groups (:func:`monotone.solvers.banded.tables.law_table`), with the
        *special entries* (module docstring, "Special entries"): at most :data:`SPECIAL_MAX` entries
        whose laws have no table (a Stribeck bit, a smooth or non-monotone law) get the table of
        Zero (J = identity) as a placeholder, their resolvents and slopes being computed after the
        compiled passes; None when no law or too many entries have a table."""
        tables, special = {}, []
        for key, idx in by_id.items():
            law = self._batches[key][0]
            t = law_table(law) if law.size is None else entry_tables(law)
            if t is None:
                special.append(key)
                t = _IDENTITY_TABLE
            tables[key] = t
        count = sum(len(by_id[k]) for k in special)
        if len(special) == len(by_id) or count > SPECIAL_MAX:
            return None
        self._special_keys = set(special)
        return tables

    def _setup_special(self, group_keys) -> None:
        """The special groups (sel, resolvent, slope, μ, γ) and Γ⁻¹ with zeros at their entries
        (the compiled passes then sum ‖R‖² over the tabled entries only)."""
        keys = self._special_keys
        special = [(grp, key) for grp, key in zip(self.groups, group_keys) if key in keys]
        idx = [np.arange(g[0].start, g[0].stop) if isinstance(g[0], slice) else np.asarray(g[0])
               for g, _ in special]
        # a group of one entry (a bit) is evaluated by the law's float resolvent (no array overhead)
        self._special = []
        for (sel, res, slope, mu, gm), ids in zip((g for g, _ in special), idx):
            one = int(ids[0]) if ids.size == 1 else None
            sres = self._scalar_res(one) if one is not None else None
            self._special.append((sel, res, slope, mu, gm, one, sres))
        self._spec_idx = np.sort(np.concatenate(idx)).astype(np.int64) if idx else np.zeros(0, np.int64)
        self._ginv_pwl = self.Ginv.copy()
        self._ginv_pwl[self._spec_idx] = 0.0

    def _scalar_res(self, j: int):
        """The float resolvent (x, μ) ↦ J_{μF_j}(x) of entry j's law (kept per law object)."""
        cache = self.__dict__.setdefault("_sres", {})
        law = self._laws[j]
        if law.size is not None:                     # a law with array parameters: entry j's own law
            key = next(k for k, (_, idx) in enumerate(self._batches) if j in idx)
            law = law.entry(int(np.searchsorted(self._batches[key][1], j)))
            r = cache.get(("entry", j))
            if r is None:
                r = cache[("entry", j)] = law.scalar_resolver()
            return r
        r = cache.get(id(law))
        if r is None:
            r = cache[id(law)] = law.scalar_resolver()
        return r

    def _fix_special(self, z, u, p, R) -> float:
        """p, R at the special entries (their laws' own resolvents at z, the γ-shift folded in);
        returns their Σ Γ⁻¹R²."""
        acc = 0.0
        ginv = self.Ginv
        for sel, res, slope, mu, gm, one, sres in self._special:
            f = 1.0 + mu * gm
            if one is not None:
                ps = sres(z.item(one) / f, mu / f)
                p[one] = ps
                r = u.item(one) - ps
                R[one] = r
                acc += ginv.item(one) * r * r
                continue
            ps = res(z[sel] / f, mu / f)
            p[sel] = ps
            r = u[sel] - ps
            R[sel] = r
            acc += float(dot(r * r, ginv[sel]))
        return acc

    # -- the forward-backward map T(u) and its slopes ----------------------------------------------
    def _T(self, u, bu):
        """(z, p): z = u − Γ∇q(u) and p = T(u) = the laws' resolvents at z."""
        if self._k is not None:
            z = self._new()
            self._k.fb_point(self._Ht[0], self._Ht[1], u, bu, self.Gam, z)
        else:
            g = matvec(self._Ht, u)
            g -= bu
            z = u - self.Gam * g
        return z, self._prox(z)

    def _prox(self, z):
        p = self._new()
        for sel, res, slope, mu, gm in self.groups:
            if gamma_positive(gm):
                f = 1.0 + mu * gm
                p[sel] = res(z[sel] / f, mu / f)
            else:
                p[sel] = res(z[sel], mu)
        return p

    def _eval(self, u, bu):
        """(z, p, R, ‖R‖) at u."""
        if self._pwl is not None:
            z, p, R = self._new(), self._new(), self._new()
            cut, off, tu, zlo, zhi, a, _, aoff, kn = self._pwl
            acc = self._k.pwl_eval(self._Ht[0], self._Ht[1], u, bu, self.Gam, self._ginv_pwl, cut, off, aoff, kn, tu,
                                   zlo, zhi,
                                   a, z, p, R)
            if self._special:
                acc += self._fix_special(z, u, p, R)
            return z, p, R, math.sqrt(acc)
        z, p = self._T(u, bu)
        if self._k is not None:
            R = self._new()
            return z, p, R, math.sqrt(self._k.residual(u, p, self.Ginv, R))
        R = u - p
        return z, p, R, self._norm(R)

    def _trial(self, u, d, t, bu):
        """(u + t d, z, p, R, ‖R‖)."""
        if self._pwl is not None:
            ut, z, p, R = self._new(), self._new(), self._new(), self._new()
            cut, off, tu, zlo, zhi, a, _, aoff, kn = self._pwl
            acc = self._k.pwl_line(self._Ht[0], self._Ht[1], u, d, t, bu, self.Gam, self._ginv_pwl, cut, off, aoff, kn,
                                   tu, zlo, zhi, a, ut, z, p, R)
            if self._special:
                acc += self._fix_special(z, ut, p, R)
            return ut, z, p, R, math.sqrt(acc)
        if self._k is not None:
            ut, z = self._new(), self._new()
            self._k.fb_line(self._Ht[0], self._Ht[1], u, d, t, bu, self.Gam, ut, z)
            p = self._prox(z)
            R = self._new()
            return ut, z, p, R, math.sqrt(self._k.residual(ut, p, self.Ginv, R))
        ut = u + t * d
        return (ut, *self._eval(ut, bu))

    def _grad(self, R):
        """(e = A R = ∇E(u), the certificate ‖s e‖_{W⁻¹}, the rows criterion max |s e|/H_jj)."""
        if self._k is not None:
            e = self._new()
            c2, crit = self._k.certificate(self._A0, self._Ht[1], R, self._cw, self._sr, e)
            cert = math.sqrt(c2)
            return e, cert, (cert if self._rows is None else crit)
        e = self.Ginv * R - matvec(self._Ht, R)
        cert = self._cert_norm(e)
        return e, cert, (cert if self._rows is None else float(np.max(np.abs(self.s * e) * self._rows)))

    def _apply_A(self, d, R):
        """(A d, Rᵀ A d)."""
        if self._k is not None:
            Ad = self._new()
            return Ad, self._k.apply_A(self._A0, self._Ht[1], d, R, Ad)
        Ad = self.Ginv * d - matvec(self._Ht, d)
        return Ad, dot(R, Ad)

    def _slopes(self, z, p):
        P = self._new()
        if self._pwl is not None:
            cut, off, _, zlo, zhi, _, aq, aoff, kn = self._pwl
            self._k.pwl_slopes(z, cut, off, aoff, kn, zlo, zhi, aq, P)
            for sel, res, slope, mu, gm, one, sres in self._special:
                if one is not None:
                    # one entry: a one-sided difference of the float resolvent from p = T(u) (an element
                    # of the one-sided derivative, to ~1e-7: enough for the Newton matrix, whose
                    # steps the line search certifies), γ-shifted: J'_{μ/f}(z/f)/f
                    f = 1.0 + mu * gm
                    x = z.item(one) / f
                    dx = 1e-7 * (1.0 + abs(x))
                    P[one] = min(max((sres(x + dx, mu / f) - p.item(one)) / dx / f, 0.0), 1.0)
                    continue
                if gamma_positive(gm):
                    f = 1.0 + mu * gm
                    P[sel] = quantise_slopes(slope(z[sel] / f, mu / f, p[sel]) / f)
                else:
                    P[sel] = quantise_slopes(slope(z[sel], mu, p[sel]))
            return P
        for sel, res, slope, mu, gm in self.groups:
            if gamma_positive(gm):
                f = 1.0 + mu * gm
                P[sel] = slope(z[sel] / f, mu / f, p[sel]) / f
            else:
                P[sel] = slope(z[sel], mu, p[sel])
        return quantise_slopes(P)

    def _norm(self, R) -> float:
        return math.sqrt(dot(R * R, self.Ginv))

    def _new(self) -> np.ndarray:
        """A work vector of length n for this solve.  The work vectors of a solve go back to a pool
        when it returns and are reused by the next one: a step then allocates (and the system maps
        fresh pages for) almost nothing; measured at 1e5 entries, ~270 page faults per step of the
        drill string with distributed Coulomb friction without the pool.  Nothing a solve returns is
        a work vector."""
        a = self._pool.pop() if self._pool else np.empty(self.n)
        self._taken.append(a)
        return a

    def _far_factor(self) -> float:
        """c with crit >= c·‖R‖ for every u (‖R‖ in the metric Γ⁻¹, crit the stopping test's
        quantity), so that c·‖R‖ > tolerance proves that u has not converged: A = Γ⁻¹ − H̃ has
        λ_min(A) >= L = min_i (Γ⁻¹_i − H̃_ii − Σ_{j≠i} |H̃_ij|) > 0 (Gershgorin; Γ was chosen so),
        ‖e‖₂ = ‖A R‖₂ >= L ‖R‖₂ >= L ‖R‖/√max Γ⁻¹, and the rows test max_j |s_j e_j|/H_jj >=
        min_j (s_j/H_jj) ‖e‖₂/√n (the norm test ‖s e‖_{W⁻¹} >= min_j (s_j/√w_j) ‖e‖₂).  0 when L <= 0."""
        off = np.zeros(self.n)
        for k in range(1, len(self._Ht)):
            a = np.abs(self._Ht[k])
            off[:-k] += a
            off[k:] += a
        L = float(np.min(self.Ginv - self.Ht0 - off))
        if not L > 0:
            return 0.0
        base = L / math.sqrt(float(np.max(self.Ginv)))
        if self._rows is not None:
            return base * float(np.min(self.s * self._rows)) / math.sqrt(self.n)
        return base * float(np.min(self.s / np.sqrt(self.w)))

    def _keep(self, a: np.ndarray) -> np.ndarray:
        """Take the work vector ``a`` out of this solve's pool (it is returned)."""
        for i, x in enumerate(self._taken):
            if x is a:
                del self._taken[i]
                break
        return a

    # -- the active-set step (module docstring, "Active-set step"; monotone.solvers.banded.activeset) --
    def _active_solve(self, b, bu, y0, thr: float, cap: int):
        """:func:`monotone.solvers.banded.activeset.solve` on this inclusion."""
        from . import activeset
        return activeset.solve(self, b, bu, y0, thr, cap)

    def solve(self, b, y0=None, max_iter: int | None = None) -> ResolventResult:
        """The solution y of H y + λ W B(y) ∋ b, started from the law-free solution H̃⁻¹b or, if
        ``y0`` is given, from the one of y0 and H̃⁻¹b with the smaller residual ‖R‖.  ``ResolventResult``: value y, ``exact`` (closed-form laws
        and a rounding-level bound), ``tol`` (the bound on the error in the H-norm, which is
        the X-norm error of the eliminated resolvent), iterations, method and ``info``:
        residual, records / armijo steps / backtracks of the line search, fallbacks (0),
        selection f ∈ B(y) (λ W f = b − H y).  ``max_iter`` overrides the cap of the constructor.
        Not safe to call from two threads at once (the kept factorisation, the work vectors)."""
        self._taken = []
        try:
            return self._solve(b, y0, max_iter)
        finally:
            self._pool.extend(self._taken[:POOL_SIZE - len(self._pool)])
            self._taken = []

    def _solve(self, b, y0=None, max_iter: int | None = None) -> ResolventResult:
        """:meth:`solve`, its work vectors taken from :meth:`_new`."""
        cap = self.max_iter if max_iter is None else integer("max_iter", max_iter, cond=">= 1")
        b = np.ascontiguousarray(real_array("b", b)).ravel()
        if not b.flags.writeable:             # the compiled passes take writeable vectors only
            b = b.copy()
        if b.shape == (self.n,) and self._k is not None:
            bu = self._new()
            finite, b2, bmax = self._k.rhs_stats(b, self._sinv, self._winv, self._hdinv, bu)
        else:
            finite = b.shape == (self.n,) and bool(np.all(np.isfinite(b)))
        if not finite:
            raise ValueError(f"b must be a finite vector of length {self.n}")
        if self._k is None:
            with np.errstate(over="ignore"):
                bu, b2, bmax = b / self.s, dot(b * b, self._winv), float(np.max(np.abs(b) * self._hdinv))
        if not math.isfinite(b2):
            # the certificate squares b's scale: past ~1e154 it (and the iteration's residuals)
            # overflow, and a solution with an infinite error bound is no answer
            raise ValueError(f"b is too large: ‖b‖²_(W⁻¹) overflows the double range (max |b_j| = "
                             f"{float(np.max(np.abs(b))):.3g}); rescale the problem")
        as_its = 0
        if self._as is not None:
            if y0 is not None:
                y0 = real_array("y0", y0).ravel()
                if y0.shape != (self.n,):
                    raise ValueError(f"y0 must be a finite vector of length {self.n}")
            if self._units_free:              # the problem's own scale (constructor docstring)
                yref = max(bmax, float(np.max(np.abs(y0))) if y0 is not None else 0.0)
                thr_a = self.tol * (yref if self._rows is not None else max(math.sqrt(b2), yref * self._hw_max))
            else:
                thr_a = self.tol * (1.0 + bmax) if self._rows is not None else self.tol * max(1.0, math.sqrt(b2))
            ua, fa, ea, as_its, ok, bound = self._active_solve(b, bu, y0, thr_a, ACTIVE_SET_MAX)
            if ok:
                y = self._keep(ua) if self._unit_scale else ua / self.s
                if bound is None:             # the rounding-proof bound (issue 28), evaluated here
                    bound = _certificate.error_bound(self, b, y, fa, ua)
                    if not math.isfinite(bound):
                        bound = self._error_bound(ea)
                bscale = max(1.0, math.sqrt(b2))
                return ResolventResult(y, exact=self.exact and bound <= 1e-12 * bscale, tol=bound,
                                       method="banded active-set elimination", iterations=as_its,
                                       info={"residual": bound, "records": 0, "armijo": 0, "backtracks": 0,
                                             "extrapolations": 0, "forward_backward_steps": 0, "factor_reuses": 0,
                                             "fallbacks": 0, "selection": self._keep(fa),
                                             "window_rounds": self._as_local[0], "window_iterations": self._as_local[1],
                                             "active_set_iterations": as_its})
            y0 = ua / self.s                       # the Newton method from the best point of the step
        if y0 is None:
            u = self._free_solve(bu)
        else:
            y0 = real_array("y0", y0).ravel()
            if y0.shape != (self.n,):
                raise ValueError(f"y0 must be a finite vector of length {self.n}")
            u = y0 if (self._unit_scale and y0.flags.writeable) else np.multiply(self.s, y0, out=self._new())
        if self._units_free:                  # the problem's own scale instead of the 1 (constructor docstring)
            with np.errstate(invalid="ignore"):
                yref = max(bmax, float(np.max(np.abs(u * self._sinv))))
            bscale = max(math.sqrt(b2), yref * self._hw_max)
            thr_rows = self.tol * yref
        else:
            bscale = max(1.0, math.sqrt(b2))
            thr_rows = self.tol * (1.0 + bmax)
        wrounds, witers, wfail = (self._as_local[0], self._as_local[1], 0) if as_its else (0, 0, 0)
        thr = self.tol * bscale if self._rows is None else thr_rows     # self._rows is 1/H_jj
        # a cold start with the exact chain method: its pass over the whole chain comes first (the
        # law-free start's residual is global, which Newton takes many iterations to localise); its
        # result is the start of the iteration (not an iterate: no record test)
        chain_first = y0 is None and self._chain is not None and self._mu_median >= _local.CHAIN_FIRST_MU
        if chain_first:
            loc = self._window_pass(u, b, None, thr_rows, cap, wide=True, first=True)
            if loc is not None:
                u = loc[0]
                wrounds += 1
                witers += loc[1]
        z, p, R, nR = self._eval(u, bu)
        if y0 is not None and not math.isfinite(nR) and not np.all(np.isfinite(y0)):   # checked only here:
            raise ValueError(f"y0 must be a finite vector of length {self.n}")          # a NaN reaches ‖R‖
        if y0 is not None and nR > 0:
            # the law-free solution as the other candidate start: the better residual wins (a warm
            # start keeps stale sticking clusters, which Newton can only shrink by ~one node per side
            # and iteration; the law-free start frees them all at once)
            u2 = self._free_solve(bu)
            z2, p2, R2, n2 = self._eval(u2, bu)
            if n2 < nR:
                u, z, p, R, nR = u2, z2, p2, R2, n2
        best = nR
        it = records = armijo = backtracks = reuses = stall = fb = extrapolations = 0
        # the start provably far from the tolerance (crit >= far·‖R‖, :meth:`_far_factor`): its
        # certificate and local passes are skipped, the first Newton iteration comes at once
        skip = self._far * nR > 2.0 * thr and not chain_first
        while True:
            skipped, skip = skip, False
            if skipped:
                crit = math.inf                               # (not converged: proved by the bound)
            else:
                e, cert, crit = self._grad(R)                 # ∇E(u) = A R, A = Γ⁻¹ − H̃
            if crit <= thr or nR == 0.0:
                break
            if skipped:
                pass                                          # straight to the Newton iteration
            elif cert <= 1e-6 * bscale and (self._at_rounding(e, u, bu) or (stall >= 3 and crit <= 1e3 * thr)):
                break
            elif not math.isfinite(cert):
                j = int(np.flatnonzero(~np.isfinite(e))[0])
                raise NonFiniteError(f"banded semismooth Newton: non-finite residual at entry {j} (a law returned "
                                     f"NaN/inf)", step=0, t=math.nan, component=j, source="resolvent")
            if (self.window is not None or chain_first) and wfail < 2 and not skipped:
                # local passes (module docstring): accepted only as a record of ‖R‖
                loc = self._window_pass(u, b, e, thr_rows, cap, wide=it > 0 or chain_first,
                                        fix=chain_first and wrounds > 0)
                if loc is not None:
                    u2, k2, nw = loc
                    wrounds += 1
                    witers += k2
                    z2, p2, R2, n2 = self._eval(u2, bu)
                    if n2 <= 0.5 * best:
                        u, z, p, R, nR = u2, z2, p2, R2, n2
                        best, stall, wfail = nR, 0, 0
                        records += 1
                        continue
                    wfail += 1
            if it >= cap:
                exc = ConvergenceError(f"banded semismooth Newton: error bound {crit:.3g} above tolerance "
                                       f"{thr:.3g} after max_iter={cap} iterations")
                exc.residual = crit
                raise exc
            it += 1
            P = self._slopes(z, p)
            d, reused = self._direction(P, R)
            reuses += reused
            Ad, slope0 = self._apply_A(d, R)
            t, retried = 1.0, False
            while True:
                if t == 0.0:                                  # the forward-backward step: E decreases by >= ½RᵀAR
                    ut = p
                    zt, pt, Rt, nt = self._eval(p, bu)
                    fb += 1
                    break
                ut, zt, pt, Rt, nt = self._trial(u, d, t, bu)
                if nt <= 0.5 * best:
                    records += 1
                    break
                dphi = dot(Rt, Ad) if slope0 < 0 else 0.0
                if slope0 < 0 and dphi <= 1e-4 * slope0:
                    armijo += 1
                    # still descending: E is convex along d, so every t' > t with φ'(t') <= 0 has
                    # E(u + t'd) <= E(u + td) -- extrapolate while that holds (at most 6 doublings)
                    for _ in range(6 if dphi < 0.5 * slope0 else 0):
                        t2 = 2.0 * t
                        u2, z2, p2, R2, n2 = self._trial(u, d, t2, bu)
                        d2 = dot(R2, Ad)
                        extrapolations += 1
                        if d2 > 0:
                            break
                        t, ut, zt, pt, Rt, nt = t2, u2, z2, p2, R2, n2
                        if d2 >= 0.5 * slope0:
                            break
                    break
                if t == 1.0 and not retried:
                    # the active set seen at the trial point: the Newton direction with its slopes
                    Pt = self._slopes(zt, pt)
                    retried = True
                    if not np.array_equal((Pt <= 1e-14), (P <= 1e-14)):
                        d, reused = self._direction(Pt, R)
                        reuses += reused
                        Ad, slope0 = self._apply_A(d, R)
                        backtracks += 1
                        continue
                t = 0.5 * t if t > 1e-3 else 0.0
                backtracks += 1
            u, z, p, R, nR = ut, zt, pt, Rt, nt
            stall = stall + 1 if nR > 0.9 * best else 0
            best = min(best, nR)
            if _TRACE:
                print(f"it {it} t {t:.3g} nR {nR:.3e} crit {crit:.3e} pinned {np.sum(self._slopes(z, p) <= 1e-14)}")
        y = self._keep(p) if self._unit_scale else p / self.s
        # the element of B(y) selected: f_u = Γ⁻¹(z − p) ∈ c F̃(p), F̃ = F + γI
        f = np.subtract(z, p)
        f *= self._ginv_c
        for sel, _, _, mu, gm in self.groups:
            if gamma_positive(gm):
                f[sel] -= gm * p[sel]
        # the rounding-proof bound (issue 28; the iteration's own can fall below the rounding error); not for
        # the restricted problems of the local passes (local.restrict: no _batches), whose bound is not reported
        bound = _certificate.error_bound(self, b, y, f, p) if hasattr(self, "_batches") else math.inf
        if not math.isfinite(bound):
            bound = self._error_bound(e if not skipped else self._grad(R)[0])
        exact = self.exact and bound <= 1e-12 * bscale
        return ResolventResult(y, exact=exact, tol=bound, method="banded semismooth Newton (FBE line search)",
                               iterations=it + as_its, info={"residual": bound, "records": records, "armijo": armijo,
                                                    "backtracks": backtracks, "extrapolations": extrapolations, "forward_backward_steps": fb, "factor_reuses": reuses,
                                                    "fallbacks": 0, "selection": f, "window_rounds": wrounds,
                                                    "window_iterations": witers, "active_set_iterations": as_its})

    def _window_pass(self, u, b, e, thr_rows: float, cap: int, wide: bool = False, first: bool = False,
                     fix: bool = False):
        """One round of local passes (:func:`monotone.solvers.banded.local.window_pass`)."""
        return _local.window_pass(self, u, b, e, thr_rows, cap, wide, first, fix)

    def _resolvent_runs(self, group_keys):
        """The metric groups as contiguous runs (lo, hi, law key, μ) for
        :func:`monotone.solvers.banded.tables.resolvent_tables`: a group that is not one run is split into its runs;
        None with a γ-shift or more than n/8 runs (then the laws' vectorised resolvents are faster)."""
        runs = []
        keys = getattr(self, "_special_keys", set())
        for g, (sel, _, _, mu, gm) in enumerate(self.groups):
            if gamma_positive(gm) and group_keys[g] not in keys:
                return None
            idx = np.arange(sel.start, sel.stop) if isinstance(sel, slice) else np.asarray(sel)
            brk = np.flatnonzero(np.diff(idx) != 1) + 1
            pos = self._group_pos[g]
            for lo, hi in zip(np.concatenate([[0], brk]), np.concatenate([brk, [idx.size]])):
                runs.append((int(idx[lo]), int(idx[hi - 1]) + 1, group_keys[g], mu, int(pos[lo])))
            if len(runs) > max(8, self.n // 8):
                return None
        return runs

    def _restrict(self, lo: int, hi: int, max_iter: int) -> "BandedInclusion":
        """The inclusion on lo..hi−1 with the others held fixed (:func:`monotone.solvers.banded.local.restrict`)."""
        return _local.restrict(self, lo, hi, max_iter)

    def _free_solve(self, bu):
        """H̃⁻¹ b_u (factorised once)."""
        if self._free is None:
            if self._k is not None:
                piv, mul = np.empty(self.n), np.empty(self.n)
                self._k.ldl_factor(self._Ht[0], self._Ht[1], piv, mul)
                self._free = ("ldl", piv, mul)
            else:
                ab = np.zeros((len(self._Ht), self.n))
                for k, e in enumerate(self._Ht):
                    ab[len(self._Ht) - 1 - k, k:] = e
                self._free = ("pb", cholesky_banded(ab, lower=False), None)
        kind, a, e = self._free
        if kind == "ldl":
            x = self._new()
            self._k.ldl_solve(a, e, np.ascontiguousarray(bu), x)
            return x
        return cho_solve_banded((a, False), bu)

    def _error_bound(self, e) -> float:
        """The bound on ‖y − y*‖_{H̃} (module docstring, "Certificate"): ‖s e‖_{D⁻¹} with D the
        Gershgorin margins of H̃ where they are all > 0 (H̃ ⪰ D), else ‖s e‖_{H̃⁻¹} by one solve with
        the factorised H̃.  No division by a shift: with H̃ positive definite both are finite."""
        es = self.s * e
        if self._cert_dinv is not None:
            return math.sqrt(dot(es * es, self._cert_dinv))
        x = self._free_solve(e)                       # H̃_u⁻¹ e, and (s e)ᵀH̃⁻¹(s e) = eᵀH̃_u⁻¹e
        return math.sqrt(max(dot(e, x), 0.0))

    def _cert_norm(self, e) -> float:
        """‖s e‖_{W⁻¹}: e = (Γ⁻¹ − H̃)R is the residual of (R) at p = T(u), in law units."""
        es = self.s * e
        return math.sqrt(dot(es * es, self._winv))

    def _at_rounding(self, e, u, bu) -> bool:
        """Whether every entry of e = (Γ⁻¹ − H̃)R is at the rounding level of H̃u − b (16 ulps of
        |H̃||u| + |b|): no iteration can reduce it further."""
        a = np.abs(self._Ht[0]) * np.abs(u) + np.abs(bu)
        for k in range(1, len(self._Ht)):
            ek = np.abs(self._Ht[k])
            a[:-k] += ek * np.abs(u[k:])
            a[k:] += ek * np.abs(u[:-k])
        return bool(np.all(np.abs(e) <= 16 * _EPS * a))

    def _direction(self, P, R):
        """d with (I − P(I − ΓH̃)) d = −R: sticking rows (P = 0) d_i = −R_i, the others one SPD
        banded solve with ((1 − P)/(PΓ) + H̃) restricted to them.  Returns (d, reused factor)."""
        if self._k is not None:
            key = self._fact
            if key is None:                   # (the slopes it was factorised for, 1/pivots, multipliers)
                key = self._fact = (np.full(self.n, np.nan), np.empty(self.n), np.empty(self.n))
            reuse = self._k.equal(key[0], P)
            if not reuse:
                key[0][:] = P
            x = self._new()
            if not self._k.direction(P, R, self.Gam, self._Ht[0], self._Ht[1], x, key[1], key[2], not reuse):
                key[0][:] = np.nan                # the factors are incomplete: never reused
                raise ConvergenceError("banded Newton matrix not positive definite (a nonpositive pivot)")
            return x, int(reuse)
        pin = np.flatnonzero(P <= 1e-14)
        Pm = P
        if pin.size:
            Pm = P.copy()
            Pm[pin] = 1.0
        PG = Pm * self.Gam
        rhs = -R / PG
        dP = -R[pin]
        diag = (1.0 - Pm) / PG + self._Ht[0]
        diag[pin] = 1.0
        bands = [diag]
        for k in range(1, len(self._Ht)):
            e = self._Ht[k]
            lo = pin[pin >= k]              # row lo - k couples to lo through e[lo - k]
            rhs[lo - k] -= e[lo - k] * R[lo] * -1.0
            hi = pin[pin + k < self.n]      # row hi + k couples to hi through e[hi]
            rhs[hi + k] -= e[hi] * R[hi] * -1.0
            ee = e.copy()
            ee[lo - k] = 0.0
            ee[hi] = 0.0
            bands.append(ee)
        rhs[pin] = dP
        return spd_solve(bands, rhs), 0
