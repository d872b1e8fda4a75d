"""The staggered geometry (monotone.evolution.staggered) that the port-Hamiltonian discretisation and
the drill string's grid share: nodes on the breakpoints, exact quadrature, dual cells that tile."""
from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

from monotone.evolution.staggered import aligned_nodes, cell_integrals, dual_cell_integrals, dual_lengths


@settings(max_examples=60, deadline=None)
@given(st.lists(st.floats(0.01, 100.0), min_size=1, max_size=6), st.integers(0, 40))
def test_every_breakpoint_is_a_node_and_every_piece_has_a_cell(lengths, extra):
    bps = np.concatenate([[0.0], np.cumsum(lengths)])
    N = len(lengths) + extra
    xi = aligned_nodes(bps, N)
    assert xi.size == N + 1 and xi[0] == bps[0] and xi[-1] == bps[-1]
    assert np.all(np.diff(xi) > 0)
    idx = np.searchsorted(xi, bps)
    assert np.array_equal(xi[idx], bps)                    # the breakpoints are nodes, exactly
    assert np.all(np.diff(idx) >= 1)                       # at least one cell per piece
    raw = np.diff(bps) / bps[-1] * N                       # largest remainder: within one cell of the share
    assert np.all(np.abs(np.diff(idx) - raw) < 1.0 + 1e-9) or np.any(raw < 1.0)


def test_too_few_cells_is_refused_naming_what_they_must_align_with():
    with pytest.raises(ValueError, match="cells must be >= the number of sections \\(3\\).*the joints, got 2"):
        aligned_nodes([0.0, 1.0, 2.0, 3.0], 2, "the joints")


def test_gauss_is_exact_to_degree_seven_and_dual_cells_tile_the_interval():
    rng = np.random.default_rng(3)
    c = rng.normal(size=8)
    f = np.polynomial.Polynomial(c)
    F = f.integ()
    xi = aligned_nodes([0.0, 0.3, 2.0], 9)
    a, b = xi[:-1], xi[1:]
    np.testing.assert_allclose(cell_integrals(f, a, b), F(b) - F(a), rtol=1e-13, atol=1e-14)
    d = dual_cell_integrals(f, xi)
    assert d.size == xi.size
    np.testing.assert_allclose(d.sum(), F(xi[-1]) - F(xi[0]), rtol=1e-13)
    np.testing.assert_allclose(d, dual_cell_integrals(lambda x: f(x), xi), rtol=0)  # any vectorised callable
    L = dual_lengths(xi)
    assert L[0] == 0.5 * (xi[1] - xi[0]) and L[-1] == 0.5 * (xi[-1] - xi[-2])
    np.testing.assert_allclose(L.sum(), xi[-1] - xi[0], rtol=1e-15)
    np.testing.assert_allclose(dual_cell_integrals(np.ones_like, xi), L, rtol=1e-15)
