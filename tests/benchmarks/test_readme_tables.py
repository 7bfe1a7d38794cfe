"""The README's tables of results are the committed outputs' rows: a table whose header is the
header of a table in some ``docs/*-stdout.md`` (what a command of ``python -m benchmarks.docs``
printed) shows only rows that file holds, verbatim. A regenerated output whose rows the README
was not synced to fails here, without running the command (the benchmark's own rows are also
checked against a fresh run, in ``test_docs_drift.py``)."""

from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]


def tables(lines):
    """The tables of ``lines`` (markdown), each as ``(header, data rows)``."""
    found, block = [], []
    for line in [*lines, ""]:
        if line.startswith("|"):
            block.append(line)
            continue
        if len(block) > 2 and block[1].startswith("|---"):
            found.append((block[0], block[2:]))
        block = []
    return found


def committed_tables():
    """Header → the set of rows under it, over every committed standard output."""
    by_header: dict[str, set[str]] = {}
    for path in sorted((ROOT / "docs").glob("*-stdout.md")):
        for header, rows in tables(path.read_text(encoding="utf-8").splitlines()):
            by_header.setdefault(header, set()).update(rows)
    return by_header


def test_tables_are_found_in_markdown():
    text = ["intro", "| a | b |", "|---|---:|", "| 1 | 2 |", "| 3 | 4 |", "", "| x |", "not a table"]
    assert tables(text) == [("| a | b |", ["| 1 | 2 |", "| 3 | 4 |"])]


def test_every_result_row_the_readme_shows_is_a_committed_row():
    committed = committed_tables()
    readme = tables((ROOT / "README.md").read_text(encoding="utf-8").splitlines())
    checked = 0
    for header, rows in readme:
        if header not in committed:
            continue  # a table of the README's own (keys, definitions, layers)
        stale = [row for row in rows if row not in committed[header]]
        assert not stale, f"README rows under {header!r} that docs/*-stdout.md does not hold: {stale[:3]}"
        checked += len(rows)
    # The benchmark, models, robustness and throughput tables are all checked.
    assert checked > 100
    headers = {header.split("|")[1].strip() for header, _ in readme if header in committed}
    assert {"scenario", "disturbance", "environment", "ratio"} <= headers, headers
