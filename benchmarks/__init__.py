"""Benchmarks (``make bench`` = ``python -m benchmarks.run``); see benchmarks/run.py for the interface."""
