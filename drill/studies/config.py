"""TOML configuration of a drill-string run: model (1.1), torque input or funnel controller (FC),
numerics, and the optional convergence-study table.

The file is validated before anything is built; every error is a ``ValueError`` that names the
offending key with its full path, e.g. ``model.sections[1].density must be > 0`` or
``unknown key 'bit_fricton' in [model] (did you mean 'bit_friction'?)``.

Schema (all lengths, times, … in consistent units; see docs/numerical_notes.md)::

    title = "free text"                      # optional

    [model]                                  # or: preset = { name = "paper", length = 1.0 }
    length = 1.0                             # ℓ > 0 (omit when sections are given)
    density = 1.0                            # ρ > 0  (effective: material density × polar moment)
    shear_modulus = 1.0                      # G > 0  (effective: G_material × polar moment)
    bit_inertia = 1.0                        # J > 0
    Gamma = 1.0                              # Γ > 0
    initial_velocity = 0.0                   # v0 (constant), optional
    initial_strain = 0.0                     # τ0 = φ0' (constant), optional
    [[model.sections]]                       # piecewise-constant string, from the top down
    length = 1900.0
    density = 0.3                            # either effective density/shear_modulus …
    shear_modulus = 3.1e6
    # … or the geometry: outer_diameter, inner_diameter, material_density, material_shear_modulus
    [model.bit_friction]                     # F_e, by name (see FRICTION_LAWS) and parameters
    law = "coulomb"
    level = 0.5
    viscous = 0.1
    [model.distributed_friction]             # F_d (optional)
    law = "arctan"
    gain = 0.3

    [torque]                                 # open loop: u(t), named forms only
    form = "ramp"                            # zero | constant | ramp | smooth_ramp | step | sine
    value = -1.0
    ramp_time = 1.0

    [controller]                             # closed loop instead of [torque]
    funnel = { a = 8.0, b = 1.0, d = 0.1 }   # ψ(t) = a e^{-bt} + d
    yref = 5.0
    k = 1.0
    mode = "oracle"                          # or "measured"
    # alpha, beta, v_hat: optional (default: the values of Theorem 4.1 / the formula for v̂)

    [numerics]
    T = 10.0
    dt = 1e-3
    cells = 200
    scheme = "implicit_euler"                # (= "euler", the paper's scheme (2.2)) or "theta"
    solver = "fast"                          # or "clarabel"; closed loop: "pde" or "characteristics"
    require_strong = false                   # true: reject data incompatible with u(0) (Thm 3.4 (a))

    [convergence]                            # only for `drill converge`
    ...                                      # see drill.studies.convergence.ConvergenceSpec
"""
from __future__ import annotations

import difflib
import inspect
import math
import re
import sys
from dataclasses import dataclass, field
from typing import Any, Mapping

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover
    import tomli as tomllib

from monotone.numbers import integer as _integer, real_number

from drill._io import show_path, show_text

__all__ = ["load_config", "parse_config", "RunConfig", "Torque", "FRICTION_LAWS", "TORQUE_FORMS",
           "build_friction", "friction_parameters", "section_from_geometry", "dumps_toml", "check_keys",
           "read_number", "read_string", "read_toml"]


# ----------------------------------------------------------------------------------------------
# helpers
# ----------------------------------------------------------------------------------------------
def check_keys(keys, allowed, where: str) -> None:
    """ValueError naming the first key of ``keys`` not in ``allowed`` (with the closest allowed
    key, or the list of allowed keys), e.g. ``unknown key 'lenght' in [model] (did you mean
    'length'?)``."""
    for k in keys:
        if k not in allowed:
            close = difflib.get_close_matches(k, list(allowed), n=1, cutoff=0.6)
            hint = f" (did you mean '{close[0]}'?)" if close else f"; allowed keys: {', '.join(sorted(allowed))}"
            raise ValueError(f"unknown key '{show_text(k)}' in [{show_text(where)}]{hint}")


def _table(d: Mapping, key: str, where: str, required: bool = False) -> dict | None:
    if key not in d:
        if required:
            raise ValueError(f"missing table [{_join(where, key)}]")
        return None
    v = d[key]
    if not isinstance(v, Mapping):
        raise ValueError(f"{_join(where, key)} must be a table, got {type(v).__name__}")
    return dict(v)


def preset_names() -> list[str]:
    """The presets a config may name: the functions listed in ``drill.presets.__all__``."""
    import drill.presets as presets

    return [n for n in presets.__all__ if inspect.isfunction(getattr(presets, n, None))]


#: the largest config file read (a config is a few kB; thousands of sections stay far below)
CONFIG_MAX_BYTES = 16 * 2**20


#: the longest title a figure is given (characters; matplotlib lays out a long title for minutes)
TITLE_MAX_CHARS = 500
#: the deepest brace nesting a title's mathtext may have (the parser recurses per level)
TITLE_MAX_NESTING = 20


def check_title(title: str, name: str = "title") -> None:
    """The title must render on a figure: at most :data:`TITLE_MAX_CHARS` characters, its braces
    nested at most :data:`TITLE_MAX_NESTING` deep (both checked before matplotlib sees it: a 1 MB
    title or 500 nested groups would take minutes or exhaust the recursion), and its mathtext
    (``$...$``) must parse.  Checked before any run, so a bad title never leaves data files written
    and figures missing."""
    if len(title) > TITLE_MAX_CHARS:
        raise ValueError(f"{name} must be at most {TITLE_MAX_CHARS} characters (it goes on the figures), "
                         f"got {len(title)}")
    depth = deepest = 0
    for c in title:
        depth += (c == "{") - (c == "}")
        deepest = max(deepest, depth)
    if deepest > TITLE_MAX_NESTING:
        raise ValueError(f"{name} must nest braces at most {TITLE_MAX_NESTING} deep (mathtext groups), "
                         f"got {deepest}")
    if "$" not in title:
        return
    from matplotlib import cbook
    from matplotlib.mathtext import MathTextParser

    if not cbook.is_math_text(title):
        return
    try:
        MathTextParser("path").parse(title, dpi=72)
    except RecursionError:
        raise ValueError(f"{name} must be valid matplotlib mathtext: nested too deeply") from None
    except ValueError as exc:
        first = " ".join(str(exc).split())
        raise ValueError(f"{name} must be valid matplotlib mathtext (or escape $ as \\$): {first}") from None


def _join(where: str, key: str) -> str:
    return f"{where}.{key}" if where else key


def _grid_of_cells(nm: Mapping) -> bool:
    """Whether ``numerics.solver`` (default "fast") is a plant on a grid of ``cells`` (the staggered
    PDE grid), read from the plant registry; an unknown solver is refused later, by name."""
    from drill.numerics.plant import PDEPlant, plant_class

    try:
        return issubclass(plant_class(nm.get("solver", "fast"))[0], PDEPlant)
    except ValueError:
        return True


def read_number(d: Mapping, key: str, where: str, *, required: bool = True, default=None, cond: str = "",
                integer: bool = False):
    """``d[key]`` checked to be a finite number (an integer if ``integer``) meeting ``cond``
    (">0", ">=0", ">=1" or ""); ``default`` when absent and not ``required``.  Errors name the
    key as ``where.key``; the checks are :mod:`monotone.numbers`' (the one home of numbers)."""
    name = _join(where, key)
    if key not in d:
        if required:
            raise ValueError(f"missing key {name}")
        return default
    v = d[key]
    c = {">0": "> 0", ">=0": ">= 0", ">=1": ">= 1", "": ""}[cond]
    real_number(name, v, kind="a number", finite=False)  # no bool, str, complex or huge int
    if integer:
        _integer(name, v)
    real_number(name, v, kind="a number")                # "must be finite"
    real_number(name, v, kind="a number", finite=False, cond=c)   # "must be > 0"
    return v


def read_string(d: Mapping, key: str, where: str, choices=None, *, required: bool = True, default=None) -> str:
    """``d[key]`` checked to be a string (one of ``choices`` if given, with a did-you-mean hint);
    ``default`` when absent and not ``required``.  Errors name the key as ``where.key``."""
    name = _join(where, key)
    if key not in d:
        if required:
            raise ValueError(f"missing key {name}" + (f" (one of {', '.join(choices)})" if choices else ""))
        return default
    v = d[key]
    if not isinstance(v, str):
        raise ValueError(f"{name} must be a string, got {v!r}")
    if choices is not None and v not in choices:
        close = difflib.get_close_matches(v, list(choices), n=1, cutoff=0.6)
        hint = f" (did you mean '{close[0]}'?)" if close else ""
        raise ValueError(f"{name} = '{v}' is not one of {', '.join(choices)}{hint}")
    return v


# ----------------------------------------------------------------------------------------------
# friction laws by name
# ----------------------------------------------------------------------------------------------
#: config name -> class name in :mod:`drill.model.friction` (parameters are those of the constructor)
FRICTION_LAWS: dict[str, str] = {
    "coulomb": "Coulomb",                          # level, viscous
    "regularised_coulomb": "RegularisedCoulomb",   # level, eps
    "arctan": "ArctanFriction",                    # gain
    "paper_bit": "PaperBitFriction",               # A, eps, h, Delta
    "stribeck": "Stribeck",                        # mu_s, mu_k, v_s, viscous
}


def _friction_classes() -> dict[str, type]:
    import drill.model.friction as fr

    out = {}
    for name, cls_name in FRICTION_LAWS.items():
        cls = getattr(fr, cls_name, None)
        if cls is not None:
            out[name] = cls
    return out


def _validate_friction(spec: Mapping, where: str) -> dict:
    spec = dict(spec)
    read_string(spec, "law", where, choices=list(FRICTION_LAWS))
    for k, v in spec.items():
        if k == "law":
            continue
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
            raise ValueError(f"{where}.{k} must be a finite number, got {v!r}")
    return spec


def friction_parameters(law: str) -> tuple[str, ...]:
    """The parameter names of the friction law named ``law`` (a key of :data:`FRICTION_LAWS`):
    the keyword arguments of its constructor in :mod:`drill.model.friction`."""
    classes = _friction_classes()
    if law not in classes:
        raise ValueError(f"law must be one of {', '.join(sorted(classes))}, got {law!r}")
    sig = inspect.signature(classes[law])
    return tuple(p.name for p in sig.parameters.values()
                 if p.kind in (p.POSITIONAL_OR_KEYWORD, p.KEYWORD_ONLY) and p.name != "self")


def build_friction(spec: Mapping, where: str = "friction"):
    """Build a friction law from ``{'law': name, **parameters}``; unknown parameters are named."""
    spec = _validate_friction(spec, where)
    classes = _friction_classes()
    law = spec["law"]
    if law not in classes:
        raise ValueError(f"{where}.law = '{law}': drill.model.friction has no {FRICTION_LAWS[law]} "
                         f"(available: {', '.join(sorted(classes))})")
    cls = classes[law]
    params = {k: v for k, v in spec.items() if k != "law"}
    check_keys(params, friction_parameters(law), where)
    try:
        return cls(**params)
    except (TypeError, ValueError) as exc:
        msg = str(exc)
        for p in params:  # name the key path of the offending parameter, e.g. model.bit_friction.level
            if re.search(rf"\b{re.escape(p)}\b", msg):
                raise ValueError(f"{where}.{p}: {msg}") from None
        raise ValueError(f"{where}: {msg}") from None


# ----------------------------------------------------------------------------------------------
# torque inputs (named forms, picklable)
# ----------------------------------------------------------------------------------------------
TORQUE_FORMS: dict[str, tuple[tuple[str, ...], tuple[str, ...]]] = {
    # form: (required keys, optional keys)
    "zero": ((), ()),
    "constant": (("value",), ()),
    "ramp": (("value", "ramp_time"), ("start",)),
    "smooth_ramp": (("value", "ramp_time"), ("start",)),
    "step": (("value", "time"), ("before",)),
    "sine": (("amplitude", "frequency"), ("offset", "phase")),
}


@dataclass(frozen=True)
class Torque:
    """A named top-torque input u(t) (G φ_ξ(0,t) = u, paper (1.1)); picklable, vectorised.

    * ``zero``: u = 0;  ``constant``: u = value;
    * ``ramp``: u = value · clip((t − start)/ramp_time, 0, 1)  (W^{1,∞});
    * ``smooth_ramp``: u = value · s(clip((t − start)/ramp_time, 0, 1)), s(x) = 3x² − 2x³
      (C¹ with bounded second derivative: u ∈ W^{2,∞}, as Thm 3.4 (a) asks);
    * ``step``: u = before for t < time, value after  (a jump: generalised solutions only);
    * ``sine``: u = offset + amplitude · sin(2π frequency t + phase).
    """

    form: str = "zero"
    value: float = 0.0
    ramp_time: float = 1.0
    start: float = 0.0
    time: float = 0.0
    before: float = 0.0
    amplitude: float = 0.0
    frequency: float = 1.0
    offset: float = 0.0
    phase: float = 0.0

    def __post_init__(self):
        if self.form not in TORQUE_FORMS:
            raise ValueError(f"torque.form = '{self.form}' is not one of {', '.join(TORQUE_FORMS)}")
        if self.form in ("ramp", "smooth_ramp") and not self.ramp_time > 0:
            raise ValueError(f"torque.ramp_time must be > 0, got {self.ramp_time}")
        if self.form == "sine" and not self.frequency > 0:
            raise ValueError(f"torque.frequency must be > 0, got {self.frequency}")

    def __call__(self, t):
        import numpy as np

        t_arr = np.asarray(t, float)
        f = self.form
        if f == "zero":
            out = np.zeros_like(t_arr)
        elif f == "constant":
            out = np.full_like(t_arr, self.value)
        elif f == "ramp":
            out = self.value * np.clip((t_arr - self.start) / self.ramp_time, 0.0, 1.0)
        elif f == "smooth_ramp":
            x = np.clip((t_arr - self.start) / self.ramp_time, 0.0, 1.0)
            out = self.value * x * x * (3.0 - 2.0 * x)
        elif f == "step":
            out = np.where(t_arr < self.time, self.before, self.value)
        else:
            out = self.offset + self.amplitude * np.sin(2 * np.pi * self.frequency * t_arr + self.phase)
        return float(out) if out.ndim == 0 else out

    @property
    def lipschitz(self) -> bool:
        """Whether u ∈ W^{1,∞} (needed, with compatible data, for strong solutions, Thm 3.4 (a))."""
        return not (self.form == "step" and self.value != self.before)


def _validate_torque(d: Mapping, where: str = "torque") -> Torque:
    form = read_string(d, "form", where, choices=list(TORQUE_FORMS))
    req, opt = TORQUE_FORMS[form]
    check_keys(d, ("form",) + req + opt, where)
    kw = {"form": form}
    for k in req:
        kw[k] = float(read_number(d, k, where, cond=">0" if k in ("ramp_time", "frequency") else ""))
    for k in opt:
        v = read_number(d, k, where, required=False)
        if v is not None:
            kw[k] = float(v)
    return Torque(**kw)


# ----------------------------------------------------------------------------------------------
# sections
# ----------------------------------------------------------------------------------------------
def section_from_geometry(length: float, outer_diameter: float, inner_diameter: float,
                          material_density: float = 7850.0, material_shear_modulus: float = 79.3e9):
    """A :class:`drill.Section` for a steel tube: the torsional wave equation
    ρ_m I_p φ_tt = (G_m I_p φ_ξ)_ξ has effective density ρ = ρ_m I_p [kg m] and stiffness
    G = G_m I_p [N m²], with the polar moment I_p = π (D⁴ − d⁴)/32."""
    from drill.model.drill_string import Section
    from drill.model.wellbore import check_plausible

    od = real_number("outer_diameter", outer_diameter, cond="> 0")
    idd = real_number("inner_diameter", inner_diameter, cond=">= 0")
    check_plausible("section", outer_diameter=od, inner_diameter=idd, density=material_density)  # unit slips warn
    try:
        Ip = math.pi * (od ** 4 - idd ** 4) / 32.0
    except OverflowError:
        Ip = math.inf
    rho, G = material_density * Ip, material_shear_modulus * Ip
    if not (math.isfinite(rho) and math.isfinite(G)):
        raise ValueError(f"outer_diameter = {outer_diameter!r} is too large: the polar moment I_p = π(D⁴ − d⁴)/32 "
                         f"times the material's density and shear modulus must be finite")
    return Section(float(length), float(rho), float(G))


_SECTION_PLAIN = ("length", "density", "shear_modulus")
_SECTION_GEOM = ("length", "outer_diameter", "inner_diameter", "material_density", "material_shear_modulus")


def _validate_section(d: Mapping, where: str) -> dict:
    if not isinstance(d, Mapping):
        raise ValueError(f"{where} must be a table")
    d = dict(d)
    check_keys(d, set(_SECTION_PLAIN) | set(_SECTION_GEOM) | {"name"}, where)
    read_number(d, "length", where, cond=">0")
    if "density" in d or "shear_modulus" in d:
        geom = [k for k in _SECTION_GEOM[1:] if k in d]
        if geom:
            raise ValueError(f"{where}: give either density/shear_modulus or the geometry "
                             f"({', '.join(_SECTION_GEOM[1:])}), not both (found {geom[0]})")
        read_number(d, "density", where, cond=">0")
        read_number(d, "shear_modulus", where, cond=">0")
    else:
        od = read_number(d, "outer_diameter", where, cond=">0")
        idd = read_number(d, "inner_diameter", where, required=False, default=0.0, cond=">=0")
        if not idd < od:
            raise ValueError(f"{where}.inner_diameter must be < outer_diameter ({od}), got {idd}")
        read_number(d, "material_density", where, required=False, cond=">0")
        read_number(d, "material_shear_modulus", where, required=False, cond=">0")
    return d


def _build_section(d: Mapping):
    from drill.model.drill_string import Section

    if "density" in d:
        return Section(float(d["length"]), float(d["density"]), float(d["shear_modulus"]))
    kw = {k: float(d[k]) for k in _SECTION_GEOM if k in d}
    kw.setdefault("inner_diameter", 0.0)
    return section_from_geometry(**kw)


# ----------------------------------------------------------------------------------------------
# the configuration object
# ----------------------------------------------------------------------------------------------
_TOP = ("title", "model", "preset", "torque", "controller", "numerics", "convergence", "output")
_MODEL = ("length", "density", "shear_modulus", "bit_inertia", "Gamma", "sections", "bit_friction",
          "distributed_friction", "initial_velocity", "initial_strain", "initial_bit_velocity")
_NUMERICS = ("T", "dt", "cells", "scheme", "solver", "theta", "store_fields", "require_strong")
_SCHEMES = ("implicit_euler", "euler", "theta")
_CONTROLLER = ("funnel", "yref", "k", "alpha", "beta", "v_hat", "mode", "shaping_time", "delays")
_PRESET = ("name", "length", "mode")


@dataclass
class RunConfig:
    """A validated configuration.  ``build()`` returns ``(model, torque, controller, numerics)``
    with exactly one of ``torque`` / ``controller`` not None."""

    title: str
    model: dict | None
    preset: dict | None
    torque: Torque | None
    controller: dict | None
    numerics: dict
    convergence: dict | None = None
    output: dict = field(default_factory=dict)
    source: str = "<string>"

    @property
    def closed_loop(self) -> bool:
        """True when the configuration runs a closed loop (a controller, or a preset without a torque)."""
        return self.controller is not None or (self.preset is not None and self.torque is None)

    def build_model(self):
        """The :class:`drill.DrillString` of ``[model]`` (or of the preset)."""
        if self.preset is not None:
            return self._preset()[0]
        from drill.model.drill_string import DrillString

        m = self.model
        kw: dict[str, Any] = {"bit_inertia": float(m["bit_inertia"]), "Gamma": float(m["Gamma"]),
                              "bit_friction": build_friction(m["bit_friction"], "model.bit_friction")}
        if "distributed_friction" in m:
            kw["distributed_friction"] = build_friction(m["distributed_friction"], "model.distributed_friction")
        for k in ("initial_velocity", "initial_strain", "initial_bit_velocity"):
            if k in m:
                kw[k] = float(m[k])
        try:
            if "sections" in m:
                return DrillString.from_sections([_build_section(s) for s in m["sections"]], **kw)
            return DrillString(length=float(m["length"]), density=float(m["density"]),
                               shear_modulus=float(m["shear_modulus"]), **kw)
        except ValueError as exc:
            raise ValueError(f"[model]: {exc}") from None

    def _preset(self):
        import drill.presets as presets

        p = dict(self.preset)
        name = p.pop("name")
        if name not in preset_names():  # never getattr on user input beyond the listed presets
            raise ValueError(f"preset.name = '{name}' is not one of {', '.join(preset_names())}")
        return getattr(presets, name)(**p)

    def build_controller(self, model=None):
        """The :class:`drill.FunnelController` of ``[controller]`` (or of the preset)."""
        if self.preset is not None and self.controller is None:
            return self._preset()[1]
        if self.controller is None:
            return None
        from drill.control.funnel import Funnel, FunnelController

        c = dict(self.controller)
        f = c.pop("funnel")
        psi = Funnel(a=float(f["a"]), b=float(f["b"]), d=float(f["d"]))
        try:
            return FunnelController(psi=psi, **c)
        except TypeError as exc:
            raise ValueError(f"[controller]: {exc}") from None

    def simulate_kwargs(self) -> dict:
        """Keyword arguments for :func:`drill.simulate` (numerics, torque or controller, model)."""
        if self.preset is not None:
            model, ctrl, cfg = self._preset()
            cfg = dict(cfg)
            cfg.update(self.numerics)
            if self.torque is not None:
                return {"model": model, "torque": self.torque, **cfg}
            cfg.setdefault("solver", "pde")
            return {"model": model, "controller": ctrl, **cfg}
        kw = {"model": self.build_model(), **self.numerics}
        if self.controller is not None:
            kw["controller"] = self.build_controller()
            kw.setdefault("solver", "pde")
        else:
            kw["torque"] = self.torque
        return kw


def read_top(data: Mapping, allowed) -> str:
    """The checks every configuration file starts with (a run, a sweep's base, a field case): a TOML
    table whose top-level keys are ``allowed``; returns its ``title`` (a string that renders on a
    figure, :func:`check_title`; "" when absent)."""
    if not isinstance(data, Mapping):
        raise ValueError("the configuration must be a TOML table")
    check_keys(data, allowed, "top level")
    title = data.get("title", "")
    if not isinstance(title, str):
        raise ValueError("title must be a string")
    check_title(title)
    return title


def parse_config(data: Mapping, source: str = "<string>") -> RunConfig:
    """Validate a configuration dict (as read from TOML)."""
    title = read_top(data, _TOP)
    model = _table(data, "model", "")
    preset = _table(data, "preset", "")
    if model is None and preset is None:
        raise ValueError("missing table [model] (or a [preset])")
    if model is not None and preset is not None:
        raise ValueError("give either [model] or [preset], not both")
    if model is not None:
        check_keys(model, _MODEL, "model")
        for k in ("bit_inertia", "Gamma"):
            read_number(model, k, "model", cond=">0")
        if "sections" in model:
            secs = model["sections"]
            if not isinstance(secs, list) or not secs:
                raise ValueError("model.sections must be a non-empty array of tables ([[model.sections]])")
            for k in ("length", "density", "shear_modulus"):
                if k in model:
                    raise ValueError(f"model.{k} must not be given together with model.sections "
                                     "(each section has its own)")
            model["sections"] = [_validate_section(s, f"model.sections[{i}]") for i, s in enumerate(secs)]
        else:
            for k in ("length", "density", "shear_modulus"):
                read_number(model, k, "model", cond=">0")
        for k in ("initial_velocity", "initial_strain", "initial_bit_velocity"):
            read_number(model, k, "model", required=False)
        bf = _table(model, "bit_friction", "model", required=True)
        model["bit_friction"] = _validate_friction(bf, "model.bit_friction")
        build_friction(model["bit_friction"], "model.bit_friction")  # parameters checked now, not at run time
        df = _table(model, "distributed_friction", "model")
        if df is not None:
            model["distributed_friction"] = _validate_friction(df, "model.distributed_friction")
            build_friction(model["distributed_friction"], "model.distributed_friction")
    if preset is not None:
        check_keys(preset, _PRESET, "preset")
        name = read_string(preset, "name", "preset", choices=preset_names())
        import drill.presets as presets

        takes = inspect.signature(getattr(presets, name)).parameters
        for k in preset:
            if k != "name" and k not in takes:
                raise ValueError(f"preset.{k} does not apply to preset '{name}' (it takes "
                                 f"{', '.join(takes) or 'no parameters'})")
        if "length" in preset:
            read_number(preset, "length", "preset", cond=">0")
        if "mode" in preset:
            read_string(preset, "mode", "preset", choices=("oracle", "measured"))

    tq = _table(data, "torque", "")
    ct = _table(data, "controller", "")
    if tq is not None and ct is not None:
        raise ValueError("give either [torque] (open loop) or [controller] (funnel loop), not both")
    if tq is None and ct is None and preset is None:
        raise ValueError("missing table [torque] (open loop) or [controller] (funnel loop)")
    torque = _validate_torque(tq) if tq is not None else None
    controller = None
    if ct is not None:
        if preset is not None:
            raise ValueError("[controller] cannot be combined with [preset]; use preset.mode to choose the mode")
        check_keys(ct, _CONTROLLER, "controller")
        f = _table(ct, "funnel", "controller", required=True)
        check_keys(f, ("a", "b", "d"), "controller.funnel")
        read_number(f, "a", "controller.funnel", cond=">=0")
        read_number(f, "b", "controller.funnel", cond=">=0")
        read_number(f, "d", "controller.funnel", cond=">0")
        ct["funnel"] = f
        read_number(ct, "yref", "controller")
        read_number(ct, "k", "controller", cond=">0")
        for k in ("alpha", "beta", "shaping_time"):
            read_number(ct, k, "controller", required=False, cond=">0")
        read_number(ct, "v_hat", "controller", required=False)
        read_string(ct, "mode", "controller", choices=("oracle", "measured"), required=False)
        read_string(ct, "delays", "controller", choices=("interpolate", "exact"), required=False)
        controller = ct

    nm = _table(data, "numerics", "") or {}
    check_keys(nm, _NUMERICS, "numerics")
    numerics: dict[str, Any] = {}
    if preset is None:
        numerics["T"] = float(read_number(nm, "T", "numerics", cond=">0"))
        numerics["dt"] = float(read_number(nm, "dt", "numerics", cond=">0"))
        if "cells" in nm or _grid_of_cells(nm):     # the staggered PDE grid needs them; layered, characteristics not
            numerics["cells"] = int(read_number(nm, "cells", "numerics", cond=">=1", integer=True))
    else:
        for k in ("T", "dt"):
            if k in nm:
                numerics[k] = float(read_number(nm, k, "numerics", cond=">0"))
        if "cells" in nm:
            numerics["cells"] = int(read_number(nm, "cells", "numerics", cond=">=1", integer=True))
    if "T" in numerics and "dt" in numerics and numerics["dt"] > numerics["T"]:
        raise ValueError(f"numerics.dt must be <= numerics.T, got dt={numerics['dt']} > T={numerics['T']}")
    if "scheme" in nm:
        sch = read_string(nm, "scheme", "numerics", choices=_SCHEMES)
        numerics["scheme"] = "euler" if sch == "implicit_euler" else sch
    if "solver" in nm:
        from drill.numerics.plant import solver_names   # the one registry of solver names

        numerics["solver"] = read_string(nm, "solver", "numerics", choices=solver_names())
    if "theta" in nm:
        th = read_number(nm, "theta", "numerics")
        if not 0.5 <= th <= 1.0:
            raise ValueError(f"numerics.theta must be in [0.5, 1], got {th}")
        numerics["theta"] = float(th)
    if "require_strong" in nm:
        rs = nm["require_strong"]
        if not isinstance(rs, bool):
            raise ValueError(f"numerics.require_strong must be true or false, got {rs!r}")
        if rs and (ct is not None or preset is not None):
            raise ValueError("numerics.require_strong applies to the open loop ([torque]) only")
        if rs:
            numerics["require_strong"] = True
    if "store_fields" in nm:
        sf = nm["store_fields"]
        if not isinstance(sf, int) or isinstance(sf, bool) or sf < 0:
            raise ValueError(f"numerics.store_fields must be an integer >= 0 (number of stored snapshots), got {sf!r}")
        numerics["store_fields"] = sf
    conv = _table(data, "convergence", "")
    out = _table(data, "output", "") or {}
    return RunConfig(title=title, model=model, preset=preset, torque=torque, controller=controller,
                     numerics=numerics, convergence=conv, output=out, source=source)


#: the deepest nesting of tables and arrays a config may have (a run config has 4 levels)
CONFIG_MAX_DEPTH = 32


def _depth(v, limit: int, level: int = 0) -> int:
    """The nesting depth of ``v`` (tables and arrays), iterative; stops counting past ``limit``."""
    deepest, stack = 0, [(v, level)]
    while stack:
        x, lv = stack.pop()
        deepest = max(deepest, lv)
        if deepest > limit:
            return deepest
        if isinstance(x, Mapping):
            stack.extend((y, lv + 1) for y in x.values())
        elif isinstance(x, list):
            stack.extend((y, lv + 1) for y in x)
    return deepest


def read_toml(path, what: str = "config file") -> dict:
    """The TOML table of the file ``path``, with the checks every config file gets before it is
    parsed (``drill simulate``, ``sweep``, ``converge``, ``fieldcase``): a regular file (a FIFO, a
    device or a directory is refused *before* it is opened, so nothing blocks), at most
    :data:`CONFIG_MAX_BYTES`, UTF-8 text, valid TOML, nested at most :data:`CONFIG_MAX_DEPTH`
    deep.  Every refusal is a ValueError naming the file (:func:`drill._io.show_path`: control
    characters escaped, an over-long path shortened)."""
    import os
    import stat

    name = show_path(path)
    try:
        st = os.stat(path)
    except FileNotFoundError:
        raise ValueError(f"{what} {name} does not exist") from None
    except OSError as exc:
        raise ValueError(f"{what} {name} cannot be read: {exc.strerror or exc}") from None
    if stat.S_ISDIR(st.st_mode):
        raise ValueError(f"{what} {name} is a directory, not a TOML file")
    if not stat.S_ISREG(st.st_mode):
        raise ValueError(f"{what} {name} is not a regular file (a FIFO, socket or device): not a TOML file")
    try:   # O_NONBLOCK: a FIFO swapped in after the check still cannot block the open
        fd = os.open(path, os.O_RDONLY | getattr(os, "O_NONBLOCK", 0))
    except OSError as exc:
        raise ValueError(f"{what} {name} cannot be read: {exc.strerror or exc}") from None
    with os.fdopen(fd, "rb") as fh:
        if not stat.S_ISREG(os.fstat(fd).st_mode):
            raise ValueError(f"{what} {name} is not a regular file: not a TOML file")
        if os.fstat(fd).st_size > CONFIG_MAX_BYTES:
            raise ValueError(f"{what} {name} is larger than {CONFIG_MAX_BYTES // 2**20} MB; not a config")
        try:   # in pieces: read(n) would allocate n bytes at once, whatever the file's size
            chunks, size = [], 0
            while size <= CONFIG_MAX_BYTES:
                piece = fh.read(1 << 16)
                if not piece:
                    break
                chunks.append(piece)
                size += len(piece)
            raw = b"".join(chunks)
        except OSError as exc:
            raise ValueError(f"{what} {name} cannot be read: {exc.strerror or exc}") from None
    if len(raw) > CONFIG_MAX_BYTES:
        raise ValueError(f"{what} {name} is larger than {CONFIG_MAX_BYTES // 2**20} MB; not a config")
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise ValueError(f"{what} {name} is not UTF-8 text (byte {exc.start}): not a TOML file") from None
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ValueError(f"{name} is not valid TOML: {exc}") from None
    except RecursionError:
        raise ValueError(f"{name} is not valid TOML: nested too deeply") from None
    if _depth(data, CONFIG_MAX_DEPTH) > CONFIG_MAX_DEPTH:
        raise ValueError(f"{what} {name} nests tables or arrays more than {CONFIG_MAX_DEPTH} deep; not a config")
    return data


def load_config(path: str) -> RunConfig:
    """Read (:func:`read_toml`) and validate a TOML configuration file."""
    data = read_toml(path)
    try:
        return parse_config(data, source=str(path))
    except ValueError as exc:
        raise ValueError(f"{show_path(path)}: {exc}") from None


# ----------------------------------------------------------------------------------------------
# writing TOML (configs generated by sweeps, tests)
# ----------------------------------------------------------------------------------------------
def _toml_plain(v, where: str):
    """``v`` with every mapping a ``dict`` with string keys and every tuple a list (what
    ``tomli_w`` writes); other values are passed through for ``tomli_w`` to check."""
    if isinstance(v, Mapping):
        return {str(k): _toml_plain(x, f"{where}.{k}") for k, x in v.items()}
    if isinstance(v, (list, tuple)):
        return [_toml_plain(x, f"{where}[{i}]") for i, x in enumerate(v)]
    return v


def dumps_toml(data: Mapping) -> str:
    """A configuration dict as TOML text (the inverse of :func:`parse_config`'s input), written by
    ``tomli_w`` (the writer paired with :mod:`tomllib`): scalars, strings (every control
    character escaped), arrays, nested tables ``[a.b]`` and arrays of tables (inline);
    ``tomllib.loads(dumps_toml(d)) == d`` for such dicts (floats round-trip exactly: ``tomli_w``
    writes ``repr``; NaN/inf as TOML ``nan``/``inf``/``-inf``).  Tuples are written as arrays and
    keys as ``str(key)``.  A value TOML cannot hold (None, a complex, a numpy integer, ...) is a
    ``ValueError`` naming it."""
    import tomli_w

    if not isinstance(data, Mapping):
        raise ValueError(f"dumps_toml: data must be a mapping, got {type(data).__name__}")
    try:
        return tomli_w.dumps(_toml_plain(data, "data"))
    except TypeError as exc:
        raise ValueError(f"dumps_toml: cannot write {exc}") from None
