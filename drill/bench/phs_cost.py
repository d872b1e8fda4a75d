"""Cost per cell-step of the monotone.phs examples against the drill string's friction-free step
(issue 27): one function, :func:`phs_cost`, for the bench to call; ratios measured in one run.

Each example is stepped with :meth:`monotone.phs.PHSStepper.step` (implicit Euler, its port
relations / diode / valve active) at about ``unknowns`` unknowns; the peer is the drill string's
compiled friction-free step (:meth:`drill.numerics.stepper.Stepper.compile`, Coulomb bit, no F_d)
on a string with the same number of unknowns (2N + 1).  Wall time per step, median of
``repeats`` runs of ``steps`` steps, divided by the number of unknowns: seconds per unknown-step;
``ratio`` = example / drill string per unknown-step, the median of the ratios of runs taken in
turn (example, string, example, ...: the pairing keeps it meaningful when the machine's speed drifts).
"""
from __future__ import annotations

import time

import numpy as np

__all__ = ["phs_cost"]


def _per_step(step, steps: int) -> float:
    t0 = time.perf_counter()
    for k in range(steps):
        step(k)
    return (time.perf_counter() - t0) / steps


def _paired(a, b, steps: int, repeats: int) -> tuple[float, float, float]:
    """Runs of a and b in turn (a b a b ...): (median a, median b, median of the pairwise ratios a/b)."""
    ta, tb = [], []
    for _ in range(repeats):
        ta.append(_per_step(a, steps))
        tb.append(_per_step(b, steps))
    ta, tb = np.array(ta), np.array(tb)
    return float(np.median(ta)), float(np.median(tb)), float(np.median(ta / tb))


def _median_step(step, steps: int, repeats: int) -> float:
    return float(np.median([_per_step(step, steps) for _ in range(repeats)]))


def phs_cost(unknowns: int = 2001, steps: int = 200, repeats: int = 5) -> dict:
    """{example: {"unknowns", "s_per_unknown_step", "ratio"}} and "drill_string" (the peer),
    measured in one run (module docstring)."""
    from drill.model.drill_string import DrillString
    from drill.numerics.grid import StaggeredGrid
    from drill.numerics.stepper import Stepper
    from monotone import Coulomb
    from monotone.phs import PHSStepper, StaggeredPHS
    from monotone.phs.examples.drill_string import drill_string
    from monotone.phs.examples.timoshenko import timoshenko_beam
    from monotone.phs.examples.transmission_line import transmission_line
    from monotone.phs.examples.water_hammer import pipe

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

    peer = _median_step(drill_step, steps, repeats) / (2 * Nd + 1)
    out["drill_string"] = {"unknowns": 2 * Nd + 1, "s_per_unknown_step": peer, "ratio": 1.0}
    cases = {
        "A_drill_string": (drill_string(1.0, 1.0, 1.0, 1.0, 1.0, Coulomb(0.5, 0.1)), 2, -1.0),
        "B_transmission_line": (transmission_line(), 2, 1.0),
        "C_timoshenko": (timoshenko_beam(damper=500.0), 4, 0.0),
        "D_water_hammer": (pipe(outlet="check", inlet_input=True), 2, -1e5),
    }
    for name, (system, per_cell, amp) in cases.items():
        N = max(10, int(unknowns) // per_cell)
        d = StaggeredPHS(system, N)
        ps = PHSStepper(d, 1.0)
        hh = (system.length / N) / 3000.0 if name.startswith("C") else ((system.length / N) / 1483.0 if name.startswith("D")
                                                                          else 1.0 / N)
        y = [d.state(effort=lambda x: np.full(d.k, 1e3)) if name.startswith("C") else np.zeros(d.dim)]
        uo = np.zeros(d.m)

        def step(k, ps=ps, y=y, hh=hh, amp=amp, m=d.m):
            u = np.full(m, amp * np.sin(0.1 * k))
            y[0] = ps.step(y[0], u, u, hh)[0]

        ps.factor(hh)
        step(0)
        ta, tb, ratio = _paired(step, drill_step, steps, repeats)
        # per unknown-step: the example's unknowns d.dim against the string's 2Nd + 1
        out[name] = {"unknowns": d.dim, "s_per_unknown_step": ta / d.dim,
                     "ratio": ratio * (2 * Nd + 1) / d.dim}
    return out


if __name__ == "__main__":
    import json

    print(json.dumps(phs_cost(), indent=1))
