"""The explicit peer of the field benchmarks: first-order upwind on the Riemann invariants with
Karnopp clipping for the stick, the method of the published field models (Aarsnes & Shor 2018,
"Torsional vibrations with bit off bottom", J. Petroleum Sci. Eng. 163, 712–721; DESIGN.md,
"Field cases"), written here in plain vectorised numpy as a competent user would write it.

Model: the drill string (1.1) of :class:`drill.DrillString` in its first-order form, with the
angular velocity ω = φ_t and the torque τ = G φ_ξ per cell (G = the model's ``shear_modulus``,
GJ_p in physical units; ρ = ``density``, ρJ_p),

    ρ ω_t = τ_ξ − F_d(ξ, ω),   τ_t = G ω_ξ,
    J_t z' = τ(0) + M,   M = kp (r − z) + ki ∫(r − z) ds   (top drive: rotor + PI, M = −u),
    J y' = −Γ τ(ℓ) − F_e(y)                                  (bit; F_e = 0 off bottom),

and the set-point r of the speed loop filtered by T_f r' = r_sp − r, r(0) = 0.  The Riemann
invariants α = τ + Zω (travelling up, α_t − c α_ξ = −cF_d) and β = τ − Zω (down), Z = √(Gρ),
c = √(G/ρ), are upwinded exactly as Godunov's method does for the linear acoustics system with
piecewise-constant impedance (LeVeque, *Finite Volume Methods for Hyperbolic Problems*, §9.9):
at a face between cells L (above) and R (below) the face state takes β from L and α from R,

    ω* = (τ_R − τ_L + Z_R ω_R + Z_L ω_L)/(Z_L + Z_R),   τ* = τ_L + Z_L (ω* − ω_L),

and the cells are updated by the face differences, ω̃_i = ω_i + Δt/(ρ_i Δξ)(τ*_{i+1} − τ*_i),
τ_i⁺ = τ_i + Δt G_i/Δξ (ω*_{i+1} − ω*_i), on a uniform grid of ``cells`` cells with
Δt = CFL·Δξ/max c (CFL 0.99 by default; in a uniform section this *is* the first-order upwind
scheme on α and β).  The faces at the top drive and at the bit take the boundary's velocity
z⁺, y⁺ and the arriving invariant (α_0 at the top, β_{N−1} at the bit); the rotor and bit
equations are solved implicitly in their own velocity (a scalar linear equation, with the bit's
friction clipped like a node's), so both sides of a boundary face see the same torque.

Friction (Karnopp, as in the published model): after the transport, each cell's friction torque
per metre is the torque *required* to stop it, ρ ω̃/Δt, clipped to ± the static level F_s(ξ)
while |ω| is below the velocity threshold ``band``, and to ± the kinetic level k(|ω|) above it,
k = f_rat·F_s (or the exponential Stribeck drop F_s(f_rat + (1 − f_rat) e^{−|ω|/v_s}) when
``v_s`` is given); a physical viscous term c_v ω is taken implicitly:
ω⁺ = soft(ω̃, Δt·level/ρ)/(1 + Δt c_v/ρ).  With f_rat = 1 this is the exact resolvent of
Coulomb + viscous friction (the law :class:`monotone.Coulomb` of the toolkit) and the scheme
converges at first order to the toolkit's plants (tests/drill/test_explicit_peer.py).  Unlike
the published code the viscous coefficient is used once (its damping does not shrink with the
grid).

Energy: ``result.energy`` is the discrete balance of
E = Σ Δξ(½ρω² + ½τ²/G) + ½J_t z² + ½(J/Γ) y²: supplied Σ Δt M⁺ z⁺, friction Σ Δt(Σ Δξ F ω⁺ +
F_e y⁺/Γ), and the scheme's numerical dissipation (the remainder, ≥ 0 at every step under the
CFL condition; first order in Δξ).
"""
from __future__ import annotations

import math
import time
from dataclasses import dataclass
from typing import Callable, Optional, Union

import numpy as np

from drill.errors import NonFiniteError
from drill.model.drill_string import DrillString
from drill.result import EnergyBalance, SimulationResult, sticking_intervals

__all__ = ["Karnopp", "TopDrive", "karnopp_from_law", "explicit_peer"]

Profile = Union[float, Callable[[np.ndarray], np.ndarray]]


def _positive(name: str, value, allow_zero: bool = False) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float, np.integer, np.floating)):
        raise ValueError(f"{name} must be a real number, got {type(value).__name__}")
    v = float(value)
    if not math.isfinite(v) or v < 0 or (v == 0 and not allow_zero):
        raise ValueError(f"{name} must be a finite number {'>= 0' if allow_zero else '> 0'}, got {value!r}")
    return v


@dataclass(frozen=True)
class Karnopp:
    """Karnopp friction with a velocity threshold (Aarsnes & Shor 2018): static level ``static``
    [torque per metre; a float or a vectorised callable of ξ], kinetic/static ratio ``f_rat`` in
    (0, 1], threshold ``band`` > 0 [rad/s], optional Stribeck velocity ``v_s`` (a drop from static
    to f_rat·static instead of a step at the threshold: ``drop`` "exponential", F_s(f_rat + (1 −
    f_rat) e^{−|ω|/v_s}) as :class:`drill.model.friction.Stribeck`, or "linear", F_s(1 − (1 −
    f_rat) min(|ω|, v_s)/v_s) as :class:`drill.model.friction.LinearDrop`) and viscous
    coefficient ``viscous`` >= 0 [torque per metre per rad/s]."""

    static: Profile
    f_rat: float = 1.0
    band: float = 1e-3
    v_s: Optional[float] = None
    viscous: Profile = 0.0
    drop: str = "exponential"

    def __post_init__(self):
        f = _positive("f_rat", self.f_rat)
        if f > 1.0:
            raise ValueError(f"f_rat must be in (0, 1] (kinetic <= static), got {self.f_rat}")
        _positive("band", self.band)
        if self.v_s is not None:
            _positive("v_s", self.v_s)
        if self.drop not in ("exponential", "linear"):
            raise ValueError(f"drop must be 'exponential' or 'linear', got {self.drop!r}")

    def levels(self, xi: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(static level, viscous coefficient) at the positions ``xi``, checked finite and >= 0."""
        out = []
        for name, p in (("static", self.static), ("viscous", self.viscous)):
            v = np.broadcast_to(np.asarray(p(xi) if callable(p) else p, float), xi.shape).astype(float)
            if not np.all(np.isfinite(v)) or np.any(v < 0):
                raise ValueError(f"Karnopp.{name} must be finite and >= 0 at every cell centre")
            out.append(v)
        return out[0], out[1]

    def kinetic(self, static: np.ndarray, speed: np.ndarray) -> np.ndarray:
        """The clip level at |ω| = ``speed``: static below ``band``, the kinetic level above."""
        if self.f_rat == 1.0:
            return static
        if self.v_s is None:
            kin = self.f_rat * static
        elif self.drop == "linear":
            kin = static * (1.0 - (1.0 - self.f_rat) * (np.minimum(speed, self.v_s) / self.v_s))
        else:
            kin = static * (self.f_rat + (1.0 - self.f_rat) * np.exp(-speed / self.v_s))
        return np.where(speed < self.band, static, kin)


def karnopp_from_law(law, band: float = 1e-3) -> Optional[Karnopp]:
    """The peer's :class:`Karnopp` for a toolkit law: :class:`monotone.Coulomb` (f_rat = 1),
    :class:`drill.model.friction.Stribeck` (f_rat = μ_k/μ_s, the drop velocity v_s),
    :class:`drill.model.friction.LinearDrop` (the same with the linear drop) or
    :class:`monotone.Zero` (no friction: a bit off bottom); None for None.  Other laws raise ValueError (the peer implements the published Karnopp model only)."""
    from monotone import Coulomb, Zero
    from drill.model.friction import LinearDrop, Stribeck

    if law is None:
        return None
    if isinstance(law, Zero):
        return Karnopp(static=0.0, band=band)
    if isinstance(law, Coulomb):
        return Karnopp(static=float(law.level), f_rat=1.0, band=band, viscous=float(law.viscous))
    if isinstance(law, (Stribeck, LinearDrop)):
        if law.mu_s == 0.0 and law.mu_k == 0.0:        # no side force: viscous only
            return Karnopp(static=0.0, band=band, viscous=float(law.viscous))
        if law.mu_s <= 0 or law.mu_k > law.mu_s:
            raise ValueError(f"{type(law).__name__} law for the peer needs 0 < mu_k <= mu_s, got mu_s={law.mu_s}, mu_k={law.mu_k}")
        return Karnopp(static=float(law.mu_s), f_rat=float(law.mu_k / law.mu_s), band=band, v_s=float(law.v_s),
                       drop="linear" if isinstance(law, LinearDrop) else "exponential",
                       viscous=float(law.viscous))
    raise ValueError(f"the explicit peer takes Coulomb, Stribeck or LinearDrop laws (Karnopp friction), got {type(law).__name__}")


def _model_friction(model: DrillString, xi: np.ndarray, band: float) -> tuple[Optional[Karnopp], np.ndarray, np.ndarray]:
    """(a Karnopp law for the clip shape, static levels, viscous coefficients) at the cell
    centres ``xi`` from ``model.distributed_friction`` (a law or a callable ξ ↦ law)."""
    fd = model.distributed_friction
    if fd is None:
        return None, np.zeros_like(xi), np.zeros_like(xi)
    laws = model.distributed_friction_laws(xi)      # the wellbore's profile evaluated once, vectorised
    ks = [karnopp_from_law(law, band) for law in laws]
    ref = next((k for k in ks if k is not None and k.static > 0), None) or next((k for k in ks if k is not None), None)
    if ref is None:
        return None, np.zeros_like(xi), np.zeros_like(xi)
    stat = np.array([0.0 if k is None else k.static for k in ks])
    visc = np.array([0.0 if k is None else k.viscous for k in ks])
    for k in ks:   # the clip's shape where the static level is not 0 must be one (μ_k/μ_s to rounding)
        if k is not None and k.static > 0 and (abs(k.f_rat - ref.f_rat) > 1e-12 or k.v_s != ref.v_s
                                               or k.drop != ref.drop):
            raise ValueError("the explicit peer needs one kinetic/static ratio (and drop velocity) along the string")
    return ref, stat, visc


@dataclass(frozen=True)
class TopDrive:
    """The top drive's speed loop: PI gains ``kp`` [torque per rad/s], ``ki`` [torque per rad],
    the set-point ``setpoint`` [rad/s] through a first-order filter of time constant
    ``filter_time`` [s] (0: a step).  The rotor inertia is the model's ``top_inertia``."""

    kp: float
    ki: float
    setpoint: float
    filter_time: float = 0.0

    def __post_init__(self):
        _positive("kp", self.kp, allow_zero=True)
        _positive("ki", self.ki, allow_zero=True)
        _positive("filter_time", self.filter_time, allow_zero=True)
        if isinstance(self.setpoint, bool) or not math.isfinite(float(self.setpoint)):
            raise ValueError(f"setpoint must be a finite number, got {self.setpoint!r}")

    def target(self, t):
        """The filtered set-point r(t) = r_sp (1 − e^{−t/T_f}), vectorised (what the toolkit's
        :class:`drill.controllers.PI` gets as its ``target`` to run the same loop)."""
        t = np.asarray(t, float)
        if self.filter_time == 0.0:
            return np.full_like(t, float(self.setpoint))
        return float(self.setpoint) * -np.expm1(-t / self.filter_time)

    def controller(self):
        """The same speed loop as a toolkit controller: ``PI(target=self.target, kp, ki)``."""
        from drill.controllers import PI

        return PI(target=self.target, kp=float(self.kp), ki=float(self.ki))


def explicit_peer(model: DrillString, drive: TopDrive, *, T: float, cells: int, cfl: float = 0.99,
                  friction: Optional[Karnopp] = None, band: float = 1e-3, stride: int = 1,
                  stick_tol: float = 1e-12) -> SimulationResult:
    """Simulate ``model`` under the top drive ``drive`` with the explicit upwind scheme of the module
    docstring on ``cells`` uniform cells at Courant number ``cfl`` (Δt = cfl·Δξ/max c, shortened so
    that it divides T).

    Friction along the string: ``friction`` (a :class:`Karnopp` law) or, when None, the model's
    ``distributed_friction`` read at the cell centres (:func:`karnopp_from_law`, with the threshold
    ``band``).  The bit law is the model's ``bit_friction`` (Coulomb or Stribeck, the same clipping;
    ``Coulomb(0.0)`` is a bit off bottom).  Series are kept every ``stride`` steps.

    Returns a :class:`drill.result.SimulationResult` (t, y, z, u = −M, the energy balance;
    ``params["loop_cpu_s"]`` the CPU time of the time loop).  A non-finite state at a kept sample
    raises :class:`drill.errors.NonFiniteError`.
    """
    if not isinstance(model, DrillString):
        raise ValueError(f"model must be a DrillString, got {type(model).__name__}")
    if not isinstance(drive, TopDrive):
        raise ValueError(f"drive must be a TopDrive, got {type(drive).__name__}")
    T = _positive("T", T)
    if isinstance(cells, bool) or not isinstance(cells, (int, np.integer)) or cells < 2:
        raise ValueError(f"cells must be an integer >= 2, got {cells!r}")
    cfl = _positive("cfl", cfl)
    if cfl > 1.0:
        raise ValueError(f"cfl must be in (0, 1] (the upwind scheme's stability limit), got {cfl}")
    if isinstance(stride, bool) or not isinstance(stride, (int, np.integer)) or stride < 1:
        raise ValueError(f"stride must be an integer >= 1, got {stride!r}")
    c0, w0 = time.process_time(), time.perf_counter()

    N = int(cells)
    L = model.length
    dx = L / N
    xi = (np.arange(N) + 0.5) * dx
    rho = np.asarray(model.density(xi), float)
    G = np.asarray(model.shear_modulus(xi), float)
    Z = np.sqrt(G * rho)
    c_max = float(np.max(np.sqrt(G / rho)))
    steps = int(math.ceil(T / (cfl * dx / c_max) - 1e-9))
    dt = T / steps

    if friction is None:
        law, Fs, cv = _model_friction(model, xi, band)
    else:
        law = friction
        Fs, cv = friction.levels(xi)
    bit = karnopp_from_law(model.bit_friction, band)
    bit_static, bit_visc = float(bit.static), float(bit.viscous)  # type: ignore[union-attr]

    Jt, J, Gam = float(model.top_inertia), float(model.bit_inertia), float(model.Gamma)
    kp, ki = float(drive.kp), float(drive.ki)
    r_sp = float(drive.setpoint)
    decay = math.exp(-dt / drive.filter_time) if drive.filter_time > 0 else 0.0
    if Jt == 0.0 and kp == 0.0 and ki == 0.0:
        raise ValueError("the top needs a rotor (model.top_inertia > 0) or a speed loop (kp or ki > 0)")

    # initial state: the model's initial strain and velocity at the cell centres
    omega = np.asarray(model.initial_velocity(xi), float).copy()
    tau = G * np.asarray(model.initial_strain(xi), float)
    z = float(model.initial_velocity(np.array([0.0]))[0])
    y = float(model.initial_bit_velocity)
    r = 0.0 if drive.filter_time > 0 else r_sp
    integ = 0.0

    # constant coefficients
    a_w = dt / (rho * dx)            # ω̃ = ω + a_w (τ*_{i+1} − τ*_i)
    a_t = dt * G / dx                # τ⁺ = τ + a_t (ω*_{i+1} − ω*_i)
    inv_zs = 1.0 / (Z[:-1] + Z[1:])
    ZL = Z[:-1]
    h_rho = dt / rho                 # Δt/ρ: the clip's scale
    damp = 1.0 / (1.0 + h_rho * cv)  # the implicit viscous part
    rho_dt = rho / dt                # F = ρ (ω̃ − ω⁺)/Δt, the friction torque per metre
    has_fd = law is not None and bool(np.any(Fs > 0) or np.any(cv > 0))
    clip_const = has_fd and law.f_rat == 1.0
    s_clip = h_rho * Fs
    half_rho, half_invG = 0.5 * dx * rho, 0.5 * dx / G
    Z0, ZN = float(Z[0]), float(Z[-1])
    top_den = Jt + dt * (Z0 + kp + dt * ki)
    m_bit = J + dt * Gam * ZN
    # work vectors: face states (N + 1), the invariants, the transported velocity
    tstar, wstar = np.empty(N + 1), np.empty(N + 1)
    al, be, wt, tmp = np.empty(N), np.empty(N), np.empty(N), np.empty(N)

    n_out = steps // stride + 1
    ts = np.empty(n_out)
    ys, zs, us = np.empty(n_out), np.empty(n_out), np.empty(n_out)
    stored, supplied, fric = np.empty(n_out), np.zeros(n_out), np.zeros(n_out)
    # the torque a PI loop applies at t = 0 (integral 0)
    M = kp * (r - z)

    def energy() -> float:
        return float(np.dot(half_rho * omega, omega) + np.dot(half_invG * tau, tau)
                     + 0.5 * Jt * z * z + 0.5 * (J / Gam) * y * y)

    ts[0], ys[0], zs[0], us[0], stored[0] = 0.0, y, z, -M, energy()
    sup_acc = fric_acc = 0.0
    c1 = time.process_time()
    k_out = 1
    for n in range(1, steps + 1):
        # set-point filter (exact for the first-order filter), then the rotor and PI, implicit in z
        r = r_sp + (r - r_sp) * decay
        alpha0 = tau[0] + Z0 * omega[0]
        z = (Jt * z + dt * (alpha0 + kp * r + ki * (integ + dt * r))) / top_den
        integ += dt * (r - z)
        M = kp * (r - z) + ki * integ
        # the bit: implicit in y with the arriving β and the clipped bit law
        yhat = (J * y - dt * Gam * (tau[-1] - ZN * omega[-1])) / m_bit
        if bit_static > 0.0 or bit_visc > 0.0:
            lvl = bit_static if bit.f_rat == 1.0 else float(bit.kinetic(np.array(bit_static), np.array(abs(y))))
            s = dt * lvl / m_bit
            y_new = (yhat - min(max(yhat, -s), s)) / (1.0 + dt * bit_visc / m_bit)
            fe = (m_bit * (yhat - y_new)) / dt         # the bit's friction torque
        else:
            y_new, fe = yhat, 0.0
        y = y_new
        # face states (Godunov, piecewise-constant impedance): β = τ − Zω from above, α = τ + Zω from below
        np.multiply(Z, omega, out=tmp)
        np.add(tau, tmp, out=al)
        np.subtract(tau, tmp, out=be)
        w_in, t_in = wstar[1:N], tstar[1:N]
        np.subtract(al[1:], be[:-1], out=w_in)
        w_in *= inv_zs
        np.multiply(ZL, w_in, out=t_in)
        t_in += be[:-1]
        wstar[0], tstar[0] = z, alpha0 - Z0 * z
        wstar[N], tstar[N] = y, tau[-1] + ZN * (y - omega[-1])
        # transport
        np.subtract(tstar[1:], tstar[:-1], out=wt)
        wt *= a_w
        wt += omega
        np.subtract(wstar[1:], wstar[:-1], out=tmp)
        tmp *= a_t
        tau += tmp
        # Karnopp clipping (implicit viscous part): ω⁺ = (ω̃ − clip(ω̃, ±Δt·level/ρ))/(1 + Δt c_v/ρ)
        if has_fd:
            sc = s_clip if clip_const else h_rho * law.kinetic(Fs, np.abs(omega))
            np.minimum(wt, sc, out=tmp)
            np.maximum(tmp, -sc, out=tmp)
            np.subtract(wt, tmp, out=omega)
            omega *= damp
            np.subtract(wt, omega, out=tmp)
            tmp *= rho_dt
            fric_acc += dt * dx * float(np.dot(tmp, omega))
        else:
            omega[:] = wt
        sup_acc += dt * M * z
        fric_acc += dt * fe * y / Gam
        if n % stride == 0:
            ts[k_out], ys[k_out], zs[k_out], us[k_out] = n * dt, y, z, -M
            e_n = energy()
            stored[k_out], supplied[k_out], fric[k_out] = e_n, sup_acc, fric_acc
            if not math.isfinite(e_n + M + y):
                raise NonFiniteError(f"explicit peer: non-finite state at t = {n * dt:.6g} (step {n})", t=n * dt,
                                     component="energy", index=None)
            k_out += 1
    c2, w2 = time.process_time(), time.perf_counter()
    ts, ys, zs, us = ts[:k_out], ys[:k_out], zs[:k_out], us[:k_out]
    stored, supplied, fric = stored[:k_out], supplied[:k_out], fric[:k_out]
    numd = supplied - fric - (stored - stored[0])
    eb = EnergyBalance(stored=stored, supplied=supplied, dissipated_friction=fric, numerical_dissipation=numd)
    params = {"solver": "explicit_peer", "scheme": "first-order upwind (Godunov) on the Riemann invariants, "
              "Karnopp clipping", "cells": N, "dx": dx, "dt": dt, "courant": c_max * dt / dx,
              "steps": steps, "T": T, "stride": stride, "band": band,
              "f_rat": None if law is None else law.f_rat,
              "setup_cpu_s": c1 - c0, "loop_cpu_s": c2 - c1, "wall_s": w2 - w0}
    return SimulationResult(t=ts, y=ys, z=zs, u=us, energy=eb,
                            sticking_intervals=sticking_intervals(ts, ys, stick_tol), stick_tol=stick_tol,
                            params=params)
