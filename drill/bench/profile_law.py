"""The figure "inclination-dependent friction at the cost of one uniform law" (issue 25, item 1;
bench.json key ``profile_law_ratio``, target :data:`PROFILE_LAW_TARGET`).

A deviated well's distributed friction follows the inclination, so every node has its own level:
written as the documented callable ξ ↦ Coulomb(level(ξ), viscous), level(ξ) = m(1 + ½ sin 2πξ/ℓ),
against one uniform law Coulomb(m, viscous) of the same mean level m.  Both on the PDE plant
(``drill.simulate``, the banded step), ``cells`` cells, a top rotor (``top_inertia`` > 0), a PI
controller, ``steps`` steps of dt = 1e-3, the whole ``drill.simulate`` call timed (CPU, setup
included: sampling the callable, grouping the family, the tables).  The two runs alternate in one
process after one warm-up each (numba's kernels loaded); the figure is the median of the pairwise
CPU ratios (callable / uniform), with their spread.

The same figure with a non-monotone law (bench.json key ``profile_law_stribeck_ratio``, ``law``
"stribeck"): the callable ξ ↦ Stribeck(L(ξ), 0.7 L(ξ), 0.5, 0.01), L(ξ) the level above, whose
defect γ(ξ) = 0.6 L(ξ) − 0.01 varies along the string, against Stribeck(m, 0.7 m, 0.5, 0.01).
Before the family merged whatever its γ (:meth:`monotone.laws.ScalarLaw.defects`) it was one
group per node: 62× the uniform law (issue 25, found on a case the bench did not design).
"""
from __future__ import annotations

import math
import time
from typing import Callable

import numpy as np

__all__ = ["PROFILE_LAW_TARGET", "PROFILE_LAWS", "profile_law", "profile_model", "profile_law_figure", "profile_law_rows"]

#: the target of issue 25: the callable family at most 1.5× the CPU of one uniform law
PROFILE_LAW_TARGET = 1.5
#: the law classes of the figure: name -> (the law at level L, its description)
PROFILE_LAWS = {"coulomb": "Coulomb(L, viscous)", "stribeck": "Stribeck(L, 0.7 L, 0.5, viscous)"}


def _law(law: str, level: float, viscous: float):
    from drill.model.friction import Coulomb, Stribeck

    if law == "coulomb":
        return Coulomb(level, viscous)
    if law == "stribeck":
        return Stribeck(level, 0.7 * level, 0.5, viscous)
    raise ValueError(f"law must be one of {sorted(PROFILE_LAWS)}, got {law!r}")


def profile_model(kind: str, mean: float = 0.3, viscous: float = 0.01, length: float = 1.0, law: str = "coulomb"):
    """The benchmark string: ℓ = ρ = G = 1, J = 0.5, Γ = 1, bit Coulomb(0.5), top rotor J_t = 0.2,
    distributed friction of the class ``law`` (:data:`PROFILE_LAWS`), ``kind`` "uniform" (level
    ``mean``) or "inclination" (the callable ξ ↦ Law(mean(1 + ½ sin 2πξ/ℓ), ...))."""
    from drill.model.drill_string import DrillString
    from drill.model.friction import Coulomb

    _law(law, mean, viscous)                      # (validates ``law``)
    if kind == "uniform":
        fd = _law(law, mean, viscous)
    elif kind == "inclination":
        def fd(xi: float):
            return _law(law, mean * (1.0 + 0.5 * math.sin(2 * math.pi * xi / length)), viscous)
    else:
        raise ValueError(f"kind must be 'uniform' or 'inclination', got {kind!r}")
    return DrillString(length, 1.0, 1.0, 0.5, 1.0, Coulomb(0.5), distributed_friction=fd, top_inertia=0.2)


def profile_law(cells: int = 1000, steps: int = 2000, repeat: int = 3,
                log: Callable[[str], None] | None = None, law: str = "coulomb") -> dict:
    """CPU of the inclination-dependent run over the uniform run (module docstring): a dict with
    ``profile_law_ratio`` (median of the pairwise ratios), its min and max, the CPU seconds of
    both (medians), the setup and the largest difference of the bit velocities to the uniform run
    (the runs are different physics: a sanity figure, not a check), and the Newton iterations per
    step of the inclination run (median, max: ``result.params``).  ``law`` "stribeck": the keys
    start with ``profile_law_stribeck`` instead."""
    import drill
    from drill.control.controllers import PI

    dt = 1e-3
    T = steps * dt

    def run(kind):
        m = profile_model(kind, law=law)
        t0 = time.process_time()
        r = drill.simulate(m, controller=PI(1.0, 1.0, 0.5), T=T, dt=dt, cells=cells)
        return time.process_time() - t0, r

    for kind in ("uniform", "inclination"):       # warm-up: numba's kernels loaded, caches built
        run(kind)
    cu, ci, ratios = [], [], []
    ru = ri = None
    for _ in range(max(1, int(repeat))):
        a, ru = run("uniform")
        b, ri = run("inclination")
        cu.append(a)
        ci.append(b)
        ratios.append(b / a)
        if log is not None:
            log(f"profile law: uniform {a:.3f} s, inclination {b:.3f} s CPU, ratio {b / a:.3f}")
    k = "profile_law" if law == "coulomb" else f"profile_law_{law}"
    return {f"{k}_ratio": float(np.median(ratios)), f"{k}_ratio_min": float(min(ratios)),
            f"{k}_ratio_max": float(max(ratios)), f"{k}_uniform_cpu_s": float(np.median(cu)),
            f"{k}_inclination_cpu_s": float(np.median(ci)), f"{k}_cells": int(cells),
            f"{k}_steps": int(steps), f"{k}_target": PROFILE_LAW_TARGET, f"{k}_law": PROFILE_LAWS[law],
            f"{k}_newton_median": float(ri.params.get("newton_iterations_median", math.nan)),
            f"{k}_newton_max": float(ri.params.get("newton_iterations_max", math.nan)),
            f"{k}_bit_speed_end": [float(ru.y[-1]), float(ri.y[-1])]}


def profile_law_figure(cfg: dict, log: Callable[[str], None]) -> dict:
    """The bench section (:class:`drill.bench.cases.Figure`): :func:`profile_law` at ``pl_cells``
    (1000), ``pl_steps`` (2000), ``pl_repeat`` (3) of the scale, for Coulomb and for the
    non-monotone Stribeck law; bench.json keys ``profile_law_ratio``, ``profile_law_stribeck_ratio``
    and the details under ``profile_law`` and ``profile_law_stribeck``."""
    cells, steps = int(cfg.get("pl_cells", 1000)), int(cfg.get("pl_steps", 2000))
    out = {}
    for law in ("coulomb", "stribeck"):
        log(f"inclination-dependent {PROFILE_LAWS[law]} against one uniform law: {steps} steps at {cells} cells")
        d = profile_law(cells, steps, int(cfg.get("pl_repeat", 3)), log=log, law=law)
        k = "profile_law" if law == "coulomb" else f"profile_law_{law}"
        out[f"{k}_ratio"] = d[f"{k}_ratio"]
        out[k] = d
    return out


def profile_law_rows(d: dict, add) -> None:
    """The figures-table rows of :func:`profile_law_figure`."""
    for law, tag in (("coulomb", "25b"), ("stribeck", "25b'")):
        k = "profile_law" if law == "coulomb" else f"profile_law_{law}"
        if k not in d:
            continue
        p = d[k]
        add(tag, f"inclination-dependent friction (callable ξ ↦ {PROFILE_LAWS[law]} at L = level(ξ)), PDE plant, "
            f"{p[f'{k}_cells']} cells, top rotor, PI, {p[f'{k}_steps']} steps: CPU / one uniform law",
            f"≤ {PROFILE_LAW_TARGET:g} ×", f"{p[f'{k}_ratio']:.2f} × (pairs {p[f'{k}_ratio_min']:.2f}–"
            f"{p[f'{k}_ratio_max']:.2f}; uniform {p[f'{k}_uniform_cpu_s']:.2f} s)",
            p[f"{k}_ratio"] <= PROFILE_LAW_TARGET)


if __name__ == "__main__":                          # python -m drill.bench.profile_law [cells steps repeat]
    import json
    import sys

    args = [int(a) for a in sys.argv[1:4]]
    law = sys.argv[4] if len(sys.argv) > 4 else "coulomb"     # [cells steps repeat law]
    print(json.dumps(profile_law(*args, log=print, law=law), indent=1))
