"""The closed-form scalar laws: Coulomb, Saturation, DeadZone, NormalCone, Relay, Zero.

Each law implements the hooks of :class:`~monotone.laws.ScalarLaw` itself: its closed-form
resolvent and bounds, a float resolver, the conic form of its potential (clarabel), the law of
its conjugate potential (clarabel gap form) and the pieces of its polyhedral graph (exact
active-set polish).  The parameters named in ``_params`` let :class:`~monotone.laws.Nemytskii`
batch distinct objects of one class into one law with array parameters, so every hook
broadcasts over array parameters.
"""
from __future__ import annotations

import math

import numpy as np

from monotone.operators.maximal import Inverse, MaximalMonotone, ZeroOperator
from monotone.operators.resolvent import ResolventResult
from .scalar import ScalarLaw, law_parameter
from monotone.operators.sets import ConvexSet
from .smooth import MonotoneFunction
from monotone.operators.spaces import Space, as_space

__all__ = ["Coulomb", "Saturation", "DeadZone", "NormalCone", "Relay", "Zero"]


def _num(cls: str, name: str, value):
    """A bound of a law: a real number (monotone.numbers) or a 1-D array of them, ±inf allowed."""
    return law_parameter(cls, name, value, finite=False)


def _one_size(law) -> None:
    """The array parameters of a law have one length (numbers broadcast against them)."""
    sizes = {np.size(getattr(law, p)) for p in type(law)._params if np.ndim(getattr(law, p)) == 1}
    if len(sizes) > 1:
        raise ValueError(f"{type(law).__name__}: array parameters must have one length (one value per entry), "
                         f"got lengths {sorted(sizes)}")


def _no_float_resolver(law) -> None:
    if law.size is not None:
        raise ValueError(f"{type(law).__name__} has array parameters ({law.size} entries): its float resolver is "
                         "per entry, use law.entry(i).scalar_resolver()")


def _all(a) -> bool:
    return bool(np.all(a))


class Coulomb(ScalarLaw):
    """Coulomb friction with optional viscous part: F(v) = level * Sgn(v) + viscous * v.

    Sgn is the set-valued sign (Sgn 0 = [-1, 1]), so F is the subdifferential of the convex
    potential level*|v| + viscous*v^2/2 and sticks exactly: the resolvent is soft thresholding,
    J_lam x = sign(x) max(|x| - lam*level, 0) / (1 + lam*viscous).
    """

    _params = ("level", "viscous")  # scalar parameters: Nemytskii batches laws of this class
    proven_monotone = True      # the constructor checks the parameters that make it maximal monotone

    def __init__(self, level=1.0, viscous=0.0):
        """``level``, ``viscous``: numbers, or 1-D arrays (one value per entry: a law whose
        parameters vary along the string, evaluated at the cost of one law)."""
        self.level = law_parameter("Coulomb", "level", level, ">= 0")
        self.viscous = law_parameter("Coulomb", "viscous", viscous, ">= 0",
                                     what="a negative viscous part is not monotone")
        _one_size(self)

    def _resolvent(self, x, lam):
        # soft thresholding as x − clip(x, −t, t) (two passes instead of five; clip written as
        # min(max(x, −t), t), the same values, without np.clip's wrapper: 3.7 against 6.3 µs at 500 entries)
        t = lam * self.level
        p = x - np.minimum(np.maximum(x, -t), t)
        visc = self.viscous
        if (visc != 0) if isinstance(visc, float) else np.any(visc != 0):
            p = p / (1.0 + lam * visc)
        return p

    def _bounds(self, v):
        base = self.viscous * v
        lo = np.where(v > 0, self.level, -self.level) + base
        hi = np.where(v < 0, -self.level, self.level) + base
        return lo, hi

    def _family(self) -> tuple:
        return (bool(np.all(np.asarray(self.viscous) > 0)),)   # the inverse: DeadZone or NormalCone

    def _range(self):
        if self.size is not None:
            v = np.broadcast_to(self.viscous, (self.size,)) > 0
            return np.where(v, -np.inf, -self.level), np.where(v, np.inf, self.level)
        return (-np.inf, np.inf) if self.viscous > 0 else (-self.level, self.level)

    def potential(self, v):
        """phi(v) = level*|v| + viscous*v^2/2, with F = d(phi)."""
        v = np.asarray(v, dtype=float)
        return self._out(self.level * np.abs(v) + 0.5 * self.viscous * v * v, v)

    def scalar_resolver(self):
        _no_float_resolver(self)
        level, visc = self.level, self.viscous
        copysign = math.copysign

        def coulomb(x: float, lam: float, v0: float | None = None) -> float:
            m = abs(x) - lam * level
            return copysign(m, x) / (1.0 + lam * visc) if m > 0.0 else 0.0
        return coulomb

    def resolvent_slope(self, x, lam):
        """0 on the sticking set |x| <= lam level, 1/(1 + lam viscous) outside."""
        x = np.asarray(x, dtype=float)
        return np.where(np.abs(x) > lam * self.level, 1.0 / (1.0 + lam * self.viscous), 0.0)

    def conic_potential(self, B, cols, s, c):
        a = np.broadcast_to(np.asarray(self.level, float), cols.shape)
        b = np.broadcast_to(np.asarray(self.viscous, float), cols.shape)
        if np.any(b > 0):  # (b/2) u^2 with u = s y
            B.quad(cols, c * b * s * s)
        k = a > 0
        if np.any(k):  # a |u| = a s |y| <= a s t, t >= |y|  (s > 0)
            t = B.new_vars(int(k.sum()))
            B.lin(t, c[k] * a[k] * s[k])
            B.leq([(cols[k], 1.0), (t, -1.0)], np.zeros(t.size))
            B.leq([(cols[k], -1.0), (t, -1.0)], np.zeros(t.size))

    def conjugate(self) -> ScalarLaw:
        """a|u| + b u²/2: phi* = (1/2b) max(|z| - a, 0)² (DeadZone), or the indicator of |z| <= a."""
        return self.inverse()

    def pieces(self):
        a, b = self.level, self.viscous
        if a == 0:
            return [(0, 0.0, b, -np.inf, np.inf)]
        return [(1, 0.0, 0.0, -a, a), (0, a, b, 0.0, np.inf), (0, -a, b, -np.inf, 0.0)]

    def tables(self):
        """The :func:`monotone.solvers.banded.tables.law_table` of every entry of a law with array parameters, stacked
        (the vectorised form of :meth:`pieces`): one kink u = 0 with F(0) = [−level, level] and the
        slope ``viscous`` on both sides (level = 0: the line viscous·v, its reference kink at 0)."""
        n = self.size or 1
        a = np.broadcast_to(np.asarray(self.level, float), (n,)).reshape(n, 1)
        b = np.broadcast_to(np.asarray(self.viscous, float), (n,)).reshape(n, 1)
        return np.zeros((n, 1)), -a.copy(), a.copy(), np.hstack([b, b])

    def inverse(self) -> ScalarLaw:
        """F^{-1}: a dead zone of width ``level`` and slope 1/viscous, or N_[-level, level] if viscous = 0."""
        if _all(np.asarray(self.viscous) > 0):
            with np.errstate(over="ignore", divide="ignore"):
                inv = 1.0 / self.viscous
            if not _all(np.isfinite(inv)):
                raise ValueError(f"Coulomb.inverse: viscous={self.viscous} is too small, 1/viscous overflows")
            return DeadZone(self.level, inv)
        if _all(np.asarray(self.viscous) == 0):
            return NormalCone(-self.level, self.level)
        raise ValueError("Coulomb.inverse: a Coulomb law with array parameters whose viscous part is 0 at some "
                         "entries and > 0 at others has no inverse of one class; take the two groups apart "
                         "(law.take)")

    def __repr__(self) -> str:
        return f"Coulomb(level={self.level}, viscous={self.viscous})"


class Saturation(ScalarLaw):
    """Saturation F(v) = clip(slope*v, -level, level): the derivative of the Huber potential."""

    _params = ("level", "slope")  # scalar parameters: Nemytskii batches laws of this class
    proven_monotone = True      # the constructor checks the parameters that make it maximal monotone

    def __init__(self, level: float = 1.0, slope: float = 1.0):
        self.level = law_parameter("Saturation", "level", level, "> 0")
        self.slope = law_parameter("Saturation", "slope", slope, "> 0", what="slope <= 0 is not monotone or trivial")
        _one_size(self)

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

    def conic_potential(self, B, cols, s, c):
        """Huber as an inf-convolution: phi(u) = min_a (k/2) a^2 + M |u - a|."""
        m = cols.size
        M = np.broadcast_to(np.asarray(self.level, float), cols.shape)
        kk = np.broadcast_to(np.asarray(self.slope, float), cols.shape)
        a = B.new_vars(m)
        t = B.new_vars(m)
        B.quad(a, c * kk)
        B.lin(t, c * M)
        B.leq([(cols, s), (a, -1.0), (t, -1.0)], np.zeros(m))
        B.leq([(cols, -s), (a, 1.0), (t, -1.0)], np.zeros(m))

    def conjugate(self) -> ScalarLaw:
        """Huber: phi* = z²/(2k) + indicator of |z| <= M."""
        return _ViscousNormalCone(-self.level, self.level, 1.0 / self.slope)

    def pieces(self):
        M, k = float(self.level), float(self.slope)
        return [(0, 0.0, k, -M / k, M / k), (0, M, 0.0, M / k, np.inf), (0, -M, 0.0, -np.inf, -M / k)]

    def inverse(self) -> ScalarLaw:
        """y ↦ y/slope + N_[-level, level](y)."""
        return _ViscousNormalCone(-self.level, self.level, 1.0 / self.slope)

    def __repr__(self) -> str:
        return f"Saturation(level={self.level}, slope={self.slope})"


class DeadZone(ScalarLaw):
    """Dead zone F(v) = slope * sign(v) * max(|v| - width, 0)."""

    _params = ("width", "slope")  # scalar parameters: Nemytskii batches laws of this class
    proven_monotone = True      # the constructor checks the parameters that make it maximal monotone

    def __init__(self, width: float, slope: float = 1.0):
        self.width = law_parameter("DeadZone", "width", width, ">= 0")
        self.slope = law_parameter("DeadZone", "slope", slope, "> 0")
        _one_size(self)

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

    def conic_potential(self, B, cols, s, c):
        """phi(u) = (k/2) max(|u| - w, 0)^2 = min (k/2) r^2 over r >= |u| - w, r >= 0."""
        m = cols.size
        w = np.broadcast_to(np.asarray(self.width, float), cols.shape)
        kk = np.broadcast_to(np.asarray(self.slope, float), cols.shape)
        r = B.new_vars(m)
        B.quad(r, c * kk)
        B.leq([(cols, s), (r, -1.0)], w)
        B.leq([(cols, -s), (r, -1.0)], w)
        B.leq([(r, -1.0)], np.zeros(m))

    def conjugate(self) -> ScalarLaw:
        """(k/2) max(|u| - w, 0)²: phi* = w|z| + z²/(2k)."""
        return Coulomb(self.width, 1.0 / self.slope)

    def pieces(self):
        w, k = float(self.width), float(self.slope)
        return [(0, 0.0, 0.0, -w, w), (0, -k * w, k, w, np.inf), (0, k * w, k, -np.inf, -w)]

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
        lo, hi = _num("NormalCone", "lo", lo), _num("NormalCone", "hi", hi)
        if not _all((lo <= hi) & (lo != np.inf) & (hi != -np.inf)):
            raise ValueError(f"NormalCone: need lo <= hi describing a nonempty interval, got lo={lo}, hi={hi}")
        self.lo, self.hi = lo, hi
        _one_size(self)

    def _resolvent(self, x, lam):
        return np.clip(x / (1.0 + lam * self.viscous), self.lo, self.hi)

    def scalar_resolver(self):
        """The projection onto [lo, hi] (after the viscous scaling) on Python floats (a NaN stays NaN)."""
        _no_float_resolver(self)
        lo, hi, visc = float(self.lo), float(self.hi), float(self.viscous)

        def normal_cone(x: float, lam: float, v0: float | None = None) -> float:
            y = x / (1.0 + lam * visc) if visc != 0.0 else x
            return lo if y < lo else (hi if y > hi else y)
        return normal_cone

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
        pt = np.asarray(self.lo == self.hi)
        lo = np.where(pt | np.isfinite(self.lo) | (np.asarray(self.viscous) > 0), -np.inf, 0.0)
        hi = np.where(pt | np.isfinite(self.hi) | (np.asarray(self.viscous) > 0), np.inf, 0.0)
        return (float(lo), float(hi)) if np.ndim(lo) == 0 else (lo, hi)

    def potential(self, v):
        v = np.asarray(v, dtype=float)
        inside = (v >= self.lo) & (v <= self.hi)
        return self._out(np.where(inside, 0.5 * self.viscous * v * v, np.inf), v)

    def conic_potential(self, B, cols, s, c):
        """The indicator of [lo, hi] (+ (viscous/2) u²)."""
        lo = np.broadcast_to(np.asarray(self.lo, float), cols.shape)
        hi = np.broadcast_to(np.asarray(self.hi, float), cols.shape)
        b = np.broadcast_to(np.asarray(self.viscous, float), cols.shape)
        if np.any(b > 0):
            B.quad(cols, c * b * s * s)
        pt = lo == hi
        if np.any(pt):
            B.eq([(cols[pt], s[pt])], lo[pt])
        k = np.isfinite(hi) & ~pt
        if np.any(k):
            B.leq([(cols[k], s[k])], hi[k])
        k = np.isfinite(lo) & ~pt
        if np.any(k):
            B.leq([(cols[k], -s[k])], -lo[k])

    def conjugate(self) -> ScalarLaw:
        """The support function of [lo, hi] (the Relay)."""
        if np.any(np.asarray(self.viscous) != 0.0):
            return super().conjugate()
        return Relay(self.lo, self.hi)

    def pieces(self):
        lo, hi, b = float(self.lo), float(self.hi), float(self.viscous)
        if lo == hi:
            return [(1, lo, 0.0, -np.inf, np.inf)]
        out = [(0, 0.0, b, lo, hi)]
        if np.isfinite(lo):
            out.append((1, lo, 0.0, -np.inf, b * lo))
        if np.isfinite(hi):
            out.append((1, hi, 0.0, b * hi, np.inf))
        return out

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
        self.viscous = law_parameter("NormalCone", "viscous", viscous, "> 0")
        _one_size(self)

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
    proven_monotone = True      # the constructor checks the parameters that make it maximal monotone

    def __init__(self, lo: float = -1.0, hi: float = 1.0):
        lo, hi = _num("Relay", "lo", lo), _num("Relay", "hi", hi)
        if not _all((lo <= hi) & (lo != np.inf) & (hi != -np.inf)):
            raise ValueError(f"Relay: need lo <= hi describing a nonempty interval, got lo={lo}, hi={hi}")
        self.lo, self.hi = lo, hi
        _one_size(self)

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

    def conic_potential(self, B, cols, s, c):
        """The support function hi max(u, 0) + lo min(u, 0) of [lo, hi]."""
        lo = np.broadcast_to(np.asarray(self.lo, float), cols.shape)
        hi = np.broadcast_to(np.asarray(self.hi, float), cols.shape)
        fl, fh = np.isfinite(lo), np.isfinite(hi)
        k = fl & fh  # u = p - m, p, m >= 0, cost hi p - lo m
        if np.any(k):
            p = B.new_vars(int(k.sum()))
            mm = B.new_vars(int(k.sum()))
            B.lin(p, c[k] * hi[k])
            B.lin(mm, -c[k] * lo[k])
            B.eq([(cols[k], s[k]), (p, -1.0), (mm, 1.0)], np.zeros(p.size))
            B.leq([(p, -1.0)], np.zeros(p.size))
            B.leq([(mm, -1.0)], np.zeros(p.size))
        k = fl & ~fh  # hi = inf: u <= 0, cost lo u
        if np.any(k):
            B.lin(cols[k], c[k] * lo[k] * s[k])
            B.leq([(cols[k], s[k])], np.zeros(int(k.sum())))
        k = ~fl & fh  # lo = -inf: u >= 0, cost hi u
        if np.any(k):
            B.lin(cols[k], c[k] * hi[k] * s[k])
            B.leq([(cols[k], -s[k])], np.zeros(int(k.sum())))
        k = ~fl & ~fh  # u = 0
        if np.any(k):
            B.eq([(cols[k], s[k])], np.zeros(int(k.sum())))

    def conjugate(self) -> ScalarLaw:
        return NormalCone(self.lo, self.hi)

    def pieces(self):
        lo, hi = float(self.lo), float(self.hi)
        out = [(1, 0.0, 0.0, lo, hi)]
        if np.isfinite(hi):
            out.append((0, hi, 0.0, 0.0, np.inf))
        if np.isfinite(lo):
            out.append((0, lo, 0.0, -np.inf, 0.0))
        return out

    def inverse(self) -> ScalarLaw:
        return NormalCone(self.lo, self.hi)

    def __repr__(self) -> str:
        return f"Relay(lo={self.lo}, hi={self.hi})"


class Zero(ScalarLaw, ZeroOperator):
    """The zero operator on X (dom = X, A x = {0}, resolvent = identity); with X = 1 (default) it is
    also the scalar zero law, usable in :class:`Nemytskii`."""

    is_zero = True

    def __init__(self, X: Space | int = 1):
        self.space = as_space(X)

    def scalar_resolver(self):
        return lambda x, lam, v0=None: float(x)

    def resolvent_slope(self, x, lam):
        return np.ones_like(np.asarray(x, dtype=float))

    def conic_potential(self, B, cols, s, c):
        return None

    def conjugate(self) -> ScalarLaw:
        """phi = 0: phi* = the indicator of {0}."""
        return NormalCone(0.0, 0.0)

    def pieces(self):
        return [(0, 0.0, 0.0, -np.inf, np.inf)]

    def _resolvent(self, x, lam):
        return np.array(x, dtype=float, copy=True) + 0.0 * np.asarray(lam)

    def _bounds(self, v):
        z = np.zeros_like(np.asarray(v, dtype=float))
        return z, z

    def _range(self):
        return 0.0, 0.0

    def image(self, x) -> ConvexSet:
        if self.space.dim == 1:
            return ScalarLaw.image(self, x)
        return ZeroOperator.image(self, x)


    def potential(self, v):
        v = np.asarray(v, dtype=float)
        return self._out(np.zeros_like(v), v)

    def domain_box(self):
        return ZeroOperator.domain_box(self)

    def resolve(self, x, lam, method: str = "closed") -> ResolventResult:
        if self.space.dim == 1:
            return ScalarLaw.resolve(self, x, lam, method)
        return ZeroOperator.resolve(self, x, lam)

    def inverse(self) -> MaximalMonotone:
        if self.space.dim == 1:
            return NormalCone(0.0, 0.0)
        return Inverse(self)




