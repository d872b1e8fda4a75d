r"""The cells of a staggered semi-discretisation on [ξ_0, ξ_N] and the quadratures over them: the
geometry shared by every staggered grid that turns a 1-D boundary-controlled wave system into a
:class:`monotone.evolution.BoundaryControlSystem` (:class:`monotone.phs.StaggeredPHS`, and any
model's own grid built on these functions).

* :func:`aligned_nodes` — nodes 0 = ξ_0 < … < ξ_N = ℓ whose interfaces fall on given breakpoints
  (the coefficients' jumps): the cells are allotted to the pieces in proportion to their lengths by
  the largest-remainder rule, at least one each;
* :func:`cell_integrals` — ∫_{a_c}^{b_c} f for every cell, by 4-point Gauss–Legendre (exact for
  piecewise-constant f on aligned cells, order 8 for smooth f): the exact compliance of a cell
  (∫ 1/G, the harmonic-mean modulus) and its lumped mass (∫ ρ);
* :func:`dual_cell_integrals` — ∫ f over the dual cell of each node, [ξ_j − Δξ_{j−1}/2, ξ_j + Δξ_j/2]
  ∩ [ξ_0, ξ_N], as its two halves;
* :func:`dual_lengths` — the dual cells' lengths, Δ_0 = Δξ_0/2, Δ_j = (Δξ_{j−1} + Δξ_j)/2, Δ_N = Δξ_{N−1}/2.
"""
from __future__ import annotations

from typing import Callable

import numpy as np

__all__ = ["aligned_nodes", "cell_integrals", "dual_cell_integrals", "dual_lengths"]

_GL_X, _GL_W = np.polynomial.legendre.leggauss(4)


def aligned_nodes(breakpoints, N: int, what: str = "the breakpoints") -> np.ndarray:
    """N + 1 nodes from breakpoints[0] to breakpoints[-1] with a node at every breakpoint: the cells
    allotted to the m pieces by the largest-remainder rule on N·(piece length)/(total length), at
    least one cell each, uniform within a piece.  ValueError if N < m (``what`` names the breakpoints
    in the message)."""
    bps = np.asarray(breakpoints, float)
    lens = np.diff(bps)
    m = lens.size
    if m == 1:
        return np.linspace(bps[0], bps[-1], N + 1)
    if N < m:
        raise ValueError(f"cells must be >= the number of sections ({m}) so that cell interfaces align "
                         f"with {what}, got {N}")
    raw = lens / lens.sum() * N
    n = np.maximum(1, np.floor(raw).astype(int))
    while n.sum() > N:
        i = int(np.argmax(np.where(n > 1, n - raw, -np.inf)))
        n[i] -= 1
    while n.sum() < N:
        i = int(np.argmax(raw - n))
        n[i] += 1
    pieces = [np.linspace(bps[i], bps[i + 1], n[i] + 1)[:-1] for i in range(m)]
    return np.concatenate(pieces + [[bps[-1]]])


def cell_integrals(f: Callable[[np.ndarray], np.ndarray], a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """∫_{a_c}^{b_c} f for each c (4-point Gauss–Legendre; ``f`` vectorised, called once on all the
    points; exact for a piecewise-constant f whose jumps are cell interfaces)."""
    mid, half = 0.5 * (a + b), 0.5 * (b - a)
    pts = mid[:, None] + half[:, None] * _GL_X[None, :]
    vals = np.asarray(f(pts.ravel()), float).reshape(pts.shape)
    return half * (vals @ _GL_W)


def dual_cell_integrals(f: Callable[[np.ndarray], np.ndarray], xi: np.ndarray) -> np.ndarray:
    """∫ f over the dual cell of every node ξ_j, j = 0..N: the left half [ξ_j − Δξ_{j−1}/2, ξ_j]
    (none at j = 0) plus the right half [ξ_j, ξ_j + Δξ_j/2] (none at j = N), each by
    :func:`cell_integrals`."""
    xi = np.asarray(xi, float)
    half = 0.5 * np.diff(xi)
    left = np.concatenate([[0.0], cell_integrals(f, xi[1:] - half, xi[1:])])
    right = np.concatenate([cell_integrals(f, xi[:-1], xi[:-1] + half), [0.0]])
    return left + right


def dual_lengths(xi: np.ndarray) -> np.ndarray:
    """The lengths of the N + 1 dual cells (module docstring)."""
    dxi = np.diff(np.asarray(xi, float))
    return 0.5 * (np.concatenate([dxi, [0.0]]) + np.concatenate([[0.0], dxi]))
