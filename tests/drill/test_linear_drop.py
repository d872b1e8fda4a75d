"""The velocity-weakening law with a linear drop (drill.model.friction.LinearDrop): its closed-form
resolvent satisfies the inclusion x − y ∈ λF(y), is unique and 1/(1 − λγ)-Lipschitz for λγ < 1 and
agrees with an independent root (brentq on the single-valued branch); F + γI is monotone on samples;
the array-parameter law equals its entries."""
from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings, strategies as st
from scipy.optimize import brentq

from drill.model.friction import LinearDrop

pos = st.floats(0.01, 10.0)
levels = st.floats(0.0, 5.0)


@st.composite
def law_and_step(draw):
    mu_s, mu_k, vs, visc = draw(levels), draw(levels), draw(pos), draw(st.floats(0.0, 2.0))
    law = LinearDrop(mu_s, mu_k, vs, visc)
    frac = draw(st.floats(0.01, 0.99))
    # λ with λγ = frac < 1 where γ >= 0.1, else λ in [0.01, 9.9] (λγ < 0.99): a finite step for every
    # γ, also a subnormal one (frac/γ would overflow to λ = inf, which no resolvent takes)
    lam = frac / law.gamma if law.gamma >= 0.1 else draw(st.floats(0.01, 9.9))
    return law, lam


def _f(law, w):
    """f(w) = F(w) for w > 0 (the single-valued branch)."""
    return law.mu_s - (law.mu_s - law.mu_k) * min(w, law.v_s) / law.v_s + law.viscous * w


@settings(max_examples=300, deadline=None)
@given(law_and_step(), st.floats(-50.0, 50.0))
def test_resolvent_satisfies_the_inclusion_and_agrees_with_brentq(ls, x):
    law, lam = ls
    y = float(law.resolvent(x, lam))
    assert y == law.scalar_resolver()(x, lam)
    lo, hi = law.bounds(y)
    r = (x - y) / lam                                   # x − y ∈ λF(y)
    sc = 1e-12 * (1.0 + abs(x) / lam + law.mu_s + law.mu_k + law.viscous * abs(y))
    assert lo - sc <= r <= hi + sc
    a = abs(x)
    if a <= lam * law.mu_s:
        assert y == 0.0
        return
    # an independent solve of w + λ f(w) = |x| on [0, |x|] (g(0⁺) < 0 <= g(|x|))
    w = brentq(lambda w: w + lam * _f(law, w) - a, 0.0, a, xtol=1e-15, rtol=1e-15)
    assert math.copysign(1.0, y) == math.copysign(1.0, x)
    assert abs(abs(y) - w) <= 1e-12 * (1.0 + a) / (1.0 - lam * law.gamma)


@settings(max_examples=200, deadline=None)
@given(law_and_step(), st.lists(st.floats(-30.0, 30.0), min_size=2, max_size=30))
def test_resolvent_is_single_valued_and_lipschitz(ls, xs):
    law, lam = ls
    x = np.array(xs)
    y = law.resolvent(x, lam)
    L = 1.0 / (1.0 - lam * law.gamma)
    dx = np.abs(x[:, None] - x[None, :])
    dy = np.abs(y[:, None] - y[None, :])
    assert np.all(dy <= L * dx + 1e-12 * (1.0 + np.abs(x).max()) * L)
    # uniqueness: no other point of the graph solves the inclusion (a scan of y' ↦ y' + λF(y') hits x once)
    for xi, yi in zip(x, y):
        grid = np.linspace(-abs(xi) - 1.0, abs(xi) + 1.0, 401)
        lo, hi = law.bounds(grid)
        inside = (grid + lam * lo - 1e-9 <= xi) & (xi <= grid + lam * hi + 1e-9)
        assert np.all(np.abs(grid[inside] - yi) <= (grid[1] - grid[0]) * 1.01 * L)


@settings(max_examples=200, deadline=None)
@given(levels, levels, pos, st.floats(0.0, 2.0), st.lists(st.floats(-20.0, 20.0), min_size=2, max_size=40))
def test_F_plus_gamma_I_is_monotone_on_samples(mu_s, mu_k, vs, visc, vs_):
    law = LinearDrop(mu_s, mu_k, vs, visc)
    v = np.array(vs_ + [0.0])
    lo, hi = law.bounds(v)
    g = law.gamma
    for f in (lo, hi):                                   # graph points (v, f), f an end of F(v)
        d = ((f[:, None] + g * v[:, None]) - (f[None, :] + g * v[None, :])) * (v[:, None] - v[None, :])
        assert np.all(d >= -1e-12 * (1.0 + np.abs(v).max()) * (1.0 + mu_s + mu_k + g))
    # γ is the smallest such shift: with γ − ε the ramp decreases (when the law is not monotone)
    if g > 1e-3:
        w = np.array([0.25, 0.75]) * law.v_s
        f = law.bounds(w)[0] + (g * (1 - 1e-6)) * w
        assert f[1] < f[0]
    assert law.monotone == (g == 0.0)


def test_gamma_and_step_condition():
    law = LinearDrop(1.0, 0.6, 0.1, viscous=0.5)
    assert law.gamma == pytest.approx(3.5) and not law.monotone
    assert LinearDrop(0.5, 0.7, 0.1).monotone
    with pytest.raises(ValueError, match="1 - lam\\*gamma"):
        law.resolvent(5.0, 1.0 / 3.5)
    with pytest.raises(ValueError, match="1 - lam\\*gamma"):
        law.scalar_resolver()(5.0, 0.3)


@pytest.mark.parametrize("bad, name", [(dict(mu_s=-1.0), "mu_s"), (dict(mu_k=np.nan), "mu_k"), (dict(v_s=0.0), "v_s"),
                                       (dict(viscous=-0.1), "viscous")])
def test_bad_parameters_name_themselves(bad, name):
    kw = dict(mu_s=1.0, mu_k=0.5, v_s=0.2, viscous=0.0) | bad
    with pytest.raises(ValueError, match=name):
        LinearDrop(**kw)


def test_array_parameters_equal_the_entries():
    rng = np.random.default_rng(3)
    n = 50
    mu_s, mu_k = rng.uniform(0, 2, n), rng.uniform(0, 2, n)
    vs, visc = rng.uniform(0.1, 1.0, n), rng.uniform(0, 0.5, n)
    law = LinearDrop(mu_s, mu_k, vs, visc)
    lam = rng.uniform(0.01, 0.9, n) / max(law.gamma, 1e-9)
    x = rng.uniform(-4, 4, n)
    y = law.resolvent_batch(x, lam)
    d = law.resolvent_slope(x, lam)
    for i in range(n):
        e = law.entry(i)
        assert y[i] == e.resolvent(x[i], lam[i])
        assert d[i] == e.resolvent_slope(x[i], lam[i])
        h = 1e-7
        if abs(abs(x[i]) - e.pieces_at(lam[i])[0]) > 1e-5 and abs(abs(x[i]) - e.pieces_at(lam[i])[1]) > 1e-5:
            fd = (e.resolvent(x[i] + h, lam[i]) - e.resolvent(x[i] - h, lam[i])) / (2 * h)
            assert fd == pytest.approx(d[i], rel=1e-6, abs=1e-8)
