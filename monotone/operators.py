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

Which resolvent path each operator takes
----------------------------------------
=====================  =====================================================================
operator               resolvent (I + lam A)^{-1}
=====================  =====================================================================
Coulomb                soft thresholding (closed form, exact)
Saturation, DeadZone   piecewise linear closed form (exact)
NormalCone, Relay      projection / shifted soft thresholding (closed form, exact)
MonotoneFunction       bracketed Newton/bisection root of y + lam f(y) = x (tolerance ``tol``)
FunnelBarrier          safeguarded Newton on the cubic y(1-y²) + lam k y = x(1-y²) (|y| < 1)
Zero                   identity (exact)
Linear                 LU solve of (I + lam M) y = x, factorisation cached per lam (exact)
Nemytskii              pointwise closed form of the laws, vectorised per law object; distinct objects
                       of one built-in class are batched into one law with array parameters
Product                blockwise
Translate (A + f)      J_{lam A}(x - lam f)
Scaled (c A)           J_{(c lam) A}
Inverse (A^{-1})       Moreau: x - lam J_{A/lam}(x/lam)
Sum                    Linear(+Linear)(+f): linear solve; one nonlinear term (+f): its resolvent;
                       otherwise ``monotone.resolvent.resolve_sum`` (clarabel / splitting)
=====================  =====================================================================
``method="clarabel"`` on ScalarLaw / Nemytskii / Product delegates to
``monotone.resolvent.prox_clarabel`` (the proximal QP/SOCP of the convex potential).
"""
from __future__ import annotations

from dataclasses import dataclass, field
from numbers import Real
from typing import Any, Callable, Sequence

import numpy as np
import scipy.sparse as sp

from .relation import Relation, ScaledRelation, RelationSum, set_scale, set_sum, set_translate
from .sets import Box, ConvexSet, EmptySet, Interval, Point, ProductSet
from .errors import ConvergenceError
from .spaces import ProductSpace, Space, as_space

__all__ = [
    "ResolventResult", "MaximalMonotone", "ScalarLaw", "Coulomb", "check_lambda", "ConvergenceError",
    "Saturation", "DeadZone", "NormalCone", "Relay", "MonotoneFunction", "FunnelBarrier", "Zero",
    "Linear", "Nemytskii", "Product", "Translate", "Scaled", "Inverse", "Sum",
]

_EPS = np.finfo(float).eps
_TINY = np.finfo(float).tiny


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


def _same_space(X: Space, Y: Space) -> bool:
    """X and Y are the same weighted space (without forming dense Gram matrices)."""
    if X is Y:
        return True
    if X.dim != Y.dim or X.is_diagonal != Y.is_diagonal:
        return False
    if X.is_diagonal:
        return bool(np.array_equal(X.weights, Y.weights))
    return bool(np.array_equal(X.gram, Y.gram))


def _is_scalar(lam) -> bool:
    return isinstance(lam, Real) or (np.ndim(lam) == 0 and np.isreal(lam))


# =============================================================================================
# base classes
# =============================================================================================
class MaximalMonotone(Relation):
    """A maximal monotone operator A : X ⇉ X (Def. 2.1) on a finite-dimensional space.

    Arithmetic: ``A + B`` is the :class:`Sum` (Rockafellar, Thm 2.3, checked), ``A + f`` with a
    vector f is :class:`Translate`, ``c * A`` with c > 0 is :class:`Scaled` (other real c give a
    plain :class:`~monotone.relation.Relation`), ``A.inverse()`` is maximal monotone again.
    """

    space: Space
    name = "A"

    # -- to be provided by subclasses -----------------------------------------------------------
    def image(self, x) -> ConvexSet:
        raise NotImplementedError

    def resolve(self, x, lam) -> ResolventResult:
        raise NotImplementedError

    # -- relation interface ---------------------------------------------------------------------
    @property
    def X(self) -> Space:
        return self.space

    @property
    def Y(self) -> Space:
        return self.space

    @property
    def full_domain(self) -> bool:
        """True if dom A = X (known structurally; False means 'not known to be X')."""
        return False

    def domain_box(self) -> tuple[np.ndarray, np.ndarray] | None:
        """(lo, hi) with int dom A ⊇ the open box (lo, hi) and dom A ⊂ [lo, hi], if known."""
        if self.full_domain:
            return np.full(self.dim, -np.inf), np.full(self.dim, np.inf)
        return None

    def inverse(self) -> "MaximalMonotone":
        """A^{-1}, maximal monotone; resolvent by the Moreau identity."""
        return Inverse(self)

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
        """A°x: the element of Ax nearest to zero (Prop. 3.3, step 1)."""
        img = self.image(x)
        if isinstance(img, EmptySet):
            raise ValueError(f"{type(self).__name__}.minimal_section: x is not in dom A")
        if not self.space.is_diagonal and not img.is_singleton:
            # the sets project in the Euclidean norm, which is the norm of X only for diagonal weights
            raise NotImplementedError(f"{type(self).__name__}.minimal_section: the least-norm element of a "
                                      "non-singleton image in a non-diagonal (Gram) space is not implemented")
        return img.nearest_to_zero()

    @property
    def dim(self) -> int:
        return self.space.dim

    def _vec(self, x, name: str = "x") -> np.ndarray:
        return self.space.check_vector(x, name)

    # -- arithmetic -----------------------------------------------------------------------------
    def __add__(self, other):
        if isinstance(other, MaximalMonotone):
            return Sum(self, other)
        if isinstance(other, Relation):
            return RelationSum(self, other)
        if isinstance(other, (np.ndarray, list, tuple)) or _is_scalar(other):
            return Translate(self, other)
        return NotImplemented

    def __radd__(self, other):
        if isinstance(other, Relation):
            return RelationSum(other, self)
        return self.__add__(other)

    def __rmul__(self, lam):
        if not _is_scalar(lam):
            return NotImplemented
        lam = float(lam)
        if lam > 0:
            return Scaled(self, lam)
        return ScaledRelation(self, lam)


# =============================================================================================
# scalar laws
# =============================================================================================
class ScalarLaw(MaximalMonotone):
    """A maximal monotone graph in R x R, acting elementwise on arrays.

    Subclasses implement the vectorised private methods ``_resolvent(x, lam)`` (``lam`` may be an
    array broadcasting with ``x``), ``_bounds(v)`` (lower and upper ends of the interval F(v),
    +-inf allowed, NaN outside the domain) and may override ``_minimal(v)``, ``_range()``,
    ``domain_interval()``, ``potential(v)`` and ``inverse()``.  Scalars in, floats out; arrays
    in, arrays out.
    """

    space = Space(1, name="R")
    exact_resolvent = True
    resolvent_tol = 0.0
    name = "F"

    def _resolvent(self, x: np.ndarray, lam) -> np.ndarray:  # pragma: no cover
        raise NotImplementedError

    def _bounds(self, v: np.ndarray) -> tuple[np.ndarray, np.ndarray]:  # pragma: no cover
        raise NotImplementedError

    def _minimal(self, v: np.ndarray) -> np.ndarray:
        lo, hi = self._bounds(v)
        if np.any(np.isnan(lo)):
            raise ValueError(f"{type(self).__name__}.minimal_section: argument outside the domain "
                             f"{self._domain_str()}")
        return np.minimum(np.maximum(0.0, lo), hi)

    def domain_interval(self) -> tuple[float, float]:
        """(a, b): the interior of dom F is (a, b) and dom F ⊂ [a, b]."""
        return -np.inf, np.inf

    def _range(self) -> tuple[float, float]:
        return -np.inf, np.inf

    def _domain_str(self) -> str:
        a, b = self.domain_interval()
        return f"({a}, {b})" if (a, b) != (-np.inf, np.inf) else "R"

    @property
    def full_domain(self) -> bool:
        return self.domain_interval() == (-np.inf, np.inf)

    def domain_box(self):
        a, b = self.domain_interval()
        return np.array([a]), np.array([b])

    @staticmethod
    def _out(a, like):
        return float(a) if np.ndim(like) == 0 else a

    def resolve(self, x, lam, method: str = "closed") -> ResolventResult:
        """J_lam x = (I + lam F)^{-1} x elementwise.  ``method="clarabel"`` solves the proximal
        problem of the potential with clarabel (``monotone.resolvent.prox_clarabel``)."""
        lam = check_lambda(lam)
        if method == "clarabel":
            from .resolvent import prox_clarabel

            return prox_clarabel(self, x, lam)
        if method not in ("closed", None):
            raise ValueError(f"method must be 'closed' or 'clarabel', got {method!r}")
        xa = np.asarray(x, dtype=float)
        if not np.all(np.isfinite(xa)):
            raise ValueError(f"{type(self).__name__}.resolvent: x must be finite")
        y = self._resolvent(xa, lam)
        return ResolventResult(self._out(y, x), exact=self.exact_resolvent,
                               tol=0.0 if self.exact_resolvent else self.resolvent_tol,
                               method="closed form" if self.exact_resolvent else "scalar root")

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

    def range(self) -> Interval:
        """The closure of the range R(F) as an Interval (R(F) = dom F^{-1}, an interval;
        its end points may or may not belong to it -- test with ``inverse().in_domain``)."""
        return Interval(*self._range())

    def minimal_section(self, v):
        return self._out(self._minimal(np.asarray(v, dtype=float)), v)

    def yosida(self, x, lam):
        lam = check_lambda(lam)
        xa = np.asarray(x, dtype=float)
        return self._out((xa - self._resolvent(xa, lam)) / lam, x)

    def potential(self, v):
        """The convex potential φ with F = ∂φ (φ(0) = 0), where known in closed form."""
        raise NotImplementedError(f"{type(self).__name__}: no closed-form potential")

    def __call__(self, v):
        """The minimal section F°(v) (the value, for a single-valued law)."""
        return self.minimal_section(v)


class Coulomb(ScalarLaw):
    """Coulomb friction with optional viscous part: F(v) = level * Sgn(v) + viscous * v.

    Sgn is the set-valued sign (Sgn 0 = [-1, 1]), so F is the subdifferential of the convex
    potential level*|v| + viscous*v^2/2 and sticks exactly: the resolvent is soft thresholding,
    J_lam x = sign(x) max(|x| - lam*level, 0) / (1 + lam*viscous).
    """

    _params = ("level", "viscous")  # scalar parameters: Nemytskii batches laws of this class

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

    def _range(self):
        return (-np.inf, np.inf) if self.viscous > 0 else (-self.level, self.level)

    def potential(self, v):
        """phi(v) = level*|v| + viscous*v^2/2, with F = d(phi)."""
        v = np.asarray(v, dtype=float)
        return self._out(self.level * np.abs(v) + 0.5 * self.viscous * v * v, v)

    def inverse(self) -> ScalarLaw:
        """F^{-1}: a dead zone of width ``level`` and slope 1/viscous, or N_[-level, level] if viscous = 0."""
        if self.viscous > 0:
            if not np.isfinite(1.0 / self.viscous):
                raise ValueError(f"Coulomb.inverse: viscous={self.viscous} is too small, 1/viscous overflows")
            return DeadZone(self.level, 1.0 / self.viscous)
        return NormalCone(-self.level, self.level)

    def __repr__(self) -> str:
        return f"Coulomb(level={self.level}, viscous={self.viscous})"


class Saturation(ScalarLaw):
    """Saturation F(v) = clip(slope*v, -level, level): the derivative of the Huber potential."""

    _params = ("level", "slope")  # scalar parameters: Nemytskii batches laws of this class

    def __init__(self, level: float = 1.0, slope: float = 1.0):
        level, slope = float(level), float(slope)
        if not np.isfinite(level) or level <= 0:
            raise ValueError(f"Saturation: level must be finite and > 0, got {level}")
        if not np.isfinite(slope) or slope <= 0:
            raise ValueError(f"Saturation: slope must be finite and > 0 (slope <= 0 is not monotone or trivial), got {slope}")
        self.level, self.slope = level, slope

    def _resolvent(self, x, lam):
        lin = x / (1.0 + lam * self.slope)
        return np.where(self.slope * np.abs(lin) <= self.level, lin, x - lam * self.level * np.sign(x))

    def _bounds(self, v):
        f = np.clip(self.slope * v, -self.level, self.level)
        return f, f

    def _range(self):
        return -self.level, self.level

    def potential(self, v):
        """Huber: slope v²/2 for |v| <= level/slope, level|v| - level²/(2 slope) beyond."""
        v = np.asarray(v, dtype=float)
        a = np.abs(v)
        t = self.level / self.slope
        return self._out(np.where(a <= t, 0.5 * self.slope * v * v, self.level * a - 0.5 * self.level * t), v)

    def inverse(self) -> ScalarLaw:
        """y ↦ y/slope + N_[-level, level](y)."""
        return _ViscousNormalCone(-self.level, self.level, 1.0 / self.slope)

    def __repr__(self) -> str:
        return f"Saturation(level={self.level}, slope={self.slope})"


class DeadZone(ScalarLaw):
    """Dead zone F(v) = slope * sign(v) * max(|v| - width, 0)."""

    _params = ("width", "slope")  # scalar parameters: Nemytskii batches laws of this class

    def __init__(self, width: float, slope: float = 1.0):
        width, slope = float(width), float(slope)
        if not np.isfinite(width) or width < 0:
            raise ValueError(f"DeadZone: width must be finite and >= 0, got {width}")
        if not np.isfinite(slope) or slope <= 0:
            raise ValueError(f"DeadZone: slope must be finite and > 0, got {slope}")
        self.width, self.slope = width, slope

    def _resolvent(self, x, lam):
        a = np.abs(x)
        out = np.sign(x) * (self.width + (a - self.width) / (1.0 + lam * self.slope))
        return np.where(a <= self.width, x, out)

    def _bounds(self, v):
        f = self.slope * np.sign(v) * np.maximum(np.abs(v) - self.width, 0.0)
        return f, f

    def potential(self, v):
        v = np.asarray(v, dtype=float)
        return self._out(0.5 * self.slope * np.maximum(np.abs(v) - self.width, 0.0) ** 2, v)

    def inverse(self) -> ScalarLaw:
        """Coulomb(level=width, viscous=1/slope)."""
        return Coulomb(self.width, 1.0 / self.slope)

    def __repr__(self) -> str:
        return f"DeadZone(width={self.width}, slope={self.slope})"


class NormalCone(ScalarLaw):
    """Normal cone N_[lo,hi] of the interval [lo, hi] (a proper domain).

    N(v) = {0} inside, (-inf, 0] at lo, [0, inf) at hi, R if lo = hi, empty outside [lo, hi].
    N = ∂(indicator of [lo, hi]); the resolvent is the projection J_lam x = clip(x, lo, hi).
    The inverse is the :class:`Relay` (lo, hi).
    """

    _params = ("lo", "hi")  # scalar parameters: Nemytskii batches laws of this class

    viscous = 0.0

    def __init__(self, lo: float = 0.0, hi: float = np.inf):
        lo, hi = float(lo), float(hi)
        if np.isnan(lo) or np.isnan(hi) or lo > hi or lo == np.inf or hi == -np.inf:
            raise ValueError(f"NormalCone: need lo <= hi describing a nonempty interval, got lo={lo}, hi={hi}")
        self.lo, self.hi = lo, hi

    def _resolvent(self, x, lam):
        return np.clip(x / (1.0 + lam * self.viscous), self.lo, self.hi)

    def _bounds(self, v):
        base = self.viscous * v
        inside = (v >= self.lo) & (v <= self.hi)
        lo = np.where(v > self.lo, base, -np.inf)
        hi = np.where(v < self.hi, base, np.inf)
        lo = np.where(inside, lo, np.nan)
        hi = np.where(inside, hi, np.nan)
        return lo, hi

    def domain_interval(self):
        return self.lo, self.hi

    def _range(self):
        if self.lo == self.hi:
            return -np.inf, np.inf
        lo = -np.inf if (np.isfinite(self.lo) or self.viscous > 0) else 0.0
        hi = np.inf if (np.isfinite(self.hi) or self.viscous > 0) else 0.0
        return lo, hi

    def potential(self, v):
        v = np.asarray(v, dtype=float)
        inside = (v >= self.lo) & (v <= self.hi)
        return self._out(np.where(inside, 0.5 * self.viscous * v * v, np.inf), v)

    def inverse(self) -> ScalarLaw:
        return Relay(self.lo, self.hi)

    def __repr__(self) -> str:
        return f"NormalCone(lo={self.lo}, hi={self.hi})"


class _ViscousNormalCone(NormalCone):
    """N_[lo,hi] + viscous*I (viscous > 0): the inverse of a Saturation.  Resolvent
    clip(x / (1 + lam viscous), lo, hi) (N is a cone, so lam N = N)."""

    _params = ("lo", "hi", "viscous")  # scalar parameters: Nemytskii batches laws of this class

    def __init__(self, lo: float, hi: float, viscous: float):
        super().__init__(lo, hi)
        viscous = float(viscous)
        if not np.isfinite(viscous) or viscous <= 0:
            raise ValueError(f"viscous must be finite and > 0, got {viscous}")
        self.viscous = viscous

    def inverse(self) -> ScalarLaw:
        c, lo, hi = self.viscous, self.lo, self.hi
        if lo == -hi and np.isfinite(hi) and hi > 0:
            return Saturation(hi, 1.0 / c)
        return MonotoneFunction(lambda y: np.clip(y / c, lo, hi), lipschitz=1.0 / c)

    def __repr__(self) -> str:
        return f"NormalCone(lo={self.lo}, hi={self.hi}) + {self.viscous}*I"


class Relay(ScalarLaw):
    """Relay F(v) = hi for v > 0, lo for v < 0, [lo, hi] at v = 0 (lo <= hi; infinite ends allowed,
    which make F(v) empty on that side).  F = ∂σ with σ(v) = hi·max(v, 0) + lo·min(v, 0), the
    support function of [lo, hi]; F^{-1} = N_[lo, hi].  Coulomb(level=a) is Relay(-a, a)."""

    _params = ("lo", "hi")  # scalar parameters: Nemytskii batches laws of this class

    def __init__(self, lo: float = -1.0, hi: float = 1.0):
        lo, hi = float(lo), float(hi)
        if np.isnan(lo) or np.isnan(hi) or lo > hi or lo == np.inf or hi == -np.inf:
            raise ValueError(f"Relay: need lo <= hi describing a nonempty interval, got lo={lo}, hi={hi}")
        self.lo, self.hi = lo, hi

    def _resolvent(self, x, lam):
        with np.errstate(invalid="ignore"):
            up = x - lam * self.hi
            dn = x - lam * self.lo
        return np.where(up > 0, up, np.where(dn < 0, dn, 0.0))

    def _bounds(self, v):
        lo = np.where(v > 0, self.hi, self.lo)
        hi = np.where(v < 0, self.lo, self.hi)
        bad = ((v > 0) & ~np.isfinite(self.hi)) | ((v < 0) & ~np.isfinite(self.lo))
        return np.where(bad, np.nan, lo), np.where(bad, np.nan, hi)

    def domain_interval(self):
        a = np.where(np.isfinite(self.lo), -np.inf, 0.0)
        b = np.where(np.isfinite(self.hi), np.inf, 0.0)
        return (float(a), float(b)) if np.ndim(a) == 0 else (a, b)

    def _range(self):
        return self.lo, self.hi

    def potential(self, v):
        v = np.asarray(v, dtype=float)
        with np.errstate(invalid="ignore"):
            p = np.where(v > 0, self.hi * v, np.where(v < 0, self.lo * v, 0.0))
        return self._out(p, v)

    def inverse(self) -> ScalarLaw:
        return NormalCone(self.lo, self.hi)

    def __repr__(self) -> str:
        return f"Relay(lo={self.lo}, hi={self.hi})"


def _newton_bracket_root(g: Callable, a: np.ndarray, b: np.ndarray, xtol: np.ndarray, maxit: int, what: str):
    """Root of g(y) = y + lam f(y) - x (f nondecreasing, so g increases with slope >= 1) on brackets
    g(a) <= 0 <= g(b): Newton steps with a forward-difference slope (clamped to >= 1), kept inside the
    bracket, and a bisection step every third iteration wherever |g| has not halved since the previous
    checkpoint (so |g| decreases geometrically or the bracket shrinks).  Stops when |g(y)| <= xtol, which certifies |y - y*| <= xtol because the
    slope of g is >= 1, or when the bracket is narrower than xtol.  Returns (root, iterations)."""
    a = a.astype(float).copy()
    b = b.astype(float).copy()
    every = slice(None)
    ga, gb = g(a, every), g(b, every)
    # a bracket end off by rounding (|g| <= xtol: already a root to tolerance, e.g. f(0) = 1e-17
    # for tiny x) is accepted; it is picked below as the better end and is done at once
    if np.any(ga > xtol) or np.any(gb < -xtol) or np.any(np.isnan(ga)) or np.any(np.isnan(gb)):
        raise ConvergenceError(f"{what}: root not bracketed (function not monotone or not finite)")
    pick_a = np.abs(ga) <= np.abs(gb)
    y = np.where(pick_a, a, b)
    gy = np.where(pick_a, ga, gb)
    gref = np.abs(gy)  # residual at the last checkpoint (every 3rd iteration)
    active = np.flatnonzero(~((np.abs(gy) <= xtol) | (b - a <= xtol)))
    it = 0
    while active.size and it < maxit:
        Y, GY, A, B = y[active], gy[active], a[active], b[active]
        h = 1e-7 * (1.0 + np.abs(Y))
        d = np.maximum((g(Y + h, active) - GY) / h, 1.0)
        yn = Y - GY / d
        mid = 0.5 * (A + B)
        yn = np.where(np.isfinite(yn) & (yn > A) & (yn < B), yn, mid)
        if it % 3 == 2:  # safeguard: bisect where the residual did not halve since the last checkpoint
            slow = np.abs(GY) > 0.5 * gref[active]
            yn = np.where(slow, mid, yn)
            gref[active] = np.abs(GY)
        gn = g(yn, active)
        if np.any(np.isnan(gn)):
            raise ConvergenceError(f"{what}: function value NaN during root finding")
        a[active] = np.where(gn <= 0, yn, A)
        b[active] = np.where(gn >= 0, yn, B)
        y[active], gy[active] = yn, gn
        it += 1
        done = (np.abs(gn) <= xtol[active]) | (b[active] - a[active] <= xtol[active])
        active = active[~done]
    if active.size:
        raise ConvergenceError(f"{what}: residual {np.max(np.abs(gy[active])):.3e} above tolerance after {maxit} "
                               "iterations")
    return np.where(np.abs(gy) <= xtol, y, 0.5 * (a + b)), it


class MonotoneFunction(ScalarLaw):
    """The maximal monotone graph of a continuous nondecreasing function f : R -> R.

    Monotonicity is verified on a sample grid at construction (``sample``, default: 4001 points
    in [-10, 10] plus ±10^-8 ... ±10^8); a decrease raises ``ValueError`` naming the two sample
    points.  Continuity cannot be verified on a sample and is the caller's promise.  If
    ``lipschitz`` is given, the Lipschitz bound is verified on the sample too.

    Resolvent: the unique root of y + lam f(y) = x, bracketed by [x - lam f(x), x] (or the
    reverse) and located by Newton steps (forward-difference slope) safeguarded by the bracket and
    bisection, to |y - y*| <= tol (1 + |x|) -- certified by |y + lam f(y) - x| <= tol (1 + |x|),
    since the slope of y + lam f(y) is >= 1 (``exact=False``, ``tol`` reported).
    """

    exact_resolvent = False

    def __init__(self, f: Callable, sample: Sequence[float] | None = None, lipschitz: float | None = None,
                 tol: float = 1e-13, name: str | None = None):
        if not callable(f):
            raise ValueError("MonotoneFunction: f must be callable")
        tol = float(tol)
        if not (0 < tol < 1):
            raise ValueError(f"MonotoneFunction: tol must be in (0, 1), got {tol}")
        self.f = f
        self.resolvent_tol = tol
        self.name = name or getattr(f, "__name__", "f")
        if sample is None:
            s = np.logspace(-8, 8, 161)
            grid = np.unique(np.concatenate([np.linspace(-10, 10, 4001), s, -s, [0.0]]))
        else:
            grid = np.unique(np.asarray(sample, dtype=float).ravel())
            if grid.size < 2 or not np.all(np.isfinite(grid)):
                raise ValueError("MonotoneFunction: sample must contain at least two finite points")
        with np.errstate(over="ignore", invalid="ignore"):
            vals = self._eval(grid)
        if sample is None:  # drop default sample points where f overflows far out (e.g. exp)
            keep = np.isfinite(vals) | (np.abs(grid) <= 10) | np.isnan(vals)
            grid, vals = grid[keep], vals[keep]
        if not np.all(np.isfinite(vals)):
            i = int(np.argmax(~np.isfinite(vals)))
            raise ValueError(f"MonotoneFunction: f must be finite on R, but f({grid[i]}) = {vals[i]}")
        d = np.diff(vals)
        slack = 16 * _EPS * (np.abs(vals[:-1]) + np.abs(vals[1:]))
        bad = d < -slack
        if np.any(bad):
            cand = np.flatnonzero(bad)
            i = int(cand[np.argmin(np.abs(grid[cand]) + np.abs(grid[cand + 1]))])  # the one nearest 0
            raise ValueError(f"MonotoneFunction: f is not nondecreasing: f decreases between v={grid[i]:.6g} "
                             f"and v={grid[i + 1]:.6g} (f = {vals[i]:.6g} > {vals[i + 1]:.6g})")
        if lipschitz is not None:
            L = float(lipschitz)
            if not np.isfinite(L) or L <= 0:
                raise ValueError(f"MonotoneFunction: lipschitz must be finite and > 0, got {lipschitz}")
            ratio = d / np.diff(grid)
            badL = ratio > L * (1 + 1e-9) + slack / np.diff(grid)
            if np.any(badL):
                i = int(np.argmax(badL))
                raise ValueError(f"MonotoneFunction: lipschitz={L} violated between v={grid[i]:.6g} and "
                                 f"v={grid[i + 1]:.6g} (slope {ratio[i]:.6g})")
            self.lipschitz = L
        else:
            self.lipschitz = None
        self._sample = grid

    def _eval(self, v) -> np.ndarray:
        v = np.asarray(v, dtype=float)
        try:
            out = np.asarray(self.f(v), dtype=float)
            if out.shape != v.shape:
                raise ValueError
        except Exception:
            out = np.vectorize(lambda t: float(self.f(float(t))), otypes=[float])(v)
        return out

    def _bounds(self, v):
        fv = self._eval(v)
        if not np.all(np.isfinite(fv)):
            raise ValueError(f"MonotoneFunction {self.name}: f is not finite at some argument")
        return fv, fv

    def _resolvent(self, x, lam):
        x = np.asarray(x, dtype=float)
        xb, lb = np.broadcast_arrays(x, np.asarray(lam, dtype=float))
        shape = xb.shape
        xf, lf = xb.ravel().copy(), lb.ravel().copy()
        fx = self._eval(xf)
        if not np.all(np.isfinite(fx)):
            raise ValueError(f"MonotoneFunction {self.name}: f(x) not finite")
        other = xf - lf * fx
        a = np.minimum(xf, other)
        b = np.maximum(xf, other)

        def g(y, idx):
            return y + lf[idx] * self._eval(y) - xf[idx]

        y, _ = _newton_bracket_root(g, a, b, self.resolvent_tol * (1 + np.abs(xf)), 400,
                             f"MonotoneFunction({self.name}).resolvent")
        return y.reshape(shape)

    def inverse(self) -> ScalarLaw:
        """f^{-1} as a maximal monotone graph (image by bisection, resolvent by Moreau)."""
        return _InverseFunction(self)

    def _range(self):
        lo = float(self._eval(np.array([-1e300]))[0])
        hi = float(self._eval(np.array([1e300]))[0])
        return lo, hi

    def __repr__(self) -> str:
        return f"MonotoneFunction({self.name})"


class _InverseFunction(ScalarLaw):
    """The inverse graph of a MonotoneFunction: F^{-1}(y) = {v : f(v) = y} (an interval, empty if
    y is outside the range).  Image end points by bisection (to ``tol``); resolvent by Moreau.
    Floating-point caveat: an end of the range that f only approaches asymptotically but reaches
    in floating point (e.g. 2y/(k + hypot(k, 2y)) = 1.0 for y > 1e16) is reported as attained."""

    exact_resolvent = False

    def __init__(self, F: MonotoneFunction):
        self.F = F
        self.resolvent_tol = F.resolvent_tol
        self.name = f"{F.name}^-1"

    def _resolvent(self, x, lam):
        # Moreau: J_{lam F^-1}(x) = x - lam J_{F/lam}(x/lam)
        return x - lam * self.F._resolvent(x / lam, 1.0 / np.asarray(lam, dtype=float))

    def _edge(self, y, lower: bool):
        """lower: inf{v : f(v) >= y}; upper: sup{v : f(v) <= y}; NaN if y is outside the range.
        Vectorised bracket expansion (doubling) and bisection to ``tol``."""
        f = self.F._eval
        y = np.asarray(y, dtype=float)
        shape = y.shape
        y = y.ravel()
        a, b = -np.ones_like(y), np.ones_like(y)
        for _ in range(1100):  # 2^1024 overflows: the loop ends by then
            ma = (f(a) >= y) & (a > -1e300)
            mb = (f(b) <= y) & (b < 1e300)
            if not (ma.any() or mb.any()):
                break
            a = np.where(ma, 2 * a, a)
            b = np.where(mb, 2 * b, b)
        fa, fb = f(a), f(b)
        out = np.full(y.shape, np.nan)
        inside = (fa <= y) & (fb >= y)
        if lower:
            unb = inside & (fa >= y)  # f >= y as far as floats reach: the preimage is unbounded below
        else:
            unb = inside & (fb <= y)
        out[unb] = -np.inf if lower else np.inf
        idx = np.flatnonzero(inside & ~unb)
        A, B, Y = a[idx], b[idx], y[idx]
        for _ in range(2200):
            m = 0.5 * (A + B)
            act = (B - A > self.resolvent_tol * (1 + np.abs(m))) & (m != A) & (m != B)
            if not act.any():
                break
            fm = f(m[act])
            go_left = (fm >= Y[act]) if lower else (fm > Y[act])
            A[act] = np.where(go_left, A[act], m[act])
            B[act] = np.where(go_left, m[act], B[act])
        out[idx] = B if lower else A
        return out.reshape(shape)

    def _bounds(self, y):
        y = np.asarray(y, dtype=float)
        lo, hi = self._edge(y, True), self._edge(y, False)
        # y in the range iff some v has f(v) = y (continuity): check the located edge
        fv = self.F._eval(np.where(np.isnan(lo), 0.0, lo))
        miss = np.isnan(lo) | np.isnan(hi) | (np.abs(fv - y) > 1e-8 * (1 + np.abs(y)))
        lo2 = np.where(miss, np.nan, np.minimum(lo, hi))
        hi2 = np.where(miss, np.nan, np.maximum(lo, hi))
        return lo2, hi2

    def domain_interval(self):
        return self.F._range()

    def inverse(self) -> ScalarLaw:
        return self.F

    def __repr__(self) -> str:
        return f"MonotoneFunction({self.F.name}).inverse()"


class FunnelBarrier(ScalarLaw):
    """The funnel barrier F(e) = k e / (1 - e²) on (-1, 1), k > 0 (paper §4, the gain of (FC)).

    F is the derivative of the convex barrier φ(e) = -(k/2) log(1 - e²), hence maximal monotone
    with the open domain (-1, 1); F(e) is empty for |e| >= 1.  Resolvent: the unique root in
    (-1, 1) of y(1 - y²) + lam k y = x(1 - y²), found by Newton's method safeguarded by the
    bracket 0 <= |y| <= min(|x|, 1); the result always satisfies |y| < 1 (for huge |x| it is the
    largest float below 1 in magnitude).
    """

    _params = ("k",)  # scalar parameters: Nemytskii batches laws of this class

    exact_resolvent = False
    resolvent_tol = 8 * _EPS

    def __init__(self, k: float = 1.0):
        k = float(k)
        if not np.isfinite(k) or k <= 0:
            raise ValueError(f"FunnelBarrier: k must be finite and > 0, got {k}")
        self.k = k

    def _resolvent(self, x, lam):
        x = np.asarray(x, dtype=float)
        xb, lb = np.broadcast_arrays(x, np.asarray(lam, dtype=float))
        s = np.sign(xb)
        X = np.abs(xb).astype(float)
        c = (lb * self.k).astype(float).ravel()
        X = X.ravel()
        lo = np.zeros_like(X)
        hi = np.minimum(X, 1.0)
        # start from the linearisation at 0, y (1 + c) = X, inside the bracket
        y = np.minimum(X / (1.0 + c), 0.5 * (1.0 + hi) * hi)
        idx = np.arange(X.size)
        for _ in range(200):
            if idx.size == 0:
                break
            yy, XX, cc = y[idx], X[idx], c[idx]
            # p(y) = (1 - y²)(y - X) + c y: increasing on [0, min(X, 1)], p(0) = -X <= 0 < p(min(X, 1))
            py = (1 - yy) * (1 + yy) * (yy - XX) + cc * yy
            dp = -2 * yy * (yy - XX) + (1 - yy) * (1 + yy) + cc
            L = np.where(py <= 0, yy, lo[idx])
            H = np.where(py >= 0, yy, hi[idx])
            lo[idx], hi[idx] = L, H
            step = py / dp
            yn = yy - step
            conv = (np.abs(step) <= 2 * _EPS * yy) | (py == 0) | (H - L <= 2 * _EPS * H + _TINY)
            bad = ~conv & (~np.isfinite(yn) | (yn <= L) | (yn >= H))
            y[idx] = np.where(bad, 0.5 * (L + H), np.clip(yn, L, H))
            idx = idx[~conv]
        else:  # pragma: no cover - Newton+bisection on a 1-d bracket always terminates
            raise ConvergenceError("FunnelBarrier.resolvent: Newton iteration did not converge")
        y = y.reshape(xb.shape)
        y = np.minimum(y, np.nextafter(1.0, 0.0))
        return (s * y).reshape(xb.shape)

    def _bounds(self, v):
        inside = np.abs(v) < 1
        with np.errstate(divide="ignore", invalid="ignore"):
            f = np.where(inside, self.k * v / ((1 - v) * (1 + v)), np.nan)
        return f, f

    def domain_interval(self):
        return -1.0, 1.0

    def potential(self, v):
        """φ(e) = -(k/2) log(1 - e²), +inf for |e| >= 1."""
        v = np.asarray(v, dtype=float)
        inside = np.abs(v) < 1
        with np.errstate(divide="ignore", invalid="ignore"):
            p = np.where(inside, -0.5 * self.k * np.log1p(-np.where(inside, v * v, 0.0)), np.inf)
        return self._out(p, v)

    def inverse(self) -> ScalarLaw:
        """F^{-1}(y) = 2y / (k + sqrt(k² + 4y²)) (the root of y e² + k e - y = 0 in (-1, 1))."""
        k = self.k
        return MonotoneFunction(lambda y: 2 * y / (k + np.hypot(k, 2 * y)), lipschitz=1.0 / k,
                                name=f"FunnelBarrier({k})^-1")

    def __repr__(self) -> str:
        return f"FunnelBarrier(k={self.k})"


class Zero(ScalarLaw):
    """The zero operator on X (dom = X, A x = {0}, resolvent = identity); with X = 1 (default) it is
    also the scalar zero law, usable in :class:`Nemytskii`."""

    def __init__(self, X: Space | int = 1):
        self.space = as_space(X)

    def _resolvent(self, x, lam):
        return np.array(x, dtype=float, copy=True) + 0.0 * np.asarray(lam)

    def _bounds(self, v):
        z = np.zeros_like(np.asarray(v, dtype=float))
        return z, z

    def _range(self):
        return 0.0, 0.0

    def image(self, x) -> ConvexSet:
        if self.space.dim == 1:
            return super().image(x)
        self._vec(x)
        return Point(np.zeros(self.space.dim))

    def domain_box(self):
        return np.full(self.dim, -np.inf), np.full(self.dim, np.inf)

    def potential(self, v):
        v = np.asarray(v, dtype=float)
        return self._out(np.zeros_like(v), v)

    def inverse(self) -> MaximalMonotone:
        if self.space.dim == 1:
            return NormalCone(0.0, 0.0)
        return Inverse(self)

    def _inverse_image(self, y):
        y = self._vec(y, "y")
        if np.any(y != 0):
            return EmptySet(self.dim)
        return Box(np.full(self.dim, -np.inf), np.full(self.dim, np.inf))

    def __repr__(self) -> str:
        return f"Zero({self.space!r})"


# =============================================================================================
# linear operators
# =============================================================================================
class Linear(MaximalMonotone):
    """A linear operator x ↦ M x on the space X (M dense or scipy.sparse).

    Monotone in X iff the symmetric part of W M is positive semidefinite (W the Gram matrix);
    skew-adjoint iff W M is antisymmetric.  Used as a maximal monotone operator (``resolve``, or
    as a term of :class:`Sum`), monotonicity is checked once and a ``ValueError`` raised if it
    fails.  The check: the symmetric part S = (WM + (WM)^T)/2 is zero (skew), or diagonally
    dominant with nonnegative diagonal (Gershgorin), or its least eigenvalue is >= -tol ||WM||
    (dense ``eigvalsh`` for n <= 3000; beyond, a Lanczos estimate ``eigsh(which='SA', tol=1e-4)`` of
    the least eigenvalue -- a Ritz value, so never below the true one).

    The resolvent solves (I + lam M) y = x by LU (``splu`` / ``lu_factor``), factorisation cached
    per lam; ``exact=True``.
    """

    _CACHE = 8

    def __init__(self, X: Space | int, M, name: str = "M", tol: float = 1e-10):
        self.space = as_space(X)
        n = self.space.dim
        if sp.issparse(M):
            M = sp.csr_matrix(M, dtype=float)
            ok = np.all(np.isfinite(M.data))
        else:
            M = np.array(M, dtype=float)
            if M.ndim == 0 and n == 1:
                M = M.reshape(1, 1)
            ok = np.all(np.isfinite(M))
        if M.shape != (n, n):
            raise ValueError(f"Linear: M must have shape ({n}, {n}) to act on {self.space!r}, got {M.shape}")
        if not ok:
            raise ValueError("Linear: M must be finite")
        self.matrix = M
        self.name = name
        self.tol = float(tol)
        self._factors: dict[float, Any] = {}
        self._monotone_checked = False

    @property
    def is_sparse(self) -> bool:
        return sp.issparse(self.matrix)

    @property
    def full_domain(self) -> bool:
        return True

    def apply(self, x) -> np.ndarray:
        """M x."""
        return np.asarray(self.matrix @ self._vec(x), dtype=float).ravel()

    def image(self, x) -> ConvexSet:
        return Point(self.apply(x))

    def in_domain(self, x, tol: float = 0.0) -> bool:
        self._vec(x)
        return True

    def minimal_section(self, x):
        return self.apply(x)

    def _wm(self):
        X = self.space
        M = self.matrix
        if X.is_diagonal:
            return (sp.diags(X.weights) @ M).tocsr() if self.is_sparse else X.weights[:, None] * M
        W = X.gram_matrix()
        return W @ (M.toarray() if self.is_sparse else M)

    def symmetric_part(self):
        """S = (W M + (W M)^T) / 2: ⟨x, M x⟩_X = x^T S x."""
        A = self._wm()
        return (A + A.T) * 0.5

    def adjoint(self) -> "Linear":
        """M* = W^{-1} M^T W, the adjoint in the inner product of X."""
        X = self.space
        M = self.matrix
        if X.is_diagonal:
            if self.is_sparse:
                Ms = (sp.diags(1.0 / X.weights) @ M.T @ sp.diags(X.weights)).tocsr()
            else:
                Ms = (M.T * X.weights[None, :]) / X.weights[:, None]
        else:
            Md = M.toarray() if self.is_sparse else M
            Ms = X.inv_riesz(Md.T @ X.gram_matrix())
        return Linear(X, Ms, name=f"{self.name}*")

    @staticmethod
    def _norm(A) -> float:
        return float(sp.linalg.norm(A)) if sp.issparse(A) else float(np.linalg.norm(A))

    def is_skew(self, tol: float | None = None) -> bool:
        """||sym(W M)||_F <= tol ||W M||_F: M is skew-adjoint in X (⟨x, My⟩ = -⟨Mx, y⟩)."""
        tol = self.tol if tol is None else float(tol)
        A = self._wm()
        nA = self._norm(A)
        return bool(self._norm((A + A.T) * 0.5) <= tol * max(nA, np.finfo(float).tiny))

    def min_symmetric_eigenvalue(self) -> float:
        """The least eigenvalue of sym(W M) (Lanczos for large sparse M)."""
        S = self.symmetric_part()
        n = self.dim
        if sp.issparse(S) and n > 3000:
            from scipy.sparse.linalg import ArpackNoConvergence, eigsh

            try:  # a Ritz value is >= the least eigenvalue; relative accuracy 1e-4 suffices for the sign test
                return float(eigsh(S.tocsc(), k=1, which="SA", tol=1e-4, maxiter=20 * n,
                                   return_eigenvectors=False)[0])
            except ArpackNoConvergence as exc:  # pragma: no cover
                raise ValueError(f"Linear: could not verify monotonicity (Lanczos did not converge: {exc})") from None
        Sd = S.toarray() if sp.issparse(S) else S
        return float(np.linalg.eigvalsh(Sd)[0])

    def is_monotone(self, tol: float | None = None) -> bool:
        """⟨x, M x⟩_X >= 0 for all x, i.e. sym(W M) PSD (to tol relative to ||W M||)."""
        tol = self.tol if tol is None else float(tol)
        if self.is_skew(tol):
            return True
        S = self.symmetric_part()
        if sp.issparse(S):
            d = S.diagonal()
            off = np.asarray(abs(S).sum(axis=1)).ravel() - np.abs(d)
        else:
            d = np.diag(S)
            off = np.abs(S).sum(axis=1) - np.abs(d)
        if np.all(d >= off):
            return True
        return self.min_symmetric_eigenvalue() >= -tol * self._norm(self._wm())

    def require_monotone(self) -> None:
        """Raise ValueError unless M is monotone in X (checked once, cached)."""
        if self._monotone_checked:
            return
        if not self.is_monotone():
            lmin = self.min_symmetric_eigenvalue()
            raise ValueError(f"Linear {self.name}: not monotone in {self.space!r}: the symmetric part of W M has "
                             f"eigenvalue {lmin:.6g} < 0, so it is not a maximal monotone operator")
        self._monotone_checked = True

    def _factor(self, lam: float):
        f = self._factors.get(lam)
        if f is None:
            n = self.dim
            if self.is_sparse:
                from scipy.sparse.linalg import splu

                lu = splu((sp.identity(n, format="csc") + lam * self.matrix).tocsc())
                f = lu.solve
            else:
                from scipy.linalg import lu_factor, lu_solve

                lu = lu_factor(np.eye(n) + lam * self.matrix)
                f = lambda b, lu=lu: lu_solve(lu, b)
            if len(self._factors) >= self._CACHE:
                self._factors.pop(next(iter(self._factors)))
            self._factors[lam] = f
        return f

    def resolve(self, x, lam, method: str | None = None) -> ResolventResult:
        """(I + lam M)^{-1} x by a cached LU factorisation (``method``: None, 'closed' or 'lu')."""
        lam = check_lambda(lam)
        if method not in (None, "closed", "exact", "lu"):
            raise ValueError(f"Linear.resolve: method must be None or 'lu', got {method!r}")
        x = self._vec(x)
        self.require_monotone()
        y = self._factor(lam)(x)
        return ResolventResult(np.asarray(y, dtype=float), exact=True, tol=0.0, method="linear solve (LU)")

    def __add__(self, other):
        return super().__add__(other)

    def __repr__(self) -> str:
        kind = "sparse" if self.is_sparse else "dense"
        return f"Linear({self.name}, {kind} {self.dim}x{self.dim} on {self.space!r})"


# =============================================================================================
# Nemytskii relations
# =============================================================================================
class Nemytskii(MaximalMonotone):
    """The pointwise (Nemytskii) relation (B x)_i = F_i(s_i x_i) of eq. (3.1), Prop. 3.3.

    ``laws`` is one ScalarLaw for all entries or a list with one law per entry (position-dependent
    laws); ``scale`` the positive factors s_i (default 1).  X must be a diagonal Space, where B is
    monotone because it is pointwise: ⟨x - x', Bx - Bx'⟩ = Σ w_i (x_i - x'_i)(F_i(s_i x_i) - F_i(s_i x'_i)) >= 0.
    The image is a Box, the resolvent is pointwise, J_lam(x)_i = J^{F_i}_{lam s_i}(s_i x_i) / s_i,
    vectorised by grouping entries that share a law object, and the minimal section is the
    minimal-magnitude selector min{max{0, a_i}, b_i} of Prop. 3.3, step 1.

    The laws' parameters are read at construction (distinct objects of a built-in class are
    batched into array-parameter copies): build a new Nemytskii after changing a law.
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
        # vectorise: entries sharing a law object form a group; distinct objects of one parametrised
        # class are merged into one "batched" law whose parameters are arrays (the closed forms
        # broadcast elementwise)
        keys: dict[Any, list[int]] = {}
        for i, law in enumerate(laws):
            t = type(law)
            keys.setdefault(t if "_params" in t.__dict__ else id(law), []).append(i)
        self._groups = []
        for key, idx in keys.items():
            idx = np.array(idx)
            if isinstance(key, int):
                self._groups.append((laws[idx[0]], idx))
                continue
            members = [laws[i] for i in idx]
            first = members[0]
            if all(m is first for m in members):
                self._groups.append((first, idx))
                continue
            batched = object.__new__(key)
            for p in key._params:
                setattr(batched, p, np.array([getattr(m, p) for m in members], dtype=float))
            self._groups.append((batched, idx))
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
        return all(law.exact_resolvent for law, _ in self._groups)

    def bounds(self, x) -> tuple[np.ndarray, np.ndarray]:
        """(a, b) with (Bx)_i = [a_i, b_i]; NaN outside dom B."""
        x = self._vec(x)
        u = self.scale * x
        lo, hi = np.empty(self.dim), np.empty(self.dim)
        for law, idx in self._groups:
            uu = u[idx] if self._unit else self._snap(law, u[idx])
            lo[idx], hi[idx] = law._bounds(uu)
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
            closed = ~np.isnan(law._bounds(e)[0])  # is the end point in dom F?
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
        for ix in self._law_index().values():
            lo[ix], hi[ix] = self.laws[ix[0]]._range()
        return Box(lo, hi)

    def _law_index(self) -> dict[int, list[int]]:
        by_id: dict[int, list[int]] = {}
        for i, law in enumerate(self.laws):
            by_id.setdefault(id(law), []).append(i)
        return by_id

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
        the proximal problem of the potential (``monotone.resolvent.prox_clarabel``)."""
        lam = check_lambda(lam)
        x = self._vec(x)
        if method == "clarabel":
            from .resolvent import prox_clarabel

            return prox_clarabel(self, x, lam)
        if method not in ("closed", None):
            raise ValueError(f"method must be 'closed' or 'clarabel', got {method!r}")
        y = np.empty(self.dim)
        tol = 0.0
        for law, idx in self._groups:
            if self._unit:
                y[idx] = law._resolvent(x[idx], lam)
            else:
                s = self.scale[idx]
                y[idx] = law._resolvent(s * x[idx], lam * s) / s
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
            return Nemytskii(self.space, [law.inverse() for law in self.laws], name=f"{self.name}^-1")
        return Inverse(self)

    def _inverse_image(self, y):
        # x_i ∈ (1/s_i) F_i^{-1}(y_i)
        y = self._vec(y, "y")
        lo, hi = np.empty(self.dim), np.empty(self.dim)
        for ix in self._law_index().values():
            idx = np.array(ix)
            lo[idx], hi[idx] = self.laws[ix[0]].inverse()._bounds(y[idx])
        if np.any(np.isnan(lo)):
            return EmptySet(self.dim)
        return Box(lo / self.scale, hi / self.scale)

    def __repr__(self) -> str:
        kinds = sorted({type(l).__name__ for l, _ in self._groups})
        return f"Nemytskii({self.name}, {len({id(l) for l in self.laws})} law object(s) [{', '.join(kinds)}] on {self.space!r})"


# =============================================================================================
# combinations
# =============================================================================================
class Product(MaximalMonotone):
    """The Cartesian product A_1 × ... × A_m on X_1 × ... × X_m (maximal monotone, blockwise)."""

    def __init__(self, *factors: MaximalMonotone, name: str = "P"):
        if len(factors) == 1 and isinstance(factors[0], (list, tuple)):
            factors = tuple(factors[0])
        if not factors or not all(isinstance(f, MaximalMonotone) for f in factors):
            raise ValueError("Product: factors must be one or more MaximalMonotone operators")
        self.factors = tuple(factors)
        self.space = ProductSpace(*[f.space for f in factors])
        self.name = name

    @property
    def full_domain(self) -> bool:
        return all(f.full_domain for f in self.factors)

    def domain_box(self):
        boxes = [f.domain_box() for f in self.factors]
        if any(b is None for b in boxes):
            return None
        return np.concatenate([b[0] for b in boxes]), np.concatenate([b[1] for b in boxes])

    def image(self, x) -> ConvexSet:
        parts = self.space.split(self._vec(x))
        sets = [f.image(p) for f, p in zip(self.factors, parts)]
        if any(isinstance(s, EmptySet) for s in sets):
            return EmptySet(self.dim)
        return ProductSet(sets)

    def in_domain(self, x, tol: float = 0.0) -> bool:
        return all(f.in_domain(p) for f, p in zip(self.factors, self.space.split(self._vec(x))))

    def minimal_section(self, x):
        return np.concatenate([np.atleast_1d(f.minimal_section(p)) for f, p in
                               zip(self.factors, self.space.split(self._vec(x)))])

    def resolve(self, x, lam, method: str = "closed") -> ResolventResult:
        lam = check_lambda(lam)
        x = self._vec(x)
        if method == "clarabel":
            from .resolvent import prox_clarabel

            return prox_clarabel(self, x, lam)
        rs = [f.resolve(p, lam) for f, p in zip(self.factors, self.space.split(x))]
        y = np.concatenate([np.atleast_1d(np.asarray(r.value, dtype=float)) for r in rs])
        exact = all(r.exact for r in rs)
        return ResolventResult(y, exact=exact, tol=max(r.tol for r in rs), method="blockwise",
                               iterations=max(r.iterations for r in rs), info={"blocks": rs})

    def inverse(self) -> "Product":
        return Product(*[f.inverse() for f in self.factors])

    def range(self) -> ProductSet:
        """R(A_1) × ... × R(A_m) (closures, where the factors can compute theirs)."""
        return ProductSet([f.range() for f in self.factors])

    def __repr__(self) -> str:
        return "Product(" + ", ".join(repr(f) for f in self.factors) + ")"


class _SameDomain(MaximalMonotone):
    """Base of operators built from one operator ``self.operator`` with the same domain
    (Translate: A + f, Scaled: cA)."""

    operator: MaximalMonotone

    @property
    def full_domain(self) -> bool:
        return self.operator.full_domain

    def domain_box(self):
        return self.operator.domain_box()

    def in_domain(self, x, tol: float = 0.0) -> bool:
        return self.operator.in_domain(x)


class Translate(_SameDomain):
    """A + f for a constant vector f: (A + f)x = Ax + f, J_lam(x) = J_{lam A}(x - lam f)."""

    def __init__(self, A: MaximalMonotone, f):
        if not isinstance(A, MaximalMonotone):
            raise ValueError("Translate: A must be a MaximalMonotone operator")
        self.operator = A
        self.space = A.space
        fa = np.asarray(f, dtype=float)
        if fa.ndim == 0:
            fa = np.full(A.dim, float(fa))
        self.shift = self.space.check_vector(fa, "f")
        self.name = f"({A.name} + f)"

    def image(self, x):
        return set_translate(self.operator.image(x), self.shift)

    def resolve(self, x, lam, **kw) -> ResolventResult:
        lam = check_lambda(lam)
        x = self._vec(x)
        return self.operator.resolve(x - lam * self.shift, lam, **kw)

    def __repr__(self) -> str:
        return f"Translate({self.operator!r}, f)"


class Scaled(_SameDomain):
    """c A for c > 0: maximal monotone, (cA)x = c·Ax, J_{lam (cA)} = J_{(c lam) A}."""

    def __init__(self, A: MaximalMonotone, c: float):
        if not isinstance(A, MaximalMonotone):
            raise ValueError("Scaled: A must be a MaximalMonotone operator")
        c = float(c)
        if not np.isfinite(c) or c <= 0:
            raise ValueError(f"Scaled: c must be finite and > 0 (c A is maximal monotone only for c > 0), got {c}")
        self.operator, self.c = A, c
        self.space = A.space
        self.name = f"{c}*{A.name}"

    def image(self, x):
        return set_scale(self.c, self.operator.image(x))

    def resolve(self, x, lam, **kw) -> ResolventResult:
        lam = check_lambda(lam)
        return self.operator.resolve(x, self.c * lam, **kw)

    def __repr__(self) -> str:
        return f"Scaled({self.c}, {self.operator!r})"


class Inverse(MaximalMonotone):
    """A^{-1} of a maximal monotone A (maximal monotone).  Resolvent by the Moreau identity
    J_{lam A^{-1}}(x) = x - lam J_{A/lam}(x / lam); image where A provides ``_inverse_image``."""

    def __init__(self, A: MaximalMonotone):
        if not isinstance(A, MaximalMonotone):
            raise ValueError("Inverse: A must be a MaximalMonotone operator")
        self.operator = A
        self.space = A.space
        self.name = f"{A.name}^-1"

    def image(self, y):
        if hasattr(self.operator, "_inverse_image"):
            return self.operator._inverse_image(y)
        raise NotImplementedError(f"image of the inverse of {type(self.operator).__name__}: needs solving y ∈ Ax, "
                                  "not available in closed form (the resolvent is available)")

    def in_domain(self, y, tol: float = 0.0) -> bool:
        return not isinstance(self.image(y), EmptySet)

    def resolve(self, x, lam, **kw) -> ResolventResult:
        lam = check_lambda(lam)
        x = self._vec(x)
        r = self.operator.resolve(x / lam, 1.0 / lam, **kw)
        return ResolventResult(x - lam * np.asarray(r.value, dtype=float), exact=r.exact, tol=lam * r.tol,
                               method=f"Moreau identity ({r.method})", iterations=r.iterations, info=r.info)

    def inverse(self) -> MaximalMonotone:
        return self.operator

    def __repr__(self) -> str:
        return f"Inverse({self.operator!r})"


class Sum(MaximalMonotone):
    """A_1 + ... + A_m, maximal monotone by Rockafellar's theorem (Thm 2.3) when
    int dom(A_i) meet; checked structurally at construction: all but at most one term have full
    domain, or the interiors of the known domain boxes intersect.  ValueError otherwise
    (``check=False`` skips the check -- the caller then vouches for maximality).

    ``terms`` is the flattened list of summands (nested Sums flattened, constant translations
    collected in ``shift``); :meth:`linear_part` and :meth:`nonlinear_part` split the sum as
    A = linear_part + nonlinear_part.  Resolvent: exact for linear-only sums (one LU solve) and
    for a single nonlinear term; otherwise ``monotone.resolvent.resolve_sum``.
    """

    def __init__(self, *terms: MaximalMonotone, check: bool = True, name: str = "S"):
        if len(terms) == 1 and isinstance(terms[0], (list, tuple)):
            terms = tuple(terms[0])
        if len(terms) < 1 or not all(isinstance(t, MaximalMonotone) for t in terms):
            raise ValueError("Sum: terms must be MaximalMonotone operators")
        space = terms[0].space
        flat: list[MaximalMonotone] = []
        shift = np.zeros(space.dim)
        has_shift = False

        def add(t):
            nonlocal shift, has_shift
            if not _same_space(t.space, space):
                raise ValueError(f"Sum: all terms must act on the same space; {t!r} is on {t.space!r}, "
                                 f"expected {space!r}")
            if isinstance(t, Sum):
                for s in t.terms:
                    add(s)
                if t.shift is not None:
                    shift = shift + t.shift
                    has_shift = True
            elif isinstance(t, Translate):
                add(t.operator)
                shift = shift + t.shift
                has_shift = True
            elif isinstance(t, Zero):
                pass
            else:
                flat.append(t)

        for t in terms:
            add(t)
        self.space = space
        self.terms = flat
        self.shift = shift if has_shift else None
        self.name = name
        for t in flat:
            if isinstance(t, Linear):
                t.require_monotone()
        if check:
            self._check_rockafellar()
        self._linear = None
        self._linear_built = False

    def _check_rockafellar(self) -> None:
        proper = [t for t in self.terms if not t.full_domain]
        if len(proper) <= 1:
            return
        boxes = [t.domain_box() for t in proper]
        if any(b is None for b in boxes):
            raise ValueError("Sum: cannot verify Rockafellar's condition int dom A ∩ dom B ≠ ∅ (Thm 2.3): more than "
                             "one term has a proper domain of unknown shape; pass check=False if you know it holds")
        lo = np.max([b[0] for b in boxes], axis=0)
        hi = np.min([b[1] for b in boxes], axis=0)
        if np.any(lo >= hi):
            i = int(np.argmax(lo >= hi))
            raise ValueError("Sum: Rockafellar's condition int dom A ∩ dom B ≠ ∅ (Thm 2.3) fails or cannot be "
                             f"verified: the interiors of the domains do not meet in coordinate {i}")

    @property
    def full_domain(self) -> bool:
        return all(t.full_domain for t in self.terms)

    def domain_box(self):
        boxes = [t.domain_box() for t in self.terms]
        if any(b is None for b in boxes):
            return None
        if not boxes:
            return np.full(self.dim, -np.inf), np.full(self.dim, np.inf)
        return np.max([b[0] for b in boxes], axis=0), np.min([b[1] for b in boxes], axis=0)

    def linear_part(self) -> Linear | None:
        """The sum of the Linear terms as one Linear (sparse if any is sparse), or None."""
        if not self._linear_built:
            lin = [t for t in self.terms if isinstance(t, Linear)]
            if not lin:
                self._linear = None
            elif len(lin) == 1:
                self._linear = lin[0]
            else:
                if any(t.is_sparse for t in lin):
                    M = sp.csr_matrix(lin[0].matrix)
                    for t in lin[1:]:
                        M = M + sp.csr_matrix(t.matrix)
                else:
                    M = sum(t.matrix for t in lin[1:]) + lin[0].matrix
                self._linear = Linear(self.space, M, name="+".join(t.name for t in lin))
            self._linear_built = True
        return self._linear

    def nonlinear_part(self) -> MaximalMonotone | None:
        """The non-Linear terms plus the constant shift as one operator (a single term, a Sum,
        wrapped in Translate if there is a shift), or None if there is nothing besides the linear part."""
        rest = [t for t in self.terms if not isinstance(t, Linear)]
        if not rest:
            op = None
        elif len(rest) == 1:
            op = rest[0]
        else:
            op = Sum(*rest, check=False)
        if self.shift is not None:
            op = Translate(Zero(self.space) if op is None else op, self.shift)
        return op

    def image(self, x):
        x = self._vec(x)
        img = None
        for t in self.terms:
            ti = t.image(x)
            img = ti if img is None else set_sum(img, ti)
            if isinstance(img, EmptySet):
                return img
        if img is None:
            img = Point(np.zeros(self.dim))
        if self.shift is not None:
            img = set_translate(img, self.shift)
        return img

    def in_domain(self, x, tol: float = 0.0) -> bool:
        return all(t.in_domain(x) for t in self.terms)

    def resolve(self, x, lam, method: str | None = None) -> ResolventResult:
        """(I + lam A)^{-1} x: exact for the trivial cases, else ``monotone.resolvent.resolve_sum``."""
        lam = check_lambda(lam)
        x = self._vec(x)
        rhs = x if self.shift is None else x - lam * self.shift
        L = self.linear_part()
        rest = [t for t in self.terms if not isinstance(t, Linear)]
        if method in (None, "exact", "closed"):
            if not rest:
                if L is None:
                    return ResolventResult(rhs.copy(), exact=True, tol=0.0, method="identity")
                r = L.resolve(rhs, lam)
                r.method = "linear solve (LU) of the summed linear part"
                return r
            if L is None and len(rest) == 1:
                return rest[0].resolve(rhs, lam)
        from .resolvent import resolve_sum

        return resolve_sum(self, x, lam, method=method)

    def __repr__(self) -> str:
        s = " + ".join(repr(t) for t in self.terms)
        return f"Sum({s}{' + f' if self.shift is not None else ''})"
