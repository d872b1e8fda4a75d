"""Implicit Euler (Evans) schemes for evolution inclusions  x'(t) ∈ -A_t x(t) + f(t).

Paper §2.1: Definition 2.4 (strong and generalised solutions), the scheme (2.2),
Remark 2.6 (inhomogeneities) and Theorem 2.6 (existence, Barbu / Evans).

* :class:`Partition` -- a partition 0 = t_0 < t_1 < ... < t_n = T (Def. 2.4 (b)), uniform or
  arbitrary, with nested refinement and mesh size max_k h_k.
* :func:`implicit_euler` -- the scheme (2.2), one resolvent per step,
  ``x_k = J_{h_k A_{t_k}}(x_{k-1} + h_k f_k)``  (Remark 2.6: f treated explicitly in the
  resolvent argument, f_k = f(t_k) or the cell average), and the θ-variant on a linear part.
* :class:`Trajectory` -- the iterates together with the step function x^n of Def. 2.4
  (x^n(0) = x_0, x^n(s) = x_k on (t_{k-1}, t_k]), the exact uniform distance between two step
  functions, difference quotients and their discrete W^{1,1} seminorm.
* :func:`convergence_study` -- errors in sup_t ||.||_X under refinement and observed orders.

Numbering follows docs/architecture.md; in the LaTeX source (one shared theorem counter) these
are Def. 2.5 (``def:sol``), Remark 2.8 (``rem:inhomogeneities``) and Thm 2.7 (``thm:barbu-evans``);
the scheme is ``eq:discsscheme`` (2.2) in both.
"""
from __future__ import annotations

import time as _time
from dataclasses import dataclass, field
from typing import Any, Callable, Sequence

import numpy as np

from monotone.numbers import real_array, real_number
from monotone.errors import ConvergenceError, NonFiniteError
from monotone.operators.linear import Linear
from monotone.operators.maximal import MaximalMonotone
from monotone.laws.scalar import ScalarLaw
from monotone.operators.spaces import Space

__all__ = ["Partition", "Trajectory", "implicit_euler", "ConvergenceStudy", "convergence_study", "observed_orders",
           "NonFiniteError"]


def _first_nonfinite(a: np.ndarray) -> int | None:
    bad = np.flatnonzero(~np.isfinite(a))
    return int(bad[0]) if bad.size else None


# ----------------------------------------------------------------------------------------------
# partitions
# ----------------------------------------------------------------------------------------------
def _short(x: float) -> str:
    """5e7 for 5e+07."""
    return f"{x:.0e}".replace("e+0", "e").replace("e+", "e")


class Partition:
    """A partition  P: 0 = t_0 < t_1 < ... < t_n = T  of [0, T] (Def. 2.4 (b)).

    Parameters
    ----------
    t:
        A 1-D strictly increasing finite array with ``t[0] == 0`` and at least two points.

    Attributes: ``t`` (the points), ``T``, ``n`` (number of steps), ``steps`` (h_k = t_k - t_{k-1},
    length n) and ``mesh`` (max_k h_k, the quantity that must tend to 0 in Def. 2.4).
    """

    def __init__(self, t: Sequence[float] | np.ndarray):
        if isinstance(t, Partition):
            t = t.t
        a = np.asarray(t, dtype=float)
        if a.ndim != 1 or a.size < 2:
            raise ValueError(f"t must be a 1-D array with at least 2 points (a partition), got shape {a.shape}")
        if not np.all(np.isfinite(a)):
            raise ValueError("t must be finite")
        if a[0] != 0.0:
            raise ValueError(f"t must start at 0 (a partition 0 = t_0 < ... < t_n = T), got t[0] = {a[0]}")
        h = np.diff(a)
        if np.any(h <= 0):
            k = int(np.argmax(h <= 0)) + 1
            raise ValueError(f"t must be strictly increasing; violated at index {k}: t[{k}] = {a[k]} <= t[{k-1}] = {a[k-1]}")
        self.t = a
        self.t.setflags(write=False)

    @classmethod
    def uniform(cls, T: float, n: int) -> "Partition":
        """The uniform partition of [0, T] into ``n`` steps of length T/n."""
        T = float(T)
        if not np.isfinite(T) or T <= 0:
            raise ValueError(f"T must be finite and > 0, got {T}")
        if int(n) != n or n < 1:
            raise ValueError(f"n must be a positive integer (number of steps), got {n}")
        n = int(n)
        t = T * (np.arange(n + 1) / n)
        t[-1] = T
        return cls(t)

    #: the largest number of steps :meth:`step_count` accepts (the arrays of a run are O(n))
    MAX_STEPS = 50_000_000

    @staticmethod
    def step_count(T, dt, *, rule: str = "ceil", what: str = "dt", dt_above_T: str = "error",
                   max_steps: int | None = None) -> tuple[float, float, int]:
        """Validate a horizon ``T`` and a step ``dt`` and return (T, dt, n), the number of steps
        of the uniform partition of [0, T] with step T/n (Def. 2.4 (b)).

        ``rule="ceil"``: n = ceil(T/dt) (to 1e-9), so the step T/n is at most dt;
        ``rule="exact"``: T must be an integer multiple of dt (to 1e-9 relative), n = T/dt.
        ``dt_above_T``: "error" (dt > T is refused) or "one step" (n >= 1: the step is then T).
        ``max_steps`` (default :attr:`MAX_STEPS` = 5e7) bounds T/dt.  ``what`` is the name of
        the step in the messages.  Every failure is a ValueError naming T or ``what`` and the
        condition."""
        T = real_number("T", T, kind="a number", finite=False)  # no str, bool, complex
        dt = real_number(what, dt, kind="a number", finite=False)
        if not np.isfinite(T) or T <= 0:
            raise ValueError(f"T must be finite and > 0, got {T}")
        if not np.isfinite(dt) or dt <= 0:
            raise ValueError(f"{what} must be finite and > 0, got {dt}")
        if rule == "exact":
            n = int(round(T / dt))
            if n < 1 or abs(n * dt - T) > 1e-9 * T:
                raise ValueError(f"T must be an integer multiple of {what}: T/dt = {T / dt:.12g}")
            return T, dt, n
        if rule != "ceil":
            raise ValueError(f"rule must be 'ceil' or 'exact', got {rule!r}")
        if dt > T and dt_above_T == "error":
            raise ValueError(f"{what} must be <= T, got {what}={dt}, T={T}")
        limit = Partition.MAX_STEPS if max_steps is None else int(max_steps)
        if not T / dt <= limit:
            raise ValueError(f"T/{what} = {T / dt:.3g} steps is too many (limit {_short(limit)}): {what} must be "
                             f">= T/{_short(limit)}, got {what}={dt:g}")
        return T, dt, max(1, int(np.ceil(T / dt - 1e-9)))

    @classmethod
    def from_step(cls, T, dt, **kw) -> "Partition":
        """The uniform partition of [0, T] with n = :meth:`step_count` (T, dt, **kw) steps
        (points ``linspace(0, T, n + 1)``: t_k = k·(T/n), t_n = T exactly)."""
        T, _, n = cls.step_count(T, dt, **kw)
        return cls(np.linspace(0.0, T, n + 1))

    @property
    def T(self) -> float:
        """The final time t_n."""
        return float(self.t[-1])

    @property
    def n(self) -> int:
        """The number of steps n."""
        return self.t.size - 1

    @property
    def steps(self) -> np.ndarray:
        """The step sizes h_k = t_k − t_(k−1), k = 1..n."""
        return np.diff(self.t)

    @property
    def mesh(self) -> float:
        """max_k (t_k - t_{k-1})."""
        return float(np.max(self.steps))

    def refine(self, k: int) -> "Partition":
        """The nested refinement splitting every step into ``k`` equal substeps.

        The old points are kept bit for bit, so step functions on the two partitions can be
        compared exactly (:meth:`Trajectory.sup_distance`).
        """
        if int(k) != k or k < 1:
            raise ValueError(f"k must be a positive integer (substeps per step), got {k}")
        k = int(k)
        if k == 1:
            return Partition(self.t.copy())
        a, h = self.t[:-1], self.steps
        frac = np.arange(k) / k
        inner = (a[:, None] + h[:, None] * frac[None, :]).ravel()
        t = np.concatenate([inner, [self.t[-1]]])
        t[::k] = self.t  # exact old points
        return Partition(t)

    def __len__(self) -> int:
        return self.t.size

    def __array__(self, dtype=None, copy=None):
        return self.t if dtype is None else self.t.astype(dtype)

    def __repr__(self) -> str:
        return f"Partition(T={self.T:g}, n={self.n}, mesh={self.mesh:.3g})"


# ----------------------------------------------------------------------------------------------
# trajectories (step functions of Def. 2.4)
# ----------------------------------------------------------------------------------------------
def _row_norms(space: Space | None, d: np.ndarray) -> np.ndarray:
    """||d_k||_X for every row of a 2-D array."""
    d = np.asarray(d, dtype=float)
    if space is None:
        return np.sqrt(np.sum(d * d, axis=1))
    if space.is_diagonal:
        return np.sqrt(np.maximum(np.sum(space.weights * d * d, axis=1), 0.0))
    W = space.gram_matrix()
    return np.sqrt(np.maximum(np.einsum("ki,ij,kj->k", d, W, d), 0.0))


@dataclass
class Trajectory:
    """Iterates x_0, ..., x_n of a time-stepping scheme on a partition, as the step function of
    Def. 2.4:  x^n(0) = x_0,  x^n(s) = x_k for s in (t_{k-1}, t_k].

    ``times`` has shape (n+1,), ``values`` shape (n+1, dim).  Norms are those of ``space`` (the
    Hilbert space X; Euclidean if None).  ``info`` records how the resolvents were computed
    (methods, whether all were exact, the largest reported solver tolerance, iterations).
    """

    times: np.ndarray
    values: np.ndarray
    space: Space | None = None
    info: dict[str, Any] = field(default_factory=dict)

    def __post_init__(self):
        self.times = Partition(self.times).t
        v = np.asarray(self.values, dtype=float)
        if v.ndim == 1:
            v = v[:, None]
        if v.ndim != 2 or v.shape[0] != self.times.size:
            raise ValueError(f"values must have shape (len(times), dim) = ({self.times.size}, dim), got {v.shape}")
        if self.space is not None and self.space.dim != v.shape[1]:
            raise ValueError(f"values have dim {v.shape[1]} but space has dim {self.space.dim}")
        self.values = v

    # -- basic shape --------------------------------------------------------------------------
    @property
    def partition(self) -> Partition:
        """The partition of the trajectory's times."""
        return Partition(self.times)

    @property
    def dim(self) -> int:
        """The dimension of the state x_k."""
        return self.values.shape[1]

    @property
    def n(self) -> int:
        """The number of steps n."""
        return self.times.size - 1

    @property
    def T(self) -> float:
        """The final time t_n."""
        return float(self.times[-1])

    @property
    def steps(self) -> np.ndarray:
        """The step sizes h_k."""
        return np.diff(self.times)

    @property
    def mesh(self) -> float:
        """The mesh max_k h_k of the partition."""
        return float(np.max(self.steps))

    @property
    def final(self) -> np.ndarray:
        """The final state x_n."""
        return self.values[-1]

    def norm(self, x) -> np.ndarray | float:
        """||x||_X of a vector, or of every row of a 2-D array."""
        x = np.asarray(x, dtype=float)
        if x.ndim == 1:
            return float(_row_norms(self.space, x[None, :])[0])
        return _row_norms(self.space, x)

    # -- the step function ----------------------------------------------------------------------
    def index(self, s) -> np.ndarray | int:
        """k with s in (t_{k-1}, t_k] (k = 0 for s = 0): the step of Def. 2.4 containing s."""
        sa = np.asarray(s, dtype=float)
        if np.any(~np.isfinite(sa)) or np.any(sa < 0) or np.any(sa > self.T):
            raise ValueError(f"s must lie in [0, T] = [0, {self.T}]")
        k = np.searchsorted(self.times, sa, side="left")
        return int(k) if sa.ndim == 0 else k

    def __call__(self, s) -> np.ndarray:
        """x^n(s): x_0 at s = 0 and x_k on (t_{k-1}, t_k] (Def. 2.4).  Shape (dim,) or (len(s), dim)."""
        return self.values[self.index(s)]

    def sup_distance(self, other: "Trajectory") -> float:
        """sup_{t in [0,T]} ||x^n(t) - y^m(t)||_X for two step functions, exactly.

        On each cell of the union of the two partitions both step functions are constant, so
        the supremum is a maximum over those cells (and t = 0).  Both must live on [0, T] with
        the same T and dimension.
        """
        if not isinstance(other, Trajectory):
            raise ValueError("other must be a Trajectory")
        if other.dim != self.dim:
            raise ValueError(f"other has dim {other.dim}, expected {self.dim}")
        if not np.isclose(other.T, self.T, rtol=1e-12, atol=0.0):
            raise ValueError(f"other lives on [0, {other.T}], expected the same T = {self.T}")
        T = min(self.T, other.T)
        u = np.union1d(self.times, other.times)
        u = u[u < T]
        # representative points: 0, and the midpoint of every cell of the union partition
        right = np.append(u[1:], T)
        mids = 0.5 * (u + right)
        ia = np.minimum(np.searchsorted(self.times, mids, side="left"), self.n)
        ib = np.minimum(np.searchsorted(other.times, mids, side="left"), other.n)
        diff = np.vstack([self.values[0] - other.values[0], self.values[ia] - other.values[ib]])
        return float(np.max(_row_norms(self.space, diff)))

    def sup_error(self, exact: Callable[[float], Any], samples_per_step: int = 4) -> float:
        """sup_t ||x^n(t) - x(t)||_X against a function ``exact(t)`` (a reference solution).

        Each cell (t_{k-1}, t_k] is sampled at its right end point, at the right limit at
        t_{k-1} (evaluated at t_{k-1}; ``exact`` is assumed continuous) and at
        ``samples_per_step`` interior points; this is the exact supremum whenever the
        reference is monotone on every cell in every component of the error.
        """
        if int(samples_per_step) != samples_per_step or samples_per_step < 0:
            raise ValueError(f"samples_per_step must be a non-negative integer, got {samples_per_step}")
        frac = np.linspace(0.0, 1.0, int(samples_per_step) + 2)
        a, h = self.times[:-1], self.steps
        s = (a[:, None] + h[:, None] * frac[None, :]).ravel()
        k = np.repeat(np.arange(1, self.n + 1), frac.size)
        ref = np.array([np.atleast_1d(np.asarray(exact(si), dtype=float)) for si in s])
        if ref.shape[1] != self.dim:
            raise ValueError(f"exact(t) must return vectors of length {self.dim}, got {ref.shape[1]}")
        if not np.all(np.isfinite(ref)):
            raise ValueError("exact(t) returned non-finite values")
        err = _row_norms(self.space, self.values[k] - ref)
        e0 = self.norm(self.values[0] - np.atleast_1d(np.asarray(exact(0.0), dtype=float)))
        return float(max(np.max(err), e0))

    # -- regularity -----------------------------------------------------------------------------
    def difference_quotients(self) -> np.ndarray:
        """(x_k - x_{k-1}) / h_k, k = 1..n, shape (n, dim): the discrete derivative (the element
        of -A_{t_k}(x_k) + f_k selected by the scheme)."""
        return np.diff(self.values, axis=0) / self.steps[:, None]

    def w11_seminorm(self) -> float:
        """sum_k h_k ||(x_k - x_{k-1})/h_k||_X: the discrete W^{1,1}([0,T], X) seminorm.

        Bounded under refinement for a strong solution (Def. 2.4 (a)); growing under refinement
        signals a generalised solution that is not W^{1,1}.
        """
        return float(np.sum(_row_norms(self.space, np.diff(self.values, axis=0))))

    def w11_norm(self) -> float:
        """sum_k h_k (||x_k||_X + ||(x_k - x_{k-1})/h_k||_X): discrete W^{1,1} norm of x^n."""
        return float(np.sum(self.steps * _row_norms(self.space, self.values[1:]))) + self.w11_seminorm()

    # -- export --------------------------------------------------------------------------------
    def to_pandas(self, columns: Sequence[str] | None = None):
        """A ``pandas.DataFrame`` indexed by t with one column per component (x0, x1, ...)."""
        import pandas as pd

        if columns is None:
            columns = [f"x{i}" for i in range(self.dim)]
        if len(columns) != self.dim:
            raise ValueError(f"columns must have {self.dim} names, got {len(columns)}")
        return pd.DataFrame(self.values, index=pd.Index(self.times, name="t"), columns=list(columns))

    def __repr__(self) -> str:
        return f"Trajectory(n={self.n}, T={self.T:g}, dim={self.dim}, mesh={self.mesh:.3g})"


# ----------------------------------------------------------------------------------------------
# the scheme (2.2)
# ----------------------------------------------------------------------------------------------
_GAUSS_CACHE: dict[int, tuple[np.ndarray, np.ndarray]] = {}


def _gauss(q: int) -> tuple[np.ndarray, np.ndarray]:
    if q not in _GAUSS_CACHE:
        x, w = np.polynomial.legendre.leggauss(q)
        _GAUSS_CACHE[q] = (0.5 * (x + 1.0), 0.5 * w)  # on [0, 1]
    return _GAUSS_CACHE[q]


def _space_of(op) -> Space:
    sp_ = getattr(op, "space", None)
    if isinstance(sp_, Space):
        return sp_
    if isinstance(op, ScalarLaw):
        return Space(1, name="R")
    raise ValueError(f"A must be a MaximalMonotone operator with a .space (got {type(op).__name__})")


def _vec(v, dim: int, name: str, finite: bool = True) -> np.ndarray:
    a = np.atleast_1d(real_array(name, v)).ravel()
    if a.size != dim:
        raise ValueError(f"{name} must have length {dim} (the dimension of X), got {a.size}")
    if finite and not np.all(np.isfinite(a)):
        raise ValueError(f"{name} must be finite")
    return a


def _inhomogeneity(f, t: np.ndarray, dim: int, f_mode: str, antiderivative, quad_points: int) -> np.ndarray | None:
    """The step values f_1..f_n of Remark 2.6, shape (n, dim), or None."""
    n = t.size - 1
    h = np.diff(t)
    if antiderivative is not None:
        if f is not None:
            raise ValueError("give either f or antiderivative, not both")
        Fv = np.array([_vec(antiderivative(s), dim, "antiderivative(t)", False) for s in t])
        return np.diff(Fv, axis=0) / h[:, None]
    if f is None:
        return None
    if not callable(f):
        arr = np.asarray(f, dtype=float)
        if arr.ndim == 1 and dim == 1:
            arr = arr[:, None]
        if arr.shape != (n, dim):
            raise ValueError(f"f given as an array must hold the step values f_1..f_n with shape ({n}, {dim}), got {arr.shape}")
        if not np.all(np.isfinite(arr)):
            k, i = np.argwhere(~np.isfinite(arr))[0]
            raise ValueError(f"f must be finite: the step value f_{k + 1}[{i}] = {arr[k, i]} is not")
        return arr.copy()
    if f_mode == "point":
        return np.array([_vec(f(s), dim, "f(t)", False) for s in t[1:]])
    if f_mode == "average":
        integral = getattr(f, "integral", None)
        if callable(integral):
            return np.array([_vec(integral(a, b), dim, "f.integral(a, b)", False) for a, b in zip(t[:-1], t[1:])]) / h[:, None]
        if int(quad_points) != quad_points or quad_points < 1:
            raise ValueError(f"quad_points must be a positive integer, got {quad_points}")
        xg, wg = _gauss(int(quad_points))
        out = np.zeros((n, dim))
        for k in range(n):
            for xi, wi in zip(xg, wg):
                out[k] += wi * _vec(f(t[k] + xi * h[k]), dim, "f(t)", False)
        return out
    raise ValueError(f"f_mode must be 'point' or 'average', got {f_mode!r}")


def _theta_split(op, theta: float):
    """(L matrix, operator θL + B) for the θ-variant; op must be a Linear or a Sum with a linear part."""
    if isinstance(op, Linear):
        L, B = op, None
    elif hasattr(op, "linear_part") and hasattr(op, "nonlinear_part"):
        L, B = op.linear_part(), op.nonlinear_part()
    else:
        raise ValueError("theta != 1 needs A (or every A_t) to be a Linear or a Sum with a linear part "
                         "(A = Linear(X, M) + B); got " + type(op).__name__)
    if L is None:
        raise ValueError("theta != 1 needs A to have a linear part (Sum.linear_part() returned None)")
    M = L.matrix
    thL = Linear(L.space, theta * M)
    implicit = thL if B is None else thL + B
    return M, implicit


def implicit_euler(A, x0, t, f=None, *, f_mode: str = "point", antiderivative=None, quad_points: int = 3,
                   theta: float = 1.0, return_trajectory: bool = False):
    """The implicit Euler (Evans) scheme (2.2) for  x'(t) ∈ -A_t x(t) + f(t),  x(0) = x0.

    One resolvent per step (Def. 2.4 (b), Remark 2.6):

        x_k = J_{h_k A_{t_k}}(x_{k-1} + h_k f_k),   J_{λA} = (I + λA)^{-1},  h_k = t_k - t_{k-1}.

    Parameters
    ----------
    A:
        A :class:`~monotone.operators.MaximalMonotone` operator, or a callable ``t -> A_t``
        returning one (the non-autonomous problem (2.1)).  Only ``A.resolve(x, lam)`` is used.
    x0:
        Initial value in X (a float for scalar laws).
    t:
        The partition: a 1-D increasing array starting at 0, or a :class:`Partition`.
    f:
        The inhomogeneity of Remark 2.6: a callable ``t -> f(t)`` in X, or an array of shape
        (n, dim) holding the step values f_1..f_n directly.  ``None`` means f = 0.
    f_mode:
        ``"point"``: f_k = f(t_k) (the choice of Evans' proof, Remark 2.6).  ``"average"``:
        f_k = (1/h_k) ∫_{t_{k-1}}^{t_k} f, exactly if ``f`` has a method ``integral(a, b)``,
        otherwise by a ``quad_points``-point Gauss-Legendre rule (exact for polynomials of
        degree 2*quad_points - 1).  Both step functions f^n converge to f in L^1, so both give
        the same limit (Remark 2.6).
    antiderivative:
        Instead of ``f``, a primitive F with F' = f: then f_k = (F(t_k) - F(t_{k-1}))/h_k, the
        exact cell average (works for f in L^1 only, e.g. discontinuous f).
    theta:
        In [1/2, 1].  For theta < 1, A (every A_t) must be ``Linear(X, L)`` or a Sum with a
        linear part L and set-valued part B; the step is then
        x_k = J_{h_k(θL + B)}(x_{k-1} - h_k(1-θ) L x_{k-1} + h_k f_k)
        (θ = 1/2: Crank-Nicolson on L, which conserves ||x|| for skew L, while B stays fully
        implicit).  theta >= 1/2 keeps the linear step nonexpansive for monotone L.
    return_trajectory:
        Return a :class:`Trajectory` instead of the array of iterates.

    Returns
    -------
    ndarray of shape (n+1, dim) with rows x_0..x_n (dim = 1 for scalar laws), or a
    :class:`Trajectory`.

    Raises
    ------
    ValueError for malformed input.  :class:`NonFiniteError` (a ``SolverFailure``) at the first step
    k where a NaN/inf appears in f_k, in the resolvent argument or in the resolvent's value,
    with ``step``, ``t`` = t_k and the ``component`` index.  ``ConvergenceError`` when the
    resolvent's solver fails (clarabel status other than Solved, Douglas--Rachford cap), with the
    step k, t_k and the solver's ``status`` in the message and as attributes.
    """
    P = Partition(t)
    tt = P.t
    h = P.steps
    theta = float(theta)
    if not (0.5 <= theta <= 1.0):
        raise ValueError(f"theta must lie in [1/2, 1] (theta < 1/2 is not nonexpansive on the linear part), got {theta}")
    time_dependent = not isinstance(A, MaximalMonotone)
    if time_dependent and not callable(A):
        raise ValueError("A must be a MaximalMonotone operator or a callable t -> A_t")
    A0 = A(float(tt[0])) if time_dependent else A
    if not isinstance(A0, MaximalMonotone):
        raise ValueError(f"A(t) must return a MaximalMonotone operator, got {type(A0).__name__}")
    space = _space_of(A0)
    dim = space.dim
    x = _vec(x0, dim, "x0")
    fk = _inhomogeneity(f, tt, dim, f_mode, antiderivative, quad_points)
    if f is None and antiderivative is None and f_mode not in ("point", "average"):
        raise ValueError(f"f_mode must be 'point' or 'average', got {f_mode!r}")

    scalar = isinstance(A0, ScalarLaw) and dim == 1
    xs = np.empty((P.n + 1, dim))
    xs[0] = x
    methods: set[str] = set()
    exact, tol, iters = True, 0.0, 0
    cache_op, cache_split = None, None
    for k in range(1, P.n + 1):
        op = A(float(tt[k])) if time_dependent else A
        with np.errstate(over="ignore", invalid="ignore"):  # an overflow is detected and reported below
            y = x if fk is None else x + h[k - 1] * fk[k - 1]
        if theta != 1.0:
            if op is not cache_op:
                cache_split, cache_op = _theta_split(op, theta), op
            M, implicit = cache_split
            y = y - h[k - 1] * (1.0 - theta) * (M @ x)
            op_k = implicit
        else:
            op_k = op
        if fk is not None and (i := _first_nonfinite(fk[k - 1])) is not None:
            raise NonFiniteError(f"implicit_euler: non-finite inhomogeneity f_k[{i}] = {fk[k - 1][i]} at step "
                                 f"k={k} (t={float(tt[k])!r})", step=k, t=float(tt[k]), component=i, source="f")
        if (i := _first_nonfinite(y)) is not None:  # x_{k-1} + h_k f_k overflowed
            raise NonFiniteError(f"implicit_euler: non-finite resolvent argument component {i} "
                                 f"(x_{{k-1}} + h_k f_k = {y[i]}) at step k={k} (t={float(tt[k])!r})",
                                 step=k, t=float(tt[k]), component=i, source="argument")
        try:
            res = op_k.resolve(y[0] if scalar else y, h[k - 1])
        except ConvergenceError as exc:
            status = getattr(exc, "status", None)
            err = ConvergenceError(f"implicit_euler: resolvent at step k={k} (t={float(tt[k])!r}, h={h[k - 1]:g}) "
                                   f"failed" + (f" with solver status {status}" if status else "") + f": {exc}")
            err.step, err.t, err.status = k, float(tt[k]), status
            err.iterations, err.method = getattr(exc, "iterations", None), getattr(exc, "method", None)
            raise err from exc
        xn = np.atleast_1d(np.asarray(res.value, dtype=float)).ravel()
        if xn.size != dim:
            raise ValueError(f"resolvent of A_t at step k={k} (t={tt[k]:g}) returned a value of length "
                             f"{xn.size}, expected {dim} ({res.method})")
        if (i := _first_nonfinite(xn)) is not None:
            raise NonFiniteError(f"implicit_euler: resolvent of A_t at step k={k} (t={float(tt[k])!r}) returned a "
                                 f"non-finite value x_k[{i}] = {xn[i]} ({res.method})",
                                 step=k, t=float(tt[k]), component=i, source="resolvent")
        methods.add(res.method)
        exact = exact and bool(res.exact)
        tol = max(tol, float(res.tol))
        iters += int(res.iterations)
        xs[k] = xn
        x = xn
    if not return_trajectory:
        return xs
    info = {"methods": sorted(methods), "exact": exact, "max_tol": tol, "iterations": iters, "theta": theta,
            "f_mode": None if (f is None and antiderivative is None) else ("average" if antiderivative is not None else f_mode)}
    return Trajectory(tt, xs, space, info)


# ----------------------------------------------------------------------------------------------
# convergence studies
# ----------------------------------------------------------------------------------------------
@dataclass
class ConvergenceStudy:
    """Errors in sup_t ||.||_X under refinement (Def. 2.4: uniform convergence of x^n).

    ``mode`` is ``"exact"`` (against a callable reference solution), ``"reference"`` (against a
    fine :class:`Trajectory`) or ``"successive"`` (e_j = sup||x^{j+1} - x^j||, attributed to
    level j).  ``orders[j] = log(e_j/e_{j+1}) / log(h_j/h_{j+1})`` (log2 of the error ratio for
    factor-2 refinement), length len(errors) - 1.  ``runtimes`` are the wall-clock seconds of each
    solve.
    """

    mesh: np.ndarray
    steps: np.ndarray
    errors: np.ndarray
    orders: np.ndarray
    mode: str
    runtimes: np.ndarray
    trajectories: list = field(default_factory=list, repr=False)
    metric: str = "sup"

    @property
    def observed_order(self) -> float:
        """The order between the two finest levels."""
        if self.orders.size == 0:
            raise ValueError("observed_order needs at least two error values")
        return float(self.orders[-1])

    def fitted_order(self) -> float:
        """Least-squares slope of log(error) against log(mesh) over all levels with error > 0."""
        ok = self.errors > 0
        if np.count_nonzero(ok) < 2:
            raise ValueError("fitted_order needs at least two positive errors")
        return float(np.polyfit(np.log(self.mesh[ok]), np.log(self.errors[ok]), 1)[0])

    def to_pandas(self):
        """The study as a pandas DataFrame: steps, mesh, sup-error, observed order, wall time per level."""
        import pandas as pd

        orders = np.concatenate([[np.nan], self.orders])
        return pd.DataFrame({"steps": self.steps, "mesh": self.mesh, "error": self.errors, "order": orders,
                             "runtime_s": self.runtimes[: self.errors.size]})

    def table(self) -> str:
        """The study as a plain-text table (steps, mesh, sup-error, order, time)."""
        head = f"{'steps':>8} {'mesh':>11} {'sup-error':>11} {'order':>6} {'time [s]':>9}"
        rows = [head, "-" * len(head)]
        for j in range(self.errors.size):
            o = "" if j == 0 else f"{self.orders[j - 1]:6.2f}"
            rows.append(f"{self.steps[j]:8d} {self.mesh[j]:11.4e} {self.errors[j]:11.4e} {o:>6} {self.runtimes[j]:9.3f}")
        return "\n".join(rows)

    def __str__(self) -> str:
        return f"convergence study ({self.mode}, {self.metric} norm):\n" + self.table()


def observed_orders(errors, mesh) -> np.ndarray:
    """Observed convergence orders between successive levels of a refinement,
    p_j = log(e_j/e_{j+1}) / log(h_j/h_{j+1}) (for a factor-2 refinement log2 of the error ratio),
    length len(errors) − 1 (empty for one level); nan where an error is 0 or not finite.

    ``errors``: the errors (or the differences between successive levels), coarse to fine;
    ``mesh``: the mesh sizes h_j of the levels (same length), or one number r > 1, the
    refinement ratio h_j/h_{j+1} of every level.  The one home of this formula
    (:class:`ConvergenceStudy` and every study built on this package)."""
    e = np.asarray(errors, float)
    if e.ndim != 1 or e.size < 1:
        raise ValueError(f"errors must be a non-empty 1-D sequence, got shape {e.shape}")
    m = np.asarray(mesh, float)
    if m.ndim == 0:
        if not (np.isfinite(m) and m > 1.0):
            raise ValueError(f"mesh as a refinement ratio must be a finite number > 1, got {mesh!r}")
        logr = np.full(e.size - 1, np.log(m))
    else:
        if m.shape != e.shape:
            raise ValueError(f"mesh must be a number or have the shape of errors {e.shape}, got {m.shape}")
        with np.errstate(divide="ignore", invalid="ignore"):
            logr = np.log(m[:-1] / m[1:])
    with np.errstate(divide="ignore", invalid="ignore"):
        o = np.log(e[:-1] / e[1:]) / logr
    o[~np.isfinite(o)] = np.nan
    return o


def convergence_study(solve: Callable, partitions: Sequence | Partition, reference=None, *, levels: int | None = None,
                      factor: int = 2, norm: Callable | None = None, samples_per_step: int = 4,
                      metric: str = "sup") -> ConvergenceStudy:
    """Run ``solve`` on a sequence of partitions and measure sup_t ||x^n(t) - x(t)||_X.

    Parameters
    ----------
    solve:
        ``solve(partition) -> Trajectory`` (an array of iterates (n+1, dim) is accepted too, and
        then measured in the Euclidean norm unless ``norm`` is given).
    partitions:
        Partitions or time arrays, coarse to fine (e.g. ``[P.refine(2**j) for j in range(5)]``), or
        a single base :class:`Partition` together with ``levels``: then the nested refinements
        ``base.refine(factor**j)``, j = 0..levels-1, are used.
    reference:
        ``None`` -- errors between successive levels (len(partitions) - 1 errors);
        a callable ``t -> x(t)`` -- an exact solution (see :meth:`Trajectory.sup_error`);
        a :class:`Trajectory` -- a fine reference solution (exact step-function distance).
    norm:
        Optional vector norm replacing ||.||_X (applied to every difference).
    metric:
        ``"sup"`` (default): sup_t of the step functions, the convergence of Def. 2.4 -- at best
        first order, since a step function is O(h) from any non-constant continuous function.
        ``"nodes"``: max_k ||x_k - x(t_k)||_X at the nodes (reference Trajectories are read at
        the same nodes, so the partitions must be nested); this reveals the second order of
        the θ = 1/2 variant on smooth problems.

    Observed orders use the general formula log(e_j/e_{j+1}) / log(h_j/h_{j+1}) with h the mesh.
    """
    if isinstance(partitions, Partition):
        if levels is None or int(levels) != levels or levels < 2:
            raise ValueError(f"levels must be an integer >= 2 when a single base Partition is given, got {levels}")
        if int(factor) != factor or factor < 2:
            raise ValueError(f"factor must be an integer >= 2, got {factor}")
        partitions = [partitions.refine(int(factor) ** j) for j in range(int(levels))]
    elif levels is not None:
        raise ValueError("levels is only used with a single base Partition")
    parts = [Partition(p) for p in partitions]
    if len(parts) < 2:
        raise ValueError("partitions must hold at least two partitions (coarse to fine)")
    mesh = np.array([p.mesh for p in parts])
    if np.any(np.diff(mesh) >= 0):
        raise ValueError("partitions must be ordered coarse to fine (strictly decreasing mesh)")
    if norm is not None and not callable(norm):
        raise ValueError("norm must be a callable vector -> float or None")
    trajs, runtimes = [], []
    for p in parts:
        t0 = _time.perf_counter()
        r = solve(p)
        runtimes.append(_time.perf_counter() - t0)
        if not isinstance(r, Trajectory):
            r = Trajectory(p.t, np.asarray(r, dtype=float))
        if r.times.size != p.t.size or not np.allclose(r.times, p.t, rtol=0, atol=1e-14 * max(p.T, 1.0)):
            raise ValueError("solve(partition) must return the iterates on that partition")
        trajs.append(r)

    if metric not in ("sup", "nodes"):
        raise ValueError(f"metric must be 'sup' or 'nodes', got {metric!r}")
    nrm = (lambda d: _row_norms(trajs[0].space, d)) if norm is None else (lambda d: np.array([norm(r) for r in d]))

    def nodal(a: Trajectory, b) -> float:
        if isinstance(b, Trajectory):
            if not np.all(np.isin(a.times, b.times)):
                raise ValueError("metric='nodes' needs nested partitions (every coarse node a node of the finer one)")
            ref = b(a.times)
        else:
            ref = np.array([np.atleast_1d(np.asarray(b(s), dtype=float)) for s in a.times])
        return float(np.max(nrm(a.values - ref)))

    def dist(a: Trajectory, b) -> float:
        if metric == "nodes":
            return nodal(a, b)
        if norm is None:
            return a.sup_distance(b) if isinstance(b, Trajectory) else a.sup_error(b, samples_per_step)
        # custom norm: evaluate on representative points of the union partition (exact for step functions)
        if isinstance(b, Trajectory):
            u = np.union1d(a.times, b.times)
            pts = np.concatenate([[0.0], 0.5 * (u[:-1] + u[1:])])
            return float(max(norm(a(s) - b(s)) for s in pts))
        frac = np.linspace(0.0, 1.0, samples_per_step + 2)
        pts = np.concatenate([[0.0], (a.times[:-1, None] + a.steps[:, None] * frac[None, :]).ravel()])
        ks = a.index(pts)
        return float(max(norm(a.values[k] - np.atleast_1d(np.asarray(b(s), float))) for k, s in zip(ks, pts)))

    if reference is None:
        errors = np.array([dist(trajs[j], trajs[j + 1]) if metric == "nodes" else dist(trajs[j + 1], trajs[j])
                           for j in range(len(trajs) - 1)])
        mesh_e, steps_e, mode = mesh[:-1], np.array([p.n for p in parts[:-1]]), "successive"
    else:
        if isinstance(reference, Trajectory):
            mode = "reference"
        elif callable(reference):
            mode = "exact"
        else:
            raise ValueError("reference must be None, a callable t -> x(t), or a Trajectory")
        errors = np.array([dist(tr, reference) for tr in trajs])
        mesh_e, steps_e = mesh, np.array([p.n for p in parts])
    return ConvergenceStudy(mesh=mesh_e, steps=steps_e, errors=errors, orders=observed_orders(errors, mesh_e), mode=mode,
                            runtimes=np.array(runtimes), trajectories=trajs, metric=metric)
