"""Figure scripts (run them as ``python viz/<name>.py``; docs/figures.md) and the paper's reference numbers."""
