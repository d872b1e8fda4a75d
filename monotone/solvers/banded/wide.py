r"""Compiled passes of the banded engine for a symmetric banded matrix of any half-bandwidth p >= 1
(numba), the companion of :mod:`monotone.solvers.banded.kernels` (whose passes are written for a
tridiagonal H̃).  A Timoshenko beam's step matrix (n = 4 fields on a staggered grid: p = 3), a
coupled cable or any multi-field port-Hamiltonian system gives p > 1; before these passes such a
system ran through numpy (a temporary per band and pass) and LAPACK (``solveh_banded`` /
``dpbtrs``, ~50 µs of wrapper and reference-BLAS level-2 calls per solve at 10³ unknowns).

Storage.  The matrix comes in LAPACK's upper band form ``ab`` (p + 1, n), ab[p − q, j] = H[j − q, j]
(``dpbtrf(lower=0)``, ``solveh_banded(lower=False)``), or as its diagonals [d, e1, ..., ep]
(:func:`band_form` converts).  The factor H = L D Lᵀ (L unit lower triangular with p subdiagonals,
D diagonal, no square roots) is kept row by row in ``f`` (n, p + 1): f[j, p − q] = L[j, j − q]
(q = 1..p; entries before row 0 are 0) and f[j, p] = 1/D_j, so each row of the forward sweep
reads one contiguous row of ``f``.

* :func:`ldl_factor`   the LDLᵀ factor (row-oriented: w_k = H_jk − Σ_m w_m L_km, L_jk = w_k/D_k,
                       D_j = H_jj − Σ_k w_k L_jk); False if a pivot is not positive (H not SPD)
* :func:`ldl_solve`    x = H⁻¹b with the factor (forward, diagonal, backward sweeps)
* :func:`matvec`       out = H x from the band form
* :func:`fb_point`, :func:`fb_line`, :func:`certificate`, :func:`apply_A`, :func:`direction`:
                       the vector passes of :class:`monotone.solvers.banded.BandedInclusion` for
                       p >= 1, the same formulas as their tridiagonal namesakes in ``kernels``
                       (:class:`WidePasses` gives them the tridiagonal call signatures)

Cost: the factor O(n p²), a solve and the vector passes O(n p).  Exactness: the solve agrees with
LAPACK's ``solveh_banded`` to rounding (tests/monotone/test_wide.py: ≤ 1e-13 relative on random
SPD band matrices, p = 1..8, n = 1..500).
"""
from __future__ import annotations

import numba as nb
import numpy as np

from .kernels import pwl_laws

__all__ = ["band_form", "ldl_factor", "ldl_solve", "matvec", "fb_point", "fb_line", "certificate", "apply_A",
           "direction", "WidePasses", "BandLDL"]

_OPTS = dict(cache=True, nogil=True, boundscheck=False)
_FAST = dict(_OPTS, fastmath={"reassoc", "nsz", "contract"})   # sums only; no finite-math flags (NaN must pass)

_v = nb.float64[::1]
_m = nb.float64[:, ::1]


def band_form(bands) -> np.ndarray:
    """LAPACK's upper band form ab (p + 1, n) of the symmetric banded matrix with diagonals
    [d, e1, ..., ep] (e_q the q-th superdiagonal, length n − q)."""
    p, n = len(bands) - 1, np.asarray(bands[0]).size
    ab = np.zeros((p + 1, n))
    for q in range(p + 1):
        ab[p - q, q:] = bands[q]
    return ab


@nb.njit(nb.boolean(_m, _m), **_OPTS)
def ldl_factor(ab, f):
    """H = L D Lᵀ of the SPD band matrix ``ab`` (upper band form) into ``f`` (n, p + 1) (module
    docstring); returns False at the first pivot that is not > 0 (then ``f`` is partial)."""
    p = ab.shape[0] - 1
    n = ab.shape[1]
    w = np.empty(p + 1)
    for j in range(n):
        k0 = max(0, j - p)
        for q in range(p):                  # f[j, q] = L[j, j − p + q], zero before row 0
            f[j, q] = 0.0
        # w_k = H_jk − Σ_{m < k} w_m L_km for k = k0 .. j − 1 (w_m = L_jm D_m)
        for k in range(k0, j):
            s = ab[p - (j - k), j]
            for m in range(max(k0, k - p), k):
                s -= w[m - k0] * f[k, p - (k - m)]
            w[k - k0] = s
            f[j, p - (j - k)] = s * f[k, p]
        dj = ab[p, j]
        for k in range(k0, j):
            dj -= w[k - k0] * f[j, p - (j - k)]
        if not dj > 0.0:
            return False
        f[j, p] = 1.0 / dj
    return True


@nb.njit(nb.void(_m, _v, _v), **_OPTS)
def ldl_solve(f, b, x):
    """x = (L D Lᵀ)⁻¹ b with the factor of :func:`ldl_factor` (``x`` may be ``b``).  The first p
    rows of each sweep have fewer terms; the others a fixed count, the nearest (the one that depends
    on the row just computed) subtracted last."""
    n = f.shape[0]
    p = f.shape[1] - 1
    h = min(p, n)
    for j in range(h):                      # L y = b
        s = b[j]
        for q in range(j, 0, -1):
            s -= f[j, p - q] * x[j - q]
        x[j] = s
    for j in range(h, n):
        s = b[j]
        for q in range(p, 0, -1):
            s -= f[j, p - q] * x[j - q]
        x[j] = s
    lo = max(n - p, 0)                      # Lᵀ x = D⁻¹ y
    for j in range(n - 1, lo - 1, -1):
        s = x[j] * f[j, p]
        for q in range(n - 1 - j, 0, -1):
            s -= f[j + q, p - q] * x[j + q]
        x[j] = s
    for j in range(lo - 1, -1, -1):
        s = x[j] * f[j, p]
        for q in range(p, 0, -1):
            s -= f[j + q, p - q] * x[j + q]
        x[j] = s


@nb.njit(nb.void(_m, _v, _v), **_FAST)
def matvec(ab, x, out):
    """out = H x (H in upper band form)."""
    p = ab.shape[0] - 1
    n = x.size
    for i in range(n):
        out[i] = ab[p, i] * x[i]
    for q in range(1, p + 1):
        for j in range(q, n):
            e = ab[p - q, j]                # H[j − q, j]
            out[j - q] += e * x[j]
            out[j] += e * x[j - q]


@nb.njit(nb.void(_m, _v, _v, _v, _v), **_OPTS)
def fb_point(ab, u, b, gam, z):
    """z = u − Γ(H̃u − b) (H̃ in upper band form)."""
    matvec(ab, u, z)
    for i in range(u.size):
        z[i] = u[i] - gam[i] * (z[i] - b[i])


@nb.njit(nb.void(_m, _v, _v, nb.float64, _v, _v, _v, _v), **_OPTS)
def fb_line(ab, u, dd, t, b, gam, ut, z):
    """u_t = u + t·dd, z = u_t − Γ(H̃u_t − b)."""
    for i in range(u.size):
        ut[i] = u[i] + t * dd[i]
    fb_point(ab, ut, b, gam, z)


@nb.njit(inline="always", **_FAST)
def _apply(ab, a0, x, out):
    """out = A x = (Γ⁻¹ − H̃)x (a0 = the diagonal of A, ab the band of H̃ in LAPACK upper form): the
    product of :func:`certificate` and :func:`apply_A`."""
    p = ab.shape[0] - 1
    n = x.size
    for i in range(n):
        out[i] = a0[i] * x[i]
    for q in range(1, p + 1):
        for j in range(q, n):
            e = ab[p - q, j]
            out[j - q] -= e * x[j]
            out[j] -= e * x[j - q]


@nb.njit(nb.types.UniTuple(nb.float64, 2)(_m, _v, _v, _v, _v, _v), **_FAST)
def certificate(ab, a0, R, cw, sr, out):
    """out = A R = Γ⁻¹R − H̃R (a0 = Γ⁻¹ − diag H̃, the diagonal of A); returns (Σ cw (A R)²,
    max |A R|·sr) (sr empty: 0) — :func:`monotone.solvers.banded.kernels.certificate` for p >= 1."""
    n = R.size
    _apply(ab, a0, R, out)
    acc = 0.0
    for i in range(n):
        acc += cw[i] * out[i] * out[i]
    worst = 0.0
    if sr.size == n:
        for i in range(n):
            worst = max(worst, abs(out[i]) * sr[i])
    return acc, worst


@nb.njit(nb.float64(_m, _v, _v, _v, _v), **_FAST)
def apply_A(ab, a0, dd, R, out):
    """out = A dd = (Γ⁻¹ − H̃)dd (a0 its diagonal); returns Rᵀ out."""
    n = dd.size
    _apply(ab, a0, dd, out)
    acc = 0.0
    for i in range(n):
        acc += R[i] * out[i]
    return acc


@nb.njit(nb.boolean(_v, _v, _v, _m, _v, _m, _m, nb.boolean), **_OPTS)
def direction(P, R, gam, ab, x, work, f, refactor):
    """The Newton direction x of (I − P(I − ΓH̃)) x = −R (P in [0, 1]; P <= 1e-14: a sticking row,
    x_i = −R_i, decoupled), the other rows ((1 − P)/(PΓ) + H̃) x = −R/(PΓ) + (the coupling to the
    sticking rows moved over), by the band LDLᵀ of that matrix (``work``: its band form, ``f`` its
    factor; both computed when ``refactor``, else reused: the caller guarantees P is unchanged).
    Returns False if a pivot is not positive.  :func:`monotone.solvers.banded.kernels.direction`
    for p >= 1."""
    p = ab.shape[0] - 1
    n = R.size
    if refactor:
        for j in range(n):
            if P[j] <= 1e-14:
                work[p, j] = 1.0
            else:
                work[p, j] = (1.0 - P[j]) / (P[j] * gam[j]) + ab[p, j]
        for q in range(1, p + 1):
            for j in range(n):
                work[p - q, j] = 0.0 if (j < q or P[j] <= 1e-14 or P[j - q] <= 1e-14) else ab[p - q, j]
        if not ldl_factor(work, f):
            return False
    for j in range(n):
        x[j] = -R[j] if P[j] <= 1e-14 else -R[j] / (P[j] * gam[j])
    for q in range(1, p + 1):               # free row i, sticking row j: rhs_i −= H̃_ij x_j = H̃_ij R_j
        for j in range(q, n):
            a, b = j - q, j
            pa, pb = P[a] <= 1e-14, P[b] <= 1e-14
            if pa != pb:
                e = ab[p - q, j]
                if pb:
                    x[a] += e * R[b]
                else:
                    x[b] += e * R[a]
    ldl_solve(f, x, x)
    return True


class BandLDL:
    """The LDLᵀ factor of an SPD band matrix given by its diagonals [d, e1, ..., ep] (p >= 1) or
    its upper band form: :meth:`solve` (a vector or the columns of a matrix).  ValueError naming H
    when a pivot is not positive."""

    def __init__(self, bands, name: str = "H"):
        ab = np.ascontiguousarray(bands, dtype=float) if isinstance(bands, np.ndarray) and bands.ndim == 2 \
            else band_form(bands)
        self.p, self.n = ab.shape[0] - 1, ab.shape[1]
        self.ab = ab
        self.f = np.empty((self.n, self.p + 1))
        if not (np.all(np.isfinite(ab)) and ldl_factor(ab, self.f)):
            raise ValueError(f"{name} is not positive definite (a nonpositive pivot in its LDLᵀ factorisation)")

    def solve(self, r, out=None):
        r = np.asarray(r, dtype=float)
        if r.ndim == 2:
            X = np.empty_like(r)
            for c in range(r.shape[1]):
                x = np.empty(self.n)
                ldl_solve(self.f, np.ascontiguousarray(r[:, c]), x)
                X[:, c] = x
            return X
        x = np.empty(self.n) if out is None else out
        ldl_solve(self.f, r if r.flags.c_contiguous else np.ascontiguousarray(r), x)
        return x


class WidePasses:
    """The passes of :mod:`monotone.solvers.banded.kernels` that a :class:`BandedInclusion` calls,
    with their tridiagonal signatures (d, e, ...) but computed on the whole band H̃ = ``bands``
    (p >= 1; the arguments d, e must be that matrix's first two diagonals: checked by identity,
    so a restricted inclusion cannot use another matrix's passes).  The passes that do not
    touch the band (residual, the piecewise-linear tables' slopes, rhs_stats, equal,
    rows_above) are the tridiagonal module's own."""

    def __init__(self, bands):
        from . import kernels as k
        self._bands = bands
        self.ab = band_form(bands)
        self.p, self.n = self.ab.shape[0] - 1, self.ab.shape[1]
        self._work = np.empty_like(self.ab)
        self._f = np.empty((self.n, self.p + 1))
        self._free = None
        for name in ("residual", "pwl_slopes", "rhs_stats", "equal", "rows_above"):
            setattr(self, name, getattr(k, name))

    def _own(self, d, e):
        if d is not self._bands[0] or e is not self._bands[1]:
            raise ValueError("WidePasses: called with another matrix's bands")

    def fb_point(self, d, e, u, b, gam, z):
        self._own(d, e)
        fb_point(self.ab, u, b, gam, z)

    def fb_line(self, d, e, u, dd, t, b, gam, ut, z):
        self._own(d, e)
        fb_line(self.ab, u, dd, t, b, gam, ut, z)

    def certificate(self, a0, e, R, cw, sr, out):
        self._own(self._bands[0], e)
        return certificate(self.ab, a0, R, cw, sr, out)

    def apply_A(self, a0, e, dd, R, out):
        self._own(self._bands[0], e)
        return apply_A(self.ab, a0, dd, R, out)

    def direction(self, P, R, gam, d, e, x, piv, mul, refactor):
        self._own(d, e)
        return direction(P, R, gam, self.ab, x, self._work, self._f, refactor)

    def ldl_factor(self, d, e, piv, mul):
        self._own(d, e)
        f = np.empty((self.n, self.p + 1))
        if not ldl_factor(self.ab, f):
            raise ValueError("H̃ is not positive definite (a nonpositive pivot)")
        self._free = (piv, f)

    def ldl_solve(self, piv, mul, b, x):
        if self._free is None or self._free[0] is not piv:
            raise ValueError("WidePasses.ldl_solve: no factor for these arrays (call ldl_factor first)")
        ldl_solve(self._free[1], b, x)

    def pwl_eval(self, d, e, u, b, gam, ginv, cut, off, aoff, kn, tu, tzlo, tzhi, ta, z, p, R):
        self._own(d, e)
        fb_point(self.ab, u, b, gam, z)
        return pwl_laws(z, u, ginv, cut, off, aoff, kn, tu, tzlo, tzhi, ta, p, R)

    def pwl_line(self, d, e, u, dd, t, b, gam, ginv, cut, off, aoff, kn, tu, tzlo, tzhi, ta, ut, z, p, R):
        self._own(d, e)
        fb_line(self.ab, u, dd, t, b, gam, ut, z)
        return pwl_laws(z, ut, ginv, cut, off, aoff, kn, tu, tzlo, tzhi, ta, p, R)
