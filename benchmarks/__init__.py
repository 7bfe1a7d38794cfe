"""Benchmarks and figures: thin command-line shells over the functions in this package.

Run from the repository root, e.g. ``python -m benchmarks.paper_figure``.
"""
