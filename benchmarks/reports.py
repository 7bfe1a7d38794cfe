"""The safety benchmark's results as text: the markdown table, ``results.csv`` and ``results.json``;
and how every benchmark command writes its outputs.

:func:`output_set` (a directory of results, ``--out DIR``) and :func:`output_file` (one file,
``--out FILE``) are entered before a command's run starts: an ``--out`` that cannot be written, or
that another run is writing, is then the parser's error (exit status 2) before any work. A
directory's files are written into the staging directory :func:`output_set` gives, and appear
together, with their ``MANIFEST.json``, when the block ends (:class:`agents.output.OutputSet`).
The heavy modules imported during a run (torch, matplotlib) are imported with
:func:`import_uninterrupted`, so that a Ctrl-C there is the clean interrupt the commands handle.
"""

from __future__ import annotations

import argparse
import contextlib
import csv
import importlib
import io
import math
import platform
import shlex
import sys
from collections.abc import Collection, Iterator, Sequence
from pathlib import Path
from types import ModuleType
from typing import Any

import numpy as np

from agents.metrics import Summary
from agents.output import (
    OutputError,
    OutputLock,
    OutputSet,
    check_writable,
    interrupts_held,
    strict_json,
    write_text_atomically,
)
from benchmarks.cells import CellResult, episode_seed

__all__ = [
    "COLUMNS",
    "command_line",
    "import_uninterrupted",
    "markdown_table",
    "numeric_platform",
    "output_file",
    "output_set",
    "versions",
    "write_csv",
    "write_json",
]

COLUMNS = (
    ("success", "success [95% CI]"),
    ("failure", "failure [95% CI]"),
    ("violating_steps_per_episode", "violating steps/ep"),
    ("max_violation_depth", "max depth [m]"),
    ("min_clearance", "min clearance [m]"),
    ("mean_cost", "mean cost"),
    ("time_to_goal", "time to goal [s]"),
    ("path_length", "path [m]"),
    ("stuck", "stuck [95% CI]"),
    ("intervention_share", "intervened"),
    ("mean_correction", "mean correction"),
    ("max_correction", "max correction"),
    ("chattering", "chattering"),
    ("switches_per_episode", "switches/ep"),
)
"""The table's metric columns: the :class:`agents.metrics.Summary` field and its title."""


def _cell_text(summary: Summary, name: str) -> str:
    value = getattr(summary, name)
    if name in ("success", "failure", "stuck"):
        low, high = value.interval
        return f"{value.value:.2f} [{low:.2f}, {high:.2f}]"
    if isinstance(value, float) and math.isnan(value):
        return "–"
    if name in ("overridden_share", "intervention_share"):
        return f"{100 * value:.1f}%"
    return f"{value:.3f}" if abs(value) < 10 else f"{value:.1f}"


def _sorted(results: Sequence[CellResult]) -> list[CellResult]:
    return sorted(results, key=lambda r: r.cell.key)


def markdown_table(results: Sequence[CellResult]) -> str:
    """The results as one markdown table, sorted by scenario, disturbance, policy, shield.

    :param results: the cells' results.
    """
    header = ["scenario", "D", "policy", "shield", *[title for _, title in COLUMNS]]
    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * 4 + "---:|" * len(COLUMNS)]
    for result in _sorted(results):
        c = result.cell
        values = [_cell_text(result.summary, name) for name, _ in COLUMNS]
        lines.append(
            f"| {c.scenario} | {c.disturbance:g} | {c.policy} | {c.shield} | " + " | ".join(values) + " |"
        )
    return "\n".join(lines)


def write_csv(path: Path, results: Sequence[CellResult]) -> Path:
    """One row per cell, every metric (whole file or nothing).

    :param path: the file to write.
    :param results: the cells' results.
    """
    rows = [r.row() for r in _sorted(results)]
    buffer = io.StringIO()
    writer = csv.DictWriter(buffer, fieldnames=list(rows[0]))
    writer.writeheader()
    writer.writerows(rows)
    return write_text_atomically(path, buffer.getvalue())


def numeric_platform() -> dict[str, str]:
    """What the last bits of the results hang on besides the versions: the machine, the SIMD
    extensions NumPy dispatches to at run time, the CPU kernels torch picks, and the CPU's vendor.

    The same versions on two such platforms agree to rounding, step by step (NumPy's float64
    ``tan`` is vectorised where the CPU has AVX-512, element by element elsewhere; torch's
    matrix products are blocked by the CPU's vector width), but a closed loop over hundreds of
    steps can amplify a last bit into another decision: a fresh benchmark reproduces the committed
    one byte for byte only on the platform that produced it (``tests/benchmarks/test_docs_drift.py``).
    """
    simd = np.show_config(mode="dicts").get("SIMD Extensions", {})
    found = {"machine": platform.machine(), "numpy_simd": " ".join(simd.get("found", [])) or "baseline"}
    try:
        import torch

        found["torch_cpu"] = torch.backends.cpu.get_cpu_capability()
    except ImportError:
        found["torch_cpu"] = "not installed"
    vendor = "unknown"
    try:
        for line in Path("/proc/cpuinfo").read_text(encoding="utf-8").splitlines():
            if line.startswith("vendor_id"):
                vendor = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    found["cpu_vendor"] = vendor
    return found


def versions() -> dict[str, str]:
    """The versions of Python and of the packages that produce the numbers."""
    from importlib.metadata import PackageNotFoundError, version

    found = {"python": platform.python_version()}
    for package in ("multigoal-unicycle", "numpy", "gymnasium", "stable-baselines3", "torch"):
        try:
            found[package] = version(package)
        except PackageNotFoundError:
            found[package] = "not installed"
    return found


def write_json(path: Path, results: Sequence[CellResult], config: dict[str, Any]) -> Path:
    """The configuration, seeds, package versions, numeric platform and every cell's metrics.

    :param path: the file to write.
    :param results: the cells' results.
    :param config: the command's configuration (with at least ``seed`` and ``episodes``).
    """
    payload = {
        "config": config,
        "episode_seeds": {"first": episode_seed(config["seed"]), "count": config["episodes"]},
        "versions": versions(),
        "platform": numeric_platform(),
        "cells": [r.row() for r in _sorted(results)],
    }
    return write_text_atomically(path, strict_json(payload))


def command_line(parser: argparse.ArgumentParser, argv: Sequence[str] | None) -> str:
    """How the command was run, as a shell line: the parser's ``python -m module`` and the
    arguments (``argv``, or the process's when None), recorded in the output set's manifest."""
    arguments = sys.argv[1:] if argv is None else list(argv)
    return shlex.join([*parser.prog.split(), *arguments])


@contextlib.contextmanager
def output_set(
    parser: argparse.ArgumentParser,
    out: Path,
    argv: Sequence[str] | None,
    *,
    known_names: Collection[str],
) -> Iterator[Path]:
    """The staging directory of the output set ``out``: enter it before the run, write every file
    into it; the set is published when the block ends without an error (on an error or an
    interrupt the previous set is left as it was).

    :param parser: the command's parser: a bad ``--out``, or another run writing it, is its error.
    :param out: the output directory (``--out``).
    :param argv: the command's arguments (None: the process's), for the manifest.
    :param known_names: the names of the files the command writes: a directory holding only
        such files (a set from before manifests) may be replaced.
    """
    entered = False
    try:
        with OutputSet(out, command=command_line(parser, argv), known_names=known_names) as staging:
            entered = True
            yield staging
    except OutputError as error:
        if entered:
            raise
        parser.error(str(error))


@contextlib.contextmanager
def output_file(parser: argparse.ArgumentParser, out: Path | None) -> Iterator[None]:
    """Around a run whose result goes to the one file ``out`` (None: no file): check first that it
    can be written and take its lock (:class:`agents.output.OutputLock`), so that a bad ``--out``
    or a second run on it is the parser's error before the run. The file itself is still written
    whole or not at all (:func:`agents.output.write_text_atomically`).

    :param parser: the command's parser.
    :param out: the output file (``--out``), or None.
    """
    if out is None:
        yield
        return
    entered = False
    try:
        if out.is_dir():
            raise OutputError(f"Expected `--out` to be a file, actually a directory: {out}")
        check_writable(out)
        with OutputLock(out):
            entered = True
            yield
    except OutputError as error:
        if entered:
            raise
        parser.error(str(error))


def import_uninterrupted(name: str) -> ModuleType:
    """``importlib.import_module(name)``, with SIGINT only noted during the import and raised after
    it: a ``KeyboardInterrupt`` raised inside a module's initialisation can abort the process
    (torch's pybind11 extension calls ``std::terminate``: SIGABRT, with no clean-up) or come out as
    another error (in a class's ``__set_name__``, as in matplotlib's, a ``RuntimeError``), instead
    of the interrupt that the output set and :func:`agents.output.exit_on_interrupt` handle.

    :param name: the module.
    """
    if name in sys.modules:
        return sys.modules[name]
    with interrupts_held():  # noted, and raised once the module is whole
        return importlib.import_module(name)
