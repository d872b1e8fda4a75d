"""Compiled passes of the θ-step of :mod:`monotone.phs.scheme` (numba): a CSR matrix-vector product
into a kept vector, and the sparse input columns g u.  The algorithm stays in the scheme; these
are the O(nnz) loops, without scipy's per-call dispatch (≈ 10–25 µs per product at 10³ entries)."""
from __future__ import annotations

import numpy as np
import scipy.sparse as sp

try:
    from numba import njit
except ImportError:        # pragma: no cover - numba is a dependency; plain Python fallback
    def njit(*a, **k):
        return (lambda f: f) if not (a and callable(a[0])) else a[0]

from monotone.solvers.banded import kernels as _bk
from monotone.solvers.banded import wide as _wide

__all__ = ["CSR", "BandedSPD", "pack", "step_solve", "step_finish"]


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
    """The LDLᵀ factorisation of a symmetric positive definite banded matrix given by its
    diagonals [d, e1, ...], compiled: the twisted tridiagonal LDLᵀ of
    :mod:`monotone.solvers.banded.kernels` for p = 1, the band LDLᵀ of
    :mod:`monotone.solvers.banded.wide` for p >= 2 (no LAPACK wrapper in the step: a Timoshenko
    beam's p = 3 solve at 10³ unknowns took ~45 µs through ``dpbtrs``).  ``solve(r, out=None)``
    takes a vector or the columns of a matrix."""

    def __init__(self, bands):
        self.p = len(bands) - 1
        self.n = n = bands[0].size
        if not all(np.all(np.isfinite(b)) for b in bands):
            raise ValueError("the step matrix H must be finite")
        if self.p == 0:
            if not np.all(bands[0] > 0):
                raise ValueError("the step matrix H is not positive definite (a diagonal entry <= 0)")
            self._dinv = 1.0 / bands[0]
        elif self.p == 1:
            self._k = _bk
            self._piv, self._mul = np.empty(n), np.empty(n)
            _bk.ldl_factor(np.ascontiguousarray(bands[0]), np.ascontiguousarray(bands[1]), self._piv, self._mul)
            if not (np.all(np.isfinite(self._piv)) and np.all(self._piv > 0)):
                raise ValueError("the step matrix H is not positive definite (a nonpositive pivot)")
        else:
            self._ldl = _wide.BandLDL(bands, name="the step matrix H")

    def factor_arrays(self) -> tuple[np.ndarray, np.ndarray]:
        """The factor as the two vectors :func:`step_solve` reads (X_FA, X_FB)."""
        if self.p == 0:
            return self._dinv, np.zeros(0)
        if self.p == 1:
            return self._piv, self._mul
        return self._ldl.f.ravel(), np.zeros(0)

    def solve(self, r, out=None):
        r = np.asarray(r, dtype=float)
        if r.ndim == 2:
            return np.column_stack([self.solve(np.ascontiguousarray(r[:, c])) for c in range(r.shape[1])]) \
                if r.shape[1] else np.empty((self.n, 0))
        if self.p == 0:
            return np.multiply(r, self._dinv, out=out)
        if self.p >= 2:
            return self._ldl.solve(r, out)
        x = np.empty(self.n) if out is None else out
        self._k.ldl_solve(self._piv, self._mul, r if r.flags.c_contiguous else np.ascontiguousarray(r), x)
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


# -- the step in two compiled calls (few arguments: numba's dispatch costs ~0.3 µs per argument) ----
# The constant operators of one step size are packed into one int64 and one float64 vector; the
# segments (in this order) are named by these indices into the offset vectors ``il`` / ``xl``.
I_KP, I_KI, I_KTP, I_KTI, I_GZP, I_GZI, I_GYP, I_GYI, I_SP, I_SI = range(10)
X_KD, X_KTD, X_GZV, X_GYV, X_SD, X_AZ, X_AZT, X_AY, X_FA, X_FB = range(10)


def pack(ints, floats):
    """(il, I, xl, X): the segments ``ints`` / ``floats`` (lists in the order of the I_* / X_*
    indices) concatenated, with their offsets."""
    il = np.zeros(len(ints) + 1, np.int64)
    xl = np.zeros(len(floats) + 1, np.int64)
    il[1:] = np.cumsum([np.asarray(a).size for a in ints])
    xl[1:] = np.cumsum([np.asarray(a).size for a in floats])
    I = np.concatenate([np.asarray(a, np.int64).ravel() for a in ints]) if ints else np.zeros(0, np.int64)
    X = np.concatenate([np.asarray(a, float).ravel() for a in floats]) if floats else np.zeros(0)
    return il, I, xl, X


@njit(cache=True)
def _seg(A, lay, k):
    return A[lay[k]:lay[k + 1]]


@njit(cache=True)
def step_solve(il, I, xl, X, p, z0, y0, w, h, th, zeta, r, y):
    """The θ-step up to the kept class's linear solve (monotone.phs.scheme): ζ, r as
    :func:`step_rhs`, r −= θ(1 − θ)h² S y0 (θ < 1), and y = H⁻¹r by the factor in the segments
    X_FA, X_FB (p = 0: 1/diag; p = 1: the twisted LDLᵀ's 1/pivots and multipliers; p >= 2: the
    band LDLᵀ rows (n, p + 1)); p < 0: no solve (the caller's inclusion does it)."""
    step_rhs(_seg(X, xl, X_AZ), z0, _seg(X, xl, X_AZT), _seg(I, il, I_GZP), _seg(I, il, I_GZI), _seg(X, xl, X_GZV),
             w, h, th, _seg(X, xl, X_AY), y0, _seg(I, il, I_KP), _seg(I, il, I_KI), _seg(X, xl, X_KD),
             _seg(I, il, I_GYP), _seg(I, il, I_GYI), _seg(X, xl, X_GYV), zeta, r)
    if th != 1.0:
        _csr_matvec(_seg(I, il, I_SP), _seg(I, il, I_SI), _seg(X, xl, X_SD), y0, r, -th * (1.0 - th) * h * h, True)
    n = r.size
    if p == 0:
        dinv = _seg(X, xl, X_FA)
        for i in range(n):
            y[i] = r[i] * dinv[i]
    elif p == 1:
        _bk.ldl_solve(_seg(X, xl, X_FA), _seg(X, xl, X_FB), r, y)
    elif p >= 2:
        _wide.ldl_solve(_seg(X, xl, X_FA).reshape((n, p + 1)), r, y)


@njit(cache=True)
def step_finish(il, I, xl, X, zeta, y, y0, th, h, gmat, cvec, irel, yrel, out, y_off, z_off):
    """The port relations' Schur correction (q = cvec.size relations: y −= gmat·cvec, then
    y[irel] = yrel) and :func:`step_post`; returns yᵀy + zᵀz (the finiteness test)."""
    for c in range(cvec.size):
        cc = cvec[c]
        for i in range(y.size):
            y[i] -= cc * gmat[i, c]
    for c in range(cvec.size):
        y[irel[c]] = yrel[c]
    return step_post(zeta, y, y0, th, h, _seg(I, il, I_KTP), _seg(I, il, I_KTI), _seg(X, xl, X_KTD),
                     _seg(X, xl, X_AZT), out, y_off, z_off)
