"""The benchmarks: scripts that print measured tables (``python benchmarks/NAME.py``), and
``results`` (``python -m benchmarks.results --write docs/results.md``), which writes them
all into docs/results.md."""
