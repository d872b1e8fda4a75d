"""Wellbore geometry and the Coulomb side-force friction along the string (soft-string torque model).

A :class:`Survey` (measured depth, inclination, optional azimuth) and a list of :class:`Tubular`
sections (length, outer/inner diameter, steel density, shear modulus, mud density) make a
:class:`Wellbore`, which gives

* the torsional model's sections (:meth:`Wellbore.sections`) in the field-scale convention of the
  project (``experiments/configs/field_scale_*.toml``, :func:`drill.studies.config.section_from_geometry`):
  the physical torsional equation of a tube with polar moment J_p = π(OD⁴ − ID⁴)/32,

      ρ_steel J_p φ_tt = (G J_p φ_ξ)_ξ − F_d(ξ, φ_t),

  is model (1.1) with ``density`` := ρ_steel J_p [kg m] and ``shear_modulus`` := G J_p [N m²]; then
  G φ_ξ is the torque [N m], F_d a torque per metre [N m/m], ``Gamma`` = 1 and ``bit_inertia`` the
  bit's moment of inertia [kg m²];
* the Coulomb friction torque per metre F_c(ξ) = μ r_o N(ξ) (:meth:`Wellbore.friction_torque`), r_o the
  outer radius (contact on the tube body; tool joints are not modelled) and N the normal (side) force
  per metre in one of two forms (``form``):

  - ``"soft"`` (gravity only, the soft-string model without the tension term):
        N = w_b sin θ,          w_b = A (ρ_steel − ρ_mud) g,   A = π(OD² − ID²)/4,
    w_b the buoyed weight per metre (mud of the same density inside and outside the tube: the
    buoyancy factor 1 − ρ_mud/ρ_steel), θ the inclination;
  - ``"johancsik"`` (the torque-and-drag model of Johancsik, Friesen & Dawson, "Torque and drag in
    directional wells — prediction and measurement", JPT 36 (1984) 987–992, SPE 11380), per element
        N ΔL = √((T Δα sin θ̄)² + (T Δθ + W sin θ̄)²),    W = w_b ΔL,
    with Δθ, Δα the changes over the element taken from its lower to its upper end (Johancsik sum
    from the bit upward).  Its continuum limit, derived here from the force balance of a string in
    tension T lying on the wall of a curved hole (z downward, t the unit tangent, ẑ − (ẑ·t)t the
    normal part of gravity, T dt/ds the pull toward the centre of curvature), is
        N = |T dt/ds + w_b (ẑ − t_z t)| = √((T α' sin θ)² + (T θ' − w_b sin θ)²)
    (' = d/d(measured depth)): in a build section (θ' > 0) the tension lifts the string off the low
    side, in a drop section it presses it down.  The tension is that of a string rotating off bottom:
    no axial friction (the rotating string's friction is all circumferential), T(ℓ) = ``bit_tension``
    (0: the bit hangs free) and T' = −w_b cos θ, i.e. T(ξ) = T(ℓ) + ∫_ξ^ℓ w_b cos θ ds.

The survey between stations is the minimum-curvature arc (a great-circle interpolation of the unit
tangent; with constant azimuth it is an inclination linear in measured depth, a constant build rate).
Both forms are evaluated pointwise and exactly on the arcs (the tension by the closed-form
minimum-curvature integral ∫ t ds = ΔL (t₁ + t₂) tan(β/2)/β); the break-off torque
τ_m = ∫ F_c dξ (Aarsnes & Shor 2018, eq. 27) by Gauss–Legendre quadrature on every smooth piece.

Friction factors: ``mu_static`` gives F_c; ``f_rat`` = μ_kinetic/μ_static; ``v_scale`` the
velocity scale of the drop from the static to the kinetic level.  :meth:`Wellbore.distributed_friction`
returns the law along the string as a callable ξ ↦ law (the form :class:`drill.DrillString` takes).
"""
from __future__ import annotations

import math
import sys
import warnings
from dataclasses import dataclass
from typing import Sequence

import numpy as np

from drill.errors import PlausibilityWarning, user_stacklevel
from drill.model.drill_string import DrillString, Section, finite_number

__all__ = ["Survey", "Tubular", "Wellbore", "SideForceProfile", "polar_moment", "steel_area",
           "average_tubulars", "check_plausible", "STANDARD_GRAVITY", "RPM", "MAX_DIAMETER", "DENSITY_RANGE"]

#: standard gravity [m/s²]
STANDARD_GRAVITY = 9.80665
#: one revolution per minute [rad/s]
RPM = 2.0 * math.pi / 60.0
_FORMS = ("soft", "johancsik")
_LAWS = ("coulomb", "stribeck", "linear")


#: the widest plausible tube [m]: no drill pipe, collar, casing or riser is wider (a diameter in mm or
#: inches where the model wants m is 25-1000 times too large)
MAX_DIAMETER = 2.0
#: the plausible densities of a solid or a drilling fluid [kg/m³]: from oil-based mud (~800) past
#: steel (7850) to tungsten (19 300); g/cm³ (7.85) or t/m³ fall below, kg/m³ × 1000 above
DENSITY_RANGE = (500.0, 20000.0)


def check_plausible(where: str, *, outer_diameter: float | None = None, inner_diameter: float | None = None,
                    density: float | None = None, mud_density: float | None = None) -> list[str]:
    """Warn (:class:`drill.errors.PlausibilityWarning`, one warning per implausible input) when a
    physical input of a tube is outside its plausible range: a diameter over :data:`MAX_DIAMETER`
    = 2 m, a steel or mud density outside :data:`DENSITY_RANGE` = 500–20 000 kg/m³ (a mud density of
    0, "in air", is plausible).  These are the physical quantities, not the model's ``density`` :=
    ρ J_p [kg m] of a section, which has no plausible range of its own.  Returns the messages."""
    msgs = []
    for name, d in (("outer_diameter", outer_diameter), ("inner_diameter", inner_diameter)):
        if d is not None and d > MAX_DIAMETER:
            msgs.append(f"{where}: {name} = {d:g} m is over {MAX_DIAMETER:g} m -- a diameter in mm or inches? "
                        "(the model wants metres)")
    lo, hi = DENSITY_RANGE
    for name, rho in (("density", density), ("mud_density", mud_density)):
        if rho is not None and not (lo <= rho <= hi) and not (name == "mud_density" and rho == 0):
            msgs.append(f"{where}: {name} = {rho:g} kg/m³ is outside {lo:g}–{hi:g} kg/m³ -- g/cm³ or another unit? "
                        "(the model wants kg/m³)")
    if msgs:
        level, frame = user_stacklevel(), sys._getframe(1)
        for _ in range(level - 2):
            frame = frame.f_back
        if frame is not None and frame.f_code.co_filename == "<string>" and frame.f_code.co_name == "__init__":
            level += 1                      # a dataclass's generated __init__ (Tubular): the user's line is its caller
        for m in msgs:
            warnings.warn(m + "; silence with warnings.simplefilter('ignore', drill.errors.PlausibilityWarning)",
                          PlausibilityWarning, stacklevel=level)
    return msgs


def polar_moment(outer_diameter: float, inner_diameter: float) -> float:
    """J_p = π(OD⁴ − ID⁴)/32 [m⁴], the polar moment of a tube (the physical one; the published Well B
    parameter files of Aarsnes & Shor multiply the collars' averaged value by an extra π)."""
    return math.pi * (outer_diameter ** 4 - inner_diameter ** 4) / 32.0


def steel_area(outer_diameter: float, inner_diameter: float) -> float:
    """A = π(OD² − ID²)/4 [m²], the steel cross-section of a tube."""
    return math.pi * (outer_diameter ** 2 - inner_diameter ** 2) / 4.0


def _pos(name: str, v, allow_zero: bool = False) -> float:
    x = finite_number(name, v)
    if not (x >= 0 if allow_zero else x > 0):
        raise ValueError(f"{name} must be {'>= 0' if allow_zero else '> 0'}, got {v!r}")
    return x


@dataclass(frozen=True)
class Tubular:
    """One section of the string (listed from the top down): a steel tube of ``length`` [m], outer
    and inner diameter [m], steel ``density`` [kg/m³], ``shear_modulus`` G [Pa] and the density of the
    mud around and inside it [kg/m³] (buoyancy; 0: in air).  ``polar_moment`` and ``area`` default to
    those of the tube; :func:`average_tubulars` sets them for an averaged section."""

    length: float
    outer_diameter: float
    inner_diameter: float
    density: float = 7850.0
    shear_modulus: float = 79.3e9
    mud_density: float = 0.0
    name: str = ""
    polar_moment: float | None = None
    area: float | None = None

    def __post_init__(self):
        w = f"Tubular {self.name!r}" if self.name else "Tubular"
        _pos(f"{w}: length", self.length)
        od = _pos(f"{w}: outer_diameter", self.outer_diameter)
        idd = _pos(f"{w}: inner_diameter", self.inner_diameter, allow_zero=True)
        if not idd < od:
            raise ValueError(f"{w}: inner_diameter must be < outer_diameter ({od}), got {idd}")
        rho = _pos(f"{w}: density", self.density)
        _pos(f"{w}: shear_modulus", self.shear_modulus)
        rm = _pos(f"{w}: mud_density", self.mud_density, allow_zero=True)
        if not rm < rho:
            raise ValueError(f"{w}: mud_density must be < the steel density ({rho}) (the string would float), "
                             f"got {rm}")
        check_plausible(w, outer_diameter=od, inner_diameter=idd, density=rho, mud_density=rm)
        if self.polar_moment is None:
            object.__setattr__(self, "polar_moment", polar_moment(od, idd))
        else:
            _pos(f"{w}: polar_moment", self.polar_moment)
        if self.area is None:
            object.__setattr__(self, "area", steel_area(od, idd))
        else:
            _pos(f"{w}: area", self.area)

    @property
    def outer_radius(self) -> float:
        return 0.5 * self.outer_diameter

    def buoyed_weight(self, g: float = STANDARD_GRAVITY) -> float:
        """w_b = A (ρ_steel − ρ_mud) g [N/m]."""
        return self.area * (self.density - self.mud_density) * g

    def section(self) -> Section:
        """The model's section: density ρ_steel J_p [kg m], shear_modulus G J_p [N m²]."""
        return Section(float(self.length), float(self.density * self.polar_moment),
                       float(self.shear_modulus * self.polar_moment))


def average_tubulars(pieces: Sequence[Tubular], length: float | None = None, name: str = "") -> Tubular:
    """One section standing for ``pieces`` (Aarsnes & Shor average the Well B collars so): the
    length-weighted polar moment J̄ = Σ lᵢ J_pᵢ / Σ lᵢ (the torsional stiffness and inertia per
    metre), the length-weighted steel area (the weight per metre) and outer diameter (the contact
    radius); the shear modulus, densities of the first piece (all pieces must share them).  ``length``
    (default Σ lᵢ) is the averaged section's length."""
    if not pieces:
        raise ValueError("average_tubulars: pieces must be a non-empty list of Tubular")
    p0 = pieces[0]
    for p in pieces[1:]:
        for k in ("density", "shear_modulus", "mud_density"):
            if getattr(p, k) != getattr(p0, k):
                raise ValueError(f"average_tubulars: every piece must have the same {k}")
    ls = np.array([p.length for p in pieces])
    wt = ls / ls.sum()
    od = float(wt @ [p.outer_diameter for p in pieces])
    Jbar = float(wt @ [p.polar_moment for p in pieces])
    Abar = float(wt @ [p.area for p in pieces])
    idd = float(wt @ [p.inner_diameter for p in pieces])
    L = float(ls.sum()) if length is None else _pos("average_tubulars: length", length)
    return Tubular(L, od, min(idd, 0.999 * od), p0.density, p0.shear_modulus, p0.mud_density, name=name,
                   polar_moment=Jbar, area=Abar)


class Survey:
    """Survey stations: measured depth md (from 0, increasing) [m], inclination [degrees from vertical],
    azimuth [degrees] (optional; None: a vertical plane).  Between stations the minimum-curvature arc."""

    def __init__(self, md, inclination_deg, azimuth_deg=None):
        md = np.asarray(md, float)
        inc = np.asarray(inclination_deg, float)
        if md.ndim != 1 or md.size < 2 or inc.shape != md.shape:
            raise ValueError("Survey: md and inclination_deg must be 1-D arrays of the same length >= 2")
        if not (np.all(np.isfinite(md)) and np.all(np.isfinite(inc))):
            raise ValueError("Survey: md and inclination_deg must be finite")
        if md[0] != 0.0 or np.any(np.diff(md) <= 0):
            raise ValueError(f"Survey: md must start at 0 and increase strictly, got {md.tolist()}")
        if np.any(inc < 0) or np.any(inc > 180):
            raise ValueError("Survey: inclination_deg must lie in [0, 180]")
        az = np.zeros_like(md) if azimuth_deg is None else np.asarray(azimuth_deg, float)
        if az.shape != md.shape or not np.all(np.isfinite(az)):
            raise ValueError("Survey: azimuth_deg must be finite, of the shape of md")
        self.md, self.inclination_deg, self.azimuth_deg = md, inc, az
        th, al = np.radians(inc), np.radians(az)
        self._t = np.stack([np.sin(th) * np.cos(al), np.sin(th) * np.sin(al), np.cos(th)], axis=1)
        dots = np.clip(np.sum(self._t[1:] * self._t[:-1], axis=1), -1.0, 1.0)
        self.dogleg = np.arccos(dots)                    # β_i of station interval i [rad]
        if np.any(self.dogleg > math.pi - 1e-9):
            raise ValueError("Survey: two consecutive stations point in opposite directions (dogleg 180°)")

    @property
    def depth(self) -> float:
        return float(self.md[-1])

    def _locate(self, s: np.ndarray):
        i = np.clip(np.searchsorted(self.md, s, side="right") - 1, 0, self.md.size - 2)
        dL = self.md[i + 1] - self.md[i]
        return i, (s - self.md[i]) / dL, dL

    def tangent(self, s) -> tuple[np.ndarray, np.ndarray]:
        """(t, dt/ds) at measured depths ``s``: the unit tangent (x, y horizontal, z down) and its
        derivative along the minimum-curvature arc (|dt/ds| = β/ΔL, the dogleg severity)."""
        s = np.atleast_1d(np.asarray(s, float))
        i, u, dL = self._locate(s)
        b = self.dogleg[i]
        t1, t2 = self._t[i], self._t[i + 1]
        small = b < 1e-12
        bs = np.where(small, 1.0, b)
        sb = np.sin(bs)
        c1 = np.where(small, 1.0 - u, np.sin((1.0 - u) * bs) / sb)
        c2 = np.where(small, u, np.sin(u * bs) / sb)
        t = c1[:, None] * t1 + c2[:, None] * t2
        t /= np.linalg.norm(t, axis=1)[:, None]
        d1 = np.where(small, 0.0, -bs * np.cos((1.0 - u) * bs) / sb) / dL
        d2 = np.where(small, 0.0, bs * np.cos(u * bs) / sb) / dL
        dt = d1[:, None] * t1 + d2[:, None] * t2
        return t, dt

    def inclination(self, s) -> np.ndarray:
        """θ(s) [rad] on the minimum-curvature arcs."""
        t, _ = self.tangent(s)
        return np.arccos(np.clip(t[:, 2], -1.0, 1.0))

    def tvd(self, s) -> np.ndarray:
        """The true vertical depth ∫₀^s t_z ds at measured depths ``s``, exact on the arcs (the
        minimum-curvature method: ∫ t ds = ΔL (t₁ + t₂) tan(β/2)/β on an arc of dogleg β between the
        tangents t₁, t₂; a part u of the arc has dogleg uβ)."""
        s = np.atleast_1d(np.asarray(s, float))
        dL = np.diff(self.md)
        b = self.dogleg
        rf = np.where(b < 1e-9, 1.0, 2.0 * np.tan(0.5 * b) / np.where(b < 1e-9, 1.0, b))
        at_st = np.concatenate([[0.0], np.cumsum(0.5 * dL * (self._t[:-1, 2] + self._t[1:, 2]) * rf)])
        i, u, dLi = self._locate(s)
        t, _ = self.tangent(s)
        bu = u * b[i]
        rfu = np.where(bu < 1e-9, 1.0, 2.0 * np.tan(0.5 * bu) / np.where(bu < 1e-9, 1.0, bu))
        return at_st[i] + 0.5 * u * dLi * (self._t[i, 2] + t[:, 2]) * rfu


@dataclass
class SideForceProfile:
    """Arrays along the string (measured depth ``xi`` [m]): inclination [rad], tension T [N],
    normal force per metre N [N/m], static Coulomb friction torque per metre F_c [N m/m] and the
    torque τ(ξ) = ∫_ξ^ℓ F_c [N m] (the break-off torque τ_m = τ(0), Aarsnes & Shor eq. 27)."""

    xi: np.ndarray
    inclination: np.ndarray
    tension: np.ndarray
    normal_force: np.ndarray
    friction_torque: np.ndarray
    torque_below: np.ndarray
    form: str

    def to_pandas(self):
        import pandas as pd

        return pd.DataFrame({"xi_m": self.xi, "inclination_rad": self.inclination, "tension_N": self.tension,
                             "normal_force_N_per_m": self.normal_force,
                             "friction_torque_Nm_per_m": self.friction_torque, "torque_below_Nm": self.torque_below})


class Wellbore:
    """A string in a surveyed well (module docstring): sections, side force, friction along the string.

    Parameters
    ----------
    survey: the :class:`Survey` (its depth must reach the string's length).
    tubulars: the :class:`Tubular` sections from the top down.
    mu_static: static friction factor μ_s >= 0;  f_rat: kinetic/static ratio μ_k/μ_s in (0, 1]
        (Aarsnes & Shor's f_rat);  v_scale: the velocity scale of the drop [rad/s] (> 0).
    form: "soft" (gravity only) or "johancsik" (with the tension × curvature term).
    bit_tension: T(ℓ) [N] (0: off bottom, the bit hangs free; a weight on bit is negative).
    g: gravity [m/s²].
    """

    def __init__(self, survey: Survey, tubulars: Sequence[Tubular], mu_static: float, f_rat: float = 1.0,
                 v_scale: float = 1.0, form: str = "soft", bit_tension: float = 0.0,
                 g: float = STANDARD_GRAVITY):
        if not isinstance(survey, Survey):
            raise ValueError(f"survey must be a Survey, got {type(survey).__name__}")
        if not tubulars or not all(isinstance(t, Tubular) for t in tubulars):
            raise ValueError("tubulars must be a non-empty list of Tubular")
        if form not in _FORMS:
            raise ValueError(f"form must be one of {', '.join(_FORMS)}, got {form!r}")
        self.survey, self.tubulars, self.form = survey, tuple(tubulars), form
        self.mu_static = _pos("mu_static", mu_static, allow_zero=True)
        self.f_rat = _pos("f_rat", f_rat)
        if self.f_rat > 1.0:
            raise ValueError(f"f_rat (kinetic/static friction ratio) must be in (0, 1], got {f_rat!r}")
        self.v_scale = _pos("v_scale", v_scale)
        self.bit_tension = finite_number("bit_tension", bit_tension)
        self.g = _pos("g", g)
        self.breakpoints = np.concatenate([[0.0], np.cumsum([t.length for t in self.tubulars])])
        self.length = float(self.breakpoints[-1])
        if self.length > survey.depth * (1 + 1e-12):
            raise ValueError(f"the string ({self.length:g} m) is longer than the survey ({survey.depth:g} m)")
        self._w = np.array([t.buoyed_weight(self.g) for t in self.tubulars])
        self._r = np.array([t.outer_radius for t in self.tubulars])
        # tension at the top of every section (exact sums of the minimum-curvature rises)
        self._tvd_b = survey.tvd(self.breakpoints)
        rise = np.diff(self._tvd_b)
        below = np.concatenate([np.cumsum((self._w * rise)[::-1])[::-1][1:], [0.0]])
        self._T_bottom = self.bit_tension + below           # T at the bottom of section i

    # -- the torsional model's sections ------------------------------------------------------------
    def sections(self) -> list[Section]:
        """The :class:`drill.Section` list for :meth:`drill.DrillString.from_sections`: density ρ_steel J_p
        [kg m], shear_modulus G J_p [N m²] (module docstring; Γ = 1, torques in N m)."""
        return [t.section() for t in self.tubulars]

    def _index(self, xi: np.ndarray) -> np.ndarray:
        return np.clip(np.searchsorted(self.breakpoints, xi, side="right") - 1, 0, len(self.tubulars) - 1)

    def _check_xi(self, xi) -> np.ndarray:
        xi = np.atleast_1d(np.asarray(xi, float))
        if not np.all(np.isfinite(xi)) or np.any(xi < 0) or np.any(xi > self.length * (1 + 1e-12)):
            raise ValueError(f"xi must lie in [0, ℓ] = [0, {self.length:g}]")
        return xi

    # -- tension and side force --------------------------------------------------------------------
    def tension(self, xi) -> np.ndarray:
        """T(ξ) = T(ℓ) + ∫_ξ^ℓ w_b cos θ ds [N] (rotating off bottom: no axial friction)."""
        xi = self._check_xi(xi)
        i = self._index(xi)
        return self._T_bottom[i] + self._w[i] * (self._tvd_b[i + 1] - self.survey.tvd(xi))

    def normal_force(self, xi, form: str | None = None) -> np.ndarray:
        """N(ξ) [N/m] in the form ``form`` (default the wellbore's): "soft" w_b sin θ, "johancsik"
        |T dt/ds + w_b (ẑ − t_z t)| = √((T α' sin θ)² + (T θ' − w_b sin θ)²) (module docstring)."""
        form = self.form if form is None else form
        if form not in _FORMS:
            raise ValueError(f"form must be one of {', '.join(_FORMS)}, got {form!r}")
        xi = self._check_xi(xi)
        w = self._w[self._index(xi)]
        t, dt = self.survey.tangent(xi)
        grav = -t[:, 2:3] * t
        grav[:, 2] += 1.0                                # ẑ − t_z t (norm sin θ)
        if form == "soft":
            return w * np.linalg.norm(grav, axis=1)
        T = self.tension(xi)
        return np.linalg.norm(T[:, None] * dt + w[:, None] * grav, axis=1)

    def friction_torque(self, xi, form: str | None = None) -> np.ndarray:
        """F_c(ξ) = μ_s r_o N(ξ) [N m/m]: the static Coulomb friction torque per metre."""
        xi = self._check_xi(xi)
        return self.mu_static * self._r[self._index(xi)] * self.normal_force(xi, form)

    # -- integrals ---------------------------------------------------------------------------------
    def pieces(self, form: str | None = None) -> np.ndarray:
        """The points between which F_c is smooth: section boundaries, survey stations in [0, ℓ] and, for
        the Johancsik form, the zeros of the normal force's low-side component (T dt/ds + w_b g⊥)·(−g⊥),
        g⊥ = ẑ − t_z t, where |·| has a kink (located on 512 samples per piece, refined by Brent's method)."""
        st = self.survey.md[(self.survey.md > 0) & (self.survey.md < self.length)]
        p = np.unique(np.concatenate([self.breakpoints, st]))
        if (self.form if form is None else form) != "johancsik":
            return p
        from scipy.optimize import brentq

        def low(x):
            x = np.atleast_1d(np.asarray(x, float))
            t, dt = self.survey.tangent(x)
            grav = -t[:, 2:3] * t
            grav[:, 2] += 1.0
            T, w = self.tension(x), self._w[self._index(x)]
            return -np.sum((T[:, None] * dt + w[:, None] * grav) * grav, axis=1)

        extra = []
        for a, b in zip(p[:-1], p[1:]):
            x = np.linspace(a, b, 513)[1:-1]
            v = low(x)
            for i in np.flatnonzero(np.sign(v[1:]) * np.sign(v[:-1]) < 0):
                extra.append(brentq(lambda q: float(low(q)[0]), x[i], x[i + 1], xtol=1e-12 * max(1.0, b), rtol=1e-15))
        return np.unique(np.concatenate([p, extra])) if extra else p

    def _gauss(self, a: np.ndarray, b: np.ndarray, form, n_sub: int, order: int = 8) -> np.ndarray:
        """∫_a^b F_c for arrays of intervals inside one smooth piece each (composite Gauss–Legendre)."""
        gx, gw = np.polynomial.legendre.leggauss(order)
        e = a[:, None] + (b - a)[:, None] * np.linspace(0.0, 1.0, n_sub + 1)[None, :]
        mid, half = 0.5 * (e[:, 1:] + e[:, :-1]), 0.5 * np.diff(e, axis=1)
        x = mid[:, :, None] + half[:, :, None] * gx
        f = self.friction_torque(x.ravel(), form).reshape(x.shape)
        return np.sum(half[:, :, None] * gw * f, axis=(1, 2))

    def _piece_integrals(self, form) -> tuple[np.ndarray, np.ndarray]:
        p = self.pieces(form)
        return p, self._gauss(p[:-1], p[1:], form, n_sub=64)

    def break_off_torque(self, form: str | None = None) -> float:
        """τ_m = ∫₀^ℓ F_c dξ [N m] (Aarsnes & Shor 2018, eq. 27): the top torque that sets the whole string,
        at rest, sliding at the static level.  Composite 8-point Gauss–Legendre, 64 parts per smooth piece."""
        return float(np.sum(self._piece_integrals(form)[1]))

    def torque_below(self, xi, form: str | None = None) -> np.ndarray:
        """τ(ξ) = ∫_ξ^ℓ F_c ds [N m] (the same quadrature; the piece holding ξ split at ξ)."""
        xi = self._check_xi(xi)
        p, I = self._piece_integrals(form)
        cum = np.concatenate([[0.0], np.cumsum(I)])
        k = np.clip(np.searchsorted(p, xi, side="right") - 1, 0, p.size - 2)
        part = self._gauss(p[k], np.maximum(xi, p[k]), form, n_sub=16)
        return cum[-1] - cum[k] - part

    def profile(self, xi=None, form: str | None = None) -> SideForceProfile:
        """The :class:`SideForceProfile` at ``xi`` (default: 2001 points on [0, ℓ] plus the piece ends)."""
        if xi is None:
            xi = np.unique(np.concatenate([np.linspace(0.0, self.length, 2001), self.pieces()]))
        xi = self._check_xi(xi)
        form = self.form if form is None else form
        return SideForceProfile(xi=xi, inclination=self.survey.inclination(xi), tension=self.tension(xi),
                                normal_force=self.normal_force(xi, form),
                                friction_torque=self.friction_torque(xi, form),
                                torque_below=self.torque_below(xi, form), form=form)

    def drill_string(self, law: str = "coulomb", viscous: float = 0.0, *, bit_inertia: float,
                     top_inertia: float = 0.0, bit_friction=None, friction: bool = True) -> DrillString:
        """The :class:`drill.DrillString` of this string in its well: the sections (:meth:`sections`;
        Γ = 1, torques in N m), the friction along the string (:meth:`distributed_friction` with
        ``law`` and ``viscous``; none with ``friction=False``), the top rotor J_t = ``top_inertia``
        [kg m²] (0: the paper's model, no rotor), the bit inertia [kg m²] and the bit law
        ``bit_friction`` (default: off bottom, zero bit torque)."""
        from monotone.laws import Zero

        fd = self.distributed_friction(law, viscous) if friction else None
        return DrillString.from_sections(self.sections(), bit_inertia=bit_inertia, Gamma=1.0,
                                         bit_friction=Zero() if bit_friction is None else bit_friction,
                                         distributed_friction=fd, top_inertia=top_inertia)

    # -- the law along the string ------------------------------------------------------------------
    def distributed_friction(self, law: str = "coulomb", viscous: float = 0.0, form: str | None = None):
        """The distributed friction law ξ ↦ F_d(ξ, ·) [N m/m] for :class:`drill.DrillString`.

        * ``"coulomb"``: Coulomb(level = f_rat·F_c(ξ), viscous) — the kinetic level, monotone (with
          f_rat = 1 the static and kinetic levels agree: Aarsnes & Shor's model with no drop);
        * ``"stribeck"``: :class:`drill.model.friction.Stribeck` (μ_s = F_c(ξ), μ_k = f_rat F_c(ξ),
          v_s = v_scale, viscous): static F_c at rest, the drop to the kinetic level over v_scale; not
          monotone when f_rat < 1 (its defect γ = (1 − f_rat)F_c/v_scale − viscous);
        * ``"linear"``: :class:`drill.model.friction.LinearDrop` (the same levels, a linear drop reaching
          the kinetic level at v_scale: the initial slope and the defect γ of the Stribeck law, a closed-form
          resolvent).

        At a section boundary or a kink of the survey the law takes F_c's value from below (the
        section that starts there).  Laws of equal level are one object (the plants group them).
        The callable's attribute ``laws_at(xi)`` gives the laws at an array of positions with one
        vectorised evaluation of F_c (the same objects as the callable gives one by one; what
        :meth:`drill.DrillString.distributed_friction_laws` uses to build a plant)."""
        from drill.model.friction import Coulomb, LinearDrop, Stribeck

        if law not in _LAWS:
            raise ValueError(f"law must be one of {', '.join(_LAWS)}, got {law!r}")
        visc = _pos("viscous", viscous, allow_zero=True)
        cache: dict[float, object] = {}
        f_rat, vs = self.f_rat, self.v_scale

        def of_level(lvl: float):
            got = cache.get(lvl)
            if got is None:
                if law == "coulomb":
                    got = Coulomb(level=f_rat * lvl, viscous=visc)
                elif law == "stribeck":
                    got = Stribeck(mu_s=lvl, mu_k=f_rat * lvl, v_s=vs, viscous=visc)
                else:
                    got = LinearDrop(mu_s=lvl, mu_k=f_rat * lvl, v_s=vs, viscous=visc)
                cache[lvl] = got
            return got

        def at(xi: float):
            return of_level(float(self.friction_torque(np.array([min(max(float(xi), 0.0), self.length)]), form)[0]))

        def laws_at(xi) -> list:
            """The laws at the positions ``xi`` (an array), F_c evaluated once over all of them."""
            x = np.clip(np.asarray(xi, float).ravel(), 0.0, self.length)
            return [of_level(lvl) for lvl in self.friction_torque(x, form).tolist()]

        at.law_name = law
        at.laws_at = laws_at
        return at
