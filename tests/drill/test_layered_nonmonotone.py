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


def test_node_and_cell_steps_against_an_independent_scalar_solve():
    """The two friction passes of a step by hand (module docstring of drill.numerics.layered): after the
    shift the packets P[j], M[j + 1] that crossed in cell j take v ← (I + λF)⁻¹ v with λ = h/(2ρ) (cell 0:
    3h/(4ρ), the top's half cell), then the joint scatters, then every interior node and the joint's upper
    node (λ = h/(2ρ), at the joint half the lumped h(c_1 + c_2)/(Z_1 + Z_2)) take the node step, the joint's
    lower node the same correction; each resolvent by brentq on the law's formula."""
    m = string(initial_velocity=lambda x: 0.1 + 0.5 * np.sin(3 * x))
    h = 0.01
    loop = layered.LayeredString(m, h)
    N1 = loop.cells[0]
    e, s = N1, N1 + 1                       # the joint: upper node e, lower node s
    K = loop.P.size
    lam_joint = 0.5 * h * (1.0 + math.sqrt(2.0)) / (1.0 + 2.0 * math.sqrt(2.0))
    law_at = lambda x: m.distributed_friction(float(x))
    checked = stuck = 0
    for k in range(200):
        if k > 0:
            P, M = loop.P.copy(), loop.M.copy()
            P[:-1] = P[1:]
            M[1:] = M[:-1]
            for j in range(K - 1):          # the cells (the joint's zero-length gap e, s is none)
                if j == e:
                    continue
                rho = m.density(np.array([0.5 * (loop.xi[j] + loop.xi[j + 1])]))[0]
                lam = (0.75 if j == 0 else 0.5) * h / rho
                v = 0.5 * (P[j] + M[j + 1])
                want = independent_resolvent(law_at(0.5 * (loop.xi[j] + loop.xi[j + 1])), v, lam)
                P[j] -= v - want
                M[j + 1] -= v - want
                stuck += want == 0.0
            a, b = M[e], P[s]
            P[e], M[s] = loop._r[0] * a + loop._tup[0] * b, loop._tdown[0] * a - loop._r[0] * b
            for j in list(range(1, e + 1)) + list(range(s + 1, K - 1)):
                lam = lam_joint if j == e else 0.5 * h / m.density(np.array([loop.xi[j]]))[0]
                v = 0.5 * (P[j] + M[j])
                want = independent_resolvent(law_at(loop.xi[j]), v, lam)
                for jj in ((e, s) if j == e else (j,)):
                    P[jj] -= v - want
                    M[jj] -= v - want
                stuck += want == 0.0
                checked += 1
            loop.arriving_at_top()          # the plant's shift, passes and scattering
            scale = 1.0 + np.max(np.abs(P)) + np.max(np.abs(M))
            assert np.max(np.abs(loop.P[:-1] - P[:-1])) <= 1e-13 * scale, k     # P[-1], M[0]: set by the ends
            assert np.max(np.abs(loop.M[1:] - M[1:])) <= 1e-13 * scale, k
        loop.step(-0.3 - 0.5 * min(k * h, 1.0))
    assert checked > 5000 and 0 < stuck < 2 * checked            # both branches exercised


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
    # γ = (μ_s − μ_k)/v_s − viscous = (0.5 − 0.25)/0.01 = 25 at ξ < 0.5 (ρ = 1); the largest λ there is cell
    # 0's 3h/4 (the top's half cell folded in), so λγ < 1 iff h < 4/75 = 0.0533; the nodes' λ = h/2
    law = lambda xi: Stribeck(0.5, 0.25, 0.01) if xi < 0.5 else Coulomb(0.1)
    m = string(fd=law)
    layered.LayeredString(m, 0.053)                                   # admissible
    with pytest.raises(ValueError) as exc:
        layered.LayeredString(m, 0.06)
    msg = str(exc.value)
    assert "dt = 0.06" in msg and "cell 0 (ξ = 0.0294118)" in msg and "λγ = 1.125" in msg
    assert "dt < 0.0533" in msg and "largest admissible dt" in msg
    with pytest.raises(ValueError, match="largest admissible dt"):
        drill.simulate(m, torque=-0.5, T=1.0, dt=0.06, solver="layered")


def test_stribeck_with_equal_levels_is_coulomb():
    """Stribeck with μ_k = μ_s is monotone: its steps are Coulomb's, to the root solver's tolerance."""
    a = drill.simulate(string(fd=Stribeck(0.3, 0.3, 0.2, viscous=0.02)), torque=lambda t: -min(t, 1.0),
                       T=6.0, dt=0.01, solver="layered")
    b = drill.simulate(string(fd=Coulomb(0.3, 0.02)), torque=lambda t: -min(t, 1.0), T=6.0, dt=0.01,
                       solver="layered")
    assert np.max(np.abs(a.y - b.y)) <= 1e-12 and np.max(np.abs(a.z - b.z)) <= 1e-12
