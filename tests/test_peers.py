"""Light correctness checks of the benchmark peers (the paper's method
:func:`drill.bench.baselines.method_of_lines` on the benchmark cases, and :mod:`drill.bench.siconos_peer`):
the exact delay reference
against a closed form, the paper's MOL method converging at first order to it, the staggered
implicit Euler (the system Siconos is given) converging to it, and Siconos reproducing that
implicit Euler step for step.  Runs in a few seconds."""
from __future__ import annotations

import numpy as np
import pytest

from _delay_reference import delay_reference
from drill import presets
from drill.bench.baselines import method_of_lines
from drill.bench.cases import OpenLoopCase, openloop_model, openloop_torque
from drill.bench.siconos_peer import implicit_euler_staggered, run_siconos, siconos_available

CASE = OpenLoopCase()


def simulate_open_loop(N, **kw):
    """The paper's method on the open-loop benchmark case, sampled at 501 equispaced times."""
    return method_of_lines(openloop_model(), torque=openloop_torque, T=CASE.T, N=N,
                           t_eval=np.linspace(0.0, CASE.T, 501), max_wall_s=30.0, **kw)


def simulate_funnel(T=10.0, N=51, **kw):
    """The paper's method on the paper's §5 funnel case ℓ = 1 (:func:`drill.presets.paper`) over
    [0, T], sampled at 501 equispaced times."""
    model, ctrl, _ = presets.paper(1.0)
    return method_of_lines(model, controller=ctrl, T=T, N=N, t_eval=np.linspace(0.0, T, 501), **kw)


@pytest.fixture(scope="module")
def reference():
    return delay_reference(CASE, steps_per_omega=8000)


def _sup_error(t, y, ref):
    tr, yr, _ = ref
    return float(np.max(np.abs(y - np.interp(t, tr, yr))))


def test_delay_reference_matches_closed_form_without_friction():
    """μ = 0: on [ω, 3ω) w_in(t) = −2(c/G)u(t−ω) = 2 min(t−ω, 1) (c = G = 1) is known, and
    J y' = −a(y − w_in) − b y is linear; compare with its exact solution (variation of constants
    for a ramp then a constant)."""
    case = OpenLoopCase(mu=0.0, T=3.0)
    t, y, _ = delay_reference(case, steps_per_omega=20000)
    a, b, J = 1.0, case.viscous, 1.0
    lam = (a + b) / J
    # w = 2 (t−1) on [1, 2], w = 2 on [2, 3): y(s) for s = t − 1
    s = t - 1.0

    def ramp(s):  # solution of y' = −λ y + (2a/J) s, y(0) = 0
        return 2 * a / J * (s / lam - (1 - np.exp(-lam * s)) / lam ** 2)

    exact = np.where(s < 0, 0.0, np.where(s <= 1, ramp(np.clip(s, 0, 1)), 0.0))
    y1 = ramp(1.0)
    yinf = 2 * a / (J * lam)
    late = (s > 1) & (t < 3.0)
    exact[late] = yinf + (y1 - yinf) * np.exp(-lam * (s[late] - 1))
    mask = t < 3.0 - 1e-12
    err = np.max(np.abs(y[mask] - exact[mask]))
    assert err < 1e-4, err  # implicit Euler, h = 5e-5: O(h) error


def test_delay_reference_sticks_exactly_until_breakaway(reference):
    """Set-valued Coulomb: the bit stays at exactly 0 while the arriving torque a·w_in ≤ μ,
    i.e. for t ≤ ω + μ/(2a) = 1.25 (w_in = 2(t−1)), then moves."""
    t, y, _ = reference
    assert np.all(y[t <= 1.25 - 1e-3] == 0.0)
    assert np.all(y[(t > 1.3) & (t < 3)] > 0.0)


def test_paper_mol_converges_first_order(reference):
    """Paper's §5 method (ghost point φ_{−1} = φ_0 − dx u/G, RK23): the bit-velocity error
    against the exact reference halves when N doubles (first order, from the ghost point)."""
    errs = []
    for N in (26, 51, 101):
        r = simulate_open_loop(N, rtol=1e-6, atol=1e-9)
        assert r.completed, r.message
        errs.append(_sup_error(r.t, r.y, reference))
    orders = np.log2(np.array(errs[:-1]) / np.array(errs[1:]))
    assert np.all((orders > 0.8) & (orders < 1.3)), (errs, orders)
    assert errs[1] < 0.06  # DESIGN.md: 4.5e-2 at N = 51


def test_staggered_implicit_euler_converges_to_reference(reference):
    """The semi-discretisation handed to Siconos, by plain implicit Euler with dt = h:
    first-order convergence to the exact characteristics solution (observed 0.85-0.88 here:
    sup-norm error through the stick-slip transitions)."""
    errs = []
    for cells in (50, 100, 200):
        t, y = implicit_euler_staggered(cells, CASE.length / cells, CASE)
        errs.append(_sup_error(t, y, reference))
    orders = np.log2(np.array(errs[:-1]) / np.array(errs[1:]))
    assert np.all(orders > 0.7), (errs, orders)


def test_siconos_reproduces_implicit_euler():
    ok, why = siconos_available()
    if not ok:
        pytest.skip(f"Siconos not available: {why}")
    case = OpenLoopCase(T=3.0)
    r = run_siconos(20, 0.02, case)
    t, y = implicit_euler_staggered(20, 0.02, case)
    assert r.steps == t.size - 1
    assert np.max(np.abs(r.y - y)) < 1e-9


def test_paper_mol_funnel_keeps_error_inside_funnel():
    """Theorem 4.1 (iii) on the peer's closed loop over [0, 3]: |e| < 1 at every step."""
    r = simulate_funnel(T=3.0, N=26, max_wall_s=20.0)
    assert r.completed, r.message
    assert r.max_abs_e < 1.0
    assert not r.left_funnel


def test_peer_input_validation():
    with pytest.raises(ValueError, match="N"):
        simulate_open_loop(2)
    with pytest.raises(ValueError, match="eps"):
        simulate_open_loop(11, eps=0.0)
    with pytest.raises(ValueError, match="history"):
        simulate_funnel(history="sometimes")
    with pytest.raises(ValueError, match="steps_per_omega"):
        delay_reference(CASE, steps_per_omega=0)
    with pytest.raises(ValueError, match="length"):
        OpenLoopCase(length=-1.0)


def test_peer_semidiscretisation_is_the_toolkits():
    """The benchmark compares Siconos with the toolkit per step on the *same* semi-discrete
    system; check that claim: the toolkit's fast implicit Euler and the peer's independent
    sparse-LU implicit Euler agree to rounding (same grid, bit mass lumping and dt)."""
    drill = pytest.importorskip("drill")
    if not hasattr(drill, "simulate"):
        pytest.skip("drill.simulate not available")
    from drill.model.friction import Coulomb

    case = OpenLoopCase(T=4.0)
    m = drill.DrillString(case.length, case.density, case.shear_modulus, case.bit_inertia,
                          case.Gamma, Coulomb(case.mu, case.viscous))
    r = drill.simulate(m, torque=lambda t: -min(t, 1.0), T=case.T, dt=0.02, cells=40,
                       scheme="euler", solver="fast")
    t, y = implicit_euler_staggered(40, 0.02, case)
    np.testing.assert_allclose(r.t, t, atol=1e-12)
    assert np.max(np.abs(np.asarray(r.y) - y)) < 1e-10
