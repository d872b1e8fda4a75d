"""Symmetric banded matrices stored as their diagonals [d, e1, e2, ...] (e_k the k-th
superdiagonal): recognition from a sparse or dense matrix, the product, the positive-definiteness
check, the SPD solve, and the decay length of a tridiagonal matrix's Green's function (the
half-width of :class:`monotone.solvers.banded.BandedInclusion`'s local passes)."""
from __future__ import annotations

import math

import numpy as np
import scipy.sparse as sp
from scipy.linalg import cholesky_banded, solveh_banded
from scipy.linalg.lapack import dpttrf

__all__ = ["MAX_BANDWIDTH", "green_halfwidth", "bands_of", "matvec", "spd_factor_check", "spd_solve"]

MAX_BANDWIDTH = 8
"""Largest half-bandwidth of H accepted by the banded path (cost O(N p²) per iteration)."""


def green_halfwidth(diag, off) -> int:
    """The number of entries over which the Green's function of the symmetric tridiagonal matrix
    (diag, off) decays by 1e-18 (+ 8): decay factor per entry μ = 2/(r + √(r² − 4)) (without
    cancellation for r ≫ 2) for the weakest interior dominance r = d_j/√|e_{j−1} e_j|.  The
    half-width of the local passes of :class:`BandedInclusion` (coupling across it below 1e-18)."""
    d, e = np.asarray(diag, float)[1:-1], np.abs(np.asarray(off, float))
    ratio = float(np.min(d / np.maximum(np.sqrt(e[:-1] * e[1:]), 1e-300))) if d.size else np.inf
    if not np.isfinite(ratio) or ratio > 1e12:
        return 8
    mu = 2.0 / (ratio + math.sqrt(max(ratio * ratio - 4.0, 0.0)))
    return int(math.ceil(41.5 / max(-math.log(min(max(mu, 1e-300), 1.0 - 1e-12)), 1e-12))) + 8


def bands_of(H, n: int) -> list[np.ndarray]:
    """The diagonals of a symmetric banded H (sparse, dense or a list of diagonals)."""
    if isinstance(H, (list, tuple)):
        bands = [np.asarray(b, dtype=float).copy() for b in H]
        if not bands or any(bands[k].shape != (n - k,) for k in range(len(bands))):
            raise ValueError(f"H: bands must be [diag (n,), off1 (n-1,), ...] with n = {n}")
        return bands
    A = sp.csr_matrix(H, dtype=float) if not sp.issparse(H) else H.tocsr().astype(float)
    if A.shape != (n, n):
        raise ValueError(f"H must have shape ({n}, {n}), got {A.shape}")
    C = A.tocoo()
    p = int(np.max(np.abs(C.row - C.col))) if C.nnz else 0
    if p > MAX_BANDWIDTH or (p > 1 and 4 * p > n):
        raise ValueError(f"H is not banded: half-bandwidth {p} (n = {n}) in the natural order; the banded path "
                         f"needs p <= {MAX_BANDWIDTH} and, unless tridiagonal, 4p <= n")
    asym = abs(A - A.T).max() if A.nnz else 0.0
    if asym > 1e-12 * max(abs(A).max(), 1e-300):
        raise ValueError(f"H must be symmetric (asymmetry {asym:.3g})")
    return [np.asarray(A.diagonal(k), dtype=float) for k in range(p + 1)]


def matvec(bands: list[np.ndarray], v: np.ndarray, out: np.ndarray | None = None) -> np.ndarray:
    out = np.multiply(bands[0], v, out=out)
    for k in range(1, len(bands)):
        e = bands[k]
        out[:-k] += e * v[k:]
        out[k:] += e * v[:-k]
    return out


def spd_factor_check(bands: list[np.ndarray]) -> bool:
    """Whether the symmetric banded matrix is positive definite (Cholesky succeeds)."""
    n = bands[0].size
    if len(bands) == 1:
        return bool(np.all(bands[0] > 0))
    if len(bands) == 2:
        _, _, info = dpttrf(bands[0].copy(), bands[1].copy())
        return info == 0
    ab = np.zeros((len(bands), n))
    for k, e in enumerate(bands):
        ab[len(bands) - 1 - k, k:] = e
    try:
        cholesky_banded(ab, lower=False)
    except np.linalg.LinAlgError:
        return False
    return True


def spd_solve(bands: list[np.ndarray], rhs: np.ndarray) -> np.ndarray:
    """Solve the SPD banded system with half-bandwidth 0 or >= 2 (solveh_banded: the numpy path of
    :class:`BandedInclusion` with an explicit window; the compiled ones are the twisted LDLᵀ of
    :mod:`monotone.solvers.banded.kernels` for a tridiagonal system and the band LDLᵀ of
    :mod:`monotone.solvers.banded.wide` for p >= 2)."""
    if len(bands) == 1:
        return rhs / bands[0]
    n = bands[0].size
    ab = np.zeros((len(bands), n))
    for k, e in enumerate(bands):
        ab[len(bands) - 1 - k, k:] = e
    return solveh_banded(ab, rhs, lower=False, check_finite=False)
