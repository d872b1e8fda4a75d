"""The API reference of ``monotone`` and ``drill``, generated from the docstrings by pdoc (the
``docs`` extra, in the ``test`` extra too; ``tests/test_api_reference.py`` builds it in CI)::

    python -m pip install -e ".[docs]"
    python -m drill.apiref docs/api          # writes docs/api/index.html, monotone.html, drill.html, ...

:data:`MODULES` are the pages: the two packages (every name of their ``__all__``) and the public
modules that ``drill`` re-exports under short names (``drill.grid`` is :mod:`drill.numerics.grid`, ...),
which pdoc would not reach from ``drill`` alone.
"""
from __future__ import annotations

import sys
from pathlib import Path
from typing import Sequence

__all__ = ["MODULES", "build"]


def _modules() -> tuple[str, ...]:
    import drill

    return ("monotone", "drill", *sorted(set(drill._MODULES.values())))


#: the modules the reference documents (their pages and the pages of their ``__all__`` members)
MODULES: tuple[str, ...] = _modules()


def build(out: str | Path) -> list[Path]:
    """Write the HTML reference of :data:`MODULES` into the folder ``out`` (created); returns the
    pages written.  ImportError naming the ``docs`` extra when pdoc is not installed."""
    try:
        import pdoc
    except ImportError as exc:
        raise ImportError("the API reference needs pdoc, the 'docs' extra of drillfunnel: "
                          "python -m pip install -e \".[docs]\"") from exc
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    pdoc.render.configure(docformat="restructuredtext", math=False, search=True, show_source=False)
    pdoc.pdoc(*MODULES, output_directory=out)
    return sorted(out.rglob("*.html"))


def main(argv: Sequence[str] | None = None) -> int:
    """``python -m drill.apiref DIR``: build the reference into DIR."""
    args = list(sys.argv[1:] if argv is None else argv)
    if len(args) != 1 or args[0].startswith("-"):
        print("usage: python -m drill.apiref DIR", file=sys.stderr)
        return 2
    pages = build(args[0])
    print(f"API reference: {len(pages)} pages in {args[0]} (open {Path(args[0]) / 'index.html'})")
    return 0


if __name__ == "__main__":  # pragma: no cover
    raise SystemExit(main())
