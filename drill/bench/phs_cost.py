"""Cost per cell-step of the monotone.phs examples against the drill string's friction-free step
(issue 27): one function, :func:`phs_cost`, for the bench to call; ratios measured in one run.

Each example is stepped with :meth:`monotone.phs.PHSStepper.step` (implicit Euler, its port
relations / diode / valve active) at about ``unknowns`` unknowns; the peer is the drill string's
compiled friction-free step (:meth:`drill.numerics.stepper.Stepper.compile`, Coulomb bit, no F_d)
on a string with the same number of unknowns (2N + 1).  CPU time per step, median of
``repeats`` runs of ``steps`` steps, divided by the number of unknowns: seconds per unknown-step;
``ratio`` = example / drill string per unknown-step, the median of the ratios of runs taken in
turn (example, string, example, ...: the pairing keeps it meaningful when the machine's speed drifts).
"""
from __future__ import annotations

import numpy as np

from drill.bench.timing import alternating

__all__ = ["phs_cost", "phs_figure", "phs_rows", "PHS_TARGET"]

#: issue 27: cost per cell-step of each example within 3x of the drill string's friction-free step
PHS_TARGET = 3.0


def _run(step, steps: int):
    def run():
        for k in range(steps):
            step(k)
    return run


def _examples() -> dict:
    """The four examples as cases {name: (system, unknowns per cell, input amplitude, h(N), y0(disc))}."""
    from monotone import Coulomb
    from monotone.phs.examples.drill_string import drill_string
    from monotone.phs.examples.timoshenko import timoshenko_beam
    from monotone.phs.examples.transmission_line import transmission_line
    from monotone.phs.examples.water_hammer import pipe

    beam, water = timoshenko_beam(damper=500.0), pipe(outlet="check", inlet_input=True)
    zero = lambda d: np.zeros(d.dim)
    return {
        "A_drill_string": (drill_string(1.0, 1.0, 1.0, 1.0, 1.0, Coulomb(0.5, 0.1)), 2, -1.0, lambda N: 1.0 / N, zero),
        "B_transmission_line": (transmission_line(), 2, 1.0, lambda N: 1.0 / N, zero),
        "C_timoshenko": (beam, 4, 0.0, lambda N: (beam.length / N) / 3000.0,
                         lambda d: d.state(effort=lambda x: np.full(d.k, 1e3))),
        "D_water_hammer": (water, 2, -1e5, lambda N: (water.length / N) / 1483.0, zero),
    }


def phs_cost(unknowns: int = 2001, steps: int = 200, repeats: int = 5, cases: dict | None = None) -> dict:
    """{example: {"unknowns", "s_per_unknown_step", "ratio"}} and "drill_string" (the peer),
    measured in one run (module docstring): CPU seconds of ``steps`` steps, example and string run in
    turn ``repeats`` times (:func:`drill.bench.timing.alternating`); ``ratio`` the median of the
    pairwise ratios, ``ratio_spread`` their range.  ``cases``: other systems {name: (system,
    unknowns per cell, input amplitude, h(N), y0(disc))} (default: the four examples)."""
    from drill.model.drill_string import DrillString
    from drill.numerics.grid import StaggeredGrid
    from drill.numerics.stepper import Stepper
    from monotone import Coulomb
    from monotone.phs import PHSStepper, StaggeredPHS

    if int(unknowns) != unknowns or unknowns < 41:
        raise ValueError(f"unknowns must be an integer >= 41, got {unknowns}")
    out: dict = {}
    # the peer: the drill string's compiled friction-free step
    Nd = (int(unknowns) - 1) // 2
    ds = DrillString(1.0, 1.0, 1.0, 1.0, 1.0, Coulomb(0.5, 0.1))
    st = Stepper(StaggeredGrid(ds, Nd))
    h = 1.0 / Nd
    lean = st.compile(h)
    lean.reset(st.initial_state())
    t = [0.0]

    def drill_step(k):
        t[0] += h
        lean.step(t[0], -np.sin(t[0]))

    out["drill_string"] = {"unknowns": 2 * Nd + 1}
    peer_runs: list[float] = []
    for name, (system, per_cell, amp, h_of, y0_of) in (_examples() if cases is None else cases).items():
        N = max(10, int(unknowns) // per_cell)
        d = StaggeredPHS(system, N)
        ps = PHSStepper(d, 1.0)
        hh = float(h_of(N))
        y = [y0_of(d)]

        def step(k, ps=ps, y=y, hh=hh, amp=amp, m=d.m):
            u = np.full(m, amp * np.sin(0.1 * k))
            y[0] = ps.step(y[0], u, u, hh)[0]

        ps.factor(hh)
        step(0)
        cpu, _ = alternating({"example": _run(step, steps), "string": _run(drill_step, steps)}, repeats)
        ta, tb = float(np.median(cpu["example"])) / steps, float(np.median(cpu["string"])) / steps
        pairs = [a / b for a, b in zip(cpu["example"], cpu["string"]) if b > 0]
        peer_runs += [c / steps for c in cpu["string"]]
        # per unknown-step: the example's unknowns d.dim against the string's 2Nd + 1
        scale = (2 * Nd + 1) / d.dim
        out[name] = {"unknowns": d.dim, "s_per_unknown_step": ta / d.dim,
                     "ratio": float(np.median(pairs)) * scale,
                     "ratio_spread": [min(pairs) * scale, max(pairs) * scale]}
    out["drill_string"]["s_per_unknown_step"] = float(np.median(peer_runs)) / (2 * Nd + 1)
    out["drill_string"]["ratio"] = 1.0
    return out


def phs_figure(cfg: dict, log) -> dict:
    """The section "phs_cost" of ``drill bench``: :func:`phs_cost` at the scale's size
    (``phs_unknowns``, ``phs_steps``, ``phs_repeats``) and the largest ratio of the four examples."""
    out = phs_cost(int(cfg.get("phs_unknowns", 2001)), int(cfg.get("phs_steps", 200)), int(cfg.get("phs_repeats", 5)))
    worst = max(v["ratio"] for k, v in out.items() if k != "drill_string")
    log(f"phs_cost: worst example / drill string per unknown-step {worst:.3g}")
    return {"phs_cost": out, "phs_cost_ratio_max": worst}


def phs_rows(d: dict, add) -> None:
    """One line per example of the figures table (issue 27: within 3x)."""
    s = d.get("phs_cost")
    if not s:
        return
    for name, v in s.items():
        if name == "drill_string":
            continue
        lo, hi = v["ratio_spread"]
        add("27", f"monotone.phs {name}: CPU per unknown-step / drill string's friction-free step "
                  f"({v['unknowns']} unknowns)", f"≤ {PHS_TARGET:g}",
            f"{v['ratio']:.3g} (pairs {lo:.3g}–{hi:.3g})", v["ratio"] <= PHS_TARGET)


if __name__ == "__main__":
    import json

    print(json.dumps(phs_cost(), indent=1))
