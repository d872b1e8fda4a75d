"""Convergence of a field start-up (:mod:`drill.studies.fieldcase`) under refinement: in the step dt on the
layered plant, in cells on the PDE plant (issue 24, verification).

The compared quantities are the time series of the run, the motor torque −u(t) and the top and bit speeds
z(t), y(t), on nested time grids (every coarse sample is a fine one); the distance between two levels is the
relative sup norm over the coarse samples, max_j |q(t_j) − q_ref(t_j)| / max_j |q_ref(t_j)|, and the
observed orders are :func:`monotone.evolution.observed_orders` of the distances between successive levels
(``differences``; ``differences_l1`` in the time-L¹ norm) and of the distances to the finest level (``errors``).

The layered plant rounds every section to whole cells of travel time dt (:func:`drill.numerics.layered.layering`):
its string changes with dt by Δτ_i = N_i dt − τ_i, |Δτ_i| <= dt/2, erratically in dt, so a refinement of a
string whose section travel times are not commensurate converges to a sequence of different strings.
:func:`commensurate_case` gives the string the layering builds at one step dt0 (lengths N_i c_i dt0); on it
every dt0/2^k is exact (Δτ_i = 0) and the refinement is one problem.
"""
from __future__ import annotations

from dataclasses import dataclass, field, replace
from typing import Sequence

import numpy as np

from drill.studies.fieldcase import FieldCase, FieldCaseResult, run_fieldcase
from monotone.evolution import observed_orders

__all__ = ["QUANTITIES", "commensurate_case", "relative_distance", "FieldConvergence", "field_convergence"]

#: the compared series of a run (attributes of :class:`FieldCaseResult`)
QUANTITIES = ("motor_torque", "top_speed", "bit_speed")


def commensurate_case(case: FieldCase, dt0: float) -> FieldCase:
    """``case`` with each tubular's length replaced by N_i c_i dt0, N_i = round(τ_i/dt0) (the string the layered
    plant runs for ``case`` at the step dt0): the section travel times are whole multiples of dt0, so the
    layering at dt0/2^k changes no length.  Survey, friction factors and drive are those of ``case``."""
    from drill.model.wellbore import Wellbore
    from drill.numerics.layered import layering

    wb = case.wellbore
    lay = layering(case.model(), dt0)
    tubs = [replace(t, length=float(n * c * dt0)) for t, n, c in zip(wb.tubulars, lay["cells"], lay["wave_speed"])]
    wb2 = Wellbore(wb.survey, tubs, mu_static=wb.mu_static, f_rat=wb.f_rat, v_scale=wb.v_scale, form=wb.form,
                   bit_tension=wb.bit_tension, g=wb.g)
    return replace(case, wellbore=wb2, title=f"{case.title} (commensurate at dt0 = {dt0:.6g} s)")


def relative_distance(a: np.ndarray, t_a: np.ndarray, b: np.ndarray, t_b: np.ndarray, norm: str = "sup") -> float:
    """max_j |a(t_j) − b(t_j)| / max_j |b(t_j)| (``norm="sup"``) or Σ_j |a − b|(t_j) / Σ_j |b(t_j)| (``"l1"``, the
    time mean) over the samples t_j of ``t_a``, which must be samples of ``t_b`` (nested grids: t_b's step
    divides t_a's); ValueError otherwise."""
    if norm not in ("sup", "l1"):
        raise ValueError(f"norm must be 'sup' or 'l1', got {norm!r}")
    t_a, t_b = np.asarray(t_a, float), np.asarray(t_b, float)
    s = int(round((t_a[1] - t_a[0]) / (t_b[1] - t_b[0])))
    bs = np.asarray(b, float)[::s]
    ts = t_b[::s]
    if s < 1 or ts.size != t_a.size or np.max(np.abs(ts - t_a)) > 1e-9 * max(1.0, t_a[-1]):
        raise ValueError("the time grids are not nested (the finer step must divide the coarser, same horizon)")
    d = np.abs(np.asarray(a, float) - bs)
    if norm == "l1":
        return float(np.sum(d) / np.sum(np.abs(bs)))
    return float(np.max(d) / np.max(np.abs(bs)))


@dataclass
class FieldConvergence:
    """A refinement of a field start-up: ``mesh`` (dt [s] per level, or cells), ``differences[q]`` (distance of
    level j to level j+1), ``errors[q]`` (distance of level j to the finest), their observed orders, the runs'
    plant, law, horizon and layered cells."""

    plant: str
    law: str
    horizon: float
    refined: str
    mesh: np.ndarray
    dt: np.ndarray
    cells: list
    differences: dict = field(default_factory=dict)
    errors: dict = field(default_factory=dict)
    differences_l1: dict = field(default_factory=dict)

    def difference_orders(self, q: str) -> np.ndarray:
        return observed_orders(self.differences[q], 2.0)

    def difference_orders_l1(self, q: str) -> np.ndarray:
        return observed_orders(self.differences_l1[q], 2.0)

    def error_orders(self, q: str) -> np.ndarray:
        return observed_orders(self.errors[q], 2.0)

    def to_pandas(self):
        import pandas as pd

        rows = []
        for j, m in enumerate(self.mesh):
            row = {self.refined: m, "dt_s": self.dt[j], "cells": self.cells[j]}
            for q in QUANTITIES:
                if j < self.mesh.size - 1:
                    row[f"{q}_diff"] = self.differences[q][j]
                    row[f"{q}_err"] = self.errors[q][j]
                if 0 < j < self.mesh.size - 1:
                    row[f"{q}_diff_order"] = self.difference_orders(q)[j - 1]
                    row[f"{q}_err_order"] = self.error_orders(q)[j - 1]
            rows.append(row)
        return pd.DataFrame(rows)

    def table(self) -> str:
        """The orders as text: per quantity the differences and their orders, the errors and their orders."""
        lines = [f"{self.plant}, {self.law}, [0, {self.horizon:.4g}] s, refined in {self.refined}: "
                 + ", ".join(f"{m:.6g}" for m in self.mesh)]
        for q in QUANTITIES:
            lines.append(f"  {q}: differences " + " ".join(f"{d:.3e}" for d in self.differences[q])
                         + " | orders " + " ".join(f"{o:.3f}" for o in self.difference_orders(q)))
            lines.append(f"  {q}: differences (time L1) " + " ".join(f"{d:.3e}" for d in self.differences_l1[q])
                         + " | orders " + " ".join(f"{o:.3f}" for o in self.difference_orders_l1(q)))
            lines.append(f"  {q}: errors to finest " + " ".join(f"{d:.3e}" for d in self.errors[q])
                         + " | orders " + " ".join(f"{o:.3f}" for o in self.error_orders(q)))
        return "\n".join(lines)


def field_convergence(case: FieldCase, levels: Sequence[dict], T: float) -> tuple[FieldConvergence, list]:
    """Run ``case`` on [0, T] at each level (a dict of run_fieldcase overrides: ``dt`` and, on the PDE plant,
    ``cells``; coarse to fine, each level's step dividing the previous one's) and return the
    :class:`FieldConvergence` and the runs.  A failed run raises RuntimeError (a refinement of a failed run
    measures nothing)."""
    if len(levels) < 2:
        raise ValueError(f"levels must hold at least 2 levels, got {len(levels)}")
    runs: list[FieldCaseResult] = []
    for lv in levels:
        r = run_fieldcase(case, T=T, window=(0.5 * T, T), snapshot_every=T, **lv)
        if r.failed:
            raise RuntimeError(f"the run at {lv} failed: {r.reason}")
        runs.append(r)
    solver = runs[0].case.solver
    refined = "cells" if solver == "pde" else "dt"
    dt = np.array([r.params["dt"] for r in runs])
    cells = [r.cells for r in runs]
    mesh = np.array(cells, float) if refined == "cells" else dt
    out = FieldConvergence(plant=runs[0].plant, law=case.law, horizon=float(runs[0].t[-1]), refined=refined,
                           mesh=mesh, dt=dt, cells=cells)
    for q in QUANTITIES:
        out.differences[q] = np.array([relative_distance(getattr(a, q), a.t, getattr(b, q), b.t)
                                       for a, b in zip(runs[:-1], runs[1:])])
        out.differences_l1[q] = np.array([relative_distance(getattr(a, q), a.t, getattr(b, q), b.t, norm="l1")
                                          for a, b in zip(runs[:-1], runs[1:])])
        out.errors[q] = np.array([relative_distance(getattr(a, q), a.t, getattr(runs[-1], q), runs[-1].t)
                                  for a in runs[:-1]])
    return out, runs
