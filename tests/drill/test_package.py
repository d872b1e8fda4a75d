"""drill's package face is a plain module (issue 26, item 3): no replaced module class, one module
object per public path however it is reached, ``drill.simulate`` the function whatever was imported.

Each check runs in a fresh interpreter: the point is the order of imports."""
from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]


def run(code: str) -> None:
    subprocess.run([sys.executable, "-c", code], check=True, cwd=ROOT)


def test_the_package_is_a_plain_module():
    run("import types, drill; assert type(drill) is types.ModuleType, type(drill)")


@pytest.mark.parametrize("name, home", [("friction", "drill.model.friction"),
                                        ("characteristics", "drill.numerics.characteristics"),
                                        ("controllers", "drill.control.controllers")])
def test_a_public_path_is_its_home_module_in_every_order(name, home):
    # attribute first, then the import statement
    run(f"import importlib, drill; a = drill.{name}; import drill.{name}; "
        f"h = importlib.import_module('{home}'); assert a is drill.{name} is h, (a, drill.{name}, h)")
    # the import statement first, then the attribute
    run(f"import importlib, drill.{name}; import drill; "
        f"h = importlib.import_module('{home}'); assert drill.{name} is h, (drill.{name}, h)")
    # from-imports give the home module's objects
    run(f"import importlib; from drill.{name} import __all__ as names; h = importlib.import_module('{home}'); "
        f"import drill.{name} as m; assert m is h and all(getattr(m, n) is getattr(h, n) for n in names)")


def test_drill_simulate_stays_the_function_after_its_module_is_imported():
    run("import drill, drill.simulation, drill.studies.config_runs; "
        "assert callable(drill.simulate) and drill.simulate is drill.simulation.simulate, drill.simulate")
    run("import drill.simulation; import drill; assert drill.simulate is drill.simulation.simulate")


def test_import_drill_is_lazy():
    run("import sys, drill; assert 'numpy' not in sys.modules and 'monotone' not in sys.modules, "
        "sorted(m for m in sys.modules if m.startswith(('numpy', 'monotone')))")
