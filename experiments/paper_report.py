"""Paper reproduction report: l = 1 and l = 10, oracle and measured mode, figures + tables.

    python experiments/paper_report.py [--out DIR] [--quick]

Thin wrapper around ``drill report`` (drill.studies.reproduce.paper_report).
"""
import sys

from drill.cli import main

if __name__ == "__main__":
    args = sys.argv[1:]
    if "--out" not in args:
        args += ["--out", "results/paper_report"]
    sys.exit(main(["report"] + args))
