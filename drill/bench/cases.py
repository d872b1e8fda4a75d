"""The benchmark cases of ``drill bench``, their targets and the sizes of a run: one home for
what is measured, used by :mod:`drill.bench.harness`, :mod:`drill.bench.siconos_peer` and the tests.

* :class:`OpenLoopCase` -- the open-loop string of DESIGN.md, "Measured peers" (figures 1, 3, 4,
  5): paper (1.1) with constant ρ, G, no distributed friction, a Coulomb bit
  F_e(v) = μ Sgn(v) + viscous·v and the top torque u(t) = −min(t, 1) (sign convention of
  (1.1): G φ_ξ(0,t) = u, so the bit spins positively).  :func:`openloop_model`,
  :func:`openloop_torque` are its default instance, :func:`openloop_error` the figure's metric.
* The funnel cases (figure 2) are the paper's §5 / Table 1 closed loops
  :func:`drill.presets.paper` for ℓ = 1 and ℓ = 10, used as they are.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

__all__ = ["OpenLoopCase", "OPEN_LOOP", "openloop_model", "openloop_torque", "openloop_error",
           "TARGETS", "MOL_CAP_S", "SCALES", "Figure", "FIGURES", "SECTIONS", "DEFAULT_SECTIONS"]


@dataclass(frozen=True)
class OpenLoopCase:
    """Open-loop benchmark: (1.1) with ρ, G constant, F_d = 0, F_e = μ Sgn + viscous·I,
    u(t) = amplitude · min(t/ramp_time, 1) on [0, T]."""

    length: float = 1.0
    density: float = 1.0
    shear_modulus: float = 1.0
    bit_inertia: float = 1.0
    Gamma: float = 1.0
    mu: float = 0.5
    viscous: float = 0.1
    T: float = 10.0
    ramp_time: float = 1.0
    amplitude: float = -1.0

    def __post_init__(self):
        for name in ("length", "density", "shear_modulus", "bit_inertia", "Gamma", "T", "ramp_time"):
            value = float(getattr(self, name))
            if not math.isfinite(value) or value <= 0.0:
                raise ValueError(f"{name} must be a finite number > 0, got {value!r}")
        if self.mu < 0 or self.viscous < 0:
            raise ValueError(f"mu and viscous must be >= 0, got mu={self.mu}, viscous={self.viscous}")

    @property
    def c(self) -> float:
        """Wave speed c = √(G/ρ)."""
        return float(np.sqrt(self.shear_modulus / self.density))

    @property
    def omega(self) -> float:
        """Travel time ω = ℓ/c."""
        return self.length / self.c

    def torque(self, t):
        """u(t) = amplitude · min(t/ramp_time, 1) (default −min(t, 1)); vectorised."""
        return self.amplitude * np.minimum(np.asarray(t, float) / self.ramp_time, 1.0)

    def model(self):
        """The toolkit's :class:`drill.DrillString` of this case (set-valued Coulomb bit)."""
        from drill.model.friction import Coulomb
        from drill.model.drill_string import DrillString

        return DrillString(self.length, self.density, self.shear_modulus, self.bit_inertia, self.Gamma,
                           Coulomb(self.mu, self.viscous))


#: Figure 1's case: ℓ = ρ = G = J = Γ = 1, F_e = 0.5 Sgn + 0.1·I, F_d = 0, u = −min(t, 1), T = 10.
OPEN_LOOP = OpenLoopCase()


def openloop_model():
    """Figure 1's string: ℓ = ρ = G = J = Γ = 1, F_e = 0.5 Sgn + 0.1·I (set-valued), F_d = 0."""
    return OPEN_LOOP.model()


def openloop_torque(t: float) -> float:
    """Figure 1's torque u(t) = −min(t, 1), :meth:`OpenLoopCase.torque` of :data:`OPEN_LOOP` as a
    float."""
    return OPEN_LOOP.amplitude * min(float(t) / OPEN_LOOP.ramp_time, 1.0)


def openloop_error(t, y, ref_t, ref_y) -> float:
    """sup over the method's output times of |y − y_ref| (y_ref linearly interpolated from the
    much finer reference)."""
    t, y = np.asarray(t, float), np.asarray(y, float)
    return float(np.max(np.abs(y - np.interp(t, ref_t, ref_y))))


#: Figure targets of issue 7.
TARGETS = {
    "openloop_error": 1e-3, "openloop_cpu_s": 0.05, "openloop_ratio_vs_mol": 0.01,
    "funnel_l1_s": 1.0, "funnel_l10_s": 10.0, "scaling_slope": 1.1, "ns_per_cell_step_1e5": 60.0,
    "distributed_factor": 10.0, "clarabel_identical": 1e-7,
    "layered_funnel_ratio": 10.0,
}
# the targets of registered figures live with them (e.g. drill.bench.field_case.FIELD_TARGETS)
#: CPU cap of one run of the paper's method [s].
MOL_CAP_S = 60.0

@dataclass(frozen=True)
class Figure:
    """A figure section contributed by a module, registered by one line in :data:`FIGURES`.

    ``measure``: "module:function", called as ``function(cfg, log) -> dict`` (``cfg`` the scale's
    sizes from :data:`SCALES`, ``log`` a message sink); the dict's entries go into ``bench.json``
    (the figure keys and the section's details).  ``rows``: "module:function" called as
    ``function(d, add)`` with the bench dictionary ``d``, adding the figure's lines to the figures
    table by ``add(id, name, target, measured, ok)`` (ok: True, False or None for a reported
    figure; nothing when ``d`` holds no entries of the section).  ``markdown``: optional
    "module:function", ``function(d, fmt) -> list of lines`` (empty without the section's entries).
    ``profile``: optional "module:function", ``function(cfg)`` returning the toolkit run (a call
    without arguments) that the bench profiles when one of the figure's rows falls short.
    ``scales``: the scales that run it when no sections are asked for."""

    section: str
    measure: str
    rows: str | None = None
    markdown: str | None = None
    profile: str | None = None
    scales: tuple = ("full",)

    @staticmethod
    def resolve(path: str):
        """The function named "module:function"."""
        import importlib

        mod, _, fun = path.partition(":")
        return getattr(importlib.import_module(mod), fun)


#: The registered figure sections, in the order they run (after the built-in sections).
FIGURES: tuple[Figure, ...] = (
    Figure("banded", "drill.bench.banded_figures:banded_figures", rows="drill.bench.banded_figures:banded_rows"),
    Figure("stribeck_bit", "drill.bench.banded_figures:stribeck_figures", rows="drill.bench.banded_figures:stribeck_rows",
           scales=("full", "quick")),
    Figure("stribeck_cases", "drill.bench.banded_figures:stribeck_case_figures",
           rows="drill.bench.banded_figures:stribeck_case_rows"),
    Figure("field_case", "drill.bench.field_case:field_case_figure", rows="drill.bench.field_case:field_case_rows",
           markdown="drill.bench.field_case:field_case_markdown", profile="drill.bench.field_case:field_case_profile",
           scales=("full", "quick")),
    Figure("phs_cost", "drill.bench.phs_cost:phs_figure", rows="drill.bench.phs_cost:phs_rows", scales=("full", "quick")),
    Figure("profile_law", "drill.bench.profile_law:profile_law_figure", rows="drill.bench.profile_law:profile_law_rows",
           scales=("full", "quick")),
)

#: The built-in sections of a run, in order: figures 1-5, the resolvent-solve costs of :mod:`monotone`
#: and the field-scale funnel loop on sections, layered against the PDE plant (figure 6,
#: :mod:`drill.bench.layered_funnel`); then the sections of :data:`FIGURES` (issue 13's banded
#: resolvent and long distributed-Coulomb run, :mod:`drill.bench.banded_figures`; issue 25's field case
#: against the explicit peer, :mod:`drill.bench.field_case`).
BUILTIN_SECTIONS = ("openloop", "funnel", "per_step", "resolvent_paths", "siconos", "resolvent_solves",
                    "layered_funnel")
SECTIONS = BUILTIN_SECTIONS + tuple(f.section for f in FIGURES)
#: The sections run when none are asked for: everything at the full scale; at the quick scale the five
#: figures, "layered_funnel" and the registered figures with "quick" in their scales; the smoke scale
#: runs the five figures (the others only when asked: tests/test_bench*.py).
DEFAULT_SECTIONS = {"full": SECTIONS,
                    "quick": SECTIONS[:5] + ("layered_funnel",) + tuple(f.section for f in FIGURES if "quick" in f.scales),
                    "smoke": SECTIONS[:5]}

#: Sizes of the three scales.  "quick" is ``drill bench --quick``; "smoke" is for tests only.
#: ``rs_sizes``: unknowns of the "resolvent_solves" section (run by default at the full scale only).
#: ``lf_*``: the "layered_funnel" ladders (q: dt = T/(60 q); reference from q = lf_ref_q, lf_ref_q/2).
#: ``fc_*``: the "field_case" (simulated time, cells, alternating toolkit/peer pairs, the
#: kinetic/static ratio: Well B's 0.65; the drop along the string: LinearDrop (fc_law), the exponential
#: Stribeck law of the same levels reported beside it (fc_second_law); fc_long_T, fc_long_window: the
#: long window of both codes, reported beside the figure, not a target; None: not run).
SCALES: dict[str, dict[str, Any]] = {
    "full": dict(ref_dt=1e-4, ref_check_dt=5e-5, mol_N0=51, mol_variants=((1e-3, 1e-3), (1e-4, 1e-3), (1e-5, 1e-3), (1e-3, 1e-4), (1e-3, 1e-5)),
                 mol_run_limit=MOL_CAP_S,
                 mol_next_with_cap=True, tk_cells=(25, 50, 100, 200, 400, 800, 1600, 3200), tk_factors=(2.0, 1.0, 0.5),
                 char_dts=(1e-2, 1e-3),
                 f1_ladder=((50, 100), (100, 200), (200, 400), (400, 800)),
                 f10_ladder=tuple((None, m) for m in (50, 100, 200, 400, 800, 1600)),
                 mol_funnel_cap=MOL_CAP_S, mol_funnel10=True, mol_funnel10_tight=True,
                 ps_cells=(1000, 10_000, 100_000, 1_000_000), ps_dist_cells=(1000, 10_000, 100_000, 1_000_000),
                 ps_steps=40, ps_dist_long_steps=160, clar_cases=True, siconos=True, profile=True,
                 rs_sizes=(10, 1000, 100_000), lf_ref_q=320, lf_layered_q=(1, 2, 5, 10, 20, 40, 80),
                 lf_pde_q=(5, 10, 20, 40, 80, 160), lf_pde4_q=(10, 20, 40, 80, 160), lf_repeats=3,
                 bd_n=100_000, bd_repeats=7, bd_general=True, bd_cells=100_000, bd_steps=2000, bd_coarse_cells=200,
                 fc_T=60.0, fc_cells=1000, fc_repeats=3, fc_f_rat=0.65, fc_law="linear", fc_second_law="stribeck",
                 fc_long_T=300.0, fc_long_window=(60.0, 300.0)),
    "quick": dict(ref_dt=1e-4, ref_check_dt=2e-4, mol_N0=51, mol_variants=((1e-3, 1e-3), (1e-3, 1e-4), (1e-3, 1e-5)),
                  mol_run_limit=8.0,
                  mol_next_with_cap=True, tk_cells=(25, 50, 100, 200, 400, 800, 1600), tk_factors=(2.0, 1.0, 0.75, 0.5),
                  char_dts=(1e-2, 1e-3),
                  f1_ladder=((50, 100), (100, 200), (200, 400), (400, 800)),
                  f10_ladder=tuple((None, m) for m in (50, 100, 200, 400, 800)),
                  mol_funnel_cap=MOL_CAP_S, mol_funnel10_cap=30.0, mol_funnel10=True,
                  ps_cells=(1000, 10_000, 100_000, 1_000_000), ps_dist_cells=(1000, 10_000, 100_000),
                  ps_steps=20, clar_cases=True, siconos=True, profile=True, rs_sizes=(10, 1000),
                  lf_ref_q=160, lf_layered_q=(1, 2, 5, 10, 20, 40), lf_pde_q=(5, 10, 20, 40), lf_pde4_q=(10, 20, 40),
                  lf_repeats=3,
                  bd_n=100_000, bd_repeats=3, bd_general=False, bd_cells=10_000, bd_steps=300, bd_coarse_cells=50,
                  fc_T=60.0, fc_cells=1000, fc_repeats=3, fc_f_rat=0.65, fc_law="linear", fc_second_law="stribeck",
                  fc_long_T=None),     # the long window costs about 26 s CPU (the peer's 300 s: 24 s): full scale only
    # smoke: no decision may depend on the machine's speed (issue 18): the peer's open-loop ladder
    # stops at a fixed N (no CPU-time extrapolation) and its funnel run gets a CPU cap it cannot
    # reach at N = 11 (about 0.7-2 s against 120 s); tests/test_bench.py asserts it did not bind.
    "smoke": dict(ref_dt=1e-3, ref_check_dt=2e-3, mol_N0=11, mol_variants=((1e-3, 1e-3),), mol_run_limit=math.inf,
                  mol_max_N=41,
                  mol_next_with_cap=False, tk_cells=(10, 20, 40), tk_factors=(1.0,), char_dts=(1e-2,),
                  f1_ladder=((10, 20), (20, 40), (40, 80)), f10_ladder=((None, 10), (None, 20)),
                  mol_funnel_cap=120.0, mol_funnel10=False,
                  ps_cells=(100, 1000), ps_dist_cells=(100, 1000), ps_steps=5, clar_cases=False, siconos=False,
                  profile=False, rs_sizes=(10,), lf_ref_q=160, lf_layered_q=(1, 2, 5, 10, 20, 40), lf_pde_q=(5, 10),
                  lf_pde4_q=(10,), lf_repeats=1,
                  bd_n=1001, bd_repeats=2, bd_general=True, bd_cells=300, bd_steps=120, bd_coarse_cells=30,
                  fc_T=3.0, fc_cells=100, fc_repeats=1, fc_f_rat=0.65, fc_law="linear", fc_second_law="stribeck"),
}
