"""Relations A ⊂ X × Y (paper §2): image, domain, range, inverse, λA, A + B, Cartesian products.

A :class:`Relation` is given by its *image map* ``x ↦ Ax`` (a closed convex set from
:mod:`monotone.operators.sets`, or a :class:`FiniteSet`).  The operations of §2 are

* ``A.image(x)``, ``A.in_domain(x)``      -- Ax and whether Ax ≠ ∅;
* ``A.range()``                           -- R(A) where computable (NotImplementedError otherwise);
* ``A.inverse()``                         -- A^{-1} = {(y, x) : (x, y) ∈ A};
* ``lam * A``                             -- λA = {(x, λy) : (x, y) ∈ A}, λ real (scaling only:
                                             ``*`` is never application or composition);
* ``A + B``                               -- {(x, y + z) : (x, y) ∈ A, (x, z) ∈ B} (image sums);
* ``monotone.operators.cartesian`` ``(A, B, ...)`` -- the Cartesian product relation on X_1 × X_2 × ...

An ordinary function is a relation with singleton images: :class:`Function`.  A finite graph
(a finite set of pairs) is a :class:`GraphRelation`, for which everything is computable.

Maximal monotone operators (:mod:`monotone.operators`) are relations too; their arithmetic
returns maximal monotone operators where the theory guarantees it (λA for λ > 0, A^{-1},
A + B under Rockafellar's condition, Cartesian products).

The set algebra used for images (:func:`set_sum`, :func:`set_scale`, :func:`set_translate`)
lives here as well.
"""
from __future__ import annotations

from numbers import Real
from typing import Callable, Sequence

import numpy as np

from .sets import Box, ConvexSet, EmptySet, Interval, Point, ProductSet
from .spaces import ProductSpace, Space, as_space

__all__ = [
    "Relation", "Function", "GraphRelation", "FiniteSet",
    "InverseRelation", "ScaledRelation", "RelationSum", "ProductRelation",
    "set_sum", "set_scale", "set_translate",
]


# ---------------------------------------------------------------------------------------------
# finite sets and set algebra
# ---------------------------------------------------------------------------------------------
class FiniteSet:
    """A finite (possibly empty) subset {p_1, ..., p_m} of R^n: the image of a finite relation."""

    def __init__(self, points: Sequence, dim: int | None = None):
        pts = [np.atleast_1d(np.asarray(p, dtype=float)).ravel() for p in points]
        if dim is None:
            if not pts:
                raise ValueError("FiniteSet: dim is required for an empty set")
            dim = pts[0].size
        if any(p.size != dim for p in pts):
            raise ValueError(f"FiniteSet: all points must have length {dim}")
        uniq: list[np.ndarray] = []
        for p in pts:
            if not any(np.array_equal(p, q) for q in uniq):
                uniq.append(p)
        self.points = uniq
        self.dim = int(dim)

    @property
    def is_empty(self) -> bool:
        """True when the set has no points."""
        return not self.points

    def contains(self, v, tol: float = 1e-9) -> bool:
        """True when ``v`` lies within ``tol`` (Euclidean) of one of the points."""
        v = np.atleast_1d(np.asarray(v, dtype=float)).ravel()
        return any(np.linalg.norm(v - p) <= tol for p in self.points)

    def distance(self, v) -> float:
        """The Euclidean distance from ``v`` to the nearest point (+inf for the empty set)."""
        v = np.atleast_1d(np.asarray(v, dtype=float)).ravel()
        return min((float(np.linalg.norm(v - p)) for p in self.points), default=float("inf"))

    def nearest_to_zero(self) -> np.ndarray:
        """The point of least Euclidean norm (ValueError for the empty set)."""
        if not self.points:
            raise ValueError("FiniteSet.nearest_to_zero: the set is empty")
        return min(self.points, key=lambda p: float(np.linalg.norm(p))).copy()

    def __len__(self) -> int:
        return len(self.points)

    def __repr__(self) -> str:
        return f"FiniteSet({[p.tolist() for p in self.points]})"


def _is_empty(C) -> bool:
    return isinstance(C, EmptySet) or (isinstance(C, FiniteSet) and C.is_empty)


def _box(lo, hi):
    lo = np.asarray(lo, float)
    hi = np.asarray(hi, float)
    if lo.size == 1:
        return Point(lo) if lo[0] == hi[0] else Interval(float(lo[0]), float(hi[0]))
    if np.array_equal(lo, hi):
        return Point(lo)
    return Box(lo, hi)


def set_translate(C, p):
    """C + p for a set C (Point, Box/Interval, ProductSet, FiniteSet, EmptySet) and a vector p."""
    p = np.atleast_1d(np.asarray(p, dtype=float)).ravel()
    if isinstance(C, EmptySet):
        return C
    if p.size != C.dim:
        raise ValueError(f"set_translate: vector of length {p.size} does not match set of dim {C.dim}")
    if isinstance(C, Point):
        return Point(C.p + p)
    if isinstance(C, Box):
        return _box(C.lo + p, C.hi + p)
    if isinstance(C, ProductSet):
        return ProductSet([set_translate(S, p[C.offsets[i]:C.offsets[i + 1]]) for i, S in enumerate(C.sets)])
    if isinstance(C, FiniteSet):
        return FiniteSet([q + p for q in C.points], dim=C.dim)
    raise NotImplementedError(f"set_translate: translation of {type(C).__name__} is not implemented")


def set_scale(lam: float, C):
    """λC = {λc : c ∈ C} (λ real; 0·C = {0} for nonempty C)."""
    lam = float(lam)
    if not np.isfinite(lam):
        raise ValueError(f"set_scale: lam must be finite, got {lam}")
    if _is_empty(C):
        return C
    if lam == 0.0:
        return Point(np.zeros(C.dim))
    if isinstance(C, Point):
        return Point(lam * C.p)
    if isinstance(C, Box):
        a, b = lam * C.lo, lam * C.hi
        return _box(np.minimum(a, b), np.maximum(a, b))
    if isinstance(C, ProductSet):
        return ProductSet([set_scale(lam, S) for S in C.sets])
    if isinstance(C, FiniteSet):
        return FiniteSet([lam * q for q in C.points], dim=C.dim)
    raise NotImplementedError(f"set_scale: scaling of {type(C).__name__} is not implemented")


def _split_box(B: Box, offsets) -> list:
    return [_box(B.lo[offsets[i]:offsets[i + 1]], B.hi[offsets[i]:offsets[i + 1]]) for i in range(len(offsets) - 1)]


def set_sum(C1, C2):
    """The Minkowski sum C1 + C2 = {a + b : a ∈ C1, b ∈ C2} (the image of a sum relation)."""
    if C1.dim != C2.dim:
        raise ValueError(f"set_sum: dimensions differ ({C1.dim} and {C2.dim})")
    if _is_empty(C1) or _is_empty(C2):
        return EmptySet(C1.dim)
    if isinstance(C1, Point):
        return set_translate(C2, C1.p)
    if isinstance(C2, Point):
        return set_translate(C1, C2.p)
    if isinstance(C1, FiniteSet) and isinstance(C2, FiniteSet):
        return FiniteSet([a + b for a in C1.points for b in C2.points], dim=C1.dim)
    if isinstance(C1, Box) and isinstance(C2, Box):
        return _box(C1.lo + C2.lo, C1.hi + C2.hi)
    if isinstance(C1, ProductSet) or isinstance(C2, ProductSet):
        P, Q = (C1, C2) if isinstance(C1, ProductSet) else (C2, C1)
        if isinstance(Q, Box):
            Q = ProductSet(_split_box(Q, P.offsets))
        if isinstance(Q, ProductSet) and np.array_equal(P.offsets, Q.offsets):
            return ProductSet([set_sum(a, b) for a, b in zip(P.sets, Q.sets)])
    raise NotImplementedError(
        f"set_sum: the sum of {type(C1).__name__} and {type(C2).__name__} is not representable here")


# ---------------------------------------------------------------------------------------------
# relations
# ---------------------------------------------------------------------------------------------
class Relation:
    """A relation A ⊂ X × Y given by its image map x ↦ Ax (paper §2).

    Parameters
    ----------
    image:
        Callable ``image(x)`` returning a closed convex set (:mod:`monotone.operators.sets`) or a
        :class:`FiniteSet`; an empty set outside dom A.
    X, Y:
        The spaces (``Space`` or dimension).
    domain:
        Optional callable ``domain(x) -> bool``; by default ``image(x)`` is tested for emptiness.
    range:
        Optional callable returning R(A) (a set); otherwise ``range()`` raises NotImplementedError.
    """

    __array_ufunc__ = None  # so that ``ndarray + A`` defers to ``A.__radd__``

    def __init__(self, image: Callable, X, Y=None, domain: Callable | None = None,
                 range: Callable | None = None, name: str = "A"):
        if not callable(image):
            raise ValueError("Relation: image must be a callable x -> set")
        self._image_map = image
        self._X = as_space(X)
        self._Y = self._X if Y is None else as_space(Y)
        self._domain_map = domain
        self._range_map = range
        self.name = name

    # spaces ------------------------------------------------------------------------------------
    @property
    def X(self) -> Space:
        """The space the relation acts on (A ⊂ X × Y)."""
        return self._X

    @property
    def Y(self) -> Space:
        """The target space."""
        return self._Y

    # §2 objects --------------------------------------------------------------------------------
    def image(self, x):
        """Ax = {y ∈ Y : (x, y) ∈ A}."""
        x = self.X.check_vector(x, "x")
        return self._image_map(x)

    def in_domain(self, x, tol: float = 0.0) -> bool:
        """x ∈ dom(A), i.e. Ax ≠ ∅."""
        if getattr(self, "_domain_map", None) is not None:
            return bool(self._domain_map(self.X.check_vector(x, "x")))
        return not _is_empty(self.image(x))

    def range(self):
        """R(A) = ∪_x Ax, where computable."""
        if getattr(self, "_range_map", None) is not None:
            return self._range_map()
        raise NotImplementedError(
            f"{type(self).__name__}.range: the range of this relation is not computable in closed form")

    def inverse(self) -> "Relation":
        """A^{-1} = {(y, x) : (x, y) ∈ A} (its image needs solving y ∈ Ax; see InverseRelation)."""
        return InverseRelation(self)

    # arithmetic --------------------------------------------------------------------------------
    def __rmul__(self, lam):
        if isinstance(lam, Real) or (np.ndim(lam) == 0 and np.isreal(lam)):
            return ScaledRelation(self, float(lam))
        return NotImplemented

    def __neg__(self):
        return ScaledRelation(self, -1.0)

    def __add__(self, other):
        if isinstance(other, Relation):
            return RelationSum(self, other)
        if isinstance(other, (np.ndarray, list, tuple, Real)):
            f = self.Y.check_vector(other, "f")
            return RelationSum(self, Function(lambda x, f=f: f, self.X, self.Y, name="const"))
        return NotImplemented

    def __radd__(self, other):
        return self.__add__(other)

    def __sub__(self, other):
        if isinstance(other, Relation):
            return self + (-1.0) * other
        return NotImplemented

    def __repr__(self) -> str:
        return f"{type(self).__name__}({self.name}: {self.X!r} -> {self.Y!r})"


class Function(Relation):
    """An ordinary single-valued function f : X → Y as a relation with singleton images Point(f(x)).

    ``domain`` optionally restricts dom f (a callable x -> bool); otherwise dom f = X.
    """

    def __init__(self, f: Callable, X, Y=None, domain: Callable | None = None, name: str = "f"):
        if not callable(f):
            raise ValueError("Function: f must be callable")
        self.f = f
        Xs = as_space(X)
        Ys = Xs if Y is None else as_space(Y)

        def image(x):
            if domain is not None and not domain(x):
                return EmptySet(Ys.dim)
            val = np.atleast_1d(np.asarray(f(x), dtype=float)).ravel()
            if val.size != Ys.dim:
                raise ValueError(f"Function {name}: f(x) has length {val.size}, expected {Ys.dim}")
            if not np.all(np.isfinite(val)):
                raise ValueError(f"Function {name}: f(x) is not finite at x = {x}")
            return Point(val)

        super().__init__(image, Xs, Ys, domain=domain, name=name)

    def __call__(self, x):
        return self.image(x).p


class GraphRelation(Relation):
    """A relation given by a finite graph {(x_1, y_1), ..., (x_m, y_m)} ⊂ X × Y.

    Images are :class:`FiniteSet` s; the range and the inverse are computed exactly.
    ``tol`` is the tolerance used to match x against the stored x_i.
    """

    def __init__(self, pairs: Sequence, X, Y=None, tol: float = 0.0, name: str = "G"):
        Xs = as_space(X)
        Ys = Xs if Y is None else as_space(Y)
        self.pairs = [(Xs.check_vector(a, "x_i"), Ys.check_vector(b, "y_i")) for a, b in pairs]
        self.tol = float(tol)

        def image(x):
            return FiniteSet([b for a, b in self.pairs if np.linalg.norm(a - x) <= self.tol], dim=Ys.dim)

        super().__init__(image, Xs, Ys, name=name)

    def range(self) -> FiniteSet:
        return FiniteSet([b for _, b in self.pairs], dim=self.Y.dim)

    def inverse(self) -> "GraphRelation":
        return GraphRelation([(b, a) for a, b in self.pairs], self.Y, self.X, tol=self.tol, name=self.name + "^-1")


class InverseRelation(Relation):
    """A^{-1}.  Its image at y is {x : y ∈ Ax}; available when A provides ``_inverse_image``."""

    def __init__(self, A: Relation):
        self.A = A
        super().__init__(self._img, A.Y, A.X, name=f"{A.name}^-1")

    def _img(self, y):
        if hasattr(self.A, "_inverse_image"):
            return self.A._inverse_image(y)
        raise NotImplementedError(
            f"image of the inverse of {type(self.A).__name__}: needs solving y ∈ Ax, which this relation "
            "does not provide in closed form")

    def range(self):
        # R(A^{-1}) = dom(A): only available as a membership test
        raise NotImplementedError("InverseRelation.range: R(A^-1) = dom(A); use A.in_domain(x) to test membership")

    def inverse(self) -> Relation:
        return self.A


class ScaledRelation(Relation):
    """λA = {(x, λy) : (x, y) ∈ A} for real λ."""

    def __init__(self, A: Relation, lam: float):
        lam = float(lam)
        if not np.isfinite(lam):
            raise ValueError(f"lam must be a finite real number, got {lam}")
        self.A, self.lam = A, lam
        super().__init__(lambda x: set_scale(lam, A.image(x)), A.X, A.Y, name=f"{lam}*{A.name}")

    def in_domain(self, x, tol: float = 0.0) -> bool:
        return self.A.in_domain(x)

    def inverse(self) -> Relation:
        if self.lam == 0.0:
            return InverseRelation(self)
        # (λA)^{-1}(y) = A^{-1}(y/λ)
        Ainv = self.A.inverse()
        lam = self.lam
        return Relation(lambda y: Ainv.image(y / lam), self.Y, self.X, name=f"({self.name})^-1")


class RelationSum(Relation):
    """A + B = {(x, y + z) : (x, y) ∈ A, (x, z) ∈ B}; dom(A + B) = dom A ∩ dom B."""

    def __init__(self, A: Relation, B: Relation):
        if A.X.dim != B.X.dim or A.Y.dim != B.Y.dim:
            raise ValueError(f"A + B: relations act between different spaces ({A!r}, {B!r})")
        self.A, self.B = A, B
        super().__init__(lambda x: set_sum(A.image(x), B.image(x)), A.X, A.Y, name=f"({A.name} + {B.name})")


class ProductRelation(Relation):
    """A_1 × ... × A_m ⊂ (X_1 × ... × X_m) × (Y_1 × ... × Y_m): (x_i)_i ↦ ∏_i A_i x_i."""

    def __init__(self, *factors: Relation):
        if not factors or not all(isinstance(f, Relation) for f in factors):
            raise ValueError("cartesian: factors must be one or more Relation objects")
        self.factors = tuple(factors)
        X = ProductSpace(*[f.X for f in factors])
        Y = ProductSpace(*[f.Y for f in factors])

        def image(x):
            sets = [f.image(p) for f, p in zip(self.factors, X.split(x))]
            if any(_is_empty(s) for s in sets):
                return EmptySet(Y.dim)
            if any(isinstance(s, FiniteSet) for s in sets):
                import itertools

                pts = [s.points if isinstance(s, FiniteSet) else None for s in sets]
                if any(p is None for p in pts):
                    raise NotImplementedError("cartesian: mixing finite and convex images is not representable")
                return FiniteSet([np.concatenate(c) for c in itertools.product(*pts)], dim=Y.dim)
            return ProductSet(sets)

        super().__init__(image, X, Y, name=" x ".join(f.name for f in factors))

    def inverse(self) -> Relation:
        return ProductRelation(*[f.inverse() for f in self.factors])
