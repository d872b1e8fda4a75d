"""Every code block in README.md and docs/*.md runs as written (issue 15).

A small collector of our own rather than a plugin: pytest-codeblocks also executes the ``bash``
blocks (the README's install-and-run commands and ``drill bench`` would run inside the suite),
and pytest-markdown-docs drops unmarked blocks silently instead of reporting them as skipped.
Here:

* every ```` ```python ```` block is one test; the blocks of one page run in order in one shared
  namespace (a tutorial builds on its earlier blocks), in a fresh temporary working directory;
* a block preceded by ``<!-- schematic: why -->`` is shown as SKIPPED with that reason;
* every ``drill ...`` command line in a ``bash`` block is parsed by the CLI's own parser (not run),
  so a flag the CLI does not have (say ``drill sweep --quick``) fails here.
"""
from __future__ import annotations

import os
import re
import shlex
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PAGES = [ROOT / "README.md"] + sorted((ROOT / "docs").glob("*.md"))
FENCE = re.compile(r"^```(\w*)[^\n]*\n(.*?)^```\s*$", re.S | re.M)
SCHEMATIC = re.compile(r"<!--\s*schematic:\s*(.*?)\s*-->\s*$")


def _blocks(page: Path):
    text = page.read_text(encoding="utf-8")
    for m in FENCE.finditer(text):
        before = text[: m.start()].rstrip("\n").rsplit("\n", 1)[-1]
        skip = SCHEMATIC.search(before)
        line = text.count("\n", 0, m.start()) + 1
        yield m.group(1), m.group(2), line, (skip.group(1) if skip else None)


PY = [(p, code, line, skip) for p in PAGES for lang, code, line, skip in _blocks(p) if lang == "python"]
SH = [(p, cmd, line) for p in PAGES for lang, code, line, _ in _blocks(p) if lang in ("bash", "sh", "shell", "console", "")
      for cmd in re.split(r"&&|\n", code.replace("\\\n", " ")) if cmd.strip().startswith("drill ")]
_NAMESPACES: dict[Path, dict] = {}


def test_the_pages_have_blocks():
    assert any(p.name == "README.md" for p, *_ in PY) and len(PY) >= 5 and len(SH) >= 4


@pytest.mark.parametrize("page, code, line, skip", PY, ids=[f"{p.relative_to(ROOT)}:{line}" for p, _, line, _ in PY])
def test_python_block_runs_as_written(page, code, line, skip, tmp_path, monkeypatch):
    if skip is not None:
        pytest.skip(f"schematic: {skip}")
    # as a reader runs it from a checkout: the repository's folders are at hand, but what the
    # block writes lands in a temporary directory
    for d in ("experiments", "docs"):
        (tmp_path / d).symlink_to(ROOT / d)
    monkeypatch.chdir(tmp_path)
    monkeypatch.setattr(sys, "path", list(sys.path))
    monkeypatch.setenv("MPLBACKEND", "Agg")
    ns = _NAMESPACES.setdefault(page, {"__name__": f"docs_{page.stem}"})
    exec(compile(code, f"{page.relative_to(ROOT)}:{line}", "exec"), ns)


@pytest.mark.parametrize("page, cmd, line", SH, ids=[f"{p.relative_to(ROOT)}:{line}:{c.split()[1]}" for p, c, line in SH])
def test_drill_command_parses(page, cmd, line):
    from drill.cli import build_parser

    argv = shlex.split(cmd.split("#", 1)[0])[1:]
    try:
        build_parser().parse_args(argv)
    except SystemExit as exc:  # argparse exits 2 on an unknown flag or a bad choice
        pytest.fail(f"{page.relative_to(ROOT)}:{line}: `{cmd.strip()}` is not a valid drill command (exit {exc.code})")
