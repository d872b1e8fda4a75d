"""Plausibility warnings for unit slips (issue 28): a tube diameter over 2 m or a steel/mud density
outside 500-20 000 kg/m³ in the physical inputs (drill.model.wellbore.Tubular, the geometry sections
of a configuration) warns with drill.errors.PlausibilityWarning, which the user can filter; the
model's own ``density`` (ρ J_p per metre, or 1 in the paper's normalisation) is not a density in
kg/m³ and is not checked."""
from __future__ import annotations

import glob
import tomllib
import warnings
from pathlib import Path

import pytest

import drill
from drill.errors import PlausibilityWarning
from drill.friction import Coulomb
from drill.model.wellbore import DENSITY_RANGE, MAX_DIAMETER, Survey, Tubular, Wellbore
from drill.studies.config import load_config, parse_config, section_from_geometry

ROOT = Path(__file__).resolve().parents[2]


def _plausibility(call):
    with warnings.catch_warnings(record=True) as rec:
        warnings.simplefilter("always")
        out = call()
    return out, [w for w in rec if issubclass(w.category, PlausibilityWarning)]


@pytest.mark.parametrize("kw, name", [
    (dict(outer_diameter=127.0, inner_diameter=0.108), "outer_diameter"),        # mm
    (dict(outer_diameter=5.0, inner_diameter=4.276), "outer_diameter"),          # inches
    (dict(outer_diameter=0.127, inner_diameter=0.108, density=7.85), "density"),  # g/cm³
    (dict(outer_diameter=0.127, inner_diameter=0.108, density=7.85e6), "density"),
    (dict(outer_diameter=0.127, inner_diameter=0.108, mud_density=1.2), "mud_density"),
])
def test_a_unit_slip_in_a_tubular_warns_naming_the_input(kw, name):
    tub, ws = _plausibility(lambda: Tubular(100.0, **kw))
    assert len(ws) >= 1 and all(name in str(w.message) for w in ws[:1]), [str(w.message) for w in ws]
    assert ws[0].filename == __file__             # the warning points at the user's line, not drill's
    assert tub.length == 100.0                    # a warning, not a refusal: the run goes on as asked


def test_plausible_tubulars_do_not_warn():
    lo, hi = DENSITY_RANGE
    for kw in (dict(outer_diameter=0.127, inner_diameter=0.108), dict(outer_diameter=MAX_DIAMETER, inner_diameter=0.0),
               dict(outer_diameter=0.2, inner_diameter=0.07, density=lo, mud_density=0.0),
               dict(outer_diameter=0.2, inner_diameter=0.07, density=hi, mud_density=1200.0)):
        _, ws = _plausibility(lambda: Tubular(10.0, **kw))
        assert ws == [], [str(w.message) for w in ws]


def test_the_warning_can_be_silenced_by_its_class():
    assert issubclass(PlausibilityWarning, UserWarning)
    with warnings.catch_warnings(record=True) as rec:
        warnings.simplefilter("always")
        warnings.simplefilter("ignore", PlausibilityWarning)
        Tubular(100.0, 127.0, 108.0)
    assert rec == []


def test_a_wellbore_of_a_unit_slip_warns():
    survey = Survey([0.0, 1000.0], [0.0, 30.0])
    _, ws = _plausibility(lambda: Wellbore(survey, [Tubular(1000.0, 0.127, 0.108, mud_density=1.3)],
                                           mu_static=0.3))
    assert any("mud_density" in str(w.message) for w in ws)


def test_a_geometry_section_in_mm_warns():
    _, ws = _plausibility(lambda: section_from_geometry(100.0, 127.0, 108.6))
    assert any("outer_diameter = 127 m" in str(w.message) for w in ws)
    _, ws = _plausibility(lambda: section_from_geometry(100.0, 0.127, 0.1086, material_density=7.85))
    assert any("density = 7.85" in str(w.message) for w in ws)


def test_a_configuration_in_mm_warns(tmp_path):
    cfg = tomllib.loads((ROOT / "experiments" / "configs" / "field_scale_open_loop.toml").read_text())
    _, ws = _plausibility(lambda: parse_config(cfg).build_model())
    assert ws == []
    for sec in cfg["model"]["sections"]:
        if "outer_diameter" in sec:
            sec["outer_diameter"] *= 1000.0
            sec["inner_diameter"] = sec.get("inner_diameter", 0.0) * 1000.0
    _, ws = _plausibility(lambda: parse_config(cfg).build_model())
    assert ws and all("mm or inches" in str(w.message) for w in ws)


def test_the_field_presets_and_configs_are_plausible():
    """No shipped preset or configuration trips the check (the ranges fit real strings)."""
    for build in (drill.presets.field_scale, drill.presets.well_b):
        _, ws = _plausibility(build)
        assert ws == [], (build.__name__, [str(w.message) for w in ws])
    for path in sorted(glob.glob(str(ROOT / "experiments" / "configs" / "*.toml"))):
        _, ws = _plausibility(lambda: _try_load(path))
        assert ws == [], (path, [str(w.message) for w in ws])


def _try_load(path):
    try:
        return load_config(path).build_model()
    except ValueError:
        return None                                # not a run configuration (sweeps, field cases)


def test_the_models_density_is_not_checked():
    """The model's density is ρ J_p [kg m] (field convention) or 1 (the paper's units): neither is
    a density in kg/m³, so DrillString itself does not warn."""
    _, ws = _plausibility(lambda: drill.DrillString(length=1.0, density=1.0, shear_modulus=1.0, bit_inertia=1.0,
                                                    Gamma=1.0, bit_friction=Coulomb(level=0.5)))
    assert ws == []
