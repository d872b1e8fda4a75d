"""Maximal monotone operators (Def. 2.1) and their resolvents.

Base classes
------------
:class:`MaximalMonotone` is a relation A : X ⇉ X on a :class:`~monotone.spaces.Space` that is
maximal monotone.  Every subclass provides

* ``image(x)``            -- the closed convex set Ax (Lemma 2.4), an :class:`EmptySet` outside dom A;
* ``in_domain(x)``        -- whether Ax is nonempty;
* ``resolve(x, lam)``     -- the resolvent J_lam x = (I + lam A)^{-1} x as a :class:`ResolventResult`
                             (value, whether it is exact or solver-accurate, tolerance, method);
* ``resolvent(x, lam)``   -- the value of ``resolve`` only;
* ``yosida(x, lam)``      -- A_lam x = (x - J_lam x) / lam;
* ``minimal_section(x)``  -- A°x, the element of Ax of least norm (Prop. 3.3, step 1).

:class:`ScalarLaw` is the scalar case X = R (friction laws, the funnel barrier); its methods are
vectorised, acting elementwise on arrays, which is how :class:`Nemytskii` relations use them.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

from .sets import ConvexSet, EmptySet, Interval, Point
from .spaces import Space

__all__ = ["ResolventResult", "MaximalMonotone", "ScalarLaw", "Coulomb", "check_lambda"]


@dataclass
class ResolventResult:
    """Result of a resolvent evaluation J_lam x = (I + lam A)^{-1} x.

    ``exact`` is True for closed forms (correct to rounding); otherwise ``tol`` bounds the
    residual of the resolvent inclusion as reported by the method (solver tolerance).
    """

    value: np.ndarray
    exact: bool
    tol: float
    method: str
    iterations: int = 0
    info: dict[str, Any] = field(default_factory=dict)


def check_lambda(lam) -> float:
    """Validate a resolvent parameter: lam must be a finite number > 0."""
    try:
        lam_f = float(lam)
    except (TypeError, ValueError):
        raise ValueError(f"lam must be a positive number, got {lam!r}") from None
    if not np.isfinite(lam_f) or lam_f <= 0.0:
        raise ValueError(f"lam must be > 0 (resolvent (I + lam A)^-1 needs lam > 0), got {lam!r}")
    return lam_f


class MaximalMonotone:
    """A maximal monotone operator A : X ⇉ X (Def. 2.1) on a finite-dimensional space."""

    space: Space

    # -- to be provided by subclasses -----------------------------------------------------------
    def image(self, x) -> ConvexSet:
        raise NotImplementedError

    def resolve(self, x, lam) -> ResolventResult:
        raise NotImplementedError

    # -- generic --------------------------------------------------------------------------------
    def in_domain(self, x, tol: float = 0.0) -> bool:
        return not isinstance(self.image(x), EmptySet)

    def resolvent(self, x, lam):
        """(I + lam A)^{-1} x."""
        return self.resolve(x, lam).value

    def yosida(self, x, lam):
        """The Yosida approximation A_lam x = (x - J_lam x) / lam (single-valued, 1/lam-Lipschitz)."""
        lam = check_lambda(lam)
        x = np.asarray(x, float)
        return (x - self.resolvent(x, lam)) / lam

    def minimal_section(self, x):
        """A°x: the element of Ax nearest to zero (in the norm of the space)."""
        img = self.image(x)
        if isinstance(img, EmptySet):
            raise ValueError(f"{type(self).__name__}.minimal_section: x is not in dom A")
        return img.nearest_to_zero()

    @property
    def dim(self) -> int:
        return self.space.dim


class ScalarLaw(MaximalMonotone):
    """A maximal monotone graph in R x R, acting elementwise on arrays.

    Subclasses implement the vectorised private methods ``_resolvent(x, lam)``,
    ``_bounds(v)`` (lower and upper ends of the interval F(v), +-inf allowed, NaN outside the
    domain) and may override ``_minimal(v)``.  Scalars in, floats out; arrays in, arrays out.
    """

    space = Space(1, name="R")
    exact_resolvent = True

    def _resolvent(self, x: np.ndarray, lam: float) -> np.ndarray:  # pragma: no cover
        raise NotImplementedError

    def _bounds(self, v: np.ndarray) -> tuple[np.ndarray, np.ndarray]:  # pragma: no cover
        raise NotImplementedError

    def _minimal(self, v: np.ndarray) -> np.ndarray:
        lo, hi = self._bounds(v)
        if np.any(np.isnan(lo)):
            raise ValueError(f"{type(self).__name__}.minimal_section: argument outside the domain")
        return np.minimum(np.maximum(0.0, lo), hi)

    @staticmethod
    def _out(a, like):
        return float(a) if np.ndim(like) == 0 else a

    def resolve(self, x, lam) -> ResolventResult:
        lam = check_lambda(lam)
        xa = np.asarray(x, dtype=float)
        if not np.all(np.isfinite(xa)):
            raise ValueError(f"{type(self).__name__}.resolvent: x must be finite")
        y = self._resolvent(xa, lam)
        return ResolventResult(self._out(y, x), exact=self.exact_resolvent,
                               tol=0.0 if self.exact_resolvent else self.resolvent_tol, method="closed form"
                               if self.exact_resolvent else "scalar root")

    resolvent_tol = 1e-13

    def resolvent(self, x, lam):
        return self.resolve(x, lam).value

    def bounds(self, v):
        """(inf F(v), sup F(v)) elementwise; NaN outside the domain."""
        lo, hi = self._bounds(np.asarray(v, dtype=float))
        return self._out(lo, v), self._out(hi, v)

    def image(self, v) -> ConvexSet:
        """F(v) as an :class:`Interval` (scalar v) -- EmptySet outside dom F."""
        va = np.asarray(v, dtype=float)
        if va.size != 1:
            raise ValueError(f"{type(self).__name__}.image: expects a scalar; use Nemytskii for vectors")
        lo, hi = self._bounds(va.reshape(1))
        if np.isnan(lo[0]):
            return EmptySet(1)
        if lo[0] == hi[0]:
            return Point(lo[0])
        return Interval(lo[0], hi[0])

    def in_domain(self, v, tol: float = 0.0) -> bool:
        lo, _ = self._bounds(np.atleast_1d(np.asarray(v, dtype=float)))
        return bool(not np.any(np.isnan(lo)))

    def minimal_section(self, v):
        return self._out(self._minimal(np.asarray(v, dtype=float)), v)

    def yosida(self, x, lam):
        lam = check_lambda(lam)
        xa = np.asarray(x, dtype=float)
        return self._out((xa - self._resolvent(xa, lam)) / lam, x)

    def __call__(self, v):
        """The minimal section F°(v) (the value, for a single-valued law)."""
        return self.minimal_section(v)


class Coulomb(ScalarLaw):
    """Coulomb friction with optional viscous part: F(v) = level * Sgn(v) + viscous * v.

    Sgn is the set-valued sign (Sgn 0 = [-1, 1]), so F is the subdifferential of the convex
    potential level*|v| + viscous*v^2/2 and sticks exactly: the resolvent is soft thresholding,
    J_lam x = sign(x) max(|x| - lam*level, 0) / (1 + lam*viscous).
    """

    def __init__(self, level: float = 1.0, viscous: float = 0.0):
        level, viscous = float(level), float(viscous)
        if not np.isfinite(level) or level < 0:
            raise ValueError(f"Coulomb: level must be finite and >= 0, got {level}")
        if not np.isfinite(viscous) or viscous < 0:
            raise ValueError(f"Coulomb: viscous must be finite and >= 0 (a negative viscous part is not monotone), got {viscous}")
        self.level, self.viscous = level, viscous

    def _resolvent(self, x, lam):
        return np.sign(x) * np.maximum(np.abs(x) - lam * self.level, 0.0) / (1.0 + lam * self.viscous)

    def _bounds(self, v):
        base = self.viscous * v
        lo = np.where(v > 0, self.level, -self.level) + base
        hi = np.where(v < 0, -self.level, self.level) + base
        return lo, hi

    def potential(self, v):
        """phi(v) = level*|v| + viscous*v^2/2, with F = d(phi)."""
        v = np.asarray(v, dtype=float)
        return self._out(self.level * np.abs(v) + 0.5 * self.viscous * v * v, v)

    def __repr__(self) -> str:
        return f"Coulomb(level={self.level}, viscous={self.viscous})"
