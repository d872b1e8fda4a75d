"""The drill-string model (1.1) / first-order form (3.2), with Assumption 3.1 validated.

    ρ(ξ) φ_tt ∈ (G(ξ) φ_ξ)_ξ − F_d(ξ, φ_t),        0 < ξ < ℓ,
    J φ_tt(ℓ) ∈ −Γ G(ℓ) φ_ξ(ℓ) − F_e(φ_t(ℓ)),
    G(0) φ_ξ(0) = u,   y = φ_t(ℓ),   z = φ_t(0).

State (3.2): strain τ = φ_ξ, momentum density L = ρ φ_t, bit momentum L_b = J φ_t(ℓ), in the
space X = L² × L² × R with the energy norm (3.3)
    ‖(τ, L, L_b)‖² = ∫ G τ² + ρ⁻¹ L² dξ + (JΓ)⁻¹ L_b².

Friction laws are monotone *increasing* relations (they oppose motion through the minus sign);
a negative top torque spins the bit positively.  Non-monotone bit laws (the paper's §5 law, a
Stribeck law) are accepted with their monotonicity defect γ (F_e + γI monotone) recorded in
:attr:`DrillString.bit_gamma`; the time stepper then enforces the step-size condition under
which the implicit step stays uniquely solvable.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Callable, Sequence, Union

import numpy as np

from monotone import ScalarLaw
from monotone.numbers import is_real_number, real_array, real_number
from monotone.laws.scalar import proven_monotone

__all__ = ["DrillString", "Section"]

Profile = Union[float, Callable[[np.ndarray], np.ndarray]]

#: scalar parameters (ℓ, ρ, G, J, Γ, section data; the friction laws' scales, drill.model.friction)
#: must lie in [SCALE_MIN, SCALE_MAX]: products of up to six of them (energies, the step matrix; ε²,
#: (v² + ε²)^{3/2}) then stay finite and normal in double precision.  The one home of the range.
SCALE_MIN, SCALE_MAX = 1e-50, 1e50
#: the implicit step matrix M + h²K (and its bit row) is rejected when the stiffness-to-mass ratio
#: exceeds this: its condition number is about that ratio, and near 1/eps Cholesky breaks down
STEP_RATIO_MAX = 1e12


@dataclass(frozen=True)
class Section:
    """A piece of the string with constant density and shear modulus (drill pipe, collars)."""

    length: float
    density: float
    shear_modulus: float


def _law_gamma(law) -> float:
    return float(getattr(law, "gamma", 0.0))


def _law_monotone(law) -> bool:
    return bool(getattr(law, "monotone", True))


def _sampled_monotone(law, name: str, scale: float = 1.0, gamma: float = 0.0) -> None:
    """Spot check of monotonicity of F + γI on a sample: sup F(v_i) + γv_i <= inf F(v_{i+1}) + γv_{i+1}
    for v_i < v_{i+1} (γ = 0: F itself)."""
    v = np.concatenate([-np.logspace(3, -9, 121), [0.0], np.logspace(-9, 3, 121)]) * scale
    lo, hi = law.bounds(v)
    lo, hi = np.asarray(lo) + gamma * v, np.asarray(hi) + gamma * v
    ok = ~np.isnan(lo)
    lo, hi, vv = lo[ok], hi[ok], v[ok]
    tol = 1e-12 * (1.0 + np.abs(hi[:-1]))
    bad = np.flatnonzero(hi[:-1] > lo[1:] + tol)
    if bad.size:
        i = bad[0]
        if gamma > 0:
            raise ValueError(f"{name}: F + gamma*I must be maximal monotone (gamma={gamma:g}, the law's "
                             f"monotonicity defect): F({vv[i]:.3g}) + gamma*v ∋ {hi[i]:.6g} > {lo[i + 1]:.6g} ∈ "
                             f"F({vv[i + 1]:.3g}) + gamma*v; the law's gamma is too small")
        raise ValueError(f"{name} must be maximal monotone (Assumption 3.1): F({vv[i]:.3g}) ∋ {hi[i]:.6g} > "
                         f"{lo[i + 1]:.6g} ∈ F({vv[i + 1]:.3g}); for a non-monotone law set "
                         f"monotone=False and gamma (F + gamma*I monotone)")


class DrillString:
    """The drill string (1.1) with parameters validated against Assumption 3.1.

    Parameters
    ----------
    length: ℓ > 0.
    density, shear_modulus: ρ(ξ), G(ξ): floats or vectorised callables of ξ ∈ [0, ℓ]; must be
        finite and bounded away from 0 (Assumption 3.1 (a)).  Piecewise constant strings: use
        :meth:`from_sections`.
    bit_inertia: J > 0;  Gamma: Γ > 0 (Assumption 3.1 (c)).
    bit_friction: F_e, a :class:`monotone.ScalarLaw` with 0 ∈ int dom F_e, maximal monotone
        (Assumption 3.1 (d)), or a law with ``monotone = False`` and defect ``gamma``.
    distributed_friction: F_d: None, a ScalarLaw with dom = R, or a callable ξ ↦ ScalarLaw
        (position-dependent Nemytskii relation (3.1), Assumption 3.1 (b)); maximal monotone, or
        (beyond the paper's Assumption 3.1 (b)(ii)) a law with ``monotone = False`` and a finite
        defect ``gamma`` (F_d(ξ, ·) + γ(ξ)I maximal monotone, e.g. a Stribeck law along the string):
        the time stepper then enforces the step condition dt·γ(ξ_j) < ρ(ξ_j) at every node (see
        :class:`drill.numerics.stepper.StepFactor`).
    initial_strain, initial_velocity: τ0 = φ0', v0 (floats or callables of ξ; default 0).
    initial_bit_velocity: y(0) (default v0(ℓ)).
    top_inertia: J_t >= 0, a lumped top-drive rotor at ξ = 0 (J_t z' = G φ_ξ(0⁺) − u, u the applied
        top traction; the motor torque is −u); 0 (default) is the paper's model (1.1) exactly.  On the
        staggered grid it is added to the mass of node 0 (the step stays the resolvent of a maximal
        monotone operator; ½ J_t z² is part of the stored energy); PDE plant only.
    """

    def __init__(self, length: float, density: Profile, shear_modulus: Profile, bit_inertia: float,
                 Gamma: float, bit_friction, distributed_friction=None, initial_strain: Profile | None = None,
                 initial_velocity: Profile | None = None, initial_bit_velocity: float | None = None,
                 top_inertia: float = 0.0, _sections: Sequence[Section] | None = None):
        self.length = _positive("length", length, "ℓ > 0")
        self.bit_inertia = _positive("bit_inertia", bit_inertia, "J > 0 (Assumption 3.1 (c))")
        self.Gamma = _positive("Gamma", Gamma, "Γ > 0 (Assumption 3.1 (c))")
        self.top_inertia = 0.0 if is_real_number(top_inertia) and top_inertia == 0 else _positive("top_inertia", top_inertia,
                                                                  "J_t >= 0 (a top-drive rotor; 0: none)")
        self.sections = tuple(_sections) if _sections is not None else None
        self._rho, self._rho_const = _profile("density", density, self.length, "ρ")
        self._G, self._G_const = _profile("shear_modulus", shear_modulus, self.length, "G")

        # -- bit friction (Assumption 3.1 (d)) -------------------------------------------------
        if not isinstance(bit_friction, ScalarLaw):
            raise ValueError("bit_friction must be a monotone.ScalarLaw (e.g. drill.model.friction.Coulomb), got "
                             f"{type(bit_friction).__name__}")
        for v in (0.0, -1e-6, 1e-6):
            if not bit_friction.in_domain(v):
                raise ValueError("bit_friction must satisfy 0 ∈ int dom F_e (Assumption 3.1 (d)); "
                                 f"{v} is not in its domain")
        if _law_monotone(bit_friction):
            _sampled_monotone(bit_friction, "bit_friction")
        else:
            g = _law_gamma(bit_friction)
            if not np.isfinite(g) or g < 0:
                raise ValueError(f"bit_friction: a non-monotone law needs a finite gamma >= 0, got {g}")
        self.bit_friction = bit_friction

        # -- distributed friction (Assumption 3.1 (b)) -----------------------------------------
        if distributed_friction is not None and not (isinstance(distributed_friction, ScalarLaw)
                                                     or callable(distributed_friction)):
            raise ValueError("distributed_friction must be None, a monotone.ScalarLaw or a callable ξ -> "
                             f"ScalarLaw, got {type(distributed_friction).__name__}")
        self.distributed_friction = distributed_friction
        self._fd_checked: dict[int, ScalarLaw] = {}
        if distributed_friction is not None:
            # probes; the grid asks for the law at every node, each answer is checked there too
            for xi in np.linspace(0.0, self.length, 65):
                self.distributed_friction_at(float(xi))

        # -- initial data ------------------------------------------------------------------------
        self._tau0 = _data("initial_strain", initial_strain, self.length)
        self._v0 = _data("initial_velocity", initial_velocity, self.length)
        if initial_bit_velocity is None:
            yb = float(self._v0(np.array([self.length]))[0])
        else:
            yb = real_number("initial_bit_velocity", initial_bit_velocity)
        self.initial_bit_velocity = yb
        if not bit_friction.in_domain(yb):
            raise ValueError(f"initial_bit_velocity must lie in dom F_e (Thm 3.4), got {yb}")

    # -- constructors ---------------------------------------------------------------------------
    @classmethod
    def from_sections(cls, sections: Sequence[Section], bit_inertia: float, Gamma: float, bit_friction,
                      **kwargs) -> "DrillString":
        """A piecewise-constant string: sections listed from the top (ξ = 0) down to the bit."""
        if not sections:
            raise ValueError("sections must be a non-empty list of Section")
        secs = []
        for i, s in enumerate(sections):
            if not isinstance(s, Section):
                s = Section(*s)
            _positive(f"sections[{i}].length", s.length, "length > 0")
            _positive(f"sections[{i}].density", s.density, "ρ > 0 (Assumption 3.1 (a))")
            _positive(f"sections[{i}].shear_modulus", s.shear_modulus, "G > 0 (Assumption 3.1 (a))")
            secs.append(Section(float(s.length), float(s.density), float(s.shear_modulus)))
        bps = np.concatenate([[0.0], np.cumsum([s.length for s in secs])])
        rho_v = np.array([s.density for s in secs])
        G_v = np.array([s.shear_modulus for s in secs])

        def piece(values):
            def f(xi):
                xi = np.asarray(xi, float)
                idx = np.clip(np.searchsorted(bps, xi, side="right") - 1, 0, len(secs) - 1)
                return values[idx]
            return f

        rho = float(rho_v[0]) if np.all(rho_v == rho_v[0]) else piece(rho_v)
        G = float(G_v[0]) if np.all(G_v == G_v[0]) else piece(G_v)
        return cls(float(bps[-1]), rho, G, bit_inertia, Gamma, bit_friction, _sections=secs, **kwargs)

    # -- coefficients -----------------------------------------------------------------------------
    def density(self, xi) -> np.ndarray:
        """ρ(ξ), vectorised."""
        return self._rho(np.asarray(xi, float))

    def shear_modulus(self, xi) -> np.ndarray:
        """G(ξ), vectorised."""
        return self._G(np.asarray(xi, float))

    @property
    def is_uniform(self) -> bool:
        """Constant ρ and G (the case of Thm 3.5 and §4)."""
        return self._rho_const is not None and self._G_const is not None

    def _uniform(self, what: str) -> tuple[float, float]:
        if not self.is_uniform:
            raise ValueError(f"{what} is defined for constant density and shear_modulus only (Thm 3.5); "
                             "this string is not uniform")
        return self._rho_const, self._G_const

    @property
    def wave_speed(self) -> float:
        """c = sqrt(G/ρ) (uniform strings)."""
        rho, G = self._uniform("wave_speed")
        return float(np.sqrt(G / rho))

    @property
    def delay(self) -> float:
        """ω = ℓ/c, the travel time of a wave along the string."""
        return self.length / self.wave_speed

    @property
    def impedance(self) -> float:
        """G/c = sqrt(Gρ): the top feedback gain that makes the top boundary non-reflecting."""
        rho, G = self._uniform("impedance")
        return float(np.sqrt(G * rho))

    @property
    def bit_gamma(self) -> float:
        """Monotonicity defect γ of F_e (F_e + γI monotone); 0 for monotone laws."""
        return _law_gamma(self.bit_friction) if not _law_monotone(self.bit_friction) else 0.0

    @property
    def breakpoints(self) -> np.ndarray:
        """Section boundaries 0 = b_0 < … < b_m = ℓ (just [0, ℓ] for non-sectioned strings)."""
        if self.sections is None:
            return np.array([0.0, self.length])
        return np.concatenate([[0.0], np.cumsum([s.length for s in self.sections])])

    def distributed_friction_at(self, xi: float):
        """The law F_d(ξ, ·) at one position (None if there is no distributed friction), checked
        against Assumption 3.1 (b): a maximal monotone ScalarLaw with dom F_d(ξ, ·) = R.  A
        position-dependent law that is not a law (NaN, a number, an exception) at some ξ, i.e.
        ξ ↦ F_d(ξ, ·) not measurable there, raises a ValueError naming ξ."""
        fd = self.distributed_friction
        if fd is None:
            return None
        if isinstance(fd, ScalarLaw):
            law = fd
        elif callable(fd):
            try:
                law = fd(float(xi))
            except Exception as exc:  # noqa: BLE001 - report the user's callable failing
                raise ValueError(f"distributed_friction(ξ) must return a ScalarLaw for every ξ in [0, ℓ] "
                                 f"(Assumption 3.1 (b)); at ξ={float(xi):g} it raised "
                                 f"{type(exc).__name__}: {exc}") from None
            if law is None:
                return None
        else:
            raise ValueError("distributed_friction must be None, a ScalarLaw or a callable ξ -> ScalarLaw, "
                             f"got {type(fd).__name__}")
        if id(law) not in self._fd_checked:
            _check_distributed_law(law, float(xi))
            self._fd_checked[id(law)] = law  # keeps the law alive, so its id is not reused
        return law

    def distributed_friction_laws(self, xi) -> list:
        """The laws F_d(ξ_j, ·) at the positions ``xi`` (a list, None where there is none), each checked
        as by :meth:`distributed_friction_at`.  A callable with a vectorised face ``laws_at(xi)`` (e.g.
        :meth:`drill.model.wellbore.Wellbore.distributed_friction`) is asked once for all positions
        instead of once per position (a plant's set-up)."""
        fd = self.distributed_friction
        xs = np.asarray(xi, float).ravel()
        many = getattr(fd, "laws_at", None) if not isinstance(fd, ScalarLaw) else None
        if many is None:
            return [self.distributed_friction_at(float(x)) for x in xs]
        laws = list(many(xs))
        if len(laws) != xs.size:
            raise ValueError(f"distributed_friction.laws_at(xi) must return one law per position, got {len(laws)} "
                             f"for {xs.size}")
        for x, law in zip(xs.tolist(), laws):
            if law is not None and id(law) not in self._fd_checked:
                _check_distributed_law(law, x)
                self._fd_checked[id(law)] = law
        return laws

    # -- initial data -----------------------------------------------------------------------------
    def initial_strain(self, xi) -> np.ndarray:
        """τ0(ξ) = φ0'(ξ)."""
        return self._tau0(np.asarray(xi, float))

    def initial_velocity(self, xi) -> np.ndarray:
        """v0(ξ) = φ_t(ξ, 0)."""
        return self._v0(np.asarray(xi, float))

    def compatibility(self, u0: float, tol: float = 1e-12) -> dict:
        """Boundary compatibility conditions of Thm 3.4 (a) for a strong solution: (Gτ0)(0) = u(0)
        and (ρ⁻¹L0)(ℓ) = J⁻¹L_b0 (the W^{1,2} regularity of Gτ0, ρ⁻¹L0 is not checked).  Failing
        them is allowed (generalised solution, Thm 3.4 (b))."""
        top = float(self.shear_modulus(np.array([0.0]))[0] * self.initial_strain(np.array([0.0]))[0])
        vl = float(self.initial_velocity(np.array([self.length]))[0])
        return {"top_residual": top - float(u0), "bit_residual": vl - self.initial_bit_velocity,
                "strong": abs(top - float(u0)) <= tol and abs(vl - self.initial_bit_velocity) <= tol}

    def check_strong(self, torque, tol: float = 1e-9) -> None:
        """Raise a ValueError unless the data can give a strong solution (Thm 3.4 (a)): the
        compatibility conditions (Gτ0)(0) = u(0) and v0(ℓ) = y(0) (to ``tol``, relative to the
        size of the terms), and a top torque u ∈ W^{1,∞} where that is known (a
        :class:`drill.studies.config.Torque` reports it; a callable is trusted).  ``torque``: a number,
        a callable of t or None (zero).  Used by ``drill.simulate(..., require_strong=True)``."""
        tol = finite_number("tol", tol)
        if torque is None:
            u0 = 0.0
        elif callable(torque):
            try:
                u0 = finite_number("torque(0)", torque(0.0))
            except ValueError:
                raise
            except Exception as exc:  # noqa: BLE001 - report the user's callable failing
                raise ValueError(f"torque(0) could not be evaluated: {type(exc).__name__}: {exc}") from None
        else:
            u0 = finite_number("torque", torque, "None, a number or a callable of t")
        if getattr(torque, "lipschitz", True) is False:
            raise ValueError("require_strong: a strong solution (Thm 3.4 (a)) needs a torque u ∈ W^{1,∞} "
                             "(Lipschitz); this torque jumps")
        c = self.compatibility(u0)
        top = float(self.shear_modulus(np.array([0.0]))[0] * self.initial_strain(np.array([0.0]))[0])
        if abs(c["top_residual"]) > tol * (1.0 + abs(top) + abs(u0)):
            raise ValueError(f"require_strong: initial data incompatible with the torque, a strong solution "
                             f"(Thm 3.4 (a)) needs shear_modulus(0)*initial_strain(0) = torque(0), got "
                             f"G τ0(0) = {top:.6g} != u(0) = {u0:.6g}")
        vl = float(self.initial_velocity(np.array([self.length]))[0])
        if abs(c["bit_residual"]) > tol * (1.0 + abs(vl) + abs(self.initial_bit_velocity)):
            raise ValueError(f"require_strong: initial data incompatible at the bit, a strong solution "
                             f"(Thm 3.4 (a)) needs initial_velocity(ℓ) = initial_bit_velocity, got "
                             f"{vl:.6g} != {self.initial_bit_velocity:.6g}")

    def check_step(self, dt: float, cells: int) -> None:
        """Raise a ValueError naming dt and cells when the implicit step (2.2) on ``cells`` cells
        with step ``dt`` is numerically singular: the ratios (c·dt/Δξ)² of stiffness to mass in
        the string and dt²GΓ/(J_h Δξ) at the bit (J_h = J + Γ ρ Δξ/2, the lumped bit mass) bound
        the condition number of the step matrix and must stay below ``STEP_RATIO_MAX`` = 1e12
        (no stability condition -- the scheme is unconditionally stable -- but a rounding one)."""
        h = finite_number("dt", dt)
        if h <= 0:
            raise ValueError(f"dt must be finite and > 0, got {dt!r}")
        try:
            N = int(cells)
        except (TypeError, ValueError, OverflowError):
            raise ValueError(f"cells must be an integer >= 1, got {cells!r}") from None
        if _not_a_number(cells) or N != cells or N < 1:
            raise ValueError(f"cells must be an integer >= 1, got {cells!r}")
        cells = N
        xi = np.linspace(0.0, self.length, 257)
        rho, G = self.density(xi), self.shear_modulus(xi)
        dxi = self.length / int(cells)
        if self.sections is not None:  # each section gets at least one cell
            dxi = min(dxi, min(s.length for s in self.sections))
        r_string = float(np.max(G / rho)) * (h / dxi) ** 2
        Jh = self.bit_inertia + self.Gamma * float(rho[-1]) * dxi / 2
        r_bit = h * h * float(G[-1]) * self.Gamma / (Jh * dxi)
        if not (r_string <= STEP_RATIO_MAX and r_bit <= STEP_RATIO_MAX):
            raise ValueError(f"dt={h:g} with cells={cells} makes the implicit step numerically singular: "
                             f"(c·dt/Δξ)² = {r_string:.3g} (string), dt²GΓ/(J_h Δξ) = {r_bit:.3g} (bit) must be "
                             f"<= {STEP_RATIO_MAX:g}; reduce dt or cells (or rescale the parameters)")

    # -- energy -----------------------------------------------------------------------------------
    def energy_norm(self, tau, L, Lb: float, xi) -> float:
        """The norm (3.3) of (τ, L, L_b), τ and L given as samples at the points ``xi`` (or as
        callables), integrated by the trapezoidal rule."""
        xi = np.asarray(xi, float)
        if xi.ndim != 1 or xi.size < 2 or np.any(np.diff(xi) <= 0):
            raise ValueError("xi must be an increasing 1-D array of at least 2 points")
        tau = tau(xi) if callable(tau) else np.asarray(tau, float)
        L = L(xi) if callable(L) else np.asarray(L, float)
        if tau.shape != xi.shape or L.shape != xi.shape:
            raise ValueError("tau and L must be sampled at xi (same shape)")
        f = self.shear_modulus(xi) * tau ** 2 + L ** 2 / self.density(xi)
        integral = float(np.sum(0.5 * (f[1:] + f[:-1]) * np.diff(xi)))
        return float(np.sqrt(integral + float(Lb) ** 2 / (self.bit_inertia * self.Gamma)))

    def parameters(self) -> dict:
        """Plain-data description (for SimulationResult.params)."""
        d = {"length": self.length, "bit_inertia": self.bit_inertia, "Gamma": self.Gamma,
             "density": self._rho_const if self._rho_const is not None else "variable",
             "shear_modulus": self._G_const if self._G_const is not None else "variable",
             "bit_friction": repr(self.bit_friction), "bit_gamma": self.bit_gamma,
             "distributed_friction": repr(self.distributed_friction)}
        if self.top_inertia:
            d["top_inertia"] = self.top_inertia
        if self.sections is not None:
            d["sections"] = [[s.length, s.density, s.shear_modulus] for s in self.sections]
        return d

    def __repr__(self) -> str:
        return (f"DrillString(length={self.length}, density={self._rho_const or 'variable'}, "
                f"shear_modulus={self._G_const or 'variable'}, bit_inertia={self.bit_inertia}, "
                f"Gamma={self.Gamma}, bit_friction={self.bit_friction!r})")


def _not_a_number(value) -> bool:
    """Anything but a real number (monotone.numbers, the one home of number validation): strings,
    bytes and bools convert with float() but are not numbers the user meant; complex numbers
    would lose their imaginary part."""
    return not is_real_number(value)


def _check_distributed_law(law, xi: float) -> None:
    """Assumption 3.1 (b) for the law F_d(ξ, ·) at one ξ."""
    if not isinstance(law, ScalarLaw):
        raise ValueError("distributed_friction must be a monotone.ScalarLaw or a callable ξ -> ScalarLaw "
                         f"(Assumption 3.1 (b), measurable in ξ); got {law!r} ({type(law).__name__}) at ξ={xi:g}")
    gamma = 0.0
    if not _law_monotone(law):
        # beyond Assumption 3.1 (b)(ii): F + γI maximal monotone with a finite defect γ >= 0
        try:
            gamma = _law_gamma(law)
        except (TypeError, ValueError):
            gamma = math.nan
        if not (math.isfinite(gamma) and gamma >= 0):
            raise ValueError("distributed_friction must be maximal monotone for a.e. ξ (Assumption 3.1 (b)(ii)), "
                             f"or a law with monotone=False and a finite gamma >= 0 (F + gamma*I monotone); "
                             f"the law at ξ={xi:g} has gamma={getattr(law, 'gamma', None)!r}")
    if proven_monotone(law) and law.full_domain:   # its constructor proved both (monotone.laws.scalar.proven_monotone)
        return
    for v in (-1e6, -1.0, 0.0, 1.0, 1e6):
        try:
            ok = law.in_domain(v)
        except ValueError as exc:
            raise ValueError(f"distributed_friction at ξ={xi:g} cannot be evaluated at v={v:g}: {exc}") from None
        if not ok:
            raise ValueError("distributed_friction must be everywhere defined, dom F_d(ξ,·) = R "
                             f"(Assumption 3.1 (b)(i)); v={v:g} is outside at ξ={xi:g}")
    try:
        _sampled_monotone(law, "distributed_friction", gamma=gamma)
    except ValueError as exc:
        raise ValueError(f"{exc} (the law at ξ={xi:g})") from None


def _positive(name: str, value, cond: str) -> float:
    try:
        if _not_a_number(value):
            raise TypeError
        v = float(value)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be a number with {cond}, got {value!r}") from None
    if not np.isfinite(v) or v <= 0:
        raise ValueError(f"{name} must satisfy {cond} and be finite, got {value!r}")
    if not SCALE_MIN <= v <= SCALE_MAX:
        raise ValueError(f"{name} must satisfy {cond} and lie in [{SCALE_MIN:g}, {SCALE_MAX:g}] (the range in "
                         f"which the products of the scheme, ρG, G/ρ, JΓ, h²G/ρ, stay finite), got {value!r}")
    return v


def _profile(name: str, p, length: float, sym: str):
    """Validate a coefficient profile; returns (vectorised callable, constant value or None)."""
    cond = f"{sym}(ξ) > 0 bounded away from 0 and ∞, {sym}, 1/{sym} ∈ L∞ (Assumption 3.1 (a))"
    if callable(p):
        xi = np.linspace(0.0, length, 2001)
        try:
            vals = np.asarray(p(xi))
        except Exception as exc:  # noqa: BLE001 - report the user's callable failing
            raise ValueError(f"{name} must be a vectorised callable of ξ: {exc}") from None
        vals = real_array(f"{name}(ξ)", vals)
        if vals.shape == ():
            vals = np.full_like(xi, float(vals))
        if vals.shape != xi.shape:
            raise ValueError(f"{name}(ξ) must return an array of the shape of ξ, got {vals.shape}")
        bad = ~np.isfinite(vals) | ~(vals > 0)
        if np.any(bad):
            i = int(np.flatnonzero(bad)[0])
            raise ValueError(f"{name} must satisfy {cond}; {name}({xi[i]:.4g}) = {vals[i]:.3g} "
                             f"(not finite and > 0 on [0, ℓ])")
        if vals.min() < SCALE_MIN or vals.max() > SCALE_MAX:
            raise ValueError(f"{name} must satisfy {cond} and lie in [{SCALE_MIN:g}, {SCALE_MAX:g}]; "
                             f"its values on [0, ℓ] range over [{vals.min():.3g}, {vals.max():.3g}]")
        if vals.max() / vals.min() > 1e12:
            raise ValueError(f"{name} must satisfy {cond}; ratio max/min = {vals.max() / vals.min():.3g}")

        def f(x, _p=p):
            out = np.asarray(_p(np.asarray(x, float)), float)
            return np.broadcast_to(out, np.shape(x)).copy() if out.shape != np.shape(x) else out
        return f, None
    v = _positive(name, p, cond)
    return (lambda x, _v=v: np.full(np.shape(x), _v)), v


def finite_number(name: str, value, kind: str = "a finite number") -> float:
    """``float(value)``, or a ValueError naming ``name``: "must be <kind>" for a non-number,
    "must be finite" for NaN/inf.  A thin call into :func:`monotone.numbers.real_number`, the one
    home of number validation (no bools, strings or complex numbers as numbers)."""
    return real_number(name, value, kind=kind)


def _data(name: str, p, length: float):
    if p is None:
        return lambda x: np.zeros(np.shape(x))
    if callable(p):
        xi = np.linspace(0.0, length, 257)
        try:
            vals = np.asarray(p(xi))
        except Exception as exc:  # noqa: BLE001 - report the user's callable failing
            raise ValueError(f"{name} must be a vectorised callable of ξ returning finite values (L² data): "
                             f"{name}(ξ) raised {type(exc).__name__}: {exc}") from None
        vals = real_array(f"{name}(ξ)", vals)
        if vals.shape == ():
            vals = np.full_like(xi, float(vals))
        if vals.shape != xi.shape:
            raise ValueError(f"{name} must be a vectorised callable of ξ returning finite values (L² data) "
                             f"of the shape of ξ: got shape {vals.shape} for ξ of shape {xi.shape}")
        if not np.all(np.isfinite(vals)):
            i = int(np.flatnonzero(~np.isfinite(vals))[0])
            raise ValueError(f"{name} must be a vectorised callable of ξ returning finite values (L² data); "
                             f"{name}({xi[i]:.4g}) = {vals[i]}")

        def f(x, _p=p):
            out = np.asarray(_p(np.asarray(x, float)), float)
            return np.broadcast_to(out, np.shape(x)).copy() if out.shape != np.shape(x) else out
        return f
    v = finite_number(name, p, "a number or a callable of ξ")
    return lambda x, _v=v: np.full(np.shape(x), _v)
