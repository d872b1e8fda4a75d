"""Checks any user can run on their own operator (Def. 2.1, Thm 2.2, Lemma 2.7).

Every check returns a :class:`CheckResult` (``passed``, ``worst`` -- the worst normalised
violation, ``samples`` -- how many samples or pairs were used, ``tol``, a human-readable
``detail``) and raises :class:`CheckFailed` (a ``ValueError``) instead when ``require=True``.

* :func:`check_monotone`               -- ⟨x1 - x2, y1 - y2⟩ >= 0 on sampled graph points;
* :func:`check_firmly_nonexpansive`    -- ||Jx - Jy||² <= ⟨Jx - Jy, x - y⟩;
* :func:`check_resolvent_inclusion`    -- (x - J_lam x)/lam ∈ A(J_lam x), measured against ``image``;
* :func:`dot_test`                     -- skew-adjointness ⟨x, Ly⟩ + ⟨Lx, y⟩ = 0 (or adjointness);
* :func:`check_minty`                  -- A + lam I surjective: (I + lam A) y ∋ b is solved for random b;
* :func:`check_lemma_2_7`              -- ||A_{t,lam} z - A_{s,lam} z|| <= ||f(t) - f(s)|| for A_t = D + B + f(t).

All inner products and norms are those of the operator's space (weighted).
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Callable, Sequence

import numpy as np

from monotone.operators.maximal import MaximalMonotone
from monotone.operators.resolvent import check_lambda
from monotone.operators.sets import Box, EmptySet, Point, ProductSet

__all__ = [
    "CheckResult", "CheckFailed", "check_monotone", "check_firmly_nonexpansive",
    "check_resolvent_inclusion", "dot_test", "check_minty", "check_lemma_2_7",
]

_TINY = 1e-300


class CheckFailed(ValueError):
    """Raised by a check called with ``require=True`` when it does not pass."""


@dataclass
class CheckResult:
    """Outcome of a check: ``passed`` iff ``worst <= tol``."""

    name: str
    passed: bool
    worst: float
    samples: int
    tol: float
    detail: str = ""
    info: dict[str, Any] = field(default_factory=dict)

    def __bool__(self) -> bool:
        return self.passed

    def __str__(self) -> str:
        status = "passed" if self.passed else "FAILED"
        return f"{self.name}: {status} (worst {self.worst:.3e}, tol {self.tol:.1e}, {self.samples} samples){': ' + self.detail if self.detail else ''}"


def _finish(res: CheckResult, require: bool) -> CheckResult:
    if require and not res.passed:
        raise CheckFailed(str(res))
    return res


def _points(A, samples, rng, n, scale) -> np.ndarray:
    d = A.space.dim
    if samples is not None:
        P = np.atleast_2d(np.asarray(samples, dtype=float))
        if d == 1 and P.shape[0] == 1 and P.shape[1] != 1:
            P = P.T
        if P.ndim != 2 or P.shape[1] != d:
            raise ValueError(f"samples must have shape (m, {d}), got {np.shape(samples)}")
        if not np.all(np.isfinite(P)):
            raise ValueError("samples must be finite")
        return P
    if int(n) < 2:
        raise ValueError(f"n must be >= 2, got {n}")
    rng = np.random.default_rng(rng) if not isinstance(rng, np.random.Generator) else rng
    return scale * rng.standard_normal((int(n), d))


def _inner_rows(A, U, V) -> np.ndarray:
    """Matrix of ⟨u_i, v_j⟩_X."""
    X = A.space
    if X.is_diagonal:
        return (U * X.weights) @ V.T
    return U @ X.gram_matrix() @ V.T


def _sample_set(C, rng) -> np.ndarray | None:
    """A random element of a Point / Box / ProductSet image (None if not samplable)."""
    if isinstance(C, Point):
        return C.p.copy()
    if isinstance(C, Box):
        lo, hi = C.lo, C.hi
        u = rng.random(lo.size)
        e = rng.exponential(1.0, lo.size)
        out = np.where(np.isfinite(lo) & np.isfinite(hi), lo + u * (hi - lo),
                       np.where(np.isfinite(lo), lo + e, np.where(np.isfinite(hi), hi - e, rng.standard_normal(lo.size))))
        return out
    if isinstance(C, ProductSet):
        parts = [_sample_set(S, rng) for S in C.sets]
        return None if any(p is None for p in parts) else np.concatenate(parts)
    return None


def _graph_points(A, X0, lam, rng, image_samples: bool):
    Ys, Gs = [], []
    for x in X0:
        r = A.resolve(x, lam)
        y = np.asarray(r.value, dtype=float).ravel()
        Ys.append(y)
        Gs.append((x - y) / lam)
        if image_samples:
            try:
                C = A.image(y if A.space.dim > 1 else y[0])
            except NotImplementedError:
                continue
            if isinstance(C, EmptySet):
                continue
            g = _sample_set(C, rng)
            if g is not None:
                Ys.append(y)
                Gs.append(g)
    return np.array(Ys), np.array(Gs)


def check_monotone(A: MaximalMonotone, samples=None, rng=None, n: int = 40, lam: float = 1.0,
                   scale: float = 1.0, tol: float = 1e-9, image_samples: bool = True,
                   require: bool = False) -> CheckResult:
    """Sampled monotonicity (Def. 2.1): ⟨y_i - y_j, g_i - g_j⟩_X >= 0 for graph points (y_i, g_i).

    Graph points come from resolvents, (J_lam x, (x - J_lam x)/lam) for sample points x, and
    from random elements of the images A(J_lam x) (``image_samples``).  The violation of a pair is
    -⟨Δy, Δg⟩ / (||Δy|| ||Δg||); ``worst`` is its maximum over all pairs.
    """
    lam = check_lambda(lam)
    rng = rng if isinstance(rng, np.random.Generator) else np.random.default_rng(rng)
    X0 = _points(A, samples, rng, n, scale)
    Y, G = _graph_points(A, X0, lam, rng, image_samples)
    a = _inner_rows(A, Y, G)
    dyg = np.diag(a)[:, None] + np.diag(a)[None, :] - a - a.T
    yy = _inner_rows(A, Y, Y)
    gg = _inner_rows(A, G, G)
    ny = np.sqrt(np.maximum(np.diag(yy)[:, None] + np.diag(yy)[None, :] - 2 * yy, 0.0))
    ng = np.sqrt(np.maximum(np.diag(gg)[:, None] + np.diag(gg)[None, :] - 2 * gg, 0.0))
    scale_ = ny * ng
    with np.errstate(invalid="ignore", divide="ignore"):
        viol = np.where(scale_ > 1e-14 * (1 + np.abs(Y).max() * (1 + np.abs(G).max())), -dyg / scale_, 0.0)
    m = Y.shape[0]
    iu = np.triu_indices(m, 1)
    v = viol[iu]
    worst = float(v.max()) if v.size else 0.0
    k = int(np.argmax(v)) if v.size else 0
    detail = "" if worst <= tol else f"pair ({iu[0][k]}, {iu[1][k]}) has <Δx, Δy> = {dyg[iu][k]:.3e} < 0"
    return _finish(CheckResult("monotone", worst <= tol, max(worst, 0.0), int(v.size), tol, detail), require)


def check_firmly_nonexpansive(A: MaximalMonotone, lam: float, samples=None, rng=None, n: int = 40,
                              scale: float = 1.0, tol: float = 1e-9, require: bool = False) -> CheckResult:
    """Firm nonexpansiveness of J_lam: ||Jx - Jy||² <= ⟨Jx - Jy, x - y⟩_X for all sample pairs.

    The violation of a pair is (||Jx - Jy||² - ⟨Jx - Jy, x - y⟩) / ||x - y||²."""
    lam = check_lambda(lam)
    rng = rng if isinstance(rng, np.random.Generator) else np.random.default_rng(rng)
    X0 = _points(A, samples, rng, n, scale)
    J = np.array([np.asarray(A.resolvent(x, lam), dtype=float).ravel() for x in X0])
    jj = _inner_rows(A, J, J)
    jx = _inner_rows(A, J, X0)
    xx = _inner_rows(A, X0, X0)
    dj2 = np.diag(jj)[:, None] + np.diag(jj)[None, :] - 2 * jj
    djx = np.diag(jx)[:, None] + np.diag(jx)[None, :] - jx - jx.T
    dx2 = np.diag(xx)[:, None] + np.diag(xx)[None, :] - 2 * xx
    m = X0.shape[0]
    iu = np.triu_indices(m, 1)
    with np.errstate(invalid="ignore", divide="ignore"):
        v = np.where(dx2[iu] > 0, (dj2[iu] - djx[iu]) / dx2[iu], 0.0)
    worst = float(v.max()) if v.size else 0.0
    return _finish(CheckResult("firmly nonexpansive", worst <= tol, max(worst, 0.0), int(v.size), tol), require)


def check_resolvent_inclusion(A: MaximalMonotone, x, lam: float, tol: float = 1e-8,
                              require: bool = False) -> CheckResult:
    """(x - J_lam x)/lam ∈ A(J_lam x), measured as dist((x - J x)/lam, A.image(J x)) / (1 + ||(x - Jx)/lam||)
    (Euclidean distance to the set returned by ``image``).  ``x`` is one point or an (m, n) array."""
    lam = check_lambda(lam)
    d = A.space.dim
    P = np.atleast_2d(np.asarray(x, dtype=float))
    if d == 1 and P.shape[0] == 1:
        P = P.reshape(-1, 1)
    if P.shape[1] != d:
        raise ValueError(f"x must have length {d} (or shape (m, {d})), got {np.shape(x)}")
    worst, detail = 0.0, ""
    for xi in P:
        r = A.resolve(xi if d > 1 else xi[0], lam)
        y = np.asarray(r.value, dtype=float).ravel()
        g = (xi - y) / lam
        C = A.image(y if d > 1 else y[0])
        if isinstance(C, EmptySet):
            worst, detail = np.inf, f"J x = {y} is outside dom A"
            break
        e = C.distance(g) / (1.0 + np.linalg.norm(g))
        if e > worst:
            worst = e
    return _finish(CheckResult("resolvent inclusion", worst <= tol, float(worst), P.shape[0], tol, detail), require)


def dot_test(L, x=None, y=None, rng=None, n: int = 5, tol: float = 1e-10, adjoint=None,
             require: bool = False) -> CheckResult:
    """Dot test in the inner product of ``L.space``.

    Without ``adjoint``: skew-adjointness, |⟨x, Ly⟩ + ⟨Lx, y⟩| / (||x|| ||Ly|| + ||Lx|| ||y||).
    With ``adjoint`` (an operator with ``apply``): adjointness, |⟨Lx, y⟩ - ⟨x, L*y⟩| / (||Lx|| ||y|| + ||x|| ||L*y||).
    ``x``, ``y`` given: one pair; otherwise ``n`` random pairs.
    """
    X = L.space
    rng = rng if isinstance(rng, np.random.Generator) else np.random.default_rng(rng)
    if (x is None) != (y is None):
        raise ValueError("dot_test: give both x and y, or neither")
    pairs = [(X.check_vector(x, "x"), X.check_vector(y, "y"))] if x is not None else \
        [(X.random(rng), X.random(rng)) for _ in range(int(n))]
    worst = 0.0
    for a, b in pairs:
        La, Lb = L.apply(a), L.apply(b)
        if adjoint is None:
            num = abs(X.inner(a, Lb) + X.inner(La, b))
            den = X.norm(a) * X.norm(Lb) + X.norm(La) * X.norm(b)
        else:
            Ab = adjoint.apply(b)
            num = abs(X.inner(La, b) - X.inner(a, Ab))
            den = X.norm(La) * X.norm(b) + X.norm(a) * X.norm(Ab)
        worst = max(worst, num / den if den > 0 else 0.0)
    name = "dot test (skew)" if adjoint is None else "dot test (adjoint)"
    return _finish(CheckResult(name, worst <= tol, worst, len(pairs), tol), require)


def check_minty(A: MaximalMonotone, lam: float, samples=None, rng=None, n: int = 20, scale: float = 1.0,
                tol: float = 1e-8, require: bool = False) -> CheckResult:
    """Minty (Thm 2.2): A + lam^{-1}... i.e. I + lam A is surjective -- for every right-hand side b
    the resolvent returns y with b ∈ (I + lam A) y.  Each b counts as solved if ``resolve``
    succeeds and dist((b - y)/lam, A y) / (1 + ||(b - y)/lam||) <= tol."""
    lam = check_lambda(lam)
    rng = rng if isinstance(rng, np.random.Generator) else np.random.default_rng(rng)
    B = _points(A, samples, rng, n, scale)
    worst, fails = 0.0, []
    for b in B:
        try:
            r = check_resolvent_inclusion(A, b, lam, tol=tol)
        except Exception as exc:  # a failed solve is a failed surjectivity sample
            fails.append(f"{type(exc).__name__}: {exc}")
            worst = np.inf
            continue
        worst = max(worst, r.worst)
    detail = f"{len(fails)} right-hand sides not solved: {fails[0]}" if fails else ""
    return _finish(CheckResult("Minty (I + lam A surjective)", worst <= tol, float(worst), B.shape[0], tol, detail),
                   require)


def check_lemma_2_7(At: Callable[[float], MaximalMonotone], ts: Sequence[float], lam: float, z,
                    f: Callable[[float], np.ndarray] | None = None, tol: float = 1e-8,
                    require: bool = False) -> CheckResult:
    """Lemma 2.7: ||A_{t,lam} z - A_{s,lam} z|| <= ||f(t) - f(s)|| for A_t = D + B + f(t).

    ``At(t)`` returns the operator; ``f(t)`` the translation (default: ``At(t).shift`` of a Sum or
    Translate).  All pairs of ``ts`` are tested; the violation of a pair is
    (lhs - rhs) / (1 + rhs), reduced by the resolvents' reported tolerances."""
    lam = check_lambda(lam)
    ops = [At(float(t)) for t in ts]
    if len(ops) < 2:
        raise ValueError("check_lemma_2_7: ts must contain at least two times")
    X = ops[0].space
    z = X.check_vector(z, "z")

    def shift(op, t):
        if f is not None:
            return X.check_vector(f(float(t)), "f(t)")
        s = getattr(op, "shift", None)
        return np.zeros(X.dim) if s is None else np.asarray(s, dtype=float)

    Y, F, slack = [], [], []
    for op, t in zip(ops, ts):
        r = op.resolve(z, lam)
        Y.append((z - np.asarray(r.value, dtype=float)) / lam)
        F.append(shift(op, t))
        slack.append(r.tol / lam)
    worst = -np.inf
    npairs = 0
    for i in range(len(ops)):
        for j in range(i + 1, len(ops)):
            lhs = X.norm(Y[i] - Y[j])
            rhs = X.norm(F[i] - F[j])
            v = (lhs - rhs - slack[i] - slack[j]) / (1.0 + rhs)
            worst = max(worst, v)
            npairs += 1
    return _finish(CheckResult("Lemma 2.7", worst <= tol, float(max(worst, 0.0)), npairs, tol), require)
