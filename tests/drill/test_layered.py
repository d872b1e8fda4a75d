"""The layered exact-transport solver (drill.numerics.layered, issue 17): Goupillaud layering of
piecewise-constant strings.

Checked against mathematics derived independently of the module: the lossless energy of the
packet state, the textbook reflection/transmission coefficients of an impedance jump, a plain
travelling-wave loop of the same layered string (junctions solved as 2x2 linear systems, the
Coulomb bit by case analysis), the uniform characteristics solver and the characteristic-grid
plant, Richardson self-convergence, and the staggered PDE plant under refinement.
"""
from __future__ import annotations

import math
import warnings

import numpy as np
import pytest

import drill
from drill.numerics import characteristics as ch
from drill.numerics import layered
from drill.model.friction import Coulomb
from drill.studies.config import load_config
from drill.studies.fieldscale import FIELD_CONFIG


def sectioned(secs, J=1.0, Gamma=1.0, law=None, **kw):
    return drill.DrillString.from_sections([drill.Section(*s) for s in secs], bit_inertia=J, Gamma=Gamma,
                                           bit_friction=law if law is not None else Coulomb(0.5, 0.1), **kw)


def offsets(cells):
    return np.concatenate([[0], np.cumsum(np.array(cells) + 1)])


def orders(errs):
    e = np.asarray(errs, float)
    return np.log2(e[:-1] / e[1:])


# ----------------------------------------------------------------------------------------------
# energy and scattering (no friction, no input)
# ----------------------------------------------------------------------------------------------
def test_energy_conserved_without_friction_and_input():
    # three sections, impedances 1, 2√2, √1.5 ; travel times 1.0, 0.25, 0.2 (h = 0.01 divides all)
    secs = [(1.0, 1.0, 1.0), (0.25 * math.sqrt(0.5), 4.0, 2.0), (0.2 * math.sqrt(6.0), 0.5, 3.0)]
    bump = lambda x: np.where(np.abs(x - 0.4) < 0.2, np.cos(np.pi * (x - 0.4) / 0.4) ** 2, 0.0)
    m = sectioned(secs, law=Coulomb(0.0, 0.0), initial_velocity=bump, initial_strain=lambda x: 0.5 * bump(x),
                  initial_bit_velocity=0.0)
    r = layered.simulate(m, None, T=6.0, dt=0.01)
    E = r.energy.stored
    assert r.params["cells"] == [100, 25, 20]
    assert np.max(np.abs(r.params["layered_length_change"])) < 1e-12
    # until the first wave reaches the bit (t = 0.4 + 0.25 + 0.2 = 0.85 from ξ = 0.6) E is constant
    early = r.t < 0.84
    assert np.max(np.abs(E[early] - E[0])) <= 1e-14 * E[0]
    # afterwards only the bit's implicit Euler removes energy, exactly J(Δy)²/(2Γ) per step
    bit = np.concatenate([[0.0], np.cumsum(m.bit_inertia * np.diff(r.y) ** 2 / (2.0 * m.Gamma))])
    assert np.max(np.abs(E + bit - E[0])) <= 1e-13 * E[0]
    assert np.max(np.abs(r.energy.numerical_dissipation - bit)) <= 1e-13 * E[0]
    assert bit[-1] > 1e-4 * E[0]                 # the bit did move: the identity was exercised
    assert np.max(np.abs(r.energy.residual())) <= 1e-13 * E[0]


@pytest.mark.parametrize("Z2_over_Z1", [4.0, 0.25, 5.922])
def test_pulse_crossing_a_joint_has_textbook_coefficients(Z2_over_Z1):
    rho2 = math.sqrt(Z2_over_Z1)          # Z2 = √(G2 ρ2) = Z2_over_Z1 (Z1 = 1)
    G2 = Z2_over_Z1 ** 2 / rho2
    c2 = math.sqrt(G2 / rho2)
    secs = [(1.0, 1.0, 1.0), (1.0 * c2, rho2, G2)]   # travel time 1 each
    Z1, Z2 = 1.0, math.sqrt(G2 * rho2)
    bump = lambda x: np.where(np.abs(x - 0.5) < 0.2, np.sin(np.pi * (x - 0.3) / 0.4) ** 2, 0.0)
    # a pure down-going wave: w⁺ = v + c s = 0, w⁻ = 2 bump
    m = sectioned(secs, initial_velocity=bump, initial_strain=lambda x: -bump(x), initial_bit_velocity=0.0)
    h = 0.005
    loop = layered.LayeredString(m, h)
    off = offsets(loop.cells)
    incoming = loop.M[off[0]:off[1]].copy()
    for _ in range(int(round(0.75 / h)) + 1):
        loop.step(0.0)
    # after 0.75: the pulse (support 0.3..0.7) has fully crossed the joint at ξ = 1, neither end reached
    shift = int(round(0.75 / h))
    N1 = loop.cells[0]
    r = (Z1 - Z2) / (Z1 + Z2)
    t_down = 2 * Z1 / (Z1 + Z2)
    # transmitted w⁻ in section 2 at node j came from section-1 node j + N1 − shift
    s2 = loop.M[off[1]:off[2]]
    j = np.arange(s2.size)
    src = j + N1 - shift
    ok = (src >= 0) & (src < N1)
    expect_t = np.zeros(s2.size)
    expect_t[ok] = t_down * incoming[src[ok]]
    assert np.max(np.abs(s2 - expect_t)) <= 1e-14
    # reflected w⁺ in section 1 at node j came from node 2N1 − shift − j
    s1 = loop.P[off[0]:off[1]]
    j = np.arange(N1 + 1)
    src = 2 * N1 - shift - j
    ok = (src >= 0) & (src <= N1)
    expect_r = np.zeros(N1 + 1)
    expect_r[ok] = r * incoming[src[ok]]
    assert np.max(np.abs(s1[:-1] - expect_r[:-1])) <= 1e-14
    # amplitudes: velocity and torque waves, against the formulas
    peak = np.max(incoming)
    assert abs(np.max(np.abs(s2)) - abs(t_down) * peak) <= 1e-14
    assert abs(np.max(np.abs(s1)) - abs(r) * peak) <= 1e-14
    sig_in, sig_t = Z1 * peak, Z2 * np.max(np.abs(s2))          # σ = Z(w⁺ − w⁻)/2 of a one-way wave
    assert abs(sig_t / sig_in - 2 * Z2 / (Z1 + Z2)) <= 1e-13
    assert np.all(loop.M[off[0]:off[1]] == 0.0)                  # nothing else moves down in section 1


# ----------------------------------------------------------------------------------------------
# an independent travelling-wave reference of the layered string (plain loop)
# ----------------------------------------------------------------------------------------------
def reference_loop(secs, N, h, J, Gamma, level, visc, torque, n, sigma0, v0, y0):
    """Per section two lists in flight: down[i][j] = w⁻ at node j (0..N_i−1), up[i][j] = w⁺ at node
    j+1 (1..N_i).  A junction solves v_above = v_below, σ_above = σ_below as a 2x2 system; the top
    σ(0) = u; the bit implicit Euler with Coulomb by stick/slip case analysis."""
    Z = [math.sqrt(G * rho) for _, rho, G in secs]
    c = [math.sqrt(G / rho) for _, rho, G in secs]
    b = np.concatenate([[0.0], np.cumsum([s[0] for s in secs])])
    down, up = [], []
    for i, (L, rho, G) in enumerate(secs):
        xs = [b[i] + L * j / N[i] for j in range(N[i] + 1)]
        down.append([v0(x) - sigma0(x) / Z[i] for x in xs[:-1]])
        up.append([v0(x) + sigma0(x) / Z[i] for x in xs[1:]])
    m = len(secs)
    ys, zs = [], []
    y = y0
    for k in range(n + 1):
        u = torque(k * h)
        if k == 0:
            arr_top = v0(0.0) + sigma0(0.0) / Z[0]     # the data at ξ = 0
        else:
            arr_down = [d.pop() for d in down]        # reach node N_i
            arr_up = [p.pop(0) for p in up]           # reach node 0
            arr_top = arr_up[0]
            for i in range(m - 1):                     # joint below section i
                a, bb = arr_down[i], arr_up[i + 1]
                # unknowns p = w⁺_i (up into i), q = w⁻_{i+1}: (p + a)/2 = (bb + q)/2,
                # Z_i (p − a)/2 = Z_{i+1}(bb − q)/2
                A = np.array([[1.0, -1.0], [Z[i], Z[i + 1]]])
                p, q = np.linalg.solve(A, np.array([bb - a, Z[i] * a + Z[i + 1] * bb]))
                up[i].append(p)
                down[i + 1].insert(0, q)
            w = arr_down[-1]
            a_ = J / h + Gamma * Z[-1]
            x = (J / h * y + Gamma * Z[-1] * w) / a_
            if abs(x) * a_ <= level:
                y = 0.0
            else:
                y = (x - math.copysign(level, x) / a_) / (1.0 + visc / a_)
            up[-1].append(2 * y - w)
        z = arr_top - u / Z[0]
        if k == 0:
            down[0][0] = arr_top - 2 * u / Z[0]
        else:
            down[0].insert(0, arr_top - 2 * u / Z[0])
        ys.append(y)
        zs.append(z)
    return np.array(ys), np.array(zs)


def test_coulomb_bit_matches_travelling_wave_reference():
    h = 0.01
    secs = [(0.6 * 2.0, 1.0, 4.0), (0.3 * 1.5, 2.0, 4.5), (0.2, 3.0, 3.0)]   # τ = 0.6, 0.3, 0.2
    N = [60, 30, 20]
    Gs = np.array([s[2] for s in secs])
    bps = np.concatenate([[0.0], np.cumsum([s[0] for s in secs])])
    sigma0 = lambda x: 0.3 * np.sin(2.0 * x)                  # continuous initial torque
    G_of = lambda x: Gs[np.clip(np.searchsorted(bps, x, side="right") - 1, 0, 2)]
    v0 = lambda x: 0.2 + 0.1 * np.cos(x)
    m = sectioned(secs, J=0.7, Gamma=1.3, law=Coulomb(0.9, 0.2), initial_velocity=v0,
                  initial_strain=lambda x: sigma0(np.asarray(x, float)) / G_of(np.asarray(x, float)),
                  initial_bit_velocity=0.25)
    torque = lambda t: -2.0 * min(t, 1.5) + 0.5 * math.sin(3 * t)
    n = 800
    r = layered.simulate(m, torque, T=n * h, dt=h)
    assert r.params["cells"] == N
    yr, zr = reference_loop(secs, N, h, 0.7, 1.3, 0.9, 0.2, torque, n, lambda x: float(sigma0(x)),
                            lambda x: float(v0(x)), 0.25)
    assert len(r.sticking_intervals) >= 1 and np.max(np.abs(r.y)) > 0.5     # sticks and slips
    assert np.max(np.abs(r.y - yr)) <= 1e-12
    assert np.max(np.abs(r.z - zr)) <= 1e-12


# ----------------------------------------------------------------------------------------------
# one section = the uniform characteristics solver / the characteristic-grid plant
# ----------------------------------------------------------------------------------------------
def test_one_section_equals_characteristics_solver():
    m = drill.DrillString(length=1.0, density=1.0, shear_modulus=2.0, bit_inertia=1.0, Gamma=1.0,
                          bit_friction=Coulomb(0.5, 0.1))
    tq = lambda t: -min(t, 1.0) * 2.0
    errs = []
    T = 8.0 * m.delay
    for q in (50, 100, 200, 400):
        dt = m.delay / q
        r = layered.simulate(m, tq, T=T, dt=dt)
        e = ch.simulate(m, tq, T=T, dt=dt, scheme="euler")
        # same scheme (implicit Euler at the bit, exact transport): equal to rounding
        assert np.max(np.abs(r.y - e.y)) <= 1e-13 * np.max(np.abs(e.y))
        assert np.max(np.abs(r.z - e.z)) <= 1e-13 * np.max(np.abs(e.z))
        mid = ch.simulate(m, tq, T=T, dt=dt)
        errs.append(np.max(np.abs(r.y - mid.y)))
    o = orders(errs)
    print("one section vs the midpoint characteristics solver, sup|Δy|:", errs, "orders", o)
    assert np.all(o > 0.9) and np.all(o < 1.1)     # the schemes differ at first order


def test_one_section_equals_characteristic_grid_plant_with_distributed_friction():
    from drill import presets

    m, ctrl, cfg = presets.paper(1.0)            # F_d = 0.3 arctan, the §5 bit law (non-monotone)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        cl = drill.simulate(m, controller=ctrl, T=cfg["T"], dt=cfg["dt"], cells=cfg["cells"],
                            solver="characteristics")
    assert cl.params["plant"] == "CharacteristicGridPlant"
    r = layered.simulate(m, cl.u, T=cfg["T"], dt=cfg["dt"])    # the plant's top torques, open loop
    assert np.max(np.abs(r.y - cl.y)) <= 1e-12 * np.max(np.abs(cl.y))
    assert np.max(np.abs(r.z - cl.z)) <= 1e-12 * np.max(np.abs(cl.z))


def test_top_feedback_is_solved_exactly_and_impedance_gain_is_transparent():
    m = sectioned([(1.0, 1.0, 1.0), (0.5, 4.0, 4.0)], initial_velocity=lambda x: np.where(x < 0.5, 1.0, 0.0))
    loop = layered.LayeredString(m, 0.01)
    Z = loop.Z_top
    for k in range(300):
        w_top = loop.arriving_at_top()
        z0, s = loop.top_response(Z)
        y, z, u = loop.step(0.1 * k, Z)
        assert z == pytest.approx(z0 + s * 0.1 * k, rel=1e-14, abs=1e-14)
        assert u == pytest.approx(Z * z + 0.1 * k, rel=1e-14, abs=1e-14)
        assert z == pytest.approx(w_top - u / Z, rel=1e-13, abs=1e-13)
        # κ = Z_1: the wave sent down depends on v only, w⁻(0) = −v/Z (non-reflecting top)
        assert loop.M[0] == pytest.approx(-0.1 * k / Z, rel=1e-13, abs=1e-13)


# ----------------------------------------------------------------------------------------------
# field scale: pipe + collars with distributed friction
# ----------------------------------------------------------------------------------------------
def field_string(lengths=None):
    base = load_config(FIELD_CONFIG).build_model()
    secs = list(base.sections)
    if lengths is not None:
        secs = [drill.Section(L, s.density, s.shear_modulus) for L, s in zip(lengths, secs)]
    return drill.DrillString.from_sections(secs, bit_inertia=base.bit_inertia, Gamma=base.Gamma,
                                           bit_friction=base.bit_friction,
                                           distributed_friction=Coulomb(level=0.5, viscous=0.02))


def field_torque(t):
    return -8000.0 * min(t, 1.0)       # N m, ramp to the rotary-table torque in 1 s


def travel_time(m):
    return float(sum(s.length / math.sqrt(s.shear_modulus / s.density) for s in m.sections))


def test_field_scale_first_order_and_pde_plant_agreement():
    m = field_string()
    om = travel_time(m)                 # pipe 9 × collars: dt = ω/(10 q) is commensurate
    T = 6.0 * om
    runs = {q: layered.simulate(m, field_torque, T=T, dt=T / (60 * q)) for q in (5, 10, 20, 40, 80, 160, 320)}
    R = 2.0 * runs[320].y[::2] - runs[160].y         # Richardson reference on the q = 160 grid
    errs = [np.max(np.abs(runs[q].y - R[::160 // q])) for q in (5, 10, 20, 40, 80)]
    o = orders(errs)
    ymax = float(np.max(np.abs(R)))
    print("layered, field scale with F_d: sup|y − y_R| =", errs, "observed orders", o, "max|y| =", ymax)
    # first order: 0.78 from the coarsest pair (q = 5: 30 cells; pre-asymptotic), then 0.90, 0.95, 0.95
    assert o[0] > 0.7 and np.all(o[1:] > 0.85) and np.all(o < 1.2)
    assert len(runs[160].sticking_intervals) >= 1          # the bit sticks before breaking away
    qs = (5, 10, 20, 40)
    R = R[::2]                                       # on the q = 80 grid
    # the staggered PDE plant approaches the same solution as it refines (slower)
    pde = []
    for q in qs:
        p = drill.simulate(m, field_torque, T=T, dt=T / (60 * q), cells=10 * q)
        pde.append(np.max(np.abs(p.y - R[::80 // q])))
    op = orders(pde)
    print("PDE plant (cells 50..400) against the layered reference: sup|Δy| =", pde, "observed orders", op)
    assert np.all(np.diff(pde) < 0) and np.all(op > 0.3)
    assert pde[-1] < 0.02 * ymax


def test_field_scale_noncommensurate_converges_to_unrounded_model():
    m = field_string(lengths=(1796.3, 203.7))
    T = 3.0
    ns = (300, 600, 1200, 2400, 4800)
    runs = {n: layered.simulate(m, field_torque, T=T, dt=T / n) for n in ns + (14400,)}
    for n, r in runs.items():
        h = T / n
        c = np.array([math.sqrt(s.shear_modulus / s.density) for s in m.sections])
        dL = np.array(r.params["layered_length_change"])
        N = np.array(r.params["cells"])
        L = np.array([s.length for s in m.sections])
        assert np.allclose(dL, N * c * h - L, rtol=0, atol=1e-9 * L.max())
        assert np.all(np.abs(dL) <= 0.5 * c * h * (1 + 1e-12))          # at most half a cell
        assert np.allclose(r.params["layered_travel_time_change"], dL / c, rtol=1e-9, atol=1e-15)
    ref = runs[14400]
    errs = [np.max(np.abs(runs[n].y - ref.y[::14400 // n])) for n in ns]
    slope = float(np.polyfit(np.log([T / n for n in ns]), np.log(errs), 1)[0])
    print("non-commensurate field scale: sup|y − y_fine| =", errs, "orders", orders(errs), "LSQ order", slope)
    assert slope > 0.7 and errs[-1] < errs[0] / 8


# ----------------------------------------------------------------------------------------------
# bad input
# ----------------------------------------------------------------------------------------------
def test_bad_input_names_the_parameter():
    m = sectioned([(1.0, 1.0, 1.0), (0.1, 2.0, 2.0)])
    for dt in (0.0, -1.0, float("nan"), "a"):
        with pytest.raises(ValueError, match="dt"):
            layered.simulate(m, None, T=1.0, dt=dt)
    with pytest.raises(ValueError, match="dt must be <= the travel time of every section"):
        layered.LayeredString(m, 0.2)                        # section 1 has τ = 0.1
    with pytest.raises(ValueError, match="T"):
        layered.simulate(m, None, T=-1.0, dt=0.01)
    variable = drill.DrillString(length=1.0, density=lambda x: 1.0 + x, shear_modulus=1.0, bit_inertia=1.0,
                                 Gamma=1.0, bit_friction=Coulomb(0.5))
    with pytest.raises(ValueError, match="model must be piecewise constant"):
        layered.simulate(variable, None, T=1.0, dt=0.01)
    with pytest.raises(ValueError, match="model"):
        layered.simulate("string", None, T=1.0, dt=0.01)
    with pytest.raises(ValueError, match="torque"):
        layered.simulate(m, lambda t: float("nan"), T=1.0, dt=0.01)
    with pytest.raises(ValueError, match="torque"):
        layered.simulate(m, np.zeros(5), T=1.0, dt=0.01)
    with pytest.raises(ValueError, match="scheme must be 'euler'"):
        layered.simulate(m, None, T=1.0, dt=0.01, scheme="midpoint")
    with pytest.raises(ValueError, match="initial"):
        layered.simulate(m, None, T=1.0, dt=0.01, initial={"speed": 1.0})
    from drill.model.friction import Stribeck

    ms = sectioned([(1.0, 1.0, 1.0), (0.1, 2.0, 2.0)], J=1e-6, law=Stribeck(mu_s=1.0, mu_k=0.5, v_s=1e-3))
    with pytest.raises(ValueError, match="dt = .* violates the step condition"):   # γ = 500 > J/dt + ΓZ
        layered.LayeredString(ms, 0.05)


def test_layered_plant_has_the_plant_contract():
    """LayeredPlant is a drill.numerics.plant.Plant: start / step(k, v) / top_response(k) with the
    top condition u = κ z + v solved exactly, step by step the LayeredString it wraps."""
    from drill.numerics.timegrid import TimeGrid

    m = sectioned([(1.0, 1.0, 1.0), (0.3, 4.0, 2.0)], initial_velocity=lambda x: 0.1 * x,
                  distributed_friction=Coulomb(0.05, 0.01))
    h, kappa = 0.01, 0.7
    grid = TimeGrid(2.0, h)
    plant = layered.LayeredPlant(m, grid, impedance=kappa)
    twin = layered.LayeredString(m, h)
    assert plant.cells == sum(twin.cells) and plant.y0 == twin.y0
    with pytest.raises(ValueError, match="start"):
        plant.step(1, 0.0)
    y, z, u = plant.start(0.3)
    assert u == pytest.approx(kappa * z + 0.3, rel=1e-15)
    assert twin.step(0.3, kappa) == (y, z, u)
    for k in range(1, grid.n + 1):
        v = math.sin(0.1 * k)
        z0, s = plant.top_response(k)
        y, z, u = plant.step(k, v)
        assert (y, z, u) == twin.step(v, kappa)
        assert z == pytest.approx(z0 + s * v, rel=1e-13, abs=1e-15)
        assert u == pytest.approx(kappa * z + v, rel=1e-13, abs=1e-15)
    assert plant.k == grid.n


def test_registered_as_solver_layered_in_simulate_and_closed_loop():
    m = field_string(lengths=(1796.3, 203.7))          # not commensurate: lengths are rounded
    T, dt = 2.0, 2e-3
    r = drill.simulate(m, torque=field_torque, T=T, dt=dt, solver="layered")
    ref = layered.simulate(m, field_torque, T=T, dt=dt)
    assert np.array_equal(r.y, ref.y) and np.array_equal(r.z, ref.z)
    assert r.params["layered_length_change"] == ref.params["layered_length_change"]
    assert len(r.params["layered_length_change"]) == 2 and max(map(abs, r.params["layered_length_change"])) > 0
    assert r.params["cells"] == sum(ref.params["cells"]) and r.params["layered_cells"] == ref.params["cells"]
    np.testing.assert_array_equal(r.energy.stored, ref.energy.stored)
    with pytest.raises(ValueError, match="cells must be None for the layered solver: its layering follows from dt"):
        drill.simulate(m, torque=field_torque, T=T, dt=dt, cells=100, solver="layered")
    with pytest.raises(ValueError, match="scheme must be 'euler' for the layered solver"):
        drill.simulate(m, torque=field_torque, T=T, dt=dt, solver="layered", scheme="theta")
    with pytest.raises(ValueError, match="store_fields is not supported by the layered solver"):
        drill.simulate(m, torque=field_torque, T=T, dt=dt, solver="layered", store_fields=True)
    with pytest.raises(ValueError, match="cells .* must be given"):
        drill.simulate(m, torque=field_torque, T=T, dt=dt)
    ctrl = field_funnel()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        cl = drill.simulate(m, controller=ctrl, T=T, dt=dt, solver="layered")
        with pytest.raises(ValueError, match="layering follows from dt"):
            drill.simulate(m, controller=ctrl, T=T, dt=dt, cells=100, solver="layered")
    assert cl.params["plant"] == "LayeredPlant" and cl.params["solver"] == "layered"
    assert cl.params["layered_length_change"] == r.params["layered_length_change"]
    assert cl.params["layered_travel_time_change"] == r.params["layered_travel_time_change"]
    assert np.all(np.abs(cl.w) < cl.psi)


# ----------------------------------------------------------------------------------------------
# the funnel loop on the field-scale sections
# ----------------------------------------------------------------------------------------------
def field_funnel():
    from drill.control.funnel import Funnel, FunnelController

    return FunnelController(psi=Funnel(a=8.0, b=1.0, d=0.2), yref=5.0, k=1e4, allow_nonuniform=True)


def test_field_scale_funnel_loop_first_order_and_pde_plant_agreement():
    from drill.control.closed_loop import simulate_closed_loop

    m = field_string()
    om = travel_time(m)
    T = 6.0 * om
    ctrl = field_funnel()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        runs = {q: simulate_closed_loop(m, ctrl, T=T, dt=T / (60 * q), solver="layered", warn=False)
                for q in (5, 10, 20, 40, 80, 160)}
        for r in runs.values():
            assert r.params["plant"] == "LayeredPlant" and r.params["exact_delay"]
            assert np.all(np.abs(r.w) < r.psi)                          # the funnel holds on every rung
        R = 2.0 * runs[160].y[::2] - runs[80].y                       # Richardson reference, q = 80 grid
        qs = (5, 10, 20, 40)
        errs = [np.max(np.abs(runs[q].y - R[::80 // q])) for q in qs]
        o = orders(errs)
        ymax = float(np.max(np.abs(R)))
        print("funnel loop, layered, field scale with F_d: sup|y − y_R| =", errs, "observed orders", o,
              "max|y| =", ymax)
        assert np.all(o > 0.85) and np.all(o < 1.2)
        pde = []
        for q in qs:
            p = simulate_closed_loop(m, ctrl, T=T, dt=T / (60 * q), cells=10 * q, solver="pde", warn=False)
            pde.append(np.max(np.abs(p.y - R[::80 // q])))
    op = orders(pde)
    print("funnel loop, PDE plant (cells 50..400) against the layered reference: sup|Δy| =", pde,
          "observed orders", op)
    assert np.all(np.diff(pde) < 0) and np.all(op > 0.3)
    assert pde[-1] < 0.01 * ymax


@pytest.mark.parametrize("mode, k, T", [("oracle", 1.0, 10.0), ("measured", 50.0, 5.5)])
def test_one_section_layered_is_the_characteristic_grid_plant_in_both_modes(mode, k, T):
    """One implementation: on the uniform §5 string with F_d, solver="layered" and the closed
    loop's characteristic-grid plant (solver="characteristics") give the same loop bit for bit, in
    oracle mode and in measured mode (the plant's exact top response z_k(v_k); T = 5.5, before
    the F_d reconstruction defect takes w out of the funnel at t ≈ 6, see drill.control.funnel)."""
    from drill import presets

    m, ctrl, cfg = presets.paper(1.0, mode=mode, k=k)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        a = drill.simulate(m, controller=ctrl, T=T, dt=cfg["dt"], solver="characteristics")
        b = drill.simulate(m, controller=ctrl, T=T, dt=cfg["dt"], solver="layered")
    assert a.params["plant"] == "CharacteristicGridPlant" and b.params["plant"] == "LayeredPlant"
    for name in ("y", "z", "u", "e", "w", "v"):
        assert np.array_equal(getattr(a, name), getattr(b, name)), name
    assert np.all(np.abs(b.w) < b.psi)
