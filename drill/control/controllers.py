"""Stick-slip mitigation controllers of the top drive, as implementations of the controller protocol
(:mod:`drill.control.protocol`), side by side with the funnel controller (FC, :class:`FunnelController`).

Sign convention (paper (1.1)): the top traction is u = G φ_ξ(0, t) [torque per unit polar moment in
the paper's normalisation, N m per m⁴ = Pa]; the motor torque that spins the string positively is
−u (the power supplied is −u z).  ``target`` is a positive rotary speed r [rad/s] that the top
speed z follows: a speed error e = r − z > 0 makes the motor torque −u larger.

The speed controllers here are all PI laws on the top speed (they measure the top only):

    −u(t) = kp e(t) + ki I(t),      e = r − z,      I(t) = ∫₀ᵗ e ds,

discretised implicitly: I_k = I_{k−1} + h e_k (I_{−1} = 0), u_k = −kp e_k − ki I_k.  Because u_k is
affine in z_k, u_k = κ z_k + v_k with

    κ = kp + h ki,      v_k = −κ r_k − ki I_{k−1},

and the plant applies it implicitly (the plant contract's top impedance κ, :mod:`drill.numerics.plant`):
the step stays the resolvent of a maximal monotone operator (κ >= 0: a dissipative top) for every h.

Reflection coefficient at the top.  With the Riemann invariants w± = v ± c φ_ξ (w+ travels up, w−
down) and the string's characteristic impedance Z = G/c = √(Gρ) [per unit polar moment], the top
condition gives z = w+ − u/Z; a feedback u = K z + v sends back w− = r w+ − 2v/(Z + K) with

    r = (Z − K)/(Z + K):

K = Z absorbs every arriving wave (r = 0), K → ∞ is a velocity source (r = −1, the stiff speed
loop that closes the string into a resonator), K = 0 a torque source (r = +1).  For the PI law,
K(s) = kp + ki/s is frequency dependent, r(iω) = (Z − kp − ki/(iω))/(Z + kp + ki/(iω)), and the
reflected invariant of an incoming w+ is, with a = ki/(Z + kp) (:func:`reflected_wave`),

    w−(t) = r∞ w+(t) − (2 Z ki/(Z + kp)²) ∫₀ᵗ e^{−a(t−s)} w+(s) ds,    r∞ = (Z − kp)/(Z + kp).

The lowest torsional mode (:func:`lowest_mode`): the stiff speed loop clamps the top (z = 0); the
bit end carries the bit inertia J with the string torque Γ G φ_ξ(ℓ) (paper (1.1)), so the modes
φ = sin(ωξ/c) solve x tan x = μ, x = ωℓ/c, μ = Γρℓ/J; the fundamental period is 2πℓ/(c x₁),
4ℓ/c for a light bit (μ → ∞).  A non-uniform string is replaced by the uniform one with its travel
time ∫dξ/c and its inertia ∫ρ dξ (an approximation, stated in the summary).
"""
from __future__ import annotations

import math
from typing import Callable, Optional, Union

import numpy as np

from monotone.numbers import real_number
from monotone.roots import scalar_root

from drill.control.funnel import Funnel, FunnelController, ModelConstants
from drill.control.protocol import Controller, ControlLaw
from drill.numerics.timegrid import TimeGrid
from drill.result import SimulationResult

__all__ = ["Controller", "ControlLaw", "PI", "SoftTorque", "ZTorque", "FunnelController", "Funnel",
           "string_impedance", "lowest_mode", "reflection_coefficient", "reflected_wave", "filtered_setpoint"]


# ----------------------------------------------------------------------------------------------
# what the tuning rules read from the model
# ----------------------------------------------------------------------------------------------
def _constants(model) -> ModelConstants:
    return ModelConstants.of(model, allow_nonuniform=True)


def string_impedance(model) -> float:
    """The characteristic impedance Z = G/c = √(Gρ) of the string at the top ξ = 0 [Pa s/rad per unit
    polar moment: the paper's normalisation, which has no polar moment; multiply by the polar moment
    I_p for N m s/rad]."""
    mc = _constants(model)
    return mc.G / mc.c


def lowest_mode(model) -> tuple[float, float]:
    """(ω₁ [rad/s], period [s]) of the lowest torsional mode of the string clamped at the top with
    the bit inertia at ξ = ℓ (module docstring): x₁ tan x₁ = μ = Γρℓ/J on (0, π/2), ω₁ = c x₁/ℓ.
    Non-uniform strings: the equivalent uniform string (travel time ∫dξ/c, inertia ∫ρ dξ)."""
    mc = _constants(model)
    if mc.uniform:
        inertia = mc.rho * mc.length
    else:
        xs = np.linspace(0.0, mc.length, 4001)
        rho = np.asarray(model.density(xs), float)
        inertia = float(np.sum(0.5 * (rho[1:] + rho[:-1]) * np.diff(xs)))
    mu = mc.Gamma * inertia / mc.J
    # x tan x − μ is increasing on (0, π/2) from −μ to +∞
    x, _ = scalar_root(lambda x: (x * math.tan(x) - mu, math.tan(x) + x / math.cos(x) ** 2), 0.0,
                       0.5 * math.pi * (1.0 - 1e-15), None, tol=lambda v: 1e-14 * (1.0 + mu), width=1e-15,
                       xtol=1e-15, maxit=200, name="lowest_mode")
    om1 = x / mc.omega                 # ω₁ = c x/ℓ, ℓ/c the travel time
    return om1, 2.0 * math.pi / om1


def reflection_coefficient(K: complex, Z: float) -> complex:
    """r = (Z − K)/(Z + K): the top's reflection of the velocity invariant w+ (arriving) into w−
    (leaving) under u = K z + v on a string of impedance Z (module docstring)."""
    return (Z - K) / (Z + K)


def reflected_wave(t: np.ndarray, w_in: np.ndarray, Z: float, kp: float, ki: float) -> np.ndarray:
    """The invariant w− leaving the top when w+ = ``w_in`` (samples on ``t``, zero before t[0])
    arrives at a PI top (r = 0 input, zero initial integral): the exact convolution of the module
    docstring, the integral by the trapezoidal rule on ``t``."""
    t, w_in = np.asarray(t, float), np.asarray(w_in, float)
    r_inf = (Z - kp) / (Z + kp)
    if ki == 0.0:
        return r_inf * w_in
    a = ki / (Z + kp)
    conv = np.zeros_like(w_in)
    for i in range(1, t.size):           # q' = −a q + w_in, exact for piecewise-linear w_in up to O(h²)
        dt = t[i] - t[i - 1]
        conv[i] = conv[i - 1] * math.exp(-a * dt) + 0.5 * dt * (w_in[i] + math.exp(-a * dt) * w_in[i - 1])
    return r_inf * w_in - 2.0 * Z * ki / (Z + kp) ** 2 * conv


# ----------------------------------------------------------------------------------------------
# the PI family
# ----------------------------------------------------------------------------------------------
def filtered_setpoint(level: float, filter_time: float) -> Callable[[np.ndarray], np.ndarray]:
    """r(t) = r̄ (1 − e^{−t/τ_f}): the set-point step r̄ = ``level`` [rad/s] through a first-order
    filter of time constant τ_f = ``filter_time`` [s] (the top drive's speed ramp of Aarsnes & Shor
    2018), a vectorised target for :class:`PI` and its subclasses."""
    w = real_number("level", level)
    tf = real_number("filter_time", filter_time, cond="> 0")
    return lambda t: w * (1.0 - np.exp(-np.asarray(t, float) / tf))


def _target_fn(target) -> tuple[Callable[[np.ndarray], np.ndarray], float]:
    if callable(target):
        def f(t):
            out = np.asarray(target(np.asarray(t, float)), float)
            return np.broadcast_to(out, np.shape(t)).astype(float)
        return f, float("nan")
    r = real_number("target", target, cond="> 0")
    return (lambda t: np.full(np.shape(t), r)), r


class PI(Controller):
    """Speed control of the top (module docstring): −u = kp (r − z) + ki ∫(r − z) ds.

    Parameters
    ----------
    target: the rotary speed r > 0 the top follows [rad/s], or a vectorised callable t ↦ r(t).
    kp: proportional gain >= 0 [torque per rad/s: Pa s/rad in the paper's normalisation]; kp ≫ Z
        makes the top a velocity source (r → −1, a reflecting boundary).
    ki: integral gain >= 0 [Pa/rad].
    Implicit in z_k through the plant's top impedance κ = kp + h ki (the update is the step's
    resolvent for every h).  Reference: the stiff speed loop of the top drive, Kyllingstad &
    Nessjøen (2009), SPE/IADC 119660 (the baseline that closes the string into a resonator).
    """

    name = "PI"

    def __init__(self, target: Union[float, Callable], kp: float, ki: float):
        self._target, self.target_value = _target_fn(target)
        self.target = target
        self.kp = real_number("kp", kp, cond=">= 0")
        self.ki = real_number("ki", ki, cond=">= 0")

    def gains(self, model) -> tuple[float, float]:
        """(kp, ki) on ``model`` (the tuning rules of the subclasses read it)."""
        return self.kp, self.ki

    def top_impedance(self, model, s: complex) -> complex:
        """K(s) = kp + ki/s + J_t s, the top's mechanical impedance seen by the string (J_t the model's
        ``top_inertia``, the rotor J_t z' = G φ_ξ(0⁺) − u; 0 in the paper's model)."""
        kp, ki = self.gains(model)
        return kp + ki / s + float(getattr(model, "top_inertia", 0.0)) * s

    def reflection(self, model, omega: Optional[float] = None) -> complex:
        """r(iω) = (Z − K(iω))/(Z + K(iω)) at the angular frequency ω (default the lowest mode ω₁)."""
        om = lowest_mode(model)[0] if omega is None else float(omega)
        return reflection_coefficient(self.top_impedance(model, 1j * om), string_impedance(model))

    def law(self, model, T: float = 10.0, warn: bool = True) -> "LinearLaw":
        kp, ki = self.gains(model)
        return LinearLaw(self, kp, ki, model)

    def __repr__(self) -> str:
        return f"{type(self).__name__}(target={self.target!r}, kp={self.kp!r}, ki={self.ki!r})"


class SoftTorque(PI):
    """The PI speed loop tuned to damp the lowest torsional mode (SoftTorque/SoftSpeed), Kyllingstad &
    Nessjøen, "A new stick-slip prevention system", SPE/IADC 119660 (2009).

    Their rule makes the drive's mechanical impedance K(iω) = kp + i(ω J_t − ki/ω) (J_t the rotor
    inertia, ``DrillString.top_inertia``) resistive and matched at the stick-slip frequency ω_s: the
    P constant equal to the string impedance, kp = Z (the resistive part absorbs the arriving wave,
    r = 0), and the I constant cancelling the rotor inertia there, ki = J_t ω_s².  Without a rotor
    (J_t = 0, the paper's model) that rule leaves no integral action and the top speed would settle
    below the target; this implementation keeps kp = Z·``kp_ratio`` and adds the smallest I constant
    that holds a prescribed reflection |r(iω₁)| = ``reflection`` at the lowest mode ω₁
    (:func:`lowest_mode`, the stick-slip frequency of the stiff loop):

        kp = kp_ratio·Z,   ki = J_t ω₁² + ω₁ X,   X = √(((Z + kp)² r₁² − (Z − kp)²)/(1 − r₁²))

    (K(iω₁) = kp − iX, |r|² = ((Z − kp)² + X²)/((Z + kp)² + X²) = r₁²).
    Parameters: target r > 0 [rad/s]; reflection r₁ ∈ (|Z − kp|/(Z + kp), 1) (default 0.1);
    kp_ratio > 0 (default 1).
    """

    name = "SoftTorque"

    def __init__(self, target: Union[float, Callable], reflection: float = 0.1, kp_ratio: float = 1.0):
        r1 = real_number("reflection", reflection, cond="> 0")
        if not r1 < 1.0:
            raise ValueError(f"reflection must be in (0, 1) (|r(iω₁)| of the lowest mode), got {reflection}")
        self.kp_ratio = real_number("kp_ratio", kp_ratio, cond="> 0")
        r_inf = abs(1.0 - self.kp_ratio) / (1.0 + self.kp_ratio)
        if not r1 > r_inf:
            raise ValueError(f"reflection must exceed |Z − kp|/(Z + kp) = {r_inf:.6g} (kp_ratio = {kp_ratio}): "
                             f"no I constant reaches it")
        self.reflection_target = r1
        super().__init__(target, 0.0, 0.0)

    def gains(self, model) -> tuple[float, float]:
        Z = string_impedance(model)
        om1 = lowest_mode(model)[0]
        kp = self.kp_ratio * Z
        r1 = self.reflection_target
        X = math.sqrt(max(0.0, ((Z + kp) ** 2 * r1 * r1 - (Z - kp) ** 2) / (1.0 - r1 * r1)))
        return kp, float(getattr(model, "top_inertia", 0.0)) * om1 * om1 + om1 * X

    def __repr__(self) -> str:
        return f"SoftTorque(target={self.target!r}, reflection={self.reflection_target!r}, kp_ratio={self.kp_ratio!r})"


class ZTorque(PI):
    """Impedance matching (Z-Torque), Dwars, "Recent advances in soft torque rotary systems",
    SPE/IADC 173037 (2015): the torque responds to the top speed with the string's characteristic
    impedance, −u = Z (r − z) + ki ∫(r − z) ds, so that waves arriving at the top are absorbed
    (r = 0 for every frequency ω ≫ ki/Z), plus a slow integral action that holds the mean speed at
    the target: in any bounded regime the mean top and bit speeds agree (the twist ∫(z − y) dt is
    the bounded angle of the string), so the integral on the top error holds the mean bit speed.

    Parameters: target r > 0 [rad/s]; ki >= 0 [Pa/rad], slow: ki ≪ Z ω₁ (|r(iω₁)| ≈ ki/(2Zω₁));
    impedance: Z [Pa s/rad], default :func:`string_impedance` of the model (G/c at the top, the
    paper's normalisation; a polar moment would multiply it)."""

    name = "ZTorque"

    def __init__(self, target: Union[float, Callable], ki: float, impedance: Optional[float] = None):
        super().__init__(target, 0.0, ki)
        self.impedance = None if impedance is None else real_number("impedance", impedance, cond="> 0")

    def gains(self, model) -> tuple[float, float]:
        Z = string_impedance(model) if self.impedance is None else self.impedance
        return Z, self.ki

    def __repr__(self) -> str:
        return f"ZTorque(target={self.target!r}, ki={self.ki!r}, impedance={self.impedance!r})"


class LinearLaw(ControlLaw):
    """The per-step state of a PI-family controller on one model (module docstring): κ = kp + h ki,
    v_k = −κ r_k − ki I_{k−1}, I_k = I_{k−1} + h (r_k − z_k)."""

    needs_bit_speed = False
    #: the law is the PI family's v_k = −κ r_k − ki I_{k−1}, I_k = I_{k−1} + h (r_k − z_k) on its arrays
    #: (r, e, I, v): a plant with a compiled loop may run it inside that loop
    #: (:meth:`drill.numerics.layered.LayeredPlant.run_law`); a subclass that changes a step sets it False
    compiled_pi = True

    def __init__(self, ctrl: PI, kp: float, ki: float, model):
        self.ctrl, self.kp, self.ki = ctrl, float(kp), float(ki)
        self.Z = string_impedance(model)
        self.model = model

    def prepare(self, grid: TimeGrid) -> float:
        self.grid = grid
        self.kappa = self.kp + grid.h * self.ki
        return self.kappa

    def start(self, plant, y_hist) -> float:
        n = self.grid.n
        self.r = np.asarray(self.ctrl._target(self.grid.t), float)
        if not np.all(np.isfinite(self.r)):
            raise ValueError("target must be finite on [0, T]")
        self.e, self.I, self.v = np.zeros(n + 1), np.zeros(n + 1), np.zeros(n + 1)
        self.v[0] = -self.kappa * self.r[0]
        return float(self.v[0])

    def input(self, k: int, t: float, plant) -> float:
        self.v[k] = -self.kappa * self.r[k] - self.ki * self.I[k - 1]
        return float(self.v[k])

    def observe(self, k: int, y, z: float, u: float) -> None:
        self.e[k] = self.r[k] - z
        self.I[k] = (self.I[k - 1] if k > 0 else 0.0) + self.grid.h * self.e[k]

    def result(self, t, y, z, u) -> SimulationResult:
        m = t.size
        res = SimulationResult(t=t, y=y.copy(), z=z.copy(), u=u.copy(), e=self.e[:m].copy(), v=self.v[:m].copy(),
                               I=self.I[:m].copy())
        res.diagnostics = {"target": self.r[:m].copy()}
        return res

    def summary(self) -> dict:
        om1, period = lowest_mode(self.model)
        r1 = reflection_coefficient(self.ctrl.top_impedance(self.model, 1j * om1), self.Z)
        return {"controller": type(self.ctrl).__name__, "kp": self.kp, "ki": self.ki, "kappa": self.kappa,
                "target": self.ctrl.target_value, "impedance": self.Z, "omega_1": om1, "mode_period": period,
                "reflection_inf": (self.Z - self.kp) / (self.Z + self.kp), "reflection_mode_abs": abs(r1),
                "uniform": bool(getattr(self.model, "is_uniform", False))}
