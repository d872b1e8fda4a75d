"""Resolvents computed by root finding are units-free: rescaling the variable by a unit c
(v_new = c v, F_new(v) = c F(v / c), λ unchanged) gives c times the resolvent, to the same relative
accuracy, for any c.  The old tolerance tol·(1 + |x|) was absolute below |x| = 1: at c = 1e-12 a
MonotoneFunction's resolvent was 7 % off."""
from __future__ import annotations

import numpy as np
from hypothesis import given, settings, strategies as st

from drill.model.friction import RegularisedCoulomb
from monotone.laws.scalar import SmoothLaw
from monotone.laws.smooth import MonotoneFunction

units = st.floats(min_value=-12, max_value=12).map(lambda e: 10.0 ** e)
lams = st.floats(min_value=1e-3, max_value=1e3)
XS = np.linspace(-3.0, 3.0, 25)


def _rel(a, b):
    return np.max(np.abs(a - b) / np.maximum(np.abs(b), 1e-300))


@settings(max_examples=40, deadline=None)
@given(c=units, lam=lams)
def test_monotone_function_resolvent_scales_with_the_unit(c, lam):
    ref = MonotoneFunction(lambda v: np.tanh(v) + 0.1 * v)
    law = MonotoneFunction(lambda v: c * (np.tanh(v / c) + 0.1 * v / c), sample=c * np.linspace(-10, 10, 2001))
    y = ref.resolvent(XS, lam)
    yc = law.resolvent(c * XS, lam) / c
    # each is within tol = 1e-13 of its root relative to |x| + |λ f(x)|, which is <= (1 + λ·1.1)|x|
    assert np.all(np.abs(yc - y) <= 2e-13 * (np.abs(XS) + lam * np.abs(np.tanh(XS) + 0.1 * XS)) + 1e-300)
    # and the resolvent identity holds in the new unit to rounding relative to the data
    r = yc * c + lam * law.f(yc * c) - c * XS
    assert np.all(np.abs(r) <= 1e-13 * c * (np.abs(XS) + lam * np.abs(np.tanh(XS) + 0.1 * XS)))


@settings(max_examples=40, deadline=None)
@given(c=units, lam=lams)
def test_smooth_law_resolvent_scales_with_the_unit(c, lam):
    ref, law = RegularisedCoulomb(1.0, 0.3), RegularisedCoulomb(c, 0.3 * c)   # c·F(v/c)
    y = ref.resolvent(XS, lam)
    yc = law.resolvent(c * XS, lam) / c
    assert _rel(yc, y) <= 1e-12 or np.max(np.abs(yc - y)) <= 1e-13 * np.max(np.abs(XS))
    f = law.scalar_resolver()
    ys = np.array([f(c * x, lam) for x in XS]) / c
    assert np.max(np.abs(ys - y)) <= 1e-12 * (1 + lam) * np.max(np.abs(XS))


def test_the_data_at_zero_is_a_root_at_once():
    """x = 0 = λF(0): the scale is 0, the root 0 is returned without a division by zero."""
    law = MonotoneFunction(lambda v: v ** 3)
    with np.errstate(all="raise"):
        assert law.resolvent(np.zeros(3), 1.0).tolist() == [0.0, 0.0, 0.0]
    assert RegularisedCoulomb(1.0, 1e-3).scalar_resolver()(0.0, 0.5) == 0.0


def test_smooth_law_tiny_data_is_resolved_relatively():
    """A smooth law in micro-units: the root of v + λF(v) = x with x = 1e-9 to relative 1e-13."""
    class Cubic(SmoothLaw):
        def value(self, v):
            return np.asarray(v, float) ** 3 * 1e18 + np.asarray(v, float)

        def derivative(self, v):
            return 3e18 * np.asarray(v, float) ** 2 + 1.0

    law = Cubic()
    x = np.array([1e-9, -2e-9, 5e-10])
    v = law.resolvent(x, 1.0)
    assert np.all(np.abs(v + law.value(v) - x) <= 1e-13 * np.abs(x) * 3)
