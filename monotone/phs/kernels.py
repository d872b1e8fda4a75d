"""Compiled passes of the θ-step of :mod:`monotone.phs.scheme` (numba): a CSR matrix-vector product
into a kept vector, and the sparse input columns g u.  The algorithm stays in the scheme; these
are the O(nnz) loops, without scipy's per-call dispatch (≈ 10–25 µs per product at 10³ entries)."""
from __future__ import annotations

import numpy as np
import scipy.sparse as sp
from scipy.linalg.lapack import dpbtrs, dpttrf, dpttrs

try:
    from numba import njit
except ImportError:        # pragma: no cover - numba is a dependency; plain Python fallback
    def njit(*a, **k):
        return (lambda f: f) if not (a and callable(a[0])) else a[0]

__all__ = ["CSR", "BandedSPD"]


@njit(cache=True)
def _csr_matvec(indptr, indices, data, x, out, alpha, accumulate):
    n = indptr.size - 1
    for i in range(n):
        s = 0.0
        for p in range(indptr[i], indptr[i + 1]):
            s += data[p] * x[indices[p]]
        if accumulate:
            out[i] += alpha * s
        else:
            out[i] = alpha * s


class CSR:
    """A CSR matrix with a compiled product: ``matvec(x, out, alpha=1, accumulate=False)`` writes
    (or adds) alpha·A x into ``out``."""

    def __init__(self, A):
        A = sp.csr_matrix(A, dtype=float)
        A.sort_indices()
        self.shape = A.shape
        self.indptr = A.indptr.astype(np.int64)
        self.indices = A.indices.astype(np.int64)
        self.data = A.data.astype(float)

    def matvec(self, x, out, alpha: float = 1.0, accumulate: bool = False):
        _csr_matvec(self.indptr, self.indices, self.data, x, out, float(alpha), bool(accumulate))
        return out


class BandedSPD:
    """The Cholesky factorisation of a symmetric positive definite banded matrix given by its
    diagonals [d, e1, ...]: LAPACK dpttrf/dpttrs for a tridiagonal one, dpbtrf/dpbtrs otherwise."""

    def __init__(self, bands):
        from scipy.linalg.lapack import dpbtrf

        self.p = len(bands) - 1
        n = bands[0].size
        if self.p == 1:
            d, e, info = dpttrf(bands[0].copy(), bands[1].copy())
            self.fact = (d, e)
        else:
            ab = np.zeros((self.p + 1, n))
            for q in range(self.p + 1):
                ab[self.p - q, q:] = bands[q]
            c, info = dpbtrf(ab, lower=0)
            self.fact = c
        if info != 0:
            raise ValueError(f"the step matrix H is not positive definite (LAPACK info={info})")

    def solve(self, r):
        if self.p == 1:
            x, info = dpttrs(self.fact[0], self.fact[1], r)
        else:
            x, info = dpbtrs(self.fact, r if r.ndim == 2 else r[:, None], lower=0)
            x = x if r.ndim == 2 else x[:, 0]
        if info != 0:
            raise ValueError(f"banded solve failed (LAPACK info={info})")
        return x


@njit(cache=True)
def step_rhs(Az, z0, Azt, gz_ptr, gz_idx, gz_val, w, h, th, Ay, y0, Kp, Ki, Kd, gy_ptr, gy_idx, gy_val, zeta, r):
    """The θ-step's right-hand side in one pass (monotone.phs.scheme): ζ = (A_z z0 + h g_z w)/Ã,
    r = A_y y0 + h K(θζ + (1 − θ) z0) + h g_y w (ζ, r written in place)."""
    nz = z0.size
    for i in range(nz):
        zeta[i] = Az[i] * z0[i]
    for c in range(w.size):
        if w[c] != 0.0:
            for p in range(gz_ptr[c], gz_ptr[c + 1]):
                zeta[gz_idx[p]] += h * w[c] * gz_val[p]
    for i in range(nz):
        zeta[i] /= Azt[i]
    ny = y0.size
    for i in range(ny):
        s = 0.0
        for p in range(Kp[i], Kp[i + 1]):
            j = Ki[p]
            s += Kd[p] * (th * zeta[j] + (1.0 - th) * z0[j])
        r[i] = Ay[i] * y0[i] + h * s
    for c in range(w.size):
        if w[c] != 0.0:
            for p in range(gy_ptr[c], gy_ptr[c + 1]):
                r[gy_idx[p]] += h * w[c] * gy_val[p]


@njit(cache=True)
def step_post(zeta, y, y0, th, h, KTp, KTi, KTd, Azt, out, y_off, z_off):
    """z = ζ − h Ã⁻¹ Kᵀ ȳ, ȳ = θ y + (1 − θ) y0; the new state out[y_off:] = y, out[z_off:] = z;
    returns yᵀy + zᵀz (the finiteness test)."""
    acc = 0.0
    for i in range(y.size):
        out[y_off + i] = y[i]
        acc += y[i] * y[i]
    for i in range(zeta.size):
        s = 0.0
        for p in range(KTp[i], KTp[i + 1]):
            j = KTi[p]
            s += KTd[p] * (th * y[j] + (1.0 - th) * y0[j])
        zi = zeta[i] - h * s / Azt[i]
        out[z_off + i] = zi
        acc += zi * zi
    return acc
