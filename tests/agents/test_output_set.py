"""Output sets: the previous complete set or the new one, never a mix; one writer at a time."""

import json
import os
import re
import subprocess
import sys

import pytest

from agents.output import MANIFEST, OutputBusy, OutputSet, verify_set


def write_set(target, contents, command="test"):
    with OutputSet(target, command=command) as staging:
        for name, text in contents.items():
            (staging / name).write_text(text)
    return verify_set(target)


def test_a_set_replaces_the_previous_one_whole(tmp_path):
    target = tmp_path / "out"
    write_set(target, {"a.csv": "1", "b.json": "{}", "c.png": "x"})
    manifest = write_set(target, {"a.csv": "2", "b.json": "[]"})
    assert sorted(p.name for p in target.iterdir()) == [MANIFEST, "a.csv", "b.json"]  # c.png went
    assert (target / "a.csv").read_text() == "2" and manifest["command"] == "test"
    assert not [p for p in tmp_path.iterdir() if p.name.startswith(".")]  # no staging, no lock left


@pytest.mark.parametrize("error", [RuntimeError("boom"), KeyboardInterrupt()])
def test_an_error_or_interrupt_leaves_the_previous_set(tmp_path, error):
    target = tmp_path / "out"
    write_set(target, {"a.csv": "1"})
    with pytest.raises(type(error)):
        with OutputSet(target) as staging:
            (staging / "a.csv").write_text("half")
            raise error
    assert (target / "a.csv").read_text() == "1" and verify_set(target)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["out"]


HOLDER = """
import sys, time
from agents.output import OutputSet
with OutputSet(sys.argv[1]) as staging:
    print("holding", flush=True)
    time.sleep(60)
"""


def test_a_second_live_writer_is_refused_and_a_stale_lock_taken_over(tmp_path):
    target = tmp_path / "out"
    holder = subprocess.Popen([sys.executable, "-c", HOLDER, str(target)], stdout=subprocess.PIPE, text=True)
    try:
        assert holder.stdout.readline().strip() == "holding"
        with pytest.raises(
            OutputBusy, match=re.escape(f"Another run (pid {holder.pid}) is writing {target}")
        ):
            write_set(target, {"a.csv": "1"})
    finally:
        holder.kill()
        holder.wait()
    assert not target.exists()  # the refused run wrote nothing; the killed one published nothing
    write_set(target, {"a.csv": "ok"})  # its lock (left by a killed process) is taken over
    assert (target / "a.csv").read_text() == "ok"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["out"]  # and its staging cleared


def test_a_target_whose_parent_cannot_be_made_is_refused_before_the_run(tmp_path):
    (tmp_path / "file").write_text("")
    with pytest.raises(ValueError, match="Cannot create the parent of `--out`"):
        OutputSet(tmp_path / "file" / "out").__enter__()


def test_a_directory_that_is_not_an_output_set_is_refused(tmp_path):
    (tmp_path / "mine.txt").write_text("keep me")
    with pytest.raises(
        ValueError, match=re.escape(f"Refusing to replace {tmp_path}: it is not empty and holds no")
    ):
        write_set(tmp_path, {"a.csv": "1"})
    assert (tmp_path / "mine.txt").read_text() == "keep me"
    (tmp_path / "file").write_text("")
    with pytest.raises(ValueError, match="Expected `--out` to be a directory, actually a file"):
        write_set(tmp_path / "file", {})


@pytest.mark.skipif(os.geteuid() == 0, reason="root writes anywhere")
def test_an_unwritable_target_is_refused_before_the_run(tmp_path):
    locked = tmp_path / "locked"
    locked.mkdir(mode=0o500)
    with pytest.raises(ValueError, match="is not writable"):
        OutputSet(locked / "out").__enter__()


def test_verify_set_catches_a_changed_or_extra_file(tmp_path):
    target = tmp_path / "out"
    write_set(target, {"a.csv": "1"})
    (target / "a.csv").write_text("2")
    with pytest.raises(ValueError, match="differs from its manifest"):
        verify_set(target)
    (target / "a.csv").write_text("1")
    (target / "extra").write_text("")
    with pytest.raises(ValueError, match=re.escape("extra ['extra']")):
        verify_set(target)
    json.loads((target / MANIFEST).read_text())


def test_an_interrupt_as_the_temporary_file_is_created_leaves_nothing(tmp_path, monkeypatch):
    # A SIGINT that arrives during mkstemp's open() is handled as soon as it returns, inside
    # mkstemp, before write_atomically knows the name: it left `.name.XXXX.zip` behind (found by
    # tests/test_fault_injection.py in CI). The signal is raised here right after the open.
    import signal
    import tempfile

    from agents import output

    real = tempfile.mkstemp

    def interrupted_mkstemp(*args, **kwargs):
        created = real(*args, **kwargs)
        signal.raise_signal(signal.SIGINT)  # the default handler raises KeyboardInterrupt here
        return created

    monkeypatch.setattr(output.tempfile, "mkstemp", interrupted_mkstemp)
    target = tmp_path / "model.zip"
    with pytest.raises(KeyboardInterrupt):
        output.write_atomically(target, lambda tmp: tmp.write_text("model"))
    assert list(tmp_path.iterdir()) == []
