"""Presets: the paper's §5 simulations (Table 1) and a field-scale drill string.

``paper(length=1.0)`` and ``paper(length=10.0)`` return ``(model, controller, cfg)`` with
Table 1: ρ = G = J = Γ = 1, F_d = 0.3 arctan(v), the bit law of §5 with A = 1, ε = 1e−3,
h = 0.1, Δ = 0.1 (flipped to the increasing sign convention of (1.1); not monotone), k = α =
β = 1, ψ(t) = 8e^{−t} + 0.1, y_ref = 5, v̂ = 1, T = 10, dξ = 0.02; for ℓ = 10: T = 100 and
α = β = 1.2 (the paper's departure from Theorem 4.1).  The controller uses the paper's printed
forms (``gains="paper"``, identical to the dimensional ones since G = 1) and the §5 bump
(p(0) = 0, see :func:`drill.control.funnel.bump_paper`).  ``cfg = dict(T, dt, cells)`` with
Δt = ω/100 (so Δt divides ω: the delays are exact index shifts) and Δξ = 0.02 (Table 1;
50 cells for ℓ = 1, 500 for ℓ = 10).  Both run in about a second on the PDE solver.
"""
from __future__ import annotations

import math


from drill.model.friction import ArctanFriction, PaperBitFriction
from drill.control.controllers import PI, filtered_setpoint
from drill.control.funnel import Funnel, FunnelController
from drill.model.drill_string import DrillString
from drill.model.wellbore import RPM, Survey, Tubular, Wellbore, average_tubulars
from monotone import Coulomb

# (not listed, as they are not preset triples: field_funnel, a controller; well_b_wellbore, well_b_law and
# well_b_top_drive, the parts of well_b that the field case (drill.studies.fieldcase.well_b_case) shares;
# a config's [preset] may name only the functions listed here)
__all__ = ["paper", "field_scale", "FIELD_SCALE", "FIELD_FUNNEL", "well_b", "WELL_B"]


def paper(length: float = 1.0, mode: str = "oracle", k: float | None = None):
    """The §5 simulation for ℓ = 1 or ℓ = 10 (Table 1): returns (model, controller, cfg).

    ``mode="measured"`` needs k > 2‖ψ‖∞/c; the paper's k = 1 violates it (ψ(−ω) = 8e^ω + 0.1),
    so the controller's bind (and :func:`drill.simulate`) raises ValueError unless ``k`` is given.
    """
    length = float(length)
    if length not in (1.0, 10.0):
        raise ValueError(f"paper preset: length must be 1.0 or 10.0 (the two cases of §5), got {length}")
    model = DrillString(length=length, density=1.0, shear_modulus=1.0, bit_inertia=1.0, Gamma=1.0,
                        bit_friction=PaperBitFriction(A=1.0, eps=1e-3, h=0.1, Delta=0.1),
                        distributed_friction=ArctanFriction(0.3))
    ab = 1.0 if length == 1.0 else 1.2
    ctrl = FunnelController(psi=Funnel(a=8.0, b=1.0, d=0.1), yref=5.0, k=1.0 if k is None else float(k),
                            alpha=ab, beta=ab, v_hat=1.0, mode=mode, gains="paper", shaping_time=0.5,
                            bump="paper")
    omega = length  # c = 1
    if length == 1.0:
        cfg = dict(T=10.0, dt=omega / 100, cells=50)
    else:
        cfg = dict(T=100.0, dt=omega / 100, cells=500)
    return model, ctrl, cfg


#: Field-scale data (documented choices): 5" drill pipe, steel, 2000 m, bottom-hole assembly.
FIELD_SCALE = {
    "length_m": 2000.0,
    "shear_modulus_Pa": 79e9,
    "density_kg_m3": 7850.0,
    "pipe_od_m": 0.127,        # 5" drill pipe
    "pipe_id_m": 0.1086,       # 19.5 lb/ft grade
    "bha_inertia_kg_m2": 375.0,  # bottom-hole assembly (collars + bit) moment of inertia
}


#: The field-scale funnel settings, one home (:func:`field_scale`, the funnel loop on the sections of
#: ``drill fieldscale`` and ``drill bench``'s layered_funnel section): ψ(t) = a e^{−bt} + d rad/s,
#: y_ref [rad/s], and the gain k in the units of the top input: a stress [Pa] for the per-unit-I_p
#: preset (:func:`field_scale`), a torque [N m] on the sectioned string (effective coefficients).
FIELD_FUNNEL = {"a": 8.0, "b": 1.0, "d": 0.2, "yref": 5.0, "k_stress_Pa": 1e8, "k_torque_Nm": 1e4}


def field_funnel(*, sections: bool = False, yref: float | None = None, k: float | None = None,
                 **kw) -> FunnelController:
    """The funnel controller of the field-scale cases (:data:`FIELD_FUNNEL`): ψ = 8e^{−t} + 0.2,
    y_ref = 5 rad/s, k = 1e8 Pa (per unit polar moment, :func:`field_scale`) or, with
    ``sections=True``, k = 1e4 N m and ``allow_nonuniform=True`` (the sectioned pipe + collars
    string, outside Theorem 4.1: Assumption 4.1 (ii) fails).  ``kw``: further
    :class:`FunnelController` options (mode, gains, ...)."""
    d = FIELD_FUNNEL
    if sections:
        kw.setdefault("allow_nonuniform", True)
    return FunnelController(psi=Funnel(a=d["a"], b=d["b"], d=d["d"]), yref=d["yref"] if yref is None else float(yref),
                            k=(d["k_torque_Nm"] if sections else d["k_stress_Pa"]) if k is None else float(k), **kw)


def field_scale(gains: str = "dimensional", mode: str = "oracle", yref: float | None = None,
                k: float | None = None, bit_level: float | None = None):
    """A field-scale drill string in SI units (per unit polar moment, see below).

    Model (1.1) divided by the polar moment I_p of the pipe: ρ φ_tt = G φ_ξξ is the wave equation
    of stress per unit section; the top torque is M = I_p G φ_ξ(0), so u = G φ_ξ(0) = M/I_p is a
    shear stress [Pa]; the bit equation J_bha y' = −I_p G φ_ξ(ℓ) − M_bit(y) becomes (1.1) with
    J = J_bha [kg m²], Γ = I_p [m⁴] (the "second moment of area at ξ = ℓ") and F_e = M_bit [N m].

    * ℓ = 2000 m, G = 79 GPa, ρ = 7850 kg/m³ (steel): c = 3172 m/s, ω = 0.63 s,
      impedance G/c = √(Gρ) = 2.49e7 Pa s.
    * 5" pipe, OD 127 mm, ID 108.6 mm: Γ = I_p = π(OD⁴ − ID⁴)/32 = 1.18e−5 m⁴.
    * J = 375 kg m² (BHA).  Bit friction: set-valued Coulomb of level 2 kN m (``bit_level``;
      bounded and monotone, as Assumption 4.1 (i) asks), no distributed damping.
    * Funnel ψ(t) = 8 e^{−t} + 0.2 rad/s, y_ref = 5 rad/s (≈ 48 rpm), k = 1e8 Pa: v is a stress
      and must reach −(G/c)y_ref − F_e/Γ ≈ −3e8 Pa at steady state.

    Returns (model, controller, cfg) with cfg = dict(T=12, dt=ω/100, cells=100).
    """
    d = FIELD_SCALE
    Ip = math.pi * (d["pipe_od_m"] ** 4 - d["pipe_id_m"] ** 4) / 32.0
    level = 2000.0 if bit_level is None else float(bit_level)
    model = DrillString(length=d["length_m"], density=d["density_kg_m3"], shear_modulus=d["shear_modulus_Pa"],
                        bit_inertia=d["bha_inertia_kg_m2"], Gamma=Ip,
                        bit_friction=Coulomb(level=level))
    ctrl = field_funnel(yref=yref, k=k, mode=mode, gains=gains)
    omega = model.delay
    return model, ctrl, dict(T=12.0, dt=omega / 100, cells=100)


#: Well B of Aarsnes & Shor (2018) (facts of the paper; DESIGN.md "Field cases").  The four collar pieces
#: sum to 259.08 m (= 850.0 ft exactly), not the paper's 230 m of collars: "averaged" keeps the paper's
#: model (2270 m pipe + one 230 m collar section with the pieces' length-weighted polar moment),
#: "pieces" keeps the pieces at their listed lengths and shortens the pipe to 2500 − 259.08 = 2240.92 m,
#: so that the measured depth stays 2500 m in both.
WELL_B = {
    "md_m": [0.0, 500.0, 1600.0, 2500.0],
    "inclination_deg": [0.0, 0.0, 60.0, 60.0],
    "pipe": {"length_m": 2270.0, "od_m": 0.146529, "id_m": 0.123024, "G_Pa": 61e9},
    "collars_length_m": 230.0,
    "collar_pieces": [  # (length m, OD m, ID m), from the top down
        (48.70, 0.150473, 0.096207), (114.80, 0.187322, 0.098912),
        (56.70, 0.209550, 0.071438), (38.88, 0.247280, 0.123391)],
    "collars_G_Pa": 67e9,
    "steel_density_kg_m3": 7850.0,
    "mu_static": 0.3,
    "f_rat": 0.65,
    "top_inertia_kg_m2": 2900.0,
    "kp_Nm_s": 38e3,
    "ki_Nm": 100e3,
    "rpm": 40.0,
    "filter_time_s": 1.0,
}


def well_b_wellbore(collars: str = "averaged", f_rat: float | None = None, v_scale: float = 0.5,
                    side_force: str = "soft", mud_density: float = 0.0, g: float = 9.81) -> Wellbore:
    """Well B (Aarsnes & Shor 2018, :data:`WELL_B`) as a :class:`drill.model.wellbore.Wellbore`.

    Measured depth 2500 m: vertical to 500 m, a linear build to 60° at 1600 m, 60° below; 5.77" pipe
    (OD 0.146529, ID 0.123024 m, G = 61 GPa) over collars (G = 67 GPa; ``collars`` "averaged": one 230 m
    section with the length-weighted polar moment of the four pieces, the paper's model; "pieces": the four
    pieces, see :data:`WELL_B`); steel 7850 kg/m³; static friction factor 0.3, kinetic/static ``f_rat``
    (default 0.65), the drop over ``v_scale`` rad/s (a choice — the outcome depends on it, DESIGN.md).
    ``mud_density`` 0 and ``g`` = 9.81: the side force (``side_force``, "soft" or "johancsik") at 60° is
    g sin 60° ρ_steel A r μ per metre of pipe."""
    d = WELL_B
    if collars not in ("averaged", "pieces"):
        raise ValueError(f"collars must be 'averaged' or 'pieces', got {collars!r}")
    f_rat = d["f_rat"] if f_rat is None else float(f_rat)
    rho, p = d["steel_density_kg_m3"], d["pipe"]
    pieces = [Tubular(l, od, idd, rho, d["collars_G_Pa"], mud_density, name=f"collar {i + 1}")
              for i, (l, od, idd) in enumerate(d["collar_pieces"])]
    if collars == "averaged":
        bha = [average_tubulars(pieces, length=d["collars_length_m"], name="collars (averaged)")]
    else:
        bha = pieces
    pipe_len = d["md_m"][-1] - sum(t.length for t in bha)
    pipe = Tubular(pipe_len, p["od_m"], p["id_m"], rho, p["G_Pa"], mud_density, name="drill pipe")
    return Wellbore(Survey(d["md_m"], d["inclination_deg"]), [pipe] + bha, mu_static=d["mu_static"], f_rat=f_rat,
                    v_scale=v_scale, form=side_force, g=g)


def well_b_law(f_rat: float, law: str | None = None) -> str:
    """The friction law along Well B's string: ``law`` if given, else "coulomb" for f_rat = 1 (kinetic =
    static, no drop) and "stribeck" below (:meth:`drill.model.wellbore.Wellbore.distributed_friction`)."""
    return ("coulomb" if f_rat == 1.0 else "stribeck") if law is None else law


def well_b_top_drive() -> PI:
    """Well B's top drive loop: :class:`drill.PI` with kp = 38 kN m s/rad, ki = 100 kN m/rad on the
    set-point 40 rpm through a first-order filter of 1 s (:func:`drill.control.controllers.filtered_setpoint`)."""
    d = WELL_B
    return PI(filtered_setpoint(d["rpm"] * RPM, d["filter_time_s"]), kp=d["kp_Nm_s"], ki=d["ki_Nm"])


def well_b(collars: str = "averaged", f_rat: float | None = None, law: str | None = None, v_scale: float = 0.5):
    """Well B (:func:`well_b_wellbore`; as a field start-up with its measures:
    :func:`drill.studies.fieldcase.well_b_case`) as ``(model, controller, cfg)`` like the other presets:
    the :class:`DrillString` (sections ρ_steel J_p, G J_p; Γ = 1; the friction along the string,
    :func:`well_b_law`; the top rotor J_t = 2900 kg m²; the bit off bottom with a lumped inertia of
    1 kg m², a choice: the paper's bit end is free), the PI loop (:func:`well_b_top_drive`) and
    cfg = dict(T=60, dt=4e-3, cells=None, solver="layered") (the layering follows from dt)."""
    wb = well_b_wellbore(collars=collars, f_rat=f_rat, v_scale=v_scale)
    model = wb.drill_string(well_b_law(wb.f_rat, law), bit_inertia=1.0, top_inertia=WELL_B["top_inertia_kg_m2"])
    return model, well_b_top_drive(), dict(T=60.0, dt=4e-3, cells=None, solver="layered")


def __getattr__(name: str):
    if name == "well_b_case":     # a FieldCase is a study object; presets stand below the studies
        raise AttributeError("drill.presets.well_b_case is now drill.studies.fieldcase.well_b_case "
                             "(the model of Well B: drill.presets.well_b_wellbore)")
    raise AttributeError(f"module 'drill.presets' has no attribute {name!r}")
