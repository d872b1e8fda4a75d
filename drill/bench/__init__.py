"""drill.bench: ``drill bench``, the toolkit measured against its peers in one run.

:mod:`~drill.bench.harness` (``run_bench``, the figure sections), :mod:`~drill.bench.cases` (the
benchmark cases, targets and scales -- their one home), :mod:`~drill.bench.report` (verdicts and
Markdown), :mod:`~drill.bench.resolvent_solves`, and the peers: :mod:`~drill.bench.baselines`
(the paper's own §5 method), :mod:`~drill.bench.siconos_peer` and :mod:`~drill.bench.explicit_peer`
(the published field models' explicit upwind method, for :mod:`~drill.bench.field_case`); figure
sections of other modules are registered in :data:`drill.bench.cases.FIGURES`.
"""
from drill.bench.harness import BenchReport, run_bench

__all__ = ["BenchReport", "run_bench"]
