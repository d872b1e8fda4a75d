"""The layered plant's step-by-step path (LayeredString._prepare: transport, cell pass, scattering, node
pass) through the compiled kernel drill.numerics.layered_kernels.prepare against the laws' own vectorised
resolvents (LayeredString.compiled_passes = False, the reference written independently of the kernels), on
the loops that run step by step (the funnel controller, the open loop of LayeredString.step):

* Coulomb and LinearDrop node steps are the same float operations on both paths: the trajectories (y, z,
  u and the controller's e, v, I) agree bit for bit, the friction work of a step to rounding (1e-13);
* a distributed Stribeck law: the kernel's certified warm-started Newton (2e-16 (1 + |x|)) against the
  vectorised one (|g| <= 1e-14 (1 + |x|)): to 1e-13 over the run;
* a law the kernel does not carry (ArctanFriction) takes the reference path;
* a failing node step is an error naming the time, as on the compiled loop."""
from __future__ import annotations

import math
import warnings

import numpy as np
import pytest

import drill
from drill.model.friction import ArctanFriction, Coulomb, LinearDrop, Stribeck
from drill.numerics.layered import LayeredString


def two(**kw):
    secs = [drill.Section(1.0, 1.0, 1.0), drill.Section(0.5 * math.sqrt(2.0), 2.0, 4.0)]
    kw.setdefault("bit_friction", Coulomb(0.3, 0.1))
    return drill.DrillString.from_sections(secs, bit_inertia=0.5, Gamma=1.0, **kw)


def three(**kw):
    secs = [drill.Section(1.0, 1.0, 1.0), drill.Section(0.4, 2.0, 4.0), drill.Section(0.25, 3.0, 1.5)]
    kw.setdefault("bit_friction", Coulomb(0.3, 0.1))
    return drill.DrillString.from_sections(secs, bit_inertia=0.5, Gamma=1.3, **kw)


_STRIB = [Stribeck(0.1 + 0.05 * i, 0.06 + 0.03 * i, 0.2, viscous=0.01) for i in range(3)]

CASES = {
    "Fd Coulomb": (two, dict(distributed_friction=Coulomb(0.05, 0.02)), True),
    "Fd along the string, rotor": (two, dict(distributed_friction=lambda x: Coulomb(0.05 * (1 + x), 0.02 * x),
                                             top_inertia=0.7), True),
    "three sections, LinearDrop and rising ramp": (three, dict(
        distributed_friction=lambda x: LinearDrop(0.1 * (1 + x), 0.06, 0.2, viscous=0.01) if x < 1.2
        else LinearDrop(0.03, 0.08, 0.2)), True),
    "Fd Stribeck": (two, dict(distributed_friction=lambda x: _STRIB[min(int(x * 1.5), 2)]), False),
}


def _drift(n: int, dt: float, ref) -> float:
    """How far two runs of n steps may drift apart when their Stribeck node steps are two roots of one
    equation to different tolerances: the reference's vectorised Newton stops at |g| <= 1e-14 (1 + |x|),
    an error of up to 1e-14 (1 + |v|)/(1 − λγ) per node and step (the kernel's is a certified 2e-16 (1 + |x|))
    (the bound of tests/drill/test_layered_compiled.py)."""
    vmax = 1.0 + max(np.max(np.abs(ref.z)), np.max(np.abs(ref.y)))
    return n * 1e-14 * vmax / (1.0 - dt * max(law.gamma for law in _STRIB))


def funnel(**kw):
    kw.setdefault("allow_nonuniform", True)
    return drill.FunnelController(psi=drill.Funnel(a=2.0, b=1.0, d=0.3), yref=0.8, k=2.0, **kw)


def runs(fn, *args):
    out = []
    for compiled in (True, False):
        LayeredString.compiled_passes = compiled
        try:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                out.append(fn(*args))
        finally:
            LayeredString.compiled_passes = True
    return out


@pytest.mark.parametrize("case", list(CASES))
def test_funnel_loop_through_the_compiled_passes_equals_the_reference(case):
    build, kw, exact = CASES[case]
    m = build(**kw)
    a, b = runs(lambda: drill.simulate(m, controller=funnel(), T=6.0, dt=0.005, solver="layered"))
    tol = 0.0 if exact else _drift(a.t.size - 1, 0.005, b)
    for f in ("y", "z", "u", "e", "v", "I"):
        x, w = getattr(a, f), getattr(b, f)
        if exact:
            np.testing.assert_array_equal(x, w, err_msg=f)
        else:
            assert np.max(np.abs(x - w)) <= tol * max(1.0, np.max(np.abs(w))), f
    assert np.all(np.abs(a.w) < a.psi)                   # the funnel held
    assert np.max(np.abs(a.y)) > 0.1


@pytest.mark.parametrize("case", list(CASES))
def test_each_step_from_the_same_state_equals_the_reference(case):
    """LayeredString.step by step under a torque; before every step the state is copied and _prepare run
    on both paths from it: the invariants P, M after the passes agree to 1e-13 (bit for bit for Coulomb and
    LinearDrop), the friction work to 1e-13 of the stored energy (its rounding); the compiled
    tables were built (the kernel path was taken) and friction did work."""
    build, kw, exact = CASES[case]
    m = build(**kw)
    loop = LayeredString(m, 0.004)
    assert loop._pass_tables() is not None
    loop.step(0.0)
    tol = 0.0 if exact else 1e-13
    worked = 0.0
    for k in range(1, 700):
        P0, M0 = loop.P.copy(), loop.M.copy()
        loop._prepare()                                     # compiled (the default)
        Pa, Ma, wa = loop.P.copy(), loop.M.copy(), loop._work_fd
        loop.P[:], loop.M[:] = P0, M0
        loop._prepared = False
        loop.compiled_passes = False
        try:
            loop._prepare()                                 # the reference, from the same state
        finally:
            del loop.compiled_passes                        # back to the class's (compiled)
        wb = loop._work_fd
        scale = max(1.0, np.max(np.abs(loop.P)), np.max(np.abs(loop.M)))
        assert np.max(np.abs(Pa - loop.P)) <= tol * scale and np.max(np.abs(Ma - loop.M)) <= tol * scale, k
        # the work's rounding is relative to its terms wd·d·v (the kernel reads v_new = (P + M)/2 after the
        # pass, the reference v − d): measured against the stored energy, which bounds a step's work
        assert abs(wa - wb) <= 1e-13 * max(abs(wb), loop.stored_energy()), k
        worked += wb
        loop.step(-0.6 * min(k * 0.004, 1.0) + 0.2 * math.sin(0.02 * k))
    assert worked > 0.0
    assert np.max(np.abs(0.5 * (loop.P + loop.M))) > 0.1     # the string moved


def test_the_field_case_of_figure_6_is_unchanged():
    """The bench case of figure 6 (drill.bench.layered_funnel.field_case) at its two coarsest rungs:
    bit for bit (Coulomb distributed and bit friction)."""
    from drill.bench.layered_funnel import field_case
    from drill.control.closed_loop import simulate_closed_loop

    m, ctrl, T = field_case()
    for q in (1, 2):
        a, b = runs(lambda: simulate_closed_loop(m, ctrl, T=T, dt=T / (60 * q), solver="layered", warn=False))
        for f in ("y", "z", "u", "e", "v", "I"):
            np.testing.assert_array_equal(getattr(a, f), getattr(b, f), err_msg=f)


def test_a_law_the_kernel_does_not_carry_takes_the_reference_path():
    m = two(distributed_friction=ArctanFriction(0.05))
    loop = LayeredString(m, 0.01)
    assert loop._pass_tables() is None
    loop.step(0.0)
    for _ in range(30):
        loop.step(-0.5)
    assert math.isfinite(loop.y) and loop.work > 0.0


@pytest.mark.parametrize("law", [Coulomb(0.05, 0.02), _STRIB[0]])
def test_a_non_finite_node_state_is_an_error_naming_the_time(law):
    m = two(distributed_friction=law)
    loop = LayeredString(m, 0.01)
    loop.step(0.0)
    for _ in range(5):
        loop.step(-0.3)
    loop.P[3] = math.nan
    with pytest.raises(drill.errors.NonFiniteError, match="t = 0.06"):
        loop.step(-0.3)
