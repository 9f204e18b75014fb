"""Benchmarks of the library itself (``seairl bench env / throughput / workbench``); the studies that write
``docs/results/`` live in ``experiments/``."""
