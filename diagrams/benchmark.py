#!/usr/bin/env python3
"""Benchmark the closed loop: same as `drake-mm bench` (see benchmarks/benchmark.py)."""

import sys

from drake_mm.cli.app import main

if __name__ == "__main__":
    sys.exit(main(["bench", *sys.argv[1:]]))
