"""The extension interface of scalar laws (:class:`ScalarLaw`) and smooth laws (:class:`SmoothLaw`).

A scalar law is a maximal monotone graph F ⊂ R × R (a friction law, a barrier; paper §2-§3),
used pointwise by :class:`~monotone.laws.Nemytskii` relations (eq. (3.1)) and by the
drill-string solvers.  See :class:`ScalarLaw` for the hooks a law implements.
"""
from __future__ import annotations

import math
from typing import Any, Callable, Sequence

import numpy as np

from monotone.numbers import real_array, real_number
from monotone.operators.maximal import MaximalMonotone
from monotone.operators.resolvent import ResolventResult, check_lambda, resolvent_path
from monotone.roots import bracketed_roots, scalar_root
from monotone.operators.sets import ConvexSet, EmptySet, Interval, Point
from monotone.operators.spaces import Space

__all__ = ["ScalarLaw", "SmoothLaw", "MissingHookError", "SlowPathWarning", "check_step", "law_parameter",
           "batch_laws"]


class MissingHookError(ValueError, NotImplementedError):
    """A law lacks a hook that a path needs; the message names the hook.  A ValueError (the law
    given is not usable there) and a NotImplementedError (the hook is not implemented)."""


def law_parameter(cls: str, name: str, value, cond: str = "", finite: bool = True, what: str = ""):
    """A law's parameter as a float, or as a read-only 1-D float array from a 1-D numpy array (a
    law with array parameters: one value per entry, see :meth:`ScalarLaw.take`; a list or tuple is
    refused, as it is where any number is expected).  ``cond``: ``">= 0"`` or
    ``"> 0"``; a value violating ``finite`` or ``cond`` is a ValueError "``cls``: ``name`` must be
    finite and <cond> (<what>), got <value>" (the entry named for an array)."""
    tail = f" ({what})" if what else ""
    need = "finite" + (f" and {cond}" if cond else "")
    if isinstance(value, (list, tuple)):   # a list is not a number; arrays are numpy arrays (strict types)
        raise ValueError(f"{cls}: {name} must be a number or a 1-D numpy array (one value per entry), got a "
                         f"{type(value).__name__}: pass np.asarray(...) for a law with array parameters")
    if np.ndim(value) == 0:
        v = real_number(f"{cls}: {name}", value, kind="a number", finite=False)
        ok = (not finite or math.isfinite(v)) and (cond != ">= 0" or v >= 0) and (cond != "> 0" or v > 0)
        if not ok:
            raise ValueError(f"{cls}: {name} must be {need}{tail}, got {v}")
        return v
    a = real_array(f"{cls}: {name}", value)
    if a.ndim != 1 or a.size == 0:
        raise ValueError(f"{cls}: {name} must be a number or a nonempty 1-D array (one value per entry), "
                         f"got shape {a.shape}")
    with np.errstate(invalid="ignore"):
        bad = ~np.isfinite(a) if finite else np.zeros(a.shape, bool)
        if cond == ">= 0":
            bad |= ~(a >= 0)
        elif cond == "> 0":
            bad |= ~(a > 0)
    if np.any(bad):
        i = int(np.argmax(bad))
        raise ValueError(f"{cls}: {name} must be {need}{tail} in every entry, got {a[i]} at entry {i}")
    a = np.array(a, dtype=float)        # a copy: the law owns its parameters
    a.flags.writeable = False
    return a


class SlowPathWarning(UserWarning):
    """A path runs a law more slowly than it could because the law lacks an optional hook; the
    message names the hook.  Emitted today by :func:`batch_laws` (many distinct laws of a class
    without ``_params``: evaluated one by one); the smooth laws' ``lipschitz`` no longer decides
    speed (drill's step takes a damped Newton method without it)."""


def warn_missing_hook(law, hook: str, path: str, gain: str) -> None:
    """Warn once per law class (:class:`SlowPathWarning`) that ``path`` is slow for ``law`` without
    the optional ``hook``; ``gain`` says what the hook buys."""
    import warnings

    key = (type(law), hook, path)
    if key in _WARNED:
        return
    _WARNED.add(key)
    warnings.warn(f"{type(law).__name__} has no `{hook}` hook: {path} takes its slow path; {gain}",
                  SlowPathWarning, stacklevel=3)


_WARNED: set = set()


class ScalarLaw(MaximalMonotone):
    """A maximal monotone graph F ⊂ R × R acting elementwise on arrays: THE extension point for
    friction laws and barriers (one class owns all the knowledge of its law).

    Writing a law (the recipe)
    --------------------------
    Subclass :class:`ScalarLaw` (set-valued or closed-form laws) or :class:`SmoothLaw`
    (single-valued continuous laws, resolvent by the safeguarded Newton of ``monotone.roots``)
    and implement

    required
        ``_resolvent(x, lam)``  J_lam x = (I + lam F)⁻¹ x elementwise (``lam`` a scalar or an
                                array broadcasting with x; SmoothLaw derives it);
        ``_bounds(v)``          (inf F(v), sup F(v)) elementwise, ±inf allowed, NaN outside dom F
                                (SmoothLaw derives it from ``value``).
    optional (each has a default derived from the required hooks)
        ``scalar_resolver()``   (x, lam, v0=None) -> float, J on Python floats for the hot loops
                                of the stepper, the characteristics solver and the closed loop
                                (a subclass overriding ``_resolvent`` alone gets the default,
                                which wraps its ``_resolvent``);
        ``resolvent_slope(x, lam)``  d/dx J_lam x (semismooth Newton); default central difference;
        ``conic_potential(builder, cols, s, c)``  the potential as clarabel cones (solver paths
                                ``prox_clarabel``, ``resolve_sum(method="clarabel")``);
        ``conjugate()``         the law of phi* (the clarabel gap form of D + B);
        ``pieces()``            polyhedral pieces of the graph (exact active-set polish);
        ``potential(v)``        phi with F = dphi; ``gamma`` / ``monotone``: F + gamma I is
                                monotone (non-monotone laws, e.g. Stribeck); ``lipschitz``;
        ``multivalued_points()``, ``domain_interval()``, ``_range()``, ``_minimal(v)``,
        ``inverse()``;
        ``_params``             the names of the law's parameters, equal to its constructor's
                                keyword arguments: the constructor then accepts 1-D arrays (one
                                value per entry, :func:`law_parameter`) and the hooks broadcast
                                them against x, which makes a law whose parameters vary along the
                                string cost one law (:func:`batch_laws` merges distinct objects of
                                the class into one such law; :meth:`take` / :meth:`entry`).
    A path that needs an optional hook without a default (clarabel: ``conic_potential``)
    refuses a law that lacks it with a ValueError naming the hook.  Scalars in, floats out;
    arrays in, arrays out.
    """

    space = Space(1, name="R")
    exact_resolvent = True
    resolvent_tol = 0.0
    name = "F"
    #: monotonicity defect: F + gamma I is maximal monotone (0 for a monotone law)
    gamma = 0.0
    monotone = True
    #: single-valued with ``value`` / ``derivative`` (a :class:`SmoothLaw`)
    is_smooth = False
    #: global Lipschitz constant of F, if known (None: unknown or F set-valued)
    lipschitz = None
    #: the constructor's checks of the parameters prove the graph maximal monotone (F + γI with the
    #: law's ``gamma``) with the domain ``domain_interval()``: a sampled spot check of it is redundant
    #: (a subclass that overrides a hook of the graph is not covered: see :func:`proven_monotone`)
    proven_monotone = False

    def __init__(self):
        """A law without parameters needs no constructor (the space is R)."""

    def __init_subclass__(cls, **kw):
        super().__init_subclass__(**kw)
        # the derived hooks follow the required ones: a class that overrides ``_resolvent`` without
        # overriding ``scalar_resolver`` gets the default float resolver (which wraps its
        # ``_resolvent``), not the float code of the law it derives from
        if "scalar_resolver" not in cls.__dict__ and any(k in cls.__dict__ for k in ("_resolvent", "resolvent", "resolve")):
            cls.scalar_resolver = ScalarLaw.scalar_resolver

    # -- laws with array parameters (one value per entry) -----------------------------------------
    @property
    def size(self) -> int | None:
        """The number of entries of a law with array parameters (``_params`` given as 1-D arrays),
        None for a law whose parameters are numbers (one law for every entry)."""
        for p in getattr(type(self), "_params", ()):
            v = getattr(self, p, None)
            if isinstance(v, np.ndarray) and v.ndim == 1:
                return int(v.size)
        return None

    def _family(self) -> tuple:
        """What the laws of one family share (:func:`batch_laws` merges only laws of one class with
        equal families): by default γ for a non-monotone law (the family's law has one γ), nothing
        for a class that gives each entry's own γ (:meth:`defects`, the family's law keeps them); a class
        whose derived laws (inverse, conjugate) change class with a parameter adds that (Coulomb:
        whether the viscous part is > 0)."""
        if self.monotone or type(self).defects is not ScalarLaw.defects:
            return ()                 # (a class that knows each entry's γ: laws of any γ merge)
        return (float(self.gamma),)

    def defects(self):
        """The monotonicity defect of each entry: γ_i >= 0 with F_i + γ_i I monotone, a 1-D array
        for a law with array parameters whose class's defect follows them (Stribeck, LinearDrop:
        ``gamma`` is then their maximum), else the number ``gamma`` (0 for a monotone law).  A class
        overriding it lets :func:`batch_laws` merge its laws of different γ into one law (the banded
        engine's γ-shift and :func:`check_step` then use each entry's own γ)."""
        return 0.0 if self.monotone else float(self.gamma)

    def take(self, idx) -> "ScalarLaw":
        """The law of the entries ``idx`` (an index array, a boolean mask or a slice) of a law with
        array parameters, built by the constructor from the parameters at those entries; a law
        whose parameters are numbers returns itself."""
        n = self.size
        if n is None:
            return self
        names = getattr(type(self), "_params", ())
        vals = {p: np.broadcast_to(getattr(self, p), (n,))[idx] for p in names}
        return type(self)(**vals)

    def entry(self, i: int) -> "ScalarLaw":
        """The law (numbers as parameters) of entry ``i`` of a law with array parameters."""
        n = self.size
        if n is None:
            return self
        names = getattr(type(self), "_params", ())
        return type(self)(**{p: float(np.broadcast_to(getattr(self, p), (n,))[int(i)]) for p in names})

    # -- required hooks ---------------------------------------------------------------------------
    def _resolvent(self, x: np.ndarray, lam) -> np.ndarray:
        raise MissingHookError(f"{type(self).__name__} does not implement the required hook "
                               "ScalarLaw._resolvent(x, lam)")

    def _bounds(self, v: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        raise MissingHookError(f"{type(self).__name__} does not implement the required hook "
                               "ScalarLaw._bounds(v)")

    # -- optional hooks (defaults derived from the required ones) -------------------------------
    def resolvent_batch(self, x, lam) -> np.ndarray:
        """J_lam x elementwise, ``lam`` a scalar or an array broadcasting with ``x`` (> 0, not
        validated: the callers validate once); the public face of the hook ``_resolvent``."""
        return np.asarray(self._resolvent(np.asarray(x, dtype=float), lam), dtype=float)

    def scalar_resolver(self) -> Callable[..., float]:
        """A function ``(x, lam, v0=None) -> float``: J_lam x on Python floats, for the
        sequential hot loops (``v0``: an optional warm start, ignored by closed forms).
        Default: the vectorised hook on a 0-d array (or the law's own ``resolvent`` where a class
        overrides that); laws override it with float code.  A law with array parameters has one
        float resolver per entry (``law.entry(i).scalar_resolver()``): ValueError."""
        if self.size is not None:
            raise ValueError(f"{type(self).__name__} has array parameters ({self.size} entries): its float resolver "
                             "is per entry, use law.entry(i).scalar_resolver()")
        if type(self).resolvent is not ScalarLaw.resolvent or type(self).resolve is not ScalarLaw.resolve:
            pub = self.resolvent
            return lambda x, lam, v0=None: float(pub(x, lam))
        res = self._resolvent

        def resolver(x: float, lam: float, v0: float | None = None) -> float:
            return float(res(np.asarray(float(x)), lam))
        return resolver

    def resolvent_slope(self, x, lam) -> np.ndarray:
        """An element of the (Clarke) derivative d/dx J_lam x elementwise (``lam`` scalar or
        array), used by semismooth Newton.  Default: a central difference of ``_resolvent``."""
        x = np.asarray(x, dtype=float)
        d = 1e-7 * (1.0 + np.abs(x))
        return (self.resolvent_batch(x + d, lam) - self.resolvent_batch(x - d, lam)) / (2 * d)

    def multivalued_points(self) -> tuple[float, ...]:
        """The points v where F(v) is a nondegenerate interval.  Default: (0,) if F(0) is one
        (Coulomb, Stribeck), else () -- override for laws set-valued elsewhere."""
        lo, hi = self._bounds(np.zeros(1))
        return (0.0,) if bool(hi[0] > lo[0]) else ()

    def conic_potential(self, builder, cols: np.ndarray, s: np.ndarray, c: np.ndarray) -> None:
        """Add sum_i c_i phi(s_i y_{cols_i}) (phi the convex potential, F = dphi, s_i > 0) to the
        clarabel model ``builder`` (a :class:`monotone.solvers.ConicBuilder`).  The law's
        parameters may be arrays aligned with ``cols`` (laws batched by :func:`batch_laws`).
        Default: no conic form (ValueError naming this hook)."""
        raise MissingHookError(f"{type(self).__name__} has no conic potential (no conic form for clarabel): implement the hook "
                         "ScalarLaw.conic_potential(builder, cols, s, c) to use it with clarabel")

    def conjugate(self) -> "ScalarLaw":
        """The law whose potential is the Fenchel conjugate phi* (for the clarabel gap form).
        Default: none (ValueError naming this hook)."""
        raise MissingHookError(f"{type(self).__name__} has no conjugate potential: implement the hook "
                         "ScalarLaw.conjugate() to use it in the clarabel gap form")

    def pieces(self) -> list[tuple[int, float, float, float, float]] | None:
        """The graph as pieces in the (u, f) plane, for the exact active-set polish: (0, p, q,
        lo, hi): f = p + q u on u in [lo, hi]; (1, p, 0, lo, hi): u = p, f in [lo, hi]; (2, k, 0,
        -1, 1): the barrier k u/(1 - u^2).  Default None (not polyhedral: no polish)."""
        return None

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
        problem of the potential with clarabel (``monotone.solvers.prox_clarabel``)."""
        lam = check_lambda(lam)
        if method == "clarabel":
            return resolvent_path("clarabel")(self, x, lam)
        if method not in ("closed", None):
            raise ValueError(f"method must be 'closed' or 'clarabel', got {method!r}")
        xa = real_array(f"{type(self).__name__}.resolvent: x", x)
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
        xa = real_array(f"{type(self).__name__}.yosida: x", x)
        return self._out((xa - self._resolvent(xa, lam)) / lam, x)

    def potential(self, v):
        """The convex potential φ with F = ∂φ (φ(0) = 0), where known in closed form."""
        raise NotImplementedError(f"{type(self).__name__}: no closed-form potential")

    def __call__(self, v):
        """The minimal section F°(v) (the value, for a single-valued law)."""
        return self.minimal_section(v)


def proven_monotone(law) -> bool:
    """Whether ``law``'s class proves its graph by its constructor (``proven_monotone``) and the
    hooks that define the graph (``_resolvent``, ``_bounds``, ``value``) are that class's own."""
    t = type(law)
    owner = next((k for k in t.__mro__ if "proven_monotone" in k.__dict__), None)
    if owner is None or not owner.__dict__["proven_monotone"]:
        return False
    for name in ("_resolvent", "_bounds", "value", "derivative"):
        o = next((k for k in t.__mro__ if name in k.__dict__), None)
        if o is not None and o is not owner and issubclass(o, owner):
            return False
    return True


def _batchable(t: type) -> bool:
    """A class whose distinct objects :func:`batch_laws` merges: it declares ``_params`` itself
    (a subclass that does not is not assumed to keep its parent's parameters)."""
    return "_params" in t.__dict__


_NOKEY = object()


def _attr_key(v):
    """A hashable value of one law attribute for :func:`_value_key`, or _NOKEY."""
    if v is None or isinstance(v, (bool, int, float, complex, str, np.generic)):
        return (type(v).__name__, v)
    if isinstance(v, np.ndarray):
        return ("array", v.dtype.str, v.shape, v.tobytes())
    if isinstance(v, tuple):
        parts = tuple(_attr_key(x) for x in v)
        return _NOKEY if any(p is _NOKEY for p in parts) else ("tuple", parts)
    if callable(v) and not isinstance(v, ScalarLaw):
        return ("callable", id(v))            # a function is the same function only as the same object
    return _NOKEY


def _value_key(law) -> tuple | None:
    """("value", class, attributes) for a law of a class without ``_params``: two such laws are
    one group of :func:`batch_laws` when they are of one class with equal attributes (numbers,
    strings, arrays by value, callables by identity); None when an attribute is of another kind
    (the law is then grouped by identity)."""
    items = []
    for name, v in sorted(vars(law).items()):
        k = _attr_key(v)
        if k is _NOKEY:
            return None
        items.append((name, k))
    return ("value", type(law), tuple(items))


BATCH_WARN = 8
"""More distinct groups of one class without ``_params`` than this in :func:`batch_laws` warn once
(:class:`SlowPathWarning` naming ``_params``): they are evaluated one by one."""


def batch_laws(laws: Sequence[ScalarLaw]) -> list[tuple[ScalarLaw, np.ndarray]]:
    """The entries of a list of laws (one per entry) as groups for vectorised evaluation: a list of
    (law, indices) with the indices sorted, each entry in exactly one group.

    Entries sharing a law object (with numbers as parameters) form a group, and so do equal law
    objects of a class without ``_params`` (one class, equal attributes: :func:`_value_key`; e.g.
    a callable ξ ↦ MonotoneFunction(np.tanh) sampled at the nodes).  The laws of one class
    that declares ``_params`` (Coulomb, Stribeck, ...: a family, e.g. a callable ξ ↦ Coulomb(level(ξ))
    sampled at the nodes) form ONE group whose law has array parameters, one value per entry,
    built by the class's constructor: its vectorised hooks evaluate the whole family at the cost
    of one law (only laws of equal ``_family()``: non-monotone laws, F + γI monotone, with equal γ,
    unless their class gives each entry's own γ, :meth:`ScalarLaw.defects`: Stribeck, LinearDrop).
    More than :data:`BATCH_WARN` groups of one class without ``_params`` (distinct, unequal objects)
    warn once (:class:`SlowPathWarning`).  A law with array parameters of size m covers the m entries where it occurs, in
    order (``[law] * m``); occurring at another number of entries is a ValueError."""
    keys: dict[Any, list[int]] = {}
    seen_ids: dict[int, Any] = {}
    for i, law in enumerate(laws):
        key = seen_ids.get(id(law))
        if key is None:
            t = type(law)
            key = (t, law._family()) if _batchable(t) else (_value_key(law) or id(law))
            seen_ids[id(law)] = key
        keys.setdefault(key, []).append(i)
    unbatched: dict[type, int] = {}
    for key, idx in keys.items():
        if isinstance(key, int) or key[0] == "value":     # a class without _params
            t = type(laws[idx[0]])
            unbatched[t] = unbatched.get(t, 0) + 1
    for t, n in unbatched.items():
        if n > BATCH_WARN:
            first = next(law for law in laws if type(law) is t)
            warn_missing_hook(first, "_params", "a law varying along the string",
                              f"its {n} distinct objects are evaluated one by one; declare `_params` (the names of "
                              f"the constructor's parameters, which then accepts 1-D arrays) to merge them into one "
                              f"law with array parameters")
    groups = []
    for key, idx in keys.items():
        members = [laws[i] for i in idx]
        first = members[0]
        idx = np.asarray(idx, dtype=np.int64)
        if all(m is first for m in members):
            m = first.size
            if m is not None and m != idx.size:
                raise ValueError(f"a law with array parameters of size {m} ({type(first).__name__}) must cover "
                                 f"{m} entries, it covers {idx.size}")
            groups.append((first, idx))
            continue
        if isinstance(key, int) or key[0] == "value":   # a class without _params: one object, or equal ones
            groups.append((first, idx))
            continue
        cls = type(first)
        seen: dict[int, int] = {}
        vals: dict[str, list] = {p: [] for p in cls._params}
        for m in members:
            sz = m.size
            k = seen.get(id(m), 0)
            seen[id(m)] = k + 1
            for p in cls._params:
                v = getattr(m, p)
                # a law with array parameters may keep others as numbers (Coulomb(levels, 0.02))
                vals[p].append(float(v if sz is None or np.ndim(v) == 0 else v[k]))
        for m in {id(m): m for m in members}.values():
            if m.size is not None and seen[id(m)] != m.size:
                raise ValueError(f"a law with array parameters of size {m.size} ({type(m).__name__}) must cover "
                                 f"{m.size} entries, it covers {seen[id(m)]}")
        # a parameter equal on the whole family stays a number (the hooks' scalar fast paths)
        groups.append((cls(**{p: (v[0] if all(x == v[0] for x in v) else np.array(v)) for p, v in vals.items()}), idx))
    groups.sort(key=lambda g: int(g[1][0]))
    return groups


def check_step(law: ScalarLaw, lam) -> None:
    """The step-size condition of a non-monotone law (F + gamma I monotone): the resolvent
    equation v + lam F(v) ∋ x has a unique solution for every x iff 1 - lam gamma > 0 (entrywise
    with the law's :meth:`ScalarLaw.defects` for a law with array parameters and an array lam)."""
    if law.monotone:
        return
    g = law.defects()
    if np.ndim(g) == 0:
        g = float(g)
        lmax = float(np.max(lam))
        if g > 0 and not 1.0 - lmax * g > 0:
            _step_error(law, g, lmax)
        return
    lg = np.asarray(lam, dtype=float) * g
    if not np.all(lg < 1.0):
        k = int(np.argmax(np.where(np.isnan(lg), np.inf, lg))) if np.ndim(lg) else 0
        lk = float(np.broadcast_to(lam, np.shape(lg))[k]) if np.ndim(lg) else float(lam)
        _step_error(law, float(np.broadcast_to(g, np.shape(lg))[k]) if np.ndim(lg) else float(np.max(g)), lk)


def _step_error(law, g: float, lmax: float):
    raise ValueError(f"{type(law).__name__} is not monotone (gamma={g:.6g}): its resolvent "
                     f"(I + lam F)^-1 is single-valued only if 1 - lam*gamma > 0, but lam={lmax:.6g} "
                     f"gives 1 - lam*gamma = {1 - lmax * g:.3g}; reduce the step size dt")


class SmoothLaw(ScalarLaw):
    """A single-valued continuous law F with derivative F' (F + gamma I monotone).

    Implement ``value(v)`` and ``derivative(v)`` (vectorised).  Everything else is derived: the
    image, the vectorised and the float resolvent (the root of v + lam F(v) = x by
    :func:`monotone.roots.scalar_root` / :func:`~monotone.roots.bracketed_roots` on the bracket
    ``bracket(x, lam)``, to |v + lam F(v) - x| <= ``resolvent_tol``·(|x| + lam |F(0)|), relative to
    the data, so units-free) and its slope
    1/(1 + lam F'(J x)).  Optional, for speed or non-monotone laws: ``bracket(x, lam)``
    (default: between x and x - lam F(x), valid for monotone F; a non-monotone law must give
    one), float versions ``scalar_value(v)``, ``scalar_derivative(v)``, ``scalar_bracket(x,
    lam)`` (math instead of numpy), ``lipschitz``, ``potential``, ``conic_potential``.
    """

    is_smooth = True
    exact_resolvent = False
    resolvent_tol = 1e-14

    def value(self, v):
        """F(v) elementwise for an array v (a required hook of a new smooth law)."""
        raise MissingHookError(f"{type(self).__name__} does not implement the required hook SmoothLaw.value(v)")

    def derivative(self, v):
        """F'(v) elementwise for an array v (a required hook of a new smooth law)."""
        raise MissingHookError(f"{type(self).__name__} does not implement the required hook "
                               "SmoothLaw.derivative(v)")

    def bracket(self, x, lam):
        """(lo, hi) with lo <= J_lam x <= hi.  For monotone F the root lies between x and
        x - lam F(x); a non-monotone law (gamma > 0) must override this hook."""
        if not self.monotone:
            raise MissingHookError(f"{type(self).__name__} is not monotone: implement the hook SmoothLaw.bracket(x, lam)")
        other = x - lam * self.value(x)
        return np.minimum(x, other), np.maximum(x, other)

    def scalar_value(self, v: float) -> float:
        """F(v) for one float v (through :meth:`value` unless a law overrides it for speed)."""
        return float(self.value(np.asarray(v)))

    def scalar_derivative(self, v: float) -> float:
        """F'(v) for one float v (through :meth:`derivative` unless overridden)."""
        return float(self.derivative(np.asarray(v)))

    def scalar_bracket(self, x: float, lam: float) -> tuple[float, float]:
        """A bracket [a, b] of the root of y + λF(y) = x for one float x (the default bracket for a monotone
        law: between x and x − λF(x))."""
        if type(self).bracket is SmoothLaw.bracket:      # the default bracket, on floats
            if not self.monotone:
                return self.bracket(x, lam)              # raises: a non-monotone law needs a bracket
            other = x - lam * self.scalar_value(x)
            return (x, other) if x <= other else (other, x)
        lo, hi = self.bracket(np.asarray(x), lam)
        return float(lo), float(hi)

    def _bounds(self, v):
        f = self.value(v)
        return f, f

    def _minimal(self, v):
        return self.value(v)

    def _resolvent(self, x, lam):
        check_step(self, lam)
        x = np.asarray(x, float)
        arr = self.size is not None                      # array parameters: aligned with x
        if x.size == 1 and np.ndim(lam) == 0 and not arr:
            return np.asarray(SmoothLaw.scalar_resolver(self)(float(x.reshape(-1)[0]), float(lam))).reshape(x.shape)
        lam_f = np.broadcast_to(np.asarray(lam, float), x.shape).ravel()
        xs = x.ravel()
        lo, hi = self.bracket(xs, lam_f)
        full = xs.copy() if arr else None

        def fun(v, idx):
            la = lam_f[idx]
            if arr:                                      # the entries' own parameters: F on the full vector
                full[idx] = v
                return v + la * self.value(full)[idx] - xs[idx], 1.0 + la * self.derivative(full)[idx]
            return v + la * self.value(v) - xs[idx], 1.0 + la * self.derivative(v)

        scale = np.abs(xs) + lam_f * self._abs_value_at_zero()   # relative to the data (|J x| <= it): units-free
        v, _ = bracketed_roots(fun, lo, hi, 0.5 * (lo + hi), self.resolvent_tol * scale, 4e-16 * scale,
                               name=type(self).__name__)
        return v.reshape(x.shape)

    def _abs_value_at_zero(self):
        """|F(0)| (per entry for array parameters): the data's offset in the resolvents' units-free
        tolerance, evaluated once per law (its parameters do not change)."""
        f0 = self.__dict__.get("_abs_f0")
        if f0 is None:
            f0 = self._abs_f0 = np.abs(self.value(np.zeros(1 if self.size is None else self.size)))
        return f0

    def scalar_resolver(self):
        val, der, br = self.scalar_value, self.scalar_derivative, self.scalar_bracket
        rtol, name = self.resolvent_tol, type(self).__name__
        f0 = float(self._abs_value_at_zero()[0])

        def resolver(x: float, lam: float, v0: float | None = None) -> float:
            lo, hi = br(x, lam)
            s = abs(x) + lam * f0                        # relative to the data: units-free (see resolvent)
            return scalar_root(lambda v: (v + lam * val(v) - x, 1.0 + lam * der(v)), lo, hi, v0,
                               tol=rtol * s, width=4e-16 * s, name=name)[0]
        return resolver

    def resolvent_slope(self, x, lam):
        """d/dx (I + lam F)⁻¹ x = 1 / (1 + lam F'(J x))."""
        v = self.resolvent_batch(x, lam)
        return 1.0 / (1.0 + lam * self.derivative(v))

    def slope(self, x, lam):
        """Alias of :meth:`resolvent_slope`."""
        return self.resolvent_slope(x, lam)
