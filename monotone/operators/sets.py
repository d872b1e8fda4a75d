"""Closed convex sets: the images Ax of a maximal monotone operator (Lemma 2.4).

Every set here supports ``contains(v, tol)``, ``project(v)`` (Euclidean projection, which for a
box equals the projection in any diagonally weighted norm, since the box is separable) and
``nearest_to_zero()`` (the minimal-norm element, the selector of Prop. 3.3, step 1).
"""
from __future__ import annotations

from typing import Sequence

import numpy as np

from monotone.numbers import real_array

__all__ = ["ConvexSet", "Point", "Interval", "Box", "ProductSet", "EmptySet"]


class ConvexSet:
    """A nonempty closed convex subset of R^n (n = ``dim``)."""

    dim: int = 1

    def contains(self, v, tol: float = 1e-9) -> bool:
        """Whether ``dist(v, self) <= tol`` (Euclidean)."""
        v = self._vec(v)
        return bool(np.linalg.norm(v - self.project(v)) <= tol)

    def project(self, v) -> np.ndarray:  # pragma: no cover - abstract
        """The Euclidean projection of ``v`` onto the set."""
        raise NotImplementedError

    def nearest_to_zero(self) -> np.ndarray:
        """The element of minimal (Euclidean, equivalently diagonal-weighted) norm."""
        return self.project(np.zeros(self.dim))

    def distance(self, v) -> float:
        """The Euclidean distance from ``v`` to the set."""
        v = self._vec(v)
        return float(np.linalg.norm(v - self.project(v)))

    @property
    def is_singleton(self) -> bool:
        """True when the set is one point (the image of a single-valued map)."""
        return False

    def _vec(self, v) -> np.ndarray:
        a = np.atleast_1d(real_array("v", v)).ravel()
        if a.size != self.dim:
            raise ValueError(f"{type(self).__name__}: expected a vector of length {self.dim}, got {a.size}")
        return a


class EmptySet(ConvexSet):
    """The empty image, returned for points outside the domain of a relation."""

    def __init__(self, dim: int = 1):
        self.dim = int(dim)

    def contains(self, v, tol: float = 1e-9) -> bool:
        return False

    def project(self, v):
        """Always a ValueError: there is nothing to project onto (a point outside the domain)."""
        raise ValueError("EmptySet: cannot project onto the empty set (point outside the domain)")

    def distance(self, v) -> float:
        """+inf: the distance to the empty set."""
        return float("inf")

    def __repr__(self) -> str:
        return f"EmptySet(dim={self.dim})"


class Point(ConvexSet):
    """A singleton {p}: the image of an ordinary (single-valued) function."""

    def __init__(self, p):
        self.p = np.atleast_1d(real_array("Point: p", p)).ravel().copy()
        self.dim = self.p.size

    def project(self, v) -> np.ndarray:
        """The point p itself (the projection onto {p})."""
        self._vec(v)
        return self.p.copy()

    @property
    def is_singleton(self) -> bool:
        """True: {p} is one point."""
        return True

    def __repr__(self) -> str:
        return f"Point({self.p.tolist() if self.dim > 1 else float(self.p[0])})"


class Box(ConvexSet):
    """The box prod_i [lo_i, hi_i]; bounds may be infinite (lo_i <= hi_i)."""

    def __init__(self, lo, hi):
        lo = np.atleast_1d(real_array("Box: lo", lo)).ravel()
        hi = np.atleast_1d(real_array("Box: hi", hi)).ravel()
        if lo.shape != hi.shape:
            raise ValueError(f"Box: lo and hi must have the same shape, got {lo.shape} and {hi.shape}")
        if np.any(np.isnan(lo)) or np.any(np.isnan(hi)):
            raise ValueError("Box: bounds must not be NaN")
        if np.any(lo > hi):
            i = int(np.argmax(lo > hi))
            raise ValueError(f"Box: need lo <= hi, violated at index {i}: {lo[i]} > {hi[i]}")
        self.lo, self.hi = lo, hi
        self.dim = lo.size

    def project(self, v) -> np.ndarray:
        """clip(v, lo, hi) componentwise: the projection onto the box (in any diagonally weighted norm)."""
        return np.clip(self._vec(v), self.lo, self.hi)

    def contains(self, v, tol: float = 1e-9) -> bool:
        v = self._vec(v)
        return bool(np.all(v >= self.lo - tol) and np.all(v <= self.hi + tol)) and super().contains(v, tol)

    @property
    def is_singleton(self) -> bool:
        """True when lo = hi in every component."""
        return bool(np.all(self.lo == self.hi))

    def __repr__(self) -> str:
        return f"Box(lo={self.lo.tolist()}, hi={self.hi.tolist()})"


class Interval(Box):
    """A closed interval [lo, hi] of R (possibly unbounded)."""

    def __init__(self, lo: float = -np.inf, hi: float = np.inf):
        super().__init__([lo], [hi])

    @property
    def lower(self) -> float:
        """The lower end lo of [lo, hi] (possibly −inf)."""
        return float(self.lo[0])

    @property
    def upper(self) -> float:
        """The upper end hi of [lo, hi] (possibly +inf)."""
        return float(self.hi[0])

    def project(self, v):
        """clip(v, lo, hi): the projection onto the interval."""
        out = super().project(v)
        return out

    def __repr__(self) -> str:
        return f"Interval({self.lower}, {self.upper})"


class ProductSet(ConvexSet):
    """The Cartesian product C_1 x ... x C_m of closed convex sets (images of product operators)."""

    def __init__(self, sets: Sequence[ConvexSet]):
        self.sets = list(sets)
        if not self.sets:
            raise ValueError("ProductSet: needs at least one factor")
        sizes = [s.dim for s in self.sets]
        self.offsets = np.concatenate([[0], np.cumsum(sizes)]).astype(int)
        self.dim = int(self.offsets[-1])

    def _parts(self, v):
        v = self._vec(v)
        return [v[self.offsets[i]:self.offsets[i + 1]] for i in range(len(self.sets))]

    def project(self, v) -> np.ndarray:
        """The projection onto C_1 × ... × C_m, block by block."""
        return np.concatenate([s.project(p) for s, p in zip(self.sets, self._parts(v))])

    def contains(self, v, tol: float = 1e-9) -> bool:
        parts = self._parts(v)
        # tolerance on the Euclidean distance of the stacked vector
        d2 = 0.0
        for s, p in zip(self.sets, parts):
            if isinstance(s, EmptySet):
                return False
            d2 += s.distance(p) ** 2
        return bool(np.sqrt(d2) <= tol)

    @property
    def is_singleton(self) -> bool:
        """True when every factor is a single point."""
        return all(s.is_singleton for s in self.sets)

    def __repr__(self) -> str:
        return "ProductSet(" + " x ".join(repr(s) for s in self.sets) + ")"
