"""Issue 14, second round: valid inputs near the limits get the exact answer or a clear error.

* Clarabel (monotone.solvers.conic) on large but valid data, checked against the closed form of the
  Coulomb resolvent (soft thresholding J_λ x = sign(x) max(|x| − λ L, 0)/(1 + λ b)): every
  component within the stated tolerance, or a ConvergenceError saying why.
* The resource estimate accepts what fits (so it cannot refuse everything) and its numbers are
  the ones the message quotes.
* load_npz reads back what save_npz writes (the header checks accept every real result).
* Every solver stops with NonFiniteError naming the quantity instead of a NaN energy.
"""
from __future__ import annotations

import numpy as np
import pytest

import drill
from drill import budget
from drill.numerics import characteristics as chars
from monotone import Coulomb, Nemytskii, Space
from monotone.solvers import prox_clarabel
from monotone.errors import ConvergenceError


def soft(x, lam, level, viscous=0.0):
    return np.sign(x) * np.maximum(np.abs(x) - lam * level, 0.0) / (1.0 + lam * viscous)


def M(**kw):
    base = dict(length=1.0, density=1.0, shear_modulus=1.0, bit_inertia=1.0, Gamma=1.0, bit_friction=Coulomb(0.5, 0.1))
    base.update(kw)
    return drill.DrillString(**base)


CLARABEL_CASES = [
    # (level, viscous, x, lam, weights)
    (1e40, 0.0, np.array([3e40, -1e40, 2e40, 0.5e40]), 1.0, None),
    (1.0, 0.0, np.array([3e6, -3e6, 0.5, 2.0]), 1.0, None),
    (1.0, 0.5, np.array([1e10, 3.0, -2.0]), 1e10, None),
    (1.0, 0.0, np.array([1.0, 3.0]), 1e-10, None),
    (1e-40, 0.0, np.array([3e-40, 1.0]), 1.0, None),
    (1.0, 0.0, np.array([3.0, -2.0, 0.7, 5.0]), 1.0, np.array([1e-10, 1.0, 1e10, 1e5])),
    (2.0, 0.1, np.array([3.0, -2.5, 0.7, 50.0, -1e3]), 0.5, np.array([1e-10, 1e-5, 1.0, 1e5, 1e10])),
]


@pytest.mark.parametrize("level,viscous,x,lam,w", CLARABEL_CASES)
@pytest.mark.parametrize("polish", [False, True])
def test_clarabel_is_exact_per_component_or_says_why(level, viscous, x, lam, w, polish):
    law = Coulomb(level, viscous)
    op = law if w is None else Nemytskii(Space(w), law)
    exact = soft(x, lam, level, viscous)
    try:
        r = prox_clarabel(op, x, lam, polish=polish)
    except ConvergenceError as exc:   # a clear error: the status and, for infeasibility, the range
        msg = str(exc)
        assert ("outside the range clarabel resolves" in msg and "max|x|" in msg) or "per component" in msg, msg
        return
    y = np.atleast_1d(r.value)
    # per component: the stated bound r.tol in X read per component (r.tol/sqrt(w_i)), plus the
    # rounding of the closed form (a few ulps of the data)
    ww = np.ones_like(x) if w is None else w
    tol = r.tol / np.sqrt(ww) + 8 * np.finfo(float).eps * (np.abs(x) + lam * level)
    assert np.all(np.abs(y - exact) <= tol + 1e-300), (y, exact, tol)


def test_clarabel_light_component_is_repaired_not_silently_wrong():
    """Weights 1e-10 .. 1e10: the X-norm bound of clarabel's answer allows an O(1) error in the
    lightest component; the answer is polished to the exact soft threshold."""
    w = np.array([1e-10, 1.0, 1e10, 1e5])
    x = np.array([3.0, -2.0, 0.7, 5.0])
    r = prox_clarabel(Nemytskii(Space(w), Coulomb(1.0)), x, 1.0)
    np.testing.assert_allclose(r.value, soft(x, 1.0, 1.0), rtol=0, atol=1e-12)


def test_budget_accepts_what_fits_and_quotes_its_estimate():
    mem, work = budget.check_run(1000, 500, 2)
    assert mem == budget.BYTES_PER_CELL * 1000 + budget.BYTES_PER_STEP * 500 + 8.0 * 2001 * 2
    assert work == 1000 * 500
    assert budget.available_memory() > mem
    r = drill.simulate(M(), T=0.1, dt=0.01, cells=64)   # a normal run passes the check
    assert np.all(np.isfinite(r.y))
    with pytest.raises(ValueError, match=r"store_fields: the run .*stored fields"):
        old = dict(__import__("os").environ)
        __import__("os").environ["DRILL_MAX_MEMORY"] = "100K"
        try:
            drill.simulate(M(), T=0.1, dt=0.0005, cells=16, store_fields=True)
        finally:
            __import__("os").environ.clear()
            __import__("os").environ.update(old)


def test_npz_round_trip_passes_the_header_checks(tmp_path):
    r = drill.simulate(M(), T=0.1, dt=0.01, cells=8, store_fields=2)
    p = tmp_path / "r.npz"
    r.save_npz(str(p))
    n = drill.result.check_npz_sizes(str(p))
    assert n > 0
    back = drill.SimulationResult.load_npz(str(p))
    np.testing.assert_array_equal(back.y, r.y)
    np.testing.assert_array_equal(back.fields["tau"], r.fields["tau"])
    closed = drill.simulate(M(), controller=drill.FunnelController(psi=drill.Funnel(8.0, 1.0, 0.1), yref=5.0, k=1.0),
                            T=0.2, dt=0.01, cells=10)
    closed.save_npz(str(tmp_path / "c.npz"))
    np.testing.assert_array_equal(drill.SimulationResult.load_npz(str(tmp_path / "c.npz")).e, closed.e)


@pytest.mark.parametrize("solver", ["characteristics", "fast"])
def test_overflowing_energy_is_a_named_non_finite_error(solver):
    """Torque 1e200: y stays finite but ½‖x‖² and Σ u z overflow; both solvers stop with the
    quantity named (the characteristics solver used to return finite y with energy NaN)."""
    with pytest.raises(drill.errors.NonFiniteError, match=r"energy|stored") as info:
        drill.simulate(M(), torque=-1e200, T=0.1, dt=0.01, cells=4, solver=solver)
    assert info.value.t > 0


def test_characteristics_direct_entry_point_checks_the_energy_too():
    with pytest.raises(drill.errors.NonFiniteError, match=r"energy"):
        chars.simulate(M(), torque=lambda t: -1e200, T=0.1, dt=0.01)
