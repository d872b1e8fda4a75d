"""The compiled vectorised resolvent of :class:`drill.model.friction.Stribeck` (its ``_resolvent``):
entry by entry the scalar rule of :func:`monotone.roots.scalar_root` with the law's tolerances,
:func:`drill.numerics.layered_kernels._stribeck` (the one compiled Stribeck root of the toolkit,
also the layered plant's), from the midpoint of the bracket [0, |x|] -- the iterates of the numpy
:func:`monotone.roots.bracketed_roots` path it replaces (same start, safeguard and stopping rules),
without its Python work per iteration.  Imported on the first Stribeck resolvent (numba is loaded
only then).  Measured (PDE plant, 1000 cells, Stribeck(0.3, 0.21, 0.5, 0.01) along the string,
the banded step): the numpy path took ~0.6 ms per call of 1000 entries, ~20 calls per step."""
from __future__ import annotations

import numba as nb
import numpy as np

from drill.numerics.layered_kernels import _stribeck

__all__ = ["stribeck_resolvent"]


@nb.njit(cache=True, nogil=True)
def _stribeck_array(x, lam, mu_s, mu_k, vs, visc, out) -> int:
    """out_i = J_{λ_i F_i}(x_i) for the Stribeck laws with the parameters' i-th values (arrays of one
    length, stride 0 for a number); returns the first entry that did not converge (or had a NaN
    argument), −1 if none."""
    for i in range(x.size):
        y, ok = _stribeck(x[i], lam[i], mu_s[i], mu_k[i], vs[i], visc[i])
        out[i] = y
        if not ok:
            return i
    return -1


def stribeck_resolvent(x: np.ndarray, lam, mu_s, mu_k, v_s, viscous) -> tuple[np.ndarray, int]:
    """(J_λ x elementwise, the first failed entry or −1): ``x`` an array, ``lam`` and the parameters
    numbers or arrays broadcasting with it."""
    shape = x.shape
    n = x.size
    xs = np.ascontiguousarray(x, dtype=float).reshape(n)
    args = [np.broadcast_to(np.asarray(q, dtype=float), shape).reshape(n) if np.ndim(q) else
            np.broadcast_to(np.float64(q), (n,)) for q in (lam, mu_s, mu_k, v_s, viscous)]
    out = np.empty(n)
    bad = _stribeck_array(xs, *args, out)
    return out.reshape(shape), int(bad)
