#!/usr/bin/env python3
"""The paper's example end to end: the 5-DOF mobile manipulator follows a line
in task space; writes summary.json, log.npz, posture_error.png (Figure 2) and
replay.html to out/paper_5dof (or --out). Same as `drake-mm simulate paper_5dof`."""

import sys

from drake_mm.cli.app import main

if __name__ == "__main__":
    sys.exit(main(["simulate", "paper_5dof", *sys.argv[1:]]))
