"""DrillString: Assumption 3.1 validation, coefficients, wave quantities, energy norm (3.3)."""
import numpy as np
import pytest

from monotone import NormalCone, ScalarLaw
from drill import DrillString, Section
from drill.model.friction import ArctanFriction, Coulomb, PaperBitFriction, Stribeck



def _understated(law):
    """A non-monotone law whose declared defect γ is too small (F + γI not monotone)."""
    law.gamma = 0.5 * law.gamma
    return law

def base(**kw):
    args = dict(length=1.0, density=1.0, shear_modulus=1.0, bit_inertia=1.0, Gamma=1.0,
                bit_friction=Coulomb(0.5, 0.1))
    args.update(kw)
    return DrillString(**args)


class DecreasingLaw(ScalarLaw):
    """A law that claims to be monotone but is decreasing (must be rejected)."""

    def __init__(self):
        pass

    def _bounds(self, v):
        return -v, -v

    def _resolvent(self, x, lam):  # pragma: no cover - never reached
        return x


@pytest.mark.parametrize("kw, match", [
    ({"length": 0.0}, "length"),
    ({"length": -1.0}, "length"),
    ({"density": -1.0}, "density"),
    ({"density": 0.0}, "density"),
    ({"density": lambda x: 1.0 - x}, "density"),            # vanishes at ξ = ℓ
    ({"density": lambda x: np.where(x < 0.5, 1.0, np.nan)}, "density"),
    ({"shear_modulus": -2.0}, "shear_modulus"),
    ({"shear_modulus": lambda x: np.sin(6 * x)}, "shear_modulus"),
    ({"shear_modulus": lambda x: 1e-14 + x}, "shear_modulus"),  # not bounded away from 0
    ({"bit_inertia": 0.0}, "bit_inertia"),
    ({"Gamma": -1.0}, "Gamma"),
    ({"Gamma": np.inf}, "Gamma"),
    ({"bit_friction": lambda v: v}, "bit_friction"),
    ({"bit_friction": NormalCone(0.0, 1.0)}, "0 ∈ int dom"),
    ({"bit_friction": DecreasingLaw()}, "bit_friction must be maximal monotone"),
    ({"distributed_friction": _understated(PaperBitFriction())}, r"F \+ gamma\*I must be maximal monotone"),
    ({"distributed_friction": NormalCone(-1.0, 1.0)}, "everywhere defined"),
    ({"distributed_friction": lambda xi: DecreasingLaw()}, "distributed_friction must be maximal monotone"),
    ({"distributed_friction": "arctan"}, "distributed_friction"),
    ({"initial_bit_velocity": np.nan}, "initial_bit_velocity"),
    ({"initial_velocity": lambda x: np.where(x > 0.5, np.inf, 0.0)}, "initial_velocity"),
])
def test_assumption_3_1_violations_raise(kw, match):
    with pytest.raises(ValueError, match=match):
        base(**kw)


def test_sections_validation():
    with pytest.raises(ValueError, match="sections"):
        DrillString.from_sections([], 1.0, 1.0, Coulomb(0.5))
    with pytest.raises(ValueError, match=r"sections\[1\].density"):
        DrillString.from_sections([Section(1.0, 1.0, 1.0), Section(0.5, -2.0, 1.0)], 1.0, 1.0, Coulomb(0.5))


def test_non_monotone_bit_law_is_accepted_with_its_defect():
    law = PaperBitFriction()
    m = base(bit_friction=law)
    assert m.bit_gamma == law.gamma > 0
    assert base(bit_friction=Stribeck(1.0, 0.6, 0.1)).bit_gamma == pytest.approx(4.0)
    assert base().bit_gamma == 0.0


def test_uniform_wave_quantities():
    m = base(length=2.0, density=1.0, shear_modulus=4.0)
    assert m.is_uniform
    assert m.wave_speed == pytest.approx(2.0)
    assert m.delay == pytest.approx(1.0)
    assert m.impedance == pytest.approx(2.0)          # G/c = sqrt(G rho)
    v = base(density=lambda x: 1.0 + x)
    assert not v.is_uniform
    for attr in ("wave_speed", "delay", "impedance"):
        with pytest.raises(ValueError, match="constant density"):
            getattr(v, attr)


def test_sections_are_piecewise_constant():
    m = DrillString.from_sections([Section(0.7, 1.0, 2.0), Section(0.3, 3.0, 5.0)], bit_inertia=1.0, Gamma=2.0,
                                  bit_friction=Coulomb(0.5))
    assert m.length == pytest.approx(1.0)
    np.testing.assert_allclose(m.breakpoints, [0.0, 0.7, 1.0])
    np.testing.assert_allclose(m.density(np.array([0.1, 0.69, 0.71, 1.0])), [1, 1, 3, 3])
    np.testing.assert_allclose(m.shear_modulus(np.array([0.1, 0.71])), [2, 5])
    assert not m.is_uniform
    same = DrillString.from_sections([Section(0.5, 1.0, 1.0), Section(0.5, 1.0, 1.0)], 1.0, 1.0, Coulomb(0.5))
    assert same.is_uniform and same.wave_speed == 1.0


def test_position_dependent_distributed_friction():
    m = base(distributed_friction=lambda xi: ArctanFriction(0.3 * (1 + xi)))
    assert m.distributed_friction_at(0.5).gain == pytest.approx(0.45)


def test_energy_norm_of_known_states():
    G, rho, J, Gam = 3.0, 2.0, 0.5, 4.0
    m = base(density=rho, shear_modulus=G, bit_inertia=J, Gamma=Gam, length=2.0)
    xi = np.linspace(0, 2.0, 4001)
    # constant strain 1, momentum rho*sin(pi xi / l), bit momentum 1
    got = m.energy_norm(np.ones_like(xi), rho * np.sin(np.pi * xi / 2.0), 1.0, xi)
    exact = np.sqrt(G * 2.0 + rho * 1.0 + 1.0 / (J * Gam))      # ∫ rho sin^2 = rho*l/2 = rho
    assert got == pytest.approx(exact, rel=1e-6)
    with pytest.raises(ValueError, match="xi"):
        m.energy_norm(np.ones(3), np.ones(3), 0.0, np.array([0.0, 1.0, 0.5]))


def test_compatibility_flags_strong_solutions():
    m = base(initial_strain=0.5)
    assert m.compatibility(0.5)["strong"]
    assert not m.compatibility(0.0)["strong"]
    m2 = base(initial_velocity=1.0, initial_bit_velocity=0.0)
    assert not m2.compatibility(0.0)["strong"]
    assert m2.compatibility(0.0)["bit_residual"] == pytest.approx(1.0)
