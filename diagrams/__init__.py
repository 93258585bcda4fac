"""Bundled scenarios, sweep files and runnable scripts, installed as drake_mm.diagrams; see drake_mm/io/resources.py."""
