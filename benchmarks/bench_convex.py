"""monotone.Subdifferential: the prox compiled once (cvxpy Parameters, DPP) against a cvxpy problem
built and compiled on every call; and the agreement with the closed forms.

    python benchmarks/bench_convex.py [--quick]

For each φ: the median wall time per resolvent of (a) ``Subdifferential.resolve`` (the cached,
parametrised problem: only x and λ are substituted), (b) the same prox written as a fresh
``cp.Problem`` with constants x, λ and solved by clarabel with the same tolerances (what a user
would write without the cache), both on the same random (x, λ); the ratio (b)/(a) in this run.
Then the worst error against the closed form over random x, λ, weights away from the kinks
(and at the kinks, against ``info["error_bound"]``).  Needs cvxpy (the optional extra 'convex').
"""
from __future__ import annotations

import argparse
import statistics
import time
import warnings

import numpy as np


def _cases(cp, n):
    rng = np.random.default_rng(0)
    w = np.exp(rng.uniform(-1, 1, n))
    d = np.exp(rng.uniform(-1, 1, n))
    return [
        ("disc mu||v||_2 on R^2", lambda v: 0.7 * cp.norm(v, 2), np.ones(2)),
        (f"Coulomb sum level|v_i| on R^{n}", lambda v: cp.sum(cp.multiply(d, cp.abs(v))), w),
        (f"anisotropic ||Dv||_1 + Huber on R^{n}", lambda v: cp.norm(cp.multiply(d, v), 1)
         + cp.sum(cp.huber(v, 0.3)), w),
    ]


def _fresh(cp, phi, w, x, lam, opts):
    v = cp.Variable(x.size)
    prob = cp.Problem(cp.Minimize(lam * cp.sum(phi(v)) + 0.5 * cp.sum_squares(cp.multiply(np.sqrt(w), v - x))))
    prob.solve(solver=cp.CLARABEL, **opts)
    return v.value


def timing(cp, Subdifferential, reps: int, n: int) -> list[tuple]:
    rows = []
    rng = np.random.default_rng(1)
    for name, phi, w in _cases(cp, n):
        t0 = time.perf_counter()
        A = Subdifferential(phi, w)
        build = time.perf_counter() - t0
        X = rng.standard_normal((reps, w.size)) * 3
        L = np.exp(rng.uniform(-2, 1, reps))
        t0 = time.perf_counter()
        A.resolve(X[0], L[0])                    # the first solve compiles the parametrised problem
        first = time.perf_counter() - t0
        cached, fresh, diff = [], [], 0.0
        for x, lam in zip(X, L):
            t0 = time.perf_counter()
            a = A.resolve(x, lam).value
            cached.append(time.perf_counter() - t0)
            t0 = time.perf_counter()
            b = _fresh(cp, phi, w, x, lam, A._solver_opts)
            fresh.append(time.perf_counter() - t0)
            diff = max(diff, float(np.max(np.abs(a - b))))
        mc, mf = statistics.median(cached), statistics.median(fresh)
        rows.append((name, build + first, mc, mf, mf / mc, diff, A.builds))
    return rows


def agreement(cp, Subdifferential, samples: int) -> tuple[float, float, int]:
    """Worst |J − closed form| / (1 + |x|_inf) off the kinks (distance >= 1e-3 (1 + |x|)) and the
    worst error / error_bound at exact kinks."""
    rng = np.random.default_rng(2)
    worst, n_ok = 0.0, 0
    for _ in range(samples):
        n = 3
        w = np.exp(rng.uniform(-2, 2, n))
        lam = float(np.exp(rng.uniform(-4, 3)))
        x = rng.standard_normal(n) * np.exp(rng.uniform(-3, 4))
        lev = np.exp(rng.uniform(-2, 1, n))
        M = float(np.exp(rng.uniform(-2, 1)))
        scale = 1.0 + np.max(np.abs(x))
        checks = []
        if np.min(np.abs(np.abs(x) - lam * lev / w)) >= 1e-3 * scale:
            A = Subdifferential(lambda v: cp.sum(cp.multiply(lev, cp.abs(v))), w)
            checks.append((A.resolvent(x, lam), np.sign(x) * np.maximum(np.abs(x) - lam * lev / w, 0)))
        if np.min(np.abs(np.abs(x) - M * (w + 2 * lam) / w)) >= 1e-3 * scale:
            A = Subdifferential(lambda v: cp.sum(cp.huber(v, M)), w)
            inner = np.abs(x) <= M * (w + 2 * lam) / w
            checks.append((A.resolvent(x, lam), np.where(inner, w * x / (w + 2 * lam),
                                                         x - np.sign(x) * 2 * lam * M / w)))
        nw = float(np.sqrt(np.sum(w * x * x)))
        if abs(nw - lam * lev[0]) >= 1e-3 * scale:
            A = Subdifferential(lambda v: lev[0] * cp.norm(cp.multiply(np.sqrt(w), v), 2), w)
            checks.append((A.resolvent(x, lam), x * max(0.0, 1 - lam * lev[0] / nw)))
        for a, b in checks:
            worst = max(worst, float(np.max(np.abs(a - b))) / scale)
            n_ok += 1
    kink = 0.0
    for lev, x, lam in ((1.0, 1.0, 1.0), (0.5, 2.0, 4.0), (3.0, -0.3, 0.1)):
        r = Subdifferential(lambda v: lev * cp.abs(v)).resolve(x, lam)
        kink = max(kink, abs(r.value[0]) / r.info["error_bound"])
    return worst, kink, n_ok


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true")
    a = ap.parse_args(argv)
    import cvxpy as cp

    from monotone.operators.convex import DEFAULT_TOL
    from monotone.operators import Subdifferential

    warnings.simplefilter("ignore")
    reps, samples = (20, 40) if a.quick else (100, 300)
    print(f"cvxpy {cp.__version__}, clarabel tolerances {DEFAULT_TOL:g}, {reps} solves per case (medians)\n")
    print("| phi | build + first solve [ms] | cached solve [ms] | fresh problem [ms] | fresh/cached | max |diff| | builds |")
    print("|---|---|---|---|---|---|---|")
    for name, first, mc, mf, ratio, diff, builds in timing(cp, Subdifferential, reps, 20):
        print(f"| {name} | {1e3 * first:.1f} | {1e3 * mc:.2f} | {1e3 * mf:.2f} | {ratio:.1f}x | {diff:.1e} | {builds} |")
    worst, kink, n_ok = agreement(cp, Subdifferential, samples)
    print(f"\nclosed forms (Coulomb, Huber, ||.||_W), {n_ok} resolvents off the kinks: "
          f"worst |J - exact| / (1 + |x|) = {worst:.2e}")
    print(f"at exact kinks: worst |J - exact| / info['error_bound'] = {kink:.2f}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
