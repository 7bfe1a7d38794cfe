"""The attacks on the shield: the library behind ``python -m benchmarks.attack``."""

import itertools
import re

import pytest

from benchmarks.attack import main
from benchmarks.attacks import run_attack, run_attacks, tight_layout, wall_layout


def test_one_cell_counts_its_episodes_and_steps():
    r = run_attack("ram", "paper", 0.05, "worst", 0.5, episodes=4, seconds=2.0, seed=0)
    assert r.episodes == 4 and r.steps == 4 * 40
    assert r.violating == 0 and r.uncertified == 0
    assert r.min_clearance >= 0.0


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"policy": "bold"}, "Expected `policy` in"),
        ({"layout": "maze"}, "Expected `layout` in"),
        ({"model": "storm"}, "Expected `model` in ['none', 'uniform', 'bias', 'worst'], actually: 'storm'"),
    ],
)
def test_bad_names_are_refused(kwargs, message):
    args = {"policy": "ram", "layout": "paper", "model": "none", **kwargs}
    with pytest.raises(ValueError, match=re.escape(message)):
        run_attack(args["policy"], args["layout"], 0.05, args["model"], 0.0, episodes=1, seconds=0.1, seed=0)


def test_the_tight_layout_is_valid_and_tight():
    a, b = tight_layout().obstacles
    gap = ((a.center[0] - b.center[0]) ** 2 + (a.center[1] - b.center[1]) ** 2) ** 0.5
    assert gap - a.release_distance - b.release_distance == pytest.approx(0.01)


def test_the_wall_layout_is_valid_and_its_gaps_are_a_quarter_metre():
    obstacles = wall_layout().obstacles
    assert len(obstacles) == 4
    for a, b in itertools.pairwise(obstacles):
        gap = ((a.center[0] - b.center[0]) ** 2 + (a.center[1] - b.center[1]) ** 2) ** 0.5
        assert gap - a.safety_distance - b.safety_distance == pytest.approx(0.25)
        assert gap - a.release_distance - b.release_distance == pytest.approx(0.19)


def test_a_zero_level_runs_once_without_disturbance():
    results = run_attacks(
        policies=["goal"], layouts=["paper"], periods=[0.2], levels=[0.0, 0.25], episodes=1, seconds=0.4
    )
    assert [(r.model, r.level) for r in results] == [
        ("none", 0.0),
        ("uniform", 0.25),
        ("bias", 0.25),
        ("worst", 0.25),
    ]


@pytest.mark.slow
def test_nothing_gets_through_the_default_shield(tmp_path, capsys):
    # Six policies (four adversaries), four layouts, dt 0.2 / 0.05 / 0.005, no disturbance and
    # uniform, bias and state-aware worst case at D = 0.25, 0.5 and 1: 4,320 episodes.
    results = main(["--episodes", "6", "--seconds", "4", "--out", str(tmp_path)])
    assert sum(r.episodes for r in results) >= 2000
    assert [r for r in results if r.violating] == []
    assert [r for r in results if r.uncertified] == []
    assert (tmp_path / "attack.json").exists()
    assert "0 violating episodes, 0 uncertified steps" in capsys.readouterr().out
