"""Copy a ``drill bench`` Markdown report into docs/benchmarks.md.

    drill bench --out results/bench --quick
    python benchmarks/update_docs.py results/bench/bench.md                 # the quick run
    python benchmarks/update_docs.py results/bench-full/bench.md --name bench-full

Replaces the text between the markers ``<!-- NAME:begin -->`` and ``<!-- NAME:end -->`` (NAME
"bench" by default) of docs/benchmarks.md with the report (its top-level heading demoted to a level-3 heading), so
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


def splice(doc: str, report: str, name: str = "bench") -> str:
    begin, end = f"<!-- {name}:begin -->", f"<!-- {name}:end -->"
    if begin not in doc or end not in doc or doc.index(begin) > doc.index(end):
        raise ValueError(f"docs/benchmarks.md must contain {begin} ... {end}")
    head, rest = doc.split(begin, 1)
    _, tail = rest.split(end, 1)
    return head + begin + "\n" + demote(report) + end + tail


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("report", help="bench.md written by drill bench")
    ap.add_argument("--doc", default=str(DOC), help="the page to update (default docs/benchmarks.md)")
    ap.add_argument("--name", default="bench", help="marker name (default bench; bench-full for the full run)")
    a = ap.parse_args(argv)
    doc = Path(a.doc)
    new = splice(doc.read_text(), Path(a.report).read_text(), a.name)
    tmp = doc.with_suffix(".md.tmp")
    tmp.write_text(new)
    os.replace(tmp, doc)
    print(f"updated {doc}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
