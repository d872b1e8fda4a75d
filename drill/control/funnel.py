"""The funnel controller (FC) of §4 (paper eq. (4.1)) and the checks of Theorem 4.1.

(FC), with ω = ℓ/c the wave travel time:

    e(t) = (y(t−ω) − y_ref(t−ω) + I(t)) / ψ(t−ω),
    v(t) = k e/(1−e²) + (v̂ − k e(0)/(1−e(0)²)) p(t),
    İ(t) = −α I(t) − β (v(t) − v(t−2ω)),        I(t) = 0 for t ≤ 0,  v = v̂ on [−2ω, 0],
    u(t) = κ z(t) + v(t).

Gain forms
----------
With the sign convention of (1.1) (G φ_ξ(0,t) = u) and Riemann invariants w± = v ± c φ_ξ
(w+ travels up, w− down), the top feedback u = κ z + v makes the top non-reflecting iff
κ = G/c = √(Gρ) (the impedance); then w−(0,t) = −(c/G) v(t) and, for F_d = 0,

    J y' = −(ΓG/c) y − Γ v(t−ω) − F_e(y),

so d/dt[y(t−ω) + I(t)] loses the term v(t−2ω) iff β = Γ/J and becomes −α(y(t−ω)+I) − βv −
F_e/J iff α = GΓ/(cJ).  ``gains="dimensional"`` (default) uses κ = G/c, α* = GΓ/(cJ),
β* = Γ/J and reconstructs y(t−ω) with the factor c/G; ``gains="paper"`` uses the formulas as
printed in (FC) and Theorem 4.1 -- κ = 1/c, α* = GΓ/(cJ), β* = GΓ/J, factor c -- which are
the G = 1 case of the former.  α, β default to α*, β*; other values are accepted with a
warning naming Theorem 4.1 (the paper itself uses α = β = 1.2 for ℓ = 10).

Sign of the I equation: (FC) prints İ = −αI − β(v(t) − v(t−2ω)); the closed-loop display
(4.3) prints +β.  The derivation above (and the proof of Thm 4.1, step 4) needs −β: we use (FC).

Time discretisation: implicit
-----------------------------
On a grid t_k = k h the I equation is discretised by implicit Euler,
I_k = (I_{k−1} − hβ(v_k − v(t_k−2ω)))/(1 + hα), and e_k is solved *together* with v_k:

    ψ_k e_k + μ e_k/(1−e_k²) = R_k,   μ = hβk/(1+hα),
    R_k = y(t_k−ω) − y_ref(t_k−ω) + (I_{k−1} − hβ(p̂(t_k) − v(t_k−2ω)))/(1+hα),

i.e. e_k = J_{λB}(R_k/ψ_k) is the resolvent of the maximal monotone barrier
B(e) = e/(1−e²) (domain (−1, 1), the derivative of −½log(1−e²)) with λ = μ/ψ_k.  Hence
|e_k| < 1 for every step size.  ``update="explicit"`` (e_k from I_{k−1}, explicit Euler for I)
is offered only as the documented comparison that leaves the funnel for coarse steps.

Measured mode
-------------
The controller sees z and its own inputs only.  From the invariants (F_d = 0, exactly)
y(t−ω) = ½(z(t) + q u(t) + z(t−2ω) − q u(t−2ω)), q = c/G (dimensional) or c (paper).
Inserting v(t) gives the §4 equation F_t(e) = R(t) with
F_t(e) = ψ(t−ω) e − (qk/2) e/(1−e²) (plus the implicit-I term above); F_t is strictly
decreasing on (−1, 1) when k > 2‖ψ‖∞/q (= 2G‖ψ‖∞/c, paper 2‖ψ‖∞/c; ‖ψ‖∞ over [−ω, ∞)),
which :meth:`FunnelController.bind` checks.  With F_d ≠ 0 the reconstruction carries
|Δ| ≤ 2ωF_dmax/ρ (paper, ρ = 1; the invariants give the sharper ωF_dmax/ρ) and
|e − ẽ| ≤ 2ωF_dmax/(ρ(qk/2 − ‖ψ‖∞)), ẽ the root of F_t(ẽ) = R(t) + Δ(t) for the same z(t).
Note that the true normalised error of the loop is w/ψ = e + Δ/ψ (not ẽ): large k shrinks the
bound on |e − ẽ| but not Δ, so with damping the true w can leave the funnel once
ψ ≲ ωF_dmax/ρ (measured for Table 1 with k = 50: at t = 6).  The closed loop runs measured mode
on the (exactly transparent) characteristics solver; see :mod:`drill.control.closed_loop`.
"""
from __future__ import annotations

import math
import warnings
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Callable, Optional, Union

import numpy as np

from monotone.errors import ConvergenceError
from monotone.numbers import boolean, real_array, real_number
from monotone.laws import barrier
from monotone.laws import barrier_equation as solve_error_equation   # the one home (FunnelBarrier's)

from drill.control.funnel_boundary import Funnel, bump_paper, bump_unit
from drill.control.protocol import ControlLaw, Controller
from drill.errors import FunnelAssumptionError, FunnelViolation, user_stacklevel
from drill.numerics.timegrid import TimeGrid
from drill.result import SimulationResult

if TYPE_CHECKING:
    from drill.numerics.plant import Plant

__all__ = ["Funnel", "FunnelController", "BoundFunnel", "FunnelLaw", "FunnelViolation", "bump_unit", "bump_paper",
           "solve_error_equation", "FUNNEL_EDGE"]

#: |e_k| within this distance of 1 is treated as leaving the funnel (v blowing up).
FUNNEL_EDGE = 1e-12


# ----------------------------------------------------------------------------------------------
# funnel functions ψ ∈ Ψ
# ----------------------------------------------------------------------------------------------
def delay_time_grid(T: float, dt: float, omega: float) -> tuple[int, float, bool]:
    """The closed loop's time grid: (n, h, exact_delay) with n = ceil(T/dt) steps of size
    h = T/n ≤ dt; h ≤ ω is required (the delayed values y(t−ω), v(t−2ω) lie in the past of the
    step) and exact_delay says whether ω/h is an integer (to 1e-9).  Raises ValueError naming dt.
    The validation is :class:`drill.numerics.timegrid.TimeGrid`'s."""
    g = TimeGrid(T, dt, omega=omega, dt_above_T="one step")
    return g.n, g.h, g.exact_delay


# ----------------------------------------------------------------------------------------------
# model parameters needed by the controller
# ----------------------------------------------------------------------------------------------
def _law_sup(law) -> tuple[float, bool]:
    """(sup |F| sampled, whether F looks bounded)."""
    if law is None:
        return 0.0, True
    v = np.array([1e2, 1e4, 1e6, 1e8])
    vals = []
    for s in (1.0, -1.0):
        lo, hi = law.bounds(s * v)
        vals.append(np.maximum(np.abs(np.asarray(lo)), np.abs(np.asarray(hi))))
    vals = np.max(np.vstack(vals), axis=0)
    bounded = bool(np.all(np.isfinite(vals)) and vals[-1] <= 1.0001 * vals[1] + 1e-12)
    small = np.linspace(-10, 10, 2001)
    lo, hi = law.bounds(small)
    m = float(np.max(np.maximum(np.abs(np.asarray(lo)), np.abs(np.asarray(hi)))))
    return max(m, float(vals.max())) if bounded else float("inf"), bounded


@dataclass
class ModelConstants:
    """The constants of a drill string used by (FC): c, ω, G, ρ, J, Γ, F_dmax.

    For a uniform string (Assumption 4.1 (ii)) these are the constants of §4.  For a non-uniform
    string (only with ``allow_nonuniform``; outside Theorem 4.1) ρ, G, c are the values at the
    top ξ = 0 (they set the impedance gain κ = G/c of the top feedback), ``G_bit``, ``c_bit`` those
    at the bit (they set α = G_bit Γ/(c_bit J)), and ω = ∫_0^ℓ dξ/c(ξ) is the travel time.
    """

    length: float
    rho: float
    G: float
    c: float
    omega: float
    J: float
    Gamma: float
    Fd_max: float
    Fe_bounded: bool
    Fe_monotone: bool
    G_bit: float = float("nan")
    c_bit: float = float("nan")
    uniform: bool = True

    def __post_init__(self):
        if not math.isfinite(self.G_bit):
            self.G_bit, self.c_bit = self.G, self.c

    @classmethod
    def of(cls, model, allow_nonuniform: bool = False) -> "ModelConstants":
        uniform = bool(getattr(model, "is_uniform", False))
        if not uniform and not allow_nonuniform:
            raise ValueError("the funnel controller needs constant density and shear_modulus "
                             "(Assumption 4.1 (ii)); this drill string is not uniform (pass "
                             "allow_nonuniform=True to FunnelController to run it outside Theorem 4.1)")
        ell = float(model.length)
        rho = float(np.asarray(model.density(np.array([0.0])))[0])
        G = float(np.asarray(model.shear_modulus(np.array([0.0])))[0])
        if uniform:
            c = float(model.wave_speed)
            omega, G_bit, c_bit = ell / c, G, c
        else:
            c = math.sqrt(G / rho)
            G_bit = float(np.asarray(model.shear_modulus(np.array([ell])))[0])
            c_bit = math.sqrt(G_bit / float(np.asarray(model.density(np.array([ell])))[0]))
            # travel time ω = ∫ dξ / c(ξ): exact on each piece of a sectioned string (midpoint
            # values), composite midpoint rule on a fine grid inside pieces for variable ones
            bp = np.asarray(getattr(model, "breakpoints", np.array([0.0, ell])), float)
            omega = 0.0
            for a, b in zip(bp[:-1], bp[1:]):
                xm = a + (b - a) * (np.arange(400) + 0.5) / 400
                cm = np.sqrt(np.asarray(model.shear_modulus(xm), float) / np.asarray(model.density(xm), float))
                omega += float(np.sum((b - a) / 400 / cm))
        Fd = model.distributed_friction
        if Fd is not None and not hasattr(Fd, "bounds"):
            probes = [model.distributed_friction_at(x) for x in np.linspace(0, model.length, 5)]
            Fd_max = max(_law_sup(p)[0] for p in probes)
        else:
            Fd_max = _law_sup(Fd)[0]
        fe_sup, fe_bounded = _law_sup(model.bit_friction)
        fe_mono = bool(getattr(model.bit_friction, "monotone", True)) and float(
            getattr(model, "bit_gamma", 0.0)) == 0.0
        return cls(ell, rho, G, c, omega, float(model.bit_inertia), float(model.Gamma), Fd_max, fe_bounded,
                   fe_mono, G_bit, c_bit, uniform)


# ----------------------------------------------------------------------------------------------
# the controller
# ----------------------------------------------------------------------------------------------
class FunnelController(Controller):
    """The funnel controller (FC) (paper (4.1)) with the design parameters of §4: one
    :class:`drill.control.protocol.Controller` of the closed loop (:meth:`law`; it measures the bit
    speed, delayed by ω, in oracle mode, the top only in measured mode).

    Parameters
    ----------
    psi: the funnel boundary ψ ∈ Ψ (:class:`Funnel`).
    yref: reference y_ref (a float or a vectorised callable t ↦ y_ref(t), on [−ω, ∞)).
    k: barrier gain k > 0.
    alpha, beta: gains of the I equation; default (None) the values of Theorem 4.1 for the
        bound model (dimensional forms GΓ/(cJ), Γ/J; ``gains="paper"``: GΓ/(cJ), GΓ/J).
    v_hat: v̂; default (None) from v̂ = Gφ_ξ(0,0) − κ v₀(0) (§4; = 0 for zero data).
    mode: "oracle" (reads the true y(t−ω), as the paper's simulation) or "measured" (only z and
        its own past inputs; needs k > 2‖ψ‖∞/q).
    gains: "dimensional" (κ = G/c) or "paper" (κ = 1/c, the printed formulas, the G = 1 case).
    shaping_time: T_s of the bump p.
    bump: None/"unit" (p(0) = 1, :func:`bump_unit`), "paper" (§5, :func:`bump_paper`) or a
        callable t ↦ p(t).
    update: "implicit" (the resolvent update, default) or "explicit" (comparison only; it
        leaves the funnel for coarse steps).
    delays: "interpolate" (default: y(t−ω), v(t−2ω) by linear interpolation when the step does
        not divide ω) or "exact" (the delays must be exact index shifts: ω/Δt an integer, checked
        by :meth:`check_time_grid` before the closed loop runs).
    allow_nonuniform: run on a string with variable ρ, G (pipe + collars), outside Theorem 4.1
        (Assumption 4.1 (ii) fails; a warning says so): oracle mode and dimensional gains only,
        with κ = G(0)/c(0), α = G(ℓ)Γ/(c(ℓ)J), β = Γ/J and ω the travel time ∫ dξ/c.  The
        implicit update still keeps |e| < 1; whether v stays bounded is what such a run shows.
    """

    def __init__(self, psi: Funnel, yref: Union[float, Callable], k: float, alpha: Optional[float] = None,
                 beta: Optional[float] = None, v_hat: Optional[float] = None, mode: str = "oracle",
                 gains: str = "dimensional", shaping_time: float = 0.5,
                 bump: Union[None, str, Callable] = None, update: str = "implicit",
                 allow_nonuniform: bool = False, delays: str = "interpolate"):
        if not isinstance(psi, Funnel):
            raise ValueError(f"psi must be a drill.Funnel (use Funnel.from_callable for functions), got "
                             f"{type(psi).__name__}")
        self.psi = psi
        if callable(yref):
            self._yref = yref
            self.yref_value = None
        else:
            yv = real_number("yref", yref)
            self._yref = None
            self.yref_value = yv
        self.k = real_number("k", k)
        if self.k <= 0:
            raise ValueError(f"k must be > 0 (design parameter of (FC)), got {k}")
        for name, val in (("alpha", alpha), ("beta", beta)):
            if val is not None:
                vv = real_number(name, val)
                if vv <= 0:
                    raise ValueError(f"{name} must be > 0 (design parameter of (FC)), got {val}")
        self.alpha = None if alpha is None else float(alpha)
        self.beta = None if beta is None else float(beta)
        self.v_hat = None if v_hat is None else real_number("v_hat", v_hat)
        if mode not in ("oracle", "measured"):
            raise ValueError(f"mode must be 'oracle' or 'measured', got {mode!r}")
        self.mode = mode
        if gains not in ("dimensional", "paper"):
            raise ValueError(f"gains must be 'dimensional' or 'paper', got {gains!r}")
        self.gains = gains
        self.shaping_time = real_number("shaping_time", shaping_time)
        if self.shaping_time <= 0:
            raise ValueError(f"shaping_time must be > 0, got {shaping_time}")
        if bump is None or bump == "unit":
            self.bump_name = "unit"
            self._bump = lambda t: bump_unit(t, self.shaping_time)
        elif bump == "paper":
            self.bump_name = "paper"
            self._bump = lambda t: bump_paper(t, self.shaping_time)
        elif callable(bump):
            self.bump_name = getattr(bump, "__name__", "callable")
            self._bump = bump
        else:
            raise ValueError(f"bump must be None, 'unit', 'paper' or a callable, got {bump!r}")
        if update not in ("implicit", "explicit"):
            raise ValueError(f"update must be 'implicit' or 'explicit', got {update!r}")
        if update == "explicit" and mode != "oracle":
            raise ValueError("update='explicit' (the comparison update) is available in mode='oracle' only")
        self.update = update
        self.allow_nonuniform = boolean("allow_nonuniform", allow_nonuniform)
        if delays not in ("interpolate", "exact"):
            raise ValueError(f"delays must be 'interpolate' or 'exact', got {delays!r}")
        self.delays = delays

    name = "FC"

    @property
    def needs_bit_speed(self) -> bool:
        """Oracle mode reads the true y(t−ω); measured mode the top only."""
        return self.mode == "oracle"

    def law(self, model, T: float = 10.0, warn: bool = True):
        """The protocol's :class:`drill.control.protocol.ControlLaw` on ``model``: :meth:`bind`, then
        the (FC) update per step (:class:`FunnelLaw`)."""
        bound = self.bind(model, T=T, warn=False)
        if warn:                      # as bind's warnings, pointing at the user's line
            for n in bound.notes:
                warnings.warn("Theorem 4.1: " + n, stacklevel=user_stacklevel())
        return FunnelLaw(model, bound)

    def time_grid(self, omega: float, T: float, dt: float) -> TimeGrid:
        """The closed loop's :class:`~drill.numerics.timegrid.TimeGrid` t_k = k h, h = T/ceil(T/dt), checked
        to resolve the delay ω: h ≤ ω always, and with ``delays="exact"`` ω/h must be an integer
        (to 1e-9), so that y(t−ω) and v(t−2ω) are grid values.  Raises ValueError naming dt."""
        return TimeGrid(T, dt, omega=omega, delays=self.delays, dt_above_T="one step")

    def check_time_grid(self, omega: float, T: float, dt: float) -> tuple[int, float, bool]:
        """(n, h, exact_delay) of :meth:`time_grid` (the grid of :func:`delay_time_grid`)."""
        g = self.time_grid(omega, T, dt)
        return g.n, g.h, g.exact_delay

    def yref(self, t):
        """y_ref(t), vectorised."""
        if self._yref is None:
            return self.yref_value if np.ndim(t) == 0 else np.full(np.shape(t), self.yref_value)
        out = real_array("yref(t)", self._yref(np.asarray(t, float)))
        if np.ndim(t) == 0:
            return float(out)
        return np.broadcast_to(out, np.shape(t)).astype(float)

    def bump(self, t):
        """The bump p(t) of (FC) at ``t`` (``bump``: "unit" :func:`bump_unit` by default, "paper" :func:`bump_paper`, or
        the user's callable), the p(t) of v(t) = k e/(1−e²) + (v̂ − k e(0)/(1−e(0)²)) p(t)."""
        return self._bump(t)

    def _check_signals(self, omega: float, T: float) -> None:
        """y_ref on [−ω, T] and the bump p on [0, T] must be finite numbers (sampled)."""
        t = np.linspace(-omega, max(float(T), 0.0), 2001)
        for name, fn, tt in (("yref", self.yref, t), ("bump", self.bump, t[t >= 0])):
            try:
                vals = np.asarray(fn(tt), float)
                if vals.shape != tt.shape:
                    vals = np.broadcast_to(vals, tt.shape)
            except Exception as exc:  # noqa: BLE001 - report the user's callable failing
                raise ValueError(f"{name} must be a vectorised callable of t returning finite numbers on "
                                 f"[-ω, T]: {type(exc).__name__}: {exc}") from None
            if not np.all(np.isfinite(vals)):
                i = int(np.flatnonzero(~np.isfinite(vals))[0])
                raise ValueError(f"{name} must be finite on [-ω, T]; {name}({tt[i]:.4g}) = {vals[i]}")

    def bind(self, model, T: float = 10.0, warn: bool = True) -> "BoundFunnel":
        """Resolve the defaults for ``model`` and check Assumption 4.1 / Theorem 4.1.

        Raises ValueError for a non-uniform string (Assumption 4.1 (ii)), ψ ∉ Ψ, and in measured
        mode k ≤ 2‖ψ‖∞/q or a top rotor (``top_inertia`` > 0; oracle mode runs it with a warning:
        the model (1.1) of Theorem 4.1 has none).  Warns (naming Theorem 4.1) when α, β depart from the theorem's values,
        when F_e is not monotone or not bounded (Assumption 4.1 (i)) and when F_d is not bounded
        (Assumption 4.1 (iii)).
        """
        mc = ModelConstants.of(model, self.allow_nonuniform)
        notes: list[str] = []
        if not mc.uniform:
            if self.mode != "oracle" or self.gains != "dimensional":
                raise ValueError("a non-uniform string (Assumption 4.1 (ii) fails) runs only with "
                                 "mode='oracle' and gains='dimensional': the measured-mode "
                                 "reconstruction of y(t-ω) and the paper's G = 1 forms assume constant ρ, G")
            notes.append("the string is not uniform: Assumption 4.1 (ii) fails, Theorem 4.1 does not cover "
                         f"this case (κ = G(0)/c(0), α from the bit-end impedance, ω = ∫dξ/c = {mc.omega:.6g})")
        Jt = float(getattr(model, "top_inertia", 0.0))
        if Jt:
            # the rotor J_t z' = G φ_ξ(0⁺) − u makes G φ_ξ(0⁺) = κ z + v + J_t z': the top reflects for every
            # κ, so w⁻(0) = −(c/G) v fails (the step behind Theorem 4.1) and so does the reconstruction
            # y(t−ω) = ½(z + q u + z(t−2ω) − q u(t−2ω)) of measured mode (it needs w⁺(0) = z + q u)
            if self.mode == "measured":
                raise ValueError(f"measured mode needs top_inertia = 0 (got J_t = {Jt:g}): its reconstruction of "
                                 "y(t-ω) from z and u assumes G φ_ξ(0⁺) = u, and a top rotor adds J_t z' to it; "
                                 "use mode='oracle' (outside Theorem 4.1) or a PI-family controller")
            notes.append(f"a top rotor J_t = {Jt:g} (top_inertia) is not part of the model (1.1) of Theorem 4.1: "
                         "G φ_ξ(0⁺) = κ z + v + J_t z', the top reflects, the theorem does not cover this case "
                         "(the implicit update still keeps |e| < 1; whether v stays bounded is what the run shows)")
        psi_inf, psi_sup, psi_lip = self.psi.bounds(mc.omega, T)
        self._check_signals(mc.omega, T)
        if self.gains == "dimensional":
            kappa = mc.G / mc.c
            q = mc.c / mc.G
            alpha_th = mc.G_bit * mc.Gamma / (mc.c_bit * mc.J)
            beta_th = mc.Gamma / mc.J
        else:
            kappa = 1.0 / mc.c
            q = mc.c
            alpha_th = mc.G * mc.Gamma / (mc.c * mc.J)
            beta_th = mc.G * mc.Gamma / mc.J
        alpha = alpha_th if self.alpha is None else self.alpha
        beta = beta_th if self.beta is None else self.beta
        if not (math.isclose(alpha, alpha_th, rel_tol=1e-12) and math.isclose(beta, beta_th, rel_tol=1e-12)):
            notes.append(f"alpha={alpha:g}, beta={beta:g} differ from the values of Theorem 4.1 "
                         f"(alpha={alpha_th:.6g}, beta={beta_th:.6g}, {self.gains} form): the theorem's "
                         f"guarantee does not apply (the error stays in the funnel only if the barrier "
                         f"dominates)")
        if not mc.Fe_monotone:
            notes.append("bit friction F_e is not monotone: Assumption 4.1 (i) fails, Theorem 4.1 does "
                         "not cover this case")
        if not mc.Fe_bounded:
            notes.append("bit friction F_e is not bounded: Assumption 4.1 (i) (F_e ∈ L∞) fails, "
                         "Theorem 4.1 does not cover this case")
        if not math.isfinite(mc.Fd_max):
            notes.append("distributed friction F_d is not bounded: Assumption 4.1 (iii) fails, "
                         "Theorem 4.1 does not cover this case")
        threshold = 2.0 * psi_sup / q
        if self.mode == "measured" and not self.k > threshold:
            raise ValueError(f"measured mode needs k > 2‖ψ‖∞/q = {threshold:.6g} (§4: F_t strictly "
                             f"decreasing; ‖ψ‖∞ = {psi_sup:.6g} over [-ω, ∞), q = {q:.6g}, "
                             f"{self.gains} form); got k = {self.k:g}")
        if self.k > threshold and math.isfinite(mc.Fd_max):
            bound = 2.0 * mc.omega * mc.Fd_max / mc.rho / (q * self.k / 2.0 - psi_sup)
        else:
            bound = float("inf")
        if self.v_hat is not None:
            v_hat = self.v_hat
        else:
            tau00 = float(np.asarray(model.initial_strain(np.array([0.0])))[0])
            v00 = float(np.asarray(model.initial_velocity(np.array([0.0])))[0])
            v_hat = mc.G * tau00 - kappa * v00
        if warn:
            for n in notes:
                warnings.warn("Theorem 4.1: " + n, stacklevel=user_stacklevel())
        return BoundFunnel(ctrl=self, mc=mc, kappa=kappa, q=q, alpha=alpha, beta=beta, alpha_theorem=alpha_th,
                           beta_theorem=beta_th, v_hat=v_hat, psi_inf=psi_inf, psi_sup=psi_sup,
                           psi_lipschitz=psi_lip, threshold=threshold, error_bound=bound, notes=notes)

    def __repr__(self) -> str:
        yr = self.yref_value if self._yref is None else getattr(self._yref, "__name__", "callable")
        return (f"FunnelController(psi={self.psi!r}, yref={yr}, k={self.k}, alpha={self.alpha}, "
                f"beta={self.beta}, v_hat={self.v_hat}, mode={self.mode!r}, gains={self.gains!r}, "
                f"bump={self.bump_name!r}, update={self.update!r})")


@dataclass
class BoundFunnel:
    """A :class:`FunnelController` bound to a model: resolved gains, thresholds and the
    per-step algebra of (FC) (implicit Euler for I, resolvent of the barrier for e)."""

    ctrl: FunnelController
    mc: ModelConstants
    kappa: float            # top feedback gain κ (u = κ z + v)
    q: float                # reconstruction factor (c/G dimensional, c paper)
    alpha: float
    beta: float
    alpha_theorem: float
    beta_theorem: float
    v_hat: float
    psi_inf: float
    psi_sup: float
    psi_lipschitz: float
    threshold: float        # 2‖ψ‖∞/q (measured mode needs k above it)
    error_bound: float      # 2ωF_dmax/(ρ(qk/2 − ‖ψ‖∞)) (inf if k ≤ threshold)
    notes: list = field(default_factory=list)
    p_hat_coef: float = 0.0

    @property
    def k(self) -> float:
        return self.ctrl.k

    @property
    def omega(self) -> float:
        return self.mc.omega

    def start(self, y_hist_minus_omega: float) -> float:
        """e(0) = (y(−ω) − y_ref(−ω))/ψ(−ω) (I(0) = 0), checked |e(0)| < 1 (Assumption 4.1 (iv));
        sets the coefficient of the bump term p̂(t) = (v̂ − k b(e(0))) p(t)."""
        w = self.mc.omega
        e0 = (y_hist_minus_omega - float(self.ctrl.yref(-w))) / float(self.ctrl.psi(-w))
        if not abs(e0) < 1.0:
            raise FunnelAssumptionError(f"Assumption 4.1 (iv) fails: |e(0)| = {abs(e0):.6g} >= 1 "
                                  f"(y(-ω) - y_ref(-ω) outside ±ψ(-ω))")
        self.p_hat_coef = self.v_hat - barrier(e0, self.k)
        return e0

    def check_history(self, y_hist: Callable, n: int = 401) -> None:
        """Assumption 4.1 (iv): |y_hist(t) − y_ref(t)| < ψ(t) on [−ω, 0]."""
        t = np.linspace(-self.mc.omega, 0.0, n)
        yh = np.asarray([float(y_hist(s)) for s in t])
        r = np.abs(yh - self.ctrl.yref(t)) / self.ctrl.psi(t)
        if np.any(r >= 1.0):
            i = int(np.argmax(r))
            raise FunnelAssumptionError(f"Assumption 4.1 (iv) fails: |y_hist - y_ref|/ψ = {r[i]:.4g} >= 1 at "
                                  f"t = {t[i]:.4g} (the initial history leaves the funnel)")

    def p_hat(self, t: float) -> float:
        return self.p_hat_coef * float(self.ctrl.bump(t))

    # -- one controller update ------------------------------------------------------------------
    def implicit_update(self, t: float, h: float, Y: float, I_prev: float, v_2w: float,
                        e_guess: float = 0.0, psi: float | None = None, P: float | None = None
                        ) -> tuple[float, float, float]:
        """Oracle update at t_k = t: Y = y(t−ω) − y_ref(t−ω), I_prev = I_{k−1}, v_2w = v(t−2ω).
        Returns (e_k, v_k, I_k) with e_k = J_{λB}(R_k/ψ_k) the resolvent of
        :class:`monotone.FunnelBarrier` (k), λ = hβ/((1+hα)ψ_k), so |e_k| < 1.  ``psi`` = ψ(t−ω) and
        ``P`` = p̂(t) when the caller has them (the closed loop evaluates them on the whole grid once)."""
        a, b, k = self.alpha, self.beta, self.k
        if P is None:
            P = self.p_hat(t)
        if psi is None:
            psi = float(self.ctrl.psi(t - self.mc.omega))
        R = Y + (I_prev - h * b * (P - v_2w)) / (1.0 + h * a)
        # e = J_{λB}(R/ψ), B = monotone.FunnelBarrier(k), λ = hβ/((1+hα)ψ): the law's float resolvent
        # (FunnelBarrier.scalar_resolver is barrier_equation with ψ = 1, μ = λk), here with ψ and μ
        # as they come (no division by ψ: the same iterates as before)
        e = self._solve(t, psi, h * b * k / (1.0 + h * a), R, e_guess)
        self._check_edge(t, e)
        v = barrier(e, k) + P
        I = (I_prev - h * b * (v - v_2w)) / (1.0 + h * a)
        return e, v, I

    def explicit_update(self, t: float, h: float, Y: float, I_prev: float, v_prev: float,
                        v_2w_prev: float) -> tuple[float, float, float]:
        """Explicit comparison: I_k = I_{k−1} + h(−αI_{k−1} − β(v_{k−1} − v(t_{k−1}−2ω))),
        e_k = (Y + I_k)/ψ, v_k = k b(e_k) + p̂.  Raises FunnelViolation when |e_k| ≥ 1."""
        I = I_prev + h * (-self.alpha * I_prev - self.beta * (v_prev - v_2w_prev))
        psi = float(self.ctrl.psi(t - self.mc.omega))
        e = (Y + I) / psi
        if not abs(e) < 1.0 - FUNNEL_EDGE:
            raise FunnelViolation(f"explicit update left the funnel at t = {t:.6g}: |e| = {abs(e):.6g} >= 1 "
                                  f"(use update='implicit')")
        v = barrier(e, self.k) + self.p_hat(t)
        return e, v, I

    def measured_update(self, t: float, h: float, z0: float, s: float, zu_2w: float, I_prev: float,
                        v_2w: float, e_guess: float = 0.0) -> tuple[float, float, float, float]:
        """Measured update with the top velocity modelled as z_k = z0 + s v_k (affine in v_k).

        Reconstruction ŷ = ½(z_k + q u_k + zu_2w), u_k = κ z_k + v_k,
        zu_2w = z(t−2ω) − q u(t−2ω).  Returns (e_k, v_k, I_k, ŷ_k).  The scalar equation is
        the §4 equation F_t(e) = R(t) together with the implicit I update and the dependence of
        z_k on v_k, solved by the safeguarded Newton method of :func:`solve_error_equation`.
        """
        a, b, k = self.alpha, self.beta, self.k
        kap, q = self.kappa, self.q
        P = self.p_hat(t)
        psi = float(self.ctrl.psi(t - self.mc.omega))
        yr = float(self.ctrl.yref(t - self.mc.omega))
        # ŷ(v) = y0 + m v
        m = 0.5 * ((1.0 + q * kap) * s + q)
        y0 = 0.5 * ((1.0 + q * kap) * z0 + zu_2w)
        # ψe = y0 + m(kb + P) − yr + (I_prev − hb(kb + P − v_2w))/(1+ha)
        mu = k * (h * b / (1.0 + h * a) - m)
        R = y0 + m * P - yr + (I_prev - h * b * (P - v_2w)) / (1.0 + h * a)
        e = self._solve(t, psi, mu, R, e_guess)
        self._check_edge(t, e)
        v = barrier(e, k) + P
        I = (I_prev - h * b * (v - v_2w)) / (1.0 + h * a)
        return e, v, I, y0 + m * v

    @staticmethod
    def _solve(t: float, psi: float, mu: float, R: float, e_guess: float) -> float:
        """e of ψe + μe/(1−e²) = R (:func:`solve_error_equation`, compiled); a root not found is a
        ConvergenceError (a SolverFailure: the closed loop returns the run up to it) naming t."""
        try:
            return solve_error_equation(psi, mu, R, e_guess)[0]
        except ConvergenceError as exc:
            raise ConvergenceError(f"funnel update at t = {t:.6g}: {exc}") from None

    def _check_edge(self, t: float, e: float) -> None:
        if not abs(e) < 1.0 - FUNNEL_EDGE:
            raise FunnelViolation(f"funnel infeasible at t = {t:.6g}: |e| = {abs(e):.16g} is within "
                                  f"{FUNNEL_EDGE:g} of 1, so v = k e/(1-e²) blows up")

    def summary(self) -> dict:
        """Resolved parameters as plain data."""
        return {"k": self.k, "alpha": self.alpha, "beta": self.beta, "alpha_theorem": self.alpha_theorem,
                "beta_theorem": self.beta_theorem, "v_hat": self.v_hat, "kappa": self.kappa, "q": self.q,
                "gains": self.ctrl.gains, "mode": self.ctrl.mode, "update": self.ctrl.update,
                "bump": self.ctrl.bump_name, "shaping_time": self.ctrl.shaping_time, "psi": repr(self.ctrl.psi),
                "psi_inf": self.psi_inf, "psi_sup": self.psi_sup, "measured_threshold": self.threshold,
                "measured_error_bound": self.error_bound, "omega": self.mc.omega, "notes": list(self.notes)}


# ----------------------------------------------------------------------------------------------
# the (FC) update per step of the closed loop (4.3)
# ----------------------------------------------------------------------------------------------
class _Delayed:
    """Grid values a[0..n] with history for t < 0; lookup at t by index shift or interpolation."""

    def __init__(self, n: int, h: float, hist: Callable[[float], float]):
        self.a = np.zeros(n + 1)
        self.h = h
        self.hist = hist

    def plan(self, s: np.ndarray) -> None:
        """Fix the lookups of :meth:`lag`: lag(k) = at(s[k], k) for the grid's sample k (one delay, e.g.
        s = t − ω), the index and weight computed here for all k at once by the float operations of
        :meth:`at` (so the same values); a lookup into the future is refused here (RuntimeError)."""
        s = np.asarray(s, float)
        x = np.maximum(s, 0.0) / self.h
        j = np.floor(x + 1e-9).astype(np.int64)
        f = x - j
        hist = s < -1e-12 * self.h
        k = np.arange(s.size)
        if np.any(~hist & (j + (f > 1e-9) >= k)):
            raise RuntimeError("delayed lookup into the future")  # guarded by h <= ω
        self._s, self._j, self._f, self._hist = s.tolist(), j.tolist(), f.tolist(), hist.tolist()

    def lag(self, k: int) -> float:
        """The value at s[k] of :meth:`plan` (history before 0, a grid value, or linear interpolation)."""
        if self._hist[k]:
            return float(self.hist(self._s[k]))
        j, f = self._j[k], self._f[k]
        if f <= 1e-9:
            return float(self.a[j])
        return float((1 - f) * self.a[j] + f * self.a[j + 1])

    def lags(self) -> np.ndarray:
        """[lag(k) for every k] of the recorded grid values at once (the same values)."""
        j, f = np.asarray(self._j), np.asarray(self._f)
        a = self.a
        jp = np.minimum(j + 1, a.size - 1)
        out = np.where(f <= 1e-9, a[j], (1 - f) * a[j] + f * a[jp])
        for k in np.flatnonzero(self._hist).tolist():
            out[k] = float(self.hist(self._s[k]))
        return out

    def at(self, s: float, k_now: int) -> float:
        if s < -1e-12 * self.h:
            return float(self.hist(s))
        x = max(s, 0.0) / self.h
        j = int(math.floor(x + 1e-9))
        f = x - j
        if f <= 1e-9:
            if j >= k_now:
                raise RuntimeError("delayed lookup into the future")  # guarded by h <= ω
            return float(self.a[j])
        if j + 1 >= k_now:
            raise RuntimeError("delayed lookup into the future")
        return float((1 - f) * self.a[j] + f * self.a[j + 1])


def _zu_history(model, bound: BoundFunnel) -> Callable[[float], float]:
    """z − q u on t < 0 consistent with the initial data: the invariant w−₀(−cs) = v₀ − cτ₀ leaving
    the top (scaled for the paper's q)."""
    mc = bound.mc
    c, ell, scale = mc.c, mc.length, bound.q * mc.G / mc.c
    v0, tau0 = model.initial_velocity, model.initial_strain

    def zu(s: float) -> float:
        x = np.array([min(ell, max(0.0, -c * s))])
        return float(v0(x)[0] - c * tau0(x)[0]) * scale
    return zu


class FunnelLaw(ControlLaw):
    """The funnel controller (FC) (4.1) as a :class:`drill.control.protocol.ControlLaw`: the plant's
    impedance κ (G/c dimensional, 1/c paper), the implicit update of :class:`BoundFunnel` (oracle:
    from the true y(t_k − ω), ``needs_bit_speed``; measured: from z_k = z0 + s v_k, the plant's
    :meth:`~drill.numerics.plant.Plant.top_response`, and the controller's own past inputs), the
    measured-mode funnel check on the true w in :meth:`monitor`."""

    #: its per-step state: I, e, w, ψ, y_ref, ŷ, R and the three delayed grids' values (10 floats as
    #: numpy, 80 B), and the planned lookups (:meth:`_Delayed.plan`, Python lists for the step loop's
    #: speed: per delay s, j, f as float/int objects, 32 B each, and a bool, 8 B; p̂ and ψ, 32 B each):
    #: 80 + 3·104 + 64 = 456 B; 5.8 MB traced at 10 000 steps, 1000 layered cells (of which
    #: 2 MB the cells' BYTES_PER_CELL and 2 MB the plant's record)
    bytes_per_step = 480.0

    def __init__(self, model, bound: BoundFunnel):
        self.model, self.bound = model, bound
        self.kappa = bound.kappa
        self.needs_bit_speed = bound.ctrl.mode == "oracle"

    def time_grid(self, T: float, dt: float) -> TimeGrid:
        return self.bound.ctrl.time_grid(self.bound.omega, T, dt)

    def diverged(self, t: float) -> Exception:
        return FunnelViolation(f"closed loop diverged at t = {t:.6g} (non-finite bit velocity)")

    def prepare(self, grid: TimeGrid) -> float:
        self.grid = grid
        return self.kappa

    def start(self, plant: Plant, y_hist: Callable) -> float:
        bound, ctrl = self.bound, self.bound.ctrl
        om = bound.omega
        n, h, t = self.grid.n, self.grid.h, self.grid.t
        bound.check_history(y_hist)
        self.y_hist = y_hist
        self.Yd = _Delayed(n, h, y_hist)                               # y on the grid
        self.Vd = _Delayed(n, h, lambda s: bound.v_hat)                 # v on the grid, v̂ before 0
        self.ZUd = _Delayed(n, h, _zu_history(self.model, bound))       # z − q u on the grid
        self.I, self.e, self.w = np.zeros(n + 1), np.zeros(n + 1), np.zeros(n + 1)
        self.psi = np.asarray(ctrl.psi(t - om), float)
        self.yref_d = np.asarray(ctrl.yref(t - om), float)
        self.yhat = np.full(n + 1, np.nan)
        self.R_paper = np.full(n + 1, np.nan)
        self.hb = h * bound.beta / (1.0 + h * bound.alpha)
        self.e[0] = bound.start(float(y_hist(-om)))
        self.Vd.a[0] = barrier(self.e[0], bound.k) + bound.p_hat(0.0)
        # the delayed lookups y(t_k − ω), v(t_k − 2ω), (z − q u)(t_k − 2ω) and p̂(t_k) fixed for the grid once
        self.Yd.plan(t - om)
        self.Vd.plan(t - 2 * om)
        self.ZUd.plan(t - 2 * om)
        self.P_hat = (bound.p_hat_coef * np.broadcast_to(np.asarray(ctrl.bump(t), float), t.shape)).tolist()
        self._psi = self.psi.tolist()
        self.w[0] = float(y_hist(-om)) - self.yref_d[0]
        self._pending = None
        return float(self.Vd.a[0])

    def input(self, k: int, tk: float, plant: Plant) -> float:
        bound, ctrl = self.bound, self.bound.ctrl
        om, h, t = bound.omega, self.grid.h, self.grid.t
        mode, update = ctrl.mode, ctrl.update
        I, e = self.I, self.e
        Yd, Vd, ZUd = self.Yd, self.Vd, self.ZUd
        y_del = Yd.lag(k) if self.needs_bit_speed else math.nan
        v_2w = Vd.lag(k)
        zu_2w = None
        if update == "explicit":
            v_2w_prev = Vd.at(t[k - 1] - 2 * om, k)
            ek, vk, Ik = bound.explicit_update(tk, h, y_del - self.yref_d[k], I[k - 1], Vd.a[k - 1], v_2w_prev)
        elif mode == "oracle":
            ek, vk, Ik = bound.implicit_update(tk, h, y_del - self.yref_d[k], I[k - 1], v_2w, e[k - 1],
                                               self._psi[k], self.P_hat[k])
        else:
            zu_2w = ZUd.lag(k)
            if tk - om < -1e-12 * h:
                # y(t−ω) is still history (Assumption 4.1 (iv)): known to the controller
                y_del = float(self.y_hist(tk - om))
                ek, vk, Ik = bound.implicit_update(tk, h, y_del - self.yref_d[k], I[k - 1], v_2w, e[k - 1])
                self.yhat[k] = y_del
            else:
                z0, slope = plant.top_response(k)         # z_k = z0 + slope v_k, exactly
                ek, vk, Ik, self.yhat[k] = bound.measured_update(tk, h, z0, slope, zu_2w, I[k - 1], v_2w,
                                                                 e[k - 1])
        e[k], I[k], Vd.a[k] = ek, Ik, vk
        self._pending = zu_2w
        return vk

    def observe(self, k: int, y, z: float, u: float) -> None:
        if k == 0:
            self.z0_, self.u0_ = z, u
            self.ZUd.a[0] = z - self.bound.q * u
            if y is not None:
                self.Yd.a[0] = y
            return
        bound, ctrl = self.bound, self.bound.ctrl
        if y is not None:
            self.Yd.a[k] = y
        self.ZUd.a[k] = z - bound.q * u
        tk, h = self.grid.t[k], self.grid.h
        if ctrl.mode == "measured" and ctrl.update != "explicit" and tk - bound.omega >= -1e-12 * h:
            # right-hand side of the §4 equation F_t(e) = R(t), z_k taken as measured data
            P = bound.p_hat(tk)
            self.R_paper[k] = (0.5 * ((1.0 + bound.q * bound.kappa) * z + bound.q * P + self._pending)
                               - self.yref_d[k] + (self.I[k - 1] - h * bound.beta * (P - self.Vd.lag(k)))
                               / (1.0 + h * bound.alpha))

    def monitor(self, k: int, tk: float, y: float) -> None:
        """The true corrected error w_k = y(t_k − ω) − y_ref(t_k − ω) + I_k (the funnel's truth, from the
        recorded bit speed); in measured mode |w_k| < ψ(t_k − ω) is checked (FunnelViolation)."""
        if not self.needs_bit_speed:
            self.Yd.a[k] = y                   # recorded for the check, never read by the control
        y_del = self.Yd.lag(k)               # y(t_k − ω): a past value, or y_k itself when ω/h is not an integer
        self.w[k] = y_del - self.yref_d[k] + self.I[k]
        if self.bound.ctrl.mode == "measured" and not abs(self.w[k]) < self.psi[k]:
            raise FunnelViolation(f"measured mode: the true corrected error left the funnel at t = {tk:.6g}: "
                                  f"|w| = {abs(self.w[k]):.6g} >= ψ(t-ω) = {self.psi[k]:.6g} (reconstruction "
                                  f"defect from F_d; increase k, bound {self.bound.error_bound:.3g})")

    def partial(self, m: int, t, y, z, u) -> SimulationResult:
        res = SimulationResult(t=t[:m], y=y[:m].copy(), z=z[:m].copy(), u=u[:m].copy(), e=self.e[:m].copy(),
                               w=self.w[:m].copy(), psi=self.psi[:m], v=self.Vd.a[:m].copy(), I=self.I[:m].copy())
        res.diagnostics = {"yref": np.asarray(self.bound.ctrl.yref(t[:m]), float) * np.ones(m)}
        return res

    def result(self, t, y, z, u) -> SimulationResult:
        bound, ctrl = self.bound, self.bound.ctrl
        n = t.size - 1
        self.Yd.a[:] = y
        res = SimulationResult(t=t, y=y.copy(), z=z, u=u, e=self.e, w=self.w, psi=self.psi, v=self.Vd.a.copy(),
                               I=self.I)
        diag = {"y_delayed": self.Yd.lags(),
                "yref": np.asarray(ctrl.yref(t), float) * np.ones_like(t)}
        if ctrl.mode == "measured":
            diag["y_reconstructed"] = self.yhat
            diag["reconstruction_defect"] = diag["y_delayed"] - self.yhat
            diag["R_paper"] = self.R_paper
            diag["mu_paper"] = -bound.k * (0.5 * bound.q - self.hb)
        res.diagnostics = diag
        return res

    def summary(self) -> dict:
        return self.bound.summary()
