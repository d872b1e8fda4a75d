"""The public extension interface of scalar laws (issue 12, item 1): laws written by a user against
monotone.ScalarLaw / monotone.SmoothLaw in their own file (docs/examples/custom_law.py, no toolkit
file edited) run on every path and give the results of the built-in law of the same graph; a
path that cannot serve a law refuses it with a ValueError naming the missing hook."""
import importlib.util
import pathlib

import numpy as np
import pytest

import drill
import drill.numerics.characteristics as ch
import monotone as mt
from drill.control.closed_loop import simulate_closed_loop
from drill.model.friction import RegularisedCoulomb
from drill.control.funnel import Funnel, FunnelController

pytestmark = pytest.mark.filterwarnings("ignore:Theorem 4.1")

_EX = pathlib.Path(__file__).resolve().parents[2] / "docs" / "examples" / "custom_law.py"
_spec = importlib.util.spec_from_file_location("custom_law", _EX)
custom_law = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(custom_law)
SmoothCoulomb, CoulombViscous = custom_law.SmoothCoulomb, custom_law.CoulombViscous

PAIRS = {  # user law, built-in law of the same graph
    "smooth": (lambda: SmoothCoulomb(0.5, 1e-3), lambda: RegularisedCoulomb(0.5, 1e-3)),
    "set-valued": (lambda: CoulombViscous(0.5, 0.1), lambda: mt.Coulomb(0.5, 0.1)),
}
FD = (lambda: CoulombViscous(0.02, 0.05), lambda: mt.Coulomb(0.02, 0.05))


def model(bit, fd=None):
    return drill.DrillString(1.0, 1.0, 1.0, 1.0, 1.0, bit, distributed_friction=fd)


def torque(t):
    return 1.5 * np.sin(2.0 * t)


def assert_same(r_user, r_ref, tol=1e-10):
    for name in ("y", "z"):
        a, b = np.asarray(getattr(r_user, name)), np.asarray(getattr(r_ref, name))
        assert a.shape == b.shape
        assert np.max(np.abs(a - b)) <= tol * (1.0 + np.max(np.abs(b))), name


# -- monotone level ---------------------------------------------------------------------------------
@pytest.mark.parametrize("kind", PAIRS)
def test_user_law_resolvents_equal_the_builtin(kind):
    user, ref = (f() for f in PAIRS[kind])
    x = np.linspace(-3.0, 3.0, 601)
    for lam in (1e-3, 0.1, 2.0):
        J = user.resolvent(x, lam)
        np.testing.assert_allclose(J, ref.resolvent(x, lam), rtol=0, atol=1e-13)
        lo, hi = user.bounds(J)                       # the inclusion x ∈ J + lam F(J)
        assert np.all(J + lam * lo - 1e-12 <= x) and np.all(x <= J + lam * hi + 1e-12)
        fast = user.scalar_resolver()
        assert max(abs(fast(float(a), lam) - float(b)) for a, b in zip(x[::37], J[::37])) <= 1e-13
        np.testing.assert_allclose(user.resolvent_slope(x[1::2], lam), ref.resolvent_slope(x[1::2], lam),
                                   rtol=1e-9, atol=1e-12)
        # prox_clarabel solves the proximal problem of the user's conic form
        np.testing.assert_allclose(mt.prox_clarabel(user, x[::50], lam).value,
                                   mt.prox_clarabel(ref, x[::50], lam).value, atol=1e-6)


def test_user_law_in_a_two_block_sum_is_polished_exactly():
    """D skew (the wave operator's coupling), B = 0 × Nemytskii(user law): the two-block clarabel
    program and the splitting are both polished by the user's pieces to the exact resolvent."""
    rng = np.random.default_rng(3)
    n1, n2 = 4, 5
    X = mt.Space(np.concatenate([rng.uniform(0.5, 2, n1), rng.uniform(0.5, 2, n2)]))
    W = X.weights
    M12 = rng.normal(size=(n1, n2))
    M = np.zeros((n1 + n2, n1 + n2))
    M[:n1, n1:] = M12
    M[n1:, :n1] = -(M12.T * W[:n1][None, :]) / W[n1:][:, None]      # skew in X
    D = mt.Linear(X, M)
    X1, X2 = mt.Space(W[:n1]), mt.Space(W[n1:])
    x = rng.normal(size=n1 + n2) * 2
    out = {}
    for name, law in (("user", CoulombViscous(0.7, 0.2)), ("ref", mt.Coulomb(0.7, 0.2))):
        B = mt.Product(mt.Zero(X1), mt.Nemytskii(X2, law))
        for method in ("clarabel", "splitting"):
            r = mt.resolve_sum(D + B, x, 0.4, method=method)
            assert r.exact
            out[name, method] = r.value
    for method in ("clarabel", "splitting"):
        np.testing.assert_allclose(out["user", method], out["ref", method], atol=1e-12)


# -- drill paths ------------------------------------------------------------------------------------
@pytest.mark.parametrize("kind", PAIRS)
@pytest.mark.parametrize("solver", ["fast", "clarabel"])
def test_user_law_on_the_stepper_paths(kind, solver):
    user, ref = (f() for f in PAIRS[kind])
    ru = drill.simulate(model(user, FD[0]()), torque=torque, T=3.0, dt=1e-2, cells=40, solver=solver)
    rr = drill.simulate(model(ref, FD[1]()), torque=torque, T=3.0, dt=1e-2, cells=40, solver=solver)
    assert_same(ru, rr, 1e-10 if solver == "fast" else 1e-7)


@pytest.mark.parametrize("kind", PAIRS)
def test_user_law_in_the_characteristics_solver(kind):
    user, ref = (f() for f in PAIRS[kind])
    ru = ch.simulate(model(user), torque=torque, T=4.0, dt=1e-3)
    rr = ch.simulate(model(ref), torque=torque, T=4.0, dt=1e-3)
    assert_same(ru, rr)
    if kind == "set-valued":                       # exact sticking survives: same stuck samples
        assert np.array_equal(ru.y == 0.0, rr.y == 0.0) and np.any(ru.y == 0.0)


@pytest.mark.parametrize("kind", PAIRS)
@pytest.mark.parametrize("plant", ["pde", "clarabel", "characteristics", "characteristic-grid"])
def test_user_law_in_the_closed_loop_on_every_plant(kind, plant):
    user, ref = (f() for f in PAIRS[kind])
    damped = plant in ("pde", "clarabel", "characteristic-grid")
    solver = "characteristics" if plant.startswith("characteristic") else plant
    res = []
    for bit, fd in ((user, FD[0]), (ref, FD[1])):
        m = model(bit, fd() if damped else None)
        ctrl = FunnelController(Funnel(8.0, 1.0, 0.1), 2.0, 1.0)
        res.append(simulate_closed_loop(m, ctrl, T=2.0, dt=0.01, cells=50, solver=solver))
    assert_same(*res, 1e-10 if plant != "clarabel" else 1e-7)
    np.testing.assert_allclose(res[0].e, res[1].e, atol=1e-9)


@pytest.mark.parametrize("kind", PAIRS)
def test_user_law_in_measured_mode(kind):
    """The measured-mode controller (error equation with μ < 0, solved by monotone.roots)."""
    user, ref = (f() for f in PAIRS[kind])
    res = []
    for bit in (user, ref):
        ctrl = FunnelController(Funnel(8.0, 1.0, 0.1), 2.0, 60.0, mode="measured")
        res.append(simulate_closed_loop(model(bit), ctrl, T=3.0, dt=0.01, solver="characteristics"))
    assert_same(*res)


# -- refusals naming the missing hook ----------------------------------------------------------------
class TanhNoConic(mt.SmoothLaw):
    """A smooth law with only the required hooks: no conic form."""

    def value(self, v):
        return 0.5 * np.tanh(np.asarray(v, float) / 1e-2)

    def derivative(self, v):
        return 50.0 / np.cosh(np.asarray(v, float) / 1e-2) ** 2


class NoBounds(mt.ScalarLaw):
    def _resolvent(self, x, lam):
        return np.asarray(x, float)


def test_a_smooth_law_with_only_value_and_derivative_runs_the_fast_path():
    law = TanhNoConic()
    x = np.linspace(-1, 1, 41)
    J = law.resolvent(x, 0.05)
    np.testing.assert_allclose(J + 0.05 * law.value(J), x, atol=1e-13)
    r = drill.simulate(model(law), torque=torque, T=1.0, dt=1e-2, cells=20)
    assert np.all(np.isfinite(r.y))


def test_paths_refuse_a_law_without_the_hook_they_need():
    with pytest.raises(ValueError, match="conic_potential"):
        drill.simulate(model(TanhNoConic()), torque=torque, T=1.0, dt=1e-2, cells=20, solver="clarabel")
    with pytest.raises(ValueError, match="conic_potential"):
        mt.prox_clarabel(TanhNoConic(), np.ones(3), 0.1)
    # the clarabel gap form (D neither skew-two-block nor symmetric) needs the conjugate potential
    X = mt.Space(3)
    D = mt.Linear(X, np.array([[1.0, 2.0, 0.0], [-2.0, 1.0, 1.0], [0.0, -1.0, 0.5]]))
    with pytest.raises(ValueError, match="conjugate"):
        mt.resolve_sum(D + mt.Nemytskii(X, CoulombViscous(0.3)), np.ones(3), 0.2, method="clarabel")
    with pytest.raises(ValueError, match="_bounds"):
        NoBounds().image(0.0)
    with pytest.raises(ValueError, match="_resolvent"):
        mt.Nemytskii(mt.Space(2), mt.ScalarLaw()).resolve(np.ones(2), 0.1)
