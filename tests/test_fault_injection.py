"""Fault injection: every command, run as a process and interrupted (SIGINT) at random points,
leaves its output whole: the previous complete set or the new one, never a part or a mix, and no
staging files or lock behind it; it exits 130 (or 0 if it finished first). Also: a second run on
the same ``--out`` is refused while the first one writes, and an unwritable ``--out`` fails at once.

The commands run with tiny arguments (a few seconds each) and the analytic go-to-goal policy only
(``--policies goal``: the shipped PPO models are not loaded). The interrupt of each run comes after
a delay drawn over ``[0, 1.2 x]`` the duration of the command's first, uninterrupted run (one draw
in each of as many equal slices as runs, in a seeded random order), so that the signal falls in
the interpreter's start, the run, the writing of the files and their publication, or after the
end. An interrupt that comes before Python's handler is in place, or while the command's module
is still being imported (before ``main``), ends the process with the signal itself (return code
-2), or, rarely, as another error (1: in the interpreter's start-up, or in numpy's C extension,
which makes it an ImportError); both are accepted there, before the command has done anything,
the output being checked all the same.
"""

from __future__ import annotations

import json
import os
import random
import shlex
import signal
import subprocess
import sys
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import pytest

from agents.output import verify_set
from agents.pretrained import file_sha256

ROOT = Path(__file__).parents[1]
ENV = {**os.environ, "PYTHONPATH": str(ROOT), "SDL_VIDEODRIVER": "dummy", "MPLBACKEND": "Agg"}
INTERRUPTED_RUNS = 7
"""Interrupted runs per command (after the first, complete one): 8 commands, 56 interrupt points."""
INTERRUPTED = (
    "interrupted: the outputs are the previous complete set (or the new one, if it was already in place)"
)


def strict_loads(text: str) -> Any:
    """JSON, rejecting ``NaN`` and ``Infinity``."""

    def reject(constant: str) -> Any:
        raise ValueError(f"not strict JSON: {constant}")

    return json.loads(text, parse_constant=reject)


@dataclass(frozen=True)
class Command:
    """One command under test.

    :param module: run with ``python -m``.
    :param args: its tiny arguments, without ``--out``.
    :param out: the name of its ``--out`` (a directory, a file, or the model's ``.zip``).
    :param kind: ``"set"`` (a directory with a manifest), ``"file"`` (one JSON file) or ``"model"``
        (agents.train's ``.zip`` and its ``.json`` card).
    :param vary: the arguments that tell run ``k``'s output from another run's.
    :param identity: what, in a file output, tells which run wrote it (None: nothing).
    """

    module: str
    args: tuple[str, ...]
    out: str
    kind: str
    vary: Callable[[int], list[str]] = lambda k: ["--seed", str(k)]
    identity: Callable[[Any], Any] | None = None

    def argv(self, out: Path, k: int) -> list[str]:
        return [*self.args, *self.vary(k), "--out", str(out)]


def _trigger(k: int) -> list[str]:
    return ["--trigger", ("predictive", "reactive")[k % 2]]


def _bound(k: int) -> list[str]:
    return ["--bound", ("0.25", "0.3")[k % 2]]


COMPARE_ARGS = (
    *("--episodes", "2", "--policies", "goal", "--shields", "none", "predictive"),
    *("--scenarios", "paper", "--disturbance", "0", "--workers", "1", "--no-progress"),
)
TRAIN_ARGS = (
    *("--timesteps", "512", "--n-envs", "1", "--eval-episodes", "2", "--eval-freq", "256"),
    *("--no-progress", "--verbose", "0"),
)

COMMANDS = {
    "compare": Command("benchmarks.compare", COMPARE_ARGS, "compare", "set"),
    "robustness": Command(
        "benchmarks.robustness", ("--levels", "0", "0.3", "--episodes", "2"), "robustness", "set"
    ),
    "attack": Command(
        "benchmarks.attack",
        ("--episodes", "2", "--seconds", "3", "--periods", "0.2", "--levels", "0", "0.5"),
        "attack",
        "set",
    ),
    "cbf_sweep": Command(
        "benchmarks.cbf_sweep",
        ("--lookahead", "0.1", "--gamma", "2", "5", "--scenarios", "paper", "--episodes", "2"),
        "cbf_sweep",
        "set",
    ),
    "paper_figure": Command(
        "benchmarks.paper_figure", ("--starts", "12", "--dt", "0.2"), "paper_figure", "set", vary=_trigger
    ),
    "liveness": Command(
        "benchmarks.liveness",
        ("--dt", "0.2", "--models", "uniform", "--seconds", "5"),
        "liveness.json",
        "file",
        vary=_bound,
        identity=lambda rows: {row["bound"] for row in rows},
    ),
    "throughput": Command(
        "benchmarks.throughput", ("--quick", "--rounds", "1"), "throughput.json", "file", vary=lambda k: []
    ),
    "train": Command("agents.train", TRAIN_ARGS, "model.zip", "model"),
}


def start(command: Command, out: Path, k: int, log: Path) -> subprocess.Popen:
    with open(log, "w") as stderr:  # a file, not a pipe: a run never blocks on a full pipe
        return subprocess.Popen(
            [sys.executable, "-m", command.module, *command.argv(out, k)],
            cwd=ROOT,
            env=ENV,
            stdout=subprocess.DEVNULL,
            stderr=stderr,
        )


def state(command: Command, out: Path) -> Any:
    """Which run's output ``out`` holds (None: none yet), after checking that it is whole."""
    if command.kind == "set":
        if not out.exists():
            return None
        return verify_set(out)["command"]
    if command.kind == "model":
        card = out.with_suffix(".json")
        assert out.exists() == card.exists(), f"a model without its card, or a card alone: {out}"
        if not out.exists():
            return None
        record = strict_loads(card.read_text(encoding="utf-8"))
        assert record["sha256"] == file_sha256(out), "the model is not the one its card describes"
        return record["config"]["seed"]
    if not out.exists():
        return None
    payload = strict_loads(out.read_text(encoding="utf-8"))
    assert payload, f"{out} is empty"
    return None if command.identity is None else command.identity(payload)


def expected_state(command: Command, out: Path, k: int) -> Any:
    """What run ``k`` leaves once it has published its output."""
    if command.kind == "set":
        return shlex.join(["python", "-m", command.module, *command.argv(out, k)])
    if command.kind == "model":
        return k
    if command.identity is None:
        return None
    return {float(command.vary(k)[1])}


def assert_no_leftovers(folder: Path, allowed: set[str]) -> None:
    """Nothing beside the output but what is allowed: no staging, no temporary file, no lock."""
    present = {p.name for p in folder.iterdir()}
    assert present <= allowed, f"left behind in {folder}: {sorted(present - allowed)}"


def allowed_names(command: Command) -> set[str]:
    if command.kind == "model":
        stem = Path(command.out).stem
        return {command.out, f"{stem}.json", f"{stem}-best.zip"}
    return {command.out}


@pytest.mark.slow
@pytest.mark.parametrize("name", sorted(COMMANDS))
def test_an_interrupt_at_any_point_leaves_the_previous_output_or_the_new_one(name, tmp_path):
    command = COMMANDS[name]
    folder, logs = tmp_path / "out", tmp_path / "logs"
    folder.mkdir()
    logs.mkdir()
    out = folder / command.out

    began = time.monotonic()
    first = start(command, out, 0, logs / "0.log")
    assert first.wait(timeout=300) == 0, (logs / "0.log").read_text()
    duration = time.monotonic() - began
    previous = state(command, out)
    assert previous == expected_state(command, out, 0)
    assert_no_leftovers(folder, allowed_names(command))

    rng = random.Random(f"fault injection {name}")
    slices = list(range(INTERRUPTED_RUNS))
    rng.shuffle(slices)
    codes = []
    for k, part in enumerate(slices, start=1):
        delay = (part + rng.random()) / INTERRUPTED_RUNS * 1.2 * duration
        log = logs / f"{k}.log"
        process = start(command, out, k, log)
        try:
            process.wait(timeout=delay)
        except subprocess.TimeoutExpired:
            process.send_signal(signal.SIGINT)
        code = process.wait(timeout=300)
        stderr = log.read_text(errors="replace")
        where = f"run {k}, SIGINT after {delay:.2f} s of ~{duration:.2f} s: exit {code}\n{stderr}"
        if code == 1:  # accepted only from the interpreter's start or the top-level imports, before
            # main: there an interrupt can come out as another error (numpy's C extension makes it
            # an ImportError), before the command has done anything
            assert "in exit_on_interrupt" not in stderr, where
        else:
            assert code in (0, 130, -signal.SIGINT), where
        if code == 130:  # the interrupt ended the run through exit_on_interrupt, with no traceback
            assert stderr.rstrip().endswith(INTERRUPTED), where
        # (With 0, the signal came after the end, or landed in a weakref callback or __del__, where
        # Python reports the KeyboardInterrupt as "Exception ignored" and carries on.)
        now = state(command, out)
        this = expected_state(command, out, k)
        if code == 0:
            assert now == this, where
        else:  # the previous output, or this run's if the interrupt came after it was published
            assert now in (previous, this), where
        assert_no_leftovers(folder, allowed_names(command))
        previous = now
        codes.append(code)
    print(f"{name}: first run {duration:.2f} s; exit codes of the interrupted runs {codes}")
    assert 130 in codes, f"no interrupt fell inside a run of {name}: {codes}"


def wait_for(path: Path, process: subprocess.Popen, timeout: float = 60.0) -> None:
    deadline = time.monotonic() + timeout
    while not path.exists():
        assert process.poll() is None, f"the first run ended (exit {process.returncode}) before its lock"
        assert time.monotonic() < deadline, f"no {path} after {timeout} s"
        time.sleep(0.01)


@pytest.mark.slow
@pytest.mark.parametrize("name", ["compare", "train"])
def test_a_second_run_on_the_same_out_is_refused_while_the_first_writes(name, tmp_path):
    command = COMMANDS[name]
    folder = tmp_path / "out"
    folder.mkdir()
    out = folder / command.out
    log = tmp_path / "first.log"
    first = start(command, out, 1, log)
    try:
        wait_for(folder / f".{out.name}.lock", first)
        second = subprocess.run(
            [sys.executable, "-m", command.module, *command.argv(out, 2)],
            cwd=ROOT,
            env=ENV,
            capture_output=True,
            text=True,
            timeout=120,
        )
        assert second.returncode == 2, second.stderr
        assert f"Another run (pid {first.pid}) is writing {out}" in second.stderr
        assert "Traceback" not in second.stderr
        assert first.wait(timeout=300) == 0, log.read_text()
    finally:
        if first.poll() is None:
            first.kill()
            first.wait()
    assert state(command, out) == expected_state(command, out, 1)  # the first run's, whole
    assert_no_leftovers(folder, allowed_names(command))


@pytest.mark.slow
@pytest.mark.parametrize("name", sorted(COMMANDS))
def test_an_unwritable_out_fails_before_the_run(name, tmp_path):
    """With the commands' default (long) workloads: only a check before the run ends it quickly."""
    command = COMMANDS[name]
    (tmp_path / "file").write_text("")
    out = tmp_path / "file" / command.out
    extra = ("--timesteps", "1000000") if command.kind == "model" else ()
    began = time.monotonic()
    result = subprocess.run(
        [sys.executable, "-m", command.module, *extra, "--out", str(out)],
        cwd=ROOT,
        env=ENV,
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert result.returncode == 2, result.stderr
    assert "Cannot create the parent of `--out`" in result.stderr
    assert f"python -m {command.module}: error: " in result.stderr and "Traceback" not in result.stderr
    assert time.monotonic() - began < 30
    assert sorted(p.name for p in tmp_path.iterdir()) == ["file"]


@pytest.mark.slow
def test_a_directory_that_is_not_a_set_of_the_command_is_refused_and_an_old_set_replaced(tmp_path):
    command = COMMANDS["compare"]
    foreign = tmp_path / "foreign"
    foreign.mkdir()
    (foreign / "results.csv").write_text("old")
    (foreign / "notes.txt").write_text("keep me")
    result = subprocess.run(
        [sys.executable, "-m", command.module, *command.argv(foreign, 0)],
        cwd=ROOT,
        env=ENV,
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert result.returncode == 2 and f"Refusing to replace {foreign}" in result.stderr, result.stderr
    assert (foreign / "notes.txt").read_text() == "keep me"

    old = tmp_path / "old"  # a set written before manifests: only files the command writes
    old.mkdir()
    for name in ("results.csv", "results.json", "cbf_stuck.png"):
        (old / name).write_text("old")
    result = subprocess.run(
        [sys.executable, "-m", command.module, *command.argv(old, 0)],
        cwd=ROOT,
        env=ENV,
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert result.returncode == 0, result.stderr
    manifest = verify_set(old)
    assert "cbf_stuck.png" not in manifest["files"]  # the old set went whole
    assert (old / "results.csv").read_text() != "old"
