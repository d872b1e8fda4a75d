"""The compiled loop of the layered plant (drill.numerics.layered_kernels, issue 25 item 2) against the
plant's step-by-step numpy path (LayeredPlant.use_compiled = False) on the existing cases: open loop,
every linear controller, distributed friction (one law, laws varying along the string, non-monotone),
sections, the rotor, a Stribeck bit.  The states (y, z, u) agree bit for bit where the laws' formulas
are the same float operations (Coulomb, Zero, the Stribeck bit's scalar Newton); the node steps of a
distributed Stribeck law are the same root by another safeguarded Newton (the numpy path's vectorised
one), so there to 1e-13; the energies differ by the order of summation only (1e-13 relative)."""
from __future__ import annotations

import math

import numpy as np
import pytest

import drill
from drill.model.friction import ArctanFriction, Coulomb, LinearDrop, Stribeck
from drill.numerics.layered import LayeredPlant, LayeredString


def two(**kw):
    secs = [drill.Section(1.0, 1.0, 1.0), drill.Section(0.5 * math.sqrt(2.0), 2.0, 4.0)]
    kw.setdefault("bit_friction", Coulomb(0.3, 0.1))
    return drill.DrillString.from_sections(secs, bit_inertia=0.5, Gamma=1.0, **kw)


_STRIB = [Stribeck(0.1 + 0.05 * i, 0.06 + 0.03 * i, 0.2, viscous=0.01) for i in range(3)]

CASES = {
    "bit only": dict(),
    "rotor": dict(top_inertia=0.7),
    "Fd Coulomb": dict(distributed_friction=Coulomb(0.05, 0.02)),
    "Fd along the string": dict(distributed_friction=lambda x: Coulomb(0.05 * (1 + x), 0.02 * x), top_inertia=0.7),
    "Fd Stribeck": dict(distributed_friction=lambda x: _STRIB[min(int(x * 1.5), 2)], top_inertia=0.7),
    "Fd LinearDrop": dict(distributed_friction=lambda x: Coulomb(0.05, 0.02) if x < 0.4 else
                          (LinearDrop(0.1 * (1 + x), 0.06 * (1 + x), 0.2, viscous=0.01 * x) if x < 1.2 else
                           LinearDrop(0.03, 0.08, 0.2)), top_inertia=0.7),     # the last: a rising ramp
    "Fd three laws": dict(distributed_friction=lambda x: Coulomb(0.05, 0.02) if x < 0.4 else
                          (_STRIB[1] if x < 1.0 else LinearDrop(0.15, 0.05, 0.3, viscous=0.01)), top_inertia=0.7),
    "LinearDrop bit": dict(bit_friction=LinearDrop(0.5, 0.3, 0.2, 0.05),
                           distributed_friction=lambda x: LinearDrop(0.05 + 0.02 * x, 0.03, 0.1)),
    "Stribeck bit": dict(bit_friction=Stribeck(0.5, 0.3, 0.2, 0.05), distributed_friction=Coulomb(0.05, 0.02)),
    "uniform": "uniform",
}
CONTROLLERS = {"open": None, "PI": drill.PI(1.0, 0.5, 0.5), "SoftTorque": drill.SoftTorque(1.0, reflection=0.3),
               "ZTorque": drill.ZTorque(1.0, 0.05)}


def model(name):
    kw = CASES[name]
    if kw == "uniform":
        return drill.DrillString(1.0, 1.0, 1.0, 0.5, 1.0, Coulomb(0.3, 0.1), distributed_friction=Coulomb(0.05, 0.02),
                                 top_inertia=0.4)
    return two(**kw)


def both(m, ctrl, T=6.0, dt=0.005, solver="layered"):
    """(compiled loop, numpy path): the second with the friction passes by the laws' own resolvents too
    (LayeredString.compiled_passes = False), the reference written independently of the kernels."""
    out = []
    for compiled in (True, False):
        LayeredPlant.use_compiled = compiled
        LayeredString.compiled_passes = compiled
        try:
            if ctrl is None:
                out.append(drill.simulate(m, torque=lambda t: -min(t, 1.0) + 0.2 * math.sin(5 * t), T=T, dt=dt,
                                          solver=solver))
            else:
                out.append(drill.simulate(m, controller=ctrl, T=T, dt=dt, solver=solver))
        finally:
            LayeredPlant.use_compiled = True
            LayeredString.compiled_passes = True
    return out


@pytest.mark.parametrize("ctrl", list(CONTROLLERS))
@pytest.mark.parametrize("case", list(CASES))
def test_compiled_loop_equals_the_numpy_path(case, ctrl):
    m = model(case)
    a, b = both(m, CONTROLLERS[ctrl])
    assert a.params["loop"] == "compiled" and b.params["loop"] == "python"
    exact = case not in ("Fd Stribeck", "Fd three laws")
    n = a.t.size - 1
    # Fd Stribeck: the numpy path's vectorised root stops at |g| <= 1e-14 (1 + |x|) (an error of up to
    # 1e-14 (1 + |v|)/(1 − λγ) per node and step), the compiled one at a certified 2e-16 (1 + |x|):
    # they may drift apart by n steps of that tolerance
    vmax = 1.0 + max(np.max(np.abs(b.z)), np.max(np.abs(b.y)))
    tol = 0.0 if exact else n * 1e-14 * vmax / (1.0 - 0.005 * max(l.gamma for l in _STRIB))
    for x, w in ((a.y, b.y), (a.z, b.z), (a.u, b.u)):
        if exact:
            np.testing.assert_array_equal(x, w)
        else:
            assert np.max(np.abs(x - w)) <= tol * max(1.0, np.max(np.abs(w)))
    if ctrl == "open":
        for f in ("stored", "supplied", "dissipated_friction", "numerical_dissipation"):
            x, w = getattr(a.energy, f), getattr(b.energy, f)
            assert np.max(np.abs(x - w)) <= max(1e-13, 10 * tol) * np.max(np.abs(b.energy.stored)), f
    else:
        for f in ("e", "I", "v"):
            x, w = getattr(a, f), getattr(b, f)
            assert np.max(np.abs(x - w)) <= tol * max(1.0, np.max(np.abs(w))), f
    assert np.max(np.abs(b.y)) > 0.1            # the bit moved


def test_characteristic_grid_plant_runs_compiled():
    m = model("uniform")
    a, b = both(m, CONTROLLERS["PI"], dt=0.01, solver="characteristics")
    assert a.params["plant"] == "CharacteristicGridPlant" and a.params["loop"] == "compiled"
    np.testing.assert_array_equal(a.y, b.y)
    np.testing.assert_array_equal(a.z, b.z)


def test_other_laws_and_the_funnel_controller_use_the_numpy_path():
    m = two(distributed_friction=ArctanFriction(0.05))
    r = drill.simulate(m, torque=-0.5, T=1.0, dt=0.01, solver="layered")
    assert r.params["loop"] == "python"
    from drill import presets

    pm, fc, cfg = presets.paper(1.0)
    with pytest.warns(UserWarning):
        a = drill.simulate(pm, controller=fc, T=2.0, dt=cfg["dt"], solver="characteristics")
    assert a.params["plant"] == "CharacteristicGridPlant" and a.params["loop"] == "python"


def test_a_non_finite_state_is_an_error_naming_the_time():
    m = two()
    with pytest.raises(drill.errors.NonFiniteError, match="t = "):
        drill.simulate(m, torque=lambda t: -1e300 * (1 + t), T=1.0, dt=0.01, solver="layered")


def test_compiled_run_then_steps_continue_the_same_state():
    """The compiled run leaves the plant's state (invariants, y, z, k) as the step-by-step path does:
    steps after it continue identically."""
    from drill.numerics.layered import LayeredString
    from drill.numerics import layered_kernels  # noqa: F401  (compiled on import of the kernel)

    m = model("Fd along the string")
    a, b = LayeredString(m, 0.01), LayeredString(m, 0.01)
    a.step(0.0)
    b.step(0.0)
    n = 150
    out = tuple(np.zeros(n + 1) for _ in range(6))
    v = np.linspace(0.0, -1.0, n + 1)
    status, k = a.run_compiled(n, 0.0, v, out)
    assert (status, k) == (0, n)
    for j in range(1, n + 1):
        b.step(v[j])
    np.testing.assert_array_equal(a.P, b.P)
    np.testing.assert_array_equal(a.M, b.M)
    assert (a.y, a.z, a.k) == (b.y, b.z, b.k)
    for j in range(20):
        assert a.step(-0.3) == b.step(-0.3)


def test_compiled_stribeck_node_step_against_an_independent_solve():
    """The kernel's node resolvent (warm-started Newton with a certified stop) against brentq on the
    law's formula, from random arguments, steps and warm states (including none and far ones)."""
    from scipy.optimize import brentq

    from drill.numerics.layered_kernels import _stribeck_warm, stribeck_constants

    rng = np.random.default_rng(7)
    worst = 0.0
    for _ in range(3000):
        mu_s = rng.uniform(0.0, 2.0)
        mu_k = mu_s * rng.uniform(0.2, 1.0)
        vs, visc = rng.uniform(0.05, 1.0), rng.choice([0.0, rng.uniform(0.0, 0.5)])
        gam = max(0.0, (mu_s - mu_k) / vs - visc)
        lam = rng.uniform(0.0, 0.999 / gam if gam > 0 else 1.0)
        x = rng.normal(0.0, 3.0)
        wp = rng.choice([0.0, abs(x) * rng.uniform(0, 1.5), rng.uniform(0, 10)])
        ep = math.exp(-wp / vs)
        q = np.array([[mu_s, mu_k, vs, visc, 0.0, 0.0, 0.0, 0.0]])
        stribeck_constants(q, np.array([lam]))
        got, ok, _, _ = _stribeck_warm(x, lam, mu_s, mu_k, visc, *q[0, 4:], wp, ep)
        assert ok
        if abs(x) <= lam * mu_s:
            want = 0.0
        else:
            f = lambda w: w + lam * (mu_s + (mu_k - mu_s) * (1 - math.exp(-w / vs)) + visc * w) - abs(x)
            want = math.copysign(brentq(f, 0.0, abs(x), xtol=1e-300, rtol=1e-15, maxiter=500), x)
        worst = max(worst, abs(got - want) / (1.0 + abs(x)))
    assert worst <= 4e-15


def test_fieldcase_profiles_through_the_compiled_closed_loop():
    """drill.studies.fieldcase reads the profiles between the compiled loop's chunks: the same
    series and profiles as the step-by-step path (Well B, Stribeck along the string, rotor, PI)."""
    from drill.studies.fieldcase import well_b_case
    from drill.studies.fieldcase import run_fieldcase

    case = well_b_case()
    runs = []
    for compiled in (True, False):
        LayeredPlant.use_compiled = compiled
        try:
            runs.append(run_fieldcase(case, T=3.0, dt=0.01, solver="layered"))
        finally:
            LayeredPlant.use_compiled = True
    a, b = runs
    assert a.params["loop"] == "compiled" and b.params["loop"] == "python" and not a.failed
    assert a.snap_t.size == b.snap_t.size > 10
    np.testing.assert_array_equal(a.snap_t, b.snap_t)
    n = a.t.size
    for x, w in ((a.motor_torque, b.motor_torque), (a.top_speed, b.top_speed), (a.bit_speed, b.bit_speed),
                 (a.torque_profiles, b.torque_profiles), (a.speed_profiles, b.speed_profiles)):
        scale = max(1.0, float(np.max(np.abs(w))))
        assert np.max(np.abs(x - w)) <= n * 1e-14 * scale * 10
