"""Peer: the paper's own simulation method (§5) -- a thin adapter over
:func:`drill.baselines.method_of_lines`, which is where the method now lives (method of lines,
second-order differences, ghost point φ_{−1} = φ_0 − (dx/G)u, bit ODE at the last node,
regularised friction, scipy's RK23, oracle (FC) with an interpolated history buffer).

The two functions keep the benchmark cases' interface (``cases.OpenLoopCase``,
``cases.FunnelCase``): they build the toolkit's ``DrillString`` / ``FunnelController`` from a
case and return a :class:`drill.baselines.MOLResult` sampled at ``n_eval`` equispaced times.
"""
from __future__ import annotations

import numpy as np

from drill.baselines import MOLResult, method_of_lines

try:  # package import (tests) or script import (benchmarks/ on sys.path)
    from .cases import FunnelCase, OpenLoopCase
except ImportError:  # pragma: no cover
    from cases import FunnelCase, OpenLoopCase

__all__ = ["MOLResult", "simulate_open_loop", "simulate_funnel", "open_loop_model", "funnel_setup"]


def open_loop_model(case: OpenLoopCase | None = None):
    """The toolkit's DrillString of an :class:`OpenLoopCase` (set-valued Coulomb bit)."""
    import drill
    from drill.friction import Coulomb

    c = case or OpenLoopCase()
    return drill.DrillString(c.length, c.density, c.shear_modulus, c.bit_inertia, c.Gamma,
                             Coulomb(c.mu, c.viscous))


def funnel_setup(case: FunnelCase | None = None):
    """(model, controller) of a :class:`FunnelCase`: the paper's bit law and F_d = d·arctan, (FC)
    with the printed gains (``gains="paper"``) and the printed bump (``bump="paper"``)."""
    import drill
    from drill.friction import ArctanFriction, PaperBitFriction

    c = case or FunnelCase()
    model = drill.DrillString(c.length, c.density, c.shear_modulus, c.bit_inertia, c.Gamma,
                              bit_friction=PaperBitFriction(A=c.A, eps=c.eps, h=c.h, Delta=c.Delta),
                              distributed_friction=ArctanFriction(c.d))
    ctrl = drill.FunnelController(psi=drill.Funnel(a=c.psi_a, b=c.psi_b, d=c.psi_c), yref=c.y_ref, k=c.k,
                                  alpha=c.alpha, beta=c.beta, v_hat=c.v_hat, mode="oracle", gains="paper",
                                  shaping_time=c.T_shaping, bump="paper")
    return model, ctrl


def simulate_open_loop(N: int, case: OpenLoopCase | None = None, *, eps: float = 1e-3,
                       method: str = "RK23", rtol: float = 1e-3, atol: float = 1e-6,
                       n_eval: int = 501, max_wall: float = 30.0) -> MOLResult:
    """Open loop (1.1) of ``case`` by the paper's method, Coulomb bit regularised with ``eps``."""
    case = case or OpenLoopCase()
    if not (max_wall > 0):
        raise ValueError(f"max_wall must be > 0 seconds, got {max_wall!r}")
    amp, ramp = case.amplitude, case.ramp_time
    return method_of_lines(open_loop_model(case), torque=lambda t: amp * min(t / ramp, 1.0), T=case.T, N=N,
                           rtol=rtol, atol=atol, eps=eps, method=method,
                           t_eval=np.linspace(0.0, case.T, int(n_eval)), max_wall_s=max_wall)


def simulate_funnel(case: FunnelCase | None = None, N: int = 51, *, method: str = "RK23",
                    rtol: float = 1e-3, atol: float = 1e-6, n_eval: int = 501,
                    max_wall: float = 30.0, history_points: int = 200,
                    history: str = "steps", stop_on_exit: bool = True) -> MOLResult:
    """The paper's §5 closed loop of ``case`` by the paper's method (see
    :func:`drill.baselines.method_of_lines` for ``history`` and ``stop_on_exit``)."""
    case = case or FunnelCase()
    if history not in ("steps", "calls"):
        raise ValueError(f"history must be 'steps' or 'calls', got {history!r}")
    if not (max_wall > 0):
        raise ValueError(f"max_wall must be > 0 seconds, got {max_wall!r}")
    model, ctrl = funnel_setup(case)
    return method_of_lines(model, controller=ctrl, T=case.T, N=N, rtol=rtol, atol=atol, method=method,
                           history=history, history_points=history_points,
                           t_eval=np.linspace(0.0, case.T, int(n_eval)), max_wall_s=max_wall,
                           stop_on_exit=stop_on_exit)
