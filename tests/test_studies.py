"""The studies' mathematics: exact reference fields, projections, convergence orders, creep
velocity of regularised friction, exact sticking, the rotary drive law, regime classification."""
from __future__ import annotations

import math
import os

import numpy as np
import pytest

import drill
from drill.studies.config import Torque, load_config
from drill.model.friction import Coulomb, RegularisedCoulomb, Stribeck
from drill.numerics.grid import StaggeredGrid
from drill.studies import (ExactSolution, RotaryDrive, classify_regime, run_convergence, creep_velocity,
                           energy_distance, exact_state, march, project_state)

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
CONFIGS = os.path.join(ROOT, "experiments", "configs")


def unit(law, **kw):
    return drill.DrillString(length=1.0, density=1.0, shear_modulus=1.0, bit_inertia=1.0, Gamma=1.0,
                             bit_friction=law, **kw)


def test_exact_solution_satisfies_the_boundary_conditions():
    """The reconstructed exact fields obey G τ(0,t) = u(t) at the top and v(ℓ,t) = y(t) at the bit
    (paper (1.1)), for times before and after the first reflections."""
    m = drill.DrillString(length=2.0, density=1.0, shear_modulus=4.0, bit_inertia=1.0, Gamma=1.0,
                          bit_friction=Coulomb(level=0.5, viscous=0.1))
    u = Torque(form="ramp", value=-2.0, ramp_time=1.0)
    ex = ExactSolution(m, u, T=6.0, dt_ref=1e-3)
    for t in (0.3, 1.2, 2.7, 4.4, 5.9):
        v0, tau0 = ex.fields(np.array([0.0]), t)
        vl, _ = ex.fields(np.array([2.0]), t)
        assert abs(4.0 * tau0[0] - u(t)) < 1e-9
        assert abs(vl[0] - ex.y(t)) < 1e-9
    # at rest before the first wave arrives (c = 2, the front is at ξ = 2t)
    v, tau = ex.fields(np.array([1.5]), 0.5)
    assert v[0] == 0.0 and tau[0] == 0.0


def test_projection_is_the_L2_projection():
    m = unit(Coulomb(0.5))
    coarse, fine = StaggeredGrid(m, 8), StaggeredGrid(m, 32)
    rng = np.random.default_rng(0)
    # strain: a coarse state refined piecewise constantly per cell projects back exactly;
    # momentum density: dual-cell averages reproduce affine profiles exactly
    xc = rng.normal(size=coarse.dim)
    tau_c, _, Lb = coarse.split(xc)
    a, b = 0.7, -1.3
    lo_f, hi_f = _dual(fine)
    lo_c, hi_c = _dual(coarse)
    L_f = a + b * 0.5 * (lo_f + hi_f)     # the dual-cell averages of a + b ξ
    xf = fine.join(np.repeat(tau_c, 4), L_f, Lb)
    xp = project_state(xf, fine, coarse)
    tau_p, L_p, Lb_p = coarse.split(xp)
    np.testing.assert_allclose(tau_p, tau_c, atol=1e-12)
    # (fine dual cells straddle the coarse dual-cell faces symmetrically except at ξ = 0)
    np.testing.assert_allclose(L_p[1:], (a + b * 0.5 * (lo_c + hi_c))[1:], atol=1e-12)
    assert Lb_p == Lb
    xconst = fine.join(np.full(fine.N, 2.0), np.full(fine.N, -3.0), 1.0)
    np.testing.assert_allclose(project_state(xconst, fine, coarse),
                               coarse.join(np.full(coarse.N, 2.0), np.full(coarse.N, -3.0), 1.0), atol=1e-12)
    # the projection of a random fine state does not increase the energy (an orthogonal projection
    # for unit coefficients, up to the dual cells at the two ends)
    x = rng.normal(size=fine.dim)
    assert energy_distance(project_state(x, fine, coarse), 0 * xc, coarse) <= energy_distance(x, 0 * x, fine) * (1 + 1e-12)


def _dual(g):
    x = g.xi_nodes
    return np.concatenate([[0.0], 0.5 * (x[:-2] + x[1:-1])]), 0.5 * (x[:-1] + x[1:])


def test_exact_state_is_reached_by_the_pde_solver():
    """The discrete solution approaches the projected exact state in the energy norm as the mesh
    is refined jointly (independent check of both the study's reference and the solver)."""
    m = unit(Coulomb(level=0.5, viscous=0.1))
    u = Torque(form="smooth_ramp", value=-1.0, ramp_time=1.0)
    ex = ExactSolution(m, u, T=2.0, dt_ref=2.5e-4)
    errs = []
    for n in (16, 32, 64):
        run = march(m, 2.0, 0.32 / n, n, torque=u, sample_every=0.5)
        errs.append(max(energy_distance(x, exact_state(ex, run.grid, t), run.grid)
                        for t, x in zip(run.sample_t, run.samples)))
    orders = np.log2(np.array(errs[:-1]) / np.array(errs[1:]))
    assert np.all(orders > 0.75), (errs, orders)


def test_convergence_study_orders(tmp_path):
    """Joint refinement against the exact characteristics solution: first order for smooth
    compatible data (Thm 3.4 a), a lower but positive order for rough L² data (Thm 3.4 b)."""
    cfg = load_config(os.path.join(CONFIGS, "convergence_open_loop.toml"))
    cfg.convergence.update(refine=["joint", "time"], levels=3)
    res = run_convergence(cfg, str(tmp_path), workers=1, progress=False, plots=False)
    assert res.reference == "characteristics"
    joint_s = res.orders("joint", "smooth")[1:]
    assert np.all((joint_s > 0.75) & (joint_s < 1.3)), res.table()
    assert np.all(res.orders("joint", "smooth", "order_y")[1:] > 0.75), res.table()
    rough = res.orders("joint", "rough")[1:]
    assert np.all(rough > 0.05) and np.all(rough < joint_s), res.table()
    time_s = res.orders("time", "smooth")[1:]
    assert np.all(time_s > 0.75), res.table()
    import csv

    with open(res.csv_path) as fh:
        rows = list(csv.DictReader(fh))
    assert {"dt", "cells", "error", "order"} <= set(rows[0]) and len(rows) == 12


def test_convergence_self_refinement_variable_coefficients(tmp_path):
    cfg = load_config(os.path.join(CONFIGS, "convergence_variable_coefficients.toml"))
    cfg.convergence.update(levels=3, data=["smooth"])
    cfg.numerics["T"] = 2.0
    res = run_convergence(cfg, str(tmp_path), workers=1, progress=False, plots=False)
    assert res.reference == "self"
    o = res.orders("joint", "smooth")[1:]
    assert np.all(o > 0.6), res.table()
    with pytest.raises(ValueError, match="characteristics' needs a uniform string"):
        cfg.convergence["reference"] = "characteristics"
        run_convergence(cfg, str(tmp_path / "x"), workers=1, progress=False, plots=False)


def test_regularised_law_creeps_at_the_predicted_speed_and_coulomb_sticks():
    """Below breakaway (top torque 0.4 × level): set-valued Coulomb keeps the bit at exactly zero
    velocity, the regularised law level·v/√(v²+ε²) creeps at ε r/√(1−r²), r = Γ|u|/level."""
    level, r = 0.5, 0.4
    u = Torque(form="ramp", value=-r * level, ramp_time=2.0)
    run_c = march(unit(Coulomb(level=level)), 30.0, 0.01, 16, torque=u)
    assert np.max(np.abs(run_c.y)) <= 1e-12
    for eps in (1e-2, 1e-3):
        run = march(unit(RegularisedCoulomb(level=level, eps=eps)), 30.0, 0.01, 16, torque=u)
        creep = np.mean(run.y[run.y.size // 2:])
        pred = creep_velocity(level, eps, -r * level)
        assert abs(creep - pred) < 0.1 * pred, (eps, creep, pred)
        assert np.min(np.abs(run.y[run.y.size // 2:])) > 0  # never exactly stuck
    with pytest.raises(ValueError, match="below the breakaway"):
        creep_velocity(0.5, 1e-3, 0.6)


def test_rotary_drive_obeys_its_law():
    """The recorded top torque equals −sat(k_s(Ωt − φ(0,t)) + c_s(Ω − z)) with φ(0,t_k) = Σ h z_j."""
    d = RotaryDrive(Omega=0.4, k_s=1.0, c_s=0.2, u_max=0.9)
    run = march(unit(Stribeck(mu_s=1.0, mu_k=0.6, v_s=0.1, viscous=0.05)), 20.0, 0.01, 16, drive=d)
    h = 0.01
    phi = np.concatenate([[0.0], np.cumsum(h * run.z[1:])])
    M = d.k_s * (d.Omega * run.t - phi) + d.c_s * (d.Omega - run.z)
    np.testing.assert_allclose(run.u[1:], -np.clip(M[1:], -d.u_max, d.u_max), atol=1e-9)
    assert np.max(np.abs(run.u)) <= d.u_max + 1e-12
    regime, frac = classify_regime(run.y[run.y.size // 2:], 1e-10)
    assert regime in ("stick-slip", "pure slip", "sticking") and 0 <= frac <= 1
    with pytest.raises(ValueError, match="u_max must be finite and > 0"):
        RotaryDrive(Omega=1.0, u_max=0.0)


def test_cycle_period_of_a_sine():
    from drill.studies import cycle_period

    t = np.linspace(0.0, 40.0, 40001)
    assert abs(cycle_period(t, 0.3 + np.sin(2 * np.pi * t / 3.7)) - 3.7) < 1e-3
    assert np.isnan(cycle_period(t, np.ones_like(t)))


def test_classify_regime():
    assert classify_regime(np.zeros(5), 1e-10) == ("sticking", 1.0)
    assert classify_regime(np.ones(4), 1e-10) == ("pure slip", 0.0)
    assert classify_regime(np.array([0.0, 1.0, 0.0, 2.0]), 1e-10) == ("stick-slip", 0.5)


def test_march_input_validation():
    m = unit(Coulomb(0.5))
    with pytest.raises(ValueError, match="exactly one of torque= or drive="):
        march(m, 1.0, 0.1, 4)
    with pytest.raises(ValueError, match="integer multiple"):
        march(m, 1.0, 0.3, 4, torque=Torque())


from hypothesis import given, settings, strategies as st  # noqa: E402

from drill.studies.convergence import interval_average  # noqa: E402


@settings(deadline=None, max_examples=40)
@given(st.lists(st.floats(0.05, 2.0), min_size=2, max_size=12),
       st.lists(st.floats(-5.0, 5.0), min_size=12, max_size=12),
       st.integers(1, 5))
def test_interval_average_conserves_the_integral(widths, vals, m):
    """The averages over a coarser partition of the same interval conserve ∫ f (the L² projection
    onto piecewise constants preserves the mean) and lie between min f and max f."""
    edges = np.concatenate([[0.0], np.cumsum(widths)])
    f = np.array(vals[: len(widths)])
    coarse = np.linspace(0.0, edges[-1], m + 1)
    avg = interval_average(edges[:-1], edges[1:], f, coarse[:-1], coarse[1:])
    assert abs(np.dot(avg, np.diff(coarse)) - np.dot(f, np.diff(edges))) <= 1e-10 * (1 + np.abs(f).sum())
    assert np.all(avg >= f.min() - 1e-12) and np.all(avg <= f.max() + 1e-12)
