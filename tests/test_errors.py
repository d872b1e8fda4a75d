"""The error hierarchy (issue 12, item 5): numerical failures are not bad input.

``monotone.errors.SolverFailure`` (a ``RuntimeError``, not a ``ValueError``) is the root of the
non-finite values, the convergence failures, the step-solve failures and the funnel violations;
bad input stays ``ValueError``.  The ``drill`` command exits 1 with "the run failed numerically:
<class>: <message>" for the first and 2 with "error: <message> (bad input)" for the second.
"""
from __future__ import annotations

import functools

import numpy as np
import pytest

import drill
import drill.model.friction
import drill.control.funnel
import drill.studies.reproduce
import drill.numerics.stepper
import monotone
import monotone.evolution
import monotone.operators
from drill import errors as derr
from drill.cli import main
from monotone import errors as merr

pytestmark = pytest.mark.filterwarnings("ignore:Theorem 4.1")   # notes on the paper's non-monotone bit law

LEAVES_TOML = """
[model]
length = 1.0
density = 1.0
shear_modulus = 1.0
bit_inertia = 1.0
Gamma = 1.0
[model.bit_friction]
law = "paper_bit"
A = 1.0
eps = 1e-3
h = 0.1
Delta = 0.1
[model.distributed_friction]
law = "arctan"
gain = 1.0
[controller]
yref = 5.0
k = 50.0
alpha = 1.0
beta = 1.0
v_hat = 1.0
mode = "measured"
shaping_time = 0.5
[controller.funnel]
a = 8.0
b = 1.0
d = 0.1
[numerics]
T = 6.0
dt = 0.01
cells = 20
solver = "characteristics"
"""

OPEN_TOML = """
[model]
length = 1.0
density = 1.0
shear_modulus = 1.0
bit_inertia = 1.0
Gamma = 1.0
[model.bit_friction]
law = "coulomb"
level = 0.5
viscous = 0.1
[torque]
form = "ramp"
value = -1.0
ramp_time = 1.0
[numerics]
T = 0.5
dt = 0.01
cells = 8
"""


# ----------------------------------------------------------------------------------------------
# the hierarchy
# ----------------------------------------------------------------------------------------------
FAILURES = [merr.NonFiniteError, merr.ConvergenceError, derr.NonFiniteError, derr.StepSolveError,
            derr.FunnelViolation]


@pytest.mark.parametrize("cls", FAILURES, ids=lambda c: f"{c.__module__}.{c.__name__}")
def test_numerical_failures_are_solver_failures_not_value_errors(cls):
    assert issubclass(cls, merr.SolverFailure) and issubclass(cls, RuntimeError)
    assert not issubclass(cls, ValueError)


def test_the_tree():
    assert issubclass(merr.SolverFailure, RuntimeError) and not issubclass(merr.SolverFailure, ValueError)
    assert issubclass(derr.NonFiniteError, merr.NonFiniteError)         # one except for both schemes
    assert not issubclass(derr.StepSolveError, merr.ConvergenceError)
    assert not issubclass(derr.FunnelViolation, (merr.NonFiniteError, merr.ConvergenceError, derr.StepSolveError))
    # Assumption 4.1 (iv) on the initial data: bad input, and still caught as a FunnelViolation
    assert issubclass(derr.FunnelAssumptionError, ValueError)
    assert issubclass(derr.FunnelAssumptionError, derr.FunnelViolation)
    assert derr.SolverFailure is merr.SolverFailure and derr.ConvergenceError is merr.ConvergenceError


def test_old_import_paths_name_the_same_classes():
    assert monotone.NonFiniteError is monotone.errors.NonFiniteError is merr.NonFiniteError
    assert monotone.ConvergenceError is monotone.errors.ConvergenceError is merr.ConvergenceError
    assert drill.numerics.stepper.NonFiniteError is derr.NonFiniteError
    assert drill.numerics.stepper.StepSolveError is derr.StepSolveError
    assert drill.FunnelViolation is drill.control.funnel.FunnelViolation is derr.FunnelViolation


def test_attributes_survive_the_move():
    e = derr.NonFiniteError("x", t=0.5, component="bit velocity y", index=3)
    assert (e.t, e.component, e.index, e.step, e.source) == (0.5, "bit velocity y", 3, None, "drill step")
    e = derr.StepSolveError("y", t=0.1, solver="clarabel", status="MaxIterations", residual=1e-3)
    assert (e.t, e.solver, e.status, e.residual, str(e)) == (0.1, "clarabel", "MaxIterations", 1e-3, "y")
    e = merr.NonFiniteError("z", step=2, t=0.2, component=1, source="f")
    assert (e.step, e.t, e.component, e.source) == (2, 0.2, 1, "f")


def test_a_run_that_leaves_the_funnel_raises_a_solver_failure():
    """The measured mode's reconstruction defect from F_d = arctan exceeds ψ (§4): the loop stops."""
    from drill.studies.config import parse_config
    import tomllib

    kw = parse_config(tomllib.loads(LEAVES_TOML)).simulate_kwargs()
    with pytest.raises(merr.SolverFailure, match="left the funnel") as ei:
        drill.simulate(**kw)
    assert isinstance(ei.value, drill.FunnelViolation) and not isinstance(ei.value, ValueError)
    r = ei.value.result                       # the partial run, up to the failure
    assert np.abs(r.w[-1]) >= r.psi[-1] and np.all(np.abs(r.w[:-1]) < r.psi[:-1])


def test_initial_data_outside_the_funnel_is_bad_input():
    m = drill.DrillString(1.0, 1.0, 1.0, 1.0, 1.0, drill.model.friction.Coulomb(0.5, 0.1))
    c = drill.FunnelController(drill.Funnel(8.0, 1.0, 0.1), yref=5.0, k=1.0)
    with pytest.raises(ValueError, match=r"Assumption 4\.1 \(iv\)") as ei:
        drill.simulate(m, controller=c, T=0.2, dt=0.01, cells=8, y_hist=100.0)
    assert isinstance(ei.value, drill.FunnelViolation)


# ----------------------------------------------------------------------------------------------
# the CLI: 2 for bad input, 1 for a numerical failure, saying which
# ----------------------------------------------------------------------------------------------
def _run(argv, capsys):
    rc = main(argv)
    return rc, capsys.readouterr().err


def test_cli_exits_1_when_the_closed_loop_leaves_the_funnel(tmp_path, capsys):
    cfg = tmp_path / "leaves.toml"
    cfg.write_text(LEAVES_TOML)
    rc, err = _run(["simulate", str(cfg), "--out", str(tmp_path / "o"), "--no-plots"], capsys)
    assert rc == 1, err
    lines = err.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in err
    assert lines[0].startswith("drill simulate: the run failed numerically: FunnelViolation: measured mode: "
                               "the true corrected error left the funnel at t = "), err
    assert "bad input" not in err


class _NaNCoulomb(drill.model.friction.Coulomb):
    """Coulomb whose resolvent returns NaN: the step's bit velocity is not finite."""

    def _resolvent(self, x, lam):
        out = super()._resolvent(x, lam)
        return np.full_like(np.asarray(out, float), np.nan)


def test_cli_exits_1_when_the_run_diverges(tmp_path, capsys, monkeypatch):
    monkeypatch.setattr(drill.model.friction, "Coulomb", _NaNCoulomb)   # what the config's "coulomb" builds
    cfg = tmp_path / "open.toml"
    cfg.write_text(OPEN_TOML)
    rc, err = _run(["simulate", str(cfg), "--out", str(tmp_path / "o"), "--no-plots"], capsys)
    assert rc == 1, err
    lines = err.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in err and "bad input" not in err
    assert lines[0].startswith("drill simulate: the run failed numerically: NonFiniteError: non-finite value "
                               "(nan) at t = 0.01 in the bit velocity y"), err


def test_cli_exits_1_with_the_message_of_a_convergence_failure(tmp_path, capsys, monkeypatch):
    def fail(*a, **k):
        raise monotone.ConvergenceError("clarabel two-block: status MaxIterations")

    monkeypatch.setattr(drill.studies.config_runs, "simulate", fail)
    cfg = tmp_path / "open.toml"
    cfg.write_text(OPEN_TOML)
    rc, err = _run(["simulate", str(cfg), "--out", str(tmp_path / "o"), "--no-plots"], capsys)
    assert (rc, err) == (1, "drill simulate: the run failed numerically: ConvergenceError: clarabel two-block: "
                            "status MaxIterations\n")


def test_cli_reproduce_exits_1_when_the_funnel_is_left(tmp_path, capsys, monkeypatch):
    """Measured mode, k = 50, with Table 1's damping (tests/drill/test_reproduce.py): w leaves ψ."""
    monkeypatch.setattr(drill.studies.reproduce, "reproduce_paper",
                        functools.partial(drill.studies.reproduce.reproduce_paper, damping=True, figures=False))
    rc, err = _run(["reproduce", "paper", "--mode", "measured", "--k", "50", "--out", str(tmp_path / "m")], capsys)
    assert rc == 1
    assert err.startswith("drill reproduce: the run failed numerically: measured mode: the true corrected error "
                          "left the funnel at t = ") and err.count("\n") == 1, err
    assert (tmp_path / "m" / "summary.json").exists()


@pytest.mark.parametrize("mutate, match", [
    (lambda s: s.replace("dt = 0.01", "dt = -0.01"), r"numerics\.dt must be > 0"),
    (lambda s: s.replace("level = 0.5", "level = -0.5"), r"model\.bit_friction\.level: .*level must be finite and >= 0"),
])
def test_cli_exits_2_for_bad_input_and_says_so(tmp_path, capsys, mutate, match):
    import re

    cfg = tmp_path / "bad.toml"
    cfg.write_text(mutate(OPEN_TOML))
    rc, err = _run(["simulate", str(cfg), "--out", str(tmp_path / "o"), "--no-plots"], capsys)
    assert rc == 2, err
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("drill simulate: error: ") and lines[0].endswith("(bad input)")
    assert re.search(match, lines[0]) and "failed numerically" not in err


def test_cli_initial_data_outside_the_funnel_exits_2(tmp_path, capsys, monkeypatch):
    """A FunnelAssumptionError is a FunnelViolation and a ValueError: the CLI calls it bad input."""
    def reject(*a, **k):
        raise derr.FunnelAssumptionError("Assumption 4.1 (iv) fails: |e(0)| = 3 >= 1")

    monkeypatch.setattr(drill.studies.config_runs, "simulate", reject)
    cfg = tmp_path / "open.toml"
    cfg.write_text(OPEN_TOML)
    rc, err = _run(["simulate", str(cfg), "--out", str(tmp_path / "o"), "--no-plots"], capsys)
    assert (rc, err) == (2, "drill simulate: error: Assumption 4.1 (iv) fails: |e(0)| = 3 >= 1 (bad input)\n")
