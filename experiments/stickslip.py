"""Stick-slip study: set-valued Coulomb vs regularised laws, Stribeck limit cycles, regime map.

    python experiments/stickslip.py [--out DIR] [--quick] [--workers N] [--dask ADDR] [--resume]

Thin wrapper around ``drill stickslip`` (drill.studies.stickslip.stickslip_study).
"""
import sys

from drill.cli import main

if __name__ == "__main__":
    args = sys.argv[1:]
    if "--out" not in args:
        args += ["--out", "results/stickslip"]
    sys.exit(main(["stickslip"] + args))
