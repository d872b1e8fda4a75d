"""The research studies of the drill string, by name (``drill converge``, ``stickslip``,
``fieldscale``, ``simulate``, ``sweep``, ``report``).  Each study lives in its own module; this
module gathers their public names:

* :mod:`drill.studies.marching` -- time marching with sampled states and the rotary drive
  (:func:`march`, :class:`RotaryDrive`);
* :mod:`drill.studies.convergence` -- mesh-refinement convergence (Thm 3.4): :func:`run_convergence`,
  :class:`ExactSolution`, :func:`project_state`, :func:`exact_state`, :func:`energy_distance`;
* :mod:`drill.studies.stickslip` -- stick-slip: :func:`stickslip_study`, :func:`creep_velocity`;
* :mod:`drill.metrics` -- the stick-slip metrics of every study: :func:`classify_regime`,
  :func:`cycle_period`, :func:`severity`, :func:`stickslip_metrics`;
* :mod:`drill.studies.verdict` -- whether a run failed (non-finite, left its funnel, past the bound
  its study states), one home for every study and command: :func:`run_verdict`, :class:`RunVerdict`;
* :mod:`drill.studies.fieldscale` -- the 2000 m string: :func:`fieldscale_study`;
* :mod:`drill.studies.config_runs` -- a TOML configuration run or swept: :func:`run_config`,
  :func:`config_sweep`;
* :mod:`drill.studies.reproduce` -- the paper's §5: :func:`paper_report`.

Every study is a plain function returning a plain result object (arrays, rows) and writing CSV /
JSON files; the figures are drawn by :mod:`drill.plotting.studies`.  The sweeping studies run their
cases through :func:`drill.studies.sweep.run_sweep` (local process pool or Dask, resumable).
"""
from __future__ import annotations

from drill.studies.config_runs import config_sweep, run_config
from drill.studies.convergence import (ConvergenceResult, ConvergenceSpec, ExactSolution, convergence_from_config, run_convergence, energy_distance, exact_state, project_state)
from drill.studies.fieldscale import fieldscale_study
from drill.studies.marching import RotaryDrive, march
from drill.studies.reproduce import paper_report
from drill.metrics import StickSlipMetrics, classify_regime, cycle_period, severity, stickslip_metrics
from drill.studies.stickslip import StickSlipResult, creep_velocity, stickslip_study
from drill.studies.verdict import RunVerdict, run_verdict

__all__ = [
    "march", "RotaryDrive", "ConvergenceSpec", "ConvergenceResult", "run_convergence",
    "convergence_from_config", "project_state", "exact_state", "energy_distance", "ExactSolution",
    "StickSlipResult", "stickslip_study", "classify_regime", "creep_velocity", "cycle_period", "StickSlipMetrics", "severity", "stickslip_metrics",
    "fieldscale_study", "run_config", "config_sweep", "paper_report", "RunVerdict", "run_verdict",
]
