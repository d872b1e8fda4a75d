"""TOML configuration: validation messages name the bad key; valid files build the right objects."""
from __future__ import annotations

import glob
import math
import os
import pickle

import numpy as np
import pytest

from drill.studies.config import Torque, load_config, parse_config, section_from_geometry

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
CONFIGS = os.path.join(ROOT, "experiments", "configs")


def base():
    return {
        "model": {"length": 1.0, "density": 1.0, "shear_modulus": 1.0, "bit_inertia": 1.0, "Gamma": 1.0,
                  "bit_friction": {"law": "coulomb", "level": 0.5, "viscous": 0.1}},
        "torque": {"form": "ramp", "value": -1.0, "ramp_time": 1.0},
        "numerics": {"T": 1.0, "dt": 1e-2, "cells": 10},
    }


def sectioned():
    d = base()
    m = d["model"]
    for k in ("length", "density", "shear_modulus"):
        del m[k]
    m["sections"] = [{"length": 0.5, "density": 1.0, "shear_modulus": 1.0},
                     {"length": 0.5, "density": 2.0, "shear_modulus": 3.0}]
    return d


@pytest.mark.parametrize("mutate, message", [
    (lambda d: d["model"].update(bit_fricton=1), "unknown key 'bit_fricton' in [model] (did you mean 'bit_friction'?)"),
    (lambda d: d.update(numerik={}), "unknown key 'numerik' in [top level] (did you mean 'numerics'?)"),
    (lambda d: d["model"].update(density=-1.0), "model.density must be > 0"),
    (lambda d: d["model"].update(Gamma=0), "model.Gamma must be > 0"),
    (lambda d: d["model"].update(bit_inertia="heavy"), "model.bit_inertia must be a number"),
    (lambda d: d["model"].pop("bit_inertia"), "missing key model.bit_inertia"),
    (lambda d: d["model"].pop("bit_friction"), "missing table [model.bit_friction]"),
    (lambda d: d["model"]["bit_friction"].update(law="colomb"), "model.bit_friction.law = 'colomb' is not one of"),
    (lambda d: d["model"]["bit_friction"].update(level=float("nan")), "model.bit_friction.level must be a finite number"),
    (lambda d: d["torque"].update(form="ramps"), "torque.form = 'ramps' is not one of"),
    (lambda d: d["torque"].update(ramp_time=0.0), "torque.ramp_time must be > 0"),
    (lambda d: d["torque"].update(amplitude=1.0), "unknown key 'amplitude' in [torque]"),
    (lambda d: d["torque"].pop("value"), "missing key torque.value"),
    (lambda d: d["numerics"].update(dt=0.0), "numerics.dt must be > 0"),
    (lambda d: d["numerics"].update(dt=2.0), "numerics.dt must be <= numerics.T"),
    (lambda d: d["numerics"].update(cells=10.5), "numerics.cells must be an integer"),
    (lambda d: d["numerics"].update(cells=0), "numerics.cells must be >= 1"),
    (lambda d: d["numerics"].update(scheme="crank"), "numerics.scheme = 'crank' is not one of"),
    (lambda d: d["numerics"].update(sheme="theta"), "unknown key 'sheme' in [numerics] (did you mean 'scheme'?)"),
    (lambda d: d["numerics"].pop("T"), "missing key numerics.T"),
    (lambda d: d.pop("torque"), "missing table [torque] (open loop) or [controller]"),
    (lambda d: d.update(controller={"funnel": {"a": 1, "b": 1, "d": 0.1}, "yref": 5, "k": 1}), "either [torque]"),
    (lambda d: d.update(model=3), "model must be a table"),
])
def test_validation_messages_name_the_key(mutate, message):
    d = base()
    mutate(d)
    with pytest.raises(ValueError) as ei:
        parse_config(d)
    assert message in str(ei.value)


@pytest.mark.parametrize("mutate, message", [
    (lambda d: d["model"]["sections"][1].update(density=0.0), "model.sections[1].density must be > 0"),
    (lambda d: d["model"]["sections"][0].update(lenght=1.0), "unknown key 'lenght' in [model.sections[0]] (did you mean 'length'?)"),
    (lambda d: d["model"]["sections"][1].pop("shear_modulus"), "missing key model.sections[1].shear_modulus"),
    (lambda d: d["model"].update(sections=[]), "model.sections must be a non-empty array"),
    (lambda d: d["model"].update(length=1.0), "model.length must not be given together with model.sections"),
    (lambda d: d["model"]["sections"][0].update(outer_diameter=0.1), "either density/shear_modulus or the geometry"),
    (lambda d: d["model"]["sections"].__setitem__(0, {"length": 1.0, "outer_diameter": 0.1, "inner_diameter": 0.2}),
     "model.sections[0].inner_diameter must be < outer_diameter"),
])
def test_section_messages(mutate, message):
    d = sectioned()
    mutate(d)
    with pytest.raises(ValueError) as ei:
        parse_config(d)
    assert message in str(ei.value)


def test_controller_messages():
    d = base()
    del d["torque"]
    d["controller"] = {"funnel": {"a": 8.0, "b": 1.0, "d": 0.0}, "yref": 5.0, "k": 1.0}
    with pytest.raises(ValueError, match=r"controller.funnel.d must be > 0"):
        parse_config(d)
    d["controller"]["funnel"]["d"] = 0.1
    d["controller"]["mode"] = "oracel"
    with pytest.raises(ValueError, match=r"controller.mode = 'oracel' is not one of oracle, measured \(did you mean 'oracle'\?\)"):
        parse_config(d)
    d["controller"]["mode"] = "oracle"
    d["controller"]["kk"] = 1.0
    with pytest.raises(ValueError, match=r"unknown key 'kk' in \[controller\] \(did you mean 'k'\?\)"):
        parse_config(d)


def test_friction_parameters_are_checked_when_parsed():
    # the law is built during validation: a bad parameter fails before any simulation starts
    d = base()
    d["model"]["bit_friction"] = {"law": "coulomb", "levl": 0.5}
    with pytest.raises(ValueError, match=r"unknown key 'levl' in \[model.bit_friction\] \(did you mean 'level'\?\)"):
        parse_config(d)
    d["model"]["bit_friction"] = {"law": "coulomb", "level": -0.5}
    with pytest.raises(ValueError, match=r"model.bit_friction.level: Coulomb: level must be finite and >= 0"):
        parse_config(d)


def test_file_errors(tmp_path):
    with pytest.raises(ValueError, match="does not exist"):
        load_config(str(tmp_path / "nope.toml"))
    bad = tmp_path / "bad.toml"
    bad.write_text("[model\nlength = 1")
    with pytest.raises(ValueError, match="not valid TOML"):
        load_config(str(bad))
    typo = tmp_path / "typo.toml"
    typo.write_text("[model]\nlenght = 1.0\n")
    with pytest.raises(ValueError, match=r"typo.toml: unknown key 'lenght' in \[model\]"):
        load_config(str(typo))


def test_builds_the_model_and_torque():
    cfg = parse_config(base())
    m = cfg.build_model()
    assert m.length == 1.0 and m.bit_inertia == 1.0 and m.is_uniform
    assert m.bit_friction.level == 0.5 and m.bit_friction.viscous == 0.1
    kw = cfg.simulate_kwargs()
    assert kw["T"] == 1.0 and kw["dt"] == 1e-2 and kw["cells"] == 10
    u = kw["torque"]
    t = np.array([0.0, 0.25, 1.0, 3.0])
    np.testing.assert_allclose(u(t), -np.minimum(t, 1.0))
    assert u(0.5) == -0.5 and isinstance(u(0.5), float)
    ms = parse_config(sectioned()).build_model()
    assert not ms.is_uniform and ms.length == 1.0
    np.testing.assert_allclose(ms.density(np.array([0.25, 0.75])), [1.0, 2.0])
    np.testing.assert_allclose(ms.shear_modulus(np.array([0.25, 0.75])), [1.0, 3.0])


def test_torque_forms():
    t = np.linspace(-1.0, 3.0, 41)
    step = Torque(form="step", value=2.0, time=1.0, before=-1.0)
    np.testing.assert_array_equal(step(t), np.where(t < 1.0, -1.0, 2.0))
    assert not step.lipschitz and Torque(form="ramp", value=1.0, ramp_time=2.0).lipschitz
    ramp = Torque(form="ramp", value=3.0, ramp_time=2.0, start=0.5)
    np.testing.assert_allclose(ramp(t), 3.0 * np.clip((t - 0.5) / 2.0, 0, 1))
    s = Torque(form="sine", amplitude=2.0, frequency=0.5, offset=1.0)
    np.testing.assert_allclose(s(t), 1.0 + 2.0 * np.sin(np.pi * t))
    # picklable: sweeps send torques to worker processes
    assert pickle.loads(pickle.dumps(ramp))(1.5) == ramp(1.5)
    with pytest.raises(ValueError, match="torque.form"):
        Torque(form="expr")


def test_section_geometry_polar_moment():
    s = section_from_geometry(100.0, 0.2, 0.1, material_density=8000.0, material_shear_modulus=80e9)
    Ip = math.pi * (0.2 ** 4 - 0.1 ** 4) / 32
    assert math.isclose(s.density, 8000.0 * Ip) and math.isclose(s.shear_modulus, 80e9 * Ip)
    # the wave speed does not depend on the cross-section
    assert math.isclose(math.sqrt(s.shear_modulus / s.density), math.sqrt(80e9 / 8000.0))


@pytest.mark.parametrize("path", sorted(glob.glob(os.path.join(CONFIGS, "*.toml"))), ids=os.path.basename)
def test_example_configs_validate(path):
    with open(path, "rb") as fh:
        if "wellbore" in tomllib.load(fh):   # a field-case file (drill fieldcase): its own schema
            from drill.studies.fieldcase_io import load_fieldcase

            assert load_fieldcase(path).wellbore.length > 0
            return
    cfg = load_config(path)
    if cfg.preset is None:
        m = cfg.build_model()
        assert m.length > 0
    assert any("convergence" in os.path.basename(p) for p in glob.glob(os.path.join(CONFIGS, "*.toml")))


# ----------------------------------------------------------------------------------------------
# dumps_toml (tomli-w): exact round trips, NaN/inf, every control character escaped
# ----------------------------------------------------------------------------------------------
import tomllib  # noqa: E402

from hypothesis import given, settings  # noqa: E402
from hypothesis import strategies as st  # noqa: E402

from drill.studies.config import dumps_toml  # noqa: E402


def _same(a, b) -> bool:
    """Equality with NaN equal to NaN (and -0.0 told from 0.0), recursively."""
    if isinstance(a, float) and isinstance(b, float):
        return (math.isnan(a) and math.isnan(b)) or (a == b and math.copysign(1, a) == math.copysign(1, b))
    if isinstance(a, dict) and isinstance(b, dict):
        return a.keys() == b.keys() and all(_same(a[k], b[k]) for k in a)
    if isinstance(a, list) and isinstance(b, list):
        return len(a) == len(b) and all(_same(x, y) for x, y in zip(a, b))
    return type(a) is type(b) and a == b


def test_dumps_toml_escapes_every_control_character():
    every = "".join(chr(c) for c in range(0x20)) + "\x7f" + '"\\' + "\u0085\u2028é"
    d = {"title": every, "model": {"bit_friction": {"law": every}}, every: 1, "sections": [{every: every}]}
    text = dumps_toml(d)
    assert tomllib.loads(text) == d
    # raw in the text only the line ends between entries and tab (allowed in TOML basic strings)
    assert not any(chr(c) in text for c in range(0x20) if chr(c) not in "\n\t") and "\x7f" not in text


def test_dumps_toml_writes_nan_and_inf_as_toml_and_floats_bit_exact():
    d = {"a": float("nan"), "b": float("inf"), "c": -float("inf"), "d": 0.1, "e": 5e-324, "f": -0.0,
         "g": 1.7976931348623157e308, "nested": {"x": [float("nan"), 1e-310, 2.5]}}
    text = dumps_toml(d)
    assert "a = nan" in text and "b = inf" in text and "c = -inf" in text
    assert _same(tomllib.loads(text), d)


SCALARS = st.one_of(st.floats(allow_nan=True, allow_infinity=True), st.integers(-2 ** 63, 2 ** 63 - 1),
                    st.booleans(), st.text())
KEYS = st.text(min_size=1, max_size=8)
VALUES = st.recursive(SCALARS, lambda inner: st.one_of(st.lists(inner, max_size=4),
                                                       st.dictionaries(KEYS, inner, max_size=4)), max_leaves=12)


@settings(max_examples=300, deadline=None)
@given(st.dictionaries(KEYS, VALUES, max_size=6))
def test_dumps_toml_round_trips_exactly(d):
    assert _same(tomllib.loads(dumps_toml(d)), d)


@pytest.mark.parametrize("bad, name", [(None, "NoneType"), (1j, "complex"), (np.int64(3), "int64"),
                                       ({"x": {1, 2}}, "set")])
def test_dumps_toml_refuses_values_toml_cannot_hold(bad, name):
    with pytest.raises(ValueError, match=rf"dumps_toml: cannot write .*{name}"):
        dumps_toml({"a": bad})
    with pytest.raises(ValueError, match="data must be a mapping"):
        dumps_toml([1, 2])
