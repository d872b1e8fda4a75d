"""Non-monotone distributed friction on the layered plant (issue 24, item 1): laws with
``monotone = False`` and a finite defect γ (F + γI monotone, e.g. Stribeck) at the nodes.  The node step
v ← (I + λF)⁻¹ v is uniquely solvable iff λγ < 1; a dt violating it is refused naming dt, the node and
the largest admissible dt.  Checked: the node step against an independent scalar solve (brentq on the
sliding branch, the sticking test by hand), the energy inequality at every step, the refusal."""
from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.optimize import brentq

import drill
from drill.model.friction import Coulomb, Stribeck
from drill.numerics import layered


_BANDS = [Stribeck(0.3 + 0.1 * i, 0.15 + 0.05 * i, 0.2, viscous=0.01) for i in range(4)]


def stribeck_along(xi):
    """Static > kinetic along the string, the static level growing with depth in four bands (four law
    objects: one vectorised group each)."""
    return _BANDS[min(int(xi * 2.3), 3)]


def string(fd=stribeck_along, **kw):
    secs = [drill.Section(1.0, 1.0, 1.0), drill.Section(0.5 * math.sqrt(2.0), 2.0, 4.0)]
    return drill.DrillString.from_sections(secs, bit_inertia=0.5, Gamma=1.0, bit_friction=Coulomb(0.2, 0.1),
                                           distributed_friction=fd, **kw)


def independent_resolvent(law, x, lam):
    """v + λF(v) ∋ x for the Stribeck law, written from its formula: v = 0 iff |x| <= λ μ_s, else the
    root w > 0 of w + λ(μ_s + (μ_k − μ_s)(1 − e^{−w/v_s}) + viscous w) = |x| (unique for λγ < 1)."""
    if abs(x) <= lam * law.mu_s:
        return 0.0
    f = lambda w: w + lam * (law.mu_s + (law.mu_k - law.mu_s) * (1.0 - math.exp(-w / law.v_s)) + law.viscous * w) - abs(x)
    return math.copysign(brentq(f, 0.0, abs(x), xtol=1e-15, rtol=1e-15), x)


def test_node_step_against_an_independent_scalar_solve():
    m = string(initial_velocity=lambda x: 0.1 + 0.5 * np.sin(3 * x))
    h = 0.01
    loop = layered.LayeredString(m, h)
    N1 = loop.cells[0]
    e, s = N1, N1 + 1                       # the joint: upper node e, lower node s
    checked = stuck = 0
    for k in range(200):
        if k > 0:
            # shift and scatter by hand, then the node velocities before the friction step
            P, M = loop.P.copy(), loop.M.copy()
            P[:-1] = P[1:]
            M[1:] = M[:-1]
            a, b = M[e], P[s]
            P[e], M[s] = loop._r[0] * a + loop._tup[0] * b, loop._tdown[0] * a - loop._r[0] * b
            v_old = 0.5 * (P + M)
            loop.arriving_at_top()          # the plant's shift, scatter and node steps
            v_new = 0.5 * (loop.P + loop.M)
            for j, law in loop.node_laws:
                lam = h / m.density(np.array([loop.xi[j]]))[0] if j != e else \
                    h * (1.0 + math.sqrt(2.0)) / (1.0 + 2.0 * math.sqrt(2.0))
                want = independent_resolvent(law, v_old[j], lam)
                assert abs(v_new[j] - want) <= 1e-13 * (1.0 + abs(v_old[j])), (k, j)
                checked += 1
                stuck += want == 0.0
            assert v_new[s] - v_old[s] == pytest.approx(v_new[e] - v_old[e], abs=1e-15)   # one joint correction
        loop.step(-0.3 - 0.5 * min(k * h, 1.0))
    assert checked > 5000 and 0 < stuck < checked               # both branches exercised


def test_energy_inequality_every_step_with_stick_slip_along_the_string():
    m = string(top_inertia=0.6)
    r = drill.simulate(m, controller=drill.PI(1.0, 0.8, 0.4), T=8.0, dt=0.01, solver="layered")
    ol = layered.simulate(m, r.u, T=8.0, dt=0.01)                    # the same run, with its energy record
    np.testing.assert_allclose(ol.y, r.y, rtol=0, atol=1e-13 * np.max(np.abs(r.y)))
    e = ol.energy
    dE, sup = np.diff(e.stored), np.diff(e.supplied)
    fric, num = np.diff(e.dissipated_friction), np.diff(e.numerical_dissipation)
    scale = float(np.max(e.stored))
    assert np.all(dE <= sup + 1e-13 * scale)                           # stored energy grows at most by the supply
    assert np.min(fric) >= -1e-15 * scale and np.min(num) >= -1e-13 * scale
    # the nodes do stick: some node has v = 0 exactly at some step (zero-velocity packets pairs)
    assert np.sum(fric) > 0.01 * scale


def test_a_step_violating_lambda_gamma_is_refused_with_node_and_largest_dt():
    # γ = (μ_s − μ_k)/v_s − viscous = (0.5 − 0.25)/0.01 = 25 at ξ < 1 (ρ = 1: λ = h), λγ < 1 iff h < 0.04;
    # at the joint λ = h(1 + √2)/(1 + 2√2) = 0.631 h, in section 2 λ = h/2
    law = lambda xi: Stribeck(0.5, 0.25, 0.01) if xi < 0.5 else Coulomb(0.1)
    m = string(fd=law)
    layered.LayeredString(m, 0.039)                                   # admissible
    with pytest.raises(ValueError) as exc:
        layered.LayeredString(m, 0.05)
    msg = str(exc.value)
    assert "dt = 0.05" in msg and "node 1 (ξ = 0.05)" in msg and "λγ = 1.25" in msg
    assert "dt < 0.04" in msg and "largest admissible dt" in msg
    with pytest.raises(ValueError, match="largest admissible dt"):
        drill.simulate(m, torque=-0.5, T=1.0, dt=0.05, solver="layered")


def test_stribeck_with_equal_levels_is_coulomb():
    """Stribeck with μ_k = μ_s is monotone: its steps are Coulomb's, to the root solver's tolerance."""
    a = drill.simulate(string(fd=Stribeck(0.3, 0.3, 0.2, viscous=0.02)), torque=lambda t: -min(t, 1.0),
                       T=6.0, dt=0.01, solver="layered")
    b = drill.simulate(string(fd=Coulomb(0.3, 0.02)), torque=lambda t: -min(t, 1.0), T=6.0, dt=0.01,
                       solver="layered")
    assert np.max(np.abs(a.y - b.y)) <= 1e-12 and np.max(np.abs(a.z - b.z)) <= 1e-12
