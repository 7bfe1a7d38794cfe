"""Writing results whole: a file appears complete or not at all, and a command's files appear
as one set (the previous complete set or the new one, never a mix); JSON strictly (no bare
``NaN``: an undefined value, such as the time to goal of a cell where no episode reached it, is
written as ``null``).

:class:`OutputSet` is what every command that writes a directory of results uses:

* **before the run** it checks that the target can be written, and takes a lock beside it
  (``.<name>.lock``, holding the owner's pid), so that a second run on the same ``--out`` fails
  at once with an error naming the first; a lock whose owner is gone is taken over;
* **during the run** the files go into a staging directory beside the target;
* **at the end** the staging directory is swapped into place in one ``renameat2(RENAME_EXCHANGE)``
  (Linux; elsewhere two renames, with interrupts held off between them), with a
  ``MANIFEST.json`` listing every file and its SHA-256, so that a reader can check that what it
  reads is one complete set (:func:`verify_set`);
* **on an error or an interrupt** the staging directory is removed and the target is left as it
  was. The commands turn ``KeyboardInterrupt`` into exit status 130 (:func:`exit_on_interrupt`).

A target that exists, is not empty and holds no manifest is refused (it is not a results
directory of this project: ``--out .`` must not replace the working directory), unless it holds
only files of the names the command writes (``known_names``: a set written before manifests).
"""

from __future__ import annotations

import contextlib
import ctypes
import glob
import hashlib
import json
import math
import os
import shutil
import signal
import sys
import tempfile
import threading
from collections.abc import Callable, Collection, Iterator
from pathlib import Path
from typing import Any

__all__ = [
    "MANIFEST",
    "OutputBusy",
    "OutputError",
    "OutputLock",
    "OutputSet",
    "check_writable",
    "exit_on_interrupt",
    "interrupts_held",
    "publish_files",
    "strict_json",
    "verify_set",
    "write_atomically",
    "write_text_atomically",
]

MANIFEST = "MANIFEST.json"
"""The file of an output set that lists its files and their SHA-256 (written last)."""


def write_atomically(path: Path, writer: Callable[[Path], None]) -> Path:
    """Call ``writer(tmp)`` on a temporary file beside ``path``, then rename it to ``path``.

    The temporary name keeps the suffix (matplotlib picks the format from it). On any error,
    or an interrupt, the temporary file is removed and ``path`` is left as it was. The file is
    created with interrupts held, inside the ``try`` that removes it: a SIGINT that arrives
    during the ``open`` system call is handled as soon as it returns, inside ``mkstemp``, before
    the name is known, and left the file behind (``tests/test_fault_injection.py`` found a
    ``.model-best.*.zip`` in a CI run).
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp: Path | None = None
    try:
        with interrupts_held():  # delivered at the end of the block, where `tmp` is known
            fd, name = tempfile.mkstemp(prefix=f".{path.stem}.", suffix=path.suffix, dir=path.parent)
            os.close(fd)
            tmp = Path(name)
        writer(tmp)
        os.chmod(tmp, 0o666 & ~_UMASK)  # mkstemp makes it private; give it a normal file's mode
        os.replace(tmp, path)
    except BaseException:
        if tmp is not None:
            tmp.unlink(missing_ok=True)
        raise
    return path


def write_text_atomically(path: Path, text: str) -> Path:
    """``path.write_text(text)``, whole or not at all."""
    return write_atomically(path, lambda tmp: tmp.write_text(text, encoding="utf-8"))


def _defined(value: Any) -> Any:
    if isinstance(value, float):
        return value if math.isfinite(value) else None
    if isinstance(value, dict):
        return {key: _defined(item) for key, item in value.items()}
    if isinstance(value, (list, tuple)):
        return [_defined(item) for item in value]
    return value


def strict_json(payload: Any, *, indent: int = 2) -> str:
    """``payload`` as strict JSON text (RFC 8259: no ``NaN`` or ``Infinity``), with a final
    newline; non-finite floats become ``null``."""
    return json.dumps(_defined(payload), indent=indent, allow_nan=False) + "\n"


class OutputError(ValueError):
    """The output cannot be written: a bad ``--out``, or another run writing it."""


class OutputBusy(OutputError):
    """Another live run holds the lock of the output."""


def _sha256(path: Path) -> str:
    digest = hashlib.sha256()
    with open(path, "rb") as handle:
        for block in iter(lambda: handle.read(1 << 20), b""):
            digest.update(block)
    return digest.hexdigest()


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:  # someone else's live process
        return True
    return True


@contextlib.contextmanager
def interrupts_held() -> Iterator[None]:
    """SIGINT and SIGTERM held off (delivered after the block), in the main thread.

    The signals are deferred by Python handlers that only note them, not by a signal mask: a mask
    holds them off for the thread that sets it only, and a signal sent to the process goes to any
    thread that does not block it (numpy's BLAS threads, for one), whose C handler would still have
    the main thread raise ``KeyboardInterrupt`` in the block. At the end the previous handlers are
    restored and each noted signal raised again, to be handled as it would have been.
    """
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    noted: list[int] = []

    def note(signum: int, frame: Any) -> None:
        noted.append(signum)

    previous = {}
    for signum in (signal.SIGINT, signal.SIGTERM):
        handler = signal.getsignal(signum)
        if handler is not None:  # None: a handler not set from Python, which could not be put back
            previous[signum] = signal.signal(signum, note)
    try:
        yield
    finally:
        for signum, handler in previous.items():
            signal.signal(signum, handler)
        for signum in dict.fromkeys(noted):
            signal.raise_signal(signum)


def _exchange(a: Path, b: Path) -> bool:
    """Swap two paths in one step (Linux ``renameat2(RENAME_EXCHANGE)``); False if unavailable."""
    if not sys.platform.startswith("linux"):
        return False
    try:
        renameat2 = ctypes.CDLL(None, use_errno=True).renameat2
    except (OSError, AttributeError):
        return False
    at_fdcwd, rename_exchange = -100, 2
    return renameat2(at_fdcwd, os.fsencode(a), at_fdcwd, os.fsencode(b), rename_exchange) == 0


def verify_set(folder: Path | str) -> dict[str, Any]:
    """The manifest of the output set ``folder``, after checking that every file it lists is
    there with its SHA-256 and that nothing else is (``ValueError`` naming the first mismatch)."""
    folder = Path(folder)
    manifest_path = folder / MANIFEST
    if not manifest_path.is_file():
        raise ValueError(f"{folder} is not a complete output set: no {MANIFEST}")
    try:
        manifest = json.loads(manifest_path.read_text(encoding="utf-8"))
        files = dict(manifest["files"])
    except (ValueError, KeyError, TypeError) as error:
        raise ValueError(f"{manifest_path} is not a manifest: {error}") from None
    if any(Path(name).name != name for name in files):
        raise ValueError(f"{manifest_path} lists a path outside its folder: {sorted(files)}")
    present = {p.name for p in folder.iterdir() if p.is_file() and p.name != MANIFEST}
    if present != set(files):
        raise ValueError(
            f"{folder} is not the set its manifest lists: extra {sorted(present - set(files))}, "
            f"missing {sorted(set(files) - present)}"
        )
    for name, digest in files.items():
        if _sha256(folder / name) != digest:
            raise ValueError(f"{folder / name} differs from its manifest (SHA-256)")
    return manifest


def check_writable(target: Path) -> None:
    """``target`` (a file or directory to be made) can be written: its parent exists or can be
    made, and is writable (:class:`OutputError` otherwise), checked before a run starts."""
    try:
        target.parent.mkdir(parents=True, exist_ok=True)
    except OSError as error:
        raise OutputError(f"Cannot create the parent of `--out` {target}: {error}") from None
    if not os.access(target.parent, os.W_OK | os.X_OK):
        raise OutputError(f"Cannot write `--out` {target}: its directory {target.parent} is not writable")


class OutputLock:
    """A lock file beside an output (``.<name>.lock``, holding the owner's pid): a second live
    run on the same output is refused with :class:`OutputBusy`; a lock whose owner is gone is
    taken over (and that owner's staging files beside the output cleared).

    :param target: the output (a directory or a file).
    """

    def __init__(self, target: Path | str) -> None:
        self.target = Path(os.path.abspath(target))  # ``.`` and ``..`` name their directory
        self.lock = self.target.parent / f".{self.target.name}.lock"

    def acquire(self) -> None:
        """Take the lock, or :class:`OutputBusy`. The lock file appears with the pid already in it
        (written to a private file, then hard-linked into place, which fails if it exists), so a
        reader never sees an empty lock; a second lock from this same process is refused too."""
        for _ in range(2):
            fd, private = tempfile.mkstemp(prefix=f".{self.target.name}.pid-", dir=self.target.parent)
            try:
                with os.fdopen(fd, "w") as handle:
                    handle.write(f"{os.getpid()}\n")
                os.link(private, self.lock)
            except FileExistsError:
                try:
                    owner = int(self.lock.read_text().strip())
                except (OSError, ValueError):
                    owner = 0
                if owner and _alive(owner):
                    raise OutputBusy(
                        f"Another run (pid {owner}) is writing {self.target}; wait for it to finish, "
                        f"or remove {self.lock} if that process is not one of ours"
                    ) from None
                self.lock.unlink(missing_ok=True)  # its owner is gone: take it over, and
                pattern = f".{glob.escape(self.target.name)}.[no][el][wd]-*"
                for leftover in self.target.parent.glob(pattern):  # its staging files and folders
                    if leftover.is_dir() and not leftover.is_symlink():
                        shutil.rmtree(leftover, ignore_errors=True)
                    else:
                        leftover.unlink(missing_ok=True)
                continue
            finally:
                Path(private).unlink(missing_ok=True)
            return
        raise OutputBusy(f"Could not take the lock {self.lock}")

    def release(self) -> None:
        self.lock.unlink(missing_ok=True)

    def __enter__(self) -> OutputLock:
        self.acquire()
        return self

    def __exit__(self, *exc: Any) -> None:
        self.release()


def publish_files(staged: dict[Path, Path]) -> None:
    """Rename every staged file onto its target, with interrupts held off until all are in place
    (so that a Ctrl-C cannot leave a new model beside an old card)."""
    with interrupts_held():
        for source, target in staged.items():
            os.replace(source, target)


class OutputSet:
    """A command's output directory, written as one set (see the module docstring).

    Use as ``with OutputSet(out, command=...) as staging:``; write every file into ``staging``.

    :param target: the output directory (``--out``).
    :param command: recorded in the manifest (how the set was made).
    :param known_names: the names of the files the command writes: a target without a manifest
        that holds only regular files of these names is taken as a set this command wrote before
        manifests existed, and may be replaced (by default, none is).
    """

    def __init__(self, target: Path | str, *, command: str = "", known_names: Collection[str] = ()) -> None:
        self.target = Path(os.path.abspath(target))  # ``.`` and ``..`` name their directory
        self.command = command
        self.known_names = frozenset(known_names)
        self.lock = OutputLock(self.target)
        self.staging: Path | None = None

    def _check_target(self) -> None:
        target = self.target
        if target.is_symlink():
            raise OutputError(
                f"Expected `--out` not to be a symbolic link (give its target), actually: {target}"
            )
        if target.exists() and not target.is_dir():
            raise OutputError(f"Expected `--out` to be a directory, actually a file: {target}")
        if (
            target.is_dir()
            and any(target.iterdir())
            and not (target / MANIFEST).is_file()
            and not self._previous_set_without_manifest()
        ):
            raise OutputError(
                f"Refusing to replace {target}: it is not empty and holds no {MANIFEST}, so it is not "
                f"a results directory of this project; choose another `--out` or empty it"
            )
        check_writable(target)

    def _previous_set_without_manifest(self) -> bool:
        """The target holds only regular files named in ``known_names`` (and at least one)."""
        if not self.known_names:
            return False
        entries = list(self.target.iterdir())
        return bool(entries) and all(
            p.name in self.known_names and p.is_file() and not p.is_symlink() for p in entries
        )

    def __enter__(self) -> Path:
        self._check_target()
        acquired = False
        try:
            # The lock and the staging directory together or neither: an interrupt held off here is
            # raised as the block ends, still inside this ``try``, which then removes both.
            with interrupts_held():
                self.lock.acquire()
                acquired = True
                self.staging = Path(
                    tempfile.mkdtemp(prefix=f".{self.target.name}.new-", dir=self.target.parent)
                )
        except BaseException:
            if self.staging is not None:
                shutil.rmtree(self.staging, ignore_errors=True)
                self.staging = None
            if acquired:
                self.lock.release()
            raise
        return self.staging

    def _publish(self) -> None:
        staging = self.staging
        assert staging is not None
        files = {p.name: _sha256(p) for p in sorted(staging.iterdir()) if p.is_file()}
        manifest = {"command": self.command, "files": files}
        write_text_atomically(staging / MANIFEST, strict_json(manifest))
        os.chmod(staging, 0o777 & ~_UMASK)
        with interrupts_held():
            if not self.target.exists():
                os.rename(staging, self.target)
            elif _exchange(staging, self.target):
                shutil.rmtree(staging)  # it holds the previous set now
            else:
                old = self.target.parent / f".{self.target.name}.old-{os.getpid()}"
                os.rename(self.target, old)
                os.rename(staging, self.target)
                shutil.rmtree(old)

    def __exit__(self, kind: Any, error: Any, traceback: Any) -> None:
        try:
            if kind is None:
                self._publish()
        finally:
            if self.staging is not None and self.staging.exists():
                shutil.rmtree(self.staging, ignore_errors=True)
            self.lock.release()


def _read_umask() -> int:
    umask = os.umask(0)
    os.umask(umask)
    return umask


_UMASK = _read_umask()
"""The process's umask, read once at import (reading it sets it for a moment: not per file)."""


def exit_on_interrupt(main: Callable[[], Any]) -> None:
    """Run a command's ``main``; on Ctrl-C exit with status 130 (128 + SIGINT), saying that the
    previous outputs were left as they were."""
    try:
        main()
    except KeyboardInterrupt:
        # An interrupt inside a library's constructor can leave an object half built (pyparsing's
        # grammar, built lazily by matplotlib's first text): its finaliser then fails at exit, and
        # Python prints "Exception ignored in ..." after this message. Such exceptions are ignored
        # whatever is done; after an interrupt they are not printed either.
        sys.unraisablehook = _drop_unraisable
        print(
            "interrupted: the outputs are the previous complete set "
            "(or the new one, if it was already in place)",
            file=sys.stderr,
        )
        sys.exit(130)


def _drop_unraisable(unraisable: Any) -> None:
    """A ``sys.unraisablehook`` that drops the exception (see :func:`exit_on_interrupt`)."""
