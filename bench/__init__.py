"""Benchmarks of the framework, run from the repository root as ``python -m bench.<name>`` (docs/benchmarks.md)."""
