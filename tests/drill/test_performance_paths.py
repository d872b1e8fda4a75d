"""The fast paths compute the same scheme as the general, validated ``Stepper.step``:
the lean loop of ``drill.numerics.fastloop`` (used by ``drill.simulate`` and the closed loop), the float
scalar resolvents, the windowed semismooth Newton and the fixed point for non-monotone bit laws."""
import numpy as np
import pytest

import drill
from drill.numerics.fastloop import LeanLoop
from drill.model.friction import ArctanFriction, Coulomb, PaperBitFriction, RegularisedCoulomb, Stribeck
from drill.numerics.grid import StaggeredGrid
from drill.numerics.stepper import Stepper

BITS = {"Coulomb": Coulomb(0.5, viscous=0.1), "RegularisedCoulomb": RegularisedCoulomb(0.5, 1e-2),
        "PaperBitFriction": PaperBitFriction(), "Stribeck": Stribeck(0.6, 0.4, 0.5, viscous=0.1)}
FDS = {"none": None, "Coulomb": Coulomb(0.05), "arctan": ArctanFriction(0.3)}


def model(bit, fd=None, length=1.0):
    return drill.DrillString(length=length, density=1.0, shear_modulus=1.0, bit_inertia=1.0, Gamma=1.0,
                             bit_friction=bit, distributed_friction=fd)


@pytest.mark.parametrize("scheme", ["euler", "theta"])
@pytest.mark.parametrize("fd", list(FDS))
@pytest.mark.parametrize("bit", list(BITS))
def test_lean_loop_equals_stepper_step(bit, fd, scheme):
    g = StaggeredGrid(model(BITS[bit], FDS[fd]), 40)
    st = Stepper(g, scheme=scheme)
    s = st.initial_state()
    loop = LeanLoop(st, 1e-2)
    loop.reset(s)
    dev = 0.0
    sticks = 0
    for k in range(1, 301):
        t = k * 1e-2
        u = -min(t, 1.0) + 0.3 * np.sin(3 * t)
        s = st.step(s, t, u)
        y, z, tr = loop.step(t, u)
        assert (y == 0.0) == (s.y == 0.0)          # exact sticking is reproduced exactly
        sticks += s.y == 0.0
        dev = max(dev, abs(y - s.y), abs(z - s.z), abs(tr - s.traction),
                  float(np.max(np.abs(loop.velocities() - s.v))), float(np.max(np.abs(loop.strains() - s.x[:g.N]))),
                  abs(loop.stored - g.energy(s.x)), abs(loop.supplied - s.supplied),
                  abs(loop.dissipated - s.dissipated))
    assert dev <= 1e-13
    assert np.abs(s.y) > 0.1                       # a real trajectory (the bit moves at the end)
    if bit in ("Coulomb", "Stribeck"):
        assert sticks > 0                          # ... after sticking at the start


@pytest.mark.parametrize("bit", ["Coulomb", "PaperBitFriction"])
def test_lean_loop_with_top_impedance_equals_stepper_step(bit):
    """The closed loop's top condition σ_top = κ z + u (κ = G/c = 1), as in the PDE plant."""
    g = StaggeredGrid(model(BITS[bit], ArctanFriction(0.3) if bit == "PaperBitFriction" else None), 30)
    st = Stepper(g, scheme="theta")
    s = st.initial_state(u0=0.5, impedance=1.0)
    loop = LeanLoop(st, 2e-2, impedance=1.0)
    loop.reset(s)
    for k in range(1, 151):
        u = 1.0 + np.cos(k * 0.05)
        s = st.step(s, k * 2e-2, u, impedance=1.0)
        y, z, tr = loop.step(k * 2e-2, u)
        assert abs(y - s.y) <= 1e-13 and abs(z - s.z) <= 1e-13 and abs(tr - s.traction) <= 1e-13


def test_simulate_runs_the_lean_loop_and_reports_setup_and_loop_times():
    m = model(Coulomb(0.5, viscous=0.1))
    u = lambda t: -min(t, 1.0)
    r = drill.simulate(m, torque=u, T=3.0, dt=1e-2, cells=50, scheme="theta")
    p = r.params
    assert p["loop"] == "lean"
    for key in ("setup_cpu_s", "loop_cpu_s", "setup_wall_s", "loop_wall_s"):
        assert p[key] >= 0.0
    assert p["setup_wall_s"] + p["loop_wall_s"] <= p["wall_s"] * (1 + 1e-9) + 1e-9
    # the same trajectory and energy as the pure stepper
    st = Stepper(StaggeredGrid(m, 50), scheme="theta")
    s = st.initial_state(u0=u(0.0))
    for k in range(1, r.t.size):
        s = st.step(s, r.t[k], u(r.t[k]))
        assert abs(r.y[k] - s.y) <= 1e-13
    assert abs(r.energy.stored[-1] - st.grid.energy(s.x)) <= 1e-13
    r2 = drill.simulate(m, torque=u, T=3.0, dt=1e-2, cells=50, scheme="theta", solver="clarabel")
    assert r2.params["loop"] == "stepper"
    np.testing.assert_allclose(r2.y, r.y, atol=1e-7)


def test_no_subnormal_numbers_ahead_of_the_front():
    """Far ahead of the wave front the exact solve decays into the subnormal range (slow
    arithmetic); the lean loop's background keeps every stored value normal."""
    g = StaggeredGrid(model(Coulomb(0.5)), 20000)
    st = Stepper(g)
    loop = LeanLoop(st, 1e-4)
    loop.reset(st.initial_state())
    for k in range(1, 11):
        loop.step(k * 1e-4, -1.0)
    tiny = np.finfo(float).tiny
    for a in (loop._X, loop._r, loop._g):
        assert not np.any((a != 0) & (np.abs(a) < tiny))
    v = loop.velocities()
    assert v[0] > 0.9 and np.max(np.abs(v[5000:])) < 1e-100       # the front is near the top


@pytest.mark.parametrize("law", list(BITS.values()) + [ArctanFriction(0.3)], ids=lambda l: type(l).__name__)
def test_scalar_resolver_equals_the_law_resolvent(law):
    res = law.scalar_resolver()
    rng = np.random.default_rng(1)
    for x in np.concatenate([rng.normal(0, 2, 40), [0.0, 1e-4, -3e-3]]):
        for lam in (1e-3, 0.05, 0.2):
            ref = float(law.resolvent(float(x), lam))
            v = res(float(x), lam)
            assert abs(v - ref) <= 1e-13 * (1 + abs(x))
            # warm starts (inside the bracket) find the same root
            assert abs(res(float(x), lam, ref + 1e-3) - ref) <= 1e-13 * (1 + abs(x))
            # and v + lam F(v) ∋ x
            lo, hi = law.bounds(v)
            assert v + lam * float(lo) - 1e-12 * (1 + abs(x)) <= x <= v + lam * float(hi) + 1e-12 * (1 + abs(x))


def test_windowed_newton_matches_global_newton_with_few_global_updates():
    """Set-valued F_d at every node, Courant number 8: the stick/slip front crosses ~8+ nodes per
    step; global semismooth Newton needs one O(N) update per node crossed, the windowed one
    about one global check per step and the same solution (to the Newton tolerance).  Its local
    passes are exact chain solves (monotone.solvers.banded.chain, Coulomb laws on an M-matrix): one per window."""
    g = StaggeredGrid(model(Coulomb(0.5), Coulomb(0.05)), 8000)
    st = Stepper(g)
    ref = Stepper(g)
    act = Stepper(g)                                              # the active-set step (its own figures below)
    for x in (st, ref):
        x.friction.active_set = False                             # the semismooth Newton method alone
    ref.friction.newton_halfwidth = lambda F: 10 * g.N        # no window ever fits: plain global Newton
    s = r = a = st.initial_state()
    for k in range(1, 9):
        s = st.step(s, k * 1e-3, -1.0)
        r = ref.step(r, k * 1e-3, -1.0)
        a = act.step(a, k * 1e-3, -1.0)
        np.testing.assert_allclose(s.v, r.v, rtol=0, atol=1e-11)
        np.testing.assert_allclose(a.v, r.v, rtol=0, atol=1e-11)
    steps = 8
    assert ref.newton_counts["global"] >= 5 * steps                 # the one-node-per-update regime
    assert st.newton_counts["global"] <= 2 * steps
    assert 1 <= st.newton_counts["rounds"] <= 2 * steps
    assert st.newton_counts["window"] <= 4 * st.newton_counts["rounds"]   # one exact solve per window
    # the active-set step: an elimination finds the front, one exact window around the released
    # entries moves it, a second elimination confirms (measured 18 eliminations in 8 steps: 2 per step
    # and two more in the first steps, windows 4 coupling lengths = 32 entries wide)
    assert act.newton_counts["global"] <= 2 * steps + 2 and act.newton_counts["fallback_steps"] == 0
    assert 1 <= act.newton_counts["rounds"] <= 2 * steps and act.newton_counts["window"] <= 2 * steps


def test_fixed_point_for_a_non_monotone_bit_law_equals_newton():
    """§5 loop: 0.3·arctan F_d and the non-monotone §5 bit law; the fixed point (factor
    q/(1 − λγ)) and semismooth Newton give the same step."""
    g = StaggeredGrid(model(PaperBitFriction(), ArctanFriction(0.3)), 50)
    st, newton = Stepper(g), Stepper(g)
    F = st.factor(0.01)
    assert st.friction.picard_ok(F) and F.data("picard_q") < 0.01
    newton.friction.picard_ok = lambda F: False
    s = a = st.initial_state(u0=1.0, impedance=1.0)
    ymax = 0.0
    for k in range(1, 200):
        s = st.step(s, k * 0.01, 1.0 + np.sin(k * 0.1), impedance=1.0)
        a = newton.step(a, k * 0.01, 1.0 + np.sin(k * 0.1), impedance=1.0)
        np.testing.assert_allclose(s.v, a.v, rtol=0, atol=1e-11)
        ymax = max(ymax, abs(s.y))
    assert ymax > 0.05


def test_newton_window_halfwidth_without_cancellation():
    """Strongly mass-dominated steps (d/|e| ~ 1e9): μ = 2/(r + √(r² − 4)) ≈ 1/r, not the cancelled
    (r − √(r² − 4))/2 = 0 (found by fuzzing: log(0))."""
    m = drill.DrillString(length=1e9, density=1e-9, shear_modulus=1.0, bit_inertia=1.0, Gamma=1.0,
                          bit_friction=Coulomb(0.5), distributed_friction=Coulomb(0.05))
    st = Stepper(StaggeredGrid(m, 2))
    F = st.factor(0.03)
    ratio = float(np.min(F.diag[1:-1] / np.sqrt(np.abs(F.off[:-1] * F.off[1:]))))
    assert ratio > 1e8
    w = st.friction.newton_halfwidth(F)
    assert 8 < w <= int(np.ceil(41.5 / np.log(ratio))) + 9        # μ ≈ 1/r: decays within a few nodes
    assert np.isfinite(st.step(st.initial_state(), 0.03, -1.0).y)
