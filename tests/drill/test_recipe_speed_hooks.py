"""The recipe's smooth laws as distributed friction without the optional ``lipschitz`` hook
(issue 26, item 5): the PDE plant's step takes the damped Newton method of
:meth:`drill.numerics.dfriction.DistributedFrictionSolver.solve_newton` (``value`` and
``derivative`` only, no warning), which agrees with the fixed point of the law with the hook to
1e-10 on the same steps, with independent solves (scipy.optimize.root, a convex program), with
the banded solver on random cases (hypothesis), and fails as a SolverFailure, never as a NaN."""
from __future__ import annotations

import importlib.util
import math
import warnings
from pathlib import Path

import cvxpy as cp
import numpy as np
import pytest
from hypothesis import given, settings, strategies as st
from scipy.optimize import root

import drill
import monotone as mt
from drill.errors import SolverFailure
from drill.model.friction import PaperBitFriction, RegularisedCoulomb
from drill.numerics.dfriction import NewtonFailure
from drill.numerics.grid import StaggeredGrid
from drill.numerics.stepper import Stepper
from monotone.laws import SlowPathWarning, SmoothLaw

_EX = Path(__file__).resolve().parents[2] / "docs" / "examples" / "custom_law.py"
_spec = importlib.util.spec_from_file_location("custom_law_recipe", _EX)
custom_law = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(custom_law)


class NoLipschitz(custom_law.SmoothCoulomb):
    """The recipe's smooth law without the optional ``lipschitz`` hook."""

    lipschitz = None


class Bare(SmoothLaw):
    """A law written to the recipe's minimum: ``value`` and ``derivative`` only (numpy), here
    F(v) = a·v/√(v² + ε²) + b·v."""

    def __init__(self, a: float, eps: float, b: float):
        self.a, self.eps, self.b = a, eps, b

    def value(self, v):
        v = np.asarray(v, float)
        return self.a * v / np.sqrt(v * v + self.eps ** 2) + self.b * v

    def derivative(self, v):
        v = np.asarray(v, float)
        return self.a * self.eps ** 2 / (v * v + self.eps ** 2) ** 1.5 + self.b


def _model(fd, bit=None, **kw):
    return drill.DrillString(1.0, 1.0, 1.0, 1.0, 1.0, bit or RegularisedCoulomb(0.5, 1e-3),
                             distributed_friction=fd, **kw)


def _run(fd):
    return drill.simulate(_model(fd), torque=lambda t: 1.5 * np.sin(2.0 * t), T=1.0, dt=1e-2, cells=30)


def _rhs(st, s, F, u):
    N = st.grid.N
    r, sig, d = np.empty(N + 1), np.empty(N), np.empty(N)
    F.rhs(st.theta, s.x[:N], s.v, s.traction, u, r, sig, d)
    return r


def _inclusion_residual(st, F, r, v):
    """max_j |(r − H v − hΔ F_d(v))_j| / H_jj over the nodes (the smooth part; the bit is exact)."""
    N = st.grid.N
    res = r - F.H_matvec(v)
    fd = np.zeros(N)
    for law, idx in st._groups_s:
        fd[idx] = law.value(v[idx])
    return float(np.max(np.abs(res[:N] - F.lam_d * fd) / F.diag[:N]))


def test_recipe_law_without_lipschitz_takes_newton_without_warning_and_agrees():
    with warnings.catch_warnings():
        warnings.simplefilter("error", SlowPathWarning)
        fast = _run(custom_law.SmoothCoulomb(0.02, 0.05))            # the hook given: fixed point
        new = _run(NoLipschitz(0.02, 0.05))                          # no hook: Newton, no warning
    assert np.max(np.abs(fast.y - new.y)) <= 1e-10 and np.max(np.abs(fast.z - new.z)) <= 1e-10
    assert new.params["fd_newton_steps"] == 100 and new.params["fd_banded_steps"] == 0
    assert fast.params["fd_picard_steps"] == 100 and fast.params["fd_newton_steps"] == 0
    # the run's iteration record is the Newton solves (each one tridiagonal solve)
    assert new.params["newton_iterations"] == new.params["fd_newton_solves"] >= 2 * 100


@pytest.mark.parametrize("bit", [RegularisedCoulomb(0.5, 1e-3), mt.Coulomb(0.5, 0.1),
                                 PaperBitFriction(0.5, 1e-3, 0.4, 0.1)], ids=["smooth", "coulomb", "stribeck"])
@pytest.mark.parametrize("scheme", ["euler", "theta"])
def test_newton_equals_the_fixed_point_on_the_same_steps(bit, scheme):
    """The same states stepped by the law with ``lipschitz`` (fixed point) and without it (Newton):
    the new velocities agree to 1e-10 at every step of a stick-slip run."""
    m_p, m_n = _model(custom_law.SmoothCoulomb(0.02, 0.05), bit), _model(NoLipschitz(0.02, 0.05), bit)
    st_p, st_n = Stepper(StaggeredGrid(m_p, 40), scheme=scheme), Stepper(StaggeredGrid(m_n, 40), scheme=scheme)
    s = st_p.initial_state()
    worst = 0.0
    for k in range(1, 301):
        t, u = 0.01 * k, 1.5 * math.sin(0.02 * k)
        a, b = st_p.step(s, t, u), st_n.step(s, t, u)
        worst = max(worst, float(np.max(np.abs(a.v - b.v))))
        s = a
    assert worst <= 1e-10
    assert st_p.newton_counts["picard_steps"] == 300
    assert st_n.newton_counts["newton_steps"] == 300 and st_n.newton_counts["newton_handover_steps"] == 0


def test_newton_against_scipy_root_on_the_full_system():
    """A smooth bit: the whole step H v + hW F(v) = r is a smooth equation, solved independently by
    scipy.optimize.root (MINPACK hybrd) on random right-hand sides."""
    rng = np.random.default_rng(7)
    law, bit = Bare(0.3, 0.02, 0.05), RegularisedCoulomb(0.5, 0.01)
    st_ = Stepper(StaggeredGrid(_model(law, bit), 6))
    g = st_.grid
    N = g.N
    for h in (1e-3, 0.05, 0.3):
        F = st_.factor(h)
        W = np.concatenate([g.dual, [1.0 / g.Gamma]])
        for _ in range(5):
            r = rng.normal(scale=0.3, size=N + 1)
            v0 = rng.normal(size=N + 1)
            v, its = st_.friction.solve_newton(F, r, v0)

            def eq(x):
                f = np.concatenate([law.value(x[:N]), [bit.value(x[N])]])
                return F.H_matvec(x) + F.h * W * f - r
            ref = root(eq, np.zeros(N + 1), method="hybr", options={"xtol": 1e-13})
            assert np.max(np.abs(eq(ref.x))) <= 1e-14      # MINPACK's root, checked on its own
            assert np.max(np.abs(v - ref.x)) <= 1e-10 * (1 + np.max(np.abs(ref.x)))


def test_newton_against_a_convex_program_with_a_coulomb_bit():
    """A set-valued bit (Coulomb): the step is min ½vᵀHv − rᵀv + h Σ Δ_j φ(v_j) + (h/Γ)(a|v_N| + b v_N²/2),
    φ the recipe law's potential level(√(v² + ε²) − ε), solved by cvxpy/clarabel (to ~1e-7)."""
    rng = np.random.default_rng(3)
    law, bit = NoLipschitz(0.3, 0.05), mt.Coulomb(0.5, 0.1)
    st_ = Stepper(StaggeredGrid(_model(law, bit), 8))
    g = st_.grid
    N = g.N
    F = st_.factor(0.05)
    L = np.linalg.cholesky(np.diag(F.diag) + np.diag(F.off, 1) + np.diag(F.off, -1))
    stuck = 0
    for scale in (0.02, 0.3, 1.0, 0.05, 0.6):
        r = rng.normal(scale=scale, size=N + 1)
        v, _ = st_.friction.solve_newton(F, r, np.zeros(N + 1))
        x = cp.Variable(N + 1)
        pot = law.level * (cp.norm(cp.vstack([x[:N], np.full(N, law.eps)]), 2, axis=0) - law.eps)
        obj = (0.5 * cp.sum_squares(L.T @ x) - r @ x + F.h * (g.dual @ pot)
               + F.h / g.Gamma * (bit.level * cp.abs(x[N]) + 0.5 * bit.viscous * cp.square(x[N])))
        cp.Problem(cp.Minimize(obj)).solve(solver=cp.CLARABEL, tol_gap_abs=1e-12, tol_gap_rel=1e-12,
                                           tol_feas=1e-12)
        assert np.max(np.abs(v - x.value)) <= 1e-6 * (1 + np.max(np.abs(v)))
        stuck += v[N] == 0.0
    assert 0 < stuck < 5              # both a stuck and a sliding bit among the cases


@settings(max_examples=40, deadline=None)
@given(a=st.floats(0.0, 2.0), eps=st.floats(1e-3, 1.0), b=st.floats(0.0, 1.0),
       dt=st.floats(1e-3, 0.5), cells=st.integers(2, 30), seed=st.integers(0, 2 ** 31 - 1),
       coulomb_bit=st.booleans())
def test_recipe_law_random_cases_solve_the_inclusion_and_agree_with_the_banded_solver(a, eps, b, dt, cells, seed,
                                                                                     coulomb_bit):
    """A law with only value/derivative on random grids, steps and right-hand sides: Newton's v
    satisfies the inclusion (relative residual <= 1e-12 at the nodes, the bit resolvent exact) and
    equals the banded semismooth Newton's solution."""
    rng = np.random.default_rng(seed)
    law = Bare(a, eps, b)
    bit = mt.Coulomb(0.5, 0.1) if coulomb_bit else RegularisedCoulomb(0.5, 1e-2)
    st_ = Stepper(StaggeredGrid(_model(law, bit), cells))
    N = st_.grid.N
    F = st_.factor(dt)
    r = rng.normal(scale=rng.choice([1e-3, 0.1, 3.0]), size=N + 1)
    v0 = rng.normal(size=N + 1)
    v, its = st_.friction.solve_newton(F, r, v0)
    assert its >= 1 and np.all(np.isfinite(v))
    sc = max(np.max(np.abs(r[:N]) / F.diag[:N]), abs(r[N]) / F.diag[N], np.max(np.abs(v)))
    assert _inclusion_residual(st_, F, r, v) <= 1e-12 * sc + 1e-300
    vb, _, _ = st_.friction.solve_banded(F, r, v0)
    assert np.max(np.abs(v - vb)) <= 1e-8 * (1 + np.max(np.abs(vb)))


def test_non_monotone_smooth_law_under_the_step_condition():
    """A non-monotone smooth distributed law (PaperBitFriction: a Stribeck dip, γ > 0) with
    dt·γ < ρ: the shifted Newton matrix stays SPD, Newton converges and agrees with the banded
    solver of the γ-shifted problem at every step."""
    law = PaperBitFriction(0.3, 1e-2, 0.5, 0.05)
    assert not law.monotone and law.gamma > 0.5
    dt = 0.5 / law.gamma                                  # dt·γ = 0.5 < ρ = 1
    m = _model(law, mt.Coulomb(0.5, 0.1), initial_velocity=lambda x: 0.5 * np.cos(3 * np.pi * x))
    st_ = Stepper(StaggeredGrid(m, 20))
    s = st_.initial_state()
    for k in range(1, 60):
        F = st_.factor(dt)
        u = 0.8 * math.sin(0.3 * k)
        r = _rhs(st_, s, F, u)
        vb, _, _ = st_.friction.solve_banded(F, r, s.v)
        s = st_.step(s, s.t + dt, u)
        assert np.max(np.abs(s.v - vb)) <= 1e-9 * (1 + np.max(np.abs(vb)))
    assert st_.newton_counts["newton_steps"] == 59 and st_.newton_counts["newton_handover_steps"] == 0


class WrongSlope(NoLipschitz):
    """The recipe law with a wrong derivative (F' < −γ = 0): the Newton matrix is not positive definite."""

    def derivative(self, v):
        return np.full(np.shape(v), -1e6)


class NaNBeyond(Bare):
    """A law that returns NaN for 2 < |v| < 3 (a defect the model's checks on a sample miss)."""

    def value(self, v):
        v = np.asarray(v, float)
        return np.where((np.abs(v) > 2.0) & (np.abs(v) < 3.0), np.nan, super().value(v))


def test_newton_failure_raises_a_solver_failure_and_the_step_hands_over():
    law = WrongSlope(0.3, 0.05)
    st_ = Stepper(StaggeredGrid(_model(law), 10))
    F = st_.factor(0.05)
    N = st_.grid.N
    r = np.linspace(-1, 1, N + 1)
    with pytest.raises(NewtonFailure, match="not positive definite") as exc:
        st_.friction.solve_newton(F, r, np.zeros(N + 1))
    assert isinstance(exc.value, SolverFailure)
    # the step hands over to the banded solver (globally convergent), counted, and solves it
    s = st_.step(st_.initial_state(), 0.05, 1.0)
    assert st_.newton_counts["newton_handover_steps"] == 1 and st_.newton_counts["banded_steps"] == 1
    assert "not positive definite" in st_.friction.last_newton_failure
    ref = Stepper(StaggeredGrid(_model(NoLipschitz(0.3, 0.05)), 10)).step(st_.initial_state(), 0.05, 1.0)
    assert np.max(np.abs(s.v - ref.v)) <= 1e-9


def test_a_law_that_goes_nan_fails_naming_the_step_never_a_nan():
    m = _model(NaNBeyond(0.3, 0.05, 0.1), initial_velocity=2.5)
    st_ = Stepper(StaggeredGrid(m, 10))
    F = st_.factor(0.05)
    N = st_.grid.N
    with pytest.raises(NewtonFailure, match="not finite"):
        st_.friction.solve_newton(F, F.mass * 2.5, np.full(N + 1, 2.5))
    with pytest.raises(SolverFailure, match=r"t = \d"):
        drill.simulate(m, torque=5.0, T=2.0, dt=0.05, cells=10)


class NoLipschitzFamily(custom_law.SmoothCoulomb):
    """The recipe law without ``lipschitz``, declaring ``_params`` (laws varying along the string)."""

    lipschitz = None
    _params = ("level", "eps")


def test_recipe_law_varying_along_the_string_is_one_law_and_agrees_with_the_built_in_family():
    """A callable ξ ↦ law(level(ξ)) of the recipe's law (``_params`` declared) is ONE group with array
    parameters on the Newton path, and steps as the built-in RegularisedCoulomb family (fixed point)
    to 1e-10 on the same states."""
    m_b = _model(lambda xi: RegularisedCoulomb(0.02 * (1 + xi), 0.05 + 0.02 * xi), mt.Coulomb(0.5, 0.1))
    m_u = _model(lambda xi: NoLipschitzFamily(0.02 * (1 + xi), 0.05 + 0.02 * xi), mt.Coulomb(0.5, 0.1))
    with warnings.catch_warnings():
        warnings.simplefilter("error", SlowPathWarning)
        st_b, st_u = Stepper(StaggeredGrid(m_b, 30)), Stepper(StaggeredGrid(m_u, 30))
    assert len(st_u._groups_s) == 1 and st_u._groups_s[0][0].size == 30
    s = st_b.initial_state()
    worst = 0.0
    for k in range(1, 201):
        t, u = 0.01 * k, 1.5 * math.sin(0.02 * k)
        a, b = st_b.step(s, t, u), st_u.step(s, t, u)
        worst = max(worst, float(np.max(np.abs(a.v - b.v))))
        s = a
    assert worst <= 1e-10
    assert st_b.newton_counts["picard_steps"] == 200 and st_u.newton_counts["newton_steps"] == 200


def test_many_laws_of_a_class_without_params_warn_once_naming_the_hook():
    class Plain(Bare):                       # no _params: each node's law is its own group
        pass

    m = _model(lambda xi: Plain(0.3 * (1 + xi), 0.05, 0.1))
    with pytest.warns(SlowPathWarning, match="`_params`"):
        st_ = Stepper(StaggeredGrid(m, 20))
    assert len(st_._groups_s) == 20
    with warnings.catch_warnings():          # once per class
        warnings.simplefilter("error", SlowPathWarning)
        Stepper(StaggeredGrid(m, 20))
