"""The field case's TOML file and the ``drill fieldcase`` study (:mod:`drill.studies.fieldcase` runs it).

TOML schema (``experiments/configs/well_b.toml``; every key is checked, errors name it)::

    title = "..."
    [wellbore]
    md = [0.0, 500.0, 1600.0, 2500.0]           # survey stations [m]
    inclination_deg = [0.0, 0.0, 60.0, 60.0]
    # azimuth_deg = [...]                        # optional (minimum curvature)
    mud_density = 0.0                            # kg/m³ (buoyancy), optional
    gravity = 9.81                               # m/s², optional (9.80665)
    collars = "averaged"                         # or "pieces": sections with pieces are split
    [[wellbore.sections]]                        # from the top down
    name = "drill pipe"
    length = 2270.0
    outer_diameter = 0.146529
    inner_diameter = 0.123024
    density = 7850.0
    shear_modulus = 61e9
    fill = true                                  # this section takes up the length change of "pieces"
    [[wellbore.sections]]
    name = "collars"
    length = 230.0                               # the averaged section's length
    shear_modulus = 67e9
    pieces = [{ length = 48.70, outer_diameter = 0.150473, inner_diameter = 0.096207 }, ...]
    [field]
    mu_static = 0.3
    f_rat = 0.65                                 # kinetic/static
    law = "stribeck"                             # or "coulomb" (kinetic level, monotone)
    v_scale = 0.5                                # rad/s, the drop's velocity scale (stribeck)
    viscous = 0.0                                # N m s/m per metre
    side_force = "soft"                          # or "johancsik"
    bit_inertia = 1.0                            # kg m²
    top_inertia = 2900.0                         # kg m²
    kp = 38e3                                    # N m per rad/s
    ki = 100e3                                   # N m per rad
    rpm = 40.0                                   # set-point
    filter_time = 1.0                            # s
    [numerics]
    T = 60.0
    dt = 4e-3
    solver = "layered"                           # or "pde" (with cells)
    cells = 250
    [output]
    window = [30.0, 60.0]                        # measurement window [s] (default: the second half)
    stick_speed = 0.2                            # rad/s: |bit speed| <= this is stuck (default 5 % of ω_TD)
    slip_speed = 2.0                             # rad/s: a slip onset needs this speed (default ω_TD/2)
    snapshot_every = 0.05                        # s between stored profiles
"""
from __future__ import annotations

from dataclasses import replace
from typing import Mapping

import numpy as np

from drill.model.wellbore import STANDARD_GRAVITY, Survey, Tubular, Wellbore, average_tubulars
from drill.studies.config import check_keys, read_number, read_string, read_toml, read_top
from drill.studies.fieldcase import FieldCase, FieldCaseResult, run_fieldcase

__all__ = ["parse_fieldcase", "load_fieldcase", "fieldcase_study", "QUICK"]


# ----------------------------------------------------------------------------------------------
# the TOML file
# ----------------------------------------------------------------------------------------------
_TOP = ("title", "wellbore", "field", "numerics", "output")
_WELLBORE = ("md", "inclination_deg", "azimuth_deg", "mud_density", "gravity", "collars", "sections")
_SECTION = ("name", "length", "outer_diameter", "inner_diameter", "density", "shear_modulus", "fill", "pieces")
_PIECE = ("name", "length", "outer_diameter", "inner_diameter")
_FIELD = ("mu_static", "f_rat", "law", "v_scale", "viscous", "side_force", "bit_inertia", "top_inertia", "kp", "ki",
          "rpm", "filter_time", "bit_tension")
_NUMERICS = ("T", "dt", "cells", "solver")
_OUTPUT = ("window", "stick_speed", "slip_speed", "snapshot_every")


def _numbers(d: Mapping, key: str, where: str) -> list[float]:
    v = d.get(key)
    if not isinstance(v, list) or len(v) < 2:
        raise ValueError(f"{where}.{key} must be an array of at least 2 numbers")
    return [float(read_number({key: x}, key, f"{where}[{i}]")) for i, x in enumerate(v)]


def _tubulars(wb: Mapping, mud: float) -> list[Tubular]:
    secs = wb.get("sections")
    if not isinstance(secs, list) or not secs:
        raise ValueError("wellbore.sections must be a non-empty array of tables ([[wellbore.sections]])")
    mode = read_string(wb, "collars", "wellbore", choices=("averaged", "pieces"), required=False, default="averaged")
    out, fill_idx, fill_n = [], None, 0
    for i, s in enumerate(secs):
        w = f"wellbore.sections[{i}]"
        if not isinstance(s, Mapping):
            raise ValueError(f"{w} must be a table")
        check_keys(s, _SECTION, w)
        name = s.get("name", "")
        if not isinstance(name, str):
            raise ValueError(f"{w}.name must be a string")
        length = float(read_number(s, "length", w, cond=">0"))
        rho = float(read_number(s, "density", w, required=False, default=7850.0, cond=">0"))
        G = float(read_number(s, "shear_modulus", w, cond=">0"))
        fill = s.get("fill", False)
        if not isinstance(fill, bool):
            raise ValueError(f"{w}.fill must be true or false")
        if fill:
            fill_idx, fill_n = len(out), fill_n + 1
        if "pieces" in s:
            for k in ("outer_diameter", "inner_diameter"):
                if k in s:
                    raise ValueError(f"{w}: give either pieces or {k}, not both")
            ps = s["pieces"]
            if not isinstance(ps, list) or not ps:
                raise ValueError(f"{w}.pieces must be a non-empty array of tables")
            pieces = []
            for j, p in enumerate(ps):
                pw = f"{w}.pieces[{j}]"
                if not isinstance(p, Mapping):
                    raise ValueError(f"{pw} must be a table")
                check_keys(p, _PIECE, pw)
                pieces.append(Tubular(float(read_number(p, "length", pw, cond=">0")),
                                      float(read_number(p, "outer_diameter", pw, cond=">0")),
                                      float(read_number(p, "inner_diameter", pw, cond=">=0")), rho, G, mud,
                                      name=str(p.get("name", f"{name} {j + 1}"))))
            if mode == "averaged":
                out.append(average_tubulars(pieces, length=length, name=name))
            else:
                out.extend(pieces)
        else:
            out.append(Tubular(length, float(read_number(s, "outer_diameter", w, cond=">0")),
                               float(read_number(s, "inner_diameter", w, required=False, default=0.0, cond=">=0")),
                               rho, G, mud, name=name))
    if fill_n > 1:
        raise ValueError("wellbore.sections: at most one section may have fill = true")
    if mode == "pieces" and fill_idx is not None:
        nominal = sum(float(s["length"]) for s in secs)
        change = sum(t.length for t in out) - nominal
        f = out[fill_idx]
        if not f.length - change > 0:
            raise ValueError(f"wellbore.sections[{fill_idx}] (fill) cannot take up {change:g} m of length")
        out[fill_idx] = replace(f, length=f.length - change)
    return out


def parse_fieldcase(data: Mapping, source: str = "<string>") -> FieldCase:
    """A :class:`FieldCase` from a TOML dict (module docstring); errors name the key."""
    title = read_top(data, _TOP)          # the title is checked to render, as for every config
    wb = data.get("wellbore")
    if not isinstance(wb, Mapping):
        raise ValueError("missing table [wellbore]")
    check_keys(wb, _WELLBORE, "wellbore")
    md = _numbers(wb, "md", "wellbore")
    inc = _numbers(wb, "inclination_deg", "wellbore")
    az = _numbers(wb, "azimuth_deg", "wellbore") if "azimuth_deg" in wb else None
    mud = float(read_number(wb, "mud_density", "wellbore", required=False, default=0.0, cond=">=0"))
    g = float(read_number(wb, "gravity", "wellbore", required=False, default=STANDARD_GRAVITY, cond=">0"))
    survey = Survey(md, inc, az)
    tubulars = _tubulars(wb, mud)
    fd = data.get("field")
    if not isinstance(fd, Mapping):
        raise ValueError("missing table [field]")
    check_keys(fd, _FIELD, "field")
    num = lambda k, d, c=">0": float(read_number(fd, k, "field", required=False, default=d, cond=c))  # noqa: E731
    f_rat = num("f_rat", 1.0)
    law = read_string(fd, "law", "field", choices=("coulomb", "stribeck"), required=False,
                      default="coulomb" if f_rat == 1.0 else "stribeck")
    wellbore = Wellbore(survey, tubulars, mu_static=float(read_number(fd, "mu_static", "field", cond=">=0")),
                        f_rat=f_rat, v_scale=num("v_scale", 0.5),
                        form=read_string(fd, "side_force", "field", choices=("soft", "johancsik"), required=False,
                                         default="soft"),
                        bit_tension=float(read_number(fd, "bit_tension", "field", required=False, default=0.0)), g=g)
    nm = data.get("numerics", {})
    if not isinstance(nm, Mapping):
        raise ValueError("numerics must be a table")
    check_keys(nm, _NUMERICS, "numerics")
    out = data.get("output", {})
    if not isinstance(out, Mapping):
        raise ValueError("output must be a table")
    check_keys(out, _OUTPUT, "output")
    window = None
    if "window" in out:
        w = _numbers(out, "window", "output")
        if len(w) != 2 or not w[0] < w[1]:
            raise ValueError(f"output.window must be [t0, t1] with t0 < t1, got {out['window']!r}")
        window = (w[0], w[1])
    from drill.numerics.plant import solver_names

    T = float(read_number(nm, "T", "numerics", required=False, default=60.0, cond=">0"))
    cells = nm.get("cells", 250)
    if cells is not None:
        cells = int(read_number(nm, "cells", "numerics", required=False, default=250, cond=">=1", integer=True))
    return FieldCase(wellbore=wellbore, top_inertia=num("top_inertia", 2900.0, ">=0"), bit_inertia=num("bit_inertia", 1.0),
                     kp=num("kp", 38e3, ">=0"), ki=num("ki", 100e3, ">=0"), rpm=num("rpm", 40.0),
                     filter_time=num("filter_time", 1.0), law=law, viscous=num("viscous", 0.0, ">=0"), T=T,
                     dt=float(read_number(nm, "dt", "numerics", required=False, default=4e-3, cond=">0")), cells=cells,
                     solver=read_string(nm, "solver", "numerics", choices=solver_names(), required=False,
                                        default="layered"),
                     window=window,
                     stick_speed=(float(read_number(out, "stick_speed", "output", cond=">0")) if "stick_speed" in out
                                  else None),
                     slip_speed=(float(read_number(out, "slip_speed", "output", cond=">0")) if "slip_speed" in out
                                 else None),
                     snapshot_every=float(read_number(out, "snapshot_every", "output", required=False, default=0.05,
                                                      cond=">0")),
                     title=title)


def load_fieldcase(path: str) -> FieldCase:
    """Read and validate a field-case TOML file (module docstring)."""
    data = read_toml(path, "field-case config")   # a regular file, at most 16 MB, UTF-8, TOML, not nested deep
    try:
        return parse_fieldcase(data, source=str(path))
    except ValueError as exc:
        raise ValueError(f"{path}: {exc}") from None


# ----------------------------------------------------------------------------------------------
# the command's study: run, write, report
# ----------------------------------------------------------------------------------------------
#: ``--quick``: a coarse grid and a short horizon (the same physics; for a smoke test): T = 12 s, dt = 0.02 s
#: (45 layered cells), 50 PDE cells
QUICK = dict(T=12.0, dt=0.02, cells=50)


def fieldcase_study(config: str, out: str, *, quick: bool = False, **overrides) -> tuple[dict, FieldCaseResult]:
    """``drill fieldcase CONFIG --out DIR``: run the case of ``config`` (a TOML path or a
    :class:`FieldCase`) and write to ``out`` (one output set, :func:`drill._io.output_set`):
    ``summary.json`` (analytics, measured band, period, stuck fraction, the plant, the status),
    ``timeseries.csv`` (t, motor torque, top and bit speed, set-point), ``profiles.npz`` (the stored
    profiles), ``startup.png`` and ``profiles.png``.  Returns (summary, result); a failed run is written
    too (status "failed" and the reason) — the command then exits 1."""
    import os

    from drill._io import atomic_write, dump_json, output_lock, output_set, provenance, write_csv
    from drill.plotting.fieldcase import plot_profiles, plot_startup

    case = config if isinstance(config, FieldCase) else load_fieldcase(config)
    kw = dict(QUICK) if quick else {}
    if quick and case.window is not None:
        kw["window"] = None
    kw.update({k: v for k, v in overrides.items() if v is not None})
    res = run_fieldcase(case, **kw)
    summary = res.summary()
    summary["quick"] = bool(quick)
    summary["provenance"] = provenance(read_toml(config, "field-case config") if not isinstance(config, FieldCase)
                                       else repr(config), config_path=None if isinstance(config, FieldCase)
                                       else os.path.abspath(config), quick=bool(quick), overrides=kw)
    with output_lock(out, "drill fieldcase"), output_set(out) as stage:
        with atomic_write(os.path.join(stage, "summary.json"), "w") as fh:
            dump_json(summary, fh)
        cols = ("t_s", "motor_torque_Nm", "top_speed_rad_s", "bit_speed_rad_s", "target_rad_s")
        data = (res.t, res.motor_torque, res.top_speed, res.bit_speed, res.target)
        write_csv(os.path.join(stage, "timeseries.csv"),
                  [dict(zip(cols, map(float, row))) for row in zip(*data)], cols)
        np.savez_compressed(os.path.join(stage, "profiles.npz"), t=res.snap_t, xi_torque=res.xi_torque,
                            xi_speed=res.xi_speed, torque=res.torque_profiles, speed=res.speed_profiles)
        if res.t.size > 1:
            plot_startup(res, os.path.join(stage, "startup.png"))
            plot_profiles(res, os.path.join(stage, "profiles.png"))
    return summary, res
