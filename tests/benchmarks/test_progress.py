"""Progress and wall time (issue 15): every long command has ``--no-progress``, shows a tqdm bar on
stderr over its main loop (the library functions only when asked: ``progress=False`` by default),
and ends its stdout with the wall time. Tiny inputs only: each test runs in about a second."""

import re

import gymnasium as gym
import pytest

from benchmarks import (
    attack,
    attacks,
    cbf_sweep,
    disturbance_sweep,
    liveness,
    paper_figure,
    robustness,
    throughput,
    timing,
)

COMMANDS = {
    "attack": attack,
    "cbf_sweep": cbf_sweep,
    "liveness": liveness,
    "paper_figure": paper_figure,
    "robustness": robustness,
    "throughput": throughput,
}

WALL_TIME = re.compile(r"\(wall time \d+ s\)")


@pytest.mark.parametrize("name", sorted(COMMANDS))
def test_every_command_has_no_progress(name):
    parser = COMMANDS[name].build_parser()
    assert parser.parse_args(["--no-progress"]).no_progress is True
    assert parser.parse_args([]).no_progress is False


def tiny_attacks(progress):
    return attacks.run_attacks(
        policies=("goal",),
        layouts=("paper",),
        periods=(0.2,),
        levels=(0.0,),
        episodes=1,
        seconds=0.4,
        progress=progress,
    )


def tiny_liveness(progress):
    starts = liveness.band_starts(bearings=1, headings=1)
    return liveness.measure_rows([0.2], ["uniform"], [0.25], seconds=0.4, starts=starts, progress=progress)


def tiny_robustness(progress):
    return disturbance_sweep.sweep(
        [0.0], models=("uniform",), triggers=("robust",), episodes=1, progress=progress
    )


def tiny_timing(progress):
    case = timing.Case("unicycle", lambda: gym.make("MultigoalUnicycle-v0"), 2)
    return timing.measure([case], rounds=2, warmup=1, progress=progress)


def tiny_paper_figure(progress):
    starts = paper_figure.ring_starts(1)
    return paper_figure.record_runs(starts, dt=0.2, trigger="predictive", progress=progress)


LIBRARY = {
    # (function, the bar's description, its length)
    "attack": (tiny_attacks, "attack", 1),
    "liveness": (tiny_liveness, "liveness", 2),
    "robustness": (tiny_robustness, "robustness", 1),
    "timing": (tiny_timing, "timing", 2),
    "paper_figure": (tiny_paper_figure, "paper_figure", 3),
}


@pytest.mark.parametrize("name", sorted(LIBRARY))
def test_library_functions_show_a_bar_only_when_asked(name, capsys):
    run, desc, total = LIBRARY[name]
    quiet = run(False)
    captured = capsys.readouterr()
    assert captured.err == "" and captured.out == ""

    shown = run(True)
    captured = capsys.readouterr()
    assert captured.out == ""  # progress goes to stderr only
    assert f"{desc}: 100%" in captured.err and f"{total}/{total}" in captured.err, captured.err
    if name in ("attack", "liveness", "robustness"):  # the bar changes no result (repr: NaN != NaN)
        assert repr(shown) == repr(quiet)


TINY_RUNS = {
    "attack": ["--episodes", "1", "--seconds", "0.2", "--periods", "0.2", "--levels", "0"],
    "cbf_sweep": ["--lookahead", "0.1", "--gamma", "2", "--scenarios", "paper", "--episodes", "1"],
    "liveness": ["--dt", "0.2", "--bound", "0.25", "--models", "uniform", "--seconds", "0.2"],
    "paper_figure": ["--starts", "12", "--dt", "0.2"],
    "robustness": ["--levels", "0", "--episodes", "1"],
}
"""Arguments small enough to run each command in about a second (throughput has none)."""


@pytest.mark.parametrize("name", sorted(TINY_RUNS))
def test_the_last_line_is_the_wall_time(name, tmp_path, capsys):
    out = tmp_path / ("out.json" if name == "liveness" else "out")
    COMMANDS[name].main([*TINY_RUNS[name], "--out", str(out), "--no-progress"])
    captured = capsys.readouterr()
    lines = captured.out.splitlines()
    assert WALL_TIME.fullmatch(lines[-1]), lines[-1]
    assert not any(WALL_TIME.search(line) for line in lines[:-1])  # once
    assert captured.err == ""  # --no-progress: nothing on stderr
