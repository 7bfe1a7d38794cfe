"""The CBF sweep: its selection rule, the comparison's setting, the command end to end."""

import json
from pathlib import Path
from types import SimpleNamespace

import pytest

from benchmarks import cbf_sweep
from benchmarks.cbf_sweep import SweepPoint, best
from benchmarks.cells import CBF_SETTINGS

DOCS = Path(__file__).resolve().parents[2] / "docs" / "cbf_sweep" / "cbf_sweep.json"


def point(lookahead, gamma, *, stuck, failure, success, correction=0.1, scenario="paper"):
    summary = SimpleNamespace(
        stuck=SimpleNamespace(k=stuck),
        failure=SimpleNamespace(k=failure),
        success=SimpleNamespace(k=success),
        mean_correction=correction,
    )
    return SweepPoint(lookahead, gamma, "goal", scenario, summary)


def test_best_takes_the_least_stuck_of_the_settings_that_never_violate():
    points = [
        point(0.02, 5.0, stuck=0, failure=1, success=99),  # never stuck, but violates
        point(0.1, 5.0, stuck=3, failure=0, success=97),
        point(0.1, 5.0, stuck=1, failure=0, success=99, scenario="clutter"),  # 4 in all
        point(0.2, 2.0, stuck=2, failure=0, success=98),
        point(0.2, 2.0, stuck=1, failure=0, success=99, scenario="clutter"),  # 3 in all
    ]
    assert best(points) == {"lookahead": 0.2, "gamma": 2.0}
    # Ties on stuck: more successes, then the smaller correction.
    tied = [
        point(0.1, 1.0, stuck=0, failure=0, success=90),
        point(0.1, 2.0, stuck=0, failure=0, success=95, correction=0.3),
        point(0.1, 5.0, stuck=0, failure=0, success=95, correction=0.2),
    ]
    assert best(tied) == {"lookahead": 0.1, "gamma": 5.0}
    assert best([point(0.1, 1.0, stuck=0, failure=2, success=98)]) is None


def test_the_comparisons_setting_is_the_committed_sweeps_choice():
    payload = json.loads(DOCS.read_text())
    assert payload["config"]["policies"] == ["goal"]
    points = [
        SweepPoint(
            row["lookahead"],
            row["gamma"],
            row["policy"],
            row["scenario"],
            SimpleNamespace(
                stuck=SimpleNamespace(k=round(row["stuck_rate"] * row["episodes"])),
                failure=SimpleNamespace(k=round(row["failure_rate"] * row["episodes"])),
                success=SimpleNamespace(k=round(row["success_rate"] * row["episodes"])),
                mean_correction=row["mean_correction"],
            ),
        )
        for row in payload["points"]
    ]
    assert best(points) == payload["best"] == CBF_SETTINGS


def test_the_command_end_to_end(tmp_path, capsys):
    grid = ["--lookahead", "0.05", "0.2", "--gamma", "5", "--scenarios", "paper"]
    points = cbf_sweep.main([*grid, "--episodes", "6", "--out", str(tmp_path)])
    assert [(p.lookahead, p.gamma, p.policy, p.summary.episodes) for p in points] == [
        (0.05, 5.0, "goal", 6),
        (0.2, 5.0, "goal", 6),
    ]
    printed = capsys.readouterr().out
    assert printed.count("| goal | paper |") == 2 and "best: " in printed
    assert (tmp_path / "cbf_sweep.png").read_bytes()[:4] == b"\x89PNG"
    assert len(json.loads((tmp_path / "cbf_sweep.json").read_text())["points"]) == 2
    with pytest.raises(SystemExit):
        cbf_sweep.main(["--gamma", "0"])
    assert "--gamma must be positive and finite, got 0.0" in capsys.readouterr().err
