"""Non-monotone distributed friction on the PDE plant (issue 24 item 1): laws with ``monotone =
False`` and a defect γ (F + γI monotone) along the string, the step condition dt·γ(ξ_j) < ρ(ξ_j)
of :mod:`drill.numerics.stepper`, the γ-shifted step against an independent convex solve, and the
energy inequality of implicit Euler at every step."""
import cvxpy as cp
import numpy as np
import pytest

import drill
from drill import DrillString
from drill.model.friction import Coulomb, Stribeck
from drill.numerics.grid import StaggeredGrid
from drill.numerics.stepper import Stepper
from monotone.laws import ScalarLaw


class LinearDrop(ScalarLaw):
    """A test law with a Stribeck dip that is piecewise linear: F(0) = [−μ_s, μ_s], on v > 0
    F(v) = max(μ_s − κ v, μ_k) (odd), so F + κI is monotone (γ = κ) with the convex potential
    φ̃(v) = μ_s|v| + ½κ·max(|v| − v_s, 0)², v_s = (μ_s − μ_k)/κ -- expressible in cvxpy."""

    monotone = False

    def __init__(self, mu_s: float, mu_k: float, kappa: float):
        self.mu_s, self.mu_k, self.kappa = float(mu_s), float(mu_k), float(kappa)
        self.gamma = self.kappa
        self.v_s = (self.mu_s - self.mu_k) / self.kappa

    def _bounds(self, v):
        v = np.asarray(v, float)
        f = np.sign(v) * np.maximum(self.mu_s - self.kappa * np.abs(v), self.mu_k)
        return np.where(v == 0, -self.mu_s, f), np.where(v == 0, self.mu_s, f)

    def _resolvent(self, x, lam):
        # v + lam F(v) ∋ x, unique while lam κ < 1
        x = np.asarray(x, float)
        lam = np.broadcast_to(np.asarray(lam, float), x.shape)
        a = np.abs(x)
        w_drop = (a - lam * self.mu_s) / (1.0 - lam * self.kappa)
        w = np.where(w_drop < self.v_s, w_drop, a - lam * self.mu_k)
        return np.where(a <= lam * self.mu_s, 0.0, np.sign(x) * w)


def _model(fd, bit=None, **kw):
    return DrillString(1.0, 1.0, 1.0, 1.0, 1.0, bit or Coulomb(0.5, 0.1), distributed_friction=fd,
                       initial_velocity=lambda x: 0.8 * np.cos(3 * np.pi * x), initial_bit_velocity=0.8, **kw)


def test_non_monotone_distributed_laws_are_accepted_and_bad_defects_refused():
    _model(Stribeck(0.3, 0.2, 0.1, 0.005))
    _model(lambda xi: Stribeck(0.3, 0.2, 0.1 + xi, 0.005))          # position-dependent
    bad = LinearDrop(0.3, 0.2, 1.0)
    bad.gamma = 0.5                                                  # F + 0.5 I is not monotone
    with pytest.raises(ValueError, match="F \\+ gamma\\*I must be maximal monotone"):
        _model(bad)
    bad.gamma = float("nan")
    with pytest.raises(ValueError, match="finite gamma >= 0"):
        _model(bad)


def _independent_step(F, r, h, grid, fd_law, bit):
    """min ½vᵀH̃v − rᵀv + h Σ w_i φ̃_i(v_i) by cvxpy/clarabel (stepper docstring, the γ-shift)."""
    N = grid.N
    gam = np.concatenate([np.full(N, fd_law.gamma), [0.0]])
    w = np.concatenate([grid.dual, [1.0 / grid.Gamma]])
    Ht = np.diag(F.diag - h * w * gam) + np.diag(F.off, 1) + np.diag(F.off, -1)
    v = cp.Variable(N + 1)
    vd = v[:N]
    phi_d = fd_law.mu_s * cp.abs(vd) + 0.5 * fd_law.kappa * cp.square(cp.pos(cp.abs(vd) - fd_law.v_s))
    phi_e = bit.level * cp.abs(v[N]) + 0.5 * bit.viscous * cp.square(v[N])
    L = np.linalg.cholesky(Ht)
    obj = 0.5 * cp.sum_squares(L.T @ v) - r @ v + h * (grid.dual @ phi_d) + h * phi_e / grid.Gamma
    prob = cp.Problem(cp.Minimize(obj))
    prob.solve(solver=cp.CLARABEL)
    v0 = np.asarray(v.value, float)
    # the interior-point answer is accurate to ~1e-8; its pieces (stuck, on the drop, beyond it; the
    # bit stuck or sliding) determine the exact minimiser by one linear solve (the KKT system of
    # those pieces), accepted only if it satisfies every optimality condition (so it is the minimiser)
    c = h * w
    level = np.concatenate([np.full(N, fd_law.mu_s), [bit.level]])
    for thr in (1e-8, 1e-7, 1e-6, 1e-5, 1e-4):      # the stuck set read off v0 at growing thresholds
        stuck = np.abs(v0) < thr
        sgn = np.sign(v0)
        beyond = np.zeros(N + 1, bool)
        beyond[:N] = np.abs(v0[:N]) > fd_law.v_s
        A = Ht.copy()
        rhs = r.copy()
        A[np.arange(N), np.arange(N)] += np.where(beyond[:N], c[:N] * fd_law.kappa, 0.0)
        A[N, N] += c[N] * bit.viscous
        rhs -= c * level * sgn
        rhs[:N] += np.where(beyond[:N], c[:N] * fd_law.kappa * fd_law.v_s * sgn[:N], 0.0)
        free = ~stuck
        x = np.zeros(N + 1)
        x[free] = np.linalg.solve(A[np.ix_(free, free)], rhs[free])
        # optimality: the pieces are kept, and the stuck rows' multipliers lie in [−μ_s, μ_s]
        mult = (r - Ht @ x)[stuck] / c[stuck]
        if (np.all(np.sign(x[free]) == sgn[free])
                and np.all((np.abs(x[:N]) > fd_law.v_s)[free[:N]] == beyond[:N][free[:N]])
                and np.all(np.abs(mult) <= level[stuck] * (1 + 1e-12))):
            assert np.max(np.abs(x - v0)) <= 1e-5 * (1 + np.max(np.abs(v0)))
            return x
    raise AssertionError("no consistent set of pieces near the interior-point solution")


@pytest.mark.parametrize("h", [1e-3, 0.05, 0.4])
def test_step_against_an_independent_convex_solve_of_the_shifted_problem(h):
    fd = LinearDrop(0.3, 0.15, 2.0)               # γ = 2: dt γ < ρ = 1 needs dt < 0.5
    bit = Coulomb(0.5, 0.1)
    m = _model(fd, bit)
    g = StaggeredGrid(m, 12)
    st = Stepper(g, scheme="euler")
    s = st.initial_state(u0=-0.2)
    worst = 0.0
    for k in range(1, 8):
        F = st.factor(h)
        N = g.N
        r, sig, d = np.empty(N + 1), np.empty(N), np.empty(N)
        F.rhs(1.0, s.x[:N], s.v, s.traction, -0.2, r, sig, d)
        ref = _independent_step(F, r, F.h, g, fd, bit)
        s = st.step(s, s.t + h, -0.2)
        worst = max(worst, float(np.max(np.abs(s.v - ref)) / (1.0 + np.max(np.abs(ref)))))
    assert worst <= 1e-9


def test_step_condition_refused_with_dt_node_and_largest_admissible_dt():
    m = _model(lambda xi: Stribeck(0.3, 0.2, 0.1 * (1.0 + xi), 0.005))   # γ(ξ) = 1/(1 + ξ) − 0.005
    st = Stepper(StaggeredGrid(m, 20), scheme="euler")
    with pytest.raises(ValueError) as exc:
        st.factor(1.5)
    msg = str(exc.value)
    assert "dt=1.5" in msg and "node 0" in msg
    dt_max = 1.0 / (1.0 - 0.005)                    # ρ/γ at ξ = 0
    assert f"largest admissible dt is {dt_max:.6g}" in msg
    st.factor(0.99 * dt_max)                         # just admissible: accepted
    with pytest.raises(ValueError, match="node 0"):
        drill.simulate(m, torque=-0.5, T=3.0, dt=1.5, cells=20)


def test_step_condition_at_the_bit_with_shifted_string():
    # the bit's Schur condition with the node block shifted (condition (B)); refused with its dt bound
    m = _model(Stribeck(0.3, 0.2, 0.1, 0.005), bit=Stribeck(0.6, 0.35, 0.003, 0.02))
    st = Stepper(StaggeredGrid(m, 40), scheme="euler")
    with pytest.raises(ValueError, match="bit node 40.*largest admissible dt is") as exc:
        st.factor(0.05)
    dt_ok = float(str(exc.value).split("largest admissible dt is ")[1].split(";")[0])
    assert 0 < dt_ok < 0.05
    st.factor(0.999 * dt_ok)
    with pytest.raises(ValueError):
        st.factor(1.001 * dt_ok)


@pytest.mark.parametrize("fd", [Stribeck(0.3, 0.2, 0.1, 0.005),
                                lambda xi: Stribeck(0.3, 0.15, 0.1, 0.0) if xi < 0.5 else Stribeck(0.4, 0.2, 0.15, 0.01),
                                LinearDrop(0.3, 0.15, 2.0)])
@pytest.mark.parametrize("bit", [Coulomb(0.5, 0.1), Stribeck(0.6, 0.35, 0.3, 0.02)])
def test_energy_inequality_and_inclusion_at_every_step(fd, bit):
    m = _model(fd, bit)
    res = drill.simulate(m, torque=lambda t: -0.6 * min(t, 1.0), T=0.4, dt=2e-3, cells=40)
    E = res.energy
    dE = np.diff(E.stored)
    gap = dE - np.diff(E.supplied) + np.diff(E.dissipated_friction)
    assert np.all(gap <= 1e-12 * (1.0 + E.stored[1:]))      # E_k − E_{k−1} <= supplied − dissipated
    # the step solves the inclusion: H v + h W f = r with f ∈ F(v) (pure stepper, same scheme)
    g = StaggeredGrid(m, 40)
    st = Stepper(g, scheme="euler")
    s = st.initial_state(u0=0.0)
    for k in range(1, 100):
        s = st.step(s, k * 5e-3, -0.6 * min(k * 5e-3, 1.0))
        for j, law in enumerate(g.fd_laws):
            lo, hi = law.bounds(float(s.v[j]))
            assert lo - 1e-9 <= s.fd[j] <= hi + 1e-9
        lo, hi = bit.bounds(float(s.v[-1]))
        assert lo - 1e-9 <= s.fe <= hi + 1e-9
