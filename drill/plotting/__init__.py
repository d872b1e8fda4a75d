"""drill.plotting: every figure, separate from the computing: :mod:`~drill.plotting.simulation`
(one run), :mod:`~drill.plotting.funnel` (the paper's §5 figures), :mod:`~drill.plotting.studies`
(convergence, stick-slip, field scale)."""
