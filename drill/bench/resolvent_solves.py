"""Section "resolvent_solves" of ``drill bench`` (full run, or ``sections=("resolvent_solves",)``):
the cost of one clarabel resolvent solve of :mod:`monotone` (built once, re-solved with a new x)
against the closed-form / fast paths, in the same run.

Cases (n unknowns; sizes from the scale: full n = 10, 1000, 100000):

* ``nemytskii``: B = Nemytskii of a Coulomb law (level 0.5, viscous 0.2) with a position-dependent
  scale s_i on a diagonally weighted space, λ = 0.7; closed form = pointwise soft thresholding.
* ``two-block``: S = D + B on the staggered drill-string-like grid (τ cells | L nodes | L_b),
  D skew in the energy inner product (bidiagonal blocks, so the reduced matrix is tridiagonal),
  B = Zero × Nemytskii(Coulomb, scale 1/ρ) × Nemytskii([Coulomb], scale 1/J), λ = 0.5/N (a
  CFL-type step).  Reference = one LU solve of (I + λ D) (the cost of a friction-free implicit
  step); also clarabel + active-set polish and Douglas–Rachford + polish.
* ``general skew``: a sparse skew D on all coordinates (nothing to eliminate), λ = 1: clarabel on
  the Fenchel-gap form of the monotone VI, against Douglas–Rachford + polish and the LU solve
  (n ≤ 10000: the gap form at n = 1e5 takes ~10 s a solve).

Times are CPU seconds (``time.process_time()``), the median of ``repeats`` solves; solver
failures (ConvergenceError) are counted, not timed.  Max error of the raw clarabel value is
measured against the exact (polished) resolvent; the reported tol bounds it in the norm of X.
"""
from __future__ import annotations

import math

import numpy as np
import scipy.sparse as sp

import monotone as mt
from monotone.solvers import ConicResolvent, SplittingResolvent

from drill.bench import timing

__all__ = ["resolvent_solves", "render_resolvent_solves", "drill_like"]


def timed(f, repeats: int) -> tuple[float, object, int]:
    """(median CPU time of ``repeats`` calls, the last result, number of ConvergenceErrors):
    :func:`drill.bench.timing.timed` with every call repeated, in the caller's BLAS threads (the
    callers compare the last result with the last input)."""
    last: list = [None]

    def call():
        last[0] = f()
    _, tm = timing.timed(call, repeat_below=math.inf, repeats=repeats, single_thread=False, catch=(mt.ConvergenceError,))
    return tm.cpu, last[0], tm.failures


def drill_like(N: int, rng):
    """(X, D, B) of the staggered drill-string-like grid with N cells and random ρ, G (see the
    module docstring)."""
    xi = np.linspace(0.0, 1.0, N + 1)
    dxi = np.diff(xi)
    G = rng.uniform(0.5, 2.0, N)
    rho = rng.uniform(0.5, 2.0, N)
    Delta = np.empty(N)
    Delta[0] = dxi[0] / 2
    Delta[1:] = (dxi[:-1] + dxi[1:]) / 2
    J, Gam = 0.7, 1.3
    Vmap = sp.block_diag([sp.diags(1 / rho), sp.csr_matrix([[1 / J]])]).tocsr()
    A_tau = sp.diags(1 / dxi) @ sp.diags([-np.ones(N), np.ones(N)], [0, 1], shape=(N, N + 1)) @ Vmap
    A_L = sp.diags(1 / Delta) @ sp.diags([np.ones(N), -np.ones(N - 1)], [0, -1], shape=(N, N)) @ sp.diags(G)
    A_b = sp.csr_matrix(([-Gam * G[-1]], ([0], [N - 1])), shape=(1, N))
    A = sp.bmat([[None, A_tau], [sp.vstack([A_L, A_b]), None]]).tocsr()
    T, L, Lb = mt.Space(G * dxi), mt.Space(Delta / rho), mt.Space([1.0 / (J * Gam)])
    X = mt.ProductSpace(T, L, Lb)
    D = mt.Linear(X, -A)
    B = mt.Product(mt.Zero(T), mt.Nemytskii(L, mt.Coulomb(0.4, 0.1), scale=1 / rho),
                   mt.Nemytskii(Lb, [mt.Coulomb(0.5, 0.1)], scale=[1 / J]))
    return X, D, B


def bench_nemytskii(n: int, rng, repeats: int) -> list[dict]:
    """The Nemytskii Coulomb case: clarabel against the closed form."""
    X = mt.Space(rng.uniform(0.2, 5.0, n))
    # position dependence through the scale s_i (the closed form of core's Nemytskii is
    # vectorised per law object; one object per entry would loop in Python)
    B = mt.Nemytskii(X, mt.Coulomb(0.5, 0.2), scale=rng.uniform(0.5, 2.0, n))
    lam = 0.7
    solver, t_build, _ = timing.cpu_time(lambda: ConicResolvent(B, lam))
    xs = [2 * rng.standard_normal(n) for _ in range(repeats)]
    solver.solve(xs[0])  # first solve (workspace warm-up)
    it = iter(range(repeats))
    t_cl, res, _ = timed(lambda: solver.solve(xs[next(it)]), repeats)
    it = iter(range(repeats))
    t_cf, _, _ = timed(lambda: B.resolve(xs[next(it)], lam), repeats)
    err = float(np.abs(res.value - B.resolve(xs[-1], lam).value).max())
    return [dict(case="nemytskii Coulomb", n=n, path="clarabel (q update + solve)", seconds=t_cl, build_s=t_build,
                 iterations=res.iterations, max_err=err, reported_tol=res.tol),
            dict(case="nemytskii Coulomb", n=n, path="closed form (soft thresholding)", seconds=t_cf, build_s=0.0,
                 iterations=0, max_err=0.0, reported_tol=0.0)]


def bench_two_block(n_target: int, rng, repeats: int, with_splitting: bool = True) -> list[dict]:
    """The two-block D + B case: clarabel (raw and polished), Douglas-Rachford, the LU reference."""
    N = max(2, (n_target - 1) // 2)
    X, D, B = drill_like(N, rng)
    lam = 0.5 / N
    n = X.dim
    xs = [rng.standard_normal(n) for _ in range(repeats)]
    solver, t_build, _ = timing.cpu_time(lambda: ConicResolvent(B, lam, D))
    solver.solve(xs[0])
    rows = []
    it = iter(range(repeats))
    t_cl, raw, _ = timed(lambda: solver.solve(xs[next(it)]), repeats)
    it = iter(range(repeats))
    t_pol, pol, _ = timed(lambda: solver.solve(xs[next(it)], polish=True), repeats)
    exact_ref = pol.value
    D.resolve(xs[0], lam)  # LU factorisation cached
    it = iter(range(repeats))
    t_lin, _, _ = timed(lambda: D.resolve(xs[next(it)], lam), repeats)
    rows.append(dict(case="two-block D+B", n=n, path="clarabel two-block (q update + solve)", seconds=t_cl,
                     build_s=t_build, iterations=raw.iterations,
                     max_err=float(np.abs(raw.value - exact_ref).max()), reported_tol=raw.tol))
    rows.append(dict(case="two-block D+B", n=n, path="clarabel two-block + active-set polish", seconds=t_pol,
                     build_s=t_build, iterations=pol.iterations, max_err=0.0 if pol.exact else float("nan"),
                     reported_tol=pol.tol))
    if with_splitting:
        spl, t_b2, _ = timing.cpu_time(lambda: SplittingResolvent(D, B, lam))
        it = iter(range(repeats))
        t_dr, rs, _ = timed(lambda: spl.solve(xs[next(it)]), repeats)
        rows.append(dict(case="two-block D+B", n=n, path="Douglas-Rachford + active-set polish", seconds=t_dr,
                         build_s=t_b2, iterations=rs.iterations,
                         max_err=float(np.abs(rs.value - exact_ref).max()), reported_tol=rs.tol))
    rows.append(dict(case="two-block D+B", n=n, path="reference: LU solve of (I + lam D) (no friction)",
                     seconds=t_lin, build_s=0.0, iterations=0, max_err=float("nan"), reported_tol=0.0))
    return rows


def bench_general(n: int, rng, repeats: int) -> list[dict]:
    """General sparse skew D (pentadiagonal, no block to eliminate) + Coulomb Nemytskii: the gap
    form of the monotone VI with clarabel vs Douglas-Rachford (both polished)."""
    X = mt.Space(rng.uniform(0.5, 2.0, n))
    C = sp.diags([rng.standard_normal(n - 1), rng.standard_normal(n - 2)], [1, 2], shape=(n, n))
    M = (sp.diags(1 / X.weights) @ (C - C.T)).tocsr()
    D = mt.Linear(X, M)
    B = mt.Nemytskii(X, mt.Coulomb(0.5, 0.2), scale=rng.uniform(0.5, 2.0, n))
    lam = 1.0
    xs = [2 * rng.standard_normal(n) for _ in range(repeats)]
    solver, t_build, _ = timing.cpu_time(lambda: ConicResolvent(B, lam, D))
    solver.solve(xs[0], polish=True)
    t_raw, t_pol, errs, tols, its, fails = [], [], [], [], 0, 0
    for x in xs:
        ex, c, _ = timing.cpu_time(lambda: solver.solve(x, polish=True))
        t_pol.append(c)
        try:
            r, c, _ = timing.cpu_time(lambda: solver.solve(x))
        except mt.ConvergenceError:
            fails += 1
            continue
        t_raw.append(c)
        errs.append(float(np.abs(r.value - ex.value).max()) if ex.exact else float("nan"))
        tols.append(r.tol)
        its = r.iterations
    spl, t_b2, _ = timing.cpu_time(lambda: SplittingResolvent(D, B, lam))
    it = iter(range(repeats))
    t_dr, rs, _ = timed(lambda: spl.solve(xs[next(it)]), repeats)
    D.resolve(xs[0], lam)
    it = iter(range(repeats))
    t_lin, _, _ = timed(lambda: D.resolve(xs[next(it)], lam), repeats)
    case = "general skew D+B"
    fl = f" [{fails}/{repeats} AlmostSolved]" if fails else ""
    med = lambda v: float(np.median(v)) if v else float("nan")  # noqa: E731
    return [dict(case=case, n=n, path="clarabel gap form (q, b update + solve)" + fl, seconds=med(t_raw),
                 build_s=t_build, iterations=its, max_err=max(errs) if errs else float("nan"),
                 reported_tol=max(tols) if tols else float("nan")),
            dict(case=case, n=n, path="clarabel gap form + active-set polish", seconds=med(t_pol), build_s=t_build,
                 iterations=its, max_err=0.0 if ex.exact else float("nan"), reported_tol=ex.tol),
            dict(case=case, n=n, path="Douglas-Rachford + active-set polish", seconds=t_dr, build_s=t_b2,
                 iterations=rs.iterations, max_err=float(np.abs(rs.value - ex.value).max()), reported_tol=rs.tol),
            dict(case=case, n=n, path="reference: LU solve of (I + lam D) (no friction)", seconds=t_lin,
                 build_s=0.0, iterations=0, max_err=float("nan"), reported_tol=0.0)]


def resolvent_solves(sizes, seed: int = 0, log=None) -> list[dict]:
    """All rows for the sizes ``sizes`` (7 repeats up to n = 1000, else 3), each with its ratio to
    the fast path of the same case and size (the last row of that case)."""
    rng = np.random.default_rng(seed)
    rows: list[dict] = []
    for n in sizes:
        if log:
            log(f"resolvent solves: n = {n}")
        reps = 7 if n <= 1000 else 3
        rows += bench_nemytskii(n, rng, reps)
        rows += bench_two_block(n, rng, reps, with_splitting=True)
        rows += bench_general(min(n, 10000), rng, reps)
    for r in rows:
        base = [q for q in rows if q["case"] == r["case"] and q["n"] == r["n"]][-1]["seconds"]
        r["ratio_to_fast"] = r["seconds"] / base
    return rows


def render_resolvent_solves(rows: list[dict], fmt) -> list[str]:
    """Markdown lines of the section's table (``fmt`` formats a number)."""
    L = ["| case | n | path | CPU per solve [ms] | × fast | build [ms] | iterations | max err | reported tol |",
         "|---|---:|---|---:|---:|---:|---:|---:|---:|"]
    for r in rows:
        L.append(f"| {r['case']} | {r['n']} | {r['path']} | {fmt(1e3 * r['seconds'], '.3g')} | "
                 f"{fmt(r['ratio_to_fast'], '.1f')} | {fmt(1e3 * r['build_s'], '.3g')} | {r['iterations']} | "
                 f"{fmt(r['max_err'], '.1e')} | {fmt(r['reported_tol'], '.1e')} |")
    return L
