"""Output sets written before manifests (``OutputSet(known_names=...)``), and interrupts held off
while a set or a pair of files is put in place even when other threads run."""

import os
import re
import signal
import threading
import time
from pathlib import Path

import pytest

from agents.output import MANIFEST, OutputSet, publish_files, verify_set
from benchmarks import attack, cbf_sweep, compare, paper_figure, robustness

ROOT = Path(__file__).parents[2]
NAMES = ("results.csv", "results.json", "plot.png")


def write_set(target, contents, known_names=NAMES):
    with OutputSet(target, command="new", known_names=known_names) as staging:
        for name, text in contents.items():
            (staging / name).write_text(text)
    return verify_set(target)


def test_a_directory_of_known_files_without_manifest_is_replaced_whole(tmp_path):
    target = tmp_path / "out"
    target.mkdir()
    (target / "results.csv").write_text("old")
    (target / "plot.png").write_text("old")
    manifest = write_set(target, {"results.csv": "new", "results.json": "{}"})
    assert manifest["command"] == "new"
    assert sorted(p.name for p in target.iterdir()) == [MANIFEST, "results.csv", "results.json"]
    assert (target / "results.csv").read_text() == "new"  # and plot.png, of the old set, went
    assert sorted(p.name for p in tmp_path.iterdir()) == ["out"]


@pytest.mark.parametrize(
    "entries",
    [
        {"results.csv": "old", "notes.txt": "keep me"},  # a file the command does not write
        {"results.csv": "old", "plot.png/": None},  # a directory of a known name
        {".results.csv.swp": "x"},  # a hidden file
    ],
    ids=["foreign file", "directory", "hidden file"],
)
def test_a_directory_with_anything_else_is_still_refused(tmp_path, entries):
    target = tmp_path / "out"
    target.mkdir()
    for name, text in entries.items():
        if name.endswith("/"):
            (target / name).mkdir()
        else:
            (target / name).write_text(text)
    before = sorted(p.name for p in target.iterdir())
    with pytest.raises(ValueError, match=re.escape(f"Refusing to replace {target}")):
        write_set(target, {"results.csv": "new"})
    assert sorted(p.name for p in target.iterdir()) == before
    assert sorted(p.name for p in tmp_path.iterdir()) == ["out"]  # no lock, no staging


def test_without_known_names_a_directory_without_manifest_is_refused_as_before(tmp_path):
    target = tmp_path / "out"
    target.mkdir()
    (target / "results.csv").write_text("old")
    with pytest.raises(ValueError, match=re.escape(f"holds no {MANIFEST}")):
        write_set(target, {"results.csv": "new"}, known_names=())


@pytest.mark.parametrize(
    ("module", "folder"),
    [
        (compare, "docs/benchmark"),
        (robustness, "docs/robustness"),
        (attack, "docs/attack"),
        (cbf_sweep, "docs/cbf_sweep"),
        (cbf_sweep, "docs/cbf_sweep_ppo"),
        (paper_figure, "docs/img"),
    ],
)
def test_the_committed_results_can_be_regenerated_in_place(module, folder):
    """Each committed directory holds only its command's files (or is a set with a manifest)."""
    present = {p.name for p in (ROOT / folder).iterdir()}
    assert present - {MANIFEST} <= set(module.OUTPUT_NAMES), folder


def interrupt_and_run_on():
    """SIGINT to the process, then 0.2 s of bytecodes: where an interrupt not held off is raised
    (the time for another thread, if it is the one the signal went to, to run its handler)."""
    os.kill(os.getpid(), signal.SIGINT)
    deadline = time.monotonic() + 0.2
    while time.monotonic() < deadline:
        pass


@pytest.fixture
def other_thread():
    """A thread that does not block signals: a signal sent to the process may be delivered to it."""
    stop = threading.Event()
    thread = threading.Thread(target=stop.wait)
    thread.start()
    yield
    stop.set()
    thread.join()


def test_an_interrupt_between_the_files_of_a_pair_waits_until_both_are_in_place(
    tmp_path, monkeypatch, other_thread
):
    staged = {}
    for name in ("model.zip", "model.json"):
        (tmp_path / name).write_text("old")
        (tmp_path / f".{name}.new").write_text("new")
        staged[tmp_path / f".{name}.new"] = tmp_path / name
    replace = os.replace
    calls = []

    def replace_then_interrupt(source, target):
        replace(source, target)
        calls.append(target)
        if len(calls) == 1:
            interrupt_and_run_on()

    monkeypatch.setattr(os, "replace", replace_then_interrupt)
    with pytest.raises(KeyboardInterrupt):
        publish_files(staged)
    assert len(calls) == 2  # the interrupt came after the pair was in place
    assert (tmp_path / "model.zip").read_text() == (tmp_path / "model.json").read_text() == "new"


def test_an_interrupt_as_the_staging_directory_is_made_leaves_neither_it_nor_the_lock(
    tmp_path, monkeypatch, other_thread
):
    import tempfile

    mkdtemp = tempfile.mkdtemp

    def mkdtemp_then_interrupt(*args, **kwargs):
        made = mkdtemp(*args, **kwargs)
        interrupt_and_run_on()
        return made

    monkeypatch.setattr(tempfile, "mkdtemp", mkdtemp_then_interrupt)
    with pytest.raises(KeyboardInterrupt):
        OutputSet(tmp_path / "out").__enter__()
    assert list(tmp_path.iterdir()) == []
