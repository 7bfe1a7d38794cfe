"""The committed results are what the commands print: a fresh default run of the benchmark
reproduces ``docs/benchmark/results.csv`` byte for byte, and every benchmark row the README and
``docs/benchmark-stdout.md`` show is a row of the fresh table (issue 15: docs that cannot drift).

The run is deterministic (common random numbers per cell, deterministic policies, the cells in a
fixed order whatever finishes first) on one numeric platform (``results.json`` names it:
:func:`benchmarks.reports.numeric_platform`; elsewhere the comparison is skipped, saying so: on
another CPU the same code agrees to rounding step by step, and the PPO rows' closed loops amplify
that), so any difference is a change of behaviour that the docs have not caught up with:
regenerate them with the command the README names, ``python -m benchmarks.compare --out
docs/benchmark`` (its stdout into ``docs/benchmark-stdout.md``).
"""

import json
from pathlib import Path

import pytest

from benchmarks import compare
from benchmarks.reports import numeric_platform

ROOT = Path(__file__).resolve().parents[2]
DOCS = ROOT / "docs"


def benchmark_rows(text, columns):
    """The rows of ``text`` that are rows of a benchmark table: a scenario first, ``columns`` cells."""
    return [
        line
        for line in text.splitlines()
        if line.startswith(("| paper |", "| clutter |")) and line.count("|") == columns + 1
    ]


def _committed_platform():
    return json.loads((DOCS / "benchmark" / "results.json").read_text(encoding="utf-8")).get("platform")


def test_the_committed_results_name_the_platform_that_produced_them():
    assert set(_committed_platform() or {}) == set(numeric_platform())


def test_on_another_platform_the_byte_for_byte_comparison_is_skipped_saying_why(monkeypatch, tmp_path):
    other = {**numeric_platform(), "numpy_simd": "X86_V4 AVX512_ICL"}
    monkeypatch.setitem(globals(), "numeric_platform", lambda: other)
    with pytest.raises(pytest.skip.Exception, match="regenerate it here"):
        test_a_fresh_default_benchmark_reproduces_the_committed_results(tmp_path, None)


@pytest.mark.slow
def test_a_fresh_default_benchmark_reproduces_the_committed_results(tmp_path, capsys):
    committed, here = _committed_platform(), numeric_platform()
    if committed != here:  # the same to rounding, step by step; not byte for byte after 600 steps
        pytest.skip(
            f"docs/benchmark was produced on {committed}, this machine is {here}: regenerate it "
            "here (python -m benchmarks.compare --out docs/benchmark) to compare byte for byte"
        )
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
