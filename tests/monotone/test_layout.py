"""The layout of ``monotone`` (issue 26, item 4): a declared public face, layers that import only
downwards, solver paths registered from above, and no knowledge of ``drill``.

The layers, bottom up: the foundation (numbers, errors, roots), ``operators``, ``laws``, then
``solvers`` and ``evolution`` side by side, ``checks``, ``phs``, ``demo``.  These tests read the
code's own imports (ast), so a new module that imports upwards fails here by name.
"""
from __future__ import annotations

import ast
import importlib
import re
import subprocess
import sys
from pathlib import Path

import pytest

import monotone
import monotone as mt

ROOT = Path(monotone.__file__).resolve().parent
FACES = ["monotone", "monotone.operators", "monotone.laws", "monotone.solvers", "monotone.solvers.banded",
         "monotone.evolution", "monotone.phs"]
LAYER = {"numbers": 0, "errors": 0, "roots": 1, "operators": 2, "laws": 3, "solvers": 4, "evolution": 4,
         "checks": 5, "phs": 6, "demo": 7}


def _modules():
    for p in sorted(ROOT.rglob("*.py")):
        rel = p.relative_to(ROOT.parent).with_suffix("")
        parts = list(rel.parts)
        if parts[-1] == "__init__":
            parts = parts[:-1]
        yield ".".join(parts), p


def _layer(mod: str) -> int | None:
    parts = mod.split(".")
    return LAYER.get(parts[1]) if len(parts) > 1 else None


def _imports(mod: str, path: Path):
    """(line, absolute module) of every monotone import of a file (lazy ones inside functions too)."""
    tree = ast.parse(path.read_text(encoding="utf-8"))
    pkg = mod if path.name == "__init__.py" else mod.rsplit(".", 1)[0]
    for n in ast.walk(tree):
        if isinstance(n, ast.ImportFrom):
            if n.level:
                base = pkg.split(".")[: len(pkg.split(".")) - (n.level - 1)]
                target = ".".join(base + ([n.module] if n.module else []))
            else:
                target = n.module or ""
            if target == "monotone" or target.startswith("monotone."):
                names = [a.name for a in n.names]
                yield n.lineno, target, names
        elif isinstance(n, ast.Import):
            for a in n.names:
                if a.name.startswith("monotone"):
                    yield n.lineno, a.name, []


@pytest.mark.parametrize("face", FACES)
def test_every_face_declares_its_names_and_they_resolve(face):
    m = importlib.import_module(face)
    assert isinstance(m.__all__, list) and len(m.__all__) == len(set(m.__all__)), face
    for name in m.__all__:
        assert hasattr(m, name), f"{face}.__all__ names {name}, which it does not define"


def test_the_top_face_is_the_subpackages_faces():
    """``mt.X`` is the object of the subpackage that owns it (one object, two paths), and every name
    the docs use through ``import monotone as mt`` is there, the banded engine included."""
    owners = [importlib.import_module(f) for f in FACES[1:] if f != "monotone.phs"]   # phs stands on its own
    for name in mt.__all__:
        obj = getattr(mt, name)
        homes = [o for o in owners if name in o.__all__]
        if homes:
            assert all(getattr(o, name) is obj for o in homes), name
    for name in ("BandedInclusion", "BandedResolvent", "Coulomb", "Nemytskii", "Linear", "resolve_sum",
                 "prox_clarabel", "implicit_euler", "BoundaryControlSystem", "check_monotone", "SolverFailure"):
        assert name in mt.__all__, name
    from monotone.solvers.banded import LOCAL_WINDOW_CAP, BandedInclusion, green_halfwidth
    from monotone.solvers.banded.inclusion import BandedInclusion as B2
    assert BandedInclusion is B2 is mt.BandedInclusion and LOCAL_WINDOW_CAP >= 1
    assert green_halfwidth(3.0 * __import__("numpy").ones(5), -__import__("numpy").ones(4)) >= 8


def test_layers_import_only_downwards():
    """No module imports a module of a higher layer, nor of a layer beside it (solvers <-> evolution)."""
    bad = []
    for mod, path in _modules():
        own = _layer(mod)
        if own is None:
            continue
        own_pkg = mod.split(".")[1]
        for line, target, names in _imports(mod, path):
            if target == "monotone":
                if mod not in ("monotone", "monotone.demo"):
                    bad.append(f"{path.name}:{line} imports the top face")
                continue
            t = _layer(target)
            if t is None or target.split(".")[1] == own_pkg:
                continue
            if t >= own:
                bad.append(f"{mod}:{line} (layer {own}) imports {target} (layer {t})")
    assert not bad, "\n".join(bad)


def test_inside_a_subpackage_modules_import_modules_not_faces():
    """Inside the layers a module imports the defining module, never a face (a face is for users; a
    module that imported its own package's face would see it half built)."""
    faces = set(FACES)
    bad = []
    for mod, path in _modules():
        if path.name == "__init__.py" or mod.startswith(("monotone.phs", "monotone.demo")):
            continue
        for line, target, names in _imports(mod, path):
            submodules = all((ROOT.parent / target.replace(".", "/") / f"{n}.py").exists() for n in names)
            if target in faces and not (names and submodules):    # `from . import kernels` is a module
                bad.append(f"{mod}:{line} imports the face {target}")
    assert not bad, "\n".join(bad)


def test_solver_paths_are_registered_by_the_solvers_face():
    """The registry lives with the operators (which look paths up by name); it is filled from above,
    by :mod:`monotone.solvers`, and by no module below it."""
    from monotone.operators.resolvent import resolvent_path
    assert resolvent_path("clarabel") is mt.prox_clarabel
    assert resolvent_path("sum") is mt.resolve_sum
    callers = []
    for mod, path in _modules():
        tree = ast.parse(path.read_text(encoding="utf-8"))
        for n in ast.walk(tree):
            if isinstance(n, ast.Call) and getattr(n.func, "id", getattr(n.func, "attr", None)) == "register_resolvent_path":
                callers.append(mod)
    assert callers == ["monotone.solvers", "monotone.solvers"], callers


def test_monotone_names_no_module_of_drill():
    """``monotone`` knows nothing of the programs built on it: no docstring or comment names a
    ``drill.`` module path (the drill string as a physical example is fine)."""
    hits = []
    for mod, path in _modules():
        for k, line in enumerate(path.read_text(encoding="utf-8").splitlines(), 1):
            if re.search(r"\bdrill\.[a-z_]+|:mod:`drill\b|\bimport drill\b", line):
                hits.append(f"{path.relative_to(ROOT.parent)}:{k}: {line.strip()}")
    assert not hits, "\n".join(hits)


def test_import_monotone_does_not_compile_the_banded_passes():
    """The compiled passes (numba) are imported when the banded path is first built, not by
    ``import monotone`` (so importing the toolkit never compiles)."""
    code = "import sys, monotone; assert 'numba' not in sys.modules, 'numba imported by import monotone'"
    subprocess.run([sys.executable, "-c", code], check=True, cwd=ROOT.parent)
