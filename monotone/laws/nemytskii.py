"""Nemytskii (pointwise) relations (B x)_i = F_i(s_i x_i) of scalar laws (eq. (3.1), Prop. 3.3)."""
from __future__ import annotations

from typing import Sequence

import numpy as np

from monotone.operators.maximal import Inverse, MaximalMonotone
from monotone.operators.resolvent import ResolventResult, check_lambda, resolvent_path
from .scalar import ScalarLaw, batch_laws
from monotone.operators.sets import Box, ConvexSet, EmptySet
from monotone.operators.spaces import Space, as_space

__all__ = ["Nemytskii", "batch_laws"]

_EPS = np.finfo(float).eps


class Nemytskii(MaximalMonotone):
    """The pointwise (Nemytskii) relation (B x)_i = F_i(s_i x_i) of eq. (3.1), Prop. 3.3.

    ``laws`` is one ScalarLaw for all entries or a list with one law per entry (position-dependent
    laws); ``scale`` the positive factors s_i (default 1).  X must be a diagonal Space, where B is
    monotone because it is pointwise: ⟨x - x', Bx - Bx'⟩ = Σ w_i (x_i - x'_i)(F_i(s_i x_i) - F_i(s_i x'_i)) >= 0.
    The image is a Box, the resolvent is pointwise, J_lam(x)_i = J^{F_i}_{lam s_i}(s_i x_i) / s_i,
    vectorised by grouping entries that share a law object, and the minimal section is the
    minimal-magnitude selector min{max{0, a_i}, b_i} of Prop. 3.3, step 1.

    The laws' parameters are read at construction (distinct objects of a class declaring
    ``_params`` are merged into one law with array parameters, :func:`monotone.laws.batch_laws`;
    one law with array parameters of size n is entry i's law with the parameters' i-th values):
    build a new Nemytskii after changing a law.
    """

    def __init__(self, X: Space | int, laws: ScalarLaw | Sequence[ScalarLaw], scale=None, name: str = "B"):
        self.space = as_space(X)
        n = self.space.dim
        if not self.space.is_diagonal:
            raise ValueError("Nemytskii: X must be a diagonal Space (a pointwise relation is monotone only in a "
                             "diagonally weighted inner product)")
        if isinstance(laws, ScalarLaw):
            laws = [laws] * n
        laws = list(laws)
        if len(laws) == n and n and all(l is laws[0] for l in laws) and laws[0].size not in (None, n):
            raise ValueError(f"Nemytskii: a law with array parameters must have one value per entry ({n}), "
                             f"got {laws[0].size}")
        if len(laws) != n:
            raise ValueError(f"Nemytskii: laws must be one ScalarLaw or a list of {n}, got {len(laws)}")
        for i, law in enumerate(laws):
            if not isinstance(law, ScalarLaw) or law.space.dim != 1:
                raise ValueError(f"Nemytskii: laws[{i}] must be a scalar ScalarLaw, got {law!r}")
        self.laws = laws
        if scale is None:
            self.scale = np.ones(n)
        else:
            s = np.broadcast_to(np.asarray(scale, dtype=float), (n,)).copy()
            if not np.all(np.isfinite(s)) or np.any(s <= 0):
                raise ValueError("Nemytskii: scale must be finite and > 0 in every entry")
            self.scale = s
        self._unit = bool(np.all(self.scale == 1.0))
        self._groups = batch_laws(laws)
        self.name = name

    @property
    def full_domain(self) -> bool:
        lo, hi = self.domain_box()
        return bool(np.all(lo == -np.inf) and np.all(hi == np.inf))

    def domain_box(self):
        lo, hi = np.empty(self.dim), np.empty(self.dim)
        for law, idx in self._groups:
            a, b = law.domain_interval()
            lo[idx] = a / self.scale[idx]
            hi[idx] = b / self.scale[idx]
        return lo, hi

    @property
    def exact(self) -> bool:
        """True when every scalar law has a closed-form resolvent."""
        return all(law.exact_resolvent for law, _ in self._groups)

    def bounds(self, x) -> tuple[np.ndarray, np.ndarray]:
        """(a, b) with (Bx)_i = [a_i, b_i]; NaN outside dom B."""
        x = self._vec(x)
        u = self.scale * x
        lo, hi = np.empty(self.dim), np.empty(self.dim)
        for law, idx in self._groups:
            uu = u[idx] if self._unit else self._snap(law, u[idx])
            lo[idx], hi[idx] = law.bounds(uu)
        return lo, hi

    @staticmethod
    def _snap(law: ScalarLaw, u: np.ndarray) -> np.ndarray:
        """Undo the rounding of s*(v/s) at the ends of dom F: values within 8 ulps of a finite end that
        belongs to dom F are moved onto it (where F is set-valued: the normal-cone part); values
        within 8 ulps outside an open end (the funnel barrier's ±1) are moved just inside."""
        a, b = law.domain_interval()
        for end, inward in ((a, np.inf), (b, -np.inf)):
            end = np.broadcast_to(np.asarray(end, dtype=float), u.shape)
            fin = np.isfinite(end)
            if not np.any(fin):
                continue
            e = np.where(fin, end, 0.0)
            close = fin & (np.abs(u - e) <= 8 * _EPS * np.abs(e))
            if not np.any(close):
                continue
            closed = ~np.isnan(law.bounds(e)[0])  # is the end point in dom F?
            outside = (u <= e) if inward > 0 else (u >= e)
            u = np.where(close & closed, e, np.where(close & ~closed & outside, np.nextafter(e, inward), u))
        return u

    def image(self, x) -> ConvexSet:
        lo, hi = self.bounds(x)
        if np.any(np.isnan(lo)):
            return EmptySet(self.dim)
        return Box(lo, hi)

    def in_domain(self, x, tol: float = 0.0) -> bool:
        lo, _ = self.bounds(x)
        return bool(not np.any(np.isnan(lo)))

    def range(self) -> Box:
        """The closure of R(B) = ∏_i R(F_i) (scaling the argument does not change the range)."""
        lo, hi = np.empty(self.dim), np.empty(self.dim)
        for law, idx in self._groups:
            lo[idx], hi[idx] = law._range()
        return Box(lo, hi)

    def minimal_section(self, x) -> np.ndarray:
        """The minimal-magnitude selector F(ξ) = min{max{0, a(ξ)}, b(ξ)} of Prop. 3.3, step 1."""
        lo, hi = self.bounds(x)
        if np.any(np.isnan(lo)):
            i = int(np.argmax(np.isnan(lo)))
            raise ValueError(f"Nemytskii.minimal_section: x is not in dom B (entry {i}: x_{i} = {x[i]} outside the "
                             f"domain of {self.laws[i]!r})")
        return np.minimum(np.maximum(0.0, lo), hi)

    def resolve(self, x, lam, method: str = "closed") -> ResolventResult:
        """(I + lam B)^{-1} x pointwise (closed form of each law), or with ``method="clarabel"``
        the proximal problem of the potential (``monotone.solvers.prox_clarabel``)."""
        lam = check_lambda(lam)
        x = self._vec(x)
        if method == "clarabel":
            return resolvent_path("clarabel")(self, x, lam)
        if method not in ("closed", None):
            raise ValueError(f"method must be 'closed' or 'clarabel', got {method!r}")
        y = np.empty(self.dim)
        tol = 0.0
        for law, idx in self._groups:
            if self._unit:
                y[idx] = law.resolvent_batch(x[idx], lam)
            else:
                s = self.scale[idx]
                y[idx] = law.resolvent_batch(s * x[idx], lam * s) / s
            if not law.exact_resolvent:
                tol = max(tol, law.resolvent_tol)
        exact = self.exact
        return ResolventResult(y, exact=exact, tol=tol, method="pointwise closed form" if exact else "pointwise scalar root")

    def potential(self, x) -> float:
        """Φ(x) = Σ_i w_i φ_i(s_i x_i) / s_i, so that B = ∇Φ in the inner product of X."""
        x = self._vec(x)
        u = self.scale * x
        tot = 0.0
        for law, idx in self._groups:
            uu = u[idx] if self._unit else self._snap(law, u[idx])
            tot += float(np.sum(self.space.weights[idx] * np.asarray(law.potential(uu)) / self.scale[idx]))
        return tot

    def inverse(self) -> MaximalMonotone:
        if self._unit:
            inv = [None] * self.dim
            for law, idx in self._groups:
                li = law.inverse()
                for i in idx:
                    inv[i] = li
            return Nemytskii(self.space, inv, name=f"{self.name}^-1")
        return Inverse(self)

    def _inverse_image(self, y):
        # x_i ∈ (1/s_i) F_i^{-1}(y_i)
        y = self._vec(y, "y")
        lo, hi = np.empty(self.dim), np.empty(self.dim)
        for law, idx in self._groups:
            lo[idx], hi[idx] = law.inverse().bounds(y[idx])
        if np.any(np.isnan(lo)):
            return EmptySet(self.dim)
        return Box(lo / self.scale, hi / self.scale)

    def __repr__(self) -> str:
        kinds = sorted({type(l).__name__ for l, _ in self._groups})
        return f"Nemytskii({self.name}, {len({id(l) for l in self.laws})} law object(s) [{', '.join(kinds)}] on {self.space!r})"
