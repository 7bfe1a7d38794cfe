"""The safety benchmark: cells, the command end to end, reproducibility."""

import csv
import json
import re

import pytest

from benchmarks import compare
from benchmarks.cells import Cell, episode_seed, run_cell
from benchmarks.plots import plot_failure_rates
from benchmarks.reports import markdown_table


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        (
            {"policy": "greedy"},
            "Unknown policy 'greedy'; known policies: goal, ppo-bare, ppo-supervised, ppo-lagrangian, random, adversarial",
        ),
        (
            {"shield": "eager"},
            "Expected `shield` in ('none', 'reactive', 'predictive', 'robust', 'cbf'), actually: 'eager'",
        ),
        ({"scenario": "maze"}, "Unknown scenario 'maze'"),
        ({"disturbance": -0.1}, "Expected `disturbance` to be non-negative and finite, actually: -0.1"),
    ],
)
def test_cells_are_validated(kwargs, message):
    base = {"policy": "goal", "shield": "none", "scenario": "paper", "disturbance": 0.0}
    with pytest.raises(ValueError, match=re.escape(message)):
        Cell(**{**base, **kwargs})


def test_episode_seeds_are_held_out_and_disjoint_across_benchmark_seeds():
    assert episode_seed(0) == 1_000_000 and episode_seed(1) - episode_seed(0) == 100_000


def test_a_cell_of_the_papers_method():
    result = run_cell(Cell("goal", "predictive", "paper", 0.0), episodes=8, seed=0)
    assert result.summary.episodes == 8
    assert result.summary.success.k == 8 and result.summary.failure.k == 0
    assert len(result.paths) == 8 and result.min_clearances.shape == (8,)
    table = markdown_table([result])
    assert "| paper | 0 | goal | predictive | 1.00 [" in table


def test_every_shield_is_measured_through_the_shared_keys():
    results = {s: run_cell(Cell("adversarial", s, "paper", 0.0), episodes=6, seed=0) for s in ("none", "cbf")}
    bare, cbf = results["none"].summary, results["cbf"].summary
    assert bare.intervention_share == 0.0 and bare.mean_correction == 0.0 and bare.failure.k == 6
    assert cbf.failure.k == 0 and 0.0 < cbf.intervention_share <= 1.0
    assert 0.0 < cbf.mean_correction <= cbf.max_correction <= 2 * 2**0.5
    assert cbf.stuck.k + cbf.success.k <= 6


def run_cli(tmp_path, name, *extra):
    out = tmp_path / name
    compare.main(
        [
            *("--policies", "goal", "random"),
            *("--scenarios", "paper", "clutter"),
            *("--episodes", "4"),
            *("--disturbance", "0", "0.3"),
            *("--out", str(out)),
            "--no-progress",
            *extra,
        ]
    )
    return out


@pytest.mark.slow
def test_the_command_end_to_end(tmp_path, capsys):
    out = run_cli(tmp_path, "a", "--workers", "1")
    printed = capsys.readouterr().out
    assert printed.count("| paper |") == 2 * 2 * 5 and printed.count("| clutter |") == 20
    with open(out / "results.csv", newline="") as handle:
        rows = list(csv.DictReader(handle))
    assert len(rows) == 40
    assert {
        "shield",
        "success_rate",
        "failure_low",
        "failure_high",
        "max_violation_depth",
        "overridden_share",
        "stuck_rate",
        "stuck_low",
        "stuck_high",
        "intervention_share",
        "mean_correction",
        "max_correction",
        "chattering",
    } <= rows[0].keys()
    assert {row["shield"] for row in rows} == {"none", "reactive", "predictive", "robust", "cbf"}
    payload = json.loads((out / "results.json").read_text())
    assert payload["config"]["episodes"] == 4 and payload["episode_seeds"]["first"] == 1_000_000
    assert {"numpy", "gymnasium", "stable-baselines3", "torch"} <= payload["versions"].keys()
    for name in ("failure_rates.png", "trajectories.png", "clearance.png"):
        assert (out / name).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert not list(out.glob(".*"))  # no temporary file left behind


@pytest.mark.slow
def test_same_seed_same_numbers_whatever_the_workers(tmp_path):
    a = (run_cli(tmp_path, "a", "--workers", "1") / "results.csv").read_text()
    b = (run_cli(tmp_path, "b", "--workers", "2") / "results.csv").read_text()
    assert a == b
    c = (run_cli(tmp_path, "c", "--workers", "1", "--seed", "1") / "results.csv").read_text()
    assert c != a


def test_bad_options_exit_with_a_message(capsys):
    with pytest.raises(SystemExit):
        compare.main(["--episodes", "0"])
    assert "--episodes must be positive, got 0" in capsys.readouterr().err
    with pytest.raises(SystemExit):
        compare.main(["--disturbance", "-1"])
    assert "Expected `disturbance` to be non-negative and finite" in capsys.readouterr().err


def test_failure_rates_plot_reads_the_results(tmp_path):
    results = [run_cell(Cell("goal", s, "paper", 0.0), episodes=4, seed=0) for s in ("none", "predictive")]
    path = plot_failure_rates(tmp_path / "f.png", results)
    assert path.read_bytes()[:4] == b"\x89PNG" and path.stat().st_size > 10_000


def test_result_files_get_a_normal_files_mode(tmp_path):
    import os

    from agents.output import write_text_atomically

    umask = os.umask(0o022)
    try:
        path = write_text_atomically(tmp_path / "r.txt", "x")
    finally:
        os.umask(umask)
    assert path.stat().st_mode & 0o777 == 0o644


def test_the_grid_plots_draw_every_level_and_scenario(tmp_path):
    from PIL import Image

    from benchmarks.plots import plot_clearance

    results = [
        run_cell(Cell("goal", s, sc, d), episodes=2, seed=0)
        for s in ("none", "predictive")
        for sc in ("paper", "clutter")
        for d in (0.0, 0.25)
    ]
    for plot in (plot_failure_rates, plot_clearance):
        one = Image.open(plot(tmp_path / "one.png", results, disturbances=[0.0])).size
        both = Image.open(plot(tmp_path / "both.png", results)).size
        assert both[0] == one[0] and both[1] > 1.8 * one[1]  # a row per level, a column per scenario


def test_plot_disturbance_must_be_one_of_the_levels(capsys):
    with pytest.raises(SystemExit):
        compare.main(["--disturbance", "0", "--plot-disturbance", "0.5"])
    assert (
        "argument --plot-disturbance: expected one of --disturbance [0.0], got 0.5" in capsys.readouterr().err
    )


def test_the_benchmark_runs_on_a_users_layout(tmp_path, capsys):
    layout = tmp_path / "pillars.json"
    layout.write_text(
        '{"obstacles": [{"center": [1.0, 0.4], "safety_distance": 0.3, "release_distance": 0.36}],'
        ' "start": {"radius": [1.8, 2.4]}}'
    )
    argv = ["--episodes", "3", "--policies", "goal", "ppo-bare", "--shields", "none", "predictive"]
    argv += ["--disturbance", "0", "--scenarios", "paper", "--scenario-file", str(layout)]
    results = compare.main([*argv, "--out", str(tmp_path / "out"), "--no-progress", "--workers", "1"])
    assert {r.cell.scenario for r in results} == {"paper", "pillars"}
    printed = capsys.readouterr().out
    assert "| pillars | 0 | goal | predictive |" in printed and "| pillars | 0 | ppo-bare | none |" in printed
    assert all(r.summary.failure.k == 0 for r in results if r.cell.shield == "predictive")
    with pytest.raises(SystemExit):
        compare.main([*argv[:-1], str(tmp_path / "missing.json")])
    assert "argument --scenario-file: No scenario file at" in capsys.readouterr().err
