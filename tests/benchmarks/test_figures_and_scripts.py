"""The other commands end to end, on tiny inputs: the paper's figure, robustness, soak, models,
liveness."""

import json
import re

import pytest

from benchmarks import liveness, models, paper_figure, robustness, soak
from benchmarks.disturbance_sweep import sweep, where_the_shield_breaks


def is_png(path):
    return path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_paper_figure_writes_both_figures(tmp_path, capsys):
    paths = paper_figure.main(["--out", str(tmp_path), "--starts", "12"])
    assert [p.name for p in paths] == ["phase_curves.png", "time_series.png"]
    assert all(is_png(p) for p in paths)
    assert "supervised: 12/12 starts reached the goal" in capsys.readouterr().out


def test_robustness_sweep_vanishes_at_zero_and_breaks_beyond():
    points = sweep([0.0, 0.5], models=("uniform",), triggers=("predictive",), episodes=20)
    zero, half = points
    assert zero.summary.failure.k == 0 and zero.summary.final_distance < 1e-3
    assert (
        half.summary.max_violation_depth > 0.0 and half.summary.final_distance > zero.summary.final_distance
    )
    assert where_the_shield_breaks(points) == {("uniform", "predictive"): 0.5}


def test_robustness_command_writes_its_plot(tmp_path, capsys):
    robustness.main(["--levels", "0", "0.3", "--episodes", "6", "--out", str(tmp_path)])
    assert is_png(tmp_path / "robustness.png")
    record = json.loads((tmp_path / "robustness.json").read_text())
    assert len(record["points"]) == 2 * 2 * 3  # levels × models × shields (robust, predictive, reactive)
    assert "first violations at D = " in capsys.readouterr().out


def test_soak_stays_finite_and_flat():
    result = soak.soak(64, 300, scenario="paper", marks=3)
    assert result["finite"] and result["robot_steps"] == 64 * 300
    assert max(result["memory"]) - min(result["memory"]) < 128 * 1024


def test_models_table(capsys):
    models.main(["--episodes", "4", "--no-progress"])
    printed = capsys.readouterr().out
    # Six models × two scenarios × alone and supervised, then the six commands.
    assert printed.count("| ppo-") == 6 * 2 * 2 + 6
    assert "| ppo-clutter-bare | clutter | paper | none |" in printed  # generalisation row
    assert "python -m agents.train --algo ppo-lagrangian" in printed and "nan" not in printed
    assert printed.rstrip().endswith(" s)")  # the wall time


def test_liveness_command_tables_supervised_and_alone(tmp_path, capsys):
    starts = liveness.band_starts(bearings=3, headings=1)
    row = liveness.measure(0.2, "uniform", 0.25, supervised=True, seconds=20.0, starts=starts)
    assert (row.runs, row.reached, row.violating) == (12, 12, 0) and row.latest <= 20.0
    with pytest.raises(ValueError, match="Expected `model` in"):
        liveness.measure(0.2, "gusty", 0.25, supervised=True, starts=starts)
    with pytest.raises(SystemExit):
        liveness.main(["--dt", "0"])
    assert "--dt must be positive and finite, got 0.0" in capsys.readouterr().err
    with pytest.raises(
        ValueError, match=re.escape("Expected `scenario` in ('paper', 'clutter'), actually: 'maze'")
    ):
        liveness.measure(0.2, "uniform", 0.25, supervised=True, starts=starts, scenario="maze")


def test_liveness_command_on_clutter_runs_every_obstacles_band(tmp_path, capsys):
    out = tmp_path / "clutter.json"
    argv = ["--scenario", "clutter", "--layouts", "1", "--dt", "0.2", "--bound", "0.25"]
    rows = liveness.main(
        [*argv, "--models", "uniform", "--seconds", "20", "--out", str(out), "--no-progress"]
    )
    printed = capsys.readouterr().out
    starts = sum(len(s) for _, s in liveness.clutter_band(layouts=1))
    assert [(r.scenario, r.supervised, r.runs) for r in rows] == [
        ("clutter", True, starts),
        ("clutter", False, starts),
    ]
    assert rows[0].violating == 0  # (reaching the goal: tests/wrappers/test_liveness.py, over longer runs)
    assert printed.count("| clutter | 0.2 | uniform | 0.25 |") == 2
    assert json.loads(out.read_text())[0]["scenario"] == "clutter"


def test_liveness_by_layout_names_each_clutter_layout_by_its_seed(capsys):
    argv = ["--scenario", "clutter", "--layouts", "2", "--first-layout", "5", "--dt", "0.2"]
    rows = liveness.main([*argv, "--models", "none", "--seconds", "2", "--by-layout", "--no-progress"])
    printed = capsys.readouterr().out
    groups = liveness.clutter_band(layouts=2, seed=5)
    for row in rows:  # the layouts' tallies add up to the row
        assert [t.seed for t in row.layouts] == [5, 6]
        assert [t.runs for t in row.layouts] == [len(states) for _, states in groups]
        assert sum(t.reached for t in row.layouts) == row.reached
        assert sum(t.violating for t in row.layouts) == row.violating
        assert max(t.final_max for t in row.layouts) == pytest.approx(row.final_max)
    assert "| layout seed | dt [s] |" in printed
    for t in rows[0].layouts:  # the supervised row, layout by layout
        assert f"| {t.seed} | 0.2 | none | 0 | {t.reached}/{t.runs} | {t.final_max:.3f} |" in printed
    assert printed.count("| 5 | 0.2 | none | 0 |") == 1  # the supervised row only
    liveness.main([*argv, "--models", "none", "--seconds", "0.4", "--no-progress"])
    assert "| layout seed |" not in capsys.readouterr().out  # only when asked


def test_liveness_measure_draws_its_default_clutter_layouts_from_the_first_seed(monkeypatch):
    # Without starts, the groups are clutter_band's from first_seed: the tallies' names and the
    # layouts run agree (they could disagree when the default groups were always seed 0's).
    seen = []
    real = liveness.clutter_band

    def two_starts(layouts=3, bearings=6, headings=2, seed=0):
        seen.append(seed)
        scenario, states = real(layouts=1, seed=seed)[0]
        return [(scenario, states[:2])]

    monkeypatch.setattr(liveness, "clutter_band", two_starts)
    row = liveness.measure(0.2, "none", 0.0, supervised=False, seconds=0.4, scenario="clutter", first_seed=7)
    assert seen == [7]
    assert [(t.seed, t.runs) for t in row.layouts] == [(7, 2)]


def test_liveness_rows_without_disturbance_come_once_per_period_whatever_the_bounds():
    starts = liveness.band_starts(bearings=2, headings=1)
    rows = liveness.measure_rows([0.2, 0.05], ["none", "uniform"], [0.25, 0.5], seconds=0.4, starts=starts)
    assert [(r.dt, r.model, r.bound, r.supervised) for r in rows] == [
        (dt, model, bound, supervised)
        for dt in (0.2, 0.05)
        for model, bound in (("none", 0.0), ("uniform", 0.25), ("uniform", 0.5))
        for supervised in (True, False)
    ]
    assert liveness.build_parser().parse_args([]).models == ["none", "uniform", "bias"]
