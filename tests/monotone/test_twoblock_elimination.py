"""The one derivation of the two-block elimination (issue 26.3): :class:`TwoBlockElimination`
against the dense Schur complement, the linear resolvent solved densely, and its conditions."""
from __future__ import annotations

import numpy as np
import pytest
import scipy.sparse as sp
from hypothesis import given, settings, strategies as st

from monotone.solvers.banded import TwoBlockElimination


def _problem(seed: int, n1: int, n2: int, m22: bool):
    """A random staggered D on X1 × X2 (M12 bidiagonal n1 × n2, M21 = −W2⁻¹M12ᵀW1) with, if
    ``m22``, a symmetric PSD part W2 M22 (tridiagonal)."""
    rng = np.random.default_rng(seed)
    w1, w2 = rng.uniform(0.1, 10.0, n1), rng.uniform(0.1, 10.0, n2)
    M12 = sp.diags([rng.uniform(-2, 2, n2), rng.uniform(-2, 2, n2)], [0, -1], shape=(n1, n2)).toarray()
    M21 = -np.diag(1 / w2) @ M12.T @ np.diag(w1)
    M22 = np.zeros((n2, n2))
    if m22:
        L = sp.diags([rng.uniform(0.1, 1, n2), rng.uniform(-1, 1, n2 - 1)], [0, 1]).toarray()
        M22 = np.diag(1 / w2) @ (L.T @ L)                 # W2 M22 = LᵀL: symmetric PSD
    M = np.block([[np.zeros((n1, n1)), M12], [M21, M22]])
    return M, np.concatenate([w1, w2]), rng


@settings(max_examples=40, deadline=None)
@given(seed=st.integers(0, 10_000), n1=st.integers(1, 9), lam=st.floats(1e-3, 10.0), lam22=st.floats(0.0, 5.0),
       m22=st.booleans(), scaled=st.booleans())
def test_bands_are_the_dense_schur_complement(seed, n1, lam, lam22, m22, scaled):
    n2 = n1 + 1
    M, w, rng = _problem(seed, n1, n2, m22)
    s = rng.uniform(0.2, 5.0, n2) if scaled else None
    el = TwoBlockElimination(sp.csr_matrix(M), w, np.arange(n1), scale=s)
    H = np.diag(el.bands(lam, lam22)[0]) + sum(np.diag(b, k) + np.diag(b, -k)
                                                for k, b in enumerate(el.bands(lam, lam22)) if k)
    # independent: W2 (I + λ22 M22 − λ² M21 M12) (the first block row eliminated), in y = s x2
    W2 = np.diag(w[n1:])
    Sinv = np.diag(1.0 / (np.ones(n2) if s is None else s))
    ref = Sinv @ W2 @ (np.eye(n2) + lam22 * M[n1:, n1:] - lam * lam * M[n1:, :n1] @ M[:n1, n1:]) @ Sinv
    assert np.allclose(H, ref, rtol=1e-12, atol=1e-12 * np.abs(ref).max())
    assert np.allclose(H, H.T, rtol=0, atol=1e-12 * np.abs(ref).max())
    assert np.all(np.linalg.eigvalsh(H) > 0)              # SPD: W2 M22 PSD


@settings(max_examples=40, deadline=None)
@given(seed=st.integers(0, 10_000), n1=st.integers(1, 9), lam=st.floats(1e-3, 10.0), m22=st.booleans(),
       scaled=st.booleans())
def test_rhs_and_back_substitution_solve_the_linear_resolvent(seed, n1, lam, m22, scaled):
    """B = 0: back(r, H⁻¹ rhs(r)) = (I + λD)⁻¹ r solved densely."""
    n2 = n1 + 1
    M, w, rng = _problem(seed, n1, n2, m22)
    s = rng.uniform(0.2, 5.0, n2) if scaled else None
    el = TwoBlockElimination(sp.csr_matrix(M), w, np.arange(n1), scale=s)
    bands = el.bands(lam)
    H = sum(np.diag(b, k) + (np.diag(b, -k) if k else 0) for k, b in enumerate(bands))
    r = rng.standard_normal(n1 + n2)
    x = el.back(r, np.linalg.solve(H, el.rhs(r, lam)), lam)
    ref = np.linalg.solve(np.eye(n1 + n2) + lam * M, r)
    assert np.allclose(x, ref, rtol=1e-10, atol=1e-10 * np.abs(ref).max())


def test_law_weights_and_interleaved_blocks():
    """X1 need not be the first coordinates (each block keeps its order); the weights of B2 in the
    variables y are S⁻¹W2."""
    M, w, rng = _problem(3, 4, 5, True)
    slots = np.sort(rng.choice(9, 4, replace=False))       # where the X1 coordinates go
    perm = np.empty(9, int)
    perm[slots] = np.arange(4)
    perm[np.setdiff1d(np.arange(9), slots)] = np.arange(4, 9)
    P = np.eye(9)[perm]                                    # (P x)_i = x_perm[i]
    Mp, wp = P @ M @ P.T, P @ w
    I1 = np.flatnonzero(perm < 4)
    s = rng.uniform(0.5, 2.0, 5)
    el = TwoBlockElimination(Mp, wp, I1, scale=s)
    assert np.allclose(el.law_weights, wp[np.setdiff1d(np.arange(9), I1)] / s)
    r = rng.standard_normal(9)
    bands = el.bands(0.7)
    H = sum(np.diag(b, k) + (np.diag(b, -k) if k else 0) for k, b in enumerate(bands))
    x = el.back(r, np.linalg.solve(H, el.rhs(r, 0.7)), 0.7)
    assert np.allclose(x, np.linalg.solve(np.eye(9) + 0.7 * Mp, r), rtol=1e-10, atol=1e-12)


def test_conditions_are_named():
    M, w, _ = _problem(0, 3, 4, False)
    bad = M.copy()
    bad[0, 1] = 1.0                                        # D[X1, X1] ≠ 0
    with pytest.raises(ValueError, match="D\\[X1, X1\\] = 0"):
        TwoBlockElimination(bad, w, np.arange(3))
    bad = M.copy()
    bad[3, 0] *= 2.0                                       # coupling not skew
    with pytest.raises(ValueError, match="not skew"):
        TwoBlockElimination(bad, w, np.arange(3))
    bad = M.copy()
    bad[3, 4] = 1.0                                        # W2 M22 not symmetric
    with pytest.raises(ValueError, match="not symmetric"):
        TwoBlockElimination(bad, w, np.arange(3))
    with pytest.raises(ValueError, match="scale"):
        TwoBlockElimination(M, w, np.arange(3), scale=-1.0)
    with pytest.raises(ValueError, match="shape"):
        TwoBlockElimination(M, w[:-1], np.arange(3))
    with pytest.raises(ValueError, match="X2 is empty"):
        TwoBlockElimination(M, w, np.arange(7))
