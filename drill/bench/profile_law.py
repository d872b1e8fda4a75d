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
"""
from __future__ import annotations

import math
import time
from typing import Callable

import numpy as np

__all__ = ["PROFILE_LAW_TARGET", "profile_law", "profile_model", "profile_law_figure", "profile_law_rows"]

#: the target of issue 25: the callable family at most 1.5× the CPU of one uniform law
PROFILE_LAW_TARGET = 1.5


def profile_model(kind: str, mean: float = 0.3, viscous: float = 0.01, length: float = 1.0):
    """The benchmark string: ℓ = ρ = G = 1, J = 0.5, Γ = 1, bit Coulomb(0.5), top rotor J_t = 0.2,
    distributed Coulomb friction, ``kind`` "uniform" (level ``mean``) or "inclination" (the
    callable ξ ↦ Coulomb(mean(1 + ½ sin 2πξ/ℓ), viscous))."""
    from drill.model.drill_string import DrillString
    from drill.model.friction import Coulomb

    if kind == "uniform":
        fd = Coulomb(mean, viscous)
    elif kind == "inclination":
        def fd(xi: float):
            return Coulomb(mean * (1.0 + 0.5 * math.sin(2 * math.pi * xi / length)), viscous)
    else:
        raise ValueError(f"kind must be 'uniform' or 'inclination', got {kind!r}")
    return DrillString(length, 1.0, 1.0, 0.5, 1.0, Coulomb(0.5), distributed_friction=fd, top_inertia=0.2)


def profile_law(cells: int = 1000, steps: int = 2000, repeat: int = 3,
                log: Callable[[str], None] | None = None) -> dict:
    """CPU of the inclination-dependent run over the uniform run (module docstring): a dict with
    ``profile_law_ratio`` (median of the pairwise ratios), its min and max, the CPU seconds of
    both (medians), the setup and the largest difference of the bit velocities to the uniform run
    (the runs are different physics: a sanity figure, not a check)."""
    import drill
    from drill.control.controllers import PI

    dt = 1e-3
    T = steps * dt

    def run(kind):
        m = profile_model(kind)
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
    return {"profile_law_ratio": float(np.median(ratios)), "profile_law_ratio_min": float(min(ratios)),
            "profile_law_ratio_max": float(max(ratios)), "profile_law_uniform_cpu_s": float(np.median(cu)),
            "profile_law_inclination_cpu_s": float(np.median(ci)), "profile_law_cells": int(cells),
            "profile_law_steps": int(steps), "profile_law_target": PROFILE_LAW_TARGET,
            "profile_law_bit_speed_end": [float(ru.y[-1]), float(ri.y[-1])]}


def profile_law_figure(cfg: dict, log: Callable[[str], None]) -> dict:
    """The bench section (:class:`drill.bench.cases.Figure`): :func:`profile_law` at ``pl_cells``
    (1000), ``pl_steps`` (2000), ``pl_repeat`` (3) of the scale; bench.json key ``profile_law_ratio``
    and the details under ``profile_law``."""
    cells, steps = int(cfg.get("pl_cells", 1000)), int(cfg.get("pl_steps", 2000))
    log(f"inclination-dependent friction against one uniform law: {steps} steps at {cells} cells")
    d = profile_law(cells, steps, int(cfg.get("pl_repeat", 3)), log=log)
    return {"profile_law_ratio": d["profile_law_ratio"], "profile_law": d}


def profile_law_rows(d: dict, add) -> None:
    """The figures-table row of :func:`profile_law_figure`."""
    if "profile_law" not in d:
        return
    p = d["profile_law"]
    add("25b", f"inclination-dependent friction (callable ξ ↦ Coulomb(level(ξ))), PDE plant, {p['profile_law_cells']} "
        f"cells, top rotor, PI, {p['profile_law_steps']} steps: CPU / one uniform law",
        f"≤ {PROFILE_LAW_TARGET:g} ×", f"{p['profile_law_ratio']:.2f} × (pairs {p['profile_law_ratio_min']:.2f}–"
        f"{p['profile_law_ratio_max']:.2f}; uniform {p['profile_law_uniform_cpu_s']:.2f} s)",
        p["profile_law_ratio"] <= PROFILE_LAW_TARGET)


if __name__ == "__main__":                          # python -m drill.bench.profile_law [cells steps repeat]
    import json
    import sys

    args = [int(a) for a in sys.argv[1:4]]
    print(json.dumps(profile_law(*args, log=print), indent=1))
