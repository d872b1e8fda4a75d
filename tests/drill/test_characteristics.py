"""The exact characteristics solver of the uniform drill string (Thm 3.5, (3.12)).

Everything here is checked against mathematics that is derived independently of the solver:
a DDE reference integrated by scipy (method of steps), the breakaway threshold of a stuck bit,
the d'Alembert formula (3.6) by quadrature, the energy identity, and self-convergence.
"""
from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import example, given, settings, strategies as st
from scipy.integrate import solve_ivp

import drill
from drill.numerics import characteristics as ch
from drill.model.friction import Coulomb, RegularisedCoulomb, Stribeck


def string(length=1.0, rho=1.0, G=1.0, J=1.0, Gamma=1.0, law=None, **kw):
    return drill.DrillString(length=length, density=rho, shear_modulus=G, bit_inertia=J, Gamma=Gamma,
                             bit_friction=law if law is not None else Coulomb(level=0.5, viscous=0.1), **kw)


def ramp(t):
    return -min(t, 1.0)


def observed_order(hs, errs) -> float:
    """Least-squares slope of log err against log h."""
    return float(np.polyfit(np.log(hs), np.log(errs), 1)[0])


# ----------------------------------------------------------------------------------------------
# an independent reference: the delay equation integrated by DOP853, method of steps
# ----------------------------------------------------------------------------------------------
def dde_reference(model, u, T, b):
    """Linear bit law F_e(y) = b y, zero initial data.  Derived from the invariants by hand:
    w_in = 0 on [0, ω); w_in(t) = 2y(t−2ω) − w_in(t−2ω)·[t >= 2ω] − 2(c/G)u(t−ω) for t >= ω;
    J y' = −(ΓG/c)(y − w_in) − b y.  Returns y(t) as a callable."""
    c, om, G = model.wave_speed, model.delay, float(model.shear_modulus(np.array([0.0]))[0])
    a, J = model.Gamma * G / c, model.bit_inertia
    pieces = []

    def y_of(s):
        if s <= 0:
            return 0.0
        k = min(int(s / om), len(pieces) - 1)
        return float(pieces[k].sol(s)[0])

    def w_in(t):
        if t < om:
            return 0.0
        val = -2.0 * c / G * u(t - om)
        if t >= 2 * om:
            val += 2.0 * y_of(t - 2 * om) - w_in(t - 2 * om)
        return val

    y0 = 0.0
    k = 0
    while k * om < T:
        t0, t1 = k * om, min((k + 1) * om, T)
        sol = solve_ivp(lambda t, y: [(-a * (y[0] - w_in(t)) - b * y[0]) / J], (t0, t1), [y0],
                        method="DOP853", rtol=1e-12, atol=1e-14, dense_output=True)
        assert sol.success
        pieces.append(sol)
        y0 = float(sol.y[0, -1])
        k += 1
    return np.vectorize(y_of)


@pytest.mark.parametrize("params", [dict(), dict(length=2.0, G=4.0, rho=1.0, J=0.5, Gamma=2.0)],
                        ids=["unit", "dimensional"])
def test_linear_case_converges_at_second_order_to_the_delay_equation(params):
    b = 0.3
    m = string(law=Coulomb(level=0.0, viscous=b), **params)
    u = lambda t: -math.sin(t) ** 2          # u(0) = 0: compatible with zero data
    T = 6.0
    yref = dde_reference(m, u, T, b)
    hs, errs = [], []
    for M in (100, 200, 400):
        r = ch.simulate(m, torque=u, T=T, dt=m.delay / M)
        hs.append(r.t[1])
        errs.append(np.max(np.abs(r.y - yref(r.t))))
    p = observed_order(hs, errs)
    print(f"\nlinear bit law vs DOP853 delay reference ({params or 'unit'}): errors {errs}, order {p:.2f}")
    assert np.max(np.abs(yref(r.t))) > 0.1             # a nontrivial solution
    assert errs[-1] < 3e-6 * max(1.0, np.max(np.abs(yref(r.t))))   # measured 2.1e-6 (unit case), h = ω/400
    assert p > 1.9                                                    # measured 2.00


def test_self_convergence_second_order_open_loop_case():
    """The issue's case (Coulomb 0.5 + viscous 0.1, u = −min(t,1), ℓ = 1, T = 10)."""
    m = string()
    ref = ch.simulate(m, torque=ramp, T=10.0, dt=1 / 8000)
    hs, errs = [], []
    for M in (500, 1000, 2000):
        r = ch.simulate(m, torque=ramp, T=10.0, dt=1 / M)
        hs.append(r.t[1])
        errs.append(np.max(np.abs(r.y - ref.y[:: 8000 // M])))
    p = observed_order(hs, errs)
    print(f"\ncharacteristics self-convergence (open-loop case): errors {errs}, order {p:.2f}, "
          f"wall(20000 steps) = {r.params['wall_s']:.3f} s")
    assert r.sticking_intervals and r.sticking_intervals[0][0] == 0.0      # sticks at first
    assert p > 1.85
    assert errs[-1] < 2e-7          # 20 000 steps: measured 8.5e-8 (DESIGN: ~1e-5 for the peer)


def test_self_convergence_through_repeated_stick_slip():
    """Torque u = −0.3(1 + sin 2t): jumps at t = 0 (u(0) != Gτ0(0)), three sticking phases,
    reversals of the bit.  Event location + one-sided limits keep the order near 2."""
    m = string()
    tq = lambda t: -0.3 * (1 + math.sin(2 * t))
    ref = ch.simulate(m, torque=tq, T=10.0, dt=1 / 16000)
    assert len(ref.sticking_intervals) >= 3
    hs, errs = [], []
    for M in (250, 500, 1000, 2000, 4000):
        r = ch.simulate(m, torque=tq, T=10.0, dt=1 / M)
        hs.append(r.t[1])
        errs.append(np.max(np.abs(r.y - ref.y[:: 16000 // M])))
    p = observed_order(hs, errs)
    print(f"\nstick-slip self-convergence: errors {errs}, order {p:.2f}, events {r.params['located_events']}")
    assert p > 1.7                  # measured 2.1 (implicit Euler: 1.0)


def test_implicit_euler_variant_is_first_order():
    m = string()
    ref = ch.simulate(m, torque=ramp, T=10.0, dt=1 / 4000)
    hs, errs = [], []
    for M in (250, 500, 1000):
        r = ch.simulate(m, torque=ramp, T=10.0, dt=1 / M, scheme="euler")
        hs.append(r.t[1])
        errs.append(np.max(np.abs(r.y - ref.y[:: 4000 // M])))
    p = observed_order(hs, errs)
    assert 0.9 < p < 1.1


# ----------------------------------------------------------------------------------------------
# exact sticking
# ----------------------------------------------------------------------------------------------
@pytest.mark.parametrize("params", [dict(), dict(length=2.0, G=4.0, rho=1.0, J=0.5, Gamma=2.0)],
                        ids=["unit", "dimensional"])
def test_exact_sticking_below_breakaway_and_slip_above(params):
    """A stuck bit reflects the torque wave with doubling: the torque on the bit alternates
    between 0 and −2Γu, so a constant u sticks for ever iff 2Γ|u| <= level."""
    level = 0.5
    m = string(law=Coulomb(level=level, viscous=0.1), **params)
    thr = level / (2 * m.Gamma)
    below = ch.simulate(m, torque=-0.9 * thr, T=20.0, dt=m.delay / 400)
    assert np.max(np.abs(below.y)) <= 1e-12
    assert below.sticking_intervals == [(0.0, 20.0)]
    above = ch.simulate(m, torque=-1.05 * thr, T=20.0, dt=m.delay / 400)
    assert np.max(above.y) > 1e-3
    assert np.all(above.y >= -1e-12)                    # a negative torque spins the bit positively
    first = above.sticking_intervals[0]
    assert first[0] == 0.0 and abs(first[1] - m.delay) <= 1e-9  # breakaway when the wave arrives


coef = dict(G=st.floats(0.5, 5.0), rho=st.floats(0.5, 3.0), length=st.floats(0.5, 3.0), J=st.floats(0.2, 3.0),
            Gamma=st.floats(0.3, 3.0))


@settings(deadline=None, max_examples=25)
@given(**coef, level=st.floats(0.05, 1.0), factor=st.one_of(st.floats(0.05, 0.95), st.floats(1.05, 3.0)),
       sign=st.sampled_from([-1.0, 1.0]))
def test_breakaway_threshold_for_random_strings(G, rho, length, J, Gamma, level, factor, sign):
    m = string(length=length, rho=rho, G=G, J=J, Gamma=Gamma, law=Coulomb(level=level, viscous=0.2))
    u = sign * factor * level / (2 * Gamma)
    r = ch.simulate(m, torque=u, T=3 * m.delay, dt=m.delay / 100)
    if factor < 1:
        assert np.max(np.abs(r.y)) == 0.0
    else:
        late = r.t > m.delay * 1.001
        assert np.all(-sign * r.y[late] > 0)             # slides, against the sign of the torque


def leaving_invariants(L, D: int) -> tuple[np.ndarray, np.ndarray]:
    """(w⁻(0,s), w⁺(ℓ,s)) at s = −ω, −ω+h, ..., t_{k−1} (exact delay ω = D h), from public
    histories only: w⁻(0,t_k) = w⁺(0,t_k) − 2(c/G)u_k, w⁺(ℓ,t_k) = 2y_k − w_in(t_k), and for
    s = t_k − ω < 0 the data w⁻(0,s) = w_in(t_k), w⁺(ℓ,s) = w⁺(0,t_k) (k < D)."""
    return (np.concatenate([L.w_in[:D], L.w_top - 2 * (L.c / L.G) * L.u]),
            np.concatenate([L.w_top[:D], 2 * L.y - L.w_in]))


def midpoint_energy_of_difference(A, B, D: int) -> np.ndarray:
    """½‖x_A(t_k) − x_B(t_k)‖² in the discrete energy norm E^M: norm (3.3) written on the
    transported invariants, (ρc/4)∫_{t−ω}^{t}(δw⁻(0,s)² + δw⁺(ℓ,s)²) ds + J δy²/(2Γ), with the
    integral by the *midpoint* rule on the D = ω/h intervals of the window (each interval's value
    the mean of its two end samples)."""
    (wmA, wpA), (wmB, wpB) = leaving_invariants(A, D), leaving_invariants(B, D)
    dm, dp = wmA - wmB, wpA - wpB
    g = (0.5 * (dm[1:] + dm[:-1])) ** 2 + (0.5 * (dp[1:] + dp[:-1])) ** 2
    dy = A.y - B.y
    return A.rho * A.c / 4 * A.dt * window_sums(g, D) + A.J * dy * dy / (2 * A.Gamma)


def window_sums(g: np.ndarray, D: int) -> np.ndarray:
    """Σ_{j=k}^{k+D−1} g_j for every k, summed directly (nonnegative terms: relative rounding
    <= D·eps, no cancellation as in differences of a cumulative sum)."""
    return np.lib.stride_tricks.sliding_window_view(g, D).sum(axis=1)


def effective_friction(L) -> tuple[np.ndarray, np.ndarray]:
    """(m_k, f̂_k) of every step: the midpoint velocity m = (y_{k−1} + y_k)/2 and the friction the
    step applied in the midpoint sense, J(y_k − y_{k−1})/h = −a(m − w̄) − f̂ (a = ΓG/c, w̄ the mean
    of w_in).  A plain midpoint step has f̂ ∈ F_e(m) exactly (f̂ = (x_M − m)/λ of its resolvent)."""
    y, w, h = L.y, L.w_in, L.dt
    m = 0.5 * (y[1:] + y[:-1])
    return m, -L.J * np.diff(y) / h - L.a * (m - 0.5 * (w[1:] + w[:-1]))


@settings(deadline=None, max_examples=25)
@given(**coef, level=st.floats(0.0, 1.0), viscous=st.floats(0.0, 0.5), a1=st.floats(-0.5, 0.5),
       a2=st.floats(-0.5, 0.5), ua=st.floats(-1.0, 1.0), uw=st.floats(0.1, 3.0))
@example(G=1.0, rho=1.0, length=3.0, J=0.25, Gamma=2.0, level=1.0, viscous=0.0, a1=0.0, a2=0.125, ua=1.0, uw=1.0)
# found by random search, failing the former bounds on distance() (rise <= 1e-4·d0 per step,
# d[-1] <= d0(1+1e-12)): a rise of 5.5e-3·d0 in one step (B sticks by the implicit Euler
# fallback a fraction of a step before A reaches v = 0), 2.6e-4·d0 ...
@example(G=0.5, rho=1.6569628420762215, length=2.3754349084613198, J=1.5121705106067482,
         Gamma=1.7646020887707339, level=0.24326126567568523, viscous=0.3325506057136394,
         a1=0.002453179522429294, a2=-7.889408074489221e-213, ua=0.3200332085428601, uw=2.2598570069734705)
@example(G=0.5, rho=2.5485545352577406, length=1.5, J=0.2, Gamma=0.3, level=0.35354598786966746,
         viscous=1.931865696690073e-121, a1=-2.5744977533824956e-35, a2=0.01, ua=0.993417854576562,
         uw=1.6727621365067395)
# ... and ended 1.3e-7 above d0 (friction ~ 0: the exact distance is conserved, the trapezoidal
# one moves by O(h²)); with level = 0 E^M is conserved to rounding
@example(G=0.5338913155998423, rho=0.5, length=1.64828561497128, J=0.2, Gamma=2.183498712060823,
         level=3.458421785356827e-143, viscous=0.0, a1=0.4139625044851578, a2=0.025620795791144846,
         ua=-0.99999, uw=2.177875858479409)
# B's bit starts at y0 = −2.4e-205, touches v = 0 at τ ≈ 0 and leaves on the same side
@example(G=3.0, rho=2.3045822586581903, length=1.5, J=2.149936071497199, Gamma=2.5910799160444378,
         level=0.05032934718028993, viscous=0.25494679838473594, a1=0.41474185805584773,
         a2=2.4000981245580386e-205, ua=-0.6957667488451484, uw=2.448221421534158)
@example(G=0.5338913155998423, rho=0.5, length=1.64828561497128, J=0.2, Gamma=2.183498712060823,
         level=0.0, viscous=0.0, a1=0.4139625044851578, a2=0.025620795791144846, ua=-0.99999,
         uw=2.177875858479409)
def test_generalised_solutions_contract(G, rho, length, J, Gamma, level, viscous, a1, a2, ua, uw):
    """Two solutions with the same torque and different (compatible) initial data never move
    apart in the energy norm (3.3): monotone friction makes the evolution a contraction (with
    u = ua = 0 this is the energy dissipation of a single solution).

    Discrete statement, exact up to rounding.  With exact delays (h = ω/M) the transport gives,
    for the difference δ = A − B and the midpoint-rule energy E^M (:func:`midpoint_energy_of_difference`),
    the identity  E^M_k − E^M_{k−1} = −(h/Γ) δm_k δf̂_k  (:func:`effective_friction`).  Where both
    steps are on the graph (f̂ ∈ F_e(m): every plain midpoint step, and a bit stuck over the
    step) monotonicity gives E^M_k <= E^M_{k−1}.  A step that crosses, reaches or leaves the
    set-valued point v = 0 (event location, implicit Euler fallback) is off the graph by
    η = dist(f̂, F_e(m)) (up to ~level), and then, f̂ = F + η with F ∈ F_e(m),
    E^M_k − E^M_{k−1} <= (h/Γ)|δm_k|(η_A + η_B).  Such a step can increase the distance by its
    own local error (O(h²), of the size of the solutions, not of d0): no bound relative to d0
    holds there.  The module's :meth:`~CharacteristicsLoop.distance` is the trapezoidal rule,
    d²/2 = E^M + (ρc/16) h Σ_window (Δδw)², so it moves by (aΓ⁻¹h/4)Δδy(Δδy − Δδw) = O(h³) per
    step even where the scheme contracts exactly (and, with F_e ≈ 0, can end above d0)."""
    m = string(length=length, rho=rho, G=G, J=J, Gamma=Gamma, law=Coulomb(level=level, viscous=viscous))
    M = max(200, math.ceil(20 * m.delay * m.Gamma * G / (m.wave_speed * J)))
    h = m.delay / M
    A = ch.CharacteristicsLoop(m, h)
    B = ch.CharacteristicsLoop(m, h, initial={"strain": lambda x: a1 * np.sin(np.pi * x / length),
                                              "velocity": lambda x: a2 * np.cos(2 * x)})
    assert A.delay_exact
    for k in range(5 * M):
        u = ua * math.sin(uw * k * h)
        A.step(u)
        B.step(u)
    d = A.distance(B)
    if d[0] < 1e-3:
        return
    E = midpoint_energy_of_difference(A, B, M)
    # the module's trapezoidal distance is E^M plus the quadrature gap (ρc/16) h Σ (Δδw)²
    (wmA, wpA), (wmB, wpB) = leaving_invariants(A, M), leaving_invariants(B, M)
    gap = A.rho * A.c / 16 * h * window_sums(np.diff(wmA - wmB) ** 2 + np.diff(wpA - wpB) ** 2, M)
    # distance() sums by differences of a cumulative sum: rounding <= n·eps·(sum of all its terms)
    rounding = d.size * np.finfo(float).eps * (d.size / M + 1) * np.max(E + gap)
    assert np.allclose(d ** 2 / 2, E + gap, rtol=1e-12, atol=rounding)
    (mA, fA), (mB, fB) = effective_friction(A), effective_friction(B)

    def defect(mm, f):
        lo, hi = m.bit_friction.bounds(mm)
        eta = np.maximum(np.maximum(lo - f, f - hi), 0.0)
        return eta, eta > 1e-9 * (1.0 + np.abs(f))      # rounding of f̂: ~eps·J|y|/h < 1e-12
    (eA, offA), (eB, offB) = defect(mA, fA), defect(mB, fB)
    # off the graph only where that solution's velocity can reach v = 0 within the step: a sign
    # change, or an end within h·sup|y'| of 0 (an event at τ inside the step, e.g. touching 0
    # and leaving on the same side, has |y_{k−1}| <= τ (a(|y| + |w|) + level + viscous|y|)/J)
    for L, off in ((A, offA), (B, offB)):
        yy, ymax = L.y, np.max(np.abs(L.y))
        slope = (L.a * (ymax + np.max(np.abs(L.w_in))) + level + viscous * ymax) / J
        near = (np.minimum(yy[1:], yy[:-1]) <= 0.0) & (np.maximum(yy[1:], yy[:-1]) >= 0.0) | \
            (np.minimum(np.abs(yy[1:]), np.abs(yy[:-1])) <= h * slope)
        assert np.all(~off | near)
    tol = 1e-12 * E[0]
    assert np.all(np.diff(E) <= h / Gamma * np.abs(mA - mB) * (eA + eB) + tol)
    if not (np.any(offA) or np.any(offB)):
        assert E[-1] <= E[0] * (1 + 1e-12)


def test_regularised_law_creeps_where_coulomb_sticks():
    m_c = string(law=Coulomb(level=0.5))
    m_r = string(law=RegularisedCoulomb(level=0.5, eps=1e-3))
    rc = ch.simulate(m_c, torque=-0.2, T=20.0, dt=1e-3)
    rr = ch.simulate(m_r, torque=-0.2, T=20.0, dt=1e-3)
    creep = rr.y[rr.t > 2.0]
    print(f"\ncreep of the regularised law at u = -0.2: y in [{creep.min():.3e}, {creep.max():.3e}]; Coulomb: "
          f"max|y| = {np.max(np.abs(rc.y)):.1e}")
    assert np.max(np.abs(rc.y)) == 0.0
    assert creep.min() > 1e-6


def test_stribeck_law_sticks_exactly_and_step_condition_is_enforced():
    law = Stribeck(mu_s=0.6, mu_k=0.3, v_s=0.2, viscous=0.05)       # γ = 1.45 > ΓG/c = 1
    m = string(law=law)
    r = ch.simulate(m, torque=lambda t: -0.4 * min(t, 1.0), T=8.0, dt=1e-2)
    assert len(r.sticking_intervals) >= 2
    for a, b in r.sticking_intervals:    # exactly zero while stuck (the breakaway sample may be ~1e-15)
        sel = (r.t >= a) & (r.t < b)
        assert np.all(r.y[sel] == 0.0)
    steep = string(law=Stribeck(mu_s=1.0, mu_k=0.2, v_s=0.01))      # γ = 80
    with pytest.raises(ValueError, match=r"dt.*γ"):
        ch.simulate(steep, torque=-0.5, T=1.0, dt=0.05)
    ch.simulate(steep, torque=-0.5, T=0.1, dt=0.01)                  # J/dt + 1 = 101 > 80: runs


# ----------------------------------------------------------------------------------------------
# energy
# ----------------------------------------------------------------------------------------------
def test_energy_identity_second_order():
    """stored(t) from the transported invariants (3.3) against −∫uz − Γ⁻¹∫y f: the remainder is
    a discretisation error of order 2 (it would be O(1) for a wrong sign or factor)."""
    m = string(length=2.0, G=4.0, rho=1.0, J=0.5, Gamma=2.0,
               initial_strain=lambda x: 0.1 * np.sin(np.pi * x / 2.0),
               initial_velocity=lambda x: 0.2 * np.cos(np.pi * x / 4.0))
    tq = lambda t: -0.6 * math.sin(1.1 * t)
    worst = []
    for M in (200, 400, 800):
        r = ch.simulate(m, torque=tq, T=8.0, dt=m.delay / M)
        e = r.energy
        assert abs(e.stored[0] - 0.5 * m.energy_norm(m.initial_strain, lambda x: m.initial_velocity(x),
                                                     m.bit_inertia * m.initial_bit_velocity,
                                                     np.linspace(0, 2, 4001)) ** 2) < 1e-6
        assert np.all(np.diff(e.dissipated_friction) >= -1e-15)
        worst.append(np.max(np.abs(e.numerical_dissipation)))
    p = math.log2(worst[0] / worst[1]), math.log2(worst[1] / worst[2])
    print(f"\nenergy remainder {worst}, orders {p}")
    assert min(p) > 1.8
    assert worst[-1] < 1e-5 * max(1.0, np.max(r.energy.stored))


# ----------------------------------------------------------------------------------------------
# the delay form (3.12)
# ----------------------------------------------------------------------------------------------
def test_delay_form_holds_and_detects_wrong_conventions():
    """On the characteristics solution y, z, u satisfy (3.12') (convention of (1.1), factor c/G).
    The per-step residual uses the same trapezoidal mean as the midpoint scheme, so for this
    solver it checks the top/bit bookkeeping (z, u against the invariant the bit received),
    not the time integration (that is test_linear_case_...); the paper's G = 1 form of the
    u-term (c u instead of (c/G) u), a flipped torque sign or a shifted y violate it."""
    m = string(length=2.0, G=4.0, rho=1.0, J=0.5, Gamma=2.0,
               initial_strain=lambda x: 0.1 * np.sin(np.pi * x / 2.0))     # τ0(0) = 0 = u(0)/G
    tq = lambda t: -0.8 * math.sin(t) ** 2
    r = ch.simulate(m, torque=tq, T=8.0, dt=m.delay / 500)
    d = ch.delay_residual(r, m)
    assert d.t.size == r.t.size - 1
    assert d.max < 1e-10
    wrong = drill.SimulationResult(t=r.t, y=r.y, z=r.z, u=-r.u)
    assert ch.delay_residual(wrong, m).max > 0.1
    G, c = 4.0, m.wave_speed
    paper_form = drill.SimulationResult(t=r.t, y=r.y, z=r.z, u=r.u * G)    # "c u" instead of "(c/G) u"
    assert ch.delay_residual(paper_form, m).max > 0.1
    late = drill.SimulationResult(t=r.t, y=np.roll(r.y, 3), z=r.z, u=r.u)
    assert ch.delay_residual(late, m).max > 1e-3


# ----------------------------------------------------------------------------------------------
# d'Alembert (3.6)
# ----------------------------------------------------------------------------------------------
def test_dalembert_reproduces_a_manufactured_solution_with_source():
    """φ = cos 2ξ cos 2ct + ξ t + t² sin(ξ + 0.3) solves φ_tt − c²φ_ξξ = (2 + c²t²) sin(ξ + 0.3)."""
    c = 1.7
    phi = lambda x, t: np.cos(2 * x) * np.cos(2 * c * t) + x * t + t * t * np.sin(x + 0.3)
    h = lambda s, tau: (2 + c * c * tau * tau) * math.sin(s + 0.3)
    xi = np.array([0.1, 0.5, 0.9, 1.3])
    t = np.array([0.0, 0.2, 0.45, 0.8])
    got = ch.dalembert(lambda x: math.cos(2 * x), lambda x: x, h, c, xi, t)
    np.testing.assert_allclose(got, phi(xi, t), atol=1e-9)
    with pytest.raises(ValueError, match="c must"):
        ch.dalembert(math.cos, math.sin, None, -1.0, 0.0, 0.0)


def test_dalembert_agrees_with_invariant_transport_and_the_solver():
    """Free waves: v = φ_t from d'Alembert (by differencing) equals the transported invariants
    ½(w⁺0(ξ+ct) + w⁻0(ξ−ct)); and at the top with u = 0 (free end, even extension of the data)
    it equals the solver's z(t) for t < ω (before the bit's reflection arrives)."""
    c = 2.0
    phi0 = lambda x: 0.3 * math.cos(math.pi * x) + 0.1 * math.cos(2 * math.pi * x)      # even
    dphi0 = lambda x: -0.3 * math.pi * np.sin(np.pi * x) - 0.2 * math.pi * np.sin(2 * np.pi * x)
    v0 = lambda x: 0.2 * math.exp(-4 * x * x)                                            # even
    v0v = lambda x: 0.2 * np.exp(-4 * np.asarray(x) ** 2)
    d = 1e-3

    def v_dalembert(x, t):          # φ_t by a fourth-order central difference of the quadrature
        f = [ch.dalembert(phi0, v0, None, c, x, t + j * d, tol=1e-13) for j in (-2, -1, 1, 2)]
        return (f[0] - 8 * f[1] + 8 * f[2] - f[3]) / (12 * d)

    for x, t in [(0.3, 0.1), (0.7, 0.25), (0.2, 0.05)]:
        transport = 0.5 * ((v0v(x + c * t) + c * dphi0(x + c * t)) + (v0v(x - c * t) - c * dphi0(x - c * t)))
        assert abs(v_dalembert(x, t) - transport) < 1e-7
    m = string(length=2.0, G=4.0, rho=1.0, initial_strain=dphi0, initial_velocity=v0v,
               initial_bit_velocity=float(v0v(2.0)))
    r = ch.simulate(m, torque=0.0, T=0.99, dt=m.delay / 100)     # ω = 1
    assert abs(r.z[0] - v0v(0.0)) < 1e-15
    for k in (10, 37, 80, 99):
        assert abs(r.z[k] - v_dalembert(0.0, r.t[k])) < 1e-7


# ----------------------------------------------------------------------------------------------
# the step interface (closed loops)
# ----------------------------------------------------------------------------------------------
def test_loop_interface_reproduces_simulate_and_solves_the_algebraic_loop():
    m = string(length=2.0, G=4.0, rho=1.0, J=0.5, Gamma=2.0)
    r = ch.simulate(m, torque=ramp, T=4.0, dt=0.01)
    loop = ch.CharacteristicsLoop(m, r.t[1])
    for tk in r.t:
        loop.step(ramp(tk))
    np.testing.assert_array_equal(loop.y, r.y)
    np.testing.assert_array_equal(loop.z, r.z)

    # top feedback u = κ z + v with z = w⁺(0,t) − (c/G)u: solved exactly through arriving_at_top
    kappa, cG = m.impedance, m.wave_speed / 4.0
    v = lambda t: -1.5 * min(t, 1.0)
    loop = ch.CharacteristicsLoop(m, 0.01)
    us = []
    for k in range(400):
        tk = loop.next_time
        u = (kappa * loop.arriving_at_top() + v(tk)) / (1 + kappa * cG)
        _, z = loop.step(u)
        assert abs(u - (kappa * z + v(tk))) < 1e-12
        us.append(u)
    # κ = G/c makes the top non-reflecting: the bit sees w_in(t) = −(c/G) v(t − ω), t >= ω
    t = loop.t
    late = t >= m.delay
    expect = np.array([-cG * v(s - m.delay) for s in t[late]])
    np.testing.assert_allclose(loop.w_in[late], expect, atol=1e-12)
    assert np.max(loop.y) > 0.1


def test_non_dividing_step_interpolates_and_still_converges():
    """ω/dt not an integer: linear interpolation of the history.  The error constant depends on
    the fractional part of ω/dt, so compare steps with the same fractional part 1/3
    (ω/h = 300⅓ and 1201⅓, h ratio 4)."""
    m = string()
    ref = ch.simulate(m, torque=ramp, T=9.0, dt=1 / 16000)
    errs = []
    for n in (2703, 10812):
        r = ch.simulate(m, torque=ramp, T=9.0, dt=9.0 / n)
        assert not r.params["delay_exact"]
        errs.append(np.max(np.abs(r.y - np.interp(r.t, ref.t, ref.y))))
    p = math.log(errs[0] / errs[1]) / math.log(4.0)
    print(f"\nnon-dividing steps: errors {errs}, order {p:.2f}")
    assert p > 1.8


# ----------------------------------------------------------------------------------------------
# bad input
# ----------------------------------------------------------------------------------------------
def test_bad_input_raises_clear_errors():
    m = string()
    with pytest.raises(ValueError, match="dt must be <= ω"):
        ch.simulate(m, torque=ramp, T=10.0, dt=1.5)
    with pytest.raises(ValueError, match="dt must be finite and > 0"):
        ch.simulate(m, torque=ramp, T=1.0, dt=-1e-3)
    with pytest.raises(ValueError, match="T must be"):
        ch.simulate(m, torque=ramp, T=float("nan"), dt=1e-3)
    with pytest.raises(ValueError, match="torque\\(0\\.51\\) must be finite"):
        ch.simulate(m, torque=lambda t: float("nan") if t > 0.5 else 0.0, T=1.0, dt=1e-2)
    with pytest.raises(ValueError, match="one sample per time step"):
        ch.simulate(m, torque=np.zeros(7), T=1.0, dt=1e-2)
    with pytest.raises(ValueError, match="scheme must be one of"):
        ch.simulate(m, torque=ramp, T=1.0, dt=1e-2, scheme="rk4")
    with pytest.raises(ValueError, match="initial has unknown keys"):
        ch.simulate(m, torque=ramp, T=1.0, dt=1e-2, initial={"strian": 0.0})
    variable = drill.DrillString(length=1.0, density=lambda x: 1 + x, shear_modulus=1.0, bit_inertia=1.0,
                                 Gamma=1.0, bit_friction=Coulomb(0.5))
    with pytest.raises(ValueError, match="constant density and shear_modulus"):
        ch.simulate(variable, torque=ramp, T=1.0, dt=1e-2)
    damped = string(distributed_friction=Coulomb(0.0, 0.3))
    with pytest.raises(ValueError, match="distributed_friction must be None"):
        ch.CharacteristicsLoop(damped, 1e-2)
    loop = ch.CharacteristicsLoop(m, 1e-2)
    with pytest.raises(ValueError, match="torque u\\(t\\) must be finite"):
        loop.step(float("inf"))
