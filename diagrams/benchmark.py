#!/usr/bin/env python3
"""Benchmark the closed loop: same as `drake-mm bench` (see drake_mm/benchmark.py)."""

import sys

from drake_mm.benchmark import main

if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
