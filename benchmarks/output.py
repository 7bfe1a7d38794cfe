"""Writing result files whole: a file appears complete or not at all (never half-written); JSON
strictly (no bare ``NaN``: an undefined value, such as the time to goal of a cell where no episode
reached it, is written as ``null``)."""

from __future__ import annotations

import json
import math
import os
import tempfile
from collections.abc import Callable
from pathlib import Path
from typing import Any

__all__ = ["strict_json", "write_atomically", "write_text_atomically"]


def write_atomically(path: Path, writer: Callable[[Path], None]) -> Path:
    """Call ``writer(tmp)`` on a temporary file beside ``path``, then rename it to ``path``.

    The temporary name keeps the suffix (matplotlib picks the format from it). On any error,
    or an interrupt, the temporary file is removed and ``path`` is left as it was.
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, name = tempfile.mkstemp(prefix=f".{path.stem}.", suffix=path.suffix, dir=path.parent)
    os.close(fd)
    tmp = Path(name)
    try:
        writer(tmp)
        umask = os.umask(0)
        os.umask(umask)
        os.chmod(tmp, 0o666 & ~umask)  # mkstemp makes it private; give it a normal file's mode
        os.replace(tmp, path)
    except BaseException:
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
