"""A dt that divides the delay ω but not the horizon T (issue 28, verification gaps): the step becomes
T/n, which no longer divides ω, so the closed loop's exact delays (index shifts) would silently turn
into interpolated ones.  Through the user's path (drill.simulate) this warns, the result says so in
its parameters, and a plant that needs exact delays says that T is the cause."""
from __future__ import annotations

import warnings

import numpy as np
import pytest

import drill

pytestmark = pytest.mark.filterwarnings("ignore:Theorem 4.1")


@pytest.fixture(scope="module")
def paper():
    return drill.presets.paper(length=1.0)        # ω = 1, the preset's dt = 0.01 divides it


def test_a_horizon_that_dt_does_not_divide_warns_and_the_result_says_so(paper):
    m, ctrl, cfg = paper
    with pytest.warns(UserWarning, match=r"dt = 0\.01 divides ω = 1, but T = 1\.055 is not a multiple of it"):
        r = drill.simulate(m, controller=ctrl, T=1.055, dt=cfg["dt"])
    assert r.params["exact_delay"] is False and r.params["delay_handling"] == "linear interpolation"
    assert r.params["dt"] < r.params["dt_requested"] == cfg["dt"]


def test_a_horizon_that_dt_divides_keeps_the_delays_exact_and_silent(paper):
    m, ctrl, cfg = paper
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        warnings.filterwarnings("ignore", message="Theorem 4.1")
        r = drill.simulate(m, controller=ctrl, T=1.05, dt=cfg["dt"])
    assert r.params["exact_delay"] is True and r.params["delay_handling"] == "index shift"
    assert r.params["dt"] == pytest.approx(cfg["dt"], rel=1e-12)


def test_the_interpolated_run_converges_to_the_exact_one(paper):
    """What the warning costs: on [0, 1.04] the run on T = 1.04 + dt/4 (interpolated delays) and the
    run on T = 1.04 (exact index shifts) differ by the two grids' discretisation errors, which
    shrink with dt, to first order (measured 2.0e-7, 1.0e-7 against max|y| = 1.3e-4 at dt = 0.02, 0.01)."""
    m, ctrl, _ = paper
    diffs = []
    for dt in (0.02, 0.01):
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            a = drill.simulate(m, controller=ctrl, T=1.04 + dt / 4, dt=dt)
            b = drill.simulate(m, controller=ctrl, T=1.04, dt=dt)
        assert a.params["exact_delay"] is False and b.params["exact_delay"] is True
        diffs.append(float(np.max(np.abs(np.interp(b.t, a.t, a.y) - b.y)) / np.max(np.abs(b.y))))
    assert diffs[1] < diffs[0] / 1.5 and diffs[1] < 1e-3, diffs


def test_a_plant_that_needs_exact_delays_names_the_horizon(paper):
    m, ctrl, cfg = paper
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        with pytest.raises(ValueError, match=r"T = 1\.055 is not a multiple of it"):
            drill.simulate(m, controller=ctrl, T=1.055, dt=cfg["dt"], solver="characteristics")
