"""The PDE solver (drill.simulate, fast path) converges to the exact characteristics solution.

Errors are sup_t |y − y_exact| on the common samples; the exact solution is
drill.numerics.characteristics.simulate at a much finer step (its own error is measured in
test_characteristics.py: ~1e-8 at dt = 2.5e-4 on the issue's case; for the rough data, whose
jumps fall inside steps, it is first order, about 4e-5 at dt = 1e-4, 300 times below the PDE
errors measured against it).  Observed orders are
printed (run with -s) and asserted against the measured values with a margin.

Measured on this machine (y errors, T = 10, Δξ·N = ℓ, (dt, N) = (4e-3, 50), (2e-3, 100),
(1e-3, 200)):
  issue case, implicit Euler   2.24e-2, 1.21e-2, 6.48e-3     order 0.89
  issue case, θ = 1/2          2.52e-3, 8.89e-4, 3.41e-4     order 1.44;  (5e-3, 200): 8.66e-4
  G = 4, ℓ = 2 case, θ = 1/2    1.20e-2, 3.38e-3, 1.24e-3     order 1.64
  strong data (Thm 3.4 a), θ   3.38e-3, 1.36e-3, 7.04e-4     order 1.13
  rough data (Thm 3.4 b), θ    2.46e-2, 1.93e-2, 1.19e-2     order 0.53
"""
from __future__ import annotations

import math
from functools import lru_cache

import numpy as np
import pytest

import drill
from drill.numerics import characteristics as ch
from drill.model.friction import Coulomb

LEVELS = ((4e-3, 50), (2e-3, 100), (1e-3, 200))
T = 10.0


def ramp(t):
    return -min(t, 1.0)


def _model(case: str) -> drill.DrillString:
    p = dict(length=1.0, density=1.0, shear_modulus=1.0, bit_inertia=1.0, Gamma=1.0,
             bit_friction=Coulomb(level=0.5, viscous=0.1))
    if case == "dimensional":
        p.update(length=2.0, shear_modulus=4.0, bit_inertia=0.5, Gamma=2.0)
    elif case == "strong":        # smooth, compatible: Gτ0(0) = u(0) = 0, v0(ℓ) = y0 = 0
        p.update(initial_strain=lambda x: 0.2 * np.sin(np.pi * x),
                 initial_velocity=lambda x: 0.3 * np.cos(np.pi * x / 2))
    elif case == "rough":         # L² data with jumps, Gτ0(0) = 0.4 != u(0) = -0.3, y0 != v0(ℓ)
        p.update(initial_strain=lambda x: np.where(x < 0.5 + 1 / 21, 0.4, -0.1),
                 initial_velocity=lambda x: np.where(np.abs(x - 0.5) < 0.2 + 1 / 31, 0.5, 0.0),
                 initial_bit_velocity=0.2)
    return drill.DrillString(**p)


def _torque(case: str):
    if case == "strong":          # u ∈ W^{2,∞}, u(0) = 0
        return lambda t: -math.sin(t) ** 2 - 0.5 * math.sin(t) ** 2 * min(t, 1.0)
    if case == "rough":
        return lambda t: -0.3 - 0.4 * min(t, 1.0)
    return ramp


REF_DT = {"issue": 2.5e-4, "dimensional": 2.5e-4, "strong": 2.5e-4, "rough": 1e-4}


@lru_cache(maxsize=None)
def exact(case: str):
    return ch.simulate(_model(case), torque=_torque(case), T=T, dt=REF_DT[case])


@lru_cache(maxsize=None)
def pde(case: str, scheme: str, dt: float, cells: int):
    return drill.simulate(_model(case), torque=_torque(case), T=T, dt=dt, cells=cells, scheme=scheme)


def sup_error(case: str, scheme: str, dt: float, cells: int) -> float:
    r, ref = pde(case, scheme, dt, cells), exact(case)
    stride = int(round(dt / REF_DT[case]))
    assert np.allclose(ref.t[::stride], r.t, atol=1e-12, rtol=0)
    return float(np.max(np.abs(r.y - ref.y[::stride])))


def study(case: str, scheme: str, levels=LEVELS) -> tuple[list[float], float]:
    errs = [sup_error(case, scheme, dt, n) for dt, n in levels]
    hs = [dt for dt, _ in levels]
    order = float(np.polyfit(np.log(hs), np.log(errs), 1)[0])
    print(f"\n{case:11s} {scheme:5s} (dt, cells) = {list(levels)}: sup|y - y_exact| = "
          + ", ".join(f"{e:.3e}" for e in errs) + f"; observed order {order:.2f}")
    return errs, order


def test_implicit_euler_converges_to_the_exact_solution():
    errs, order = study("issue", "euler")
    assert all(a > b for a, b in zip(errs, errs[1:]))
    assert order > 0.8                       # measured 0.89
    assert errs[-1] < 1e-2                   # the issue's acceptance: dt = 1e-3, 200 cells (measured 6.5e-3)


def test_theta_half_converges_faster_and_meets_the_design_claim():
    errs, order = study("issue", "theta")
    assert order > 1.3                       # measured 1.44
    e_design = sup_error("issue", "theta", 5e-3, 200)
    print(f"\ntheta = 1/2, dt = 5e-3, 200 cells: sup|y - y_exact| = {e_design:.3e} (DESIGN: ~9e-4)")
    assert e_design < 1.0e-3                 # measured 8.66e-4
    assert errs[-1] < sup_error("issue", "euler", 1e-3, 200) / 10


def test_dimensional_factors_agree_between_pde_and_characteristics():
    """G = 4, ρ = 1 (c = 2, G/c = 2), ℓ = 2, J = 0.5, Γ = 2: the factors c/G and ΓG/c of the
    characteristics reduction and of the staggered grid must agree for the errors to vanish."""
    errs, order = study("dimensional", "theta")
    assert all(a > b for a, b in zip(errs, errs[1:]))
    assert order > 1.4                       # measured 1.64
    assert errs[-1] < 2e-3


def test_pde_solution_satisfies_the_delay_equation_in_the_limit():
    """(3.12') evaluated on the PDE output (y, z, u): the residual is a discretisation error."""
    m = _model("issue")
    rms = [ch.delay_residual(pde("issue", "euler", dt, n), m).rms for dt, n in LEVELS]
    print(f"\ndelay-equation residual (rms) on implicit-Euler PDE solutions: {rms}")
    assert rms[0] / rms[1] > 1.5 and rms[1] / rms[2] > 1.5      # measured 1.73, 1.73
    exact_res = ch.delay_residual(exact("issue"), m)
    assert exact_res.rms < 1e-3 * rms[-1]


def test_strong_and_generalised_solutions_converge():
    """Thm 3.4 (a) smooth compatible data vs (b) rough L² data (jumps, incompatible top and bit
    data): both converge; the generalised solution at a lower rate."""
    strong, p_s = study("strong", "theta")
    rough, p_r = study("rough", "theta")
    assert all(a > b for a, b in zip(strong, strong[1:]))
    assert all(a > b for a, b in zip(rough, rough[1:]))
    assert p_s > 1.0                         # measured 1.13
    assert p_r > 0.4                         # measured 0.53
    assert all(s < r for s, r in zip(strong, rough))


@pytest.mark.slow
def test_implicit_euler_strong_and_generalised_orders():
    strong, p_s = study("strong", "euler", LEVELS + ((5e-4, 400),))
    rough, p_r = study("rough", "euler", LEVELS + ((5e-4, 400),))
    assert p_s > 0.9                         # measured 0.98
    assert p_r > 0.35                        # measured 0.41-0.45


@pytest.mark.slow
def test_fine_levels_and_the_issue_claim_for_implicit_euler():
    """Issue: implicit Euler needs Δt ≈ 2e-4 for an error ≈ 1.4e-3 on this case."""
    errs, order = study("issue", "euler", LEVELS + ((5e-4, 400),))
    assert order > 0.85
    e = sup_error("issue", "euler", 2.5e-4, 800)
    print(f"\nimplicit Euler dt = 2.5e-4, 800 cells: {e:.3e}")
    assert e < 2.5e-3
    errs, order = study("dimensional", "euler", LEVELS + ((5e-4, 400),))
    assert order > 0.6
