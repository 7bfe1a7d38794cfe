"""The committed results are what the commands print: a fresh default run of the benchmark
reproduces ``docs/benchmark/results.csv`` byte for byte, and every benchmark row the README and
``docs/benchmark-stdout.md`` show is a row of the fresh table (issue 15: docs that cannot drift).

The run is deterministic (common random numbers per cell, deterministic policies, the cells in a
fixed order whatever finishes first), so any difference is a change of behaviour that the docs
have not caught up with: regenerate them with the command the README names,
``python -m benchmarks.compare --out docs/benchmark`` (its stdout into ``docs/benchmark-stdout.md``).
"""

from pathlib import Path

import pytest

from benchmarks import compare

ROOT = Path(__file__).resolve().parents[2]
DOCS = ROOT / "docs"


def benchmark_rows(text, columns):
    """The rows of ``text`` that are rows of a benchmark table: a scenario first, ``columns`` cells."""
    return [
        line
        for line in text.splitlines()
        if line.startswith(("| paper |", "| clutter |")) and line.count("|") == columns + 1
    ]


@pytest.mark.slow
def test_a_fresh_default_benchmark_reproduces_the_committed_results(tmp_path, capsys):
    compare.main(["--out", str(tmp_path), "--no-progress"])
    printed = capsys.readouterr().out
    fresh_csv = (tmp_path / "results.csv").read_text(encoding="utf-8")
    committed_csv = (DOCS / "benchmark" / "results.csv").read_text(encoding="utf-8")
    assert fresh_csv == committed_csv, "docs/benchmark/results.csv differs from a fresh default run"
    header = next(line for line in printed.splitlines() if line.startswith("| scenario | D |"))
    columns = header.count("|") - 1
    fresh = set(benchmark_rows(printed, columns))
    assert len(fresh) == len(committed_csv.splitlines()) - 1  # one row per cell
    for name in ("README.md", "docs/benchmark-stdout.md"):
        shown = benchmark_rows((ROOT / name).read_text(encoding="utf-8"), columns)
        assert shown, name
        stale = [row for row in shown if row not in fresh]
        assert not stale, f"{name} shows rows a fresh run does not print: {stale[:3]}"
