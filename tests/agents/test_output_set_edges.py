"""Output sets at their edges (a review's findings): glob characters in names, a second lock in
the same process, symbolic links, ``--out .``, malformed manifests."""

import json
import os
import re

import pytest

from agents.output import MANIFEST, OutputBusy, OutputError, OutputLock, OutputSet, verify_set


def test_a_stale_lock_of_a_glob_like_name_clears_only_its_own_leftovers(tmp_path):
    (tmp_path / ".run*.lock").write_text("999999999\n")  # a pid that is no process
    other = tmp_path / ".run2.new-abc"  # another run's staging, which `run*` would match as a glob
    other.mkdir()
    mine = tmp_path / ".run*.new-1.zip"  # a staged file of the dead owner
    mine.write_text("x")
    with OutputLock(tmp_path / "run*"):
        pass
    assert other.is_dir() and not mine.exists()


def test_a_second_lock_from_the_same_process_is_refused(tmp_path):
    with OutputLock(tmp_path / "out"):
        with pytest.raises(OutputBusy, match=re.escape(f"Another run (pid {os.getpid()}) is writing")):
            OutputLock(tmp_path / "out").acquire()


def test_the_lock_file_always_holds_its_pid(tmp_path):
    lock = OutputLock(tmp_path / "out")
    lock.acquire()
    assert lock.lock.read_text().strip() == str(os.getpid())
    assert sorted(p.name for p in tmp_path.iterdir()) == [".out.lock"]  # no private file left
    lock.release()


def test_a_symbolic_link_target_is_refused(tmp_path):
    (tmp_path / "real").mkdir()
    (tmp_path / "link").symlink_to(tmp_path / "real")
    with pytest.raises(OutputError, match="Expected `--out` not to be a symbolic link"):
        OutputSet(tmp_path / "link").__enter__()


def test_dot_names_the_current_directory(tmp_path, monkeypatch):
    work = tmp_path / "work"
    work.mkdir()
    monkeypatch.chdir(work)
    with OutputSet(".") as staging:
        (staging / "a.csv").write_text("1")
    assert (work / "a.csv").read_text() == "1" and verify_set(work)


def test_a_malformed_manifest_is_a_clear_error(tmp_path):
    (tmp_path / MANIFEST).write_text(json.dumps({"command": ""}))
    with pytest.raises(ValueError, match="is not a manifest"):
        verify_set(tmp_path)
    (tmp_path / MANIFEST).write_text(json.dumps({"files": {"../x": "0"}}))
    with pytest.raises(ValueError, match="lists a path outside its folder"):
        verify_set(tmp_path)
