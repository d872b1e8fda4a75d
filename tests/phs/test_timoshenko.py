"""Example C: the Timoshenko beam (n = 4) clamped at ξ = 0: the frictionless beam's natural
frequencies converge to the roots of the clamped–free frequency equation at second order in Δξ;
the θ-scheme on a normal mode converges at order 1 (implicit Euler) and 2 (θ = ½); with a
Coulomb damper on the tip's transverse velocity the tip sticks exactly, its force stays in
[−μ, μ], and the sticking time converges."""
import numpy as np
import pytest

from monotone import Partition
from monotone.phs import PHSStepper, StaggeredPHS
from monotone.phs.examples.timoshenko import (BEAM, clamped_free_frequencies, discrete_frequencies, discrete_mode,
                                              timoshenko_beam)


def test_frequency_equation_reference_is_right():
    om = clamped_free_frequencies(3)
    # below the Euler–Bernoulli frequencies λ² √(EI/ρA)/ℓ² (shear and rotary inertia lower them) ...
    eb = np.array([1.875104069, 4.694091133, 7.854757438]) ** 2 * np.sqrt(BEAM["EI"] / BEAM["rhoA"])
    assert np.all(om < eb) and np.all(om > 0.7 * eb)
    # ... and equal to them in the slender limit (stiff shear, no rotary inertia)
    slender = clamped_free_frequencies(3, Ks=BEAM["Ks"] * 1e6, rhoI=BEAM["rhoI"] * 1e-6)
    assert slender == pytest.approx(eb, rel=1e-5)


def test_natural_frequencies_converge_at_second_order():
    ref = clamped_free_frequencies(4)
    errs = []
    for N in (20, 40, 80):
        f = discrete_frequencies(StaggeredPHS(timoshenko_beam(), N), 4)
        errs.append(np.abs(f - ref) / ref)
    errs = np.array(errs)
    orders = np.log2(errs[:-1] / errs[1:])
    assert errs[-1].max() < 1e-4
    assert np.all(orders[:, :2] > 1.95) and np.all(orders[:, :2] < 2.05)   # modes 1, 2: clean second order
    assert np.all(orders[-1] > 1.8)


@pytest.mark.parametrize("theta, order", [(1.0, 1.0), (0.5, 2.0)])
def test_theta_scheme_on_a_normal_mode(theta, order):
    d = StaggeredPHS(timoshenko_beam(), 20)
    om, exact = discrete_mode(d, 0)
    T = 2 * np.pi / om
    errs = []
    for n in (100, 200, 400):
        tr = PHSStepper(d, theta).simulate(0.0, exact(0.0), Partition.uniform(T, n))
        errs.append(max(np.abs(tr.values[k] - exact(tr.times[k])).max() for k in range(n + 1)))
        assert tr.balance_residual.max() <= 1e-12
    obs = np.log2(np.array(errs[:-1]) / np.array(errs[1:]))
    assert np.all(np.abs(obs - order) < 0.1)
    if theta == 0.5:
        assert np.abs(np.diff(tr.energy)).max() <= 1e-12 * tr.energy[0]


def _damped(N, n, mu=500.0, P=2000.0, solver="auto", tol=1e-12, max_iter=50):
    d = StaggeredPHS(timoshenko_beam(damper=mu), N)
    L = BEAM["length"]
    y0 = d.state(effort=lambda x: np.array([P, -P * (L - x)]))      # the static shape under a tip load P
    tr = PHSStepper(d, 1.0, solver=solver, tol=tol, max_iter=max_iter).simulate(0.0, y0, Partition.uniform(0.1, n))
    return d, tr, tr.values[:, d.nQ + d.p_index[N, 0]]


def test_the_damper_sticks():
    mu = 500.0
    stick_times = []
    for N, n in ((20, 500), (40, 1000), (80, 2000)):
        d, tr, vt = _damped(N, n, mu)
        f = tr.selections[:, 0]
        assert np.all(np.abs(f) <= mu * (1 + 1e-12))                  # |Q(ℓ)| <= μ always
        sliding = vt[1:] != 0.0
        assert np.allclose(f[sliding], mu * np.sign(vt[1:][sliding]), rtol=1e-12)   # Q(ℓ) = −μ sgn v while sliding
        last = np.flatnonzero(sliding)[-1]
        assert last < 0.2 * n and not sliding[last + 1:].any()         # stuck exactly, for good, after ~0.012 s
        stick_times.append(tr.times[last + 1])
        assert tr.balance_residual.max() <= 1e-12
        assert np.all(tr.dissipated >= -1e-15)
        assert np.all(np.diff(tr.energy) <= 1e-15 * tr.energy[0])    # implicit Euler, no input: E never grows
    s = np.array(stick_times)
    assert np.abs(s[2] - s[1]) < 0.75 * np.abs(s[1] - s[0])               # the sticking time converges


def test_schur_path_equals_the_banded_engine():
    # compared in the energy norm (the entries' scales differ by 1e13 in SI units); the banded
    # engine's units-free rows test at its default 1e-12 (relative to the step's own velocity scale;
    # the absolute test of before needed 1e-14).  Step 17, where the damper comes to rest, takes
    # the engine 164 iterations (the Newton iterates approach the sticking set from the sliding
    # side and pin it only at the end): hence the cap of 200
    d, a, _ = _damped(20, 200)
    _, b, _ = _damped(20, 200, solver="banded", max_iter=200)
    A = np.concatenate([d.A_Q, d.A_P])
    norm = lambda y: np.sqrt((A * y * y).sum(axis=-1))
    assert norm(a.values - b.values).max() <= 1e-10 * norm(a.values).max()
