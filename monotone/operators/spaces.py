"""Finite-dimensional real Hilbert spaces (paper §2: "Let X be a real Hilbert space").

A :class:`Space` is R^n with the inner product ``<x, y> = x^T W y`` for a symmetric positive
definite Gram matrix ``W`` (diagonal weights being the common case: the discretised energy
space (3.3) of the drill string is such a space).  A :class:`ProductSpace` is the orthogonal
product X_1 x ... x X_m, as X = L^2 x L^2 x R in (3.3).

Vectors are plain 1-D ``numpy`` arrays; a space only knows how to measure them.
"""
from __future__ import annotations

import os
from typing import Sequence

import numpy as np
import scipy.sparse as sp

from monotone.numbers import integer, real_array


def _physical_memory() -> int:
    """The machine's physical memory in bytes (2**62 where the platform does not say)."""
    try:
        return int(os.sysconf("SC_PAGE_SIZE")) * int(os.sysconf("SC_PHYS_PAGES"))
    except (AttributeError, ValueError, OSError):
        return 2**62


def _check_dimension(n: int) -> None:
    """A dimension whose weight vector (8 n bytes) exceeds the physical memory is a ValueError
    before any allocation (``Space(10**12)`` would need 8 TB; a MemoryError or the OOM killer
    otherwise)."""
    need, have = 8 * n, _physical_memory()
    if need > have:
        raise ValueError(f"Space: dimension n={n} needs {need / 1e9:.3g} GB for its weights, more than the "
                         f"{have / 1e9:.3g} GB of physical memory")

__all__ = ["Space", "ProductSpace", "as_space", "dot"]


class Space:
    """R^n with the weighted inner product ``<x, y> = sum_i w_i x_i y_i`` or ``x^T W y``.

    Parameters
    ----------
    weights:
        Either an integer ``n`` (Euclidean R^n), a 1-D array of positive weights (diagonal Gram
        matrix), or a 2-D symmetric positive definite Gram matrix (dense or scipy sparse).
    name:
        Optional label used in error messages and reprs.
    """

    def __init__(self, weights: int | Sequence[float] | np.ndarray | sp.spmatrix, name: str = "X"):
        if not isinstance(name, str):
            raise ValueError(f"Space: name must be a string, got {type(name).__name__}")
        self.name = name
        if np.ndim(weights) == 0 and not sp.issparse(weights):
            # a dimension: an integer (not a bool, a float such as 2.5 or 3.0, a string "3")
            n = integer("Space: dimension (weights)", weights, cond=">= 1")
            _check_dimension(n)
            self.weights = np.ones(n)
            self.gram = None
        elif sp.issparse(weights) or np.ndim(weights) == 2:
            W = real_array("Space: weights", weights.toarray() if sp.issparse(weights) else weights)
            if W.shape[0] != W.shape[1]:
                raise ValueError(f"Space: Gram matrix must be square, got shape {W.shape}")
            if not np.allclose(W, W.T, rtol=1e-12, atol=1e-14 * np.abs(W).max()):
                raise ValueError("Space: Gram matrix must be symmetric")
            try:
                self._chol = np.linalg.cholesky(W)
            except np.linalg.LinAlgError:
                raise ValueError("Space: Gram matrix must be positive definite") from None
            self.gram = W
            self.weights = None
        else:
            w = real_array("Space: weights", weights).ravel()
            if w.size == 0:
                raise ValueError("Space: weights must be non-empty")
            if not np.all(np.isfinite(w)) or np.any(w <= 0):
                raise ValueError("Space: weights must be finite and > 0")
            self.weights = w
            self.gram = None

    # -- geometry -------------------------------------------------------------------------------
    @property
    def dim(self) -> int:
        """The dimension n of the space R^n."""
        return self.weights.size if self.gram is None else self.gram.shape[0]

    @property
    def is_diagonal(self) -> bool:
        """True when the inner product has a diagonal Gram matrix (weights), False for a full Gram matrix."""
        return self.gram is None

    def gram_matrix(self) -> np.ndarray:
        """The Gram matrix W (dense) with <x, y> = x^T W y."""
        return np.diag(self.weights) if self.gram is None else self.gram

    def riesz(self, x: np.ndarray) -> np.ndarray:
        """W x: the Euclidean representative of the functional <x, .>."""
        x = np.asarray(x, float)
        return self.weights * x if self.gram is None else self.gram @ x

    def inv_riesz(self, g: np.ndarray) -> np.ndarray:
        """W^{-1} g: the vector x with <x, .> = g^T (.)."""
        g = np.asarray(g, float)
        if self.gram is None:
            return g / self.weights
        from scipy.linalg import cho_solve

        return cho_solve((self._chol, True), g)

    def inner(self, x: np.ndarray, y: np.ndarray) -> float:
        """<x, y>_X (through :func:`dot`: no multithreaded BLAS for long vectors)."""
        return dot(np.asarray(x, float).ravel(), self.riesz(np.asarray(y, float).ravel()))

    def norm(self, x: np.ndarray) -> float:
        """||x||_X."""
        return float(np.sqrt(max(self.inner(x, x), 0.0)))

    def check_vector(self, x, name: str = "x") -> np.ndarray:
        """Return ``x`` as a float array of this space, or raise a ``ValueError`` naming it."""
        a = real_array(name, x)
        if a.ndim == 0:
            a = a.reshape(1)
        if a.shape != (self.dim,):
            raise ValueError(f"{name} must be a vector of {self.name} with shape ({self.dim},), got {a.shape}")
        if not np.all(np.isfinite(a)):
            raise ValueError(f"{name} must be finite")
        return a

    def zeros(self) -> np.ndarray:
        """The zero vector of the space."""
        return np.zeros(self.dim)

    def random(self, rng: np.random.Generator | None = None, scale: float = 1.0) -> np.ndarray:
        """A standard normal vector of the space times ``scale`` (drawn from ``rng``, default a fresh
        generator); for the checks."""
        rng = np.random.default_rng() if rng is None else rng
        return scale * rng.standard_normal(self.dim)

    def __eq__(self, other) -> bool:
        if not isinstance(other, Space) or other.dim != self.dim:
            return False
        if self.gram is None and other.gram is None:          # no dense n x n matrices here
            return np.array_equal(self.weights, other.weights)
        return np.array_equal(self.gram_matrix(), other.gram_matrix())

    def __hash__(self):
        # consistent with __eq__: hash the diagonal of the Gram matrix (equal spaces have equal
        # diagonals); computed once, spaces are immutable
        if getattr(self, "_hash", None) is None:
            diag = self.weights if self.gram is None else np.diag(self.gram)
            self._hash = hash((self.dim, np.ascontiguousarray(diag).tobytes()))
        return self._hash

    def __repr__(self) -> str:
        kind = "diagonal" if self.gram is None else "Gram"
        return f"Space({self.name!r}, dim={self.dim}, {kind})"


class ProductSpace(Space):
    """Orthogonal product X_1 x ... x X_m with <x, y> = sum_i <x_i, y_i>_{X_i}.

    The drill string's X = L^2 x L^2 x R of (3.3), once discretised, is a ProductSpace of three
    weighted spaces.  ``split`` and ``join`` convert between the stacked vector and its blocks.
    """

    def __init__(self, *factors: Space, name: str = "X"):
        if len(factors) == 1 and isinstance(factors[0], (list, tuple)):
            factors = tuple(factors[0])
        if not factors or not all(isinstance(f, Space) for f in factors):
            raise ValueError("ProductSpace: factors must be one or more Space objects")
        self.factors = tuple(factors)
        sizes = [f.dim for f in factors]
        self.offsets = np.concatenate([[0], np.cumsum(sizes)]).astype(int)
        if all(f.is_diagonal for f in factors):
            super().__init__(np.concatenate([f.weights for f in factors]), name=name)
        else:
            W = sp.block_diag([f.gram_matrix() for f in factors]).toarray()
            super().__init__(W, name=name)

    def block(self, i: int) -> slice:
        """Index slice of factor ``i`` in the stacked vector."""
        return slice(int(self.offsets[i]), int(self.offsets[i + 1]))

    def split(self, x: np.ndarray) -> list[np.ndarray]:
        """The blocks (x_1, ..., x_m) of a vector x of X_1 × ... × X_m."""
        x = np.asarray(x, float)
        return [x[self.block(i)] for i in range(len(self.factors))]

    def join(self, parts: Sequence[np.ndarray]) -> np.ndarray:
        """The vector of X_1 × ... × X_m with blocks ``parts`` (checked against the factors)."""
        if len(parts) != len(self.factors):
            raise ValueError(f"ProductSpace.join: expected {len(self.factors)} blocks, got {len(parts)}")
        out = np.concatenate([np.atleast_1d(np.asarray(p, float)).ravel() for p in parts])
        return self.check_vector(out)

    def __repr__(self) -> str:
        return f"ProductSpace({self.name!r}, " + " x ".join(repr(f) for f in self.factors) + ")"


def as_space(X) -> Space:
    """Coerce an int / weights / Space into a Space."""
    return X if isinstance(X, Space) else Space(X)


def dot(a: np.ndarray, b: np.ndarray) -> float:
    """aᵀb without multithreaded BLAS for long vectors: OpenBLAS's threaded ddot busy-waits its
    worker threads, which costs ~10x the CPU time of the single-threaded loop (measured: 11.8 vs
    0.8 ns per element at n = 2e5 on a loaded 2-core machine)."""
    return float(np.dot(a, b)) if a.size < 4096 else float(np.einsum("i,i->", a, b))
