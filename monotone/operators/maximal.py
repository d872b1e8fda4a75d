"""Maximal monotone operators (Def. 2.1) and their combinations.

Base class
----------
:class:`MaximalMonotone` is a relation A : X ⇉ X on a :class:`~monotone.operators.Space` that is
maximal monotone.  Every subclass provides

* ``image(x)``            -- the closed convex set Ax (Lemma 2.4), an :class:`EmptySet` outside dom A;
* ``in_domain(x)``        -- whether Ax is nonempty;
* ``resolve(x, lam)``     -- the resolvent J_lam x = (I + lam A)^{-1} x as a :class:`ResolventResult`
                             (value, whether it is exact or solver-accurate, tolerance, method);
* ``resolvent(x, lam)``   -- the value of ``resolve`` only;
* ``yosida(x, lam)``      -- A_lam x = (x - J_lam x) / lam;
* ``minimal_section(x)``  -- A°x, the element of Ax of least norm (Prop. 3.3, step 1).

Where the operators live
------------------------
==============================  ===================================================================
module                          operators (resolvent path)
==============================  ===================================================================
``monotone.operators.maximal``  MaximalMonotone; Product (blockwise), Translate (J_{lam A}(x - lam f)),
                                Scaled (J_{(c lam) A}), Inverse (Moreau: x - lam J_{A/lam}(x/lam)),
                                Sum (Linear(+Linear)(+f): linear solve; one nonlinear term (+f): its
                                resolvent; otherwise ``monotone.solvers.resolve_sum``)
``monotone.operators.linear``   Linear (LU solve of (I + lam M) y = x, cached per lam, exact)
``monotone.laws.scalar``        ScalarLaw -- the extension interface of scalar laws -- and SmoothLaw
``monotone.laws.piecewise``     Coulomb, Saturation, DeadZone, NormalCone, Relay, Zero (closed forms)
``monotone.laws.smooth``        MonotoneFunction (safeguarded Newton, ``monotone.roots``), FunnelBarrier
``monotone.laws.nemytskii``     Nemytskii (pointwise, vectorised per law object)
==============================  ===================================================================
``method="clarabel"`` on ScalarLaw / Nemytskii / Product delegates to
``monotone.solvers.prox_clarabel`` (the proximal QP/SOCP of the convex potential), reached
through the registry of :mod:`monotone.operators.resolvent` (no import of the solver modules here).
"""
from __future__ import annotations

from numbers import Real

import numpy as np
import scipy.sparse as sp

from .relation import ProductRelation, Relation, ScaledRelation, RelationSum, set_scale, set_sum, set_translate
from monotone.errors import ConvergenceError
from monotone.numbers import real_array, real_number
from .resolvent import ResolventResult, check_lambda, resolvent_path
from .sets import Box, ConvexSet, EmptySet, Point, ProductSet
from .spaces import ProductSpace, Space, as_space

__all__ = [
    "ResolventResult", "MaximalMonotone", "check_lambda", "ConvergenceError", "ZeroOperator",
    "Product", "Translate", "Scaled", "Inverse", "Sum", "cartesian", "same_space",
]


def same_space(X: Space, Y: Space) -> bool:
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
    plain :class:`~monotone.operators.Relation`), ``A.inverse()`` is maximal monotone again.
    """

    space: Space
    name = "A"
    #: structural flags read by :class:`Sum` and the solvers (no class-name tests): a linear
    #: operator x -> M x (``matrix``, ``require_monotone``), the zero operator
    is_linear = False
    is_zero = False

    # -- to be provided by subclasses -----------------------------------------------------------
    def image(self, x) -> ConvexSet:
        raise NotImplementedError

    def resolve(self, x, lam) -> ResolventResult:
        """The resolvent J_λ x = (I + λA)⁻¹ x as a :class:`ResolventResult` (value, exact, tol, method);
        every operator implements it."""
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
        """The dimension of the operator's space X."""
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




class ZeroOperator(MaximalMonotone):
    """The zero operator on X: dom = X, A x = {0}, resolvent the identity, inverse N_{0}
    (image X at 0, empty elsewhere).  :class:`monotone.laws.Zero` is its scalar-law form."""

    is_zero = True

    def __init__(self, X: Space | int = 1):
        self.space = as_space(X)

    @property
    def full_domain(self) -> bool:
        return True

    def image(self, x) -> ConvexSet:
        self._vec(x)
        return Point(np.zeros(self.space.dim))

    def resolve(self, x, lam, **kw) -> ResolventResult:
        """J_λ x = x: the resolvent of the zero operator is the identity (exact)."""
        check_lambda(lam)
        return ResolventResult(np.array(self._vec(x), dtype=float), exact=True, tol=0.0, method="identity")

    def domain_box(self):
        return np.full(self.dim, -np.inf), np.full(self.dim, np.inf)

    def _inverse_image(self, y):
        y = self._vec(y, "y")
        if np.any(y != 0):
            return EmptySet(self.dim)
        return Box(np.full(self.dim, -np.inf), np.full(self.dim, np.inf))

    def __repr__(self) -> str:
        return f"Zero({self.space!r})"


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
        """The resolvent of A_1 × ... × A_m, factor by factor on the blocks of x (``method="clarabel"``: one
        conic program)."""
        lam = check_lambda(lam)
        x = self._vec(x)
        if method == "clarabel":
            return resolvent_path("clarabel")(self, x, lam)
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
        fa = real_array("Translate: f", f)
        if fa.ndim == 0:
            fa = np.full(A.dim, float(fa))
        self.shift = self.space.check_vector(fa, "f")
        self.name = f"({A.name} + f)"

    def image(self, x):
        return set_translate(self.operator.image(x), self.shift)

    def resolve(self, x, lam, **kw) -> ResolventResult:
        """J_λ(A + f) x = J_λA(x − λ f)."""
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
        c = real_number("Scaled: c", c, kind="a number > 0", finite=False)
        if not np.isfinite(c) or c <= 0:
            raise ValueError(f"Scaled: c must be finite and > 0 (c A is maximal monotone only for c > 0), got {c}")
        self.operator, self.c = A, c
        self.space = A.space
        self.name = f"{c}*{A.name}"

    def image(self, x):
        return set_scale(self.c, self.operator.image(x))

    def resolve(self, x, lam, **kw) -> ResolventResult:
        """J_λ(cA) x = J_(cλ)A x."""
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
        """J_λ(A⁻¹) x = x − λ J_(1/λ)A(x/λ) (the Moreau identity); its tol is λ times the inner one."""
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
    for a single nonlinear term; otherwise ``monotone.solvers.resolve_sum``.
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
            if not same_space(t.space, space):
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
            elif t.is_zero:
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
            if t.is_linear:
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

    def linear_part(self) -> MaximalMonotone | None:
        """The sum of the Linear terms as one Linear (sparse if any is sparse), or None."""
        if not self._linear_built:
            lin = [t for t in self.terms if t.is_linear]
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
                self._linear = type(lin[0])(self.space, M, name="+".join(t.name for t in lin))
            self._linear_built = True
        return self._linear

    def nonlinear_part(self) -> MaximalMonotone | None:
        """The non-Linear terms plus the constant shift as one operator (a single term, a Sum,
        wrapped in Translate if there is a shift), or None if there is nothing besides the linear part."""
        rest = [t for t in self.terms if not t.is_linear]
        if not rest:
            op = None
        elif len(rest) == 1:
            op = rest[0]
        else:
            op = Sum(*rest, check=False)
        if self.shift is not None:
            op = Translate(ZeroOperator(self.space) if op is None else op, self.shift)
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
        """(I + lam A)^{-1} x: exact for the trivial cases, else ``monotone.solvers.resolve_sum``."""
        lam = check_lambda(lam)
        x = self._vec(x)
        rhs = x if self.shift is None else x - lam * self.shift
        L = self.linear_part()
        rest = [t for t in self.terms if not t.is_linear]
        if method in (None, "exact", "closed"):
            if not rest:
                if L is None:
                    return ResolventResult(rhs.copy(), exact=True, tol=0.0, method="identity")
                r = L.resolve(rhs, lam)
                r.method = "linear solve (LU) of the summed linear part"
                return r
            if L is None and len(rest) == 1:
                return rest[0].resolve(rhs, lam)
        return resolvent_path("sum")(self, x, lam, method=method)

    def __repr__(self) -> str:
        s = " + ".join(repr(t) for t in self.terms)
        return f"Sum({s}{' + f' if self.shift is not None else ''})"


def cartesian(*factors: Relation) -> Relation:
    """The Cartesian product A_1 × ... × A_m.  For maximal monotone factors this is the maximal
    monotone :class:`Product`; otherwise a :class:`~monotone.operators.ProductRelation`."""
    if factors and all(isinstance(f, MaximalMonotone) for f in factors):
        return Product(*factors)
    return ProductRelation(*factors)
