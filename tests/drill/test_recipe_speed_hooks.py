"""The recipe's speed hooks (issue 26, item 5): a smooth law written to the recipe without the
optional ``lipschitz`` hook runs as distributed friction on the banded path and says so once,
naming the hook; with the hook it takes the fixed-point path; both give the same run."""
from __future__ import annotations

import importlib.util
import warnings
from pathlib import Path

import numpy as np
import pytest

import drill
from drill.model.friction import RegularisedCoulomb
from monotone.laws import SlowPathWarning

_EX = Path(__file__).resolve().parents[2] / "docs" / "examples" / "custom_law.py"
_spec = importlib.util.spec_from_file_location("custom_law_recipe", _EX)
custom_law = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(custom_law)


class NoLipschitz(custom_law.SmoothCoulomb):
    """The recipe's smooth law without the optional ``lipschitz`` hook."""

    lipschitz = None


def _run(fd):
    m = drill.DrillString(1.0, 1.0, 1.0, 1.0, 1.0, RegularisedCoulomb(0.5, 1e-3), distributed_friction=fd)
    return drill.simulate(m, torque=lambda t: 1.5 * np.sin(2.0 * t), T=1.0, dt=1e-2, cells=30)


def test_recipe_law_without_lipschitz_warns_naming_the_hook_and_agrees():
    with warnings.catch_warnings():
        warnings.simplefilter("error", SlowPathWarning)
        fast = _run(custom_law.SmoothCoulomb(0.02, 0.05))            # the hook given: no warning
    with pytest.warns(SlowPathWarning, match="`lipschitz`"):
        slow = _run(NoLipschitz(0.02, 0.05))
    assert np.max(np.abs(fast.y - slow.y)) <= 1e-8 and np.max(np.abs(fast.z - slow.z)) <= 1e-8
