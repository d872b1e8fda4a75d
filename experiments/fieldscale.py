"""Field-scale case: 2000 m steel string (drill pipe + BHA sections), open loop and funnel loop.

    python experiments/fieldscale.py [--out DIR] [--quick]

Thin wrapper around ``drill fieldscale`` (drill.studies.fieldscale.fieldscale_study).
"""
import sys

from drill.cli import main

if __name__ == "__main__":
    args = sys.argv[1:]
    if "--out" not in args:
        args += ["--out", "results/fieldscale"]
    sys.exit(main(["fieldscale"] + args))
