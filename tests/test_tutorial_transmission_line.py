"""The second boundary control system (docs/tutorial_boundary_control.md) runs in reduced size and
its numbers are the mathematics it claims: Prop. 2.9 holds, lifting is exact, the diode constraint
holds exactly, the discrete energy identity closes, and the scheme converges to the exact solution."""
import importlib.util
import os
import pathlib

import numpy as np
import pytest

ROOT = pathlib.Path(__file__).resolve().parents[1]


def _load():
    spec = importlib.util.spec_from_file_location("transmission_line", ROOT / "experiments" / "transmission_line.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


@pytest.fixture(scope="module")
def run(tmp_path_factory):
    out = tmp_path_factory.mktemp("tl")
    mod = _load()
    return mod, mod.main(["--quick", "--out", str(out)])


def test_prop_2_9_and_lifting(run):
    _, r = run
    assert r["prop29_ok"]
    assert r["lifting_gap"] <= 1e-12          # Lemma 2.8 with difference quotients: same iterates
    assert r["library_gap"] <= 1e-10          # user resolvent == monotone's Sum resolvent


def test_diode_constraint_is_exact(run):
    _, r = run
    assert r["max_VL"] <= r["V_clamp"]        # never above the clamp, not even by rounding
    assert r["max_VL"] == pytest.approx(r["V_clamp"], abs=1e-12)  # and the clamp is active
    assert r["max_VL_without_diode"] > r["V_clamp"] + 0.5         # without it the voltage overshoots
    assert r["diode_current_min"] >= -1e-12   # the diode only conducts forward
    assert r["diode_current_off"] <= 1e-12    # and only while V_L = V_c (complementarity)


def test_energy_budget(run):
    _, r = run
    assert r["energy_residual"] <= 1e-12
    assert r["diode_loss"] > 0 and r["numerical_loss"] > 0
    assert r["input_work"] == pytest.approx(r["final_energy"] + r["diode_loss"] + r["numerical_loss"], rel=1e-10)


def test_convergence_to_the_characteristics_solution(run):
    _, r = run
    e, o = np.asarray(r["errors"]), np.asarray(r["orders"])
    assert np.all(np.diff(e) < 0)
    assert np.all(o > 0.5)                    # at least the Crandall-Liggett rate 1/2
    assert o[-1] > 0.75
    assert e[-1] < 0.15


def test_plot_written_and_quick(run):
    _, r = run
    assert os.path.getsize(r["png"]) > 10_000
    # "quick" is a reduced size, asserted as the work done, not as a time (issue 18: no test's
    # outcome may depend on the machine's speed); the run's time is recorded, not judged
    assert len(r["errors"]) == 4 and r["runtime_s"] > 0


def test_characteristics_reference_converges():
    mod = _load()
    a, b, c = (mod.characteristics(6.0, M) for M in (500, 1000, 2000))
    d1, d2 = a.sup_distance(c), b.sup_distance(c)
    assert d2 < 0.6 * d1 and d2 < 5e-3
