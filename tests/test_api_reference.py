"""The API reference is generated from the docstrings and built here, so in CI (issue 28): every name
of the packages' ``__all__`` appears in it, and every public function, class, method and property
of the public API has a docstring."""
from __future__ import annotations

import importlib
import inspect
import re
import warnings

import pytest

import drill
import monotone
from drill import apiref

pytest.importorskip("pdoc")


@pytest.fixture(scope="module")
def reference(tmp_path_factory):
    out = tmp_path_factory.mktemp("api")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")          # pdoc imports every module (numba, matplotlib notices)
        pages = apiref.build(out)
    return out, pages


def _page(out, module: str):
    return out / (module.replace(".", "/") + ".html")


def test_every_module_has_a_page(reference):
    out, pages = reference
    assert (out / "index.html") in pages
    for mod in apiref.MODULES:
        assert _page(out, mod).is_file(), mod


@pytest.mark.parametrize("pkg", [monotone, drill], ids=["monotone", "drill"])
def test_every_name_of_all_is_in_the_reference(reference, pkg):
    out, _ = reference
    html = _page(out, pkg.__name__).read_text(encoding="utf-8")
    missing = []
    for name in pkg.__all__:
        obj = getattr(pkg, name)
        if inspect.ismodule(obj):
            if not _page(out, obj.__name__).is_file():
                missing.append(name)
        elif not re.search(rf'id="{re.escape(name)}"', html):
            missing.append(name)
    assert not missing, f"{pkg.__name__}: not in the reference: {missing}"


def _undocumented(mod) -> list[str]:
    """The functions and classes of ``mod.__all__`` without a docstring, and the public methods and
    properties of those classes without one (a docstring inherited from a base class counts)."""
    missing = []
    for name in getattr(mod, "__all__", []):
        obj = getattr(mod, name)
        if not (inspect.isfunction(obj) or inspect.isclass(obj)):
            continue
        if not inspect.getdoc(obj):
            missing.append(f"{mod.__name__}.{name}")
        if not inspect.isclass(obj):
            continue
        for attr, member in vars(obj).items():
            if attr.startswith("_"):
                continue
            if isinstance(member, property):
                doc = member.__doc__ or next((inspect.getdoc(getattr(base, attr)) for base in obj.__mro__[1:]
                                              if isinstance(getattr(base, attr, None), property)
                                              and getattr(base, attr).__doc__), None)
            elif isinstance(member, (staticmethod, classmethod)) or inspect.isfunction(member):
                doc = inspect.getdoc(getattr(obj, attr))
            else:
                continue
            if not doc:
                missing.append(f"{mod.__name__}.{name}.{attr}")
    return missing


@pytest.mark.parametrize("module", apiref.MODULES)
def test_every_public_function_has_a_docstring(module):
    assert _undocumented(importlib.import_module(module)) == []


def test_the_check_finds_an_undocumented_method():
    """The docstring check can fail: a class with an undocumented public method is reported."""
    import types

    class Probe:
        """Documented."""

        def documented(self):
            """Yes."""

        def bare(self):
            pass

        @property
        def bare_property(self):
            return 1

    mod = types.ModuleType("probe")
    mod.Probe, mod.__all__ = Probe, ["Probe"]
    assert _undocumented(mod) == ["probe.Probe.bare", "probe.Probe.bare_property"]


def test_the_command_builds_the_reference(tmp_path, capsys):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        assert apiref.main([str(tmp_path / "ref")]) == 0
    assert "pages in" in capsys.readouterr().out
    assert (tmp_path / "ref" / "monotone.html").is_file()
    assert apiref.main([]) == 2
