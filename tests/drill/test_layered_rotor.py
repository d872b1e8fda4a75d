"""The top-drive rotor J_t z' = G φ_ξ(0⁺) − u (``DrillString.top_inertia``) on the exact-transport plants
(issue 24, item 2): the layered plant, the characteristic-grid plant and the characteristics plant.

Checked against: the staggered PDE plant with the same rotor (node 0 carries J_t) as it refines, an
independent plain-Python travelling-wave loop of the same scheme written here (junctions as 2x2
solves, the rotor and the PI law as a 2x2 solve, the Coulomb bit by case analysis), the uniform
characteristics solver (scheme "euler"), and the discrete energy identity of the scheme at every
step (the rotor's and the bit's implicit Euler remove exactly J_t(Δz)²/2 and J(Δy)²/(2Γ)).
"""
from __future__ import annotations

import math
import warnings

import numpy as np
import pytest

import drill
from drill.model.drill_string import DrillString
from drill.model.friction import Coulomb
from drill.numerics import characteristics as ch
from drill.numerics import layered

JT = 0.8


def uniform(Jt=JT, law=None, **kw):
    return DrillString(1.0, 1.0, 1.0, 0.5, 1.0, law if law is not None else Coulomb(0.3, 0.1), top_inertia=Jt, **kw)


def two_section(Jt=JT, law=None, **kw):
    # travel times 1 and 0.5, impedances 1 and 2√2
    return drill.DrillString.from_sections([drill.Section(1.0, 1.0, 1.0), drill.Section(0.5 * math.sqrt(2.0), 2.0, 4.0)],
                                           bit_inertia=0.5, Gamma=1.0,
                                           bit_friction=law if law is not None else Coulomb(0.3, 0.1),
                                           top_inertia=Jt, **kw)


def orders(errs):
    e = np.asarray(errs, float)
    return np.log2(e[:-1] / e[1:])


def ramp(t):
    return -min(t, 1.0)


# ----------------------------------------------------------------------------------------------
# (a) against the PDE plant with the same rotor
# ----------------------------------------------------------------------------------------------
@pytest.mark.parametrize("make", [uniform, two_section], ids=["uniform", "two-section"])
@pytest.mark.parametrize("loop", ["open", "PI"])
def test_rotor_layered_agrees_with_pde_plant_as_it_refines(make, loop):
    """sup_t (|y − y_ref| + |z − z_ref|) of the PDE plant (cells N, dt = 1/N) against the layered plant
    at dt = 1/6400 (first order: its own error is about an eighth of the layered plant's at N = 800,
    a thirtieth of the PDE plant's), and of the layered plant itself at dt = 1/N; both decrease at
    first order (orders printed), the layered plant the more accurate of the two at equal cells."""
    m = make()
    kw = {"torque": ramp} if loop == "open" else {"controller": drill.PI(1.0, 0.5, 0.5)}
    T = 6.0
    ref = drill.simulate(m, T=T, dt=1.0 / 6400, solver="layered", **kw)
    pde, lay = [], []
    Ns = (100, 200, 400, 800)
    for N in Ns:
        s = 6400 // N
        a = drill.simulate(m, T=T, dt=1.0 / N, solver="layered", **kw)
        b = drill.simulate(m, T=T, dt=1.0 / N, cells=N, **kw)
        assert b.params["plant"] == "PDEPlant" and a.params["plant"] == "LayeredPlant"
        lay.append(max(np.max(np.abs(a.y - ref.y[::s])), np.max(np.abs(a.z - ref.z[::s]))))
        pde.append(max(np.max(np.abs(b.y - ref.y[::s])), np.max(np.abs(b.z - ref.z[::s]))))
    op, ol = orders(pde), orders(lay)
    print(f"\nrotor J_t = {JT}, {make.__name__}, {loop}: cells {Ns}\n  PDE plant sup|Δ| = {np.round(pde, 6)} "
          f"orders {np.round(op, 2)}\n  layered   sup|Δ| = {np.round(lay, 6)} orders {np.round(ol, 2)}")
    scale = float(np.max(np.abs(ref.z)))
    assert np.all(np.diff(pde) < 0) and np.all(op > 0.55) and pde[-1] < 0.01 * scale
    assert np.all(ol > 0.9) and lay[-1] < 0.5 * pde[-1]


# ----------------------------------------------------------------------------------------------
# (b) an independent plain loop of the same scheme
# ----------------------------------------------------------------------------------------------
def plain_loop(secs, N, h, J, Gamma, Jt, level, visc, n, v0, sigma0, y0, torque=None, pi=None):
    """Travelling waves in lists: down[i][j] = w⁻ at node j (0..N_i−1), up[i][j] = w⁺ at node j+1.
    Top: the rotor J_t(z − z_old)/h = Z_1(w⁺ − z) − u with u = torque(t) or the PI law
    u = −kp(r − z) − ki I, I = I_old + h(r − z), solved as a 2x2 system in (z, u)."""
    Z = [math.sqrt(G * rho) for _, rho, G in secs]
    b = np.concatenate([[0.0], np.cumsum([s[0] for s in secs])])
    down, up = [], []
    for i, (L, rho, G) in enumerate(secs):
        xs = [b[i] + L * j / N[i] for j in range(N[i] + 1)]
        down.append([v0(x) - sigma0(x) / Z[i] for x in xs[:-1]])
        up.append([v0(x) + sigma0(x) / Z[i] for x in xs[1:]])
    m = len(secs)
    y, z, I = y0, v0(0.0), 0.0
    ys, zs, us = [], [], []
    for k in range(n + 1):
        if k > 0:
            arr_down = [d.pop() for d in down]
            arr_up = [p.pop(0) for p in up]
            for i in range(m - 1):
                a, bb = arr_down[i], arr_up[i + 1]
                A = np.array([[1.0, -1.0], [Z[i], Z[i + 1]]])
                p, q = np.linalg.solve(A, np.array([bb - a, Z[i] * a + Z[i + 1] * bb]))
                up[i].append(p)
                down[i + 1].insert(0, q)
            w = arr_down[-1]
            a_ = J / h + Gamma * Z[-1]
            x = (J / h * y + Gamma * Z[-1] * w) / a_
            y = 0.0 if abs(x) * a_ <= level else (x - math.copysign(level, x) / a_) / (1.0 + visc / a_)
            up[-1].append(2 * y - w)
            wt = arr_up[0]
            if pi is None:
                u = torque(k * h)
                z = (Jt / h * z + Z[0] * wt - u) / (Jt / h + Z[0])
            else:
                r, kp, ki = pi
                # [J_t/h + Z, 1; kp + h ki, −1] (z, u) = (J_t/h z_old + Z w⁺, (kp + h ki) r + ki I_old)
                A = np.array([[Jt / h + Z[0], 1.0], [kp + h * ki, -1.0]])
                z, u = np.linalg.solve(A, np.array([Jt / h * z + Z[0] * wt, (kp + h * ki) * r + ki * I]))
            down[0].insert(0, 2 * z - wt)
        else:
            u = torque(0.0) if pi is None else -(pi[1] + h * pi[2]) * (pi[0] - z)
        if pi is not None:
            I += h * (pi[0] - z)
        ys.append(y)
        zs.append(z)
        us.append(u)
    return np.array(ys), np.array(zs), np.array(us)


@pytest.mark.parametrize("loop", ["open", "PI"])
def test_rotor_matches_an_independent_plain_loop(loop):
    h = 0.01
    secs = [(0.6 * 2.0, 1.0, 4.0), (0.3 * 1.5, 2.0, 4.5), (0.2, 3.0, 3.0)]   # τ = 0.6, 0.3, 0.2
    N = [60, 30, 20]
    Gs = np.array([s[2] for s in secs])
    bps = np.concatenate([[0.0], np.cumsum([s[0] for s in secs])])
    G_of = lambda x: Gs[np.clip(np.searchsorted(bps, x, side="right") - 1, 0, 2)]
    sigma0 = lambda x: 0.3 * np.sin(2.0 * x)
    v0 = lambda x: 0.2 + 0.1 * np.cos(x)
    Jt = 1.7
    m = drill.DrillString.from_sections([drill.Section(*s) for s in secs], bit_inertia=0.7, Gamma=1.3,
                                        bit_friction=Coulomb(0.9, 0.2), initial_velocity=v0,
                                        initial_strain=lambda x: sigma0(np.asarray(x, float)) / G_of(np.asarray(x, float)),
                                        initial_bit_velocity=0.25, top_inertia=Jt)
    n = 800
    torque = lambda t: -2.0 * min(t, 1.5) + 0.5 * math.sin(3 * t)
    args = (secs, N, h, 0.7, 1.3, Jt, 0.9, 0.2, n, lambda x: float(v0(x)), lambda x: float(sigma0(x)), 0.25)
    if loop == "open":
        r = layered.simulate(m, torque, T=n * h, dt=h)
        yr, zr, ur = plain_loop(*args, torque=torque)
    else:
        r = drill.simulate(m, controller=drill.PI(2.0, 1.5, 3.0), T=n * h, dt=h, solver="layered")
        yr, zr, ur = plain_loop(*args, pi=(2.0, 1.5, 3.0))
        np.testing.assert_allclose(r.I, np.cumsum(h * (2.0 - zr)), rtol=0, atol=1e-12)
    assert layered.layering(m, h)["cells"].tolist() == N
    assert len(r.sticking_intervals) >= 1 and np.max(np.abs(r.y)) > 0.5     # sticks and slips
    for got, want in ((r.y, yr), (r.z, zr), (r.u, ur)):
        assert np.max(np.abs(got - want)) <= 1e-12 * max(1.0, np.max(np.abs(want)))


# ----------------------------------------------------------------------------------------------
# (c) the energy identity of the scheme, every step
# ----------------------------------------------------------------------------------------------
@pytest.mark.parametrize("make", [uniform, two_section], ids=["uniform", "two-section"])
@pytest.mark.parametrize("loop", ["open", "PI", "SoftTorque", "ZTorque"])
def test_rotor_energy_balance_closes_every_step(make, loop):
    """Without F_d the only losses of the scheme are the two implicit Euler steps: per step
    ΔE + h y f/Γ + J(Δy)²/(2Γ) + J_t(Δz)²/2 = −h u z to rounding; the stored energy at t = 0 holds
    ½ J_t z(0)²."""
    w0 = 0.4
    m = make(initial_velocity=w0, initial_bit_velocity=w0)
    ctrl = {"open": None, "PI": drill.PI(1.0, 0.5, 0.5), "SoftTorque": drill.SoftTorque(1.0, reflection=0.3),
            "ZTorque": drill.ZTorque(1.0, 0.05)}[loop]
    kw = {"torque": ramp} if ctrl is None else {"controller": ctrl}
    h = 0.01
    r = drill.simulate(m, T=8.0, dt=h, solver="layered", **kw)
    if ctrl is None:
        e = r.energy
        stored, supplied, fric = e.stored, np.diff(e.supplied), np.diff(e.dissipated_friction)
    else:   # the closed loop keeps no energy record: rebuild it by the open loop on the applied torques
        ol = layered.simulate(m, r.u, T=8.0, dt=h)
        np.testing.assert_allclose(ol.y, r.y, rtol=0, atol=1e-13 * np.max(np.abs(r.y)))
        np.testing.assert_allclose(ol.z, r.z, rtol=0, atol=1e-13 * np.max(np.abs(r.z)))
        e = ol.energy
        stored, supplied, fric = e.stored, np.diff(e.supplied), np.diff(e.dissipated_friction)
    Elay = stored[0]
    mass = sum(s.length * s.density for s in m.sections) if m.sections else 1.0
    assert Elay == pytest.approx(0.5 * (JT + mass + m.bit_inertia / m.Gamma) * w0 ** 2, rel=1e-12)
    scale = float(np.max(stored))
    np.testing.assert_allclose(supplied, -h * r.u[1:] * r.z[1:], rtol=0, atol=1e-14 * scale)  # (cumsum rounding)
    num = m.bit_inertia * np.diff(r.y) ** 2 / (2 * m.Gamma) + JT * np.diff(r.z) ** 2 / 2
    resid = np.diff(stored) + fric + num - supplied
    assert np.max(np.abs(resid)) <= 1e-13 * scale
    assert np.sum(JT * np.diff(r.z) ** 2 / 2) > 1e-6 * scale      # the rotor did accelerate


def test_rotor_energy_inequality_with_distributed_friction():
    """With F_d the damped nodes add a numerical part Z h d²/2 >= 0: per step the numerical
    dissipation minus the bit's and the rotor's exact shares is >= 0 (to rounding)."""
    m = two_section(law=Coulomb(0.3, 0.1), distributed_friction=Coulomb(0.05, 0.02))
    h = 0.01
    r = drill.simulate(m, torque=ramp, T=8.0, dt=h, solver="layered")
    e = r.energy
    num = np.diff(e.numerical_dissipation)
    exact = m.bit_inertia * np.diff(r.y) ** 2 / (2 * m.Gamma) + JT * np.diff(r.z) ** 2 / 2
    scale = float(np.max(e.stored))
    assert np.min(num - exact) >= -1e-13 * scale
    assert np.sum(num - exact) > 1e-6 * scale          # the nodes were damped
    assert np.max(np.abs(e.residual())) <= 1e-12 * scale


# ----------------------------------------------------------------------------------------------
# the characteristics plants
# ----------------------------------------------------------------------------------------------
def test_rotor_characteristics_plant_equals_one_section_layered():
    """The uniform characteristics solver (scheme "euler") with the rotor is the one-section layered
    scheme: equal to rounding, open loop and under PI; its energy holds ½ J_t z²."""
    m = uniform()
    T, dt = 6.0, 0.005
    a = ch.simulate(m, ramp, T=T, dt=dt, scheme="euler")
    b = layered.simulate(m, ramp, T=T, dt=dt)
    assert np.max(np.abs(a.y - b.y)) <= 1e-13 and np.max(np.abs(a.z - b.z)) <= 1e-13
    assert a.energy.stored[0] == pytest.approx(b.energy.stored[0], rel=1e-14)
    ctrl = drill.PI(1.0, 0.5, 0.5)
    c = drill.simulate(m, controller=ctrl, T=T, dt=dt, solver="characteristics", char_scheme="euler")
    d = drill.simulate(m, controller=ctrl, T=T, dt=dt, solver="layered")
    assert c.params["plant"] == "CharacteristicsPlant"
    assert np.max(np.abs(c.y - d.y)) <= 1e-12 and np.max(np.abs(c.z - d.z)) <= 1e-12
    # the midpoint bit with the implicit Euler rotor: first order, the same solution
    mid = ch.simulate(m, ramp, T=T, dt=dt)
    assert np.max(np.abs(mid.z - b.z)) < 0.01


def test_rotor_characteristic_grid_plant_with_distributed_friction():
    m = uniform(distributed_friction=Coulomb(0.05, 0.02))
    ctrl = drill.PI(1.0, 0.5, 0.5)
    c = drill.simulate(m, controller=ctrl, T=4.0, dt=0.01, solver="characteristics")
    d = drill.simulate(m, controller=ctrl, T=4.0, dt=0.01, solver="layered")
    assert c.params["plant"] == "CharacteristicGridPlant"
    np.testing.assert_array_equal(c.y, d.y)
    np.testing.assert_array_equal(c.z, d.z)


def test_rotor_top_response_is_exact():
    """z_k = z0 + s v_k before v_k is chosen (the plant contract), with the rotor."""
    m = two_section()
    loop = layered.LayeredString(m, 0.01)
    kap = 0.7
    loop.step(0.0, kap)
    for k in range(1, 300):
        z_old = loop.z
        w = loop.arriving_at_top()
        z0, s = loop.top_response(kap)
        v = -0.01 * k
        y, z, u = loop.step(v, kap)
        assert z == pytest.approx(z0 + s * v, rel=1e-14, abs=1e-14)
        # the rotor's implicit Euler step: J_t (z − z_old)/h = Z (w⁺ − z) − u
        assert JT * (z - z_old) / 0.01 == pytest.approx(loop.Z_top * (w - z) - u, rel=1e-12, abs=1e-12)
        assert loop.M[0] == pytest.approx(2 * z - w, rel=1e-14, abs=1e-14)


def test_funnel_controller_with_a_rotor():
    """Measured mode is refused (its reconstruction of y(t−ω) assumes G φ_ξ(0⁺) = u); oracle mode
    runs outside Theorem 4.1 with a warning naming the rotor."""
    m = uniform(law=Coulomb(0.1, 0.1))
    from drill import presets

    _, fc, _ = presets.paper(1.0)
    with pytest.raises(ValueError, match="top_inertia"):
        drill.FunnelController(fc.psi, 1.0, k=50.0, mode="measured").bind(m, T=2.0, warn=False)
    with pytest.warns(UserWarning, match="top rotor"):
        b = drill.FunnelController(fc.psi, 1.0, k=fc.k).bind(m, T=2.0)
    assert any("top rotor" in n for n in b.notes)
