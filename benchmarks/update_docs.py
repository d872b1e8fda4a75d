"""Copy a ``drill bench`` Markdown report into docs/benchmarks.md.

    drill bench --out results/bench --quick
    python benchmarks/update_docs.py results/bench/bench.md

Replaces the text between the markers ``<!-- bench:begin -->`` and ``<!-- bench:end -->`` of
docs/benchmarks.md with the report (its top-level heading demoted to a level-3 heading), so
the figures in the docs are exactly those of the run.
"""
from __future__ import annotations

import argparse
import os
import sys
from pathlib import Path

DOC = Path(__file__).resolve().parents[1] / "docs" / "benchmarks.md"
BEGIN, END = "<!-- bench:begin -->", "<!-- bench:end -->"


def demote(md: str) -> str:
    """Shift every heading down two levels (# -> ###) so the report nests in the page."""
    out = []
    for line in md.splitlines():
        out.append("##" + line if line.startswith("#") else line)
    return "\n".join(out).strip() + "\n"


def splice(doc: str, report: str) -> str:
    if BEGIN not in doc or END not in doc or doc.index(BEGIN) > doc.index(END):
        raise ValueError(f"docs/benchmarks.md must contain {BEGIN} ... {END}")
    head, rest = doc.split(BEGIN, 1)
    _, tail = rest.split(END, 1)
    return head + BEGIN + "\n" + demote(report) + END + tail


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("report", help="bench.md written by drill bench")
    ap.add_argument("--doc", default=str(DOC), help="the page to update (default docs/benchmarks.md)")
    a = ap.parse_args(argv)
    doc = Path(a.doc)
    new = splice(doc.read_text(), Path(a.report).read_text())
    tmp = doc.with_suffix(".md.tmp")
    tmp.write_text(new)
    os.replace(tmp, doc)
    print(f"updated {doc}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
